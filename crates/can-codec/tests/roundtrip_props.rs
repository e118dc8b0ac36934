//! Property tests: every message round-trips, and every single-byte corruption, wrong
//! ID, wrong length and out-of-range value is rejected.
use ergo_can_codec::*;
use proptest::prelude::*;

fn side() -> impl Strategy<Value = Side> {
    prop_oneof![Just(Side::Right), Just(Side::Left)]
}
fn alive() -> impl Strategy<Value = AliveCounter> {
    (0u8..16).prop_map(AliveCounter::from_nibble)
}
fn drive_state() -> impl Strategy<Value = DriveState> {
    (0u8..5).prop_map(|v| DriveState::from_raw(v).unwrap())
}
fn host_state() -> impl Strategy<Value = HostState> {
    (0u8..4).prop_map(|v| HostState::from_raw(v).unwrap())
}
fn velocity_raw() -> impl Strategy<Value = i32> {
    -units::VELOCITY_RAW_MAX..=units::VELOCITY_RAW_MAX
}
fn control_bits() -> impl Strategy<Value = ControlBits> {
    (0u8..8).prop_map(ControlBits)
}

fn roller_status() -> impl Strategy<Value = RollerStatus> {
    (side(), any::<i32>(), any::<i16>(), drive_state(), alive()).prop_map(
        |(side, encoder_count, moment_raw, state, alive)| RollerStatus {
            side,
            encoder_count,
            moment_raw,
            state,
            alive,
        },
    )
}
fn velocity_command() -> impl Strategy<Value = VelocityCommand> {
    (velocity_raw(), velocity_raw(), alive()).prop_map(|(right_raw, left_raw, alive)| {
        VelocityCommand {
            right_raw,
            left_raw,
            alive,
        }
    })
}
fn drive_control() -> impl Strategy<Value = DriveControl> {
    (control_bits(), control_bits(), alive()).prop_map(|(right, left, alive)| DriveControl {
        right,
        left,
        alive,
    })
}
fn drive_config() -> impl Strategy<Value = DriveConfig> {
    (
        1u16..=1000,
        1u16..=u16::MAX,
        1u16..=10_000,
        (any::<bool>(), any::<bool>()).prop_filter("a target", |(r, l)| *r || *l),
        alive(),
    )
        .prop_map(|(w, d, v, (r, l), alive)| DriveConfig {
            watchdog_ms: w,
            quick_stop_decel_raw: d,
            velocity_limit_raw: v,
            apply_right: r,
            apply_left: l,
            alive,
        })
}
fn host_heartbeat() -> impl Strategy<Value = HostHeartbeat> {
    (host_state(), alive()).prop_map(|(state, alive)| HostHeartbeat { state, alive })
}
fn drive_heartbeat() -> impl Strategy<Value = DriveHeartbeat> {
    (side(), drive_state(), any::<u8>(), alive()).prop_map(|(side, state, rx_rejected, alive)| {
        DriveHeartbeat {
            side,
            state,
            rx_rejected,
            alive,
        }
    })
}
fn fault_report() -> impl Strategy<Value = FaultReport> {
    (
        side(),
        any::<u16>(),
        0u16..=FaultFlags::DEFINED,
        drive_state(),
        any::<u8>(),
        alive(),
    )
        .prop_map(
            |(side, code, flags, state, rx_rejected, alive)| FaultReport {
                side,
                code: FaultCode(code),
                flags: FaultFlags(flags),
                state,
                rx_rejected,
                alive,
            },
        )
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        roller_status().prop_map(Message::RollerStatus),
        velocity_command().prop_map(Message::VelocityCommand),
        drive_control().prop_map(Message::DriveControl),
        drive_config().prop_map(Message::DriveConfig),
        host_heartbeat().prop_map(Message::HostHeartbeat),
        drive_heartbeat().prop_map(Message::DriveHeartbeat),
        fault_report().prop_map(Message::FaultReport),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn roller_status_round_trips(m in roller_status()) {
        let f = m.encode().unwrap();
        prop_assert_eq!(f.id, m.side.status_id() as u32);
        prop_assert_eq!(RollerStatus::decode(&f), Ok(m));
        prop_assert_eq!(Message::decode(&f), Ok(Message::RollerStatus(m)));
    }

    #[test]
    fn velocity_command_round_trips(m in velocity_command()) {
        let f = m.encode().unwrap();
        prop_assert_eq!(VelocityCommand::decode(&f), Ok(m));
        prop_assert_eq!(Message::decode(&f), Ok(Message::VelocityCommand(m)));
    }

    #[test]
    fn drive_control_round_trips(m in drive_control()) {
        let f = m.encode().unwrap();
        prop_assert_eq!(DriveControl::decode(&f), Ok(m));
        prop_assert_eq!(Message::decode(&f), Ok(Message::DriveControl(m)));
    }

    #[test]
    fn drive_config_round_trips(m in drive_config()) {
        let f = m.encode().unwrap();
        prop_assert_eq!(DriveConfig::decode(&f), Ok(m));
        prop_assert_eq!(Message::decode(&f), Ok(Message::DriveConfig(m)));
    }

    #[test]
    fn host_heartbeat_round_trips(m in host_heartbeat()) {
        let f = m.encode().unwrap();
        prop_assert_eq!(HostHeartbeat::decode(&f), Ok(m));
        prop_assert_eq!(Message::decode(&f), Ok(Message::HostHeartbeat(m)));
    }

    #[test]
    fn drive_heartbeat_round_trips(m in drive_heartbeat()) {
        let f = m.encode().unwrap();
        prop_assert_eq!(DriveHeartbeat::decode(&f), Ok(m));
        prop_assert_eq!(Message::decode(&f), Ok(Message::DriveHeartbeat(m)));
    }

    #[test]
    fn fault_report_round_trips(m in fault_report()) {
        let f = m.encode().unwrap();
        prop_assert_eq!(FaultReport::decode(&f), Ok(m));
        prop_assert_eq!(Message::decode(&f), Ok(Message::FaultReport(m)));
    }

    #[test]
    fn fd_framing_round_trips(m in message()) {
        let f = m.encode().unwrap().into_fd();
        prop_assert!(f.validate().is_ok());
        prop_assert_eq!(Message::decode(&f), Ok(m));
    }

    /// CRC-8 detects every single-bit error and every error burst within one byte
    /// (any burst of length <= 8), so flipping any bits of any single payload byte,
    /// including the CRC byte itself, must fail.
    #[test]
    fn any_single_byte_corruption_is_rejected(m in message(), pos in 0usize..8, flip in 1u8..=255) {
        let mut f = m.encode().unwrap();
        let pos = pos % f.len as usize;
        f.data[pos] ^= flip;
        let r = Message::decode(&f);
        prop_assert!(matches!(r, Err(DecodeError::Crc { .. })), "{:?} → {:?}", f, r);
    }

    /// A valid frame moved to any other protocol ID (same length) fails: the CRC covers
    /// the ID.
    #[test]
    fn frame_on_wrong_id_is_rejected(m in message(), k in 0usize..ids::ALL.len()) {
        let mut f = m.encode().unwrap();
        let other = ids::ALL[k];
        prop_assume!(other as u32 != f.id);
        f.id = other as u32;
        let r = Message::decode(&f);
        prop_assert!(
            matches!(r, Err(DecodeError::Crc { .. }) | Err(DecodeError::WrongLength { .. })),
            "{:?} → {:?}", f, r
        );
    }

    #[test]
    fn wrong_length_is_rejected(m in message(), len in 0u8..=8) {
        let mut f = m.encode().unwrap();
        prop_assume!(len != f.len);
        let orig = f.len;
        f.len = len;
        // Re-seal so only the length is wrong.
        crc::seal(&mut f);
        prop_assert_eq!(
            Message::decode(&f),
            Err(DecodeError::WrongLength { id: m.id(), expected: orig, got: len })
        );
    }

    #[test]
    fn out_of_range_velocity_is_rejected(
        v in prop_oneof![(units::VELOCITY_RAW_MAX + 1)..=0x7F_FFFF, -0x80_0000..-units::VELOCITY_RAW_MAX],
        right in any::<bool>(),
    ) {
        let mut m = VelocityCommand { right_raw: 0, left_raw: 0, alive: AliveCounter::ZERO };
        if right { m.right_raw = v } else { m.left_raw = v }
        let field = if right { Field::VelocityRight } else { Field::VelocityLeft };
        prop_assert_eq!(m.encode(), Err(EncodeError::OutOfRange(field)));
        // Built anyway (fault injection) with a valid CRC: the decoder still refuses it.
        let f = m.encode_unchecked();
        prop_assert_eq!(
            Message::decode(&f),
            Err(DecodeError::OutOfRange { id: ids::VELOCITY_COMMAND, field })
        );
    }

    #[test]
    fn si_velocity_conversion_is_within_half_lsb(v in -100.0f64..=100.0) {
        let raw = units::velocity_to_raw(v).unwrap();
        prop_assert!((units::velocity_from_raw(raw) - v).abs() <= 0.5e-4 + 1e-12);
    }

    #[test]
    fn encoder_wrapping_delta_is_exact(start in any::<i32>(), d in -1_000_000i32..1_000_000) {
        let end = start.wrapping_add(d);
        prop_assert_eq!(units::count_delta(end, start), d);
    }

    #[test]
    fn candump_lines_round_trip(m in message(), fd in any::<bool>(), s in 0u64..4_000_000_000, us in 0u32..1_000_000) {
        let mut f = m.encode().unwrap();
        if fd { f = f.into_fd(); }
        let mut line = String::new();
        let ts = core::time::Duration::new(s, us * 1000);
        candump::write_line(&mut line, ts, "vcan0", &f).unwrap();
        let p = candump::parse_line(&line).unwrap();
        prop_assert_eq!(p.timestamp, ts);
        prop_assert_eq!(p.iface, "vcan0");
        prop_assert_eq!(p.frame, f);
    }

    /// Decoding arbitrary bytes never panics, and anything accepted re-encodes to the
    /// identical frame (no two wire forms for one message).
    #[test]
    fn arbitrary_frames_never_panic_and_accepted_ones_are_canonical(
        id in 0u32..0x800, len in 0u8..=8, data in any::<[u8; 8]>(), seal in any::<bool>()
    ) {
        let mut f = CanFrame { id, len, ..CanFrame::default() };
        f.data[..8].copy_from_slice(&data);
        if seal { crc::seal(&mut f); }
        if let Ok(m) = Message::decode(&f) {
            let g = m.encode().unwrap();
            prop_assert_eq!(g.payload(), f.payload());
            prop_assert_eq!(g.id, f.id);
        }
    }
}
