//! Rotor allocation of the hexacopter: `U1..U4 -> F1..F6`, the inverse of (6).
//!
//! The paper only gives the forward map (6):
//! `U1 = l*sqrt(3)/2 (-F2 - F3 + F5 + F6)`, `U2 = l/2 (2F1 + F2 - F3 - 2F4 - F5 + F6)`,
//! `U3 = c_v (F1 - F2 + F3 - F4 + F5 - F6)`, `U4 = F1 + ... + F6`.
//! With rotor effectiveness `e_i` (0 = failed) the map is `A diag(e)`.
//!
//! The inverse is ours (paper-notes, "what the paper does not give"):
//! 1. **Minimum-norm solution**: `F = A^T (A A^T)^-1 U` (the pseudo-inverse of the 4x6 map)
//!    over the working rotors.
//! 2. **Bounds** `[0, F_max]` by redistribution: the rotor that violates its bound most is fixed
//!    at the bound and the rest is re-solved over the remaining rotors ("redistributed
//!    pseudo-inverse", at most 6 rounds). It counts only when it meets the target; where it
//!    finds no bounded solution for a reachable target (near the bounds' corners), the forces
//!    come from the reachable set itself (below).
//! 3. **Priority** (sequential desaturation, as PX4's control_allocator and ArduPilot's yaw
//!    headroom): roll, pitch and thrust are allocated first, without yaw. If they cannot all be
//!    met, roll/pitch are scaled down together (direction kept) to the largest scale reachable
//!    at mid thrust, then thrust is moved from the middle of the rotor range towards the request
//!    as far as that roll/pitch allows. Yaw is added last with whatever headroom is left.
//! 4. **Nearest yaw** when the requested yaw is out of reach with roll, pitch and thrust kept
//!    (too large, or of a sign the remaining rotors cannot give: with rotor 1 failed and no
//!    roll/pitch torque `U3 = -3 c_v F4 <= 0`): the reachable yaw torques form an interval
//!    `[U3_lo, U3_hi]`, and yaw is allocated at `clamp(U3, U3_lo, U3_hi)`: the least
//!    `|yaw error|` with the higher priorities untouched.
//! 5. What could not be delivered is reported in [`Allocation::unallocated`] (`U - A F`).
//!
//! The searches of 3 and the interval of 4 are exact and need no trial solves: the reachable
//! `[U1, U2, U4]` and `[U1, U2, U3, U4]` are zonotopes whose 15 and 20 bounding slabs are built
//! with the effectiveness (`allocation/zonotope.rs`), so each search is one pass of dot products and one
//! division per slab, and a point on the boundary of the roll/pitch/thrust set has unique
//! forces (read off the face; yaw is then fixed). The ends of the yaw interval of 4 are points
//! on faces of the 4-D zonotope, so their forces are read off those faces too (a 3x3 solve;
//! where four rotors span the face, the least-norm point of a segment). Everything is
//! fixed-size and runs a bounded number of operations: at most two redistributions (phase 1
//! and 2, at most 6 rounds each, a 4x4 solve per round; none in phase 2 for a yaw out of
//! reach), seven slab passes and at most two face solves. Rotor sets that do not span the four
//! rows (fewer than four independent working rotors) keep the earlier bisection search (2 x 10
//! trial redistributions) and the linear programme
//! `min / max U3 s.t. A_(1,2,4) diag(e) F = [U1, U2, U4], 0 <= F <= F_max` by its at most 160
//! vertices for the yaw interval. The Gram matrix `A_free A_free^T` of a
//! round depends only on which rotors are free, so each one is eliminated once per allocation
//! (`GRAM_CACHE` of them kept) and later rounds only substitute: the same bits.

// Index loops over rotors and rows read like the equations; keep them.
#![allow(clippy::needless_range_loop)]

mod zonotope;

use crate::math::clamp;
use crate::params::PhysicalParams;
use libm::fabsf;
use zonotope::{Face, Zonotope};

/// Bisection steps of the fallback desaturation search (resolution `2^-10` of the searched
/// range).
const BISECTION_STEPS: usize = 10;

/// Rows of phase 1 (roll, pitch, thrust) and of phase 2 (all four).
const G1: [usize; 3] = [0, 1, 3];
const ALL: [usize; 4] = [0, 1, 2, 3];

/// Where phase 1 ended: the request met, a point inside the reachable set (yaw may still have
/// room), or a point on its boundary (yaw fixed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    Exact,
    Interior,
    Boundary,
}

/// A yaw torque within this of the request counts as met (N m; the `saturated` tolerance of
/// [`RotorAllocator::allocate`] at a zero request).
const YAW_TOL: f32 = 1e-4;

/// The inverse of the 3x3 matrix with columns `c` (by its adjugate), `None` when it is
/// singular or ill-conditioned (determinant below `1e-6` of the product of the column norms).
fn inverse3(c: [[f32; 3]; 3]) -> Option<[[f32; 3]; 3]> {
    // m[r][k] = c[k][r]
    let m = |r: usize, k: usize| c[k][r];
    let cof = |r: usize, k: usize| {
        let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
        let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
        m(r1, k1) * m(r2, k2) - m(r1, k2) * m(r2, k1)
    };
    let det = m(0, 0) * cof(0, 0) + m(0, 1) * cof(0, 1) + m(0, 2) * cof(0, 2);
    let norm = |v: [f32; 3]| libm::sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    let scale = norm(c[0]) * norm(c[1]) * norm(c[2]);
    let regular = fabsf(det) > 1e-6 * scale; // false for NaN too
    if !regular {
        return None;
    }
    // inv[k][r] = cof(r, k) / det
    Some(core::array::from_fn(|k| {
        core::array::from_fn(|r| cof(r, k) / det)
    }))
}

/// The result of one allocation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Allocation {
    /// Rotor force commands `F1..F6`, N, each inside `[0, F_max]` (0 for a failed rotor).
    pub forces: [f32; 6],
    /// `U1..U4` these forces produce through (6) with the current effectiveness.
    pub achieved: [f32; 4],
    /// `U_requested - achieved`.
    pub unallocated: [f32; 4],
    /// True when some part of `U` could not be delivered.
    pub saturated: bool,
}

/// **Ours**: an effectiveness below this counts as a failed rotor (0). A rotor giving under
/// 0.1 % of its force is of no use to the allocation, and columns scaled by much less (the
/// fuzz target `step` found 5e-22) make its Gram matrices underflow to subnormals and its solves
/// return NaN.
pub const MIN_EFFECTIVENESS: f32 = 1e-3;

/// The hexacopter rotor allocator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorAllocator {
    /// The map (6), 4x6, before effectiveness.
    a: [[f32; 6]; 4],
    /// Rotor effectiveness in `[0, 1]`.
    eff: [f32; 6],
    /// `A diag(e)`, kept with the effectiveness: each entry is `a_ri * e_i`, so `b_ri * F_i`
    /// has the bits of `a_ri * e_i * F_i`.
    b: [[f32; 6]; 4],
    f_max: f32,
    /// The wrenches `[U1, U2, U4]` the rotors can give (rebuilt with the effectiveness).
    z3: Zonotope<3, 15>,
    /// The same with yaw, `[U1, U2, U3, U4]`.
    z4: Zonotope<4, 20>,
    /// The working rotors (bit `i`: `e_i > 0`).
    working: u8,
    /// The eliminated Gram matrices of the working rotors over the rows of phase 1 and of all
    /// four (every redistribution's first round; rebuilt with the effectiveness).
    gram_g1: Eliminated,
    gram_all: Eliminated,
    /// Half the thrust of all working rotors at `F_max`, and whether `[0, 0, t_mid]` is in the
    /// roll/pitch/thrust zonotope (phase 1's search starts there).
    t_mid: f32,
    mid_inside: bool,
}

impl RotorAllocator {
    /// An allocator for the geometry `l`, `c_v` and the rotor limit `f_max` of `p`, all rotors
    /// healthy.
    pub fn new(p: &PhysicalParams) -> RotorAllocator {
        let r = p.l * libm::sqrtf(3.0) / 2.0;
        let h = p.l / 2.0;
        let c = p.c_v;
        let a = [
            [0.0, -r, -r, 0.0, r, r],
            [2.0 * h, h, -h, -2.0 * h, -h, h],
            [c, -c, c, -c, c, -c],
            [1.0; 6],
        ];
        let eff = [1.0; 6];
        let mut al = RotorAllocator {
            a,
            eff,
            b: a,
            f_max: p.f_max,
            z3: Self::zonotope3(&a, &eff, p.f_max),
            z4: Self::zonotope4(&a, &eff, p.f_max),
            working: 0,
            gram_g1: Eliminated::EMPTY,
            gram_all: Eliminated::EMPTY,
            t_mid: 0.0,
            mid_inside: false,
        };
        al.rebuild_effective();
        al
    }

    /// `A diag(e)`, the working-rotor mask, its Gram matrices and phase 1's mid thrust, after
    /// the effectiveness changed (the zonotopes already rebuilt).
    fn rebuild_effective(&mut self) {
        for r in 0..4 {
            for i in 0..6 {
                self.b[r][i] = self.a[r][i] * self.eff[i];
            }
        }
        self.working = (0..6)
            .filter(|&i| self.eff[i] > 0.0)
            .fold(0u8, |mask, i| mask | 1 << i);
        self.gram_g1 = self.gram(&G1, self.working);
        self.gram_all = self.gram(&ALL, self.working);
        self.t_mid = 0.5 * self.capacity();
        self.mid_inside = self.z3.contains(&[0.0, 0.0, self.t_mid]);
    }

    fn zonotope3(a: &[[f32; 6]; 4], eff: &[f32; 6], f_max: f32) -> Zonotope<3, 15> {
        Zonotope::new3(
            core::array::from_fn(|k| [a[0][k] * eff[k], a[1][k] * eff[k], a[3][k] * eff[k]]),
            f_max,
        )
    }

    fn zonotope4(a: &[[f32; 6]; 4], eff: &[f32; 6], f_max: f32) -> Zonotope<4, 20> {
        Zonotope::new4(
            core::array::from_fn(|k| core::array::from_fn(|r| a[r][k] * eff[k])),
            f_max,
        )
    }

    /// Sets the rotor effectiveness (each clamped to `[0, 1]`; NaN and anything below
    /// [`MIN_EFFECTIVENESS`] = 0); 0 marks a failed rotor, which then gets no force and the
    /// others take over.
    pub fn set_effectiveness(&mut self, e: [f32; 6]) {
        for (d, s) in self.eff.iter_mut().zip(e) {
            *d = if s.is_finite() && s >= MIN_EFFECTIVENESS {
                clamp(s, 0.0, 1.0)
            } else {
                0.0
            };
        }
        self.z3 = Self::zonotope3(&self.a, &self.eff, self.f_max);
        self.z4 = Self::zonotope4(&self.a, &self.eff, self.f_max);
        self.rebuild_effective();
    }

    /// The current effectiveness.
    pub fn effectiveness(&self) -> [f32; 6] {
        self.eff
    }

    /// True when some rotor is marked failed.
    pub fn has_failed_rotor(&self) -> bool {
        self.eff.contains(&0.0)
    }

    /// Maximum force of one rotor, N.
    pub fn f_max(&self) -> f32 {
        self.f_max
    }

    /// Column `i` of `A diag(e)` (`a_i e_i`, what rotor `i` gives per newton; `i` above 5
    /// reads rotor 6).
    pub fn column(&self, i: usize) -> [f32; 4] {
        let i = i.min(5);
        core::array::from_fn(|r| self.b[r][i])
    }

    /// The forward map (6) with the current effectiveness: `U = A diag(e) F`.
    pub fn forward(&self, f: &[f32; 6]) -> [f32; 4] {
        let mut u = [0.0; 4];
        for (r, ur) in u.iter_mut().enumerate() {
            *ur = (0..6).map(|i| self.b[r][i] * f[i]).sum();
        }
        u
    }

    /// Thrust `t` shared evenly by the `active` rotors, no torque: the best effort when roll,
    /// pitch and thrust cannot all be controlled.
    fn thrust_only(&self, t: f32, active: &[bool; 6]) -> [f32; 6] {
        let mut f = [0.0; 6];
        let cap: f32 = (0..6).map(|i| self.eff[i] * self.f_max).sum();
        if cap > 0.0 {
            let share = clamp(t / cap, 0.0, 1.0) * self.f_max;
            for i in 0..6 {
                if active[i] {
                    f[i] = share;
                }
            }
        }
        f
    }

    /// Allocates `u = [U1, U2, U3, U4]` to the six rotors (see the module doc for the method).
    /// Non-finite components are treated as 0 and reported as unallocated.
    pub fn allocate(&self, u: &[f32; 4]) -> Allocation {
        let mut want = *u;
        for w in want.iter_mut() {
            if !w.is_finite() {
                *w = 0.0;
            }
        }
        let active = self.eff.map(|e| e > 0.0);
        let n_active = active.iter().filter(|&&a| a).count();
        let forces = if n_active < 3 {
            // Not enough rotors to control roll, pitch and thrust: best effort thrust only.
            self.thrust_only(want[3], &active)
        } else {
            let f = self.prioritized(&want);
            // The last guard of "never a non-finite command": should the solves lose every
            // digit (they did on effectiveness of ~1e-22 before MIN_EFFECTIVENESS; fuzz/step),
            // the thrust-only split stands in.
            if f.iter().all(|x| x.is_finite()) {
                f
            } else {
                self.thrust_only(want[3], &active)
            }
        };
        let achieved = self.forward(&forces);
        let mut unallocated = [0.0; 4];
        let mut saturated = false;
        for r in 0..4 {
            unallocated[r] = u[r] - achieved[r];
            if !u[r].is_finite() {
                unallocated[r] = 0.0 - achieved[r];
                saturated = true;
            }
            let tol = 1e-4 * (1.0 + fabsf(want[r]));
            if fabsf(unallocated[r]) > tol {
                saturated = true;
            }
        }
        Allocation {
            forces,
            achieved,
            unallocated,
            saturated,
        }
    }

    /// Sections 3 and 4 of the module doc with exact line searches on the precomputed
    /// zonotopes ([`zonotope`]); the bisection search when the rotors left do not span roll,
    /// pitch, thrust and yaw (fewer than four independent ones).
    fn prioritized(&self, u: &[f32; 4]) -> [f32; 6] {
        if !self.z3.full {
            return self.prioritized_bisection(u);
        }
        let (base, kept, end) = self.phase1(u);
        if end == End::Boundary {
            // On the boundary of the roll/pitch/thrust set the forces are unique (module doc of
            // `zonotope`), so is the yaw: nothing is left to give.
            return base;
        }
        if !self.z4.full {
            return self.phase2_lp(u, base, &kept);
        }
        if u[2] == 0.0 && fabsf(self.row(2, &base)) <= YAW_TOL {
            return base;
        }
        // Phase 2: yaw with what is left. Membership comes first: a request outside the 4-D
        // zonotope cannot be met, so no redistribution is tried for it.
        let x = [kept[0], kept[1], u[2], kept[2]];
        if self.z4.contains(&x) {
            let (f, ok) = self.rpi(&ALL, &x, None);
            if ok {
                return f;
            }
        }
        // The reachable `[U3_lo, U3_hi]` with roll, pitch and thrust kept (module doc, 4).
        let ((y_lo, face_lo), (y_hi, face_hi)) = self.z4.yaw_range(&kept);
        // Out of reach, or missed by the redistribution: the forces of the interval's ends are
        // read off the faces of the 4-D zonotope they lie on; `base` is itself a reachable
        // point, so the interval holds it, and it stands in for an end it reaches beyond.
        let y_base = self.row(2, &base);
        let y = clamp(u[2], y_lo.min(y_base), y_hi.max(y_base));
        let end = |y_end: f32, face: Option<Face>, beyond: bool| {
            if beyond {
                return base;
            }
            face.and_then(|fc| self.z4.face_forces(&[kept[0], kept[1], y_end, kept[2]], fc))
                .unwrap_or(base)
        };
        if fabsf(y - u[2]) > YAW_TOL {
            // The nearest reachable yaw is an end: its point is on the boundary, so are its
            // forces.
            return if u[2] < y {
                end(y_lo, face_lo, y_base < y_lo)
            } else {
                end(y_hi, face_hi, y_base > y_hi)
            };
        }
        let f_lo = end(y_lo, face_lo, y_base < y_lo);
        let f_hi = end(y_hi, face_hi, y_base > y_hi);
        self.yaw_segment(&f_lo, &f_hi, y)
    }

    /// Phase 1 (roll, pitch, thrust) with exact line searches: the forces, the `[U1, U2, U4]`
    /// they give, and where that point lies.
    fn phase1(&self, u: &[f32; 4]) -> ([f32; 6], [f32; 3], End) {
        let p = [u[0], u[1], u[3]];
        let z = &self.z3;
        if z.contains(&p) {
            let (f, ok) = self.rpi(&G1, &p, None);
            if ok {
                return (f, p, End::Exact);
            }
            // Reachable, but the redistribution missed the forces: the ray from the centre.
            return (z.forces(&p), p, End::Interior);
        }
        let t_mid = self.t_mid;
        // 1a: the largest roll/pitch scale feasible at mid thrust.
        let o = [0.0, 0.0, t_mid];
        let (beta, face_a) = if self.mid_inside {
            let (beta, face) = z.exit(&o, &[u[0], u[1], 0.0]);
            (clamp(beta, 0.0, 1.0), face)
        } else {
            (0.0, None)
        };
        let (r, pt) = (beta * u[0], beta * u[1]);
        // 1b: thrust from mid towards the request as far as roll/pitch allow. `q0` is in `Z`
        // (to rounding, which the exit reads as on the boundary) whenever the centre line is.
        let q0 = [r, pt, t_mid];
        let (s, face) = if self.mid_inside {
            let (s, face) = z.exit(&q0, &[0.0, 0.0, u[3] - t_mid]);
            (clamp(s, 0.0, 1.0), face)
        } else {
            (0.0, None)
        };
        if s >= 1.0 {
            let kept = [r, pt, u[3]];
            if let (true, Some(fa)) = (beta < 1.0, face_a) {
                // Roll/pitch scaled to the boundary at mid thrust and still reachable at the
                // requested thrust: still on that face when it is parallel to the thrust axis;
                // the forces are then unique and read off it (a redistribution mostly misses
                // boundary points).
                if z.on_face(&kept, fa) {
                    return (z.face_forces(&kept, fa), kept, End::Boundary);
                }
            }
            let (f, ok) = self.rpi(&G1, &kept, None);
            let f = if ok { f } else { z.forces(&kept) };
            return (f, kept, End::Interior);
        }
        let kept = [r, pt, t_mid + s * (u[3] - t_mid)];
        // On the face the thrust search stopped at.
        let f = match face {
            Some(face) if s > 0.0 => z.face_forces(&kept, face),
            _ => z.forces(&kept),
        };
        (f, kept, End::Boundary)
    }

    /// The thrust all working rotors give at `F_max`.
    fn capacity(&self) -> f32 {
        (0..6)
            .map(|i| {
                if self.eff[i] > 0.0 {
                    self.eff[i] * self.f_max
                } else {
                    0.0
                }
            })
            .sum()
    }

    /// The forces of least and of greatest yaw with roll, pitch and thrust `kept` (the
    /// vertices of [`Self::yaw_extremes`]), `base` (a reachable point) standing in where it
    /// reaches further or an extreme is missing.
    fn yaw_ends(&self, kept: &[f32; 3], base: &[f32; 6]) -> ([f32; 6], [f32; 6]) {
        let (mut f_lo, mut f_hi) = self.yaw_extremes(kept).unwrap_or((*base, *base));
        let y_base = self.row(2, base);
        if y_base < self.row(2, &f_lo) {
            f_lo = *base;
        }
        if y_base > self.row(2, &f_hi) {
            f_hi = *base;
        }
        (f_lo, f_hi)
    }

    /// The yaw fallback (module doc, 4): the redistribution found no bounded solution for
    /// yaw `y` although one exists: the point with that yaw of the segment between the two
    /// yaw extremes `f_lo`, `f_hi` (the feasible set is convex).
    fn yaw_segment(&self, f_lo: &[f32; 6], f_hi: &[f32; 6], y: f32) -> [f32; 6] {
        let (y_lo, y_hi) = (self.row(2, f_lo), self.row(2, f_hi));
        let y = clamp(y, y_lo, y_hi);
        let s = if y_hi > y_lo {
            (y - y_lo) / (y_hi - y_lo)
        } else {
            0.0
        };
        core::array::from_fn(|i| clamp(f_lo[i] + s * (f_hi[i] - f_lo[i]), 0.0, self.f_max))
    }

    /// The bisection search (3 x 10 steps): for rotor sets whose zonotopes are not
    /// full-dimensional, and the reference the exact searches are tested against. Out of line,
    /// like [`Self::phase2_lp`]: their Gram caches (0.6 KB each) stay off the stack of the
    /// exact searches.
    #[inline(never)]
    fn prioritized_bisection(&self, u: &[f32; 4]) -> [f32; 6] {
        let mut g1 = GramCache::new();
        // Phase 1: roll, pitch, thrust.
        let (mut base, exact) = self.rpi(&G1, &[u[0], u[1], u[3]], Some(&mut g1));
        let mut kept = [u[0], u[1], u[3]];
        if !exact {
            let cap = self.capacity();
            let t_mid = 0.5 * cap;
            // 1a: the largest roll/pitch scale feasible at mid thrust.
            let mut beta = 1.0;
            let (f_mid, ok_mid) = self.rpi(&G1, &[u[0], u[1], t_mid], Some(&mut g1));
            let mut best = f_mid;
            if !ok_mid {
                let (f0, ok0) = self.rpi(&G1, &[0.0, 0.0, t_mid], Some(&mut g1));
                best = f0;
                let (mut lo, mut hi) = (0.0f32, 1.0f32);
                if ok0 {
                    for _ in 0..BISECTION_STEPS {
                        let mid = 0.5 * (lo + hi);
                        let (f, ok) =
                            self.rpi(&G1, &[mid * u[0], mid * u[1], t_mid], Some(&mut g1));
                        if ok {
                            lo = mid;
                            best = f;
                        } else {
                            hi = mid;
                        }
                    }
                }
                beta = lo;
            }
            // 1b: move thrust from mid towards the request as far as roll/pitch allow.
            let (r, p) = (beta * u[0], beta * u[1]);
            let (mut lo, mut hi) = (0.0f32, 1.0f32); // fraction of the way t_mid -> u4
            let (f_full, ok_full) = self.rpi(&G1, &[r, p, u[3]], Some(&mut g1));
            if ok_full {
                best = f_full;
                lo = 1.0;
            } else {
                for _ in 0..BISECTION_STEPS {
                    let mid = 0.5 * (lo + hi);
                    let (f, ok) =
                        self.rpi(&G1, &[r, p, t_mid + mid * (u[3] - t_mid)], Some(&mut g1));
                    if ok {
                        lo = mid;
                        best = f;
                    } else {
                        hi = mid;
                    }
                }
            }
            kept = [r, p, t_mid + lo * (u[3] - t_mid)];
            base = best;
        }
        self.phase2_lp(u, base, &kept)
    }

    /// Phase 2 of the bisection search: yaw with what is left, the reachable yaw interval
    /// from the vertices of its linear programme.
    #[inline(never)]
    fn phase2_lp(&self, u: &[f32; 4], base: [f32; 6], kept: &[f32; 3]) -> [f32; 6] {
        let mut all = GramCache::new();
        if u[2] == 0.0 && fabsf(self.row(2, &base)) <= YAW_TOL {
            return base;
        }
        let (f, ok) = self.rpi(&ALL, &[kept[0], kept[1], u[2], kept[2]], Some(&mut all));
        if ok {
            return f;
        }
        // 2b (module doc, 4): the requested yaw is out of reach with roll, pitch and thrust
        // kept (too large, or of a sign the remaining rotors cannot give): the nearest
        // reachable yaw instead. `base` is itself a reachable point (the phase-1 solution), so
        // the range holds it.
        let (f_lo, f_hi) = self.yaw_ends(kept, &base);
        let y = clamp(u[2], self.row(2, &f_lo), self.row(2, &f_hi));
        let (f, ok) = self.rpi(&ALL, &[kept[0], kept[1], y, kept[2]], Some(&mut all));
        if ok {
            return f;
        }
        self.yaw_segment(&f_lo, &f_hi, y)
    }
    /// Row `r` of the forward map (6) with the current effectiveness, applied to `f`.
    fn row(&self, r: usize, f: &[f32; 6]) -> f32 {
        (0..6).map(|i| self.b[r][i] * f[i]).sum()
    }

    /// The forces of least and of greatest yaw torque `U3` among those that give exactly
    /// `k = [U1, U2, U4]` inside the bounds `[0, F_max]` (failed rotors at 0); `None` when no
    /// force does.
    ///
    /// This is the linear programme `min / max U3(F)` subject to `A_(1,2,4) diag(e) F = k`,
    /// `0 <= F <= F_max`, solved exactly by visiting its vertices: a vertex has three basic
    /// rotors whose forces solve the 3x3 system, the others at a bound. At most
    /// `C(6,3) * 2^3 = 160` candidates, each a 3x3 product with the basis inverse (one inverse
    /// per basis). Only the bisection path calls it (rotor sets whose 4-D zonotope is not
    /// full-dimensional) and the test of the face solves.
    fn yaw_extremes(&self, k: &[f32; 3]) -> Option<([f32; 6], [f32; 6])> {
        const ROWS: [usize; 3] = [0, 1, 3];
        let slack = 1e-5 * self.f_max;
        // Rotor indices here are all below 6 (loop ranges, and `others` holds the complement
        // of a basis); `min(5)` and `get` only restate that without a bounds-check panic path
        // in the firmware (`benches/mcu/check-panics.sh`). The same bits.
        let col = |i: usize| {
            let i = i.min(5);
            ROWS.map(|r| self.b[r][i])
        };
        let mut best: Option<(f32, [f32; 6], f32, [f32; 6])> = None;
        for b0 in 0..6 {
            for b1 in b0 + 1..6 {
                for b2 in b1 + 1..6 {
                    let basis = [b0, b1, b2];
                    if basis
                        .iter()
                        .any(|&i| self.eff.get(i).is_none_or(|&e| e <= 0.0))
                    {
                        continue;
                    }
                    let Some(inv) = inverse3([col(b0), col(b1), col(b2)]) else {
                        continue;
                    };
                    let others: [usize; 3] = {
                        let mut o = [0usize; 3];
                        let mut n = 0;
                        for i in 0..6 {
                            if !basis.contains(&i) {
                                if let Some(slot) = o.get_mut(n) {
                                    *slot = i;
                                }
                                n += 1;
                            }
                        }
                        o
                    };
                    for bounds in 0u8..8 {
                        let mut f = [0.0f32; 6];
                        let mut skip = false;
                        for (j, &i) in others.iter().enumerate() {
                            let i = i.min(5);
                            if bounds & (1 << j) != 0 {
                                if self.eff[i] <= 0.0 {
                                    skip = true; // a failed rotor stays at 0
                                }
                                f[i] = self.f_max;
                            }
                        }
                        if skip {
                            continue;
                        }
                        let mut t = *k;
                        for &i in &others {
                            let i = i.min(5);
                            let c = col(i);
                            for r in 0..3 {
                                t[r] -= c[r] * f[i];
                            }
                        }
                        let mut inside = true;
                        for (j, &i) in basis.iter().enumerate() {
                            let i = i.min(5);
                            let v = inv[j][0] * t[0] + inv[j][1] * t[1] + inv[j][2] * t[2];
                            if !(v >= -slack && v <= self.f_max + slack) {
                                inside = false;
                            }
                            f[i] = clamp(v, 0.0, self.f_max);
                        }
                        if !inside {
                            continue;
                        }
                        let y = self.row(2, &f);
                        best = Some(match best {
                            None => (y, f, y, f),
                            Some((lo, f_lo, hi, f_hi)) => {
                                let (lo, f_lo) = if y < lo { (y, f) } else { (lo, f_lo) };
                                let (hi, f_hi) = if y > hi { (y, f) } else { (hi, f_hi) };
                                (lo, f_lo, hi, f_hi)
                            }
                        });
                    }
                }
            }
        }
        best.map(|(_, f_lo, _, f_hi)| (f_lo, f_hi))
    }

    /// The eliminated Gram matrix `A_free A_free^T` over the rows `rows` of `A diag(e)`, the
    /// free rotors the bits of `free`.
    fn gram<const R: usize>(&self, rows: &[usize; R], free: u8) -> Eliminated {
        let mut m = [[0.0f32; 4]; 4];
        for a in 0..R {
            for b in 0..R {
                m[a][b] = (0..6)
                    .filter(|&i| free & (1 << i) != 0)
                    .map(|i| {
                        // (a e) a e, in the order of the product as written before `b`: the
                        // same bits
                        self.b[rows[a]][i] * self.a[rows[b]][i] * self.eff[i]
                    })
                    .sum();
            }
        }
        Eliminated::new::<R>(m)
    }

    /// Redistributed pseudo-inverse over the rows `rows` of `A diag(e)` for `target`.
    /// Returns the forces (always inside the bounds) and whether they meet `target` exactly.
    /// `cache` keeps the eliminated Gram matrix of each set of free rotors met so far with
    /// these `rows` (the bisection search meets the same few sets again and again; the exact
    /// searches never meet one twice and pass none).
    fn rpi<const R: usize>(
        &self,
        rows: &[usize; R],
        target: &[f32; R],
        mut cache: Option<&mut GramCache>,
    ) -> ([f32; 6], bool) {
        // fixed[i] = Some(force) for failed rotors and rotors clamped at a bound
        let mut fixed: [Option<f32>; 6] = [None; 6];
        for (i, fx) in fixed.iter_mut().enumerate() {
            if self.eff[i] <= 0.0 {
                *fx = Some(0.0);
            }
        }
        let mut f = [0.0f32; 6];
        for _round in 0..=6 {
            // residual target after the fixed rotors
            let mut t = [0.0f32; 4];
            for k in 0..R {
                let r = rows[k];
                let fixed_part: f32 = (0..6)
                    .filter_map(|i| fixed[i].map(|v| self.b[r][i] * v))
                    .sum();
                t[k] = target[k] - fixed_part;
            }
            // A_free A_free^T y = t, F_free = A_free^T y
            let free = (0..6)
                .filter(|&i| fixed[i].is_none())
                .fold(0u8, |mask, i| mask | 1 << i);
            // The first round's set (every working rotor free) was eliminated with the
            // effectiveness.
            let gram = if free == self.working && rows[..] == G1[..] {
                self.gram_g1
            } else if free == self.working && rows[..] == ALL[..] {
                self.gram_all
            } else if let Some(c) = cache.as_deref_mut() {
                c.get(free, || self.gram(rows, free))
            } else {
                self.gram(rows, free)
            };
            let Some(y) = gram.solve::<R>(t) else {
                // free rotors no longer span the rows: keep the fixed ones, report not exact
                for i in 0..6 {
                    f[i] = clamp(fixed[i].unwrap_or(0.0), 0.0, self.f_max);
                }
                return (f, false);
            };
            for i in 0..6 {
                f[i] = match fixed[i] {
                    Some(v) => v,
                    None => (0..R).map(|k| self.b[rows[k]][i] * y[k]).sum(),
                };
            }
            // worst bound violation among free rotors
            let slack = 1e-5 * self.f_max;
            let mut worst: Option<(usize, f32, f32)> = None;
            for i in 0..6 {
                if fixed[i].is_some() {
                    continue;
                }
                let (viol, bound) = if f[i] < -slack {
                    (-f[i], 0.0)
                } else if f[i] > self.f_max + slack {
                    (f[i] - self.f_max, self.f_max)
                } else {
                    continue;
                };
                if worst.is_none_or(|(_, v, _)| viol > v) {
                    worst = Some((i, viol, bound));
                }
            }
            match worst {
                None => {
                    // An elimination that passed its pivot test on a nearly singular Gram
                    // matrix (fewer free rotors than rows) can give bounded forces that miss the
                    // target: only a met target counts.
                    let met = (0..R).all(|k| {
                        let r = rows[k];
                        let got: f32 = (0..6).map(|i| self.b[r][i] * f[i]).sum();
                        fabsf(got - target[k]) <= 1e-4 * (1.0 + fabsf(target[k]))
                    });
                    for v in f.iter_mut() {
                        *v = clamp(*v, 0.0, self.f_max);
                    }
                    let ok = met && f.iter().all(|v| v.is_finite());
                    return (f, ok);
                }
                Some((i, _, bound)) => fixed[i] = Some(bound),
            }
        }
        for v in f.iter_mut() {
            *v = if v.is_finite() {
                clamp(*v, 0.0, self.f_max)
            } else {
                0.0
            };
        }
        (f, false)
    }
}

/// Gram matrices kept per allocation: one per set of free rotors, replaced round-robin when
/// full (which costs time, never a different result). It pays in the bisection search, whose
/// trial solves meet the same few sets again and again: measured on the Cortex-M4F's 300
/// desaturating demands (`allocation_worst`, max instructions, when every allocation used it,
/// at 3014120): 4 kept 171 k, 8 104 k, 16 93 k, none 196 k; each 8 entries cost ~0.6 KB of
/// stack. The exact searches redistribute at most once per phase, so they never reuse one and
/// keep none (the firmware build zeroed each cache's 616 bytes, about 220 instructions, and
/// copied every entry in and out).
const GRAM_CACHE: usize = 8;

/// The `N x N` system in the top-left of `m` after Gaussian elimination with partial pivoting,
/// kept so that every right-hand side of one allocation reuses it: the upper triangle is `U`,
/// the entries below the diagonal hold the row multipliers (swapped with their rows, as in
/// LAPACK's `getrf`). The same operations as eliminating the matrix and the right-hand side
/// together, so the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Eliminated {
    lu: [[f32; 4]; 4],
    /// Row swapped into place at each column.
    piv: [u8; 4],
    /// False when a pivot is below `1e-9` of the largest diagonal (rank deficient).
    ok: bool,
}

impl Eliminated {
    const EMPTY: Eliminated = Eliminated {
        lu: [[0.0; 4]; 4],
        piv: [0, 1, 2, 3],
        ok: false,
    };

    fn new<const N: usize>(mut m: [[f32; 4]; 4]) -> Eliminated {
        let mut e = Eliminated::EMPTY;
        let scale = (0..N).map(|i| fabsf(m[i][i])).fold(0.0f32, f32::max);
        if scale.is_nan() || scale <= 0.0 || scale.is_infinite() {
            return e;
        }
        for col in 0..N {
            let mut piv = col;
            for r in col + 1..N {
                if fabsf(m[r][col]) > fabsf(m[piv][col]) {
                    piv = r;
                }
            }
            if fabsf(m[piv][col]) <= 1e-9 * scale {
                return e;
            }
            m.swap(col, piv);
            e.piv[col] = piv as u8;
            for r in col + 1..N {
                let k = m[r][col] / m[col][col];
                for c in col..N {
                    m[r][c] -= k * m[col][c];
                }
                m[r][col] = k; // eliminated entry: keep the multiplier there
            }
        }
        e.lu = m;
        e.ok = true;
        e
    }

    /// `x` with `M x = b`; `None` when `M` was rank deficient.
    fn solve<const N: usize>(&self, mut b: [f32; 4]) -> Option<[f32; 4]> {
        if !self.ok {
            return None;
        }
        let m = &self.lu;
        // The row swaps first (later swaps moved the stored multipliers with their rows), then
        // the multipliers: each row meets the same operations, in the same order, as when the
        // right-hand side is eliminated alongside the matrix.
        for col in 0..N {
            // `min` only restates what `new` guarantees (piv < N), without a bounds check.
            b.swap(col, usize::from(self.piv[col]).min(N - 1));
        }
        for col in 0..N {
            for r in col + 1..N {
                b[r] -= m[r][col] * b[col];
            }
        }
        let mut x = [0.0f32; 4];
        for r in (0..N).rev() {
            let s: f32 = (r + 1..N).map(|c| m[r][c] * x[c]).sum();
            x[r] = (b[r] - s) / m[r][r];
        }
        Some(x)
    }
}

/// The [`Eliminated`] Gram matrices of one allocation, by set of free rotors (bit `i` = rotor
/// `i` free); only the bisection search keeps one.
struct GramCache {
    entries: heapless::Vec<(u8, Eliminated), GRAM_CACHE>,
    next: usize,
}

impl GramCache {
    fn new() -> GramCache {
        GramCache {
            entries: heapless::Vec::new(),
            next: 0,
        }
    }

    /// The entry for `free`, built by `build` when absent.
    fn get(&mut self, free: u8, build: impl FnOnce() -> Eliminated) -> Eliminated {
        if let Some((_, g)) = self.entries.iter().find(|(f, _)| *f == free) {
            return *g;
        }
        let g = build();
        if let Err(entry) = self.entries.push((free, g)) {
            // Full: replace round-robin.
            if let Some(slot) = self.entries.get_mut(self.next % GRAM_CACHE) {
                *slot = entry;
            }
            self.next = (self.next + 1) % GRAM_CACHE;
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// fuzz/step's input: effectiveness of ~1e-22 on two rotors made every solve NaN, and the
    /// safe command carried NaN forces. Below MIN_EFFECTIVENESS a rotor counts as failed.
    #[test]
    fn tiny_effectiveness_counts_as_failed_and_forces_stay_finite() {
        let p = PhysicalParams::default();
        let mut al = RotorAllocator::new(&p);
        al.set_effectiveness([0.0, 0.0, 1.109932e-5, -0.867, 5.161607e-22, 5.16524e-22]);
        assert_eq!(al.effectiveness(), [0.0; 6]);
        for u in [[0.0, 0.0, 0.0, 35.0], [1.0, -2.0, 0.3, 50.0], [0.0; 4]] {
            let a = al.allocate(&u);
            assert!(
                a.forces
                    .iter()
                    .all(|f| f.is_finite() && (0.0..=p.f_max).contains(f)),
                "{a:?}"
            );
            assert!(a.achieved.iter().all(|x| x.is_finite()), "{a:?}");
        }
        al.set_effectiveness([1.0, 1.0, 1.0, 0.999e-3, 1e-3, 1.0]);
        assert_eq!(al.effectiveness(), [1.0, 1.0, 1.0, 0.0, 1e-3, 1.0]);
        assert!(al
            .allocate(&[0.0, 0.0, 0.0, 35.0])
            .forces
            .iter()
            .all(|f| f.is_finite()));
    }

    /// Small deterministic generator (xorshift) so the test needs no dependency.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }

        /// Rotor forces for the effectiveness `e`: 0 on a failed rotor, else 0 (a fifth),
        /// 15 N (a fifth) or uniform in [0, 15] N, so faces and vertices are hit too.
        fn forces(&mut self, e: &[f32; 6]) -> [f32; 6] {
            core::array::from_fn(|i| {
                let x = self.next();
                if e[i] == 0.0 || x < 0.2 {
                    0.0
                } else if x > 0.8 {
                    15.0
                } else {
                    15.0 * self.next()
                }
            })
        }
    }

    fn alloc() -> RotorAllocator {
        RotorAllocator::new(&PhysicalParams::default())
    }

    fn close(a: f32, b: f32, scale: f32) -> bool {
        fabsf(a - b) <= 1e-4 * (1.0 + scale)
    }

    #[test]
    fn random_feasible_u_is_reproduced() {
        let al = alloc();
        let mut rng = Rng(0x1234_5678_9abc_def1);
        for _ in 0..2000 {
            // forces strictly inside the bounds make a feasible U
            let f: [f32; 6] = core::array::from_fn(|_| 1.0 + 13.0 * rng.next());
            let u = al.forward(&f);
            let a = al.allocate(&u);
            for r in 0..4 {
                assert!(close(a.achieved[r], u[r], fabsf(u[r])), "{u:?} -> {a:?}");
            }
            assert!(!a.saturated, "{u:?} -> {a:?}");
            assert!(a.forces.iter().all(|&v| (0.0..=15.0).contains(&v)));
        }
    }

    #[test]
    fn hover_is_uniform() {
        let al = alloc();
        let a = al.allocate(&[0.0, 0.0, 0.0, 36.0]);
        for f in a.forces {
            assert!((f - 6.0).abs() < 1e-5);
        }
    }

    #[test]
    fn yaw_is_given_up_before_roll_pitch_thrust() {
        let al = alloc();
        // feasible roll/pitch/thrust, far too much yaw
        let u = [1.0, -0.8, 50.0, 40.0];
        let a = al.allocate(&u);
        assert!(a.saturated);
        assert!(close(a.achieved[0], u[0], 1.0));
        assert!(close(a.achieved[1], u[1], 1.0));
        assert!(close(a.achieved[3], u[3], 40.0));
        assert!(a.achieved[2] > 0.0 && a.achieved[2] < u[2]);
        assert!(a.forces.iter().all(|&v| (0.0..=15.0).contains(&v)));
    }

    #[test]
    fn thrust_is_given_up_before_roll_pitch() {
        let al = alloc();
        // thrust above the 90 N capacity with a roll request
        let u = [2.0, 0.0, 0.0, 120.0];
        let a = al.allocate(&u);
        assert!(a.saturated);
        assert!(close(a.achieved[0], 2.0, 2.0), "{a:?}");
        assert!(close(a.achieved[1], 0.0, 1.0), "{a:?}");
        assert!(a.achieved[3] < 90.0 && a.achieved[3] > 60.0, "{a:?}");
        // roll/pitch too large for any thrust: scaled down, direction kept
        let u = [20.0, 10.0, 0.0, 40.0];
        let a = al.allocate(&u);
        assert!(a.saturated);
        let ratio = a.achieved[0] / a.achieved[1];
        assert!((ratio - 2.0).abs() < 0.05, "{a:?}");
    }

    #[test]
    fn one_failed_rotor_still_meets_thrust_and_roll_pitch() {
        for failed in 0..6 {
            let mut al = alloc();
            let mut e = [1.0; 6];
            e[failed] = 0.0;
            al.set_effectiveness(e);
            assert!(al.has_failed_rotor());
            let mut rng = Rng(77 + failed as u64);
            let mut met = 0;
            for _ in 0..300 {
                let u = [
                    (rng.next() - 0.5) * 1.0,
                    (rng.next() - 0.5) * 1.0,
                    (rng.next() - 0.5) * 0.2,
                    30.0 + 10.0 * rng.next(),
                ];
                let a = al.allocate(&u);
                assert_eq!(a.forces[failed], 0.0);
                assert!(a.forces.iter().all(|&v| (0.0..=15.0).contains(&v)));
                assert!(
                    close(a.achieved[0], u[0], 1.0),
                    "rotor {failed}: {u:?} -> {a:?}"
                );
                assert!(
                    close(a.achieved[1], u[1], 1.0),
                    "rotor {failed}: {u:?} -> {a:?}"
                );
                assert!(
                    close(a.achieved[3], u[3], u[3]),
                    "rotor {failed}: {u:?} -> {a:?}"
                );
                if close(a.achieved[2], u[2], 1.0) {
                    met += 1;
                }
            }
            // yaw is the axis that suffers; most small yaw requests still fit
            assert!(met > 100, "rotor {failed}: yaw met {met}/300");
        }
    }

    /// The Gram cache changes the cost, never the result: a shared cache that fills up and
    /// evicts gives the same bits as a fresh one for every call.
    #[test]
    fn gram_cache_never_changes_a_result() {
        let mut rng = Rng(0x0bad_cafe_f00d_d00d);
        for failed in [None, Some(2)] {
            let mut al = alloc();
            if let Some(i) = failed {
                let mut e = [1.0; 6];
                e[i] = 0.0;
                al.set_effectiveness(e);
            }
            let (mut g1, mut all) = (GramCache::new(), GramCache::new());
            for _ in 0..3000 {
                let s = 20.0 * rng.next();
                let t3 = [
                    s * (rng.next() - 0.5),
                    s * (rng.next() - 0.5),
                    120.0 * rng.next(),
                ];
                let t4 = [t3[0], t3[1], 0.3 * s * (rng.next() - 0.5), t3[2]];
                let shared = al.rpi(&[0, 1, 3], &t3, Some(&mut g1));
                let fresh = al.rpi(&[0, 1, 3], &t3, None);
                assert_eq!(shared.0.map(f32::to_bits), fresh.0.map(f32::to_bits));
                assert_eq!(shared.1, fresh.1);
                let shared = al.rpi(&[0, 1, 2, 3], &t4, Some(&mut all));
                let fresh = al.rpi(&[0, 1, 2, 3], &t4, None);
                assert_eq!(shared.0.map(f32::to_bits), fresh.0.map(f32::to_bits));
                assert_eq!(shared.1, fresh.1);
            }
            assert!(all.entries.is_full(), "the test must reach eviction");
        }
    }

    /// The Gram matrices precomputed with the effectiveness change the cost, never the
    /// result: the same bits as an allocator that eliminates every round's matrix itself.
    #[test]
    fn precomputed_grams_never_change_a_result() {
        let mut rng = Rng(0x9a11_0c8e_d000_0003);
        for e in [
            [1.0; 6],
            [0.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            [1.0, 0.6, 1.0, 1.0, 0.8, 1.0],
        ] {
            let mut al = alloc();
            al.set_effectiveness(e);
            let mut plain = al;
            plain.working = 0xff; // no free set matches: every round eliminates its own
            for _ in 0..3000 {
                let k = 3.0 * rng.next();
                let u = [
                    k * 15.0 * (rng.next() - 0.5),
                    k * 15.0 * (rng.next() - 0.5),
                    k * 3.0 * (rng.next() - 0.5),
                    100.0 * rng.next(),
                ];
                let (a, b) = (al.allocate(&u), plain.allocate(&u));
                assert_eq!(
                    a.forces.map(f32::to_bits),
                    b.forces.map(f32::to_bits),
                    "{u:?}"
                );
            }
        }
    }

    /// Issue 10's case: rotor 1 failed, hover thrust (3.62 kg), a positive yaw request. Positive
    /// yaw is out of reach without roll/pitch torque (`U3 = -3 c_v F4`), so the nearest yaw is
    /// zero, with rotor 4 at zero: `[0, 8.88, 8.88, 0, 8.88, 8.88]` N, not the phase-1
    /// `[0, 9.86, 5.92, 3.95, 5.92, 9.86]` N that gives `U3 = -0.71 N m`.
    #[test]
    fn rotor_1_failed_wrong_sign_yaw_gets_zero_yaw() {
        let mut al = alloc();
        al.set_effectiveness([0.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
        let t = PhysicalParams::default().total_mass() * 9.81;
        for yaw in [0.05, 0.3, 2.0, 0.0] {
            let a = al.allocate(&[0.0, 0.0, yaw, t]);
            assert!(fabsf(a.achieved[2]) < 1e-4, "yaw {yaw}: {a:?}");
            assert!(close(a.achieved[0], 0.0, 1.0), "{a:?}");
            assert!(close(a.achieved[1], 0.0, 1.0), "{a:?}");
            assert!(close(a.achieved[3], t, t), "{a:?}");
            let want = [0.0, t / 4.0, t / 4.0, 0.0, t / 4.0, t / 4.0];
            for (f, w) in a.forces.iter().zip(want) {
                assert!(fabsf(f - w) < 1e-3, "yaw {yaw}: {a:?}");
            }
            assert!(fabsf(a.forces[1] - 8.88) < 0.01, "{a:?}");
            assert_eq!(a.saturated, yaw != 0.0);
        }
        // the feasible sign is still met exactly
        let a = al.allocate(&[0.0, 0.0, -0.3, t]);
        assert!(close(a.achieved[2], -0.3, 1.0) && !a.saturated, "{a:?}");
    }

    /// Plain saturation, all rotors healthy, no roll/pitch: `U3 = c_v (2 S_odd - U4)` with
    /// `S_odd = F1 + F3 + F5 <= min(U4, 3 F_max)`, so the reachable yaw is exactly
    /// `+-c_v (2 min(U4, 3 F_max) - U4)`; a larger request gets that, with its own sign.
    #[test]
    fn saturated_yaw_gets_the_largest_reachable_yaw() {
        let al = alloc();
        let p = PhysicalParams::default();
        for t in [20.0f32, 36.0, 44.0, 60.0, 80.0] {
            let y_max = p.c_v * (2.0 * t.min(3.0 * p.f_max) - t);
            for sign in [1.0f32, -1.0] {
                let a = al.allocate(&[0.0, 0.0, sign * 10.0, t]);
                assert!(a.saturated);
                assert!(fabsf(a.achieved[2] - sign * y_max) < 1e-4, "T {t}: {a:?}");
                assert!(close(a.achieved[0], 0.0, 1.0), "{a:?}");
                assert!(close(a.achieved[1], 0.0, 1.0), "{a:?}");
                assert!(close(a.achieved[3], t, t), "{a:?}");
            }
        }
    }

    /// Whatever is requested, no force inside the bounds that gives the same roll, pitch and
    /// thrust comes closer to the requested yaw: every random force vector (many entries at a
    /// bound, so near the vertices) is a witness the allocator must match or beat.
    #[test]
    fn no_feasible_force_comes_closer_to_the_requested_yaw() {
        let mut rng = Rng(0x5eed_0f0a_1100_0001);
        for failed in [None, Some(0), Some(3), Some(4)] {
            let mut al = alloc();
            let mut e = [1.0; 6];
            if let Some(i) = failed {
                e[i] = 0.0;
            }
            al.set_effectiveness(e);
            let mut checked = 0;
            for _ in 0..2000 {
                let f = rng.forces(&e);
                let w = al.forward(&f);
                let yaw = w[2] + 3.0 * (rng.next() - 0.5);
                let a = al.allocate(&[w[0], w[1], yaw, w[3]]);
                // The witness only bounds the yaw when phase 1 kept roll, pitch and thrust,
                // which it must (the witness shows they are reachable), checked below.
                if ![0, 1, 3]
                    .into_iter()
                    .all(|r| close(a.achieved[r], w[r], fabsf(w[r])))
                {
                    continue;
                }
                checked += 1;
                assert!(
                    fabsf(a.achieved[2] - yaw) <= fabsf(w[2] - yaw) + 2e-4,
                    "rotor {failed:?} out, yaw {yaw}: witness {f:?} gives {}, got {a:?}",
                    w[2]
                );
                assert!(a.forces.iter().all(|&v| (0.0..=15.0).contains(&v)));
            }
            // Every witness is reachable, so phase 1 keeps roll/pitch/thrust for all of them
            // (the bisection search missed up to 202 of 2000 near the bounds' corners, where the
            // redistribution finds no bounded solution; the ray from the centre does).
            assert_eq!(
                checked, 2000,
                "rotor {failed:?} out: {checked}/2000 checked"
            );
        }
    }

    /// The exact line searches answer at least as well as the bisection search they replace,
    /// in priority order: roll/pitch error no larger; with roll/pitch met by both, thrust error
    /// no larger; with those met by both, yaw error no larger (each within the bisection's
    /// resolution `2^-10` of its searched range, and rounding).
    #[test]
    fn exact_searches_match_or_beat_the_bisection() {
        let mut rng = Rng(0x000e_8ac7_5ea2_c4e5);
        let mut better = 0;
        for e in [
            [1.0; 6],
            [0.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            [1.0, 1.0, 0.0, 1.0, 1.0, 1.0],
            [1.0, 0.6, 1.0, 1.0, 0.8, 1.0],
        ] {
            let mut al = alloc();
            al.set_effectiveness(e);
            for _ in 0..4000 {
                let k = 4.0 * rng.next();
                let u = [
                    k * 15.0 * (rng.next() - 0.5),
                    k * 15.0 * (rng.next() - 0.5),
                    k * 3.0 * (rng.next() - 0.5),
                    130.0 * rng.next(),
                ];
                let new = al.forward(&al.prioritized(&u));
                let old = al.forward(&al.prioritized_bisection(&u));
                let f = al.prioritized(&u);
                assert!(f.iter().all(|&v| (0.0..=15.0).contains(&v)), "{u:?} {f:?}");
                for i in 0..6 {
                    if e[i] == 0.0 {
                        assert_eq!(f[i], 0.0);
                    }
                }
                let rp = |a: &[f32; 4]| libm::hypotf(a[0] - u[0], a[1] - u[1]);
                let step = 2.0 * libm::hypotf(u[0], u[1]) / 1024.0 + 1e-3;
                assert!(
                    rp(&new) <= rp(&old) + step,
                    "{e:?} {u:?}: {new:?} vs {old:?}"
                );
                if rp(&new) > 1e-3 || rp(&old) > 1e-3 {
                    better += usize::from(rp(&new) < rp(&old) - 1e-3);
                    continue;
                }
                let t_step = 2.0 * fabsf(u[3] - 45.0) / 1024.0 + 1e-3;
                let (tn, to) = (fabsf(new[3] - u[3]), fabsf(old[3] - u[3]));
                assert!(tn <= to + t_step, "{e:?} {u:?}: {new:?} vs {old:?}");
                if tn > 1e-3 || to > 1e-3 {
                    better += usize::from(tn < to - 1e-3);
                    continue;
                }
                let (yn, yo) = (fabsf(new[2] - u[2]), fabsf(old[2] - u[2]));
                assert!(yn <= yo + 2e-3, "{e:?} {u:?}: {new:?} vs {old:?}");
                better += usize::from(yn < yo - 1e-3);
            }
        }
        std::println!("exact searches better than the bisection in {better}/16000");
    }

    /// The ends of the reachable yaw interval and their forces, read off the faces of the 4-D
    /// zonotope, agree with the linear programme's vertex search (`yaw_extremes`, which the
    /// bisection path keeps): the same extreme yaws, and forces inside the bounds that give
    /// the point exactly, for healthy, failed and weakened rotors (faces spanned by four
    /// rotors included: `g1 + g4 = g2 + g5 = g3 + g6`).
    #[test]
    fn yaw_ends_from_faces_match_the_vertex_search() {
        let mut rng = Rng(0x0fac_e5ee_d000_0011);
        for e in [
            [1.0; 6],
            [0.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            [1.0, 1.0, 1.0, 1.0, 0.0, 1.0],
            [1.0, 0.6, 1.0, 1.0, 0.8, 1.0],
        ] {
            let mut al = alloc();
            al.set_effectiveness(e);
            assert!(al.z4.full);
            for _ in 0..3000 {
                let f = rng.forces(&e);
                let w = al.forward(&f);
                let k = [w[0], w[1], w[3]];
                let ((y_lo, face_lo), (y_hi, face_hi)) = al.z4.yaw_range(&k);
                let Some((v_lo, v_hi)) = al.yaw_extremes(&k) else {
                    panic!("{e:?} {f:?}: a witness exists, the vertex search found none");
                };
                let tol = 2e-4 * (1.0 + fabsf(w[2]));
                assert!(w[2] >= y_lo - tol && w[2] <= y_hi + tol, "{e:?} {f:?}");
                for (y, face, v) in [(y_lo, face_lo, v_lo), (y_hi, face_hi, v_hi)] {
                    let yv = al.row(2, &v);
                    assert!(fabsf(y - yv) <= tol, "{e:?} {f:?}: face {y}, vertex {yv}");
                    let face = face.expect("a full zonotope bounds yaw");
                    let q = [k[0], k[1], y, k[2]];
                    let ff = al.z4.face_forces(&q, face).expect("regular face");
                    assert!(ff.iter().all(|&v| (0.0..=15.0).contains(&v)), "{ff:?}");
                    for i in 0..6 {
                        if e[i] == 0.0 {
                            assert_eq!(ff[i], 0.0);
                        }
                    }
                    let back = al.forward(&ff);
                    for r in 0..4 {
                        assert!(
                            fabsf(back[r] - q[r]) <= 2e-4 * (1.0 + fabsf(q[r])),
                            "{e:?} {f:?}: face {face:?} {q:?} -> {ff:?} gives {back:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn garbage_in_is_reported_not_propagated() {
        let al = alloc();
        let a = al.allocate(&[f32::NAN, 0.0, f32::INFINITY, 30.0]);
        assert!(a.saturated);
        assert!(a.forces.iter().all(|v| v.is_finite()));
        assert!(a.unallocated.iter().all(|v| v.is_finite()));
    }
}
