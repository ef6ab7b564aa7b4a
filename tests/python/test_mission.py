"""Missions against the mmuav-gateway SITL binary, from the three ground-side clients:

- pymavlink: an upload/download round trip that checks every field, the refusals (sequence gap,
  unsupported command, out-of-range coordinate, fence, an upload interrupted half way), then a
  flight with pause, resume and a refused second upload;
- MAVSDK's `mission` plugin: upload, start, progress to the end, land;
- MAVProxy: `wp load` of a QGC plain-text waypoint file, `wp list`.

The gateway runs from $MMUAV_BIN_DIR (default target/ci) at $MMUAV_GW_SPEED (default 5) times real
time on free loopback ports (tests/python/sitl.py).
"""

import math
import os
import re
import struct
import threading
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")
from pymavlink import mavutil  # noqa: E402

from sitl import SPEED, Sitl  # noqa: E402

M = mavutil.mavlink
HOME = (47.397742, 8.545594, 488.0)  # the gateway's default --home
EARTH_RADIUS = 6_371_000.0
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
NAN = float("nan")


def latlon(north, east):
    """degE7 of a point `north`, `east` m from home (the gateway's flat-earth map)."""
    lat = HOME[0] + math.degrees(north / EARTH_RADIUS)
    lon = HOME[1] + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(HOME[0]))))
    return round(lat * 1e7), round(lon * 1e7)


def sim_seconds(s):
    """Wall time for `s` s of simulation, with a margin for a loaded machine."""
    return s / SPEED * 2 + 5


class Gcs:
    def __init__(self, sitl):
        self.m = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{sitl.gcs_port}", source_system=255, source_component=190)
        assert self.m.wait_heartbeat(timeout=10) is not None

    def recv(self, types, timeout=3.0, cond=None):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self.m.recv_match(type=types, blocking=True, timeout=0.1)
            if msg is not None and (cond is None or cond(msg)):
                return msg
        return None

    def collect(self, types, seconds):
        """Every message of `types` for `seconds` of wall time (reading keeps up with them)."""
        out, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            msg = self.m.recv_match(type=types, blocking=True, timeout=0.05)
            if msg is not None:
                out.append(msg)
        return out

    def upload(self, items, mission_type=M.MAV_MISSION_TYPE_MISSION):
        """Answers every MISSION_REQUEST_INT until the MISSION_ACK; returns the ACK's type."""
        self.m.mav.mission_count_send(1, 1, len(items), mission_type)
        while True:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 5)
            assert msg is not None, "no request or ACK within 5 s"
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            self.send_item(items[msg.seq])

    def send_item(self, it):
        self.m.mav.mission_item_int_send(1, 1, *it)

    def command(self, cmd, *p):
        p = list(p) + [0.0] * (7 - len(p))
        self.m.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = self.recv("COMMAND_ACK", 3, lambda a: a.command == cmd)
        assert ack is not None, f"no COMMAND_ACK for {cmd}"
        return ack.result


def item(seq, cmd, north=0.0, east=0.0, alt=0.0, p=(0.0, 0.0, 0.0, NAN), frame=REL):
    x, y = latlon(north, east) if frame == REL else (0, 0)
    # Positional fields of mission_item_int_send after the target: seq, frame, command,
    # current, autocontinue, param1..4, x, y, z, mission_type.
    return (seq, frame, cmd, 0, 1, *p, x, y, alt, M.MAV_MISSION_TYPE_MISSION)


def plan():
    return [
        item(0, M.MAV_CMD_NAV_TAKEOFF, alt=3.0),
        item(1, M.MAV_CMD_NAV_WAYPOINT, 6.0, 0.0, 3.0, (1.0, 0.4, 0.0, 90.0)),
        item(2, M.MAV_CMD_DO_CHANGE_SPEED, p=(1.0, 1.5, -1.0, 0.0), frame=M.MAV_FRAME_MISSION),
        item(3, M.MAV_CMD_NAV_LOITER_TIME, 6.0, 4.0, 4.0, (1.0, 0.0, 0.0, NAN)),
        item(4, M.MAV_CMD_DO_JUMP, p=(3.0, 1.0, 0.0, 0.0), frame=M.MAV_FRAME_MISSION),
        item(5, M.MAV_CMD_NAV_LAND, 6.0, 4.0, 0.0),
    ]


@pytest.fixture
def gcs():
    sitl = Sitl()
    g = Gcs(sitl)
    yield g
    g.m.close()
    err = sitl.stop()
    assert "panicked" not in err, err


def download(g):
    g.m.mav.mission_request_list_send(1, 1, M.MAV_MISSION_TYPE_MISSION)
    c = g.recv("MISSION_COUNT", 3)
    assert c is not None
    got = []
    for seq in range(c.count):
        g.m.mav.mission_request_int_send(1, 1, seq, M.MAV_MISSION_TYPE_MISSION)
        it = g.recv("MISSION_ITEM_INT", 3, lambda m, s=seq: m.seq == s)
        assert it is not None, f"no MISSION_ITEM_INT {seq}"
        got.append(it)
    g.m.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_MISSION)
    return got


def f32(v):
    return struct.unpack("<f", struct.pack("<f", v))[0]


def same(a, b):
    """Equal as the f32 on the wire (NaN equal to NaN)."""
    return (math.isnan(a) and math.isnan(b)) or f32(a) == f32(b)


def test_pymavlink_round_trip_and_refusals(gcs):
    g = gcs
    items = plan()
    assert g.upload(items) == M.MAV_MISSION_ACCEPTED
    got = download(g)
    assert len(got) == len(items)
    for want, it in zip(items, got):
        seq, frame, cmd, _current, auto, p1, p2, p3, p4, x, y, z, kind = want
        assert (it.seq, it.frame, it.command, it.autocontinue, it.x, it.y, it.mission_type) == \
            (seq, frame, cmd, auto, x, y, kind), it
        assert it.current == (1 if seq == 0 else 0)
        for a, b in zip((it.param1, it.param2, it.param3, it.param4, it.z), (p1, p2, p3, p4, z)):
            assert same(a, b), (seq, a, b)
        assert (it.target_system, it.target_component) == (255, 190)

    # A gap: item 1 asked for, item 2 sent.
    g.m.mav.mission_count_send(1, 1, 3, M.MAV_MISSION_TYPE_MISSION)
    assert g.recv("MISSION_REQUEST_INT", 3).seq == 0
    g.send_item(items[0])
    assert g.recv("MISSION_REQUEST_INT", 3).seq == 1
    g.send_item(items[2])
    assert g.recv("MISSION_ACK", 3).type == M.MAV_MISSION_INVALID_SEQUENCE
    # An unsupported command and an out-of-range latitude, each named in the ACK.
    servo = item(0, M.MAV_CMD_DO_SET_SERVO, p=(1.0, 1500.0, 0.0, 0.0), frame=M.MAV_FRAME_MISSION)
    assert g.upload([servo]) == M.MAV_MISSION_UNSUPPORTED
    bad = list(item(0, M.MAV_CMD_NAV_WAYPOINT, alt=3.0))
    bad[9] = 950_000_000  # x: 95 degrees north
    assert g.upload([tuple(bad)]) == M.MAV_MISSION_INVALID_PARAM5_X
    far = item(0, M.MAV_CMD_NAV_WAYPOINT, 500.0, 0.0, 3.0)  # beyond the 100 m envelope
    assert g.upload([far]) == M.MAV_MISSION_INVALID_PARAM5_X
    # Fence and rally are not served: uploads refused, lists empty.
    assert g.upload([far], M.MAV_MISSION_TYPE_FENCE) == M.MAV_MISSION_UNSUPPORTED
    g.m.mav.mission_request_list_send(1, 1, M.MAV_MISSION_TYPE_RALLY)
    assert g.recv("MISSION_COUNT", 3).count == 0

    # Interrupted half way: the gateway asks again for item 1, then cancels.
    g.m.mav.mission_count_send(1, 1, 3, M.MAV_MISSION_TYPE_MISSION)
    assert g.recv("MISSION_REQUEST_INT", 3).seq == 0
    g.send_item(items[0])
    retries = 0
    while True:
        msg = g.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 5)
        assert msg is not None, "neither a retry nor the cancellation within 5 s"
        if msg.get_type() == "MISSION_ACK":
            assert msg.type == M.MAV_MISSION_OPERATION_CANCELLED
            break
        assert msg.seq == 1
        retries += 1
    assert retries == 1 + 5  # the first request and five retries

    # After all that, the stored mission is the first one, untouched.
    again = download(g)
    assert [(i.seq, i.command, i.x, i.y) for i in again] == \
        [(i.seq, i.command, i.x, i.y) for i in got]


def test_pymavlink_flies_pauses_resumes_and_refuses_a_second_upload(gcs):
    g = gcs
    items = [
        item(0, M.MAV_CMD_NAV_TAKEOFF, alt=3.0),
        item(1, M.MAV_CMD_NAV_WAYPOINT, 8.0, 0.0, 3.0),
        item(2, M.MAV_CMD_NAV_LAND, 8.0, 0.0, 0.0),
    ]
    assert g.upload(items) == M.MAV_MISSION_ACCEPTED
    assert g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert g.command(M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    assert g.recv("MISSION_ITEM_REACHED", sim_seconds(15)).seq == 0
    # On the way to item 1: a second upload is refused, the mission flies on.
    assert g.upload(plan()) == M.MAV_MISSION_DENIED
    # Half way to item 1, pause (AUTO.LOITER): the vehicle stops and stays.
    assert g.recv("LOCAL_POSITION_NED", sim_seconds(10), lambda p: p.x > 3.0) is not None
    assert g.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 3) == M.MAV_RESULT_ACCEPTED
    g.collect("LOCAL_POSITION_NED", 6 / SPEED)  # braking takes 2 s, then the filter settles
    held = g.collect("LOCAL_POSITION_NED", 5 / SPEED)
    xs = [p.x for p in held]
    assert max(xs) - min(xs) < 0.1, (min(xs), max(xs))
    assert 3.0 < xs[-1] < 7.5, xs[-1]  # stopped before item 1, at 8 m
    mc = g.recv("MISSION_CURRENT", 3)
    assert (mc.seq, mc.total, mc.mission_state) == (1, 3, M.MISSION_STATE_PAUSED)
    # Resume (AUTO.MISSION): item 1, then the landing, then disarmed.
    assert g.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 4) == M.MAV_RESULT_ACCEPTED
    assert g.recv("MISSION_ITEM_REACHED", sim_seconds(20)).seq == 1
    assert g.recv("MISSION_ITEM_REACHED", sim_seconds(20)).seq == 2
    hb = g.recv("HEARTBEAT", 5, lambda h: not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None, "not disarmed after the landing"
    pos = g.recv("LOCAL_POSITION_NED", 2)
    assert abs(pos.x - 8.0) < 0.5 and abs(pos.y) < 0.5 and abs(pos.z) < 0.1, pos


def test_mavsdk_mission_plugin_uploads_starts_and_lands():
    from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
    from mavsdk.plugins.telemetry import Telemetry

    sitl = Sitl()
    try:
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        with Mavsdk(cfg) as mavsdk:
            assert mavsdk.add_any_connection(f"udpin://127.0.0.1:{sitl.offboard_port}") == \
                ConnectionResult.SUCCESS
            system = mavsdk.first_autopilot(10.0)
            assert system is not None
            mission, action, telemetry = Mission(system), Action(system), Telemetry(system)
            (la, lo), (lb, lb_lon) = latlon(5.0, 0.0), latlon(5.0, 5.0)
            plan_items = [
                MissionItem(latitude_deg=la / 1e7, longitude_deg=lo / 1e7,
                            relative_altitude_m=3.0,
                            vehicle_action=MissionItem.VehicleAction.TAKEOFF),
                MissionItem(latitude_deg=la / 1e7, longitude_deg=lo / 1e7,
                            relative_altitude_m=3.0),
                MissionItem(latitude_deg=lb / 1e7, longitude_deg=lb_lon / 1e7,
                            relative_altitude_m=3.0),
                MissionItem(latitude_deg=lb / 1e7, longitude_deg=lb_lon / 1e7,
                            relative_altitude_m=0.0,
                            vehicle_action=MissionItem.VehicleAction.LAND),
            ]
            mission.upload_mission(MissionPlan(plan_items))
            down = mission.download_mission()
            assert len(down.mission_items) == len(plan_items)
            for a, b in zip(plan_items, down.mission_items):
                assert abs(a.latitude_deg - b.latitude_deg) < 1e-7
                assert abs(a.longitude_deg - b.longitude_deg) < 1e-7

            lock = threading.Lock()
            progress = []

            def on_progress(p, _):
                with lock:
                    progress.append((p.current, p.total))

            mission.subscribe_mission_progress(on_progress)
            action.arm()
            mission.start_mission()
            end = time.monotonic() + sim_seconds(60)
            while not mission.is_mission_finished():
                assert time.monotonic() < end, f"not finished; progress {progress[-5:]}"
                time.sleep(0.1)
            end = time.monotonic() + sim_seconds(10)
            while telemetry.armed():
                assert time.monotonic() < end, "still armed after the landing"
                time.sleep(0.1)
            with lock:
                seen = [c for c, _ in progress]
                totals = {t for _, t in progress}
            assert totals == {len(plan_items)}, progress
            assert seen == sorted(seen), progress
            assert seen[-1] in (len(plan_items) - 1, len(plan_items)), progress
            # The SITL streams the estimate, and the touchdown disturbs it for about 1.5 s: the
            # plant's ground clamp stops the vehicle with no force the accelerometer feels
            # (docs/mavlink.md, "The real vehicle"). Read off right at disarm it was up to 0.53 m
            # off the landed vehicle (1 run in 3); 2 s later within 0.17 m (5 of 5). So the
            # landing point is read once the estimate has recovered; the bound is unchanged.
            time.sleep(sim_seconds(2.0))
            pos = telemetry.position_velocity_ned().position
            assert abs(pos.north_m - 5.0) < 0.5 and abs(pos.east_m - 5.0) < 0.5, pos
    finally:
        err = sitl.stop()
        assert "panicked" not in err, err


QGC_WPL = """QGC WPL 110
0\t1\t3\t22\t0\t0\t0\t0\t{lat0}\t{lon0}\t3.000000\t1
1\t0\t3\t16\t0\t0.5\t0\t0\t{lat1}\t{lon1}\t3.000000\t1
2\t0\t3\t16\t2\t0.5\t0\t0\t{lat2}\t{lon2}\t4.000000\t1
3\t0\t3\t21\t0\t0\t0\t0\t{lat2}\t{lon2}\t0.000000\t1
"""


def test_mavproxy_wp_load_and_list(tmp_path):
    from test_mavproxy import Console

    pts = [latlon(0.0, 0.0), latlon(4.0, 0.0), latlon(4.0, -3.0)]
    text = QGC_WPL.format(**{f"{k}{i}": f"{v / 1e7:.7f}" for i, (a, b) in enumerate(pts)
                             for k, v in (("lat", a), ("lon", b))})
    (tmp_path / "plan.txt").write_text(text)
    sitl = Sitl()
    c = Console(sitl.gcs_port, tmp_path)
    try:
        c.expect(r"Detected vehicle 1:1", 20)
        c.send("wp load plan.txt")
        c.expect(r"Loaded 4 waypoints from plan.txt", 10)
        c.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 15)
        c.expect(r"Mission: 4 items accepted", 10)
        c.send("wp list")
        c.expect(r"Saved 4 waypoints to way.txt", 15)
        rx = re.compile(r"^(\d+) (\d+) (-?[\d.]+) (-?[\d.]+) (-?[\d.]+) p1=(\S+) p2=(\S+)")
        listed = [m.groups() for m in map(rx.match, c.seen[c.mark:]) if m]
    finally:
        out = c.close()
        err = sitl.stop()
        assert "panicked" not in err, err
    want = [line.split("\t") for line in text.splitlines()[1:]]
    assert len(listed) == len(want), out
    for got, w in zip(listed, want):
        cmd, frame, lat, lon, alt, p1, p2 = got
        assert (int(cmd), int(frame)) == (int(w[3]), int(w[2])), (got, w)
        assert abs(float(lat) - float(w[8])) < 2e-7 and abs(float(lon) - float(w[9])) < 2e-7
        assert (float(alt), float(p1), float(p2)) == (float(w[10]), float(w[4]), float(w[5]))
    # MAVProxy saved the downloaded mission next to the plan: the same items again.
    saved = (tmp_path / "way.txt").read_text().splitlines()
    assert saved[0].startswith("QGC WPL 110") and len(saved) == 5, saved
    assert "timed out" not in out, out
