"""The HIL messages of the lockstep link (PX4's simulator API) as typed, SI-unit values.

Plant -> node: HIL_SENSOR (#107) every IMU tick, HIL_GPS (#113) at the GPS rate,
HIL_STATE_QUATERNION (#115) as ground truth for logs and tests.
Node -> plant: HEARTBEAT (#0) first, then one HIL_ACTUATOR_CONTROLS (#93) per tick.

Channel map of HIL_ACTUATOR_CONTROLS.controls (the spec only says "-1 .. 1, channel
assignment depends on the simulated hardware"):

* flying wing: ``controls[LEFT_ELEVON]`` and ``controls[RIGHT_ELEVON]`` = deflection over
  maximum deflection, -1..1, trailing edge down positive; ``controls[MOTOR]`` = motor voltage
  over battery voltage, 0..1.
* quadrotor: ``controls[QUAD_MOTORS[i]]`` = V_i / V_batt, 0..1.
* unused channels 0.  Disarmed: 0 V and neutral surfaces.

A rejected command (NaN, inf, out of range) must not reach the plant: the plant counts it
with ``FrameParser.count_rejected_command`` and keeps applying the last good command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from pymavlink.dialects.v20 import common as mavlink2

from . import codec
from .mav import MAVLink, MAVLinkMessage, pack_message

Vec3 = tuple[float, float, float]

MSG_ID_HEARTBEAT = mavlink2.MAVLINK_MSG_ID_HEARTBEAT
MSG_ID_HIL_ACTUATOR_CONTROLS = mavlink2.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
MSG_ID_HIL_SENSOR = mavlink2.MAVLINK_MSG_ID_HIL_SENSOR
MSG_ID_HIL_GPS = mavlink2.MAVLINK_MSG_ID_HIL_GPS
MSG_ID_HIL_STATE_QUATERNION = mavlink2.MAVLINK_MSG_ID_HIL_STATE_QUATERNION

# HIL_SENSOR_UPDATED_FLAGS
UPDATED_ACCEL = (
    mavlink2.HIL_SENSOR_UPDATED_XACC | mavlink2.HIL_SENSOR_UPDATED_YACC | mavlink2.HIL_SENSOR_UPDATED_ZACC
)
UPDATED_GYRO = (
    mavlink2.HIL_SENSOR_UPDATED_XGYRO | mavlink2.HIL_SENSOR_UPDATED_YGYRO | mavlink2.HIL_SENSOR_UPDATED_ZGYRO
)
UPDATED_MAG = (
    mavlink2.HIL_SENSOR_UPDATED_XMAG | mavlink2.HIL_SENSOR_UPDATED_YMAG | mavlink2.HIL_SENSOR_UPDATED_ZMAG
)
UPDATED_ABS_PRESSURE = mavlink2.HIL_SENSOR_UPDATED_ABS_PRESSURE
UPDATED_DIFF_PRESSURE = mavlink2.HIL_SENSOR_UPDATED_DIFF_PRESSURE
UPDATED_PRESSURE_ALT = mavlink2.HIL_SENSOR_UPDATED_PRESSURE_ALT
UPDATED_TEMPERATURE = mavlink2.HIL_SENSOR_UPDATED_TEMPERATURE
#: "full reset of attitude/position/velocities/etc was performed in sim"
UPDATED_RESET = mavlink2.HIL_SENSOR_UPDATED_RESET

MAV_MODE_FLAG_SAFETY_ARMED = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP = mavlink2.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP

N_CONTROLS = 16
LEFT_ELEVON = 0
RIGHT_ELEVON = 1
MOTOR = 2
WING_RANGES: tuple[tuple[float, float], ...] = ((-1.0, 1.0), (-1.0, 1.0), (0.0, 1.0))
QUAD_MOTORS = (0, 1, 2, 3)
QUAD_RANGES: tuple[tuple[float, float], ...] = ((0.0, 1.0),) * 4
CONTROL_TOLERANCE = 1e-6

STANDARD_GRAVITY_MPS2 = 9.80665  # HIL_STATE_QUATERNION accelerations are in mG

_UINT16_UNKNOWN = 0xFFFF
_INT16 = (-32768, 32767)
_INT32 = (-(2**31), 2**31 - 1)


def _vec3(v: Sequence[float]) -> Vec3:
    x, y, z = v  # raises on a wrong length
    return (float(x), float(y), float(z))


def _scaled_int(value: float, scale: float, lo: int, hi: int) -> int:
    """Round ``value * scale`` into an integer field, saturating rather than overflowing."""
    scaled = int(round(value * scale))  # ValueError/OverflowError on NaN/inf: the caller's bug
    return min(max(scaled, lo), hi)


def _require(msg: MAVLinkMessage, msg_id: int) -> None:
    if msg.get_msgId() != msg_id:
        raise ValueError(f"expected message id {msg_id}, got {msg.get_type()}")


# --------------------------------------------------------------------------- HIL_SENSOR (#107)


@dataclass(frozen=True)
class ImuSample:
    """One HIL_SENSOR (#107): IMU, magnetometer and barometer of the simulated vehicle.

    ``accel_mps2`` is specific force in body FRD (z = -9.81 at rest), ``gyro_radps`` body
    rates.  An optional sensor that did not produce a new value this tick is None and its
    ``fields_updated`` bits are clear (HIL_SENSOR_UPDATED_FLAGS).  There is no differential
    pressure field: the aircraft has no pitot, so that bit is never set.

    ``fields_updated`` left as None is derived (accel and gyro bits always set); if given it
    must agree with which optional fields are None.
    """

    time_usec: int
    accel_mps2: Vec3
    gyro_radps: Vec3
    mag_gauss: Vec3 | None = None
    abs_pressure_hpa: float | None = None
    pressure_alt_m: float | None = None
    temperature_degc: float | None = None
    fields_updated: int | None = None  # always an int after construction
    sensor_id: int = 0

    def __post_init__(self) -> None:
        if self.time_usec < 0:
            raise ValueError(f"time_usec must be >= 0, got {self.time_usec}")
        set_ = object.__setattr__  # frozen: normalise once at construction
        set_(self, "accel_mps2", _vec3(self.accel_mps2))
        set_(self, "gyro_radps", _vec3(self.gyro_radps))
        if self.mag_gauss is not None:
            set_(self, "mag_gauss", _vec3(self.mag_gauss))
        optional_bits = 0
        for value, bits in (
            (self.mag_gauss, UPDATED_MAG),
            (self.abs_pressure_hpa, UPDATED_ABS_PRESSURE),
            (self.pressure_alt_m, UPDATED_PRESSURE_ALT),
            (self.temperature_degc, UPDATED_TEMPERATURE),
        ):
            if value is not None:
                optional_bits |= bits
        if self.fields_updated is None:
            set_(self, "fields_updated", UPDATED_ACCEL | UPDATED_GYRO | optional_bits)
            return
        flags = self.fields_updated
        if flags & UPDATED_DIFF_PRESSURE:
            raise ValueError("fields_updated has DIFF_PRESSURE set but this aircraft has no pitot")
        optional_mask = UPDATED_MAG | UPDATED_ABS_PRESSURE | UPDATED_PRESSURE_ALT | UPDATED_TEMPERATURE
        if flags & optional_mask != optional_bits:
            raise ValueError(
                f"fields_updated {flags:#x} disagrees with the fields present ({optional_bits:#x})"
            )
        allowed = UPDATED_ACCEL | UPDATED_GYRO | optional_mask | UPDATED_RESET
        if flags & ~allowed:
            raise ValueError(f"fields_updated {flags:#x} has unknown bits")

    @property
    def accel_updated(self) -> bool:
        return self.fields_updated & UPDATED_ACCEL == UPDATED_ACCEL  # type: ignore[operator]

    @property
    def gyro_updated(self) -> bool:
        return self.fields_updated & UPDATED_GYRO == UPDATED_GYRO  # type: ignore[operator]

    @property
    def finite(self) -> bool:
        """All present values are finite (a NaN sample must not reach an estimator)."""
        values = [*self.accel_mps2, *self.gyro_radps, *(self.mag_gauss or ())]
        values += [v for v in (self.abs_pressure_hpa, self.pressure_alt_m, self.temperature_degc) if v is not None]
        return all(math.isfinite(v) for v in values)


def pack_hil_sensor(mav: MAVLink, sample: ImuSample) -> bytes:
    """HIL_SENSOR (#107) frame.  Fields not updated this tick are sent as 0 with their bit clear."""
    ax, ay, az = sample.accel_mps2
    gx, gy, gz = sample.gyro_radps
    mx, my, mz = sample.mag_gauss if sample.mag_gauss is not None else (0.0, 0.0, 0.0)
    return codec.pack_hil_sensor(
        mav,
        sample.time_usec,
        ax, ay, az,
        gx, gy, gz,
        mx, my, mz,
        sample.abs_pressure_hpa if sample.abs_pressure_hpa is not None else 0.0,
        0.0,  # diff_pressure: no pitot
        sample.pressure_alt_m if sample.pressure_alt_m is not None else 0.0,
        sample.temperature_degc if sample.temperature_degc is not None else 0.0,
        sample.fields_updated,
        sample.sensor_id,
    )  # fmt: skip


def decode_hil_sensor(msg: MAVLinkMessage) -> ImuSample:
    """ImuSample from a HIL_SENSOR (#107).

    Optional fields whose bits are clear become None (the magnetometer only if all three axis
    bits are set); a peer's DIFF_PRESSURE bit is dropped, since we model no pitot.
    """
    _require(msg, MSG_ID_HIL_SENSOR)
    flags = msg.fields_updated
    kept = flags & (UPDATED_ACCEL | UPDATED_GYRO | UPDATED_RESET)
    mag = None
    if flags & UPDATED_MAG == UPDATED_MAG:
        mag = (msg.xmag, msg.ymag, msg.zmag)
        kept |= UPDATED_MAG
    abs_pressure = pressure_alt = temperature = None
    if flags & UPDATED_ABS_PRESSURE:
        abs_pressure = msg.abs_pressure
        kept |= UPDATED_ABS_PRESSURE
    if flags & UPDATED_PRESSURE_ALT:
        pressure_alt = msg.pressure_alt
        kept |= UPDATED_PRESSURE_ALT
    if flags & UPDATED_TEMPERATURE:
        temperature = msg.temperature
        kept |= UPDATED_TEMPERATURE
    return ImuSample(
        time_usec=msg.time_usec,
        accel_mps2=(msg.xacc, msg.yacc, msg.zacc),
        gyro_radps=(msg.xgyro, msg.ygyro, msg.zgyro),
        mag_gauss=mag,
        abs_pressure_hpa=abs_pressure,
        pressure_alt_m=pressure_alt,
        temperature_degc=temperature,
        fields_updated=kept,
        sensor_id=msg.id,
    )


# ------------------------------------------------------------- HIL_ACTUATOR_CONTROLS (#93)


@dataclass(frozen=True)
class ActuatorCommand:
    """One HIL_ACTUATOR_CONTROLS (#93): the node's answer to a tick.

    ``controls`` is padded with zeros to 16 channels (channel map in the module docstring);
    ``mode`` carries MAV_MODE_FLAG bits (128 = armed), ``flags`` HIL_ACTUATOR_CONTROLS_FLAGS
    (1 = lockstep).
    """

    time_usec: int
    controls: tuple[float, ...] = (0.0,) * N_CONTROLS
    mode: int = 0
    flags: int = HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP

    def __post_init__(self) -> None:
        if self.time_usec < 0:
            raise ValueError(f"time_usec must be >= 0, got {self.time_usec}")
        if len(self.controls) > N_CONTROLS:
            raise ValueError(f"at most {N_CONTROLS} controls, got {len(self.controls)}")
        if not 0 <= self.mode <= 0xFF:
            raise ValueError(f"mode is a uint8, got {self.mode}")
        if not 0 <= self.flags < 2**64:
            raise ValueError(f"flags is a uint64, got {self.flags}")
        controls = tuple(float(c) for c in self.controls)
        object.__setattr__(self, "controls", controls + (0.0,) * (N_CONTROLS - len(controls)))

    @property
    def armed(self) -> bool:
        return bool(self.mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def lockstep(self) -> bool:
        return bool(self.flags & HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)


def pack_actuator_controls(mav: MAVLink, cmd: ActuatorCommand) -> bytes:
    """HIL_ACTUATOR_CONTROLS (#93) frame."""
    return codec.pack_hil_actuator_controls(mav, cmd.time_usec, cmd.controls, cmd.mode, cmd.flags)


def validate_actuator_controls(
    msg: MAVLinkMessage,
    n_channels: int,
    ranges: Sequence[tuple[float, float]],
    tolerance: float = CONTROL_TOLERANCE,
) -> ActuatorCommand | str:
    """The command in a HIL_ACTUATOR_CONTROLS (#93), or the reason it must not be applied.

    Rejects any non-finite channel (a NaN in an unused channel still means a broken sender)
    and any used channel (the first ``n_channels``) outside ``ranges[i]`` by more than
    ``tolerance``; values within the tolerance are clamped into range.  Unused channels are
    passed through unchecked otherwise.  On a reason string the caller counts it
    (``FrameParser.count_rejected_command``) and keeps the last good command.
    """
    if not 0 <= n_channels <= N_CONTROLS or len(ranges) < n_channels:
        raise ValueError(f"need 0..{N_CONTROLS} channels with a range each, got {n_channels}, {len(ranges)}")
    if msg.get_msgId() != MSG_ID_HIL_ACTUATOR_CONTROLS:
        return f"not HIL_ACTUATOR_CONTROLS but {msg.get_type()}"
    raw = msg.controls
    controls = list(raw)
    for i, value in enumerate(raw):
        if not math.isfinite(value):
            return f"controls[{i}] = {value} is not finite"
        if i < n_channels:
            lo, hi = ranges[i]
            if value < lo - tolerance or value > hi + tolerance:
                return f"controls[{i}] = {value:.7g} outside [{lo:g}, {hi:g}]"
            controls[i] = min(max(value, lo), hi)
    return ActuatorCommand(msg.time_usec, tuple(controls), msg.mode, msg.flags)


# ---------------------------------------------------------------------------- HIL_GPS (#113)


@dataclass(frozen=True)
class GpsFix:
    """One HIL_GPS (#113) in SI units.

    ``eph_m``/``epv_m``: the spec calls the fields HDOP/VDOP x 100; PX4's simulator reads them
    as horizontal/vertical accuracy in cm, and we follow PX4 (metres here).  None = unknown
    (UINT16_MAX on the wire).  Ground speed and course are derived from ``vel_ned_mps``.
    """

    time_usec: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: Vec3
    eph_m: float | None = 1.0
    epv_m: float | None = 1.5
    satellites_visible: int = 10
    fix_type: int = mavlink2.GPS_FIX_TYPE_3D_FIX
    gps_id: int = 0

    def __post_init__(self) -> None:
        if not -90.0 <= self.lat_deg <= 90.0 or not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"bad position lat {self.lat_deg} lon {self.lon_deg}")
        object.__setattr__(self, "vel_ned_mps", _vec3(self.vel_ned_mps))

    @property
    def ground_speed_mps(self) -> float:
        return math.hypot(self.vel_ned_mps[0], self.vel_ned_mps[1])

    @property
    def course_deg(self) -> float | None:
        """Course over ground 0..360, None below 1 cm/s where it is undefined."""
        if self.ground_speed_mps < 0.01:
            return None
        return math.degrees(math.atan2(self.vel_ned_mps[1], self.vel_ned_mps[0])) % 360.0


def _accuracy_field(value_m: float | None) -> int:
    return _UINT16_UNKNOWN if value_m is None else _scaled_int(value_m, 100.0, 0, _UINT16_UNKNOWN - 1)


def pack_hil_gps(mav: MAVLink, fix: GpsFix) -> bytes:
    """HIL_GPS (#113): lat/lon degE7, alt mm MSL, velocities cm/s NED, course cdeg."""
    vn, ve, vd = fix.vel_ned_mps
    course = fix.course_deg
    return codec.pack_hil_gps(
        mav,
        fix.time_usec,
        fix.fix_type,
        _scaled_int(fix.lat_deg, 1e7, *_INT32),
        _scaled_int(fix.lon_deg, 1e7, *_INT32),
        _scaled_int(fix.alt_msl_m, 1e3, *_INT32),
        _accuracy_field(fix.eph_m),
        _accuracy_field(fix.epv_m),
        _scaled_int(fix.ground_speed_mps, 100.0, 0, _UINT16_UNKNOWN - 1),
        _scaled_int(vn, 100.0, *_INT16),
        _scaled_int(ve, 100.0, *_INT16),
        _scaled_int(vd, 100.0, *_INT16),
        _UINT16_UNKNOWN if course is None else _scaled_int(course, 100.0, 0, 35999),
        min(max(fix.satellites_visible, 0), 255),
        fix.gps_id,
    )


def decode_hil_gps(msg: MAVLinkMessage) -> GpsFix:
    """GpsFix from a HIL_GPS (#113); the wire's vel and cog are ignored (derived from vn, ve)."""
    _require(msg, MSG_ID_HIL_GPS)
    return GpsFix(
        time_usec=msg.time_usec,
        lat_deg=msg.lat * 1e-7,
        lon_deg=msg.lon * 1e-7,
        alt_msl_m=msg.alt * 1e-3,
        vel_ned_mps=(msg.vn * 0.01, msg.ve * 0.01, msg.vd * 0.01),
        eph_m=None if msg.eph == _UINT16_UNKNOWN else msg.eph * 0.01,
        epv_m=None if msg.epv == _UINT16_UNKNOWN else msg.epv * 0.01,
        satellites_visible=msg.satellites_visible,
        fix_type=msg.fix_type,
        gps_id=msg.id,
    )


# --------------------------------------------------------------- HIL_STATE_QUATERNION (#115)


@dataclass(frozen=True)
class TruthState:
    """Ground truth from a HIL_STATE_QUATERNION (#115); logs and tests only, never control.

    ``quaternion_wxyz`` rotates body FRD into NED; ``vel_ned_mps`` is ground velocity NED
    (down positive, as PX4 reads vz); ``accel_mps2`` body specific force (mG on the wire, so
    resolution 9.8e-3 m/s^2 and saturation at +-32.7 g); airspeeds cm/s on the wire.
    """

    time_usec: int
    quaternion_wxyz: tuple[float, float, float, float]
    rates_radps: Vec3
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_mps: Vec3
    ind_airspeed_mps: float
    true_airspeed_mps: float
    accel_mps2: Vec3


def pack_hil_state_quaternion(
    mav: MAVLink,
    time_usec: int,
    quaternion: Sequence[float],
    rates_radps: Sequence[float],
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    vel_ned_mps: Sequence[float],
    ind_airspeed_mps: float,
    true_airspeed_mps: float,
    accel_mps2: Sequence[float],
) -> bytes:
    """HIL_STATE_QUATERNION (#115) frame; ``quaternion`` in (w, x, y, z) order."""
    w, x, y, z = quaternion
    p, q, r = rates_radps
    vn, ve, vd = vel_ned_mps
    ax, ay, az = accel_mps2
    to_mg = 1000.0 / STANDARD_GRAVITY_MPS2
    return codec.pack_hil_state_quaternion(
        mav,
        time_usec,
        (float(w), float(x), float(y), float(z)),
        float(p), float(q), float(r),
        _scaled_int(lat_deg, 1e7, *_INT32),
        _scaled_int(lon_deg, 1e7, *_INT32),
        _scaled_int(alt_m, 1e3, *_INT32),
        _scaled_int(vn, 100.0, *_INT16),
        _scaled_int(ve, 100.0, *_INT16),
        _scaled_int(vd, 100.0, *_INT16),
        _scaled_int(ind_airspeed_mps, 100.0, 0, 0xFFFF),
        _scaled_int(true_airspeed_mps, 100.0, 0, 0xFFFF),
        _scaled_int(ax, to_mg, *_INT16),
        _scaled_int(ay, to_mg, *_INT16),
        _scaled_int(az, to_mg, *_INT16),
    )  # fmt: skip


def pack_truth_state(mav: MAVLink, state: TruthState) -> bytes:
    """HIL_STATE_QUATERNION (#115) frame from a TruthState."""
    return pack_hil_state_quaternion(
        mav,
        state.time_usec,
        state.quaternion_wxyz,
        state.rates_radps,
        state.lat_deg,
        state.lon_deg,
        state.alt_m,
        state.vel_ned_mps,
        state.ind_airspeed_mps,
        state.true_airspeed_mps,
        state.accel_mps2,
    )


def decode_hil_state_quaternion(msg: MAVLinkMessage) -> TruthState:
    """TruthState from a HIL_STATE_QUATERNION (#115)."""
    _require(msg, MSG_ID_HIL_STATE_QUATERNION)
    w, x, y, z = msg.attitude_quaternion
    to_mps2 = STANDARD_GRAVITY_MPS2 / 1000.0
    return TruthState(
        time_usec=msg.time_usec,
        quaternion_wxyz=(w, x, y, z),
        rates_radps=(msg.rollspeed, msg.pitchspeed, msg.yawspeed),
        lat_deg=msg.lat * 1e-7,
        lon_deg=msg.lon * 1e-7,
        alt_m=msg.alt * 1e-3,
        vel_ned_mps=(msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01),
        ind_airspeed_mps=msg.ind_airspeed * 0.01,
        true_airspeed_mps=msg.true_airspeed * 0.01,
        accel_mps2=(msg.xacc * to_mps2, msg.yacc * to_mps2, msg.zacc * to_mps2),
    )


# ------------------------------------------------------------------------- HEARTBEAT (#0)


def pack_heartbeat(
    mav: MAVLink,
    mav_type: int,
    autopilot: int,
    base_mode: int,
    custom_mode: int,
    system_status: int,
) -> bytes:
    """HEARTBEAT (#0) frame (mavlink_version is filled in by pymavlink)."""
    msg = mav.heartbeat_encode(mav_type, autopilot, base_mode, custom_mode, system_status)
    return pack_message(mav, msg)
