//! Small numeric helpers shared by the modules, written so that the release firmware build
//! contains no panic path (`benches/mcu/check-panics.sh`).
//!
//! For `usize` there is no helper: `k.max(1).min(m - 1)` is `k.clamp(1, m - 1)` without
//! `Ord::clamp`'s `min <= max` assertion, given the `m >= 2` its callers document.

/// `x` limited to `[lo, hi]`: `lo` if `x < lo`, `hi` if `x > hi`, else `x`.
///
/// The same bits as `f32::clamp` whenever `lo <= hi` and neither bound is NaN, but without its
/// panic (`f32::clamp` asserts `lo <= hi` and panics on a NaN bound; with bounds that are not
/// compile-time constants that assertion stays in the firmware). A NaN `x` stays NaN (every
/// comparison fails), so the non-finite checks downstream still see it; `f32::max`/`f32::min`
/// would swallow it. With `lo > hi` the answer is `lo` or `hi`, never a panic; a NaN bound is
/// ignored on its side.
#[inline]
pub(crate) fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_f32_clamp_and_keeps_nan() {
        let xs = [
            -2.0f32,
            -1.0,
            -0.0,
            0.0,
            0.5,
            1.0,
            3.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        for x in xs {
            assert_eq!(clamp(x, -1.0, 1.0).to_bits(), x.clamp(-1.0, 1.0).to_bits());
            assert_eq!(clamp(x, 0.0, 0.0).to_bits(), x.clamp(0.0, 0.0).to_bits());
        }
        assert!(clamp(f32::NAN, -1.0, 1.0).is_nan());
        // No panic for bounds f32::clamp rejects.
        assert_eq!(clamp(0.5, 1.0, -1.0), 1.0);
        assert_eq!(clamp(0.5, f32::NAN, 1.0), 0.5);
    }
}
