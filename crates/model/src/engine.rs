//! The fixed-step integrator shared by both models.
//!
//! Classic RK4 on the state (wheel speeds, caster angles, wheel angles, pose), with
//! the friction directions *frozen* over each step so every stage sees a smooth
//! right-hand side and RK4 keeps its 4th order. A friction direction that would
//! change inside the step (a wheel or caster rolling through zero speed) is an
//! event: the step is cut at the crossing (Illinois root finding on the RK4
//! trajectory), the directions are re-resolved there with the standstill rule, and
//! the rest of the step is integrated. See `docs/model.md`.

use crate::kinematics::{body_speeds, caster_swivel_rate, wrap_angle};
use crate::params::{ChairDynamics, ChairGeometry};
use crate::state::ChairState;

/// Friction direction of one friction element (a rear wheel in IRE, a caster in WSC).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Slip {
    /// Rolling in the positive direction: kinetic friction opposes it.
    Forward,
    /// Rolling in the negative direction.
    Backward,
    /// Held by static friction: this element does not move during the step.
    Stuck,
    /// Rolling speed zero and no tendency either way: no friction force.
    Free,
}

impl Slip {
    pub(crate) fn sign(self) -> f64 {
        match self {
            Slip::Forward => 1.0,
            Slip::Backward => -1.0,
            Slip::Stuck | Slip::Free => 0.0,
        }
    }
    pub(crate) fn of(x: f64) -> Slip {
        if x > 0.0 {
            Slip::Forward
        } else if x < 0.0 {
            Slip::Backward
        } else {
            Slip::Free
        }
    }
}

/// One of the two models' dynamics, as seen by the integrator.
pub(crate) trait Plant {
    fn geometry(&self) -> &ChairGeometry;
    fn dynamics(&self) -> &ChairDynamics;
    fn set_dynamics(&mut self, d: ChairDynamics);
    /// Rolling speeds of the two friction elements, whose signs set the friction.
    fn rolling_speeds(&self, s: &ChairState) -> [f64; 2];
    /// Friction directions at the start of a step (the standstill rule lives here).
    fn resolve(&self, s: &ChairState, torque: [f64; 2]) -> [Slip; 2];
    /// Wheel angular accelerations `[right, left]` with the friction directions frozen.
    fn wheel_accel(&self, s: &ChairState, torque: [f64; 2], slip: [Slip; 2]) -> [f64; 2];
    /// Called after an event: puts an element whose rolling speed just reached zero
    /// exactly at zero where that is meaningful (a wheel, or the whole chair at rest).
    fn settle(&self, s: &mut ChairState);
}

/// Time derivative of the state, with frozen friction directions.
#[derive(Clone, Copy)]
struct Deriv {
    wheel_accel: [f64; 2],
    wheel_speed: [f64; 2],
    caster_rate: [f64; 2],
    pose_rate: [f64; 3],
}

fn deriv<P: Plant>(p: &P, s: &ChairState, torque: [f64; 2], slip: [Slip; 2]) -> Deriv {
    let g = p.geometry();
    let (v, w) = body_speeds(g, s.wheel_speed);
    let (sp, cp) = libm::sincos(s.pose.phi_rad);
    Deriv {
        wheel_accel: p.wheel_accel(s, torque, slip),
        wheel_speed: s.wheel_speed,
        caster_rate: [
            caster_swivel_rate(g, 0, s.caster_angle[0], v, w),
            caster_swivel_rate(g, 1, s.caster_angle[1], v, w),
        ],
        pose_rate: [v * cp, v * sp, w],
    }
}

fn advance(s: &ChairState, d: &Deriv, h: f64) -> ChairState {
    let mut n = *s;
    for i in 0..2 {
        n.wheel_speed[i] += h * d.wheel_accel[i];
        n.wheel_angle[i] += h * d.wheel_speed[i];
        n.caster_angle[i] += h * d.caster_rate[i];
    }
    n.pose.x_m += h * d.pose_rate[0];
    n.pose.y_m += h * d.pose_rate[1];
    n.pose.phi_rad += h * d.pose_rate[2];
    n
}

/// One RK4 step of length `h` with frozen friction directions. A stuck element keeps
/// its (zero) speed: its acceleration is zero by construction of `wheel_accel`.
fn rk4<P: Plant>(p: &P, s: &ChairState, torque: [f64; 2], slip: [Slip; 2], h: f64) -> ChairState {
    let k1 = deriv(p, s, torque, slip);
    let k2 = deriv(p, &advance(s, &k1, 0.5 * h), torque, slip);
    let k3 = deriv(p, &advance(s, &k2, 0.5 * h), torque, slip);
    let k4 = deriv(p, &advance(s, &k3, h), torque, slip);
    let mut n = *s;
    let c = h / 6.0;
    for i in 0..2 {
        n.wheel_speed[i] += c
            * (k1.wheel_accel[i]
                + 2.0 * k2.wheel_accel[i]
                + 2.0 * k3.wheel_accel[i]
                + k4.wheel_accel[i]);
        n.wheel_angle[i] += c
            * (k1.wheel_speed[i]
                + 2.0 * k2.wheel_speed[i]
                + 2.0 * k3.wheel_speed[i]
                + k4.wheel_speed[i]);
        n.caster_angle[i] += c
            * (k1.caster_rate[i]
                + 2.0 * k2.caster_rate[i]
                + 2.0 * k3.caster_rate[i]
                + k4.caster_rate[i]);
    }
    n.pose.x_m +=
        c * (k1.pose_rate[0] + 2.0 * k2.pose_rate[0] + 2.0 * k3.pose_rate[0] + k4.pose_rate[0]);
    n.pose.y_m +=
        c * (k1.pose_rate[1] + 2.0 * k2.pose_rate[1] + 2.0 * k3.pose_rate[1] + k4.pose_rate[1]);
    n.pose.phi_rad +=
        c * (k1.pose_rate[2] + 2.0 * k2.pose_rate[2] + 2.0 * k3.pose_rate[2] + k4.pose_rate[2]);
    n
}

/// Smallest signed margin s·u over the sliding elements: negative once an element's
/// rolling speed has passed through zero against its frozen direction.
fn margin<P: Plant>(p: &P, s: &ChairState, slip: [Slip; 2]) -> f64 {
    let u = p.rolling_speeds(s);
    let mut m = f64::INFINITY;
    for i in 0..2 {
        match slip[i] {
            Slip::Forward | Slip::Backward => {
                let x = slip[i].sign() * u[i];
                if x < m {
                    m = x;
                }
            }
            Slip::Stuck | Slip::Free => {}
        }
    }
    m
}

/// At most this many friction-direction events are resolved inside one step; the
/// rest of a step beyond that is integrated with the last directions (bounded work
/// for the real-time loop).
const MAX_EVENTS_PER_STEP: usize = 4;
/// Root-finding iterations per event (Illinois; converges in 1–3 when the
/// acceleration is nearly constant over the step, as it is at these rates).
const MAX_ROOT_ITERS: usize = 24;

/// Advances `s` by `dt` under constant propulsive moments `torque` = `[right, left]`.
pub(crate) fn step<P: Plant>(p: &P, s: &mut ChairState, torque: [f64; 2], dt: f64) {
    let mut remaining = dt;
    let mut events = 0;
    while remaining > 0.0 {
        let slip = p.resolve(s, torque);
        if slip == [Slip::Stuck, Slip::Stuck] {
            // At rest and held by static friction: exactly nothing moves.
            return;
        }
        let next = rk4(p, s, torque, slip, remaining);
        if events < MAX_EVENTS_PER_STEP && margin(p, &next, slip) < 0.0 {
            // A friction direction flips inside this step: find where.
            let h = crossing(p, s, torque, slip, remaining);
            *s = rk4(p, s, torque, slip, h);
            p.settle(s);
            remaining -= h;
            events += 1;
            continue;
        }
        *s = next;
        break;
    }
    s.caster_angle[0] = wrap_angle(s.caster_angle[0]);
    s.caster_angle[1] = wrap_angle(s.caster_angle[1]);
}

/// Time in (0, h] at which the margin reaches zero (taking the upper bracket, so the
/// returned point is at or just past the crossing).
fn crossing<P: Plant>(p: &P, s: &ChairState, torque: [f64; 2], slip: [Slip; 2], h: f64) -> f64 {
    let mut lo = 0.0;
    let mut f_lo = margin(p, s, slip);
    let mut hi = h;
    let mut f_hi = margin(p, &rk4(p, s, torque, slip, h), slip);
    if !(f_lo > 0.0) || !f_lo.is_finite() || !f_hi.is_finite() {
        return h;
    }
    let mut side = 0i8;
    for _ in 0..MAX_ROOT_ITERS {
        let mut t = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        if !(t > lo && t < hi) {
            t = 0.5 * (lo + hi);
        }
        let f = margin(p, &rk4(p, s, torque, slip, t), slip);
        if f < 0.0 {
            hi = t;
            f_hi = f;
            if side == -1 {
                f_lo *= 0.5;
            }
            side = -1;
        } else {
            lo = t;
            f_lo = f;
            if side == 1 {
                f_hi *= 0.5;
            }
            side = 1;
        }
        if hi - lo <= 1e-12 * h || f == 0.0 {
            break;
        }
    }
    hi
}
