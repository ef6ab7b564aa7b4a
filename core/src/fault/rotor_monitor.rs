//! Rotor fault detection and isolation (ours; the paper has none): which rotor stopped or lost
//! most of its force, from what the flight controller already sees.
//!
//! **Residual.** For the four rotor-driven channels `m = phi, theta, psi, z` of (23),
//! `x_ddot_m = f_m + g_m U_m` with `U = A diag(e) F` (6). A first-order observer of the form
//! (88)-(89), on the *nominal* model with the *commanded* input
//!
//! `z_dot = -k z - k (k v + f_m + g_m U_cmd)`, `r_m = z_m + k v_m`,
//!
//! gives `r` = achieved minus commanded acceleration, seen through a lag `1/k` (no velocity
//! differentiation). In input units `dU_m = r_m / g_m`. It is the detector's own observer,
//! independent of the controller variant (CSMC has no observer, and PT2FASMC's (88) runs on the
//! fuzzy model, which learns the fault away).
//!
//! **Signature.** Rotor `i` losing `delta_i` of its force gives `dU = -delta_i a_i`, `a_i` the
//! column `i` of (6). The columns are told apart in the metric `W = (A A^T)^-1` of the healthy
//! map; its rows are orthogonal, so `W = diag(1/(3 l^2), 1/(3 l^2), 1/(6 c_v^2), 1/6)`:
//!
//! `delta_i = -a_i^T W d / a_i^T W a_i`, `c_i = delta_i |a_i|_W / |d|_W` (a cosine),
//!
//! with `d = dU - b`, `b` a baseline that follows `dU` slowly (time constant `T_b`) and is
//! frozen while a candidate is pending: it absorbs what changes slowly or was there before
//! (a mass change, a channel's loss of effectiveness), so `d` is what changed abruptly.
//! Between two rotors `|c| <= 0.5` (0.25 for neighbours, -0.5 for the opposite rotor); a
//! thrust-only residual (mass change, Table 1's faults on `U4`) has `c = 0.5` with every rotor,
//! a torque-only one (faults on `U1..U3`) at most `sqrt(3)/2 = 0.87`. So a threshold `c_min`
//! above 0.87 never takes a channel fault of Table 1, nor a mass change, for a rotor loss.
//!
//! A thrust change at the same moment (a payload picked up as a rotor stops) dilutes `c_i`
//! towards 0.5. So a second test uses the torque rows alone, `delta_i^T`, `c_i^T` by the same
//! formulas over `U1..U3`, and accepts `c_i^T >= 0.98` when the thrust residual is a loss of at
//! least `0.75 delta_i^T` (the rotor's own share, or more). A single channel fault on `U1..U3`
//! reaches `c_i^T <= sqrt(2/3) = 0.82` (every rotor column has a third of its torque norm in
//! yaw), and without a thrust loss at the same time none passes.
//!
//! **Decision.** Rotor `i` is declared faulty when, for `t_p` without interruption, it is the
//! best match passing a test, with `delta_i >= max(l_min F_bar_i, delta_min)` (`F_bar` the
//! commanded force through the same lag `1/k`, `delta_min` a quarter of the hover force of
//! one rotor; with the column taken as `a_i e_i`, `delta_i` is in units of the modelled
//! force). The residual is the lost force seen through the observer's lag: per step
//! `delta_k - delta_{k-1} = k dt (x_k - delta_{k-1})` with `x_k = (1 - e_i') F_i,k` the force
//! lost during step `k` (`F_i,k` the force the stated actuators apply then, `e_i'` the rotor's
//! true share). Inverting the lag, `x_k = delta_{k-1} + (delta_k - delta_{k-1}) / (k dt)`, and
//! summed over the persistence window (the `N` steps from the candidate's onset to the
//! decision) the differences telescope:
//!
//! `e_i' = e_i (1 - L / S_F)`, `L = sum delta_{k-1} + (delta_N - delta_0) / (k dt)`, `S_F = sum F_i,k`,
//!
//! exact for any loss behind the lag, whatever the force does meanwhile. A single step's
//! `x_k` would be the same formula at `N = 1`, but it multiplies the residual's own step noise
//! by `1 / (k dt) = 20`: with the estimator in the loop the velocity estimate steps at every
//! position fix (100 Hz motion capture), and one such step read as lost thrust declared a rotor
//! at half thrust failed (`x` 9.6 N of 12.2 N, SITL on the real actuators); over the window the
//! step counts once in `N = 21`. Below [`FAILED_BELOW`] the rotor counts as failed (`e = 0`). After a decision the monitor holds off for [`HOLD_OFF_S`] while the loop settles, then watches the other rotors;
//! after a rotor has been declared failed it decides nothing more (one rotor out is what a
//! hexacopter survives; a second decision there would rest on residuals of a vehicle already
//! outside its model, e.g. one that cannot hover).
//!
//! The expected detection time is `ln(1/(1 - l_min)) / k + t_p`: 10 ms + 20 ms at the
//! defaults for a rotor that stops (measured in docs/results.md, "Rotor loss").

// Index loops over channels and rotors read like the equations; keep them.
#![allow(clippy::needless_range_loop)]

use crate::allocation::RotorAllocator;
use crate::control::observer::DisturbanceObserver;
use crate::math::clamp;
use crate::params::PhysicalParams;
use libm::{fabsf, sqrtf};

/// Effectiveness estimates below this count as a failed rotor (`e = 0`).
pub const FAILED_BELOW: f32 = 0.25;

/// Least cosine of the torque part (the second test of the module doc).
pub const COS_TORQUE_MIN: f32 = 0.98;

/// Time after a decision during which no new decision is taken, s.
pub const HOLD_OFF_S: f32 = 0.5;

pub use crate::params::RotorMonitorConfig;

/// A decision of the monitor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorDetection {
    /// Rotor index 0..6 (`F1..F6` of (6)).
    pub rotor: usize,
    /// Estimated effectiveness (0 = failed).
    pub effectiveness: f32,
    /// Monitor clock at the decision (seconds since the controller started or was reset).
    pub at_s: f32,
    /// When the candidate first appeared (the decision is `t_p` later), s.
    pub onset_s: f32,
}

impl RotorDetection {
    /// True when the rotor counts as failed (effectiveness 0).
    pub fn failed(&self) -> bool {
        self.effectiveness <= 0.0
    }
}

/// The monitor's view of one step, for telemetry and plots.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MonitorReading {
    /// `d = dU - b`, in `U1..U4` units (N m, N m, N m, N).
    pub residual: [f32; 4],
    /// Best-matching rotor (0..6) and its cosine `c_i` and lost force `delta_i` (N).
    pub best: Option<(usize, f32, f32)>,
}

/// The persistence window's sums for the candidate's effectiveness estimate (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Window {
    /// `sum delta_{k-1}` per test, N.
    delta_sum: [f32; 2],
    /// `delta_0`, the residual the step before the onset, per test, N.
    delta_0: [f32; 2],
    /// `sum F_i,k`, N.
    force_sum: f32,
}

/// The rotor monitor. See the module doc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorMonitor {
    cfg: RotorMonitorConfig,
    obs: DisturbanceObserver<4>,
    /// Commanded forces through the lag `1/k`.
    f_bar: [f32; 6],
    /// The last commanded forces.
    f_now: [f32; 6],
    /// Last step's `delta_i` of the two tests (whole column, torque part).
    delta_prev: [[f32; 6]; 2],
    /// The candidate's window sums of the two tests: `sum delta_{k-1}` and `delta_0`, and
    /// `sum F_i,k` (module doc, the effectiveness estimate).
    window: Window,
    baseline: [f32; 4],
    started: bool,
    clock: f32,
    /// Candidate rotor and the clock when it appeared.
    candidate: Option<(usize, f32)>,
    hold_until: f32,
    last: Option<RotorDetection>,
    reading: MonitorReading,
    /// Rows of the metric `W`.
    w: [f32; 4],
    /// `delta_min`, N.
    delta_min: f32,
}

impl RotorMonitor {
    /// A monitor for the vehicle `p` with settings `cfg`.
    pub fn new(p: &PhysicalParams, cfg: &RotorMonitorConfig) -> RotorMonitor {
        let l2 = p.l * p.l;
        RotorMonitor::fresh(
            *cfg,
            [
                1.0 / (3.0 * l2),
                1.0 / (3.0 * l2),
                1.0 / (6.0 * p.c_v * p.c_v),
                1.0 / 6.0,
            ],
            0.25 * p.total_mass() * p.g / 6.0,
        )
    }

    /// The state at the start, for settings `cfg`, metric rows `w` and `delta_min`.
    fn fresh(cfg: RotorMonitorConfig, w: [f32; 4], delta_min: f32) -> RotorMonitor {
        RotorMonitor {
            cfg,
            obs: DisturbanceObserver::new(),
            f_bar: [0.0; 6],
            f_now: [0.0; 6],
            delta_prev: [[0.0; 6]; 2],
            window: Window::default(),
            baseline: [0.0; 4],
            started: false,
            clock: 0.0,
            candidate: None,
            hold_until: 0.0,
            last: None,
            reading: MonitorReading::default(),
            w,
            delta_min,
        }
    }

    /// True when the monitor decides (`FDI_ON`).
    pub fn enabled(&self) -> bool {
        self.cfg.enable >= 0.5
    }

    /// The settings.
    pub fn config(&self) -> &RotorMonitorConfig {
        &self.cfg
    }

    /// The last decision, if any.
    pub fn last_detection(&self) -> Option<RotorDetection> {
        self.last
    }

    /// What the last [`RotorMonitor::assess`] saw.
    pub fn reading(&self) -> MonitorReading {
        self.reading
    }

    /// The monitor clock, s.
    pub fn clock(&self) -> f32 {
        self.clock
    }

    /// Back to the start (decisions forgotten).
    pub fn reset(&mut self) {
        *self = RotorMonitor::fresh(self.cfg, self.w, self.delta_min);
    }

    /// Restart after the controller's numeric-fault recovery: the residual observer, the lag
    /// and the baseline start again from the next step, the decisions taken stay (one rotor
    /// out stays the last decision), and no new decision is taken for [`HOLD_OFF_S`]. The
    /// loop that just restarted (observers and filters from zero) asks for transient torques
    /// that its restarted residual would read as a lost rotor; the same settling time as after
    /// a decision covers that.
    pub fn restart(&mut self) {
        let last = self.last;
        self.reset();
        self.last = last;
        self.hold_until = HOLD_OFF_S;
    }

    /// Start of a step: the residual at the measured channel velocities `v` (`phi_dot,
    /// theta_dot, psi_dot, z_dot`) against the input `g` gains of the nominal model, and a
    /// decision when one is due. `alloc` gives the columns `a_i e_i` in use. Returns a new
    /// decision (only when enabled).
    pub fn assess(
        &mut self,
        dt: f32,
        v: &[f32; 4],
        g: &[f32; 4],
        alloc: &RotorAllocator,
    ) -> Option<RotorDetection> {
        let k = [self.cfg.kappa; 4];
        let r = self.obs.estimate(dt, &k, v);
        if !self.started {
            return None;
        }
        self.clock += dt;
        let mut du = [0.0f32; 4];
        for m in 0..4 {
            du[m] = if fabsf(g[m]) > 1e-6 { r[m] / g[m] } else { 0.0 };
        }
        let mut d = [0.0f32; 4];
        for m in 0..4 {
            d[m] = du[m] - self.baseline[m];
        }
        let dn2: f32 = (0..4).map(|m| self.w[m] * d[m] * d[m]).sum();
        let e = alloc.effectiveness();
        let dt2: f32 = (0..3).map(|m| self.w[m] * d[m] * d[m]).sum();
        let mut best: Option<(usize, f32, f32)> = None;
        let mut hit: Option<(usize, f32, f32, usize)> = None;
        let mut deltas = [[0.0f32; 6]; 2];
        if dn2 > 0.0 && dn2.is_finite() {
            // The norms of `d` once, not per rotor (12 of the step's 25 `sqrtf` calls): the
            // same bits.
            let (dn, dtn) = (sqrtf(dn2), if dt2 > 0.0 { sqrtf(dt2) } else { 0.0 });
            for i in 0..6 {
                if e[i] <= 0.0 {
                    continue;
                }
                // a_i e_i, read off the allocator (it was the forward map of a unit force: the
                // same values); over the torque rows U1..U3, and the thrust row U4 added
                let a = alloc.column(i);
                let dot3 = |x: &[f32; 4]| -> f32 { (0..3).map(|m| a[m] * self.w[m] * x[m]).sum() };
                let (awt_d, awt_a) = (dot3(&d), dot3(&a));
                let aw_d = awt_d + a[3] * self.w[3] * d[3];
                let aw_a = awt_a + a[3] * self.w[3] * a[3];
                if aw_a <= 0.0 || awt_a <= 0.0 {
                    continue;
                }
                // the whole column, and its torque part with any thrust loss on top
                let delta = -aw_d / aw_a;
                let c = delta * sqrtf(aw_a) / dn;
                let delta_t = -awt_d / awt_a;
                let c_t = if dt2 > 0.0 {
                    delta_t * sqrtf(awt_a) / dtn
                } else {
                    0.0
                };
                deltas[0][i] = delta;
                deltas[1][i] = delta_t;
                if best.is_none_or(|(_, bc, _)| c > bc) {
                    best = Some((i, c, delta));
                }
                let big = |x: f32| x >= self.delta_min && x >= self.cfg.loss_min * self.f_bar[i];
                let this = if c >= self.cfg.cos_min && big(delta) {
                    Some((i, c, delta, 0))
                } else if c_t >= COS_TORQUE_MIN && big(delta_t) && d[3] <= -0.75 * delta_t {
                    Some((i, c_t, delta_t, 1))
                } else {
                    None
                };
                if let Some(h) = this {
                    if hit.is_none_or(|(_, hc, _, _)| h.1 > hc) {
                        hit = Some(h);
                    }
                }
            }
        }
        self.reading = MonitorReading { residual: d, best };
        let delta_prev = core::mem::replace(&mut self.delta_prev, deltas);
        // One rotor out is what a hexacopter survives: after a failure, no further decision.
        let failed_before = self.last.is_some_and(|d| d.failed());
        let hit = hit.filter(|_| self.clock >= self.hold_until && !failed_before);
        match (hit, self.candidate) {
            (Some((i, _, _, _)), Some((j, _))) if i == j => {}
            (Some((i, _, _, _)), _) => {
                self.candidate = Some((i, self.clock));
                let i = i.min(5);
                self.window = Window {
                    delta_sum: [0.0; 2],
                    delta_0: [delta_prev[0][i], delta_prev[1][i]],
                    force_sum: 0.0,
                };
            }
            (None, _) => self.candidate = None,
        }
        if let Some((i, _)) = self.candidate {
            // `x_k` pairs the residual's step with the force applied during it (`f_now`, set
            // by the last `update`).
            let i = i.min(5);
            self.window.delta_sum[0] += delta_prev[0][i];
            self.window.delta_sum[1] += delta_prev[1][i];
            self.window.force_sum += self.f_now[i];
        }
        if self.candidate.is_none() {
            let a = if self.cfg.baseline_s > 0.0 {
                (dt / self.cfg.baseline_s).min(1.0)
            } else {
                1.0
            };
            for m in 0..4 {
                if du[m].is_finite() {
                    self.baseline[m] += a * (du[m] - self.baseline[m]);
                }
            }
        }
        let (i, onset) = self.candidate?;
        if !self.enabled() || self.clock - onset < self.cfg.persist_s - 0.5 * dt {
            return None;
        }
        let (_, _, delta, test) = hit?;
        // `min` only restates what the search guarantees (rotor < 6, test < 2), without a
        // bounds check (the firmware has no panic path).
        let (i, test) = (i.min(5), test.min(1));
        // The lost force over the window, the lag inverted (module doc), against the force
        // applied over it.
        let kd = DisturbanceObserver::<1>::effective_gain(self.cfg.kappa, dt) * dt;
        let w = &self.window;
        let lost = if kd > 0.0 {
            w.delta_sum[test] + (delta - w.delta_0[test]) / kd
        } else {
            w.delta_sum[test]
        };
        let est = if w.force_sum > 0.0 && lost.is_finite() {
            e[i] * (1.0 - clamp(lost / w.force_sum, 0.0, 1.0))
        } else {
            0.0
        };
        let effectiveness = if est < FAILED_BELOW {
            0.0
        } else {
            est.min(1.0)
        };
        let det = RotorDetection {
            rotor: i,
            effectiveness,
            at_s: self.clock,
            onset_s: onset,
        };
        self.last = Some(det);
        self.candidate = None;
        self.hold_until = self.clock + HOLD_OFF_S;
        Some(det)
    }

    /// End of a step: propagate the residual observer with the velocities `v` of the step's
    /// start and the nominal model's acceleration `f + g U` for the input `u` (`U1..U4`) the
    /// allocated forces `forces` give, held during the step.
    pub fn update(
        &mut self,
        dt: f32,
        v: &[f32; 4],
        f: &[f32; 4],
        g: &[f32; 4],
        u: &[f32; 4],
        forces: &[f32; 6],
    ) {
        let k = [self.cfg.kappa; 4];
        let model: [f32; 4] = core::array::from_fn(|m| f[m] + g[m] * u[m]);
        if !model.iter().chain(forces).all(|x| x.is_finite()) {
            return;
        }
        self.obs.update(dt, &k, v, &model);
        let kd = DisturbanceObserver::<1>::effective_gain(self.cfg.kappa, dt) * dt;
        self.f_now = *forces;
        for i in 0..6 {
            self.f_bar[i] = if self.started {
                self.f_bar[i] + kd * (forces[i] - self.f_bar[i])
            } else {
                forces[i]
            };
        }
        self.started = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rigid hexacopter without arm, hovering, through the controller-free loop: the
    /// forces are fixed at hover, the residual is driven only by what the rotors really do.
    struct Rig {
        p: PhysicalParams,
        al: RotorAllocator,
        mon: RotorMonitor,
        v: [f32; 4],
        inertia: [f32; 3],
    }

    impl Rig {
        fn new() -> Rig {
            let p = PhysicalParams::default();
            Rig {
                p,
                al: RotorAllocator::new(&p),
                mon: RotorMonitor::new(&p, &RotorMonitorConfig::default()),
                v: [0.0; 4],
                inertia: [0.03, 0.035, 0.03],
            }
        }

        fn g(&self) -> [f32; 4] {
            [
                -1.0 / self.inertia[0],
                -1.0 / self.inertia[1],
                -1.0 / self.inertia[2],
                1.0 / self.p.total_mass(),
            ]
        }

        /// One step of `dt`: commanded forces `cmd`, true forces `actual` (the velocity
        /// integrates the true acceleration plus `extra` in U units).
        fn step(
            &mut self,
            dt: f32,
            cmd: &[f32; 6],
            actual: &[f32; 6],
            extra: [f32; 4],
        ) -> Option<RotorDetection> {
            let g = self.g();
            let det = self.mon.assess(dt, &self.v, &g, &self.al);
            let u = self.al.forward(cmd);
            let f = [0.0, 0.0, 0.0, -self.p.g];
            self.mon.update(dt, &self.v, &f, &g, &u, cmd);
            let ua = RotorAllocator::new(&self.p).forward(actual);
            for m in 0..4 {
                self.v[m] += dt * (f[m] + g[m] * (ua[m] + extra[m]));
            }
            det
        }
    }

    fn hover(p: &PhysicalParams) -> [f32; 6] {
        [p.total_mass() * p.g / 6.0; 6]
    }

    #[test]
    fn each_stopped_rotor_is_found_within_the_expected_time() {
        let dt = 1e-3;
        for rotor in 0..6 {
            let mut rig = Rig::new();
            let cmd = hover(&rig.p);
            for _ in 0..1000 {
                assert_eq!(rig.step(dt, &cmd, &cmd, [0.0; 4]), None);
            }
            let mut actual = cmd;
            actual[rotor] = 0.0;
            let mut found = None;
            for k in 0..200 {
                if let Some(d) = rig.step(dt, &cmd, &actual, [0.0; 4]) {
                    found = Some((k, d));
                    break;
                }
            }
            let (k, d) = found.unwrap_or_else(|| panic!("rotor {rotor} not found"));
            assert_eq!(d.rotor, rotor);
            assert!(d.failed(), "{d:?}");
            // ln 2 / 50 + 20 ms = 34 ms, plus a step or two of sampling
            let t = (k + 1) as f32 * dt;
            assert!((0.030..=0.040).contains(&t), "rotor {rotor}: {t} s");
        }
    }

    #[test]
    fn half_a_rotor_is_estimated_as_half() {
        let dt = 1e-3;
        let mut rig = Rig::new();
        let cmd = hover(&rig.p);
        for _ in 0..500 {
            rig.step(dt, &cmd, &cmd, [0.0; 4]);
        }
        let mut actual = cmd;
        actual[2] *= 0.4;
        let mut found = None;
        for _ in 0..500 {
            if let Some(d) = rig.step(dt, &cmd, &actual, [0.0; 4]) {
                found = Some(d);
                break;
            }
        }
        let d = found.expect("a 60 % loss is found");
        assert_eq!(d.rotor, 2);
        assert!(!d.failed());
        assert!((d.effectiveness - 0.4).abs() < 0.05, "{d:?}");
        // a 30 % loss is below l_min: nothing
        let mut rig = Rig::new();
        for _ in 0..500 {
            rig.step(dt, &cmd, &cmd, [0.0; 4]);
        }
        let mut actual = cmd;
        actual[2] *= 0.7;
        for _ in 0..2000 {
            assert_eq!(rig.step(dt, &cmd, &actual, [0.0; 4]), None);
        }
    }

    /// Half a rotor found as half when the measured vertical velocity steps at every position
    /// fix (100 Hz, as the estimator's output does when a fix is fused: piecewise constant,
    /// 5 mm/s standard deviation, the size of the motion-capture estimate's velocity error) and
    /// the forces swing at 5 Hz (a loop with the rotor lag, as csmc-dob flies the SITL): the
    /// estimate over the persistence window. Read off one step, the lag inverted at that
    /// step, a fix's step counts 20-fold and the rotor was declared failed.
    #[test]
    fn half_a_rotor_is_half_with_stepping_velocity_and_swinging_forces() {
        let dt = 1e-3;
        let mut worst = 0.0f32;
        for seed in 0..20u32 {
            let mut rig = Rig::new();
            let hover = hover(&rig.p);
            let mut lcg = 12345u32.wrapping_add(seed.wrapping_mul(2654435761));
            let mut noise = || {
                lcg = lcg.wrapping_mul(1664525).wrapping_add(1013904223);
                // uniform in [-1, 1), times sqrt(3) for unit variance
                ((lcg >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0) * 1.732
            };
            let mut offset = 0.0f32;
            let mut found = None;
            for k in 0..1500 {
                let t = k as f32 * dt;
                let swing = 3.0 * libm::sinf(2.0 * core::f32::consts::PI * 5.0 * t);
                let cmd: [f32; 6] =
                    core::array::from_fn(|i| hover[i] + if i % 2 == 0 { swing } else { -swing });
                let mut actual = cmd;
                if k >= 1000 {
                    actual[0] *= 0.5;
                }
                if k % 10 == 0 {
                    offset = 0.005 * noise();
                }
                // the monitor reads the true velocity plus the estimate's error
                let truth = rig.v;
                rig.v[3] += offset;
                let g = rig.g();
                let det = rig.mon.assess(dt, &rig.v, &g, &rig.al);
                let u = rig.al.forward(&cmd);
                let f = [0.0, 0.0, 0.0, -rig.p.g];
                rig.mon.update(dt, &rig.v, &f, &g, &u, &cmd);
                rig.v = truth;
                let ua = RotorAllocator::new(&rig.p).forward(&actual);
                for m in 0..4 {
                    rig.v[m] += dt * (f[m] + g[m] * ua[m]);
                }
                if let Some(d) = det {
                    assert!(k >= 1000, "seed {seed}: a decision before the fault: {d:?}");
                    found = Some(d);
                    break;
                }
            }
            let d = found.unwrap_or_else(|| panic!("seed {seed}: half a rotor not found"));
            assert_eq!(d.rotor, 0);
            worst = worst.max((d.effectiveness - 0.5).abs());
        }
        assert!(worst < 0.1, "worst effectiveness error {worst}");
    }

    /// Table 1's channel faults and a mass change are not rotor losses: a step loss of 25 %
    /// on a large torque or 20 % on the thrust, and the thrust shortfall of a mass grown 1.9x.
    #[test]
    fn channel_faults_and_mass_change_are_not_rotor_losses() {
        let dt = 1e-3;
        let p = PhysicalParams::default();
        let t = p.total_mass() * p.g;
        let cases: [(&str, [f32; 4]); 5] = [
            ("U1 x0.75 at 2 N m", [-0.5, 0.0, 0.0, 0.0]),
            ("U2 x0.75 at 2 N m", [0.0, -0.5, 0.0, 0.0]),
            ("U3 x0.75 at 0.4 N m", [0.0, 0.0, -0.1, 0.0]),
            ("U4 x0.8", [0.0, 0.0, 0.0, -0.2 * t]),
            ("mass x1.9", [0.0, 0.0, 0.0, -(1.0 - 1.0 / 1.9) * t]),
        ];
        for (what, extra) in cases {
            let mut rig = Rig::new();
            let cmd = hover(&rig.p);
            for _ in 0..500 {
                rig.step(dt, &cmd, &cmd, [0.0; 4]);
            }
            for _ in 0..3000 {
                assert_eq!(rig.step(dt, &cmd, &cmd, extra), None, "{what}");
            }
            let (_, c, _) = rig.mon.reading().best.unwrap_or((0, 0.0, 0.0));
            assert!(c < 0.9, "{what}: cosine {c}");
        }
    }

    /// A rotor stopping while the thrust drops by much more (the grown mass and Table 1's
    /// `U4` fault at the same instant): the torque-part test still names the rotor.
    #[test]
    fn a_rotor_stopping_with_a_thrust_loss_is_still_found() {
        let dt = 1e-3;
        let p = PhysicalParams::default();
        let t = p.total_mass() * p.g;
        for rotor in 0..6 {
            let mut rig = Rig::new();
            let cmd = hover(&rig.p);
            for _ in 0..500 {
                rig.step(dt, &cmd, &cmd, [0.0; 4]);
            }
            let mut actual = cmd;
            actual[rotor] = 0.0;
            let extra = [0.0, 0.0, 0.0, -0.5 * t];
            let mut found = None;
            for _ in 0..200 {
                if let Some(d) = rig.step(dt, &cmd, &actual, extra) {
                    found = Some(d);
                    break;
                }
            }
            let d = found.unwrap_or_else(|| panic!("rotor {rotor} not found"));
            assert_eq!(d.rotor, rotor);
            let (_, c, _) = rig.mon.reading().best.unwrap();
            assert!(c < 0.95, "the whole-column test alone would not pass: {c}");
        }
    }

    #[test]
    fn disabled_monitor_never_decides() {
        let dt = 1e-3;
        let mut rig = Rig::new();
        rig.mon = RotorMonitor::new(
            &rig.p,
            &RotorMonitorConfig {
                enable: 0.0,
                ..Default::default()
            },
        );
        let cmd = hover(&rig.p);
        let mut actual = cmd;
        actual[0] = 0.0;
        for _ in 0..500 {
            rig.step(dt, &cmd, &cmd, [0.0; 4]);
        }
        for _ in 0..500 {
            assert_eq!(rig.step(dt, &cmd, &actual, [0.0; 4]), None);
        }
        // it still sees it
        assert_eq!(rig.mon.reading().best.map(|b| b.0), Some(0));
    }
    /// After a restart the monitor holds off for `HOLD_OFF_S` (a rotor stopped at once is
    /// found only after it), and after a failure decision a restart keeps that decision (no
    /// second rotor is declared).
    #[test]
    fn a_restart_holds_off_and_keeps_the_decisions() {
        let dt = 1e-3;
        let mut rig = Rig::new();
        let cmd = hover(&rig.p);
        for _ in 0..500 {
            rig.step(dt, &cmd, &cmd, [0.0; 4]);
        }
        rig.mon.restart();
        let mut actual = cmd;
        actual[1] = 0.0;
        let mut found = None;
        for k in 0..1000 {
            if let Some(d) = rig.step(dt, &cmd, &actual, [0.0; 4]) {
                found = Some((k, d));
                break;
            }
        }
        let (k, d) = found.expect("found after the hold-off");
        assert_eq!(d.rotor, 1);
        let t = (k + 1) as f32 * dt;
        assert!(t >= HOLD_OFF_S, "decided {t} s after a restart");
        // the failure stays the last decision across a restart: rotor 4 stopping too is not
        // declared
        rig.mon.restart();
        assert_eq!(rig.mon.last_detection().map(|d| d.rotor), Some(1));
        actual[4] = 0.0;
        for _ in 0..2000 {
            assert_eq!(rig.step(dt, &cmd, &actual, [0.0; 4]), None);
        }
    }
}
