"""A flight scenario: its world (initial state, wind, turbulence) and its reference schedule.

Both processes read the same scenario: the plant applies its world part, the flight node
follows its schedule on simulated time. What a segment's reference means (airspeed, bank and
climb slope for the wing; positions for a multirotor) is the airframe's: its scenarios define
the segments and its flight stack reads them. Generic code only uses ``start_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

TURBULENCE_W20_KT = {"none": 0.0, "light": 15.0, "moderate": 30.0, "severe": 45.0}
"""MIL-F-8785C section 3.7.3.4, low altitude: the wind speed at 20 ft of each severity (kt)."""
TURBULENCE_LEVELS = tuple(TURBULENCE_W20_KT)

POSITION_SOURCES = ("gps", "mocap", "none")
"""What a world tells of the aircraft's position: ``gps``, HIL_GPS at 10 Hz (metres of slowly
wandering error); ``mocap``, an indoor motion-capture system, ATT_POS_MOCAP at 100 Hz (mm noise,
no GPS indoors); ``none``, neither (the IMU, the barometer and the magnetometer alone)."""


@dataclass(frozen=True)
class WorldSpec:
    """The plant's part of a scenario.

    ``initial_deviation`` is added to the airframe's starting point (the wing: its trim, in the
    order u, v, w, p, q, r, phi, theta of paper 000 eq. 31); empty for none. ``altitude_m`` is the
    height above the field at the start, None for the airframe's own start (the wing: 100 m; a
    multirotor: on the ground). ``position_source`` (one of ``POSITION_SOURCES``) is the one the
    scenario is about, None when any will do (the flight's choice, else the airframe's).
    """

    initial_deviation: tuple[float, ...] = ()
    altitude_m: float | None = None
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str = "none"
    position_source: str | None = None

    def __post_init__(self) -> None:
        if self.turbulence not in TURBULENCE_W20_KT:
            raise ValueError(f"turbulence {self.turbulence!r}: one of {', '.join(TURBULENCE_LEVELS)}")
        if self.altitude_m is not None and not math.isfinite(self.altitude_m):
            raise ValueError(f"altitude {self.altitude_m} is not a number")
        if self.position_source not in (None, *POSITION_SOURCES):
            raise ValueError(f"position source {self.position_source!r}: one of {', '.join(POSITION_SOURCES)}")


@dataclass(frozen=True)
class Scenario:
    """A named flight: ``segments`` (each with its ``start_s``, the first at 0) on simulated
    time up to ``duration_s``; ``claims`` names the set of claims its flight is judged by
    (the flight stack's); ``law`` the law it is flown with unless another is asked (None: the
    stack's default)."""

    name: str
    description: str
    duration_s: float
    segments: tuple[Any, ...]
    world: WorldSpec = field(default_factory=WorldSpec)
    claims: str = "none"
    law: str | None = None

    def segment_index(self, t_s: float) -> int:
        """Index of the segment in force at ``t_s`` (the last one started)."""
        index = 0
        for i, s in enumerate(self.segments):
            if t_s >= s.start_s:
                index = i
        return index

    def segment_at(self, t_s: float) -> Any:
        return self.segments[self.segment_index(t_s)]
