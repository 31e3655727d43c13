"""The quadrotor's side of the ground-station link: its profile in one process (parameters,
the design check, setpoints, sticks and failsafe references, the attitude modes' mapping, the
bumpless switch of a new design flown in closed loop), then a real quad SITL session driven by
a pymavlink ground station: connect, parameters, a refused and a live re-design, OFFBOARD
position setpoints flown, STABILIZED by SET_MODE with MANUAL_CONTROL sticks, OFFBOARD attitude
setpoints (SET_ATTITUDE_TARGET) flown and a rates-only one refused, the failsafe's descent to
the floor, disarm and arm, asserted on simulated time, the estimated attitude and position."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from aircraft.registry import find_airframe
from common.frames import attitude_quaternion
from controller.design_store import obtain_design
from controller.gcs import px4
from controller.gcs.commander import Commander, vehicle_parameters
from controller.gcs.messages import Snapshot
from controller.gcs.profile import CENTRED, Sticks
from controller.quad.gcs import PROFILE
from controller.quad.law import AttitudeReference, PositionReference, QuadReference
from gcs_client import Gcs, Session


@pytest.fixture(scope="module")
def quad():
    return find_airframe("quad")


@pytest.fixture(scope="module")
def design(quad):
    stack = quad.load_stack()
    return obtain_design(quad, stack, stack.design_options(position="mocap"), compute_here=True)


def _values() -> dict[str, float]:
    return {s.name: s.default for s in vehicle_parameters(PROFILE)}


# ------------------------------------------------------------------------------ the profile

def test_parameters_round_trip_and_the_check_refuses_unstable_loops_and_filters(quad, design):
    stack = quad.load_stack()
    values = _values()
    assert all(len(name) <= 16 for name in values)
    assert PROFILE.design_options(design.options, values) == design.options
    assert PROFILE.design_values(design).items() <= values.items()
    assert PROFILE.check_design(design, "aided") is None
    for change, why in (
            (dict(altitude=dataclasses.replace(design.altitude, kd_ns_per_m=0.0)), "altitude loop"),
            (dict(position=dataclasses.replace(design.position, kp_rad_per_m=-0.1)), "position loop"),
            (dict(roll=dataclasses.replace(design.roll, K=-design.roll.K)), "roll loop"),
            (dict(estimator=dataclasses.replace(design.estimator, mahony=dataclasses.replace(
                design.estimator.mahony, ki_per_s2=0.0))), "attitude filter")):
        assert why in PROFILE.check_design(dataclasses.replace(design, **change), "aided")
    assert stack.gcs_profile("traditional") is None   # its modes give positions: the cascade's


def test_setpoints_sticks_and_the_failsafe_land_where_it_is(design):
    mav = mavlink2.MAVLink(None)
    values = _values()
    h = design.options.hover_height_m
    assert PROFILE.stick_reference(design, CENTRED, values) == design_law_hold(design)
    ref = PROFILE.stick_reference(design, Sticks(1.0, -0.5, 1.0, 0.0), values)
    assert ref.target == PositionReference(1.0, -0.5, -(h + 2 * 0.5 * 0.5), 0.0)

    def setpoint(mask: int, x: float, y: float, z: float, yaw: float = 0.0, frame: int = 1):
        return mav.set_position_target_local_ned_encode(0, 1, 1, frame, mask, x, y, z,
                                                        0, 0, 0, 0, 0, 0, yaw, 0)
    got = PROFILE.offboard_reference(design, setpoint(3576 & ~1024, 0.5, -0.25, -1.5, 1.0), None, values)
    assert got == QuadReference("position", PositionReference(0.5, -0.25, -1.5, 1.0))
    assert PROFILE.offboard_reference(design, setpoint(3576, 0.5, -0.25, -1.5, 1.0), got,
                                      values).target.yaw_rad == 1.0   # yaw ignored: kept
    for bad in (setpoint(3576, math.nan, 0, -1), setpoint(3576, 0, 0, 2.0), setpoint(3576, 0, 0, -1, frame=8),
                setpoint(3527, 0, 0, -1), setpoint(3576, 1e4, 0, -1)):
        assert isinstance(PROFILE.offboard_reference(design, bad, None, values), str)
    flying = design_law_hold(design)
    est = _estimate_at(design, 0.4, 0.2, -1.2, 0.3)
    land = PROFILE.hold_reference(design, est, flying)
    assert land == QuadReference("land", PositionReference(0.4, 0.2, 0.0, 0.3))
    hold = PROFILE.hold_reference(design, est, flying, PROFILE.mode(px4.MAIN_AUTO, px4.SUB_AUTO_LOITER))
    assert hold == QuadReference("position", PositionReference(0.4, 0.2, -1.2, 0.3))


def test_stabilized_altitude_and_attitude_setpoints_map_to_the_attitude_entry(design):
    """PX4's MC Stabilized (MANUAL the same), Altitude, and SET_ATTITUDE_TARGET with its
    type_mask, to the law's attitude references."""
    mav = mavlink2.MAVLink(None)
    values = _values()
    tilt, weight = values["STAB_TILT_MAX"], design.params.weight_n
    full = design.params.weight_n + design.altitude.u_max_n
    stab, manual, alt = (PROFILE.mode(main, 0) for main in (px4.MAIN_STABILIZED, px4.MAIN_MANUAL,
                                                              px4.MAIN_ALTCTL))
    for mode in (stab, manual):
        centred = PROFILE.stick_reference(design, CENTRED, values, mode)
        assert centred == QuadReference("attitude", AttitudeReference(0.0, 0.0, weight, None, 0.0))
        # stick forward and right: nose down, right wing down; full throttle, half yaw right
        got = PROFILE.stick_reference(design, Sticks(1.0, 0.5, 1.0, 0.5), values, mode).target
        assert (got.phi_rad, got.theta_rad, got.thrust_n, got.yaw_rad, got.yaw_rate_radps) == pytest.approx(
            (0.5 * tilt, -tilt, full, None, 0.5 * values["STAB_YAWR_MAX"]))
        assert PROFILE.stick_reference(design, Sticks(0, 0, 0.25, 0), values, mode).target.thrust_n == \
            pytest.approx(0.5 * weight)
    hold = PROFILE.stick_reference(design, Sticks(0.0, 0.0, 0.55, 0.0), values, alt).target
    assert hold.thrust_n is None and hold.vd_mps == 0.0                 # the centre band holds
    up = PROFILE.stick_reference(design, Sticks(0.0, 0.0, 1.0, 0.0), values, alt).target
    assert up.vd_mps == pytest.approx(-values["ALT_STICK_VZ"])            # full throttle: climb
    assert PROFILE.stick_reference(design, CENTRED, values, PROFILE.mode(px4.MAIN_POSCTL, 0)).mode == "position"

    def setpoint(mask: int, roll: float, pitch: float, yaw: float, thrust: float = 0.5,
                 rates=(0.0, 0.0, 0.0), q=None):
        q = list(attitude_quaternion(roll, pitch, yaw)) if q is None else q
        return mav.set_attitude_target_encode(0, 1, 1, mask, q, *rates, thrust)
    got = PROFILE.offboard_reference(design, setpoint(7, 0.1, -0.2, 1.0, 0.4), None, values)
    assert got.mode == "attitude"
    assert (got.target.phi_rad, got.target.theta_rad, got.target.yaw_rad, got.target.thrust_n) == \
        pytest.approx((0.1, -0.2, 1.0, 0.4 * full))
    # the tilt clipped to STAB_TILT_MAX; thrust ignored: the last kept (none: the hover's)
    clipped = PROFILE.offboard_reference(design, setpoint(7 | 64, 0.9, 0.0, 0.0, 7.0), got, values).target
    assert clipped.phi_rad == pytest.approx(tilt) and clipped.thrust_n == got.target.thrust_n
    assert PROFILE.offboard_reference(design, setpoint(7 | 64, 0, 0, 0), None, values).target.thrust_n == weight
    assert PROFILE.offboard_reference(design, setpoint(0, 0.1, 0, 0), None, values).mode == "attitude"  # zero rates
    for bad, why in ((setpoint(0, 0.1, 0, 0, rates=(0.0, 0.0, 0.3)), "body rates are not flown"),
                     (setpoint(128, 0, 0, 0, rates=(0.5, 0, 0)), "ACRO"),
                     (setpoint(7, 0, 0, 0, q=[0, 0, 0, 0]), "quaternion"),
                     (setpoint(7, 0, 0, 0, q=[math.nan, 0, 0, 0]), "quaternion"),
                     (setpoint(7, 0, 0, 0, 1.5), "not in 0..1"),
                     (setpoint(7 | 32, 0, 0, 0), "thrust_body"),
                     (setpoint(7, 0, 0, 0, math.nan), "not in 0..1")):
        assert why in PROFILE.offboard_reference(design, bad, None, values)


def design_law_hold(design) -> QuadReference:
    return QuadReference("position", PositionReference(0.0, 0.0, -design.options.hover_height_m))


def _estimate_at(design, north: float, east: float, down: float, psi: float):
    from controller.quad.estimator import QuadState
    from observer.quad import DragEstimate, QuadEstimate, TiltEstimate
    nav = QuadEstimate(north, east, down, 0, 0, 0, 0, 0, 0, 0, 0, psi, 0, 0, 0, (0, 0, 0), True)
    return QuadState(nav, DragEstimate(0, 0, 0, 0), TiltEstimate(0, 0), 3.8, True)


def test_the_commander_disarms_on_the_floor_without_force_and_flies_the_stick_modes(design):
    now = [0.0]
    said: list[str] = []
    c = Commander(PROFILE, design, _values(), None, lambda _, t: said.append(t), lambda: now[0])
    assert c.mode.name == "POSCTL" and c.armed
    assert c.set_mode(1, px4.MAIN_ACRO, 0)[0] == px4.RESULT_DENIED
    for main, name in ((px4.MAIN_MANUAL, "MANUAL"), (px4.MAIN_ALTCTL, "ALTCTL"),
                       (px4.MAIN_STABILIZED, "STABILIZED")):
        assert c.set_mode(1, main, 0) == (px4.RESULT_ACCEPTED, f"mode {name}")
        assert c.directive().reference.mode == "attitude"
    c.on_sticks(Sticks(0.0, 0.0, 0.5, 0.0))
    now[0] += 0.6   # sticks lost in Stabilized: hold where it is and land
    c.on_snapshot(Snapshot(0.0, 5.0, 1250, True, _estimate_at(design, 0.3, 0.1, -1.0, 0.2),
                           c.directive().reference, None, None, 0, 0, 0))
    c.tick()
    assert c.failsafe == "sticks lost"
    assert c.directive().reference == QuadReference("land", PositionReference(0.3, 0.1, 0.0, 0.2))
    assert c.set_mode(1, px4.MAIN_POSCTL, 0)[0] == px4.RESULT_ACCEPTED
    from controller.quad.law import MOTORS_OFF
    air = _estimate_at(design, 0, 0, -1.0, 0)
    c.on_snapshot(Snapshot(0.0, 5.0, 1250, True, air, design_law_hold(design), None, None, 0, 0, 0))
    assert c.arm(False, False)[0] == px4.RESULT_TEMPORARILY_REJECTED   # in the air
    floor = _estimate_at(design, 0, 0, -design.start.rest_height_m, 0)
    c.on_snapshot(Snapshot(0.0, 9.0, 2250, True, floor, design_law_hold(design), MOTORS_OFF, None, 0, 0, 0))
    assert c.arm(False, False) == (px4.RESULT_ACCEPTED, "Disarmed by external command: failsafe actuators")
    assert c.arm(True, False)[0] == px4.RESULT_ACCEPTED


def test_sticks_and_ground_station_lost_hold_where_it_is_and_land(design):
    """In Position: the sticks move the hover point; heard then silent, or every ground station
    silent, the failsafe holds the estimated position and descends to land."""
    now = [0.0]
    said: list[str] = []
    values = _values()
    c = Commander(PROFILE, design, values, None, lambda _, t: said.append(t), lambda: now[0])
    air = _estimate_at(design, 0.8, -0.4, -1.1, 0.0)
    c.on_snapshot(Snapshot(0.0, 5.0, 1250, True, air, design_law_hold(design), None, None, 0, 0, 0))
    c.on_sticks(Sticks(0.8, -0.4, 0.5, 0.0))
    assert c.directive().reference.target == PositionReference(0.8, -0.4, -1.0, 0.0)
    land = QuadReference("land", PositionReference(0.8, -0.4, 0.0, 0.0))
    now[0] += 0.6   # COM_RC_LOSS_T 0.5 s
    c.tick()
    assert c.failsafe == "sticks lost" and c.directive().reference == land
    assert said[-1] == ("Failsafe: sticks lost: holding north +0.80 m, east -0.40 m and "
                        "descending to land")
    c.on_sticks(CENTRED)
    c.tick()
    assert c.failsafe is None
    c.on_gcs_heartbeat()
    for _ in range(11):   # COM_DL_LOSS_T 10 s, the sticks still coming
        now[0] += 1.0
        c.on_sticks(CENTRED)
        c.tick()
    assert c.failsafe == "ground station lost" and c.directive().reference == land


def test_a_new_design_takes_over_without_a_jump_in_the_motors(quad, design):
    """Closed loop in one process, hovering at a point off the take-off one: after 5 s a design
    with slower roll and pitch loops takes over. Its first command is the one the flying design
    had computed for that tick (the step is rounding), and it hovers on; a plain swap (the new
    law's states from zero) jumps."""
    from flightnode.harness import aiding_of
    from sitl.world import World, WorldOptions
    stack = quad.load_stack()
    other = obtain_design(quad, stack, PROFILE.design_options(design.options, {**_values(), "ATT_RP_WN": 14.0}),
                          compute_here=True)
    assert PROFILE.check_design(other, "aided") is None
    ref = QuadReference("position", PositionReference(0.3, -0.2, -1.0))

    def fly(switch: str) -> tuple[np.ndarray, float]:
        world = World(WorldOptions(airframe="quad", seed=3), quad)
        ctl = stack.controller(design, "aided", "cascade")
        ctl.set_reference(ref)
        fixes, step = None, None
        for k in range(250 * 7):
            if k == 250 * 5:
                before = np.array(ctl.command_ahead.actuators)
                new = stack.controller(other, "aided", "cascade")
                if switch == "bumpless":
                    PROFILE.transfer(ctl, new)
                else:   # the estimator carried on, the law from zero
                    new.observer.carry_on_from(ctl.observer)
                    new.carry_on_from(ctl, new.law.command(ctl.estimate, ctl.reference))
                step = np.array(new.command_ahead.actuators) - before
                ctl = new
            accel, gyro = world.imu_sample()
            sample = world.slow_sensors()
            cmd = ctl.step(accel, gyro, None, aiding_of(world.time_usec, sample, fixes))
            fixes = sample
            world.apply(cmd.actuators)
            world.advance()
        t = world.plant.truth()
        return step, math.hypot(t.north_m - 0.3, t.east_m + 0.2)

    step, error_m = fly("bumpless")
    naive, _ = fly("naive")
    assert np.all(np.abs(step) < 1e-9), step          # duties
    assert np.abs(naive).max() > 1e-3, naive
    assert error_m < 0.05                              # 2 s after the switch it holds the point


# --------------------------------------------------------------------- a quad SITL session

def _position(gcs: Gcs, timeout_s: float = 5.0):
    return gcs.wait("LOCAL_POSITION_NED", timeout_s)


def _wait_position(gcs: Gcs, target: tuple[float, float, float], tolerance_m: float,
                   timeout_s: float, stream=None):
    """The first LOCAL_POSITION_NED within ``tolerance_m`` of ``target`` (``stream()`` called
    between reads: a setpoint stream)."""
    import time
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if stream is not None:
            stream()
        m = _position(gcs)
        if math.dist((m.x, m.y, m.z), target) < tolerance_m:
            return m
    raise AssertionError(f"no LOCAL_POSITION_NED within {tolerance_m} m of {target} in {timeout_s:g} s")


def _streaming_until(gcs: Gcs, kind: str, where, timeout_s: float, stream):
    """The first message of type ``kind`` for which ``where(m)``, ``stream()`` called every
    50 ms meanwhile."""
    import time
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        stream()
        for m in gcs.collect(0.05):
            if m.get_type() == kind and where(m):
                return m
    raise AssertionError(f"no {kind} (as asked) within {timeout_s:g} s")


def _wait_mode(gcs: Gcs, main: int, timeout_s: float, stream) -> None:
    """The vehicle's HEARTBEAT in PX4 main mode ``main`` (``stream()`` called meanwhile)."""
    _streaming_until(gcs, "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.custom_mode == px4.custom_mode(main),
                     timeout_s, stream)


def _wait_attitude(gcs: Gcs, done, timeout_s: float, stream=None):
    """The first ATTITUDE for which ``done(m)`` (``stream()`` called between reads)."""
    import time
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if stream is not None:
            stream()
        m = gcs.wait("ATTITUDE", 5.0)
        if done(m):
            return m
    raise AssertionError(f"no ATTITUDE as asked in {timeout_s:g} s")


def test_a_ground_station_tunes_flies_offboard_and_lands_the_quad(tmp_path, design):
    session = Session("--airframe", "quad", "--lockstep", "--duration", "100000", state=tmp_path / "state")
    gcs = Gcs(session.port)
    try:
        hb = gcs.wait("HEARTBEAT", 60.0, lambda m: m.get_srcComponent() == 1)
        assert (hb.type, hb.autopilot) == (mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4)
        assert hb.custom_mode == px4.custom_mode(px4.MAIN_POSCTL) and hb.base_mode & px4.MAV_MODE_FLAG_SAFETY_ARMED
        assert gcs.command(px4.CMD_REQUEST_MESSAGE, px4.MSG_AUTOPILOT_VERSION).result == px4.RESULT_ACCEPTED
        caps = next(m for m in gcs.seen if m.get_type() == "AUTOPILOT_VERSION").capabilities
        assert caps & px4.CAP_SET_POSITION_TARGET_LOCAL_NED and caps & px4.CAP_SET_ATTITUDE_TARGET
        params = gcs.params()
        assert {"ATT_RP_WN", "ALT_KP", "POS_KP", "EST_MAH_KP", "COM_OF_LOSS_T", "STAB_TILT_MAX"} <= set(params)
        assert params["MAV_TYPE"].param_value != 0
        # the take-off on its own: calibrated on the floor, then 1 m above the home point
        _wait_position(gcs, (0.0, 0.0, -1.0), 0.1, 60.0)
        sys_status = gcs.wait("SYS_STATUS", 5.0)
        assert sys_status.onboard_control_sensors_present & px4.SENSOR_VISION_POSITION
        battery = gcs.wait("BATTERY_STATUS", 5.0)
        assert 3.0 < battery.voltages[0] * 1e-3 < 4.3 and battery.current_battery > 0   # measured
        assert gcs.wait("EXTENDED_SYS_STATE", 5.0).landed_state == px4.LANDED_STATE_IN_AIR
        assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_ACRO, 0).result == px4.RESULT_DENIED
        # an unstable altitude loop: designed, checked, refused, the old value echoed
        _set(gcs, "ALT_KD", 0.0)
        gcs.wait_text(r"design refused, the flying one kept: the altitude loop is not stable", 120.0)
        echoes = [m.param_value for m in gcs.seen if m.get_type() == "PARAM_VALUE" and m.param_id == "ALT_KD"]
        assert echoes[-2:] == [0.0, pytest.approx(0.49)]   # the value set, then the old one back
        # slower roll and pitch loops, switched in flight without a jump in the motors
        _set(gcs, "ATT_RP_WN", 15.0)
        switched = gcs.wait_text(r"design switched at t=", 120.0)
        step = [float(v) for v in re.search(r"actuator step (.*)$", switched).group(1).split(",")]
        assert all(abs(v) < 1e-6 for v in step), switched
        _wait_position(gcs, (0.0, 0.0, -1.0), 0.1, 10.0)
        # OFFBOARD: a position setpoint stream first (as PX4 wants), then the mode
        target = (0.5, -0.3, -1.5)

        def stream() -> None:
            gcs.send(gcs.mav.set_position_target_local_ned_encode(0, 1, 1, 1, 3576 | 1024, *target,
                                                                  0, 0, 0, 0, 0, 0, 0, 0))
        for _ in range(5):
            stream()
            gcs.collect(0.05)
        assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_OFFBOARD, 0).result == px4.RESULT_ACCEPTED
        start_s = _position(gcs).time_boot_ms * 1e-3
        there = _wait_position(gcs, target, 0.1, 60.0, stream)
        assert there.time_boot_ms * 1e-3 - start_s < 8.0      # simulated seconds
        _wait_mode(gcs, px4.MAIN_OFFBOARD, 3.0, stream)
        # STABILIZED by SET_MODE: half stick forward and right tilts it nose down, right wing
        # down (the tilt STAB_TILT_MAX of full stick), and it speeds up north and east
        tilt = params["STAB_TILT_MAX"].param_value

        def sticks() -> None:
            gcs.send(gcs.mav.manual_control_encode(1, 500, 500, 500, 0, 0))
        sticks()
        gcs.send(gcs.mav.set_mode_encode(1, px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                         px4.custom_mode(px4.MAIN_STABILIZED)))
        start_ms = gcs.wait("ATTITUDE", 3.0).time_boot_ms
        gcs.wait_text(r"^mode STABILIZED$", 5.0)
        tilted = _wait_attitude(gcs, lambda m: m.time_boot_ms - start_ms >= 500, 30.0, sticks)
        assert (tilted.roll, tilted.pitch) == pytest.approx((0.5 * tilt, -0.5 * tilt), abs=0.03)
        moving = _position(gcs)
        assert moving.vx > 0.2 and moving.vy > 0.2, (moving.vx, moving.vy)
        # OFFBOARD by SET_ATTITUDE_TARGET (rates ignored): nose up and left wing down (braking),
        # the thrust that holds the weight; it tilts there
        roll, pitch = -0.15, 0.15
        full_n = design.params.weight_n + design.altitude.u_max_n
        thrust = design.params.weight_n / (full_n * math.cos(roll) * math.cos(pitch))

        def attitude() -> None:
            sticks()
            gcs.send(gcs.mav.set_attitude_target_encode(0, 1, 1, 7, list(attitude_quaternion(roll, pitch, 0.0)),
                                                        0, 0, 0, thrust))
        attitude()
        assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_OFFBOARD, 0).result == px4.RESULT_ACCEPTED
        start_ms = gcs.wait("ATTITUDE", 3.0).time_boot_ms
        there = _wait_attitude(gcs, lambda m: m.time_boot_ms - start_ms >= 500, 30.0, attitude)
        assert (there.roll, there.pitch) == pytest.approx((roll, pitch), abs=0.03)
        # body rates alone are refused, said
        gcs.seen = [m for m in gcs.seen if m.get_type() != "STATUSTEXT"]   # the texts from here on
        gcs.send(gcs.mav.set_attitude_target_encode(0, 1, 1, 128, [1, 0, 0, 0], 0.5, 0, 0, thrust))
        gcs.wait_text(r"SET_ATTITUDE_TARGET ignored: no attitude .*ACRO", 5.0)
        # Hold (AUTO.LOITER) until it is still: the failsafe's point below is taken at rest, not
        # at a speed that would depend on the lockstep's pace against the wall-clock timers
        def centred() -> None:
            gcs.send(gcs.mav.manual_control_encode(1, 0, 0, 500, 0, 0))
        assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_AUTO, px4.SUB_AUTO_LOITER).result == px4.RESULT_ACCEPTED
        _streaming_until(gcs, "LOCAL_POSITION_NED", lambda m: math.hypot(m.vx, m.vy) < 0.05, 60.0, centred)
        # level at the hover thrust, a short setpoint timeout (the failsafe timers run on the
        # wall clock, the lockstep flight faster), then the setpoints stop: it holds where it
        # is and descends to the floor, motors cut
        roll, pitch, thrust = 0.0, 0.0, design.params.weight_n / full_n
        for _ in range(5):
            attitude()
            gcs.collect(0.05)
        assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_OFFBOARD, 0).result == px4.RESULT_ACCEPTED
        _set(gcs, "COM_OF_LOSS_T", 0.2)
        _streaming_until(gcs, "PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T" and m.param_value < 0.3,
                         5.0, attitude)
        said = gcs.wait_text(r"Failsafe: offboard setpoints lost: holding north [-+]\d+\.\d+ m, east "
                             r"[-+]\d+\.\d+ m and descending to land", 10.0)
        held = [float(v) for v in re.findall(r"[-+]\d+\.\d+", said)]
        gcs.wait("EXTENDED_SYS_STATE", 60.0, lambda m: m.landed_state == px4.LANDED_STATE_ON_GROUND)
        floor = _position(gcs)
        assert floor.z > -0.1 and math.hypot(floor.x - held[0], floor.y - held[1]) < 0.15
        assert gcs.wait("VFR_HUD", 3.0).throttle == 0
        # on the floor it disarms without the force code; armed in Position it takes off again
        assert gcs.command(px4.CMD_COMPONENT_ARM_DISARM, 0).result == px4.RESULT_ACCEPTED
        assert not gcs.wait("HEARTBEAT", 3.0).base_mode & px4.MAV_MODE_FLAG_SAFETY_ARMED
        assert gcs.command(px4.CMD_DO_SET_MODE, 1, px4.MAIN_POSCTL, 0).result == px4.RESULT_ACCEPTED
        assert gcs.command(px4.CMD_COMPONENT_ARM_DISARM, 1).result == px4.RESULT_ACCEPTED
        _wait_position(gcs, (0.0, 0.0, -1.0), 0.15, 60.0)
    finally:
        gcs.close()
        out = session.close()
    assert "POSCTL armed" in out and " N " in out, out[-2000:]


def _set(gcs: Gcs, name: str, value: float) -> None:
    gcs.send(gcs.mav.param_set_encode(1, 1, name.encode(), value, px4.PARAM_TYPE_REAL32))
