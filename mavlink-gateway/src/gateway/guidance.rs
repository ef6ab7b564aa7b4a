//! Where the vehicle is told to go: SET_POSITION_TARGET_LOCAL_NED (offboard), DO_REPOSITION
//! (a global position), the arm joints (`MAV_CMD_USER_1`). Every target is checked against
//! the envelope before it reaches the vehicle.

use std::time::Duration;

use mavlink::dialects::common::*;
use mavlink::MavHeader;

use super::{Gateway, Mode};
use crate::frames;
use crate::vehicle::Vehicle;

impl Gateway {
    pub(super) fn setpoint<V: Vehicle>(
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

    /// MAV_CMD_DO_REPOSITION (192), what QGroundControl's "go to" sends: fly to a global
    /// position (altitude AMSL, or above home when `relative`), yaw `yaw` (NaN keeps it).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn reposition<V: Vehicle>(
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

    /// `MAV_CMD_USER_1`: arm joint targets (NaN keeps one).
    pub(super) fn joints<V: Vehicle>(&mut self, v: &mut V, h: MavHeader, cmd: MavCmd, p: [f32; 7]) {
        use MavResult::*;
        let st = v.state();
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
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::*;
    use crate::frames::{self, Home};
    use std::time::Duration;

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
}
