//! Unit tests of the fault script parser and of the frame-fault decorator.

use super::*;
use ergo_can_codec::{
    crc, AliveCounter, CanFrame, DecodeError, DriveState, Message, RollerStatus, Side,
};
use ergo_drivers::{CanTransport, Received};

#[test]
fn parses_the_documented_examples() {
    let s = FaultScript::parse(
        "at=2.0s drop-status=100ms; at=1s delay-status-left=200ms by=5ms; at=3s moment-jump-right=15 for=1s; at=4s drive-fault-left; at=5s freeze=30ms; at=500ms corrupt-cmd=10ms",
    )
    .unwrap();
    assert_eq!(s.items.len(), 6);
    assert_eq!(
        s.items[0],
        FaultItem {
            at_ns: 2_000_000_000,
            duration_ns: Some(100_000_000),
            action: FaultAction::Frame(FrameAction::Drop, FrameTarget::Status(None)),
        }
    );
    assert_eq!(
        s.items[1].action,
        FaultAction::Frame(
            FrameAction::Delay(5_000_000),
            FrameTarget::Status(Some(Side::Left))
        )
    );
    assert_eq!(
        s.items[2].action,
        FaultAction::MomentJump(Some(Side::Right), 15.0)
    );
    assert_eq!(s.items[2].duration_ns, Some(1_000_000_000));
    assert_eq!(s.items[3].action, FaultAction::DriveFault(Some(Side::Left)));
    assert_eq!(s.items[4].action, FaultAction::Freeze);
    assert_eq!(s.items[5].at_ns, 500_000_000);
    assert_eq!(s.frame_faults().len(), 3);
}

#[test]
fn parse_errors_are_specific() {
    for (text, needle) in [
        ("drop-status=100ms", "at=TIME"),
        ("at=1s", "missing action"),
        ("at=1s drop-bogus=1s", "unknown frame target 'bogus'"),
        ("at=1s drop-status", "needs a duration"),
        ("at=xs drop-status=1s", "'xs' is not a valid start time"),
        ("at=1s explode=1s", "unknown action 'explode'"),
        ("at=1s stuck-encoder-middle=1s", "unknown side 'middle'"),
        ("at=1s drop-status=1s freeze=1s", "more than one action"),
    ] {
        let e = FaultScript::parse(text).unwrap_err().to_string();
        assert!(e.contains(needle), "{text}: {e}");
    }
}

fn status(alive: u8) -> CanFrame {
    RollerStatus {
        side: Side::Right,
        encoder_count: 1000 + alive as i32,
        moment_raw: 5,
        state: DriveState::Enabled,
        alive: AliveCounter::new(alive).unwrap(),
    }
    .encode_unchecked()
}

/// Sends one status frame per ms for 20 ms through a decorator with `fault` active
/// from 5 to 10 ms; returns what the peer got (frame, receive time in ms).
fn run(fault: &str) -> (Vec<(CanFrame, u64)>, InjectionCounters) {
    let (a, mut b) = ergo_drivers::pair(64);
    let mut t = FaultyTransport::new(a, &FaultScript::parse(fault).unwrap());
    let mut got = Vec::new();
    for ms in 0..40u64 {
        t.set_time_ns(ms * 1_000_000);
        if ms < 20 {
            t.send(&status((ms % 16) as u8)).unwrap();
        }
        t.pump();
        while let Ok(Some(Received::Frame { frame, .. })) = b.try_recv() {
            got.push((frame, ms));
        }
    }
    (got, t.injection_counters())
}

#[test]
fn each_frame_fault_does_what_it_says() {
    let (clean, _) = run("at=100s drop-status=1ms");
    assert_eq!(clean.len(), 20);

    let (got, c) = run("at=5ms drop-status=5ms");
    assert_eq!(got.len(), 15);
    assert_eq!(c.dropped, 5);
    assert!(got
        .iter()
        .all(|(f, _)| !(5..10).contains(&(f.data[6] >> 4))));

    let (got, c) = run("at=5ms delay-status-right=5ms by=3ms");
    assert_eq!(got.len(), 20);
    assert_eq!(c.delayed, 5);
    // Frame 5 arrives at 8 ms, after frame 7 (not delayed? it is: 5..10 all delayed).
    let f5 = got.iter().find(|(f, _)| f.data[6] >> 4 == 5).unwrap();
    assert_eq!(f5.1, 8);
    let f12 = got.iter().find(|(f, _)| f.data[6] >> 4 == 12).unwrap();
    assert_eq!(f12.1, 12);
    // Delayed frames overtaken by the undelayed ones: 10 and 11 arrive before 8 / 9? No:
    // 8 and 9 release at 11/12 ms, 10 is sent at 10 ms -> arrives before 8.
    let order: Vec<u8> = got.iter().map(|(f, _)| f.data[6] >> 4).collect();
    let pos = |v: u8| order.iter().position(|&x| x == v).unwrap();
    assert!(pos(10) < pos(8));

    let (got, c) = run("at=5ms duplicate-tx=2ms");
    assert_eq!(got.len(), 22);
    assert_eq!(c.duplicated, 2);

    let (got, c) = run("at=5ms reorder-status=4ms");
    assert_eq!(got.len(), 20);
    assert_eq!(c.reordered, 2);
    let order: Vec<u8> = got.iter().map(|(f, _)| f.data[6] >> 4).collect();
    assert_eq!(&order[4..10], &[4, 6, 5, 8, 7, 9]);

    let (got, c) = run("at=5ms corrupt-status=5ms");
    assert_eq!(c.corrupted, 5);
    let bad = got
        .iter()
        .filter(|(f, _)| matches!(Message::decode(f), Err(DecodeError::Crc { .. })))
        .count();
    assert_eq!(bad, 5);

    let (got, c) = run("at=5ms out-of-range-status=5ms");
    assert_eq!(c.out_of_range, 5);
    let oor = got
        .iter()
        .filter(|(f, _)| matches!(Message::decode(f), Err(DecodeError::OutOfRange { .. })))
        .count();
    assert_eq!(oor, 5);
    assert!(got.iter().all(|(f, _)| crc::verify(f)), "CRC resealed");

    let (got, c) = run("at=5ms replay-status=1ms");
    assert_eq!(c.replayed, 1);
    let alive: Vec<u8> = got.iter().map(|(f, _)| f.data[6] >> 4).collect();
    assert_eq!(
        &alive[3..7],
        &[3, 4, 4, 6],
        "frame 5 replaced by a copy of frame 4"
    );
}

#[test]
fn rx_direction_faults_apply_to_received_frames() {
    let (a, mut b) = ergo_drivers::pair(64);
    let mut t = FaultyTransport::new(a, &FaultScript::parse("at=0s drop-rx=1s").unwrap());
    b.send(&status(1)).unwrap();
    assert!(t.try_recv().unwrap().is_none());
    assert_eq!(t.injection_counters().dropped, 1);
    t.set_time_ns(2_000_000_000);
    b.send(&status(2)).unwrap();
    assert!(t.try_recv().unwrap().is_some());
}
