//! # The state estimator: sensors in, today's [`Measurement`] out (ours; the paper's controller
//! reads the true state)
//!
//! One call per control step turns what the vehicle's sensors delivered in that step, a
//! [`SensorFrame`], into the state the controller needs, an [`Estimate`] holding a
//! [`Measurement`]. A user with an estimator of their own (PX4's EKF2 over MAVLink, a mocap
//! pipeline) skips this module and calls [`crate::controller::Controller::step`] directly.
//!
//! ## Frames (derived from the plant, `host-sim/src/plant.rs`, model (1))
//!
//! - **Inertial frame** `{I}`: `x`, `y` horizontal, `z` up; gravity `g_vec = [0, 0, -g]`.
//!   Positions and velocities of [`Measurement`] are in it.
//! - **Body frame** `{B}`: origin at the vehicle's reference point, `z_B` along the total thrust
//!   (up at hover), `x_B` forward, `y_B` left (the rotor map (6) puts rotor 1 on `+x_B`).
//! - **Attitude**: Euler angles `eta = [phi, theta, psi]` in the ZYX (yaw-pitch-roll) order,
//!   `R(phi, theta, psi) = Rz(psi) Ry(theta) Rx(phi)`, body -> inertial. Its third column is
//!   what the translational rows of (1) multiply the thrust `U4 / m_T` with:
//!   `R e_z = [c psi s theta c phi + s psi s phi, s psi s theta c phi - c psi s phi, c theta c phi]`.
//! - **Body angular rate** `omega = [p, q, r]` (what a gyro measures), from `R^T R_dot = [omega]x`:
//!   `omega = W(phi, theta) eta_dot`,
//!   ```text
//!   W = [ 1      0          -s theta      ]      eta_dot = W^-1 omega:
//!       [ 0      c phi    s phi c theta   ]      phi_dot   = p + (q s phi + r c phi) t theta
//!       [ 0     -s phi    c phi c theta   ]      theta_dot = q c phi - r s phi
//!                                                psi_dot   = (q s phi + r c phi) / c theta
//!   ```
//!   The plant's state and [`Measurement::attitude_rate`] are the Euler rates `eta_dot`.
//! - **Accelerometer**: the specific force in the body frame, `f = R^T (a - g_vec)` with `a`
//!   the inertial acceleration of the reference point; at hover it reads `[0, 0, +g]`.
//!
//! ## Inputs and outputs
//!
//! - [`ImuSample`]: gyro `omega` (rad/s) and accelerometer `f` (m/s^2), body frame, one per
//!   control step when the IMU runs at the control rate.
//! - [`PositionFix`]: a position (inertial, m) and optionally a heading `psi` (rad) from motion
//!   capture or GNSS, with its **age**: the fix describes the vehicle `age_s` seconds before the
//!   step it is delivered in, so the estimator fuses it against its own past state (a delayed
//!   fusion horizon, as PX4's EKF2 does with `EKF2_GPS_DELAY` / `EKF2_EV_DELAY`).
//! - [`EncoderSample`]: the two joint angles `q1, q2` (rad), quantised by the encoder.
//! - [`Estimate`]: the [`Measurement`] the controller reads, and an [`EstimatorStatus`] saying,
//!   per sensor, what was rejected this step and whether the estimate is degraded.
//!
//! Every field of [`SensorFrame`] is an `Option`: a sensor that delivered nothing this step is
//! `None` (the fix source runs slower than the control loop).
//!
//! ## The estimator ([`Estimator`])
//!
//! One [`Estimator::step`] per control step, before `Controller::step`:
//!
//! 1. **IMU** checked (finite, within the full-scale ranges), else the last good sample is used
//!    and the flag set.
//! 2. **Attitude** ([`attitude`]): Mahony's explicit complementary filter on a quaternion with
//!    gyro bias, `q_dot = 1/2 q (x) (omega_m - b_hat + omega_c)`; while fixes are fused the
//!    tilt and the gyro bias come from the position filter's hand-over (closed loop), otherwise
//!    from the accelerometer; heading from the fixes' yaw on the delayed horizon.
//! 3. **Position and velocity** ([`position`]): per inertial axis a Kalman filter of
//!    `[p, v, b, c]` driven by `a_n = R_hat f - g e_z`, on a horizon `fusion_delay_s` behind,
//!    fed by the fixes at their measurement time, with the current state predicted exactly
//!    from the horizon's; dead reckoning after `fix_timeout_s` without a fix.
//! 4. **Joints** ([`joints`]): the encoder angle as read, the rate a low-passed difference.
//! 5. **Rates**: `attitude_rate = W(phi, theta)^-1 LowPass(omega_m - b_hat)` ([`lowpass`],
//!    first order at `gyro_cutoff_hz`).
//!
//! Until its first samples it aligns itself (tilt from the accelerometer, position and heading
//! from the first fix) and says `NOT_CONVERGED`; [`Estimator::initialise`] starts it from a
//! given state instead. Cost: fixed (no loop depends on the data; the horizon advances at most
//! two buffered steps per call); memory: the [`position::HISTORY`]-step buffer, about 5 KiB.
//! It never panics and its output is finite on any input (property-tested).

// Index loops over the axes read like the equations above.
#![allow(clippy::needless_range_loop)]

pub mod attitude;
pub mod joints;
pub mod lowpass;
pub mod position;

use crate::signals::Measurement;
use attitude::{AttitudeFilter, AttitudeGains};
use joints::{EncoderReject, JointFilter};
use position::{PositionFilter, PositionParams};

/// One inertial measurement: gyro and accelerometer, body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuSample {
    /// Body angular rate `omega = [p, q, r]`, rad/s (`W(phi, theta) eta_dot`, not the Euler rates).
    pub gyro: [f32; 3],
    /// Specific force `f = R^T (a - g_vec)`, body frame, m/s^2 (`[0, 0, +g]` at hover).
    pub accel: [f32; 3],
}

/// One position-and-heading fix (motion capture, RTK GNSS), delivered late.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionFix {
    /// Position `[x, y, z]` of the body reference point, inertial frame (z up), m.
    pub position: [f32; 3],
    /// Heading `psi`, rad, when the source measures one (mocap, dual-antenna GNSS).
    pub yaw: Option<f32>,
    /// Age of the fix when it is delivered: it describes the vehicle `age_s` seconds before the
    /// step it arrives in (the source's latency), s, `>= 0`.
    pub age_s: f32,
}

/// The joint encoders' reading.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EncoderSample {
    /// Joint angles `[q1, q2]`, rad (`q2` relative to link 1, as the plant's).
    pub joint: [f32; 2],
}

/// Everything the sensors delivered in one control step (`None`: nothing from that sensor).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorFrame {
    /// The IMU sample of this step.
    pub imu: Option<ImuSample>,
    /// A position fix that arrived this step (measured `age_s` earlier).
    pub fix: Option<PositionFix>,
    /// The joint encoders' reading of this step.
    pub encoders: Option<EncoderSample>,
}

/// Status flags of one estimator step (a bit set, per sensor). `EstimatorStatus(0)`: every
/// sample delivered this step was used and the estimate is converged and aided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct EstimatorStatus(pub u32);

bitflags::bitflags! {
    impl EstimatorStatus: u32 {
        /// The IMU sample had a NaN or infinite component and was rejected (the last good sample
        /// propagates the state).
        const IMU_NON_FINITE = 1 << 0;
        /// The IMU sample was outside the sensor's full-scale range and was rejected.
        const IMU_OUT_OF_RANGE = 1 << 1;
        /// No IMU sample this step (the last good sample propagates the state).
        const IMU_MISSING = 1 << 2;
        /// The fix had a NaN or infinite component and was rejected.
        const FIX_NON_FINITE = 1 << 3;
        /// The fix was out of range (position beyond the configured bound, negative age or older
        /// than the fusion buffer holds) and was rejected.
        const FIX_OUT_OF_RANGE = 1 << 4;
        /// The fix's position innovation was outside its gate and was rejected.
        const FIX_GATED = 1 << 5;
        /// The fix's heading innovation was outside its gate; the heading was not used.
        const HEADING_GATED = 1 << 6;
        /// The encoder sample had a NaN or infinite component and was rejected.
        const ENCODER_NON_FINITE = 1 << 7;
        /// The encoder sample was outside `[-pi, pi]` and was rejected.
        const ENCODER_OUT_OF_RANGE = 1 << 8;
        /// The encoder sample jumped further than the joints can move in one step and was rejected.
        const ENCODER_GATED = 1 << 9;
        /// No position fix was fused for longer than the timeout: position and velocity are inertial
        /// dead reckoning and drift.
        const DEAD_RECKONING = 1 << 10;
        /// The estimate has not converged yet (not yet aligned, or its uncertainty is still above
        /// the configured bound).
        const NOT_CONVERGED = 1 << 11;
        /// An internal value became non-finite and that part of the state was reset (should not
        /// happen; the output stays finite).
        const NUMERIC_RESET = 1 << 12;
        /// `dt` was not finite or not in `(0, 0.1]` s: nothing was propagated this step.
        const INVALID_DT = 1 << 13;
    }
}

impl EstimatorStatus {
    /// No flag set.
    pub const OK: EstimatorStatus = EstimatorStatus(0);

    /// True when no flag is set.
    pub const fn is_ok(self) -> bool {
        self.0 == 0
    }
}

impl core::fmt::Display for EstimatorStatus {
    /// `ok`, or the set flags' names in kebab case joined by `|` (`tilt-limited|rotor-failed`).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        crate::signals::write_flag_names(f, self.iter_names().map(|(n, _)| n))
    }
}

/// The output of one estimator step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// The estimated state, what [`crate::controller::Controller::step`] reads. Always finite.
    pub measurement: Measurement,
    /// What was rejected this step and whether the estimate is degraded.
    pub status: EstimatorStatus,
}

/// Settings of the estimator: plain data, every default sourced (`CHOICE:` where not ours).
///
/// The fields' meaning is fixed here so callers can build one; their use is documented with
/// the equations of the estimator's sub-modules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// Gravity, m/s^2 (the plant's `g`).
    pub gravity: f32,
    /// Cut-off of the first-order low-pass on the bias-corrected gyro before the rate output,
    /// Hz.
    pub gyro_cutoff_hz: f32,
    /// Cut-off of the first-order low-pass on the encoder-differenced joint rates, Hz.
    pub joint_rate_cutoff_hz: f32,
    /// Proportional gain of the tilt correction (complementary filter), rad/s per unit error.
    pub tilt_gain: f32,
    /// Proportional gain of the tilt correction while the attitude is not yet aligned, rad/s.
    pub align_tilt_gain: f32,
    /// Proportional gain of the heading correction from the fix's yaw, rad/s per rad.
    pub heading_gain: f32,
    /// Integral gain of the gyro-bias estimate, 1/s.
    pub gyro_bias_gain: f32,
    /// Largest gyro-bias estimate per axis, rad/s.
    pub gyro_bias_max: f32,
    /// Standard deviation of one position fix, per axis, m.
    pub fix_position_std_m: f32,
    /// Accelerometer white noise as seen by the position filter, m/s^2 per sqrt(Hz).
    pub accel_noise_density: f32,
    /// Random walk of the accelerometer bias, m/s^2 per sqrt(s).
    pub accel_bias_random_walk: f32,
    /// Gyro white noise as seen by the tilt estimate, rad/s per sqrt(Hz).
    pub gyro_noise_density: f32,
    /// Random walk of the gyro bias, rad/s per sqrt(s).
    pub gyro_bias_random_walk: f32,
    /// Initial standard deviation of the tilt (after levelling on the accelerometer), rad.
    pub initial_tilt_std_rad: f32,
    /// Initial standard deviation of the accelerometer bias, m/s^2.
    pub initial_accel_bias_std: f32,
    /// Initial standard deviation of the gyro bias, rad/s.
    pub initial_gyro_bias_std: f32,
    /// Innovation gate of a fix, in standard deviations of the innovation.
    pub fix_gate_sigma: f32,
    /// Innovation gate of the fix's heading, rad.
    pub heading_gate_rad: f32,
    /// The fusion horizon: how far behind the current step the position filter runs, s. At least
    /// the largest `age_s` the fix source delivers.
    pub fusion_delay_s: f32,
    /// No fix fused for this long: position lost, dead reckoning, s.
    pub fix_timeout_s: f32,
    /// Largest |position| a fix may report per axis, m.
    pub position_range_m: f32,
    /// Gyro full-scale range, rad/s (samples beyond it are rejected).
    pub gyro_range: f32,
    /// Accelerometer full-scale range, m/s^2 (samples beyond it are rejected).
    pub accel_range: f32,
    /// Fastest joint rate: an encoder step further than this times `dt` (plus two counts) is
    /// rejected, rad/s.
    pub joint_rate_max: f32,
    /// Converged when the position standard deviation is below this, m.
    pub converged_position_std_m: f32,
}

/// An [`EstimatorConfig`] field that is not usable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EstimatorConfigError {
    /// The field's name.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl core::fmt::Display for EstimatorConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "estimator.{}: {}", self.field, self.reason)
    }
}

impl Default for EstimatorConfig {
    /// Defaults for an indoor vehicle with motion capture at 1 kHz control; each names its source.
    fn default() -> Self {
        Self {
            gravity: 9.81,
            // CHOICE: PX4's IMU_GYRO_CUTOFF default (40 Hz), as a first-order filter: issue 17
            // found PX4's second-order Butterworth at 40 Hz (gyro) / 20 Hz (D-term) makes the
            // PT2FASMC loop diverge noise-free while first-order filters at the same cut-offs fly.
            gyro_cutoff_hz: 40.0,
            // CHOICE: PX4's IMU_DGYRO_CUTOFF default (20 Hz, the D-term filter), first order (above).
            joint_rate_cutoff_hz: 20.0,
            // CHOICE: PX4 attitude_estimator_q ATT_W_ACC default.
            tilt_gain: 0.2,
            // CHOICE (ours): the tilt gain while the attitude is not aligned, the gain of the
            // examples of Mahony, Hamel & Pflimlin (IEEE TAC 2008), k_P = 1 rad/s.
            align_tilt_gain: 1.0,
            // CHOICE (ours): the steady-state Kalman gain of a heading driven by the gyro's
            // white noise N and observed by fixes of standard deviation sigma every T,
            // k = N / (sigma sqrt(T)): PX4's Gazebo gyro N = 1.8665e-4 rad/s/sqrt(Hz) and motion
            // capture's 2 mrad at 100 Hz give 0.93, rounded to 1 rad/s. (PX4
            // attitude_estimator_q's ATT_W_EXT_HDG is 0.1: a 10 s time constant, slow for mocap.)
            heading_gain: 1.0,
            // CHOICE: PX4 attitude_estimator_q ATT_W_GYRO_BIAS default.
            gyro_bias_gain: 0.1,
            // CHOICE: PX4 attitude_estimator_q ATT_BIAS_MAX default.
            gyro_bias_max: 0.05,
            // CHOICE (ours): motion capture, sub-millimetre class, rounded up (as
            // scenarios/scenario2-noise-mocap.toml).
            fix_position_std_m: 0.001,
            // CHOICE: PX4 EKF2_ACC_NOISE (0.35 m/s^2 per sample at EKF2's 100 Hz filter rate),
            // as a density: 0.35 * sqrt(0.01 s).
            accel_noise_density: 0.035,
            // CHOICE: PX4 EKF2_ACC_B_NOISE default (3e-3 m/s^3).
            accel_bias_random_walk: 3.0e-3,
            // CHOICE: PX4 EKF2_GYR_NOISE (0.015 rad/s per sample at 100 Hz) as a density.
            gyro_noise_density: 1.5e-3,
            // CHOICE: PX4 EKF2_GYR_B_NOISE default (1e-3 rad/s^2).
            gyro_bias_random_walk: 1.0e-3,
            // CHOICE (ours): 0.05 rad, the accelerometer-levelled tilt with a 0.2 m/s^2 bias
            // and a little motion.
            initial_tilt_std_rad: 0.05,
            // CHOICE: PX4 EKF2_ABIAS_INIT default (0.2 m/s^2).
            initial_accel_bias_std: 0.2,
            // CHOICE: PX4 EKF2_GBIAS_INIT default (0.1 rad/s).
            initial_gyro_bias_std: 0.1,
            // CHOICE: PX4 EKF2_EVP_GATE / EKF2_GPS_P_GATE default (5 standard deviations).
            fix_gate_sigma: 5.0,
            // CHOICE: PX4 EKF2_EVA_GATE (5 sigma) times EKF2_EVA_NOISE (0.05 rad).
            heading_gate_rad: 0.25,
            // CHOICE (ours): a motion-capture latency of a few ms (see host-sim's sensor presets).
            fusion_delay_s: 0.005,
            // CHOICE (ours): 50 motion-capture periods, 5 GNSS periods.
            fix_timeout_s: 0.5,
            // CHOICE (ours): 10 km, far beyond any flight of the scenarios.
            position_range_m: 1.0e4,
            // CHOICE: 2000 deg/s, the largest full-scale range of the Bosch BMI088 and TDK
            // ICM-42688-P gyros.
            gyro_range: 34.9,
            // CHOICE: 24 g, the Bosch BMI088 accelerometer's largest range.
            accel_range: 235.0,
            // CHOICE (ours): the simulator's divergence envelope on rates (100 rad/s).
            joint_rate_max: 100.0,
            // CHOICE (ours): 0.1 m.
            converged_position_std_m: 0.1,
        }
    }
}

impl EstimatorConfig {
    /// Checks every field; the error names the first unusable one.
    pub fn validate(&self) -> Result<(), EstimatorConfigError> {
        let positive: [(&'static str, f32); 17] = [
            ("gravity", self.gravity),
            ("gyro_cutoff_hz", self.gyro_cutoff_hz),
            ("joint_rate_cutoff_hz", self.joint_rate_cutoff_hz),
            ("tilt_gain", self.tilt_gain),
            ("align_tilt_gain", self.align_tilt_gain),
            ("heading_gain", self.heading_gain),
            ("gyro_bias_max", self.gyro_bias_max),
            ("fix_position_std_m", self.fix_position_std_m),
            ("accel_noise_density", self.accel_noise_density),
            ("fix_gate_sigma", self.fix_gate_sigma),
            ("heading_gate_rad", self.heading_gate_rad),
            ("fix_timeout_s", self.fix_timeout_s),
            ("position_range_m", self.position_range_m),
            ("gyro_range", self.gyro_range),
            ("accel_range", self.accel_range),
            ("joint_rate_max", self.joint_rate_max),
            ("converged_position_std_m", self.converged_position_std_m),
        ];
        for (field, v) in positive {
            if !v.is_finite() || v <= 0.0 {
                return Err(EstimatorConfigError {
                    field,
                    reason: "must be finite and positive",
                });
            }
        }
        let non_negative: [(&'static str, f32); 8] = [
            ("gyro_bias_gain", self.gyro_bias_gain),
            ("accel_bias_random_walk", self.accel_bias_random_walk),
            ("gyro_noise_density", self.gyro_noise_density),
            ("gyro_bias_random_walk", self.gyro_bias_random_walk),
            ("initial_tilt_std_rad", self.initial_tilt_std_rad),
            ("initial_accel_bias_std", self.initial_accel_bias_std),
            ("initial_gyro_bias_std", self.initial_gyro_bias_std),
            ("fusion_delay_s", self.fusion_delay_s),
        ];
        for (field, v) in non_negative {
            if !v.is_finite() || v < 0.0 {
                return Err(EstimatorConfigError {
                    field,
                    reason: "must be finite and non-negative",
                });
            }
        }
        if self.fusion_delay_s > MAX_FUSION_DELAY_S {
            return Err(EstimatorConfigError {
                field: "fusion_delay_s",
                reason: "at most 0.25 s (the fusion buffer's span at 1 kHz)",
            });
        }
        Ok(())
    }
}

/// How long after the last fused fix the tilt is kept on the gyro alone before the plain
/// accelerometer reference takes over, s. CHOICE: PX4's EKF2_NOAID_TOUT default (5 s), the time
/// EKF2 lets the inertial solution run unaided; over it the gyro alone tilts the estimate by
/// the residual bias times 5 s (0.5 mrad at 1e-4 rad/s), while the accelerometer reference
/// would tilt it towards the apparent vertical of every manoeuvre.
pub const NO_AID_TILT_S: f32 = 5.0;

/// The longest fusion horizon the fixed buffer holds at a 1 kHz control rate, s.
pub const MAX_FUSION_DELAY_S: f32 = 0.25;

#[cfg(test)]
mod tests;

#[cfg(test)]
mod config_tests {
    use super::*;

    #[test]
    fn default_config_is_valid_and_a_bad_field_is_named() {
        assert_eq!(EstimatorConfig::default().validate(), Ok(()));
        let c = EstimatorConfig {
            fix_gate_sigma: f32::NAN,
            ..EstimatorConfig::default()
        };
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, "fix_gate_sigma");
        extern crate std;
        use std::string::ToString;
        assert!(e.to_string().starts_with("estimator.fix_gate_sigma:"));
        let c = EstimatorConfig {
            fusion_delay_s: 1.0,
            ..EstimatorConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "fusion_delay_s");
    }

    #[test]
    fn status_prints_its_flags() {
        extern crate std;
        use std::string::ToString;
        assert_eq!(EstimatorStatus::OK.to_string(), "ok");
        let s = EstimatorStatus::FIX_GATED | EstimatorStatus::DEAD_RECKONING;
        assert_eq!(s.to_string(), "fix-gated|dead-reckoning");
        assert!(s.contains(EstimatorStatus::FIX_GATED) && !s.is_ok());
        let names = [
            "imu-non-finite",
            "imu-out-of-range",
            "imu-missing",
            "fix-non-finite",
            "fix-out-of-range",
            "fix-gated",
            "heading-gated",
            "encoder-non-finite",
            "encoder-out-of-range",
            "encoder-gated",
            "dead-reckoning",
            "not-converged",
            "numeric-reset",
            "invalid-dt",
        ];
        for (i, name) in names.iter().enumerate() {
            assert_eq!(EstimatorStatus(1 << i).to_string(), *name);
        }
    }
}

/// The estimator: [`attitude`], [`position`] and [`joints`] behind one `step`. See the module
/// doc.
#[derive(Debug, Clone)]
pub struct Estimator {
    cfg: EstimatorConfig,
    gains: AttitudeGains,
    pp: PositionParams,
    att: AttitudeFilter,
    pos: PositionFilter,
    joints: JointFilter,
    last_w: [f32; 3],
    last_f: Option<[f32; 3]>,
    last_good: Measurement,
}

impl Estimator {
    /// A new estimator under `cfg` (validated), not yet aligned: the first IMU sample levels it,
    /// the first fix sets position and heading, the first encoder reading the joints.
    pub fn new(cfg: &EstimatorConfig) -> Result<Estimator, EstimatorConfigError> {
        cfg.validate()?;
        Ok(Estimator {
            cfg: *cfg,
            gains: AttitudeGains {
                tilt: cfg.tilt_gain,
                align: cfg.align_tilt_gain,
                heading: cfg.heading_gain,
                bias: cfg.gyro_bias_gain,
                bias_max: cfg.gyro_bias_max,
                gravity: cfg.gravity,
            },
            pp: PositionParams {
                fix_std: cfg.fix_position_std_m,
                accel_noise: cfg.accel_noise_density,
                tilt_walk: libm::sqrtf(
                    (cfg.gravity * cfg.gyro_noise_density) * (cfg.gravity * cfg.gyro_noise_density)
                        + cfg.accel_bias_random_walk * cfg.accel_bias_random_walk,
                ),
                bias_walk: cfg.accel_bias_random_walk,
                drift_walk: cfg.gravity * cfg.gyro_bias_random_walk,
                initial_bc: [
                    libm::sqrtf(
                        (cfg.gravity * cfg.initial_tilt_std_rad)
                            * (cfg.gravity * cfg.initial_tilt_std_rad)
                            + cfg.initial_accel_bias_std * cfg.initial_accel_bias_std,
                    ),
                    cfg.initial_accel_bias_std,
                    cfg.gravity * cfg.initial_gyro_bias_std,
                ],
                gate: cfg.fix_gate_sigma,
                delay: cfg.fusion_delay_s,
                timeout: cfg.fix_timeout_s,
            },
            att: AttitudeFilter::new(cfg.gyro_cutoff_hz),
            pos: PositionFilter::new(),
            joints: JointFilter::new(cfg.joint_rate_cutoff_hz),
            last_w: [0.0; 3],
            last_f: None,
            last_good: Measurement::default(),
        })
    }

    /// Starts from the state `m` (as if aligned on it): attitude, position, velocity and joints
    /// taken as given with the initial uncertainty of [`position::INITIAL_STD`], gyro bias 0.
    /// A non-finite component is taken as 0.
    pub fn initialise(&mut self, m: &Measurement) {
        let mut m = *m;
        for v in m
            .attitude
            .iter_mut()
            .chain(&mut m.attitude_rate)
            .chain(&mut m.position)
            .chain(&mut m.velocity)
            .chain(&mut m.joint)
            .chain(&mut m.joint_rate)
        {
            if !v.is_finite() {
                *v = 0.0;
            }
        }
        self.att.initialise(&m.attitude);
        self.pos
            .initialise(&self.pp, &m.position, &m.velocity, m.attitude[2]);
        self.joints.initialise(&m.joint, &m.joint_rate);
        self.last_good = m;
    }

    /// The position filter.
    pub fn position_filter(&self) -> &PositionFilter {
        &self.pos
    }

    /// The settings.
    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }

    /// The gyro-bias estimate, rad/s.
    pub fn gyro_bias(&self) -> [f32; 3] {
        self.att.gyro_bias()
    }

    /// The inertial acceleration-error estimate `b` of the position filter, m/s^2.
    pub fn acceleration_bias(&self) -> [f32; 3] {
        self.pos.bias()
    }

    /// One control step of `dt` s with what the sensors delivered. Never panics; the output is
    /// finite whatever the input.
    pub fn step(&mut self, dt: f32, frame: &SensorFrame) -> Estimate {
        let mut st = EstimatorStatus::OK;
        if !(dt > 0.0 && dt <= 0.1) {
            st.insert(EstimatorStatus::INVALID_DT);
            st.insert(self.condition_flags());
            return Estimate {
                measurement: self.last_good,
                status: st,
            };
        }
        // IMU: check, or propagate with the last good sample.
        match frame.imu {
            None => st.insert(EstimatorStatus::IMU_MISSING),
            Some(s) => {
                let all = s.gyro.iter().chain(&s.accel);
                if !all.clone().all(|v| v.is_finite()) {
                    st.insert(EstimatorStatus::IMU_NON_FINITE);
                } else if s.gyro.iter().any(|v| v.abs() > self.cfg.gyro_range)
                    || s.accel.iter().any(|v| v.abs() > self.cfg.accel_range)
                {
                    st.insert(EstimatorStatus::IMU_OUT_OF_RANGE);
                } else {
                    self.last_w = s.gyro;
                    self.last_f = Some(s.accel);
                }
            }
        }
        let w = self.last_w;
        let f = self.last_f;
        // The tilt stays with the position filter's hand-overs (gyro only in between) for
        // NO_AID_TILT_S after the last fused fix, then falls back to the accelerometer.
        let aided = self.pos.initialised() && self.pos.since_fused() <= NO_AID_TILT_S;
        let was_aligned = self.att.aligned();
        self.att.step(&self.gains, dt, &w, f.as_ref(), aided);
        if self.att.aligned() && !was_aligned {
            // Realigned: what the position filter learnt of the tilt while misaligned is void.
            self.pos.forget_tilt(&self.pp);
        }
        // Inertial acceleration a_n = R f - g e_z (0 until the first good sample).
        let r = attitude::rotation(&self.att.quaternion());
        let a_n = match f {
            Some(f) => {
                let mut a = attitude::rotate(&r, &f);
                a[2] -= self.cfg.gravity;
                a
            }
            None => [0.0; 3],
        };
        let psi_now = attitude::yaw_of(&r);
        self.pos.predict(&self.pp, dt, &a_n, psi_now);
        if let Some(fix) = frame.fix {
            let yaw_ok = fix.yaw.is_none_or(|y| y.is_finite());
            if !(fix.position.iter().all(|v| v.is_finite()) && fix.age_s.is_finite() && yaw_ok) {
                st.insert(EstimatorStatus::FIX_NON_FINITE);
            } else if fix
                .position
                .iter()
                .any(|v| v.abs() > self.cfg.position_range_m)
                || fix
                    .yaw
                    .is_some_and(|y| y.abs() > 2.0 * core::f32::consts::PI)
                || !self.pos.add_fix(&fix.position, fix.yaw, fix.age_s)
            {
                st.insert(EstimatorStatus::FIX_OUT_OF_RANGE);
            }
        }
        let rep = self.pos.fuse_due(&self.pp);
        if let Some((b, c)) = rep.handover {
            self.att.hand_over(&self.gains, &b, &c);
        }
        if rep.gated {
            st.insert(EstimatorStatus::FIX_GATED);
        }
        if let Some((psi_fix, psi_then)) = rep.heading {
            let fused = self.att.fuse_heading(
                &self.gains,
                psi_fix,
                psi_then,
                self.cfg.heading_gate_rad,
                self.cfg.fix_timeout_s,
            );
            if fused.is_none() {
                st.insert(EstimatorStatus::HEADING_GATED);
            }
        }
        let enc = frame.encoders.map(|e| e.joint);
        match self.joints.step(dt, enc.as_ref(), self.cfg.joint_rate_max) {
            Ok(()) => {}
            Err(EncoderReject::NonFinite) => st.insert(EstimatorStatus::ENCODER_NON_FINITE),
            Err(EncoderReject::OutOfRange) => st.insert(EstimatorStatus::ENCODER_OUT_OF_RANGE),
            Err(EncoderReject::Gated) => st.insert(EstimatorStatus::ENCODER_GATED),
        }
        if !(self.att.is_finite() && self.pos.is_finite() && self.joints.is_finite()) {
            // Should not happen (every input is checked); restart the part that broke.
            log::error!("estimator: non-finite state, reset");
            st.insert(EstimatorStatus::NUMERIC_RESET);
            if !self.att.is_finite() {
                self.att.reset(self.cfg.gyro_cutoff_hz);
            }
            if !self.pos.is_finite() {
                self.pos.reset();
            }
            if !self.joints.is_finite() {
                self.joints = JointFilter::new(self.cfg.joint_rate_cutoff_hz);
            }
        }
        let (attitude, attitude_rate) = self.att.output();
        let (position, velocity) = self.pos.output();
        let (joint, joint_rate) = self.joints.output();
        let m = Measurement {
            attitude,
            attitude_rate,
            position,
            velocity,
            joint,
            joint_rate,
        };
        if m.is_finite() {
            self.last_good = m;
        } else {
            st.insert(EstimatorStatus::NUMERIC_RESET);
        }
        st.insert(self.condition_flags());
        Estimate {
            measurement: self.last_good,
            status: st,
        }
    }

    /// `DEAD_RECKONING` and `NOT_CONVERGED` as they stand.
    fn condition_flags(&self) -> EstimatorStatus {
        let mut st = EstimatorStatus::OK;
        if self.pos.initialised() && !self.pos.aided(&self.pp) {
            st.insert(EstimatorStatus::DEAD_RECKONING);
        }
        if !self.att.aligned()
            || !self.att.heading_set()
            || !self.pos.initialised()
            || self.pos.position_std() > self.cfg.converged_position_std_m
        {
            st.insert(EstimatorStatus::NOT_CONVERGED);
        }
        st
    }
}
