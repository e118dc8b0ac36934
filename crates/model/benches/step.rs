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
            // A 0.4 s turning push then a coast, restarting from 1 m/s every second.
            let m = if k % 2000 < 800 { 12.0 } else { 0.0 };
            if k.is_multiple_of(2000) {
                ire.set_state(start);
            }
            ire.step(black_box(m), black_box(0.7 * m), 5e-4);
        })
    });
    // The event path: a turning coast from 1.2 m/s down to rest, then restart.
    let mut coast = WscModel::new(g, d);
    let turning = {
        let mut s = ChairState::rolling_straight(1.2, 0.30);
        s.wheel_speed = [4.6, 3.4];
        s.caster_angle = [0.3, 0.35];
        s
    };
    coast.set_state(turning);
    c.bench_function("wsc_step_turning_coast_to_rest", |b| {
        b.iter(|| {
            coast.step(0.0, 0.0, 5e-4);
            if coast.wheel_speeds() == [0.0, 0.0] {
                coast.set_state(turning);
            }
        })
    });
    c.bench_function("wsc_step_2khz", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let m = if k % 2000 < 800 { 12.0 } else { 0.0 };
            if k.is_multiple_of(2000) {
                wsc.set_state(start);
            }
            wsc.step(black_box(m), black_box(0.7 * m), 5e-4);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
