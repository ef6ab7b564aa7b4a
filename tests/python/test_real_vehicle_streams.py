"""The real vehicle's streams (issue 17 part 4) with pymavlink: HIGHRES_IMU from the simulated IMU,
the estimate in ATTITUDE / LOCAL_POSITION_NED / ODOMETRY, the true state in HIL_STATE_QUATERNION,
checked against each other; `--sensors FILE` and its errors.

The default SITL scenario (mavlink-gateway/scenarios/sitl.toml) has the real sensors with
motion capture and the core's estimator in the loop. Bounds, and where they come from:

- IMU at rest and at hover: the specific force is +g up, i.e. HIGHRES_IMU.zacc = -g (FRD), within
  0.8 m/s^2 (4 sigma of the accelerometer's 0.196 m/s^2 turn-on bias, PX4's Gazebo iris);
  gyro within 0.035 rad/s of the true body rates HIL_STATE_QUATERNION carries (4 sigma of its
  0.0087 rad/s turn-on bias: on the real actuators the hover is not still, the attitude swings by
  a few hundredths of a radian, so the rates are not zero); means over the window.
- Estimate against HIL_STATE_QUATERNION at hover: tilt 0.08 rad (the estimator's tilt error on
  mocap is 21 mrad RMS, set by the unobservable accelerometer bias: docs/results.md, "The
  estimator"; 0.196 / 9.81 = 20 mrad per sigma, 4 sigma), yaw 0.02 rad (mocap heading 2 mrad);
  position 0.03 m (HIL_STATE_QUATERNION's lat/lon resolution is 1e-7 deg = 1.1 cm, alt 1 mm);
  velocity 0.05 m/s (its cm/s resolution and the estimate's noise).
"""

import math
import os
import subprocess
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")
from pymavlink import mavutil  # noqa: E402

from sitl import BIN, SPEED, Sitl  # noqa: E402

MAV_CMD_COMPONENT_ARM_DISARM = 400
POSITION_AND_YAW = 0b0000_1001_1111_1000
G = 9.81
EARTH_RADIUS = 6_371_000.0
HOME = (47.397742, 8.545594, 488.0)
STREAMS = ["HIGHRES_IMU", "ATTITUDE", "LOCAL_POSITION_NED", "ODOMETRY", "HIL_STATE_QUATERNION"]


class Link:
    def __init__(self, *extra):
        self.sitl = Sitl(*extra)
        self.m = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{self.sitl.gcs_port}", source_system=255, source_component=190)
        assert self.m.wait_heartbeat(timeout=10) is not None, "no HEARTBEAT within 10 s"

    def stop(self):
        self.m.close()
        return self.sitl.stop()

    def collect(self, seconds, types, on_tick=None):
        out = []
        end = time.monotonic() + seconds
        next_tick = 0.0
        while time.monotonic() < end:
            now = time.monotonic()
            if on_tick and now >= next_tick:
                on_tick()
                next_tick = now + 0.1
            m = self.m.recv_match(type=types, blocking=True, timeout=0.05)
            if m is not None:
                out.append(m)
        return out

    def setpoint(self, x, y, z):
        self.m.mav.set_position_target_local_ned_send(
            0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, POSITION_AND_YAW,
            x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)


@pytest.fixture
def link():
    g = Link()
    yield g
    g.stop()


def euler(q):
    """ZYX roll, pitch, yaw of a [w, x, y, z] quaternion."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def rotate(q, v):
    """The body vector v in the local frame, q = [w, x, y, z] body -> local."""
    w, x, y, z = q
    r = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    return [sum(r[i][j] * v[j] for j in range(3)) for i in range(3)]


def hil_ned(h):
    """HIL_STATE_QUATERNION's position (flat Earth about home, as the gateway) and velocity."""
    n = math.radians(h.lat * 1e-7 - HOME[0]) * EARTH_RADIUS
    e = math.radians(h.lon * 1e-7 - HOME[1]) * EARTH_RADIUS * math.cos(math.radians(HOME[0]))
    d = -(h.alt * 1e-3 - HOME[2])
    return (n, e, d), (h.vx / 100.0, h.vy / 100.0, h.vz / 100.0)


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def pairs(msgs, kind):
    """(estimate message of `kind`, HIL_STATE_QUATERNION) sent at the same simulation time."""
    truth = {m.time_usec // 1000: m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION"}
    out = []
    for m in msgs:
        if m.get_type() != kind:
            continue
        ms = m.time_boot_ms if hasattr(m, "time_boot_ms") else m.time_usec // 1000
        if ms in truth:
            out.append((m, truth[ms]))
    return out


def mean(xs):
    return sum(xs) / len(xs)


def check_imu(msgs, what):
    imus = [m for m in msgs if m.get_type() == "HIGHRES_IMU"]
    assert len(imus) > 20, what
    for m in imus:
        # acc and gyro updated, no magnetometer / barometer / thermometer modelled
        assert m.fields_updated == 0b11_1111, (what, m.fields_updated)
    acc = [mean([getattr(m, f) for m in imus]) for f in ("xacc", "yacc", "zacc")]
    assert abs(acc[2] + G) < 0.8 and abs(acc[0]) < 0.8 and abs(acc[1]) < 0.8, (what, acc)
    # the gyro's error: against the true body rates (FRD both) sent at the same simulation time
    truth = {m.time_usec: m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION"}
    both = [(m, truth[m.time_usec]) for m in imus if m.time_usec in truth]
    assert len(both) > 20, (what, len(both))
    gyro = [mean([getattr(m, f) - getattr(h, t) for m, h in both])
            for f, t in (("xgyro", "rollspeed"), ("ygyro", "pitchspeed"), ("zgyro", "yawspeed"))]
    assert all(abs(w) < 0.035 for w in gyro), (what, gyro)
    # not a constant: the IMU has white noise (1.86e-3 m/s^2/sqrt(Hz) at 1 kHz: 0.06 m/s^2)
    assert len({round(m.zacc, 6) for m in imus}) > len(imus) // 2, what


def check_estimate(msgs, what):
    att = pairs(msgs, "ATTITUDE")
    assert len(att) > 20, (what, len(att))
    worst_tilt = worst_yaw = 0.0
    for a, h in att:
        r, p, y = euler(h.attitude_quaternion)
        worst_tilt = max(worst_tilt, abs(a.roll - r), abs(a.pitch - p))
        worst_yaw = max(worst_yaw, abs(wrap(a.yaw - y)))
    lp = pairs(msgs, "LOCAL_POSITION_NED")
    assert len(lp) > 20, (what, len(lp))
    worst_pos = worst_vel = worst_q = 0.0
    for m, h in lp:
        p, v = hil_ned(h)
        worst_pos = max(worst_pos, math.dist((m.x, m.y, m.z), p))
        worst_vel = max(worst_vel, math.dist((m.vx, m.vy, m.vz), v))
    od = pairs(msgs, "ODOMETRY")
    assert len(od) > 10, (what, len(od))
    for m, h in od:
        assert m.frame_id == mavutil.mavlink.MAV_FRAME_LOCAL_NED
        assert m.child_frame_id == mavutil.mavlink.MAV_FRAME_BODY_FRD
        assert m.estimator_type == mavutil.mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT
        p, v = hil_ned(h)
        worst_pos = max(worst_pos, math.dist((m.x, m.y, m.z), p))
        # body-frame velocity back to NED with the estimate's own attitude
        worst_vel = max(worst_vel, math.dist(rotate(m.q, (m.vx, m.vy, m.vz)), v))
        dot = abs(sum(a * b for a, b in zip(m.q, h.attitude_quaternion)))
        worst_q = max(worst_q, 2 * math.acos(min(1.0, dot)))
    print(f"{what}: estimate vs truth, worst tilt {worst_tilt:.4f} rad, yaw {worst_yaw:.4f} "
          f"rad, ODOMETRY attitude {worst_q:.4f} rad, position {worst_pos:.4f} m, velocity {worst_vel:.4f} m/s "
          f"({len(att)} ATTITUDE, {len(lp)} LOCAL_POSITION_NED, {len(od)} ODOMETRY pairs)")
    assert worst_tilt < 0.08, (what, worst_tilt)
    assert worst_yaw < 0.02, (what, worst_yaw)
    assert worst_q < 0.08 + 0.02, (what, worst_q)
    assert worst_pos < 0.03, (what, worst_pos)
    assert worst_vel < 0.05, (what, worst_vel)
    return att


def test_streams_of_the_real_vehicle_on_the_ground_and_at_hover(link):
    window = 3.0
    msgs = link.collect(window, STREAMS)
    rate = {k: sum(1 for m in msgs if m.get_type() == k) / window for k in STREAMS}
    # PX4's defaults (mavlink_main.cpp, onboard link): HIGHRES_IMU 50 Hz, ODOMETRY 30 Hz; our
    # HIL_STATE_QUATERNION 50 Hz; +-20 % for scheduling jitter
    assert 40 <= rate["HIGHRES_IMU"] <= 60, rate
    assert 24 <= rate["ODOMETRY"] <= 36, rate
    assert 40 <= rate["HIL_STATE_QUATERNION"] <= 60, rate
    check_imu(msgs, "on the ground")
    check_estimate(msgs, "on the ground")
    hil = [m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION"][-1]
    assert abs(hil.alt - 488_000) < 20 and abs(hil.zacc) < 50, hil  # at rest on the ground

    link.m.mav.command_long_send(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    goal = (0.5, -0.5, -2.0)
    keep = lambda: link.setpoint(*goal)  # noqa: E731
    # the hold filter (1 rad/s) takes about 8 s of simulation time to settle
    link.collect(10.0 / SPEED + 1.0, ["HEARTBEAT"], keep)
    msgs = link.collect(window, STREAMS, keep)
    att = check_estimate(msgs, "at hover")
    assert all(h.alt > 489_500 for _, h in att), "in the air (truth)"
    check_imu(msgs, "at hover")
    # the estimate is not the truth copied: the two differ by the estimator's error
    assert any(abs(a.roll - euler(h.attitude_quaternion)[0]) > 1e-5 for a, h in att)


def test_true_state_sensors_file_streams_the_truth(tmp_path):
    f = tmp_path / "truth.toml"
    f.write_text('[sensors]\nmodel = "true_state"\n')
    link = Link("--sensors", str(f))
    try:
        msgs = link.collect(2.0, STREAMS)
    finally:
        link.stop()
    att = pairs(msgs, "ATTITUDE")
    assert len(att) > 20
    for a, h in att:
        r, p, y = euler(h.attitude_quaternion)
        assert abs(a.roll - r) < 1e-4 and abs(a.pitch - p) < 1e-4 and abs(wrap(a.yaw - y)) < 1e-4
    # the noise-free IMU of the true state: exactly -g on z at rest
    imus = [m for m in msgs if m.get_type() == "HIGHRES_IMU"]
    assert imus and all(abs(m.zacc + G) < 1e-3 and abs(m.xgyro) < 1e-6 for m in imus)


@pytest.mark.parametrize("text, named", [
    ('[sensors]\nmodle = "real"\n', "modle"),
    ('[sensors.fix]\nlatency_s = -1.0\n', "sensors.fix.latency_s"),
    ('[plant]\nm = 1.0\n', "no [sensors]"),
    ('[sensors\n', "--sensors"),
])
def test_a_bad_sensors_file_is_a_clear_error(tmp_path, text, named):
    assert BIN.exists()
    f = tmp_path / "bad.toml"
    f.write_text(text)
    r = subprocess.run([str(BIN), "sitl", "--sensors", str(f), "--gcs", "udpout:127.0.0.1:9",
                        "--offboard", "udpout:127.0.0.1:9", "--duration", "0.1"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, r
    assert named in r.stderr and "panicked" not in r.stderr, r.stderr
