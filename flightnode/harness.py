"""The in-process closed loop: the world (plant, noisy IMU) -> estimator -> law -> plant.

Any airframe's, on simulated time (for the wing 250 Hz control, 1 kHz physics): the same world
as the plant process (``sitl.world``) and the same flight controller as the flight node, from the
airframe's flight stack. The flying estimator feeds the law; another runs in shadow on the very
same IMU samples and commands (the wing: the baseline of eq. 27 beside the improved one of eq.
29), so that the two are compared on identical data.

For a stack that reads aiding sensors the harness samples them as the plant process does and
hands them over as the flight node does (:func:`aiding_of`): the barometer and magnetometer with
their own IMU sample, a fix (position source, power module) with the sample after the one it
follows, as it reaches the node over the link.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aircraft.registry import AirframeDescription
from aircraft.scenario import Scenario
from controller.flight_controller import AirData, Aiding
from sitl.faults import Fault
from sitl.sensors import ImuSpec
from sitl.world import SensorSample, World, WorldOptions

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunOptions:
    """What varies between runs of one scenario. The model errors change the plant only (the
    design stays the nominal one); ``faults`` are ``sitl.faults``'s."""

    observer: str | None = None      # the estimator kind; None: the stack's default
    seed: int = 0
    imu: ImuSpec = ImuSpec()
    accel_bias_mps2: tuple[float, float, float] | None = None   # None: drawn from the seed
    thrust_scale: float = 1.0        # plant propeller thrust = table x this (model error)
    physics_rate_hz: float = 1000.0
    law: str | None = None           # None: the scenario's, else the stack's default
    position_source: str | None = None   # None: the design's, else the scenario's, else the airframe's
    pitot: bool = False              # a pitot fitted (its air data reach the law)
    wind_ned_mps: tuple[float, float, float] | None = None   # None: the scenario's
    turbulence: str | None = None    # None: the scenario's
    accel_bias_offset_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)   # added to the seed's
    gyro_bias_offset_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    actuator_lag_scale: float = 1.0
    faults: tuple[Fault, ...] = ()

    def plant_errors(self) -> dict[str, Any]:
        """The WorldOptions fields of the plant's errors and faults."""
        return {name: getattr(self, name) for name in PLANT_ERRORS}


PLANT_ERRORS = ("thrust_scale", "accel_bias_offset_mps2", "gyro_bias_offset_radps", "mass_scale",
                "inertia_scale", "actuator_lag_scale", "faults")
"""The RunOptions that are the world's model errors and faults (``sitl.world.WorldOptions``)."""


@dataclass
class FlightLog:
    """One row per control tick; every column SI and absolute (the stack's ``log_columns``)."""

    columns: dict[str, np.ndarray]
    scenario: Scenario
    observer: str
    shadow: str
    sim_time_s: float
    wall_time_s: float
    imu_rate_hz: float
    law: str | None = None           # the law flown (the stack's name of it)
    events: list[dict] = field(default_factory=list)   # controller.health's, as dicts
    failsafe: str | None = None                         # why the failsafe engaged, if it did

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def write_csv(self, path: str) -> None:
        names = list(self.columns)
        data = np.column_stack([self.columns[c] for c in names])
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.7g")


def world_choices(stack: Any, design: Any, scenario: Scenario, options: RunOptions) -> dict[str, Any]:
    """What the run's world is besides the scenario's own: what its design needs of it (the
    wing's trim airspeed, a position source its estimators are designed for) and the run's
    position source; ValueError when the two disagree."""
    choices = {"position_source": options.position_source or scenario.world.position_source,
               **stack.world_choices(design)}
    if options.position_source not in (None, choices["position_source"]):
        raise ValueError(f"the design is made for position source {choices['position_source']!r}, "
                         f"the run asks {options.position_source!r}")
    return choices


def world_options(airframe: AirframeDescription, stack: Any, design: Any, scenario: Scenario,
                  options: RunOptions) -> WorldOptions:
    """The world of a run: the scenario's, at the design's IMU rate and with ``world_choices``."""
    w = scenario.world
    return WorldOptions(airframe=airframe.name, imu_rate_hz=stack.imu_rate_hz(design),
                        physics_rate_hz=options.physics_rate_hz,
                        wind_ned_mps=w.wind_ned_mps if options.wind_ned_mps is None else options.wind_ned_mps,
                        turbulence=w.turbulence if options.turbulence is None else options.turbulence,
                        seed=options.seed, initial_deviation=w.initial_deviation,
                        altitude_m=w.altitude_m, imu=options.imu,
                        accel_bias_mps2=options.accel_bias_mps2, pitot=options.pitot,
                        **options.plant_errors(),
                        **world_choices(stack, design, scenario, options))


def flight_report(stack: Any, design: Any, log: FlightLog, transport: str, pitot: bool) -> dict:
    """What ``fly --json`` prints of a flight (and a campaign keeps): the stack's evaluation, the
    design, the transport, the law, the pitot, and what the node detected (``controller.health``;
    no keys when it detected nothing)."""
    report = stack.evaluate(log, design)
    report["design"] = stack.design_label(design)
    report["transport"] = transport
    report["law"] = log.law
    report["pitot"] = pitot
    if log.events or log.failsafe:
        report["events"] = log.events
        report["failsafe"] = log.failsafe
    return report


def aiding_of(time_usec: int, sample: SensorSample, fixes: SensorSample | None) -> Aiding:
    """The aiding a flight node has with the IMU sample at ``time_usec``: the barometer and
    magnetometer of its own ``sample``, the fixes of the tick before (``fixes``: they follow that
    tick's HIL_SENSOR over the link, so the node reads them before this one)."""
    baro = sample.baro
    return Aiding(time_usec, None if baro is None else baro[1], sample.mag,
                  *((None, None, None) if fixes is None else (fixes.gps, fixes.mocap, fixes.battery)))


def fly_inprocess(airframe: AirframeDescription, design: Any, scenario: Scenario,
                  options: RunOptions = RunOptions(),
                  progress: Callable[[float, float], None] | None = None) -> FlightLog:
    """Fly ``scenario`` in one process; returns the log of every control tick."""
    stack = airframe.load_stack()
    if not stack.design_matches(airframe, design):
        raise ValueError(f"the design is not one of the {airframe.name}")
    imu_rate = stack.imu_rate_hz(design)
    world = World(world_options(airframe, stack, design, scenario, options), airframe,
                  start=stack.start_point(design))
    plant = world.plant
    observer = options.observer or stack.estimators[0]
    law = stack.law_for(scenario, options.law)
    fc = stack.supervised(stack.controller(design, observer, law), design)
    shadow = stack.shadow(design, observer)   # may be None: the stack's log_row then gets None
    schedule = stack.schedule(design, scenario)
    log_row = stack.log_row
    aided = bool(stack.sensors)
    sampled = aided or world.options.pitot
    fixes = None
    aiding = None
    n = int(round(scenario.duration_s * imu_rate))
    rows = np.empty((n, len(stack.log_columns)))
    wall0 = time.perf_counter()
    next_ref = schedule(0.0)
    for k in range(n):
        t = k / imu_rate
        ref = next_ref   # computed last tick, for this tick's time
        fc.set_reference(ref)
        truth = plant.truth()
        accel, gyro = world.imu_sample()
        if sampled:
            sample = world.slow_sensors()
            if aided:
                aiding = aiding_of(world.time_usec, sample, fixes)
                fixes = sample
            if sample.diff_pressure_hpa is not None:   # a pitot's, with this tick's barometer
                fc.air_data(AirData(sample.diff_pressure_hpa, sample.baro[0], sample.baro[2]))
        est = fc.estimate  # the estimate the law uses at this tick
        sh = shadow.estimate() if shadow is not None else None
        try:
            next_ref = schedule((k + 1) / imu_rate)
            rejected = fc.rejected_samples
            if world.faults is not None and world.imu_dropped():   # no sample: as the node
                cmd = fc.missed_sample(t)
                cmd = cmd if cmd is not None else fc.law.hold_command()
            else:
                cmd = fc.step(accel, gyro, next_ref, aiding, t)
            used = fc.rejected_samples == rejected
        except FloatingPointError as exc:
            rows = rows[:k]
            log.warning("the flight controller failed at t = %.2f s: %s", t, exc)
            break
        if shadow is not None and used:   # on the samples the flying one used, as the node's
            shadow.update(accel, gyro, cmd, t, aiding)
        rows[k] = log_row(t, fc.reference, truth, est, sh, cmd, accel, gyro)   # the flown one
        world.apply(cmd.actuators)
        world.advance()
        if not math.isfinite(truth.airspeed_mps):
            rows = rows[:k + 1]
            log.warning("the simulation became non-finite at t = %.2f s", t)
            break
        if progress is not None and k % int(imu_rate * 5) == 0:
            progress(t, scenario.duration_s)
    wall = time.perf_counter() - wall0
    columns = {c: rows[:, i] for i, c in enumerate(stack.log_columns)}
    return FlightLog(columns=columns, scenario=scenario, observer=observer,
                     shadow=shadow.kind if shadow is not None else "none",
                     sim_time_s=len(rows) / imu_rate, wall_time_s=wall, imu_rate_hz=imu_rate, law=law,
                     events=[e.as_dict() for e in fc.events], failsafe=fc.failsafe)
