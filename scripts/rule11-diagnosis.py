#!/usr/bin/env python3
"""Why csmc-dob does not track scenario2-real-actuators with rule 11's delay budget (issue 18;
docs/results.md, "Delay budget (rule 11)", "What the budget leaves out").

    python3 scripts/rule11-diagnosis.py linear
    python3 scripts/rule11-diagnosis.py sweep target/ci/mmuav-sim [--margins]

`linear`: the one-channel loop of core/src/control/design.rs rule 11b (`x_ddot = U_a`, the law's
linear part `C = lambda s + (k/phi)(s + lambda)`, the observer `Q = kappa/(s + kappa)` on the
command), Table 4's `lambda = 1`, `k/phi = 20`:
  - the small-gain figure `sup |Delta T_i|` with a loss of effectiveness `k_f` in the actuator
    error, `Delta = k_f e^(-s(T + T_u))/(1 + s tau) - 1` (`tau` 25 ms, `T + T_u` 11 ms), and the
    largest `kappa` that passes for each `k_f`;
  - the exact extra delay margin of the loop `L = (C + Q s^2) A / (s^2 (1 - Q))`,
    `A = e^(-sT)/(1 + s tau)`, `T` = 1 ms plus half a period (the hold), for each `kappa`;
  - the same small-gain figure with the observer on the modelled applied input
    (`M = A`, `Delta = e^(-s T_u) - 1`).
`sweep`: copies of scenarios/scenario2-real-actuators.toml with `delay_uncertainty_s = 0` and the
rotor observers `OBS_KAP_PHI/THE/PSI/Z = kappa` (the arm at the budget's designed values, so the
copy at 35.3551 1/s reproduces the budget run), csmc-dob run on each; prints the pitch surface's
peak, the pitch error's peak and the horizontal error's peak after 5 s; with `--margins` also the
margins of each copy. One-factor identification only: no value here is a design.
"""
import cmath
import csv
import json
import math
import os
import re
import subprocess
import sys
import tempfile

KAPPAS = [35.3551, 37, 38, 40, 45, 50, 60, 80, 120]
# the budget's designed arm values (Controller::design() on the file; design.rs test
# delay_budget_lowers_the_observers_until_the_loop_holds_it)
ARM = {"OBS_KAP_Q1": 60.899788, "OBS_KAP_Q2": 62.840527, "SMC_BL_Q1": 0.40493914,
       "SMC_BL_Q2": 0.40493914}
GRID = [10 ** (-1 + 5 * i / 4000) for i in range(4001)]  # 0.1..1e4 rad/s, as design.rs


def law(s, kap, lam=1.0, kp=20.0):
    return lam * s + kp * (s + lam), kap / (s + kap)


def small_gain(kap, kf=1.0, tau=0.025, delay=0.011):
    worst = 0.0
    for w in GRID:
        s = 1j * w
        c, q = law(s, kap)
        ti = (c + q * s * s) / (s * s + c)
        worst = max(worst, abs((kf * cmath.exp(-s * delay) / (1 + s * tau) - 1) * ti))
    return worst


def small_gain_model_input(kap, tau=0.025, delay=0.001, budget=0.010):
    worst = 0.0
    for w in GRID:
        s = 1j * w
        c, q = law(s, kap)
        m = cmath.exp(-s * delay) / (1 + s * tau)
        ti = (c + q * s * s) * m / (s * s + c * m)
        worst = max(worst, abs((cmath.exp(-s * budget) - 1) * ti))
    return worst


def largest_kappa(kf):
    lo, hi = 0.0, 120.0
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if small_gain(mid, kf) < 1 else (lo, mid)
    return lo


def delay_margin_ms(kap, tau, delay=0.0015):
    def loop(w):
        s = 1j * w
        c, q = law(s, kap)
        return (c + q * s * s) * cmath.exp(-s * delay) / ((1 + s * tau) * s * s * (1 - q))

    ws = [10 ** (-1 + 5 * i / 20000) for i in range(20001)]
    best = math.inf
    for a, b in zip(ws, ws[1:]):
        if (abs(loop(a)) - 1) * (abs(loop(b)) - 1) < 0:
            w = (a + b) / 2
            best = min(best, ((cmath.phase(loop(w)) + math.pi) % (2 * math.pi)) / w)
    return 1000 * best


def linear():
    print("sup |Delta T_i| (tau 25 ms, T + T_u 11 ms); k_f = 1 / 0.75 / 0.6")
    for kap in (35.3551, 60, 120):
        print(f"  kappa {kap:8.4f}: " + " / ".join(f"{small_gain(kap, kf):.3f}" for kf in (1, 0.75, 0.6)))
    print("largest kappa with sup < 1: " + ", ".join(
        f"k_f {kf}: {largest_kappa(kf):.1f}" for kf in (1, 0.75, 0.6)))
    print("extra delay margin of the linear loop, ms (tau 25 ms / 12.5 ms; T 1 ms + half period)")
    for kap in KAPPAS:
        print(f"  kappa {kap:8.4f}: {delay_margin_ms(kap, 0.025):5.1f} / {delay_margin_ms(kap, 0.0125):5.1f}")
    print("observer on the modelled applied input, sup |Delta T_i| with Delta = e^(-s T_u) - 1: "
          + ", ".join(f"kappa {k}: {small_gain_model_input(k):.3f}" for k in (35.3551, 120)))


def sweep(binary, margins):
    src = open("scenarios/scenario2-real-actuators.toml").read()
    src = re.sub(r"delay_uncertainty_s = [0-9.]+", "delay_uncertainty_s = 0.0", src)
    print("kappa    s_theta peak  e_theta peak  horizontal peak (t > 1 m)   ISE x after 5 s")
    for kap in KAPPAS:
        params = {k: kap for k in ("OBS_KAP_PHI", "OBS_KAP_THE", "OBS_KAP_PSI", "OBS_KAP_Z")}
        params.update(ARM)
        text = src.replace("params = {}", "params = {" + ", ".join(
            f"{k} = {v}" for k, v in params.items()) + "}")
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "copy.toml")
            open(path, "w").write(text)
            subprocess.run([binary, "run", path, "-c", "csmc-dob", "-o", d], check=True,
                           capture_output=True)
            s_pk = e_pk = h_pk = 0.0
            lost = None
            for r in csv.DictReader(open(os.path.join(d, "csmc-dob", "timeseries.csv"))):
                if float(r["t"]) < 5.0:
                    continue
                s_pk = max(s_pk, abs(float(r["s_theta"])))
                e_pk = max(e_pk, abs(float(r["theta"]) - float(r["theta_d"])))
                h = math.hypot(float(r["x"]) - float(r["x_d"]), float(r["y"]) - float(r["y_d"]))
                h_pk = max(h_pk, h)
                if lost is None and h > 1.0:
                    lost = float(r["t"])
            ise = json.load(open(os.path.join(d, "summary.json")))["controllers"]["csmc-dob"]
            ise_x = ise["after_transient"]["ise"]["x"]
            line = f"{kap:8.4f} {s_pk:10.3f} {e_pk:12.3f} {h_pk:12.3f} ({lost})  {ise_x:14.3g}"
            if margins:
                subprocess.run([binary, "margins", path, "--controllers", "csmc-dob", "--jobs",
                                "1", "--out", d], check=True, capture_output=True)
                m = json.load(open(os.path.join(d, "margins.json")))
                v = m["variants"].get("csmc-dob")
                line += "  " + (m["unperturbed_fails"].get("csmc-dob", "") if v is None else " | ".join(
                    f"{g} {1000 * v['delay_margin_s'][g]:.0f} ms x{v['gain_range'][g][0]:.2f}..x{v['gain_range'][g][1]:.2f}"
                    for g in ("roll-pitch", "yaw", "altitude", "horizontal", "arm")))
            print(line)


if __name__ == "__main__":
    if sys.argv[1:2] == ["linear"]:
        linear()
    elif sys.argv[1:2] == ["sweep"] and len(sys.argv) >= 3:
        sweep(sys.argv[2], "--margins" in sys.argv[3:])
    else:
        sys.exit(__doc__)
