//! Drive faults, master loss (0x1016/0x6007), heartbeats and a drive that ignores commands.

use super::*;

#[test]
fn a_drive_fault_sends_emcy_ramps_down_and_needs_a_fault_reset_edge() {
    let (mut rig, mut m) = enabled(quiet_cfg(), "idle", setup());
    let v = (5.0 * INCREMENTS_PER_WHEEL_RAD) as i32;
    let both = |cw: Controlword| {
        [
            (n(RIGHT), cw, v),
            (n(LEFT), Controlword::ENABLE_OPERATION, v),
        ]
    };
    for _ in 0..300 {
        m.cycle(&mut rig, PERIOD, &both(Controlword::ENABLE_OPERATION));
    }
    rig.inject_drive_fault(Side::Right, EmcyCode::OVERCURRENT);
    m.cycle(&mut rig, PERIOD, &both(Controlword::ENABLE_OPERATION));
    let (_, e) = *m.emcys.last().unwrap();
    assert_eq!(
        (e.node, e.code, e.register.0),
        (n(RIGHT), EmcyCode::OVERCURRENT, 0x03)
    );
    assert_eq!(rig.side(Side::Right).state, State::FaultReactionActive);
    assert_eq!(rig.side(Side::Right).error_code, 0x2310);
    // Fault reaction 2 (quick-stop ramp, 20 rad/s²): 5 rad/s → 0 in 0.25 s, then fault.
    for _ in 0..260 {
        m.cycle(&mut rig, PERIOD, &both(Controlword::ENABLE_OPERATION));
    }
    assert_eq!(rig.side(Side::Right).state, State::Fault);
    assert!(rig.side(Side::Right).speed_rad_s.abs() < 0.05);
    assert_eq!(m.state(n(RIGHT)), Some(State::Fault));
    // Enable does not clear it; holding bit 7 is one edge only.
    for cw in [0x0F, 0x80, 0x80, 0x80] {
        m.cycle(&mut rig, PERIOD, &both(Controlword(cw)));
    }
    assert_eq!(
        rig.side(Side::Right).state,
        State::SwitchOnDisabled,
        "the edge reset it"
    );
    let (_, reset) = *m.emcys.last().unwrap();
    assert!(reset.is_reset() && reset.register.0 == 0);
    assert_eq!(rig.side(Side::Right).error_code, 0);
    // The sequencer brings it back.
    assert!(m
        .drive_to(&mut rig, PERIOD, &[n(RIGHT)], Goal::OperationEnabled, 20)
        .is_some());
}

#[test]
fn master_loss_stops_the_drives_by_heartbeat_consumer_and_0x6007_within_the_consumer_time() {
    let (mut rig, mut m) = enabled(quiet_cfg(), "idle", setup());
    let v = (6.0 * INCREMENTS_PER_WHEEL_RAD) as i32;
    for _ in 0..400 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, v),
                (n(LEFT), Controlword::ENABLE_OPERATION, v),
            ],
        );
    }
    // The master dies: nothing more from it (SYNC, RPDO, heartbeat).
    rig.set_master_silent(true);
    let died = m.time_ns();
    let mut reacted = None;
    for _ in 0..10_000 {
        rig.step_ns(100_000);
        if reacted.is_none() && rig.side(Side::Right).state != State::OperationEnabled {
            reacted = Some(rig.time_ns());
        }
    }
    let t = (reacted.expect("the drive reacted") - died) as f64 * 1e-3 * 1e-6;
    // Consumer time 300 ms after the last master heartbeat (sent ≤ 100 ms before).
    assert!(t > 0.2 && t <= 0.301, "reaction after {t} s");
    for side in Side::BOTH {
        let s = rig.side(side);
        assert_eq!(
            s.state,
            State::SwitchOnDisabled,
            "0x6007 = 3: quick stop, option 2"
        );
        assert!(
            s.speed_rad_s.abs() < 1e-3,
            "{side:?} still at {}",
            s.speed_rad_s
        );
        assert_eq!(s.nmt, NmtState::PreOperational, "0x1029 = 0");
        assert_eq!(rig.drive(side).counters().abort_connection_reactions, 1);
    }
}

#[test]
fn a_floor_under_the_consumer_time_delays_the_reaction_but_0x1016_reads_what_was_written() {
    let mut cfg = quiet_cfg();
    cfg.min_consumer_ms = 500;
    let (mut rig, mut m) = enabled(cfg, "idle", setup());
    for _ in 0..400 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, 0),
                (n(LEFT), Controlword::ENABLE_OPERATION, 0),
            ],
        );
    }
    assert_eq!(
        m.sdo_read(&mut rig, n(RIGHT), 0x1016, 1).unwrap().to_u32() & 0xFFFF,
        300
    );
    rig.set_master_silent(true);
    let died = m.time_ns();
    let mut reacted = None;
    for _ in 0..10_000 {
        rig.step_ns(100_000);
        if reacted.is_none() && rig.side(Side::Right).state != State::OperationEnabled {
            reacted = Some(rig.time_ns());
        }
    }
    let t = (reacted.expect("the drive reacted") - died) as f64 * 1e-9;
    // 500 ms after the last master heartbeat (sent ≤ 100 ms before the silence).
    assert!(t > 0.4 && t <= 0.501, "reaction after {t} s");
}

#[test]
fn abort_connection_option_1_faults_with_emcy_8130() {
    let s = DriveSetup {
        abort_connection: 1,
        ..setup()
    };
    let (mut rig, mut m) = enabled(quiet_cfg(), "idle", s);
    // Monitoring starts with the first heartbeat after 0x1016 was set (CiA 301).
    assert_eq!(
        rig.drive(Side::Right).core().consumer().state(),
        ergo_canopen::ConsumerState::WaitingForFirst
    );
    m.wait(&mut rig, 150 * MS);
    assert_eq!(
        rig.drive(Side::Right).core().consumer().state(),
        ergo_canopen::ConsumerState::Alive
    );
    m.silent = true;
    for _ in 0..400 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, 0),
                (n(LEFT), Controlword::ENABLE_OPERATION, 0),
            ],
        );
    }
    assert!(matches!(
        rig.side(Side::Right).state,
        State::Fault | State::FaultReactionActive
    ));
    assert!(m
        .emcys
        .iter()
        .any(|(_, e)| e.node == n(RIGHT) && e.code == EmcyCode::HEARTBEAT));
    assert_eq!(rig.side(Side::Right).error_code, 0x8130);
}

#[test]
fn heartbeats_come_at_the_producer_time_and_a_suppressed_node_goes_silent() {
    let (mut rig, mut m) = started(quiet_cfg(), "idle", setup());
    m.heartbeats.clear();
    m.wait(&mut rig, 1000 * MS);
    let count = |m: &Master, node| m.heartbeats.iter().filter(|h| h.1.node == n(node)).count();
    for node in [RIGHT, LEFT, SENSOR] {
        assert!(
            (9..=11).contains(&count(&m, node)),
            "{node}: {}",
            count(&m, node)
        );
    }
    assert!(m
        .heartbeats
        .iter()
        .all(|h| h.1.state == NmtState::Operational));
    assert!(rig.set_heartbeat_suppressed(n(SENSOR), true));
    assert!(!rig.set_heartbeat_suppressed(n(99), true));
    m.heartbeats.clear();
    m.wait(&mut rig, 500 * MS);
    assert_eq!(count(&m, SENSOR), 0);
    assert!(count(&m, RIGHT) >= 4);
}

#[test]
fn a_drive_that_ignores_commands_keeps_reporting_but_does_not_follow() {
    let (mut rig, mut m) = enabled(quiet_cfg(), "idle", setup());
    rig.set_drive_ignores_commands(Side::Left, true);
    let v = (4.0 * INCREMENTS_PER_WHEEL_RAD) as i32;
    for _ in 0..200 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, v),
                (n(LEFT), Controlword::ENABLE_OPERATION, v),
            ],
        );
    }
    assert!((rig.side(Side::Right).speed_rad_s - 4.0).abs() < 0.01);
    assert!(rig.side(Side::Left).speed_rad_s.abs() < 1e-6);
    assert!(m.drive(n(LEFT)).tpdos >= 200, "TPDOs still flow");
    assert!(rig.drive(Side::Left).counters().ignored_commands >= 200);
}
