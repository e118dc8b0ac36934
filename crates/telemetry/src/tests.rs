//! Unit tests of the payload types: code round trips, the protocol-stage header,
//! fault names and bit-exact equality.

use super::*;

#[test]
fn state_codes_round_trip() {
    for s in LoopState::ALL {
        assert_eq!(LoopState::from_code(s.code()), Some(s));
    }
    assert_eq!(LoopState::from_code(6), None);
}

#[test]
fn a_protocol_stage_header_rides_in_the_kind_and_only_there() {
    let w = StageWire {
        index: 63,
        count: 64,
        shape: 0x5C,
        duration_s: 60.0,
        a: -1.5,
        b: f64::NAN,
    };
    let r = ControlRequest::protocol_stage(7, w);
    assert_eq!(r.command_kind(), Some(CommandKind::ProtocolStage));
    let back = r.stage_wire().unwrap();
    assert_eq!((back.index, back.count, back.shape), (63, 64, 0x5C));
    assert_eq!((back.duration_s, back.a), (60.0, -1.5));
    assert!(back.b.is_nan());
    // Upper bits on any other kind: unknown, not that kind.
    let mut bad = ControlRequest::new(CommandKind::Start, 1);
    bad.kind |= 1 << 8;
    assert_eq!(bad.command_kind(), None);
    assert_eq!(bad.stage_wire(), None);
    assert_eq!(ControlRequest::new(CommandKind::Stop, 1).stage_wire(), None);
}

#[test]
fn command_codes_round_trip() {
    for k in [
        CommandKind::Start,
        CommandKind::Stop,
        CommandKind::ResetFault,
        CommandKind::Status,
        CommandKind::SetDynamics,
        CommandKind::ProtocolStage,
    ] {
        assert_eq!(CommandKind::from_code(k.code()), Some(k));
    }
    assert_eq!(CommandKind::from_code(0), None);
    assert_eq!(CommandKind::from_code(7), None);
    for c in 0..=9 {
        assert_eq!(CommandResult::from_code(c).unwrap().code(), c);
    }
    assert_eq!(CommandResult::from_code(10), None);
}

#[test]
fn fault_names_cover_every_bit() {
    assert_eq!(fault::DEFINED.count_ones() as usize, fault::COUNT);
    assert_eq!(fault::name(0), "status-stale");
    assert_eq!(fault::name(12), "calibration");
    assert_eq!(fault::name(40), "unknown");
    assert_eq!(fault::RX_OVERFLOW, 1 << (fault::COUNT - 1));
    let names: Vec<_> = fault::names(fault::DRIVE_FAULT | fault::FOREIGN_MASTER).collect();
    assert_eq!(names, ["drive-fault", "foreign-master"]);
}

#[test]
fn bit_eq_sees_nan_payload_bits() {
    let mut a = TelemetrySample::EMPTY;
    a.moment_nm[0] = f64::NAN;
    let b = a;
    assert!(a.bit_eq(&b));
    assert_ne!(a, b); // PartialEq follows IEEE: NaN != NaN
    let mut c = a;
    c.fault_counters[3] = 1;
    assert!(!a.bit_eq(&c));
    let mut d = a;
    d.relay_dropped = 1;
    assert!(!a.bit_eq(&d));
}
