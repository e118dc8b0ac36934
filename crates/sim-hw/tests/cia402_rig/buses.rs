//! The moment sensor, one bus per side, reset communication and refused layouts.

use super::*;

#[test]
fn the_sensor_reports_both_wheel_moments_on_sync_in_milli_newton_metres() {
    let mut cfg = quiet_cfg();
    cfg.rollers[0].moment_offset_nm = 0.5;
    let (mut rig, mut m) = enabled(cfg, "sync-push", setup());
    let mut seen_push = false;
    for _ in 0..1500 {
        m.cycle(
            &mut rig,
            PERIOD,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, 0),
                (n(LEFT), Controlword::ENABLE_OPERATION, 0),
            ],
        );
        let (raw, _) = m.moments(n(SENSOR));
        // The sensor samples at the SYNC of this cycle; the user moment of that instant.
        let truth_r = rig.sensors()[0].moment_nm(0);
        assert_eq!(raw[0] as f64 / 1000.0, truth_r);
        seen_push |= raw[1] > 5000;
    }
    assert!(seen_push, "the user pushed");
    let (_, count) = m.moments(n(SENSOR));
    assert!(count >= 1500);
    // Saturation is reported in the status and pinned at the range.
    rig.set_moment_fault(Side::Left, 0.0, true);
    m.cycle(&mut rig, PERIOD, &[]);
    m.cycle(&mut rig, PERIOD, &[]);
    assert_eq!(m.moments(n(SENSOR)).0[1], 150_000);
    assert_eq!(rig.sensors()[0].core().od.value(0x6150, 2), 0x02);
}

#[test]
fn one_bus_per_side_carries_each_drive_and_its_sensor() {
    let mut cfg = quiet_cfg();
    cfg.sensors = SensorLayout::PerSide([n(0x11), n(0x12)]);
    let (a_m, a_r) = pair(1024);
    let (b_m, b_r) = pair(1024);
    let mut rig = Cia402Rig::new_per_side(cfg, Scenario::Idle, [a_r, b_r]).unwrap();
    let mut m = TestMaster::new(vec![a_m, b_m], n(0x7F));
    m.route(n(LEFT), 1);
    m.route(n(0x12), 1);
    m.add_drive(n(RIGHT));
    m.add_drive(n(LEFT));
    m.add_sensor(n(0x11));
    m.add_sensor(n(0x12));
    m.set_heartbeat_ms(100);
    m.wait(&mut rig, 10 * MS);
    for d in [RIGHT, LEFT] {
        m.configure_drive(&mut rig, n(d), &setup()).unwrap();
    }
    // Per side the sensor TPDO carries one channel: remap to 4 bytes.
    for s in [0x11, 0x12] {
        m.sdo_write(
            &mut rig,
            n(s),
            0x1800,
            1,
            SdoData::from_u32(0x8000_0180 + s as u32),
        )
        .unwrap();
        m.sdo_write(&mut rig, n(s), 0x1A00, 0, SdoData::from_u8(0))
            .unwrap();
        m.sdo_write(&mut rig, n(s), 0x1A00, 0, SdoData::from_u8(1))
            .unwrap();
        m.sdo_write(
            &mut rig,
            n(s),
            0x1800,
            1,
            SdoData::from_u32(0x180 + s as u32),
        )
        .unwrap();
    }
    m.nmt(NmtCommand::Start, NmtTarget::All);
    m.drive_to(
        &mut rig,
        PERIOD / 2,
        &[n(RIGHT), n(LEFT)],
        Goal::OperationEnabled,
        50,
    )
    .unwrap();
    let v = (2.0 * INCREMENTS_PER_WHEEL_RAD) as i32;
    for _ in 0..2000 {
        m.cycle(
            &mut rig,
            PERIOD / 2,
            &[
                (n(RIGHT), Controlword::ENABLE_OPERATION, v),
                (n(LEFT), Controlword::ENABLE_OPERATION, -v),
            ],
        );
    }
    assert!((rig.side(Side::Right).speed_rad_s - 2.0).abs() < 0.01);
    assert!((rig.side(Side::Left).speed_rad_s + 2.0).abs() < 0.01);
    assert!(m.moments(n(0x12)).1 >= 2000);
    // The air-time model of each bus at 2 kHz: SYNC + RPDO + TPDO + sensor(4 B) +
    // statusword events and heartbeats ≈ 80 % (docs/can-protocol.md).
    let load = rig.bus_stats(1).unwrap().load_last_window;
    assert!((0.78..0.84).contains(&load), "{load}");
}

#[test]
fn reset_communication_restores_the_communication_objects_and_boots_again() {
    let (mut rig, mut m) = started(quiet_cfg(), "idle", setup());
    m.heartbeats.clear();
    m.nmt(NmtCommand::ResetCommunication, NmtTarget::Node(n(RIGHT)));
    m.wait(&mut rig, 2 * MS);
    assert!(m
        .heartbeats
        .iter()
        .any(|h| h.1.node == n(RIGHT) && h.1.state == NmtState::BootUp));
    assert_eq!(rig.side(Side::Right).nmt, NmtState::PreOperational);
    assert_eq!(
        m.sdo_read(&mut rig, n(RIGHT), 0x1017, 0).unwrap().to_u32(),
        0
    );
    assert_eq!(
        m.sdo_read(&mut rig, n(RIGHT), 0x1016, 1).unwrap().to_u32(),
        0
    );
    // The application objects keep their values.
    assert_eq!(
        m.sdo_read(&mut rig, n(RIGHT), 0x6060, 0).unwrap().to_i32(),
        9
    );
    m.nmt(NmtCommand::ResetNode, NmtTarget::Node(n(RIGHT)));
    m.wait(&mut rig, 2 * MS);
    assert_eq!(
        m.sdo_read(&mut rig, n(RIGHT), 0x6060, 0).unwrap().to_i32(),
        3
    );
}

#[test]
fn duplicate_node_ids_and_mismatched_layouts_are_refused() {
    let mut cfg = quiet_cfg();
    cfg.drive_nodes = [n(1), n(1)];
    let (_a, b) = pair(16);
    assert_eq!(
        Cia402Rig::new(cfg, Scenario::Idle, b)
            .unwrap_err()
            .to_string(),
        "CANopen node ID 1 is used twice on one bus"
    );
    let (_a, b) = pair(16);
    let (_c, d) = pair(16);
    assert!(Cia402Rig::new_per_side(quiet_cfg(), Scenario::Idle, [b, d]).is_err());
}
