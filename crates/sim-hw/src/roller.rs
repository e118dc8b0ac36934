//! One side of the ergometer: wheel + roller inertia (wheel-equivalent), bearing
//! friction, the drive's PI velocity loop with a torque limit, the encoder and the
//! moment sensor. Pure physics in simulated time; no CAN here.

use crate::rng::SplitMix64;
use core::f64::consts::TAU;

/// Physical and drive parameters of one roller, all wheel-equivalent (rad, rad/s,
/// N·m at the rear wheel), so the numbers compare directly with the chair model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollerParams {
    /// Wheel + roller + motor inertia seen at the wheel, kg·m².
    pub inertia_kg_m2: f64,
    /// Bearing Coulomb friction, N·m (also the breakaway moment at standstill).
    pub coulomb_friction_nm: f64,
    /// Bearing viscous friction, N·m per rad/s.
    pub viscous_friction_nm_s: f64,
    /// Drive torque (current) limit, N·m.
    pub torque_limit_nm: f64,
    /// Closed-loop −3 dB bandwidth of the velocity loop, Hz (sets the PI gains).
    pub velocity_bandwidth_hz: f64,
    /// Encoder counts per wheel revolution.
    pub counts_per_rev: u32,
    /// Encoder count at power-up (lets tests start near the i32 wrap).
    pub initial_count: i32,
    /// Moment sensor white noise, N·m (standard deviation per sample).
    pub moment_noise_nm: f64,
    /// Moment sensor offset at power-up, N·m.
    pub moment_offset_nm: f64,
    /// Moment sensor offset drift, N·m per second.
    pub moment_drift_nm_per_s: f64,
    /// Moment sensor gain error (1.0 = exact).
    pub moment_gain: f64,
    /// Moment sensor range: readings saturate at ±this, N·m.
    pub moment_range_nm: f64,
    /// Noise seed of this side's sensor.
    pub seed: u64,
}

impl Default for RollerParams {
    fn default() -> Self {
        RollerParams {
            inertia_kg_m2: 0.35,
            coulomb_friction_nm: 0.25,
            viscous_friction_nm_s: 0.02,
            torque_limit_nm: 100.0,
            velocity_bandwidth_hz: 100.0,
            counts_per_rev: ergo_can_codec::units::DEFAULT_COUNTS_PER_WHEEL_REV,
            initial_count: 0,
            moment_noise_nm: 0.05,
            moment_offset_nm: 0.2,
            moment_drift_nm_per_s: 0.0005,
            moment_gain: 1.0,
            moment_range_nm: 150.0,
            seed: 1,
        }
    }
}

/// Why a [`RollerParams`] is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RollerParamError {
    /// A value that must be finite and > 0 is not.
    #[error("roller parameter `{0}` must be a finite number greater than zero")]
    NotPositive(&'static str),
    /// A value that must be finite and >= 0 is not.
    #[error("roller parameter `{0}` must be a finite number, zero or greater")]
    Negative(&'static str),
}

impl RollerParams {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), RollerParamError> {
        let pos = [
            ("inertia_kg_m2", self.inertia_kg_m2),
            ("torque_limit_nm", self.torque_limit_nm),
            ("velocity_bandwidth_hz", self.velocity_bandwidth_hz),
            ("moment_gain", self.moment_gain),
            ("moment_range_nm", self.moment_range_nm),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(RollerParamError::NotPositive(name));
            }
        }
        if self.counts_per_rev == 0 {
            return Err(RollerParamError::NotPositive("counts_per_rev"));
        }
        let nonneg = [
            ("coulomb_friction_nm", self.coulomb_friction_nm),
            ("viscous_friction_nm_s", self.viscous_friction_nm_s),
            ("moment_noise_nm", self.moment_noise_nm),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(RollerParamError::Negative(name));
            }
        }
        if !self.moment_offset_nm.is_finite() || !self.moment_drift_nm_per_s.is_finite() {
            return Err(RollerParamError::Negative(
                "moment_offset_nm/moment_drift_nm_per_s",
            ));
        }
        Ok(())
    }

    /// PI gains `(kp N·m per rad/s, ki N·m per rad)` for the configured bandwidth.
    ///
    /// The loop is PI on a pure inertia: closed loop `(2ζωn s + ωn²)/(s² + 2ζωn s + ωn²)`
    /// with ζ = 1 (no oscillation), whose −3 dB frequency is `(3 + √10)^½ · ωn ≈ 2.482 ωn`.
    /// So `ωn = 2π·bandwidth / 2.482`, `kp = 2 J ωn`, `ki = J ωn²`.
    pub fn pi_gains(&self) -> (f64, f64) {
        let wn = TAU * self.velocity_bandwidth_hz / (3.0 + 10f64.sqrt()).sqrt();
        (2.0 * self.inertia_kg_m2 * wn, self.inertia_kg_m2 * wn * wn)
    }
}

/// What the drive's power stage does this substep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotorMode {
    /// Power stage off: no motor torque, the roller coasts.
    Off,
    /// Velocity loop following this setpoint (rad/s).
    Velocity(f64),
    /// Motor torque frozen at its last value (a hung drive firmware).
    Hold,
}

/// State of one roller.
#[derive(Debug, Clone, Copy)]
pub struct Roller {
    p: RollerParams,
    kp: f64,
    ki: f64,
    speed_rad_s: f64,
    angle_rad: f64,
    integral_nm: f64,
    motor_torque_nm: f64,
    user_moment_nm: f64,
    moment_offset_now_nm: f64,
    rng: SplitMix64,
    /// Counts already accumulated from whole revolutions (exact integer part).
    encoder_stuck_at: Option<i32>,
    saturated_peak: u32,
}

impl Roller {
    /// A roller at rest. `params` must be valid ([`RollerParams::validate`]).
    pub fn new(params: RollerParams) -> Self {
        let (kp, ki) = params.pi_gains();
        Roller {
            p: params,
            kp,
            ki,
            speed_rad_s: 0.0,
            angle_rad: 0.0,
            integral_nm: 0.0,
            motor_torque_nm: 0.0,
            user_moment_nm: 0.0,
            moment_offset_now_nm: params.moment_offset_nm,
            rng: SplitMix64::new(params.seed),
            encoder_stuck_at: None,
            saturated_peak: 0,
        }
    }

    /// Parameters.
    pub fn params(&self) -> &RollerParams {
        &self.p
    }

    /// Advances the physics by `dt_s` with the user's moment on the wheel held constant.
    /// Semi-implicit Euler; the caller steps at the internal rate (10-20 kHz) so this is
    /// far more accurate than the velocity loop needs.
    pub fn step(&mut self, dt_s: f64, user_moment_nm: f64, mode: MotorMode) {
        let user = if user_moment_nm.is_finite() {
            user_moment_nm
        } else {
            0.0
        };
        self.user_moment_nm = user;
        let j = self.p.inertia_kg_m2;
        let lim = self.p.torque_limit_nm;
        match mode {
            MotorMode::Off => {
                self.motor_torque_nm = 0.0;
                self.integral_nm = 0.0;
            }
            MotorMode::Hold => {}
            MotorMode::Velocity(setpoint) => {
                let e = setpoint - self.speed_rad_s;
                let unsat = self.kp * e + self.integral_nm + self.ki * e * dt_s;
                // Conditional integration (anti-windup): the integrator only moves when
                // the output is not saturated, or when the error pulls it back.
                if unsat.abs() <= lim || unsat.signum() != e.signum() {
                    self.integral_nm += self.ki * e * dt_s;
                }
                self.integral_nm = self.integral_nm.clamp(-lim, lim);
                self.motor_torque_nm = (self.kp * e + self.integral_nm).clamp(-lim, lim);
            }
        }
        let drive = user + self.motor_torque_nm;
        let w = self.speed_rad_s;
        let coul = self.p.coulomb_friction_nm;
        let visc = self.p.viscous_friction_nm_s;
        let mut w_new = if w != 0.0 {
            let fr = coul * w.signum() + visc * w;
            let wn = w + dt_s * (drive - fr) / j;
            // Crossing zero within a step: if the applied moments alone cannot break
            // the bearing friction, the roller stops (and sticks) at zero.
            if wn * w <= 0.0 && drive.abs() <= coul {
                0.0
            } else {
                wn
            }
        } else if drive.abs() > coul {
            dt_s * (drive - coul * drive.signum()) / j
        } else {
            0.0
        };
        if !w_new.is_finite() {
            w_new = 0.0;
        }
        self.angle_rad += 0.5 * (w + w_new) * dt_s;
        self.speed_rad_s = w_new;
        self.moment_offset_now_nm += self.p.moment_drift_nm_per_s * dt_s;
    }

    /// True roller (wheel) speed, rad/s.
    pub fn speed_rad_s(&self) -> f64 {
        self.speed_rad_s
    }

    /// True wheel angle, rad (unwrapped).
    pub fn angle_rad(&self) -> f64 {
        self.angle_rad
    }

    /// Motor torque applied in the last step, N·m.
    pub fn motor_torque_nm(&self) -> f64 {
        self.motor_torque_nm
    }

    /// User moment applied in the last step, N·m (the true value the sensor measures).
    pub fn user_moment_nm(&self) -> f64 {
        self.user_moment_nm
    }

    /// Whether the velocity loop's output is at the torque limit.
    pub fn torque_saturated(&self) -> bool {
        self.motor_torque_nm.abs() >= self.p.torque_limit_nm
    }

    /// Encoder reading: quantised wheel angle (floor to a whole count), wrapping i32,
    /// plus the power-up count. Frozen while a stuck-encoder fault is active.
    pub fn encoder_count(&self) -> i32 {
        if let Some(c) = self.encoder_stuck_at {
            return c;
        }
        self.true_encoder_count()
    }

    fn true_encoder_count(&self) -> i32 {
        let counts = (self.angle_rad * (self.p.counts_per_rev as f64 / TAU)).floor();
        // Reduce modulo 2^32 exactly in i128 so long sessions wrap like a real counter.
        let c = counts as i128 + self.p.initial_count as i128;
        c as u32 as i32
    }

    /// Freezes (`true`) or releases the encoder count.
    pub fn set_encoder_stuck(&mut self, stuck: bool) {
        self.encoder_stuck_at = if stuck {
            Some(
                self.encoder_stuck_at
                    .unwrap_or_else(|| self.true_encoder_count()),
            )
        } else {
            None
        };
    }

    /// Whether the encoder is stuck.
    pub fn encoder_stuck(&self) -> bool {
        self.encoder_stuck_at.is_some()
    }

    /// One moment-sensor sample, N·m: gain·true + offset(t) + noise + `extra_offset_nm`,
    /// saturated at the sensor range (`force_saturate` pins it at +range).
    pub fn sample_moment_nm(&mut self, extra_offset_nm: f64, force_saturate: bool) -> f64 {
        let range = self.p.moment_range_nm;
        if force_saturate {
            self.saturated_peak += 1;
            return range;
        }
        let noise = if self.p.moment_noise_nm > 0.0 {
            self.p.moment_noise_nm * self.rng.gauss()
        } else {
            0.0
        };
        let m = self.p.moment_gain * self.user_moment_nm
            + self.moment_offset_now_nm
            + noise
            + extra_offset_nm;
        if m.abs() >= range {
            self.saturated_peak += 1;
        }
        m.clamp(-range, range)
    }

    /// Moment samples that were at the sensor's range limit.
    pub fn saturated_samples(&self) -> u32 {
        self.saturated_peak
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> RollerParams {
        RollerParams {
            moment_noise_nm: 0.0,
            moment_offset_nm: 0.0,
            moment_drift_nm_per_s: 0.0,
            ..RollerParams::default()
        }
    }

    const DT: f64 = 1e-4;

    /// Amplitude ratio of the closed loop for a sinusoidal setpoint at `f_hz`.
    fn gain_at(f_hz: f64, p: RollerParams) -> f64 {
        let mut r = Roller::new(p);
        let amp = 0.2;
        let periods = 20.0;
        let n = (periods / f_hz / DT) as usize;
        let mut peak: f64 = 0.0;
        for k in 0..n {
            let t = k as f64 * DT;
            r.step(DT, 0.0, MotorMode::Velocity(amp * (TAU * f_hz * t).sin()));
            // Skip the first half for transients.
            if k > n / 2 {
                peak = peak.max(r.speed_rad_s().abs());
            }
        }
        peak / amp
    }

    #[test]
    fn closed_loop_bandwidth_matches_configuration() {
        // No friction so the small-signal response is the linear design.
        let p = RollerParams {
            coulomb_friction_nm: 0.0,
            viscous_friction_nm_s: 0.0,
            ..quiet()
        };
        for bw in [20.0, 50.0, 100.0] {
            let p = RollerParams {
                velocity_bandwidth_hz: bw,
                ..p
            };
            let g_bw = gain_at(bw, p);
            assert!(
                (g_bw - core::f64::consts::FRAC_1_SQRT_2).abs() < 0.04,
                "gain at the bandwidth {bw} Hz: {g_bw}"
            );
            // Elsewhere the analytic PI closed loop |T(jω)| (ζ = 1; the PI zero gives
            // a small peak below the bandwidth).
            let wn = TAU * bw / (3.0 + 10f64.sqrt()).sqrt();
            for f in [bw / 10.0, bw / 3.0, bw * 3.0] {
                let x = (TAU * f / wn).powi(2);
                let analytic = ((1.0 + 4.0 * x) / (1.0 + x).powi(2)).sqrt();
                let g = gain_at(f, p);
                // Above the bandwidth the 10 kHz discretisation adds a few per cent.
                let tol = if f > bw { 0.06 } else { 0.03 };
                assert!(
                    (g - analytic).abs() < tol * analytic,
                    "bw {bw} Hz, f {f} Hz: gain {g}, analytic {analytic}"
                );
            }
        }
    }

    #[test]
    fn velocity_step_settles_with_friction_and_user_moment() {
        let mut r = Roller::new(quiet());
        // 100 Hz loop: 10-90 % rise ≈ 0.35/bw = 3.5 ms; check within 10 ms to 2 %.
        for _ in 0..100 {
            r.step(DT, 15.0, MotorMode::Velocity(3.0));
        }
        assert!((r.speed_rad_s() - 3.0).abs() < 0.06, "{}", r.speed_rad_s());
        for _ in 0..2000 {
            r.step(DT, 15.0, MotorMode::Velocity(3.0));
        }
        assert!((r.speed_rad_s() - 3.0).abs() < 1e-3);
        // The motor holds against the user's push (torque ≈ −user + friction).
        let expect = -15.0 + 0.25 + 0.02 * 3.0;
        assert!(
            (r.motor_torque_nm() - expect).abs() < 0.05,
            "{}",
            r.motor_torque_nm()
        );
    }

    #[test]
    fn torque_limit_and_anti_windup() {
        let p = RollerParams {
            torque_limit_nm: 5.0,
            ..quiet()
        };
        let mut r = Roller::new(p);
        // A big step saturates: acceleration is limited by the torque limit.
        for _ in 0..1000 {
            r.step(DT, 0.0, MotorMode::Velocity(50.0));
            assert!(r.motor_torque_nm().abs() <= 5.0 + 1e-12);
        }
        let a = r.speed_rad_s() / 0.1;
        let a_max = (5.0 - 0.25) / 0.35;
        assert!(
            a <= a_max * 1.01 && a > a_max * 0.9,
            "accel {a}, max {a_max}"
        );
        // Anti-windup: after saturation the overshoot on reaching the setpoint is small.
        let mut r = Roller::new(p);
        let mut peak: f64 = 0.0;
        for _ in 0..40_000 {
            r.step(DT, 0.0, MotorMode::Velocity(5.0));
            peak = peak.max(r.speed_rad_s());
        }
        assert!(peak < 5.0 * 1.05, "overshoot to {peak}");
        assert!((r.speed_rad_s() - 5.0).abs() < 0.01);
    }

    #[test]
    fn coasting_decelerates_by_friction_and_stops() {
        let mut r = Roller::new(quiet());
        for _ in 0..5000 {
            r.step(DT, 0.0, MotorMode::Velocity(4.0));
        }
        let mut t = 0.0;
        while r.speed_rad_s() > 0.0 && t < 60.0 {
            r.step(DT, 0.0, MotorMode::Off);
            t += DT;
        }
        assert_eq!(r.speed_rad_s(), 0.0);
        // Coulomb + viscous: analytic stop time (J/c) ln(1 + c w0 / F).
        let (j, c, f): (f64, f64, f64) = (0.35, 0.02, 0.25);
        let t_stop = j / c * (1.0 + c * 4.0 / f).ln();
        assert!((t - t_stop).abs() < 0.02 * t_stop, "{t} vs {t_stop}");
        // At rest, a moment below the breakaway does not move it.
        for _ in 0..1000 {
            r.step(DT, 0.2, MotorMode::Off);
        }
        assert_eq!(r.speed_rad_s(), 0.0);
    }

    #[test]
    fn encoder_quantises_and_wraps() {
        let p = RollerParams {
            initial_count: i32::MAX - 10,
            ..quiet()
        };
        let mut r = Roller::new(p);
        assert_eq!(r.encoder_count(), i32::MAX - 10);
        // Turn by 20.5 counts: floor → 20 counts, wrapped past i32::MAX.
        let cpr = p.counts_per_rev as f64;
        r.angle_rad = 20.5 * TAU / cpr;
        assert_eq!(r.encoder_count(), (i32::MAX - 10).wrapping_add(20));
        assert!(r.encoder_count() < 0);
        assert_eq!(
            ergo_can_codec::units::count_delta(r.encoder_count(), i32::MAX - 10),
            20
        );
        r.set_encoder_stuck(true);
        r.angle_rad += 1.0;
        assert_eq!(r.encoder_count(), (i32::MAX - 10).wrapping_add(20));
        r.set_encoder_stuck(false);
        assert_ne!(r.encoder_count(), (i32::MAX - 10).wrapping_add(20));
    }

    #[test]
    fn moment_sensor_noise_offset_drift_saturation() {
        let p = RollerParams {
            moment_noise_nm: 0.1,
            moment_offset_nm: 0.5,
            moment_drift_nm_per_s: 0.01,
            ..RollerParams::default()
        };
        let mut r = Roller::new(p);
        r.step(DT, 10.0, MotorMode::Off);
        let n = 20_000;
        let mean: f64 = (0..n).map(|_| r.sample_moment_nm(0.0, false)).sum::<f64>() / n as f64;
        assert!((mean - 10.5).abs() < 0.01, "{mean}");
        // Drift: after 100 s the offset grew by 1 N·m.
        for _ in 0..1_000_000 {
            r.step(DT, 10.0, MotorMode::Off);
        }
        let mean: f64 = (0..n).map(|_| r.sample_moment_nm(0.0, false)).sum::<f64>() / n as f64;
        assert!((mean - 11.5).abs() < 0.02, "{mean}");
        assert_eq!(r.sample_moment_nm(0.0, true), 150.0);
        assert_eq!(r.sample_moment_nm(500.0, false), 150.0);
        // Same seed, same noise.
        let mut a = Roller::new(p);
        let mut b = Roller::new(p);
        assert_eq!(
            a.sample_moment_nm(0.0, false),
            b.sample_moment_nm(0.0, false)
        );
    }
}
