"""The quadrotor's estimators: attitude, position/velocity, and paper 002's observers.

Run-time objects, one ``update`` per IMU sample (250 Hz), their state held in floats, each on
a frozen set of gains (designed by ``observer.quad_synthesis``):

* :class:`MahonyAttitudeEstimator` — the explicit complementary filter on SO(3) of Mahony,
  Hamel & Pflimlin 2008 (paper 002's ref. [15]): gyro integration corrected towards the
  accelerometer's "up", with gyro-bias estimation, and an *acceleration reference*: the body
  up direction is measured as f - R^T a, with a the inertial acceleration (NED) that the
  position estimator sees. Without it (a = 0) it assumes what every hover filter assumes, and
  errs by the inertial acceleration over g, low-passed at its crossover: in an unaccelerated
  flight the accelerometer reads -g exactly, rotor drag or not (paper 002 eq. 16-18 with
  u' = 0: -f1 u = g theta); in a transient it reads -f1 u while the tilt is -(u' + f1 u)/g.
* :class:`PositionVelocityFilter` — a linear Kalman filter per NED axis, (position, velocity,
  accelerometer bias), driven by the accelerometer rotated to NED, corrected by a position
  source (motion capture at 100 Hz with mm noise, or GPS at 10 Hz with m-level position and
  0.1 m/s velocity), with the steady-state gain of the source's rate.
* :class:`QuadEstimator` — the two together: the filter's acceleration is the attitude
  filter's acceleration reference while a position source is fresh (velocity aiding).
* :class:`AngleObserver` — paper 002 eq. 33, the traditional "angle estimator".
* :class:`RotorDragObserver` — paper 002 section IV-D: velocity and tilt from the
  accelerometer through the rotor drag (a_x = -f1 u), no position source.

A non-finite sample is rejected: the state is left as it was, the rejection counted, and the
last estimate returned. Frames: body FRD, world NED; accel = specific force (m/s^2, -9.81 on
z at rest), gyro = body rates (rad/s). The gains are designed by ``observer.quad_synthesis``
(SciPy): nothing here needs more than numpy, so the flight node runs them without it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Sequence

import numpy as np

from common.frames import attitude_quaternion
from common.units import G_MPS2

SETTLING_2PCT = 5.83392170191749
"""x with (1 + x) e^-x = 0.02: a double real pole p settles a step within 2 % at t = x / p."""


def _finite(values: Sequence[float]) -> bool:
    for v in values:
        if not math.isfinite(v):
            return False
    return True


def wrap_pi(angle_rad: float) -> float:
    """The angle in [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


# --- quaternions (w, x, y, z), body to NED ------------------------------------------------------
def quat_to_euler(q: Sequence[float]) -> tuple[float, float, float]:
    """(phi, theta, psi) of a unit quaternion, ZYX."""
    w, x, y, z = q
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def quat_to_dcm(q: Sequence[float]) -> tuple[tuple[float, float, float], ...]:
    """R (body to NED) as three rows."""
    w, x, y, z = q
    return ((1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
            (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
            (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)))


def dcm_from_euler(phi_rad: float, theta_rad: float, psi_rad: float) -> np.ndarray:
    """(3, 3) R (body to NED), ZYX."""
    return np.array(quat_to_dcm(attitude_quaternion(phi_rad, theta_rad, psi_rad)))


def _quat_step(q: Sequence[float], wx: float, wy: float, wz: float, dt: float) -> tuple[float, ...]:
    """q (x) exp(omega dt / 2): exact for a body rate held over dt, renormalised."""
    n = math.sqrt(wx * wx + wy * wy + wz * wz)
    half = 0.5 * n * dt
    if n > 1e-12:
        s = math.sin(half) / n
        dw, dx, dy, dz = math.cos(half), wx * s, wy * s, wz * s
    else:
        dw, dx, dy, dz = 1.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt
    w, x, y, z = q
    r = (w * dw - x * dx - y * dy - z * dz, w * dx + x * dw + y * dz - z * dy,
         w * dy - x * dz + y * dw + z * dx, w * dz + x * dy - y * dx + z * dw)
    norm = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3])
    return (r[0] / norm, r[1] / norm, r[2] / norm, r[3] / norm)


def tilt_from_accel(accel_mps2: Sequence[float]) -> tuple[float, float]:
    """(phi, theta) from a specific force at rest: f = R^T (0, 0, -g) (paper 002 eq. 25)."""
    fx, fy, fz = accel_mps2
    return math.atan2(-fy, -fz), math.atan2(fx, math.sqrt(fy * fy + fz * fz))


# --- rest calibration ---------------------------------------------------------------------------
class RestCalibration:
    """Mean gyro and accelerometer over samples taken at rest (on the ground before take-off).

    The gyro mean is the gyro bias (the IMU's turn-on bias is about 0.05 deg/s a axis: left in,
    it would bias paper 002's observers by metres per second, see ``RotorDragObserver``); the
    accelerometer mean gives the initial tilt.
    """

    def __init__(self) -> None:
        self._n = 0
        self._sum = [0.0] * 6

    def add(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float]) -> bool:
        """Add one sample; False (and nothing added) when it is not finite."""
        values = (*accel_mps2, *gyro_radps)
        if len(values) != 6 or not _finite(values):
            return False
        self._n += 1
        self._sum = [s + v for s, v in zip(self._sum, values)]
        return True

    @property
    def count(self) -> int:
        return self._n

    @property
    def gyro_bias_radps(self) -> tuple[float, float, float]:
        if self._n == 0:
            return (0.0, 0.0, 0.0)
        return tuple(s / self._n for s in self._sum[3:])   # type: ignore[return-value]

    @property
    def accel_mean_mps2(self) -> tuple[float, float, float]:
        if self._n == 0:
            return (0.0, 0.0, -G_MPS2)
        return tuple(s / self._n for s in self._sum[:3])   # type: ignore[return-value]


# --- attitude -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class MahonyGains:
    """Gains of the explicit complementary filter (Mahony et al. 2008, eq. 32 there).

    omega = gyro - b + kp e, b' = -ki e, e = v_meas x v_pred (unit vectors). For small errors the
    tilt error obeys e' = -kp e - b~ and b~' = ki e: s^2 + kp s + ki, here poles -0.044 and -0.456
    1/s (kp 0.5 rad/s, ki 0.02 rad/s^2): the accelerometer corrects the tilt over about 2 s, the
    gyro bias over about 20 s. The first ``acquisition_s`` use ``acquisition_kp_per_s`` and no
    bias integration (from the first sample's tilt to the filter's own in a fraction of a second).
    """

    kp_per_s: float = 0.5
    ki_per_s2: float = 0.02
    acquisition_kp_per_s: float = 5.0
    acquisition_s: float = 1.0
    heading_kp_per_s: float = 0.5
    accel_gate: float = 0.25          # no correction when | |f - R^T a| - g | > gate g
    bias_limit_radps: float = 0.1

    def __post_init__(self) -> None:
        for name in ("kp_per_s", "ki_per_s2", "acquisition_kp_per_s", "acquisition_s",
                     "heading_kp_per_s", "accel_gate", "bias_limit_radps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"Mahony gain {name} = {v!r}: finite and >= 0")

    def error_poles_per_s(self) -> tuple[float, float]:
        """Roots of s^2 + kp s + ki (the small-error tilt and bias dynamics)."""
        r = np.roots([1.0, self.kp_per_s, self.ki_per_s2])
        return tuple(sorted(float(x.real) for x in r))   # type: ignore[return-value]


class AttitudeEstimate(NamedTuple):
    """Attitude and body rates; the quaternion body to NED."""

    qw: float
    qx: float
    qy: float
    qz: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    p_radps: float             # gyro minus the estimated bias
    q_radps: float
    r_radps: float
    gyro_bias_radps: tuple[float, float, float]
    valid: bool                # False until the first finite sample


class MahonyAttitudeEstimator:
    """One ``update`` per IMU sample (see the module docstring and :class:`MahonyGains`)."""

    def __init__(self, gains: MahonyGains, dt_s: float,
                 gyro_bias_radps: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt {dt_s!r} s: must be > 0")
        self.gains = gains
        self.dt_s = dt_s
        self._q: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0)
        self._b = [float(x) for x in gyro_bias_radps]
        self._t = 0.0
        self._started = False
        self.rejected = 0
        self._last = AttitudeEstimate(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                      tuple(self._b), False)   # type: ignore[arg-type]

    def reset(self, phi_rad: float, theta_rad: float, psi_rad: float) -> None:
        """Start from this attitude (e.g. the rest calibration's tilt and a known heading)."""
        self._q = attitude_quaternion(phi_rad, theta_rad, psi_rad)
        self._started = True

    @property
    def quaternion(self) -> tuple[float, ...]:
        return self._q

    def carry_on_from(self, other: MahonyAttitudeEstimator) -> None:
        """Another filter's state (its attitude, bias, time), with this one's gains."""
        self._q, self._b, self._t = other._q, list(other._b), other._t
        self._started, self._last = other._started, other._last

    def update(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float],
               accel_ref_ned_mps2: Sequence[float] | None = None,
               heading_rad: float | None = None) -> AttitudeEstimate:
        """One sample: ``accel_mps2`` specific force and ``gyro_radps`` body rates (3 each);
        ``accel_ref_ned_mps2`` the inertial acceleration (NED) when known (else 0 is assumed);
        ``heading_rad`` a heading measurement (motion capture, magnetometer) when there is one.
        A non-finite accel or gyro sample is rejected; a non-finite reference or heading is
        ignored."""
        fx, fy, fz = accel_mps2
        gx, gy, gz = gyro_radps
        if not _finite((fx, fy, fz, gx, gy, gz)):
            self.rejected += 1
            return self._last
        gains, dt = self.gains, self.dt_s
        if not self._started:
            phi, theta = tilt_from_accel((fx, fy, fz))
            psi = heading_rad if heading_rad is not None and math.isfinite(heading_rad) else 0.0
            self._q = attitude_quaternion(phi, theta, psi)
            self._started = True
        acquiring = self._t < gains.acquisition_s
        kp = gains.acquisition_kp_per_s if acquiring else gains.kp_per_s
        R = quat_to_dcm(self._q)
        ex = ey = ez = 0.0
        # the measured up direction: f - R^T a (a the inertial acceleration, NED)
        dx, dy, dz = fx, fy, fz
        if accel_ref_ned_mps2 is not None and _finite(accel_ref_ned_mps2):
            ax, ay, az = accel_ref_ned_mps2
            dx -= R[0][0] * ax + R[1][0] * ay + R[2][0] * az
            dy -= R[0][1] * ax + R[1][1] * ay + R[2][1] * az
            dz -= R[0][2] * ax + R[1][2] * ay + R[2][2] * az
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n > 0.0 and abs(n - G_MPS2) <= gains.accel_gate * G_MPS2:
            vx, vy, vz = dx / n, dy / n, dz / n
            # predicted up: R^T (0, 0, -1)
            px, py, pz = -R[2][0], -R[2][1], -R[2][2]
            ex, ey, ez = vy * pz - vz * py, vz * px - vx * pz, vx * py - vy * px
        wx, wy, wz = kp * ex, kp * ey, kp * ez
        if heading_rad is not None and math.isfinite(heading_rad):
            psi_hat = math.atan2(R[1][0], R[0][0])
            e_psi = wrap_pi(heading_rad - psi_hat) * gains.heading_kp_per_s
            # a rotation about NED down, in body axes: R^T (0, 0, 1)
            wx += e_psi * R[2][0]
            wy += e_psi * R[2][1]
            wz += e_psi * R[2][2]
        b = self._b
        if not acquiring:
            # the bias integrates the whole correction (tilt and heading), in rad/s per unit kp
            lim = gains.bias_limit_radps
            ki_dt = gains.ki_per_s2 * dt / kp if kp > 0.0 else 0.0
            b = [min(max(b[0] - ki_dt * wx, -lim), lim), min(max(b[1] - ki_dt * wy, -lim), lim),
                 min(max(b[2] - ki_dt * wz, -lim), lim)]
            self._b = b
        p, q, r = gx - b[0], gy - b[1], gz - b[2]
        self._q = _quat_step(self._q, p + wx, q + wy, r + wz, dt)
        self._t += dt
        phi, theta, psi = quat_to_euler(self._q)
        self._last = AttitudeEstimate(*self._q, phi, theta, psi, p, q, r, (b[0], b[1], b[2]), True)
        return self._last


# --- position and velocity ----------------------------------------------------------------------
@dataclass(frozen=True)
class PositionSource:
    """A position source as the filter is designed for it (per NED axis: N, E, D)."""

    name: str
    rate_hz: float
    position_sigma_m: tuple[float, float, float]
    velocity_sigma_mps: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        values = (self.rate_hz, *self.position_sigma_m, *(self.velocity_sigma_mps or ()))
        if not all(math.isfinite(v) and v > 0.0 for v in values):
            raise ValueError(f"position source {self.name}: rate and sigmas must be finite and > 0")


MOCAP = PositionSource("mocap", 100.0, (0.001, 0.001, 0.001))
"""Indoor motion capture (ODOMETRY / ATT_POS_MOCAP): 100 Hz, mm noise."""
GPS = PositionSource("gps", 10.0, (1.5, 1.5, 3.0), (0.1, 0.1, 0.1))
"""HIL_GPS as ``sitl.plant_process`` makes it: 10 Hz, 1.5 m / 3 m (a slow Gauss-Markov error,
treated as white), velocity 0.1 m/s."""
BARO = PositionSource("baro", 50.0, (1.0, 1.0, 0.25))
"""The barometer as altitude (only its down axis is used): 50 Hz, 0.03 hPa = 0.25 m."""


@dataclass(frozen=True)
class PositionFilterNoise:
    """Process noise of the per-axis model p' = v, v' = a_meas - b + w_a, b' = w_b."""

    # the accelerometer's error after rotation to NED: noise, tilt error, vibration
    accel_psd_m2ps3: float = 0.05 ** 2
    bias_psd_m2ps5: float = 1e-3         # the accelerometer bias (and tilt error) random walk


@dataclass(frozen=True)
class PositionFilterGains:
    """Per-axis steady-state Kalman gains (filter form, applied at each measurement)."""

    source: PositionSource
    imu_dt_s: float
    gains: tuple[np.ndarray, np.ndarray, np.ndarray]      # (3, m) per axis, m = 1 or 2
    prior_covariances: tuple[np.ndarray, np.ndarray, np.ndarray]
    error_poles_per_s: tuple[np.ndarray, np.ndarray, np.ndarray]   # of one measurement period


class PositionVelocityFilter:
    """Per NED axis (position, velocity, accelerometer bias): ``predict`` each IMU sample with the
    accelerometer in NED (R f + g), ``correct`` when the source gives a fix."""

    def __init__(self, gains: PositionFilterGains, altitude: PositionFilterGains | None = None) -> None:
        self.design = gains
        self.altitude_design = altitude
        self.dt_s = gains.imu_dt_s
        self._x = [[0.0, 0.0, 0.0] for _ in range(3)]
        self._k = [g.tolist() for g in gains.gains]
        self._k_alt = altitude.gains[2].tolist() if altitude is not None else None
        self._init = [False, False, False]
        self.accel_ned_mps2 = (0.0, 0.0, 0.0)   # the last prediction's acceleration, bias removed
        self.rejected = 0

    @property
    def initialised(self) -> bool:
        """A position fix has initialised the horizontal axes."""
        return self._init[0] and self._init[1]

    def carry_on_from(self, other: PositionVelocityFilter) -> None:
        """Another filter's state (per axis: position, velocity, bias), with this one's gains."""
        self._x = [list(x) for x in other._x]
        self._init = list(other._init)
        self.accel_ned_mps2 = other.accel_ned_mps2

    def predict(self, accel_ned_mps2: Sequence[float]) -> None:
        """One IMU period with the inertial acceleration measured (NED, m/s^2, gravity removed)."""
        if not _finite(accel_ned_mps2):
            self.rejected += 1
            return
        dt = self.dt_s
        out = []
        for x, a in zip(self._x, accel_ned_mps2):
            acc = a - x[2]
            x[0] += dt * x[1] + 0.5 * dt * dt * acc
            x[1] += dt * acc
            out.append(acc)
        self.accel_ned_mps2 = (out[0], out[1], out[2])

    def correct(self, position_ned_m: Sequence[float],
                velocity_ned_mps: Sequence[float] | None = None, age_s: float = 0.0,
                axes: Sequence[int] = (0, 1, 2)) -> bool:
        """A fix: position (and velocity, when the design has it) measured ``age_s`` before the
        filter's time (the filter's position then was x - age v: the residual is taken against
        it), on the NED ``axes`` given (a GPS's down left to the barometer); False when
        rejected."""
        with_vel = self.design.source.velocity_sigma_mps is not None
        values = (*position_ned_m, *(() if velocity_ned_mps is None else velocity_ned_mps), age_s)
        if not _finite(values) or len(position_ned_m) != 3 or (with_vel and velocity_ned_mps is None):
            self.rejected += 1
            return False
        for i in axes:
            x, K = self._x[i], self._k[i]
            if not self._init[i]:
                x[0] = float(position_ned_m[i])
                x[1] = float(velocity_ned_mps[i]) if with_vel else 0.0
                self._init[i] = True
                continue
            r0 = position_ned_m[i] - (x[0] - age_s * x[1])
            if with_vel:
                r1 = velocity_ned_mps[i] - x[1]
                for j in range(3):
                    x[j] += K[j][0] * r0 + K[j][1] * r1
            else:
                for j in range(3):
                    x[j] += K[j][0] * r0
        return True

    def correct_down(self, down_m: float) -> bool:
        """An altitude fix (barometer, as NED down) with the altitude design's gain; False when
        rejected or when the filter has no altitude design."""
        if self._k_alt is None or not math.isfinite(down_m):
            self.rejected += 1
            return False
        x = self._x[2]
        if not self._init[2]:
            x[0], x[1] = float(down_m), 0.0
            self._init[2] = True
            return True
        r0 = down_m - x[0]
        for j in range(3):
            x[j] += self._k_alt[j][0] * r0
        return True

    @property
    def position_ned_m(self) -> tuple[float, float, float]:
        return (self._x[0][0], self._x[1][0], self._x[2][0])

    @property
    def velocity_ned_mps(self) -> tuple[float, float, float]:
        return (self._x[0][1], self._x[1][1], self._x[2][1])

    @property
    def accel_bias_ned_mps2(self) -> tuple[float, float, float]:
        return (self._x[0][2], self._x[1][2], self._x[2][2])


class QuadEstimate(NamedTuple):
    """What the laws read: NED position and velocity, body velocity, attitude, body rates."""

    north_m: float
    east_m: float
    down_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    u_mps: float
    v_mps: float
    w_mps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    accel_ned_mps2: tuple[float, float, float]
    position_valid: bool


@dataclass(frozen=True)
class QuadEstimatorDesign:
    mahony: MahonyGains
    position: PositionFilterGains
    altitude: PositionFilterGains | None = None   # a barometer's down-axis gain (``BARO``)
    aiding_timeout_s: float = 0.5    # no acceleration reference when the last fix is older
    gravity_mps2: float = G_MPS2     # what the accelerometer reads at rest: added back in NED


class QuadEstimator:
    """Attitude and position together: ``update(accel, gyro, fix...)`` once per IMU sample.

    Order in a sample: the attitude filter (with the position filter's last acceleration as
    reference while a fix is fresher than ``aiding_timeout_s``), then the position filter's
    prediction with the accelerometer rotated by the new attitude, then its correction when a
    fix came with the sample.
    """

    def __init__(self, design: QuadEstimatorDesign,
                 gyro_bias_radps: Sequence[float] = (0.0, 0.0, 0.0),
                 acceleration_reference: bool = True) -> None:
        """``acceleration_reference`` False: the attitude filter assumes the hover (no
        acceleration reference, the traditional tilt from the accelerometer)."""
        self.design = design
        dt = design.position.imu_dt_s
        self.attitude = MahonyAttitudeEstimator(design.mahony, dt, gyro_bias_radps)
        self.position = PositionVelocityFilter(design.position, design.altitude)
        self.acceleration_reference = acceleration_reference
        self._gravity = design.gravity_mps2
        self._since_fix = math.inf
        self.rejected = 0
        self._last: QuadEstimate | None = None

    def carry_on_from(self, other: QuadEstimator) -> None:
        """Another estimator's state (its filters'), with this one's gains."""
        self.attitude.carry_on_from(other.attitude)
        self.position.carry_on_from(other.position)
        self._since_fix, self._last = other._since_fix, other._last

    def update(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float],
               position_ned_m: Sequence[float] | None = None,
               velocity_ned_mps: Sequence[float] | None = None,
               heading_rad: float | None = None,
               altitude_down_m: float | None = None, fix_age_s: float = 0.0,
               fix_axes: Sequence[int] = (0, 1, 2)) -> QuadEstimate:
        """One IMU sample, and what came with it: the position source's fix (mocap: position;
        GPS: position and velocity) measured ``fix_age_s`` before this sample, on ``fix_axes``,
        a heading (mocap's, or the magnetometer's tilt-compensated), a barometric altitude as NED
        down (m). Returns the estimate at this sample's time."""
        if not _finite((*accel_mps2, *gyro_radps)):
            self.rejected += 1
            if self._last is not None:
                return self._last
            return QuadEstimate(*(math.nan,) * 15, (math.nan,) * 3, False)   # type: ignore[arg-type]
        dt = self.attitude.dt_s
        aiding = (self.acceleration_reference and self.position.initialised
                  and self._since_fix <= self.design.aiding_timeout_s)
        att = self.attitude.update(accel_mps2, gyro_radps,
                                   self.position.accel_ned_mps2 if aiding else None, heading_rad)
        R = quat_to_dcm(self.attitude.quaternion)
        fx, fy, fz = accel_mps2
        a_ned = (R[0][0] * fx + R[0][1] * fy + R[0][2] * fz,
                 R[1][0] * fx + R[1][1] * fy + R[1][2] * fz,
                 R[2][0] * fx + R[2][1] * fy + R[2][2] * fz + self._gravity)
        self.position.predict(a_ned)
        self._since_fix += dt
        if position_ned_m is not None and self.position.correct(position_ned_m, velocity_ned_mps,
                                                                fix_age_s, fix_axes):
            self._since_fix = fix_age_s
        if altitude_down_m is not None:
            self.position.correct_down(altitude_down_m)
        n, e, d = self.position.position_ned_m
        vn, ve, vd = self.position.velocity_ned_mps
        u = R[0][0] * vn + R[1][0] * ve + R[2][0] * vd
        v = R[0][1] * vn + R[1][1] * ve + R[2][1] * vd
        w = R[0][2] * vn + R[1][2] * ve + R[2][2] * vd
        self._last = QuadEstimate(n, e, d, vn, ve, vd, u, v, w, att.phi_rad, att.theta_rad, att.psi_rad,
                                  att.p_radps, att.q_radps, att.r_radps, self.position.accel_ned_mps2,
                                  self.position.initialised)
        return self._last


# --- paper 002 ----------------------------------------------------------------------------------
class TiltEstimate(NamedTuple):
    theta_rad: float
    phi_rad: float


@dataclass(frozen=True)
class AngleObserverGains:
    """Paper 002 eq. 33: theta^' = g_y + l (a_x / g - theta^), and its lateral twin
    phi^' = g_x + l (-a_y / g - phi^) (eq. 25). The paper's slow observer l = 1/12 1/s."""

    l_per_s: float = 1.0 / 12.0
    gravity_mps2: float = G_MPS2

    def __post_init__(self) -> None:
        if not (math.isfinite(self.l_per_s) and self.l_per_s > 0.0):
            raise ValueError(f"angle observer gain {self.l_per_s!r}: must be > 0")


class AngleObserver:
    """Eq. 33 discretised exactly at the IMU period (its inputs held over the period).

    ``update`` returns the estimate for the next sample's time (predictor form)."""

    def __init__(self, gains: AngleObserverGains, dt_s: float,
                 gyro_bias_radps: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.gains = gains
        self.dt_s = dt_s
        lt = gains.l_per_s * dt_s
        self._a = math.exp(-lt)
        self._b = -math.expm1(-lt) / gains.l_per_s     # (1 - e^-lT) / l
        self.gyro_bias_radps = tuple(float(x) for x in gyro_bias_radps)
        self._theta = 0.0
        self._phi = 0.0
        self.rejected = 0

    def carry_on_from(self, other: AngleObserver) -> None:
        self.gyro_bias_radps, self._theta, self._phi = other.gyro_bias_radps, other._theta, other._phi

    def update(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float]) -> TiltEstimate:
        fx, fy, _ = accel_mps2[0], accel_mps2[1], accel_mps2[2]
        gx, gy = gyro_radps[0], gyro_radps[1]
        if not _finite((fx, fy, accel_mps2[2], gx, gy, gyro_radps[2])):
            self.rejected += 1
            return TiltEstimate(self._theta, self._phi)
        l, g = self.gains.l_per_s, self.gains.gravity_mps2
        bx, by, _ = self.gyro_bias_radps
        self._theta = self._a * self._theta + self._b * ((gy - by) + l * fx / g)
        self._phi = self._a * self._phi + self._b * ((gx - bx) - l * fy / g)
        return TiltEstimate(self._theta, self._phi)


class DragEstimate(NamedTuple):
    """Paper 002 section IV-D: body velocity and tilt from the accelerometer through the drag."""

    u_mps: float
    v_mps: float
    theta_rad: float
    phi_rad: float


@dataclass(frozen=True)
class RotorDragObserverGains:
    """u^' = -f1 u^ - g theta^ + l1 (a_x + f1 u^), theta^' = g_y + l2 (a_x + f1 u^) (section IV-D),
    and the lateral twin (v, phi) with a_y, g_x and the signs of eq. 19-22's lateral subsystem.

    The error (u^ - u, theta^ - theta) obeys s^2 + f1 (1 - l1) s + g f1 l2: with a double pole
    -p (2 % settling of a step-like error in 5.83 / p), l1 = 1 - 2 p / f1, l2 = p^2 / (g f1)
    (``observer.quad_synthesis.design_rotor_drag_observer``).
    """

    f1_per_s: float
    l1: float
    l2_rad_per_m: float
    pole_per_s: float
    gravity_mps2: float
    dt_s: float
    # the observer on (u^, theta^) and its inputs (g_y, a_x), exact ZOH at dt_s: made of the
    # above, so left out of the comparison
    Ad: np.ndarray = field(compare=False)    # (2, 2)
    Bd: np.ndarray = field(compare=False)    # (2, 2)

    def error_poles_per_s(self) -> np.ndarray:
        f1, g = self.f1_per_s, self.gravity_mps2
        return np.roots([1.0, f1 * (1.0 - self.l1), g * f1 * self.l2_rad_per_m])

    def continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """(A_o, B_o) of the longitudinal observer on (u^, theta^) with input (g_y, a_x)."""
        return rotor_drag_observer_matrices(self.f1_per_s, self.gravity_mps2, self.l1, self.l2_rad_per_m)


def rotor_drag_observer_matrices(f1_per_s: float, gravity_mps2: float, l1: float,
                                 l2_rad_per_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_o, B_o) of section IV-D's longitudinal observer on (u^, theta^), input (g_y, a_x)."""
    f1, g = f1_per_s, gravity_mps2
    return (np.array([[-f1 + l1 * f1, -g], [l2_rad_per_m * f1, 0.0]]),
            np.array([[0.0, l1], [1.0, l2_rad_per_m]]))


class RotorDragObserver:
    """Section IV-D's observer for both axes, discretised exactly at the IMU period (inputs held
    over the period); ``update`` returns the estimate for the next sample's time.

    Its steady errors: a gyro bias b gives u^ - u = -b / (l2 f1) = -g b / p^2 (0.58 m/s for
    0.05 deg/s with the 48 s observer), so the gyro must be calibrated at rest
    (``gyro_bias_radps``, :class:`RestCalibration`); an accelerometer bias b_a gives -b_a / f1
    (0.04 m/s for 0.01 m/s^2)."""

    def __init__(self, gains: RotorDragObserverGains, dt_s: float,
                 gyro_bias_radps: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        if dt_s != gains.dt_s:
            raise ValueError(f"the rotor-drag observer is discretised at {gains.dt_s} s, not {dt_s} s")
        self.gains = gains
        self.dt_s = dt_s
        self._ad = gains.Ad.tolist()
        self._bd = gains.Bd.tolist()
        self.gyro_bias_radps = tuple(float(x) for x in gyro_bias_radps)
        self._lon = [0.0, 0.0]   # u, theta
        self._lat = [0.0, 0.0]   # v, -phi (the lateral subsystem is the longitudinal one with v, -phi)
        self.rejected = 0

    def carry_on_from(self, other: RotorDragObserver) -> None:
        self.gyro_bias_radps = other.gyro_bias_radps
        self._lon, self._lat = list(other._lon), list(other._lat)

    def update(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float]) -> DragEstimate:
        fx, fy, fz = accel_mps2
        gx, gy, gz = gyro_radps
        if not _finite((fx, fy, fz, gx, gy, gz)):
            self.rejected += 1
            return self.estimate()
        (a00, a01), (a10, a11) = self._ad
        (b00, b01), (b10, b11) = self._bd
        bx, by, _ = self.gyro_bias_radps
        u, th = self._lon
        self._lon = [a00 * u + a01 * th + b00 * (gy - by) + b01 * fx,
                     a10 * u + a11 * th + b10 * (gy - by) + b11 * fx]
        # lateral: v' = -f1 v + g phi, a_y = -f1 v, phi' = p: with psi_ = -phi it reads
        # v' = -f1 v - g psi_, psi_' = -p: the longitudinal observer on (v, -phi) fed (-g_x, a_y)
        v, mphi = self._lat
        self._lat = [a00 * v + a01 * mphi + b00 * -(gx - bx) + b01 * fy,
                     a10 * v + a11 * mphi + b10 * -(gx - bx) + b11 * fy]
        return self.estimate()

    def estimate(self) -> DragEstimate:
        return DragEstimate(self._lon[0], self._lat[0], self._lon[1], -self._lat[1])
