//! The loop against the mock ergometer (`ergo-sim-hw`) in simulated time: roller
//! tracking, determinism, drive watchdog, simulator-injected faults.

#![allow(clippy::needless_range_loop)]

mod common;

use common::sim::{late_sync_push, SimHarness};
use ergo_can_codec::Side;
use ergo_rt_loop::{fault, LoopCommand, LoopConfig, LoopState, SafetyLimits};
use ergo_sim_hw::Scenario;

#[test]
fn rollers_track_the_model_within_2_percent_rms() {
    let mut h = SimHarness::new(LoopConfig::default(), late_sync_push(), "", 16);
    h.boot_and_start();
    // Offsets captured at rest match the simulator's sensor offsets.
    let off = h.ctl.moment_offsets_nm();
    assert!(
        (off[0] - 0.20).abs() < 0.05 && (off[1] + 0.15).abs() < 0.05,
        "{off:?}"
    );
    let (mut se, mut sm, mut n) = (0.0, 0.0, 0u64);
    let mut vmax = 0.0f64;
    for _ in 0..(10 * 2000) {
        h.step();
        let s = *h.ctl.last_sample();
        let meas = h.sim.speeds();
        for i in 0..2 {
            let e = meas[i] - s.model_wheel_speed_rad_s[i];
            se += e * e;
            sm += s.model_wheel_speed_rad_s[i] * s.model_wheel_speed_rad_s[i];
            vmax = vmax.max(s.model_wheel_speed_rad_s[i].abs());
        }
        n += 1;
    }
    assert_eq!(h.state(), LoopState::Running, "{:#x}", h.ctl.fault_flags());
    let rms_err = (se / (2 * n) as f64).sqrt();
    let rms_model = (sm / (2 * n) as f64).sqrt();
    let rel = rms_err / rms_model;
    println!(
        "closed loop, 10 s sync-push at 2 kHz: RMS(roller - model) = {rms_err:.4} rad/s, \
         RMS(model) = {rms_model:.3} rad/s, relative {:.3} %, peak model speed {vmax:.2} rad/s",
        100.0 * rel
    );
    assert!(vmax > 2.0, "the user got going");
    assert!(
        rel < 0.02,
        "relative RMS tracking error {:.2} %",
        100.0 * rel
    );
}

#[test]
fn the_same_scenario_twice_gives_bit_identical_telemetry() {
    fn run() -> Vec<ergo_rt_loop::TelemetrySample> {
        // A push scenario with a status dropout (safe stop, latched fault), a reset and
        // a restart: every path of the state machine.
        let mut h = SimHarness::new(
            LoopConfig::default(),
            late_sync_push(),
            "at=3s drop-status=25ms",
            12_000,
        );
        h.boot_and_start();
        h.run_until(8000, |h| h.state() == LoopState::Fault)
            .unwrap();
        h.run(100);
        h.command(LoopCommand::ResetFault);
        h.run_until(4000, |h| h.state() == LoopState::Ready)
            .unwrap();
        h.command(LoopCommand::Start);
        h.run(2000);
        h.ctl.sink().samples()
    }
    let a = run();
    let b = run();
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 8000);
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(x.bit_eq(y), "cycle {k} differs:\n{x:?}\n{y:?}");
    }
    // And it did something: it ran, faulted, and ran again.
    assert!(a.iter().any(|s| s.fault_flags & fault::STATUS_STALE != 0));
    assert_eq!(a.last().unwrap().state, LoopState::Running.code());
}

#[test]
fn status_dropout_in_the_simulator_safe_stops_within_20ms() {
    let mut h = SimHarness::new(
        LoopConfig::default(),
        late_sync_push(),
        "at=3s drop-status=100ms",
        16,
    );
    h.boot_and_start();
    let n = h
        .run_until(20_000, |h| h.state() != LoopState::Running)
        .unwrap();
    let t_detect = h.ctl.last_sample().time_ns;
    assert_eq!(h.state(), LoopState::SafeStop);
    assert_eq!(h.ctl.fault_flags(), fault::STATUS_STALE);
    // Dropout starts at 3 s simulated; the last frame before it was sent at or before
    // 3 s and read one cycle later; detection 20 ms after that frame.
    let ms_after = (t_detect as f64 * 1e-6) - 3000.0;
    assert!(
        ms_after > 19.0 && ms_after <= 21.0,
        "detected {ms_after} ms after the dropout ({n})"
    );
    h.run_until(4000, |h| h.state() == LoopState::Fault)
        .unwrap();
}

#[test]
fn simulator_drive_fault_is_an_emergency_stop() {
    let mut h = SimHarness::new(
        LoopConfig::default(),
        late_sync_push(),
        "at=2s drive-fault-left",
        16,
    );
    h.boot_and_start();
    h.run_until(10_000, |h| h.state() != LoopState::Running)
        .unwrap();
    assert_eq!(h.state(), LoopState::Fault);
    assert_ne!(h.ctl.fault_flags() & fault::DRIVE_FAULT, 0);
    assert_eq!(h.ctl.last_sample().command_rad_s, [0.0, 0.0]);
    // Reset clears the drive (fault-reset edge) and the loop gets back to Ready.
    h.run(200);
    h.command(LoopCommand::ResetFault);
    h.run_until(6000, |h| h.state() == LoopState::Ready)
        .unwrap_or_else(|| panic!("{:?}", h.ctl));
}

#[test]
fn a_dead_loop_is_stopped_by_the_drive_watchdog_it_configured() {
    let cfg = LoopConfig {
        safety: SafetyLimits {
            drive_watchdog_ms: 30,
            ..SafetyLimits::default()
        },
        ..LoopConfig::default()
    };
    let mut h = SimHarness::new(cfg, late_sync_push(), "", 16);
    h.boot_and_start();
    // The loop configured the drives (simulator default is 50 ms).
    assert_eq!(h.sim.drive(Side::Right).settings().watchdog_ms, 30);
    assert_eq!(h.sim.drive(Side::Left).settings().watchdog_ms, 30);
    h.run(2 * 2000 + 1000);
    let v = h.sim.speeds();
    assert!(v[0] > 1.0, "{v:?}");
    // The daemon dies: no more cycles; the simulator keeps running.
    let died_ns = h.sim.time_ns();
    for _ in 0..(2 * 2000) {
        h.sim.step_ns(500_000);
    }
    for side in [Side::Right, Side::Left] {
        let d = h.sim.drive(side);
        assert_eq!(d.watchdog_trips(), 1);
        let trip = d.watchdog_trip_ns().unwrap() - died_ns;
        assert!(
            (29_000_000..=32_000_000).contains(&trip),
            "tripped {trip} ns after death"
        );
    }
    let v = h.sim.speeds();
    assert!(
        v[0].abs() < 0.05 && v[1].abs() < 0.05,
        "rollers stopped: {v:?}"
    );
}

#[test]
fn idle_user_never_moves_the_rollers() {
    let mut h = SimHarness::new(LoopConfig::default(), Scenario::Idle, "", 16);
    h.boot_and_start();
    h.run(4000);
    let s = *h.ctl.last_sample();
    assert_eq!(h.state(), LoopState::Running);
    // Sensor noise after offset removal is below the model's static friction: it
    // stays (nearly) at rest.
    assert!(
        s.command_rad_s[0].abs() < 0.05 && s.command_rad_s[1].abs() < 0.05,
        "{s:?}"
    );
}

#[test]
fn short_corrupt_replayed_duplicated_bursts_are_rejected_counted_and_tolerated() {
    let mut h = SimHarness::new(
        LoopConfig::default(),
        late_sync_push(),
        "at=2s corrupt-status-right=2ms; at=2.5s replay-status-left=2ms; \
         at=3s duplicate-status=2ms; at=3.5s out-of-range-status-right=2ms",
        16,
    );
    h.boot_and_start();
    let mut worst = 0.0f64;
    for _ in 0..(4 * 2000) {
        h.step();
        let s = *h.ctl.last_sample();
        for i in 0..2 {
            worst = worst.max((s.wheel_speed_rad_s[i] - h.sim.speeds()[i]).abs());
        }
    }
    let s = *h.ctl.last_sample();
    assert_eq!(h.state(), LoopState::Running, "{:#x}", s.fault_flags);
    // 2 ms at 2 kHz = 4 frames per side and burst.
    assert!(
        s.rx_decode_errors >= 6,
        "corrupt + out-of-range: {}",
        s.rx_decode_errors
    );
    assert!(
        s.rx_counter_errors >= 6,
        "replayed + duplicated: {}",
        s.rx_counter_errors
    );
    // No rejected frame ever reached the measured speed.
    assert!(worst < 0.2, "measured speed deviated by {worst} rad/s");
}

#[test]
fn a_long_corruption_burst_latches_the_decode_fault_before_the_status_timeout() {
    let mut h = SimHarness::new(
        LoopConfig::default(),
        late_sync_push(),
        "at=2s corrupt-status=100ms",
        16,
    );
    h.boot_and_start();
    h.run_until(10_000, |h| h.state() != LoopState::Running)
        .unwrap();
    let t_ms = h.ctl.last_sample().time_ns as f64 * 1e-6 - 2000.0;
    assert_eq!(h.ctl.fault_flags(), fault::DECODE_ERRORS);
    // Two corrupt frames per cycle: the 21st error arrives ~5.5 ms into the burst.
    assert!(t_ms > 4.0 && t_ms < 8.0, "{t_ms} ms");
    h.run_until(4000, |h| h.state() == LoopState::Fault)
        .unwrap();
}

#[test]
fn simulator_moment_saturation_latches_a_fault() {
    // The threshold must match the sensor's range: the simulated sensor rails at
    // 150 N·m (sim-hw RollerParams::moment_range_nm), as does the loop's default.
    let cfg = LoopConfig::default();
    assert_eq!(cfg.safety.moment_saturation_nm, 150.0);
    let mut h = SimHarness::new(
        cfg,
        late_sync_push(),
        "at=2s moment-saturate-right=10ms",
        16,
    );
    h.boot_and_start();
    h.run_until(10_000, |h| h.state() != LoopState::Running)
        .unwrap();
    assert_eq!(h.ctl.fault_flags(), fault::MOMENT_SATURATION);
    assert_eq!(h.state(), LoopState::SafeStop);
}
