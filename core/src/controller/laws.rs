//! One regular control step, channel by channel, in the order of the cascade (23)/(27):
//!
//! 1. [`Controller::estimates`]: fuzzy estimates (63)-(64) and observer estimates (88)-(89).
//! 2. [`Controller::altitude_law`]: `z` (m = 4) gives the thrust `U4`.
//! 3. [`Controller::horizontal_law`]: `x`, `y` (m = 5, 6) with `g_5 = g_6 = U4/m_T` give the
//!    virtual controls `U5, U6`, turned into `phi_d, theta_d` by (22) with the tilt limit and
//!    the command filter.
//! 4. [`Controller::attitude_law`]: roll, pitch, yaw (m = 1, 2, 3) give `U1..U3`.
//! 5. [`Controller::arm_law`]: the joints (channel 7) give `tau`.
//! 6. Allocation, then [`Controller::update_estimators`]: observer (88)-(89) and adaptive laws
//!    (71) with the inputs that were actually delivered.
//!
//! With the multi-rate option ([`crate::control::multirate`]) steps 1, 5 and 6 evaluate and adapt only
//! the due group's fuzzy systems; the rest of the step is the same at every step.
//!
//! Every scalar channel has the law shape (37)/(70)/(94) ([`Controller::bracket`]).

use super::{neutral_channel, Controller, VirtualControlTap};
use crate::control::actuator_model::ActuatorInput;
use crate::control::adaptive::ChannelEstimate;
use crate::control::csmc::{arm_torque, desired_acceleration, divide_gain};
use crate::control::lag_surface::LagInput;
use crate::control::observer::DisturbanceObserver;
use crate::control::sliding::{boundary_distance, wrap_angle, SlidingState, SlidingSurface};
use crate::control::virtual_control::{attitude_from_virtual_sc, virtual_from_attitude_sc};
use crate::math::clamp;
use crate::model::{inverse2, mul2, Mat2, NominalModel};
use crate::signals::{Command, Diagnostics, Measurement, Reference, Status};

/// The law of one scalar channel at one step.
#[derive(Debug, Clone, Copy, Default)]
struct ChannelLaw {
    /// Errors and sliding variable (28)-(31).
    s: SlidingState,
    /// `F_hat_m`: nominal drift plus the fuzzy correction.
    f_hat: f32,
    /// `g_hat_m`: nominal input gain times the learnt ratio.
    g_hat: f32,
    /// The channel input `U_m` (after the tilt limit for `U5, U6`).
    u: f32,
}

/// The estimates every law reads, computed once per step.
struct Estimates {
    /// Fuzzy estimates of the six channels (neutral when the variant has none).
    ch: [ChannelEstimate; 6],
    /// Observer estimates `alpha_hat_1..6` (0 without observer).
    alpha: [f32; 6],
    /// Observer estimates of the arm (0 without observer).
    alpha_arm: [f32; 2],
}

/// The attitude references the x/y loops produce: `(value, rate, acceleration)` of `phi_d`
/// and `theta_d` after the command filter.
type AttitudeRef = [(f32, f32, f32); 2];

/// The arm law (channel 7) at one step.
struct ArmLaw {
    /// True when the fuzzy estimates were made (kept in the model: `AdaptiveModel::arm_due`).
    fuzzy: bool,
    /// Errors and sliding variables of the two joints.
    s: [SlidingState; 2],
    /// `F_hat_7`.
    f_hat: [f32; 2],
    /// `B_hat = M^-1` estimate.
    b_hat: Mat2,
    /// The joint torques.
    tau: [f32; 2],
}

impl Controller {
    /// The regular step (inputs already checked): the channels in cascade order, allocation,
    /// estimator updates.
    pub(super) fn regular_step<T: VirtualControlTap>(
        &mut self,
        dt: f32,
        m: &Measurement,
        r: &Reference,
        mut status: Status,
        tap: &mut T,
    ) -> Command {
        let p = self.cfg.physical;
        let mt = p.total_mass();
        let mut nom = NominalModel::at(&p, m, self.tau_prev);
        let r = &self.fault_tolerance_begin(dt, m, &nom, r, &mut status);
        let est = self.estimates(dt, m, &mut status);

        let z = self.altitude_law(dt, &nom, &est, m, r, &mut status);
        // x, y use g = U4/m_T with the thrust floored at 10 % of hover
        nom.set_thrust(&p, z.u.max(0.1 * mt * p.g));
        let (xy, att_ref) = self.horizontal_law(dt, &nom, &est, m, r, &mut status, tap);
        let att = self.attitude_law(dt, &nom, &est, m, r, &att_ref, &mut status);
        let arm = self.arm_law(dt, &nom, &est, m, r, &mut status);
        let laws = [att[0], att[1], att[2], z, xy[0], xy[1]];

        let a = self
            .alloc
            .allocate(&[laws[0].u, laws[1].u, laws[2].u, laws[3].u]);
        if a.saturated {
            status.insert(Status::ALLOCATION_SATURATED);
        }
        // what the actuators apply during the coming period (the stated actuator model;
        // the allocated command itself on the ideal vehicle)
        let applied = self.act.preview(&ActuatorInput {
            forces: a.forces,
            tau: arm.tau,
        });
        let applied_u = if self.act.is_identity() {
            a.achieved
        } else {
            self.alloc.forward(&applied.forces)
        };
        self.fault_tolerance_end(
            dt,
            m,
            &nom,
            laws[3].u,
            &a,
            &applied_u,
            &applied.forces,
            &mut status,
        );
        let u_cmd = a.achieved;
        // Rule 10 of crate::control::design (every variant with an observer): the observers of
        // U1..U4 read the command, the arm's the applied torque. On the command the observer
        // is the classical disturbance observer, which compensates the rotors' lag within its
        // bandwidth (rule 4); the fuzzy variants' laws then read the surfaces with the lag's
        // part that the observer leaves taken out (rule 9, crate::control::lag_surface). The
        // identity on the ideal vehicle (applied = command).
        let obs_input = (a.achieved, applied.tau);
        self.update_estimators(
            dt,
            m,
            &nom,
            &est,
            &laws,
            &arm,
            (&u_cmd, &applied_u),
            &applied.tau,
            &obs_input,
            status,
        );

        Command {
            u: a.achieved,
            u_virtual: [laws[4].u, laws[5].u],
            tau: arm.tau,
            rotor_forces: a.forces,
            attitude_ref: [att_ref[0].0, att_ref[1].0],
            status,
            diag: Diagnostics {
                sliding: surfaces(&laws, &arm),
                disturbance_estimate: [
                    est.alpha[0],
                    est.alpha[1],
                    est.alpha[2],
                    est.alpha[3],
                    est.alpha[4],
                    est.alpha[5],
                    est.alpha_arm[0],
                    est.alpha_arm[1],
                ],
                g_hat: core::array::from_fn(|i| laws[i].g_hat),
                unallocated: a.unallocated,
            },
        }
    }

    /// Fuzzy estimates (63)-(64) of the six channels and observer estimates (88)-(89), as the
    /// variant needs.
    fn estimates(&mut self, dt: f32, m: &Measurement, status: &mut Status) -> Estimates {
        let g = &self.gains;
        let pos = channel_positions(m);
        let vel = channel_velocities(m);
        let mut ch = [neutral_channel(); 6];
        if self.variant.uses_fuzzy() {
            for (i, e) in ch.iter_mut().enumerate() {
                *e = if self.schedule.due(i) {
                    self.fuzzy.channel(i, pos[i], vel[i])
                } else {
                    self.fuzzy.channel_held(i)
                };
                if !e.ok {
                    status.insert(Status::FUZZY_DEGENERATE);
                }
            }
        }
        let (alpha, alpha_arm) = if self.variant.uses_observer() {
            (
                self.obs.estimate(dt, &g.kappa, &vel),
                self.obs_arm.estimate(dt, &g.kappa_arm, &m.joint_rate),
            )
        } else {
            ([0.0; 6], [0.0; 2])
        };
        let mut alpha = alpha;
        if self.yaw_relaxed() {
            // learnt on a healthy vehicle: not used while yaw is relaxed (fault_tolerance.rs)
            ch[2] = neutral_channel();
            alpha[2] = 0.0;
        }
        Estimates {
            ch,
            alpha,
            alpha_arm,
        }
    }

    /// Channel `i`'s `F_hat`, `g_hat` and the bracket of (37)/(70)/(94),
    /// `x_d_ddot + lambda e_dot - F_hat - alpha_hat + k sw(s)`, for reference acceleration
    /// `acc_ref`.
    fn bracket(
        &self,
        dt: f32,
        i: usize,
        nom: &NominalModel,
        est: &Estimates,
        s: &SlidingState,
        acc_ref: f32,
    ) -> (f32, f32, f32) {
        let g = &self.gains;
        let f_hat = nom.f[i] + est.ch[i].f_corr;
        let g_hat = nom.g[i] * est.ch[i].rho;
        let k = self.switching_gain(i);
        let v = desired_acceleration(
            acc_ref,
            g.lambda[i],
            s,
            f_hat,
            est.alpha[i],
            k,
            g.switching,
            layer(g.boundary[i], k, dt),
        );
        (f_hat, g_hat, v)
    }

    /// `k_m` of channel `i`: Theorem 1's for `csmc`, Table 4's otherwise.
    fn switching_gain(&self, i: usize) -> f32 {
        let g = &self.gains;
        if self.variant.uses_theorem1_gains() {
            g.csmc_k[i]
        } else {
            g.k[i]
        }
    }

    /// `k_13` and the arm boundary layers: Theorem 1's and `lambda_13 eps` for `csmc`,
    /// Table 4's and ours otherwise.
    fn arm_gains(&self) -> ([f32; 2], [f32; 2]) {
        let g = &self.gains;
        if self.variant.uses_theorem1_gains() {
            (g.csmc_k_arm, g.csmc_boundary_arm)
        } else {
            (g.k_arm, g.boundary_arm)
        }
    }

    /// `(k, phi)` of the eight surfaces as the laws use them (`phi` through [`layer`]): the six
    /// channels' switching gains and layers, then the arm's. One place for rule 9's lag
    /// surfaces and rule 11c's in-layer poles `k/phi`.
    fn surface_gains(&self, dt: f32) -> [(f32, f32); 8] {
        let (k_arm, boundary_arm) = self.arm_gains();
        core::array::from_fn(|i| {
            if i < 6 {
                let k = self.switching_gain(i);
                (k, layer(self.gains.boundary[i], k, dt))
            } else {
                let j = (i - 6) & 1;
                (k_arm[j], layer(boundary_arm[j], k_arm[j], dt))
            }
        })
    }

    fn surface(&self, i: usize) -> SlidingSurface {
        SlidingSurface {
            lambda: self.gains.lambda[i],
        }
    }

    /// Altitude (m = 4): the thrust `U4 = v_4 / g_hat_4`, the gain floored at 30 % of
    /// `rho_min / m_T`, the thrust clamped to `[0, 6 F_max]`.
    fn altitude_law(
        &self,
        dt: f32,
        nom: &NominalModel,
        est: &Estimates,
        m: &Measurement,
        r: &Reference,
        status: &mut Status,
    ) -> ChannelLaw {
        let p = &self.cfg.physical;
        let g = &self.gains;
        let s = self
            .surface(3)
            .eval(m.position[2], m.velocity[2], r.position[2], r.velocity[2]);
        let (f_hat, g_hat, v) = self.bracket(dt, 3, nom, est, &s, r.acceleration[2]);
        let (u4, guarded) = divide_gain(v, g_hat, 0.3 * g.rho_min / p.total_mass());
        if guarded {
            status.insert(Status::GAIN_GUARDED);
        }
        ChannelLaw {
            s,
            f_hat,
            g_hat,
            u: clamp(u4, 0.0, 6.0 * p.f_max),
        }
    }

    /// x, y (m = 5, 6): the virtual controls `U5, U6` with `g = U4/m_T` (already in `nom`),
    /// the tilt limit and (22), then the command filters give the attitude references. A
    /// [`VirtualControlTap`] acts on `U5, U6` before the tilt limit and (22).
    #[allow(clippy::too_many_arguments)]
    fn horizontal_law<T: VirtualControlTap>(
        &mut self,
        dt: f32,
        nom: &NominalModel,
        est: &Estimates,
        m: &Measurement,
        r: &Reference,
        status: &mut Status,
        tap: &mut T,
    ) -> ([ChannelLaw; 2], AttitudeRef) {
        let g = self.gains;
        let mut laws = [ChannelLaw::default(); 2];
        for (law, (i, axis)) in laws.iter_mut().zip([(4usize, 0usize), (5, 1)]) {
            let s = self.surface(i).eval(
                m.position[axis],
                m.velocity[axis],
                r.position[axis],
                r.velocity[axis],
            );
            let (f_hat, g_hat, v) = self.bracket(dt, i, nom, est, &s, r.acceleration[axis]);
            *law = ChannelLaw {
                s,
                f_hat,
                g_hat,
                u: divide_gain(v, g_hat, 1e-3).0,
            };
        }
        let [u5, u6] = if T::ACTIVE {
            tap.virtual_control([laws[0].u, laws[1].u])
        } else {
            [laws[0].u, laws[1].u]
        };
        let tilt = attitude_from_virtual_sc(u5, u6, nom.attitude[2], g.tilt_max);
        if tilt.limited {
            status.insert(Status::TILT_LIMITED);
        }
        laws[0].u = tilt.u_virtual[0];
        laws[1].u = tilt.u_virtual[1];
        let att_ref = [
            self.filters[0].step(dt, tilt.attitude[0], g.filter_omega, g.filter_zeta),
            self.filters[1].step(dt, tilt.attitude[1], g.filter_omega, g.filter_zeta),
        ];
        (laws, att_ref)
    }

    /// Roll, pitch, yaw (m = 1, 2, 3): `U_m = v_m / g_hat_m`, the gain floored at
    /// `0.5 rho_min |g_m|`; roll and pitch track the filtered references, yaw's error is
    /// wrapped.
    #[allow(clippy::too_many_arguments)]
    fn attitude_law(
        &self,
        dt: f32,
        nom: &NominalModel,
        est: &Estimates,
        m: &Measurement,
        r: &Reference,
        att_ref: &AttitudeRef,
        status: &mut Status,
    ) -> [ChannelLaw; 3] {
        let g = &self.gains;
        let [phi, theta, psi] = m.attitude;
        let [dphi, dtheta, dpsi] = m.attitude_rate;
        let [(phi_d, dphi_d, ddphi_d), (theta_d, dtheta_d, ddtheta_d)] = *att_ref;
        let s = [
            self.surface(0).eval(phi, dphi, phi_d, dphi_d),
            self.surface(1).eval(theta, dtheta, theta_d, dtheta_d),
            self.surface(2)
                .eval_error(wrap_angle(r.yaw - psi), r.yaw_rate - dpsi),
        ];
        let acc_ref = [ddphi_d, ddtheta_d, r.yaw_acceleration];
        core::array::from_fn(|i| {
            let (f_hat, g_hat, v) = self.bracket(dt, i, nom, est, &s[i], acc_ref[i]);
            let floor = 0.5 * g.rho_min * libm::fabsf(nom.g[i]);
            let (u, guarded) = divide_gain(v, g_hat, floor);
            if guarded {
                status.insert(Status::GAIN_GUARDED);
            }
            ChannelLaw {
                s: s[i],
                f_hat,
                g_hat,
                u,
            }
        })
    }

    /// The arm (channel 7): `tau = M v` (37) on the nominal model, or `tau = B_hat^-1 v`
    /// (70)/(94) by a guarded 2x2 solve (paper-notes item 10) with the fuzzy estimates.
    fn arm_law(
        &mut self,
        dt: f32,
        nom: &NominalModel,
        est: &Estimates,
        m: &Measurement,
        r: &Reference,
        status: &mut Status,
    ) -> ArmLaw {
        let g = self.gains;
        let (k_arm, boundary_arm) = self.arm_gains();
        let fuzzy = self.variant.uses_fuzzy();
        // The estimates stay in the model (0.8 KB off the stack): the law reads their
        // corrections, the adaptive law their bases (`adapt_arm_due_latest`).
        let (f_corr, b_hat): ([f32; 2], Mat2) = if fuzzy {
            let due = self.schedule.due_units();
            let e = self.fuzzy.arm_due(m.joint, m.joint_rate, &due);
            if !e.ok {
                status.insert(Status::FUZZY_DEGENERATE);
            }
            (
                e.f_corr,
                [
                    [nom.b[0][0] + e.b_corr[0], nom.b[0][1] + e.b_corr[1]],
                    [nom.b[1][0] + e.b_corr[2], nom.b[1][1] + e.b_corr[3]],
                ],
            )
        } else {
            ([0.0; 2], nom.b)
        };
        let mut s = [SlidingState::default(); 2];
        let mut v = [0.0f32; 2];
        let mut f_hat = [0.0f32; 2];
        for i in 0..2 {
            s[i] = SlidingSurface {
                lambda: g.lambda_arm[i],
            }
            .eval(m.joint[i], m.joint_rate[i], r.joint[i], r.joint_rate[i]);
            f_hat[i] = nom.f7[i] + f_corr[i];
            v[i] = desired_acceleration(
                r.joint_acceleration[i],
                g.lambda_arm[i],
                &s[i],
                f_hat[i],
                est.alpha_arm[i],
                k_arm[i],
                g.switching,
                layer(boundary_arm[i], k_arm[i], dt),
            );
        }
        let tau = if fuzzy {
            match inverse2(&b_hat, g.det_min) {
                Some(inv) => mul2(&inv, v),
                None => {
                    status.insert(Status::GAIN_GUARDED);
                    arm_torque(&nom.mass, v)
                }
            }
        } else {
            arm_torque(&nom.mass, v)
        };
        ArmLaw {
            fuzzy,
            s,
            f_hat,
            b_hat,
            tau,
        }
    }

    /// Observer (88)-(89) and adaptive-law (71) updates with what was applied: the `U1..U4` and
    /// arm torques `tau_applied` the stated actuators apply during the period (the allocated
    /// ones on the ideal vehicle; [`crate::actuator_model`]), and for x/y the `U5, U6` that the
    /// *measured* attitude produces (20)-(21) with that thrust. The adaptive laws of a channel
    /// are gated by [`Self::may_adapt`]. With stated actuators that are not instant the laws
    /// of `U1..U4` and of the arm read the surfaces with the lag's part taken out
    /// ([`crate::control::lag_surface`]; `u_cmd` the allocated `U1..U4`).
    #[allow(clippy::too_many_arguments)]
    fn update_estimators(
        &mut self,
        dt: f32,
        m: &Measurement,
        nom: &NominalModel,
        est: &Estimates,
        laws: &[ChannelLaw; 6],
        arm: &ArmLaw,
        (u_cmd, u_applied): (&[f32; 4], &[f32; 4]),
        tau_applied: &[f32; 2],
        obs_input: &([f32; 4], [f32; 2]),
        status: Status,
    ) {
        let g = self.gains;
        let mt = self.cfg.physical.total_mass();
        let vel = channel_velocities(m);
        let applied_v = virtual_from_attitude_sc(&nom.attitude);
        let applied = [
            u_applied[0],
            u_applied[1],
            u_applied[2],
            u_applied[3],
            applied_v[0],
            applied_v[1],
        ];
        let mut g_applied = nom.g;
        g_applied[4] = u_applied[3] / mt;
        g_applied[5] = u_applied[3] / mt;
        if self.variant.uses_observer() {
            let (ou4, otau) = obs_input;
            let ou = [ou4[0], ou4[1], ou4[2], ou4[3], applied_v[0], applied_v[1]];
            let mut og = nom.g;
            og[4] = ou4[3] / mt;
            og[5] = ou4[3] / mt;
            let model: [f32; 6] =
                core::array::from_fn(|i| laws[i].f_hat + og[i] * est.ch[i].rho * ou[i]);
            self.obs.update(dt, &g.kappa, &vel, &model);
            let bt = mul2(&arm.b_hat, *otau);
            self.obs_arm.update(
                dt,
                &g.kappa_arm,
                &m.joint_rate,
                &[arm.f_hat[0] + bt[0], arm.f_hat[1] + bt[1]],
            );
        }
        // reaching-phase rule: remember which surfaces have been reached
        for ((r, law), phi) in self.reached.iter_mut().zip(laws).zip(g.boundary) {
            *r |= libm::fabsf(law.s.s) <= phi;
        }
        for i in 0..2 {
            self.reached[6 + i] |= libm::fabsf(arm.s[i].s) <= g.boundary_arm[i];
        }
        if self.variant.uses_fuzzy() {
            // rule 9 of crate::control::design: the laws read the surfaces the vehicle would
            // have with instant actuators (crate::control::lag_surface); `s` itself on the
            // ideal vehicle (bit for bit)
            let lagged = !self.act.is_identity();
            let mut s_law = surfaces(laws, arm);
            if lagged {
                for (i, s) in s_law.iter_mut().enumerate() {
                    *s = self.lag.corrected(i, *s);
                }
            }
            // rule 11c: the bound on what an unstated delay within the budget puts into
            // each surface, the laws' moving dead zone (not run without a budget)
            let t_u = self.design.delay_budget;
            // the surfaces' (k, phi), for rules 9 and 11c only (not computed on the ideal path)
            let gains = if lagged || t_u > 0.0 {
                self.surface_gains(dt)
            } else {
                [(0.0, 0.0); 8]
            };
            if t_u > 0.0 {
                let poles = gains.map(|(k, phi)| if phi > 0.0 { k / phi } else { 0.0 });
                let g_hat = [laws[0].g_hat, laws[1].g_hat, laws[2].g_hat, laws[3].g_hat];
                self.delay_bound
                    .update(dt, t_u, &poles, (u_cmd, &g_hat), (&arm.tau, &arm.b_hat));
            }
            // a due group's laws step over the time its estimates are held (multirate.rs)
            let due = self.schedule.due_units();
            let law_dt = self.schedule.law_dt(dt);
            for i in 0..6 {
                if !due[i] || !self.may_adapt(i, status) || self.channel_frozen(i) {
                    continue;
                }
                // dead zone and gain-law filter of the loop design (crate::control::design, rules 5, 7)
                let bl = self.design.dead_zone[i].max(self.delay_bound.bound(i));
                self.fuzzy.adapt_channel_filtered(
                    i,
                    &g,
                    law_dt,
                    &est.ch[i],
                    boundary_distance(s_law[i], bl),
                    g_applied[i] * applied[i],
                    self.design.gain_filter[i],
                );
            }
            if arm.fuzzy {
                // a joint that may not adapt yet gets s_delta = 0 and no leakage
                let mut ga = g;
                let open = [self.may_adapt(6, status), self.may_adapt(7, status)];
                if !(open[0] && open[1]) {
                    ga.leak = 0.0;
                }
                let sd = [0, 1].map(|i| {
                    if open[i] {
                        boundary_distance(
                            s_law[6 + i],
                            self.design.dead_zone[6 + i].max(self.delay_bound.bound(6 + i)),
                        )
                    } else {
                        0.0
                    }
                });
                if open[0] || open[1] {
                    let a = [self.design.gain_filter[6], self.design.gain_filter[7]];
                    self.fuzzy.adapt_arm_due_latest_filtered(
                        &ga,
                        law_dt,
                        sd,
                        *tau_applied,
                        &due,
                        a,
                    );
                }
            }
            if lagged {
                self.update_lag_surfaces(dt, &gains, laws, arm, (u_cmd, u_applied), tau_applied);
            }
        }
    }

    /// One step of (L2) of [`crate::control::lag_surface`] for the surfaces of `U1..U4` and the
    /// two joints: the lag errors `g_hat (U - U_a)` and `B_hat (tau - tau_a)`, with the layers
    /// the laws use. `U5, U6` have no actuator of their own (their applied value is the
    /// measured attitude's): their `s_L` stays 0.
    fn update_lag_surfaces(
        &mut self,
        dt: f32,
        gains: &[(f32, f32); 8],
        laws: &[ChannelLaw; 6],
        arm: &ArmLaw,
        (u_cmd, u_applied): (&[f32; 4], &[f32; 4]),
        tau_applied: &[f32; 2],
    ) {
        let g = &self.gains;
        // rule 10: the observers of U1..U4 read the command, so their estimate holds the lag
        // error's low-pass (none without an observer); the arm's reads the applied torque
        let obs = self.variant.uses_observer();
        let kap = |kappa: f32| {
            if obs {
                DisturbanceObserver::<1>::effective_gain(kappa, dt)
            } else {
                0.0
            }
        };
        for i in 0..4 {
            let (k, phi) = gains[i];
            let input = LagInput {
                s: laws[i].s.s,
                k,
                phi,
                lag_error: laws[i].g_hat * (u_cmd[i] - u_applied[i]),
                kappa: kap(g.kappa[i]),
            };
            self.lag.update(i, dt, g.switching, &input);
        }
        let bt = mul2(
            &arm.b_hat,
            [arm.tau[0] - tau_applied[0], arm.tau[1] - tau_applied[1]],
        );
        for i in 0..2 {
            let (k, phi) = gains[6 + (i & 1)];
            let input = LagInput {
                s: arm.s[i].s,
                k,
                phi,
                lag_error: bt[i],
                // the arm's observer reads the applied torque (rule 10)
                kappa: 0.0,
            };
            self.lag.update(6 + i, dt, g.switching, &input);
        }
    }

    /// Whether channel `i` (six channels, then the joints 6, 7) may adapt this step: our
    /// reaching-phase rule (not before its `s` first entered the boundary layer) and
    /// anti-windup (not while allocation is saturated, and for x, y not while tilt-limited;
    /// the arm torques have no limit).
    fn may_adapt(&self, i: usize, status: Status) -> bool {
        let g = &self.gains;
        if g.reach_first >= 0.5 && !self.reached[i] {
            return false;
        }
        if g.anti_windup >= 0.5 && i < 6 {
            if status.contains(Status::ALLOCATION_SATURATED) {
                return false;
            }
            if i >= 4 && status.contains(Status::TILT_LIMITED) {
                return false;
            }
        }
        true
    }
}

/// The sliding variables of the six channels, then the two joints.
fn surfaces(laws: &[ChannelLaw; 6], arm: &ArmLaw) -> [f32; 8] {
    [
        laws[0].s.s,
        laws[1].s.s,
        laws[2].s.s,
        laws[3].s.s,
        laws[4].s.s,
        laws[5].s.s,
        arm.s[0].s,
        arm.s[1].s,
    ]
}

/// Channel positions in channel order `phi, theta, psi, z, x, y`.
fn channel_positions(m: &Measurement) -> [f32; 6] {
    let [phi, theta, psi] = m.attitude;
    let [x, y, z] = m.position;
    [phi, theta, psi, z, x, y]
}

/// Channel velocities in channel order `phi, theta, psi, z, x, y`.
fn channel_velocities(m: &Measurement) -> [f32; 6] {
    let [dphi, dtheta, dpsi] = m.attitude_rate;
    let [vx, vy, vz] = m.velocity;
    [dphi, dtheta, dpsi, vz, vx, vy]
}

/// **Ours**: the boundary layer a law uses, `max(phi, k dt)`: inside the layer
/// `s_dot = -(k/phi) s`, whose Euler step at the control period is monotone only for
/// `k dt / phi <= 1` ([`crate::params::Gains::boundary`]).
fn layer(phi: f32, k: f32, dt: f32) -> f32 {
    phi.max(k * dt)
}
