"""The observers at run time: one update per IMU sample (the design: ``observer.model``).

Each update is one matrix product over the state, the inputs, the IMU sample and the
non-linear terms (the extended force, the exact kinematics), with matrices packed at start-up
on a fine airspeed grid from the scheduled model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from aircraft.propulsion import (
    MotorParams, SimplifiedPropeller, omega_for_voltage, simplified_thrust_n, simplified_torque_nm,
)
from observer.model import (
    KINDS, N_BIAS, N_X, N_Z, ObserverPoint, interpolate_point, kinematics, kinematics_list, to_body,
)

GRID_STEP_MPS = 0.05   # airspeed resolution of the run-time schedule


def grid_airspeeds(speeds_mps) -> list[float]:
    """The run-time schedule's airspeeds: from the first schedule airspeed to the last, every
    ``GRID_STEP_MPS`` (the observer's and the law's grids)."""
    lo = float(speeds_mps[0])
    n = max(int(round((float(speeds_mps[-1]) - lo) / GRID_STEP_MPS)) + 1, 1)
    return [lo + i * GRID_STEP_MPS for i in range(n)]


def grid_index(airspeed_mps: float, lo_mps: float, n: int) -> int:
    """Index of the grid airspeed nearest ``airspeed_mps`` on a grid of ``n`` from ``lo_mps``,
    clamped to it; 0 for a non-finite airspeed (a diverged estimate is the caller's to see)."""
    k = (airspeed_mps - lo_mps) / GRID_STEP_MPS
    i = int(round(k)) if math.isfinite(k) else 0
    return min(max(i, 0), n - 1)


class StateEstimate(NamedTuple):
    """The observer's output, absolute values, SI, body axes (velocities air-relative).

    A named tuple: one is made per IMU sample."""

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
        u, v, w, _, _, _, phi, theta = self[:8]
        sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        climb = u * st - (v * sf + w * cf) * ct
        return math.asin(max(-1.0, min(1.0, climb / max(math.sqrt(u * u + v * v + w * w), 1e-3))))


# Beyond these the estimate is no longer an aircraft's state: the observer has diverged.
MAX_AIRSPEED_MPS = 150.0
MAX_RATE_RADPS = 30.0


def divergence(x: Sequence[float]) -> str | None:
    """None while an observer's state ``x`` (u, v, w, p, q, r, phi, theta, ...: a
    :class:`StateEstimate` will do) is an aircraft's; else what has left the envelope (NaN
    fails every comparison, so it counts as out)."""
    u, v, w, p, q, r, phi, theta = x[:8]
    a, o = MAX_AIRSPEED_MPS, MAX_RATE_RADPS
    if (abs(u) < a and abs(v) < a and abs(w) < a and abs(p) < o and abs(q) < o
            and abs(r) < o and abs(phi) < 1e6 and abs(theta) < 1e6):
        return None
    return (f"estimate u, v, w = {[round(c, 1) for c in (u, v, w)]} m/s, "
            f"p, q, r = {[round(c, 1) for c in (p, q, r)]} rad/s")


NAN_ESTIMATE = StateEstimate(*(math.nan,) * N_X, gyro_bias_radps=(math.nan,) * N_BIAS,
                             omega_radps=math.nan, thrust_n=math.nan)
"""What a diverged observer's estimate is logged as."""


@dataclass(frozen=True)
class StepMatrices:
    """One observer update packed into a single product, at one schedule point.

    ((x, b)_{k+1}, h_{k+1}) = M (v, 1) with v = (x, b, u, u_s, accel, gyro, a_seen, a_next,
    kin(x)), all absolute (the trims are folded into the last column): u the inputs for the
    coming period, u_s the propulsion of the period measured, a_seen and a_next the extended
    model's aerodynamic force with the surfaces of the period measured and of the coming one,
    kin(x) the exact kinematics (``kinematics``). M holds Ad, Bd, the gain and what the linear
    force and kinematics they contain must give back: ``step_matrices`` derives it. Its last
    three rows give h_{k+1} = K_w1 (x_{k+1}, 1), the next update's force at the trim surfaces,
    at this point: the next update uses it when it stays at the point (it mostly does).
    """

    M: np.ndarray               # (14, 11 + 2 m - 2 + 6 + 14 + 1)
    K_w1: np.ndarray            # (3, 9) [K_w, f_w* - K_w x*]: f_w = K_w1 (x, 1) at the trim surfaces
    D_w_list: list[list[float]]  # (3, 2)
    surfaces_trim: tuple[float, float]   # dE*, dA*
    airspeed_trim_mps: float
    thrust_offset_n: float
    torque_offset_nm: float
    rotor_gain: float           # 1 - exp(-T / tau_rotor)


def step_matrices(p: ObserverPoint, kind: str, cruise: bool) -> StepMatrices:
    """The packed update of an observer of ``kind`` at point ``p`` (see ``StepMatrices``).

    With L = (L_f, L_g) on the accelerometer and gyro rows, E3 and E8 the embeddings of the
    velocity rows and of the 8 states, P the propulsive columns of the force's D, du_s the
    propulsion of the period measured (improved: the rotor as it is now; baseline: the
    previous thrust command), z = (x - x*, b):
    z+ = Ad z + Bd du + L_f (accel - f* - (a_seen - f_a* + P du_s)) + L_g (gyro - p - b)
         + T E8 (kin(x) - kin* - J_kin dx) + T E3 (a_next - f_a* + P du - C_f dx - D du),
    then written on the absolute x, b and inputs.
    """
    improved = kind == "improved"
    Bd, D = (p.Bd_prop, p.D_prop) if improved else (p.Bd_lin, p.D_lin)
    m = Bd.shape[1]
    L = p.gain(kind, cruise)
    L_f, L_g = L[:, :3], L[:, 3:]
    dt = p.dt_s
    D_force = D[:3]
    P = D_force.copy()
    P[:, :2] = 0.0
    E3 = np.eye(N_Z)[:, :3]
    E8 = np.eye(N_Z)[:, :N_X]
    S = p.C[3:]                                   # gyro = p + b
    J = np.zeros((N_X, N_Z))
    J[:, :N_X] = p.J_kin
    C_f = np.zeros((3, N_Z))
    C_f[:, :N_X] = p.C[:3, :N_X]
    f_aero = to_body(p.x_trim, p.airspeed_trim_mps) @ p.f_wind_trim
    M = np.hstack([
        p.Ad - L_g @ S - dt * E8 @ J - dt * E3 @ C_f,
        Bd + dt * E3 @ (P - D_force),
        -L_f @ P[:, 2:],
        L_f, L_g, -L_f, dt * E3, dt * E8])
    c = L_f @ (f_aero - p.f_trim) - dt * E8 @ kinematics(p.x_trim) - dt * E3 @ f_aero
    # On absolute states and inputs: M (x - x*, b, u - u*) + c + (x*, 0) = M (x, b, u) + c'.
    u_trim = p.u_trim[:m]
    c = (c + np.r_[p.x_trim, np.zeros(N_BIAS)] - M[:, :N_X] @ p.x_trim - M[:, N_Z:N_Z + m] @ u_trim
         - M[:, N_Z + m:N_Z + 2 * m - 2] @ u_trim[2:])
    M1 = np.column_stack([M, c])
    K_w1 = np.hstack([p.K_w, (p.f_wind_trim - p.K_w @ p.x_trim)[:, None]])
    h_next = K_w1[:, :N_X] @ M1[:N_X]
    h_next[:, -1] += K_w1[:, -1]
    motor_tau = p.rotor_time_constant_s
    return StepMatrices(M=np.vstack([M1, h_next]), K_w1=K_w1,
                        D_w_list=p.D_w.tolist(), surfaces_trim=(float(p.u_trim[0]), float(p.u_trim[1])),
                        airspeed_trim_mps=p.airspeed_trim_mps,
                        thrust_offset_n=p.thrust_offset_n, torque_offset_nm=p.torque_offset_nm,
                        rotor_gain=1.0 - math.exp(-dt / motor_tau))


def rotation_rows(u_mps: float, v_mps: float, w_mps: float, airspeed_trim_mps: float
                  ) -> tuple[float, ...]:
    """``observer.model.to_body`` in floats for the run-time update: the non-zero entries of
    (V/V*)^2 R_bw^T row by row (its (y, z) entry is 0)."""
    hyp = max(math.sqrt(u_mps * u_mps + w_mps * w_mps), 1e-6)   # no air-relative speed: no rotation
    speed = math.sqrt(hyp * hyp + v_mps * v_mps)
    ca, sa, cb, sb = u_mps / hyp, w_mps / hyp, hyp / speed, v_mps / speed
    k = speed * speed / (airspeed_trim_mps * airspeed_trim_mps)   # dynamic pressure ratio
    return (k * ca * cb, -k * ca * sb, -k * sa, k * sb, k * cb, k * sa * cb, -k * sa * sb, k * ca)


def _rotate(rot: tuple[float, ...], fx: float, fy: float, fz: float) -> tuple[float, float, float]:
    """(V/V*)^2 R_bw^T f, ``rot`` from ``rotation_rows``: the wind-axis force f into body axes."""
    r0, r1, r2, r3, r4, r5, r6, r7 = rot
    return (r0 * fx + r1 * fy + r2 * fz, r3 * fx + r4 * fy, r5 * fx + r6 * fy + r7 * fz)


class LuenbergerObserver:
    """Runtime observer: one ``update`` per IMU sample, scheduled on its airspeed estimate.

    The first ``acquisition_updates`` updates use the acquisition gain, the rest the cruise
    gain (``cruise_gain=False``: the acquisition gain throughout, the paper's observer).
    """

    def __init__(self, airspeeds_mps: np.ndarray, points: list[ObserverPoint], kind: str,
                 prop: SimplifiedPropeller, motor: MotorParams, dt_s: float,
                 initial_index: int, acquisition_updates: int = 0, cruise_gain: bool = True) -> None:
        if kind not in KINDS:
            raise ValueError(f"observer {kind!r}: one of {', '.join(KINDS)}")
        self.kind = kind
        self._acquiring = max(int(acquisition_updates), 0)
        speeds = np.asarray(airspeeds_mps, dtype=float)
        self._lo = float(speeds[0])
        # The packed update on a fine airspeed grid, both phases, built once (a few ms): the
        # model interpolated between its schedule neighbours, then packed.
        grid = [interpolate_point(speeds, points, sigma) for sigma in grid_airspeeds(speeds)]
        self._grid = {phase: [step_matrices(p, kind, phase and cruise_gain) for p in grid]
                      for phase in (False, True)}
        self._prop = prop
        self._motor = motor
        start = points[initial_index]
        # The state (x, b) as floats; X^0 = trim (paper eq. 32).
        self._zl: list[float] = start.x_trim.tolist() + [0.0] * N_BIAS
        self.omega_radps = float(start.omega_trim_radps)
        self.thrust_n = float(start.u_trim[2])
        self._prev: tuple[float, ...] | None = None
        # h = K_w1 (x, 1) of the last update, for the state list it was computed with, at
        # the grid index it was computed at
        self._h: tuple[list[float], int, list[float]] | None = None

    def _step(self) -> tuple[StepMatrices, int]:
        """The update's matrices at the grid airspeed nearest the estimate, and its index."""
        steps = self._grid[self._acquiring == 0]
        i = grid_index(self._zl[0], self._lo, len(steps))
        return steps[i], i

    def update(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float], command: Any,
               aiding: Any = None) -> StateEstimate:
        """One IMU sample y_k and the inputs u_k the law chose for the coming period: the
        ``command`` of ``controller.wing.law`` (its elevator_rad, aileron_rad, thrust_cmd_n and
        voltage_v). The wing's observers read the IMU alone: ``aiding`` is left unread.

        Predictor form: z_{k+1} = Ad z_k + Bd u_k + L (y_k - h(x_k, u_{k-1})) + T r(x_k, u_k):
        the output h is the extended force model (module docstring) with the surfaces in effect
        when y_k was measured (the previous period's), and r what the exact kinematics and the
        extended force add to the linear dynamics. Returns the estimate for t_{k+1}, which the
        law uses at the next sample.
        """
        s, i = self._step()
        zl = self._zl
        elevator_rad, aileron_rad = command.elevator_rad, command.aileron_rad
        if self.kind == "improved":
            u_air = max(zl[0], 1.0)
            motor = self._motor
            omega_ss = omega_for_voltage(
                command.voltage_v - motor.resistance_ohm * motor.kv_radps_per_v * s.torque_offset_nm,
                u_air, self._prop, motor)
            thrust = simplified_thrust_n(self.omega_radps, u_air, self._prop) + s.thrust_offset_n
            torque = simplified_torque_nm(self.omega_radps, u_air, self._prop) + s.torque_offset_nm
            now = [elevator_rad, aileron_rad, thrust, torque]
            # The rotor follows the applied voltage with its own lag (eq. 10-11 dynamics).
            self.omega_radps += (omega_ss - self.omega_radps) * s.rotor_gain
            self.thrust_n = thrust
        else:
            thrust_cmd_n = command.thrust_cmd_n
            now = [elevator_rad, aileron_rad, thrust_cmd_n]
            self.thrust_n = thrust_cmd_n
        prev = self._prev if self._prev is not None else now
        self._prev = now
        xl = zl[:N_X]
        # The extended model's aerodynamic force (``ObserverPoint.aero_specific_force``), in
        # floats: with the surfaces of the period measured (seen) and of the coming one (ahead).
        cached = self._h
        if cached is not None and cached[0] is zl and cached[1] == i:
            h0, h1, h2 = cached[2]
        else:
            h0, h1, h2 = (s.K_w1 @ np.array([*xl, 1.0])).tolist()
        (de0, da0), (de1, da1), (de2, da2) = s.D_w_list
        e_t, a_t = s.surfaces_trim
        pe, pa, ne, na = prev[0] - e_t, prev[1] - a_t, now[0] - e_t, now[1] - a_t
        rot = rotation_rows(xl[0], xl[1], xl[2], s.airspeed_trim_mps)
        seen = _rotate(rot, h0 + de0 * pe + da0 * pa, h1 + de1 * pe + da1 * pa, h2 + de2 * pe + da2 * pa)
        ahead = _rotate(rot, h0 + de0 * ne + da0 * na, h1 + de1 * ne + da1 * na, h2 + de2 * ne + da2 * na)
        # The propulsion of the period measured: the improved observer's rotor as it is now, the
        # baseline's thrust command of the previous period.
        measured = now[2:] if self.kind == "improved" else prev[2:]
        out = (s.M @ np.array(zl + now + measured + [*accel_mps2, *gyro_radps, *seen, *ahead]
                              + kinematics_list(xl) + [1.0])).tolist()
        self._zl = zl = out[:N_Z]
        self._h = (zl, i, out[N_Z:])
        if self._acquiring:
            self._acquiring -= 1
        return self.estimate()

    @property
    def x(self) -> np.ndarray:
        """(8,) the estimated u, v, w, p, q, r, phi, theta."""
        return np.array(self._zl[:N_X])

    @property
    def bias(self) -> np.ndarray:
        """(3,) the estimated gyro biases."""
        return np.array(self._zl[N_X:])

    def estimate(self) -> StateEstimate:
        z = self._zl
        return StateEstimate(*z[:N_X], tuple(z[N_X:]), self.omega_radps, self.thrust_n)

    def carry_on_from(self, other: LuenbergerObserver) -> None:
        """Continue from another observer's state (the same airframe's, another design or
        kind): its state, rotor, last inputs and what remains of its acquisition, so that a
        ground station's re-design does not restart the estimate."""
        self._zl = list(other._zl)
        self.omega_radps = other.omega_radps
        self.thrust_n = other.thrust_n
        self._prev = None if other._prev is None else list(other._prev)
        if self.kind != other.kind and self._prev is not None:
            # the kinds differ in what they take as propulsion input (rotor thrust and torque,
            # or the thrust command): restart it from this one's own next input
            self._prev = None
        self._h = None
        self._acquiring = other._acquiring
