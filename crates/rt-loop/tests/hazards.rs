//! The hazards of the safety pass (issue 8): each one makes the rig move the person by
//! itself, or hides that it does, on the loop before the pass. Each test injects the
//! hazard into the simulated ergometer (`ergo-sim-hw` fault keys) and checks that the
//! loop detects it within its bound and reacts. Simulated time, lock-step: the times
//! are exact.

#![allow(clippy::needless_range_loop)]

mod common;

use common::sim::SimHarness;
use ergo_rt_loop::{fault, CalibrationStatus, LoopCommand, LoopConfig, LoopState, WaitPhase};
use ergo_sim_hw::{FaultScript, PushParams, Scenario};

const DT_MS: f64 = 0.5;

/// Pushes towards 1.5 m/s (5 rad/s at the wheel) from the start of the user's time (after
/// the rig builder's settling delay).
fn brisk_pushes() -> Scenario {
    Scenario::SyncPush(PushParams {
        start_s: 0.0,
        target_speed_m_s: 1.5,
        ..PushParams::default()
    })
}

/// Boots, starts and runs until the right wheel turns faster than `rad_s`.
fn rolling_at(rad_s: f64) -> SimHarness {
    let mut h = SimHarness::new(LoopConfig::default(), brisk_pushes(), "", 16);
    h.boot_and_start();
    h.run_until(40_000, |h| h.sim.speeds()[0] > rad_s)
        .unwrap_or_else(|| panic!("never reached {rad_s} rad/s: {:?}", h.sim.speeds()));
    assert_eq!(h.state(), LoopState::Running);
    h
}

/// Injects `fault` (an ergo-sim-hw fault item without `at=`) now; cycles until the loop
/// leaves Running; returns the detection time in ms.
fn inject_and_time(h: &mut SimHarness, fault: &str) -> f64 {
    let t_s = h.sim.time_ns() as f64 * 1e-9;
    h.sim
        .add_faults(&FaultScript::parse(&format!("at={t_s}s {fault}")).unwrap());
    let n = h
        .run_until(4000, |h| h.state() != LoopState::Running)
        .unwrap_or_else(|| panic!("{fault}: not detected in 2 s ({:?})", h.ctl));
    n as f64 * DT_MS
}

#[test]
fn a_frozen_encoder_on_a_wheel_rolling_at_5_rad_s_is_detected_within_100_ms() {
    let mut h = rolling_at(5.0);
    let ms = inject_and_time(&mut h, "stuck-encoder-right=4s");
    assert_eq!(h.ctl.fault_flags(), fault::FOLLOWING_ERROR);
    // The drive can no longer be trusted: emergency (quick stop), not a ramp it
    // might not follow.
    assert_eq!(h.state(), LoopState::Fault);
    println!("frozen encoder at 5 rad/s: detected after {ms} ms");
    assert!(ms <= 100.0, "{ms} ms");
}

#[test]
fn a_drive_that_holds_its_speed_while_the_command_moves_away_is_caught_once_the_error_leaves_the_window(
) {
    let mut h = rolling_at(5.0);
    let t_s = h.sim.time_ns() as f64 * 1e-9;
    h.sim
        .add_faults(&FaultScript::parse(&format!("at={t_s}s ignore-commands-right=4s")).unwrap());
    let window = h.ctl.config().safety.following_error_window_rad_s;
    // What the assessor compares: this cycle's measured speed with the command sent
    // in the previous cycle (the one the drive had).
    let mut commanded = h.ctl.last_sample().command_rad_s[0];
    let mut outside_since = None;
    for k in 0..20_000u64 {
        h.step();
        let s = *h.ctl.last_sample();
        if (s.wheel_speed_rad_s[0] - commanded).abs() > window {
            outside_since.get_or_insert(k);
        } else {
            outside_since = None;
        }
        commanded = s.command_rad_s[0];
        if h.state() != LoopState::Running {
            let k0 = outside_since.expect("detected before the error left the window");
            let ms = (k - k0) as f64 * DT_MS;
            println!("drive ignoring commands: detected {ms} ms after leaving the window");
            assert_eq!(h.ctl.fault_flags(), fault::FOLLOWING_ERROR);
            // 50 ms of following error (the cycle that trips is the 101st outside).
            assert!(ms <= 50.0, "{ms} ms");
            return;
        }
    }
    panic!("a drive ignoring its commands was never detected");
}

#[test]
fn a_moment_sensor_frozen_while_running_is_detected_within_200_ms() {
    let mut h = rolling_at(3.0);
    let ms = inject_and_time(&mut h, "stuck-moment-left=2s");
    assert_eq!(h.ctl.fault_flags(), fault::MOMENT_STUCK);
    // The drives are fine; the user just cannot brake: a ramp.
    assert_eq!(h.state(), LoopState::SafeStop);
    println!("frozen moment sensor: detected after {ms} ms");
    assert!(ms <= 200.0, "{ms} ms");
}

#[test]
fn a_hand_holding_a_rim_during_calibration_is_not_taken_for_the_zero() {
    // 15 N·m on the right rim from power-up for 3 s, nobody pushing afterwards.
    let mut h = SimHarness::new(
        LoopConfig::default(),
        Scenario::Idle,
        "at=0s hands-on-right=15 for=3s",
        16,
    );
    h.run_until(2000, |h| h.ctl.wait_phase() == WaitPhase::Calibrate)
        .unwrap();
    // While the hand is on, the loop keeps calibrating and says why.
    h.run_until(5000, |h| {
        h.ctl.sequencer().calibration_status() == CalibrationStatus::HandsOnRims
    })
    .expect("hands on the rims reported");
    assert_eq!(
        h.ctl.last_sample().calibration_status,
        CalibrationStatus::HandsOnRims.code()
    );
    while h.sim.time_ns() < 3_000_000_000 {
        h.step();
        assert_ne!(
            h.state(),
            LoopState::Ready,
            "a zero made by a hand was accepted"
        );
    }
    // Hand gone: a quiet zero in the reference band, then Ready.
    h.run_until(4000, |h| h.state() == LoopState::Ready)
        .expect("calibrates once the hand left");
    let off = h.ctl.moment_offsets_nm();
    assert!((off[0] - 0.20).abs() < 0.05, "{off:?}");
    assert_eq!(h.ctl.fault_flags(), 0);
    // And nothing moves by itself.
    h.command(LoopCommand::Start);
    h.run(5 * 2000);
    let v = h.sim.speeds();
    assert!(
        v[0].abs() < 0.05 && v[1].abs() < 0.05,
        "rollers moved: {v:?}"
    );
}

#[test]
fn a_hand_that_never_lets_go_latches_the_calibration_fault_at_the_timeout() {
    let cfg = LoopConfig {
        safety: ergo_rt_loop::SafetyLimits {
            calibration_timeout_s: 2.0,
            ..Default::default()
        },
        ..LoopConfig::default()
    };
    let mut h = SimHarness::new(cfg, Scenario::Idle, "at=0s hands-on-left=12 for=60s", 16);
    let n = h
        .run_until(10_000, |h| h.state() == LoopState::Fault)
        .expect("gives up");
    assert_eq!(h.ctl.fault_flags(), fault::CALIBRATION);
    // Configure + enable, then the 2 s timeout.
    assert!((4000..4200).contains(&n), "{n} cycles");
}

#[test]
fn a_hand_on_a_rim_during_the_recalibration_after_a_reset_is_not_taken_for_the_zero() {
    let mut h = SimHarness::new(LoopConfig::default(), Scenario::Idle, "", 16);
    h.boot_and_start();
    h.run(1000);
    // A drive fault; the operator resets while the user rests a hand on the left rim.
    let t_s = h.sim.time_ns() as f64 * 1e-9;
    h.sim.add_faults(
        &FaultScript::parse(&format!(
            "at={t_s}s drive-fault-left; at={t_s}s hands-on-left=-9 for=2s"
        ))
        .unwrap(),
    );
    h.run_until(100, |h| h.state() == LoopState::Fault).unwrap();
    h.run(10);
    h.command(LoopCommand::ResetFault);
    while h.sim.time_ns() < ((t_s + 2.0) * 1e9) as u64 {
        h.step();
        assert_ne!(
            h.state(),
            LoopState::Ready,
            "a zero made by a hand was accepted"
        );
    }
    h.run_until(4000, |h| h.state() == LoopState::Ready)
        .unwrap();
    let off = h.ctl.moment_offsets_nm();
    assert!((off[1] + 0.15).abs() < 0.05, "{off:?}");
}

#[test]
fn a_short_status_dropout_is_tolerated_and_never_read_as_a_speed_jump() {
    // 4 ms without status frames (8 lost per side): the first frames after it carry
    // alive counters from "behind" (16-step counter), the checker re-synchronises,
    // and the next in-sequence frame spans 12 loop cycles of motion.
    let mut h = rolling_at(4.0);
    let t_s = h.sim.time_ns() as f64 * 1e-9;
    h.sim
        .add_faults(&FaultScript::parse(&format!("at={t_s}s drop-status=4ms")).unwrap());
    let mut worst = 0.0f64;
    for _ in 0..400 {
        h.step();
        let s = *h.ctl.last_sample();
        for i in 0..2 {
            worst = worst.max((s.wheel_speed_rad_s[i] - h.sim.speeds()[i]).abs());
        }
    }
    assert_eq!(h.state(), LoopState::Running, "{:#x}", h.ctl.fault_flags());
    assert!(worst < 0.2, "measured speed jumped by {worst} rad/s");
}
