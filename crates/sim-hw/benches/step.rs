//! Cost of simulating the ergometer: one 1 ms control period (10 physics substeps,
//! status frames, in-process transport) with a pushing user.

use criterion::{criterion_group, criterion_main, Criterion};
use ergo_drivers::{pair, CanTransport};
use ergo_sim_hw::{Ergometer, ErgometerConfig, FaultScript, Scenario};

fn bench(c: &mut Criterion) {
    for name in ["sync-push", "fig3-path"] {
        let (mut host, dev) = pair(1024);
        let mut sim = Ergometer::new(
            ErgometerConfig::default(),
            Scenario::parse(name, false).unwrap(),
            &FaultScript::new(),
            dev,
        )
        .unwrap();
        let mut alive = ergo_can_codec::AliveCounter::ZERO;
        // Boot and enable so the user's scenario runs (it starts when both drives are).
        sim.step_ns(10_000_000);
        let b = ergo_can_codec::ControlBits::ENABLED;
        let ctl = ergo_can_codec::DriveControl {
            right: b,
            left: b,
            alive: ergo_can_codec::AliveCounter::ZERO,
        };
        host.send(&ctl.encode_unchecked()).unwrap();
        sim.step_ns(1_000_000);
        assert!(sim.scenario_start_s().is_some());
        c.bench_function(&format!("ergometer_step_1ms_{name}"), |b| {
            b.iter(|| {
                while let Ok(Some(_)) = host.try_recv() {}
                let f = ergo_can_codec::VelocityCommand::from_rad_s(1.0, 1.0, alive.advance())
                    .unwrap()
                    .encode_unchecked();
                let _ = host.send(&f);
                sim.step_ns(1_000_000);
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
