//! The estimator's MCU items (`estimator_step`, `estimator_step_worst`): sensor samples made from
//! the stored trajectory, the same bits on the host (build.rs) and on the target, and the host's
//! estimates the firmware must reproduce. Shared by `build.rs`, the firmware (`main.rs`,
//! `workload.rs`) and the host example `examples/mcu_items.rs`; no `std`, no `alloc`, no libm
//! (trigonometry through the core's own `f32` kernel, so both sides compute the same bits).
//!
//! **Realistic** (`estimator_step`): the estimator at the control rate, 1 kHz, along the stored
//! trajectory (every 10th control step of a Scenario 2 run, `data/README.md`), [`SUB`] estimator
//! steps per stored step. Within a stored interval `i -> i + 1` the truth moves linearly; the IMU
//! reads the interval's mean rates and acceleration (`omega = W(phi, theta) eta_dot`,
//! `f = R^T (a + g e_z)`, noise-free), the encoders the interpolated joints every step, and a
//! motion-capture fix (position and heading) arrives once per stored step (100 Hz) at sub-step
//! [`FIX_AT`], [`FIX_AGE_S`] old (`scenarios/scenario2-mocap.toml`'s rate and latency).
//! The estimator starts aligned on the first stored state (as the simulator's is).
//!
//! **Stressed** (`estimator_step_worst`, issue 17: "every fix arriving, gates hit"): the same
//! sensor stream with a fix in *every* step and each step's samples perturbed by a seeded draw
//! ([`stress`]): fix ages so that [`BURST`] fixes describe one instant and fall due together at
//! the fusion horizon (five Kalman updates and a heading fusion in one step, the most work the
//! default `fusion_delay_s` allows at 1 kHz), fixes outside the innovation gate, headings
//! outside their gate, encoder jumps (gated), out-of-range and non-finite IMU samples; the whole
//! stream turned about the vertical by [`WORST_YAW_OFFSET`] so that every heading the estimator
//! reads takes libm's dearer `atanf` branch.
//!
//! Host equality: every estimate of both runs (16 measurement words and the status) goes into an
//! FNV-1a hash of its bits; every [`SUB`]-th realistic estimate is also stored word by word
//! ([`host_table`]).
use mmuav_core::estimation::{
    EncoderSample, Estimate, Estimator, EstimatorConfig, ImuSample, PositionFix, SensorFrame,
};
use mmuav_core::signals::Measurement;
use mmuav_core::trig::sin_cos;

use crate::trajectory::{measurement_words, Trajectory, MEASUREMENT_WORDS};

/// Heading offset of the stressed stream, rad: the stored run turned about the vertical by it
/// (positions and velocities rotated, headings shifted; the body-frame IMU and the joints are
/// the same), the estimator started on the turned first state. `atanf` (libm, behind the
/// estimator's two `atan2f` of the yaw per step: `yaw_of` and the output's `euler_of`) returns
/// `x` itself for `|x| < 2^-12`, a polynomial for `|x| < 7/16`, and a division and a table term
/// beyond: about 12 more instructions a call on the firmware. The stored run's heading stays
/// below `atan(7/16)` = 0.412 rad over the stressed steps; in the PIL closed loop of
/// scenario2-mocap it passes 0.412 rad at t = 2 s, and its fix steps cost 4 216 instructions
/// from there (m4-profile window on one step: `atanf` 172 over 4 calls) against 4 168 at
/// t = 1.025 s (124). CHOICE: 0.5 rad puts `|tan psi|` in the dearer branch (7/16..39/16) for
/// headings 0..0.68 rad.
pub const WORST_YAW_OFFSET: f32 = 0.5;

/// `m` turned about the vertical by [`WORST_YAW_OFFSET`].
fn turned(m: &Measurement) -> Measurement {
    let (s, c) = sin_cos(WORST_YAW_OFFSET);
    let rot = |v: [f32; 3]| [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]];
    let mut t = *m;
    t.position = rot(m.position);
    t.velocity = rot(m.velocity);
    t.attitude[2] = m.attitude[2] + WORST_YAW_OFFSET;
    t
}

/// Estimator steps per stored step (stored dt 0.01 s, control at 1 kHz).
pub const SUB: usize = 10;
/// Sub-step in which the stored step's fix arrives.
pub const FIX_AT: usize = 5;
/// Age of the realistic fix, s: motion capture's latency in `scenarios/scenario2-mocap.toml`.
pub const FIX_AGE_S: f32 = 0.005;
/// Fixes per burst in the stressed run: with the default `fusion_delay_s` (5 ms) at 1 kHz the
/// queue holds fixes younger than the horizon, at most five steps' worth.
pub const BURST: usize = 5;
/// Stressed estimator steps measured.
pub const WORST_STEPS: usize = 4000;
/// Words per stored estimate: the measurement and the status.
pub const EST_WORDS: usize = MEASUREMENT_WORDS + 1;
/// Magic of the host's estimate table.
pub const MAGIC_ESTIMATES: [u8; 8] = *b"MMUAVTE1";
/// Bytes before the table's words: magic, stored estimates, words each, the two hashes.
pub const TABLE_HEADER: usize = 8 + 4 + 4 + 4 + 4;

/// The estimator of the items: the default configuration (indoor, motion capture, 1 kHz).
pub fn estimator(traj: &Trajectory) -> Option<Estimator> {
    let mut e = Estimator::new(&EstimatorConfig::default()).ok()?;
    e.initialise(&traj.step(0)?.measurement);
    Some(e)
}

/// The estimator of the stressed item: [`estimator`] started on the first stored state turned by
/// [`WORST_YAW_OFFSET`].
pub fn estimator_stressed(traj: &Trajectory) -> Option<Estimator> {
    let mut e = Estimator::new(&EstimatorConfig::default()).ok()?;
    e.initialise(&turned(&traj.step(0)?.measurement));
    Some(e)
}

/// Realistic estimator steps along the trajectory.
pub fn steps(traj: &Trajectory) -> usize {
    traj.len().saturating_sub(1) * SUB
}

fn lerp(a: f32, b: f32, s: f32) -> f32 {
    a + (b - a) * s
}

/// The truth at sub-step `j` of stored interval `i` (position, attitude, joints interpolated).
fn truth(a: &Measurement, b: &Measurement, s: f32) -> Measurement {
    let mut m = *a;
    for k in 0..3 {
        m.position[k] = lerp(a.position[k], b.position[k], s);
        m.attitude[k] = lerp(a.attitude[k], b.attitude[k], s);
        m.velocity[k] = lerp(a.velocity[k], b.velocity[k], s);
    }
    for k in 0..2 {
        m.joint[k] = lerp(a.joint[k], b.joint[k], s);
    }
    m
}

/// The IMU of interval `a -> b` over `dt_stored`: body rates and specific force.
fn imu(a: &Measurement, b: &Measurement, dt_stored: f32, gravity: f32) -> ImuSample {
    let m = truth(a, b, 0.5);
    let (sp, cp) = sin_cos(m.attitude[0]);
    let (st, ct) = sin_cos(m.attitude[1]);
    let (ss, cs) = sin_cos(m.attitude[2]);
    let inv = 1.0 / dt_stored;
    let ed = [
        (b.attitude[0] - a.attitude[0]) * inv,
        (b.attitude[1] - a.attitude[1]) * inv,
        (b.attitude[2] - a.attitude[2]) * inv,
    ];
    let gyro = [
        ed[0] - st * ed[2],
        cp * ed[1] + sp * ct * ed[2],
        -sp * ed[1] + cp * ct * ed[2],
    ];
    let acc = [
        (b.velocity[0] - a.velocity[0]) * inv,
        (b.velocity[1] - a.velocity[1]) * inv,
        (b.velocity[2] - a.velocity[2]) * inv + gravity,
    ];
    // R = Rz(psi) Ry(theta) Rx(phi), body -> inertial; f = R^T (a + g e_z).
    let r = [
        [cs * ct, cs * st * sp - ss * cp, cs * st * cp + ss * sp],
        [ss * ct, ss * st * sp + cs * cp, ss * st * cp - cs * sp],
        [-st, ct * sp, ct * cp],
    ];
    let mut accel = [0.0f32; 3];
    for (j, f) in accel.iter_mut().enumerate() {
        *f = r[0][j] * acc[0] + r[1][j] * acc[1] + r[2][j] * acc[2];
    }
    ImuSample { gyro, accel }
}

/// `dt` and the sensor frame of realistic estimator step `k` (`None` past the end).
pub fn frame(traj: &Trajectory, k: usize) -> Option<(f32, SensorFrame)> {
    let (i, j) = (k / SUB, k % SUB);
    let a = traj.step(i)?;
    let b = traj.step(i + 1)?;
    let dt = a.dt / SUB as f32;
    let s = (j + 1) as f32 / SUB as f32;
    let now = truth(&a.measurement, &b.measurement, s);
    let fix = (j == FIX_AT).then(|| {
        let then = truth(
            &a.measurement,
            &b.measurement,
            s - FIX_AGE_S / a.dt.max(1e-6),
        );
        PositionFix {
            position: then.position,
            yaw: Some(then.attitude[2]),
            age_s: FIX_AGE_S,
        }
    });
    let g = EstimatorConfig::default().gravity;
    Some((
        dt,
        SensorFrame {
            imu: Some(imu(&a.measurement, &b.measurement, a.dt, g)),
            fix,
            encoders: Some(EncoderSample { joint: now.joint }),
        },
    ))
}

/// xorshift32 (as `workload::Rng`; own copy so build.rs needs only this file).
#[derive(Debug, Clone, Copy)]
pub struct Rng(u32);

impl Rng {
    /// Seeded generator (a zero seed is replaced).
    pub fn new(seed: u32) -> Self {
        Rng(if seed == 0 { 0x9E37_79B9 } else { seed })
    }
    fn next_u32(&mut self) -> u32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        x
    }
    fn unit(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

/// Seed of the stressed run.
pub const WORST_SEED: u32 = 0xE57_0017;

/// Stressed step `n` (of [`WORST_STEPS`], spread along the trajectory): the realistic frame of
/// that place with a fix in every step and the perturbations of the module doc.
pub fn stress(traj: &Trajectory, rng: &mut Rng, n: usize) -> Option<(f32, SensorFrame)> {
    let total = steps(traj);
    if total == 0 {
        return None;
    }
    // Consecutive steps (the estimator sees a continuous stream), wrapping along the stored run.
    let k = n % total;
    let (dt, mut f) = frame(traj, k)?;
    let (i, j) = (k / SUB, k % SUB);
    let a = traj.step(i)?;
    let b = traj.step(i + 1)?;
    // Burst: fix m of a burst is m steps old, so the BURST fixes describe one instant and fall
    // due together once the oldest reaches the horizon.
    let m = n % BURST;
    let age = m as f32 * dt;
    let s = (j + 1) as f32 / SUB as f32 - age / a.dt.max(1e-6);
    let then = turned(&truth(&a.measurement, &b.measurement, s));
    let mut fix = PositionFix {
        position: then.position,
        yaw: Some(then.attitude[2]),
        age_s: age,
    };
    let draw = rng.unit();
    if draw < 0.15 {
        // Outside the innovation gate (metres off).
        for p in fix.position.iter_mut() {
            *p += rng.range(-3.0, 3.0);
        }
    } else if draw < 0.3 {
        // Heading outside its gate.
        fix.yaw = Some(then.attitude[2] + rng.range(0.5, 2.0));
    } else if draw < 0.35 {
        fix.age_s = rng.range(0.0, 0.03);
    }
    f.fix = Some(fix);
    let e = rng.unit();
    if e < 0.1 {
        if let Some(enc) = f.encoders.as_mut() {
            enc.joint[0] += rng.range(0.2, 0.5);
        }
    }
    let u = rng.unit();
    if let Some(imu) = f.imu.as_mut() {
        if u < 0.03 {
            imu.gyro[0] = f32::NAN;
        } else if u < 0.06 {
            imu.accel[2] = 1.0e4;
        }
    }
    Some((dt, f))
}

/// The words of one estimate: the measurement, then the status bits as an exact `f32`.
pub fn estimate_words(e: &Estimate) -> [f32; EST_WORDS] {
    let mut w = [0.0f32; EST_WORDS];
    w[..MEASUREMENT_WORDS].copy_from_slice(&measurement_words(&e.measurement));
    w[MEASUREMENT_WORDS] = e.status.0 as f32;
    w
}

/// FNV-1a (32 bit) over the bits of words.
#[derive(Debug, Clone, Copy)]
pub struct Hash(pub u32);

impl Hash {
    /// The offset basis.
    pub fn new() -> Self {
        Hash(0x811c_9dc5)
    }
    /// Adds the bits of `w`.
    pub fn words(&mut self, w: &[f32]) {
        for x in w {
            for b in x.to_bits().to_le_bytes() {
                self.0 ^= u32::from(b);
                self.0 = self.0.wrapping_mul(0x0100_0193);
            }
        }
    }
}

impl Default for Hash {
    fn default() -> Self {
        Self::new()
    }
}

/// Runs the realistic stream through `est`, calling `each(k, words)` on every estimate; the
/// hash of all of them.
pub fn replay(
    traj: &Trajectory,
    est: &mut Estimator,
    mut each: impl FnMut(usize, &[f32; EST_WORDS]),
) -> u32 {
    let mut h = Hash::new();
    for k in 0..steps(traj) {
        let Some((dt, f)) = frame(traj, k) else { break };
        let w = estimate_words(&est.step(dt, &f));
        h.words(&w);
        each(k, &w);
    }
    h.0
}

/// Runs the stressed stream through `est` (fresh from [`estimator_stressed`]); the hash of every
/// estimate.
pub fn replay_stressed(traj: &Trajectory, est: &mut Estimator) -> u32 {
    let mut h = Hash::new();
    let mut rng = Rng::new(WORST_SEED);
    for n in 0..WORST_STEPS {
        let Some((dt, f)) = stress(traj, &mut rng, n) else {
            break;
        };
        h.words(&estimate_words(&est.step(dt, &f)));
    }
    h.0
}

/// The host's table (build.rs): header, then every [`SUB`]-th realistic estimate.
pub struct HostEstimates<'a> {
    /// Hash of every realistic estimate.
    pub hash: u32,
    /// Hash of every stressed estimate.
    pub hash_stressed: u32,
    n: usize,
    words: &'a [u8],
}

impl<'a> HostEstimates<'a> {
    /// Parses the table (`None`: not one).
    pub fn parse(b: &'a [u8]) -> Option<Self> {
        if b.get(..8)? != MAGIC_ESTIMATES {
            return None;
        }
        let u = |o: usize| -> Option<u32> {
            let s = b.get(o..o + 4)?;
            Some(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
        };
        let n = u(8)? as usize;
        if u(12)? as usize != EST_WORDS {
            return None;
        }
        let words = b.get(TABLE_HEADER..TABLE_HEADER + n * EST_WORDS * 4)?;
        Some(HostEstimates {
            hash: u(16)?,
            hash_stressed: u(20)?,
            n,
            words,
        })
    }
    /// Stored estimates.
    pub fn len(&self) -> usize {
        self.n
    }
    /// Stored estimate `i` (realistic step `i * SUB`).
    pub fn get(&self, i: usize) -> Option<[f32; EST_WORDS]> {
        let s = self.words.get(i * EST_WORDS * 4..(i + 1) * EST_WORDS * 4)?;
        let mut w = [0.0f32; EST_WORDS];
        for (d, c) in w.iter_mut().zip(s.chunks_exact(4)) {
            *d = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        Some(w)
    }
}

/// The header of the host's table with `n` stored estimates.
pub fn table_header(n: u32, hash: u32, hash_stressed: u32) -> [u8; TABLE_HEADER] {
    let mut h = [0u8; TABLE_HEADER];
    h[..8].copy_from_slice(&MAGIC_ESTIMATES);
    h[8..12].copy_from_slice(&n.to_le_bytes());
    h[12..16].copy_from_slice(&(EST_WORDS as u32).to_le_bytes());
    h[16..20].copy_from_slice(&hash.to_le_bytes());
    h[20..24].copy_from_slice(&hash_stressed.to_le_bytes());
    h
}
