"""Soak: a long hover of the mmuav-gateway SITL with telemetry streaming to a pymavlink client
(issue 12). Reports resident memory (start after warm-up, end, growth), the control loop's
missed deadlines (from the gateway's exit line), the adaptive estimates (ghat_*, dhat_* of
NAMED_VALUE_FLOAT: largest magnitude in the first and the last quarter) and the hover error.

    # the documented 1-hour soak at real time (outside CI):
    MMUAV_BIN_DIR=target/release python tests/python/soak.py --speed 1 --duration 3600
    # the short one of the test command (tests/python/test_soak.py): 120 s at 10 x real time

Loopback only; bounded by --duration (simulated seconds).
"""

import argparse
import json
import math
import os
import re
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")
from pymavlink import mavutil  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sitl  # noqa: E402

MAV_CMD_COMPONENT_ARM_DISARM = 400
POSITION_AND_YAW = 0b0000_1001_1111_1000


def rss_kib(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def soak(speed, duration, goal=(0.0, 0.0, -2.0)):
    old = sitl.SPEED
    sitl.SPEED = speed
    try:
        g = sitl.Sitl()
    finally:
        sitl.SPEED = old
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{g.gcs_port}",
                                   source_system=255, source_component=190)
    rss = []  # (sim s, KiB)
    est = []  # (sim s, name, value)
    pos = []  # (sim s, error m)
    t_sim = 0.0
    try:
        if m.wait_heartbeat(timeout=10) is None:
            raise RuntimeError("no HEARTBEAT")
        m.mav.command_long_send(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        next_sp = next_rss = 0.0
        wall_end = time.monotonic() + duration / speed + 60.0
        while t_sim < duration and time.monotonic() < wall_end:
            now = time.monotonic()
            if now >= next_sp:
                m.mav.set_position_target_local_ned_send(
                    0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, POSITION_AND_YAW,
                    *goal, 0, 0, 0, 0, 0, 0, 0.0, 0)
                next_sp = now + 0.1
            if now >= next_rss:
                rss.append((t_sim, rss_kib(g.proc.pid)))
                next_rss = now + 1.0
            msg = m.recv_match(type=["LOCAL_POSITION_NED", "NAMED_VALUE_FLOAT"], blocking=True,
                               timeout=0.2)
            if msg is None:
                continue
            t_sim = msg.time_boot_ms / 1000.0
            if msg.get_type() == "LOCAL_POSITION_NED":
                pos.append((t_sim, math.dist((msg.x, msg.y, msg.z), goal)))
            elif msg.name.startswith(("ghat", "dhat")):
                est.append((t_sim, msg.name, msg.value))
    finally:
        m.close()
        err = g.stop()
    run = re.search(r"stopped at .*", err)
    miss = re.search(r"(\d+) steps, (\d+) deadline misses \(> ([\d.]+) periods late, latest ([\d.]+) ms\)",
                     err)
    q = duration / 4
    first = [abs(v) for t, _, v in est if t < q]
    last = [abs(v) for t, _, v in est if t >= 3 * q]
    warm = [k for t, k in rss if t >= q]
    settled = [e for t, e in pos if t >= 20.0]
    return {
        "speed": speed,
        "duration_s": duration,
        "sim_reached_s": t_sim,
        "rss_kib_after_warmup": warm[0] if warm else None,
        "rss_kib_end": rss[-1][1] if rss else None,
        "rss_kib_max": max(k for _, k in rss) if rss else None,
        "rss_growth_kib": (warm[-1] - warm[0]) if warm else None,
        "steps": int(miss.group(1)) if miss else None,
        "deadline_misses": int(miss.group(2)) if miss else None,
        "deadline_periods": float(miss.group(3)) if miss else None,
        "latest_ms": float(miss.group(4)) if miss else None,
        "estimates_max_first_quarter": max(first) if first else None,
        "estimates_max_last_quarter": max(last) if last else None,
        "estimates_finite": all(math.isfinite(v) for _, _, v in est),
        "estimates_samples": len(est),
        "hover_error_max_m_after_20s": max(settled) if settled else None,
        "panicked": "panicked" in err,
        "gateway": run.group(0) if run else err[-500:],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--duration", type=float, default=3600.0, help="simulated seconds")
    a = ap.parse_args()
    print(json.dumps(soak(a.speed, a.duration), indent=2))


if __name__ == "__main__":
    main()
