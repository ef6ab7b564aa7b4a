//! Type reduction (50)-(57) of a proportional footprint of uncertainty, without a sort.
//!
//! When every rule's lower firing is one constant `c` times its upper firing (grid rule bases
//! of (46) with the product t-norm: `c = lower_scale^INPUTS`), write `u_i` for the upper
//! firings. Then `y_l` is the unique root of the strictly decreasing
//!
//! `g_l(y) = sum_i u_i (theta_i - y) (c + (1 - c) [theta_i < y])`,
//!
//! the `c / (1 + c)` expectile of `theta` weighted by `u`, and `y_r` the root of
//! `g_r(y) = sum_i u_i (theta_i - y) (1 - (1 - c) [theta_i < y])`, the `1 / (1 + c)` expectile.
//! A Karnik–Mendel pass is a Newton step on `g`: classify `theta_i < t`, take the ratio
//!
//! `y = sum_i w_i u_i theta_i / sum_i w_i u_i`, `w_i = 1` or `c` by the class (50)-(51),
//!
//! computed from the sums `N_b`, `D_b` of `u theta` and `u` over the rules below the
//! threshold and `N_a`, `D_a` over the others: `y_l = (N_b + c N_a) / (D_b + c D_a)`,
//! `y_r = (c N_b + N_a) / (c D_b + D_a)` (one multiply and two adds per rule and pass; no
//! difference of totals, so no cancellation),
//!
//! and stop when the class of `y` is the class of `t` (the counts `#{theta_i < t}` and
//! `#{theta_i < y}` are equal: threshold sets are nested, so equal counts are equal sets, and
//! the next ratio would be the same bits). No sort is needed, and the basis vectors (53)-(57)
//! are `w_i u_i / sum` (N multiplies, two divisions).
//!
//! **Warm start.** Each system keeps its previous end points ([`WarmStart`]) as the first
//! threshold; `theta` and the inputs change little between control steps, so one ratio pass and
//! one counting pass usually settle it (measured: `docs/performance.md`). A cold start
//! thresholds at `+inf`, so its first ratio is the type-1 mean `sum u theta / sum u`, which lies
//! between `y_l` and `y_r`. The first ratio pass of both end points is fused with the
//! proportionality check.
//!
//! **Pass cap.** In exact arithmetic the iteration ends in at most `N` ratio passes (each is a
//! vertex ratio, and they decrease for `y_l`, increase for `y_r`). In f32 two partitions that
//! differ by a rule with `theta_i` within rounding of `y` can alternate; after `N + 1` ratio
//! passes the answer is the best ratio seen (smallest for `y_l`, largest for `y_r`) with the
//! partition that produced it. Such a rule moves the ratio by `u_i (1 - c) |theta_i - y| / sum`,
//! below the rounding of `y` itself, so the accuracy below holds at the cap too.
//!
//! **When it applies** (checked exactly on the data, every call; `docs/performance.md` gives
//! the cost): every `lower_i == c * upper_i` in f32 (bit for bit, as
//! [`super::RuleBase::firing_scaled`] computes it), `c` in `[2^-20, 1]`, every `upper_i >= 0`,
//! `2^-60 <= sum upper < inf`, and no product `upper_i theta_i` of non-zero factors below
//! the normal range (`2^-126`; it would carry less than 24 bits). Otherwise, or when a result is not finite (a non-finite or
//! huge consequent), the caller takes the general reducer, which gives the typed error or the
//! rescaled answer. Non-proportional footprints (uncertain mean or standard deviation) fail the
//! first condition and always take the general path; for a rule base of such sets `Fis` tests
//! the first rule ([`first_rule_proportional`]) before the whole check.
//!
//! # Accuracy (against the f64 brute force on the same f32 inputs)
//!
//! The four recursive sums each err by at most `M u` relative to the sums of their absolute
//! terms (`M <= N` firing rules, `u = 2^-24`), and combining them adds three roundings, so a
//! ratio errs by at most about `(2M + 3) u max|theta|` (the general reducers' direct
//! evaluation: `(2M + 1) u`); the optimal partition is found up to rules whose `theta_i` lies
//! within that of `y`, which move the ratio by a second-order amount. So
//!
//! `|y_l - y_l_f64| <= (6N + 3) u max|theta|` and the same for `y_r`,
//!
//! the general reducers' bound (module [`super::type_reduction`]); the test
//! `proportional_matches_brute_force` holds it (observed errors are far smaller).

use super::type_reduction::Reduction;

/// Smallest lower/upper ratio the fast path accepts (below it, `c * upper` loses digits).
const C_MIN: f32 = 1.0 / 1_048_576.0; // 2^-20
/// Smallest ratio denominator the fast path accepts (the firing sums stay normal).
const SUM_MIN: f32 = 8.673_617e-19; // 2^-60

/// The previous end points of one system, the first threshold of the next reduction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarmStart {
    y: [f32; 2],
}

impl Default for WarmStart {
    fn default() -> Self {
        Self::new()
    }
}

impl WarmStart {
    /// No previous answer: the next reduction starts from the type-1 mean (threshold `+inf`,
    /// see the module doc; not NaN, so that a fresh system equals itself).
    pub const fn new() -> Self {
        Self {
            y: [f32::INFINITY; 2],
        }
    }

    /// `[y_l, y_r]` of the last fast reduction (`+inf` before the first).
    pub fn end_points(&self) -> [f32; 2] {
        self.y
    }
}

/// The answer of one proportional reduction: end points, the thresholds whose partitions
/// produced them, and the normalisers of the basis vectors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Proportional {
    pub y_l: f32,
    pub y_r: f32,
    pub y: f32,
    /// Rules with `theta_i < t_l` take their upper firing for `y_l`, the others the lower.
    t_l: f32,
    /// Rules with `theta_i < t_r` take their lower firing for `y_r`, the others the upper.
    t_r: f32,
    inv_l: f32,
    inv_r: f32,
    c: f32,
    pub k_l: usize,
    pub k_r: usize,
    pub passes: u32,
}

/// The sums over the rules below the threshold `t` and over the others, and the count
/// below: `([sum_b u theta, sum_b u, sum_a u theta, sum_a u], #{theta_i < t})`. Two separate
/// recursive sums, no difference of totals: no cancellation, whatever `c`.
#[inline(always)]
fn split_sums(theta: &[f32], upper: &[f32], t: f32) -> ([f32; 4], usize) {
    let (mut nb, mut db, mut na, mut da, mut n) = (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0usize);
    for (&th, &u) in theta.iter().zip(upper) {
        let p = u * th;
        if th < t {
            nb += p;
            db += u;
            n += 1;
        } else {
            na += p;
            da += u;
        }
    }
    ([nb, db, na, da], n)
}

/// The ratio (50) for `y_l` (`left`: the rules below take `u`, the others `c u`) or (51) for
/// `y_r` (the rules below take `c u`) from the split sums: `(ratio, denominator)`.
#[inline(always)]
fn split_ratio(sums: [f32; 4], c: f32, left: bool) -> (f32, f32) {
    let [nb, db, na, da] = sums;
    let (num, den) = if left {
        (nb + c * na, db + c * da)
    } else {
        (c * nb + na, c * db + da)
    };
    (num / den, den)
}

#[inline(always)]
fn count_below(theta: &[f32], t: f32) -> usize {
    theta.iter().map(|&th| (th < t) as usize).sum()
}

/// One end point by the warm-started KM/Newton iteration (see the module doc), continuing from
/// a first ratio pass at threshold `t` that gave `(y, den, n)`. Returns `(y, threshold,
/// denominator, #{theta_i < threshold}, ratio passes)`.
fn solve_end(
    theta: &[f32],
    upper: &[f32],
    first: (f32, f32, f32, usize),
    c: f32,
    left: bool,
) -> (f32, f32, f32, usize, u32) {
    let cap = theta.len() as u32 + 1;
    let (mut y, mut t, mut den, mut n) = first;
    let mut best = (y, t, den, n);
    let mut passes = 1u32;
    // NaN (a degenerate denominator) ends the search: the caller then takes the general path.
    while y.is_finite() && count_below(theta, y) != n && passes < cap {
        t = y;
        let (sums, k) = split_sums(theta, upper, t);
        (y, den) = split_ratio(sums, c, left);
        n = k;
        passes += 1;
        let better = if left { y < best.0 } else { y > best.0 };
        if better || best.0.is_nan() {
            best = (y, t, den, n);
        }
    }
    (best.0, best.1, best.2, best.3, passes)
}

/// Whether the first rule meets [`reduce`]'s proportionality condition (`upper >= 0`, `lower
/// == c * upper` in f32): when it does not, `reduce` declines the firing. A cheap test for
/// footprints that are not proportional by construction (module doc, "When it applies").
pub(crate) fn first_rule_proportional(lower: &[f32], upper: &[f32], c: f32) -> bool {
    match (lower.first(), upper.first()) {
        (Some(&l), Some(&u)) => rule_proportional(l, u, c),
        _ => true,
    }
}

/// [`reduce`]'s proportionality condition for one rule: `upper >= 0` and `lower == c * upper`
/// in f32. NaN fails both comparisons.
#[inline(always)]
fn rule_proportional(l: f32, u: f32, c: f32) -> bool {
    u >= 0.0 && l == c * u
}

/// The fast reduction of a proportional firing (module doc), or `None` when it does not apply
/// or its answer would not be finite (then the general reducer answers). Updates `warm`.
pub(crate) fn reduce(
    theta: &[f32],
    lower: &[f32],
    upper: &[f32],
    c: f32,
    warm: &mut WarmStart,
) -> Option<Proportional> {
    if theta.len() != upper.len() || lower.len() != upper.len() || !(C_MIN..=1.0).contains(&c) {
        return None;
    }
    // A cold start thresholds at +inf: every rule "below", so the first ratio of both end
    // points is the type-1 mean `sum u theta / sum u`, which lies between y_l and y_r.
    let start = |w: f32| if w.is_finite() { w } else { f32::INFINITY };
    let (tl, tr) = (start(warm.y[0]), start(warm.y[1]));
    // Pass 0, fused: the proportionality check and the split sums of both end points' first
    // ratio.
    let (mut l4, mut r4) = ([0.0f32; 4], [0.0f32; 4]);
    let (mut kl, mut kr) = (0usize, 0usize);
    let mut proportional = true;
    for ((&th, &l), &u) in theta.iter().zip(lower).zip(upper) {
        // An infinite `u` makes a sum infinite (checked below).
        proportional &= rule_proportional(l, u, c);
        let p = u * th;
        // A product below the normal range (a tiny consequent on a small firing) has lost
        // bits the bound does not allow for: the general reducer answers then.
        proportional &= !(p.abs() < f32::MIN_POSITIVE && th != 0.0 && u != 0.0);
        if th < tl {
            l4[0] += p;
            l4[1] += u;
            kl += 1;
        } else {
            l4[2] += p;
            l4[3] += u;
        }
        if th < tr {
            r4[0] += p;
            r4[1] += u;
            kr += 1;
        } else {
            r4[2] += p;
            r4[3] += u;
        }
    }
    let (yl0, dl0) = split_ratio(l4, c, true);
    let (yr0, dr0) = split_ratio(r4, c, false);
    // Both denominators lie in [c sum u, sum u]: finite and not tiny keeps every sum normal.
    if !(proportional && dl0 >= SUM_MIN && dr0 >= SUM_MIN && dl0.is_finite() && dr0.is_finite()) {
        return None;
    }
    let (yl, t_l, den_l, k_l, pl) = solve_end(theta, upper, (yl0, tl, dl0, kl), c, true);
    let (yr, t_r, den_r, k_r, pr) = solve_end(theta, upper, (yr0, tr, dr0, kr), c, false);
    if !(yl.is_finite() && yr.is_finite()) {
        return None;
    }
    // As in the general reducers, y_l <= y_r is held exactly (rounding can cross them by an
    // ulp when c is close to 1). Unlike them, no clamp to the consequents' range: that would
    // cost a min/max per rule for an ulp (every ratio is a weighted mean of theta).
    let (mut yl, mut yr) = (yl, yr);
    if yl > yr {
        let mid = 0.5 * yl + 0.5 * yr;
        yl = mid;
        yr = mid;
    }
    warm.y = [yl, yr];
    Some(Proportional {
        y_l: yl,
        y_r: yr,
        y: 0.5 * yl + 0.5 * yr,
        t_l,
        t_r,
        inv_l: 1.0 / den_l,
        inv_r: 1.0 / den_r,
        c,
        k_l,
        k_r,
        passes: pl + pr,
    })
}

impl Proportional {
    /// The weights of rule `i`'s basis entries: `(W_l,i, W_r,i)`.
    #[inline(always)]
    fn weights(&self, th: f32, u: f32) -> (f32, f32) {
        let wl = u * if th < self.t_l { 1.0 } else { self.c };
        let wr = u * if th < self.t_r { self.c } else { 1.0 };
        (wl * self.inv_l, wr * self.inv_r)
    }

    /// Writes the mean basis `W = (W_l + W_r) / 2` (57) in rule order.
    pub fn mean_basis(&self, theta: &[f32], upper: &[f32], w: &mut [f32]) {
        for ((&th, &u), w) in theta.iter().zip(upper).zip(w.iter_mut()) {
            let (wl, wr) = self.weights(th, u);
            *w = 0.5 * wl + 0.5 * wr;
        }
    }

    /// The full [`Reduction`] (both basis vectors and their mean), written into `out`.
    pub fn write<const N: usize>(
        &self,
        theta: &[f32; N],
        upper: &[f32; N],
        out: &mut Reduction<N>,
    ) {
        for i in 0..N {
            let (wl, wr) = self.weights(theta[i], upper[i]);
            out.w_l[i] = wl;
            out.w_r[i] = wr;
            out.w[i] = 0.5 * wl + 0.5 * wr;
        }
        out.y_l = self.y_l;
        out.y_r = self.y_r;
        out.y = self.y;
        out.k_l = self.k_l;
        out.k_r = self.k_r;
        out.iterations = self.passes;
    }
}

#[cfg(test)]
mod tests {
    use super::super::type_reduction::tests::brute;
    use super::super::{Firing, SortOrder, TypeReducer};
    use super::*;
    use proptest::prelude::*;

    const U: f64 = 1.0 / 16_777_216.0;

    fn run(theta: &[f32], up: &[f32], c: f32, warm: &mut WarmStart) -> Option<Proportional> {
        let lo: Vec<f32> = up.iter().map(|&u| c * u).collect();
        reduce(theta, &lo, up, c, warm)
    }

    #[test]
    fn two_rules_by_hand_and_declines() {
        // theta = [0, 1], upper 1, c = 0.5: y_l = 1/3, y_r = 2/3 (the general test's system).
        let mut w = WarmStart::new();
        let p = run(&[0.0, 1.0], &[1.0, 1.0], 0.5, &mut w).unwrap();
        assert!((p.y_l - 1.0 / 3.0).abs() < 1e-7 && (p.y_r - 2.0 / 3.0).abs() < 1e-7);
        assert_eq!((p.k_l, p.k_r), (1, 1));
        assert_eq!(w.end_points(), [p.y_l, p.y_r]);
        // Not proportional (one lower bound off by one ulp): declined, exactly.
        let lo = [0.5, f32::from_bits(0.5f32.to_bits() + 1)];
        assert!(reduce(&[0.0, 1.0], &lo, &[1.0, 1.0], 0.5, &mut w).is_none());
        // Non-finite consequent, no rule firing, NaN firing, c out of range: declined.
        assert!(run(&[0.0, f32::NAN], &[1.0, 1.0], 0.5, &mut w).is_none());
        assert!(run(&[0.0, f32::INFINITY], &[1.0, 0.0], 0.5, &mut w).is_none());
        assert!(run(&[0.0, 1.0], &[0.0, 0.0], 0.5, &mut w).is_none());
        assert!(run(&[0.0, 1.0], &[f32::NAN, 1.0], 0.5, &mut w).is_none());
        assert!(run(&[0.0, 1.0], &[1.0, 1.0], 0.0, &mut w).is_none());
        assert!(run(&[f32::MAX, f32::MAX], &[1.0, 1.0], 0.5, &mut w).is_none());
        // Type 1: both end points the weighted mean, bit for bit.
        let p = run(&[0.0, 1.0, 5.0], &[1.0, 0.5, 0.25], 1.0, &mut w).unwrap();
        assert_eq!(p.y_l, p.y_r);
    }

    /// Consequents drifting slowly (as under the adaptive laws) and inputs moving: the warm
    /// start settles most reductions with one ratio pass per end point.
    /// A tiny consequent on a small firing: the product `u theta` (2.6e-45) is subnormal and
    /// would put `y_l` at 3.95e-30 instead of the exact 3.645141e-30 (a case proptest found,
    /// outside the bound by 1e6x). The fast path declines; the general reducer is exact here.
    #[test]
    fn subnormal_products_take_the_general_path() {
        let (theta, up, c) = ([3.645141e-30f32], [7.097387e-16f32], 0.4096f32);
        let lo = [c * up[0]];
        assert!(reduce(&theta, &lo, &up, c, &mut WarmStart::new()).is_none());
        let mut o = crate::fuzzy::DynSortOrder::new();
        let (mut wl, mut wr) = ([0.0f32; 1], [0.0f32; 1]);
        let g = TypeReducer::Exact
            .reduce_slice(&theta, &lo, &up, &mut o, &mut wl, &mut wr)
            .unwrap();
        assert_eq!((g.y_l, g.y_r), (theta[0], theta[0]));
        // A normal product of the same consequent still takes the fast path.
        let up = [0.5f32];
        let lo = [c * up[0]];
        let r = reduce(&theta, &lo, &up, c, &mut WarmStart::new()).unwrap();
        assert_eq!((r.y_l, r.y_r), (theta[0], theta[0]));
    }

    #[test]
    fn warm_start_needs_one_pass_when_little_changes() {
        let mut w = WarmStart::new();
        let (mut one, mut total) = (0u32, 0u32);
        for k in 0..2000 {
            let t = k as f32 * 1e-3;
            let theta: [f32; 81] = core::array::from_fn(|i| ((i as f32) * 0.7 + t).sin() * 3.0);
            let up: [f32; 81] = core::array::from_fn(|i| {
                let d = (i as f32 - 40.0 - 10.0 * t.sin()) / 12.0;
                (-0.5 * d * d).exp()
            });
            let p = run(&theta, &up, 0.4096, &mut w).unwrap();
            total += 1;
            if p.passes == 2 {
                one += 1;
            }
        }
        std::eprintln!("warm start: {one} of {total} reductions with one pass per end");
        assert!(one * 10 >= total * 9, "{one} of {total}");
    }

    /// `(theta, upper, c, warm start)`.
    type System = (Vec<f32>, Vec<f32>, f32, Option<(f32, f32)>);

    fn system() -> impl Strategy<Value = System> {
        (1usize..=120, 0u8..4, 0u8..3, 0u8..5).prop_flat_map(|(n, tkind, fkind, ckind)| {
            let theta = prop::collection::vec(
                match tkind {
                    0 => (-5i32..=5).prop_map(|v| v as f32).boxed(),
                    1 => (-1e6f32..1e6).boxed(),
                    2 => (-1.0f32..1.0).boxed(),
                    _ => (-30.0f32..30.0, -1.0f32..1.0)
                        .prop_map(|(e, s)| s * libm::powf(10.0, e))
                        .boxed(),
                },
                n,
            );
            let up = prop::collection::vec(
                (0.0f32..1.0, 0u8..10, -25.0f32..0.0).prop_map(move |(u, z, e)| match fkind {
                    0 => u,
                    1 => u * libm::powf(10.0, e),
                    _ => {
                        if z < 3 {
                            0.0
                        } else {
                            u
                        }
                    }
                }),
                n,
            );
            let c = match ckind {
                0 => Just(0.4096f32).boxed(),
                1 => Just(0.64f32).boxed(),
                2 => Just(1.0f32).boxed(),
                3 => (1e-6f32..1.0).boxed(),
                _ => Just(0.8f32).boxed(),
            };
            let warm = prop::option::of((-2.0f32..2.0, -2.0f32..2.0));
            (theta, up, c, warm)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(3000)))]

        /// The stated bound against the f64 brute force (cold and arbitrary warm starts), the
        /// basis vectors, and agreement with the general exact reducer.
        #[test]
        fn proportional_matches_brute_force((theta, up, c, warm) in system()) {
            let n = theta.len();
            let lo: Vec<f32> = up.iter().map(|&u| c * u).collect();
            let mut w = WarmStart::new();
            if let Some((a, b)) = warm {
                w.y = [a, b];
            }
            let s: f32 = up.iter().sum();
            let r = reduce(&theta, &lo, &up, c, &mut w);
            let Some(r) = r else {
                // Declined only for a tiny ratio (a denominator below 2^-60 >= c sum u) or a
                // product u theta of non-zero factors below the normal range.
                let subnormal = theta.iter().zip(&up).any(|(&t, &u)| {
                    t != 0.0 && u != 0.0 && ((t as f64) * (u as f64)).abs() < f32::MIN_POSITIVE as f64
                });
                prop_assert!(c < C_MIN || (c as f64) * (s as f64) < 2.0 * SUM_MIN as f64 || subnormal);
                return Ok(());
            };
            let (bl, br) = brute(&theta, &lo, &up);
            let tmax = theta.iter().fold(0.0f64, |a, &t| a.max((t as f64).abs()));
            let bound = (6.0 * n as f64 + 3.0) * U * tmax;
            prop_assert!((r.y_l as f64 - bl).abs() <= bound, "y_l {} vs {} ({:e})", r.y_l, bl, bound);
            prop_assert!((r.y_r as f64 - br).abs() <= bound, "y_r {} vs {} ({:e})", r.y_r, br, bound);
            prop_assert!(r.y_l <= r.y_r);
            prop_assert!(r.passes <= 2 * (n as u32 + 1));
            let mut wm = vec![0.0f32; n];
            r.mean_basis(&theta, &up, &mut wm);
            let sm: f64 = wm.iter().map(|&v| v as f64).sum();
            prop_assert!((sm - 1.0).abs() <= (n as f64 + 2.0) * U);
            let dot: f64 = wm.iter().zip(&theta).map(|(&v, &t)| v as f64 * t as f64).sum();
            prop_assert!((dot - r.y as f64).abs() <= bound);
            for i in 0..n {
                prop_assert!(wm[i] >= 0.0 && (up[i] > 0.0 || wm[i] == 0.0));
            }
            // The general reducer on the same firing.
            let mut o = crate::fuzzy::DynSortOrder::new();
            let (mut wl, mut wr) = (vec![0.0f32; n], vec![0.0f32; n]);
            let g = TypeReducer::Exact.reduce_slice(&theta, &lo, &up, &mut o, &mut wl, &mut wr).unwrap();
            prop_assert!(((g.y_l - r.y_l) as f64).abs() <= 2.0 * bound);
            prop_assert!(((g.y_r - r.y_r) as f64).abs() <= 2.0 * bound);
        }
    }

    /// Through `Fis`: a non-proportional firing (what an uncertain-mean or uncertain-std set
    /// gives) takes the general reducer, bit for bit; a proportional one the fast path.
    #[test]
    fn fis_detects_proportional_firings_exactly() {
        use super::super::{Fis2x3, RuleBase};
        let rules = RuleBase::uniform([(-1.0, 1.0), (-2.0, 2.0)], 0.8).unwrap();
        let theta: [f32; 9] = core::array::from_fn(|i| (i as f32 * 0.37).sin());
        let mut fis = Fis2x3::new(rules, theta, TypeReducer::KarnikMendel).unwrap();
        let f = rules.firing_scaled(&[0.3, -0.4]).unwrap();
        assert_eq!(rules.lower_ratio(), 0.8f32 * 0.8);
        let c = rules.lower_ratio();
        assert!(f.lower.iter().zip(&f.upper).all(|(&l, &u)| l == c * u));
        let fast = fis.eval_firing(&f).unwrap();
        assert!(fis.warm_start().end_points()[0].is_finite());
        let general = TypeReducer::KarnikMendel
            .reduce(&theta, &f, &mut SortOrder::new())
            .unwrap();
        assert!((fast.y_l - general.y_l).abs() <= 1e-6 && (fast.y_r - general.y_r).abs() <= 1e-6);
        // Lower bounds from another footprint: not c * upper anywhere.
        let mut g: Firing<9> = f;
        for (l, &u) in g.lower.iter_mut().zip(&f.upper) {
            *l = 0.5 * u * u;
        }
        let mut twin = fis;
        let via_fis = fis.eval_firing(&g).unwrap();
        let direct = TypeReducer::KarnikMendel
            .reduce(&theta, &g, &mut SortOrder::new())
            .unwrap();
        assert_eq!(via_fis, direct);
        let mut w = [0.0f32; 9];
        let y = twin.eval_mean_into(&g, &mut w).unwrap();
        assert_eq!((y.to_bits(), w), (direct.y.to_bits(), direct.w));
    }

    /// On a rule base of uncertain-std sets `Fis` tests the first rule before the fast path
    /// (`Fis::fast_path`). A firing that is proportional after all (here the proportional rule
    /// base's own) still takes the fast path, the same bits as on the proportional rule base;
    /// one proportional at its first rule only takes the general reducer, bit for bit.
    #[test]
    fn uncertain_std_rule_bases_keep_the_fast_path_for_proportional_firings() {
        use super::super::{Fis2x3, RuleBase};
        let ranges = [(-1.0, 1.0), (-2.0, 2.0)];
        let prop = RuleBase::uniform(ranges, 1.0).unwrap();
        let usd = RuleBase::uniform_with_std_ratio(ranges, 1.0, 0.6).unwrap();
        assert!(prop.is_proportional() && !usd.is_proportional());
        let theta: [f32; 9] = core::array::from_fn(|i| (i as f32 * 0.37).sin());
        let f = prop.firing_scaled(&[0.3, -0.4]).unwrap();
        let mut on_prop = Fis2x3::new(prop, theta, TypeReducer::Exact).unwrap();
        let mut on_usd = Fis2x3::new(usd, theta, TypeReducer::Exact).unwrap();
        assert_eq!(
            on_usd.eval_firing(&f).unwrap(),
            on_prop.eval_firing(&f).unwrap()
        );
        assert!(on_usd.warm_start().end_points()[0].is_finite());
        let mut g = f;
        for l in g.lower.iter_mut().skip(1) {
            *l *= 0.5;
        }
        assert!(first_rule_proportional(
            &g.lower,
            &g.upper,
            usd.lower_ratio()
        ));
        let mut fresh = Fis2x3::new(usd, theta, TypeReducer::Exact).unwrap();
        let via_fis = fresh.eval_firing(&g).unwrap();
        let direct = TypeReducer::Exact
            .reduce(&theta, &g, &mut SortOrder::new())
            .unwrap();
        assert_eq!(via_fis, direct);
        assert!(!fresh.warm_start().end_points()[0].is_finite());
    }
}
