//! Single-precision sine and cosine evaluated in `f32` arithmetic.
//!
//! Why not `libm::sinf`/`cosf`: they reduce the argument and evaluate their kernels in `f64`,
//! which the Cortex-M4F's single-precision FPU does in software (about 1 100 instructions per
//! call, measured with `m4-profile`; `docs/performance.md`). This kernel does the same job in
//! `f32` only (about 40 instructions per `sin_cos`, both values from one reduction).
//!
//! # Method
//!
//! For `|x| <= REDUCED_MAX` (4096): `j = round_to_even_octant(4 |x| / pi)`, the reduced argument
//! `r = |x| - j pi/4` by a three-part Cody–Waite subtraction (`pi/4 = DP1 + DP2 + DP3`, `DP1`
//! short enough that `j DP1` and `j DP2` are exact for `j < 2^13`, i.e. `|x| < 6434`), then the
//! minimax polynomials of Cephes' `sinf`/`cosf` on `|r| <= pi/4`, the octant choosing which
//! and the sign. Outside that range (and for NaN/infinity) the answer is `libm`'s.
//!
//! # Accuracy (the test `sin_cos_ulp_bound_over_the_whole_range` holds it)
//!
//! Against `f64` `sin`/`cos` of the same `f32` argument, for `|x| <= REDUCED_MAX`:
//!
//! `|sin_f32(x) - sin(x)| <= 2 ulp(sin(x)) + 2^-35` and the same for `cos`,
//!
//! where `ulp(v)` is the spacing of `f32` at `|v|` (`2^-149` below the normal range). The
//! absolute term is the reduction's: `j DP3` is rounded (half an ulp of `j DP3 <= 2e-4`,
//! `2^-37`) and `DP1 + DP2 + DP3` misses `pi/4` by about `1.1e-15` (`j` times that is below
//! `2^-37.3`); it matters only next to a zero of the function, where an `f32` argument can come
//! within `1e-9` of a multiple of `pi/2`. For the controller's angles (`|x| <= 4`) it is below
//! `2^-47`. The polynomials and the reduced argument's roundings give the `2 ulp` (measured:
//! at most 1.56 ulp where `|value| > 1e-3`, over every `f32` in range; `docs/performance.md`).
//! `libm` outside the range keeps its own (below 1 ulp) accuracy.

/// Largest `|x|` the `f32` reduction handles; beyond it `libm` answers.
pub const REDUCED_MAX: f32 = 4096.0;

const FOUR_OVER_PI: f32 = 1.273_239_5;
// pi/4 = DP1 + DP2 + DP3 (Cephes): DP1 has 8 significant bits, DP2 11.
const DP1: f32 = 0.785_156_25;
const DP2: f32 = 2.418_756_5e-4;
const DP3: f32 = 3.774_895e-8;

/// `sin(r)` on `|r| <= pi/4` (Cephes `sinf` polynomial).
#[inline(always)]
fn sin_poly(r: f32, z: f32) -> f32 {
    ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r
}

/// `cos(r)` on `|r| <= pi/4` (Cephes `cosf` polynomial), `z = r^2`.
#[inline(always)]
fn cos_poly(z: f32) -> f32 {
    ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0
}

/// `(sin x, cos x)` from one argument reduction. See the module doc for range and accuracy.
#[inline]
pub fn sin_cos(x: f32) -> (f32, f32) {
    let a = libm::fabsf(x);
    // `a > MAX` or NaN.
    if a.is_nan() || a > REDUCED_MAX {
        return (libm::sinf(x), libm::cosf(x));
    }
    // a <= 8192, so 4a/pi < 10431 fits an i32 exactly; `as` truncates (a >= 0).
    let mut j = (a * FOUR_OVER_PI) as i32;
    let mut y = j as f32;
    if j & 1 == 1 {
        j += 1;
        y += 1.0;
    }
    let r = ((a - y * DP1) - y * DP2) - y * DP3;
    let z = r * r;
    let (s, c) = (sin_poly(r, z), cos_poly(z));
    // Octant j mod 8 of |x|: sin(|x|) = (s, c, -s, -c)[j/2 mod 4] with cos the next one.
    let (sa, ca) = match (j >> 1) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    };
    // sin is odd, cos even.
    (if x.is_sign_negative() { -sa } else { sa }, ca)
}

/// `sin x` (see [`sin_cos`]).
#[inline]
pub fn sin(x: f32) -> f32 {
    sin_cos(x).0
}

/// `cos x` (see [`sin_cos`]).
#[inline]
pub fn cos(x: f32) -> f32 {
    sin_cos(x).1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spacing of f32 at `|v|` (the subnormal spacing below the normal range).
    fn ulp(v: f64) -> f64 {
        let a = v.abs().max(f32::MIN_POSITIVE as f64);
        let e = a.log2().floor();
        2f64.powf(e - 23.0)
    }

    const ABS: f64 = 1.0 / 34_359_738_368.0; // 2^-35

    /// Error of `got` against `exact` in units of the bound `2 ulp + 2^-35`.
    fn rel_to_bound(got: f32, exact: f64) -> f64 {
        (got as f64 - exact).abs() / (2.0 * ulp(exact) + ABS)
    }

    /// Every f32 bit pattern from 0 to 4096 with a prime stride (about 1.2 million arguments,
    /// each also negated), plus every f32 in `[0, 4]` with a small stride (the controller's
    /// angles), against f64. The exhaustive sweep (every f32 in range) is
    /// `exhaustive_sweep` (ignored by default; `docs/performance.md` gives its result).
    #[test]
    fn sin_cos_ulp_bound_over_the_whole_range() {
        let top = REDUCED_MAX.to_bits();
        let mut worst = 0.0f64;
        let mut worst_small = 0.0f64;
        let check = |bits: u32, small: &mut f64| {
            for x in [f32::from_bits(bits), -f32::from_bits(bits)] {
                let (s, c) = sin_cos(x);
                let xd = x as f64;
                let (es, ec) = (rel_to_bound(s, xd.sin()), rel_to_bound(c, xd.cos()));
                assert!(es <= 1.0 && ec <= 1.0, "x = {x:e}: sin {s:e} cos {c:e}");
                assert_eq!(s.to_bits(), sin(x).to_bits());
                assert_eq!(c.to_bits(), cos(x).to_bits());
                *small = small.max(es).max(ec);
            }
        };
        let mut b = 0u32;
        while b <= top {
            check(b, &mut worst);
            b += 997;
        }
        let four = 4.0f32.to_bits();
        let mut b = 0x3000_0000u32; // 4.7e-10: below it sin x = x, cos x = 1 in f32
        while b <= four {
            check(b, &mut worst_small);
            b += 61;
        }
        std::eprintln!(
            "sin_cos: worst error / bound: {worst:.3} (0..4096), {worst_small:.3} (0..4)"
        );
        assert!(worst > 0.0);
    }

    /// Every f32 in `[0, 4096]` (about 1.2e9 arguments, sin odd and cos even; minutes in
    /// release):
    /// `cargo test --profile ci -p mmuav-core trig -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn exhaustive_sweep() {
        let top = REDUCED_MAX.to_bits();
        let (mut worst, mut worst_ulp_cos, mut worst_ulp_sin) = (0.0f64, 0.0f64, 0.0f64);
        for b in 0..=top {
            let x = f32::from_bits(b);
            let (s, c) = sin_cos(x);
            let xd = x as f64;
            let (es, ec) = (xd.sin(), xd.cos());
            worst = worst.max(rel_to_bound(s, es)).max(rel_to_bound(c, ec));
            if es.abs() > 1e-3 {
                worst_ulp_sin = worst_ulp_sin.max((s as f64 - es).abs() / ulp(es));
            }
            if ec.abs() > 1e-3 {
                worst_ulp_cos = worst_ulp_cos.max((c as f64 - ec).abs() / ulp(ec));
            }
        }
        std::eprintln!(
            "exhaustive: worst error / bound {worst:.3}; worst ulp where |value| > 1e-3: \
             sin {worst_ulp_sin:.3}, cos {worst_ulp_cos:.3}"
        );
        assert!(worst <= 1.0);
    }

    #[test]
    fn outside_the_range_and_special_values_are_libm() {
        for x in [
            4096.001f32,
            8192.0,
            -1e5,
            3.0e38,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ] {
            let (s, c) = sin_cos(x);
            assert_eq!(s.to_bits(), libm::sinf(x).to_bits(), "{x}");
            assert_eq!(c.to_bits(), libm::cosf(x).to_bits(), "{x}");
        }
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin(-0.0).to_bits(), (-0.0f32).to_bits());
    }
}
