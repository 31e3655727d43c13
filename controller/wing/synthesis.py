"""Design of the u/phi/gamma law and its observer from the airframe's own model (paper 000 §3-4).

Everything is computed from the airframe file: trim and finite-difference linearisation of the
JSBSim model (``aircraft.wing.trim``) at a few airspeeds, the paper's propeller model fitted to
the plant's propeller table, then for each airspeed the state feedback K, the integral gain K_i,
the steady-state gain G (eq. 20) and the observer gain L. Nothing is typed in by hand and the
result is deterministic. Design time only: the flight node reads the result from an artefact
(``controller.wing.design``).

The design is scheduled on airspeed: the linear aerodynamics are exact only near their trim,
and at +5 m/s the quadratic drag alone biases an observer linearised at 15 m/s by tenths of
m/s. Linearising at several airspeeds and interpolating the matrices with the estimated
airspeed keeps the paper's linear law and observer, each used where its linearisation holds.
"""

from __future__ import annotations

import logging

import control
import numpy as np

from aircraft.propulsion import FitResult, fit_simplified, load_apc_table
from aircraft.scenario import TURBULENCE_W20_KT
from aircraft.wing.linear import LATERAL_STATES, LONGITUDINAL_STATES, LinearModel
from aircraft.wing.params import WingParams
from aircraft.wing.plant import WingPlant
from aircraft.wing.trim import TrimError, linearise, trim_level
from common.discrete import zoh
from common.units import M_PER_FT, MPS_PER_KT, RHO_SEA_LEVEL_KGPM3
from controller.wing.design import Design, DesignError, DesignOptions, PointDesign
from observer.synthesis import CruiseNoise, design_observer_point

log = logging.getLogger(__name__)


def dryden_gust_intensities(w20_mps: float, altitude_m: float, airspeed_mps: float
                            ) -> tuple[float, float, float]:
    """White-noise intensities (m^2/s^3) of the gust accelerations d/dt (u_g, v_g, w_g).

    Low-altitude Dryden model of MIL-F-8785C: sigma_w = 0.1 W20, sigma_u = sigma_v =
    sigma_w / (0.177 + 0.000823 h)^0.4, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, L_w = h
    (h in ft). A gust derivative is white at high frequency; the intensity is pi times the
    one-sided spectrum's limit there: 2 sigma_u^2 V / L_u along x, 3 sigma^2 V / L across.
    """
    h_ft = max(altitude_m / M_PER_FT, 10.0)
    sigma_w = 0.1 * w20_mps
    sigma_u = sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4
    l_u = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * M_PER_FT
    l_w = h_ft * M_PER_FT
    v = airspeed_mps
    return (2.0 * sigma_u**2 * v / l_u, 3.0 * sigma_u**2 * v / l_u, 3.0 * sigma_w**2 * v / l_w)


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


LON_STATES, LON_INPUTS, LON_OUTPUTS = LONGITUDINAL_STATES, (0, 2), (0, 2)
LAT_STATES, LAT_INPUTS, LAT_OUTPUTS = LATERAL_STATES, (1,), (1,)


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


def _flight_region_fit(airframe: WingParams) -> FitResult:
    """Eq. 7-8 fitted to the plant's propeller table over the region this airframe flies in.

    rpm from 4,000 to what the battery gives unloaded, advance ratio 0.35-0.95 (12-25 m/s at
    cruise rotor speeds): the paper's quadratic form cannot follow the whole table (it misses
    static thrust, as the paper notes), so it is fitted where the observer uses it.
    """
    raw = load_apc_table(airframe.propeller_table_csv)
    rpm_max = airframe.motor.kv_rpm_per_v * airframe.battery_voltage_v
    return fit_simplified(raw, RHO_SEA_LEVEL_KGPM3, rpm_range=(4000.0, rpm_max),
                          j_range=(0.35, 0.95), diameter_m=airframe.propeller_diameter_m)


def build_design(airframe: WingParams, options: DesignOptions | None = None) -> Design:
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
            TURBULENCE_W20_KT[options.design_turbulence] * MPS_PER_KT, trim.altitude_m, trim.u_mps))
        try:
            obs = design_observer_point(model, options.observer_poles, noise, dt, prop,
                                        airframe.motor)
        except ValueError as exc:
            raise DesignError(f"observer at {v:.1f} m/s: {exc}") from exc
        points.append(PointDesign(model=model, C_c=C_c, K=K, K_i=K_i, G=G,
                                  controller_poles=closed, state_poles=state_poles,
                                  observer=obs))
    nominal = points[design_index]
    A, B = nominal.model.A, nominal.model.B
    reference_Ad, reference_Bd = zoh(A - B @ nominal.K, B @ nominal.G, dt)
    return Design(params=airframe, options=options, propeller=prop, propeller_fit=fit,
                  points=tuple(points), design_index=design_index,
                  reference_model_Ad=reference_Ad, reference_model_Bd=reference_Bd)


