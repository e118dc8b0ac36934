//! WSC model, eq. (11)–(15): both rear wheels coupled through the chair's mass and
//! yaw inertia; the rolling resistance acts at the two freely swivelling casters.

use crate::engine::{Plant, Slip};
use crate::kinematics::{
    body_speeds, caster_pivot_y, rolling_jacobian_sc, swivel_rate_sc, CasterTrig,
};
use crate::params::{ChairDynamics, ChairGeometry};
use crate::state::ChairState;

/// WSC dynamics.
#[derive(Debug, Clone, Copy)]
pub struct Wsc {
    pub(crate) geom: ChairGeometry,
    pub(crate) dynamics: ChairDynamics,
}

/// Below this rolling speed (m/s) a caster counts as not rolling, and the chair as at
/// rest when both wheels are exactly still. Far below any physical speed; only there
/// to absorb the last bits of an event crossing.
const ROLLING_EPS_M_S: f64 = 1e-9;
/// The chair is snapped to rest when its contact speeds are this small (m/s) after an
/// event: ends a turning coast-down cleanly instead of flipping directions forever.
const REST_SNAP_M_S: f64 = 1e-6;

impl Wsc {
    /// Generalised propulsive force (Fx in N, yaw moment in N·m) from the two moments.
    fn applied(&self, torque: [f64; 2]) -> [f64; 2] {
        let r = self.geom.rear_wheel_radius();
        [
            (torque[0] + torque[1]) / r,
            self.geom.rear_track() / (2.0 * r) * (torque[0] - torque[1]),
        ]
    }

    /// Body accelerations (ẍ, φ̈) for applied generalised force `q` and caster
    /// friction forces `f` (N, along each caster heading, positive opposing forward
    /// rolling): eq. (11) and (12).
    fn body_accel(&self, t: &CasterTrig, q: [f64; 2], f: [f64; 2]) -> [f64; 2] {
        let mut fx = q[0];
        let mut tz = q[1];
        for i in 0..2 {
            let j = rolling_jacobian_sc(&self.geom, i, t.sin[i], t.cos[i]);
            fx -= f[i] * j[0];
            tz -= f[i] * j[1];
        }
        [fx / self.dynamics.mass(), tz / self.dynamics.yaw_inertia()]
    }

    /// Rate of change of caster `i`'s rolling speed under body acceleration `a`.
    fn rolling_accel(&self, s: &ChairState, t: &CasterTrig, i: usize, a: [f64; 2]) -> f64 {
        let g = &self.geom;
        let (v, w) = body_speeds(g, s.wheel_speed);
        let (sn, cs) = (t.sin[i], t.cos[i]);
        let j = rolling_jacobian_sc(g, i, sn, cs);
        // d/dα of the Jacobian, times α̇ (the heading turns under the pivot).
        let y = caster_pivot_y(g, i);
        let dj = [-sn, g.caster_base() * cs + y * sn];
        let ad = swivel_rate_sc(g, i, sn, cs, v, w);
        j[0] * a[0] + j[1] * a[1] + ad * (dj[0] * v + dj[1] * w)
    }

    /// Every point of the chair out to the casters moves slower than [`REST_SNAP_M_S`].
    fn is_slow(&self, s: &ChairState) -> bool {
        let (v, w) = body_speeds(&self.geom, s.wheel_speed);
        let reach = self.geom.caster_base() + self.geom.rear_track() + self.geom.caster_track();
        v.abs() <= REST_SNAP_M_S && (w * reach).abs() <= REST_SNAP_M_S
    }

    /// Friction directions of a chair exactly at rest under generalised force `q`.
    fn resolve_at_rest(&self, s: &ChairState, t: &CasterTrig, q: [f64; 2], fmax: f64) -> [Slip; 2] {
        if self.holds_at_rest(t, q) {
            return [Slip::Stuck, Slip::Stuck];
        }
        // Breakaway (Karnopp): pick the kinetic friction directions consistent
        // with the motion they produce.
        for &d0 in &[Slip::Forward, Slip::Backward] {
            for &d1 in &[Slip::Forward, Slip::Backward] {
                let f = [fmax * d0.sign(), fmax * d1.sign()];
                let a = self.body_accel(t, q, f);
                if Slip::of(self.rolling_accel(s, t, 0, a)) == d0
                    && Slip::of(self.rolling_accel(s, t, 1, a)) == d1
                {
                    return [d0, d1];
                }
            }
        }
        // No consistent pair: follow the frictionless tendency.
        let a = self.body_accel(t, q, [0.0, 0.0]);
        [
            Slip::of(self.rolling_accel(s, t, 0, a)),
            Slip::of(self.rolling_accel(s, t, 1, a)),
        ]
    }

    /// Friction directions of a moving chair with at least one caster rolling
    /// (`rolling`), from the casters' rolling speeds `u`.
    fn resolve_moving(
        &self,
        s: &ChairState,
        t: &CasterTrig,
        q: [f64; 2],
        fmax: f64,
        u: [f64; 2],
        rolling: [bool; 2],
    ) -> [Slip; 2] {
        let mut slip = [Slip::of(u[0]), Slip::of(u[1])];
        for i in 0..2 {
            if rolling[i] {
                continue;
            }
            // Caster i passes through zero rolling speed while the chair moves
            // (Karnopp per caster): it slides the way the rest of the system pushes it
            // if kinetic friction cannot stop that, else static friction holds it.
            let k = 1 - i;
            let mut f = [0.0; 2];
            f[k] = fmax * slip[k].sign();
            f[i] = fmax;
            let fwd = self.rolling_accel(s, t, i, self.body_accel(t, q, f));
            f[i] = -fmax;
            let back = self.rolling_accel(s, t, i, self.body_accel(t, q, f));
            slip[i] = if fwd > 0.0 {
                Slip::Forward
            } else if back < 0.0 {
                Slip::Backward
            } else {
                Slip::Stuck
            };
        }
        slip
    }

    /// Static friction check at rest: the caster forces f (|fᵢ| ≤ Froll/2) that would
    /// balance the applied force exactly, if they exist.
    fn holds_at_rest(&self, t: &CasterTrig, q: [f64; 2]) -> bool {
        let j0 = rolling_jacobian_sc(&self.geom, 0, t.sin[0], t.cos[0]);
        let j1 = rolling_jacobian_sc(&self.geom, 1, t.sin[1], t.cos[1]);
        let fmax = 0.5 * self.dynamics.rolling_resistance();
        // Solve f0·j0 + f1·j1 = q.
        let det = j0[0] * j1[1] - j1[0] * j0[1];
        let scale = 1.0 + self.geom.caster_base() + self.geom.caster_track();
        let tol = 1e-12 * fmax;
        if det.abs() > 1e-9 * scale * scale {
            let f0 = (q[0] * j1[1] - j1[0] * q[1]) / det;
            let f1 = (j0[0] * q[1] - q[0] * j0[1]) / det;
            f0.abs() <= fmax + tol && f1.abs() <= fmax + tol
        } else {
            // Degenerate caster pose (both sideways): only what one caster direction
            // can resist is held; check |q| against the larger column's reach.
            let n0 = libm::hypot(j0[0], j0[1]);
            let n1 = libm::hypot(j1[0], j1[1]);
            let qn = libm::hypot(q[0], q[1]);
            // q must be parallel to the common column direction and within reach.
            let (jc, nc) = if n0 >= n1 { (j0, n0) } else { (j1, n1) };
            let cross = (jc[0] * q[1] - jc[1] * q[0]).abs();
            cross <= 1e-9 * (1.0 + qn) * nc && qn <= fmax * (n0 + n1) + tol
        }
    }
}

impl Plant for Wsc {
    fn geometry(&self) -> &ChairGeometry {
        &self.geom
    }
    fn dynamics(&self) -> &ChairDynamics {
        &self.dynamics
    }
    fn set_dynamics(&mut self, d: ChairDynamics) {
        self.dynamics = d;
    }
    fn rolling_speeds(&self, s: &ChairState, t: &CasterTrig) -> [f64; 2] {
        let (v, w) = body_speeds(&self.geom, s.wheel_speed);
        let j0 = rolling_jacobian_sc(&self.geom, 0, t.sin[0], t.cos[0]);
        let j1 = rolling_jacobian_sc(&self.geom, 1, t.sin[1], t.cos[1]);
        [j0[0] * v + j0[1] * w, j1[0] * v + j1[1] * w]
    }

    fn resolve(&self, s: &mut ChairState, t: &CasterTrig, torque: [f64; 2]) -> [Slip; 2] {
        let q = self.applied(torque);
        let fmax = 0.5 * self.dynamics.rolling_resistance();
        if s.wheel_speed != [0.0, 0.0] {
            let u = self.rolling_speeds(s, t);
            let rolling = [u[0].abs() > ROLLING_EPS_M_S, u[1].abs() > ROLLING_EPS_M_S];
            if rolling != [false, false] {
                return self.resolve_moving(s, t, q, fmax, u, rolling);
            }
            if !self.is_slow(s) {
                // Both casters still although the chair moves: only possible in a
                // degenerate caster pose; let the applied moments decide, no friction.
                return [Slip::Free, Slip::Free];
            }
            // Neither caster rolls and the chair barely moves: it is at rest up to
            // rounding. Without this it would feel no friction and creep for ever.
            s.wheel_speed = [0.0, 0.0];
        }
        self.resolve_at_rest(s, t, q, fmax)
    }

    fn wheel_accel(
        &self,
        s: &ChairState,
        t: &CasterTrig,
        torque: [f64; 2],
        slip: [Slip; 2],
    ) -> [f64; 2] {
        if slip == [Slip::Stuck, Slip::Stuck] {
            return [0.0, 0.0];
        }
        let fmax = 0.5 * self.dynamics.rolling_resistance();
        let q = self.applied(torque);
        let mut f = [fmax * slip[0].sign(), fmax * slip[1].sign()];
        for i in 0..2 {
            if slip[i] == Slip::Stuck {
                // Static friction holds this caster's rolling speed at zero: the force
                // that keeps its rate of change zero (affine in fᵢ), within ±Froll/2.
                f[i] = 0.0;
                let free = self.rolling_accel(s, t, i, self.body_accel(t, q, f));
                f[i] = 1.0;
                let gain = self.rolling_accel(s, t, i, self.body_accel(t, q, f)) - free;
                f[i] = if gain != 0.0 {
                    (-free / gain).clamp(-fmax, fmax)
                } else {
                    0.0
                };
            }
        }
        let a = self.body_accel(t, q, f);
        // Eq. (13).
        let r = self.geom.rear_wheel_radius();
        let turn = a[1] * self.geom.rear_track() / (2.0 * r);
        [a[0] / r + turn, a[0] / r - turn]
    }

    fn settle(&self, s: &mut ChairState) {
        if self.is_slow(s) {
            s.wheel_speed = [0.0, 0.0];
        }
    }
}
