"""The flight node's end of its ground-station link: the link's process and what it may cost.

The link runs in a process of its own (``controller.gcs.process``), started by the node, at a
lower CPU priority (nice +10): a ground station's requests, a flood of them, the telemetry, a
re-design's checks never take the lockstep loop's time or its interpreter lock. The node's
loop only, every ``POLL_S`` of wall time, sends a :class:`~controller.gcs.messages.Snapshot`
and reads what the link says, each without blocking (a snapshot the socket cannot take at once
is dropped and counted).

Also here: where the parameters and the mission are kept (``state_dir``), the signing key's
file, and the ports PX4 SITL uses for an instance.
"""

from __future__ import annotations

import hashlib
import logging
import os
import pickle
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

from common.errors import InputError
from controller.gcs import messages
from controller.gcs.messages import LinkConfig

log = logging.getLogger(__name__)

POLL_S = 0.02
STATE_VARIABLE = "FLIGHTNODE_STATE"
NICE = 10


def state_dir() -> Path:
    """Where the vehicles' parameters and missions persist: ``$FLIGHTNODE_STATE``, else
    ``$XDG_STATE_HOME/flightnode``, else ``~/.local/state/flightnode``."""
    if os.environ.get(STATE_VARIABLE):
        return Path(os.environ[STATE_VARIABLE])
    base = os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state"
    return Path(base) / "flightnode"


def default_endpoints(instance: int) -> tuple[str, ...]:
    """PX4 SITL's for instance N (``px4-rc.mavlink``): to QGroundControl on UDP 14550 and to
    the offboard API on 14540 + N (14549 beyond N = 9)."""
    return ("udp:127.0.0.1:14550", f"udp:127.0.0.1:{14540 + instance if instance <= 9 else 14549}")


def default_bind_ports(instance: int) -> tuple[int, int]:
    """PX4 SITL's local ports of those two links: 18570 + N and 14580 + N."""
    return 18570 + instance, 14580 + instance


def read_signing_key(path: str) -> bytes:
    """The 32-byte key of a key file: 64 hexadecimal digits, or a passphrase whose SHA-256 is the
    key (as MAVProxy's ``signing setup PASSPHRASE`` makes it)."""
    try:
        text = Path(path).read_text().strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"signing key {path}: {exc}") from None
    if not text:
        raise InputError(f"signing key {path} is empty")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def _lower_priority() -> None:
    try:
        os.nice(NICE)
    except OSError:
        pass


class GcsBridge:
    """The link process and the socket to it."""

    def __init__(self, config: LinkConfig) -> None:
        here, there = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "controller.gcs.process", str(there.fileno())],
                pass_fds=(there.fileno(),), preexec_fn=_lower_priority)
        except BaseException:
            here.close()
            there.close()
            raise
        there.close()
        self.sock = here
        self.alive = True
        self.dropped = 0
        here.settimeout(5.0)
        here.send(pickle.dumps(config))   # the first message: the config (an empty buffer)
        here.setblocking(False)

    def exchange(self, snapshot: Any) -> list[Any]:
        """Send the snapshot, take what the link said; [] once it is gone."""
        if not self.alive:
            return []
        if snapshot is not None and not messages.send(self.sock, snapshot):
            self.dropped += 1
        try:
            return messages.receive(self.sock)
        except (ConnectionError, OSError) as exc:
            self.alive = False
            log.warning("node: the ground-station link process ended (%s)", exc)
            return []

    def send(self, message: Any) -> None:
        if self.alive and not messages.send(self.sock, message):
            self.dropped += 1

    def close(self, timeout_s: float = 1.0) -> None:
        """Close the socket (the link process then ends within its loop's pass), wait for it;
        then SIGTERM, then SIGKILL, each after ``timeout_s``."""
        try:
            self.sock.close()
        finally:
            for stop in (None, self.proc.terminate, self.proc.kill):
                if stop is not None:
                    log.warning("node: the ground-station link process did not end: %s",
                                "terminated" if stop == self.proc.terminate else "killed")
                    stop()
                try:
                    self.proc.wait(timeout=timeout_s)
                    return
                except subprocess.TimeoutExpired:
                    continue
