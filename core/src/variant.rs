//! The controller variants of the comparison, by name.
//!
//! One [`Variant`] selects which terms the law (37)/(70)/(94) of every channel uses; the
//! controller ([`crate::controller::Controller`]) is the same code for all of them.

use core::fmt;
use core::str::FromStr;

/// The controller variants, for the ablation the paper never ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variant {
    /// Conventional sliding-mode control (37) on the nominal model: the paper's baseline.
    Csmc,
    /// Adaptive interval type-2 fuzzy SMC without observer, (70)-(71).
    AdaptiveT2,
    /// The paper's PT2FASMC: (94) with the observer (88)-(89) and the laws (71).
    Pt2fasmc,
    /// PT2FASMC with type-1 fuzzy sets (lower MF = upper MF, `lower_scale = 1`).
    Pt2fasmcType1,
}

impl Variant {
    /// Every variant, in a fixed order.
    pub const ALL: [Variant; 4] = [
        Variant::Csmc,
        Variant::AdaptiveT2,
        Variant::Pt2fasmc,
        Variant::Pt2fasmcType1,
    ];

    /// `"csmc"`, `"adaptive-t2"`, `"pt2fasmc"` or `"pt2fasmc-type1"`.
    pub const fn name(self) -> &'static str {
        match self {
            Variant::Csmc => "csmc",
            Variant::AdaptiveT2 => "adaptive-t2",
            Variant::Pt2fasmc => "pt2fasmc",
            Variant::Pt2fasmcType1 => "pt2fasmc-type1",
        }
    }

    /// True when the law uses the fuzzy estimates.
    pub const fn uses_fuzzy(self) -> bool {
        !matches!(self, Variant::Csmc)
    }

    /// True when the law uses the disturbance observer.
    pub const fn uses_observer(self) -> bool {
        matches!(self, Variant::Pt2fasmc | Variant::Pt2fasmcType1)
    }

    /// The lower-MF scale this variant uses given the configured one.
    pub fn lower_scale(self, configured: f32) -> f32 {
        match self {
            Variant::Pt2fasmcType1 => 1.0,
            _ => configured,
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
            "unknown controller variant (expected csmc, adaptive-t2, pt2fasmc or pt2fasmc-type1)",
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
