"""IMU-only Luenberger observers of the wing's state (paper 000 §4), discrete at the IMU rate.

The output is what a real 6-DoF IMU gives: **specific force** (aerodynamic plus propulsive
force over mass, body axes) and body rates, not the paper's (u', v', w', p, q, r) of eq. 26.
The two differ by gravity and the kinematic terms (q w - r v, …): u' = f_x - g sin(theta) -
q w + r v. So the accelerometer rows of C_o are the linearised aerodynamic and propulsive
forces over mass, C_f (no theta or phi column), and D_o holds their direct dependence on the
elevons and on the propeller force; attitude is seen only through the dynamics. Paper 002
§II-C makes the same point for the quadrotor: an accelerometer does not measure gravity.

Two observers share the gain L (pole placement on the discrete pair, poles exp(p_o T)):

* ``baseline`` — eq. 27: the linear model driven by the commanded (dE, dA, F).
* ``improved`` — eq. 29: the propulsion enters through its non-linear model, F and Q of eq. 7-8
  at the rotor speed that the applied voltage gives at the *estimated* airspeed (eq. 22, with a
  first-order rotor lag). The accelerometer's x axis then measures thrust minus drag, and
  thrust depends on airspeed: the propeller is the airspeed probe.

Gyro biases can be estimated as three augmented states (b' = 0, gyro = p + b), given three
bias poles. The default design has none, by measurement: on this airframe the paper's 8-state
observer turns a 0.05 deg/s gyro bias into less than 0.1 deg of attitude error (its DC gain
from the r gyro to phi is 1.6 rad per rad/s), whereas a pole-placed 11-state observer becomes
ill-conditioned (10 rad of phi error per m/s^2 of accelerometer error: the biases are only
weakly observable through the attitude dynamics). ``dc_sensitivity`` prints these gains.

Gravity and the rigid-body kinematics are known exactly, so they are propagated non-linearly
(u' = f_x - g sin(theta) + r v - q w, …, phi' = p + (q sin(phi) + r cos(phi)) tan(theta), …); only
the aerodynamic and propulsive forces and moments use the linearisation. In a 30 deg bank the
linear g phi errs by 4 % of g, enough to tilt phi^ by a degree: the exact terms remove that.
The gain L is that of the linear design.

The matrices are scheduled on airspeed (see ``controller.design``): each schedule point holds
its own trim, discrete model and gain; the observer interpolates between the two neighbours
of its current airspeed estimate.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import control
import numpy as np
from scipy.linalg import expm

from aircraft.propulsion import (
    MotorParams, SimplifiedPropeller, omega_for_voltage, simplified_thrust_n, simplified_torque_nm,
)
from aircraft.trim import LinearModel

log = logging.getLogger(__name__)

N_X = 8
G0 = 9.80665
KINDS = ("baseline", "improved")


@dataclass(frozen=True)
class ObserverPoint:
    """Discrete observer at one trim: z = (x - x*, b), input deviations from the trim inputs."""

    x_trim: np.ndarray        # (8,) absolute trim state (u, v, w, p, q, r, phi, theta)
    u_trim: np.ndarray        # (4,) dE*, dA*, F*, Q*
    f_trim: np.ndarray        # (3,) specific force at trim
    Ad: np.ndarray            # (n, n), n = 8 (+ 3 gyro biases)
    Bd_lin: np.ndarray        # (n, 3): (dE, dA, F with its torque), eq. 27
    Bd_prop: np.ndarray       # (n, 4): (dE, dA, F, Q), eq. 29
    C: np.ndarray             # (6, n)
    D_lin: np.ndarray         # (6, 3)
    D_prop: np.ndarray        # (6, 4)
    L: np.ndarray             # (n, 6)
    thrust_offset_n: float    # plant table minus eq. 7 at trim
    torque_offset_nm: float   # plant table minus eq. 8 at trim
    rotor_time_constant_s: float
    omega_trim_radps: float
    J_kin: np.ndarray         # (8, 8): Jacobian of the kinematic terms at trim (in A already)
    poles_continuous: np.ndarray   # (n,)


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: [[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A, B
    e = expm(big * dt)
    return e[:n, :n], e[:n, n:]


def design_observer_point(model: LinearModel, poles: tuple[float, ...], bias_poles: tuple[float, ...],
                          dt_s: float, prop: SimplifiedPropeller, motor: MotorParams) -> ObserverPoint:
    """Gain and discrete matrices at one trim (paper eq. 26-29, with specific force)."""
    trim = model.trim
    n_bias = len(bias_poles)
    if n_bias not in (0, 3):
        raise ValueError(f"gyro-bias poles: 0 or 3, got {n_bias}")
    n_z = N_X + n_bias
    A = np.zeros((n_z, n_z))
    A[:N_X, :N_X] = model.A
    B_lin = np.vstack([model.B, np.zeros((n_bias, 3))])
    B_prop = np.vstack([np.column_stack([model.B[:, :2], model.B_prop]), np.zeros((n_bias, 4))])
    C = np.zeros((6, n_z))
    C[:3, :N_X] = model.C_f
    C[3:, 3:6] = np.eye(3)
    C[3:, N_X:] = np.eye(3)[:, :n_bias]
    D_lin = np.vstack([model.D_f, np.zeros((3, 3))])
    D_prop = np.vstack([np.column_stack([model.D_f[:, :2], model.D_prop]), np.zeros((3, 4))])
    # PBH test: the Kalman matrix [C; CA; …; CA^10] is too ill-conditioned for a numerical rank.
    for lam in np.linalg.eigvals(A):
        margin = np.linalg.svd(np.vstack([lam * np.eye(n_z) - A, C]), compute_uv=False)[-1]
        if margin < 1e-6:
            raise ValueError(f"the IMU output does not observe the mode {lam:.3f} (PBH margin {margin:.1e})")
    Ad, Bd = zoh(A, np.hstack([B_lin, B_prop]), dt_s)
    p_cont = np.array(list(poles) + list(bias_poles))
    L = np.asarray(control.place(Ad.T, C.T, np.exp(p_cont * dt_s))).T
    thrust_offset = trim.thrust_n - simplified_thrust_n(trim.omega_radps, trim.u_mps, prop)
    torque_offset = trim.torque_nm - simplified_torque_nm(trim.omega_radps, trim.u_mps, prop)
    # Rotor time constant of eq. 10-11 and eq. 8 about the trim: J / (dQ_motor/dw + dQ_prop/dw).
    damping = (1.0 / (motor.kv_radps_per_v**2 * motor.resistance_ohm)
               + 2.0 * prop.kq_omega * trim.omega_radps + prop.kq_chi * trim.u_mps)
    return ObserverPoint(
        x_trim=np.array([trim.u_mps, trim.v_mps, trim.w_mps, 0.0, 0.0, 0.0, trim.phi_rad,
                         trim.theta_rad]),
        u_trim=np.array([trim.elevator_rad, trim.aileron_rad, trim.thrust_n, trim.torque_nm]),
        f_trim=_trim_specific_force(model), omega_trim_radps=trim.omega_radps,
        Ad=Ad, Bd_lin=Bd[:, :3], Bd_prop=Bd[:, 3:], C=C, D_lin=D_lin, D_prop=D_prop, L=L,
        thrust_offset_n=thrust_offset, torque_offset_nm=torque_offset,
        rotor_time_constant_s=motor.rotor_inertia_kgm2 / damping,
        J_kin=_kinematics_jacobian(np.array([trim.u_mps, trim.v_mps, trim.w_mps, 0.0, 0.0, 0.0,
                                             trim.phi_rad, trim.theta_rad])),
        poles_continuous=p_cont)


def kinematics(x: np.ndarray) -> np.ndarray:
    """(8,) the gravity and rigid-body kinematic part of x' (paper eq. 1; the forces and
    moments are left out): rows u, v, w, then zeros for p, q, r, then phi', theta'."""
    u, v, w, p, q, r, phi, theta = x.tolist()
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return np.array([-G0 * st + r * v - q * w, G0 * sf * ct + p * w - r * u,
                     G0 * cf * ct + q * u - p * v, 0.0, 0.0, 0.0,
                     p + (q * sf + r * cf) * st / ct, q * cf - r * sf])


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
    return np.array([G0 * math.sin(t.theta_rad), -G0 * math.cos(t.theta_rad) * math.sin(t.phi_rad),
                     -G0 * math.cos(t.theta_rad) * math.cos(t.phi_rad)])


@dataclass(frozen=True)
class StateEstimate:
    """The observer's output, absolute values, SI, body axes (velocities air-relative)."""

    u_mps: float
    v_mps: float
    w_mps: float
    p_radps: float
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    gyro_bias_radps: tuple[float, float, float]
    omega_radps: float
    thrust_n: float

    @property
    def airspeed_mps(self) -> float:
        return math.sqrt(self.u_mps**2 + self.v_mps**2 + self.w_mps**2)

    @property
    def gamma_rad(self) -> float:
        """Climb slope: asin of the vertical component of the air-relative velocity over its
        magnitude (theta - alpha of eq. 12 when wings are level and there is no sideslip)."""
        sf, cf = math.sin(self.phi_rad), math.cos(self.phi_rad)
        st, ct = math.sin(self.theta_rad), math.cos(self.theta_rad)
        climb = self.u_mps * st - (self.v_mps * sf + self.w_mps * cf) * ct
        return math.asin(max(-1.0, min(1.0, climb / max(self.airspeed_mps, 1e-3))))


class LuenbergerObserver:
    """Runtime observer: one ``update`` per IMU sample, scheduled on its airspeed estimate."""

    def __init__(self, airspeeds_mps: np.ndarray, points: list[ObserverPoint], kind: str,
                 prop: SimplifiedPropeller, motor: MotorParams, dt_s: float,
                 initial_index: int) -> None:
        if kind not in KINDS:
            raise ValueError(f"observer {kind!r}: one of {', '.join(KINDS)}")
        self.kind = kind
        self._speeds = np.asarray(airspeeds_mps, dtype=float)
        self._lo, self._hi = float(self._speeds[0]), float(self._speeds[-1])
        self._points = points
        self._prop = prop
        self._motor = motor
        self._dt = dt_s
        self._sigma = math.nan
        self._cur: ObserverPoint | None = None
        start = points[initial_index]
        self.x = start.x_trim.copy()        # absolute state estimate (paper eq. 32: X^0 = trim)
        self.bias = np.zeros(start.Ad.shape[0] - N_X)
        self.omega_radps = float(start.omega_trim_radps)
        self.thrust_n = float(start.u_trim[2])
        self._prev: np.ndarray | None = None

    def point(self) -> ObserverPoint:
        """The observer matrices interpolated at the current airspeed estimate."""
        sigma = min(max(float(self.x[0]), self._lo), self._hi)
        if self._cur is not None and abs(sigma - self._sigma) < 0.05:
            return self._cur
        self._sigma = sigma
        p = interpolate_point(self._speeds, self._points, sigma)
        self._cur = p
        # z_{k+1} = (Ad - L C) z + Bd u_k + L y - L D u_{k-1}: one product with [z, u_k, y, u_{k-1}].
        if self.kind == "improved":
            Bd, D = p.Bd_prop, p.D_prop
        else:
            Bd, D = p.Bd_lin, p.D_lin
        self._M = np.hstack([p.Ad - p.L @ p.C, Bd, p.L, -p.L @ D])
        self._u_trim = p.u_trim[:Bd.shape[1]]
        self._kin_trim = kinematics(p.x_trim)
        self._rotor_gain = 1.0 - math.exp(-self._dt / p.rotor_time_constant_s)
        return p

    def update(self, accel_mps2: np.ndarray, gyro_radps: np.ndarray, elevator_rad: float,
               aileron_rad: float, thrust_cmd_n: float, voltage_v: float) -> StateEstimate:
        """One IMU sample y_k and the inputs u_k the law chose for the coming period.

        Predictor form: z_{k+1} = Ad z_k + Bd u_k + L (y_k - C z_k - D u_{k-1}); the direct
        term uses the inputs in effect when y_k was measured (the previous period's).
        Returns the estimate for t_{k+1}, which the law uses at the next sample.
        """
        p = self.point()
        n_z = p.Ad.shape[0]
        if self.kind == "improved":
            u_air = max(float(self.x[0]), 1.0)
            motor = self._motor
            omega_ss = omega_for_voltage(
                voltage_v - motor.resistance_ohm * motor.kv_radps_per_v * p.torque_offset_nm,
                u_air, self._prop, motor)
            thrust = simplified_thrust_n(self.omega_radps, u_air, self._prop) + p.thrust_offset_n
            torque = simplified_torque_nm(self.omega_radps, u_air, self._prop) + p.torque_offset_nm
            now = (elevator_rad, aileron_rad, thrust, torque)
            prev = self._prev if self._prev is not None else now
            prev = (prev[0], prev[1], thrust, torque)  # F, Q: the rotor as it is now
            # The rotor follows the applied voltage with its own lag (eq. 10-11 dynamics).
            self.omega_radps += (omega_ss - self.omega_radps) * self._rotor_gain
            self.thrust_n = thrust
        else:
            now = (elevator_rad, aileron_rad, thrust_cmd_n)
            prev = self._prev if self._prev is not None else now
            self.thrust_n = thrust_cmd_n
        m = len(now)
        w = np.empty(n_z + 2 * m + 6)
        w[:N_X] = self.x - p.x_trim
        w[N_X:n_z] = self.bias
        w[n_z:n_z + m] = now
        w[n_z:n_z + m] -= self._u_trim
        w[n_z + m:n_z + m + 3] = accel_mps2
        w[n_z + m:n_z + m + 3] -= p.f_trim
        w[n_z + m + 3:n_z + m + 6] = gyro_radps
        w[n_z + m + 6:] = prev
        w[n_z + m + 6:] -= self._u_trim
        z = self._M @ w
        self._prev = now
        residual = kinematics(self.x) - self._kin_trim - p.J_kin @ w[:N_X]
        self.x = p.x_trim + z[:N_X] + self._dt * residual
        self.bias = z[N_X:]
        return self.estimate()

    def estimate(self) -> StateEstimate:
        x = self.x.tolist()
        return StateEstimate(u_mps=x[0], v_mps=x[1], w_mps=x[2], p_radps=x[3], q_radps=x[4],
                             r_radps=x[5], phi_rad=x[6], theta_rad=x[7],
                             gyro_bias_radps=tuple(self.bias) if len(self.bias) else (0.0, 0.0, 0.0),
                             omega_radps=self.omega_radps, thrust_n=self.thrust_n)


def interpolate_point(speeds: np.ndarray, points: list[ObserverPoint], sigma: float) -> ObserverPoint:
    """Linear interpolation of every matrix between the two schedule points around ``sigma``."""
    if len(points) == 1:
        return points[0]
    i = int(np.clip(np.searchsorted(speeds, sigma) - 1, 0, len(points) - 2))
    w = (sigma - speeds[i]) / (speeds[i + 1] - speeds[i])
    a, b = points[i], points[i + 1]
    mix = {name: (1.0 - w) * getattr(a, name) + w * getattr(b, name)
           for name in ObserverPoint.__dataclass_fields__}
    return ObserverPoint(**mix)


def dc_sensitivity(point: ObserverPoint) -> np.ndarray:
    """(n, 6): steady estimation error per unit constant error on each IMU output.

    The fixed point of e_{k+1} = (Ad - L C) e_k + L d: (I - Ad + L C)^-1 L.
    """
    n = point.Ad.shape[0]
    return np.linalg.solve(np.eye(n) - point.Ad + point.L @ point.C, point.L)
