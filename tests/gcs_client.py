"""A ground station for the tests: a pymavlink client on a UDP socket, and a SITL session to
talk to.

``Gcs`` sends its own HEARTBEAT (MAV_TYPE_GCS, system 255, component 190, as QGroundControl) at
1 Hz while it waits, reads every frame the vehicle sends with pymavlink's parser, and waits for
a message of a type (with a predicate) with a bounded timeout that names what it waited for.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

from pymavlink.dialects.v20 import common as mavlink2

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "flightnode.cli"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Gcs:
    """A pymavlink ground station sending to ``port`` (the vehicle's udpin: endpoint), or
    listening on ``listen`` (a udp: endpoint sends to it)."""

    def __init__(self, port: int | None = None, listen: int | None = None, system: int = 255,
                 component: int = 190, signing_key: bytes | None = None, verify: bool = True) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", listen or 0))
        self.sock.settimeout(0.05)
        self.vehicle = ("127.0.0.1", port) if port else None
        self.mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True
        # what arrives is parsed apart: with ``verify`` and a key its signatures are checked
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 1
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100000)
            if verify:
                self.parser.signing.secret_key = signing_key
        self.seen: list[Any] = []
        self._next_hb = 0.0
        self.heartbeats = True

    def close(self) -> None:
        self.sock.close()

    def send(self, msg: Any) -> None:
        self.send_raw(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) & 0xFF

    def send_raw(self, data: bytes) -> None:
        assert self.vehicle is not None, "no vehicle address yet"
        self.sock.sendto(data, self.vehicle)

    def pump(self) -> list[Any]:
        """What arrived (one read), and our heartbeat when due."""
        now = time.monotonic()
        if self.heartbeats and self.vehicle is not None and now >= self._next_hb:
            self._next_hb = now + 1.0
            self.send(self.mav.heartbeat_encode(6, 8, 0, 0, 4))
        try:
            data, sender = self.sock.recvfrom(65536)
        except (socket.timeout, BlockingIOError):
            return []
        if self.vehicle is None:
            self.vehicle = sender
        msgs = [m for m in self.parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
        self.seen.extend(msgs)
        del self.seen[:-5000]
        return msgs

    def wait(self, kind: str, timeout_s: float = 10.0,
             where: Callable[[Any], bool] = lambda m: True) -> Any:
        """The next message of type ``kind`` satisfying ``where``; AssertionError after the
        timeout, naming what was awaited."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for m in self.pump():
                if m.get_type() == kind and where(m):
                    return m
        raise AssertionError(f"no {kind} (as asked) within {timeout_s:g} s")

    def collect(self, seconds: float) -> list[Any]:
        out = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            out.extend(self.pump())
        return out

    def command(self, command: int, *params: float, target: tuple[int, int] = (1, 1),
                confirmation: int = 0, timeout_s: float = 5.0) -> Any:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(target[0], target[1], command, confirmation, *p))
        return self.wait("COMMAND_ACK", timeout_s, lambda m: m.command == command)

    def texts(self) -> list[str]:
        """The STATUSTEXTs seen, a long one's chunks joined (same id, in chunk order), as
        QGroundControl joins them."""
        out: list[str] = []
        chunks: dict[int, list[str]] = {}
        for m in self.seen:
            if m.get_type() != "STATUSTEXT":
                continue
            if m.id == 0:
                out.append(m.text)
                continue
            parts = chunks.setdefault(m.id, [])
            parts.append(m.text)
            if len(m.text) < 50:   # the last chunk
                out.append("".join(chunks.pop(m.id)))
        return out

    def wait_text(self, pattern: str, timeout_s: float = 10.0) -> str:
        """The first STATUSTEXT seen (or arriving within the timeout) that matches."""
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        while True:
            for t in self.texts():
                if rx.search(t):
                    return t
            if time.monotonic() >= end:
                raise AssertionError(f"no STATUSTEXT matching {pattern!r} within {timeout_s:g} s")
            self.pump()

    def params(self, timeout_s: float = 20.0) -> dict[str, Any]:
        self.send(self.mav.param_request_list_encode(1, 1))
        got: dict[str, Any] = {}
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for m in self.pump():
                if m.get_type() == "PARAM_VALUE" and m.param_index != 65535:
                    got[m.param_id] = m
                    if len(got) == m.param_count:
                        return got
        raise AssertionError(f"the parameter list did not arrive whole within {timeout_s:g} s "
                             f"({len(got)} of it)")


class Session:
    """A ``flightnode sitl`` with its own ports and state; stopped on close (SIGINT, bounded).
    It listens for ground stations on ``port`` (``udpin:``), or with ``send_to`` sends to one
    that listens there (``udp:``, as to QGroundControl)."""

    def __init__(self, *args: str, port: int | None = None, state: Path | None = None,
                 env: dict | None = None, send_to: bool = False) -> None:
        self.port = port or free_udp_port()
        argv = CLI + ["sitl", "--hil", f"tcp:127.0.0.1:{free_tcp_port()}",
                      "--gcs", f"{'udp' if send_to else 'udpin'}:127.0.0.1:{self.port}", *args]
        if state is not None:
            argv += ["--state-dir", str(state)]
        self.proc = subprocess.Popen(argv, cwd=ROOT, env={**ENV, **(env or {})},
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)

    def close(self, timeout_s: float = 20.0) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(2)
        try:
            out, _ = self.proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
            raise AssertionError(f"the session did not stop within {timeout_s:g} s:\n{out}")
        return out
