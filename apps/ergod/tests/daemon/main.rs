//! The `ergod` binary on its built-in simulator (no CAN needed): runs, publishes,
//! obeys control commands, latches faults, stops cleanly on SIGTERM, refuses bad
//! configurations with exit 2 and the key and line. Behaviour is asserted by counts,
//! states and cycle numbers, never by wall-clock bounds (timeouts below only keep a
//! broken daemon from hanging the test run).

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ergo_ipc as ipc;
use ergo_telemetry::{
    fault, CommandKind, CommandResult, ControlRequest, LoopState, TelemetrySample,
};

#[path = "../common/mod.rs"]
mod common;
mod config_checks;

use common::*;

fn ctl(
    dir: &ipc::RuntimeDir,
    service: &str,
    req: ControlRequest,
) -> ergo_telemetry::ControlResponse {
    let mut client = ipc::ControlClient::connect(dir, service).unwrap();
    client
        .call(req, Duration::from_secs(10))
        .unwrap()
        .expect("an answer from ergod")
}

#[test]
fn demo_runs_the_loop_and_stops_cleanly_on_sigterm() {
    let (cfg, svc) = config("demo", |t| t);
    let mut d = Daemon::with_config(&cfg);
    let mut t = Telemetry::open(&d, &svc.telemetry);
    // Autostart: Ready, then Running; then four simulated seconds of pushing (the
    // scripted user waits for the calibration, then pushes once a second).
    let i_run = t.until(&d, "Running", |s| state(s) == LoopState::Running);
    let run_cycle = t.samples[i_run].cycle;
    t.until(&d, "4 s of Running", |s| s.cycle >= run_cycle + 4000);
    let n = t.samples.len();
    let run: Vec<&TelemetrySample> = t.samples[i_run..].iter().collect();
    // Every sample arrived, in order (buffer sized for it).
    for w in t.samples.windows(2) {
        assert_eq!(w[1].cycle, w[0].cycle + 1, "gap in the telemetry");
    }
    assert!(n >= 2000);
    for s in &run {
        assert_eq!(
            state(s),
            LoopState::Running,
            "left Running at cycle {}",
            s.cycle
        );
        assert_eq!(s.fault_flags, 0);
        assert_eq!(s.rate_hz, 1000);
        for v in s.wheel_speed_rad_s.iter().chain(&s.model_wheel_speed_rad_s) {
            assert!(v.is_finite());
            assert!(v.abs() < 15.0);
        }
    }
    // The scripted user pushes: the chair moves forward, rollers follow the model.
    let last = run.last().unwrap();
    assert!(
        last.pose_x_m > 0.5,
        "chair did not move: x = {}",
        last.pose_x_m
    );
    let moving: Vec<_> = run
        .iter()
        .filter(|s| s.model_wheel_speed_rad_s[0] > 1.0)
        .collect();
    assert!(moving.len() > 500);
    for s in &moving {
        let e = (s.wheel_speed_rad_s[0] - s.model_wheel_speed_rad_s[0]).abs();
        assert!(
            e < 0.2 * s.model_wheel_speed_rad_s[0],
            "right roller off the model: {e}"
        );
    }
    d.signal(libc::SIGTERM);
    let rc = d.wait();
    let log = d.log();
    assert_eq!(rc, 0, "exit status; log:\n{log}");
    // The ramp: after the signal, SafeStop then Ready, and the commands went to zero.
    t.drain();
    let tail = &t.samples[n..];
    assert!(
        tail.iter().any(|s| state(s) == LoopState::SafeStop),
        "no SafeStop ramp"
    );
    let end = t.samples.last().unwrap();
    assert_eq!(state(end), LoopState::Ready);
    assert_eq!(end.command_rad_s, [0.0, 0.0]);
    assert!(log.contains("READY"), "{log}");
    assert!(
        log.contains("loop_allocations_after_first_cycle=0"),
        "{log}"
    );
    assert!(log.contains("telemetry_failures=0"), "{log}");
}

#[test]
fn control_commands_follow_the_state_machine() {
    let (cfg, svc) = config("ctl", |t| {
        t.replace("autostart = true", "autostart = false")
    });
    let mut d = Daemon::with_config(&cfg);
    let mut t = Telemetry::open(&d, &svc.telemetry);
    t.until(&d, "Ready", |s| state(s) == LoopState::Ready);
    let dir = &ipc::RuntimeDir::locate().unwrap();
    let ok = CommandResult::Ok.code();
    // Status changes nothing.
    let r = ctl(
        dir,
        &svc.control,
        ControlRequest::new(CommandKind::Status, 1),
    );
    assert_eq!((r.result, r.seq, r.state), (ok, 1, LoopState::Ready.code()));
    // Dynamics below the stability limit: refused before reaching the loop.
    let r = ctl(
        dir,
        &svc.control,
        ControlRequest::set_dynamics(2, 10.0, 7.0, 14.0),
    );
    assert_eq!(r.result, CommandResult::InvalidParameters.code());
    // Valid dynamics in Ready: accepted.
    let r = ctl(
        dir,
        &svc.control,
        ControlRequest::set_dynamics(3, 80.0, 6.0, 12.0),
    );
    assert_eq!(r.result, ok);
    // Reset without a fault: wrong state.
    let r = ctl(
        dir,
        &svc.control,
        ControlRequest::new(CommandKind::ResetFault, 4),
    );
    assert_eq!(r.result, CommandResult::WrongState.code());
    // Start.
    let r = ctl(
        dir,
        &svc.control,
        ControlRequest::new(CommandKind::Start, 5),
    );
    assert_eq!((r.result, r.state), (ok, LoopState::Running.code()));
    // Dynamics while Running: refused by the loop.
    let r = ctl(
        dir,
        &svc.control,
        ControlRequest::set_dynamics(6, 99.0, 7.05, 14.0),
    );
    assert_eq!(r.result, CommandResult::WrongState.code());
    // A request from a newer protocol version: refused.
    let mut bad = ControlRequest::new(CommandKind::Stop, 7);
    bad.version = 99;
    assert_eq!(
        ctl(dir, &svc.control, bad).result,
        CommandResult::VersionMismatch.code()
    );
    // Stop: SafeStop ramp, then Ready.
    let r = ctl(dir, &svc.control, ControlRequest::new(CommandKind::Stop, 8));
    assert_eq!(r.result, ok);
    t.until(&d, "Ready after stop", |s| {
        state(s) == LoopState::Ready && s.last_command_seq > 0
    });
    // The loop saw the commands in order: telemetry echoes the last one processed.
    assert!(t.samples.iter().any(|s| state(s) == LoopState::Running));
    d.signal(libc::SIGINT);
    assert_eq!(d.wait(), 0, "{}", d.log());
}

#[test]
fn lost_status_frames_latch_a_fault_within_the_timeout_and_reset_recovers() {
    // The simulator stops sending status frames for 200 ms of simulated time, 3 s
    // after start-up (Running by then).
    let (cfg, svc) = config("stale", |t| {
        t.replace(
            "autostart = true",
            "autostart = true\nfaults = \"at=3s drop-status=200ms\"",
        )
    });
    let mut d = Daemon::with_config(&cfg);
    let mut t = Telemetry::open(&d, &svc.telemetry);
    let i_fault = t.until(&d, "status-stale fault", |s| {
        s.fault_flags & fault::STATUS_STALE != 0
    });
    // Frame-counted detection time: from the first cycle without a status frame to
    // the cycle that latched the fault, at most the 20-cycle (20 ms) timeout.
    let i_first_missing = (1..=i_fault)
        .rev()
        .take_while(|&i| t.samples[i].status_missing > t.samples[i - 1].status_missing)
        .last()
        .expect("status_missing rose before the fault");
    let detect_cycles = t.samples[i_fault].cycle - t.samples[i_first_missing].cycle + 1;
    assert!(
        (1..=20).contains(&detect_cycles),
        "stale status detected after {detect_cycles} cycles"
    );
    assert_eq!(t.samples[i_fault - 1].fault_flags, 0);
    assert_eq!(state(&t.samples[i_fault - 1]), LoopState::Running);
    // Latched: SafeStop ramp, then Fault with zero commands, and it stays there.
    let i_f = t.until(&d, "Fault", |s| state(s) == LoopState::Fault);
    assert!(t.samples[i_fault..i_f]
        .iter()
        .all(|s| s.command_rad_s.iter().all(|c| c.is_finite())));
    let fault_cycle = t.samples[i_f].cycle;
    t.until(&d, "500 cycles in Fault", |s| s.cycle >= fault_cycle + 500);
    for s in &t.samples[i_f..] {
        assert_eq!(state(s), LoopState::Fault, "left Fault without a reset");
        assert_eq!(s.command_rad_s, [0.0, 0.0]);
        assert_ne!(s.fault_flags & fault::STATUS_STALE, 0);
    }
    assert!(t.samples[i_f].fault_counters[0] >= 1);
    assert!(
        d.log().contains("fault latched: status-stale"),
        "{}",
        d.log()
    );
    // Explicit reset: the frames are back, so the loop recalibrates to Ready (and
    // autostart does not restart it: only the first Ready autostarts).
    let dir = &ipc::RuntimeDir::locate().unwrap();
    let r = ctl(
        dir,
        &svc.control,
        ControlRequest::new(CommandKind::ResetFault, 1),
    );
    assert_eq!(r.result, CommandResult::Ok.code());
    // (`until` looks only after its previous find: not the Ready before the fault.)
    t.until(&d, "Ready after reset", |s| {
        state(s) == LoopState::Ready && s.fault_flags == 0
    });
    d.signal(libc::SIGTERM);
    assert_eq!(d.wait(), 0, "{}", d.log());
}
#[test]
fn python_subscriber_receives_the_samples_ergo_record_would() {
    // Needs python3 with iceoryx2==0.10.0; installs it if missing, skips if it cannot.
    let py = Command::new("python3")
        .args(["-c", "import iceoryx2"])
        .output();
    let have = matches!(&py, Ok(o) if o.status.success());
    if !have {
        let pip = Command::new("python3")
            .args(["-m", "pip", "install", "--quiet", "iceoryx2==0.10.0"])
            .output();
        if !matches!(&pip, Ok(o) if o.status.success()) {
            eprintln!(
                "SKIP python_subscriber: python3 with `pip install iceoryx2==0.10.0` is not \
                 available here: {:?}",
                pip.map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
            );
            return;
        }
    }
    let (cfg, svc) = config("python", |t| t);
    let mut d = Daemon::with_config(&cfg);
    let mut t = Telemetry::open(&d, &svc.telemetry);
    let i = t.until(&d, "Running", |s| state(s) == LoopState::Running);
    let c0 = t.samples[i].cycle;
    let script = repo().join("examples/python/subscriber.py");
    let mut child = Command::new("python3")
        .arg(&script)
        .args(["--service", &svc.telemetry, "--seconds", "3", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Meanwhile the Rust subscriber keeps every sample, like ergo record.
    let deadline = Instant::now() + GUARD;
    let status = loop {
        t.drain();
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        assert!(Instant::now() < deadline, "python subscriber hangs");
        std::thread::sleep(Duration::from_millis(5));
    };
    t.drain();
    let mut out = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "python failed: {err}");
    let line = out.lines().last().unwrap_or_default();
    let v: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {out}"));
    let n = v["samples"].as_u64().unwrap();
    assert!(n > 1000, "python received {n} samples in 3 s");
    assert_eq!(v["gaps"].as_u64(), Some(0), "{line}");
    assert_eq!(v["versions"], serde_json::json!([ergo_telemetry::VERSION]));
    assert_eq!(v["rates_hz"], serde_json::json!([1000]));
    assert_eq!(v["speeds_finite"], serde_json::json!(true));
    assert!(v["states"]["running"].as_u64().unwrap() > 0, "{line}");
    let first = v["first_cycle"].as_u64().unwrap();
    let last = v["last_cycle"].as_u64().unwrap();
    assert_eq!(
        last - first + 1,
        n,
        "cycle counter strictly increasing by one"
    );
    assert!(first > c0);
    // The values match what the Rust subscriber (ergo record's path) saw at that cycle.
    let lc = v["last"]["cycle"].as_u64().unwrap();
    let rust = t
        .samples
        .iter()
        .find(|s| s.cycle == lc)
        .expect("same cycle in Rust");
    let py_speed: Vec<f64> = v["last"]["wheel_speed_rad_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let py_model: Vec<f64> = v["last"]["model_wheel_speed_rad_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let py_angle: Vec<f64> = v["last"]["wheel_angle_rad"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    // Same bits on both sides; the JSON text round trip may move the last digit.
    let same = |a: &[f64], b: &[f64; 2], what: &str| {
        for k in 0..2 {
            assert!(
                (a[k] - b[k]).abs() <= 1e-12 * b[k].abs().max(1.0),
                "{what}[{k}]: python {} rust {}",
                a[k],
                b[k]
            );
        }
    };
    same(&py_speed, &rust.wheel_speed_rad_s, "wheel_speed_rad_s");
    same(
        &py_model,
        &rust.model_wheel_speed_rad_s,
        "model_wheel_speed_rad_s",
    );
    same(&py_angle, &rust.wheel_angle_rad, "wheel_angle_rad");
    assert_eq!(v["last"]["state"], "running");
    // The layout-2 field at the end is read at the right offset too.
    assert_eq!(v["relay_dropped"].as_u64(), Some(rust.relay_dropped));
    d.signal(libc::SIGTERM);
    assert_eq!(d.wait(), 0, "{}", d.log());
}
