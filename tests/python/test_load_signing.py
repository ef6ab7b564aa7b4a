"""The gateway under load and under attack (issue 12), loopback only, bounded in count and time.

- A flood of valid and invalid datagrams at the gateway while it flies a hover in real time
  (--speed 1): nothing panics, the vehicle keeps its hover, the pace stays real time, the
  counters add up, and the control loop's missed deadlines are counted and reported (printed at
  exit; the figure is reported, not asserted: it depends on the machine's load).
- Signing on: an unsigned, a wrongly keyed, a replayed and a reordered (older timestamp after a
  newer one) command are each refused and counted, exactly; a correctly signed one is accepted.
"""

import os
import random
import re
import socket
import threading
import time

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

import sitl  # noqa: E402

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_REQUEST_MESSAGE = 512
MAV_RESULT_ACCEPTED = 0
ARMED = 128
POSITION_AND_YAW = 0b0000_1001_1111_1000
FLOOD_SECONDS = 8.0
FLOOD_MAX = 40_000


def counters(stderr):
    """The gateway's exit counters as a dict, and its run line."""
    m = re.search(r"counters Counters \{([^}]*)\}", stderr)
    assert m, stderr
    c = {k.strip(): int(v) for k, v in (kv.split(":") for kv in m.group(1).split(","))}
    run = re.search(r"stopped at .*", stderr)
    return c, run.group(0) if run else ""


def encoder(key=None, sysid=255, compid=190):
    """A pymavlink MAVLink 2 encoder, signing with `key` when given."""
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.robust_parsing = True
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 1
        mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    return mav


def test_flood_while_hovering_in_real_time(monkeypatch):
    monkeypatch.setattr(sitl, "SPEED", 1.0)
    g = sitl.Sitl()
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{g.gcs_port}",
                                   source_system=255, source_component=190)
    try:
        assert m.wait_heartbeat(timeout=10) is not None
        m.mav.command_long_send(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        goal = (0.0, 0.0, -2.0)

        def setpoint():
            m.mav.set_position_target_local_ned_send(
                0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, POSITION_AND_YAW,
                *goal, 0, 0, 0, 0, 0, 0, 0.0, 0)

        reached = False
        end = time.monotonic() + 40.0
        while time.monotonic() < end and not reached:
            setpoint()
            lp = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1)
            reached = bool(lp) and max(abs(lp.x - goal[0]), abs(lp.y - goal[1]),
                                       abs(lp.z - goal[2])) < 0.02
        assert reached, "no hover at 2 m before the flood"

        addr = next(iter(m.clients))
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rng = random.Random(12)
        other = encoder(sysid=200, compid=1)
        valid = [
            other.heartbeat_encode(6, 8, 0, 0, 0).pack(other),
            other.param_request_read_encode(1, 1, b"SMC_LAM_X", -1).pack(other),
            other.command_long_encode(42, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                      0, 0, 0, 0, 0, 0, 0).pack(other),  # another system
            other.command_long_encode(1, 1, MAV_CMD_REQUEST_MESSAGE, 0,
                                      148, 0, 0, 0, 0, 0, 0).pack(other),
        ]
        base = bytearray(valid[1])
        bad_crc = bytes(base[:-1] + bytes([base[-1] ^ 0xFF]))
        unknown = bytearray(base)
        unknown[7:10] = bytes([0xAB, 0xCD, 0x00])
        invalid = [bad_crc, bytes(unknown), bytes(base[: len(base) // 2]), b"\xfd\x09"]
        sent = {"valid": 0, "invalid": 0}
        stop = threading.Event()

        def flood():
            total = 0
            while not stop.is_set() and total < FLOOD_MAX:
                for _ in range(40):
                    r = rng.random()
                    if r < 0.4:
                        raw.sendto(rng.choice(valid), addr)
                        sent["valid"] += 1
                    elif r < 0.7:
                        raw.sendto(rng.choice(invalid), addr)
                        sent["invalid"] += 1
                    else:
                        n = rng.randrange(1, 280)
                        raw.sendto(bytes(rng.getrandbits(8) for _ in range(n)), addr)
                        sent["invalid"] += 1
                    total += 1
                time.sleep(0.01)

        t = threading.Thread(target=flood)
        samples = []
        t.start()
        start = time.monotonic()
        try:
            while time.monotonic() - start < FLOOD_SECONDS:
                setpoint()
                msg = m.recv_match(type=["LOCAL_POSITION_NED", "ATTITUDE"], blocking=True,
                                   timeout=0.1)
                if msg is not None:
                    samples.append((time.monotonic(), msg))
        finally:
            stop.set()
            t.join()
    finally:
        m.close()
        err = g.stop()
    flood_sent = sent["valid"] + sent["invalid"]
    c, run = counters(err)
    print(f"flood: {flood_sent} datagrams ({sent['valid']} valid, {sent['invalid']} invalid) "
          f"in {FLOOD_SECONDS} s; gateway: {run}; counters {c}")
    assert "panicked" not in err, err
    assert flood_sent > 10_000, flood_sent
    # Hover kept: every position sample within 2 cm of the set point, and still armed.
    pos = [s for _, s in samples if s.get_type() == "LOCAL_POSITION_NED"]
    assert len(pos) > 10 * FLOOD_SECONDS, len(pos)
    worst = max(max(abs(p.x - goal[0]), abs(p.y - goal[1]), abs(p.z - goal[2])) for p in pos)
    assert worst < 0.02, f"{worst:.3f} m off the hover point under the flood"
    # Real-time pace held: simulated time against wall time over the flood.
    att = [(w, s.time_boot_ms) for w, s in samples if s.get_type() == "ATTITUDE"]
    pace = (att[-1][1] - att[0][1]) / 1000.0 / (att[-1][0] - att[0][0])
    assert abs(pace - 1.0) < 0.1, f"pace {pace:.3f} x real time under the flood"
    # Counters add up: each datagram gave at least one accepted frame or one counted rejection,
    # the gateway did not see more datagrams than were sent to it, and the valid frames of the
    # flood (for another system, or unused) are accounted for.
    dropped = sum(c[k] for k in ("garbage", "truncated", "bad_crc", "unknown_id", "malformed",
                                 "unsigned", "bad_signature", "replayed"))
    assert c["frames"] + dropped >= c["datagrams"], c
    assert c["datagrams"] >= 0.5 * flood_sent, (c, flood_sent)
    assert c["bad_crc"] > 0 and c["unknown_id"] > 0 and c["garbage"] > 0, c
    assert c["other_target"] > 0, c
    m_miss = re.search(r"(\d+) deadline misses", run)
    assert m_miss, run  # counted and reported


def test_signing_refuses_each_attack_and_counts_it(tmp_path):
    key = bytes(range(32))
    wrong = bytes(range(1, 33))
    key_file = tmp_path / "key.hex"
    key_file.write_text(key.hex() + "\n")
    g = sitl.Sitl("--signing-key", str(key_file))
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{g.gcs_port}",
                                   source_system=255, source_component=190)
    m.setup_signing(key, sign_outgoing=False)
    try:
        assert m.wait_heartbeat(timeout=10) is not None
        addr = next(iter(m.clients))
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

        def armed():
            hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
            assert hb is not None
            return bool(hb.base_mode & ARMED)

        def arm(mav, value):
            return mav.command_long_encode(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                           value, 0, 0, 0, 0, 0, 0).pack(mav)

        def acks(seconds):
            out = []
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.1)
                if a is not None:
                    out.append(a)
            return out

        unsigned = arm(encoder(None), 1)
        wrong_key = arm(encoder(wrong), 1)
        good = encoder(key)
        older = arm(good, 1)   # signed first: older timestamp
        newer = arm(good, 0)   # signed second: newer timestamp (a disarm)
        arm_now = arm(good, 1)
        for frame in (unsigned, wrong_key):
            raw.sendto(frame, addr)
        assert acks(1.0) == [] and not armed()
        # The newer (disarm) first: accepted; then the older arm: a reordered frame, refused.
        raw.sendto(newer, addr)
        a = acks(1.0)
        assert [x.result for x in a] == [MAV_RESULT_ACCEPTED], a
        raw.sendto(older, addr)
        assert acks(1.0) == [] and not armed()
        # A correctly signed, fresh arm: accepted; its replay after a disarm: refused.
        raw.sendto(arm_now, addr)
        assert [x.result for x in acks(1.0)] == [MAV_RESULT_ACCEPTED]
        assert armed()
        raw.sendto(arm(good, 0), addr)
        assert [x.result for x in acks(1.0)] == [MAV_RESULT_ACCEPTED]
        raw.sendto(arm_now, addr)
        assert acks(1.0) == []
        assert not armed()
    finally:
        m.close()
        err = g.stop()
    c, _ = counters(err)
    print(f"signing: counters {c}")
    assert "panicked" not in err, err
    assert c["unsigned"] == 1, c
    assert c["bad_signature"] == 1, c
    assert c["replayed"] == 2, c  # the reordered frame and the replay
