"""The quadrotor's propulsion in Python: the reference of ``aircraft/quad/propulsion.xml``.

One 1S LiPo, four brushed coreless DC motors on PWM duties, four rotors (thrust, torque, rotor
drag). :func:`step_propulsion` is one physics step, the same floating-point operations in the
same order as the JSBSim system (tests/test_quad_model.py checks they agree to rounding), so
the controller's design and the observer can use the very model JSBSim flies.

The model, per motor (i current, w speed, d duty, V_t the battery's terminal voltage):

    L di/dt = d V_t - R i - Ke w                        electrical (Ke = Kt = 1/Kv, SI)
    J dw/dt = Kt i - Kt I0 - k w^2                      mechanical (J = propeller + armature)
    V_t = V_oc(SoC) - R_b sum_k d_k i_k                 battery, shared by the four motors
    dSoC/dt = -sum_k d_k i_k / (3600 C)

Integration: backward Euler in (i, w) together, explicit in the propeller torque k w^2 (old
speed). The electrical time constant L/R (33 us with the default constants) is far below the
1 ms step; backward Euler is L-stable, so the current neither rings nor blows up for any L and
lands on the quasi-static current after one step, while the mechanical mode (about 110 ms at
hover, over 100 steps) is integrated to first order. Eliminating the new speed gives the new
current affine in V_t, i1 = (d V_t + c) / D, and the battery equation is solved for V_t in
closed form, so the coupling through R_b is implicit as well (stable for any R_b: the explicit
alternative has a loop gain 4 d^2 R_b / D, 0.9 at full duty). The fixed point of the step is
exactly the steady state of the ODEs (``aircraft.quad.params.steady_omega``).

The driver is one low-side switch per motor with a freewheeling diode: the current never
reverses (no braking, no regeneration). Pass 1 solves V_t with every motor that has a duty;
motors whose current comes out <= 0 are off and pass 2 solves V_t without them; a current
still <= 0 after that (a second motor cut off by the lower V_t of pass 2, rare) is set to 0.
An off motor coasts. The speed never goes negative: when a step would reverse it, the rotor
stops (friction holds it) and carries the locked-rotor current.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

from aircraft.quad.params import N_MOTORS, RPM_PER_RADPS, QuadParams

MIN_STEP_S = 1e-9  # a JSBSim frame with dt = 0 (run_ic, paused) advances this: a hold


class PropulsionState(NamedTuple):
    """The propulsion's state: per motor (channel order) speed and current, and the charge."""

    omega_radps: tuple[float, float, float, float]
    current_a: tuple[float, float, float, float]
    soc: float


class AirInput(NamedTuple):
    """What the rotors see during the step (SI, body axes): air-relative velocity of the CG
    (in-plane components), air-relative body rates, inertial rates (gyroscopic), density."""

    u_mps: float = 0.0
    v_mps: float = 0.0
    p_radps: float = 0.0
    q_radps: float = 0.0
    r_radps: float = 0.0
    p_inertial_radps: float = 0.0
    q_inertial_radps: float = 0.0
    rho_kgpm3: float = 1.184


class PropulsionOutput(NamedTuple):
    """What one step produced; per-motor tuples in channel order."""

    duty: tuple[float, ...]
    voltage_v: tuple[float, ...]           # d V_t, the average voltage the motor was driven with
    current_a: tuple[float, ...]
    omega_radps: tuple[float, ...]
    torque_nm: tuple[float, ...]           # torque the motor put on its rotor over the step
    reaction_torque_nm: tuple[float, ...]  # the stator's reaction about body z (on the airframe)
    thrust_n: tuple[float, ...]
    drag_x_n: tuple[float, ...]
    drag_y_n: tuple[float, ...]
    open_circuit_voltage_v: float
    terminal_voltage_v: float              # V_oc - R_b I_b, with the currents above
    step_terminal_voltage_v: float         # V_t the motors were driven with (pass 2)
    battery_current_a: float
    soc: float
    yaw_moment_nm: float
    gyroscopic_roll_moment_nm: float
    gyroscopic_pitch_moment_nm: float


def rest_state(params: QuadParams, soc: float | None = None) -> PropulsionState:
    """Rotors at rest, no current, the battery at ``soc`` (default: quad.xml's)."""
    return PropulsionState((0.0,) * 4, (0.0,) * 4, params.initial_soc if soc is None else soc)


def clip_duty(command: float) -> float:
    """0..1; anything not > 0 (NaN included) is 0, as propulsion.xml does."""
    return min(command, 1.0) if command > 0.0 else 0.0


def _battery_pass(v_oc: float, r_b: float, d_imp: float, members: Sequence[float],
                  duty: Sequence[float], c: Sequence[float]) -> float:
    s_dc = members[0] * duty[0] * c[0]
    s_dd = members[0] * duty[0] * duty[0]
    for n in range(1, N_MOTORS):
        s_dc = s_dc + members[n] * duty[n] * c[n]
        s_dd = s_dd + members[n] * duty[n] * duty[n]
    return (v_oc - r_b * (s_dc / d_imp)) / (1.0 + r_b * (s_dd / d_imp))


def step_propulsion(
    state: PropulsionState,
    duty_cmd: Sequence[float],
    air: AirInput,
    dt_s: float,
    params: QuadParams,
    thrust_scale: Sequence[float] = (1.0, 1.0, 1.0, 1.0),
) -> tuple[PropulsionState, PropulsionOutput]:
    """One physics step of the battery, the four motors and their rotors (channel order);
    ``thrust_scale``: each rotor's thrust over its model's (``propulsion.xml``'s
    ``motorN/thrust-scale``).

    Returns the new state and what acts on the airframe over the next step (thrust and drag
    at each hub, yaw and gyroscopic moments), all from the new rotor speeds.
    """
    p = params
    dt_s = max(dt_s, MIN_STEP_S)
    rho = air.rho_kgpm3
    r = p.rotor_radius_m
    ct = p.thrust_coeff
    cq = ct * math.sqrt(ct * 0.5)
    area = 3.141592653589793 * r * r
    b = ct * rho * area * r * r
    k = cq * rho * area * r * r * r
    ke = RPM_PER_RADPS / p.kv_rpm_per_v
    inertia = p.propeller_inertia_kgm2 + p.armature_inertia_kgm2
    tau_f = ke * p.no_load_current_a
    l_dt = p.inductance_h / dt_s
    d_imp = l_dt + p.resistance_ohm + (ke * ke * dt_s) / inertia
    d_lock = l_dt + p.resistance_ohm

    w0, i0 = state.omega_radps, state.current_a
    duty = [clip_duty(x) for x in duty_cmd]
    q_old = [k * w0[n] * w0[n] for n in range(N_MOTORS)]
    c = [((l_dt * i0[n]) - (ke * w0[n])) + ((ke * dt_s) * (tau_f + q_old[n])) / inertia
         for n in range(N_MOTORS)]

    v_oc = p.open_circuit_voltage_v(state.soc)
    r_b = p.battery_resistance_ohm
    in1 = [1.0 if duty[n] > 0.0 else 0.0 for n in range(N_MOTORS)]
    v1 = _battery_pass(v_oc, r_b, d_imp, in1, duty, c)
    in2 = [in1[n] * (1.0 if duty[n] * v1 + c[n] > 0.0 else 0.0) for n in range(N_MOTORS)]
    vt = _battery_pass(v_oc, r_b, d_imp, in2, duty, c)

    w1, i1, torque, reaction, thrust, fx, fy, volts = [], [], [], [], [], [], [], []
    for n in range(N_MOTORS):
        i_drv = (duty[n] * vt + c[n]) / d_imp
        driven = in2[n] * (1.0 if i_drv > 0.0 else 0.0)
        if driven:
            w_free = w0[n] + (dt_s * ((ke * i_drv - tau_f) - q_old[n])) / inertia
        else:
            w_free = w0[n] - (dt_s * (tau_f + q_old[n])) / inertia
        torque.append((inertia * (max(0.0, w_free) - w0[n])) / dt_s + q_old[n])
        w = max(0.0, w_free)
        if w_free > 0.0:
            i_new = i_drv if driven else 0.0
        else:
            i_new = max(0.0, (duty[n] * vt + l_dt * i0[n]) / d_lock)
        w1.append(w)
        i1.append(i_new)
        volts.append(duty[n] * vt)
        reaction.append(-1.0 * p.spin_signs[n] * torque[n])
        thrust.append(b * w * w * thrust_scale[n])
        x, y, z = p.rotor_positions_m[n]
        hub_x = (air.u_mps + z * air.q_radps) + (-y) * air.r_radps
        hub_y = (air.v_mps + x * air.r_radps) + (-z) * air.p_radps
        fx.append(-1.0 * p.rotor_drag_coeff * w * hub_x)
        fy.append(-1.0 * p.rotor_drag_coeff * w * hub_y)

    i_batt = duty[0] * i1[0]
    for n in range(1, N_MOTORS):
        i_batt = i_batt + duty[n] * i1[n]
    v_term = v_oc - r_b * i_batt
    soc = max(0.0, state.soc - (dt_s * i_batt) / (3600.0 * p.battery_capacity_ah))
    yaw = reaction[0]
    h_sum = p.spin_signs[0] * w1[0]
    for n in range(1, N_MOTORS):
        yaw = yaw + reaction[n]
        h_sum = h_sum + p.spin_signs[n] * w1[n]
    h_rot = inertia * h_sum

    new_state = PropulsionState(tuple(w1), tuple(i1), soc)  # type: ignore[arg-type]
    out = PropulsionOutput(
        duty=tuple(duty), voltage_v=tuple(volts), current_a=tuple(i1), omega_radps=tuple(w1),
        torque_nm=tuple(torque), reaction_torque_nm=tuple(reaction), thrust_n=tuple(thrust),
        drag_x_n=tuple(fx), drag_y_n=tuple(fy), open_circuit_voltage_v=v_oc,
        terminal_voltage_v=v_term, step_terminal_voltage_v=vt, battery_current_a=i_batt, soc=soc,
        yaw_moment_nm=yaw, gyroscopic_roll_moment_nm=-1.0 * air.q_inertial_radps * h_rot,
        gyroscopic_pitch_moment_nm=air.p_inertial_radps * h_rot,
    )
    return new_state, out


def steady_state_of(params: QuadParams, duty: float, rho_kgpm3: float, soc: float) -> PropulsionState:
    """The propulsion state at the equilibrium of four motors at ``duty`` (to start a flight
    at hover, say)."""
    from aircraft.quad.params import steady_omega

    s = steady_omega(params, duty, rho_kgpm3, soc)
    current = s.motor_current_a if s.omega_radps > 0.0 else 0.0
    return PropulsionState((s.omega_radps,) * 4, (current,) * 4, soc)
