//! The shared transport conformance suite against the in-process transport (the HIL
//! suite runs the same cases against SocketCAN on vcan).
use ergo_drivers::{conformance, inproc, CanTransport};

fn opts() -> conformance::Options {
    conformance::Options {
        flood_frames: 1000,
        ..Default::default()
    }
}

macro_rules! case_tests {
    ($($name:ident),* $(,)?) => {$(
        #[test]
        fn $name() {
            let r = conformance::run_one(stringify!($name), || inproc::pair(64), &opts())
                .expect("case exists");
            if let Err(e) = r.outcome {
                panic!("{}: {e}", r.name);
            }
        }
    )*};
}

case_tests!(
    empty_receive_returns_none,
    every_message_round_trips_classic,
    every_message_round_trips_fd,
    both_directions,
    order_is_preserved,
    extended_and_edge_frames,
    invalid_frames_rejected_on_send,
    corruption_passes_transport_and_codec_rejects,
    flood_never_blocks_drops_are_counted,
    counters_track_traffic,
    receive_timestamps_consistent,
);

#[test]
fn every_case_has_a_test_here() {
    // Keeps the macro list above in sync with the suite.
    assert_eq!(conformance::case_names().len(), 11);
}

#[test]
fn run_all_passes_and_reports_summary() {
    let report = conformance::run_all(|| inproc::pair(64), &opts());
    assert!(report.all_passed(), "{report}");
    assert!(
        report.to_string().ends_with("11 passed, 0 failed"),
        "{report}"
    );
}

#[test]
fn classic_only_endpoints_refuse_fd_in_the_suite() {
    let report = conformance::run_all(
        || {
            let (a, b) = inproc::pair(64);
            (a.classic_only(), b.classic_only())
        },
        &opts(),
    );
    assert!(report.all_passed(), "{report}");
    assert!(!inproc::pair(1).0.classic_only().supports_fd());
}
