//! Deterministic checks of the wire layout (the numbers in docs/can-protocol.md and the
//! DBC) and of every rejection path.
use ergo_can_codec::*;

fn a(v: u8) -> AliveCounter {
    AliveCounter::new(v).unwrap()
}

#[test]
fn roller_status_layout_matches_the_document() {
    let f = RollerStatus {
        side: Side::Right,
        encoder_count: 0x1234_5678,
        moment_raw: -2, // 0xFFFE
        state: DriveState::Fault,
        alive: a(0xA),
    }
    .encode()
    .unwrap();
    assert_eq!(f.id, 0x181);
    assert_eq!(f.len, 8);
    assert_eq!(&f.data[..7], &[0x78, 0x56, 0x34, 0x12, 0xFE, 0xFF, 0xA4]);
    assert_eq!(f.data[7], crc::frame_crc(0x181, &f.data[..7]));
}

#[test]
fn velocity_command_layout_and_scale() {
    let m = VelocityCommand::from_rad_s(1.0, -0.0001, a(3)).unwrap();
    assert_eq!((m.right_raw, m.left_raw), (10_000, -1));
    let f = m.encode().unwrap();
    assert_eq!(f.id, 0x100);
    assert_eq!(&f.data[..7], &[0x10, 0x27, 0x00, 0xFF, 0xFF, 0xFF, 0x03]);
    assert!((VelocityCommand::decode(&f).unwrap().right_rad_s() - 1.0).abs() < 1e-12);
}

#[test]
fn velocity_si_constructor_rejects_nan_inf_and_too_fast() {
    for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY, 100.0001, -250.0] {
        assert_eq!(
            VelocityCommand::from_rad_s(bad, 0.0, a(0)),
            Err(EncodeError::OutOfRange(Field::VelocityRight))
        );
        assert_eq!(
            VelocityCommand::from_rad_s(0.0, bad, a(0)),
            Err(EncodeError::OutOfRange(Field::VelocityLeft))
        );
    }
    assert!(VelocityCommand::from_rad_s(100.0, -100.0, a(0)).is_ok());
}

#[test]
fn control_config_heartbeat_fault_layouts() {
    let f = DriveControl {
        right: ControlBits::new(true, false, true),
        left: ControlBits::new(false, true, false),
        alive: a(7),
    }
    .encode()
    .unwrap();
    assert_eq!((f.id, f.len), (0x050, 4));
    assert_eq!(&f.data[..3], &[0x05, 0x02, 0x07]);

    let f = DriveConfig::from_si(50, 50.0, 40.0, a(2))
        .unwrap()
        .encode()
        .unwrap();
    assert_eq!((f.id, f.len), (0x060, 8));
    assert_eq!(&f.data[..7], &[50, 0, 0x88, 0x13, 0xA0, 0x0F, 0x32]);

    let f = HostHeartbeat {
        state: HostState::Running,
        alive: a(1),
    }
    .encode()
    .unwrap();
    assert_eq!((f.id, f.len), (0x700, 3));
    assert_eq!(&f.data[..2], &[1, 1]);

    let f = DriveHeartbeat {
        side: Side::Left,
        state: DriveState::Enabled,
        rx_rejected: 3,
        alive: a(4),
    }
    .encode()
    .unwrap();
    assert_eq!((f.id, f.len), (0x702, 4));
    assert_eq!(&f.data[..3], &[2, 3, 4]);

    let f = FaultReport {
        side: Side::Right,
        code: FaultCode::COMMAND_WATCHDOG,
        flags: FaultFlags(FaultFlags::COMMAND_WATCHDOG),
        state: DriveState::Fault,
        rx_rejected: 0,
        alive: a(0),
    }
    .encode()
    .unwrap();
    assert_eq!((f.id, f.len), (0x081, 8));
    assert_eq!(&f.data[..7], &[0x01, 0xFF, 0x01, 0x00, 4, 0, 0]);
}

/// Every sample of every message, moved onto every other protocol ID, is rejected
/// (exhaustive over ID pairs; the CRC covers the ID).
#[test]
fn every_frame_on_every_other_id_is_rejected() {
    let samples = [
        Message::RollerStatus(RollerStatus {
            side: Side::Left,
            encoder_count: 5,
            moment_raw: 5,
            state: DriveState::Enabled,
            alive: a(5),
        }),
        Message::VelocityCommand(VelocityCommand::from_rad_s(2.0, 2.0, a(1)).unwrap()),
        Message::DriveControl(DriveControl {
            right: ControlBits::ENABLED,
            left: ControlBits::ENABLED,
            alive: a(2),
        }),
        Message::DriveConfig(DriveConfig::from_si(50, 20.0, 30.0, a(3)).unwrap()),
        Message::HostHeartbeat(HostHeartbeat {
            state: HostState::Running,
            alive: a(4),
        }),
        Message::DriveHeartbeat(DriveHeartbeat {
            side: Side::Right,
            state: DriveState::Disabled,
            rx_rejected: 0,
            alive: a(6),
        }),
        Message::FaultReport(FaultReport {
            side: Side::Left,
            code: FaultCode::NONE,
            flags: FaultFlags(0),
            state: DriveState::Disabled,
            rx_rejected: 0,
            alive: a(7),
        }),
    ];
    for m in samples {
        let f = m.encode().unwrap();
        for id in ids::ALL {
            if id == m.id() {
                continue;
            }
            let mut g = f;
            g.id = id as u32;
            assert!(Message::decode(&g).is_err(), "{m:?} accepted on 0x{id:03X}");
        }
    }
}

/// For every same-length pair of protocol IDs, the CRC difference is non-zero for
/// *any* payload (CRC linearity: it depends only on id1 ^ id2), i.e. no payload can
/// alias between two IDs.
#[test]
fn no_id_pair_aliases_under_the_crc() {
    use ids::len;
    let groups: [(&[u16], u8); 3] = [
        (
            &[
                ids::DRIVE_CONFIG,
                ids::FAULT_REPORT_RIGHT,
                ids::FAULT_REPORT_LEFT,
                ids::VELOCITY_COMMAND,
                ids::ROLLER_STATUS_RIGHT,
                ids::ROLLER_STATUS_LEFT,
            ],
            len::ROLLER_STATUS,
        ),
        (
            &[
                ids::DRIVE_CONTROL,
                ids::DRIVE_HEARTBEAT_RIGHT,
                ids::DRIVE_HEARTBEAT_LEFT,
            ],
            len::DRIVE_CONTROL,
        ),
        (&[ids::HOST_HEARTBEAT], len::HOST_HEARTBEAT),
    ];
    for (g, n) in groups {
        let body = [0u8; 7];
        for &x in g {
            for &y in g {
                if x != y {
                    assert_ne!(
                        crc::frame_crc(x, &body[..n as usize - 1]),
                        crc::frame_crc(y, &body[..n as usize - 1]),
                        "0x{x:03X} vs 0x{y:03X}"
                    );
                }
            }
        }
    }
}

#[test]
fn reserved_bits_and_codes_are_out_of_range() {
    // Reserved drive state in a status frame (re-sealed so only the value is wrong).
    let mut f = RollerStatus {
        side: Side::Right,
        encoder_count: 0,
        moment_raw: 0,
        state: DriveState::Init,
        alive: a(0),
    }
    .encode()
    .unwrap();
    f.data[6] = 0x05;
    crc::seal(&mut f);
    assert_eq!(
        Message::decode(&f),
        Err(DecodeError::OutOfRange {
            id: 0x181,
            field: Field::DriveState
        })
    );

    let ctl = DriveControl {
        right: ControlBits(0x08),
        left: ControlBits::NONE,
        alive: a(0),
    };
    assert_eq!(
        ctl.encode(),
        Err(EncodeError::OutOfRange(Field::ControlBits))
    );
    assert_eq!(
        Message::decode(&ctl.encode_unchecked()),
        Err(DecodeError::OutOfRange {
            id: 0x050,
            field: Field::ControlBits
        })
    );

    for (cfg, field) in [
        (
            DriveConfig {
                watchdog_ms: 0,
                ..base_cfg()
            },
            Field::WatchdogMs,
        ),
        (
            DriveConfig {
                watchdog_ms: 1001,
                ..base_cfg()
            },
            Field::WatchdogMs,
        ),
        (
            DriveConfig {
                quick_stop_decel_raw: 0,
                ..base_cfg()
            },
            Field::QuickStopDecel,
        ),
        (
            DriveConfig {
                velocity_limit_raw: 0,
                ..base_cfg()
            },
            Field::VelocityLimit,
        ),
        (
            DriveConfig {
                velocity_limit_raw: 10_001,
                ..base_cfg()
            },
            Field::VelocityLimit,
        ),
        (
            DriveConfig {
                apply_right: false,
                apply_left: false,
                ..base_cfg()
            },
            Field::ConfigTarget,
        ),
    ] {
        assert_eq!(cfg.encode(), Err(EncodeError::OutOfRange(field)));
        assert_eq!(
            Message::decode(&cfg.encode_unchecked()),
            Err(DecodeError::OutOfRange { id: 0x060, field })
        );
    }

    let fr = FaultReport {
        side: Side::Left,
        code: FaultCode::GENERIC,
        flags: FaultFlags(0x8000),
        state: DriveState::Fault,
        rx_rejected: 0,
        alive: a(0),
    };
    assert_eq!(fr.encode(), Err(EncodeError::OutOfRange(Field::FaultFlags)));
    assert!(matches!(
        Message::decode(&fr.encode_unchecked()),
        Err(DecodeError::OutOfRange {
            field: Field::FaultFlags,
            ..
        })
    ));

    let mut hb = HostHeartbeat {
        state: HostState::Fault,
        alive: a(0),
    }
    .encode()
    .unwrap();
    hb.data[0] = 9;
    crc::seal(&mut hb);
    assert!(matches!(
        Message::decode(&hb),
        Err(DecodeError::OutOfRange {
            field: Field::HostState,
            ..
        })
    ));
    // Reserved high nibble of the alive byte.
    let mut vc = VelocityCommand::from_rad_s(0.0, 0.0, a(0))
        .unwrap()
        .encode()
        .unwrap();
    vc.data[6] |= 0x10;
    crc::seal(&mut vc);
    assert!(matches!(
        Message::decode(&vc),
        Err(DecodeError::OutOfRange {
            field: Field::Reserved,
            ..
        })
    ));
}

fn base_cfg() -> DriveConfig {
    DriveConfig::from_si(50, 50.0, 40.0, a(0)).unwrap()
}

#[test]
fn typed_decoders_reject_other_ids_and_extended_frames() {
    let hb = HostHeartbeat {
        state: HostState::Running,
        alive: a(0),
    }
    .encode()
    .unwrap();
    assert_eq!(
        VelocityCommand::decode(&hb),
        Err(DecodeError::WrongId {
            expected: 0x100,
            got: 0x700
        })
    );
    assert!(matches!(
        RollerStatus::decode(&hb),
        Err(DecodeError::WrongId { .. })
    ));
    let mut ext = hb;
    ext.extended = true;
    assert_eq!(Message::decode(&ext), Err(DecodeError::ExtendedId));
    assert_eq!(HostHeartbeat::decode(&ext), Err(DecodeError::ExtendedId));
    assert_eq!(
        Message::decode(&CanFrame::new(0x7FF, &[1, 2]).unwrap()),
        Err(DecodeError::UnknownId { id: 0x7FF })
    );
    let mut huge = hb;
    huge.id = 0x1_0700;
    assert!(matches!(
        Message::decode(&huge),
        Err(DecodeError::UnknownId { .. })
    ));
}

#[test]
fn frame_constructor_validation() {
    assert_eq!(CanFrame::new(0x800, &[]), Err(FrameError::IdOutOfRange));
    assert_eq!(CanFrame::new(0x1, &[0; 9]), Err(FrameError::TooLong));
    assert_eq!(
        CanFrame::new_fd(0x1, &[0; 13]),
        Err(FrameError::InvalidFdLength)
    );
    assert!(CanFrame::new_fd(0x1, &[0; 64]).is_ok());
    assert_eq!(CanFrame::new_fd(0x1, &[0; 65]), Err(FrameError::TooLong));
    assert!(CanFrame::new_extended(0x1FFF_FFFF, false, &[]).is_ok());
    assert_eq!(
        CanFrame::new_extended(0x2000_0000, false, &[]),
        Err(FrameError::IdOutOfRange)
    );
}

#[test]
fn units_helpers() {
    use units::*;
    assert_eq!(moment_to_raw(12.345), Ok(1235));
    assert_eq!(moment_to_raw(-327.67), Ok(-32767));
    assert!(moment_to_raw(400.0).is_err());
    assert!(moment_to_raw(f64::NAN).is_err());
    assert_eq!(moment_to_raw_saturating(1e9), 32767);
    assert_eq!(moment_to_raw_saturating(-1e9), -32767);
    assert_eq!(moment_to_raw_saturating(f64::NAN), 0);
    let cpr = DEFAULT_COUNTS_PER_WHEEL_REV;
    assert!((counts_to_rad(cpr as i64, cpr) - core::f64::consts::TAU).abs() < 1e-12);
    assert_eq!(
        rad_to_counts_wrapping(core::f64::consts::TAU, cpr),
        cpr as i32
    );
    // 10_000 revolutions wraps the i32 counter; the wrapped value is still consistent.
    let big = rad_to_counts_wrapping(10_000.0 * core::f64::consts::TAU, cpr);
    assert_eq!(big, (10_000i64 * cpr as i64) as i32);
    assert_eq!(
        count_delta(
            rad_to_counts_wrapping(10_000.5 * core::f64::consts::TAU, cpr),
            big
        ),
        (cpr / 2) as i32
    );
    assert_eq!(rad_to_counts_wrapping(f64::NAN, cpr), 0);
    assert_eq!(
        decel_to_raw(0.0),
        Err(EncodeError::OutOfRange(Field::QuickStopDecel))
    );
    assert_eq!(velocity_limit_to_raw(100.0), Ok(10_000));
    assert!(velocity_limit_to_raw(100.01).is_err());
}

#[test]
fn candump_parse_rejects_malformed_lines() {
    use candump::{parse_line, ParseError};
    assert_eq!(
        parse_line("vcan0 123#00").unwrap_err(),
        ParseError::Timestamp
    );
    assert_eq!(
        parse_line("(1.5) vcan0 123#00").unwrap_err(),
        ParseError::Timestamp
    );
    assert_eq!(parse_line("(1.000005)").unwrap_err(), ParseError::Interface);
    assert_eq!(
        parse_line("(1.000005) vcan0 123#0").unwrap_err(),
        ParseError::Frame
    );
    assert_eq!(
        parse_line("(1.000005) vcan0 12G#00").unwrap_err(),
        ParseError::Frame
    );
    assert_eq!(
        parse_line("(1.000005) vcan0 123#R").unwrap_err(),
        ParseError::Remote
    );
    assert!(matches!(
        parse_line("(1.000005) vcan0 123#000000000000000000").unwrap_err(),
        ParseError::Invalid(_)
    ));
    let l = parse_line("(1436509052.249713) vcan0 123#DEADBEEF").unwrap();
    assert_eq!(l.frame.payload(), &[0xDE, 0xAD, 0xBE, 0xEF]);
    assert_eq!(l.timestamp.subsec_micros(), 249_713);
    let l = parse_line("(0.000001) can1 12345678##1AABB").unwrap();
    assert!(l.frame.extended && l.frame.fd && l.frame.brs);
    assert_eq!(l.frame.payload(), &[0xAA, 0xBB]);
    let mut s = String::new();
    candump::write_line(
        &mut s,
        core::time::Duration::from_micros(1_500_000),
        "vcan0",
        &l.frame,
    )
    .unwrap();
    assert_eq!(s, "(1.500000) vcan0 12345678##1AABB");
}
