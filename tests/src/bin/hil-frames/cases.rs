//! The deterministic case list both processes generate: every message type with
//! boundary values, bad frames of every class and raw frames, and their JSON and hex
//! renderings for the host-side check.

use ergo_can_codec::{
    crc, AliveCounter, CanFrame, ControlBits, DriveConfig, DriveControl, DriveHeartbeat,
    DriveState, FaultCode, FaultFlags, FaultReport, HostHeartbeat, HostState, Message,
    RollerStatus, Side, VelocityCommand,
};

use crate::expect::*;

/// Every message type with boundary values. Alive counters are placeholders; the case
/// builder assigns them in sequence per ID.
pub(crate) fn message_vectors() -> Vec<Message> {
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

pub(crate) fn with_alive(m: Message, a: AliveCounter) -> Message {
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

pub(crate) fn variant_name(m: &Message) -> &'static str {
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

pub(crate) fn encode(m: &Message) -> Result<CanFrame, String> {
    m.encode()
        .map_err(|e| format!("codec refused to encode valid vector {m:?}: {e}"))
}

/// The full, deterministic case list (identical in both processes).
pub(crate) fn cases() -> Result<Vec<Case>, String> {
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

pub(crate) fn reject(name: String, frame: CanFrame, code: u8) -> Case {
    Case {
        name,
        frame,
        expect: Expect::Reject(code),
    }
}

pub(crate) fn raw(name: String, frame: CanFrame) -> Case {
    Case {
        name,
        frame,
        expect: Expect::Raw,
    }
}

pub(crate) fn build(
    id: u32,
    ext: bool,
    fd: bool,
    brs: bool,
    payload: &[u8],
) -> Result<CanFrame, String> {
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
pub(crate) fn message_json(m: &Message) -> String {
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

pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02X}")).collect()
}
