"""The quadrotor's monitor of its own flight: its battery and its motors.

* **fail safe to a landing**: the battery's voltage (the power module's, as the estimator
  filters it) below ``LOW_BATTERY_V`` for ``LOW_BATTERY_S`` in the air: the quadrotor lands where
  it is (PX4's low-battery failsafe: a 1S LiPo under load below 3.3 V has little left), and
  flies that landing whatever its scenario asks from then on;
* **degrade**: a motor at full duty for ``FULL_DUTY_S``: a rotor that cannot give the thrust
  asked (a motor or propeller losing thrust, a sagging battery); said once, the flight goes on
  with the mixer's limits.

Its limits are above what the fault-free flights reach (docs/faults.md).
"""

from __future__ import annotations

from typing import Any

from controller.health import CRITICAL, NO_REACTION, WARNING, FlightEvent, Reaction
from controller.quad.law import PositionReference, QuadReference

LOW_BATTERY_V = 3.3
LOW_BATTERY_S = 0.5
FULL_DUTY_S = 1.0


class QuadMonitor:
    def __init__(self, design: Any) -> None:
        rate = design.options.imu_rate_hz
        self._low_samples = int(round(LOW_BATTERY_S * rate))
        self._full_samples = int(round(FULL_DUTY_S * rate))
        self._low = 0
        self._full = [0, 0, 0, 0]
        self._landing = False
        self._said: set[int] = set()

    def check(self, t_s: float, est: Any, cmd: Any, ref: Any) -> Reaction:
        if ref.mode == "idle":
            return NO_REACTION
        events = []
        for n, duty in enumerate(cmd.duty):
            self._full[n] = self._full[n] + 1 if duty >= 0.999 else 0
            if self._full[n] == self._full_samples and n not in self._said:
                self._said.add(n)
                events.append(FlightEvent(t_s, WARNING, f"motor {n + 1} at full duty {FULL_DUTY_S:g}s: thrust low"))
        self._low = self._low + 1 if est.battery_v < LOW_BATTERY_V else 0
        if self._low >= self._low_samples and not self._landing:
            self._landing = True
            nav = est.nav
            events.append(FlightEvent(t_s, CRITICAL, f"battery {est.battery_v:.2f}V: landing"))
            return Reaction(tuple(events), reference=QuadReference(
                "land", PositionReference(nav.north_m, nav.east_m, 0.0, nav.psi_rad)))
        return Reaction(tuple(events)) if events else NO_REACTION
