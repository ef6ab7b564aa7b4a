//! The processor-in-the-loop link: what the simulator (`mmuav-sim run --pil`) and the PIL
//! firmware (`src/bin/pil.rs`) exchange over the emulated UART, as MAVLink 2 frames of the common
//! dialect. Shared by both sides through `#[path]` (as `trajectory.rs`); no `std`, no `alloc`.
//!
//! Every value the core computes with travels as the `f32` it is (MAVLink floats are IEEE 754
//! little-endian on the wire), so the firmware steps on the very bits the host controller would
//! and PIL equals the host run bit for bit. Counters and flags travel as exact integer `f32`s
//! (below 2^24; -1 = none). docs/mavlink.md ("Processor in the loop") lists the frames:
//!
//! | direction | message | carries |
//! |---|---|---|
//! | fw -> host | PIL `PIL_HELLO` ([`ID_HELLO`]) | the firmware is up, its UART enabled |
//! | host -> fw | `PARAM_SET` (one per parameter that differs from the default) | the controller's configuration, bit-exact `param_value` |
//! | host -> fw | PIL `PIL_INIT` ([`ID_INIT`]) | variant, parameter count, configuration hash |
//! | fw -> host | PIL `PIL_READY` ([`ID_READY`]) | accepted or why not, the firmware's hash, SysTick calibration |
//! | host -> fw | PIL `PIL_IN` ([`ID_IN`]), step | `dt`, [`Measurement`], [`Reference`], rotor effectiveness, flags (reset) |
//! | fw -> host | `HIL_ACTUATOR_CONTROLS`, `time_usec` = step | rotor forces, arm torques, `U1..U4`, `U5, U6`, `phi_d, theta_d` (16 controls, physical units, not normalised) |
//! | fw -> host | PIL `PIL_OUT` ([`ID_OUT`]), step | the command's diagnostics and status, link flags, the step's instruction count, frame errors, the rotor monitor's decision |
//! | host -> fw | PIL `PIL_END` ([`ID_END`]) | end of run |
//! | fw -> host | PIL `PIL_STATS` ([`ID_STATS`]) | stack high-water marks (set-up, flight), link counters, `size_of::<Controller>()` |
//!
//! A "PIL" frame is a `V2_EXTENSION` (MAVLink's container for protocol extensions) with
//! `message_type` [`MESSAGE_TYPE`] (a local experiment): the kind, the step and up to [`WORDS`]
//! `f32` words ([`frame`]).
//!
//! PX4's HITL sends `HIL_SENSOR` (raw IMU) or `HIL_STATE_QUATERNION` (attitude as a quaternion,
//! position in 1e-7 deg and mm, velocity in cm/s as integers) to the flight computer: neither
//! carries our Euler-angle state bit-exactly nor the arm's joints, nor the reference the
//! controller tracks (here the reference generator runs on the host, the vehicle's flight plan),
//! so the inputs go in a PIL frame instead. (`DEBUG_FLOAT_ARRAY` would do too, but its `data`
//! is a MAVLink 2 extension field, and the `mavlink` crate's `mav2-message-extensions` feature
//! pulls its code generator into the firmware's dependencies, which does not build for
//! `thumbv7em-none-eabihf`.) `HIL_ACTUATOR_CONTROLS` carries the
//! command as PX4's does (with the lockstep flag), in physical units.
use mavlink::dialects::common::{
    HilActuatorControlsFlags, HilSensorUpdatedFlags, MavModeFlag, HIL_ACTUATOR_CONTROLS_DATA,
    HIL_SENSOR_DATA, V2_EXTENSION_DATA,
};
use mmuav_core::estimation::{
    EncoderSample, Estimate, EstimatorConfig, EstimatorStatus, ImuSample, PositionFix,
};
use mmuav_core::fault::rotor_monitor::RotorDetection;
use mmuav_core::params::{ControllerConfig, PARAMS};
use mmuav_core::signals::{Command, Diagnostics, Measurement, Reference, Status};

#[allow(dead_code)]
#[path = "trajectory.rs"]
mod trajectory;
pub use trajectory::{
    measurement_from_words, measurement_words, reference_from_words, reference_words,
    MEASUREMENT_WORDS, REFERENCE_WORDS,
};

/// MAVLink system id of the simulator.
pub const HOST_SYSTEM: u8 = 200;
/// MAVLink system id of the flight computer (firmware).
pub const FW_SYSTEM: u8 = 1;
/// MAVLink component id of both (`MAV_COMP_ID_AUTOPILOT1`).
pub const COMPONENT: u8 = 1;

/// Kind of `PIL_HELLO`: the firmware is up and listening (QEMU's UART model drops nothing, but
/// bytes that arrive before the receiver is enabled wait in the socket until the first read,
/// so the host sends nothing before this frame).
pub const ID_HELLO: u8 = 7;
/// Kind of `PIL_INIT`.
pub const ID_INIT: u8 = 1;
/// Kind of `PIL_READY`.
pub const ID_READY: u8 = 2;
/// Kind of `PIL_IN`.
pub const ID_IN: u8 = 3;
/// Kind of `PIL_OUT`.
pub const ID_OUT: u8 = 4;
/// Kind of `PIL_END`.
pub const ID_END: u8 = 5;
/// Kind of `PIL_STATS`.
pub const ID_STATS: u8 = 6;

/// `PIL_IN` flag: reset the controller before this step (arming again).
pub const IN_RESET: u32 = 1;
/// `PIL_IN` flag: the simulation told the controller new rotor effectiveness (the frame's six
/// words): apply it before this step. Without it the words are ignored, so the firmware's own
/// rotor monitor keeps what it decided.
pub const IN_EFFECTIVENESS: u32 = 2;
/// `PIL_OUT` flag: this reply holds the last good command: the frame received was corrupt.
pub const OUT_HELD: u32 = 1;
/// `PIL_OUT` flag (with [`OUT_HELD`]): no frame came within the firmware's timeout (`PIL_INIT`
/// word 4, microseconds of the emulated clock) after its last reply.
pub const OUT_TIMEOUT: u32 = 4;

/// `PIL_READY` error codes.
pub const READY_OK: u32 = 0;
/// The variant index is not one of `Variant::ALL`.
pub const READY_BAD_VARIANT: u32 = 1;
/// A parameter was rejected (unknown name, out of range, or a relation failed).
pub const READY_BAD_PARAM: u32 = 2;
/// The controller could not be built from the configuration.
pub const READY_BAD_CONFIG: u32 = 3;
/// Fewer or more `PARAM_SET` frames arrived than `PIL_INIT` announced.
pub const READY_PARAM_COUNT: u32 = 4;
/// More parameters than the firmware's table holds.
pub const READY_TOO_MANY: u32 = 5;

/// Words of `PIL_IN`: dt, measurement, reference, effectiveness, flags.
pub const IN_WORDS: usize = 1 + MEASUREMENT_WORDS + REFERENCE_WORDS + 6 + 1;

/// `V2_EXTENSION.message_type` of every PIL frame: a local experiment (above 32767, not
/// registered with MAVLink), 0x8000 + 19 for issue 19.
pub const MESSAGE_TYPE: u16 = 0x8013;
/// Words a PIL frame holds: `(249 - 9) / 4`.
pub const WORDS: usize = 60;

/// A decoded PIL frame: its kind (`ID_*`), step and words.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// `ID_INIT` ... `ID_STATS`.
    pub kind: u8,
    /// The step it belongs to (0 outside the steps).
    pub step: u64,
    /// Its words (zero past what the kind uses).
    pub data: [f32; WORDS],
}

/// A `V2_EXTENSION` PIL frame: payload byte 0 the kind, bytes 1..9 the step (u64 LE), then
/// `f32` words (LE). Trailing zero bytes may be cut by MAVLink 2's truncation; the reader pads
/// them back.
pub fn frame(kind: u8, step: u64, words: &[f32]) -> V2_EXTENSION_DATA {
    let mut payload = [0u8; 249];
    payload[0] = kind;
    payload[1..9].copy_from_slice(&step.to_le_bytes());
    for (dst, w) in payload[9..].chunks_exact_mut(4).zip(words) {
        dst.copy_from_slice(&w.to_le_bytes());
    }
    V2_EXTENSION_DATA {
        target_network: 0,
        target_system: 0,
        target_component: 0,
        message_type: MESSAGE_TYPE,
        payload,
    }
}

/// Inverse of [`frame`] (`None`: another `message_type`).
pub fn parse_frame(m: &V2_EXTENSION_DATA) -> Option<Frame> {
    if m.message_type != MESSAGE_TYPE {
        return None;
    }
    let p = &m.payload;
    let mut st = [0u8; 8];
    st.copy_from_slice(p.get(1..9)?);
    let mut data = [0.0f32; WORDS];
    for (d, c) in data.iter_mut().zip(p.get(9..)?.chunks_exact(4)) {
        *d = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    }
    Some(Frame {
        kind: p[0],
        step: u64::from_le_bytes(st),
        data,
    })
}

/// An exact integer as `f32` (counters below 2^24).
pub fn int(v: u32) -> f32 {
    v as f32
}

/// The integer a word carries, if it is one in range (`None` for -1, NaN, fractions).
pub fn as_int(w: f32) -> Option<u32> {
    if (0.0..16_777_216.0).contains(&w) && w == (w as u32) as f32 {
        Some(w as u32)
    } else {
        None
    }
}

/// FNV-1a (32 bit) over the bits of every parameter of [`PARAMS`] in table order: the same
/// number on both sides when the configurations agree parameter by parameter.
pub fn config_hash(cfg: &ControllerConfig) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for p in PARAMS {
        let bits = cfg.get_param(p.name).map_or(u32::MAX, f32::to_bits);
        for b in bits.to_le_bytes() {
            h ^= u32::from(b);
            h = h.wrapping_mul(0x0100_0193);
        }
    }
    h
}

/// The hash as two exact 16-bit words.
pub fn hash_words(h: u32) -> [f32; 2] {
    [int(h & 0xFFFF), int(h >> 16)]
}

/// Inverse of [`hash_words`].
pub fn hash_from_words(w: [f32; 2]) -> Option<u32> {
    Some(as_int(w[0])? | (as_int(w[1])? << 16))
}

/// The parameters of `cfg` whose bits differ from the default's, in [`PARAMS`] order: what the
/// host sends as `PARAM_SET`.
pub fn changed_params(cfg: &ControllerConfig) -> impl Iterator<Item = (&'static str, f32)> + '_ {
    let d = ControllerConfig::default();
    PARAMS.iter().filter_map(move |p| {
        let v = cfg.get_param(p.name)?;
        let dv = d.get_param(p.name)?;
        (v.to_bits() != dv.to_bits()).then_some((p.name, v))
    })
}

/// The default configuration with `params` set, in as many passes as the relations between
/// parameters need (a value may be accepted only after another has changed). Err: the name
/// of a parameter no pass accepted.
pub fn apply_params<'a>(
    params: impl Iterator<Item = (&'a str, f32)> + Clone,
) -> Result<ControllerConfig, &'a str> {
    let mut cfg = ControllerConfig::default();
    let n = params.clone().count();
    let mut done: u128 = 0;
    for _pass in 0..=n.min(127) {
        let mut progress = false;
        for (i, (name, v)) in params.clone().enumerate().take(128) {
            if done & (1 << i) == 0 && cfg.set_param(name, v).is_ok() {
                done |= 1 << i;
                progress = true;
            }
        }
        if !progress {
            break;
        }
    }
    for (i, (name, _)) in params.enumerate() {
        if i >= 128 || done & (1 << i) == 0 {
            return Err(name);
        }
    }
    Ok(cfg)
}

/// What the firmware gets each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepIn {
    /// Step index (`time_usec` of the frame).
    pub step: u64,
    /// Control period, s.
    pub dt: f32,
    /// The measurement.
    pub measurement: Measurement,
    /// The reference.
    pub reference: Reference,
    /// Rotor effectiveness the simulation told the controller (applied with
    /// [`IN_EFFECTIVENESS`]).
    pub effectiveness: [f32; 6],
    /// [`IN_RESET`], [`IN_EFFECTIVENESS`].
    pub flags: u32,
}

/// `PIL_IN` of one step.
///
/// Words: `dt`, flags, the measurement, the reference, then the effectiveness, zero unless
/// [`IN_EFFECTIVENESS`] is set: last, so MAVLink 2's truncation of trailing zero bytes drops
/// its 24 bytes from the usual frame (each byte in costs a trip through QEMU's main loop).
pub fn step_in(s: &StepIn) -> V2_EXTENSION_DATA {
    let mut w = [0.0f32; IN_WORDS];
    w[0] = s.dt;
    w[1] = int(s.flags);
    w[2..2 + MEASUREMENT_WORDS].copy_from_slice(&measurement_words(&s.measurement));
    let r0 = 2 + MEASUREMENT_WORDS;
    w[r0..r0 + REFERENCE_WORDS].copy_from_slice(&reference_words(&s.reference));
    let e0 = r0 + REFERENCE_WORDS;
    if s.flags & IN_EFFECTIVENESS != 0 {
        w[e0..e0 + 6].copy_from_slice(&s.effectiveness);
    }
    frame(ID_IN, s.step, &w)
}

/// Inverse of [`step_in`] (`None`: not a `PIL_IN`).
pub fn parse_step_in(m: &Frame) -> Option<StepIn> {
    if m.kind != ID_IN {
        return None;
    }
    let w = &m.data;
    let flags = as_int(*w.get(1)?)?;
    let mut mw = [0.0; MEASUREMENT_WORDS];
    mw.copy_from_slice(w.get(2..2 + MEASUREMENT_WORDS)?);
    let r0 = 2 + MEASUREMENT_WORDS;
    let mut rw = [0.0; REFERENCE_WORDS];
    rw.copy_from_slice(w.get(r0..r0 + REFERENCE_WORDS)?);
    let e0 = r0 + REFERENCE_WORDS;
    let mut e = [0.0; 6];
    e.copy_from_slice(w.get(e0..e0 + 6)?);
    Some(StepIn {
        step: m.step,
        dt: w[0],
        measurement: measurement_from_words(&mw),
        reference: reference_from_words(&rw),
        effectiveness: e,
        flags,
    })
}

/// What the firmware reports about a step besides the command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// [`OUT_HELD`].
    pub flags: u32,
    /// Instructions of this step's `Controller::step` (0 when held).
    pub instructions: u32,
    /// Corrupt frames seen so far.
    pub frame_errors: u32,
    /// The last step computed (`None` before the first).
    pub last_good: Option<u32>,
    /// The rotor monitor's last decision.
    pub detection: Option<RotorDetection>,
    /// With real sensors: the estimate the controller read and the estimator's instructions
    /// ([`OUT_ESTIMATE`]).
    pub estimate: Option<(Estimate, u32)>,
}

/// `HIL_ACTUATOR_CONTROLS` and `PIL_OUT` of a command.
pub fn step_out(
    step: u64,
    c: &Command,
    rep: &StepReport,
) -> (HIL_ACTUATOR_CONTROLS_DATA, V2_EXTENSION_DATA) {
    let mut controls = [0.0f32; 16];
    controls[0..6].copy_from_slice(&c.rotor_forces);
    controls[6..8].copy_from_slice(&c.tau);
    controls[8..12].copy_from_slice(&c.u);
    controls[12..14].copy_from_slice(&c.u_virtual);
    controls[14..16].copy_from_slice(&c.attitude_ref);
    let hil = HIL_ACTUATOR_CONTROLS_DATA {
        time_usec: step,
        flags: HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
        controls,
        mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED | MavModeFlag::MAV_MODE_FLAG_HIL_ENABLED,
    };
    let d = &c.diag;
    let mut w = [0.0f32; 53];
    w[0..8].copy_from_slice(&d.sliding);
    w[8..16].copy_from_slice(&d.disturbance_estimate);
    w[16..22].copy_from_slice(&d.g_hat);
    w[22..26].copy_from_slice(&d.unallocated);
    w[26] = int(u32::from(c.status.0));
    w[27] = int(rep.flags);
    w[28] = int(rep.instructions);
    w[29] = int(rep.frame_errors);
    w[30] = rep.last_good.map_or(-1.0, int);
    match rep.detection {
        Some(det) => {
            w[31] = int(det.rotor as u32);
            w[32] = det.effectiveness;
            w[33] = det.at_s;
            w[34] = det.onset_s;
        }
        None => w[31] = -1.0,
    }
    if let Some((e, n)) = &rep.estimate {
        w[27] = int(rep.flags | OUT_ESTIMATE);
        w[35..51].copy_from_slice(&measurement_words(&e.measurement));
        w[51] = int(e.status.bits());
        w[52] = int(*n);
    }
    (hil, frame(ID_OUT, step, &w))
}

/// Inverse of [`step_out`] (`None`: a malformed pair).
pub fn parse_step_out(
    hil: &HIL_ACTUATOR_CONTROLS_DATA,
    out: &Frame,
) -> Option<(Command, StepReport)> {
    if out.kind != ID_OUT || out.step != hil.time_usec {
        return None;
    }
    let k = &hil.controls;
    let w = &out.data;
    let arr = |a: usize| {
        let mut x = [0.0f32; 8];
        x.copy_from_slice(&w[a..a + 8]);
        x
    };
    let mut g_hat = [0.0; 6];
    g_hat.copy_from_slice(&w[16..22]);
    let mut unallocated = [0.0; 4];
    unallocated.copy_from_slice(&w[22..26]);
    let status = as_int(w[26]).filter(|s| *s <= u32::from(u16::MAX))? as u16;
    let c = Command {
        u: [k[8], k[9], k[10], k[11]],
        u_virtual: [k[12], k[13]],
        tau: [k[6], k[7]],
        rotor_forces: [k[0], k[1], k[2], k[3], k[4], k[5]],
        attitude_ref: [k[14], k[15]],
        status: Status(status),
        diag: Diagnostics {
            sliding: arr(0),
            disturbance_estimate: arr(8),
            g_hat,
            unallocated,
        },
    };
    let detection = match as_int(w[31]) {
        Some(r) if r < 6 => Some(RotorDetection {
            rotor: r as usize,
            effectiveness: w[32],
            at_s: w[33],
            onset_s: w[34],
        }),
        _ => None,
    };
    let flags = as_int(w[27])?;
    let estimate = if flags & OUT_ESTIMATE != 0 {
        let mut mw = [0.0f32; MEASUREMENT_WORDS];
        mw.copy_from_slice(&w[35..51]);
        Some((
            Estimate {
                measurement: measurement_from_words(&mw),
                status: EstimatorStatus::from_bits_retain(as_int(w[51])?),
            },
            as_int(w[52])?,
        ))
    } else {
        None
    };
    let rep = StepReport {
        flags: flags & !OUT_ESTIMATE,
        estimate,
        instructions: as_int(w[28])?,
        frame_errors: as_int(w[29])?,
        last_good: as_int(w[30]),
        detection,
    };
    Some((c, rep))
}

// ---- The estimator on the firmware (`[sensors] model = "real"`) ----

/// Kind of `PIL_EST_INIT` (host -> fw, before `PIL_INIT`): the estimator's configuration
/// ([`ESTIMATOR_CONFIG_WORDS`] words, [`estimator_config_words`]) and the state it starts
/// aligned on ([`MEASUREMENT_WORDS`] words). Without it the firmware runs no estimator and
/// expects `PIL_IN` steps.
pub const ID_EST_INIT: u8 = 8;
/// Kind of `PIL_SENS` (host -> fw, a step with real sensors, after the step's `HIL_SENSOR`):
/// `dt`, the reference, rotor effectiveness, flags ([`IN_RESET`], [`IN_EFFECTIVENESS`],
/// [`IN_ARMED`], [`IN_FIX`], [`IN_YAW`], [`IN_ENCODERS`]), the position fix (x, y, z, yaw,
/// age) and the encoders (q1, q2): [`sens_in`].
pub const ID_SENS: u8 = 9;
/// `PIL_SENS` flag: the vehicle is armed: step the controller on the estimate (disarmed, only
/// the estimator runs and the reply's command is the controller's safe command).
pub const IN_ARMED: u32 = 4;
/// `PIL_SENS` flag: a position fix arrived this step.
pub const IN_FIX: u32 = 8;
/// `PIL_SENS` flag: the fix has a heading.
pub const IN_YAW: u32 = 16;
/// `PIL_SENS` flag: the encoders delivered a sample.
pub const IN_ENCODERS: u32 = 32;
/// `PIL_OUT` flag: the reply carries the estimate (words 35..51) and the estimator's
/// instruction count (word 52).
pub const OUT_ESTIMATE: u32 = 2;
/// `PIL_READY` error code: the estimator's configuration was rejected.
pub const READY_BAD_ESTIMATOR: u32 = 6;
/// Words of [`estimator_config_words`].
pub const ESTIMATOR_CONFIG_WORDS: usize = 25;

/// Every field of `c`, in declaration order.
pub fn estimator_config_words(c: &EstimatorConfig) -> [f32; ESTIMATOR_CONFIG_WORDS] {
    [
        c.gravity,
        c.gyro_cutoff_hz,
        c.joint_rate_cutoff_hz,
        c.tilt_gain,
        c.align_tilt_gain,
        c.heading_gain,
        c.gyro_bias_gain,
        c.gyro_bias_max,
        c.fix_position_std_m,
        c.accel_noise_density,
        c.accel_bias_random_walk,
        c.gyro_noise_density,
        c.gyro_bias_random_walk,
        c.initial_tilt_std_rad,
        c.initial_accel_bias_std,
        c.initial_gyro_bias_std,
        c.fix_gate_sigma,
        c.heading_gate_rad,
        c.fusion_delay_s,
        c.fix_timeout_s,
        c.position_range_m,
        c.gyro_range,
        c.accel_range,
        c.joint_rate_max,
        c.converged_position_std_m,
    ]
}

/// Inverse of [`estimator_config_words`] (a struct literal: a new field fails to compile here).
pub fn estimator_config_from_words(w: &[f32; ESTIMATOR_CONFIG_WORDS]) -> EstimatorConfig {
    EstimatorConfig {
        gravity: w[0],
        gyro_cutoff_hz: w[1],
        joint_rate_cutoff_hz: w[2],
        tilt_gain: w[3],
        align_tilt_gain: w[4],
        heading_gain: w[5],
        gyro_bias_gain: w[6],
        gyro_bias_max: w[7],
        fix_position_std_m: w[8],
        accel_noise_density: w[9],
        accel_bias_random_walk: w[10],
        gyro_noise_density: w[11],
        gyro_bias_random_walk: w[12],
        initial_tilt_std_rad: w[13],
        initial_accel_bias_std: w[14],
        initial_gyro_bias_std: w[15],
        fix_gate_sigma: w[16],
        heading_gate_rad: w[17],
        fusion_delay_s: w[18],
        fix_timeout_s: w[19],
        position_range_m: w[20],
        gyro_range: w[21],
        accel_range: w[22],
        joint_rate_max: w[23],
        converged_position_std_m: w[24],
    }
}

/// `PIL_EST_INIT` of the estimator `cfg` aligned on `m`.
pub fn est_init(cfg: &EstimatorConfig, m: &Measurement) -> V2_EXTENSION_DATA {
    let mut w = [0.0f32; ESTIMATOR_CONFIG_WORDS + MEASUREMENT_WORDS];
    w[..ESTIMATOR_CONFIG_WORDS].copy_from_slice(&estimator_config_words(cfg));
    w[ESTIMATOR_CONFIG_WORDS..].copy_from_slice(&measurement_words(m));
    frame(ID_EST_INIT, 0, &w)
}

/// Inverse of [`est_init`].
pub fn parse_est_init(m: &Frame) -> Option<(EstimatorConfig, Measurement)> {
    if m.kind != ID_EST_INIT {
        return None;
    }
    let mut c = [0.0f32; ESTIMATOR_CONFIG_WORDS];
    c.copy_from_slice(m.data.get(..ESTIMATOR_CONFIG_WORDS)?);
    let mut mw = [0.0f32; MEASUREMENT_WORDS];
    mw.copy_from_slice(
        m.data
            .get(ESTIMATOR_CONFIG_WORDS..ESTIMATOR_CONFIG_WORDS + MEASUREMENT_WORDS)?,
    );
    Some((estimator_config_from_words(&c), measurement_from_words(&mw)))
}

/// `HIL_SENSOR` of one IMU sample (PX4 HITL's message): `time_usec` = step, accelerometer and
/// gyro in PX4's body frame FRD (forward, right, down), our FLU body frame with y and z negated
/// (exact in `f32`); `fields_updated` the six IMU bits, none (all zero) when the IMU delivered
/// nothing. Magnetometer, pressures and temperature are not simulated (0).
#[allow(clippy::needless_update)]
pub fn hil_sensor(step: u64, imu: Option<&ImuSample>) -> HIL_SENSOR_DATA {
    let (a, g, f) = match imu {
        Some(s) => (s.accel, s.gyro, IMU_FIELDS),
        None => ([0.0; 3], [0.0; 3], 0),
    };
    HIL_SENSOR_DATA {
        time_usec: step,
        xacc: a[0],
        yacc: -a[1],
        zacc: -a[2],
        xgyro: g[0],
        ygyro: -g[1],
        zgyro: -g[2],
        xmag: 0.0,
        ymag: 0.0,
        zmag: 0.0,
        abs_pressure: 0.0,
        diff_pressure: 0.0,
        pressure_alt: 0.0,
        temperature: 0.0,
        fields_updated: HilSensorUpdatedFlags::from_bits_truncate(f),
        // The host builds `mavlink` with MAVLink 2 extension fields (`id`, the IMU instance:
        // 0), the firmware without.
        ..HIL_SENSOR_DATA::default()
    }
}

/// `fields_updated` of an IMU sample: x/y/z accelerometer and gyro.
const IMU_FIELDS: u32 = 0b11_1111;

/// Inverse of [`hil_sensor`]: the step and the sample (`None`: not all six IMU fields).
pub fn parse_hil_sensor(h: &HIL_SENSOR_DATA) -> (u64, Option<ImuSample>) {
    let s = (h.fields_updated.bits() & IMU_FIELDS == IMU_FIELDS).then_some(ImuSample {
        accel: [h.xacc, -h.yacc, -h.zacc],
        gyro: [h.xgyro, -h.ygyro, -h.zgyro],
    });
    (h.time_usec, s)
}

/// What the firmware gets each step with real sensors besides the IMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensIn {
    /// Step index.
    pub step: u64,
    /// Control period, s.
    pub dt: f32,
    /// The reference.
    pub reference: Reference,
    /// Rotor effectiveness (applied with [`IN_EFFECTIVENESS`]).
    pub effectiveness: [f32; 6],
    /// [`IN_RESET`], [`IN_EFFECTIVENESS`], [`IN_ARMED`] (the sensor flags are set by
    /// [`sens_in`] from `fix` and `encoders`).
    pub flags: u32,
    /// The position fix of this step.
    pub fix: Option<PositionFix>,
    /// The encoders' reading of this step.
    pub encoders: Option<EncoderSample>,
}

/// Words of `PIL_SENS`.
pub const SENS_WORDS: usize = 1 + REFERENCE_WORDS + 6 + 1 + 5 + 2;

/// `PIL_SENS` of one step.
pub fn sens_in(s: &SensIn) -> V2_EXTENSION_DATA {
    let mut w = [0.0f32; SENS_WORDS];
    w[0] = s.dt;
    w[2..2 + REFERENCE_WORDS].copy_from_slice(&reference_words(&s.reference));
    let mut flags = s.flags & (IN_RESET | IN_EFFECTIVENESS | IN_ARMED);
    let f0 = 2 + REFERENCE_WORDS;
    // The effectiveness last, zero unless told (truncated off the wire, as in `step_in`).
    let e0 = f0 + 7;
    if flags & IN_EFFECTIVENESS != 0 {
        w[e0..e0 + 6].copy_from_slice(&s.effectiveness);
    }
    if let Some(f) = s.fix {
        flags |= IN_FIX;
        w[f0..f0 + 3].copy_from_slice(&f.position);
        if let Some(y) = f.yaw {
            flags |= IN_YAW;
            w[f0 + 3] = y;
        }
        w[f0 + 4] = f.age_s;
    }
    if let Some(e) = s.encoders {
        flags |= IN_ENCODERS;
        w[f0 + 5..f0 + 7].copy_from_slice(&e.joint);
    }
    w[1] = int(flags);
    frame(ID_SENS, s.step, &w)
}

/// Inverse of [`sens_in`] (`None`: not a `PIL_SENS`).
pub fn parse_sens_in(m: &Frame) -> Option<SensIn> {
    if m.kind != ID_SENS {
        return None;
    }
    let w = m.data.get(..SENS_WORDS)?;
    let mut rw = [0.0; REFERENCE_WORDS];
    rw.copy_from_slice(w.get(2..2 + REFERENCE_WORDS)?);
    let flags = as_int(*w.get(1)?)?;
    let f0 = 2 + REFERENCE_WORDS;
    let e0 = f0 + 7;
    let mut e = [0.0; 6];
    e.copy_from_slice(w.get(e0..e0 + 6)?);
    let fix = (flags & IN_FIX != 0).then(|| PositionFix {
        position: [w[f0], w[f0 + 1], w[f0 + 2]],
        yaw: (flags & IN_YAW != 0).then_some(w[f0 + 3]),
        age_s: w[f0 + 4],
    });
    let encoders = (flags & IN_ENCODERS != 0).then(|| EncoderSample {
        joint: [w[f0 + 5], w[f0 + 6]],
    });
    Some(SensIn {
        step: m.step,
        dt: w[0],
        reference: reference_from_words(&rw),
        effectiveness: e,
        flags,
        fix,
        encoders,
    })
}
