//! End-to-end: the paper's Scenario 2 (`scenarios/scenario2.toml`, 45 s, faults, mass change,
//! disturbances (103)) run with CSMC and PT2FASMC through the simulator, the `summary.json` it
//! writes read back, and the paper's claims checked on it: PT2FASMC ahead of CSMC on J1, J2
//! and on ISE for x, y and z, neither run diverging.
//!
//! These are measured, not assumed: if the controller loses, this test fails.

use mmuav_core::controller::Variant;
use mmuav_sim::output::read_summary;
use mmuav_sim::runner::{compare, RunOptions};
use mmuav_sim::scenario::Scenario;
use std::path::PathBuf;

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("mmuav-scenario2-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn pt2fasmc_beats_csmc_on_scenario2() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(root.join("scenarios/scenario2.toml")).unwrap();
    assert_eq!(sc.duration_s, 45.0);
    let dir = out_dir();
    compare(
        &sc,
        &[Variant::Csmc, Variant::Pt2fasmc],
        Some(&dir),
        RunOptions::default(),
    )
    .unwrap();
    // Read the file other tools read, not the in-memory value.
    let s = read_summary(&dir.join("summary.json")).unwrap();
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let raw: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in ["scenario", "duration_s", "controllers"] {
        assert!(raw.get(key).is_some(), "summary.json lacks {key}");
    }
    let c = &s.controllers["csmc"];
    let p = &s.controllers["pt2fasmc"];
    let steps = 45_000;
    let report = format!(
        "csmc: J1 {:.4e} J2 {:.4e} ISE x {:.4e} y {:.4e} z {:.4e} diverged {} steps {}\n\
         pt2fasmc: J1 {:.4e} J2 {:.4e} ISE x {:.4e} y {:.4e} z {:.4e} diverged {} steps {}",
        c.j1,
        c.j2,
        c.ise.x,
        c.ise.y,
        c.ise.z,
        c.diverged,
        c.steps,
        p.j1,
        p.j2,
        p.ise.x,
        p.ise.y,
        p.ise.z,
        p.diverged,
        p.steps
    );
    eprintln!("{report}");
    // Every claim is checked and every failed one listed.
    let claims = [
        (
            "CSMC ran the 45 s without diverging",
            !c.diverged && c.steps == steps,
        ),
        (
            "PT2FASMC ran the 45 s without diverging",
            !p.diverged && p.steps == steps,
        ),
        ("J1: PT2FASMC below CSMC", p.j1 < c.j1),
        ("J2: PT2FASMC below CSMC", p.j2 < c.j2),
        ("ISE x: PT2FASMC below CSMC", p.ise.x < c.ise.x),
        ("ISE y: PT2FASMC below CSMC", p.ise.y < c.ise.y),
        ("ISE z: PT2FASMC below CSMC", p.ise.z < c.ise.z),
    ];
    let failed: Vec<&str> = claims
        .iter()
        .filter(|(_, ok)| !ok)
        .map(|(n, _)| *n)
        .collect();
    assert!(failed.is_empty(), "claims not met: {failed:?}\n{report}");
    // The time series files exist with the contract header and one row per 10 steps.
    for v in ["csmc", "pt2fasmc"] {
        let ts = std::fs::read_to_string(dir.join(v).join("timeseries.csv")).unwrap();
        let mut lines = ts.lines();
        let header = lines.next().unwrap();
        assert!(header.starts_with("t,x,y,z,phi,theta,psi,x_d"));
        assert!(header.ends_with("d_71,d_72,status"));
        assert_eq!(lines.count(), 4500);
        let ev = std::fs::read_to_string(dir.join(v).join("events.csv")).unwrap();
        assert!(ev.contains("actuator_fault") && ev.contains("parameter_change"));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
