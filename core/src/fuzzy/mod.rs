//! Interval type-2 Takagi–Sugeno–Kang fuzzy systems (section 4 of the paper).
//!
//! | paper | item |
//! |---|---|
//! | (45) rules, (46) IT2 Gaussian sets | [`It2Gaussian`], [`RuleBase`] |
//! | (47)-(48) firing intervals, product t-norm | [`RuleBase::firing`], [`Firing`] |
//! | (49)-(56) type reduction, KM listings | [`TypeReducer`], [`Reduction`], [`SortOrder`] |
//! | (57) crisp output and mean basis `W` | [`Reduction::y`], [`Reduction::w`], [`Fis::eval`] |
//! | (50)-(57) for a proportional FOU (lower = `c` upper) | [`Fis::eval_firing`] (automatic), [`WarmStart`] |
//!
//! A [`Fis`] bundles a rule base, its consequents `theta`, a type-reduction method and the sort
//! order kept between steps: `eval(x)` gives `y`, `y_l`, `y_r` and the basis vectors the
//! adaptive laws need. The controller uses [`Fis2x3`] (2 inputs, 3 sets each, 9 rules) and
//! [`Fis4x3`] (4 inputs, 81 rules).
//!
//! ```
//! use mmuav_core::fuzzy::{Fis2x3, RuleBase, TypeReducer};
//! let rules = RuleBase::uniform([(-1.0, 1.0), (-2.0, 2.0)], 0.8)?;
//! let mut fis = Fis2x3::new(rules, [0.5; 9], TypeReducer::Exact)?;
//! let r = fis.eval(&[0.2, -0.3])?;
//! assert!((r.y - 0.5).abs() < 1e-6); // every consequent 0.5
//! assert!((r.w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
//! # Ok::<(), mmuav_core::fuzzy::FuzzyError>(())
//! ```
//!
//! Errors are a small `Copy` enum, [`FuzzyError`]; nothing here panics or returns NaN.

mod proportional;
mod rule_base;
mod sets;
mod type_reduction;

pub use proportional::WarmStart;
pub use rule_base::{grid_firing, Firing, RuleBase};
pub use sets::{uniform_partition, It2Gaussian};
pub use type_reduction::{
    DynSortOrder, Reduction, ReductionSummary, SortOrder, TypeReducer, MAX_DYN_RULES,
};

use core::fmt;

/// Why a fuzzy computation gave no result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FuzzyError {
    /// An input `x_p` is NaN or infinite (or so large that every membership exponent overflows).
    NonFiniteInput,
    /// Every upper firing strength is zero (input far from every rule centre, or no rule).
    NoRuleFires,
    /// A set has a non-finite mean or a standard deviation that is not finite and positive, or
    /// a range is empty.
    InvalidSet,
    /// The lower-MF scale is outside `[0, 1]`.
    InvalidLowerScale,
    /// `N` differs from `MFS^INPUTS`, is 0, exceeds the supported size, or slice lengths differ.
    InvalidSize,
    /// A consequent `theta^L` is NaN or infinite.
    NonFiniteConsequent,
    /// A firing bound is NaN, infinite or negative, or a lower bound exceeds its upper bound.
    InvalidFiring,
    /// The result would not be finite (not reachable for checked inputs; kept typed).
    NonFiniteOutput,
}

impl fmt::Display for FuzzyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FuzzyError::NonFiniteInput => "input is NaN or infinite",
            FuzzyError::NoRuleFires => "no rule fires (every upper firing strength is zero)",
            FuzzyError::InvalidSet => {
                "invalid fuzzy set (mean not finite, std not finite and positive, or empty range)"
            }
            FuzzyError::InvalidLowerScale => "lower membership scale outside [0, 1]",
            FuzzyError::InvalidSize => "rule count does not match the sizes or is out of range",
            FuzzyError::NonFiniteConsequent => "consequent theta is NaN or infinite",
            FuzzyError::InvalidFiring => {
                "firing interval not finite, negative, or lower bound above upper bound"
            }
            FuzzyError::NonFiniteOutput => "type reduction result is not finite",
        })
    }
}

/// An interval type-2 TSK fuzzy inference system: rule base, consequents `theta` (56), the
/// type-reduction method and the sort order of `theta` kept between evaluations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fis<const INPUTS: usize, const MFS: usize, const N: usize> {
    /// The antecedents (45)-(48).
    pub rules: RuleBase<INPUTS, MFS, N>,
    /// The crisp consequents `theta^L`, in rule order (56). The adaptive laws update these.
    pub theta: [f32; N],
    /// The type-reduction method for firings that are not proportional (the fast path is
    /// chosen automatically for those that are; see [`Self::eval_firing`]).
    pub reducer: TypeReducer,
    order: SortOrder<N>,
    warm: WarmStart,
}

/// 2 inputs x 3 sets = 9 rules.
pub type Fis2x3 = Fis<2, 3, 9>;
/// 4 inputs x 3 sets = 81 rules.
pub type Fis4x3 = Fis<4, 3, 81>;

impl<const INPUTS: usize, const MFS: usize, const N: usize> Fis<INPUTS, MFS, N> {
    /// A system with consequents `theta`.
    ///
    /// Errors: [`FuzzyError::NonFiniteConsequent`] if a consequent is not finite.
    pub fn new(
        rules: RuleBase<INPUTS, MFS, N>,
        theta: [f32; N],
        reducer: TypeReducer,
    ) -> Result<Self, FuzzyError> {
        if !theta.iter().all(|t| t.is_finite()) {
            return Err(FuzzyError::NonFiniteConsequent);
        }
        let mut order = SortOrder::new();
        order.repair(&theta);
        Ok(Self {
            rules,
            theta,
            reducer,
            order,
            warm: WarmStart::new(),
        })
    }

    /// Evaluates the system at `x`: firing (47)-(48) (scaled, see
    /// [`RuleBase::firing_scaled`]: same result, no underflow), type reduction (50)-(56),
    /// output and mean basis (57). The sort order of `theta` is repaired incrementally.
    ///
    /// Accuracy against f64 (same f32 inputs, `u = 2^-24`): with `eps_f` the largest relative
    /// error of a firing bound, `|y_l - y_l_f64| <= ((6N + 3) u + 2.1 eps_f) max|theta|` (same
    /// for `y_r`). `eps_f` sums, over the inputs, `5u (a + a_min) + u (a - a_min) + 2u` (`a` the
    /// exponent `(x - m)^2 / (2 sigma^2)` of the rule's set, `a_min` the smallest of that input),
    /// plus `2 INPUTS u` for the products and lower scale. For a uniform 3-set partition and
    /// inputs inside their ranges `a <= 11`, so `eps_f <= 70u` per input (`280u` for 4 inputs);
    /// it grows with the distance from the centres. The test `eval_accuracy_against_f64` holds it.
    ///
    /// Errors: [`FuzzyError::NonFiniteInput`], [`FuzzyError::NonFiniteConsequent`] (e.g. a
    /// diverged adaptive law); the state is unchanged by an error except the sort order.
    pub fn eval(&mut self, x: &[f32; INPUTS]) -> Result<Reduction<N>, FuzzyError> {
        let f = self.rules.firing_scaled(x)?;
        self.eval_firing(&f)
    }

    /// [`Self::eval`] with the firing already computed, for systems that share their rule base
    /// and input (the firing depends on nothing else): `f` must be
    /// `self.rules.firing_scaled(x)`, and then the result is the same bits as `eval(x)`.
    ///
    /// A proportional firing (`f.lower[i] == c * f.upper[i]` bit for bit with `c =
    /// self.rules.lower_ratio()`, which [`RuleBase::firing_scaled`] gives) is reduced by the
    /// fast path (module `proportional`), warm-started from this system's previous end points;
    /// any other firing, and any case the fast path declines, by `self.reducer`.
    pub fn eval_firing(&mut self, f: &Firing<N>) -> Result<Reduction<N>, FuzzyError> {
        let mut out = Reduction::zero();
        self.eval_firing_into(f, &mut out)?;
        Ok(out)
    }

    /// [`Self::eval_firing`] written into `out` (no 1 KB result moved by value); on an error
    /// `out` is unspecified.
    pub fn eval_firing_into(
        &mut self,
        f: &Firing<N>,
        out: &mut Reduction<N>,
    ) -> Result<(), FuzzyError> {
        match self.fast_path(f) {
            Some(p) => {
                p.write(&self.theta, &f.upper, out);
                Ok(())
            }
            None => {
                *out = self.reduce_general(f)?;
                Ok(())
            }
        }
    }

    /// The crisp output `y` (57) and the mean basis `W`, written into `w`: what the adaptive
    /// laws need, the same bits as `eval_firing(f)`'s `y` and `w`.
    pub fn eval_mean_into(&mut self, f: &Firing<N>, w: &mut [f32; N]) -> Result<f32, FuzzyError> {
        match self.fast_path(f) {
            Some(p) => {
                p.mean_basis(&self.theta, &f.upper, w);
                Ok(p.y)
            }
            None => self.reduce_general_mean(f, w),
        }
    }

    /// The fast path's answer for `f` (module `proportional`), or `None` for the general
    /// reducer. A rule base of uncertain-standard-deviation sets
    /// ([`RuleBase::is_proportional`] false) is first tested at its first rule: its firings
    /// are nearly never proportional, and the fast path's check over all `N` rules cost
    /// pt2fasmc-usd 940 instructions per declined call on the M4F (docs/performance.md). The
    /// test declines only firings the fast path declines too, and changes nothing, so every
    /// answer is the same bits; a proportional rule base goes straight to the fast path.
    #[inline(always)]
    fn fast_path(&mut self, f: &Firing<N>) -> Option<proportional::Proportional> {
        let c = self.rules.lower_ratio();
        if !self.rules.is_proportional()
            && !proportional::first_rule_proportional(&f.lower, &f.upper, c)
        {
            return None;
        }
        proportional::reduce(&self.theta, &f.lower, &f.upper, c, &mut self.warm)
    }

    /// [`Self::reduce_general`] keeping only `y` and the mean basis, in its own frame too: the
    /// `Reduction<N>` (996 B for 81 rules) is not reserved in the caller's frame when the fast
    /// path answers.
    #[inline(never)]
    fn reduce_general_mean(&mut self, f: &Firing<N>, w: &mut [f32; N]) -> Result<f32, FuzzyError> {
        let r = self.reduce_general(f)?;
        *w = r.w;
        Ok(r.y)
    }

    /// The general reducer, in its own frame: its scratch arrays (about 4 KB for 81 rules)
    /// are on the stack only when it runs.
    #[inline(never)]
    fn reduce_general(&mut self, f: &Firing<N>) -> Result<Reduction<N>, FuzzyError> {
        self.reducer.reduce(&self.theta, f, &mut self.order)
    }

    /// The warm start of the fast path (the last fast answer's end points).
    pub fn warm_start(&self) -> &WarmStart {
        &self.warm
    }

    /// The sort order of `theta` as of the last evaluation by the general reducer (the fast path
    /// needs none and leaves it as it was).
    pub fn order(&self) -> &SortOrder<N> {
        &self.order
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One firing shared by two systems on the same rule base and input (what the adaptive
    /// model does) gives the same bits as evaluating each.
    #[test]
    fn eval_firing_is_eval_with_a_shared_firing() {
        let rules = RuleBase::uniform([(-1.0, 1.0), (-2.0, 2.0)], 0.8).unwrap();
        let theta: [f32; 9] = core::array::from_fn(|i| (i as f32 * 0.37).sin());
        let (mut a, mut b) = (
            Fis2x3::new(rules, theta, TypeReducer::Exact).unwrap(),
            Fis2x3::new(rules, theta, TypeReducer::Exact).unwrap(),
        );
        let mut b_theta = theta;
        b_theta.reverse();
        b.theta = b_theta;
        let (mut a2, mut b2) = (a, b);
        for k in 0..200 {
            let x = [(k as f32 * 0.13).sin() * 1.5, (k as f32 * 0.07).cos() * 3.0];
            let f = rules.firing_scaled(&x).unwrap();
            for (sys, twin) in [(&mut a, &mut a2), (&mut b, &mut b2)] {
                let shared = sys.eval_firing(&f).unwrap();
                let alone = twin.eval(&x).unwrap();
                assert_eq!(shared.y.to_bits(), alone.y.to_bits());
                assert_eq!(shared.w.map(f32::to_bits), alone.w.map(f32::to_bits));
            }
        }
    }

    #[test]
    fn fis_far_from_every_centre_still_answers() {
        let rules = RuleBase::uniform([(-1.0, 1.0); 4], 0.8).unwrap();
        let mut theta = [0.0f32; 81];
        for (i, t) in theta.iter_mut().enumerate() {
            *t = i as f32;
        }
        let mut fis = Fis4x3::new(rules, theta, TypeReducer::Exact).unwrap();
        // Literal firings underflow here...
        let x = [40.0, -40.0, 40.0, -40.0];
        assert!(fis
            .rules
            .firing(&x)
            .unwrap()
            .upper
            .iter()
            .all(|&v| v == 0.0));
        // ...the scaled ones do not: the closest rule (sets 2,0,2,0 = index 60) dominates.
        let r = fis.eval(&x).unwrap();
        assert_eq!(r.y, 60.0);
        assert_eq!(r.w[60], 1.0);
        assert_eq!(
            fis.eval(&[f32::NAN, 0.0, 0.0, 0.0]),
            Err(FuzzyError::NonFiniteInput)
        );
        fis.theta[3] = f32::INFINITY;
        assert_eq!(fis.eval(&[0.0; 4]), Err(FuzzyError::NonFiniteConsequent));
    }

    #[test]
    fn fis_matches_literal_firing_where_it_does_not_underflow() {
        let rules = RuleBase::uniform([(-1.0, 1.0), (-3.0, 3.0)], 0.8).unwrap();
        let theta = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0, 2.5, -0.5, 1.5];
        for m in TypeReducer::ALL {
            let mut fis = Fis2x3::new(rules, theta, m).unwrap();
            for i in 0..50 {
                let x = [i as f32 * 0.05 - 1.2, 2.0 - i as f32 * 0.1];
                let r = fis.eval(&x).unwrap();
                let f = rules.firing(&x).unwrap();
                let q = m.reduce(&theta, &f, &mut SortOrder::new()).unwrap();
                assert!((r.y_l - q.y_l).abs() < 1e-5 && (r.y_r - q.y_r).abs() < 1e-5);
                for l in 0..9 {
                    assert!((r.w[l] - q.w[l]).abs() < 1e-5);
                }
                assert!(r.y_l <= r.y && r.y <= r.y_r);
            }
        }
    }

    #[test]
    fn type1_when_lower_scale_is_one() {
        let rules = RuleBase::uniform([(-1.0, 1.0), (-1.0, 1.0)], 1.0).unwrap();
        let mut theta = [0.0f32; 9];
        for (i, t) in theta.iter_mut().enumerate() {
            *t = (i as f32 * 0.7).sin();
        }
        let mut fis = Fis2x3::new(rules, theta, TypeReducer::KarnikMendel).unwrap();
        let r = fis.eval(&[0.3, -0.6]).unwrap();
        assert!((r.y_l - r.y_r).abs() < 1e-6);
        assert_eq!(r.w_l, r.w_r);
    }

    #[test]
    fn errors_display() {
        assert_eq!(
            FuzzyError::NoRuleFires.to_string(),
            "no rule fires (every upper firing strength is zero)"
        );
    }

    /// f64 reference of `Fis::eval`: memberships in the exponent (scaled per input, which does
    /// not change the ratios), firing products, and every switch point enumerated (the
    /// type-reduction tests' brute force).
    fn reference<const I: usize, const N: usize>(fis: &Fis<I, 3, N>, x: &[f32; I]) -> (f64, f64) {
        let sets = fis.rules.sets();
        let mut mu = [[0.0f64; 3]; I];
        for p in 0..I {
            let a: [f64; 3] = core::array::from_fn(|j| {
                let d = (x[p] as f64 - sets[p][j].mean as f64) / sets[p][j].std as f64;
                -0.5 * d * d
            });
            let amax = a.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            mu[p] = a.map(|v| (v - amax).exp());
        }
        let s = fis.rules.lower_scale() as f64;
        let mut up = [0.0f64; N];
        let mut lo = [0.0f64; N];
        for l in 0..N {
            let js = fis.rules.rule_sets(l);
            up[l] = (0..I).map(|p| mu[p][js[p]]).product();
            lo[l] = (0..I).map(|p| s * mu[p][js[p]]).product();
        }
        let theta = fis.theta.map(f64::from);
        super::type_reduction::tests::brute(&theta, &lo, &up)
    }

    /// The stated bound of `Fis::eval` (see the `Fis::eval` doc): the type-reduction bound plus
    /// `2.1 eps_f max|theta|`, `eps_f` the largest relative firing error.
    fn eval_bound<const I: usize, const N: usize>(fis: &Fis<I, 3, N>, x: &[f32; I]) -> f64 {
        const U: f64 = 1.0 / 16_777_216.0;
        let sets = fis.rules.sets();
        let mut eps = 0.0f64;
        for l in 0..N {
            let js = fis.rules.rule_sets(l);
            let mut e = (2 * I) as f64 * U;
            for p in 0..I {
                let a = |j: usize| {
                    let d = (x[p] as f64 - sets[p][j].mean as f64) / sets[p][j].std as f64;
                    0.5 * d * d
                };
                let amin = (0..3).map(a).fold(f64::INFINITY, f64::min);
                let ap = a(js[p]);
                e += 5.0 * U * (ap + amin) + U * (ap - amin) + 2.0 * U;
            }
            eps = eps.max(e);
        }
        let tmax = fis
            .theta
            .iter()
            .fold(0.0f64, |m, &t| m.max((t as f64).abs()));
        ((6 * N + 3) as f64 * U + 2.1 * eps) * tmax
    }

    #[test]
    fn eval_accuracy_against_f64() {
        let mut seed = 0x1234_5678u32;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed as f32 / u32::MAX as f32
        };
        let theta9: [f32; 9] = core::array::from_fn(|_| rnd() * 4.0 - 2.0);
        let theta81: [f32; 81] = core::array::from_fn(|_| rnd() * 200.0 - 100.0);
        let r2 = RuleBase::uniform([(-1.0, 1.0), (-3.0, 3.0)], 0.8).unwrap();
        let r4 =
            RuleBase::uniform([(-1.0, 1.0), (-2.0, 2.0), (0.0, 0.5), (-9.0, 9.0)], 0.8).unwrap();
        let mut worst = 0.0f64;
        for m in TypeReducer::ALL {
            let mut f2 = Fis2x3::new(r2, theta9, m).unwrap();
            let mut f4 = Fis4x3::new(r4, theta81, m).unwrap();
            for i in 0..400 {
                let far = if i % 10 == 0 { 30.0 } else { 2.0 };
                let x2 = [far * (rnd() - 0.5), 3.0 * far * (rnd() - 0.5)];
                let r = f2.eval(&x2).unwrap();
                let (yl, yr) = reference(&f2, &x2);
                let b = eval_bound(&f2, &x2);
                assert!(
                    (r.y_l as f64 - yl).abs() <= b && (r.y_r as f64 - yr).abs() <= b,
                    "{x2:?}"
                );
                worst = worst.max((r.y_l as f64 - yl).abs().max((r.y_r as f64 - yr).abs()) / b);
                let x4 = [
                    far * (rnd() - 0.5),
                    far * (rnd() - 0.5),
                    rnd() * 0.5,
                    9.0 * far * (rnd() - 0.5),
                ];
                let r = f4.eval(&x4).unwrap();
                let (yl, yr) = reference(&f4, &x4);
                let b = eval_bound(&f4, &x4);
                assert!(
                    (r.y_l as f64 - yl).abs() <= b && (r.y_r as f64 - yr).abs() <= b,
                    "{x4:?}"
                );
                worst = worst.max((r.y_l as f64 - yl).abs().max((r.y_r as f64 - yr).abs()) / b);
            }
        }
        eprintln!("Fis::eval: worst error / bound = {worst:.3e}");
        assert!(worst > 0.0 && worst <= 1.0);
    }
}
