//! The state every model exposes.

/// The chair's planar pose in world coordinates, integrated from the wheel speeds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Position of the rear-axle midpoint O along world x (m).
    pub x_m: f64,
    /// Position of O along world y (m).
    pub y_m: f64,
    /// Heading φ (rad), counter-clockwise positive (a left turn); not wrapped.
    pub phi_rad: f64,
}

/// Full model state. Arrays are `[right, left]` (see [`crate::RIGHT`], [`crate::LEFT`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChairState {
    /// Rear wheel angular speeds θ̇R (rad/s), positive rolling forward.
    pub wheel_speed: [f64; 2],
    /// Rear wheel angles θR (rad), unwrapped.
    pub wheel_angle: [f64; 2],
    /// Caster angles α (rad, (−π, π]); 0 = trailing straight behind the pivot.
    pub caster_angle: [f64; 2],
    /// Planar pose.
    pub pose: Pose,
}

impl ChairState {
    /// At rest at the origin, casters trailing.
    pub const REST: ChairState = ChairState {
        wheel_speed: [0.0; 2],
        wheel_angle: [0.0; 2],
        caster_angle: [0.0; 2],
        pose: Pose {
            x_m: 0.0,
            y_m: 0.0,
            phi_rad: 0.0,
        },
    };

    /// Rolling straight ahead at `speed_m_s` with casters trailing, at the origin.
    pub fn rolling_straight(speed_m_s: f64, rear_wheel_radius: f64) -> Self {
        let w = speed_m_s / rear_wheel_radius;
        let mut s = Self::REST;
        s.wheel_speed = [w, w];
        if speed_m_s < 0.0 {
            // Rolling backward, the casters trail the other way.
            s.caster_angle = [core::f64::consts::PI; 2];
        }
        s
    }

    /// True when every value is finite (the RT loop faults otherwise).
    pub fn is_finite(&self) -> bool {
        self.wheel_speed.iter().all(|x| x.is_finite())
            && self.wheel_angle.iter().all(|x| x.is_finite())
            && self.caster_angle.iter().all(|x| x.is_finite())
            && self.pose.x_m.is_finite()
            && self.pose.y_m.is_finite()
            && self.pose.phi_rad.is_finite()
    }
}
