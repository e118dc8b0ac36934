//! Scales, limits and SI ↔ raw conversions. Angular quantities are wheel-equivalent:
//! rad and rad/s of the rear wheel standing on the roller (the drive converts with its
//! own roller radius), so the host never needs roller radii.

use crate::{EncodeError, Field};

/// Velocity resolution: rad/s (wheel) per LSB of the signed 24-bit command field.
pub const VELOCITY_RAD_S_PER_LSB: f64 = 1e-4;
/// Largest commanded wheel speed magnitude accepted by the protocol, rad/s.
pub const VELOCITY_MAX_RAD_S: f64 = 100.0;
/// Largest raw velocity magnitude (= 100 rad/s / 1e-4).
pub const VELOCITY_RAW_MAX: i32 = 1_000_000;
/// Moment resolution: N·m per LSB of the signed 16-bit status field.
pub const MOMENT_NM_PER_LSB: f64 = 0.01;
/// Largest representable moment magnitude, N·m (i16::MAX · 0.01).
pub const MOMENT_MAX_NM: f64 = 327.67;
/// Quick-stop deceleration resolution, rad/s² (wheel) per LSB (u16).
pub const DECEL_RAD_S2_PER_LSB: f64 = 0.01;
/// Velocity-limit resolution, rad/s (wheel) per LSB (u16).
pub const VELOCITY_LIMIT_RAD_S_PER_LSB: f64 = 0.01;
/// Largest raw velocity limit (100 rad/s).
pub const VELOCITY_LIMIT_RAW_MAX: u16 = 10_000;
/// Watchdog timeout range, ms.
pub const WATCHDOG_MS_MIN: u16 = 1;
/// Watchdog timeout range, ms.
pub const WATCHDOG_MS_MAX: u16 = 1000;
/// Default drive watchdog timeout, ms.
pub const DEFAULT_WATCHDOG_MS: u16 = 50;
/// Default wheel-equivalent encoder resolution, counts per wheel revolution (2^18).
/// The real value is a configuration item shared by host and drive.
pub const DEFAULT_COUNTS_PER_WHEEL_REV: u32 = 1 << 18;

/// Rounds half away from zero without `std`/libm. Caller guarantees |x| < 2^62.
fn round(x: f64) -> i64 {
    let t = x as i64;
    let frac = x - t as f64;
    if frac >= 0.5 {
        t + 1
    } else if frac <= -0.5 {
        t - 1
    } else {
        t
    }
}

/// Wheel velocity (rad/s) → raw command value. Rejects non-finite values and
/// |v| > [`VELOCITY_MAX_RAD_S`].
pub fn velocity_to_raw(rad_s: f64) -> Result<i32, EncodeError> {
    if !rad_s.is_finite() || rad_s.abs() > VELOCITY_MAX_RAD_S {
        return Err(EncodeError::OutOfRange(Field::Velocity));
    }
    Ok(round(rad_s / VELOCITY_RAD_S_PER_LSB) as i32)
}

/// Raw command value → wheel velocity, rad/s.
pub fn velocity_from_raw(raw: i32) -> f64 {
    raw as f64 * VELOCITY_RAD_S_PER_LSB
}

/// Moment (N·m) → raw status value. Rejects non-finite values and |m| > 327.67 N·m
/// (use [`moment_to_raw_saturating`] on the sensor side).
pub fn moment_to_raw(nm: f64) -> Result<i16, EncodeError> {
    if !nm.is_finite() || nm.abs() > MOMENT_MAX_NM + 0.5 * MOMENT_NM_PER_LSB {
        return Err(EncodeError::OutOfRange(Field::Moment));
    }
    Ok(round(nm / MOMENT_NM_PER_LSB).clamp(i16::MIN as i64 + 1, i16::MAX as i64) as i16)
}

/// Moment (N·m) → raw, saturating at ±327.67 N·m (a saturating sensor); NaN → 0.
pub fn moment_to_raw_saturating(nm: f64) -> i16 {
    if nm.is_nan() {
        return 0;
    }
    let c = nm.clamp(-MOMENT_MAX_NM, MOMENT_MAX_NM);
    round(c / MOMENT_NM_PER_LSB) as i16
}

/// Raw status value → moment, N·m.
pub fn moment_from_raw(raw: i16) -> f64 {
    raw as f64 * MOMENT_NM_PER_LSB
}

/// Deceleration (rad/s²) → raw config value (0 is invalid).
pub fn decel_to_raw(rad_s2: f64) -> Result<u16, EncodeError> {
    let raw_f = rad_s2 / DECEL_RAD_S2_PER_LSB;
    if !raw_f.is_finite() || raw_f < 0.5 || raw_f > u16::MAX as f64 {
        return Err(EncodeError::OutOfRange(Field::QuickStopDecel));
    }
    Ok(round(raw_f) as u16)
}

/// Raw config value → deceleration, rad/s².
pub fn decel_from_raw(raw: u16) -> f64 {
    raw as f64 * DECEL_RAD_S2_PER_LSB
}

/// Velocity limit (rad/s) → raw config value (valid 0.01..=100 rad/s).
pub fn velocity_limit_to_raw(rad_s: f64) -> Result<u16, EncodeError> {
    let raw_f = rad_s / VELOCITY_LIMIT_RAD_S_PER_LSB;
    if !raw_f.is_finite() || raw_f < 0.5 || raw_f > VELOCITY_LIMIT_RAW_MAX as f64 {
        return Err(EncodeError::OutOfRange(Field::VelocityLimit));
    }
    Ok(round(raw_f) as u16)
}

/// Raw config value → velocity limit, rad/s.
pub fn velocity_limit_from_raw(raw: u16) -> f64 {
    raw as f64 * VELOCITY_LIMIT_RAD_S_PER_LSB
}

/// Signed count difference `new - old` of the wrapping 32-bit encoder counter.
/// Correct as long as the wheel turned less than 2^31 counts between the two samples.
pub fn count_delta(new: i32, old: i32) -> i32 {
    new.wrapping_sub(old)
}

/// Encoder counts → wheel angle, rad.
pub fn counts_to_rad(counts: i64, counts_per_wheel_rev: u32) -> f64 {
    if counts_per_wheel_rev == 0 {
        return 0.0;
    }
    counts as f64 * (core::f64::consts::TAU / counts_per_wheel_rev as f64)
}

/// Wheel angle (rad) → encoder counts, wrapped into the i32 counter (what a drive
/// reports). Non-finite angles map to 0.
pub fn rad_to_counts_wrapping(rad: f64, counts_per_wheel_rev: u32) -> i32 {
    if !rad.is_finite() || counts_per_wheel_rev == 0 {
        return 0;
    }
    let counts = rad * (counts_per_wheel_rev as f64 / core::f64::consts::TAU);
    // Reduce modulo 2^32 in f64 first so huge angles cannot saturate the cast.
    let m = 4_294_967_296.0;
    let r = counts - m * ((counts / m) as i64 as f64);
    round(r) as i32
}
