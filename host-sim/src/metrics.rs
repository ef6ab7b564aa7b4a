//! Figures of merit: ISE, IAE, ITAE of the tracking errors (section 8, Table 6) and the
//! chattering energies J1, J2 (104)-(105) (Table 5), and the `summary.json` they go into.
//!
//! Exact definitions (also in `docs/results.md`). With control period `dt`, `N` steps, step `i`
//! at time `t_i = i dt`, tracked outputs `o in {x, y, z, psi, q1, q2}` and error
//! `e_o(t_i) = o_d(t_i) - o(t_i)` (reference minus plant state at the start of step `i`):
//! - `ISE_o = sum_i e_o(t_i)^2 dt`, `IAE_o = sum_i |e_o(t_i)| dt`,
//!   `ITAE_o = sum_i t_i |e_o(t_i)| dt` (rectangle rule over every control step);
//! - `max_abs_error_o = max_i |e_o(t_i)|`;
//! - `J1 = 1/2 sum_{k=0}^{p-1} U(t_{i_k})^T U(t_{i_k})`, `J2 = 1/2 sum_k tau^T tau` at the
//!   `p` evenly spaced steps `i_k = floor(k N / p)`, `k = 0..p-1`, where `U = [U1..U4]` and
//!   `tau = [tau1, tau2]` are what the controller commanded at that step (`Command::u`, the
//!   allocated `U` of (6), and `Command::tau`), in N m and N. With `p = 4500` over 45 s at
//!   1 kHz this is every 10th step (every 10 ms).
//!
//! - after the initial transient (`from_s = [metrics] transient_s`, default 5 s): the same
//!   ISE, IAE and ITAE over the steps with `t_i >= from_s` only (ITAE still weighs by the
//!   absolute `t_i`);
//! - chattering at the control rate, over consecutive steps `k = 1..N-1` of a command vector
//!   `v` (`U1..U3` in N m, `tau` in N m, the six commanded rotor forces `Command::rotor_forces`
//!   in N): increment energy `1/2 sum_k ||v_k - v_(k-1)||_2^2` and total variation
//!   `sum_k ||v_k - v_(k-1)||_1`. Unlike J1 (which U4's trim thrust dominates) these vanish
//!   for a constant command and grow with every switch;
//! - status fractions: the share of steps whose status has `TILT_LIMITED`,
//!   `ALLOCATION_SATURATED`, `GAIN_GUARDED`.
//!
//! - estimation (`[sensors] model = "real"` only; absent from `summary.json` otherwise): over
//!   the steps with `t_i >= 1 s` ([`ESTIMATION_FROM_S`]), the RMS and the largest of the errors
//!   of what the estimator handed to the controller against the true state at `t_i`, as
//!   [`crate::sensors::estimate_errors`] defines them: tilt (the angle between the estimated
//!   and true body z axes, rad), yaw (rad), position and velocity (Euclidean, m, m/s).
//!
//! Angles (psi, q1, q2) enter in radians.
//!
//! Lost track ([`TrackRule`], [`LOST_TRACK`]): a run *loses track* at the first step with
//! `t_i >= 5 s` where `|e_z(t_i)| > 0.3 m` or `sqrt(e_x^2 + e_y^2)(t_i) > 1 m` (issue 18's
//! rule: not diverging is not tracking).

use crate::sim::StepRecord;
use mmuav_core::signals::Status;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The six tracked outputs, in the order of the error arrays.
pub const OUTPUTS: [&str; 6] = ["x", "y", "z", "psi", "q1", "q2"];

/// One figure per tracked output.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerOutput {
    /// x, m-based.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// psi (rad-based).
    pub psi: f64,
    /// q1 (rad-based).
    pub q1: f64,
    /// q2 (rad-based).
    pub q2: f64,
}

impl PerOutput {
    fn from_array(a: [f64; 6]) -> Self {
        Self {
            x: a[0],
            y: a[1],
            z: a[2],
            psi: a[3],
            q1: a[4],
            q2: a[5],
        }
    }

    /// As an array in [`OUTPUTS`] order.
    pub fn to_array(&self) -> [f64; 6] {
        [self.x, self.y, self.z, self.psi, self.q1, self.q2]
    }
}

/// The figures of one controller on one scenario (the schema of `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSummary {
    /// Integral of squared error.
    pub ise: PerOutput,
    /// Integral of absolute error.
    pub iae: PerOutput,
    /// Integral of time times absolute error.
    pub itae: PerOutput,
    /// (104).
    pub j1: f64,
    /// (105).
    pub j2: f64,
    /// Largest absolute error.
    pub max_abs_error: PerOutput,
    /// Whether the run left the envelope or went non-finite (and was stopped).
    pub diverged: bool,
    /// ISE, IAE, ITAE after the initial transient.
    pub after_transient: AfterTransient,
    /// Increment energy and total variation of the commands at the control rate.
    pub chattering: Chattering,
    /// Fraction of the steps with each status flag.
    pub status_fraction: StatusFraction,
    /// Control steps simulated.
    pub steps: u64,
    /// Wall-clock time of the run, s.
    pub wall_s: f64,
    /// The estimator's accuracy (real sensors only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimation: Option<Estimation>,
}

/// The estimator's errors after [`ESTIMATION_FROM_S`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Estimation {
    /// Root mean square of each error.
    pub rms: EstimationErrors,
    /// Largest of each error.
    pub max: EstimationErrors,
}

/// Tilt (rad), yaw (rad), position (m), velocity (m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimationErrors {
    /// Angle between the estimated and true body z axes, rad.
    pub tilt: f64,
    /// |wrap(psi_hat - psi)|, rad.
    pub yaw: f64,
    /// Position error norm, m.
    pub position: f64,
    /// Velocity error norm, m/s.
    pub velocity: f64,
}

impl EstimationErrors {
    fn from_array(v: [f64; 4]) -> Self {
        Self {
            tilt: v[0],
            yaw: v[1],
            position: v[2],
            velocity: v[3],
        }
    }
}

/// The estimation errors are scored from this time on, s (issue 17: "after the first second").
pub const ESTIMATION_FROM_S: f64 = 1.0;

/// ISE, IAE, ITAE over `t >= from_s`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AfterTransient {
    /// Start of the window, s.
    pub from_s: f64,
    /// Integral of squared error over the window.
    pub ise: PerOutput,
    /// Integral of absolute error over the window.
    pub iae: PerOutput,
    /// Integral of time times absolute error over the window (absolute time).
    pub itae: PerOutput,
}

/// One chattering figure for the three command vectors.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerCommand {
    /// `U1..U3`, N m.
    pub u1_u3: f64,
    /// `tau1, tau2`, N m.
    pub tau: f64,
    /// The six commanded rotor forces, N.
    pub rotors: f64,
}

/// Chattering at the control rate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Chattering {
    /// `1/2 sum_k ||v_k - v_(k-1)||^2`.
    pub increment_energy: PerCommand,
    /// `sum_k ||v_k - v_(k-1)||_1`.
    pub total_variation: PerCommand,
}

/// Fraction of the steps with a status flag.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatusFraction {
    /// `TILT_LIMITED`.
    pub tilt_limited: f64,
    /// `ALLOCATION_SATURATED`.
    pub allocation_saturated: f64,
    /// `GAIN_GUARDED`.
    pub gain_guarded: f64,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Scenario duration, s.
    pub duration_s: f64,
    /// By controller name (`Variant::name()`).
    pub controllers: BTreeMap<String, ControllerSummary>,
}

/// Accumulates the figures over the steps of one run.
#[derive(Debug, Clone)]
pub struct Accumulator {
    dt: f64,
    total_steps: u64,
    p: u64,
    next_k: u64,
    ise: [f64; 6],
    iae: [f64; 6],
    itae: [f64; 6],
    max_abs: [f64; 6],
    j1: f64,
    j2: f64,
    steps: u64,
    from_s: f64,
    late: [[f64; 6]; 3],
    prev: Option<[f32; 11]>,
    energy: [f64; 3],
    variation: [f64; 3],
    flags: [u64; 3],
    est_sq: [f64; 4],
    est_max: [f64; 4],
    est_n: u64,
}

/// `U1..U3`, `tau`, rotor forces of a command, in one vector.
fn command_vector(r: &StepRecord) -> [f32; 11] {
    let c = &r.command;
    let mut v = [0.0f32; 11];
    v[..3].copy_from_slice(&c.u[..3]);
    v[3..5].copy_from_slice(&c.tau);
    v[5..].copy_from_slice(&c.rotor_forces);
    v
}

impl Accumulator {
    /// For a run of `total_steps` steps of `dt` with `p` chattering samples.
    pub fn new(dt: f64, total_steps: u64, p: u64) -> Self {
        Self {
            dt,
            total_steps: total_steps.max(1),
            p: p.max(1),
            next_k: 0,
            ise: [0.0; 6],
            iae: [0.0; 6],
            itae: [0.0; 6],
            max_abs: [0.0; 6],
            j1: 0.0,
            j2: 0.0,
            steps: 0,
            from_s: 5.0,
            late: [[0.0; 6]; 3],
            prev: None,
            energy: [0.0; 3],
            variation: [0.0; 3],
            flags: [0; 3],
            est_sq: [0.0; 4],
            est_max: [0.0; 4],
            est_n: 0,
        }
    }

    /// The start of the after-transient window, s (default 5).
    pub fn with_transient(mut self, from_s: f64) -> Self {
        self.from_s = from_s;
        self
    }

    /// The tracking errors `o_d - o` of a record, [`OUTPUTS`] order.
    pub fn errors(r: &StepRecord) -> [f64; 6] {
        let d = r.reference.outputs();
        let s = &r.state;
        let o = [
            s.position[0],
            s.position[1],
            s.position[2],
            s.attitude[2],
            s.joint[0],
            s.joint[1],
        ];
        [0, 1, 2, 3, 4, 5].map(|i| d[i] - o[i])
    }

    /// Add one step.
    pub fn push(&mut self, r: &StepRecord) {
        let e = Self::errors(r);
        for (i, &ei) in e.iter().enumerate() {
            let a = ei.abs();
            self.ise[i] += ei * ei * self.dt;
            self.iae[i] += a * self.dt;
            self.itae[i] += r.t * a * self.dt;
            self.max_abs[i] = self.max_abs[i].max(a);
            if r.t >= self.from_s {
                self.late[0][i] += ei * ei * self.dt;
                self.late[1][i] += a * self.dt;
                self.late[2][i] += r.t * a * self.dt;
            }
        }
        let v = command_vector(r);
        if let Some(p) = self.prev {
            for (g, range) in [(0usize, 0..3), (1, 3..5), (2, 5..11)] {
                for j in range {
                    let d = v[j] as f64 - p[j] as f64;
                    self.energy[g] += 0.5 * d * d;
                    self.variation[g] += d.abs();
                }
            }
        }
        self.prev = Some(v);
        for (n, flag) in self.flags.iter_mut().zip([
            Status::TILT_LIMITED,
            Status::ALLOCATION_SATURATED,
            Status::GAIN_GUARDED,
        ]) {
            if r.command.status.contains(flag) {
                *n += 1;
            }
        }
        if self.next_k < self.p && r.step == self.next_k * self.total_steps / self.p {
            let u = &r.command.u;
            let tau = &r.command.tau;
            self.j1 += 0.5 * u.iter().map(|&v| (v as f64) * (v as f64)).sum::<f64>();
            self.j2 += 0.5 * tau.iter().map(|&v| (v as f64) * (v as f64)).sum::<f64>();
            self.next_k += 1;
        }
        if let Some(m) = &r.estimate {
            if r.t >= ESTIMATION_FROM_S {
                let e = crate::sensors::estimate_errors(m, &r.state);
                for ((sq, mx), ei) in self.est_sq.iter_mut().zip(&mut self.est_max).zip(e) {
                    *sq += ei * ei;
                    // NaN-propagating max: a non-finite estimate must show
                    if ei.is_nan() || ei > *mx {
                        *mx = ei;
                    }
                }
                self.est_n += 1;
            }
        }
        self.steps += 1;
    }

    /// Number of chattering samples taken so far.
    pub fn samples(&self) -> u64 {
        self.next_k
    }

    /// The summary of the run.
    pub fn finish(&self, diverged: bool, wall_s: f64) -> ControllerSummary {
        ControllerSummary {
            ise: PerOutput::from_array(self.ise),
            iae: PerOutput::from_array(self.iae),
            itae: PerOutput::from_array(self.itae),
            j1: self.j1,
            j2: self.j2,
            max_abs_error: PerOutput::from_array(self.max_abs),
            diverged,
            after_transient: AfterTransient {
                from_s: self.from_s,
                ise: PerOutput::from_array(self.late[0]),
                iae: PerOutput::from_array(self.late[1]),
                itae: PerOutput::from_array(self.late[2]),
            },
            chattering: Chattering {
                increment_energy: PerCommand {
                    u1_u3: self.energy[0],
                    tau: self.energy[1],
                    rotors: self.energy[2],
                },
                total_variation: PerCommand {
                    u1_u3: self.variation[0],
                    tau: self.variation[1],
                    rotors: self.variation[2],
                },
            },
            status_fraction: {
                let n = self.steps.max(1) as f64;
                StatusFraction {
                    tilt_limited: self.flags[0] as f64 / n,
                    allocation_saturated: self.flags[1] as f64 / n,
                    gain_guarded: self.flags[2] as f64 / n,
                }
            },
            steps: self.steps,
            wall_s,
            estimation: (self.est_n > 0).then(|| {
                let n = self.est_n as f64;
                Estimation {
                    rms: EstimationErrors::from_array(self.est_sq.map(|v| (v / n).sqrt())),
                    max: EstimationErrors::from_array(self.est_max),
                }
            }),
        }
    }
}

/// When a run counts as having lost track: at a step with `t_i >= after_s`, the altitude error
/// `|e_z|` above `z_m` or the horizontal error `sqrt(e_x^2 + e_y^2)` above `xy_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackRule {
    /// The rule applies from this time on, s.
    pub after_s: f64,
    /// Largest altitude error still tracking, m.
    pub z_m: f64,
    /// Largest horizontal error still tracking, m.
    pub xy_m: f64,
}

/// CHOICE: issue 18 ("Campaigns count lost track": after 5 s, `|e_z| > 0.3 m` or horizontal
/// error > 1 m at any time). 5 s is also the after-transient window of the tables.
pub const LOST_TRACK: TrackRule = TrackRule {
    after_s: 5.0,
    z_m: 0.3,
    xy_m: 1.0,
};

impl TrackRule {
    /// True when the record's errors break the rule.
    pub fn breaks(&self, r: &StepRecord) -> bool {
        if r.t < self.after_s {
            return false;
        }
        let e = Accumulator::errors(r);
        // `!(a <= b)`: a non-finite error breaks the rule too
        !(e[2].abs() <= self.z_m && e[0].hypot(e[1]) <= self.xy_m)
    }
}

/// Watches the steps of one run for the first that breaks a [`TrackRule`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackWatch {
    rule: TrackRule,
    lost_at: Option<f64>,
}

impl TrackWatch {
    /// Watching for `rule`.
    pub fn new(rule: TrackRule) -> Self {
        Self {
            rule,
            lost_at: None,
        }
    }

    /// Add one step.
    pub fn push(&mut self, r: &StepRecord) {
        if self.lost_at.is_none() && self.rule.breaks(r) {
            self.lost_at = Some(r.t);
        }
    }

    /// The time of the first step that broke the rule, s; `None` while tracking.
    pub fn lost_at(&self) -> Option<f64> {
        self.lost_at
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_error_and_input_give_closed_forms() {
        // 45 s at 1 kHz, error 0.1 m on x, U = [0, 0, 0, 10], tau = [1, 1].
        let n = 45_000;
        let mut acc = Accumulator::new(1e-3, n, 4500);
        for i in 0..n {
            let mut r = StepRecord {
                step: i,
                t: i as f64 * 1e-3,
                ..Default::default()
            };
            r.reference.position[0].v = 0.1;
            r.command.u = [0.0, 0.0, 0.0, 10.0];
            r.command.tau = [1.0, 1.0];
            acc.push(&r);
        }
        let s = acc.finish(false, 0.0);
        assert_eq!(acc.samples(), 4500);
        assert!((s.ise.x - 0.01 * 45.0).abs() < 1e-9);
        assert!((s.iae.x - 0.1 * 45.0).abs() < 1e-9);
        // sum t_i dt ~ T^2/2 (minus half a step)
        assert!((s.itae.x - 0.1 * (45.0f64 * 45.0 / 2.0)).abs() < 0.01);
        assert!((s.j1 - 0.5 * 100.0 * 4500.0).abs() < 1e-6);
        assert!((s.j2 - 0.5 * 2.0 * 4500.0).abs() < 1e-6);
        assert_eq!(s.ise.y, 0.0);
        assert!((s.max_abs_error.x - 0.1).abs() < 1e-12);
        // a constant command does not chatter; 40 s of the 45 are after the transient
        assert_eq!(s.chattering.increment_energy.u1_u3, 0.0);
        assert_eq!(s.chattering.total_variation.tau, 0.0);
        assert!((s.after_transient.ise.x - 0.01 * 40.0).abs() < 1e-6);
        assert_eq!(s.status_fraction.tilt_limited, 0.0);
    }

    #[test]
    fn alternating_command_gives_closed_form_chattering_and_flag_fractions() {
        // U1 alternates +-1 every step (a switch of 2 N m): energy 1/2 * 4 per step, variation 2;
        // every second step tilt-limited.
        let n = 1000u64;
        let mut acc = Accumulator::new(1e-3, n, 10).with_transient(0.5);
        for i in 0..n {
            let mut r = StepRecord {
                step: i,
                t: i as f64 * 1e-3,
                ..Default::default()
            };
            r.command.u[0] = if i % 2 == 0 { 1.0 } else { -1.0 };
            r.command.rotor_forces[3] = i as f32; // a ramp: variation 1 per step
            if i % 2 == 1 {
                r.command.status = Status::TILT_LIMITED;
            }
            r.reference.position[1].v = if r.t >= 0.5 { 1.0 } else { 0.0 };
            acc.push(&r);
        }
        let s = acc.finish(false, 0.0);
        let k = (n - 1) as f64;
        assert!((s.chattering.increment_energy.u1_u3 - 2.0 * k).abs() < 1e-9);
        assert!((s.chattering.total_variation.u1_u3 - 2.0 * k).abs() < 1e-9);
        assert!((s.chattering.total_variation.rotors - k).abs() < 1e-9);
        assert!((s.chattering.increment_energy.rotors - 0.5 * k).abs() < 1e-9);
        assert_eq!(s.chattering.total_variation.tau, 0.0);
        assert!((s.status_fraction.tilt_limited - 0.5).abs() < 1e-12);
        assert_eq!(s.status_fraction.allocation_saturated, 0.0);
        assert_eq!(s.after_transient.from_s, 0.5);
        assert!((s.after_transient.ise.y - 0.5).abs() < 1e-9);
        assert!((s.ise.y - s.after_transient.ise.y).abs() < 1e-12);
    }

    fn at(t: f64, ex: f64, ey: f64, ez: f64) -> StepRecord {
        let mut r = StepRecord {
            t,
            ..Default::default()
        };
        r.reference.position[0].v = ex;
        r.reference.position[1].v = ey;
        r.reference.position[2].v = ez;
        r
    }

    #[test]
    fn lost_track_rule_after_5_s_on_altitude_and_horizontal_error() {
        let rule = LOST_TRACK;
        // before 5 s nothing counts, however large
        assert!(!rule.breaks(&at(4.999, 5.0, 5.0, 5.0)));
        // at the bounds still tracking, beyond them lost
        assert!(!rule.breaks(&at(5.0, 0.6, 0.8, -0.3)));
        assert!(rule.breaks(&at(5.0, 0.0, 0.0, -0.3001)));
        assert!(rule.breaks(&at(20.0, 0.0, 0.0, 0.31)));
        assert!(rule.breaks(&at(20.0, 0.61, 0.8, 0.0)));
        assert!(!rule.breaks(&at(20.0, 0.99, 0.0, 0.29)));
        assert!(rule.breaks(&at(20.0, f64::NAN, 0.0, 0.0)));
        let mut w = TrackWatch::new(rule);
        for (t, ez) in [(1.0, 2.0), (6.0, 0.1), (7.0, 0.5), (8.0, 0.0), (9.0, 0.9)] {
            w.push(&at(t, 0.0, 0.0, ez));
        }
        assert_eq!(w.lost_at(), Some(7.0));
    }
}
