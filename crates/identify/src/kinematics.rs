//! Measured kinematics of a session: wheel speeds, caster angles and rolling
//! directions from the caster observer (eq. 14–15), and which samples are at rest.

use ergo_model::{kinematics::body_speeds, CasterObserver, ChairGeometry};

use crate::filter;
use crate::session::Session;

/// Default span (s) of the wheel-speed differentiator: 25 points at 240 Hz. Short
/// enough to follow a push, long enough to average encoder quantisation
/// (4096 ticks/turn at 240 Hz gives ±0.37 rad/s per tick on a plain difference,
/// ≈ 0.003 rad/s rms after this filter).
pub const VELOCITY_WINDOW_S: f64 = 25.0 / 240.0;

/// Default rest threshold (rad/s): a sample is at rest when both wheel speeds are
/// below it (0.05 rad/s ≈ 1.5 cm/s at the rim).
pub const REST_SPEED_RAD_S: f64 = 0.05;

/// Measured kinematics, sample by sample. Arrays are `[right, left]`.
#[derive(Debug, Clone)]
pub struct Measured {
    /// Wheel speeds (rad/s), SG-differentiated wheel angles.
    pub wheel_speed: [Vec<f64>; 2],
    /// Caster angles from the observer (rad), casters trailing at the first sample.
    pub caster_angle: [Vec<f64>; 2],
    /// Caster rolling directions sgn(θ̇Cᵢ) from eq. (15) (0 when not rolling).
    pub caster_sign: [Vec<f64>; 2],
    /// True where both wheels are below the rest threshold.
    pub at_rest: Vec<bool>,
    /// Yaw rate (rad/s), counter-clockwise positive.
    pub yaw_rate: Vec<f64>,
}

/// Differentiates the wheel angles and runs the caster observer over the session.
pub fn measure(
    session: &Session,
    geom: &ChairGeometry,
    velocity_window_s: f64,
    rest_speed_rad_s: f64,
) -> Measured {
    let dt = session.dt();
    let n_vel = filter::window_samples(velocity_window_s, 1.0 / dt);
    let right = filter::derivative(&session.wheel_angle[0], n_vel, dt);
    let left = if session.mirrored {
        right.clone()
    } else {
        filter::derivative(&session.wheel_angle[1], n_vel, dt)
    };
    let n = session.len();
    let mut obs = CasterObserver::new(*geom);
    let mut caster_angle = [Vec::with_capacity(n), Vec::with_capacity(n)];
    let mut caster_sign = [Vec::with_capacity(n), Vec::with_capacity(n)];
    let mut at_rest = Vec::with_capacity(n);
    let mut yaw_rate = Vec::with_capacity(n);
    for i in 0..n {
        let w = [right[i], left[i]];
        let a = obs.angles();
        let s = obs.rolling_signs(w);
        for side in 0..2 {
            caster_angle[side].push(a[side]);
            caster_sign[side].push(s[side]);
        }
        at_rest.push(w[0].abs() < rest_speed_rad_s && w[1].abs() < rest_speed_rad_s);
        yaw_rate.push(body_speeds(geom, w).1);
        if i + 1 < n {
            obs.step(w, [right[i + 1], left[i + 1]], dt);
        }
    }
    Measured {
        wheel_speed: [right, left],
        caster_angle,
        caster_sign,
        at_rest,
        yaw_rate,
    }
}
