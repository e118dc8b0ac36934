use ergo_can_codec::busload::*;
use ergo_can_codec::*;

#[test]
fn crc_check_value_is_sae_j1850() {
    assert_eq!(crc::crc8(b"123456789"), 0x4B);
}

#[test]
fn bus_load_figures_match_field_notes() {
    assert_eq!(classic_frame_bits_worst_case(8), 135);
    let e = |n| ScheduleEntry {
        name: "x",
        len: 8,
        format: FrameFormat::Classic,
        rate: Rate::PerCycle(n),
    };
    let l3 = bus_load(&[e(3)], 2000.0, &BusTiming::CLASSIC_1M);
    let l4 = bus_load(&[e(4)], 2000.0, &BusTiming::CLASSIC_1M);
    assert!((l3 - 0.81).abs() < 1e-9, "{l3}");
    assert!((l4 - 1.08).abs() < 1e-9, "{l4}");
}

#[test]
fn status_roundtrip_smoke() {
    let s = RollerStatus {
        side: Side::Left,
        encoder_count: -5,
        moment_raw: 1234,
        state: DriveState::Enabled,
        alive: AliveCounter::new(7).unwrap(),
    };
    let f = s.encode().unwrap();
    assert_eq!(f.id, 0x182);
    assert_eq!(Message::decode(&f), Ok(Message::RollerStatus(s)));
}
