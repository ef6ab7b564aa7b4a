//! The conventional sliding-mode law (37), and the law shape shared with (70) and (94).
//!
//! For a scalar channel `x_ddot = F + g U + alpha`:
//! `U = (x_d_ddot + lambda e_dot - F - alpha_hat + k sw(s)) / g` with `sw = sign` or
//! `sat(s/phi)`. CSMC (37) is this with the nominal `F = f_m`, `g = g_m` and no observer
//! (`alpha_hat = 0`); (70) uses the fuzzy `F_hat_m`, `g_hat_m`; (94) adds `alpha_hat_m`.
//! (35) prints a stray `- x_ddot_13d` (paper-notes item 9); (37) is the consistent form and is
//! what this implements. For the arm (37) reads
//! `tau = M (q_d_ddot + lambda_13 e_dot - f_7 + k_13 sw(s_13))`.

use crate::control::sliding::{switching, SlidingState};
use crate::model::{mul2, Mat2};
use crate::params::Switching;

/// The desired channel acceleration `x_d_ddot + lambda e_dot - F - alpha_hat + k sw(s)`
/// (the bracket of (37), (70), (94)).
#[allow(clippy::too_many_arguments)]
pub fn desired_acceleration(
    x_d_ddot: f32,
    lambda: f32,
    st: &SlidingState,
    f: f32,
    alpha_hat: f32,
    k: f32,
    kind: Switching,
    phi: f32,
) -> f32 {
    x_d_ddot + lambda * st.e_dot - f - alpha_hat + k * switching(kind, st.s, phi)
}

/// `U = v / g` with the gain's magnitude floored at `g_floor` (sign kept). Returns `U` and
/// whether the floor was used.
pub fn divide_gain(v: f32, g: f32, g_floor: f32) -> (f32, bool) {
    let mag = libm::fabsf(g);
    if mag >= g_floor && g.is_finite() {
        (v / g, false)
    } else {
        let s = if g < 0.0 { -1.0 } else { 1.0 };
        (v / (s * g_floor), true)
    }
}

/// The arm law of (37): `tau = M v`.
pub fn arm_torque(mass: &Mat2, v: [f32; 2]) -> [f32; 2] {
    mul2(mass, v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::sliding::SlidingSurface;

    /// CSMC on a double integrator `x_ddot = f + g u + d` with `|d| < k`: `s` reaches the
    /// boundary layer in finite time (reaching law `s_dot = -k sw(s) - d`: time at most
    /// `|s0| / (k - |d|)`), then the error decays.
    #[test]
    fn reaches_the_boundary_layer_in_finite_time() {
        let (f, g, k, lambda, phi, dt) = (0.3f32, -1.0 / 0.03f32, 2.0f32, 1.0f32, 0.05f32, 1e-3f32);
        for (kind, d_amp) in [(Switching::Sign, 1.2f32), (Switching::Saturation, 1.2)] {
            let (mut x, mut v) = (1.0f32, 0.0f32);
            let surf = SlidingSurface { lambda };
            let s0 = surf.eval(x, v, 0.0, 0.0).s.abs();
            let bound = s0 / (k - d_amp) + 0.05;
            let mut reached = None;
            for i in 0..20000 {
                let t = i as f32 * dt;
                let st = surf.eval(x, v, 0.0, 0.0);
                if reached.is_none() && st.s.abs() <= phi {
                    reached = Some(t);
                }
                if let Some(tr) = reached {
                    if t > tr + 0.2 {
                        // stays in (a slightly wider, sampled) layer
                        assert!(
                            st.s.abs() <= phi + k * dt * 2.0 + 1e-3,
                            "{kind:?} left at {t}: {}",
                            st.s
                        );
                    }
                }
                let vdes = desired_acceleration(0.0, lambda, &st, f, 0.0, k, kind, phi);
                let (u, _) = divide_gain(vdes, g, 1e-6);
                let d = d_amp * libm::sinf(3.0 * t);
                let a = f + g * u + d;
                v += dt * a;
                x += dt * v;
            }
            let tr = reached.expect("never reached the layer");
            assert!(tr <= bound, "{kind:?}: reached at {tr}, bound {bound}");
            assert!(x.abs() < 0.1, "{kind:?}: x = {x}");
        }
    }
}
