//! The vehicle's sensors (ours; the paper's controller reads the true state): an IMU, a
//! position-and-heading source and the joint encoders, in f64 from the plant's true state,
//! seeded from `[sensors] seed` ([`spec`] for the file section and every default's source).
//!
//! Frames as in `mmuav_core::estimation` (derived from the plant's model (1)): inertial z up,
//! Euler angles ZYX with `R = Rz(psi) Ry(theta) Rx(phi)` body -> inertial.
//!
//! ```text
//! gyro   omega_m = W(phi, theta) eta_dot + b_g + n_g,     W = [[1, 0, -s theta],
//!                                                              [0, c phi, s phi c theta],
//!                                                              [0, -s phi, c phi c theta]]
//! accel  f_m     = R^T (a - g_vec) + b_a + n_a,           g_vec = [0, 0, -g]  (+g up at hover)
//! bias   b_{k+1} = b_k + sigma_rw sqrt(dt) w_k,           b_0 ~ N(0, sigma_turn_on^2)
//! noise  n ~ N(0, (density sqrt(rate))^2)                 (rate = the control rate)
//! fix    z = [p + n_p, psi + n_psi] measured at t every 1/rate_hz, delivered at t + latency_s
//! encoder q_m = round((q + n_q) / lsb) lsb,  lsb = 2 pi / 2^bits, wrapped to [-pi, pi]
//! ```
//!
//! `a` is the plant's true acceleration at the sample: [`true_acceleration`], the velocity rows
//! of `plant::derivative` at the sampled state with the input that acted over the step that just
//! ended (the left limit of the zero-order-hold input: what the accelerometer felt before the
//! sample) and the disturbance at `t`; a disturbance (103) is a force, so it is felt. The IMU
//! sits at the plant's reference point (no lever arm, no vibration).

pub mod accuracy;
pub mod spec;

pub use spec::{EncoderSpec, FixParams, FixSource, FixSpec, ImuSpec, SensorModel, SensorsSpec};

use crate::plant::{derivative, Disturbance, ModelSwitches, PlantInput, PlantParams, PlantState};
use mmuav_core::estimation::{EncoderSample, ImuSample, PositionFix, SensorFrame};
use mmuav_core::signals::Measurement;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::collections::VecDeque;
use std::f64::consts::PI;

/// The plant's true inertial acceleration `[x_ddot, y_ddot, z_ddot]` at state `s` under the
/// input `u` and disturbance `d`, m/s^2 (the velocity rows of [`derivative`]).
pub fn true_acceleration(
    p: &PlantParams,
    sw: &ModelSwitches,
    s: &PlantState,
    u: &PlantInput,
    d: &Disturbance,
) -> [f64; 3] {
    derivative(p, sw, s, u, d).velocity
}

/// `R(phi, theta, psi)`, body -> inertial, rows.
pub fn rotation(e: &[f64; 3]) -> [[f64; 3]; 3] {
    let (sp, cp) = e[0].sin_cos();
    let (st, ct) = e[1].sin_cos();
    let (ss, cs) = e[2].sin_cos();
    [
        [cs * ct, cs * st * sp - ss * cp, cs * st * cp + ss * sp],
        [ss * ct, ss * st * sp + cs * cp, ss * st * cp - cs * sp],
        [-st, ct * sp, ct * cp],
    ]
}

/// The body angular rate `W(phi, theta) eta_dot` of the state, rad/s.
pub fn body_rate(s: &PlantState) -> [f64; 3] {
    let (sp, cp) = s.attitude[0].sin_cos();
    let (st, ct) = s.attitude[1].sin_cos();
    let ed = s.attitude_rate;
    [
        ed[0] - st * ed[2],
        cp * ed[1] + sp * ct * ed[2],
        -sp * ed[1] + cp * ct * ed[2],
    ]
}

/// The specific force `R^T (a - g_vec)` of the state with true acceleration `a`, m/s^2.
pub fn specific_force(s: &PlantState, a: &[f64; 3], g: f64) -> [f64; 3] {
    let r = rotation(&s.attitude);
    let n = [a[0], a[1], a[2] + g];
    [
        r[0][0] * n[0] + r[1][0] * n[1] + r[2][0] * n[2],
        r[0][1] * n[0] + r[1][1] * n[1] + r[2][1] * n[2],
        r[0][2] * n[0] + r[1][2] * n[1] + r[2][2] * n[2],
    ]
}

/// `[tilt, yaw, position, velocity]` errors of the estimate `m` against the true state `s`:
/// tilt = the angle between the estimated and the true body `z` axes (rad); yaw =
/// |wrap(psi_hat - psi)| (rad); position and velocity = Euclidean norms (m, m/s). The one
/// definition behind `summary.json`'s "estimation" block, the estimate plot and
/// [`accuracy`]'s open-loop figures.
pub fn estimate_errors(m: &Measurement, s: &PlantState) -> [f64; 4] {
    let e = m.attitude.map(f64::from);
    let re = rotation(&e);
    let rt = rotation(&s.attitude);
    let d: f64 = (0..3).map(|i| re[i][2] * rt[i][2]).sum();
    let tilt = d.clamp(-1.0, 1.0).acos();
    let yaw = wrap_pi(e[2] - s.attitude[2]).abs();
    let dist = |a: &[f32; 3], b: &[f64; 3]| {
        (0..3)
            .map(|i| (f64::from(a[i]) - b[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    [
        tilt,
        yaw,
        dist(&m.position, &s.position),
        dist(&m.velocity, &s.velocity),
    ]
}

fn wrap_pi(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y == -PI {
        PI
    } else {
        y
    }
}

/// The sensors of one run. See the module doc.
#[derive(Debug, Clone)]
pub struct Sensors {
    imu: ImuSpec,
    fix: FixParams,
    outages: Vec<[f64; 2]>,
    enc: EncoderSpec,
    rng: ChaCha8Rng,
    dt: f64,
    gyro_bias: [f64; 3],
    accel_bias: [f64; 3],
    next_fix_t: f64,
    queue: VecDeque<(f64, PositionFix)>,
}

impl Sensors {
    /// The sensors of `spec` at the control rate `control_hz` (validated by the scenario; the
    /// turn-on biases are drawn here).
    pub fn new(spec: &SensorsSpec, control_hz: f64) -> Sensors {
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let mut draw = |sigma: f64| -> [f64; 3] {
            [0; 3].map(|_| sigma * rng.sample::<f64, _>(StandardNormal))
        };
        let gyro_bias = draw(spec.imu.gyro_turn_on_bias);
        let accel_bias = draw(spec.imu.accel_turn_on_bias);
        Sensors {
            imu: spec.imu,
            fix: spec.fix.params(),
            outages: spec.fix.outages.clone(),
            enc: spec.encoders,
            rng,
            dt: 1.0 / control_hz,
            gyro_bias,
            accel_bias,
            next_fix_t: 0.0,
            queue: VecDeque::new(),
        }
    }

    /// The true gyro bias now, rad/s (for plots and tests).
    pub fn gyro_bias(&self) -> [f64; 3] {
        self.gyro_bias
    }

    /// The true accelerometer bias now, m/s^2.
    pub fn accel_bias(&self) -> [f64; 3] {
        self.accel_bias
    }

    /// The fix source's parameters.
    pub fn fix_params(&self) -> &FixParams {
        &self.fix
    }

    fn gauss(&mut self) -> f64 {
        self.rng.sample(StandardNormal)
    }

    /// What the sensors deliver at the control step at time `t` (s) for the true state `s`, its
    /// true acceleration `a` ([`true_acceleration`]) and gravity `g`. Call once per control step,
    /// in order.
    pub fn sample(&mut self, t: f64, s: &PlantState, a: &[f64; 3], g: f64) -> SensorFrame {
        let rate = 1.0 / self.dt;
        let w = body_rate(s);
        let f = specific_force(s, a, g);
        let gs = self.imu.gyro_noise_density * rate.sqrt();
        let as_ = self.imu.accel_noise_density * rate.sqrt();
        let mut imu = ImuSample::default();
        for i in 0..3 {
            let ng = gs * self.gauss();
            let na = as_ * self.gauss();
            imu.gyro[i] = (w[i] + self.gyro_bias[i] + ng) as f32;
            imu.accel[i] = (f[i] + self.accel_bias[i] + na) as f32;
        }
        let sq = self.dt.sqrt();
        for i in 0..3 {
            self.gyro_bias[i] += self.imu.gyro_bias_random_walk * sq * self.gauss();
            self.accel_bias[i] += self.imu.accel_bias_random_walk * sq * self.gauss();
        }
        // A fix is measured at the first step at or after its due time.
        if t + 1e-9 >= self.next_fix_t {
            self.next_fix_t += 1.0 / self.fix.rate_hz;
            if self.next_fix_t <= t {
                self.next_fix_t = t + 1.0 / self.fix.rate_hz;
            }
            let lost = self.outages.iter().any(|o| t >= o[0] && t < o[1]);
            let n = [self.gauss(), self.gauss(), self.gauss(), self.gauss()];
            if !lost {
                let p = &self.fix;
                let position = [
                    (s.position[0] + p.position_std_m * n[0]) as f32,
                    (s.position[1] + p.position_std_m * n[1]) as f32,
                    (s.position[2] + p.vertical_std_m * n[2]) as f32,
                ];
                let yaw = p
                    .yaw_std_rad
                    .map(|sy| wrap_pi(s.attitude[2] + sy * n[3]) as f32);
                self.queue.push_back((
                    t,
                    PositionFix {
                        position,
                        yaw,
                        age_s: 0.0,
                    },
                ));
            }
        }
        let mut fix = None;
        if let Some(&(tm, _)) = self.queue.front() {
            if t + 1e-9 >= tm + self.fix.latency_s {
                if let Some((tm, mut fx)) = self.queue.pop_front() {
                    fx.age_s = (t - tm) as f32;
                    fix = Some(fx);
                }
            }
        }
        let lsb = 2.0 * PI / f64::from(1u32 << self.enc.bits);
        let mut joint = [0.0f32; 2];
        for (j, q) in joint.iter_mut().zip(&s.joint) {
            let noisy = q + self.enc.noise_rad * self.rng.sample::<f64, _>(StandardNormal);
            *j = wrap_pi((noisy / lsb).round() * lsb) as f32;
        }
        SensorFrame {
            imu: Some(imu),
            fix,
            encoders: Some(EncoderSample { joint }),
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::plant::{hover_thrust, rk4_step};

    fn hover() -> (PlantParams, PlantState, PlantInput) {
        let p = PlantParams::default();
        let s = PlantState {
            position: [0.0, 0.0, 1.0],
            joint: [-std::f64::consts::FRAC_PI_2, 0.0],
            ..Default::default()
        };
        let u = PlantInput {
            u: [0.0, 0.0, 0.0, hover_thrust(&p)],
            tau: [0.0; 2],
        };
        (p, s, u)
    }

    #[test]
    fn accelerometer_reads_plus_g_at_hover_and_thrust_when_tilted() {
        let (p, s, u) = hover();
        let a = true_acceleration(&p, &ModelSwitches::default(), &s, &u, &[0.0; 8]);
        let f = specific_force(&s, &a, p.g);
        assert!(f[0].abs() < 1e-9 && f[1].abs() < 1e-9 && (f[2] - p.g).abs() < 1e-9);
        // Tilted with the same thrust: the accelerometer feels the thrust along body z only,
        // U4 / m_T, whatever the tilt (the plant's thrust acts along R e_z).
        let s2 = PlantState {
            attitude: [0.2, -0.3, 1.0],
            ..s
        };
        let a2 = true_acceleration(&p, &ModelSwitches::default(), &s2, &u, &[0.0; 8]);
        let f2 = specific_force(&s2, &a2, p.g);
        let want = u.u[3] / p.total_mass();
        assert!(f2[0].abs() < 1e-9 && f2[1].abs() < 1e-9, "{f2:?}");
        assert!((f2[2] - want).abs() < 1e-9);
    }

    #[test]
    fn gyro_integrates_to_the_plant_attitude() {
        // Integrate R_dot = R [omega]x with omega = W eta_dot along a plant run and compare.
        let (p, mut s, mut u) = hover();
        s.attitude_rate = [0.3, -0.2, 0.5];
        u.u[3] = 0.0;
        let sw = ModelSwitches {
            gravity: false,
            ..Default::default()
        };
        let mut r = rotation(&s.attitude);
        let h = 1e-4;
        for k in 0..5000 {
            let w = body_rate(&s);
            let s2 = rk4_step(&p, &sw, &s, &u, k as f64 * h, h, &|_| [0.0; 8]);
            let w2 = body_rate(&s2);
            let wm = [0, 1, 2].map(|i| 0.5 * (w[i] + w2[i]) * h);
            // r <- r (I + [wm]x + [wm]x^2 / 2)
            let sk = [
                [0.0, -wm[2], wm[1]],
                [wm[2], 0.0, -wm[0]],
                [-wm[1], wm[0], 0.0],
            ];
            let mut m = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    let sq: f64 = (0..3).map(|l| sk[i][l] * sk[l][j]).sum();
                    m[i][j] = if i == j { 1.0 } else { 0.0 } + sk[i][j] + 0.5 * sq;
                }
            }
            let mut rn = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    rn[i][j] = (0..3).map(|l| r[i][l] * m[l][j]).sum();
                }
            }
            r = rn;
            s = s2;
        }
        let rt = rotation(&s.attitude);
        for i in 0..3 {
            for j in 0..3 {
                assert!((r[i][j] - rt[i][j]).abs() < 1e-5, "{r:?} vs {rt:?}");
            }
        }
    }

    #[test]
    fn imu_noise_and_biases_have_their_sigmas() {
        let spec = SensorsSpec::default();
        let (_, s, _) = hover();
        let a = [0.0, 0.0, 0.0];
        let n = 20_000;
        let mut means = [0.0; 6];
        let mut sq = [0.0; 6];
        let mut sens = Sensors::new(&spec, 1000.0);
        let b0 = (sens.gyro_bias(), sens.accel_bias());
        for k in 0..n {
            let fr = sens.sample(k as f64 * 1e-3, &s, &a, 9.81);
            let imu = fr.imu.unwrap();
            for i in 0..3 {
                let g = imu.gyro[i] as f64 - b0.0[i];
                let f = imu.accel[i] as f64 - b0.1[i] - if i == 2 { 9.81 } else { 0.0 };
                means[i] += g;
                means[3 + i] += f;
                sq[i] += g * g;
                sq[3 + i] += f * f;
            }
        }
        let gs = 1.8665e-4 * 1000f64.sqrt();
        let as_ = 1.86e-3 * 1000f64.sqrt();
        for i in 0..6 {
            let sd = (sq[i] / n as f64).sqrt();
            let want = if i < 3 { gs } else { as_ };
            // The bias walk adds a little over 20 s (3.9e-5 sqrt(20) = 1.7e-4 rad/s for the gyro,
            // 0.027 m/s^2 for the accelerometer): within 25 %.
            assert!((sd / want - 1.0).abs() < 0.25, "axis {i}: {sd} vs {want}");
        }
        // Turn-on biases: different seeds draw different biases of the right size.
        let mut big = 0;
        for seed in 0..200 {
            let sp = SensorsSpec {
                seed,
                ..SensorsSpec::default()
            };
            let b = Sensors::new(&sp, 1000.0).accel_bias();
            big += b.iter().filter(|v| v.abs() > 0.196).count();
        }
        // P(|N(0, s)| > s) = 0.317: 600 draws.
        assert!((150..=230).contains(&big), "{big}");
    }

    #[test]
    fn fixes_arrive_at_their_rate_with_their_latency() {
        let spec = SensorsSpec {
            fix: FixSpec {
                source: FixSource::RtkGnss,
                outages: vec![[2.0, 3.0]],
                ..FixSpec::default()
            },
            ..SensorsSpec::default()
        };
        let mut sens = Sensors::new(&spec, 1000.0);
        let (_, s, _) = hover();
        let mut arrivals = Vec::new();
        for k in 0..5000 {
            let t = k as f64 * 1e-3;
            if let Some(f) = sens.sample(t, &s, &[0.0; 3], 9.81).fix {
                assert!((f.age_s - 0.12).abs() < 1.5e-3, "age {}", f.age_s);
                assert!((f.position[2] - 1.0).abs() < 0.1);
                assert!(f.yaw.is_some());
                arrivals.push(t);
            }
        }
        // 10 Hz over 5 s, minus the 1 s outage, the first arriving at 0.12 s.
        assert!((arrivals[0] - 0.12).abs() < 1.5e-3);
        assert!(
            (39..=41).contains(&arrivals.len()),
            "{} fixes",
            arrivals.len()
        );
        assert!(!arrivals.iter().any(|&t| t > 2.125 && t < 3.1));
    }

    #[test]
    fn encoders_quantise_to_their_resolution_and_seeds_repeat() {
        let spec = SensorsSpec::default();
        let (_, mut s, _) = hover();
        s.joint = [0.123456, -2.0];
        let lsb = 2.0 * PI / 16384.0;
        let mut a = Sensors::new(&spec, 1000.0);
        let mut b = Sensors::new(&spec, 1000.0);
        let fa = a.sample(0.0, &s, &[0.0; 3], 9.81);
        let fb = b.sample(0.0, &s, &[0.0; 3], 9.81);
        assert_eq!(fa, fb, "same seed, same samples");
        let q = fa.encoders.unwrap().joint;
        for i in 0..2 {
            let err = q[i] as f64 - s.joint[i];
            assert!(err.abs() <= 0.5 * lsb + 1e-6, "{err}");
            let counts = q[i] as f64 / lsb;
            assert!((counts - counts.round()).abs() < 1e-3);
        }
    }
}
