//! HIL helper: every message type of `ergo-can-codec` round-trips through the kernel's
//! vcan between two processes, classic CAN and CAN FD, and every kind of bad frame is
//! rejected (and counted) by the receiving process.
//!
//! `hil-frames [--iface vcan0]` opens the drivers crate's SocketCAN transport (CAN FD
//! socket, non-blocking), spawns itself as the peer (`--peer`, a second process with its
//! own transport) and walks a deterministic list of
//! cases that both processes generate identically:
//!
//! * every [`Message`] variant with boundary values, as classic frames, then the same
//!   as CAN FD frames: the peer decodes each with the codec, checks it against the
//!   expected message and its per-ID alive counter, re-encodes it and sends it back;
//!   this process checks the echo byte for byte and decodes it again;
//! * corrupted (CRC), truncated, extended-ID, unknown-ID and out-of-range frames, and
//!   replayed / reordered / jumped alive counters: the peer must reject each with the
//!   expected error class and answers with a verdict frame;
//! * raw frames (every classic DLC and FD length, standard and extended IDs, with and
//!   without BRS) echoed verbatim, so the kernel path itself is covered.
//!
//! At the end the peer reports its counters (accepted, rejected by the codec,
//! rejected by the alive check, mismatches) and both sides compare them, and their
//! transports' frame counters, with the expected figures. Exit 0 only if everything matched. Lock-step, no timing
//! assertions: timeouts are only there so a broken peer cannot hang the suite.

use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use ergo_can_codec::{AliveChecker, CanFrame, Message};
use ergo_drivers::{
    CanTransport, Received, SocketCanConfig, SocketCanTransport, TransportCounters,
};

/// Harness control frames use extended IDs: the protocol uses 11-bit IDs only, so they
/// can never be mistaken for protocol traffic.
const CTRL_READY: u32 = 0x1E57_0001;
const CTRL_VERDICT: u32 = 0x1E57_0002;
const CTRL_DONE: u32 = 0x1E57_0003;
const CTRL_REPORT: u32 = 0x1E57_0004;

/// Generous: TCG emulation is ~10x slower than native and the host may be loaded.
const REPLY_TIMEOUT: Duration = Duration::from_secs(30);
const PEER_START_TIMEOUT: Duration = Duration::from_secs(120);

mod cases;
mod expect;

use cases::*;
use expect::*;

// --- transport glue --------------------------------------------------------------

/// One process's end of the bus: the drivers crate's non-blocking SocketCAN transport
/// (CAN FD socket), polled with a bounded wait.
struct Bus {
    t: SocketCanTransport,
}

impl Bus {
    fn open(iface: &str) -> Result<Bus, String> {
        let cfg = SocketCanConfig::new(iface).with_fd(true);
        let t = SocketCanTransport::open(&cfg).map_err(|e| format!("{e}"))?;
        Ok(Bus { t })
    }

    fn send(&mut self, f: &CanFrame) -> Result<(), String> {
        // A lock-step exchange never fills a queue: any drop here is a real failure.
        self.t
            .send(f)
            .map_err(|e| format!("send {f:?} on {}: {e}", self.t.iface()))
    }

    /// Next data frame within `timeout`; bus errors are failures (vcan has none).
    fn recv(&mut self, timeout: Duration) -> Result<CanFrame, String> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.t.try_recv() {
                Ok(Some(Received::Frame { frame, .. })) => return Ok(frame),
                Ok(Some(Received::BusError(e))) => {
                    return Err(format!("unexpected bus error on {}: {e:?}", self.t.iface()))
                }
                Ok(None) => {}
                Err(e) => return Err(format!("receive on {}: {e}", self.t.iface())),
            }
            if Instant::now() >= deadline {
                return Err(format!("no frame on {} within {timeout:?}", self.t.iface()));
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    fn counters(&self) -> TransportCounters {
        self.t.counters()
    }
}

/// Fails unless the transport counted exactly `tx` sent and `rx` received frames and
/// nothing dropped or failed.
fn check_counters(who: &str, c: &TransportCounters, tx: u64, rx: u64) -> Result<(), String> {
    let clean = c.tx_dropped == 0
        && c.tx_errors == 0
        && c.rx_errors == 0
        && c.rx_ignored == 0
        && c.error_frames == 0;
    if c.tx_frames != tx || c.rx_frames != rx || !clean {
        return Err(format!(
            "{who} transport counters {c:?}: expected tx_frames {tx}, rx_frames {rx}, no drops or errors"
        ));
    }
    Ok(())
}

fn ctrl(id: u32, payload: &[u8]) -> CanFrame {
    let mut f = CanFrame {
        id,
        extended: true,
        len: payload.len() as u8,
        ..CanFrame::default()
    };
    f.data[..payload.len()].copy_from_slice(payload);
    f
}

fn same_frame(a: &CanFrame, b: &CanFrame) -> bool {
    a.id == b.id
        && a.extended == b.extended
        && a.fd == b.fd
        && (!a.fd || a.brs == b.brs)
        && a.payload() == b.payload()
}

// --- peer (receiver) -------------------------------------------------------------------

/// Judges one received frame the way a driver would: codec, then the per-ID alive check.
fn judge(frame: &CanFrame, checkers: &mut Vec<(u32, AliveChecker)>) -> (u8, Option<Message>) {
    let msg = match Message::decode(frame) {
        Ok(m) => m,
        Err(e) => return (decode_error_code(&e), None),
    };
    let idx = match checkers.iter().position(|(id, _)| *id == frame.id) {
        Some(i) => i,
        None => {
            checkers.push((frame.id, AliveChecker::default()));
            checkers.len() - 1
        }
    };
    match checkers[idx].1.check(msg.alive()) {
        Ok(_) => (OUT_ACCEPTED, Some(msg)),
        Err(e) => (alive_error_code(&e), Some(msg)),
    }
}

fn run_peer(iface: &str) -> Result<(), String> {
    let cases = cases()?;
    let mut bus = Bus::open(iface)?;
    bus.send(&ctrl(CTRL_READY, &[]))?;
    let mut counts = Counts::default();
    let mut checkers = Vec::new();
    for (i, case) in cases.iter().enumerate() {
        let f = bus.recv(PEER_START_TIMEOUT)?;
        if !same_frame(&f, &case.frame) {
            return Err(format!(
                "peer: case {i} ({}): received {f:?}, expected {:?}",
                case.name, case.frame
            ));
        }
        let reply = match case.expect {
            Expect::Raw => f,
            Expect::Accept(_) | Expect::Reject(_) => {
                let (code, msg) = judge(&f, &mut checkers);
                let code = match (case.expect, msg) {
                    (Expect::Accept(want), Some(got)) if code == OUT_ACCEPTED && got != want => {
                        eprintln!(
                            "peer: case {i} ({}): decoded {got:?}, expected {want:?}",
                            case.name
                        );
                        OUT_MISMATCH
                    }
                    _ => code,
                };
                match code {
                    OUT_ACCEPTED => counts.accepted += 1,
                    OUT_MISMATCH => {}
                    c if c >= 20 => counts.alive_rejected += 1,
                    _ => counts.codec_rejected += 1,
                }
                let expected_code = match case.expect {
                    Expect::Accept(_) => OUT_ACCEPTED,
                    Expect::Reject(c) => c,
                    Expect::Raw => unreachable!(),
                };
                if code != expected_code {
                    counts.mismatches += 1;
                    eprintln!(
                        "peer: case {i} ({}): {}, expected {}",
                        case.name,
                        outcome_name(code),
                        outcome_name(expected_code)
                    );
                }
                match (code, msg) {
                    // Echo the peer's own re-encoding: the return path goes through the
                    // codec's encoder in this process.
                    (OUT_ACCEPTED, Some(m)) => {
                        let e = m
                            .encode()
                            .map_err(|e| format!("peer: re-encode {m:?}: {e}"))?;
                        if f.fd {
                            e.into_fd()
                        } else {
                            e
                        }
                    }
                    _ => {
                        let idx = (i as u16).to_le_bytes();
                        ctrl(CTRL_VERDICT, &[idx[0], idx[1], code])
                    }
                }
            }
        };
        bus.send(&reply)?;
    }
    let done = bus.recv(REPLY_TIMEOUT)?;
    if done.id != CTRL_DONE || !done.extended {
        return Err(format!("peer: expected DONE, got {done:?}"));
    }
    bus.send(&ctrl(CTRL_REPORT, &counts.to_bytes()))?;
    // READY + one reply per case + REPORT sent; every case + DONE received.
    let n = cases.len() as u64;
    check_counters("peer", &bus.counters(), n + 2, n + 1)?;
    if counts.mismatches != 0 {
        return Err(format!(
            "peer: {} case(s) judged differently than expected",
            counts.mismatches
        ));
    }
    Ok(())
}

// --- main (sender) -----------------------------------------------------------------

fn run_main(iface: &str) -> Result<(), String> {
    let cases = cases()?;
    let expected_counts = Counts::expected(&cases);
    let mut bus = Bus::open(iface)?;
    let exe = std::env::current_exe().map_err(|e| format!("current_exe: {e}"))?;
    let mut peer = Command::new(exe)
        .args(["--peer", "--iface", iface])
        .stdin(Stdio::null())
        .spawn()
        .map_err(|e| format!("cannot spawn the peer process: {e}"))?;
    let result = drive(&mut bus, &cases, expected_counts);
    if result.is_err() {
        let _ = peer.kill();
    }
    let status = peer
        .wait()
        .map_err(|e| format!("waiting for the peer: {e}"))?;
    result?;
    if !status.success() {
        return Err(format!("peer process failed: {status}"));
    }
    println!(
        "hil-frames: OK: {} cases on {iface} between pids {} and {} ({} accepted, {} rejected by the codec, {} by the alive check, {} raw)",
        cases.len(),
        std::process::id(),
        peer.id(),
        expected_counts.accepted,
        expected_counts.codec_rejected,
        expected_counts.alive_rejected,
        cases.iter().filter(|c| c.expect == Expect::Raw).count()
    );
    Ok(())
}

fn drive(bus: &mut Bus, cases: &[Case], expected_counts: Counts) -> Result<(), String> {
    let ready = bus.recv(PEER_START_TIMEOUT)?;
    if ready.id != CTRL_READY || !ready.extended {
        return Err(format!("expected READY from the peer, got {ready:?}"));
    }
    let mut per_kind: Vec<(String, usize)> = Vec::new();
    for (i, case) in cases.iter().enumerate() {
        bus.send(&case.frame)?;
        let r = bus.recv(REPLY_TIMEOUT)?;
        let ctx = || format!("case {i} ({})", case.name);
        match case.expect {
            Expect::Raw => {
                if !same_frame(&r, &case.frame) {
                    return Err(format!(
                        "{}: echo {r:?} differs from {:?}",
                        ctx(),
                        case.frame
                    ));
                }
            }
            Expect::Accept(want) => {
                if r.id == CTRL_VERDICT && r.extended {
                    return Err(format!("{}: peer says {}", ctx(), outcome_name(r.data[2])));
                }
                if !same_frame(&r, &case.frame) {
                    return Err(format!(
                        "{}: re-encoded echo {r:?} differs from sent {:?}",
                        ctx(),
                        case.frame
                    ));
                }
                let got = Message::decode(&r)
                    .map_err(|e| format!("{}: echo does not decode: {e}", ctx()))?;
                if got != want {
                    return Err(format!(
                        "{}: echo decodes to {got:?}, expected {want:?}",
                        ctx()
                    ));
                }
            }
            Expect::Reject(code) => {
                if r.id != CTRL_VERDICT || !r.extended || r.len != 3 {
                    return Err(format!(
                        "{}: expected a rejection verdict, got {r:?}",
                        ctx()
                    ));
                }
                let idx = u16::from_le_bytes([r.data[0], r.data[1]]) as usize;
                if idx != i {
                    return Err(format!("{}: verdict is for case {idx}", ctx()));
                }
                if r.data[2] != code {
                    return Err(format!(
                        "{}: peer {}, expected {}",
                        ctx(),
                        outcome_name(r.data[2]),
                        outcome_name(code)
                    ));
                }
            }
        }
        let kind = case.name.split(':').next().unwrap_or("").to_string();
        let kind = kind.split(" 0x").next().unwrap_or("").to_string();
        match per_kind.iter_mut().find(|(k, _)| *k == kind) {
            Some((_, n)) => *n += 1,
            None => per_kind.push((kind, 1)),
        }
    }
    bus.send(&ctrl(CTRL_DONE, &[]))?;
    let rep = bus.recv(REPLY_TIMEOUT)?;
    if rep.id != CTRL_REPORT || !rep.extended {
        return Err(format!("expected the peer's REPORT, got {rep:?}"));
    }
    let counts = Counts::from_bytes(rep.payload()).ok_or("malformed REPORT")?;
    for (k, n) in &per_kind {
        println!("  {n:4} x {k}");
    }
    println!("peer counters: {counts:?}");
    if counts != expected_counts {
        return Err(format!(
            "peer counters {counts:?} differ from the expected {expected_counts:?}"
        ));
    }
    // Every case + DONE sent; READY + one reply per case + REPORT received.
    let n = cases.len() as u64;
    let c = bus.counters();
    println!("transport counters: {c:?}");
    check_counters("sender", &c, n + 1, n + 2)
}

fn main() -> ExitCode {
    let mut iface = String::from("vcan0");
    let mut peer = false;
    let mut list = false;
    let mut list_json = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--peer" => peer = true,
            "--list" => list = true,
            "--expect-json" => list_json = true,
            "--iface" => match args.next() {
                Some(v) => iface = v,
                None => {
                    eprintln!("hil-frames: --iface needs a value");
                    return ExitCode::from(2);
                }
            },
            "-h" | "--help" => {
                println!("usage: hil-frames [--iface IFACE] [--list | --expect-json]");
                return ExitCode::SUCCESS;
            }
            other => {
                eprintln!("hil-frames: unknown argument '{other}' (usage: hil-frames [--iface IFACE] [--list | --expect-json])");
                return ExitCode::from(2);
            }
        }
    }
    if list_json {
        // One JSON object per line for every frame the peer must accept.
        return match cases() {
            Ok(c) => {
                for case in &c {
                    if let Expect::Accept(m) = case.expect {
                        println!(
                            r#"{{"id":{},"fd":{},"data":"{}","msg":{}}}"#,
                            case.frame.id,
                            case.frame.fd,
                            hex(case.frame.payload()),
                            message_json(&m)
                        );
                    }
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("hil-frames: {e}");
                ExitCode::FAILURE
            }
        };
    }
    if list {
        return match cases() {
            Ok(c) => {
                for (i, case) in c.iter().enumerate() {
                    println!("{i:4} {:?} {}", case.frame, case.name);
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("hil-frames: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let r = if peer {
        run_peer(&iface)
    } else {
        run_main(&iface)
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hil-frames{}: FAIL: {e}", if peer { " (peer)" } else { "" });
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn case_list_is_deterministic_and_covers_every_message_type() {
        let a = cases().unwrap();
        let b = cases().unwrap();
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.frame, y.frame);
            assert_eq!(x.expect, y.expect);
        }
        for name in [
            "RollerStatus",
            "VelocityCommand",
            "DriveControl",
            "DriveConfig",
            "HostHeartbeat",
            "DriveHeartbeat",
            "FaultReport",
        ] {
            for fd in ["classic", "fd"] {
                assert!(
                    a.iter()
                        .any(|c| c.name.starts_with(&format!("{fd} {name}"))),
                    "{fd} {name} missing"
                );
            }
        }
    }

    /// The peer's judgement, run in-process over the case list, gives exactly the
    /// expected outcome for every case (so the HIL run checks the kernel path, not
    /// the test's own bookkeeping).
    #[test]
    fn in_process_judgement_matches_expectations() {
        let mut checkers = Vec::new();
        for case in cases().unwrap() {
            let (code, msg) = match case.expect {
                Expect::Raw => continue,
                _ => judge(&case.frame, &mut checkers),
            };
            match case.expect {
                Expect::Accept(want) => {
                    assert_eq!(code, OUT_ACCEPTED, "{}", case.name);
                    assert_eq!(msg, Some(want), "{}", case.name);
                }
                Expect::Reject(c) => assert_eq!(code, c, "{}: {}", case.name, outcome_name(code)),
                Expect::Raw => {}
            }
        }
    }
}
