//! Flying a mission: each navigation item becomes a few steps (fly a leg to a goal, hold, land),
//! each leg a [`Leg`] the vehicle follows in simulation time; DO items act at once. The same
//! steps make the return to launch and the landing after a fault.
//!
//! An item is reached when its last step completes: a leg when the reference has arrived and the
//! vehicle is inside the acceptance radius of the goal (or on the ground, for a landing), a hold
//! when its time has passed in simulation time.

use std::collections::VecDeque;

use mavlink::dialects::common::{MavCmd, MavSeverity};

use super::items::{Item, DEFAULT_ACCEPTANCE_RADIUS};
use super::reference::{Leg, Limits, MAX_SPEED_XY, MAX_SPEED_Z};
use crate::frames::Home;
use crate::limits::DEFAULT_TAKEOFF_ALT;
use crate::vehicle::{Target, Vehicle, VehicleState};

/// Lowest altitude of the return to launch, m (PX4's RTL_RETURN_ALT is 60 m; ours stays in the
/// default envelope and the test times): the return flies at max(current altitude, this).
pub const RTL_ALTITUDE: f32 = 5.0;
/// Most items processed in one tick (DO items and jumps chain without flying).
const MAX_ITEMS_PER_TICK: usize = 64;
/// How far below the ground a landing's reference ends, m. CHOICE: 1 cm. PX4 lands by
/// descending at its land speed until the land detector finds the ground; a reference that
/// stopped at z = 0 left a controller with a few millimetres of steady error hovering just above
/// the ground, never touching down (`Vehicle`'s `touched_down`, 0.5 mm). With the descent's
/// slow-down (0.7 m/s, 0.5 m/s^2: the cosine profile of `mission::reference`) the reference
/// crosses the ground at about 0.07 m/s.
pub const LAND_DEPTH_M: f32 = 0.01;

/// When a leg is complete.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Reach {
    /// Reference arrived and the vehicle within this distance of the goal, m.
    Radius(f32),
    /// The vehicle is on the ground.
    Ground,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    Fly {
        goal: [f32; 3],
        yaw: f32,
        reach: Reach,
    },
    Hold {
        seconds: f64,
    },
    Disarm,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Active {
    step: Step,
    started: f64,
    leg: Option<Leg>,
}

/// A queue of steps and the one in progress.
#[derive(Debug, Clone, Default)]
struct Steps {
    queue: VecDeque<Step>,
    active: Option<Active>,
}

/// What happened during a tick, for the gateway to report.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// The item now executing (MISSION_CURRENT).
    Current(u16),
    /// An item completed (MISSION_ITEM_REACHED).
    Reached(u16),
    /// The last item completed.
    Finished,
    /// A procedure (return, landing) completed.
    ProcedureDone,
    /// The vehicle was disarmed after a landing item.
    Disarmed,
    /// A line for STATUSTEXT.
    Text(MavSeverity, String),
}

/// Where the mission stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Not started since it was loaded.
    NotStarted,
    /// Flying (in mission mode).
    Active,
    /// Started, then paused or interrupted by another mode.
    Paused,
    /// The last item was reached.
    Complete,
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f32>().sqrt()
}

impl Steps {
    fn clear(&mut self) {
        self.queue.clear();
        self.active = None;
    }

    fn is_empty(&self) -> bool {
        self.queue.is_empty() && self.active.is_none()
    }

    /// Starts the next step if none is active, then checks the active one. `true` when the
    /// whole queue is done. A Disarm step reports [`Event::Disarmed`] in `events`.
    fn tick<V: Vehicle>(
        &mut self,
        v: &mut V,
        st: &VehicleState,
        limits: &Limits,
        events: &mut Vec<Event>,
    ) -> bool {
        for _ in 0..8 {
            let Some(a) = self.active else {
                let Some(step) = self.queue.pop_front() else {
                    return true;
                };
                self.active = Some(self.start(step, v, st, limits, events));
                continue;
            };
            let done = match a.step {
                Step::Fly { goal, reach, .. } => {
                    let arrived = a.leg.is_none_or(|l| l.done(st.time));
                    match reach {
                        Reach::Radius(r) => arrived && dist(st.position, goal) <= r,
                        Reach::Ground => st.touched_down,
                    }
                }
                Step::Hold { seconds } => st.time >= a.started + seconds,
                Step::Disarm => true,
            };
            if !done {
                return false;
            }
            self.active = None;
        }
        false
    }

    fn start<V: Vehicle>(
        &mut self,
        step: Step,
        v: &mut V,
        st: &VehicleState,
        limits: &Limits,
        events: &mut Vec<Event>,
    ) -> Active {
        let mut leg = None;
        match step {
            Step::Fly { goal, yaw, reach } => {
                let mut goal = goal;
                if matches!(reach, Reach::Ground) {
                    // a landing descends into the ground's contact, not onto a hover above it
                    goal[2] = goal[2].min(-LAND_DEPTH_M);
                }
                let l = Leg::new(st.target.position, goal, limits, st.time);
                let t = Target {
                    position: goal,
                    yaw,
                    joint: st.target.joint,
                };
                if let Err(e) = v.follow(t, l) {
                    events.push(Event::Text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        format!("Mission: {e}"),
                    ));
                }
                leg = Some(l);
            }
            Step::Hold { .. } => {}
            Step::Disarm => {
                if v.set_armed(false).is_ok() {
                    events.push(Event::Disarmed);
                }
            }
        }
        Active {
            step,
            started: st.time,
            leg,
        }
    }

    /// Stops the active leg at the deceleration limit; the step is started again on resume.
    fn pause<V: Vehicle>(&mut self, v: &mut V, st: &VehicleState) {
        if let Some(a) = self.active.take() {
            if let (Some(leg), Step::Fly { yaw, .. }) = (a.leg, a.step) {
                let b = leg.brake(st.time);
                let t = Target {
                    position: b.end(),
                    yaw,
                    joint: st.target.joint,
                };
                v.follow(t, b).ok();
            }
            self.queue.push_front(a.step);
        }
    }

    /// Forgets the active step's progress (another mode took the target); it restarts later.
    fn interrupt(&mut self) {
        if let Some(a) = self.active.take() {
            self.queue.push_front(a.step);
        }
    }
}

/// The stored mission and its execution.
#[derive(Debug, Clone)]
pub struct Executor {
    items: Vec<Item>,
    home: Home,
    limits: Limits,
    current: u16,
    executing: Option<u16>,
    jumps: Vec<u16>,
    progress: Progress,
    mission: Steps,
    procedure: Steps,
}

impl Executor {
    /// No mission, default limits.
    pub fn new(home: Home) -> Self {
        Self {
            items: Vec::new(),
            home,
            limits: Limits::default(),
            current: 0,
            executing: None,
            jumps: Vec::new(),
            progress: Progress::NotStarted,
            mission: Steps::default(),
            procedure: Steps::default(),
        }
    }

    /// The stored items.
    pub fn items(&self) -> &[Item] {
        &self.items
    }

    /// The current item (the one flying, or the next to fly).
    pub fn current(&self) -> u16 {
        self.current
    }

    /// Where the mission stands.
    pub fn progress(&self) -> Progress {
        self.progress
    }

    /// The reference limits in force (DO_CHANGE_SPEED changes them).
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Whether a started mission is not finished (an upload or clear now would change it).
    pub fn in_progress(&self) -> bool {
        matches!(self.progress, Progress::Active | Progress::Paused)
    }

    /// Replaces the mission (already checked item by item).
    pub fn load(&mut self, items: Vec<Item>) {
        self.jumps = vec![0; items.len()];
        self.items = items;
        self.current = 0;
        self.executing = None;
        self.progress = Progress::NotStarted;
        self.mission.clear();
        self.limits = Limits::default();
    }

    /// Starts at item `first` (jump counters and speeds reset).
    pub fn start(&mut self, first: u16) {
        self.jumps = vec![0; self.items.len()];
        self.limits = Limits::default();
        self.current = first;
        self.executing = None;
        self.mission.clear();
        self.procedure.clear();
        self.progress = Progress::Active;
    }

    /// Continues a paused mission from its current item (a finished one starts again).
    pub fn resume(&mut self) {
        match self.progress {
            Progress::Paused => {
                self.procedure.clear();
                self.progress = Progress::Active;
            }
            Progress::Active => {}
            Progress::NotStarted => self.start(self.current),
            Progress::Complete => self.start(0),
        }
    }

    /// Moves the current item (MISSION_SET_CURRENT); a flying mission goes there now.
    pub fn set_current(&mut self, seq: u16) {
        self.current = seq;
        self.executing = None;
        self.mission.clear();
        if self.progress == Progress::Complete {
            self.progress = Progress::Paused;
        }
    }

    /// Pause (LOITER): brakes the leg in flight and holds where the reference stops.
    pub fn pause<V: Vehicle>(&mut self, v: &mut V, st: &VehicleState) {
        self.mission.pause(v, st);
        self.procedure.pause(v, st);
        if self.progress == Progress::Active {
            self.progress = Progress::Paused;
        }
    }

    /// Another mode took over the target: the mission is paused where it was.
    pub fn interrupt(&mut self) {
        self.mission.interrupt();
        self.procedure.clear();
        if self.progress == Progress::Active {
            self.progress = Progress::Paused;
        }
    }

    /// Return to launch from wherever the vehicle is: climb to at least [`RTL_ALTITUDE`], fly
    /// home, descend to the ground (the gateway disarms on touchdown).
    pub fn return_to_launch(&mut self, st: &VehicleState) {
        self.interrupt();
        let p = st.target.position;
        let yaw = st.target.yaw;
        let z = p[2].max(RTL_ALTITUDE);
        let fly = |goal, reach| Step::Fly { goal, yaw, reach };
        self.procedure.queue = VecDeque::from([
            fly([p[0], p[1], z], Reach::Radius(DEFAULT_ACCEPTANCE_RADIUS)),
            fly([0.0, 0.0, z], Reach::Radius(DEFAULT_ACCEPTANCE_RADIUS)),
            fly([0.0, 0.0, 0.0], Reach::Ground),
        ]);
    }

    /// Land where the vehicle is, at the descent limit (after a fault).
    pub fn land_here(&mut self, st: &VehicleState) {
        self.interrupt();
        let p = st.position;
        self.procedure.queue = VecDeque::from([Step::Fly {
            goal: [p[0], p[1], 0.0],
            yaw: st.target.yaw,
            reach: Reach::Ground,
        }]);
    }

    /// Advances a procedure (return, landing) if one is set.
    pub fn tick_procedure<V: Vehicle>(&mut self, v: &mut V, st: &VehicleState) -> Vec<Event> {
        let mut events = Vec::new();
        if !self.procedure.is_empty() && self.procedure.tick(v, st, &self.limits, &mut events) {
            events.push(Event::ProcedureDone);
        }
        events
    }

    /// Advances the mission (in mission mode).
    pub fn tick<V: Vehicle>(&mut self, v: &mut V, st: &VehicleState) -> Vec<Event> {
        let mut events = Vec::new();
        if self.progress != Progress::Active {
            return events;
        }
        for _ in 0..MAX_ITEMS_PER_TICK {
            if self.executing.is_some() {
                if !self.mission.tick(v, st, &self.limits, &mut events) {
                    return events;
                }
                let seq = self.executing.take().unwrap_or(self.current);
                events.push(Event::Reached(seq));
                let landed = events.contains(&Event::Disarmed);
                self.current = seq + 1;
                if landed {
                    self.current = seq;
                    return self.finish(events);
                }
            }
            let Some(item) = self.items.get(usize::from(self.current)).copied() else {
                self.current = self.current.saturating_sub(1);
                return self.finish(events);
            };
            events.push(Event::Current(item.seq));
            match self.expand(&item, st) {
                Some(steps) => {
                    self.mission.queue = steps;
                    self.executing = Some(item.seq);
                }
                None => {
                    // A DO item: done at once (a taken jump is not "reached").
                    if let Some(to) = self.do_item(&item, &mut events) {
                        self.current = to;
                    } else {
                        events.push(Event::Reached(item.seq));
                        self.current = item.seq + 1;
                    }
                }
            }
        }
        events
    }

    fn finish(&mut self, mut events: Vec<Event>) -> Vec<Event> {
        self.progress = Progress::Complete;
        self.mission.clear();
        events.push(Event::Finished);
        events
    }

    /// DO_CHANGE_SPEED applies; DO_JUMP returns where to go if it jumps.
    fn do_item(&mut self, item: &Item, events: &mut Vec<Event>) -> Option<u16> {
        let p = item.params;
        match item.command {
            MavCmd::MAV_CMD_DO_CHANGE_SPEED if p[1] > 0.0 => {
                match p[0] as u8 {
                    2 => self.limits.speed_up = p[1].min(MAX_SPEED_Z),
                    3 => self.limits.speed_down = p[1].min(MAX_SPEED_Z),
                    _ => self.limits.speed_xy = p[1].min(MAX_SPEED_XY),
                }
                events.push(Event::Text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    format!("Mission: speed {:.1} m/s", p[1]),
                ));
                None
            }
            MavCmd::MAV_CMD_DO_JUMP => {
                let i = usize::from(item.seq);
                let n = self.jumps.get(i).copied().unwrap_or(u16::MAX);
                if f32::from(n) < p[1] {
                    self.jumps[i] = n + 1;
                    Some(p[0] as u16)
                } else {
                    None
                }
            }
            _ => None,
        }
    }

    /// The steps of a navigation item (None for a DO item).
    fn expand(&self, item: &Item, st: &VehicleState) -> Option<VecDeque<Step>> {
        let p = item.params;
        let t = item.target(&self.home, &st.target);
        let yaw = t.yaw;
        let cur = st.target.position;
        let radius = if p[1].is_finite() && p[1] > 0.0 {
            p[1]
        } else {
            DEFAULT_ACCEPTANCE_RADIUS
        };
        let near = Reach::Radius(DEFAULT_ACCEPTANCE_RADIUS);
        let fly = |goal, reach| Step::Fly { goal, yaw, reach };
        let hold = |s: f32| (s.is_finite() && s > 0.0).then_some(Step::Hold { seconds: s.into() });
        // Leaving the ground: straight up first (PX4 takes off before the first waypoint).
        let climb = |z: f32| {
            let z = z.max(DEFAULT_TAKEOFF_ALT);
            st.on_ground.then_some(fly([cur[0], cur[1], z], near))
        };
        let mut q = VecDeque::new();
        match item.command {
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                // From the ground at least the minimum take-off altitude (as NAV_TAKEOFF).
                let min = if st.on_ground {
                    DEFAULT_TAKEOFF_ALT
                } else {
                    0.0
                };
                let z = t.position[2].max(min);
                q.push_back(fly([cur[0], cur[1], z], near));
            }
            MavCmd::MAV_CMD_NAV_WAYPOINT => {
                q.extend(climb(t.position[2]));
                q.push_back(fly(t.position, Reach::Radius(radius)));
                q.extend(hold(p[0]));
            }
            MavCmd::MAV_CMD_NAV_LOITER_TIME => {
                q.extend(climb(t.position[2]));
                q.push_back(fly(t.position, near));
                q.extend(hold(p[0]));
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                let here = if item.has_latlon() {
                    [t.position[0], t.position[1], cur[2]]
                } else {
                    cur
                };
                if !st.on_ground {
                    q.push_back(fly(here, near));
                    q.push_back(fly([here[0], here[1], 0.0], Reach::Ground));
                }
                q.push_back(Step::Disarm);
            }
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                let z = cur[2].max(RTL_ALTITUDE);
                q.push_back(fly([cur[0], cur[1], z], near));
                q.push_back(fly([0.0, 0.0, z], near));
                q.push_back(fly([0.0, 0.0, 0.0], Reach::Ground));
                q.push_back(Step::Disarm);
            }
            _ => return None,
        }
        Some(q)
    }
}
