use criterion::{criterion_group, criterion_main, Criterion};
use ergo_model::{ChairDynamics, ChairGeometry, ChairModel, ChairState, IreModel, WscModel};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let g = ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05).unwrap();
    let d = ChairDynamics::new(99.0, 7.05, 14.0).unwrap();
    let start = ChairState::rolling_straight(1.0, 0.30);
    let mut ire = IreModel::new(g, d);
    ire.set_state(start);
    let mut wsc = WscModel::new(g, d);
    wsc.set_state(start);
    let mut k = 0u32;
    c.bench_function("ire_step_2khz", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let m = if k % 2000 < 800 { 12.0 } else { 0.0 };
            ire.step(black_box(m), black_box(0.7 * m), 5e-4);
            if ire.wheel_speeds()[0] == 0.0 {
                ire.set_state(start);
            }
        })
    });
    c.bench_function("wsc_step_2khz", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let m = if k % 2000 < 800 { 12.0 } else { 0.0 };
            wsc.step(black_box(m), black_box(0.7 * m), 5e-4);
            if wsc.wheel_speeds()[0] == 0.0 {
                wsc.set_state(start);
            }
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
