"""Bad input, everywhere: one line naming the cause, exit code 2, no traceback, said once, in
the commands and inside the processes they start; and a command line that loads nothing heavy
to answer --help."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def flightnode(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "flightnode.cli", *args], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=timeout)


def _one_line(out: subprocess.CompletedProcess, cause: str) -> None:
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and cause in lines[0], out.stderr
    assert "Traceback" not in out.stderr and "another plant running" not in out.stderr


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("args, cause", [
    (("sitl", "--airframe", "nosuch"), "unknown airframe 'nosuch' (known: quad, wing"),
    (("sitl", "--hil", "tcp:nosuchhost.invalid:4560"), "host 'nosuchhost.invalid' does not resolve"),
    (("sitl", "--gcs", "udp:nosuchhost.invalid:14550"), "host 'nosuchhost.invalid' does not resolve"),
    (("sitl", "--scenario", "sensitivity"), "scenario 'sensitivity' is not one of the wing's: level"),
    (("plant", "--scenario", "nosuch"), "scenario 'nosuch' is not one of the wing's"),
    (("node", "--scenario", "nosuch"), "scenario 'nosuch' is not one of the wing's"),
    (("node", "--observer", "kalman"), "observer 'kalman': one of improved, baseline"),
    (("fly", "--scenario", "nosuch"), "scenario 'nosuch' is not one of the wing's"),
    (("fly", "--scenario", "paper", "--observer", "x"), "observer 'x': one of improved, baseline"),
    (("fly", "--scenario", "paper", "--sed", "1"), "unrecognized arguments: --sed 1"),
    (("design", "--design", "pid"), "design method 'pid': poles or lqr"),
    (("bench", "--repeat", "0"), "must be at least 1"),
])
def test_bad_input_is_one_line_and_exit_2(args, cause):
    _one_line(flightnode(*args), cause)


def test_an_error_inside_the_plant_process_is_said_once():
    """An airspeed the wing cannot trim at: the plant binds, then fails building its world."""
    out = flightnode("plant", "--airspeed", "7", "--hil", "tcp:127.0.0.1:0")
    _one_line(out, "7.0 m/s is below the stall speed")


def test_a_plant_that_cannot_listen_says_why_and_hints_only_when_the_port_is_taken():
    out = flightnode("plant", "--hil", "tcp:nosuchhost.invalid:0")
    _one_line(out, "cannot listen on tcp:nosuchhost.invalid:0")
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        for command in ("plant", "sitl"):
            out = flightnode(command, "--hil", f"tcp:127.0.0.1:{port}")
            assert out.returncode == 2 and "Traceback" not in out.stderr
            lines = out.stderr.strip().splitlines()
            assert len(lines) == 1 and "(another plant running?" in lines[0], out.stderr


def test_an_infeasible_session_fails_once_with_exit_2():
    """The plant refuses the airspeed (one line); the session stops the node before it says the
    same, and ends with the plant's exit code."""
    out = flightnode("sitl", "--airspeed", "7", "--hil", f"tcp:127.0.0.1:{_free_port()}",
                     "--gcs", "udp:127.0.0.1:9")
    assert out.returncode == 2, out.stdout + out.stderr
    assert out.stderr.count("below the stall speed") == 1, out.stderr
    assert "ended with a fault (exit 2)" in out.stdout


def test_a_node_whose_design_cannot_be_computed_says_why_once():
    out = flightnode("node", "--airspeed", "7", "--hil", "tcp:127.0.0.1:1")
    _one_line(out, "the design could not be computed: 7.0 m/s is below the stall speed")


def test_help_and_a_usage_error_load_nothing_heavy():
    """What --help and a mistyped option import: the command line alone, no numpy, no MAVLink
    dialect, no simulator (their speed is flightnode bench's, not a test's)."""
    probe = ("import json, sys\nfrom flightnode.cli import main\n"
             "codes = [main(['--help']), main(['fly', '--senario', 'x'])]\n"
             "heavy = ('numpy', 'scipy', 'control', 'jsbsim', 'matplotlib', 'pymavlink')\n"
             "print(json.dumps([codes, sorted(m for m in sys.modules if m.split('.')[0] in heavy)]))\n")
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, env=ENV, capture_output=True,
                         text=True, timeout=60)
    codes, heavy = json.loads(out.stdout.strip().splitlines()[-1])
    assert codes == [0, 2] and heavy == []
