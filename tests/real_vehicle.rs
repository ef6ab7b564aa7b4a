//! End-to-end: Scenario 2 on the real vehicle's actuators (`scenarios/scenario2-real-actuators.toml`:
//! rotor thrust lag 12.5/25 ms, arm-torque lag 5 ms, one control period of command delay; true
//! state), as docs/results.md ("The real vehicle") reports it. What holds, asserted so that a
//! change fails here: CSMC plus the observer flies all 45 s and never loses track by issue 18's
//! rule (after 5 s, |e_z| <= 0.3 m and horizontal error <= 1 m), and the actuators really act
//! (the produced rotor forces are not the commanded ones). And on `scenario2-mocap.toml` (the real
//! sensors and the estimator too): the estimate csmc-dob reads stays finite and follows the truth.
//! With the estimator's output errors stated to the loop design (the file's `[noise]`, issue 18),
//! csmc-dob and PT2FASMC fly the whole of `scenario2-mocap` and never lose track.
//! And PT2FASMC with the controller's model of the stated actuators (issue 18,
//! `mmuav_core::control::actuator_model`): it flies and tracks the real actuators with an
//! increment energy of U1..U3 within 10x its ideal-vehicle figure (issue 18's target), where
//! without the model (the same run with `VB_TAU_* = VB_DELAY = 0`) it is over 100x. Since rules
//! 9 and 10 of the loop design (`44a9b7f`): its input-gain ratios learn the pitch fault and not
//! the rotor lag, it tracks `scenario2-mocap` at least as well as csmc-dob on x, y and z, and it
//! keeps track on `scenario2-gnss`, where csmc-dob loses altitude.

use mmuav_core::controller::Variant;
use mmuav_sim::metrics::{Accumulator, TrackWatch, LOST_TRACK};
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sim::Simulation;
use std::path::PathBuf;

/// csmc-dob on the real actuators with the design of before the delay budget (`VB_DELAY_U = 0`:
/// rules 1-10) keeps track. With the file's 10 ms budget (rule 11: its observers of `U1..U4`
/// at 35 1/s instead of 120) it still flies the 45 s but loses track at 11.8 s: after U2's 25 %
/// loss at 10 s the pitch swings to 0.12 rad and x drifts 1.17 m (docs/results.md, "Delay
/// budget"); without adaptive gains its fault response is the observer's.
#[test]
fn csmc_dob_flies_scenario2_on_the_real_actuators() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let budget = Scenario::load(root.join("scenarios/scenario2-real-actuators.toml")).unwrap();
    let mut sim = Simulation::new(&budget, Variant::CsmcDob).unwrap();
    while !sim.finished() && sim.diverged().is_none() {
        sim.step();
    }
    assert!(
        sim.diverged().is_none(),
        "with the budget: {:?}",
        sim.diverged()
    );
    let mut sc = budget.clone();
    sc.controller.params.insert("VB_DELAY_U".into(), 0.0);
    let mut sim = Simulation::new(&sc, Variant::CsmcDob).unwrap();
    let a = *sim.actuators();
    assert!(!a.ideal && a.delay_periods == 1, "{a:?}");
    assert_eq!((a.rotor_tau_up_s, a.rotor_tau_down_s), (0.0125, 0.025));
    let mut watch = TrackWatch::new(LOST_TRACK);
    let mut largest_lag = 0.0f64;
    while !sim.finished() && sim.diverged().is_none() {
        let r = *sim.step();
        watch.push(&r);
        for i in 0..6 {
            let want = (r.command.rotor_forces[i] as f64).clamp(0.0, 20.0);
            largest_lag = largest_lag.max((r.rotor_forces[i] - want).abs());
        }
    }
    assert!(sim.diverged().is_none(), "diverged: {:?}", sim.diverged());
    assert_eq!(sim.steps(), 45_000);
    assert_eq!(
        watch.lost_at(),
        None,
        "lost track at {:?} s",
        watch.lost_at()
    );
    // the step faults (5, 10, 15, 20 s) and the mass change move the commands by far more than
    // 0.1 N within a rotor time constant: the lag shows
    assert!(
        largest_lag > 0.1,
        "produced forces follow the commands at once: {largest_lag}"
    );
}

/// Scenario 2 on the real vehicle with motion capture (`scenarios/scenario2-mocap.toml`: the real
/// actuators above plus an IMU, 100 Hz / 5 ms / 1 mm fixes and 14-bit encoders into the core's
/// estimator, whose estimate is what the controller reads): the estimator is in the
/// loop, its estimate is finite at every step of the run, and while the vehicle is still
/// near level (true tilt < 0.5 rad) it is within the motion-capture class of accuracy: position
/// within 1 cm (10 sigma of the 1 mm fixes), heading within 0.02 rad (10 sigma of the 2 mrad
/// fixes), velocity within 0.5 m/s.
#[test]
fn on_scenario2_mocap_the_estimate_that_csmc_dob_reads_follows_the_truth() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(root.join("scenarios/scenario2-mocap.toml")).unwrap();
    let mut sim = Simulation::new(&sc, Variant::CsmcDob).unwrap();
    let mut near_level = 0u64;
    while !sim.finished() && sim.diverged().is_none() {
        let r = *sim.step();
        let m = r
            .estimate
            .expect("real sensors: the controller reads the estimate");
        let all = m
            .attitude
            .iter()
            .chain(&m.attitude_rate)
            .chain(&m.position)
            .chain(&m.velocity)
            .chain(&m.joint)
            .chain(&m.joint_rate);
        assert!(all.clone().all(|v| v.is_finite()), "t = {}: {m:?}", r.t);
        let tilt = r.state.attitude[0].abs().max(r.state.attitude[1].abs());
        if tilt < 0.5 {
            near_level += 1;
            let [_, yaw, pos, vel] = mmuav_sim::sensors::estimate_errors(&m, &r.state);
            assert!(pos < 0.01, "t = {}: position error {pos} m", r.t);
            assert!(yaw < 0.02, "t = {}: yaw error {yaw} rad", r.t);
            assert!(vel < 0.5, "t = {}: velocity error {vel} m/s", r.t);
        }
    }
    assert!(near_level > 500, "{near_level} steps near level");
    // whether it flies is csmc_dob_and_pt2fasmc_fly_scenario2_mocap's
    println!(
        "csmc-dob on scenario2-mocap: {} steps, diverged: {:?}",
        sim.steps(),
        sim.diverged()
    );
}

/// One whole run of `variant` on `sc`: (diverged, lost track at, increment energy of U1..U3).
fn fly(sc: &Scenario, variant: Variant) -> (Option<String>, Option<f64>, f64) {
    let (d, lost, ie, _) = fly_ise(sc, variant);
    (d, lost, ie)
}

/// [`fly`] with the ISE after the transient (5 s) of x, y, z.
fn fly_ise(sc: &Scenario, variant: Variant) -> (Option<String>, Option<f64>, f64, [f64; 3]) {
    let mut sim = Simulation::new(sc, variant).unwrap();
    let mut watch = TrackWatch::new(LOST_TRACK);
    let mut acc = Accumulator::new(
        sc.dt(),
        sc.total_steps(),
        sc.metrics.chattering_samples as u64,
    );
    while !sim.finished() && sim.diverged().is_none() {
        let r = *sim.step();
        watch.push(&r);
        acc.push(&r);
    }
    let d = sim.diverged().map(|s| s.to_string());
    let s = acc.finish(d.is_some(), 0.0);
    let ise = &s.after_transient.ise;
    (
        d,
        watch.lost_at(),
        s.chattering.increment_energy.u1_u3,
        [ise.x, ise.y, ise.z],
    )
}

/// PT2FASMC on the real actuators: with the actuator model (what the simulator states from the
/// file's `[actuators]`) it flies all 45 s, never loses track, and its increment energy of
/// U1..U3 is within 10x the ideal vehicle's (issue 18's target; measured 1.17x at `44a9b7f`,
/// docs/results.md); with the model switched off (`VB_TAU_UP = VB_TAU_DOWN = VB_TAU_ARM =
/// VB_DELAY = 0`, and no delay budget `VB_DELAY_U = 0`: observer and gain laws read the command)
/// the figure is over 100x (measured 550x): the model is what removes it. (With the file's
/// 10 ms budget and no model the figure is 1.06x: rule 11's observers and dead zone tolerate the
/// unmodelled lag as well.)
#[test]
fn pt2fasmc_tracks_the_real_actuators_with_the_actuator_model() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let ideal = Scenario::load(root.join("scenarios/scenario2.toml")).unwrap();
    let real = Scenario::load(root.join("scenarios/scenario2-real-actuators.toml")).unwrap();
    let (d, _, ie_ideal) = fly(&ideal, Variant::Pt2fasmc);
    assert!(d.is_none() && ie_ideal > 0.0, "{d:?} {ie_ideal}");
    let (d, lost, ie) = fly(&real, Variant::Pt2fasmc);
    assert!(d.is_none(), "diverged: {d:?}");
    assert_eq!(lost, None, "lost track at {lost:?} s");
    assert!(
        ie <= 10.0 * ie_ideal,
        "increment energy {ie} vs ideal {ie_ideal}"
    );
    let mut unmodelled = real.clone();
    for k in [
        "VB_TAU_UP",
        "VB_TAU_DOWN",
        "VB_TAU_ARM",
        "VB_DELAY",
        "VB_DELAY_U",
    ] {
        unmodelled.controller.params.insert(k.into(), 0.0);
    }
    let (_, _, ie_cmd) = fly(&unmodelled, Variant::Pt2fasmc);
    assert!(
        ie_cmd > 100.0 * ie_ideal,
        "without the model: {ie_cmd} vs ideal {ie_ideal}"
    );
    println!(
        "pt2fasmc IE U1..U3: ideal {ie_ideal}, real actuators {ie}, without the model {ie_cmd}"
    );
}

/// Issue 17 asks that csmc-dob fly `scenario2-mocap`; issue 18 that PT2FASMC does too, and track
/// at least as well. With the controller's actuator model and the estimator's errors stated to
/// the loop design (the file's `[noise]`: the open-loop estimator accuracy and the sensors'
/// specifications), both fly the whole 45 s and never lose track by issue 18's rule (measured at
/// `44a9b7f`: max |e_z| after 5 s 0.089 m csmc-dob, 0.053 m PT2FASMC; docs/results.md), and
/// since rules 9 and 10 PT2FASMC's ISE after 5 s is at or below csmc-dob's on x, y and z
/// (measured 0.37x, 0.39x, 0.30x on this seed; 9 of 10 seeds).
#[test]
fn csmc_dob_and_pt2fasmc_fly_scenario2_mocap() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(root.join("scenarios/scenario2-mocap.toml")).unwrap();
    assert!(sc.noise.velocity > 0.0, "the estimator's errors are stated");
    let mut ise = Vec::new();
    for v in [Variant::CsmcDob, Variant::Pt2fasmc] {
        let (d, lost, ie, e) = fly_ise(&sc, v);
        assert!(d.is_none(), "{v}: diverged: {d:?}");
        assert_eq!(lost, None, "{v}: lost track at {lost:?} s");
        println!("{v} on scenario2-mocap: flies, increment energy U1..U3 {ie}, ISE x y z {e:?}");
        ise.push(e);
    }
    for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
        assert!(
            ise[1][k] <= ise[0][k],
            "{axis}: PT2FASMC {} above csmc-dob {}",
            ise[1][k],
            ise[0][k]
        );
    }
}

/// `scenario2-gnss` (RTK GNSS 10 Hz / 0.12 s into the estimator, the real actuators): PT2FASMC
/// flies the whole 45 s and keeps track (measured at `44a9b7f`: max |e_z| after 5 s 0.14 m; 10 of
/// 10 seeds), where csmc-dob flies but loses altitude after the 5 s mass change (|e_z| up to
/// 0.67 m; every seed): issue 18's real-vehicle files, the GNSS one.
#[test]
fn pt2fasmc_keeps_track_on_scenario2_gnss_where_csmc_dob_loses_it() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(root.join("scenarios/scenario2-gnss.toml")).unwrap();
    let (d, lost, ie) = fly(&sc, Variant::Pt2fasmc);
    assert!(d.is_none(), "diverged: {d:?}");
    assert_eq!(lost, None, "lost track at {lost:?} s");
    let (d, lost_dob, _) = fly(&sc, Variant::CsmcDob);
    assert!(d.is_none(), "csmc-dob diverged: {d:?}");
    assert!(lost_dob.is_some(), "csmc-dob kept track");
    println!("scenario2-gnss: PT2FASMC tracks (IE {ie}), csmc-dob lost track at {lost_dob:?} s");
}

/// The input-gain ratios `g_hat_m / g_hat_m(0)` of one PT2FASMC run of `sc`, every step:
/// (time, ratios).
fn ratios(sc: &Scenario) -> Vec<(f64, [f32; 6])> {
    let mut sim = Simulation::new(sc, Variant::Pt2fasmc).unwrap();
    let mut out = Vec::new();
    let mut g0 = None;
    while !sim.finished() && sim.diverged().is_none() {
        let r = *sim.step();
        let g = r.command.diag.g_hat;
        let g0 = *g0.get_or_insert(g);
        out.push((r.t, std::array::from_fn(|i| g[i] / g0[i])));
    }
    assert!(sim.diverged().is_none(), "diverged: {:?}", sim.diverged());
    out
}

/// The smallest and largest ratio of channel `m` over `[a, b)` s.
fn ratio_range(run: &[(f64, [f32; 6])], m: usize, a: f64, b: f64) -> (f32, f32) {
    run.iter()
        .filter(|(t, _)| (a..b).contains(t))
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), (_, r)| {
            (lo.min(r[m]), hi.max(r[m]))
        })
}

/// Issue 18's central problem: on the real actuators the input-gain laws must learn faults and
/// not the rotor lag. With the laws on the surfaces with the lag's part taken out
/// (`mmuav_core::control::lag_surface`, rule 9) and the rotors' observers on the command (rule
/// 10): in a quiet hover at 5 m on the real actuators (true state; `rotor-out-mocap.toml`
/// without its fault and sensors) the roll and pitch ratios stay within 5 % of 1 for 10 s
/// (before: pitch 0.33 within 0.24 s); along Scenario 2 the pitch ratio stays within
/// [0.9, 1.2] until U2's 25 % loss at 10 s (before: down to 0.32) and then learns it: below
/// 0.8 within 5 s (measured 0.73; the ideal vehicle's run reaches 0.79 at 12 s).
#[test]
fn pt2fasmc_ratios_learn_the_pitch_fault_and_not_the_rotor_lag() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut hover = Scenario::load(root.join("scenarios/rotor-out-mocap.toml")).unwrap();
    hover.rotor_faults.clear();
    hover.sensors = Scenario::load(root.join("scenarios/scenario2-real-actuators.toml"))
        .unwrap()
        .sensors;
    hover.duration_s = 10.0;
    let h = ratios(&hover);
    for m in [0, 1] {
        let (lo, hi) = ratio_range(&h, m, 0.0, 10.0);
        println!("hover, channel {m}: ratio in [{lo}, {hi}]");
        assert!(lo >= 0.95 && hi <= 1.05, "hover, channel {m}: [{lo}, {hi}]");
    }
    let sc = Scenario::load(root.join("scenarios/scenario2-real-actuators.toml")).unwrap();
    let run = ratios(&sc);
    let (lo, hi) = ratio_range(&run, 1, 0.0, 10.0);
    let (lo_fault, _) = ratio_range(&run, 1, 10.0, 15.0);
    println!("scenario 2, pitch: [{lo}, {hi}] before the fault, down to {lo_fault} after");
    assert!(
        lo >= 0.9 && hi <= 1.2,
        "pitch before its fault: [{lo}, {hi}]"
    );
    assert!(lo_fault < 0.8, "pitch after its 25 % loss: {lo_fault}");
}

/// Issue 18's delay-margin target, held where it is reached: with the delay budget of the file
/// (rule 11 of `core/src/control/design.rs`), PT2FASMC flies and tracks `scenario2-real-actuators`
/// (the margins tool's rule: no divergence; after 5 s `|e_z| <= 0.3 m`, horizontal error
/// <= 1 m, yaw and joint errors <= 0.2 rad) with 10 ms of extra delay on each loop group's
/// commands, one group at a time (measured margins 19 / 21 / 27 / 50+ / 13 ms; before the
/// budget 4 / 4 / 4 / 50+ / 4 ms, which this test would fail on every group but horizontal).
#[test]
fn pt2fasmc_holds_10_ms_of_extra_delay_on_every_group_of_the_real_actuators() {
    use mmuav_sim::loop_break::LoopGroup;
    use mmuav_sim::margins::run;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(root.join("scenarios/scenario2-real-actuators.toml")).unwrap();
    let periods = (0.010 / sc.dt()).round() as usize;
    assert_eq!(periods, 10);
    for g in LoopGroup::ALL {
        let v = run(&sc, Variant::Pt2fasmc, Some((g, 1.0, periods))).unwrap();
        assert!(v.tracks(), "{}: {v:?}", g.name());
    }
}
