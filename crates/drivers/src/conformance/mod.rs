//! The transport conformance suite: written once, generic over [`CanTransport`], run
//! against the in-process pair by `cargo test` and against two SocketCAN sockets on a
//! real `vcan` by the HIL suite (`tests/hil/`):
//!
//! ```no_run
//! use ergo_drivers::{conformance, SocketCanConfig, SocketCanTransport};
//! let cfg = SocketCanConfig::new("vcan0").with_fd(true);
//! let report = conformance::run_all(
//!     || (SocketCanTransport::open(&cfg).unwrap(), SocketCanTransport::open(&cfg).unwrap()),
//!     &conformance::Options::default(),
//! );
//! assert!(report.all_passed(), "{report}");
//! ```
//!
//! Each case gets a fresh pair from `make_pair`. Waiting for a frame is bounded by
//! `Options::max_wait` only so that a broken transport fails instead of hanging; no
//! case asserts how fast anything happens.
//!
//! The cases themselves and their registry are in `cases`.

use crate::transport::CanTransport;
use ergo_can_codec::{
    AliveCounter, ControlBits, DriveConfig, DriveControl, DriveHeartbeat, DriveState, FaultCode,
    FaultFlags, FaultReport, HostHeartbeat, HostState, Message, RollerStatus, Side,
    VelocityCommand,
};
use std::fmt;
use std::time::Duration;

mod cases;

use cases::cases;

/// Suite options.
#[derive(Debug, Clone)]
pub struct Options {
    /// Upper bound on waiting for an expected frame before the case fails.
    pub max_wait: Duration,
    /// Frames sent by the flood case (should exceed every queue involved).
    pub flood_frames: usize,
    /// Sleep between polls while waiting.
    pub poll_interval: Duration,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_wait: Duration::from_secs(5),
            flood_frames: 5000,
            poll_interval: Duration::from_micros(200),
        }
    }
}

/// Outcome of one case.
#[derive(Debug, Clone)]
pub struct CaseResult {
    /// Case name.
    pub name: &'static str,
    /// `Ok(note)` or `Err(reason)`.
    pub outcome: Result<String, String>,
}

/// Outcomes of all cases.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Per case, in run order.
    pub cases: Vec<CaseResult>,
}

impl Report {
    /// Number of passed cases.
    pub fn passed(&self) -> usize {
        self.cases.iter().filter(|c| c.outcome.is_ok()).count()
    }
    /// Number of failed cases.
    pub fn failed(&self) -> usize {
        self.cases.len() - self.passed()
    }
    /// True if no case failed.
    pub fn all_passed(&self) -> bool {
        self.failed() == 0
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for c in &self.cases {
            match &c.outcome {
                Ok(note) if note.is_empty() => writeln!(f, "PASS {}", c.name)?,
                Ok(note) => writeln!(f, "PASS {} ({note})", c.name)?,
                Err(e) => writeln!(f, "FAIL {}: {e}", c.name)?,
            }
        }
        write!(f, "{} passed, {} failed", self.passed(), self.failed())
    }
}

type CaseFn<T> = fn(&mut T, &mut T, &Options) -> Result<String, String>;

/// The cases, by name.
pub fn case_names() -> Vec<&'static str> {
    cases::<crate::InProcEndpoint>()
        .iter()
        .map(|(n, _)| *n)
        .collect()
}

/// Runs every case, each on a fresh pair from `make_pair`.
pub fn run_all<T, F>(mut make_pair: F, opts: &Options) -> Report
where
    T: CanTransport,
    F: FnMut() -> (T, T),
{
    let mut report = Report::default();
    for (name, case) in cases::<T>() {
        let (mut a, mut b) = make_pair();
        let outcome = case(&mut a, &mut b, opts);
        report.cases.push(CaseResult { name, outcome });
    }
    report
}

/// Runs a single case by name (`None` if unknown).
pub fn run_one<T, F>(name: &str, mut make_pair: F, opts: &Options) -> Option<CaseResult>
where
    T: CanTransport,
    F: FnMut() -> (T, T),
{
    let (n, case) = cases::<T>().into_iter().find(|(n, _)| *n == name)?;
    let (mut a, mut b) = make_pair();
    Some(CaseResult {
        name: n,
        outcome: case(&mut a, &mut b, opts),
    })
}

/// One sample of every message type (both sides where per-side), alive counters set.
pub fn sample_messages() -> Vec<Message> {
    let a = |n| AliveCounter::new(n).unwrap_or(AliveCounter::ZERO);
    let mut v = Vec::new();
    for side in Side::BOTH {
        v.push(Message::RollerStatus(RollerStatus {
            side,
            encoder_count: -123_456_789 + side as i32,
            moment_raw: -4321,
            state: DriveState::Enabled,
            alive: a(3),
        }));
        v.push(Message::DriveHeartbeat(DriveHeartbeat {
            side,
            state: DriveState::Disabled,
            rx_rejected: 7,
            alive: a(15),
        }));
        v.push(Message::FaultReport(FaultReport {
            side,
            code: FaultCode::COMMAND_WATCHDOG,
            flags: FaultFlags(FaultFlags::COMMAND_WATCHDOG | FaultFlags::QUICK_STOP),
            state: DriveState::Fault,
            rx_rejected: 2,
            alive: a(9),
        }));
    }
    v.push(Message::VelocityCommand(VelocityCommand {
        right_raw: 123_456,
        left_raw: -654_321,
        alive: a(1),
    }));
    v.push(Message::DriveControl(DriveControl {
        right: ControlBits::new(true, false, false),
        left: ControlBits::new(false, true, true),
        alive: a(4),
    }));
    v.push(Message::DriveConfig(DriveConfig {
        watchdog_ms: 50,
        quick_stop_decel_raw: 5000,
        velocity_limit_raw: 4000,
        apply_right: true,
        apply_left: true,
        alive: a(6),
    }));
    v.push(Message::HostHeartbeat(HostHeartbeat {
        state: HostState::Running,
        alive: a(11),
    }));
    v
}
