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


# --- the tuning procedure and its result ---------------------------------------------------------


def _fake_report(cost_u: float, completed: bool = True) -> dict:
    """A report whose cost is ``cost_u`` (the RMS e_u over 5 m/s), no claim failed."""
    return {"safety": {"completed": completed, "finite": True, "bank_max_rad": 0.1},
            "sim_time_s": 118.0 if completed else 59.0, "claims": [{"ok": True}],
            "tracking_rms": {"u": 5.0 * cost_u, "phi": 0.0, "gamma": 0.0},
            "effort": {"elevon_rate_rms_radps": 0.0}}


def test_the_procedure_keeps_the_cheapest_value_of_each_stage_in_order():
    """Stage after stage, each ladder flown with what the earlier stages chose (and the guide's
    minimum held meanwhile), the cheapest kept, a ladder whose last doubling is the cheapest
    doubled on while it gets cheaper; a flight that diverges costs more than any that
    completes; one flight for the set-up, then one per value: the budget, plus the doublings."""
    from controller.wing.px4_tuning import Stage, budget, flight_cost, law_name, tune
    stages = (Stage("a", "FW_RR_FF", (0.1, 0.2, 0.4), ("FW_RR_P",)),
              Stage("b", "FW_R_TC", (0.3, 0.6), doubling=False),
              Stage("c", "FW_PR_P", (0.5, 1.0), maximum=8.0))
    flown: list[list[str]] = []

    def fly_many(laws):
        flown.append(list(laws))
        out = []
        for law in laws:
            p = dict(item.split("=") for item in law.partition(":")[2].split(",") if item)
            ff, tc = float(p.get("FW_RR_FF", 0.5)), float(p.get("FW_R_TC", 0.4))
            pp = float(p.get("FW_PR_P", 4.0))   # cheapest at 16: the doubling stops at 8, its maximum
            out.append(_fake_report(abs(ff - 0.2) + abs(tc - 0.6) + abs(pp - 16.0), completed=ff < 0.4))
        return out

    record = tune(fly_many, 118.0, stages)
    assert flown[0] == ["px4-default"]
    assert flown[1] == [law_name({"FW_RR_P": 0.005, "FW_RR_FF": v}) for v in (0.1, 0.2, 0.4)]
    assert flown[2] == [law_name({"FW_RR_P": 0.005, "FW_RR_FF": 0.2, "FW_R_TC": v}) for v in (0.3, 0.6)]
    later = law_name({"FW_RR_P": 0.005, "FW_RR_FF": 0.2, "FW_R_TC": 0.6, "FW_PR_P": 2.0})
    assert flown[3:] == [[law_name({"FW_RR_P": 0.005, "FW_RR_FF": 0.2, "FW_R_TC": 0.6, "FW_PR_P": v})
                          for v in (0.5, 1.0)], [later], [later.replace("=2.0", "=4.0")],
                         [later.replace("=2.0", "=8.0")]]
    assert record["params"] == {"FW_RR_P": 0.005, "FW_RR_FF": 0.2, "FW_R_TC": 0.6, "FW_PR_P": 8.0}
    assert budget(stages) == 8 and record["extensions"] == 3 and record["flights"] == 11
    assert record["cost_tuned"] == pytest.approx(8.0, abs=1e-12)   # |8 - 16|
    assert flight_cost(_fake_report(0.0, completed=False), 118.0) == pytest.approx(150.0)


def test_the_tuned_gains_are_what_the_procedure_found(wing_airframe, design):
    """The tuned file holds the parameters the last stage left and how they were found (the
    whole search of ``flightnode tune --law px4 --write``); flown again, the set-up and the tuned
    set cost what the record says, to 1e-9: the record is reproducible flight by flight."""
    from controller.wing.px4_params import read_tuned, tuned_path
    from controller.wing.px4_tuning import STAGES, budget, flight_cost, law_name
    tuned = read_tuned(tuned_path(design))
    found = tuned["found_by"]
    assert tuned["command"] == "flightnode tune --airframe wing --law px4 --write"
    assert found["flights"] == found["budget_flights"] + found["extensions"]
    assert found["budget_flights"] == budget(STAGES)
    assert [s["parameter"] for s in found["stages"]] == [s.parameter for s in STAGES]
    assert {s["parameter"]: s["chosen"] for s in found["stages"]}.items() <= tuned["params"].items()
    for law, cost in ((law_name({}), found["cost_of_the_set_up"]), ("px4", found["cost_tuned"])):
        report = evaluate(fly_inprocess(wing_airframe, design, SCENARIOS["steps"],
                                        RunOptions(seed=found["seed"], law=law)), design)
        assert flight_cost(report, SCENARIOS["steps"].duration_s) == pytest.approx(cost, rel=1e-9)


def test_the_tuned_baseline_flies_steps_but_cannot_bank(wing_airframe, design):
    """What tuning can do on this wing: the roll loop nearly off (the procedure's cheapest),
    so that it holds the wings level and flies the steps of u and gamma to their steady
    claims, but every bank claim fails: the bank goes the wrong way (the steady bank of the
    linear analysis is negative) and stays off after the reference returns to level. The one
    other claim it fails is the airspeed's settling after the +5 m/s step (TECS's integrators
    bring it into the 2 % band in about 12.5 s, the claim allows 12)."""
    report = evaluate(fly_inprocess(wing_airframe, design, SCENARIOS["steps"],
                                    RunOptions(seed=1, law="px4")), design)
    failed = _failed(report)
    assert report["safety"]["completed"] and failed
    assert [name for name in failed if "phi" not in name] == ["segment 1 u settles in the 2 % band (1 = yes)"]
    assert any("segment 2 steady |e_phi|" == name for name in failed)
    assert report["steady_errors"][2]["phi"] - 0.5 > 0.0   # asked -0.5 rad, it banked to the right
    assert all(a["px4_steady_bank_per_asked"] < 0.0 and a["px4_stable"]
               for a in roll_analysis(design, law_params(design, "px4")))


def test_the_tuned_baseline_stays_stable_in_turbulence(wing_airframe, design):
    """In the gusts scenario it completes without stall or roll-over; its roll error is the
    claim that fails (it does not bank)."""
    report = evaluate(fly_inprocess(wing_airframe, design, SCENARIOS["gusts"],
                                    RunOptions(seed=3, law="px4")), design)
    assert report["safety"]["completed"]
    assert _failed(report) == ["RMS e_phi in turbulence (rad)"]


def test_the_baseline_over_mavlink_flies_on_the_pitot_as_in_process(tmp_path):
    """``flightnode fly --law px4 --pitot`` over MAVLink: the plant sends the differential
    pressure, the node's law flies on it; the figures are those of the same flight in process
    within the noise the link's float32 adds, and differ from a flight on the observer's
    airspeed (the pitot is used)."""
    import json
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]

    def fly(*args):
        out = subprocess.run([sys.executable, "-m", "flightnode.cli", "fly", "--scenario", "steps",
                              "--law", "px4", "--seed", "1", "--json", *args], cwd=root,
                             capture_output=True, text=True, timeout=600)
        assert out.stdout.strip(), out.stderr
        return json.loads(out.stdout)

    mav, inproc, observer = fly("--pitot"), fly("--pitot", "--in-process"), fly("--in-process")
    assert (mav["law"], mav["pitot"], mav["transport"]) == ("px4", True, "mavlink")
    assert [c["ok"] for c in mav["claims"]] == [c["ok"] for c in inproc["claims"]]
    for k in ("u", "phi", "gamma"):
        assert mav["tracking_rms"][k] == pytest.approx(inproc["tracking_rms"][k], rel=2e-3)
    assert observer["tracking_rms"]["u"] != pytest.approx(inproc["tracking_rms"]["u"], rel=1e-4)


def test_the_wing_variant_changes_cn_beta_alone_and_registers(tmp_path, monkeypatch):
    """``scripts/wing_variant.py`` (the what-if of docs/px4-baseline.md): the wing's model with
    one number changed, the yawing moment's Cn_beta, an airframe found on the search path."""
    import subprocess
    import sys
    from pathlib import Path

    from aircraft.registry import PATH_VARIABLE, find_airframe
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "scripts/wing_variant.py", "--cn-beta", "0.02", "--out",
                          str(tmp_path)], cwd=root, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    original = (root / "aircraft" / "wing" / "wing.xml").read_text().splitlines()
    variant = (tmp_path / "wing_cnb" / "wing_cnb.xml").read_text().splitlines()
    changed = [(a, b) for a, b in zip(original, variant) if a != b]
    assert len(original) == len(variant) and len(changed) == 1
    assert "-0.00040" in changed[0][0] and "0.02" in changed[0][1] and "aero/beta-rad" in changed[0][1]
    monkeypatch.setenv(PATH_VARIABLE, str(tmp_path))
    assert find_airframe("wing_cnb").name == "wing_cnb"
    bad = subprocess.run([sys.executable, "scripts/wing_variant.py", "--cn-beta", "nan", "--out",
                          str(tmp_path)], cwd=root, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--cn-beta must be a number" in bad.stderr
