//! The controller variants of the comparison, by name.
//!
//! One [`Variant`] selects which terms the law (37)/(70)/(94) of every channel uses; the
//! controller ([`crate::controller::Controller`]) is the same code for all of them.

use core::fmt;
use core::str::FromStr;

/// The controller variants, for the ablation the paper never ran.
///
/// | variant | law | switching gains `k`, arm layer | `F`, `g` | observer | lower MF |
/// |---|---|---|---|---|---|
/// | [`Variant::Csmc`] | (37) | Theorem 1 (`CSMC_K_*`, `CSMC_BL_Q*`) | nominal | no | - |
/// | [`Variant::CsmcPaper`] | (37) | Table 4 (`SMC_K_*`) | nominal | no | - |
/// | [`Variant::CsmcDob`] | (37) + `alpha_hat` | Table 4 | nominal | yes | - |
/// | [`Variant::AdaptiveT2`] | (70) | Table 4 | fuzzy | no | `0.8 mu` |
/// | [`Variant::Pt2fasmc`] | (94) | Table 4 | fuzzy | yes | `0.8 mu` |
/// | [`Variant::Pt2fasmcType1`] | (94) | Table 4 | fuzzy | yes | `mu` (type 1) |
/// | [`Variant::Pt2fasmcUsd`] | (94) | Table 4 | fuzzy | yes | uncertain std dev |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variant {
    /// Conventional sliding-mode control (37) on the nominal model with per-channel switching
    /// gains from Theorem 1 (`k >= D + eta`) and written-down disturbance bounds
    /// (`docs/results.md`, "CSMC gains"): a competent baseline.
    Csmc,
    /// (37) with Table 4's gains (`k = 1` on every channel), kept as the paper's row.
    CsmcPaper,
    /// (37) plus the observer (88)-(89) on the nominal model, Table 4's gains: PT2FASMC with
    /// the fuzzy part removed (isolates the observer).
    CsmcDob,
    /// Adaptive interval type-2 fuzzy SMC without observer, (70)-(71).
    AdaptiveT2,
    /// The paper's PT2FASMC: (94) with the observer (88)-(89) and the laws (71).
    Pt2fasmc,
    /// PT2FASMC with type-1 fuzzy sets (lower MF = upper MF, `lower_scale = 1`).
    Pt2fasmcType1,
    /// **Ours**: PT2FASMC with interval type-2 Gaussian sets of uncertain standard deviation
    /// (lower MF `exp(-1/2 ((x - m) / (r sigma))^2)`, `r = FIS_LOWER_STD`, height 1): a
    /// footprint of uncertainty that is not proportional to the upper MF, so type reduction
    /// really works on an interval.
    Pt2fasmcUsd,
}

impl Variant {
    /// Every variant, in a fixed order (the order of the comparison tables).
    pub const ALL: [Variant; 7] = [
        Variant::CsmcPaper,
        Variant::Csmc,
        Variant::CsmcDob,
        Variant::AdaptiveT2,
        Variant::Pt2fasmc,
        Variant::Pt2fasmcType1,
        Variant::Pt2fasmcUsd,
    ];

    /// The four variants that existed before the comparison grew (the MCU benchmark's set).
    pub const ORIGINAL: [Variant; 4] = [
        Variant::Csmc,
        Variant::AdaptiveT2,
        Variant::Pt2fasmc,
        Variant::Pt2fasmcType1,
    ];

    /// `"csmc"`, `"csmc-paper"`, `"csmc-dob"`, `"adaptive-t2"`, `"pt2fasmc"`,
    /// `"pt2fasmc-type1"` or `"pt2fasmc-usd"`.
    pub const fn name(self) -> &'static str {
        match self {
            Variant::Csmc => "csmc",
            Variant::CsmcPaper => "csmc-paper",
            Variant::CsmcDob => "csmc-dob",
            Variant::AdaptiveT2 => "adaptive-t2",
            Variant::Pt2fasmc => "pt2fasmc",
            Variant::Pt2fasmcType1 => "pt2fasmc-type1",
            Variant::Pt2fasmcUsd => "pt2fasmc-usd",
        }
    }

    /// True when the law uses the fuzzy estimates.
    pub const fn uses_fuzzy(self) -> bool {
        !matches!(self, Variant::Csmc | Variant::CsmcPaper | Variant::CsmcDob)
    }

    /// True when the law uses the disturbance observer.
    pub const fn uses_observer(self) -> bool {
        matches!(
            self,
            Variant::CsmcDob | Variant::Pt2fasmc | Variant::Pt2fasmcType1 | Variant::Pt2fasmcUsd
        )
    }

    /// True when the switching gains are the Theorem-1 ones (`CSMC_K_*`) instead of Table 4's.
    pub const fn uses_theorem1_gains(self) -> bool {
        matches!(self, Variant::Csmc)
    }

    /// The lower-MF scale this variant uses given the configured one.
    pub fn lower_scale(self, configured: f32) -> f32 {
        match self {
            Variant::Pt2fasmcType1 | Variant::Pt2fasmcUsd => 1.0,
            _ => configured,
        }
    }

    /// The lower-MF standard-deviation ratio this variant uses given the configured one
    /// (1 = the proportional sets of (46)).
    pub fn lower_std_ratio(self, configured: f32) -> f32 {
        match self {
            Variant::Pt2fasmcUsd => configured,
            _ => 1.0,
        }
    }
}

impl fmt::Display for Variant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A variant name that is not one of [`Variant::ALL`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownVariant;

impl fmt::Display for UnknownVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(
            "unknown controller variant (expected csmc, csmc-paper, csmc-dob, adaptive-t2, pt2fasmc, \
             pt2fasmc-type1 or pt2fasmc-usd)",
        )
    }
}

impl core::error::Error for UnknownVariant {}

impl FromStr for Variant {
    type Err = UnknownVariant;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Variant::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or(UnknownVariant)
    }
}
