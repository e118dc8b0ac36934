//! `ergod --protocol FILE` and a protocol uploaded over the control socket, on the
//! built-in simulator: the README's commands with every ready-made protocol, a short
//! protocol run to its end, the upload's refusals, and bad files (exit 2, file:line:key).
//! Asserted by states, stages and cycle counts, never by wall-clock bounds (the guard
//! only keeps a broken daemon from hanging the run).

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use ergo_ipc as ipc;
use ergo_ipc::protocol_upload::encode_stage;
use ergo_metrics::{Force, ResistanceSpec, StageSpec, StageSpecMode};
use ergo_telemetry::{CommandKind, CommandResult, ControlRequest, LoopState, StageMode};

mod common;

use common::*;

/// `ergod --config CFG [--protocol FILE]`.
fn with_protocol(cfg: &Path, protocol: Option<&Path>) -> Daemon {
    let mut args = vec![OsStr::new("--config"), cfg.as_os_str()];
    if let Some(p) = protocol {
        args.push(OsStr::new("--protocol"));
        args.push(p.as_os_str());
    }
    Daemon::start(&args, cfg.with_extension("log"))
}

fn write(tag: &str, name: &str, text: &str) -> PathBuf {
    let p = tmpdir(tag).join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn every_ready_made_protocol_runs_from_the_readme_command_on_the_demo_simulator() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo().join("config/protocols"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 5, "{files:?}");
    // The README's and docs/protocols.md's commands name files run here, with the demo
    // configuration (only its service names and overrun tolerance differ below).
    for doc in ["README.md", "docs/protocols.md"] {
        let text = std::fs::read_to_string(repo().join(doc)).unwrap();
        let cmds: Vec<&str> = text
            .lines()
            .filter(|l| l.starts_with("ergod --config config/demo.toml --protocol "))
            .collect();
        assert!(!cmds.is_empty(), "{doc} has the demo protocol command");
        for c in cmds {
            let f = c.split_whitespace().nth(4).unwrap();
            assert!(files.contains(&repo().join(f)), "{doc}: {c}");
        }
    }
    for file in &files {
        let tag = file.file_stem().unwrap().to_string_lossy().into_owned();
        let (cfg, svc) = config(&tag, |t| t);
        let p = ergo_config::ProtocolSource::load(file).unwrap();
        let first_mode = p.raw.stage[0].get_ref().mode.get_ref().clone();
        let mut d = with_protocol(&cfg, Some(file));
        let mut t = Telemetry::open(&d, &svc.telemetry);
        // Autostart runs the protocol: stage 1 in its mode, its clock running.
        let i = t.until(&d, "stage 1 running", |s| {
            state(s) == LoopState::Running && s.stage_index == 0
        });
        let s0 = t.samples[i];
        let mode = StageMode::from_code(s0.stage_mode).unwrap();
        assert_eq!(mode.name(), first_mode, "{}", file.display());
        t.until(&d, "0.5 s into stage 1", |s| {
            s.stage_index == 0 && s.stage_elapsed_s >= s0.stage_elapsed_s + 0.5
        });
        assert!(t.samples[i..].iter().all(|s| s.fault_flags == 0));
        let rc = d.stop();
        let log = d.log();
        assert_eq!(rc, 0, "{}: log:\n{log}", file.display());
        assert!(log.contains("protocol loaded"), "{log}");
        println!("{}: stage 1 {mode:?} ran; exit 0", file.display());
    }
}

#[test]
fn a_short_protocol_advances_its_stages_and_ends_in_a_normal_stop_to_ready() {
    let proto = write(
        "short",
        "short.toml",
        "name = \"short\"\n\n[[stage]]\nmode = \"isokinetic\"\nduration_s = 1.5\nspeed_m_s = 0.6\n\n\
         [[stage]]\nmode = \"resistance\"\nduration_s = 1.5\nfrom_n = 10\nto_n = 30\n",
    );
    let (cfg, svc) = config("short", |t| t);
    let mut d = with_protocol(&cfg, Some(&proto));
    let mut t = Telemetry::open(&d, &svc.telemetry);
    let i1 = t.until(&d, "stage 1", |s| s.stage_index == 0);
    let i2 = t.until(&d, "stage 2", |s| s.stage_index == 1);
    let end = t.until(&d, "Ready after the protocol", |s| {
        state(s) == LoopState::Ready
    });
    let r = 0.30;
    let s1 = &t.samples[i1..i2];
    let s2 = &t.samples[i2..end];
    let over = s1
        .iter()
        .flat_map(|s| s.model_wheel_speed_rad_s)
        .map(|w| w.abs() * r - 0.6)
        .fold(f64::MIN, f64::max);
    assert!(over <= 1e-12, "model above the 0.6 m/s ceiling by {over}");
    assert!(s1
        .iter()
        .all(|s| s.stage_mode == StageMode::Isokinetic.code()));
    let last2 = s2.iter().rev().find(|s| s.stage_index == 1).unwrap();
    assert_eq!(last2.stage_mode, StageMode::Resistance.code());
    assert!(
        (last2.stage_target - 30.0).abs() < 0.05,
        "{}",
        last2.stage_target
    );
    // The end: a ramp (SafeStop), then Ready, no stage, no fault.
    assert!(s2.iter().any(|s| state(s) == LoopState::SafeStop));
    let e = &t.samples[end];
    assert_eq!((e.stage_index, e.fault_flags), (u32::MAX, 0));
    assert!(
        e.push_count[0] >= 1,
        "the scripted user's pushes were counted"
    );
    assert_eq!(d.stop(), 0, "{}", d.log());
}

fn ctl(dir: &ipc::RuntimeDir, service: &str, req: ControlRequest) -> u32 {
    let mut client = ipc::ControlClient::connect(dir, service).unwrap();
    let r = client
        .call(req, Duration::from_secs(10))
        .unwrap()
        .expect("an answer from ergod");
    assert_eq!(r.seq, req.seq);
    r.result
}

#[test]
fn a_protocol_uploaded_stage_by_stage_runs_at_start_and_a_bad_stage_is_refused() {
    let (cfg, svc) = config("upload", |t| {
        t.replace("autostart = true", "autostart = false")
    });
    let mut d = with_protocol(&cfg, None);
    let mut t = Telemetry::open(&d, &svc.telemetry);
    t.until(&d, "Ready", |s| state(s) == LoopState::Ready);
    let dir = &ipc::RuntimeDir::locate().unwrap();
    let ok = CommandResult::Ok.code();
    let invalid = CommandResult::InvalidParameters.code();
    let specs = [
        StageSpec {
            duration_s: 2.0,
            mode: StageSpecMode::Power {
                power_w: 20.0,
                min_speed_m_s: Some(0.5),
            },
        },
        StageSpec {
            duration_s: 2.0,
            mode: StageSpecMode::Resistance(ResistanceSpec::Constant(Force::WeightFraction(0.02))),
        },
    ];
    // A ceiling above the rig's 0.9 × 15 rad/s × 0.3 m = 4.05 m/s: refused by ergod.
    let bad = StageSpec {
        duration_s: 2.0,
        mode: StageSpecMode::Isokinetic { speed_m_s: 4.5 },
    };
    let w = encode_stage(0, 1, &bad).unwrap();
    assert_eq!(
        ctl(dir, &svc.control, ControlRequest::protocol_stage(1, w)),
        invalid
    );
    // Out of order: refused.
    let w = encode_stage(1, 2, &specs[1]).unwrap();
    assert_eq!(
        ctl(dir, &svc.control, ControlRequest::protocol_stage(2, w)),
        invalid
    );
    // In order: the last answer is the loop's.
    for (i, s) in specs.iter().enumerate() {
        let w = encode_stage(i, 2, s).unwrap();
        let r = ctl(
            dir,
            &svc.control,
            ControlRequest::protocol_stage(10 + i as u64, w),
        );
        assert_eq!(r, ok, "stage {i}");
    }
    assert_eq!(
        ctl(
            dir,
            &svc.control,
            ControlRequest::new(CommandKind::Start, 20)
        ),
        ok
    );
    let i = t.until(&d, "the power stage", |s| {
        s.stage_index == 0 && s.stage_mode == StageMode::Power.code()
    });
    assert_eq!(t.samples[i].stage_target, 20.0);
    let j = t.until(&d, "the resistance stage", |s| s.stage_index == 1);
    // μ = 0.02 of 99 kg × g.
    let f = 0.02 * 99.0 * 9.80665;
    assert!((t.samples[j].stage_target - f).abs() < 1e-9);
    t.until(&d, "Ready after it", |s| {
        state(s) == LoopState::Ready && s.stage_index == u32::MAX
    });
    // Used up: the next start is free propulsion.
    assert_eq!(
        ctl(
            dir,
            &svc.control,
            ControlRequest::new(CommandKind::Start, 30)
        ),
        ok
    );
    let k = t.until(&d, "Running again", |s| {
        state(s) == LoopState::Running && s.last_command_seq > 0
    });
    let c = t.samples[k].cycle;
    t.until(&d, "200 cycles later", |s| s.cycle > c + 200);
    assert!(t.samples[k..].iter().all(|s| s.stage_index == u32::MAX));
    assert_eq!(d.stop(), 0, "{}", d.log());
    let log = d.log();
    assert!(log.contains("protocol upload refused"), "{log}");
    assert!(log.contains("above the rig's isokinetic limit"), "{log}");
}

#[test]
fn a_bad_protocol_file_exits_2_naming_file_line_and_key_before_anything_starts() {
    let (cfg, _) = config("bad", |t| t);
    let cases = [
        (
            "ceiling.toml",
            "[[stage]]\nmode = \"isokinetic\"\nduration_s = 10\nspeed_m_s = 4.5\n",
            ":4: stage[1].speed_m_s = 4.5",
        ),
        (
            "typo.toml",
            "[[stage]]\nmode = \"free\"\nduration_s = 10\nrolling_resistence_scale = 2\n",
            ":4",
        ),
        (
            "power.toml",
            "[[stage]]\nmode = \"power\"\nduration_s = 10\npower_w = 30\n",
            "min_speed_m_s",
        ),
    ];
    for (name, text, want) in cases {
        let p = write("bad", name, text);
        for flag in ["--config", "--check-config"] {
            let out = Command::new(ERGOD)
                .arg(flag)
                .arg(&cfg)
                .arg("--protocol")
                .arg(&p)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{name} {flag}: {err}");
            assert_eq!(err.lines().count(), 1, "one line: {err}");
            assert!(err.contains(name) && err.contains(want), "{name}: {err}");
        }
    }
    let missing = tmpdir("bad").join("missing.toml");
    let out = Command::new(ERGOD)
        .arg("--config")
        .arg(&cfg)
        .arg("--protocol")
        .arg(&missing)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
