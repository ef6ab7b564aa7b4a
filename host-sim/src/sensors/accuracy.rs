//! The estimator's accuracy on a flown trajectory: the scenario is run with its controller
//! reading what the scenario says (today the true state), and the sensors and the core's
//! estimator run alongside on the true plant, so the estimate is scored against the truth
//! without feeding back (an open-loop measurement of the estimator; the closed loop is the
//! simulator's `[sensors] model = "real"`).
//!
//! Errors after `from_s`, as [`super::estimate_errors`] defines them.

use super::{estimate_errors, true_acceleration, Sensors, SensorsSpec};
use crate::plant::{ModelSwitches, PlantInput};
use crate::scenario::Scenario;
use crate::sim::{SimError, Simulation};
use mmuav_core::estimation::{Estimator, EstimatorStatus};
use mmuav_core::variant::Variant;

/// RMS and largest errors: tilt (rad), yaw (rad), position (m), velocity (m/s).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Accuracy {
    /// Root mean square of each error.
    pub rms: [f64; 4],
    /// Largest of each error.
    pub max: [f64; 4],
    /// Samples scored.
    pub samples: u64,
    /// Steps with `NOT_CONVERGED` or `DEAD_RECKONING` after `from_s`.
    pub degraded_steps: u64,
    /// The run diverged (the controller's, not the estimator's doing).
    pub diverged: bool,
}

/// Runs `scenario` with `variant` and scores the estimator on `spec`'s sensors from `from_s`.
pub fn estimate_alongside(
    scenario: &Scenario,
    variant: Variant,
    spec: &SensorsSpec,
    from_s: f64,
) -> Result<Accuracy, SimError> {
    let mut sim = Simulation::new(scenario, variant)?;
    let hz = scenario.timing.control_hz;
    let g = scenario.plant.g;
    let mut sensors = Sensors::new(spec, hz);
    let cfg = spec.estimator_config(g);
    let mut est = Estimator::new(&cfg).map_err(|e| SimError::Scenario(e.to_string()))?;
    let sw = ModelSwitches {
        ground: scenario.options.ground,
        ..ModelSwitches::default()
    };
    let dt = sim.dt();
    let mut acc = Accuracy::default();
    let mut sq = [0.0; 4];
    // Before the first command the vehicle is taken as held at hover thrust (the scenarios start
    // in the air, at rest).
    let hover = PlantInput {
        u: [
            0.0,
            0.0,
            0.0,
            crate::plant::hover_thrust(sim.plant_params()),
        ],
        tau: [0.0; 2],
    };
    let mut a = true_acceleration(sim.plant_params(), &sw, sim.plant(), &hover, &[0.0; 8]);
    while !sim.finished() {
        let t = sim.time();
        let frame = sensors.sample(t, sim.plant(), &a, g);
        let out = est.step(dt as f32, &frame);
        if t >= from_s {
            let e = estimate_errors(&out.measurement, sim.plant());
            for i in 0..4 {
                sq[i] += e[i] * e[i];
                acc.max[i] = acc.max[i].max(e[i]);
            }
            acc.samples += 1;
            if out.status.contains(EstimatorStatus::NOT_CONVERGED)
                || out.status.contains(EstimatorStatus::DEAD_RECKONING)
            {
                acc.degraded_steps += 1;
            }
        }
        let rec = *sim.step();
        if sim.diverged().is_some() {
            acc.diverged = true;
            break;
        }
        let u = PlantInput {
            u: rec.u_applied,
            tau: rec.tau_applied,
        };
        a = true_acceleration(sim.plant_params(), &sw, sim.plant(), &u, &rec.disturbance);
    }
    let n = acc.samples.max(1) as f64;
    acc.rms = sq.map(|v| (v / n).sqrt());
    Ok(acc)
}
