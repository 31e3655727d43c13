"""The flight computer's loop: an estimator and a law, one call per IMU sample.

The same object runs in the in-process harness and in the MAVLink flight node: it sees only its
sensors (each IMU sample: specific force, body rates; with it, for the airframes whose stacks read
them, the :class:`Aiding` measurements: barometer, magnetometer, a position source's fix, the
battery's voltage) and its own past commands, never simulator truth. Any airframe's pieces fit
(its flight stack builds them, ``controller.stack``):

* the estimator: ``update(accel, gyro, command, aiding) -> estimate`` with the sample, the
  command applied while it was measured and what came with the sample (None for a stack that
  reads no aiding sensor), ``estimate()``;
* the law: ``command(estimate, reference)`` (a fresh command for this period, changing nothing),
  ``advance_and_command(estimate, reference)`` (its states over the period just measured, then
  the next command), ``hold_command()`` (what to fly while the estimator converges) and
  ``hold_reference()``; a command is a tuple whose first items are the actuators in the
  airframe's channel order, physical units;
* ``divergence(estimate) -> str | None``: why an estimate is no longer an aircraft's state.

A law may also take air data (``air_data(sample)``: a pitot's differential pressure with the
static pressure and temperature, :class:`AirData`); it is handed each sample received before
the update that computes the next command. A law without it ignores them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from controller.health import FAILSAFE, NO_REACTION, USE, FlightEvent, ImuHealth, Verdict
from link.hil import BatteryReading, GpsFix, MocapFix

log = logging.getLogger(__name__)

AIDING_SENSORS = frozenset({"baro", "mag", "gps", "mocap", "battery"})
"""The sensors besides the IMU a stack's estimators may read (``FlightStack.sensors``)."""


class Aiding(NamedTuple):
    """What an estimator gets with an IMU sample besides it, SI, each None when it did not come:
    the sample's own time, the barometer's pressure altitude (m, ISA) and the magnetometer's
    field (body, gauss) of the sample itself, and the position source's and the power module's
    latest fix since the last sample (each carries the time it was measured at: the tick it
    follows)."""

    time_usec: int
    pressure_altitude_m: float | None = None
    mag_gauss: tuple[float, float, float] | None = None
    gps: GpsFix | None = None
    mocap: MocapFix | None = None
    battery: BatteryReading | None = None


class AirData(NamedTuple):
    """A HIL_SENSOR's air data: differential pressure (pitot), static pressure (hPa) and
    temperature (deg C)."""

    diff_pressure_hpa: float
    abs_pressure_hpa: float
    temperature_degc: float


class ShadowObserver:
    """Another estimator on the flying one's samples and commands, for comparison only.

    Nothing flies on it, so when it diverges it is not stopped but left: logged once, and its
    estimate is ``nan_estimate`` from then on.
    """

    def __init__(self, estimator: Any, kind: str, divergence: Callable[[Any], str | None],
                 nan_estimate: Any) -> None:
        self.observer = estimator
        self.kind = kind
        self.alive = True
        self._divergence = divergence
        self._nan = nan_estimate

    def estimate(self) -> Any:
        return self.observer.estimate() if self.alive else self._nan

    def update(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float], cmd: Any,
               t_s: float, aiding: Aiding | None = None) -> None:
        if not self.alive:
            return
        if self._divergence(self.observer.update(accel_mps2, gyro_radps, cmd, aiding)) is not None:
            self.alive = False
            log.warning("the shadow %s observer diverged at t = %.3f s", self.kind, t_s)


class FlightController:
    """An estimator feeding a law, with a warm-up, sample checks and the next command computed
    ahead.

    The warm-up (``warm_up_ticks``): the estimator starts from its own initial guess while the
    aircraft may be far from it (paper 000 eq. 31: a 0.5 rad bank). Feeding the law with the
    estimate before it has converged makes it act on a wrong state, and with the wrong attitude
    the error grows instead of shrinking. So for the first samples the controller flies the
    law's hold command while the estimator converges, as an autopilot aligns its estimator
    before it engages.
    """

    def __init__(self, estimator: Any, law: Any, warm_up_ticks: int,
                 divergence: Callable[[Any], str | None]) -> None:
        self.observer = estimator
        self.law = law
        self.reference = law.hold_reference()
        self.estimate = estimator.estimate()
        self.last_command: Any = None
        self.rejected_samples = 0
        self._divergence = divergence
        self._pending: tuple[tuple, tuple, Any] | None = None
        self._ahead: tuple[Any, Any] | None = None   # next period's command, for its reference
        self._warm_up_ticks = warm_up_ticks
        self._ticks = 0
        self._hold_command = law.hold_command()
        self._air_data: Callable[[AirData], None] | None = getattr(law, "air_data", None)
        # the checks of controller.health, attached by the driver (``supervise``)
        self.events: list[FlightEvent] = []
        self.failsafe: str | None = None
        self._health: ImuHealth | None = None
        self._monitor: Any = None
        self._override: Any = None
        self._t_s = 0.0

    def supervise(self, health: ImuHealth | None, monitor: Any = None) -> None:
        """Check each sample with ``health`` and each estimate with the airframe's ``monitor``
        (``monitor.check(t_s, estimate, command, reference) -> controller.health.Reaction``)
        from now on; their events go to ``events``."""
        self._health = health
        if health is not None:
            health.events = self.events
        self._monitor = monitor

    def _fail_safe(self, why: str) -> Any:
        """From now on the law's hold command, the estimator left (``controller.health``)."""
        self.failsafe = why
        self.rejected_samples += 1
        self._pending = None
        self._ahead = None
        self.last_command = self._hold_command
        return self._hold_command

    def _refuse(self, verdict: Verdict) -> Any:
        if verdict.action == FAILSAFE:
            return self._fail_safe(verdict.why)
        self.rejected_samples += 1
        if self.last_command is None:
            raise ValueError(f"first IMU sample is not usable ({verdict.why})")
        self._pending = None
        return self.last_command

    def missed_sample(self, t_s: float | None = None) -> Any:
        """No IMU sample this period (the HIL_SENSOR carried none): the last command is held, or
        the failsafe's when the IMU has been lost for too long; None before any command."""
        if self.failsafe is not None:
            return self.last_command
        self._pending = None
        if self._health is not None:
            self._t_s = t_s = self._health.time_s(t_s)
            if self._health.missing(t_s).action == FAILSAFE:
                return self._fail_safe("IMU lost")
        return self.last_command
    @property
    def engaged(self) -> bool:
        """False during the estimator's warm-up, when the hold command is flown."""
        return self._ticks >= self._warm_up_ticks

    def set_reference(self, ref: Any) -> None:
        self.reference = ref if self._override is None else self._override

    def air_data(self, sample: AirData) -> None:
        """An air-data sample for the law (if it takes them), used by the next update."""
        if self._air_data is not None:
            self._air_data(sample)

    def step(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float],
             next_reference: Any = None, aiding: Aiding | None = None, t_s: float | None = None) -> Any:
        """Command for the coming period from the estimate, then the estimator's update."""
        cmd = self.command(accel_mps2, gyro_radps, t_s)
        self.update(next_reference, aiding)
        return cmd

    def command(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float],
                t_s: float | None = None) -> Any:
        """The law's command for the coming period, from the estimate of the previous update.

        The law needs the estimate and the reference, not this sample, so :meth:`update`
        computes it ahead, while the plant integrates, and this only checks the sample and
        hands it over (or computes it, when the reference is not the one it was computed for).
        The estimator's update with this sample waits for :meth:`update`. A sample with a
        non-finite value is not used: the last command is kept (and counted), so that one
        corrupt sample cannot poison the estimator's state.
        """
        if self.failsafe is not None:
            return self.last_command
        a0, a1, a2 = accel_mps2
        g0, g1, g2 = gyro_radps
        health = self._health
        if health is not None:   # controller.health's checks (the finite one among them)
            self._t_s = t_s = health.time_s(t_s)
            verdict = health.check(t_s, (a0, a1, a2, g0, g1, g2))
            if verdict.action is not USE:
                return self._refuse(verdict)
        # one test for the six: a NaN or an infinity makes the sum non-finite (so would values
        # near 1e308, no measurement either)
        elif not math.isfinite(a0 + a1 + a2 + g0 + g1 + g2):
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

    def _law_command(self, ref: Any) -> Any:
        return self.law.command(self.estimate, ref) if self.engaged else self._hold_command

    def update(self, next_reference: Any = None, aiding: Aiding | None = None) -> None:
        """The estimator's update with the sample and command of the last :meth:`command` and
        the ``aiding`` that came with that sample, then the command of the next period for
        ``next_reference`` (default: the current one). A sample that was not used (not finite)
        leaves the aiding unread: its fixes are lost with it."""
        if self._pending is None:
            return
        accel, gyro, cmd = self._pending
        self._pending = None
        self.estimate = estimate = self.observer.update(accel, gyro, cmd, aiding)
        why = self._divergence(estimate)
        if why is not None:
            raise FloatingPointError(f"observer diverged ({why})")
        if self._override is not None:
            next_reference = self._override
        ref = self.reference if next_reference is None else next_reference
        if self._monitor is not None and self.engaged:
            reaction = self._monitor.check(self._t_s, estimate, cmd, ref)
            if reaction is not NO_REACTION:
                self._react(reaction)
                if self.failsafe is not None:
                    return
                if self._override is not None:
                    ref = self.reference = self._override
        # the law's states over the period just measured, then the next command (during the
        # warm-up the law has given no command, so it has nothing to advance)
        ahead = self.law.advance_and_command(estimate, ref) if self.engaged else self._hold_command
        self._ahead = (ref, ahead)

    def _react(self, reaction: Any) -> None:
        """An airframe monitor's reaction: its events, a reference to fly from now on, or the
        failsafe."""
        for e in reaction.events:
            self.events.append(e)
            log.warning("t = %.3f s: %s", e.t_s, e.text)
        if reaction.failsafe is not None:
            self._fail_safe(reaction.failsafe)
        elif reaction.reference is not None:
            self._override = reaction.reference

    # --- another source of commands (the ground-station link's modes, controller.gcs) --------
    def applied(self, cmd: Any) -> None:
        """The command applied this period instead of the law's (the sticks in a manual mode,
        the failsafe actuators when disarmed): the estimator's update takes it, since it
        predicts from what the actuators did. Called between :meth:`command` and
        :meth:`update`."""
        if self._pending is not None:
            accel, gyro, _ = self._pending
            self._pending = (accel, gyro, cmd)
        self.last_command = cmd

    def discard_ahead(self) -> None:
        """Forget the command computed ahead (the law's states were restarted since)."""
        self._ahead = None

    def carry_on_from(self, other: FlightController, ahead: Any) -> None:
        """Take over from ``other`` at a tick boundary (after its :meth:`update`): its
        reference, estimate, counts and warm-up, with ``ahead`` (this controller's law's
        command for the same estimate and reference) as the next period's command. The
        estimator's and the law's own states are the flight stack's to carry over first."""
        self.reference = other.reference
        self.estimate = other.estimate
        self.last_command = other.last_command
        self.rejected_samples = other.rejected_samples
        self._ticks = other._ticks
        self._pending = None
        self._ahead = (self.reference, ahead)

    @property
    def command_ahead(self) -> Any:
        """The command computed ahead for the next period (None: none yet)."""
        return None if self._ahead is None else self._ahead[1]
