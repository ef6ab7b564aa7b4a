//! Tracking errors and sliding surfaces.
//!
//! Implements (28)-(29), `e = x_d - x`, `e_dot = x_d_dot - x_dot`, and the surfaces (30)-(31),
//! `s = e_dot + lambda e`, one scalar channel at a time (the arm's `lambda_13` is diagonal, so
//! (31) is two scalar channels). Also the switching functions that replace `sign(s)` and the
//! boundary-layer distance the adaptive laws use (contribution (2) of the paper).

use crate::params::Switching;
use libm::fabsf;

/// Errors and sliding variable of one channel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlidingState {
    /// Tracking error `e = x_d - x` (28).
    pub e: f32,
    /// Its derivative `e_dot = x_d_dot - x_dot` (29).
    pub e_dot: f32,
    /// Sliding variable `s = e_dot + lambda e` (30)/(31).
    pub s: f32,
}

/// A sliding surface (30) with slope `lambda > 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingSurface {
    /// Slope `lambda`, 1/s.
    pub lambda: f32,
}

impl SlidingSurface {
    /// Errors and `s` for state `(x, x_dot)` and reference `(x_d, x_d_dot)`.
    pub fn eval(&self, x: f32, x_dot: f32, x_d: f32, x_d_dot: f32) -> SlidingState {
        self.eval_error(x_d - x, x_d_dot - x_dot)
    }

    /// Same as [`SlidingSurface::eval`] from an already computed error (used for yaw, whose
    /// error is wrapped to `[-pi, pi]`).
    pub fn eval_error(&self, e: f32, e_dot: f32) -> SlidingState {
        SlidingState {
            e,
            e_dot,
            s: e_dot + self.lambda * e,
        }
    }
}

/// `sat(x) = clamp(x, -1, 1)`.
pub fn sat(x: f32) -> f32 {
    x.clamp(-1.0, 1.0)
}

/// The switching term: `sign(s)` or `sat(s / phi)`.
pub fn switching(kind: Switching, s: f32, phi: f32) -> f32 {
    match kind {
        Switching::Sign => crate::model::sign(s),
        Switching::Saturation => {
            if phi > 0.0 {
                sat(s / phi)
            } else {
                crate::model::sign(s)
            }
        }
    }
}

/// Distance of `s` outside the boundary layer `|s| < phi`: `s - phi sat(s/phi)`, which is 0
/// inside the layer. The adaptive laws use it in place of `s`, so nothing is learnt from the
/// small residual inside the layer (the over-estimation contribution (2) is about).
pub fn boundary_distance(s: f32, phi: f32) -> f32 {
    if fabsf(s) <= phi {
        0.0
    } else if s > 0.0 {
        s - phi
    } else {
        s + phi
    }
}

/// Wraps an angle to `[-pi, pi]`.
pub fn wrap_angle(a: f32) -> f32 {
    use core::f32::consts::PI;
    if (-PI..=PI).contains(&a) {
        return a;
    }
    let two_pi = 2.0 * PI;
    let r = libm::fmodf(a + PI, two_pi);
    if r < 0.0 {
        r + two_pi - PI
    } else {
        r - PI
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn surface_and_switching() {
        let s = SlidingSurface { lambda: 2.0 }.eval(1.0, 0.5, 1.5, 0.0);
        assert_eq!(s.e, 0.5);
        assert_eq!(s.e_dot, -0.5);
        assert_eq!(s.s, 0.5);
        assert_eq!(switching(Switching::Sign, -0.01, 0.1), -1.0);
        assert!((switching(Switching::Saturation, -0.01, 0.1) + 0.1).abs() < 1e-6);
        assert_eq!(switching(Switching::Saturation, 5.0, 0.1), 1.0);
        assert_eq!(boundary_distance(0.05, 0.1), 0.0);
        assert!((boundary_distance(0.25, 0.1) - 0.15).abs() < 1e-7);
        assert!((boundary_distance(-0.25, 0.1) + 0.15).abs() < 1e-7);
    }

    #[test]
    fn wrap() {
        use core::f32::consts::PI;
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-5);
        assert!((wrap_angle(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-5);
        assert_eq!(wrap_angle(0.3), 0.3);
    }
}
