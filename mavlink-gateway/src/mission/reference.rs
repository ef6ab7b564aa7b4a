//! The reference generator between mission items: a straight leg from where the reference is to
//! the next goal, travelled with a smooth speed profile (the acceleration rises and falls as a
//! half sine up to `a`, cruise at `v`, the same down to a stop at the goal), as a closed-form
//! function of simulation time.
//!
//! Along the leg of length `D` from `p0` in direction `u` (unit vector), with path coordinate
//! `s(t)`:
//!
//! ```text
//! p(t) = p0 + s(t) u,   v(t) = s'(t) u,   a(t) = s''(t) u
//! speed up   (0 <= tau < T1):  s' = v0 + (vp - v0) (1 - cos(pi tau / T1)) / 2,  T1 = pi (vp - v0) / 2a
//! cruise     (T2):             s' = vp
//! slow down  (T3):             s' = vp (1 + cos(pi tau / T3)) / 2,            T3 = pi vp / 2a
//! peak speed vp = min(v, sqrt((4 a D / pi + v0^2) / 2))     (no cruise when the leg is short)
//! ```
//!
//! so `|s''| <= a`, `s' <= v`, and position, velocity and acceleration are continuous (the
//! acceleration is 0 at every phase change; the jerk is at most `pi a / 2T`). `v` and `a` along
//! the path are the largest that keep every component inside [`Limits`] (horizontal, climb,
//! descent): `v = min(v_xy / |u_xy|, v_z / |u_z|)`, the same for `a`. A leg may start moving
//! (`v0 > 0`): [`Leg::brake`] stops a paused leg in `pi v0^2 / 4a` (its acceleration jumps to
//! the start of the slow-down, 0, if the leg was speeding up).
//!
//! The vehicle feeds the sample to the simulator's hold filter (the critically damped
//! second-order filter every SITL target goes through, `mmuav_sim::sim::HOLD_FILTER_WN` = wn)
//! as `p + 2 v / wn + a / wn^2`, the filter's inverse, so the filter's output, the reference the
//! controller tracks, is `p(t)` itself, with `v(t)` and `a(t)` as its derivatives.

/// Speed and acceleration limits of the reference, m/s and m/s^2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Horizontal speed (MAV_CMD_DO_CHANGE_SPEED changes it).
    pub speed_xy: f32,
    /// Climb speed.
    pub speed_up: f32,
    /// Descent speed.
    pub speed_down: f32,
    /// Horizontal acceleration.
    pub accel_xy: f32,
    /// Vertical acceleration.
    pub accel_z: f32,
}

/// Highest horizontal speed DO_CHANGE_SPEED may ask for, m/s.
pub const MAX_SPEED_XY: f32 = 5.0;
/// Highest climb or descent speed DO_CHANGE_SPEED may ask for, m/s.
pub const MAX_SPEED_Z: f32 = 2.0;

impl Default for Limits {
    /// 2 m/s horizontal, 1 m/s up, 0.7 m/s down, 1 m/s^2 horizontal, 0.5 m/s^2 vertical: well
    /// inside what the paper's vehicle (3.2 kg, 20 N rotors) follows with the arm out.
    fn default() -> Self {
        Self {
            speed_xy: 2.0,
            speed_up: 1.0,
            speed_down: 0.7,
            accel_xy: 1.0,
            accel_z: 0.5,
        }
    }
}

/// One sample of the reference: position, velocity, acceleration (z-up frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// m.
    pub p: [f32; 3],
    /// m/s.
    pub v: [f32; 3],
    /// m/s^2.
    pub a: [f32; 3],
}

/// A straight leg with a trapezoidal speed profile, starting at simulation time `t0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    p0: [f64; 3],
    u: [f64; 3],
    length: f64,
    t0: f64,
    v0: f64,
    vp: f64,
    accel: f64,
    t1: f64,
    t2: f64,
    t3: f64,
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The largest scalar `k` with `k * |u_xy| <= xy` and `k * |u_z| <= z`.
fn along(u: [f64; 3], xy: f64, z: f64) -> f64 {
    let h = (u[0] * u[0] + u[1] * u[1]).sqrt();
    let mut k = f64::INFINITY;
    if h > 1e-9 {
        k = k.min(xy / h);
    }
    if u[2].abs() > 1e-9 {
        k = k.min(z / u[2].abs());
    }
    if k.is_finite() {
        k
    } else {
        xy.min(z)
    }
}

impl Leg {
    /// From `from` at rest to `to` at rest, starting at `t0`. Non-finite or non-positive limits
    /// give a leg that stays at `from` (the caller checks its inputs; this never panics).
    pub fn new(from: [f32; 3], to: [f32; 3], limits: &Limits, t0: f64) -> Self {
        let p0 = from.map(f64::from);
        let d = [0, 1, 2].map(|i| f64::from(to[i]) - p0[i]);
        let length = norm(d);
        let u = if length > 1e-9 {
            d.map(|c| c / length)
        } else {
            [0.0; 3]
        };
        let vz = if u[2] >= 0.0 {
            limits.speed_up
        } else {
            limits.speed_down
        };
        let v = along(u, f64::from(limits.speed_xy), f64::from(vz));
        let a = along(u, f64::from(limits.accel_xy), f64::from(limits.accel_z));
        Self::profile(p0, u, length, t0, 0.0, v, a)
    }

    fn profile(p0: [f64; 3], u: [f64; 3], length: f64, t0: f64, v0: f64, v: f64, a: f64) -> Self {
        use core::f64::consts::PI;
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !(ok(length) && ok(v) && ok(a) && v0.is_finite()) {
            return Self {
                p0,
                u,
                length: 0.0,
                t0,
                v0: 0.0,
                vp: 0.0,
                accel: 1.0,
                t1: 0.0,
                t2: 0.0,
                t3: 0.0,
            };
        }
        let v0 = v0.clamp(0.0, v);
        let vp = v
            .min(((4.0 * a * length / PI + v0 * v0) / 2.0).sqrt())
            .max(v0);
        let t1 = PI * (vp - v0) / (2.0 * a);
        let t3 = PI * vp / (2.0 * a);
        let d1 = 0.5 * (v0 + vp) * t1;
        let d3 = 0.5 * vp * t3;
        let d2 = (length - d1 - d3).max(0.0);
        Self {
            p0,
            u,
            length: d1 + d2 + d3,
            t0,
            v0,
            vp,
            accel: a,
            t1,
            t2: if vp > 0.0 { d2 / vp } else { 0.0 },
            t3,
        }
    }

    /// Duration of the leg, s.
    pub fn duration(&self) -> f64 {
        self.t1 + self.t2 + self.t3
    }

    /// Whether the reference has reached the end at time `t`.
    pub fn done(&self, t: f64) -> bool {
        t >= self.t0 + self.duration()
    }

    /// Where the leg ends.
    pub fn end(&self) -> [f32; 3] {
        [0, 1, 2].map(|i| (self.p0[i] + self.length * self.u[i]) as f32)
    }

    /// Path coordinate, speed and acceleration at time `t`.
    fn path(&self, t: f64) -> (f64, f64, f64) {
        use core::f64::consts::PI;
        let tau = (t - self.t0).max(0.0);
        let (t1, t2, t3, v0, vp) = (self.t1, self.t2, self.t3, self.v0, self.vp);
        let d1 = 0.5 * (v0 + vp) * t1;
        if tau < t1 {
            let (w, x) = (PI / t1, PI * tau / t1);
            let dv = vp - v0;
            (
                v0 * tau + 0.5 * dv * (tau - x.sin() / w),
                v0 + 0.5 * dv * (1.0 - x.cos()),
                0.5 * dv * w * x.sin(),
            )
        } else if tau < t1 + t2 {
            (d1 + vp * (tau - t1), vp, 0.0)
        } else if tau < t1 + t2 + t3 {
            let r = tau - t1 - t2;
            let (w, x) = (PI / t3, PI * r / t3);
            (
                d1 + vp * t2 + 0.5 * vp * (r + x.sin() / w),
                0.5 * vp * (1.0 + x.cos()),
                -0.5 * vp * w * x.sin(),
            )
        } else {
            (self.length, 0.0, 0.0)
        }
    }

    /// The reference at simulation time `t` (before `t0`: the start; after the end: the end).
    pub fn sample(&self, t: f64) -> Sample {
        let (s, sd, sdd) = self.path(t);
        let s = s.min(self.length);
        Sample {
            p: [0, 1, 2].map(|i| (self.p0[i] + s * self.u[i]) as f32),
            v: self.u.map(|c| (sd * c) as f32),
            a: self.u.map(|c| (sdd * c) as f32),
        }
    }

    /// The same motion stopped from time `t` at the leg's deceleration limit (pause): a leg from
    /// the position at `t`, at the speed at `t`, to a stop `pi v^2 / 4a` further on.
    pub fn brake(&self, t: f64) -> Self {
        let (s, sd, _) = self.path(t);
        let p = [0, 1, 2].map(|i| self.p0[i] + s * self.u[i]);
        if self.done(t) || sd <= 0.0 {
            return Self::profile(p, self.u, 0.0, t, 0.0, 0.0, self.accel);
        }
        let stop = core::f64::consts::PI * sd * sd / (4.0 * self.accel);
        Self::profile(p, self.u, stop, t, sd, sd, self.accel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn speed(v: [f32; 3]) -> f32 {
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }

    /// Sampled at 1 ms: starts and ends at rest on the end points, never exceeds the limits
    /// (per component), and the position is the integral of the velocity.
    #[test]
    fn legs_respect_the_limits_and_end_at_rest() {
        let lim = Limits::default();
        for (from, to) in [
            ([0.0, 0.0, 2.0], [20.0, -5.0, 2.0]), // long, horizontal: cruises
            ([0.0, 0.0, 2.0], [0.5, 0.0, 2.0]),   // short: triangular
            ([1.0, 1.0, 0.0], [1.0, 1.0, 5.0]),   // climb
            ([0.0, 0.0, 6.0], [3.0, 4.0, 1.0]),   // descending diagonal
        ] {
            let leg = Leg::new(from, to, &lim, 10.0);
            let (mut t, dt) = (10.0, 1e-3);
            let mut p = leg.sample(t).p;
            assert_eq!(p, from);
            let mut a_prev = leg.sample(t).a;
            while t < 10.0 + leg.duration() + 1.0 {
                let s = leg.sample(t);
                // Continuous acceleration: a 1 ms step changes it by far less than its limit.
                let da = (0..3)
                    .map(|i| (s.a[i] - a_prev[i]).abs())
                    .fold(0.0, f32::max);
                assert!(da < 0.01, "acceleration jumps by {da} at {t}");
                a_prev = s.a;
                let h = (s.v[0].powi(2) + s.v[1].powi(2)).sqrt();
                assert!(h <= lim.speed_xy + 1e-4, "{h} at {t}");
                assert!(s.v[2] <= lim.speed_up + 1e-4 && -s.v[2] <= lim.speed_down + 1e-4);
                let ha = (s.a[0].powi(2) + s.a[1].powi(2)).sqrt();
                assert!(ha <= lim.accel_xy + 1e-4 && s.a[2].abs() <= lim.accel_z + 1e-4);
                for (pi, vi) in p.iter_mut().zip(s.v) {
                    *pi += vi * dt as f32;
                }
                t += dt;
            }
            let end = leg.sample(t);
            let miss = (0..3).map(|i| (end.p[i] - to[i]).abs()).fold(0.0, f32::max);
            assert!(miss < 1e-5, "ends {miss} m from the goal");
            assert_eq!(speed(end.v), 0.0);
            let drift = (0..3).map(|i| (p[i] - to[i]).abs()).fold(0.0, f32::max);
            assert!(drift < 5e-3, "integrated velocity ends {drift} m off");
            assert!(leg.done(t));
        }
    }

    #[test]
    fn a_long_leg_cruises_at_the_speed_limit() {
        let lim = Limits::default();
        let leg = Leg::new([0.0; 3], [20.0, 0.0, 0.0], &lim, 0.0);
        // pi s to reach 2 m/s (pi m), (20 - 2 pi) / 2 s cruise, pi s to stop (pi m).
        let pi = core::f64::consts::PI;
        let want = 2.0 * pi + (20.0 - 2.0 * pi) / 2.0;
        assert!((leg.duration() - want).abs() < 1e-9, "{}", leg.duration());
        assert!((speed(leg.sample(5.0).v) - 2.0).abs() < 1e-6);
        // Peak acceleration half way through the speed-up, 0 at its ends.
        assert!((leg.sample(pi / 2.0).a[0] - 1.0).abs() < 1e-6);
        assert!(leg.sample(pi).a[0].abs() < 1e-6 && leg.sample(0.0).a[0].abs() < 1e-6);
    }

    /// A pause stops the reference from cruise speed in v^2/2a, decelerating at the limit.
    #[test]
    fn brake_stops_within_the_deceleration_limit() {
        let lim = Limits::default();
        let leg = Leg::new([0.0; 3], [20.0, 0.0, 0.0], &lim, 0.0);
        let b = leg.brake(5.0);
        let at = leg.sample(5.0);
        assert_eq!(b.sample(5.0).p, at.p);
        assert!((speed(b.sample(5.0).v) - 2.0).abs() < 1e-6);
        let pi = core::f64::consts::PI;
        assert!((b.duration() - pi).abs() < 1e-9);
        assert!((b.end()[0] - (at.p[0] + pi as f32)).abs() < 1e-4);
        assert!((b.sample(5.0 + pi / 2.0).a[0] + 1.0).abs() < 1e-6);
        // Braking a finished leg stays put.
        let still = leg.brake(100.0);
        assert_eq!(still.duration(), 0.0);
        assert_eq!(still.end(), leg.end());
    }

    #[test]
    fn degenerate_inputs_give_a_leg_that_stays() {
        let lim = Limits::default();
        let zero = Leg::new([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], &lim, 0.0);
        assert_eq!(zero.duration(), 0.0);
        assert_eq!(zero.sample(1.0).p, [1.0, 2.0, 3.0]);
        let bad = Limits {
            speed_xy: f32::NAN,
            ..lim
        };
        let leg = Leg::new([0.0; 3], [5.0, 0.0, 0.0], &bad, 0.0);
        assert!(leg.sample(3.0).p.iter().all(|v| v.is_finite()));
    }
}
