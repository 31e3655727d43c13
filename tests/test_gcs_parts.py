"""The ground-station link's parts in one process: PX4's mode encoding, byte-wise parameters
and their file, the commander's rules and failsafes on a clock of its own, the mission
protocol's state machine, the wing's profile (its parameters, sticks, setpoints, the design
check), and the bumpless switch of a new design flown in closed loop."""

from __future__ import annotations

import dataclasses
import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from controller.design_store import obtain_design
from controller.gcs import px4
from controller.gcs.commander import Commander, vehicle_parameters
from controller.gcs.link import Client, TokenBucket
from controller.gcs.messages import Snapshot
from controller.gcs.missions import ITEM_RETRIES, ITEM_RETRY_S, MissionItem, Missions
from controller.gcs.params import ParamSpec, ParamTable, decode_value, encode_value
from controller.gcs.profile import CENTRED, Sticks
from controller.gcs.telemetry import ProtocolVersionMessage
from controller.wing.gcs import PROFILE
from controller.wing.law import Reference


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture(scope="module")
def design(wing_airframe):
    stack = wing_airframe.load_stack()
    return obtain_design(wing_airframe, stack, stack.design_options(), compute_here=True)


# ------------------------------------------------------------------------------- PX4 modes

def test_custom_mode_is_px4s_encoding_and_pymavlinks_names():
    assert px4.custom_mode(px4.MAIN_STABILIZED) == 458752
    assert px4.custom_mode(px4.MAIN_AUTO, px4.SUB_AUTO_MISSION) == 0x04040000
    assert px4.main_sub(px4.custom_mode(px4.MAIN_OFFBOARD)) == (6, 0)
    for mode in PROFILE.modes:   # what MAVProxy prints is what we mean
        assert mavutil.interpret_px4_mode(px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                          px4.custom_mode(mode.main, mode.sub)) == mode.name.replace("AUTO.", "")


def test_protocol_version_packs_as_common_xml_says():
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = ProtocolVersionMessage().pack(mav)
    assert frame[0] == 0xFD and frame[7] | frame[8] << 8 | frame[9] << 16 == 300
    payload = frame[10:-2]
    # MAVLink 2 trims trailing zeros of the payload; the fields, in wire order
    padded = payload + bytes(22 - len(payload))
    assert struct.unpack("<HHH", padded[:6]) == (200, 100, 200)
    crc = mavlink2.x25crc(frame[1:-2])
    crc.accumulate([217])
    assert crc.crc == frame[-2] | frame[-1] << 8


# ------------------------------------------------------------------------------- parameters

def test_int32_parameters_go_bytewise_and_come_back():
    spec = ParamSpec("X_INT", "int", 3, 0, 10, "", "", "mode")
    wire = encode_value(spec, 3)
    assert struct.pack("<f", wire) == struct.pack("<i", 3)      # 4.2e-45, not 3.0
    assert decode_value(spec, wire, px4.PARAM_TYPE_INT32) == 3
    assert decode_value(spec, 3.0, px4.PARAM_TYPE_REAL32) == 3  # a REAL32-typed set: its number
    real = ParamSpec("X_REAL", "float", 0.8, 0, 1, "", "", "mode")
    assert encode_value(real, 0.8) == 0.8 and decode_value(real, 0.5, px4.PARAM_TYPE_REAL32) == 0.5


def test_checks_refuse_nan_out_of_range_non_integer_and_read_only():
    spec = ParamSpec("X", "float", 1.0, 0.5, 2.0, "s", "", "mode")
    assert spec.check(1.5) is None
    assert "not a finite" in spec.check(math.nan) and "outside" in spec.check(3.0)
    assert "integer" in ParamSpec("N", "int", 1, 0, 2, "", "", "mode").check(1.5)
    assert "one of" in ParamSpec("E", "int", 0, 0, 5, "", "", "mode", {0: "a", 1: "b"}).check(3)
    assert "read-only" in ParamSpec("R", "int", 1, 0, 2, "", "", "system", read_only=True).check(1)
    # a REAL32 that is the default's on the wire is the default itself (the default design)
    real = ParamSpec("Y", "float", 0.8, 0.0, 1.0, "", "", "design")
    assert real.from_wire(struct.unpack("<f", struct.pack("<f", 0.8))[0]) == 0.8


def test_parameter_file_keeps_changes_and_drops_what_is_no_longer_valid(tmp_path: Path):
    specs = vehicle_parameters(PROFILE)
    path = tmp_path / "p" / "parameters.json"
    table = ParamTable(specs, path)
    assert len(table) == len(specs) and table.index("COM_RC_LOSS_T") == 0
    table.set("COM_RC_LOSS_T", 2.0)
    table.set("REF_RATE_PHI", 0.2)
    table.save()
    assert json.loads(path.read_text())["parameters"] == {"COM_RC_LOSS_T": 2.0, "REF_RATE_PHI": 0.2}
    again = ParamTable(specs, path)
    assert again.value("COM_RC_LOSS_T") == 2.0 and again.value("REF_RATE_PHI") == 0.2
    path.write_text(json.dumps({"parameters": {"COM_RC_LOSS_T": -5, "NOPE": 1, "REF_RATE_U": "x"}}))
    assert ParamTable(specs, path).value("COM_RC_LOSS_T") == 0.5   # dropped, the default
    path.write_text("{ not json")
    assert ParamTable(specs, path).value("COM_RC_LOSS_T") == 0.5


def test_every_parameter_name_fits_the_wire_and_the_wing_has_each_kind():
    specs = vehicle_parameters(PROFILE)
    assert all(len(s.name) <= 16 for s in specs)
    groups = {s.group for s in specs}
    assert groups == {"design", "live", "mode", "system"}
    names = {s.name for s in specs}
    for expected in ("LQR_XMAX_U", "OBS_POLE_1", "OBS_GAIN", "DSGN_AIRSPD", "REF_RATE_PHI",
                     "FW_STALL_MRG", "COM_RC_LOSS_T", "COM_DL_LOSS_T", "SENS_OBSERVER"):
        assert expected in names


def test_design_parameters_round_trip_through_the_options(design):
    values = dict(ParamTable(vehicle_parameters(PROFILE)).values)
    values.update(PROFILE.design_values(design))
    assert PROFILE.design_options(design.options, values) == design.options
    values["LQR_XMAX_U"] = 2.0
    assert PROFILE.design_options(design.options, values).lqr_state_max[0] == 2.0
    values["OBS_POLE_3"] = 1.0   # an unstable pole: the design options refuse it
    with pytest.raises(ValueError, match="negative real number"):
        PROFILE.design_options(design.options, values)


def test_the_design_check_finds_an_unstable_closed_loop_and_observer(design):
    assert PROFILE.check_design(design, "improved") is None
    p = design.points[0]
    bad = dataclasses.replace(design, points=(dataclasses.replace(p, K=-p.K),) + design.points[1:])
    assert "closed loop" in PROFILE.check_design(bad, "improved")
    obs = dataclasses.replace(p.observer, L_prop=-3.0 * p.observer.L_prop)
    bad = dataclasses.replace(design, points=(dataclasses.replace(p, observer=obs),) + design.points[1:])
    assert "observer" in PROFILE.check_design(bad, "improved")


# ------------------------------------------------------------------------- sticks, setpoints

def test_sticks_set_the_references_and_centred_is_the_level_reference(design, wing_airframe):
    values = ParamTable(vehicle_parameters(PROFILE)).values
    law_ref = wing_airframe.load_stack().controller(design).law.hold_reference()
    assert PROFILE.stick_reference(design, CENTRED, values) == law_ref
    r = PROFILE.stick_reference(design, Sticks(-1.0, 1.0, 1.0, 0.0), values)
    assert r.phi_rad == pytest.approx(0.6) and r.gamma_rad == pytest.approx(0.1)
    assert r.u_mps == pytest.approx(min(law_ref.u_mps + 5.0, design.airspeeds_mps[-1]))


def test_manual_sticks_go_to_the_elevons_around_their_trim(design):
    values = ParamTable(vehicle_parameters(PROFILE)).values
    est = design_estimate(design)
    trim = design.nominal.model.trim
    c = PROFILE.manual_command(design, est, Sticks(0.0, 0.0, 0.57, 0.0), values)
    assert c.elevator_rad == pytest.approx(trim.elevator_rad) and c.aileron_rad == pytest.approx(trim.aileron_rad)
    assert c.voltage_v == pytest.approx(0.57 * design.params.battery_voltage_v) and c.thrust_cmd_n > 0
    right = PROFILE.manual_command(design, est, Sticks(0.0, 0.2, 0.5, 0.0), values)
    assert right.aileron_rad < 0   # roll right: a negative aileron (a positive one rolls left)
    fs = PROFILE.failsafe_command(design, est)
    assert PROFILE.actuators(fs) == (0.0, 0.0, 0.0) and fs.thrust_cmd_n == 0.0


def design_estimate(design):
    from observer.luenberger import StateEstimate
    t = design.nominal.model.trim
    return StateEstimate(t.u_mps, t.v_mps, t.w_mps, 0.0, 0.0, 0.0, t.phi_rad, t.theta_rad,
                         (0.0, 0.0, 0.0), t.omega_radps, t.thrust_n)


def test_attitude_setpoints_become_references_and_bad_ones_are_ignored(design):
    values = ParamTable(vehicle_parameters(PROFILE)).values
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    phi = 0.3
    q = [math.cos(phi / 2), math.sin(phi / 2), 0.0, 0.0]
    r = PROFILE.offboard_reference(design, mav.set_attitude_target_encode(0, 1, 1, 7, q, 0, 0, 0, 0.5),
                                   None, values)
    assert isinstance(r, Reference) and r.phi_rad == pytest.approx(phi) and r.gamma_rad == pytest.approx(0.0, abs=1e-9)
    assert r.u_mps == pytest.approx(design.nominal.model.trim.u_mps)
    assert isinstance(PROFILE.offboard_reference(
        design, mav.set_attitude_target_encode(0, 1, 1, 7, [0, 0, 0, 0], 0, 0, 0, 0.5), r, values), str)
    assert isinstance(PROFILE.offboard_reference(
        design, mav.set_attitude_target_encode(0, 1, 1, 7, q, 0, 0, 0, math.nan), r, values), str)
    kept = PROFILE.offboard_reference(   # attitude ignored: only the airspeed moves
        design, mav.set_attitude_target_encode(0, 1, 1, 7 | 128, [0, 0, 0, 0], 0, 0, 0, 1.0), r, values)
    assert kept.phi_rad == r.phi_rad and kept.u_mps > r.u_mps


# --------------------------------------------------------------------------------- commander

def _commander(design, scenario=None):
    clock = Clock()
    said: list[tuple[int, str]] = []
    values = dict(ParamTable(vehicle_parameters(PROFILE)).values)
    c = Commander(PROFILE, design, values, scenario, lambda sev, text: said.append((sev, text)), clock)
    return c, clock, said, values


def _snapshot(design, engaged=True):
    return Snapshot(0.0, 10.0, 2500, engaged, design_estimate(design),
                    Reference(design.nominal.model.trim.u_mps, 0.0, 0.0), None, None, 1, 0, 0)


def test_arming_runs_the_prearm_checks_and_disarming_in_the_air_needs_force(design):
    c, clock, said, _ = _commander(design)
    assert c.armed and c.mode.name == "STABILIZED"
    assert c.arm(False, False)[0] == px4.RESULT_TEMPORARILY_REJECTED
    assert c.arm(False, True) == (px4.RESULT_ACCEPTED, "Disarmed by external command: failsafe actuators")
    assert c.directive().armed is False
    result, text = c.arm(True, False)
    assert result == px4.RESULT_TEMPORARILY_REJECTED and "plant link" in text   # no snapshot yet
    c.on_snapshot(_snapshot(design, engaged=False))
    assert "observer not converged" in c.arm(True, False)[1]
    c.on_snapshot(_snapshot(design))
    c.design_ok = "unstable"
    assert "design not valid" in c.arm(True, False)[1]
    c.design_ok = None
    clock.t += 2.0   # the node has not said anything for 2 s: the plant link is lost
    assert "plant link" in c.arm(True, False)[1]
    c.on_snapshot(_snapshot(design))
    assert c.arm(True, False) == (px4.RESULT_ACCEPTED, "Armed by external command")
    assert c.arm(True, False) == (px4.RESULT_ACCEPTED, "")   # armed already: done, nothing again


def test_modes_px4_encoding_refusals_and_the_scenario(design):
    c, clock, said, _ = _commander(design, scenario="steps")
    assert c.mode.name == "AUTO.MISSION" and c.directive().kind == "auto"
    assert c.custom_mode() == 0x04040000 and c.base_mode() & 128
    assert c.set_mode(1, px4.MAIN_AUTO, px4.SUB_AUTO_MISSION) == (px4.RESULT_ACCEPTED, "")
    result, text = c.set_mode(1, px4.MAIN_POSCTL, 0)
    assert result == px4.RESULT_DENIED and "POSCTL is not a mode" in text
    assert c.set_mode(1, px4.MAIN_MANUAL, 0)[0] == px4.RESULT_TEMPORARILY_REJECTED   # no sticks
    assert c.set_mode(1, px4.MAIN_OFFBOARD, 0)[0] == px4.RESULT_TEMPORARILY_REJECTED  # no setpoint
    result, text = c.set_mode(1, px4.MAIN_STABILIZED, 0)
    assert result == px4.RESULT_ACCEPTED and "cannot be resumed" in text
    result, text = c.set_mode(1, px4.MAIN_AUTO, px4.SUB_AUTO_MISSION)
    assert result == px4.RESULT_DENIED and "flying a mission is the next step" in text
    # PX4's Hold, as the wing can (MAVSDK's Offboard.stop() asks for it): wings level
    assert c.set_mode(1, px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)[0] == px4.RESULT_ACCEPTED
    hold = c.directive()
    assert hold.kind == "law" and hold.reference.phi_rad == 0.0 and hold.reference.gamma_rad == 0.0
    assert c.base_mode() & px4.MAV_MODE_FLAG_AUTO_ENABLED
    # the standard flags, without the custom mode (PX4 decodes them)
    c.on_sticks(CENTRED)
    assert c.set_mode(64, 0, 0)[0] == px4.RESULT_ACCEPTED and c.mode.name == "MANUAL"
    assert c.directive().kind == "manual"


def test_failsafes_start_and_end_on_their_timeouts(design):
    c, clock, said, values = _commander(design)
    c.on_snapshot(_snapshot(design))
    c.on_sticks(Sticks(0.0, 0.5, 0.5, 0.0))
    assert c.directive().reference.phi_rad == pytest.approx(0.3)
    clock.t += 0.4
    c.tick()
    assert c.failsafe is None
    clock.t += 0.2   # COM_RC_LOSS_T 0.5 s passed
    c.tick()
    assert c.failsafe == "sticks lost" and c.system_status() == px4.MAV_STATE_CRITICAL
    d = c.directive()
    assert d.kind == "law" and d.reference.phi_rad == 0.0 and d.reference.gamma_rad == 0.0
    assert "Failsafe: sticks lost: wings level" in said[-1][1]
    c.on_sticks(CENTRED)
    c.tick()
    assert c.failsafe is None and "Failsafe over" in said[-1][1]
    # the ground station's heartbeat: lost after COM_DL_LOSS_T (NAV_DLL_ACT 1)
    c.on_gcs_heartbeat()
    for _ in range(11):
        clock.t += 1.0
        c.on_sticks(CENTRED)
        c.tick()
    assert c.failsafe == "ground station lost"
    values["NAV_DLL_ACT"] = 0
    c.tick()
    assert c.failsafe is None
    # offboard: a setpoint then silence
    c.on_offboard(Reference(16.0, 0.1, 0.0))
    assert c.set_mode(1, px4.MAIN_OFFBOARD, 0)[0] == px4.RESULT_ACCEPTED
    assert c.directive().reference == Reference(16.0, 0.1, 0.0)
    clock.t += 1.5
    c.tick()
    assert c.failsafe == "offboard setpoints lost"
    assert c.directive().reference == Reference(16.0, 0.0, 0.0)   # wings level, airspeed held


# ---------------------------------------------------------------------------------- missions

class _Recorder:
    def __init__(self) -> None:
        self.parser = mavlink2.MAVLink(None)
        self.got: list = []

    def send(self, client, frame: bytes) -> None:
        self.got.extend(self.parser.parse_buffer(frame) or [])

    def last(self, kind: str):
        return next(m for m in reversed(self.got) if m.get_type() == kind)


def _missions(tmp_path: Path):
    clock = Clock()
    rec = _Recorder()
    said: list = []
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    m = Missions(mav, tmp_path / "mission.json", rec.send, lambda s, t: said.append(t), clock)
    client = Client(0, ("127.0.0.1", 1), False, 0.0, TokenBucket(10, 0.0), system_id=255, component_id=190)
    return m, rec, said, clock, client, mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)


def _item(gcs, seq: int, lat: float = 43.44, frame: int = 3, p1: float = 0.0):
    return gcs.mission_item_int_encode(1, 1, seq, frame, 16, 0, 1, p1, 0, 0, math.nan,
                                       int(lat * 1e7), int(1.26 * 1e7), 120.0, 0)


def test_mission_upload_download_persist_and_clear(tmp_path: Path):
    m, rec, said, clock, client, gcs = _missions(tmp_path)
    m.handle(client, gcs.mission_count_encode(1, 1, 3, 0), True)
    assert rec.last("MISSION_REQUEST_INT").seq == 0
    m.handle(client, _item(gcs, 1), True)                     # out of order: the expected asked again
    assert rec.last("MISSION_REQUEST_INT").seq == 0
    for seq in range(3):
        m.handle(client, _item(gcs, seq), True)
    assert rec.last("MISSION_ACK").type == px4.MISSION_ACCEPTED and len(m.items) == 3
    assert math.isnan(m.items[0].param4)                      # NaN: unused, accepted
    again = Missions(m.mav, tmp_path / "mission.json", rec.send, lambda *_: None, clock)
    assert repr(again.items) == repr(m.items)                 # persisted (NaN is not == NaN)
    m.handle(client, gcs.mission_request_list_encode(1, 1, 0), True)
    assert rec.last("MISSION_COUNT").count == 3
    m.handle(client, gcs.mission_request_int_encode(1, 1, 2, 0), True)
    assert rec.last("MISSION_ITEM_INT").seq == 2 and rec.last("MISSION_ITEM_INT").x == int(43.44e7)
    m.handle(client, gcs.mission_request_int_encode(1, 1, 7, 0), True)
    assert rec.last("MISSION_ACK").type == px4.MISSION_INVALID_SEQUENCE
    m.handle(client, gcs.mission_request_list_encode(1, 1, 1), True)   # fences are not kept
    assert rec.last("MISSION_ACK").type == px4.MISSION_UNSUPPORTED
    m.handle(client, gcs.mission_clear_all_encode(1, 1, 0), False)     # unsigned, with signing on
    assert rec.last("MISSION_ACK").type == px4.MISSION_DENIED and len(m.items) == 3
    m.handle(client, gcs.mission_clear_all_encode(1, 1, 0), True)
    assert rec.last("MISSION_ACK").type == px4.MISSION_ACCEPTED and m.items == []


def test_an_invalid_item_or_an_abandoned_upload_keeps_the_previous_mission(tmp_path: Path):
    m, rec, said, clock, client, gcs = _missions(tmp_path)
    m.handle(client, gcs.mission_count_encode(1, 1, 1, 0), True)
    m.handle(client, _item(gcs, 0), True)
    kept = list(m.items)
    m.handle(client, gcs.mission_count_encode(1, 1, 2, 0), True)
    m.handle(client, _item(gcs, 0, lat=95.0), True)            # latitude out of range: param 5
    assert rec.last("MISSION_ACK").type == px4.MISSION_INVALID_PARAM1 + 4 and m.items == kept
    m.handle(client, gcs.mission_count_encode(1, 1, 2, 0), True)
    m.handle(client, _item(gcs, 0, frame=1), True)             # a local frame: not taken
    assert rec.last("MISSION_ACK").type == px4.MISSION_UNSUPPORTED_FRAME
    m.handle(client, gcs.mission_count_encode(1, 1, 4, 0), True)
    m.handle(client, _item(gcs, 0), True)
    requests = sum(1 for x in rec.got if x.get_type() == "MISSION_REQUEST_INT")
    for _ in range(ITEM_RETRIES + 1):                          # then the GCS goes silent
        clock.t += ITEM_RETRY_S + 0.01
        m.tick()
    assert sum(1 for x in rec.got if x.get_type() == "MISSION_REQUEST_INT") == requests + ITEM_RETRIES
    assert rec.last("MISSION_ACK").type == px4.MISSION_OPERATION_CANCELLED
    assert m.items == kept and "abandoned at item 1 of 4" in said[-1]
    other = dataclasses.replace(client, address=("127.0.0.1", 2))
    m.handle(client, gcs.mission_count_encode(1, 1, 2, 0), True)
    m.handle(other, gcs.mission_count_encode(1, 1, 2, 0), True)   # one upload at a time
    assert rec.last("MISSION_ACK").type == px4.MISSION_DENIED


# ------------------------------------------------------------------------- the bumpless switch

def test_a_new_design_takes_over_without_a_jump_in_the_actuators(wing_airframe, design):
    """Closed loop in one process (the plant's World and the flight controller), a bank and a
    climb asked: after 6 s a design with other LQR weights takes over. Its first command is the
    one the flying design had computed for that tick (the step is rounding), and the flight
    goes on; a plain swap of the controllers (the new law's states from zero) jumps."""
    from sitl.world import World, WorldOptions
    from link.channels import decoder, encoder
    stack = wing_airframe.load_stack()
    other = obtain_design(wing_airframe, stack, dataclasses.replace(
        design.options, lqr_state_max=(2.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.2, 0.2),
        lqr_integral_max=(0.3, 0.2, 0.2)), compute_here=True)
    assert not np.allclose(other.nominal.K, design.nominal.K)

    def fly(switch: str) -> tuple[np.ndarray, np.ndarray, float]:
        world = World(WorldOptions(airframe="wing", seed=2), wing_airframe)
        ctl = stack.controller(design)
        to_wire, (_, to_physical) = encoder(wing_airframe.wire_channels), decoder(wing_airframe.wire_channels)
        controls = [0.0] * 16
        applied: list[tuple] = []
        ref = Reference(design.nominal.model.trim.u_mps + 2.0, 0.15, 0.02)
        ctl.set_reference(ref)
        step = None
        for k in range(250 * 9):
            if k == 250 * 6:
                before = np.array(ctl.command_ahead.actuators)
                new = stack.controller(other)
                if switch == "bumpless":
                    PROFILE.transfer(ctl, new)
                else:   # the new controller's observer carried on, its law from zero
                    new.observer.carry_on_from(ctl.observer)
                    new.carry_on_from(ctl, new.law.command(ctl.estimate, ctl.reference))
                step = np.array(new.command_ahead.actuators) - before
                ctl = new
            accel, gyro = world.imu_sample()
            cmd = ctl.command(accel, gyro)
            ctl.update()
            applied.append(cmd.actuators)
            to_wire(cmd.actuators, controls)
            world.apply(to_physical(controls))
            world.advance()
        jitter = np.percentile(np.abs(np.diff(np.array(applied[:250 * 6]), axis=0)), 50, axis=0)
        return step, jitter, abs(world.plant.truth().phi_rad - ref.phi_rad)

    step, jitter, phi_error = fly("bumpless")
    naive, _, _ = fly("naive")
    assert np.all(np.abs(step) < 1e-9), step            # rad, rad, V
    assert np.any(np.abs(naive) > 5.0 * jitter), (naive, jitter)
    assert phi_error < 0.05   # 3 s after the switch the bank is held
