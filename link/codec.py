"""Hand-written MAVLink 2 codec of the HIL link's messages (the lockstep pair, GPS, truth,
motion capture and battery).

Every IMU tick crosses the HIL link twice, and pymavlink's generic code is most of the cost of
a crossing (measured on this machine: pack 4 us, ``parse_buffer`` 7 us per frame; HIL_GPS and
HIL_STATE_QUATERNION, built through ``*_encode`` and packed, 10 us each).  This module packs
and decodes HIL_SENSOR, HIL_ACTUATOR_CONTROLS, HIL_GPS, HIL_STATE_QUATERNION, ATT_POS_MOCAP and
BATTERY_STATUS, with one precompiled ``struct`` each and a C CRC (fastcrc, pymavlink's own CRC back end), and
produces exactly what pymavlink does:

* the ``pack_*`` functions take the arguments of pymavlink's ``*_encode``, in its order, and
  return the frame pymavlink's ``pack`` returns byte for byte (MAVLink 2, unsigned, trailing
  zero bytes of the payload stripped, CRC with the message's CRC_EXTRA), doing
  :func:`link.mav.pack_message`'s sequence bookkeeping;
* :func:`decode_frame` turns a frame of any of them into the pymavlink message object that
  ``MAVLink.decode`` would build (same class, fields, header, ``get_msgbuf``): the node reads
  the messages that follow a HIL_SENSOR between two samples, in the time it has for its update.

It only takes the frames it can decode with certainty; anything else (another message id,
signing or unknown incompat flags, a length beyond the message, a bad CRC) is left to
pymavlink's parser, whose rejection rules thus stay the only ones (see ``FrameParser``).
"""

from __future__ import annotations

import struct

import fastcrc
from pymavlink.dialects.v20 import common as mavlink2


_crc16 = fastcrc.crc16.mcrf4xx   # CRC-16/MCRF4XX, the X.25 CRC of MAVLink: (data, init) -> crc

MAVLink = mavlink2.MAVLink
MAVLinkMessage = mavlink2.MAVLink_message

MARKER_V2 = mavlink2.PROTOCOL_MARKER_V2
HEADER_BYTES = mavlink2.HEADER_LEN_V2       # 10: marker, len, incompat, compat, seq, sys, comp, id x3
#: header after the marker (the part the CRC covers): len, incompat, compat, seq, sys, comp, id
_HEADER_TAIL = struct.Struct("<BBBBBBHB")
_CRC = struct.Struct("<H")
_MARKER = bytes((MARKER_V2,))

_SENSOR = mavlink2.MAVLink_hil_sensor_message
_ACTUATORS = mavlink2.MAVLink_hil_actuator_controls_message
_GPS = mavlink2.MAVLink_hil_gps_message
_STATE = mavlink2.MAVLink_hil_state_quaternion_message
_MOCAP = mavlink2.MAVLink_att_pos_mocap_message
_BATTERY = mavlink2.MAVLink_battery_status_message
_SENSOR_EXTRA = bytes((_SENSOR.crc_extra,))
_ACTUATORS_EXTRA = bytes((_ACTUATORS.crc_extra,))
_GPS_EXTRA = bytes((_GPS.crc_extra,))
_STATE_EXTRA = bytes((_STATE.crc_extra,))
_MOCAP_EXTRA = bytes((_MOCAP.crc_extra,))
_BATTERY_EXTRA = bytes((_BATTERY.crc_extra,))


def _frame(mav: MAVLink, msg_id: int, payload: bytes, crc_extra: bytes) -> bytes:
    """pymavlink's MAVLink 2 framing (``MAVLink_message._pack``) of a full-length payload."""
    if mav.signing.sign_outgoing:
        raise ValueError("link.codec packs unsigned frames only (the HIL link does not sign)")
    # MAVLink 2 truncates trailing zero bytes (keeping at least one)
    payload = payload.rstrip(b"\0") or b"\0"
    tail = _HEADER_TAIL.pack(len(payload), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                             msg_id & 0xFFFF, msg_id >> 16) + payload
    frame = _MARKER + tail + _CRC.pack(_crc16(tail + crc_extra, 0xFFFF))
    # link.mav.pack_message's bookkeeping
    mav.seq = (mav.seq + 1) & 0xFF
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(frame)
    return frame


def pack_hil_sensor(mav: MAVLink, time_usec: int, xacc: float, yacc: float, zacc: float,
                    xgyro: float, ygyro: float, zgyro: float, xmag: float, ymag: float, zmag: float,
                    abs_pressure: float, diff_pressure: float, pressure_alt: float, temperature: float,
                    fields_updated: int, sensor_id: int = 0) -> bytes:
    """HIL_SENSOR (#107) frame: the arguments of ``MAVLink.hil_sensor_encode``, in its order."""
    payload = _SENSOR.unpacker.pack(time_usec, xacc, yacc, zacc, xgyro, ygyro, zgyro, xmag, ymag,
                                    zmag, abs_pressure, diff_pressure, pressure_alt, temperature,
                                    fields_updated, sensor_id)
    return _frame(mav, _SENSOR.id, payload, _SENSOR_EXTRA)


def pack_hil_actuator_controls(mav: MAVLink, time_usec: int, controls, mode: int, flags: int) -> bytes:
    """HIL_ACTUATOR_CONTROLS (#93) frame: ``controls`` has exactly 16 channels."""
    payload = _ACTUATORS.unpacker.pack(time_usec, flags, *controls, mode)
    return _frame(mav, _ACTUATORS.id, payload, _ACTUATORS_EXTRA)


def pack_hil_gps(mav: MAVLink, time_usec: int, fix_type: int, lat: int, lon: int, alt: int, eph: int,
                 epv: int, vel: int, vn: int, ve: int, vd: int, cog: int, satellites_visible: int,
                 gps_id: int = 0, yaw: int = 0) -> bytes:
    """HIL_GPS (#113) frame, the wire's integers: the arguments of ``MAVLink.hil_gps_encode``."""
    payload = _GPS.unpacker.pack(time_usec, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog, fix_type,
                                 satellites_visible, gps_id, yaw)   # wire order: by field size
    return _frame(mav, _GPS.id, payload, _GPS_EXTRA)


def pack_hil_state_quaternion(mav: MAVLink, time_usec: int, attitude_quaternion, rollspeed: float,
                              pitchspeed: float, yawspeed: float, lat: int, lon: int, alt: int,
                              vx: int, vy: int, vz: int, ind_airspeed: int, true_airspeed: int,
                              xacc: int, yacc: int, zacc: int) -> bytes:
    """HIL_STATE_QUATERNION (#115) frame, the wire's units: the arguments of
    ``MAVLink.hil_state_quaternion_encode`` (``attitude_quaternion``: 4 floats, w x y z)."""
    payload = _STATE.unpacker.pack(time_usec, *attitude_quaternion, rollspeed, pitchspeed, yawspeed,
                                   lat, lon, alt, vx, vy, vz, ind_airspeed, true_airspeed,
                                   xacc, yacc, zacc)
    return _frame(mav, _STATE.id, payload, _STATE_EXTRA)


def pack_att_pos_mocap(mav: MAVLink, time_usec: int, q, x: float, y: float, z: float,
                       covariance=(0.0,) * 21) -> bytes:
    """ATT_POS_MOCAP (#138) frame: the arguments of ``MAVLink.att_pos_mocap_encode`` (``q``: 4
    floats w x y z, ``covariance``: 21)."""
    payload = _MOCAP.unpacker.pack(time_usec, *q, x, y, z, *covariance)
    return _frame(mav, _MOCAP.id, payload, _MOCAP_EXTRA)


def pack_battery_status(mav: MAVLink, battery_id: int, battery_function: int, battery_type: int,
                        temperature: int, voltages, current_battery: int, current_consumed: int,
                        energy_consumed: int, battery_remaining: int, time_remaining: int = 0,
                        charge_state: int = 0, voltages_ext=(0, 0, 0, 0), mode: int = 0,
                        fault_bitmask: int = 0) -> bytes:
    """BATTERY_STATUS (#147) frame, the wire's integers: the arguments of
    ``MAVLink.battery_status_encode`` (``voltages``: 10 cells, ``voltages_ext``: 4)."""
    payload = _BATTERY.unpacker.pack(current_consumed, energy_consumed, temperature, *voltages,
                                     current_battery, battery_id, battery_function, battery_type,
                                     battery_remaining, time_remaining, charge_state, *voltages_ext,
                                     mode, fault_bitmask)   # wire order: by field size
    return _frame(mav, _BATTERY.id, payload, _BATTERY_EXTRA)


def _field_slices(cls) -> tuple[tuple[int, int], ...] | None:
    """Where each constructor argument (``fieldnames`` order) lies in the unpacked wire tuple
    (fields sorted by size, ``ordered_fieldnames``): (start, array length or 0 for a scalar);
    None when the two orders agree and nothing is an array (``cls(*values)`` will do)."""
    starts, at = {}, 0
    for name, length in zip(cls.ordered_fieldnames, cls.array_lengths):   # both in wire order
        starts[name] = (at, length)
        at += max(length, 1)
    slices = tuple(starts[name] for name in cls.fieldnames)
    plain = all(n == 0 for _, n in slices) and [a for a, _ in slices] == list(range(len(slices)))
    return None if plain else slices


#: message id -> (class, CRC_EXTRA byte, full payload size, argument slices)
_DECODABLE = {cls.id: (cls, bytes((cls.crc_extra,)), cls.unpacker.size, _field_slices(cls))
              for cls in (_SENSOR, _ACTUATORS, _GPS, _STATE, _MOCAP, _BATTERY)}
_PADDING = bytes(max(spec[2] for spec in _DECODABLE.values()))


def decode_frame(data, start: int, end: int) -> MAVLinkMessage | None:
    """The message in the frame at ``data[start:]`` if it is a complete, unsigned, CRC-valid
    frame of one of this module's messages; None otherwise (the caller's general parser
    decides what it is).  ``end`` bounds the valid bytes of ``data``.
    """
    if end - start < HEADER_BYTES + 2 or data[start] != MARKER_V2 or data[start + 2] != 0:
        return None  # not a v2 frame start, too short, or signed / unknown incompat flags
    n = data[start + 1]
    stop = start + HEADER_BYTES + n
    if stop + 2 > end:
        return None  # incomplete
    msg_id = data[start + 7] | (data[start + 8] << 8) | (data[start + 9] << 16)
    spec = _DECODABLE.get(msg_id)
    if spec is None:
        return None
    cls, crc_extra, size, slices = spec
    if n > size:
        return None
    crc = data[stop] | (data[stop + 1] << 8)
    if _crc16(crc_extra, _crc16(data[start + 1:stop], 0xFFFF)) != crc:
        return None
    frame = bytearray(data[start:stop + 2])
    if n == size:
        values = cls.unpacker.unpack_from(frame, HEADER_BYTES)
    else:  # MAVLink 2 zero-fills a truncated payload
        values = cls.unpacker.unpack(frame[HEADER_BYTES:-2] + _PADDING[:size - n])
    if slices is None:
        m = cls(*values)
    elif cls is _ACTUATORS:  # the plant's every tick: its slices written out
        m = cls(values[0], list(values[2:18]), values[18], values[1])
    else:
        m = cls(*[values[at] if length == 0 else list(values[at:at + length]) for at, length in slices])
    m._msgbuf = frame
    m._payload = frame[6:-2]  # sic: pymavlink's decode slices the payload from byte 6
    m._crc = crc
    m._header = mavlink2.MAVLink_header(msg_id, 0, frame[3], n, frame[4], frame[5], frame[6])
    return m
