//! COMMAND_LONG / COMMAND_INT: the dispatch to each concern, and the COMMAND_ACK.

use mavlink::dialects::common::*;
use mavlink::MavHeader;

use super::{Gateway, CMD_SET_JOINTS};
use crate::vehicle::Vehicle;

impl Gateway {
    pub(super) fn ack(&mut self, header: MavHeader, command: MavCmd, result: MavResult) {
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

    pub(super) fn refuse(
        &mut self,
        header: MavHeader,
        cmd: MavCmd,
        result: MavResult,
        why: String,
    ) {
        self.text(MavSeverity::MAV_SEVERITY_WARNING, why);
        self.ack(header, cmd, result);
    }

    // MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES is deprecated but still sent by older tools.

    // MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES is deprecated but still sent by older tools.
    #[allow(deprecated)]
    pub(super) fn command<V: Vehicle>(
        &mut self,
        v: &mut V,
        h: MavHeader,
        cmd: MavCmd,
        p: [f32; 7],
    ) {
        use MavResult::*;
        log::debug!("{cmd:?} {p:?} at t={:.4}s", v.state().time);
        match cmd {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => self.arm(v, h, cmd, p),
            MavCmd::MAV_CMD_NAV_TAKEOFF => self.takeoff(v, h, cmd, p),
            MavCmd::MAV_CMD_NAV_LAND => self.land(v, h, cmd),
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let st = v.state();
                self.do_set_mode(v, h, cmd, p, &st)
            }
            MavCmd::MAV_CMD_DO_REPOSITION => {
                let (lat, lon) = (f64::from(p[4]), f64::from(p[5]));
                self.reposition(v, h, p[3], lat, lon, p[6], false);
            }
            MavCmd::MAV_CMD_INJECT_FAILURE => self.inject_failure(v, h, cmd, p),
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => self.set_message_interval(h, cmd, p),
            MavCmd::MAV_CMD_REQUEST_MESSAGE | MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.request_message(v, h, cmd, p)
            }
            c if c == CMD_SET_JOINTS => self.joints(v, h, cmd, p),
            MavCmd::MAV_CMD_MISSION_START => self.mission_start(v, h, cmd, p),
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                let st = v.state();
                match self.enter_rtl(&st) {
                    Ok(()) => self.ack(h, cmd, MAV_RESULT_ACCEPTED),
                    Err(e) => self.refuse(h, cmd, MAV_RESULT_DENIED, e),
                }
            }
            MavCmd::MAV_CMD_DO_PAUSE_CONTINUE => self.pause_continue(v, h, cmd, p),
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => self.set_mission_current(h, cmd, p),
            other => self.refuse(
                h,
                other,
                MAV_RESULT_UNSUPPORTED,
                format!("Unsupported command {}", other as u32),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::Gateway;
    use mavlink::dialects::common::*;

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
}
