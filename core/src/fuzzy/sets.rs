//! Interval type-2 Gaussian fuzzy sets, equation (46).
//!
//! The upper membership function is the Gaussian
//! `mu_upper(x) = exp(-1/2 ((x - m) / sigma)^2)` and the lower one is `lower_scale * mu_upper(x)`
//! (the paper uses `lower_scale = 0.8`; `lower_scale = 1` gives the type-1 set).
//!
//! # Accuracy (f32 against an f64 reference, same f32 inputs)
//!
//! With `a = 1/2 ((x - m) / sigma)^2` and `u = 2^-24` (f32 unit roundoff), the computed argument
//! carries a relative error of at most `4u` (subtraction, division, square, halving is exact) and
//! `libm::expf` adds below one ulp, so
//!
//! `|mu_f32 - mu_f64| <= (1 + 4 a) * 2u * mu_f64`, relative, for every `mu_f64` above the f32
//! normal range (`a < 87`).
//!
//! The bound grows with `a` because `exp` amplifies the relative error of its argument; at the
//! edge of the normal range (`a = 87`) it is about `4e-5`. Below that, `expf` returns subnormals
//! or zero: the absolute error is then below `2^-126`. The lower membership adds one rounding
//! (`u`). The test `upper_membership_accuracy` holds this bound on a dense sweep.

use super::FuzzyError;

/// An interval type-2 Gaussian fuzzy set with uncertain height, equation (46): `mean` `m_p`
/// and standard deviation `std` `sigma_p` of the upper membership function. The lower
/// membership function is the upper one times the rule base's `lower_scale`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct It2Gaussian {
    /// Mean `m_p` of the Gaussian (same unit as the input).
    pub mean: f32,
    /// Standard deviation `sigma_p` of the Gaussian (same unit as the input), `> 0`.
    pub std: f32,
}

impl It2Gaussian {
    /// A set with the given mean and standard deviation (not checked; see [`Self::validate`]).
    pub const fn new(mean: f32, std: f32) -> Self {
        Self { mean, std }
    }

    /// `Ok` when the mean is finite and the standard deviation finite and positive, with
    /// `1 / std` finite (so the membership never divides by a subnormal).
    pub fn validate(&self) -> Result<(), FuzzyError> {
        if self.mean.is_finite()
            && self.std.is_finite()
            && self.std > 0.0
            && (1.0 / self.std).is_finite()
        {
            Ok(())
        } else {
            Err(FuzzyError::InvalidSet)
        }
    }

    /// The exponent `-1/2 ((x - m) / sigma)^2` of the upper membership function (`<= 0`).
    ///
    /// Used by the rule base to scale firing strengths without underflow.
    #[inline]
    pub fn log_upper(&self, x: f32) -> f32 {
        let d = (x - self.mean) / self.std;
        -0.5 * (d * d)
    }

    /// The upper membership `mu_upper(x)` of (46), in `[0, 1]`. Accuracy: see the module doc.
    #[inline]
    pub fn upper(&self, x: f32) -> f32 {
        libm::expf(self.log_upper(x))
    }

    /// The membership interval `[lower_scale * mu_upper(x), mu_upper(x)]` of (46).
    #[inline]
    pub fn interval(&self, x: f32, lower_scale: f32) -> (f32, f32) {
        let up = self.upper(x);
        (lower_scale * up, up)
    }
}

/// `sqrt(8 ln 2)`: a Gaussian's full width at half maximum is this many standard deviations.
const FWHM_PER_STD: f32 = 2.354_82;

/// Fills `out` with `out.len()` sets whose means are evenly spaced over `[lo, hi]` (the first
/// at `lo`, the last at `hi`) and whose common standard deviation makes neighbouring upper
/// MFs cross at 1/2: `std = spacing / sqrt(8 ln 2)`. A single set sits at the middle with
/// `std = (hi - lo) / sqrt(8 ln 2)`. Our choice: the paper only says "three MFs per input".
///
/// Errors: [`FuzzyError::InvalidSet`] unless `lo < hi` are finite (and `out` is not empty).
pub fn uniform_partition(lo: f32, hi: f32, out: &mut [It2Gaussian]) -> Result<(), FuzzyError> {
    let n = out.len();
    if n == 0 || !(lo.is_finite() && hi.is_finite() && lo < hi && (hi - lo).is_finite()) {
        return Err(FuzzyError::InvalidSet);
    }
    if n == 1 {
        out[0] = It2Gaussian::new(0.5 * lo + 0.5 * hi, (hi - lo) / FWHM_PER_STD);
    } else {
        let spacing = (hi - lo) / (n - 1) as f32;
        let std = spacing / FWHM_PER_STD;
        for (j, s) in out.iter_mut().enumerate() {
            let mean = if j + 1 == n {
                hi
            } else {
                lo + spacing * j as f32
            };
            *s = It2Gaussian::new(mean, std);
        }
    }
    out.iter().try_for_each(|s| s.validate())
}

#[cfg(test)]
mod tests {
    use super::*;

    const U: f64 = 1.0 / 16_777_216.0; // 2^-24

    #[test]
    fn upper_membership_accuracy() {
        let sets = [
            It2Gaussian::new(0.0, 1.0),
            It2Gaussian::new(-0.3, 0.17),
            It2Gaussian::new(12.5, 3.3),
        ];
        let mut worst = 0.0f64;
        for s in sets {
            for i in -20_000..=20_000 {
                let x = s.mean + (i as f32) * 1e-3 * s.std * 0.7;
                let d = (x as f64 - s.mean as f64) / s.std as f64;
                let a = 0.5 * d * d;
                let exact = (-a).exp();
                let got = s.upper(x) as f64;
                if a < 87.0 {
                    let bound = (1.0 + 4.0 * a) * 2.0 * U * exact;
                    let err = (got - exact).abs();
                    assert!(
                        err <= bound,
                        "x={x} set={s:?}: err {err:e} > bound {bound:e}"
                    );
                    worst = worst.max(err / bound);
                } else {
                    assert!((got - exact).abs() <= f32::MIN_POSITIVE as f64);
                }
                let (lo, up) = s.interval(x, 0.8);
                assert_eq!(up as f64, got);
                let exact_lo = (0.8f32 as f64) * got;
                assert!(((lo as f64) - exact_lo).abs() <= U * exact_lo + 1.5e-45);
            }
        }
        assert!(worst > 0.0 && worst <= 1.0);
    }

    #[test]
    fn membership_is_one_at_mean_and_symmetric() {
        let s = It2Gaussian::new(2.0, 0.5);
        assert_eq!(s.upper(2.0), 1.0);
        assert_eq!(s.upper(2.5), s.upper(1.5));
        assert!(s.upper(2.0 + 0.5 * 30.0) < 1e-30);
    }

    #[test]
    fn validate_rejects_bad_sets() {
        assert!(It2Gaussian::new(0.0, 1.0).validate().is_ok());
        for s in [
            It2Gaussian::new(f32::NAN, 1.0),
            It2Gaussian::new(0.0, 0.0),
            It2Gaussian::new(0.0, -1.0),
            It2Gaussian::new(0.0, f32::INFINITY),
            It2Gaussian::new(0.0, 1e-45),
        ] {
            assert_eq!(s.validate(), Err(FuzzyError::InvalidSet));
        }
    }
}
