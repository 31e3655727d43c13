"""The quadrotor's scenarios (papers 001 and 002): their world and reference schedule.

Every flight starts on the floor, motors stopped, for the rest calibration of the flight
controller's first second (``controller.quad``). Each segment asks, from its ``start_s`` on,
for one of: ``idle`` (motors off on the ground), ``position`` (hover at north, east and a height
of the CG above the floor, paper 001's references, or that height plus a sine), ``velocity``
(paper 002's body-axis velocity reference, or the tilt whose steady velocity it is: Fig. 7's
-1.5 deg step of theta_r), ``land`` (down to the floor, then motors off). The flight stack turns
them into the laws' references (``controller.quad.stack``). Paper 001's timeline is kept: its
z step at t = 1 s, its y step at t = 2 s, its sine's first and last 2 s on the ground; its y is
our east. ``claims`` names the claims the flight is judged by (``controller.quad.claims``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from aircraft.scenario import Scenario, WorldSpec

KINDS = ("idle", "position", "velocity", "land")


@dataclass(frozen=True)
class QuadSegment:
    """From ``start_s`` on: the reference of ``kind`` (module docstring). Heights are the CG's
    above the floor (m, up); a sine adds ``sine_amplitude_m`` sin(``sine_omega_radps`` t) to
    the height, t the flight's time (as paper 001 writes it); a velocity segment with
    ``tilt_rad`` (theta_r, phi_r) asks for the velocity that tilt flies in steady state
    (u = -g theta_r / f1, v = g phi_r / f1, with the airframe's f1) instead of (u, v)."""

    start_s: float
    kind: str
    north_m: float = 0.0
    east_m: float = 0.0
    height_m: float = 0.0
    yaw_rad: float = 0.0
    u_mps: float = 0.0
    v_mps: float = 0.0
    tilt_rad: tuple[float, float] | None = None
    sine_amplitude_m: float = 0.0
    sine_omega_radps: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"segment kind {self.kind!r}: one of {', '.join(KINDS)}")


TAKE_OFF_S = 1.0
"""The end of the rest calibration, paper 001's step time: the first reference in the air."""
HOVER_M = 1.0
FIG7_THETA_REF_RAD = math.radians(-1.5)
"""Paper 002 Fig. 7: a -1.5 deg step of theta_r, a 1 m/s step of u_r for its f1."""
INDOORS = WorldSpec(altitude_m=0.0)
IMU_ALONE = WorldSpec(altitude_m=0.0, position_source="none")

_YZ = (QuadSegment(0.0, "idle"),
       QuadSegment(TAKE_OFF_S, "position", height_m=HOVER_M),
       QuadSegment(2.0, "position", east_m=1.0, height_m=HOVER_M))

SCENARIOS: dict[str, Scenario] = {
    "quad-z": Scenario(
        "quad-z", "paper 001 section 3.6: take-off to a 1 m hover at t = 1 s, then a 1 m altitude "
        "step at t = 5 s", 9.0,
        (QuadSegment(0.0, "idle"), QuadSegment(TAKE_OFF_S, "position", height_m=HOVER_M),
         QuadSegment(5.0, "position", height_m=2.0 * HOVER_M)), INDOORS, claims="altitude"),
    "quad-yz": Scenario(
        "quad-yz", "paper 001 section 4.6: (y, z) = (1, 1) m, the z step at t = 1 s, the y "
        "(east) step at t = 2 s", 8.0, _YZ, INDOORS, claims="yz"),
    "quad-sine": Scenario(
        "quad-sine", "paper 001 section 3.6.1: z_ref = 1 + 0.2 sin(2 t) from t = 2 s, landing at "
        "t = 18 s", 22.0,
        (QuadSegment(0.0, "idle"),
         QuadSegment(2.0, "position", height_m=HOVER_M, sine_amplitude_m=0.2, sine_omega_radps=2.0),
         QuadSegment(18.0, "land")), INDOORS, claims="sine"),
    "quad-velocity": Scenario(
        "quad-velocity", "paper 002 Fig. 7: take-off to a 1 m hover, then the -1.5 deg theta_r "
        "step (a 1 m/s step of u_r) at t = 5 s, on the IMU (and the barometer's height) alone",
        45.0,
        (QuadSegment(0.0, "idle"), QuadSegment(TAKE_OFF_S, "velocity", height_m=HOVER_M),
         QuadSegment(5.0, "velocity", height_m=HOVER_M, tilt_rad=(FIG7_THETA_REF_RAD, 0.0))),
        IMU_ALONE, claims="velocity", law="traditional"),
    "quad-gusts": Scenario(
        "quad-gusts", "the yz steps in light Dryden turbulence and a steady 3 m/s wind (from the "
        "south), held to t = 20 s", 20.0, _YZ,
        WorldSpec(altitude_m=0.0, wind_ned_mps=(3.0, 0.0, 0.0), turbulence="light"), claims="gusts"),
}
