//! The daemon's sections as written in the file: serde types with spans, unknown keys
//! refused.

use serde::Deserialize;

use super::S;

/// `[loop]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLoop {
    /// Control rate, Hz: 1000 or 2000.
    pub rate_hz: S<i64>,
    /// SCHED_FIFO priority 1..=99 (default 80).
    pub priority: Option<S<i64>>,
    /// CPU the loop thread is pinned to (none: not pinned).
    pub core: Option<S<i64>>,
    /// Run with a loud warning when mlockall / SCHED_FIFO / pinning fail.
    pub allow_non_rt: Option<S<bool>>,
    /// Zero-moment calibration window at rest, ms (Ready captures moment offsets).
    pub calibration_ms: S<i64>,
    /// `"wsc"` (default: straight and curvilinear paths) or `"ire"`.
    pub model: Option<S<String>>,
}

/// `[can]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCan {
    /// SocketCAN interface (required with `hardware.kind = "socketcan"`).
    pub interface: Option<S<String>>,
    /// `"classic"` or `"fd"`.
    pub mode: S<String>,
    /// Nominal bit rate, bit/s.
    pub bitrate: S<i64>,
    /// CAN FD data-phase bit rate, bit/s (FD only, required there).
    pub data_bitrate: Option<S<i64>>,
    /// Heartbeat rate of host and drives, Hz (default: the protocol's 10 Hz).
    pub heartbeat_hz: Option<S<f64>>,
    /// Encoder counts per wheel revolution, shared with the drives (default 2^18).
    pub counts_per_wheel_rev: Option<S<i64>>,
}

/// `[safety]` as written. Every limit and its rule: `ergo_rt_loop::SafetyLimits`
/// (docs/safety.md); keys marked "default" may be omitted and take the loop's default,
/// which `--check-config` lists; the others a lab must write down.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSafety {
    /// Emergency stop beyond this wheel speed, rad/s (default 15, the reference rig).
    pub max_wheel_speed_rad_s: Option<S<f64>>,
    /// Commanded wheel acceleration limit, rad/s².
    pub max_accel_rad_s2: S<f64>,
    /// Safe stop after this long without a valid status frame, ms (default 20).
    pub status_timeout_ms: Option<S<i64>>,
    /// The loop's own safe-stop ramp, rad/s² (at most 2 s from the maximum speed).
    pub safe_stop_decel_rad_s2: S<f64>,
    /// The drives' quick stop (emergency), rad/s²: at least the safe-stop value.
    pub quick_stop_decel_rad_s2: S<f64>,
    /// Drive command watchdog, ms (at most 100): a drive that hears no valid command
    /// this long stops by itself.
    pub drive_watchdog_ms: S<i64>,
    /// Rejected frames (decode, CRC, alive counter) per second that latch a fault.
    pub max_frame_errors_per_s: S<i64>,
    /// Missed deadlines (overruns) per second that latch a fault.
    pub max_missed_deadlines_per_s: S<i64>,
    /// A measured moment at or beyond this magnitude is sensor saturation (fault), N·m.
    pub moment_saturation_nm: S<f64>,
    /// The moment sensors' range (where they rail), N·m.
    pub moment_sensor_range_nm: S<f64>,
    /// Each sensor's zero offset [right, left] measured with nobody on the rig, N·m.
    pub moment_zero_reference_nm: S<[f64; 2]>,
    /// Half-width of the accepted band around that reference, N·m.
    pub moment_zero_band_nm: S<f64>,
    /// Wheel speed below which a roller counts as at rest, rad/s (default).
    pub rest_speed_rad_s: Option<S<f64>>,
    /// Largest zero-moment offset before it is a sensor fault, N·m (default).
    pub max_moment_offset_nm: Option<S<f64>>,
    /// Largest spread of the moment over a calibration window, N·m (default).
    pub calibration_max_spread_nm: Option<S<f64>>,
    /// Give up calibrating after this long, ms (default).
    pub calibration_timeout_ms: Option<S<i64>>,
    /// Following-error window, rad/s (default).
    pub following_error_window_rad_s: Option<S<f64>>,
    /// Following-error time, ms (default).
    pub following_error_ms: Option<S<i64>>,
    /// A moment that does not change for this long while Running is stuck, ms (default).
    pub stuck_moment_ms: Option<S<i64>>,
    /// Spread at or below which a moment counts as unchanged, N·m (default).
    pub moment_noise_floor_nm: Option<S<f64>>,
    /// Safe stop when the daemon's supervisor thread stops for this long, ms (default).
    pub supervisor_timeout_ms: Option<S<i64>>,
    /// Consecutive failed sends that latch a TX fault (default).
    pub max_consecutive_tx_failures: Option<S<i64>>,
}

/// `[hardware]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawHardware {
    /// `"sim"` (built-in roller simulator) or `"socketcan"`.
    pub kind: S<String>,
    /// Scripted-user scenario of the simulator (sim only, required there).
    pub scenario: Option<S<String>>,
    /// Start the loop (Ready → Running) without waiting for `ergo ctl start`
    /// (sim only; default false).
    pub autostart: Option<S<bool>>,
    /// Fault-injection script of the simulator (sim only; `ergo-sim-hw` syntax,
    /// e.g. `"at=5s drop-status=100ms"`; times are simulated time since start).
    pub faults: Option<S<String>>,
}

/// `[telemetry]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTelemetry {
    /// Publish one sample per cycle (default true).
    pub enabled: Option<S<bool>>,
    /// iceoryx2 telemetry service name (default `ergod/telemetry`).
    pub service: Option<S<String>>,
    /// iceoryx2 control (request-response) service name (default `ergod/control`).
    pub control_service: Option<S<String>>,
}
