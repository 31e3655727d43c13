"""The quadrotor's design as data: its options, its gains and the run-time maths on them.

Paper 001's PD cascade and paper 002's controller-observers, designed from the airframe's own
model by ``controller.quad.synthesis`` (JSBSim for the hover, SciPy): the flight node reads the
design back into these classes from its artefact (``common.artefact``) and needs nothing but
numpy to fly it. What each gain is and how it is got: ``controller.quad.synthesis`` and
``docs/quad-control.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from aircraft.quad.linear import HoverModel, HoverTrim, QuadStart, Subsystem
from aircraft.quad.params import Contact, QuadParams
from aircraft.scenario import POSITION_SOURCES
from common.errors import InputError
from controller.quad.model import Paper002Coefficients, QuadModelParams
from observer.quad import (
    BARO, GPS, MOCAP, AngleObserverGains, MahonyGains, PositionFilterGains, PositionFilterNoise,
    PositionSource, QuadEstimatorDesign, RotorDragObserverGains,
)


class QuadDesignError(InputError):
    """A design option that cannot give a stable law on this model."""


# =============================================================================================
# Paper 001
# =============================================================================================
PAPER_001_ALTITUDE_KP_N_PER_M = 0.81
PAPER_001_ALTITUDE_KD_NS_PER_M = 0.49
PAPER_001_THRUST_LIMITS_N = (-0.62, 0.38)
"""Section 3.5: u = F - m g within [0 - 0.063 x 9.82, 1 N - 0.063 x 9.82] (F_max assumed 1 N)."""
PAPER_001_POSITION_KP_RAD_PER_M = 0.5
PAPER_001_POSITION_KD_RADS_PER_M = 0.4
PAPER_001_TILT_LIMIT_RAD = 0.5
PAPER_001_ROLL_KP_NM_PER_RAD = 50.0
PAPER_001_ROLL_KD_NMS_PER_RAD = 0.7
PAPER_001_ROLL_LIMIT = 0.5


@dataclass(frozen=True)
class AltitudePD:
    """Paper 001 eq. 3.6-3.7 with the limiter of section 3.5: u = clip(Kp e + Kd e', u_min, u_max),
    u the total thrust minus the weight (N)."""

    kp_n_per_m: float = PAPER_001_ALTITUDE_KP_N_PER_M
    kd_ns_per_m: float = PAPER_001_ALTITUDE_KD_NS_PER_M
    u_min_n: float = PAPER_001_THRUST_LIMITS_N[0]
    u_max_n: float = PAPER_001_THRUST_LIMITS_N[1]

    def closed_loop_poles(self, mass_kg: float) -> np.ndarray:
        """Roots of m s^2 + Kd s + Kp (eq. 3.9; the paper's -5.394, -2.384 for m = 0.063 kg)."""
        return np.sort(np.roots([mass_kg, self.kd_ns_per_m, self.kp_n_per_m]).real)


@dataclass(frozen=True)
class PositionPD:
    """Table 4.1's y row: tilt = clip(Kp e + Kd e', +-limit), for x (through pitch) and y (roll)."""

    kp_rad_per_m: float = PAPER_001_POSITION_KP_RAD_PER_M
    kd_rads_per_m: float = PAPER_001_POSITION_KD_RADS_PER_M
    tilt_limit_rad: float = PAPER_001_TILT_LIMIT_RAD

    def ideal_closed_loop_poles(self, gravity_mps2: float) -> np.ndarray:
        """Roots of s^2 + g Kd s + g Kp: y'' = g phi with an ideal roll loop (eq. 4.9)."""
        return np.roots([1.0, gravity_mps2 * self.kd_rads_per_m, gravity_mps2 * self.kp_rad_per_m])


# =============================================================================================
# Attitude: digital design with the motor lag and the computation delay
# =============================================================================================
@dataclass(frozen=True)
class AxisPoles:
    """Target poles of one attitude axis (continuous, mapped to z = exp(s T)).

    The angle pair at natural frequency ``natural_frequency_radps`` and damping ``damping``; the
    rotor's pole at -``motor_pole_factor`` max(1/tau_m, omega_n); the delay state's at
    z = ``delay_pole_z`` (0: dead-beat); the integrator's (when ``integral_pole_per_s`` is not
    None) at -``integral_pole_per_s``.
    """

    natural_frequency_radps: float
    damping: float = 0.85
    motor_pole_factor: float = 2.0
    delay_pole_z: float = 0.0
    integral_pole_per_s: float | None = 3.0

    def continuous(self, motor_time_constant_s: float) -> list[complex]:
        """The pair and the rotor's pole (the integrator's and the delay's apart)."""
        wn, z = self.natural_frequency_radps, self.damping
        if not (math.isfinite(wn) and wn > 0.0 and math.isfinite(z) and z > 0.0):
            raise QuadDesignError(f"axis poles: natural frequency {wn!r} and damping {z!r} must be > 0")
        if z < 1.0:
            wd = wn * math.sqrt(1.0 - z * z)
            pair = [complex(-z * wn, wd), complex(-z * wn, -wd)]
        else:
            r = wn * math.sqrt(z * z - 1.0)
            pair = [complex(-z * wn + r, 0.0), complex(-z * wn - r, 0.0)]
        return pair + [complex(-self.motor_pole_factor * max(1.0 / motor_time_constant_s, wn), 0.0)]


@dataclass(frozen=True)
class Margins:
    """Classical margins of a loop broken at one point (negative feedback, 1 + L = 0)."""

    gain_margin_db: float            # how much the gain may rise (inf: the phase never crosses)
    gain_reduction_margin_db: float  # how much it may fall (-inf: no lower limit)
    phase_margin_deg: float
    crossover_radps: float           # gain crossover
    delay_margin_s: float            # phase margin / crossover


@dataclass(frozen=True)
class AxisDesign:
    """One attitude axis, a model-following law with integral action.

    The command u is the axis' steady rotor-speed combination (omega_p, omega_q or omega_r,
    rad/s; a moment through ``moment_per_speed_nm_per_radps``). Sampled model with the delay:
    xi = (angle, rate, omega[, u_prev]), xi+ = Aa xi + Ba u (``augmented``).

    * reference model: xi_m+ = Aa xi_m + Ba u_m, u_m = -K (xi_m - (angle_ref, rate_ref, 0[, 0]))
      — the nominal design, its poles ``poles_z``;
    * law: u = u_m - K_e (xi^ - xi_m) - K_i iota, iota+ = iota + T (angle - angle_m), with
      xi^ = (angle, rate measured, omega^ the law's rotor model[, the last command]) — the
      error loop's poles ``error_poles_z`` (the nominal ones and the integrator's).

    On the model the integrator sees nothing and the response is the reference model's; it
    removes what the model lacks (the rotor drag's moment f2 u, wind, a CG offset).
    """

    name: str
    dt_s: float
    delay_samples: int
    A_c: np.ndarray              # (3, 3)
    B_c: np.ndarray              # (3, 1)
    Ad: np.ndarray               # (3, 3)
    Bd: np.ndarray               # (3, 1)
    K: np.ndarray                # (3 + delay,) nominal (reference model)
    K_e: np.ndarray              # (3 + delay [+ 1],) error loop, the integrator's gain last
    poles_s: np.ndarray          # continuous targets of the pair and the rotor
    poles_z: np.ndarray          # nominal, placed
    error_poles_z: np.ndarray    # error loop, placed (with the integrator's)
    closed_loop_z: np.ndarray    # eigenvalues of the nominal closed loop
    margins: Margins             # the law's loop broken at the command
    moment_per_speed_nm_per_radps: float
    motor_time_constant_s: float
    integral: bool

    @property
    def n_aug(self) -> int:
        return 3 + self.delay_samples

    @property
    def n_law(self) -> int:
        """Size of the law's state: xi_m, omega^ [, u_prev] [, iota]."""
        return self.n_aug + 1 + self.delay_samples + (1 if self.integral else 0)

    @property
    def motor_decay(self) -> float:
        """exp(-T / tau_m): the rotor model's one-sample decay (Ad[2, 2])."""
        return float(self.Ad[2, 2])

    @property
    def motor_input(self) -> float:
        return float(self.Bd[2, 0])

    def augmented(self) -> tuple[np.ndarray, np.ndarray]:
        """(Aa, Ba) of the sampled axis with the delay: state (angle, rate, omega[, u_prev])."""
        return augment_delay(self.Ad, self.Bd, self.delay_samples)


def augment_delay(Ad: np.ndarray, Bd: np.ndarray, delay_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """x_{k+1} = Ad x_k + Bd u_{k-1}: the state extended with the command of the last sample."""
    if delay_samples == 0:
        return Ad, Bd
    if delay_samples != 1:
        raise QuadDesignError(f"computation delay {delay_samples} samples: 0 or 1")
    n = Ad.shape[0]
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n], Aa[:n, n:] = Ad, Bd
    Ba = np.zeros((n + 1, 1))
    Ba[n, 0] = 1.0
    return Aa, Ba


@dataclass(frozen=True)
class TraditionalGains:
    """Eq. 32-33: q_r = k (theta_r - theta^), theta^' = g_y + l (a_x / g - theta^)."""

    k_per_s: float = 1.0 / 0.3
    l_per_s: float = 1.0 / 12.0


@dataclass(frozen=True)
class RevisitedGains:
    """Section IV-D: q_r = -k1 u^ - k2 theta^ + (k1 - f1 k2 / g) u_r, with the observer of
    ``observer.quad.RotorDragObserverGains``.

    The slow closed loop (u' = -f1 u - g theta, theta' = q_r, the state known) has the
    characteristic polynomial s^2 + (f1 + k2) s + (f1 k2 - g k1): a double pole -p_c gives
    k2 = 2 p_c - f1 and k1 = (f1 k2 - p_c^2) / g; p_c = 5.83 / settling (2 %).
    """

    k1_radps_per_mps: float
    k2_per_s: float
    controller_pole_per_s: float
    controller_settling_s: float
    observer: RotorDragObserverGains
    observer_settling_s: float

    @property
    def reference_gain_radps_per_mps(self) -> float:
        """k1 - f1 k2 / g: the reference's gain, for u -> u_r in steady state."""
        return self.k1_radps_per_mps - self.observer.f1_per_s * self.k2_per_s / self.observer.gravity_mps2


# =============================================================================================
# The whole design
# =============================================================================================
@dataclass(frozen=True)
class QuadDesignOptions:
    """Everything a user may choose; the defaults are the documented ones."""

    imu_rate_hz: float = 250.0
    delay_samples: int = 1
    roll_pitch_poles: AxisPoles = AxisPoles(20.0)
    yaw_poles: AxisPoles = AxisPoles(4.0, integral_pole_per_s=1.0)
    altitude: AltitudePD = AltitudePD()
    position: PositionPD = PositionPD()
    design_open_circuit_v: float = 3.8          # the battery the nominal thrust limits are shown for
    traditional: TraditionalGains = TraditionalGains()
    design1_settling_s: tuple[float, float] = (12.0, 48.0)    # controller, observer (paper 002 #1)
    design2_settling_s: tuple[float, float] = (3.0, 48.0)     # the controller four times faster (#2)
    position_source: str = "mocap"                            # mocap, gps or none
    barometer: bool = True                                    # an altitude gain for a barometer
    mahony: MahonyGains = MahonyGains()
    position_noise: PositionFilterNoise = PositionFilterNoise()
    # on the ground before take-off: the gyro's bias, the tilt and the barometer's zero
    calibration_s: float = 1.0
    hover_height_m: float = 1.0              # the hold reference's: take off and hover there
    # landed: within this height of the floor, and this vertical speed, for this time
    land_height_m: float = 0.05
    land_speed_mps: float = 0.15
    land_time_s: float = 0.5

    def __post_init__(self) -> None:
        if self.delay_samples not in (0, 1):
            raise QuadDesignError(f"computation delay {self.delay_samples}: 0 or 1 sample")
        for name in ("imu_rate_hz", "calibration_s", "hover_height_m", "land_height_m",
                     "land_speed_mps", "land_time_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise QuadDesignError(f"{name} {value!r}: must be > 0")
        if self.position_source not in POSITION_SOURCES:
            raise QuadDesignError(f"position source {self.position_source!r}: one of "
                                  f"{', '.join(POSITION_SOURCES)}")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.imu_rate_hz

    @property
    def calibration_samples(self) -> int:
        return int(round(self.calibration_s * self.imu_rate_hz))

    def source(self) -> PositionSource:
        """The position source the position filter is designed for; without one (``none``) its
        horizontal axes are never corrected and only the barometer's gain is used."""
        return {"mocap": MOCAP, "gps": GPS, "none": BARO}[self.position_source]


@dataclass(frozen=True)
class QuadDesign:
    """The design artefact: the airframe it is made for, its hover measured on the JSBSim model,
    the parameters and coefficients the gains come from, the gains, the attitude designs and the
    estimator designs."""

    params: QuadModelParams
    options: QuadDesignOptions
    coefficients: Paper002Coefficients
    altitude: AltitudePD                 # with the limits of the design battery (run time: measured)
    position: PositionPD
    roll: AxisDesign
    pitch: AxisDesign
    yaw: AxisDesign
    traditional: TraditionalGains
    design1: RevisitedGains
    design2: RevisitedGains
    angle_observer: AngleObserverGains
    estimator: QuadEstimatorDesign
    notes: tuple[str, ...] = field(default=())
    # what it was made from: None for a design of a parameter set alone (the laws' own tests)
    airframe: QuadParams | None = None
    hover: HoverModel | None = None
    start: QuadStart | None = None

    @property
    def dt_s(self) -> float:
        return self.options.dt_s


DESIGN_TYPES: tuple[type, ...] = (
    QuadDesign, QuadDesignOptions, AxisPoles, AxisDesign, Margins, AltitudePD, PositionPD,
    TraditionalGains, RevisitedGains, Paper002Coefficients, QuadModelParams, AngleObserverGains,
    MahonyGains, PositionFilterGains, PositionFilterNoise, PositionSource, QuadEstimatorDesign,
    RotorDragObserverGains, QuadParams, Contact, HoverModel, HoverTrim, Subsystem, QuadStart)
"""The dataclasses a ``QuadDesign`` artefact holds (for a design store's allow-list)."""
