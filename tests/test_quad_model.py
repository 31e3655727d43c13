"""The quadrotor's physical model: JSBSim (aircraft/quad/quad.xml + propulsion.xml) against its
Python reference and against the figures it must reproduce, in simulated time only.

Most flights run at sea level in air 10 K warmer than ISA (JSBSim atmosphere/delta-T = 18 R),
where the density is 1.1839 kg/m3, the 1.184 of the MathWorks model whose figures (hover
1809 rad/s, full speed 2630 rad/s) are compared with.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time

import pytest

from aircraft.registry import AirframeError
from common.units import G_MPS2
from aircraft.quad import propulsion_xml
from aircraft.quad.model import (
    BATTERY_CURRENT, BATTERY_OPEN_CIRCUIT_VOLTAGE, BATTERY_SOC, BATTERY_VOLTAGE, CURRENT, DRAG_X,
    DRAG_Y, DUTY, OMEGA, REACTION, THRUST, TORQUE, VOLTAGE, new_quad_fdm, propulsion_state,
    set_duties, set_propulsion_state,
)
from aircraft.quad.params import (
    CHANNEL_NAMES, CHANNEL_SPIN, QUAD_XML, BatteryCannotLiftError, MotorCannotHoverError,
    QuadModelError, QuadParameterError, full_duty, hover, load_quad_params, steady_omega,
)
from aircraft.quad.propulsion import (
    AirInput, PropulsionState, rest_state, steady_state_of, step_propulsion,
)

FT = 0.3048
LBF = 4.4482216152605
DELTA_T_R = 18.0           # +10 K: sea-level density 1.1839 kg/m3
REST_HEIGHT_M = 0.024      # CG above the floor at rest: feet 25 mm below it, 1 mm compression
REL = 1e-12                # JSBSim against the Python reference: rounding only (measured: 0)


@pytest.fixture(scope="module")
def quad():
    return load_quad_params()


def rho_of(fdm) -> float:
    return fdm["atmosphere/rho-slugs_ft3"] * 515.378818


def flight(altitude_m: float, soc: float = 0.5, start=None, duties=(0.0, 0.0, 0.0, 0.0),
           u_mps: float = 0.0, v_mps: float = 0.0, wind_ned_mps=(0.0, 0.0, 0.0)):
    """A JSBSim flight: CG ``altitude_m`` above a sea-level floor, level, heading north.

    ``start(rho)`` gives the propulsion state and duties to begin with. They are put in before a
    second ``run_ic``, so that the first step's forces are theirs: JSBSim integrates the forces
    evaluated by ``run_ic`` in its first step (and keeps them in its multistep history), and a
    rotor state set after it would start the flight with a step of free fall.
    """
    fdm = new_quad_fdm(0.001)
    fdm["atmosphere/delta-T"] = DELTA_T_R
    fdm["ic/lat-geod-deg"] = 43.4453
    fdm["ic/long-gc-deg"] = 1.2671
    fdm["ic/terrain-elevation-ft"] = 0.0
    fdm["ic/h-agl-ft"] = altitude_m / FT
    fdm["ic/u-fps"] = u_mps / FT
    fdm["ic/v-fps"] = v_mps / FT
    fdm["ic/psi-true-rad"] = 0.0
    fdm[BATTERY_SOC] = soc
    assert fdm.run_ic()
    if start is not None:
        state, duties = start(rho_of(fdm))
        set_propulsion_state(fdm, state)
        set_duties(fdm, duties)
        assert fdm.run_ic()
    set_duties(fdm, duties)
    fdm["atmosphere/wind-north-fps"] = wind_ned_mps[0] / FT
    fdm["atmosphere/wind-east-fps"] = wind_ned_mps[1] / FT
    fdm["atmosphere/wind-down-fps"] = wind_ned_mps[2] / FT
    return fdm


def hover_start(quad, soc: float, duty: float | None = None):
    """``start`` for :func:`flight`: the rotors at their equilibrium at the hover duty (or
    ``duty``)."""
    def start(rho):
        d = hover(quad, rho, soc).duty if duty is None else duty
        return steady_state_of(quad, d, rho, soc), [d] * 4
    return start


def at_hover(quad, altitude_m: float = 2.0, soc: float = 0.5, **kw):
    """A flight in the air at the hover duty, rotors at their hover equilibrium."""
    fdm = flight(altitude_m, soc, start=hover_start(quad, soc), **kw)
    return fdm, hover(quad, rho_of(fdm), soc)


def run(fdm, steps: int):
    for _ in range(steps):
        assert fdm.run()


def height(fdm) -> float:
    return fdm["position/h-agl-ft"] * FT


# --------------------------------------------------------------------------------------------
# Parameters and the generated system
# --------------------------------------------------------------------------------------------


def test_propulsion_xml_is_generated_from_quad_xml(quad):
    assert (quad.folder / propulsion_xml.PROPULSION_FILE).read_text() == propulsion_xml.render(quad), (
        "propulsion.xml is out of date: python -m aircraft.quad.propulsion_xml")
    assert propulsion_xml.main(["--check"]) == 0


def test_parameters_are_the_mambo_s(quad):
    assert quad.mass_kg == 0.063
    assert (quad.ixx_kgm2, quad.iyy_kgm2, quad.izz_kgm2) == (5.82857e-5, 7.16914e-5, 1.0e-4)
    a = 0.0624 * math.sqrt(2.0) / 2.0
    signs = {"front-right": (1, 1), "rear-left": (-1, -1), "front-left": (1, -1), "rear-right": (-1, 1)}
    for (x, y, z), name in zip(quad.rotor_positions_m, CHANNEL_NAMES):
        assert (x, y) == pytest.approx((signs[name][0] * a, signs[name][1] * a), abs=1e-7)
        assert z == -0.015876  # above the CG
    assert quad.spin_signs == tuple(-1.0 if s == "CCW" else 1.0 for s in CHANNEL_SPIN) == (-1, -1, 1, 1)
    rho = quad.reference_rho_kgpm3
    assert quad.thrust_factor(rho) == pytest.approx(4.72e-8, rel=1e-3)
    assert quad.torque_factor(rho) == pytest.approx(1.14e-10, rel=1e-3)
    assert quad.torque_coeff == pytest.approx(0.0107 * math.sqrt(0.0107 / 2), rel=1e-15)
    omega_bar = math.sqrt(quad.weight_n / (4 * quad.thrust_factor(rho)))
    assert omega_bar == pytest.approx(1810, rel=1e-3)
    f1 = 4 * quad.rotor_drag_coeff * omega_bar / quad.mass_kg
    assert f1 == pytest.approx(0.25, rel=3e-3)  # [MS09] section IV
    # ground contacts: four feet, vertical mode critically damped, 1 mm static compression
    feet = [c for c in quad.contacts if c.name.startswith("foot-")]
    assert len(feet) == 4 and len(quad.contacts) == 8
    k_total = sum(c.spring_npm for c in feet)
    c_total = sum(c.damping_nspm for c in feet)
    assert c_total / (2 * math.sqrt(k_total * quad.mass_kg)) == pytest.approx(1.0, rel=1e-3)
    c_rebound = sum(c.damping_rebound_nspm for c in feet)
    assert c_rebound / (2 * math.sqrt(k_total * quad.mass_kg)) == pytest.approx(2.0, rel=1e-3)
    assert quad.weight_n / k_total == pytest.approx(0.001, rel=1e-3)
    assert all(c.position_m[2] == 0.025 for c in feet)
    assert all(c.position_m[2] == -0.026 for c in quad.contacts if c not in feet)


def test_steady_state_formulas_are_the_steps_fixed_point(quad):
    """hover() and full_duty() are the equilibrium the time step converges to."""
    for duty in (hover(quad, 1.184, 0.5).duty, 1.0, 0.3):
        target = steady_omega(quad, duty, 1.184, 0.5)
        state = rest_state(quad, 0.5)
        for _ in range(3000):
            state, out = step_propulsion(state, [duty] * 4, AirInput(rho_kgpm3=1.184), 1e-3, quad)
            state = state._replace(soc=0.5)  # hold the charge: the equilibrium at one charge
        assert state.omega_radps == pytest.approx((target.omega_radps,) * 4, rel=1e-9)
        assert state.current_a == pytest.approx((target.motor_current_a,) * 4, rel=1e-9)
        assert out.terminal_voltage_v == pytest.approx(target.terminal_voltage_v, rel=1e-9)
    h = hover(quad, 1.184, 0.5)
    assert h.thrust_total_n == pytest.approx(quad.weight_n, rel=1e-12)
    assert steady_omega(quad, h.duty, 1.184, 0.5).omega_radps == pytest.approx(h.omega_radps, rel=1e-12)


# --------------------------------------------------------------------------------------------
# JSBSim's propulsion is the Python reference, step by step
# --------------------------------------------------------------------------------------------


AERO_RATES = ("velocities/p-aero-rad_sec", "velocities/q-aero-rad_sec", "velocities/r-aero-rad_sec")


def _reference_step(fdm, quad, before: PropulsionState, rates_before):
    """The Python step on the inputs the JSBSim system saw: JSBSim runs its systems after
    integrating the rigid body (new inertial rates, new density) and before updating the
    air-relative quantities (velocities/*-aero, from the previous frame)."""
    air = AirInput(fdm["propulsion/air/u-mps"], fdm["propulsion/air/v-mps"], *rates_before,
                   fdm["velocities/pi-rad_sec"], fdm["velocities/qi-rad_sec"], fdm["propulsion/air/rho-kgpm3"])
    duties = [fdm[f"propulsion/motor{n}/duty-cmd-norm"] for n in range(1, 5)]
    return air, step_propulsion(before, duties, air, fdm["simulation/dt"], quad)


def _flat(state: PropulsionState) -> list[float]:
    return [*state.omega_radps, *state.current_a, state.soc]


def _jsbsim_outputs(fdm):
    per_motor = {name: tuple(fdm[p] for p in props) for name, props in (
        ("duty", DUTY), ("voltage_v", VOLTAGE), ("current_a", CURRENT), ("omega_radps", OMEGA),
        ("torque_nm", TORQUE), ("reaction_torque_nm", REACTION), ("thrust_n", THRUST),
        ("drag_x_n", DRAG_X), ("drag_y_n", DRAG_Y))}
    return per_motor | {
        "open_circuit_voltage_v": fdm[BATTERY_OPEN_CIRCUIT_VOLTAGE],
        "terminal_voltage_v": fdm[BATTERY_VOLTAGE],
        "step_terminal_voltage_v": fdm["propulsion/battery/terminal-voltage-step-v"],
        "battery_current_a": fdm[BATTERY_CURRENT], "soc": fdm[BATTERY_SOC],
        "yaw_moment_nm": fdm["propulsion/yaw-moment-nm"],
        "gyroscopic_roll_moment_nm": fdm["propulsion/gyroscopic-roll-moment-nm"],
        "gyroscopic_pitch_moment_nm": fdm["propulsion/gyroscopic-pitch-moment-nm"],
    }


SWEEPS = {
    # from rest on a full battery: tiny duties (rotors held by friction), spin-up, cuts
    "full-battery-from-rest": dict(soc=1.0, wind=(0.0, 0.0, 0.0), turbulence=0.0, rb=None, start=None,
                                   segments=[((0.004, 0.01, 0.02, 0.05), 150), ((0.3, 0.6, 0.9, 1.0), 300),
                                             ((0.0, 0.0, 0.2, 0.5), 200), ((0.55, 0.55, 0.55, 0.55), 200)]),
    # half charge, hover, in wind and moderate turbulence: full power, yaw and roll commands
    "half-charge-gusts": dict(soc=0.5, wind=(3.0, -2.0, 0.5), turbulence=30.0, rb=None, start="hover",
                              segments=[((1.0, 1.0, 1.0, 1.0), 200), ((0.3, 0.8, 0.3, 0.8), 200),
                                        ((0.8, 0.3, 0.3, 0.8), 200), ((-0.5, float("nan"), 1.7, 0.5), 100)]),
    # nearly flat battery with a high resistance: strong sag, a motor cut by another's draw
    "flat-weak-battery": dict(soc=0.03, wind=(0.0, 1.0, 0.0), turbulence=0.0, rb=0.6, start="hover",
                              segments=[((1.0, 1.0, 1.0, 1.0), 200), ((1.0, 0.05, 1.0, 0.1), 200),
                                        ((0.0, 1.0, 0.02, 1.0), 200)]),
}


@pytest.mark.parametrize("sweep", sorted(SWEEPS))
def test_jsbsim_propulsion_is_step_propulsion(quad, sweep):
    cfg = SWEEPS[sweep]
    params = quad if cfg["rb"] is None else dataclasses.replace(quad, battery_resistance_ohm=cfg["rb"])
    start = hover_start(params, cfg["soc"], 0.55) if cfg["start"] == "hover" else None
    fdm = flight(120.0, cfg["soc"], start=start, wind_ned_mps=cfg["wind"])
    if cfg["rb"] is not None:
        fdm["propulsion/battery-resistance-ohm"] = cfg["rb"]
    if cfg["turbulence"]:
        fdm["atmosphere/turb-type"] = 3
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = cfg["turbulence"] * 0.514444 / FT
        fdm["atmosphere/turbulence/milspec/severity"] = 4
    seen = {"held": 0, "coasting": 0, "cut-in-pass1": 0, "u": [], "p": []}
    for duties, steps in cfg["segments"]:
        set_duties(fdm, duties)
        for _ in range(steps):
            before = propulsion_state(fdm)
            rates_before = [fdm[x] for x in AERO_RATES]
            u_before = fdm["velocities/u-aero-fps"] * FT
            assert fdm.run()
            air, (state, out) = _reference_step(fdm, params, before, rates_before)
            got = _jsbsim_outputs(fdm)
            assert _flat(propulsion_state(fdm)) == pytest.approx(_flat(state), rel=REL, abs=1e-15)
            for name, value in got.items():
                assert value == pytest.approx(getattr(out, name), rel=REL, abs=1e-15), name
            # the air-relative velocity the system saw is JSBSim's before the step
            assert air.u_mps == u_before
            assert air.rho_kgpm3 == rho_of(fdm)
            for n in range(4):
                d = out.duty[n]
                seen["held"] += before.omega_radps[n] == 0.0 and d > 0.0 and state.omega_radps[n] == 0.0
                seen["coasting"] += d > 0.0 and state.current_a[n] == 0.0 and state.omega_radps[n] > 0.0
                seen["cut-in-pass1"] += d > 0.0 and fdm[f"propulsion/motor{n + 1}/in-pass2"] == 0.0
            seen["u"].append(air.u_mps)
            seen["p"].append(air.p_radps)
    # the sweep visits the regions it is meant to
    assert seen["coasting"] > 0 and seen["cut-in-pass1"] > 0
    if sweep == "full-battery-from-rest":
        assert seen["held"] > 0
    if cfg["turbulence"]:
        assert max(seen["u"]) - min(seen["u"]) > 0.3 and max(map(abs, seen["p"])) > 0.0


def test_duty_commands_are_clipped(quad):
    fdm = flight(50.0)
    set_duties(fdm, [-1.0, float("nan"), 2.0, 0.25])
    run(fdm, 1)
    assert [fdm[p] for p in DUTY] == [0.0, 0.0, 1.0, 0.25]


# --------------------------------------------------------------------------------------------
# The figures: hover, full duty, thrust/weight, step time
# --------------------------------------------------------------------------------------------


def _vertical_speed_after(quad, duty: float, steps: int = 300) -> tuple[float, object]:
    fdm = flight(2.0, 0.5, start=hover_start(quad, 0.5, duty))
    run(fdm, steps)
    return -fdm["velocities/v-down-fps"] * FT, fdm


def test_hover(quad):
    """Find the duty that holds altitude in JSBSim (bisection on the climb rate); it is the
    model's hover duty, and the rotors turn at the [MW] hover speed."""
    guess = hover(quad, 1.184, 0.5)
    low, high = 0.97 * guess.duty, 1.03 * guess.duty
    assert _vertical_speed_after(quad, low)[0] < 0 < _vertical_speed_after(quad, high)[0]
    for _ in range(30):
        mid = 0.5 * (low + high)
        if _vertical_speed_after(quad, mid)[0] > 0.0:
            high = mid
        else:
            low = mid
    found = 0.5 * (low + high)
    # JSBSim's gravity in free flight here (WGS84 at 43.4 deg N) is 9.821 m/s2, 0.15 % above the
    # standard 9.80665 of the Python weight: the accelerometer at hover reads it
    _, fdm = _vertical_speed_after(quad, found)
    g_local = -fdm["accelerations/a-pilot-z-ft_sec2"] * FT
    rho = rho_of(fdm)
    assert rho == pytest.approx(1.184, abs=1e-3)
    assert g_local == pytest.approx(G_MPS2, rel=3e-3)
    assert found == pytest.approx(hover(quad, rho, 0.5).duty, rel=2e-3)
    h0 = height(fdm)
    run(fdm, 2000)
    assert abs(height(fdm) - h0) < 0.002  # what is left: the battery's discharge over 2 s
    assert abs(fdm["velocities/v-down-fps"] * FT) < 0.004  # 2.8 mm/s: the charge drops 0.27 %
    omegas = [fdm[p] for p in OMEGA]
    assert omegas == pytest.approx([guess.omega_radps] * 4, rel=1e-3)
    assert omegas[0] == pytest.approx(1810, rel=0.003)
    assert sum(fdm[p] for p in THRUST) == pytest.approx(quad.mass_kg * g_local, rel=1e-3)
    h = hover(quad, rho, 0.5)
    print(f"\nhover found in JSBSim at charge 0.5, rho {rho:.4f}, g {g_local:.4f}: duty {found:.4f} (model "
          f"{h.duty:.4f}), omega {omegas[0]:.1f} rad/s, {fdm[CURRENT[0]]:.3f} A per motor, "
          f"{fdm[VOLTAGE[0]]:.3f} V, battery {fdm[BATTERY_VOLTAGE]:.3f} V / {fdm[BATTERY_CURRENT]:.2f} A")
    # it is the duty that holds: 1 % more climbs, 1 % less sinks
    for factor, sign in ((1.01, 1.0), (0.99, -1.0)):
        fdm, h = at_hover(quad, 2.0, soc=0.5)
        set_duties(fdm, [factor * found] * 4)
        run(fdm, 1000)
        assert sign * (height(fdm) - 2.0) > 0.05


def test_full_duty_speed_and_thrust_to_weight(quad):
    fdm, _ = at_hover(quad, 2.0, soc=0.5)
    set_duties(fdm, [1.0] * 4)
    run(fdm, 1500)
    rho, soc = rho_of(fdm), fdm[BATTERY_SOC]
    expected = full_duty(quad, rho, soc)
    omegas = [fdm[p] for p in OMEGA]
    assert omegas == pytest.approx([expected.omega_radps] * 4, rel=2e-3)
    assert expected.omega_radps == pytest.approx(2630, rel=0.01)
    tw = sum(fdm[p] for p in THRUST) / quad.weight_n
    assert tw == pytest.approx(2.1, abs=0.05)
    assert -fdm["forces/fbz-total-lbs"] * LBF / quad.weight_n == pytest.approx(tw, rel=1e-3)
    print(f"\nfull duty at charge {soc:.3f}: omega {omegas[0]:.1f} rad/s (steady {expected.omega_radps:.1f}), "
          f"thrust/weight {tw:.3f}, {expected.motor_current_a:.2f} A per motor, battery "
          f"{fdm[BATTERY_VOLTAGE]:.3f} V / {fdm[BATTERY_CURRENT]:.2f} A")


def test_run_is_fast(quad):
    fdm, _ = at_hover(quad, 50.0)
    run(fdm, 100)
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        run(fdm, 5000)
        best = min(best, (time.perf_counter() - t0) / 5000)
    print(f"\nquad run(): {best * 1e6:.1f} us per 1 ms step (in the air)")
    assert best < 50e-6


# --------------------------------------------------------------------------------------------
# Rotor drag: the accelerometer measures a_x = -f1 u (paper 002 eq. 16-17)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("axis, how", [("x", "wind"), ("x", "body"), ("y", "wind"), ("y", "body")])
def test_accelerometer_measures_rotor_drag(quad, axis, how):
    fdm = flight(2.0, 0.5, start=hover_start(quad, 0.5),
                 u_mps=1.0 if (how, axis) == ("body", "x") else 0.0,
                 v_mps=1.0 if (how, axis) == ("body", "y") else 0.0,
                 wind_ned_mps=(-1.0 if (how, axis) == ("wind", "x") else 0.0,
                               -1.0 if (how, axis) == ("wind", "y") else 0.0, 0.0))
    run(fdm, 20)
    airspeed = fdm[f"velocities/{'u' if axis == 'x' else 'v'}-aero-fps"] * FT
    accel = fdm[f"accelerations/a-pilot-{axis}-ft_sec2"] * FT
    assert airspeed == pytest.approx(1.0, abs=0.01)
    f1_model = quad.rotor_drag_coeff * sum(fdm[p] for p in OMEGA) / quad.mass_kg
    assert -accel / airspeed == pytest.approx(f1_model, rel=5e-3)
    assert -accel / airspeed == pytest.approx(0.25, rel=0.01)
    other = fdm[f"accelerations/a-pilot-{'y' if axis == 'x' else 'x'}-ft_sec2"] * FT
    assert abs(other) < 1e-3 * abs(accel)


# --------------------------------------------------------------------------------------------
# Signs of the channels: yaw from the reaction torque, roll and pitch from differential thrust
# --------------------------------------------------------------------------------------------


def _differential(quad, up_channels, steps=150, eps=0.05):
    fdm, h = at_hover(quad, 20.0)
    set_duties(fdm, [h.duty * (1 + eps if n in up_channels else 1 - eps) for n in range(4)])
    run(fdm, 2)
    rates0 = [fdm[f"velocities/{a}i-rad_sec"] for a in "pqr"]
    run(fdm, steps)
    return fdm, [fdm[f"velocities/{a}i-rad_sec"] - r0 for a, r0 in zip("pqr", rates0)]


def r_abs(fdm) -> float:
    return fdm["velocities/r-aero-rad_sec"]


def test_yaw_follows_the_reaction_torque(quad):
    """Speeding up the CCW pair (channels 0, 1) turns the airframe CW seen from above: r > 0."""
    fdm, (p, q, r) = _differential(quad, (0, 1))
    yaw = fdm["propulsion/yaw-moment-nm"]
    assert yaw > 0 and r > 0.2 and abs(p) < 0.01 * r and abs(q) < 0.01 * r
    # with the yaw damping of the rotor drag at the hubs ([MS09] eq. 7: -r lambda1 l^2 sum(w))
    drag_yaw = sum(x * fdm[DRAG_Y[n]] - y * fdm[DRAG_X[n]] for n, (x, y, _) in enumerate(quad.rotor_positions_m))
    assert drag_yaw < 0
    assert drag_yaw == pytest.approx(-r_abs(fdm) * quad.rotor_drag_coeff * 0.0624**2 * sum(fdm[o] for o in OMEGA),
                                     rel=0.02)
    assert fdm["accelerations/rdot-rad_sec2"] == pytest.approx((yaw + drag_yaw) / quad.izz_kgm2, rel=0.01)
    # each motor's reaction: minus its spin sign times its drive torque
    for n in range(4):
        assert fdm[REACTION[n]] == pytest.approx(-quad.spin_signs[n] * fdm[TORQUE[n]], rel=1e-15)
    _, (p, q, r) = _differential(quad, (2, 3))
    assert r < -0.2


def test_roll_and_pitch_follow_differential_thrust(quad):
    """Left pair (rear-left 1, front-left 2) up rolls right (p > 0); front pair (0, 2) up pitches
    the nose up (q > 0); the moments are thrust differences times the arm."""
    a = 0.0624 * math.sqrt(2.0) / 2.0
    fdm, (p, q, r) = _differential(quad, (1, 2), steps=60)
    assert p > 0.3 and abs(q) < 0.01 * p and abs(r) < 0.01 * p
    t = [fdm[x] for x in THRUST]
    roll_moment = a * ((t[1] + t[2]) - (t[0] + t[3]))
    assert fdm["accelerations/pdot-rad_sec2"] == pytest.approx(roll_moment / quad.ixx_kgm2, rel=0.02)
    fdm, (p, q, r) = _differential(quad, (0, 2), steps=60)
    assert q > 0.3 and abs(p) < 0.01 * q and abs(r) < 0.01 * q
    t = [fdm[x] for x in THRUST]
    pitch_moment = a * ((t[0] + t[2]) - (t[1] + t[3]))
    assert fdm["accelerations/qdot-rad_sec2"] == pytest.approx(pitch_moment / quad.iyy_kgm2, rel=0.02)


# --------------------------------------------------------------------------------------------
# Battery and motor dynamics
# --------------------------------------------------------------------------------------------


def test_battery_sags_under_load_and_discharges(quad):
    fdm, h = at_hover(quad, 2.0, soc=0.5)
    run(fdm, 10)
    hover_v = fdm[BATTERY_VOLTAGE]
    set_duties(fdm, [1.0] * 4)
    charge_ah, soc0 = 0.0, fdm[BATTERY_SOC]
    for _ in range(1000):
        assert fdm.run()
        charge_ah += fdm[BATTERY_CURRENT] * 0.001 / 3600.0
    v_oc, v, i = fdm[BATTERY_OPEN_CIRCUIT_VOLTAGE], fdm[BATTERY_VOLTAGE], fdm[BATTERY_CURRENT]
    assert v == pytest.approx(v_oc - quad.battery_resistance_ohm * i, rel=1e-12)
    assert i == pytest.approx(sum(fdm[d] * fdm[c] for d, c in zip(DUTY, CURRENT)), rel=1e-12)
    assert v_oc - v > 0.8 and v < hover_v - 0.5
    assert soc0 - fdm[BATTERY_SOC] == pytest.approx(charge_ah / quad.battery_capacity_ah, rel=1e-9)
    for n in range(4):  # each motor driven with duty x terminal voltage
        assert fdm[VOLTAGE[n]] == pytest.approx(v, rel=1e-9)


def _fine_spin_up(quad, duty, horizon_s, h=1e-6):
    """The continuous ODEs (inductance, battery, friction) by explicit Euler at 1 us."""
    kv, j = quad.kv_radps_per_v, quad.rotor_inertia_kgm2
    ke, k, tau_f = 1 / kv, quad.torque_factor(1.184), quad.friction_torque_nm
    r, rb, inductance = quad.resistance_ohm, quad.battery_resistance_ohm, quad.inductance_h
    i = w = 0.0
    soc = 0.5
    samples = {}
    every = round(1e-3 / h)
    for n in range(1, round(horizon_s / h) + 1):
        v_oc = quad.open_circuit_voltage_v(soc)
        if inductance == 0.0:  # quasi-static current, V_t solved with it
            vt = (v_oc + rb * 4 * duty * ke * w / r) / (1 + rb * 4 * duty * duty / r)
            i = max(0.0, (duty * vt - ke * w) / r)
        else:
            vt = v_oc - rb * 4 * duty * i
            i = max(0.0, i + h * (duty * vt - r * i - ke * w) / inductance)
        torque = ke * i - tau_f - k * w * w
        w = max(0.0, w + h * torque / j) if (w > 0.0 or torque > 0.0) else 0.0
        soc -= h * 4 * duty * i / (3600 * quad.battery_capacity_ah)
        if n % every == 0:
            samples[n // every] = (w, i)
    return samples


@pytest.mark.parametrize("inductance_h", [0.0, 25e-6, 1e-3])
def test_stiff_motor_electrics_integrate_stably_and_accurately(quad, inductance_h):
    """L/R (33 us by default) is far below the 1 ms step: the implicit step is stable for any L,
    never rings, and follows the continuous spin-up (integrated at 1 us) within 1 %."""
    params = dataclasses.replace(quad, inductance_h=inductance_h)
    fine = _fine_spin_up(params, 0.6, 0.25)
    state = rest_state(params, 0.5)
    currents, worst = [], 0.0
    for n in range(1, 251):
        state, _ = step_propulsion(state, [0.6] * 4, AirInput(rho_kgpm3=1.184), 1e-3, params)
        currents.append(state.current_a[0])
        w_fine, i_fine = fine[n]
        if n >= 5:
            worst = max(worst, abs(state.omega_radps[0] - w_fine) / fine[250][0])
    assert worst < 0.01
    peak = currents.index(max(currents))
    assert all(b <= a + 1e-12 for a, b in zip(currents[peak:], currents[peak + 1:]))  # no ringing
    assert state.current_a[0] == pytest.approx(fine[250][1], rel=0.01)


def test_rotor_spin_up_time(quad):
    """Full duty from rest: the rotors reach 63 % of full speed in about 0.1 s (Bitcraze measured
    0 to full speed in about 180 ms on the Crazyflie's 7 mm motors)."""
    state = rest_state(quad, 1.0)
    target = full_duty(quad, 1.184, 1.0).omega_radps
    for n in range(1, 1000):
        state, _ = step_propulsion(state, [1.0] * 4, AirInput(rho_kgpm3=1.184), 1e-3, quad)
        if state.omega_radps[0] > 0.632 * target:
            break
    assert 0.04 < n * 1e-3 < 0.15


# --------------------------------------------------------------------------------------------
# Ground contact
# --------------------------------------------------------------------------------------------


def test_sits_at_rest_on_the_ground(quad):
    fdm = flight(REST_HEIGHT_M, 1.0)
    lat0, lon0 = fdm["position/lat-geod-deg"], fdm["position/long-gc-deg"]
    run(fdm, 10000)
    assert height(fdm) == pytest.approx(REST_HEIGHT_M, abs=2e-5)
    assert abs(fdm["velocities/v-down-fps"]) * FT < 1e-5
    moved = math.hypot((fdm["position/lat-geod-deg"] - lat0) * 111e3, (fdm["position/long-gc-deg"] - lon0) * 81e3)
    assert moved < 1e-4
    assert abs(fdm["attitude/phi-rad"]) < 1e-5 and abs(fdm["attitude/theta-rad"]) < 1e-5


@pytest.mark.parametrize("drop_m", [0.3, 0.5])
def test_dropped_it_lands_without_bouncing(quad, drop_m):
    fdm = flight(REST_HEIGHT_M + 0.001 + drop_m, 1.0)
    heights = []
    for _ in range(2000):
        assert fdm.run()
        heights.append(height(fdm))
    lowest = min(heights)
    touchdown = next(n for n, z in enumerate(heights) if z < REST_HEIGHT_M + 0.001)
    assert lowest > 0.010  # the feet sink at most 14 mm into the floor, the body never reaches it
    assert max(heights[touchdown:]) < REST_HEIGHT_M + 0.0005  # no bounce: the feet stay down
    assert heights[-1] == pytest.approx(REST_HEIGHT_M, abs=1e-4)
    assert abs(fdm["velocities/v-down-fps"]) * FT < 1e-3
    print(f"\ndrop from {drop_m} m: lowest CG {lowest * 1000:.1f} mm (rest {REST_HEIGHT_M * 1000:.0f} mm), "
          f"highest after touchdown {max(heights[touchdown:]) * 1000:.2f} mm")


def test_upside_down_it_rests_on_its_top_contacts(quad):
    fdm = new_quad_fdm(0.001)
    fdm["ic/terrain-elevation-ft"] = 0.0
    fdm["ic/h-agl-ft"] = 0.3 / FT
    fdm["ic/phi-rad"] = math.pi
    assert fdm.run_ic()
    run(fdm, 3000)
    assert height(fdm) == pytest.approx(0.025, abs=2e-4)  # top contacts 26 mm above the CG
    assert abs(fdm["velocities/v-down-fps"]) * FT < 1e-3


def test_takes_off_when_thrust_exceeds_weight_and_lands_back_to_rest(quad):
    fdm = flight(REST_HEIGHT_M, 0.5)
    rho = rho_of(fdm)
    d_hover = hover(quad, rho, 0.5).duty
    # below hover thrust it stays on the ground
    set_duties(fdm, [0.97 * d_hover] * 4)
    run(fdm, 1000)
    assert 0.8 * quad.weight_n < sum(fdm[p] for p in THRUST) < quad.weight_n
    assert height(fdm) < REST_HEIGHT_M + 0.001
    # above it, it lifts off once the rotors have spun up past the weight
    set_duties(fdm, [1.05 * d_hover] * 4)
    crossed = lifted = None
    for n in range(1500):
        assert fdm.run()
        if crossed is None and sum(fdm[p] for p in THRUST) > quad.weight_n:
            crossed = n
        if lifted is None and height(fdm) > REST_HEIGHT_M + 0.005:
            lifted = n
    assert crossed is not None and lifted is not None and crossed < lifted < crossed + 400
    assert height(fdm) > 0.2
    # below hover again it comes down, lands and rests (cut the motors once down)
    set_duties(fdm, [0.9 * d_hover] * 4)
    heights = []
    for _ in range(4000):
        assert fdm.run()
        heights.append(height(fdm))
    assert min(heights) > 0.010
    set_duties(fdm, [0.0] * 4)
    run(fdm, 2000)
    assert height(fdm) == pytest.approx(REST_HEIGHT_M, abs=1e-4)
    assert abs(fdm["velocities/v-down-fps"]) * FT < 1e-3
    assert all(fdm[p] == 0.0 for p in OMEGA)


# --------------------------------------------------------------------------------------------
# Bad parameters: typed errors, one line
# --------------------------------------------------------------------------------------------


def _edited(tmp_path, pattern: str, replacement: str):
    text = QUAD_XML.read_text()
    edited, count = re.subn(pattern, replacement, text)
    assert count == 1, pattern
    path = tmp_path / "quad.xml"
    path.write_text(edited)
    return path


@pytest.mark.parametrize("pattern, replacement, error, words", [
    (r'<property value="0.75"> propulsion/motor-resistance-ohm </property>', "",
     QuadParameterError, "missing property propulsion/motor-resistance-ohm"),
    (r'value="0.75"> propulsion/motor-resistance-ohm', 'value="-0.75"> propulsion/motor-resistance-ohm',
     QuadParameterError, "motor-resistance-ohm must be > 0"),
    (r'value="0.66"> propulsion/battery-capacity-ah', 'value="abc"> propulsion/battery-capacity-ah',
     QuadParameterError, "is not a number"),
    (r'<emptywt unit="KG"> 0.063 </emptywt>', '<emptywt unit="KG"> -0.063 </emptywt>',
     QuadParameterError, "mass_kg must be positive"),
    (r'value="13000.0"> propulsion/motor-kv-rpm_per_v', 'value="3000.0"> propulsion/motor-kv-rpm_per_v',
     MotorCannotHoverError, "the motors cannot hover"),
    (r'value="0.175"> propulsion/battery-resistance-ohm', 'value="1.5"> propulsion/battery-resistance-ohm',
     BatteryCannotLiftError, "the battery cannot lift"),
    (r'<property value="1.0"> propulsion/motor3/spin-sign </property>',
     '<property value="-1.0"> propulsion/motor3/spin-sign </property>', QuadParameterError, "spin signs"),
])
def test_bad_parameters_raise_a_typed_one_line_error(tmp_path, pattern, replacement, error, words):
    path = _edited(tmp_path, pattern, replacement)
    with pytest.raises(error) as info:
        load_quad_params(path)
    message = str(info.value)
    assert words in message and "\n" not in message
    assert isinstance(info.value, QuadModelError) and isinstance(info.value, AirframeError)


def test_a_battery_too_weak_for_hover_is_told_apart_from_a_weak_motor(quad):
    with pytest.raises(BatteryCannotLiftError):
        hover(dataclasses.replace(quad, battery_resistance_ohm=1.5), 1.184, 1.0)
    with pytest.raises(MotorCannotHoverError):
        hover(dataclasses.replace(quad, kv_rpm_per_v=3000.0, battery_resistance_ohm=0.0), 1.184, 1.0)
    # a flat battery can refuse what a full one lifts
    weak = dataclasses.replace(quad, battery_resistance_ohm=0.6)
    hover(weak, 1.184, 1.0)
    assert steady_omega(weak, 1.0, 1.184, 0.0).thrust_total_n < G_MPS2 * quad.mass_kg
