//! Type reduction of an interval type-2 TSK system with crisp consequents, equations (49)-(57)
//! and the two Karnik–Mendel listings of section 4.
//!
//! Given consequents `theta^L` and firing intervals `[f_lower^L, f_upper^L]`, the type-reduced
//! set is the interval `[y_l, y_r]` with
//!
//! - `y_r = max` over firings `f^L` in their intervals of `sum f theta / sum f` (51): sorted by
//!   ascending `theta`, the first `k_r` rules take their lower firing and the rest their upper;
//! - `y_l = min` of the same ratio (50): the first `k_l` rules take their upper firing and the
//!   rest their lower;
//! - the basis vectors `W_l`, `W_r` (53)-(55) are those optimal firings divided by their sum,
//!   `W = (W_l + W_r) / 2` and `y = W^T theta = (y_l + y_r) / 2` (57).
//!
//! Three methods find the switch points `k_l`, `k_r` ([`TypeReducer`]):
//!
//! - [`TypeReducer::KarnikMendel`]: the paper's listing. Start from `f = (f_lower + f_upper)/2`,
//!   locate `k` with `theta^k <= y' <= theta^(k+1)`, recompute `y''` with the switch at `k`, stop
//!   when `y'' == y'` (or `k` repeats, which gives the same `y''`), else iterate. At most
//!   `N + 2` passes (it converges in at most `N` in exact arithmetic; the cap also stops a
//!   rounding cycle).
//! - [`TypeReducer::EnhancedKarnikMendel`]: Wu & Mendel (2009): start at `k = round(N/2.4)`
//!   (`y_l`) and `round(N/1.7)` (`y_r`), update the sums incrementally with only the rules
//!   between the old and the new switch. The incremental sums drift in f32, so when it stops,
//!   KM passes on fresh sums confirm the switch (and continue if it moved).
//! - [`TypeReducer::Exact`]: evaluates every switch point `1..M-1` with prefix and suffix sums
//!   (`M <= N` the rules that fire): `M - 1` divisions for each end point and no data-dependent
//!   iteration, so the cost depends only on `M` and is bounded by the `M = N` case. What a
//!   worst-case execution time budget wants.
//!
//! Two f32 safeguards, found by the property tests, complete both iterative methods (the paper
//! is silent; in exact arithmetic they never change the answer):
//!
//! - when `y'` equals one or more consequents exactly, "locate `k`" is ambiguous across that
//!   block of ties; both ends are evaluated and the better one taken;
//! - at the end, a neighbour check moves `k` to `k - 1` or `k + 1` while that is strictly
//!   better (firings spanning 20 decades can put a rounded `y'` on the wrong side of `theta^k`,
//!   a false fixed point).
//!
//! `iterations` counts ratio evaluations of both end points (including the neighbour check):
//! at most `2 (2 (N + 2) + 2)` for KM and `2 (3 (N + 2) + 2)` for EKM. On the 9-rule example of
//! `methods_agree_on_a_fuzzy_like_system`, KM takes 7 and EKM 10.
//!
//! All three end the same way: the result (`y_l`, `y_r`, `W_l`, `W_r`) is computed from the
//! switch points by one direct pass ([`Reduction`]), so when they agree on `k_l`, `k_r` the
//! answers are bit-identical, and they agree on `y_l`, `y_r` to the bound below in any case.
//!
//! # Preparation shared by the three methods
//!
//! 1. Checks: `theta` finite ([`FuzzyError::NonFiniteConsequent`]); every firing finite with
//!    `0 <= f_lower <= f_upper` ([`FuzzyError::InvalidFiring`]); some `f_upper > 0`
//!    ([`FuzzyError::NoRuleFires`]). No NaN ever comes out, and nothing panics.
//! 2. Exact rescaling by powers of two: firings so that the largest upper one is in `[1/2, 1)`,
//!    consequents so that the largest `|theta|` is in `[1/2, 1)`. The ratios (50)-(53) do not
//!    change (firings) or scale exactly (consequents), and no sum can overflow for any finite
//!    input.
//! 3. The sort order of `theta` is kept in a [`SortOrder`] between calls and repaired by
//!    insertion sort: `theta` changes slowly between control steps, so the repair costs `N - 1`
//!    comparisons and a few moves ([`SortOrder::last_moves`] counts them).
//! 4. Rules whose upper firing is zero take no part in any ratio; they are left out of the
//!    switch search (their `W` entries are 0). With `M` the number of remaining rules, every
//!    candidate denominator is then positive.
//!
//! Ties in `theta` need nothing special: `y_l`, `y_r` are unique, only the switch index among
//! tied rules may differ between methods (a rule with `theta^L == y` does not move the ratio).
//!
//! # Switch point convention
//!
//! `k_l` (`k_r`) is the number of rules, in ascending order of `theta` among *all* `N` rules,
//! before the first firing rule that takes its lower (upper) firing for `y_l` (`y_r`): the
//! first `k_l` rules take their upper firing for `y_l`, the first `k_r` their lower one for
//! `y_r` (the paper's `k'` and `k`, `1 <= k <= N - 1` whenever at least two rules fire). With
//! one firing rule at 1-based position `p`, `W_l = W_r` select it, `k_l = p` and `k_r = p - 1`.
//!
//! # Accuracy (f32 against an f64 reference on the same f32 inputs)
//!
//! With `u = 2^-24` and `M <= N` firing rules, one direct evaluation of a ratio errs by at most
//! `e = (2M + 1) u max|theta|`; picking the best switch point on computed values can lose
//! another `2e`. So for all three methods
//!
//! `|y_l - y_l_f64| <= (6N + 3) u max|theta|` and the same for `y_r`,
//!
//! as long as no firing that matters is more than `2^100` times smaller than the largest upper
//! firing (below that, f32 subnormals lose digits). Each `W` entry errs by at most
//! `(M + 2) u` relative. The property test `all_methods_match_brute_force` holds these bounds
//! against an f64 enumeration of every switch point; observed errors are one or two orders of
//! magnitude smaller.

use super::rule_base::Firing;
use super::FuzzyError;
use crate::math::clamp;

/// Largest rule count of the slice-based entry points ([`TypeReducer::reduce_slice`]).
pub const MAX_DYN_RULES: usize = 256;

/// A type-reduction method; all three give the same answer (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TypeReducer {
    /// The paper's Karnik–Mendel iteration, started at the mid-point firings.
    KarnikMendel,
    /// Enhanced Karnik–Mendel (Wu & Mendel, 2009).
    EnhancedKarnikMendel,
    /// Every switch point by prefix sums: a fixed operation count for a given size.
    #[default]
    Exact,
}

impl TypeReducer {
    /// All methods, in a fixed order.
    pub const ALL: [TypeReducer; 3] = [
        TypeReducer::KarnikMendel,
        TypeReducer::EnhancedKarnikMendel,
        TypeReducer::Exact,
    ];

    /// Short name: `"km"`, `"ekm"` or `"exact"`.
    pub const fn name(self) -> &'static str {
        match self {
            TypeReducer::KarnikMendel => "km",
            TypeReducer::EnhancedKarnikMendel => "ekm",
            TypeReducer::Exact => "exact",
        }
    }

    /// The method named `"km"`, `"ekm"` or `"exact"`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// The ascending order of the consequents, kept between calls and repaired by insertion sort.
///
/// `as_slice()[i]` is the rule with the `i`-th smallest `theta` (ties keep their previous
/// relative order, so the order is deterministic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SortOrder<const N: usize> {
    perm: [u16; N],
    moves: u32,
}

impl<const N: usize> Default for SortOrder<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> SortOrder<N> {
    /// The identity order (rule `i` at position `i`). Sizes above 65535 are rejected by
    /// [`TypeReducer::reduce`].
    pub const fn new() -> Self {
        let mut perm = [0u16; N];
        let mut i = 0;
        while i < N {
            perm[i] = i as u16;
            i += 1;
        }
        Self { perm, moves: 0 }
    }

    /// Rule indices in ascending order of `theta` (as of the last repair).
    pub fn as_slice(&self) -> &[u16] {
        &self.perm
    }

    /// How many single-position moves the last insertion-sort repair made (0 when the order
    /// was still right; `N (N - 1) / 2` at worst).
    pub fn last_moves(&self) -> u32 {
        self.moves
    }

    /// Repairs the order for `theta` by insertion sort and returns the number of moves.
    /// `theta` must be free of NaN (a NaN compares as "not less" and stays where it is).
    pub fn repair(&mut self, theta: &[f32; N]) -> u32 {
        self.moves = insertion_sort(&mut self.perm, theta);
        self.moves
    }
}

/// A [`SortOrder`] for the slice-based entry points, any size up to [`MAX_DYN_RULES`].
/// A call with another size than the previous one starts again from the identity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DynSortOrder {
    perm: [u16; MAX_DYN_RULES],
    len: usize,
    moves: u32,
}

impl Default for DynSortOrder {
    fn default() -> Self {
        Self::new()
    }
}

impl DynSortOrder {
    /// An empty order (set up by the first call).
    pub const fn new() -> Self {
        Self {
            perm: [0; MAX_DYN_RULES],
            len: 0,
            moves: 0,
        }
    }

    /// Rule indices in ascending order of `theta` (as of the last call).
    pub fn as_slice(&self) -> &[u16] {
        &self.perm[..self.len]
    }

    /// Moves made by the last repair (see [`SortOrder::last_moves`]).
    pub fn last_moves(&self) -> u32 {
        self.moves
    }

    fn prepare(&mut self, n: usize) -> &mut [u16] {
        if self.len != n {
            for (i, p) in self.perm[..n].iter_mut().enumerate() {
                *p = i as u16;
            }
            self.len = n;
        }
        &mut self.perm[..n]
    }
}

/// The result of a type reduction, (50)-(57). The vectors are in RULE order (index `L` is rule
/// `L` of the rule base), not in sorted order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reduction<const N: usize> {
    /// Left end point `y_l`, (50).
    pub y_l: f32,
    /// Right end point `y_r`, (51).
    pub y_r: f32,
    /// Crisp output `y = (y_l + y_r) / 2`, (57).
    pub y: f32,
    /// Switch point of `y_l` (see the module doc for the convention).
    pub k_l: usize,
    /// Switch point of `y_r`.
    pub k_r: usize,
    /// Passes of the iterative methods, both end points together (0 for [`TypeReducer::Exact`]).
    pub iterations: u32,
    /// Left basis vector `W_l`, (53)-(54): sums to 1, `y_l = W_l^T theta`.
    pub w_l: [f32; N],
    /// Right basis vector `W_r`, (53), (55): sums to 1, `y_r = W_r^T theta`.
    pub w_r: [f32; N],
    /// Mean basis vector `W = (W_l + W_r) / 2`, (57): what the adaptive laws use.
    pub w: [f32; N],
}

impl<const N: usize> Reduction<N> {
    /// Every field zero (an output slot for [`super::Fis::eval_firing_into`]).
    pub const fn zero() -> Self {
        Self {
            y_l: 0.0,
            y_r: 0.0,
            y: 0.0,
            k_l: 0,
            k_r: 0,
            iterations: 0,
            w_l: [0.0; N],
            w_r: [0.0; N],
            w: [0.0; N],
        }
    }
}

/// The scalar part of a reduction, returned by the slice-based entry point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReductionSummary {
    /// Left end point `y_l`, (50).
    pub y_l: f32,
    /// Right end point `y_r`, (51).
    pub y_r: f32,
    /// `y = (y_l + y_r) / 2`, (57).
    pub y: f32,
    /// Switch point of `y_l`.
    pub k_l: usize,
    /// Switch point of `y_r`.
    pub k_r: usize,
    /// Passes of the iterative methods (0 for the exact method).
    pub iterations: u32,
}

impl TypeReducer {
    /// Type-reduces the rules with consequents `theta` and firing intervals `f`, repairing
    /// `order` on the way. See the module doc for checks, accuracy and conventions.
    ///
    /// Errors: [`FuzzyError::InvalidSize`] if `N == 0` or `N > 65535`,
    /// [`FuzzyError::NonFiniteConsequent`], [`FuzzyError::InvalidFiring`],
    /// [`FuzzyError::NoRuleFires`].
    pub fn reduce<const N: usize>(
        &self,
        theta: &[f32; N],
        f: &Firing<N>,
        order: &mut SortOrder<N>,
    ) -> Result<Reduction<N>, FuzzyError> {
        if N == 0 || N > u16::MAX as usize {
            return Err(FuzzyError::InvalidSize);
        }
        let mut th = [0.0f32; N];
        let mut lo = [0.0f32; N];
        let mut up = [0.0f32; N];
        let mut a = [0.0f32; N];
        let mut b = [0.0f32; N];
        let mut idx = [0u16; N];
        let mut pos = [0u16; N];
        let mut out = Reduction::zero();
        let mut scratch = Scratch {
            th: &mut th,
            lo: &mut lo,
            up: &mut up,
            a: &mut a,
            b: &mut b,
            idx: &mut idx,
            pos: &mut pos,
        };
        let (s, moves) = reduce_core(
            *self,
            theta,
            &f.lower,
            &f.upper,
            &mut order.perm,
            &mut scratch,
            &mut out.w_l,
            &mut out.w_r,
        )?;
        order.moves = moves;
        for i in 0..N {
            out.w[i] = 0.5 * out.w_l[i] + 0.5 * out.w_r[i];
        }
        out.y_l = s.y_l;
        out.y_r = s.y_r;
        out.y = s.y;
        out.k_l = s.k_l;
        out.k_r = s.k_r;
        out.iterations = s.iterations;
        Ok(out)
    }

    /// Slice-based type reduction for a size known only at run time (`1..=256` rules), e.g.
    /// the command line. `w_l` and `w_r` receive the basis vectors in rule order (they must
    /// have the length of `theta`).
    ///
    /// Errors: [`FuzzyError::InvalidSize`] for lengths that differ or are outside `1..=256`,
    /// and those of [`Self::reduce`].
    pub fn reduce_slice(
        &self,
        theta: &[f32],
        lower: &[f32],
        upper: &[f32],
        order: &mut DynSortOrder,
        w_l: &mut [f32],
        w_r: &mut [f32],
    ) -> Result<ReductionSummary, FuzzyError> {
        let n = theta.len();
        if n == 0 || n > MAX_DYN_RULES {
            return Err(FuzzyError::InvalidSize);
        }
        let mut th = [0.0f32; MAX_DYN_RULES];
        let mut lo = [0.0f32; MAX_DYN_RULES];
        let mut up = [0.0f32; MAX_DYN_RULES];
        let mut a = [0.0f32; MAX_DYN_RULES];
        let mut b = [0.0f32; MAX_DYN_RULES];
        let mut idx = [0u16; MAX_DYN_RULES];
        let mut pos = [0u16; MAX_DYN_RULES];
        let mut scratch = Scratch {
            th: &mut th[..n],
            lo: &mut lo[..n],
            up: &mut up[..n],
            a: &mut a[..n],
            b: &mut b[..n],
            idx: &mut idx[..n],
            pos: &mut pos[..n],
        };
        let perm = order.prepare(n);
        let (s, moves) = reduce_core(*self, theta, lower, upper, perm, &mut scratch, w_l, w_r)?;
        order.moves = moves;
        Ok(s)
    }
}

/// Working arrays, each at least as long as the rule count.
struct Scratch<'a> {
    /// Sorted, rescaled consequents of the firing rules.
    th: &'a mut [f32],
    /// Sorted, rescaled lower firings.
    lo: &'a mut [f32],
    /// Sorted, rescaled upper firings.
    up: &'a mut [f32],
    /// Suffix sums of numerators.
    a: &'a mut [f32],
    /// Suffix sums of denominators.
    b: &'a mut [f32],
    /// Rule index of each sorted firing rule.
    idx: &'a mut [u16],
    /// Position (0-based) of each sorted firing rule in the order of all rules.
    pos: &'a mut [u16],
}

/// Stable insertion sort of `perm` by `theta[perm[i]]`; returns the number of moves.
///
/// `perm` is a permutation of `0..theta.len()` (every caller keeps it so), and the write
/// position `j` never exceeds `i < perm.len()`. The accesses go through `get` anyway, so the
/// firmware has no bounds-check panic here: a rule index out of range would compare as "not
/// less" (like a NaN), and a write out of range (not reachable) would be skipped.
fn insertion_sort(perm: &mut [u16], theta: &[f32]) -> u32 {
    let key = |r: u16| theta.get(r as usize).copied().unwrap_or(f32::NAN);
    let mut moves = 0u32;
    for i in 1..perm.len() {
        let Some(&r) = perm.get(i) else { break };
        let t = key(r);
        let mut j = i;
        while let Some(&prev) = j.checked_sub(1).and_then(|k| perm.get(k)) {
            if t < key(prev) {
                if let Some(p) = perm.get_mut(j) {
                    *p = prev;
                }
                j -= 1;
                moves = moves.saturating_add(1);
            } else {
                break;
            }
        }
        if let Some(p) = perm.get_mut(j) {
            *p = r;
        }
    }
    moves
}

/// `2^e` such that `x * 2^e` is in `[1/2, 1)` for `x > 0` finite (0 for `x == 0`).
fn pow2_exponent(max_abs: f32) -> i32 {
    if max_abs > 0.0 {
        -libm::frexpf(max_abs).1
    } else {
        0
    }
}

/// A multiplier for an exact rescaling by `2^e`, when `2^e` is a normal f32.
fn pow2_factor(e: i32) -> Option<f32> {
    if (-126..=127).contains(&e) {
        Some(libm::scalbnf(1.0, e))
    } else {
        None
    }
}

#[inline]
fn rescale(x: f32, e: i32, factor: Option<f32>) -> f32 {
    match factor {
        Some(s) => x * s,
        None => libm::scalbnf(x, e),
    }
}

#[allow(clippy::too_many_arguments)]
fn reduce_core(
    method: TypeReducer,
    theta: &[f32],
    lower: &[f32],
    upper: &[f32],
    perm: &mut [u16],
    s: &mut Scratch<'_>,
    w_l: &mut [f32],
    w_r: &mut [f32],
) -> Result<(ReductionSummary, u32), FuzzyError> {
    let n = theta.len();
    if n == 0
        || lower.len() != n
        || upper.len() != n
        || perm.len() != n
        || w_l.len() != n
        || w_r.len() != n
        || s.th.len() < n
        || s.lo.len() < n
        || s.up.len() < n
        || s.a.len() < n
        || s.b.len() < n
        || s.idx.len() < n
        || s.pos.len() < n
    {
        return Err(FuzzyError::InvalidSize);
    }
    // 1. Checks. The running maxima take `a > max` rather than `f32::max`: the same value
    // here (neither operand is NaN, the values are >= +0), without a call to `fmaxf` per rule
    // on the M4F, which has no float max instruction (2 N calls per reduction).
    let mut theta_max = 0.0f32;
    for &t in theta {
        if !t.is_finite() {
            return Err(FuzzyError::NonFiniteConsequent);
        }
        let a = libm::fabsf(t);
        if a > theta_max {
            theta_max = a;
        }
    }
    let mut up_max = 0.0f32;
    for (&l, &u) in lower.iter().zip(upper) {
        // NaN fails every comparison, so it lands here too.
        if !(l >= 0.0 && l <= u && u.is_finite()) {
            return Err(FuzzyError::InvalidFiring);
        }
        if u > up_max {
            up_max = u;
        }
    }
    if up_max <= 0.0 {
        return Err(FuzzyError::NoRuleFires);
    }
    // 2. Exact power-of-two rescaling.
    let et = pow2_exponent(theta_max);
    let ef = pow2_exponent(up_max);
    let (ft, ff) = (pow2_factor(et), pow2_factor(ef));
    // 3. Sort repair.
    let moves = insertion_sort(perm, theta);
    // 4. Gather the firing rules in ascending order of theta. No indexing that can panic:
    // `perm` is a permutation of `0..n` and the scratch arrays hold `n` entries (checked
    // above), so the `InvalidSize` fallbacks below are not reachable; they keep the firmware
    // free of bounds-check panics.
    let mut m = 0usize;
    let mut dst =
        s.th.iter_mut()
            .zip(s.lo.iter_mut())
            .zip(s.up.iter_mut())
            .zip(s.idx.iter_mut())
            .zip(s.pos.iter_mut());
    for (p, &r) in perm.iter().enumerate() {
        let ri = r as usize;
        let (Some(&t), Some(&l), Some(&u)) = (theta.get(ri), lower.get(ri), upper.get(ri)) else {
            return Err(FuzzyError::InvalidSize);
        };
        let u = rescale(u, ef, ff);
        if u > 0.0 {
            let Some(((((th, lo), up), idx), pos)) = dst.next() else {
                return Err(FuzzyError::InvalidSize);
            };
            *th = rescale(t, et, ft);
            *lo = rescale(l, ef, ff);
            *up = u;
            *idx = r;
            *pos = p as u16;
            m += 1;
        }
    }
    if m == 0 {
        // Unreachable: the largest upper firing rescales to [1/2, 1). Kept as a typed answer.
        return Err(FuzzyError::NoRuleFires);
    }
    // The first `m` entries of each scratch array (all hold at least `n >= m`).
    let (Some(th), Some(lo), Some(up), Some(idx), Some(pos), Some(sa), Some(sb)) = (
        s.th.get(..m),
        s.lo.get(..m),
        s.up.get(..m),
        s.idx.get(..m),
        s.pos.get(..m),
        s.a.get_mut(..m),
        s.b.get_mut(..m),
    ) else {
        return Err(FuzzyError::InvalidSize);
    };
    let (kl, kr, iterations) = if m == 1 {
        (1, 0, 0)
    } else {
        match method {
            TypeReducer::Exact => {
                let kl = exact_switch(th, up, lo, sa, sb, Side::Left);
                let kr = exact_switch(th, lo, up, sa, sb, Side::Right);
                (kl, kr, 0)
            }
            TypeReducer::KarnikMendel => {
                let (kl, il) = km_switch(th, up, lo, Side::Left);
                let (kr, ir) = km_switch(th, lo, up, Side::Right);
                (kl, kr, il + ir)
            }
            TypeReducer::EnhancedKarnikMendel => {
                let (kl, il) = ekm_switch(th, up, lo, Side::Left);
                let (kr, ir) = ekm_switch(th, lo, up, Side::Right);
                (kl, kr, il + ir)
            }
        }
    };
    // 5. The result from the switch points, one direct pass each.
    let yl = basis(th, up, lo, idx, kl, w_l)?;
    let yr = basis(th, lo, up, idx, kr, w_r)?;
    // A weighted mean lies within the consequents it averages, and y_l <= y_r; rounding can
    // step an ulp outside (all theta tied, or lower == upper), so hold both exactly.
    let (Some(&tmin), Some(&tmax)) = (th.first(), th.last()) else {
        return Err(FuzzyError::NoRuleFires); // unreachable: m >= 1
    };
    let mut yl = clamp(yl, tmin, tmax);
    let mut yr = clamp(yr, tmin, tmax);
    if yl > yr {
        let mid = 0.5 * yl + 0.5 * yr;
        yl = mid;
        yr = mid;
    }
    let y_l = libm::scalbnf(yl, -et);
    let y_r = libm::scalbnf(yr, -et);
    let y = 0.5 * y_l + 0.5 * y_r;
    if !(y_l.is_finite() && y_r.is_finite() && y.is_finite()) {
        // Not reachable for checked inputs (every denominator is positive); typed, not NaN.
        return Err(FuzzyError::NonFiniteOutput);
    }
    // Switch points as positions among all rules (see the module doc); `k <= m` and `m >= 1`,
    // so the fallback 0 is not reachable.
    let to_full = |k: usize| match pos.get(k) {
        Some(&p) => p as usize,
        None => pos.last().map_or(0, |&p| p as usize + 1),
    };
    let summary = ReductionSummary {
        y_l,
        y_r,
        y,
        k_l: to_full(kl),
        k_r: to_full(kr),
        iterations,
    };
    Ok((summary, moves))
}

/// `(sum_{i<k} first_i th_i + sum_{i>=k} second_i th_i) / (same without th)`, the ratio with
/// the first `k` sorted rules on `first` and the rest on `second`. Recursive summation.
#[inline]
///
/// Here and in the other helpers `th`, `first`, `second` (and `a`, `b`, `idx`) have the same
/// length `M`; they are walked together by `zip`, so there is no bounds check to panic.
fn ratio(th: &[f32], first: &[f32], second: &[f32], k: usize) -> f32 {
    let mut num = 0.0f32;
    let mut den = 0.0f32;
    for (i, ((&t, &f1), &f2)) in th.iter().zip(first).zip(second).enumerate() {
        let f = if i < k { f1 } else { f2 };
        num += f * t;
        den += f;
    }
    num / den
}

/// Writes the basis vector of the switch `k` (first `k` on `first`, rest on `second`) into
/// `w` in rule order (0 for rules that do not fire) and returns `W^T theta`.
///
/// Errors: [`FuzzyError::InvalidSize`] if a rule index is outside `w` (not reachable: `idx`
/// holds rule indices `< N == w.len()`; typed instead of a bounds-check panic).
fn basis(
    th: &[f32],
    first: &[f32],
    second: &[f32],
    idx: &[u16],
    k: usize,
    w: &mut [f32],
) -> Result<f32, FuzzyError> {
    for v in w.iter_mut() {
        *v = 0.0;
    }
    let mut num = 0.0f32;
    let mut den = 0.0f32;
    for (i, ((&t, &f1), &f2)) in th.iter().zip(first).zip(second).enumerate() {
        let f = if i < k { f1 } else { f2 };
        num += f * t;
        den += f;
    }
    let inv = 1.0 / den;
    for (i, ((&f1, &f2), &r)) in first.iter().zip(second).zip(idx).enumerate() {
        let f = if i < k { f1 } else { f2 };
        *w.get_mut(r as usize).ok_or(FuzzyError::InvalidSize)? = f * inv;
    }
    Ok(num / den)
}

/// `k` in `1..=M-1` with `th[k-1] <= y <= th[k]` (the paper's step 2, 1-based `k`), clamped.
///
/// When `y` equals some consequents exactly, the paper's condition holds for every `k` across
/// that block of ties. In exact arithmetic the rules with `theta == y` are neutral, but in f32
/// `y` often equals `theta^k` only by rounding, and which way is right then depends on digits
/// f32 does not have (the property tests found both directions). So both ends of the block are
/// evaluated on fresh sums and the better one is taken (each evaluation counts as a pass).
#[inline]
fn locate(
    th: &[f32],
    first: &[f32],
    second: &[f32],
    y: f32,
    side: Side,
    passes: &mut u32,
) -> usize {
    let m = th.len();
    // Needs M >= 2 (the callers handle M == 1): then `.max(1).min(m - 1)` is `clamp(1, m - 1)`
    // without its `min <= max` assertion (a panic path in the firmware).
    let k_lo = th.partition_point(|&t| t < y).max(1).min(m - 1);
    let k_hi = th.partition_point(|&t| t <= y).max(1).min(m - 1);
    if k_lo == k_hi {
        return k_lo;
    }
    let y_lo = ratio(th, first, second, k_lo);
    let y_hi = ratio(th, first, second, k_hi);
    *passes += 2;
    if side.better(y_hi, y_lo) {
        k_hi
    } else {
        k_lo
    }
}

/// Which end point a search is for.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    /// `y_l`: minimise; the first `k` rules take the upper firing.
    Left,
    /// `y_r`: maximise; the first `k` rules take the lower firing.
    Right,
}

impl Side {
    #[inline]
    fn better(self, a: f32, b: f32) -> bool {
        match self {
            Side::Left => a < b,
            Side::Right => a > b,
        }
    }
}

/// Final neighbour check of the iterative methods: while a switch below or above `k`, reached
/// across neighbours of the same ratio (a rounding-level plateau), gives a strictly better
/// ratio (f32 rounding can make `y(k)` land exactly on `theta^k`, a false fixed point when the
/// firings span many decades), move there. `y(k)` is unimodal in `k`, so this ends at the
/// optimum; bounded by `cap` passes.
fn polish(
    th: &[f32],
    first: &[f32],
    second: &[f32],
    mut k: usize,
    side: Side,
    passes: &mut u32,
    cap: u32,
) -> usize {
    let m = th.len();
    let mut y = ratio(th, first, second, k);
    while *passes < cap {
        let mut moved = false;
        // Each direction is walked across a plateau: rules whose firing is below the rounding
        // of the sums (e.g. 1e-26 beside 1e-16) give neighbours with the same ratio to the
        // last bit, and the better switch can lie beyond them (found by the property test
        // `all_methods_match_brute_force`: KM stopped at a rounding-level fixed point and a
        // one-step check saw only the plateau; `km_crosses_a_rounding_plateau`).
        'dirs: for step in [usize::MAX, 1] {
            let mut cand = k;
            while *passes < cap {
                cand = cand.wrapping_add(step);
                if !(1..m).contains(&cand) {
                    break;
                }
                let yc = ratio(th, first, second, cand);
                *passes += 1;
                if side.better(yc, y) {
                    y = yc;
                    k = cand;
                    moved = true;
                    break 'dirs;
                }
                if yc != y {
                    break; // worse: this direction is done
                }
            }
        }
        if !moved {
            break;
        }
    }
    k
}

/// Every switch point `k in 1..M-1` by prefix sums of `first` and suffix sums of `second`:
/// returns the minimising (`y_l`) or maximising (`y_r`) `k`, first one on ties.
fn exact_switch(
    th: &[f32],
    first: &[f32],
    second: &[f32],
    a: &mut [f32],
    b: &mut [f32],
    side: Side,
) -> usize {
    let m = th.len();
    // a[i] = sum_{j>=i} second_j th_j, b[i] = sum_{j>=i} second_j.
    let mut sa = 0.0f32;
    let mut sb = 0.0f32;
    for (((&t, &f2), ai), bi) in th
        .iter()
        .zip(second)
        .zip(a.iter_mut())
        .zip(b.iter_mut())
        .rev()
    {
        sa += f2 * t;
        sb += f2;
        *ai = sa;
        *bi = sb;
    }
    let mut pa = 0.0f32;
    let mut pb = 0.0f32;
    let mut best_k = 1usize;
    let mut best = match side {
        Side::Left => f32::INFINITY,
        Side::Right => f32::NEG_INFINITY,
    };
    // k = 1..M-1: rule k-1 joins the prefix, the suffix starts at k.
    let suffix = a.iter().zip(b.iter()).skip(1);
    for (k, ((&t, &f1), (&ak, &bk))) in (1..m).zip(th.iter().zip(first).zip(suffix)) {
        pa += f1 * t;
        pb += f1;
        let y = (pa + ak) / (pb + bk);
        if side.better(y, best) {
            best = y;
            best_k = k;
        }
    }
    best_k
}

/// The paper's KM listing for one end point, then the neighbour check ([`polish`]): returns
/// the switch and the number of ratio evaluations.
fn km_switch(th: &[f32], first: &[f32], second: &[f32], side: Side) -> (usize, u32) {
    let m = th.len();
    // Step 1: mid-point firings.
    let mut num = 0.0f32;
    let mut den = 0.0f32;
    for ((&t, &f1), &f2) in th.iter().zip(first).zip(second) {
        let f = 0.5 * f1 + 0.5 * f2;
        num += f * t;
        den += f;
    }
    let mut y1 = num / den;
    let mut k_prev = usize::MAX;
    let cap = m as u32 + 2;
    let mut passes = 0u32;
    let mut k = 1;
    while passes < cap {
        // Step 2.
        k = locate(th, first, second, y1, side, &mut passes);
        if k == k_prev {
            break; // same switch, so y'' == y' (step 4)
        }
        // Step 3.
        let y2 = ratio(th, first, second, k);
        passes += 1;
        // Step 4.
        if y2 == y1 {
            break;
        }
        // Step 5.
        y1 = y2;
        k_prev = k;
    }
    let k = polish(th, first, second, k, side, &mut passes, 2 * cap);
    (k, passes)
}

/// Enhanced KM (Wu & Mendel 2009) for one end point. The sums are updated incrementally, which
/// drifts in f32, so the final switch is confirmed by KM passes on fresh sums and the
/// neighbour check ([`polish`]). Returns the switch and the number of passes.
fn ekm_switch(th: &[f32], first: &[f32], second: &[f32], side: Side) -> (usize, u32) {
    let m = th.len();
    // Step 1: k = round(M / 2.4) for y_l, round(M / 1.7) for y_r.
    let start = match side {
        Side::Left => m as f32 / 2.4,
        Side::Right => m as f32 / 1.7,
    };
    // M >= 2 here (see `locate`), so this is `clamp(1, m - 1)` without its panic path.
    let mut k = (libm::roundf(start) as usize).max(1).min(m - 1);
    // Step 2: a, b with the switch at k.
    let mut a = 0.0f32;
    let mut b = 0.0f32;
    for (i, ((&t, &f1), &f2)) in th.iter().zip(first).zip(second).enumerate() {
        let f = if i < k { f1 } else { f2 };
        a += f * t;
        b += f;
    }
    let cap = m as u32 + 2;
    let mut passes = 0u32;
    let mut y = a / b;
    while passes < cap {
        // Step 3: locate.
        let k2 = locate(th, first, second, y, side, &mut passes);
        passes += 1;
        // Step 4.
        if k2 == k {
            break;
        }
        // Step 5: move the switch from k to k2: rules k..k2 change from `second` to `first`
        // (or back), so only their differences enter the sums.
        let rules = th.iter().zip(first).zip(second);
        if k2 > k {
            for ((&t, &f1), &f2) in rules.take(k2).skip(k) {
                let d = f1 - f2;
                a += d * t;
                b += d;
            }
        } else {
            for ((&t, &f1), &f2) in rules.take(k).skip(k2) {
                let d = f1 - f2;
                a -= d * t;
                b -= d;
            }
        }
        // Step 6.
        k = k2;
        y = a / b;
        if b <= 0.0 || !y.is_finite() {
            break; // drifted sums; the confirmation below recomputes from scratch
        }
    }
    // Confirmation on fresh sums (KM passes from k), then the neighbour check.
    while passes < 2 * cap {
        let y2 = ratio(th, first, second, k);
        let k2 = locate(th, first, second, y2, side, &mut passes);
        passes += 1;
        if k2 == k {
            break;
        }
        k = k2;
    }
    let k = polish(th, first, second, k, side, &mut passes, 3 * cap);
    (k, passes)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The property test's case: firings from 1e-26 to 0.95, all lower firings 0. KM's loop
    /// stops at a false fixed point (`y(4)` rounds onto `theta^4`), and `y(2) == y(3)` to the
    /// last bit hid the optimum `k = 1` from a one-step neighbour check.
    #[test]
    fn km_crosses_a_rounding_plateau() {
        let theta = [0.0, -816017.9, -113385.89, -565573.8, 0.0, -441515.2];
        let lo = [0.0f32; 6];
        let up = [
            0.0,
            2.927888e-16,
            4.5335717e-5,
            9.4757675e-21,
            0.95471156,
            2.8471993e-26,
        ];
        let mut o = DynSortOrder::new();
        let (mut wl, mut wr) = (vec![0.0f32; 6], vec![0.0f32; 6]);
        for m in TypeReducer::ALL {
            let r = m
                .reduce_slice(&theta, &lo, &up, &mut o, &mut wl, &mut wr)
                .unwrap();
            assert_eq!(r.y_l, -816017.9, "{m:?}");
            assert_eq!(r.k_l, 1, "{m:?}");
        }
    }

    fn firing<const N: usize>(lo: [f32; N], up: [f32; N]) -> Firing<N> {
        Firing {
            lower: lo,
            upper: up,
        }
    }

    /// f64 brute force over every switch point: (y_l, y_r). Also the reference of the
    /// `Fis` tests in `fuzzy/mod.rs`, which pass f64 firings.
    pub(crate) fn brute<T: Copy + Into<f64>>(theta: &[T], lo: &[T], up: &[T]) -> (f64, f64) {
        let n = theta.len();
        let mut ix: Vec<usize> = (0..n).collect();
        ix.sort_by(|&a, &b| theta[a].into().partial_cmp(&theta[b].into()).unwrap());
        let mut yl = f64::INFINITY;
        let mut yr = f64::NEG_INFINITY;
        for k in 0..=n {
            let (mut nl, mut dl, mut nr, mut dr) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
            for (p, &r) in ix.iter().enumerate() {
                let (t, l, u): (f64, f64, f64) = (theta[r].into(), lo[r].into(), up[r].into());
                let (fl, fr) = if p < k { (u, l) } else { (l, u) };
                nl += fl * t;
                dl += fl;
                nr += fr * t;
                dr += fr;
            }
            if dl > 0.0 {
                yl = yl.min(nl / dl);
            }
            if dr > 0.0 {
                yr = yr.max(nr / dr);
            }
        }
        (yl, yr)
    }

    #[test]
    fn two_rules_by_hand() {
        // theta = [0, 1], firings [0.5, 1] each: y_l = (1*0 + 0.5*1)/1.5 = 1/3, y_r = 2/3.
        let f = firing([0.5, 0.5], [1.0, 1.0]);
        for m in TypeReducer::ALL {
            let mut o = SortOrder::new();
            let r = m.reduce(&[0.0, 1.0], &f, &mut o).unwrap();
            assert!((r.y_l - 1.0 / 3.0).abs() < 1e-7, "{m:?} {r:?}");
            assert!((r.y_r - 2.0 / 3.0).abs() < 1e-7, "{m:?} {r:?}");
            assert!((r.y - 0.5).abs() < 1e-7);
            assert_eq!((r.k_l, r.k_r), (1, 1));
            assert_eq!(r.w_l, [1.0 / 1.5, 0.5 / 1.5]);
            assert_eq!(r.w_r, [0.5 / 1.5, 1.0 / 1.5]);
            assert_eq!(r.w, [0.5, 0.5]);
        }
    }

    #[test]
    fn basis_is_in_rule_order() {
        // Same system, rules listed in descending theta.
        let f = firing([0.5, 0.5, 0.0], [1.0, 1.0, 0.0]);
        let mut o = SortOrder::new();
        let r = TypeReducer::Exact
            .reduce(&[1.0, 0.0, 5.0], &f, &mut o)
            .unwrap();
        assert_eq!(o.as_slice(), &[1, 0, 2]);
        assert!((r.y_l - 1.0 / 3.0).abs() < 1e-7);
        assert_eq!(r.w_l, [0.5 / 1.5, 1.0 / 1.5, 0.0]);
        assert_eq!(r.w_r, [1.0 / 1.5, 0.5 / 1.5, 0.0]);
        let dot: f32 = r.w.iter().zip([1.0, 0.0, 5.0]).map(|(w, t)| w * t).sum();
        assert!((dot - r.y).abs() < 1e-7);
    }

    #[test]
    fn degenerate_inputs_have_typed_answers() {
        let mut o = SortOrder::<3>::new();
        let th = [0.0, 1.0, 2.0];
        for m in TypeReducer::ALL {
            assert_eq!(
                m.reduce(&th, &Firing::zero(), &mut o),
                Err(FuzzyError::NoRuleFires)
            );
            let nan = firing([0.0, f32::NAN, 0.0], [1.0, 1.0, 1.0]);
            assert_eq!(m.reduce(&th, &nan, &mut o), Err(FuzzyError::InvalidFiring));
            let inf = firing([0.0, 0.0, 0.0], [1.0, f32::INFINITY, 1.0]);
            assert_eq!(m.reduce(&th, &inf, &mut o), Err(FuzzyError::InvalidFiring));
            let crossed = firing([0.0, 0.9, 0.0], [1.0, 0.5, 1.0]);
            assert_eq!(
                m.reduce(&th, &crossed, &mut o),
                Err(FuzzyError::InvalidFiring)
            );
            let neg = firing([-0.1, 0.0, 0.0], [1.0, 0.5, 1.0]);
            assert_eq!(m.reduce(&th, &neg, &mut o), Err(FuzzyError::InvalidFiring));
            let ok = firing([0.1, 0.1, 0.1], [1.0, 1.0, 1.0]);
            assert_eq!(
                m.reduce(&[0.0, f32::NAN, 1.0], &ok, &mut o),
                Err(FuzzyError::NonFiniteConsequent)
            );
            // One firing rule: its consequent, whatever the others.
            let one = firing([0.0, 0.0, 0.0], [0.0, 1e-30, 0.0]);
            let r = m.reduce(&th, &one, &mut o).unwrap();
            assert_eq!((r.y_l, r.y_r, r.y), (1.0, 1.0, 1.0));
            assert_eq!(r.w, [0.0, 1.0, 0.0]);
            assert_eq!((r.k_l, r.k_r), (2, 1));
            // All theta tied: that value.
            let r = m.reduce(&[3.0; 3], &ok, &mut o).unwrap();
            assert_eq!((r.y_l, r.y_r), (3.0, 3.0));
            // Lower firings all zero: y_l = min theta, y_r = max theta of the firing rules.
            let z = firing([0.0; 3], [0.5, 1.0, 0.25]);
            let r = m.reduce(&th, &z, &mut o).unwrap();
            assert_eq!((r.y_l, r.y_r), (0.0, 2.0), "{m:?}");
            // Extreme magnitudes: no overflow.
            let big = firing([f32::MAX / 2.0; 3], [f32::MAX; 3]);
            let r = m.reduce(&[-f32::MAX, 0.0, f32::MAX], &big, &mut o).unwrap();
            assert!(r.y_l.is_finite() && r.y_r.is_finite() && r.y_l < 0.0 && r.y_r > 0.0);
            let tiny = firing([1e-45; 3], [1e-45; 3]);
            let r = m.reduce(&[1e-40, 2e-40, 3e-40], &tiny, &mut o).unwrap();
            assert!(r.y_l > 0.0 && r.y_r > 0.0 && r.y.is_finite());
        }
    }

    #[test]
    fn methods_agree_on_a_fuzzy_like_system() {
        let theta = [3.0, -1.0, 0.5, 2.0, -2.5, 0.0, 1.5, -0.5, 4.0];
        let up = [0.1, 0.9, 0.3, 0.05, 0.6, 1.0, 0.2, 0.7, 0.01];
        let lo = up.map(|u| 0.64 * u);
        let f = firing(lo, up);
        let (bl, br) = brute(&theta, &lo, &up);
        let mut ys = [(0.0f32, 0.0f32); 3];
        for (i, m) in TypeReducer::ALL.into_iter().enumerate() {
            let r = m.reduce(&theta, &f, &mut SortOrder::new()).unwrap();
            assert!((r.y_l as f64 - bl).abs() < 1e-6, "{m:?}");
            assert!((r.y_r as f64 - br).abs() < 1e-6, "{m:?}");
            ys[i] = (r.y_l, r.y_r);
            if m != TypeReducer::Exact {
                assert!(r.iterations >= 2 && r.iterations <= 2 * (9 + 2) * 2);
            } else {
                assert_eq!(r.iterations, 0);
            }
        }
        assert_eq!(ys[0], ys[2]);
        assert_eq!(ys[1], ys[2]);
    }

    #[test]
    fn sort_repair_counts_moves() {
        let mut o = SortOrder::<5>::new();
        assert_eq!(o.repair(&[0.0, 1.0, 2.0, 3.0, 4.0]), 0);
        assert_eq!(o.repair(&[4.0, 3.0, 2.0, 1.0, 0.0]), 10);
        assert_eq!(o.as_slice(), &[4, 3, 2, 1, 0]);
        // A small change: one swap.
        assert_eq!(o.repair(&[4.0, 3.0, 0.5, 1.0, 0.0]), 1);
        assert_eq!(o.as_slice(), &[4, 2, 3, 1, 0]);
        // Ties keep their order.
        assert_eq!(o.repair(&[1.0; 5]), 0);
    }

    #[test]
    fn slice_entry_point_matches_const_one() {
        let theta = [3.0, -1.0, 0.5, 2.0, -2.5, 0.0];
        let up = [0.1, 0.9, 0.3, 0.05, 0.6, 1.0];
        let lo = [0.0, 0.5, 0.3, 0.01, 0.1, 0.2];
        let mut o = DynSortOrder::new();
        let mut wl = [0.0; 6];
        let mut wr = [0.0; 6];
        for m in TypeReducer::ALL {
            let r = m
                .reduce(&theta, &firing(lo, up), &mut SortOrder::new())
                .unwrap();
            let s = m
                .reduce_slice(&theta, &lo, &up, &mut o, &mut wl, &mut wr)
                .unwrap();
            assert_eq!((s.y_l, s.y_r, s.k_l, s.k_r), (r.y_l, r.y_r, r.k_l, r.k_r));
            assert_eq!((wl, wr), (r.w_l, r.w_r));
        }
        assert_eq!(
            TypeReducer::Exact.reduce_slice(&theta, &lo[..5], &up, &mut o, &mut wl, &mut wr),
            Err(FuzzyError::InvalidSize)
        );
        let big = [0.0f32; 257];
        let mut w = [0.0f32; 257];
        let mut w2 = [0.0f32; 257];
        assert_eq!(
            TypeReducer::Exact.reduce_slice(&big, &big, &big, &mut o, &mut w, &mut w2),
            Err(FuzzyError::InvalidSize)
        );
    }

    mod props {
        use super::super::*;
        use super::brute;
        use proptest::prelude::*;

        const U: f64 = 1.0 / 16_777_216.0;

        /// A random system: sizes 1..=120, consequents with ties and wide ranges, firings with
        /// zeros, type-1 rules (lower == upper) and magnitudes over 25 decades.
        fn system() -> impl Strategy<Value = (Vec<f32>, Vec<f32>, Vec<f32>)> {
            (1usize..=120, 0u8..4, 0u8..4).prop_flat_map(|(n, tkind, fkind)| {
                let theta = prop::collection::vec(
                    match tkind {
                        0 => (-5i32..=5).prop_map(|v| v as f32).boxed(), // many ties
                        1 => (-1e6f32..1e6).boxed(),
                        2 => (-1.0f32..1.0).boxed(),
                        _ => (-30.0f32..30.0, -1.0f32..1.0)
                            .prop_map(|(e, s)| s * libm::powf(10.0, e))
                            .boxed(),
                    },
                    n,
                );
                let fir = prop::collection::vec(
                    (0.0f32..1.0, 0.0f32..1.0, 0u8..10, -25.0f32..0.0).prop_map(
                        move |(u, r, z, e)| {
                            let up = match fkind {
                                0 => u,
                                1 => u * libm::powf(10.0, e),
                                _ => {
                                    if z < 3 {
                                        0.0
                                    } else {
                                        u
                                    }
                                }
                            };
                            let lo = match z {
                                0..=1 => 0.0,
                                2 => up,
                                _ => up * r,
                            };
                            (lo.min(up), up)
                        },
                    ),
                    n,
                );
                (theta, fir).prop_map(|(t, f)| {
                    let (lo, up): (Vec<f32>, Vec<f32>) = f.into_iter().unzip();
                    (t, lo, up)
                })
            })
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(3000)))]

            #[test]
            fn all_methods_match_brute_force((theta, lo, up) in system()) {
                let n = theta.len();
                let fires = up.iter().any(|&u| u > 0.0);
                let mut o = DynSortOrder::new();
                let mut wl = vec![0.0f32; n];
                let mut wr = vec![0.0f32; n];
                let tmax = theta.iter().fold(0.0f64, |a, &t| a.max((t as f64).abs()));
                let bound = (6.0 * n as f64 + 3.0) * U * tmax;
                let mut got = Vec::new();
                for m in TypeReducer::ALL {
                    let r = m.reduce_slice(&theta, &lo, &up, &mut o, &mut wl, &mut wr);
                    if !fires {
                        prop_assert_eq!(r, Err(FuzzyError::NoRuleFires));
                        continue;
                    }
                    let r = r.unwrap();
                    let (bl, br) = brute(&theta, &lo, &up);
                    prop_assert!((r.y_l as f64 - bl).abs() <= bound,
                        "{:?} y_l {} vs {} (bound {:e})", m, r.y_l, bl, bound);
                    prop_assert!((r.y_r as f64 - br).abs() <= bound,
                        "{:?} y_r {} vs {} (bound {:e})", m, r.y_r, br, bound);
                    prop_assert!(r.y_l <= r.y_r);
                    prop_assert!(r.k_l <= n && r.k_r <= n);
                    // Basis vectors: sum 1, reproduce the end points, zero where nothing fires.
                    let wb = (n as f64 + 2.0) * U;
                    let sl: f64 = wl.iter().map(|&w| w as f64).sum();
                    let sr: f64 = wr.iter().map(|&w| w as f64).sum();
                    prop_assert!((sl - 1.0).abs() <= wb && (sr - 1.0).abs() <= wb);
                    let dl: f64 = wl.iter().zip(&theta).map(|(&w, &t)| w as f64 * t as f64).sum();
                    let dr: f64 = wr.iter().zip(&theta).map(|(&w, &t)| w as f64 * t as f64).sum();
                    prop_assert!((dl - r.y_l as f64).abs() <= bound);
                    prop_assert!((dr - r.y_r as f64).abs() <= bound);
                    for i in 0..n {
                        if up[i] == 0.0 {
                            prop_assert!(wl[i] == 0.0 && wr[i] == 0.0);
                        }
                        prop_assert!(wl[i] >= 0.0 && wr[i] >= 0.0);
                    }
                    if m != TypeReducer::Exact {
                        prop_assert!(r.iterations <= 6 * (n as u32 + 2) + 4);
                    }
                    got.push(r);
                }
                if got.len() == 3 {
                    for r in &got[..2] {
                        prop_assert!((r.y_l - got[2].y_l).abs() as f64 <= 2.0 * bound);
                        prop_assert!((r.y_r - got[2].y_r).abs() as f64 <= 2.0 * bound);
                    }
                }
            }

            #[test]
            fn switch_points_are_the_optimum_over_every_vertex(
                theta in prop::collection::vec(-3i32..=3, 1..=9),
                f in prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), 9),
            ) {
                // The switch-point form of (50)-(51) is the optimum over all 2^N choices of
                // lower/upper firing (f64, small N): checks the brute force itself.
                let n = theta.len();
                let th: Vec<f32> = theta.iter().map(|&t| t as f32).collect();
                let up: Vec<f32> = f[..n].iter().map(|p| p.0 as f32).collect();
                let lo: Vec<f32> = f[..n].iter().map(|p| (p.0 * p.1) as f32).collect();
                let (bl, br) = brute(&th, &lo, &up);
                let mut vl = f64::INFINITY;
                let mut vr = f64::NEG_INFINITY;
                for mask in 0u32..(1 << n) {
                    let (mut num, mut den) = (0.0f64, 0.0f64);
                    for i in 0..n {
                        let w = if mask >> i & 1 == 1 { up[i] } else { lo[i] } as f64;
                        num += w * th[i] as f64;
                        den += w;
                    }
                    if den > 0.0 {
                        vl = vl.min(num / den);
                        vr = vr.max(num / den);
                    }
                }
                prop_assert!((vl - bl).abs() < 1e-12 && (vr - br).abs() < 1e-12);
            }

            #[test]
            fn sort_repair_gives_the_sorted_order(
                a in prop::collection::vec(-100i32..100, 1..80),
                b in prop::collection::vec(-100i32..100, 80),
            ) {
                let n = a.len();
                let ta: Vec<f32> = a.iter().map(|&v| v as f32).collect();
                let tb: Vec<f32> = b[..n].iter().map(|&v| v as f32).collect();
                let mut perm: Vec<u16> = (0..n as u16).collect();
                insertion_sort(&mut perm, &ta);
                insertion_sort(&mut perm, &tb);
                for w in perm.windows(2) {
                    prop_assert!(tb[w[0] as usize] <= tb[w[1] as usize]);
                }
                let mut seen = perm.clone();
                seen.sort();
                prop_assert_eq!(seen, (0..n as u16).collect::<Vec<_>>());
            }
        }
    }
}
