"""Design of the quadrotor's estimators (design time: SciPy): the position filter's steady-state
Kalman gains and paper 002's rotor-drag observer, discretised at the IMU period, for the
run-time objects of ``observer.quad``."""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from common.discrete import zoh
from common.units import G_MPS2
from observer.quad import (
    SETTLING_2PCT, PositionFilterGains, PositionFilterNoise, PositionSource, RotorDragObserverGains,
    rotor_drag_observer_matrices,
)


def _axis_model(dt_s: float, noise: PositionFilterNoise) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of one IMU period for (p, v, b): the exact discretisation of the model."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    Qc = np.diag([0.0, noise.accel_psd_m2ps3, noise.bias_psd_m2ps5])
    n = 3
    # Van Loan: Q = int e^{A s} Qc e^{A^T s} ds
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n], big[:n, n:], big[n:, n:] = -A, Qc, A.T
    e = expm(big * dt_s)
    F = e[n:, n:].T
    return F, F @ e[:n, n:]


def design_position_filter(source: PositionSource, imu_rate_hz: float = 250.0,
                           noise: PositionFilterNoise = PositionFilterNoise()) -> PositionFilterGains:
    """Steady-state Kalman gain per axis for a source sampled every round(imu / source rate)
    IMU periods: the discrete Riccati equation of the model over one measurement period."""
    dt = 1.0 / imu_rate_hz
    n_steps = max(int(round(imu_rate_hz / source.rate_hz)), 1)
    F, Q = _axis_model(dt, noise)
    FN, QN = np.eye(3), np.zeros((3, 3))
    for _ in range(n_steps):
        FN, QN = F @ FN, F @ QN @ F.T + Q
    gains, covs, poles = [], [], []
    for axis in range(3):
        if source.velocity_sigma_mps is None:
            H = np.array([[1.0, 0.0, 0.0]])
            R = np.array([[source.position_sigma_m[axis] ** 2]])
        else:
            H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
            R = np.diag([source.position_sigma_m[axis] ** 2, source.velocity_sigma_mps[axis] ** 2])
        P = solve_discrete_are(FN.T, H.T, QN, R)
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        gains.append(K)
        covs.append(P)
        z = np.linalg.eigvals((np.eye(3) - K @ H) @ FN).astype(complex)
        poles.append(np.log(z) * source.rate_hz)
    return PositionFilterGains(source=source, imu_dt_s=dt, gains=tuple(gains),   # type: ignore[arg-type]
                               prior_covariances=tuple(covs),   # type: ignore[arg-type]
                               error_poles_per_s=tuple(poles))   # type: ignore[arg-type]


def design_rotor_drag_observer(f1_per_s: float, settling_s: float, gravity_mps2: float = G_MPS2,
                               dt_s: float = 0.004) -> RotorDragObserverGains:
    """l1, l2 for a double error pole p = 5.83 / settling_s (paper 002's design #1 and #2:
    settling about 48 s), and the observer discretised exactly at the IMU period ``dt_s``."""
    if not (math.isfinite(f1_per_s) and f1_per_s > 0.0):
        raise ValueError(f"f1 = {f1_per_s!r}: the rotor-drag observer needs f1 > 0")
    if not (math.isfinite(settling_s) and settling_s > 0.0):
        raise ValueError(f"observer settling time {settling_s!r} s: must be > 0")
    p = SETTLING_2PCT / settling_s
    l1, l2 = 1.0 - 2.0 * p / f1_per_s, p * p / (gravity_mps2 * f1_per_s)
    Ad, Bd = zoh(*rotor_drag_observer_matrices(f1_per_s, gravity_mps2, l1, l2), dt_s)
    return RotorDragObserverGains(f1_per_s=f1_per_s, l1=l1, l2_rad_per_m=l2, pole_per_s=p,
                                  gravity_mps2=gravity_mps2, dt_s=dt_s, Ad=Ad, Bd=Bd)


