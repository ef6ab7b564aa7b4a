//! The controller's copy of the stated actuators (ours; the paper's plant applies its inputs
//! at once, so its observer and adaptive laws read the command as the applied input).
//!
//! ```text
//! c_k                         the command of step k: rotor forces F1..F6, arm torques tau1, tau2
//! c~_k = c_{k-n}              transport delay of n = round(T / dt) control periods
//! x_{k+1} = r + (x_k - r) a   first-order lag towards the target r = c~_k over one period,
//!                             a = exp(-dt / tau), tau = tau_up if r > x else tau_down (rotors),
//!                             tau_arm (joints)
//! u_k = r + (x_k - r) m       the mean over the period (what acts on the plant),
//!                             m = (tau / dt) (1 - a)
//! ```
//!
//! Why (docs/paper-mapping.md, "Loop design for the stated vehicle"): the observer (88)-(89)
//! estimates `alpha` from `x_dot - F - g U` and the adaptive laws (71) move with the regressor
//! that multiplies the unknown parameter (`g U`, the arm's `tau`). With `U` the command and the
//! plant applying the lagged, delayed command, `alpha_hat` holds `g (U_applied - U_cmd)`, and the
//! law subtracts it: a feedback of the lag error through the observer at bandwidth `kappa`; the
//! gain laws correlate `s` with a regressor of the wrong phase. The standard remedy is the
//! actuator in the nominal model (a disturbance observer whose nominal plant includes the
//! actuator; Ioannou and Sun, *Robust Adaptive Control*, ch. 8: the regressor is what multiplies
//! the unknown parameter): the adaptive laws' regressors, the arm's observer and the rotor
//! monitor read the *modelled applied* input `u_k`. The observers of `U1..U4` read the command
//! (rule 10 of [`crate::control::design`]: as the classical disturbance observer they
//! compensate the rotors' lag), and the lag error they leave in the surfaces is taken out
//! before the laws read them ([`crate::control::lag_surface`], rule 9). This is a model of the
//! stated vehicle (the designer's `VB_TAU_UP`, `VB_TAU_DOWN`, `VB_TAU_ARM`, `VB_DELAY`), not
//! a tuning.
//!
//! It is the same model as the simulator's actuators (`host-sim/src/actuators.rs`) without the
//! faults and limits the controller cannot know. With every time constant and the delay 0 the
//! model is the identity: the command itself, bit for bit (the ideal vehicle unchanged).
//!
//! Cost per step: eight first-order updates (a compare, two multiply-adds each) and a ring
//! buffer of [`MAX_DELAY_PERIODS`] + 1 commands. The coefficients depend on `dt` and the stated
//! bounds only and are computed when they change ([`ActuatorModel::configure`]), not per step.

use crate::params::VehicleBounds;

/// **Ours** (`CHOICE`): the longest transport delay the model holds, in control periods (the
/// ring buffer's size; 16 ms at 1 kHz). A stated delay above it is modelled as this many periods
/// (logged when configured); the loop design still uses the full stated delay.
pub const MAX_DELAY_PERIODS: usize = 16;

/// One whole command or applied input: the six rotor forces (N) and the two arm torques (N m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorInput {
    /// Rotor forces `F1..F6`, N.
    pub forces: [f32; 6],
    /// Arm torques `tau1, tau2`, N m.
    pub tau: [f32; 2],
}

/// The per-period coefficients of one first-order lag: `a = exp(-dt/tau)` (end of the period)
/// and `m = tau/dt (1 - a)` (mean over it); `tau = 0` gives `(0, 0)`: the target at once.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct LagCoef {
    a: f32,
    m: f32,
}

impl LagCoef {
    fn new(tau: f32, dt: f32) -> LagCoef {
        if tau <= 0.0 || dt <= 0.0 || !tau.is_finite() || !dt.is_finite() {
            return LagCoef::default();
        }
        let r = dt / tau;
        let a = libm::expf(-r);
        // 1 - e^-r by expm1 keeps its digits for small r
        let m = if r < 1e-6 {
            1.0 - 0.5 * r
        } else {
            -libm::expm1f(-r) / r
        };
        LagCoef { a, m }
    }

    /// `(end, mean)` of the lag from `x` towards `r` over one period.
    #[inline(always)]
    fn step(&self, x: f32, r: f32) -> (f32, f32) {
        let e = x - r;
        (r + e * self.a, r + e * self.m)
    }
}

/// The controller's model of the actuators (module doc). `Default` = the identity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorModel {
    /// True when the model is the identity (no lag, no delay): the command passes unchanged.
    identity: bool,
    up: LagCoef,
    down: LagCoef,
    arm: LagCoef,
    /// The delay in whole periods, at most [`MAX_DELAY_PERIODS`].
    delay: usize,
    /// The last commands, `buf[head]` the newest.
    buf: [ActuatorInput; MAX_DELAY_PERIODS + 1],
    head: usize,
    /// The lag states (what the actuators produce at the start of the next period).
    state: ActuatorInput,
    /// False until the first command: the buffer and the lag states start at it (as if held
    /// before the run, as the simulator's actuators do).
    primed: bool,
}

impl ActuatorModel {
    /// The model of the actuators stated in `b` at control period `dt`.
    pub fn new(b: &VehicleBounds, dt: f32) -> ActuatorModel {
        let mut m = ActuatorModel {
            identity: true,
            ..ActuatorModel::default()
        };
        m.configure(b, dt);
        m
    }

    /// Re-make the coefficients for `b` and `dt` (the history is kept).
    pub fn configure(&mut self, b: &VehicleBounds, dt: f32) {
        self.up = LagCoef::new(b.rotor_tau_up_s, dt);
        self.down = LagCoef::new(b.rotor_tau_down_s, dt);
        self.arm = LagCoef::new(b.arm_tau_s, dt);
        let periods = if dt > 0.0 && b.delay_s > 0.0 && b.delay_s.is_finite() {
            libm::roundf(b.delay_s / dt)
        } else {
            0.0
        };
        if periods > MAX_DELAY_PERIODS as f32 {
            // The count as an integer: formatting an f32 would link core's float formatting
            // (and its panic paths) into every firmware that installs a logger.
            let stated = periods as u32;
            log::warn!(
                "actuator model: stated delay of {stated} control periods modelled as {MAX_DELAY_PERIODS}"
            );
        }
        self.delay = (periods.min(MAX_DELAY_PERIODS as f32) as usize).min(MAX_DELAY_PERIODS);
        self.identity = self.delay == 0
            && self.up == LagCoef::default()
            && self.down == LagCoef::default()
            && self.arm == LagCoef::default();
    }

    /// True when the model is the identity (the ideal vehicle).
    pub fn is_identity(&self) -> bool {
        self.identity
    }

    /// The modelled delay in control periods.
    pub fn delay_periods(&self) -> usize {
        self.delay
    }

    /// What the actuators apply (on average) during the coming period if `c` is this step's
    /// command; the model does not move ([`ActuatorModel::advance`] does).
    pub fn preview(&self, c: &ActuatorInput) -> ActuatorInput {
        if self.identity {
            return *c;
        }
        self.next(c).1
    }

    /// Takes `c` as this step's command (the one that went out) and returns what the actuators
    /// apply during the coming period (as [`ActuatorModel::preview`]).
    pub fn advance(&mut self, c: &ActuatorInput) -> ActuatorInput {
        if self.identity {
            return *c;
        }
        if !c.forces.iter().chain(c.tau.iter()).all(|v| v.is_finite()) {
            // not reachable for the controller's commands (they are checked); keep the model
            // finite whatever a caller passes
            return self.preview(&self.buf[self.head % (MAX_DELAY_PERIODS + 1)]);
        }
        let (end, mean) = self.next(c);
        if !self.primed {
            self.buf = [*c; MAX_DELAY_PERIODS + 1];
            self.primed = true;
        }
        // every index `% (MAX_DELAY_PERIODS + 1)`: no bounds check, no panic path on the
        // flight computer (benches/mcu's panic check)
        self.head = (self.head + 1) % (MAX_DELAY_PERIODS + 1);
        self.buf[self.head % (MAX_DELAY_PERIODS + 1)] = *c;
        self.state = end;
        mean
    }

    /// `(end, mean)` of the period with `c` as the newest command.
    fn next(&self, c: &ActuatorInput) -> (ActuatorInput, ActuatorInput) {
        let n = MAX_DELAY_PERIODS + 1;
        // age 0 is c itself; age j >= 1 is buf[head - (j - 1)]
        let (target, state) = if !self.primed {
            (*c, *c)
        } else if self.delay == 0 {
            (*c, self.state)
        } else {
            let j = (self.delay - 1).min(MAX_DELAY_PERIODS);
            (self.buf[((self.head % n) + (n - j)) % n], self.state)
        };
        let mut end = ActuatorInput::default();
        let mut mean = ActuatorInput::default();
        for i in 0..6 {
            let (x, r) = (state.forces[i], target.forces[i]);
            let coef = if r > x { &self.up } else { &self.down };
            (end.forces[i], mean.forces[i]) = coef.step(x, r);
        }
        for i in 0..2 {
            (end.tau[i], mean.tau[i]) = self.arm.step(state.tau[i], target.tau[i]);
        }
        (end, mean)
    }

    /// Forgets the history: the next command primes the buffer and the lag states.
    pub fn reset(&mut self) {
        self.primed = false;
        self.head = 0;
        self.state = ActuatorInput::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn real() -> VehicleBounds {
        VehicleBounds {
            rotor_tau_up_s: 0.0125,
            rotor_tau_down_s: 0.025,
            arm_tau_s: 0.005,
            delay_s: 0.001,
            ..VehicleBounds::default()
        }
    }

    fn cmd(f: f32, t: f32) -> ActuatorInput {
        ActuatorInput {
            forces: [f; 6],
            tau: [t; 2],
        }
    }

    /// No lag and no delay: the command itself, bit for bit, whatever it is.
    #[test]
    fn ideal_bounds_are_the_identity() {
        let mut m = ActuatorModel::new(&VehicleBounds::default(), 1e-3);
        assert!(m.is_identity());
        for k in 0..50 {
            let c = ActuatorInput {
                forces: core::array::from_fn(|i| (k * 7 + i) as f32 * 0.37 - 3.0),
                tau: [k as f32 * -0.11, 1e-30],
            };
            assert_eq!(m.preview(&c), c);
            assert_eq!(m.advance(&c), c);
        }
        // noise bounds alone do not make an actuator model
        let noisy = VehicleBounds {
            noise: crate::params::SensorNoise {
                attitude: 0.01,
                ..Default::default()
            },
            ..VehicleBounds::default()
        };
        assert!(ActuatorModel::new(&noisy, 1e-3).is_identity());
    }

    /// The step response as the simulator's actuators have it (host-sim's `lag_step`, exact
    /// exponential, held target): one period of delay, then the mean of each period follows
    /// `r (1 - tau/dt (1 - a) a^j)` with the up constant going up and the down constant going
    /// down; computed here in f64 from the closed form, bound 1e-5 of the step.
    #[test]
    fn step_matches_the_simulators_first_order_actuator() {
        let dt = 1e-3f32;
        let b = real();
        let mut m = ActuatorModel::new(&b, dt);
        assert_eq!(m.delay_periods(), 1);
        // hold 0 first (primes the buffer and the lags at 0)
        for _ in 0..3 {
            assert_eq!(m.advance(&cmd(0.0, 0.0)), cmd(0.0, 0.0));
        }
        let mean_of = |tau: f64, j: i32| {
            let (dt, tau) = (dt as f64, tau);
            let a = (-dt / tau).exp();
            1.0 - tau / dt * (1.0 - a) * a.powi(j)
        };
        // step up to 10 N / 1 N m: the first period still applies the old command (delay)
        let first = m.advance(&cmd(10.0, 1.0));
        assert_eq!(first, cmd(0.0, 0.0));
        for j in 0..200 {
            let u = m.advance(&cmd(10.0, 1.0));
            let want_f = 10.0 * mean_of(0.0125, j);
            let want_t = mean_of(0.005, j);
            assert!(
                (u.forces[3] as f64 - want_f).abs() < 1e-4,
                "{j}: {u:?} {want_f}"
            );
            assert!(
                (u.tau[1] as f64 - want_t).abs() < 1e-5,
                "{j}: {u:?} {want_t}"
            );
        }
        // and down to 0 with the down constant (the state is 10 within 1e-4 after 200 ms);
        // the first period still applies the old command
        assert!((m.advance(&cmd(0.0, 0.0)).forces[0] - 10.0).abs() < 1e-4);
        for j in 0..100 {
            let u = m.advance(&cmd(0.0, 0.0));
            let want = 10.0 * (1.0 - mean_of(0.025, j));
            assert!(
                (u.forces[0] as f64 - want).abs() < 2e-4,
                "{j}: {u:?} {want}"
            );
        }
    }

    /// `preview` is what `advance` returns, and does not move the model; a delay of `n`
    /// periods shows a command `n` periods later.
    #[test]
    fn preview_does_not_move_and_delay_is_whole_periods() {
        let b = VehicleBounds {
            delay_s: 0.003,
            ..VehicleBounds::default()
        };
        let mut m = ActuatorModel::new(&b, 1e-3);
        assert!(!m.is_identity());
        assert_eq!(m.delay_periods(), 3);
        let mut seen = std::vec::Vec::new();
        for k in 0..10 {
            let c = cmd(k as f32, -(k as f32));
            let p = m.preview(&c);
            assert_eq!(m.preview(&c), p);
            let a = m.advance(&c);
            assert_eq!(a, p);
            seen.push(a.forces[0]);
        }
        // primed at 0: the first three periods apply 0, then k - 3
        assert_eq!(seen, [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        // a stated delay beyond the buffer is capped
        let long = VehicleBounds {
            delay_s: 1.0,
            ..VehicleBounds::default()
        };
        assert_eq!(
            ActuatorModel::new(&long, 1e-3).delay_periods(),
            MAX_DELAY_PERIODS
        );
    }

    /// Non-finite commands do not enter the model; its output stays finite.
    #[test]
    fn non_finite_command_keeps_the_model_finite() {
        let mut m = ActuatorModel::new(&real(), 1e-3);
        m.advance(&cmd(5.0, 0.5));
        let bad = cmd(f32::NAN, f32::INFINITY);
        let u = m.advance(&bad);
        assert!(
            u.forces.iter().chain(&u.tau).all(|v| v.is_finite()),
            "{u:?}"
        );
        let u = m.advance(&cmd(5.0, 0.5));
        assert!(
            u.forces.iter().chain(&u.tau).all(|v| v.is_finite()),
            "{u:?}"
        );
    }
}
