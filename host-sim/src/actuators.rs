//! The actuators between the flight core's command and the plant (issue 17, ours; the paper's
//! plant applies its inputs at once): a transport delay of the whole command, first-order rotor
//! dynamics with separate up and down time constants, and a first-order lag of the arm-joint
//! torques.
//!
//! ```text
//! c_k          the command of step k (six rotor forces, two arm torques), from the samples of t_k
//! c~_k = c_{k-n}                                    transport delay of n control periods (ring buffer)
//! r_k  = clamp(fault(c~_k^F), F_min, F_max)         rotor target: rotor fault and limits (per rotor)
//! r_k^tau = k_tau c~_k^tau + b_tau                  arm target: channel faults of Table 1 on tau
//! dF/dt = (r - F) / tau,  tau = tau_up if r > F else tau_down       rotor thrust state F
//! dT/dt = (r^tau - T) / tau_arm                                     produced arm torque T
//! ```
//!
//! The lags are integrated exactly over each RK4 sub-step `h` with the target held:
//! `F(t + h) = r + (F(t) - r) e^(-h/tau)`, and the plant gets the exact mean of the force over the
//! sub-step, `r + (F(t) - r) tau/h (1 - e^(-h/tau))`, so the impulse each sub-step delivers is
//! exact (the RK4 holds it, as it held the command before). An exponential never crosses its
//! target, so within a sub-step the direction (up or down) does not change.
//!
//! Where faults act (a real rotor has them on what it produces): a rotor fault and the rotor
//! force limits shape the target the thrust state moves toward (a rotor switched off spins down
//! with `tau_down`, a stuck rotor stays at the thrust it had), so the thrust state always lies in
//! `[F_min, F_max]`; the channel faults (2)-(3) on `U1..U4` act on the `U` the produced forces
//! give through (6), as before; those on `tau1, tau2` shape the arm target.
//!
//! [`ActuatorSpec::ideal`] is the paper's vehicle: no delay, no lag, the code path of before this
//! module (bit-identical results).

use serde::{Deserialize, Serialize};

/// CHOICE: rotor spin-up time constant 12.5 ms, PX4's Gazebo Classic multicopter motor model
/// (`timeConstantUp` of the iris and x500 models, PX4-SITL_gazebo `gazebo_motor_model`).
pub const DEFAULT_ROTOR_TAU_UP_S: f64 = 0.0125;
/// CHOICE: rotor spin-down time constant 25 ms, the same model's `timeConstantDown`.
pub const DEFAULT_ROTOR_TAU_DOWN_S: f64 = 0.025;
/// CHOICE: arm-joint torque lag 5 ms. Neither PX4's nor Gazebo's models have a torque-driven
/// joint; a joint motor behind a current loop has an electrical time constant `L/R` of 0.1-1 ms,
/// and a smart servo (Dynamixel-class) takes its goal current over a serial bus at about 1 kHz.
/// We take 5 ms, a conservative bound on the current loop plus the bus; no datasheet gives this
/// figure, replace it by the real arm's measured torque step response.
pub const DEFAULT_ARM_TAU_S: f64 = 0.005;
/// Longest transport delay a scenario may ask for, s (bounds the ring buffer).
pub const MAX_DELAY_S: f64 = 1.0;
/// Largest delay budget a scenario may state, s: the controller's `VB_DELAY_U` range (its
/// rule-11 bound keeps 64 periods of commands, `mmuav_core::control::lag_surface::DELAY_HISTORY`).
pub const MAX_DELAY_BUDGET_S: f64 = 0.03;
/// Longest time constant a scenario may ask for, s.
pub const MAX_TAU_S: f64 = 10.0;

/// `[actuators]` of a scenario file. A file without the section gets the real actuators with
/// the defaults below; the paper's files say `ideal = true`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// The paper's instant actuators: no delay, no lag (the other keys must then be absent).
    #[serde(default)]
    pub ideal: bool,
    /// Rotor thrust time constant when the target is above the thrust, s
    /// (default [`DEFAULT_ROTOR_TAU_UP_S`]; 0 = instant).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_tau_up_s: Option<f64>,
    /// Rotor thrust time constant when the target is below the thrust, s
    /// (default [`DEFAULT_ROTOR_TAU_DOWN_S`]; 0 = instant).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_tau_down_s: Option<f64>,
    /// Arm-joint torque time constant, s (default [`DEFAULT_ARM_TAU_S`]; 0 = instant).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_tau_s: Option<f64>,
    /// Transport delay of the whole command, s, rounded to whole control periods (default one
    /// control period: the command computed from the samples of step k acts from step k+1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_s: Option<f64>,
    /// The delay budget `T_u`, s: an extra transport delay, beyond `delay_s`, that the
    /// controller's loops are designed to tolerate (`VB_DELAY_U`, rule 11 of
    /// `mmuav_core::control::design`). Not part of the plant: the plant's delay is `delay_s`.
    /// Default 0 (no budget).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_uncertainty_s: Option<f64>,
}

/// The actuator model of one run, resolved from an [`ActuatorSpec`] and the control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorModel {
    /// The paper's instant actuators.
    pub ideal: bool,
    /// Rotor time constant up, s.
    pub rotor_tau_up_s: f64,
    /// Rotor time constant down, s.
    pub rotor_tau_down_s: f64,
    /// Arm torque time constant, s.
    pub arm_tau_s: f64,
    /// Transport delay in whole control periods.
    pub delay_periods: usize,
    /// The delay budget stated to the controller, s (not applied to the plant).
    pub delay_uncertainty_s: f64,
}

impl ActuatorSpec {
    /// The paper's instant actuators.
    pub fn ideal() -> Self {
        Self {
            ideal: true,
            ..Default::default()
        }
    }

    /// Check every value; the error names the key (`actuators.<key>: ...`).
    pub fn validate(&self) -> Result<(), String> {
        let keys = [
            ("rotor_tau_up_s", self.rotor_tau_up_s, MAX_TAU_S),
            ("rotor_tau_down_s", self.rotor_tau_down_s, MAX_TAU_S),
            ("arm_tau_s", self.arm_tau_s, MAX_TAU_S),
            ("delay_s", self.delay_s, MAX_DELAY_S),
            (
                "delay_uncertainty_s",
                self.delay_uncertainty_s,
                MAX_DELAY_BUDGET_S,
            ),
        ];
        for (key, v, max) in keys {
            let Some(v) = v else { continue };
            if self.ideal {
                return Err(format!(
                    "actuators.{key}: not allowed with `ideal = true` (the ideal actuators have no lag and no delay)"
                ));
            }
            if !v.is_finite() {
                return Err(format!("actuators.{key}: must be finite (got {v})"));
            }
            if v < 0.0 {
                return Err(format!("actuators.{key}: must be >= 0 (got {v})"));
            }
            if v > max {
                return Err(format!("actuators.{key}: at most {max} s (got {v})"));
            }
        }
        Ok(())
    }

    /// The model for control period `dt`. The delay is rounded to whole periods (a delay of
    /// 1.4 periods acts as 1, 1.5 as 2).
    pub fn resolve(&self, dt: f64) -> ActuatorModel {
        if self.ideal {
            return ActuatorModel {
                ideal: true,
                rotor_tau_up_s: 0.0,
                rotor_tau_down_s: 0.0,
                arm_tau_s: 0.0,
                delay_periods: 0,
                delay_uncertainty_s: 0.0,
            };
        }
        let delay = self.delay_s.unwrap_or(dt);
        ActuatorModel {
            ideal: false,
            rotor_tau_up_s: self.rotor_tau_up_s.unwrap_or(DEFAULT_ROTOR_TAU_UP_S),
            rotor_tau_down_s: self.rotor_tau_down_s.unwrap_or(DEFAULT_ROTOR_TAU_DOWN_S),
            arm_tau_s: self.arm_tau_s.unwrap_or(DEFAULT_ARM_TAU_S),
            delay_periods: (delay / dt).round() as usize,
            delay_uncertainty_s: self.delay_uncertainty_s.unwrap_or(0.0),
        }
    }
}

/// The two groups of actuators, for a per-group extra delay or loop gain (stability margins).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActuatorGroup {
    /// The six rotor force commands.
    Rotors,
    /// The two arm-joint torque commands.
    Arm,
}

impl ActuatorGroup {
    fn index(self) -> usize {
        match self {
            ActuatorGroup::Rotors => 0,
            ActuatorGroup::Arm => 1,
        }
    }
}

/// One whole command: the six rotor forces (N) and the two arm torques (N m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WholeCommand {
    /// Rotor forces `F1..F6`, N.
    pub forces: [f64; 6],
    /// Arm torques `tau1, tau2`, N m.
    pub tau: [f64; 2],
}

/// A transport delay of whole commands: a fixed ring buffer; the rotor and arm parts may be read
/// at different ages (a margins tool delays one group more than the other).
#[derive(Debug, Clone)]
pub struct CommandDelay {
    buf: Vec<WholeCommand>,
    /// Index of the newest command.
    head: usize,
    primed: bool,
}

impl CommandDelay {
    /// A buffer able to return commands up to `max_periods` old.
    pub fn new(max_periods: usize) -> Self {
        Self {
            buf: vec![WholeCommand::default(); max_periods + 1],
            head: 0,
            primed: false,
        }
    }

    /// Oldest age that can be read.
    pub fn max_periods(&self) -> usize {
        self.buf.len() - 1
    }

    /// Make room for commands up to `max_periods` old, keeping the history (ages beyond the old
    /// buffer read its oldest command).
    pub fn grow(&mut self, max_periods: usize) {
        if max_periods <= self.max_periods() {
            return;
        }
        let n = max_periods + 1;
        let buf = (0..n).map(|i| self.get(n - 1 - i)).collect();
        self.buf = buf;
        self.head = n - 1;
    }

    /// Push the command of this step. The first push fills the whole buffer with it (as if it
    /// had been held before the run started).
    pub fn push(&mut self, c: WholeCommand) {
        if !self.primed {
            self.buf.fill(c);
            self.primed = true;
        }
        self.head = (self.head + 1) % self.buf.len();
        self.buf[self.head] = c;
    }

    /// The command pushed `age` steps ago (0 = the newest), `age` capped at
    /// [`CommandDelay::max_periods`].
    pub fn get(&self, age: usize) -> WholeCommand {
        let n = self.buf.len();
        let age = age.min(n - 1);
        self.buf[(self.head + n - age) % n]
    }
}

/// Exact first-order step over `h` toward `target` with time constant `tau`: the value at the end
/// and the mean over the step. `tau = 0` is instant (end and mean are the target).
pub fn lag_step(x: f64, target: f64, tau: f64, h: f64) -> (f64, f64) {
    if tau <= 0.0 {
        return (target, target);
    }
    let r = h / tau;
    let a = (-r).exp();
    // (1 - e^-r) / r, with its series near 0 (no cancellation)
    let m = if r < 1e-6 {
        1.0 - 0.5 * r
    } else {
        -(-r).exp_m1() / r
    };
    let e = x - target;
    (target + e * a, target + e * m)
}

/// The rotor and arm lag states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagState {
    /// Thrust each rotor produces now, N.
    pub forces: [f64; 6],
    /// Arm torques produced now, N m.
    pub tau: [f64; 2],
}

impl LagState {
    /// Advance by `h` toward the targets; returns the mean forces and torques over `h`.
    pub fn step(
        &mut self,
        model: &ActuatorModel,
        target_f: &[f64; 6],
        target_tau: &[f64; 2],
        h: f64,
    ) -> WholeCommand {
        let mut mean = WholeCommand::default();
        for ((x, &r), m) in self.forces.iter_mut().zip(target_f).zip(&mut mean.forces) {
            let tau = if r > *x {
                model.rotor_tau_up_s
            } else {
                model.rotor_tau_down_s
            };
            (*x, *m) = lag_step(*x, r, tau, h);
        }
        for ((x, &r), m) in self.tau.iter_mut().zip(target_tau).zip(&mut mean.tau) {
            (*x, *m) = lag_step(*x, r, model.arm_tau_s, h);
        }
        mean
    }
}

/// What a margins tool can add to the loop: an extra transport delay and a gain per
/// [`ActuatorGroup`], applied to the command after the scenario's delay and before the faults,
/// the limits and the lags.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopPerturbation {
    /// Extra delay of the rotors and the arm, control periods.
    pub extra_delay_periods: [usize; 2],
    /// Gain on the rotor forces and the arm torques.
    pub gain: [f64; 2],
}

impl Default for LoopPerturbation {
    fn default() -> Self {
        Self {
            extra_delay_periods: [0; 2],
            gain: [1.0; 2],
        }
    }
}

impl LoopPerturbation {
    /// Extra delay of `group`, control periods.
    pub fn extra_delay(&self, group: ActuatorGroup) -> usize {
        self.extra_delay_periods[group.index()]
    }

    /// Gain of `group`.
    pub fn gain(&self, group: ActuatorGroup) -> f64 {
        self.gain[group.index()]
    }

    pub(crate) fn set_extra_delay(&mut self, group: ActuatorGroup, periods: usize) {
        self.extra_delay_periods[group.index()] = periods;
    }

    pub(crate) fn set_gain(&mut self, group: ActuatorGroup, gain: f64) {
        self.gain[group.index()] = gain;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lag_step_is_exact_and_its_mean_integrates_it() {
        let (tau, h) = (0.0125, 0.0005);
        let (end, mean) = lag_step(0.0, 1.0, tau, h);
        assert!((end - (1.0 - (-h / tau).exp())).abs() < 1e-15);
        // mean = (1/h) int_0^h (1 - e^(-s/tau)) ds
        let want = 1.0 - tau / h * (1.0 - (-h / tau).exp());
        assert!((mean - want).abs() < 1e-15);
        assert_eq!(lag_step(3.0, 1.0, 0.0, h), (1.0, 1.0));
        let (e, m) = lag_step(2.0, 1.0, 1e9, 1e-6);
        assert!((e - 2.0).abs() < 1e-12 && (m - 2.0).abs() < 1e-12);
    }

    /// Step responses of the rotor lag at 0.5 ms sub-steps: up to 1 - 1/e after tau_up, down
    /// to 1/e after tau_down, and the mean over each sub-step integrates the exact curve.
    #[test]
    fn rotor_step_responses_have_their_time_constants() {
        let m = ActuatorSpec::default().resolve(0.001);
        let h = 0.0005;
        let mut s = LagState {
            forces: [0.0; 6],
            tau: [0.0; 2],
        };
        let mut impulse = 0.0;
        let n_up = (m.rotor_tau_up_s / h).round() as usize;
        for _ in 0..n_up {
            impulse += h * s.step(&m, &[10.0; 6], &[0.0; 2], h).forces[0];
        }
        let e1 = 1.0 - (-1f64).exp();
        assert!((s.forces[0] / 10.0 - e1).abs() < 1e-12, "{}", s.forces[0]);
        // int_0^tau 10 (1 - e^(-t/tau)) dt = 10 tau / e
        let want = 10.0 * m.rotor_tau_up_s * (-1f64).exp();
        assert!((impulse - want).abs() < 1e-12, "{impulse} vs {want}");
        for _ in 0..10_000 {
            s.step(&m, &[10.0; 6], &[0.0; 2], h);
        }
        assert!((s.forces[0] - 10.0).abs() < 1e-9);
        let n_down = (m.rotor_tau_down_s / h).round() as usize;
        for _ in 0..n_down {
            s.step(&m, &[0.0; 6], &[0.0; 2], h);
        }
        assert!(
            (s.forces[0] / 10.0 - (-1f64).exp()).abs() < 1e-9,
            "{}",
            s.forces[0]
        );
        // the arm lag likewise
        let mut a = LagState {
            forces: [0.0; 6],
            tau: [0.0; 2],
        };
        for _ in 0..(m.arm_tau_s / h).round() as usize {
            a.step(&m, &[0.0; 6], &[1.0, -2.0], h);
        }
        assert!((a.tau[0] - e1).abs() < 1e-12 && (a.tau[1] + 2.0 * e1).abs() < 1e-12);
    }

    #[test]
    fn delay_returns_the_command_of_n_pushes_ago() {
        let mut d = CommandDelay::new(3);
        let c = |v: f64| WholeCommand {
            forces: [v; 6],
            tau: [-v; 2],
        };
        d.push(c(1.0));
        assert_eq!(d.get(3), c(1.0), "primed with the first command");
        for k in 2..10 {
            d.push(c(k as f64));
            assert_eq!(d.get(0), c(k as f64));
            assert_eq!(d.get(2).forces[0], (k as f64 - 2.0).max(1.0));
            assert_eq!(d.get(9), d.get(3), "capped at the buffer");
        }
        let before: Vec<_> = (0..=3).map(|a| d.get(a)).collect();
        d.grow(5);
        assert_eq!(d.max_periods(), 5);
        for (a, c) in before.iter().enumerate() {
            assert_eq!(d.get(a), *c, "history kept");
        }
        assert_eq!(d.get(5), before[3]);
        d.push(c(10.0));
        assert_eq!((d.get(0), d.get(1)), (c(10.0), before[0]));
    }

    #[test]
    fn bad_values_are_named() {
        for (spec, key) in [
            (
                ActuatorSpec {
                    rotor_tau_up_s: Some(-0.1),
                    ..Default::default()
                },
                "actuators.rotor_tau_up_s",
            ),
            (
                ActuatorSpec {
                    rotor_tau_down_s: Some(f64::NAN),
                    ..Default::default()
                },
                "actuators.rotor_tau_down_s",
            ),
            (
                ActuatorSpec {
                    arm_tau_s: Some(f64::INFINITY),
                    ..Default::default()
                },
                "actuators.arm_tau_s",
            ),
            (
                ActuatorSpec {
                    delay_s: Some(2.0),
                    ..Default::default()
                },
                "actuators.delay_s",
            ),
            (
                ActuatorSpec {
                    ideal: true,
                    delay_s: Some(0.001),
                    ..Default::default()
                },
                "actuators.delay_s",
            ),
            (
                ActuatorSpec {
                    delay_uncertainty_s: Some(-0.01),
                    ..Default::default()
                },
                "actuators.delay_uncertainty_s",
            ),
            (
                ActuatorSpec {
                    delay_uncertainty_s: Some(0.05),
                    ..Default::default()
                },
                "actuators.delay_uncertainty_s",
            ),
            (
                ActuatorSpec {
                    delay_uncertainty_s: Some(f64::NAN),
                    ..Default::default()
                },
                "actuators.delay_uncertainty_s",
            ),
            (
                ActuatorSpec {
                    ideal: true,
                    delay_uncertainty_s: Some(0.01),
                    ..Default::default()
                },
                "actuators.delay_uncertainty_s",
            ),
        ] {
            let e = spec.validate().unwrap_err();
            assert!(e.contains(key), "{key}: {e}");
        }
        assert!(ActuatorSpec::default().validate().is_ok());
        assert!(ActuatorSpec::ideal().validate().is_ok());
    }

    #[test]
    fn defaults_and_rounding_of_the_delay() {
        let m = ActuatorSpec::default().resolve(0.001);
        assert_eq!(m.delay_periods, 1);
        assert_eq!(m.rotor_tau_up_s, DEFAULT_ROTOR_TAU_UP_S);
        assert_eq!(m.rotor_tau_down_s, DEFAULT_ROTOR_TAU_DOWN_S);
        assert_eq!(m.arm_tau_s, DEFAULT_ARM_TAU_S);
        // no budget unless the file states one
        assert_eq!(m.delay_uncertainty_s, 0.0);
        let d = |s: f64| {
            ActuatorSpec {
                delay_s: Some(s),
                ..Default::default()
            }
            .resolve(0.001)
            .delay_periods
        };
        assert_eq!((d(0.0), d(0.0014), d(0.0016), d(0.006)), (0, 1, 2, 6));
        assert_eq!(ActuatorSpec::ideal().resolve(0.001).delay_periods, 0);
    }
}
