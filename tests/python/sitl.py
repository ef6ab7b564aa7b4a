"""The mmuav-gateway SITL binary as the client tests run it: from $MMUAV_BIN_DIR (default
target/ci), on free loopback ports, at $MMUAV_GW_SPEED (default 5) times real time, stopped with
SIGTERM (the gateway then prints its counters on stderr).

For reproducing a run: $MMUAV_GW_ARGS (split as a shell would) is appended to the gateway's
arguments (e.g. `--scenario FILE`), and with $MMUAV_GW_STDERR the gateway's stderr is appended
to that file instead of a pipe (with `RUST_LOG=mmuav_gateway=debug` it logs every command with
the simulation time it was handled at, which the Rust tests can replay step by step)."""

import os
import shlex
import socket
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("MMUAV_BIN_DIR", ROOT / "target" / "ci")) / "mmuav-gateway"
SPEED = float(os.environ.get("MMUAV_GW_SPEED", "5"))


def free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Sitl:
    """A running `mmuav-gateway sitl`: `gcs_port` and `offboard_port` are where it sends."""

    def __init__(self, *extra):
        assert BIN.exists(), f"{BIN} missing: cargo build -p mmuav-gateway --profile ci"
        self.gcs_port = free_port()
        self.offboard_port = free_port()
        self.log = os.environ.get("MMUAV_GW_STDERR")
        self.log_start = 0
        err = subprocess.PIPE
        if self.log:
            err = open(self.log, "a")
            self.log_start = err.tell()
        self.proc = subprocess.Popen(
            [str(BIN), "sitl", "--speed", str(SPEED),
             "--gcs", f"udpout:127.0.0.1:{self.gcs_port}",
             "--offboard", f"udpout:127.0.0.1:{self.offboard_port}", *extra,
             *shlex.split(os.environ.get("MMUAV_GW_ARGS", ""))],
            stdout=subprocess.DEVNULL, stderr=err, text=True)
        if self.log:
            err.close()

    def stop(self):
        """Stops it (SIGTERM, then SIGKILL after 5 s) and returns its stderr."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        if self.log:
            with open(self.log) as f:
                f.seek(self.log_start)
                return f.read()
        return self.proc.stderr.read()
