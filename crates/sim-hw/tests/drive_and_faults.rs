//! Watchdog, frame validation and fault injection, in simulated time over the
//! in-process transport.

use ergo_can_codec::{
    crc, ids, AliveChecker, CanFrame, DriveState, FaultCode, FaultFlags, Message, RollerStatus,
    Side,
};
use ergo_drivers::{pair, CanTransport, InProcEndpoint, Received};
use ergo_model::{ChairDynamics, ChairGeometry, WscModel};
use ergo_sim_hw::fault::make_out_of_range;
use ergo_sim_hw::host::TestHost;
use ergo_sim_hw::{Ergometer, ErgometerConfig, FaultScript, Scenario};

const PERIOD_S: f64 = 0.001;

fn rig(scenario: &str, faults: &str) -> (Ergometer<InProcEndpoint>, TestHost<InProcEndpoint>) {
    let (h, s) = pair(1024);
    let cfg = ErgometerConfig {
        status_phase_ns: 500_000,
        ..ErgometerConfig::default()
    };
    let sim = Ergometer::new(
        cfg,
        Scenario::parse(scenario, false).unwrap(),
        &FaultScript::parse(faults).unwrap(),
        s,
    )
    .unwrap();
    let g = ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05).unwrap();
    let host = TestHost::new(
        h,
        WscModel::new(g, ChairDynamics::new(85.0, 5.0, 25.0).unwrap()),
    );
    (sim, host)
}

/// Boots, enables and runs `ms` cycles commanding `speed` on both rollers.
fn run_commanding(
    sim: &mut Ergometer<InProcEndpoint>,
    host: &mut TestHost<InProcEndpoint>,
    speed: f64,
    ms: usize,
) {
    for k in 0..ms {
        host.poll();
        host.send_command(speed, speed);
        if k == 10 {
            host.send_control(true, false, false);
        }
        sim.step(PERIOD_S);
    }
}

#[test]
fn watchdog_stops_the_rollers_and_latches_until_reset() {
    let (mut sim, mut host) = rig("idle", "");
    run_commanding(&mut sim, &mut host, 3.0, 1000);
    assert!((sim.speeds()[0] - 3.0).abs() < 0.01);
    assert_eq!(sim.side(Side::Right).state, DriveState::Enabled);
    let last_cmd = sim.side(Side::Right).last_valid_command_s.unwrap();
    // Commands stop; the host keeps sending heartbeats and enable (not commands).
    let mut t_fault = None;
    let mut t_zero = [None; 2];
    for k in 0..3000 {
        host.poll();
        if k % 100 == 0 {
            host.send_control(true, false, false);
        }
        sim.step(PERIOD_S);
        if t_fault.is_none() && host.state(Side::Right) == Some(DriveState::Fault) {
            t_fault = Some(sim.time_s());
        }
        for side in Side::BOTH {
            if t_zero[side.index()].is_none() && sim.side(side).speed_rad_s.abs() < 0.01 {
                t_zero[side.index()] = Some(sim.time_s());
            }
        }
    }
    for side in Side::BOTH {
        let v = sim.side(side);
        let trip = v.watchdog_trip_s.unwrap();
        let delay_ms = (trip - last_cmd) * 1e3;
        eprintln!("{side:?}: watchdog tripped {delay_ms:.2} ms after the last valid command");
        assert!(delay_ms > 50.0 && delay_ms <= 50.2, "{delay_ms}");
        assert_eq!(v.state, DriveState::Fault, "still latched 3 s later");
        assert!(v.fault_flags.contains(FaultFlags::COMMAND_WATCHDOG));
        assert!(
            v.speed_rad_s.abs() < 1e-6,
            "held at zero: {}",
            v.speed_rad_s
        );
        // Ramp at 20 rad/s²: 3 rad/s stop in 150 ms, plus the velocity loop settling
        // below 0.01 rad/s.
        let stop_ms = (t_zero[side.index()].unwrap() - trip) * 1e3;
        assert!(
            stop_ms > 140.0 && stop_ms < 165.0,
            "stopped {stop_ms} ms after the trip"
        );
    }
    // The host saw the fault in the status stream within 2 status periods of the trip
    // and got a fault report with the code.
    let trip = sim.side(Side::Right).watchdog_trip_s.unwrap();
    assert!(t_fault.unwrap() - trip <= 0.002 + 1e-9);
    let rep = host.last_fault().unwrap();
    assert_eq!(rep.code, FaultCode::COMMAND_WATCHDOG);
    assert_eq!(rep.state, DriveState::Fault);
    // Commands again do not clear it.
    run_commanding(&mut sim, &mut host, 1.0, 200);
    assert_eq!(sim.side(Side::Left).state, DriveState::Fault);
    assert!(sim.speeds().iter().all(|v| v.abs() < 1e-6));
    // Reset edge → Disabled; then enable with fresh commands → follows again.
    host.send_control(false, false, true);
    sim.step(PERIOD_S);
    host.poll();
    sim.step(PERIOD_S);
    host.poll();
    assert_eq!(host.state(Side::Right), Some(DriveState::Disabled));
    assert_eq!(host.last_fault().unwrap().code, FaultCode::NONE);
    run_commanding(&mut sim, &mut host, 1.0, 300);
    assert_eq!(sim.side(Side::Right).state, DriveState::Enabled);
    assert!((sim.speeds()[1] - 1.0).abs() < 0.01);
    assert_eq!(sim.drive(Side::Right).watchdog_trips(), 1);
}

#[test]
fn config_frame_sets_the_watchdog_only_while_disabled() {
    let (mut sim, mut host) = rig("idle", "");
    for _ in 0..10 {
        sim.step(PERIOD_S);
    }
    host.send_config(20, 50.0, 10.0);
    run_commanding(&mut sim, &mut host, 2.0, 300);
    assert_eq!(sim.counters().config_applied, 1);
    assert_eq!(sim.drive(Side::Left).settings().watchdog_ms, 20);
    let last = sim.side(Side::Left).last_valid_command_s.unwrap();
    for _ in 0..100 {
        sim.step(PERIOD_S);
    }
    let trip = sim.side(Side::Left).watchdog_trip_s.unwrap();
    assert!(
        ((trip - last) * 1e3 - 20.0).abs() < 0.2,
        "{}",
        (trip - last) * 1e3
    );
    // Refused while not disabled (Fault now).
    host.send_config(100, 50.0, 10.0);
    sim.step(PERIOD_S);
    assert_eq!(sim.counters().config_refused, 1);
    assert_eq!(sim.drive(Side::Left).settings().watchdog_ms, 20);
    // Velocity limit 10 rad/s applied: commands are clamped.
    let (mut sim, mut host) = rig("idle", "");
    sim.step(0.01);
    host.send_config(50, 50.0, 10.0);
    run_commanding(&mut sim, &mut host, 30.0, 2000);
    assert!((sim.speeds()[0] - 10.0).abs() < 0.01, "{:?}", sim.speeds());
}

#[test]
fn corrupted_replayed_and_out_of_range_commands_are_rejected_counted_and_do_not_feed_the_watchdog()
{
    let (mut sim, mut host) = rig("idle", "");
    run_commanding(&mut sim, &mut host, 2.0, 500);
    let before = sim.counters();
    assert_eq!(before.rx_rejected(), 0);
    let accepted_before = before.rx_commands;
    // 100 ms of bad frames only, cycling through the kinds.
    let mut replay = None;
    let (mut n_crc, mut n_rep, mut n_oor, mut n_len) = (0, 0, 0, 0);
    for k in 0..100 {
        host.poll();
        let mut f = host.next_command_frame(2.0, 2.0);
        match k % 4 {
            0 => {
                f.data[2] ^= 0x10; // one bit: CRC fails
                n_crc += 1;
            }
            1 => {
                // Replay of a previously valid frame: stale alive counter.
                let old = *replay.get_or_insert(f);
                f = old;
                n_rep += 1;
            }
            2 => {
                make_out_of_range(&mut f); // 200 rad/s, CRC valid
                n_oor += 1;
            }
            _ => {
                f.len = 7; // wrong DLC
                n_len += 1;
            }
        }
        host.send_raw(&f);
        sim.step(PERIOD_S);
    }
    let c = sim.counters();
    assert_eq!(
        c.rx_commands,
        accepted_before + 1,
        "only the first replayed frame was new"
    );
    assert_eq!(c.rx_rejected_crc, n_crc);
    assert_eq!(c.rx_rejected_range, n_oor);
    assert_eq!(c.rx_rejected_length, n_len);
    assert_eq!(
        c.rx_rejected_repeated + c.rx_rejected_reordered + c.rx_rejected_jumped,
        n_rep - 1
    );
    // None of them fed the watchdog: it tripped ~50 ms after the last valid command.
    let v = sim.side(Side::Right);
    assert_eq!(v.state, DriveState::Fault);
    let gap = (v.watchdog_trip_s.unwrap() - v.last_valid_command_s.unwrap()) * 1e3;
    assert!(gap > 50.0 && gap < 50.2, "{gap}");
    // The count travels in the heartbeats / fault report too.
    host.poll();
    let rep = host.last_fault().unwrap();
    // (The report was sent at the trip, halfway through the bad frames.)
    assert!(rep.rx_rejected > 10 && (rep.rx_rejected as u64) < c.rx_rejected());
}

#[test]
fn a_replayed_frame_on_another_id_fails_its_crc() {
    let (mut sim, mut host) = rig("idle", "");
    run_commanding(&mut sim, &mut host, 0.0, 20);
    let mut f = host.next_command_frame(1.0, 1.0);
    f.id = ids::DRIVE_CONFIG as u32;
    host.send_raw(&f);
    sim.step(PERIOD_S);
    assert_eq!(sim.counters().rx_rejected_crc, 1);
}

/// Collects the simulator's raw frames on the host side for `ms`, while commanding.
fn capture(
    sim: &mut Ergometer<InProcEndpoint>,
    host_link: &mut InProcEndpoint,
    ms: usize,
    cmd: &mut ergo_can_codec::AliveCounter,
) -> Vec<(f64, CanFrame)> {
    let mut out = Vec::new();
    for _ in 0..ms {
        while let Ok(Some(Received::Frame { frame, .. })) = host_link.try_recv() {
            out.push((sim.time_s(), frame));
        }
        let c = ergo_can_codec::VelocityCommand::from_rad_s(2.0, 2.0, cmd.advance()).unwrap();
        host_link.send(&c.encode_unchecked()).unwrap();
        sim.step(PERIOD_S);
    }
    out
}

fn statuses(
    frames: &[(f64, CanFrame)],
    side: Side,
) -> Vec<(f64, Result<RollerStatus, ergo_can_codec::DecodeError>)> {
    frames
        .iter()
        .filter(|(_, f)| f.id == side.status_id() as u32)
        .map(|(t, f)| (*t, RollerStatus::decode(f)))
        .collect()
}

fn enabled_rig(
    scenario: &str,
    faults: &str,
) -> (
    Ergometer<InProcEndpoint>,
    InProcEndpoint,
    ergo_can_codec::AliveCounter,
) {
    let (mut sim, mut host) = rig(scenario, faults);
    run_commanding(&mut sim, &mut host, 2.0, 300);
    // Continue with the raw link so the test sees every frame.
    let mut cmd = ergo_can_codec::AliveCounter::ZERO;
    // Keep the alive counter sequence continuous with the host's commands.
    for _ in 0..300 {
        cmd = cmd.next();
    }
    let (link, _) = into_link(host);
    (sim, link, cmd)
}

fn into_link(mut host: TestHost<InProcEndpoint>) -> (InProcEndpoint, ()) {
    // TestHost owns the link; take it by swapping in a dead endpoint.
    let (dead, _) = pair(1);
    let link = std::mem::replace(host.link_mut(), dead);
    (link, ())
}

#[test]
fn frame_faults_from_the_simulator_are_detected_by_the_receiver() {
    let (mut sim, mut link, mut cmd) = enabled_rig("idle", "at=0.5s corrupt-status-right=20ms; at=0.6s out-of-range-status-left=10ms; at=0.7s replay-status=5ms; at=0.8s drop-status=10ms; at=0.9s duplicate-status-right=5ms; at=1.0s reorder-status-left=6ms");
    let frames = capture(&mut sim, &mut link, 800, &mut cmd);
    let mut chk = [AliveChecker::new(3), AliveChecker::new(3)];
    let (mut crc_bad, mut oor, mut alive_bad, mut ok) = (0, 0, 0, 0);
    for side in Side::BOTH {
        for (_, s) in statuses(&frames, side) {
            match s {
                Err(ergo_can_codec::DecodeError::Crc { .. }) => crc_bad += 1,
                Err(ergo_can_codec::DecodeError::OutOfRange { .. }) => oor += 1,
                Err(e) => panic!("{e}"),
                Ok(st) => match chk[side.index()].check(st.alive) {
                    Ok(_) => ok += 1,
                    Err(_) => alive_bad += 1,
                },
            }
        }
    }
    let inj = sim.injection_counters();
    eprintln!("{inj:?}");
    assert_eq!(inj.corrupted, 20);
    assert_eq!(inj.out_of_range, 10);
    assert_eq!(inj.replayed, 10);
    assert_eq!(inj.dropped, 20);
    assert_eq!(inj.duplicated, 5);
    assert_eq!(inj.reordered, 3);
    assert_eq!(crc_bad, 20, "every corrupted frame fails its CRC");
    assert_eq!(
        oor, 10,
        "every out-of-range frame is caught by the range check (CRC valid)"
    );
    // Replays (10), duplicates (5) and reorders (3) are caught by the alive counter;
    // the drop (10 frames per side) makes one counter jump per side.
    assert!(alive_bad >= 10 + 5 + 3, "{alive_bad}");
    assert!(ok > 1400, "{ok}");
}

#[test]
fn stuck_encoder_moment_faults_drive_fault_and_freeze() {
    let (mut sim, mut link, mut cmd) = enabled_rig(
        "idle",
        "at=0.5s stuck-encoder-right=100ms; at=0.7s moment-saturate-left=50ms; at=0.8s moment-jump-right=15 for=100ms; at=1.0s freeze=30ms; at=1.2s drive-fault-left",
    );
    let frames = capture(&mut sim, &mut link, 1200, &mut cmd);
    let right = statuses(&frames, Side::Right);
    let left = statuses(&frames, Side::Left);
    let in_window = |t: f64, a: f64, b: f64| t > a + 0.0015 && t < b;
    // Stuck encoder: identical counts while the roller turns at 2 rad/s.
    let stuck: Vec<i32> = right
        .iter()
        .filter(|(t, _)| in_window(*t, 0.5, 0.6))
        .map(|(_, s)| s.unwrap().encoder_count)
        .collect();
    assert!(stuck.len() > 90 && stuck.windows(2).all(|w| w[0] == w[1]));
    let moving: Vec<i32> = right
        .iter()
        .filter(|(t, _)| in_window(*t, 0.61, 0.7))
        .map(|(_, s)| s.unwrap().encoder_count)
        .collect();
    assert!(
        moving
            .windows(2)
            .all(|w| w[1] - w[0] > 70 && w[1] - w[0] < 100),
        "2 rad/s ≈ 83 counts/ms"
    );
    // Saturated moment sensor: 150 N·m (its range).
    let sat: Vec<f64> = left
        .iter()
        .filter(|(t, _)| in_window(*t, 0.7, 0.75))
        .map(|(_, s)| s.unwrap().moment_nm())
        .collect();
    assert!(!sat.is_empty() && sat.iter().all(|&m| m == 150.0));
    // Jump: +15 N·m on the right only.
    let jump: Vec<f64> = right
        .iter()
        .filter(|(t, _)| in_window(*t, 0.8, 0.9))
        .map(|(_, s)| s.unwrap().moment_nm())
        .collect();
    let mean = jump.iter().sum::<f64>() / jump.len() as f64;
    assert!((mean - 15.2).abs() < 0.1, "{mean}");
    // Freeze: no frame at all for 30 ms, then the stream resumes in sequence.
    let gap = frames
        .windows(2)
        .map(|w| w[1].0 - w[0].0)
        .fold(0.0, f64::max);
    assert!((gap - 0.031).abs() < 0.0015, "largest silence {gap}");
    assert!(sim.counters().frozen_status_skipped >= 29);
    // Drive fault: latched on the left, right still enabled, fault report sent.
    assert_eq!(sim.side(Side::Left).state, DriveState::Fault);
    assert_eq!(sim.side(Side::Right).state, DriveState::Enabled);
    let rep = frames
        .iter()
        .filter(|(_, f)| f.id == ids::FAULT_REPORT_LEFT as u32)
        .map(|(_, f)| Message::decode(f).unwrap())
        .next_back()
        .unwrap();
    match rep {
        Message::FaultReport(r) => {
            assert_eq!(r.code, FaultCode::OVERCURRENT);
            assert!(r.flags.contains(FaultFlags::OVERCURRENT));
        }
        m => panic!("{m:?}"),
    }
    assert!(sim.speeds()[1].abs() < 1e-9, "left ramped to zero");
    assert!(
        frames.iter().all(|(_, f)| crc::verify(f)),
        "physical faults keep frames valid"
    );
}

#[test]
fn bus_load_is_modelled_and_reported() {
    // 2 kHz classic: command + 2 statuses per cycle ≈ 81 %.
    let (h, s) = pair(1024);
    let cfg = ErgometerConfig {
        status_rate_hz: 2000.0,
        ..ErgometerConfig::default()
    };
    let mut sim = Ergometer::new(cfg, Scenario::Idle, &FaultScript::new(), s).unwrap();
    let mut host = TestHost::new(
        h,
        WscModel::new(
            ChairGeometry::new(0.3, 0.55, 0.45, 0.4, 0.05).unwrap(),
            ChairDynamics::new(85.0, 5.0, 25.0).unwrap(),
        ),
    );
    for _ in 0..4000 {
        host.poll();
        host.send_command(0.0, 0.0);
        sim.step(0.0005);
    }
    let b = sim.bus_stats();
    eprintln!(
        "2 kHz classic: bus load {:.1} % (window), max tx wait {:.0} µs",
        b.load_last_window * 100.0,
        b.max_tx_wait_s * 1e6
    );
    assert!(
        b.load_last_window > 0.81 && b.load_last_window < 0.84,
        "{b:?}"
    );
    // FD: well below.
    let (h, s) = pair(1024);
    let cfg = ErgometerConfig {
        status_rate_hz: 2000.0,
        fd: true,
        bus_timing: ergo_can_codec::busload::BusTiming::FD_1M_5M,
        ..ErgometerConfig::default()
    };
    let mut sim = Ergometer::new(cfg, Scenario::Idle, &FaultScript::new(), s).unwrap();
    let mut link = h;
    let mut a = ergo_can_codec::AliveCounter::ZERO;
    for _ in 0..4000 {
        while let Ok(Some(_)) = link.try_recv() {}
        let f = ergo_can_codec::VelocityCommand::from_rad_s(0.0, 0.0, a.advance())
            .unwrap()
            .encode_unchecked()
            .into_fd();
        link.send(&f).unwrap();
        sim.step(0.0005);
    }
    let fd = sim.bus_stats().load_last_window;
    assert!(fd > 0.25 && fd < 0.45, "{fd}");
    // Over budget (4 kHz classic): statuses queue up and overrun.
    let (_h, s) = pair(1024);
    let cfg = ErgometerConfig {
        status_rate_hz: 4000.0,
        ..ErgometerConfig::default()
    };
    let mut sim = Ergometer::new(cfg, Scenario::Idle, &FaultScript::new(), s).unwrap();
    sim.step(0.5);
    assert!(sim.bus_stats().load_last_window > 0.99 || sim.counters().tx_bus_overrun > 0);
}

#[test]
fn same_inputs_same_frames() {
    let run = || {
        let (mut sim, mut link, mut cmd) = enabled_rig("sync-push", "at=0.7s corrupt-status=5ms");
        capture(&mut sim, &mut link, 1500, &mut cmd)
            .into_iter()
            .map(|(t, f)| (t.to_bits(), f))
            .collect::<Vec<_>>()
    };
    let a = run();
    assert!(a.len() > 2500);
    assert_eq!(a, run());
}

#[test]
fn faults_on_received_frames_hit_the_drives() {
    // Commands lost for 60 ms (> watchdog 50 ms) → watchdog; 40 ms → no trip.
    let (mut sim, mut host) = rig("idle", "at=0.5s drop-cmd=40ms; at=1.0s drop-cmd=60ms");
    run_commanding(&mut sim, &mut host, 1.0, 900);
    assert_eq!(
        sim.side(Side::Right).state,
        DriveState::Enabled,
        "40 ms gap tolerated"
    );
    run_commanding(&mut sim, &mut host, 1.0, 200);
    assert_eq!(
        sim.side(Side::Right).state,
        DriveState::Fault,
        "60 ms gap trips"
    );
    assert!(sim.injection_counters().dropped >= 99);
    // Delayed commands (by 5 ms) still arrive, in order, no trip; when the delay ends
    // the first undelayed frame overtakes the last 5 delayed ones: it is a jump of 5
    // (dropped, resync) and the 4 older ones then come in behind (reordered).
    let (mut sim, mut host) = rig("idle", "at=0.5s delay-cmd=500ms by=5ms");
    run_commanding(&mut sim, &mut host, 1.0, 1200);
    assert_eq!(sim.side(Side::Left).state, DriveState::Enabled);
    let c = sim.counters();
    assert_eq!((c.rx_rejected_jumped, c.rx_rejected_reordered), (1, 4));
    assert_eq!(c.rx_rejected(), 5);
    assert!(sim.injection_counters().delayed > 490);
    // Duplicated commands: every copy rejected as repeated, the stream stays valid.
    let (mut sim, mut host) = rig("idle", "at=0.5s duplicate-cmd=100ms");
    run_commanding(&mut sim, &mut host, 1.0, 1000);
    assert_eq!(sim.counters().rx_rejected_repeated, 100);
    assert_eq!(sim.side(Side::Left).state, DriveState::Enabled);
    // Reordered commands: the older of each swapped pair is rejected.
    let (mut sim, mut host) = rig("idle", "at=0.5s reorder-cmd=100ms");
    run_commanding(&mut sim, &mut host, 1.0, 1000);
    assert_eq!(sim.counters().rx_rejected_reordered, 50);
    // Corrupted drive control: counted, and it cannot disable the drives.
    let (mut sim, mut host) = rig("idle", "at=0.5s corrupt-control=1s");
    run_commanding(&mut sim, &mut host, 1.0, 600);
    host.send_control(false, false, false);
    run_commanding(&mut sim, &mut host, 1.0, 10);
    assert_eq!(sim.side(Side::Left).state, DriveState::Enabled);
    assert_eq!(sim.counters().rx_rejected_crc, 1);
}
