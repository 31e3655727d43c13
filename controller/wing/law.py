"""The u/phi/gamma state-feedback law at run time (paper 000 eq. 17-25), with integral action.

U = U* - K (X^ - X*) - K_i z + G (R - Y*) (eq. 17 and 20 with an augmented design), then the trim
offsets (eq. 21), the elevon mixing (eq. 5-6), F -> omega (eq. 7) -> V (eq. 22) and
the saturations (eq. 23). Anti-windup by conditional integration: the integrators hold while
any actuator is saturated, so a reference the airframe cannot reach does not wind them up.

The integrators act on Y^ - Y_m, the output of a reference model: the design's own linear closed
loop without integrators, x_m' = (A - B K) x_m + B G (R - Y*), Y_m = Y* + C_c x_m (at the nominal
trim). On the linear model Y_m = Y, so the integrators add nothing to the designed transient
(with them acting on Y - R the bank step overshot by 35 %); in steady state Y_m = R, so on the
non-linear plant they remove the error the linear feedforward leaves.

The roll angle's transfer function from the aileron has a right-half-plane zero (about
+0.44 1/s at 15 m/s: the adverse yaw of the elevons and the weak directional stability of the
book's Zagi), so a bank reference faster than that first rolls the wrong way; the reference
prefilter ramps phi at 0.1 rad/s.

The gamma reference is clipped by the stall protection (eq. 24-25) and by the thrust-limited
climb slope, and the clip is reported in the command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from aircraft.wing.mixer import elevator_aileron, elevons
from controller.wing.design import (
    Design, PointDesign, lift_per_weight_per_v2, max_climb_slope_rad, stall_limit_rad,
    voltage_for_thrust_v,
)
from observer.luenberger import StateEstimate, grid_airspeeds, grid_index


@dataclass(frozen=True)
class Reference:
    """What the pilot or the guidance asks for: airspeed along x, roll angle, climb slope."""

    u_mps: float
    phi_rad: float
    gamma_rad: float


class Command(NamedTuple):
    """Actuator commands for one control period, and what the law did to get them (a named
    tuple: one is made per control period). Its first three items are the actuators in the
    wing's channel order (left and right elevon, motor voltage): :attr:`actuators`."""

    delta_left_rad: float
    delta_right_rad: float
    voltage_v: float
    elevator_rad: float       # after saturation, back through eq. 5-6
    aileron_rad: float
    thrust_cmd_n: float
    gamma_ref_rad: float      # the reference actually flown, after the limits
    gamma_limit_rad: float    # the tighter of the stall and climb limits
    gamma_clipped: bool
    saturated: bool

    @property
    def actuators(self) -> tuple[float, float, float]:
        return self[:3]


@dataclass(frozen=True)
class _LawPoint:
    """U = U* - K (X^ - X*) + G (R - Y*) - K_i z = u0 + M (X^, R, z), the trims folded into u0."""

    x_trim: np.ndarray   # (8,)
    y_trim: np.ndarray   # (3,)
    u_trim: np.ndarray   # (3,) dE*, dA*, F*
    M: np.ndarray        # (3, 14) = [-K, G, -K_i], acting on (X^, R, z)

    @property
    def u0(self) -> np.ndarray:
        """(3,) U* + K X* - G Y*."""
        return self.u_trim - self.M[:, :8] @ self.x_trim - self.M[:, 8:11] @ self.y_trim


def _law_point(p: PointDesign) -> _LawPoint:
    t = p.model.trim
    return _LawPoint(x_trim=np.array([t.u_mps, t.v_mps, t.w_mps, 0.0, 0.0, 0.0, t.phi_rad, t.theta_rad]),
                     y_trim=np.array([t.u_mps, t.phi_rad, t.theta_rad - t.alpha_rad]),
                     u_trim=np.array([t.elevator_rad, t.aileron_rad, t.thrust_n]),
                     M=np.hstack([-p.K, p.G, -p.K_i]))


@dataclass(frozen=True)
class ReferenceRates:
    """How fast the flown reference may move towards the asked one (a guidance prefilter):
    a step in the reference would saturate the motor and the elevons at once."""

    u_mps2: float = 1.0
    phi_radps: float = 0.1
    gamma_radps: float = 0.1


class UPhiGammaLaw:
    """One ``advance_and_command`` per control period (``command`` alone for another
    reference in the same period); holds the integrator and reference-model state."""

    def __init__(self, design: Design, integral: bool = True) -> None:
        self.design = design
        self.dt_s = dt_s = 1.0 / design.options.imu_rate_hz
        self.integral = integral
        self._speeds = design.airspeeds_mps
        self._lo = float(self._speeds[0])
        self._design_points = design.points
        self.approach = False
        self.rates = ReferenceRates()
        self._flown: tuple[float, float, float] | None = None
        nominal = design.nominal
        t = nominal.model.trim
        y0 = np.array([t.u_mps, t.phi_rad, t.theta_rad - t.alpha_rad])
        Am, Bm = design.reference_model_Ad, design.reference_model_Bd
        # (x_m, z)+ = W (x_m, z, Y, R, 1): x_m+ = Am x_m + Bm (R - Y*), z+ = z + T (Y - Y* - C_c x_m).
        # Both held as floats (one array made per product: cheaper than writing into a buffer).
        advance = {}
        for integrate in (False, True):
            W = np.zeros((11, 18))
            W[:8, :8], W[:8, 14:17], W[:8, 17] = Am, Bm, -Bm @ y0
            W[8:, 8:11] = np.eye(3)
            if integrate and integral:
                W[8:, :8], W[8:, 11:14], W[8:, 17] = -dt_s * nominal.C_c, dt_s * np.eye(3), -dt_s * y0
            advance[integrate] = W
        # The gains interpolated between the schedule points on a fine airspeed grid, built once,
        # with the fused advance-and-command products of each grid point (``_fused``).
        points = [_law_point(p) for p in design.points]
        self._grid = []
        for sigma in grid_airspeeds(self._speeds):
            M, dp = self._interpolated(points, sigma)
            self._grid.append((M, dp, {i: self._fused(M, W) for i, W in advance.items()}))
        self._xz: list[float] = [0.0] * 11   # x_m, z
        self._pending: tuple[tuple, tuple, bool] | None = None
        self._climb: tuple[float, float] | None = None
        self._lift_per_v2 = {a: lift_per_weight_per_v2(design, a) for a in (False, True)}

    def hold_reference(self) -> Reference:
        """The reference of level flight at the design's trim airspeed."""
        return Reference(self.design.nominal.model.trim.u_mps, 0.0, 0.0)

    def hold_command(self) -> Command:
        """The trim commands, held while the observer converges (the warm-up)."""
        trim = self.design.nominal.model.trim
        left, right = elevons(trim.elevator_rad, trim.aileron_rad)
        return Command(
            delta_left_rad=left, delta_right_rad=right, voltage_v=trim.voltage_v,
            elevator_rad=trim.elevator_rad, aileron_rad=trim.aileron_rad,
            thrust_cmd_n=trim.thrust_n, gamma_ref_rad=0.0, gamma_limit_rad=math.inf,
            gamma_clipped=False, saturated=False)

    @staticmethod
    def _fused(M: np.ndarray, W: np.ndarray) -> np.ndarray:
        """(14, 29): (command, (x_m, z)+) = F (X^, R', w) with w = (x_m, z, Y, R, 1) the
        advance's vector: the advance W w, and the command [M u0] (X^, R', z+, 1) with
        z+ = W[8:] w, in one product."""
        F = np.zeros((14, 29))
        F[:3, :11] = M[:, :11]
        F[:3, 11:] = M[:, 11:14] @ W[8:]
        F[:3, 28] += M[:, 14]
        F[3:, 11:] = W
        return F

    def _prefilter(self, r: tuple[float, float, float], y: tuple[float, float, float]
                   ) -> tuple[float, float, float]:
        """The flown reference for the coming period: one step from the last towards ``r`` at
        the rates of ``self.rates`` (kept by ``advance_and_command``, so that ``command`` has no
        effect)."""
        f0, f1, f2 = y if self._flown is None else self._flown   # start where the aircraft is
        s0, s1, s2 = self._steps
        return (f0 + min(max(r[0] - f0, -s0), s0), f1 + min(max(r[1] - f1, -s1), s1),
                f2 + min(max(r[2] - f2, -s2), s2))

    @property
    def rates(self) -> ReferenceRates:
        return self._rates

    @rates.setter
    def rates(self, rates: ReferenceRates) -> None:
        self._rates = rates
        self._steps = (rates.u_mps2 * self.dt_s, rates.phi_radps * self.dt_s,
                       rates.gamma_radps * self.dt_s)

    def _point(self, airspeed_mps: float) -> tuple[np.ndarray, PointDesign, dict[bool, np.ndarray]]:
        """[M u0] at the grid airspeed nearest ``airspeed_mps``, the nearest schedule point
        (for the propeller offsets) and the fused products (by integrators running)."""
        return self._grid[grid_index(airspeed_mps, self._lo, len(self._grid))]

    def _interpolated(self, points: list[_LawPoint], sigma: float) -> tuple[np.ndarray, PointDesign]:
        """([M u0], nearest schedule point) at ``sigma``, acting on (X^, R, z, 1): trims and
        gains interpolated apart, then folded (folding first would put w (1 - w) dK dX* into
        the command)."""
        if len(points) == 1:
            return np.hstack([points[0].M, points[0].u0[:, None]]), self._design_points[0]
        i = int(np.clip(np.searchsorted(self._speeds, sigma) - 1, 0, len(points) - 2))
        w = (sigma - self._speeds[i]) / (self._speeds[i + 1] - self._speeds[i])
        a, b = points[i], points[i + 1]
        mixed = _LawPoint(**{n: (1 - w) * getattr(a, n) + w * getattr(b, n)
                             for n in _LawPoint.__dataclass_fields__})
        return np.hstack([mixed.M, mixed.u0[:, None]]), self._design_points[i if w < 0.5 else i + 1]

    def gamma_limit_rad(self, airspeed_mps: float, ref: Reference) -> float:
        """The tighter of the stall protection (eq. 25) and the thrust-limited climb."""
        if self._climb is None or self._climb[0] != ref.u_mps:
            # The climb limit depends on the asked airspeed only: computed when it changes.
            nearest = self._design_points[int(np.argmin(np.abs(self._speeds - ref.u_mps)))]
            self._climb = (ref.u_mps, max_climb_slope_rad(self.design, nearest, ref.u_mps))
        stall = stall_limit_rad(self._lift_per_v2[self.approach], airspeed_mps, ref.phi_rad)
        return min(self._climb[1], stall)

    def command(self, est: StateEstimate, ref: Reference) -> Command:
        """The command for the coming period from the estimate and the reference. It changes
        nothing until ``advance_and_command``: calling it again (another reference) gives a
        fresh command."""
        M, dp, _ = self._point(est.u_mps)
        y, r, gamma_ref, limit = self._flown_reference(est, ref)
        de, da, thrust = (M @ np.array([*est[:8], *r, *self._xz[8:], 1.0])).tolist()
        return self._actuators(est, ref, dp, de, da, thrust, y, r, gamma_ref, limit)

    def advance_and_command(self, est: StateEstimate, ref: Reference) -> Command:
        """The integrators (held while an actuator saturated) and the reference model over the
        period of the last command, then ``command``, in one product (the command takes the
        integrators as the advance leaves them)."""
        if self._pending is None:
            return self.command(est, ref)
        y_last, r_last, saturated = self._pending
        self._pending = None
        self._flown = r_last
        _, dp, fused = self._point(est.u_mps)
        y, r, gamma_ref, limit = self._flown_reference(est, ref)
        out = (fused[not saturated] @ np.array([*est[:8], *r, *self._xz, *y_last, *r_last, 1.0])).tolist()
        self._xz = out[3:]
        return self._actuators(est, ref, dp, out[0], out[1], out[2], y, r, gamma_ref, limit)

    def _flown_reference(self, est: StateEstimate, ref: Reference
                         ) -> tuple[tuple[float, float, float], tuple[float, float, float], float, float]:
        """(Y^, the flown reference R', the flown gamma reference, its limit)."""
        limit = self.gamma_limit_rad(est.u_mps, ref)
        gamma_ref = min(ref.gamma_rad, limit)
        # gamma from the full kinematics (eq. 12 in a bank and with sideslip); u and phi direct.
        y = (est.u_mps, est.phi_rad, est.gamma_rad)
        return y, self._prefilter((ref.u_mps, ref.phi_rad, gamma_ref), y), gamma_ref, limit

    def _actuators(self, est: StateEstimate, ref: Reference, dp: PointDesign, de: float, da: float,
                   thrust: float, y: tuple, r: tuple, gamma_ref: float, limit: float) -> Command:
        """The law's (dE, dA, F) to elevons and voltage (eq. 5-6, 7, 22, 23)."""
        af = self.design.params
        u_air = max(est.u_mps, 1.0)
        thrust = max(thrust, 0.0)
        _, voltage = voltage_for_thrust_v(self.design, dp.observer.thrust_offset_n,
                                          dp.observer.torque_offset_nm, thrust, u_air)
        v_batt = af.battery_voltage_v
        left, right = elevons(de, da)                      # eq. 5-6
        emax = af.elevon_max_rad
        saturated = not (0.0 < voltage < v_batt) or max(abs(left), abs(right)) >= emax
        voltage = min(max(voltage, 0.0), v_batt)           # eq. 23
        left, right = min(max(left, -emax), emax), min(max(right, -emax), emax)
        self._pending = (y, r, saturated)
        # positional, in Command's field order (twice as fast as by keyword, once per period)
        return Command(left, right, voltage, *elevator_aileron(left, right), thrust,
                       gamma_ref, limit, gamma_ref < ref.gamma_rad, saturated)

    # --- taking over the controls (the ground-station link: controller.wing.gcs) -------------
    def set_stall_margins(self, normal: float, approach: float) -> None:
        """The lift protection's margins: Cl_max / ``normal`` in normal flight, Cl_max /
        ``approach`` on approach (the defaults 1.14 and 1.05, see ``lift_per_weight_per_v2``)."""
        v_stall = self.design.nominal.model.trim.stall_speed_mps
        self._lift_per_v2 = {False: 1.0 / (normal * v_stall * v_stall),
                             True: 1.0 / (approach * v_stall * v_stall)}

    def reset(self, est: StateEstimate) -> None:
        """Restart the law's states when it takes the controls back from the sticks or from the
        failsafe actuators: the reference model at the estimated state (so that its output is
        the estimated one and the integrators see no error yet), the integrators at zero, the
        prefilter from the estimated outputs."""
        t = self.design.nominal.model.trim
        x_trim = (t.u_mps, t.v_mps, t.w_mps, 0.0, 0.0, 0.0, t.phi_rad, t.theta_rad)
        self._xz = [e - x for e, x in zip(est[:8], x_trim)] + [0.0, 0.0, 0.0]
        self._flown = None
        self._pending = None

    def take_over(self, previous: UPhiGammaLaw, est: StateEstimate, ref: Reference,
                  target: Command) -> Command:
        """This law (another design) carries on from ``previous`` bumplessly; its command.

        The reference model and the prefilter continue where ``previous``'s were; the
        integrators are set so that this law's command for ``est`` and ``ref`` gives the
        elevator, aileron and thrust of ``target`` (the command ``previous`` computed for the
        same estimate and reference): U = u0 + M (X^, R', z) is linear in z through -K_i, so z
        solves -K_i z = target - U(z = 0), in least squares if K_i is singular (a pole design
        with an integrator left out)."""
        self._xz = list(previous._xz)
        self._flown = previous._flown
        self._pending = None
        M, _, _ = self._point(est.u_mps)
        _, r, _, _ = self._flown_reference(est, ref)
        without = M @ np.array([*est[:8], *r, 0.0, 0.0, 0.0, 1.0])
        want = np.array([target.elevator_rad, target.aileron_rad, target.thrust_cmd_n])
        z = np.linalg.lstsq(M[:, 11:14], want - without, rcond=None)[0]
        self._xz[8:] = z.tolist()
        return self.command(est, ref)
