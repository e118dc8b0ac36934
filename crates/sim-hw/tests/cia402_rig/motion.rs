//! Cyclic tracking on SYNC, velocity limits, profile ramps and quick stop.

use super::*;

#[test]
fn the_drive_tracks_a_cyclic_target_on_sync_with_the_roller_physics() {
    let (mut rig, mut m) = enabled(quiet_cfg(), "idle", setup());
    let target = |t: f64| 3.0 * (core::f64::consts::TAU * 0.5 * t).sin();
    let mut worst: f64 = 0.0;
    let t0 = m.time_ns();
    for k in 0..3000 {
        let t = k as f64 * 1e-3;
        let v = (target(t) * INCREMENTS_PER_WHEEL_RAD).round() as i32;
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, v),
                (n(LEFT), Controlword::ENABLE_OPERATION, -v),
            ],
        );
        if k > 100 {
            // The target of cycle k acts at SYNC k; 1 ms later the 100 Hz loop follows
            // within a few per cent of the amplitude.
            let e = rig.side(Side::Right).speed_rad_s - target(t);
            worst = worst.max(e.abs());
            assert!(
                (rig.side(Side::Left).speed_rad_s + rig.side(Side::Right).speed_rad_s).abs() < 1e-9
            );
        }
    }
    assert!(worst < 0.2, "worst tracking error {worst} rad/s");
    // The master's view (velocity actual, position actual) agrees with the rig.
    let fb = m.drive(n(RIGHT));
    assert!(fb.tpdos >= 3000, "{}", fb.tpdos);
    assert_eq!(m.time_ns() - t0, 3000 * PERIOD);
    let v = fb.velocity as f64 / INCREMENTS_PER_WHEEL_RAD;
    assert!((v - rig.side(Side::Right).speed_rad_s).abs() < 0.05, "{v}");
    let pos = fb.position as f64 / INCREMENTS_PER_WHEEL_RAD;
    assert!(
        (pos - rig.side(Side::Right).angle_rad).abs() < 0.01,
        "{pos}"
    );
}

#[test]
fn targets_beyond_the_max_profile_velocity_are_limited_and_flagged() {
    let (mut rig, mut m) = enabled(quiet_cfg(), "idle", setup());
    let big = (30.0 * INCREMENTS_PER_WHEEL_RAD) as i32;
    for _ in 0..500 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, big),
                (n(LEFT), Controlword::ENABLE_OPERATION, 0),
            ],
        );
    }
    let s = rig.side(Side::Right);
    assert!((s.speed_rad_s - 15.0).abs() < 0.05, "{}", s.speed_rad_s);
    assert!(s
        .statusword
        .has(ergo_canopen::cia402::Statusword::INTERNAL_LIMIT));
}

#[test]
fn profile_velocity_ramps_with_the_profile_acceleration() {
    let s = DriveSetup {
        mode: Mode::ProfileVelocity,
        ..setup()
    };
    let (mut rig, mut m) = enabled(quiet_cfg(), "idle", s);
    // 0x6083 default: 20 rad/s² → 10 rad/s after 0.5 s.
    let v = (10.0 * INCREMENTS_PER_WHEEL_RAD) as i32;
    for _ in 0..250 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, v),
                (n(LEFT), Controlword::ENABLE_OPERATION, 0),
            ],
        );
    }
    let half = rig.side(Side::Right).setpoint_rad_s;
    assert!((half - 5.0).abs() < 0.05, "{half}");
    for _ in 0..400 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, v),
                (n(LEFT), Controlword::ENABLE_OPERATION, 0),
            ],
        );
    }
    assert!((rig.side(Side::Right).speed_rad_s - 10.0).abs() < 0.02);
    assert!(rig
        .side(Side::Right)
        .statusword
        .has(ergo_canopen::cia402::Statusword::TARGET_REACHED));
}

#[test]
fn quick_stop_decelerates_at_the_configured_0x6085_and_ends_switch_on_disabled() {
    let (mut rig, mut m) = enabled(quiet_cfg(), "idle", setup());
    let v = (8.0 * INCREMENTS_PER_WHEEL_RAD) as i32;
    for _ in 0..300 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, v),
                (n(LEFT), Controlword::ENABLE_OPERATION, v),
            ],
        );
    }
    assert!((rig.side(Side::Right).speed_rad_s - 8.0).abs() < 0.01);
    let t_qs = m.time_ns();
    let mut stopped_at = None;
    for _ in 0..1000 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::QUICK_STOP, v),
                (n(LEFT), Controlword::ENABLE_OPERATION, v),
            ],
        );
        if stopped_at.is_none() && rig.side(Side::Right).speed_rad_s.abs() < 1e-3 {
            stopped_at = Some(m.time_ns());
        }
    }
    // 8 rad/s at 20 rad/s² = 0.4 s (+ one cycle until the SYNC applies the command).
    let t = (stopped_at.unwrap() - t_qs) as f64 * 1e-9;
    assert!((t - 0.4).abs() < 0.01, "stopped after {t} s");
    assert_eq!(
        rig.side(Side::Right).state,
        State::SwitchOnDisabled,
        "option 2 ends disabled"
    );
    assert_eq!(rig.side(Side::Left).state, State::OperationEnabled);
    assert!((rig.side(Side::Left).speed_rad_s - 8.0).abs() < 0.01);
}

#[test]
fn quick_stop_option_6_stays_in_quick_stop_and_may_be_re_enabled() {
    let s = DriveSetup {
        quick_stop_option: 6,
        ..setup()
    };
    let (mut rig, mut m) = enabled(quiet_cfg(), "idle", s);
    for _ in 0..300 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::QUICK_STOP, 0),
                (n(LEFT), Controlword::ENABLE_OPERATION, 0),
            ],
        );
    }
    assert_eq!(rig.side(Side::Right).state, State::QuickStopActive);
    m.cycle(
        &mut rig,
        PERIOD,
        &[(n(RIGHT), Controlword::ENABLE_OPERATION, 0)],
    );
    m.cycle(
        &mut rig,
        PERIOD,
        &[(n(RIGHT), Controlword::ENABLE_OPERATION, 0)],
    );
    assert_eq!(rig.drive(Side::Right).last_transition().unwrap().number, 16);
}
