//! The whole loop over the CiA 402 profile against the simulated drives and moment
//! sensor, in simulated time: start-up, tracking, the fault paths (heartbeat loss,
//! EMCY, a dead ergod), the state machine.

mod common;

use common::cia402::{late_sync_push, loop_config, started, Cia402Harness};
use ergo_can_codec::Side;
use ergo_canopen::cia402::State;
use ergo_canopen::{EmcyCode, NodeId};
use ergo_rt_loop::{fault, Cia402Config, LoopCommand, LoopState, RollerIo, StartupError};
use ergo_sim_hw::Scenario;

fn n(v: u8) -> NodeId {
    NodeId::new(v).unwrap()
}

#[test]
fn start_up_configures_both_drives_and_the_sensor_and_leaves_them_operational_and_disabled() {
    let lc = loop_config();
    let (rig, io, rep) = started(&lc, Cia402Config::default(), Scenario::Idle).unwrap();
    println!(
        "start-up: {:.1} ms simulated, {} SDO transfers, {} frames sent, {} received",
        rep.elapsed_ns as f64 * 1e-6,
        rep.sdo_transfers,
        rep.frames_sent,
        rep.frames_received
    );
    for side in Side::BOTH {
        let v = rig.side(side);
        assert_eq!(v.nmt, ergo_canopen::NmtState::Operational);
        assert_eq!(v.state, State::SwitchOnDisabled);
        let od = &rig.drive(side).core().od;
        assert_eq!(od.value(0x6060, 0), 9, "mode CSV");
        assert_eq!(od.value(0x6007, 0), 3, "abort connection: quick stop");
        assert_eq!(
            od.value(0x1016, 1),
            (0x7F << 16) | 50,
            "consumer watches ergod"
        );
    }
    assert_eq!(rep.increments_per_wheel_rev, 245_760.0);
    // Boot (5 ms), ~40 SDO transfers of a few 100 µs polls, then the first operational
    // heartbeats (100 ms producer time).
    assert!(rep.sdo_transfers >= 40, "{rep:?}");
    assert!(rep.elapsed_ns < 500_000_000, "{rep:?}");
    assert_eq!(io.counters().tx_errors, 0);
}

#[test]
fn start_up_refuses_a_drive_whose_factor_group_differs_from_the_configuration() {
    let lc = loop_config();
    let mut cfg = Cia402Config::default();
    cfg.scaling.gear_motor_revolutions = 12;
    let err = started(&lc, cfg, Scenario::Idle).unwrap_err();
    assert_eq!(
        err,
        StartupError::Mismatch {
            node: 1,
            index: 0x6091,
            sub: 1,
            expected: 12,
            read: 10
        }
    );
    assert!(err.to_string().contains("0x6091:1"), "{err}");
}

#[test]
fn start_up_names_a_node_that_never_answers() {
    let lc = loop_config();
    let cfg = Cia402Config {
        drive_nodes: [n(1), n(9)],
        boot_timeout_ms: 200,
        ..Cia402Config::default()
    };
    // The rig has its drives at 1 and 2: nobody answers at 9.
    let (hosts, mut rig) = ergo_rig::cia402_simulator(
        &Cia402Config::default(),
        &lc,
        common::geometry(),
        false,
        ergo_can_codec::busload::BusTiming::CLASSIC_1M,
        Scenario::Idle,
    )
    .unwrap();
    let mut io = ergo_rt_loop::Cia402Io::new(hosts, cfg, &lc, false).unwrap();
    let err = io.start_up(&mut |ns| rig.step_ns(ns)).unwrap_err();
    assert_eq!(
        err,
        StartupError::NoAnswer {
            node: 9,
            timeout_ms: 200
        }
    );
}

#[test]
fn the_loop_enables_calibrates_and_tracks_the_model_within_the_following_window() {
    let mut h = Cia402Harness::new(loop_config(), late_sync_push());
    h.boot_and_start();
    let mut sq = 0.0;
    let mut max_err: f64 = 0.0;
    let mut samples = 0u32;
    let mut peak_speed: f64 = 0.0;
    let mut prev_cmd = [0.0; 2];
    for _ in 0..6000 {
        h.step();
        assert_eq!(h.state(), LoopState::Running, "{:?}", h.ctl);
        // The drive follows the command of the previous cycle (sent before that SYNC).
        let speeds = h.rig.speeds();
        for i in 0..2 {
            let e = speeds[i] - prev_cmd[i];
            sq += e * e;
            max_err = max_err.max(e.abs());
            samples += 1;
            peak_speed = peak_speed.max(speeds[i].abs());
        }
        prev_cmd = h.ctl.last_sample().command_rad_s;
    }
    let rms = (sq / samples as f64).sqrt();
    let frames = h.ctl.io().counters();
    println!(
        "tracking over 6 s of pushes: rms {:.4} rad/s, max {:.4} rad/s, peak speed {:.2} rad/s; \
         frames per cycle: {:.2} sent, {:.2} received",
        rms,
        max_err,
        peak_speed,
        frames.tx_frames as f64 / h.k as f64,
        frames.rx_frames as f64 / h.k as f64
    );
    assert!(peak_speed > 1.0, "the user pushed: {peak_speed}");
    assert!(
        max_err < 0.5,
        "within the following-error window: {max_err}"
    );
    assert_eq!(h.ctl.fault_flags(), 0);
    for side in Side::BOTH {
        assert_eq!(h.rig.drive(side).counters().refused_commands, 0);
    }
}

#[test]
fn a_drive_heartbeat_loss_is_a_drive_fault_and_both_drives_stop() {
    let mut h = Cia402Harness::new(loop_config(), late_sync_push());
    h.boot_and_start();
    h.run(3000);
    assert!(
        h.rig.speeds()[0].abs() > 0.5,
        "moving: {:?}",
        h.rig.speeds()
    );
    assert!(h.rig.set_heartbeat_suppressed(n(1), true));
    // Producer time 100 ms, ergod's consumer 3 × that.
    let cycles = h
        .run_until(400, |h| h.ctl.fault_flags() & fault::DRIVE_FAULT != 0)
        .expect("drive fault latched");
    println!("heartbeat loss detected after {cycles} ms");
    assert!((200..=301).contains(&cycles), "{cycles}");
    h.run(1500);
    assert_eq!(h.state(), LoopState::Fault);
    for side in Side::BOTH {
        let v = h.rig.side(side);
        assert_eq!(v.state, State::QuickStopActive, "{side:?}");
        assert!(v.speed_rad_s.abs() < 0.05, "{side:?} held at rest: {v:?}");
    }
}

#[test]
fn an_emcy_is_a_drive_fault_and_a_fault_reset_brings_the_drives_back() {
    // Nobody pushes: a faulted drive's power stage is off and would let a pushed
    // roller spin freely (the simulator's physics), which is not what this tests.
    let mut h = Cia402Harness::new(loop_config(), Scenario::Idle);
    h.boot_and_start();
    h.run(300);
    h.rig.inject_drive_fault(Side::Left, EmcyCode(0x2310));
    let cycles = h
        .run_until(10, |h| h.ctl.fault_flags() & fault::DRIVE_FAULT != 0)
        .expect("drive fault latched");
    assert!(cycles <= 3, "EMCY seen the next cycle: {cycles}");
    assert_eq!(h.ctl.io().last_emcy(1), 0x2310);
    h.run(2000);
    assert_eq!(h.state(), LoopState::Fault);
    assert_eq!(h.rig.side(Side::Left).state, State::Fault);
    // The healthy drive is held at rest by its quick stop (option 6); the faulted one
    // has its power stage off.
    let right = h.rig.side(Side::Right);
    assert_eq!(right.state, State::QuickStopActive);
    assert!(right.speed_rad_s.abs() < 0.05, "{right:?}");
    // Reset: the fault-reset edge takes the drive out of Fault, the loop re-enables
    // and calibrates, and the illegal-transition counter of the drives stays at 0.
    h.command(LoopCommand::ResetFault);
    h.run_until(5000, |h| h.state() == LoopState::Ready)
        .unwrap_or_else(|| panic!("back to Ready: {:?} {:?}", h.ctl, h.rig.side(Side::Left)));
    assert_eq!(h.rig.side(Side::Left).state, State::OperationEnabled);
    for side in Side::BOTH {
        assert_eq!(h.rig.drive(side).counters().refused_commands, 0, "{side:?}");
    }
}

#[test]
fn when_ergod_dies_the_drives_stop_by_their_heartbeat_consumer_and_0x6007() {
    let mut h = Cia402Harness::new(loop_config(), late_sync_push());
    h.boot_and_start();
    h.run(3000);
    let moving = h.rig.speeds();
    assert!(moving[0].abs() > 0.5, "{moving:?}");
    // The loop stops cycling: no RPDO, no SYNC, no heartbeat from ergod.
    h.loop_alive = false;
    let consumer_ms = h.ctl.config().safety.drive_watchdog_ms as u64;
    let t = h
        .run_until(1000, |h| {
            Side::BOTH
                .iter()
                .all(|&s| h.rig.drive(s).counters().abort_connection_reactions > 0)
        })
        .expect("both drives reacted");
    println!("0x6007 reaction {t} ms after ergod's last cycle (consumer time {consumer_ms} ms)");
    assert!(t <= consumer_ms + 2, "{t}");
    h.run(1500);
    for side in Side::BOTH {
        let v = h.rig.side(side);
        assert!(v.speed_rad_s.abs() < 0.05, "{side:?} held at rest: {v:?}");
        assert_eq!(v.state, State::QuickStopActive, "{side:?}");
    }
}

#[test]
fn a_cut_cable_between_ergod_and_the_drives_is_detected_within_the_status_timeout() {
    let mut h = Cia402Harness::new(loop_config(), late_sync_push());
    h.boot_and_start();
    h.run(500);
    // Nothing ergod sends reaches the nodes: no SYNC, so no TPDOs either.
    h.rig.set_master_silent(true);
    let cycles = h
        .run_until(200, |h| h.ctl.fault_flags() != 0)
        .expect("fault latched");
    let f = h.ctl.fault_flags();
    assert!(f & fault::STATUS_STALE != 0, "{}", fault::list(f));
    assert!(cycles <= 22, "status timeout 20 ms: {cycles}");
    println!("master cut off: fault {} after {cycles} ms", fault::list(f));
}

#[test]
fn another_master_commanding_our_drives_is_a_foreign_master_fault() {
    let mut h = Cia402Harness::new(loop_config(), Scenario::Idle);
    h.boot_and_start();
    h.run(100);
    // An RPDO to drive 1 that ergod did not send.
    let f = ergo_can_codec::CanFrame::new(0x201, &[0x0F, 0, 0, 0, 0, 0]).unwrap();
    h.ctl.io_mut().buses_mut()[0].inject.push_back(f);
    h.step();
    assert!(
        h.ctl.fault_flags() & fault::FOREIGN_MASTER != 0,
        "{}",
        fault::list(h.ctl.fault_flags())
    );
}

#[test]
fn a_statusword_outside_operation_enabled_while_running_is_a_drive_fault() {
    let mut h = Cia402Harness::new(loop_config(), Scenario::Idle);
    h.boot_and_start();
    h.run(100);
    // Drive 1 reports "switched on" (0x0233) while the loop relies on it.
    let f = ergo_can_codec::CanFrame::new(0x181, &[0x33, 0x02]).unwrap();
    h.ctl.io_mut().buses_mut()[0].inject.push_back(f);
    h.step();
    assert_eq!(
        h.ctl.fault_flags(),
        fault::DRIVE_FAULT,
        "{}",
        fault::list(h.ctl.fault_flags())
    );
}

#[test]
fn a_pdo_of_the_wrong_length_is_a_decode_error_not_a_measurement() {
    let mut h = Cia402Harness::new(loop_config(), Scenario::Idle);
    h.boot_and_start();
    h.run(100);
    let before = h.ctl.io().counters().rx_decode_errors;
    let f = ergo_can_codec::CanFrame::new(0x281, &[1, 2, 3]).unwrap();
    h.ctl.io_mut().buses_mut()[0].inject.push_back(f);
    h.step();
    assert_eq!(h.ctl.io().counters().rx_decode_errors, before + 1);
    assert_eq!(h.state(), LoopState::Running);
}

fn per_side() -> Cia402Config {
    Cia402Config {
        buses: ergo_rt_loop::BusLayout::PerSide,
        sensors: ergo_rt_loop::MomentSensors::PerSide([n(0x10), n(0x11)]),
        ..Cia402Config::default()
    }
}

fn tracks_at_2_khz(cfg: Cia402Config, fd: bool) -> (f64, f64) {
    let lc = ergo_rt_loop::LoopConfig::default();
    assert_eq!(lc.rate_hz, 2000);
    let mut h = Cia402Harness::with(lc, cfg, late_sync_push(), fd);
    h.boot_and_start();
    let mut max_err: f64 = 0.0;
    let mut peak: f64 = 0.0;
    let mut prev = [0.0; 2];
    for _ in 0..12_000 {
        h.step();
        assert_eq!(
            h.state(),
            LoopState::Running,
            "{}",
            fault::list(h.ctl.fault_flags())
        );
        let v = h.rig.speeds();
        for i in 0..2 {
            max_err = max_err.max((v[i] - prev[i]).abs());
            peak = peak.max(v[i].abs());
        }
        prev = h.ctl.last_sample().command_rad_s;
    }
    let loads: Vec<String> = (0..h.rig.bus_count())
        .map(|k| {
            format!(
                "{:.1} %",
                h.rig.bus_stats(k).unwrap().load_last_window * 100.0
            )
        })
        .collect();
    println!("2 kHz, fd {fd}, buses {:?}: max tracking error {max_err:.4} rad/s, peak {peak:.2} rad/s, bus load {loads:?}", cfg.buses);
    (max_err, peak)
}

#[test]
fn one_bus_per_side_carries_the_loop_at_2_khz() {
    let (err, peak) = tracks_at_2_khz(per_side(), false);
    assert!(peak > 1.0 && err < 0.5, "{err} {peak}");
}

#[test]
fn can_fd_on_one_bus_carries_the_loop_at_2_khz() {
    let (err, peak) = tracks_at_2_khz(Cia402Config::default(), true);
    assert!(peak > 1.0 && err < 0.5, "{err} {peak}");
}

#[test]
fn profile_velocity_mode_tracks_too() {
    let cfg = Cia402Config {
        mode: ergo_canopen::cia402::Mode::ProfileVelocity,
        ..Cia402Config::default()
    };
    let mut h = Cia402Harness::with(loop_config(), cfg, late_sync_push(), false);
    h.boot_and_start();
    h.run(5000);
    assert_eq!(
        h.state(),
        LoopState::Running,
        "{}",
        fault::list(h.ctl.fault_flags())
    );
    assert_eq!(h.rig.drive(Side::Right).core().od.value(0x6060, 0), 3);
    assert!(h.rig.speeds()[0].abs() > 0.1 || h.rig.speeds()[1].abs() > 0.1);
}

#[test]
fn a_node_silent_from_the_first_cycle_is_lost_after_three_producer_periods() {
    // The sensor's heartbeat stops right after start-up: ergod's monitor must not wait
    // for a first heartbeat in the loop that never comes.
    let mut h = Cia402Harness::new(loop_config(), Scenario::Idle);
    assert!(h.rig.set_heartbeat_suppressed(n(0x10), true));
    let cycles = h
        .run_until(1000, |h| h.ctl.fault_flags() & fault::DRIVE_FAULT != 0)
        .unwrap_or_else(|| panic!("never lost: {:?}", h.ctl));
    // 300 ms consumer time, strictly exceeded, seen at the next read.
    assert!((300..=303).contains(&cycles), "{cycles}");
}

#[test]
fn a_cyclic_statusword_arrives_every_sync_and_the_loop_tracks_with_it() {
    let cfg = Cia402Config {
        statusword: ergo_rt_loop::StatuswordTransport::Cyclic,
        ..Cia402Config::default()
    };
    let mut h = Cia402Harness::with(loop_config(), cfg, late_sync_push(), false);
    h.boot_and_start();
    let rx0 = h.ctl.io().counters().rx_frames;
    h.run(4000);
    assert_eq!(
        h.state(),
        LoopState::Running,
        "{}",
        fault::list(h.ctl.fault_flags())
    );
    let per_cycle = (h.ctl.io().counters().rx_frames - rx0) as f64 / 4000.0;
    println!("cyclic statusword: {per_cycle:.2} frames received per cycle");
    // Two TPDO2, two statuswords, the sensor, plus the nodes' heartbeats.
    assert!((5.0..5.1).contains(&per_cycle), "{per_cycle}");
}
