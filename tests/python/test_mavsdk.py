"""MAVSDK (PyPI `mavsdk` 4: the native binding, C library bundled, no mavsdk_server) against the
mmuav-gateway SITL binary on its offboard link, as an offboard API would use a PX4 SITL.

The gateway runs from $MMUAV_BIN_DIR (default target/ci) on free loopback ports at
$MMUAV_GW_SPEED (default 5) times real time, and is stopped (SIGTERM) at the end.
"""

import math
import threading
import time

import pytest

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.telemetry import Telemetry

from sitl import SPEED, Sitl


@pytest.fixture
def gateway():
    sitl = Sitl()
    yield sitl.offboard_port
    err = sitl.stop()
    assert "panicked" not in err, err


def wait_for(pred, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def test_mavsdk_connects_reads_telemetry_and_arms(gateway):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    with Mavsdk(cfg) as mavsdk:
        assert mavsdk.add_any_connection(f"udpin://127.0.0.1:{gateway}") == \
            ConnectionResult.SUCCESS
        system = mavsdk.first_autopilot(10.0)
        assert system is not None, "no autopilot discovered within 10 s"
        telemetry = Telemetry(system)
        action = Action(system)

        lock = threading.Lock()
        pv, att = [], []

        def on_pv(data, _):
            with lock:
                pv.append((data.position.north_m, data.position.east_m, data.position.down_m))

        def on_att(data, _):
            with lock:
                att.append((data.roll_deg, data.pitch_deg, data.yaw_deg))

        telemetry.subscribe_position_velocity_ned(on_pv)
        telemetry.subscribe_attitude_euler(on_att)
        wait_for(lambda: len(pv) >= 10 and len(att) >= 10, 10, "position and attitude")
        with lock:
            n, e, d = pv[-1]
            roll, pitch, _yaw = att[-1]
        # On the ground at home, level. The SITL streams its estimator's attitude (real
        # sensors): level within the tilt error an accelerometer turn-on bias leaves (unobservable
        # at rest; PX4 Gazebo iris 0.196 m/s^2 per axis = 1.14 deg of tilt per sigma), 4 sigma.
        assert all(math.isfinite(v) for v in (n, e, d, roll, pitch))
        assert abs(n) < 0.05 and abs(e) < 0.05 and abs(d) < 0.05, pv[-1]
        assert abs(roll) < 4.6 and abs(pitch) < 4.6, att[-1]
        # The blocking getters agree.
        assert abs(telemetry.position_velocity_ned().position.down_m) < 0.05
        assert math.isfinite(telemetry.attitude_euler().roll_deg)

        assert not telemetry.armed()
        action.arm()  # raises ActionError unless COMMAND_ACK says ACCEPTED in time
        wait_for(telemetry.armed, 5, "armed state in HEARTBEAT")

        # PX4-style take-off (MAV_CMD_NAV_TAKEOFF, default 2.5 m): position_velocity_ned follows.
        action.takeoff()
        wait_for(lambda: pv[-1][2] < -2.3, 30.0 / SPEED + 10, "take-off to 2.5 m")
        wait_for(telemetry.in_air, 5, "in_air")
