//! What ergod's integration tests share: the binary, the demo configuration with
//! service names of their own (tests run in parallel), ergod as a child process and
//! its telemetry. Assertions are on states, cycles and values; the guard only keeps a
//! broken daemon from hanging the run.

#![allow(dead_code)] // each test binary uses its part

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use ergo_ipc as ipc;
use ergo_telemetry::{LoopState, TelemetrySample};

pub const ERGOD: &str = env!("CARGO_BIN_EXE_ergod");
/// Hang guard only: far above anything the assertions depend on.
pub const GUARD: Duration = Duration::from_secs(90);

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn demo() -> String {
    std::fs::read_to_string(repo().join("config/demo.toml")).unwrap()
}

/// A directory of this test process for `tag`.
pub fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ergod-it-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `text` with every line that starts with `key` replaced by `new`.
pub fn replace_line(text: &str, key: &str, new: &str) -> String {
    text.lines()
        .map(|l| if l.starts_with(key) { new } else { l })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

/// The service names of one test's daemon.
pub struct Services {
    /// Telemetry.
    pub telemetry: String,
    /// Control socket.
    pub control: String,
    /// Their common prefix, for further services (`{base}/world`).
    pub base: String,
}

/// The service names of the daemon of test `tag` in this process.
pub fn services(tag: &str) -> Services {
    let base = format!("ergod-it/{tag}-{}", std::process::id());
    Services {
        telemetry: format!("{base}/telemetry"),
        control: format!("{base}/control"),
        base,
    }
}

/// config/demo.toml with the [`services`] of `tag` and `edit`, written to `user.toml`
/// in the test's directory.
pub fn config(tag: &str, edit: impl FnOnce(String) -> String) -> (PathBuf, Services) {
    let names = services(tag);
    let text = demo().replace(
        "service = \"ergod/telemetry\"",
        &format!(
            "service = \"{}\"\ncontrol_service = \"{}\"",
            names.telemetry, names.control
        ),
    );
    assert!(
        text.contains(&names.telemetry),
        "demo.toml has no [telemetry] service line"
    );
    // Tests share two cores with parallel builds: wall-clock overruns are not what
    // they test (the lock-step simulator makes everything else independent of them).
    assert!(text.contains("\nmax_missed_deadlines_per_s"));
    let text = replace_line(
        &text,
        "max_missed_deadlines_per_s",
        "max_missed_deadlines_per_s = 1000",
    );
    let path = tmpdir(tag).join("user.toml");
    std::fs::write(&path, edit(text)).unwrap();
    (path, names)
}

/// ergod as a child process, its log (stderr) in a file; killed if the test ends first.
pub struct Daemon {
    child: Option<Child>,
    log: PathBuf,
}

impl Daemon {
    /// `ergod ARGS`, logging at info level to `log`.
    pub fn start(args: &[&OsStr], log: PathBuf) -> Daemon {
        let f = std::fs::File::create(&log).unwrap();
        let child = Command::new(ERGOD)
            .args(args)
            .env("ERGOD_LOG", "info")
            .stdout(Stdio::null())
            .stderr(f)
            .spawn()
            .unwrap();
        Daemon {
            child: Some(child),
            log,
        }
    }

    /// `ergod --config CFG`, logging beside it.
    pub fn with_config(cfg: &Path) -> Daemon {
        Daemon::start(
            &[OsStr::new("--config"), cfg.as_os_str()],
            cfg.with_extension("log"),
        )
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    pub fn signal(&self, sig: i32) {
        let pid = self.child.as_ref().unwrap().id() as i32;
        // SAFETY: plain kill(2) on our own child.
        unsafe {
            libc::kill(pid, sig);
        }
    }

    /// Waits for the exit status.
    pub fn wait(&mut self) -> i32 {
        let mut child = self.child.take().unwrap();
        let t = Instant::now();
        loop {
            if let Some(st) = child.try_wait().unwrap() {
                return st.code().unwrap_or(-1);
            }
            if t.elapsed() > GUARD {
                let _ = child.kill();
                panic!("ergod did not exit; log:\n{}", self.log());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGTERM, then the exit status.
    pub fn stop(&mut self) -> i32 {
        self.signal(libc::SIGTERM);
        self.wait()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The daemon's telemetry, every sample kept in order of arrival.
pub struct Telemetry {
    sub: ipc::TelemetrySubscription,
    pub samples: Vec<TelemetrySample>,
    /// Samples before this index have been looked at by [`Telemetry::until`].
    seen: usize,
}

impl Telemetry {
    /// Opens the daemon's service once it exists.
    pub fn open(d: &Daemon, service: &str) -> Telemetry {
        let name = format!("it-{}", std::process::id());
        let t = Instant::now();
        loop {
            let sub = ipc::RuntimeDir::for_tools().ok().and_then(|dir| {
                ipc::TelemetrySubscription::open(&dir, &name, service, ipc::TELEMETRY_MAX_BUFFER)
                    .ok()
            });
            if let Some(sub) = sub {
                return Telemetry {
                    sub,
                    samples: Vec::new(),
                    seen: 0,
                };
            }
            assert!(
                t.elapsed() < GUARD,
                "no telemetry service; log:\n{}",
                d.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Collects what has arrived.
    pub fn drain(&mut self) {
        while let Ok(Some(s)) = self.sub.receive() {
            self.samples.push(s);
        }
    }

    /// The index of the first sample after the one the previous call returned (after
    /// none, at first) for which `pred` holds, collecting samples until one does. So
    /// a later call never finds an earlier sample: "Ready after the reset" is not the
    /// Ready before the fault. `pred` sees each sample once, in order.
    pub fn until(
        &mut self,
        d: &Daemon,
        what: &str,
        mut pred: impl FnMut(&TelemetrySample) -> bool,
    ) -> usize {
        let t = Instant::now();
        loop {
            self.drain();
            let from = self.seen;
            self.seen = self.samples.len();
            if let Some(i) = self.samples[from..].iter().position(&mut pred) {
                self.seen = from + i + 1;
                return from + i;
            }
            assert!(
                t.elapsed() < GUARD,
                "never saw {what}; last sample {:?}; log:\n{}",
                self.samples.last().map(|s| (
                    s.cycle,
                    s.state,
                    s.fault_flags,
                    s.stage_index,
                    s.path_distance_m,
                    s.grade_pct
                )),
                d.log()
            );
            self.sub.wait(Duration::from_millis(5));
        }
    }
}

impl Telemetry {
    /// [`Telemetry::until`]'s sample itself.
    pub fn sample_until(
        &mut self,
        d: &Daemon,
        what: &str,
        pred: impl FnMut(&TelemetrySample) -> bool,
    ) -> TelemetrySample {
        let i = self.until(d, what, pred);
        self.samples[i]
    }
}

pub fn state(s: &TelemetrySample) -> LoopState {
    s.loop_state().unwrap()
}

pub fn running(s: &TelemetrySample) -> bool {
    s.loop_state() == Some(LoopState::Running)
}
