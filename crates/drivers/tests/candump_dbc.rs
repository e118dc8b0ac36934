//! A synthetic session written as a `candump -l` log by the codec and
//! `CandumpWriter` must decode with `config/ergometer.dbc` under python `cantools`
//! (tests/dbc/check_dbc.py), with every physical value as the codec meant it.
//!
//! Skips (passing, with a message on stderr) only if python3 or pip is unavailable;
//! installs cantools into the test's temp dir if it is missing.

use ergo_can_codec::*;
use ergo_drivers::candump_log::CandumpWriter;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn repo_root() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    p.canonicalize().unwrap_or(p)
}

/// Physical values the DBC must decode for `m`.
fn expected_signals(m: &Message) -> Vec<(&'static str, f64)> {
    let b = |x: bool| x as u8 as f64;
    match m {
        Message::RollerStatus(s) => vec![
            ("EncoderCount", s.encoder_count as f64),
            ("Moment", s.moment_nm()),
            ("DriveState", s.state as u8 as f64),
            ("AliveCounter", s.alive.get() as f64),
        ],
        Message::VelocityCommand(c) => vec![
            ("VelocityRight", c.right_rad_s()),
            ("VelocityLeft", c.left_rad_s()),
            ("AliveCounter", c.alive.get() as f64),
        ],
        Message::DriveControl(c) => vec![
            ("RightEnable", b(c.right.enable())),
            ("RightQuickStop", b(c.right.quick_stop())),
            ("RightFaultReset", b(c.right.fault_reset())),
            ("LeftEnable", b(c.left.enable())),
            ("LeftQuickStop", b(c.left.quick_stop())),
            ("LeftFaultReset", b(c.left.fault_reset())),
            ("AliveCounter", c.alive.get() as f64),
        ],
        Message::DriveConfig(c) => vec![
            ("WatchdogTimeout", c.watchdog_ms as f64),
            ("QuickStopDecel", c.quick_stop_decel_rad_s2()),
            ("VelocityLimit", c.velocity_limit_rad_s()),
            ("ApplyRight", b(c.apply_right)),
            ("ApplyLeft", b(c.apply_left)),
            ("AliveCounter", c.alive.get() as f64),
        ],
        Message::HostHeartbeat(h) => vec![
            ("HostState", h.state as u8 as f64),
            ("AliveCounter", h.alive.get() as f64),
        ],
        Message::DriveHeartbeat(h) => vec![
            ("DriveState", h.state as u8 as f64),
            ("RxRejected", h.rx_rejected as f64),
            ("AliveCounter", h.alive.get() as f64),
        ],
        Message::FaultReport(r) => {
            let f = |bit: u16| b(r.flags.contains(bit));
            vec![
                ("FaultCode", r.code.0 as f64),
                ("FlagCommandWatchdog", f(FaultFlags::COMMAND_WATCHDOG)),
                ("FlagHostHeartbeatLost", f(FaultFlags::HOST_HEARTBEAT_LOST)),
                ("FlagOvercurrent", f(FaultFlags::OVERCURRENT)),
                ("FlagSupplyVoltage", f(FaultFlags::SUPPLY_VOLTAGE)),
                ("FlagOvertemperature", f(FaultFlags::OVERTEMPERATURE)),
                ("FlagEncoder", f(FaultFlags::ENCODER)),
                ("FlagMomentSensor", f(FaultFlags::MOMENT_SENSOR)),
                ("FlagFollowingError", f(FaultFlags::FOLLOWING_ERROR)),
                ("FlagCommErrors", f(FaultFlags::COMM_ERRORS)),
                ("FlagQuickStop", f(FaultFlags::QUICK_STOP)),
                ("FlagInternal", f(FaultFlags::INTERNAL)),
                ("DriveState", r.state as u8 as f64),
                ("RxRejected", r.rx_rejected as f64),
                ("AliveCounter", r.alive.get() as f64),
            ]
        }
    }
}

/// 1.2 s of a 1 kHz session: config, enable, cyclic command + 2 statuses, 10 Hz
/// heartbeats and control, a watchdog fault and its reset; the last 100 cycles in FD
/// framing.
fn session() -> Vec<(Duration, CanFrame, Message)> {
    let mut tx = TxAlive::new();
    let mut out = Vec::new();
    let t0 = Duration::from_secs(1_765_000_000);
    let push = |t: Duration, m: Message, fd: bool, out: &mut Vec<_>| {
        let mut f = m.encode().expect("valid session message");
        if fd {
            f = f.into_fd();
        }
        out.push((t, f, m));
    };
    let cfg = DriveConfig::from_si(50, 80.0, 40.0, tx.next(ids::DRIVE_CONFIG)).unwrap();
    push(t0, Message::DriveConfig(cfg), false, &mut out);
    let cpr = units::DEFAULT_COUNTS_PER_WHEEL_REV;
    for k in 0..1200u32 {
        let t = t0 + Duration::from_micros(1000 * k as u64 + 1000);
        let fd = k >= 1100;
        let time_s = k as f64 * 1e-3;
        let (vr, vl) = (
            3.0 * (time_s * 2.0).sin() - 0.7,
            -2.5 * (time_s * 3.0).cos() + 1.1,
        );
        if k % 100 == 0 {
            let fault = (500..700).contains(&k);
            let bits = ControlBits::new(!fault, false, k == 700);
            push(
                t,
                Message::DriveControl(DriveControl {
                    right: bits,
                    left: bits,
                    alive: tx.next(ids::DRIVE_CONTROL),
                }),
                fd,
                &mut out,
            );
            push(
                t,
                Message::HostHeartbeat(HostHeartbeat {
                    state: HostState::Running,
                    alive: tx.next(ids::HOST_HEARTBEAT),
                }),
                fd,
                &mut out,
            );
            for side in Side::BOTH {
                push(
                    t,
                    Message::DriveHeartbeat(DriveHeartbeat {
                        side,
                        state: if fault {
                            DriveState::Fault
                        } else {
                            DriveState::Enabled
                        },
                        rx_rejected: (k / 100) as u8,
                        alive: tx.next(side.heartbeat_id()),
                    }),
                    fd,
                    &mut out,
                );
            }
        }
        if k == 500 || k == 700 {
            let latched = k == 500;
            push(
                t,
                Message::FaultReport(FaultReport {
                    side: Side::Left,
                    code: if latched {
                        FaultCode::COMMAND_WATCHDOG
                    } else {
                        FaultCode::NONE
                    },
                    flags: FaultFlags(if latched {
                        FaultFlags::COMMAND_WATCHDOG | FaultFlags::QUICK_STOP
                    } else {
                        0
                    }),
                    state: if latched {
                        DriveState::Fault
                    } else {
                        DriveState::Disabled
                    },
                    rx_rejected: 5,
                    alive: tx.next(ids::FAULT_REPORT_LEFT),
                }),
                fd,
                &mut out,
            );
        }
        let cmd = VelocityCommand::from_rad_s(vr, vl, tx.next(ids::VELOCITY_COMMAND)).unwrap();
        push(t, Message::VelocityCommand(cmd), fd, &mut out);
        for (side, v, m_nm) in [
            (Side::Right, vr, 20.0 * (time_s * 5.0).sin()),
            (Side::Left, vl, -15.0 * (time_s * 4.0).cos()),
        ] {
            // Start near the i32 wrap so the log covers the wrap-around.
            let angle = v * time_s + 8191.9 * core::f64::consts::TAU;
            push(
                t + Duration::from_micros(150),
                Message::RollerStatus(RollerStatus {
                    side,
                    encoder_count: units::rad_to_counts_wrapping(angle, cpr),
                    moment_raw: units::moment_to_raw(m_nm).unwrap(),
                    state: DriveState::Enabled,
                    alive: tx.next(side.status_id()),
                }),
                fd,
                &mut out,
            );
        }
    }
    out
}

fn python_with_cantools(tmp: &Path) -> Option<(String, Option<PathBuf>)> {
    let py = "python3";
    let has = |pp: Option<&Path>| {
        let mut c = Command::new(py);
        c.args(["-c", "import cantools"]);
        if let Some(p) = pp {
            c.env("PYTHONPATH", p);
        }
        c.output().map(|o| o.status.success()).unwrap_or(false)
    };
    if Command::new(py).arg("--version").output().is_err() {
        eprintln!("SKIP candump_dbc: python3 not found; cannot run cantools");
        return None;
    }
    if has(None) {
        return Some((py.into(), None));
    }
    let target = tmp.join("pydeps");
    if has(Some(&target)) {
        return Some((py.into(), Some(target)));
    }
    let pip_ok = Command::new(py)
        .args(["-m", "pip", "--version"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !pip_ok {
        eprintln!("SKIP candump_dbc: cantools missing and pip unavailable (python3 -m pip)");
        return None;
    }
    let st = Command::new(py)
        .args(["-m", "pip", "install", "--quiet", "--target"])
        .arg(&target)
        .arg("cantools")
        .status()
        .expect("run pip");
    assert!(st.success(), "pip install cantools failed");
    assert!(
        has(Some(&target)),
        "cantools not importable after pip install"
    );
    Some((py.into(), Some(target)))
}

#[test]
fn codec_candump_log_decodes_with_the_dbc_in_cantools() {
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("candump_dbc");
    std::fs::create_dir_all(&tmp).unwrap();
    let frames = session();
    let log = tmp.join("session.log");
    let expected = tmp.join("session.expected.jsonl");

    let mut w = CandumpWriter::new(std::fs::File::create(&log).unwrap(), "vcan0");
    let mut exp = String::new();
    for (t, f, m) in &frames {
        w.write_frame(*t, f).unwrap();
        write!(exp, "{{\"id\":{},\"signals\":{{", f.id).unwrap();
        for (i, (name, v)) in expected_signals(m).iter().enumerate() {
            if i > 0 {
                exp.push(',');
            }
            write!(exp, "\"{name}\":{v:?}").unwrap();
        }
        exp.push_str("}}\n");
    }
    w.flush().unwrap();
    drop(w);
    std::fs::write(&expected, exp).unwrap();

    // The Rust side parses its own log back identically.
    let text = std::fs::read_to_string(&log).unwrap();
    for (line, (_, f, m)) in text.lines().zip(&frames) {
        let p = candump::parse_line(line).unwrap();
        assert_eq!(p.frame, *f);
        assert_eq!(Message::decode(&p.frame).unwrap(), *m);
    }

    let Some((py, pythonpath)) = python_with_cantools(&tmp) else {
        return;
    };
    let mut cmd = Command::new(py);
    cmd.arg(repo_root().join("tests/dbc/check_dbc.py"))
        .arg(&log)
        .arg("--dbc")
        .arg(repo_root().join("config/ergometer.dbc"))
        .arg("--expected")
        .arg(&expected)
        .arg("--strict");
    if let Some(p) = pythonpath {
        cmd.env("PYTHONPATH", p);
    }
    let out = cmd.output().expect("run check_dbc.py");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "check_dbc.py failed:\n{stdout}\n{stderr}"
    );
    let summary = format!("{} passed, 0 failed", frames.len());
    assert!(stdout.contains(&summary), "{stdout}");
}

#[test]
fn corrupted_log_line_fails_the_dbc_check() {
    // The checker itself must be able to fail: one frame with a wrong CRC.
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("candump_dbc_bad");
    std::fs::create_dir_all(&tmp).unwrap();
    let mut f = VelocityCommand::from_rad_s(1.0, 2.0, AliveCounter::ZERO)
        .unwrap()
        .encode()
        .unwrap();
    f.data[1] ^= 0x40;
    let log = tmp.join("bad.log");
    let mut w = CandumpWriter::new(std::fs::File::create(&log).unwrap(), "vcan0");
    w.write_frame(Duration::from_secs(1), &f).unwrap();
    drop(w);
    let Some((py, pythonpath)) = python_with_cantools(&tmp) else {
        return;
    };
    let mut cmd = Command::new(py);
    cmd.arg(repo_root().join("tests/dbc/check_dbc.py"))
        .arg(&log);
    if let Some(p) = pythonpath {
        cmd.env("PYTHONPATH", p);
    }
    let out = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stdout}{stderr}");
    assert!(stdout.contains("Crc8"), "{stdout}{stderr}");
    assert!(stdout.contains("0 passed, 1 failed"), "{stdout}{stderr}");
}
