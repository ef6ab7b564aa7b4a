//! Attitude with gyro bias: the explicit complementary filter of Mahony, Hamel & Pflimlin
//! ("Nonlinear complementary filters on the special orthogonal group", IEEE TAC 53(5), 2008),
//! on a unit quaternion, as PX4's `attitude_estimator_q` runs it.
//!
//! ```text
//! q_dot   = 1/2 q (x) (omega_m - b_hat + omega_c)            (quaternion kinematics, body rate)
//! omega_c = k_P omega_mes,   b_hat_dot = -k_I omega_c,       |b_hat_i| <= b_max
//! ```
//!
//! with the correction `omega_mes` (body frame) from one of two references:
//!
//! - **aided** (a position fix fused within the timeout and the attitude aligned): no
//!   accelerometer term; the position filter ([`super::position`]) estimates the tilt error from
//!   what it does to the integrated inertial acceleration and hands it over after each fused
//!   fix, with the gyro-bias error ([`AttitudeFilter::hand_over`]). A manoeuvre does not tilt the
//!   estimate (Mahony's accelerometer reference assumes no acceleration; PX4's `ATT_ACC_COMP`
//!   patches that with GNSS velocity), and the tilt and the bias are estimated at the Kalman
//!   gains of the position filter.
//! - **unaided** (no fix for the timeout, or not aligned): the plain accelerometer direction,
//!   `omega_mes = f_hat x (R_hat^T e_z)` (Mahony's `v x v_hat`), used only while
//!   `| |f| - g | < 0.1 g` (a hovering vehicle), with the alignment gain while not aligned.
//!
//! **Alignment**: `e_tilt = |f_hat x R_hat^T e_z|` (the sine of the angle between the measured
//! and the predicted gravity direction), low-passed with 1 s, is checked while the vehicle
//! hovers: above 0.1 rad the attitude is not aligned (`NOT_CONVERGED`, alignment gain, `b`
//! discarded on realignment), below 0.05 rad it is aligned again. A healthy estimate stays at
//! the tilt equivalent of the accelerometer bias, `|b_acc| / g` (0.02 rad at the 0.196 m/s^2
//! turn-on bias of PX4's Gazebo IMU; tilt and a horizontal accelerometer bias cannot be told
//! apart unless the vehicle yaws).
//!
//! **Heading** from a fix's yaw, against the estimate at the fix's time (delayed horizon): the
//! innovation `e_psi = wrap(psi_fix - psi_hat(t_fix))` rotates the estimate about the inertial
//! `z` by `min(1, k_psi dt_fix) e_psi` (`dt_fix` the time since the previous heading: the
//! effect of a continuous gain `k_psi` at any fix rate) and integrates the bias,
//! `b_hat -= k_I k_psi R_hat^T e_z e_psi dt_fix`. The first heading sets the yaw. As in PX4's
//! `attitude_estimator_q`, the bias integrates the gain-weighted correction (`k_I` multiplies
//! `omega_c`, not `omega_mes`): the PI loop `s^2 + k_P s + k_I k_P` is damped at
//! `zeta = sqrt(k_P / k_I) / 2` (0.71 with PX4's 0.2 and 0.1).
//!
//! **Why a complementary filter and not a multiplicative EKF**: a fixed cost of a few hundred
//! flops with no covariance (an MEKF of attitude and bias propagates a 6x6 covariance at the
//! control rate), almost-global stability proven for the filter itself (Mahony 2008, Thm 5.1),
//! and the flight-proven PX4 `attitude_estimator_q` with its published gains as the defaults.
//! What an MEKF would add, a tilt/accelerometer-bias split, is not observable without yaw
//! motion anyway.
//!
//! The rate output is `W(phi, theta)^-1 omega_f` with `omega_f` the first-order low-pass of the
//! bias-corrected gyro `omega_m - b_hat` ([`super::lowpass`]); `W^-1` is taken from the rotation
//! matrix entries (`c theta = sqrt(R31^2 ... )`), no trigonometry.

// Index loops over the axes read like the equations above.
#![allow(clippy::needless_range_loop)]

use super::lowpass::LowPass;
use crate::math::clamp;
use libm::{atan2f, sqrtf};

/// A unit quaternion `[w, x, y, z]`, body -> inertial.
pub type Quaternion = [f32; 4];

/// The rotation matrix `R` (body -> inertial) of a unit quaternion, rows.
pub fn rotation(q: &Quaternion) -> [[f32; 3]; 3] {
    let [w, x, y, z] = *q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// The quaternion of the ZYX Euler angles `[phi, theta, psi]`.
pub fn from_euler(e: &[f32; 3]) -> Quaternion {
    let (sr, cr) = crate::trig::sin_cos(0.5 * e[0]);
    let (sp, cp) = crate::trig::sin_cos(0.5 * e[1]);
    let (sy, cy) = crate::trig::sin_cos(0.5 * e[2]);
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// The ZYX Euler angles `[phi, theta, psi]` of a rotation matrix.
pub fn euler_of(r: &[[f32; 3]; 3]) -> [f32; 3] {
    euler_with(r, sqrtf(r[2][1] * r[2][1] + r[2][2] * r[2][2]))
}

/// [`euler_of`] with its `cos theta = sqrt(r_21^2 + r_22^2)` already at hand.
fn euler_with(r: &[[f32; 3]; 3], ct: f32) -> [f32; 3] {
    [atan2f(r[2][1], r[2][2]), atan2f(-r[2][0], ct), yaw_of(r)]
}

/// The yaw `psi` of [`euler_of`] alone (one `atan2f` instead of two and a square root).
pub fn yaw_of(r: &[[f32; 3]; 3]) -> f32 {
    atan2f(r[1][0], r[0][0])
}

/// `a (x) b`, the Hamilton product.
fn mul(a: &Quaternion, b: &Quaternion) -> Quaternion {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// `q / |q|`, or the identity when `|q|` is not usable.
fn normalised(q: &Quaternion) -> Quaternion {
    let n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    if !(n2 > 1e-12 && n2.is_finite()) {
        return [1.0, 0.0, 0.0, 0.0];
    }
    let k = 1.0 / sqrtf(n2);
    [q[0] * k, q[1] * k, q[2] * k, q[3] * k]
}

pub(crate) fn cross(a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: &[f32; 3]) -> f32 {
    sqrtf(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
}

/// `R v`.
pub(crate) fn rotate(r: &[[f32; 3]; 3], v: &[f32; 3]) -> [f32; 3] {
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

/// `R^T v`.
fn rotate_t(r: &[[f32; 3]; 3], v: &[f32; 3]) -> [f32; 3] {
    [
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    ]
}

/// `x` wrapped into `[-pi, pi]` (for |x| up to a few turns; a non-finite `x` gives 0).
pub(crate) fn wrap_pi(x: f32) -> f32 {
    use core::f32::consts::PI;
    if !x.is_finite() {
        return 0.0;
    }
    let mut y = x;
    let mut k = 0;
    while y > PI && k < 8 {
        y -= 2.0 * PI;
        k += 1;
    }
    while y < -PI && k < 16 {
        y += 2.0 * PI;
        k += 1;
    }
    clamp(y, -PI, PI)
}

/// Gains of the attitude filter (from [`super::EstimatorConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeGains {
    /// `k_P` aligned, rad/s.
    pub tilt: f32,
    /// `k_P` while not aligned, rad/s.
    pub align: f32,
    /// `k_psi`, rad/s.
    pub heading: f32,
    /// `k_I`, 1/s.
    pub bias: f32,
    /// `b_max`, rad/s.
    pub bias_max: f32,
    /// Gravity, m/s^2.
    pub gravity: f32,
}

/// The attitude filter's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeFilter {
    q: Quaternion,
    bias: [f32; 3],
    rate: LowPass<3>,
    tilt_indicator: f32,
    aligned: bool,
    heading_set: bool,
    tilt_set: bool,
    since_heading_s: f32,
}

impl AttitudeFilter {
    /// Level, yaw 0, no bias; tilt and heading not yet set (the first samples set them).
    pub fn new(cutoff_hz: f32) -> Self {
        Self {
            q: [1.0, 0.0, 0.0, 0.0],
            bias: [0.0; 3],
            rate: LowPass::new(cutoff_hz),
            tilt_indicator: 0.0,
            aligned: true,
            heading_set: false,
            tilt_set: false,
            since_heading_s: 0.0,
        }
    }

    /// Starts from the Euler angles `e` (tilt and heading taken as set, bias 0).
    pub fn initialise(&mut self, e: &[f32; 3]) {
        self.q = normalised(&from_euler(e));
        self.bias = [0.0; 3];
        self.rate.reset(&[0.0; 3]);
        self.tilt_indicator = 0.0;
        self.aligned = true;
        self.heading_set = true;
        self.tilt_set = true;
        self.since_heading_s = 0.0;
    }

    /// The quaternion.
    pub fn quaternion(&self) -> Quaternion {
        self.q
    }

    /// The gyro-bias estimate `b_hat`, rad/s.
    pub fn gyro_bias(&self) -> [f32; 3] {
        self.bias
    }

    /// True when aligned (tilt consistent with the accelerometer, or not yet checked).
    pub fn aligned(&self) -> bool {
        self.aligned && self.tilt_set
    }

    /// True once a heading was fused or given.
    pub fn heading_set(&self) -> bool {
        self.heading_set
    }

    /// Level the estimate on the accelerometer direction (first good sample), yaw kept.
    fn level_on(&mut self, f: &[f32; 3]) {
        let yaw = yaw_of(&rotation(&self.q));
        let phi = atan2f(f[1], f[2]);
        let theta = atan2f(-f[0], sqrtf(f[1] * f[1] + f[2] * f[2]));
        self.q = normalised(&from_euler(&[phi, theta, yaw]));
        self.tilt_set = true;
    }

    /// One step of `dt` with the gyro `w` and accelerometer `f` (both already checked finite and
    /// in range; `f = None` when no good specific force is available). With `aided` the tilt
    /// comes from the position filter ([`AttitudeFilter::hand_over`]) and the accelerometer only
    /// checks the alignment.
    pub fn step(
        &mut self,
        g: &AttitudeGains,
        dt: f32,
        w: &[f32; 3],
        f: Option<&[f32; 3]>,
        aided: bool,
    ) {
        self.since_heading_s += dt;
        let r = rotation(&self.q);
        let mut mes = [0.0f32; 3];
        let mut kp = 0.0;
        if let Some(f) = f {
            let fnorm = norm(f);
            if !self.tilt_set && fnorm > 0.5 * g.gravity {
                self.level_on(f);
            }
            let up = [r[2][0], r[2][1], r[2][2]]; // R^T e_z
            let hovering = fnorm > 0.0 && (fnorm - g.gravity).abs() < 0.1 * g.gravity;
            if hovering {
                let fh = [f[0] / fnorm, f[1] / fnorm, f[2] / fnorm];
                let plain = cross(&fh, &up);
                let e = norm(&plain);
                let a = dt / (1.0 + dt);
                self.tilt_indicator += a * (e - self.tilt_indicator);
                if self.aligned && self.tilt_indicator > 0.1 {
                    self.aligned = false;
                } else if !self.aligned && self.tilt_indicator < 0.05 {
                    self.aligned = true;
                }
                if !(aided && self.aligned) {
                    mes = plain;
                    kp = if self.aligned { g.tilt } else { g.align };
                }
            }
        }
        let ki = if self.aligned { g.bias } else { 0.0 };
        let mut omega = [0.0f32; 3];
        for i in 0..3 {
            let wc = kp * mes[i];
            self.bias[i] = clamp(self.bias[i] - ki * wc * dt, -g.bias_max, g.bias_max);
            omega[i] = w[i] - self.bias[i] + wc;
        }
        // q <- q (x) exp(omega dt / 2) to second order, then normalised.
        let h = [
            0.5 * omega[0] * dt,
            0.5 * omega[1] * dt,
            0.5 * omega[2] * dt,
        ];
        let dq = [
            1.0 - 0.5 * (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]),
            h[0],
            h[1],
            h[2],
        ];
        self.q = normalised(&mul(&self.q, &dq));
        let corrected = [
            w[0] - self.bias[0],
            w[1] - self.bias[1],
            w[2] - self.bias[2],
        ];
        self.rate.step(dt, &corrected);
    }

    /// The position filter's hand-over ([`super::position`]): the horizontal acceleration error
    /// `b` (m/s^2) becomes the tilt correction `R_hat <- exp(-[theta_hat]x) R_hat`,
    /// `theta_hat = e_z x b / g`, and its rate `c` (m/s^3) the gyro-bias correction
    /// `b_hat += R_hat^T (e_z x c) / g`.
    pub fn hand_over(&mut self, g: &AttitudeGains, b: &[f32; 2], c: &[f32; 2]) {
        if !self.aligned {
            return;
        }
        let th = [-b[1] / g.gravity, b[0] / g.gravity];
        let dq = [1.0, -0.5 * th[0], -0.5 * th[1], 0.0];
        self.q = normalised(&mul(&dq, &self.q));
        let r = rotation(&self.q);
        let d = rotate_t(&r, &[-c[1] / g.gravity, c[0] / g.gravity, 0.0]);
        for i in 0..3 {
            self.bias[i] = clamp(self.bias[i] + d[i], -g.bias_max, g.bias_max);
        }
    }

    /// Heading innovation against the estimate `psi_then` at the fix's time: `None` when it is
    /// outside the gate (and the gate has not been failing for longer than `reset_after_s`, after
    /// which the heading is reset to the fix), else the innovation used.
    pub fn fuse_heading(
        &mut self,
        g: &AttitudeGains,
        psi_fix: f32,
        psi_then: f32,
        gate: f32,
        reset_after_s: f32,
    ) -> Option<f32> {
        let e = wrap_pi(psi_fix - psi_then);
        let reset = !self.heading_set || self.since_heading_s > reset_after_s;
        if !reset && e.abs() > gate {
            return None;
        }
        let dtf = clamp(self.since_heading_s, 0.0, reset_after_s);
        let k = if reset {
            1.0
        } else {
            clamp(g.heading * dtf, 0.0, 1.0)
        };
        let (s, c) = crate::trig::sin_cos(0.5 * k * e);
        self.q = normalised(&mul(&[c, 0.0, 0.0, s], &self.q));
        if !reset {
            let r = rotation(&self.q);
            let up = [r[2][0], r[2][1], r[2][2]];
            for i in 0..3 {
                self.bias[i] = clamp(
                    self.bias[i] - g.bias * g.heading * up[i] * e * dtf,
                    -g.bias_max,
                    g.bias_max,
                );
            }
        }
        self.heading_set = true;
        self.since_heading_s = 0.0;
        Some(e)
    }

    /// The Euler angles and the Euler rates `W^-1 omega_f` of the filtered, bias-corrected gyro.
    pub fn output(&self) -> ([f32; 3], [f32; 3]) {
        let r = rotation(&self.q);
        let ct = sqrtf(r[2][1] * r[2][1] + r[2][2] * r[2][2]);
        let e = euler_with(&r, ct);
        let ct_safe = if ct > 1e-3 { ct } else { 1e-3 };
        let (sp, cp) = if ct > 1e-6 {
            (r[2][1] / ct, r[2][2] / ct)
        } else {
            (0.0, 1.0)
        };
        let st = -r[2][0];
        let [p, q, rr] = self.rate.value();
        let m = q * sp + rr * cp;
        let rates = [p + m * st / ct_safe, q * cp - rr * sp, m / ct_safe];
        (e, rates)
    }

    /// Restart at level and the given heading (after a numeric fault).
    pub fn reset(&mut self, cutoff_hz: f32) {
        *self = Self::new(cutoff_hz);
    }

    /// True when the state is finite.
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(&self.bias).all(|v| v.is_finite())
            && self.rate.is_finite()
            && self.tilt_indicator.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip_and_rotation_columns() {
        let e = [0.3f32, -0.4, 2.0];
        let r = rotation(&from_euler(&e));
        let back = euler_of(&r);
        for i in 0..3 {
            assert!((back[i] - e[i]).abs() < 1e-5, "{back:?}");
        }
        // Third column = R e_z of the plant's translational rows.
        let (sp, cp) = (e[0].sin(), e[0].cos());
        let (st, ct) = (e[1].sin(), e[1].cos());
        let (ss, cs) = (e[2].sin(), e[2].cos());
        let col = [cs * st * cp + ss * sp, ss * st * cp - cs * sp, ct * cp];
        for i in 0..3 {
            assert!((r[i][2] - col[i]).abs() < 1e-5);
        }
    }

    #[test]
    fn rates_are_w_inverse_of_body_rates() {
        // omega = W eta_dot for a known eta_dot; output() must give eta_dot back.
        let e = [0.2f32, -0.3, 1.0];
        let ed = [0.5f32, -0.7, 0.9];
        let (sp, cp) = (e[0].sin(), e[0].cos());
        let (st, ct) = (e[1].sin(), e[1].cos());
        let w = [
            ed[0] - st * ed[2],
            cp * ed[1] + sp * ct * ed[2],
            -sp * ed[1] + cp * ct * ed[2],
        ];
        let mut a = AttitudeFilter::new(1.0e6);
        a.initialise(&e);
        a.rate.reset(&w);
        let (_, rates) = a.output();
        for i in 0..3 {
            assert!((rates[i] - ed[i]).abs() < 1e-4, "{rates:?}");
        }
    }
}
