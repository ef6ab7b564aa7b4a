//! The f64 plant: the hexacopter with its two-link planar arm, the paper's model (1) with
//! (5)-(14), the actuator-fault form (2)-(3) applied outside (see [`crate::faults`]) and the
//! external disturbances (103) added to the accelerations as in (4).
//!
//! Typos of the published model fixed here (each also in `docs/paper-mapping.md`,
//! "Section 2: plant"):
//! - pitch row of (1): the arm-gravity term is divided by `I_yy`, not `I_xx` (paper-notes 3);
//! - `M12` of (8) carries `m2` on its middle term and `M11` is the textbook planar-arm entry
//!   `m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + I1 + I2`, `lc_i = l_i / 2` (paper-notes 4);
//! - `C` of (9) is the Christoffel-consistent matrix with `h = m2 l1 lc2 sin q2`:
//!   `C = [[-h q2_dot, -h (q1_dot + q2_dot)], [h q1_dot, 0]]`, so `M_dot - 2C` is
//!   skew-symmetric and the free arm conserves kinetic energy (paper-notes 5);
//! - `G1` of (10) has `g` on its second term (paper-notes 6);
//! - `tau_r` (12) and `C_x`, `C_z` (13)-(14) use `cos/sin(q1 + q2)` like `G`: one joint-angle
//!   convention, `q2` relative to link 1 (paper-notes 7);
//! - `tau_r` acts on the pitch row only: the arm moves in the body x-z plane (paper-notes 13);
//! - (7) prints `sin^3`, `cos^3`: read as squares, link 2 at `q1 + q2` (as the core's
//!   `model::body_inertia`, so "nominal" means the same in both).
//!
//! Paper-notes 1 and 2 concern the controller's `f(X)` (23) and `U6` (21); the plant uses
//! model (1) itself, which has `phi_dot theta_dot` and `sin(psi)` already.

use std::fmt;

/// Physical parameters of the plant (Table 3 plus the rotor limits and the joint friction (11)).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantParams {
    /// Hexacopter mass `m`, kg.
    pub m: f64,
    /// Link 1 mass `m1`, kg.
    pub m1: f64,
    /// Link 2 mass `m2`, kg.
    pub m2: f64,
    /// Hexacopter inertia about body x, kg m^2.
    pub ix: f64,
    /// Hexacopter inertia about body y, kg m^2.
    pub iy: f64,
    /// Hexacopter inertia about body z, kg m^2.
    pub iz: f64,
    /// Link 1 inertia, kg m^2.
    pub i1: f64,
    /// Link 2 inertia, kg m^2.
    pub i2: f64,
    /// Hexacopter arm length `l`, m.
    pub l: f64,
    /// Link 1 length, m.
    pub l1: f64,
    /// Link 2 length, m.
    pub l2: f64,
    /// Gravity, m/s^2.
    pub g: f64,
    /// Rotor torque gain `c_v` of (6), m.
    pub c_v: f64,
    /// Coulomb friction of each joint (11), N m.
    pub friction: f64,
    /// Lowest force one rotor can produce, N.
    pub rotor_force_min: f64,
    /// Highest force one rotor can produce, N.
    pub rotor_force_max: f64,
    /// **Ours**: yaw damping of rotor drag `k_psi`, N m s/rad: a yaw torque `-k_psi psi_dot`
    /// (see [`yaw_damping_torque`]). 0 (off, the paper's model) unless a scenario sets it.
    #[serde(default)]
    pub yaw_damping: f64,
}

/// The yaw torque of rotor drag, `-k_psi psi_dot`, N m (ours; not in the paper's model (1)).
///
/// A yawing vehicle moves each rotor sideways at `l psi_dot`; a thrusting rotor moving in its
/// plane feels a drag force roughly proportional to its thrust and that speed, `mu F_i v`
/// (rotor drag, blade flapping and induced drag: Faessler et al., "Differential flatness of
/// quadrotor dynamics subject to rotor drag", RA-L 2018; Mueller and D'Andrea's relaxed hover
/// uses the same linear yaw damping). Summed over the rotors at arm `l`:
/// `-mu T l^2 psi_dot = -k_psi psi_dot`. With `mu` of a few hundredths of a second per metre
/// and our hover thrust and arm, `k_psi` is about 0.1-0.2 N m s/rad. Without it a vehicle
/// given any yaw torque spins up without bound, which no real multirotor does.
pub fn yaw_damping_torque(p: &PlantParams, psi_dot: f64) -> f64 {
    -p.yaw_damping * psi_dot
}

impl Default for PlantParams {
    /// Table 3, the friction 0.02 N m of (11), and our rotor limits `[0, 20]` N.
    fn default() -> Self {
        Self {
            m: 3.2,
            m1: 0.2,
            m2: 0.22,
            ix: 28.7e-3,
            iy: 20.6e-3,
            iz: 20.6e-3,
            i1: 8.6e-3,
            i2: 7.8e-3,
            l: 0.35,
            l1: 0.21,
            l2: 0.21,
            g: 9.81,
            c_v: 0.06,
            friction: 0.02,
            rotor_force_min: 0.0,
            rotor_force_max: 20.0,
            yaw_damping: 0.0,
        }
    }
}

/// Names of the parameters a scenario may change at a time (Table 3 and the plant's own).
pub const PARAMETER_NAMES: &[&str] = &[
    "m",
    "m1",
    "m2",
    "ix",
    "iy",
    "iz",
    "i1",
    "i2",
    "l",
    "l1",
    "l2",
    "g",
    "c_v",
    "friction",
    "rotor_force_min",
    "rotor_force_max",
    "yaw_damping",
];

impl PlantParams {
    /// The parameter called `name` (one of [`PARAMETER_NAMES`]).
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "m" => self.m,
            "m1" => self.m1,
            "m2" => self.m2,
            "ix" => self.ix,
            "iy" => self.iy,
            "iz" => self.iz,
            "i1" => self.i1,
            "i2" => self.i2,
            "l" => self.l,
            "l1" => self.l1,
            "l2" => self.l2,
            "g" => self.g,
            "c_v" => self.c_v,
            "friction" => self.friction,
            "rotor_force_min" => self.rotor_force_min,
            "rotor_force_max" => self.rotor_force_max,
            "yaw_damping" => self.yaw_damping,
            _ => return None,
        })
    }

    /// Set the parameter called `name`; `false` when there is no such parameter.
    pub fn set(&mut self, name: &str, v: f64) -> bool {
        let slot = match name {
            "m" => &mut self.m,
            "m1" => &mut self.m1,
            "m2" => &mut self.m2,
            "ix" => &mut self.ix,
            "iy" => &mut self.iy,
            "iz" => &mut self.iz,
            "i1" => &mut self.i1,
            "i2" => &mut self.i2,
            "l" => &mut self.l,
            "l1" => &mut self.l1,
            "l2" => &mut self.l2,
            "g" => &mut self.g,
            "c_v" => &mut self.c_v,
            "friction" => &mut self.friction,
            "rotor_force_min" => &mut self.rotor_force_min,
            "rotor_force_max" => &mut self.rotor_force_max,
            "yaw_damping" => &mut self.yaw_damping,
            _ => return false,
        };
        *slot = v;
        true
    }

    /// Check that every parameter is physically possible; the error names the first that is not.
    pub fn validate(&self) -> Result<(), String> {
        for &n in PARAMETER_NAMES {
            let v = self.get(n).unwrap_or(f64::NAN);
            if !v.is_finite() {
                return Err(format!("{n}: must be finite (got {v})"));
            }
            let ok = match n {
                "friction" | "rotor_force_min" | "g" | "yaw_damping" => v >= 0.0,
                _ => v > 0.0,
            };
            if !ok {
                return Err(format!("{n}: must be positive (got {v})"));
            }
        }
        if self.rotor_force_max <= self.rotor_force_min {
            return Err(format!(
                "rotor_force_max: must exceed rotor_force_min ({} <= {})",
                self.rotor_force_max, self.rotor_force_min
            ));
        }
        Ok(())
    }

    /// Total mass `m_T` (5), kg.
    pub fn total_mass(&self) -> f64 {
        self.m + self.m1 + self.m2
    }
}

/// The plant state, the paper's `X` (16) by name, SI units, z up.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantState {
    /// `[x, y, z]`, m.
    pub position: [f64; 3],
    /// `[x_dot, y_dot, z_dot]`, m/s.
    pub velocity: [f64; 3],
    /// `[phi, theta, psi]`, rad.
    pub attitude: [f64; 3],
    /// `[phi_dot, theta_dot, psi_dot]`, rad/s.
    pub attitude_rate: [f64; 3],
    /// `[q1, q2]`, rad (`q2` relative to link 1).
    pub joint: [f64; 2],
    /// `[q1_dot, q2_dot]`, rad/s.
    pub joint_rate: [f64; 2],
}

impl PlantState {
    /// Number of scalars in the state.
    pub const LEN: usize = 16;

    /// The state as a flat vector `[pos, vel, att, att_rate, q, q_dot]`.
    pub fn to_array(&self) -> [f64; Self::LEN] {
        let mut a = [0.0; Self::LEN];
        a[0..3].copy_from_slice(&self.position);
        a[3..6].copy_from_slice(&self.velocity);
        a[6..9].copy_from_slice(&self.attitude);
        a[9..12].copy_from_slice(&self.attitude_rate);
        a[12..14].copy_from_slice(&self.joint);
        a[14..16].copy_from_slice(&self.joint_rate);
        a
    }

    /// The inverse of [`PlantState::to_array`].
    pub fn from_array(a: &[f64; Self::LEN]) -> Self {
        let mut s = Self::default();
        s.position.copy_from_slice(&a[0..3]);
        s.velocity.copy_from_slice(&a[3..6]);
        s.attitude.copy_from_slice(&a[6..9]);
        s.attitude_rate.copy_from_slice(&a[9..12]);
        s.joint.copy_from_slice(&a[12..14]);
        s.joint_rate.copy_from_slice(&a[14..16]);
        s
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// What acts on the plant during one integration interval (held constant, ZOH), after faults.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantInput {
    /// `U1f..U4f`: roll, pitch, yaw torques (N m) and total thrust (N) actually produced.
    pub u: [f64; 4],
    /// `tau_1f, tau_2f`: joint torques actually produced, N m.
    pub tau: [f64; 2],
}

/// Switches of the model used by the tests (all on for a normal run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelSwitches {
    /// Gravity on the arm (`G`) and on the vehicle.
    pub gravity: bool,
    /// Joint Coulomb friction (11).
    pub friction: bool,
    /// Ground plane at `z = 0` (the vehicle rests on it instead of falling through).
    pub ground: bool,
}

impl Default for ModelSwitches {
    fn default() -> Self {
        Self {
            gravity: true,
            friction: true,
            ground: false,
        }
    }
}

/// `sin` and `cos` of the arm's three angles `q1`, `q2`, `q1 + q2`, computed once per
/// derivative: (7)-(14) all use them (19 calls of `f64` trigonometry per evaluation before,
/// 6 `sin_cos` now, the same values bit for bit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmTrig {
    /// `sin q1`.
    pub s1: f64,
    /// `cos q1`.
    pub c1: f64,
    /// `sin q2`.
    pub s2: f64,
    /// `cos q2`.
    pub c2: f64,
    /// `sin(q1 + q2)`.
    pub s12: f64,
    /// `cos(q1 + q2)`.
    pub c12: f64,
}

impl ArmTrig {
    /// The trigonometry of the joint angles `q`.
    pub fn new(q: &[f64; 2]) -> ArmTrig {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        ArmTrig {
            s1,
            c1,
            s2,
            c2,
            s12,
            c12,
        }
    }
}

/// The arm's inertia matrix `M(q)` (8), corrected (paper-notes 4).
pub fn arm_inertia(p: &PlantParams, q: &[f64; 2]) -> [[f64; 2]; 2] {
    arm_inertia_of(p, &ArmTrig::new(q))
}

fn arm_inertia_of(p: &PlantParams, t: &ArmTrig) -> [[f64; 2]; 2] {
    let (lc1, lc2) = (p.l1 / 2.0, p.l2 / 2.0);
    let c2 = t.c2;
    let m11 =
        p.m1 * lc1 * lc1 + p.m2 * (p.l1 * p.l1 + lc2 * lc2 + 2.0 * p.l1 * lc2 * c2) + p.i1 + p.i2;
    let m12 = p.m2 * (lc2 * lc2 + p.l1 * lc2 * c2) + p.i2;
    let m22 = p.m2 * lc2 * lc2 + p.i2;
    [[m11, m12], [m12, m22]]
}

/// The arm's Coriolis/centrifugal matrix `C(q, q_dot)` (9), corrected (paper-notes 5).
pub fn arm_coriolis(p: &PlantParams, q: &[f64; 2], qd: &[f64; 2]) -> [[f64; 2]; 2] {
    arm_coriolis_of(p, &ArmTrig::new(q), qd)
}

fn arm_coriolis_of(p: &PlantParams, t: &ArmTrig, qd: &[f64; 2]) -> [[f64; 2]; 2] {
    let h = p.m2 * p.l1 * (p.l2 / 2.0) * t.s2;
    [[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]]
}

/// The arm's gravity vector `G(q)` (10), corrected (paper-notes 6).
pub fn arm_gravity(p: &PlantParams, q: &[f64; 2]) -> [f64; 2] {
    arm_gravity_of(p, &ArmTrig::new(q))
}

fn arm_gravity_of(p: &PlantParams, t: &ArmTrig) -> [f64; 2] {
    let (lc1, lc2) = (p.l1 / 2.0, p.l2 / 2.0);
    let c12 = t.c12;
    [
        (p.m1 * lc1 + p.m2 * p.l1) * p.g * t.c1 + p.m2 * lc2 * p.g * c12,
        p.m2 * lc2 * p.g * c12,
    ]
}

/// Width of the smoothed sign of the friction law, rad/s.
pub const FRICTION_SMOOTHING: f64 = 0.01;

/// Joint friction `F(q_dot)` (11), with `sign(v)` smoothed to `tanh(v / 0.01 rad/s)`.
///
/// A hard `sign` under a fixed-step integrator chatters around zero joint rate (the sign flips
/// every sub-step, a limit cycle of ~1e-3 rad/s); the smoothed law behaves like the Coulomb law
/// above 0.03 rad/s and like a stiff viscous damper (2 N m s/rad) below, which RK4 integrates
/// stably at any sub-step used here (stiffness/inertia ~ 200 1/s).
pub fn arm_friction(p: &PlantParams, qd: &[f64; 2]) -> [f64; 2] {
    [
        p.friction * (qd[0] / FRICTION_SMOOTHING).tanh(),
        p.friction * (qd[1] / FRICTION_SMOOTHING).tanh(),
    ]
}

/// Kinetic energy of the arm `q_dot^T M q_dot / 2`, J.
pub fn arm_kinetic_energy(p: &PlantParams, q: &[f64; 2], qd: &[f64; 2]) -> f64 {
    let m = arm_inertia(p, q);
    0.5 * (m[0][0] * qd[0] * qd[0] + 2.0 * m[0][1] * qd[0] * qd[1] + m[1][1] * qd[1] * qd[1])
}

/// Inertia moments `(I_xx, I_yy, I_zz)` of the vehicle with its arm (7), with squares for the
/// printed cubes and link 2 at its absolute angle `q1 + q2` (the moment of inertia of a rod at
/// angle `q` about the body axis is `m l^2 sin^2(q) / 3`; a cube could make it negative).
pub fn vehicle_inertia(p: &PlantParams, q: &[f64; 2]) -> [f64; 3] {
    vehicle_inertia_of(p, &ArmTrig::new(q))
}

fn vehicle_inertia_of(p: &PlantParams, t: &ArmTrig) -> [f64; 3] {
    let (s1, c1, s12, c12) = (t.s1, t.c1, t.s12, t.c12);
    let a1 = p.m1 * p.l1 * p.l1 / 3.0;
    let a2 = p.m2 * p.l2 * p.l2 / 3.0;
    let b = p.m2 * p.l1 * p.l1;
    [
        p.ix + a1 * s1 * s1 + a2 * s12 * s12 + b * s1 * s1,
        p.iy + a1 + a2 + b,
        p.iz + a1 * c1 * c1 + a2 * c12 * c12 + b * c1 * c1,
    ]
}

/// Reaction torque of the arm on the vehicle `tau_r` (12), with `cos(q1 + q2)` (paper-notes 7).
pub fn reaction_torque(p: &PlantParams, q: &[f64; 2], tau: &[f64; 2]) -> f64 {
    reaction_torque_of(p, &ArmTrig::new(q), tau)
}

fn reaction_torque_of(p: &PlantParams, t: &ArmTrig, tau: &[f64; 2]) -> f64 {
    tau[0] + p.m2 * p.g * (p.l1 / 2.0) * t.c1 + p.m2 * p.g * (p.l2 / 2.0) * t.c12 + tau[1]
}

/// Vertical displacement of the centre of mass `C_z` (14), with `sin(q1 + q2)` (paper-notes 7).
pub fn com_offset_z(p: &PlantParams, q: &[f64; 2]) -> f64 {
    com_offset_z_of(p, &ArmTrig::new(q))
}

fn com_offset_z_of(p: &PlantParams, t: &ArmTrig) -> f64 {
    (p.l1 * t.s1 * (p.m1 / 2.0 + p.m2) + p.m2 * (p.l2 / 2.0) * t.s12) / p.total_mass()
}

/// The forward rotor map (6): six rotor forces (N) to `U1..U4`.
pub fn rotor_forward(p: &PlantParams, f: &[f64; 6]) -> [f64; 4] {
    let k = p.l * 3f64.sqrt() / 2.0;
    [
        k * (-f[1] - f[2] + f[4] + f[5]),
        p.l / 2.0 * (2.0 * f[0] + f[1] - f[2] - 2.0 * f[3] - f[4] + f[5]),
        p.c_v * (f[0] - f[1] + f[2] - f[3] + f[4] - f[5]),
        f.iter().sum(),
    ]
}

/// Solve the 2x2 system `M a = b`; `None` when `M` is singular.
fn solve2(m: &[[f64; 2]; 2], b: &[f64; 2]) -> Option<[f64; 2]> {
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    if det.abs() < 1e-15 || !det.is_finite() {
        return None;
    }
    Some([
        (m[1][1] * b[0] - m[0][1] * b[1]) / det,
        (m[0][0] * b[1] - m[1][0] * b[0]) / det,
    ])
}

/// The arm's joint accelerations of (1) without disturbance:
/// `q_ddot = M^-1 (tau - C q_dot - G - F)`.
pub fn arm_acceleration(
    p: &PlantParams,
    sw: &ModelSwitches,
    q: &[f64; 2],
    qd: &[f64; 2],
    tau: &[f64; 2],
) -> [f64; 2] {
    arm_acceleration_of(p, sw, &ArmTrig::new(q), qd, tau)
}

fn arm_acceleration_of(
    p: &PlantParams,
    sw: &ModelSwitches,
    t: &ArmTrig,
    qd: &[f64; 2],
    tau: &[f64; 2],
) -> [f64; 2] {
    let m = arm_inertia_of(p, t);
    let c = arm_coriolis_of(p, t, qd);
    let g = if sw.gravity {
        arm_gravity_of(p, t)
    } else {
        [0.0; 2]
    };
    let f = if sw.friction {
        arm_friction(p, qd)
    } else {
        [0.0; 2]
    };
    let rhs = [
        tau[0] - (c[0][0] * qd[0] + c[0][1] * qd[1]) - g[0] - f[0],
        tau[1] - (c[1][0] * qd[0] + c[1][1] * qd[1]) - g[1] - f[1],
    ];
    solve2(&m, &rhs).unwrap_or([f64::NAN; 2])
}

/// Disturbances `d_1..d_6, d_71, d_72` added to the accelerations (4).
pub type Disturbance = [f64; 8];

/// The time derivative of the state under model (1)/(4).
pub fn derivative(
    p: &PlantParams,
    sw: &ModelSwitches,
    s: &PlantState,
    u: &PlantInput,
    d: &Disturbance,
) -> PlantState {
    let [phi, theta, psi] = s.attitude;
    let [phid, thetad, psid] = s.attitude_rate;
    let trig = ArmTrig::new(&s.joint);
    let [ixx, iyy, izz] = vehicle_inertia_of(p, &trig);
    let g = if sw.gravity { p.g } else { 0.0 };
    let mt = p.total_mass();
    let tau_r = reaction_torque_of(p, &trig, &u.tau);
    let cz = com_offset_z_of(p, &trig);
    let (sphi, cphi) = phi.sin_cos();
    let (sth, cth) = theta.sin_cos();
    let (spsi, cpsi) = psi.sin_cos();

    let phi_dd = (iyy - izz) / ixx * thetad * psid - u.u[0] / ixx + d[0];
    let theta_dd = (izz - ixx) / iyy * phid * psid + g * (p.m1 + p.m2) * cz * sth / iyy
        - (u.u[1] - tau_r) / iyy
        + d[1];
    let psi_dd =
        (ixx - iyy) / izz * phid * thetad - u.u[2] / izz + yaw_damping_torque(p, psid) / izz + d[2];
    let a = u.u[3] / mt;
    let mut z_dd = cth * cphi * a - g + d[3];
    let mut x_dd = (spsi * sphi + cpsi * sth * cphi) * a + d[4];
    let mut y_dd = (spsi * sth * cphi - cpsi * sphi) * a + d[5];
    let qa = arm_acceleration_of(p, sw, &trig, &s.joint_rate, &u.tau);
    let q_dd = [qa[0] + d[6], qa[1] + d[7]];

    let mut att_dd = [phi_dd, theta_dd, psi_dd];
    let mut vel = s.velocity;
    let mut att_rate = s.attitude_rate;
    if sw.ground && s.position[2] <= 0.0 && z_dd <= 0.0 {
        // Resting on the ground ([`rests_on_ground`]): the contact force cancels what would push the vehicle down,
        // and friction with the ground holds it in place.
        z_dd = 0.0;
        x_dd = 0.0;
        y_dd = 0.0;
        vel = [0.0; 3];
        att_dd = [0.0; 3];
        att_rate = [0.0; 3];
    }
    PlantState {
        position: vel,
        velocity: [x_dd, y_dd, z_dd],
        attitude: att_rate,
        attitude_rate: att_dd,
        joint: s.joint_rate,
        joint_rate: q_dd,
    }
}

/// The vertical acceleration `z_ddot` of (1) without the ground contact, m/s^2 ([`derivative`]
/// computes the same with the trigonometry it already has).
fn free_vertical_acceleration(
    p: &PlantParams,
    sw: &ModelSwitches,
    s: &PlantState,
    u: &PlantInput,
    d: &Disturbance,
) -> f64 {
    let g = if sw.gravity { p.g } else { 0.0 };
    // the operations of (1) in derivative's order (the same bits)
    let a = u.u[3] / p.total_mass();
    s.attitude[1].cos() * s.attitude[0].cos() * a - g + d[3]
}

/// True when the vehicle rests on the ground plane: on it (`z <= 0`) and not lifted by the
/// thrust (`z_ddot <= 0` without the contact). The contact and the friction then hold it still:
/// [`derivative`] gives it no motion, and [`rk4_step`] no velocity or angular rate either.
pub fn rests_on_ground(
    p: &PlantParams,
    sw: &ModelSwitches,
    s: &PlantState,
    u: &PlantInput,
    d: &Disturbance,
) -> bool {
    sw.ground && s.position[2] <= 0.0 && free_vertical_acceleration(p, sw, s, u, d) <= 0.0
}

/// Error of the plant integration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonFiniteState;

impl fmt::Display for NonFiniteState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("plant state became non-finite")
    }
}

/// One classical fourth-order Runge-Kutta step of length `h` with the input held (ZOH) and the
/// disturbance evaluated at the stage times by `dist(t)`.
pub fn rk4_step(
    p: &PlantParams,
    sw: &ModelSwitches,
    s: &PlantState,
    u: &PlantInput,
    t: f64,
    h: f64,
    dist: &dyn Fn(f64) -> Disturbance,
) -> PlantState {
    let x0 = s.to_array();
    let f = |x: &[f64; PlantState::LEN], tt: f64| {
        derivative(p, sw, &PlantState::from_array(x), u, &dist(tt)).to_array()
    };
    let add = |x: &[f64; PlantState::LEN], k: &[f64; PlantState::LEN], c: f64| {
        let mut y = *x;
        for (yi, ki) in y.iter_mut().zip(k) {
            *yi += c * ki;
        }
        y
    };
    let k1 = f(&x0, t);
    let k2 = f(&add(&x0, &k1, h / 2.0), t + h / 2.0);
    let k3 = f(&add(&x0, &k2, h / 2.0), t + h / 2.0);
    let k4 = f(&add(&x0, &k3, h), t + h);
    let mut x = x0;
    for i in 0..PlantState::LEN {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    let mut out = PlantState::from_array(&x);
    if sw.ground && out.position[2] < 0.0 {
        out.position[2] = 0.0;
        out.velocity[2] = out.velocity[2].max(0.0);
    }
    // At rest on the ground the vehicle does not move, and its state says so: without this the
    // velocity and the angular rates it touched down with stayed in the state (the derivative
    // holds the position and attitude still, not the rates), and the simulated gyro read the
    // touchdown's rate for as long as the vehicle stood there (0.6 rad/s after a landing on the
    // real actuators: the estimate's tilt walked 0.7 rad within 4 s of the disarm).
    if rests_on_ground(p, sw, &out, u, &dist(t + h)) {
        out.velocity = [0.0; 3];
        out.attitude_rate = [0.0; 3];
    }
    out
}

/// The thrust that holds the vehicle still at attitude zero: `m_T g`, N.
pub fn hover_thrust(p: &PlantParams) -> f64 {
    p.total_mass() * p.g
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn no_dist(_: f64) -> Disturbance {
        [0.0; 8]
    }

    #[test]
    fn free_arm_conserves_kinetic_energy() {
        let p = PlantParams::default();
        let sw = ModelSwitches {
            gravity: false,
            friction: false,
            ground: false,
        };
        let mut s = PlantState {
            joint: [0.3, -0.7],
            joint_rate: [2.0, -3.0],
            ..Default::default()
        };
        let e0 = arm_kinetic_energy(&p, &s.joint, &s.joint_rate);
        let h = 1e-3;
        let mut worst: f64 = 0.0;
        for k in 0..10_000 {
            s = rk4_step(
                &p,
                &sw,
                &s,
                &PlantInput::default(),
                k as f64 * h,
                h,
                &no_dist,
            );
            let e = arm_kinetic_energy(&p, &s.joint, &s.joint_rate);
            worst = worst.max(((e - e0) / e0).abs());
        }
        // RK4 at h = 1 ms on a motion with rates of a few rad/s: relative drift ~ 1e-10.
        assert!(worst < 1e-8, "relative kinetic-energy drift {worst:e}");
        // The joints really moved (q2 changed by many radians).
        assert!((s.joint[1] + 0.7).abs() > 1.0);
    }

    #[test]
    fn published_coriolis_would_not_conserve_energy() {
        // The check above can fail: with the published C21 sign the energy drifts.
        let p = PlantParams::default();
        let (q, qd): ([f64; 2], [f64; 2]) = ([0.3, -0.7], [2.0, -3.0]);
        let h = p.m2 * p.l1 * (p.l2 / 2.0) * q[1].sin();
        let c_pub = [[-h * qd[1], -h * (qd[0] + qd[1])], [-h * qd[0], 0.0]];
        let m = arm_inertia(&p, &q);
        let rhs = [
            -(c_pub[0][0] * qd[0] + c_pub[0][1] * qd[1]),
            -(c_pub[1][0] * qd[0] + c_pub[1][1] * qd[1]),
        ];
        let qdd = solve2(&m, &rhs).unwrap();
        // dE/dt = qd^T M qdd + qd^T Mdot qd / 2
        let mdot12 = -h * qd[1];
        let mdot11 = -2.0 * h * qd[1];
        let de = qd[0] * (m[0][0] * qdd[0] + m[0][1] * qdd[1])
            + qd[1] * (m[1][0] * qdd[0] + m[1][1] * qdd[1])
            + 0.5 * (mdot11 * qd[0] * qd[0] + 2.0 * mdot12 * qd[0] * qd[1]);
        assert!(de.abs() > 1e-3, "published model: dE/dt = {de}");
    }

    #[test]
    fn m_dot_minus_2c_is_skew_symmetric() {
        let p = PlantParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..1000 {
            let q = [rng.random_range(-3.2..3.2), rng.random_range(-3.2..3.2)];
            let qd = [rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0)];
            // M_dot by central difference along q_dot.
            let e = 1e-6;
            let mp = arm_inertia(&p, &[q[0] + e * qd[0], q[1] + e * qd[1]]);
            let mm = arm_inertia(&p, &[q[0] - e * qd[0], q[1] - e * qd[1]]);
            let c = arm_coriolis(&p, &q, &qd);
            let mut n = [[0.0; 2]; 2];
            for i in 0..2 {
                for j in 0..2 {
                    n[i][j] = (mp[i][j] - mm[i][j]) / (2.0 * e) - 2.0 * c[i][j];
                }
            }
            let scale = 1e-6 * (1.0 + qd[0].abs() + qd[1].abs());
            assert!(n[0][0].abs() < scale && n[1][1].abs() < scale, "{n:?}");
            assert!((n[0][1] + n[1][0]).abs() < scale, "{n:?}");
        }
    }

    #[test]
    fn inertia_matrix_is_positive_definite() {
        let p = PlantParams::default();
        for k in 0..100 {
            let q = [0.0, -3.2 + 0.064 * k as f64];
            let m = arm_inertia(&p, &q);
            assert!(m[0][0] > 0.0 && m[0][0] * m[1][1] - m[0][1] * m[1][0] > 0.0);
        }
    }

    #[test]
    fn hover_trim_holds_still() {
        let p = PlantParams::default();
        let sw = ModelSwitches::default();
        // Arm hanging straight down (q1 = -pi/2, q2 = 0): G = 0, no torque needed.
        let s0 = PlantState {
            position: [0.0, 0.0, 1.0],
            joint: [-std::f64::consts::FRAC_PI_2, 0.0],
            ..Default::default()
        };
        let g = arm_gravity(&p, &s0.joint);
        assert!(g[0].abs() < 1e-12 && g[1].abs() < 1e-12);
        // Pitch: tau_r = 0 here, C_z sin(theta) = 0 at theta = 0.
        let u = PlantInput {
            u: [0.0, 0.0, 0.0, hover_thrust(&p)],
            tau: [0.0; 2],
        };
        let mut s = s0;
        for k in 0..1000 {
            s = rk4_step(&p, &sw, &s, &u, k as f64 * 1e-3, 1e-3, &no_dist);
        }
        for (a, b) in s.to_array().iter().zip(s0.to_array().iter()) {
            assert!((a - b).abs() < 1e-9, "{s:?}");
        }
        // Six equal rotor forces give exactly U = [0, 0, 0, 6 F].
        let f = hover_thrust(&p) / 6.0;
        let uf = rotor_forward(&p, &[f; 6]);
        assert!(uf[0].abs() < 1e-12 && uf[1].abs() < 1e-12 && uf[2].abs() < 1e-12);
        assert!((uf[3] - hover_thrust(&p)).abs() < 1e-9);
    }

    #[test]
    fn thrust_tilt_accelerates_the_right_way() {
        let p = PlantParams::default();
        let sw = ModelSwitches::default();
        let s = PlantState {
            attitude: [0.0, 0.1, 0.0],
            ..Default::default()
        };
        let u = PlantInput {
            u: [0.0, 0.0, 0.0, hover_thrust(&p)],
            tau: [0.0; 2],
        };
        let d = derivative(&p, &sw, &s, &u, &[0.0; 8]);
        assert!(d.velocity[0] > 0.9 && d.velocity[0] < 1.0); // g tan(0.1) ~ 0.98
        assert!(d.velocity[1].abs() < 1e-12);
        // Positive U1 gives negative roll acceleration (the sign of (1)).
        let u1 = PlantInput {
            u: [0.1, 0.0, 0.0, 0.0],
            tau: [0.0; 2],
        };
        let d1 = derivative(&p, &sw, &PlantState::default(), &u1, &[0.0; 8]);
        assert!(d1.attitude_rate[0] < 0.0);
    }

    /// The rotor-drag damping brakes a spinning vehicle at `k_psi / I_zz` (exponential decay)
    /// and is absent by default.
    #[test]
    fn yaw_damping_brakes_a_spin_at_its_rate() {
        let mut p = PlantParams::default();
        let sw = ModelSwitches {
            gravity: false,
            ..Default::default()
        };
        let s0 = PlantState {
            attitude_rate: [0.0, 0.0, 5.0],
            joint: [-std::f64::consts::FRAC_PI_2, 0.0],
            ..Default::default()
        };
        let spin = |p: &PlantParams| {
            let mut s = s0;
            for k in 0..1000 {
                s = rk4_step(
                    p,
                    &sw,
                    &s,
                    &PlantInput::default(),
                    k as f64 * 1e-3,
                    1e-3,
                    &no_dist,
                );
            }
            s.attitude_rate[2]
        };
        assert!((spin(&p) - 5.0).abs() < 1e-9, "no damping by default");
        p.yaw_damping = 0.15;
        let izz = vehicle_inertia(&p, &s0.joint)[2];
        let want = 5.0 * (-0.15 / izz * 1.0).exp();
        let got = spin(&p);
        assert!((got - want).abs() < 1e-6 * 5.0, "{got} vs {want}");
        assert!(PlantParams {
            yaw_damping: -0.1,
            ..PlantParams::default()
        }
        .validate()
        .unwrap_err()
        .contains("yaw_damping"));
    }

    #[test]
    fn ground_plane_holds_a_disarmed_vehicle() {
        let p = PlantParams::default();
        let sw = ModelSwitches {
            ground: true,
            ..Default::default()
        };
        // `steps` RK4 steps of 1 ms with no input from `s`
        let rest = |mut s: PlantState, steps: u32| {
            for k in 0..steps {
                s = rk4_step(
                    &p,
                    &sw,
                    &s,
                    &PlantInput::default(),
                    f64::from(k) * 1e-3,
                    1e-3,
                    &no_dist,
                );
            }
            s
        };
        let mut s = rest(PlantState::default(), 1000);
        assert_eq!(s.position, [0.0; 3]);
        assert_eq!(s.velocity[2], 0.0);
        // A touchdown with a horizontal velocity and angular rates: at rest, the state has
        // neither (the IMU reads its rates off the state).
        let landing = rest(
            PlantState {
                position: [0.0, 0.0, 0.001],
                velocity: [0.3, -0.2, -0.4],
                attitude_rate: [0.6, -0.5, 0.1],
                ..Default::default()
            },
            20,
        );
        assert_eq!(landing.position[2], 0.0);
        assert_eq!(landing.velocity, [0.0; 3]);
        assert_eq!(landing.attitude_rate, [0.0; 3]);
        // Thrust above weight lifts it off.
        let u = PlantInput {
            u: [0.0, 0.0, 0.0, 1.2 * hover_thrust(&p)],
            tau: [0.0; 2],
        };
        for k in 0..1000 {
            s = rk4_step(&p, &sw, &s, &u, k as f64 * 1e-3, 1e-3, &no_dist);
        }
        assert!(s.position[2] > 0.5);
    }
}
