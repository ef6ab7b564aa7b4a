"""pymavlink (PyPI) against the mmuav-gateway SITL: issue 10's rotor loss over MAVLink.

Take-off to 5 m, MAV_CMD_INJECT_FAILURE motor 1 OFF at hover, 20 s of hold, LAND. The controller
is not told (the SITL's default): its rotor monitor must find the rotor, and a STATUSTEXT must say
which rotor and when. Asserted with the issue's bounds, over the 20 s after the failure: altitude
within 1 m and horizontal position within 1 m of the hold point, tilt within 30 deg after a 1 s
transient; then LAND lands (on the ground, disarmed) within 1 m of the hold point. The yaw rate is
printed (the vehicle spins about its thrust axis: yaw is given up, docs/results.md "Rotor loss").

The gateway runs $MMUAV_GW_SPEED (default 5) times faster than real time; times below are
simulation times (time_boot_ms and the t= of the STATUSTEXTs).
"""
import math
import os
import re
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")
from pymavlink import mavutil  # noqa: E402

from sitl import SPEED, Sitl  # noqa: E402

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_LAND = 21
MAV_CMD_INJECT_FAILURE = 420
FAILURE_UNIT_SYSTEM_MOTOR = 101
FAILURE_TYPE_OFF = 1
MAV_RESULT_ACCEPTED = 0
ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED
HOME_ALT_M = 488.0  # the SITL's home altitude (AMSL), docs/mavlink.md
HOVER_M = 5.0

# The issue's bounds (PX4's SITL test of a hexacopter with motor 1 killed allows 4 m and 5 m).
ALT_BOUND_M = 1.0
HORIZ_BOUND_M = 1.0
TILT_BOUND_DEG = 30.0
TRANSIENT_S = 1.0
LANDING_BOUND_M = 1.0
DETECTION_BOUND_S = 0.1  # PX4's failure-detector window


@pytest.fixture
def link():
    sitl = Sitl()
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{sitl.gcs_port}",
                                   source_system=255, source_component=190)
    assert m.wait_heartbeat(timeout=10) is not None, "no HEARTBEAT within 10 s"
    yield m
    m.close()
    sitl.stop()


def command(m, cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    m.mav.command_long_send(1, 1, cmd, 0, *p)
    ack = m.recv_match(type="COMMAND_ACK", condition=f"COMMAND_ACK.command=={cmd}",
                       blocking=True, timeout=3)
    assert ack is not None and ack.result == MAV_RESULT_ACCEPTED, (cmd, ack)


def collect(m, sim_seconds, types):
    """Every message of `types` for `sim_seconds` of simulation time (wall time / SPEED)."""
    out = []
    end = time.monotonic() + sim_seconds / SPEED
    while time.monotonic() < end:
        msg = m.recv_match(type=types, blocking=True, timeout=0.05)
        if msg is not None:
            out.append(msg)
    return out


def wait_for(m, predicate, types, sim_timeout):
    end = time.monotonic() + sim_timeout / SPEED + 2.0
    while time.monotonic() < end:
        msg = m.recv_match(type=types, blocking=True, timeout=0.2)
        if msg is not None and predicate(msg):
            return msg
    return None


def test_motor_off_at_hover_is_detected_held_and_landed(link):
    m = link
    command(m, MAV_CMD_COMPONENT_ARM_DISARM, 1)
    command(m, MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, HOME_ALT_M + HOVER_M)
    up = wait_for(m, lambda p: abs(p.z + HOVER_M) < 0.05 and abs(p.vz) < 0.05,
                  ["LOCAL_POSITION_NED"], sim_timeout=30.0)
    assert up is not None, "did not reach the 5 m hover"
    collect(m, 2.0, ["LOCAL_POSITION_NED"])  # settle
    hold = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=2)
    x0, y0, z0 = hold.x, hold.y, hold.z

    command(m, MAV_CMD_INJECT_FAILURE, FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_OFF, 1)
    msgs = collect(m, 20.0, ["LOCAL_POSITION_NED", "ATTITUDE", "STATUSTEXT", "HEARTBEAT"])
    texts = [x.text for x in msgs if x.get_type() == "STATUSTEXT"]
    injected = [re.match(r"Failure: motor 1 off t=([0-9.]+)s", t) for t in texts]
    injected = [float(x.group(1)) for x in injected if x]
    detected = [re.match(r"Rotor (\d) failed: detected t=([0-9.]+)s", t) for t in texts]
    detected = [(int(x.group(1)), float(x.group(2))) for x in detected if x]
    assert injected, texts
    assert detected, texts
    t_fail = injected[0]
    rotor, t_det = detected[0]
    assert rotor == 1, texts
    assert 0.0 < t_det - t_fail <= DETECTION_BOUND_S, (t_fail, t_det)

    pos = [x for x in msgs if x.get_type() == "LOCAL_POSITION_NED"]
    att = [x for x in msgs if x.get_type() == "ATTITUDE"]
    assert len(pos) > 100 and len(att) > 100
    assert pos[-1].time_boot_ms / 1e3 - t_fail > 15.0, ("20 s of hold were not covered", texts)
    alt_err = max(abs(p.z - z0) for p in pos)
    horiz_err = max(math.hypot(p.x - x0, p.y - y0) for p in pos)
    after = [a for a in att if a.time_boot_ms / 1e3 >= t_fail + TRANSIENT_S]
    tilt = max(math.degrees(max(abs(a.roll), abs(a.pitch))) for a in after)
    yaw_rate = max(abs(a.yawspeed) for a in after)
    print(f"rotor 1 off at t={t_fail:.3f}s, detected t={t_det:.3f}s "
          f"({(t_det - t_fail) * 1e3:.0f} ms): altitude error {alt_err:.3f} m, horizontal "
          f"{horiz_err:.3f} m, tilt after {TRANSIENT_S} s {tilt:.1f} deg, "
          f"peak yaw rate {yaw_rate:.2f} rad/s")
    assert alt_err <= ALT_BOUND_M, alt_err
    assert horiz_err <= HORIZ_BOUND_M, horiz_err
    assert tilt <= TILT_BOUND_DEG, tilt
    assert all(h.base_mode & ARMED for h in msgs if h.get_type() == "HEARTBEAT")

    command(m, MAV_CMD_NAV_LAND)
    down = wait_for(m, lambda h: h.get_type() == "HEARTBEAT" and not h.base_mode & ARMED,
                    ["HEARTBEAT"], sim_timeout=60.0)
    assert down is not None, "not landed and disarmed within 60 s"
    last = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=2)
    landing_err = math.hypot(last.x - x0, last.y - y0)
    print(f"landed {landing_err:.3f} m from the hold point, z {last.z:.3f} m")
    assert abs(last.z) < 0.05, last
    assert landing_err <= LANDING_BOUND_M, landing_err
