//! Grid rule bases and firing intervals, equations (45), (47) and (48).
//!
//! A [`RuleBase<INPUTS, MFS, N>`] has `MFS` interval type-2 Gaussian sets (46) per input and one
//! rule (45) per combination of sets, `N = MFS^INPUTS` rules in all. Rule `L` (0-based) uses set
//! `j_p` on input `p`, where `L = sum_p j_p * MFS^(INPUTS - 1 - p)`: the first input is the most
//! significant digit, the last input varies fastest (row-major order).
//!
//! The firing interval of a rule is the product t-norm of its memberships, (47) for the lower
//! and (48) for the upper bound. Each membership value is computed once per input and set
//! (`INPUTS * MFS` calls of `expf`), and the products are built by expanding the grid one input
//! at a time (`N + N/MFS + ...` multiplications, fewer than `2N`).
//!
//! # Accuracy
//!
//! Each firing bound is a product of `INPUTS` memberships: its relative error against f64 is at
//! most the sum of the membership bounds of [`super::sets`] plus `(INPUTS - 1) u` for the
//! products (`u = 2^-24`), as long as the result stays in the f32 normal range. The test
//! `firing_accuracy` holds it.
//!
//! Far from every centre the products underflow (with 4 inputs, about 6.6 standard deviations
//! from the nearest centre on every input is enough). [`RuleBase::firing_scaled`] avoids that:
//! it divides each input's memberships by that input's largest one (in the exponent, so no
//! underflow), which multiplies every firing by the same positive constant. The type
//! reduction (50)-(57) is a ratio of firings, so `y_l`, `y_r` and the basis vectors do not
//! change, and in a grid rule base the rule made of each input's closest set then fires with
//! exactly 1: no rule base can be "all zero" for finite inputs.

use super::sets::{uniform_partition, It2Gaussian};
use super::FuzzyError;

/// The firing interval `[f_lower^L, f_upper^L]` of every rule, in rule order ((47), (48)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Firing<const N: usize> {
    /// Lower firing strengths `f_lower^L`, (47).
    pub lower: [f32; N],
    /// Upper firing strengths `f_upper^L`, (48).
    pub upper: [f32; N],
}

impl<const N: usize> Firing<N> {
    /// A firing interval with every bound zero.
    pub const fn zero() -> Self {
        Self {
            lower: [0.0; N],
            upper: [0.0; N],
        }
    }
}

/// A grid of interval type-2 TSK rules (45) over `INPUTS` inputs with `MFS` Gaussian sets each:
/// `N = MFS^INPUTS` rules, checked by the constructors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RuleBase<const INPUTS: usize, const MFS: usize, const N: usize> {
    sets: [[It2Gaussian; MFS]; INPUTS],
    lower_scale: f32,
    /// **Ours**: lower-MF standard deviation over the upper one (1 = the paper's (46)).
    lower_std_ratio: f32,
}

/// `MFS^INPUTS`, or `None` on overflow.
const fn grid_size(inputs: usize, mfs: usize) -> Option<usize> {
    let mut n: usize = 1;
    let mut i = 0;
    while i < inputs {
        n = match n.checked_mul(mfs) {
            Some(v) => v,
            None => return None,
        };
        i += 1;
    }
    Some(n)
}

impl<const INPUTS: usize, const MFS: usize, const N: usize> RuleBase<INPUTS, MFS, N> {
    /// A rule base from explicit sets, `sets[p][j]` being set `j` of input `p`, and the height
    /// ratio `lower_scale` of the lower membership functions (the paper's 0.8; 1 gives type 1).
    ///
    /// Errors: [`FuzzyError::InvalidSize`] unless `INPUTS >= 1`, `MFS >= 1` and
    /// `N == MFS^INPUTS <= 65535`; [`FuzzyError::InvalidSet`] for a non-finite mean or a
    /// non-positive standard deviation; [`FuzzyError::InvalidLowerScale`] unless
    /// `0 <= lower_scale <= 1`.
    pub fn new(sets: [[It2Gaussian; MFS]; INPUTS], lower_scale: f32) -> Result<Self, FuzzyError> {
        if INPUTS == 0 || MFS == 0 || grid_size(INPUTS, MFS) != Some(N) || N > u16::MAX as usize {
            return Err(FuzzyError::InvalidSize);
        }
        if !(0.0..=1.0).contains(&lower_scale) {
            return Err(FuzzyError::InvalidLowerScale);
        }
        for input in &sets {
            for s in input {
                s.validate()?;
            }
        }
        Ok(Self {
            sets,
            lower_scale,
            lower_std_ratio: 1.0,
        })
    }

    /// A rule base whose lower membership functions are `lower_scale * exp(-1/2 ((x - m) /
    /// (lower_std_ratio * sigma))^2)`: Gaussians with an uncertain standard deviation (the
    /// standard interval type-2 form of Mendel's book) and, with `lower_scale < 1`, an
    /// uncertain height too. `lower_std_ratio = 1` is [`Self::new`]. With `lower_std_ratio <
    /// 1` the lower firing is no constant multiple of the upper one ([`Self::is_proportional`]
    /// is false), so only the general reducers apply.
    ///
    /// Errors: as [`Self::new`], and [`FuzzyError::InvalidLowerScale`] unless
    /// `0 < lower_std_ratio <= 1`.
    pub fn with_std_ratio(
        sets: [[It2Gaussian; MFS]; INPUTS],
        lower_scale: f32,
        lower_std_ratio: f32,
    ) -> Result<Self, FuzzyError> {
        if !(lower_std_ratio > 0.0 && lower_std_ratio <= 1.0) {
            return Err(FuzzyError::InvalidLowerScale);
        }
        let mut rb = Self::new(sets, lower_scale)?;
        rb.lower_std_ratio = lower_std_ratio;
        Ok(rb)
    }

    /// [`Self::uniform`] with the lower standard deviation `lower_std_ratio` times the upper
    /// one (see [`Self::with_std_ratio`]).
    pub fn uniform_with_std_ratio(
        ranges: [(f32, f32); INPUTS],
        lower_scale: f32,
        lower_std_ratio: f32,
    ) -> Result<Self, FuzzyError> {
        let u = Self::uniform(ranges, lower_scale)?;
        Self::with_std_ratio(u.sets, lower_scale, lower_std_ratio)
    }

    /// The lower-MF standard deviation over the upper one (1 = (46)).
    pub fn lower_std_ratio(&self) -> f32 {
        self.lower_std_ratio
    }

    /// True when every rule's lower firing is the constant `lower_scale^INPUTS` times its upper
    /// firing (the sets of (46), `lower = c * upper`): then a fast path may replace the general
    /// type reduction. False for uncertain-standard-deviation sets.
    pub fn is_proportional(&self) -> bool {
        self.lower_std_ratio == 1.0
    }

    /// A rule base whose `MFS` sets per input have evenly spaced means over `ranges[p] = (lo,
    /// hi)` (the first at `lo`, the last at `hi`) and a common standard deviation chosen so that
    /// neighbouring upper MFs cross at 1/2: `std = spacing / sqrt(8 ln 2)`. With `MFS == 1` the
    /// single set sits at the middle of the range with `std = (hi - lo) / sqrt(8 ln 2)`.
    ///
    /// The paper only says "three type-2 MFs per input"; this is our documented choice.
    ///
    /// Errors: as [`Self::new`], and [`FuzzyError::InvalidSet`] unless `lo < hi`, both finite.
    pub fn uniform(ranges: [(f32, f32); INPUTS], lower_scale: f32) -> Result<Self, FuzzyError> {
        let mut sets = [[It2Gaussian::new(0.0, 1.0); MFS]; INPUTS];
        for (row, &(lo, hi)) in sets.iter_mut().zip(&ranges) {
            uniform_partition(lo, hi, row)?;
        }
        Self::new(sets, lower_scale)
    }

    /// The sets, `sets()[p][j]` being set `j` of input `p`.
    pub fn sets(&self) -> &[[It2Gaussian; MFS]; INPUTS] {
        &self.sets
    }

    /// The height ratio of the lower membership functions, (46).
    pub fn lower_scale(&self) -> f32 {
        self.lower_scale
    }

    /// The ratio `c = lower_scale^INPUTS` of every rule's lower firing to its upper one (47)-(48)
    /// with the product t-norm. The firings compute each lower bound as `c * upper` with this
    /// `c`, bit for bit, which is what lets the type reduction detect a proportional firing
    /// exactly ([`super::Fis::eval_firing`]).
    pub fn lower_ratio(&self) -> f32 {
        lower_ratio(self.lower_scale, INPUTS)
    }

    /// The set indices `j_p` of rule `rule` (0-based), in input order.
    pub fn rule_sets(&self, rule: usize) -> [usize; INPUTS] {
        let mut digits = [0usize; INPUTS];
        let mut r = rule;
        for d in digits.iter_mut().rev() {
            *d = r % MFS;
            r /= MFS;
        }
        digits
    }

    /// The firing intervals (47)-(48) of every rule at the crisp input `x` (singleton
    /// fuzzification, product t-norm), exactly as the paper writes them. Far from every centre
    /// they underflow to zero; see [`Self::firing_scaled`].
    ///
    /// Errors: [`FuzzyError::NonFiniteInput`] if any input is NaN or infinite.
    pub fn firing(&self, x: &[f32; INPUTS]) -> Result<Firing<N>, FuzzyError> {
        check_inputs(x)?;
        let mut mu = [[0.0f32; MFS]; INPUTS];
        for ((row, sets), &xp) in mu.iter_mut().zip(&self.sets).zip(x) {
            for (m, s) in row.iter_mut().zip(sets) {
                *m = s.upper(xp);
            }
        }
        if !self.is_proportional() {
            let mut lo = [[0.0f32; MFS]; INPUTS];
            let k = self.lower_exponent_factor();
            for ((row, sets), &xp) in lo.iter_mut().zip(&self.sets).zip(x) {
                for (m, s) in row.iter_mut().zip(sets) {
                    *m = libm::expf(k * s.log_upper(xp));
                }
            }
            return Ok(self.grid_products_apart(&mu, &lo));
        }
        Ok(self.grid_products(&mu))
    }

    /// `1 / lower_std_ratio^2`: the lower MF's exponent over the upper one's.
    fn lower_exponent_factor(&self) -> f32 {
        1.0 / (self.lower_std_ratio * self.lower_std_ratio)
    }

    /// Rule products of separately given upper and lower memberships (the lower ones before
    /// `lower_scale`).
    fn grid_products_apart(
        &self,
        up: &[[f32; MFS]; INPUTS],
        lo: &[[f32; MFS]; INPUTS],
    ) -> Firing<N> {
        let mut f = Firing::<N>::zero();
        expand(&mut f.upper, up.as_flattened(), MFS);
        expand(&mut f.lower, lo.as_flattened(), MFS);
        let c = self.lower_ratio();
        for l in f.lower.iter_mut() {
            *l *= c;
        }
        f
    }

    /// The firing intervals (47)-(48) multiplied by one positive constant, `1 / prod_p max_j
    /// mu_upper_pj(x_p)`, computed without underflow: the largest upper firing is exactly 1.
    /// The type reduction (50)-(57) gives the same `y_l`, `y_r`, `W` for both (it is a ratio),
    /// so this is what [`super::Fis::eval`] uses.
    ///
    /// Errors: [`FuzzyError::NonFiniteInput`] if any input is NaN or infinite.
    pub fn firing_scaled(&self, x: &[f32; INPUTS]) -> Result<Firing<N>, FuzzyError> {
        let mut f = Firing::<N>::zero();
        self.firing_scaled_into(x, &mut f)?;
        Ok(f)
    }

    /// [`Self::firing_scaled`] written into `out` (the same bits; no firing interval on the
    /// caller's stack: 648 B for 81 rules). On an error `out` is left as it was.
    pub fn firing_scaled_into(
        &self,
        x: &[f32; INPUTS],
        out: &mut Firing<N>,
    ) -> Result<(), FuzzyError> {
        check_inputs(x)?;
        let mut mu = [[0.0f32; MFS]; INPUTS];
        let mut lower = [[0.0f32; MFS]; INPUTS];
        for (((row, lo), sets), &xp) in mu.iter_mut().zip(lower.iter_mut()).zip(&self.sets).zip(x) {
            let mut amax = f32::NEG_INFINITY;
            for (m, s) in row.iter_mut().zip(sets) {
                let a = s.log_upper(xp);
                *m = a;
                amax = amax.max(a);
            }
            if !amax.is_finite() {
                // |x - m| / std overflowed for every set: the input is out of any sane range.
                return Err(FuzzyError::NonFiniteInput);
            }
            if !self.is_proportional() {
                // lower exponent k a <= a <= amax: the scaled lower MF stays in [0, 1]
                let k = self.lower_exponent_factor();
                for (l, &a) in lo.iter_mut().zip(row.iter()) {
                    *l = libm::expf(k * a - amax);
                }
            }
            for m in row.iter_mut() {
                *m = libm::expf(*m - amax);
            }
        }
        if !self.is_proportional() {
            *out = self.grid_products_apart(&mu, &lower);
            return Ok(());
        }
        self.grid_products_into(&mu, out);
        Ok(())
    }

    /// Expands the per-input upper memberships into the rule products (48), and the lower
    /// bounds (47) `prod_p (lower_scale mu_p) = lower_scale^INPUTS prod_p mu_p` as
    /// [`Self::lower_ratio`] times the upper one (one rounding instead of `INPUTS`, and the
    /// exact proportionality the fast type reduction checks).
    fn grid_products(&self, mu: &[[f32; MFS]; INPUTS]) -> Firing<N> {
        let mut f = Firing::<N>::zero();
        self.grid_products_into(mu, &mut f);
        f
    }

    /// [`Self::grid_products`] written into `f` (from zero, the same bits).
    fn grid_products_into(&self, mu: &[[f32; MFS]; INPUTS], f: &mut Firing<N>) {
        *f = Firing::<N>::zero();
        expand(&mut f.upper, mu.as_flattened(), MFS);
        scale_into(&mut f.lower, &f.upper, self.lower_ratio());
    }
}

/// `lower_scale^inputs`, by repeated multiplication (the same bits wherever it is computed).
fn lower_ratio(lower_scale: f32, inputs: usize) -> f32 {
    let mut c = 1.0f32;
    for _ in 0..inputs {
        c *= lower_scale;
    }
    c
}

/// `lower[i] = c * upper[i]`.
fn scale_into(lower: &mut [f32], upper: &[f32], c: f32) {
    for (l, &u) in lower.iter_mut().zip(upper) {
        *l = c * u;
    }
}

fn check_inputs(x: &[f32]) -> Result<(), FuzzyError> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(FuzzyError::NonFiniteInput)
    }
}

/// In-place grid expansion: `out[L] = prod_p mu[p * mfs + j_p(L)]`, first input most
/// significant. Processing input `p` turns the `count` products of inputs `0..p` into
/// `count * mfs` products; writing from the back never overwrites a product still to be read.
///
/// Every caller passes `out.len() >= mfs^(mu.len() / mfs)` (`N == MFS^INPUTS` is checked by
/// [`RuleBase::new`], `grid_size` by [`grid_firing`]). The accesses go through `get` so that
/// the firmware has no bounds-check panic: a grid larger than `out` (not reachable) stops the
/// expansion, leaving `out` partly written.
fn expand(out: &mut [f32], mu: &[f32], mfs: usize) {
    let Some(first) = out.first_mut() else {
        return;
    };
    if mfs == 0 {
        return;
    }
    *first = 1.0;
    let mut count = 1usize;
    for row in mu.chunks_exact(mfs) {
        for i in (0..count).rev() {
            let Some(&base) = out.get(i) else { return };
            let Some(block) = out.get_mut(i * mfs..(i + 1) * mfs) else {
                return;
            };
            for (o, &m) in block.iter_mut().zip(row).rev() {
                *o = base * m;
            }
        }
        count *= mfs;
    }
}

/// Firing intervals of a grid rule base whose size is known only at run time (the command
/// line): `x.len()` inputs, `mfs` sets per input, `sets[p * mfs + j]` being set `j` of input
/// `p`, and `lower.len() == upper.len() == mfs^x.len() <= 256` rules, in the rule order of
/// [`RuleBase`]. With `scaled`, as [`RuleBase::firing_scaled`], else as [`RuleBase::firing`];
/// the same arithmetic, so the same bits.
///
/// Errors: [`FuzzyError::InvalidSize`], [`FuzzyError::InvalidSet`],
/// [`FuzzyError::InvalidLowerScale`], [`FuzzyError::NonFiniteInput`].
pub fn grid_firing(
    sets: &[It2Gaussian],
    mfs: usize,
    lower_scale: f32,
    x: &[f32],
    scaled: bool,
    lower: &mut [f32],
    upper: &mut [f32],
) -> Result<(), FuzzyError> {
    const MAX: usize = super::MAX_DYN_RULES;
    let inputs = x.len();
    if inputs == 0
        || mfs == 0
        || sets.len() != inputs * mfs
        || sets.len() > MAX
        || grid_size(inputs, mfs) != Some(upper.len())
        || upper.len() > MAX
        || lower.len() != upper.len()
    {
        return Err(FuzzyError::InvalidSize);
    }
    if !(0.0..=1.0).contains(&lower_scale) {
        return Err(FuzzyError::InvalidLowerScale);
    }
    for s in sets {
        s.validate()?;
    }
    check_inputs(x)?;
    let mut mu = [0.0f32; MAX];
    for ((row, sets), &xp) in mu.chunks_exact_mut(mfs).zip(sets.chunks_exact(mfs)).zip(x) {
        if scaled {
            let mut amax = f32::NEG_INFINITY;
            for (m, s) in row.iter_mut().zip(sets) {
                let a = s.log_upper(xp);
                *m = a;
                amax = amax.max(a);
            }
            if !amax.is_finite() {
                return Err(FuzzyError::NonFiniteInput);
            }
            for m in row.iter_mut() {
                *m = libm::expf(*m - amax);
            }
        } else {
            for (m, s) in row.iter_mut().zip(sets) {
                *m = s.upper(xp);
            }
        }
    }
    expand(upper, &mu[..inputs * mfs], mfs);
    scale_into(lower, upper, lower_ratio(lower_scale, inputs));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uncertain-standard-deviation sets: `lower <= upper`, the lower firing is the product of
    /// the narrower Gaussians (checked against a direct evaluation), it is *not* a constant
    /// multiple of the upper firing, `is_proportional` says so, and the scaled firing is the
    /// unscaled one times one constant for both bounds.
    #[test]
    fn uncertain_std_sets_are_not_proportional() {
        let ranges = [(-1.0f32, 1.0f32), (-2.0, 2.0)];
        let prop = RuleBase::<2, 3, 9>::uniform(ranges, 0.8).unwrap();
        assert!(prop.is_proportional());
        let rb = RuleBase::<2, 3, 9>::uniform_with_std_ratio(ranges, 1.0, 0.7).unwrap();
        assert!(!rb.is_proportional());
        assert_eq!(rb.lower_std_ratio(), 0.7);
        assert!(RuleBase::<2, 3, 9>::uniform_with_std_ratio(ranges, 1.0, 0.0).is_err());
        assert!(RuleBase::<2, 3, 9>::uniform_with_std_ratio(ranges, 1.0, 1.5).is_err());
        let mut ratios = std::vec::Vec::new();
        for &x in &[[0.3f32, -0.7], [-0.9, 1.9], [0.05, 0.0]] {
            let f = rb.firing(&x).unwrap();
            let fs = rb.firing_scaled(&x).unwrap();
            for l in 0..9 {
                let js = rb.rule_sets(l);
                let mut lo = 1.0f64;
                for p in 0..2 {
                    let st = rb.sets()[p][js[p]];
                    let d = (x[p] as f64 - st.mean as f64) / (0.7 * st.std as f64);
                    lo *= (-0.5 * d * d).exp();
                }
                assert!(f.lower[l] <= f.upper[l]);
                assert!(
                    (f.lower[l] as f64 - lo).abs() <= 1e-5 * lo + 1e-30,
                    "rule {l}: {} vs {lo}",
                    f.lower[l]
                );
                if f.upper[l] > 1e-20 {
                    ratios.push(f.lower[l] / f.upper[l]);
                    // scaling by one constant: same ratio for the scaled firing
                    let c = fs.upper[l] / f.upper[l];
                    assert!((fs.lower[l] - c * f.lower[l]).abs() <= 1e-5 * fs.lower[l].max(1e-30));
                }
            }
        }
        let (mn, mx) = ratios
            .iter()
            .fold((f32::INFINITY, 0.0f32), |(a, b), &r| (a.min(r), b.max(r)));
        assert!(
            mx - mn > 0.3,
            "lower/upper ratio barely varies: [{mn}, {mx}]"
        );
    }

    const U: f64 = 1.0 / 16_777_216.0;

    fn rb2() -> RuleBase<2, 3, 9> {
        RuleBase::uniform([(-1.0, 1.0), (-2.0, 2.0)], 0.8).unwrap()
    }

    #[test]
    fn size_is_checked() {
        let s = [[It2Gaussian::new(0.0, 1.0); 3]; 2];
        assert_eq!(
            RuleBase::<2, 3, 8>::new(s, 0.8),
            Err(FuzzyError::InvalidSize)
        );
        assert!(RuleBase::<2, 3, 9>::new(s, 0.8).is_ok());
        assert_eq!(
            RuleBase::<2, 3, 9>::new(s, 1.5),
            Err(FuzzyError::InvalidLowerScale)
        );
        assert_eq!(
            RuleBase::<2, 3, 9>::new(s, f32::NAN),
            Err(FuzzyError::InvalidLowerScale)
        );
        assert_eq!(
            RuleBase::<2, 3, 9>::uniform([(1.0, 1.0), (0.0, 1.0)], 0.8),
            Err(FuzzyError::InvalidSet)
        );
    }

    #[test]
    fn uniform_sets_cross_at_half() {
        let rb = rb2();
        let s = rb.sets();
        assert_eq!(s[0][0].mean, -1.0);
        assert_eq!(s[0][1].mean, 0.0);
        assert_eq!(s[0][2].mean, 1.0);
        assert_eq!(s[1][2].mean, 2.0);
        let mid = s[0][0].upper(-0.5);
        assert!((mid - 0.5).abs() < 1e-6, "{mid}");
        assert!((s[0][1].upper(-0.5) - 0.5).abs() < 1e-6);
    }

    #[test]
    fn firing_matches_rule_by_rule_products() {
        let rb =
            RuleBase::<3, 3, 27>::uniform([(-1.0, 1.0), (0.0, 4.0), (-5.0, -1.0)], 0.8).unwrap();
        let x = [0.3, 2.7, -4.1];
        let f = rb.firing(&x).unwrap();
        for l in 0..27 {
            let js = rb.rule_sets(l);
            let mut up = 1.0f64;
            for p in 0..3 {
                let s = rb.sets()[p][js[p]];
                let d = (x[p] as f64 - s.mean as f64) / s.std as f64;
                up *= (-0.5 * d * d).exp();
            }
            let lo = 0.8f64.powi(3) * up;
            assert!(
                ((f.upper[l] as f64) - up).abs() <= 40.0 * U * up,
                "rule {l}"
            );
            assert!(
                ((f.lower[l] as f64) - lo).abs() <= 40.0 * U * up,
                "rule {l}"
            );
            assert!(f.lower[l] <= f.upper[l]);
        }
        // Rule order: the last input varies fastest.
        assert_eq!(rb.rule_sets(1), [0, 0, 1]);
        assert_eq!(rb.rule_sets(3), [0, 1, 0]);
        assert_eq!(rb.rule_sets(26), [2, 2, 2]);
    }

    #[test]
    fn firing_accuracy() {
        // Bound: sum over inputs of (1 + 4 a_p) 2u, plus (INPUTS - 1) u for the products,
        // plus the lower-scale rounding(s).
        let rb = RuleBase::<4, 3, 81>::uniform([(-1.0, 1.0); 4], 0.8).unwrap();
        for k in 0..200 {
            let t = k as f32 * 0.037;
            let x = [
                libm::sinf(t) * 1.3,
                libm::cosf(1.7 * t),
                t * 0.01 - 1.0,
                0.2,
            ];
            let f = rb.firing(&x).unwrap();
            for l in 0..81 {
                let js = rb.rule_sets(l);
                let mut up = 1.0f64;
                let mut bound = 3.0 * U;
                for p in 0..4 {
                    let s = rb.sets()[p][js[p]];
                    let d = (x[p] as f64 - s.mean as f64) / s.std as f64;
                    let a = 0.5 * d * d;
                    up *= (-a).exp();
                    bound += (1.0 + 4.0 * a) * 2.0 * U;
                }
                let lo = 0.8f64.powi(4) * up;
                assert!(((f.upper[l] as f64) - up).abs() <= bound * up);
                assert!(((f.lower[l] as f64) - lo).abs() <= (bound + 5.0 * U) * lo);
            }
        }
    }

    #[test]
    fn scaled_firing_is_a_constant_multiple() {
        let rb = rb2();
        let x = [0.4, -1.1];
        let f = rb.firing(&x).unwrap();
        let g = rb.firing_scaled(&x).unwrap();
        let gmax = g.upper.iter().fold(0.0f32, |a, &b| a.max(b));
        assert_eq!(gmax, 1.0);
        let c = f.upper[0] / g.upper[0];
        for l in 0..9 {
            assert!((f.upper[l] - c * g.upper[l]).abs() <= 1e-6 * f.upper[l].max(1e-30));
            assert!((f.lower[l] - c * g.lower[l]).abs() <= 1e-6 * f.lower[l].max(1e-30));
        }
        // Far away: the literal firing underflows, the scaled one does not.
        let far = [1e3, -1e3];
        assert!(rb.firing(&far).unwrap().upper.iter().all(|&v| v == 0.0));
        let g = rb.firing_scaled(&far).unwrap();
        assert_eq!(g.upper[6], 1.0); // sets (2, 0): closest on both inputs
    }

    #[test]
    fn non_finite_inputs_are_rejected() {
        let rb = rb2();
        assert_eq!(rb.firing(&[f32::NAN, 0.0]), Err(FuzzyError::NonFiniteInput));
        assert_eq!(
            rb.firing(&[0.0, f32::INFINITY]),
            Err(FuzzyError::NonFiniteInput)
        );
        assert_eq!(
            rb.firing_scaled(&[f32::NEG_INFINITY, 0.0]),
            Err(FuzzyError::NonFiniteInput)
        );
        assert_eq!(
            rb.firing_scaled(&[f32::MAX, 0.0]),
            Err(FuzzyError::NonFiniteInput)
        );
    }

    #[test]
    fn dynamic_grid_firing_matches_the_const_one() {
        let rb =
            RuleBase::<4, 3, 81>::uniform([(-1.0, 1.0), (0.0, 2.0), (-3.0, 3.0), (5.0, 6.0)], 0.8)
                .unwrap();
        let flat: Vec<It2Gaussian> = rb.sets().iter().flatten().copied().collect();
        let x = [0.3, 1.9, -2.0, 5.2];
        for scaled in [false, true] {
            let f = if scaled {
                rb.firing_scaled(&x)
            } else {
                rb.firing(&x)
            }
            .unwrap();
            let mut lo = [0.0f32; 81];
            let mut up = [0.0f32; 81];
            grid_firing(&flat, 3, 0.8, &x, scaled, &mut lo, &mut up).unwrap();
            assert_eq!((lo, up), (f.lower, f.upper));
        }
        let mut lo = [0.0f32; 80];
        let mut up = [0.0f32; 80];
        assert_eq!(
            grid_firing(&flat, 3, 0.8, &x, false, &mut lo, &mut up),
            Err(FuzzyError::InvalidSize)
        );
        let mut lo = [0.0f32; 81];
        let mut up = [0.0f32; 81];
        assert_eq!(
            grid_firing(
                &flat,
                3,
                0.8,
                &[0.0, f32::NAN, 0.0, 0.0],
                false,
                &mut lo,
                &mut up
            ),
            Err(FuzzyError::NonFiniteInput)
        );
    }
}
