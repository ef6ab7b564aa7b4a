"""Flight logs: `mmuav-gateway sitl --tlog FILE` and `mmuav-sim run --tlog` write the .tlog
format (each MAVLink frame after a big-endian u64 of microseconds since the Unix epoch), read
back here with pymavlink's own `mavlogdump.py`, the tool users open logs with.

The gateway runs from $MMUAV_BIN_DIR (default target/ci) at $MMUAV_GW_SPEED times real time.
"""

import csv
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")
from pymavlink import mavutil  # noqa: E402

from sitl import BIN, ROOT, Sitl  # noqa: E402

MAVLOGDUMP = Path(sys.executable).parent / "mavlogdump.py"
M = mavutil.mavlink


def dump(path):
    """Every message of the log, as mavlogdump.py --format json prints them."""
    assert MAVLOGDUMP.exists(), f"{MAVLOGDUMP} missing: pip install pymavlink"
    out = subprocess.run([sys.executable, str(MAVLOGDUMP), "--format", "json", str(path)],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def test_gateway_tlog_holds_what_was_streamed(tmp_path):
    log = tmp_path / "flight.tlog"
    sitl = Sitl("--tlog", str(log))
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{sitl.gcs_port}",
                                   source_system=255, source_component=190)
    got = {"ATTITUDE": [], "LOCAL_POSITION_NED": [], "HEARTBEAT": []}
    t_start = time.time()
    try:
        assert m.wait_heartbeat(timeout=10) is not None
        m.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        m.mav.command_long_send(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, math.nan, math.nan,
                                math.nan, math.nan)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            msg = m.recv_match(type=list(got), blocking=True, timeout=0.1)
            if msg is not None:
                got[msg.get_type()].append(msg.to_dict())
    finally:
        m.close()
        err = sitl.stop()
    assert "panicked" not in err, err
    assert "frames to" in err, err  # "wrote N frames to FILE" at exit
    t_end = time.time()

    msgs = dump(log)
    assert msgs, "empty log"
    stamps = [x["meta"]["timestamp"] for x in msgs]
    assert stamps == sorted(stamps)
    assert t_start - 1 <= stamps[0] and stamps[-1] <= t_end + 1, (t_start, stamps[0], stamps[-1])
    logged = {}
    for x in msgs:
        logged.setdefault(x["meta"]["type"], []).append(x["data"])
    for kind in ("ATTITUDE", "LOCAL_POSITION_NED"):
        mine = got[kind]
        assert len(mine) > 50, (kind, len(mine))
        # Between the first and the last one the client received, the log holds exactly the
        # same messages (loopback loses none), field for field.
        t0, t1 = mine[0]["time_boot_ms"], mine[-1]["time_boot_ms"]
        window = [d for d in logged[kind] if t0 <= d["time_boot_ms"] <= t1]
        assert len(window) == len(mine), (kind, len(window), len(mine))
        for a, b in zip(window, mine):
            for k, v in b.items():
                if k != "mavpackettype":
                    assert a[k] == v, (kind, k, a[k], v)
    # The take-off shows in the log: climbing to 2.5 m (NED z negative).
    assert min(d["z"] for d in logged["LOCAL_POSITION_NED"]) < -0.5
    assert len(logged["HEARTBEAT"]) >= len(got["HEARTBEAT"])


SHORT = ROOT / "scenarios" / "scenario2.toml"


def test_sim_run_tlog_matches_its_timeseries(tmp_path):
    sim = BIN.parent / "mmuav-sim"
    assert sim.exists(), f"{sim} missing: cargo build -p mmuav-sim --profile ci"
    # Scenario 2, cut to 3 s.
    text = SHORT.read_text()
    lines = [("duration_s = 3.0" if line.startswith("duration_s") else line)
             for line in text.splitlines()]
    sc = tmp_path / "short.toml"
    sc.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    r = subprocess.run([str(sim), "run", str(sc), "-c", "pt2fasmc", "-o", str(out), "--tlog"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr + r.stdout
    log = out / "pt2fasmc" / "flight.tlog"
    msgs = dump(log)
    with open(out / "pt2fasmc" / "timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    att = [x["data"] for x in msgs if x["meta"]["type"] == "ATTITUDE"]
    pos = [x["data"] for x in msgs if x["meta"]["type"] == "LOCAL_POSITION_NED"]
    hb = [x for x in msgs if x["meta"]["type"] == "HEARTBEAT"]
    assert len(att) == len(rows) == len(pos), (len(att), len(rows), len(pos))
    assert len(hb) >= 3
    for a, p, row in zip(att, pos, rows):
        assert a["time_boot_ms"] == round(float(row["t"]) * 1000)
        # z-up frame to NED: x north, y west, z up.
        for got, want in ((a["roll"], float(row["phi"])), (a["pitch"], -float(row["theta"])),
                          (p["x"], float(row["x"])), (p["y"], -float(row["y"])),
                          (p["z"], -float(row["z"])), (p["vz"], -float(row["vz"]))):
            assert abs(got - want) <= 1e-6 * max(1.0, abs(want)), (row["t"], got, want)
    # Log time runs with simulation time.
    stamps = [x["meta"]["timestamp"] for x in msgs]
    assert abs((stamps[-1] - stamps[0]) - float(rows[-1]["t"])) < 0.02
