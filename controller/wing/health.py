"""The wing's monitor of its own flight: what its commands and estimates show of a fault.

It degrades, never fails safe: each finding is said once (a STATUSTEXT-worthy event) and the
flight goes on, since the law's own limits already act on what it finds (a climb limited by the
thrust there is, the elevons at their travel). What it watches (``controller.health``):

* the motor at the battery's full voltage for ``FULL_POWER_S``: a thrust that falls short of
  the law's demand (a propeller, motor or battery that gives less than its model);
* the observer's p or q gyro-bias estimate beyond ``GYRO_BIAS_RADPS``: a gyro whose bias
  stepped (the observer takes it as a bias: the estimate holds);
* the bank estimate ``BANK_ERROR_RAD`` off its reference for ``BANK_ERROR_S``: a law that cannot
  roll the wing (an elevon stuck or slow).

Its limits were set above what the pinned flights and the robustness campaigns' fault-free
runs reach (docs/faults.md).
"""

from __future__ import annotations

import math
from typing import Any

from controller.health import NO_REACTION, WARNING, FlightEvent, Reaction

FULL_POWER_S = 3.0
GYRO_BIAS_RADPS = math.radians(1.0)
BANK_ERROR_RAD = math.radians(25.0)
BANK_ERROR_S = 10.0


class WingMonitor:
    def __init__(self, design: Any) -> None:
        rate = design.options.imu_rate_hz
        self._full_limit_v = 0.995 * design.params.battery_voltage_v
        self._full_samples = int(round(FULL_POWER_S * rate))
        self._bank_samples = int(round(BANK_ERROR_S * rate))
        self._full = self._bank = 0
        self._said: set[str] = set()

    def _once(self, kind: str, t_s: float, text: str) -> Reaction:
        if kind in self._said:
            return NO_REACTION
        self._said.add(kind)
        return Reaction((FlightEvent(t_s, WARNING, text),))

    def check(self, t_s: float, est: Any, cmd: Any, ref: Any) -> Reaction:
        self._full = self._full + 1 if cmd.voltage_v >= self._full_limit_v else 0
        if self._full == self._full_samples:
            return self._once("power", t_s, f"motor at full power {FULL_POWER_S:g}s: thrust low")
        b = est.gyro_bias_radps
        if abs(b[0]) > GYRO_BIAS_RADPS or abs(b[1]) > GYRO_BIAS_RADPS:
            worst = max(abs(b[0]), abs(b[1]))
            return self._once("bias", t_s, f"gyro bias estimate {math.degrees(worst):.1f}deg/s")
        self._bank = self._bank + 1 if abs(est.phi_rad - ref.phi_rad) > BANK_ERROR_RAD else 0
        if self._bank == self._bank_samples:
            return self._once("bank", t_s, f"bank off by >{math.degrees(BANK_ERROR_RAD):.0f}deg "
                                           f"{BANK_ERROR_S:g}s: roll degraded")
        return NO_REACTION
