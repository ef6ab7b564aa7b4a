//! What the gateway needs from "the vehicle": a small trait, so the MAVLink layer can be tested
//! without sockets or a simulator, and the shipped binary plugs the real closed loop in
//! ([`crate::sim_vehicle::SimVehicle`]).
//!
//! All quantities are in the simulator's inertial frame (z up, gravity along -z), SI units; the
//! gateway converts to NED on the wire (see [`crate::frames`]).

use core::fmt;

use crate::mission::reference::Leg;

/// A rotor fault the vehicle can apply at rotor level, what `MAV_CMD_INJECT_FAILURE` maps onto.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum RotorFailure {
    /// Back to healthy (`FAILURE_TYPE_OK`).
    #[default]
    Healthy,
    /// The rotor produces no thrust (`FAILURE_TYPE_OFF`).
    Off,
    /// The rotor keeps the force it had when the fault started (`FAILURE_TYPE_STUCK`).
    Stuck,
    /// Loss of effectiveness: the rotor produces `k` times the commanded force
    /// (`FAILURE_TYPE_WRONG`, `k` = [`WRONG_EFFECTIVENESS`]).
    Scale(f32),
}

/// Effectiveness a rotor keeps under `FAILURE_TYPE_WRONG`: half its commanded thrust.
pub const WRONG_EFFECTIVENESS: f32 = 0.5;

impl fmt::Display for RotorFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Healthy => write!(f, "healthy"),
            Self::Off => write!(f, "off"),
            Self::Stuck => write!(f, "stuck"),
            Self::Scale(k) => write!(f, "at {:.0}% effectiveness", k * 100.0),
        }
    }
}

/// Where the vehicle is asked to go: the hold target of the simulator's reference filter.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Target {
    /// Position `[x, y, z]`, m, inertial frame, z up.
    pub position: [f32; 3],
    /// Yaw `psi`, rad, about +z.
    pub yaw: f32,
    /// Arm joint angles `[q1, q2]`, rad.
    pub joint: [f32; 2],
}

/// One IMU sample in the body frame of the simulator's model (1): x forward, y left, z along
/// the thrust (up at hover). The gateway converts it to FRD on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuReading {
    /// Angular rate `[p, q, r]`, rad/s.
    pub gyro: [f32; 3],
    /// Specific force, m/s^2 (`+g` on z at rest).
    pub accel: [f32; 3],
}

/// What the plant really does (the simulator's truth), z-up inertial frame, SI.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrueState {
    /// Position `[x, y, z]`, m.
    pub position: [f32; 3],
    /// Velocity, m/s.
    pub velocity: [f32; 3],
    /// Acceleration, m/s^2 (kinematic, gravity not included).
    pub acceleration: [f32; 3],
    /// Euler angles `[phi, theta, psi]`, rad.
    pub attitude: [f32; 3],
    /// Euler-angle rates, rad/s.
    pub attitude_rate: [f32; 3],
}

/// A snapshot of the vehicle, everything the streams carry.
///
/// `position`, `velocity`, `attitude`, `attitude_rate` and `joint` are what the vehicle knows
/// of itself: its estimator's output when it has one (`estimated`), else the true state (the
/// paper's setting). `truth` is always the true state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleState {
    /// Simulation time, s.
    pub time: f64,
    /// Motors enabled.
    pub armed: bool,
    /// On the ground plane, or within a few centimetres of it and slow (a disarm is allowed).
    pub on_ground: bool,
    /// Touched down: on the ground plane itself (a landing is complete and disarms).
    pub touched_down: bool,
    /// Position `[x, y, z]`, m (z up).
    pub position: [f32; 3],
    /// Velocity, m/s (z up).
    pub velocity: [f32; 3],
    /// Euler angles `[phi, theta, psi]`, rad (z-up frame).
    pub attitude: [f32; 3],
    /// Euler-angle rates, rad/s.
    pub attitude_rate: [f32; 3],
    /// Arm joint angles, rad.
    pub joint: [f32; 2],
    /// Whether the fields above are an estimate (real sensors and the estimator in the loop).
    pub estimated: bool,
    /// The true state.
    pub truth: TrueState,
    /// The last IMU sample, if the vehicle has an IMU model.
    pub imu: Option<ImuReading>,
    /// The current hold target.
    pub target: Target,
    /// Commanded rotor forces (the allocation of U1..U4), N.
    pub rotor_forces: [f32; 6],
    /// Maximum force of one rotor, N (scales SERVO_OUTPUT_RAW).
    pub f_max: f32,
    /// The fault each rotor has in the plant.
    pub rotor_failure: [RotorFailure; 6],
    /// Sliding surfaces `s_phi, s_theta, s_psi, s_z, s_x, s_y, s_q1, s_q2`.
    pub sliding: [f32; 8],
    /// Disturbance estimates `alpha_hat_1..6, alpha_hat_71, alpha_hat_72`.
    pub disturbance_estimate: [f32; 8],
    /// Adaptive gains `g_hat_1..6`.
    pub g_hat: [f32; 6],
    /// Virtual inputs `U1..U4` the allocation could not produce (saturation).
    pub unallocated: [f32; 4],
    /// Controller status bits (`mmuav_core::signals::Status`).
    pub status: u16,
    /// Whether the allocation saturated at the last step.
    pub saturated: bool,
}

/// A parameter the vehicle exposes: name (<= 16 chars) and accepted range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamInfo {
    /// MAVLink parameter id, at most 16 characters.
    pub name: &'static str,
    /// Smallest accepted value.
    pub min: f32,
    /// Largest accepted value.
    pub max: f32,
}

/// Why the vehicle refused a request. The text goes to the ground station as STATUSTEXT.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct VehicleError(pub String);

/// The vehicle behind the gateway.
pub trait Vehicle {
    /// Control period, s.
    fn dt(&self) -> f64;
    /// Advances one control period (does nothing once halted).
    fn step(&mut self);
    /// Why the vehicle stopped for good (a diverged simulation), if it did.
    fn halted(&self) -> Option<String> {
        None
    }
    /// A snapshot for the streams.
    fn state(&self) -> VehicleState;
    /// Arms or disarms.
    fn set_armed(&mut self, armed: bool) -> Result<(), VehicleError>;
    /// Applies a fault to rotor `rotor` (0-based) in the plant.
    fn inject_rotor_failure(
        &mut self,
        rotor: usize,
        failure: RotorFailure,
    ) -> Result<(), VehicleError>;
    /// Sets the hold target (already checked against the envelope by the gateway). Ends a
    /// [`Vehicle::follow`].
    fn set_target(&mut self, target: Target) -> Result<(), VehicleError>;
    /// Follows `leg` in simulation time: the hold target's position is the leg's sample at each
    /// control step, its yaw and joints are `target`'s; at the end the target is `target`
    /// with the leg's end position. A later `set_target` or `follow` replaces it.
    fn follow(&mut self, target: Target, leg: Leg) -> Result<(), VehicleError>;
    /// The parameters, in a fixed order (PARAM_VALUE's index).
    fn params(&self) -> &[ParamInfo];
    /// Current value of a parameter.
    fn get_param(&self, name: &str) -> Option<f32>;
    /// Sets a parameter; on error the old value stays.
    fn set_param(&mut self, name: &str, value: f32) -> Result<(), VehicleError>;
    /// Events since the last call (divergence, ...), for STATUSTEXT.
    fn take_events(&mut self) -> Vec<String>;
}
