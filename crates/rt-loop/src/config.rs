//! The loop's own configuration: plain numbers in SI units, validated once at start-up
//! ([`LoopConfig::validate`]); the daemon maps `user.toml` (`ergo-config`) onto it.

use ergo_can_codec::units;

/// Everything the cycle logic needs to know besides the model.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopConfig {
    /// Control rate, Hz (1000 or 2000).
    pub rate_hz: u32,
    /// Encoder counts per wheel revolution, shared with the drives.
    pub counts_per_wheel_rev: u32,
    /// Host heartbeat / drive-control refresh rate, Hz (protocol default 10).
    pub heartbeat_hz: f64,
    /// Zero-moment calibration window at rest, s.
    pub calibration_s: f64,
    /// Safety limits.
    pub safety: SafetyLimits,
}

/// Safety limits and fault thresholds (`[safety]`).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyLimits {
    /// Emergency stop when a measured or model wheel speed exceeds this, rad/s.
    pub max_wheel_speed_rad_s: f64,
    /// Limit on the commanded wheel acceleration, rad/s².
    pub max_accel_rad_s2: f64,
    /// Safe stop after this long without a valid status frame, s.
    pub status_timeout_s: f64,
    /// SafeStop ramp deceleration (also the drives' quick-stop deceleration), rad/s².
    pub safe_stop_decel_rad_s2: f64,
    /// Drive command watchdog configured into the drives at start-up, ms.
    pub drive_watchdog_ms: u16,
    /// Rejected frames per second (decode/CRC, or alive counter) that latch a fault.
    pub max_frame_errors_per_s: u32,
    /// Missed deadlines per second that latch a fault.
    pub max_missed_deadlines_per_s: u32,
    /// A measured moment magnitude at or beyond this is sensor saturation, N·m.
    pub moment_saturation_nm: f64,
    /// Wheel speed below which a roller counts as at rest (calibration), rad/s.
    pub rest_speed_rad_s: f64,
    /// Largest acceptable zero-moment offset, N·m (beyond: calibration fault).
    pub max_moment_offset_nm: f64,
    /// Consecutive failed sends that latch a TX fault.
    pub max_consecutive_tx_failures: u32,
}

impl Default for SafetyLimits {
    /// The reference rig's values (15 rad/s, 20 ms) and conservative others.
    fn default() -> Self {
        SafetyLimits {
            max_wheel_speed_rad_s: 15.0,
            max_accel_rad_s2: 200.0,
            status_timeout_s: 0.020,
            safe_stop_decel_rad_s2: 30.0,
            drive_watchdog_ms: units::DEFAULT_WATCHDOG_MS,
            max_frame_errors_per_s: 20,
            max_missed_deadlines_per_s: 20,
            moment_saturation_nm: 150.0,
            rest_speed_rad_s: 0.05,
            max_moment_offset_nm: 20.0,
            max_consecutive_tx_failures: 40,
        }
    }
}

impl Default for LoopConfig {
    /// 2 kHz, 2^18 counts per revolution, 10 Hz heartbeat, 0.5 s calibration.
    fn default() -> Self {
        LoopConfig {
            rate_hz: 2000,
            counts_per_wheel_rev: units::DEFAULT_COUNTS_PER_WHEEL_REV,
            heartbeat_hz: 10.0,
            calibration_s: 0.5,
            safety: SafetyLimits::default(),
        }
    }
}

/// A configuration value the loop cannot run with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoopConfigError {
    /// Rate not 1000 or 2000 Hz.
    #[error("loop rate {0} Hz is not supported: use 1000 or 2000")]
    Rate(u32),
    /// A number that must be finite and > 0 is not.
    #[error("{name} = {value}: must be a finite number greater than zero")]
    NotPositive {
        /// Field name.
        name: &'static str,
        /// Value given.
        value: f64,
    },
    /// A value outside the range the protocol or the hardware can express.
    #[error("{name} = {value}: {why}")]
    OutOfRange {
        /// Field name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// What is allowed.
        why: &'static str,
    },
}

fn positive(name: &'static str, value: f64) -> Result<(), LoopConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(LoopConfigError::NotPositive { name, value })
    }
}

impl LoopConfig {
    /// Checks every value; the loop constructor calls it.
    pub fn validate(&self) -> Result<(), LoopConfigError> {
        if self.rate_hz != 1000 && self.rate_hz != 2000 {
            return Err(LoopConfigError::Rate(self.rate_hz));
        }
        if self.counts_per_wheel_rev < 16 {
            return Err(LoopConfigError::OutOfRange {
                name: "counts_per_wheel_rev",
                value: self.counts_per_wheel_rev as f64,
                why: "must be at least 16",
            });
        }
        positive("heartbeat_hz", self.heartbeat_hz)?;
        if self.heartbeat_hz > self.rate_hz as f64 {
            return Err(LoopConfigError::OutOfRange {
                name: "heartbeat_hz",
                value: self.heartbeat_hz,
                why: "must not exceed the loop rate",
            });
        }
        positive("calibration_s", self.calibration_s)?;
        let s = &self.safety;
        positive("max_wheel_speed_rad_s", s.max_wheel_speed_rad_s)?;
        if s.max_wheel_speed_rad_s > units::VELOCITY_MAX_RAD_S {
            return Err(LoopConfigError::OutOfRange {
                name: "max_wheel_speed_rad_s",
                value: s.max_wheel_speed_rad_s,
                why: "must not exceed the protocol's 100 rad/s",
            });
        }
        positive("max_accel_rad_s2", s.max_accel_rad_s2)?;
        positive("status_timeout_s", s.status_timeout_s)?;
        if s.status_timeout_s * (self.rate_hz as f64) < 1.0 {
            return Err(LoopConfigError::OutOfRange {
                name: "status_timeout_s",
                value: s.status_timeout_s,
                why: "must be at least one loop period",
            });
        }
        positive("safe_stop_decel_rad_s2", s.safe_stop_decel_rad_s2)?;
        if units::decel_to_raw(s.safe_stop_decel_rad_s2).is_err() {
            return Err(LoopConfigError::OutOfRange {
                name: "safe_stop_decel_rad_s2",
                value: s.safe_stop_decel_rad_s2,
                why: "must be within 0.01..=655 rad/s² (drive-config field)",
            });
        }
        if !(units::WATCHDOG_MS_MIN..=units::WATCHDOG_MS_MAX).contains(&s.drive_watchdog_ms) {
            return Err(LoopConfigError::OutOfRange {
                name: "drive_watchdog_ms",
                value: s.drive_watchdog_ms as f64,
                why: "must be within 1..=1000 ms",
            });
        }
        if s.max_frame_errors_per_s == 0 {
            return Err(LoopConfigError::OutOfRange {
                name: "max_frame_errors_per_s",
                value: 0.0,
                why: "must be at least 1",
            });
        }
        if s.max_missed_deadlines_per_s == 0 {
            return Err(LoopConfigError::OutOfRange {
                name: "max_missed_deadlines_per_s",
                value: 0.0,
                why: "must be at least 1",
            });
        }
        positive("moment_saturation_nm", s.moment_saturation_nm)?;
        positive("rest_speed_rad_s", s.rest_speed_rad_s)?;
        positive("max_moment_offset_nm", s.max_moment_offset_nm)?;
        if s.max_consecutive_tx_failures == 0 {
            return Err(LoopConfigError::OutOfRange {
                name: "max_consecutive_tx_failures",
                value: 0.0,
                why: "must be at least 1",
            });
        }
        Ok(())
    }

    /// Loop period, ns.
    pub fn period_ns(&self) -> u64 {
        1_000_000_000 / self.rate_hz as u64
    }

    /// Loop period, s.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz as f64
    }

    /// Whole cycles without a valid status frame after which a roller is stale
    /// (rounded up, at least 1).
    pub fn status_timeout_cycles(&self) -> u32 {
        cycles_ceil(self.safety.status_timeout_s, self.rate_hz)
    }

    /// Calibration window in cycles (at least 1).
    pub fn calibration_cycles(&self) -> u32 {
        cycles_ceil(self.calibration_s, self.rate_hz)
    }

    /// Cycles between two heartbeats / drive-control refreshes (at least 1).
    pub fn heartbeat_cycles(&self) -> u32 {
        ((self.rate_hz as f64 / self.heartbeat_hz).round() as u32).max(1)
    }
}

fn cycles_ceil(s: f64, rate_hz: u32) -> u32 {
    // Guard against 0.020 * 2000 = 40.000000000000004 → 41.
    let c = s * rate_hz as f64;
    let r = c.round();
    let n = if (c - r).abs() < 1e-9 { r } else { c.ceil() };
    (n as u32).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_derive_cycles() {
        let c = LoopConfig::default();
        c.validate().unwrap();
        assert_eq!(c.status_timeout_cycles(), 40);
        assert_eq!(c.calibration_cycles(), 1000);
        assert_eq!(c.heartbeat_cycles(), 200);
        assert_eq!(c.period_ns(), 500_000);
    }

    #[test]
    fn bad_values_are_refused() {
        let mut c = LoopConfig {
            rate_hz: 1500,
            ..LoopConfig::default()
        };
        assert_eq!(c.validate(), Err(LoopConfigError::Rate(1500)));
        c.rate_hz = 1000;
        c.safety.max_wheel_speed_rad_s = f64::NAN;
        assert!(matches!(
            c.validate(),
            Err(LoopConfigError::NotPositive {
                name: "max_wheel_speed_rad_s",
                ..
            })
        ));
        c.safety.max_wheel_speed_rad_s = 15.0;
        c.safety.drive_watchdog_ms = 0;
        assert!(c.validate().is_err());
    }
}
