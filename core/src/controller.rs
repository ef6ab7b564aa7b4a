//! The flight controller: one `step(dt, measurement, reference) -> Command` for every variant.
//!
//! Order of one step (all channels of (23)/(27); channel order `phi, theta, psi, z, x, y`):
//! 1. Check the inputs. A NaN/inf measurement or reference, or `dt <= 0`/non-finite, returns
//!    the **safe command** ([`Controller::safe_command`]): no roll/pitch/yaw torque, the last
//!    valid thrust, arm torques that hold the arm against gravity (`G(q)` at the last valid
//!    measurement), allocated to the rotors; the status says why, and neither the adaptive
//!    laws nor the observers move (`ADAPTATION_FROZEN`).
//! 2. Nominal model (23) at the measurement ([`crate::model`]), fuzzy estimates (63)-(66)
//!    ([`crate::adaptive`]) and observer estimates (88)-(89) ([`crate::observer`]) as the
//!    variant needs.
//! 3. Altitude law first (it sets `U4`), then the x/y laws with `g_5 = g_6 = U4/m_T` give the
//!    virtual controls `U5, U6`, turned into `phi_d, theta_d` by (22) with the tilt limit and
//!    the command filter ([`crate::virtual_control`]); then roll, pitch, yaw and the arm.
//!    Every law has the shape (37)/(70)/(94) ([`crate::csmc`]).
//! 4. Rotor allocation ([`crate::allocation`]).
//! 5. Observer and adaptive-law updates with the inputs that were actually delivered: the
//!    allocated `U1..U4`, and for x/y the `U5, U6` that the *measured* attitude produces (20)-(21)
//!    with the allocated thrust.
//!
//! | variant | `F`, `g` in the law | observer | lower MF |
//! |---|---|---|---|
//! | [`Variant::Csmc`] (37) | nominal `f_m`, `g_m` | no | - |
//! | [`Variant::AdaptiveT2`] (70) | fuzzy `F_hat_m`, `g_hat_m` | no | 0.8 |
//! | [`Variant::Pt2fasmc`] (94) | fuzzy | yes, on the fuzzy model | 0.8 |
//! | [`Variant::Pt2fasmcType1`] | fuzzy | yes | 1 (type-1) |
//!
//! The step is deterministic, allocation-free, and its state has a size fixed at compile time
//! ([`Controller::STATE_BYTES`]).

use crate::adaptive::{AdaptiveModel, ArmEstimate, ChannelEstimate};
use crate::allocation::RotorAllocator;
use crate::csmc::{arm_torque, desired_acceleration, divide_gain};
use crate::math::clamp;
use crate::model::{gravity, inverse2, mul2, Mat2, NominalModel};
use crate::observer::DisturbanceObserver;
use crate::signals::{Command, Diagnostics, Measurement, Reference, Status};
use crate::sliding::{boundary_distance, wrap_angle, SlidingSurface};
use crate::virtual_control::{attitude_from_virtual, virtual_from_attitude, CommandFilter};
use core::fmt;
use core::str::FromStr;

pub use crate::params::{ConfigError, ControllerConfig, ParamError};

/// The controller variants, for the ablation the paper never ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variant {
    /// Conventional sliding-mode control (37) on the nominal model: the paper's baseline.
    Csmc,
    /// Adaptive interval type-2 fuzzy SMC without observer, (70)-(71).
    AdaptiveT2,
    /// The paper's PT2FASMC: (94) with the observer (88)-(89) and the laws (71).
    Pt2fasmc,
    /// PT2FASMC with type-1 fuzzy sets (lower MF = upper MF, `lower_scale = 1`).
    Pt2fasmcType1,
}

impl Variant {
    /// Every variant, in a fixed order.
    pub const ALL: [Variant; 4] = [
        Variant::Csmc,
        Variant::AdaptiveT2,
        Variant::Pt2fasmc,
        Variant::Pt2fasmcType1,
    ];

    /// `"csmc"`, `"adaptive-t2"`, `"pt2fasmc"` or `"pt2fasmc-type1"`.
    pub const fn name(self) -> &'static str {
        match self {
            Variant::Csmc => "csmc",
            Variant::AdaptiveT2 => "adaptive-t2",
            Variant::Pt2fasmc => "pt2fasmc",
            Variant::Pt2fasmcType1 => "pt2fasmc-type1",
        }
    }

    /// True when the law uses the fuzzy estimates.
    pub const fn uses_fuzzy(self) -> bool {
        !matches!(self, Variant::Csmc)
    }

    /// True when the law uses the disturbance observer.
    pub const fn uses_observer(self) -> bool {
        matches!(self, Variant::Pt2fasmc | Variant::Pt2fasmcType1)
    }

    /// The lower-MF scale this variant uses given the configured one.
    pub fn lower_scale(self, configured: f32) -> f32 {
        match self {
            Variant::Pt2fasmcType1 => 1.0,
            _ => configured,
        }
    }
}

impl fmt::Display for Variant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A variant name that is not one of [`Variant::ALL`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownVariant;

impl fmt::Display for UnknownVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(
            "unknown controller variant (expected csmc, adaptive-t2, pt2fasmc or pt2fasmc-type1)",
        )
    }
}

impl core::error::Error for UnknownVariant {}

impl FromStr for Variant {
    type Err = UnknownVariant;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Variant::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or(UnknownVariant)
    }
}

/// The flight controller. See the module doc.
#[derive(Debug, Clone)]
pub struct Controller {
    variant: Variant,
    cfg: ControllerConfig,
    alloc: RotorAllocator,
    fuzzy: AdaptiveModel,
    obs: DisturbanceObserver<6>,
    obs_arm: DisturbanceObserver<2>,
    filters: [CommandFilter; 2],
    tau_prev: [f32; 2],
    last_thrust: f32,
    last_good: Measurement,
    prev_status: Status,
}

fn neutral_channel() -> ChannelEstimate {
    ChannelEstimate {
        f_corr: 0.0,
        rho: 1.0,
        w_f: [0.0; 9],
        w_g: [0.0; 9],
        ok: true,
    }
}

impl Controller {
    /// Bytes of controller state (everything the step keeps between calls).
    pub const STATE_BYTES: usize = core::mem::size_of::<Controller>();

    /// A controller of `variant` built from `cfg` (validated first).
    pub fn new(variant: Variant, cfg: &ControllerConfig) -> Result<Controller, ConfigError> {
        cfg.validate()?;
        let fuzzy = AdaptiveModel::new(variant.lower_scale(cfg.gains.lower_scale), cfg.reducer)
            .map_err(|_| ConfigError::Fuzzy("rule base could not be built"))?;
        let p = &cfg.physical;
        Ok(Controller {
            variant,
            cfg: *cfg,
            alloc: RotorAllocator::new(p),
            fuzzy,
            obs: DisturbanceObserver::new(),
            obs_arm: DisturbanceObserver::new(),
            filters: [CommandFilter::default(); 2],
            tau_prev: [0.0; 2],
            last_thrust: p.total_mass() * p.g,
            last_good: Measurement::default(),
            prev_status: Status::OK,
        })
    }

    /// The variant.
    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// The configuration in use.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The fuzzy systems (for tests and telemetry).
    pub fn adaptive_model(&self) -> &AdaptiveModel {
        &self.fuzzy
    }

    /// The rotor allocator (with the current effectiveness).
    pub fn allocator(&self) -> &RotorAllocator {
        &self.alloc
    }

    /// Back to the initial state: observers, filters and fuzzy parameters reset; the rotor
    /// effectiveness is kept.
    pub fn reset(&mut self) {
        if let Ok(f) = AdaptiveModel::new(
            self.variant.lower_scale(self.cfg.gains.lower_scale),
            self.cfg.reducer,
        ) {
            self.fuzzy = f;
        }
        self.obs.reset();
        self.obs_arm.reset();
        for f in self.filters.iter_mut() {
            f.reset();
        }
        let p = &self.cfg.physical;
        self.tau_prev = [0.0; 2];
        self.last_thrust = p.total_mass() * p.g;
        self.last_good = Measurement::default();
        self.prev_status = Status::OK;
    }

    /// Sets one parameter by name (see [`crate::params::PARAMS`]). A physical parameter
    /// rebuilds the allocator (effectiveness kept); `FIS_LOWER` rebuilds the fuzzy systems
    /// (what they learnt is lost, logged).
    pub fn set_param(&mut self, name: &str, value: f32) -> Result<(), ParamError> {
        self.cfg.set_param(name, value)?;
        if name.starts_with("PHY_") {
            let e = self.alloc.effectiveness();
            self.alloc = RotorAllocator::new(&self.cfg.physical);
            self.alloc.set_effectiveness(e);
        }
        if name == "FIS_LOWER" {
            if let Ok(f) = AdaptiveModel::new(
                self.variant.lower_scale(self.cfg.gains.lower_scale),
                self.cfg.reducer,
            ) {
                self.fuzzy = f;
                log::info!("FIS_LOWER changed: fuzzy systems rebuilt, learnt parameters reset");
            }
        }
        Ok(())
    }

    /// Marks rotor effectiveness (`0` = failed): allocation uses the other rotors.
    pub fn set_rotor_effectiveness(&mut self, e: [f32; 6]) {
        self.alloc.set_effectiveness(e);
        let e = self.alloc.effectiveness();
        for (i, &v) in e.iter().enumerate() {
            if v == 0.0 {
                log::warn!("rotor {} marked failed: allocating over the others", i + 1);
            }
        }
    }

    /// The safe command for `status` (see the module doc).
    pub fn safe_command(&self, status: Status) -> Command {
        let p = &self.cfg.physical;
        let g = gravity(p, self.last_good.joint);
        let tau = if g.iter().all(|v| v.is_finite()) {
            g
        } else {
            [0.0; 2]
        };
        let thrust = if self.last_thrust.is_finite() {
            clamp(self.last_thrust, 0.0, 6.0 * p.f_max)
        } else {
            p.total_mass() * p.g
        };
        let a = self.alloc.allocate(&[0.0, 0.0, 0.0, thrust]);
        let mut status = status;
        if a.saturated {
            status.insert(Status::ALLOCATION_SATURATED);
        }
        if self.alloc.has_failed_rotor() {
            status.insert(Status::ROTOR_FAILED);
        }
        Command {
            u: a.achieved,
            u_virtual: [0.0; 2],
            tau,
            rotor_forces: a.forces,
            attitude_ref: [0.0; 2],
            status,
            diag: Diagnostics {
                unallocated: a.unallocated,
                ..Diagnostics::default()
            },
        }
    }

    /// One control step of `dt` seconds. Never panics; the command is always finite.
    pub fn step(&mut self, dt: f32, m: &Measurement, r: &Reference) -> Command {
        let mut status = Status::OK;
        if !(dt.is_finite() && dt > 0.0) {
            status.insert(Status::INVALID_DT);
        }
        if !m.is_finite() {
            status.insert(Status::INVALID_MEASUREMENT);
        }
        if !r.is_finite() {
            status.insert(Status::INVALID_REFERENCE);
        }
        if self.alloc.has_failed_rotor() {
            status.insert(Status::ROTOR_FAILED);
        }
        let cmd = if status.is_safe_command() {
            status.insert(Status::ADAPTATION_FROZEN);
            self.safe_command(status)
        } else {
            let backup = (self.fuzzy, self.obs, self.obs_arm, self.filters);
            let cmd = self.regular_step(dt, m, r, status);
            if cmd.is_finite() && self.fuzzy.is_finite() {
                self.last_good = *m;
                self.tau_prev = cmd.tau;
                self.last_thrust = cmd.u[3];
                cmd
            } else {
                // should not happen: undo this step's state changes, output the safe command
                (self.fuzzy, self.obs, self.obs_arm, self.filters) = backup;
                self.safe_command(status | Status::NUMERIC_FAULT | Status::ADAPTATION_FROZEN)
            }
        };
        self.log_transitions(cmd.status);
        cmd
    }

    fn log_transitions(&mut self, now: Status) {
        let new = Status(now.0 & !self.prev_status.0);
        let gone = Status(self.prev_status.0 & !now.0);
        if new.contains(Status::NUMERIC_FAULT) {
            log::error!("controller: non-finite value computed, safe command output");
        }
        for (flag, what) in [
            (Status::INVALID_MEASUREMENT, "non-finite measurement"),
            (Status::INVALID_REFERENCE, "non-finite reference"),
            (Status::INVALID_DT, "invalid dt"),
            (Status::GAIN_GUARDED, "gain estimate guarded"),
            (Status::FUZZY_DEGENERATE, "fuzzy system degenerate"),
        ] {
            if new.contains(flag) {
                log::warn!("controller: {what} ({now})");
            }
            if gone.contains(flag) {
                log::info!("controller: {what} cleared");
            }
        }
        if new.contains(Status::ALLOCATION_SATURATED) {
            log::info!("controller: rotor allocation saturated");
        }
        if new.contains(Status::TILT_LIMITED) {
            log::debug!("controller: tilt limited");
        }
        self.prev_status = now;
    }

    #[allow(clippy::needless_range_loop)]
    fn regular_step(
        &mut self,
        dt: f32,
        m: &Measurement,
        r: &Reference,
        mut status: Status,
    ) -> Command {
        let p = self.cfg.physical;
        let g = self.cfg.gains;
        let fuzzy = self.variant.uses_fuzzy();
        let observer = self.variant.uses_observer();
        let sw = g.switching;
        let mt = p.total_mass();
        let mut nom = NominalModel::at(&p, m, self.tau_prev);
        let [phi, theta, psi] = m.attitude;
        let [dphi, dtheta, dpsi] = m.attitude_rate;
        let [x, y, z] = m.position;
        let [vx, vy, vz] = m.velocity;
        let pos = [phi, theta, psi, z, x, y];
        let vel = [dphi, dtheta, dpsi, vz, vx, vy];

        // fuzzy and observer estimates
        let mut est = [neutral_channel(); 6];
        if fuzzy {
            for i in 0..6 {
                est[i] = self.fuzzy.channel(i, pos[i], vel[i]);
                if !est[i].ok {
                    status.insert(Status::FUZZY_DEGENERATE);
                }
            }
        }
        let (alpha, alpha_arm) = if observer {
            (
                self.obs.estimate(dt, &g.kappa, &vel),
                self.obs_arm.estimate(dt, &g.kappa_arm, &m.joint_rate),
            )
        } else {
            ([0.0; 6], [0.0; 2])
        };
        let surf = |i: usize| SlidingSurface {
            lambda: g.lambda[i],
        };
        let mut s = [Default::default(); 6];
        let mut u = [0.0f32; 6];
        let mut g_hat = [0.0f32; 6];
        let mut f_hat = [0.0f32; 6];

        // altitude (m = 4) -> U4
        s[3] = surf(3).eval(z, vz, r.position[2], r.velocity[2]);
        f_hat[3] = nom.f[3] + est[3].f_corr;
        g_hat[3] = nom.g[3] * est[3].rho;
        let v4 = desired_acceleration(
            r.acceleration[2],
            g.lambda[3],
            &s[3],
            f_hat[3],
            alpha[3],
            g.k[3],
            sw,
            g.boundary[3],
        );
        let (u4, guarded) = divide_gain(v4, g_hat[3], 0.3 * g.rho_min / mt);
        if guarded {
            status.insert(Status::GAIN_GUARDED);
        }
        u[3] = clamp(u4, 0.0, 6.0 * p.f_max);

        // x, y (m = 5, 6) -> U5, U6 with g = U4/m_T (thrust floored at 10 % of hover)
        nom.set_thrust(&p, u[3].max(0.1 * mt * p.g));
        for (i, axis) in [(4usize, 0usize), (5, 1)] {
            s[i] = surf(i).eval(pos[i], vel[i], r.position[axis], r.velocity[axis]);
            f_hat[i] = nom.f[i] + est[i].f_corr;
            g_hat[i] = nom.g[i] * est[i].rho;
            let v = desired_acceleration(
                r.acceleration[axis],
                g.lambda[i],
                &s[i],
                f_hat[i],
                alpha[i],
                g.k[i],
                sw,
                g.boundary[i],
            );
            u[i] = divide_gain(v, g_hat[i], 1e-3).0;
        }
        let tilt = attitude_from_virtual(u[4], u[5], psi, g.tilt_max);
        if tilt.limited {
            status.insert(Status::TILT_LIMITED);
        }
        u[4] = tilt.u_virtual[0];
        u[5] = tilt.u_virtual[1];
        let (phi_d, dphi_d, ddphi_d) =
            self.filters[0].step(dt, tilt.attitude[0], g.filter_omega, g.filter_zeta);
        let (theta_d, dtheta_d, ddtheta_d) =
            self.filters[1].step(dt, tilt.attitude[1], g.filter_omega, g.filter_zeta);

        // attitude (m = 1, 2, 3) -> U1, U2, U3
        s[0] = surf(0).eval(phi, dphi, phi_d, dphi_d);
        s[1] = surf(1).eval(theta, dtheta, theta_d, dtheta_d);
        s[2] = surf(2).eval_error(wrap_angle(r.yaw - psi), r.yaw_rate - dpsi);
        let acc_ref = [ddphi_d, ddtheta_d, r.yaw_acceleration];
        for i in 0..3 {
            f_hat[i] = nom.f[i] + est[i].f_corr;
            g_hat[i] = nom.g[i] * est[i].rho;
            let v = desired_acceleration(
                acc_ref[i],
                g.lambda[i],
                &s[i],
                f_hat[i],
                alpha[i],
                g.k[i],
                sw,
                g.boundary[i],
            );
            let floor = 0.5 * g.rho_min * libm::fabsf(nom.g[i]);
            let (ui, guarded) = divide_gain(v, g_hat[i], floor);
            if guarded {
                status.insert(Status::GAIN_GUARDED);
            }
            u[i] = ui;
        }

        // arm (channel 7)
        let arm_est: Option<ArmEstimate> = if fuzzy {
            let e = self.fuzzy.arm(m.joint, m.joint_rate);
            if !e.ok {
                status.insert(Status::FUZZY_DEGENERATE);
            }
            Some(e)
        } else {
            None
        };
        let (f7_corr, b_hat): ([f32; 2], Mat2) = match &arm_est {
            Some(e) => (
                e.f_corr,
                [
                    [nom.b[0][0] + e.b_corr[0], nom.b[0][1] + e.b_corr[1]],
                    [nom.b[1][0] + e.b_corr[2], nom.b[1][1] + e.b_corr[3]],
                ],
            ),
            None => ([0.0; 2], nom.b),
        };
        let mut s7 = [Default::default(); 2];
        let mut v7 = [0.0f32; 2];
        let mut f7_hat = [0.0f32; 2];
        for i in 0..2 {
            s7[i] = SlidingSurface {
                lambda: g.lambda_arm[i],
            }
            .eval(m.joint[i], m.joint_rate[i], r.joint[i], r.joint_rate[i]);
            f7_hat[i] = nom.f7[i] + f7_corr[i];
            v7[i] = desired_acceleration(
                r.joint_acceleration[i],
                g.lambda_arm[i],
                &s7[i],
                f7_hat[i],
                alpha_arm[i],
                g.k_arm[i],
                sw,
                g.boundary_arm[i],
            );
        }
        let tau = if fuzzy {
            // tau = B_hat^-1 v, guarded (paper-notes item 10)
            match inverse2(&b_hat, g.det_min) {
                Some(inv) => mul2(&inv, v7),
                None => {
                    status.insert(Status::GAIN_GUARDED);
                    arm_torque(&nom.mass, v7)
                }
            }
        } else {
            arm_torque(&nom.mass, v7)
        };

        // allocation
        let a = self.alloc.allocate(&[u[0], u[1], u[2], u[3]]);
        if a.saturated {
            status.insert(Status::ALLOCATION_SATURATED);
        }

        // what was applied: allocated U1..U4; U5, U6 from the measured attitude
        let applied_v = virtual_from_attitude(phi, theta, psi);
        let applied = [
            a.achieved[0],
            a.achieved[1],
            a.achieved[2],
            a.achieved[3],
            applied_v[0],
            applied_v[1],
        ];
        let mut g_applied = nom.g;
        g_applied[4] = a.achieved[3] / mt;
        g_applied[5] = a.achieved[3] / mt;
        if observer {
            let model: [f32; 6] =
                core::array::from_fn(|i| f_hat[i] + g_applied[i] * est[i].rho * applied[i]);
            self.obs.update(dt, &g.kappa, &vel, &model);
            let bt = mul2(&b_hat, tau);
            self.obs_arm.update(
                dt,
                &g.kappa_arm,
                &m.joint_rate,
                &[f7_hat[0] + bt[0], f7_hat[1] + bt[1]],
            );
        }
        if fuzzy {
            for i in 0..6 {
                let bl = g.dead_zone * g.boundary[i];
                self.fuzzy.adapt_channel(
                    i,
                    &g,
                    dt,
                    &est[i],
                    boundary_distance(s[i].s, bl),
                    g_applied[i] * applied[i],
                );
            }
            if let Some(e) = &arm_est {
                let sd = [
                    boundary_distance(s7[0].s, g.dead_zone * g.boundary_arm[0]),
                    boundary_distance(s7[1].s, g.dead_zone * g.boundary_arm[1]),
                ];
                self.fuzzy.adapt_arm(&g, dt, e, sd, tau);
            }
        }

        Command {
            u: a.achieved,
            u_virtual: [u[4], u[5]],
            tau,
            rotor_forces: a.forces,
            attitude_ref: [phi_d, theta_d],
            status,
            diag: Diagnostics {
                sliding: [
                    s[0].s, s[1].s, s[2].s, s[3].s, s[4].s, s[5].s, s7[0].s, s7[1].s,
                ],
                disturbance_estimate: [
                    alpha[0],
                    alpha[1],
                    alpha[2],
                    alpha[3],
                    alpha[4],
                    alpha[5],
                    alpha_arm[0],
                    alpha_arm[1],
                ],
                g_hat,
                unallocated: a.unallocated,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_measurement() -> Measurement {
        Measurement {
            position: [0.0, 0.0, 1.0],
            ..Measurement::default()
        }
    }

    fn hover_reference() -> Reference {
        Reference {
            position: [0.0, 0.0, 1.0],
            ..Reference::default()
        }
    }

    #[test]
    fn state_size_is_known_at_compile_time() {
        std::println!("Controller state: {} bytes", Controller::STATE_BYTES);
        const { assert!(Controller::STATE_BYTES < 16 * 1024) };
    }

    #[test]
    fn names_round_trip() {
        for v in Variant::ALL {
            assert_eq!(v.name().parse::<Variant>(), Ok(v));
        }
        assert!("pid".parse::<Variant>().is_err());
    }

    #[test]
    fn all_variants_hover_with_equal_commands_at_start() {
        let cfg = ControllerConfig::default();
        let mut first = None;
        for v in Variant::ALL {
            let mut c = Controller::new(v, &cfg).unwrap();
            let cmd = c.step(0.01, &hover_measurement(), &hover_reference());
            assert!(
                cmd.status.is_ok() || cmd.status == Status::OK,
                "{v}: {}",
                cmd.status
            );
            let mt = cfg.physical.total_mass();
            assert!(
                (cmd.u[3] - mt * cfg.physical.g).abs() < 1e-3,
                "{v}: {:?}",
                cmd.u
            );
            match first {
                None => first = Some(cmd),
                Some(f) => {
                    assert_eq!(f.u, cmd.u, "{v}");
                    assert_eq!(f.rotor_forces, cmd.rotor_forces, "{v}");
                }
            }
        }
    }

    #[test]
    fn bad_input_gives_the_safe_command_and_freezes_adaptation() {
        let cfg = ControllerConfig::default();
        for v in Variant::ALL {
            let mut c = Controller::new(v, &cfg).unwrap();
            let mut mm = hover_measurement();
            mm.position[2] = 0.5; // an error, so the laws would adapt
            c.step(0.01, &mm, &hover_reference());
            let before = *c.adaptive_model();
            let mut bad = mm;
            bad.attitude_rate[1] = f32::NAN;
            let cases = [
                (0.01, bad, hover_reference(), Status::INVALID_MEASUREMENT),
                (0.0, mm, hover_reference(), Status::INVALID_DT),
                (f32::NAN, mm, hover_reference(), Status::INVALID_DT),
                (-1.0, mm, hover_reference(), Status::INVALID_DT),
                (
                    0.01,
                    mm,
                    Reference {
                        yaw: f32::INFINITY,
                        ..hover_reference()
                    },
                    Status::INVALID_REFERENCE,
                ),
            ];
            for (dt, meas, rf, flag) in cases {
                let cmd = c.step(dt, &meas, &rf);
                assert!(cmd.is_finite());
                assert!(cmd.status.contains(flag), "{v}: {}", cmd.status);
                assert!(cmd.status.contains(Status::ADAPTATION_FROZEN));
                assert!(cmd.u[..3].iter().all(|v| v.abs() < 1e-5), "{:?}", cmd.u);
                assert!(cmd.u[3] > 0.0);
                assert_eq!(
                    c.adaptive_model(),
                    &before,
                    "{v}: adaptation moved on bad input"
                );
            }
            // and it recovers
            let cmd = c.step(0.01, &mm, &hover_reference());
            assert!(!cmd.status.is_safe_command());
        }
    }

    #[test]
    fn failed_rotor_is_flagged_and_gets_no_force() {
        let mut c = Controller::new(Variant::Pt2fasmc, &ControllerConfig::default()).unwrap();
        c.set_rotor_effectiveness([1.0, 1.0, 0.0, 1.0, 1.0, 1.0]);
        let cmd = c.step(0.01, &hover_measurement(), &hover_reference());
        assert!(cmd.status.contains(Status::ROTOR_FAILED));
        assert_eq!(cmd.rotor_forces[2], 0.0);
        assert!((cmd.u[3] - 35.51).abs() < 0.05, "{:?}", cmd.u);
    }

    #[test]
    fn set_param_goes_through_the_table() {
        let mut c = Controller::new(Variant::Csmc, &ControllerConfig::default()).unwrap();
        c.set_param("SMC_K_Z", 2.0).unwrap();
        assert_eq!(c.config().gains.k[3], 2.0);
        assert!(c.set_param("SMC_K_Z", -2.0).is_err());
        c.set_param("PHY_FMAX", 20.0).unwrap();
        assert_eq!(c.allocator().f_max(), 20.0);
    }
}
