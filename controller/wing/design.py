"""The wing's design as data: its options, its points and the run-time maths on them.

The design of the u/phi/gamma law and of its observers (paper 000 sections 3-4) is computed from
the airframe's own model by ``controller.wing.synthesis`` (JSBSim, SciPy, python-control) and
written as an artefact (``common.artefact``); the flight node reads it back into these classes
and needs nothing but numpy to fly it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aircraft.propulsion import (
    FitResult, SimplifiedPropeller, omega_for_thrust, omega_for_voltage, simplified_thrust_n,
    voltage_for_omega,
)
from aircraft.scenario import TURBULENCE_W20_KT
from aircraft.wing.linear import TRIM_AIRSPEED_MPS, LinearModel
from aircraft.wing.params import WingParams
from common.errors import InputError
from common.units import G_MPS2
from observer.model import ObserverPoint

PAPER_OBSERVER_POLES = tuple(2.0 * p for p in (-1.0, -1.5, -2.0, -2.5, -3.0, -3.5, -4.0, -4.5))
"""Paper 000 eq. 48: P_o = 2 (-1, -1.5, …, -4.5) 1/s."""


class DesignError(InputError):
    """A design option that cannot give a stable, physical law or observer."""


@dataclass(frozen=True)
class DesignOptions:
    """Everything a user may choose about the design; the defaults are the documented ones."""

    # LQR by default: the paper's pole rule (method "poles") moves the weakly controllable
    # spiral and Dutch-roll modes to -1 1/s with large gains, and over the steps scenario its
    # closed loop diverged in the deceleration from 20 to 15 m/s (docs/design.md).
    method: str = "lqr"
    airspeed_mps: float = TRIM_AIRSPEED_MPS     # design (trim) airspeed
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
        if self.design_turbulence not in TURBULENCE_W20_KT or self.design_turbulence == "none":
            raise DesignError(f"design turbulence {self.design_turbulence!r}: one of "
                              f"{', '.join(k for k in TURBULENCE_W20_KT if k != 'none')}")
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
    """The scheduled design: one PointDesign per airspeed, sorted by airspeed, and the law's
    reference model (the nominal closed loop without integrators, discrete at the IMU rate:
    x_m+ = Ad x_m + Bd (R - Y*), see ``controller.wing.law``)."""

    params: WingParams
    options: DesignOptions
    propeller: SimplifiedPropeller
    propeller_fit: FitResult
    points: tuple[PointDesign, ...]
    design_index: int
    reference_model_Ad: np.ndarray   # (8, 8)
    reference_model_Bd: np.ndarray   # (8, 3)

    @property
    def airspeeds_mps(self) -> np.ndarray:
        return np.array([p.model.trim.airspeed_mps for p in self.points])

    @property
    def nominal(self) -> PointDesign:
        return self.points[self.design_index]


def max_climb_slope_rad(design: Design, point: PointDesign, airspeed_mps: float) -> float:
    """Thrust-limited climb slope: asin(margin (F_max(u) - D) / (m g)).

    F_max is the fitted model's thrust at full battery voltage, D the level-flight drag (the
    trim thrust) of the schedule point; the margin leaves thrust for control.
    """
    af = design.params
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
    af = design.params
    omega = omega_for_thrust(thrust_n - point_thrust_offset_n, airspeed_mps, design.propeller)
    voltage = voltage_for_omega(omega, airspeed_mps, design.propeller, af.motor)
    voltage += af.motor.resistance_ohm * af.motor.kv_radps_per_v * point_torque_offset_nm
    return omega, voltage
