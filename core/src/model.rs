//! The nominal model of the hexacopter and arm, in `f32`, as the controller sees it.
//!
//! Implements (1) in the channel form (23): `x_ddot_m = f_m(X) + g_m(X) U_m` for
//! `m = 1..6` and `q_ddot = f_7(q, q_dot) + M^-1(q) tau` for the arm, with (5), (7)-(14).
//! The paper's printed model has typos (paper-notes items 1-7 and 13); the decisions below
//! are the ones the simulator's plant uses too, so "nominal" means "the plant without faults,
//! disturbances and parameter changes":
//!
//! | item | printed | used here | why |
//! |---|---|---|---|
//! | 1 | `f_3` of (23) uses `x1*x4` | `phi_dot*theta_dot` (`x2*x4`) | model (1) |
//! | 2 | `sin(x2)` in the y row and (21) | `sin(psi)` (`x5`) | model (1) |
//! | 3 | pitch arm-gravity term over `I_xx` | over `I_yy` | pitch axis inertia |
//! | 4 | `M11`, `M12` of (8) | textbook planar 2-link arm, `lc_i = l_i/2` | dimension check, energy |
//! | 5 | `C21 = -h q1_dot`, factor `l1*l2` | `C21 = +h q1_dot`, `h = -m2 l1 lc2 sin q2` | `M_dot - 2C` skew |
//! | 6 | `G1` second term without `g` | `m2 lc2 g cos(q1+q2)` | dimension check |
//! | 7 | `cos(q1-q2)` in (12)-(14) | `q1 + q2` everywhere (relative joint angle) | one convention, as in `G` |
//! | 13 | `tau_r` in roll and pitch rows | pitch row only | arm moves in the body x-z plane |
//!
//! Also: (7) prints `sin^3`, `cos^3`; we read them as squares (the moment of inertia of a rod
//! about an axis at angle `q` is `m l^2 sin^2(q) / 3`), with link 2 at its absolute angle
//! `q1 + q2` (item 7's convention). The reaction torque (12) is kept as printed otherwise
//! (including its `m2 g l1/2 cos q1` term).
//!
//! The friction (11) `0.02 sign(q_dot)` is part of `f_7`; `sign(0) = 0`.

use crate::params::PhysicalParams;
use crate::signals::Measurement;
use crate::trig::sin_cos;

/// A 2x2 matrix, row-major.
pub type Mat2 = [[f32; 2]; 2];

/// `sign(x)` with `sign(0) = 0` (and 0 for NaN).
pub fn sign(x: f32) -> f32 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// `sin`/`cos` of the joint angles `q1`, `q2` and of link 2's absolute angle `q1 + q2`,
/// computed once ([`crate::trig::sin_cos`]) and shared by every arm term of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTrig {
    /// `sin q1`.
    pub s1: f32,
    /// `cos q1`.
    pub c1: f32,
    /// `sin q2`.
    pub s2: f32,
    /// `cos q2`.
    pub c2: f32,
    /// `sin(q1 + q2)`.
    pub s12: f32,
    /// `cos(q1 + q2)`.
    pub c12: f32,
}

impl JointTrig {
    /// The three angles' `sin` and `cos` at `q`.
    pub fn new(q: [f32; 2]) -> JointTrig {
        let (s1, c1) = sin_cos(q[0]);
        let (s2, c2) = sin_cos(q[1]);
        let (s12, c12) = sin_cos(q[0] + q[1]);
        JointTrig {
            s1,
            c1,
            s2,
            c2,
            s12,
            c12,
        }
    }
}

/// Hexacopter-plus-arm inertias `[I_xx, I_yy, I_zz]` of (7) at joint angles `q`, kg m^2
/// (squares instead of the printed cubes, link 2 at `q1 + q2`).
pub fn body_inertia(p: &PhysicalParams, q: [f32; 2]) -> [f32; 3] {
    body_inertia_t(p, &JointTrig::new(q))
}

fn body_inertia_t(p: &PhysicalParams, t: &JointTrig) -> [f32; 3] {
    let (s1, c1, s12, c12) = (t.s1, t.c1, t.s12, t.c12);
    let a1 = p.m1 * p.l1 * p.l1 / 3.0;
    let a2 = p.m2 * p.l2 * p.l2 / 3.0;
    let a3 = p.m2 * p.l1 * p.l1;
    [
        p.ix + a1 * s1 * s1 + a2 * s12 * s12 + a3 * s1 * s1,
        p.iy + a1 + a2 + a3,
        p.iz + a1 * c1 * c1 + a2 * c12 * c12 + a3 * c1 * c1,
    ]
}

/// Arm inertia matrix `M(q)` of (8), textbook planar two-link form (item 4).
pub fn mass_matrix(p: &PhysicalParams, q: [f32; 2]) -> Mat2 {
    mass_matrix_t(p, &JointTrig::new(q))
}

fn mass_matrix_t(p: &PhysicalParams, t: &JointTrig) -> Mat2 {
    let lc1 = 0.5 * p.l1;
    let lc2 = 0.5 * p.l2;
    let c2 = t.c2;
    let m11 =
        p.m1 * lc1 * lc1 + p.m2 * (p.l1 * p.l1 + lc2 * lc2 + 2.0 * p.l1 * lc2 * c2) + p.i1 + p.i2;
    let m12 = p.m2 * (lc2 * lc2 + p.l1 * lc2 * c2) + p.i2;
    let m22 = p.m2 * lc2 * lc2 + p.i2;
    [[m11, m12], [m12, m22]]
}

/// Coriolis/centrifugal matrix `C(q, q_dot)` of (9), textbook form (item 5):
/// `h = -m2 l1 lc2 sin q2`, `C = [[h q2_dot, h (q1_dot + q2_dot)], [-h q1_dot, 0]]`.
pub fn coriolis(p: &PhysicalParams, q: [f32; 2], qd: [f32; 2]) -> Mat2 {
    coriolis_t(p, &JointTrig::new(q), qd)
}

fn coriolis_t(p: &PhysicalParams, t: &JointTrig, qd: [f32; 2]) -> Mat2 {
    let h = -p.m2 * p.l1 * 0.5 * p.l2 * t.s2;
    [[h * qd[1], h * (qd[0] + qd[1])], [-h * qd[0], 0.0]]
}

/// Gravity vector `G(q)` of (10) with the missing `g` restored (item 6).
pub fn gravity(p: &PhysicalParams, q: [f32; 2]) -> [f32; 2] {
    gravity_t(p, &JointTrig::new(q))
}

fn gravity_t(p: &PhysicalParams, t: &JointTrig) -> [f32; 2] {
    let lc1 = 0.5 * p.l1;
    let lc2 = 0.5 * p.l2;
    [
        (p.m1 * lc1 + p.m2 * p.l1) * p.g * t.c1 + p.m2 * lc2 * p.g * t.c12,
        p.m2 * lc2 * p.g * t.c12,
    ]
}

/// Joint friction `F(q_dot)` of (11).
pub fn friction(p: &PhysicalParams, qd: [f32; 2]) -> [f32; 2] {
    [p.friction * sign(qd[0]), p.friction * sign(qd[1])]
}

/// Reaction torque `tau_r` of the arm on the hexacopter (12), with `q1 + q2` (item 7).
pub fn reaction_torque(p: &PhysicalParams, q: [f32; 2], tau: [f32; 2]) -> f32 {
    reaction_torque_t(p, &JointTrig::new(q), tau)
}

fn reaction_torque_t(p: &PhysicalParams, t: &JointTrig, tau: [f32; 2]) -> f32 {
    tau[0] + p.m2 * p.g * 0.5 * p.l1 * t.c1 + p.m2 * p.g * 0.5 * p.l2 * t.c12 + tau[1]
}

/// Centre-of-mass displacement `[C_x, C_z]` of (13)-(14) with `q1 + q2` (item 7), m.
pub fn com_offset(p: &PhysicalParams, q: [f32; 2]) -> [f32; 2] {
    com_offset_t(p, &JointTrig::new(q))
}

fn com_offset_t(p: &PhysicalParams, t: &JointTrig) -> [f32; 2] {
    let mt = p.total_mass();
    let a = 0.5 * p.m1 + p.m2;
    let b = p.m2 * 0.5 * p.l2;
    [
        (p.l1 * t.c1 * a + b * t.c12) / mt,
        (p.l1 * t.s1 * a + b * t.s12) / mt,
    ]
}

/// Inverse of a 2x2 matrix, `None` when `|det| <= det_floor` or not finite.
pub fn inverse2(a: &Mat2, det_floor: f32) -> Option<Mat2> {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if !det.is_finite() || libm::fabsf(det) <= det_floor {
        return None;
    }
    let r = 1.0 / det;
    Some([[a[1][1] * r, -a[0][1] * r], [-a[1][0] * r, a[0][0] * r]])
}

/// `a * v` for a 2x2 matrix.
pub fn mul2(a: &Mat2, v: [f32; 2]) -> [f32; 2] {
    [
        a[0][0] * v[0] + a[0][1] * v[1],
        a[1][0] * v[0] + a[1][1] * v[1],
    ]
}

/// The nominal channel model (23) at one state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NominalModel {
    /// Drift terms `f_1..f_6`: `phi, theta, psi` in rad/s^2, `z, x, y` in m/s^2.
    /// `f_5 = f_6 = 0`.
    pub f: [f32; 6],
    /// Input gains `g_1..g_4` (`g_1..g_3 = -1/I`, `g_4 = cos(phi)cos(theta)/m_T`); `g_5`,
    /// `g_6 = U4/m_T` depend on the thrust and are filled by [`NominalModel::set_thrust`].
    pub g: [f32; 6],
    /// Arm drift `f_7 = M^-1 (-C q_dot - G - F)`, rad/s^2.
    pub f7: [f32; 2],
    /// Arm input gain `B = M^-1(q)`, 1/(kg m^2).
    pub b: Mat2,
    /// Arm inertia matrix `M(q)`.
    pub mass: Mat2,
    /// `(sin, cos)` of `phi`, `theta`, `psi` at the measurement, for the other attitude terms
    /// of the step ((20)-(22)), so each angle's trigonometry is computed once.
    pub attitude: [(f32, f32); 3],
}

impl NominalModel {
    /// Evaluates the nominal model at measurement `x`, with `tau` the arm torque the reaction
    /// torque (12) is computed from (the previous step's command: the current one is not known
    /// yet when the attitude loops run).
    pub fn at(p: &PhysicalParams, x: &Measurement, tau: [f32; 2]) -> NominalModel {
        let [phi, theta, psi] = x.attitude;
        let [dphi, dtheta, dpsi] = x.attitude_rate;
        let qd = x.joint_rate;
        // Each angle's sin and cos once per step.
        let jt = JointTrig::new(x.joint);
        let attitude = [sin_cos(phi), sin_cos(theta), sin_cos(psi)];
        let [ixx, iyy, izz] = body_inertia_t(p, &jt);
        let mt = p.total_mass();
        let tau_r = reaction_torque_t(p, &jt, tau);
        let cz = com_offset_t(p, &jt)[1];
        let f1 = (iyy - izz) / ixx * dtheta * dpsi;
        let f2 = (izz - ixx) / iyy * dphi * dpsi
            + p.g * (p.m1 + p.m2) * cz * attitude[1].0 / iyy
            + tau_r / iyy;
        let f3 = (ixx - iyy) / izz * dphi * dtheta;
        let mass = mass_matrix_t(p, &jt);
        // M is symmetric positive definite for any physical parameters; the floor only guards
        // against a configuration with zero link inertias and masses.
        let b = inverse2(&mass, 1e-12).unwrap_or([[0.0; 2]; 2]);
        let c = coriolis_t(p, &jt, qd);
        let cq = mul2(&c, qd);
        let gq = gravity_t(p, &jt);
        let fr = friction(p, qd);
        let f7 = mul2(&b, [-cq[0] - gq[0] - fr[0], -cq[1] - gq[1] - fr[1]]);
        NominalModel {
            f: [f1, f2, f3, -p.g, 0.0, 0.0],
            g: [
                -1.0 / ixx,
                -1.0 / iyy,
                -1.0 / izz,
                attitude[0].1 * attitude[1].1 / mt,
                0.0,
                0.0,
            ],
            f7,
            b,
            mass,
            attitude,
        }
    }

    /// Fills `g_5 = g_6 = U4 / m_T` (23) for thrust `u4`, N.
    pub fn set_thrust(&mut self, p: &PhysicalParams, u4: f32) {
        let g = u4 / p.total_mass();
        self.g[4] = g;
        self.g[5] = g;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> PhysicalParams {
        PhysicalParams::default()
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        for i in 0..50 {
            let q = [i as f32 * 0.3 - 7.0, i as f32 * 0.17 - 4.0];
            let m = mass_matrix(&p(), q);
            assert_eq!(m[0][1], m[1][0]);
            assert!(m[0][0] > 0.0 && m[0][0] * m[1][1] - m[0][1] * m[1][0] > 0.0);
        }
    }

    #[test]
    fn m_dot_minus_2c_is_skew_symmetric() {
        // d/dt M along (q, qd) by central differences, then N = M_dot - 2C must be skew.
        let pp = p();
        for i in 0..20 {
            let q = [0.3 * i as f32 - 2.0, 0.21 * i as f32 - 1.5];
            let qd = [0.7 - 0.05 * i as f32, -0.4 + 0.09 * i as f32];
            let h = 1e-3;
            let mp = mass_matrix(&pp, [q[0] + h * qd[0], q[1] + h * qd[1]]);
            let mm = mass_matrix(&pp, [q[0] - h * qd[0], q[1] - h * qd[1]]);
            let c = coriolis(&pp, q, qd);
            let mut n = [[0.0f32; 2]; 2];
            for r in 0..2 {
                for k in 0..2 {
                    n[r][k] = (mp[r][k] - mm[r][k]) / (2.0 * h) - 2.0 * c[r][k];
                }
            }
            assert!(n[0][0].abs() < 1e-4 && n[1][1].abs() < 1e-4, "{n:?}");
            assert!((n[0][1] + n[1][0]).abs() < 1e-4, "{n:?}");
        }
    }

    #[test]
    fn hover_model_matches_gravity() {
        let pp = p();
        let x = Measurement::default();
        let m = NominalModel::at(&pp, &x, [0.0; 2]);
        assert_eq!(m.f[3], -9.81);
        let mt = pp.total_mass();
        assert!((m.g[3] - 1.0 / mt).abs() < 1e-7);
        assert!(m.g[0] < 0.0 && m.g[1] < 0.0 && m.g[2] < 0.0);
        // B = M^-1
        let prod = [
            [
                m.mass[0][0] * m.b[0][0] + m.mass[0][1] * m.b[1][0],
                m.mass[0][0] * m.b[0][1] + m.mass[0][1] * m.b[1][1],
            ],
            [
                m.mass[1][0] * m.b[0][0] + m.mass[1][1] * m.b[1][0],
                m.mass[1][0] * m.b[0][1] + m.mass[1][1] * m.b[1][1],
            ],
        ];
        assert!((prod[0][0] - 1.0).abs() < 1e-4 && prod[0][1].abs() < 1e-4);
        assert!(prod[1][0].abs() < 1e-4 && (prod[1][1] - 1.0).abs() < 1e-4);
    }

    #[test]
    fn inverse2_refuses_singular() {
        assert!(inverse2(&[[1.0, 2.0], [2.0, 4.0]], 1e-6).is_none());
        assert!(inverse2(&[[f32::NAN, 0.0], [0.0, 1.0]], 1e-6).is_none());
        let i = inverse2(&[[2.0, 0.0], [0.0, 4.0]], 1e-6).unwrap();
        assert_eq!(i, [[0.5, 0.0], [0.0, 0.25]]);
    }
}
