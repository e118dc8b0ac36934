#![allow(dead_code)]
use ergo_model::{ChairDynamics, ChairGeometry, ChairModel, ChairState};

pub fn geom() -> ChairGeometry {
    ChairGeometry::new(0.30, 0.55, 0.45, 0.40, 0.05).unwrap()
}
pub fn dynamics() -> ChairDynamics {
    ChairDynamics::new(99.0, 7.05, 14.0).unwrap()
}
/// Kinetic energy ½mv² + ½I0y ω².
pub fn energy(m: &impl ChairModel) -> f64 {
    let (v, w) = ergo_model::kinematics::body_speeds(m.geometry(), m.wheel_speeds());
    0.5 * m.dynamics().mass() * v * v + 0.5 * m.dynamics().yaw_inertia() * w * w
}
pub fn run(m: &mut impl ChairModel, torque: impl Fn(f64) -> (f64, f64), dt: f64, t_end: f64) {
    let n = (t_end / dt).round() as usize;
    for k in 0..n {
        let (r, l) = torque(k as f64 * dt);
        m.step(r, l, dt);
    }
}
pub fn state_close(a: &ChairState, b: &ChairState, tol: f64) -> bool {
    let v = |s: &ChairState| {
        [
            s.wheel_speed[0],
            s.wheel_speed[1],
            s.wheel_angle[0],
            s.wheel_angle[1],
            s.caster_angle[0],
            s.caster_angle[1],
            s.pose.x_m,
            s.pose.y_m,
            s.pose.phi_rad,
        ]
    };
    v(a).iter()
        .zip(v(b).iter())
        .all(|(x, y)| (x - y).abs() <= tol)
}
