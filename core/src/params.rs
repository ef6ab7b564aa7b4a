//! Parameters: the physical constants of Table 3, the control gains of Table 4, and the
//! settings the paper does not give (marked **ours** below, each with the reason).
//!
//! Everything tunable is reachable by a short name (at most 16 characters, the MAVLink
//! `PARAM_VALUE` id limit) through [`PARAMS`], [`ControllerConfig::get_param`] and
//! [`ControllerConfig::set_param`]; every name has a range, and a value outside it is refused
//! with a [`ParamError`] naming the parameter.
//!
//! Channel order everywhere in this crate: `phi, theta, psi, z, x, y` for `m = 1..6` (the
//! paper's `U1..U6`), then the two arm joints `q1, q2` (channel 7).

use crate::fuzzy::TypeReducer;
use core::fmt;

/// Physical constants of the vehicle and arm, SI units. `Default` = Table 3, plus the values
/// the paper does not give (marked ours).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicalParams {
    /// Hexacopter mass `m`, kg (Table 3: 3.2).
    pub m: f32,
    /// Link 1 mass `m1`, kg (Table 3: 0.2).
    pub m1: f32,
    /// Link 2 mass `m2`, kg (Table 3: 0.22).
    pub m2: f32,
    /// Hexacopter inertia `I_x`, kg m^2 (Table 3: 28.7e-3).
    pub ix: f32,
    /// Hexacopter inertia `I_y`, kg m^2 (Table 3: 20.6e-3).
    pub iy: f32,
    /// Hexacopter inertia `I_z`, kg m^2 (Table 3: 20.6e-3).
    pub iz: f32,
    /// Link 1 inertia `I_1`, kg m^2 (Table 3: 8.6e-3).
    pub i1: f32,
    /// Link 2 inertia `I_2`, kg m^2 (Table 3: 7.8e-3).
    pub i2: f32,
    /// Rotor arm length `l`, m (Table 3: 0.35).
    pub l: f32,
    /// Link 1 length `l1`, m (Table 3: 0.21).
    pub l1: f32,
    /// Link 2 length `l2`, m (Table 3: 0.21).
    pub l2: f32,
    /// Gravity `g`, m/s^2 (Table 3: 9.81).
    pub g: f32,
    /// Rotor torque gain `c_v` of (6), m (Table 3: 0.06).
    pub c_v: f32,
    /// **Ours**: maximum force of one rotor, N. The paper gives no rotor limit. 15 N per rotor
    /// gives a thrust-to-weight ratio of 2.5 for the 3.62 kg vehicle (hover needs 5.9 N per
    /// rotor), so hover stays possible with one rotor failed and another at 50 % effectiveness.
    pub f_max: f32,
    /// Coulomb friction coefficient of the arm joints, N m, eq. (11) (0.02).
    pub friction: f32,
}

impl Default for PhysicalParams {
    fn default() -> Self {
        PhysicalParams {
            m: 3.2,
            m1: 0.2,
            m2: 0.22,
            ix: 28.7e-3,
            iy: 20.6e-3,
            iz: 20.6e-3,
            i1: 8.6e-3,
            i2: 7.8e-3,
            l: 0.35,
            l1: 0.21,
            l2: 0.21,
            g: 9.81,
            c_v: 0.06,
            f_max: 15.0,
            friction: 0.02,
        }
    }
}

impl PhysicalParams {
    /// Total mass `m_T = m + m1 + m2`, eq. (5).
    pub fn total_mass(&self) -> f32 {
        self.m + self.m1 + self.m2
    }
}

/// What replaces `sign(s)` in the discontinuous terms (36), (70), (94).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Switching {
    /// `sign(s)` exactly as printed.
    Sign,
    /// `sat(s / phi)` with the channel's boundary-layer width `phi` (contribution (2) of the
    /// paper names the boundary layer; this is the usual continuous form).
    Saturation,
}

/// Control gains. `Default` = Table 4, plus our documented choices for what the paper omits.
/// Arrays of 6 are in channel order `phi, theta, psi, z, x, y`; arrays of 2 are `q1, q2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Sliding-surface slopes `lambda_{2n+1}` of (30), 1/s (Table 4: 1).
    pub lambda: [f32; 6],
    /// Arm sliding-surface slopes `lambda_13 = diag(..)` of (31), 1/s (Table 4: diag(0.8, 0.1)).
    pub lambda_arm: [f32; 2],
    /// Discontinuous gains `k_{2n+1}` of (36), channel acceleration units (Table 4: 1).
    pub k: [f32; 6],
    /// Arm discontinuous gains `k_13 = diag(..)`, rad/s^2 (Table 4: diag(20, 20)).
    pub k_arm: [f32; 2],
    /// `eta_{2n+1}` of Theorems 1-3 (Table 4: 0.1). They only appear in the gain conditions,
    /// not in any control law; kept so Table 4 is complete in one place.
    pub eta: [f32; 6],
    /// `eta_13` (Table 4: 0.1); same remark as [`Gains::eta`].
    pub eta_arm: f32,
    /// Adaptation gains `a_1m` of `theta_m` in (71) (Table 4: 100).
    pub a1: [f32; 6],
    /// **Ours**: adaptation gains `a_2m` of `vartheta_m` in (71). The paper gives none. Our
    /// `g_hat_m` learns a dimensionless effectiveness ratio (see `adaptive`), so the law is
    /// `vartheta_dot = -a2 * s_delta * (g_m U_m) * V`; 2 (attitude) and 0.5 (translation)
    /// let a 50 % loss of effectiveness be learnt within a few seconds without visible
    /// overshoot in the closed loop.
    pub a2: [f32; 6],
    /// Adaptation gains `a_71, a_72` of `theta_71, theta_72` (Table 4: 100).
    pub a7: [f32; 2],
    /// Adaptation gains `A_11, A_12, A_21, A_22` of the arm input-gain entries (Table 4: 150).
    pub a_b: [f32; 4],
    /// Observer gains `kappa_m` of (88), 1/s (Table 4: 120).
    pub kappa: [f32; 6],
    /// Observer gains `kappa_7 = diag(..)` of (89), 1/s (Table 4: diag(120, 120)).
    pub kappa_arm: [f32; 2],
    /// **Ours**: boundary-layer widths `phi` (units of `s`) of the six channels: the width of
    /// `sat(s/phi)`; the adaptive laws stop inside the narrower dead zone
    /// `|s| < dead_zone * phi` ([`Gains::dead_zone`]). The paper names the boundary layer
    /// (contribution (2)) but gives no width. 0.05 rad/s (attitude) and 0.05 m/s (position)
    /// make `k/phi = 20 1/s` with Table 4's `k = 1`, a linear loop well inside the 1 kHz
    /// control rate of the scenarios (`k dt / phi = 0.02`). The law uses `max(phi, k dt)`
    /// (ours): inside the layer `s_dot = -(k/phi) s`, whose Euler step is stable only for
    /// `k dt / phi < 2` and monotone for `<= 1`; only large Theorem-1 gains of `csmc` reach it.
    pub boundary: [f32; 6],
    /// **Ours**: boundary-layer widths of the arm channels, rad/s. With `k_13 = 20` a width of
    /// 0.2 gives `k/phi = 100 1/s` (one step of a 100 Hz loop). With Table 4's slow
    /// `lambda_13 = 0.1` the steady joint error is about `alpha phi / (k lambda)`, so a wider
    /// layer costs tracking: 0.5 gave CSMC a q2 ISE of 2.34 on the fault-free Scenario 2, 0.2
    /// gives 0.094 (`mmuav-sim run` on scenario2.toml with faults, mass change and
    /// disturbance removed).
    pub boundary_arm: [f32; 2],
    /// **Ours**: width of the adaptation dead zone as a fraction of the boundary layer: the
    /// adaptive laws stop inside `|s| < dead_zone * phi`. With 1 the laws stop exactly at the
    /// edge of the `sat` layer, where `s` then settles, and with Table 4's slow
    /// `lambda_13 = 0.1` that edge is a joint error of `phi/lambda` (2 rad for `phi = 0.2`):
    /// AdaptiveT2 lost the arm in Scenario 2 (q2 ISE 35.7). 0.1 keeps the rule of contribution
    /// (2) (no adaptation on the residual inside a layer) with a layer small enough to track
    /// (AdaptiveT2 q2 ISE 0.16 on scenario2.toml; 0.25 gives 1.67).
    pub dead_zone: f32,
    /// **Ours**: `sign(s)` or `sat(s/phi)` in the switching terms (all variants alike).
    /// Default `Saturation`: `sign` at a 100 Hz sampling turns `k` into a limit cycle of the
    /// size of `k*dt` and makes chattering a property of the sampling instead of the law.
    pub switching: Switching,
    /// **Ours**: maximum tilt `acos(cos(phi_d) cos(theta_d))` the x/y loops may ask for, rad.
    /// The paper's (22) needs `|U5|, |U6| <= 1` but gives no limit (paper-notes item 12).
    pub tilt_max: f32,
    /// **Ours**: natural frequency of the second-order command filter that turns `phi_d`,
    /// `theta_d` of (22) into smooth references with first and second derivatives, rad/s.
    /// 25 rad/s: the lag of a slower filter sits inside the x/y loops, the second derivative
    /// of a faster one is fed forward into the attitude loops and saturates the rotors. On
    /// scenario2.toml AdaptiveT2 oscillates in x/y at 20 rad/s (x ISE 0.40, y 0.19) and not at
    /// 25 (0.32, 0.0006); on scenario1.toml PT2FASMC diverges at 35 rad/s (111 s) and at
    /// 40 rad/s (82.5 s: the pitch feed-forward after the x step at 80 s, with the mass grown
    /// and U1..U3 faulted, saturates the rotors, the allocator sheds yaw, the vehicle is lost),
    /// and tracks at 25 (x ISE 0.0014). Capped at `0.5/dt` (500 rad/s at the scenarios' 1 kHz, so
    /// the cap only matters below 50 Hz).
    pub filter_omega: f32,
    /// **Ours**: damping ratio of that command filter (1 = critically damped, no overshoot).
    pub filter_zeta: f32,
    /// **Ours**: lower bound of the learnt effectiveness ratio `g_hat_m / g_m`. 0.2 = the
    /// controller believes at most an 80 % loss of effectiveness (Table 1 needs `k_i >= k_bar > 0`).
    pub rho_min: f32,
    /// **Ours**: upper bound of the learnt effectiveness ratio.
    pub rho_max: f32,
    /// **Ours**: bound on every consequent parameter `|theta_m,i|` of the `F_hat_m`
    /// correction, per channel (rad/s^2 for attitude, m/s^2 for translation).
    pub theta_max: [f32; 6],
    /// **Ours**: bound on every consequent of the arm's `F_hat_7` correction, rad/s^2.
    pub theta_max_arm: f32,
    /// **Ours**: bound on every consequent of the arm input-gain corrections
    /// `B_hat_ij - B_ij`, 1/(kg m^2).
    pub b_corr_max: f32,
    /// **Ours**: floor on `|det(B_hat)|` of the guarded 2x2 solve (paper-notes item 10),
    /// 1/(kg m^2)^2. The nominal determinant is about 4.7e3.
    pub det_min: f32,
    /// Lower-MF scale of (46) (0.8; `Pt2fasmcType1` and `Pt2fasmcUsd` override it with 1).
    pub lower_scale: f32,
    /// **Ours**: lower-MF standard deviation over the upper one of the `pt2fasmc-usd` sets
    /// (uncertain standard deviation, height 1). 0.7: where neighbouring upper MFs cross (at
    /// 1/2) the lower MF is `0.5^(1/0.49) = 0.24`, a footprint about as wide as (46)'s `0.8 mu`
    /// is at its centre (0.2) and wider on the flanks; the paper gives no such set.
    pub lower_std_ratio: f32,
    /// **Ours** (Theorem 1): switching gains `k` of the `csmc` variant, channel order. From the
    /// disturbance bounds of Scenario 2's worst case, `k = (D + C + eta) / k_min` rounded up
    /// to two digits; derivation in `docs/results.md` ("CSMC gains from Theorem 1"). Scenario 1 sets
    /// its own in `scenarios/scenario1.toml`.
    pub csmc_k: [f32; 6],
    /// **Ours** (Theorem 1): arm switching gains of the `csmc` variant, rad/s^2.
    pub csmc_k_arm: [f32; 2],
    /// **Ours**: arm boundary layers of the `csmc` variant, rad/s: `lambda_13 eps` with the
    /// precision `eps = 0.05 rad` that the six channels' layers `phi = 0.05 = lambda eps` give
    /// (inside the layer `|e| <= phi / lambda`; Slotine and Li, *Applied Nonlinear Control*,
    /// 7.2). The law floors them at `k dt` ([`Gains::boundary`]). Table 4's slow
    /// `lambda_13 = diag(0.8, 0.1)` makes the shared 0.2 layer a 2 rad precision on q2.
    pub csmc_boundary_arm: [f32; 2],
    /// **Ours**: leakage (sigma-modification) of every adaptive law, 1/s:
    /// `theta_dot = -a s_delta W - leak (theta - theta_0)`, `theta_0` = the initial value
    /// (0 for corrections, 1 for the gain ratios). 0.05 1/s (a 20 s time constant): a
    /// correction at the cap (30 rad/s^2) is held by `s = leak theta / (a_1 |W|^2) <= 0.05`
    /// for `|W|^2 >= 0.3`, inside the boundary layer; without a persistent error it decays
    /// instead of sitting at the cap (the windup of issue 9). 0 = the paper's laws.
    pub leak: f32,
    /// **Ours**: anti-windup, 1 = on: no adaptation (and no leakage) of a channel while its
    /// command is cut: allocation saturated (all six channels) or tilt-limited (x, y).
    pub anti_windup: f32,
    /// **Ours**: reaching-phase rule, 1 = on: a channel adapts only once its `s` has entered
    /// its boundary layer `|s| <= phi` for the first time, so the initial offset (reaching
    /// phase, handled by the switching term) is not learnt as a model error.
    pub reach_first: f32,
    /// **Ours**: the multi-rate option ([`crate::control::multirate`]): the fuzzy systems and their
    /// adaptive laws in `fis_div` staggered groups, one group per step, each law stepping by
    /// `fis_div * dt`; the sliding-mode laws and the observers stay at every step. A whole
    /// number in `1..=9`; 1 (the default) = off, every system at every step as in the paper.
    pub fis_div: f32,
}

impl Default for Gains {
    fn default() -> Self {
        Gains {
            lambda: [1.0; 6],
            lambda_arm: [0.8, 0.1],
            k: [1.0; 6],
            k_arm: [20.0, 20.0],
            eta: [0.1; 6],
            eta_arm: 0.1,
            a1: [100.0; 6],
            a2: [2.0, 2.0, 2.0, 0.5, 0.5, 0.5],
            a7: [100.0, 100.0],
            a_b: [150.0; 4],
            kappa: [120.0; 6],
            kappa_arm: [120.0, 120.0],
            boundary: [0.05; 6],
            boundary_arm: [0.2, 0.2],
            dead_zone: 0.1,
            switching: Switching::Saturation,
            tilt_max: 0.35,
            filter_omega: 25.0,
            filter_zeta: 1.0,
            rho_min: 0.2,
            rho_max: 2.0,
            theta_max: [30.0, 30.0, 30.0, 10.0, 5.0, 5.0],
            theta_max_arm: 50.0,
            b_corr_max: 80.0,
            det_min: 100.0,
            lower_scale: 0.8,
            lower_std_ratio: 0.7,
            csmc_k: [2.8, 47.0, 3.7, 21.0, 1.4, 1.1],
            csmc_k_arm: [55.0, 41.0],
            csmc_boundary_arm: [0.04, 0.005],
            leak: 0.05,
            anti_windup: 1.0,
            reach_first: 1.0,
            fis_div: 1.0,
        }
    }
}

/// Standard deviations of the white noise on each measured signal as the controller
/// receives it (after the estimator and filters), per sample at the control rate, SI units.
/// All 0 = exact measurements (the paper's vehicle).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorNoise {
    /// Attitude `phi, theta, psi`, rad.
    pub attitude: f32,
    /// Body rates, rad/s.
    pub attitude_rate: f32,
    /// Position, m.
    pub position: f32,
    /// Velocity, m/s.
    pub velocity: f32,
    /// Joint angles, rad.
    pub joint: f32,
    /// Joint rates, rad/s.
    pub joint_rate: f32,
}

/// **Ours**: what the designer states about the vehicle the loops fly. `Default` = the
/// ideal vehicle of the paper (no noise, no lag, no delay), for which [`crate::control::design::design`] returns
/// today's gains unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleBounds {
    /// Sensor noise after the estimator.
    pub noise: SensorNoise,
    /// First-order lag time constant of the rotors' thrust while it rises (spin-up), s.
    pub rotor_tau_up_s: f32,
    /// First-order lag time constant of the rotors' thrust while it falls (spin-down), s.
    pub rotor_tau_down_s: f32,
    /// First-order lag time constant of the arm joint actuators, s.
    pub arm_tau_s: f32,
    /// Transport delay from measurement to actuator, s.
    pub delay_s: f32,
    /// Group delay of the estimator's filter on the body rates (first order at `f_c`:
    /// `1/(2 pi f_c)`), s.
    pub rate_lag_s: f32,
    /// Group delay of the estimator's filter on the joint rates, s.
    pub joint_rate_lag_s: f32,
    /// The delay budget `T_u`: an extra transport delay, not stated above, that every loop
    /// must tolerate (rule 11 of [`crate::control::design`]), s. 0 = none (the ideal vehicle).
    pub delay_uncertainty_s: f32,
}

impl VehicleBounds {
    /// True when every bound is 0 (the ideal vehicle).
    pub fn is_ideal(&self) -> bool {
        *self == VehicleBounds::default()
    }
}

/// Everything a controller is built from. `Default` = the paper (Tables 3 and 4) plus our
/// documented choices.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerConfig {
    /// Physical constants of the nominal model.
    pub physical: PhysicalParams,
    /// Control gains.
    pub gains: Gains,
    /// Type-reduction method of every fuzzy system (all give the same result; the default
    /// `Exact` has a fixed operation count).
    pub reducer: TypeReducer,
    /// **Ours**: the rotor monitor (detection and isolation of a failed rotor), `FDI_*`.
    pub fdi: RotorMonitorConfig,
    /// **Ours**: the vehicle's stated noise, lags and delay, `VB_*`; the loop design
    /// ([`crate::control::design`]) sizes the boundary layers, observer gains, dead zones and the
    /// input-gain laws' filters from them. `Default` = the ideal vehicle (today's gains).
    pub bounds: VehicleBounds,
}

/// One entry of the parameter table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Name, at most 16 characters (MAVLink param id), e.g. `"SMC_LAM_X"`.
    pub name: &'static str,
    /// Smallest accepted value.
    pub min: f32,
    /// Largest accepted value.
    pub max: f32,
    /// One-line description with units.
    pub doc: &'static str,
}

/// Why a parameter could not be read or set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamError {
    /// No parameter has this name.
    UnknownName,
    /// The value is NaN or infinite.
    NotFinite {
        /// Parameter name.
        name: &'static str,
    },
    /// The value is outside the parameter's range.
    OutOfRange {
        /// Parameter name.
        name: &'static str,
        /// Refused value.
        value: f32,
        /// Smallest accepted value.
        min: f32,
        /// Largest accepted value.
        max: f32,
    },
    /// The value is in range but breaks a relation with another parameter
    /// (e.g. `ADA_RHO_MIN >= ADA_RHO_MAX`).
    Inconsistent {
        /// Parameter name.
        name: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamError::UnknownName => f.write_str("unknown parameter name"),
            ParamError::NotFinite { name } => write!(f, "parameter {name}: value is not finite"),
            ParamError::OutOfRange {
                name,
                value,
                min,
                max,
            } => write!(f, "parameter {name}: {value} is outside [{min}, {max}]"),
            ParamError::Inconsistent { name, reason } => {
                write!(f, "parameter {name}: {reason}")
            }
        }
    }
}

/// Why a configuration was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConfigError {
    /// A parameter is out of range or inconsistent.
    Param(ParamError),
    /// A fuzzy rule base could not be built from the configuration.
    Fuzzy(&'static str),
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Param(e) => write!(f, "invalid configuration: {e}"),
            ConfigError::Fuzzy(what) => write!(f, "invalid configuration: fuzzy system {what}"),
        }
    }
}

impl core::error::Error for ParamError {}
impl core::error::Error for ConfigError {}

impl From<ParamError> for ConfigError {
    fn from(e: ParamError) -> Self {
        ConfigError::Param(e)
    }
}

/// Name of the switching-function parameter (0 = `sign`, 1 = `sat`); handled apart from the
/// numeric table because it selects an enum.
pub const SWITCHING_PARAM: &str = "SMC_SW_SAT";

macro_rules! param_table {
    ($( $name:literal, $min:expr, $max:expr, $doc:literal, |$c:ident| $place:expr; )*) => {
        /// Every numeric parameter, with its range and meaning (plus [`SWITCHING_PARAM`]).
        pub const PARAMS: &[ParamSpec] = &[
            $( ParamSpec { name: $name, min: $min, max: $max, doc: $doc }, )*
            ParamSpec { name: SWITCHING_PARAM, min: 0.0, max: 1.0,
                doc: "switching term: 0 = sign(s), 1 = sat(s/phi) (ours)" },
        ];

        fn slot<'a>(cfg: &'a mut ControllerConfig, name: &str) -> Option<&'a mut f32> {
            match name {
                $( $name => { let $c = cfg; Some(&mut $place) } )*
                _ => None,
            }
        }
    };
}

param_table! {
    "PHY_M", 0.1, 50.0, "hexacopter mass m, kg (Table 3)", |c| c.physical.m;
    "PHY_M1", 0.0, 5.0, "link 1 mass m1, kg (Table 3)", |c| c.physical.m1;
    "PHY_M2", 0.0, 5.0, "link 2 mass m2, kg (Table 3)", |c| c.physical.m2;
    "PHY_IX", 1e-4, 10.0, "inertia I_x, kg m^2 (Table 3)", |c| c.physical.ix;
    "PHY_IY", 1e-4, 10.0, "inertia I_y, kg m^2 (Table 3)", |c| c.physical.iy;
    "PHY_IZ", 1e-4, 10.0, "inertia I_z, kg m^2 (Table 3)", |c| c.physical.iz;
    "PHY_I1", 1e-5, 1.0, "link 1 inertia I_1, kg m^2 (Table 3)", |c| c.physical.i1;
    "PHY_I2", 1e-5, 1.0, "link 2 inertia I_2, kg m^2 (Table 3)", |c| c.physical.i2;
    "PHY_L", 0.05, 2.0, "rotor arm length l, m (Table 3)", |c| c.physical.l;
    "PHY_L1", 0.01, 2.0, "link 1 length l1, m (Table 3)", |c| c.physical.l1;
    "PHY_L2", 0.01, 2.0, "link 2 length l2, m (Table 3)", |c| c.physical.l2;
    "PHY_G", 9.0, 10.5, "gravity g, m/s^2 (Table 3)", |c| c.physical.g;
    "PHY_CV", 0.001, 1.0, "rotor torque gain c_v of (6), m (Table 3)", |c| c.physical.c_v;
    "PHY_FMAX", 1.0, 200.0, "max force of one rotor, N (ours)", |c| c.physical.f_max;
    "PHY_FRIC", 0.0, 1.0, "arm joint Coulomb friction, N m (11)", |c| c.physical.friction;
    "SMC_LAM_PHI", 0.01, 50.0, "sliding slope lambda_1 (phi), 1/s (Table 4)", |c| c.gains.lambda[0];
    "SMC_LAM_THE", 0.01, 50.0, "sliding slope lambda_3 (theta), 1/s (Table 4)", |c| c.gains.lambda[1];
    "SMC_LAM_PSI", 0.01, 50.0, "sliding slope lambda_5 (psi), 1/s (Table 4)", |c| c.gains.lambda[2];
    "SMC_LAM_Z", 0.01, 50.0, "sliding slope lambda_7 (z), 1/s (Table 4)", |c| c.gains.lambda[3];
    "SMC_LAM_X", 0.01, 50.0, "sliding slope lambda_9 (x), 1/s (Table 4)", |c| c.gains.lambda[4];
    "SMC_LAM_Y", 0.01, 50.0, "sliding slope lambda_11 (y), 1/s (Table 4)", |c| c.gains.lambda[5];
    "SMC_LAM_Q1", 0.01, 50.0, "sliding slope lambda_13 (q1), 1/s (Table 4)", |c| c.gains.lambda_arm[0];
    "SMC_LAM_Q2", 0.01, 50.0, "sliding slope lambda_13 (q2), 1/s (Table 4)", |c| c.gains.lambda_arm[1];
    "SMC_K_PHI", 0.0, 500.0, "switching gain k_1 (phi), rad/s^2 (Table 4)", |c| c.gains.k[0];
    "SMC_K_THE", 0.0, 500.0, "switching gain k_3 (theta), rad/s^2 (Table 4)", |c| c.gains.k[1];
    "SMC_K_PSI", 0.0, 500.0, "switching gain k_5 (psi), rad/s^2 (Table 4)", |c| c.gains.k[2];
    "SMC_K_Z", 0.0, 100.0, "switching gain k_7 (z), m/s^2 (Table 4)", |c| c.gains.k[3];
    "SMC_K_X", 0.0, 100.0, "switching gain k_9 (x), m/s^2 (Table 4)", |c| c.gains.k[4];
    "SMC_K_Y", 0.0, 100.0, "switching gain k_11 (y), m/s^2 (Table 4)", |c| c.gains.k[5];
    "SMC_K_Q1", 0.0, 500.0, "switching gain k_131 (q1), rad/s^2 (Table 4)", |c| c.gains.k_arm[0];
    "SMC_K_Q2", 0.0, 500.0, "switching gain k_132 (q2), rad/s^2 (Table 4)", |c| c.gains.k_arm[1];
    "SMC_BL_PHI", 1e-4, 10.0, "boundary layer phi (phi), rad/s (ours)", |c| c.gains.boundary[0];
    "SMC_BL_THE", 1e-4, 10.0, "boundary layer phi (theta), rad/s (ours)", |c| c.gains.boundary[1];
    "SMC_BL_PSI", 1e-4, 10.0, "boundary layer phi (psi), rad/s (ours)", |c| c.gains.boundary[2];
    "SMC_BL_Z", 1e-4, 10.0, "boundary layer phi (z), m/s (ours)", |c| c.gains.boundary[3];
    "SMC_BL_X", 1e-4, 10.0, "boundary layer phi (x), m/s (ours)", |c| c.gains.boundary[4];
    "SMC_BL_Y", 1e-4, 10.0, "boundary layer phi (y), m/s (ours)", |c| c.gains.boundary[5];
    "SMC_BL_Q1", 1e-4, 10.0, "boundary layer phi (q1), rad/s (ours)", |c| c.gains.boundary_arm[0];
    "SMC_BL_Q2", 1e-4, 10.0, "boundary layer phi (q2), rad/s (ours)", |c| c.gains.boundary_arm[1];
    "ADA_DEAD_ZONE", 0.0, 1.0, "adaptation dead zone, fraction of phi (ours)", |c| c.gains.dead_zone;
    "ADA_A1_PHI", 0.0, 1e4, "adaptation a_11 of theta_1 (Table 4)", |c| c.gains.a1[0];
    "ADA_A1_THE", 0.0, 1e4, "adaptation a_12 of theta_2 (Table 4)", |c| c.gains.a1[1];
    "ADA_A1_PSI", 0.0, 1e4, "adaptation a_13 of theta_3 (Table 4)", |c| c.gains.a1[2];
    "ADA_A1_Z", 0.0, 1e4, "adaptation a_14 of theta_4 (Table 4)", |c| c.gains.a1[3];
    "ADA_A1_X", 0.0, 1e4, "adaptation a_15 of theta_5 (Table 4)", |c| c.gains.a1[4];
    "ADA_A1_Y", 0.0, 1e4, "adaptation a_16 of theta_6 (Table 4)", |c| c.gains.a1[5];
    "ADA_A2_PHI", 0.0, 1e3, "adaptation a_21 of vartheta_1 (ours)", |c| c.gains.a2[0];
    "ADA_A2_THE", 0.0, 1e3, "adaptation a_22 of vartheta_2 (ours)", |c| c.gains.a2[1];
    "ADA_A2_PSI", 0.0, 1e3, "adaptation a_23 of vartheta_3 (ours)", |c| c.gains.a2[2];
    "ADA_A2_Z", 0.0, 1e3, "adaptation a_24 of vartheta_4 (ours)", |c| c.gains.a2[3];
    "ADA_A2_X", 0.0, 1e3, "adaptation a_25 of vartheta_5 (ours)", |c| c.gains.a2[4];
    "ADA_A2_Y", 0.0, 1e3, "adaptation a_26 of vartheta_6 (ours)", |c| c.gains.a2[5];
    "ADA_A71", 0.0, 1e4, "adaptation a_71 of theta_71 (Table 4)", |c| c.gains.a7[0];
    "ADA_A72", 0.0, 1e4, "adaptation a_72 of theta_72 (Table 4)", |c| c.gains.a7[1];
    "ADA_A11", 0.0, 1e4, "adaptation A_11 of vartheta_11 (Table 4)", |c| c.gains.a_b[0];
    "ADA_A12", 0.0, 1e4, "adaptation A_12 of vartheta_12 (Table 4)", |c| c.gains.a_b[1];
    "ADA_A21", 0.0, 1e4, "adaptation A_21 of vartheta_21 (Table 4)", |c| c.gains.a_b[2];
    "ADA_A22", 0.0, 1e4, "adaptation A_22 of vartheta_22 (Table 4)", |c| c.gains.a_b[3];
    "ADA_RHO_MIN", 0.01, 1.0, "lower bound of g_hat/g (ours)", |c| c.gains.rho_min;
    "ADA_RHO_MAX", 1.0, 10.0, "upper bound of g_hat/g (ours)", |c| c.gains.rho_max;
    "ADA_TH_PHI", 0.0, 1e3, "bound on theta_1 consequents, rad/s^2 (ours)", |c| c.gains.theta_max[0];
    "ADA_TH_THE", 0.0, 1e3, "bound on theta_2 consequents, rad/s^2 (ours)", |c| c.gains.theta_max[1];
    "ADA_TH_PSI", 0.0, 1e3, "bound on theta_3 consequents, rad/s^2 (ours)", |c| c.gains.theta_max[2];
    "ADA_TH_Z", 0.0, 1e3, "bound on theta_4 consequents, m/s^2 (ours)", |c| c.gains.theta_max[3];
    "ADA_TH_X", 0.0, 1e3, "bound on theta_5 consequents, m/s^2 (ours)", |c| c.gains.theta_max[4];
    "ADA_TH_Y", 0.0, 1e3, "bound on theta_6 consequents, m/s^2 (ours)", |c| c.gains.theta_max[5];
    "ADA_TH_ARM", 0.0, 1e4, "bound on theta_71/72 consequents, rad/s^2 (ours)", |c| c.gains.theta_max_arm;
    "ADA_B_MAX", 0.0, 1e4, "bound on B_hat_ij corrections, 1/(kg m^2) (ours)", |c| c.gains.b_corr_max;
    "ADA_DET_MIN", 1e-3, 1e6, "floor of |det B_hat| (ours)", |c| c.gains.det_min;
    "OBS_KAP_PHI", 0.0, 1e3, "observer kappa_1 (phi), 1/s (Table 4)", |c| c.gains.kappa[0];
    "OBS_KAP_THE", 0.0, 1e3, "observer kappa_2 (theta), 1/s (Table 4)", |c| c.gains.kappa[1];
    "OBS_KAP_PSI", 0.0, 1e3, "observer kappa_3 (psi), 1/s (Table 4)", |c| c.gains.kappa[2];
    "OBS_KAP_Z", 0.0, 1e3, "observer kappa_4 (z), 1/s (Table 4)", |c| c.gains.kappa[3];
    "OBS_KAP_X", 0.0, 1e3, "observer kappa_5 (x), 1/s (Table 4)", |c| c.gains.kappa[4];
    "OBS_KAP_Y", 0.0, 1e3, "observer kappa_6 (y), 1/s (Table 4)", |c| c.gains.kappa[5];
    "OBS_KAP_Q1", 0.0, 1e3, "observer kappa_71 (q1), 1/s (Table 4)", |c| c.gains.kappa_arm[0];
    "OBS_KAP_Q2", 0.0, 1e3, "observer kappa_72 (q2), 1/s (Table 4)", |c| c.gains.kappa_arm[1];
    "VC_TILT_MAX", 0.02, 1.2, "max commanded tilt, rad (ours)", |c| c.gains.tilt_max;
    "VC_FILT_W", 0.5, 200.0, "attitude command filter omega, rad/s (ours)", |c| c.gains.filter_omega;
    "VC_FILT_Z", 0.3, 3.0, "attitude command filter damping (ours)", |c| c.gains.filter_zeta;
    "FIS_LOWER", 0.01, 1.0, "lower-MF scale of (46) (paper: 0.8)", |c| c.gains.lower_scale;
    "FIS_LOWER_STD", 0.05, 1.0, "lower/upper MF std of pt2fasmc-usd (ours)", |c| c.gains.lower_std_ratio;
    "CSMC_K_PHI", 0.0, 500.0, "csmc switching gain (phi), Theorem 1 (ours)", |c| c.gains.csmc_k[0];
    "CSMC_K_THE", 0.0, 500.0, "csmc switching gain (theta), Theorem 1 (ours)", |c| c.gains.csmc_k[1];
    "CSMC_K_PSI", 0.0, 500.0, "csmc switching gain (psi), Theorem 1 (ours)", |c| c.gains.csmc_k[2];
    "CSMC_K_Z", 0.0, 100.0, "csmc switching gain (z), Theorem 1 (ours)", |c| c.gains.csmc_k[3];
    "CSMC_K_X", 0.0, 100.0, "csmc switching gain (x), Theorem 1 (ours)", |c| c.gains.csmc_k[4];
    "CSMC_K_Y", 0.0, 100.0, "csmc switching gain (y), Theorem 1 (ours)", |c| c.gains.csmc_k[5];
    "CSMC_K_Q1", 0.0, 500.0, "csmc switching gain (q1), Theorem 1 (ours)", |c| c.gains.csmc_k_arm[0];
    "CSMC_K_Q2", 0.0, 500.0, "csmc switching gain (q2), Theorem 1 (ours)", |c| c.gains.csmc_k_arm[1];
    "CSMC_BL_Q1", 1e-4, 10.0, "csmc boundary layer (q1), rad/s (ours)", |c| c.gains.csmc_boundary_arm[0];
    "CSMC_BL_Q2", 1e-4, 10.0, "csmc boundary layer (q2), rad/s (ours)", |c| c.gains.csmc_boundary_arm[1];
    "ADA_LEAK", 0.0, 10.0, "adaptation leakage (sigma-mod), 1/s (ours)", |c| c.gains.leak;
    "ADA_ANTIWINDUP", 0.0, 1.0, "no adaptation while saturated: 1 on (ours)", |c| c.gains.anti_windup;
    "ADA_REACH", 0.0, 1.0, "adapt after first entering layer: 1 on (ours)", |c| c.gains.reach_first;
    "FIS_DIV", 1.0, 9.0, "multi-rate: fuzzy systems in N staggered groups, 1 = off (ours)", |c| c.gains.fis_div;
    "VB_N_ATT", 0.0, 3.2, "stated attitude noise std after the estimator, rad (ours)", |c| c.bounds.noise.attitude;
    "VB_N_RATE", 0.0, 100.0, "stated body-rate noise std, rad/s (ours)", |c| c.bounds.noise.attitude_rate;
    "VB_N_POS", 0.0, 100.0, "stated position noise std, m (ours)", |c| c.bounds.noise.position;
    "VB_N_VEL", 0.0, 100.0, "stated velocity noise std, m/s (ours)", |c| c.bounds.noise.velocity;
    "VB_N_Q", 0.0, 3.2, "stated joint-angle noise std, rad (ours)", |c| c.bounds.noise.joint;
    "VB_N_QD", 0.0, 100.0, "stated joint-rate noise std, rad/s (ours)", |c| c.bounds.noise.joint_rate;
    "VB_TAU_UP", 0.0, 10.0, "stated rotor spin-up lag time constant, s (ours)", |c| c.bounds.rotor_tau_up_s;
    "VB_TAU_DOWN", 0.0, 10.0, "stated rotor spin-down lag time constant, s (ours)", |c| c.bounds.rotor_tau_down_s;
    "VB_TAU_ARM", 0.0, 10.0, "stated arm actuator lag time constant, s (ours)", |c| c.bounds.arm_tau_s;
    "VB_DELAY", 0.0, 1.0, "stated transport delay, s (ours)", |c| c.bounds.delay_s;
    "VB_LAG_RATE", 0.0, 1.0, "stated body-rate filter group delay, s (ours)", |c| c.bounds.rate_lag_s;
    "VB_LAG_QD", 0.0, 1.0, "stated joint-rate filter group delay, s (ours)", |c| c.bounds.joint_rate_lag_s;
    "VB_DELAY_U", 0.0, 0.03, "delay budget: unstated extra delay every loop tolerates, s (ours)", |c| c.bounds.delay_uncertainty_s;
    "FDI_ON", 0.0, 1.0, "rotor monitor decides and reconfigures: 1 on, 0 off (ours)", |c| c.fdi.enable;
    "FDI_KAPPA", 1.0, 1e3, "rotor monitor residual observer gain, 1/s (ours)", |c| c.fdi.kappa;
    "FDI_COS_MIN", 0.5, 1.0, "rotor monitor least cosine to a rotor column (ours)", |c| c.fdi.cos_min;
    "FDI_LOSS_MIN", 0.05, 1.0, "rotor monitor least lost force fraction (ours)", |c| c.fdi.loss_min;
    "FDI_PERSIST", 0.0, 1.0, "rotor monitor persistence, s (ours)", |c| c.fdi.persist_s;
    "FDI_BASE_T", 0.01, 100.0, "rotor monitor residual baseline time constant, s (ours)", |c| c.fdi.baseline_s;
}

impl ControllerConfig {
    /// The parameter table entry of `name`.
    pub fn spec(name: &str) -> Option<&'static ParamSpec> {
        PARAMS.iter().find(|p| p.name == name)
    }

    /// The current value of parameter `name`, or `None` for an unknown name.
    pub fn get_param(&self, name: &str) -> Option<f32> {
        if name == SWITCHING_PARAM {
            return Some(match self.gains.switching {
                Switching::Sign => 0.0,
                Switching::Saturation => 1.0,
            });
        }
        let mut copy = *self;
        slot(&mut copy, name).map(|v| *v)
    }

    /// Sets parameter `name` to `value` after checking finiteness, its range and the relations
    /// with other parameters. On error nothing changes.
    pub fn set_param(&mut self, name: &str, value: f32) -> Result<(), ParamError> {
        let spec = Self::spec(name).ok_or(ParamError::UnknownName)?;
        if !value.is_finite() {
            return Err(ParamError::NotFinite { name: spec.name });
        }
        if value < spec.min || value > spec.max {
            return Err(ParamError::OutOfRange {
                name: spec.name,
                value,
                min: spec.min,
                max: spec.max,
            });
        }
        let mut next = *self;
        if name == SWITCHING_PARAM {
            next.gains.switching = if value >= 0.5 {
                Switching::Saturation
            } else {
                Switching::Sign
            };
        } else if let Some(v) = slot(&mut next, name) {
            *v = value;
        } else {
            return Err(ParamError::UnknownName);
        }
        next.check_relations()?;
        *self = next;
        Ok(())
    }

    /// Checks every parameter against its range and the relations between parameters.
    pub fn validate(&self) -> Result<(), ParamError> {
        for spec in PARAMS {
            let v = self.get_param(spec.name).unwrap_or(f32::NAN);
            if !v.is_finite() {
                return Err(ParamError::NotFinite { name: spec.name });
            }
            if v < spec.min || v > spec.max {
                return Err(ParamError::OutOfRange {
                    name: spec.name,
                    value: v,
                    min: spec.min,
                    max: spec.max,
                });
            }
        }
        // Table 4's eta are not in the parameter table (not used by any law); still refuse
        // garbage there.
        if !self.gains.eta.iter().all(|v| v.is_finite()) || !self.gains.eta_arm.is_finite() {
            return Err(ParamError::Inconsistent {
                name: "SMC_ETA",
                reason: "eta must be finite",
            });
        }
        self.check_relations()
    }

    fn check_relations(&self) -> Result<(), ParamError> {
        let g = &self.gains;
        if g.rho_min >= g.rho_max {
            return Err(ParamError::Inconsistent {
                name: "ADA_RHO_MIN",
                reason: "must be below ADA_RHO_MAX",
            });
        }
        if g.fis_div != libm::roundf(g.fis_div) {
            return Err(ParamError::Inconsistent {
                name: "FIS_DIV",
                reason: "must be a whole number of groups",
            });
        }
        Ok(())
    }
}

/// Settings of the rotor monitor ([`crate::fault::rotor_monitor`]; parameters `FDI_*`, all ours). Kept
/// here with the other configuration so that `params` depends on no controller module.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorMonitorConfig {
    /// `>= 0.5`: the monitor decides and reconfigures; below, it only computes its residuals.
    pub enable: f32,
    /// Residual observer gain `k`, 1/s.
    pub kappa: f32,
    /// Least cosine `c_min` between the residual and a rotor's column.
    pub cos_min: f32,
    /// Least lost fraction `l_min` of the rotor's modelled force.
    pub loss_min: f32,
    /// Persistence `t_p`, s.
    pub persist_s: f32,
    /// Baseline time constant `T_b`, s.
    pub baseline_s: f32,
}

impl Default for RotorMonitorConfig {
    /// On; `k = 50 1/s` (20 ms, a sixth of the attitude observer's 120: slower, so the
    /// residual is smooth, still well inside PX4's 100 ms window); `c_min = 0.95` (above the
    /// 0.87 a channel fault can reach); `l_min = 0.4` ("failed or badly degraded": a rotor at
    /// half its force is found, with an estimate near 0.5);
    /// `t_p = 20 ms`; `T_b = 2 s`.
    fn default() -> Self {
        RotorMonitorConfig {
            enable: 1.0,
            kappa: 50.0,
            cos_min: 0.95,
            loss_min: 0.4,
            persist_s: 0.02,
            baseline_s: 2.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_3_and_4() {
        let c = ControllerConfig::default();
        assert_eq!(c.physical.m, 3.2);
        assert_eq!(c.physical.c_v, 0.06);
        assert_eq!(c.gains.lambda_arm, [0.8, 0.1]);
        assert_eq!(c.gains.k_arm, [20.0, 20.0]);
        assert_eq!(c.gains.kappa, [120.0; 6]);
        assert_eq!(c.gains.a_b, [150.0; 4]);
        c.validate().unwrap();
    }

    #[test]
    fn names_fit_mavlink_and_are_unique() {
        for (i, p) in PARAMS.iter().enumerate() {
            assert!(p.name.len() <= 16, "{} too long", p.name);
            assert!(p.min <= p.max, "{}", p.name);
            assert!(
                PARAMS[i + 1..].iter().all(|q| q.name != p.name),
                "{} twice",
                p.name
            );
            // every name round-trips through get/set with its current value
            let mut c = ControllerConfig::default();
            let v = c.get_param(p.name).unwrap();
            assert!(
                v >= p.min && v <= p.max,
                "default of {} out of its range",
                p.name
            );
            c.set_param(p.name, v).unwrap();
        }
    }

    #[test]
    fn set_param_refuses_bad_values_and_changes_nothing() {
        let mut c = ControllerConfig::default();
        assert_eq!(c.set_param("NOPE", 1.0), Err(ParamError::UnknownName));
        assert!(matches!(
            c.set_param("SMC_LAM_X", f32::NAN),
            Err(ParamError::NotFinite { .. })
        ));
        assert!(matches!(
            c.set_param("SMC_LAM_X", -1.0),
            Err(ParamError::OutOfRange { .. })
        ));
        assert_eq!(c, ControllerConfig::default());
        c.set_param("ADA_RHO_MAX", 1.0).unwrap();
        let before = c;
        assert!(matches!(
            c.set_param("ADA_RHO_MIN", 1.0),
            Err(ParamError::Inconsistent { .. })
        ));
        assert_eq!(c, before);
        c.set_param("SMC_LAM_X", 2.5).unwrap();
        assert_eq!(c.gains.lambda[4], 2.5);
        assert_eq!(c.get_param("SMC_LAM_X"), Some(2.5));
        assert!(matches!(
            c.set_param("FIS_DIV", 2.5),
            Err(ParamError::Inconsistent {
                name: "FIS_DIV",
                ..
            })
        ));
        assert!(matches!(
            c.set_param("FIS_DIV", 10.0),
            Err(ParamError::OutOfRange { .. })
        ));
        c.set_param("FIS_DIV", 4.0).unwrap();
        assert_eq!(c.gains.fis_div, 4.0);
        c.set_param(SWITCHING_PARAM, 0.0).unwrap();
        assert_eq!(c.gains.switching, Switching::Sign);
    }
}
