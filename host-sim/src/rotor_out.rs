//! The rotor-loss campaign (issue 10): `scenarios/rotor-out.toml` for each rotor, controller
//! and way of knowing the fault, and the figures that say whether the vehicle survived.
//!
//! A case changes the scenario's one `[[rotor_faults]]` entry (rotor, fault kind), whether the
//! controller is told at the fault time (`tell_controller`, as ESC telemetry would) and whether
//! its rotor monitor decides (`FDI_ON`); [`grown_mass`] adds the paper's mass change (1.9x, 1.7x)
//! and the 20 % loss of effectiveness on `U4` at the fault time, the case the issue names as
//! infeasible.
//!
//! **Survived** ([`Bounds`], the issue's): over the hover after the fault (from the fault to
//! the landing command) the altitude error stays within 1 m and the horizontal error within
//! 1 m (PX4's SITL test of a hexacopter with motor 1 killed allows 4 m and 5 m); after a
//! transient of 1 s the tilt stays within 30 deg, to touchdown; the touchdown is within 1 m
//! (horizontally) of the target; the run does not leave the envelope. The yaw rate is
//! reported, not bounded.

use crate::faults::{ActuatorFault, Channel, FaultKind, RotorFault};
use crate::scenario::{ParameterChange, RotorFaultSpec, Scenario};
use crate::sim::{SimError, Simulation, StepRecord};
use mmuav_core::controller::Variant;
use mmuav_core::signals::Status;
use serde::{Deserialize, Serialize};

/// How the controller learns of the fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Knowledge {
    /// Told at the fault time (`set_rotor_effectiveness`), monitor off.
    Told,
    /// Its rotor monitor detects it (the default controller).
    Detected,
    /// Neither: monitor off, not told (the vehicle before issue 10's reconfiguration).
    Unaware,
}

impl Knowledge {
    /// The name in tables.
    pub fn name(self) -> &'static str {
        match self {
            Knowledge::Told => "told",
            Knowledge::Detected => "detected",
            Knowledge::Unaware => "unaware",
        }
    }
}

/// One case of the campaign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// Rotor 1..6.
    pub rotor: u32,
    /// Controller.
    pub variant: Variant,
    /// How the controller learns of the fault.
    pub knowledge: Knowledge,
    /// The fault (off, scale 0.5, stuck).
    pub fault: RotorFault,
    /// Add the grown mass and the 20 % thrust loss of [`grown_mass`].
    pub grown_mass: bool,
}

/// The survival bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// Altitude error over the hover after the fault, m.
    pub altitude_m: f64,
    /// Horizontal error over the hover after the fault, m.
    pub horizontal_m: f64,
    /// Tilt after the transient, deg.
    pub tilt_deg: f64,
    /// The transient after the fault, s.
    pub transient_s: f64,
    /// Horizontal distance of the touchdown from the target, m.
    pub landing_m: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds {
            altitude_m: 1.0,
            horizontal_m: 1.0,
            tilt_deg: 30.0,
            transient_s: 1.0,
            landing_m: 1.0,
        }
    }
}

/// What one case showed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// Rotor 1..6.
    pub rotor: u32,
    /// Controller name.
    pub controller: String,
    /// `told`, `detected` or `unaware`.
    pub knowledge: String,
    /// The fault in words.
    pub fault: String,
    /// Grown mass and thrust loss added.
    pub grown_mass: bool,
    /// Why the run was stopped, if it left the envelope.
    pub diverged: Option<String>,
    /// Simulated time, s.
    pub t_end: f64,
    /// Rotor the monitor declared (1..6) and when, s after the fault (negative: before it).
    pub detected: Option<(u32, f64)>,
    /// The effectiveness the monitor estimated.
    pub detected_effectiveness: Option<f64>,
    /// Largest `|z - z_d|` from the fault to the landing command, m.
    pub altitude_error_m: f64,
    /// Largest horizontal error from the fault to the landing command, m.
    pub horizontal_error_m: f64,
    /// Largest tilt `max(|phi|, |theta|)` in the transient, deg.
    pub tilt_transient_deg: f64,
    /// Largest tilt after the transient (to touchdown or the end), deg.
    pub tilt_after_deg: f64,
    /// Largest `|psi_dot|` from the fault to the landing command, rad/s.
    pub yaw_rate_max: f64,
    /// Mean `psi_dot` over the last 5 s before the landing command, rad/s.
    pub yaw_rate_hover: f64,
    /// Horizontal distance of the touchdown from the target, m (`None`: no touchdown).
    pub landing_error_m: Option<f64>,
    /// Vertical speed at touchdown, m/s.
    pub touchdown_speed_m_s: Option<f64>,
    /// When the controller flagged the hover infeasible, s after the fault.
    pub hover_infeasible_s: Option<f64>,
    /// Every bound met.
    pub survived: bool,
}

/// The paper's mass change (m x1.9, m1 and m2 x1.7) and Table 1's 20 % loss of effectiveness
/// on `U4`, both at `t` (Scenario 2's values, there at 5 s and 20 s).
pub fn grown_mass(sc: &mut Scenario, t: f64) {
    for (name, f) in [("m", 1.9), ("m1", 1.7), ("m2", 1.7)] {
        sc.parameter_changes.push(ParameterChange {
            start_s: t,
            parameter: name.into(),
            factor: Some(f),
            value: None,
        });
    }
    sc.faults.push(ActuatorFault {
        channel: Channel::U4,
        kind: FaultKind::LossOfEffectiveness,
        start_s: t,
        magnitude: 0.8,
        ramp_s: 0.0,
        decay_s: 5.0,
    });
}

/// The fault time of the base scenario (its first rotor fault) and the landing command (the
/// first step of `z`).
pub fn timeline(base: &Scenario) -> Result<(f64, f64), String> {
    let t_fault = base
        .rotor_faults
        .first()
        .map(|f| f.start_s)
        .ok_or("the rotor-out scenario needs one [[rotor_faults]] entry")?;
    let t_land = base
        .reference
        .z
        .steps
        .first()
        .map(|s| s.t)
        .ok_or("the rotor-out scenario needs a landing step in reference.z")?;
    if t_land <= t_fault {
        return Err(format!(
            "the landing command ({t_land} s) must come after the fault ({t_fault} s)"
        ));
    }
    Ok((t_fault, t_land))
}

/// The scenario of `case` from the base rotor-out scenario.
pub fn configure(base: &Scenario, case: &Case) -> Result<Scenario, String> {
    let (t_fault, _) = timeline(base)?;
    let mut sc = base.clone();
    sc.rotor_faults = vec![RotorFaultSpec {
        rotor: case.rotor,
        start_s: t_fault,
        fault: case.fault,
        tell_controller: case.knowledge == Knowledge::Told,
    }];
    let on = if case.knowledge == Knowledge::Detected {
        1.0
    } else {
        0.0
    };
    sc.controller.params.insert("FDI_ON".into(), on);
    if case.grown_mass {
        grown_mass(&mut sc, t_fault);
    }
    sc.name = format!(
        "rotor-out r{} {} {}{}",
        case.rotor,
        case.fault.describe(),
        case.knowledge.name(),
        if case.grown_mass { " grown-mass" } else { "" }
    );
    Ok(sc)
}

/// Accumulates the figures of [`CaseResult`] step by step.
#[derive(Debug, Clone)]
pub struct Judge {
    t_fault: f64,
    t_land: f64,
    bounds: Bounds,
    altitude: f64,
    horizontal: f64,
    tilt_transient: f64,
    tilt_after: f64,
    yaw_rate_max: f64,
    yaw_hover: (f64, u64),
    touchdown: Option<(f64, f64)>,
    detected_at: Option<f64>,
    infeasible_at: Option<f64>,
}

impl Judge {
    /// A judge for a run whose fault comes at `t_fault` and landing command at `t_land`.
    pub fn new(t_fault: f64, t_land: f64, bounds: Bounds) -> Judge {
        Judge {
            t_fault,
            t_land,
            bounds,
            altitude: 0.0,
            horizontal: 0.0,
            tilt_transient: 0.0,
            tilt_after: 0.0,
            yaw_rate_max: 0.0,
            yaw_hover: (0.0, 0),
            touchdown: None,
            detected_at: None,
            infeasible_at: None,
        }
    }

    /// One step's record.
    pub fn push(&mut self, r: &StepRecord) {
        let s = &r.state;
        let t = r.t;
        if self.detected_at.is_none() && r.command.status.contains(Status::ROTOR_FAULT_DETECTED) {
            self.detected_at = Some(t);
        }
        if self.infeasible_at.is_none() && r.command.status.contains(Status::HOVER_INFEASIBLE) {
            self.infeasible_at = Some(t);
        }
        if t < self.t_fault {
            return;
        }
        let tilt = s.attitude[0].abs().max(s.attitude[1].abs()).to_degrees();
        if self.touchdown.is_none() {
            if t < self.t_fault + self.bounds.transient_s {
                self.tilt_transient = self.tilt_transient.max(tilt);
            } else {
                self.tilt_after = self.tilt_after.max(tilt);
            }
        }
        if t < self.t_land {
            let ez = (s.position[2] - r.reference.position[2].v).abs();
            let eh = (s.position[0] - r.reference.position[0].v)
                .hypot(s.position[1] - r.reference.position[1].v);
            self.altitude = self.altitude.max(ez);
            self.horizontal = self.horizontal.max(eh);
            self.yaw_rate_max = self.yaw_rate_max.max(s.attitude_rate[2].abs());
            if t >= self.t_land - 5.0 {
                self.yaw_hover.0 += s.attitude_rate[2];
                self.yaw_hover.1 += 1;
            }
        }
        // touchdown: first time on the ground (z <= 2 cm) after the fault
        if self.touchdown.is_none() && s.position[2] <= 0.02 {
            let eh = (s.position[0] - r.reference.position[0].v)
                .hypot(s.position[1] - r.reference.position[1].v);
            self.touchdown = Some((eh, s.velocity[2]));
        }
    }

    /// The result, given the last state of the simulation.
    pub fn finish(&self, case: &Case, sim: &Simulation) -> CaseResult {
        let det = sim
            .controller()
            .rotor_monitor()
            .last_detection()
            .filter(|_| self.detected_at.is_some());
        let b = &self.bounds;
        let landing = self.touchdown.map(|t| t.0);
        let survived = sim.diverged().is_none()
            && self.altitude <= b.altitude_m
            && self.horizontal <= b.horizontal_m
            && self.tilt_after <= b.tilt_deg
            && landing.is_some_and(|e| e <= b.landing_m);
        CaseResult {
            rotor: case.rotor,
            controller: case.variant.name().into(),
            knowledge: case.knowledge.name().into(),
            fault: case.fault.describe(),
            grown_mass: case.grown_mass,
            diverged: sim.diverged().map(str::to_string),
            t_end: sim.time(),
            detected: self
                .detected_at
                .zip(det)
                .map(|(t, d)| (d.rotor as u32 + 1, t - self.t_fault)),
            detected_effectiveness: det.map(|d| d.effectiveness as f64),
            altitude_error_m: self.altitude,
            horizontal_error_m: self.horizontal,
            tilt_transient_deg: self.tilt_transient,
            tilt_after_deg: self.tilt_after,
            yaw_rate_max: self.yaw_rate_max,
            yaw_rate_hover: if self.yaw_hover.1 > 0 {
                self.yaw_hover.0 / self.yaw_hover.1 as f64
            } else {
                f64::NAN
            },
            landing_error_m: landing,
            touchdown_speed_m_s: self.touchdown.map(|t| t.1),
            hover_infeasible_s: self.infeasible_at.map(|t| t - self.t_fault),
            survived,
        }
    }
}

/// Runs `case` on the base rotor-out scenario to the end (or divergence); `each` sees every
/// step's record (for writing files).
pub fn run_case(
    base: &Scenario,
    case: &Case,
    bounds: Bounds,
    mut each: impl FnMut(&StepRecord),
) -> Result<(CaseResult, Simulation), SimError> {
    let sc = configure(base, case).map_err(SimError::Scenario)?;
    let (t_fault, t_land) = timeline(&sc).map_err(SimError::Scenario)?;
    let mut sim = Simulation::new(&sc, case.variant)?;
    let mut judge = Judge::new(t_fault, t_land, bounds);
    while !sim.finished() && sim.diverged().is_none() {
        let r = *sim.step();
        judge.push(&r);
        each(&r);
    }
    Ok((judge.finish(case, &sim), sim))
}

/// The campaign of docs/results.md, "Rotor loss": every rotor off, each controller, told and
/// detected; rotor 1 off unaware (each controller); rotor 1 at 50 % (told, detected) and
/// stuck (detected) for each controller; rotor 1 off with the grown mass (told, detected).
pub fn campaign() -> Vec<Case> {
    let mut v = Vec::new();
    let base = |rotor, variant, knowledge, fault| Case {
        rotor,
        variant,
        knowledge,
        fault,
        grown_mass: false,
    };
    for variant in Variant::ALL {
        for rotor in 1..=6 {
            for k in [Knowledge::Detected, Knowledge::Told] {
                v.push(base(rotor, variant, k, RotorFault::Off));
            }
        }
        v.push(base(1, variant, Knowledge::Unaware, RotorFault::Off));
        for k in [Knowledge::Detected, Knowledge::Told] {
            v.push(base(1, variant, k, RotorFault::Scale(0.5)));
        }
        v.push(base(1, variant, Knowledge::Detected, RotorFault::Stuck));
        for k in [Knowledge::Detected, Knowledge::Told] {
            v.push(Case {
                grown_mass: true,
                ..base(1, variant, k, RotorFault::Off)
            });
        }
    }
    v
}

fn opt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) => format!("{x:.digits$}"),
        None => "-".into(),
    }
}

/// The results as a Markdown table.
pub fn markdown_table(results: &[CaseResult]) -> String {
    let mut s = String::from(
        "| rotor | fault | controller | knows | detected (rotor, ms after) | alt err m | horiz err m | tilt transient / after deg | yaw rate max / hover rad/s | landing err m | touchdown m/s | hover infeasible s | survived |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in results {
        let det = match r.detected {
            Some((rot, dt)) => format!("{rot}, {:.0}", dt * 1e3),
            None => "-".into(),
        };
        let fault = if r.grown_mass {
            format!("{} + mass x1.9, U4 x0.8", r.fault)
        } else {
            r.fault.clone()
        };
        let survived = match &r.diverged {
            Some(why) => format!("no (diverged at {:.2} s: {why})", r.t_end),
            None if r.survived => "yes".into(),
            None => "no".into(),
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.1} / {:.1} | {:.2} / {:.2} | {} | {} | {} | {} |\n",
            r.rotor,
            fault,
            r.controller,
            r.knowledge,
            det,
            r.altitude_error_m,
            r.horizontal_error_m,
            r.tilt_transient_deg,
            r.tilt_after_deg,
            r.yaw_rate_max,
            r.yaw_rate_hover,
            opt(r.landing_error_m, 3),
            opt(r.touchdown_speed_m_s, 2),
            opt(r.hover_infeasible_s, 2),
            survived
        ));
    }
    s
}
