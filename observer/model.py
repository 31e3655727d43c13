"""IMU-only Luenberger observers of the wing's state (paper 000 §4): their model and gains.

The output is what a real 6-DoF IMU gives: **specific force** (aerodynamic plus propulsive
force over mass, body axes) and body rates, not the paper's (u', v', w', p, q, r) of eq. 26.
The two differ by gravity and the kinematic terms (q w - r v, …): u' = f_x - g sin(theta) -
q w + r v. So the accelerometer rows of C_o are the linearised aerodynamic and propulsive
forces over mass, C_f (no theta or phi column), and D_o holds their direct dependence on the
elevons and on the propeller force; attitude is seen only through the dynamics. Paper 002
§II-C makes the same point for the quadrotor: an accelerometer does not measure gravity.

Two observers, one structure:

* ``baseline`` — eq. 27: the linear model driven by the commanded (dE, dA, F).
* ``improved`` — eq. 29: the propulsion enters through its non-linear model, F and Q of eq. 7-8
  at the rotor speed that the applied voltage gives at the *estimated* airspeed (eq. 22, with a
  first-order rotor lag). The accelerometer's x axis then measures thrust minus drag, and
  thrust depends on airspeed: the propeller is the airspeed probe.

The state is the paper's eight, plus three gyro biases (b' = 0, gyro = p + b). The gain has
two phases:

* **acquisition** (the first ``acquisition_s``, while the controller holds the trim commands):
  the paper's pole placement on the 8-state pair (poles exp(p_o T), eq. 48), biases held at 0.
  It converges from X^0 = trim in about a second (paper: under 1 s).
* **cruise**: the steady-state Kalman gain of the 11-state model with a disturbance model of
  turbulence. The paper's fast gain cannot fly in turbulence (measured: it diverges within
  seconds in JSBSim's light Dryden turbulence). With no ground reference, the derivative of an
  along-track gust and a pitch error give the accelerometer the same signal (u' = f_x - g
  theta), so a gain that corrects attitude within a second turns every gust into a degree of
  theta; and rotational gusts make the still-air moment model disagree with the gyros, which
  the pole-placed gain, weighting the model, turns into rate errors of 0.1-0.2 rad/s. The
  Kalman gain, from gust accelerations on the velocity rows, moment disturbances on the rate
  rows and the force model's error on the accelerometer, follows the gyros for the rates,
  corrects attitude over tens of seconds and estimates the gyro biases (which a pole-placed
  11-state gain cannot: they are weakly observable and the placement is ill-conditioned).
  The improved observer's cruise gain is designed on its own linearisation, in which thrust
  depends on airspeed (dF/du at fixed voltage, -0.17 N per m/s at 15 m/s, more than the drag's
  own slope): ignoring it mis-scales the airspeed correction.

Gravity and the rigid-body kinematics are known exactly, so they are propagated non-linearly
(u' = f_x - g sin(theta) + r v - q w, …, phi' = p + (q sin(phi) + r cos(phi)) tan(theta), …). In
a 30 deg bank the linear g phi errs by 4 % of g, enough to tilt phi^ by a degree.

The aerodynamic force is an extended model too (the issue's "propagate the observer with the
non-linear aerodynamics"), in both the output and the dynamics: its linearisation is taken in
wind axes, scaled by the dynamic pressure and rotated into body axes with the estimated alpha
and beta, f = (V/V*)^2 R(alpha, beta)^T (f_w* + K_w dx + D_w du) + thrust/m. Its Jacobian at
trim is C_f, so the gains are those of the linear design; what it adds is measured: the lift
tilts forward with alpha, and a body-axis linearisation misses 0.9 m/s^2 of f_x at 5 deg off
trim, which the airspeed probe (5 m/s of u per m/s^2) turned into a -5 m/s error of u^ in a
push-over and the law into a dive; and a 14 deg sideslip raises the lift by (V/V*)^2, 0.6
m/s^2 of f_z. The moments stay linear.

Both observers are discrete at the IMU rate, by the exact zero-order-hold discretisation
(``zoh``). The matrices are scheduled on airspeed (see ``controller.design``): each schedule
point holds its own trim, discrete model and gains; the run-time observer
(``observer.luenberger``) interpolates them between neighbours on a 0.05 m/s grid at start-up
and takes the grid point nearest its airspeed estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from scipy.linalg import expm, solve_discrete_are

from aircraft.propulsion import (
    MotorParams, SimplifiedPropeller, omega_for_voltage, simplified_thrust_n, simplified_torque_nm,
)
from aircraft.trim import LinearModel, body_to_wind

N_X = 8
N_BIAS = 3
N_Z = N_X + N_BIAS
G0 = 9.80665
KINDS = ("baseline", "improved")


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


@dataclass(frozen=True)
class ObserverPoint:
    """Discrete observer at one trim: z = (x - x*, b), input deviations from the trim inputs."""

    x_trim: np.ndarray        # (8,) absolute trim state (u, v, w, p, q, r, phi, theta)
    u_trim: np.ndarray        # (4,) dE*, dA*, F*, Q*
    f_trim: np.ndarray        # (3,) specific force at trim
    Ad: np.ndarray            # (11, 11): 8 states + 3 gyro biases
    Bd_lin: np.ndarray        # (11, 3): (dE, dA, F with its torque), eq. 27
    Bd_prop: np.ndarray       # (11, 4): (dE, dA, F, Q), eq. 29
    C: np.ndarray             # (6, 11)
    D_lin: np.ndarray         # (6, 3)
    D_prop: np.ndarray        # (6, 4)
    f_wind_trim: np.ndarray   # (3,) aerodynamic specific force at trim, wind axes
    K_w: np.ndarray           # (3, 8) linearisation of f_w V*^2 / V^2 (the force per dynamic pressure)
    D_w: np.ndarray           # (3, 2) dependence of f_w on (dE, dA)
    airspeed_trim_mps: float
    L: np.ndarray             # (11, 6) acquisition gain of the baseline (paper's poles; bias rows 0)
    L_prop: np.ndarray        # (11, 6) acquisition gain of the improved observer
    L_cruise_lin: np.ndarray  # (11, 6) cruise gain of the baseline observer
    L_cruise_prop: np.ndarray  # (11, 6) cruise gain of the improved observer
    thrust_offset_n: float    # plant table minus eq. 7 at trim
    torque_offset_nm: float   # plant table minus eq. 8 at trim
    rotor_time_constant_s: float
    omega_trim_radps: float
    J_kin: np.ndarray         # (8, 8): Jacobian of the kinematic terms at trim (in A already)
    poles_continuous: np.ndarray   # (8,) acquisition poles (1/s)
    dt_s: float                    # IMU sample period
    # The improved observer's own linearisation (thrust moving with airspeed), for its gains.
    Ad_prop: np.ndarray       # (11, 11)
    C_prop: np.ndarray        # (6, 11)

    def aero_specific_force(self, x: np.ndarray, surfaces_rad: np.ndarray) -> np.ndarray:
        """(3,) the extended model's aerodynamic specific force, body axes, at the absolute
        state ``x`` (8,) and elevator and aileron ``surfaces_rad`` (2,)."""
        return to_body(x, self.airspeed_trim_mps) @ (
            self.f_wind_trim + self.K_w @ (x - self.x_trim) + self.D_w @ (surfaces_rad - self.u_trim[:2]))

    def gain(self, kind: str, cruise: bool) -> np.ndarray:
        """The gain an observer of ``kind`` uses in the acquisition or the cruise phase."""
        if kind == "improved":
            return self.L_cruise_prop if cruise else self.L_prop
        return self.L_cruise_lin if cruise else self.L

    def error_dynamics(self, kind: str, cruise: bool) -> np.ndarray:
        """Ad - L C of the observer's linearisation: the 11 states in cruise, the 8 the
        acquisition gain corrects otherwise (it holds the biases)."""
        Ad, C = (self.Ad_prop, self.C_prop) if kind == "improved" else (self.Ad, self.C)
        n = N_Z if cruise else N_X
        return Ad[:n, :n] - self.gain(kind, cruise)[:n] @ C[:, :n]

    def poles(self, kind: str, cruise: bool) -> np.ndarray:
        """Continuous-equivalent poles ln(z)/T of the error dynamics (1/s)."""
        z = np.linalg.eigvals(self.error_dynamics(kind, cruise)).astype(complex)
        return np.log(z) / self.dt_s


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: [[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A, B
    e = expm(big * dt)
    return e[:n, :n], e[:n, n:]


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


def to_body(x: np.ndarray, airspeed_trim_mps: float) -> np.ndarray:
    """(3, 3) wind-to-body rotation of the estimate's air-relative velocity, times the ratio
    of its dynamic pressure to the trim's, (V / V*)^2."""
    u, v, w = float(x[0]), float(x[1]), float(x[2])
    return body_to_wind(u, v, w).T * ((u * u + v * v + w * w) / airspeed_trim_mps**2)


def kinematics(x: np.ndarray) -> np.ndarray:
    """(8,) the gravity and rigid-body kinematic part of x' (paper eq. 1; the forces and
    moments are left out): rows u, v, w, then zeros for p, q, r, then phi', theta'."""
    return np.array(kinematics_list(x.tolist()))


def kinematics_list(x: list[float]) -> list[float]:
    """``kinematics`` on and to plain floats (the run-time update's form)."""
    u, v, w, p, q, r, phi, theta = x
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return [-G0 * st + r * v - q * w, G0 * sf * ct + p * w - r * u,
            G0 * cf * ct + q * u - p * v, 0.0, 0.0, 0.0,
            p + (q * sf + r * cf) * st / ct, q * cf - r * sf]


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


def dc_sensitivity(point: ObserverPoint, kind: str = "improved", cruise: bool = True) -> np.ndarray:
    """(n, 6): steady estimation error per unit constant error on each IMU output.

    The fixed point of e_{k+1} = (Ad - L C) e_k + L d: (I - Ad + L C)^-1 L, over the states
    the gain corrects (``ObserverPoint.error_dynamics``).
    """
    closed = point.error_dynamics(kind, cruise)
    n = closed.shape[0]
    return np.linalg.solve(np.eye(n) - closed, point.gain(kind, cruise)[:n])
