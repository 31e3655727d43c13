"""A real third-party ground station, MAVProxy (installed without its GUI extras by the README's
test set-up: ``pip install --no-deps mavproxy``), against a running ``flightnode sitl``.

The session sends to MAVProxy as PX4 SITL sends to QGroundControl (``--gcs udp:127.0.0.1:P``,
MAVProxy listening there with ``--master=udp:127.0.0.1:P``). MAVProxy runs in its normal
console mode, its commands written to its standard input one at a time, each followed by a
wait for what MAVProxy prints (its ``--daemon`` and ``--non-interactive`` modes read no
input); every assertion is on what it printed. ``mode STABILIZED`` does not work for a PX4
vehicle in MAVProxy 1.8.75 (its mode module passes pymavlink's px4_map tuple on), so modes go
by ``long DO_SET_MODE 1 MAIN SUB``.
"""

from __future__ import annotations

import os
import queue
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from controller.gcs.commander import vehicle_parameters
from controller.quad.gcs import PROFILE as QUAD_PROFILE
from gcs_client import ENV, ROOT, Session

MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which("mavproxy.py")
MAVPROXY_MISSING = ("MAVProxy is not installed: the README's test command installs it "
                    "(pip install --no-deps mavproxy==1.8.75)")


class Console:
    """MAVProxy's console: lines it printed, read by a thread; ``run`` types a command and
    waits for a line that matches."""

    def __init__(self, argv: list[str]) -> None:
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=ENV,
                                     start_new_session=True)
        self.lines: list[str] = []
        self._queue: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self._queue.put(line.rstrip("\n"))

    def expect(self, pattern: str, timeout_s: float = 20.0) -> re.Match:
        """The first line from now on (or already seen since the last expect) that matches."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        while True:
            remaining = end - time.monotonic()
            if remaining <= 0:
                tail = "\n".join(self.lines[-40:])
                raise AssertionError(f"MAVProxy printed nothing matching {pattern!r} within "
                                     f"{timeout_s:g} s; its last lines:\n{tail}")
            try:
                line = self._queue.get(timeout=min(remaining, 0.5))
            except queue.Empty:
                continue
            self.lines.append(line)
            m = rx.search(line)
            if m:
                return m

    def run(self, command: str, pattern: str, timeout_s: float = 20.0) -> re.Match:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return self.expect(pattern, timeout_s)

    def close(self) -> str:
        try:
            self.proc.stdin.close()   # EOF: MAVProxy unloads its modules and exits
            self.proc.wait(timeout=15)
        except (subprocess.TimeoutExpired, BrokenPipeError):
            os.killpg(self.proc.pid, 9)
            self.proc.wait(timeout=5)
        while not self._queue.empty():
            self.lines.append(self._queue.get())
        return "\n".join(self.lines)


def test_mavproxy_flies_the_vehicle(tmp_path: Path):
    assert MAVPROXY is not None, MAVPROXY_MISSING
    session = Session("--scenario", "steps", "--speed", "1", state=tmp_path / "state", send_to=True)
    port = session.port
    mission = tmp_path / "mission.txt"
    mission.write_text("QGC WPL 110\n" + "".join(
        f"{i}\t0\t3\t16\t0\t0\t0\t0\t{43.446 + 0.001 * i:.6f}\t1.268000\t120.0\t1\n" for i in range(3)))
    console = Console([sys.executable, "-u", MAVPROXY, f"--master=udp:127.0.0.1:{port}", "--no-state",
                       "--cmd=set param_ftp 0"])
    try:
        console.expect(r"Detected vehicle 1:1", 60)
        console.expect(r"online system 1")
        console.run("mode", r"Available modes:.*STABILIZED")
        n = int(console.run("param fetch", r"Received (\d+) parameters", 30).group(1))
        assert n > 40
        shown = console.run("param show LQR_XMAX_U", r"LQR_XMAX_U\s+([-+\d.eE]+)")
        assert float(shown.group(1)) == 3.0
        # (a value no other test sets: its design is not in the session's cache yet)
        console.run("param set LQR_XMAX_U 2.7", r"AP: re-designing the law and the observer")
        console.expect(r"AP: design switched at t=.*actuator step", 120)
        assert float(console.run("param show LQR_XMAX_U", r"LQR_XMAX_U\s+([-+\d.eE]+)").group(1)) == pytest.approx(2.7)
        console.run("disarm", r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: TEMPORARILY_REJECTED")
        console.expect(r"AP: Disarming denied: in the air")
        # disarmed, the wing dives on its neutral elevons: armed again at once (both lines typed
        # together, so that a loaded machine's delay between them is not a fall)
        console.run("disarm force\narm throttle", r"AP: Disarmed by external command")
        console.expect(r"AP: Armed by external command")
        accepted = "Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED"
        while sum(accepted in line for line in console.lines) < 2:   # both, printed before or after
            console.expect(accepted)
        console.run("long DO_SET_MODE 1 4 4", r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED")  # the scenario's own
        console.run("long DO_SET_MODE 1 7 0", r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED")
        console.expect(r"STABILIZED")
        console.run("long DO_SET_MODE 1 4 4", r"Got COMMAND_ACK: DO_SET_MODE: DENIED")
        console.expect(r"flying a mission is the next step")
        attitude = console.run("status ATTITUDE", r"ATTITUDE \{.*roll : ([-\d.eE]+),.*pitch : ([-\d.eE]+),")
        assert abs(float(attitude.group(1))) < 0.6
        position = console.run("status GLOBAL_POSITION_INT", r"GLOBAL_POSITION_INT \{.*lat : (\d+),.*relative_alt : (-?\d+)")
        assert abs(int(position.group(1)) * 1e-7 - 43.445) < 0.05 and int(position.group(2)) > 20_000
        console.run(f"wp load {mission}", r"Sent all 3 waypoints", 30)
        console.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        console.run("wp list", r"Requesting 3 waypoints", 30)
        # (a line may follow MAVProxy's prompt, printed without a newline)
        items = [console.expect(r"(?:^|\s)16 3 ([-\d.]+) ([-\d.]+) ([-\d.]+) ", 30) for _ in range(3)]
        assert [round(float(m.group(1)), 6) for m in items] == [43.446, 43.447, 43.448]
        console.run("disarm force", r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED")
        console.expect(r"DISARMED")
    finally:
        text = console.close()
        (tmp_path / "mavproxy.txt").write_text(text)
        out = session.close(30)
    assert "the scenario steps was cut short" in out, out
    print(text)


def test_mavproxy_sees_tunes_and_lands_the_quadrotor(tmp_path: Path):
    """The quad as MAVProxy sees it: a PX4 quadrotor in Position, its parameters, a stick span
    set, its local position, Land asked for, then disarmed on the floor without the force code."""
    assert MAVPROXY is not None, MAVPROXY_MISSING
    session = Session("--airframe", "quad", "--speed", "1", "--duration", "300",
                      state=tmp_path / "state", send_to=True)
    console = Console([sys.executable, "-u", MAVPROXY, f"--master=udp:127.0.0.1:{session.port}",
                       "--no-state", "--cmd=set param_ftp 0"])
    try:
        console.expect(r"Detected vehicle 1:1", 60)
        heartbeat = console.run("status HEARTBEAT", r"HEARTBEAT \{type : (\d+), autopilot : (\d+),.*custom_mode : (\d+)")
        assert heartbeat.groups() == ("2", "12", str(3 << 16))            # a PX4 quadrotor in POSCTL
        n = int(console.run("param fetch", r"Received (\d+) parameters", 30).group(1))
        assert n == len(vehicle_parameters(QUAD_PROFILE))
        assert float(console.run("param show ATT_RP_WN", r"ATT_RP_WN\s+([-+\d.eE]+)").group(1)) == 20.0
        console.run("param set POS_STICK_XY 2.5", r"AP: POS_STICK_XY = 2.5")
        for _ in range(60):   # the take-off: 1 m above the home point (NED: z -1)
            z = float(console.run("status LOCAL_POSITION_NED", r"LOCAL_POSITION_NED \{.*z : ([-\d.eE]+),").group(1))
            if abs(z + 1.0) < 0.1:
                break
            time.sleep(0.5)
        assert abs(z + 1.0) < 0.1
        console.run("disarm", r"AP: Disarming denied: in the air")
        console.run("long DO_SET_MODE 1 4 6", r"Got COMMAND_ACK: DO_SET_MODE: ACCEPTED")
        console.expect(r"LAND")
        for _ in range(60):   # landed: EXTENDED_SYS_STATE on the ground
            state = console.run("status EXTENDED_SYS_STATE", r"EXTENDED_SYS_STATE \{.*landed_state : (\d)")
            if state.group(1) == "1":
                break
            time.sleep(0.5)
        assert state.group(1) == "1"
        console.run("disarm", r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED")
        console.expect(r"DISARMED")
    finally:
        text = console.close()
        (tmp_path / "mavproxy.txt").write_text(text)
        session.close(30)
