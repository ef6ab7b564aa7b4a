//! The flight controller: one `step(dt, measurement, reference) -> Command` for every variant.
//!
//! Order of one step (all channels of (23)/(27); channel order `phi, theta, psi, z, x, y`):
//! 1. Check the inputs. A NaN/inf measurement or reference, or `dt <= 0`/non-finite, returns
//!    the **safe command** ([`Controller::safe_command`]): no roll/pitch/yaw torque, the last
//!    valid thrust, arm torques that hold the arm against gravity (`G(q)` at the last valid
//!    measurement), allocated to the rotors; the status says why, and neither the adaptive
//!    laws nor the observers move (`ADAPTATION_FROZEN`).
//! 2. Nominal model (23) at the measurement ([`crate::model`]), fuzzy estimates (63)-(66)
//!    ([`crate::control::adaptive`]) and observer estimates (88)-(89) ([`crate::control::observer`]) as the
//!    variant needs.
//! 3. Altitude law first (it sets `U4`), then the x/y laws with `g_5 = g_6 = U4/m_T` give the
//!    virtual controls `U5, U6`, turned into `phi_d, theta_d` by (22) with the tilt limit and
//!    the command filter ([`crate::control::virtual_control`]); then roll, pitch, yaw and the arm.
//!    Every law has the shape (37)/(70)/(94) ([`crate::control::csmc`]).
//! 4. Rotor allocation ([`crate::allocation`]).
//! 5. Observer and adaptive-law updates with the inputs that were actually delivered: the
//!    allocated `U1..U4`, and for x/y the `U5, U6` that the *measured* attitude produces (20)-(21)
//!    with the allocated thrust.
//!
//! With the multi-rate option (`FIS_DIV = D > 1`, ours, off by default, [`crate::control::multirate`])
//! steps 2 and 5 evaluate and adapt only the due group of fuzzy systems (the others hold their
//! last estimates; a due law steps by `D dt`); everything else runs at every step.
//!
//! Steps 2-5 are one function per channel law (`altitude_law`, `horizontal_law`,
//! `attitude_law`, `arm_law`) and one for the estimator updates, in `controller/laws.rs`.
//!
//! The variants and what each uses are in [`Variant`]'s table. The adaptive laws of a channel are
//! gated (ours, `docs/paper-mapping.md`): not before its `s` first entered the boundary layer,
//! not while its command is cut (allocation saturated, tilt-limited), with leakage.
//!
//! The step is deterministic, allocation-free, and its state has a size fixed at compile time
//! ([`Controller::STATE_BYTES`]).
//!
//! A loop break for stability margins (ours, for the simulator's `margins`; not on the MCU):
//! [`Controller::step_tapped`] hands the x/y laws' `U5, U6` to a [`VirtualControlTap`] before
//! (22) and the tilt limit, so a test can put a gain or a delay between the horizontal loop and
//! the attitude loop it commands. [`Controller::step`] is `step_tapped` with the no-op tap `()`
//! (its `ACTIVE = false`; the same code as without the tap).

use crate::allocation::RotorAllocator;
use crate::control::actuator_model::{ActuatorInput, ActuatorModel};
use crate::control::adaptive::{AdaptiveModel, ChannelEstimate};
use crate::control::design::{design, Design, LoopGains};
use crate::control::lag_surface::{DelayBound, LagSurface};
use crate::control::multirate::Schedule;
use crate::control::observer::DisturbanceObserver;
use crate::control::virtual_control::CommandFilter;
use crate::fault::rotor_monitor::RotorMonitor;
use crate::math::clamp;
use crate::model::gravity;
use crate::signals::{Command, Diagnostics, Measurement, Reference, Status};

mod fault_tolerance;
mod laws;

pub use fault_tolerance::{FEASIBLE_AFTER_S, INFEASIBLE_AFTER_S};

pub use crate::params::{ConfigError, ControllerConfig, ParamError};
pub use crate::variant::{UnknownVariant, Variant};

/// The flight controller. See the module doc.
#[derive(Debug, Clone)]
pub struct Controller {
    variant: Variant,
    cfg: ControllerConfig,
    /// The gains the laws use: `cfg.gains` with the boundary layers and observer gains of the
    /// loop design ([`crate::control::design`]) for `cfg.bounds`.
    gains: crate::params::Gains,
    /// The loop design for `cfg.bounds` at the control period `design.dt`.
    design: Design,
    alloc: RotorAllocator,
    fuzzy: AdaptiveModel,
    obs: DisturbanceObserver<6>,
    obs_arm: DisturbanceObserver<2>,
    filters: [CommandFilter; 2],
    tau_prev: [f32; 2],
    last_thrust: f32,
    last_good: Measurement,
    prev_status: Status,
    /// Per channel (six, then the two joints): `s` has entered its boundary layer at least once
    /// (the reaching-phase rule, [`crate::params::Gains::reach_first`]).
    reached: [bool; 8],
    ft: fault_tolerance::FaultTolerance,
    /// Which group of fuzzy systems is due (the multi-rate option; one group = all, always).
    schedule: Schedule,
    /// The controller's copy of the stated actuators ([`crate::actuator_model`]): what the
    /// observers, the adaptive laws and the rotor monitor take as the applied input. The
    /// identity on the ideal vehicle.
    act: ActuatorModel,
    /// The stated actuators' part of each surface ([`crate::control::lag_surface`]), taken out
    /// of `s` before the adaptive laws read it; 0 (and not run) on the ideal vehicle.
    lag: LagSurface,
    /// The bound on the part of each surface an unstated delay within the budget puts in
    /// (rule 11c of [`crate::control::design`]), the adaptive laws' moving dead zone.
    delay_bound: DelayBound,
}

/// The control period the first loop design assumes (1 kHz); [`Controller::step`] redoes the
/// design for the `dt` it is given. Only rule 6 of [`crate::control::design`] depends on it.
const DESIGN_DT0: f32 = 1e-3;

/// What stands between the x/y laws' virtual controls `U5, U6` and (22) in
/// [`Controller::step_tapped`]: the simulator's margins put a gain or a delay here. The estimators
/// do not see it (x/y adapt on the `U5, U6` the measured attitude gives, step 5 of the module
/// doc), as they would not see a real loop's gain error.
pub trait VirtualControlTap {
    /// False only for the no-op tap `()`.
    const ACTIVE: bool = true;
    /// The `U5, U6` that (22) and the tilt limit turn into the attitude references, given the
    /// laws' `U5, U6` of this step (called once per regular step, not for a safe command).
    fn virtual_control(&mut self, u: [f32; 2]) -> [f32; 2];
}

/// No tap: the laws' `U5, U6` unchanged.
impl VirtualControlTap for () {
    const ACTIVE: bool = false;
    #[inline(always)]
    fn virtual_control(&mut self, u: [f32; 2]) -> [f32; 2] {
        u
    }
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
        let fuzzy = Self::fuzzy_model(variant, cfg)
            .map_err(|_| ConfigError::Fuzzy("rule base could not be built"))?;
        let p = &cfg.physical;
        let (gains, design) = Self::loop_design(variant, cfg, DESIGN_DT0);
        Ok(Controller {
            variant,
            cfg: *cfg,
            gains,
            design,
            alloc: RotorAllocator::new(p),
            fuzzy,
            obs: DisturbanceObserver::new(),
            obs_arm: DisturbanceObserver::new(),
            filters: [CommandFilter::default(); 2],
            tau_prev: [0.0; 2],
            last_thrust: p.total_mass() * p.g,
            last_good: Measurement::default(),
            prev_status: Status::OK,
            reached: [false; 8],
            ft: fault_tolerance::FaultTolerance::new(RotorMonitor::new(p, &cfg.fdi)),
            schedule: Self::schedule_of(cfg),
            act: ActuatorModel::new(&cfg.bounds, DESIGN_DT0),
            lag: LagSurface::new(),
            delay_bound: DelayBound::new(),
        })
    }

    /// The loop design of `variant` for `cfg.bounds` at control period `dt`, and the gains the
    /// laws use (`cfg.gains` with the designed boundary layers and observer gains).
    fn loop_design(
        variant: Variant,
        cfg: &ControllerConfig,
        dt: f32,
    ) -> (crate::params::Gains, Design) {
        let g = &cfg.gains;
        let lg = if variant.uses_theorem1_gains() {
            LoopGains {
                k: g.csmc_k,
                k_arm: g.csmc_k_arm,
                boundary_arm: g.csmc_boundary_arm,
                observer: variant.uses_observer(),
            }
        } else {
            LoopGains {
                k: g.k,
                k_arm: g.k_arm,
                boundary_arm: g.boundary_arm,
                observer: variant.uses_observer(),
            }
        };
        let d = design(g, &cfg.bounds, &lg, cfg.physical.g, dt);
        let mut gains = *g;
        gains.boundary = d.boundary;
        gains.kappa = d.kappa;
        gains.kappa_arm = d.kappa_arm;
        if variant.uses_theorem1_gains() {
            gains.csmc_boundary_arm = d.boundary_arm;
        } else {
            gains.boundary_arm = d.boundary_arm;
        }
        (gains, d)
    }

    /// The loop design in use ([`crate::control::design`]): for the ideal vehicle (the default
    /// `cfg.bounds`) today's gains.
    pub fn design(&self) -> &Design {
        &self.design
    }

    /// The multi-rate schedule of `cfg` (`FIS_DIV` groups; validated to a whole number).
    fn schedule_of(cfg: &ControllerConfig) -> Schedule {
        Schedule::new(libm::roundf(cfg.gains.fis_div) as usize)
    }

    /// The fuzzy systems of `variant` under `cfg` (their sets depend on the variant).
    fn fuzzy_model(
        variant: Variant,
        cfg: &ControllerConfig,
    ) -> Result<AdaptiveModel, crate::fuzzy::FuzzyError> {
        AdaptiveModel::with_fou(
            variant.lower_scale(cfg.gains.lower_scale),
            variant.lower_std_ratio(cfg.gains.lower_std_ratio),
            cfg.reducer,
        )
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

    /// The multi-rate schedule of the fuzzy systems (one group unless `FIS_DIV > 1`).
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// The rotor allocator (with the current effectiveness).
    pub fn allocator(&self) -> &RotorAllocator {
        &self.alloc
    }

    /// Back to the initial state: observers, filters and fuzzy parameters reset; the rotor
    /// effectiveness is kept.
    pub fn reset(&mut self) {
        if let Ok(f) = Self::fuzzy_model(self.variant, &self.cfg) {
            self.fuzzy = f;
        }
        self.reached = [false; 8];
        self.schedule.restart();
        self.restart_observers_and_filters();
        let p = &self.cfg.physical;
        self.last_thrust = p.total_mass() * p.g;
        self.last_good = Measurement::default();
        self.prev_status = Status::OK;
        self.ft.reset();
        self.act.reset();
    }

    /// Sets one parameter by name (see [`crate::params::PARAMS`]). A physical parameter
    /// rebuilds the allocator (effectiveness kept) and the rotor monitor, an `FDI_*` one the
    /// monitor (its residuals restart); `FIS_LOWER` or `FIS_LOWER_STD` rebuilds the fuzzy systems
    /// (what they learnt is lost, logged); `FIS_DIV` regroups them (group 0 due next, every
    /// system keeps what it learnt and its last estimate).
    pub fn set_param(&mut self, name: &str, value: f32) -> Result<(), ParamError> {
        self.cfg.set_param(name, value)?;
        let (gains, design) = Self::loop_design(self.variant, &self.cfg, self.design.dt);
        self.gains = gains;
        self.design = design;
        self.act.configure(&self.cfg.bounds, self.design.dt);
        if name.starts_with("PHY_") {
            let e = self.alloc.effectiveness();
            self.alloc = RotorAllocator::new(&self.cfg.physical);
            self.alloc.set_effectiveness(e);
        }
        if name.starts_with("PHY_") || name.starts_with("FDI_") {
            self.ft
                .rebuild(RotorMonitor::new(&self.cfg.physical, &self.cfg.fdi));
        }
        if name == "FIS_DIV" {
            self.schedule = Self::schedule_of(&self.cfg);
        }
        if name == "FIS_LOWER" || name == "FIS_LOWER_STD" {
            if let Ok(f) = Self::fuzzy_model(self.variant, &self.cfg) {
                self.fuzzy = f;
                log::info!("{name} changed: fuzzy systems rebuilt, learnt parameters reset");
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
    #[inline]
    pub fn step(&mut self, dt: f32, m: &Measurement, r: &Reference) -> Command {
        self.step_tapped(dt, m, r, &mut ())
    }

    /// [`Controller::step`] with a [`VirtualControlTap`] between the x/y laws and (22) (a loop
    /// break for margins). A non-finite value from the tap is zeroed by (22)'s guard.
    pub fn step_tapped<T: VirtualControlTap>(
        &mut self,
        dt: f32,
        m: &Measurement,
        r: &Reference,
        tap: &mut T,
    ) -> Command {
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
            // No per-step backup of the state (3.4 KB copied every step before): the inputs are
            // finite (checked above), every adaptive parameter is projected onto its box after
            // each law step, the observers and filters are stable linear filters of finite
            // inputs, and the type reductions return typed errors instead of NaN. A non-finite
            // value can then only come from an overflow inside this step; it is detected here
            // (the command, and for the fuzzy variants the parameters, which are all the
            // fuzzy state that lasts: one scan of the 306 consequents), and what is not finite
            // is rebuilt: the fuzzy systems when a parameter is not finite (what they learnt is
            // kept otherwise), the observers and command filters always (they re-converge in a
            // fraction of a second). The safe command goes out. `core/tests/any_input.rs` holds
            // the promise (finite command, recovery after any bad input). With the multi-rate
            // option only the due group's parameters moved, so only they are scanned (the
            // others were scanned when they last moved).
            if dt != self.design.dt {
                // the design depends on the control period (the noise through the command
                // filter); recomputed when it changes, not at every step
                let (gains, design) = Self::loop_design(self.variant, &self.cfg, dt);
                self.gains = gains;
                self.design = design;
                self.act.configure(&self.cfg.bounds, dt);
            }
            let cmd = self.regular_step(dt, m, r, status, tap);
            let fuzzy_ok =
                !self.variant.uses_fuzzy() || self.fuzzy.is_finite_due(&self.schedule.due_units());
            self.schedule.advance();
            if cmd.is_finite() && fuzzy_ok {
                self.last_good = *m;
                self.tau_prev = cmd.tau;
                self.last_thrust = cmd.u[3];
                cmd
            } else {
                self.recover_from_numeric_fault(fuzzy_ok);
                self.safe_command(status | Status::NUMERIC_FAULT | Status::ADAPTATION_FROZEN)
            }
        };
        // whatever went out (the regular or the safe command) is what the actuators now act on
        self.act.advance(&ActuatorInput {
            forces: cmd.rotor_forces,
            tau: cmd.tau,
        });
        self.log_transitions(cmd.status);
        cmd
    }

    /// After a non-finite value in a regular step (not reachable for checked inputs; see
    /// `step`): rebuild the fuzzy systems unless `fuzzy_ok`, reset the observers and the
    /// command filters. Out of line: its temporary model stays off the step's stack.
    #[cold]
    #[inline(never)]
    fn recover_from_numeric_fault(&mut self, fuzzy_ok: bool) {
        if !fuzzy_ok {
            if let Ok(f) = Self::fuzzy_model(self.variant, &self.cfg) {
                self.fuzzy = f;
            }
        }
        self.restart_observers_and_filters();
        // The rotor monitor's residual observer and hover-feasibility timer sit on the same
        // overflowed inputs: they restart too (decisions already applied stay; fuzz/step found
        // the monitor's state left at ~1e36 and HOVER_INFEASIBLE raised for ever after), and
        // the monitor holds off while the restarted loop settles.
        self.ft.restart();
    }

    /// The disturbance observers and the attitude command filters from zero, with the arm
    /// observer's input of the last step: huge-but-finite garbage left in `tau_prev` would
    /// overflow the restarted observer again on the next step (core/tests/hostile_input.rs).
    fn restart_observers_and_filters(&mut self) {
        self.obs.reset();
        self.obs_arm.reset();
        for f in self.filters.iter_mut() {
            f.reset();
        }
        self.tau_prev = [0.0; 2];
        self.lag.reset();
        self.delay_bound.reset();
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

    /// The reaching-phase rule: while the z error keeps `s_z` outside its layer, the fuzzy
    /// systems do not move; with the rule off (the paper's laws) they do.
    #[test]
    fn reaching_phase_rule_holds_adaptation_until_the_layer_is_reached() {
        let mut mm = hover_measurement();
        mm.position[2] = 0.5; // 0.5 m below: s_z = 0.5 >> phi = 0.05
        for (reach, moves) in [(1.0, false), (0.0, true)] {
            let mut cfg = ControllerConfig::default();
            cfg.set_param("ADA_REACH", reach).unwrap();
            let mut c = Controller::new(Variant::AdaptiveT2, &cfg).unwrap();
            // the learnt parameters (the model also caches its last outputs)
            let before = c.adaptive_model().parameter_extremes();
            for _ in 0..10 {
                c.step(0.001, &mm, &hover_reference());
            }
            let after = c.adaptive_model().parameter_extremes();
            assert_eq!(after != before, moves, "ADA_REACH = {reach}: {after:?}");
        }
    }

    /// Anti-windup: with the z channel reached and then the allocation saturated (a thrust far
    /// above what six rotors give), the laws stop; with anti-windup off they go on.
    #[test]
    fn no_adaptation_while_the_allocation_is_saturated() {
        for (aw, moves) in [(1.0, false), (0.0, true)] {
            let mut cfg = ControllerConfig::default();
            cfg.set_param("ADA_ANTIWINDUP", aw).unwrap();
            cfg.set_param("ADA_LEAK", 0.0).unwrap();
            let mut c = Controller::new(Variant::AdaptiveT2, &cfg).unwrap();
            // reach every surface at hover
            c.step(0.001, &hover_measurement(), &hover_reference());
            let before = c.adaptive_model().parameter_extremes();
            let far = Reference {
                position: [0.0, 0.0, 100.0],
                velocity: [0.0, 0.0, 50.0],
                ..hover_reference()
            };
            let cmd = c.step(0.001, &hover_measurement(), &far);
            assert!(
                cmd.status.contains(Status::ALLOCATION_SATURATED),
                "{}",
                cmd.status
            );
            let after = c.adaptive_model().parameter_extremes();
            assert_eq!(after != before, moves, "ADA_ANTIWINDUP = {aw}: {after:?}");
        }
    }

    #[test]
    fn csmc_uses_the_theorem1_gains_and_csmc_paper_table_4() {
        let cfg = ControllerConfig::default();
        let mut mm = hover_measurement();
        mm.attitude_rate[1] = 0.5; // s_theta = -0.5, far outside the layer: k sat = -k
        let mut u2 = [0.0f32; 2];
        for (i, v) in [Variant::Csmc, Variant::CsmcPaper].into_iter().enumerate() {
            let mut c = Controller::new(v, &cfg).unwrap();
            u2[i] = c.step(0.001, &mm, &hover_reference()).u[1];
        }
        // U2 = (.. - k) / g_2 with g_2 = -1/I_yy: the difference is (k_csmc - k_paper) I_yy
        let iyy = crate::model::body_inertia(&cfg.physical, [0.0; 2])[1];
        let want = (cfg.gains.csmc_k[1] - cfg.gains.k[1]) * iyy;
        assert!(
            (u2[0] - u2[1] - want).abs() < 1e-3 * want.abs(),
            "{u2:?} {want}"
        );
    }

    /// The multi-rate option: a step evaluates and adapts only its due group (the others keep
    /// every parameter), and a due law steps by `D dt`: with the measurement held still (the
    /// bases and the z and arm sliding variables then stay the same from step to step), four
    /// steps of `FIS_DIV = 4` move the z channel's `F` and the arm's `F_71` parameters as four
    /// single-rate steps do, to the leakage's second-order term. A law stepping by `dt` would
    /// move them a quarter as far.
    #[test]
    fn multirate_adapts_the_due_group_only_and_steps_by_d_dt() {
        use crate::control::multirate::{ARM_F, UNITS};
        let m = Measurement {
            position: [0.02, -0.02, 1.03],
            joint: [0.1, -0.1],
            ..Measurement::default()
        };
        let r = hover_reference();
        let make = |div: f32| {
            let mut cfg = ControllerConfig::default();
            cfg.set_param("ADA_REACH", 0.0).unwrap();
            cfg.set_param("FIS_DIV", div).unwrap();
            Controller::new(Variant::Pt2fasmc, &cfg).unwrap()
        };
        assert_eq!(make(4.0).schedule().div(), 4);
        let params = |c: &Controller| -> std::vec::Vec<std::vec::Vec<f32>> {
            (0..UNITS)
                .map(|u| c.adaptive_model().unit_parameters(u))
                .collect()
        };
        // Four single-rate steps first, then the option switched on in flight (group 0 due
        // next): at the very first step every consequent is equal, every partition of the type
        // reduction is exact and the mean basis depends on which one is found.
        let mut single = make(1.0);
        for _ in 0..4 {
            single.step(0.001, &m, &r);
        }
        let mut multi = single.clone();
        multi.set_param("FIS_DIV", 4.0).unwrap();
        let start = params(&multi);
        let due = multi.schedule().due_units();
        assert_eq!(due.iter().filter(|&&d| d).count(), 1, "{due:?}");
        let cmd = multi.step(0.001, &m, &r);
        assert!(cmd.status.is_ok(), "{}", cmd.status);
        let after = params(&multi);
        for u in 0..UNITS {
            assert_eq!(after[u] != start[u], due[u], "unit {u}: due {}", due[u]);
        }
        for _ in 0..3 {
            multi.step(0.001, &m, &r);
        }
        for _ in 0..4 {
            single.step(0.001, &m, &r);
        }
        let (ps, pm) = (params(&single), params(&multi));
        // z's F system (the first 9 of unit 3; its g law also reads U4, which moves) and F_71
        for (u, n) in [(3, 9), (ARM_F, 81)] {
            let delta = |p: &[f32]| -> std::vec::Vec<f32> {
                p.iter()
                    .zip(&start[u])
                    .take(n)
                    .map(|(a, b)| a - b)
                    .collect()
            };
            let (ds, dm) = (delta(&ps[u]), delta(&pm[u]));
            let scale = ds.iter().fold(0.0f32, |a, d| a.max(d.abs()));
            assert!(scale > 1e-6, "unit {u} did not adapt: {ds:?}");
            for (a, b) in ds.iter().zip(&dm) {
                assert!(
                    (a - b).abs() <= 1e-3 * scale,
                    "unit {u}: single {a} multi {b}"
                );
            }
        }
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
