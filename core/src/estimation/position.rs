//! Position, velocity and the tilt error from the accelerometer and the delayed position fixes:
//! a Kalman filter per inertial axis on a delayed fusion horizon, with an exact output
//! predictor, closed-loop on the attitude (an error-state filter decoupled per axis).
//!
//! The filter integrates the inertial acceleration `a_n = R_hat f - g e_z`. A tilt error
//! `theta` of the attitude estimate (inertial rotation vector, `R_hat = exp([theta]x) R`) makes
//! it wrong by `theta x (g e_z) = g [theta_y, -theta_x, 0]`, and a gyro-bias error makes
//! `theta` grow. Per axis the state is `x = [p, v, b, c]`: position, velocity, `b` the error of
//! `a_n` on that axis (tilt error times `g` plus the accelerometer bias) and `c = b_dot` (the
//! gyro-bias error times `g`; 0 and not estimated on the vertical axis, where `b` is the
//! accelerometer's `z` bias). Over one step of `dt` with the input `a_n`:
//!
//! ```text
//! p+ = p + v dt + (a_n - b) dt^2/2 - c dt^3/6,  v+ = v + (a_n - b) dt - c dt^2/2,  b+ = b + c dt
//! Phi = [[1, dt, -dt^2/2, -dt^3/6], [0, 1, -dt, -dt^2/2], [0, 0, 1, dt], [0, 0, 0, 1]]
//! P+  = Phi P Phi^T + diag(0, q_a^2 dt, q_b^2 dt, q_c^2 dt)
//! ```
//!
//! (`q_a` the acceleration noise density, `q_b` the random walk of `b`: the gyro's angle random
//! walk times `g` and the accelerometer-bias walk, `q_c` the gyro-bias walk times `g`). A fix `z`
//! of the position at its time (`H = [1, 0, 0, 0]`, `R = sigma_z^2`):
//!
//! ```text
//! y = z - p,   S = P00 + R,   gate: y^2 <= n_sigma^2 S on every axis (else the fix is rejected)
//! K = P[:, 0] / S,   x += K y,   P -= K P[0, :]
//! ```
//!
//! **Closed loop**: after a fusion the horizontal `b` and `c` (moved to the current time,
//! `b + c tau`) are handed to the attitude filter as the tilt correction
//! `theta_hat = e_z x b / g` and the gyro-bias correction `R_hat^T (e_z x c) / g`, and reset to
//! 0 (the error-state reset). The accelerometer's horizontal bias is handed over with the tilt:
//! the two cannot be told apart unless the vehicle yaws, so the tilt estimate settles at
//! `-b_acc / g` (0.02 rad at the 0.196 m/s^2 turn-on bias of PX4's Gazebo IMU), while the
//! inertial acceleration, position and velocity are right.
//!
//! **Delay**: the filter runs on a horizon `t_h = t - D` (`D` = `fusion_delay_s`, at least the
//! source's latency), as PX4's EKF2 does: every step the newest `a_n` (and the yaw estimate) is
//! pushed into a fixed ring buffer of [`HISTORY`] steps and the horizon state `x_h` is predicted
//! with the entries older than `D` (each entry corrected by the tilt handed over since it was
//! pushed). A fix that arrives with its age `a` waits in a queue of [`PENDING`] until the horizon
//! reaches its time, then is fused into `x_h`, so innovation and gate compare like with like.
//! The current state is `x_h` predicted over the buffer; since the model is linear and every
//! buffered input is the same for both, a correction `dx` of `x_h` moves the current state by
//! exactly `Phi(tau) dx` (`tau` the buffer's span; no re-propagation over the buffer: the cost
//! is fixed). Only the covariance of the horizon is kept.
//!
//! **Loss of fixes**: with no fix fused for `fix_timeout_s` the state is inertial dead reckoning
//! (`DEAD_RECKONING`); it drifts as `dp(t) = dv0 t + db t^2 / 2` with `dv0`, `db` the velocity
//! and acceleration errors when the fixes stopped (the tests hold it under 0.1 m after 2 s on
//! the motion-capture sensors; 0.03-0.06 m measured). The first fix after the timeout (or the first fix at
//! all) resets the position to it without gate, as EKF2 resets to GNSS after a fusion timeout.

// Index loops over the axes read like the equations above.
#![allow(clippy::needless_range_loop)]

use crate::math::clamp;

/// Steps of history in the ring buffer (a power of two: 0.256 s at 1 kHz).
pub const HISTORY: usize = 256;
/// Fixes that can wait for the horizon at a time.
pub const PENDING: usize = 16;
/// How much older than the horizon a fix may be and still be fused at the horizon, s.
/// CHOICE (ours): 10 ms, one motion-capture period; a 1 m/s vehicle moves 1 cm in it.
pub const LATE_TOLERANCE_S: f32 = 0.01;
/// Initial standard deviations of `[p, v]` when the state is given or set by the first fix
/// (m, m/s). CHOICE (ours): a placement known to a metre, at rest to 1 m/s.
pub const INITIAL_STD: [f32; 2] = [1.0, 1.0];

type Vec4 = [f32; 4];
type Mat4 = [[f32; 4]; 4];

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Entry {
    /// `a_n` plus the tilt handed over before it was pushed (see `handed`).
    a: [f32; 3],
    dt: f32,
    psi: f32,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Pending {
    z: [f32; 3],
    yaw: f32,
    has_yaw: bool,
    age: f32,
}

/// Noise and gates of the filter (from [`super::EstimatorConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionParams {
    /// `sigma_z`, m.
    pub fix_std: f32,
    /// `q_a`, m/s^2/sqrt(Hz).
    pub accel_noise: f32,
    /// `q_b` of the horizontal axes, m/s^2/sqrt(s).
    pub tilt_walk: f32,
    /// `q_b` of the vertical axis (accelerometer-bias walk), m/s^2/sqrt(s).
    pub bias_walk: f32,
    /// `q_c` of the horizontal axes, m/s^3/sqrt(s).
    pub drift_walk: f32,
    /// Initial standard deviations of `b` (horizontal, vertical) and `c`.
    pub initial_bc: [f32; 3],
    /// Gate, standard deviations.
    pub gate: f32,
    /// `D`, s.
    pub delay: f32,
    /// Dead reckoning after this long without a fused fix, s.
    pub timeout: f32,
}

/// What fusing the due fixes did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FuseReport {
    /// A fix was rejected by the gate.
    pub gated: bool,
    /// A fix reset the position (first fix, or after the timeout).
    pub reset: bool,
    /// The heading of the fused fix, if it has one and passed the gate, and the yaw estimate at
    /// its time.
    pub heading: Option<(f32, f32)>,
    /// Due fixes dropped because a newer one was due in the same step (a backlog).
    pub superseded: usize,
    /// `[b_x, b_y]` and `[c_x, c_y]` at the current time, handed over to the attitude (the
    /// filter's own are reset to 0), when a fix was fused.
    pub handover: Option<([f32; 2], [f32; 2])>,
}

/// The filter. See the module doc.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionFilter {
    xh: [Vec4; 3],
    ph: [Mat4; 3],
    /// The current state as an offset from the horizon's, `[p_now - p_h, v_now - v_h]` per axis
    /// (small: summing millimetre steps onto a position of metres in `f32` would drift by its
    /// rounding, about 1 mm per 3 s at 1 kHz).
    now: [[f32; 2]; 3],
    buf: [Entry; HISTORY],
    head: usize,
    len: usize,
    span: f32,
    psi_h: f32,
    /// The tilt handed over so far (sum of the `b` handed to the attitude), per axis.
    handed: [f32; 3],
    pending: [Pending; PENDING],
    n_pending: usize,
    since_fused: f32,
    initialised: bool,
}

/// `Phi(dt)`.
fn phi(dt: f32) -> Mat4 {
    let h = 0.5 * dt * dt;
    [
        [1.0, dt, -h, -h * dt / 3.0],
        [0.0, 1.0, -dt, -h],
        [0.0, 0.0, 1.0, dt],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// `Phi(dt) P Phi(dt)^T` with `Phi`'s structure (unit diagonal, zeros below it): the products
/// by 1 of the full `4 x 4` products are exact and those by 0 add nothing, so this is the full
/// product bit for bit (on finite values, but for the sign of an exact zero) with 36 of its 128
/// multiplications (the firmware's estimator step spent a third of its instructions in `pop`).
fn propagate(dt: f32, p: &Mat4) -> Mat4 {
    let f = phi(dt);
    let (a, b, c3) = (f[0][1], f[0][2], f[0][3]);
    let (d, e) = (f[1][2], f[1][3]);
    let g = f[2][3];
    let mut m = [[0.0f32; 4]; 4];
    for j in 0..4 {
        m[0][j] = p[0][j] + a * p[1][j] + b * p[2][j] + c3 * p[3][j];
        m[1][j] = p[1][j] + d * p[2][j] + e * p[3][j];
        m[2][j] = p[2][j] + g * p[3][j];
        m[3][j] = p[3][j];
    }
    let mut c = [[0.0f32; 4]; 4];
    for (ci, mi) in c.iter_mut().zip(&m) {
        ci[0] = mi[0] + mi[1] * a + mi[2] * b + mi[3] * c3;
        ci[1] = mi[1] + mi[2] * d + mi[3] * e;
        ci[2] = mi[2] + mi[3] * g;
        ci[3] = mi[3];
    }
    c
}

fn apply(f: &Mat4, x: &Vec4) -> Vec4 {
    let mut y = [0.0f32; 4];
    for (yi, row) in y.iter_mut().zip(f) {
        *yi = row[0] * x[0] + row[1] * x[1] + row[2] * x[2] + row[3] * x[3];
    }
    y
}

impl PositionFilter {
    /// Not initialised: the first fix sets the position (velocity 0).
    pub fn new() -> Self {
        Self {
            xh: [[0.0; 4]; 3],
            ph: [[[0.0; 4]; 4]; 3],
            now: [[0.0; 2]; 3],
            buf: [Entry::default(); HISTORY],
            head: 0,
            len: 0,
            span: 0.0,
            psi_h: 0.0,
            handed: [0.0; 3],
            pending: [Pending::default(); PENDING],
            n_pending: 0,
            since_fused: 0.0,
            initialised: false,
        }
    }

    /// Back to [`PositionFilter::new`]'s state, field by field in place: `*self = Self::new()`
    /// would build the 5 KiB history buffer as a temporary in the caller's stack frame (on the
    /// Cortex-M4F it put [`crate::estimation::Estimator::step`]'s peak stack at 6.3 KiB, for a
    /// branch that never runs in normal operation).
    pub fn reset(&mut self) {
        self.xh = [[0.0; 4]; 3];
        self.ph = [[[0.0; 4]; 4]; 3];
        self.now = [[0.0; 2]; 3];
        for e in self.buf.iter_mut() {
            *e = Entry::default();
        }
        self.head = 0;
        self.len = 0;
        self.span = 0.0;
        self.psi_h = 0.0;
        self.handed = [0.0; 3];
        for p in self.pending.iter_mut() {
            *p = Pending::default();
        }
        self.n_pending = 0;
        self.since_fused = 0.0;
        self.initialised = false;
    }

    /// Starts from position `p` and velocity `v` with the [`INITIAL_STD`] uncertainty.
    pub fn initialise(&mut self, pp: &PositionParams, p: &[f32; 3], v: &[f32; 3], psi: f32) {
        self.reset();
        for i in 0..3 {
            self.xh[i] = [p[i], v[i], 0.0, 0.0];
            self.now[i] = [0.0, 0.0];
            self.ph[i] = Self::initial_cov(pp, i);
        }
        self.psi_h = psi;
        self.initialised = true;
    }

    fn initial_cov(pp: &PositionParams, axis: usize) -> Mat4 {
        let [sp, sv] = INITIAL_STD;
        let sb = if axis == 2 {
            pp.initial_bc[1]
        } else {
            pp.initial_bc[0]
        };
        let sc = if axis == 2 { 0.0 } else { pp.initial_bc[2] };
        let mut m = [[0.0f32; 4]; 4];
        m[0][0] = sp * sp;
        m[1][1] = sv * sv;
        m[2][2] = sb * sb;
        m[3][3] = sc * sc;
        m
    }

    /// Position and velocity now.
    pub fn output(&self) -> ([f32; 3], [f32; 3]) {
        let p = |i: usize| self.xh[i][0] + self.now[i][0];
        let v = |i: usize| self.xh[i][1] + self.now[i][1];
        ([p(0), p(1), p(2)], [v(0), v(1), v(2)])
    }

    /// The acceleration-error estimate `b` at the horizon, m/s^2 (0 horizontally right after a
    /// hand-over).
    pub fn bias(&self) -> [f32; 3] {
        [self.xh[0][2], self.xh[1][2], self.xh[2][2]]
    }

    /// The horizon's position and its lag behind now, s (for tests).
    pub fn horizon(&self) -> ([f32; 3], f32) {
        ([self.xh[0][0], self.xh[1][0], self.xh[2][0]], self.span)
    }

    /// True when fixes are being fused (initialised and none missing for `timeout`).
    pub fn aided(&self, pp: &PositionParams) -> bool {
        self.initialised && self.since_fused <= pp.timeout
    }

    /// Seconds since the last fused fix.
    pub fn since_fused(&self) -> f32 {
        self.since_fused
    }

    /// True once a fix (or an initial state) set the position.
    pub fn initialised(&self) -> bool {
        self.initialised
    }

    /// The largest position standard deviation of the horizon, m.
    pub fn position_std(&self) -> f32 {
        let m = self.ph[0][0][0].max(self.ph[1][0][0]).max(self.ph[2][0][0]);
        libm::sqrtf(clamp(m, 0.0, 1.0e12))
    }

    /// Forgets the horizontal `b`, `c` and their covariance (the attitude was realigned).
    pub fn forget_tilt(&mut self, pp: &PositionParams) {
        for i in 0..2 {
            let init = Self::initial_cov(pp, i);
            self.xh[i][2] = 0.0;
            self.xh[i][3] = 0.0;
            for k in 0..4 {
                for j in 2..4 {
                    self.ph[i][k][j] = init[k][j];
                    self.ph[i][j][k] = init[j][k];
                }
            }
        }
    }

    /// One step of `dt` with the inertial acceleration `a` and the yaw estimate `psi` now.
    pub fn predict(&mut self, pp: &PositionParams, dt: f32, a: &[f32; 3], psi: f32) {
        self.since_fused = clamp(self.since_fused + dt, 0.0, 1.0e6);
        for p in self.pending.iter_mut().take(self.n_pending) {
            p.age += dt;
        }
        for i in 0..3 {
            let acc = a[i] - self.xh[i][2];
            let v = self.xh[i][1] + self.now[i][1];
            self.now[i][0] += v * dt + 0.5 * acc * dt * dt;
            self.now[i][1] += acc * dt;
        }
        // Push; a full buffer first drops its oldest entry into the horizon.
        if self.len == HISTORY {
            self.pop(pp, 1);
        }
        let idx = (self.head + self.len) & (HISTORY - 1);
        let stored = [
            a[0] + self.handed[0],
            a[1] + self.handed[1],
            a[2] + self.handed[2],
        ];
        self.buf[idx] = Entry { a: stored, dt, psi };
        self.len += 1;
        self.span += dt;
        // Advance the horizon to `D` behind: at most two entries a step (fixed cost), one
        // covariance prediction over both.
        let mut n = 0;
        let mut probe = self.span;
        for k in 0..2 {
            if self.len <= k {
                break;
            }
            let e = self.buf[(self.head + k) & (HISTORY - 1)];
            if probe - e.dt < pp.delay - 0.25 * e.dt {
                break;
            }
            probe -= e.dt;
            n += 1;
        }
        self.pop(pp, n);
    }

    /// Moves the oldest `n` entries into the horizon.
    fn pop(&mut self, pp: &PositionParams, n: usize) {
        let mut total = 0.0f32;
        for _ in 0..n {
            if self.len == 0 {
                break;
            }
            let e = self.buf[self.head & (HISTORY - 1)];
            self.head = (self.head + 1) & (HISTORY - 1);
            self.len -= 1;
            self.span = if self.len == 0 {
                0.0
            } else {
                clamp(self.span - e.dt, 0.0, 1.0e3)
            };
            self.psi_h = e.psi;
            let dt = e.dt;
            for i in 0..3 {
                let [p, v, b, c] = self.xh[i];
                let acc = e.a[i] - self.handed[i] - b;
                let h = 0.5 * dt * dt;
                let dp = v * dt + acc * h - c * h * dt / 3.0;
                let dv = acc * dt - c * h;
                self.xh[i] = [p + dp, v + dv, b + c * dt, c];
                self.now[i][0] -= dp;
                self.now[i][1] -= dv;
            }
            total += dt;
        }
        if total <= 0.0 {
            return;
        }
        let q = [
            0.0,
            pp.accel_noise * pp.accel_noise * total,
            0.0,
            pp.drift_walk * pp.drift_walk * total,
        ];
        for i in 0..3 {
            let mut c = propagate(total, &self.ph[i]);
            let qb = if i == 2 { pp.bias_walk } else { pp.tilt_walk };
            c[1][1] += q[1];
            c[2][2] += qb * qb * total;
            if i != 2 {
                c[3][3] += q[3];
            } else {
                c[3] = [0.0; 4];
                for row in c.iter_mut() {
                    row[3] = 0.0;
                }
            }
            for (d, row) in c.iter_mut().enumerate() {
                row[d] = clamp(row[d], 0.0, 1.0e6);
            }
            self.ph[i] = c;
        }
    }

    /// Queues a checked fix (finite, in range) of age `age` s; `false` when it is too old for
    /// the horizon or the queue is full.
    pub fn add_fix(&mut self, z: &[f32; 3], yaw: Option<f32>, age: f32) -> bool {
        if age.is_nan() || age < 0.0 || age > self.span + LATE_TOLERANCE_S + 0.5 * self.last_dt() {
            return false;
        }
        if let Some(slot) = self.pending.get_mut(self.n_pending) {
            *slot = Pending {
                z: *z,
                yaw: yaw.unwrap_or(0.0),
                has_yaw: yaw.is_some(),
                age,
            };
            self.n_pending += 1;
            true
        } else {
            false
        }
    }

    fn last_dt(&self) -> f32 {
        if self.len == 0 {
            0.0
        } else {
            self.buf[(self.head + self.len - 1) & (HISTORY - 1)].dt
        }
    }

    /// Fuses the newest queued fix the horizon has reached and drops the older due ones, as
    /// EKF2's observation buffers do (`RingBuffer::pop_first_older_than`: the newest sample
    /// older than the fusion horizon is taken and every older one discarded): one fusion per
    /// step whatever arrives, so the step's cost is fixed. In steady flight one fix at most falls
    /// due per step (the sources run at 5-100 Hz against a 1 kHz loop); several fall due together
    /// only after a stalled link delivers a backlog, whose older fixes the newest supersedes.
    pub fn fuse_due(&mut self, pp: &PositionParams) -> FuseReport {
        let mut rep = FuseReport::default();
        let due_age = self.span - 0.5 * self.last_dt();
        let n = self.n_pending.min(PENDING);
        // The newest due fix: the smallest age among the due ones (the later queued on a tie).
        let mut newest: Option<(usize, Pending)> = None;
        for (k, f) in self.pending.iter().take(n).enumerate() {
            if f.age >= due_age && newest.is_none_or(|(_, g)| f.age <= g.age) {
                newest = Some((k, *f));
            }
        }
        let mut fused = false;
        if let Some((_, f)) = newest {
            let (gated, reset) = self.fuse(pp, &f.z);
            rep.gated = gated;
            rep.reset = reset;
            fused = !gated && !reset;
            if f.has_yaw && !gated {
                rep.heading = Some((f.yaw, self.psi_h));
            }
        }
        let newest = newest.map(|(k, _)| k);
        let mut kept = 0;
        for k in 0..n {
            let f = self.pending[k];
            if f.age >= due_age {
                rep.superseded += usize::from(Some(k) != newest);
            } else if let Some(slot) = self.pending.get_mut(kept) {
                *slot = f;
                kept += 1;
            }
        }
        self.n_pending = kept;
        if fused {
            // Hand the horizontal b (moved to now) and c over to the attitude.
            let tau = self.span;
            let mut b = [0.0f32; 2];
            let mut c = [0.0f32; 2];
            for i in 0..2 {
                b[i] = self.xh[i][2] + self.xh[i][3] * tau;
                c[i] = self.xh[i][3];
                self.handed[i] += b[i];
                // The now state integrated a_n - b_h over the buffer; from here a_n is corrected
                // by b (the attitude turns), so nothing moves now.
                self.xh[i][2] = 0.0;
                self.xh[i][3] = 0.0;
            }
            rep.handover = Some((b, c));
        }
        rep
    }

    /// Fuses one fix at the horizon: `(gated, reset)`.
    fn fuse(&mut self, pp: &PositionParams, z: &[f32; 3]) -> (bool, bool) {
        let r = pp.fix_std * pp.fix_std;
        if !self.initialised || self.since_fused > pp.timeout {
            let first = !self.initialised;
            if first {
                // The current state is the horizon's plus the buffer's integral; with the state
                // set from scratch, restart the horizon at now (it falls back to `D` behind
                // as the buffer refills).
                self.len = 0;
                self.span = 0.0;
            }
            for i in 0..3 {
                self.xh[i][0] = z[i];
                if first {
                    self.xh[i] = [z[i], 0.0, 0.0, 0.0];
                    self.now[i] = [0.0, 0.0];
                    self.ph[i] = Self::initial_cov(pp, i);
                }
                let c = &mut self.ph[i];
                for k in 1..4 {
                    c[0][k] = 0.0;
                    c[k][0] = 0.0;
                }
                c[0][0] = r;
                let sv = INITIAL_STD[1];
                c[1][1] = c[1][1].max(sv * sv);
            }
            self.initialised = true;
            self.since_fused = 0.0;
            return (false, true);
        }
        let mut y = [0.0f32; 3];
        let mut s = [0.0f32; 3];
        for i in 0..3 {
            y[i] = z[i] - self.xh[i][0];
            s[i] = self.ph[i][0][0] + r;
            let bound = pp.gate * pp.gate * s[i];
            if bound.is_nan() || y[i] * y[i] > bound {
                return (true, false);
            }
        }
        let f = phi(self.span);
        for i in 0..3 {
            let c = self.ph[i];
            let k = [
                c[0][0] / s[i],
                c[1][0] / s[i],
                c[2][0] / s[i],
                c[3][0] / s[i],
            ];
            let d = [k[0] * y[i], k[1] * y[i], k[2] * y[i], k[3] * y[i]];
            for (x, d) in self.xh[i].iter_mut().zip(&d) {
                *x += d;
            }
            let dn = apply(&f, &d);
            self.now[i][0] += dn[0] - d[0];
            self.now[i][1] += dn[1] - d[1];
            // P -= K P[0, :], kept symmetric.
            let mut n = c;
            for a in 0..4 {
                for b in 0..4 {
                    n[a][b] = c[a][b] - k[a] * c[0][b];
                }
            }
            for a in 0..4 {
                for b in (a + 1)..4 {
                    let m = 0.5 * (n[a][b] + n[b][a]);
                    n[a][b] = m;
                    n[b][a] = m;
                }
                n[a][a] = clamp(n[a][a], 0.0, 1.0e6);
            }
            self.ph[i] = n;
        }
        self.since_fused = 0.0;
        (false, false)
    }

    /// True when the state is finite. `x * 0` is `+-0` for a finite `x` and NaN for an infinite
    /// or NaN one, so the sum of the products is 0 exactly when every value is finite: one
    /// multiply-add per value and no branch (the firmware's estimator step spent 305
    /// instructions here with a test and a branch per value).
    pub fn is_finite(&self) -> bool {
        let flags = self
            .xh
            .iter()
            .flatten()
            .chain(self.ph.iter().flatten().flatten())
            .chain(self.now.iter().flatten())
            .chain(&self.handed)
            .chain([&self.span, &self.psi_h])
            .fold(0.0f32, |acc, v| acc + v * 0.0);
        flags == 0.0
    }
}

impl Default for PositionFilter {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;

    fn params() -> PositionParams {
        PositionParams {
            fix_std: 0.001,
            accel_noise: 0.035,
            tilt_walk: 0.015,
            bias_walk: 3e-3,
            drift_walk: 0.01,
            initial_bc: [0.5, 0.2, 0.1],
            gate: 5.0,
            delay: 0.005,
            timeout: 0.5,
        }
    }

    /// The current state follows a constant-velocity truth with an accelerometer offset: the
    /// output predictor stays on the horizon's estimate (no drift between the two).
    #[test]
    fn output_predictor_stays_consistent() {
        let pp = params();
        let mut f = PositionFilter::new();
        let dt = 0.001f32;
        let v = [0.3f64, -0.2, 0.31];
        let off = [0.05f32, -0.03, 0.1];
        let mut worst: f64 = 0.0;
        for k in 1..=30_000usize {
            let t = k as f64 * 0.001;
            // The attitude takes the handed-over tilt: a_n is corrected by it.
            let a = [off[0] - f.handed[0], off[1] - f.handed[1], off[2]];
            f.predict(&pp, dt, &a, 0.0);
            if k.is_multiple_of(10) {
                let tm = t - 0.005;
                let z = [
                    (v[0] * tm) as f32,
                    (v[1] * tm) as f32,
                    (3.0 + v[2] * tm) as f32,
                ];
                assert!(f.add_fix(&z, None, 0.005));
            }
            let _ = f.fuse_due(&pp);
            if t > 5.0 {
                let (p, _) = f.output();
                let truth = [v[0] * t, v[1] * t, 3.0 + v[2] * t];
                for i in 0..3 {
                    worst = worst.max((p[i] as f64 - truth[i]).abs());
                }
            }
        }
        let (p, _) = f.output();
        assert!(worst < 1e-3, "worst {worst} {p:?} {:?}", f.xh);
    }

    /// `propagate` is the full `Phi P Phi^T` bit for bit on finite covariances (the sign of an
    /// exact zero aside).
    #[test]
    fn propagate_is_the_full_product() {
        let mul = |a: &Mat4, b: &Mat4, bt: bool| -> Mat4 {
            let mut c = [[0.0f32; 4]; 4];
            for i in 0..4 {
                for j in 0..4 {
                    let bj = |k: usize| if bt { b[j][k] } else { b[k][j] };
                    c[i][j] = a[i][0] * bj(0) + a[i][1] * bj(1) + a[i][2] * bj(2) + a[i][3] * bj(3);
                }
            }
            c
        };
        let mut seed = 7u32;
        let mut draw = || {
            seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
            ((seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * 4.0
        };
        for dt in [1e-3f32, 2e-3, 0.01, 0.25] {
            for _ in 0..200 {
                let mut p = [[0.0f32; 4]; 4];
                for i in 0..4 {
                    for j in i..4 {
                        let v = draw() * 10f32.powi((draw() * 2.0) as i32);
                        p[i][j] = v;
                        p[j][i] = v;
                    }
                }
                let f = phi(dt);
                let full = mul(&mul(&f, &p, false), &f, true);
                let fast = propagate(dt, &p);
                for i in 0..4 {
                    for j in 0..4 {
                        assert!(
                            fast[i][j] == full[i][j] && fast[i][j].is_finite(),
                            "dt {dt} [{i}][{j}]: {} vs {}",
                            fast[i][j],
                            full[i][j]
                        );
                    }
                }
            }
        }
    }

    /// One infinite or NaN value anywhere in the state is found, and a finite state passes.
    #[test]
    fn is_finite_finds_any_non_finite_value() {
        let pp = params();
        let mut f = PositionFilter::new();
        f.initialise(&pp, &[1.0e4, -3.0, 2.0], &[0.5, 0.0, -0.1], 0.3);
        assert!(f.is_finite());
        for bad in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN] {
            for k in 0..16 {
                let mut g = f;
                g.ph[k % 3][k % 4][(k / 4) % 4] = bad;
                assert!(!g.is_finite(), "{bad} at {k}");
            }
            let mut g = f;
            g.xh[2][3] = bad;
            assert!(!g.is_finite());
            let mut g = f;
            g.psi_h = bad;
            assert!(!g.is_finite());
            let mut g = f;
            g.span = bad;
            assert!(!g.is_finite());
            let mut g = f;
            g.handed[1] = bad;
            assert!(!g.is_finite());
            let mut g = f;
            g.now[0][1] = bad;
            assert!(!g.is_finite());
        }
        // the largest finite values are finite
        let mut g = f;
        g.ph[0][0][0] = f32::MAX;
        g.xh[1][0] = -f32::MAX;
        assert!(g.is_finite());
    }

    /// A backlog (a stalled link delivering five fixes that fall due in one step) costs one
    /// fusion: the newest is fused, the four older are dropped and counted, and the filter ends
    /// exactly where fusing the newest alone leaves it.
    #[test]
    fn a_backlog_of_due_fixes_fuses_only_the_newest() {
        let pp = params();
        let dt = 0.001f32;
        let mut with_backlog = PositionFilter::new();
        let mut newest_only = PositionFilter::new();
        for f in [&mut with_backlog, &mut newest_only] {
            for _ in 0..20 {
                f.predict(&pp, dt, &[0.0; 3], 0.0);
            }
            assert!(f.add_fix(&[0.0, 0.0, 1.0], None, 0.005));
            for _ in 0..10 {
                f.predict(&pp, dt, &[0.0; 3], 0.0);
                let _ = f.fuse_due(&pp);
            }
        }
        // Fixes of ages 9..5 ms (older ones first, 0.1 mm apart) reach the horizon together.
        for (m, age) in [0.009f32, 0.008, 0.007, 0.006, 0.005].iter().enumerate() {
            let z = [1e-4 * m as f32, 0.0, 1.0];
            assert!(with_backlog.add_fix(&z, None, *age));
        }
        assert!(newest_only.add_fix(&[4e-4, 0.0, 1.0], None, 0.005));
        for f in [&mut with_backlog, &mut newest_only] {
            f.predict(&pp, dt, &[0.0; 3], 0.0);
        }
        let rep = with_backlog.fuse_due(&pp);
        let alone = newest_only.fuse_due(&pp);
        assert_eq!(rep.superseded, 4);
        assert_eq!(alone.superseded, 0);
        assert!(rep.handover.is_some() && !rep.gated, "{rep:?} {alone:?}");
        assert_eq!(with_backlog.output(), newest_only.output());
        assert_eq!(with_backlog.horizon(), newest_only.horizon());
        assert_eq!(with_backlog.bias(), newest_only.bias());
        assert_eq!(with_backlog.position_std(), newest_only.position_std());
        assert_eq!(rep.handover, alone.handover);
    }
}
