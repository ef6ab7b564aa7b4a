//! End-to-end: the multi-rate option (`FIS_DIV`, `mmuav_core::control::multirate`) on the paper's
//! Scenario 2 (`scenarios/scenario2.toml`) with PT2FASMC: the fuzzy systems in four staggered
//! groups (each evaluated and adapted every 4 ms) track as the single-rate controller does.
//!
//! Bound, stated before the run and not tuned on it: every ISE figure (x, y, z, psi, q1, q2,
//! whole run) within 5 % of the single-rate run's, and the run flies its 45 000 steps. The
//! `D dt` step of the laws and the hold of the other groups are checked exactly by the core's
//! `multirate_adapts_the_due_group_only_and_steps_by_d_dt`; this test holds the closed loop.

use mmuav_core::controller::Variant;
use mmuav_sim::runner::{compare, RunOptions};
use mmuav_sim::scenario::Scenario;
use std::path::PathBuf;

#[test]
fn multirate_pt2fasmc_tracks_scenario2_like_the_single_rate_one() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let single = Scenario::load(root.join("scenarios/scenario2.toml")).unwrap();
    assert!(!single.controller.params.contains_key("FIS_DIV"));
    let mut multi = single.clone();
    multi.controller.params.insert("FIS_DIV".into(), 4.0);
    let run = |sc: &Scenario| {
        compare(sc, &[Variant::Pt2fasmc], None, RunOptions::default())
            .unwrap()
            .controllers["pt2fasmc"]
            .clone()
    };
    let (a, b) = (run(&single), run(&multi));
    assert!(!a.diverged && a.steps == 45_000, "single-rate: {a:?}");
    assert!(!b.diverged && b.steps == 45_000, "multi-rate: {b:?}");
    let pairs = [
        ("x", a.ise.x, b.ise.x),
        ("y", a.ise.y, b.ise.y),
        ("z", a.ise.z, b.ise.z),
        ("psi", a.ise.psi, b.ise.psi),
        ("q1", a.ise.q1, b.ise.q1),
        ("q2", a.ise.q2, b.ise.q2),
    ];
    for (name, s, m) in pairs {
        println!("ISE {name}: single-rate {s:.6e}, FIS_DIV = 4 {m:.6e}");
    }
    for (name, s, m) in pairs {
        assert!(
            (m - s).abs() <= 0.05 * s,
            "ISE {name}: single-rate {s}, multi-rate {m}"
        );
    }
}
