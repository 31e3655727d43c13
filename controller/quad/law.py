"""The quadrotor's laws at run time: one command per IMU sample, state held in floats.

* :class:`Mixer` — (total thrust, roll, pitch and yaw moments) to the four rotors in PX4's
  quad-X channel order, through the inverse allocation, the saturations (the moments kept
  before the total thrust, yaw given up first), thrust -> rotor speed (T = b w^2) -> the
  steady motor voltage (V = w/Kv + R (I0 + Kv k w^2)) -> duty = V / V_batt, V_batt the battery
  voltage the node measures.
* :class:`AxisLoop` — one attitude axis of ``controller.quad.design.AxisDesign``: the
  reference model, the law's model of the rotors, the integrator, the same equations as
  ``synthesis.axis_law_command`` / ``axis_law_next`` in floats.
* :class:`PositionCascadeLaw` — paper 001: the altitude PD with its thrust limits (section 3.5)
  and table 4.1's position PDs through roll and pitch, in 3-D (the horizontal errors in the
  heading frame, a yaw hold), on the digital attitude loops; its attitude entry
  (:class:`AttitudeReference`: roll, pitch, a heading or a heading rate, the collective thrust
  or a climb rate) flies the same loops without the position PDs (a multicopter's Stabilized,
  Altitude and offboard attitude setpoints).
* :class:`VelocityLaw` — paper 002: the traditional angle controller-observer (eq. 32-33) or
  the revisited one (section IV-D, designs #1 and #2) for the horizontal velocity, from the
  accelerometer through the rotor drag; the altitude and yaw as in the cascade.
* :class:`QuadFlightLaw` — either of them as the flight controller's law
  (``controller.flight_controller``): the motors off on the ground, a take-off on the first
  reference in the air, a landing that cuts the motors once it has touched down.

A law's ``command(est, ref, battery_v)`` computes the command of the coming period and keeps
what its states need to move on; ``advance_and_command`` first moves its states over the period
of the last command computed (the one flown), then computes the next. A non-finite input is
rejected and the last command held (``MotorCommand.held``); before any valid command the held
command is 0 V on all four (the failsafe).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

from controller.quad.design import AxisDesign, QuadDesign
from controller.quad.model import N_ROTORS, QuadModelParams, allocation_matrix, mixer_matrix
from observer.quad import DragEstimate, QuadEstimate, TiltEstimate, wrap_pi


def _finite(*values: float) -> bool:
    for v in values:
        if not math.isfinite(v):
            return False
    return True


class MotorCommand(NamedTuple):
    """What goes to the four motors, and what the law made of its wishes. Its first four items
    are the actuators in channel order: the duties V_i / V_batt (``actuators``)."""

    duty_1: float
    duty_2: float
    duty_3: float
    duty_4: float
    voltage_v: tuple[float, float, float, float]     # the motor voltages asked (duty x V_batt)
    omega_radps: tuple[float, float, float, float]   # the steady speeds those voltages give
    thrust_n: tuple[float, float, float, float]      # b omega^2
    collective_n: float                              # the total thrust applied
    moment_nm: tuple[float, float, float]            # (L, M, N_aero) applied
    saturated: bool                                  # a rotor at 0 or full, or the altitude PD limited
    held: bool                                       # an input was not finite: the last command again
    altitude_force_n: float = 0.0                    # paper 001's u (thrust about the weight), limited
    altitude_saturation: int = 0                     # +1 at the motors' limit, -1 at free fall, 0 inside
    phi_ref_rad: float = math.nan                    # the tilt the outer loop asked (NaN: rates asked)
    theta_ref_rad: float = math.nan

    @property
    def actuators(self) -> tuple[float, float, float, float]:
        return self[:4]

    @property
    def duty(self) -> tuple[float, float, float, float]:
        return self[:4]


BATTERY_FILTER_S = 0.5
"""Time constant of the law's estimate of the battery's open-circuit voltage."""

MOTORS_OFF = MotorCommand(0.0, 0.0, 0.0, 0.0, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4,   # type: ignore[arg-type]
                          0.0, (0.0,) * 3, False, False)
"""The motors stopped (on the ground, or the failsafe)."""
ZERO_COMMAND = MOTORS_OFF._replace(held=True)
"""What a law holds before its first valid command."""


class Mixer:
    """Allocation, saturation and the motor inversion (module docstring)."""

    def __init__(self, params: QuadModelParams) -> None:
        self.params = params
        mix = mixer_matrix(params)
        self._mix = mix.tolist()                     # rotor thrusts from (T, L, M, N)
        self._alloc = allocation_matrix(params).tolist()

    def rotor_thrust_limit_n(self, open_circuit_v: float) -> float:
        """b omega_max^2 of one rotor, all four at full duty on this battery."""
        return self.params.max_total_thrust_n(open_circuit_v) / N_ROTORS

    def allocate(self, collective_n: float, moment_nm: tuple[float, float, float],
                 thrust_max_n: float) -> tuple[list[float], bool]:
        """Rotor thrusts in [0, thrust_max_n] for the wishes: the moments kept and the total
        thrust moved when it cannot be kept; when the moment spread itself does not fit, the yaw
        moment reduced first, then roll and pitch scaled together. (thrusts, saturated)."""
        mix = self._mix
        L, M, N = moment_nm
        c = 0.25 * collective_n
        rp = [mix[i][1] * L + mix[i][2] * M for i in range(N_ROTORS)]
        yw = [mix[i][3] * N for i in range(N_ROTORS)]
        t = [c + rp[i] + yw[i] for i in range(N_ROTORS)]
        if min(t) >= 0.0 and max(t) <= thrust_max_n:
            return t, False

        def spread(alpha: float, scale: float = 1.0) -> float:
            d = [scale * rp[i] + alpha * yw[i] for i in range(N_ROTORS)]
            return max(d) - min(d)

        alpha, scale = 1.0, 1.0
        if spread(1.0) > thrust_max_n:
            if spread(0.0) > thrust_max_n:
                alpha = 0.0
                scale = thrust_max_n / spread(0.0)
            else:
                lo, hi = 0.0, 1.0
                for _ in range(20):
                    mid = 0.5 * (lo + hi)
                    if spread(mid) <= thrust_max_n:
                        lo = mid
                    else:
                        hi = mid
                alpha = lo
        d = [scale * rp[i] + alpha * yw[i] for i in range(N_ROTORS)]
        c = min(max(c, -min(d)), thrust_max_n - max(d))
        return [min(max(c + d[i], 0.0), thrust_max_n) for i in range(N_ROTORS)], True

    def command(self, collective_n: float, moment_nm: tuple[float, float, float], open_circuit_v: float,
                terminal_v: float) -> MotorCommand:
        """The four motors' duties for the wishes, on a battery of (estimated) open-circuit
        voltage ``open_circuit_v`` whose terminal voltage the node measures as ``terminal_v``."""
        p = self.params
        thrusts, sat = self.allocate(collective_n, moment_nm, self.rotor_thrust_limit_n(open_circuit_v))
        omegas = [p.omega_for_thrust_radps(t) for t in thrusts]
        volts = [p.steady_voltage_v(w) for w in omegas]
        d0, d1, d2, d3 = [min(max(v / terminal_v, 0.0), 1.0) for v in volts]
        t0, t1, t2, t3 = thrusts
        applied = [r[0] * t0 + r[1] * t1 + r[2] * t2 + r[3] * t3 for r in self._alloc]
        return MotorCommand(d0, d1, d2, d3,
                            (d0 * terminal_v, d1 * terminal_v, d2 * terminal_v, d3 * terminal_v),
                            tuple(omegas), tuple(thrusts),   # type: ignore[arg-type]
                            applied[0], (applied[1], applied[2], applied[3]),
                            sat or max(d0, d1, d2, d3) >= 1.0, False)

    def battery_current_a(self, command: MotorCommand) -> float:
        """sum duty_i i_i: the battery current the command draws in steady state."""
        return sum(d * self.params.steady_current_a(w) for d, w in zip(command.duty, command.omega_radps))


class AxisLoop:
    """One attitude axis at run time (see ``controller.quad.design.AxisDesign``).

    Held relative to the reference angle: ``command(angle_err, rate, rate_ref, ref_change)``
    with angle_err = angle - angle_ref and ref_change = angle_ref - the last one (the reference
    model's angle is moved with it) gives the command and what ``advance`` needs; ``advance``
    with that and the command actually applied moves the states on a sample."""

    def __init__(self, axis: AxisDesign) -> None:
        self.axis = axis
        Aa, Ba = axis.augmented()
        self._Aa = Aa.tolist()
        self._Ba = Ba.ravel().tolist()
        self._K = axis.K.tolist()
        self._Ke = axis.K_e.tolist()
        self._n = axis.n_aug
        self._a, self._b = axis.motor_decay, axis.motor_input
        self._delay = axis.delay_samples
        self._integral = axis.integral
        self._dt = axis.dt_s
        self.reset()

    def reset(self) -> None:
        self._xm: list[float] | None = None     # the reference model, relative to the reference angle
        self._omega = 0.0                       # the law's model of the rotors' combination
        self._u_prev = 0.0
        self._iota = 0.0

    @property
    def state(self) -> list[float]:
        """(xi_m, omega^ [, u_prev] [, iota]) as ``synthesis.axis_law_command`` takes it."""
        xm = self._xm if self._xm is not None else [0.0] * self._n
        out = list(xm) + [self._omega] + ([self._u_prev] if self._delay else [])
        return out + ([self._iota] if self._integral else [])

    def command(self, angle_err: float, rate: float, rate_ref: float = 0.0,
                ref_change: float = 0.0) -> tuple[float, tuple]:
        """(u, memo): the command, and what :meth:`advance` needs of this sample."""
        if self._xm is None:   # start the reference model where the axis is: no jump
            xm = [angle_err, rate, self._omega] + ([self._u_prev] if self._delay else [])
        else:
            xm = list(self._xm)
            xm[0] -= ref_change
        K, Ke, n = self._K, self._Ke, self._n
        u_m = -(K[0] * xm[0] + K[1] * (xm[1] - rate_ref) + K[2] * xm[2])
        e = Ke[0] * (angle_err - xm[0]) + Ke[1] * (rate - xm[1]) + Ke[2] * (self._omega - xm[2])
        if self._delay:
            u_m -= K[3] * xm[3]
            e += Ke[3] * (self._u_prev - xm[3])
        u = u_m - e
        if self._integral:
            u -= Ke[n] * self._iota
        return u, (xm, u_m, angle_err, u)

    def carry_on_from(self, other: AxisLoop, u_before: float | None, u_now: float | None) -> None:
        """Another design's loop of this axis hands over (at a tick boundary): its states, and
        the integrator moved so that this loop's command ``u_now`` (computed on those states)
        becomes ``u_before``, the other's for the same estimate and reference (when both are
        given and the loop has an integrator)."""
        self._xm = None if other._xm is None else list(other._xm)
        self._omega, self._u_prev, self._iota = other._omega, other._u_prev, other._iota
        gain = self._Ke[self._n] if self._integral else 0.0
        if u_before is not None and u_now is not None and gain != 0.0:
            self._iota += (u_now - u_before) / gain

    def advance(self, memo: tuple, u_applied: float, integrate: bool = True) -> None:
        """The sample's end: the reference model, the rotor model and the integrator move on."""
        xm, u_m, angle_err, _ = memo
        Aa, Ba = self._Aa, self._Ba
        if self._n == 4:
            x0, x1, x2, x3 = xm
            self._xm = [r[0] * x0 + r[1] * x1 + r[2] * x2 + r[3] * x3 + b * u_m for r, b in zip(Aa, Ba)]
        else:
            x0, x1, x2 = xm
            self._xm = [r[0] * x0 + r[1] * x1 + r[2] * x2 + b * u_m for r, b in zip(Aa, Ba)]
        if self._integral and integrate:
            self._iota += self._dt * (angle_err - xm[0])
        if self._delay:
            self._omega = self._a * self._omega + self._b * self._u_prev
        else:
            self._omega = self._a * self._omega + self._b * u_applied
        self._u_prev = u_applied


# --- references ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class PositionReference:
    """Paper 001's hover position (NED, m) and heading, with optional reference velocities (the
    derivative term then acts on the velocity error, eq. 3.6)."""

    north_m: float
    east_m: float
    down_m: float
    yaw_rad: float = 0.0
    vn_mps: float = 0.0
    ve_mps: float = 0.0
    vd_mps: float = 0.0


@dataclass(frozen=True)
class VelocityReference:
    """Paper 002's body-axis velocity reference (u_r, v_r), with an altitude and heading hold."""

    u_mps: float
    v_mps: float
    down_m: float
    yaw_rad: float = 0.0
    vd_mps: float = 0.0


@dataclass(frozen=True)
class AttitudeReference:
    """Roll and pitch angles (rad) flown by the attitude loops, with a heading and a thrust.

    ``yaw_rad`` None: the heading reference moves at ``yaw_rate_radps`` from the one flown last
    (the estimated heading when none was), as a yaw stick asks. ``thrust_n``: the collective
    thrust (N) to the mixer, not corrected for the tilt (as PX4's Stabilized); None: the
    altitude PD flies a height reference that moves at ``vd_mps`` (NED, down +) from the one
    flown last (the estimated height when none was), never below the floor."""

    phi_rad: float
    theta_rad: float
    thrust_n: float | None
    yaw_rad: float | None = None
    yaw_rate_radps: float = 0.0
    vd_mps: float = 0.0


class _Pending(NamedTuple):
    """What a command leaves for the states' advance over its period."""

    memos: tuple[tuple, tuple, tuple]
    command: MotorCommand
    integrate: bool
    v_oc: float
    battery_current_a: float
    yaw_ref: float
    outer: Any          # the law's own outer-loop state after the period


class _LawBase:
    """The altitude PD, the yaw hold, the attitude loops and the mixer, shared by both laws."""

    def __init__(self, design: QuadDesign) -> None:
        self.design = design
        p = design.params
        self.params = p
        self.mixer = Mixer(p)
        self.roll = AxisLoop(design.roll)
        self.pitch = AxisLoop(design.pitch)
        self.yaw = AxisLoop(design.yaw)
        self._moment = (design.roll.moment_per_speed_nm_per_radps, design.pitch.moment_per_speed_nm_per_radps,
                        design.yaw.moment_per_speed_nm_per_radps)
        self.rejected = 0
        self.reset()

    def reset(self) -> None:
        """Forget the loops' state (on the ground, disarmed): the next command starts afresh."""
        for loop in (self.roll, self.pitch, self.yaw):
            loop.reset()
        self._yaw_ref: float | None = None
        self._last: MotorCommand = ZERO_COMMAND
        self._battery_current_a = 0.0
        self._v_oc: float | None = None
        self._pending: _Pending | None = None
        self._reset_outer()

    def _reset_outer(self) -> None:
        """Forget the outer loop's state."""

    def _set_outer(self, state: Any) -> None:
        """The outer loop's state after a period (``_Pending.outer``)."""

    def _outer(self) -> Any:
        """The outer loop's state (as ``_set_outer`` takes it)."""

    def carry_on_from(self, other: _LawBase, before: tuple | None, now: tuple | None) -> None:
        """Another design of this law hands over at a tick boundary: its states, the attitude
        integrators moved so that each axis' command ``now`` (this law's, on those states) becomes
        ``before`` (the other's). Then the command must be computed again."""
        for i, (mine, theirs) in enumerate(zip((self.roll, self.pitch, self.yaw),
                                               (other.roll, other.pitch, other.yaw))):
            mine.carry_on_from(theirs, None if before is None else before[i],
                               None if now is None else now[i])
        self._yaw_ref, self._last = other._yaw_ref, other._last
        self._battery_current_a, self._v_oc = other._battery_current_a, other._v_oc
        self._set_outer(other._outer())
        self._pending = None

    def axis_commands(self) -> tuple[float, float, float] | None:
        """The attitude axes' commands of the last command computed (None: none pending)."""
        p = self._pending
        return None if p is None else tuple(m[3] for m in p.memos)   # type: ignore[return-value]

    def advance(self) -> None:
        """Move the states over the period of the last command computed (the one flown)."""
        pending = self._pending
        if pending is None:
            return
        self._pending = None
        m = self._moment
        for loop, memo, moment, per in zip((self.roll, self.pitch, self.yaw), pending.memos,
                                           pending.command.moment_nm, m):
            loop.advance(memo, moment / per, pending.integrate)
        self._v_oc = pending.v_oc
        self._battery_current_a = pending.battery_current_a
        self._yaw_ref = pending.yaw_ref
        self._set_outer(pending.outer)

    def _reject(self) -> MotorCommand:
        self.rejected += 1
        self._pending = None   # nothing new was flown: the states wait for a valid sample
        return self._last._replace(held=True)

    def _altitude(self, est: QuadEstimate, down_ref_m: float, vd_ref_mps: float,
                  open_circuit_v: float) -> tuple[float, float, int]:
        """Paper 001 eq. 3.6 with its limiter (section 3.5) rescaled to the motors, then divided
        by cos(phi) cos(theta) so that the vertical component is the PD's: (total thrust N,
        the PD's u, its saturation)."""
        d = self.design
        p = self.params
        u_min, u_max = -p.weight_n, p.max_total_thrust_n(open_circuit_v) - p.weight_n
        a = d.altitude
        u = a.kp_n_per_m * (est.down_m - down_ref_m) + a.kd_ns_per_m * (est.vd_mps - vd_ref_mps)
        saturation = 1 if u >= u_max else -1 if u <= u_min else 0
        u = min(max(u, u_min), u_max)
        tilt = max(math.cos(est.phi_rad) * math.cos(est.theta_rad), 0.5)
        return (p.weight_n + u) / tilt, u, saturation

    def _yaw_command(self, est: QuadEstimate, yaw_ref: float) -> tuple[float, tuple]:
        change = 0.0 if self._yaw_ref is None else wrap_pi(yaw_ref - self._yaw_ref)
        return self.yaw.command(wrap_pi(est.psi_rad - yaw_ref), est.r_radps, 0.0, change)

    def _finish(self, collective_n: float, axes: tuple[tuple[float, tuple], ...], v_oc: float,
                terminal_v: float, altitude_u: float, saturation: int, yaw_ref: float, outer: Any,
                tilt_ref: tuple[float, float]) -> MotorCommand:
        m = self._moment
        (u_roll, m_roll), (u_pitch, m_pitch), (u_yaw, m_yaw) = axes
        cmd = self.mixer.command(collective_n, (u_roll * m[0], u_pitch * m[1], u_yaw * m[2]), v_oc, terminal_v)
        # the attitude integrators hold while a rotor saturates (the loops then do not get what
        # they ask) and on the ground (less than half the weight: the contacts hold the attitude)
        integrate = cmd.collective_n >= 0.5 * self.params.weight_n and not cmd.saturated
        cmd = cmd._replace(saturated=cmd.saturated or saturation != 0, altitude_force_n=altitude_u,
                           altitude_saturation=saturation, phi_ref_rad=tilt_ref[0],
                           theta_ref_rad=tilt_ref[1])
        self._pending = _Pending((m_roll, m_pitch, m_yaw), cmd, integrate, v_oc,
                                 self.mixer.battery_current_a(cmd), yaw_ref, outer)
        self._last = cmd
        return cmd

    def _battery(self, battery_v: float) -> float:
        """The battery's open-circuit voltage, V_t + R_b I with I the steady current of the last
        command, low-passed over ``BATTERY_FILTER_S`` (the measured V_t lags the commands by the
        delay and the rotors' transients draw more than the steady current: unfiltered, the
        thrust limit would jump from one sample to the next)."""
        raw = self.params.open_circuit_voltage_v(battery_v, self._battery_current_a)
        if self._v_oc is None:
            return raw
        return self._v_oc + (raw - self._v_oc) * min(self.design.dt_s / BATTERY_FILTER_S, 1.0)

    def advance_and_command(self, *args: Any) -> MotorCommand:
        """The states over the period of the last command, then the next command
        (``command``'s arguments)."""
        self.advance()
        return self.command(*args)

    def command(self, *args: Any) -> MotorCommand:   # pragma: no cover - each law's own
        raise NotImplementedError


class PositionCascadeLaw(_LawBase):
    """Paper 001 in 3-D: ``command(estimate, reference, battery voltage)``, the reference a
    :class:`PositionReference` or, through the attitude entry, an :class:`AttitudeReference`."""

    def _reset_outer(self) -> None:
        self._tilt_ref: tuple[float, float] | None = None
        self._down_ref: float | None = None

    def _set_outer(self, state: tuple[tuple[float, float] | None, float | None]) -> None:
        self._tilt_ref, self._down_ref = state

    def _outer(self) -> tuple[tuple[float, float] | None, float | None]:
        return self._tilt_ref, self._down_ref

    def command(self, est: QuadEstimate, ref: PositionReference | AttitudeReference,
                battery_v: float) -> MotorCommand:
        """``est`` from ``observer.quad.QuadEstimator`` (NED position and velocity, attitude, body
        rates), ``ref`` the hover point (or the attitude), ``battery_v`` the terminal voltage
        measured (V)."""
        if isinstance(ref, AttitudeReference):
            return self._attitude_command(est, ref, battery_v)
        if not (_finite(*est[:15], ref.north_m, ref.east_m, ref.down_m, ref.yaw_rad, ref.vn_mps, ref.ve_mps,
                        ref.vd_mps, battery_v) and battery_v > 0.0):
            return self._reject()
        d = self.design
        v_oc = self._battery(battery_v)
        collective, altitude_u, saturation = self._altitude(est, ref.down_m, ref.vd_mps, v_oc)
        # table 4.1's PDs on the position error in the heading frame (forward, right)
        c, s = math.cos(est.psi_rad), math.sin(est.psi_rad)
        en, ee = ref.north_m - est.north_m, ref.east_m - est.east_m
        evn, eve = ref.vn_mps - est.vn_mps, ref.ve_mps - est.ve_mps
        e_fwd, e_right = c * en + s * ee, -s * en + c * ee
        ev_fwd, ev_right = c * evn + s * eve, -s * evn + c * eve
        pd = d.position
        lim = pd.tilt_limit_rad
        phi_ref = min(max(pd.kp_rad_per_m * e_right + pd.kd_rads_per_m * ev_right, -lim), lim)
        theta_ref = min(max(-(pd.kp_rad_per_m * e_fwd + pd.kd_rads_per_m * ev_fwd), -lim), lim)
        return self._tilt_command(est, phi_ref, theta_ref, ref.yaw_rad, collective, v_oc, battery_v,
                                  altitude_u, saturation, ref.down_m)

    def _attitude_command(self, est: QuadEstimate, ref: AttitudeReference, battery_v: float) -> MotorCommand:
        optional = tuple(v for v in (ref.yaw_rad, ref.thrust_n) if v is not None)
        if not (_finite(*est[:15], ref.phi_rad, ref.theta_rad, ref.yaw_rate_radps, ref.vd_mps, *optional,
                        battery_v) and battery_v > 0.0):
            return self._reject()
        dt = self.design.dt_s
        v_oc = self._battery(battery_v)
        if ref.thrust_n is None:
            last = self._down_ref if self._down_ref is not None else est.down_m
            down_ref = min(last + dt * ref.vd_mps, 0.0)
            collective, altitude_u, saturation = self._altitude(est, down_ref, ref.vd_mps, v_oc)
        else:   # the height where it is: a climb-rate reference taking over holds it
            down_ref, collective, saturation = est.down_m, max(ref.thrust_n, 0.0), 0
            altitude_u = collective - self.params.weight_n
        yaw_ref = ref.yaw_rad
        if yaw_ref is None:
            last_yaw = self._yaw_ref if self._yaw_ref is not None else est.psi_rad
            yaw_ref = wrap_pi(last_yaw + dt * ref.yaw_rate_radps)
        return self._tilt_command(est, ref.phi_rad, ref.theta_rad, yaw_ref, collective, v_oc, battery_v,
                                  altitude_u, saturation, down_ref)

    def _tilt_command(self, est: QuadEstimate, phi_ref: float, theta_ref: float, yaw_ref: float,
                      collective: float, v_oc: float, battery_v: float, altitude_u: float,
                      saturation: int, down_ref: float) -> MotorCommand:
        """The attitude loops on the tilt and heading references (their reference models moved
        by the references' change), the thrust to the mixer."""
        last = self._tilt_ref if self._tilt_ref is not None else (phi_ref, theta_ref)
        axes = (self.roll.command(est.phi_rad - phi_ref, est.p_radps, 0.0, phi_ref - last[0]),
                self.pitch.command(est.theta_rad - theta_ref, est.q_radps, 0.0, theta_ref - last[1]),
                self._yaw_command(est, yaw_ref))
        return self._finish(collective, axes, v_oc, battery_v, altitude_u, saturation, yaw_ref,
                            ((phi_ref, theta_ref), down_ref), (phi_ref, theta_ref))


VELOCITY_SCHEMES = ("traditional", "design1", "design2")


class VelocityLaw(_LawBase):
    """Paper 002: ``command(estimate, tilt, reference, battery voltage)``.

    ``tilt`` is the scheme's own observer's output: an ``observer.quad.AngleObserver`` estimate
    for the traditional scheme (eq. 33), a ``RotorDragObserver`` one for designs #1 and #2 (no
    position source in the horizontal loop); ``est`` gives the body rates, the altitude and the
    heading. The outer loop's rate references (q_r, p_r) are flown by the attitude loops on the
    integrated rate error eta = sum T (rate - rate_ref).

    * traditional: q_r = k (theta_r - theta^), theta_r = -f1 u_r / g (the angle that flies u_r
      in steady state), p_r = k (phi_r - phi^), phi_r = f1 v_r / g;
    * revisited: q_r = -k1 u^ - k2 theta^ + (k1 - f1 k2 / g) u_r and, on the lateral twin
      (v, -phi), p_r = k1 v^ - k2 phi^ - (k1 - f1 k2 / g) v_r.
    """

    def __init__(self, design: QuadDesign, scheme: str) -> None:
        if scheme not in VELOCITY_SCHEMES:
            raise ValueError(f"velocity scheme {scheme!r}: one of {', '.join(VELOCITY_SCHEMES)}")
        self.scheme = scheme
        super().__init__(design)

    def _reset_outer(self) -> None:
        self._eta = (0.0, 0.0)          # roll, pitch
        self._rate_ref_last = (0.0, 0.0)

    def _set_outer(self, state: tuple[tuple[float, float], tuple[float, float]]) -> None:
        self._eta, self._rate_ref_last = state

    def _outer(self) -> tuple[tuple[float, float], tuple[float, float]]:
        return self._eta, self._rate_ref_last

    def tilt_references(self, ref: VelocityReference) -> tuple[float, float]:
        """(phi_r, theta_r) of the traditional scheme: the tilt that flies (v_r, u_r) in steady
        state; NaN for the revisited ones, which ask rates of the velocity error."""
        if self.scheme != "traditional":
            return math.nan, math.nan
        f1, g = self.design.coefficients.f1_per_s, self.params.gravity_mps2
        return f1 * ref.v_mps / g, -f1 * ref.u_mps / g

    def rate_references(self, tilt: TiltEstimate | DragEstimate, ref: VelocityReference
                        ) -> tuple[float, float]:
        """(p_r, q_r) of the scheme's outer loop."""
        d = self.design
        if self.scheme == "traditional":
            k = d.traditional.k_per_s
            phi_r, theta_r = self.tilt_references(ref)
            return (k * (phi_r - tilt.phi_rad), k * (theta_r - tilt.theta_rad))
        gains = d.design1 if self.scheme == "design1" else d.design2
        if not isinstance(tilt, DragEstimate):
            raise TypeError("designs #1 and #2 need the rotor-drag observer's estimate (DragEstimate)")
        k1, k2, n = gains.k1_radps_per_mps, gains.k2_per_s, gains.reference_gain_radps_per_mps
        q_r = -k1 * tilt.u_mps - k2 * tilt.theta_rad + n * ref.u_mps
        p_r = k1 * tilt.v_mps - k2 * tilt.phi_rad - n * ref.v_mps
        return p_r, q_r

    def command(self, est: QuadEstimate, tilt: TiltEstimate | DragEstimate, ref: VelocityReference,
                battery_v: float) -> MotorCommand:
        if not (_finite(*est[:15], *tilt, ref.u_mps, ref.v_mps, ref.down_m, ref.yaw_rad, ref.vd_mps,
                        battery_v)
                and battery_v > 0.0):
            return self._reject()
        v_oc = self._battery(battery_v)
        collective, altitude_u, saturation = self._altitude(est, ref.down_m, ref.vd_mps, v_oc)
        p_r, q_r = self.rate_references(tilt, ref)
        dt = self.design.dt_s
        (eta_roll, eta_pitch), last = self._eta, self._rate_ref_last
        axes = (self.roll.command(eta_roll, est.p_radps, p_r, dt * last[0]),
                self.pitch.command(eta_pitch, est.q_radps, q_r, dt * last[1]),
                self._yaw_command(est, ref.yaw_rad))
        outer = ((eta_roll + dt * (est.p_radps - p_r), eta_pitch + dt * (est.q_radps - q_r)), (p_r, q_r))
        return self._finish(collective, axes, v_oc, battery_v, altitude_u, saturation, ref.yaw_rad, outer,
                            self.tilt_references(ref))


# --- the flight controller's law ----------------------------------------------------------------
LAWS = ("cascade", *VELOCITY_SCHEMES)
"""The quadrotor's laws: paper 001's position cascade and paper 002's three velocity schemes."""

MODES = ("idle", "position", "velocity", "land", "attitude")


@dataclass(frozen=True)
class QuadReference:
    """What the quadrotor is asked to do from a moment on: ``mode`` ``idle`` (motors off on the
    ground), ``position`` (hold ``target``, a :class:`PositionReference`: the cascade's),
    ``velocity`` (fly ``target``, a :class:`VelocityReference`: paper 002's laws'), ``land``
    (descend to ``target``, a :class:`PositionReference` on the floor, then cut the motors; a
    velocity law descends there with no horizontal speed), or ``attitude`` (fly ``target``, an
    :class:`AttitudeReference`: the cascade's attitude entry)."""

    mode: str
    target: PositionReference | VelocityReference | AttitudeReference | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode {self.mode!r}: one of {', '.join(MODES)}")
        if (self.mode == "idle") != (self.target is None):
            raise ValueError(f"mode {self.mode!r} with target {self.target!r}")


class QuadFlightLaw:
    """A quadrotor law as the flight controller's (``controller.flight_controller``):
    ``command(estimate, reference)`` and ``advance_and_command`` on the estimate of
    ``controller.quad.estimator`` (its battery voltage, and for paper 002's laws its observers'
    outputs) and a :class:`QuadReference`.

    On the ground (``idle``) the motors are off and the inner law is reset; the first reference
    in the air takes off. ``land`` flies to the floor (its target's height 0: the feet reach the
    floor before the CG does, so it touches down); once the estimate has stayed within
    ``land_height_m`` of the floor and ``land_speed_mps`` of still for ``land_time_s`` the motors
    are cut, until another reference than a landing comes.
    """

    def __init__(self, design: QuadDesign, law: str) -> None:
        if law not in LAWS:
            raise ValueError(f"law {law!r}: one of {', '.join(LAWS)}")
        self.design = design
        self.law = law
        self.flies = "position" if law == "cascade" else "velocity"
        self.inner: PositionCascadeLaw | VelocityLaw = (
            PositionCascadeLaw(design) if law == "cascade" else VelocityLaw(design, law))
        o = design.options
        self._rest_height_m = design.start.rest_height_m if design.start is not None else 0.0
        self._land_samples = int(round(o.land_time_s / o.dt_s))
        self._still = 0           # samples the landing has been still near the floor
        self.landed = False
        self._inner_fresh = True

    def hold_reference(self) -> QuadReference:
        """Take off and hover ``hover_height_m`` above the home point, heading north."""
        h = self.design.options.hover_height_m
        if self.flies == "position":
            return QuadReference("position", PositionReference(0.0, 0.0, -h))
        return QuadReference("velocity", VelocityReference(0.0, 0.0, -h))

    def hold_command(self) -> MotorCommand:
        """Motors off: the estimator calibrates on the ground."""
        return MOTORS_OFF

    def _motors_off(self, ref: QuadReference) -> bool:
        return ref.mode == "idle" or (ref.mode == "land" and self.landed)

    def _inner(self, est: Any, ref: QuadReference, advance: bool) -> MotorCommand:
        if self._motors_off(ref):
            if not self._inner_fresh:
                self.inner.reset()
                self._inner_fresh = True
            return MOTORS_OFF
        target = ref.target
        nav = est.nav
        if ref.mode == "land" and self.flies == "velocity":   # to the floor, no horizontal speed
            target = VelocityReference(0.0, 0.0, target.down_m, target.yaw_rad)
        if ref.mode == "attitude":
            if self.flies != "position" or not isinstance(target, AttitudeReference):
                raise ValueError(f"the {self.law} law has no attitude entry for {target!r}")
        elif not isinstance(target, PositionReference if self.flies == "position" else VelocityReference):
            raise ValueError(f"the {self.law} law flies {self.flies} references, not {target!r}")
        self._inner_fresh = False
        args: tuple = ((nav, target, est.battery_v) if self.flies == "position"
                       else (nav, est.drag if self.law != "traditional" else est.tilt, target,
                             est.battery_v))
        return self.inner.advance_and_command(*args) if advance else self.inner.command(*args)

    def command(self, est: Any, ref: QuadReference) -> MotorCommand:
        """The command of the coming period; it changes nothing but what the next advance takes
        as flown."""
        return self._inner(est, ref, advance=False)

    def take_over(self, other: QuadFlightLaw, est: Any, ref: QuadReference) -> MotorCommand:
        """This law (another design of the same law) carries on from ``other`` at a tick
        boundary, after its update: its states, the attitude integrators set so that each
        axis' command is the one ``other`` computed ahead for the same estimate and reference
        (the altitude and position PDs have no state: a change of their gains acts at once).
        Returns the command ahead."""
        self._still, self.landed, self._inner_fresh = other._still, other.landed, other._inner_fresh
        before = other.inner.axis_commands()
        self.inner.carry_on_from(other.inner, None, None)
        self.command(est, ref)
        now = self.inner.axis_commands()
        self.inner.carry_on_from(other.inner, before, now)
        return self.command(est, ref)

    def advance_and_command(self, est: Any, ref: QuadReference) -> MotorCommand:
        """The law's states over the period just measured (the landing's touch-down detector
        included), then the next command."""
        if ref.mode == "land":
            near = -est.nav.down_m < self._rest_height_m + self.design.options.land_height_m
            still = abs(est.nav.vd_mps) < self.design.options.land_speed_mps
            self._still = self._still + 1 if near and still else 0
            if self._still >= self._land_samples:
                self.landed = True
        else:
            self._still = 0
            self.landed = False
        return self._inner(est, ref, advance=True)
