"""Tests of the MAVLink link package `link` (the pymavlink behaviour it relies on included)."""

from __future__ import annotations

import logging
import math
import random
import re
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from link import codec, contract, mav
from link.channels import WireChannel, decoder, encoder
from link.hil import (
    BatteryReading,
    GpsFix,
    MocapFix,
    battery_of,
    gps_of,
    mocap_of,
    pack_att_pos_mocap,
    pack_battery_status,
    pack_heartbeat,
    pack_hil_gps,
    pack_hil_state_quaternion,
    validate_actuator_controls,
)
from link.mav import MAX_FRAME_BYTES, FrameParser, new_mavlink, unknown_frame_crc_plausible
from link.tlog import TlogWriter
from link.transport import (
    HilConnection,
    HilServer,
    SpinWait,
    LinkTimeout,
    PeerClosed,
    UdpEndpoint,
    connect_with_retry,
    parse_endpoint,
)

F32 = 1e-6  # relative tolerance of float32 fields


def sensor_frame(tx: mavlink2.MAVLink, time_usec: int = 4000) -> bytes:
    """A HIL_SENSOR of an IMU-only tick."""
    return codec.pack_hil_sensor(tx, time_usec, 0.1, -0.2, -9.81, 0.01, -0.02, 0.03,
                                 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, contract.IMU_ONLY, 0)


def actuator_frame(tx: mavlink2.MAVLink, time_usec: int, controls, mode: int = 128, flags: int = 1) -> bytes:
    controls = list(controls) + [0.0] * (16 - len(controls))
    return codec.pack_hil_actuator_controls(tx, time_usec, controls, mode, flags)


WING_WIRE = [(0, -1.0, 1.0), (1, -1.0, 1.0), (2, 0.0, 1.0)]


def one(parser: FrameParser, data: bytes):
    msgs = parser.feed(data)
    assert len(msgs) == 1, msgs
    return msgs[0]


def craft_v2_frame(msg_id: int, payload: bytes, crc_extra: int, sysid: int = 1, seq: int = 0) -> bytes:
    """A MAVLink 2 frame assembled by hand (for ids pymavlink cannot pack)."""
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, sysid, 1, msg_id & 0xFFFF, msg_id >> 16)
    crc = mavlink2.x25crc(header[1:] + payload + bytes([crc_extra])).crc
    return header + payload + struct.pack("<H", crc)


# ----------------------------------------------------------------------------- mav basics


def test_new_mavlink_packs_mavlink2_and_advances_seq():
    tx = new_mavlink(7, 1)
    a, b = sensor_frame(tx), sensor_frame(tx)
    assert a[0] == 0xFD and b[0] == 0xFD  # MAVLink 2 without MAVLINK20 in the environment
    assert (a[4], b[4]) == (0, 1)  # sequence number
    assert a[5] == 7 and a[6] == 1
    assert tx.robust_parsing
    with pytest.raises(ValueError):
        new_mavlink(256, 1)


def test_the_contract_is_pymavlinks_numbers():
    """link.contract writes the numbers out (no dialect to load): they are pymavlink's."""
    m = mavlink2
    # HIL_SENSOR's fields_updated bits of the MAVLink specification (pymavlink names them from
    # 2.4.50 on: HIL_SENSOR_UPDATED_FLAGS, HIL_ACTUATOR_CONTROLS_FLAGS)
    assert (contract.UPDATED_ACCEL, contract.UPDATED_GYRO, contract.UPDATED_MAG) == (0b111, 0b111 << 3, 0b111 << 6)
    assert (contract.UPDATED_ABS_PRESSURE, contract.UPDATED_DIFF_PRESSURE, contract.UPDATED_PRESSURE_ALT,
            contract.UPDATED_TEMPERATURE, contract.UPDATED_RESET) == (1 << 9, 1 << 10, 1 << 11, 1 << 12, 1 << 31)
    if hasattr(m, "HIL_SENSOR_UPDATED_XACC"):   # pymavlink >= 2.4.50 names them, and the lockstep bit
        assert contract.UPDATED_ACCEL == m.HIL_SENSOR_UPDATED_XACC | m.HIL_SENSOR_UPDATED_YACC | m.HIL_SENSOR_UPDATED_ZACC
        assert contract.UPDATED_GYRO == m.HIL_SENSOR_UPDATED_XGYRO | m.HIL_SENSOR_UPDATED_YGYRO | m.HIL_SENSOR_UPDATED_ZGYRO
        assert contract.UPDATED_MAG == m.HIL_SENSOR_UPDATED_XMAG | m.HIL_SENSOR_UPDATED_YMAG | m.HIL_SENSOR_UPDATED_ZMAG
        assert contract.UPDATED_ABS_PRESSURE == m.HIL_SENSOR_UPDATED_ABS_PRESSURE
        assert contract.UPDATED_DIFF_PRESSURE == m.HIL_SENSOR_UPDATED_DIFF_PRESSURE
        assert contract.UPDATED_PRESSURE_ALT == m.HIL_SENSOR_UPDATED_PRESSURE_ALT
        assert contract.UPDATED_TEMPERATURE == m.HIL_SENSOR_UPDATED_TEMPERATURE
        assert contract.UPDATED_RESET == m.HIL_SENSOR_UPDATED_RESET
        assert contract.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP == m.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
    assert contract.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP == 1   # the specification's bit 0 of flags
    assert contract.MAV_MODE_FLAG_SAFETY_ARMED == m.MAV_MODE_FLAG_SAFETY_ARMED == 128
    assert contract.MAV_MODE_FLAG_HIL_ENABLED == m.MAV_MODE_FLAG_HIL_ENABLED
    assert (contract.MSG_ID_HEARTBEAT, contract.MSG_ID_HIL_ACTUATOR_CONTROLS, contract.MSG_ID_HIL_SENSOR,
            contract.MSG_ID_HIL_GPS, contract.MSG_ID_HIL_STATE_QUATERNION, contract.MSG_ID_ATT_POS_MOCAP,
            contract.MSG_ID_BATTERY_STATUS) == (
        m.MAVLINK_MSG_ID_HEARTBEAT, m.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS, m.MAVLINK_MSG_ID_HIL_SENSOR,
        m.MAVLINK_MSG_ID_HIL_GPS, m.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, m.MAVLINK_MSG_ID_ATT_POS_MOCAP,
        m.MAVLINK_MSG_ID_BATTERY_STATUS)
    assert (contract.MAV_BATTERY_FUNCTION_ALL, contract.MAV_BATTERY_TYPE_LIPO) == (
        m.MAV_BATTERY_FUNCTION_ALL, m.MAV_BATTERY_TYPE_LIPO)
    assert (contract.MAV_STATE_ACTIVE, contract.MAV_STATE_POWEROFF) == (m.MAV_STATE_ACTIVE, m.MAV_STATE_POWEROFF)
    assert (contract.MAV_AUTOPILOT_GENERIC, contract.MAV_AUTOPILOT_INVALID, contract.MAV_TYPE_GENERIC) == (
        m.MAV_AUTOPILOT_GENERIC, m.MAV_AUTOPILOT_INVALID, m.MAV_TYPE_GENERIC)
    actuators = m.MAVLink_hil_actuator_controls_message
    assert dict(zip(actuators.ordered_fieldnames, actuators.array_lengths))["controls"] == contract.N_CONTROLS


def test_channel_maps_are_the_table_on_both_sides():
    """The compiled maps do what the table says: the node scales and clamps, the plant checks
    the ranges and scales back; NaN and out-of-range commands are left for the validator."""
    chans = [WireChannel(0, 0.5236, -1.0, 1.0), WireChannel(1, 0.5236, -1.0, 1.0),
             WireChannel(2, 11.1, 0.0, 1.0)]
    to_wire = encoder(chans)
    checked, physical = decoder(chans)
    c = [0.0] * 16
    to_wire((0.2, -0.9, 12.0, 99.0), c)   # extra items ignored; beyond travel and battery: clamped
    assert c[:4] == [0.2 / 0.5236, -1.0, 1.0, 0.0]
    assert checked(c) == (c[0] * 0.5236, -0.5236, 11.1) == physical(c)
    to_wire((math.nan, 0.0, 1.0), c)
    assert math.isnan(c[0]) and checked(c) is None
    assert checked([0.0, 0.0, 1.0001] + [0.0] * 13) is None
    assert checked([0.0, 0.0, 0.5, 0.0, math.inf] + [0.0] * 11) is None   # an unused channel too
    quad = [WireChannel(k, 11.1, 0.0, 1.0) for k in range(4)]
    assert decoder(quad)[0]([0.5, 0.25, 1.0, 0.0] + [0.0] * 12) == (5.55, 2.775, 11.1, 0.0)
    with pytest.raises(ValueError, match="distinct"):
        encoder([WireChannel(0, 1.0, 0.0, 1.0)] * 2)


def _actuator_msg(controls, mode=128, flags=1):
    tx, rx = new_mavlink(1, 1), FrameParser()
    return one(rx, actuator_frame(tx, 4000, controls, mode, flags))


@pytest.mark.parametrize(
    "controls, match",
    [
        ([math.nan, 0.0, 0.5], r"controls\[0\] = nan is not finite"),
        ([0.0, math.inf, 0.5], r"controls\[1\] = inf is not finite"),
        ([0.0, 0.0, -math.inf], r"controls\[2\] = -inf is not finite"),
        ([0.0, 0.0, 0.5, 0.0, math.nan], r"controls\[4\] = nan is not finite"),  # unused, NaN
        ([1.01, 0.0, 0.5], r"controls\[0\] = 1.01.* outside \[-1, 1\]"),
        ([0.0, -1.5, 0.5], r"controls\[1\] = -1.5 outside \[-1, 1\]"),
        ([0.0, 0.0, -0.01], r"controls\[2\] = -0.01.* outside \[0, 1\]"),
        ([0.0, 0.0, 1.001], r"controls\[2\] = 1.00.* outside \[0, 1\]"),
    ],
)
def test_validate_actuator_controls_rejects_with_a_reason(controls, match):
    reason = validate_actuator_controls(_actuator_msg(controls), WING_WIRE)
    assert isinstance(reason, str)
    assert re.search(match, reason), reason


def test_validate_actuator_controls_tolerance_clamp_and_unused_channels():
    got = validate_actuator_controls(_actuator_msg([1.0 + 5e-7, -1.0 - 5e-7, 1.0, 7.0]), WING_WIRE)
    assert got[:4] == [1.0, -1.0, 1.0, 7.0]  # clamped within 1e-6; channel 3 unused
    quad = [(k, 0.0, 1.0) for k in range(4)]
    assert isinstance(validate_actuator_controls(_actuator_msg([0.0, 0.2, 0.4, 1.0]), quad), list)
    assert isinstance(validate_actuator_controls(_actuator_msg([0.0, 0.2, -0.1, 1.0]), quad), str)
    tx, rx = new_mavlink(1, 1), FrameParser()
    heartbeat = one(rx, pack_heartbeat(tx, 1, 0, 0, 0, 3))
    assert "not HIL_ACTUATOR_CONTROLS" in validate_actuator_controls(heartbeat, WING_WIRE)


def test_rejected_commands_are_counted_by_the_caller():
    rx = FrameParser()
    rx.count_rejected_command("controls[0] = nan is not finite")
    assert rx.stats.rejected_commands == 1 and rx.stats.rejected == 1


def test_hil_gps_round_trip():
    tx, rx = new_mavlink(1, 1), FrameParser()
    fix = GpsFix(10_000_000, 47.3977419, 8.5455938, 488.123, (3.0, 4.0, -0.5), eph_m=0.8, epv_m=1.2, satellites_visible=12)
    msg = one(rx, pack_hil_gps(tx, fix))
    assert (msg.lat, msg.lon, msg.alt, msg.fix_type) == (473977419, 85455938, 488123, 3)
    assert (msg.vn, msg.ve, msg.vd, msg.vel, msg.eph, msg.epv) == (300, 400, -50, 500, 80, 120)
    assert msg.cog == round(math.degrees(math.atan2(4, 3)) * 100)
    still = one(rx, pack_hil_gps(tx, GpsFix(0, -33.9, 151.2, 10.0, (0.0, 0.0, 0.0), eph_m=None)))
    assert still.cog == 0xFFFF and still.eph == 0xFFFF and still.vel == 0
    assert fix.ground_speed_mps == pytest.approx(5.0) and fix.course_deg == pytest.approx(53.13, abs=0.01)
    back = gps_of(msg)
    assert (back.lat_deg, back.lon_deg, back.alt_msl_m) == pytest.approx((47.3977419, 8.5455938, 488.123), abs=1e-9)
    assert back.vel_ned_mps == pytest.approx((3.0, 4.0, -0.5)) and (back.eph_m, back.epv_m) == (0.8, 1.2)
    assert back.time_usec == 10_000_000 and gps_of(still).eph_m is None


def test_mocap_and_battery_round_trip():
    """ATT_POS_MOCAP carries the NED position (float) and the quaternion, with the covariance
    marked unknown; BATTERY_STATUS one cell in mV, the current in cA, the charge in mAh, the rest
    unknown, read back with the time of the sample it followed."""
    tx, rx = new_mavlink(1, 51), FrameParser()
    q = (math.cos(0.2), 0.0, 0.0, math.sin(0.2))
    m = one(rx, pack_att_pos_mocap(tx, MocapFix(123_000, (1.25, -0.5, -1.024), q)))
    assert m.get_msgId() == contract.MSG_ID_ATT_POS_MOCAP and math.isnan(m.covariance[0])
    back = mocap_of(m)
    assert back.time_usec == 123_000 and back.position_ned_m == pytest.approx((1.25, -0.5, -1.024), rel=F32)
    assert back.quaternion == pytest.approx(q, rel=F32)
    b = one(rx, pack_battery_status(tx, BatteryReading(4000, 3.9446, 1.4649, 12.4)))
    assert b.get_msgId() == contract.MSG_ID_BATTERY_STATUS
    assert (b.voltages[0], b.voltages[1], b.current_battery, b.current_consumed) == (3945, 0xFFFF, 146, 12)
    assert (b.battery_remaining, b.energy_consumed, b.temperature) == (-1, -1, 0x7FFF)
    assert (b.battery_function, b.type) == (mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO)
    assert battery_of(b, 8000) == pytest.approx((8000, 3.945, 1.46, 12.0))


def test_hil_state_quaternion_in_si_units_and_saturation():
    tx, rx = new_mavlink(1, 1), FrameParser()
    q = (math.cos(0.1), math.sin(0.1), 0.0, 0.0)
    frame = pack_hil_state_quaternion(
        tx, 5000, q, (0.1, -0.2, 0.3), 47.0, 8.0, 500.0, (15.0, -1.0, 0.5), 14.5, 15.2, (0.5, 0.0, -9.80665)
    )
    m = one(rx, frame)
    assert m.time_usec == 5000
    assert m.attitude_quaternion == pytest.approx(q, rel=F32)
    assert (m.rollspeed, m.pitchspeed, m.yawspeed) == pytest.approx((0.1, -0.2, 0.3), rel=F32)
    assert (m.lat, m.lon, m.alt) == (470000000, 80000000, 500000)
    assert (m.vx, m.vy, m.vz, m.ind_airspeed, m.true_airspeed) == (1500, -100, 50, 1450, 1520)
    assert (m.xacc, m.yacc, m.zacc) == (51, 0, -1000)   # mG
    wild = one(rx, pack_hil_state_quaternion(tx, 0, (1, 0, 0, 0), (0, 0, 0), 0, 0, 0, (500, 0, 0), -1, 900,
                                             (0, 0, 400)))
    assert wild.vx == 32767 and wild.ind_airspeed == 0 and wild.zacc == 32767


def test_heartbeat_pack():
    tx, rx = new_mavlink(1, 1), FrameParser()
    msg = one(rx, pack_heartbeat(tx, mavlink2.MAV_TYPE_FIXED_WING, mavlink2.MAV_AUTOPILOT_GENERIC, 128, 0, 3))
    assert msg.get_type() == "HEARTBEAT"
    assert (msg.type, msg.autopilot, msg.base_mode, msg.system_status, msg.mavlink_version) == (1, 0, 128, 3, 3)


# ---------------------------------------------------- link.codec: the hand-written hot path

_F32 = st.one_of(st.floats(width=32), st.just(0.0))  # any float32, NaN and +-inf included


def _same_message(got, ref) -> bool:
    """Same class, fields, header, frame, payload and CRC (repr: NaN equals NaN)."""
    a, b = dict(vars(got)), dict(vars(ref))
    return type(got) is type(ref) and vars(a.pop("_header")) == vars(b.pop("_header")) and repr(a) == repr(b)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**64 - 1), st.lists(_F32, min_size=13, max_size=13), st.integers(0, 2**32 - 1),
       st.integers(0, 255), st.integers(0, 255), st.integers(0, 255), st.integers(0, 255))
def test_codec_hil_sensor_is_pymavlinks_frame_and_message(t_usec, values, flags, sensor_id, seq, sysid, compid):
    ref_tx, tx = new_mavlink(sysid, compid), new_mavlink(sysid, compid)
    ref_tx.seq = tx.seq = seq
    ref = mav.pack_message(ref_tx, ref_tx.hil_sensor_encode(t_usec, *values, flags, sensor_id))
    frame = codec.pack_hil_sensor(tx, t_usec, *values, flags, sensor_id)
    assert frame == ref
    assert (tx.seq, tx.total_packets_sent, tx.total_bytes_sent) == (
        ref_tx.seq, ref_tx.total_packets_sent, ref_tx.total_bytes_sent)
    for data in (frame, bytearray(frame), memoryview(bytearray(b"xy" + frame + b"z"))[2:]):
        assert _same_message(codec.decode_frame(data, 0, len(frame)), new_mavlink(0, 0).parse_buffer(ref)[0])


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**64 - 1), st.lists(_F32, min_size=16, max_size=16), st.integers(0, 255),
       st.integers(0, 2**64 - 1), st.integers(0, 255))
def test_codec_actuator_controls_is_pymavlinks_frame_and_message(t_usec, controls, mode, flags, seq):
    ref_tx, tx = new_mavlink(1, 1), new_mavlink(1, 1)
    ref_tx.seq = tx.seq = seq
    ref = mav.pack_message(ref_tx, ref_tx.hil_actuator_controls_encode(t_usec, controls, mode, flags))
    frame = codec.pack_hil_actuator_controls(tx, t_usec, controls, mode, flags)
    assert frame == ref
    assert _same_message(codec.decode_frame(frame, 0, len(frame)), new_mavlink(0, 0).parse_buffer(ref)[0])


_I32, _I16, _U16, _U8 = (st.integers(-2**31, 2**31 - 1), st.integers(-2**15, 2**15 - 1),
                         st.integers(0, 2**16 - 1), st.integers(0, 255))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**64 - 1), _U8, _I32, _I32, _I32, _U16, _U16, _U16, _I16, _I16, _I16, _U16,
       _U8, _U8, _U16, st.integers(0, 255))
def test_codec_hil_gps_is_pymavlinks_frame(t_usec, fix_type, lat, lon, alt, eph, epv, vel, vn, ve, vd,
                                           cog, sats, gps_id, yaw, seq):
    ref_tx, tx = new_mavlink(1, 51), new_mavlink(1, 51)
    ref_tx.seq = tx.seq = seq
    args = (t_usec, fix_type, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog, sats, gps_id, yaw)
    ref = mav.pack_message(ref_tx, ref_tx.hil_gps_encode(*args))
    assert codec.pack_hil_gps(tx, *args) == ref
    assert (tx.seq, tx.total_packets_sent, tx.total_bytes_sent) == (
        ref_tx.seq, ref_tx.total_packets_sent, ref_tx.total_bytes_sent)
    assert _same_message(codec.decode_frame(ref, 0, len(ref)), new_mavlink(0, 0).parse_buffer(ref)[0])


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**64 - 1), st.lists(_F32, min_size=7, max_size=7), _I32, _I32, _I32,
       _I16, _I16, _I16, _U16, _U16, _I16, _I16, _I16, st.integers(0, 255))
def test_codec_hil_state_quaternion_is_pymavlinks_frame(t_usec, floats, lat, lon, alt, vx, vy, vz,
                                                        ias, tas, xacc, yacc, zacc, seq):
    ref_tx, tx = new_mavlink(1, 51), new_mavlink(1, 51)
    ref_tx.seq = tx.seq = seq
    args = (t_usec, floats[:4], *floats[4:], lat, lon, alt, vx, vy, vz, ias, tas, xacc, yacc, zacc)
    ref = mav.pack_message(ref_tx, ref_tx.hil_state_quaternion_encode(*args))
    assert codec.pack_hil_state_quaternion(tx, *args) == ref
    assert (tx.seq, tx.total_packets_sent, tx.total_bytes_sent) == (
        ref_tx.seq, ref_tx.total_packets_sent, ref_tx.total_bytes_sent)
    assert _same_message(codec.decode_frame(ref, 0, len(ref)), new_mavlink(0, 0).parse_buffer(ref)[0])


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**64 - 1), st.lists(_F32, min_size=28, max_size=28), st.integers(0, 255))
def test_codec_att_pos_mocap_is_pymavlinks_frame(t_usec, floats, seq):
    ref_tx, tx = new_mavlink(1, 51), new_mavlink(1, 51)
    ref_tx.seq = tx.seq = seq
    args = (t_usec, floats[:4], *floats[4:7], floats[7:])
    ref = mav.pack_message(ref_tx, ref_tx.att_pos_mocap_encode(*args))
    assert codec.pack_att_pos_mocap(tx, *args) == ref
    assert (tx.seq, tx.total_packets_sent, tx.total_bytes_sent) == (
        ref_tx.seq, ref_tx.total_packets_sent, ref_tx.total_bytes_sent)
    assert _same_message(codec.decode_frame(ref, 0, len(ref)), new_mavlink(0, 0).parse_buffer(ref)[0])


@settings(max_examples=200, deadline=None)
@given(_U8, _U8, _U8, _I16, st.lists(_U16, min_size=10, max_size=10), _I16, _I32, _I32,
       st.integers(-128, 127), _I32, _U8, st.lists(_U16, min_size=4, max_size=4), _U8,
       st.integers(0, 2**32 - 1), st.integers(0, 255))
def test_codec_battery_status_is_pymavlinks_frame(battery_id, function, kind, temperature, voltages,
                                                  current, consumed, energy, remaining, time_left,
                                                  charge_state, voltages_ext, mode, faults, seq):
    ref_tx, tx = new_mavlink(1, 51), new_mavlink(1, 51)
    ref_tx.seq = tx.seq = seq
    args = (battery_id, function, kind, temperature, voltages, current, consumed, energy, remaining,
            time_left, charge_state, voltages_ext, mode, faults)
    ref = mav.pack_message(ref_tx, ref_tx.battery_status_encode(*args))
    assert codec.pack_battery_status(tx, *args) == ref
    assert _same_message(codec.decode_frame(ref, 0, len(ref)), new_mavlink(0, 0).parse_buffer(ref)[0])


def test_codec_argument_slices_follow_the_wire_order():
    """Where each argument lies in the wire tuple (fields sorted by size): HIL_ACTUATOR_CONTROLS'
    controls after time_usec and flags, as the decoder's fast path for it takes them."""
    cls = mavlink2.MAVLink_hil_actuator_controls_message
    assert codec._field_slices(cls) == ((0, 0), (2, 16), (18, 0), (1, 0))
    assert codec._field_slices(mavlink2.MAVLink_hil_sensor_message) is None


def test_codec_truncated_payloads_match_pymavlink():
    # MAVLink 2 strips trailing zero bytes: disarmed all-zero commands shrink to 16 bytes, a
    # HIL_SENSOR with sensor id 0 always loses its last byte
    tx = new_mavlink(1, 1)
    zero = codec.pack_hil_actuator_controls(tx, 7, [0.0] * 16, 0, 0)
    assert zero[1] == 1  # only the first byte of time_usec survives
    assert len(codec.pack_hil_actuator_controls(tx, 0, [0.0] * 16, 0, 0)) == 13  # payload kept >= 1
    for frame in (zero, codec.pack_hil_sensor(tx, 1, *([0.0] * 13), 0b111111, 0)):
        assert _same_message(codec.decode_frame(frame, 0, len(frame)), new_mavlink(0, 0).parse_buffer(frame)[0])


def test_codec_leaves_every_doubtful_frame_to_pymavlink():
    tx = new_mavlink(1, 1)
    frame = codec.pack_hil_sensor(tx, 5, *([1.0] * 13), 0b111111, 0)
    bad_crc = bytearray(frame)
    bad_crc[-1] ^= 1
    signed = bytearray(frame)
    signed[2] = mavlink2.MAVLINK_IFLAG_SIGNED
    too_long = craft_v2_frame(mavlink2.MAVLINK_MSG_ID_HIL_SENSOR, bytes(70), crc_extra=108)
    other = pack_heartbeat(tx, 1, 0, 0, 0, 3)
    v1 = b"\xfe" + frame[1:]
    for data in (bad_crc, signed, too_long, other, v1, frame[:-1], frame[:11]):
        assert codec.decode_frame(data, 0, len(data)) is None
    assert codec.decode_frame(b"\x00" + frame, 1, len(frame) + 1) is not None
    with pytest.raises(ValueError, match="unsigned"):
        signing = new_mavlink(1, 1)
        signing.signing.sign_outgoing = True
        codec.pack_hil_actuator_controls(signing, 0, [0.0] * 16, 0, 0)


def test_parser_fast_path_keeps_the_rejection_rules():
    tx = new_mavlink(1, 1)
    good = [codec.pack_hil_actuator_controls(tx, t, [0.5] * 16, 129, 1) for t in range(3)]
    bad_crc = bytearray(good[1])
    bad_crc[12] ^= 0x10
    wrong = codec.pack_hil_actuator_controls(new_mavlink(9, 1), 9, [0.5] * 16, 129, 1)
    rx = FrameParser(expected_sysid=1)
    got = rx.feed(good[0] + wrong + bytes(bad_crc) + good[2] + good[1][:7])
    assert [m.time_usec for m in got] == [0, 2]
    s = rx.stats
    assert (s.good, s.wrong_sysid, s.bad_crc, rx.pending_bytes) == (2, 1, 1, 7)
    assert [m.time_usec for m in rx.feed(good[1][7:])] == [1] and rx.pending_bytes == 0


# ---------------------------------------------------------------------- FrameParser rejects


def test_parser_random_bytes_never_good_never_raise():
    rng = random.Random(1)
    rx = FrameParser()
    for _ in range(200):
        assert rx.feed(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 600)))) == []
        assert rx.pending_bytes < MAX_FRAME_BYTES
    assert rx.stats.bad_data > 0


def test_parser_truncated_frame_is_reassembled():
    tx, rx = new_mavlink(1, 1), FrameParser()
    frame = sensor_frame(tx)
    assert rx.feed(frame[:5]) == [] and rx.feed(frame[5:40]) == []
    assert rx.pending_bytes == 40
    msg = one(rx, frame[40:])
    assert msg.get_type() == "HIL_SENSOR" and rx.pending_bytes == 0
    assert rx.stats.rejected == 0


def test_parser_buffer_does_not_grow_when_every_read_splits_a_frame():
    # plain pymavlink keeps every byte ever received in this pattern (buf only resets when empty)
    tx = new_mavlink(1, 1)
    frame = sensor_frame(tx)
    half = len(frame) // 2
    raw = new_mavlink(0, 0)
    rx = FrameParser()
    raw.parse_buffer(frame[:half])
    rx.feed(frame[:half])
    for _ in range(300):
        raw.parse_buffer(frame[half:] + frame[:half])
        assert len(rx.feed(frame[half:] + frame[:half])) == 1
    assert len(raw.buf) > 300 * len(frame)  # the pymavlink behaviour we guard against
    assert len(rx._mav.buf) == half == rx.pending_bytes  # only the incomplete frame is held


def test_parser_bad_crc_counted_not_returned(caplog):
    tx, rx = new_mavlink(1, 1), FrameParser()
    bad = bytearray(sensor_frame(tx))
    bad[20] ^= 0x55
    with caplog.at_level(logging.WARNING, logger="link.mav"):
        assert rx.feed(bytes(bad)) == []
    assert rx.stats.bad_crc == 1 and rx.stats.good == 0
    assert "bad_crc" in caplog.text


def test_parser_unknown_msgid_with_valid_crc():
    # pymavlink returns MAVLink_unknown (msgid -2, type UNKNOWN_<id>) *without* checking the CRC,
    # since it cannot know the CRC_EXTRA of an id outside its dialect
    frame = craft_v2_frame(0x7A1234, b"\x01\x02\x03\x04", crc_extra=77)
    raw = new_mavlink(0, 0).parse_buffer(frame)
    assert raw[0].get_msgId() == mavlink2.MAVLINK_MSG_ID_UNKNOWN and raw[0].get_type() == f"UNKNOWN_{0x7A1234}"
    broken = frame[:-1] + bytes([frame[-1] ^ 0xFF])
    assert new_mavlink(0, 0).parse_buffer(broken)[0].get_type() == f"UNKNOWN_{0x7A1234}"  # still "unknown"
    rx = FrameParser()
    assert rx.feed(frame) == []
    assert rx.stats.unknown_msgid == 1 and rx.stats.good == 0
    # FrameParser checks that *some* CRC_EXTRA fits: a genuine foreign frame always does
    assert unknown_frame_crc_plausible(sensor_frame(new_mavlink(1, 1)))
    plausible = sum(unknown_frame_crc_plausible(frame[:-2] + struct.pack("<H", c)) for c in range(65536))
    assert plausible == 256


def test_parser_unknown_msgid_with_impossible_crc_is_bad_data():
    frame = craft_v2_frame(0x7A1234, b"\x01\x02\x03\x04", crc_extra=77)
    for c in range(65536):
        candidate = frame[:-2] + struct.pack("<H", c)
        if not unknown_frame_crc_plausible(candidate):
            break
    rx = FrameParser()
    assert rx.feed(candidate) == []
    assert rx.stats.unknown_msgid == 0 and rx.stats.bad_data >= 1


def test_parser_wrong_sysid_counted_not_returned():
    rx = FrameParser(expected_sysid=1)
    assert rx.feed(sensor_frame(new_mavlink(42, 1))) == []
    assert rx.stats.wrong_sysid == 1
    assert len(rx.feed(sensor_frame(new_mavlink(1, 1)))) == 1
    assert len(FrameParser().feed(sensor_frame(new_mavlink(42, 1)))) == 1  # no peer set: any sysid


def test_parser_false_frame_start_does_not_swallow_following_frames():
    tx = new_mavlink(1, 1)
    frames = [sensor_frame(tx, t) for t in (1, 2, 3)]
    # pymavlink alone skips the whole length a false header claims (0x60 = 96 bytes here)
    stream = b"\xfd\x60\x00" + b"".join(frames)
    plain = [m for m in new_mavlink(0, 0).parse_buffer(stream + bytes(300)) if m.get_msgId() >= 0]
    assert len(plain) < 3
    rx = FrameParser()
    got = rx.feed(stream) + rx.feed(bytes(300))
    assert [m.time_usec for m in got] == [1, 2, 3]


def test_parser_rescans_a_rejected_frame_that_ended_the_buffer():
    # a false HIL_SENSOR header whose "payload" is a real frame; the bad frame is the last
    # bytes of the feed, so pymavlink has already dropped its buffer
    inner = sensor_frame(new_mavlink(1, 1), 99)
    fake = struct.pack("<BBBBBBBHB", 0xFD, len(inner), 0, 0, 0, 1, 1, 107, 0) + inner + b"\x00\x00"
    rx = FrameParser()
    got = rx.feed(fake)
    assert [m.time_usec for m in got] == [99] and rx.stats.bad_crc == 1


def test_parser_flood_of_false_frame_starts_falls_back_to_skipping():
    now = [0.0]
    rx = FrameParser(max_rescans_per_s=50, clock=lambda: now[0])
    frame = sensor_frame(new_mavlink(1, 1), 5)
    rx.feed(b"\xfd" * 20000)  # each 0xFD claims a 265-byte frame
    assert rx.rescans_skipped > 0
    assert rx.stats.bad_data <= 50 + rx.rescans_skipped + 1 and rx.pending_bytes < MAX_FRAME_BYTES
    rx.flush_pending()  # drop the flood's pending tail (up to 264 more false starts)
    now[0] = 10.0  # the bucket refills: rescanning resumes after the flood
    got = rx.feed(b"\xfd\x60\x00" + frame + bytes(300))
    assert [m.time_usec for m in got] == [5]


def test_parser_rejects_are_rate_limited_in_the_log(caplog):
    now = [0.0]
    rx = FrameParser(expected_sysid=1, clock=lambda: now[0], name="hil")
    wrong = sensor_frame(new_mavlink(9, 1))
    with caplog.at_level(logging.WARNING, logger="link.mav"):
        for _ in range(500):
            rx.feed(wrong)
        now[0] = 1.5
        rx.feed(wrong)
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2 and rx.stats.wrong_sysid == 501
    assert "499 not logged" in lines[1]


# ------------------------------------------------------------------ FrameParser properties


def _chunks(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    edges = [0, *points, len(data)]
    return [data[a:b] for a, b in zip(edges, edges[1:]) if b > a]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=3000), st.lists(st.integers(min_value=0), max_size=20))
def test_property_arbitrary_bytes_never_raise_and_buffer_is_bounded(data, cuts):
    rx = FrameParser(expected_sysid=1)
    for chunk in _chunks(data, cuts):
        for msg in rx.feed(chunk):
            assert msg.get_msgId() >= 0 and msg.get_srcSystem() == 1
        assert rx.pending_bytes < MAX_FRAME_BYTES
        assert len(rx._mav.buf) == rx.pending_bytes


_TX = new_mavlink(1, 1)
_VALID = [
    sensor_frame(_TX, 10),
    actuator_frame(_TX, 20, (0.1, -0.1, 0.5)),
    pack_heartbeat(_TX, 1, 0, 0, 0, 3),
    pack_hil_gps(_TX, GpsFix(30, 47.0, 8.0, 400.0, (1.0, 2.0, 0.0))),
    pack_hil_state_quaternion(_TX, 40, (1, 0, 0, 0), (0, 0, 0), 47, 8, 400, (0, 0, 0), 0, 0, (0, 0, -9.8)),
]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from(range(len(_VALID))), max_size=30), st.lists(st.integers(min_value=0), max_size=30))
def test_property_valid_frames_alone_are_all_recovered(indices, cuts):
    stream = b"".join(_VALID[i] for i in indices)
    rx = FrameParser(expected_sysid=1)
    got = [m for chunk in _chunks(stream, cuts) for m in rx.feed(chunk)]
    assert [m.get_msgbuf() for m in got] == [_VALID[i] for i in indices]
    assert rx.stats.rejected == 0 and rx.pending_bytes == 0


def _is_subsequence(needles: list[bytes], haystack: list[bytes]) -> bool:
    it = iter(haystack)
    return all(any(n == h for h in it) for n in needles)


# garbage rich in frame markers and plausible header bytes, besides arbitrary bytes
_GARBAGE = st.one_of(
    st.binary(max_size=80),
    st.lists(st.sampled_from([0xFD, 0xFE, 0x00, 0x01, 0x6B, 0x5D, 0xFF]), max_size=80).map(bytes),
)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(_GARBAGE, st.sampled_from(range(len(_VALID)))), max_size=15),
    st.lists(st.integers(min_value=0), max_size=20),
)
def test_property_valid_frames_survive_interleaved_garbage(pieces, cuts):
    # Garbage may hold false frame starts; FrameParser rescans after each rejected frame, so a
    # valid frame is lost only if garbage forms a frame that passes a CRC check (~2^-16), or
    # in a flood beyond the rescan rate limit (lifted here).  The tail of non-marker bytes
    # completes any false frame still pending at the end.
    stream = b"".join(g + _VALID[i] for g, i in pieces) + bytes(MAX_FRAME_BYTES + 20)
    rx = FrameParser(max_rescans_per_s=1e9)
    got = [m.get_msgbuf() for chunk in _chunks(stream, cuts) for m in rx.feed(chunk)]
    assert _is_subsequence([_VALID[i] for _, i in pieces], got)
    assert rx.pending_bytes < MAX_FRAME_BYTES


# --------------------------------------------------------------------------- TCP transport


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_connect_retries_until_the_server_appears():
    port = _free_port()
    accepted = {}

    def late_server():
        time.sleep(0.3)
        with HilServer("127.0.0.1", port) as server:
            accepted["conn"] = server.accept(timeout_s=5.0)

    thread = threading.Thread(target=late_server)
    thread.start()
    t0 = time.monotonic()
    with connect_with_retry("127.0.0.1", port, timeout_s=5.0, retry_interval_s=0.05) as conn:
        assert time.monotonic() - t0 >= 0.25
        thread.join(5.0)
        node_tx = new_mavlink(1, 1)
        conn.send(pack_heartbeat(node_tx, 1, 0, 0, 0, 3))
        with accepted["conn"] as plant_side:
            msgs = plant_side.recv_messages(FrameParser(expected_sysid=1), timeout_s=2.0)
            assert msgs[0].get_type() == "HEARTBEAT"
            assert plant_side._sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)


def test_connect_gives_up_with_link_timeout():
    port = _free_port()
    with pytest.raises(LinkTimeout) as info:
        connect_with_retry("127.0.0.1", port, timeout_s=0.2, retry_interval_s=0.05)
    assert f"127.0.0.1:{port}" in info.value.waited_for and info.value.timeout_s == 0.2


def test_accept_timeout_raises_link_timeout_and_close_releases_port():
    server = HilServer("127.0.0.1", 0)
    port = server.address[1]
    t0 = time.monotonic()
    with pytest.raises(LinkTimeout) as info:
        server.accept(timeout_s=0.2)
    assert 0.15 < time.monotonic() - t0 < 2.0 and "flight node" in info.value.waited_for
    server.close()
    server.close()  # idempotent
    with HilServer("127.0.0.1", port):  # rebinding at once: nothing left bound
        pass


@pytest.fixture
def tcp_pair():
    server = HilServer("127.0.0.1", 0)
    node = connect_with_retry("127.0.0.1", server.address[1], timeout_s=2.0)
    plant = server.accept(timeout_s=2.0)
    assert server.closed  # one node per link: the listening socket is gone after accept
    yield plant, node
    plant.close()
    node.close()


def test_recv_timeout_raises_link_timeout(tcp_pair):
    plant, node = tcp_pair
    with pytest.raises(LinkTimeout) as info:
        node.recv_messages(FrameParser(), timeout_s=0.1)
    assert "MAVLink message" in info.value.waited_for


def test_peer_close_raises_peer_closed(tcp_pair):
    plant, node = tcp_pair
    node.close()
    node.close()  # idempotent
    with pytest.raises(PeerClosed):
        plant.recv_messages(FrameParser(), timeout_s=1.0)
    frame = sensor_frame(new_mavlink(1, 1))
    with pytest.raises(PeerClosed):
        for _ in range(100):  # the first write after the peer died may still be accepted
            plant.send(frame)
            time.sleep(0.001)
    with pytest.raises(PeerClosed):
        node.send(frame)  # closed here


def test_poll_hands_over_every_message_then_the_close(tcp_pair):
    plant, node = tcp_pair
    tx, rx = new_mavlink(1, 1), FrameParser()
    assert plant.poll(rx) == []
    second = sensor_frame(tx, 2)
    node.send(sensor_frame(tx, 1) + second[:20])  # one frame and a half
    time.sleep(0.05)
    node.send(second[20:])
    node.close()
    time.sleep(0.05)
    got = []
    with pytest.raises(PeerClosed):
        for _ in range(10):
            got += plant.poll(rx)
    assert [m.time_usec for m in got] == [1, 2]


def test_send_after_poll_is_whole_or_bounded():
    # after a poll the socket is non-blocking: a send larger than the buffers must still go out
    # whole while the peer reads, and time out (not return short) while it does not
    listener = socket.create_server(("127.0.0.1", 0))
    # Fixed small buffers: Linux grows loopback buffers to several MB after a big transfer,
    # which would let the second send fit with nobody reading.
    raw = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    raw.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 16)
    raw.connect(listener.getsockname())
    accepted = listener.accept()[0]
    accepted.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 16)
    plant = HilConnection(accepted, send_timeout_s=0.3)
    listener.close()
    big = bytes(range(256)) * 40_000  # 10 MB, beyond these socket buffers
    got = bytearray()

    def read_all() -> None:
        while len(got) < len(big):
            got.extend(raw.recv(1 << 20))

    try:
        assert plant.poll(FrameParser()) == []
        reader = threading.Thread(target=read_all)
        reader.start()
        plant.send(big)
        reader.join(timeout=10)
        assert bytes(got) == big
        plant.poll(FrameParser())
        with pytest.raises(LinkTimeout):
            plant.send(big)  # nobody reads now
    finally:
        plant.close()
        raw.close()


class _FakeConn:
    """poll() answers only when told to; recv_messages() always answers (a blocking wait)."""

    peer = "fake"

    def __init__(self) -> None:
        self.answer_polls = False
        self.polls = self.blocking = 0

    def poll(self, parser):
        self.polls += 1
        return ["polled"] if self.answer_polls else []

    def recv_messages(self, parser, timeout_s):
        self.blocking += 1
        return ["blocked"]


def test_spin_wait_backs_off_while_spins_expire():
    conn, wait = _FakeConn(), SpinWait(1e-4, min_backoff=2, max_backoff=8)
    conn.answer_polls = True
    assert wait(conn, None, 1.0) == ["polled"] and conn.blocking == 0
    conn.answer_polls = False
    pattern = []
    for _ in range(20):  # the peer never answers a spin: spin, block 2, spin, block 4, ... 8, 8
        polls = conn.polls
        assert wait(conn, None, 1.0) == ["blocked"]
        pattern.append("s" if conn.polls > polls else "b")
    assert "".join(pattern) == "sbbsbbbbsbbbbbbbbsbb"
    assert wait.expired_spins == 4
    conn.answer_polls = True  # the peer is back: the rest of the back-off, then spins again
    assert [wait(conn, None, 1.0) for _ in range(7)] == [["blocked"]] * 6 + [["polled"]]
    assert wait._backoff == 4  # halved by the answered spin
    with pytest.raises(LinkTimeout):
        SpinWait(0.01)(_FakeConn(), None, 0.005)  # a spin as long as the timeout: no blocking wait


def test_thousand_hil_sensor_frames_arrive_in_order(tcp_pair):
    plant, node = tcp_pair
    tx = new_mavlink(1, 1)
    frames = [sensor_frame(tx, 4000 * k) for k in range(1000)]

    def sender():
        for f in frames:
            plant.send(f)

    thread = threading.Thread(target=sender)
    thread.start()
    rx = FrameParser(expected_sysid=1)
    times = []
    while len(times) < 1000:
        times += [m.time_usec for m in node.recv_messages(rx, timeout_s=2.0)]
    thread.join()
    assert times == [4000 * k for k in range(1000)]
    assert rx.stats.rejected == 0 and rx.stats.good == 1000


def test_frame_split_across_tcp_segments(tcp_pair):
    plant, node = tcp_pair
    frame = sensor_frame(new_mavlink(1, 1), 77)
    plant.send(frame[:30])

    def rest():
        time.sleep(0.05)
        plant.send(frame[30:])

    thread = threading.Thread(target=rest)
    thread.start()
    msgs = node.recv_messages(FrameParser(), timeout_s=2.0)  # keeps waiting after a partial read
    thread.join()
    assert [m.time_usec for m in msgs] == [77]


def test_port_is_free_again_after_a_link_closes():
    server = HilServer("127.0.0.1", 0)
    port = server.address[1]
    node = connect_with_retry("127.0.0.1", port, timeout_s=2.0)
    plant = server.accept(timeout_s=2.0)
    plant.send(sensor_frame(new_mavlink(1, 1)))
    node.recv_messages(FrameParser(), timeout_s=2.0)
    plant.close()  # the plant closes first, so its side of the port sits in TIME_WAIT
    node.close()
    with HilServer("127.0.0.1", port) as again:  # SO_REUSEADDR: a restarted plant binds at once
        assert again.address[1] == port


def test_wait_for_keeps_the_other_messages(tcp_pair):
    plant, node = tcp_pair
    tx = new_mavlink(1, 1)
    plant.send(sensor_frame(tx, 1) + pack_heartbeat(tx, 1, 0, 0, 0, 3) + sensor_frame(tx, 2))
    rx = FrameParser()
    hb = node.wait_for(rx, lambda m: m.get_type() == "HEARTBEAT", timeout_s=2.0)
    assert hb.get_type() == "HEARTBEAT"
    plant.send(sensor_frame(tx, 3))
    seen = []
    while len(seen) < 3:
        seen += [m.time_usec for m in node.recv_messages(rx, timeout_s=2.0)]
    assert seen == [1, 2, 3]
    with pytest.raises(LinkTimeout):
        node.wait_for(rx, lambda m: False, timeout_s=0.1, what="nothing")


# --------------------------------------------------------------------------- UDP transport


def test_udp_endpoint_sends_polls_and_follows_the_sender():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs_listen, socket.socket(
        socket.AF_INET, socket.SOCK_DGRAM
    ) as gcs_talk:
        gcs_listen.bind(("127.0.0.1", 0))
        gcs_talk.bind(("127.0.0.1", 0))
        gcs_listen.settimeout(2.0)
        gcs_talk.settimeout(2.0)
        with UdpEndpoint("127.0.0.1", gcs_listen.getsockname()[1]) as node:
            assert node.local_address[0] == "127.0.0.1" and node.local_address[1] != 0
            rx = FrameParser()
            assert node.poll(rx) == []  # non-blocking
            node_tx = new_mavlink(1, 1)
            assert node.send(pack_heartbeat(node_tx, 1, 0, 0, 0, 3))
            assert gcs_listen.recvfrom(1024)[0][0] == 0xFD
            gcs_tx = new_mavlink(255, 190)
            gcs_talk.sendto(pack_heartbeat(gcs_tx, 6, 8, 0, 0, 0), node.local_address)
            half = pack_heartbeat(gcs_tx, 6, 8, 0, 0, 0)[:7]
            gcs_talk.sendto(half, node.local_address)  # truncated datagram
            deadline = time.monotonic() + 2.0
            got = []
            while not got and time.monotonic() < deadline:
                got = node.poll(rx)
            assert [m.get_srcSystem() for m in got] == [255]
            time.sleep(0.05)
            node.poll(rx)
            assert rx.stats.bad_data == 1 and rx.pending_bytes == 0
            assert node.remote_address == gcs_talk.getsockname()
            node.send(pack_heartbeat(node_tx, 1, 0, 0, 0, 3))
            assert gcs_talk.recvfrom(1024)[0][0] == 0xFD  # replies go to the GCS's port


# ----------------------------------------------------------------------------- endpoints


def test_parse_endpoint():
    assert parse_endpoint("tcp:127.0.0.1:4560") == ("tcp", "127.0.0.1", 4560)
    scheme, host, port = parse_endpoint("UDP:localhost:14550")
    assert (scheme, host, port) == ("udp", "localhost", 14550)
    assert parse_endpoint("udp:[::1]:14540") == ("udp", "::1", 14540)
    for bad in [
        "127.0.0.1:4560",
        "serial:/dev/ttyS0:57600",
        "tcp:127.0.0.1",
        "tcp::4560",
        "tcp:127.0.0.1:0",
        "tcp:127.0.0.1:65536",
        "tcp:127.0.0.1:45x",
        "tcp:127.0.0.1:-1",
        "udp:::1:14550",
        "udp:[::1]14550",
        "",
    ]:
        with pytest.raises(ValueError, match="endpoint"):
            parse_endpoint(bad)


# ---------------------------------------------------------------------------------- tlog


def test_tlog_round_trip_with_mavutil(tmp_path: Path):
    path = tmp_path / "flight.tlog"
    tx_plant, tx_node = new_mavlink(1, 1), new_mavlink(1, 2)
    t0 = 1_700_000_000_000_000
    records = [
        (pack_heartbeat(tx_node, 1, 0, 0, 0, 3), t0, "HEARTBEAT"),
        (sensor_frame(tx_plant, 4000), t0 + 4000, "HIL_SENSOR"),
        (actuator_frame(tx_node, 4000, (0.1, 0.2, 0.3)), t0 + 4100, "HIL_ACTUATOR_CONTROLS"),
        (pack_hil_gps(tx_plant, GpsFix(8000, 47.0, 8.0, 400.0, (0.0, 0.0, 0.0))), t0 + 8000, "HIL_GPS"),
    ]
    with TlogWriter(path) as tlog:
        for frame, t, _ in records[:2]:
            tlog.write(frame, t)
        rx = FrameParser()
        for frame, t, _ in records[2:]:
            tlog.write(one(rx, frame), t)  # decoded messages are logged by their raw bytes
    log = mavutil.mavlink_connection(str(path))
    got = []
    while (msg := log.recv_match()) is not None:
        got.append((msg.get_type(), round(msg._timestamp * 1e6)))
    assert got == [(name, t) for _, t, name in records]
    script = Path(sys.executable).with_name("mavlogdump.py")
    if script.exists():
        out = subprocess.run([sys.executable, str(script), str(path)], capture_output=True, text=True, timeout=15)
        assert out.returncode == 0 and out.stdout.count("HIL_SENSOR") == 1


def test_tlog_flushes_by_count_by_age_and_on_close(tmp_path: Path):
    path = tmp_path / "f.tlog"
    now = [0.0]
    frame = sensor_frame(new_mavlink(1, 1))
    record = 8 + len(frame)
    tlog = TlogWriter(path, flush_every_n=3, flush_interval_s=0.5, clock=lambda: now[0])
    tlog.write(frame, 1)
    tlog.write(frame, 2)
    assert path.stat().st_size == 0  # still buffered
    tlog.write(frame, 3)
    assert path.stat().st_size == 3 * record  # by count
    tlog.write(frame, 4)
    now[0] = 0.6
    tlog.flush_if_due()
    assert path.stat().st_size == 4 * record  # by age
    tlog.write(frame, 5)
    tlog.close()
    tlog.close()
    assert path.stat().st_size == 5 * record  # on close
    with pytest.raises(ValueError):
        tlog.write(frame, 6)
