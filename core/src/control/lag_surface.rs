//! The surface the vehicle would have with instant actuators: the stated actuators' lag taken
//! out of `s` before the adaptive laws read it (ours, issue 18; rule 9 of
//! [`crate::control::design`]).
//!
//! On channel `m` the law (94) commands
//! `g_hat U = x_d_ddot + lambda e_dot - F_hat - alpha_hat + k sw(s)`, and the plant receives
//! the applied input `U_a` of the stated actuators ([`crate::control::actuator_model`]). Write
//! the plant as `x_ddot = F_hat + g_hat U_a + alpha`: `alpha` is what `F_hat + g_hat U_a`
//! misses, a fault of the input gain (`(g - g_hat) U_a`) included. The lag error
//! `l = g_hat (U - U_a)` is known to the controller: `U` is what it commanded, `U_a` its model
//! of what is applied. The observers of `U1..U4` ([`crate::control::observer`]) read the
//! command `U` (the classical disturbance observer, rules 4 and 10 of
//! [`crate::control::design`]), so their model `F_hat + g_hat U` misses `alpha - l`,
//! and its estimate is `alpha_hat - l_f` with `l_f` the observer's first-order low-pass of `l`,
//! `l_f_dot = kappa (l - l_f)` (the error dynamics (92)-(93)). Then
//!
//! ```text
//! s_dot = -k sw(s) - alpha_tilde + (l - l_f)                                        (L1)
//! ```
//!
//! with `alpha_tilde = alpha - alpha_hat`: the lag error enters the surface only above the
//! observer's bandwidth, `l - l_f`. Split `s = s_hat + s_L` with
//!
//! ```text
//! s_L_dot = -k (sw(s) - sw(s - s_L)) + (l - l_f),    s_L(0) = 0                      (L2)
//! ```
//!
//! Then `s_hat = s - s_L` obeys
//!
//! ```text
//! s_hat_dot = -k sw(s_hat) - alpha_tilde                                             (L3)
//! ```
//!
//! the surface dynamics of the ideal vehicle, on which the Lyapunov derivation of (71)/(94)
//! holds with the applied-input regressor `g U_a`. So the adaptive laws read `s_hat`: the lag
//! error does not enter them (without the split it enters `s` correlated with the regressor,
//! Ioannou and Sun ch. 8, drift from unmodelled dynamics: issue 18's walk of the ratios),
//! while a fault of the input gain enters (L3) through `alpha_tilde` exactly as on the ideal
//! vehicle. It is Monopoli's augmented error (Narendra and Annaswamy, *Stable Adaptive
//! Systems*, 1989, ch. 5) for a known input filter: the error the law adapts on is corrected
//! by the known response of the error dynamics to the difference between the input that was
//! designed for and the input that was applied. An observer that reads the applied input
//! instead has `l_f = 0` (`kappa = 0` here).
//!
//! For the arm the same with vectors, `l = B_hat (tau - tau_a)`; its observer reads the applied
//! torque (rule 10), so `l_f = 0` there.
//!
//! Discretised by forward Euler at the control period, as the law's own step (`k dt / phi <= 1`
//! by the controller's layer floor, so the in-layer step is monotone) and as the observer's
//! (`l_f` with the observer's effective gain `min(kappa, 1/dt)`). With the actuator model the
//! identity, `U = U_a` and `s_L` stays 0: the controller skips the split then, and the laws
//! read `s` bit for bit as before.

use crate::control::sliding::switching;
use crate::params::Switching;

/// The lag's part `s_L` (L2) of the six channel surfaces, then the two joints', and the
/// observer's low-pass `l_f` of each lag error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LagSurface {
    s_l: [f32; 8],
    l_f: [f32; 8],
}

/// One surface's data for a step of (L2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagInput {
    /// The measured surface `s` of this step.
    pub s: f32,
    /// The switching gain `k`.
    pub k: f32,
    /// The boundary layer the law uses.
    pub phi: f32,
    /// The lag error `l = g_hat (U - U_a)` (the arm: `(B_hat (tau - tau_a))_i`), units of
    /// `s_dot`.
    pub lag_error: f32,
    /// The observer's effective gain `min(kappa, 1/dt)` when it reads the command, 0 when it
    /// reads the applied input.
    pub kappa: f32,
}

impl LagSurface {
    /// `s_L = 0` on every surface.
    pub const fn new() -> Self {
        LagSurface {
            s_l: [0.0; 8],
            l_f: [0.0; 8],
        }
    }

    /// `s_hat = s - s_L` of surface `i` (six channels, then the joints 6, 7) for the measured
    /// `s`; `s` itself for an index out of range.
    pub fn corrected(&self, i: usize, s: f32) -> f32 {
        s - self.s_l.get(i).copied().unwrap_or(0.0)
    }

    /// The lag's part `s_L` of surface `i` (0 out of range).
    pub fn lag_part(&self, i: usize) -> f32 {
        self.s_l.get(i).copied().unwrap_or(0.0)
    }

    /// One Euler step of (L2) over `dt` for surface `i`. A non-finite result restarts that
    /// surface's `s_L` at 0 (not expected: every input is finite).
    pub fn update(&mut self, i: usize, dt: f32, kind: Switching, x: &LagInput) {
        let (Some(sl), Some(lf)) = (self.s_l.get_mut(i), self.l_f.get_mut(i)) else {
            return;
        };
        let sw = switching(kind, x.s, x.phi) - switching(kind, x.s - *sl, x.phi);
        let next = *sl + dt * (-x.k * sw + x.lag_error - *lf);
        let next_f = *lf + dt * x.kappa * (x.lag_error - *lf);
        if next.is_finite() && next_f.is_finite() {
            *sl = next;
            *lf = next_f;
        } else {
            *sl = 0.0;
            *lf = 0.0;
        }
    }

    /// Back to `s_L = 0`.
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}

/// How many past commands [`DelayBound`] keeps: the longest budget it covers, in control
/// periods (64: 64 ms at 1 kHz; `VB_DELAY_U` is at most 30 ms, covered up to 2.1 kHz).
pub const DELAY_HISTORY: usize = 64;

/// Rule 11c of [`crate::control::design`]: the bound `y` on the part of `s_hat` that an
/// unstated extra delay up to the budget `T_u` puts in, per surface (six channels, then the
/// joints 6, 7). A delay `d <= T_u` turns the applied input `U(t)` into `U(t - d)`, an error
/// `l_u = g_hat (U(t) - U(t - d))` that (L2) does not know; whatever `d` is,
/// `|l_u| <= m(t) = max_{d <= T_u} |g_hat (U(t) - U(t - d))|`, computed over the commands of
/// the last `T_u` (whole periods; the arm: `|(B_hat (tau(t) - tau(t - d)))_i|`). Through the
/// in-layer surface dynamics `s_dot = -(k/phi) s + l_u` its part of `s_hat` is at most `y`,
/// `y_dot = -(k/phi) y + m`. Forward Euler at the control period as (L2). For a smooth
/// command `m = g_hat T_u |U_dot|`; for a noisy one `m` is the noise's range over the window,
/// not the sum of its increments. A budget longer than [`DELAY_HISTORY`] periods is covered
/// only over that many.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayBound {
    y: [f32; 8],
    /// The commands of the last periods, newest at `head`: `U1..U4`, `tau1, tau2`.
    hist: [[f32; 6]; DELAY_HISTORY],
    head: usize,
    /// How many entries of `hist` hold a command.
    filled: usize,
}

impl Default for DelayBound {
    fn default() -> Self {
        Self::new()
    }
}

impl DelayBound {
    /// `y = 0` everywhere, no command remembered.
    pub const fn new() -> Self {
        DelayBound {
            y: [0.0; 8],
            hist: [[0.0; 6]; DELAY_HISTORY],
            head: 0,
            filled: 0,
        }
    }

    /// The bound `y` of surface `i` (0 out of range).
    pub fn bound(&self, i: usize) -> f32 {
        self.y.get(i).copied().unwrap_or(0.0)
    }

    /// One step over `dt` with budget `t_u`: `poles` the in-layer poles `k/phi` of the eight
    /// surfaces, `u` the commanded `U1..U4` with their `g_hat`, `tau` the commanded arm
    /// torques with `B_hat`. The first step only remembers the commands (no past yet).
    /// `U5, U6` (indices 4, 5) have no actuator of their own: their bound stays 0. A
    /// non-finite result restarts that bound at 0.
    pub fn update(
        &mut self,
        dt: f32,
        t_u: f32,
        poles: &[f32; 8],
        (u, g_hat): (&[f32; 4], &[f32; 4]),
        (tau, b_hat): (&[f32; 2], &[[f32; 2]; 2]),
    ) {
        let now = [u[0], u[1], u[2], u[3], tau[0], tau[1]];
        let periods = if dt > 0.0 && (t_u / dt).is_finite() {
            libm::roundf(t_u / dt).max(0.0) as usize
        } else {
            0
        };
        let window = periods.min(self.filled).min(DELAY_HISTORY);
        let mut m = [0.0f32; 8];
        for d in 0..window {
            // the command d + 1 periods back
            let past = self.hist[(self.head + DELAY_HISTORY - d) % DELAY_HISTORY];
            for i in 0..4 {
                m[i] = m[i].max(libm::fabsf(g_hat[i] * (now[i] - past[i])));
            }
            let (d1, d2) = (now[4] - past[4], now[5] - past[5]);
            m[6] = m[6].max(libm::fabsf(b_hat[0][0] * d1 + b_hat[0][1] * d2));
            m[7] = m[7].max(libm::fabsf(b_hat[1][0] * d1 + b_hat[1][1] * d2));
        }
        for i in [0usize, 1, 2, 3, 6, 7] {
            let i = i & 7;
            let decay = (1.0 - dt * poles[i]).clamp(0.0, 1.0);
            let next = self.y[i] * decay + dt * m[i];
            self.y[i] = if next.is_finite() { next } else { 0.0 };
        }
        self.head = (self.head + 1) % DELAY_HISTORY;
        self.hist[self.head] = now;
        self.filled = (self.filled + 1).min(DELAY_HISTORY);
    }

    /// Back to `y = 0`, no remembered command.
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One channel `x_ddot = g k_eff U_a + d`, `U_a` the first-order lag (`tau`) of the command,
    /// with the law `g_hat U = x_d_ddot + lambda e_dot + k sat(s/phi)` (no observer: `alpha`
    /// is the fault part; no fault, no disturbance). (L3) says `s_hat` moves as the ideal
    /// vehicle's surface: after the reaching transient the lag moves `s` several times further
    /// than on the ideal vehicle, while `s_hat` stays within 2 % of the ideal vehicle's `s`;
    /// the split adds nothing when the actuator is instant.
    #[test]
    fn the_corrected_surface_is_the_ideal_vehicles() {
        let (g, lambda, k, phi, dt) = (48.5f32, 16.0f32, 1.0f32, 0.05f32, 1e-3f32);
        let mut maxima = [(0.0f32, 0.0f32); 2];
        for (n, tau) in [0.0f32, 0.025].into_iter().enumerate() {
            let mut lag = LagSurface::new();
            let (mut x, mut v, mut ua) = (0.0f32, 0.0f32, 0.0f32);
            let (mut s_max, mut s_hat_max) = (0.0f32, 0.0f32);
            for i in 0..3000 {
                let t = i as f32 * dt;
                let (xd, vd, ad) = (
                    0.2 * libm::sinf(2.0 * t),
                    0.4 * libm::cosf(2.0 * t),
                    -0.8 * libm::sinf(2.0 * t),
                );
                let (e, ed) = (xd - x, vd - v);
                let s = ed + lambda * e;
                let u = (ad + lambda * ed + k * (s / phi).clamp(-1.0, 1.0)) / g;
                // the actuator: exact first order over the period (its mean ~ the end value)
                let a = if tau > 0.0 {
                    1.0 - libm::expf(-dt / tau)
                } else {
                    1.0
                };
                ua = if tau > 0.0 { ua + a * (u - ua) } else { u };
                let s_hat = lag.corrected(0, s);
                // after the reaching transient (t > 1 s)
                if i > 1000 {
                    s_max = s_max.max(s.abs());
                    s_hat_max = s_hat_max.max(s_hat.abs());
                }
                lag.update(
                    0,
                    dt,
                    Switching::Saturation,
                    &LagInput {
                        s,
                        k,
                        phi,
                        lag_error: g * (u - ua),
                        kappa: 0.0,
                    },
                );
                v += dt * g * ua;
                x += dt * v;
            }
            std::println!("tau {tau}: max |s| {s_max}, max |s_hat| {s_hat_max} after 1 s");
            if tau == 0.0 {
                assert_eq!(lag.lag_part(0), 0.0);
            }
            maxima[n] = (s_max, s_hat_max);
        }
        let [(s_ideal, _), (s_lag, s_hat_lag)] = maxima;
        // the lag moves s well beyond the ideal vehicle's; s_hat stays at the ideal's (its
        // Euler residue)
        assert!(s_lag > 5.0 * s_ideal, "{s_lag} vs {s_ideal}");
        assert!(
            (s_hat_lag - s_ideal).abs() < 0.02 * s_ideal,
            "{s_hat_lag} vs {s_ideal}"
        );
    }

    /// Rule 11c: under a command ramp `U = r t` the bound settles at
    /// `g_hat T_u r / (k/phi)`, the in-layer surface's response to the delay error
    /// `g_hat T_u r` of that ramp; under white noise of std `sigma` on `U` it stays near the
    /// noise's range over the window (a few `g_hat sigma / (k/phi)`), far below the
    /// `g_hat T_u |U_dot|` of the per-step increments (`T_u/dt` times more); the channel that
    /// did not move and `U5, U6` stay at 0; a constant command (a steady fault) lets it decay.
    #[test]
    fn delay_bound_is_the_surface_response_to_the_delay_error() {
        let mut b = DelayBound::new();
        let (dt, t_u, pole, g, r) = (1e-3f32, 0.01f32, 20.0f32, 48.5f32, 0.2f32);
        let poles = [pole; 8];
        let bh = [[10.0, 0.0], [0.0, 10.0]];
        for n in 0..2000 {
            let u = [r * n as f32 * dt, 0.0, 0.0, 0.0];
            b.update(dt, t_u, &poles, (&u, &[g; 4]), (&[0.0; 2], &bh));
        }
        let want = g * t_u * r / pole;
        assert!(
            (b.bound(0) - want).abs() < 0.01 * want,
            "{} vs {want}",
            b.bound(0)
        );
        assert_eq!(
            (b.bound(1), b.bound(4), b.bound(5), b.bound(6)),
            (0.0, 0.0, 0.0, 0.0)
        );
        let held = [r * 2.0, 0.0, 0.0, 0.0];
        for _ in 0..500 {
            b.update(dt, t_u, &poles, (&held, &[g; 4]), (&[0.0; 2], &bh));
        }
        assert!(b.bound(0) < 1e-3 * want, "{}", b.bound(0));
        assert_eq!(b.bound(9), 0.0);
        // noise: a fixed pseudo-random sequence, uniform on [-sigma sqrt 3, sigma sqrt 3]
        let sigma = 0.01f32;
        let (mut x, mut incr) = (12345u32, 0.0f32);
        let mut prev = 0.0f32;
        for n in 0..4000 {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let v = ((x >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * sigma * 1.732;
            if n > 0 {
                incr = incr.max(libm::fabsf(v - prev));
            }
            prev = v;
            b.update(
                dt,
                t_u,
                &poles,
                (&[0.0, v, 0.0, 0.0], &[g; 4]),
                (&[0.0; 2], &bh),
            );
        }
        let range = g * 2.0 * sigma * 1.732 / pole;
        assert!(
            b.bound(1) <= range * 1.0001,
            "{} vs range {range}",
            b.bound(1)
        );
        assert!(b.bound(1) > 0.5 * range, "{}", b.bound(1));
        assert!(g * t_u * incr / dt / pole > 4.0 * range);
    }

    #[test]
    fn out_of_range_and_non_finite_are_harmless() {
        let mut lag = LagSurface::new();
        let x = LagInput {
            s: 0.1,
            k: 1.0,
            phi: 0.05,
            lag_error: f32::MAX,
            kappa: 120.0,
        };
        lag.update(9, 1e-3, Switching::Saturation, &x);
        assert_eq!(lag, LagSurface::new());
        assert_eq!(lag.corrected(9, 0.3), 0.3);
        lag.update(0, 1e3, Switching::Saturation, &x);
        lag.update(0, 1e3, Switching::Saturation, &x);
        assert!(lag.lag_part(0).is_finite());
    }
}
