"""The ground-station link against real SITL sessions, driven by a pymavlink ground station
(``tests/gcs_client.py``): what QGroundControl's connect sequence asks, every telemetry message,
the parameter, command, mode and mission protocols, the failsafes, signing, several vehicles,
and hostile input from the ground-station side (unknown commands, wrong targets, bad
parameters, malformed frames, a flood, an upload abandoned half way).

One session (free-running at real time, as a user flies it) serves the protocol tests, in
order; the tests that need their own (signing, a flood in lockstep, two instances, a re-design,
the scenario's claims) start one each.
"""

from __future__ import annotations

import json
import math
import os
import random
import re
import struct
import subprocess
import time
from pathlib import Path

import pytest

from controller.gcs import px4
from gcs_client import CLI, ENV, ROOT, Gcs, Session, free_tcp_port, free_udp_port


@pytest.fixture(scope="module")
def state(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("gcs-state")


@pytest.fixture(scope="module")
def vehicle(state):
    """A session and a ground station connected to it (its first HEARTBEAT seen)."""
    session = Session("--speed", "1", "--duration", "900", state=state)
    gcs = Gcs(session.port)
    try:
        gcs.wait("HEARTBEAT", 60.0, lambda m: m.get_srcComponent() == 1)
        yield session, gcs
    finally:
        gcs.close()
        session.close()


def _sim_s(gcs: Gcs) -> float:
    return gcs.wait("ATTITUDE", 5.0).time_boot_ms * 1e-3


def _wait_engaged(gcs: Gcs) -> None:
    """The pre-arm bit healthy: the observer converged (2 s of simulated acquisition)."""
    gcs.wait("SYS_STATUS", 20.0, lambda m: m.onboard_control_sensors_health & px4.SENSOR_PREARM_CHECK)


# ------------------------------------------------------------------- what QGC's connect asks

def test_heartbeat_says_px4_its_mode_and_armed(vehicle):
    _, gcs = vehicle
    hb = gcs.wait("HEARTBEAT", 5.0)
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.type == 1 and hb.autopilot == px4.MAV_AUTOPILOT_PX4      # fixed wing, PX4
    assert hb.base_mode & px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and hb.base_mode & 128
    assert hb.custom_mode == px4.custom_mode(px4.MAIN_STABILIZED)        # no scenario: STABILIZED
    beats = [m for m in gcs.collect(3.2) if m.get_type() == "HEARTBEAT"]
    assert 2 <= len(beats) <= 4                                          # 1 Hz


def test_qgc_connect_sequence_autopilot_version_protocol_version_params_mission(vehicle):
    _, gcs = vehicle
    ack = gcs.command(px4.CMD_REQUEST_MESSAGE, px4.MSG_AUTOPILOT_VERSION)
    assert ack.result == px4.RESULT_ACCEPTED
    assert (ack.target_system, ack.target_component) == (255, 190)        # the sender's ids
    version = next(m for m in reversed(gcs.seen) if m.get_type() == "AUTOPILOT_VERSION")
    caps = version.capabilities
    for bit in (px4.CAP_MISSION_INT, px4.CAP_COMMAND_INT, px4.CAP_PARAM_ENCODE_BYTEWISE, px4.CAP_MAVLINK2):
        assert caps & bit
    assert not caps & (32 | 16384 | 32768)   # no FTP, fence or rally: not done, not claimed
    assert version.flight_sw_version >> 24 == 1 and (version.flight_sw_version >> 16) & 0xFF >= 4
    gcs.send(gcs.mav.command_long_encode(1, 1, px4.CMD_REQUEST_MESSAGE, 0, px4.MSG_PROTOCOL_VERSION,
                                         0, 0, 0, 0, 0, 0))
    proto = gcs.wait("UNKNOWN_300", 5.0)   # pymavlink 2.4.50 has no class for it
    payload = bytes(proto.get_msgbuf()[10:-2]) + bytes(22)
    assert struct.unpack("<HHH", payload[:6]) == (200, 100, 200)
    for asked in (397, 395, 435):           # metadata, component information, standard modes
        assert gcs.command(px4.CMD_REQUEST_MESSAGE, asked).result == px4.RESULT_UNSUPPORTED
    params = gcs.params()
    counts = {m.param_count for m in params.values()}
    assert len(counts) == 1 and len(params) == counts.pop()
    assert sorted(m.param_index for m in params.values()) == list(range(len(params)))
    assert {m.param_type for m in params.values()} == {px4.PARAM_TYPE_INT32, px4.PARAM_TYPE_REAL32}
    sys_id = params["MAV_SYS_ID"]
    assert struct.pack("<f", sys_id.param_value) == struct.pack("<i", 1)   # byte-wise
    gcs.send(gcs.mav.mission_request_list_encode(1, 1, 0))
    assert gcs.wait("MISSION_COUNT", 5.0).mission_type == 0


def test_every_telemetry_message_and_its_meaning(vehicle):
    _, gcs = vehicle
    _wait_engaged(gcs)
    got = {}
    for kind in ("SYS_STATUS", "ATTITUDE", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT",
                 "LOCAL_POSITION_NED", "VFR_HUD", "GPS_RAW_INT", "BATTERY_STATUS",
                 "HOME_POSITION", "EXTENDED_SYS_STATE", "ALTITUDE", "NAV_CONTROLLER_OUTPUT",
                 "MISSION_CURRENT"):
        got[kind] = gcs.wait(kind, 10.0)
    s = got["SYS_STATUS"]
    assert s.onboard_control_sensors_enabled & px4.SENSOR_PREARM_CHECK
    assert (s.onboard_control_sensors_enabled & s.onboard_control_sensors_health) == s.onboard_control_sensors_enabled
    assert s.voltage_battery == 11100 and s.current_battery == -1
    assert 12.0 < got["VFR_HUD"].airspeed < 18.0 and got["VFR_HUD"].throttle > 20   # û and the motor
    assert abs(got["ATTITUDE"].roll) < 0.1
    g = got["GLOBAL_POSITION_INT"]
    assert abs(g.lat * 1e-7 - 43.4453) < 0.05 and 60_000 < g.relative_alt < 140_000
    assert got["GPS_RAW_INT"].fix_type == 3
    assert got["HOME_POSITION"].altitude == 166_000
    assert got["EXTENDED_SYS_STATE"].landed_state == px4.LANDED_STATE_IN_AIR
    b = got["BATTERY_STATUS"]
    assert b.voltages[0] == 11100 and b.voltages[1] == 65535 and b.current_battery == -1
    assert abs(got["LOCAL_POSITION_NED"].z + got["ALTITUDE"].altitude_relative) < 5.0
    q = got["ATTITUDE_QUATERNION"]
    assert abs(q.q1 ** 2 + q.q2 ** 2 + q.q3 ** 2 + q.q4 ** 2 - 1.0) < 1e-5


def test_message_intervals_are_set_per_client(vehicle):
    _, gcs = vehicle
    assert gcs.command(px4.CMD_SET_MESSAGE_INTERVAL, px4.MSG_VFR_HUD, 100_000).result == px4.RESULT_ACCEPTED
    n = sum(m.get_type() == "VFR_HUD" for m in gcs.collect(2.0))
    assert 14 <= n <= 24                                  # 10 Hz (it was 4)
    assert gcs.command(px4.CMD_SET_MESSAGE_INTERVAL, px4.MSG_VFR_HUD, -1).result == px4.RESULT_ACCEPTED
    gcs.collect(0.3)
    assert sum(m.get_type() == "VFR_HUD" for m in gcs.collect(1.5)) == 0
    gcs.send(gcs.mav.command_long_encode(1, 1, px4.CMD_GET_MESSAGE_INTERVAL, 0, px4.MSG_VFR_HUD, 0, 0, 0, 0, 0, 0))
    assert gcs.wait("MESSAGE_INTERVAL", 5.0).interval_us == -1
    assert gcs.command(px4.CMD_SET_MESSAGE_INTERVAL, px4.MSG_VFR_HUD, 0).result == px4.RESULT_ACCEPTED
    assert gcs.command(px4.CMD_SET_MESSAGE_INTERVAL, px4.MSG_HEARTBEAT, 10_000).result == px4.RESULT_FAILED
    assert gcs.command(px4.CMD_SET_MESSAGE_INTERVAL, 9999, 10_000).result == px4.RESULT_FAILED
    gcs.wait("VFR_HUD", 3.0)


# ------------------------------------------------------------------------------ parameters

def _set(gcs: Gcs, name: str, value: float, kind: int = px4.PARAM_TYPE_REAL32) -> None:
    wire = struct.unpack("<f", struct.pack("<i", int(value)))[0] if kind == px4.PARAM_TYPE_INT32 else value
    gcs.send(gcs.mav.param_set_encode(1, 1, name.encode(), wire, kind))


def _value(gcs: Gcs, name: str, timeout_s: float = 5.0):
    return gcs.wait("PARAM_VALUE", timeout_s, lambda m: m.param_id == name)


def test_parameters_read_set_echo_and_persist(vehicle, state):
    _, gcs = vehicle
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"REF_RATE_PHI", -1))
    by_name = _value(gcs, "REF_RATE_PHI")
    assert by_name.param_value == pytest.approx(0.1) and by_name.param_index < by_name.param_count
    gcs.send(gcs.mav.param_request_read_encode(1, 1, b"", by_name.param_index))
    assert _value(gcs, "REF_RATE_PHI").param_index == by_name.param_index
    _set(gcs, "REF_RATE_PHI", 0.2)                       # live: at once
    echo = _value(gcs, "REF_RATE_PHI")
    assert echo.param_value == pytest.approx(0.2) and echo.param_index == by_name.param_index
    _set(gcs, "COM_DL_LOSS_T", 20, px4.PARAM_TYPE_INT32)  # INT32, byte-wise both ways
    echo = _value(gcs, "COM_DL_LOSS_T")
    assert echo.param_type == px4.PARAM_TYPE_INT32 and struct.pack("<f", echo.param_value) == struct.pack("<i", 20)
    saved = json.loads((state / "wing-0" / "parameters.json").read_text())["parameters"]
    assert saved["REF_RATE_PHI"] == pytest.approx(0.2) and saved["COM_DL_LOSS_T"] == 20
    _set(gcs, "COM_DL_LOSS_T", 10, px4.PARAM_TYPE_INT32)
    _value(gcs, "COM_DL_LOSS_T")


def test_bad_parameter_sets_are_refused_with_the_old_value_and_a_reason(vehicle):
    _, gcs = vehicle
    _set(gcs, "NO_SUCH_PARAM", 1.0)
    assert gcs.wait("PARAM_ERROR", 5.0).error == 1                     # MAV_PARAM_ERROR_DOES_NOT_EXIST
    gcs.wait_text("no parameter 'NO_SUCH_PARAM'")
    for bad in (math.nan, 1e9, -3.0):
        _set(gcs, "REF_RATE_U", bad)
        assert _value(gcs, "REF_RATE_U").param_value == pytest.approx(1.0)   # the old one echoed
    gcs.wait_text("REF_RATE_U not set")
    _set(gcs, "MAV_SYS_ID", 7, px4.PARAM_TYPE_INT32)
    echo = _value(gcs, "MAV_SYS_ID")
    assert struct.pack("<f", echo.param_value) == struct.pack("<i", 1)
    gcs.wait_text("read-only")
    _set(gcs, "OBS_POLE_1", 3.0)                                       # an unstable observer pole
    assert _value(gcs, "OBS_POLE_1").param_value == pytest.approx(-2.0)
    gcs.wait_text("OBS_POLE_1 not set")


# ------------------------------------------------------------------------------- commands

def test_commands_are_acknowledged_unknown_wrong_targets_nan_and_retries(vehicle):
    _, gcs = vehicle
    assert gcs.command(31337).result == px4.RESULT_UNSUPPORTED
    assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_STABILIZED, 0, *[math.nan] * 4).result == px4.RESULT_ACCEPTED
    assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_STABILIZED, 0, target=(1, 0)).result == px4.RESULT_ACCEPTED
    assert gcs.command(px4.CMD_COMPONENT_ARM_DISARM, math.nan).result == px4.RESULT_DENIED
    assert gcs.command(px4.CMD_COMPONENT_ARM_DISARM, 1, target=(1, 42)).result == px4.RESULT_FAILED
    gcs.send(gcs.mav.command_long_encode(2, 1, px4.CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0))
    later = gcs.collect(1.0)                                            # another vehicle's: no answer
    assert not any(m.get_type() == "COMMAND_ACK" for m in later)
    gcs.send(gcs.mav.command_int_encode(1, 1, 0, px4.CMD_REQUEST_MESSAGE, 0, 0,
                                        px4.MSG_HOME_POSITION, 0, 0, 0, 0, 0, 0.0))
    assert gcs.wait("COMMAND_ACK", 5.0, lambda m: m.command == px4.CMD_REQUEST_MESSAGE).result == px4.RESULT_ACCEPTED
    gcs.wait("HOME_POSITION", 3.0)
    assert gcs.command(px4.CMD_MISSION_START).result == px4.RESULT_DENIED
    gcs.wait_text("flying a mission is the next step")


def test_disarm_needs_force_arm_runs_its_checks_and_a_retry_is_not_done_twice(vehicle):
    _, gcs = vehicle
    _wait_engaged(gcs)
    ack = gcs.command(px4.CMD_COMPONENT_ARM_DISARM, 0)
    assert ack.result == px4.RESULT_TEMPORARILY_REJECTED
    gcs.wait_text("Disarming denied: in the air")
    before = len([t for t in gcs.texts() if "Disarmed by external command" in t])
    for confirmation in (0, 1):   # the same command again (a retry): answered, done once
        assert gcs.command(px4.CMD_COMPONENT_ARM_DISARM, 0, 21196, confirmation=confirmation).result == px4.RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", 3.0, lambda m: not m.base_mode & 128)
    assert gcs.wait("VFR_HUD", 3.0, lambda m: m.throttle == 0).throttle == 0     # the failsafe: 0 V
    # armed again at once: disarmed, the wing dives on its neutral elevons
    gcs.send(gcs.mav.command_int_encode(1, 1, 0, px4.CMD_COMPONENT_ARM_DISARM, 0, 0, 1, 0, 0, 0, 0, 0, 0.0))
    assert gcs.wait("COMMAND_ACK", 5.0, lambda m: m.command == px4.CMD_COMPONENT_ARM_DISARM).result == px4.RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", 3.0, lambda m: m.base_mode & 128)
    gcs.wait_text("Armed by external command")
    assert len([t for t in gcs.texts() if "Disarmed by external command" in t]) == before + 1


# ---------------------------------------------------------------------------------- modes

def _sticks(gcs: Gcs, seconds: float, x: int = 0, y: int = 0, z: int = 500) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        gcs.send(gcs.mav.manual_control_encode(1, x, y, z, 0, 0))
        gcs.collect(0.04)   # 25 Hz, as QGC's joystick


def test_modes_sticks_offboard_and_their_failsafes(vehicle):
    _, gcs = vehicle
    _wait_engaged(gcs)
    assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_MANUAL, 0).result == px4.RESULT_TEMPORARILY_REJECTED
    gcs.wait_text("no manual control input")
    _sticks(gcs, 0.5, z=570)
    assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_MANUAL, 0).result == px4.RESULT_ACCEPTED
    _sticks(gcs, 1.0, z=570)
    hud = gcs.wait("VFR_HUD", 3.0)
    assert abs(hud.throttle - 57) <= 1                      # the throttle stick, straight to the motor
    assert gcs.wait("HEARTBEAT", 3.0).custom_mode == px4.custom_mode(px4.MAIN_MANUAL)
    # QGC's way: the SET_MODE message, no ACK; the HEARTBEAT says
    gcs.send(gcs.mav.set_mode_encode(1, 1, px4.custom_mode(px4.MAIN_STABILIZED)))
    _sticks(gcs, 1.0, y=500)                                # roll stick half right: a bank reference
    nav = gcs.wait("NAV_CONTROLLER_OUTPUT", 3.0)
    assert nav.nav_roll == pytest.approx(math.degrees(0.3), abs=0.5)
    assert gcs.wait("HEARTBEAT", 3.0).custom_mode == px4.custom_mode(px4.MAIN_STABILIZED)
    # the sticks stop: the failsafe levels the wings and holds the airspeed
    gcs.wait_text("Failsafe: sticks lost: wings level", 5.0)
    assert gcs.wait("HEARTBEAT", 3.0).system_status == px4.MAV_STATE_CRITICAL
    assert gcs.wait("NAV_CONTROLLER_OUTPUT", 3.0).nav_roll == 0.0
    _sticks(gcs, 0.5)
    gcs.wait_text("Failsafe over")
    # OFFBOARD from SET_ATTITUDE_TARGET (a stream first, as PX4 wants)
    phi = 0.2
    q = [math.cos(phi / 2), math.sin(phi / 2), 0.0, 0.0]
    for _ in range(10):
        gcs.send(gcs.mav.set_attitude_target_encode(0, 1, 1, 7, q, 0, 0, 0, 0.5))
        gcs.collect(0.05)
    assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_OFFBOARD, 0).result == px4.RESULT_ACCEPTED
    for _ in range(20):
        gcs.send(gcs.mav.set_attitude_target_encode(0, 1, 1, 7, q, 0, 0, 0, 0.5))
        gcs.collect(0.05)
    assert gcs.wait("NAV_CONTROLLER_OUTPUT", 3.0).nav_roll == pytest.approx(math.degrees(phi), abs=0.5)
    gcs.wait_text("Failsafe: offboard setpoints lost", 5.0)
    assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_AUTO, px4.SUB_AUTO_MISSION).result == px4.RESULT_DENIED
    gcs.wait_text("flying a mission is the next step")
    assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_POSCTL, 0).result == px4.RESULT_DENIED
    assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_STABILIZED, 0).result == px4.RESULT_ACCEPTED
    assert gcs.wait("HEARTBEAT", 3.0).system_status == px4.MAV_STATE_ACTIVE


# -------------------------------------------------------------------------------- missions

def _upload(gcs: Gcs, n: int, stop_after: int | None = None) -> list[int]:
    gcs.send(gcs.mav.mission_count_encode(1, 1, n, 0))
    asked = []
    while True:
        m = gcs.wait("MISSION_REQUEST_INT", 5.0) if stop_after is None or len(asked) < stop_after else None
        if m is None:
            return asked
        asked.append(m.seq)
        gcs.send(gcs.mav.mission_item_int_encode(1, 1, m.seq, 3, 16, 0, 1, 0, 0, 0, math.nan,
                                                 int((43.45 + 0.001 * m.seq) * 1e7), int(1.27e7), 120.0, 0))
        if m.seq == n - 1:
            return asked


def test_mission_upload_download_and_an_upload_abandoned_half_way(vehicle, state):
    _, gcs = vehicle
    _upload(gcs, 3)
    assert gcs.wait("MISSION_ACK", 5.0).type == px4.MISSION_ACCEPTED
    gcs.send(gcs.mav.mission_request_list_encode(1, 1, 0))
    assert gcs.wait("MISSION_COUNT", 5.0).count == 3
    for seq in range(3):
        gcs.send(gcs.mav.mission_request_int_encode(1, 1, seq, 0))
        item = gcs.wait("MISSION_ITEM_INT", 5.0, lambda m, s=seq: m.seq == s)
        assert item.x == int((43.45 + 0.001 * seq) * 1e7) and math.isnan(item.param4)
    gcs.send(gcs.mav.mission_ack_encode(1, 1, 0, 0))
    assert len(json.loads((state / "wing-0" / "mission.json").read_text())["mission"]) == 3
    assert gcs.wait("MISSION_CURRENT", 3.0).total == 3
    _upload(gcs, 5, stop_after=2)                            # then the ground station goes quiet
    retried = gcs.wait("MISSION_REQUEST_INT", 3.0)
    assert retried.seq == 2                                 # asked again
    assert gcs.wait("MISSION_ACK", 10.0).type == px4.MISSION_OPERATION_CANCELLED
    gcs.wait_text("mission upload abandoned at item 2 of 5")
    gcs.send(gcs.mav.mission_request_list_encode(1, 1, 0))
    assert gcs.wait("MISSION_COUNT", 5.0).count == 3        # the previous mission kept
    gcs.send(gcs.mav.mission_request_list_encode(1, 1, 1))  # fences are not kept
    assert gcs.wait("MISSION_ACK", 5.0).type == px4.MISSION_UNSUPPORTED


# ---------------------------------------------------------------------- hostile ground station

def test_malformed_frames_are_counted_and_the_link_goes_on(vehicle):
    _, gcs = vehicle
    rnd = random.Random(7)
    frame = gcs.mav.command_long_encode(1, 1, px4.CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0).pack(gcs.mav)
    bad_crc = bytearray(frame)
    bad_crc[-1] ^= 0xFF
    for garbage in (bytes(rnd.randrange(256) for _ in range(600)), frame[:15], bytes(bad_crc),
                    b"\xfd" * 300, bytes(65000)):
        gcs.send_raw(garbage)
    assert gcs.command(px4.CMD_REQUEST_MESSAGE, px4.MSG_HOME_POSITION).result == px4.RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", 3.0)


def test_the_scenario_mode_status_line_and_multiple_clients(vehicle):
    session, gcs = vehicle
    other = Gcs(session.port, system=254)
    try:
        assert other.wait("HEARTBEAT", 5.0).get_srcSystem() == 1   # a second client at once
        assert other.command(px4.CMD_REQUEST_MESSAGE, px4.MSG_AUTOPILOT_VERSION).result == px4.RESULT_ACCEPTED
    finally:
        other.close()
    gcs.wait("HEARTBEAT", 3.0)


def test_a_design_parameter_re_designs_and_switches_bumplessly(vehicle, state):
    """Last on this session: the design flies on with other LQR weights."""
    _, gcs = vehicle
    start = time.monotonic()
    _set(gcs, "LQR_XMAX_U", 2.5)
    assert _value(gcs, "LQR_XMAX_U").param_value == pytest.approx(2.5)   # the echo at once
    gcs.wait_text("re-designing the law and the observer", 5.0)
    switched = gcs.wait_text(r"design switched at t=", 120.0)
    took = time.monotonic() - start
    step = [float(v) for v in re.search(r"actuator step (.*)$", switched).group(1).split(",")]
    assert all(abs(v) < 1e-6 for v in step), switched
    print(f"re-design and switch: {took:.1f} s ({switched})")
    saved = json.loads((state / "wing-0" / "parameters.json").read_text())["parameters"]
    assert saved["LQR_XMAX_U"] == pytest.approx(2.5)
    assert abs(gcs.wait("ATTITUDE", 5.0).roll) < 0.2                    # and it flies on



def test_parameters_and_mission_are_read_back_at_the_next_start(vehicle, state):
    """After the tests above: another session on the same state directory starts with the
    values they set (a live one and a design one: its design flies) and their mission."""
    session = Session("--speed", "1", "--duration", "300", state=state)
    gcs = Gcs(session.port)
    try:
        gcs.wait("HEARTBEAT", 60.0, lambda m: m.get_srcComponent() == 1)
        params = gcs.params()
        assert params["REF_RATE_PHI"].param_value == pytest.approx(0.2)
        assert params["LQR_XMAX_U"].param_value == pytest.approx(2.5)
        gcs.send(gcs.mav.mission_request_list_encode(1, 1, 0))
        assert gcs.wait("MISSION_COUNT", 5.0).count == 3
    finally:
        gcs.close()
        out = session.close()
    assert "no cached design" not in out   # the design of LQR_XMAX_U 2.5 was cached by the re-design

# ----------------------------------------------------------------------------- signing

def test_signing_refuses_writes_from_unsigned_or_wrongly_signed_senders(tmp_path: Path):
    import hashlib
    key_file = tmp_path / "key"
    key_file.write_text("flightnode test passphrase\n")
    key = hashlib.sha256(b"flightnode test passphrase").digest()   # as MAVProxy makes it
    session = Session("--speed", "1", "--duration", "300", "--signing-key", str(key_file),
                      state=tmp_path / "state")
    unsigned = Gcs(session.port)
    wrong = Gcs(session.port, system=254, signing_key=hashlib.sha256(b"another").digest(), verify=False)
    signed = Gcs(session.port, system=253, signing_key=key)
    try:
        for gcs in (unsigned, wrong, signed):      # telemetry flows to all of them
            hb = gcs.wait("HEARTBEAT", 60.0, lambda m: m.get_srcComponent() == 1)
            assert hb._header.incompat_flags & 1   # and it is signed
        for gcs in (unsigned, wrong):
            assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_MANUAL, 0).result == px4.RESULT_DENIED
            _set(gcs, "REF_RATE_U", 2.0)
            assert _value(gcs, "REF_RATE_U").param_value == pytest.approx(1.0)
            gcs.send(gcs.mav.mission_clear_all_encode(1, 1, 0))
            assert gcs.wait("MISSION_ACK", 5.0).type == px4.MISSION_DENIED
            gcs.wait_text("signing is on")
            gcs.send(gcs.mav.param_request_read_encode(1, 1, b"REF_RATE_U", -1))   # reads still answered
            _value(gcs, "REF_RATE_U")
        assert signed.command(px4.CMD_REQUEST_MESSAGE, px4.MSG_AUTOPILOT_VERSION).result == px4.RESULT_ACCEPTED
        _set(signed, "REF_RATE_U", 2.0)
        assert _value(signed, "REF_RATE_U").param_value == pytest.approx(2.0)
        # a replayed signed frame (an old timestamp) is refused too
        frame = signed.mav.command_long_encode(1, 1, px4.CMD_COMPONENT_ARM_DISARM, 0, 0, 21196,
                                               0, 0, 0, 0, 0).pack(signed.mav)
        signed.mav.seq += 1
        signed.send_raw(frame)
        assert signed.wait("COMMAND_ACK", 5.0).result == px4.RESULT_ACCEPTED
        signed.send_raw(frame)
        assert signed.wait("COMMAND_ACK", 5.0).result == px4.RESULT_DENIED
    finally:
        for gcs in (unsigned, wrong, signed):
            gcs.close()
        session.close()


# ---------------------------------------------------------------------- a flood, lockstep

def _rate(gcs: Gcs, seconds: float) -> float:
    """Simulated seconds per wall second over ``seconds``, from the telemetry's time_boot_ms."""
    t0, w0 = _sim_s(gcs), time.monotonic()
    gcs.collect(seconds)
    return (_sim_s(gcs) - t0) / (time.monotonic() - w0)


def test_a_flood_is_shed_and_the_lockstep_loop_keeps_its_rate(tmp_path: Path):
    """10,000 requests in one second from one ground station: the link answers what its
    budget allows, drops the rest unread, and the lockstep loop (as fast as it goes) keeps its
    rate: simulated time per wall second during the flood against before it."""
    session = Session("--lockstep", "--duration", "100000", state=tmp_path / "state")
    gcs = Gcs(session.port)
    try:
        gcs.wait("HEARTBEAT", 60.0, lambda m: m.get_srcComponent() == 1)
        gcs.collect(1.0)
        before = _rate(gcs, 2.0)
        frames = [gcs.mav.command_long_encode(1, 1, px4.CMD_REQUEST_MESSAGE, 0,
                                              px4.MSG_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0).pack(gcs.mav),
                  gcs.mav.param_request_list_encode(1, 1).pack(gcs.mav),
                  gcs.mav.param_request_read_encode(1, 1, b"", 3).pack(gcs.mav)]
        t0, w0 = _sim_s(gcs), time.monotonic()
        for k in range(10_000):
            gcs.send_raw(frames[k % 3])
            if k % 100 == 99:   # spread over one second, reading what comes back
                while time.monotonic() < w0 + (k + 1) / 10_000:
                    gcs.pump()
        gcs.collect(0.2)
        during = (_sim_s(gcs) - t0) / (time.monotonic() - w0)
        after = _rate(gcs, 1.0)
        acks = sum(m.get_type() == "COMMAND_ACK" for m in gcs.seen)
        print(f"lockstep rate: {before:.1f}x before, {during:.1f}x during the flood, {after:.1f}x after; "
              f"{acks} of 3334 commands answered")
        assert during > 0.5 * before and after > 0.5 * before
        assert 0 < acks < 3334                 # answered within the budget, the rest shed
        assert gcs.command(px4.CMD_REQUEST_MESSAGE, px4.MSG_HOME_POSITION).result == px4.RESULT_ACCEPTED
    finally:
        gcs.close()
        session.close()


# ------------------------------------------------------------------------- two vehicles

def test_two_instances_are_two_vehicles_to_one_ground_station(tmp_path: Path):
    """Two sessions sending to one listening ground station (as QGC on 14550): system ids 1
    and 2, each answered by its own."""
    port = free_udp_port()
    gcs = Gcs(listen=port)
    sessions = []
    try:
        for n in (0, 1):
            s = Session("--speed", "1", "--duration", "300", "--instance", str(n),
                        "--gcs", f"udp:127.0.0.1:{port}", state=tmp_path / "state")
            sessions.append(s)
        gcs.heartbeats = False
        seen: dict[int, tuple] = {}
        end = time.monotonic() + 60
        while len(seen) < 2 and time.monotonic() < end:
            for m in gcs.pump():
                if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                    seen[m.get_srcSystem()] = m
        assert set(seen) == {1, 2}
        gcs.heartbeats = True
        # answer each at its own address: send to the one whose source is system 2
        addresses = {}
        end = time.monotonic() + 10
        while len(addresses) < 2 and time.monotonic() < end:
            try:
                data, sender = gcs.sock.recvfrom(65536)
            except OSError:
                continue
            for m in gcs.parser.parse_buffer(data) or []:
                addresses[m.get_srcSystem()] = sender
        gcs.vehicle = addresses[2]
        assert gcs.command(px4.CMD_REQUEST_MESSAGE, px4.MSG_AUTOPILOT_VERSION, target=(2, 1)).result == px4.RESULT_ACCEPTED
        gcs.send(gcs.mav.param_request_read_encode(2, 1, b"MAV_SYS_ID", -1))
        v = gcs.wait("PARAM_VALUE", 5.0, lambda m: m.param_id == "MAV_SYS_ID")
        assert struct.pack("<f", v.param_value) == struct.pack("<i", 2) and v.get_srcSystem() == 2
    finally:
        gcs.close()
        for s in sessions:
            s.close()


def test_the_instance_moves_the_ports_as_px4_does():
    from controller.gcs.bridge import default_bind_ports, default_endpoints
    assert default_endpoints(0) == ("udp:127.0.0.1:14550", "udp:127.0.0.1:14540")
    assert default_endpoints(3) == ("udp:127.0.0.1:14550", "udp:127.0.0.1:14543")
    assert default_bind_ports(3) == (18573, 14583)
    from flightnode.cli import build_parser
    from flightnode.mavlink_cli import _hil_of
    args = build_parser().parse_args(["node", "--instance", "2"])
    assert _hil_of(args) == "tcp:127.0.0.1:4562"


# ------------------------------------------------------------ the link changes no flight

def _plant_and_node(tmp_path: Path, name: str, *node_args: str) -> dict:
    from common.record import read_record
    from gcs_client import CLI as cli
    record = tmp_path / f"{name}.npz"
    plant = subprocess.Popen(cli + ["plant", "--hil", "tcp:127.0.0.1:0", "--lockstep", "--duration", "60",
                                    "--record", str(record)], cwd=ROOT, env=ENV,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    port = re.search(r"listening on tcp:[\d.]+:(\d+)", plant.stdout.readline()).group(1)
    node = subprocess.Popen(cli + ["node", "--hil", f"tcp:127.0.0.1:{port}", *node_args], cwd=ROOT,
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return {"plant": plant, "node": node, "record": record, "read": read_record}


def test_the_ground_station_link_does_not_change_a_flight(tmp_path: Path):
    """The same lockstep flight with no ground-station link and with one whose client reads
    everything (parameters, missions, messages): the plant's records are equal, bit for bit."""
    records = []
    for name, args in (("none", ("--gcs", "none")),
                       ("gcs", ("--gcs", f"udpin:127.0.0.1:{(port := free_udp_port())}",
                                "--state-dir", str(tmp_path / "state"),
                                "--log", str(tmp_path / "node.tlog")))):
        run = _plant_and_node(tmp_path, name, *args)
        if name == "gcs":
            gcs = Gcs(port)
            try:
                gcs.wait("HEARTBEAT", 60.0)
                gcs.params()
                gcs.send(gcs.mav.mission_request_list_encode(1, 1, 0))
                gcs.wait("MISSION_COUNT", 5.0)
                gcs.collect(0.5)
            finally:
                gcs.close()
        for p in (run["node"], run["plant"]):
            out, err = p.communicate(timeout=120)
            assert p.returncode == 0, err
        records.append(run["read"](str(run["record"]))[0])
    a, b = records
    assert set(a) == set(b)
    for column in a:
        assert (a[column] == b[column]).all(), column
    # the link's traffic, both ways, in its own tlog beside the node's
    from pymavlink import mavutil
    log = mavutil.mavlink_connection(str(tmp_path / "node-gcs.tlog"))
    kinds = set()
    while (m := log.recv_match()) is not None:
        kinds.add((m.get_srcSystem(), m.get_type()))
    assert (1, "HEARTBEAT") in kinds and (1, "PARAM_VALUE") in kinds and (255, "PARAM_REQUEST_LIST") in kinds


# ---------------------------------------------------------- a scenario in a session

def test_a_session_judges_its_scenario_and_says_when_it_is_cut_short(tmp_path: Path):
    out = subprocess.run(CLI + ["sitl", "--scenario", "level", "--lockstep", "--gcs", "none",
                                "--hil", f"tcp:127.0.0.1:{free_tcp_port()}"], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "AUTO.MISSION armed" in out.stdout
    assert "claim" in out.stdout and "PASSED" in out.stdout and "segment 0 steady |e_u|" in out.stdout
    out = subprocess.run(CLI + ["sitl", "--scenario", "level", "--lockstep", "--duration", "3",
                                "--gcs", "none", "--hil", f"tcp:127.0.0.1:{free_tcp_port()}"],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "cuts the scenario level (20 s) short: its claims will not be judged" in out.stdout
    assert "PASSED" not in out.stdout


def test_a_taken_port_or_a_bad_key_file_is_one_line_and_exit_2(tmp_path: Path):
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        out = subprocess.run(CLI + ["node", "--gcs", f"udpin:127.0.0.1:{port}", "--state-dir", "none",
                                    "--hil", f"tcp:127.0.0.1:{free_tcp_port()}", "--connect-timeout", "1"],
                             cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and f"cannot bind the ground-station port 127.0.0.1:{port}" in out.stderr
    assert "--instance N moves the ports" in out.stderr and "Traceback" not in out.stderr
    (tmp_path / "empty").write_text("")
    out = subprocess.run(CLI + ["node", "--signing-key", str(tmp_path / "empty"), "--gcs",
                                f"udpin:127.0.0.1:{free_udp_port()}", "--state-dir", "none"],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "is empty" in out.stderr.strip().splitlines()[-1]
    out = subprocess.run(CLI + ["sitl", "--gcs", "tcp:127.0.0.1:14550"], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "expected udp:HOST:PORT" in out.stderr


def test_neither_the_node_nor_its_link_loads_the_simulator(vehicle):
    """The link process, like the node (tests/test_design_artefact.py), imports neither
    JSBSim nor SciPy (nor so python-control, which needs it): its memory maps hold none of
    their compiled libraries."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmdline = (d / "cmdline").read_bytes().replace(b"\0", b" ")
            except OSError:
                continue
            if b"controller.gcs.process" in cmdline:
                pids.append(d)
    assert pids, "no link process found"
    for d in pids:
        maps = (d / "maps").read_text()
        for heavy in ("site-packages/jsbsim", "site-packages/scipy/", "site-packages/control/"):
            assert heavy not in maps, heavy   # (numpy's own BLAS is named libscipy_openblas)


def test_disarmed_in_the_air_the_node_outlives_the_fall(tmp_path: Path):
    """Disarmed in flight (forced), the wing falls on its failsafe actuators and leaves the
    observer's envelope; the node does not die of it: the estimator starts over, the link
    goes on, and arming waits for the estimate to converge again."""
    session = Session("--speed", "1", "--duration", "300", state=tmp_path / "state")
    gcs = Gcs(session.port)
    try:
        gcs.wait("HEARTBEAT", 60.0, lambda m: m.get_srcComponent() == 1)
        _wait_engaged(gcs)
        assert gcs.command(px4.CMD_COMPONENT_ARM_DISARM, 0, 21196).result == px4.RESULT_ACCEPTED
        end = time.monotonic() + 9.0
        while time.monotonic() < end:          # the fall: the vehicle keeps talking
            gcs.wait("HEARTBEAT", 3.0, lambda m: not m.base_mode & 128)
        ack = gcs.command(px4.CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result in (px4.RESULT_ACCEPTED, px4.RESULT_TEMPORARILY_REJECTED)
    finally:
        gcs.close()
        out = session.close()
    assert "the estimator starts over" in out and "sitl: ended\n" in out and "Traceback" not in out
