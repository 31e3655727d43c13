"""Design of the u/phi/gamma law and the observer on the linear model (paper 000 §3-4)."""

from __future__ import annotations

import numpy as np
import pytest

from controller.design import (
    DesignError, DesignOptions, build_design, paper_pole_rule, steady_state_gain,
)
from observer.model import dc_sensitivity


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


@pytest.mark.parametrize("kind", ["baseline", "improved"])
def test_acquisition_error_decays_at_the_rate_of_the_paper_poles(design, kind):
    p = design.nominal.observer
    dt = 1.0 / design.options.imu_rate_hz
    closed = p.error_dynamics(kind, cruise=False)
    rates = np.sort(np.log(np.abs(np.linalg.eigvals(closed))) / dt)
    assert np.allclose(rates, np.sort(np.array(design.options.observer_poles)), atol=1e-6)
    e = np.ones(closed.shape[0])
    for _ in range(int(3.0 / dt)):   # 3 s: slowest pole -2 1/s leaves e^-6 of the start
        e = closed @ e
    assert np.linalg.norm(e) < 50 * np.exp(-6.0) * np.sqrt(len(e))


@pytest.mark.parametrize("kind", ["baseline", "improved"])
def test_cruise_gain_follows_the_gyros_and_corrects_attitude_slowly(design, kind):
    """The Kalman gain: stable at every schedule point; the rate estimates take the gyros
    (gain near 1 per sample); attitude is corrected over tens of seconds, not within one."""
    for point in (p.observer for p in design.points):
        closed = point.error_dynamics(kind, cruise=True)
        assert np.max(np.abs(np.linalg.eigvals(closed))) < 1.0
        L = point.gain(kind, cruise=True)
        assert np.all(np.diag(L[3:6, 3:6]) > 0.95)
        values, vectors = np.linalg.eig(closed)
        rates = -np.log(np.abs(values)) / point.dt_s
        # The slowest modes are the attitude's (phi, theta) and the biases': none within a second.
        slow = np.argsort(rates)[:5]
        assert np.all(rates[slow] < 0.2)
        weight = np.abs(vectors[:, slow])
        assert np.all(weight[[6, 7, 8, 9, 10]].sum(axis=0) > weight[:6].sum(axis=0))


def test_dc_sensitivity_of_the_airspeed_probe(design):
    """A constant accelerometer-x error moves u^ by about b_x / X_u (issue), X_u = d f_x / d u
    of the improved observer's own linearisation (thrust falls with airspeed as drag rises);
    less than that, as the attitude and w estimates take a share of the error."""
    p = design.nominal.observer
    s = dc_sensitivity(p)[0, 0]
    single_state = 1.0 / p.C_prop[0, 0]
    assert -8.0 < s < -2.0
    assert 0.4 * single_state > s > single_state


def test_run_time_rotation_is_the_model_rotation():
    """The observer's update rotates the force in floats; the design, with numpy: the same."""
    from observer.luenberger import rotation_rows
    from observer.model import to_body
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = np.r_[rng.uniform(8, 25), rng.uniform(-4, 4), rng.uniform(-3, 5), np.zeros(5)]
        r0, r1, r2, r3, r4, r5, r6, r7 = rotation_rows(x[0], x[1], x[2], 15.0)
        floats = np.array([[r0, r1, r2], [r3, r4, 0.0], [r5, r6, r7]])
        assert np.allclose(floats, to_body(x, 15.0), rtol=1e-12, atol=1e-12)


def test_dryden_gust_intensities_of_mil_f_8785c():
    from controller.design import dryden_gust_intensities
    # Moderate (30 kt at 20 ft) at 100 m and 15 m/s: sigma_w = 1.543 m/s, h = 328.1 ft,
    # sigma_u = 1.543 / 0.4470^0.4 = 2.126 m/s, L_u = 328.1 / 0.4470^1.2 ft = 262.1 m.
    q_u, q_v, q_w = dryden_gust_intensities(30 * 0.514444, 100.0, 15.0)
    assert q_u == pytest.approx(2 * 2.126**2 * 15 / 262.1, rel=2e-3)
    assert q_v == pytest.approx(1.5 * q_u)
    assert q_w == pytest.approx(3 * 1.543**2 * 15 / 100.0, rel=2e-3)


def test_extended_force_model_against_jsbsim_off_trim(wing, design):
    """Alpha 5 deg below trim, and a 14 deg sideslip: the rotated, dynamic-pressure-scaled
    wind-axis model follows JSBSim where the body-axis linearisation misses the lift's tilt
    (f_x) and the sideslip's dynamic pressure (f_z)."""
    import math
    from dataclasses import replace
    from aircraft.plant import WingPlant
    point = design.nominal
    t, obs = point.model.trim, point.observer
    plant = WingPlant(wing)
    speed = t.airspeed_mps
    for alpha, beta in ((t.alpha_rad - math.radians(5.0), 0.0), (t.alpha_rad, math.radians(14.0))):
        u = speed * math.cos(alpha) * math.cos(beta)
        v, w = speed * math.sin(beta), speed * math.sin(alpha) * math.cos(beta)
        c = replace(t.condition(), u_mps=u, v_mps=v, w_mps=w)
        f_true = plant.evaluate(c).specific_force_mps2
        x = np.array([u, v, w, 0.0, 0.0, 0.0, t.phi_rad, t.theta_rad])
        thrust = point.model.D_prop @ np.array([t.thrust_n, t.torque_nm])
        f_ext = obs.aero_specific_force(x, obs.u_trim[:2]) + thrust
        f_lin = obs.f_trim + point.model.C_f @ (x - obs.x_trim)
        err_ext, err_lin = np.abs(f_ext - f_true), np.abs(f_lin - f_true)
        worst = int(np.argmax(err_lin))
        assert err_lin[worst] > 0.4                   # m/s^2: what the linear model misses
        assert err_ext[worst] < 0.25 * err_lin[worst]


@pytest.mark.parametrize("options, cause", [
    (dict(min_real_part=0.0), "unstable"),
    (dict(observer_poles=(1.0, -3, -4, -5, -6, -7, -8, -9)), "must be a negative"),
    (dict(observer_poles=(-2.0,) * 7), "8 needed"),
    (dict(observer_poles=(-2, -3, -4, -5, -6, -7, -8, -900.0)), "too fast"),
    (dict(method="pid"), "poles or lqr"),
    (dict(observer_gain="fast"), "kalman or poles"),
    (dict(design_turbulence="hurricane"), "design turbulence"),
    (dict(acquisition_s=-1.0), "acquisition time"),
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
