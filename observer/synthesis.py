"""Design of the observers' gains at one trim (paper 000 §4, eq. 26-29 and 48): the pole
placement of the acquisition, the steady-state Kalman gain of the cruise, and the discrete
matrices around them (the model and the run-time maths: ``observer.model``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from scipy.linalg import solve_discrete_are

from aircraft.propulsion import (
    MotorParams, SimplifiedPropeller, omega_for_voltage, simplified_thrust_n, simplified_torque_nm,
)
from aircraft.wing.linear import LinearModel
from common.discrete import zoh
from common.units import G_MPS2
from observer.model import N_BIAS, N_X, N_Z, ObserverPoint, kinematics


@dataclass(frozen=True)
class CruiseNoise:
    """Disturbance and noise model of the cruise (Kalman) gain.

    Process noise: white, continuous intensities on the state derivatives. Measurement noise:
    standard deviation per IMU sample. The accelerometer's includes the error of the linear
    force model in turbulence (measured against the true air-relative state in moderate
    Dryden turbulence: 0.06, 0.01, 0.18 m/s^2 RMS on x, y, z), added in quadrature to the
    sensor's white noise.
    """

    velocity_m2ps3: tuple[float, float, float]    # gust accelerations on u', v', w'
    rate_rad2ps3: tuple[float, float, float] = (1.0, 1.0, 1.0)   # moment disturbances
    # Attitude random walk: far above the gyro's own (7.6e-9 rad^2/s) on purpose; it sets the
    # attitude correction to tens of seconds, long against the gusts' correlation times.
    attitude_rad2ps: float = 1e-5
    # Bias random walk of the (p, q, r) gyros. The r gyro's bias is seen only through
    # r tan(theta) in phi' and r sin(phi) in theta': nearly unobservable in level flight, so a
    # random walk lets the model's errors drag its estimate (measured: -0.9 deg/s after 100 s
    # against a true -0.01); it is held at its calibrated zero instead.
    gyro_bias_rad2ps3: tuple[float, float, float] = (1e-6, 1e-6, 1e-14)
    accel_sigma_mps2: tuple[float, float, float] = (0.07, 0.045, 0.19)
    gyro_sigma_radps: float = 9.8e-4   # 0.005 deg/s/sqrt(Hz) over the 125 Hz Nyquist band

    def __post_init__(self) -> None:
        values = (*self.velocity_m2ps3, *self.rate_rad2ps3, self.attitude_rad2ps,
                  *self.gyro_bias_rad2ps3, *self.accel_sigma_mps2, self.gyro_sigma_radps)
        if len(self.velocity_m2ps3) != 3 or len(self.rate_rad2ps3) != 3 \
                or len(self.accel_sigma_mps2) != 3 or len(self.gyro_bias_rad2ps3) != 3:
            raise ValueError("cruise noise: three values per axis")
        if not all(math.isfinite(v) and v > 0.0 for v in values):
            raise ValueError(f"cruise noise: every intensity must be finite and > 0, got {values}")


def kalman_gain(Ad: np.ndarray, C: np.ndarray, Q_c: np.ndarray, R: np.ndarray,
                dt_s: float) -> np.ndarray:
    """(n, m) steady-state Kalman gain in predictor form, L = Ad P C^T (C P C^T + R)^-1.

    P solves the discrete Riccati equation with the process noise Q_c dt (Q_c: (n, n)
    continuous intensity) and the measurement noise R ((m, m), per sample).
    """
    P = solve_discrete_are(Ad.T, C.T, Q_c * dt_s, R)
    return Ad @ P @ C.T @ np.linalg.inv(C @ P @ C.T + R)


def _discrete_pair(A8: np.ndarray, C_f: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, C) of the 11-state model from its 8-state dynamics and force rows."""
    A = np.zeros((N_Z, N_Z))
    A[:N_X, :N_X] = A8
    return zoh(A, np.zeros((N_Z, 1)), dt_s)[0], _output_matrix(C_f)


def _acquisition_gain(Ad: np.ndarray, C: np.ndarray, poles: np.ndarray, dt_s: float) -> np.ndarray:
    """(11, 6) the paper's placement (poles exp(p T)) on the 8 states; bias rows 0."""
    L = np.zeros((N_Z, 6))
    L[:N_X] = np.asarray(control.place(Ad[:N_X, :N_X].T, C[:, :N_X].T, np.exp(poles * dt_s))).T
    return L


def _cruise_gain(Ad: np.ndarray, C: np.ndarray, noise: CruiseNoise, dt_s: float) -> np.ndarray:
    """(11, 6) Kalman gain of the 11-state model for the disturbances of ``noise``."""
    q = np.array([*noise.velocity_m2ps3, *noise.rate_rad2ps3, noise.attitude_rad2ps,
                  noise.attitude_rad2ps, *noise.gyro_bias_rad2ps3])
    r = np.array([*noise.accel_sigma_mps2, *(noise.gyro_sigma_radps,) * 3]) ** 2
    return kalman_gain(Ad, C, np.diag(q), np.diag(r), dt_s)


def _output_matrix(C_f: np.ndarray) -> np.ndarray:
    """(6, 11): specific force (C_f on the 8 states), then gyro = body rate + bias."""
    C = np.zeros((6, N_Z))
    C[:3, :N_X] = C_f
    C[3:, 3:6] = np.eye(3)
    C[3:, N_X:] = np.eye(3)
    return C


def propeller_airspeed_slopes(model: LinearModel, prop: SimplifiedPropeller, motor: MotorParams,
                              torque_offset_nm: float, h_mps: float = 1e-3) -> np.ndarray:
    """(2,) dF/du and dQ/du at the trim voltage, the rotor settled (eq. 7-8 with eq. 22).

    The improved observer computes F and Q from the voltage at its estimated airspeed, so its
    linearisation has these slopes in the u column: F' = F* + dF/du (u - u*).
    """
    t = model.trim
    volts = t.voltage_v - motor.resistance_ohm * motor.kv_radps_per_v * torque_offset_nm

    def force_torque(u: float) -> np.ndarray:
        w = omega_for_voltage(volts, u, prop, motor)
        return np.array([simplified_thrust_n(w, u, prop), simplified_torque_nm(w, u, prop)])

    return (force_torque(t.u_mps + h_mps) - force_torque(t.u_mps - h_mps)) / (2.0 * h_mps)


def design_observer_point(model: LinearModel, poles: tuple[float, ...], noise: CruiseNoise,
                          dt_s: float, prop: SimplifiedPropeller, motor: MotorParams) -> ObserverPoint:
    """Gains and discrete matrices at one trim (paper eq. 26-29, with specific force)."""
    trim = model.trim
    A = np.zeros((N_Z, N_Z))
    A[:N_X, :N_X] = model.A
    pad = np.zeros((N_BIAS, 1))
    B_lin = np.vstack([model.B, np.repeat(pad, 3, axis=1)])
    B_prop = np.vstack([np.column_stack([model.B[:, :2], model.B_prop]), np.repeat(pad, 4, axis=1)])
    C = _output_matrix(model.C_f)
    D_lin = np.vstack([model.D_f, np.zeros((3, 3))])
    D_prop = np.vstack([np.column_stack([model.D_f[:, :2], model.D_prop]), np.zeros((3, 4))])
    # PBH test: the Kalman matrix [C; CA; …; CA^10] is too ill-conditioned for a numerical rank.
    for lam in np.linalg.eigvals(A):
        margin = np.linalg.svd(np.vstack([lam * np.eye(N_Z) - A, C]), compute_uv=False)[-1]
        if margin < 1e-6:
            raise ValueError(f"the IMU output does not observe the mode {lam:.3f} (PBH margin {margin:.1e})")
    Ad, Bd = zoh(A, np.hstack([B_lin, B_prop]), dt_s)
    p_cont = np.array(poles, dtype=float)
    thrust_offset = trim.thrust_n - simplified_thrust_n(trim.omega_radps, trim.u_mps, prop)
    torque_offset = trim.torque_nm - simplified_torque_nm(trim.omega_radps, trim.u_mps, prop)
    # The improved observer's own linearisation: thrust and torque move with airspeed.
    slopes = propeller_airspeed_slopes(model, prop, motor, torque_offset)
    A_prop = model.A + np.outer(model.B_prop @ slopes, np.eye(N_X)[0])
    C_f_prop = model.C_f + np.outer(model.D_prop @ slopes, np.eye(N_X)[0])
    Ad_prop, C_prop = _discrete_pair(A_prop, C_f_prop, dt_s)
    # Rotor time constant of eq. 10-11 and eq. 8 about the trim: J / (dQ_motor/dw + dQ_prop/dw).
    damping = (1.0 / (motor.kv_radps_per_v**2 * motor.resistance_ohm)
               + 2.0 * prop.kq_omega * trim.omega_radps + prop.kq_chi * trim.u_mps)
    x_trim = np.array([trim.u_mps, trim.v_mps, trim.w_mps, 0.0, 0.0, 0.0, trim.phi_rad,
                       trim.theta_rad])
    return ObserverPoint(
        x_trim=x_trim,
        u_trim=np.array([trim.elevator_rad, trim.aileron_rad, trim.thrust_n, trim.torque_nm]),
        f_trim=_trim_specific_force(model), omega_trim_radps=trim.omega_radps,
        Ad=Ad, Bd_lin=Bd[:, :3], Bd_prop=Bd[:, 3:], C=C, D_lin=D_lin, D_prop=D_prop,
        f_wind_trim=model.f_wind_trim, D_w=model.D_w, airspeed_trim_mps=trim.airspeed_mps,
        # f_w = (V/V*)^2 (f_w* + K_w dx): dV^2/dx = 2 (u, v, w) at trim, so K_w = C_w - 2 f_w*
        # (u, v, w)/V*^2 keeps the Jacobian C_w, and the sideslip's v^2 reaches the lift.
        K_w=model.C_w - np.outer(model.f_wind_trim, 2.0 * np.r_[x_trim[:3], np.zeros(5)])
        / trim.airspeed_mps**2,
        # Each observer's gains on its own linearisation; acquisition leaves the biases at 0.
        L=_acquisition_gain(Ad, C, p_cont, dt_s), L_prop=_acquisition_gain(Ad_prop, C_prop, p_cont, dt_s),
        L_cruise_lin=_cruise_gain(Ad, C, noise, dt_s),
        L_cruise_prop=_cruise_gain(Ad_prop, C_prop, noise, dt_s), Ad_prop=Ad_prop, C_prop=C_prop,
        thrust_offset_n=thrust_offset, torque_offset_nm=torque_offset,
        rotor_time_constant_s=motor.rotor_inertia_kgm2 / damping,
        J_kin=_kinematics_jacobian(x_trim), poles_continuous=p_cont, dt_s=dt_s)


def _kinematics_jacobian(x0: np.ndarray, h: float = 1e-6) -> np.ndarray:
    jac = np.zeros((8, 8))
    for i in range(8):
        e = np.zeros(8)
        e[i] = h
        jac[:, i] = (kinematics(x0 + e) - kinematics(x0 - e)) / (2 * h)
    return jac


def _trim_specific_force(model: LinearModel) -> np.ndarray:
    """Specific force in the trimmed flight: lift, drag and thrust balance gravity exactly."""
    t = model.trim
    return np.array([G_MPS2 * math.sin(t.theta_rad), -G_MPS2 * math.cos(t.theta_rad) * math.sin(t.phi_rad),
                     -G_MPS2 * math.cos(t.theta_rad) * math.cos(t.phi_rad)])


