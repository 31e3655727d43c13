"""What a ground station sees: each telemetry message packed from the node's latest snapshot.

Field semantics from common.xml (``mavlink/message_definitions/v1.0/common.xml``) and as
QGroundControl reads them (``src/Vehicle/Vehicle.cc``, ``src/Vehicle/FactGroups``):

* HEARTBEAT: the airframe's MAV_TYPE, MAV_AUTOPILOT_PX4, PX4's custom mode, the armed bit,
  STANDBY/ACTIVE/CRITICAL (a failsafe);
* SYS_STATUS: the sensors the node has (IMU, magnetometer, barometer and GPS are sent by the
  plant; the node flies on the IMU alone), their health (the plant link alive), the law's
  loops, the pre-arm bit (QGC's "ready to fly"), the battery as the node knows it, the link's
  shed fraction as drop_rate_comm;
* ATTITUDE, ATTITUDE_QUATERNION: the estimate's roll, pitch, rates and heading (the wing's
  observer has none: the GPS course);
* GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ALTITUDE: the estimate's position (the quadrotor's)
  or else the GPS's fix (the wing's), home the field; GPS_RAW_INT: the fix;
* VFR_HUD: airspeed = the estimate's (the wing's observer's û: no pitot, the propeller is the
  probe);
* NAV_CONTROLLER_OUTPUT: the references the law flies;
* BATTERY_STATUS: the pack as the node knows it (``GcsProfile.battery``): without a battery
  sensor its nominal voltage in cell 0, current and remaining unknown (-1);
* HOME_POSITION, EXTENDED_SYS_STATE (on the ground or in the air), MISSION_CURRENT.

Rates (MAV_CMD_SET_MESSAGE_INTERVAL) are per client.
"""

from __future__ import annotations

import math
import struct
from typing import Any

from common.earth import EARTH_RADIUS_M, HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG
from common.frames import attitude_quaternion
from controller.gcs import px4
from controller.gcs.messages import Snapshot
from controller.gcs.profile import BatteryState, VehicleView
from link.mav import MAVLink, MAVLinkMessage, pack_message
from pymavlink.dialects.v20 import common as mavlink2

#: default interval of each stream, seconds (None: on request only)
DEFAULT_INTERVALS_S: dict[int, float | None] = {
    px4.MSG_HEARTBEAT: 1.0,
    px4.MSG_SYS_STATUS: 1.0,
    px4.MSG_ATTITUDE: 0.05,
    px4.MSG_ATTITUDE_QUATERNION: 0.1,
    px4.MSG_GLOBAL_POSITION_INT: 0.1,
    px4.MSG_LOCAL_POSITION_NED: 0.1,
    px4.MSG_VFR_HUD: 0.25,
    px4.MSG_GPS_RAW_INT: 0.5,
    px4.MSG_ALTITUDE: 0.25,
    px4.MSG_NAV_CONTROLLER_OUTPUT: 0.25,
    px4.MSG_BATTERY_STATUS: 1.0,
    px4.MSG_EXTENDED_SYS_STATE: 1.0,
    px4.MSG_HOME_POSITION: 2.0,
    px4.MSG_MISSION_CURRENT: 1.0,
}
#: what REQUEST_MESSAGE may ask for besides the streams
ON_REQUEST = (px4.MSG_AUTOPILOT_VERSION, px4.MSG_PROTOCOL_VERSION, px4.MSG_MESSAGE_INTERVAL)

FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | px4.FIRMWARE_VERSION_TYPE_OFFICIAL
"""PX4 1.15.0: the release whose ground-station behaviour this link follows (QGroundControl
warns for a PX4 older than 1.4.1); the program's own version is in middleware_sw_version."""
MIDDLEWARE_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | px4.FIRMWARE_VERSION_TYPE_OFFICIAL
"""flightnode 0.1.0"""

CAPABILITIES = px4.CAP_MISSION_INT | px4.CAP_COMMAND_INT | px4.CAP_PARAM_ENCODE_BYTEWISE | px4.CAP_MAVLINK2
"""What the link does: missions and commands as *_INT, byte-wise parameters, MAVLink 2, and
(``SETPOINT_CAPABILITIES``) the offboard setpoints the airframe takes. Not: FTP, fences or rally
points (not answered, so not claimed), flight termination."""
SETPOINT_CAPABILITIES = {"SET_ATTITUDE_TARGET": px4.CAP_SET_ATTITUDE_TARGET,
                         "SET_POSITION_TARGET_LOCAL_NED": px4.CAP_SET_POSITION_TARGET_LOCAL_NED}

_UINT16_MAX = 0xFFFF


class ProtocolVersionMessage(MAVLinkMessage):
    """PROTOCOL_VERSION (#300), which pymavlink 2.4.50's common dialect lacks (px4.py has the
    layout and the CRC_EXTRA from common.xml): version 200, min 100, max 200, hashes 0. Without
    it QGroundControl falls back to MAVLink 1 (its Vehicle::_protocolVersionTimeout)."""

    id = px4.MSG_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    crc_extra = px4.PROTOCOL_VERSION_CRC_EXTRA
    _layout = struct.Struct("<HHH8s8s")

    def __init__(self, version: int = 200, min_version: int = 100, max_version: int = 200) -> None:
        super().__init__(self.id, self.msgname)
        self._fieldnames = ["version", "min_version", "max_version", "spec_version_hash",
                            "library_version_hash"]
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = self.library_version_hash = bytes(8)

    def pack(self, mav: MAVLink, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self._layout.pack(
            self.version, self.min_version, self.max_version, self.spec_version_hash,
            self.library_version_hash), force_mavlink1=force_mavlink1)


def _clamp_int(value: float, lo: int, hi: int) -> int:
    if not math.isfinite(value):
        return lo
    return min(max(int(round(value)), lo), hi)


def _millivolts(voltage_v: float) -> int:
    """A battery voltage as MAVLink sends it (UINT16_MAX: unknown)."""
    return _clamp_int(voltage_v * 1000.0, 0, _UINT16_MAX - 1) if math.isfinite(voltage_v) else _UINT16_MAX


class Telemetry:
    """Packs each message of the streams from a snapshot (``frame(msg_id, …)``)."""

    def __init__(self, mav: MAVLink, mav_type: int, profile: Any, design: Any) -> None:
        self.mav = mav
        self.mav_type = mav_type
        self.profile = profile
        self.design = design
        self.mission_count = 0

    # the time of a message: the simulated time since the flight began, as PX4's SITL does
    @staticmethod
    def _boot_ms(s: Snapshot | None) -> int:
        return 0 if s is None else int(s.sim_s * 1000.0) & 0xFFFFFFFF

    def pack(self, msg: MAVLinkMessage) -> bytes:
        return pack_message(self.mav, msg)

    def heartbeat(self, commander: Any) -> bytes:
        return self.pack(self.mav.heartbeat_encode(
            self.mav_type, px4.MAV_AUTOPILOT_PX4, commander.base_mode(), commander.custom_mode(),
            commander.system_status()))

    def frame(self, msg_id: int, s: Snapshot | None, commander: Any, link_stats: dict) -> bytes | None:
        """The frame of stream ``msg_id`` now (None: nothing to say yet, e.g. no GPS fix)."""
        mav = self.mav
        if msg_id == px4.MSG_HEARTBEAT:
            return self.heartbeat(commander)
        if msg_id == px4.MSG_SYS_STATUS:
            return self._sys_status(s, commander, link_stats)
        if msg_id == px4.MSG_HOME_POSITION:
            return self.home_position()
        if msg_id == px4.MSG_MISSION_CURRENT:
            n = self.mission_count
            return self.pack(mav.mission_current_encode(0, n if n else _UINT16_MAX,
                                                        2 if n else 1, 0))   # NOT_STARTED / NO_MISSION
        if msg_id == px4.MSG_AUTOPILOT_VERSION:
            return self.autopilot_version(commander)
        if msg_id == px4.MSG_PROTOCOL_VERSION:
            return self.pack(ProtocolVersionMessage())
        if s is None:
            return None
        view: VehicleView = self.profile.view(self.design, s.estimate, s.reference, s.command)
        if msg_id == px4.MSG_EXTENDED_SYS_STATE:
            return self.pack(mav.extended_sys_state_encode(
                0, px4.LANDED_STATE_ON_GROUND if view.landed else px4.LANDED_STATE_IN_AIR))
        boot_ms = self._boot_ms(s)
        g = s.gps
        yaw = view.yaw_rad
        if yaw is None:   # no heading estimated: the GPS's course (below 1 m/s it means nothing)
            yaw = 0.0
            if g is not None and g[7] > 100:
                yaw = math.radians(g[11] * 0.01)
        yaw = math.remainder(yaw, 2.0 * math.pi)
        heading_cdeg = int(round(math.degrees(yaw) * 100.0)) % 36000
        if msg_id == px4.MSG_ATTITUDE:
            p, q, r = view.rates_radps
            return self.pack(mav.attitude_encode(boot_ms, view.roll_rad, view.pitch_rad, yaw, p, q, r))
        if msg_id == px4.MSG_ATTITUDE_QUATERNION:
            w, x, y, z = attitude_quaternion(view.roll_rad, view.pitch_rad, yaw)
            p, q, r = view.rates_radps
            return self.pack(mav.attitude_quaternion_encode(boot_ms, w, x, y, z, p, q, r))
        # the position: the estimate's when it has one, else the GPS's fix
        position = view.position_ned_m
        velocity = view.velocity_ned_mps or (0.0, 0.0, 0.0)
        if position is None and g is not None:
            position = (*_local_ne(g[2] * 1e-7, g[3] * 1e-7), -(g[4] * 1e-3 - HOME_ALT_M))
            velocity = (g[8] * 0.01, g[9] * 0.01, g[10] * 0.01)
        if msg_id == px4.MSG_VFR_HUD:
            ground, alt_m, climb = 0.0, 0.0, 0.0
            if position is not None:
                ground, alt_m, climb = math.hypot(velocity[0], velocity[1]), HOME_ALT_M - position[2], -velocity[2]
            return self.pack(mav.vfr_hud_encode(view.airspeed_mps, ground, heading_cdeg // 100,
                                                _clamp_int(100.0 * view.throttle, 0, 100), alt_m, climb))
        if msg_id == px4.MSG_NAV_CONTROLLER_OUTPUT:
            nav_roll = math.degrees(view.nav_roll_rad) if math.isfinite(view.nav_roll_rad) else 0.0
            nav_pitch = math.degrees(view.nav_pitch_rad) if math.isfinite(view.nav_pitch_rad) else 0.0
            return self.pack(mav.nav_controller_output_encode(
                nav_roll, nav_pitch, heading_cdeg // 100, 0, 0, 0.0,
                view.airspeed_error_mps if math.isfinite(view.airspeed_error_mps) else 0.0, 0.0))
        if msg_id == px4.MSG_BATTERY_STATUS:
            return self._battery(self.profile.battery(self.design, s.battery, s.command))
        if msg_id == px4.MSG_GPS_RAW_INT:
            if g is None:
                return None
            time_usec, fix, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog, sats = g
            return self.pack(mav.gps_raw_int_encode(time_usec, fix, lat, lon, alt, eph, epv, vel,
                                                    cog, sats))
        if position is None or not all(math.isfinite(v) for v in (*position, *velocity)):
            return None
        north, east, down = position
        if msg_id == px4.MSG_LOCAL_POSITION_NED:
            return self.pack(mav.local_position_ned_encode(boot_ms, north, east, down, *velocity))
        amsl = HOME_ALT_M - down
        if msg_id == px4.MSG_GLOBAL_POSITION_INT:
            if view.position_ned_m is None:   # the fix as it came
                lat, lon, alt_mm = g[2], g[3], g[4]
            else:
                lat_deg, lon_deg = _lat_lon(north, east)
                lat, lon, alt_mm = int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), int(round(amsl * 1000))
            speed = math.hypot(velocity[0], velocity[1])
            return self.pack(mav.global_position_int_encode(
                boot_ms, lat, lon, alt_mm, alt_mm - int(HOME_ALT_M * 1000),
                *(_clamp_int(100.0 * v, -32768, 32767) for v in velocity),
                heading_cdeg if view.yaw_rad is not None or speed > 1.0 else _UINT16_MAX))
        if msg_id == px4.MSG_ALTITUDE:
            t_usec = int(s.sim_s * 1e6)
            return self.pack(mav.altitude_encode(t_usec, amsl, amsl, -down, -down, -1000.5, -1.0))
        return None

    def _sys_status(self, s: Snapshot | None, commander: Any, link_stats: dict) -> bytes:
        present = self.profile.sensors(self.design) | (px4.SENSOR_RC_RECEIVER if commander.sticks_heard_s is not None else 0)
        enabled = present
        health = 0
        if commander.plant_alive():   # the sensors come from the plant: healthy while it answers
            health = present & ~(px4.SENSOR_PREARM_CHECK | px4.SENSOR_AHRS | px4.SENSOR_RC_RECEIVER)
            if s is not None and s.engaged:
                health |= px4.SENSOR_AHRS
            if commander.sticks_heard_s is not None and commander.failsafe != "sticks lost":
                health |= px4.SENSOR_RC_RECEIVER
        if commander.prearm_failure() is None:
            health |= px4.SENSOR_PREARM_CHECK
        battery: BatteryState = self.profile.battery(self.design, s.battery if s else None,
                                                     s.command if s else None)
        received = max(link_stats.get("received", 0), 1)
        drop = _clamp_int(10000.0 * link_stats.get("shed", 0) / (received + link_stats.get("shed", 0)), 0, 10000)
        return self.pack(self.mav.sys_status_encode(
            present, enabled, health, 0, _millivolts(battery.voltage_v),
            -1 if battery.current_a is None else _clamp_int(battery.current_a * 100.0, -1, 32767),
            -1 if battery.remaining_frac is None else _clamp_int(100.0 * battery.remaining_frac, 0, 100),
            drop, _clamp_int(link_stats.get("bad", 0), 0, _UINT16_MAX), 0, 0, 0, 0))

    def _battery(self, b: BatteryState) -> bytes:
        # the pack voltage in cell 0 when the cells are not measured (common.xml BATTERY_STATUS)
        voltages = [_millivolts(b.voltage_v)] + [_UINT16_MAX] * 9
        return self.pack(self.mav.battery_status_encode(
            0, 1, 1, 32767, voltages,                       # id, ALL, LIPO, temperature unknown
            -1 if b.current_a is None else _clamp_int(b.current_a * 100.0, -1, 32767),
            -1, -1,
            -1 if b.remaining_frac is None else _clamp_int(100.0 * b.remaining_frac, 0, 100),
            0, 1 if b.measured else 0))                     # time remaining n/a; charge OK / undefined

    def home_position(self) -> bytes:
        return self.pack(self.mav.home_position_encode(
            int(round(HOME_LAT_DEG * 1e7)), int(round(HOME_LON_DEG * 1e7)), int(round(HOME_ALT_M * 1000)),
            0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0))

    def autopilot_version(self, commander: Any) -> bytes:
        caps = CAPABILITIES
        for kind in self.profile.offboard_messages:
            caps |= SETPOINT_CAPABILITIES[kind]
        return self.pack(self.mav.autopilot_version_encode(
            caps, FLIGHT_SW_VERSION, MIDDLEWARE_SW_VERSION, 0, 0, [0] * 8, [0] * 8, [0] * 8,
            0, 0, 0))

    def statustext(self, severity: int, text: str, text_id: int) -> list[bytes]:
        """One STATUSTEXT, or its chunks (50 characters each, sharing ``text_id``, the last one
        shorter, or an empty one after an exact multiple of 50: common.xml)."""
        data = text.encode("ascii", errors="replace")
        if len(data) <= 50:
            return [self.pack(self.mav.statustext_encode(severity, data))]
        chunks = [data[i:i + 50] for i in range(0, len(data), 50)]
        if len(chunks[-1]) == 50:
            chunks.append(b"")
        return [self.pack(self.mav.statustext_encode(severity, c, text_id & 0xFFFF or 1, k))
                for k, c in enumerate(chunks[:255])]

    def command_ack(self, command: int, result: int, target_system: int, target_component: int,
                    progress: int = 0) -> bytes:
        return self.pack(self.mav.command_ack_encode(command, result, progress, 0, target_system,
                                                     target_component))


def _local_ne(lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """North and east of the home field, metres (flat earth: the flights stay within km)."""
    north = math.radians(lat_deg - HOME_LAT_DEG) * EARTH_RADIUS_M
    east = math.radians(lon_deg - HOME_LON_DEG) * EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT_DEG))
    return north, east


def _lat_lon(north_m: float, east_m: float) -> tuple[float, float]:
    """The latitude and longitude (degrees) of a point north and east of the home field."""
    lat = HOME_LAT_DEG + math.degrees(north_m / EARTH_RADIUS_M)
    lon = HOME_LON_DEG + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT_DEG))))
    return lat, lon


def message_id_known(msg_id: int) -> bool:
    return msg_id in DEFAULT_INTERVALS_S or msg_id in ON_REQUEST or msg_id in mavlink2.mavlink_map
