"""pymavlink (PyPI) against the mmuav-gateway SITL binary.

Each test starts its own gateway (the release binary from $MMUAV_BIN_DIR, default target/ci) on
free loopback ports, faster than real time ($MMUAV_GW_SPEED, default 5), and kills it at the end.
Stream rates are wall-clock rates whatever the speed; simulation time is in time_boot_ms.
"""

import os
import random
import socket
import threading
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")
from pymavlink import mavutil  # noqa: E402

from sitl import SPEED, Sitl  # noqa: E402

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_INJECT_FAILURE = 420
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
FAILURE_UNIT_SYSTEM_MOTOR = 101
FAILURE_TYPE_WRONG = 4
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_UNSUPPORTED = 3
ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED
# SET_POSITION_TARGET_LOCAL_NED type_mask: use x, y, z and yaw only.
POSITION_AND_YAW = 0b0000_1001_1111_1000


class Gateway:
    """A running mmuav-gateway with a pymavlink link on its GCS port."""

    def __init__(self, *extra):
        self.sitl = Sitl(*extra)
        self.m = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{self.sitl.gcs_port}", source_system=255, source_component=190)
        hb = self.m.wait_heartbeat(timeout=10)
        assert hb is not None, "no HEARTBEAT within 10 s"
        self.heartbeat = hb

    def stop(self):
        self.m.close()
        return self.sitl.stop()

    # -- helpers ---------------------------------------------------------------------------
    def command(self, cmd, *params, target_system=1):
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(target_system, 1, cmd, 0, *p)

    def ack(self, cmd, timeout=3.0):
        return self.m.recv_match(type="COMMAND_ACK", condition=f"COMMAND_ACK.command=={cmd}",
                                 blocking=True, timeout=timeout)

    def collect(self, seconds, types, on_tick=None):
        """Every message of `types` for `seconds` of wall time, as (wall time, msg)."""
        out = []
        end = time.monotonic() + seconds
        next_tick = 0.0
        while True:
            now = time.monotonic()
            if now >= end:
                return out
            if on_tick and now >= next_tick:
                on_tick()
                next_tick = now + 0.1
            msg = self.m.recv_match(type=types, blocking=True, timeout=min(0.05, end - now))
            if msg is not None:
                out.append((time.monotonic(), msg))

    def setpoint(self, x, y, z, yaw=0.0):
        self.m.mav.set_position_target_local_ned_send(
            0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, POSITION_AND_YAW,
            x, y, z, 0, 0, 0, 0, 0, 0, yaw, 0)

    def texts(self, msgs):
        return [m.text for _, m in msgs if m.get_type() == "STATUSTEXT"]


@pytest.fixture
def gw():
    g = Gateway()
    yield g
    g.stop()


def count(msgs, kind):
    return sum(1 for _, m in msgs if m.get_type() == kind)


def test_heartbeat_identity_and_stream_rates(gw):
    hb = gw.heartbeat
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.type == mavutil.mavlink.MAV_TYPE_HEXAROTOR
    assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
    assert hb.base_mode & ARMED == 0, "starts disarmed"
    window = 3.0
    kinds = ["HEARTBEAT", "SYS_STATUS", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED",
             "GLOBAL_POSITION_INT", "SERVO_OUTPUT_RAW", "ACTUATOR_OUTPUT_STATUS",
             "NAMED_VALUE_FLOAT", "HOME_POSITION", "EXTENDED_SYS_STATE"]
    msgs = gw.collect(window, kinds)
    rate = {k: count(msgs, k) / window for k in kinds}
    # Default rates (docs/mavlink.md); +-20 % for scheduling jitter on a shared machine.
    for k in ["ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"]:
        assert 40 <= rate[k] <= 60, (k, rate[k])
    for k in ["SERVO_OUTPUT_RAW", "ACTUATOR_OUTPUT_STATUS"]:
        assert 8 <= rate[k] <= 12, (k, rate[k])
    for k in ["HEARTBEAT", "SYS_STATUS", "EXTENDED_SYS_STATE"]:
        assert 2 <= count(msgs, k) <= 4, (k, count(msgs, k))
    assert count(msgs, "HOME_POSITION") >= 1
    names = {m.name for _, m in msgs if m.get_type() == "NAMED_VALUE_FLOAT"}
    for n in ["q1", "q2", "s_phi", "s_z", "s_q2", "dhat_1", "dhat_72", "ghat_1", "sat", "status",
              "fail_mask", "unalloc_4"]:
        assert n in names, (n, sorted(names))
    # 10 Hz per name.
    q1 = sum(1 for _, m in msgs if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "q1")
    assert 8 <= q1 / window <= 12
    sys_status = [m for _, m in msgs if m.get_type() == "SYS_STATUS"][-1]
    # Healthy = present, plus the (absent) geofence reported without error.
    assert sys_status.onboard_control_sensors_health == (
        sys_status.onboard_control_sensors_present | mavutil.mavlink.MAV_SYS_STATUS_GEOFENCE)
    assert sys_status.onboard_control_sensors_present & mavutil.mavlink.MAV_SYS_STATUS_GEOFENCE == 0
    # On the ground at home: NED z = 0, global altitude = home altitude (488 m).
    lp = [m for _, m in msgs if m.get_type() == "LOCAL_POSITION_NED"][-1]
    gp = [m for _, m in msgs if m.get_type() == "GLOBAL_POSITION_INT"][-1]
    assert abs(lp.z) < 0.05 and abs(gp.alt - 488000) < 100
    # The simulation keeps the requested pace: sim time / wall time = speed.
    att = [(t, m.time_boot_ms) for t, m in msgs if m.get_type() == "ATTITUDE"]
    pace = (att[-1][1] - att[0][1]) / 1000.0 / (att[-1][0] - att[0][0])
    assert abs(pace - SPEED) / SPEED < 0.15, pace


def test_autopilot_version_and_message_interval(gw):
    gw.command(MAV_CMD_REQUEST_MESSAGE, 148)
    ack = gw.ack(MAV_CMD_REQUEST_MESSAGE)
    assert ack is not None and ack.result == MAV_RESULT_ACCEPTED
    av = gw.m.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=3)
    assert av is not None
    assert av.capabilities & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2

    gw.command(MAV_CMD_SET_MESSAGE_INTERVAL, 30, 100_000)  # ATTITUDE at 10 Hz
    ack = gw.ack(MAV_CMD_SET_MESSAGE_INTERVAL)
    assert ack is not None and ack.result == MAV_RESULT_ACCEPTED
    msgs = gw.collect(2.0, ["ATTITUDE", "LOCAL_POSITION_NED"])
    assert 8 <= count(msgs, "ATTITUDE") / 2.0 <= 12
    assert 40 <= count(msgs, "LOCAL_POSITION_NED") / 2.0 <= 60, "other streams unchanged"
    gw.command(MAV_CMD_SET_MESSAGE_INTERVAL, 30, -1)  # off
    assert gw.ack(MAV_CMD_SET_MESSAGE_INTERVAL).result == MAV_RESULT_ACCEPTED
    msgs = gw.collect(1.0, ["ATTITUDE"])
    assert count(msgs, "ATTITUDE") <= 1
    gw.command(MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000)  # nothing streamed with that id
    assert gw.ack(MAV_CMD_SET_MESSAGE_INTERVAL).result == MAV_RESULT_UNSUPPORTED


def test_arm_fly_to_setpoint_inject_motor_failure_and_stay_in_the_air(gw):
    gw.command(MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ack = gw.ack(MAV_CMD_COMPONENT_ARM_DISARM, timeout=1.0)
    assert ack is not None and ack.result == MAV_RESULT_ACCEPTED
    hb = gw.m.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
    assert hb.base_mode & ARMED

    goal = (1.0, 0.5, -2.0)  # NED: 2 m up
    gw.setpoint(*goal)
    deadline = time.monotonic() + 40.0 / SPEED + 10.0
    reached = None
    while time.monotonic() < deadline:
        gw.setpoint(*goal)
        lp = gw.m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1)
        if lp and max(abs(lp.x - goal[0]), abs(lp.y - goal[1]), abs(lp.z - goal[2])) < 0.05:
            reached = lp
            break
    assert reached is not None, "vehicle did not reach the setpoint"

    def servo_means(msgs):
        s = [m for _, m in msgs if m.get_type() == "SERVO_OUTPUT_RAW"]
        assert len(s) >= 5
        return [sum(getattr(m, f"servo{i}_raw") for m in s) / len(s) for i in range(1, 7)]

    keep = lambda: gw.setpoint(*goal)  # noqa: E731
    before = servo_means(gw.collect(1.0, ["SERVO_OUTPUT_RAW"], keep))
    assert all(1000 < v < 2000 for v in before), before

    gw.command(MAV_CMD_INJECT_FAILURE, FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_WRONG, 1)
    ack = gw.ack(MAV_CMD_INJECT_FAILURE)
    assert ack is not None and ack.result == MAV_RESULT_ACCEPTED
    msgs = gw.collect(20.0 / SPEED + 1.0,
                      ["STATUSTEXT", "SERVO_OUTPUT_RAW", "LOCAL_POSITION_NED", "HEARTBEAT"], keep)
    texts = gw.texts(msgs)
    assert any(t.startswith("Failure: motor 1") for t in texts), texts
    assert not any("stopped" in t for t in texts), texts
    # Rotor 1 lost half its thrust: the controller's rotor monitor finds it (issue 10) and
    # says so; the allocation then shares the load out.
    assert any(t.startswith("Rotor 1 at ") and "detected t=" in t for t in texts), texts
    after = servo_means(msgs[len(msgs) // 2:])
    assert all(1000 < v < 2000 for v in after), after
    pos = [m for _, m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    assert len(pos) > 50
    assert all(p.z < -1.5 for p in pos), "vehicle stayed in the air"
    last = pos[-1]
    assert max(abs(last.x - goal[0]), abs(last.y - goal[1]), abs(last.z - goal[2])) < 0.1
    assert all(m.base_mode & ARMED for _, m in msgs if m.get_type() == "HEARTBEAT")
    assert [m for _, m in msgs if m.get_type() == "HEARTBEAT"][-1].system_status == \
        mavutil.mavlink.MAV_STATE_CRITICAL

    # An unsupported failure unit is refused as PX4 does.
    gw.command(MAV_CMD_INJECT_FAILURE, 0, 1, 1)
    assert gw.ack(MAV_CMD_INJECT_FAILURE).result == MAV_RESULT_UNSUPPORTED


def test_parameters_read_set_and_refuse(gw):
    gw.m.mav.param_request_list_send(1, 1)
    values = {}
    total = None
    end = time.monotonic() + 10
    while time.monotonic() < end and (total is None or len(values) < total):
        p = gw.m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if p:
            total = p.param_count
            values[p.param_index] = (p.param_id, p.param_value)
    assert total and len(values) == total and sorted(values) == list(range(total))
    names = {n: v for n, v in values.values()}
    assert "SMC_LAM_X" in names, sorted(names)

    old = names["SMC_LAM_X"]
    new = round(old * 1.25 + 0.01, 3)
    gw.m.mav.param_set_send(1, 1, b"SMC_LAM_X", new, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    p = gw.m.recv_match(type="PARAM_VALUE", condition="PARAM_VALUE.param_id=='SMC_LAM_X'",
                        blocking=True, timeout=3)
    assert p is not None and abs(p.param_value - new) < 1e-4

    gw.m.mav.param_set_send(1, 1, b"SMC_LAM_X", 1e9, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    msgs = gw.collect(1.0, ["PARAM_VALUE", "STATUSTEXT"])
    assert any(t.startswith("Param refused: SMC_LAM_X") for t in gw.texts(msgs)), gw.texts(msgs)
    pv = [m for _, m in msgs if m.get_type() == "PARAM_VALUE"]
    assert pv and abs(pv[-1].param_value - new) < 1e-4, "old value kept"

    gw.m.mav.param_request_read_send(1, 1, b"SMC_LAM_X", -1)
    p = gw.m.recv_match(type="PARAM_VALUE", condition="PARAM_VALUE.param_id=='SMC_LAM_X'",
                        blocking=True, timeout=3)
    assert p is not None and abs(p.param_value - new) < 1e-4


def test_bad_input_is_dropped_and_the_pace_kept(gw):
    addr = next(iter(gw.m.clients))  # the gateway's socket
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = random.Random(5)
    good = gw.m.mav.command_long_encode(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    frame = bytearray(good.pack(gw.m.mav))
    bad_crc = bytearray(frame)
    bad_crc[-1] ^= 0xFF
    unknown = bytearray(frame)
    unknown[7:10] = bytes([0xAB, 0xCD, 0x00])  # no such message id in common
    samples = [bytes(frame[: len(frame) // 2]), bytes(bad_crc), bytes(unknown), b"\xfd", b""]
    sent = [0]
    stop = threading.Event()

    def flood():
        while not stop.is_set():
            for _ in range(50):
                if rng.random() < 0.5:
                    d = bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 300)))
                else:
                    d = rng.choice(samples)
                raw.sendto(d, addr)
                sent[0] += 1
            time.sleep(0.005)

    t = threading.Thread(target=flood)
    t.start()
    try:
        msgs = gw.collect(3.0, ["ATTITUDE", "HEARTBEAT", "COMMAND_ACK", "SYS_STATUS"])
    finally:
        stop.set()
        t.join()
    assert sent[0] > 1000
    assert count(msgs, "COMMAND_ACK") == 0, "nothing in the flood was a valid command"
    assert all(m.base_mode & ARMED == 0 for _, m in msgs if m.get_type() == "HEARTBEAT")
    att = [(t, m.time_boot_ms) for t, m in msgs if m.get_type() == "ATTITUDE"]
    assert 40 <= len(att) / 3.0 <= 60, "streams kept their rate"
    pace = (att[-1][1] - att[0][1]) / 1000.0 / (att[-1][0] - att[0][0])
    assert abs(pace - SPEED) / SPEED < 0.15, f"pace {pace} under the flood"
    # Dropped frames are counted (SYS_STATUS.errors_comm).
    st = gw.m.recv_match(type="SYS_STATUS", blocking=True, timeout=3)
    assert st.errors_comm > 500, st.errors_comm

    # A command for another system is ignored; an absurd setpoint refused with STATUSTEXT.
    gw.command(MAV_CMD_COMPONENT_ARM_DISARM, 1, target_system=42)
    assert gw.ack(MAV_CMD_COMPONENT_ARM_DISARM, timeout=1.0) is None
    gw.setpoint(1e6, 0.0, -2.0)
    msgs = gw.collect(1.0, ["STATUSTEXT"])
    assert any(t.startswith("Refused: setpoint") for t in gw.texts(msgs)), gw.texts(msgs)
    err = gw.stop()
    assert "counters" in err and "panicked" not in err, err


def test_signing_refuses_unsigned_and_replayed_commands(tmp_path):
    key = bytes(range(32))
    key_file = tmp_path / "key.hex"
    key_file.write_text(key.hex() + "\n")
    g = Gateway("--signing-key", str(key_file))
    try:
        # Unsigned ARM: refused, reported, not applied, no ACK.
        g.command(MAV_CMD_COMPONENT_ARM_DISARM, 1)
        msgs = g.collect(1.5, ["COMMAND_ACK", "STATUSTEXT", "HEARTBEAT"])
        assert count(msgs, "COMMAND_ACK") == 0
        assert any(t.startswith("Refused unsigned COMMAND_LONG") for t in g.texts(msgs)), \
            g.texts(msgs)
        assert all(m.base_mode & ARMED == 0 for _, m in msgs if m.get_type() == "HEARTBEAT")

        # Signed with the key: accepted, and everything the vehicle sends is signed.
        g.m.setup_signing(key, sign_outgoing=True)
        arm = g.m.mav.command_long_encode(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                          1, 0, 0, 0, 0, 0, 0)
        g.m.mav.send(arm)
        replay = bytes(arm.get_msgbuf())
        ack = g.ack(MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack is not None and ack.result == MAV_RESULT_ACCEPTED
        hb = g.m.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        assert hb.base_mode & ARMED and hb._signed

        # Disarm (signed), then replay the signed ARM: refused, stays disarmed.
        g.command(MAV_CMD_COMPONENT_ARM_DISARM, 0)
        assert g.ack(MAV_CMD_COMPONENT_ARM_DISARM).result == MAV_RESULT_ACCEPTED
        # Refusal reports are limited to one a second. Keep reading while waiting: a sleeping
        # client lets the telemetry fill its socket buffer, and the kernel then drops the
        # refusal report that this test waits for (seen as a 1-in-5 flake).
        g.collect(1.1, ["STATUSTEXT"])
        g.m.write(replay)
        msgs = g.collect(1.5, ["COMMAND_ACK", "STATUSTEXT", "HEARTBEAT"])
        assert count(msgs, "COMMAND_ACK") == 0
        assert any(t.startswith("Refused replayed COMMAND_LONG") for t in g.texts(msgs)), \
            g.texts(msgs)
        assert all(m.base_mode & ARMED == 0 for _, m in msgs if m.get_type() == "HEARTBEAT")
    finally:
        err = g.stop()
    assert "unsigned: 1" in err and "replayed: 1" in err, err


def test_arm_joints_follow_mav_cmd_user_1(gw):
    gw.command(MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gw.ack(MAV_CMD_COMPONENT_ARM_DISARM).result == MAV_RESULT_ACCEPTED
    gw.command(31010, 0.3, -0.2)  # MAV_CMD_USER_1: q1_d, q2_d in rad
    assert gw.ack(31010).result == MAV_RESULT_ACCEPTED
    q = {}
    deadline = time.monotonic() + 30.0 / SPEED + 10
    while time.monotonic() < deadline:
        m = gw.m.recv_match(type="NAMED_VALUE_FLOAT", blocking=True, timeout=1)
        if m is not None:
            q[m.name] = m.value
        if "q1" in q and abs(q["q1"] - 0.3) < 0.02 and abs(q.get("q2", 9) + 0.2) < 0.02:
            break
    assert abs(q["q1"] - 0.3) < 0.02 and abs(q["q2"] + 0.2) < 0.02, q
    assert abs(q["q1_d"] - 0.3) < 1e-6 and abs(q["q2_d"] + 0.2) < 1e-6, q
    gw.command(31010, 3.0, 0.0)  # beyond +-pi/2: refused, target unchanged
    assert gw.ack(31010).result == 2  # MAV_RESULT_DENIED
