"""The flight node's brain: observer + u/phi/gamma law, one call per IMU sample.

The same object runs in the in-process harness and in the MAVLink flight node: it sees only
IMU samples (specific force, body rates) and its own past commands, never simulator truth.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

from controller.design import Design
from controller.law import Command, Reference, UPhiGammaLaw
from observer.luenberger import NAN_ESTIMATE, LuenbergerObserver, StateEstimate
from observer.model import KINDS

log = logging.getLogger(__name__)


# Beyond these the estimate is no longer an aircraft's state: the observer has diverged.
MAX_AIRSPEED_MPS = 150.0
MAX_RATE_RADPS = 30.0

def diverged(x: Sequence[float]) -> bool:
    """Whether an observer's state ``x`` (u, v, w, p, q, r, phi, theta, ...: a
    :class:`StateEstimate` will do) has left the envelope (NaN fails every comparison, so it
    counts as out)."""
    u, v, w, p, q, r, phi, theta = x[:8]
    a, o = MAX_AIRSPEED_MPS, MAX_RATE_RADPS
    inside = (abs(u) < a and abs(v) < a and abs(w) < a and abs(p) < o and abs(q) < o
              and abs(r) < o and abs(phi) < 1e6 and abs(theta) < 1e6)
    return not inside


# The warm-up (DesignOptions.acquisition_s): the observer starts from the trim (paper eq. 32:
# X^0 = 0) while the aircraft may be far from it (eq. 31: a 0.5 rad bank). Feeding the law with
# the estimate before it has converged makes it act on a wrong state, and with the wrong
# attitude the error grows instead of shrinking. So for the first seconds the controller holds
# the trim commands while the observer converges with its fast acquisition gain (paper: under
# 1 s), as an autopilot aligns its estimator before it engages; the observer then changes to its
# cruise gain.


def acquisition_updates(design: Design) -> int:
    """IMU samples of the warm-up, when the observer uses its acquisition gain."""
    return int(round(design.options.acquisition_s * design.options.imu_rate_hz))


def design_observer(design: Design, kind: str) -> LuenbergerObserver:
    """An observer of ``kind`` (baseline or improved) on the design's schedule, starting at the
    nominal trim, with the acquisition gain for the warm-up and then the design's cruise gain."""
    return LuenbergerObserver(design.airspeeds_mps, [p.observer for p in design.points], kind,
                              design.propeller, design.airframe.motor,
                              1.0 / design.options.imu_rate_hz, design.design_index,
                              acquisition_updates=acquisition_updates(design),
                              cruise_gain=design.options.observer_gain == "kalman")


def shadow_kind(kind: str) -> str:
    """The other observer kind, run in shadow to compare the two on the same samples."""
    return next(k for k in KINDS if k != kind)


class ShadowObserver:
    """The other observer kind on the flying one's samples and commands, for comparison only.

    Nothing flies on it, so when it diverges it is not stopped but left: logged once, and its
    estimate is NaN from then on.
    """

    def __init__(self, design: Design, flying_kind: str) -> None:
        self.observer = design_observer(design, shadow_kind(flying_kind))
        self.kind = self.observer.kind
        self.alive = True

    def estimate(self) -> StateEstimate:
        return self.observer.estimate() if self.alive else NAN_ESTIMATE

    def update(self, accel_mps2, gyro_radps, cmd: Command, t_s: float) -> None:
        if not self.alive:
            return
        est = self.observer.update(accel_mps2, gyro_radps, cmd.elevator_rad, cmd.aileron_rad,
                                   cmd.thrust_cmd_n, cmd.voltage_v)
        if diverged(est):
            self.alive = False
            log.warning("the shadow %s observer diverged at t = %.3f s", self.kind, t_s)


class FlightController:
    """Observer (baseline eq. 27 or improved eq. 29) feeding the law of eq. 17-25."""

    def __init__(self, design: Design, observer: str = "improved", integral: bool = True) -> None:
        self.design = design
        self.dt_s = 1.0 / design.options.imu_rate_hz
        self.observer = design_observer(design, observer)
        self.law = UPhiGammaLaw(design, self.dt_s, integral=integral)
        trim = design.nominal.model.trim
        self.reference = Reference(trim.u_mps, 0.0, 0.0)
        self.estimate: StateEstimate = self.observer.estimate()
        self.last_command: Command | None = None
        self.rejected_samples = 0
        self._pending: tuple[tuple, tuple, Command] | None = None
        self._ahead: tuple[Reference, Command] | None = None   # next period's, for its reference
        self._warm_up_ticks = acquisition_updates(design)
        self._ticks = 0
        trim_left = trim.elevator_rad - trim.aileron_rad
        trim_right = trim.elevator_rad + trim.aileron_rad
        self._trim_command = Command(
            delta_left_rad=trim_left, delta_right_rad=trim_right, voltage_v=trim.voltage_v,
            elevator_rad=trim.elevator_rad, aileron_rad=trim.aileron_rad,
            thrust_cmd_n=trim.thrust_n, gamma_ref_rad=0.0, gamma_limit_rad=math.inf,
            gamma_clipped=False, saturated=False)

    @property
    def engaged(self) -> bool:
        """False during the observer's warm-up, when the trim commands are held."""
        return self._ticks >= self._warm_up_ticks

    def set_reference(self, ref: Reference) -> None:
        self.reference = ref

    def step(self, accel_mps2, gyro_radps, next_reference: Reference | None = None) -> Command:
        """Command for the coming period from the estimate, then the observer update."""
        cmd = self.command(accel_mps2, gyro_radps)
        self.update(next_reference)
        return cmd

    def command(self, accel_mps2, gyro_radps) -> Command:
        """The law's command for the coming period, from the estimate of the previous update.

        The law needs the estimate and the reference, not this sample, so :meth:`update`
        computes it ahead, while the plant integrates, and this only checks the sample and
        hands it over (or computes it, when the reference is not the one it was computed for).
        The observer's update with this sample waits for :meth:`update`. A sample with a
        non-finite value is not used: the last command is kept (and counted), so that one
        corrupt sample cannot poison the observer state.
        """
        a0, a1, a2 = accel_mps2
        g0, g1, g2 = gyro_radps
        # one test for the six: a NaN or an infinity makes the sum non-finite (so would values
        # near 1e308, no measurement either)
        if not math.isfinite(a0 + a1 + a2 + g0 + g1 + g2):
            self.rejected_samples += 1
            if self.last_command is None:
                raise ValueError("first IMU sample is not finite")
            self._pending = None
            return self.last_command
        ahead = self._ahead
        ref = self.reference
        cmd = ahead[1] if ahead is not None and (ahead[0] is ref or ahead[0] == ref) else self._law_command(ref)
        self._ahead = None
        self._ticks += 1
        self._pending = ((a0, a1, a2), (g0, g1, g2), cmd)   # the values checked, not the caller's objects
        self.last_command = cmd
        return cmd

    def _law_command(self, ref: Reference) -> Command:
        return self.law.command(self.estimate, ref) if self.engaged else self._trim_command

    def update(self, next_reference: Reference | None = None) -> None:
        """The observer's update with the sample and command of the last :meth:`command`, then
        the command of the next period for ``next_reference`` (default: the current one)."""
        if self._pending is None:
            return
        accel, gyro, cmd = self._pending
        self._pending = None
        self.estimate = self.observer.update(accel, gyro, cmd.elevator_rad, cmd.aileron_rad,
                                             cmd.thrust_cmd_n, cmd.voltage_v)
        if diverged(self.estimate):
            x = self.observer.x
            raise FloatingPointError(f"observer diverged (estimate u, v, w = {x[:3].round(1).tolist()} "
                                     f"m/s, p, q, r = {x[3:6].round(1).tolist()} rad/s)")
        ref = self.reference if next_reference is None else next_reference
        # the law's integrators over the period just measured, then the next command (during
        # the warm-up the law has given no command, so it has nothing to advance)
        ahead = self.law.advance_and_command(self.estimate, ref) if self.engaged else self._trim_command
        self._ahead = (ref, ahead)
