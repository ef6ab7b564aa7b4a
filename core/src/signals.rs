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

/// Status flags of one control step (a bit set). `Status(0)` means a normal step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Status(pub u16);

impl Status {
    /// No flag set.
    pub const OK: Status = Status(0);
    /// A measurement component was NaN or infinite: the safe command was output.
    pub const INVALID_MEASUREMENT: Status = Status(1 << 0);
    /// A reference component was NaN or infinite: the safe command was output.
    pub const INVALID_REFERENCE: Status = Status(1 << 1);
    /// `dt` was not finite or not positive: the safe command was output.
    pub const INVALID_DT: Status = Status(1 << 2);
    /// The adaptive laws and the observer were not updated this step.
    pub const ADAPTATION_FROZEN: Status = Status(1 << 3);
    /// The x/y loops asked for more tilt than the limit; `(U5, U6)` was scaled down.
    pub const TILT_LIMITED: Status = Status(1 << 4);
    /// The rotor forces hit their bounds; `Diagnostics::unallocated` says what is missing.
    pub const ALLOCATION_SATURATED: Status = Status(1 << 5);
    /// A fuzzy system could not be evaluated (no rule fired, non-finite input); its last good
    /// output was used.
    pub const FUZZY_DEGENERATE: Status = Status(1 << 6);
    /// At least one rotor is marked failed (effectiveness 0) and allocation uses the others.
    pub const ROTOR_FAILED: Status = Status(1 << 7);
    /// A gain estimate was guarded: the 2x2 arm input-gain matrix hit its determinant floor, or
    /// a thrust/tilt denominator hit its floor.
    pub const GAIN_GUARDED: Status = Status(1 << 8);
    /// A computed value was non-finite and was replaced by the safe command (should not
    /// happen; logged as an error).
    pub const NUMERIC_FAULT: Status = Status(1 << 9);
    /// The rotor monitor ([`crate::fault::rotor_monitor`]) has declared a rotor failed or degraded
    /// and the allocation uses its estimate (set from the decision on).
    pub const ROTOR_FAULT_DETECTED: Status = Status(1 << 10);
    /// A rotor is out: yaw is relaxed (its reference follows the measured yaw, only the yaw
    /// rate is braked where the remaining rotors can, its fuzzy law and observer are frozen).
    pub const YAW_RELAXED: Status = Status(1 << 11);
    /// The remaining rotors cannot hold the hover (the thrust the altitude law needs exceeds
    /// what they give with zero roll/pitch torque): controlled descent at full thrust.
    pub const HOVER_INFEASIBLE: Status = Status(1 << 12);

    /// True when every flag of `other` is set in `self`.
    pub const fn contains(self, other: Status) -> bool {
        self.0 & other.0 == other.0
    }

    /// True when no flag is set.
    pub const fn is_ok(self) -> bool {
        self.0 == 0
    }

    /// Sets the flags of `other`.
    pub fn insert(&mut self, other: Status) {
        self.0 |= other.0;
    }

    /// True when the step output the safe command (invalid input or numeric fault).
    pub const fn is_safe_command(self) -> bool {
        self.0
            & (Self::INVALID_MEASUREMENT.0
                | Self::INVALID_REFERENCE.0
                | Self::INVALID_DT.0
                | Self::NUMERIC_FAULT.0)
            != 0
    }
}

impl core::ops::BitOr for Status {
    type Output = Status;
    fn bitor(self, rhs: Status) -> Status {
        Status(self.0 | rhs.0)
    }
}

impl core::fmt::Display for Status {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        const NAMES: [(Status, &str); 13] = [
            (Status::INVALID_MEASUREMENT, "invalid-measurement"),
            (Status::INVALID_REFERENCE, "invalid-reference"),
            (Status::INVALID_DT, "invalid-dt"),
            (Status::ADAPTATION_FROZEN, "adaptation-frozen"),
            (Status::TILT_LIMITED, "tilt-limited"),
            (Status::ALLOCATION_SATURATED, "allocation-saturated"),
            (Status::FUZZY_DEGENERATE, "fuzzy-degenerate"),
            (Status::ROTOR_FAILED, "rotor-failed"),
            (Status::GAIN_GUARDED, "gain-guarded"),
            (Status::NUMERIC_FAULT, "numeric-fault"),
            (Status::ROTOR_FAULT_DETECTED, "rotor-fault-detected"),
            (Status::YAW_RELAXED, "yaw-relaxed"),
            (Status::HOVER_INFEASIBLE, "hover-infeasible"),
        ];
        if self.is_ok() {
            return f.write_str("ok");
        }
        let mut first = true;
        for (flag, name) in NAMES {
            if self.contains(flag) {
                if !first {
                    f.write_str("|")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        Ok(())
    }
}

/// What the controller computed on the way, for logs, plots and telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    /// Sliding variables (30)-(31): `s_phi, s_theta, s_psi, s_z, s_x, s_y, s_q1, s_q2`.
    pub sliding: [f32; 8],
    /// Observer estimates (88)-(89): `alpha_hat_1..6, alpha_hat_71, alpha_hat_72`
    /// (0 for the variants without observer).
    pub disturbance_estimate: [f32; 8],
    /// Input-gain estimates `g_hat_1..6` used this step (the nominal `g_m` for CSMC).
    pub g_hat: [f32; 6],
    /// What the rotor allocation could not deliver, `U_requested - U_achieved` for U1..U4.
    pub unallocated: [f32; 4],
}

/// The output of one control step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// `U1..U4` as delivered by the allocated rotor forces (eq. (6) applied to
    /// [`Command::rotor_forces`]): roll torque, pitch torque, yaw torque (N m), total thrust (N).
    pub u: [f32; 4],
    /// Virtual controls `U5, U6` of (20)-(21) after the tilt limit (dimensionless).
    pub u_virtual: [f32; 2],
    /// Arm joint torques `tau1, tau2`, N m.
    pub tau: [f32; 2],
    /// Rotor forces `F1..F6`, N, inside `[0, F_max]`.
    pub rotor_forces: [f32; 6],
    /// Attitude reference `phi_d, theta_d` from (22) after the command filter, rad.
    pub attitude_ref: [f32; 2],
    /// Status flags of this step.
    pub status: Status,
    /// Internal signals of this step.
    pub diag: Diagnostics,
}

impl Command {
    /// True when every numeric field is finite.
    pub fn is_finite(&self) -> bool {
        let d = &self.diag;
        self.u
            .iter()
            .chain(&self.u_virtual)
            .chain(&self.tau)
            .chain(&self.rotor_forces)
            .chain(&self.attitude_ref)
            .chain(&d.sliding)
            .chain(&d.disturbance_estimate)
            .chain(&d.g_hat)
            .chain(&d.unallocated)
            .all(|v| v.is_finite())
    }
}
