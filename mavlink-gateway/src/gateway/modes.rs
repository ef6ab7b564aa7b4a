//! Arming and flight modes: ARM_DISARM, NAV_TAKEOFF, NAV_LAND, DO_SET_MODE, and the mode
//! transitions that follow the vehicle (take-off reached, landed).

use mavlink::dialects::common::*;
use mavlink::MavHeader;

use super::{Gateway, DEFAULT_TAKEOFF_ALT, FORCE_DISARM};
use crate::vehicle::{Target, Vehicle, VehicleState};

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
    /// Fly the mission (PX4 AUTO.MISSION).
    Mission,
    /// Return to launch and land (PX4 AUTO.RTL).
    Rtl,
}

impl Mode {
    /// PX4 custom mode: `main_mode << 16 | sub_mode << 24`.
    pub fn px4_custom_mode(self) -> u32 {
        let (main, sub) = match self {
            Self::Hold => (4, 3),
            Self::Offboard => (6, 0),
            Self::Takeoff => (4, 2),
            Self::Land => (4, 6),
            Self::Mission => (4, 4),
            Self::Rtl => (4, 5),
        };
        (main << 16) | (sub << 24)
    }

    pub(super) fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Offboard => "offboard",
            Self::Takeoff => "takeoff",
            Self::Land => "land",
            Self::Mission => "mission",
            Self::Rtl => "rtl",
        }
    }
}

impl Gateway {
    /// Mode transitions that follow the vehicle: take-off reached, landed, disarmed elsewhere.
    pub(super) fn supervise<V: Vehicle>(&mut self, v: &mut V, st: &VehicleState) {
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
            Mode::Land | Mode::Rtl if st.touched_down && st.armed => {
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

    pub(super) fn set_mode(&mut self, m: Mode) {
        if m != self.mode {
            let flying = |m: Mode| matches!(m, Mode::Mission | Mode::Rtl);
            if (flying(self.mode) && !flying(m)) || self.mode == Mode::Land {
                // Another mode takes the target: the mission pauses where it was.
                self.missions.exec.interrupt();
            }
            self.mode = m;
            self.text(
                MavSeverity::MAV_SEVERITY_INFO,
                format!("Mode: {}", m.name()),
            );
        }
    }

    /// MAV_CMD_COMPONENT_ARM_DISARM: arm (holding where we are), disarm (on the ground, or forced).
    pub(super) fn arm<V: Vehicle>(&mut self, v: &mut V, h: MavHeader, cmd: MavCmd, p: [f32; 7]) {
        use MavResult::*;
        let st = v.state();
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
                position: above_ground(st.position),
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

    /// MAV_CMD_NAV_TAKEOFF: climb to param7 (AMSL), at least [`DEFAULT_TAKEOFF_ALT`] up.
    pub(super) fn takeoff<V: Vehicle>(
        &mut self,
        v: &mut V,
        h: MavHeader,
        cmd: MavCmd,
        p: [f32; 7],
    ) {
        use MavResult::*;
        let st = v.state();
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

    /// MAV_CMD_NAV_LAND: descend where we are, at the reference's descent limits (as a
    /// mission's landing: 0.7 m/s, 0.5 m/s^2, `mission::reference::Limits`); disarmed once on the
    /// ground. A step target through the hold filter alone would start the descent at
    /// `HOLD_FILTER_WN^2 * height` (5 m/s^2 from 5 m: half the hover thrust cut at once) and
    /// peak at `height * HOLD_FILTER_WN / e` (1.8 m/s from 5 m); with a rotor out on the real
    /// actuators that cut saturated the remaining rotors at 0 N and the vehicle rolled over
    /// (docs/mavlink.md, "The real vehicle").
    pub(super) fn land<V: Vehicle>(&mut self, v: &mut V, h: MavHeader, cmd: MavCmd) {
        use MavResult::*;
        let st = v.state();
        if !st.armed {
            return self.refuse(h, cmd, MAV_RESULT_DENIED, "Land: not armed".into());
        }
        self.ack(h, cmd, MAV_RESULT_ACCEPTED);
        self.land_here(&st);
    }

    /// Enters LAND: the landing procedure from where the vehicle is (started at the next poll).
    fn land_here(&mut self, st: &VehicleState) {
        // set_mode first: leaving a mission interrupts it, which would clear the procedure
        self.set_mode(Mode::Land);
        self.missions.exec.land_here(st);
    }

    pub(super) fn do_set_mode<V: Vehicle>(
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
            (true, 4, 4) => Some(Mode::Mission),
            (true, 4, 5) => Some(Mode::Rtl),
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
        let entered = match mode {
            Mode::Mission => Some(self.enter_mission(st)),
            Mode::Land if st.armed => {
                self.land_here(st);
                Some(Ok(()))
            }
            Mode::Rtl => Some(self.enter_rtl(st)),
            Mode::Hold if matches!(self.mode, Mode::Mission | Mode::Rtl) => {
                // Pause: the reference brakes at the deceleration limit and holds there.
                self.pause_mission(v, st);
                self.ack(h, cmd, MAV_RESULT_ACCEPTED);
                self.set_mode(Mode::Hold);
                return;
            }
            _ => None,
        };
        match entered {
            Some(Ok(())) => return self.ack(h, cmd, MAV_RESULT_ACCEPTED),
            Some(Err(e)) => return self.refuse(h, cmd, MAV_RESULT_DENIED, e),
            None => {}
        }
        let target = match mode {
            Mode::Hold => Some(Target {
                position: above_ground(st.position),
                ..st.target
            }),
            // disarmed: on the ground already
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
}

/// A position to hold "here": the vehicle's position with its height at least 0, the ground. An
/// estimated height a few mm below the ground is the estimator's error, and a hold target below
/// it would make every later target check (`Envelope::check`: altitude >= 0) refuse.
fn above_ground(p: [f32; 3]) -> [f32; 3] {
    [p[0], p[1], p[2].max(0.0)]
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::*;
    use std::time::Duration;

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

    /// regression: an estimated height 3 mm below the ground at arming became the hold target,
    /// and every later joint command was then refused by the envelope (altitude < 0)
    #[test]
    fn arming_with_an_estimate_below_the_ground_holds_on_the_ground() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        v.st.position = [0.1, -0.2, -0.003];
        let out = g.send(&mut gw, &mut v, long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]));
        assert_eq!(acks(&out), vec![(ARM, MavResult::MAV_RESULT_ACCEPTED)]);
        assert_eq!(v.st.target.position, [0.1, -0.2, 0.0]);
        let j = super::super::CMD_SET_JOINTS;
        let out = g.send(&mut gw, &mut v, long(j, [0.3, -0.2, 0., 0., 0., 0., 0.]));
        assert_eq!(acks(&out), vec![(j, MavResult::MAV_RESULT_ACCEPTED)]);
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
}
