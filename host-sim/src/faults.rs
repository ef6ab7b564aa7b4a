//! Actuator faults of Table 1 in the short form (2)-(3), `U_if = k_i U_i + beta_i`,
//! `tau_jf = Delta_j tau_j + vartheta_j`, on the six control channels `U1..U4, tau1, tau2`, and
//! the rotor-level faults (a rotor scaled, biased, stuck or off) applied to the six rotor forces
//! before the forward map (6), and the external disturbances (103).
//!
//! Time laws we chose where Table 1 only gives conditions (all in `docs/paper-mapping.md`):
//! - bias (lock in place): `beta(t) = b` for `t >= t_f`;
//! - drift: `beta(t) = xi (t - t_f)` (starts at zero at `t_f`, grows at `xi` per second);
//! - loss of accuracy: `beta(t) = beta_0 exp(-(t - t_f) / T)` (bounded by `beta_0`, tends to 0);
//! - loss of effectiveness: `k(t)` goes linearly from 1 to `k` over `ramp_s` (0 = a step) and
//!   stays at `k` (`0 < k <= 1`).

use serde::{Deserialize, Serialize};

/// A control channel of (2)-(3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Channel {
    /// Roll torque `U1`.
    U1,
    /// Pitch torque `U2`.
    U2,
    /// Yaw torque `U3`.
    U3,
    /// Total thrust `U4`.
    U4,
    /// Joint 1 torque.
    #[serde(rename = "tau1")]
    Tau1,
    /// Joint 2 torque.
    #[serde(rename = "tau2")]
    Tau2,
}

impl Channel {
    /// Index in `[U1, U2, U3, U4, tau1, tau2]`.
    pub fn index(self) -> usize {
        match self {
            Channel::U1 => 0,
            Channel::U2 => 1,
            Channel::U3 => 2,
            Channel::U4 => 3,
            Channel::Tau1 => 4,
            Channel::Tau2 => 5,
        }
    }

    /// The name used in files.
    pub fn name(self) -> &'static str {
        ["U1", "U2", "U3", "U4", "tau1", "tau2"][self.index()]
    }
}

/// The kind of an actuator fault (Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// Bias (lock in place): `+ b`, `magnitude = b` (N or N m).
    Bias,
    /// Drift: `+ xi (t - t_f)`, `magnitude = xi` (per second).
    Drift,
    /// Loss of accuracy: `+ beta_0 exp(-(t - t_f)/decay_s)`, `magnitude = beta_0`.
    LossOfAccuracy,
    /// Loss of effectiveness: `k(t) U`, `magnitude = k` in (0, 1].
    LossOfEffectiveness,
}

impl FaultKind {
    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Bias => "bias",
            FaultKind::Drift => "drift",
            FaultKind::LossOfAccuracy => "loss_of_accuracy",
            FaultKind::LossOfEffectiveness => "loss_of_effectiveness",
        }
    }
}

/// One actuator fault on one channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorFault {
    /// The channel it acts on.
    pub channel: Channel,
    /// Its kind.
    pub kind: FaultKind,
    /// Fault time `t_f`, s.
    pub start_s: f64,
    /// Its size (see [`FaultKind`]).
    pub magnitude: f64,
    /// Loss of effectiveness: time to go from 1 to `magnitude`, s (0 = step).
    #[serde(default)]
    pub ramp_s: f64,
    /// Loss of accuracy: decay time constant, s.
    #[serde(default = "default_decay")]
    pub decay_s: f64,
}

fn default_decay() -> f64 {
    5.0
}

impl ActuatorFault {
    /// `(k, beta)` of this fault at time `t` (`(1, 0)` before `t_f`).
    pub fn gain_and_bias(&self, t: f64) -> (f64, f64) {
        if t < self.start_s {
            return (1.0, 0.0);
        }
        let dt = t - self.start_s;
        match self.kind {
            FaultKind::Bias => (1.0, self.magnitude),
            FaultKind::Drift => (1.0, self.magnitude * dt),
            FaultKind::LossOfAccuracy => (1.0, self.magnitude * (-dt / self.decay_s).exp()),
            FaultKind::LossOfEffectiveness => {
                let frac = if self.ramp_s > 0.0 {
                    (dt / self.ramp_s).min(1.0)
                } else {
                    1.0
                };
                (1.0 + frac * (self.magnitude - 1.0), 0.0)
            }
        }
    }

    /// Check the fault is possible; the error names the offending key.
    pub fn validate(&self, key: &str) -> Result<(), String> {
        let fin = |n: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(format!("{key}.{n}: must be finite (got {v})"))
            }
        };
        fin("start_s", self.start_s)?;
        fin("magnitude", self.magnitude)?;
        fin("ramp_s", self.ramp_s)?;
        fin("decay_s", self.decay_s)?;
        if self.start_s < 0.0 {
            return Err(format!(
                "{key}.start_s: must be >= 0 (got {})",
                self.start_s
            ));
        }
        if self.ramp_s < 0.0 {
            return Err(format!("{key}.ramp_s: must be >= 0 (got {})", self.ramp_s));
        }
        if self.decay_s <= 0.0 {
            return Err(format!("{key}.decay_s: must be > 0 (got {})", self.decay_s));
        }
        if self.kind == FaultKind::LossOfEffectiveness
            && !(self.magnitude > 0.0 && self.magnitude <= 1.0)
        {
            return Err(format!(
                "{key}.magnitude: loss of effectiveness k must lie in (0, 1] (got {})",
                self.magnitude
            ));
        }
        Ok(())
    }
}

/// A fault of one rotor, applied to its force before the forward map (6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "value", rename_all = "snake_case")]
pub enum RotorFault {
    /// The rotor produces nothing.
    Off,
    /// The rotor keeps the force it had when the fault started.
    Stuck,
    /// The rotor produces `k` times the commanded force.
    Scale(f64),
    /// The rotor produces the commanded force plus a bias, N.
    Bias(f64),
}

impl RotorFault {
    /// The force the rotor produces for the commanded `f`; `stuck_at` is the force at fault time.
    pub fn apply(&self, f: f64, stuck_at: f64) -> f64 {
        match *self {
            RotorFault::Off => 0.0,
            RotorFault::Stuck => stuck_at,
            RotorFault::Scale(k) => k * f,
            RotorFault::Bias(b) => f + b,
        }
    }

    /// Check the fault is possible.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            RotorFault::Scale(k) if !(k.is_finite() && k >= 0.0) => {
                Err(format!("scale factor must be finite and >= 0 (got {k})"))
            }
            RotorFault::Bias(b) if !b.is_finite() => Err(format!("bias must be finite (got {b})")),
            _ => Ok(()),
        }
    }

    /// A short description for the events file.
    pub fn describe(&self) -> String {
        match *self {
            RotorFault::Off => "off".into(),
            RotorFault::Stuck => "stuck".into(),
            RotorFault::Scale(k) => format!("scale {k}"),
            RotorFault::Bias(b) => format!("bias {b} N"),
        }
    }
}

/// The external disturbances (103) at time `t` (absolute time), scaled by `scale`:
/// `[alpha_1..alpha_6, alpha_71, alpha_72]`.
// The paper prints 1.5708, not pi/2; we keep its number.
#[allow(clippy::approx_constant)]
pub fn disturbance_103(t: f64, scale: f64) -> [f64; 8] {
    use std::f64::consts::PI;
    let a7 = 5.0 * (0.4 * t).cos() + 1.0;
    [
        0.5 * (0.4 * t).cos() + 1.0,
        0.5 * (0.5 * t).cos() + 1.0,
        0.5 * (0.7 * t).cos() + 1.0,
        0.5 * (0.7 * t).cos() + 0.7 * (0.3 * t).cos(),
        -0.08 * (0.1013 * t - 3.043).cos()
            + 0.1 * (0.448 * t - 13.464).sin()
            + 0.05 * (1.5708 * t - 15.0 * PI).sin(),
        0.05 * (0.4 * t).cos() + 0.05 * (0.7 * t).cos(),
        a7,
        a7,
    ]
    .map(|v| v * scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(kind: FaultKind, magnitude: f64) -> ActuatorFault {
        ActuatorFault {
            channel: Channel::U4,
            kind,
            start_s: 10.0,
            magnitude,
            ramp_s: 0.0,
            decay_s: 2.0,
        }
    }

    #[test]
    fn faults_follow_table_1() {
        let b = fault(FaultKind::Bias, 0.5);
        assert_eq!(b.gain_and_bias(9.99), (1.0, 0.0));
        assert_eq!(b.gain_and_bias(30.0), (1.0, 0.5));
        let d = fault(FaultKind::Drift, 0.01);
        assert!((d.gain_and_bias(20.0).1 - 0.1).abs() < 1e-12);
        let a = fault(FaultKind::LossOfAccuracy, 0.3);
        assert!((a.gain_and_bias(10.0).1 - 0.3).abs() < 1e-12);
        assert!(a.gain_and_bias(40.0).1 < 1e-6);
        let mut e = fault(FaultKind::LossOfEffectiveness, 0.6);
        assert_eq!(e.gain_and_bias(10.0), (0.6, 0.0));
        e.ramp_s = 4.0;
        assert!((e.gain_and_bias(12.0).0 - 0.8).abs() < 1e-12);
        assert!((e.gain_and_bias(20.0).0 - 0.6).abs() < 1e-12);
    }

    #[test]
    fn impossible_faults_are_rejected() {
        let e = fault(FaultKind::LossOfEffectiveness, 1.5);
        assert!(e
            .validate("faults[0]")
            .unwrap_err()
            .contains("faults[0].magnitude"));
        let mut n = fault(FaultKind::Bias, f64::NAN);
        assert!(n.validate("f").is_err());
        n.magnitude = 1.0;
        n.start_s = -1.0;
        assert!(n.validate("f").unwrap_err().contains("start_s"));
        assert!(RotorFault::Scale(-0.1).validate().is_err());
    }

    #[test]
    fn disturbance_matches_103_at_zero() {
        let d = disturbance_103(0.0, 1.0);
        assert!((d[0] - 1.5).abs() < 1e-12);
        assert!((d[3] - 1.2).abs() < 1e-12);
        assert!((d[6] - 6.0).abs() < 1e-12 && d[6] == d[7]);
    }
}
