//! Rolling-without-slip kinematics shared by both models and by the identification
//! observer: body speeds from wheel speeds, caster swivel rate (eq. 14) and caster
//! rolling speed (the argument of sgn in eq. 15).

use crate::params::ChairGeometry;

/// Index of the right wheel / right caster (the paper's index 1).
pub const RIGHT: usize = 0;
/// Index of the left wheel / left caster (the paper's index 2).
pub const LEFT: usize = 1;

/// Forward speed v (m/s) and yaw rate ω = φ̇ (rad/s, counter-clockwise positive)
/// from the rear wheel speeds `[right, left]` (rad/s).
#[inline]
pub fn body_speeds(geom: &ChairGeometry, wheel_speed: [f64; 2]) -> (f64, f64) {
    let r = geom.rear_wheel_radius();
    (
        r * (wheel_speed[RIGHT] + wheel_speed[LEFT]) * 0.5,
        r * (wheel_speed[RIGHT] - wheel_speed[LEFT]) / geom.rear_track(),
    )
}

/// Lateral position yᵢ (m, body frame, y to the left) of caster pivot `side`.
#[inline]
pub fn caster_pivot_y(geom: &ChairGeometry, side: usize) -> f64 {
    if side == RIGHT {
        -0.5 * geom.caster_track()
    } else {
        0.5 * geom.caster_track()
    }
}

/// Sines and cosines of both caster angles, computed once per model evaluation.
#[derive(Debug, Clone, Copy)]
pub struct CasterTrig {
    /// sin αᵢ, `[right, left]`.
    pub sin: [f64; 2],
    /// cos αᵢ.
    pub cos: [f64; 2],
}

impl CasterTrig {
    /// Of the caster angles `[right, left]`.
    #[inline]
    pub fn of(alpha: [f64; 2]) -> Self {
        let (s0, c0) = libm::sincos(alpha[0]);
        let (s1, c1) = libm::sincos(alpha[1]);
        CasterTrig {
            sin: [s0, s1],
            cos: [c0, c1],
        }
    }
}

/// Jacobian of caster `side`'s rolling speed with respect to (v, ω) at caster angle
/// `alpha`: the pivot velocity (v − ω yᵢ, ω dL) projected on the caster heading.
#[inline]
pub fn caster_rolling_jacobian(geom: &ChairGeometry, side: usize, alpha: f64) -> [f64; 2] {
    let (s, c) = libm::sincos(alpha);
    rolling_jacobian_sc(geom, side, s, c)
}

#[inline]
pub(crate) fn rolling_jacobian_sc(geom: &ChairGeometry, side: usize, s: f64, c: f64) -> [f64; 2] {
    [c, geom.caster_base() * s - caster_pivot_y(geom, side) * c]
}

/// Rolling speed (m/s) of caster `side` along its heading: positive when it rolls
/// forward (trailing). Its sign is sgn(θ̇Cᵢ) of eq. (15).
#[inline]
pub fn caster_rolling_speed(
    geom: &ChairGeometry,
    side: usize,
    alpha: f64,
    v: f64,
    omega: f64,
) -> f64 {
    let j = caster_rolling_jacobian(geom, side, alpha);
    j[0] * v + j[1] * omega
}

/// Caster swivel rate α̇ᵢ (rad/s), eq. (14), from body speeds.
#[inline]
pub fn caster_swivel_rate(
    geom: &ChairGeometry,
    side: usize,
    alpha: f64,
    v: f64,
    omega: f64,
) -> f64 {
    let (s, c) = libm::sincos(alpha);
    swivel_rate_sc(geom, side, s, c, v, omega)
}

#[inline]
pub(crate) fn swivel_rate_sc(
    geom: &ChairGeometry,
    side: usize,
    s: f64,
    c: f64,
    v: f64,
    omega: f64,
) -> f64 {
    let dc = geom.caster_trail();
    // Pivot velocity in body frame is (v − ω yᵢ, ω dL); the contact trails by dC.
    let y = caster_pivot_y(geom, side);
    (omega * (geom.caster_base() * c + y * s - dc) - v * s) / dc
}

/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::PI;
    if a > -PI && a <= PI {
        return a;
    }
    let w = a - 2.0 * PI * libm::floor((a + PI) / (2.0 * PI));
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

/// Runs the caster ODE (14) as an observer on measured wheel speeds, as the
/// identification procedure does (casters trailing at the first sample by default).
#[derive(Debug, Clone, Copy)]
pub struct CasterObserver {
    geom: ChairGeometry,
    alpha: [f64; 2],
}

impl CasterObserver {
    /// Observer with both casters trailing (α = 0).
    pub fn new(geom: ChairGeometry) -> Self {
        Self::with_angles(geom, [0.0, 0.0])
    }
    /// Observer starting from the given caster angles `[right, left]`.
    pub fn with_angles(geom: ChairGeometry, alpha: [f64; 2]) -> Self {
        Self { geom, alpha }
    }
    /// Current caster angles `[right, left]` (rad, wrapped to (−π, π]).
    pub fn angles(&self) -> [f64; 2] {
        self.alpha
    }
    /// Caster rolling directions sgn(θ̇Cᵢ) at the given wheel speeds (0 when not rolling).
    pub fn rolling_signs(&self, wheel_speed: [f64; 2]) -> [f64; 2] {
        let (v, w) = body_speeds(&self.geom, wheel_speed);
        let mut out = [0.0; 2];
        for (side, o) in out.iter_mut().enumerate() {
            let u = caster_rolling_speed(&self.geom, side, self.alpha[side], v, w);
            *o = if u > 0.0 {
                1.0
            } else if u < 0.0 {
                -1.0
            } else {
                0.0
            };
        }
        out
    }
    /// Advances the casters over `dt` while the wheel speeds go linearly from `from`
    /// to `to` (RK4; the wheel speeds are interpolated at the stage times).
    pub fn step(&mut self, from: [f64; 2], to: [f64; 2], dt: f64) {
        let g = &self.geom;
        let lerp = |t: f64| {
            [
                from[0] + (to[0] - from[0]) * t,
                from[1] + (to[1] - from[1]) * t,
            ]
        };
        for side in 0..2 {
            let rate = |a: f64, t: f64| {
                let (v, w) = body_speeds(g, lerp(t));
                caster_swivel_rate(g, side, a, v, w)
            };
            let a0 = self.alpha[side];
            let k1 = rate(a0, 0.0);
            let k2 = rate(a0 + 0.5 * dt * k1, 0.5);
            let k3 = rate(a0 + 0.5 * dt * k2, 0.5);
            let k4 = rate(a0 + dt * k3, 1.0);
            self.alpha[side] = wrap_angle(a0 + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4));
        }
    }
}
