//! The loop design from the vehicle's stated bounds (ours; the paper designs for the ideal
//! vehicle: exact measurements, instant actuators, no delay).
//!
//! Input: Table 4's gains plus our documented choices ([`Gains`]) and the vehicle's stated
//! bounds ([`VehicleBounds`]): the standard deviation of the white noise on each measured
//! signal *as the controller receives it* (after the estimator and filters; per sample at the
//! control rate), the first-order lag time constants of the rotors and of the arm joints,
//! and the transport delay. Output ([`Design`]): the boundary layers, the observer bandwidths,
//! the adaptation dead zones and the input-gain laws' filter coefficients the laws use. Every
//! rule below reduces to today's value when its bound is zero, so the ideal vehicle (every
//! bound 0, the default) keeps Table 4 plus our choices bit for bit.
//!
//! For channel `m` with slope `lambda`, switching gain `k`, `eta` of Theorem 1, boundary layer
//! `phi`, observer gain `kappa`, noise `sigma_e` on the error and `sigma_e_dot` on its rate:
//!
//! 1. Surface noise: `sigma_s = sqrt(sigma_e_dot^2 + lambda^2 sigma_e^2)` (independent
//!    noises). For roll and pitch the error also carries the noise of the reference the x/y
//!    loops command through the command filter (rule 6).
//! 2. Loop corner from the lag `tau` and delay `T`: a loop `s_dot = -omega_c s` behind a lag
//!    and a delay has the open loop `omega_c e^(-sT) / (s (1 + s tau))`, phase margin
//!    `pi/2 - atan(omega_c tau) - omega_c T`. 45 degrees (MIL-F-9490D, SAE AS94900) gives the
//!    corner `omega_max` solving `atan(omega tau) + omega T = pi/4` (`1/tau` without delay,
//!    `pi/(4T)` without lag, infinite for neither). `tau` is the slower rotor constant
//!    (spin-down) for the six channels and the arm actuator's for the joints; `T` is the
//!    transport delay plus the group delay of the estimator's filter on the rate the loop reads
//!    (`rate_lag_s` for roll, pitch, yaw; `joint_rate_lag_s` for the joints; a first-order
//!    filter's group delay below its corner is `1/(2 pi f_c)`, counted as delay). The
//!    position and velocity estimates' lag is not stated (none for z, x, y).
//! 3. Boundary layer: `phi' = max(phi, Q sigma_s, k / omega_max)`: the layer holds the noise
//!    at `Q = 3` sigma (99.7 % of Gaussian samples), and the in-layer loop `k/phi'` stays at or
//!    below the corner. The reaching condition of Theorem 1 (`k >= D + eta` outside the layer)
//!    does not involve `phi`: it is kept as it was; inside, the precision is `phi'/lambda`.
//! 4. Observer: `kappa' = min(kappa, S (k - eta) / (Q sigma_v))`. The observer's
//!    estimate is `kappa` times the high-passed rate noise `sigma_v` (`alpha_hat_n = kappa n
//!    s/(s + kappa)`, white noise well above `kappa`), so at `Q` sigma its noise is
//!    `Q kappa sigma_v`. With the observer the reaching condition reads `k >= |alpha_tilde| +
//!    eta`; we give the noise part the share `S = 1/2` of that budget (the other half to the
//!    observer's lag on a changing disturbance). The lag does not bound `kappa` (an earlier
//!    rule `kappa' <= omega_max` did, and measured worse): the observer is not an integrator
//!    loop behind the actuator. The observers of `U1..U4` read the command (rule 10): the
//!    classical disturbance observer with the nominal plant `P_n` and the filter
//!    `Q = kappa/(s + kappa)`, robustly stable against the multiplicative actuator error
//!    `Delta = e^(-sT)/(1 + s tau) - 1` when `sup |Delta Q| < 1` (small gain; e.g. Sariyildiz
//!    and Ohnishi, *Stability and robustness of disturbance-observer-based motion control
//!    systems*, IEEE TIE 2015): 0.78 at `kappa = 120` with 25 ms and 1 ms (test
//!    `observer_meets_small_gain_on_the_stated_actuators`); within the observer's bandwidth
//!    it compensates the lag.
//! 5. Dead zone of every adaptive law: `s0 = max(dead_zone phi', Q sigma_s)`, used as Slotine
//!    and Li's `s_delta = s - s0 sat(s/s0)` (continuous; zero inside `|s| < s0`).
//! 6. Reference noise of the attitude loops: the x/y laws command
//!    `v = lambda e_dot - alpha_hat + k s/phi' + ...`, whose noise is
//!    `sigma_v_cmd = sqrt(((lambda + kappa' + k/phi') sigma_vel)^2 + (lambda k/phi' sigma_pos)^2)`
//!    (`kappa'` only where the observer runs); divided by `g` it is the noise `sigma_r` of the
//!    attitude command, and the critically damped command filter (`omega_f`, `zeta`) passes
//!    `sigma_r sqrt(dt omega_f / (4 zeta))` to `phi_d` and
//!    `sigma_r sqrt(dt omega_f^3 / (4 zeta))` to `phi_d_dot` (the integrals of `|H|^2` of the
//!    filter and of its derivative over white noise of two-sided density `sigma_r^2 dt`).
//! 7. Input-gain laws (the ratios `vartheta_m`, the arm's `B_hat_ij`): they move with the
//!    product `s_delta * (g U)` (`s_delta * tau` for the arm), and the feedback puts the
//!    surface noise into the command with the gain `c = lambda + kappa' + k/phi'` (rate noise
//!    into `v`), so white noise alone gives the product the mean `c sigma_s^2`: the estimate
//!    walks to a bound. Both factors are passed through the same first-order low-pass
//!    `y += a (x - y)`; for white noise the mean of the filtered product is `c sigma_s^2 a/(2 -
//!    a) <= c sigma_s^2 a/2`, while a fault (a persistent mismatch) passes unchanged. We ask
//!    that bias to stay below the share `E = 0.1` of the product a fault gives at the edge of
//!    the dead zone with the full switching authority (`s0 k`):
//!    `a = min(1, 2 E s0 k / (c sigma_s^2))`. Zero noise: `a = 1`, no filter.
//!
//! 8. Cascade: the horizontal loops x, y command the attitude loops (their `U5, U6` become
//!    `phi_d, theta_d` through (22)). When rule 3 slows the attitude loops' in-layer pole
//!    `k/phi` by the factor `c = min_j(min(k_j/phi_j, omega_max) / (k_j/phi_j))` (roll, pitch;
//!    the lag part of rule 3), the horizontal loops are slowed by the same factor,
//!    `phi'_x = max(rule 3, phi_x / c)`: the design keeps its own separation of the outer from
//!    the inner loop (cascade practice: PX4's position, attitude and rate loops each a step
//!    slower than the one they drive; Astrom and Murray, *Feedback Systems*, 12.4). `c = 1`
//!    without lag, and for Table 4's gains at the stated vehicle (`k/phi = 20` below the
//!    corner), so only `csmc`'s Theorem-1 gains (`k/phi` up to 940 1/s) are moved.
//!
//! 9. Input-gain laws under a stated lag (issue 18; [`crate::control::lag_surface`]): where
//!    the stated actuators are not instant, every adaptive law of the fuzzy variants on the
//!    surfaces of `U1..U4` and the joints reads `s_hat = s - s_L` instead of `s`, with `s_L`
//!    the response of the surface dynamics to the known lag error `g_hat (U - U_a)` (the arm:
//!    `B_hat (tau - tau_a)`) minus the part the observer estimates (its low-pass at `kappa`).
//!    `s_hat` obeys the ideal vehicle's surface dynamics, so (71)'s derivation holds and the
//!    lag error is not learnt as a loss of gain; a fault enters `s_hat` as before. No new
//!    gain: `k`, `phi'`, `kappa'`, `g_hat`, `B_hat` are the laws' own. Instant actuators:
//!    `s_L = 0`, not run (bit for bit). `U5, U6` have no actuator of their own: unchanged.
//! 10. Observer inputs (issue 18, every variant with an observer): the observers of
//!     `U1..U4` read the command (rule 4: the classical disturbance observer, which compensates
//!     the rotors' lag within its bandwidth), the arm's the modelled applied torque. **Chosen
//!     by measurement, not derived** (docs/paper-mapping.md): with the estimator in the loop
//!     the arm's observer on the command oscillates and shakes the body (csmc-dob on
//!     `scenario2-mocap`, RMS over 1-5 s: `s_q1` 0.37 rad/s on the command, 0.013 on the
//!     applied torque; `s_theta` 0.90 and 0.24), although the small-gain bound of rule 4
//!     holds there (0.66 with the 20 Hz joint-rate filter at `kappa' = 85`); with the
//!     rotors' observers on the applied input the fuzzy variants' loop is poorly damped on
//!     the real actuators (x ISE after 5 s 0.032 against 3.5e-5). Instant actuators: applied =
//!     command (bit for bit).
//!
//! 11. The delay budget (issue 18): the vehicle bounds state `T_u`
//!     ([`VehicleBounds::delay_uncertainty_s`]), an extra transport delay nobody models that
//!     every loop must tolerate (a margin, not a model: the actuator model and rule 9 do not
//!     see it). With `T_u > 0`:
//!     (a) rule 2's corner is taken at the delay `T + T_u` (and rule 3's layer and rule 8's
//!     cascade follow it);
//!     (b) the observers: `kappa'` is also at most the largest `kappa` for which the loop with
//!     the observer stays robustly stable against the actuator error with the budget, by the
//!     small-gain test on the whole loop (not on `Q` alone, as rule 4 checked). The channel
//!     `e_ddot = -(U_a - U)` with the law's linear part `U = C x + alpha_hat`,
//!     `C(s) = lambda s + (k/phi')(s + lambda)` and the observer
//!     `alpha_hat = Q (s^2 x - M U)`, `Q = kappa/(s + kappa)`, has at the plant input the
//!     complementary sensitivity `T_i = (C + Q s^2) M / (s^2 + C M)`, and is stable for every
//!     multiplicative actuator error with `sup_w |Delta T_i| < 1` (Zhou, Doyle and Glover,
//!     *Robust and Optimal Control*, 1996, thm 8.5). The observers of `U1..U4` read the
//!     command (`M = 1`): `Delta = e^(-s(T + T_u))/(1 + s tau) - 1`, with rule 2's `T` and
//!     `tau`; the arm's reads the model of the stated actuator (`M = e^(-sT)/(1 + s tau_arm)`,
//!     rule 10), so only the unmodelled part is `Delta = e^(-s(T_u + T_qd)) - 1` (the joint-rate
//!     filter's group delay `T_qd` is not in the model either). `kappa'` is found by bisection
//!     on `[0, kappa']`, `sup` on a log grid 0.1..1e4 rad/s. Rule 4's `sup |Delta Q|` misses
//!     the sliding loop's part: at Table 4's `kappa = 120` with 25 ms and 1 ms it is 0.78,
//!     while `sup |Delta T_i|` is 0.91 and the linear loop's delay margin only 2.2 ms
//!     (docs/results.md, "Delay budget"). `U5, U6` have no actuator of their own: unchanged.
//!     (c) the adaptive laws of the fuzzy variants on `U1..U4` and the joints: an unstated
//!     delay `d <= T_u` puts the error `l_u = g_hat (U(t) - U(t - d))` into `s_hat` (rule 9
//!     does not know it), `|l_u| <= m = max_{d <= T_u} |g_hat (U(t) - U(t - d))|` over the
//!     commands of the last `T_u` (for a smooth command `g_hat T_u |U_dot|`), and through the
//!     in-layer surface dynamics `s_dot = -(k/phi') s + l_u` its part of `s_hat` is at most
//!     `y` with `y_dot = -(k/phi') y + m` (the arm: `|(B_hat (tau(t) - tau(t - d)))_i|`;
//!     [`crate::control::lag_surface::DelayBound`]). The laws' dead zone is `max(s0, y)`
//!     (Ioannou and Sun, *Robust Adaptive Control*, 8.5: a dead zone for unmodelled dynamics
//!     with a bound that moves with a measured signal), so they do not learn the unstated
//!     delay as a loss of gain; a steady fault (`U` steady) still enters (rule 5's `s0`
//!     again). No new gain: `k`, `phi'`, `g_hat`, `B_hat` are the laws' own.
//!     `T_u = 0`: none of this runs (bit for bit).
//!
//! Every quantity is computed in `f32` from the stated bounds; nothing here was fitted to a
//! simulated outcome (rule 10's choice of input is the exception, stated there). Derivation
//! and numbers: `docs/paper-mapping.md`, "Loop design".

use crate::params::Gains;
pub use crate::params::{SensorNoise, VehicleBounds};

/// **Ours** (`CHOICE`): the noise quantile every noise bound is taken at: 3 sigma, 99.7 % of
/// the samples of Gaussian noise (Ioannou and Sun's dead zone needs a bound; Gaussian noise
/// has none, so a quantile is stated).
pub const NOISE_QUANTILE: f32 = 3.0;
/// **Ours** (`CHOICE`): the phase margin every loop is designed for, rad: 45 degrees,
/// MIL-F-9490D / SAE AS94900.
pub const PHASE_MARGIN: f32 = core::f32::consts::FRAC_PI_4;
/// **Ours** (`CHOICE`): the share of Theorem 3's reaching budget `k - eta` given to the
/// observer's noise (the rest to its lag on a changing disturbance).
pub const OBSERVER_NOISE_SHARE: f32 = 0.5;
/// **Ours** (`CHOICE`): the largest noise bias of an input-gain law, as a share of the
/// product a fault gives at the edge of the dead zone with the full switching authority.
pub const GAIN_LAW_BIAS_SHARE: f32 = 0.1;

/// The switching gains and arm layers of one variant (Table 4's or Theorem 1's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopGains {
    /// `k` of the six channels.
    pub k: [f32; 6],
    /// `k_13` of the arm.
    pub k_arm: [f32; 2],
    /// The arm's boundary layers before the design.
    pub boundary_arm: [f32; 2],
    /// Whether the variant runs the observer (88)-(89): without it the observer gains do not
    /// enter the command noise (rules 6, 7).
    pub observer: bool,
}

/// The designed values the laws use. Index order: the six channels `phi..y`, then `q1, q2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Design {
    /// Boundary layers `phi'` of the six channels (rule 3).
    pub boundary: [f32; 6],
    /// Boundary layers of the arm (rule 3).
    pub boundary_arm: [f32; 2],
    /// Observer gains `kappa'` of the six channels (rule 4).
    pub kappa: [f32; 6],
    /// Observer gains of the arm (rule 4).
    pub kappa_arm: [f32; 2],
    /// Dead zones `s0` of every adaptive law, units of `s` (rule 5).
    pub dead_zone: [f32; 8],
    /// Filter coefficient `a` in `(0, 1]` of the input-gain laws (rule 7); 1 = no filter.
    pub gain_filter: [f32; 8],
    /// The surface noise `sigma_s` (rule 1, with rule 6 for roll and pitch).
    pub sigma_s: [f32; 8],
    /// The loop corner `omega_max` (rule 2), 1/s; infinite without lag and delay.
    pub corner: [f32; 8],
    /// The control period the design was made for, s.
    pub dt: f32,
    /// The delay budget `T_u` the laws' moving dead zone is sized from (rule 11c), s; 0 = none.
    pub delay_budget: f32,
}

/// The corner `omega` solving `atan(omega tau) + omega T = PHASE_MARGIN` (rule 2); infinite
/// when `tau = T = 0`. Bisection: the left side grows monotonically in `omega`.
pub fn loop_corner(tau: f32, delay: f32) -> f32 {
    let (tau, delay) = (tau.max(0.0), delay.max(0.0));
    if tau == 0.0 && delay == 0.0 {
        return f32::INFINITY;
    }
    if tau == 0.0 {
        return PHASE_MARGIN / delay;
    }
    // atan(omega tau) reaches pi/4 at omega = 1/tau; the root is below both bounds
    let mut hi = 1.0 / tau;
    if delay > 0.0 {
        hi = hi.min(PHASE_MARGIN / delay);
    }
    if delay == 0.0 {
        return hi;
    }
    let mut lo = 0.0f32;
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        if libm::atanf(mid * tau) + mid * delay > PHASE_MARGIN {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

/// The actuator error a loop's observer must tolerate (rule 11b).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopActuator {
    /// Lag of the actuator error, s (`M = 1`: the stated lag; `M` = the model: none).
    pub tau: f32,
    /// Delay of the actuator error, s.
    pub delay: f32,
    /// The observer's model `M` of the actuator: its lag, s.
    pub model_tau: f32,
    /// The observer's model `M`: its delay, s.
    pub model_delay: f32,
    /// `true`: the observer reads the model `M` and `Delta = e^(-s delay) - 1` is what the
    /// model misses; `false`: `M = 1` and `Delta = e^(-s delay)/(1 + s tau) - 1`.
    pub model_exact: bool,
}

/// Complex product and quotient on `(re, im)` pairs (the core has no complex type; only
/// rule 11b's frequency sweep needs one).
fn cmul(a: (f32, f32), b: (f32, f32)) -> (f32, f32) {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}
fn cdiv(a: (f32, f32), b: (f32, f32)) -> (f32, f32) {
    let d = b.0 * b.0 + b.1 * b.1;
    if d > 0.0 {
        ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
    } else {
        (f32::INFINITY, 0.0)
    }
}
fn cabs(a: (f32, f32)) -> f32 {
    hypot(a.0, a.1)
}
/// `e^(-j w t) / (1 + j w tau)`.
fn lag_delay(w: f32, tau: f32, t: f32) -> (f32, f32) {
    cdiv((libm::cosf(w * t), -libm::sinf(w * t)), (1.0, w * tau))
}

/// `sup_w |Delta(jw) T_i(jw)|` of rule 11b for observer gain `kappa`, slope `lambda`,
/// in-layer gain `kp = k/phi'` and the actuator error `a`, on a log grid of 0.1..1e4 rad/s
/// (40 points a decade).
pub fn loop_small_gain(kappa: f32, lambda: f32, kp: f32, a: &LoopActuator) -> f32 {
    let mut m = 0.0f32;
    for n in 0..=200 {
        let w = libm::powf(10.0, -1.0 + 5.0 * n as f32 / 200.0);
        let s2 = (-w * w, 0.0);
        // C = lambda s + kp (s + lambda)
        let c = (kp * lambda, (lambda + kp) * w);
        let q = cdiv((kappa, 0.0), (kappa, w));
        let (mm, delta) = if a.model_exact {
            let d = lag_delay(w, 0.0, a.delay);
            (lag_delay(w, a.model_tau, a.model_delay), (d.0 - 1.0, d.1))
        } else {
            let d = lag_delay(w, a.tau, a.delay);
            ((1.0, 0.0), (d.0 - 1.0, d.1))
        };
        let qs2 = cmul(q, s2);
        let num = cmul((c.0 + qs2.0, c.1 + qs2.1), mm);
        let cm = cmul(c, mm);
        let ti = cdiv(num, (s2.0 + cm.0, s2.1 + cm.1));
        let v = cabs(cmul(delta, ti));
        if v.is_finite() {
            m = m.max(v);
        } else {
            return f32::INFINITY;
        }
    }
    m
}

/// The largest `kappa` in `[0, kappa_max]` with `loop_small_gain < 1` (rule 11b), by
/// bisection (32 halvings); `kappa_max` when it already holds there, 0 when it fails for
/// every `kappa` tried.
pub fn observer_bound(kappa_max: f32, lambda: f32, kp: f32, a: &LoopActuator) -> f32 {
    if loop_small_gain(kappa_max, lambda, kp, a) < 1.0 {
        return kappa_max;
    }
    let (mut lo, mut hi) = (0.0f32, kappa_max);
    for _ in 0..32 {
        let mid = 0.5 * (lo + hi);
        if loop_small_gain(mid, lambda, kp, a) < 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

fn hypot(a: f32, b: f32) -> f32 {
    libm::sqrtf(a * a + b * b)
}

/// The loop design for the vehicle `b` (module doc, rules 1-7), for gains `g`, the variant's
/// switching gains and arm layers `lg`, gravity `grav` (m/s^2) and control period `dt`. With
/// `b` ideal every value is today's: `boundary`, `kappa` as in `g`, `dead_zone = dead_zone
/// phi`, `gain_filter = 1`.
pub fn design(g: &Gains, b: &VehicleBounds, lg: &LoopGains, grav: f32, dt: f32) -> Design {
    let n = &b.noise;
    let q = NOISE_QUANTILE;
    // rule 2: the slower rotor constant (spin-down), the delay plus the group delay of the
    // filter on the rate each loop reads
    let rotor_tau = b.rotor_tau_up_s.max(b.rotor_tau_down_s);
    // rule 11a: the corners hold the delay budget as well
    let t_u = b.delay_uncertainty_s.max(0.0);
    let delay_att = b.delay_s + b.rate_lag_s + t_u;
    let delay_ch = b.delay_s + t_u;
    let delay_arm = b.delay_s + b.joint_rate_lag_s + t_u;
    let corner_att = loop_corner(rotor_tau, delay_att);
    let corner_ch = loop_corner(rotor_tau, delay_ch);
    let corner_arm = loop_corner(b.arm_tau_s, delay_arm);
    let mut d = Design {
        boundary: g.boundary,
        boundary_arm: lg.boundary_arm,
        kappa: g.kappa,
        kappa_arm: g.kappa_arm,
        dead_zone: [0.0; 8],
        gain_filter: [1.0; 8],
        sigma_s: [0.0; 8],
        corner: [
            corner_att, corner_att, corner_att, corner_ch, corner_ch, corner_ch, corner_arm,
            corner_arm,
        ],
        dt,
        delay_budget: t_u,
    };
    // per index: (noise on e, noise on e_dot, noise of the measured rate the observer reads)
    let mut sig: [(f32, f32, f32); 8] = [
        (n.attitude, n.attitude_rate, n.attitude_rate),
        (n.attitude, n.attitude_rate, n.attitude_rate),
        (n.attitude, n.attitude_rate, n.attitude_rate),
        (n.position, n.velocity, n.velocity),
        (n.position, n.velocity, n.velocity),
        (n.position, n.velocity, n.velocity),
        (n.joint, n.joint_rate, n.joint_rate),
        (n.joint, n.joint_rate, n.joint_rate),
    ];
    let lambda = |i: usize| {
        if i < 6 {
            g.lambda[i]
        } else {
            g.lambda_arm[i - 6]
        }
    };
    let k_of = |i: usize| if i < 6 { lg.k[i] } else { lg.k_arm[i - 6] };
    let eta_of = |i: usize| if i < 6 { g.eta[i] } else { g.eta_arm };
    // the outer loops first (z, x, y), then the reference noise of roll and pitch, then the
    // rest
    let mut v_cmd_noise = 0.0f32;
    // rule 8: how much rule 3 slows the attitude loops the horizontal loops command (the lag
    // part; 1 = not at all)
    let mut cascade = 1.0f32;
    for j in [0usize, 1] {
        let (k, phi0) = (lg.k[j], g.boundary[j]);
        if k > 0.0 && phi0 > 0.0 {
            let w0 = k / phi0;
            let w = w0.min(corner_att);
            cascade = cascade.min(w / w0);
        }
    }
    for i in [3usize, 4, 5, 0, 1, 2, 6, 7] {
        // `& 7` (a no-op here) lets the compiler see every index below 8: no bounds check,
        // no panic path on the flight computer (benches/mcu's panic check)
        let i = i & 7;
        if i == 0 {
            // rule 6: roll and pitch carry the noise of the attitude command of x/y
            let wf = g.filter_omega.min(0.5 / dt);
            let zeta = g.filter_zeta;
            let sr = v_cmd_noise / grav;
            let s_ref = sr * libm::sqrtf(dt * wf / (4.0 * zeta));
            let s_ref_dot = sr * libm::sqrtf(dt * wf * wf * wf / (4.0 * zeta));
            for j in [0usize, 1] {
                sig[j].0 = hypot(sig[j].0, s_ref);
                sig[j].1 = hypot(sig[j].1, s_ref_dot);
            }
        }
        let (se, sed, sv) = sig[i];
        let lam = lambda(i);
        let k = k_of(i);
        let sigma_s = hypot(sed, lam * se);
        d.sigma_s[i] = sigma_s;
        let corner = d.corner[i];
        // rule 3
        let phi0 = if i < 6 {
            g.boundary[i]
        } else {
            lg.boundary_arm[i - 6]
        };
        let mut phi = phi0.max(q * sigma_s).max(k / corner);
        if i == 4 || i == 5 {
            // rule 8: the horizontal loops keep their separation from the attitude loops
            phi = phi.max(phi0 / cascade);
        }
        // rule 4
        let kap0 = if i < 6 {
            g.kappa[i]
        } else {
            g.kappa_arm[i - 6]
        };
        let mut kap = kap0;
        if sv > 0.0 {
            kap = kap.min(OBSERVER_NOISE_SHARE * (k - eta_of(i)).max(0.0) / (q * sv));
        }
        // rule 11b: the whole loop robustly stable against the actuator error with the budget
        if t_u > 0.0 && i != 4 && i != 5 && phi > 0.0 {
            let act = if i < 6 {
                let delay = if i < 3 { delay_att } else { delay_ch };
                LoopActuator {
                    tau: rotor_tau,
                    delay,
                    model_tau: 0.0,
                    model_delay: 0.0,
                    model_exact: false,
                }
            } else {
                LoopActuator {
                    tau: b.arm_tau_s,
                    delay: t_u + b.joint_rate_lag_s,
                    model_tau: b.arm_tau_s,
                    model_delay: b.delay_s,
                    model_exact: true,
                }
            };
            kap = kap.min(observer_bound(kap, lam, k / phi, &act));
        }
        // rule 5
        let s0 = (g.dead_zone * phi).max(q * sigma_s);
        // rule 7 (the observer's noise only where it runs)
        let kap_used = if lg.observer { kap } else { 0.0 };
        let c = lam + kap_used + if phi > 0.0 { k / phi } else { 0.0 };
        let var = c * sigma_s * sigma_s;
        let a = if var > 0.0 {
            (2.0 * GAIN_LAW_BIAS_SHARE * s0 * k / var).min(1.0)
        } else {
            1.0
        };
        if i < 6 {
            d.boundary[i] = phi;
            d.kappa[i] = kap;
        } else {
            d.boundary_arm[i - 6] = phi;
            d.kappa_arm[i - 6] = kap;
        }
        d.dead_zone[i] = s0;
        d.gain_filter[i] = a;
        if i == 4 || i == 5 {
            // rule 6: the x/y command noise (in-layer gain k/phi')
            let kp = if phi > 0.0 { k / phi } else { 0.0 };
            let vn = hypot((lam + kap_used + kp) * sv, lam * kp * se);
            v_cmd_noise = v_cmd_noise.max(vn);
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table4() -> (Gains, LoopGains) {
        let g = Gains::default();
        let lg = LoopGains {
            k: g.k,
            k_arm: g.k_arm,
            boundary_arm: g.boundary_arm,
            observer: true,
        };
        (g, lg)
    }

    fn lam_of(g: &Gains, i: usize) -> f32 {
        if i < 6 {
            g.lambda[i]
        } else {
            g.lambda_arm[i - 6]
        }
    }
    fn kap_of(d: &Design, i: usize) -> f32 {
        if i < 6 {
            d.kappa[i]
        } else {
            d.kappa_arm[i - 6]
        }
    }
    fn k_of(g: &Gains, i: usize) -> f32 {
        if i < 6 {
            g.k[i]
        } else {
            g.k_arm[i - 6]
        }
    }

    /// The ideal vehicle keeps today's values bit for bit (the paper's scenarios unchanged).
    #[test]
    fn ideal_vehicle_gives_todays_gains() {
        let (g, lg) = table4();
        let d = design(&g, &VehicleBounds::default(), &lg, 9.81, 1e-3);
        assert_eq!(d.boundary, g.boundary);
        assert_eq!(d.boundary_arm, g.boundary_arm);
        assert_eq!(d.kappa, g.kappa);
        assert_eq!(d.kappa_arm, g.kappa_arm);
        assert_eq!(d.gain_filter, [1.0; 8]);
        for i in 0..6 {
            assert_eq!(d.dead_zone[i], g.dead_zone * g.boundary[i]);
        }
        for i in 0..2 {
            assert_eq!(d.dead_zone[6 + i], g.dead_zone * g.boundary_arm[i]);
        }
        assert!(d.corner.iter().all(|c| c.is_infinite()));
    }

    /// Rule 2: the corner gives 45 degrees of phase margin to an integrator loop behind the
    /// lag and the delay, and the limits are `1/tau` and `pi/(4 T)`.
    #[test]
    fn corner_gives_45_degrees() {
        assert!((loop_corner(0.025, 0.0) - 40.0).abs() < 1e-3);
        assert!((loop_corner(0.0, 0.001) - PHASE_MARGIN / 0.001).abs() < 1e-2);
        let w = loop_corner(0.0125, 0.001);
        let pm = core::f32::consts::FRAC_PI_2 - libm::atanf(w * 0.0125) - w * 0.001;
        assert!((pm - PHASE_MARGIN).abs() < 1e-4, "{w} {pm}");
        assert!(w < 80.0 && w > 60.0, "{w}");
    }

    /// Rules 1, 3, 5: every layer and dead zone holds 3 sigma of its surface noise; rule 4:
    /// the observer's 3-sigma noise is at most half the reaching budget; rule 7: the filter is
    /// on only with noise.
    #[test]
    fn noisy_vehicle_layers_hold_the_noise() {
        let (g, lg) = table4();
        let b = VehicleBounds {
            noise: SensorNoise {
                attitude: 0.002,
                attitude_rate: 0.004,
                position: 0.001,
                velocity: 0.01,
                joint: 0.001,
                joint_rate: 0.05,
            },
            ..VehicleBounds::default()
        };
        let d = design(&g, &b, &lg, 9.81, 1e-3);
        std::println!("indoor (scenario2-noise-mocap) at 1 kHz: {d:?}");
        let outdoor = VehicleBounds {
            noise: SensorNoise {
                attitude: 0.005,
                position: 0.01,
                velocity: 0.05,
                ..b.noise
            },
            ..b
        };
        std::println!(
            "outdoor (scenario2-noise) at 1 kHz: {:?}",
            design(&g, &outdoor, &lg, 9.81, 1e-3)
        );
        for i in 0..8 {
            let phi = if i < 6 {
                d.boundary[i]
            } else {
                d.boundary_arm[i - 6]
            };
            assert!(phi >= 3.0 * d.sigma_s[i] * 0.9999, "{i}");
            assert!(d.dead_zone[i] >= 3.0 * d.sigma_s[i] * 0.9999, "{i}");
            // rule 7 as stated: the noise bias of the filtered product within its share
            let c = lam_of(&g, i) + kap_of(&d, i) + k_of(&g, i) / phi;
            let bias = c * d.sigma_s[i] * d.sigma_s[i] * d.gain_filter[i] / 2.0;
            assert!(d.gain_filter[i] > 0.0 && d.gain_filter[i] <= 1.0, "{i}");
            assert!(
                bias <= GAIN_LAW_BIAS_SHARE * d.dead_zone[i] * k_of(&g, i) * 1.0001,
                "{i}: {bias}"
            );
        }
        // roll and pitch, where the reference noise is, are filtered
        assert!(d.gain_filter[0] < 1.0 && d.gain_filter[1] < 1.0);
        // x: 3 kappa sigma_v <= (k - eta)/2
        assert!(3.0 * d.kappa[4] * 0.01 <= 0.5 * 0.9 * 1.0001);
        // roll and pitch carry the reference noise from x/y: more than the gyro alone
        let gyro_only = hypot(0.004, 0.002);
        assert!(d.sigma_s[0] > gyro_only && d.sigma_s[1] > gyro_only);
        assert_eq!(d.sigma_s[2], gyro_only);
    }

    /// Rule 3 with lag and delay: every loop's `k/phi'` at or below the corner; rule 4: the
    /// lag leaves `kappa` alone; rule 2: the filter lags count on the loops that read them.
    #[test]
    fn lagged_vehicle_loops_stay_below_the_corner() {
        let (g, lg) = table4();
        let b = VehicleBounds {
            rotor_tau_up_s: 0.0125,
            rotor_tau_down_s: 0.025,
            arm_tau_s: 0.02,
            delay_s: 0.001,
            rate_lag_s: 0.004,
            joint_rate_lag_s: 0.008,
            ..VehicleBounds::default()
        };
        let d = design(&g, &b, &lg, 9.81, 1e-3);
        std::println!("rotor lag 12.5/25 ms, arm lag 20 ms, delay 1 ms, filters 4/8 ms: {d:?}");
        for i in 0..6 {
            assert!(g.k[i] / d.boundary[i] <= d.corner[i] * 1.0001);
        }
        for i in 0..2 {
            assert!(g.k_arm[i] / d.boundary_arm[i] <= d.corner[6 + i] * 1.0001);
        }
        assert_eq!(d.kappa, g.kappa);
        assert_eq!(d.kappa_arm, g.kappa_arm);
        // the arm (k/phi = 100) is above its corner: widened; Table 4's channels (20) are not
        assert!(d.boundary_arm[0] > g.boundary_arm[0]);
        assert_eq!(d.boundary, g.boundary);
        // the gyro filter slows the attitude corner below z's
        assert!(d.corner[0] < d.corner[3]);
        assert_eq!(d.corner[3], loop_corner(0.025, 0.001));
        assert_eq!(d.corner[0], loop_corner(0.025, 0.001 + 0.004));
    }

    /// Rule 8: when the attitude layers are widened for the lag (Theorem 1's gains of `csmc`),
    /// the horizontal loops' in-layer poles are slowed by the same factor; Table 4's are not.
    #[test]
    fn horizontal_loops_keep_their_separation_from_the_attitude_loops() {
        let g = Gains::default();
        let csmc = LoopGains {
            k: g.csmc_k,
            k_arm: g.csmc_k_arm,
            boundary_arm: g.csmc_boundary_arm,
            observer: false,
        };
        let b = VehicleBounds {
            rotor_tau_up_s: 0.0125,
            rotor_tau_down_s: 0.025,
            delay_s: 0.001,
            ..VehicleBounds::default()
        };
        let ideal = design(&g, &VehicleBounds::default(), &csmc, 9.81, 1e-3);
        let d = design(&g, &b, &csmc, 9.81, 1e-3);
        let w = |k: f32, phi: f32| k / phi;
        let c = (0..2)
            .map(|j| w(g.csmc_k[j], d.boundary[j]) / w(g.csmc_k[j], ideal.boundary[j]))
            .fold(1.0f32, f32::min);
        assert!(c < 1.0, "{c}");
        for i in [4usize, 5] {
            let ratio = w(g.csmc_k[i], d.boundary[i]) / w(g.csmc_k[i], ideal.boundary[i]);
            assert!((ratio - c).abs() < 1e-4 * c, "{i}: {ratio} vs {c}");
        }
        // Table 4's gains: the attitude loops are not slowed, nor are x, y
        let (g4, lg4) = table4();
        assert_eq!(design(&g4, &b, &lg4, 9.81, 1e-3).boundary, g4.boundary);
    }

    /// Rule 11: the real-vehicle files' budget `T_u = 10 ms` (rotor 12.5/25 ms, arm 5 ms,
    /// 1 ms delay, true state). (a) the corners hold `T + T_u`; (b) every observer of
    /// `U1..U4` and of the arm is lowered until the whole loop's small-gain test holds with
    /// the budget (Table 4's 120 1/s fails it: 1.23 for the rotors), x and y keep theirs; the
    /// figures agree with an independent f64 sweep (35.3 and 60.9 1/s, the python check of
    /// docs/results.md within 1 %); (c) the budget reaches the laws; `T_u = 0` changes nothing.
    #[test]
    fn delay_budget_lowers_the_observers_until_the_loop_holds_it() {
        let (g, lg) = table4();
        let b = VehicleBounds {
            rotor_tau_up_s: 0.0125,
            rotor_tau_down_s: 0.025,
            arm_tau_s: 0.005,
            delay_s: 0.001,
            ..VehicleBounds::default()
        };
        let before = design(&g, &b, &lg, 9.81, 1e-3);
        let budget = VehicleBounds {
            delay_uncertainty_s: 0.01,
            ..b
        };
        let d = design(&g, &budget, &lg, 9.81, 1e-3);
        std::println!("T_u 10 ms: {d:?}");
        assert_eq!(before.delay_budget, 0.0);
        assert_eq!(d.delay_budget, 0.01);
        assert_eq!(before.kappa, g.kappa);
        assert_eq!(d.corner[3], loop_corner(0.025, 0.011));
        assert_eq!(d.corner[6], loop_corner(0.005, 0.011));
        let ch = LoopActuator {
            tau: 0.025,
            delay: 0.011,
            model_tau: 0.0,
            model_delay: 0.0,
            model_exact: false,
        };
        assert!(loop_small_gain(120.0, 1.0, 20.0, &ch) > 1.2);
        for i in 0..4 {
            assert!(d.kappa[i] < g.kappa[i], "{i}");
            let kp = g.k[i] / d.boundary[i];
            assert!(
                loop_small_gain(d.kappa[i], g.lambda[i], kp, &ch) < 1.0,
                "{i}"
            );
            // the largest such: 1 % more fails
            assert!(
                loop_small_gain(d.kappa[i] * 1.01, g.lambda[i], kp, &ch) >= 1.0,
                "{i}"
            );
        }
        assert!((d.kappa[3] - 35.3).abs() < 0.4, "{}", d.kappa[3]);
        assert_eq!((d.kappa[4], d.kappa[5]), (g.kappa[4], g.kappa[5]));
        for i in 0..2 {
            assert!(
                (d.kappa_arm[i] - [60.9, 62.8][i]).abs() < 0.7,
                "{:?}",
                d.kappa_arm
            );
            // the arm's layer widened to the corner at T + T_u
            assert!(g.k_arm[i] / d.boundary_arm[i] <= d.corner[6 + i] * 1.0001);
        }
    }

    /// Rule 4's argument: the disturbance observer on the command (csmc-dob) with the stated
    /// actuators (rotor 25 ms, 1 ms delay) meets the small-gain condition `sup |Delta Q| < 1`
    /// at Table 4's `kappa = 120`; the figure 0.78 of the module doc, on a log grid
    /// 0.1..1e5 rad/s.
    #[test]
    fn observer_meets_small_gain_on_the_stated_actuators() {
        let sup = |kappa: f64, tau: f64, delay: f64| {
            let mut m = 0.0f64;
            for i in 0..=6000 {
                let w = 10f64.powf(-1.0 + 6.0 * i as f64 / 6000.0);
                // Delta = e^(-jwT) / (1 + jw tau) - 1, Q = kappa / (jw + kappa)
                let (c, s) = ((w * delay).cos(), -(w * delay).sin());
                let den = 1.0 + (w * tau) * (w * tau);
                let (re, im) = ((c + s * w * tau) / den - 1.0, (s - c * w * tau) / den);
                let q = kappa / (w * w + kappa * kappa).sqrt();
                m = m.max((re * re + im * im).sqrt() * q);
            }
            m
        };
        let g = Gains::default();
        let v = sup(g.kappa[0] as f64, 0.025, 0.001);
        assert!(v < 1.0 && (v - 0.78).abs() < 0.01, "{v}");
        // the arm: 5 ms, 1 ms
        assert!(sup(g.kappa_arm[0] as f64, 0.005, 0.001) < 0.5);
    }
}
