//! The protocol logic: what the vehicle answers to each message, what it streams, and what it
//! refuses. No sockets and no clock here: datagrams and the wall-clock time since start come in,
//! encoded frames go out (each to be sent as one datagram to every peer), so everything is unit
//! tested below with a mock [`Vehicle`].

use std::time::Duration;

use mavlink::dialects::common::*;
use mavlink::{MavHeader, Message};

use mmuav_core::signals::Status;

use crate::codec::{Codec, Rejection};
use crate::frames::{self, Home};
use crate::streams::{Scheduler, Stream};
use crate::vehicle::{RotorFailure, Target, Vehicle, VehicleState, WRONG_EFFECTIVENESS};

/// Our system id (PX4 SITL's default).
pub const SYSTEM_ID: u8 = 1;
/// Our component id: the autopilot.
pub const COMPONENT_ID: u8 = 1;
/// `MAV_CMD_USER_1` (31010): command the arm joints, param1 = `q1_d`, param2 = `q2_d` (rad,
/// NaN keeps the current target).
pub const CMD_SET_JOINTS: MavCmd = MavCmd::MAV_CMD_USER_1;
/// `param2` of ARM_DISARM that forces a disarm in the air (PX4's magic number).
pub const FORCE_DISARM: f32 = 21196.0;
/// Altitude of MAV_CMD_NAV_TAKEOFF when param7 is NaN, m (PX4's MIS_TAKEOFF_ALT default).
pub const DEFAULT_TAKEOFF_ALT: f32 = 2.5;
/// The gateway's own version, in AUTOPILOT_VERSION.
const VERSION: (u32, u32, u32) = (0, 1, 0);

/// Controller status flags reported by STATUSTEXT when they change (the fault-like ones; the
/// frequent TILT_LIMITED, ALLOCATION_SATURATED, GAIN_GUARDED and ADAPTATION_FROZEN only go out
/// in the `status` and `sat` NAMED_VALUE_FLOATs).
pub const REPORTED_STATUS: [(Status, &str); 6] = [
    (Status::INVALID_MEASUREMENT, "INVALID_MEASUREMENT"),
    (Status::INVALID_REFERENCE, "INVALID_REFERENCE"),
    (Status::INVALID_DT, "INVALID_DT"),
    (Status::FUZZY_DEGENERATE, "FUZZY_DEGENERATE"),
    (Status::ROTOR_FAILED, "ROTOR_FAILED"),
    (Status::NUMERIC_FAULT, "NUMERIC_FAULT"),
];

/// Where setpoints are allowed to go (z-up frame, around home).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Largest |x| and |y|, m.
    pub horizontal: f32,
    /// Highest altitude above home, m (the lowest is 0, the ground).
    pub max_altitude: f32,
    /// Largest |q1| and |q2|, rad.
    pub joint: f32,
}

impl Default for Envelope {
    fn default() -> Self {
        Self {
            horizontal: 100.0,
            max_altitude: 50.0,
            joint: core::f32::consts::FRAC_PI_2,
        }
    }
}

impl Envelope {
    fn check(&self, t: &Target) -> Result<(), String> {
        let [x, y, z] = t.position;
        let finite = t.position.iter().chain(&t.joint).all(|v| v.is_finite()) && t.yaw.is_finite();
        if !finite {
            return Err("setpoint is not finite".into());
        }
        if x.abs() > self.horizontal || y.abs() > self.horizontal {
            return Err(format!(
                "setpoint {x:.0},{y:.0} m beyond {:.0} m",
                self.horizontal
            ));
        }
        if !(0.0..=self.max_altitude).contains(&z) {
            return Err(format!(
                "altitude {z:.1} m outside 0..{:.0}",
                self.max_altitude
            ));
        }
        if t.joint.iter().any(|q| q.abs() > self.joint) {
            return Err(format!("joint target beyond {:.2} rad", self.joint));
        }
        Ok(())
    }
}

/// Gateway settings.
#[derive(Debug, Clone, Default)]
pub struct GatewayConfig {
    /// Where local (0, 0, 0) is.
    pub home: Home,
    /// Setpoint limits.
    pub envelope: Envelope,
    /// MAVLink 2 signing key.
    pub signing_key: Option<[u8; 32]>,
    /// Stream rates.
    pub scheduler: Scheduler,
}

/// What was received, accepted and dropped, by kind. Reported in STATUSTEXT on request
/// (`mmuav-gateway` prints them at exit) and summed into SYS_STATUS.errors_comm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Datagrams received.
    pub datagrams: u64,
    /// Frames that passed framing, CRC, signing and decoding.
    pub frames: u64,
    /// Datagrams (or trailing bytes) that were not MAVLink.
    pub garbage: u64,
    /// Truncated frames.
    pub truncated: u64,
    /// Frames with a wrong checksum.
    pub bad_crc: u64,
    /// Frames with a message id outside the common dialect.
    pub unknown_id: u64,
    /// Frames whose payload did not decode.
    pub malformed: u64,
    /// Unsigned frames refused (signing on).
    pub unsigned: u64,
    /// Frames with a wrong signature refused (signing on).
    pub bad_signature: u64,
    /// Replayed signed frames refused.
    pub replayed: u64,
    /// Messages addressed to another system or component, ignored.
    pub other_target: u64,
    /// Commands refused (DENIED, FAILED, UNSUPPORTED).
    pub refused_commands: u64,
    /// Setpoints refused (outside the envelope, unsupported frame or mask).
    pub refused_setpoints: u64,
    /// Parameter writes refused (unknown, out of range, not finite).
    pub refused_params: u64,
    /// Valid messages we have no use for.
    pub ignored: u64,
}

impl Counters {
    /// Frames dropped before reaching the protocol logic.
    pub fn dropped(&self) -> u64 {
        self.garbage
            + self.truncated
            + self.bad_crc
            + self.unknown_id
            + self.malformed
            + self.unsigned
            + self.bad_signature
            + self.replayed
    }

    fn count(&mut self, r: Rejection) {
        let c = match r {
            Rejection::Garbage => &mut self.garbage,
            Rejection::Truncated => &mut self.truncated,
            Rejection::BadCrc => &mut self.bad_crc,
            Rejection::UnknownId => &mut self.unknown_id,
            Rejection::Malformed => &mut self.malformed,
            Rejection::Unsigned => &mut self.unsigned,
            Rejection::BadSignature => &mut self.bad_signature,
            Rejection::Replayed => &mut self.replayed,
        };
        *c += 1;
    }
}

/// Flight mode, reported in HEARTBEAT.custom_mode with PX4's encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Hold the current target (PX4 AUTO.LOITER).
    Hold,
    /// Follow SET_POSITION_TARGET_LOCAL_NED (PX4 OFFBOARD).
    Offboard,
    /// Climb to the take-off altitude, then Hold (PX4 AUTO.TAKEOFF).
    Takeoff,
    /// Descend to the ground, then disarm (PX4 AUTO.LAND).
    Land,
}

impl Mode {
    /// PX4 custom mode: `main_mode << 16 | sub_mode << 24`.
    pub fn px4_custom_mode(self) -> u32 {
        let (main, sub) = match self {
            Self::Hold => (4, 3),
            Self::Offboard => (6, 0),
            Self::Takeoff => (4, 2),
            Self::Land => (4, 6),
        };
        (main << 16) | (sub << 24)
    }

    fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Offboard => "offboard",
            Self::Takeoff => "takeoff",
            Self::Land => "land",
        }
    }
}

/// Limits STATUSTEXT for refusals that can come in floods (signing, setpoints) to one a second,
/// carrying the count.
#[derive(Debug, Clone, Copy, Default)]
struct Limiter {
    last: Option<Duration>,
    suppressed: u64,
}

impl Limiter {
    /// `Some(n)` (n = refusals folded into this report) when a report may go now.
    fn allow(&mut self, now: Duration) -> Option<u64> {
        match self.last {
            Some(t) if now < t + Duration::from_secs(1) => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.last = Some(now);
                let n = self.suppressed + 1;
                self.suppressed = 0;
                Some(n)
            }
        }
    }
}

/// The MAVLink side of the vehicle.
#[derive(Debug)]
pub struct Gateway {
    codec: Codec,
    cfg: GatewayConfig,
    scheduler: Scheduler,
    counters: Counters,
    mode: Mode,
    last_armed: bool,
    signing_limiter: Limiter,
    setpoint_limiter: Limiter,
    status_limiter: Limiter,
    reported_status: u16,
    out: Vec<MavMessage>,
}

impl Gateway {
    /// A gateway with `cfg`, in Hold mode.
    pub fn new(cfg: GatewayConfig) -> Self {
        Self {
            codec: Codec::new(SYSTEM_ID, COMPONENT_ID, cfg.signing_key),
            scheduler: cfg.scheduler.clone(),
            cfg,
            counters: Counters::default(),
            mode: Mode::Hold,
            last_armed: false,
            signing_limiter: Limiter::default(),
            setpoint_limiter: Limiter::default(),
            status_limiter: Limiter::default(),
            reported_status: 0,
            out: Vec::new(),
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Current flight mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The stream scheduler (rates).
    pub fn scheduler(&self) -> &Scheduler {
        &self.scheduler
    }

    /// When the next stream is due.
    pub fn next_due(&self) -> Option<Duration> {
        self.scheduler.next_due()
    }

    /// Handles one received datagram; returns the encoded replies.
    pub fn handle_datagram<V: Vehicle>(
        &mut self,
        v: &mut V,
        bytes: &[u8],
        now: Duration,
    ) -> Vec<Vec<u8>> {
        self.counters.datagrams += 1;
        let outcome = self.codec.decode_datagram(bytes);
        for (r, id) in outcome.rejected {
            self.counters.count(r);
            log::debug!("dropped a {} frame (id {id:?})", r.name());
            if r.is_signing() {
                if let Some(n) = self.signing_limiter.allow(now) {
                    let total = self.counters.unsigned
                        + self.counters.bad_signature
                        + self.counters.replayed;
                    let what = id
                        .and_then(MavMessage::default_message_from_id)
                        .map_or("message", |m| m.message_name());
                    self.text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        format!(
                            "Refused {} {what} (+{} more, {total} total)",
                            r.name(),
                            n - 1
                        ),
                    );
                }
            }
        }
        for f in outcome.frames {
            self.counters.frames += 1;
            self.handle_message(v, f.header, f.msg, now);
        }
        self.flush()
    }

    /// Emits the streams due at `now` and reports vehicle events; returns the encoded frames.
    pub fn poll<V: Vehicle>(&mut self, v: &mut V, now: Duration) -> Vec<Vec<u8>> {
        for e in v.take_events() {
            self.text(MavSeverity::MAV_SEVERITY_CRITICAL, e);
        }
        let st = v.state();
        self.supervise(v, &st);
        self.report_status(st.status, now);
        for s in self.scheduler.due(now) {
            self.push_stream(s, &st);
        }
        self.flush()
    }

    fn flush(&mut self) -> Vec<Vec<u8>> {
        let msgs = std::mem::take(&mut self.out);
        msgs.iter().map(|m| self.codec.encode(m)).collect()
    }

    /// Mode transitions that follow the vehicle: take-off reached, landed, disarmed elsewhere.
    fn supervise<V: Vehicle>(&mut self, v: &mut V, st: &VehicleState) {
        if st.armed != self.last_armed {
            self.last_armed = st.armed;
            self.text(
                MavSeverity::MAV_SEVERITY_INFO,
                if st.armed { "Armed" } else { "Disarmed" }.into(),
            );
        }
        match self.mode {
            Mode::Takeoff if (st.position[2] - st.target.position[2]).abs() < 0.2 => {
                self.text(MavSeverity::MAV_SEVERITY_INFO, "Takeoff complete".into());
                self.set_mode(Mode::Hold);
            }
            Mode::Land if st.on_ground && st.armed => {
                self.text(MavSeverity::MAV_SEVERITY_INFO, "Landed".into());
                if v.set_armed(false).is_ok() {
                    self.last_armed = false;
                    self.text(MavSeverity::MAV_SEVERITY_INFO, "Disarmed".into());
                }
                self.set_mode(Mode::Hold);
            }
            _ => {}
        }
    }

    /// STATUSTEXT when the fault-like controller flags change (at most once a second).
    fn report_status(&mut self, status: u16, now: Duration) {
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

    fn set_mode(&mut self, m: Mode) {
        if m != self.mode {
            self.mode = m;
            self.text(
                MavSeverity::MAV_SEVERITY_INFO,
                format!("Mode: {}", m.name()),
            );
        }
    }

    fn text(&mut self, severity: MavSeverity, text: String) {
        log::info!("STATUSTEXT: {text}");
        let mut t: String = text;
        if t.len() > 50 {
            let mut end = 50;
            while !t.is_char_boundary(end) {
                end -= 1;
            }
            t.truncate(end);
        }
        self.out.push(MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity,
            text: t.as_str().into(),
            ..Default::default()
        }));
    }

    fn for_us(&mut self, msg: &MavMessage) -> bool {
        let sys_ok = msg
            .target_system_id()
            .is_none_or(|t| t == 0 || t == SYSTEM_ID);
        let comp_ok = msg
            .target_component_id()
            .is_none_or(|c| c == 0 || c == COMPONENT_ID);
        if !(sys_ok && comp_ok) {
            self.counters.other_target += 1;
        }
        sys_ok && comp_ok
    }

    /// Handles one decoded message (replies are queued).
    pub fn handle_message<V: Vehicle>(
        &mut self,
        v: &mut V,
        header: MavHeader,
        msg: MavMessage,
        now: Duration,
    ) {
        if !self.for_us(&msg) {
            return;
        }
        match msg {
            MavMessage::COMMAND_LONG(c) => {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                self.command(v, header, c.command, p);
            }
            MavMessage::COMMAND_INT(c) if c.command == MavCmd::MAV_CMD_DO_REPOSITION => {
                // Latitude and longitude in degE7 need more than f32's 24 bits.
                #[allow(deprecated)]
                let relative = matches!(
                    c.frame,
                    MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
                        | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                );
                let (lat, lon) = (f64::from(c.x) * 1e-7, f64::from(c.y) * 1e-7);
                self.reposition(v, header, c.param4, lat, lon, c.z, relative);
            }
            MavMessage::COMMAND_INT(c) => {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                self.command(v, header, c.command, p);
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => self.setpoint(v, &sp, now),
            MavMessage::PARAM_REQUEST_LIST(_) => {
                let n = v.params().len();
                for i in 0..n {
                    self.param_value(v, i);
                }
            }
            MavMessage::PARAM_REQUEST_READ(r) => {
                let idx = if r.param_index >= 0 {
                    Some(r.param_index as usize).filter(|i| *i < v.params().len())
                } else {
                    let name = r.param_id.to_str().unwrap_or("");
                    v.params().iter().position(|p| p.name == name)
                };
                match idx {
                    Some(i) => self.param_value(v, i),
                    None => {
                        self.counters.refused_params += 1;
                        let name = r.param_id.to_str().unwrap_or("?").to_owned();
                        self.text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            format!("No parameter {name} (index {})", r.param_index),
                        );
                    }
                }
            }
            MavMessage::PARAM_SET(s) => self.param_set(v, &s),
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                let now_ns = (v.state().time * 1e9) as i64;
                self.out.push(MavMessage::TIMESYNC(TIMESYNC_DATA {
                    tc1: now_ns,
                    ts1: t.ts1,
                    target_system: header.system_id as u8,
                    target_component: header.component_id,
                }));
            }
            MavMessage::MISSION_REQUEST_LIST(r) => {
                // No missions: say so, so ground stations stop asking.
                self.out.push(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count: 0,
                    target_system: header.system_id as u8,
                    target_component: header.component_id,
                    mission_type: r.mission_type,
                    ..Default::default()
                }));
            }
            MavMessage::FILE_TRANSFER_PROTOCOL(f) => self.ftp_refuse(header, &f),
            MavMessage::HEARTBEAT(_) | MavMessage::TIMESYNC(_) => {}
            _ => self.counters.ignored += 1,
        }
    }

    /// MAVLink FTP is not served (AUTOPILOT_VERSION does not claim it). Every request gets the
    /// protocol's own refusal at once, a NAK with `MAV_FTP_ERR_UNKNOWNCOMMAND`, so a client
    /// falls back without waiting for its time-out (MAVProxy then reads the parameters with
    /// PARAM_REQUEST_LIST). Session resets and terminations are ACKed: there is nothing open.
    fn ftp_refuse(&mut self, header: MavHeader, f: &FILE_TRANSFER_PROTOCOL_DATA) {
        // Header of the FTP payload: seq (u16 LE), session, opcode, size, req_opcode,
        // burst_complete, padding, offset (u32 LE), then data.
        const TERMINATE_SESSION: u8 = 1;
        const RESET_SESSIONS: u8 = 2;
        const ACK: u8 = 128;
        const NAK: u8 = 129;
        const ERR_UNKNOWN_COMMAND: u8 = 7;
        let seq = u16::from_le_bytes([f.payload[0], f.payload[1]]).wrapping_add(1);
        let (session, opcode) = (f.payload[2], f.payload[3]);
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&seq.to_le_bytes());
        payload[2] = session;
        payload[5] = opcode;
        if matches!(opcode, TERMINATE_SESSION | RESET_SESSIONS) {
            payload[3] = ACK;
        } else {
            payload[3] = NAK;
            payload[4] = 1;
            payload[12] = ERR_UNKNOWN_COMMAND;
        }
        log::debug!("MAVLink FTP opcode {opcode} refused (not served)");
        self.out.push(MavMessage::FILE_TRANSFER_PROTOCOL(
            FILE_TRANSFER_PROTOCOL_DATA {
                target_network: 0,
                target_system: header.system_id as u8,
                target_component: header.component_id,
                payload,
            },
        ));
    }

    fn ack(&mut self, header: MavHeader, command: MavCmd, result: MavResult) {
        if result != MavResult::MAV_RESULT_ACCEPTED {
            self.counters.refused_commands += 1;
        }
        self.out.push(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
            target_system: header.system_id as u8,
            target_component: header.component_id,
            ..Default::default()
        }));
    }

    fn refuse(&mut self, header: MavHeader, cmd: MavCmd, result: MavResult, why: String) {
        self.text(MavSeverity::MAV_SEVERITY_WARNING, why);
        self.ack(header, cmd, result);
    }

    // MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES is deprecated but still sent by older tools.
    #[allow(deprecated)]
    fn command<V: Vehicle>(&mut self, v: &mut V, h: MavHeader, cmd: MavCmd, p: [f32; 7]) {
        use MavResult::*;
        let st = v.state();
        match cmd {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let arm = p[0] > 0.5;
                if !p[0].is_finite() || !(p[0] == 0.0 || p[0] == 1.0) {
                    return self.refuse(
                        h,
                        cmd,
                        MAV_RESULT_DENIED,
                        "Arm: param1 must be 0 or 1".into(),
                    );
                }
                if !arm && st.armed && !st.on_ground && p[1] != FORCE_DISARM {
                    return self.refuse(
                        h,
                        cmd,
                        MAV_RESULT_DENIED,
                        "Disarm refused: in the air".into(),
                    );
                }
                if arm && !st.armed && self.mode != Mode::Offboard {
                    // Hold where we are (on the ground) until told otherwise.
                    let t = Target {
                        position: st.position,
                        yaw: st.attitude[2],
                        joint: st.target.joint,
                    };
                    if let Err(e) = v.set_target(t) {
                        return self.refuse(h, cmd, MAV_RESULT_FAILED, format!("Arm: {e}"));
                    }
                    self.set_mode(Mode::Hold);
                }
                match v.set_armed(arm) {
                    Ok(()) => {
                        self.ack(h, cmd, MAV_RESULT_ACCEPTED);
                        if arm != self.last_armed {
                            self.last_armed = arm;
                            self.text(
                                MavSeverity::MAV_SEVERITY_INFO,
                                if arm { "Armed" } else { "Disarmed" }.into(),
                            );
                        }
                    }
                    Err(e) => self.refuse(h, cmd, MAV_RESULT_FAILED, format!("Arm: {e}")),
                }
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                if !st.armed {
                    return self.refuse(h, cmd, MAV_RESULT_DENIED, "Takeoff: not armed".into());
                }
                // As PX4's navigator: p7 is AMSL; NaN, or anything below the current
                // altitude plus the minimum clearance, gives that minimum (with a warning for
                // a requested altitude, e.g. MAVProxy's `takeoff 2`, which means 2 m AMSL).
                let min_alt = st.position[2] + DEFAULT_TAKEOFF_ALT;
                let alt = if p[6].is_nan() {
                    min_alt
                } else {
                    let asked = (f64::from(p[6]) - self.cfg.home.alt) as f32;
                    if asked < min_alt - 0.1 {
                        self.text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            format!("Using minimum takeoff altitude: {DEFAULT_TAKEOFF_ALT:.2} m"),
                        );
                    }
                    asked.max(min_alt) // `asked` is not NaN here
                };
                let t = Target {
                    position: [st.position[0], st.position[1], alt],
                    yaw: st.target.yaw,
                    joint: st.target.joint,
                };
                if let Err(e) = self.cfg.envelope.check(&t) {
                    return self.refuse(h, cmd, MAV_RESULT_DENIED, format!("Takeoff: {e}"));
                }
                match v.set_target(t) {
                    Ok(()) => {
                        self.ack(h, cmd, MAV_RESULT_ACCEPTED);
                        self.set_mode(Mode::Takeoff);
                    }
                    Err(e) => self.refuse(h, cmd, MAV_RESULT_FAILED, format!("Takeoff: {e}")),
                }
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                if !st.armed {
                    return self.refuse(h, cmd, MAV_RESULT_DENIED, "Land: not armed".into());
                }
                let t = Target {
                    position: [st.position[0], st.position[1], 0.0],
                    ..st.target
                };
                match v.set_target(t) {
                    Ok(()) => {
                        self.ack(h, cmd, MAV_RESULT_ACCEPTED);
                        self.set_mode(Mode::Land);
                    }
                    Err(e) => self.refuse(h, cmd, MAV_RESULT_FAILED, format!("Land: {e}")),
                }
            }
            MavCmd::MAV_CMD_DO_SET_MODE => self.do_set_mode(v, h, cmd, p, &st),
            MavCmd::MAV_CMD_DO_REPOSITION => {
                let (lat, lon) = (f64::from(p[4]), f64::from(p[5]));
                self.reposition(v, h, p[3], lat, lon, p[6], false);
            }
            MavCmd::MAV_CMD_INJECT_FAILURE => self.inject_failure(v, h, cmd, p),
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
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
            MavCmd::MAV_CMD_REQUEST_MESSAGE | MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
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
            c if c == CMD_SET_JOINTS => {
                let mut t = st.target;
                for (j, q) in [p[0], p[1]].into_iter().enumerate() {
                    if !q.is_nan() {
                        t.joint[j] = q;
                    }
                }
                if let Err(e) = self.cfg.envelope.check(&t) {
                    return self.refuse(h, cmd, MAV_RESULT_DENIED, format!("Joints: {e}"));
                }
                match v.set_target(t) {
                    Ok(()) => self.ack(h, cmd, MAV_RESULT_ACCEPTED),
                    Err(e) => self.refuse(h, cmd, MAV_RESULT_FAILED, format!("Joints: {e}")),
                }
            }
            other => self.refuse(
                h,
                other,
                MAV_RESULT_UNSUPPORTED,
                format!("Unsupported command {}", other as u32),
            ),
        }
    }

    /// MAV_CMD_DO_REPOSITION (192), what QGroundControl's "go to" sends: fly to a global
    /// position (altitude AMSL, or above home when `relative`), yaw `yaw` (NaN keeps it).
    #[allow(clippy::too_many_arguments)]
    fn reposition<V: Vehicle>(
        &mut self,
        v: &mut V,
        h: MavHeader,
        yaw: f32,
        lat: f64,
        lon: f64,
        alt: f32,
        relative: bool,
    ) {
        use MavResult::*;
        let cmd = MavCmd::MAV_CMD_DO_REPOSITION;
        let st = v.state();
        if !st.armed {
            return self.refuse(h, cmd, MAV_RESULT_DENIED, "Reposition: not armed".into());
        }
        let mut t = st.target;
        let ned = self.cfg.home.local(lat, lon);
        let up = if relative {
            alt
        } else {
            (f64::from(alt) - self.cfg.home.alt) as f32
        };
        t.position = frames::from_ned([ned[0], ned[1], -up]);
        if !yaw.is_nan() {
            t.yaw = frames::yaw_from_ned(yaw.to_radians());
        }
        if let Err(e) = self.cfg.envelope.check(&t) {
            self.counters.refused_setpoints += 1;
            return self.refuse(h, cmd, MAV_RESULT_DENIED, format!("Reposition: {e}"));
        }
        match v.set_target(t) {
            Ok(()) => {
                self.ack(h, cmd, MAV_RESULT_ACCEPTED);
                self.set_mode(Mode::Hold);
            }
            Err(e) => self.refuse(h, cmd, MAV_RESULT_FAILED, format!("Reposition: {e}")),
        }
    }

    fn do_set_mode<V: Vehicle>(
        &mut self,
        v: &mut V,
        h: MavHeader,
        cmd: MavCmd,
        p: [f32; 7],
        st: &VehicleState,
    ) {
        use MavResult::*;
        let custom = (p[0] as u32) & MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as u32;
        let (main, sub) = (p[1] as u32, p[2] as u32);
        let mode = match (custom != 0, main, sub) {
            (true, 6, _) => Some(Mode::Offboard),
            (true, 4, 3) => Some(Mode::Hold),
            (true, 4, 6) => Some(Mode::Land),
            _ => None,
        };
        let Some(mode) = mode else {
            return self.refuse(
                h,
                cmd,
                MAV_RESULT_UNSUPPORTED,
                format!("Mode {main}/{sub} unsupported"),
            );
        };
        let target = match mode {
            Mode::Hold => Some(Target {
                position: st.position,
                ..st.target
            }),
            Mode::Land => Some(Target {
                position: [st.position[0], st.position[1], 0.0],
                ..st.target
            }),
            _ => None,
        };
        if let Some(t) = target {
            if let Err(e) = v.set_target(t) {
                return self.refuse(h, cmd, MAV_RESULT_FAILED, format!("Mode: {e}"));
            }
        }
        self.ack(h, cmd, MAV_RESULT_ACCEPTED);
        self.set_mode(mode);
    }

    fn inject_failure<V: Vehicle>(&mut self, v: &mut V, h: MavHeader, cmd: MavCmd, p: [f32; 7]) {
        use MavResult::*;
        let unit = p[0] as i64;
        let kind = p[1] as i64;
        let instance = p[2];
        if unit != FailureUnit::FAILURE_UNIT_SYSTEM_MOTOR as i64 {
            return self.refuse(
                h,
                cmd,
                MAV_RESULT_UNSUPPORTED,
                format!("Failure unit {unit} unsupported"),
            );
        }
        let failure = match kind {
            k if k == FailureType::FAILURE_TYPE_OK as i64 => RotorFailure::Healthy,
            k if k == FailureType::FAILURE_TYPE_OFF as i64 => RotorFailure::Off,
            k if k == FailureType::FAILURE_TYPE_STUCK as i64 => RotorFailure::Stuck,
            k if k == FailureType::FAILURE_TYPE_WRONG as i64 => {
                RotorFailure::Scale(WRONG_EFFECTIVENESS)
            }
            _ => {
                return self.refuse(
                    h,
                    cmd,
                    MAV_RESULT_UNSUPPORTED,
                    format!("Motor failure type {kind} unsupported"),
                )
            }
        };
        if !((1.0..=6.0).contains(&instance) && instance.fract() == 0.0) {
            return self.refuse(
                h,
                cmd,
                MAV_RESULT_DENIED,
                format!("Failure: motor instance {instance} not in 1..6"),
            );
        }
        let rotor = instance as usize - 1;
        match v.inject_rotor_failure(rotor, failure) {
            Ok(()) => {
                self.ack(h, cmd, MAV_RESULT_ACCEPTED);
                self.text(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    format!("Failure: motor {} {failure}", rotor + 1),
                );
            }
            Err(e) => self.refuse(h, cmd, MAV_RESULT_FAILED, format!("Failure: {e}")),
        }
    }

    fn setpoint<V: Vehicle>(
        &mut self,
        v: &mut V,
        sp: &SET_POSITION_TARGET_LOCAL_NED_DATA,
        now: Duration,
    ) {
        use PositionTargetTypemask as M;
        let pos_ignored = sp.type_mask.intersects(
            M::POSITION_TARGET_TYPEMASK_X_IGNORE
                | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
                | M::POSITION_TARGET_TYPEMASK_Z_IGNORE,
        );
        let result = if sp.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
            Err(format!(
                "Setpoint frame {} unsupported",
                sp.coordinate_frame as u32
            ))
        } else if pos_ignored {
            Err("Setpoint needs x, y and z".into())
        } else {
            let st = v.state();
            let mut t = st.target;
            t.position = frames::from_ned([sp.x, sp.y, sp.z]);
            if !sp
                .type_mask
                .contains(M::POSITION_TARGET_TYPEMASK_YAW_IGNORE)
            {
                t.yaw = frames::yaw_from_ned(sp.yaw);
            }
            self.cfg
                .envelope
                .check(&t)
                .and_then(|()| v.set_target(t).map_err(|e| e.to_string()))
        };
        match result {
            Ok(()) => self.set_mode(Mode::Offboard),
            Err(e) => {
                self.counters.refused_setpoints += 1;
                if let Some(n) = self.setpoint_limiter.allow(now) {
                    let e = if n > 1 { format!("{e} (x{n})") } else { e };
                    self.text(MavSeverity::MAV_SEVERITY_WARNING, format!("Refused: {e}"));
                }
            }
        }
    }

    fn param_value<V: Vehicle>(&mut self, v: &V, index: usize) {
        let params = v.params();
        let Some(info) = params.get(index) else {
            return;
        };
        let value = v.get_param(info.name).unwrap_or(f32::NAN);
        self.out.push(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: value,
            param_count: params.len() as u16,
            param_index: index as u16,
            param_id: info.name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
    }

    fn param_set<V: Vehicle>(&mut self, v: &mut V, s: &PARAM_SET_DATA) {
        let name = s.param_id.to_str().unwrap_or("").to_owned();
        let Some(index) = v.params().iter().position(|p| p.name == name) else {
            self.counters.refused_params += 1;
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("No parameter {name}"),
            );
            return;
        };
        let info = v.params()[index];
        let value = s.param_value;
        let refusal = if !value.is_finite() {
            Some(format!("{name}: value is not finite"))
        } else if !(info.min..=info.max).contains(&value) {
            Some(format!(
                "{name}={value} outside [{}, {}]",
                info.min, info.max
            ))
        } else {
            v.set_param(&name, value)
                .err()
                .map(|e| format!("{name}: {e}"))
        };
        if let Some(why) = refusal {
            self.counters.refused_params += 1;
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("Param refused: {why}"),
            );
        }
        // PARAM_VALUE with the value now in force (the old one after a refusal).
        self.param_value(v, index);
    }

    fn push_stream(&mut self, s: Stream, st: &VehicleState) {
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
    use super::*;
    use crate::vehicle::{ParamInfo, VehicleError};

    /// A vehicle that records what it is asked and moves instantly to its target.
    #[derive(Debug, Default)]
    struct Mock {
        st: VehicleState,
        gain: f32,
        failures: Vec<(usize, RotorFailure)>,
        events: Vec<String>,
    }

    const PARAMS: [ParamInfo; 2] = [
        ParamInfo {
            name: "SMC_LAM_X",
            min: 0.0,
            max: 10.0,
        },
        ParamInfo {
            name: "NDO_L",
            min: 0.0,
            max: 100.0,
        },
    ];

    impl Vehicle for Mock {
        fn dt(&self) -> f64 {
            0.01
        }
        fn step(&mut self) {
            self.st.time += 0.01;
            if self.st.armed {
                self.st.position = self.st.target.position;
                self.st.on_ground = self.st.position[2] <= 0.0;
            }
        }
        fn state(&self) -> VehicleState {
            self.st
        }
        fn set_armed(&mut self, armed: bool) -> Result<(), VehicleError> {
            self.st.armed = armed;
            Ok(())
        }
        fn inject_rotor_failure(
            &mut self,
            rotor: usize,
            failure: RotorFailure,
        ) -> Result<(), VehicleError> {
            self.failures.push((rotor, failure));
            self.st.rotor_failure[rotor] = failure;
            Ok(())
        }
        fn set_target(&mut self, target: Target) -> Result<(), VehicleError> {
            self.st.target = target;
            Ok(())
        }
        fn params(&self) -> &[ParamInfo] {
            &PARAMS
        }
        fn get_param(&self, name: &str) -> Option<f32> {
            match name {
                "SMC_LAM_X" => Some(self.gain),
                "NDO_L" => Some(5.0),
                _ => None,
            }
        }
        fn set_param(&mut self, name: &str, value: f32) -> Result<(), VehicleError> {
            if name == "SMC_LAM_X" {
                self.gain = value;
                Ok(())
            } else {
                Err(VehicleError("read-only".into()))
            }
        }
        fn take_events(&mut self) -> Vec<String> {
            std::mem::take(&mut self.events)
        }
    }

    fn mock() -> Mock {
        let mut m = Mock {
            gain: 1.5,
            ..Default::default()
        };
        m.st.on_ground = true;
        m.st.f_max = 10.0;
        m
    }

    /// A ground station: encodes requests, decodes what the gateway sends.
    struct Gcs {
        codec: Codec,
        vehicle: Codec,
    }

    impl Gcs {
        fn new(key: Option<[u8; 32]>) -> Self {
            Self {
                codec: Codec::new(255, 190, key),
                vehicle: Codec::new(254, 1, key),
            }
        }
        fn send(&mut self, gw: &mut Gateway, v: &mut Mock, msg: MavMessage) -> Vec<MavMessage> {
            let bytes = self.codec.encode(&msg);
            let out = gw.handle_datagram(v, &bytes, Duration::ZERO);
            self.decode(out)
        }
        fn decode(&self, frames: Vec<Vec<u8>>) -> Vec<MavMessage> {
            frames
                .iter()
                .flat_map(|f| self.vehicle.decode_datagram(f).frames)
                .map(|d| d.msg)
                .collect()
        }
    }

    fn long(cmd: MavCmd, p: [f32; 7]) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: cmd,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    }

    fn acks(out: &[MavMessage]) -> Vec<(MavCmd, MavResult)> {
        out.iter()
            .filter_map(|m| match m {
                MavMessage::COMMAND_ACK(a) => Some((a.command, a.result)),
                _ => None,
            })
            .collect()
    }

    fn texts(out: &[MavMessage]) -> Vec<String> {
        out.iter()
            .filter_map(|m| match m {
                MavMessage::STATUSTEXT(t) => Some(t.text.to_str().unwrap_or("").to_owned()),
                _ => None,
            })
            .collect()
    }

    const ARM: MavCmd = MavCmd::MAV_CMD_COMPONENT_ARM_DISARM;

    #[test]
    fn arm_is_acknowledged_and_reported() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let out = g.send(&mut gw, &mut v, long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]));
        assert_eq!(acks(&out), vec![(ARM, MavResult::MAV_RESULT_ACCEPTED)]);
        assert!(v.st.armed);
        assert!(texts(&out).contains(&"Armed".to_string()));
        // HEARTBEAT now says armed, PX4 autopilot, hexarotor, component 1.
        let frames = gw.poll(&mut v, Duration::ZERO);
        let raw = g.vehicle.decode_datagram(&frames[0]).frames;
        assert_eq!(raw[0].header.component_id, 1);
        let MavMessage::HEARTBEAT(hb) = &raw[0].msg else {
            panic!("first stream is not HEARTBEAT: {:?}", raw[0].msg)
        };
        assert!(hb
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
        assert_eq!(hb.mavtype, MavType::MAV_TYPE_HEXAROTOR);
    }

    #[test]
    fn disarm_in_the_air_needs_force() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        v.st.armed = true;
        v.st.on_ground = false;
        let out = g.send(&mut gw, &mut v, long(ARM, [0.0; 7]));
        assert_eq!(acks(&out), vec![(ARM, MavResult::MAV_RESULT_DENIED)]);
        assert!(v.st.armed);
        let out = g.send(
            &mut gw,
            &mut v,
            long(ARM, [0.0, FORCE_DISARM, 0., 0., 0., 0., 0.]),
        );
        assert_eq!(acks(&out), vec![(ARM, MavResult::MAV_RESULT_ACCEPTED)]);
        assert!(!v.st.armed);
    }

    #[test]
    fn motor_failures_map_to_rotor_faults() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let inj = MavCmd::MAV_CMD_INJECT_FAILURE;
        let motor = FailureUnit::FAILURE_UNIT_SYSTEM_MOTOR as u32 as f32;
        let cases = [
            (
                FailureType::FAILURE_TYPE_OFF,
                3.0,
                Some((2, RotorFailure::Off)),
            ),
            (
                FailureType::FAILURE_TYPE_STUCK,
                1.0,
                Some((0, RotorFailure::Stuck)),
            ),
            (
                FailureType::FAILURE_TYPE_WRONG,
                6.0,
                Some((5, RotorFailure::Scale(WRONG_EFFECTIVENESS))),
            ),
            (
                FailureType::FAILURE_TYPE_OK,
                3.0,
                Some((2, RotorFailure::Healthy)),
            ),
        ];
        for (kind, inst, want) in cases {
            let out = g.send(
                &mut gw,
                &mut v,
                long(inj, [motor, kind as u32 as f32, inst, 0., 0., 0., 0.]),
            );
            assert_eq!(acks(&out), vec![(inj, MavResult::MAV_RESULT_ACCEPTED)]);
            assert_eq!(v.failures.last().copied(), want);
            assert!(
                texts(&out)[0].starts_with("Failure: motor"),
                "{:?}",
                texts(&out)
            );
        }
        let n = v.failures.len();
        // Unsupported type, unsupported unit, bad instance: refused, nothing applied.
        for (p, want) in [
            (
                [motor, FailureType::FAILURE_TYPE_SLOW as u32 as f32, 1.0],
                MavResult::MAV_RESULT_UNSUPPORTED,
            ),
            ([0.0, 1.0, 1.0], MavResult::MAV_RESULT_UNSUPPORTED),
            ([motor, 1.0, 0.0], MavResult::MAV_RESULT_DENIED),
            ([motor, 1.0, 7.0], MavResult::MAV_RESULT_DENIED),
            ([motor, 1.0, f32::NAN], MavResult::MAV_RESULT_DENIED),
        ] {
            let out = g.send(
                &mut gw,
                &mut v,
                long(inj, [p[0], p[1], p[2], 0., 0., 0., 0.]),
            );
            assert_eq!(acks(&out), vec![(inj, want)]);
            assert_eq!(texts(&out).len(), 1);
        }
        assert_eq!(v.failures.len(), n);
        assert_eq!(gw.counters().refused_commands, 5);
    }

    #[test]
    fn setpoints_in_ned_and_envelope() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let sp = |x: f32, y: f32, z: f32, frame: MavFrame| {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                x,
                y,
                z,
                yaw: 0.5,
                type_mask: PositionTargetTypemask::from_bits_truncate(0b0000_1001_1111_1000),
                target_system: 1,
                target_component: 1,
                coordinate_frame: frame,
                ..Default::default()
            })
        };
        let out = g.send(
            &mut gw,
            &mut v,
            sp(1.0, 2.0, -3.0, MavFrame::MAV_FRAME_LOCAL_NED),
        );
        assert_eq!(v.st.target.position, [1.0, -2.0, 3.0]);
        assert_eq!(v.st.target.yaw, -0.5);
        assert_eq!(gw.mode(), Mode::Offboard);
        assert_eq!(texts(&out), vec!["Mode: offboard".to_string()]);
        for bad in [
            sp(1e6, 0.0, -3.0, MavFrame::MAV_FRAME_LOCAL_NED),
            sp(0.0, 0.0, 5.0, MavFrame::MAV_FRAME_LOCAL_NED),
            sp(f32::NAN, 0.0, -3.0, MavFrame::MAV_FRAME_LOCAL_NED),
            sp(0.0, 0.0, -3.0, MavFrame::MAV_FRAME_BODY_FRD),
        ] {
            g.send(&mut gw, &mut v, bad);
            assert_eq!(v.st.target.position, [1.0, -2.0, 3.0]);
        }
        assert_eq!(gw.counters().refused_setpoints, 4);
    }

    #[test]
    fn joints_and_takeoff() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let out = g.send(
            &mut gw,
            &mut v,
            long(CMD_SET_JOINTS, [0.3, f32::NAN, 0., 0., 0., 0., 0.]),
        );
        assert_eq!(
            acks(&out),
            vec![(CMD_SET_JOINTS, MavResult::MAV_RESULT_ACCEPTED)]
        );
        assert_eq!(v.st.target.joint, [0.3, 0.0]);
        let out = g.send(
            &mut gw,
            &mut v,
            long(CMD_SET_JOINTS, [9.0, 0.0, 0., 0., 0., 0., 0.]),
        );
        assert_eq!(
            acks(&out),
            vec![(CMD_SET_JOINTS, MavResult::MAV_RESULT_DENIED)]
        );
        assert_eq!(v.st.target.joint, [0.3, 0.0]);

        let to = MavCmd::MAV_CMD_NAV_TAKEOFF;
        let nan = f32::NAN;
        let out = g.send(&mut gw, &mut v, long(to, [0., 0., 0., nan, nan, nan, nan]));
        assert_eq!(
            acks(&out),
            vec![(to, MavResult::MAV_RESULT_DENIED)],
            "not armed"
        );
        g.send(&mut gw, &mut v, long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]));
        let out = g.send(
            &mut gw,
            &mut v,
            long(to, [0., 0., 0., nan, nan, nan, 493.0]),
        );
        assert_eq!(acks(&out), vec![(to, MavResult::MAV_RESULT_ACCEPTED)]);
        assert!((v.st.target.position[2] - 5.0).abs() < 1e-3);
        assert_eq!(gw.mode(), Mode::Takeoff);
        // Below the minimum clearance (MAVProxy's `takeoff 2` = 2 m AMSL, 486 m below home):
        // raised to it with a warning, as PX4 does. Too high: still refused.
        let out = g.send(&mut gw, &mut v, long(to, [0., 0., 0., nan, nan, nan, 2.0]));
        assert_eq!(acks(&out), vec![(to, MavResult::MAV_RESULT_ACCEPTED)]);
        assert!(texts(&out).contains(&"Using minimum takeoff altitude: 2.50 m".to_string()));
        let z = v.st.position[2] + DEFAULT_TAKEOFF_ALT;
        assert!((v.st.target.position[2] - z).abs() < 1e-3);
        let out = g.send(
            &mut gw,
            &mut v,
            long(to, [0., 0., 0., nan, nan, nan, 600.0]),
        );
        assert_eq!(acks(&out), vec![(to, MavResult::MAV_RESULT_DENIED)]);
        assert!(
            (v.st.target.position[2] - z).abs() < 1e-3,
            "refused, target kept"
        );
        let out = g.send(
            &mut gw,
            &mut v,
            long(to, [0., 0., 0., nan, nan, nan, 493.0]),
        );
        assert_eq!(acks(&out), vec![(to, MavResult::MAV_RESULT_ACCEPTED)]);
        v.step();
        let out = g.decode(gw.poll(&mut v, Duration::ZERO));
        assert!(texts(&out).contains(&"Takeoff complete".to_string()));
        assert_eq!(gw.mode(), Mode::Hold);
    }

    #[test]
    fn ftp_is_refused_at_once_with_the_protocols_nak() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let ftp = |seq: u16, opcode: u8| {
            let mut payload = [0u8; 251];
            payload[..2].copy_from_slice(&seq.to_le_bytes());
            payload[2] = 3; // session
            payload[3] = opcode;
            MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
                target_network: 0,
                target_system: 1,
                target_component: 1,
                payload,
            })
        };
        let reply = |out: Vec<MavMessage>| match out.as_slice() {
            [MavMessage::FILE_TRANSFER_PROTOCOL(r)] => r.clone(),
            other => panic!("expected one FTP reply, got {other:?}"),
        };
        // OpenFileRO (4), as MAVProxy sends for @PARAM/param.pck: NAK, UnknownCommand.
        let r = reply(g.send(&mut gw, &mut v, ftp(65535, 4)));
        assert_eq!((r.target_system, r.target_component), (255, 190));
        assert_eq!(
            u16::from_le_bytes([r.payload[0], r.payload[1]]),
            0,
            "seq + 1 wraps"
        );
        assert_eq!(&r.payload[2..6], &[3, 129, 1, 4]); // session, NAK, size, req_opcode
        assert_eq!(r.payload[12], 7);
        // TerminateSession (1): ACK, no data.
        let r = reply(g.send(&mut gw, &mut v, ftp(9, 1)));
        assert_eq!(u16::from_le_bytes([r.payload[0], r.payload[1]]), 10);
        assert_eq!(&r.payload[2..6], &[3, 128, 0, 1]);
        assert_eq!(gw.counters().ignored, 0);
    }

    #[test]
    fn reposition_goes_to_a_global_position() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        v.st.armed = true;
        let home = Home::default();
        // 10 m north, 5 m east of home, 3 m above it, as QGroundControl sends it.
        let lat = home.lat + (10.0 / frames::EARTH_RADIUS).to_degrees();
        let lon =
            home.lon + (5.0 / (frames::EARTH_RADIUS * home.lat.to_radians().cos())).to_degrees();
        let out = g.send(
            &mut gw,
            &mut v,
            MavMessage::COMMAND_INT(COMMAND_INT_DATA {
                param1: -1.0,
                param4: f32::NAN,
                x: (lat * 1e7).round() as i32,
                y: (lon * 1e7).round() as i32,
                z: (home.alt + 3.0) as f32,
                command: MavCmd::MAV_CMD_DO_REPOSITION,
                target_system: 1,
                target_component: 1,
                frame: MavFrame::MAV_FRAME_GLOBAL,
                ..Default::default()
            }),
        );
        assert_eq!(
            acks(&out),
            vec![(
                MavCmd::MAV_CMD_DO_REPOSITION,
                MavResult::MAV_RESULT_ACCEPTED
            )]
        );
        let p = v.st.target.position;
        assert!(
            (p[0] - 10.0).abs() < 0.02 && (p[1] + 5.0).abs() < 0.02 && (p[2] - 3.0).abs() < 0.01,
            "{p:?}"
        );
    }

    #[test]
    fn parameters_read_set_and_refuse() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let out = g.send(
            &mut gw,
            &mut v,
            MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
            }),
        );
        let values: Vec<_> = out
            .iter()
            .filter_map(|m| match m {
                MavMessage::PARAM_VALUE(p) => Some((
                    p.param_id.to_str().unwrap().to_owned(),
                    p.param_value,
                    p.param_index,
                    p.param_count,
                )),
                _ => None,
            })
            .collect();
        assert_eq!(
            values,
            vec![("SMC_LAM_X".into(), 1.5, 0, 2), ("NDO_L".into(), 5.0, 1, 2)]
        );

        let set = |value: f32| {
            MavMessage::PARAM_SET(PARAM_SET_DATA {
                param_value: value,
                target_system: 1,
                target_component: 1,
                param_id: "SMC_LAM_X".into(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            })
        };
        let out = g.send(&mut gw, &mut v, set(2.5));
        assert_eq!(v.gain, 2.5);
        assert!(matches!(&out[..], [MavMessage::PARAM_VALUE(p)] if p.param_value == 2.5));
        for bad in [99.0, -1.0, f32::NAN, f32::INFINITY] {
            let out = g.send(&mut gw, &mut v, set(bad));
            assert_eq!(v.gain, 2.5, "old value kept after {bad}");
            assert_eq!(texts(&out).len(), 1);
            assert!(out
                .iter()
                .any(|m| matches!(m, MavMessage::PARAM_VALUE(p) if p.param_value == 2.5)));
        }
        let out = g.send(
            &mut gw,
            &mut v,
            MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: 1,
                target_component: 1,
                param_id: "NDO_L".into(),
            }),
        );
        assert!(matches!(&out[..], [MavMessage::PARAM_VALUE(p)] if p.param_index == 1));
        assert_eq!(gw.counters().refused_params, 4);
    }

    #[test]
    fn other_targets_and_unknown_commands() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let mut m = long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]);
        if let MavMessage::COMMAND_LONG(c) = &mut m {
            c.target_system = 42;
        }
        let out = g.send(&mut gw, &mut v, m);
        assert!(out.is_empty());
        assert!(!v.st.armed);
        assert_eq!(gw.counters().other_target, 1);
        let out = g.send(
            &mut gw,
            &mut v,
            long(MavCmd::MAV_CMD_DO_SET_SERVO, [0.0; 7]),
        );
        assert_eq!(
            acks(&out),
            vec![(
                MavCmd::MAV_CMD_DO_SET_SERVO,
                MavResult::MAV_RESULT_UNSUPPORTED
            )]
        );
    }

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
    fn signing_refusals_are_counted_reported_and_not_applied() {
        let key = [9u8; 32];
        let cfg = GatewayConfig {
            signing_key: Some(key),
            ..Default::default()
        };
        let (mut gw, mut v) = (Gateway::new(cfg), mock());
        let mut unsigned = Gcs::new(None);
        unsigned.vehicle = Codec::new(254, 1, Some(key));
        let bytes = unsigned
            .codec
            .encode(&long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]));
        let out = unsigned.decode(gw.handle_datagram(&mut v, &bytes, Duration::ZERO));
        assert!(!v.st.armed);
        assert!(acks(&out).is_empty());
        assert!(
            texts(&out)[0].starts_with("Refused unsigned COMMAND_LONG"),
            "{:?}",
            texts(&out)
        );
        // A second refusal within a second is counted but not reported again.
        let bytes = unsigned
            .codec
            .encode(&long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]));
        let out = gw.handle_datagram(&mut v, &bytes, Duration::from_millis(10));
        assert!(out.is_empty());
        assert_eq!(gw.counters().unsigned, 2);

        let mut signed = Gcs::new(Some(key));
        let bytes = signed
            .codec
            .encode(&long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]));
        let out = signed.decode(gw.handle_datagram(&mut v, &bytes, Duration::from_millis(20)));
        assert_eq!(acks(&out), vec![(ARM, MavResult::MAV_RESULT_ACCEPTED)]);
        assert!(v.st.armed);
        // Replaying the accepted frame: refused.
        v.st.armed = false;
        gw.handle_datagram(&mut v, &bytes, Duration::from_secs(5));
        assert!(!v.st.armed);
        assert_eq!(gw.counters().replayed, 1);
        // Everything the gateway sends is signed: an unsigned-only decoder with signing refuses
        // nothing, a decoder with another key refuses all.
        let other = Codec::new(254, 1, Some([1u8; 32]));
        let frames = gw.poll(&mut v, Duration::from_secs(6));
        assert!(frames
            .iter()
            .all(|f| other.decode_datagram(f).frames.is_empty()));
    }

    #[test]
    fn garbage_is_counted_and_answered_with_nothing() {
        let (mut gw, mut v) = (Gateway::new(Default::default()), mock());
        let mut seed = 12345u32;
        for _ in 0..2000 {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
            let len = 1 + ((seed >> 16) % 300) as usize;
            let bytes: Vec<u8> = (0..len)
                .map(|_| {
                    seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
                    (seed >> 16) as u8
                })
                .collect();
            let out = gw.handle_datagram(&mut v, &bytes, Duration::ZERO);
            assert!(out.is_empty());
        }
        assert_eq!(gw.counters().datagrams, 2000);
        assert_eq!(gw.counters().frames, 0);
        assert_eq!(gw.counters().dropped(), 2000, "{:?}", gw.counters());
        assert!(!v.st.armed);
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
