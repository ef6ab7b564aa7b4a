//! End-to-end: the paper's Scenario 2 (`scenarios/scenario2.toml`, 45 s, faults, mass change,
//! disturbances (103)) run with CSMC and PT2FASMC through the simulator, the `summary.json` it
//! writes read back, and the paper's claims checked on it.
//!
//! What we measured (docs/results.md, "Summary of the findings"): PT2FASMC flies the 45 s and
//! tracks; CSMC with the paper's Table 4 gains leaves the envelope a little after the faults and
//! the mass change at 5 s, as the paper itself reports for its CSMC ("a divergence of sliding
//! surfaces"). So two of the claims the issue lists cannot hold as stated: "neither run
//! diverging", and J1/J2 "PT2FASMC below CSMC" (CSMC's sums stop at its divergence, and over the
//! interval both fly the two are equal to within a few per cent, printed below). These tests
//! assert what does hold, and the finding itself, so that each of them fails if the behaviour
//! changes:
//!
//! - `pt2fasmc_flies_scenario2_and_beats_csmc_on_position_ise`: PT2FASMC runs all 45 000 steps
//!   without diverging, and its ISE on x, y and z over the whole run is below CSMC's. ISE sums
//!   only grow with time, so PT2FASMC's 45 s sum below CSMC's (possibly shorter) sum means it is
//!   also lower on the interval both flew.
//! - `csmc_with_table4_gains_diverges_after_the_faults`: CSMC is stopped by the divergence
//!   envelope, after the first fault (5 s) and before the end. If CSMC ever flies the 45 s, this
//!   fails: then the J1/J2 comparison becomes meaningful and must be asserted in its place.

use mmuav_core::controller::Variant;
use mmuav_sim::metrics::Summary;
use mmuav_sim::output::read_summary;
use mmuav_sim::runner::{compare, RunOptions};
use mmuav_sim::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Control steps of the 45 s run at 1 kHz.
const STEPS: u64 = 45_000;

/// One Scenario 2 comparison shared by the tests: the summary read back from `summary.json`
/// and the run directory.
fn scenario2() -> &'static (Summary, PathBuf) {
    static RUN: OnceLock<(Summary, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let sc = Scenario::load(root.join("scenarios/scenario2.toml")).unwrap();
        assert_eq!(sc.duration_s, 45.0);
        assert_eq!(sc.total_steps(), STEPS);
        let dir = std::env::temp_dir().join(format!("mmuav-scenario2-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        compare(
            &sc,
            &[Variant::Csmc, Variant::Pt2fasmc],
            Some(&dir),
            RunOptions::default(),
        )
        .unwrap();
        // Read the file other tools read, not the in-memory value.
        let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        let raw: serde_json::Value = serde_json::from_str(&text).unwrap();
        for key in ["scenario", "duration_s", "controllers"] {
            assert!(raw.get(key).is_some(), "summary.json lacks {key}");
        }
        (read_summary(&dir.join("summary.json")).unwrap(), dir)
    })
}

/// J1 (104) and J2 (105) summed over the recorded rows with `t <= t_end` (the recorded rows are
/// the p = 4500 samples, one every 10 ms).
fn chattering_until(dir: &Path, name: &str, t_end: f64) -> (f64, f64) {
    let mut rd = csv::Reader::from_path(dir.join(name).join("timeseries.csv")).unwrap();
    let h = rd.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let t = col("t");
    let u: Vec<usize> = ["u1", "u2", "u3", "u4"].iter().map(|n| col(n)).collect();
    let tau: Vec<usize> = ["tau1", "tau2"].iter().map(|n| col(n)).collect();
    let (mut j1, mut j2) = (0.0, 0.0);
    for rec in rd.records() {
        let rec = rec.unwrap();
        let v = |i: usize| rec[i].parse::<f64>().unwrap();
        if v(t) > t_end {
            break;
        }
        j1 += 0.5 * u.iter().map(|&i| v(i) * v(i)).sum::<f64>();
        j2 += 0.5 * tau.iter().map(|&i| v(i) * v(i)).sum::<f64>();
    }
    (j1, j2)
}

fn report(s: &Summary, dir: &Path) -> String {
    let c = &s.controllers["csmc"];
    let p = &s.controllers["pt2fasmc"];
    let t_common = (c.steps.min(p.steps) as f64) / 1000.0;
    let (cj1, cj2) = chattering_until(dir, "csmc", t_common);
    let (pj1, pj2) = chattering_until(dir, "pt2fasmc", t_common);
    format!(
        "csmc:     J1 {:.4e} J2 {:.4e} ISE x {:.4e} y {:.4e} z {:.4e} diverged {} steps {}\n\
         pt2fasmc: J1 {:.4e} J2 {:.4e} ISE x {:.4e} y {:.4e} z {:.4e} diverged {} steps {}\n\
         over the {t_common:.3} s both flew: J1 csmc {cj1:.4e} pt2fasmc {pj1:.4e}, \
         J2 csmc {cj2:.4e} pt2fasmc {pj2:.4e}",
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
    )
}

#[test]
fn pt2fasmc_flies_scenario2_and_beats_csmc_on_position_ise() {
    let (s, dir) = scenario2();
    let c = &s.controllers["csmc"];
    let p = &s.controllers["pt2fasmc"];
    let report = report(s, dir);
    eprintln!("{report}");
    // Every claim is checked and every failed one listed.
    let claims = [
        (
            "PT2FASMC ran the 45 s without diverging",
            !p.diverged && p.steps == STEPS,
        ),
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
    for (v, steps) in [("csmc", c.steps), ("pt2fasmc", p.steps)] {
        let ts = std::fs::read_to_string(dir.join(v).join("timeseries.csv")).unwrap();
        let mut lines = ts.lines();
        let header = lines.next().unwrap();
        assert!(header.starts_with("t,x,y,z,phi,theta,psi,x_d"));
        assert!(header.ends_with("d_71,d_72,status"));
        assert_eq!(lines.count() as u64, steps.div_ceil(10));
        let ev = std::fs::read_to_string(dir.join(v).join("events.csv")).unwrap();
        assert!(ev.contains("actuator_fault") && ev.contains("parameter_change"));
    }
}

#[test]
fn csmc_with_table4_gains_diverges_after_the_faults() {
    let (s, dir) = scenario2();
    let c = &s.controllers["csmc"];
    let report = report(s, dir);
    eprintln!("{report}");
    assert!(
        c.diverged && c.steps > 5_000 && c.steps < STEPS,
        "CSMC no longer diverges between the first fault (5 s) and the end: the finding in \
         docs/results.md is stale and the J1/J2 claims must now be asserted\n{report}"
    );
    let ev = std::fs::read_to_string(dir.join("csmc").join("events.csv")).unwrap();
    assert!(
        ev.contains("diverge"),
        "no divergence event in events.csv:\n{ev}"
    );
}
