"""Design of the u/phi/gamma law and the observer on the linear model (paper 000 §3-4)."""

from __future__ import annotations

import numpy as np
import pytest

from controller.design import (
    DesignError, DesignOptions, build_design, paper_pole_rule, steady_state_gain,
)
from observer.luenberger import dc_sensitivity


@pytest.fixture(scope="module", params=["poles", "lqr"])
def design(request, wing):
    return build_design(wing, DesignOptions(method=request.param))


def test_pole_rule_of_the_paper():
    open_loop = np.array([0.3 + 2j, 0.3 - 2j, -0.05, -5.0, -0.2 + 1j, -0.2 - 1j])
    chosen = paper_pole_rule(open_loop, 1.0)
    assert np.allclose(chosen.imag, open_loop.imag)            # imaginary parts kept
    assert np.all(chosen.real <= -1.0)                         # not negative enough: moved
    assert chosen[3] == -5.0                                   # fast enough: unchanged


def test_closed_loop_poles_in_left_half_plane(design):
    for point in design.points:
        assert np.max(point.controller_poles.real) < 0.0
        A_cl = point.model.A - point.model.B @ point.K
        assert np.linalg.matrix_rank(A_cl) == 8


def test_steady_state_of_eq_19_on_the_linear_model(design):
    """K and G of eq. 20: X_ss = -(A - BK)^-1 B G R gives C_c X_ss = R exactly."""
    p = design.nominal
    A, B = p.model.A, p.model.B
    G = steady_state_gain(A, B, p.C_c, p.K)
    assert np.allclose(G, p.G)
    for r in (np.array([5.0, 0.0, 0.0]), np.array([0.0, -0.5, 0.0]), np.array([0.0, 0.0, 0.05])):
        x_ss = -np.linalg.solve(A - B @ p.K, B @ p.G @ r)
        assert np.allclose(p.C_c @ x_ss, r, atol=1e-9)
        # The integrator sees no error there, so it stays at zero (eq. 19 unchanged by it).
        z = np.zeros(3)
        assert np.allclose((A - B @ p.K) @ x_ss + B @ (p.G @ r - p.K_i @ z), 0.0, atol=1e-9)


def test_observer_error_decays_at_the_rate_of_its_poles(design):
    p = design.nominal.observer
    dt = 1.0 / design.options.imu_rate_hz
    closed = p.Ad - p.L @ p.C
    rates = np.sort(np.log(np.abs(np.linalg.eigvals(closed))) / dt)
    assert np.allclose(rates, np.sort(np.array(design.options.observer_poles)), atol=1e-6)
    e = np.ones(p.Ad.shape[0])
    for _ in range(int(3.0 / dt)):   # 3 s: slowest pole -2 1/s leaves e^-6 of the start
        e = closed @ e
    assert np.linalg.norm(e) < 50 * np.exp(-6.0) * np.sqrt(len(e))


def test_dc_sensitivity_of_the_airspeed_probe(design):
    """A constant accelerometer-x error moves u^ by about 1/|X_u| (issue: b_x / |X_u|)."""
    s = dc_sensitivity(design.nominal.observer)
    assert -8.0 < s[0, 0] < -2.0


@pytest.mark.parametrize("options, cause", [
    (dict(min_real_part=0.0), "unstable"),
    (dict(observer_poles=(1.0, -3, -4, -5, -6, -7, -8, -9)), "must be a negative"),
    (dict(observer_poles=(-2.0,) * 7), "8 needed"),
    (dict(observer_poles=(-2, -3, -4, -5, -6, -7, -8, -900.0)), "too fast"),
    (dict(method="pid"), "poles or lqr"),
])
def test_bad_design_options_are_refused(options, cause):
    with pytest.raises(DesignError, match=cause):
        DesignOptions(**options)


def test_stall_protection_of_eq_25(design):
    """Enough lift: no limit; too little (slow, banked): a descent of acos(L cos(phi) / W)."""
    from controller.design import lift_per_weight_per_v2, max_climb_slope_rad, stall_limit_rad
    import math
    normal = lift_per_weight_per_v2(design, approach=False)
    approach = lift_per_weight_per_v2(design, approach=True)
    assert approach > normal                      # Cl_max / 1.05 against Cl_max / 1.14
    assert stall_limit_rad(normal, 15.0, 0.0) == math.inf
    v_protected = 1.0 / math.sqrt(normal)         # airspeed where lift = weight, wings level
    assert v_protected == pytest.approx(math.sqrt(1.14) * design.nominal.model.trim.stall_speed_mps, rel=1e-6)
    limit = stall_limit_rad(normal, 0.95 * v_protected, 0.5)
    assert limit == pytest.approx(-math.acos(0.95**2 * math.cos(0.5)))
    # The thrust-limited climb: positive at cruise, and smaller when the margin is smaller.
    climb = max_climb_slope_rad(design, design.nominal, design.nominal.model.trim.u_mps)
    assert 0.02 < climb < 0.3
