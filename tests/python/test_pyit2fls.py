"""Cross-check of mmuav's type reduction against PyIT2FLS (an implementation nobody here wrote).

2,400 random interval type-2 TSK systems (N = 2..100 rules, crisp consequents) go through
`mmuav-sim type-reduce --method km|ekm|exact --basis` and through PyIT2FLS 0.9.0's
`KM_algorithm` and `EKM_algorithm` (rows `[y_low, y_high, f_low, f_high]`, with
`y_low = y_high = theta` for crisp consequents), plus an independent f64 numpy enumeration of
every switch point.

The systems mix: uniform, integer (many ties) and wide-range (1e-3 .. 1e6) consequents;
firings with zero upper bounds, zero lower bounds, lower == upper (type-1 rules), firings
spread over 20 decades, all-tied consequents, and systems where no rule fires. Every number is
an f32 value (what the binary computes with), so all implementations see identical inputs.

Tolerances, and why:

* ours vs the f64 enumeration: `(6N + 3) * 2^-24 * max|theta|`, the f32 bound stated and
  proved in `core/src/fuzzy/type_reduction.rs` (recursive sums of N terms plus the selection of
  the best switch point on computed values). It is a bound, not a fit: the observed error is
  printed and is far below it.
* ours vs PyIT2FLS KM: the same bound plus PyIT2FLS's own stopping rule. It stops when two
  successive iterates satisfy `math.isclose(y, y_prev, abs_tol=1e-6)`, i.e. differ by at most
  `max(1e-9 |y|, 1e-6)`; KM iterates approach the fixed point monotonically with shrinking
  steps, so we allow 4 such steps. (For consequents of order 1 this is far looser than the f32
  bound; at 1e-3 it is what limits the comparison.)
* PyIT2FLS EKM: its 0.9.0 `EKM_algorithm` mixes a 0-based switch index with a rule count
  (`k_l = round(N/2.4)` is a count, the search returns an index, and the incremental update
  sums rows `min+1..max-1`), so on many systems it does not return the extreme point. We do
  not widen a tolerance for that. Where it agrees with the f64 enumeration we assert agreement
  with the same tolerance as KM; where it does not, we assert that our answer is *certified
  better*: our basis vector `W_l` (`W_r`) corresponds to a feasible firing vector
  (`lower <= f <= upper`, checked in f64) whose ratio is below (above) EKM's `y_l` (`y_r`),
  so EKM's value is not the extreme point. The count of such systems is printed.
* no rule fires: PyIT2FLS returns (0, 0); we return a typed error line. Both are asserted.
"""

import json
import math
import os
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

pyit2fls = pytest.importorskip("pyit2fls")
from pyit2fls import EKM_algorithm, KM_algorithm  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("MMUAV_BIN_DIR", ROOT / "target" / "ci")) / "mmuav-sim"
U = 2.0**-24
SYSTEMS = 2400


def make_systems(seed=20261213):
    rng = np.random.default_rng(seed)
    systems = []
    for i in range(SYSTEMS):
        n = int(rng.integers(2, 101))
        kind_t = i % 4
        if kind_t == 0:
            theta = rng.uniform(-1.0, 1.0, n)
        elif kind_t == 1:
            theta = rng.integers(-5, 6, n).astype(float)  # many ties
        elif kind_t == 2:
            scale = 10.0 ** rng.uniform(-3.0, 6.0)
            theta = rng.uniform(-scale, scale, n)
        else:
            theta = rng.normal(0.0, 3.0, n)
        if i % 97 == 5:
            theta[:] = theta[0]  # all tied
        kind_f = (i // 4) % 5
        up = rng.uniform(0.0, 1.0, n)
        if kind_f == 1:
            up = 10.0 ** rng.uniform(-20.0, 0.0, n)  # 20 decades
        lo = up * rng.uniform(0.0, 1.0, n)
        if kind_f == 2:
            up[rng.uniform(size=n) < 0.3] = 0.0  # rules that do not fire
            lo = np.minimum(lo, up)
        if kind_f == 3:
            lo[rng.uniform(size=n) < 0.4] = 0.0  # zero lower firing
        if kind_f == 4:
            same = rng.uniform(size=n) < 0.5
            lo[same] = up[same]  # type-1 rules
        if i % 211 == 7:
            up[:] = 0.0  # no rule fires
            lo[:] = 0.0
        # Exactly representable in f32, the binary's precision; then back to f64.
        theta = theta.astype(np.float32).astype(np.float64)
        up = up.astype(np.float32).astype(np.float64)
        lo = np.minimum(lo.astype(np.float32), up.astype(np.float32)).astype(np.float64)
        systems.append((theta, lo, up))
    return systems


def brute_force(theta, lo, up):
    """f64 enumeration of every switch point k = 0..N in ascending theta order."""
    o = np.argsort(theta, kind="stable")
    t, l, u = theta[o], lo[o], up[o]
    z = np.zeros(1)
    # For y_l the first k rules take the upper firing; for y_r the lower.
    cu_n, cu_d = np.r_[z, np.cumsum(u * t)], np.r_[z, np.cumsum(u)]
    cl_n, cl_d = np.r_[z, np.cumsum(l * t)], np.r_[z, np.cumsum(l)]
    tot_un, tot_ud, tot_ln, tot_ld = cu_n[-1], cu_d[-1], cl_n[-1], cl_d[-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        den_l = cu_d + (tot_ld - cl_d)
        yl = (cu_n + (tot_ln - cl_n)) / den_l
        den_r = cl_d + (tot_ud - cu_d)
        yr = (cl_n + (tot_un - cu_n)) / den_r
    return np.min(yl[den_l > 0]), np.max(yr[den_r > 0])


def brute_force_exact(theta, lo, up):
    """The same enumeration with direct sums (no prefix-difference cancellation)."""
    o = np.argsort(theta, kind="stable")
    t, l, u = theta[o], lo[o], up[o]
    n = len(t)
    yl, yr = math.inf, -math.inf
    for k in range(n + 1):
        fl = np.r_[u[:k], l[k:]]
        fr = np.r_[l[:k], u[k:]]
        if fl.sum() > 0:
            yl = min(yl, math.fsum(fl * t) / math.fsum(fl))
        if fr.sum() > 0:
            yr = max(yr, math.fsum(fr * t) / math.fsum(fr))
    return yl, yr


def run_binary(method, systems):
    lines = "".join(
        json.dumps({"theta": t.tolist(), "f_lower": l.tolist(), "f_upper": u.tolist()}) + "\n"
        for t, l, u in systems
    )
    p = subprocess.run(
        [str(BIN), "type-reduce", "--method", method, "--basis"],
        input=lines,
        capture_output=True,
        text=True,
        timeout=300,
    )
    out = [json.loads(x) for x in p.stdout.splitlines()]
    assert len(out) == len(systems), p.stderr
    return p.returncode, out


def feasible_ratio(theta, lo, up, w):
    """If the basis w is a normalised feasible firing (f = w * s with lo <= f <= up for some
    s > 0), return its ratio sum(w theta) / sum(w) in f64, else None."""
    w = np.asarray(w, dtype=np.float64)
    if np.any(w < 0) or w.sum() <= 0:
        return None
    pos = w > 0
    if np.any(up[pos] == 0):
        return None
    # s must satisfy lo/w <= s <= up/w on every rule with w > 0, and lo == 0 where w == 0.
    if np.any(lo[~pos] > 0):
        return None
    s_min = np.max(lo[pos] / w[pos])
    s_max = np.min(up[pos] / w[pos])
    if s_min > s_max * (1 + 64 * U):  # f32 rounding of w
        return None
    return math.fsum(w * theta) / math.fsum(w)


@pytest.fixture(scope="module")
def systems():
    return make_systems()


@pytest.fixture(scope="module")
def ours(systems):
    if not BIN.exists():
        pytest.fail(f"{BIN} not found: run `cargo build -p mmuav-sim --profile ci` first")
    res = {}
    for m in ("km", "ekm", "exact"):
        rc, out = run_binary(m, systems)
        n_err = sum("error" in o for o in out)
        assert (rc != 0) == (n_err > 0)
        res[m] = out
    return res


def test_at_least_2000_systems(systems):
    assert len(systems) >= 2000
    ns = [len(s[0]) for s in systems]
    assert min(ns) == 2 and max(ns) == 100


def test_ours_against_f64_enumeration(systems, ours):
    worst = 0.0
    for i, (t, l, u) in enumerate(systems):
        if not np.any(u > 0):
            for m in ours:
                assert "no rule fires" in ours[m][i]["error"], ours[m][i]
            continue
        bl, br = brute_force_exact(t, l, u)
        bound = (6 * len(t) + 3) * U * np.max(np.abs(t))
        for m, out in ours.items():
            o = out[i]
            assert "error" not in o, (i, m, o)
            el, er = abs(o["y_l"] - bl), abs(o["y_r"] - br)
            assert el <= bound and er <= bound, (i, m, o, bl, br, bound)
            assert o["y_l"] <= o["y_r"]
            if bound > 0:
                worst = max(worst, el / bound, er / bound)
    print(f"\nworst |ours - f64| / bound over {len(systems)} systems x 3 methods: {worst:.3g}")


def test_ours_against_pyit2fls_km(systems, ours):
    worst = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i, (t, l, u) in enumerate(systems):
            yl, yr = KM_algorithm(np.c_[t, t, l, u])
            if not np.any(u > 0):
                assert (yl, yr) == (0.0, 0.0)
                continue
            ymax = np.max(np.abs(t))
            for m, out in ours.items():
                o = out[i]
                for mine, theirs in ((o["y_l"], yl), (o["y_r"], yr)):
                    tol = (6 * len(t) + 3) * U * ymax + 4 * max(1e-9 * abs(theirs), 1e-6)
                    assert abs(mine - theirs) <= tol, (i, m, o, yl, yr, tol)
                    worst = max(worst, abs(mine - theirs) / tol)
    print(f"\nworst |ours - PyIT2FLS KM| / tolerance: {worst:.3g}")


def test_ours_against_pyit2fls_ekm(systems, ours):
    agree = certified = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i, (t, l, u) in enumerate(systems):
            yl, yr = EKM_algorithm(np.c_[t, t, l, u])
            if not np.any(u > 0):
                assert (yl, yr) == (0, 0)
                continue
            bl, br = brute_force(t, l, u)
            ymax = np.max(np.abs(t))
            for m, out in ours.items():
                o = out[i]
                for side, mine, theirs, ref, w in (
                    ("l", o["y_l"], yl, bl, o["w_l"]),
                    ("r", o["y_r"], yr, br, o["w_r"]),
                ):
                    tol = (6 * len(t) + 3) * U * ymax + 4 * max(1e-9 * abs(theirs), 1e-6)
                    if abs(theirs - ref) <= tol:
                        assert abs(mine - theirs) <= tol, (i, m, side, o, yl, yr)
                        agree += 1
                    else:
                        # EKM missed the extreme point: ours must be a feasible firing whose
                        # ratio is strictly more extreme than EKM's answer.
                        r = feasible_ratio(t, l, u, w)
                        assert r is not None, (i, m, side, "basis not feasible", w)
                        assert abs(r - mine) <= tol, (i, m, side, r, mine)
                        if side == "l":
                            assert r < theirs - tol, (i, m, side, r, theirs)
                        else:
                            assert r > theirs + tol, (i, m, side, r, theirs)
                        certified += 1
    print(f"\nPyIT2FLS EKM: {agree} end points agree, {certified} certified better by ours")
    assert agree > 0
