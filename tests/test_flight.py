"""Closed loop in one process against the non-linear JSBSim plant: the claims of each scenario,
asserted on the true outputs, on simulated time."""

from __future__ import annotations

import math

import pytest

from aircraft.wing.scenarios import SCENARIOS
from controller.wing.claims import evaluate
from controller.wing.stack import STACK
from controller.wing.synthesis import build_design
from flightnode.harness import RunOptions, fly_inprocess


@pytest.fixture(scope="module")
def design(wing):
    return build_design(wing)


@pytest.fixture(scope="module")
def steps_report(wing_airframe, design):
    return evaluate(fly_inprocess(wing_airframe, design, SCENARIOS["steps"], RunOptions(seed=1)), design)


@pytest.fixture(scope="module")
def paper_report(wing_airframe, design):
    return evaluate(fly_inprocess(wing_airframe, design, SCENARIOS["paper"], RunOptions(seed=2)), design)


@pytest.fixture(scope="module")
def gusts_report(wing_airframe, design):
    return evaluate(fly_inprocess(wing_airframe, design, SCENARIOS["gusts"], RunOptions(seed=3)), design)


def _failed(report):
    return [c for c in report["claims"] if not c["ok"]]


def test_steps_every_output_settles_with_small_steady_errors(steps_report):
    assert _failed(steps_report) == []
    assert steps_report["passed"]
    outputs = {s["output"] for s in steps_report["steps"]}
    assert outputs == {"u", "phi", "gamma"}


def test_paper_scenario_saturates_but_flies_and_holds_gamma_at_its_limit(paper_report):
    assert _failed(paper_report) == []
    safe = paper_report["safety"]
    assert safe["alpha_max_rad"] < safe["alpha_stall_rad"]
    assert safe["airspeed_min_mps"] > 1.1 * safe["stall_speed_mps"]


def test_improved_observer_beats_the_baseline(paper_report, steps_report):
    """Paper §5: the propeller as airspeed probe removes the baseline's u^ error."""
    for report in (paper_report, steps_report):
        est = report["estimation"]
        assert est["improved"]["u_rms_mps"] < est["baseline"]["u_rms_mps"]
    assert paper_report["estimation"]["improved"]["convergence_time_s"] < 2.0


def test_gusts_stays_stable_and_the_propeller_probe_holds_in_turbulence(gusts_report):
    """Moderate Dryden turbulence and a 5 m/s wind over the steps: no stall, no roll-over,
    bounded tracking errors; the improved observer's u^ stays within a few tenths of m/s of the
    true airspeed while the baseline's errs by more than 1 m/s RMS."""
    assert _failed(gusts_report) == []
    est = gusts_report["estimation"]
    assert est["improved"]["u_rms_mps"] < 0.25
    assert est["baseline"]["u_rms_mps"] > max(1.0, 3 * est["improved"]["u_rms_mps"])


def test_the_paper_gain_throughout_does_not_fly_in_turbulence(wing_airframe, wing):
    """Why the cruise gain exists: with the pole-placed gain kept after the acquisition, the
    same turbulence rolls the wing over and the estimate diverges (measured: within 24-38 s);
    the flight ends there, logged, without an exception."""
    from controller.wing.design import DesignOptions
    paper_gain = build_design(wing, DesignOptions(observer_gain="poles"))
    report = evaluate(fly_inprocess(wing_airframe, paper_gain, SCENARIOS["gusts"], RunOptions(seed=3)),
                      paper_gain)
    safe = report["safety"]
    assert not report["passed"]
    assert not safe["completed"] or safe["bank_max_rad"] > 1.0


def test_cli_fly_json_csv_and_plot(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path
    csv, png = tmp_path / "run.csv", tmp_path / "run.png"
    out = subprocess.run([sys.executable, "-m", "flightnode.cli", "fly", "--airframe", "wing",
                          "--scenario", "paper", "--in-process", "--json", "--seed", "4",
                          "--csv", str(csv), "--plot", str(png)],
                         cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["passed"] is True
    assert all({"name", "value", "limit", "ok"} <= set(c) for c in report["claims"])
    header = csv.read_text().splitlines()[0].split(",")
    for column in ("t_s", "u_ref", "phi_ref", "gamma_ref", "u", "v", "w", "p", "q", "r", "phi",
                   "theta", "gamma", "u_est", "v_est", "w_est", "p_est", "q_est", "r_est",
                   "phi_est", "theta_est", "airspeed_mps", "alpha_rad", "altitude_m",
                   "delta_left_rad", "delta_right_rad", "voltage_v", "omega_radps"):
        assert column in header
    rows = csv.read_text().splitlines()[1:]
    assert len(rows) == 40 * 250
    u = float(rows[-1].split(",")[header.index("u")])
    assert 18.0 < u < 22.0   # absolute, not a deviation from trim
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_imu_sample_holds_the_last_command_and_leaves_the_estimate(design, bad):
    ctl = STACK.controller(design)
    with pytest.raises(ValueError, match="first IMU sample is not finite"):
        ctl.command((bad, 0.0, -9.8), (0.0, 0.0, 0.0))   # nothing to hold yet
    good_accel, good_gyro = (0.1, 0.0, -9.7), (0.0, 0.001, 0.0)
    while not ctl.engaged:   # past the warm-up, where every command is the same trim object
        ctl.step(good_accel, good_gyro)
    ctl.step(good_accel, good_gyro)
    held = ctl.step(good_accel, good_gyro)   # the law's own, a new object each period
    before = ctl.observer.estimate()
    for axis in range(6):
        sample = [*good_accel, *good_gyro]
        sample[axis] = bad
        assert ctl.step(tuple(sample[:3]), tuple(sample[3:])) is held
        assert ctl.observer.estimate() == before
    assert ctl.rejected_samples == 7
    assert ctl.step(good_accel, good_gyro) is not held and ctl.observer.estimate() != before


def test_the_controller_keeps_the_values_it_checked_not_the_callers_objects(design):
    """A caller that reuses its buffers between ``command`` and ``update`` cannot slip
    unchecked values into the observer."""
    import numpy as np

    ctl, twin = STACK.controller(design), STACK.controller(design)
    accel, gyro = np.array([0.1, 0.0, -9.7]), np.array([0.0, 0.001, 0.0])
    ctl.command(accel, gyro)
    twin.command(tuple(accel), tuple(gyro))
    accel[:] = math.nan
    ctl.update()
    twin.update()
    assert ctl.observer.estimate() == twin.observer.estimate()


def test_air_data_reach_a_law_that_takes_them_and_no_other(design):
    """A pitot's samples go to the law's ``air_data`` when it has one (the baseline's), and are
    ignored by a law without (ours)."""
    from controller.flight_controller import AirData, FlightController

    class Recording:
        def __init__(self):
            self.samples = []

        def hold_reference(self):
            return None

        def hold_command(self):
            return None

        def air_data(self, sample):
            self.samples.append(sample)

    law = Recording()
    ctl = FlightController(_Estimator(), law, 0, lambda e: None)
    ctl.air_data(AirData(1.3, 1000.0, 15.0))
    assert law.samples == [AirData(1.3, 1000.0, 15.0)]
    STACK.controller(design).air_data(AirData(1.3, 1000.0, 15.0))   # ours: nothing to take it


class _Estimator:
    def estimate(self):
        return None
