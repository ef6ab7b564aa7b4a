//! End-to-end: Scenario 2 with indoor-level sensor noise (`scenarios/scenario2-noise-mocap.toml`),
//! the comparison of type-1, proportional type-2 (46) and uncertain-std type-2 sets that
//! docs/results.md ("Sensor noise") reports. What holds, asserted so that a change fails here:
//! CSMC plus the observer (no fuzzy part) flies the 45 s, and every PT2FASMC variant, whatever its
//! sets, leaves the envelope before the second fault (10 s): the fuzzy adaptation learns the
//! noise. If a fix makes them fly, this fails and the noise section must be rewritten.

use mmuav_core::controller::Variant;
use mmuav_sim::runner::{compare, RunOptions};
use mmuav_sim::scenario::Scenario;
use std::path::PathBuf;

#[test]
fn with_sensor_noise_the_observer_alone_flies_and_every_fuzzy_variant_diverges() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(root.join("scenarios/scenario2-noise-mocap.toml")).unwrap();
    assert!(sc.noise.velocity > 0.0 && sc.noise.attitude_rate > 0.0);
    let s = compare(
        &sc,
        &[
            Variant::CsmcDob,
            Variant::Pt2fasmc,
            Variant::Pt2fasmcType1,
            Variant::Pt2fasmcUsd,
        ],
        None,
        RunOptions::default(),
    )
    .unwrap();
    let report: String = s
        .controllers
        .iter()
        .map(|(n, c)| format!("{n}: diverged {} steps {}\n", c.diverged, c.steps))
        .collect();
    let dob = &s.controllers["csmc-dob"];
    assert!(!dob.diverged && dob.steps == 45_000, "{report}");
    for v in ["pt2fasmc", "pt2fasmc-type1", "pt2fasmc-usd"] {
        let c = &s.controllers[v];
        assert!(c.diverged && c.steps < 10_000, "{v}\n{report}");
    }
}
