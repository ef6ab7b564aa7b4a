//! Adaptive interval type-2 fuzzy estimates and their adaptive laws, (58)-(71).
//!
//! | paper | here |
//! |---|---|
//! | (63) `F_hat_m = W_m^T theta_m`, 9 rules on `X_m` (62) | [`AdaptiveModel::channel`]: `F_hat_m = f_m(X) + W_m^T theta_m` |
//! | (64) `g_hat_m = V_m^T vartheta_m`, 9 rules on `X_m` | `g_hat_m = g_m(X) * V_m^T vartheta_m` (a learnt effectiveness ratio) |
//! | (65) `F_hat_7`, two systems on `(q, q_dot)`, 81 rules | [`AdaptiveModel::arm`]: `F_hat_7i = f_7i + W_7i^T theta_7i` |
//! | (66) `M_hat^-1` entries, 9 rules each on `q` | `B_hat_ij = B_ij(q) + V_ij^T vartheta_ij`, `B = M^-1` |
//! | (71) adaptive laws | [`AdaptiveModel::adapt_channel`], [`AdaptiveModel::adapt_arm`] |
//! | (ours) multi-rate option: some systems held | [`AdaptiveModel::channel_held`], [`AdaptiveModel::arm_due`], [`AdaptiveModel::adapt_arm_due`] ([`crate::control::multirate`]) |
//!
//! Deviations, all ours and all documented in `docs/paper-mapping.md`:
//! - **Nominal part kept.** The fuzzy systems learn what the nominal model (23) misses
//!   (the fault part `Gamma_m` and the model error), starting from 0. A 9-rule system on
//!   `(x_m, x_m_dot)` alone cannot represent the cross-coupling in `f_m` (the pitch row's
//!   `tau_r / I_yy` depends on `q` and `tau`), and starting every variant from the same
//!   nominal law makes the ablation clean: at `t = 0` all four variants command the same.
//! - **Input gain as a ratio (paper-notes item 8).** `g_1..g_3 = -1/I` are negative, so (64)
//!   with small positive `vartheta(0)` (Remark 2(3)) would have to cross zero. We estimate
//!   `rho_m = g_hat_m / g_m` with the sign of `g_m` known; every consequent is projected on
//!   `[rho_min, rho_max]`, and since `V_m` is a convex combination `rho_m` is too, so
//!   `|g_hat_m|` stays in `[rho_min |g_m|, rho_max |g_m|]` with the right sign. The law
//!   becomes `vartheta_dot = -a_2m s (g_m U_m) V_m`, the gradient of the same Lyapunov term.
//! - **`B = M^-1` estimated (paper-notes item 10)**, and `tau = B_hat^-1 v` by a guarded 2x2
//!   solve in the controller. (71)'s `V_ij tau_j` terms fit this reading.
//! - **Boundary layer (contribution (2)).** Every law uses `s_delta = s - phi sat(s/phi)`
//!   ([`crate::control::sliding::boundary_distance`]) instead of `s`: no adaptation inside `|s| < phi`.
//! - **Bounds on every parameter**: `|theta_m,i| <= theta_max_m`, `|theta_7i,j| <=
//!   theta_max_arm`, `|vartheta_ij,l| <= b_corr_max`, `vartheta_m,i in [rho_min, rho_max]`,
//!   by clamping after each Euler step of the law (a projection onto a box).
//! - **Membership functions** (the paper says only "three type-2 MFs per input"): three
//!   sets per input evenly spread over the ranges in [`CHANNEL_RANGES`], [`ARM_Q_RANGE`],
//!   [`ARM_QD_RANGE`] (`RuleBase::uniform`); inputs are clamped to these ranges before the
//!   firing, so some rule always fires.

// Index loops over channels and rules read like (71); keep them.
#![allow(clippy::needless_range_loop)]

use crate::control::multirate::{ARM_B, ARM_F, UNITS};
use crate::fuzzy::{Firing, Fis, Fis2x3, Fis4x3, FuzzyError, RuleBase, TypeReducer};
use crate::math::clamp;
use crate::params::Gains;

/// **Ours**: input ranges `[(x_min, x_max), (x_dot_min, x_dot_max)]` of the six channel
/// systems, in channel order `phi, theta, psi, z, x, y` (rad, rad/s, m, m/s). They cover the
/// flight envelope of the scenarios with margin.
pub const CHANNEL_RANGES: [[(f32, f32); 2]; 6] = [
    [(-0.6, 0.6), (-3.0, 3.0)],
    [(-0.6, 0.6), (-3.0, 3.0)],
    [(-3.2, 3.2), (-3.0, 3.0)],
    [(0.0, 6.0), (-3.0, 3.0)],
    [(-3.0, 3.0), (-3.0, 3.0)],
    [(-3.0, 3.0), (-3.0, 3.0)],
];
/// **Ours**: range of each joint angle input, rad.
pub const ARM_Q_RANGE: (f32, f32) = (-1.6, 1.6);
/// **Ours**: range of each joint rate input, rad/s.
pub const ARM_QD_RANGE: (f32, f32) = (-3.0, 3.0);

fn clamp_in(x: f32, r: (f32, f32)) -> f32 {
    if x.is_finite() {
        clamp(x, r.0, r.1)
    } else {
        0.5 * (r.0 + r.1)
    }
}

/// The fuzzy estimates of one channel at one step, with the basis vectors the laws need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelEstimate {
    /// `W_m^T theta_m`: the learnt correction added to `f_m`.
    pub f_corr: f32,
    /// `V_m^T vartheta_m`: the learnt ratio `g_hat_m / g_m`.
    pub rho: f32,
    /// Mean basis `W_m` (57) of the `F` system.
    pub w_f: [f32; 9],
    /// Mean basis `V_m` of the `g` system.
    pub w_g: [f32; 9],
    /// False when a system could not be evaluated (its last output is used, no adaptation).
    pub ok: bool,
}

/// The fuzzy estimates of the arm at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmEstimate {
    /// `W_7i^T theta_7i`: corrections added to `f_7`.
    pub f_corr: [f32; 2],
    /// `V_ij^T vartheta_ij` in order `11, 12, 21, 22`: corrections added to `B = M^-1`.
    pub b_corr: [f32; 4],
    /// Mean bases of the two 81-rule systems.
    pub w_f: [[f32; 81]; 2],
    /// Mean bases of the four 9-rule systems.
    pub w_b: [[f32; 9]; 4],
    /// False when a system could not be evaluated.
    pub ok: bool,
}

/// All fuzzy systems of the adaptive controller: 6 + 6 + 4 nine-rule systems and two
/// 81-rule systems, 18 in all.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveModel {
    f: [Fis2x3; 6],
    g: [Fis2x3; 6],
    f7: [Fis4x3; 2],
    b: [Fis2x3; 4],
    last: LastGood,
    /// The arm estimates of the last [`AdaptiveModel::arm_due`], written in place: 0.8 KB
    /// kept off the step's stack (issue 11).
    arm_est: ArmEstimate,
    /// The arm's 81-rule firing of the last [`AdaptiveModel::arm_due`], written in place
    /// (0.6 KB off the stack).
    firing4: Firing<81>,
    /// The low-passed factors of the input-gain laws ([`GainLawFilter`]).
    lp: GainLawFilter,
}

/// **Ours** (rule 7 of [`crate::control::design`]): the first-order low-pass `y += a (x - y)` of both
/// factors of every input-gain law, `s_delta` and `g U` of the six ratio laws, `s_delta_i`
/// and `tau_j` of the arm's `B_hat_ij` laws. With `a = 1` (the ideal vehicle) the output is
/// the input exactly and the laws are today's.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GainLawFilter {
    /// Filtered `s_delta` of the six channels, then of the two joints.
    pub s: [f32; 8],
    /// Filtered `g_m U_m` of the six channels, then `tau_1, tau_2`.
    pub u: [f32; 8],
}

/// One step of `y += a (x - y)`; `a >= 1` gives `x` exactly (no filter).
fn low_pass(y: &mut f32, x: f32, a: f32) -> f32 {
    if a >= 1.0 {
        *y = x;
    } else {
        *y += a * (x - *y);
    }
    *y
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct LastGood {
    f: [f32; 6],
    rho: [f32; 6],
    f7: [f32; 2],
    b: [f32; 4],
    /// Per scheduling unit ([`crate::control::multirate`]): its last evaluation succeeded.
    ok: [bool; UNITS],
}

impl AdaptiveModel {
    /// The initial systems: `theta = 0`, `vartheta_m = 1` (ratio 1 = nominal gain),
    /// `vartheta_ij = 0`, lower-MF scale `lower_scale` (0.8 in (46), 1 for type-1).
    pub fn new(lower_scale: f32, reducer: TypeReducer) -> Result<AdaptiveModel, FuzzyError> {
        Self::with_fou(lower_scale, 1.0, reducer)
    }

    /// As [`Self::new`] with lower MFs whose standard deviation is `lower_std_ratio` times the
    /// upper one's ([`RuleBase::with_std_ratio`]; 1 = (46)): a footprint of uncertainty that is
    /// not proportional to the upper MF.
    pub fn with_fou(
        lower_scale: f32,
        lower_std_ratio: f32,
        reducer: TypeReducer,
    ) -> Result<AdaptiveModel, FuzzyError> {
        let mk2 = |ranges: [(f32, f32); 2], init: f32| -> Result<Fis2x3, FuzzyError> {
            Fis2x3::new(
                RuleBase::uniform_with_std_ratio(ranges, lower_scale, lower_std_ratio)?,
                [init; 9],
                reducer,
            )
        };
        let mut f = [mk2(CHANNEL_RANGES[0], 0.0)?; 6];
        let mut g = [mk2(CHANNEL_RANGES[0], 1.0)?; 6];
        for m in 0..6 {
            f[m] = mk2(CHANNEL_RANGES[m], 0.0)?;
            g[m] = mk2(CHANNEL_RANGES[m], 1.0)?;
        }
        let arm_rules = RuleBase::uniform_with_std_ratio(
            [ARM_Q_RANGE, ARM_Q_RANGE, ARM_QD_RANGE, ARM_QD_RANGE],
            lower_scale,
            lower_std_ratio,
        )?;
        let f7 = [Fis4x3::new(arm_rules, [0.0; 81], reducer)?; 2];
        let b = [mk2([ARM_Q_RANGE, ARM_Q_RANGE], 0.0)?; 4];
        Ok(AdaptiveModel {
            f,
            g,
            f7,
            b,
            last: LastGood {
                f: [0.0; 6],
                rho: [1.0; 6],
                f7: [0.0; 2],
                b: [0.0; 4],
                ok: [true; UNITS],
            },
            arm_est: ArmEstimate {
                f_corr: [0.0; 2],
                b_corr: [0.0; 4],
                w_f: [[0.0; 81]; 2],
                w_b: [[0.0; 9]; 4],
                ok: false,
            },
            firing4: Firing::zero(),
            lp: GainLawFilter::default(),
        })
    }

    /// Estimates of channel `m` (0-based, `phi..y`) at `(x, x_dot)`. A channel `m >= 6` has
    /// no fuzzy system: the neutral estimate (`f_corr = 0`, `rho = 1`) with `ok = false`, never
    /// a panic.
    pub fn channel(&mut self, m: usize, x: f32, x_dot: f32) -> ChannelEstimate {
        let mut est = ChannelEstimate {
            f_corr: 0.0,
            rho: 1.0,
            w_f: [0.0; 9],
            w_g: [0.0; 9],
            ok: false,
        };
        let Some(r) = CHANNEL_RANGES.get(m) else {
            return est;
        };
        let input = [clamp_in(x, r[0]), clamp_in(x_dot, r[1])];
        est.f_corr = self.last.f[m];
        est.rho = self.last.rho[m];
        est.ok = true;
        // `f[m]` and `g[m]` share their rule base (built together in `new`, never changed
        // apart) and their input, so one firing serves both: the same bits as two `eval`s.
        debug_assert_eq!(self.f[m].rules, self.g[m].rules);
        let firing = self.f[m].rules.firing_scaled(&input);
        match eval_shared(&mut self.f[m], &firing, &mut est.w_f) {
            Ok(y) => {
                est.f_corr = y;
                self.last.f[m] = y;
            }
            Err(_) => est.ok = false,
        }
        match eval_shared(&mut self.g[m], &firing, &mut est.w_g) {
            Ok(y) => {
                est.rho = y;
                self.last.rho[m] = y;
            }
            Err(_) => est.ok = false,
        }
        if let Some(ok) = self.last.ok.get_mut(m) {
            *ok = est.ok;
        }
        est
    }

    /// Channel `m`'s estimates held from its last evaluation (the multi-rate option,
    /// [`crate::control::multirate`]): `F` and `g` as last computed, no basis (a held channel does not
    /// adapt), `ok` as the last evaluation's.
    pub fn channel_held(&self, m: usize) -> ChannelEstimate {
        ChannelEstimate {
            f_corr: self.last.f.get(m).copied().unwrap_or(0.0),
            rho: self.last.rho.get(m).copied().unwrap_or(1.0),
            w_f: [0.0; 9],
            w_g: [0.0; 9],
            ok: self.last.ok.get(m).copied().unwrap_or(false),
        }
    }

    /// Estimates of the arm at `(q, q_dot)`, written in place (the model keeps the latest).
    pub fn arm(&mut self, q: [f32; 2], qd: [f32; 2]) -> &ArmEstimate {
        self.arm_due(q, qd, &[true; UNITS])
    }

    /// Estimates of the arm at `(q, q_dot)` with only the systems of the units marked in `due`
    /// evaluated ([`ARM_F`], `ARM_F + 1`, [`ARM_B`]); the others are held from their last
    /// evaluation, with an unspecified basis. `ok` is false when a system evaluated now failed
    /// or a held one failed at its last evaluation. All due = [`Self::arm`]. Written in place:
    /// the model keeps the latest for [`Self::adapt_arm_due_latest`].
    pub fn arm_due(&mut self, q: [f32; 2], qd: [f32; 2], due: &[bool; UNITS]) -> &ArmEstimate {
        let x4 = [
            clamp_in(q[0], ARM_Q_RANGE),
            clamp_in(q[1], ARM_Q_RANGE),
            clamp_in(qd[0], ARM_QD_RANGE),
            clamp_in(qd[1], ARM_QD_RANGE),
        ];
        let x2 = [x4[0], x4[1]];
        let est = &mut self.arm_est;
        est.f_corr = self.last.f7;
        est.b_corr = self.last.b;
        est.w_f = [[0.0; 81]; 2];
        est.w_b = [[0.0; 9]; 4];
        est.ok = true;
        // As in `channel`: the two arm systems share a rule base and an input, and so do the
        // four input-gain systems; one firing each (the 81-rule one serves both `F_7i` when
        // both are due).
        debug_assert_eq!(self.f7[0].rules, self.f7[1].rules);
        debug_assert!(self.b.iter().all(|b| b.rules == self.b[0].rules));
        let due_f = [due[ARM_F], due[ARM_F + 1]];
        // success of each unit's evaluation now, or of its last one when held
        let mut ok = [
            self.last.ok[ARM_F],
            self.last.ok[ARM_F + 1],
            self.last.ok[ARM_B],
        ];
        if due_f[0] || due_f[1] {
            let firing4 = self.f7[0]
                .rules
                .firing_scaled_into(&x4, &mut self.firing4)
                .map(|()| &self.firing4);
            for i in 0..2 {
                if !due_f[i] {
                    continue;
                }
                ok[i] = true;
                match eval_shared_ref(&mut self.f7[i], firing4, &mut est.w_f[i]) {
                    Ok(y) => {
                        est.f_corr[i] = y;
                        self.last.f7[i] = y;
                    }
                    Err(_) => ok[i] = false,
                }
            }
        }
        if due[ARM_B] {
            ok[2] = true;
            let firing2 = self.b[0].rules.firing_scaled(&x2);
            for k in 0..4 {
                match eval_shared(&mut self.b[k], &firing2, &mut est.w_b[k]) {
                    Ok(y) => {
                        est.b_corr[k] = y;
                        self.last.b[k] = y;
                    }
                    Err(_) => ok[2] = false,
                }
            }
        }
        self.last.ok[ARM_F] = ok[0];
        self.last.ok[ARM_F + 1] = ok[1];
        self.last.ok[ARM_B] = ok[2];
        est.ok = ok[0] && ok[1] && ok[2];
        est
    }

    /// [`Self::adapt_arm_due`] with the estimates of the last [`Self::arm_due`] (kept in the
    /// model).
    pub fn adapt_arm_due_latest(
        &mut self,
        g: &Gains,
        dt: f32,
        s_delta: [f32; 2],
        tau: [f32; 2],
        due: &[bool; UNITS],
    ) {
        self.adapt_arm_due_latest_filtered(g, dt, s_delta, tau, due, [1.0; 2]);
    }

    /// [`Self::adapt_arm_due_latest`] with the arm's input-gain laws on low-passed factors:
    /// `s_delta_i` with coefficient `a[i]`, `tau_j` with `a[j]` ([`GainLawFilter`]; `[1, 1]`
    /// = no filter).
    pub fn adapt_arm_due_latest_filtered(
        &mut self,
        g: &Gains,
        dt: f32,
        s_delta: [f32; 2],
        tau: [f32; 2],
        due: &[bool; UNITS],
        a: [f32; 2],
    ) {
        if !self.arm_est.ok || !(s_delta.iter().chain(&tau).all(|v| v.is_finite())) {
            return;
        }
        let mut sf = s_delta;
        let mut tf = tau;
        if due[ARM_B] {
            for i in 0..2 {
                sf[i] = low_pass(&mut self.lp.s[6 + i], s_delta[i], a[i]);
                tf[i] = low_pass(&mut self.lp.u[6 + i], tau[i], a[i]);
            }
        }
        adapt_arm_systems(
            &mut self.f7,
            &mut self.b,
            (g, dt),
            &self.arm_est,
            (s_delta, sf),
            tf,
            due,
        );
    }

    /// The low-passed factors of the input-gain laws (for tests and telemetry).
    pub fn gain_law_filter(&self) -> &GainLawFilter {
        &self.lp
    }

    /// One Euler step of (71) for channel `m`: `theta_dot = -a_1m s_delta W`,
    /// `vartheta_dot = -a_2m s_delta (g_m U_m) V`, each with our leakage
    /// `- leak (theta - theta_0)` ([`Gains::leak`]; 0 = the paper's law), then the projections. `s_delta` is the
    /// boundary-layer distance of `s`, `gu` the nominal-gain times applied input `g_m U_m`.
    pub fn adapt_channel(
        &mut self,
        m: usize,
        g: &Gains,
        dt: f32,
        est: &ChannelEstimate,
        s_delta: f32,
        gu: f32,
    ) {
        self.adapt_channel_filtered(m, g, dt, est, s_delta, gu, 1.0);
    }

    /// [`Self::adapt_channel`] with the ratio law on low-passed factors (coefficient `a`,
    /// [`GainLawFilter`]; rule 7 of [`crate::control::design`]): `vartheta_dot = -a_2m LP(s_delta)
    /// LP(g_m U_m) V`. The `F` law keeps the unfiltered `s_delta`. `a = 1`: the same bits as
    /// [`Self::adapt_channel`] (no filter).
    #[allow(clippy::too_many_arguments)]
    pub fn adapt_channel_filtered(
        &mut self,
        m: usize,
        g: &Gains,
        dt: f32,
        est: &ChannelEstimate,
        s_delta: f32,
        gu: f32,
        a: f32,
    ) {
        if !(est.ok && s_delta.is_finite() && gu.is_finite()) || m >= 6 {
            return;
        }
        let sf = low_pass(&mut self.lp.s[m], s_delta, a);
        let uf = low_pass(&mut self.lp.u[m], gu, a);
        if s_delta == 0.0 && sf == 0.0 && g.leak == 0.0 {
            return;
        }
        let lk = dt * g.leak;
        let tf = &mut self.f[m].theta;
        let bound = g.theta_max[m];
        let kf = dt * g.a1[m] * s_delta;
        for (t, w) in tf.iter_mut().zip(&est.w_f) {
            *t = clamp(*t - kf * w - lk * *t, -bound, bound);
        }
        let tg = &mut self.g[m].theta;
        let kg = dt * g.a2[m] * sf * uf;
        for (t, w) in tg.iter_mut().zip(&est.w_g) {
            *t = clamp(*t - kg * w - lk * (*t - 1.0), g.rho_min, g.rho_max);
        }
    }

    /// One Euler step of the arm laws of (71): `theta_7i_dot = -a_7i s_delta_i W_7i` and
    /// `vartheta_ij_dot = -A_ij s_delta_i V_ij tau_j`, each with our leakage towards 0, then
    /// the projections.
    pub fn adapt_arm(
        &mut self,
        g: &Gains,
        dt: f32,
        est: &ArmEstimate,
        s_delta: [f32; 2],
        tau: [f32; 2],
    ) {
        self.adapt_arm_due(g, dt, est, s_delta, tau, &[true; UNITS]);
    }

    /// [`Self::adapt_arm`] for the arm's systems of the units marked in `due` only
    /// ([`ARM_F`], `ARM_F + 1`, [`ARM_B`]; the multi-rate option steps them by `D dt`).
    pub fn adapt_arm_due(
        &mut self,
        g: &Gains,
        dt: f32,
        est: &ArmEstimate,
        s_delta: [f32; 2],
        tau: [f32; 2],
        due: &[bool; UNITS],
    ) {
        adapt_arm_systems(
            &mut self.f7,
            &mut self.b,
            (g, dt),
            est,
            (s_delta, s_delta),
            tau,
            due,
        );
    }

    /// Largest `|theta|` over the channel `F` systems, the smallest and largest `vartheta`
    /// over the `g` systems, and the largest `|theta|` over the arm systems (for tests and
    /// telemetry).
    pub fn parameter_extremes(&self) -> (f32, f32, f32, f32) {
        let mut fmax = 0.0f32;
        let (mut rmin, mut rmax) = (f32::INFINITY, f32::NEG_INFINITY);
        let mut amax = 0.0f32;
        for m in 0..6 {
            for &t in &self.f[m].theta {
                fmax = fmax.max(libm::fabsf(t));
            }
            for &t in &self.g[m].theta {
                rmin = rmin.min(t);
                rmax = rmax.max(t);
            }
        }
        for s in &self.f7 {
            for &t in &s.theta {
                amax = amax.max(libm::fabsf(t));
            }
        }
        for s in &self.b {
            for &t in &s.theta {
                amax = amax.max(libm::fabsf(t));
            }
        }
        (fmax, rmin, rmax, amax)
    }

    /// True when every parameter of the units marked in `due` is finite
    /// ([`crate::control::multirate`]; only those can have changed at a step of the multi-rate option).
    pub fn is_finite_due(&self, due: &[bool; UNITS]) -> bool {
        let finite = |t: &[f32]| t.iter().all(|v| v.is_finite());
        for m in 0..6 {
            if due[m] && !(finite(&self.f[m].theta) && finite(&self.g[m].theta)) {
                return false;
            }
        }
        for i in 0..2 {
            if due[ARM_F + i] && !finite(&self.f7[i].theta) {
                return false;
            }
        }
        !due[ARM_B] || self.b.iter().all(|s| finite(&s.theta))
    }

    /// Every consequent of scheduling unit `u` ([`crate::control::multirate`]), for tests.
    #[cfg(test)]
    pub(crate) fn unit_parameters(&self, u: usize) -> std::vec::Vec<f32> {
        match u {
            0..6 => self.f[u]
                .theta
                .iter()
                .chain(&self.g[u].theta)
                .copied()
                .collect(),
            ARM_F | 7 => self.f7[u - ARM_F].theta.to_vec(),
            _ => self.b.iter().flat_map(|s| s.theta).collect(),
        }
    }

    /// True when every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.f
            .iter()
            .chain(&self.g)
            .chain(&self.b)
            .all(|s| s.theta.iter().all(|t| t.is_finite()))
            && self
                .f7
                .iter()
                .all(|s| s.theta.iter().all(|t| t.is_finite()))
    }
}

/// `fis` at a firing shared with its twins on the same rule base and input: `y` and the mean
/// basis (written into `w`, no reduction moved by value) are the same bits as `fis.eval(x)`'s,
/// and an error of the firing is every twin's error. On an error `w` is unspecified (the
/// estimate is then marked not ok and no law uses it).
/// The body of [`AdaptiveModel::adapt_arm_due`] over the arm's systems (also used with the
/// model's own latest estimates). `s_delta` drives the `F_7i` laws, `s_gain` (the same or its
/// low-pass) and `tau` the `B_hat_ij` laws.
fn adapt_arm_systems(
    f7: &mut [Fis4x3; 2],
    b: &mut [Fis2x3; 4],
    (g, dt): (&Gains, f32),
    est: &ArmEstimate,
    (s_delta, s_gain): ([f32; 2], [f32; 2]),
    tau: [f32; 2],
    due: &[bool; UNITS],
) {
    if !est.ok
        || !(s_delta
            .iter()
            .chain(&s_gain)
            .chain(&tau)
            .all(|v| v.is_finite()))
    {
        return;
    }
    let lk = dt * g.leak;
    for i in 0..2 {
        if s_delta[i] == 0.0 && s_gain[i] == 0.0 && g.leak == 0.0 {
            continue;
        }
        if due[ARM_F + i] {
            let k = dt * g.a7[i] * s_delta[i];
            let bound = g.theta_max_arm;
            for (t, w) in f7[i].theta.iter_mut().zip(&est.w_f[i]) {
                *t = clamp(*t - k * w - lk * *t, -bound, bound);
            }
        }
        if !due[ARM_B] {
            continue;
        }
        for j in 0..2 {
            let idx = 2 * i + j;
            let k = dt * g.a_b[idx] * s_gain[i] * tau[j];
            let bound = g.b_corr_max;
            for (t, w) in b[idx].theta.iter_mut().zip(&est.w_b[idx]) {
                *t = clamp(*t - k * w - lk * *t, -bound, bound);
            }
        }
    }
}

/// [`eval_shared`] for a firing held elsewhere.
fn eval_shared_ref<const I: usize, const M: usize, const N: usize>(
    fis: &mut Fis<I, M, N>,
    firing: Result<&Firing<N>, FuzzyError>,
    w: &mut [f32; N],
) -> Result<f32, FuzzyError> {
    fis.eval_mean_into(firing?, w)
}

fn eval_shared<const I: usize, const M: usize, const N: usize>(
    fis: &mut Fis<I, M, N>,
    firing: &Result<Firing<N>, FuzzyError>,
    w: &mut [f32; N],
) -> Result<f32, FuzzyError> {
    match firing {
        Ok(f) => fis.eval_mean_into(f, w),
        Err(e) => Err(*e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::csmc::{desired_acceleration, divide_gain};
    use crate::control::observer::DisturbanceObserver;
    use crate::control::sliding::{boundary_distance, SlidingSurface};
    use crate::params::Switching;

    /// Closed loop of one channel `x_ddot = f + k_eff g u + d(t)` under (94) (`observer`) or
    /// (70), or under CSMC (37) when `adaptive` is false. Returns (RMS error over the last
    /// `tail` seconds, the model).
    #[allow(clippy::too_many_arguments)]
    fn run_channel(
        m: usize,
        adaptive: bool,
        observer: bool,
        k_eff: f32,
        d: impl Fn(f32) -> f32,
        steps: usize,
        dt: f32,
        tail: f32,
        model: &mut AdaptiveModel,
    ) -> f32 {
        // (71) as printed: no leakage (our leakage has its own test below)
        let gains = Gains {
            leak: 0.0,
            ..Gains::default()
        };
        // nominal input gains of the channels at hover (g_1..g_3 = -1/I, g_4 = 1/m_T,
        // g_5 = g_6 = U4/m_T = g)
        let g_nom = [
            -1.0 / 0.0324f32,
            -1.0 / 0.0442,
            -1.0 / 0.0245,
            1.0 / 3.62,
            9.81,
            9.81,
        ][m];
        let f_nom = [0.0f32, 0.0, 0.0, -9.81, 0.0, 0.0][m];
        let lambda = gains.lambda[m];
        let k = gains.k[m];
        let phi = gains.boundary[m];
        let surf = SlidingSurface { lambda };
        let mut obs = DisturbanceObserver::<1>::new();
        let (mut x, mut v) = (x_offset(m), 0.0f32);
        let mut sq = 0.0f32;
        let mut n = 0usize;
        let t_end = steps as f32 * dt;
        for i in 0..steps {
            let t = i as f32 * dt;
            let (xd, vd, ad) = (
                0.2 * libm::sinf(0.5 * t),
                0.1 * libm::cosf(0.5 * t),
                -0.05 * libm::sinf(0.5 * t),
            );
            let st = surf.eval(x, v, xd, vd);
            let est = model.channel(m, x, v);
            let (f_hat, g_hat) = if adaptive {
                (f_nom + est.f_corr, g_nom * est.rho)
            } else {
                (f_nom, g_nom)
            };
            let a_hat = if observer {
                obs.estimate(dt, &[gains.kappa[m]], &[v])[0]
            } else {
                0.0
            };
            let vdes =
                desired_acceleration(ad, lambda, &st, f_hat, a_hat, k, Switching::Saturation, phi);
            let (u, _) = divide_gain(vdes, g_hat, 1e-6);
            if observer {
                obs.update(dt, &[gains.kappa[m]], &[v], &[f_hat + g_hat * u]);
            }
            if adaptive {
                model.adapt_channel(m, &gains, dt, &est, boundary_distance(st.s, phi), g_nom * u);
            }
            let a = f_nom + k_eff * g_nom * u + d(t);
            v += dt * a;
            x += dt * v;
            if t > t_end - tail {
                sq += (xd - x) * (xd - x);
                n += 1;
            }
        }
        libm::sqrtf(sq / n.max(1) as f32)
    }

    /// Operating point of a channel's input range (z flies around 3 m).
    fn x_offset(m: usize) -> f32 {
        if m == 3 {
            3.0
        } else {
            0.0
        }
    }

    /// Loss of effectiveness on `g` (k = 0.3) plus a constant disturbance the switching gain
    /// alone cannot reject (`|d| > k` in (36)): with the same gains and the same plant, CSMC
    /// loses the reference and the adaptive variants keep it.
    #[test]
    fn adaptive_variants_track_through_loss_of_effectiveness_where_csmc_does_not() {
        let dt = 0.01;
        let steps = 6000;
        for m in 0..6 {
            // a constant disturbance 1.5 x the switching gain, in the channel's units
            let d = |_t: f32| 1.5f32;
            let run = |adaptive, observer, lower| {
                let mut model = AdaptiveModel::new(lower, TypeReducer::Exact).unwrap();
                run_channel(m, adaptive, observer, 0.3, d, steps, dt, 20.0, &mut model)
            };
            let csmc = run(false, false, 0.8);
            let ad = run(true, false, 0.8);
            let pt2 = run(true, true, 0.8);
            let pt1 = run(true, true, 1.0);
            std::println!(
                "channel {m}: RMS error last 20 s: csmc {csmc:.4} adaptive-t2 {ad:.4} pt2fasmc {pt2:.4} type1 {pt1:.4}"
            );
            assert!(csmc > 0.2, "channel {m}: CSMC unexpectedly tracks: {csmc}");
            assert!(
                ad < 0.05 && pt2 < 0.05 && pt1 < 0.05,
                "channel {m}: {ad} {pt2} {pt1}"
            );
            assert!(ad < csmc / 5.0);
        }
    }

    /// 10^6 steps with a sinusoidal disturbance and loss of effectiveness: every parameter
    /// stays inside its projection box and finite, and tracking holds.
    #[test]
    fn parameters_stay_bounded_over_a_million_steps() {
        let gains = Gains::default();
        let d = |t: f32| 0.5 * libm::cosf(0.5 * t) + 1.0 + 2.0 * libm::sinf(7.0 * t);
        for observer in [false, true] {
            let mut model = AdaptiveModel::new(0.8, TypeReducer::Exact).unwrap();
            let rms = run_channel(
                1, true, observer, 0.5, d, 1_000_000, 0.01, 100.0, &mut model,
            );
            let (fmax, rmin, rmax, amax) = model.parameter_extremes();
            std::println!(
                "observer {observer}, after 1e6 steps: |theta|max {fmax} rho [{rmin}, {rmax}] arm {amax} rms {rms}"
            );
            assert!(model.is_finite());
            assert!(fmax <= gains.theta_max[1]);
            assert!(rmin >= gains.rho_min && rmax <= gains.rho_max);
            assert!(rms < 0.05, "{rms}");
        }
    }

    /// Our leakage: without excitation (`s_delta = 0`) a learnt correction decays as
    /// `exp(-leak t)` towards 0 and a learnt gain ratio towards 1; with `leak = 0` nothing moves
    /// (the paper's law).
    #[test]
    fn leakage_pulls_parameters_back_without_excitation() {
        let mut model = AdaptiveModel::new(0.8, TypeReducer::Exact).unwrap();
        let g = Gains::default();
        let est = model.channel(1, 0.0, 0.0);
        // learn something first: a large error for 1 s
        for _ in 0..100 {
            model.adapt_channel(1, &g, 0.01, &est, 0.5, -10.0);
        }
        let before = model.f[1].theta;
        let before_rho = model.g[1].theta;
        assert!(before.iter().any(|t| t.abs() > 1.0), "{before:?}");
        let frozen = Gains { leak: 0.0, ..g };
        let mut paper = model;
        for _ in 0..1000 {
            paper.adapt_channel(1, &frozen, 0.01, &est, 0.0, -10.0);
        }
        assert_eq!(paper.f[1].theta, before);
        // 10 s of leakage at 0.05 1/s: a factor exp(-0.5) (Euler: (1 - 0.0005)^1000)
        for _ in 0..1000 {
            model.adapt_channel(1, &g, 0.01, &est, 0.0, -10.0);
        }
        let factor = (1.0f32 - 0.01 * g.leak).powi(1000);
        for (a, b) in model.f[1].theta.iter().zip(&before) {
            assert!(
                (a - b * factor).abs() <= 1e-4 * b.abs().max(1.0),
                "{a} vs {b}"
            );
        }
        for (a, b) in model.g[1].theta.iter().zip(&before_rho) {
            assert!(((a - 1.0) - (b - 1.0) * factor).abs() <= 1e-4, "{a} vs {b}");
        }
    }

    /// Noise inside the dead zone (rule 5 of `crate::control::design`: `s0 >= 3 sigma_s`) moves no
    /// parameter: `s_delta = 0`, and with the ideal vehicle's `a = 1` the filtered law is the
    /// plain one bit for bit.
    #[test]
    fn dead_zone_stops_noise_and_unfiltered_law_is_todays() {
        let g = Gains {
            leak: 0.0,
            ..Gains::default()
        };
        let mut model = AdaptiveModel::new(0.8, TypeReducer::Exact).unwrap();
        let est = model.channel(0, 0.01, 0.0);
        let before = model;
        let s0 = 0.03f32;
        let mut seed = 1u32;
        for _ in 0..10_000 {
            // uniform noise in (-s0, s0)
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let n = s0 * ((seed >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * 0.999;
            let sd = boundary_distance(n, s0);
            assert_eq!(sd, 0.0);
            model.adapt_channel_filtered(0, &g, 0.001, &est, sd, 30.0 * n, 0.1);
        }
        assert_eq!(model.f, before.f);
        assert_eq!(model.g, before.g);
        // a = 1: the same bits as the unfiltered law
        let (mut a, mut b) = (before, before);
        for i in 0..500 {
            let sd = 0.02 * libm::sinf(i as f32 * 0.01);
            a.adapt_channel(0, &Gains::default(), 0.001, &est, sd, -3.0);
            b.adapt_channel_filtered(0, &Gains::default(), 0.001, &est, sd, -3.0, 1.0);
        }
        assert_eq!(a.f, b.f);
        assert_eq!(a.g, b.g);
    }

    /// Projection: a persistent loss of effectiveness drives the ratio down through 0.6 (a
    /// 40 % loss, the fault the controller must be able to learn) to the floor, never below
    /// it; every consequent stays in its box.
    #[test]
    fn projection_keeps_the_box_and_reaches_a_40_percent_loss() {
        let g = Gains {
            leak: 0.0,
            ..Gains::default()
        };
        assert!(g.rho_min <= 0.6 && g.rho_max >= 1.0);
        let mut model = AdaptiveModel::new(0.8, TypeReducer::Exact).unwrap();
        let est = model.channel(1, 0.0, 0.0);
        let mut passed = false;
        for _ in 0..20_000 {
            // s_delta and g U of one sign: the law lowers the ratio
            model.adapt_channel_filtered(1, &g, 0.001, &est, 0.05, 5.0, 0.2);
            let (fmax, rmin, rmax, _) = model.parameter_extremes();
            assert!(rmin >= g.rho_min && rmax <= g.rho_max && fmax <= g.theta_max[1]);
            let rho = model.channel(1, 0.0, 0.0).rho;
            passed |= rho <= 0.6;
        }
        assert!(passed);
        // the most active consequent sits on the floor, none below it
        let (_, rmin, _, _) = model.parameter_extremes();
        assert_eq!(rmin, g.rho_min);
    }

    /// Rule 7 of `crate::control::design`: white noise whose feedback makes `g U` follow `s` biases the
    /// plain gradient (the ratios' collapse of issue 18); the low-pass of both factors cuts
    /// that bias by about `a / (2 - a)`, while a persistent (fault) product passes unchanged.
    #[test]
    fn gain_law_filter_removes_the_noise_bias_and_keeps_a_fault() {
        let g = Gains {
            leak: 0.0,
            rho_min: 0.01,
            rho_max: 10.0,
            ..Gains::default()
        };
        let drift = |a: f32, bias: f32| {
            let mut model = AdaptiveModel::new(0.8, TypeReducer::Exact).unwrap();
            let est = model.channel(0, 0.0, 0.0);
            let mut seed = 7u32;
            for _ in 0..20_000 {
                // sum of 4 uniforms: near-Gaussian, std 0.01
                let mut n = 0.0f32;
                for _ in 0..4 {
                    seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    n += (seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5;
                }
                let n = n * 0.01 / libm::sqrtf(4.0 / 12.0);
                // g U = c s: the feedback's correlation (c = 50)
                model.adapt_channel_filtered(0, &g, 0.001, &est, bias + n, 50.0 * (bias + n), a);
            }
            1.0 - model.channel(0, 0.0, 0.0).rho
        };
        let plain = drift(1.0, 0.0);
        let filtered = drift(0.1, 0.0);
        std::println!("noise drift of the ratio over 20 s: plain {plain}, filtered {filtered}");
        assert!(plain > 0.0);
        assert!(filtered.abs() < 0.15 * plain, "{filtered} vs {plain}");
        // a persistent product (a fault: s_delta = 0.01 held) moves both laws alike
        let fault_plain = drift(1.0, 0.01) - plain;
        let fault_filtered = drift(0.1, 0.01) - filtered;
        assert!(
            (fault_filtered - fault_plain).abs() < 0.05 * fault_plain,
            "{fault_filtered} vs {fault_plain}"
        );
    }

    #[test]
    fn out_of_range_inputs_still_fire() {
        let mut model = AdaptiveModel::new(0.8, TypeReducer::Exact).unwrap();
        let e = model.channel(3, 1e6, -1e6);
        assert!(e.ok);
        assert!((e.rho - 1.0).abs() < 1e-6 && e.f_corr == 0.0);
        let e = model.channel(0, f32::NAN, 0.0);
        assert!(e.ok && e.rho.is_finite());
        let a = model.arm([10.0, -10.0], [1e3, 0.0]);
        assert!(a.ok);
    }

    #[test]
    fn a_channel_out_of_range_is_neutral_and_not_ok() {
        let mut model = AdaptiveModel::new(0.8, TypeReducer::Exact).unwrap();
        for m in [6, 7, usize::MAX] {
            let e = model.channel(m, 0.1, 0.1);
            assert!(!e.ok, "channel {m}");
            assert_eq!((e.f_corr, e.rho), (0.0, 1.0));
        }
        // the in-range channels still answer
        assert!(model.channel(5, 0.1, 0.1).ok);
    }
}
