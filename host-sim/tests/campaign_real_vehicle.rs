//! Campaigns on the real vehicle (issue 17 part 5): a campaign whose base has real actuators and
//! sensors (scenarios/campaign-paper-envelope-mocap.toml and campaign-beyond-mocap.toml on
//! scenario2-mocap.toml), and campaign files that carry `[actuators]` / `[sensors]` of their own,
//! with errors naming the key.

use std::path::{Path, PathBuf};

use mmuav_sim::campaign::Campaign;
use mmuav_sim::sensors::{FixSource, SensorModel};

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// A campaign file in a fresh temporary directory, its base the shipped `base` by absolute path.
fn campaign_file(tag: &str, base: &str, body: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mmuav-campaign-rv-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("c.toml");
    let base = scenarios_dir().join(base);
    std::fs::write(
        &p,
        format!(
            "name = \"rv\"\nbase = {:?}\nseed = 7\nruns = 4\ncontrollers = [\"csmc-dob\"]\n{body}",
            base.display().to_string()
        ),
    )
    .unwrap();
    p
}

/// `real` (a campaign file on scenario2-mocap's vehicle) draws what `ideal` draws, run for run,
/// on the real actuators and sensors, each run's sensors seeded by its run seed. The initial
/// offsets come after the noise scale in the draw stream: they are the same only where `ideal`'s
/// noise scale is a fixed value (no draw), `same_offsets`.
fn same_draws_on_the_real_vehicle(real: &str, ideal: &str, same_offsets: bool) {
    let dir = scenarios_dir();
    let rv = Campaign::load(&dir.join(real), Some(20)).unwrap();
    let ideal = Campaign::load(&dir.join(ideal), Some(20)).unwrap();
    assert!(!rv.base.actuators.ideal);
    assert_eq!(rv.base.sensors.model, SensorModel::Real);
    assert_eq!(rv.base.sensors.fix.source, FixSource::Mocap);
    assert_eq!(rv.controllers, ideal.controllers);
    assert_eq!(rv.runs, ideal.runs);
    let mut seeds = std::collections::BTreeSet::new();
    for i in 0..20 {
        let (a, b) = (rv.spec.draw(i), ideal.spec.draw(i));
        // the same faults, masses, disturbance and offsets (only the white noise is not drawn)
        assert_eq!(a.seed, b.seed);
        assert_eq!(a.actuator, b.actuator, "run {i}");
        assert_eq!(a.rotor, b.rotor, "run {i}");
        assert_eq!(a.mass, b.mass, "run {i}");
        assert_eq!(a.disturbance, b.disturbance, "run {i}");
        if same_offsets {
            assert_eq!(a.initial_offset, b.initial_offset, "run {i}");
        } else {
            assert_ne!(a.initial_offset, b.initial_offset, "run {i}");
        }
        assert_eq!(a.noise_scale, None);
        let s = rv.scenario(&a).unwrap();
        // each run's sensors have the run's seed; the vehicle is the base's
        assert_eq!(s.sensors.seed, a.seed);
        assert_eq!(s.actuators, rv.base.actuators);
        assert_eq!(s.faults.len(), ideal.scenario(&b).unwrap().faults.len());
        seeds.insert(s.sensors.seed);
    }
    assert_eq!(seeds.len(), 20);
    // a campaign on the true state keeps its base's sensor seed (its figures unchanged)
    let s = ideal.scenario(&ideal.spec.draw(3)).unwrap();
    assert_eq!(s.sensors.model, SensorModel::TrueState);
    assert_eq!(s.sensors.seed, ideal.base.sensors.seed);
}

#[test]
fn the_mocap_envelope_flies_the_paper_envelope_draws_on_the_real_vehicle() {
    same_draws_on_the_real_vehicle(
        "campaign-paper-envelope-mocap.toml",
        "campaign-paper-envelope.toml",
        true,
    );
}

#[test]
fn the_mocap_beyond_file_flies_the_beyond_draws_on_the_real_vehicle() {
    // the beyond file draws a noise scale of 1..3 before the offsets; this one draws none
    same_draws_on_the_real_vehicle("campaign-beyond-mocap.toml", "campaign-beyond.toml", false);
}

#[test]
fn a_campaign_file_may_carry_actuators_and_sensors() {
    let p = campaign_file(
        "ok",
        "scenario2.toml",
        "[actuators]\nideal = false\narm_tau_s = 0.01\n[sensors]\nmodel = \"real\"\n[sensors.fix]\nsource = \"rtk_gnss\"\n",
    );
    let c = Campaign::load(&p, None).unwrap();
    assert!(!c.base.actuators.ideal);
    assert_eq!(c.base.actuators.arm_tau_s, Some(0.01));
    assert_eq!(c.base.sensors.model, SensorModel::Real);
    assert_eq!(c.base.sensors.fix.source, FixSource::RtkGnss);
    let d = c.spec.draw(1);
    let s = c.scenario(&d).unwrap();
    assert_eq!(s.sensors.seed, d.seed);
    assert_eq!(s.sensors.fix.source, FixSource::RtkGnss);
    // and the other way: the real vehicle's base back on the true state and ideal actuators
    let p = campaign_file(
        "back",
        "scenario2-mocap.toml",
        "[actuators]\nideal = true\n[sensors]\nmodel = \"true_state\"\n",
    );
    let c = Campaign::load(&p, None).unwrap();
    assert!(c.base.actuators.ideal);
    assert_eq!(c.base.sensors.model, SensorModel::TrueState);
    let _ = std::fs::remove_dir_all(p.parent().unwrap());
}

#[test]
fn a_bad_actuators_or_sensors_section_is_named() {
    for (tag, body, named) in [
        ("a1", "[actuators]\narm_tau = 0.01\n", "arm_tau"),
        (
            "a2",
            "[actuators]\nideal = false\narm_tau_s = -1.0\n",
            "actuators.arm_tau_s",
        ),
        ("s1", "[sensors]\nmodle = \"real\"\n", "modle"),
        (
            "s2",
            "[sensors.fix]\nlatency_s = 1.0\n",
            "sensors.fix.latency_s",
        ),
        ("s3", "[sensors.fix]\nsource = \"sonar\"\n", "sonar"),
    ] {
        let p = campaign_file(tag, "scenario2.toml", body);
        let e = Campaign::load(&p, None).unwrap_err().to_string();
        assert!(e.contains(named), "{tag}: {e}");
        let _ = std::fs::remove_dir_all(p.parent().unwrap());
    }
}
