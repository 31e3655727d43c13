"""Print the quadrotor model's figures (docs/quad-model.md): python -m aircraft.quad.figures

The steady states from the closed-form equilibrium (``aircraft.quad.params``), then the same
quantities measured in JSBSim: hover duty found by bisection on the climb rate, full-duty speed,
thrust/weight, f1 from the accelerometer, spin-up time, and the time of one ``run()``.
JSBSim flights are at sea level, 10 K above ISA (density 1.184 kg/m3, the MathWorks model's).
"""

from __future__ import annotations

import math
import time

from aircraft.quad.model import (
    BATTERY_CURRENT, BATTERY_SOC, BATTERY_VOLTAGE, CURRENT, OMEGA, THRUST, new_quad_fdm,
    set_duties, set_propulsion_state,
)
from aircraft.quad.params import full_duty, hover, load_quad_params
from aircraft.quad.propulsion import AirInput, rest_state, steady_state_of, step_propulsion

FT = 0.3048


def _flight(params, soc, duty=None, u_mps=0.0, altitude_m=2.0):
    fdm = new_quad_fdm(0.001)
    fdm["atmosphere/delta-T"] = 18.0
    fdm["ic/lat-geod-deg"], fdm["ic/long-gc-deg"] = 43.4453, 1.2671
    fdm["ic/terrain-elevation-ft"] = 0.0
    fdm["ic/h-agl-ft"] = altitude_m / FT
    fdm["ic/u-fps"] = u_mps / FT
    fdm[BATTERY_SOC] = soc
    fdm.run_ic()
    rho = fdm["atmosphere/rho-slugs_ft3"] * 515.378818
    d = hover(params, rho, soc).duty if duty is None else duty
    set_propulsion_state(fdm, steady_state_of(params, d, rho, soc))
    set_duties(fdm, [d] * 4)
    fdm.run_ic()  # again, so that the first step's forces are the rotors' (see the tests)
    return fdm, rho, d


def _run(fdm, steps):
    for _ in range(steps):
        fdm.run()


def _climb_rate(params, duty):
    fdm, _, _ = _flight(params, 0.5, duty)
    _run(fdm, 300)
    return -fdm["velocities/v-down-fps"] * FT


def _step_time_us(fdm, steps=20000, repeats=5):
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        _run(fdm, steps)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best * 1e6


def main() -> None:
    p = load_quad_params()
    rho_ref = p.reference_rho_kgpm3
    print(f"b = {p.thrust_factor(rho_ref):.4e} N/(rad/s)^2, k = {p.torque_factor(rho_ref):.4e} N.m/(rad/s)^2 "
          f"at {rho_ref} kg/m3; Kv {p.kv_radps_per_v:.1f} rad/s/V, J_rotor {p.rotor_inertia_kgm2:.4e} kg.m2")
    print("\nsteady states (closed form, rho 1.184):")
    print("  charge  V_oc   hover duty  omega   I/motor  V_batt  I_batt | full omega  T/W   I/motor  V_batt  I_batt")
    for soc in (1.0, 0.5, 0.2):
        h, f = hover(p, rho_ref, soc), full_duty(p, rho_ref, soc)
        print(f"  {soc:4.2f}   {p.open_circuit_voltage_v(soc):.3f}  {h.duty:.4f}   {h.omega_radps:7.1f}  "
              f"{h.motor_current_a:.3f}   {h.terminal_voltage_v:.3f}   {h.battery_current_a:.2f}  | "
              f"{f.omega_radps:7.1f}   {f.thrust_to_weight(p):.3f}  {f.motor_current_a:.3f}   "
              f"{f.terminal_voltage_v:.3f}   {f.battery_current_a:.2f}")
    f1 = 4 * p.rotor_drag_coeff * hover(p, rho_ref, 0.5).omega_radps / p.mass_kg
    print(f"  f1 = 4 lambda1 omega_bar / m = {f1:.4f} 1/s")

    print("\nJSBSim, charge 0.5:")
    guess = hover(p, rho_ref, 0.5).duty
    low, high = 0.97 * guess, 1.03 * guess
    for _ in range(30):
        mid = 0.5 * (low + high)
        low, high = (low, mid) if _climb_rate(p, mid) > 0.0 else (mid, high)
    found = 0.5 * (low + high)
    fdm, rho, _ = _flight(p, 0.5, found)
    _run(fdm, 1000)
    print(f"  hover: duty found {found:.4f} (model {hover(p, rho, 0.5).duty:.4f}), omega {fdm[OMEGA[0]]:.1f} rad/s, "
          f"{fdm[CURRENT[0]]:.3f} A per motor, battery {fdm[BATTERY_VOLTAGE]:.3f} V / {fdm[BATTERY_CURRENT]:.2f} A, "
          f"g {-fdm['accelerations/a-pilot-z-ft_sec2'] * FT:.4f} m/s2")
    set_duties(fdm, [1.0] * 4)
    _run(fdm, 1500)
    tw = sum(fdm[x] for x in THRUST) / (p.mass_kg * 9.80665)
    print(f"  full duty (after 1.5 s, charge {fdm[BATTERY_SOC]:.3f}): omega {fdm[OMEGA[0]]:.1f} rad/s, T/W {tw:.3f}, "
          f"battery {fdm[BATTERY_VOLTAGE]:.3f} V / {fdm[BATTERY_CURRENT]:.2f} A")
    fdm, rho, _ = _flight(p, 0.5, u_mps=1.0)
    _run(fdm, 20)
    ax = fdm["accelerations/a-pilot-x-ft_sec2"] * FT
    print(f"  rotor drag: u_air {fdm['velocities/u-aero-fps'] * FT:.4f} m/s, a_x {ax:.4f} m/s2, "
          f"f1 = -a_x/u = {-ax / (fdm['velocities/u-aero-fps'] * FT):.4f} 1/s")

    state, target = rest_state(p, 1.0), full_duty(p, rho_ref, 1.0).omega_radps
    for n in range(1, 1000):
        state, _ = step_propulsion(state, [1.0] * 4, AirInput(rho_kgpm3=rho_ref), 1e-3, p)
        if state.omega_radps[0] > 0.632 * target:
            break
    print(f"  spin-up at full duty from rest (charge 1.0): 63 % of {target:.0f} rad/s after {n} ms")

    fdm, _, _ = _flight(p, 0.5, altitude_m=50.0)
    quad_us = _step_time_us(fdm)
    fdm, _, _ = _flight(p, 0.5, duty=0.0, altitude_m=0.024)
    ground_us = _step_time_us(fdm)
    from aircraft.registry import find_airframe
    from aircraft.wing.mixer import elevons
    from aircraft.wing.plant import WingPlant
    from aircraft.wing.trim import trim_level

    wing = find_airframe("wing").params
    t = trim_level(wing, 15.0)
    plant = WingPlant(wing)
    plant.start(t.condition())
    plant.apply((*elevons(t.elevator_rad, t.aileron_rad), t.voltage_v))
    wing_us = _step_time_us(plant.fdm)
    print(f"\nrun(), best of 5 x 20000 steps: quad {quad_us:.1f} us in the air, {ground_us:.1f} us on the ground; "
          f"wing {wing_us:.1f} us")


if __name__ == "__main__":
    main()
