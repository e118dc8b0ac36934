use ergo_can_codec::busload::*;

fn per_cycle(n: u16, len: u8, format: FrameFormat) -> ScheduleEntry {
    ScheduleEntry {
        name: "f",
        len,
        format,
        rate: Rate::PerCycle(n),
    }
}

#[test]
fn classic_frame_lengths_match_the_formula_table() {
    // 8s + 47 + floor((34 + 8s - 1) / 4): field notes §3.2.
    assert_eq!(classic_frame_bits_worst_case(0), 55);
    assert_eq!(classic_frame_bits_worst_case(1), 65);
    assert_eq!(classic_frame_bits_worst_case(6), 115);
    assert_eq!(classic_frame_bits_worst_case(8), 135);
    assert_eq!(classic_frame_bits_worst_case(3), 85);
    assert_eq!(classic_frame_bits_worst_case(4), 95);
}

#[test]
fn three_frames_at_2khz_is_81_percent_four_is_108() {
    let t = BusTiming::CLASSIC_1M;
    let l3 = bus_load(&[per_cycle(3, 8, FrameFormat::Classic)], 2000.0, &t);
    let l4 = bus_load(&[per_cycle(4, 8, FrameFormat::Classic)], 2000.0, &t);
    assert!((l3 - 0.81).abs() < 1e-12);
    assert!((l4 - 1.08).abs() < 1e-12);
    assert!(check_bus_load(
        &[per_cycle(3, 8, FrameFormat::Classic)],
        2000.0,
        &t,
        MAX_BUS_LOAD
    )
    .is_ok());
    let e = check_bus_load(
        &[per_cycle(4, 8, FrameFormat::Classic)],
        2000.0,
        &t,
        MAX_BUS_LOAD,
    )
    .unwrap_err();
    assert!((e.load - 1.08).abs() < 1e-12);
    assert_eq!(
        e.to_string(),
        "worst-case CAN bus load 108.0 % exceeds the 85 % limit"
    );
}

#[test]
fn protocol_schedule_figures() {
    let classic = ergometer_schedule(FrameFormat::Classic, DEFAULT_HEARTBEAT_HZ);
    let t = BusTiming::CLASSIC_1M;
    let l2k = bus_load(&classic, 2000.0, &t);
    let l1k = bus_load(&classic, 1000.0, &t);
    // 81 % for the cyclic frames + 10 Hz × (95 + 85 + 2 × 95) bits = 0.37 %.
    assert!(
        (l2k - (0.81 + 10.0 * (95.0 + 85.0 + 2.0 * 95.0) / 1e6)).abs() < 1e-12,
        "{l2k}"
    );
    assert!(l2k < MAX_BUS_LOAD);
    assert!((l1k - (0.405 + 0.0037)).abs() < 1e-9, "{l1k}");
    // The same schedule at 2.2 kHz is over the limit.
    assert!(check_bus_load(&classic, 2200.0, &t, MAX_BUS_LOAD).is_err());
}

#[test]
fn fd_frame_times_are_in_the_field_notes_ranges() {
    let t = BusTiming::FD_1M_5M;
    let t8 = frame_time_worst_case_s(8, FrameFormat::Fd { brs: true }, &t) * 1e6;
    let t64 = frame_time_worst_case_s(64, FrameFormat::Fd { brs: true }, &t) * 1e6;
    assert!((50.0..=57.0).contains(&t8), "{t8} µs");
    assert!((140.0..=171.0).contains(&t64), "{t64} µs");
    // 4 × 8-byte FD frames at 2 kHz: 40-46 %.
    let l = bus_load(
        &[per_cycle(4, 8, FrameFormat::Fd { brs: true })],
        2000.0,
        &t,
    );
    assert!((0.40..=0.46).contains(&l), "{l}");
    // Without BRS an FD frame is slower than classic.
    let nobrs = frame_time_worst_case_s(8, FrameFormat::Fd { brs: false }, &t);
    assert!(nobrs > frame_time_worst_case_s(8, FrameFormat::Classic, &t));
    // Padding to a valid FD length.
    assert_eq!(fd_padded_len(9), 12);
    assert_eq!(fd_padded_len(33), 48);
    assert_eq!(fd_padded_len(200), 64);
}

#[test]
fn invalid_inputs_are_refused_not_nan_accepted() {
    let s = [per_cycle(1, 8, FrameFormat::Classic)];
    for hz in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(check_bus_load(&s, hz, &BusTiming::CLASSIC_1M, MAX_BUS_LOAD).is_err());
    }
    let bad = BusTiming {
        nominal_bps: 0.0,
        data_bps: 1e6,
    };
    assert!(check_bus_load(&s, 1000.0, &bad, MAX_BUS_LOAD).is_err());
}
