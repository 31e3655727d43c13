"""The plant process: JSBSim flies the wing and speaks PX4's simulator API over MAVLink.

One IMU tick (250 Hz by default) = send HIL_SENSOR (plus HIL_GPS at 10 Hz and the
HIL_STATE_QUATERNION truth at its own rate, in the same write), wait for the node's
HIL_ACTUATOR_CONTROLS answering that tick, apply it, run the physics steps of the tick
(1 kHz: 4 steps).  Simulated time is the tick counter; ``time_usec`` carries it.

Failure policy: every wait is bounded.  When the node goes silent or away the plant logs
what it waited for, applies the failsafe (0 V, neutral elevons) for one last tick, writes
its record and ends with EXIT_LINK_FAILURE.  A bad command (NaN, inf, out of range, stale)
is counted and logged, never applied: the last good command is held.

:class:`SimWorld` is the plant without a link (sensors, atmosphere, physics), shared by the
MAVLink loop and by in-process drivers so both fly the same world.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import resource
import signal
import time
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np

from aircraft.airframe import load_airframe
from aircraft.plant import HOME_ALT_M, TruthSample, WingPlant, attitude_quaternion
from aircraft.trim import trim_level
from link.hil import (
    MSG_ID_HEARTBEAT,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MSG_ID_HIL_ACTUATOR_CONTROLS,
    UPDATED_ABS_PRESSURE,
    UPDATED_ACCEL,
    UPDATED_GYRO,
    UPDATED_MAG,
    UPDATED_PRESSURE_ALT,
    UPDATED_TEMPERATURE,
    WING_RANGES,
    GpsFix,
    pack_heartbeat,
    pack_hil_gps,
    pack_hil_state_quaternion,
    validate_actuator_controls,
)
from link import record
from link.stop import Stop, raise_stop_on_signals, restore_signals
from link.codec import pack_hil_sensor
from link.mav import FrameParser, new_mavlink
from link.transport import (
    DEFAULT_SPIN_S, Endpoint, HilConnection, HilServer, LinkTimeout, PeerClosed, SpinWait,
    parse_endpoint,
)
from sitl.sensors import ImuModel, ImuSpec

log = logging.getLogger(__name__)

IMU_ONLY = UPDATED_ACCEL | UPDATED_GYRO   # fields_updated of a tick without baro or mag

EXIT_OK = 0
EXIT_PLANT_ERROR = 1
EXIT_LINK_FAILURE = 3

PLANT_SYSTEM_ID = 1
PLANT_COMPONENT_ID = 51          # MAVLink "user 27": the simulator, not the autopilot (1)
NODE_SYSTEM_ID = 1
#: HEARTBEAT system_status the plant sends before closing: "the run is over", not a crash
MAV_STATE_POWEROFF = 7

EARTH_RADIUS_M = 6_378_137.0
# Earth field at Toulouse (WMM 2025: 46 uT, inclination 59 deg, declination 1.6 deg), gauss, NED
MAG_NED_GAUSS = (0.2364, 0.0066, 0.3937)
SEA_LEVEL_PRESSURE_HPA = 1013.25
SEA_LEVEL_TEMPERATURE_K = 288.15
LAPSE_RATE_KPM = 0.0065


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


@dataclass(frozen=True)
class WorldOptions:
    """What the simulated world is: airframe, rates, atmosphere, sensors, initial state."""

    airframe: str = "wing"
    airspeed_mps: float = 15.0               # trim airspeed the flight starts at
    imu_rate_hz: float = 250.0
    physics_rate_hz: float = 1000.0
    truth_rate_hz: float = 50.0              # HIL_STATE_QUATERNION
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str = "none"
    seed: int = 0
    initial_deviation: tuple[float, ...] = (0.0,) * 8   # added to trim (u v w p q r phi theta)
    altitude_m: float = 100.0                # above the ground at the start
    imu: ImuSpec = field(default_factory=ImuSpec)
    sensors: SensorSpec = field(default_factory=SensorSpec)

    def __post_init__(self) -> None:
        for name in ("imu_rate_hz", "physics_rate_hz", "truth_rate_hz", "airspeed_mps", "altitude_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        ratio = self.physics_rate_hz / self.imu_rate_hz
        if ratio < 1.0 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"physics rate {self.physics_rate_hz:g} Hz must be a whole multiple "
                             f"of the IMU rate {self.imu_rate_hz:g} Hz")
        if len(self.initial_deviation) != 8:
            raise ValueError("initial_deviation needs 8 values (u v w p q r phi theta)")

    @property
    def steps_per_tick(self) -> int:
        return int(round(self.physics_rate_hz / self.imu_rate_hz))


class Actuators(NamedTuple):
    """Applied command in plant units (a named tuple: one is made per tick)."""

    delta_left_rad: float = 0.0
    delta_right_rad: float = 0.0
    voltage_v: float = 0.0


FAILSAFE = Actuators()  # 0 V, neutral elevons (also "disarmed")

# one record row per tick: the truth at the start of the tick and the command applied over it
RECORD_COLUMNS = (
    "time_s", "airspeed_mps", "u_mps", "v_mps", "w_mps", "p_radps", "q_radps", "r_radps",
    "phi_rad", "theta_rad", "psi_rad", "alpha_rad", "beta_rad", "gamma_rad", "altitude_m",
    "lat_deg", "lon_deg", "v_north_mps", "v_east_mps", "v_down_mps", "delta_left_rad",
    "delta_right_rad", "voltage_v", "omega_radps", "thrust_n",
    "cmd_left_rad", "cmd_right_rad", "cmd_voltage_v", "cmd_ok",
)


def _truth_row(t: TruthSample) -> tuple:
    return (t.time_s, t.airspeed_mps, t.u_mps, t.v_mps, t.w_mps, t.p_radps, t.q_radps, t.r_radps,
            t.phi_rad, t.theta_rad, t.psi_rad, t.alpha_rad, t.beta_rad, t.gamma_rad, t.altitude_m,
            t.lat_deg, t.lon_deg, t.v_north_mps, t.v_east_mps, t.v_down_mps, t.delta_left_rad,
            t.delta_right_rad, t.voltage_v, t.omega_radps, t.thrust_n)


def _schedule(rate_hz: float, imu_rate_hz: float, phase: int) -> tuple[int, int]:
    """(ticks between two samples of a sensor at ``rate_hz``, at least 1; the tick within
    that period it samples at, ``phase`` where the period allows)."""
    every = max(1, int(round(imu_rate_hz / rate_hz)))
    return every, phase % every


class SimWorld:
    """Plant, atmosphere and sensor models, advanced one IMU tick at a time (no link)."""

    def __init__(self, options: WorldOptions) -> None:
        self.options = options
        self.airframe = load_airframe(options.airframe)
        self.trim = trim_level(self.airframe, options.airspeed_mps)
        self.plant = WingPlant(self.airframe, dt_s=1.0 / options.physics_rate_hz)
        x0 = self.trim.condition()
        d = options.initial_deviation
        x0 = dataclasses.replace(
            x0, u_mps=x0.u_mps + d[0], v_mps=x0.v_mps + d[1], w_mps=x0.w_mps + d[2],
            p_radps=x0.p_radps + d[3], q_radps=x0.q_radps + d[4], r_radps=x0.r_radps + d[5],
            phi_rad=x0.phi_rad + d[6], theta_rad=x0.theta_rad + d[7], altitude_m=options.altitude_m)
        self.plant.start(x0, options.wind_ned_mps)
        self.plant.set_turbulence(options.turbulence, options.seed)
        self.imu = ImuModel(options.imu, options.imu_rate_hz, options.seed)
        self._rng = np.random.default_rng([options.seed, 1])  # baro, mag, GPS: own stream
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
        self.applied = FAILSAFE
        self._imu_error: tuple[list[float], list[float]] | None = None
        self.elevon_max_rad = self.airframe.elevon_max_rad
        self.battery_voltage_v = self.airframe.battery_voltage_v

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

    def mag(self, quaternion: tuple[float, float, float, float]) -> tuple[float, float, float]:
        """Earth field in body axes (gauss) plus white noise, at the attitude ``quaternion``
        (NED to body, as ``TruthSample.quaternion``)."""
        w, x, y, z = quaternion
        nx, ny, nz = (self._rng.standard_normal(3) * self.options.sensors.mag_noise_gauss).tolist()
        mn, me, md = MAG_NED_GAUSS
        return ((1 - 2 * (y * y + z * z)) * mn + 2 * (x * y + w * z) * me + 2 * (x * z - w * y) * md + nx,
                2 * (x * y - w * z) * mn + (1 - 2 * (x * x + z * z)) * me + 2 * (y * z + w * x) * md + ny,
                2 * (x * z + w * y) * mn + 2 * (y * z - w * x) * me + (1 - 2 * (x * x + y * y)) * md + nz)

    def gps(self, truth: TruthSample) -> GpsFix:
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

    def controls_to_actuators(self, controls) -> Actuators:
        """Channel map of DESIGN.md: elevons = c[0..1] * max deflection, V = c[2] * V_batt."""
        emax = self.elevon_max_rad
        return Actuators(controls[0] * emax, controls[1] * emax, controls[2] * self.battery_voltage_v)

    def apply(self, act: Actuators) -> None:
        self.applied = act
        self.plant.command(act.delta_left_rad, act.delta_right_rad, act.voltage_v)

    def advance(self) -> None:
        """Run the physics steps of one tick under the applied command."""
        self.plant.advance(self.steps_per_tick)
        self.tick += 1


# ------------------------------------------------------------------------------ the process


@dataclass(frozen=True)
class PlantOptions:
    """The plant process: a world, a HIL endpoint, and how the loop is paced and bounded."""

    world: WorldOptions = field(default_factory=WorldOptions)
    hil: str = "tcp:127.0.0.1:4560"
    speed: float | None = None               # None: lockstep; else free-running at speed x real time
    duration_s: float | None = None          # simulated; None: until stopped
    timeout_s: float = 3.0                   # wall-clock wait for each command
    connect_timeout_s: float = 60.0          # wall-clock wait for a node to connect and say HEARTBEAT
    record: str | None = None                # .npz or .csv of the truth, one row per tick
    node_system_id: int = NODE_SYSTEM_ID
    status_interval_s: float | None = None   # print machine-readable STATUS lines (session)
    spin_s: float = DEFAULT_SPIN_S           # lockstep: poll this long before blocking (see SpinWait)
    on_listening: Callable[[str], None] | None = None

    def __post_init__(self) -> None:
        if self.speed is not None and not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ValueError(f"speed factor must be a positive number, got {self.speed}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration_s}")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0.0):
            raise ValueError(f"timeout must be a positive number of seconds, got {self.timeout_s}")
        if parse_listen_endpoint(self.hil).scheme != "tcp":
            raise ValueError(f"the HIL link is TCP (lockstep), got {self.hil!r}")


@dataclass
class PlantResult:
    exit_code: int
    reason: str
    ticks: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    realtime_factor: float = 0.0
    failsafe: bool = False
    stats: dict = field(default_factory=dict)
    disarmed_ticks: int = 0
    max_lag_s: float = 0.0
    peak_rss_mb: float = 0.0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _shutting_down() -> None:
    """The run is ending: a second SIGTERM/Ctrl-C must not interrupt the failsafe or the record
    (the shutdown is bounded by the link timeout; a session kills a child that overstays)."""
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, signal.SIG_IGN)


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


class PlantProcess:
    """The lockstep (or free-running) loop between a :class:`SimWorld` and one flight node."""

    def __init__(self, options: PlantOptions, status: Callable[[str], None] | None = None) -> None:
        self.options = options
        self.world = SimWorld(options.world)
        self._status = status
        self.mav = new_mavlink(PLANT_SYSTEM_ID, PLANT_COMPONENT_ID)
        self.parser = FrameParser(options.node_system_id, name="plant HIL link")
        self.conn: HilConnection | None = None
        # The truth of every tick, kept only for a record (a session without one would grow
        # by 15,000 rows a minute).
        self._recording = options.record is not None
        self.rows: list[tuple] = []
        self.last_good: Actuators | None = None   # None until the first good command
        self.disarmed_ticks = 0
        self.max_lag_s = 0.0

    # --- top level
    def run(self) -> PlantResult:
        opts = self.options
        endpoint = parse_listen_endpoint(opts.hil)
        wall0 = time.monotonic()
        previous = raise_stop_on_signals()
        failsafe = False
        loop_end: float | None = None
        try:
            with HilServer(endpoint.host, endpoint.port) as server:
                where = f"tcp:{server.address[0]}:{server.address[1]}"
                if opts.on_listening is not None:
                    opts.on_listening(where)
                self.conn = server.accept(opts.connect_timeout_s)
            self.conn.wait_for(self.parser, lambda m: m.get_msgId() == MSG_ID_HEARTBEAT,
                               opts.connect_timeout_s, "HEARTBEAT from the flight node")
            log.info("flight node said HEARTBEAT; starting the %s loop",
                     "lockstep" if opts.speed is None else f"free-running {opts.speed:g}x")
            wall0 = time.monotonic()
            try:
                if opts.speed is None:
                    self._lockstep()
                else:
                    self._free_running(opts.speed)
            finally:
                loop_end = time.monotonic()
            _shutting_down()
            code, reason = EXIT_OK, f"duration {opts.duration_s} s reached"
            self._send_goodbye()
        except Stop as exc:
            _shutting_down()
            code, reason = EXIT_OK, f"stopped by {exc}"
            self._send_goodbye()
        except (LinkTimeout, PeerClosed) as exc:
            _shutting_down()
            failsafe = True
            code = EXIT_LINK_FAILURE
            reason = (f"FAILSAFE at t={self.world.tick / self.options.world.imu_rate_hz:.3f} s "
                      f"(tick {self.world.tick}): {exc}; applied 0 V and neutral elevons, ending the run")
            log.error("plant: %s", reason)
            self._apply_failsafe()
        except OSError as exc:
            _shutting_down()
            if self.conn is None:  # HilServer could not bind
                reason = (f"cannot listen on {opts.hil}: {exc.strerror or exc} "
                          "(another plant running? --hil tcp:127.0.0.1:0 takes a free port)")
            else:
                reason = f"HIL link error at tick {self.world.tick}: {exc}"
                self._apply_failsafe()
                failsafe = True
            code = EXIT_PLANT_ERROR if self.conn is None else EXIT_LINK_FAILURE
            log.error("plant: %s", reason)
        except Exception as exc:  # JSBSim or a model failed: still leave a record
            _shutting_down()
            code, reason = EXIT_PLANT_ERROR, f"plant error at tick {self.world.tick}: {exc!r}"
            log.exception("plant: %s", reason)
        finally:
            restore_signals(previous)
            if self.conn is not None:
                self.conn.close()
        wall_s = (loop_end if loop_end is not None else time.monotonic()) - wall0
        sim_s = self.world.tick / opts.world.imu_rate_hz
        result = PlantResult(
            exit_code=code, reason=reason, ticks=self.world.tick, sim_time_s=sim_s,
            wall_time_s=wall_s, realtime_factor=sim_s / wall_s if wall_s > 0 else 0.0,
            failsafe=failsafe, stats=dataclasses.asdict(self.parser.stats),
            disarmed_ticks=self.disarmed_ticks, max_lag_s=self.max_lag_s, peak_rss_mb=peak_rss_mb())
        log.info("plant: %s; HIL link %s", reason, _stats_text(result.stats))
        if opts.record:
            write_record(opts.record, self.rows, result.as_dict())
        return result

    def _send_goodbye(self) -> None:
        """Tell the node the run is over (HEARTBEAT, MAV_STATE_POWEROFF) before closing."""
        if self.conn is None:
            return
        try:
            self.conn.send(pack_heartbeat(self.mav, 0, 8, 0, 0, MAV_STATE_POWEROFF))  # GENERIC, INVALID
            # let the node read it: closing with its commands unread would reset the link (RST)
            # before the goodbye arrives, so drain until it closes, for a bounded time
            deadline = time.monotonic() + self.options.timeout_s
            while time.monotonic() < deadline:
                self.conn.poll(self.parser)
                time.sleep(0.001)
            log.warning("plant: the node did not close the link within %.1f s of the end of the run",
                        self.options.timeout_s)
        except (LinkTimeout, PeerClosed):
            pass

    def _apply_failsafe(self) -> None:
        """0 V, neutral elevons, for one recorded tick (the record shows it applied)."""
        w = self.world
        w.apply(FAILSAFE)
        try:
            if self._recording:
                self.rows.append(_truth_row(w.plant.truth()) + (0.0, 0.0, 0.0, 0.0))
            w.advance()
        except Exception:  # the plant itself may be what failed; the failsafe is still applied
            log.exception("plant: physics step under failsafe failed")

    # --- one tick's outgoing frames
    def _send_tick(self) -> TruthSample | None:
        """Send this tick's frames: HIL_SENSOR first (the node answers it at once), then GPS
        or truth, packed and sent while the node computes; the truth at this tick, or None on
        a tick that needs none (IMU only, no record)."""
        w, conn, mav = self.world, self.conn, self.mav
        t_usec = w.time_usec
        accel, gyro = w.imu_sample()
        baro, mag_due = w.baro_due(), w.mag_due()
        if not (baro or mag_due):
            conn.send(pack_hil_sensor(mav, t_usec, accel[0], accel[1], accel[2], gyro[0], gyro[1],
                                      gyro[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, IMU_ONLY, 0))
        else:  # from the few states they need; the whole truth waits until HIL_SENSOR is out
            phi, theta, psi, altitude_m = w.plant.attitude_altitude()
            flags = IMU_ONLY
            mag = (0.0, 0.0, 0.0)
            pressure = pressure_alt = temperature = 0.0
            if baro:
                pressure, pressure_alt, temperature = w.baro(altitude_m)
                flags |= UPDATED_ABS_PRESSURE | UPDATED_PRESSURE_ALT | UPDATED_TEMPERATURE
            if mag_due:
                mag = w.mag(attitude_quaternion(phi, theta, psi))
                flags |= UPDATED_MAG
            conn.send(pack_hil_sensor(mav, t_usec, accel[0], accel[1], accel[2], gyro[0], gyro[1],
                                      gyro[2], mag[0], mag[1], mag[2], pressure, 0.0, pressure_alt,
                                      temperature, flags, 0))
        gps, truth_due = w.gps_due(), w.truth_due()
        if not (gps or truth_due):
            truth = w.plant.truth() if self._recording else None  # while the node computes
            w.draw_imu_error()
            return truth
        truth = w.plant.truth()
        extra = b""
        if gps:
            extra += pack_hil_gps(mav, w.gps(truth))
        if truth_due:
            extra += pack_hil_state_quaternion(
                mav, t_usec, truth.quaternion, (truth.p_radps, truth.q_radps, truth.r_radps),
                truth.lat_deg, truth.lon_deg, HOME_ALT_M + truth.altitude_m,
                (truth.v_north_mps, truth.v_east_mps, truth.v_down_mps),
                truth.airspeed_mps, truth.airspeed_mps, truth.specific_force_mps2)
        if extra:
            conn.send(extra)
        w.draw_imu_error()
        return truth

    # --- commands
    def _accept(self, msg, tick_usec: int) -> bool:
        """Handle one HIL_ACTUATOR_CONTROLS for the tick at ``tick_usec``; True if it answers it
        (a rejected command answers it too: the last good command stays applied)."""
        if msg.time_usec != tick_usec:
            self.parser.count_rejected_command(
                f"HIL_ACTUATOR_CONTROLS for time_usec {msg.time_usec}, expected {tick_usec}")
            return False
        self._take(msg)
        return True

    def _take(self, msg) -> None:
        """The command's controls become the last good command (0 V and neutral if disarmed),
        or it is counted as rejected and the last good command stays."""
        c = msg.controls
        # fast path for the common case (WING_RANGES, exactly); link.hil's validator names what
        # is wrong otherwise
        if (math.isfinite(sum(c)) and -1.0 <= c[0] <= 1.0 and -1.0 <= c[1] <= 1.0
                and 0.0 <= c[2] <= 1.0):
            armed = bool(msg.mode & MAV_MODE_FLAG_SAFETY_ARMED)
        else:
            checked = validate_actuator_controls(msg, 3, WING_RANGES)
            if isinstance(checked, str):
                self.parser.count_rejected_command(checked + "; holding the last good command")
                return
            c, armed = checked.controls, checked.armed  # within tolerance, clamped
        if armed:
            self.last_good = self.world.controls_to_actuators(c)
        else:
            self.disarmed_ticks += 1
            self.last_good = FAILSAFE

    def _lockstep(self) -> None:
        w = self.world
        conn, parser = self.conn, self.parser
        timeout_s = self.options.timeout_s
        wait_messages = SpinWait(self.options.spin_s)
        end_tick = self._end_tick()
        rows, recording = self.rows, self._recording
        status_due = self._status_clock()
        while w.tick < end_tick:
            tick_usec = w.time_usec
            truth = self._send_tick()
            row = _truth_row(truth) if truth is not None and recording else None  # while the node computes
            deadline = time.monotonic() + timeout_s
            answered = False
            while not answered:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    raise LinkTimeout(f"HIL_ACTUATOR_CONTROLS for time_usec {tick_usec} from {conn.peer}",
                                      timeout_s)
                try:
                    msgs = wait_messages(conn, parser, remaining)
                except LinkTimeout:
                    raise LinkTimeout(f"HIL_ACTUATOR_CONTROLS for time_usec {tick_usec} from {conn.peer}",
                                      timeout_s) from None
                for m in msgs:
                    if m.get_msgId() == MSG_ID_HIL_ACTUATOR_CONTROLS:
                        if answered:
                            parser.count_rejected_command(f"second command for time_usec {tick_usec}")
                        elif self._accept(m, tick_usec):
                            answered = True
            act = self.last_good if self.last_good is not None else FAILSAFE
            w.apply(act)
            if row is not None:
                rows.append(row + (act.delta_left_rad, act.delta_right_rad, act.voltage_v,
                                   float(self.last_good is not None)))
            w.advance()
            if status_due is not None:
                status_due = self._maybe_status(status_due, truth, 0.0)

    def _free_running(self, speed: float) -> None:
        """Pace simulated time at ``speed`` x wall clock; apply the latest good command."""
        w = self.world
        conn, parser = self.conn, self.parser
        timeout_s = self.options.timeout_s
        end_tick = self._end_tick()
        tick_wall_s = 1.0 / (self.options.world.imu_rate_hz * speed)
        wall0 = time.monotonic()
        last_heard = wall0
        next_lag_report = wall0 + 1.0
        status_due = self._status_clock()
        while w.tick < end_tick:
            truth = self._send_tick()
            target = wall0 + (w.tick + 1) * tick_wall_s
            while True:  # take commands until this tick's wall slot is over
                now = time.monotonic()
                for m in conn.poll(parser):
                    if m.get_msgId() == MSG_ID_HIL_ACTUATOR_CONTROLS and m.time_usec <= w.time_usec:
                        last_heard = now
                        self._take(m)
                if now - last_heard > timeout_s:
                    raise LinkTimeout(f"any HIL_ACTUATOR_CONTROLS from {conn.peer} (free-running)", timeout_s)
                if now >= target:
                    break
                time.sleep(min(target - now, 0.0005))
            lag_s = (now - target) * speed  # simulated seconds behind the pace
            self.max_lag_s = max(self.max_lag_s, lag_s)
            if now >= next_lag_report:
                next_lag_report = now + 5.0
                if lag_s > 0.05 * speed:
                    achieved = (w.tick / self.options.world.imu_rate_hz) / (now - wall0)
                    log.warning("plant: %.2f s of simulated time behind the %gx pace "
                                "(achieved %.1fx): the host cannot keep up", lag_s, speed, achieved)
            act = self.last_good if self.last_good is not None else FAILSAFE
            w.apply(act)
            if self._recording:
                self.rows.append(_truth_row(truth) + (act.delta_left_rad, act.delta_right_rad,
                                                      act.voltage_v, float(self.last_good is not None)))
            w.advance()
            if status_due is not None:
                status_due = self._maybe_status(status_due, truth, lag_s)

    def _end_tick(self) -> float:
        d = self.options.duration_s
        return math.inf if d is None else round(d * self.options.world.imu_rate_hz)

    def _status_clock(self) -> float | None:
        return None if self._status is None or self.options.status_interval_s is None else time.monotonic()

    def _maybe_status(self, due: float, truth: TruthSample | None, lag_s: float) -> float:
        now = time.monotonic()
        if now < due:
            return due
        truth = truth if truth is not None else self.world.plant.truth()
        self._status(json.dumps({"t_s": round(truth.time_s, 3), "airspeed_mps": round(truth.airspeed_mps, 2),
                                 "altitude_m": round(truth.altitude_m, 2), "lag_s": round(lag_s, 3),
                                 "rejected": self.parser.stats.rejected}))
        return now + self.options.status_interval_s


def parse_listen_endpoint(text: str) -> Endpoint:
    """``parse_endpoint`` that also takes port 0 (any free port), which link.transport refuses."""
    head, sep, port = text.strip().rpartition(":")
    if sep and port == "0":
        return parse_endpoint(head + ":1")._replace(port=0)
    return parse_endpoint(text)


def _stats_text(stats: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in stats.items())


def write_record(path: str, rows: list[tuple], meta: dict) -> None:
    """Truth per tick (:data:`RECORD_COLUMNS`) to ``.npz`` or ``.csv`` (``link.record``)."""
    record.write_record(path, RECORD_COLUMNS, rows, meta)


read_record = record.read_record
