"""Reference schedules of the flight scenarios, on simulated time (shared by every driver).

Each scenario gives R(t) = (u, phi, gamma) as absolute values, the initial deviation of the
true state from trim, the atmosphere, and its duration. The plant applies the initial state
and the atmosphere; the controller follows ``reference`` on simulated time.
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.law import Reference


@dataclass(frozen=True)
class Segment:
    """From ``start_s`` on, fly these deviations from trim (du m/s, phi rad, gamma rad)."""

    start_s: float
    du_mps: float
    phi_rad: float
    gamma_rad: float


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration_s: float
    segments: tuple[Segment, ...]
    initial_deviation: tuple[float, ...] = (0.0,) * 8   # true X0 - trim, paper eq. 31 order
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str = "none"
    gamma_held_at_limit: bool = False   # the reference asks more than the airframe can fly
    altitude_m: float = 100.0           # above the ground at the start

    def segment_at(self, t_s: float) -> Segment:
        seg = self.segments[0]
        for s in self.segments:
            if t_s >= s.start_s:
                seg = s
        return seg

    def reference(self, t_s: float, trim_u_mps: float) -> Reference:
        s = self.segment_at(t_s)
        return Reference(trim_u_mps + s.du_mps, s.phi_rad, s.gamma_rad)


# A climb the wing holds at 15 m/s with thrust to spare (the climb limit there is ~0.11 rad).
FEASIBLE_CLIMB_RAD = 0.06

# Each segment long enough for its output to settle: the bank is ramped at 0.1 rad/s and the
# roll channel is slow (right-half-plane zero, see controller.law).
_STEPS = (
    Segment(0.0, 0.0, 0.0, 0.0),
    Segment(3.0, 5.0, 0.0, 0.0),
    Segment(18.0, 5.0, -0.5, 0.0),
    Segment(43.0, 5.0, 0.0, 0.0),
    Segment(68.0, 0.0, 0.0, 0.0),
    Segment(83.0, 0.0, 0.0, FEASIBLE_CLIMB_RAD),
    Segment(103.0, 0.0, 0.0, 0.0),
)
STEPS_DURATION_S = 118.0

SCENARIOS: dict[str, Scenario] = {
    "level": Scenario("level", "hold the design references (level flight at the trim airspeed)",
                      20.0, (Segment(0.0, 0.0, 0.0, 0.0),)),
    "paper": Scenario(
        "paper", "paper 000 section 5: X0 of eq. 31, X^0 = 0 (eq. 32), R = (5, -0.5, 0.5) of eq. 30",
        40.0, (Segment(0.0, 5.0, -0.5, 0.5),),
        initial_deviation=(1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.5, 0.0), gamma_held_at_limit=True),
    "steps": Scenario("steps", "u +5 m/s, phi -0.5 rad, a feasible climb, and back",
                      STEPS_DURATION_S, _STEPS),
    # The law holds a climb slope relative to the air, so the wing rises and sinks with the air
    # mass: sigma_w sqrt(2 t L_w / V), 55-100 m RMS over the run in moderate turbulence. It
    # starts high enough not to meet the ground.
    "gusts": Scenario("gusts", "level flight and the steps in moderate Dryden turbulence and a "
                      "steady 5 m/s wind", STEPS_DURATION_S, _STEPS, wind_ned_mps=(5.0, 0.0, 0.0),
                      turbulence="moderate", altitude_m=300.0),
}
