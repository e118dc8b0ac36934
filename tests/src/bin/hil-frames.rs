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

use ergo_can_codec::{
    crc, AliveChecker, AliveCounter, AliveError, CanFrame, ControlBits, DecodeError, DriveConfig,
    DriveControl, DriveHeartbeat, DriveState, FaultCode, FaultFlags, FaultReport, HostHeartbeat,
    HostState, Message, RollerStatus, Side, VelocityCommand,
};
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

/// Outcome codes carried in verdict frames.
const OUT_ACCEPTED: u8 = 0;
const OUT_MISMATCH: u8 = 99;

fn decode_error_code(e: &DecodeError) -> u8 {
    match e {
        DecodeError::UnknownId { .. } => 10,
        DecodeError::WrongId { .. } => 11,
        DecodeError::ExtendedId => 12,
        DecodeError::WrongLength { .. } => 13,
        DecodeError::Crc { .. } => 14,
        DecodeError::OutOfRange { .. } => 15,
    }
}

fn alive_error_code(e: &AliveError) -> u8 {
    match e {
        AliveError::Repeated => 20,
        AliveError::Reordered { .. } => 21,
        AliveError::Jumped { .. } => 22,
    }
}

fn outcome_name(code: u8) -> &'static str {
    match code {
        OUT_ACCEPTED => "accepted",
        10 => "rejected: unknown id",
        11 => "rejected: wrong id",
        12 => "rejected: extended id",
        13 => "rejected: wrong length",
        14 => "rejected: CRC",
        15 => "rejected: out of range",
        20 => "rejected: alive counter repeated",
        21 => "rejected: alive counter reordered",
        22 => "rejected: alive counter jumped",
        OUT_MISMATCH => "decoded to a different message",
        _ => "unknown outcome",
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Expect {
    /// Decodes to this message, alive counter in sequence; echoed back re-encoded.
    Accept(Message),
    /// Rejected with this outcome code (codec error class or alive error class).
    Reject(u8),
    /// Not a protocol frame: echoed back verbatim.
    Raw,
}

#[derive(Clone, Debug)]
struct Case {
    name: String,
    frame: CanFrame,
    expect: Expect,
}

/// Counters the peer reports and this process predicts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Counts {
    accepted: u16,
    codec_rejected: u16,
    alive_rejected: u16,
    mismatches: u16,
}

impl Counts {
    fn expected(cases: &[Case]) -> Counts {
        let mut c = Counts::default();
        for case in cases {
            match case.expect {
                Expect::Accept(_) => c.accepted += 1,
                Expect::Reject(code) if code >= 20 => c.alive_rejected += 1,
                Expect::Reject(_) => c.codec_rejected += 1,
                Expect::Raw => {}
            }
        }
        c
    }

    fn to_bytes(self) -> [u8; 8] {
        let mut b = [0u8; 8];
        b[0..2].copy_from_slice(&self.accepted.to_le_bytes());
        b[2..4].copy_from_slice(&self.codec_rejected.to_le_bytes());
        b[4..6].copy_from_slice(&self.alive_rejected.to_le_bytes());
        b[6..8].copy_from_slice(&self.mismatches.to_le_bytes());
        b
    }

    fn from_bytes(b: &[u8]) -> Option<Counts> {
        if b.len() != 8 {
            return None;
        }
        let u = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
        Some(Counts {
            accepted: u(0),
            codec_rejected: u(2),
            alive_rejected: u(4),
            mismatches: u(6),
        })
    }
}

/// Alive counters per protocol ID, so consecutive valid frames of one ID are in sequence.
#[derive(Default)]
struct Alive {
    next: Vec<(u16, AliveCounter)>,
}

impl Alive {
    fn take(&mut self, id: u16) -> AliveCounter {
        if let Some((_, c)) = self.next.iter_mut().find(|(i, _)| *i == id) {
            return c.advance();
        }
        self.next.push((id, AliveCounter::ZERO.next()));
        AliveCounter::ZERO
    }
}

fn alive(v: u8) -> AliveCounter {
    AliveCounter::from_nibble(v)
}

/// Every message type with boundary values. Alive counters are placeholders; the case
/// builder assigns them in sequence per ID.
fn message_vectors() -> Vec<Message> {
    let a0 = alive(0);
    let mut v = Vec::new();
    let states = [
        DriveState::Init,
        DriveState::Disabled,
        DriveState::Enabled,
        DriveState::QuickStop,
        DriveState::Fault,
    ];
    for side in Side::BOTH {
        for (i, (enc, moment)) in [
            (0, 0),
            (i32::MAX, i16::MAX),
            (i32::MIN, i16::MIN),
            (-1, -1),
            (0x0123_4567, 1234),
        ]
        .into_iter()
        .enumerate()
        {
            v.push(Message::RollerStatus(RollerStatus {
                side,
                encoder_count: enc,
                moment_raw: moment,
                state: states[i % states.len()],
                alive: a0,
            }));
        }
        for state in states {
            v.push(Message::DriveHeartbeat(DriveHeartbeat {
                side,
                state,
                rx_rejected: if state == DriveState::Fault { 255 } else { 0 },
                alive: a0,
            }));
        }
        let codes = [
            FaultCode::NONE,
            FaultCode::GENERIC,
            FaultCode::OVERCURRENT,
            FaultCode::OVERVOLTAGE,
            FaultCode::UNDERVOLTAGE,
            FaultCode::OVERTEMPERATURE,
            FaultCode::INTERNAL_SOFTWARE,
            FaultCode::ENCODER,
            FaultCode::MOMENT_SENSOR,
            FaultCode::COMMUNICATION,
            FaultCode::HEARTBEAT_LOST,
            FaultCode::FOLLOWING_ERROR,
            FaultCode::COMMAND_WATCHDOG,
        ];
        for (i, code) in codes.into_iter().enumerate() {
            // Walk single flag bits, plus all defined bits once.
            let flags = if i == 0 {
                FaultFlags(0)
            } else if i == codes.len() - 1 {
                FaultFlags(FaultFlags::DEFINED)
            } else {
                FaultFlags(1 << ((i - 1) % 11))
            };
            v.push(Message::FaultReport(FaultReport {
                side,
                code,
                flags,
                state: states[i % states.len()],
                rx_rejected: (i * 19) as u8,
                alive: a0,
            }));
        }
    }
    let vmax = ergo_can_codec::units::VELOCITY_RAW_MAX;
    for (r, l) in [
        (0, 0),
        (vmax, -vmax),
        (-vmax, vmax),
        (1, -1),
        (123_456, 98_765),
    ] {
        v.push(Message::VelocityCommand(VelocityCommand {
            right_raw: r,
            left_raw: l,
            alive: a0,
        }));
    }
    for bits in 0..=ControlBits::DEFINED {
        v.push(Message::DriveControl(DriveControl {
            right: ControlBits(bits),
            left: ControlBits(ControlBits::DEFINED - bits),
            alive: a0,
        }));
    }
    use ergo_can_codec::units::{VELOCITY_LIMIT_RAW_MAX, WATCHDOG_MS_MAX, WATCHDOG_MS_MIN};
    for (wd, decel, vlim, r, l) in [
        (WATCHDOG_MS_MIN, 1, 1, true, false),
        (
            WATCHDOG_MS_MAX,
            u16::MAX,
            VELOCITY_LIMIT_RAW_MAX,
            false,
            true,
        ),
        (50, 2000, 1500, true, true),
    ] {
        v.push(Message::DriveConfig(DriveConfig {
            watchdog_ms: wd,
            quick_stop_decel_raw: decel,
            velocity_limit_raw: vlim,
            apply_right: r,
            apply_left: l,
            alive: a0,
        }));
    }
    for state in [
        HostState::Starting,
        HostState::Running,
        HostState::Stopping,
        HostState::Fault,
    ] {
        v.push(Message::HostHeartbeat(HostHeartbeat { state, alive: a0 }));
    }
    v
}

fn with_alive(m: Message, a: AliveCounter) -> Message {
    match m {
        Message::RollerStatus(x) => Message::RollerStatus(RollerStatus { alive: a, ..x }),
        Message::VelocityCommand(x) => Message::VelocityCommand(VelocityCommand { alive: a, ..x }),
        Message::DriveControl(x) => Message::DriveControl(DriveControl { alive: a, ..x }),
        Message::DriveConfig(x) => Message::DriveConfig(DriveConfig { alive: a, ..x }),
        Message::HostHeartbeat(x) => Message::HostHeartbeat(HostHeartbeat { alive: a, ..x }),
        Message::DriveHeartbeat(x) => Message::DriveHeartbeat(DriveHeartbeat { alive: a, ..x }),
        Message::FaultReport(x) => Message::FaultReport(FaultReport { alive: a, ..x }),
    }
}

fn variant_name(m: &Message) -> &'static str {
    match m {
        Message::RollerStatus(_) => "RollerStatus",
        Message::VelocityCommand(_) => "VelocityCommand",
        Message::DriveControl(_) => "DriveControl",
        Message::DriveConfig(_) => "DriveConfig",
        Message::HostHeartbeat(_) => "HostHeartbeat",
        Message::DriveHeartbeat(_) => "DriveHeartbeat",
        Message::FaultReport(_) => "FaultReport",
    }
}

fn encode(m: &Message) -> Result<CanFrame, String> {
    m.encode()
        .map_err(|e| format!("codec refused to encode valid vector {m:?}: {e}"))
}

/// The full, deterministic case list (identical in both processes).
fn cases() -> Result<Vec<Case>, String> {
    let mut out = Vec::new();
    let mut seq = Alive::default();
    let vectors = message_vectors();

    // 1 + 2: every vector as classic, then as CAN FD framing.
    for fd in [false, true] {
        for m in &vectors {
            let m = with_alive(*m, seq.take(m.id()));
            let mut frame = encode(&m)?;
            if fd {
                frame = frame.into_fd();
            }
            out.push(Case {
                name: format!(
                    "{} {} 0x{:03X}",
                    if fd { "fd" } else { "classic" },
                    variant_name(&m),
                    m.id()
                ),
                frame,
                expect: Expect::Accept(m),
            });
        }
    }

    // 3: frames the codec must reject. Built from valid frames of each message type
    // (their alive counters are not consumed: the codec rejects them first).
    let mut seen = Vec::new();
    for m in &vectors {
        if seen.contains(&variant_name(m)) {
            continue;
        }
        seen.push(variant_name(m));
        let good = encode(m)?;
        let name = variant_name(m);
        let n = good.len as usize;

        let mut bad = good;
        bad.data[0] ^= 0x01;
        out.push(reject(format!("{name}: payload bit flipped"), bad, 14));
        let mut bad = good;
        bad.data[n - 1] ^= 0x80;
        out.push(reject(format!("{name}: CRC byte corrupted"), bad, 14));
        let mut bad = good;
        bad.len -= 1;
        out.push(reject(format!("{name}: one byte short"), bad, 13));
        if n < 8 {
            let mut bad = good;
            bad.len += 1;
            out.push(reject(format!("{name}: one byte long"), bad, 13));
        }
        let mut bad = good;
        bad.extended = true;
        out.push(reject(format!("{name}: extended id"), bad, 12));
        let mut bad = good.into_fd();
        bad.data[1] ^= 0x10;
        out.push(reject(format!("{name}: fd payload corrupted"), bad, 14));
    }
    // A protocol payload on an ID that is not part of the protocol.
    let mut bad = encode(&vectors[0])?;
    bad.id = 0x123;
    out.push(reject("unknown id 0x123".into(), bad, 10));
    // Out-of-range fields with a valid CRC (encode_unchecked seals it).
    let vmax = ergo_can_codec::units::VELOCITY_RAW_MAX;
    for (what, m) in [
        (
            "velocity right above max",
            Message::VelocityCommand(VelocityCommand {
                right_raw: vmax + 1,
                left_raw: 0,
                alive: alive(0),
            }),
        ),
        (
            "velocity left below -max",
            Message::VelocityCommand(VelocityCommand {
                right_raw: 0,
                left_raw: -vmax - 1,
                alive: alive(0),
            }),
        ),
        (
            "control reserved bit",
            Message::DriveControl(DriveControl {
                right: ControlBits(0x08),
                left: ControlBits::NONE,
                alive: alive(0),
            }),
        ),
        (
            "config watchdog 0 ms",
            Message::DriveConfig(DriveConfig {
                watchdog_ms: 0,
                quick_stop_decel_raw: 100,
                velocity_limit_raw: 100,
                apply_right: true,
                apply_left: true,
                alive: alive(0),
            }),
        ),
        (
            "config no target",
            Message::DriveConfig(DriveConfig {
                watchdog_ms: 50,
                quick_stop_decel_raw: 100,
                velocity_limit_raw: 100,
                apply_right: false,
                apply_left: false,
                alive: alive(0),
            }),
        ),
        (
            "fault flags reserved bit",
            Message::FaultReport(FaultReport {
                side: Side::Right,
                code: FaultCode::GENERIC,
                flags: FaultFlags(0x8000),
                state: DriveState::Fault,
                rx_rejected: 0,
                alive: alive(0),
            }),
        ),
    ] {
        out.push(reject(what.into(), m.encode_unchecked(), 15));
    }
    // Enum codes outside their range, CRC resealed over the raw bytes.
    let mut bad = encode(&Message::HostHeartbeat(HostHeartbeat {
        state: HostState::Running,
        alive: alive(0),
    }))?;
    bad.data[0] = 9;
    crc::seal(&mut bad);
    out.push(reject("host state 9".into(), bad, 15));
    let mut bad = encode(&Message::DriveHeartbeat(DriveHeartbeat {
        side: Side::Left,
        state: DriveState::Enabled,
        rx_rejected: 0,
        alive: alive(0),
    }))?;
    bad.data[0] = 7;
    crc::seal(&mut bad);
    out.push(reject("drive state 7".into(), bad, 15));

    // 4: alive-counter supervision: replay, reorder, jump, then recovery.
    for side in Side::BOTH {
        let base = RollerStatus {
            side,
            encoder_count: 1000,
            moment_raw: 500,
            state: DriveState::Enabled,
            alive: alive(0),
        };
        let id = base.id();
        let a1 = seq.take(id);
        let f1 = encode(&Message::RollerStatus(RollerStatus { alive: a1, ..base }))?;
        let a2 = seq.take(id);
        let m2 = Message::RollerStatus(RollerStatus {
            alive: a2,
            encoder_count: 1001,
            ..base
        });
        let f2 = encode(&m2)?;
        out.push(Case {
            name: format!("alive {side:?}: fresh frame"),
            frame: f1,
            expect: Expect::Accept(Message::RollerStatus(RollerStatus { alive: a1, ..base })),
        });
        out.push(Case {
            name: format!("alive {side:?}: next frame"),
            frame: f2,
            expect: Expect::Accept(m2),
        });
        out.push(reject(format!("alive {side:?}: replayed frame"), f2, 20));
        out.push(reject(
            format!("alive {side:?}: older frame (reordered)"),
            f1,
            21,
        ));
        // Jump by 6 (> max_delta 3): rejected, checker re-synchronises on it.
        let mut aj = a2;
        for _ in 0..6 {
            aj = aj.next();
        }
        let mj = Message::RollerStatus(RollerStatus {
            alive: aj,
            encoder_count: 1007,
            ..base
        });
        out.push(reject(
            format!("alive {side:?}: counter jumped by 6"),
            encode(&mj)?,
            22,
        ));
        let mr = Message::RollerStatus(RollerStatus {
            alive: aj.next(),
            encoder_count: 1008,
            ..base
        });
        out.push(Case {
            name: format!("alive {side:?}: in sequence after resync"),
            frame: encode(&mr)?,
            expect: Expect::Accept(mr),
        });
        // Keep the shared sequence consistent for any later case of this ID.
        while seq.take(id) != aj.next() {}
    }

    // 5: raw frames through the kernel: every classic DLC and FD length, standard and
    // extended IDs, BRS on and off.
    let pattern = |len: usize, salt: u8| -> Vec<u8> {
        (0..len)
            .map(|i| (i as u8).wrapping_mul(37).wrapping_add(salt))
            .collect()
    };
    for len in 0..=8usize {
        for (id, ext) in [
            (0x7FF, false),
            (0x000, false),
            (0x1FFF_FFFF, true),
            (0x0ABC_DEF0, true),
        ] {
            let f = build(id, ext, false, false, &pattern(len, id as u8))?;
            out.push(raw(format!("raw classic id 0x{id:X} len {len}"), f));
        }
    }
    for len in [0usize, 1, 7, 8, 12, 16, 20, 24, 32, 48, 64] {
        for (id, ext, brs) in [(0x7FE, false, true), (0x1ABC_0123, true, false)] {
            let f = build(id, ext, true, brs, &pattern(len, 0x5A))?;
            out.push(raw(format!("raw fd id 0x{id:X} len {len} brs {brs}"), f));
        }
    }
    Ok(out)
}

fn reject(name: String, frame: CanFrame, code: u8) -> Case {
    Case {
        name,
        frame,
        expect: Expect::Reject(code),
    }
}

fn raw(name: String, frame: CanFrame) -> Case {
    Case {
        name,
        frame,
        expect: Expect::Raw,
    }
}

fn build(id: u32, ext: bool, fd: bool, brs: bool, payload: &[u8]) -> Result<CanFrame, String> {
    let mut f = CanFrame {
        id,
        extended: ext,
        fd,
        brs: fd && brs,
        len: payload.len() as u8,
        ..CanFrame::default()
    };
    f.data[..payload.len()].copy_from_slice(payload);
    f.validate()
        .map_err(|e| format!("bad raw vector {f:?}: {e}"))?;
    Ok(f)
}

/// The message's fields as a JSON object (raw wire values, Rust field names), for the
/// host-side DBC check (`tests/hil/scenarios/frames-roundtrip.host`).
fn message_json(m: &Message) -> String {
    let side = |s: Side| match s {
        Side::Right => "right",
        Side::Left => "left",
    };
    let body = match m {
        Message::RollerStatus(x) => format!(
            r#""side":"{}","encoder_count":{},"moment_raw":{},"state":{}"#,
            side(x.side),
            x.encoder_count,
            x.moment_raw,
            x.state as u8
        ),
        Message::VelocityCommand(x) => {
            format!(r#""right_raw":{},"left_raw":{}"#, x.right_raw, x.left_raw)
        }
        Message::DriveControl(x) => format!(r#""right":{},"left":{}"#, x.right.0, x.left.0),
        Message::DriveConfig(x) => format!(
            r#""watchdog_ms":{},"quick_stop_decel_raw":{},"velocity_limit_raw":{},"apply_right":{},"apply_left":{}"#,
            x.watchdog_ms,
            x.quick_stop_decel_raw,
            x.velocity_limit_raw,
            x.apply_right,
            x.apply_left
        ),
        Message::HostHeartbeat(x) => format!(r#""state":{}"#, x.state as u8),
        Message::DriveHeartbeat(x) => format!(
            r#""side":"{}","state":{},"rx_rejected":{}"#,
            side(x.side),
            x.state as u8,
            x.rx_rejected
        ),
        Message::FaultReport(x) => format!(
            r#""side":"{}","code":{},"flags":{},"state":{},"rx_rejected":{}"#,
            side(x.side),
            x.code.0,
            x.flags.0,
            x.state as u8,
            x.rx_rejected
        ),
    };
    format!(
        r#"{{"type":"{}",{body},"alive":{}}}"#,
        variant_name(m),
        m.alive().get()
    )
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02X}")).collect()
}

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
