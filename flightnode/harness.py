"""The in-process closed loop: JSBSim plant -> noisy IMU -> observer -> law -> plant.

250 Hz control, 1 kHz physics, all on simulated time. The flying observer feeds the law; the
other observer runs in shadow on the very same IMU samples and commands, so the baseline
(eq. 27) and the improved (eq. 29) observer are compared on identical data.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from aircraft.plant import WingPlant
from controller.design import Design
from controller.flight_controller import FlightController, ShadowObserver
from controller.scenarios import Scenario
from sitl.sensors import ImuModel, ImuSpec

log = logging.getLogger(__name__)

TRUTH_COLUMNS = ("u", "v", "w", "p", "q", "r", "phi", "theta")
CSV_COLUMNS = (
    ("t_s", "u_ref", "phi_ref", "gamma_ref") + TRUTH_COLUMNS + ("gamma",)
    + tuple(f"{c}_est" for c in TRUTH_COLUMNS)
    + ("airspeed_mps", "alpha_rad", "altitude_m", "delta_left_rad", "delta_right_rad",
       "voltage_v", "omega_radps", "gamma_flown", "gamma_limit", "gamma_clipped",
       "u_est_shadow", "phi_est_shadow", "theta_est_shadow", "w_est_shadow", "gamma_est",
       "accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
)


@dataclass(frozen=True)
class RunOptions:
    """What varies between runs of one scenario."""

    observer: str = "improved"
    seed: int = 0
    imu: ImuSpec = ImuSpec()
    accel_bias_mps2: tuple[float, float, float] | None = None   # None: drawn from the seed
    thrust_scale: float = 1.0        # plant propeller thrust = table x this (model error)
    physics_rate_hz: float = 1000.0


@dataclass
class FlightLog:
    """One row per control tick; every column SI and absolute (see CSV_COLUMNS)."""

    columns: dict[str, np.ndarray]
    scenario: Scenario
    observer: str
    shadow: str
    sim_time_s: float
    wall_time_s: float

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def write_csv(self, path: str) -> None:
        data = np.column_stack([self.columns[c] for c in CSV_COLUMNS])
        np.savetxt(path, data, delimiter=",", header=",".join(CSV_COLUMNS), comments="", fmt="%.7g")


def initial_condition(design: Design, scenario: Scenario):
    """The trim condition moved by the scenario's X0 (paper eq. 31)."""
    c = design.nominal.model.trim.condition()
    d = scenario.initial_deviation
    return replace(c, u_mps=c.u_mps + d[0], v_mps=c.v_mps + d[1], w_mps=c.w_mps + d[2],
                   p_radps=c.p_radps + d[3], q_radps=c.q_radps + d[4], r_radps=c.r_radps + d[5],
                   phi_rad=c.phi_rad + d[6], theta_rad=c.theta_rad + d[7],
                   altitude_m=scenario.altitude_m)


def fly_inprocess(design: Design, scenario: Scenario, options: RunOptions = RunOptions(),
                  progress=None) -> FlightLog:
    """Fly ``scenario`` in one process; returns the log of every control tick."""
    imu_rate = design.options.imu_rate_hz
    steps = int(round(options.physics_rate_hz / imu_rate))
    if steps < 1 or abs(steps * imu_rate - options.physics_rate_hz) > 1e-6:
        raise ValueError(f"physics rate {options.physics_rate_hz} Hz is not a multiple of the "
                         f"IMU rate {imu_rate} Hz")
    af = design.airframe
    plant = WingPlant(af, dt_s=1.0 / options.physics_rate_hz)
    plant.start(initial_condition(design, scenario), scenario.wind_ned_mps)
    plant.set_turbulence(scenario.turbulence, options.seed)
    plant.thrust_scale = options.thrust_scale
    imu = ImuModel(options.imu, imu_rate, options.seed,
                   None if options.accel_bias_mps2 is None else np.array(options.accel_bias_mps2))
    fc = FlightController(design, options.observer)
    shadow = ShadowObserver(design, options.observer)
    trim_u = design.nominal.model.trim.u_mps
    n = int(round(scenario.duration_s * imu_rate))
    rows = np.empty((n, len(CSV_COLUMNS)))
    wall0 = time.perf_counter()
    next_ref = scenario.reference(0.0, trim_u)
    for k in range(n):
        t = k / imu_rate
        ref = next_ref   # computed last tick, for this tick's time
        fc.set_reference(ref)
        truth = plant.truth()
        accel, gyro = imu.sample(*plant.imu_truth())
        est = fc.estimate  # the estimate the law uses at this tick
        sh = shadow.estimate()
        try:
            next_ref = scenario.reference((k + 1) / imu_rate, trim_u)
            cmd = fc.step(accel, gyro, next_ref)
        except FloatingPointError as exc:
            rows = rows[:k]
            log.warning("the flight controller failed at t = %.2f s: %s", t, exc)
            break
        shadow.update(accel, gyro, cmd, t)
        rows[k] = (t, ref.u_mps, ref.phi_rad, ref.gamma_rad,
                   truth.u_mps, truth.v_mps, truth.w_mps, truth.p_radps, truth.q_radps,
                   truth.r_radps, truth.phi_rad, truth.theta_rad, truth.gamma_rad,
                   est.u_mps, est.v_mps, est.w_mps, est.p_radps, est.q_radps, est.r_radps,
                   est.phi_rad, est.theta_rad,
                   truth.airspeed_mps, truth.alpha_rad, truth.altitude_m,
                   truth.delta_left_rad, truth.delta_right_rad, truth.voltage_v, truth.omega_radps,
                   cmd.gamma_ref_rad, cmd.gamma_limit_rad, float(cmd.gamma_clipped),
                   sh.u_mps, sh.phi_rad, sh.theta_rad, sh.w_mps, est.gamma_rad,
                   *accel, *gyro)
        plant.command(cmd.delta_left_rad, cmd.delta_right_rad, cmd.voltage_v)
        plant.advance(steps)
        if not math.isfinite(truth.airspeed_mps):
            rows = rows[:k + 1]
            log.warning("the simulation became non-finite at t = %.2f s", t)
            break
        if progress is not None and k % int(imu_rate * 5) == 0:
            progress(t, scenario.duration_s)
    wall = time.perf_counter() - wall0
    columns = {c: rows[:, i] for i, c in enumerate(CSV_COLUMNS)}
    return FlightLog(columns=columns, scenario=scenario, observer=options.observer,
                     shadow=shadow.kind, sim_time_s=len(rows) / imu_rate, wall_time_s=wall)
