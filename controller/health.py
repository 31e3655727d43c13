"""The flight computer's checks of its own sensors and flight: what it detects and how it reacts.

Three reactions, as an autopilot has them:

* **detect and hold**: a sample that cannot be a measurement (not finite; at the sensor's rail;
  a jump no airframe makes in one sample, an isolated spike; a duplicate or out-of-order one) is
  not used: the last command is held and the estimator keeps its state (``REJECT``);
* **degrade**: the flight goes on with what is left, and says so (an airframe's monitor: a motor
  that cannot give its thrust, a bank the law cannot hold, a gyro bias the observer moved);
* **fail safe**: the IMU is lost (no usable sample for ``lost_s``) or one of its axes is stuck
  (MEMS noise never repeats a value: ``stuck_s`` of one value is a dead axis). The controller
  then flies its law's hold command for the rest of the flight: for the wing the trim, open loop
  (the airframe is stable: released from trim it holds it); for the quadrotor the motors off
  (flight termination: without its IMU a multirotor cannot be kept upright), or, for an
  airframe monitor's reason, a landing (the quadrotor's battery).

Each detection is a :class:`FlightEvent`: a short severity-tagged text, what a ground station's
STATUSTEXT carries (MAVLink's MAV_SEVERITY values), kept by the flight controller and logged.
A check that never fires changes nothing: a flight without faults flies as it did.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

log = logging.getLogger(__name__)

# MAVLink's MAV_SEVERITY: what STATUSTEXT's severity field takes
EMERGENCY, ALERT, CRITICAL, ERROR, WARNING, NOTICE, INFO = range(7)
SEVERITY_NAMES = ("EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE", "INFO")

USE, REJECT, FAILSAFE = "use", "reject", "failsafe"


class FlightEvent(NamedTuple):
    """One thing the flight computer noticed: when (simulated s), how bad (MAV_SEVERITY) and what,
    in at most 50 characters where it can (one STATUSTEXT)."""

    t_s: float
    severity: int
    text: str

    def as_dict(self) -> dict:
        return {"t_s": round(self.t_s, 4), "severity": SEVERITY_NAMES[self.severity], "text": self.text}


class Verdict(NamedTuple):
    """What to do with a sample (``USE``, ``REJECT`` or ``FAILSAFE``) and why."""

    action: str
    why: str = ""


_USE = Verdict(USE)
_AXES = ("accel x", "accel y", "accel z", "gyro x", "gyro y", "gyro z")


class ImuHealth:
    """Checks each IMU sample before the estimator takes it (the module docstring).

    Limits: the sensor's range (``accel_range_mps2``, ``gyro_range_radps``: an MPU-6000 at
    +-16 g, +-2000 deg/s); a jump from the last sample used beyond ``accel_jump_mps2`` or
    ``gyro_jump_radps`` is a spike unless it lasts ``spike_samples`` samples (then it is the
    aircraft's, a landing's shock or a gust's, and taken); ``stuck_s`` of one exact value on an
    axis; ``lost_s`` without a usable sample; a sample time not after the last one's is a
    duplicate; more than one period after it, samples were lost.
    """

    def __init__(self, rate_hz: float, accel_range_mps2: float = 16.0 * 9.80665,
                 gyro_range_radps: float = math.radians(2000.0), accel_jump_mps2: float = 40.0,
                 gyro_jump_radps: float = 8.0, spike_samples: int = 3, stuck_s: float = 0.1,
                 lost_s: float = 0.2) -> None:
        self.period_s = 1.0 / rate_hz
        self._ranges = (accel_range_mps2 * 0.999,) * 3 + (gyro_range_radps * 0.999,) * 3
        self._jumps = (accel_jump_mps2,) * 3 + (gyro_jump_radps,) * 3
        self._spike_samples = spike_samples
        self._stuck_samples = max(2, int(round(stuck_s * rate_hz)))
        self._lost_s = lost_s
        self._last: tuple[float, ...] | None = None      # the last sample used
        self._previous: tuple[float, ...] | None = None  # the last sample seen (for stuck axes)
        self._repeats = [0] * 6
        self._jumping = 0
        self._last_t: float | None = None
        self._last_good_t: float | None = None
        self.events: list[FlightEvent] = []
        self.counts = {"rejected": 0, "spikes": 0, "duplicates": 0, "lost": 0, "missing": 0}
        self._said: set[str] = set()

    def _event(self, t_s: float, severity: int, text: str, once: str | None = None) -> None:
        """Record an event (a kind said ``once`` is said only the first time: a fault that lasts
        would flood a ground station)."""
        if once is not None:
            if once in self._said:
                return
            self._said.add(once)
        e = FlightEvent(t_s, severity, text)
        self.events.append(e)
        log.warning("t = %.3f s %s: %s", t_s, SEVERITY_NAMES[severity], text)

    def _unusable(self, t_s: float, why: str) -> Verdict:
        self.counts["rejected"] += 1
        if self._last_good_t is not None and t_s - self._last_good_t >= self._lost_s - 1e-9:
            self._event(t_s, CRITICAL, f"IMU lost {t_s - self._last_good_t:.2f}s: failsafe", once="imu lost")
            return Verdict(FAILSAFE, "IMU lost")
        return Verdict(REJECT, why)

    def time_s(self, t_s: float | None) -> float:
        """``t_s``, or for a caller that does not know it the time one period after the last."""
        if t_s is not None:
            return t_s
        return 0.0 if self._last_t is None else self._last_t + self.period_s

    def missing(self, t_s: float) -> Verdict:
        """No IMU data at ``t_s`` (a HIL_SENSOR without its IMU bits, a dropout)."""
        self.counts["missing"] += 1
        self._event(t_s, WARNING, "IMU no data: holding", once="missing")
        self._last_t = t_s
        return self._unusable(t_s, "no IMU data")

    def check(self, t_s: float, sample: Sequence[float]) -> Verdict:
        """The verdict on the six values ``sample`` (accel x y z, gyro x y z) measured at ``t_s``."""
        last_t = self._last_t
        if last_t is not None:
            if t_s <= last_t + 1e-9:
                self.counts["duplicates"] += 1
                self._event(t_s, WARNING, "IMU sample repeated or late: ignored", once="duplicate")
                return Verdict(REJECT, "duplicate")
            gap = int(round((t_s - last_t) / self.period_s)) - 1
            if gap > 0:
                self.counts["lost"] += gap
                self._event(t_s, WARNING, f"IMU {gap} sample(s) lost", once="lost")
        self._last_t = t_s
        if not math.isfinite(sum(sample)):
            self._event(t_s, WARNING, "IMU sample not finite: held", once="nan")
            return self._unusable(t_s, "not finite")
        previous, repeats = self._previous, self._repeats
        self._previous = tuple(sample)
        if previous is not None:
            for i in range(6):
                repeats[i] = repeats[i] + 1 if sample[i] == previous[i] else 0
                if repeats[i] + 1 >= self._stuck_samples:
                    self._event(t_s, CRITICAL, f"IMU {_AXES[i]} stuck: failsafe")
                    return Verdict(FAILSAFE, f"{_AXES[i]} stuck")
        ranges = self._ranges
        for i in range(6):
            if abs(sample[i]) >= ranges[i]:
                self.counts["spikes"] += 1
                self._event(t_s, WARNING, f"IMU {_AXES[i]} at its rail: rejected", once=f"rail{i}")
                return self._unusable(t_s, f"{_AXES[i]} at its rail")
        last = self._last
        if last is not None:
            jumps = self._jumps
            jumped = next((i for i in range(6) if abs(sample[i] - last[i]) > jumps[i]), None)
            if jumped is not None and self._jumping < self._spike_samples - 1:
                self._jumping += 1
                self.counts["spikes"] += 1
                self._event(t_s, WARNING, f"IMU {_AXES[jumped]} spike: rejected", once=f"spike{jumped}")
                return self._unusable(t_s, f"{_AXES[jumped]} spike")
        self._jumping = 0
        self._last = tuple(sample)
        self._last_good_t = t_s
        return _USE


class Reaction(NamedTuple):
    """An airframe monitor's answer to one estimate: its events, and either nothing more, a
    ``reference`` to fly from now on (a landing), or ``failsafe`` (the hold command)."""

    events: tuple[FlightEvent, ...] = ()
    reference: Any = None
    failsafe: str | None = None


NO_REACTION = Reaction()
