//! The closed loop: the flight core's [`Controller`] (f32, through its `step`, exactly as the
//! firmware runs it) against the f64 [`crate::plant`], with the faults, parameter
//! changes, disturbances and sensor noise of a [`Scenario`].
//!
//! One [`Simulation::step`] is one control period `dt`:
//! 1. scheduled events due at `t` take effect (faults start, parameters change, disturbances
//!    start) and are logged;
//! 2. the reference at `t` and the measurement at `t` go to `Controller::step(dt, ..)` (or to an external [`FlightComputer`], e.g. the firmware
//!    under QEMU, set by [`Simulation::set_flight_computer`]). The measurement is, with
//!    `[sensors] model = "real"` (the default), the core's [`Estimator`] stepped on the
//!    [`Sensors`] sampled at `t` (IMU at the true specific force: the acceleration at the end of
//!    the previous step, with the input acting then); with `model = "true_state"`, the true
//!    state plus the seeded `[noise]` (the paper's setting);
//! 3. the command enters the scenario's transport delay ([`crate::actuators`]; none on the
//!    ideal vehicle) and the delayed six rotor forces pass through the rotor faults and the
//!    rotor force limits, the delayed arm torques through the channel faults of Table 1 on
//!    `tau1, tau2`: these are the actuators' targets;
//! 4. the plant is integrated over `dt` by `substeps` RK4 steps and the disturbances (103)
//!    evaluated at the RK4 stage times. Ideal actuators: the targets act at once and are held
//!    over the period (ZOH). Real actuators: the rotor thrusts and the arm torques follow their
//!    targets by the exact first-order lags, the plant getting their mean over each sub-step.
//!    The forward map (6) turns the produced rotor forces into `U1..U4` and the channel faults
//!    (2)-(3) act on those;
//! 5. the state is checked against the scenario's envelope: a run that leaves it, or goes
//!    non-finite, is stopped and reported by [`Simulation::diverged`] (no panic, no NaN).

use crate::actuators::{
    ActuatorGroup, ActuatorModel, CommandDelay, LagState, LoopPerturbation, WholeCommand,
};
use crate::faults::{disturbance_103, RotorFault};
use crate::loop_break::LoopBreak;
use crate::plant::{self, ModelSwitches, PlantInput, PlantParams, PlantState};
use crate::scenario::{AxisGenerator, AxisValue, NoiseSpec, Scenario};
use crate::sensors::{true_acceleration, SensorModel, Sensors};
use mmuav_core::controller::{Controller, Variant};
use mmuav_core::estimation::{Estimate, Estimator, ImuSample, SensorFrame};
use mmuav_core::fault::rotor_monitor::RotorDetection;
use mmuav_core::params::ControllerConfig;
use mmuav_core::signals::{Command, Measurement, Reference, Status};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Why a simulation could not be built or changed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The scenario is invalid.
    #[error("invalid scenario: {0}")]
    Scenario(String),
    /// The controller rejected its configuration.
    #[error("controller configuration: {0}")]
    Controller(String),
    /// A rotor index outside 0..6.
    #[error("rotor index {0} out of range 0..6")]
    RotorIndex(usize),
    /// An impossible fault.
    #[error("invalid fault: {0}")]
    Fault(String),
}

/// The reference of one step in f64, with the derivatives the controller needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceSample {
    /// `[x_d, y_d, z_d]` and derivatives.
    pub position: [AxisValue; 3],
    /// `psi_d` and derivatives.
    pub yaw: AxisValue,
    /// `[q1_d, q2_d]` (rad) and derivatives.
    pub joint: [AxisValue; 2],
}

impl ReferenceSample {
    /// The six tracked outputs `[x_d, y_d, z_d, psi_d, q1_d, q2_d]`.
    pub fn outputs(&self) -> [f64; 6] {
        [
            self.position[0].v,
            self.position[1].v,
            self.position[2].v,
            self.yaw.v,
            self.joint[0].v,
            self.joint[1].v,
        ]
    }

    fn axes(&self) -> [AxisValue; 6] {
        [
            self.position[0],
            self.position[1],
            self.position[2],
            self.yaw,
            self.joint[0],
            self.joint[1],
        ]
    }

    fn from_axes(a: [AxisValue; 6]) -> Self {
        Self {
            position: [a[0], a[1], a[2]],
            yaw: a[3],
            joint: [a[4], a[5]],
        }
    }

    /// The f32 [`Reference`] the core takes.
    pub fn to_core(&self) -> Reference {
        let f = |v: f64| v as f32;
        Reference {
            position: self.position.map(|a| f(a.v)),
            velocity: self.position.map(|a| f(a.d)),
            acceleration: self.position.map(|a| f(a.dd)),
            yaw: f(self.yaw.v),
            yaw_rate: f(self.yaw.d),
            yaw_acceleration: f(self.yaw.dd),
            joint: self.joint.map(|a| f(a.v)),
            joint_rate: self.joint.map(|a| f(a.d)),
            joint_acceleration: self.joint.map(|a| f(a.dd)),
        }
    }
}

/// A set point to hold (the gateway's position/yaw/arm targets).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HoldTarget {
    /// `[x, y, z]`, m.
    pub position: [f64; 3],
    /// Yaw, rad.
    pub yaw: f64,
    /// `[q1, q2]`, rad.
    pub joint: [f64; 2],
}

/// Where the reference comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReferenceSource {
    /// The scenario's trajectory at the current time.
    Scenario,
    /// Go to and hold a set point, smoothed by a critically damped second-order filter.
    Hold(HoldTarget),
}

/// Natural frequency of the filter that smooths a [`ReferenceSource::Hold`] target, rad/s.
pub const HOLD_FILTER_WN: f64 = 1.0;

/// Everything about one control step (the state and reference at its start, what was
/// commanded and what the actuators really produced during it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepRecord {
    /// Index of the step (0 for the first).
    pub step: u64,
    /// Time at the start of the step, s.
    pub t: f64,
    /// Plant state at `t`.
    pub state: PlantState,
    /// Reference at `t`.
    pub reference: ReferenceSample,
    /// What the controller commanded (at `t`; it acts after the actuators' delay).
    pub command: Command,
    /// Rotor forces really produced (after the delay, rotor faults, limits and rotor lag;
    /// the mean over the step), N.
    pub rotor_forces: [f64; 6],
    /// `U1f..U4f` acting on the plant (after (6) and the channel faults; mean over the step).
    pub u_applied: [f64; 4],
    /// `tau_1f, tau_2f` acting on the arm (mean over the step).
    pub tau_applied: [f64; 2],
    /// The true disturbances (103) at `t`: `d_1..d_6, d_71, d_72`.
    pub disturbance: [f64; 8],
    /// Whether the vehicle was armed.
    pub armed: bool,
    /// What the estimator handed to the controller at `t` (`None` with
    /// `[sensors] model = "true_state"`).
    pub estimate: Option<Measurement>,
    /// The estimator's status bits at `t` ([`mmuav_core::estimation::EstimatorStatus`]; 0 with
    /// `true_state`).
    pub estimator_status: u32,
}

/// The sensors and the estimator of the real vehicle, and the true acceleration the IMU
/// measures next.
#[derive(Debug, Clone)]
struct EstimationLoop {
    sensors: Sensors,
    estimator: Estimator,
    /// True translational acceleration at the current time (end of the last step), m/s^2.
    accel: [f64; 3],
    /// The state the estimator was aligned on.
    aligned_on: Measurement,
    /// The IMU sample of the last step (what the estimator read).
    imu: Option<ImuSample>,
}

/// Something that happened during a run (for `events.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Time, s.
    pub t: f64,
    /// `actuator_fault`, `rotor_fault`, `parameter_change`, `disturbance`, `divergence`, `armed`.
    pub kind: String,
    /// What it acts on (channel, rotor, parameter).
    pub target: String,
    /// Its size (fault magnitude, new parameter value, disturbance scale).
    pub magnitude: f64,
    /// In words.
    pub description: String,
}

/// A flight computer outside this process that computes each step's command in place of the
/// simulation's host [`Controller`] (processor in the loop: the firmware under QEMU, over a
/// serial link). Without one, [`Simulation::step`] calls `Controller::step` itself.
///
/// The simulation keeps its host controller while an external computer flies, but does not
/// step it: it still holds the configuration and the rotor effectiveness the simulation told
/// ([`Simulation::tell_rotor_fault`], `controller_mut`), handed to every [`FlightComputer::step`]
/// for the external computer to mirror.
pub trait FlightComputer: std::fmt::Debug + Send {
    /// The command of one step, as `Controller::step(dt, m, r)` returns it. An error (link
    /// lost, timed out) stops the run: [`Simulation::diverged`] then gives
    /// `flight computer failed: <error>` and an event of kind `flight_computer_error` is logged.
    fn step(
        &mut self,
        host: &Controller,
        dt: f32,
        m: &Measurement,
        r: &Reference,
    ) -> Result<Command, String>;
    /// The controller is reset (arming again, as `Controller::reset`).
    fn reset(&mut self);
    /// The rotor monitor's last decision (for the `rotor_detected` event), as
    /// `Controller::rotor_monitor().last_detection()`.
    fn last_detection(&self) -> Option<RotorDetection>;
    /// Whether this computer runs the estimator itself (with `[sensors] model = "real"`: then
    /// [`FlightComputer::step_sensors`] is called every step instead of `step`, and the
    /// simulation's own estimator is not stepped).
    fn runs_estimator(&self) -> bool {
        false
    }
    /// One step with real sensors: the estimate from this step's samples and, when `armed`, the
    /// command `Controller::step(dt, estimate, r)` returns (`None` disarmed). Errors as `step`.
    fn step_sensors(
        &mut self,
        _host: &Controller,
        _dt: f32,
        _frame: &SensorFrame,
        _r: &Reference,
        _armed: bool,
    ) -> Result<(Estimate, Option<Command>), String> {
        Err("this flight computer runs no estimator".into())
    }
}

#[derive(Debug, Clone)]
struct Pending {
    t: f64,
    action: Action,
}

#[derive(Debug, Clone)]
enum Action {
    Note(Event),
    Parameter(String, f64, Event),
    /// Rotor, fault, tell the controller, event.
    Rotor(usize, RotorFault, bool, Event),
}

#[derive(Debug, Clone, Copy)]
struct ActiveRotorFault {
    fault: RotorFault,
    stuck_at: f64,
}

/// The closed-loop simulation of one controller on one scenario.
#[derive(Debug)]
pub struct Simulation {
    scenario: Scenario,
    controller: Controller,
    external: Option<Box<dyn FlightComputer>>,
    params: PlantParams,
    switches: ModelSwitches,
    state: PlantState,
    step_index: u64,
    dt: f64,
    axes: [AxisGenerator; 6],
    source: ReferenceSource,
    hold: [[f64; 2]; 6],
    last_ref: ReferenceSample,
    pending: Vec<Pending>,
    events: Vec<Event>,
    rotor_faults: [Option<ActiveRotorFault>; 6],
    last_forces: [f64; 6],
    actuators: ActuatorModel,
    perturbation: LoopPerturbation,
    delay: CommandDelay,
    /// The rotor and arm lag states (real actuators), set to the first step's targets.
    lag: Option<LagState>,
    rng: ChaCha8Rng,
    armed: bool,
    diverged: Option<String>,
    last: StepRecord,
    /// A gain and delay per loop group between the controller and the actuators (margins).
    loop_break: Option<LoopBreak>,
    /// `Some` with `[sensors] model = "real"`.
    estimation: Option<Box<EstimationLoop>>,
}

fn plant_to_core(p: &PlantParams, cfg: &mut ControllerConfig) {
    let c = &mut cfg.physical;
    c.m = p.m as f32;
    c.m1 = p.m1 as f32;
    c.m2 = p.m2 as f32;
    c.ix = p.ix as f32;
    c.iy = p.iy as f32;
    c.iz = p.iz as f32;
    c.i1 = p.i1 as f32;
    c.i2 = p.i2 as f32;
    c.l = p.l as f32;
    c.l1 = p.l1 as f32;
    c.l2 = p.l2 as f32;
    c.g = p.g as f32;
    c.c_v = p.c_v as f32;
    c.f_max = p.rotor_force_max as f32;
    c.friction = p.friction as f32;
}

/// The scenario's sensor noise is what the designer states about the vehicle
/// (`mmuav_core::control::design::VehicleBounds`): the controller's loop design sizes its layers, observer
/// gains, dead zones and gain-law filters from it. The scenario's `controller.params` (`VB_*`)
/// may override it (e.g. all 0 to fly the ideal-vehicle design on a noisy plant).
fn noise_to_core(n: &NoiseSpec, cfg: &mut ControllerConfig) {
    let b = &mut cfg.bounds.noise;
    b.attitude = n.attitude as f32;
    b.attitude_rate = n.attitude_rate as f32;
    b.position = n.position as f32;
    b.velocity = n.velocity as f32;
    b.joint = n.joint as f32;
    b.joint_rate = n.joint_rate as f32;
}

/// The scenario's actuators are what the designer states about them
/// (`mmuav_core::actuator_model`, `VB_TAU_UP`, `VB_TAU_DOWN`, `VB_TAU_ARM`, `VB_DELAY`; the
/// delay budget `VB_DELAY_U` from `delay_uncertainty_s`): the
/// controller's observers and adaptive laws take the modelled applied input, and the loop design
/// sizes the loops from the lags. Ideal actuators state nothing (every bound 0: the paper's
/// controller, bit for bit). The delay is stated in whole control periods, as the plant has it.
fn actuators_to_core(a: &ActuatorModel, dt: f64, cfg: &mut ControllerConfig) {
    if a.ideal {
        return;
    }
    let b = &mut cfg.bounds;
    b.rotor_tau_up_s = a.rotor_tau_up_s as f32;
    b.rotor_tau_down_s = a.rotor_tau_down_s as f32;
    b.arm_tau_s = a.arm_tau_s as f32;
    b.delay_s = (a.delay_periods as f64 * dt) as f32;
    b.delay_uncertainty_s = a.delay_uncertainty_s as f32;
}

/// With real sensors the estimator's rate filters are part of each loop's lag: their group delay
/// (first order at `f_c`: `1/(2 pi f_c)`, 4.0 ms at the gyro's 40 Hz, 8.0 ms at the joints'
/// 20 Hz) is stated to the loop design (`VB_LAG_RATE`, `VB_LAG_QD`). A cut-off of 0 or less
/// (no filter) states nothing.
fn filters_to_core(e: &mmuav_core::estimation::EstimatorConfig, cfg: &mut ControllerConfig) {
    let lag = |hz: f32| {
        if hz > 0.0 && hz.is_finite() {
            1.0 / (2.0 * core::f32::consts::PI * hz)
        } else {
            0.0
        }
    };
    cfg.bounds.rate_lag_s = lag(e.gyro_cutoff_hz);
    cfg.bounds.joint_rate_lag_s = lag(e.joint_rate_cutoff_hz);
}

impl Simulation {
    /// A simulation of `variant` on `scenario`, at the scenario's initial state, armed.
    ///
    /// The controller gets the scenario's nominal plant parameters (what the designer knows;
    /// later parameter changes are not told to it) and the scenario's `controller.params`.
    pub fn new(scenario: &Scenario, variant: Variant) -> Result<Simulation, SimError> {
        scenario
            .validate()
            .map_err(|e| SimError::Scenario(e.to_string()))?;
        let mut cfg = ControllerConfig::default();
        plant_to_core(&scenario.plant, &mut cfg);
        noise_to_core(&scenario.noise, &mut cfg);
        actuators_to_core(
            &scenario.actuators.resolve(scenario.dt()),
            scenario.dt(),
            &mut cfg,
        );
        if scenario.sensors.model == SensorModel::Real {
            filters_to_core(
                &scenario.sensors.estimator_config(scenario.plant.g),
                &mut cfg,
            );
        }
        for (k, v) in &scenario.controller.params {
            cfg.set_param(k, *v)
                .map_err(|e| SimError::Controller(format!("controller.params.{k}: {e}")))?;
        }
        let controller =
            Controller::new(variant, &cfg).map_err(|e| SimError::Controller(format!("{e:?}")))?;
        let k = scenario.reference.joint_unit.to_rad();
        let r = &scenario.reference;
        let axes = [
            AxisGenerator::new(&r.x, 1.0),
            AxisGenerator::new(&r.y, 1.0),
            AxisGenerator::new(&r.z, 1.0),
            AxisGenerator::new(&r.psi, 1.0),
            AxisGenerator::new(&r.q1, k),
            AxisGenerator::new(&r.q2, k),
        ];
        let mut pending = Vec::new();
        for f in &scenario.faults {
            pending.push(Pending {
                t: f.start_s,
                action: Action::Note(Event {
                    t: f.start_s,
                    kind: "actuator_fault".into(),
                    target: f.channel.name().into(),
                    magnitude: f.magnitude,
                    description: format!("{} on {}", f.kind.name(), f.channel.name()),
                }),
            });
        }
        for f in &scenario.rotor_faults {
            let idx = f.rotor as usize - 1;
            pending.push(Pending {
                t: f.start_s,
                action: Action::Rotor(
                    idx,
                    f.fault,
                    f.tell_controller,
                    Event {
                        t: f.start_s,
                        kind: "rotor_fault".into(),
                        target: format!("rotor{}", f.rotor),
                        magnitude: match f.fault {
                            RotorFault::Scale(v) | RotorFault::Bias(v) => v,
                            _ => 0.0,
                        },
                        description: format!("rotor {} {}", f.rotor, f.fault.describe()),
                    },
                ),
            });
        }
        for c in &scenario.parameter_changes {
            let nominal = scenario.plant.get(&c.parameter).unwrap_or(f64::NAN);
            let v = c.value.unwrap_or_else(|| nominal * c.factor.unwrap_or(1.0));
            pending.push(Pending {
                t: c.start_s,
                action: Action::Parameter(
                    c.parameter.clone(),
                    v,
                    Event {
                        t: c.start_s,
                        kind: "parameter_change".into(),
                        target: c.parameter.clone(),
                        magnitude: v,
                        description: format!("{} {} -> {}", c.parameter, nominal, v),
                    },
                ),
            });
        }
        if scenario.disturbance.enabled {
            pending.push(Pending {
                t: scenario.disturbance.start_s,
                action: Action::Note(Event {
                    t: scenario.disturbance.start_s,
                    kind: "disturbance".into(),
                    target: "alpha_1..alpha_7".into(),
                    magnitude: scenario.disturbance.scale,
                    description: "external disturbances (103) start".into(),
                }),
            });
        }
        pending.sort_by(|a, b| a.t.total_cmp(&b.t));
        let switches = ModelSwitches {
            ground: scenario.options.ground,
            ..Default::default()
        };
        let state = scenario.initial_state();
        let actuators = scenario.actuators.resolve(scenario.dt());
        let mut sim = Simulation {
            scenario: scenario.clone(),
            controller,
            external: None,
            params: scenario.plant,
            switches,
            state,
            step_index: 0,
            dt: scenario.dt(),
            axes,
            source: ReferenceSource::Scenario,
            hold: [[0.0; 2]; 6],
            last_ref: ReferenceSample::default(),
            pending,
            events: Vec::new(),
            rotor_faults: [None; 6],
            last_forces: [0.0; 6],
            actuators,
            perturbation: LoopPerturbation::default(),
            delay: CommandDelay::new(actuators.delay_periods),
            lag: None,
            rng: ChaCha8Rng::seed_from_u64(scenario.noise.seed),
            armed: true,
            diverged: None,
            last: StepRecord::default(),
            loop_break: None,
            estimation: None,
        };
        if scenario.sensors.model == SensorModel::Real {
            let spec = &scenario.sensors;
            let hz = scenario.timing.control_hz;
            spec.validate(hz)
                .map_err(|e| SimError::Scenario(format!("sensors: {e}")))?;
            let mut estimator = Estimator::new(&spec.estimator_config(scenario.plant.g))
                .map_err(|e| SimError::Scenario(format!("sensors (estimator): {e}")))?;
            // CHOICE: the estimator starts aligned on the initial state (gyro bias 0, its stated
            // initial uncertainty), as a vehicle aligned on the ground before the run; the
            // scenarios start in the air, at rest, so the IMU's first sample is taken at hover
            // thrust.
            let aligned_on = sim.true_measurement();
            estimator.initialise(&aligned_on);
            let hover = PlantInput {
                u: [0.0, 0.0, 0.0, plant::hover_thrust(&sim.params)],
                tau: [0.0; 2],
            };
            let accel = true_acceleration(
                &sim.params,
                &sim.switches,
                &sim.state,
                &hover,
                &sim.disturbance(0.0),
            );
            sim.estimation = Some(Box::new(EstimationLoop {
                sensors: Sensors::new(spec, hz),
                estimator,
                accel,
                aligned_on,
                imu: None,
            }));
        }
        sim.last.state = state;
        sim.last.armed = true;
        Ok(sim)
    }

    /// Simulated time, s (the start of the next step).
    pub fn time(&self) -> f64 {
        self.step_index as f64 * self.dt
    }

    /// Control period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of steps done.
    pub fn steps(&self) -> u64 {
        self.step_index
    }

    /// True once the scenario's duration has been simulated.
    pub fn finished(&self) -> bool {
        self.step_index >= self.scenario.total_steps()
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The plant state now.
    pub fn plant(&self) -> &PlantState {
        &self.state
    }

    /// The plant parameters now (after any scheduled change).
    pub fn plant_params(&self) -> &PlantParams {
        &self.params
    }

    /// The record of the last step (the initial state before the first).
    pub fn last_record(&self) -> &StepRecord {
        &self.last
    }

    /// The command of the last step.
    pub fn last_command(&self) -> &Command {
        &self.last.command
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The controller, to change parameters or tell it about failed rotors.
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }

    /// The actuator model of this run (ideal or real; the delay in control periods).
    pub fn actuators(&self) -> &ActuatorModel {
        &self.actuators
    }

    /// The whole transport delay of `group` now, control periods (the scenario's plus any
    /// [`Simulation::set_extra_delay`]).
    pub fn delay_periods(&self, group: ActuatorGroup) -> usize {
        self.actuators.delay_periods + self.perturbation.extra_delay(group)
    }

    /// What [`Simulation::set_extra_delay`] and [`Simulation::set_loop_gain`] added.
    pub fn loop_perturbation(&self) -> &LoopPerturbation {
        &self.perturbation
    }

    /// Delay the commands of `group` by `periods` control periods more than the scenario's
    /// delay (a delay margin: the largest extra delay the loop survives). It acts from the next
    /// step on; a longer delay than before first replays the oldest command held (commands
    /// older than the run's start are its first command).
    pub fn set_extra_delay(&mut self, group: ActuatorGroup, periods: usize) {
        self.perturbation.set_extra_delay(group, periods);
        let need = self.actuators.delay_periods
            + self
                .perturbation
                .extra_delay_periods
                .into_iter()
                .max()
                .unwrap_or(0);
        self.delay.grow(need);
    }

    /// Multiply the commands of `group` by `gain` after the delay, before the faults, limits and
    /// lags (a gain margin); 1 is the loop as built. A non-finite or negative gain is refused.
    pub fn set_loop_gain(&mut self, group: ActuatorGroup, gain: f64) -> Result<(), SimError> {
        if !(gain.is_finite() && gain >= 0.0) {
            return Err(SimError::Scenario(format!(
                "loop gain of {group:?}: must be finite and >= 0 (got {gain})"
            )));
        }
        self.perturbation.set_gain(group, gain);
        Ok(())
    }

    /// Let `fc` compute every following step's command instead of the host controller (see
    /// [`FlightComputer`]).
    pub fn set_flight_computer(&mut self, fc: Box<dyn FlightComputer>) {
        self.external = Some(fc);
    }

    /// The external flight computer, if one is set.
    pub fn flight_computer(&self) -> Option<&dyn FlightComputer> {
        self.external.as_deref()
    }

    /// Removes the external flight computer (the host controller flies again) and returns it.
    pub fn take_flight_computer(&mut self) -> Option<Box<dyn FlightComputer>> {
        self.external.take()
    }

    /// Why the run was stopped, if it diverged (or its external [`FlightComputer`] failed).
    pub fn diverged(&self) -> Option<&str> {
        self.diverged.as_deref()
    }

    /// Every event so far.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Arm or disarm. Disarmed: rotors and joints produce nothing and the controller is not
    /// stepped; arming again resets the controller (no adaptation wound up on the ground).
    pub fn set_armed(&mut self, armed: bool) {
        if armed && !self.armed {
            self.controller.reset();
            if let Some(fc) = self.external.as_mut() {
                fc.reset();
            }
        }
        if armed != self.armed {
            self.events.push(Event {
                t: self.time(),
                kind: "armed".into(),
                target: String::new(),
                magnitude: if armed { 1.0 } else { 0.0 },
                description: if armed { "armed" } else { "disarmed" }.into(),
            });
        }
        self.armed = armed;
    }

    /// Put a [`LoopBreak`] (a gain and an extra delay per loop group, for margins) between the
    /// controller and the actuators from the next step on; `None` or an identity break removes
    /// it (the run is then bit for bit the run without it). It breaks the host controller's
    /// loops; with an external flight computer it is not applied.
    pub fn set_loop_break(&mut self, b: Option<LoopBreak>) {
        self.loop_break = b.filter(|b| !b.is_identity());
    }

    /// Whether armed.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// Switch the ground plane at `z = 0` on or off.
    pub fn set_ground(&mut self, on: bool) {
        self.switches.ground = on;
    }

    /// Whether the estimator is in the loop (`[sensors] model = "real"`).
    pub fn has_estimator(&self) -> bool {
        self.estimation.is_some()
    }

    /// The IMU sample of the last step (body frame of model (1): z along the thrust; gyro
    /// rad/s, accelerometer specific force m/s^2, `+g` on z at rest), `None` before the first
    /// step and with `[sensors] model = "true_state"`.
    pub fn last_imu(&self) -> Option<ImuSample> {
        self.estimation.as_ref().and_then(|e| e.imu)
    }

    /// Aligns the estimator again on the current true state (after [`Simulation::set_plant_state`]
    /// moved the vehicle before the first step, e.g. onto the ground), as [`Simulation::new`]
    /// aligned it on the initial state; the accelerometer's next sample is taken with the hover
    /// thrust when armed and no thrust when disarmed. Nothing with `true_state`.
    pub fn align_estimator(&mut self) {
        let m = self.true_measurement();
        let input = PlantInput {
            u: [
                0.0,
                0.0,
                0.0,
                if self.armed {
                    plant::hover_thrust(&self.params)
                } else {
                    0.0
                },
            ],
            tau: [0.0; 2],
        };
        let accel = true_acceleration(
            &self.params,
            &self.switches,
            &self.state,
            &input,
            &self.disturbance(self.time()),
        );
        if let Some(e) = self.estimation.as_mut() {
            e.estimator.initialise(&m);
            e.aligned_on = m;
            e.accel = accel;
        }
    }

    /// Set the plant state (e.g. to start on the ground).
    pub fn set_plant_state(&mut self, s: PlantState) {
        self.state = s;
        self.last.state = s;
    }

    /// Choose where the reference comes from. A [`ReferenceSource::Hold`] target is approached
    /// from the current reference by a critically damped filter ([`HOLD_FILTER_WN`]).
    pub fn set_reference(&mut self, source: ReferenceSource) {
        if let ReferenceSource::Hold(_) = source {
            let start = if self.step_index == 0 {
                let s = &self.state;
                [
                    s.position[0],
                    s.position[1],
                    s.position[2],
                    s.attitude[2],
                    s.joint[0],
                    s.joint[1],
                ]
                .map(|v| [v, 0.0])
            } else if matches!(self.source, ReferenceSource::Hold(_)) {
                self.hold
            } else {
                self.last_ref.axes().map(|a| [a.v, a.d])
            };
            self.hold = start;
        }
        self.source = source;
    }

    /// Inject a rotor fault now (`rotor` 0..6, F1..F6 of (6)).
    pub fn inject_rotor_fault(&mut self, rotor: usize, f: RotorFault) -> Result<(), SimError> {
        if rotor >= 6 {
            return Err(SimError::RotorIndex(rotor));
        }
        f.validate().map_err(SimError::Fault)?;
        self.apply_rotor_fault(rotor, f);
        self.events.push(Event {
            t: self.time(),
            kind: "rotor_fault".into(),
            target: format!("rotor{}", rotor + 1),
            magnitude: match f {
                RotorFault::Scale(v) | RotorFault::Bias(v) => v,
                _ => 0.0,
            },
            description: format!("rotor {} {} (injected)", rotor + 1, f.describe()),
        });
        Ok(())
    }

    /// Clear the fault of a rotor.
    pub fn clear_rotor_fault(&mut self, rotor: usize) -> Result<(), SimError> {
        if rotor >= 6 {
            return Err(SimError::RotorIndex(rotor));
        }
        self.rotor_faults[rotor] = None;
        Ok(())
    }

    /// Tells the controller the effectiveness of `rotor` under `fault` (as ESC telemetry
    /// would): 0 for `off`, `k` for `scale`; nothing for a stuck or biased rotor.
    pub fn tell_rotor_fault(&mut self, rotor: usize, fault: RotorFault) {
        let k = match fault {
            RotorFault::Off => 0.0,
            RotorFault::Scale(k) => k as f32,
            RotorFault::Stuck | RotorFault::Bias(_) => return,
        };
        if rotor < 6 {
            let mut e = self.controller.allocator().effectiveness();
            e[rotor] = k;
            self.controller.set_rotor_effectiveness(e);
            self.events.push(Event {
                t: self.time(),
                kind: "rotor_told".into(),
                target: format!("rotor{}", rotor + 1),
                magnitude: k as f64,
                description: format!("controller told rotor {} effectiveness {k}", rotor + 1),
            });
        }
    }

    /// Events for what the controller declared this step: a rotor fault detected by its
    /// monitor (`rotor_detected`), the hover becoming infeasible or feasible again.
    fn note_status_changes(&mut self, t: f64, cmd: &Command) {
        let prev = self.last.command.status;
        let now = cmd.status;
        let rising = |f: Status| now.contains(f) && !prev.contains(f);
        if rising(Status::ROTOR_FAULT_DETECTED) {
            let detection = match &self.external {
                Some(fc) => fc.last_detection(),
                None => self.controller.rotor_monitor().last_detection(),
            };
            if let Some(d) = detection {
                self.events.push(Event {
                    t,
                    kind: "rotor_detected".into(),
                    target: format!("rotor{}", d.rotor + 1),
                    magnitude: d.effectiveness as f64,
                    description: format!(
                        "controller detected rotor {} {} (effectiveness {:.2})",
                        d.rotor + 1,
                        if d.failed() { "failed" } else { "degraded" },
                        d.effectiveness
                    ),
                });
            }
        }
        if rising(Status::HOVER_INFEASIBLE) {
            self.events.push(Event {
                t,
                kind: "hover_infeasible".into(),
                target: String::new(),
                magnitude: cmd.u[3] as f64,
                description: "controller: hover infeasible, descending at full thrust".into(),
            });
        }
        if prev.contains(Status::HOVER_INFEASIBLE) && !now.contains(Status::HOVER_INFEASIBLE) {
            self.events.push(Event {
                t,
                kind: "hover_feasible".into(),
                target: String::new(),
                magnitude: cmd.u[3] as f64,
                description: "controller: hover feasible again".into(),
            });
        }
    }

    fn apply_rotor_fault(&mut self, rotor: usize, fault: RotorFault) {
        self.rotor_faults[rotor] = Some(ActiveRotorFault {
            fault,
            stuck_at: self.last_forces[rotor],
        });
    }

    /// The state in f32 plus the scenario's seeded `[noise]`. With `[sensors] model =
    /// "true_state"` this is exactly the measurement the next [`Simulation::step`] hands to the
    /// controller (the noise generator is not advanced here); with real sensors the controller
    /// reads the estimator's output instead ([`StepRecord::estimate`]).
    pub fn measurement(&self) -> Measurement {
        let mut rng = self.rng.clone();
        self.measure(Some(&mut rng))
    }

    /// The state in f32 without noise.
    pub fn true_measurement(&self) -> Measurement {
        self.measure(None)
    }

    fn measure(&self, rng: Option<&mut ChaCha8Rng>) -> Measurement {
        let s = &self.state;
        let n = &self.scenario.noise;
        let mut m = Measurement {
            attitude: s.attitude.map(|v| v as f32),
            attitude_rate: s.attitude_rate.map(|v| v as f32),
            position: s.position.map(|v| v as f32),
            velocity: s.velocity.map(|v| v as f32),
            joint: s.joint.map(|v| v as f32),
            joint_rate: s.joint_rate.map(|v| v as f32),
        };
        if let Some(rng) = rng {
            let mut add = |xs: &mut [f32], std: f64| {
                if std > 0.0 {
                    for x in xs {
                        *x += (std * gaussian(rng)) as f32;
                    }
                }
            };
            add(&mut m.attitude, n.attitude);
            add(&mut m.attitude_rate, n.attitude_rate);
            add(&mut m.position, n.position);
            add(&mut m.velocity, n.velocity);
            add(&mut m.joint, n.joint);
            add(&mut m.joint_rate, n.joint_rate);
        }
        m
    }

    fn reference_at(&mut self, t: f64) -> ReferenceSample {
        // The scenario's generators always advance, so switching back stays on the trajectory.
        let traj =
            ReferenceSample::from_axes([0, 1, 2, 3, 4, 5].map(|i| self.axes[i].sample(t, self.dt)));
        match self.source {
            ReferenceSource::Scenario => traj,
            ReferenceSource::Hold(h) => {
                let target = [
                    h.position[0],
                    h.position[1],
                    h.position[2],
                    h.yaw,
                    h.joint[0],
                    h.joint[1],
                ];
                let wn = HOLD_FILTER_WN;
                let mut out = [AxisValue::default(); 6];
                for i in 0..6 {
                    let [r, rd] = self.hold[i];
                    let rdd = wn * wn * (target[i] - r) - 2.0 * wn * rd;
                    out[i] = AxisValue {
                        v: r,
                        d: rd,
                        dd: rdd,
                    };
                    let rd2 = rd + self.dt * rdd;
                    self.hold[i] = [r + self.dt * rd2, rd2];
                }
                ReferenceSample::from_axes(out)
            }
        }
    }

    fn disturbance(&self, t: f64) -> [f64; 8] {
        let d = &self.scenario.disturbance;
        if d.enabled && t >= d.start_s {
            disturbance_103(t, d.scale)
        } else {
            [0.0; 8]
        }
    }

    fn fire_events(&mut self, t: f64) {
        // Events due within half a step of t fire now (times need not fall on the grid).
        let due = t + 0.5 * self.dt;
        while let Some(p) = self.pending.first() {
            if p.t > due {
                break;
            }
            let p = self.pending.remove(0);
            match p.action {
                Action::Note(e) => self.events.push(e),
                Action::Parameter(name, v, e) => {
                    self.params.set(&name, v);
                    self.events.push(e);
                }
                Action::Rotor(i, f, tell, e) => {
                    self.apply_rotor_fault(i, f);
                    self.events.push(e);
                    if tell {
                        self.tell_rotor_fault(i, f);
                    }
                }
            }
        }
    }

    /// The actuators' targets this step: the delayed command (times any loop gain) through the
    /// rotor faults and limits, and through the channel faults on `tau1, tau2`. Zero disarmed.
    fn actuator_targets(&self, t: f64) -> ([f64; 6], [f64; 2]) {
        if !self.armed {
            return ([0.0; 6], [0.0; 2]);
        }
        let p = &self.params;
        let kr = self.perturbation.gain(ActuatorGroup::Rotors);
        let ka = self.perturbation.gain(ActuatorGroup::Arm);
        let cr = self
            .delay
            .get(self.delay_periods(ActuatorGroup::Rotors))
            .forces;
        let ca = self.delay.get(self.delay_periods(ActuatorGroup::Arm)).tau;
        let mut f = [0.0; 6];
        for (i, fi) in f.iter_mut().enumerate() {
            let c = kr * cr[i];
            let v = match self.rotor_faults[i] {
                Some(a) => a.fault.apply(c, a.stuck_at),
                None => c,
            };
            *fi = if v.is_finite() {
                v.clamp(p.rotor_force_min, p.rotor_force_max)
            } else {
                p.rotor_force_min
            };
        }
        let (k, b) = self.channel_faults(t);
        let tau = [0, 1].map(|j| {
            let c = ka * ca[j];
            k[4 + j] * if c.is_finite() { c } else { 0.0 } + b[4 + j]
        });
        (f, tau)
    }

    fn channel_faults(&self, t: f64) -> ([f64; 6], [f64; 6]) {
        let mut k = [1.0; 6];
        let mut b = [0.0; 6];
        for f in &self.scenario.faults {
            let (ki, bi) = f.gain_and_bias(t + 0.5 * self.dt);
            let i = f.channel.index();
            k[i] *= ki;
            b[i] += bi;
        }
        (k, b)
    }

    /// Stops the run after the external flight computer failed at `t` (an event and
    /// [`Simulation::diverged`]); the last record.
    fn flight_computer_failed(&mut self, t: f64, e: String) -> &StepRecord {
        let why = format!("flight computer failed: {e}");
        log::error!("run stopped at t = {t:.3} s: {why}");
        self.events.push(Event {
            t,
            kind: "flight_computer_error".into(),
            target: String::new(),
            magnitude: 0.0,
            description: why.clone(),
        });
        self.diverged = Some(why);
        &self.last
    }

    /// With `[sensors] model = "real"`: the estimator the simulation built, aligned on the
    /// initial state and not yet stepped until the first [`Simulation::step`] (an external
    /// flight computer that runs its own starts from its configuration), and the state it was
    /// aligned on.
    pub fn estimator_setup(&self) -> Option<(&Estimator, Measurement)> {
        self.estimation
            .as_ref()
            .map(|e| (&e.estimator, e.aligned_on))
    }

    /// One control period. After divergence it does nothing and returns the last record.
    pub fn step(&mut self) -> &StepRecord {
        if self.diverged.is_some() {
            return &self.last;
        }
        let t = self.time();
        self.fire_events(t);
        let reference = self.reference_at(t);
        // With real sensors and a flight computer that runs the estimator, the samples go to it
        // and its estimate (and, armed, its command) come back.
        let mut fc_command: Option<Command> = None;
        let (meas, estimate, estimator_status) = match self.estimation.as_mut() {
            None => {
                let mut rng = self.rng.clone();
                let meas = self.measure(Some(&mut rng));
                self.rng = rng;
                (meas, None, 0)
            }
            Some(e) => {
                let frame = e.sensors.sample(t, &self.state, &e.accel, self.params.g);
                e.imu = frame.imu;
                let out = match self.external.as_mut() {
                    Some(fc) if fc.runs_estimator() => {
                        let r = reference.to_core();
                        match fc.step_sensors(
                            &self.controller,
                            self.dt as f32,
                            &frame,
                            &r,
                            self.armed,
                        ) {
                            Ok((est, cmd)) => {
                                fc_command = cmd;
                                est
                            }
                            Err(e) => return self.flight_computer_failed(t, e),
                        }
                    }
                    _ => e.estimator.step(self.dt as f32, &frame),
                };
                (out.measurement, Some(out.measurement), out.status.0)
            }
        };

        let command = if self.armed {
            let r = reference.to_core();
            let cmd = match self.external.as_mut() {
                Some(_) if fc_command.is_some() => fc_command.unwrap_or_default(),
                None => match &mut self.loop_break {
                    None => self.controller.step(self.dt as f32, &meas, &r),
                    Some(b) => b.step(&mut self.controller, self.dt as f32, &meas, &r),
                },
                Some(fc) => match fc.step(&self.controller, self.dt as f32, &meas, &r) {
                    Ok(c) => c,
                    Err(e) => return self.flight_computer_failed(t, e),
                },
            };
            self.note_status_changes(t, &cmd);
            cmd
        } else {
            let mut cmd = self.last.command;
            cmd.u = [0.0; 4];
            cmd.u_virtual = [0.0; 2];
            cmd.tau = [0.0; 2];
            cmd.rotor_forces = [0.0; 6];
            cmd
        };
        // Disarmed, the command is zero at once (the ESCs and the joint drives are off); the
        // delay keeps running so that arming does not replay an old command.
        self.delay.push(WholeCommand {
            forces: command.rotor_forces.map(|v| v as f64),
            tau: command.tau.map(|v| v as f64),
        });
        let (target_f, target_tau) = self.actuator_targets(t);
        let (k, b) = self.channel_faults(t);
        let n = self.scenario.timing.substeps;
        let h = self.dt / n as f64;
        let disturbance = self.disturbance(t);
        let mut s = self.state;
        let (forces, u, tau, end_input) = if self.actuators.ideal {
            let (forces, u, tau) = if self.armed {
                let u_rot = plant::rotor_forward(&self.params, &target_f);
                let u = [0, 1, 2, 3].map(|i| k[i] * u_rot[i] + b[i]);
                (target_f, u, target_tau)
            } else {
                ([0.0; 6], [0.0; 4], [0.0; 2])
            };
            let input = PlantInput { u, tau };
            let dist = |tt: f64| self.disturbance(tt);
            for i in 0..n {
                s = plant::rk4_step(
                    &self.params,
                    &self.switches,
                    &s,
                    &input,
                    t + i as f64 * h,
                    h,
                    &dist,
                );
            }
            self.last_forces = forces;
            (forces, u, tau, input)
        } else {
            let mut lag = self.lag.unwrap_or(LagState {
                forces: target_f,
                tau: target_tau,
            });
            let (mut fs, mut us, mut ts) = ([0.0; 6], [0.0; 4], [0.0; 2]);
            let dist = |tt: f64| self.disturbance(tt);
            for i in 0..n {
                let mean = lag.step(&self.actuators, &target_f, &target_tau, h);
                let u_rot = plant::rotor_forward(&self.params, &mean.forces);
                let u = if self.armed {
                    [0, 1, 2, 3].map(|i| k[i] * u_rot[i] + b[i])
                } else {
                    u_rot
                };
                let input = PlantInput { u, tau: mean.tau };
                s = plant::rk4_step(
                    &self.params,
                    &self.switches,
                    &s,
                    &input,
                    t + i as f64 * h,
                    h,
                    &dist,
                );
                for (a, v) in fs.iter_mut().zip(mean.forces) {
                    *a += v / n as f64;
                }
                for (a, v) in us.iter_mut().zip(u) {
                    *a += v / n as f64;
                }
                for (a, v) in ts.iter_mut().zip(mean.tau) {
                    *a += v / n as f64;
                }
            }
            self.lag = Some(lag);
            // a rotor that sticks now sticks at the thrust it produces now
            self.last_forces = lag.forces;
            let u_rot = plant::rotor_forward(&self.params, &lag.forces);
            let u_end = if self.armed {
                [0, 1, 2, 3].map(|i| k[i] * u_rot[i] + b[i])
            } else {
                u_rot
            };
            let end = PlantInput {
                u: u_end,
                tau: lag.tau,
            };
            (fs, us, ts, end)
        };
        if self.estimation.is_some() {
            // the input acting at the end of the step (not its mean over the step)
            let d_end = self.disturbance(t + self.dt);
            let a = true_acceleration(&self.params, &self.switches, &s, &end_input, &d_end);
            if let Some(e) = self.estimation.as_mut() {
                e.accel = a;
            }
        }

        let record = StepRecord {
            step: self.step_index,
            t,
            state: self.state,
            reference,
            command,
            rotor_forces: forces,
            u_applied: u,
            tau_applied: tau,
            disturbance,
            armed: self.armed,
            estimate,
            estimator_status,
        };
        self.state = s;
        self.step_index += 1;
        self.last_ref = reference;
        self.last = record;
        if let Some(why) = self.check_envelope(&reference) {
            let t_end = self.time();
            log::warn!("run diverged at t = {t_end:.3} s: {why}");
            self.events.push(Event {
                t: t_end,
                kind: "divergence".into(),
                target: String::new(),
                magnitude: 0.0,
                description: why.clone(),
            });
            self.diverged = Some(why);
        }
        &self.last
    }

    fn check_envelope(&self, r: &ReferenceSample) -> Option<String> {
        let s = &self.state;
        let e = &self.scenario.envelope;
        if !s.is_finite() {
            return Some("plant state became non-finite".into());
        }
        let c = &self.last.command;
        if !(c.u.iter().chain(&c.tau).chain(&c.rotor_forces)).all(|v| v.is_finite()) {
            return Some("controller output non-finite".into());
        }
        let ep = (0..3)
            .map(|i| (s.position[i] - r.position[i].v).powi(2))
            .sum::<f64>()
            .sqrt();
        if ep > e.max_position_error_m {
            return Some(format!(
                "position error {ep:.3} m > {} m",
                e.max_position_error_m
            ));
        }
        let tilt = s.attitude[0].abs().max(s.attitude[1].abs());
        if tilt > e.max_tilt_rad {
            return Some(format!("tilt {tilt:.3} rad > {} rad", e.max_tilt_rad));
        }
        let speed = s.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
        if speed > e.max_speed_m_s {
            return Some(format!("speed {speed:.3} m/s > {} m/s", e.max_speed_m_s));
        }
        let rate = s
            .attitude_rate
            .iter()
            .chain(&s.joint_rate)
            .fold(0.0f64, |a, v| a.max(v.abs()));
        if rate > e.max_rate_rad_s {
            return Some(format!("rate {rate:.3} rad/s > {} rad/s", e.max_rate_rad_s));
        }
        None
    }
}

/// A standard normal sample (`rand_distr`'s ziggurat `StandardNormal`).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(rand_distr::StandardNormal)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario2() -> Scenario {
        Scenario::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/scenario2.toml"
        ))
        .unwrap()
    }

    #[test]
    fn applied_u_is_what_the_rotors_produce_with_channel_faults() {
        let sc = scenario2();
        let mut sim = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
        sim.inject_rotor_fault(2, RotorFault::Scale(0.5)).unwrap();
        sim.inject_rotor_fault(4, RotorFault::Off).unwrap();
        let p = sc.plant;
        let mut seen_u4_fault = false;
        for _ in 0..25_000 {
            let r = *sim.step();
            if sim.diverged().is_some() {
                break;
            }
            let cmd = r.command.rotor_forces.map(|v| v as f64);
            assert_eq!(r.rotor_forces[4], 0.0);
            let want2 = (0.5 * cmd[2]).clamp(p.rotor_force_min, p.rotor_force_max);
            assert!((r.rotor_forces[2] - want2).abs() < 1e-12);
            for f in r.rotor_forces {
                assert!((p.rotor_force_min..=p.rotor_force_max).contains(&f));
            }
            let u = plant::rotor_forward(sim.plant_params(), &r.rotor_forces);
            // Scenario 2: k = 0.75 on U1 from 5 s, 0.8 on U4 from 20 s.
            let k1 = if r.t + 0.5e-3 >= 5.0 { 0.75 } else { 1.0 };
            let k4 = if r.t + 0.5e-3 >= 20.0 { 0.8 } else { 1.0 };
            assert!((r.u_applied[0] - k1 * u[0]).abs() < 1e-9);
            assert!((r.u_applied[3] - k4 * u[3]).abs() < 1e-9);
            seen_u4_fault |= k4 < 1.0;
        }
        let kinds: Vec<&str> = sim.events().iter().map(|e| e.kind.as_str()).collect();
        assert!(kinds.contains(&"rotor_fault"));
        if sim.time() > 5.1 {
            assert!(kinds.contains(&"actuator_fault"));
        }
        let _ = seen_u4_fault;
    }

    #[test]
    fn scheduled_rotor_fault_starts_at_its_time() {
        let mut sc = scenario2();
        sc.faults.clear();
        sc.parameter_changes.clear();
        sc.disturbance.enabled = false;
        sc.rotor_faults.push(crate::scenario::RotorFaultSpec {
            rotor: 2,
            start_s: 1.0,
            fault: RotorFault::Off,
            tell_controller: false,
        });
        let mut sim = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
        while sim.time() < 1.5 {
            let r = *sim.step();
            assert!(sim.diverged().is_none());
            if r.t < 1.0 - 0.5e-3 {
                assert!(r.rotor_forces[1] > 0.0, "t = {}", r.t);
            } else {
                assert_eq!(r.rotor_forces[1], 0.0, "t = {}", r.t);
            }
        }
        let e = sim
            .events()
            .iter()
            .find(|e| e.kind == "rotor_fault")
            .unwrap();
        assert_eq!((e.t, e.target.as_str()), (1.0, "rotor2"));
    }

    #[test]
    fn mass_change_happens_at_its_time() {
        let sc = scenario2();
        let mut sim = Simulation::new(&sc, Variant::Csmc).unwrap();
        while sim.time() < 4.999 && sim.diverged().is_none() {
            sim.step();
        }
        assert_eq!(sim.plant_params().m, 3.2);
        sim.step();
        sim.step();
        if sim.diverged().is_none() {
            assert!((sim.plant_params().m - 3.2 * 1.9).abs() < 1e-12);
            assert!((sim.plant_params().m2 - 0.22 * 1.7).abs() < 1e-12);
        }
    }

    #[test]
    fn a_vehicle_with_its_rotors_off_is_reported_diverged_not_a_panic() {
        let sc = scenario2();
        let mut sim = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
        for i in 0..6 {
            sim.inject_rotor_fault(i, RotorFault::Off).unwrap();
        }
        let mut n = 0;
        while !sim.finished() && sim.diverged().is_none() {
            sim.step();
            n += 1;
        }
        // Free fall (and no pitch authority against the arm's reaction): it must leave the
        // envelope within a few seconds (20 m of free fall takes 2 s).
        assert!(
            sim.diverged().is_some(),
            "free fall must leave the envelope"
        );
        assert!(n < 5_000, "{n}");
        let before = *sim.last_record();
        sim.step();
        assert_eq!(
            *sim.last_record(),
            before,
            "a diverged run does not advance"
        );
        assert_eq!(sim.events().last().unwrap().kind, "divergence");
        assert!(sim.inject_rotor_fault(6, RotorFault::Off).is_err());
    }

    #[test]
    fn disarmed_on_the_ground_nothing_moves() {
        let mut sc = scenario2();
        sc.options.ground = true;
        sc.initial.position = [0.0; 3];
        let mut sim = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
        sim.set_armed(false);
        sim.set_reference(ReferenceSource::Hold(HoldTarget::default()));
        for _ in 0..2000 {
            let r = sim.step();
            assert_eq!(r.rotor_forces, [0.0; 6]);
            assert_eq!(r.tau_applied, [0.0; 2]);
        }
        assert_eq!(sim.plant().position, [0.0; 3]);
        assert!(sim.diverged().is_none());
    }

    #[test]
    fn noise_is_seeded() {
        let mut sc = scenario2();
        sc.noise.position = 0.01;
        sc.noise.attitude = 0.001;
        let run = |sc: &Scenario| {
            let mut sim = Simulation::new(sc, Variant::Csmc).unwrap();
            for _ in 0..500 {
                sim.step();
            }
            *sim.plant()
        };
        let a = run(&sc);
        assert_eq!(a, run(&sc));
        let sim = Simulation::new(&sc, Variant::Csmc).unwrap();
        let (m, t) = (sim.measurement(), sim.true_measurement());
        assert_eq!(
            m,
            sim.measurement(),
            "measurement() does not advance the noise"
        );
        assert_ne!(m.position, t.position);
        sc.noise.seed += 1;
        assert_ne!(a, run(&sc));
    }

    /// Scenario 2 without faults, disturbance or mass change, on the real actuators given.
    fn quiet(actuators: crate::actuators::ActuatorSpec) -> Scenario {
        let mut sc = scenario2();
        sc.faults.clear();
        sc.parameter_changes.clear();
        sc.disturbance.enabled = false;
        sc.actuators = actuators;
        sc
    }

    #[test]
    fn delay_is_exactly_n_control_periods() {
        use crate::actuators::ActuatorSpec;
        for n in [0usize, 1, 3, 7] {
            let sc = quiet(ActuatorSpec {
                rotor_tau_up_s: Some(0.0),
                rotor_tau_down_s: Some(0.0),
                arm_tau_s: Some(0.0),
                delay_s: Some(n as f64 * 1e-3),
                ..Default::default()
            });
            let mut sim = Simulation::new(&sc, Variant::Csmc).unwrap();
            assert_eq!(sim.actuators().delay_periods, n);
            let mut cmds = Vec::new();
            for k in 0..200usize {
                let r = *sim.step();
                cmds.push(r.command);
                // without lags the produced forces are the command of step k - n, clamped
                let c = &cmds[k.saturating_sub(n)];
                for i in 0..6 {
                    let want = (c.rotor_forces[i] as f64).clamp(0.0, 20.0);
                    assert_eq!(r.rotor_forces[i], want, "n = {n}, step {k}, rotor {i}");
                }
                assert_eq!(r.tau_applied, c.tau.map(|v| v as f64), "n = {n}, step {k}");
            }
            // the controller's command does vary step to step, so the check above could fail
            assert_ne!(cmds[0].tau, cmds[150].tau);
        }
    }

    #[test]
    fn extra_delay_and_loop_gain_act_per_group() {
        use crate::actuators::{ActuatorGroup, ActuatorSpec};
        let sc = quiet(ActuatorSpec {
            rotor_tau_up_s: Some(0.0),
            rotor_tau_down_s: Some(0.0),
            arm_tau_s: Some(0.0),
            ..Default::default()
        });
        let mut sim = Simulation::new(&sc, Variant::Csmc).unwrap();
        sim.set_extra_delay(ActuatorGroup::Arm, 4);
        sim.set_loop_gain(ActuatorGroup::Rotors, 0.5).unwrap();
        assert!(sim.set_loop_gain(ActuatorGroup::Arm, f64::NAN).is_err());
        assert_eq!(sim.delay_periods(ActuatorGroup::Rotors), 1);
        assert_eq!(sim.delay_periods(ActuatorGroup::Arm), 5);
        let mut cmds = Vec::new();
        for k in 0..100usize {
            let r = *sim.step();
            cmds.push(r.command);
            let cr = &cmds[k.saturating_sub(1)];
            let ca = &cmds[k.saturating_sub(5)];
            for i in 0..6 {
                assert_eq!(
                    r.rotor_forces[i],
                    (0.5f64 * cr.rotor_forces[i] as f64).clamp(0.0, 20.0)
                );
            }
            assert_eq!(r.tau_applied, ca.tau.map(|v| v as f64), "step {k}");
        }
    }

    /// In the closed loop (Scenario 2's trajectory), each rotor's thrust follows its target by
    /// the exact first-order step with `tau_up` while below it and `tau_down` while above.
    #[test]
    fn rotor_lag_has_its_up_and_down_time_constants_in_the_loop() {
        use crate::actuators::ActuatorSpec;
        let (up, down) = (0.0125, 0.025);
        let sc = quiet(ActuatorSpec {
            rotor_tau_up_s: Some(up),
            rotor_tau_down_s: Some(down),
            delay_s: Some(0.0),
            ..Default::default()
        });
        let mut sim = Simulation::new(&sc, Variant::Csmc).unwrap();
        sim.step();
        let mut last = sim.lag.unwrap().forces;
        let (mut ups, mut downs) = (0, 0);
        for k in 0..3000 {
            if k == 1000 {
                // a rotor switched off spins down with tau_down toward 0
                sim.inject_rotor_fault(2, RotorFault::Off).unwrap();
            }
            let r = *sim.step();
            assert!(sim.diverged().is_none());
            let now = sim.lag.unwrap().forces;
            for i in 0..6 {
                let target = if k >= 1000 && i == 2 {
                    0.0
                } else {
                    (r.command.rotor_forces[i] as f64).clamp(0.0, 20.0)
                };
                let tau = if target > last[i] { up } else { down };
                if target > last[i] + 1e-3 {
                    ups += 1;
                } else if target < last[i] - 1e-3 {
                    downs += 1;
                }
                let want = target + (last[i] - target) * (-1e-3 / tau).exp();
                assert!(
                    (now[i] - want).abs() < 1e-9,
                    "step {k} rotor {i}: {} vs {want}",
                    now[i]
                );
            }
            last = now;
        }
        assert!(
            ups > 1000 && downs > 1000,
            "both directions seen: {ups} {downs}"
        );
        assert!(last[2] < 1e-9, "the rotor switched off has spun down");
    }

    #[test]
    fn arm_lag_has_its_time_constant() {
        use crate::actuators::ActuatorSpec;
        let tau = 0.02;
        let sc = quiet(ActuatorSpec {
            arm_tau_s: Some(tau),
            delay_s: Some(0.0),
            ..Default::default()
        });
        let mut sim = Simulation::new(&sc, Variant::Csmc).unwrap();
        sim.step();
        let mut lag = sim.lag.unwrap().tau;
        // the produced torque obeys T(t+dt) = c + (T(t) - c) e^(-dt/tau) for the held command c
        for _ in 0..200 {
            let r = *sim.step();
            let c = r.command.tau.map(|v| v as f64);
            let now = sim.lag.unwrap().tau;
            for j in 0..2 {
                let want = c[j] + (lag[j] - c[j]) * (-1e-3 / tau).exp();
                assert!((now[j] - want).abs() < 1e-12, "{} vs {want}", now[j]);
            }
            lag = now;
        }
    }

    #[test]
    fn ideal_actuators_are_instant() {
        let sc = scenario2();
        assert!(
            sc.actuators.ideal,
            "scenario2.toml keeps the paper's actuators"
        );
        let mut sim = Simulation::new(&sc, Variant::Csmc).unwrap();
        assert_eq!(sim.actuators().delay_periods, 0);
        for _ in 0..100 {
            let r = *sim.step();
            let want = r.command.rotor_forces.map(|v| (v as f64).clamp(0.0, 20.0));
            assert_eq!(r.rotor_forces, want);
            assert_eq!(r.tau_applied, r.command.tau.map(|v| v as f64));
        }
        assert!(sim.lag.is_none());
    }

    /// The ideal vehicle is the loop of before the actuator model, bit for bit: each step's
    /// plant update is `substeps` RK4 steps with the step's clamped, faulted command held.
    #[test]
    fn ideal_vehicle_integrates_the_held_command_bit_for_bit() {
        let sc = scenario2();
        let mut sim = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
        for _ in 0..6000 {
            let before = *sim.plant();
            let r = *sim.step();
            let (k, b) = sim.channel_faults(r.t);
            let f = r.command.rotor_forces.map(|v| (v as f64).clamp(0.0, 20.0));
            let ur = plant::rotor_forward(sim.plant_params(), &f);
            let input = PlantInput {
                u: [0, 1, 2, 3].map(|i| k[i] * ur[i] + b[i]),
                tau: [0, 1].map(|j| k[4 + j] * r.command.tau[j] as f64 + b[4 + j]),
            };
            assert_eq!(
                (r.rotor_forces, r.u_applied, r.tau_applied),
                (f, input.u, input.tau)
            );
            let mut s = before;
            for i in 0..2 {
                s = plant::rk4_step(
                    sim.plant_params(),
                    &sim.switches,
                    &s,
                    &input,
                    r.t + i as f64 * 0.5e-3,
                    0.5e-3,
                    &|tt| sim.disturbance(tt),
                );
            }
            assert_eq!(s, *sim.plant(), "t = {}", r.t);
        }
    }

    #[test]
    fn a_file_without_actuators_gets_the_real_ones() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/scenario2.toml"
        ))
        .unwrap();
        let start = text.find("[actuators]").unwrap();
        let end = start + text[start..].find("[envelope]").unwrap();
        let stripped = format!("{}{}", &text[..start], &text[end..]);
        let sc = Scenario::from_toml_str(&stripped).unwrap();
        assert!(!sc.actuators.ideal);
        let m = Simulation::new(&sc, Variant::Csmc).unwrap().actuators;
        assert_eq!(
            (m.rotor_tau_up_s, m.rotor_tau_down_s, m.delay_periods),
            (0.0125, 0.025, 1)
        );
        let bad = stripped.replace("[envelope]", "[actuators]\ndelay_s = -0.001\n\n[envelope]");
        let e = Scenario::from_toml_str(&bad).unwrap_err().to_string();
        assert!(e.contains("actuators.delay_s"), "{e}");
    }

    #[test]
    fn real_sensors_put_the_estimate_in_the_loop_and_true_state_does_not() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/scenario2.toml"
        ))
        .unwrap();
        let start = text.find("\n[sensors]").unwrap();
        // a file without [sensors] gets the real sensors
        let sc = Scenario::from_toml_str(&text[..start]).unwrap();
        assert_eq!(sc.sensors.model, SensorModel::Real);
        let mut real = Simulation::new(&sc, Variant::CsmcDob).unwrap();
        let mut truth = Simulation::new(&scenario2(), Variant::CsmcDob).unwrap();
        for _ in 0..200 {
            let r = *real.step();
            let m = r.estimate.expect("real sensors: an estimate every step");
            // the estimate is not the true state (sensor noise and biases), but close to it
            assert_ne!(m.attitude_rate, r.state.attitude_rate.map(|v| v as f32));
            let e = crate::sensors::estimate_errors(&m, &r.state);
            assert!(e[2] < 0.01 && e[1] < 0.02, "t = {}: {e:?}", r.t);
            let q = *truth.step();
            assert_eq!((q.estimate, q.estimator_status), (None, 0));
        }
        // the controller read something else than on the true state: the commands differ
        assert_ne!(real.last_command().u, truth.last_command().u);
    }

    /// An external flight computer that runs its own copy of the host controller, or fails at
    /// a given step.
    #[derive(Debug)]
    struct Mirror {
        c: Controller,
        steps: u64,
        fail_at: u64,
    }

    impl FlightComputer for Mirror {
        fn step(
            &mut self,
            host: &Controller,
            dt: f32,
            m: &Measurement,
            r: &Reference,
        ) -> Result<Command, String> {
            if self.steps == self.fail_at {
                return Err("link timed out".into());
            }
            self.steps += 1;
            self.c
                .set_rotor_effectiveness(host.allocator().effectiveness());
            Ok(self.c.step(dt, m, r))
        }
        fn reset(&mut self) {
            self.c.reset();
        }
        fn last_detection(&self) -> Option<RotorDetection> {
            self.c.rotor_monitor().last_detection()
        }
    }

    #[test]
    fn an_external_flight_computer_replaces_the_host_controller_step() {
        let sc = scenario2();
        let mut host = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
        let mut ext = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
        let c = ext.controller().clone();
        ext.set_flight_computer(Box::new(Mirror {
            c,
            steps: 0,
            fail_at: u64::MAX,
        }));
        for _ in 0..3000 {
            assert_eq!(*host.step(), *ext.step());
        }
        // The host controller of `ext` was not stepped: it is still at its initial state.
        let fresh = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
        let m = fresh.measurement();
        let r = ReferenceSample::default().to_core();
        assert_eq!(
            ext.controller_mut().step(1e-3, &m, &r),
            fresh.controller().clone().step(1e-3, &m, &r)
        );
        assert!(ext.flight_computer().is_some());
        assert!(ext.take_flight_computer().is_some());
    }

    #[test]
    fn a_failing_flight_computer_stops_the_run_with_its_error() {
        let sc = scenario2();
        let mut sim = Simulation::new(&sc, Variant::Csmc).unwrap();
        let c = sim.controller().clone();
        sim.set_flight_computer(Box::new(Mirror {
            c,
            steps: 0,
            fail_at: 10,
        }));
        for _ in 0..20 {
            sim.step();
        }
        assert_eq!(sim.steps(), 10);
        assert_eq!(
            sim.diverged(),
            Some("flight computer failed: link timed out")
        );
        assert_eq!(sim.events().last().unwrap().kind, "flight_computer_error");
    }

    #[test]
    fn hold_reference_moves_smoothly_to_the_target() {
        let mut sc = scenario2();
        sc.faults.clear();
        sc.parameter_changes.clear();
        sc.disturbance.enabled = false;
        let mut sim = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
        sim.set_reference(ReferenceSource::Hold(HoldTarget {
            position: [0.0, 0.0, 2.0],
            yaw: 0.0,
            joint: [0.0, 0.0],
        }));
        let r0 = sim.step().reference;
        assert!(
            (r0.position[2].v - 1.0).abs() < 1e-9,
            "starts where the vehicle is"
        );
        let mut last = r0;
        for _ in 0..20_000 {
            assert!(sim.diverged().is_none(), "{:?}", sim.diverged());
            let r = sim.step().reference;
            assert!((r.position[2].v - last.position[2].v).abs() < 1e-3);
            last = r;
        }
        assert!((last.position[2].v - 2.0).abs() < 0.01);
    }
}
