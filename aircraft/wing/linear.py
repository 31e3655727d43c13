"""The wing's operating points and linear model as data (paper 000 sections 2 and 3.3).

Plain numpy, no simulator: the trim and the linear model are computed from JSBSim by
``aircraft.wing.trim`` at design time and read back by the flight node from its design artefact.
x = (u, v, w, p, q, r, phi, theta) (paper eq. 2), U = (dE, dA, F) (paper eq. 15).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

TRIM_AIRSPEED_MPS = 15.0
"""The operating point the wing's design and flights are at unless another is asked (paper
000's 10 m/s is below the airspeed the elevons can trim at, docs/design.md)."""
START_ALTITUDE_M = 100.0
"""Height above the field the wing's flights start at unless their scenario says."""

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta")
INPUT_NAMES = ("elevator", "aileron", "thrust")
LONGITUDINAL_STATES = (0, 2, 4, 7)   # u, w, q, theta
LATERAL_STATES = (1, 3, 5, 6)        # v, p, r, phi


@dataclass(frozen=True)
class FlightCondition:
    """A full state to start from: body air-relative velocity, body rates, attitude, controls."""

    u_mps: float
    v_mps: float
    w_mps: float
    p_radps: float
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    altitude_m: float
    elevator_rad: float
    aileron_rad: float
    thrust_n: float
    torque_nm: float
    omega_radps: float = 0.0
    voltage_v: float = 0.0


@dataclass(frozen=True)
class TrimPoint:
    """Steady, level, straight flight (paper 000 section 5: the linearisation point)."""

    airspeed_mps: float
    altitude_m: float
    alpha_rad: float
    beta_rad: float
    phi_rad: float
    theta_rad: float
    elevator_rad: float
    aileron_rad: float
    thrust_n: float
    torque_nm: float
    omega_radps: float
    voltage_v: float
    u_mps: float
    v_mps: float
    w_mps: float
    cl_max: float
    alpha_stall_rad: float
    stall_speed_mps: float

    def condition(self) -> FlightCondition:
        return FlightCondition(
            u_mps=self.u_mps, v_mps=self.v_mps, w_mps=self.w_mps, p_radps=0.0, q_radps=0.0,
            r_radps=0.0, phi_rad=self.phi_rad, theta_rad=self.theta_rad, psi_rad=0.0,
            altitude_m=self.altitude_m, elevator_rad=self.elevator_rad,
            aileron_rad=self.aileron_rad, thrust_n=self.thrust_n, torque_nm=self.torque_nm,
            omega_radps=self.omega_radps, voltage_v=self.voltage_v)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class LinearModel:
    """x' = A x + B u, specific force f = C_f x + D_f u, deviations from ``trim``.

    x = (u, v, w, p, q, r, phi, theta) (paper eq. 2), u = (dE, dA, F) (paper eq. 15). The F
    column carries the reaction torque a_Q/F F with it (paper eq. 9). ``B_prop`` and ``D_prop``
    split the propulsion into a pure force F and a pure torque Q, the (B_o, E) of paper eq. 29.
    """

    trim: TrimPoint
    A: np.ndarray       # (8, 8)
    B: np.ndarray       # (8, 3)
    C_f: np.ndarray     # (3, 8)
    D_f: np.ndarray     # (3, 3)
    B_prop: np.ndarray  # (8, 2): columns d x'/dF (N), d x'/dQ (N.m)
    D_prop: np.ndarray  # (3, 2): columns d f/dF, d f/dQ
    a_q_per_f_m: float  # dQ/dF of the propeller at trim (paper eq. 9), N.m per N
    # The aerodynamic specific force in wind axes (drag, side force, lift with their signs:
    # x along the air-relative velocity), f_w = f_w* + C_w x + D_w (dE, dA): the same
    # linearisation as C_f, but of the force before its rotation into body axes.
    f_wind_trim: np.ndarray   # (3,)
    C_w: np.ndarray           # (3, 8)
    D_w: np.ndarray           # (3, 2)

    @property
    def C_imu(self) -> np.ndarray:
        """(6, 8): a real IMU's output, specific force then body rates."""
        gyro = np.zeros((3, 8))
        gyro[0, 3] = gyro[1, 4] = gyro[2, 5] = 1.0
        return np.vstack([self.C_f, gyro])

    @property
    def D_imu(self) -> np.ndarray:
        """(6, 3)."""
        return np.vstack([self.D_f, np.zeros((3, 3))])


def body_to_wind(u_mps: float, v_mps: float, w_mps: float) -> np.ndarray:
    """(3, 3) rotation from body to wind axes for the air-relative velocity (u, v, w):
    R_w(beta) R_s(alpha), alpha = atan2(w, u), beta = asin(v / V)."""
    ca_den = math.hypot(u_mps, w_mps)
    speed = math.sqrt(u_mps * u_mps + v_mps * v_mps + w_mps * w_mps)
    if speed < 1e-9:
        return np.eye(3)
    ca, sa = (u_mps / ca_den, w_mps / ca_den) if ca_den > 0.0 else (1.0, 0.0)
    cb, sb = ca_den / speed, v_mps / speed
    return np.array([[ca * cb, sb, sa * cb],
                     [-ca * sb, cb, -sa * sb],
                     [-sa, 0.0, ca]])
