"""Design of the u/phi/gamma law and its observer from the airframe's own model (paper 000 §3-4).

Everything is computed at start-up from the airframe file: trim and finite-difference
linearisation of the JSBSim model (``aircraft.trim``) at a few airspeeds, the paper's
propeller model fitted to the plant's propeller table, then for each airspeed the state
feedback K, the integral gain K_i, the steady-state gain G (eq. 20) and the observer gain L.
Nothing is typed in by hand and the result is deterministic.

The design is scheduled on airspeed: the linear aerodynamics are exact only near their trim,
and at +5 m/s the quadratic drag alone biases an observer linearised at 15 m/s by tenths of
m/s. Linearising at several airspeeds and interpolating the matrices with the estimated
airspeed keeps the paper's linear law and observer, each used where its linearisation holds.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import control
import numpy as np

from aircraft.airframe import Airframe, G_MPS2, RHO_SEA_LEVEL_KGPM3
from aircraft.plant import WingPlant
from aircraft.propulsion import (
    FitResult, SimplifiedPropeller, fit_simplified, load_apc_table, omega_for_thrust,
    omega_for_voltage, simplified_thrust_n, voltage_for_omega,
)
from aircraft.trim import LinearModel, TrimError, linearise, trim_level
from observer.model import CruiseNoise, ObserverPoint, design_observer_point

log = logging.getLogger(__name__)

PAPER_OBSERVER_POLES = tuple(2.0 * p for p in (-1.0, -1.5, -2.0, -2.5, -3.0, -3.5, -4.0, -4.5))
"""Paper 000 eq. 48: P_o = 2 (-1, -1.5, …, -4.5) 1/s."""

TURBULENCE_W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
"""MIL-F-8785C §3.7.3.4, low altitude: wind speed at 20 ft of each severity (knots)."""
_FT, _KT = 0.3048, 0.514444


def dryden_gust_intensities(w20_mps: float, altitude_m: float, airspeed_mps: float
                            ) -> tuple[float, float, float]:
    """White-noise intensities (m^2/s^3) of the gust accelerations d/dt (u_g, v_g, w_g).

    Low-altitude Dryden model of MIL-F-8785C: sigma_w = 0.1 W20, sigma_u = sigma_v =
    sigma_w / (0.177 + 0.000823 h)^0.4, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, L_w = h
    (h in ft). A gust derivative is white at high frequency; the intensity is pi times the
    one-sided spectrum's limit there: 2 sigma_u^2 V / L_u along x, 3 sigma^2 V / L across.
    """
    h_ft = max(altitude_m / _FT, 10.0)
    sigma_w = 0.1 * w20_mps
    sigma_u = sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4
    l_u = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * _FT
    l_w = h_ft * _FT
    v = airspeed_mps
    return (2.0 * sigma_u**2 * v / l_u, 3.0 * sigma_u**2 * v / l_u, 3.0 * sigma_w**2 * v / l_w)


class DesignError(ValueError):
    """A design option that cannot give a stable, physical law or observer."""


@dataclass(frozen=True)
class DesignOptions:
    """Everything a user may choose about the design; the defaults are the documented ones."""

    # LQR by default: the paper's pole rule (method "poles") moves the weakly controllable
    # spiral and Dutch-roll modes to -1 1/s with large gains, and over the steps scenario its
    # closed loop diverged in the deceleration from 20 to 15 m/s (see the README's comparison).
    method: str = "lqr"
    airspeed_mps: float = 15.0                  # design (trim) airspeed
    min_real_part: float = 1.0                  # 1/s: slowest allowed closed-loop real part
    integrator_poles: tuple[float, ...] = (-0.8, -0.9, -1.1)   # 1/s, one per output u, phi, gamma
    observer_poles: tuple[float, ...] = PAPER_OBSERVER_POLES   # 1/s, paper eq. 48, acquisition
    # The observer's gain after the acquisition: "kalman" (cruise gain for turbulence, see
    # observer.model) or "poles" (the paper's placement throughout, for comparison).
    observer_gain: str = "kalman"
    acquisition_s: float = 2.0                  # the warm-up: trim commands, acquisition gain
    design_turbulence: str = "moderate"         # the gusts the cruise gain is designed for
    imu_rate_hz: float = 250.0
    schedule_step_mps: float = 2.5              # spacing of the airspeed schedule
    schedule_span: tuple[int, int] = (-1, 4)    # design airspeed + k * step, k in this range
    climb_thrust_margin: float = 0.8            # fraction of the excess thrust a climb may use
    # LQR weights (Bryson: 1 / largest acceptable value^2). Airspeed is left to vary by 3 m/s
    # and thrust by 2 N before the elevator, so that an airspeed error is answered by thrust
    # rather than by pitch: with 1 m/s and 1 N the law chased each gust with a zoom climb or a
    # dive (thrust saturates at 0 V in an updraft), far from the linearisation.
    lqr_state_max: tuple[float, ...] = (3.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.2, 0.2)
    lqr_integral_max: tuple[float, ...] = (0.5, 0.2, 0.2)
    lqr_input_max: tuple[float, ...] = (0.15, 0.15, 2.0)

    def __post_init__(self) -> None:
        if self.method not in ("poles", "lqr"):
            raise DesignError(f"design method {self.method!r}: poles or lqr")
        if not (math.isfinite(self.min_real_part) and self.min_real_part > 0.0):
            raise DesignError(f"minimum real part {self.min_real_part} must be > 0: a pole at or "
                              "right of the imaginary axis leaves a mode unstable")
        if self.observer_gain not in ("kalman", "poles"):
            raise DesignError(f"observer gain {self.observer_gain!r}: kalman or poles")
        if self.design_turbulence not in TURBULENCE_W20_KT:
            raise DesignError(f"design turbulence {self.design_turbulence!r}: one of "
                              f"{', '.join(TURBULENCE_W20_KT)}")
        if not (math.isfinite(self.acquisition_s) and 0.0 <= self.acquisition_s <= 30.0):
            raise DesignError(f"acquisition time {self.acquisition_s} s: 0 … 30 s")
        nyquist = math.pi * self.imu_rate_hz
        for name, poles, n in (("observer", self.observer_poles, 8),
                               ("integrator", self.integrator_poles, 3)):
            if len(poles) != n:
                raise DesignError(f"{name} poles: {n} needed, {len(poles)} given")
            for p in poles:
                if not (math.isfinite(p) and p < 0.0):
                    raise DesignError(f"{name} pole {p}: must be a negative real number (stable)")
                if abs(p) > 0.2 * nyquist:
                    raise DesignError(f"{name} pole {p} 1/s is too fast for a {self.imu_rate_hz:g} Hz "
                                      f"IMU (at most {0.2 * nyquist:.0f} 1/s)")


@dataclass(frozen=True)
class PointDesign:
    """Law and observer at one airspeed of the schedule (deviations from its trim)."""

    model: LinearModel
    C_c: np.ndarray          # (3, 8) outputs u, phi, gamma (paper eq. 13-14)
    K: np.ndarray            # (3, 8) state feedback
    K_i: np.ndarray          # (3, 3) integral feedback
    G: np.ndarray            # (3, 3) paper eq. 20
    controller_poles: np.ndarray   # (11,) of the augmented closed loop
    state_poles: np.ndarray        # (8,) placed by the paper's rule (poles) or LQR result
    observer: ObserverPoint


@dataclass(frozen=True)
class Design:
    """The scheduled design: one PointDesign per airspeed, sorted by airspeed."""

    airframe: Airframe
    options: DesignOptions
    propeller: SimplifiedPropeller
    propeller_fit: FitResult
    points: tuple[PointDesign, ...]
    design_index: int = field(default=0)

    @property
    def airspeeds_mps(self) -> np.ndarray:
        return np.array([p.model.trim.airspeed_mps for p in self.points])

    @property
    def nominal(self) -> PointDesign:
        return self.points[self.design_index]


def output_matrix(trim_alpha_rad: float, trim_u_mps: float) -> np.ndarray:
    """C_c of paper eq. 14: Y_c = (u, phi, gamma), gamma linearised per eq. 13.

    d gamma = d theta - d w / u0 + (alpha0 / u0) d u.
    """
    c = np.zeros((3, 8))
    c[0, 0] = 1.0
    c[1, 6] = 1.0
    c[2, 0] = trim_alpha_rad / trim_u_mps
    c[2, 2] = -1.0 / trim_u_mps
    c[2, 7] = 1.0
    return c


def paper_pole_rule(open_loop: np.ndarray, min_real_part: float) -> np.ndarray:
    """Paper 000 §3.2: keep the imaginary parts, mirror unstable real parts, and move real parts
    that are not negative enough to ``-min_real_part``."""
    chosen = []
    for lam in open_loop:
        re = -abs(lam.real)
        re = min(re, -min_real_part)
        chosen.append(complex(re, lam.imag))
    return np.array(chosen)


def steady_state_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, K: np.ndarray) -> np.ndarray:
    """G = -(C (A - B K)^-1 B)^-1, paper eq. 20."""
    return -np.linalg.inv(C @ np.linalg.solve(A - B @ K, B))


LON_STATES, LON_INPUTS, LON_OUTPUTS = (0, 2, 4, 7), (0, 2), (0, 2)
LAT_STATES, LAT_INPUTS, LAT_OUTPUTS = (1, 3, 5, 6), (1,), (1,)


def _block_gain(A: np.ndarray, B: np.ndarray, C: np.ndarray, integrator_poles: list[float],
                options: DesignOptions, index: tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]
                ) -> tuple[np.ndarray, np.ndarray]:
    """Augmented gain [K, K_i] of one subsystem (its states, then integrators of its outputs);
    ``index`` = (states, inputs, outputs) of the subsystem in the full model, for the weights."""
    n, m, k = A.shape[0], B.shape[1], C.shape[0]
    A_aug = np.block([[A, np.zeros((n, k))], [C, np.zeros((k, k))]])
    B_aug = np.vstack([B, np.zeros((k, m))])
    if options.method == "poles":
        poles = np.concatenate([paper_pole_rule(np.linalg.eigvals(A), options.min_real_part),
                                np.array(integrator_poles, dtype=complex)])
        try:
            K_aug = np.asarray(control.place(A_aug, B_aug, poles))
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise DesignError(f"pole placement failed: {exc}") from exc
    else:
        states, inputs, outputs = index
        q = np.concatenate([np.asarray(options.lqr_state_max)[list(states)],
                            np.asarray(options.lqr_integral_max)[list(outputs)]]) ** -2.0
        r = np.asarray(options.lqr_input_max)[list(inputs)] ** -2.0
        K_aug = np.asarray(control.lqr(A_aug, B_aug, np.diag(q), np.diag(r))[0])
    return K_aug[:, :n], K_aug[:, n:]


def _state_feedback(model: LinearModel, C_c: np.ndarray, options: DesignOptions
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """K (3x8) and K_i (3x3), designed on the longitudinal and lateral subsystems apart.

    Designing on the full coupled model lets the placement lean on couplings too weak to
    trust (the propeller torque rolling the wing, the elevator steering the yaw rate): the
    gains come out large and a bank command first rolls the wrong way. The longitudinal
    (u, w, q, theta; dE, F; u, gamma) and lateral (v, p, r, phi; dA; phi) subsystems are
    designed apart, each by the paper's rule (or LQR); the coupled closed loop is checked.
    """
    A, B = model.A, model.B
    K = np.zeros((3, 8))
    K_i = np.zeros((3, 3))
    blocks = ((LON_STATES, LON_INPUTS, LON_OUTPUTS, list(options.integrator_poles[::2])),
              (LAT_STATES, LAT_INPUTS, LAT_OUTPUTS, [options.integrator_poles[1]]))
    for states, inputs, outputs, ipoles in blocks:
        k, ki = _block_gain(A[np.ix_(states, states)], B[np.ix_(states, inputs)],
                            C_c[np.ix_(outputs, states)], ipoles, options, (states, inputs, outputs))
        K[np.ix_(inputs, states)] = k
        K_i[np.ix_(inputs, outputs)] = ki
    A_aug = np.block([[A, np.zeros((8, 3))], [C_c, np.zeros((3, 3))]])
    B_aug = np.vstack([B, np.zeros((3, 3))])
    closed = np.linalg.eigvals(A_aug - B_aug @ np.hstack([K, K_i]))
    if np.max(closed.real) >= 0.0:
        raise DesignError(f"the closed loop keeps an unstable pole {closed[np.argmax(closed.real)]:.3f}")
    return K, K_i, closed, np.linalg.eigvals(A - B @ K)


def _flight_region_fit(airframe: Airframe) -> FitResult:
    """Eq. 7-8 fitted to the plant's propeller table over the region this airframe flies in.

    rpm from 4,000 to what the battery gives unloaded, advance ratio 0.35-0.95 (12-25 m/s at
    cruise rotor speeds): the paper's quadratic form cannot follow the whole table (it misses
    static thrust, as the paper notes), so it is fitted where the observer uses it.
    """
    raw = load_apc_table(airframe.propeller_table_csv)
    rpm_max = airframe.motor.kv_rpm_per_v * airframe.battery_voltage_v
    return fit_simplified(raw, RHO_SEA_LEVEL_KGPM3, rpm_range=(4000.0, rpm_max),
                          j_range=(0.35, 0.95), diameter_m=airframe.propeller_diameter_m)


def build_design(airframe: Airframe, options: DesignOptions | None = None) -> Design:
    """Trim, linearise and design at each airspeed of the schedule."""
    options = options or DesignOptions()
    fit = _flight_region_fit(airframe)
    prop = fit.prop
    plant = WingPlant(airframe)
    dt = 1.0 / options.imu_rate_hz
    lo, hi = options.schedule_span
    speeds = [options.airspeed_mps + k * options.schedule_step_mps for k in range(lo, hi + 1)]
    points: list[PointDesign] = []
    design_index = 0
    for v in speeds:
        try:
            trim = trim_level(airframe, v, plant=plant)
        except TrimError as exc:
            if v == options.airspeed_mps:
                raise
            log.info("schedule: no trim at %.1f m/s (%s)", v, exc)
            continue
        if v == options.airspeed_mps:
            design_index = len(points)
        model = linearise(airframe, trim, plant=plant)
        C_c = output_matrix(trim.alpha_rad, trim.u_mps)
        K, K_i, closed, state_poles = _state_feedback(model, C_c, options)
        G = steady_state_gain(model.A, model.B, C_c, K)
        noise = CruiseNoise(velocity_m2ps3=dryden_gust_intensities(
            TURBULENCE_W20_KT[options.design_turbulence] * _KT, trim.altitude_m, trim.u_mps))
        try:
            obs = design_observer_point(model, options.observer_poles, noise, dt, prop,
                                        airframe.motor)
        except ValueError as exc:
            raise DesignError(f"observer at {v:.1f} m/s: {exc}") from exc
        points.append(PointDesign(model=model, C_c=C_c, K=K, K_i=K_i, G=G,
                                  controller_poles=closed, state_poles=state_poles,
                                  observer=obs))
    return Design(airframe=airframe, options=options, propeller=prop, propeller_fit=fit,
                  points=tuple(points), design_index=design_index)


def max_climb_slope_rad(design: Design, point: PointDesign, airspeed_mps: float) -> float:
    """Thrust-limited climb slope: asin(margin (F_max(u) - D) / (m g)).

    F_max is the fitted model's thrust at full battery voltage, D the level-flight drag (the
    trim thrust) of the schedule point; the margin leaves thrust for control.
    """
    af = design.airframe
    omega = omega_for_voltage(af.battery_voltage_v, airspeed_mps, design.propeller, af.motor)
    f_max = simplified_thrust_n(omega, airspeed_mps, design.propeller) + point.observer.thrust_offset_n
    excess = design.options.climb_thrust_margin * (f_max - point.model.trim.thrust_n)
    return math.asin(max(-1.0, min(1.0, excess / (af.mass_kg * G_MPS2))))


def lift_per_weight_per_v2(design: Design, approach: bool) -> float:
    """1/2 rho S Cl / (m g), s^2/m^2: the lift-to-weight ratio per squared airspeed at the
    protected lift coefficient, Cl = Cl_max / 1.14 in normal flight (1.3 V_s) and Cl_max / 1.05
    on approach (1.1 V_s), paper §3.4. With the stall speed of the trim (at its altitude's
    density), 1/2 rho S Cl_max / (m g) = 1 / V_s^2."""
    v_stall = design.nominal.model.trim.stall_speed_mps
    return 1.0 / ((1.05 if approach else 1.14) * v_stall * v_stall)


def stall_limit_rad(lift_per_v2: float, airspeed_mps: float, phi_rad: float) -> float:
    """Paper eq. 24-25: the steepest slope the lift allows, +inf when the lift is sufficient.

    gamma_max = -acos(1/2 rho U^2 S Cl cos(phi) / (m g)) when that lift is below the weight;
    ``lift_per_v2`` from :func:`lift_per_weight_per_v2`.
    """
    ratio = lift_per_v2 * airspeed_mps * airspeed_mps * math.cos(phi_rad)
    if ratio >= 1.0:
        return math.inf
    return -math.acos(max(ratio, 0.0))


def voltage_for_thrust_v(design: Design, point_thrust_offset_n: float, point_torque_offset_nm: float,
                         thrust_n: float, airspeed_mps: float) -> tuple[float, float]:
    """(omega, V) giving ``thrust_n`` at ``airspeed_mps``: eq. 7 solved for omega, then eq. 22,
    with the trim offsets of the schedule point."""
    af = design.airframe
    omega = omega_for_thrust(thrust_n - point_thrust_offset_n, airspeed_mps, design.propeller)
    voltage = voltage_for_omega(omega, airspeed_mps, design.propeller, af.motor)
    voltage += af.motor.resistance_ohm * af.motor.kv_radps_per_v * point_torque_offset_nm
    return omega, voltage
