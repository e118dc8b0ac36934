//! Prints the per-step cost distribution of a turning push/coast-to-stop profile
//! (the expensive case: friction-direction events near the stop).
use ergo_model::{ChairDynamics, ChairGeometry, ChairModel, ChairState, WscModel};
use std::time::Instant;

fn main() {
    let g = ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05).unwrap();
    let d = ChairDynamics::new(99.0, 7.05, 14.0).unwrap();
    let mut m = WscModel::new(g, d);
    m.set_state(ChairState::rolling_straight(1.0, 0.30));
    let mut times = Vec::new();
    let mut worst = (0u128, 0usize, ChairState::REST);
    for k in 0..400_000usize {
        // 0.4 s turning push from a 1 m/s roll, then a coast to rest (the event path).
        let (r, l) = if k % 20000 < 800 {
            (14.0, 3.0)
        } else {
            (0.0, 0.0)
        };
        if k % 20000 == 0 {
            m.set_state(ChairState::rolling_straight(1.0, 0.30));
        }
        let before = *m.state();
        let t0 = Instant::now();
        m.step(r, l, 5e-4);
        let ns = t0.elapsed().as_nanos();
        if ns > worst.0 {
            worst = (ns, k, before);
        }
        times.push(ns);
    }
    times.sort();
    let p = |q: f64| times[((times.len() as f64 * q) as usize).min(times.len() - 1)];
    println!(
        "p50 {} ns  p99 {} ns  p99.9 {} ns  max {} ns (step {}, from {:?})",
        p(0.5),
        p(0.99),
        p(0.999),
        worst.0,
        worst.1,
        worst.2
    );
}
