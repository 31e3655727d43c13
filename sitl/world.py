"""The simulated world: the airframe's JSBSim plant, its sensors, wind and turbulence.

One world for every driver: the plant process advances it in lockstep with a flight node over
MAVLink (``sitl.plant_process``) and the in-process harness (``flightnode.harness``) in one loop
with the flight controller, so both fly the same world, one IMU tick at a time. The airframe
(its registration) says which plant class flies and where flights start; the world adds the
sensors (a MEMS IMU, barometer, magnetometer, and a position source: GPS, or indoors a
motion-capture system; a power module on a battery the plant models), the atmosphere, and the
model-error knobs the studies need (a thrust scale, a fixed accelerometer bias).

Each slow sensor samples on ticks of its own (``_Schedule``); its noise comes from a random
stream of its own, so that adding one leaves the others' samples as they were.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, NamedTuple

import numpy as np

from aircraft.registry import AirframeDescription, find_airframe
from aircraft.scenario import POSITION_SOURCES, TURBULENCE_W20_KT, WorldSpec
from common.earth import (
    EARTH_RADIUS_M, HOME_ALT_M, LAPSE_RATE_KPM, MAG_NED_GAUSS, SEA_LEVEL_PRESSURE_HPA,
    SEA_LEVEL_TEMPERATURE_K, local_ned_m,
)
from common.frames import attitude_quaternion
from aircraft.perturbed import perturbed_params
from common.units import PA_PER_HPA
from link.hil import BatteryReading, GpsFix, MocapFix
from sitl.faults import Fault, WorldFaults
from sitl.sensors import ImuModel, ImuSpec


@dataclass(frozen=True)
class SensorSpec:
    """Barometer, magnetometer and GPS of a low-cost board (MS5611, HMC5883L, u-blox M8); a
    motion-capture system of an indoor flight lab (Vicon- or OptiTrack-class: sub-millimetre
    to millimetre position noise, a tenth of a degree in attitude, 100 Hz streamed); a power
    module's voltage and current sense (an INA219-class shunt monitor, 12 bit)."""

    baro_rate_hz: float = 50.0
    baro_noise_hpa: float = 0.03
    mag_rate_hz: float = 50.0
    mag_noise_gauss: float = 0.003
    gps_rate_hz: float = 10.0
    gps_horizontal_sigma_m: float = 1.5       # first-order Gauss-Markov error
    gps_vertical_sigma_m: float = 3.0
    gps_correlation_time_s: float = 60.0
    gps_velocity_noise_mps: float = 0.1
    mocap_rate_hz: float = 100.0
    mocap_position_sigma_m: float = 0.001     # white, per axis
    mocap_attitude_sigma_rad: float = math.radians(0.1)   # white, per axis
    battery_rate_hz: float = 50.0
    battery_voltage_sigma_v: float = 0.005
    battery_current_sigma_a: float = 0.02
    # The pitot (fitted with WorldOptions.pitot): its differential pressure is sampled with the
    # barometer, with PX4 SITL's noise (0.01 hPa, the JSBSim bridge's and the Gazebo plugin's
    # default diff_pressure_stddev).
    pitot_noise_pa: float = 1.0


@dataclass(frozen=True)
class WorldOptions:
    """What the simulated world is: airframe, rates, atmosphere, sensors, initial state, the
    model errors of sensitivity and robustness studies (each changes the plant, never the
    design: ``thrust_scale``, ``mass_scale``, ``inertia_scale``, ``actuator_lag_scale``, the IMU
    bias offsets added to the seed's calibration residual) and ``faults`` (``sitl.faults``)."""

    airframe: str = "wing"
    airspeed_mps: float | None = None        # trim airspeed the flight starts at (fixed wing;
                                             # None: the airframe's default)
    imu_rate_hz: float = 250.0
    physics_rate_hz: float = 1000.0
    truth_rate_hz: float = 50.0              # HIL_STATE_QUATERNION
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str = "none"
    seed: int = 0
    initial_deviation: tuple[float, ...] = ()   # added to the starting point (the airframe's order)
    altitude_m: float | None = None          # above the ground at the start (None: the airframe's)
    position_source: str | None = None       # one of POSITION_SOURCES (None: the airframe's)
    imu: ImuSpec = field(default_factory=ImuSpec)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    thrust_scale: float = 1.0                # the plant's thrust over its propulsion model's
    accel_bias_mps2: tuple[float, float, float] | None = None   # None: drawn from the seed
    pitot: bool = False                      # a pitot-static probe fitted (HIL_SENSOR diff_pressure)
    accel_bias_offset_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)   # added to the drawn bias
    gyro_bias_offset_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mass_scale: float = 1.0                  # the plant's mass over its model's
    inertia_scale: float = 1.0               # its moments of inertia over the model's
    actuator_lag_scale: float = 1.0          # its servos' time constants and rotors' inertia
    faults: tuple[Fault, ...] = ()

    def __post_init__(self) -> None:
        for name in ("imu_rate_hz", "physics_rate_hz", "truth_rate_hz", "airspeed_mps",
                     "thrust_scale", "mass_scale", "inertia_scale", "actuator_lag_scale"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        ratio = self.physics_rate_hz / self.imu_rate_hz
        if ratio < 1.0 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"physics rate {self.physics_rate_hz:g} Hz must be a whole multiple "
                             f"of the IMU rate {self.imu_rate_hz:g} Hz")
        if self.turbulence not in TURBULENCE_W20_KT:
            raise ValueError(f"turbulence {self.turbulence!r}: one of {', '.join(TURBULENCE_W20_KT)}")
        if self.position_source not in (None, *POSITION_SOURCES):
            raise ValueError(f"position source {self.position_source!r}: one of {', '.join(POSITION_SOURCES)}")

    @property
    def steps_per_tick(self) -> int:
        return int(round(self.physics_rate_hz / self.imu_rate_hz))

    @property
    def spec(self) -> WorldSpec:
        """The scenario-like part: initial deviation, altitude, wind, turbulence."""
        return WorldSpec(self.initial_deviation, self.altitude_m, self.wind_ned_mps, self.turbulence,
                         self.position_source)


class _Schedule(NamedTuple):
    """The ticks a sensor samples at: ``tick % period in ticks``."""

    period: int
    ticks: frozenset[int]

    def due(self, tick: int) -> bool:
        return tick % self.period in self.ticks


def _schedule(rate_hz: float, imu_rate_hz: float, phase: int) -> _Schedule:
    """The ticks of a sensor at ``rate_hz``, from tick ``phase`` on (within a period).

    A rate dividing the IMU's samples once every round(imu / rate) ticks, at ``phase`` (at least
    every tick). Another (motion capture's 100 Hz at 250 Hz) samples on the ticks where its own
    clock has moved on by a sample: two out of five ticks, 2 and 3 ticks apart, as an
    unsynchronised stream is received."""
    ratio = Fraction(rate_hz).limit_denominator(1000) / Fraction(imu_rate_hz).limit_denominator(1000)
    if ratio >= 1 or ratio.numerator == 1 or ratio <= 0:
        every = max(1, int(round(imu_rate_hz / rate_hz)))
        return _Schedule(every, frozenset({phase % every}))
    period = ratio.denominator
    return _Schedule(period, frozenset((k + phase) % period for k in range(period)
                                       if math.floor(k * ratio) != math.floor((k - 1) * ratio)))


class SensorSample(NamedTuple):
    """The slow sensors of one tick, each None when it did not sample: the barometer's
    (pressure hPa, pressure altitude m, temperature degC), the magnetometer's field (body,
    gauss), the position source's and the power module's fixes, and a pitot's differential
    pressure (hPa)."""

    baro: tuple[float, float, float] | None
    mag: tuple[float, float, float] | None
    gps: GpsFix | None
    mocap: MocapFix | None
    battery: BatteryReading | None
    diff_pressure_hpa: float | None = None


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
        if start is None:   # the nominal airframe's: a perturbed plant starts where its design does
            start = plant_class.start_point(self.airframe.params, options.airspeed_mps)
        self.start = start
        params = perturbed_params(self.airframe.params, options.mass_scale, options.inertia_scale,
                                  options.actuator_lag_scale)
        self.plant = plant_class(params, dt_s=1.0 / options.physics_rate_hz)
        self.plant.start_flight(start, options.spec)
        self.plant.set_turbulence(options.turbulence, options.seed)
        if options.thrust_scale != 1.0:
            self.plant.thrust_scale = options.thrust_scale
        self.imu = ImuModel(options.imu, options.imu_rate_hz, options.seed,
                            None if options.accel_bias_mps2 is None
                            else np.array(options.accel_bias_mps2),
                            options.accel_bias_offset_mps2, options.gyro_bias_offset_radps)
        # None without faults: the fault-free tick pays one test
        self.faults = (WorldFaults(options.faults, options.imu_rate_hz, self.airframe.channels)
                       if any(not f.is_link for f in options.faults) else None)
        self._rng = np.random.default_rng([options.seed, 1])  # baro, mag, GPS: own stream
        self._mocap_rng = np.random.default_rng([options.seed, 2])
        self._battery_rng = np.random.default_rng([options.seed, 3])
        self._pitot_rng = np.random.default_rng([options.seed, 4])  # fitted or not, the rest is the same
        s = options.sensors
        self.position_source = options.position_source or self.airframe.position_source
        # each slow sensor on its own tick, as unsynchronised sensors are, so that no tick does
        # the work of all of them (it delays the node's next sample)
        self._baro = _schedule(s.baro_rate_hz, options.imu_rate_hz, 0)
        self._mag = _schedule(s.mag_rate_hz, options.imu_rate_hz, 1)
        self._truth = _schedule(options.truth_rate_hz, options.imu_rate_hz, 2)
        self._gps = _schedule(s.gps_rate_hz, options.imu_rate_hz, 3)
        self._gps_on = self.position_source == "gps"
        self._mocap = _schedule(s.mocap_rate_hz, options.imu_rate_hz, 1)
        self._mocap_on = self.position_source == "mocap"
        self._battery = _schedule(s.battery_rate_hz, options.imu_rate_hz, 4)
        self._battery_on = self.plant.battery_truth() is not None
        self._consumed_mah = 0.0
        gps_dt_s = self._gps.period / options.imu_rate_hz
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
        sample = ((accel[0] + ea[0], accel[1] + ea[1], accel[2] + ea[2]),
                  (gyro[0] + eg[0], gyro[1] + eg[1], gyro[2] + eg[2]))
        if self.faults is not None:
            return self.faults.imu(self.tick, *sample)
        return sample

    def imu_dropped(self) -> bool:
        """Whether the IMU gives no sample at this tick (a dropout fault): the plant process sends
        its HIL_SENSOR without the IMU's bits, the harness hands the controller nothing."""
        return self.faults is not None and self.faults.dropped(self.tick)

    def draw_imu_error(self) -> tuple[list[float], list[float]]:
        """Draw the next IMU error (bias + noise, independent of the state) ahead of time:
        drawn while waiting for the node, it is off the lockstep critical path."""
        self._imu_error = self.imu.error()
        return self._imu_error

    def baro_due(self) -> bool:
        return self._baro.due(self.tick)

    def mag_due(self) -> bool:
        return self._mag.due(self.tick)

    def gps_due(self) -> bool:
        return self._gps_on and self._gps.due(self.tick)

    def mocap_due(self) -> bool:
        return self._mocap_on and self._mocap.due(self.tick)

    def battery_due(self) -> bool:
        return self._battery_on and self._battery.due(self.tick)

    def truth_due(self) -> bool:
        """Whether this tick sends the truth (HIL_STATE_QUATERNION)."""
        return self._truth.due(self.tick)

    def baro(self, altitude_m: float) -> tuple[float, float, float]:
        """(pressure hPa, pressure altitude m, temperature degC) at ``altitude_m`` above the
        field, ISA troposphere plus noise."""
        alt_msl_m = HOME_ALT_M + altitude_m
        temp_k = SEA_LEVEL_TEMPERATURE_K - LAPSE_RATE_KPM * alt_msl_m
        pressure = SEA_LEVEL_PRESSURE_HPA * (temp_k / SEA_LEVEL_TEMPERATURE_K) ** 5.25588
        pressure += self.options.sensors.baro_noise_hpa * self._rng.standard_normal()
        pressure_alt = (1.0 - (pressure / SEA_LEVEL_PRESSURE_HPA) ** 0.190263) * 44330.8
        return pressure, pressure_alt, temp_k - 273.15

    def pitot(self, baro: tuple[float, float, float] | None) -> float | None:
        """The pitot's differential pressure (hPa, as HIL_SENSOR carries it) when one is fitted
        and the barometer sampled this tick (``baro``: its sample), else None: the dynamic
        pressure of the air-relative velocity plus white noise (PX4's JSBSim bridge's model)."""
        if baro is None or not self.options.pitot:
            return None
        noise = self.options.sensors.pitot_noise_pa * float(self._pitot_rng.standard_normal())
        return (self.plant.dynamic_pressure_pa() + noise) / PA_PER_HPA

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

    def mocap(self, truth: Any) -> MocapFix:
        """A motion-capture fix: the true position in the field's NED frame and attitude, with
        white noise on each (the attitude's as a small rotation in body axes)."""
        s = self.options.sensors
        n = self._mocap_rng.standard_normal(6).tolist()
        north, east, down = local_ned_m(truth.lat_deg, truth.lon_deg, truth.altitude_m)
        sp, sa = s.mocap_position_sigma_m, 0.5 * s.mocap_attitude_sigma_rad
        w, x, y, z = truth.quaternion
        dx, dy, dz = sa * n[3], sa * n[4], sa * n[5]
        q = (w - x * dx - y * dy - z * dz, x + w * dx + y * dz - z * dy,
             y + w * dy - x * dz + z * dx, z + w * dz + x * dy - y * dx)
        norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        return MocapFix(self.time_usec, (north + sp * n[0], east + sp * n[1], down + sp * n[2]),
                        (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm))

    def battery(self) -> BatteryReading:
        """The power module: the battery's terminal voltage and current with white noise, and
        its own count of the charge drawn (the current it measured, integrated)."""
        s = self.options.sensors
        voltage, current = self.plant.battery_truth()
        nv, ni = self._battery_rng.standard_normal(2).tolist()
        measured = current + s.battery_current_sigma_a * ni
        self._consumed_mah += measured * self._battery.period / self.options.imu_rate_hz / 3.6
        return BatteryReading(self.time_usec, voltage + s.battery_voltage_sigma_v * nv, measured,
                              self._consumed_mah)

    def imu_companions(self) -> tuple[tuple[float, float, float] | None, tuple[float, float, float] | None]:
        """(barometer, magnetometer) of this tick, each None when it does not sample: what
        HIL_SENSOR carries besides the IMU, from the few states they need (not the whole truth,
        which the plant process computes once HIL_SENSOR is out)."""
        baro_due, mag_due = self.baro_due(), self.mag_due()
        if not (baro_due or mag_due):
            return None, None
        phi, theta, psi, altitude_m = self.plant.attitude_altitude()
        return (self.baro(altitude_m) if baro_due else None,
                self.mag(attitude_quaternion(phi, theta, psi)) if mag_due else None)

    def fixes_due(self) -> bool:
        """Whether a position source or the power module samples at this tick."""
        return self.gps_due() or self.mocap_due() or self.battery_due()

    def fixes(self, truth: Any) -> tuple[GpsFix | None, MocapFix | None, BatteryReading | None]:
        """(GPS, motion capture, power module) of this tick at the state ``truth``, each None
        when it does not sample."""
        return (self.gps(truth) if self.gps_due() else None,
                self.mocap(truth) if self.mocap_due() else None,
                self.battery() if self.battery_due() else None)

    def slow_sensors(self) -> SensorSample:
        """Every slow sensor of this tick, drawn in the plant process's order (the companions of
        HIL_SENSOR, then the fixes), so that the in-process harness sees the same values."""
        baro, mag = self.imu_companions()
        fixes = self.fixes(self.plant.truth()) if self.fixes_due() else (None, None, None)
        return SensorSample(baro, mag, *fixes, self.pitot(baro))

    def apply(self, actuators: Sequence[float]) -> None:
        """The actuator commands (physical units, channel order) for the coming tick (as faulty
        actuators follow them, with actuator faults)."""
        if self.faults is not None:
            actuators = self.faults.actuators(self.tick, tuple(actuators))
            self.faults.apply_to_plant(self.tick, self.plant)
        self.plant.apply(actuators)

    def advance(self) -> None:
        """Run the physics steps of one tick under the applied command."""
        self.plant.advance(self.steps_per_tick)
        self.tick += 1
