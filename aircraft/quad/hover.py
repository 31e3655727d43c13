"""The quadrotor's hover in JSBSim and its linear model there: what its design is made from.

Everything is measured on the JSBSim model itself (``aircraft.quad.plant``), at the home field:

* :func:`hover_trim`: the duty at which the four thrusts hold the airframe (the vertical
  acceleration JSBSim evaluates with the rotors at that duty's equilibrium is nil: a secant on
  ``run_ic`` evaluations, from the closed-form hover of ``aircraft.quad.params``), and what each
  motor and the battery carry there;
* :func:`motor_time_constant`: the rotor's lag, from a JSBSim flight: the time to 63 % of the
  speed change after a small step of all four duties at hover (electrical, battery and inertia
  effects together: no first-order lag is typed in anywhere);
* :func:`linearise_hover`: paper 002's four subsystems (section II-D, eq. 19-22: longitudinal,
  lateral, vertical, heading) by central finite differences of JSBSim's derivatives and
  specific force (``run_ic`` with the state perturbed), the rotor-speed inputs through the rotor
  lag measured above.

The rotor-speed combinations of the X layout are those of ``controller.quad.model``:
omega_q = (front sum - rear sum) / 2, omega_p = (left sum - right sum) / 2,
omega_r = (CCW sum - CW sum) / 2, omega_z = sum - 4 omega_bar. A perturbed rotor carries the
current that holds its speed (its motor torque balances its propeller's), so that its reaction
on the airframe is the steady one.
"""

from __future__ import annotations

import math

import numpy as np

from aircraft.quad.linear import HoverModel, HoverTrim, Subsystem
from aircraft.quad.params import N_MOTORS, QuadParams, hover, steady_omega
from aircraft.quad.plant import QuadPlant
from aircraft.quad.propulsion import PropulsionState, steady_state_of
from aircraft.scenario import WorldSpec
from common.units import M_PER_FT

TRIM_HEIGHT_M = 1.0
"""Height above the floor the hover is trimmed and linearised at (no ground effect is modelled:
any height in the air gives the same numbers but for the density)."""

_FRONT = tuple(1.0 if x > 0.0 else -1.0 for x in (1.0, -1.0, 1.0, -1.0))   # channel order: FR RL FL RR


def _vertical_accel(plant: QuadPlant) -> float:
    return plant.fdm["accelerations/wdot-ft_sec2"] * M_PER_FT


def hover_duty(plant: QuadPlant, soc: float) -> tuple[float, PropulsionState]:
    """(duty, propulsion state) that hold a plant put level and still at its initial condition
    (after its ``run_ic``): secant iterations on JSBSim's vertical acceleration with the rotors
    at each duty's equilibrium (``run_ic`` again each time), from the closed-form hover at
    JSBSim's density. The plant is left at the hover's initial condition."""
    p, rho = plant.params, plant.rho_kgpm3

    def accel(duty: float) -> float:
        plant.set_propulsion(steady_state_of(p, duty, rho, soc), (duty,) * N_MOTORS)
        plant._run_ic()
        return _vertical_accel(plant)

    d0 = hover(p, rho, soc).duty
    d1 = d0 * 1.001
    a0, a1 = accel(d0), accel(d1)
    for _ in range(20):
        if a1 == a0 or abs(a1) < 1e-12:
            break
        d0, d1, a0 = d1, d1 - a1 * (d1 - d0) / (a1 - a0), a1
        a1 = accel(d1)
    if not abs(a1) < 1e-9:
        raise RuntimeError(f"the hover duty did not converge (vertical acceleration {a1:.3g} m/s^2)")
    return d1, steady_state_of(p, d1, rho, soc)


def _hover_plant(params: QuadParams, height_m: float, soc: float) -> tuple[QuadPlant, float, PropulsionState]:
    plant = QuadPlant(params)
    plant.start_flight(QuadPlant.start_point(params, None), WorldSpec(altitude_m=height_m))
    duty, state = hover_duty(plant, soc)
    return plant, duty, state


def hover_trim(params: QuadParams, height_m: float = TRIM_HEIGHT_M, soc: float | None = None) -> HoverTrim:
    """The hover of the JSBSim model at ``height_m`` above the home field, the battery at ``soc``
    (default: ``quad.xml``'s charge)."""
    soc = params.initial_soc if soc is None else soc
    plant, duty, _ = _hover_plant(params, height_m, soc)
    plant.advance(1)   # the propulsion's outputs after a step at the equilibrium
    t = plant.truth()
    return HoverTrim(height_m=height_m, rho_kgpm3=plant.rho_kgpm3,
                     gravity_mps2=-t.specific_force_mps2[2], soc=soc, duty=duty,
                     omega_radps=t.omega_radps[0], motor_voltage_v=t.voltage_v[0],
                     motor_current_a=t.current_a[0], battery_voltage_v=t.battery_v,
                     battery_current_a=t.battery_a, thrust_per_motor_n=t.thrust_n[0])


def motor_time_constant(params: QuadParams, trim: HoverTrim, step: float = 0.02,
                        duration_s: float = 1.0) -> float:
    """Seconds to 63 % of the speed change after the four duties step by ``step`` (relative)
    from hover, in a JSBSim flight (linear interpolation between the 1 ms steps)."""
    plant, duty, _ = _hover_plant(params, trim.height_m, trim.soc)
    w0 = plant.truth().omega_radps[0]
    target = steady_omega(params, duty * (1.0 + step), plant.rho_kgpm3, trim.soc).omega_radps
    plant.apply((duty * (1.0 + step),) * N_MOTORS)
    n = int(round(duration_s / plant.dt_s))
    omega = np.empty(n + 1)
    omega[0] = w0
    for k in range(1, n + 1):
        plant.advance(1)
        omega[k] = plant.truth().omega_radps[0]
    # the final value of the flight itself (the charge it drew moves the equilibrium a little)
    level = w0 + (1.0 - math.exp(-1.0)) * (omega[-1] - w0)
    if not (target - w0) * (omega[-1] - w0) > 0.0:
        raise RuntimeError("the rotors did not follow the duty step")
    i = int(np.argmax((omega - level) * np.sign(omega[-1] - w0) >= 0.0))
    return float((i - 1 + (level - omega[i - 1]) / (omega[i] - omega[i - 1])) * plant.dt_s)


def _derivatives(plant: QuadPlant, params: QuadParams, trim: HoverTrim, state: dict[str, float],
                 speeds: tuple[float, ...]) -> dict[str, float]:
    """JSBSim's derivatives and specific force at hover moved by ``state`` (u, v, w m/s; p, q, r
    rad/s; phi, theta, psi rad) with the rotors at ``speeds`` (each with its steady current)."""
    s = {k: state.get(k, 0.0) for k in ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi")}
    plant._set_ic_state(s["u"], s["v"], s["w"], s["p"], s["q"], s["r"], s["phi"], s["theta"], s["psi"],
                        trim.height_m)
    k_rho = params.torque_factor(trim.rho_kgpm3)
    current = tuple(params.no_load_current_a + params.kv_radps_per_v * k_rho * w * w for w in speeds)
    plant.set_propulsion(PropulsionState(speeds, current, trim.soc), (trim.duty,) * N_MOTORS)  # type: ignore[arg-type]
    plant._run_ic()
    f = plant.fdm
    ax, ay, az = plant.imu_truth()[0]
    return {"u": f["accelerations/udot-ft_sec2"] * M_PER_FT, "v": f["accelerations/vdot-ft_sec2"] * M_PER_FT,
            "w": f["accelerations/wdot-ft_sec2"] * M_PER_FT, "p": f["accelerations/pdot-rad_sec2"],
            "q": f["accelerations/qdot-rad_sec2"], "r": f["accelerations/rdot-rad_sec2"],
            "phi": f["velocities/phidot-rad_sec"], "theta": f["velocities/thetadot-rad_sec"],
            "psi": f["velocities/psidot-rad_sec"], "a_x": ax, "a_y": ay, "a_z": az,
            "g_x": s["p"], "g_y": s["q"], "g_z": s["r"]}


# the speed pattern of each rotor combination (channel order FR, RL, FL, RR), and its size per
# unit of the pattern: front sum - rear sum = 4 for (+1, -1, +1, -1), so omega_q = 2 per unit
_PATTERNS = {"omega_q": ((1.0, -1.0, 1.0, -1.0), 2.0), "omega_p": ((-1.0, 1.0, 1.0, -1.0), 2.0),
             "omega_r": ((1.0, 1.0, -1.0, -1.0), 2.0), "omega_z": ((1.0, 1.0, 1.0, 1.0), 4.0)}
_STEPS = {"u": 0.1, "v": 0.1, "w": 0.1, "p": 0.05, "q": 0.05, "r": 0.05, "phi": 0.01, "theta": 0.01,
          "psi": 0.01}
_SPEED_STEP_RADPS = 5.0


def _subsystem(plant: QuadPlant, params: QuadParams, trim: HoverTrim, tau_s: float, name: str,
               states: tuple[str, ...], speed: str, outputs: tuple[str, ...]) -> Subsystem:
    """Central differences of the ``states`` rows (the rigid-body states, then the rotor
    combination ``speed``) and of ``outputs``; the rotor row is the measured lag.

    The heading's yaw row gets, besides the steady reaction, the reaction of the torque that
    accelerates the rotors, (2 J_r / I_zz) omega_r' (paper 002's J_r terms): not a steady effect,
    so from the parameters, with omega_r' through the measured lag."""
    rigid = [x for x in states if x != speed]
    n = len(states)
    A, C = np.zeros((n, n)), np.zeros((len(outputs), n))
    hover_speeds = (trim.omega_radps,) * N_MOTORS
    for j, x in enumerate(states):
        if x == speed:
            pattern, size = _PATTERNS[speed]
            h = _SPEED_STEP_RADPS
            up = _derivatives(plant, params, trim, {},
                              tuple(trim.omega_radps + h * c for c in pattern))
            down = _derivatives(plant, params, trim, {},
                                tuple(trim.omega_radps - h * c for c in pattern))
            scale = 2.0 * h * size
        else:
            h = _STEPS[x]
            up = _derivatives(plant, params, trim, {x: h}, hover_speeds)
            down = _derivatives(plant, params, trim, {x: -h}, hover_speeds)
            scale = 2.0 * h
        for i, row in enumerate(rigid):
            A[i, j] = (up[row] - down[row]) / scale
        for i, y in enumerate(outputs):
            C[i, j] = (up[y] - down[y]) / scale
    A[n - 1, n - 1] = -1.0 / tau_s
    B = np.zeros((n, 1))
    B[n - 1, 0] = 1.0 / tau_s
    if name == "heading":
        feed = 2.0 * params.rotor_inertia_kgm2 / params.izz_kgm2
        A[1] += feed * A[n - 1]
        B[1] += feed * B[n - 1]
    return Subsystem(name, states, (f"{speed}_cmd",), outputs, A, B, C)


def linearise_hover(params: QuadParams, trim: HoverTrim, tau_s: float) -> dict[str, Subsystem]:
    """Paper 002's four subsystems of the JSBSim model at ``trim`` (module docstring)."""
    plant, _, _ = _hover_plant(params, trim.height_m, trim.soc)
    out = {
        "longitudinal": _subsystem(plant, params, trim, tau_s, "longitudinal",
                                   ("u", "theta", "q", "omega_q"), "omega_q", ("a_x", "g_y")),
        "lateral": _subsystem(plant, params, trim, tau_s, "lateral",
                              ("v", "phi", "p", "omega_p"), "omega_p", ("a_y", "g_x")),
        "vertical": _subsystem(plant, params, trim, tau_s, "vertical", ("w", "omega_z"), "omega_z",
                               ("a_z",)),
        "heading": _subsystem(plant, params, trim, tau_s, "heading", ("psi", "r", "omega_r"),
                              "omega_r", ("g_z",)),
    }
    return out


def hover_model(params: QuadParams, height_m: float = TRIM_HEIGHT_M, motor_step: float = 0.02) -> HoverModel:
    """Trim, rotor lag and linear subsystems of the JSBSim model (a fraction of a second)."""
    trim = hover_trim(params, height_m)
    tau = motor_time_constant(params, trim, motor_step)
    subs = linearise_hover(params, trim, tau)
    return HoverModel(trim=trim, motor_time_constant_s=tau, motor_step=motor_step, **subs)
