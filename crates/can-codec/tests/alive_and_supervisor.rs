use ergo_can_codec::*;

fn c(v: u8) -> AliveCounter {
    AliveCounter::new(v).unwrap()
}

#[test]
fn alive_counter_wraps_and_rejects_out_of_range() {
    assert_eq!(c(15).next(), c(0));
    assert_eq!(AliveCounter::new(16), None);
    assert_eq!(c(1).delta_from(c(15)), 2);
    let mut a = c(14);
    assert_eq!(a.advance(), c(14));
    assert_eq!(a.advance(), c(15));
    assert_eq!(a, c(0));
}

#[test]
fn in_sequence_stream_is_accepted_across_wrap() {
    let mut ch = AliveChecker::new(1);
    assert_eq!(ch.check(c(13)), Ok(AliveOk::First));
    for v in [14, 15, 0, 1, 2] {
        assert_eq!(ch.check(c(v)), Ok(AliveOk::InSequence { lost: 0 }), "{v}");
    }
}

#[test]
fn repeated_counter_is_rejected_and_state_kept() {
    let mut ch = AliveChecker::default();
    ch.check(c(5)).unwrap();
    assert_eq!(ch.check(c(5)), Err(AliveError::Repeated));
    assert_eq!(ch.check(c(5)), Err(AliveError::Repeated));
    assert_eq!(ch.check(c(6)), Ok(AliveOk::InSequence { lost: 0 }));
}

#[test]
fn small_loss_is_tolerated_and_reported() {
    let mut ch = AliveChecker::new(3);
    ch.check(c(0)).unwrap();
    assert_eq!(ch.check(c(3)), Ok(AliveOk::InSequence { lost: 2 }));
}

#[test]
fn jump_is_rejected_then_resynchronises() {
    let mut ch = AliveChecker::new(3);
    ch.check(c(0)).unwrap();
    assert_eq!(ch.check(c(6)), Err(AliveError::Jumped { delta: 6 }));
    // The next consecutive frame is accepted again.
    assert_eq!(ch.check(c(7)), Ok(AliveOk::InSequence { lost: 0 }));
}

#[test]
fn old_frame_is_reordered_and_does_not_move_reference() {
    let mut ch = AliveChecker::new(3);
    for v in 0..=5 {
        ch.check(c(v)).unwrap();
    }
    assert_eq!(ch.check(c(3)), Err(AliveError::Reordered { behind: 2 }));
    assert_eq!(ch.last(), Some(c(5)));
    assert_eq!(ch.check(c(6)), Ok(AliveOk::InSequence { lost: 0 }));
}

#[test]
fn replayed_old_sequence_cannot_hijack_until_it_is_a_consistent_stream() {
    // A replayer injecting one stale frame between fresh ones never gets accepted.
    let mut ch = AliveChecker::new(3);
    ch.check(c(8)).unwrap();
    for k in 0..20u8 {
        let fresh = c((9 + k) % 16);
        let stale = c((fresh.get() + 16 - 5) % 16);
        assert!(ch.check(stale).is_err(), "stale {stale:?} accepted");
        assert!(ch.check(fresh).is_ok(), "fresh {fresh:?} rejected");
    }
}

#[test]
fn long_outage_in_backward_half_recovers_after_resync_run() {
    // 10 frames lost: the stream continues 11 ahead, i.e. "5 behind" modulo 16.
    let mut ch = AliveChecker::new(3);
    ch.check(c(0)).unwrap();
    let mut accepted_at = None;
    for k in 0..6u8 {
        if ch.check(c(11 + k)).is_ok() {
            accepted_at = Some(k);
            break;
        }
    }
    // RESYNC_AFTER consecutive in-sequence rejected frames → the next one is accepted.
    assert_eq!(accepted_at, Some(AliveChecker::RESYNC_AFTER));
}

#[test]
fn staleness_counts_cycles_since_last_accept() {
    let mut ch = AliveChecker::default();
    assert!(ch.is_stale(100), "never received is stale");
    ch.check(c(0)).unwrap();
    assert_eq!(ch.age_cycles(), 0);
    ch.tick();
    ch.tick();
    assert_eq!(ch.age_cycles(), 2);
    assert!(!ch.is_stale(2));
    ch.tick();
    assert!(ch.is_stale(2));
    // A rejected (repeated) frame does not refresh.
    assert!(ch.check(c(0)).is_err());
    assert!(ch.is_stale(2));
    ch.check(c(1)).unwrap();
    assert!(!ch.is_stale(2));
}

fn status(alive: u8) -> CanFrame {
    RollerStatus {
        side: Side::Right,
        encoder_count: 1000,
        moment_raw: 250,
        state: DriveState::Enabled,
        alive: c(alive),
    }
    .encode()
    .unwrap()
}

#[test]
fn supervisor_accepts_valid_stream_and_counts_every_rejection_reason() {
    let mut sup = RxSupervisor::new(3);
    assert!(sup.accept(&status(0)).is_ok());
    assert!(sup.accept(&status(1)).is_ok());
    // Replay.
    assert_eq!(
        sup.accept(&status(1)),
        Err(Rejection::Alive {
            id: ids::ROLLER_STATUS_RIGHT,
            error: AliveError::Repeated
        })
    );
    // Stale.
    assert!(matches!(
        sup.accept(&status(0)),
        Err(Rejection::Alive {
            error: AliveError::Reordered { .. },
            ..
        })
    ));
    // Corrupted.
    let mut bad = status(2);
    bad.data[0] ^= 1;
    assert!(matches!(
        sup.accept(&bad),
        Err(Rejection::Decode(DecodeError::Crc { .. }))
    ));
    // Out of range (valid CRC).
    let oor = VelocityCommand {
        right_raw: 2_000_000,
        left_raw: 0,
        alive: c(0),
    }
    .encode_unchecked();
    assert!(matches!(
        sup.accept(&oor),
        Err(Rejection::Decode(DecodeError::OutOfRange { .. }))
    ));
    // Wrong length and unknown id.
    let mut short = status(2);
    short.len = 7;
    assert!(sup.accept(&short).is_err());
    assert!(sup.accept(&CanFrame::new(0x123, &[0]).unwrap()).is_err());
    // Lost frame (2 → 4), still accepted.
    assert!(sup.accept(&status(2)).is_ok());
    assert!(sup.accept(&status(4)).is_ok());
    // Separate streams are independent: left roller starts fresh.
    let left = RollerStatus {
        side: Side::Left,
        encoder_count: 0,
        moment_raw: 0,
        state: DriveState::Enabled,
        alive: c(9),
    }
    .encode()
    .unwrap();
    assert!(sup.accept(&left).is_ok());

    let k = sup.counters();
    assert_eq!(k.accepted, 5);
    assert_eq!(k.lost, 1);
    assert_eq!(k.repeated, 1);
    assert_eq!(k.reordered, 1);
    assert_eq!(k.crc, 1);
    assert_eq!(k.out_of_range, 1);
    assert_eq!(k.wrong_length, 1);
    assert_eq!(k.unknown_id, 1);
    assert_eq!(k.rejected(), 6);
    assert_eq!(k.rejected_protocol(), 5);
}

#[test]
fn supervisor_staleness_per_id() {
    let mut sup = RxSupervisor::default();
    sup.accept(&status(0)).unwrap();
    sup.tick();
    sup.tick();
    assert_eq!(sup.age_cycles(ids::ROLLER_STATUS_RIGHT), 2);
    assert_eq!(sup.age_cycles(ids::ROLLER_STATUS_LEFT), u32::MAX);
    assert_eq!(sup.age_cycles(0x123), u32::MAX);
}

#[test]
fn tx_alive_counts_per_id() {
    let mut tx = TxAlive::new();
    assert_eq!(tx.next(ids::VELOCITY_COMMAND), c(0));
    assert_eq!(tx.next(ids::VELOCITY_COMMAND), c(1));
    assert_eq!(tx.next(ids::HOST_HEARTBEAT), c(0));
    for _ in 0..14 {
        tx.next(ids::VELOCITY_COMMAND);
    }
    assert_eq!(tx.next(ids::VELOCITY_COMMAND), c(0));
}
