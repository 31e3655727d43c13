"""The simulated world: the airframe's JSBSim plant, its sensors, wind and turbulence.

One world for every driver: the plant process advances it in lockstep with a flight node over
MAVLink (``sitl.plant_process``) and the in-process harness (``flightnode.harness``) in one loop
with the flight controller, so both fly the same world, one IMU tick at a time. The airframe
(its registration) says which plant class flies and where flights start; the world adds the
sensors (a MEMS IMU, barometer, magnetometer, GPS), the atmosphere, and the model-error knobs
the studies need (a thrust scale, a fixed accelerometer bias).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aircraft.registry import AirframeDescription, find_airframe
from aircraft.scenario import TURBULENCE_W20_KT, WorldSpec
from common.earth import (
    EARTH_RADIUS_M, HOME_ALT_M, LAPSE_RATE_KPM, MAG_NED_GAUSS, SEA_LEVEL_PRESSURE_HPA,
    SEA_LEVEL_TEMPERATURE_K,
)
from common.units import PA_PER_HPA
from link.hil import GpsFix
from sitl.sensors import ImuModel, ImuSpec


@dataclass(frozen=True)
class SensorSpec:
    """Barometer, magnetometer and GPS of a low-cost board (MS5611, HMC5883L, u-blox M8)."""

    baro_rate_hz: float = 50.0
    baro_noise_hpa: float = 0.03
    mag_rate_hz: float = 50.0
    mag_noise_gauss: float = 0.003
    gps_rate_hz: float = 10.0
    gps_horizontal_sigma_m: float = 1.5       # first-order Gauss-Markov error
    gps_vertical_sigma_m: float = 3.0
    gps_correlation_time_s: float = 60.0
    gps_velocity_noise_mps: float = 0.1
    # The pitot (fitted with WorldOptions.pitot): its differential pressure is sampled with the
    # barometer, with PX4 SITL's noise (0.01 hPa, the JSBSim bridge's and the Gazebo plugin's
    # default diff_pressure_stddev).
    pitot_noise_pa: float = 1.0


@dataclass(frozen=True)
class WorldOptions:
    """What the simulated world is: airframe, rates, atmosphere, sensors, initial state, and
    the model errors of sensitivity studies."""

    airframe: str = "wing"
    airspeed_mps: float = 15.0               # trim airspeed the flight starts at (fixed wing)
    imu_rate_hz: float = 250.0
    physics_rate_hz: float = 1000.0
    truth_rate_hz: float = 50.0              # HIL_STATE_QUATERNION
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str = "none"
    seed: int = 0
    initial_deviation: tuple[float, ...] = ()   # added to the starting point (the airframe's order)
    altitude_m: float = 100.0                # above the ground at the start
    imu: ImuSpec = field(default_factory=ImuSpec)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    thrust_scale: float = 1.0                # the plant's thrust over its propulsion model's
    accel_bias_mps2: tuple[float, float, float] | None = None   # None: drawn from the seed
    pitot: bool = False                      # a pitot-static probe fitted (HIL_SENSOR diff_pressure)

    def __post_init__(self) -> None:
        for name in ("imu_rate_hz", "physics_rate_hz", "truth_rate_hz", "airspeed_mps",
                     "thrust_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        ratio = self.physics_rate_hz / self.imu_rate_hz
        if ratio < 1.0 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"physics rate {self.physics_rate_hz:g} Hz must be a whole multiple "
                             f"of the IMU rate {self.imu_rate_hz:g} Hz")
        if self.turbulence not in TURBULENCE_W20_KT:
            raise ValueError(f"turbulence {self.turbulence!r}: one of {', '.join(TURBULENCE_W20_KT)}")

    @property
    def steps_per_tick(self) -> int:
        return int(round(self.physics_rate_hz / self.imu_rate_hz))

    @property
    def spec(self) -> WorldSpec:
        """The scenario-like part: initial deviation, altitude, wind, turbulence."""
        return WorldSpec(self.initial_deviation, self.altitude_m, self.wind_ned_mps, self.turbulence)


def _schedule(rate_hz: float, imu_rate_hz: float, phase: int) -> tuple[int, int]:
    """(ticks between two samples of a sensor at ``rate_hz``, at least 1; the tick within
    that period it samples at, ``phase`` where the period allows)."""
    every = max(1, int(round(imu_rate_hz / rate_hz)))
    return every, phase % every


class World:
    """Plant, atmosphere and sensor models, advanced one IMU tick at a time (no link).

    ``start``: the airframe's starting point to fly from (for the wing, a trim); None to let the
    plant class find its own for ``options.airspeed_mps``.
    """

    def __init__(self, options: WorldOptions, airframe: AirframeDescription | None = None,
                 start: Any = None) -> None:
        self.options = options
        self.airframe = airframe or find_airframe(options.airframe)
        plant_class = self.airframe.load_plant()
        if start is None:
            start = plant_class.start_point(self.airframe.params, options.airspeed_mps)
        self.start = start
        self.plant = plant_class(self.airframe.params, dt_s=1.0 / options.physics_rate_hz)
        self.plant.start_flight(start, options.spec)
        self.plant.set_turbulence(options.turbulence, options.seed)
        if options.thrust_scale != 1.0:
            self.plant.thrust_scale = options.thrust_scale
        self.imu = ImuModel(options.imu, options.imu_rate_hz, options.seed,
                            None if options.accel_bias_mps2 is None
                            else np.array(options.accel_bias_mps2))
        self._rng = np.random.default_rng([options.seed, 1])  # baro, mag, GPS: own stream
        self._pitot_rng = np.random.default_rng([options.seed, 2])  # the pitot's: fitted or not, the rest is the same
        s = options.sensors
        # (period in ticks, phase): each slow sensor on its own tick, as unsynchronised sensors
        # are, so that no tick does the work of all of them (it delays the node's next sample)
        self._baro = _schedule(s.baro_rate_hz, options.imu_rate_hz, 0)
        self._mag = _schedule(s.mag_rate_hz, options.imu_rate_hz, 1)
        self._truth = _schedule(options.truth_rate_hz, options.imu_rate_hz, 2)
        self._gps = _schedule(s.gps_rate_hz, options.imu_rate_hz, 3)
        gps_dt_s = self._gps[0] / options.imu_rate_hz
        self._gps_phi = math.exp(-gps_dt_s / s.gps_correlation_time_s)
        self._gps_drive = math.sqrt(1.0 - self._gps_phi**2)
        e0, e1, e2 = self._rng.normal(0.0, 1.0, 3).tolist()
        self._gps_error_m = (e0 * s.gps_horizontal_sigma_m, e1 * s.gps_horizontal_sigma_m,
                             e2 * s.gps_vertical_sigma_m)
        self.steps_per_tick = options.steps_per_tick
        self.tick = 0
        self.usec_per_tick = 1e6 / options.imu_rate_hz
        self._imu_error: tuple[list[float], list[float]] | None = None

    @property
    def time_usec(self) -> int:
        return int(round(self.tick * self.usec_per_tick))

    def imu_sample(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Noisy specific force and body rates at the current state."""
        accel, gyro = self.plant.imu_truth()
        ea, eg = self._imu_error if self._imu_error is not None else self.draw_imu_error()
        self._imu_error = None
        return ((accel[0] + ea[0], accel[1] + ea[1], accel[2] + ea[2]),
                (gyro[0] + eg[0], gyro[1] + eg[1], gyro[2] + eg[2]))

    def draw_imu_error(self) -> tuple[list[float], list[float]]:
        """Draw the next IMU error (bias + noise, independent of the state) ahead of time:
        drawn while waiting for the node, it is off the lockstep critical path."""
        self._imu_error = self.imu.error()
        return self._imu_error

    def baro_due(self) -> bool:
        return self.tick % self._baro[0] == self._baro[1]

    def mag_due(self) -> bool:
        return self.tick % self._mag[0] == self._mag[1]

    def gps_due(self) -> bool:
        return self.tick % self._gps[0] == self._gps[1]

    def pitot_due(self) -> bool:
        """A pitot is fitted and samples at this tick (with the barometer)."""
        return self.options.pitot and self.baro_due()

    def truth_due(self) -> bool:
        """Whether this tick sends the truth (HIL_STATE_QUATERNION)."""
        return self.tick % self._truth[0] == self._truth[1]

    def baro(self, altitude_m: float) -> tuple[float, float, float]:
        """(pressure hPa, pressure altitude m, temperature degC) at ``altitude_m`` above the
        field, ISA troposphere plus noise."""
        alt_msl_m = HOME_ALT_M + altitude_m
        temp_k = SEA_LEVEL_TEMPERATURE_K - LAPSE_RATE_KPM * alt_msl_m
        pressure = SEA_LEVEL_PRESSURE_HPA * (temp_k / SEA_LEVEL_TEMPERATURE_K) ** 5.25588
        pressure += self.options.sensors.baro_noise_hpa * self._rng.standard_normal()
        pressure_alt = (1.0 - (pressure / SEA_LEVEL_PRESSURE_HPA) ** 0.190263) * 44330.8
        return pressure, pressure_alt, temp_k - 273.15

    def diff_pressure_hpa(self) -> float:
        """The pitot's differential pressure (hPa, as HIL_SENSOR carries it): the dynamic
        pressure of the air-relative velocity plus white noise (PX4's JSBSim bridge's model)."""
        noise = self.options.sensors.pitot_noise_pa * float(self._pitot_rng.standard_normal())
        return (self.plant.dynamic_pressure_pa() + noise) / PA_PER_HPA

    def air_data(self) -> tuple[float, float, float] | None:
        """(differential pressure hPa, static pressure hPa, temperature degC) of this tick when
        the pitot samples, else None: what HIL_SENSOR carries with its diff-pressure bit."""
        if not self.pitot_due():
            return None
        pressure, _, temperature = self.baro(self.plant.attitude_altitude()[3])
        return self.diff_pressure_hpa(), pressure, temperature

    def mag(self, quaternion: tuple[float, float, float, float]) -> tuple[float, float, float]:
        """Earth field in body axes (gauss) plus white noise, at the attitude ``quaternion``
        (NED to body, as the plant's truth gives it)."""
        w, x, y, z = quaternion
        nx, ny, nz = (self._rng.standard_normal(3) * self.options.sensors.mag_noise_gauss).tolist()
        mn, me, md = MAG_NED_GAUSS
        return ((1 - 2 * (y * y + z * z)) * mn + 2 * (x * y + w * z) * me + 2 * (x * z - w * y) * md + nx,
                2 * (x * y - w * z) * mn + (1 - 2 * (x * x + z * z)) * me + 2 * (y * z + w * x) * md + ny,
                2 * (x * z + w * y) * mn + 2 * (y * z - w * x) * me + (1 - 2 * (x * x + y * y)) * md + nz)

    def gps(self, truth: Any) -> GpsFix:
        """A fix with first-order Gauss-Markov position error and white velocity noise."""
        s = self.options.sensors
        # one draw of six, the position drive then the velocity noise
        d0, d1, d2, n0, n1, n2 = self._rng.standard_normal(6).tolist()
        phi, drive = self._gps_phi, self._gps_drive
        en, ee, ed = self._gps_error_m
        self._gps_error_m = en, ee, ed = (phi * en + drive * s.gps_horizontal_sigma_m * d0,
                                          phi * ee + drive * s.gps_horizontal_sigma_m * d1,
                                          phi * ed + drive * s.gps_vertical_sigma_m * d2)
        vn, ve, vd = (s.gps_velocity_noise_mps * n for n in (n0, n1, n2))
        lat = truth.lat_deg + math.degrees(en / EARTH_RADIUS_M)
        lon = truth.lon_deg + math.degrees(ee / (EARTH_RADIUS_M * math.cos(math.radians(truth.lat_deg))))
        return GpsFix(self.time_usec, lat, lon, HOME_ALT_M + truth.altitude_m - ed,
                      (truth.v_north_mps + vn, truth.v_east_mps + ve, truth.v_down_mps + vd),
                      eph_m=s.gps_horizontal_sigma_m, epv_m=s.gps_vertical_sigma_m)

    def apply(self, actuators: Sequence[float]) -> None:
        """The actuator commands (physical units, channel order) for the coming tick."""
        self.plant.apply(actuators)

    def advance(self) -> None:
        """Run the physics steps of one tick under the applied command."""
        self.plant.advance(self.steps_per_tick)
        self.tick += 1
