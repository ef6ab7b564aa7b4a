//! Signals of one control step: measurement in, reference in, command out.
//!
//! The paper's state vector (16) is
//! `X = [phi, phi_dot, theta, theta_dot, psi, psi_dot, z, z_dot, x, x_dot, y, y_dot, q, q_dot]`
//! with `q = [q1, q2]`, 16 scalars in all. [`Measurement`] names each of them; the outputs (26)
//! are `Y = [phi, theta, psi, z, x, y, q1, q2]`.

/// The measured state of the vehicle and arm, the paper's `X` (16), in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Euler angles `[phi, theta, psi]` (roll, pitch, yaw), rad: `x1, x3, x5`.
    pub attitude: [f32; 3],
    /// Euler-angle rates `[phi_dot, theta_dot, psi_dot]`, rad/s: `x2, x4, x6`.
    pub attitude_rate: [f32; 3],
    /// Position `[x, y, z]` in the inertial frame (z up), m: `x9, x11, x7`.
    pub position: [f32; 3],
    /// Velocity `[x_dot, y_dot, z_dot]`, m/s: `x10, x12, x8`.
    pub velocity: [f32; 3],
    /// Arm joint angles `[q1, q2]`, rad: `x13`.
    pub joint: [f32; 2],
    /// Arm joint rates `[q1_dot, q2_dot]`, rad/s: `x14`.
    pub joint_rate: [f32; 2],
}

impl Measurement {
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.attitude
            .iter()
            .chain(&self.attitude_rate)
            .chain(&self.position)
            .chain(&self.velocity)
            .chain(&self.joint)
            .chain(&self.joint_rate)
            .all(|v| v.is_finite())
    }
}

/// The reference the controller tracks: position, yaw and joint angles with their first and
/// second time derivatives (what (30)-(37) need).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reference {
    /// Desired position `[x_d, y_d, z_d]`, m.
    pub position: [f32; 3],
    /// Desired velocity, m/s.
    pub velocity: [f32; 3],
    /// Desired acceleration, m/s^2.
    pub acceleration: [f32; 3],
    /// Desired yaw `psi_d`, rad.
    pub yaw: f32,
    /// Desired yaw rate, rad/s.
    pub yaw_rate: f32,
    /// Desired yaw acceleration, rad/s^2.
    pub yaw_acceleration: f32,
    /// Desired joint angles `q_d`, rad.
    pub joint: [f32; 2],
    /// Desired joint rates, rad/s.
    pub joint_rate: [f32; 2],
    /// Desired joint accelerations, rad/s^2.
    pub joint_acceleration: [f32; 2],
}

impl Reference {
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position
            .iter()
            .chain(&self.velocity)
            .chain(&self.acceleration)
            .chain(&[self.yaw, self.yaw_rate, self.yaw_acceleration])
            .chain(&self.joint)
            .chain(&self.joint_rate)
            .chain(&self.joint_acceleration)
            .all(|v| v.is_finite())
    }
}
