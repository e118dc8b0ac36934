//! Speed of the identification: 60 s of 240 Hz data (target < 50 ms).

use criterion::{criterion_group, criterion_main, Criterion};
use ergo_identify::synth::{protocol_session, random_chair, Rng, SynthOptions};
use ergo_identify::{identify_ire, identify_wsc, IreOptions, Session, WscOptions};

/// The first 60 s of a noisy protocol session (bilateral and unilateral pushes).
fn sixty_seconds() -> (ergo_model::ChairGeometry, f64, Session) {
    let (g, d) = random_chair(&mut Rng::new(3));
    let s = protocol_session(g, d, &SynthOptions::default());
    let n = (60.0 * 240.0) as usize + 1;
    assert!(s.len() >= n, "session shorter than 60 s");
    let cut = |v: &Vec<f64>| v[..n].to_vec();
    let s = Session::new(
        cut(&s.time_s),
        [cut(&s.wheel_angle[0]), cut(&s.wheel_angle[1])],
        [cut(&s.torque[0]), cut(&s.torque[1])],
        None,
        "bench",
    )
    .unwrap();
    (g, d.mass(), s)
}

fn bench(c: &mut Criterion) {
    let (g, mass, s) = sixty_seconds();
    let wsc = WscOptions::default();
    c.bench_function("identify_wsc 60 s @ 240 Hz", |b| {
        b.iter(|| identify_wsc(std::hint::black_box(&s), &g, &wsc).unwrap())
    });
    let ire = IreOptions::default();
    c.bench_function("identify_ire 60 s @ 240 Hz", |b| {
        b.iter(|| identify_ire(std::hint::black_box(&s), &g, mass, &ire).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
