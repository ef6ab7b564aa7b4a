//! The real vehicle: `mmuav_sim::sim::Simulation` (f64 plant + the core's f32 controller and
//! allocation) behind the [`Vehicle`] trait.
//!
//! - Starts disarmed on the ground plane (unless `airborne`), like a PX4 SITL.
//! - Targets go to the simulator's [`ReferenceSource::Hold`] (smoothed by its reference filter).
//!   A mission leg ([`Vehicle::follow`]) is sampled at every control step and fed to the same
//!   filter through its inverse, so the filter outputs the leg's smooth reference exactly.
//! - Rotor faults go to the plant (`inject_rotor_fault` / `clear_rotor_fault`). With
//!   `tell_controller`, the controller is also told which rotors are out
//!   (`set_rotor_effectiveness`), modelling a perfect failure detector; by default it is not,
//!   and its rotor monitor (`mmuav_core::fault::rotor_monitor`) must find the fault: its decision goes
//!   out as a STATUSTEXT naming the rotor and the time (`Rotor 1 failed: detected t=12.031s`).
//! - Parameters are the core's `PARAMS` table, read and written on the running controller.
//! - With `[sensors] model = "real"` the controller flies on the core's estimator
//!   (`mmuav_core::estimation`, fed by `mmuav_sim::sensors`): the state streams (ATTITUDE,
//!   LOCAL_POSITION_NED, ODOMETRY, ...) report that estimate, HIGHRES_IMU the simulated IMU and
//!   HIL_STATE_QUATERNION the true state. With `true_state` every stream reports the true state
//!   and HIGHRES_IMU a noise-free IMU computed from it (body rates, specific force).
//! - Disarmed, the arm joints are braked (held where they were, zero rate): the simulator gives
//!   a disarmed arm no torque, and an arm left to swing under gravity on the ground would whip
//!   when the controller takes over at arming.

use mmuav_core::controller::Variant;
use mmuav_core::params::PARAMS;
use mmuav_core::signals::Status;
use mmuav_sim::faults::RotorFault;
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sim::{HoldTarget, ReferenceSource, Simulation, HOLD_FILTER_WN};

use crate::mission::reference::Leg;
use crate::vehicle::{
    ImuReading, ParamInfo, RotorFailure, Target, TrueState, Vehicle, VehicleError, VehicleState,
};
use mmuav_sim::sensors::{body_rate, specific_force};

/// The default scenario (`mavlink-gateway/scenarios/sitl.toml`, built in).
pub const DEFAULT_SCENARIO: &str = include_str!("../scenarios/sitl.toml");

/// The SITL's default controller. CHOICE: PT2FASMC, the controller README.md names for a real
/// vehicle (with the delay budget the default scenario states). On the default vehicle it holds
/// every SITL measurement csmc-dob (the default before 02619ef) holds: the missions, 10 of 10
/// seeds on either fix source; a rotor off at the hover, 60 of 60 landed within 1 m; and
/// Scenario 2's payload and 25 % loss of U2 during the mission, where it flies 20 of 20 and
/// csmc-dob 19 of 20 (docs/mavlink.md, "The real vehicle").
pub const DEFAULT_CONTROLLER: Variant = Variant::Pt2fasmc;

/// Height below which (with a small vertical speed) the vehicle counts as on the ground (a disarm
/// is allowed), m.
const GROUND_EPS: f64 = 0.02;

/// Height below which (with a small vertical speed) a landing counts as touched down and
/// disarms, m. CHOICE: 0.5 mm, on the ground plane but for the last rounding of the approach
/// (the landing's reference ends at z = 0 at rest; the plant's ground holds the vehicle at
/// z = 0). A landing disarmed at [`GROUND_EPS`] (2 cm) until the commit after 0c99b29: the
/// vehicle then dropped onto the ground at 0.6 m/s, and the plant's contact stops it within one
/// step, an impulse the simulated accelerometer (the acceleration at the sample) does not see;
/// the estimate kept the velocity and its height walked 0.2 m below the ground before the fixes'
/// gate let it back (`logged_python_rotor_out_runs_land`, the run at `MMUAV_GW_SPEED=2`).
const TOUCHDOWN_EPS: f64 = 0.0005;

/// The simulation as a [`Vehicle`].
#[derive(Debug)]
pub struct SimVehicle {
    sim: Simulation,
    target: Target,
    /// The leg being followed, if any (its sample is `target.position` at every step).
    leg: Option<Leg>,
    /// What is added to `target.position` for the hold filter to output the leg's sample
    /// exactly: `2 v / wn + a / wn^2` (zero without a leg).
    lead: [f64; 3],
    failures: [RotorFailure; 6],
    params: Vec<ParamInfo>,
    events_seen: usize,
    tell_controller: bool,
    /// Joint angles the brakes hold while disarmed, rad.
    brake: [f64; 2],
    /// True acceleration: the velocity's backward difference over the last step, m/s^2.
    accel: [f64; 3],
    /// Processor in the loop: the firmware computing the commands ([`SimVehicle::start_pil`]).
    pil: bool,
}

impl SimVehicle {
    /// Builds the loop of `variant` on `scenario`. `airborne` keeps the scenario's initial
    /// state and starts armed, holding it; otherwise the vehicle starts disarmed on the ground.
    pub fn new(
        scenario: &Scenario,
        variant: Variant,
        airborne: bool,
        tell_controller: bool,
    ) -> Result<Self, String> {
        let mut sim = Simulation::new(scenario, variant).map_err(|e| e.to_string())?;
        let mut s = *sim.plant();
        if !airborne {
            // On the ground below the scenario's initial position, level, at rest, disarmed.
            sim.set_ground(true);
            s.position[2] = 0.0;
            s.velocity = [0.0; 3];
            s.attitude[0] = 0.0;
            s.attitude[1] = 0.0;
            s.attitude_rate = [0.0; 3];
            s.joint_rate = [0.0; 2];
            sim.set_plant_state(s);
            sim.set_armed(false);
            // the estimator starts aligned on the vehicle where it really is (on the ground)
            sim.align_estimator();
        }
        let target = Target {
            position: s.position.map(|v| v as f32),
            yaw: s.attitude[2] as f32,
            joint: s.joint.map(|v| v as f32),
        };
        let params = PARAMS
            .iter()
            .map(|p| ParamInfo {
                name: p.name,
                min: p.min,
                max: p.max,
            })
            .collect();
        let mut v = Self {
            sim,
            target,
            leg: None,
            lead: [0.0; 3],
            failures: [RotorFailure::Healthy; 6],
            params,
            events_seen: 0,
            tell_controller,
            brake: s.joint,
            accel: [0.0; 3],
            pil: false,
        };
        v.apply_target();
        // The construction-time events (disarmed) are not news.
        v.events_seen = v.sim.events().len();
        Ok(v)
    }

    /// The simulation.
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// Hands the control loop to the PIL firmware under QEMU (its controller, and with real
    /// sensors its estimator, set up from the simulation's as they are now); the handle ends
    /// the run ([`mmuav_sim::pil::PilComputer::finish`]).
    pub fn start_pil(
        &mut self,
        opts: &mmuav_sim::pil::PilOptions,
    ) -> Result<mmuav_sim::pil::PilComputer, String> {
        let fc = mmuav_sim::pil::PilComputer::start_for(&self.sim, opts)
            .map_err(|e| format!("--pil: {e}"))?;
        self.sim.set_flight_computer(Box::new(fc.clone()));
        self.pil = true;
        Ok(fc)
    }

    fn apply_target(&mut self) {
        let t = self.target;
        let lead = self.lead;
        self.sim.set_reference(ReferenceSource::Hold(HoldTarget {
            position: [0, 1, 2].map(|i| f64::from(t.position[i]) + lead[i]),
            yaw: f64::from(t.yaw),
            joint: t.joint.map(f64::from),
        }));
    }

    /// The hold target for the leg at time `t`: its sample, led so that the hold filter's output
    /// is the sample itself (the filter's inverse, see `mission::reference`).
    fn set_sample(&mut self, leg: &Leg, t: f64) {
        let s = leg.sample(t);
        let wn = HOLD_FILTER_WN;
        self.target.position = s.p;
        self.lead = [0, 1, 2].map(|i| 2.0 * f64::from(s.v[i]) / wn + f64::from(s.a[i]) / (wn * wn));
    }

    fn tell(&mut self) {
        if self.tell_controller {
            let e = self.failures.map(|f| match f {
                RotorFailure::Healthy => 1.0,
                RotorFailure::Off | RotorFailure::Stuck => 0.0,
                RotorFailure::Scale(k) => k,
            });
            self.sim.controller_mut().set_rotor_effectiveness(e);
        }
    }
}

impl Vehicle for SimVehicle {
    fn dt(&self) -> f64 {
        self.sim.dt()
    }

    fn step(&mut self) {
        if let Some(leg) = self.leg {
            let t = self.sim.time();
            self.set_sample(&leg, t);
            if leg.done(t) {
                self.leg = None;
            }
            self.apply_target();
        }
        let v0 = self.sim.plant().velocity;
        self.sim.step();
        let v1 = self.sim.plant().velocity;
        let dt = self.sim.dt();
        self.accel = [0, 1, 2].map(|i| (v1[i] - v0[i]) / dt);
        if !self.sim.armed() {
            // Joint brakes: a disarmed arm gets no torque and would swing under gravity, then
            // whip when the controller takes over at arming. Hold it where it was disarmed.
            let mut s = *self.sim.plant();
            s.joint = self.brake;
            s.joint_rate = [0.0; 2];
            self.sim.set_plant_state(s);
        }
    }

    fn halted(&self) -> Option<String> {
        self.sim.diverged().map(str::to_owned)
    }

    fn state(&self) -> VehicleState {
        let s = self.sim.plant();
        let c = self.sim.last_command();
        let f32s = |a: [f64; 3]| a.map(|v| v as f32);
        let truth = TrueState {
            position: f32s(s.position),
            velocity: f32s(s.velocity),
            acceleration: f32s(self.accel),
            attitude: f32s(s.attitude),
            attitude_rate: f32s(s.attitude_rate),
        };
        let estimate = self
            .sim
            .last_record()
            .estimate
            .filter(|_| self.sim.has_estimator());
        let imu = match self.sim.last_imu() {
            Some(i) => Some(ImuReading {
                gyro: i.gyro,
                accel: i.accel,
            }),
            // no IMU model: a noise-free one from the true state
            None if !self.sim.has_estimator() => Some(ImuReading {
                gyro: f32s(body_rate(s)),
                accel: f32s(specific_force(s, &self.accel, self.sim.plant_params().g)),
            }),
            None => None,
        };
        let (position, velocity, attitude, attitude_rate, joint) = match &estimate {
            Some(m) => (m.position, m.velocity, m.attitude, m.attitude_rate, m.joint),
            None => (
                truth.position,
                truth.velocity,
                truth.attitude,
                truth.attitude_rate,
                s.joint.map(|v| v as f32),
            ),
        };
        VehicleState {
            time: self.sim.time(),
            armed: self.sim.armed(),
            on_ground: s.position[2] <= GROUND_EPS && s.velocity[2].abs() < 0.1,
            touched_down: s.position[2] <= TOUCHDOWN_EPS && s.velocity[2].abs() < 0.1,
            position,
            velocity,
            attitude,
            attitude_rate,
            joint,
            estimated: estimate.is_some(),
            truth,
            imu,
            target: self.target,
            rotor_forces: c.rotor_forces,
            f_max: self.sim.plant_params().rotor_force_max as f32,
            rotor_failure: self.failures,
            sliding: c.diag.sliding,
            disturbance_estimate: c.diag.disturbance_estimate,
            g_hat: c.diag.g_hat,
            unallocated: c.diag.unallocated,
            status: c.status.0,
            saturated: c.status.contains(Status::ALLOCATION_SATURATED),
        }
    }

    fn set_armed(&mut self, armed: bool) -> Result<(), VehicleError> {
        if let Some(why) = self.sim.diverged() {
            return Err(VehicleError(format!("simulation stopped: {why}")));
        }
        if !armed {
            self.brake = self.sim.plant().joint;
        }
        self.sim.set_armed(armed);
        self.apply_target();
        Ok(())
    }

    fn inject_rotor_failure(
        &mut self,
        rotor: usize,
        failure: RotorFailure,
    ) -> Result<(), VehicleError> {
        let r = match failure {
            RotorFailure::Healthy => self.sim.clear_rotor_fault(rotor),
            RotorFailure::Off => self.sim.inject_rotor_fault(rotor, RotorFault::Off),
            RotorFailure::Stuck => self.sim.inject_rotor_fault(rotor, RotorFault::Stuck),
            RotorFailure::Scale(k) => self
                .sim
                .inject_rotor_fault(rotor, RotorFault::Scale(f64::from(k))),
        };
        r.map_err(|e| VehicleError(e.to_string()))?;
        self.failures[rotor] = failure;
        self.tell();
        Ok(())
    }

    fn set_target(&mut self, target: Target) -> Result<(), VehicleError> {
        self.leg = None;
        self.lead = [0.0; 3];
        self.target = target;
        self.apply_target();
        Ok(())
    }

    fn follow(&mut self, target: Target, leg: Leg) -> Result<(), VehicleError> {
        self.target = target;
        self.set_sample(&leg, self.sim.time());
        self.leg = Some(leg);
        self.apply_target();
        Ok(())
    }

    fn params(&self) -> &[ParamInfo] {
        &self.params
    }

    fn get_param(&self, name: &str) -> Option<f32> {
        self.sim.controller().config().get_param(name)
    }

    fn set_param(&mut self, name: &str, value: f32) -> Result<(), VehicleError> {
        if self.pil {
            return Err(VehicleError(format!(
                "{name}: the PIL firmware's parameters are fixed at start"
            )));
        }
        self.sim
            .controller_mut()
            .set_param(name, value)
            .map_err(|e| VehicleError(format!("{e:?}")))
    }

    fn take_events(&mut self) -> Vec<String> {
        let events = self.sim.events();
        let new = events[self.events_seen.min(events.len())..]
            .iter()
            // Arming and injected faults are reported by the gateway itself.
            .filter(|e| e.kind != "armed" && !e.description.contains("(injected)"))
            .map(|e| match e.kind.as_str() {
                "divergence" => format!("Simulation stopped: {}", e.description),
                // The controller's own finding, with the time to the millisecond (fits the
                // 50 characters of a STATUSTEXT).
                "rotor_detected" if e.magnitude <= 0.0 => {
                    format!("{} failed: detected t={:.3}s", title(&e.target), e.t)
                }
                "rotor_detected" => format!(
                    "{} at {:.0}%: detected t={:.3}s",
                    title(&e.target),
                    100.0 * e.magnitude,
                    e.t
                ),
                "hover_infeasible" => format!("Hover infeasible t={:.3}s: descending", e.t),
                _ => format!("t={:.1}s {}", e.t, e.description),
            })
            .collect();
        self.events_seen = events.len();
        new
    }
}

/// `rotor1` -> `Rotor 1`.
fn title(target: &str) -> String {
    match target.strip_prefix("rotor") {
        Some(n) => format!("Rotor {n}"),
        None => target.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vehicle() -> SimVehicle {
        let sc = Scenario::from_toml_str(DEFAULT_SCENARIO).expect("built-in scenario");
        SimVehicle::new(&sc, DEFAULT_CONTROLLER, false, false).expect("simulation")
    }

    fn run(v: &mut SimVehicle, seconds: f64) {
        let n = (seconds / v.dt()).round() as usize;
        for _ in 0..n {
            v.step();
        }
    }

    #[test]
    fn any_scenario_starts_on_the_ground() {
        let text = include_str!("../../scenarios/scenario2.toml");
        let sc = Scenario::from_toml_str(text).expect("scenario2");
        let mut v = SimVehicle::new(&sc, Variant::Pt2fasmc, false, false).unwrap();
        run(&mut v, 0.5);
        let st = v.state();
        assert!(st.on_ground && !st.armed, "{st:?}");
        let v = SimVehicle::new(&sc, Variant::Pt2fasmc, true, false).unwrap();
        let st = v.state();
        assert!(st.armed && (st.position[2] - 1.0).abs() < 1e-6, "{st:?}");
    }

    #[test]
    fn starts_disarmed_on_the_ground_and_stays_there() {
        let mut v = vehicle();
        run(&mut v, 1.0);
        let st = v.state();
        assert!(!st.armed && st.on_ground, "{st:?}");
        assert!(st.truth.position[2].abs() < 1e-3, "{:?}", st.truth);
        assert_eq!(st.rotor_forces, [0.0; 6]);
        // the estimate the streams carry: on the ground too, within 5 mm (motion capture, 1 mm)
        assert!(st.estimated);
        let e = (0..3)
            .map(|i| (st.position[i] - st.truth.position[i]).powi(2))
            .sum::<f32>()
            .sqrt();
        assert!(e < 0.005, "estimate {:?} truth {:?}", st.position, st.truth);
    }

    #[test]
    fn arms_takes_off_and_holds_a_target() {
        let mut v = vehicle();
        run(&mut v, 0.3);
        v.set_target(v.state().target).unwrap();
        v.set_armed(true).unwrap();
        run(&mut v, 0.1);
        assert!(v.sim().diverged().is_none(), "{:?}", v.sim().diverged());
        v.set_target(Target {
            position: [1.0, -0.5, 2.0],
            yaw: 0.3,
            joint: [0.2, -0.2],
        })
        .unwrap();
        run(&mut v, 12.0);
        assert!(v.sim().diverged().is_none(), "{:?}", v.sim().diverged());
        let st = v.state();
        let err: f32 = st
            .truth
            .position
            .iter()
            .zip([1.0, -0.5, 2.0])
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
            .sqrt();
        assert!(err < 0.1, "position {:?}, error {err}", st.truth.position);
        assert!(!st.on_ground);
    }

    /// FAILURE_TYPE_WRONG (half the thrust of rotor 1) in a 2 m hover: the controller, not told,
    /// finds it (its rotor monitor declares rotor 1 at about half its effectiveness, and the
    /// allocation shares the load out) and the vehicle stays within 5 cm.
    #[test]
    fn loss_of_effectiveness_is_absorbed() {
        let mut v = vehicle();
        v.set_armed(true).unwrap();
        let goal = [1.0, 0.5, 2.0];
        v.set_target(Target {
            position: goal,
            ..Target::default()
        })
        .unwrap();
        run(&mut v, 10.0);
        let before = v.state().rotor_forces;
        v.inject_rotor_failure(0, RotorFailure::Scale(0.5)).unwrap();
        let mut worst = 0.0f32;
        for _ in 0..(10.0 / v.dt()) as usize {
            v.step();
            let p = v.state().truth.position;
            let e = (0..3).map(|i| (p[i] - goal[i]).powi(2)).sum::<f32>().sqrt();
            worst = worst.max(e);
        }
        assert!(v.sim().diverged().is_none(), "{:?}", v.sim().diverged());
        assert!(
            worst < 0.05,
            "worst position error {worst} m after the fault"
        );
        let d = v.sim().controller().rotor_monitor().last_detection();
        let d = d.unwrap_or_else(|| panic!("rotor 1 at 50 % not detected; forces {before:?}"));
        assert_eq!(d.rotor, 0, "{d:?}");
        assert!((d.effectiveness - 0.5).abs() < 0.1, "{d:?}");
        assert_eq!(
            v.sim().controller().allocator().effectiveness()[0],
            d.effectiveness
        );
        assert_eq!(v.state().rotor_failure[0], RotorFailure::Scale(0.5));
    }

    /// FAILURE_TYPE_OFF on rotor 1 in a 2 m hover, with and without telling the controller.
    /// Prints what happens (docs/mavlink.md quotes it); asserts only that the vehicle does not
    /// fall while the simulation runs.
    #[test]
    fn rotor_off_outcome() {
        for tell in [false, true] {
            let sc = Scenario::from_toml_str(DEFAULT_SCENARIO).unwrap();
            let mut v = SimVehicle::new(&sc, DEFAULT_CONTROLLER, false, tell).unwrap();
            v.set_armed(true).unwrap();
            let goal = [1.0, 0.5, 2.0];
            v.set_target(Target {
                position: goal,
                ..Target::default()
            })
            .unwrap();
            run(&mut v, 10.0);
            v.inject_rotor_failure(0, RotorFailure::Off).unwrap();
            let (mut worst, mut min_z, mut yaw_rate) = (0.0f32, f32::MAX, 0.0f32);
            let t0 = v.state().time;
            for _ in 0..(10.0 / v.dt()) as usize {
                v.step();
                let st = v.state();
                let e = (0..3)
                    .map(|i| (st.truth.position[i] - goal[i]).powi(2))
                    .sum::<f32>()
                    .sqrt();
                worst = worst.max(e);
                min_z = min_z.min(st.truth.position[2]);
                yaw_rate = yaw_rate.max(st.truth.attitude_rate[2].abs());
            }
            eprintln!(
                "rotor 1 off, tell_controller={tell}: ran {:.2} s after the fault, halted: {:?}, \
                 worst position error {worst:.3} m, lowest z {min_z:.3} m, peak |psi_dot| \
                 {yaw_rate:.1} rad/s",
                v.state().time - t0,
                v.sim().diverged()
            );
            assert!(min_z > 1.5, "fell to {min_z} m");
        }
    }
}
