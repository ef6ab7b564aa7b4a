"""MAVProxy (PyPI `MAVProxy`, console mode) against the mmuav-gateway SITL binary, driven the way
a person types into its console: the commands of README.md and docs/mavlink.md go to MAVProxy's
stdin and its console output is read back.

The gateway runs from $MMUAV_BIN_DIR (default target/ci) on free loopback ports at
$MMUAV_GW_SPEED (default 5) times real time; MAVProxy runs from the same venv as pytest, in a
temporary directory (it writes mav.tlog and mav.parm there).
"""

import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sitl import Sitl

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"


class Console:
    """A MAVProxy process: `send` types a line, `expect` waits for a console line matching a
    regex, among the lines printed since the last `send` (or since the start, `anywhere`)."""

    def __init__(self, port, cwd):
        assert MAVPROXY.exists(), f"{MAVPROXY} missing: pip install MAVProxy"
        self.proc = subprocess.Popen(
            [sys.executable, str(MAVPROXY), f"--master=udpin:127.0.0.1:{port}", "--nowait"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, bufsize=1, cwd=cwd)
        self.lines = queue.Queue()
        self.seen = []
        self.mark = 0  # index in `seen` of the first line after the last `send`
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def _drain(self, timeout):
        try:
            self.seen.append(self.lines.get(timeout=timeout))
        except queue.Empty:
            return
        while not self.lines.empty():
            self.seen.append(self.lines.get())

    def send(self, line):
        self._drain(0)
        self.mark = len(self.seen)
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern, timeout, anywhere=False):
        """The first match of `pattern`, within `timeout` s of wall time."""
        rx = re.compile(pattern)
        start = 0 if anywhere else self.mark
        end = time.monotonic() + timeout
        while True:
            for line in self.seen[start:]:
                m = rx.search(line)
                if m:
                    return m
            start = len(self.seen)
            left = end - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no line matching {pattern!r} within {timeout} s; "
                                     f"console so far:\n" + "\n".join(self.seen[-60:]))
            self._drain(min(left, 0.2))

    def close(self):
        if self.proc.poll() is None:
            try:
                self.send("exit")
                self.proc.wait(timeout=5)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(timeout=5)
        self._drain(0)
        return "\n".join(self.seen)


def param(c, name, until=None, timeout=10):
    """`param show NAME` until it shows `until` (or once, when None); the value shown last."""
    end = time.monotonic() + timeout
    while True:
        c.send(f"param show {name}")
        v = float(c.expect(rf"(^|> ){name}\s+(\S+)$", 5).group(2))
        if until is None or v == until or time.monotonic() > end:
            return v
        time.sleep(0.2)


@pytest.fixture
def console(tmp_path):
    sitl = Sitl()
    c = Console(sitl.gcs_port, tmp_path)
    yield c
    out = c.close()
    err = sitl.stop()
    assert "panicked" not in err, err
    # Nothing in the session read as an alarm: no fence breach from SYS_STATUS health bits,
    # no FTP time-out.
    assert "fence breach" not in out, out
    assert "timed out" not in out, out


def test_mavproxy_connects_arms_takes_off_tunes_and_injects_a_fault(console):
    c = console
    c.expect(r"Detected vehicle 1:1", 20)
    c.expect(r"Mode LOITER", 10)  # hold is PX4's AUTO.LOITER, as MAVProxy names it

    c.send("arm throttle")
    c.expect(r"COMPONENT_ARM_DISARM: ACCEPTED", 10)
    c.expect(r"(^|> )ARMED$", 10)

    # MAVProxy's `takeoff 2` puts 2 in p7, which PX4 (and the gateway) read as AMSL: far below
    # home, so raised to the minimum clearance (2.5 m) with a warning, as PX4 does.
    c.send("takeoff 2")
    c.expect(r"Using minimum takeoff altitude: 2.50 m", 10)
    c.expect(r"NAV_TAKEOFF: ACCEPTED", 10)
    c.expect(r"Takeoff complete", 30)

    # The parameter list arrives over the PARAM protocol, soon after connecting: MAVProxy tries
    # MAVLink FTP first and the gateway's NAK sends it there at once (no FTP time-out).
    n = int(c.expect(r"Received (\d+) parameters", 15, anywhere=True).group(1))
    assert n >= 81, n  # every tunable of mmuav-core's params::PARAMS is listed
    assert param(c, "SMC_K_PHI") == 1.0
    c.send("param set SMC_K_PHI 2.5")
    assert param(c, "SMC_K_PHI", until=2.5) == 2.5

    # README's fault injection: rotor 1 at 50 % effectiveness, reported and survived.
    c.send("long MAV_CMD_INJECT_FAILURE 101 4 1")
    c.expect(r"INJECT_FAILURE: ACCEPTED", 10)
    c.expect(r"Failure: motor 1", 10)
    c.send("status GLOBAL_POSITION_INT")
    rel = int(c.expect(r"GLOBAL_POSITION_INT \{.*relative_alt : (-?\d+)", 10).group(1))
    assert 2000 <= rel <= 3000, rel  # mm above home: still at the take-off altitude
