"""Faults injected in the simulated world: the IMU's, the actuators', the battery's and the link's.

One model for both drivers: the World (``sitl.world``) applies the sensor, actuator and battery
faults, so the in-process harness and the plant process fly the same faulty world; the plant
process alone applies the link faults, which only exist where there is a link (the free-running
SITL: in lockstep a lost message is a link failure by definition).

A fault is written ``KIND[:TARGET][=VALUE]@START[+DURATION]`` (seconds of simulated time; no
duration: to the end of the flight), the form the command line (``fly --fault``) and the campaign
files take:

==================================  ===========================================================
``imu-stuck:gyro.y@20``             the gyro's y axis repeats its value at t = 20 s
``imu-bias:accel.x=0.3@20``         a step of 0.3 m/s^2 (rad/s for the gyro) on that axis
``imu-dropout@20+0.2``              no IMU data for 200 ms (HIL_SENSOR without its IMU bits)
``imu-spike:accel.z=100@20+10``     one sample of +100 every ``SPIKE_PERIOD_S``, clipped to the
                                    sensor's range (a MEMS part saturates)
``imu-nan:gyro.x@20+0.1``           NaN on that axis
``elevon-stuck:left@20``            the servo holds its position of t = 20 s
``elevon-slow:right=0.5@20``        the servo slews at 0.5 rad/s at most
``motor-loss:2=0.3@5``              motor 2 (channel order, from 1) loses 30 % of its thrust
``battery-sag=0.3@5``               the battery's voltage falls by 0.3 V (the quad: its open-
                                    circuit voltage; the wing: its supply)
``link-loss=0.2@20+10``             each HIL message lost with probability 0.2 (free-running)
``link-duplicate=0.2@20+10``        each HIL message sent twice with probability 0.2
``link-delay=0.05@20+10``           each HIL message delayed by 50 ms
==================================  ===========================================================

The random draws of the spikes' signs and of the link faults come from a stream of their own
(``[seed, 7]``), so a fault leaves every other sample of the world as it was.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

IMU_KINDS = ("imu-stuck", "imu-bias", "imu-dropout", "imu-spike", "imu-nan")
ACTUATOR_KINDS = ("elevon-stuck", "elevon-slow", "motor-loss", "battery-sag")
LINK_KINDS = ("link-loss", "link-duplicate", "link-delay")
KINDS = IMU_KINDS + ACTUATOR_KINDS + LINK_KINDS

SENSORS = ("accel", "gyro")
AXES = ("x", "y", "z")
ELEVONS = ("left", "right")
SPIKE_PERIOD_S = 0.5
ACCEL_RANGE_MPS2 = 16.0 * 9.80665           # an MPU-6000 at its widest range, +-16 g
GYRO_RANGE_RADPS = math.radians(2000.0)     # and +-2000 deg/s

_NEEDS_VALUE = {"imu-bias", "imu-spike", "elevon-slow", "motor-loss", "battery-sag", *LINK_KINDS}
_NEEDS_DURATION = {"imu-dropout", "imu-spike", "imu-nan", *LINK_KINDS}
_TEXT = re.compile(r"^(?P<kind>[a-z-]+)(?::(?P<target>[a-z0-9.]+))?(?:=(?P<value>[^@]+))?"
                   r"@(?P<start>[^+]+)(?:\+(?P<duration>.+))?$")


class FaultError(ValueError):
    """A fault that cannot be: an unknown kind, a target it has not, a missing value."""


@dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` (``KINDS``), what it hits (``target``: ``accel.x`` … ``gyro.z`` for the
    IMU's, ``left``/``right`` for an elevon, the motor's number from 1 for a motor; empty for
    the others), its ``value`` (the module docstring says its unit) and when: from ``start_s``
    for ``duration_s`` seconds (None: to the end)."""

    kind: str
    start_s: float
    duration_s: float | None = None
    target: str = ""
    value: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise FaultError(f"fault kind {self.kind!r}: one of {', '.join(KINDS)}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise FaultError(f"fault {self.kind}: start {self.start_s} s must be a time >= 0")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise FaultError(f"fault {self.kind}: duration {self.duration_s} s must be > 0")
        if self.kind in _NEEDS_DURATION and self.duration_s is None:
            raise FaultError(f"fault {self.kind} needs a duration (…@START+SECONDS)")
        if not math.isfinite(self.value):
            raise FaultError(f"fault {self.kind}: value {self.value} is not a number")
        self._check_target()
        if self.kind in ("motor-loss", "link-loss", "link-duplicate") and not 0.0 < self.value <= 1.0:
            raise FaultError(f"fault {self.kind}: value {self.value:g} must be a fraction in (0, 1]")
        if self.kind == "motor-loss" and self.value == 1.0 and self.duration_s is not None:
            raise FaultError(f"fault {self.kind}: a motor that lost all its thrust does not recover")
        if self.kind == "battery-sag" and self.duration_s is not None:
            raise FaultError("fault battery-sag takes no duration: a failing cell does not recover")
        if self.kind in ("elevon-slow", "battery-sag", "link-delay") and not self.value > 0.0:
            raise FaultError(f"fault {self.kind}: value {self.value:g} must be > 0")

    def _check_target(self) -> None:
        k, t = self.kind, self.target
        if k in ("imu-stuck", "imu-bias", "imu-spike", "imu-nan"):
            sensor, _, axis = t.partition(".")
            if sensor not in SENSORS or axis not in AXES:
                raise FaultError(f"fault {k}: target {t!r} must be accel.x|y|z or gyro.x|y|z")
        elif k in ("elevon-stuck", "elevon-slow"):
            if t not in ELEVONS:
                raise FaultError(f"fault {k}: target {t!r} must be left or right")
        elif k == "motor-loss":
            if not t.isdigit() or int(t) < 1:
                raise FaultError(f"fault {k}: target {t!r} must be a motor number from 1")
        elif t:
            raise FaultError(f"fault {k} takes no target (got {t!r})")

    # --- what it hits ---------------------------------------------------------------------------
    @property
    def sensor(self) -> int:
        """0 for the accelerometer, 1 for the gyro (IMU faults)."""
        return SENSORS.index(self.target.partition(".")[0])

    @property
    def axis(self) -> int:
        return AXES.index(self.target.partition(".")[2])

    @property
    def is_link(self) -> bool:
        return self.kind in LINK_KINDS

    def active(self, t_s: float) -> bool:
        return t_s >= self.start_s and (self.duration_s is None or t_s < self.start_s + self.duration_s)

    # --- text -----------------------------------------------------------------------------------
    def text(self) -> str:
        """The canonical ``KIND[:TARGET][=VALUE]@START[+DURATION]`` (``parse_fault`` reads it)."""
        out = self.kind + (f":{self.target}" if self.target else "")
        if self.kind in _NEEDS_VALUE:
            out += f"={self.value!r}"
        out += f"@{self.start_s!r}"
        if self.duration_s is not None:
            out += f"+{self.duration_s!r}"
        return out


def parse_fault(text: str) -> Fault:
    """A fault from its text (module docstring); FaultError naming what is wrong."""
    m = _TEXT.match(text.strip())
    if m is None:
        raise FaultError(f"fault {text!r}: expected KIND[:TARGET][=VALUE]@START[+DURATION]")
    kind = m["kind"]
    if kind not in KINDS:
        raise FaultError(f"fault {text!r}: kind {kind!r} is not one of {', '.join(KINDS)}")
    if (m["value"] is None) == (kind in _NEEDS_VALUE):
        raise FaultError(f"fault {text!r}: {kind} " + ("needs a =VALUE" if kind in _NEEDS_VALUE
                                                       else "takes no =VALUE"))

    def number(name: str) -> float | None:
        raw = m[name]
        if raw is None:
            return None
        try:
            return float(raw)
        except ValueError:
            raise FaultError(f"fault {text!r}: {name} {raw!r} is not a number") from None

    return Fault(kind, number("start"), number("duration"), m["target"] or "", number("value") or 0.0)


def check_link_faults(faults: tuple[Fault, ...], *, free_running: bool) -> None:
    """A link fault needs a link that can lose a message and go on: the free-running SITL (in
    lockstep a lost message is a link failure by definition; in process there is no link)."""
    for f in faults:
        if f.is_link and not free_running:
            raise FaultError(f"fault {f.text()}: a link fault needs the free-running SITL "
                             "(the MAVLink driver at a --speed), not a lockstep or in-process flight")


class WorldFaults:
    """The sensor, actuator and battery faults of one flight, applied by the World tick by tick
    (``imu``, ``dropped``, ``actuators``, ``plant_changes``); the link faults are the plant
    process's (:class:`LinkFaults`). ``channels`` are the airframe's actuator channels (its
    registration's): an elevon fault hits the channel named after it (``left_…``), a motor fault
    the airframe's N-th throttle channel."""

    def __init__(self, faults: tuple[Fault, ...], imu_rate_hz: float, channels: tuple) -> None:
        self.rate_hz = imu_rate_hz
        self._imu: list[tuple[Fault, int, int | None]] = []
        self._dropouts: list[tuple[int, int]] = []
        self._actuators: list[tuple[Fault, int, int, int | None]] = []
        self._plant: list[tuple[int, Fault, int, bool]] = []   # (tick, fault, motor, undo), once each
        self._stuck_value: dict[int, float] = {}
        self._held: dict[int, float] = {}
        self._last: tuple[float, ...] | None = None
        motors = [i for i, c in enumerate(channels) if c.throttle]
        for n, f in enumerate(faults):
            if f.is_link:
                continue
            start = int(math.ceil(f.start_s * imu_rate_hz - 1e-9))
            end = None if f.duration_s is None else int(math.ceil((f.start_s + f.duration_s) * imu_rate_hz - 1e-9))
            if f.kind == "imu-dropout":
                self._dropouts.append((start, end))
            elif f.kind in IMU_KINDS:
                self._imu.append((f, start, end))
            elif f.kind.startswith("elevon"):
                index = next((i for i, c in enumerate(channels) if c.name.startswith(f.target)), None)
                if index is None:
                    raise FaultError(f"fault {f.text()}: the airframe has no {f.target} elevon "
                                     f"(its channels: {', '.join(c.name for c in channels)})")
                self._actuators.append((f, index, start, end))
            elif f.kind == "motor-loss":
                motor = int(f.target) - 1
                if motor >= len(motors):
                    raise FaultError(f"fault {f.text()}: the airframe has {len(motors)} motor(s)")
                self._plant.append((start, f, motor, False))
                if end is not None:
                    self._plant.append((end, f, motor, True))
            else:   # battery-sag: a failing cell does not recover
                self._plant.append((start, f, -1, False))
        self._plant.sort(key=lambda item: item[0])
        self._spike_every = max(1, int(round(SPIKE_PERIOD_S * imu_rate_hz)))

    @property
    def changes_plant(self) -> bool:
        return bool(self._plant)

    def imu(self, tick: int, accel: tuple, gyro: tuple) -> tuple[tuple, tuple]:
        """The sample of ``tick`` as the faulty IMU gives it."""
        if not self._imu:
            return accel, gyro
        sample = [list(accel), list(gyro)]
        for f, start, end in self._imu:
            if tick < start or (end is not None and tick >= end):
                continue
            s, a = f.sensor, f.axis
            if f.kind == "imu-stuck":
                key = 3 * s + a
                sample[s][a] = self._stuck_value.setdefault(key, sample[s][a])
            elif f.kind == "imu-bias":
                sample[s][a] += f.value
            elif f.kind == "imu-nan":
                sample[s][a] = math.nan
            elif (tick - start) % self._spike_every == 0:   # imu-spike, clipped as the part saturates
                limit = ACCEL_RANGE_MPS2 if s == 0 else GYRO_RANGE_RADPS
                sample[s][a] = min(max(sample[s][a] + f.value, -limit), limit)
        return tuple(sample[0]), tuple(sample[1])

    def dropped(self, tick: int) -> bool:
        """Whether the IMU gives no sample at ``tick``."""
        return any(start <= tick and (end is None or tick < end) for start, end in self._dropouts)

    def actuators(self, tick: int, command: tuple) -> tuple:
        """What the actuators are driven to at ``tick`` for the node's ``command``: a stuck servo
        keeps its last position before the fault, a slow one slews at its rate."""
        if not self._actuators:
            return command
        out = list(command)
        previous = self._last if self._last is not None else tuple(command)
        for f, index, start, end in self._actuators:
            if tick < start or (end is not None and tick >= end):
                continue
            if f.kind == "elevon-stuck":
                out[index] = self._held.setdefault(index, previous[index])
            else:   # elevon-slow: at most value rad/s, the command held for a tick
                step = f.value / self.rate_hz
                out[index] = min(max(out[index], previous[index] - step), previous[index] + step)
        self._last = out = tuple(out)
        return out

    def apply_to_plant(self, tick: int, plant: Any) -> None:
        """Make the changes due at ``tick`` to the plant (each once): a motor's thrust lost (and
        given back at the end of its duration), the battery sagged."""
        while self._plant and self._plant[0][0] <= tick:
            _, f, motor, undo = self._plant.pop(0)
            if f.kind == "battery-sag":
                plant.sag_battery(f.value)
            else:
                kept = 1.0 - f.value
                plant.set_motor_thrust_scale(motor, 1.0 / kept if undo else kept)


class LinkFaults:
    """The link faults of a free-running flight, applied by the plant process to what it sends
    (each HIL_SENSOR, and each tick's group of fixes) and to the commands it receives: each is
    lost, sent (or taken) twice, or held back by the fault's delay (simulated seconds, at the
    run's ``speed``), while its fault is active at the simulated time ``t_s``."""

    def __init__(self, faults: tuple[Fault, ...], speed: float, seed: int) -> None:
        import numpy as np   # the plant process has it; the fault texts need no numpy
        self._faults = [f for f in faults if f.is_link]
        self._speed = speed
        self._rng = np.random.default_rng([seed, 7])
        self._outbox: list[tuple[float, bytes]] = []
        self._inbox: list[tuple[float, Any]] = []
        self.lost = self.duplicated = self.delayed = 0

    def _fate(self, t_s: float) -> tuple[int, float]:
        """(copies to pass on: 0, 1 or 2; wall-clock delay) of one message at ``t_s``."""
        copies, delay = 1, 0.0
        for f in self._faults:
            if not f.active(t_s):
                continue
            if f.kind == "link-loss" and self._rng.random() < f.value:
                copies = 0
            elif f.kind == "link-duplicate" and self._rng.random() < f.value:
                copies = max(copies, 2) if copies else 0
            elif f.kind == "link-delay":
                delay = max(delay, f.value / self._speed)
        self.lost += copies == 0
        self.duplicated += copies == 2
        self.delayed += copies > 0 and delay > 0.0
        return copies, delay

    def send(self, conn: Any, data: bytes, t_s: float, now: float) -> None:
        copies, delay = self._fate(t_s)
        for _ in range(copies):
            if delay > 0.0:
                self._outbox.append((now + delay, data))
            else:
                conn.send(data)

    def received(self, messages: list, t_s: float, now: float) -> list:
        """What reaches the plant now of ``messages`` (just read) and of those held back."""
        out = []
        for m in messages:
            copies, delay = self._fate(t_s)
            if delay > 0.0:
                self._inbox += [(now + delay, m)] * copies
            else:
                out += [m] * copies
        if self._inbox:
            out += [m for due, m in self._inbox if due <= now]
            self._inbox = [(due, m) for due, m in self._inbox if due > now]
        return out

    def flush(self, conn: Any, now: float) -> None:
        """Send what was held back and is due."""
        if self._outbox:
            for due, data in [x for x in self._outbox if x[0] <= now]:
                conn.send(data)
            self._outbox = [x for x in self._outbox if x[0] > now]
