"""SITL over MAVLink: real plant and node processes over TCP loopback.

Each test starts real processes (``python -m flightnode.cli``), so the whole file takes about a
minute on two cores.  The plant listens on a free port (``--hil tcp:127.0.0.1:0``) and prints it;
the node (or a fake node written here) connects to it.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import statistics
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20.common import x25crc

from link.hil import pack_heartbeat
from link.mav import FrameParser, new_mavlink, pack_message
from common.record import read_record

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "flightnode.cli"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
LISTEN_RE = re.compile(r"listening on tcp:([\d.]+):(\d+)")


def start_plant(*args: str) -> tuple[subprocess.Popen, int]:
    p = subprocess.Popen(CLI + ["plant", "--hil", "tcp:127.0.0.1:0", *args], cwd=ROOT, env=ENV,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline()  # the plant prints where it listens before anything else
    m = LISTEN_RE.search(line)
    if not m:
        p.kill()
        raise AssertionError(f"plant did not report its port: {line!r} {p.stderr.read()}")
    return p, int(m.group(2))


def start_node(port: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen(CLI + ["node", "--hil", f"tcp:127.0.0.1:{port}", "--gcs", "none", *args],
                            cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(p: subprocess.Popen, timeout_s: float = 60.0) -> tuple[int, str, str]:
    try:
        out, err = p.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        raise AssertionError(f"process did not end: {out} {err}")
    return p.returncode, out, err


# ------------------------------------------------------------------------- (a) a real flight


def test_level_flight_over_mavlink_holds_trim(tmp_path: Path):
    record = tmp_path / "truth.npz"
    tlog = tmp_path / "node.tlog"
    plant, port = start_plant("--duration", "10", "--record", str(record), "--seed", "3")
    node = start_node(port, "--scenario", "level", "--log", str(tlog))
    node_rc, node_out, node_err = finish(node)
    plant_rc, plant_out, plant_err = finish(plant)
    assert plant_rc == 0, plant_err
    assert node_rc == 0, node_err
    assert "the plant ended the run" in node_out
    cols, meta = read_record(str(record))
    assert len(cols["time_s"]) == 2500
    assert cols["time_s"][-1] == pytest.approx(10.0 - 0.004, abs=1e-6)
    assert meta["stats"]["rejected_commands"] == 0 and meta["stats"]["bad_data"] == 0
    assert cols["cmd_ok"].all(), "every tick flew a command from the node"
    trim_airspeed = cols["airspeed_mps"][0]
    assert trim_airspeed == pytest.approx(15.0, abs=1e-6)
    assert abs(cols["airspeed_mps"] - trim_airspeed).max() < 1.0
    assert abs(cols["altitude_m"] - cols["altitude_m"][0]).max() < 5.0

    # (d) the node's tlog holds both directions and pymavlink reads it back
    log = mavutil.mavlink_connection(str(tlog))
    counts: dict[str, int] = {}
    while (msg := log.recv_match()) is not None:
        counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
    assert counts["HIL_SENSOR"] == 2500
    assert counts["HIL_ACTUATOR_CONTROLS"] == 2500
    assert counts["HEARTBEAT"] >= 2  # ours to the plant, the plant's goodbye
    assert counts.get("HIL_GPS", 0) == 100
    assert "BAD_DATA" not in counts


# ---------------------------------------------------------------------------- (b) deaths


def test_plant_failsafe_when_node_is_killed(tmp_path: Path):
    record = tmp_path / "truth.npz"
    plant, port = start_plant("--record", str(record), "--timeout", "1")
    node = start_node(port, "--status", "0.2")
    # wait until the node is flying, then kill it hard
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        line = node.stdout.readline()
        if line.startswith("STATUS") and '"t_s": 0.0' not in line:
            break
    else:
        raise AssertionError("node never flew")
    killed_at = time.monotonic()
    node.kill()
    node.communicate()
    rc, out, err = finish(plant, 10)
    assert time.monotonic() - killed_at < 1.0 + 3.0
    assert rc == 3
    assert "FAILSAFE" in err and "applied the failsafe (left_rad 0, right_rad 0, voltage_v 0)" in err
    cols, meta = read_record(str(record))
    assert meta["failsafe"] is True
    assert cols["cmd_voltage_v"][-1] == 0.0 and cols["cmd_left_rad"][-1] == 0.0
    assert cols["cmd_right_rad"][-1] == 0.0
    assert cols["cmd_voltage_v"][:-1].min() > 0.0  # before: the node's commands


def test_node_exits_when_plant_is_killed():
    plant, port = start_plant()
    node = start_node(port, "--status", "0.2")
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if node.stdout.readline().startswith("STATUS"):
            break
    plant.kill()
    plant.communicate()
    rc, out, err = finish(node, 10)
    assert rc == 3
    assert "plant died" in err or "plant went silent" in err


def test_plant_times_out_when_no_node_says_heartbeat():
    plant, port = start_plant("--connect-timeout", "1")
    s = socket.create_connection(("127.0.0.1", port))  # connects but never speaks
    rc, out, err = finish(plant, 10)
    s.close()
    assert rc == 3
    assert "HEARTBEAT from the flight node" in err


# ------------------------------------------------------------------- (c) a hostile HIL link


def craft_v2_frame(msg_id: int, payload: bytes, crc_extra: int, sysid: int = 1) -> bytes:
    """A well-formed MAVLink 2 frame of any id (pymavlink cannot pack unknown ids)."""
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, sysid, 1, msg_id & 0xFFFF, msg_id >> 16)
    crc = x25crc(header[1:] + payload + bytes([crc_extra])).crc
    return header + payload + struct.pack("<H", crc)


class FakeNode:
    """Speaks raw bytes to the plant; reads its HIL_SENSOR frames."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=10)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.mav = new_mavlink(1, 1)
        self.parser = FrameParser(1)

    def send(self, data: bytes) -> None:
        self.sock.sendall(data)

    def sensor(self):
        while True:
            for m in self.parser.feed(self.sock.recv(65536)):
                if m.get_msgId() == 107:
                    return m

    def command(self, t_usec: int, controls, mode: int = 128 | 32, mav=None) -> bytes:
        mav = mav or self.mav
        c = list(controls) + [0.0] * (16 - len(controls))
        return pack_message(mav, mav.hil_actuator_controls_encode(t_usec, c, mode, 1))


def test_hostile_link_is_counted_never_applied(tmp_path: Path):
    record = tmp_path / "truth.npz"
    plant, port = start_plant("--duration", "5", "--record", str(record), "--timeout", "2")
    fake = FakeNode(port)
    fake.send(pack_heartbeat(fake.mav, 1, 0, 128, 0, 4))
    good = [0.1, -0.1, 0.5]
    rnd = __import__("random").Random(1)
    nan, inf = math.nan, math.inf
    intruder = new_mavlink(42, 1)
    hostile = 0
    for k in range(50):
        m = fake.sensor()
        t = m.time_usec
        if k == 0:
            fake.send(fake.command(t, good))
            continue
        frame = fake.command(t, good)
        bad_crc = bytearray(frame)
        bad_crc[-1] ^= 0xFF
        attacks = [
            bytes(rnd.randrange(256) for _ in range(300)),           # random bytes
            frame[:20],                                               # truncated frame...
            bytes(bad_crc),                                           # ...then a bad CRC
            craft_v2_frame(0xFFFF, b"\x01\x02\x03\x04", crc_extra=77),  # unknown message id
            fake.command(t, [0.9, 0.9, 0.9], mav=intruder),           # wrong system id
        ]
        fake.send(b"".join(attacks))
        # then this tick's answer is a bad command, one kind per tick
        bad = [[nan, 0, 0.5], [0, inf, 0.5], [0, 0, -inf], [1.5, 0, 0.5], [0, 0, 1.2]][k % 5]
        fake.send(fake.command(t, bad))
        hostile += 1
    fake.sock.close()
    rc, out, err = finish(plant, 20)
    assert rc == 3  # the fake node left without the plant ending the run: link failure
    assert "Traceback" not in err
    cols, meta = read_record(str(record))
    stats = meta["stats"]
    assert stats["rejected_commands"] >= hostile
    assert stats["wrong_sysid"] >= hostile
    assert stats["bad_crc"] >= 1 and stats["bad_data"] >= 1 and stats["unknown_msgid"] >= 1
    assert "HIL link: good" in out
    # only the one good command was ever applied, until the failsafe of the last row
    left, right, volts = cols["cmd_left_rad"][:-1], cols["cmd_right_rad"][:-1], cols["cmd_voltage_v"][:-1]
    assert len(left) >= 50
    assert left[0] > 0.0 and (left == left[0]).all() and (right == -left[0]).all()
    assert volts[0] > 0.0 and (volts == volts[0]).all(), "a bad command reached the plant"
    assert meta["failsafe"] is True and cols["cmd_voltage_v"][-1] == 0.0


# ---------------------------------------------------------------------------------- session


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _processes_mentioning(text: str) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if text in (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"):
                    pids.append(int(d.name))
            except OSError:
                pass
    return pids


def _start_session(port: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen(CLI + ["sitl", "--hil", f"tcp:127.0.0.1:{port}", "--gcs", "udp:127.0.0.1:1",
                                   *args], cwd=ROOT, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_flying(session: subprocess.Popen) -> None:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        line = session.stdout.readline()
        if "true airspeed 1" in line:
            return
    raise AssertionError("session never showed a flying status line")


def test_session_ctrl_c_stops_both_children_cleanly():
    port = _free_port()
    session = _start_session(port, "--speed", "2")
    _wait_flying(session)
    assert len(_processes_mentioning(f"127.0.0.1:{port}")) >= 3  # session, plant, node
    session.send_signal(signal.SIGINT)
    rc, out, err = finish(session, 20)
    assert rc == 0, out + err
    assert _processes_mentioning(f"127.0.0.1:{port}") == []
    with socket.socket() as s:  # nothing listens on the HIL port (a new plant can bind it)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))
        s.listen(1)


def test_session_child_death_stops_the_other_and_fails():
    port = _free_port()
    session = _start_session(port, "--speed", "2")
    _wait_flying(session)
    children = [p for p in _processes_mentioning(f"127.0.0.1:{port}") if p != session.pid]
    node = [p for p in children if b" node " in Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ")]
    assert len(node) == 1
    os.kill(node[0], signal.SIGKILL)
    rc, out, err = finish(session, 20)
    assert rc != 0
    assert "FAILSAFE" in out + err
    assert _processes_mentioning(f"127.0.0.1:{port}") == []


def test_plant_frames_follow_the_contract():
    """HIL_SENSOR every tick on a 4 ms time_usec grid with honest bits; GPS 10 Hz; truth 50 Hz."""
    plant, port = start_plant("--duration", "0.2")
    fake = FakeNode(port)
    fake.send(pack_heartbeat(fake.mav, 1, 0, 128, 0, 4))
    seen: list = []
    times = []
    while len(times) < 50:
        data = fake.sock.recv(65536)
        assert data, "plant closed early"
        for m in fake.parser.feed(data):
            seen.append(m)
            if m.get_msgId() == 107:
                times.append(m.time_usec)
                fake.send(fake.command(m.time_usec, [0.0, 0.0, 0.5]))
    rc, out, err = finish(plant, 10)
    assert rc == 0, err
    sensors = [m for m in seen if m.get_msgId() == 107]
    assert times == [4000 * k for k in range(50)]
    for k, m in enumerate(sensors):
        assert m.fields_updated & 0b111111 == 0b111111            # accel + gyro every tick
        assert not m.fields_updated & (1 << 10)                    # never differential pressure
        # baro and mag at 50 Hz, each on its own tick of the five
        assert bool(m.fields_updated & (1 << 9)) == (k % 5 == 0)
        assert bool(m.fields_updated & 0b111000000) == (k % 5 == 1)
    assert -10.2 < sensors[0].zacc < -9.3                      # specific force at trim, FRD
    assert sum(m.get_msgId() == 113 for m in seen) == 2           # HIL_GPS at 10 Hz
    assert sum(m.get_msgId() == 115 for m in seen) == 10          # truth at 50 Hz


def test_free_running_reports_lag_when_the_host_cannot_keep_up():
    """No host runs the physics at 500x: the plant warns while running (every 5 s of wall
    time) and sums up at the end. A fake node answers each sample at once with trim-like
    commands, so that the lag is the plant's (a real node that falls behind a free-running
    plant flies on stale commands and loses the aircraft)."""
    plant, port = start_plant("--speed", "500", "--duration", "160")
    fake = FakeNode(port)
    fake.send(pack_heartbeat(fake.mav, 1, 0, 128, 0, 4))
    while True:
        data = fake.sock.recv(65536)
        if not data:
            break
        for m in fake.parser.feed(data):
            if m.get_msgId() == 107:
                fake.send(fake.command(m.time_usec, [-0.54, -0.54, 0.57]))
    rc, out, err = finish(plant)
    assert rc == 0, err
    assert "could not keep up with 500x real time" in err
    assert "cannot keep up" in err  # the periodic warning while running


def test_session_killed_hard_leaves_no_orphans():
    port = _free_port()
    session = _start_session(port, "--speed", "2")
    _wait_flying(session)
    session.kill()
    session.communicate()
    deadline = time.monotonic() + 10
    while _processes_mentioning(f"127.0.0.1:{port}") and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_mentioning(f"127.0.0.1:{port}") == []


# ------------------------------------------------------------- flightnode fly over MAVLink


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rpartition(")")[2].split()[1]) == pid:
                out.append(int(d.name))
    return out


def test_fly_stopped_mid_flight_leaves_no_process():
    p = subprocess.Popen(CLI + ["fly", "--airframe", "wing", "--scenario", "steps", "--json"], cwd=ROOT,
                         env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while len(children := _children(p.pid)) < 2 and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.1)
    assert len(children) == 2, "fly never started its plant and node"
    time.sleep(2.0)  # both flying (or still starting: either way they must go)
    p.send_signal(signal.SIGTERM)
    rc, out, err = finish(p, 20)
    assert rc == 3 and "stopped by SIGTERM" in err
    assert all(not Path(f"/proc/{c}").exists() for c in children)


def test_bench_reports_every_figure_as_json():
    """The benchmark's output, not its speed (speed is measured, never asserted in a test)."""
    out = subprocess.run(CLI + ["bench", "--duration", "2", "--repeat", "2", "--json"], cwd=ROOT,
                         env=ENV, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    for key in ("realtime_factor", "floor_realtime_factor", "ratio_to_floor",
                "inprocess_realtime_factor", "harness_realtime_factor"):
        assert r[key] > 0.0
    # each pair's ratio is its floor over its lockstep run; the figure is their median
    for ratio, floor, loop in zip(r["ratio_to_floor_runs"], r["floor_realtime_factor_runs"],
                                  r["realtime_factor_runs"]):
        assert ratio == pytest.approx(floor / loop)
    assert r["ratio_to_floor"] == statistics.median_high(r["ratio_to_floor_runs"])
    assert {"plant", "node", "inprocess"} <= set(r["peak_rss_mb"])
    # the start-up figures, each the median of its runs, beside the bare interpreter's
    startup = r["startup"]
    for kind in ("none", "clients", "flood"):   # the lockstep loop with ground stations
        assert r["gcs"][f"{kind}_realtime_factor"] > 0.0 and len(r["gcs"]["runs"][kind]) == 2
    for name in ("python_floor", "help", "usage_error", "node_ready", "sitl_first_tick"):
        assert len(startup["runs_s"][name]) == 2 and all(s > 0.0 for s in startup["runs_s"][name])
        assert startup[f"{name}_s"] == pytest.approx(statistics.median(startup["runs_s"][name]))
