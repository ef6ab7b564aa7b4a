//! Virtual controls of the x/y loops and the attitude references they define.
//!
//! Implements (20)-(22): the x and y loops produce `U5 = s(psi)s(phi) + c(psi)s(theta)c(phi)`
//! and `U6 = s(psi)s(theta)c(phi) - c(psi)s(phi)` (with `s(psi)` in (21), paper-notes item 2),
//! and (22) turns them into `phi_d = asin(U5 s(psi) - U6 c(psi))`,
//! `theta_d = asin((U5 c(psi) + U6 s(psi)) / c(phi_d))`.
//!
//! Two things the paper leaves out (paper-notes item 12), both ours:
//! - **Tilt limit.** `U5^2 + U6^2 = 1 - cos^2(phi) cos^2(theta) = sin^2(tilt)`, so limiting the
//!   norm of `(U5, U6)` to `sin(tilt_max)` limits the tilt of the thrust vector (direction
//!   kept) and keeps both `asin` arguments inside `[-1, 1]`.
//! - **Command filter.** The attitude loops need `phi_d_dot`, `phi_d_ddot`. A critically
//!   damped second-order filter `a = w^2 (raw - x) - 2 zeta w v` gives a smooth `phi_d` with
//!   both derivatives and no numerical differentiation of a noisy signal. Discretised with
//!   semi-implicit Euler; the frequency is capped at `0.5/dt` so the filter stays stable at any
//!   sampling.

use crate::trig::{cos, sin, sin_cos};
use libm::{asinf, sqrtf};

/// Attitude references from the virtual controls.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TiltCommand {
    /// `U5, U6` after the tilt limit.
    pub u_virtual: [f32; 2],
    /// `phi_d, theta_d` of (22), rad.
    pub attitude: [f32; 2],
    /// True when the tilt limit scaled `(U5, U6)` down.
    pub limited: bool,
}

/// (22) with the tilt limit `tilt_max` (rad, in `(0, pi/2)`).
pub fn attitude_from_virtual(u5: f32, u6: f32, psi: f32, tilt_max: f32) -> TiltCommand {
    attitude_from_virtual_sc(u5, u6, sin_cos(psi), tilt_max)
}

/// [`attitude_from_virtual`] with `(sin psi, cos psi)` already computed (the controller has
/// them from [`crate::model::NominalModel::attitude`]): the same bits.
pub fn attitude_from_virtual_sc(
    u5: f32,
    u6: f32,
    (sp, cp): (f32, f32),
    tilt_max: f32,
) -> TiltCommand {
    let lim = sin(tilt_max.clamp(0.0, 1.5));
    let n = sqrtf(u5 * u5 + u6 * u6);
    let (mut a, mut b, limited) = if n > lim && n > 0.0 {
        (u5 * lim / n, u6 * lim / n, true)
    } else {
        (u5, u6, false)
    };
    if !a.is_finite() || !b.is_finite() {
        a = 0.0;
        b = 0.0;
    }
    let phi_d = asinf((a * sp - b * cp).clamp(-1.0, 1.0));
    let c = cos(phi_d).max(1e-3);
    let theta_d = asinf(((a * cp + b * sp) / c).clamp(-1.0, 1.0));
    TiltCommand {
        u_virtual: [a, b],
        attitude: [phi_d, theta_d],
        limited,
    }
}

/// `U5, U6` (20)-(21) produced by an attitude `phi, theta, psi`.
pub fn virtual_from_attitude(phi: f32, theta: f32, psi: f32) -> [f32; 2] {
    virtual_from_attitude_sc(&[sin_cos(phi), sin_cos(theta), sin_cos(psi)])
}

/// [`virtual_from_attitude`] from `(sin, cos)` of `phi`, `theta`, `psi` (as in
/// [`crate::model::NominalModel::attitude`]): the same bits.
pub fn virtual_from_attitude_sc(sc: &[(f32, f32); 3]) -> [f32; 2] {
    let [(sf, cf), (st, _), (sp, cp)] = *sc;
    [sp * sf + cp * st * cf, sp * st * cf - cp * sf]
}

/// A second-order command filter: value, first and second derivative of a smoothed signal.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandFilter {
    x: f32,
    v: f32,
    a: f32,
    started: bool,
}

impl CommandFilter {
    /// Feeds `raw` for a step of `dt` seconds; returns `(x, x_dot, x_ddot)`. The first call
    /// starts the filter at `raw` at rest.
    pub fn step(&mut self, dt: f32, raw: f32, omega: f32, zeta: f32) -> (f32, f32, f32) {
        if !self.started {
            self.x = raw;
            self.v = 0.0;
            self.a = 0.0;
            self.started = true;
            return (self.x, 0.0, 0.0);
        }
        let w = omega.min(0.5 / dt);
        self.a = w * w * (raw - self.x) - 2.0 * zeta * w * self.v;
        self.v += dt * self.a;
        self.x += dt * self.v;
        (self.x, self.v, self.a)
    }

    /// The current output without a new input.
    pub fn output(&self) -> (f32, f32, f32) {
        (self.x, self.v, self.a)
    }

    /// Forgets the state (the next call restarts at its input).
    pub fn reset(&mut self) {
        *self = CommandFilter::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_through_22() {
        for i in 0..40 {
            let phi = -0.3 + 0.015 * i as f32;
            let theta = 0.25 - 0.012 * i as f32;
            let psi = -3.0 + 0.15 * i as f32;
            let [u5, u6] = virtual_from_attitude(phi, theta, psi);
            let t = attitude_from_virtual(u5, u6, psi, 1.0);
            assert!(!t.limited);
            assert!((t.attitude[0] - phi).abs() < 1e-4, "{i}: {t:?}");
            assert!((t.attitude[1] - theta).abs() < 1e-4, "{i}: {t:?}");
        }
    }

    #[test]
    fn tilt_limit_keeps_direction_and_bounds_tilt() {
        let t = attitude_from_virtual(3.0, -4.0, 0.7, 0.35);
        assert!(t.limited);
        let tilt = libm::acosf(libm::cosf(t.attitude[0]) * libm::cosf(t.attitude[1]));
        assert!((tilt - 0.35).abs() < 1e-4, "{tilt}");
        assert!((t.u_virtual[0] / t.u_virtual[1] - (3.0 / -4.0)).abs() < 1e-5);
        let t = attitude_from_virtual(f32::NAN, 0.0, 0.0, 0.35);
        assert_eq!(t.attitude, [0.0, 0.0]);
    }

    #[test]
    fn filter_converges_without_overshoot() {
        let mut f = CommandFilter::default();
        f.step(0.01, 0.0, 15.0, 1.0);
        let mut max = 0.0f32;
        for _ in 0..300 {
            let (x, _, _) = f.step(0.01, 0.2, 15.0, 1.0);
            max = max.max(x);
        }
        let (x, v, a) = f.output();
        assert!((x - 0.2).abs() < 1e-4 && v.abs() < 1e-3 && a.abs() < 1e-2);
        assert!(max <= 0.2 + 1e-4, "overshoot {max}");
    }
}
