//! The daemon's sections of `user.toml`: `[loop]`, `[can]`, `[safety]`, `[hardware]`,
//! `[telemetry]`. Offline tools ignore them; `ergod` requires all but `[telemetry]`.
//!
//! Safety limits have **no silent defaults**: only the values the project specifies
//! (maximum wheel speed 15 rad/s as on the reference rig, status timeout 20 ms, loop
//! priority 80, telemetry service `ergod/telemetry`) and the loop's detection
//! thresholds may be omitted; everything else a lab must write down, and
//! `ergod --check-config` prints what was assumed. The limits, their rules and their
//! defaults are the loop's (`ergo_rt_loop::LoopConfig`); this module maps the file
//! onto them.
//!
//! The sections as written are in `raw`, the file's mapping onto the checked types in
//! `load` (one function per section in `sections`).

use std::ops::Range;

use ergo_can_codec::busload::{self, BusTiming, FrameFormat, ScheduleEntry};
use ergo_model::ModelKind;
use toml::Spanned;

use crate::ModelConfig;

mod load;
mod raw;
mod sections;

pub use load::load_daemon_config;
pub(crate) use load::V;
pub use raw::*;
pub(crate) use sections::interface_name;

/// Default `[telemetry] service`.
pub const DEFAULT_TELEMETRY_SERVICE: &str = "ergod/telemetry";
/// Default `[telemetry] control_service`.
pub const DEFAULT_CONTROL_SERVICE: &str = "ergod/control";

type S<T> = Spanned<T>;

/// Control rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopRate {
    /// 1 kHz.
    Hz1000,
    /// 2 kHz.
    Hz2000,
}

impl LoopRate {
    /// Cycles per second.
    pub fn hz(self) -> u32 {
        match self {
            LoopRate::Hz1000 => 1000,
            LoopRate::Hz2000 => 2000,
        }
    }
    /// Period in nanoseconds.
    pub fn period_ns(self) -> u64 {
        1_000_000_000 / self.hz() as u64
    }
    /// Period in seconds.
    pub fn period_s(self) -> f64 {
        1.0 / self.hz() as f64
    }
}

/// How the loop thread runs (`[loop]` minus the control timing).
#[derive(Debug, Clone, PartialEq)]
pub struct ThreadConfig {
    /// SCHED_FIFO priority 1..=99.
    pub priority: u8,
    /// Core to pin to.
    pub core: Option<usize>,
    /// Degrade to a non-RT run with a warning instead of refusing to start.
    pub allow_non_rt: bool,
}

/// CAN framing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CanMode {
    /// Classic CAN, 8-byte frames.
    Classic,
    /// CAN FD with bit-rate switch.
    Fd,
}

/// Validated `[can]`.
#[derive(Debug, Clone, PartialEq)]
pub struct CanConfig {
    /// Interface (None only with the simulator).
    pub interface: Option<String>,
    /// Framing.
    pub mode: CanMode,
    /// Nominal bit rate.
    pub bitrate: u32,
    /// Data bit rate (FD), equal to `bitrate` for classic.
    pub data_bitrate: u32,
}

impl CanConfig {
    /// Frame format for the bus-load computation.
    pub fn frame_format(&self) -> FrameFormat {
        match self.mode {
            CanMode::Classic => FrameFormat::Classic,
            CanMode::Fd => FrameFormat::Fd { brs: true },
        }
    }
    /// Bus timing for the bus-load computation.
    pub fn timing(&self) -> BusTiming {
        BusTiming {
            nominal_bps: self.bitrate as f64,
            data_bps: self.data_bitrate as f64,
        }
    }
    /// The protocol's steady-state schedule with this framing and heartbeat rate.
    pub fn schedule(&self, heartbeat_hz: f64) -> [ScheduleEntry; 6] {
        busload::ergometer_schedule(self.frame_format(), heartbeat_hz)
    }
}

/// Validated `[hardware]`.
#[derive(Debug, Clone, PartialEq)]
pub enum HardwareConfig {
    /// The built-in roller simulator with a scripted user.
    Sim {
        /// Scenario name as written (ergod checks it against the simulator's list and
        /// reports an unknown one with [`DaemonConfig::scenario_span`]).
        scenario: String,
        /// Go Running without a start command.
        autostart: bool,
        /// Fault-injection script (empty: none); ergod parses it and reports errors
        /// with [`DaemonConfig::faults_span`].
        faults: String,
    },
    /// Real (or virtual) CAN through SocketCAN on `can.interface`.
    SocketCan,
}

/// Validated `[telemetry]`.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryConfig {
    /// Publish samples.
    pub enabled: bool,
    /// Telemetry service name.
    pub service: String,
    /// Control service name.
    pub control_service: String,
}

/// The whole validated daemon configuration.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// `[chair]` + `[dynamics]` (stability limits enforced).
    pub model: ModelConfig,
    /// Which model the loop runs (`loop.model`).
    pub model_kind: ModelKind,
    /// The control loop's configuration: `[loop]` rate and calibration, `[can]`
    /// heartbeat and encoder resolution, `[safety]` — validated by the loop's own
    /// rules ([`ergo_rt_loop::LoopConfig::validate`]).
    pub control: ergo_rt_loop::LoopConfig,
    /// The loop thread (`[loop]` priority, core, non-RT permission).
    pub thread: ThreadConfig,
    /// `[can]`.
    pub can: CanConfig,
    /// `[hardware]`.
    pub hardware: HardwareConfig,
    /// `[drives]`: the roller profile.
    pub drives: crate::DrivesConfig,
    /// `[telemetry]`.
    pub telemetry: TelemetryConfig,
    /// `[inputs]` service names.
    pub inputs: crate::inputs::InputServices,
    /// `[world]`, if the file has one (`ergod --world FILE` may give it instead).
    pub world: Option<crate::WorldConfig>,
    /// Worst-case bus load of the schedule (fraction), already checked ≤ 85 %.
    pub bus_load: f64,
    /// Keys that were omitted and took the project's documented default.
    pub defaults_used: Vec<String>,
    /// Span of `hardware.scenario` (for errors about an unknown scenario).
    pub scenario_span: Option<Range<usize>>,
    /// Span of `hardware.faults`.
    pub faults_span: Option<Range<usize>>,
}

impl DaemonConfig {
    /// The loop rate.
    pub fn rate(&self) -> LoopRate {
        if self.control.rate_hz == 1000 {
            LoopRate::Hz1000
        } else {
            LoopRate::Hz2000
        }
    }
}
