//! Surviving a rotor loss (issue 10, ours; the paper has no rotor-level fault): the hooks of
//! the regular step around the channel laws.
//!
//! - **Detection.** At the start of the step the rotor monitor ([`crate::fault::rotor_monitor`])
//!   assesses its residual; a decision sets the rotor's effectiveness in the allocator (as
//!   [`Controller::set_rotor_effectiveness`] does for a fault known from outside), raises
//!   [`Status::ROTOR_FAULT_DETECTED`] from then on and logs a warning naming the rotor.
//! - **Relaxed yaw.** With a rotor out (`e_i = 0`, told or detected) a hexacopter cannot hold
//!   yaw (with rotor 1 out and no roll/pitch torque, `U3 = -3 c_v F4 <= 0`). Then
//!   [`Status::YAW_RELAXED`]: `psi_d = psi`, `psi_d_dot = psi_d_ddot = 0`, so the yaw law only
//!   brakes the yaw rate, `s_psi = -psi_dot`, and the allocation gives it the nearest yaw
//!   torque the five rotors can (possibly none: the one-sided yaw actuator is the rotor
//!   opposite the failed one); yaw's fuzzy estimate is neutral and its observer estimate 0
//!   (both learnt under a healthy vehicle), and yaw's adaptive laws do not move. The x/y loops
//!   already invert (22) with the measured `psi`.
//! - **Thrust margin.** `T_max = max U4` with `U1 = U2 = 0` over the remaining rotors (the
//!   allocator's own answer to `[0, 0, 0, 6 F_max]`, recomputed when the effectiveness changes,
//!   [`Controller::thrust_max`]); with the roll/pitch torque the vehicle needs (an arm held out
//!   asks for pitch torque) the thrust left is what the allocation delivers when it must cut
//!   the thrust. When it cuts the thrust the altitude law asks for (by more than 1 %) for
//!   [`INFEASIBLE_AFTER_S`], the hover is infeasible ([`Status::HOVER_INFEASIBLE`], a warning
//!   with the thrust asked, given and `T_max`): the vehicle then descends at full thrust with
//!   roll and pitch kept (the allocation's priority), and the altitude channel's adaptive laws
//!   stop so nothing winds up. It clears after [`FEASIBLE_AFTER_S`] with the thrust delivered.

use super::Controller;
use crate::allocation::Allocation;
use crate::fault::rotor_monitor::RotorMonitor;
use crate::model::NominalModel;
use crate::signals::{Measurement, Reference, Status};

/// The altitude law must ask more than `T_max` this long before the hover is declared
/// infeasible, s (a climb transient asks more for a moment).
pub const INFEASIBLE_AFTER_S: f32 = 0.5;

/// The altitude law must ask less than `0.95 T_max` this long before the flag clears, s.
pub const FEASIBLE_AFTER_S: f32 = 1.0;

/// State of the fault-tolerance hooks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FaultTolerance {
    pub(super) monitor: RotorMonitor,
    /// The monitor has declared a rotor (sticky, kept across `reset` like the effectiveness).
    detected: bool,
    /// `T_max` and the effectiveness it was computed for.
    thrust_max: Option<([f32; 6], f32)>,
    infeasible: bool,
    /// Time the thrust request has been on the other side of the threshold, s.
    timer: f32,
}

impl FaultTolerance {
    pub(super) fn new(monitor: RotorMonitor) -> FaultTolerance {
        FaultTolerance {
            monitor,
            detected: false,
            thrust_max: None,
            infeasible: false,
            timer: 0.0,
        }
    }

    /// A new monitor (settings or geometry changed); `T_max` is recomputed.
    pub(super) fn rebuild(&mut self, monitor: RotorMonitor) {
        self.monitor = monitor;
        self.thrust_max = None;
    }

    /// Forget the dynamic state (residuals, timers); decisions already applied stay.
    pub(super) fn reset(&mut self) {
        self.monitor.reset();
        self.infeasible = false;
        self.timer = 0.0;
    }

    /// After a numeric fault: the dynamic state restarts (the monitor holds off while the
    /// restarted loop settles, [`RotorMonitor::restart`]); decisions already applied stay.
    pub(super) fn restart(&mut self) {
        self.monitor.restart();
        self.infeasible = false;
        self.timer = 0.0;
    }
}

/// `x` rounded to an integer for a log message (integers only: float formatting would link
/// core's float printing, and its panic paths, into the firmware).
fn whole(x: f32) -> i32 {
    if x.is_finite() {
        libm::roundf(x) as i32
    } else {
        0
    }
}

/// Seconds as whole milliseconds, for a log message.
fn ms(t: f32) -> i32 {
    whole(1000.0 * t)
}

fn channel_velocities4(m: &Measurement) -> [f32; 4] {
    let [dphi, dtheta, dpsi] = m.attitude_rate;
    [dphi, dtheta, dpsi, m.velocity[2]]
}

impl Controller {
    /// The rotor monitor (for telemetry and tests).
    pub fn rotor_monitor(&self) -> &RotorMonitor {
        &self.ft.monitor
    }

    /// `T_max`, the largest thrust the rotors give with zero roll and pitch torque, N.
    pub fn thrust_max(&mut self) -> f32 {
        let e = self.alloc.effectiveness();
        match self.ft.thrust_max {
            Some((ec, t)) if ec == e => t,
            _ => {
                let top = 6.0 * self.alloc.f_max();
                let t = self.alloc.allocate(&[0.0, 0.0, 0.0, top]).achieved[3];
                self.ft.thrust_max = Some((e, t));
                t
            }
        }
    }

    /// True when yaw is relaxed (a rotor is out).
    pub(super) fn yaw_relaxed(&self) -> bool {
        self.alloc.has_failed_rotor()
    }

    /// True when channel `i`'s adaptive laws must not move this step (yaw while relaxed, the
    /// altitude while the hover is infeasible).
    pub(super) fn channel_frozen(&self, i: usize) -> bool {
        (i == 2 && self.yaw_relaxed()) || (i == 3 && self.ft.infeasible)
    }

    /// Start of the regular step: the monitor's decision, the flags, and the reference the
    /// laws track (yaw released when a rotor is out).
    pub(super) fn fault_tolerance_begin(
        &mut self,
        dt: f32,
        m: &Measurement,
        nom: &NominalModel,
        r: &Reference,
        status: &mut Status,
    ) -> Reference {
        let v = channel_velocities4(m);
        let g = [nom.g[0], nom.g[1], nom.g[2], nom.g[3]];
        if let Some(d) = self.ft.monitor.assess(dt, &v, &g, &self.alloc) {
            let mut e = self.alloc.effectiveness();
            if let Some(x) = e.get_mut(d.rotor) {
                *x = d.effectiveness;
            }
            self.alloc.set_effectiveness(e);
            self.ft.detected = true;
            if d.failed() {
                log::warn!(
                    "rotor {} failure detected at t = {} ms (onset {} ms): allocating over the \
                     other five, yaw relaxed",
                    d.rotor + 1,
                    ms(d.at_s),
                    ms(d.onset_s)
                );
            } else {
                log::warn!(
                    "rotor {} degraded, detected at t = {} ms (onset {} ms): effectiveness {} %",
                    d.rotor + 1,
                    ms(d.at_s),
                    ms(d.onset_s),
                    whole(100.0 * d.effectiveness)
                );
            }
        }
        if self.ft.detected {
            status.insert(Status::ROTOR_FAULT_DETECTED);
        }
        let mut r = *r;
        if self.yaw_relaxed() {
            status.insert(Status::ROTOR_FAILED | Status::YAW_RELAXED);
            r.yaw = m.attitude[2];
            r.yaw_rate = 0.0;
            r.yaw_acceleration = 0.0;
        }
        r
    }

    /// After the allocation: the monitor's residual observer sees what the stated actuators
    /// apply (`u_applied`, `forces_applied`; the allocation on the ideal vehicle), and the
    /// thrust the altitude law asked (`u4_request`) is held against `T_max`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn fault_tolerance_end(
        &mut self,
        dt: f32,
        m: &Measurement,
        nom: &NominalModel,
        u4_request: f32,
        a: &Allocation,
        u_applied: &[f32; 4],
        forces_applied: &[f32; 6],
        status: &mut Status,
    ) {
        let v = channel_velocities4(m);
        let f = [nom.f[0], nom.f[1], nom.f[2], nom.f[3]];
        let g = [nom.g[0], nom.g[1], nom.g[2], nom.g[3]];
        self.ft
            .monitor
            .update(dt, &v, &f, &g, u_applied, forces_applied);
        // The thrust the rotors give with the torques asked is what the allocation delivered
        // when it had to cut the thrust (roll and pitch come first).
        let short = a.unallocated[3] > 0.01 * u4_request.max(1.0);
        let (want_flip, after) = if self.ft.infeasible {
            (!short, FEASIBLE_AFTER_S)
        } else {
            (short, INFEASIBLE_AFTER_S)
        };
        self.ft.timer = if want_flip { self.ft.timer + dt } else { 0.0 };
        if self.ft.timer >= after - 0.5 * dt {
            self.ft.infeasible = !self.ft.infeasible;
            self.ft.timer = 0.0;
            let (got, t_max) = (a.achieved[3], self.thrust_max());
            if self.ft.infeasible {
                log::warn!(
                    "hover infeasible: the altitude law needs {} N, the rotors give {} N with the \
                     roll/pitch torque needed ({} N level): descending at full thrust",
                    whole(u4_request),
                    whole(got),
                    whole(t_max)
                );
            } else {
                log::info!(
                    "hover feasible again ({} N asked, {} N given)",
                    whole(u4_request),
                    whole(got)
                );
            }
        }
        if self.ft.infeasible {
            status.insert(Status::HOVER_INFEASIBLE);
        }
    }
}
