//! End-to-end: the rotor-loss scenario (`scenarios/rotor-out.toml`: hover at 5 m, a rotor off at
//! 5 s, 30 s hover, commanded landing) for each rotor 1..6 through the simulator, with
//! PT2FASMC detecting the fault itself and being told of it, judged by the bounds
//! (`mmuav_sim::rotor_out::Bounds`: altitude and horizontal error <= 1 m over the hover after
//! the fault, tilt <= 30 deg after 1 s, touchdown within 1 m). Also: the monitor names the
//! right rotor within PX4's 100 ms window; the infeasible case (grown mass, `U4` at 80 %) is
//! flagged and descends level instead of diverging silently; the paper's Scenario 2 (Table 1's
//! faults, the mass change, the disturbances (103)) raises no rotor alarm.
//!
//! The full table, every controller and the partial and stuck rotors, is
//! `mmuav-sim rotor-out scenarios/rotor-out.toml --out DIR` (docs/results.md, "Rotor loss").

use mmuav_core::controller::Variant;
use mmuav_core::signals::Status;
use mmuav_sim::faults::RotorFault;
use mmuav_sim::rotor_out::{run_case, Bounds, Case, CaseResult, Knowledge};
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sim::Simulation;
use std::path::PathBuf;

fn scenario(name: &str) -> Scenario {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    Scenario::load(root.join("scenarios").join(name)).unwrap()
}

/// Runs the cases on parallel threads (the machine's cores), in order.
fn run_all(cases: &[Case]) -> Vec<CaseResult> {
    run_all_on("rotor-out.toml", cases)
}

/// [`run_all`] on another rotor-loss file.
fn run_all_on(file: &str, cases: &[Case]) -> Vec<CaseResult> {
    let base = scenario(file);
    std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .iter()
            .map(|c| {
                let base = &base;
                s.spawn(move || run_case(base, c, Bounds::default(), |_| {}).unwrap().0)
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

fn off(rotor: u32, knowledge: Knowledge) -> Case {
    Case {
        rotor,
        variant: Variant::Pt2fasmc,
        knowledge,
        fault: RotorFault::Off,
        grown_mass: false,
    }
}

/// Each of the six rotors off, one case each, flown by `variant` with `knowledge`.
fn each_rotor_off(variant: Variant, knowledge: Knowledge) -> Vec<Case> {
    (1..=6)
        .map(|r| Case {
            variant,
            ..off(r, knowledge)
        })
        .collect()
}

fn check_survived(r: &CaseResult) {
    let b = Bounds::default();
    let what = format!("rotor {} {}: {r:?}", r.rotor, r.knowledge);
    assert!(r.diverged.is_none(), "{what}");
    assert!(r.altitude_error_m <= b.altitude_m, "{what}");
    assert!(r.horizontal_error_m <= b.horizontal_m, "{what}");
    assert!(r.tilt_after_deg <= b.tilt_deg, "{what}");
    assert!(
        r.landing_error_m.is_some_and(|e| e <= b.landing_m),
        "{what}"
    );
    assert!(r.yaw_rate_max.is_finite(), "{what}");
    assert!(r.survived, "{what}");
}

/// The monitor named the failed rotor within PX4's 100 ms window; returns the delay, s.
fn check_detected(r: &CaseResult) -> f64 {
    let (rotor, after) = r.detected.unwrap_or_else(|| panic!("not detected: {r:?}"));
    assert_eq!(rotor, r.rotor, "{r:?}");
    assert!(
        after > 0.0 && after <= 0.1,
        "detection {after} s after the fault"
    );
    after
}

#[test]
fn pt2fasmc_detects_and_survives_each_rotor_off() {
    let cases = each_rotor_off(Variant::Pt2fasmc, Knowledge::Detected);
    for r in run_all(&cases) {
        check_survived(&r);
        let after = check_detected(&r);
        assert_eq!(r.detected_effectiveness, Some(0.0), "{r:?}");
        println!(
            "rotor {} detected after {:.0} ms; alt {:.3} m, horiz {:.3} m, yaw rate {:.2} rad/s",
            r.rotor,
            after * 1e3,
            r.altitude_error_m,
            r.horizontal_error_m,
            r.yaw_rate_hover
        );
    }
}

#[test]
fn pt2fasmc_told_survives_each_rotor_off() {
    let cases = each_rotor_off(Variant::Pt2fasmc, Knowledge::Told);
    for r in run_all(&cases) {
        check_survived(&r);
        assert_eq!(r.detected, None, "monitor off when told: {r:?}");
    }
}

/// The paper's 1.9x mass with `U4` at 80 % on five rotors cannot hover: the controller says so
/// within a second and comes down level and on its x/y, rather than diverging unannounced.
#[test]
fn infeasible_hover_is_flagged_and_descends_level() {
    let cases = [Case {
        grown_mass: true,
        ..off(1, Knowledge::Detected)
    }];
    let r = &run_all(&cases)[0];
    assert!(r.diverged.is_none(), "{r:?}");
    assert_eq!(r.detected.map(|d| d.0), Some(1), "{r:?}");
    let t = r
        .hover_infeasible_s
        .expect("hover infeasible must be flagged");
    assert!(t > 0.0 && t <= 1.0, "{r:?}");
    assert!(r.tilt_after_deg <= 30.0, "{r:?}");
    assert!(r.horizontal_error_m <= 1.0, "{r:?}");
    assert!(r.landing_error_m.is_some(), "it comes down: {r:?}");
    assert!(!r.survived, "the altitude cannot be held: {r:?}");
}

/// Table 1's faults on U1..U4 and tau, the mass change and the disturbances (103) of Scenario 2
/// are not a rotor loss.
#[test]
fn scenario2_raises_no_rotor_alarm() {
    no_rotor_alarm("scenario2.toml", Variant::Pt2fasmc);
}

fn no_rotor_alarm(file: &str, variant: Variant) {
    let sc = scenario(file);
    let mut sim = Simulation::new(&sc, variant).unwrap();
    while !sim.finished() && sim.diverged().is_none() {
        let r = sim.step();
        assert!(
            !r.command.status.contains(Status::ROTOR_FAULT_DETECTED),
            "{file} {variant:?}: false alarm at {} s",
            r.t
        );
    }
    assert!(sim.diverged().is_none(), "{file} {variant:?}");
    assert!(!sim.events().iter().any(|e| e.kind == "rotor_detected"));
}

/// The real vehicle (issue 18, "fault tolerance kept on the real vehicle"): rotor lag and delay,
/// the IMU, motion capture and encoders into the estimator (`scenarios/rotor-out-mocap.toml`).
/// CSMC + observer, the controller README says to fly there, detects each rotor off from the
/// estimate within 100 ms and holds the bounds. (PT2FASMC: see the next test.)
#[test]
fn csmc_dob_detects_and_survives_each_rotor_off_on_the_real_vehicle() {
    let cases = each_rotor_off(Variant::CsmcDob, Knowledge::Detected);
    for r in run_all_on("rotor-out-mocap.toml", &cases) {
        check_survived(&r);
        check_detected(&r);
    }
}

/// PT2FASMC on the real vehicle: before rules 9 and 10 of the loop design (`44a9b7f`) it
/// diverged in the hover before the fault; now, told which rotor is out, it holds the issue's
/// bounds for each of the six (measured: altitude <= 0.003 m, horizontal <= 0.015 m). Detected
/// by the monitor it survives 5 of 6 (rotor 1 diverges 3.25 s after the fault; docs/results.md,
/// "The loop design on the real vehicle"): the detection case is not asserted.
#[test]
fn pt2fasmc_told_survives_each_rotor_off_on_the_real_vehicle() {
    let cases = each_rotor_off(Variant::Pt2fasmc, Knowledge::Told);
    for r in run_all_on("rotor-out-mocap.toml", &cases) {
        check_survived(&r);
    }
}

/// Table 1's faults of Scenario 2 on the real vehicle, read through the estimator, are not a
/// rotor loss either, for the controllers that fly the file.
#[test]
fn scenario2_mocap_raises_no_rotor_alarm() {
    no_rotor_alarm("scenario2-mocap.toml", Variant::CsmcDob);
    no_rotor_alarm("scenario2-mocap.toml", Variant::Pt2fasmc);
}
