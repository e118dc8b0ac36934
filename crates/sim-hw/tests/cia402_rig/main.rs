//! The simulated CiA 402 rig against a test master built from the codec, in simulated
//! time over the in-process transport: NMT + SDO configuration read-back, the state
//! machine, cyclic tracking on SYNC, heartbeat loss → 0x6007, EMCY, quick stop.
use ergo_can_codec::Side;
use ergo_canopen::cia402::objects as obj;
use ergo_canopen::cia402::{Controlword, Goal, Mode, State};
use ergo_canopen::{
    EmcyCode, NmtCommand, NmtState, NmtTarget, NodeId, SdoAbortCode, SdoClientError, SdoData,
};
use ergo_drivers::{pair, InProcEndpoint};
use ergo_sim_hw::cia402::drive_node::INCREMENTS_PER_WHEEL_RAD;
use ergo_sim_hw::cia402::master::value;
use ergo_sim_hw::cia402::{Cia402Rig, Cia402RigConfig, DriveSetup, SensorLayout, TestMaster};
use ergo_sim_hw::Scenario;

mod buses;
mod faults;
mod motion;

const MS: u64 = 1_000_000;
const PERIOD: u64 = MS; // 1 kHz

fn n(v: u8) -> NodeId {
    NodeId::new(v).unwrap()
}
const RIGHT: u8 = 1;
const LEFT: u8 = 2;
const SENSOR: u8 = 0x10;

fn quiet_cfg() -> Cia402RigConfig {
    let mut c = Cia402RigConfig::default();
    for r in &mut c.rollers {
        r.moment_noise_nm = 0.0;
        r.moment_offset_nm = 0.0;
        r.moment_drift_nm_per_s = 0.0;
    }
    c
}

fn setup() -> DriveSetup {
    DriveSetup {
        mode: Mode::CyclicSyncVelocity,
        heartbeat_ms: 100,
        consumer_ms: 300,
        abort_connection: 3,
        quick_stop_option: 2,
        quick_stop_decel: (20.0 * INCREMENTS_PER_WHEEL_RAD).ceil() as u32,
        max_velocity: (15.0 * INCREMENTS_PER_WHEEL_RAD) as u32,
        statusword_cyclic: false,
    }
}

type Rig = Cia402Rig<InProcEndpoint>;
type Master = TestMaster<InProcEndpoint>;

/// A rig and a master, booted, both drives configured with `s` and started.
fn started(cfg: Cia402RigConfig, scenario: &str, s: DriveSetup) -> (Rig, Master) {
    let (m_end, r_end) = pair(1024);
    let mut rig = Cia402Rig::new(cfg, Scenario::parse(scenario, false).unwrap(), r_end).unwrap();
    let mut m = TestMaster::new(vec![m_end], n(0x7F));
    m.add_drive(n(RIGHT));
    m.add_drive(n(LEFT));
    m.add_sensor(n(SENSOR));
    m.set_heartbeat_ms(100);
    m.wait(&mut rig, 10 * MS);
    for d in [RIGHT, LEFT] {
        m.configure_drive(&mut rig, n(d), &s).unwrap();
    }
    m.sdo_write(&mut rig, n(SENSOR), 0x1017, 0, SdoData::from_u16(100))
        .unwrap();
    m.nmt(NmtCommand::Start, NmtTarget::All);
    m.wait(&mut rig, MS);
    (rig, m)
}

fn enabled(cfg: Cia402RigConfig, scenario: &str, s: DriveSetup) -> (Rig, Master) {
    let (mut rig, mut m) = started(cfg, scenario, s);
    let cycles = m.drive_to(
        &mut rig,
        PERIOD,
        &[n(RIGHT), n(LEFT)],
        Goal::OperationEnabled,
        50,
    );
    assert!(cycles.is_some(), "{:?}", rig.side(Side::Right));
    (rig, m)
}

#[test]
fn nodes_boot_into_pre_operational_and_the_configuration_reads_back() {
    let (m_end, r_end) = pair(1024);
    let mut rig = Cia402Rig::new(quiet_cfg(), Scenario::Idle, r_end).unwrap();
    let mut m = TestMaster::new(vec![m_end], n(0x7F));
    m.wait(&mut rig, 10 * MS);
    // Boot-up messages of the three nodes.
    let boots: Vec<u8> = m
        .heartbeats
        .iter()
        .filter(|h| h.1.state == NmtState::BootUp)
        .map(|h| h.1.node.get())
        .collect();
    assert_eq!(boots, vec![RIGHT, LEFT, SENSOR]);
    assert_eq!(rig.side(Side::Right).nmt, NmtState::PreOperational);
    assert_eq!(rig.side(Side::Right).state, State::SwitchOnDisabled);
    let dev = m.sdo_read(&mut rig, n(RIGHT), 0x1000, 0).unwrap().to_u32();
    assert!(obj::is_cia402_device(dev), "{dev:#x}");
    // The factor group the master needs for its scaling.
    for (o, v) in [
        (obj::ENCODER_INCREMENTS, 4096),
        (obj::ENCODER_MOTOR_REVOLUTIONS, 1),
        (obj::GEAR_MOTOR_REVOLUTIONS, 10),
        (obj::GEAR_SHAFT_REVOLUTIONS, 1),
    ] {
        assert_eq!(
            m.sdo_read(&mut rig, n(LEFT), o.index, o.sub)
                .unwrap()
                .to_u32(),
            v
        );
    }
    let s = setup();
    m.configure_drive(&mut rig, n(RIGHT), &s).unwrap();
    for (o, v) in [
        (obj::MODES_OF_OPERATION, 9),
        (obj::PRODUCER_HEARTBEAT_MS, 100),
        (obj::CONSUMER_HEARTBEAT, 0x007F_012C),
        (obj::ABORT_CONNECTION_OPTION, 3),
        (obj::QUICK_STOP_OPTION, 2),
        (obj::QUICK_STOP_DECELERATION, s.quick_stop_decel as i64),
        (obj::MAX_PROFILE_VELOCITY, s.max_velocity as i64),
    ] {
        let d = m.sdo_read(&mut rig, n(RIGHT), o.index, o.sub).unwrap();
        assert_eq!(value(o, d), v, "{:#06x}", o.index);
    }
    assert_eq!(
        m.sdo_read(&mut rig, n(RIGHT), 0x1A01, 1).unwrap().to_u32(),
        0x606C_0020
    );
    assert_eq!(
        m.sdo_read(&mut rig, n(RIGHT), 0x1800, 2).unwrap().to_u32(),
        255
    );
}

#[test]
fn the_sdo_server_refuses_unknown_read_only_out_of_range_and_wrong_state_writes() {
    let (mut rig, mut m) = started(quiet_cfg(), "idle", setup());
    let r = n(RIGHT);
    let abort = |res: Result<(), SdoClientError>| match res {
        Err(SdoClientError::Aborted { code, .. }) => code,
        other => panic!("{other:?}"),
    };
    let w = |m: &mut Master, rig: &mut Rig, i, s, d| m.sdo_write(rig, r, i, s, d);
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x2000, 0, SdoData::from_u8(1))),
        SdoAbortCode::NO_OBJECT
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x1018, 9, SdoData::from_u32(1))),
        SdoAbortCode::NO_SUBINDEX
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x6041, 0, SdoData::from_u16(0))),
        SdoAbortCode::READ_ONLY
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x608F, 1, SdoData::from_u32(1))),
        SdoAbortCode::READ_ONLY
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x6060, 0, SdoData::from_i8(1))),
        SdoAbortCode::INVALID_VALUE
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x605A, 0, SdoData::from_i16(3))),
        SdoAbortCode::INVALID_VALUE
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x6007, 0, SdoData::from_i16(4))),
        SdoAbortCode::VALUE_TOO_HIGH
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x607F, 0, SdoData::from_u32(u32::MAX))),
        SdoAbortCode::VALUE_TOO_HIGH
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x6085, 0, SdoData::from_u32(0))),
        SdoAbortCode::VALUE_TOO_LOW
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x1017, 0, SdoData::from_u32(100))),
        SdoAbortCode::LENGTH_TOO_HIGH
    );
    // Operational: PDO parameters are locked.
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x1800, 2, SdoData::from_u8(1))),
        SdoAbortCode::DEVICE_STATE
    );
    // Operation enabled: the mode cannot change.
    m.drive_to(&mut rig, PERIOD, &[r], Goal::OperationEnabled, 50)
        .unwrap();
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x6060, 0, SdoData::from_i8(3))),
        SdoAbortCode::DEVICE_STATE
    );
    assert_eq!(rig.drive(Side::Right).core().od.value(0x6060, 0), 9);
    // Pre-operational: a mapping entry of a non-mappable object, a valid PDO, too long.
    m.nmt(NmtCommand::EnterPreOperational, NmtTarget::Node(r));
    m.wait(&mut rig, MS);
    assert_eq!(
        abort(w(
            &mut m,
            &mut rig,
            0x1A01,
            1,
            SdoData::from_u32(0x6085_0020)
        )),
        SdoAbortCode::UNSUPPORTED_ACCESS,
        "PDO still valid"
    );
    w(&mut m, &mut rig, 0x1801, 1, SdoData::from_u32(0x8000_0281)).unwrap();
    w(&mut m, &mut rig, 0x1A01, 0, SdoData::from_u8(0)).unwrap();
    assert_eq!(
        abort(w(
            &mut m,
            &mut rig,
            0x1A01,
            1,
            SdoData::from_u32(0x6085_0020)
        )),
        SdoAbortCode::NOT_MAPPABLE
    );
    assert_eq!(
        abort(w(
            &mut m,
            &mut rig,
            0x1A01,
            1,
            SdoData::from_u32(0x606C_0010)
        )),
        SdoAbortCode::NOT_MAPPABLE,
        "objects map whole"
    );
    for (k, e) in [0x606C_0020u32, 0x6064_0020, 0x6041_0010]
        .iter()
        .enumerate()
    {
        w(&mut m, &mut rig, 0x1A01, k as u8 + 1, SdoData::from_u32(*e)).unwrap();
    }
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x1A01, 0, SdoData::from_u8(3))),
        SdoAbortCode::PDO_TOO_LONG
    );
    assert_eq!(
        abort(w(&mut m, &mut rig, 0x1A01, 0, SdoData::from_u8(9))),
        SdoAbortCode::VALUE_TOO_HIGH
    );
    w(&mut m, &mut rig, 0x1A01, 0, SdoData::from_u8(2)).unwrap();
    assert_eq!(
        abort(w(
            &mut m,
            &mut rig,
            0x1801,
            1,
            SdoData::from_u32(0x2000_0281)
        )),
        SdoAbortCode::INVALID_VALUE
    );
    w(&mut m, &mut rig, 0x1801, 1, SdoData::from_u32(0x281)).unwrap();
    // Stopped: no SDO at all (the client times out).
    m.nmt(NmtCommand::Stop, NmtTarget::Node(r));
    m.wait(&mut rig, MS);
    assert!(matches!(
        m.sdo_read(&mut rig, r, 0x1000, 0),
        Err(SdoClientError::Timeout { .. })
    ));
}

#[test]
fn the_drive_walks_the_state_machine_and_refuses_illegal_transitions() {
    let (mut rig, mut m) = started(quiet_cfg(), "idle", setup());
    let r = n(RIGHT);
    let send = |m: &mut Master, rig: &mut Rig, cw: u16| {
        m.cycle(
            rig,
            PERIOD,
            &[(r, Controlword(cw), 0), (n(LEFT), Controlword(0), 0)],
        );
        m.cycle(
            rig,
            PERIOD,
            &[(r, Controlword(cw), 0), (n(LEFT), Controlword(0), 0)],
        );
        rig.side(Side::Right).state
    };
    // Illegal from switch on disabled: switch on, enable operation.
    assert_eq!(send(&mut m, &mut rig, 0x07), State::SwitchOnDisabled);
    assert_eq!(send(&mut m, &mut rig, 0x0F), State::SwitchOnDisabled);
    assert_eq!(rig.drive(Side::Right).counters().refused_commands, 4);
    // The legal sequence.
    assert_eq!(send(&mut m, &mut rig, 0x06), State::ReadyToSwitchOn);
    assert_eq!(
        send(&mut m, &mut rig, 0x0F),
        State::ReadyToSwitchOn,
        "no 3+4 shortcut"
    );
    assert_eq!(send(&mut m, &mut rig, 0x07), State::SwitchedOn);
    assert_eq!(send(&mut m, &mut rig, 0x0F), State::OperationEnabled);
    // The master sees the state in the statusword it receives.
    m.cycle(&mut rig, PERIOD, &[(r, Controlword(0x0F), 0)]);
    assert_eq!(m.state(r), Some(State::OperationEnabled));
    assert_eq!(
        send(&mut m, &mut rig, 0x07),
        State::SwitchedOn,
        "disable operation"
    );
    assert_eq!(send(&mut m, &mut rig, 0x06), State::ReadyToSwitchOn);
    assert_eq!(send(&mut m, &mut rig, 0x00), State::SwitchOnDisabled);
    // Fault reset outside a fault does nothing; illegal commands changed nothing.
    assert_eq!(send(&mut m, &mut rig, 0x80), State::SwitchOnDisabled);
    let t = rig.drive(Side::Right).last_refusal().unwrap();
    assert_eq!(t.state, State::ReadyToSwitchOn);
}

#[test]
fn a_synchronous_rpdo_acts_at_the_next_sync_and_shows_in_the_statusword_one_sync_later() {
    let s = DriveSetup {
        statusword_cyclic: true,
        ..setup()
    };
    let (mut rig, mut m) = started(quiet_cfg(), "idle", s);
    let r = n(RIGHT);
    // Cycle k: RPDO(shutdown) then SYNC_k → applied at SYNC_k (after sampling).
    m.cycle(&mut rig, PERIOD, &[(r, Controlword::SHUTDOWN, 0)]);
    assert_eq!(rig.side(Side::Right).state, State::ReadyToSwitchOn);
    assert_eq!(
        m.state(r),
        Some(State::SwitchOnDisabled),
        "sampled before acting"
    );
    m.cycle(&mut rig, PERIOD, &[(r, Controlword::SHUTDOWN, 0)]);
    assert_eq!(m.state(r), Some(State::ReadyToSwitchOn));
}
