"""What the flight node and its ground-station link process say to each other.

Over a private socket pair (``socket.socketpair``, SOCK_SEQPACKET: one message per packet), each
message one pickle of a frozen dataclass below; both ends are this program's own processes.
The node never blocks on it: a snapshot that does not fit the socket's buffer is dropped (and
counted), and it reads at most ``MAX_READS`` messages per poll.

node -> link: :class:`LinkConfig` (once), :class:`Snapshot` (every poll, ~50 Hz of wall time),
:class:`DesignSwitched` / :class:`DesignRefused` (the end of a re-design's switch);
link -> node: :class:`Directive` (what to fly), :class:`LiveParams`, :class:`SwitchDesign`.
"""

from __future__ import annotations

import logging
import pickle
import socket
from dataclasses import dataclass, field
from typing import Any

from controller.gcs.profile import Sticks

log = logging.getLogger(__name__)

MAX_READS = 64
MAX_MESSAGE_BYTES = 1 << 16


@dataclass(frozen=True)
class LinkConfig:
    """What the link process needs to start (the node's choices, already checked)."""

    airframe: str
    system_id: int
    instance: int
    endpoints: tuple[tuple[bool, str, int, str, int], ...]   # (listen, host, port, bind host, bind port)
    values: dict[str, float]            # the parameters as the node flies them
    param_path: str | None
    mission_path: str | None
    design_path: str                    # the design file the node flies
    design_options_json: str
    estimator: str
    scenario: str | None
    signing_key: bytes | None = None
    tlog: str | None = None


@dataclass(frozen=True)
class Snapshot:
    """The node's state at one poll (wall-clock ``wall_s``, simulated ``sim_s``)."""

    wall_s: float
    sim_s: float
    samples: int
    engaged: bool
    estimate: Any
    reference: Any
    command: Any
    gps: tuple | None          # HIL_GPS: (time_usec, fix, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog, sats)
    directive_seq: int
    design_seq: int
    rejected_samples: int
    snapshots_dropped: int = 0
    battery: Any = None        # the power module's last reading (link.hil.BatteryReading), if any


@dataclass(frozen=True)
class Directive:
    """What to fly: ``kind`` "law" (the law on ``reference``), "manual" (``sticks`` on the
    actuators), "auto" (the scenario's references); disarmed: the failsafe actuators."""

    seq: int
    armed: bool
    mode: str
    kind: str
    reference: Any = None
    sticks: Sticks | None = None
    failsafe: str | None = None


@dataclass(frozen=True)
class LiveParams:
    values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class SwitchDesign:
    """Fly the design in ``path`` with ``estimator``, taking over bumplessly."""

    seq: int
    path: str
    estimator: str
    values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class DesignSwitched:
    seq: int
    sim_s: float
    step: tuple[float, ...]     # the actuators' step at the switch, physical units


@dataclass(frozen=True)
class DesignRefused:
    seq: int
    why: str


def send(sock: socket.socket, message: Any) -> bool:
    """Send one message without blocking; False if the socket's buffer is full (dropped)."""
    try:
        sock.send(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL))
        return True
    except (BlockingIOError, InterruptedError):
        return False


def receive(sock: socket.socket) -> list[Any]:
    """The messages waiting (at most MAX_READS); ConnectionError when the peer is gone."""
    out = []
    for _ in range(MAX_READS):
        try:
            data = sock.recv(MAX_MESSAGE_BYTES)
        except (BlockingIOError, InterruptedError):
            break
        if not data:
            raise ConnectionError("the peer closed the link")
        out.append(pickle.loads(data))
    return out


def receive_one(sock: socket.socket) -> Any:
    """One message, waiting as long as the socket's timeout; ConnectionError when the peer is
    gone, TimeoutError (an OSError) when it says nothing."""
    data = sock.recv(MAX_MESSAGE_BYTES)
    if not data:
        raise ConnectionError("the peer closed the link")
    return pickle.loads(data)
