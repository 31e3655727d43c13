"""``flightnode sitl``: start the plant and the flight node, show a live status line, stop both.

The two children start at once (the plant binds and says where it listens before it builds its
world; the node connects with retries), unless the HIL port is 0 (any free port): then the node
waits to be told the plant's. They run ``python -m flightnode.cli plant|node`` in their own
process groups (so a terminal Ctrl-C reaches the session only, which then stops them in order:
the plant first, which tells the node the run is over).  When either child dies the other is
stopped; a child that ignores SIGTERM is killed after a grace period.  No orphan, no bound port
left.  Until the flight starts the children's own lines say what they are doing; the status line
follows once the plant flies.
"""

from __future__ import annotations

import errno
import json
import logging
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from common.errors import InputError
from link.contract import EXIT_FAILED, EXIT_USAGE
from link.transport import parse_endpoint, resolve

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[1]
LISTEN_RE = re.compile(r"listening on (tcp:\S+)")


@dataclass(frozen=True)
class SessionOptions:
    airframe: str = "wing"
    airspeed_mps: float | None = None        # None: the airframe's (the node's: its parameters)
    position: str | None = None              # the position source (None: the airframe's)
    law: str | None = None                   # the node's law (None: the scenario's, else the airframe's)
    hil: str = "tcp:127.0.0.1:4560"
    # the node's ground-station endpoints (None: PX4 SITL's for the instance; (): none)
    gcs: tuple[str, ...] | None = None
    gcs_bind: str = "127.0.0.1"
    instance: int = 0
    signing_key: str | None = None
    state_dir: str | None = None
    node_record: str | None = None           # the node's per-tick record (a scenario's claims)
    scenario: str | None = None
    duration_s: float | None = None          # simulated
    speed: float | None = 1.0                # None: lockstep as fast as possible
    wind: tuple[float, float, float] | None = None
    turbulence: str | None = None
    seed: int = 0
    tlog: str | None = None
    record: str | None = None
    timeout_s: float = 3.0
    start_timeout_s: float = 60.0
    stop_grace_s: float = 5.0
    status_interval_s: float = 0.5


def check(o: SessionOptions) -> None:
    """What can be checked before any child starts, as one InputError: the addresses resolve
    and the HIL port is free (an address in use would let the node meet another plant)."""
    hil = parse_endpoint(o.hil, any_port=True)
    resolve(hil)
    for text in o.gcs or ():
        scheme, _, rest = text.partition(":")
        resolve(parse_endpoint(f"udp:{rest}"))
    if hil.port == 0:
        return
    family, kind, _, _, address = socket.getaddrinfo(hil.host, hil.port, type=socket.SOCK_STREAM)[0]
    with socket.socket(family, kind) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as exc:
            hint = (" (another plant running? --hil tcp:127.0.0.1:0 takes a free port)"
                    if exc.errno == errno.EADDRINUSE else "")
            raise InputError(f"cannot listen on {o.hil}: {exc.strerror or exc}{hint}") from None


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM when the session dies, even by SIGKILL (Linux)."""
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: Ctrl-C and child death are still handled by the session


class Child:
    """One child process whose stdout is read by a thread (STATUS lines kept, others echoed)."""

    def __init__(self, name: str, argv: list[str], out: TextIO) -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        self.name = name
        self.status: dict = {}
        self.listening: str | None = None
        self.listening_event = threading.Event()
        self._out = out
        self.proc = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True,
                                     start_new_session=True, preexec_fn=_die_with_parent)
        self._reader = threading.Thread(target=self._read, name=f"{name}-stdout", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            if line.startswith("STATUS "):
                try:
                    self.status = json.loads(line[7:])
                except ValueError:
                    pass
                continue
            m = LISTEN_RE.search(line)
            if m:
                self.listening = m.group(1)
                self.listening_event.set()
            self._out.write(f"\r\x1b[K{line}" if self._out.isatty() else line)
            self._out.flush()
        self.listening_event.set()  # the child ended: nobody waits forever

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, grace_s: float) -> int:
        """SIGTERM, then SIGKILL after ``grace_s``, to the child's process group (itself and
        what it started: the node's design computation); the exit code."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop within %.1f s: killing it", self.name, grace_s)
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=grace_s)
            except ProcessLookupError:
                pass
        self._reader.join(timeout=grace_s)
        return self.proc.returncode


def _plant_argv(o: SessionOptions) -> list[str]:
    argv = [sys.executable, "-m", "flightnode.cli", "plant", "--airframe", o.airframe,
            "--hil", o.hil, "--timeout", str(o.timeout_s),
            "--seed", str(o.seed), "--status", str(o.status_interval_s)]
    argv += ["--lockstep"] if o.speed is None else ["--speed", str(o.speed)]
    for flag, value in (("--airspeed", o.airspeed_mps), ("--position", o.position),
                        ("--duration", o.duration_s), ("--scenario", o.scenario),
                        ("--turbulence", o.turbulence), ("--record", o.record)):
        if value is not None:
            argv += [flag, str(value)]
    if o.wind is not None:
        argv += ["--wind", ",".join(str(v) for v in o.wind)]
    return argv


def _node_argv(o: SessionOptions, hil: str) -> list[str]:
    argv = [sys.executable, "-m", "flightnode.cli", "node", "--airframe", o.airframe,
            "--hil", hil, "--instance", str(o.instance), "--gcs-bind", o.gcs_bind,
            "--timeout", str(o.timeout_s), "--status", str(o.status_interval_s)]
    if o.gcs is not None:
        for endpoint in o.gcs or ("none",):
            argv += ["--gcs", endpoint]
    if o.speed is not None:
        argv += ["--spin", "0"]  # free-running: the plant paces, no need to burn a core
    for flag, value in (("--airspeed", o.airspeed_mps), ("--position", o.position), ("--law", o.law),
                        ("--scenario", o.scenario), ("--log", o.tlog), ("--signing-key", o.signing_key),
                        ("--state-dir", o.state_dir), ("--record", o.node_record)):
        if value is not None:
            argv += [flag, str(value)]
    return argv


def _status_line(plant: dict, node: dict) -> str:
    """What a pilot follows: the time, the mode and whether armed (and a failsafe), each output
    the law flies, estimated and (referenced), as the airframe's ground-station profile says
    them, then the truth of airspeed and height, the lag and the plant's rejections."""
    def f(d: dict, key: str, fmt: str) -> str:
        return format(d[key], fmt) if key in d else "-"
    mode = node.get("mode", "-")
    armed = "armed" if node.get("armed", True) else "DISARMED"
    failsafe = f" FAILSAFE ({node['failsafe']})" if node.get("failsafe") else ""
    follow = f" | {node['follow']}" if node.get("follow") else (
        f" | airspeed est {f(node, 'airspeed_est_mps', '5.2f')} m/s")
    return (f"t {f(plant, 't_s', '7.2f')} s | {mode} {armed}{failsafe}{follow} | true airspeed "
            f"{f(plant, 'airspeed_mps', '5.2f')} m/s alt {f(plant, 'altitude_m', '6.1f')} m | "
            f"lag {f(plant, 'lag_s', '.2f')} s | rejected {plant.get('rejected', 0)}")


def _settle(plant: Child, node: Child, grace_s: float) -> int:
    """One child ended: give the other ``grace_s`` to end on its own; the session's exit code.

    A plant that reached its duration says goodbye and the node then exits 0 too; a node
    never ends a healthy run on its own, so a node that dies first is a fault even if the
    plant then stops cleanly. A child refused its input (exit 2, which it has said): the other
    is stopped at once, before it says the same.
    """
    first, other = (plant, node) if not plant.alive() else (node, plant)
    first_rc = first.proc.returncode
    if first_rc == EXIT_USAGE:
        return first_rc
    try:
        other_rc = other.proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        other_rc = 0  # we stop it below; its exit code then says nothing
    if first is node and first_rc == 0 and other_rc != 0:
        return other_rc
    return first_rc or other_rc


def run_session(o: SessionOptions, out: TextIO = sys.stdout) -> int:
    """Run plant + node until the plant's duration, Ctrl-C, or a child's death; the exit code."""
    stopping = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    plant = node = None
    code = 0
    try:
        where = ", ".join(o.gcs) if o.gcs else ("no ground-station link" if o.gcs == () else
                                                 "udp:127.0.0.1:14550 (QGroundControl listens "
                                                 f"there) and udp:127.0.0.1:{14540 + o.instance}")
        out.write(f"sitl: starting the plant and the flight node of the {o.airframe} (system "
                  f"{1 + o.instance}); ground stations: {where}; Ctrl-C stops\n")
        out.flush()
        plant = Child("plant", _plant_argv(o), out)
        if parse_endpoint(o.hil, any_port=True).port == 0:  # the node must be told the port
            if not plant.listening_event.wait(o.start_timeout_s) or plant.listening is None:
                out.write("sitl: the plant did not start its HIL server\n")
                return plant.proc.poll() or EXIT_FAILED
            node = Child("node", _node_argv(o, plant.listening), out)
        else:
            node = Child("node", _node_argv(o, o.hil), out)
        last_print = 0.0
        while plant.alive() and node.alive() and not stopping.is_set():
            time.sleep(0.1)
            now = time.monotonic()
            if "t_s" in plant.status and now - last_print >= (0.5 if out.isatty() else 2.0):
                last_print = now
                line = _status_line(plant.status, node.status)
                out.write(f"\r\x1b[K{line}" if out.isatty() else line + "\n")
                out.flush()
        if out.isatty():
            out.write("\n")
        if not stopping.is_set():
            code = _settle(plant, node, o.stop_grace_s)
    except KeyboardInterrupt:
        code = 0
    finally:
        # plant first: it sends the node its end-of-run HEARTBEAT, and the node, told, ends on
        # its own (its links closed, its record written) unless it overstays the grace
        if plant is not None:
            plant.stop(o.stop_grace_s)
        if node is not None:
            if plant is not None and plant.proc.returncode == 0:   # it said goodbye
                try:
                    node.proc.wait(timeout=o.stop_grace_s)
                except subprocess.TimeoutExpired:
                    pass
            node.stop(o.stop_grace_s)
        signal.signal(signal.SIGTERM, previous)
    out.write(f"sitl: {'ended' if code == 0 else f'ended with a fault (exit {code})'}\n")
    return code
