"""The quadrotor's designs: paper 001's PD cascade and paper 002's controller-observers.

Everything is a pure function of a :class:`~controller.quad.model.QuadModelParams`, the f
coefficients of its hover and a :class:`~controller.quad.design.QuadDesignOptions`;
:func:`build_quad_design` gathers them into one frozen :class:`~controller.quad.design.QuadDesign`
(the artefact the flight node loads), :func:`design_airframe` from the airframe's JSBSim model. Derivations and the numbers of the
default Mambo are in ``docs/quad-control.md``.

* **Paper 001, altitude** (section 3.5, eq. 3.6-3.7): u = Kp (z_r - z) + Kd (z_r' - z') with
  Kp = 0.81 N/m, Kd = 0.49 N s/m, u the thrust about the weight, limited to what the motors
  give: u in [-m g, 4 b omega_max^2 - m g] (the paper's [-0.62, +0.38] N assumed F_max = 1 N).
* **Paper 001, horizontal** (table 4.1): y through roll, x through pitch, each a PD of
  Kp = 0.5 rad/m, Kd = 0.4 rad s/m limited to +-0.5 rad, on the position error in the heading
  frame.
* **Attitude** (table 4.1's roll PD, Kp 50, Kd 0.7, assumed an ideal actuator): designed here
  from the model instead, digital at the IMU rate: pole placement on the ZOH discretisation of
  (angle, rate, rotor speed) with the motor lag, augmented with one sample of computation
  delay (:func:`design_attitude_axis`); the rotor speed is the law's own model of the motors.
  A model-following form with integral action keeps that nominal response and rejects what the
  model leaves out (the rotor drag's moment f2 u, wind, a CG offset). The paper's outer gains are
  then checked on the sampled cascade (:func:`analyse_cascade`).
* **Paper 002**: the traditional controller-observer (eq. 32-33, k = 1/0.3, l = 1/12) and the
  revisited one (section IV-D) with double-pole designs for a settling time (#1: controller
  12 s, observer 48 s; #2: controller 3 s), their slow-model closed loops (Fig. 7) and the
  same loops closed digitally through the attitude design on the full subsystems.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from common.discrete import zoh
from controller.quad.design import (
    PAPER_001_ROLL_KD_NMS_PER_RAD, PAPER_001_ROLL_KP_NM_PER_RAD, AltitudePD, AxisDesign, AxisPoles,
    Margins, PositionPD, QuadDesign, QuadDesignError, QuadDesignOptions, RevisitedGains,
    TraditionalGains, augment_delay,
)
from aircraft.quad.params import QuadParams
from controller.quad.model import (
    LinearSubsystem, QuadModelParams, heading_subsystem, lateral_subsystem, longitudinal_subsystem,
    model_params, paper_002_coefficients, speed_per_moment,
)
from observer.quad import BARO, SETTLING_2PCT, AngleObserverGains, QuadEstimatorDesign
from observer.quad_synthesis import design_position_filter, design_rotor_drag_observer

def altitude_thrust_limits_n(params: QuadModelParams, open_circuit_v: float) -> tuple[float, float]:
    """Paper 001's limiter rescaled to the motors: u in [0 - m g, 4 b omega_max^2 - m g], with
    omega_max the full-duty speed from a battery of open-circuit voltage ``open_circuit_v`` (its
    internal resistance included: each motor sees V_oc - 4 R_b i)."""
    return (-params.weight_n, params.max_total_thrust_n(open_circuit_v) - params.weight_n)


def paper_roll_loop_ideal_poles(ixx_kgm2: float, kp: float = PAPER_001_ROLL_KP_NM_PER_RAD,
                                kd: float = PAPER_001_ROLL_KD_NMS_PER_RAD,
                                derivative_filter_radps: float | None = None) -> np.ndarray:
    """Table 4.1's roll PD on phi'' = M / I_xx with an ideal actuator: roots of
    I s^2 + Kd s + Kp, or with Simulink's derivative filter Kd N s / (s + N):
    I s^3 + I N s^2 + (Kp + Kd N) s + Kp N."""
    if derivative_filter_radps is None:
        return np.sort(np.roots([ixx_kgm2, kd, kp]))
    n = derivative_filter_radps
    return np.sort(np.roots([ixx_kgm2, ixx_kgm2 * n, kp + kd * n, kp * n]))


def place_single_input(A: np.ndarray, B: np.ndarray, poles: list[complex]) -> np.ndarray:
    """Ackermann's formula, K (n,) with eig(A - B K) = poles (single input; repeated poles and
    poles at 0 allowed)."""
    n = A.shape[0]
    ctrb = np.hstack([np.linalg.matrix_power(A, i) @ B for i in range(n)])
    if np.linalg.matrix_rank(ctrb) < n:
        raise QuadDesignError("the axis is not controllable from its command")
    coeffs = np.real(np.poly(np.array(poles)))
    phi = sum(c * np.linalg.matrix_power(A, n - i) for i, c in enumerate(coeffs))
    e = np.zeros((1, n))
    e[0, -1] = 1.0
    return (e @ np.linalg.solve(ctrb, phi)).ravel()


def frequency_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, dt_s: float,
                       w_radps: np.ndarray) -> np.ndarray:
    """SISO discrete frequency response C (zI - A)^-1 B + D at z = exp(j w T)."""
    n = A.shape[0]
    z = np.exp(1j * np.asarray(w_radps) * dt_s)
    M = z[:, None, None] * np.eye(n)[None] - A[None]
    x = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (len(z), n, 1)))
    return (C @ x)[:, 0, 0] + D.item()


def discrete_margins(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, dt_s: float,
                     w_min_radps: float = 0.01) -> Margins:
    """Margins of the loop gain L(z) = C (zI - A)^-1 B + D (negative feedback), on a dense
    logarithmic grid up to the Nyquist frequency, refined by interpolation."""
    w = np.logspace(math.log10(w_min_radps), math.log10(math.pi / dt_s * 0.999), 3000)
    L = frequency_response(A, B, C, D, dt_s, w)
    mag = np.abs(L)
    phase = np.unwrap(np.angle(L))
    pm, wc = math.inf, math.nan
    idx = np.where((mag[:-1] >= 1.0) & (mag[1:] < 1.0))[0]
    if len(idx):
        i = idx[-1]
        t = math.log(mag[i]) / (math.log(mag[i]) - math.log(mag[i + 1]))
        wc = float(math.exp(math.log(w[i]) + t * (math.log(w[i + 1]) - math.log(w[i]))))
        ph = math.degrees(phase[i] + t * (phase[i + 1] - phase[i]))
        pm = (ph + 180.0 + 180.0) % 360.0 - 180.0
    up, down = math.inf, -math.inf
    k = np.floor((phase + math.pi) / (2.0 * math.pi))
    for i in np.where(k[:-1] != k[1:])[0]:
        target = 2.0 * math.pi * max(k[i], k[i + 1]) - math.pi
        t = (phase[i] - target) / (phase[i] - phase[i + 1])
        margin = -20.0 * (math.log10(mag[i]) + t * (math.log10(mag[i + 1]) - math.log10(mag[i])))
        if margin >= 0.0:
            up = min(up, margin)
        else:
            down = max(down, margin)
    delay = math.radians(pm) / wc if math.isfinite(pm) and math.isfinite(wc) and wc > 0 else math.inf
    return Margins(gain_margin_db=float(up), gain_reduction_margin_db=float(down),
                   phase_margin_deg=float(pm), crossover_radps=float(wc), delay_margin_s=float(delay))


# --- the axis law: one function for the analyses, the run-time object does the same in floats ---
def axis_law_command(axis: AxisDesign, s: np.ndarray, angle: float, rate: float,
                     angle_ref: float, rate_ref: float) -> tuple[float, float]:
    """(u, u_m) of the law at one sample; ``s`` its state (xi_m, omega^ [, u_prev] [, iota])."""
    n = axis.n_aug
    xm = s[:n]
    ref = np.zeros(n)
    ref[0], ref[1] = angle_ref, rate_ref
    u_m = float(-axis.K @ (xm - ref))
    e = np.empty(n)
    e[0], e[1] = angle - xm[0], rate - xm[1]
    e[2:] = s[n:n + 1 + axis.delay_samples] - xm[2:]
    u = u_m - float(axis.K_e[:n] @ e)
    if axis.integral:
        u -= float(axis.K_e[n] * s[-1])
    return u, u_m


def axis_law_next(axis: AxisDesign, s: np.ndarray, angle: float, u_m: float, u_applied: float,
                  integrate: bool = True) -> np.ndarray:
    """The law's state one sample on, the command actually applied being ``u_applied``."""
    n = axis.n_aug
    Aa, Ba = axis.augmented()
    out = np.empty_like(s)
    out[:n] = Aa @ s[:n] + Ba.ravel() * u_m
    a, b = axis.motor_decay, axis.motor_input
    if axis.delay_samples:
        out[n] = a * s[n] + b * s[n + 1]
        out[n + 1] = u_applied
    else:
        out[n] = a * s[n] + b * u_applied
    if axis.integral:
        out[-1] = s[-1] + (axis.dt_s * (angle - s[0]) if integrate else 0.0)
    return out


def _axis_model(sub: LinearSubsystem) -> tuple[np.ndarray, np.ndarray]:
    """(angle, rate, omega) rows of a subsystem: the velocity column left out (a disturbance to
    the attitude loop, which its integrator and the outer loops take)."""
    if sub.name == "heading":
        return sub.A.copy(), sub.B.copy()
    return sub.A[1:, 1:].copy(), sub.B[1:].copy()


def axis_loop_at_command(axis: AxisDesign) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space of the axis loop broken at the command (from the command entering the delay
    and the rotors to minus the law's output, the law's own states driven by its output):
    the loop gain for :func:`discrete_margins`. The reference model is outside the loop."""
    Ap, Bp = axis.augmented()
    n_p = Ap.shape[0]
    n_s = axis.n_law

    def step(x: np.ndarray, u_in: float) -> np.ndarray:
        xp, s = x[:n_p], x[n_p:]
        u, u_m = axis_law_command(axis, s, xp[0], xp[1], 0.0, 0.0)
        return np.concatenate([Ap @ xp + Bp.ravel() * u_in, axis_law_next(axis, s, xp[0], u_m, u)])

    A, B = linear_map(step, n_p + n_s)

    def out(x: np.ndarray) -> float:
        return -axis_law_command(axis, x[n_p:], x[0], x[1], 0.0, 0.0)[0]

    C = np.array([[out(np.eye(n_p + n_s)[i]) for i in range(n_p + n_s)]])
    return A, B, C, np.zeros((1, 1))


def design_attitude_axis(name: str, sub: LinearSubsystem, moment_per_speed: float,
                         motor_time_constant_s: float, poles: AxisPoles, dt_s: float,
                         delay_samples: int = 1) -> AxisDesign:
    """Pole placement on the sampled axis (angle, rate, rotor speed) with the delay: the nominal
    gains K, then the error loop's K_e with the integrator (the same poles and the integrator's)."""
    A_c, B_c = _axis_model(sub)
    Ad, Bd = zoh(A_c, B_c, dt_s)
    Aa, Ba = augment_delay(Ad, Bd, delay_samples)
    s = poles.continuous(motor_time_constant_s)
    nyquist = math.pi / dt_s
    if max(abs(p) for p in s) > 0.5 * nyquist:
        raise QuadDesignError(f"{name} poles {s} are too fast for a {1 / dt_s:g} Hz loop")
    z = [complex(np.exp(p * dt_s)) for p in s] + ([complex(poles.delay_pole_z)] * delay_samples)
    K = place_single_input(Aa, Ba, z)
    integral = poles.integral_pole_per_s is not None
    if integral:
        pi = float(poles.integral_pole_per_s)
        if not (math.isfinite(pi) and 0.0 < pi < 0.5 * nyquist):
            raise QuadDesignError(f"{name} integrator pole {pi!r} 1/s: must be > 0 and below the "
                                  "Nyquist rate")
        n = Aa.shape[0]
        Ai = np.zeros((n + 1, n + 1))
        Ai[:n, :n], Ai[n, 0], Ai[n, n] = Aa, dt_s, 1.0
        Bi = np.vstack([Ba, [[0.0]]])
        ze = z + [complex(math.exp(-pi * dt_s))]
        K_e = place_single_input(Ai, Bi, ze)
    else:
        ze, K_e = z, K.copy()
    closed = np.linalg.eigvals(Aa - Ba @ K[None, :])
    if np.max(np.abs(closed)) >= 1.0:
        raise QuadDesignError(f"{name}: the placed closed loop is unstable ({closed})")
    axis = AxisDesign(name=name, dt_s=dt_s, delay_samples=delay_samples, A_c=A_c, B_c=B_c, Ad=Ad, Bd=Bd,
                      K=K, K_e=K_e, poles_s=np.array(s), poles_z=np.array(z), error_poles_z=np.array(ze),
                      closed_loop_z=closed, margins=Margins(math.nan, math.nan, math.nan, math.nan, math.nan),
                      moment_per_speed_nm_per_radps=moment_per_speed,
                      motor_time_constant_s=motor_time_constant_s, integral=integral)
    margins = discrete_margins(*axis_loop_at_command(axis), dt_s)
    return replace(axis, margins=margins)


def paper_roll_pd_on_real_axis(params: QuadModelParams, dt_s: float, delay_samples: int = 1
                               ) -> tuple[np.ndarray, Margins, float]:
    """Table 4.1's roll PD (Kp 50 N m/rad, Kd 0.7 N m s/rad, output the roll moment) applied
    digitally to the real axis (motor lag, sampling, the delay): the closed-loop eigenvalues (z),
    the margins of the loop broken at the command, and the largest factor by which both gains
    could be scaled and the loop still be stable."""
    A_c, B_c = _axis_model(lateral_subsystem(params))
    Ad, Bd = zoh(A_c, B_c, dt_s)
    Aa, Ba = augment_delay(Ad, Bd, delay_samples)
    lever = 1.0 / speed_per_moment(params)[0]
    K = np.zeros(Aa.shape[0])
    K[0] = PAPER_001_ROLL_KP_NM_PER_RAD / lever     # the moment as a steady speed command
    K[1] = PAPER_001_ROLL_KD_NMS_PER_RAD / lever

    def radius(scale: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(Aa - Ba @ (scale * K)[None, :]))))

    closed = np.linalg.eigvals(Aa - Ba @ K[None, :])
    # loop at the command, a static law: L = K_meas (zI - Aa)^-1 Ba
    C = np.zeros((1, Aa.shape[0]))
    C[0, 0], C[0, 1] = K[0], K[1]
    margins = discrete_margins(Aa, Ba, C, np.zeros((1, 1)), dt_s)
    lo, hi = 0.0, 1.0
    if radius(hi) < 1.0:
        lo = hi
    else:
        for _ in range(60):
            mid = math.sqrt(max(lo, 1e-12) * hi) if lo > 0 else hi / 2.0
            if radius(mid) < 1.0:
                lo = mid
            else:
                hi = mid
            if lo > 0 and hi / lo < 1.0001:
                break
    return closed, margins, lo


# =============================================================================================
# The cascade: outer PD (paper 001) on the inner digital design, linear analysis
# =============================================================================================
@dataclass(frozen=True)
class StepMetrics:
    """Of a step response y(t) towards ``final``: 10-90 % rise, 2 % settling, overshoot, the
    time to 63 % (a first order's time constant)."""

    rise_s: float
    settling_s: float
    overshoot_pct: float
    t63_s: float
    final: float


def step_metrics(t: np.ndarray, y: np.ndarray, final: float, start: float = 0.0,
                 settle_band: float = 0.02) -> StepMetrics:
    span = final - start
    frac = (np.asarray(y) - start) / span

    def first(level: float) -> float:
        idx = np.where(frac >= level)[0]
        if not len(idx):
            return math.inf
        i = idx[0]
        if i == 0:
            return float(t[0])
        f0, f1 = frac[i - 1], frac[i]
        return float(t[i - 1] + (level - f0) / (f1 - f0) * (t[i] - t[i - 1]))

    outside = np.where(np.abs(frac - 1.0) > settle_band)[0]
    if not len(outside):
        settling = float(t[0])
    elif outside[-1] == len(t) - 1:
        settling = math.inf
    else:
        settling = float(t[outside[-1] + 1])
    return StepMetrics(rise_s=first(0.9) - first(0.1), settling_s=settling,
                       overshoot_pct=float(max(0.0, (frac.max() - 1.0) * 100.0)),
                       t63_s=first(1.0 - math.exp(-1.0)),
                       final=final)


def linear_map(step: Callable[[np.ndarray, float], np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of a linear update x+ = step(x, r) = A x + B r, read off on unit vectors."""
    zero = step(np.zeros(n), 0.0)
    A = np.column_stack([step(np.eye(n)[i], 0.0) - zero for i in range(n)])
    return A, (step(np.zeros(n), 1.0) - zero)[:, None]


def simulate(A: np.ndarray, B: np.ndarray, r: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
    """x_k of x+ = A x + B r_k, (len(r), n)."""
    x = np.zeros(A.shape[0]) if x0 is None else np.array(x0, dtype=float)
    out = np.empty((len(r), A.shape[0]))
    b = B.ravel()
    for k, rk in enumerate(r):
        out[k] = x
        x = A @ x + b * rk
    return out


@dataclass(frozen=True)
class CascadeAnalysis:
    """Paper 001's position PD closed around an attitude design on one horizontal axis."""

    axis: str
    closed_loop_z: np.ndarray
    outer_margins: Margins           # the loop broken at the tilt reference
    step: StepMetrics                # of the position, a unit step, no tilt limit
    t_s: np.ndarray
    position_m: np.ndarray
    tilt_rad: np.ndarray


def _horizontal_plant(params: QuadModelParams, axis: AxisDesign, horizontal: str
                      ) -> tuple[np.ndarray, np.ndarray, float]:
    """(Ap, Bp, sign) of the full subsystem with the position, sampled, with the delay: state
    (pos, vel, angle, rate, omega[, u_applied]); sign: y'' = +g phi, x'' = -g theta."""
    if horizontal not in ("x", "y"):
        raise QuadDesignError(f"horizontal axis {horizontal!r}: x or y")
    sub = lateral_subsystem(params) if horizontal == "y" else longitudinal_subsystem(params)
    A5 = np.zeros((5, 5))
    A5[0, 1] = 1.0
    A5[1:, 1:] = sub.A
    B5 = np.zeros((5, 1))
    B5[1:] = sub.B
    Ad, Bd = zoh(A5, B5, axis.dt_s)
    Ap, Bp = augment_delay(Ad, Bd, axis.delay_samples)
    return Ap, Bp, (1.0 if horizontal == "y" else -1.0)


def _cascade_step(params: QuadModelParams, axis: AxisDesign, outer: PositionPD, horizontal: str,
                  broken: bool) -> tuple[Callable[[np.ndarray, float], np.ndarray], int, float]:
    """The sampled cascade's update x+ = f(x, r): plant (``_horizontal_plant``) then the law's
    state; r the position reference, or (``broken``) the tilt reference itself."""
    Ap, Bp, sign = _horizontal_plant(params, axis, horizontal)
    n_p = Ap.shape[0]

    def step(x: np.ndarray, r: float) -> np.ndarray:
        pos, vel, ang, rate = x[0], x[1], x[2], x[3]
        s = x[n_p:]
        tilt_ref = r if broken else sign * (outer.kp_rad_per_m * (r - pos) - outer.kd_rads_per_m * vel)
        u, u_m = axis_law_command(axis, s, ang, rate, tilt_ref, 0.0)
        return np.concatenate([Ap @ x[:n_p] + Bp.ravel() * u, axis_law_next(axis, s, ang, u_m, u)])

    return step, n_p + axis.n_law, sign


def cascade_closed_loop(params: QuadModelParams, axis: AxisDesign, outer: PositionPD,
                        horizontal: str = "y") -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the sampled cascade on the full lateral ("y") or longitudinal ("x") subsystem
    with the position: state (pos, vel, angle, rate, omega[, u_applied], the law's state), input
    the position reference. Ideal position and velocity feedback (paper 001's unity sensors);
    the PD on the velocity (eq. 3.7), no tilt limit."""
    step, n, _ = _cascade_step(params, axis, outer, horizontal, broken=False)
    return linear_map(step, n)


def analyse_cascade(params: QuadModelParams, axis: AxisDesign, outer: PositionPD,
                    horizontal: str = "y", duration_s: float = 6.0) -> CascadeAnalysis:
    """Poles, the outer loop's margins (broken at the tilt reference) and the unit step of the
    linear sampled cascade."""
    A, B = cascade_closed_loop(params, axis, outer, horizontal)
    step, n, sign = _cascade_step(params, axis, outer, horizontal, broken=True)
    Ai, Bi = linear_map(step, n)
    C = np.zeros((1, n))
    C[0, 0], C[0, 1] = sign * outer.kp_rad_per_m, sign * outer.kd_rads_per_m
    margins = discrete_margins(Ai, Bi, C, np.zeros((1, 1)), axis.dt_s)
    k = int(round(duration_s / axis.dt_s))
    t = np.arange(k) * axis.dt_s
    x = simulate(A, B, np.ones(k))
    return CascadeAnalysis(axis=horizontal, closed_loop_z=np.linalg.eigvals(A), outer_margins=margins,
                           step=step_metrics(t, x[:, 0], 1.0), t_s=t, position_m=x[:, 0], tilt_rad=x[:, 2])


def ideal_cascade_step(outer: PositionPD, gravity_mps2: float, ixx_kgm2: float,
                       duration_s: float = 6.0, dt_s: float = 1e-4
                       ) -> tuple[np.ndarray, np.ndarray, StepMetrics]:
    """Table 4.1's cascade as the paper simulates it (linear, eq. 4.7, ideal actuator, no tilt
    limit): y'' = g phi, phi'' = M / I_xx, M = Kp_r (phi_r - phi) - Kd_r phi' — as an
    exactly discretised continuous system. Returns (t, y, metrics)."""
    kp_r, kd_r = PAPER_001_ROLL_KP_NM_PER_RAD, PAPER_001_ROLL_KD_NMS_PER_RAD
    g = gravity_mps2
    # state (y, v, phi, p); phi_r = Kp (r - y) - Kd v
    A = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, g, 0.0], [0.0, 0.0, 0.0, 1.0],
                  [-kp_r * outer.kp_rad_per_m / ixx_kgm2, -kp_r * outer.kd_rads_per_m / ixx_kgm2,
                   -kp_r / ixx_kgm2, -kd_r / ixx_kgm2]])
    B = np.array([[0.0], [0.0], [0.0], [kp_r * outer.kp_rad_per_m / ixx_kgm2]])
    Ad, Bd = zoh(A, B, dt_s)
    n = int(round(duration_s / dt_s))
    t = np.arange(n) * dt_s
    y = simulate(Ad, Bd, np.ones(n))[:, 0]
    return t, y, step_metrics(t, y, 1.0)


# =============================================================================================
# Paper 002
# =============================================================================================


def design_revisited(f1_per_s: float, controller_settling_s: float, observer_settling_s: float,
                     gravity_mps2: float, dt_s: float = 0.004) -> RevisitedGains:
    """Double-pole design of section IV-D's controller-observer for two settling times."""
    if not (math.isfinite(controller_settling_s) and controller_settling_s > 0.0):
        raise QuadDesignError(f"controller settling time {controller_settling_s!r} s: must be > 0")
    p = SETTLING_2PCT / controller_settling_s
    k2 = 2.0 * p - f1_per_s
    k1 = (f1_per_s * k2 - p * p) / gravity_mps2
    return RevisitedGains(k1_radps_per_mps=k1, k2_per_s=k2, controller_pole_per_s=p,
                          controller_settling_s=controller_settling_s,
                          observer=design_rotor_drag_observer(f1_per_s, observer_settling_s,
                                                              gravity_mps2, dt_s),
                          observer_settling_s=observer_settling_s)


def traditional_slow_loop(f1_per_s: float, gravity_mps2: float, gains: TraditionalGains,
                          revisited_model: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of eq. 32-33 on the slow model, state (u, theta, theta^), input theta_r.

    Revisited model (section IV-C): u' = -f1 u - g theta, a_x = -f1 u; traditional (IV-B):
    u' = -g theta, a_x = g theta. Characteristic polynomial (IV-C):
    s^3 + (k + l + f1) s^2 + f1 (k + l) s + f1 k l."""
    k, l, g = gains.k_per_s, gains.l_per_s, gravity_mps2
    f1 = f1_per_s if revisited_model else 0.0
    ax_u, ax_theta = (-f1_per_s, 0.0) if revisited_model else (0.0, g)
    A = np.array([[-f1, -g, 0.0],
                  [0.0, 0.0, -k],
                  [l * ax_u / g, l * ax_theta / g, -k - l]])
    B = np.array([[0.0], [k], [k]])
    return A, B


def revisited_slow_loop(f1_per_s: float, gravity_mps2: float, gains: RevisitedGains
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of section IV-D on the slow model, state (u, theta, u^, theta^), input u_r."""
    f1, g = f1_per_s, gravity_mps2
    k1, k2, n = gains.k1_radps_per_mps, gains.k2_per_s, gains.reference_gain_radps_per_mps
    l1, l2 = gains.observer.l1, gains.observer.l2_rad_per_m
    # q_r = -k1 u^ - k2 th^ + n u_r; a_x = -f1 u; innov = a_x + f1 u^
    A = np.array([[-f1, -g, 0.0, 0.0],
                  [0.0, 0.0, -k1, -k2],
                  [-l1 * f1, 0.0, -f1 + l1 * f1, -g],
                  [-l2 * f1, 0.0, -k1 + l2 * f1, -k2]])
    B = np.array([[0.0], [n], [0.0], [n]])
    return A, B


def slow_step(A: np.ndarray, B: np.ndarray, amplitude: float, duration_s: float,
              dt_s: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """(t, x) of the continuous loop's step response, exactly discretised."""
    Ad, Bd = zoh(A, B, dt_s)
    n = int(round(duration_s / dt_s))
    return np.arange(n) * dt_s, simulate(Ad, Bd, np.full(n, amplitude))


@dataclass(frozen=True)
class VelocityLoopAnalysis:
    """One paper-002 scheme on the slow model and digitally on the full longitudinal subsystem."""

    scheme: str
    slow_poles: np.ndarray
    digital_closed_loop_z: np.ndarray
    reference: float                  # theta_r (rad) for the traditional scheme, u_r (m/s) else
    u_final_mps: float                # the slow model's steady velocity
    slow_step: StepMetrics            # of u
    digital_step: StepMetrics         # of u
    t_s: np.ndarray
    u_slow_mps: np.ndarray
    u_digital_mps: np.ndarray
    theta_digital_rad: np.ndarray
    u_estimate_digital_mps: np.ndarray   # the observer's u^ (theta^ g / -f1 for the traditional one)


def velocity_loop_digital(params: QuadModelParams, axis: AxisDesign, scheme: str,
                          traditional: TraditionalGains | None = None,
                          revisited: RevisitedGains | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """(A, B, n_plant) of a paper-002 scheme closed through the pitch design on the full
    longitudinal subsystem (u, theta, q, omega_q) sampled with the delay, as the run-time law
    computes it: the observer updated with the sample (predictor form: its estimate for the next
    sample used now), q_r from it, and the attitude law on eta = sum T (g_y - q_r), the
    integrated gyro less the integrated reference (theta_ref = sum T q_r kept at 0: the law's
    reference-model angle is held relative to it too, so that no state drifts). State: plant
    (4 [+1]), eta, the law's state, the observer (1 or 2); input theta_r (traditional) or u_r."""
    sub = longitudinal_subsystem(params)
    dt = axis.dt_s
    Ad, Bd = zoh(sub.A, sub.B, dt)
    Ap, Bp = augment_delay(Ad, Bd, axis.delay_samples)
    n_p = Ap.shape[0]
    n_s = axis.n_law
    g = params.gravity_mps2
    Cx = sub.C
    if scheme == "traditional":
        gains = traditional or TraditionalGains()
        a = math.exp(-gains.l_per_s * dt)
        b = -math.expm1(-gains.l_per_s * dt) / gains.l_per_s
        n_o = 1
    elif scheme == "revisited":
        if revisited is None:
            raise QuadDesignError("the revisited scheme needs its gains")
        Ao, Bo = zoh(*revisited.observer.continuous(), dt)
        n_o = 2
    else:
        raise QuadDesignError(f"scheme {scheme!r}: traditional or revisited")

    def step(x: np.ndarray, r: float) -> np.ndarray:
        xp = x[:n_p]
        eta = x[n_p]
        s = x[n_p + 1:n_p + 1 + n_s]
        obs = x[n_p + 1 + n_s:]
        a_x, g_y = Cx @ xp[:4]
        if scheme == "traditional":
            obs_next = np.array([a * obs[0] + b * (g_y + gains.l_per_s * a_x / g)])
            q_r = gains.k_per_s * (r - obs_next[0])
        else:
            obs_next = Ao @ obs + Bo @ np.array([g_y, a_x])
            q_r = (-revisited.k1_radps_per_mps * obs_next[0] - revisited.k2_per_s * obs_next[1]
                   + revisited.reference_gain_radps_per_mps * r)
        u, u_m = axis_law_command(axis, s, eta, g_y, 0.0, q_r)
        s_next = axis_law_next(axis, s, eta, u_m, u)
        s_next[0] -= dt * q_r             # the reference angle moved by T q_r: re-centred on it
        return np.concatenate([Ap @ xp + Bp.ravel() * u, [eta + dt * (g_y - q_r)], s_next, obs_next])

    A, B = linear_map(step, n_p + 1 + n_s + n_o)
    return A, B, n_p


def analyse_velocity_scheme(params: QuadModelParams, axis: AxisDesign, scheme: str,
                            traditional: TraditionalGains | None = None,
                            revisited: RevisitedGains | None = None,
                            theta_ref_rad: float = math.radians(-1.5),
                            duration_s: float = 30.0) -> VelocityLoopAnalysis:
    """Fig. 7: the -1.5 deg theta_r step (the traditional scheme) or the u_r = -g theta_r / f1
    step (designs #1, #2), on the slow model and digitally on the full subsystem."""
    f1, g = paper_002_coefficients(params).f1_per_s, params.gravity_mps2
    u_ref = -g * theta_ref_rad / f1
    if scheme == "traditional":
        gains = traditional or TraditionalGains()
        A_s, B_s = traditional_slow_loop(f1, g, gains)
        amplitude = theta_ref_rad
    else:
        if revisited is None:
            raise QuadDesignError("the revisited scheme needs its gains")
        A_s, B_s = revisited_slow_loop(f1, g, revisited)
        amplitude = u_ref
    t, xs = slow_step(A_s, B_s, amplitude, duration_s, axis.dt_s)
    u_final = float(-np.linalg.solve(A_s, B_s).ravel()[0] * amplitude)
    A, B, n_p = velocity_loop_digital(params, axis, scheme, traditional, revisited)
    xd = simulate(A, B, np.full(len(t), amplitude))
    if scheme == "traditional":
        u_est = xd[:, -1] * g / -f1    # the angle estimate read as the velocity it stands for
    else:
        u_est = xd[:, -2]
    return VelocityLoopAnalysis(
        scheme=scheme, slow_poles=np.linalg.eigvals(A_s), digital_closed_loop_z=np.linalg.eigvals(A),
        reference=amplitude, u_final_mps=u_final, slow_step=step_metrics(t, xs[:, 0], u_final),
        digital_step=step_metrics(t, xd[:, 0], u_final), t_s=t, u_slow_mps=xs[:, 0],
        u_digital_mps=xd[:, 0], theta_digital_rad=xd[:, 1], u_estimate_digital_mps=u_est)


def design_attitude(params: QuadModelParams, options: QuadDesignOptions
                    ) -> tuple[AxisDesign, AxisDesign, AxisDesign]:
    """(roll, pitch, yaw) designs of the options' poles on this model."""
    lp, lq, lr = speed_per_moment(params)
    tau, dt, d = params.motor_time_constant_s, options.dt_s, options.delay_samples
    roll = design_attitude_axis("roll", lateral_subsystem(params), 1.0 / lp, tau, options.roll_pitch_poles,
                                dt, d)
    pitch = design_attitude_axis("pitch", longitudinal_subsystem(params), 1.0 / lq, tau,
                                 options.roll_pitch_poles, dt, d)
    yaw = design_attitude_axis("yaw", heading_subsystem(params), 1.0 / lr, tau, options.yaw_poles, dt, d)
    return roll, pitch, yaw


def build_quad_design(params: QuadModelParams | None = None,
                      options: QuadDesignOptions | None = None) -> QuadDesign:
    """All the designs for one parameter set (deterministic, a few tens of ms): the subsystems
    are the model's when ``params.identified`` holds its coefficients (:func:`design_airframe`),
    else the closed form's."""
    params = params or QuadModelParams()
    options = options or QuadDesignOptions()
    coeffs = paper_002_coefficients(params)
    roll, pitch, yaw = design_attitude(params, options)
    u_min, u_max = altitude_thrust_limits_n(params, options.design_open_circuit_v)
    if not u_max > 0.0:
        raise QuadDesignError(f"the motors give {u_max + params.weight_n:.3f} N on a "
                              f"{options.design_open_circuit_v:.2f} V battery: cannot hover "
                              f"({params.weight_n:.3f} N)")
    altitude = AltitudePD(options.altitude.kp_n_per_m, options.altitude.kd_ns_per_m, u_min, u_max)
    f1, g = coeffs.f1_per_s, params.gravity_mps2
    d1 = design_revisited(f1, *options.design1_settling_s, g, options.dt_s)
    d2 = design_revisited(f1, *options.design2_settling_s, g, options.dt_s)
    estimator = QuadEstimatorDesign(
        mahony=options.mahony,
        position=design_position_filter(options.source(), options.imu_rate_hz, options.position_noise),
        altitude=(design_position_filter(BARO, options.imu_rate_hz, options.position_noise)
                  if options.barometer else None),
        gravity_mps2=g)
    notes = []
    for axis in (roll, pitch, yaw):
        if axis.margins.phase_margin_deg < 30.0 or axis.margins.gain_margin_db < 6.0:
            notes.append(f"{axis.name}: margins {axis.margins.phase_margin_deg:.0f} deg, "
                         f"{axis.margins.gain_margin_db:.1f} dB are thin")
    return QuadDesign(params=params, options=options, coefficients=coeffs, altitude=altitude,
                      position=options.position, roll=roll, pitch=pitch, yaw=yaw,
                      traditional=options.traditional, design1=d1, design2=d2,
                      angle_observer=AngleObserverGains(options.traditional.l_per_s, g),
                      estimator=estimator, notes=tuple(notes))


def design_airframe(airframe: QuadParams, options: QuadDesignOptions | None = None) -> QuadDesign:
    """The design of an airframe from its JSBSim model: its hover, rotor lag and subsystems
    measured there (``aircraft.quad.hover``), the parameter set and coefficients of that hover
    (``controller.quad.model.model_params``), then :func:`build_quad_design`."""
    from aircraft.quad.hover import hover_model
    from aircraft.quad.plant import QuadPlant
    hover = hover_model(airframe)
    design = build_quad_design(model_params(airframe, hover), options)
    return replace(design, airframe=airframe, hover=hover, start=QuadPlant.start_point(airframe, None))


def design_summary(design: QuadDesign) -> dict:
    """Every number of the design, for printing (``flightnode trim``/``design``) and the docs:
    plain floats and lists, SI."""
    p, c = design.params, design.coefficients

    def axis(a: AxisDesign) -> dict:
        return {"K_nominal": a.K.tolist(), "K_error": a.K_e.tolist(),
                "poles_s": [complex(x) for x in a.poles_s], "poles_z": [complex(x) for x in a.poles_z],
                "integrator_pole_per_s": (None if not a.integral else
                                          float(-math.log(abs(a.error_poles_z[-1])) / a.dt_s)),
                "gain_margin_db": a.margins.gain_margin_db,
                "gain_reduction_margin_db": a.margins.gain_reduction_margin_db,
                "phase_margin_deg": a.margins.phase_margin_deg, "crossover_radps": a.margins.crossover_radps,
                "delay_margin_s": a.margins.delay_margin_s,
                "moment_per_speed_nm_per_radps": a.moment_per_speed_nm_per_radps}

    def revisited(g: RevisitedGains) -> dict:
        return {"k1_radps_per_mps": g.k1_radps_per_mps, "k2_per_s": g.k2_per_s,
                "reference_gain_radps_per_mps": g.reference_gain_radps_per_mps,
                "controller_pole_per_s": g.controller_pole_per_s, "l1": g.observer.l1,
                "l2_rad_per_m": g.observer.l2_rad_per_m, "observer_pole_per_s": g.observer.pole_per_s}

    return {
        "hover_omega_radps": p.hover_omega_radps, "hover_voltage_v": p.hover_voltage_v(),
        "f": {name: {"ours": ours, "paper": paper, "how": how} for name, ours, paper, how in c.table()},
        "yaw": {"damping_per_s": c.yaw_damping_per_s, "per_speed_per_s": c.yaw_per_speed_per_s,
                "rotor_inertia_ratio": c.yaw_rotor_inertia_ratio},
        "vertical_per_speed_mps2_per_radps": c.vertical_per_speed_mps2_per_radps,
        "altitude": {"kp_n_per_m": design.altitude.kp_n_per_m, "kd_ns_per_m": design.altitude.kd_ns_per_m,
                     "u_min_n": design.altitude.u_min_n, "u_max_n": design.altitude.u_max_n,
                     "poles_per_s": design.altitude.closed_loop_poles(p.mass_kg).tolist(),
                     "battery_open_circuit_v": design.options.design_open_circuit_v},
        "position": {"kp_rad_per_m": design.position.kp_rad_per_m,
                     "kd_rads_per_m": design.position.kd_rads_per_m,
                     "tilt_limit_rad": design.position.tilt_limit_rad},
        "roll": axis(design.roll), "pitch": axis(design.pitch), "yaw_axis": axis(design.yaw),
        "traditional": {"k_per_s": design.traditional.k_per_s, "l_per_s": design.traditional.l_per_s},
        "design1": revisited(design.design1), "design2": revisited(design.design2),
        "notes": list(design.notes),
    }
