//! Nonlinear disturbance observer, (88)-(93).
//!
//! For a channel `x_ddot = F + g U + alpha` with velocity `v = x_dot`:
//! `z_dot = -kappa z - kappa (kappa v + F + g U)`, `alpha_hat = z + kappa v` (88)/(89), whose
//! error obeys `alpha_tilde_dot = -kappa alpha_tilde + alpha_dot` (92)-(93).
//!
//! **Which model (paper-notes item 11).** The paper writes the observer on the nominal
//! `f_m, g_m`. Our composite law (94) subtracts both `F_hat_m` (which learns `f_m` plus the
//! fault part) and `alpha_hat_m`; an observer on the nominal model would estimate the fault
//! part as well, and the law would compensate it twice. So the observer is built on the model
//! the law uses: `F = F_hat_m`, `g U = g_hat_m U_m` (for CSMC-with-observer it would be the
//! nominal model; the caller passes whichever model its law uses). Then `alpha_hat` is exactly
//! what that model misses, and `F_hat + g_hat U + alpha_hat` adds up to the true right-hand
//! side.
//!
//! **Discretisation.** Forward Euler over one control period, with `U` the input applied
//! during that period. For a plant integrated the same way it gives
//! `alpha_tilde[k+1] = (1 - kappa dt) alpha_tilde[k]` exactly (a constant disturbance), the
//! sampled form of `exp(-kappa t)`. It needs `kappa dt < 2` (paper-notes, numerics): the gain
//! used is `min(kappa, 1/dt)` (at `kappa dt = 1` the estimate is dead-beat), so a slow loop
//! cannot make the observer unstable.

/// `N` scalar disturbance observers (one per channel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceObserver<const N: usize> {
    z: [f32; N],
    started: bool,
}

impl<const N: usize> Default for DisturbanceObserver<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> DisturbanceObserver<N> {
    /// Observers at rest; the first [`DisturbanceObserver::estimate`] starts them at
    /// `alpha_hat = 0`.
    pub const fn new() -> Self {
        DisturbanceObserver {
            z: [0.0; N],
            started: false,
        }
    }

    /// The effective gain for step `dt`: `min(kappa, 1/dt)`.
    pub fn effective_gain(kappa: f32, dt: f32) -> f32 {
        if dt > 0.0 {
            kappa.min(1.0 / dt)
        } else {
            kappa
        }
    }

    /// `alpha_hat = z + kappa v` (88)-(89) for velocities `v`.
    pub fn estimate(&mut self, dt: f32, kappa: &[f32; N], v: &[f32; N]) -> [f32; N] {
        if !self.started {
            for i in 0..N {
                self.z[i] = -Self::effective_gain(kappa[i], dt) * v[i];
            }
            self.started = true;
        }
        core::array::from_fn(|i| self.z[i] + Self::effective_gain(kappa[i], dt) * v[i])
    }

    /// Propagates `z` over one step of `dt` with velocities `v` at the start of the step and
    /// the model acceleration `model = F + g U` the law applies during it.
    pub fn update(&mut self, dt: f32, kappa: &[f32; N], v: &[f32; N], model: &[f32; N]) {
        for i in 0..N {
            let k = Self::effective_gain(kappa[i], dt);
            self.z[i] += dt * (-k * self.z[i] - k * (k * v[i] + model[i]));
        }
    }

    /// Forgets the state.
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One channel `x_ddot = f + g u + d(t)`, Euler-integrated at `dt`, observer on the exact
    /// model: the estimation error must follow `(1 - kappa dt)^k` for a constant `d`.
    #[test]
    fn constant_disturbance_error_decays_at_kappa() {
        let (f, g, d, kappa, dt) = (-2.0f32, 0.5f32, 1.5f32, 120.0f32, 1e-3f32);
        let mut obs = DisturbanceObserver::<1>::new();
        let mut v = 0.3f32;
        let mut e0 = 0.0;
        for k in 0..200 {
            let a = obs.estimate(dt, &[kappa], &[v])[0];
            let err = d - a;
            if k == 0 {
                e0 = err;
                assert_eq!(err, d);
            } else {
                let predicted = e0 * (1.0 - kappa * dt).powi(k);
                assert!(
                    (err - predicted).abs() < 1e-4 * (1.0 + e0.abs()),
                    "{k}: {err} vs {predicted}"
                );
            }
            let u = 0.7 * libm::sinf(k as f32 * 0.01);
            obs.update(dt, &[kappa], &[v], &[f + g * u]);
            v += dt * (f + g * u + d);
        }
        // and at t = 1/kappa the error is exp(-1) of the start, the continuous rate (92)
        let n = (1.0 / (kappa * dt)) as i32;
        let sampled = (1.0 - kappa * dt).powi(n);
        assert!((sampled - libm::expf(-1.0)).abs() < 0.03);
    }

    /// Sinusoidal disturbance `d = A sin(w t)`: after the transient the error is bounded by
    /// the steady-state amplitude of `alpha_tilde_dot = -kappa alpha_tilde + d_dot`, i.e.
    /// `A w / sqrt(kappa^2 + w^2)`, and it is not much smaller either (the bound is tight).
    #[test]
    fn sinusoidal_disturbance_error_matches_kappa() {
        // the plant in f64 so the test's own rounding does not add a disturbance; the
        // observer sees the velocity in f32 as on the flight computer
        for (amp, w) in [(2.0f32, 1.0f32), (5.0, 2.0), (0.5, 10.0)] {
            let (kappa, dt) = (120.0f32, 1e-3f32);
            let mut obs = DisturbanceObserver::<1>::new();
            let g = 2.0f32;
            let mut v = 0.0f64;
            let mut worst = 0.0f32;
            let mut vmax = 0.0f32;
            let steps = (4.0 * core::f32::consts::PI / w / dt) as usize + 200;
            for k in 0..steps {
                let t = k as f32 * dt;
                let d = amp * libm::sinf(w * t);
                let vf = v as f32;
                vmax = vmax.max(vf.abs());
                let a = obs.estimate(dt, &[kappa], &[vf])[0];
                if t > 0.1 {
                    worst = worst.max((d - a).abs());
                }
                let u = 0.1 * libm::cosf(t);
                obs.update(dt, &[kappa], &[vf], &[g * u]);
                v += dt as f64 * (g * u + d) as f64;
            }
            let bound = amp * w / libm::sqrtf(kappa * kappa + w * w);
            // Euler sampling (order d_dot dt) and f32 quantisation of v (ulp(v)/dt)
            let slack = 2.0 * amp * w * dt + 4.0 * f32::EPSILON * vmax / dt;
            assert!(
                worst <= bound * 1.02 + slack,
                "A {amp} w {w}: {worst} > {bound} + {slack}"
            );
            assert!(worst >= bound * 0.9, "A {amp} w {w}: {worst} << {bound}");
        }
    }

    #[test]
    fn gain_is_capped_for_slow_loops() {
        assert_eq!(
            DisturbanceObserver::<1>::effective_gain(120.0, 0.001),
            120.0
        );
        assert_eq!(DisturbanceObserver::<1>::effective_gain(120.0, 0.1), 10.0);
        // at the cap the estimate of a constant disturbance is dead-beat
        let dt = 0.1;
        let mut obs = DisturbanceObserver::<1>::new();
        let mut v = 0.0;
        obs.estimate(dt, &[120.0], &[v]);
        obs.update(dt, &[120.0], &[v], &[0.0]);
        v += dt * 3.0;
        let a = obs.estimate(dt, &[120.0], &[v])[0];
        assert!((a - 3.0).abs() < 1e-5, "{a}");
    }
}
