//! The wrenches the rotors can give, as half-spaces: exact line searches for the allocation.
//!
//! With the rotor forces in the box `0 <= F_k <= F_max`, the wrenches `A diag(e) F` over some
//! rows of (6) form the zonotope `Z = sum_k [0, F_max g_k]` (`g_k` column `k` of those rows
//! times `e_k`). A `D`-dimensional zonotope is the intersection of the slabs
//! `-h(-n) <= n . x <= h(n)`, `h(n) = F_max sum_k max(0, n . g_k)` (its support function),
//! over the normals `n` of every `D - 1` linearly independent generators: each facet is spanned
//! by such a set, and every other such `n` only adds a valid, redundant slab. Six rotors give
//! `C(6,2) = 15` normals in 3-D (roll, pitch, thrust) and `C(6,3) = 20` in 4-D (with yaw).
//!
//! They depend only on the geometry and the effectiveness, so they are built when those change
//! ([`super::RotorAllocator::new`], [`super::RotorAllocator::set_effectiveness`]); an
//! allocation only takes dot products:
//! - membership `x in Z` (every slab);
//! - the exit of a ray `o + s d` from a point `o` of `Z`: `s* = min` over the slabs of the
//!   distance to the slab's face along `d` (an exact line search, one division per slab);
//! - the yaw interval `[U3_lo, U3_hi]` at fixed `[U1, U2, U4]` (the 4-D slabs cut by a line)
//!   and the face each end lies on;
//! - the forces at a boundary point (3-D): on the face with outer normal `n` every rotor with
//!   `n . g_k > 0` is at `F_max`, every one with `n . g_k < 0` at 0, and the two that span the
//!   face solve the rest (no three columns of (6)'s roll, pitch, thrust rows are coplanar: the
//!   rotors sit on a circle). Any point of `Z` then gets its forces from the ray through it from
//!   the centre `F = F_max / 2`: `F = F_c + (F_q - F_c) / t` with `q = c + t (x - c)` the exit
//!   point, a convex combination of two force vectors inside the box.
//! - the forces at a point of a 4-D face the same way: the rotors off the face at a bound,
//!   those spanning it by a 3x3 solve. In 4-D four columns of (6) can span one face (the sums
//!   `a1 + a4 = a2 + a5 = a3 + a6` are all `[0, 0, 0, 2]`); the forces on such a face form a
//!   segment, and its point of least norm inside the bounds is taken.

use crate::math::clamp;
use libm::{fabsf, sqrtf};

/// A generator set (or normal) counts as degenerate below this relative size.
const DEGENERATE: f32 = 1e-4;

/// Membership tolerance, relative to `F_max` times the largest generator (the redistribution's
/// `slack` of `1e-5 F_max` per rotor).
const MEMBER_TOL: f32 = 1e-5;

fn dot<const D: usize>(a: &[f32; D], b: &[f32; D]) -> f32 {
    let mut s = 0.0;
    for i in 0..D {
        s += a[i] * b[i];
    }
    s
}

fn norm<const D: usize>(a: &[f32; D]) -> f32 {
    sqrtf(dot(a, a))
}

/// The slabs of the zonotope of six generators in `D` dimensions, `M` candidate normals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Zonotope<const D: usize, const M: usize> {
    /// The generators `g_k` (0 for a failed rotor).
    g: [[f32; D]; 6],
    /// Unit normals (0 for a degenerate generator set).
    n: [[f32; D]; M],
    /// `h(n)` and `h(-n)`.
    hi: [f32; M],
    lo: [f32; M],
    /// The generators whose normal it is (the first `D - 1` entries are used).
    sets: [[u8; 3]; M],
    /// Centre `sum_k F_max / 2 g_k`.
    center: [f32; D],
    /// Membership tolerance on `n . x`.
    tol: f32,
    f_max: f32,
    /// True when the generators span all `D` dimensions (the slabs then describe `Z`).
    pub(super) full: bool,
}

/// Which slab and which of its two faces (`true`: the `-n` face).
pub(super) type Face = (usize, bool);

impl<const D: usize, const M: usize> Zonotope<D, M> {
    /// The slabs for generators `g`, each normal `normal(set)` computed from a generator set.
    fn build(
        g: [[f32; D]; 6],
        f_max: f32,
        sets: [[u8; 3]; M],
        normal: impl Fn(&[[f32; D]; 6], [u8; 3]) -> [f32; D],
    ) -> Self {
        let gmax = g.iter().map(norm).fold(0.0f32, f32::max);
        let mut z = Zonotope {
            g,
            n: [[0.0; D]; M],
            hi: [0.0; M],
            lo: [0.0; M],
            sets,
            center: [0.0; D],
            tol: MEMBER_TOL * f_max * gmax,
            f_max,
            full: false,
        };
        for k in 0..6 {
            for r in 0..D {
                z.center[r] += 0.5 * f_max * g[k][r];
            }
        }
        for m in 0..M {
            let set = sets[m];
            let mut v = normal(&g, set);
            let size: f32 = set
                .iter()
                .take(D - 1)
                .map(|&i| norm(&g[usize::from(i).min(5)]))
                .product();
            let len = norm(&v);
            if !(len > DEGENERATE * size && len.is_finite()) {
                continue;
            }
            for x in v.iter_mut() {
                *x /= len;
            }
            let (mut hi, mut lo) = (0.0f32, 0.0f32);
            for k in 0..6 {
                let p = dot(&v, &g[k]);
                if p > 0.0 {
                    hi += p;
                } else {
                    lo -= p;
                }
                if fabsf(p) > DEGENERATE * norm(&g[k]) {
                    z.full = true;
                }
            }
            z.n[m] = v;
            z.hi[m] = f_max * hi;
            z.lo[m] = f_max * lo;
        }
        z.full &= z.tol > 0.0 && z.tol.is_finite();
        z
    }

    /// True when `x` is in `Z` (within the tolerance); false for a NaN and for a `Z` that is
    /// not full-dimensional.
    pub(super) fn contains(&self, x: &[f32; D]) -> bool {
        if !self.full {
            return false;
        }
        (0..M).all(|m| {
            let p = dot(&self.n[m], x);
            p <= self.hi[m] + self.tol && p >= -self.lo[m] - self.tol
        })
    }

    /// The largest `s >= 0` with `o + s d` in `Z`, for `o` in `Z`, and the face it stops at
    /// (`None`: no face, `d` is 0). A point `o` just outside by rounding gives `s = 0`.
    pub(super) fn exit(&self, o: &[f32; D], d: &[f32; D]) -> (f32, Option<Face>) {
        let mut best = (f32::INFINITY, None);
        for m in 0..M {
            let nd = dot(&self.n[m], d);
            let no = dot(&self.n[m], o);
            let (s, face) = if nd > 0.0 {
                ((self.hi[m] - no).max(0.0) / nd, (m, false))
            } else if nd < 0.0 {
                ((-self.lo[m] - no).min(0.0) / nd, (m, true))
            } else {
                continue;
            };
            if s < best.0 {
                best = (s, Some(face));
            }
        }
        best
    }

    /// True when `x` lies on face `face` (within the membership tolerance).
    pub(super) fn on_face(&self, x: &[f32; D], face: Face) -> bool {
        let (m, neg) = face;
        let m = m.min(M - 1);
        let bound = if neg { -self.lo[m] } else { self.hi[m] };
        fabsf(dot(&self.n[m], x) - bound) <= self.tol
    }

    /// `F_max / 2` on every working rotor: the forces of the centre.
    fn center_forces(&self) -> [f32; 6] {
        core::array::from_fn(|k| {
            if self.g[k].iter().any(|&v| v != 0.0) {
                0.5 * self.f_max
            } else {
                0.0
            }
        })
    }
}

impl Zonotope<3, 15> {
    /// The roll, pitch, thrust zonotope of generators `g`.
    pub(super) fn new3(g: [[f32; 3]; 6], f_max: f32) -> Self {
        let mut sets = [[0u8; 3]; 15];
        let mut m = 0;
        for i in 0..6u8 {
            for j in i + 1..6 {
                if let Some(s) = sets.get_mut(m) {
                    *s = [i, j, 0];
                }
                m += 1;
            }
        }
        Zonotope::build(g, f_max, sets, |g, s| {
            let a = g[usize::from(s[0]).min(5)];
            let b = g[usize::from(s[1]).min(5)];
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        })
    }

    /// The forces that give the point `q` of face `face` (see the module doc): the rotors off
    /// the face at the bound its normal points to, the two that span it by least squares.
    pub(super) fn face_forces(&self, q: &[f32; 3], face: Face) -> [f32; 6] {
        let (m, neg) = face;
        let m = m.min(14);
        let sign = if neg { -1.0 } else { 1.0 };
        let n = self.n[m].map(|v| sign * v);
        let set = self.sets[m];
        let (i, j) = (usize::from(set[0]).min(5), usize::from(set[1]).min(5));
        let mut f = [0.0f32; 6];
        let mut r = *q;
        for k in 0..6 {
            if k == i || k == j {
                continue;
            }
            if dot(&n, &self.g[k]) > 0.0 {
                f[k] = self.f_max;
                for d in 0..3 {
                    r[d] -= self.f_max * self.g[k][d];
                }
            }
        }
        let (gi, gj) = (self.g[i], self.g[j]);
        let (aii, aij, ajj) = (dot(&gi, &gi), dot(&gi, &gj), dot(&gj, &gj));
        let (bi, bj) = (dot(&gi, &r), dot(&gj, &r));
        let det = aii * ajj - aij * aij;
        if det > 0.0 && det.is_finite() {
            f[i] = clamp((ajj * bi - aij * bj) / det, 0.0, self.f_max);
            f[j] = clamp((aii * bj - aij * bi) / det, 0.0, self.f_max);
        }
        f.map(|v| if v.is_finite() { v } else { 0.0 })
    }

    /// Forces inside the box that give `x`, a point of `Z` (the ray from the centre, module
    /// doc); for `x` outside `Z`, the forces of the exit point on the way to it.
    pub(super) fn forces(&self, x: &[f32; 3]) -> [f32; 6] {
        let fc = self.center_forces();
        let d: [f32; 3] = core::array::from_fn(|r| x[r] - self.center[r]);
        let (t, face) = self.exit(&self.center, &d);
        let Some(face) = face else {
            return fc;
        };
        if !(t.is_finite() && t > 0.0) {
            return fc;
        }
        let q: [f32; 3] = core::array::from_fn(|r| self.center[r] + t * d[r]);
        let fq = self.face_forces(&q, face);
        let w = 1.0 / t.max(1.0);
        core::array::from_fn(|k| clamp(fc[k] + w * (fq[k] - fc[k]), 0.0, self.f_max))
    }
}

impl Zonotope<4, 20> {
    /// The zonotope of all four rows of (6) (index 2 is yaw) of generators `g`.
    pub(super) fn new4(g: [[f32; 4]; 6], f_max: f32) -> Self {
        let mut sets = [[0u8; 3]; 20];
        let mut m = 0;
        for i in 0..6u8 {
            for j in i + 1..6 {
                for k in j + 1..6 {
                    if let Some(s) = sets.get_mut(m) {
                        *s = [i, j, k];
                    }
                    m += 1;
                }
            }
        }
        Zonotope::build(g, f_max, sets, |g, s| {
            let [a, b, c] = s.map(|i| g[usize::from(i).min(5)]);
            // The generalised cross product: n_i = (-1)^i det of the 3x3 minor without column i.
            let det = |p: usize, q: usize, r: usize| {
                a[p] * (b[q] * c[r] - b[r] * c[q]) - a[q] * (b[p] * c[r] - b[r] * c[p])
                    + a[r] * (b[p] * c[q] - b[q] * c[p])
            };
            [det(1, 2, 3), -det(0, 2, 3), det(0, 1, 3), -det(0, 1, 2)]
        })
    }

    /// The yaw torques `U3` with `[k0, k1, U3, k2]` in `Z` (`k = [U1, U2, U4]`), as
    /// `(U3_lo, U3_hi)`, each with the face it lies on (`None`: unbounded that way, which a
    /// full-dimensional `Z` never is). For `k` just outside the projection of `Z` by rounding
    /// the interval is empty (`U3_lo > U3_hi`) by as much; the caller decides.
    pub(super) fn yaw_range(&self, k: &[f32; 3]) -> ((f32, Option<Face>), (f32, Option<Face>)) {
        let mut lo = (f32::NEG_INFINITY, None);
        let mut hi = (f32::INFINITY, None);
        for m in 0..20 {
            let n = self.n[m];
            let p = n[0] * k[0] + n[1] * k[1] + n[3] * k[2];
            let (a, b) = (-self.lo[m] - p, self.hi[m] - p);
            // `a` bounds `n . x` from below (the `-n` face), `b` from above (the `n` face).
            let (l, h) = if n[2] > 0.0 {
                ((a / n[2], (m, true)), (b / n[2], (m, false)))
            } else if n[2] < 0.0 {
                ((b / n[2], (m, false)), (a / n[2], (m, true)))
            } else {
                continue;
            };
            if l.0 > lo.0 {
                lo = (l.0, Some(l.1));
            }
            if h.0 < hi.0 {
                hi = (h.0, Some(h.1));
            }
        }
        (lo, hi)
    }

    /// The forces that give the point `q` of face `face` (4-D; module doc): the rotors off the
    /// face at the bound its normal points to, the face's own rotors from the 3x3 minor of
    /// their columns that leaves out the row of the largest `|n_r|` (the best-conditioned one;
    /// on the face's hyperplane the fourth row follows). Three generators of (6) with yaw are
    /// never dependent, but four can lie on one face (`g1 + g4 = g2 + g5 = g3 + g6` before
    /// effectiveness): then the forces on the face form a segment, and the one of least norm
    /// inside the bounds is taken. `None` when the minor is singular (a degenerate face).
    pub(super) fn face_forces(&self, q: &[f32; 4], face: Face) -> Option<[f32; 6]> {
        let (m, neg) = face;
        let m = m.min(19);
        let sign = if neg { -1.0 } else { 1.0 };
        let n = self.n[m].map(|v| sign * v);
        let set = self.sets[m].map(|i| usize::from(i).min(5));
        let mut skip = 0;
        for r in 1..4 {
            if fabsf(n[r]) > fabsf(n[skip]) {
                skip = r;
            }
        }
        let rows: [usize; 3] = core::array::from_fn(|d| if d < skip { d } else { d + 1 });
        let minor = |v: &[f32; 4]| rows.map(|d| v[d.min(3)]);
        let mut f = [0.0f32; 6];
        let mut r = *q;
        let mut extra = None;
        for k in 0..6 {
            if set.contains(&k) {
                continue;
            }
            let gk = self.g[k];
            let p = dot(&n, &gk);
            let size = norm(&gk);
            if size > 0.0 && fabsf(p) <= DEGENERATE * size {
                extra = Some(k); // a fourth generator on the face
            } else if p > 0.0 {
                f[k] = self.f_max;
                for d in 0..4 {
                    r[d] -= self.f_max * gk[d];
                }
            }
        }
        let inv = super::inverse3(set.map(|i| minor(&self.g[i])))?;
        let solve = |b: [f32; 3]| -> [f32; 3] {
            core::array::from_fn(|j| inv[j][0] * b[0] + inv[j][1] * b[1] + inv[j][2] * b[2])
        };
        let x = solve(minor(&r));
        // With a fourth generator `l`: forces `x - t w` on the set and `t` on `l`.
        let (w, t) = match extra {
            None => ([0.0; 3], 0.0),
            Some(l) => {
                let w = solve(minor(&self.g[l]));
                let (mut t_lo, mut t_hi) = (0.0f32, self.f_max);
                for a in 0..3 {
                    let (p, q) = (x[a] / w[a], (x[a] - self.f_max) / w[a]);
                    if w[a] > 0.0 {
                        (t_lo, t_hi) = (t_lo.max(q), t_hi.min(p));
                    } else if w[a] < 0.0 {
                        (t_lo, t_hi) = (t_lo.max(p), t_hi.min(q));
                    }
                }
                let t0 = dot(&x, &w) / (dot(&w, &w) + 1.0);
                let t = if t_lo <= t_hi {
                    clamp(t0, t_lo, t_hi)
                } else {
                    0.5 * (t_lo + t_hi) // empty by rounding only
                };
                f[l] = clamp(t, 0.0, self.f_max);
                (w, t)
            }
        };
        for (a, &i) in set.iter().enumerate() {
            f[i] = clamp(x[a] - t * w[a], 0.0, self.f_max);
        }
        Some(f.map(|v| if v.is_finite() { v } else { 0.0 }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Healthy hexacopter generators of (6) (l = 0.35, c_v = 0.06), rows roll, pitch, thrust.
    fn g3(e: [f32; 6]) -> [[f32; 3]; 6] {
        let (r, h) = (0.35 * libm::sqrtf(3.0) / 2.0, 0.175);
        let cols = [
            [0.0, 2.0 * h, 1.0],
            [-r, h, 1.0],
            [-r, -h, 1.0],
            [0.0, -2.0 * h, 1.0],
            [r, -h, 1.0],
            [r, h, 1.0],
        ];
        core::array::from_fn(|k| cols[k].map(|v| v * e[k]))
    }

    /// Small deterministic generator (xorshift).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    fn apply(g: &[[f32; 3]; 6], f: &[f32; 6]) -> [f32; 3] {
        core::array::from_fn(|r| (0..6).map(|k| g[k][r] * f[k]).sum())
    }

    /// Every force in the box maps into `Z`; the exit of a ray towards it is at or beyond it;
    /// and the forces found for it are in the box and give it back.
    #[test]
    fn box_forces_are_members_and_are_recovered() {
        let mut rng = Rng(0x2011_0ce5_0000_0001);
        for e in [
            [1.0; 6],
            [0.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            [1.0, 0.5, 1.0, 0.0, 0.8, 1.0],
        ] {
            let g = g3(e);
            let z = Zonotope::new3(g, 15.0);
            assert!(z.full);
            for _ in 0..3000 {
                let f: [f32; 6] = core::array::from_fn(|k| {
                    let x = rng.next();
                    if e[k] == 0.0 || x < 0.15 {
                        0.0
                    } else if x > 0.85 {
                        15.0
                    } else {
                        15.0 * rng.next()
                    }
                });
                let x = apply(&g, &f);
                assert!(z.contains(&x), "{e:?} {f:?}");
                let fx = z.forces(&x);
                assert!(fx.iter().all(|&v| (0.0..=15.0).contains(&v)));
                for k in 0..6 {
                    if e[k] == 0.0 {
                        assert_eq!(fx[k], 0.0);
                    }
                }
                let back = apply(&g, &fx);
                for r in 0..3 {
                    assert!(fabsf(back[r] - x[r]) < 1e-3, "{e:?} {f:?} -> {fx:?}");
                }
            }
        }
    }

    /// The exit of a ray lands on the boundary: the point is in `Z`, a little further is not.
    #[test]
    fn exit_is_exact() {
        let mut rng = Rng(0x2011_0ce5_0000_0002);
        let z = Zonotope::new3(g3([1.0, 1.0, 0.7, 1.0, 0.0, 1.0]), 15.0);
        for _ in 0..3000 {
            let d = [
                rng.next() - 0.5,
                rng.next() - 0.5,
                20.0 * (rng.next() - 0.5),
            ];
            let (s, face) = z.exit(&z.center, &d);
            assert!(face.is_some() && s.is_finite() && s > 0.0);
            let at: [f32; 3] = core::array::from_fn(|r| z.center[r] + s * d[r]);
            let past: [f32; 3] = core::array::from_fn(|r| z.center[r] + (1.01 * s) * d[r]);
            assert!(z.contains(&at) && !z.contains(&past), "{d:?} {s}");
        }
    }
}
