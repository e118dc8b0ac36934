//! The conformance cases, each a function of a fresh transport pair, their registry
//! and the helpers they share.

use super::{sample_messages, CaseFn, Options};
use crate::transport::{CanTransport, Received, SendError};
use ergo_can_codec::{
    AliveCounter, CanFrame, DecodeError, DriveState, Message, RollerStatus, Side, VelocityCommand,
};
use std::time::{Duration, Instant};

pub(super) fn cases<T: CanTransport>() -> Vec<(&'static str, CaseFn<T>)> {
    vec![
        (
            "empty_receive_returns_none",
            empty_receive_returns_none::<T>,
        ),
        (
            "every_message_round_trips_classic",
            every_message_round_trips_classic::<T>,
        ),
        (
            "every_message_round_trips_fd",
            every_message_round_trips_fd::<T>,
        ),
        ("both_directions", both_directions::<T>),
        ("order_is_preserved", order_is_preserved::<T>),
        ("extended_and_edge_frames", extended_and_edge_frames::<T>),
        (
            "invalid_frames_rejected_on_send",
            invalid_frames_rejected_on_send::<T>,
        ),
        (
            "corruption_passes_transport_and_codec_rejects",
            corruption_passes_transport::<T>,
        ),
        (
            "flood_never_blocks_drops_are_counted",
            flood_never_blocks::<T>,
        ),
        ("counters_track_traffic", counters_track_traffic::<T>),
        (
            "receive_timestamps_consistent",
            receive_timestamps_consistent::<T>,
        ),
    ]
}

fn recv_frame<T: CanTransport>(t: &mut T, opts: &Options) -> Result<CanFrame, String> {
    let start = Instant::now();
    loop {
        match t.try_recv() {
            Ok(Some(Received::Frame { frame, .. })) => return Ok(frame),
            Ok(Some(Received::BusError(e))) => {
                return Err(format!("unexpected bus error event {e:?}"));
            }
            Ok(None) => {}
            Err(e) => return Err(format!("try_recv failed: {e}")),
        }
        if start.elapsed() > opts.max_wait {
            return Err(format!("no frame within {:?}", opts.max_wait));
        }
        std::thread::sleep(opts.poll_interval);
    }
}

/// Drains everything that arrives until `quiet` passes with nothing new (bounded by
/// `max_wait` overall).
fn drain<T: CanTransport>(
    t: &mut T,
    opts: &Options,
    quiet: Duration,
) -> Result<Vec<CanFrame>, String> {
    let mut out = Vec::new();
    let start = Instant::now();
    let mut last = Instant::now();
    loop {
        match t.try_recv() {
            Ok(Some(Received::Frame { frame, .. })) => {
                out.push(frame);
                last = Instant::now();
                continue;
            }
            Ok(Some(Received::BusError(e))) => {
                return Err(format!("unexpected bus error event {e:?}"));
            }
            Ok(None) => {}
            Err(e) => return Err(format!("try_recv failed: {e}")),
        }
        if last.elapsed() > quiet || start.elapsed() > opts.max_wait {
            return Ok(out);
        }
        std::thread::sleep(opts.poll_interval);
    }
}

fn same_frame(a: &CanFrame, b: &CanFrame) -> bool {
    a.id == b.id
        && a.extended == b.extended
        && a.fd == b.fd
        && (!a.fd || a.brs == b.brs)
        && a.payload() == b.payload()
}

fn send_ok<T: CanTransport>(t: &mut T, f: &CanFrame) -> Result<(), String> {
    t.send(f).map_err(|e| format!("send {f:?} failed: {e}"))
}

fn empty_receive_returns_none<T: CanTransport>(
    _a: &mut T,
    b: &mut T,
    _o: &Options,
) -> Result<String, String> {
    match b.try_recv() {
        Ok(None) => Ok(String::new()),
        Ok(Some(x)) => Err(format!("fresh transport returned {x:?}")),
        Err(e) => Err(format!("try_recv on empty transport failed: {e}")),
    }
}

fn round_trip_all<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
    fd: bool,
) -> Result<String, String> {
    let msgs = sample_messages();
    for m in &msgs {
        let mut f = m.encode().map_err(|e| format!("encode {m:?}: {e}"))?;
        if fd {
            f = f.into_fd();
        }
        send_ok(a, &f)?;
        let g = recv_frame(b, o)?;
        if !same_frame(&f, &g) {
            return Err(format!("sent {f:?}, received {g:?}"));
        }
        let back = Message::decode(&g).map_err(|e| format!("decode {g:?}: {e}"))?;
        if back != *m {
            return Err(format!("decoded {back:?}, expected {m:?}"));
        }
    }
    Ok(format!("{} messages", msgs.len()))
}

fn every_message_round_trips_classic<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
) -> Result<String, String> {
    round_trip_all(a, b, o, false)
}

fn every_message_round_trips_fd<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
) -> Result<String, String> {
    if !(a.supports_fd() && b.supports_fd()) {
        // A classic transport must refuse FD frames with a typed error instead.
        let f = CanFrame::new_fd(0x123, &[1, 2, 3]).map_err(|e| e.to_string())?;
        return match a.send(&f) {
            Err(SendError::FdNotEnabled) => Ok("classic-only transport: FD refused".into()),
            other => Err(format!("FD frame on classic transport gave {other:?}")),
        };
    }
    let note = round_trip_all(a, b, o, true)?;
    // A full 64-byte FD frame, with and without bit-rate switch.
    for brs in [true, false] {
        let payload: Vec<u8> = (0..64u8).map(|i| i.wrapping_mul(37) ^ 0x5A).collect();
        let mut f = CanFrame::new_fd(0x1F0, &payload).map_err(|e| e.to_string())?;
        f.brs = brs;
        send_ok(a, &f)?;
        let g = recv_frame(b, o)?;
        if !same_frame(&f, &g) {
            return Err(format!("64-byte FD frame: sent {f:?}, received {g:?}"));
        }
    }
    Ok(format!("{note} + 64-byte FD frames"))
}

fn both_directions<T: CanTransport>(a: &mut T, b: &mut T, o: &Options) -> Result<String, String> {
    let cmd = VelocityCommand::from_rad_s(1.5, -2.25, AliveCounter::ZERO)
        .and_then(|c| c.encode())
        .map_err(|e| e.to_string())?;
    let st = RollerStatus {
        side: Side::Right,
        encoder_count: 42,
        moment_raw: 100,
        state: DriveState::Enabled,
        alive: AliveCounter::ZERO,
    }
    .encode()
    .map_err(|e| e.to_string())?;
    send_ok(a, &cmd)?;
    send_ok(b, &st)?;
    let got_b = recv_frame(b, o)?;
    let got_a = recv_frame(a, o)?;
    if !same_frame(&got_b, &cmd) || !same_frame(&got_a, &st) {
        return Err(format!("crossed frames: a got {got_a:?}, b got {got_b:?}"));
    }
    Ok(String::new())
}

fn seq_frame(i: u32) -> CanFrame {
    let mut f = CanFrame::new(0x1E0, &[0; 8]).unwrap_or_default();
    f.data[..4].copy_from_slice(&i.to_le_bytes());
    f
}

fn order_is_preserved<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
) -> Result<String, String> {
    // Small bursts so no queue overflows on any transport.
    let mut next_rx = 0u32;
    for burst in 0..10u32 {
        for k in 0..8 {
            send_ok(a, &seq_frame(burst * 8 + k))?;
        }
        for _ in 0..8 {
            let f = recv_frame(b, o)?;
            let got = u32::from_le_bytes([f.data[0], f.data[1], f.data[2], f.data[3]]);
            if got != next_rx {
                return Err(format!("expected frame #{next_rx}, got #{got}"));
            }
            next_rx += 1;
        }
    }
    Ok(format!("{next_rx} frames in order"))
}

fn extended_and_edge_frames<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
) -> Result<String, String> {
    let frames = [
        CanFrame::new(0x000, &[]),
        CanFrame::new(0x7FF, &[0xFF; 8]),
        CanFrame::new_extended(0x1FFF_FFFF, false, &[1, 2, 3]),
        CanFrame::new_extended(0x0000_0100, false, &[9; 8]),
    ];
    for f in frames {
        let f = f.map_err(|e| e.to_string())?;
        send_ok(a, &f)?;
        let g = recv_frame(b, o)?;
        if !same_frame(&f, &g) {
            return Err(format!("sent {f:?}, received {g:?}"));
        }
    }
    // An extended frame whose ID equals a protocol ID is not a protocol frame.
    let mut ext = VelocityCommand::from_rad_s(0.0, 0.0, AliveCounter::ZERO)
        .and_then(|c| c.encode())
        .map_err(|e| e.to_string())?;
    ext.extended = true;
    send_ok(a, &ext)?;
    let g = recv_frame(b, o)?;
    match Message::decode(&g) {
        Err(DecodeError::ExtendedId) => Ok(String::new()),
        other => Err(format!(
            "extended frame on a protocol id decoded as {other:?}"
        )),
    }
}

fn invalid_frames_rejected_on_send<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
) -> Result<String, String> {
    let before = a.counters();
    let mut bad_id = CanFrame::new(0x123, &[1]).map_err(|e| e.to_string())?;
    bad_id.id = 0x800;
    let mut too_long = CanFrame::new(0x123, &[1]).map_err(|e| e.to_string())?;
    too_long.len = 9;
    let mut bad_fd_len = CanFrame::new_fd(0x123, &[0; 12]).map_err(|e| e.to_string())?;
    bad_fd_len.len = 13;
    for f in [bad_id, too_long, bad_fd_len] {
        match a.send(&f) {
            Err(SendError::InvalidFrame(_)) => {}
            Err(SendError::FdNotEnabled) if f.fd && !a.supports_fd() => {}
            other => return Err(format!("invalid frame {f:?} gave {other:?}")),
        }
    }
    let after = a.counters();
    if after.tx_frames != before.tx_frames {
        return Err("invalid frames were counted as transmitted".into());
    }
    if after.tx_errors != before.tx_errors + 3 {
        return Err(format!(
            "tx_errors went {} → {}, expected +3",
            before.tx_errors, after.tx_errors
        ));
    }
    // Nothing must arrive; then a valid frame still goes through.
    let stray = drain(b, o, Duration::from_millis(50))?;
    if !stray.is_empty() {
        return Err(format!("invalid frames reached the peer: {stray:?}"));
    }
    let ok = seq_frame(7);
    send_ok(a, &ok)?;
    let g = recv_frame(b, o)?;
    if !same_frame(&ok, &g) {
        return Err("valid frame after invalid ones was corrupted".into());
    }
    Ok(String::new())
}

fn corruption_passes_transport<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
) -> Result<String, String> {
    let mut f = VelocityCommand::from_rad_s(3.0, 3.0, AliveCounter::ZERO)
        .and_then(|c| c.encode())
        .map_err(|e| e.to_string())?;
    f.data[2] ^= 0x10;
    send_ok(a, &f)?;
    let g = recv_frame(b, o)?;
    if !same_frame(&f, &g) {
        return Err("transport altered a frame".into());
    }
    match Message::decode(&g) {
        Err(DecodeError::Crc { .. }) => Ok(String::new()),
        other => Err(format!("corrupted frame decoded as {other:?}")),
    }
}

fn flood_never_blocks<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
) -> Result<String, String> {
    let before = a.counters();
    let mut ok = 0u64;
    let mut dropped = 0u64;
    for i in 0..o.flood_frames as u32 {
        match a.send(&seq_frame(i)) {
            Ok(()) => ok += 1,
            Err(SendError::QueueFull) | Err(SendError::WouldBlock) => dropped += 1,
            Err(e) => return Err(format!("flood send #{i} failed: {e}")),
        }
    }
    let after = a.counters();
    if after.tx_frames - before.tx_frames != ok {
        return Err(format!(
            "tx_frames +{} but {ok} sends succeeded",
            after.tx_frames - before.tx_frames
        ));
    }
    if after.tx_dropped - before.tx_dropped != dropped {
        return Err(format!(
            "tx_dropped +{} but {dropped} sends were dropped",
            after.tx_dropped - before.tx_dropped
        ));
    }
    let b0 = b.counters();
    let mut got = drain(b, o, Duration::from_millis(300))?;
    // A marker after the flood: a SocketCAN receiver reports the kernel's queue drops
    // (SO_RXQ_OVFL) with the next frame that is queued.
    let marker = seq_frame(u32::MAX);
    send_ok(a, &marker)?;
    let tail = drain(b, o, Duration::from_millis(300))?;
    if tail
        .last()
        .map(|f| f.data[..4] != [0xFF; 4])
        .unwrap_or(true)
    {
        return Err(format!(
            "marker after the flood not received last ({} frames)",
            tail.len()
        ));
    }
    got.extend_from_slice(&tail[..tail.len() - 1]);
    let overflow = b.counters().rx_overflow_dropped - b0.rx_overflow_dropped;
    if got.len() as u64 > ok {
        return Err(format!(
            "received {} frames but only {ok} were sent",
            got.len()
        ));
    }
    if got.is_empty() {
        return Err("flood: nothing arrived".into());
    }
    // Every frame sent was received or (at most) counted as a receiver overflow;
    // frames lost elsewhere in the kernel (netdev backlog) are in neither. (A socket's
    // queue overflow is silent to the sender, an in-process ring's is not: compare
    // with every frame sent, not only the accepted ones.)
    if got.len() as u64 + overflow > o.flood_frames as u64 {
        return Err(format!(
            "received {} + overflow-dropped {overflow} > {} sent",
            got.len(),
            o.flood_frames
        ));
    }
    let mut last: Option<u32> = None;
    for f in &got {
        let n = u32::from_le_bytes([f.data[0], f.data[1], f.data[2], f.data[3]]);
        if let Some(p) = last {
            if n <= p {
                return Err(format!(
                    "flood: frame #{n} after #{p} (reordered/duplicated)"
                ));
            }
        }
        last = Some(n);
    }
    Ok(format!(
        "{} sent: {ok} accepted, {dropped} dropped+counted at the sender, {} received, \
         {overflow} counted as receive-queue overflow",
        o.flood_frames,
        got.len()
    ))
}

fn receive_timestamps_consistent<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
) -> Result<String, String> {
    // A transport either stamps every frame or none; stamps never go backwards.
    let mut stamps = Vec::new();
    for i in 0..20 {
        send_ok(a, &seq_frame(i))?;
        let start = Instant::now();
        loop {
            match b.try_recv() {
                Ok(Some(r @ Received::Frame { .. })) => {
                    stamps.push(r.timestamp());
                    break;
                }
                Ok(Some(Received::BusError(e))) => return Err(format!("bus error {e:?}")),
                Ok(None) if start.elapsed() > o.max_wait => {
                    return Err(format!("no frame within {:?}", o.max_wait))
                }
                Ok(None) => std::thread::sleep(o.poll_interval),
                Err(e) => return Err(e.to_string()),
            }
        }
    }
    let some = stamps.iter().filter(|t| t.is_some()).count();
    if some != 0 && some != stamps.len() {
        return Err(format!("{some} of {} frames had a timestamp", stamps.len()));
    }
    for w in stamps.windows(2) {
        if let (Some(x), Some(y)) = (w[0], w[1]) {
            if y < x {
                return Err(format!("timestamp went backwards: {x:?} then {y:?}"));
            }
        }
    }
    Ok(if some == 0 {
        "transport gives no timestamps".into()
    } else {
        "every frame stamped, monotonic".into()
    })
}

fn counters_track_traffic<T: CanTransport>(
    a: &mut T,
    b: &mut T,
    o: &Options,
) -> Result<String, String> {
    let (a0, b0) = (a.counters(), b.counters());
    for i in 0..5 {
        send_ok(a, &seq_frame(i))?;
        recv_frame(b, o)?;
    }
    let (a1, b1) = (a.counters(), b.counters());
    if a1.tx_frames - a0.tx_frames != 5 || b1.rx_frames - b0.rx_frames != 5 {
        return Err(format!("counters: a {a0:?} → {a1:?}, b {b0:?} → {b1:?}"));
    }
    Ok(String::new())
}
