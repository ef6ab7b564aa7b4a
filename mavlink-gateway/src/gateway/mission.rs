//! The mission microservice as PX4 serves it, and mission mode.
//!
//! - Upload: MISSION_COUNT, then we request each item with MISSION_REQUEST_INT (again after
//!   [`RETRY_INTERVAL`] without an answer, at most [`MAX_RETRIES`] times, then MISSION_ACK
//!   OPERATION_CANCELLED); each MISSION_ITEM_INT (or float MISSION_ITEM) is checked on arrival;
//!   after the last, MISSION_ACK ACCEPTED and the mission is replaced. Any refusal ends the upload
//!   with the MISSION_ACK naming the problem and leaves the stored mission as it was.
//! - Download: MISSION_REQUEST_LIST gets MISSION_COUNT; MISSION_REQUEST_INT and the deprecated
//!   MISSION_REQUEST get MISSION_ITEM_INT (the client retries; we answer every request).
//! - MISSION_CLEAR_ALL, MISSION_SET_CURRENT; fence and rally: uploads refused with
//!   MAV_MISSION_UNSUPPORTED, lists answered with a count of 0.
//! - While a started mission is unfinished (flying or paused), uploads and clears are refused
//!   (MAV_MISSION_DENIED): the mission being flown is never changed under it.
//! - Mission mode (PX4 AUTO.MISSION) and MAV_CMD_MISSION_START fly it; LOITER pauses it,
//!   mission mode resumes; RTL (mode or MAV_CMD_NAV_RETURN_TO_LAUNCH) returns from anywhere.
//! - A rotor that fails (off or stuck) during a mission or return, or the controller reporting a
//!   rotor out or the hover infeasible (`Status::ROTOR_FAILED`, `HOVER_INFEASIBLE`): the vehicle
//!   lands where it is.

use std::time::Duration;

use mavlink::dialects::common::*;
use mavlink::MavHeader;

use super::{Gateway, Mode};
use crate::mission::executor::{Event, Executor, Progress};
use crate::mission::items::{Item, MAX_ITEMS};
use crate::vehicle::{RotorFailure, Vehicle, VehicleState};
use mmuav_core::signals::Status;

/// Time without the next item after which we request it again (wall clock).
pub const RETRY_INTERVAL: Duration = Duration::from_millis(500);
/// Requests for one item before the upload is cancelled.
pub const MAX_RETRIES: u8 = 5;

/// An upload in progress.
#[derive(Debug, Clone)]
struct Upload {
    partner: (u8, u8),
    count: u16,
    items: Vec<Item>,
    last_request: Duration,
    retries: u8,
}

/// Mission storage, transfers and execution state of the gateway.
#[derive(Debug, Clone)]
pub(super) struct Missions {
    pub(super) exec: Executor,
    upload: Option<Upload>,
    /// The partner and count of the last accepted upload (a repeated last item is re-ACKed).
    last_accepted: Option<((u8, u8), u16)>,
}

impl Missions {
    pub(super) fn new(exec: Executor) -> Self {
        Self {
            exec,
            upload: None,
            last_accepted: None,
        }
    }
}

fn partner(h: &MavHeader) -> (u8, u8) {
    (h.system_id as u8, h.component_id)
}

impl Gateway {
    /// A started, unfinished mission with the vehicle armed: uploads and clears are refused.
    /// (Once disarmed, e.g. landed by hand after a pause, a new mission may replace it.)
    fn mission_flying(&self) -> bool {
        self.missions.exec.in_progress() && self.last_armed
    }

    fn mission_ack(&mut self, to: (u8, u8), kind: MavMissionType, result: MavMissionResult) {
        self.out.push(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: to.0,
            target_component: to.1,
            mavtype: result,
            mission_type: kind,
            ..Default::default()
        }));
    }

    fn mission_refuse(
        &mut self,
        to: (u8, u8),
        kind: MavMissionType,
        result: MavMissionResult,
        why: String,
    ) {
        self.counters.refused_mission += 1;
        self.text(MavSeverity::MAV_SEVERITY_WARNING, why);
        self.mission_ack(to, kind, result);
    }

    fn request_item(&mut self, to: (u8, u8), seq: u16) {
        self.out
            .push(MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: to.0,
                target_component: to.1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            }));
    }

    /// The MISSION_* messages (MISSION_SET_CURRENT is deprecated but still sent).
    #[allow(deprecated)]
    pub(super) fn mission_message(&mut self, h: MavHeader, msg: &MavMessage, now: Duration) {
        use MavMissionResult::*;
        use MavMissionType::*;
        let from = partner(&h);
        match msg {
            MavMessage::MISSION_COUNT(c) => self.mission_count(from, c, now),
            MavMessage::MISSION_ITEM_INT(m) => {
                self.mission_item(from, m.mission_type, Item::from_int(m), now)
            }
            #[allow(deprecated)]
            MavMessage::MISSION_ITEM(m) => {
                self.mission_item(from, m.mission_type, Item::from_float(m), now)
            }
            MavMessage::MISSION_REQUEST_LIST(r) => {
                let count = if r.mission_type == MAV_MISSION_TYPE_MISSION {
                    self.missions.exec.items().len() as u16
                } else {
                    0 // no fence, no rally points: nothing to list
                };
                self.out.push(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count,
                    target_system: from.0,
                    target_component: from.1,
                    mission_type: r.mission_type,
                    ..Default::default()
                }));
            }
            MavMessage::MISSION_REQUEST_INT(r) => self.send_item(from, r.mission_type, r.seq),
            #[allow(deprecated)]
            MavMessage::MISSION_REQUEST(r) => self.send_item(from, r.mission_type, r.seq),
            MavMessage::MISSION_CLEAR_ALL(c) => {
                let ours = matches!(
                    c.mission_type,
                    MAV_MISSION_TYPE_MISSION | MAV_MISSION_TYPE_ALL
                );
                if ours && self.mission_flying() {
                    return self.mission_refuse(
                        from,
                        c.mission_type,
                        MAV_MISSION_DENIED,
                        "Mission clear refused: mission in progress".into(),
                    );
                }
                if ours {
                    self.missions.exec.load(Vec::new());
                    self.missions.upload = None;
                    self.text(MavSeverity::MAV_SEVERITY_INFO, "Mission cleared".into());
                }
                // Fence and rally: nothing is stored, so clearing them succeeds.
                self.mission_ack(from, c.mission_type, MAV_MISSION_ACCEPTED);
            }
            MavMessage::MISSION_SET_CURRENT(s) => {
                if usize::from(s.seq) < self.missions.exec.items().len() {
                    self.missions.exec.set_current(s.seq);
                    self.push_mission_current();
                } else {
                    self.counters.refused_mission += 1;
                    self.text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        format!("Mission: no item {}", s.seq),
                    );
                }
            }
            // From the client of an upload: it cancels (MAVSDK's cancel_mission_upload sends
            // OPERATION_CANCELLED); the stored mission stays. Otherwise the end of a download.
            MavMessage::MISSION_ACK(_) => {
                if self
                    .missions
                    .upload
                    .as_ref()
                    .is_some_and(|u| u.partner == from)
                {
                    self.missions.upload = None;
                    self.text(
                        MavSeverity::MAV_SEVERITY_INFO,
                        "Mission upload cancelled; mission kept".into(),
                    );
                }
            }
            _ => self.counters.ignored += 1,
        }
    }

    fn mission_count(&mut self, from: (u8, u8), c: &MISSION_COUNT_DATA, now: Duration) {
        use MavMissionResult::*;
        let kind = c.mission_type;
        if kind != MavMissionType::MAV_MISSION_TYPE_MISSION {
            return self.mission_refuse(
                from,
                kind,
                MAV_MISSION_UNSUPPORTED,
                format!("Mission type {} not served (fence/rally)", kind as u32),
            );
        }
        if self.mission_flying() {
            return self.mission_refuse(
                from,
                kind,
                MAV_MISSION_DENIED,
                "Mission upload refused: mission in progress".into(),
            );
        }
        if let Some(u) = &self.missions.upload {
            if u.partner != from {
                return self.mission_refuse(
                    from,
                    kind,
                    MAV_MISSION_DENIED,
                    "Mission upload refused: another upload in progress".into(),
                );
            }
        }
        if c.count > MAX_ITEMS {
            return self.mission_refuse(
                from,
                kind,
                MAV_MISSION_NO_SPACE,
                format!("Mission of {} items: at most {MAX_ITEMS}", c.count),
            );
        }
        if c.count == 0 {
            self.missions.upload = None;
            self.missions.exec.load(Vec::new());
            self.missions.last_accepted = Some((from, 0));
            return self.mission_ack(from, kind, MAV_MISSION_ACCEPTED);
        }
        self.missions.upload = Some(Upload {
            partner: from,
            count: c.count,
            items: Vec::with_capacity(usize::from(c.count)),
            last_request: now,
            retries: 0,
        });
        self.request_item(from, 0);
    }

    fn mission_item(&mut self, from: (u8, u8), kind: MavMissionType, item: Item, now: Duration) {
        use MavMissionResult::*;
        let Some(mut u) = self.missions.upload.take() else {
            if self.missions.last_accepted == Some((from, item.seq + 1)) {
                // Our ACK was lost and the client sends the last item again.
                return self.mission_ack(from, kind, MAV_MISSION_ACCEPTED);
            }
            self.counters.ignored += 1;
            return;
        };
        if u.partner != from || kind != MavMissionType::MAV_MISSION_TYPE_MISSION {
            self.missions.upload = Some(u);
            self.counters.ignored += 1;
            return;
        }
        let expected = u.items.len() as u16;
        if item.seq < expected {
            // A repeat (our request crossed it): ask again for the one we need.
            let to = u.partner;
            u.last_request = now;
            self.missions.upload = Some(u);
            return self.request_item(to, expected);
        }
        if item.seq > expected {
            return self.mission_refuse(
                from,
                kind,
                MAV_MISSION_INVALID_SEQUENCE,
                format!(
                    "Mission upload: got item {} expecting {expected}; mission kept",
                    item.seq
                ),
            );
        }
        if let Err(r) = item.check(u.count, &self.cfg.home, &self.cfg.envelope) {
            return self.mission_refuse(from, kind, r.result, format!("Mission: {}", r.why));
        }
        u.items.push(item);
        if u.items.len() < usize::from(u.count) {
            let (to, next) = (u.partner, u.items.len() as u16);
            u.last_request = now;
            u.retries = 0;
            self.missions.upload = Some(u);
            return self.request_item(to, next);
        }
        let n = u.count;
        self.missions.exec.load(u.items);
        self.missions.last_accepted = Some((from, n));
        self.mission_ack(from, kind, MAV_MISSION_ACCEPTED);
        self.text(
            MavSeverity::MAV_SEVERITY_INFO,
            format!("Mission: {n} items accepted"),
        );
    }

    fn send_item(&mut self, to: (u8, u8), kind: MavMissionType, seq: u16) {
        let items = self.missions.exec.items();
        let item = (kind == MavMissionType::MAV_MISSION_TYPE_MISSION)
            .then(|| items.get(usize::from(seq)).copied())
            .flatten();
        match item {
            Some(mut it) => {
                it.current = u8::from(seq == self.missions.exec.current());
                self.out
                    .push(MavMessage::MISSION_ITEM_INT(it.to_int(to.0, to.1)));
            }
            None => self.mission_refuse(
                to,
                kind,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                format!("Mission: no item {seq} to send"),
            ),
        }
    }

    /// Upload time-outs (re-requests, then cancellation).
    pub(super) fn mission_timeouts(&mut self, now: Duration) {
        let Some(mut u) = self.missions.upload.take() else {
            return;
        };
        if now < u.last_request + RETRY_INTERVAL {
            self.missions.upload = Some(u);
            return;
        }
        let next = u.items.len() as u16;
        if u.retries >= MAX_RETRIES {
            self.counters.refused_mission += 1;
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("Mission upload timed out at item {next}; mission kept"),
            );
            return self.mission_ack(
                u.partner,
                MavMissionType::MAV_MISSION_TYPE_MISSION,
                MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
            );
        }
        u.retries += 1;
        u.last_request = now;
        let to = u.partner;
        self.missions.upload = Some(u);
        self.request_item(to, next);
    }

    /// MAV_CMD_MISSION_START: param1 the first item (NaN or 0: from the start).
    pub(super) fn mission_start<V: Vehicle>(
        &mut self,
        v: &mut V,
        h: MavHeader,
        cmd: MavCmd,
        p: [f32; 7],
    ) {
        use MavResult::*;
        let n = self.missions.exec.items().len();
        let first = if p[0].is_nan() { 0.0 } else { p[0] };
        if n == 0 {
            return self.refuse(
                h,
                cmd,
                MAV_RESULT_DENIED,
                "Mission start: no mission".into(),
            );
        }
        if !(first >= 0.0 && first.fract() == 0.0 && (first as usize) < n) {
            return self.refuse(
                h,
                cmd,
                MAV_RESULT_DENIED,
                format!("Mission start: no item {first}"),
            );
        }
        if !v.state().armed {
            return self.refuse(h, cmd, MAV_RESULT_DENIED, "Mission start: not armed".into());
        }
        self.missions.exec.start(first as u16);
        self.ack(h, cmd, MAV_RESULT_ACCEPTED);
        self.set_mode(Mode::Mission);
    }

    /// Mission mode selected (DO_SET_MODE, or DO_PAUSE_CONTINUE continue): resume or start.
    pub(super) fn enter_mission(&mut self, st: &VehicleState) -> Result<(), String> {
        if self.missions.exec.items().is_empty() {
            return Err("Mission: no mission".into());
        }
        if !st.armed {
            return Err("Mission: not armed".into());
        }
        self.missions.exec.resume();
        self.set_mode(Mode::Mission);
        Ok(())
    }

    /// Return to launch from anywhere (RTL mode, MAV_CMD_NAV_RETURN_TO_LAUNCH).
    pub(super) fn enter_rtl(&mut self, st: &VehicleState) -> Result<(), String> {
        if !st.armed {
            return Err("RTL: not armed".into());
        }
        self.set_mode(Mode::Rtl);
        self.missions.exec.return_to_launch(st);
        Ok(())
    }

    /// LOITER while flying a mission or a return: brake and hold.
    pub(super) fn pause_mission<V: Vehicle>(&mut self, v: &mut V, st: &VehicleState) {
        self.missions.exec.pause(v, st);
    }

    /// MAV_CMD_DO_SET_MISSION_CURRENT: param1 the item to continue from.
    pub(super) fn set_mission_current(&mut self, h: MavHeader, cmd: MavCmd, p: [f32; 7]) {
        let n = self.missions.exec.items().len();
        if p[0] >= 0.0 && p[0].fract() == 0.0 && (p[0] as usize) < n {
            self.missions.exec.set_current(p[0] as u16);
            self.ack(h, cmd, MavResult::MAV_RESULT_ACCEPTED);
            self.push_mission_current();
        } else {
            self.refuse(
                h,
                cmd,
                MavResult::MAV_RESULT_DENIED,
                format!("Mission: no item {}", p[0]),
            );
        }
    }

    /// MAV_CMD_DO_PAUSE_CONTINUE: param1 0 pauses the mission (LOITER), 1 continues it.
    pub(super) fn pause_continue<V: Vehicle>(
        &mut self,
        v: &mut V,
        h: MavHeader,
        cmd: MavCmd,
        p: [f32; 7],
    ) {
        use MavResult::*;
        let st = v.state();
        if p[0] == 0.0 && matches!(self.mode, Mode::Mission | Mode::Rtl) {
            self.pause_mission(v, &st);
            self.ack(h, cmd, MAV_RESULT_ACCEPTED);
            self.set_mode(Mode::Hold);
        } else if p[0] == 1.0 && self.missions.exec.progress() == Progress::Paused {
            match self.enter_mission(&st) {
                Ok(()) => self.ack(h, cmd, MAV_RESULT_ACCEPTED),
                Err(e) => self.refuse(h, cmd, MAV_RESULT_DENIED, e),
            }
        } else {
            self.refuse(
                h,
                cmd,
                MAV_RESULT_DENIED,
                format!("Pause/continue {}: nothing to do", p[0]),
            );
        }
    }

    /// The per-poll part: time-outs, the mission or procedure, a failed rotor.
    pub(super) fn mission_poll<V: Vehicle>(&mut self, v: &mut V, st: &VehicleState, now: Duration) {
        self.mission_timeouts(now);
        let flying = matches!(self.mode, Mode::Mission | Mode::Rtl);
        if flying && !st.armed {
            // Disarmed under it (forced, or the simulation stopped): nothing left to fly.
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                "Mission: disarmed, holding".into(),
            );
            self.set_mode(Mode::Hold);
            return;
        }
        if flying && !st.on_ground {
            if let Some(why) = land_reason(st) {
                self.text(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    format!("Mission: {why}, landing"),
                );
                self.missions.exec.land_here(st);
                self.mode = Mode::Land;
                self.text(MavSeverity::MAV_SEVERITY_INFO, "Mode: land".into());
            }
        }
        let events = match self.mode {
            Mode::Mission => self.missions.exec.tick(v, st),
            Mode::Rtl | Mode::Land => self.missions.exec.tick_procedure(v, st),
            _ => Vec::new(),
        };
        for e in events {
            match e {
                Event::Current(_) => self.push_mission_current(),
                Event::Reached(seq) => {
                    self.out.push(MavMessage::MISSION_ITEM_REACHED(
                        MISSION_ITEM_REACHED_DATA { seq },
                    ));
                    self.text(
                        MavSeverity::MAV_SEVERITY_INFO,
                        format!("Reached item {seq}"),
                    );
                }
                Event::Finished => {
                    self.text(MavSeverity::MAV_SEVERITY_INFO, "Mission finished".into());
                    self.push_mission_current();
                    self.set_mode(Mode::Hold);
                }
                Event::ProcedureDone => {}
                Event::Disarmed => {
                    self.text(MavSeverity::MAV_SEVERITY_INFO, "Landed".into());
                    self.last_armed = false;
                    self.text(MavSeverity::MAV_SEVERITY_INFO, "Disarmed".into());
                }
                Event::Text(s, t) => self.text(s, t),
            }
        }
    }

    /// MISSION_CURRENT (also streamed at 1 Hz).
    pub(super) fn push_mission_current(&mut self) {
        let exec = &self.missions.exec;
        let total = exec.items().len() as u16;
        let state = if total == 0 {
            MissionState::MISSION_STATE_NO_MISSION
        } else {
            match exec.progress() {
                Progress::NotStarted => MissionState::MISSION_STATE_NOT_STARTED,
                Progress::Active if self.mode == Mode::Mission => {
                    MissionState::MISSION_STATE_ACTIVE
                }
                Progress::Active | Progress::Paused => MissionState::MISSION_STATE_PAUSED,
                Progress::Complete => MissionState::MISSION_STATE_COMPLETE,
            }
        };
        self.out
            .push(MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
                seq: exec.current(),
                total: if total == 0 { u16::MAX } else { total },
                mission_state: state,
                mission_mode: if self.mode == Mode::Mission { 1 } else { 2 },
                ..Default::default()
            }));
    }
}

/// Why a mission or return must give way to a landing where the vehicle is, if it must: a
/// rotor off or stuck (injected), a rotor the controller counts as failed (told or found by its
/// rotor monitor, `Status::ROTOR_FAILED`), or a hover the controller reports infeasible
/// (`Status::HOVER_INFEASIBLE`: the rotors left cannot hold the weight with the torques needed,
/// and the core already descends level at full thrust). A degraded rotor with the hover still
/// feasible goes on.
fn land_reason(st: &VehicleState) -> Option<String> {
    if let Some(r) = st
        .rotor_failure
        .iter()
        .position(|f| matches!(f, RotorFailure::Off | RotorFailure::Stuck))
    {
        return Some(format!("motor {} failed", r + 1));
    }
    if st.status & Status::HOVER_INFEASIBLE.0 != 0 {
        return Some("hover infeasible".into());
    }
    if st.status & Status::ROTOR_FAILED.0 != 0 {
        return Some("rotor out (controller)".into());
    }
    None
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::*;
    use super::{Progress, Status, MAX_ITEMS, MAX_RETRIES};
    use crate::frames::{self, Home};
    use std::time::Duration;

    const MISSION: MavMissionType = MavMissionType::MAV_MISSION_TYPE_MISSION;

    /// A MISSION_ITEM_INT `north` m north of home at `alt` m above it.
    #[allow(deprecated)]
    fn item(
        seq: u16,
        command: MavCmd,
        north: f64,
        alt: f32,
        params: [f32; 4],
    ) -> MISSION_ITEM_INT_DATA {
        let home = Home::default();
        let lat = home.lat + (north / frames::EARTH_RADIUS).to_degrees();
        MISSION_ITEM_INT_DATA {
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            x: (lat * 1e7).round() as i32,
            y: (home.lon * 1e7).round() as i32,
            z: alt,
            seq,
            command,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            current: 0,
            autocontinue: 1,
            mission_type: MISSION,
        }
    }

    fn do_item(seq: u16, command: MavCmd, params: [f32; 4]) -> MISSION_ITEM_INT_DATA {
        MISSION_ITEM_INT_DATA {
            x: 0,
            y: 0,
            z: 0.0,
            frame: MavFrame::MAV_FRAME_MISSION,
            ..item(seq, command, 0.0, 0.0, params)
        }
    }

    fn item_msg(it: &MISSION_ITEM_INT_DATA) -> MavMessage {
        MavMessage::MISSION_ITEM_INT(it.clone())
    }

    fn count(n: u16) -> MavMessage {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: n,
            target_system: 1,
            target_component: 1,
            mission_type: MISSION,
            ..Default::default()
        })
    }

    fn requests(out: &[MavMessage]) -> Vec<u16> {
        out.iter()
            .filter_map(|m| match m {
                MavMessage::MISSION_REQUEST_INT(r) => Some(r.seq),
                _ => None,
            })
            .collect()
    }

    fn mission_acks(out: &[MavMessage]) -> Vec<MavMissionResult> {
        out.iter()
            .filter_map(|m| match m {
                MavMessage::MISSION_ACK(a) => Some(a.mavtype),
                _ => None,
            })
            .collect()
    }

    /// takeoff 3 m, waypoint 10 m north (hold 1 s), change speed, jump back to 1 once, land.
    fn plan() -> Vec<MISSION_ITEM_INT_DATA> {
        let nan = f32::NAN;
        vec![
            item(
                0,
                MavCmd::MAV_CMD_NAV_TAKEOFF,
                0.0,
                3.0,
                [0.0, 0.0, 0.0, nan],
            ),
            item(
                1,
                MavCmd::MAV_CMD_NAV_WAYPOINT,
                10.0,
                3.0,
                [1.0, 0.3, 0.0, nan],
            ),
            do_item(2, MavCmd::MAV_CMD_DO_CHANGE_SPEED, [1.0, 3.0, -1.0, 0.0]),
            do_item(3, MavCmd::MAV_CMD_DO_JUMP, [1.0, 1.0, 0.0, 0.0]),
            item(4, MavCmd::MAV_CMD_NAV_LAND, 10.0, 0.0, [0.0, 0.0, 0.0, nan]),
        ]
    }

    fn upload(
        g: &mut Gcs,
        gw: &mut Gateway,
        v: &mut Mock,
        items: &[MISSION_ITEM_INT_DATA],
    ) -> Vec<MavMessage> {
        let mut out = g.send(gw, v, count(items.len() as u16));
        for it in items {
            assert_eq!(requests(&out), vec![it.seq], "{out:?}");
            out = g.send(gw, v, item_msg(it));
        }
        out
    }

    #[test]
    fn upload_then_download_gives_every_field_back() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let items = plan();
        let out = upload(&mut g, &mut gw, &mut v, &items);
        assert_eq!(
            mission_acks(&out),
            vec![MavMissionResult::MAV_MISSION_ACCEPTED]
        );
        let out = g.send(
            &mut gw,
            &mut v,
            MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: MISSION,
            }),
        );
        assert!(matches!(&out[..], [MavMessage::MISSION_COUNT(c)] if c.count == 5));
        for (i, want) in items.iter().enumerate() {
            // The deprecated MISSION_REQUEST is answered with MISSION_ITEM_INT too.
            #[allow(deprecated)]
            let req = if i % 2 == 0 {
                MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                    seq: i as u16,
                    target_system: 1,
                    target_component: 1,
                    mission_type: MISSION,
                })
            } else {
                MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
                    seq: i as u16,
                    target_system: 1,
                    target_component: 1,
                    mission_type: MISSION,
                })
            };
            let out = g.send(&mut gw, &mut v, req);
            let [MavMessage::MISSION_ITEM_INT(got)] = &out[..] else {
                panic!("{out:?}")
            };
            let mut want = want.clone();
            want.target_system = 255;
            want.target_component = 190;
            want.current = u8::from(i == 0);
            // NaN != NaN: compare the bits.
            let bits = |m: &MISSION_ITEM_INT_DATA| {
                format!(
                    "{:?} {:?}",
                    [m.param1, m.param2, m.param3, m.param4].map(f32::to_bits),
                    (
                        m.x,
                        m.y,
                        m.z.to_bits(),
                        m.seq,
                        m.command,
                        m.frame,
                        m.current,
                        m.autocontinue,
                        m.mission_type,
                        m.target_system,
                        m.target_component
                    )
                )
            };
            assert_eq!(bits(got), bits(&want));
        }
        let out = g.send(
            &mut gw,
            &mut v,
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq: 5,
                target_system: 1,
                target_component: 1,
                mission_type: MISSION,
            }),
        );
        assert_eq!(
            mission_acks(&out),
            vec![MavMissionResult::MAV_MISSION_INVALID_SEQUENCE]
        );
    }

    #[test]
    fn bad_uploads_are_refused_and_the_mission_kept() {
        use MavMissionResult::*;
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let items = plan();
        upload(&mut g, &mut gw, &mut v, &items);
        let kept = gw.missions.exec.items().to_vec();
        // A gap: item 2 when 1 was asked for.
        let out = g.send(&mut gw, &mut v, count(3));
        assert_eq!(requests(&out), vec![0]);
        g.send(&mut gw, &mut v, item_msg(&items[0]));
        let out = g.send(&mut gw, &mut v, item_msg(&items[2]));
        assert_eq!(mission_acks(&out), vec![MAV_MISSION_INVALID_SEQUENCE]);
        assert!(texts(&out)[0].contains("expecting 1"), "{:?}", texts(&out));
        // A repeat of the item just sent gets the request again (not a refusal).
        g.send(&mut gw, &mut v, count(2));
        g.send(&mut gw, &mut v, item_msg(&items[0]));
        let out = g.send(&mut gw, &mut v, item_msg(&items[0]));
        assert_eq!((requests(&out), mission_acks(&out)), (vec![1], vec![]));
        // Unsupported command, bad latitude, altitude out of the envelope.
        let nan = f32::NAN;
        let mut servo = do_item(1, MavCmd::MAV_CMD_DO_SET_SERVO, [1.0, 1500.0, 0.0, 0.0]);
        servo.seq = 1;
        let out = g.send(&mut gw, &mut v, MavMessage::MISSION_ITEM_INT(servo));
        assert_eq!(mission_acks(&out), vec![MAV_MISSION_UNSUPPORTED]);
        for (bad, want) in [
            (
                MISSION_ITEM_INT_DATA {
                    x: 950_000_000,
                    ..item(
                        0,
                        MavCmd::MAV_CMD_NAV_WAYPOINT,
                        0.0,
                        3.0,
                        [0.0, 0.0, 0.0, nan],
                    )
                },
                MAV_MISSION_INVALID_PARAM5_X,
            ),
            (
                item(
                    0,
                    MavCmd::MAV_CMD_NAV_WAYPOINT,
                    0.0,
                    80.0,
                    [0.0, 0.0, 0.0, nan],
                ),
                MAV_MISSION_INVALID_PARAM7,
            ),
            (
                item(
                    0,
                    MavCmd::MAV_CMD_NAV_WAYPOINT,
                    500.0,
                    3.0,
                    [0.0, 0.0, 0.0, nan],
                ),
                MAV_MISSION_INVALID_PARAM5_X,
            ),
        ] {
            g.send(&mut gw, &mut v, count(1));
            let out = g.send(&mut gw, &mut v, MavMessage::MISSION_ITEM_INT(bad));
            assert_eq!(mission_acks(&out), vec![want]);
        }
        // Too many items; fence and rally are not served.
        let out = g.send(&mut gw, &mut v, count(MAX_ITEMS + 1));
        assert_eq!(mission_acks(&out), vec![MAV_MISSION_NO_SPACE]);
        for kind in [
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            MavMissionType::MAV_MISSION_TYPE_RALLY,
        ] {
            let out = g.send(
                &mut gw,
                &mut v,
                MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count: 1,
                    target_system: 1,
                    target_component: 1,
                    mission_type: kind,
                    ..Default::default()
                }),
            );
            assert!(
                matches!(&out[..], [MavMessage::STATUSTEXT(_), MavMessage::MISSION_ACK(a)]
                if a.mavtype == MAV_MISSION_UNSUPPORTED && a.mission_type == kind),
                "{out:?}"
            );
        }
        assert_eq!(
            format!("{:?}", gw.missions.exec.items()),
            format!("{kept:?}"),
            "every refusal kept the mission"
        );
        assert!(gw.counters().refused_mission >= 8);
    }

    /// The client goes quiet half way: the request is repeated every RETRY_INTERVAL, then the
    /// upload is cancelled with OPERATION_CANCELLED and the stored mission stays.
    #[test]
    fn an_interrupted_upload_times_out() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let items = plan();
        upload(&mut g, &mut gw, &mut v, &items[..2]);
        assert_eq!(gw.missions.exec.items().len(), 2);
        g.send(&mut gw, &mut v, count(5));
        g.send(&mut gw, &mut v, item_msg(&items[0]));
        let (mut re, mut acks) = (Vec::new(), Vec::new());
        for ms in (0..5000).step_by(50) {
            let out = g.decode(gw.poll(&mut v, Duration::from_millis(ms)));
            re.extend(requests(&out));
            acks.extend(mission_acks(&out));
        }
        assert_eq!(re, vec![1; usize::from(MAX_RETRIES)]);
        assert_eq!(
            acks,
            vec![MavMissionResult::MAV_MISSION_OPERATION_CANCELLED]
        );
        assert_eq!(gw.missions.exec.items().len(), 2);
        // The late item is not taken into a new mission.
        g.send(&mut gw, &mut v, item_msg(&items[1]));
        assert_eq!(gw.missions.exec.items().len(), 2);
        // The client cancels an upload half way with a MISSION_ACK: no more requests.
        g.send(&mut gw, &mut v, count(5));
        g.send(&mut gw, &mut v, item_msg(&items[0]));
        let out = g.send(
            &mut gw,
            &mut v,
            MavMessage::MISSION_ACK(MISSION_ACK_DATA {
                target_system: 1,
                target_component: 1,
                mavtype: MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                mission_type: MISSION,
                ..Default::default()
            }),
        );
        assert_eq!(
            texts(&out),
            vec!["Mission upload cancelled; mission kept".to_string()]
        );
        let out = g.decode(gw.poll(&mut v, Duration::from_secs(60)));
        assert!(requests(&out).is_empty() && mission_acks(&out).is_empty());
        assert_eq!(gw.missions.exec.items().len(), 2);
    }

    fn fly(
        gw: &mut Gateway,
        v: &mut Mock,
        g: &Gcs,
        seconds: f64,
        t0: &mut Duration,
    ) -> Vec<MavMessage> {
        let mut out = Vec::new();
        for _ in 0..(seconds / v.dt()) as usize {
            v.step();
            *t0 += Duration::from_millis(10);
            out.extend(g.decode(gw.poll(v, *t0)));
        }
        out
    }

    fn reached(out: &[MavMessage]) -> Vec<u16> {
        out.iter()
            .filter_map(|m| match m {
                MavMessage::MISSION_ITEM_REACHED(r) => Some(r.seq),
                _ => None,
            })
            .collect()
    }

    const ARM: MavCmd = MavCmd::MAV_CMD_COMPONENT_ARM_DISARM;

    /// Flies the plan on the mock: items reached in order, the jump taken once, landed and
    /// disarmed at the end; a second upload and a clear during the flight are refused.
    #[test]
    fn a_mission_flies_in_order_with_the_jump_once() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let items = plan();
        upload(&mut g, &mut gw, &mut v, &items);
        let start = MavCmd::MAV_CMD_MISSION_START;
        let out = g.send(&mut gw, &mut v, long(start, [0.0; 7]));
        assert_eq!(
            acks(&out),
            vec![(start, MavResult::MAV_RESULT_DENIED)],
            "not armed"
        );
        g.send(&mut gw, &mut v, long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]));
        let out = g.send(&mut gw, &mut v, long(start, [0.0; 7]));
        assert_eq!(acks(&out), vec![(start, MavResult::MAV_RESULT_ACCEPTED)]);
        assert_eq!(gw.mode(), Mode::Mission);
        let mut t = Duration::ZERO;
        let mut out = fly(&mut gw, &mut v, &g, 8.0, &mut t);
        assert_eq!(reached(&out), vec![0], "{:?}", texts(&out));
        // In flight: a new upload and a clear are refused, the mission untouched.
        let o = g.send_at(&mut gw, &mut v, count(1), t);
        assert_eq!(mission_acks(&o), vec![MavMissionResult::MAV_MISSION_DENIED]);
        let o = g.send_at(
            &mut gw,
            &mut v,
            MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: MISSION,
            }),
            t,
        );
        assert_eq!(mission_acks(&o), vec![MavMissionResult::MAV_MISSION_DENIED]);
        assert_eq!(gw.missions.exec.items().len(), 5);
        out.extend(fly(&mut gw, &mut v, &g, 120.0, &mut t));
        assert_eq!(
            reached(&out),
            vec![0, 1, 2, 1, 2, 3, 4],
            "{:?}",
            texts(&out)
        );
        assert!(texts(&out).contains(&"Mission finished".to_string()));
        assert!(!v.st.armed && v.st.on_ground);
        assert_eq!(gw.mode(), Mode::Hold);
        let p = v.st.position;
        assert!(
            (p[0] - 10.0).abs() < 0.05 && p[1].abs() < 0.05 && p[2] == 0.0,
            "{p:?}"
        );
        assert_eq!(
            gw.missions.exec.limits().speed_xy,
            3.0,
            "DO_CHANGE_SPEED applied"
        );
        // MISSION_CURRENT says complete, at the last item.
        let mc = out.iter().rev().find_map(|m| match m {
            MavMessage::MISSION_CURRENT(c) => Some(c.clone()),
            _ => None,
        });
        let mc = mc.expect("MISSION_CURRENT");
        assert_eq!(
            (mc.seq, mc.total, mc.mission_state),
            (4, 5, MissionState::MISSION_STATE_COMPLETE)
        );
        // Now an upload is accepted again.
        let o = upload(&mut g, &mut gw, &mut v, &items[..1]);
        assert_eq!(
            mission_acks(&o),
            vec![MavMissionResult::MAV_MISSION_ACCEPTED]
        );
    }

    /// LOITER pauses (the vehicle stays), mission mode resumes at the same item; RTL from the
    /// middle goes home and lands; a motor off during a mission lands where it is.
    #[test]
    fn pause_resume_rtl_and_a_rotor_failure() {
        let set_mode = |main: f32, sub: f32| {
            long(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, main, sub, 0., 0., 0., 0.],
            )
        };
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        upload(&mut g, &mut gw, &mut v, &plan());
        g.send(&mut gw, &mut v, long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]));
        let out = g.send(&mut gw, &mut v, set_mode(4.0, 4.0));
        assert_eq!(
            acks(&out),
            vec![(MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED)]
        );
        let mut t = Duration::ZERO;
        let out = fly(&mut gw, &mut v, &g, 12.0, &mut t);
        assert_eq!(reached(&out), vec![0]);
        assert_eq!(gw.missions.exec.current(), 1);
        g.send_at(&mut gw, &mut v, set_mode(4.0, 3.0), t);
        assert_eq!(gw.mode(), Mode::Hold);
        fly(&mut gw, &mut v, &g, 0.1, &mut t); // the mock jumps to where the brake stops
        let held = v.st.position;
        let out = fly(&mut gw, &mut v, &g, 30.0, &mut t);
        assert!(reached(&out).is_empty());
        assert_eq!(v.st.position, held, "paused");
        g.send_at(&mut gw, &mut v, set_mode(4.0, 4.0), t);
        let mut got = Vec::new();
        for _ in 0..200 {
            got.extend(reached(&fly(&mut gw, &mut v, &g, 0.1, &mut t)));
            if !got.is_empty() {
                break;
            }
        }
        assert_eq!(got[0], 1, "resumed at item 1");
        // RTL from here: home, on the ground, disarmed.
        let rtl = MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH;
        let out = g.send_at(&mut gw, &mut v, long(rtl, [0.0; 7]), t);
        assert_eq!(
            acks(&out),
            vec![(rtl, MavResult::MAV_RESULT_ACCEPTED)],
            "{:?} {:?}",
            texts(&out),
            v.st
        );
        assert_eq!(gw.mode(), Mode::Rtl);
        fly(&mut gw, &mut v, &g, 60.0, &mut t);
        assert!(!v.st.armed && v.st.on_ground, "{:?}", v.st);
        assert!(v.st.position[0].abs() < 0.01 && v.st.position[1].abs() < 0.01);
        // The mission was left unfinished, but on the ground and disarmed a new one may replace
        // it; armed and flying it is refused (the other tests).
        assert_eq!(gw.missions.exec.progress(), Progress::Paused);
        let o = upload(&mut g, &mut gw, &mut v, &plan());
        assert_eq!(
            mission_acks(&o),
            vec![MavMissionResult::MAV_MISSION_ACCEPTED]
        );

        // Again, and a motor off in flight: land where it is.
        g.send_at(&mut gw, &mut v, long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]), t);
        g.send_at(
            &mut gw,
            &mut v,
            long(MavCmd::MAV_CMD_MISSION_START, [0.0; 7]),
            t,
        );
        fly(&mut gw, &mut v, &g, 14.0, &mut t);
        let motor = FailureUnit::FAILURE_UNIT_SYSTEM_MOTOR as u32 as f32;
        let off = FailureType::FAILURE_TYPE_OFF as u32 as f32;
        g.send_at(
            &mut gw,
            &mut v,
            long(
                MavCmd::MAV_CMD_INJECT_FAILURE,
                [motor, off, 2.0, 0., 0., 0., 0.],
            ),
            t,
        );
        let here = v.st.position;
        let out = fly(&mut gw, &mut v, &g, 30.0, &mut t);
        assert!(
            texts(&out).contains(&"Mission: motor 2 failed, landing".to_string()),
            "{:?}",
            texts(&out)
        );
        assert!(!v.st.armed && v.st.on_ground);
        assert!(
            (v.st.position[0] - here[0]).abs() < 0.01,
            "landed where it was"
        );
    }
    /// The controller's own verdicts end a mission too: `HOVER_INFEASIBLE` (a degraded rotor
    /// the gateway was not told of) and `ROTOR_FAILED`; a status without them goes on.
    #[test]
    fn the_controllers_verdict_lands_a_mission() {
        for (bit, why) in [
            (
                Status::HOVER_INFEASIBLE,
                "Mission: hover infeasible, landing",
            ),
            (
                Status::ROTOR_FAILED,
                "Mission: rotor out (controller), landing",
            ),
        ] {
            let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
            upload(&mut g, &mut gw, &mut v, &plan());
            g.send(&mut gw, &mut v, long(ARM, [1.0, 0., 0., 0., 0., 0., 0.]));
            g.send(
                &mut gw,
                &mut v,
                long(MavCmd::MAV_CMD_MISSION_START, [0.0; 7]),
            );
            let mut t = Duration::ZERO;
            // another flag (saturation) does not stop it
            v.st.status = Status::ALLOCATION_SATURATED.0;
            let out = fly(&mut gw, &mut v, &g, 5.0, &mut t);
            assert_eq!(gw.mode(), Mode::Mission, "{:?}", texts(&out));
            v.st.status |= bit.0;
            let here = v.st.position;
            let out = fly(&mut gw, &mut v, &g, 30.0, &mut t);
            assert!(texts(&out).contains(&why.to_string()), "{:?}", texts(&out));
            assert!(!v.st.armed && v.st.on_ground, "{:?}", v.st);
            assert!(
                (v.st.position[0] - here[0]).abs() < 0.01,
                "landed where it was"
            );
        }
    }
}
