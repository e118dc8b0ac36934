//! IRE model, eq. (1)–(5): each wheel on its own roller with inertia m·rR²/2 and a
//! rolling-resistance moment rR·Froll/2.

use crate::engine::{Plant, Slip};
use crate::kinematics::CasterTrig;
use crate::params::{ChairDynamics, ChairGeometry};
use crate::state::ChairState;

/// IRE dynamics. The casters are integrated kinematically (eq. 14) for display only:
/// they do not act on the IRE dynamics.
#[derive(Debug, Clone, Copy)]
pub struct Ire {
    pub(crate) geom: ChairGeometry,
    pub(crate) dynamics: ChairDynamics,
}

impl Ire {
    /// Per-wheel rolling-resistance moment MF = rR·Froll/2 (eq. 3).
    fn friction_moment(&self) -> f64 {
        0.5 * self.geom.rear_wheel_radius() * self.dynamics.rolling_resistance()
    }
    /// Per-wheel inertia Iz = m·rR²/2 (eq. 2).
    fn wheel_inertia(&self) -> f64 {
        let r = self.geom.rear_wheel_radius();
        0.5 * self.dynamics.mass() * r * r
    }
}

impl Plant for Ire {
    fn geometry(&self) -> &ChairGeometry {
        &self.geom
    }
    fn dynamics(&self) -> &ChairDynamics {
        &self.dynamics
    }
    fn set_dynamics(&mut self, d: ChairDynamics) {
        self.dynamics = d;
    }
    fn rolling_speeds(&self, s: &ChairState, _trig: &CasterTrig) -> [f64; 2] {
        s.wheel_speed
    }
    fn resolve(&self, s: &mut ChairState, _trig: &CasterTrig, torque: [f64; 2]) -> [Slip; 2] {
        let mf = self.friction_moment();
        let mut out = [Slip::Free; 2];
        for i in 0..2 {
            out[i] = if s.wheel_speed[i] != 0.0 {
                Slip::of(s.wheel_speed[i])
            } else if torque[i].abs() <= mf {
                // Karnopp: at rest, static friction holds any moment up to MF.
                Slip::Stuck
            } else {
                Slip::of(torque[i])
            };
        }
        out
    }
    fn wheel_accel(
        &self,
        _s: &ChairState,
        _trig: &CasterTrig,
        torque: [f64; 2],
        slip: [Slip; 2],
    ) -> [f64; 2] {
        let mf = self.friction_moment();
        let iz = self.wheel_inertia();
        let mut a = [0.0; 2];
        for i in 0..2 {
            a[i] = match slip[i] {
                Slip::Stuck => 0.0,
                _ => (torque[i] - slip[i].sign() * mf) / iz,
            };
        }
        a
    }
    fn settle(&self, s: &mut ChairState) {
        // The event cut the step where a wheel reached zero speed: put it there exactly
        // so the standstill rule sees a wheel at rest.
        let tol = 1e-9 * (1.0 + s.wheel_speed[0].abs().max(s.wheel_speed[1].abs()));
        for w in &mut s.wheel_speed {
            if w.abs() <= tol {
                *w = 0.0;
            }
        }
    }
}
