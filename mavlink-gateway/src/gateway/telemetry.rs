//! Telemetry: the periodic streams (HEARTBEAT ... NAMED_VALUE_FLOAT), on-request messages
//! (REQUEST_MESSAGE, SET_MESSAGE_INTERVAL, AUTOPILOT_VERSION), and STATUSTEXT on controller
//! fault flags.

use std::time::Duration;

use mavlink::dialects::common::*;
use mavlink::MavHeader;

use mmuav_core::signals::Status;

use super::{Gateway, Mode};
use crate::frames;
use crate::streams::Stream;
use crate::vehicle::{RotorFailure, Vehicle, VehicleState};

/// Standard gravity g_0 (ISO 80000-3), m/s^2: 1 mG = g_0 / 1000.
const STANDARD_GRAVITY: f32 = 9.80665;

/// The gateway's own version, in AUTOPILOT_VERSION.
const VERSION: (u32, u32, u32) = (0, 1, 0);

/// Controller status flags reported by STATUSTEXT when they change (the fault-like ones; the
/// frequent TILT_LIMITED, ALLOCATION_SATURATED, GAIN_GUARDED and ADAPTATION_FROZEN only go out
/// in the `status` and `sat` NAMED_VALUE_FLOATs).
pub const REPORTED_STATUS: [(Status, &str); 9] = [
    (Status::INVALID_MEASUREMENT, "INVALID_MEASUREMENT"),
    (Status::INVALID_REFERENCE, "INVALID_REFERENCE"),
    (Status::INVALID_DT, "INVALID_DT"),
    (Status::FUZZY_DEGENERATE, "FUZZY_DEGENERATE"),
    (Status::ROTOR_FAILED, "ROTOR_FAILED"),
    (Status::NUMERIC_FAULT, "NUMERIC_FAULT"),
    // short, so that all four fit one STATUSTEXT
    (Status::ROTOR_FAULT_DETECTED, "DETECTED"),
    (Status::YAW_RELAXED, "YAW_FREE"),
    (Status::HOVER_INFEASIBLE, "NO_HOVER"),
];

impl Gateway {
    /// STATUSTEXT when the fault-like controller flags change (at most once a second).
    pub(super) fn report_status(&mut self, status: u16, now: Duration) {
        let mask = REPORTED_STATUS.iter().fold(0u16, |m, (s, _)| m | s.0);
        let flagged = status & mask;
        if flagged == self.reported_status || self.status_limiter.allow(now).is_none() {
            return;
        }
        self.reported_status = flagged;
        let names: Vec<&str> = REPORTED_STATUS
            .iter()
            .filter(|(s, _)| flagged & s.0 != 0)
            .map(|(_, n)| *n)
            .collect();
        let (severity, text) = if names.is_empty() {
            (MavSeverity::MAV_SEVERITY_INFO, "Controller: ok".to_string())
        } else {
            (
                MavSeverity::MAV_SEVERITY_CRITICAL,
                format!("Controller: {}", names.join(" ")),
            )
        };
        self.text(severity, text);
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval (us).
    pub(super) fn set_message_interval(&mut self, h: MavHeader, cmd: MavCmd, p: [f32; 7]) {
        use MavResult::*;
        let Some(s) = Stream::from_message_id(p[0] as u32).filter(|_| p[0] >= 0.0) else {
            return self.refuse(
                h,
                cmd,
                MAV_RESULT_UNSUPPORTED,
                format!("Interval: message {} not streamed", p[0]),
            );
        };
        match self.scheduler.set_interval_us(s, p[1]) {
            Ok(()) => self.ack(h, cmd, MAV_RESULT_ACCEPTED),
            Err(e) => self.refuse(h, cmd, MAV_RESULT_DENIED, format!("Interval: {e}")),
        }
    }

    /// MAV_CMD_REQUEST_MESSAGE (and the deprecated REQUEST_AUTOPILOT_CAPABILITIES): one message now.
    #[allow(deprecated)]
    pub(super) fn request_message<V: Vehicle>(
        &mut self,
        v: &V,
        h: MavHeader,
        cmd: MavCmd,
        p: [f32; 7],
    ) {
        use MavResult::*;
        let st = v.state();
        let id = if cmd == MavCmd::MAV_CMD_REQUEST_MESSAGE {
            p[0]
        } else {
            148.0
        };
        if id == 148.0 {
            self.ack(h, cmd, MAV_RESULT_ACCEPTED);
            self.out.push(autopilot_version());
        } else if let Some(s) = Stream::from_message_id(id as u32).filter(|_| id >= 0.0) {
            self.ack(h, cmd, MAV_RESULT_ACCEPTED);
            self.push_stream(s, &st);
        } else {
            self.refuse(
                h,
                cmd,
                MAV_RESULT_UNSUPPORTED,
                format!("Request: message {id} not available"),
            );
        }
    }

    pub(super) fn push_stream(&mut self, s: Stream, st: &VehicleState) {
        let ms = (st.time * 1e3) as u32;
        let us = (st.time * 1e6) as u64;
        let att = frames::euler_to_ned(st.attitude);
        let att_rate = frames::euler_to_ned(st.attitude_rate);
        let [p, q, r] = frames::body_rates(att, att_rate);
        let pos = frames::to_ned(st.position);
        let vel = frames::to_ned(st.velocity);
        let failed = st.rotor_failure.iter().any(|f| *f != RotorFailure::Healthy);
        match s {
            Stream::Heartbeat => {
                let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
                    | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
                if self.mode != Mode::Offboard {
                    base |= MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
                }
                if st.armed {
                    base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
                }
                let system_status = if failed {
                    MavState::MAV_STATE_CRITICAL
                } else if st.armed {
                    MavState::MAV_STATE_ACTIVE
                } else {
                    MavState::MAV_STATE_STANDBY
                };
                self.out.push(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                    custom_mode: self.mode.px4_custom_mode(),
                    mavtype: MavType::MAV_TYPE_HEXAROTOR,
                    autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                    base_mode: base,
                    system_status,
                    mavlink_version: 3,
                }));
            }
            Stream::SysStatus => {
                use MavSysStatusSensor as S;
                let present = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
                    | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
                    | S::MAV_SYS_STATUS_SENSOR_3D_MAG
                    | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                    | S::MAV_SYS_STATUS_SENSOR_GPS
                    | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                    | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                    | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
                    | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                    | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
                    | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                    | S::MAV_SYS_STATUS_AHRS
                    | S::MAV_SYS_STATUS_PREARM_CHECK;
                // A clear health bit means "has an error". No geofence exists, so it has no
                // error: MAVProxy reads a clear GEOFENCE health bit as "fence breach".
                let mut health = present | S::MAV_SYS_STATUS_GEOFENCE;
                if failed {
                    health.remove(S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS);
                }
                self.out.push(MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                    onboard_control_sensors_present: present,
                    onboard_control_sensors_enabled: present,
                    onboard_control_sensors_health: health,
                    load: 0,
                    voltage_battery: u16::MAX,
                    current_battery: -1,
                    battery_remaining: -1,
                    errors_comm: self.counters.dropped().min(u64::from(u16::MAX)) as u16,
                    ..Default::default()
                }));
            }
            Stream::Attitude => self.out.push(MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: ms,
                roll: att[0],
                pitch: att[1],
                yaw: frames::wrap_pi(att[2]),
                rollspeed: p,
                pitchspeed: q,
                yawspeed: r,
            })),
            Stream::AttitudeQuaternion => {
                let qq = frames::quaternion(att);
                self.out
                    .push(MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
                        time_boot_ms: ms,
                        q1: qq[0],
                        q2: qq[1],
                        q3: qq[2],
                        q4: qq[3],
                        rollspeed: p,
                        pitchspeed: q,
                        yawspeed: r,
                        ..Default::default()
                    }));
            }
            Stream::LocalPositionNed => {
                self.out
                    .push(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                        time_boot_ms: ms,
                        x: pos[0],
                        y: pos[1],
                        z: pos[2],
                        vx: vel[0],
                        vy: vel[1],
                        vz: vel[2],
                    }));
            }
            Stream::GlobalPositionInt => {
                let (lat, lon, alt) = self.cfg.home.global(pos);
                let cms = |v: f32| (v * 100.0).clamp(-32767.0, 32767.0) as i16;
                let yaw_deg = frames::wrap_pi(att[2]).to_degrees();
                let hdg = ((yaw_deg + 360.0) % 360.0 * 100.0) as u16;
                self.out
                    .push(MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                        time_boot_ms: ms,
                        lat,
                        lon,
                        alt,
                        relative_alt: (-pos[2] * 1000.0) as i32,
                        vx: cms(vel[0]),
                        vy: cms(vel[1]),
                        vz: cms(vel[2]),
                        hdg: hdg.min(35999),
                    }));
            }
            Stream::HomePosition => {
                let (lat, lon, alt) = self.cfg.home.global([0.0; 3]);
                self.out.push(MavMessage::HOME_POSITION(HOME_POSITION_DATA {
                    latitude: lat,
                    longitude: lon,
                    altitude: alt,
                    q: [1.0, 0.0, 0.0, 0.0],
                    time_usec: us,
                    ..Default::default()
                }));
            }
            Stream::ExtendedSysState => {
                let landed = match (st.on_ground, self.mode) {
                    (true, _) => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                    (false, Mode::Takeoff) => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
                    (false, Mode::Land) => MavLandedState::MAV_LANDED_STATE_LANDING,
                    (false, Mode::Rtl) if st.velocity[2] < -0.1 => {
                        MavLandedState::MAV_LANDED_STATE_LANDING
                    }
                    (false, _) => MavLandedState::MAV_LANDED_STATE_IN_AIR,
                };
                self.out
                    .push(MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                        landed_state: landed,
                    }));
            }
            Stream::ServoOutputRaw => {
                let pwm: Vec<u16> = st
                    .rotor_forces
                    .iter()
                    .map(|f| servo_pwm(*f, st.f_max, st.armed))
                    .collect();
                self.out
                    .push(MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
                        time_usec: us as u32,
                        servo1_raw: pwm[0],
                        servo2_raw: pwm[1],
                        servo3_raw: pwm[2],
                        servo4_raw: pwm[3],
                        servo5_raw: pwm[4],
                        servo6_raw: pwm[5],
                        port: 0,
                        ..Default::default()
                    }));
            }
            Stream::ActuatorOutputStatus => {
                let mut actuator = [0.0f32; 32];
                actuator[..6].copy_from_slice(&st.rotor_forces);
                self.out.push(MavMessage::ACTUATOR_OUTPUT_STATUS(
                    ACTUATOR_OUTPUT_STATUS_DATA {
                        time_usec: us,
                        active: 6,
                        actuator,
                    },
                ));
            }
            Stream::MissionCurrent => self.push_mission_current(),
            Stream::HighresImu => {
                let Some(imu) = st.imu else { return };
                use HighresImuUpdatedFlags as F;
                let a = frames::body_to_frd(imu.accel);
                let w = frames::body_to_frd(imu.gyro);
                // no magnetometer, barometer or thermometer is modelled: their bits stay clear
                let updated = F::HIGHRES_IMU_UPDATED_XACC
                    | F::HIGHRES_IMU_UPDATED_YACC
                    | F::HIGHRES_IMU_UPDATED_ZACC
                    | F::HIGHRES_IMU_UPDATED_XGYRO
                    | F::HIGHRES_IMU_UPDATED_YGYRO
                    | F::HIGHRES_IMU_UPDATED_ZGYRO;
                self.out.push(MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                    time_usec: us,
                    xacc: a[0],
                    yacc: a[1],
                    zacc: a[2],
                    xgyro: w[0],
                    ygyro: w[1],
                    zgyro: w[2],
                    fields_updated: updated,
                    id: 0,
                    ..Default::default()
                }));
            }
            Stream::Odometry => {
                // As PX4's ODOMETRY stream: pose in LOCAL_NED, velocity rotated into BODY_FRD,
                // body rates; covariances unknown (NaN first element).
                let v_body = frames::to_body(att, vel);
                let mut unknown = [0.0f32; 21];
                unknown[0] = f32::NAN;
                self.out.push(MavMessage::ODOMETRY(ODOMETRY_DATA {
                    time_usec: us,
                    x: pos[0],
                    y: pos[1],
                    z: pos[2],
                    q: frames::quaternion(att),
                    vx: v_body[0],
                    vy: v_body[1],
                    vz: v_body[2],
                    rollspeed: p,
                    pitchspeed: q,
                    yawspeed: r,
                    pose_covariance: unknown,
                    velocity_covariance: unknown,
                    frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
                    child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
                    reset_counter: 0,
                    estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_AUTOPILOT,
                    quality: 0,
                }));
            }
            Stream::HilStateQuaternion => {
                let t = &st.truth;
                let e = frames::euler_to_ned(t.attitude);
                let [tp, tq, tr] = frames::body_rates(e, frames::euler_to_ned(t.attitude_rate));
                let tpos = frames::to_ned(t.position);
                let tvel = frames::to_ned(t.velocity);
                let tacc = frames::to_ned(t.acceleration);
                let (lat, lon, alt) = self.cfg.home.global(tpos);
                let cms = |v: f32| (v * 100.0).round().clamp(-32767.0, 32767.0) as i16;
                // common.xml: accelerations in mG (PX4 writes m/s^2 there unscaled); the local
                // NED acceleration as PX4 streams it
                let mg = |v: f32| {
                    (v * 1000.0 / STANDARD_GRAVITY)
                        .round()
                        .clamp(-32767.0, 32767.0) as i16
                };
                self.out.push(MavMessage::HIL_STATE_QUATERNION(
                    HIL_STATE_QUATERNION_DATA {
                        time_usec: us,
                        attitude_quaternion: frames::quaternion(e),
                        rollspeed: tp,
                        pitchspeed: tq,
                        yawspeed: tr,
                        lat,
                        lon,
                        alt,
                        vx: cms(tvel[0]),
                        vy: cms(tvel[1]),
                        vz: cms(tvel[2]),
                        ind_airspeed: 0,
                        true_airspeed: 0,
                        xacc: mg(tacc[0]),
                        yacc: mg(tacc[1]),
                        zacc: mg(tacc[2]),
                    },
                ));
            }
            Stream::NamedValueFloat => {
                for (name, value) in named_values(st) {
                    self.out
                        .push(MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
                            time_boot_ms: ms,
                            value,
                            name: name.as_str().into(),
                        }));
                }
            }
        }
    }
}

/// PWM of a rotor force: 1000 us = 0 N, 2000 us = `f_max`; 900 us when disarmed (PX4's
/// PWM_MAIN_DISARM).
pub fn servo_pwm(force: f32, f_max: f32, armed: bool) -> u16 {
    if !armed {
        return 900;
    }
    let frac = if f_max > 0.0 && force.is_finite() {
        (force / f_max).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (1000.0 + 1000.0 * frac).round() as u16
}

/// The NAMED_VALUE_FLOAT group: `(name, value)`, names at most 10 characters. Listed in
/// docs/mavlink.md.
pub fn named_values(st: &VehicleState) -> Vec<(String, f32)> {
    let mut v = Vec::with_capacity(40);
    v.push(("q1".into(), st.joint[0]));
    v.push(("q2".into(), st.joint[1]));
    v.push(("q1_d".into(), st.target.joint[0]));
    v.push(("q2_d".into(), st.target.joint[1]));
    for (n, s) in ["phi", "theta", "psi", "z", "x", "y", "q1", "q2"]
        .iter()
        .zip(st.sliding)
    {
        v.push((format!("s_{n}"), s));
    }
    for (n, d) in ["1", "2", "3", "4", "5", "6", "71", "72"]
        .iter()
        .zip(st.disturbance_estimate)
    {
        v.push((format!("dhat_{n}"), d));
    }
    for (i, g) in st.g_hat.iter().enumerate() {
        v.push((format!("ghat_{}", i + 1), *g));
    }
    for (i, u) in st.unallocated.iter().enumerate() {
        v.push((format!("unalloc_{}", i + 1), *u));
    }
    v.push(("sat".into(), if st.saturated { 1.0 } else { 0.0 }));
    v.push(("status".into(), f32::from(st.status)));
    let mask = st
        .rotor_failure
        .iter()
        .enumerate()
        .filter(|(_, f)| **f != RotorFailure::Healthy)
        .fold(0u32, |m, (i, _)| m | (1 << i));
    v.push(("fail_mask".into(), mask as f32));
    v
}

fn autopilot_version() -> MavMessage {
    use MavProtocolCapability as C;
    let (ma, mi, pa) = VERSION;
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: C::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | C::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | C::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | C::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            | C::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
        // (major << 24) | (minor << 16) | (patch << 8) | FIRMWARE_VERSION_TYPE_DEV (0)
        flight_sw_version: (ma << 24) | (mi << 16) | (pa << 8),
        uid: u64::from_le_bytes(*b"mmuavgw\0"),
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::Gateway;
    use super::*;
    use crate::streams::Stream;
    use std::time::Duration;

    #[test]
    fn message_interval_and_request_message() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let smi = MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL;
        let out = g.send(
            &mut gw,
            &mut v,
            long(smi, [30.0, 200_000.0, 0., 0., 0., 0., 0.]),
        );
        assert_eq!(acks(&out), vec![(smi, MavResult::MAV_RESULT_ACCEPTED)]);
        assert!((gw.scheduler().rate(Stream::Attitude) - 5.0).abs() < 1e-9);
        let out = g.send(
            &mut gw,
            &mut v,
            long(smi, [9999.0, 1000.0, 0., 0., 0., 0., 0.]),
        );
        assert_eq!(acks(&out), vec![(smi, MavResult::MAV_RESULT_UNSUPPORTED)]);
        let rm = MavCmd::MAV_CMD_REQUEST_MESSAGE;
        let out = g.send(&mut gw, &mut v, long(rm, [148.0, 0., 0., 0., 0., 0., 0.]));
        assert_eq!(acks(&out), vec![(rm, MavResult::MAV_RESULT_ACCEPTED)]);
        assert!(out
            .iter()
            .any(|m| matches!(m, MavMessage::AUTOPILOT_VERSION(_))));
        let out = g.send(&mut gw, &mut v, long(rm, [242.0, 0., 0., 0., 0., 0., 0.]));
        assert!(out
            .iter()
            .any(|m| matches!(m, MavMessage::HOME_POSITION(_))));
    }

    #[test]
    fn controller_fault_flags_are_reported_on_change() {
        let (mut gw, mut v, g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let t = |gw: &mut Gateway, v: &mut Mock, ms: u64| {
            texts(&g.decode(gw.poll(v, Duration::from_millis(ms))))
        };
        assert!(t(&mut gw, &mut v, 0).is_empty());
        v.st.status = Status::ROTOR_FAILED.0 | Status::ALLOCATION_SATURATED.0;
        assert_eq!(
            t(&mut gw, &mut v, 10),
            vec!["Controller: ROTOR_FAILED".to_string()]
        );
        // Saturation alone toggling is not news.
        v.st.status = Status::ROTOR_FAILED.0;
        assert!(t(&mut gw, &mut v, 2000).is_empty());
        v.st.status = 0;
        assert_eq!(t(&mut gw, &mut v, 3000), vec!["Controller: ok".to_string()]);
    }

    #[test]
    fn named_values_fit_mavlink() {
        let st = mock().st;
        let nv = named_values(&st);
        assert!(nv.iter().all(|(n, _)| n.len() <= 10));
        let mut names: Vec<_> = nv.iter().map(|(n, _)| n.clone()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), nv.len());
        assert_eq!(servo_pwm(5.0, 10.0, true), 1500);
        assert_eq!(servo_pwm(f32::NAN, 10.0, true), 1000);
        assert_eq!(servo_pwm(5.0, 10.0, false), 900);
    }

    #[test]
    fn streams_carry_ned() {
        let (mut gw, mut v, g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        v.st.position = [1.0, 2.0, 3.0];
        v.st.attitude = [0.1, 0.2, 0.3];
        let out = g.decode(gw.poll(&mut v, Duration::ZERO));
        let lp = out
            .iter()
            .find_map(|m| match m {
                MavMessage::LOCAL_POSITION_NED(p) => Some(p.clone()),
                _ => None,
            })
            .unwrap();
        assert_eq!((lp.x, lp.y, lp.z), (1.0, -2.0, -3.0));
        let a = out
            .iter()
            .find_map(|m| match m {
                MavMessage::ATTITUDE(a) => Some(a.clone()),
                _ => None,
            })
            .unwrap();
        assert_eq!((a.roll, a.pitch, a.yaw), (0.1, -0.2, -0.3));
        let gp = out
            .iter()
            .find_map(|m| match m {
                MavMessage::GLOBAL_POSITION_INT(p) => Some(p.clone()),
                _ => None,
            })
            .unwrap();
        assert_eq!(gp.relative_alt, 3000);
    }
}
