"""Closed loop in one process against the non-linear JSBSim plant: the claims of each scenario,
asserted on the true outputs, on simulated time."""

from __future__ import annotations

import pytest

from controller.design import build_design
from controller.scenarios import SCENARIOS
from flightnode.harness import RunOptions, fly_inprocess
from flightnode.metrics import evaluate


@pytest.fixture(scope="module")
def design(wing):
    return build_design(wing)


@pytest.fixture(scope="module")
def steps_report(design):
    return evaluate(fly_inprocess(design, SCENARIOS["steps"], RunOptions(seed=1)), design)


@pytest.fixture(scope="module")
def paper_report(design):
    return evaluate(fly_inprocess(design, SCENARIOS["paper"], RunOptions(seed=2)), design)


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
