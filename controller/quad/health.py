"""The quadrotor's monitor of its own flight: its battery and its motors.

* **fail safe to a landing**: the battery's voltage (the power module's, as the estimator
  filters it) below ``LOW_BATTERY_V`` for ``LOW_BATTERY_S`` in the air: the quadrotor lands where
  it is (PX4's low-battery failsafe: a 1S LiPo under load below 3.3 V has little left), and
  flies that landing whatever its scenario asks from then on;
* **degrade**: a motor whose duty stays ``WEAK_MOTOR_DUTY`` above the four's mean (an average over
  ``WEAK_MOTOR_S``) in the air: a rotor that gives less thrust than its model (the law asks more
  of it to hold the attitude); a motor at full duty for ``FULL_DUTY_S``: a rotor that cannot give
  the thrust asked. Each said once; the flight goes on with the mixer's limits.

Its limits are above what the fault-free flights reach (docs/faults.md).
"""

from __future__ import annotations

from typing import Any

from controller.health import CRITICAL, NO_REACTION, WARNING, FlightEvent, Reaction
from controller.quad.law import PositionReference, QuadReference

LOW_BATTERY_V = 3.3
LOW_BATTERY_S = 1.0      # a take-off at full duty sags the cell below 3.3 V for 0.26 s at most
FULL_DUTY_S = 1.0        # the fault-free flights: 0.2 s at most
WEAK_MOTOR_DUTY = 0.02   # the fault-free flights: 0.011 at most (quad-gusts); a 15 % loss: 0.024
WEAK_MOTOR_S = 2.0


class QuadMonitor:
    def __init__(self, design: Any) -> None:
        rate = design.options.imu_rate_hz
        self._low_samples = int(round(LOW_BATTERY_S * rate))
        self._full_samples = int(round(FULL_DUTY_S * rate))
        self._low = 0
        self._full = [0, 0, 0, 0]
        self._deviation = [0.0, 0.0, 0.0, 0.0]   # each duty less the mean, filtered
        self._gain = 1.0 / (WEAK_MOTOR_S * rate)
        self._airborne = 0
        self._settle_samples = int(round(WEAK_MOTOR_S * rate))
        self._landing = False
        self._said: set[int] = set()

    def check(self, t_s: float, est: Any, cmd: Any, ref: Any) -> Reaction:
        if ref.mode == "idle" or cmd.collective_n <= 0.0:
            self._airborne = 0
            return NO_REACTION
        events = []
        duties = cmd.duty
        mean = 0.25 * (duties[0] + duties[1] + duties[2] + duties[3])
        deviation, gain = self._deviation, self._gain
        for n in range(4):
            deviation[n] += gain * (duties[n] - mean - deviation[n])
        self._airborne += 1
        if self._airborne > 2 * self._settle_samples and ref.mode != "land":
            n = max(range(4), key=deviation.__getitem__)
            if deviation[n] > WEAK_MOTOR_DUTY and -1 - n not in self._said:
                self._said.add(-1 - n)
                events.append(FlightEvent(t_s, WARNING, f"motor {n + 1} weak: duty +{deviation[n]:.3f}"))
        for n, duty in enumerate(duties):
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
