"""Scenario sensitivity: the propeller as airspeed probe and what fools it."""

from __future__ import annotations

import numpy as np
import pytest

from controller.wing.sensitivity import ACCEL_BIASES_MPS2, run_sensitivity
from controller.wing.synthesis import build_design
from flightnode.harness import RunOptions, fly_inprocess


@pytest.fixture(scope="module")
def design(wing):
    return build_design(wing)


@pytest.fixture(scope="module", params=["ours", "px4"])
def report(request, wing_airframe, design):
    """The sweep flown by each law: the probe's errors are the observer's, whichever law flies
    on it (the PX4-style baseline flies TECS on the observer's airspeed, as ``fly --law px4
    --scenario sensitivity`` does)."""
    def fly(scenario, **run_options):
        return fly_inprocess(wing_airframe, design, scenario, RunOptions(law=request.param, **run_options))

    return run_sensitivity(design, fly, seed=5)


def test_accelerometer_bias_biases_airspeed_linearly(report):
    rows = [r for r in report["rows"] if r["what"].startswith("accel")]
    errors = np.array([r["u_error_mps"] for r in rows])
    assert [r["value"] for r in rows] == list(ACCEL_BIASES_MPS2)
    assert np.all(np.diff(errors) < 0.0)          # more x-bias, lower u^ (thrust-minus-drag)
    slope = report["measured_slope_u_per_fx_s"]
    assert -6.0 < slope < -1.5                    # of the order of 1 / X_u
    assert slope == pytest.approx(report["predicted_u_per_fx_s"], rel=0.15)   # the observer's DC gain
    fit = np.polyval(np.polyfit(ACCEL_BIASES_MPS2, errors, 1), ACCEL_BIASES_MPS2)
    assert np.max(np.abs(fit - errors)) < 0.03    # linear, as the steady-state argument says


def test_thrust_model_error_biases_airspeed_both_ways(report):
    weaker, stronger = [r for r in report["rows"] if r["what"].startswith("thrust")]
    assert weaker["value"] < 0 < stronger["value"]
    assert weaker["u_error_mps"] > 0.05 and stronger["u_error_mps"] < -0.05
