//! The daemon's sections of `user.toml`: `[loop]`, `[can]`, `[safety]`, `[hardware]`,
//! `[telemetry]`. Offline tools ignore them; `ergod` requires all but `[telemetry]`.
//!
//! Safety limits have **no silent defaults**: only the values the project specifies
//! (maximum wheel speed 15 rad/s as on the reference rig, status timeout 20 ms, loop
//! priority 80, telemetry service `ergod/telemetry`) may be omitted; everything else a
//! lab must write down, and `ergod --check-config` prints what was assumed.

use std::fmt;
use std::ops::Range;

use ergo_can_codec::busload::{
    self, BusTiming, FrameFormat, ScheduleEntry, DEFAULT_HEARTBEAT_HZ, MAX_BUS_LOAD,
};
use ergo_can_codec::units;
use ergo_model::ModelKind;
use serde::Deserialize;
use toml::Spanned;

use crate::{ConfigError, ConfigSource, ModelConfig, Stability};

/// Default `[loop] priority` (SCHED_FIFO), as in the issue.
pub const DEFAULT_PRIORITY: u8 = 80;
/// Default `[safety] max_wheel_speed_rad_s` (the reference rig's limit).
pub const DEFAULT_MAX_WHEEL_SPEED_RAD_S: f64 = 15.0;
/// Default `[safety] status_timeout_ms`.
pub const DEFAULT_STATUS_TIMEOUT_MS: u32 = 20;
/// Default `[telemetry] service`.
pub const DEFAULT_TELEMETRY_SERVICE: &str = "ergod/telemetry";
/// Default `[telemetry] control_service`.
pub const DEFAULT_CONTROL_SERVICE: &str = "ergod/control";
/// Longest accepted status timeout: beyond it a person sits on rollers that nobody
/// supervises for too long.
pub const MAX_STATUS_TIMEOUT_MS: u32 = 100;
/// Longest accepted zero-moment calibration window.
pub const MAX_CALIBRATION_MS: u32 = 10_000;

type S<T> = Spanned<T>;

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

/// `[safety]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSafety {
    /// Emergency stop beyond this wheel speed, rad/s (default 15).
    pub max_wheel_speed_rad_s: Option<S<f64>>,
    /// Commanded wheel acceleration limit, rad/s².
    pub max_accel_rad_s2: S<f64>,
    /// Safe stop after this long without a valid status frame, ms (default 20).
    pub status_timeout_ms: Option<S<i64>>,
    /// SafeStop ramp and drive quick-stop deceleration, rad/s².
    pub safe_stop_decel_rad_s2: S<f64>,
    /// Drive command watchdog, ms: a drive that hears no valid command this long stops.
    pub drive_watchdog_ms: S<i64>,
    /// Rejected frames (decode, CRC, alive counter) per second that latch a fault.
    pub max_frame_errors_per_s: S<i64>,
    /// Missed deadlines (overruns) per second that latch a fault.
    pub max_missed_deadlines_per_s: S<i64>,
    /// A measured moment at or beyond this magnitude is sensor saturation (fault), N·m.
    pub moment_saturation_nm: S<f64>,
    /// Wheel speed below which a roller counts as at rest for the zero-moment
    /// calibration, rad/s (default: the loop's, printed by `--check-config`).
    pub rest_speed_rad_s: Option<S<f64>>,
    /// Largest zero-moment offset accepted by the calibration, N·m (default: the
    /// loop's; beyond it someone holds the handrims or a sensor is off).
    pub max_moment_offset_nm: Option<S<f64>>,
    /// Consecutive failed sends that latch a TX fault (default: the loop's).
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

/// Validated `[loop]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopConfig {
    /// Rate.
    pub rate: LoopRate,
    /// SCHED_FIFO priority 1..=99.
    pub priority: u8,
    /// Core to pin to.
    pub core: Option<usize>,
    /// Degrade to a non-RT run with a warning instead of refusing to start.
    pub allow_non_rt: bool,
    /// Zero-moment calibration window, ms (≥ 1 cycle).
    pub calibration_ms: u32,
    /// Which model the loop runs.
    pub model: ModelKind,
}

impl LoopConfig {
    /// Calibration window in cycles (at least one).
    pub fn calibration_cycles(&self) -> u32 {
        (self.calibration_ms as u64 * self.rate.hz() as u64 / 1000).max(1) as u32
    }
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
    /// Heartbeat rate, Hz.
    pub heartbeat_hz: f64,
    /// Encoder counts per wheel revolution.
    pub counts_per_wheel_rev: u32,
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
    /// The protocol's steady-state schedule with this framing.
    pub fn schedule(&self) -> [ScheduleEntry; 6] {
        busload::ergometer_schedule(self.frame_format(), self.heartbeat_hz)
    }
}

/// Validated `[safety]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfig {
    /// rad/s.
    pub max_wheel_speed_rad_s: f64,
    /// rad/s².
    pub max_accel_rad_s2: f64,
    /// ms.
    pub status_timeout_ms: u32,
    /// rad/s².
    pub safe_stop_decel_rad_s2: f64,
    /// ms (1..=1000, the drive's range).
    pub drive_watchdog_ms: u16,
    /// Per second.
    pub max_frame_errors_per_s: u32,
    /// Per second.
    pub max_missed_deadlines_per_s: u32,
    /// N·m.
    pub moment_saturation_nm: f64,
    /// rad/s; `None`: the loop's default (ergod reports it as a default used).
    pub rest_speed_rad_s: Option<f64>,
    /// N·m; `None`: the loop's default.
    pub max_moment_offset_nm: Option<f64>,
    /// Count; `None`: the loop's default.
    pub max_consecutive_tx_failures: Option<u32>,
}

impl SafetyConfig {
    /// Status timeout in whole cycles (rounded up, at least 1).
    pub fn status_timeout_cycles(&self, rate: LoopRate) -> u32 {
        (self.status_timeout_ms as u64 * rate.hz() as u64)
            .div_ceil(1000)
            .max(1) as u32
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
    /// `[loop]`.
    pub loop_: LoopConfig,
    /// `[can]`.
    pub can: CanConfig,
    /// `[safety]`.
    pub safety: SafetyConfig,
    /// `[hardware]`.
    pub hardware: HardwareConfig,
    /// `[telemetry]`.
    pub telemetry: TelemetryConfig,
    /// Worst-case bus load of the schedule (fraction), already checked ≤ 85 %.
    pub bus_load: f64,
    /// Keys that were omitted and took the project's documented default.
    pub defaults_used: Vec<String>,
    /// Span of `hardware.scenario` (for errors about an unknown scenario).
    pub scenario_span: Option<Range<usize>>,
    /// Span of `hardware.faults`.
    pub faults_span: Option<Range<usize>>,
}

struct V<'a> {
    src: &'a ConfigSource,
    defaults: Vec<String>,
}

impl<'a> V<'a> {
    fn err(
        &self,
        key: &str,
        span: Range<usize>,
        value: impl fmt::Display,
        why: &str,
    ) -> ConfigError {
        self.src.invalid(key, span, value, why)
    }

    fn section<'b, T>(&self, s: &'b Option<S<T>>, name: &str) -> Result<&'b T, ConfigError> {
        s.as_ref()
            .map(|s| s.get_ref())
            .ok_or_else(|| ConfigError::Syntax {
                path: self.src.path.clone(),
                line: self.src.text.lines().count().max(1),
                message: format!(
                    "missing section [{name}]: ergod needs it (see docs/configuration.md and \
                 config/demo.toml for a complete file)"
                ),
            })
    }

    fn int_in(
        &self,
        key: &str,
        v: &S<i64>,
        lo: i64,
        hi: i64,
        why: &str,
    ) -> Result<i64, ConfigError> {
        let x = *v.get_ref();
        if x < lo || x > hi {
            return Err(self.err(key, v.span(), x, why));
        }
        Ok(x)
    }

    fn pos_f64(&self, key: &str, v: &S<f64>, hi: f64, why_hi: &str) -> Result<f64, ConfigError> {
        let x = *v.get_ref();
        if !x.is_finite() {
            return Err(self.err(key, v.span(), x, "must be a finite number"));
        }
        if x <= 0.0 {
            return Err(self.err(key, v.span(), x, "must be greater than zero"));
        }
        if x > hi {
            return Err(self.err(key, v.span(), x, why_hi));
        }
        Ok(x)
    }

    fn default_note(&mut self, key: &str, value: impl fmt::Display) {
        self.defaults.push(format!("{key} = {value}"));
    }

    fn name(&self, key: &str, v: &S<String>) -> Result<String, ConfigError> {
        let s = v.get_ref();
        let ok = !s.is_empty()
            && s.len() <= 200
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '/' | '_' | '-' | '.'));
        if !ok {
            return Err(self.err(
                key,
                v.span(),
                format!("{s:?}"),
                "must be 1..=200 characters of A-Z a-z 0-9 / _ - .",
            ));
        }
        Ok(s.clone())
    }
}

impl ConfigSource {
    /// Validates the whole file for the daemon: model sections with the stability
    /// limits enforced, then `[loop]`, `[can]`, `[safety]`, `[hardware]`,
    /// `[telemetry]`, then the worst-case bus load of the frame schedule (refused
    /// above 85 %).
    pub fn daemon(&self) -> Result<DaemonConfig, ConfigError> {
        let model = self.model(Stability::Enforce)?;
        let d = &self.raw;
        let mut v = V {
            src: self,
            defaults: Vec::new(),
        };

        // [loop]
        let l = v.section(&d.loop_, "loop")?;
        let rate =
            match *l.rate_hz.get_ref() {
                1000 => LoopRate::Hz1000,
                2000 => LoopRate::Hz2000,
                x => return Err(v.err(
                    "loop.rate_hz",
                    l.rate_hz.span(),
                    x,
                    "must be 1000 or 2000 (the rates the loop and the bus budget are designed for)",
                )),
            };
        let priority = match &l.priority {
            Some(p) => v.int_in(
                "loop.priority",
                p,
                1,
                99,
                "SCHED_FIFO priority must be 1..=99",
            )? as u8,
            None => {
                v.default_note("loop.priority", DEFAULT_PRIORITY);
                DEFAULT_PRIORITY
            }
        };
        let core = match &l.core {
            Some(c) => {
                Some(v.int_in("loop.core", c, 0, 1023, "CPU number must be 0..=1023")? as usize)
            }
            None => None,
        };
        let allow_non_rt = l
            .allow_non_rt
            .as_ref()
            .map(|b| *b.get_ref())
            .unwrap_or(false);
        let calibration_ms = v.int_in(
            "loop.calibration_ms",
            &l.calibration_ms,
            1,
            MAX_CALIBRATION_MS as i64,
            "zero-moment calibration window must be 1..=10000 ms",
        )? as u32;
        let model_kind = match &l.model {
            None => ModelKind::Wsc,
            Some(m) => match m.get_ref().as_str() {
                "wsc" => ModelKind::Wsc,
                "ire" => ModelKind::Ire,
                other => {
                    return Err(v.err(
                        "loop.model",
                        m.span(),
                        format!("{other:?}"),
                        "must be \"wsc\" (curvilinear paths, the default) or \"ire\" (independent rollers)",
                    ))
                }
            },
        };
        let loop_ = LoopConfig {
            rate,
            priority,
            core,
            allow_non_rt,
            calibration_ms,
            model: model_kind,
        };

        // [hardware] (before [can]: the interface is required only for socketcan)
        let h = v.section(&d.hardware, "hardware")?;
        let sim_only = |v: &V, key: &str, span: Range<usize>, val: &dyn fmt::Display| {
            v.err(
                key,
                span,
                val,
                "only meaningful with hardware.kind = \"sim\"; remove it",
            )
        };
        let (hardware, scenario_span, faults_span) = match h.kind.get_ref().as_str() {
            "sim" => {
                let sc = h.scenario.as_ref().ok_or_else(|| {
                    v.err(
                        "hardware.scenario",
                        h.kind.span(),
                        "(missing)",
                        "the simulator needs a scripted-user scenario, e.g. scenario = \"push\"",
                    )
                })?;
                let scenario = v.name("hardware.scenario", sc)?;
                (
                    HardwareConfig::Sim {
                        scenario,
                        autostart: h.autostart.as_ref().map(|b| *b.get_ref()).unwrap_or(false),
                        faults: h
                            .faults
                            .as_ref()
                            .map(|f| f.get_ref().clone())
                            .unwrap_or_default(),
                    },
                    Some(sc.span()),
                    h.faults.as_ref().map(|f| f.span()),
                )
            }
            "socketcan" => {
                if let Some(s) = &h.scenario {
                    return Err(sim_only(&v, "hardware.scenario", s.span(), s.get_ref()));
                }
                if let Some(s) = &h.autostart {
                    return Err(sim_only(&v, "hardware.autostart", s.span(), s.get_ref()));
                }
                if let Some(s) = &h.faults {
                    return Err(sim_only(&v, "hardware.faults", s.span(), s.get_ref()));
                }
                (HardwareConfig::SocketCan, None, None)
            }
            other => {
                return Err(v.err(
                    "hardware.kind",
                    h.kind.span(),
                    format!("{other:?}"),
                    "must be \"sim\" (built-in roller simulator) or \"socketcan\"",
                ))
            }
        };

        // [can]
        let c = v.section(&d.can, "can")?;
        let interface = match &c.interface {
            Some(i) => {
                let s = i.get_ref();
                // IFNAMSIZ is 16 including the NUL.
                if s.is_empty() || s.len() > 15 || s.contains(['/', ' ', '\0']) {
                    return Err(v.err(
                        "can.interface",
                        i.span(),
                        format!("{s:?}"),
                        "must be a network interface name of 1..=15 characters, e.g. \"can0\"",
                    ));
                }
                Some(s.clone())
            }
            None if hardware == HardwareConfig::SocketCan => {
                return Err(v.err(
                    "can.interface",
                    c.mode.span(),
                    "(missing)",
                    "required with hardware.kind = \"socketcan\", e.g. interface = \"can0\"",
                ))
            }
            None => None,
        };
        let mode = match c.mode.get_ref().as_str() {
            "classic" => CanMode::Classic,
            "fd" => CanMode::Fd,
            other => {
                return Err(v.err(
                    "can.mode",
                    c.mode.span(),
                    format!("{other:?}"),
                    "must be \"classic\" or \"fd\"",
                ))
            }
        };
        let bitrate = v.int_in(
            "can.bitrate",
            &c.bitrate,
            10_000,
            1_000_000,
            "nominal bit rate must be 10000..=1000000 bit/s",
        )? as u32;
        let data_bitrate = match (mode, &c.data_bitrate) {
            (CanMode::Fd, Some(b)) => {
                let x = v.int_in(
                    "can.data_bitrate",
                    b,
                    bitrate as i64,
                    12_000_000,
                    "CAN FD data bit rate must be at least can.bitrate and at most 12000000 bit/s",
                )?;
                x as u32
            }
            (CanMode::Fd, None) => {
                return Err(v.err(
                    "can.data_bitrate",
                    c.mode.span(),
                    "(missing)",
                    "required with mode = \"fd\", e.g. data_bitrate = 5000000",
                ))
            }
            (CanMode::Classic, Some(b)) => {
                return Err(v.err(
                    "can.data_bitrate",
                    b.span(),
                    b.get_ref(),
                    "only meaningful with mode = \"fd\"; remove it",
                ))
            }
            (CanMode::Classic, None) => bitrate,
        };
        let heartbeat_hz = match &c.heartbeat_hz {
            Some(hb) => v.pos_f64(
                "can.heartbeat_hz",
                hb,
                100.0,
                "heartbeat rate must be at most 100 Hz",
            )?,
            None => {
                v.default_note("can.heartbeat_hz", DEFAULT_HEARTBEAT_HZ);
                DEFAULT_HEARTBEAT_HZ
            }
        };
        let counts_per_wheel_rev = match &c.counts_per_wheel_rev {
            Some(n) => v.int_in(
                "can.counts_per_wheel_rev",
                n,
                64,
                u32::MAX as i64,
                "encoder resolution must be 64..=4294967295 counts per wheel revolution",
            )? as u32,
            None => {
                v.default_note(
                    "can.counts_per_wheel_rev",
                    units::DEFAULT_COUNTS_PER_WHEEL_REV,
                );
                units::DEFAULT_COUNTS_PER_WHEEL_REV
            }
        };
        let can = CanConfig {
            interface,
            mode,
            bitrate,
            data_bitrate,
            heartbeat_hz,
            counts_per_wheel_rev,
        };

        // [safety]
        let s = v.section(&d.safety, "safety")?;
        let max_wheel_speed_rad_s = match &s.max_wheel_speed_rad_s {
            Some(x) => v.pos_f64(
                "safety.max_wheel_speed_rad_s",
                x,
                units::VELOCITY_MAX_RAD_S,
                "above the protocol's 100 rad/s velocity range",
            )?,
            None => {
                v.default_note(
                    "safety.max_wheel_speed_rad_s",
                    DEFAULT_MAX_WHEEL_SPEED_RAD_S,
                );
                DEFAULT_MAX_WHEEL_SPEED_RAD_S
            }
        };
        let max_accel_rad_s2 = v.pos_f64(
            "safety.max_accel_rad_s2",
            &s.max_accel_rad_s2,
            1000.0,
            "above 1000 rad/s² no wheelchair user can follow; check the unit (rad/s², wheel)",
        )?;
        let period_ms = 1000.0 / rate.hz() as f64;
        let status_timeout_ms = match &s.status_timeout_ms {
            Some(t) => v.int_in(
                "safety.status_timeout_ms",
                t,
                (2.0 * period_ms).ceil() as i64,
                MAX_STATUS_TIMEOUT_MS as i64,
                "must cover at least two cycles and at most 100 ms",
            )? as u32,
            None => {
                v.default_note("safety.status_timeout_ms", DEFAULT_STATUS_TIMEOUT_MS);
                DEFAULT_STATUS_TIMEOUT_MS
            }
        };
        let safe_stop_decel_rad_s2 = v.pos_f64(
            "safety.safe_stop_decel_rad_s2",
            &s.safe_stop_decel_rad_s2,
            655.35,
            "above the drives' 655.35 rad/s² quick-stop range",
        )?;
        if units::decel_to_raw(safe_stop_decel_rad_s2).is_err() {
            return Err(v.err(
                "safety.safe_stop_decel_rad_s2",
                s.safe_stop_decel_rad_s2.span(),
                safe_stop_decel_rad_s2,
                "below the drives' 0.01 rad/s² resolution",
            ));
        }
        let drive_watchdog_ms = v.int_in(
            "safety.drive_watchdog_ms",
            &s.drive_watchdog_ms,
            (3.0 * period_ms).ceil() as i64,
            units::WATCHDOG_MS_MAX as i64,
            "must cover at least three cycles (so one late frame does not trip it) and at \
             most the drives' 1000 ms",
        )? as u16;
        let max_frame_errors_per_s = v.int_in(
            "safety.max_frame_errors_per_s",
            &s.max_frame_errors_per_s,
            1,
            rate.hz() as i64,
            "must be 1..=rate_hz (rejected frames per second that latch a fault)",
        )? as u32;
        let max_missed_deadlines_per_s = v.int_in(
            "safety.max_missed_deadlines_per_s",
            &s.max_missed_deadlines_per_s,
            1,
            rate.hz() as i64,
            "must be 1..=rate_hz (overruns per second that latch a fault)",
        )? as u32;
        let moment_saturation_nm = v.pos_f64(
            "safety.moment_saturation_nm",
            &s.moment_saturation_nm,
            units::MOMENT_MAX_NM,
            "above the protocol's 327.67 N·m moment range: saturation could not be seen",
        )?;
        let rest_speed_rad_s = match &s.rest_speed_rad_s {
            Some(x) => Some(v.pos_f64(
                "safety.rest_speed_rad_s",
                x,
                max_wheel_speed_rad_s,
                "must be below safety.max_wheel_speed_rad_s",
            )?),
            None => None,
        };
        let max_moment_offset_nm = match &s.max_moment_offset_nm {
            Some(x) => Some(v.pos_f64(
                "safety.max_moment_offset_nm",
                x,
                moment_saturation_nm,
                "must be below safety.moment_saturation_nm",
            )?),
            None => None,
        };
        let max_consecutive_tx_failures = match &s.max_consecutive_tx_failures {
            Some(x) => Some(v.int_in(
                "safety.max_consecutive_tx_failures",
                x,
                1,
                rate.hz() as i64,
                "must be 1..=rate_hz (at most one second of failed sends)",
            )? as u32),
            None => None,
        };
        let safety = SafetyConfig {
            rest_speed_rad_s,
            max_moment_offset_nm,
            max_consecutive_tx_failures,
            max_wheel_speed_rad_s,
            max_accel_rad_s2,
            status_timeout_ms,
            safe_stop_decel_rad_s2,
            drive_watchdog_ms,
            max_frame_errors_per_s,
            max_missed_deadlines_per_s,
            moment_saturation_nm,
        };

        // [telemetry]
        let telemetry = match &d.telemetry {
            Some(t) => {
                let t = t.get_ref();
                let service = match &t.service {
                    Some(n) => v.name("telemetry.service", n)?,
                    None => DEFAULT_TELEMETRY_SERVICE.to_string(),
                };
                let control_service = match &t.control_service {
                    Some(n) => v.name("telemetry.control_service", n)?,
                    None => DEFAULT_CONTROL_SERVICE.to_string(),
                };
                if service == control_service {
                    let span = t.control_service.as_ref().map(|c| c.span()).unwrap_or(0..0);
                    return Err(v.err(
                        "telemetry.control_service",
                        span,
                        format!("{control_service:?}"),
                        "must differ from telemetry.service",
                    ));
                }
                TelemetryConfig {
                    enabled: t.enabled.as_ref().map(|b| *b.get_ref()).unwrap_or(true),
                    service,
                    control_service,
                }
            }
            None => TelemetryConfig {
                enabled: true,
                service: DEFAULT_TELEMETRY_SERVICE.to_string(),
                control_service: DEFAULT_CONTROL_SERVICE.to_string(),
            },
        };

        // Bus budget of the configured schedule.
        let bus_load = busload::check_bus_load(
            &can.schedule(),
            rate.hz() as f64,
            &can.timing(),
            MAX_BUS_LOAD,
        )
        .map_err(|e| {
            v.err(
                "loop.rate_hz",
                l.rate_hz.span(),
                rate.hz(),
                &format!(
                    "with can.mode = \"{}\" at {} bit/s{}: {e}; lower the rate, raise the bit \
                     rate or use CAN FD",
                    c.mode.get_ref(),
                    can.bitrate,
                    if can.mode == CanMode::Fd {
                        format!(" / {} bit/s data", can.data_bitrate)
                    } else {
                        String::new()
                    }
                ),
            )
        })?;

        Ok(DaemonConfig {
            model,
            loop_,
            can,
            safety,
            hardware,
            telemetry,
            bus_load,
            defaults_used: v.defaults,
            scenario_span,
            faults_span,
        })
    }
}

/// Loads a file and validates it for the daemon.
pub fn load_daemon_config(path: impl AsRef<std::path::Path>) -> Result<DaemonConfig, ConfigError> {
    ConfigSource::load(path)?.daemon()
}

impl DaemonConfig {
    /// Multi-line human summary (what `ergod --check-config` prints).
    pub fn summary(&self) -> String {
        let g = &self.model.geometry;
        let dy = &self.model.dynamics;
        let mut s = String::new();
        use fmt::Write;
        let _ = writeln!(
            s,
            "chair: rear_wheel_radius {} m, rear_track {} m, caster_track {} m, caster_base {} m, caster_trail {} m",
            g.rear_wheel_radius(),
            g.rear_track(),
            g.caster_track(),
            g.caster_base(),
            g.caster_trail()
        );
        let _ = writeln!(
            s,
            "dynamics: mass {} kg, yaw_inertia {} kg·m², rolling_resistance {} N",
            dy.mass(),
            dy.yaw_inertia(),
            dy.rolling_resistance()
        );
        let l = &self.loop_;
        let _ = writeln!(
            s,
            "loop: {} model at {} Hz, SCHED_FIFO {}, core {}, non-RT run {}, calibration {} ms ({} cycles)",
            match l.model {
                ModelKind::Wsc => "WSC",
                ModelKind::Ire => "IRE",
            },
            l.rate.hz(),
            l.priority,
            l.core
                .map(|c| c.to_string())
                .unwrap_or_else(|| "not pinned".into()),
            if l.allow_non_rt { "allowed" } else { "refused" },
            l.calibration_ms,
            l.calibration_cycles()
        );
        let c = &self.can;
        let _ = writeln!(
            s,
            "can: {} {} at {} bit/s{}, heartbeat {} Hz, {} counts/rev; worst-case bus load {:.1} % (limit {:.0} %)",
            c.interface.as_deref().unwrap_or("(in-process)"),
            match c.mode {
                CanMode::Classic => "classic",
                CanMode::Fd => "fd",
            },
            c.bitrate,
            if c.mode == CanMode::Fd { format!(" / {} data", c.data_bitrate) } else { String::new() },
            c.heartbeat_hz,
            c.counts_per_wheel_rev,
            self.bus_load * 100.0,
            MAX_BUS_LOAD * 100.0
        );
        let sf = &self.safety;
        let _ = writeln!(
            s,
            "safety: max speed {} rad/s, max accel {} rad/s², status timeout {} ms ({} cycles), safe-stop decel {} rad/s², drive watchdog {} ms, max {} frame errors/s, max {} missed deadlines/s, moment saturation {} N·m",
            sf.max_wheel_speed_rad_s,
            sf.max_accel_rad_s2,
            sf.status_timeout_ms,
            sf.status_timeout_cycles(l.rate),
            sf.safe_stop_decel_rad_s2,
            sf.drive_watchdog_ms,
            sf.max_frame_errors_per_s,
            sf.max_missed_deadlines_per_s,
            sf.moment_saturation_nm
        );
        let _ = match &self.hardware {
            HardwareConfig::Sim {
                scenario,
                autostart,
                faults,
            } => writeln!(
                s,
                "hardware: built-in simulator, scenario {scenario:?}{}{}",
                if *autostart { ", autostart" } else { "" },
                if faults.is_empty() {
                    String::new()
                } else {
                    format!(", injected faults {faults:?}")
                }
            ),
            HardwareConfig::SocketCan => writeln!(s, "hardware: socketcan"),
        };
        let t = &self.telemetry;
        let _ = writeln!(
            s,
            "telemetry: {} on {:?}, control on {:?}",
            if t.enabled { "enabled" } else { "disabled" },
            t.service,
            t.control_service
        );
        for w in &self.model.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        if !self.defaults_used.is_empty() {
            let _ = writeln!(s, "defaults used: {}", self.defaults_used.join(", "));
        }
        s
    }
}
