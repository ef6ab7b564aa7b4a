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
//!    `pi/(4T)` without lag, infinite for neither).
//! 3. Boundary layer: `phi' = max(phi, Q sigma_s, k / omega_max)`: the layer holds the noise
//!    at `Q = 3` sigma (99.7 % of Gaussian samples), and the in-layer loop `k/phi'` stays at or
//!    below the corner. The reaching condition of Theorem 1 (`k >= D + eta` outside the layer)
//!    does not involve `phi`: it is kept as it was; inside, the precision is `phi'/lambda`.
//! 4. Observer: `kappa' = min(kappa, omega_max, S (k - eta) / (Q sigma_v))`. The observer's
//!    estimate is `kappa` times the high-passed rate noise `sigma_v` (`alpha_hat_n = kappa n
//!    s/(s + kappa)`, white noise well above `kappa`), so at `Q` sigma its noise is
//!    `Q kappa sigma_v`. With the observer the reaching condition reads `k >= |alpha_tilde| +
//!    eta`; we give the noise part the share `S = 1/2` of that budget (the other half to the
//!    observer's lag on a changing disturbance).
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
//! Every quantity is computed in `f32` from the stated bounds; nothing here was fitted to a
//! simulated outcome. Derivation and numbers: `docs/paper-mapping.md`, "Loop design".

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
    let corner_ch = loop_corner(b.rotor_tau_s, b.delay_s);
    let corner_arm = loop_corner(b.arm_tau_s, b.delay_s);
    let mut d = Design {
        boundary: g.boundary,
        boundary_arm: lg.boundary_arm,
        kappa: g.kappa,
        kappa_arm: g.kappa_arm,
        dead_zone: [0.0; 8],
        gain_filter: [1.0; 8],
        sigma_s: [0.0; 8],
        corner: [
            corner_ch, corner_ch, corner_ch, corner_ch, corner_ch, corner_ch, corner_arm,
            corner_arm,
        ],
        dt,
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
        let phi = phi0.max(q * sigma_s).max(k / corner);
        // rule 4
        let kap0 = if i < 6 {
            g.kappa[i]
        } else {
            g.kappa_arm[i - 6]
        };
        let mut kap = kap0.min(corner);
        if sv > 0.0 {
            kap = kap.min(OBSERVER_NOISE_SHARE * (k - eta_of(i)).max(0.0) / (q * sv));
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

    /// Rules 3-4 with lag and delay: every loop's `k/phi'` and `kappa'` at or below the corner.
    #[test]
    fn lagged_vehicle_loops_stay_below_the_corner() {
        let (g, lg) = table4();
        let b = VehicleBounds {
            rotor_tau_s: 0.025,
            arm_tau_s: 0.02,
            delay_s: 0.001,
            ..VehicleBounds::default()
        };
        let d = design(&g, &b, &lg, 9.81, 1e-3);
        std::println!("rotor lag 25 ms, arm lag 20 ms, delay 1 ms: {d:?}");
        for i in 0..6 {
            assert!(g.k[i] / d.boundary[i] <= d.corner[i] * 1.0001);
            assert!(d.kappa[i] <= d.corner[i]);
        }
        for i in 0..2 {
            assert!(g.k_arm[i] / d.boundary_arm[i] <= d.corner[6 + i] * 1.0001);
            assert!(d.kappa_arm[i] <= d.corner[6 + i]);
        }
        assert!(d.kappa[0] < g.kappa[0] && d.boundary_arm[0] > g.boundary_arm[0]);
    }
}
