"""Packing and reading of the HIL link's slower messages in SI units, and the check of a command.

HIL_GPS (#113) from a :class:`GpsFix`, ATT_POS_MOCAP (#138) from a :class:`MocapFix`,
BATTERY_STATUS (#147) from a :class:`BatteryReading`, HIL_STATE_QUATERNION (#115) and HEARTBEAT
(#0) from SI values, through :mod:`link.codec`, and the three measurements read back from their
messages (``*_of``); :func:`validate_actuator_controls` names what is wrong with a
HIL_ACTUATOR_CONTROLS (#93) that must not reach the plant. The lockstep pair itself (HIL_SENSOR
and HIL_ACTUATOR_CONTROLS) is packed by :mod:`link.codec` directly, on the hot path. What the
messages mean: :mod:`link.contract`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

from common.units import G_MPS2

from . import codec
from .contract import (
    CONTROL_TOLERANCE, MAV_BATTERY_FUNCTION_ALL, MAV_BATTERY_TYPE_LIPO, MSG_ID_HIL_ACTUATOR_CONTROLS,
    N_CONTROLS,
)
from .mav import MAVLink, MAVLinkMessage, pack_message

Vec3 = tuple[float, float, float]

GPS_FIX_TYPE_3D_FIX = 3

_UINT16_UNKNOWN = 0xFFFF
_INT16 = (-32768, 32767)
_INT32 = (-(2**31), 2**31 - 1)
_INT16_UNKNOWN = 0x7FFF


def _vec3(v: Sequence[float]) -> Vec3:
    x, y, z = v  # raises on a wrong length
    return (float(x), float(y), float(z))


def _scaled_int(value: float, scale: float, lo: int, hi: int) -> int:
    """Round ``value * scale`` into an integer field, saturating rather than overflowing."""
    scaled = int(round(value * scale))  # ValueError/OverflowError on NaN/inf: the caller's bug
    return min(max(scaled, lo), hi)


def validate_actuator_controls(
    msg: MAVLinkMessage,
    ranges: Sequence[tuple[int, float, float]],
    tolerance: float = CONTROL_TOLERANCE,
) -> list[float] | str:
    """The 16 controls of a HIL_ACTUATOR_CONTROLS (#93), or the reason they must not be applied.

    ``ranges`` holds (index, low, high) of each used channel, in wire units. Rejects any
    non-finite channel (a NaN in an unused channel still means a broken sender) and any used
    channel outside its range by more than ``tolerance``; values within the tolerance are
    clamped into range, unused channels passed through. On a reason string the caller counts it
    (``FrameParser.count_rejected_command``) and keeps the last good command.
    """
    if msg.get_msgId() != MSG_ID_HIL_ACTUATOR_CONTROLS:
        return f"not HIL_ACTUATOR_CONTROLS but {msg.get_type()}"
    controls = list(msg.controls)
    for i, value in enumerate(controls):
        if not math.isfinite(value):
            return f"controls[{i}] = {value} is not finite"
    for i, lo, hi in ranges:
        if not 0 <= i < N_CONTROLS:
            raise ValueError(f"channel index {i} outside 0..{N_CONTROLS - 1}")
        value = controls[i]
        if value < lo - tolerance or value > hi + tolerance:
            return f"controls[{i}] = {value:.7g} outside [{lo:g}, {hi:g}]"
        controls[i] = min(max(value, lo), hi)
    return controls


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
    fix_type: int = GPS_FIX_TYPE_3D_FIX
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


def gps_of(msg: MAVLinkMessage) -> GpsFix:
    """The fix of a HIL_GPS (#113), SI (degrees, m MSL, m/s NED)."""
    return GpsFix(msg.time_usec, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3,
                  (msg.vn * 0.01, msg.ve * 0.01, msg.vd * 0.01),
                  eph_m=None if msg.eph == _UINT16_UNKNOWN else msg.eph * 0.01,
                  epv_m=None if msg.epv == _UINT16_UNKNOWN else msg.epv * 0.01,
                  satellites_visible=msg.satellites_visible, fix_type=msg.fix_type, gps_id=msg.id)


# ----------------------------------------------------------------------- ATT_POS_MOCAP (#138)


class MocapFix(NamedTuple):
    """One motion-capture fix: the rigid body's position in the local NED frame (origin on the
    floor at the home point, m) and its attitude (quaternion w x y z, body to NED), at
    ``time_usec``."""

    time_usec: int
    position_ned_m: Vec3
    quaternion: tuple[float, float, float, float]


_UNKNOWN_COVARIANCE = (math.nan,) + (0.0,) * 20   # the specification's "first element NaN: unknown"


def pack_att_pos_mocap(mav: MAVLink, fix: MocapFix) -> bytes:
    """ATT_POS_MOCAP (#138): position as float NED metres, the quaternion, no covariance."""
    x, y, z = fix.position_ned_m
    return codec.pack_att_pos_mocap(mav, fix.time_usec, fix.quaternion, x, y, z, _UNKNOWN_COVARIANCE)


def mocap_of(msg: MAVLinkMessage) -> MocapFix:
    """The fix of an ATT_POS_MOCAP (#138)."""
    w, x, y, z = msg.q
    return MocapFix(msg.time_usec, (msg.x, msg.y, msg.z), (w, x, y, z))


# ---------------------------------------------------------------------- BATTERY_STATUS (#147)


class BatteryReading(NamedTuple):
    """What a power module measures of the battery: terminal voltage (V), current drawn (A) and
    the charge drawn so far (mAh, its own count of the current). ``time_usec`` is the tick it
    was measured at (BATTERY_STATUS has no time field: a reader takes the HIL_SENSOR's it
    follows)."""

    time_usec: int
    voltage_v: float
    current_a: float
    consumed_mah: float


_UINT16_CELLS_UNUSED = (_UINT16_UNKNOWN,) * 9


def pack_battery_status(mav: MAVLink, reading: BatteryReading) -> bytes:
    """BATTERY_STATUS (#147) of a one-cell battery: the cell voltage in mV (the other nine cells
    'unused'), current in cA, charge consumed in mAh; temperature, energy and remaining charge
    unknown (the power module measures neither)."""
    return codec.pack_battery_status(
        mav, 0, MAV_BATTERY_FUNCTION_ALL, MAV_BATTERY_TYPE_LIPO, _INT16_UNKNOWN,
        (_scaled_int(reading.voltage_v, 1e3, 0, _UINT16_UNKNOWN - 1), *_UINT16_CELLS_UNUSED),
        _scaled_int(reading.current_a, 100.0, *_INT16), _scaled_int(reading.consumed_mah, 1.0, *_INT32),
        -1, -1)


def battery_of(msg: MAVLinkMessage, time_usec: int) -> BatteryReading:
    """The reading of a BATTERY_STATUS (#147), stamped ``time_usec``: the first cell's voltage
    (the battery's, for the one-cell pack of ``pack_battery_status``); current and charge NaN
    when the sender marks them unknown (-1)."""
    current = math.nan if msg.current_battery == -1 else msg.current_battery * 0.01
    consumed = math.nan if msg.current_consumed == -1 else float(msg.current_consumed)
    return BatteryReading(time_usec, msg.voltages[0] * 1e-3, current, consumed)


# --------------------------------------------------------------- HIL_STATE_QUATERNION (#115)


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
    to_mg = 1000.0 / G_MPS2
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
