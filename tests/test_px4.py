"""The PX4-style baseline (controller/wing/px4_*): its parameters, its pieces against the
equations of PX4's documentation, and its flights on the wing, with what they show."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aircraft.wing.scenarios import SCENARIOS
from common.errors import InputError
from controller.wing.claims import evaluate
from controller.wing.law import Reference
from controller.wing.px4_analysis import roll_analysis
from controller.wing.px4_law import Px4Law, airspeed_filter_gain, pitot_tas_mps
from controller.wing.px4_params import Px4Params, airframe_setup, field_of, law_params, px4_name
from controller.wing.stack import STACK
from controller.wing.synthesis import build_design
from flightnode.harness import RunOptions, fly_inprocess
from observer.luenberger import StateEstimate


@pytest.fixture(scope="module")
def design(wing):
    return build_design(wing)


def _failed(report: dict) -> list[str]:
    return [c["name"] for c in report["claims"] if not c["ok"]]


def test_the_defaults_are_pxfours_and_the_names_its_parameters():
    """A few of PX4's defaults (parameter reference, v1.15-v1.18) and the name mapping."""
    p = Px4Params().as_px4()
    assert (p["FW_R_TC"], p["FW_P_TC"], p["FW_RR_P"], p["FW_RR_I"], p["FW_RR_FF"]) == (0.4, 0.4, 0.05, 0.1, 0.5)
    assert (p["FW_PR_P"], p["FW_PR_FF"], p["FW_PR_IMAX"], p["FW_R_RMAX"], p["FW_R_LIM"]) == (0.08, 0.5, 0.4, 70.0, 50.0)
    assert (p["FW_T_TAS_TC"], p["FW_T_THR_DAMPING"], p["FW_T_I_GAIN_PIT"], p["FW_T_SPDWEIGHT"]) == (5.0, 0.05, 0.1, 1.0)
    assert px4_name("fw_t_vert_acc_mps2") == "FW_T_VERT_ACC" and field_of("FW_PN_R_SLEW_MAX") == "fw_pn_r_slew_max_degps"
    assert all(field_of(name) for name in p)


def test_the_set_up_is_the_trimmed_flight(design):
    """FW_THR_TRIM is the trim voltage's duty, FW_PSP_OFF the trim pitch, the trim torques give
    back the trim elevons through the allocation: what the warm-up holds is the trim."""
    t = design.nominal.model.trim
    p = airframe_setup(design)
    assert p.fw_thr_trim * design.params.battery_voltage_v == pytest.approx(t.voltage_v, rel=1e-12)
    assert math.radians(p.fw_psp_off_deg) == pytest.approx(t.theta_rad, rel=1e-12)
    assert p.fw_airspd_trim_mps == t.airspeed_mps
    assert 0.5 < p.trim_pitch < 0.6            # 16 deg of reflex: past TRIM_PITCH's +-0.5
    assert 4.0 < p.fw_t_clmb_max_mps < 5.0 and 1.5 < p.fw_t_sink_min_mps < 2.0
    hold = Px4Law(design, p).hold_command()
    assert hold.delta_left_rad == pytest.approx(t.elevator_rad - t.aileron_rad, abs=1e-12)
    assert hold.delta_right_rad == pytest.approx(t.elevator_rad + t.aileron_rad, abs=1e-12)
    assert hold.voltage_v == pytest.approx(t.voltage_v, abs=1e-12)


def test_the_allocation_follows_pxfours_flying_wing_convention(design):
    """Generic flying wing (CA_SV_CS0 left: roll -0.5, pitch 0.5; CS1 right: 0.5, 0.5), surfaces
    trailing edge up positive: nose-up torque raises both elevons (ours: negative), right-roll
    torque raises the right one and lowers the left; a torque past the travel saturates."""
    law = Px4Law(design, Px4Params())
    travel = design.params.elevon_max_rad
    assert law._allocate(0.0, 0.5)[:2] == (-0.5 * travel, -0.5 * travel)
    left, right, roll_sat, pitch_sat = law._allocate(0.4, 0.0)
    assert (left, right, roll_sat, pitch_sat) == (0.4 * travel, -0.4 * travel, 0, 0)
    assert law._allocate(0.0, 1.5)[3] == 1 and law._allocate(-0.8, 0.6)[2] == -1


def test_the_airspeed_filter_and_the_pitot_conversion():
    """TECS's steady-state Kalman gain (a = 1/s_V, b = q/s_a^2, D = a + b, c = sqrt(q(2a + b)))
    and IAS = sqrt(2 dp / rho_0) made true with rho = p / (R T)."""
    p = Px4Params(fw_t_spd_std_mps=0.2, fw_t_spd_dev_std_mps2=0.2, fw_t_spd_prc_std_mps2=0.2)
    a, b, q = 5.0, 5.0, 0.2
    c = math.sqrt(q * (2 * a + b))
    assert airspeed_filter_gain(p) == pytest.approx((a * c / 10, b / 10, a * a * q / 10, b * c / 10))
    assert pitot_tas_mps(0.5 * 1.225 * 15.0**2, 101325.0, 288.15) == pytest.approx(15.0, rel=2e-4)
    assert pitot_tas_mps(0.5 * 1.0 * 15.0**2, 1.0 * 287.05 * 280.0, 280.0) == pytest.approx(15.0, rel=1e-12)


def test_law_names_take_pxfour_parameters_and_refuse_others(design):
    p = law_params(design, "px4-default:FW_R_TC=0.7,FW_RR_P=0.02")
    assert (p.fw_r_tc_s, p.fw_rr_p) == (0.7, 0.02)
    for bad in ("px5", "px4-default:FW_NOPE=1", "px4-default:FW_R_TC", "px4-default:FW_R_TC=-1", "ours:x=1"):
        with pytest.raises(InputError):
            STACK.controller(design, None, bad)


def test_in_trim_the_law_commands_the_trim(design):
    """At the trim state with its references, every error is zero: the command is the
    trims (FW_THR_TRIM, the trim torques), the integrators stay empty."""
    p = airframe_setup(design)
    law = Px4Law(design, p)
    t = design.nominal.model.trim
    est = StateEstimate(t.u_mps, t.v_mps, t.w_mps, 0.0, 0.0, 0.0, t.phi_rad, t.theta_rad,
                        (0.0, 0.0, 0.0), t.omega_radps, t.thrust_n)
    hold = law.hold_command()
    for _ in range(250):
        cmd = law.advance_and_command(est, Reference(t.u_mps, t.phi_rad, 0.0))
    assert cmd.voltage_v == pytest.approx(hold.voltage_v, abs=5e-4)
    assert cmd.delta_left_rad == pytest.approx(hold.delta_left_rad, abs=5e-4)
    assert cmd.delta_right_rad == pytest.approx(hold.delta_right_rad, abs=5e-4)


def test_the_roll_channel_has_a_right_half_plane_zero_that_defeats_a_roll_cascade(design):
    """Why the baseline cannot bank this wing (controller/wing/px4_analysis.py): phi/dA has a
    real zero at +0.37 to +0.72 1/s over the schedule; PX4's cascade with its default gains
    puts a closed-loop pole close to it (the yaw divergence flown below), and the tuned one,
    stable, banks the wrong way in steady state."""
    for a in roll_analysis(design, law_params(design, "px4-default")):
        zero = max(re for re, im in a["roll_zeros"] if im == 0.0)
        assert 0.3 < zero < 0.8
        assert not a["px4_stable"]
        assert max(re for re, _ in a["px4_closed_loop"]) > 0.7 * zero


def test_pxfours_defaults_diverge_in_yaw_on_this_wing(wing_airframe, design):
    """PX4's default roll gains, flown: while TECS takes the first speed step the held wings
    level let the sideslip and yaw rate grow at the zero's rate, until the estimate leaves any
    aircraft's state (about 15 s in): the flight ends, logged."""
    report = evaluate(fly_inprocess(wing_airframe, design, SCENARIOS["steps"],
                                    RunOptions(seed=1, law="px4-default")), design)
    assert not report["safety"]["completed"]
    assert report["sim_time_s"] < 25.0
