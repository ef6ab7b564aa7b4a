//! End-to-end: Scenario 2 with indoor-level sensor noise (`scenarios/scenario2-noise-mocap.toml`).
//! The simulator states the file's noise to the controller (`VehicleBounds`), and the core's loop
//! design (`mmuav_core::control::design`: boundary layers, observer gains, dead zones and input-gain-law
//! filters from the stated noise) sizes the loops for it. What holds, asserted so that a change
//! fails here (docs/results.md, "Sensor noise"):
//! - with the design, CSMC plus the observer and every PT2FASMC variant, whatever its sets, fly
//!   the 45 s, and PT2FASMC's ISE after 5 s is at or below CSMC plus observer's on x, y and z;
//! - the same PT2FASMC designed for the ideal vehicle (every `VB_*` bound 0: today's gains,
//!   the paper's laws) leaves the envelope before the second fault (10 s): without the design
//!   the fuzzy adaptation learns the noise (issue 18's finding).

use mmuav_core::controller::Variant;
use mmuav_sim::runner::{compare, RunOptions};
use mmuav_sim::scenario::Scenario;
use std::path::PathBuf;

fn mocap() -> Scenario {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(root.join("scenarios/scenario2-noise-mocap.toml")).unwrap();
    assert!(sc.noise.velocity > 0.0 && sc.noise.attitude_rate > 0.0);
    sc
}

#[test]
fn with_sensor_noise_the_designed_loops_fly_and_pt2fasmc_tracks_at_least_as_well_as_the_observer_alone(
) {
    let s = compare(
        &mocap(),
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
        .map(|(n, c)| {
            let a = &c.after_transient.ise;
            format!(
                "{n}: diverged {} steps {} ISE after 5 s x {:.3e} y {:.3e} z {:.3e}\n",
                c.diverged, c.steps, a.x, a.y, a.z
            )
        })
        .collect();
    for c in s.controllers.values() {
        assert!(!c.diverged && c.steps == 45_000, "{report}");
    }
    let dob = &s.controllers["csmc-dob"].after_transient.ise;
    let pt2 = &s.controllers["pt2fasmc"].after_transient.ise;
    assert!(
        pt2.x <= dob.x && pt2.y <= dob.y && pt2.z <= dob.z,
        "{report}"
    );
}

#[test]
fn with_sensor_noise_pt2fasmc_designed_for_the_ideal_vehicle_diverges() {
    let mut sc = mocap();
    for name in [
        "VB_N_ATT",
        "VB_N_RATE",
        "VB_N_POS",
        "VB_N_VEL",
        "VB_N_Q",
        "VB_N_QD",
    ] {
        sc.controller.params.insert(name.into(), 0.0);
    }
    let s = compare(&sc, &[Variant::Pt2fasmc], None, RunOptions::default()).unwrap();
    let c = &s.controllers["pt2fasmc"];
    assert!(c.diverged && c.steps < 10_000, "{c:?}");
}
