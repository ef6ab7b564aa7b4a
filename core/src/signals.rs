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

bitflags::bitflags! {
    impl Status: u16 {
        /// A measurement component was NaN or infinite: the safe command was output.
        const INVALID_MEASUREMENT = 1 << 0;
        /// A reference component was NaN or infinite: the safe command was output.
        const INVALID_REFERENCE = 1 << 1;
        /// `dt` was not finite or not positive: the safe command was output.
        const INVALID_DT = 1 << 2;
        /// The adaptive laws and the observer were not updated this step.
        const ADAPTATION_FROZEN = 1 << 3;
        /// The x/y loops asked for more tilt than the limit; `(U5, U6)` was scaled down.
        const TILT_LIMITED = 1 << 4;
        /// The rotor forces hit their bounds; `Diagnostics::unallocated` says what is missing.
        const ALLOCATION_SATURATED = 1 << 5;
        /// A fuzzy system could not be evaluated (no rule fired, non-finite input); its last good
        /// output was used.
        const FUZZY_DEGENERATE = 1 << 6;
        /// At least one rotor is marked failed (effectiveness 0) and allocation uses the others.
        const ROTOR_FAILED = 1 << 7;
        /// A gain estimate was guarded: the 2x2 arm input-gain matrix hit its determinant floor, or
        /// a thrust/tilt denominator hit its floor.
        const GAIN_GUARDED = 1 << 8;
        /// A computed value was non-finite and was replaced by the safe command (should not
        /// happen; logged as an error).
        const NUMERIC_FAULT = 1 << 9;
        /// The rotor monitor ([`crate::fault::rotor_monitor`]) has declared a rotor failed or degraded
        /// and the allocation uses its estimate (set from the decision on).
        const ROTOR_FAULT_DETECTED = 1 << 10;
        /// A rotor is out: yaw is relaxed (its reference follows the measured yaw, only the yaw
        /// rate is braked where the remaining rotors can, its fuzzy law and observer are frozen).
        const YAW_RELAXED = 1 << 11;
        /// The remaining rotors cannot hold the hover (the thrust the altitude law needs exceeds
        /// what they give with zero roll/pitch torque): controlled descent at full thrust.
        const HOVER_INFEASIBLE = 1 << 12;
    }
}

impl Status {
    /// No flag set.
    pub const OK: Status = Status(0);

    /// True when no flag is set.
    pub const fn is_ok(self) -> bool {
        self.0 == 0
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

impl core::fmt::Display for Status {
    /// `ok`, or the set flags' names in kebab case joined by `|` (`tilt-limited|rotor-failed`).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write_flag_names(f, self.iter_names().map(|(n, _)| n))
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

/// Writes a flag set as [`Status`]'s and [`crate::estimation::EstimatorStatus`]'s `Display` do:
/// `ok` when no flag is set, else each flag's constant name in kebab case (`TILT_LIMITED` ->
/// `tilt-limited`), joined by `|`.
pub(crate) fn write_flag_names<'a>(
    f: &mut core::fmt::Formatter<'_>,
    names: impl Iterator<Item = &'a str>,
) -> core::fmt::Result {
    use core::fmt::Write;
    let mut first = true;
    for name in names {
        if !first {
            f.write_char('|')?;
        }
        first = false;
        for c in name.chars() {
            f.write_char(if c == '_' {
                '-'
            } else {
                c.to_ascii_lowercase()
            })?;
        }
    }
    if first {
        f.write_str("ok")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::string::ToString;

    /// The names logs, events.csv and telemetry carry: fixed, whatever produces them.
    #[test]
    fn status_names_are_the_logged_ones() {
        let names = [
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
        for (i, (flag, name)) in names.iter().enumerate() {
            assert_eq!(flag.0, 1 << i, "{name}");
            assert_eq!(flag.to_string(), *name);
        }
        assert_eq!(Status::OK.to_string(), "ok");
        assert!(Status::OK.is_ok() && Status::default().is_ok());
        let s = Status::TILT_LIMITED | Status::ROTOR_FAILED;
        assert_eq!(s.to_string(), "tilt-limited|rotor-failed");
        assert!(s.contains(Status::ROTOR_FAILED) && !s.contains(Status::YAW_RELAXED));
        let mut t = Status::OK;
        t.insert(Status::NUMERIC_FAULT);
        assert!(t.is_safe_command() && !s.is_safe_command());
        // a bit no flag names prints nothing for itself and is kept
        assert_eq!(Status(1 << 15 | 1 << 4).to_string(), "tilt-limited");
        assert_eq!(Status(1 << 15).0, 1 << 15);
    }
}
