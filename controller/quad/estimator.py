"""The quadrotor's estimator as the flight controller's: its sensors in, one state estimate out.

:class:`QuadStateEstimator` takes each IMU sample with what came with it
(``controller.flight_controller.Aiding``: the barometer and magnetometer, the position source's
fix, the battery's voltage) and runs, on the estimators of ``observer.quad``:

1. **On the ground, a rest calibration** (the design's ``calibration_s``, the flight
   controller's warm-up, motors off): the gyro's bias (the mean rate), the tilt (the mean
   specific force), the barometer's zero (its mean pressure altitude is the floor's, the CG
   ``rest_height_m`` above it), GPS's origin (its mean horizontal fix is where the aircraft
   rests, as PX4's EKF2 sets its local origin at the fix it starts from: positions then carry
   the GPS error's drift since the rest, not the error itself) and the heading (motion
   capture's, else the magnetometer's).
2. Then, each sample: the attitude and position filter (``QuadEstimator``: Mahony with the
   position filter's acceleration as reference for the ``aided`` kind, the hover assumption for
   ``unaided``), corrected by the position source: motion capture's position (mm) and heading;
   GPS's horizontal position and velocity (its vertical, metres of error, is left to the
   barometer); the barometer for the height whenever there is no motion capture; the
   magnetometer for the heading when there is no motion capture. A fix is compared with the
   state of its own time (it follows the sample before over the link: its age is the sample's
   time less its own). Beside them, paper 002's two observers on the same samples, with the
   calibrated gyro: eq. 33's angle observer and section IV-D's rotor-drag observer (velocity from
   the accelerometer alone), which the velocity laws fly on.
3. The battery's terminal voltage, the latest the power module measured: the laws invert the
   motors through it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

from common.earth import HOME_ALT_M, MAG_NED_GAUSS, local_ned_m
from controller.flight_controller import Aiding
from controller.quad.design import QuadDesign
from observer.quad import (
    AngleObserver, DragEstimate, QuadEstimate, QuadEstimator, RestCalibration, RotorDragObserver,
    TiltEstimate, quat_to_dcm, tilt_from_accel, wrap_pi,
)

ESTIMATORS = ("aided", "unaided")
"""``aided``: the attitude filter's tilt corrected with the position source's accelerations;
``unaided``: the hover assumption (the accelerometer's specific force taken as -g)."""

_DECLINATION_RAD = math.atan2(MAG_NED_GAUSS[1], MAG_NED_GAUSS[0])


class QuadState(NamedTuple):
    """The estimate the laws fly on: the attitude and position filter's (``nav``: NED position
    and velocity, body velocity, attitude, bias-corrected rates, NED acceleration), paper 002's
    two observers', the battery's measured voltage, and whether the rest calibration is done."""

    nav: QuadEstimate
    drag: DragEstimate
    tilt: TiltEstimate
    battery_v: float
    calibrated: bool


def _still(down_m: float, phi_rad: float = 0.0, theta_rad: float = 0.0, psi_rad: float = 0.0,
           rates: Sequence[float] = (0.0, 0.0, 0.0), north_east: Sequence[float] = (0.0, 0.0),
           valid: bool = False) -> QuadEstimate:
    """The navigation estimate of an aircraft at rest."""
    return QuadEstimate(north_east[0], north_east[1], down_m, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, phi_rad, theta_rad,
                        psi_rad, *rates, (0.0, 0.0, 0.0), valid)


NAN_STATE = QuadState(QuadEstimate(*(math.nan,) * 15, (math.nan,) * 3, False),  # type: ignore[arg-type]
                      DragEstimate(*(math.nan,) * 4), TiltEstimate(math.nan, math.nan), math.nan, False)
"""What a diverged estimator's estimate is logged as."""


def divergence(state: QuadState) -> str | None:
    """None while the state's position, velocity, attitude and rates are numbers."""
    nav = state.nav
    for i in range(15):
        if not math.isfinite(nav[i]):
            return f"{QuadEstimate._fields[i]} is {nav[i]}"
    return None


def _gps_ned_m(fix: Any) -> tuple[float, float, float]:
    """A GPS fix in the field's local NED frame (m)."""
    return local_ned_m(fix.lat_deg, fix.lon_deg, fix.alt_msl_m - HOME_ALT_M)


def mocap_heading_rad(quaternion: Sequence[float]) -> float:
    """The heading (ZYX yaw) of a body-to-NED quaternion (w, x, y, z)."""
    w, x, y, z = quaternion
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def magnetometer_heading_rad(mag_gauss: Sequence[float], quaternion: Sequence[float]) -> float:
    """The heading the magnetometer measures, tilt-compensated by the attitude ``quaternion``
    (body to NED, its heading the estimate's): the field rotated to NED with the estimated
    attitude points away from magnetic north by the heading's error (the declination known)."""
    R = quat_to_dcm(quaternion)
    mx, my, mz = mag_gauss
    north = R[0][0] * mx + R[0][1] * my + R[0][2] * mz
    east = R[1][0] * mx + R[1][1] * my + R[1][2] * mz
    return wrap_pi(mocap_heading_rad(quaternion) - (math.atan2(east, north) - _DECLINATION_RAD))


class QuadStateEstimator:
    """The flight controller's estimator of the quadrotor (module docstring)."""

    def __init__(self, design: QuadDesign, kind: str = ESTIMATORS[0], law: str = "cascade") -> None:
        """``law``: the law that flies, whose rotor-drag observer (design #1's or #2's) runs."""
        if kind not in ESTIMATORS:
            raise ValueError(f"estimator {kind!r}: one of {', '.join(ESTIMATORS)}")
        self.design = design
        self.kind = kind
        o = design.options
        self._source = o.position_source
        self._dt = o.dt_s
        self._calibration_samples = o.calibration_samples
        self._rest_down_m = -(design.start.rest_height_m if design.start is not None else 0.0)
        self._cal = RestCalibration()
        self._baro_sum, self._baro_n = 0.0, 0
        self._gps_sum_m, self._gps_n = (0.0, 0.0), 0
        self._gps_origin_m = (0.0, 0.0)       # north, east of the rest's mean fix
        self._mag_sum = [0.0, 0.0, 0.0]
        self._mag_n = 0
        self._fix: Any = None                 # the last fix during the calibration
        self._heading_fix: float | None = None
        self._baro_zero_m: float | None = None
        self._battery_v = math.nan
        self._nav: QuadEstimator | None = None
        self._angle: AngleObserver | None = None
        self._drag: RotorDragObserver | None = None
        self._drag_gains = (design.design2 if law == "design2" else design.design1).observer
        self._last = QuadState(_still(self._rest_down_m), DragEstimate(0.0, 0.0, 0.0, 0.0),
                               TiltEstimate(0.0, 0.0), math.nan, False)

    def estimate(self) -> QuadState:
        return self._last

    def carry_on_from(self, other: QuadStateEstimator) -> None:
        """Another design's estimator hands over (a re-design in flight): its calibration and
        its filters' states, run on from here with this design's gains."""
        self._cal, self._fix, self._heading_fix = other._cal, other._fix, other._heading_fix
        self._baro_sum, self._baro_n, self._baro_zero_m = other._baro_sum, other._baro_n, other._baro_zero_m
        self._mag_sum, self._mag_n = list(other._mag_sum), other._mag_n
        self._gps_sum_m, self._gps_n, self._gps_origin_m = other._gps_sum_m, other._gps_n, other._gps_origin_m
        self._battery_v, self._last = other._battery_v, other._last
        if other._nav is not None:
            self._start()
            self._nav.carry_on_from(other._nav)
            self._angle.carry_on_from(other._angle)
            self._drag.carry_on_from(other._drag)

    @property
    def calibrated(self) -> bool:
        return self._nav is not None

    def update(self, accel_mps2: Sequence[float], gyro_radps: Sequence[float], command: Any,
               aiding: Aiding | None) -> QuadState:
        """One IMU sample, the command flown while it was measured (unread: the estimators
        read the sensors alone), and what came with it."""
        if aiding is None:
            aiding = Aiding(0)
        if aiding.battery is not None:
            self._battery_v = aiding.battery.voltage_v
        if self._nav is None:
            self._last = self._calibrate(accel_mps2, gyro_radps, aiding)
        else:
            self._last = self._fly(accel_mps2, gyro_radps, aiding)
        return self._last

    # --- on the ground ----------------------------------------------------------------------
    def _calibrate(self, accel: Sequence[float], gyro: Sequence[float], aiding: Aiding) -> QuadState:
        self._cal.add(accel, gyro)
        if aiding.pressure_altitude_m is not None:
            self._baro_sum += aiding.pressure_altitude_m
            self._baro_n += 1
        if aiding.mag_gauss is not None:
            self._mag_sum = [s + m for s, m in zip(self._mag_sum, aiding.mag_gauss)]
            self._mag_n += 1
        if self._source == "gps" and aiding.gps is not None:
            north_m, east_m, _ = _gps_ned_m(aiding.gps)
            self._gps_sum_m = (self._gps_sum_m[0] + north_m, self._gps_sum_m[1] + east_m)
            self._gps_n += 1
            self._gps_origin_m = (self._gps_sum_m[0] / self._gps_n, self._gps_sum_m[1] / self._gps_n)
        fix = self._position_fix(aiding)
        if fix is not None:
            self._fix = fix
        if aiding.mocap is not None:
            self._heading_fix = mocap_heading_rad(aiding.mocap.quaternion)
        if self._cal.count >= self._calibration_samples:
            self._start()
            return self._fly(accel, gyro, Aiding(aiding.time_usec, battery=aiding.battery))
        phi, theta = tilt_from_accel(self._cal.accel_mean_mps2)
        rates = [g - b for g, b in zip(gyro, self._cal.gyro_bias_radps)]
        n, e, d = (self._fix[0] if self._fix is not None else (0.0, 0.0, self._rest_down_m))
        psi = self._heading_fix if self._heading_fix is not None else 0.0
        return QuadState(_still(d, phi, theta, psi, rates, (n, e), self._fix is not None),
                         DragEstimate(0.0, 0.0, 0.0, 0.0), TiltEstimate(0.0, 0.0), self._battery_v, False)

    def _start(self) -> None:
        """The calibration is done: the estimators start from it."""
        d = self.design
        bias = self._cal.gyro_bias_radps
        phi, theta = tilt_from_accel(self._cal.accel_mean_mps2)
        nav = QuadEstimator(d.estimator, bias, acceleration_reference=self.kind == "aided")
        if self._heading_fix is not None:
            psi = self._heading_fix
        elif self._mag_n:
            nav.attitude.reset(phi, theta, 0.0)
            psi = magnetometer_heading_rad([s / self._mag_n for s in self._mag_sum], nav.attitude.quaternion)
        else:
            psi = 0.0
        nav.attitude.reset(phi, theta, psi)
        if self._baro_n:
            self._baro_zero_m = self._baro_sum / self._baro_n
            nav.position.correct_down(self._rest_down_m)
        if self._fix is not None:
            position, velocity, _, axes = self._fix
            nav.position.correct(position, velocity, 0.0, axes)
        self._nav = nav
        self._angle = AngleObserver(d.angle_observer, self._dt, bias)
        self._drag = RotorDragObserver(self._drag_gains, self._dt, bias)

    # --- in flight --------------------------------------------------------------------------
    def _position_fix(self, aiding: Aiding) -> tuple | None:
        """(position NED, velocity NED or None, age s, axes) of the position source's fix that
        came with the sample, or None."""
        if self._source == "mocap" and aiding.mocap is not None:
            fix = aiding.mocap
            return fix.position_ned_m, None, (aiding.time_usec - fix.time_usec) * 1e-6, (0, 1, 2)
        if self._source == "gps" and aiding.gps is not None:
            g = aiding.gps
            north_m, east_m, down_m = _gps_ned_m(g)
            origin_n, origin_e = self._gps_origin_m
            return ((north_m - origin_n, east_m - origin_e, down_m), g.vel_ned_mps,
                    (aiding.time_usec - g.time_usec) * 1e-6, (0, 1))
        return None

    def _fly(self, accel: Sequence[float], gyro: Sequence[float], aiding: Aiding) -> QuadState:
        nav = self._nav
        fix = self._position_fix(aiding)
        position = velocity = None
        age, axes = 0.0, (0, 1, 2)
        if fix is not None:
            position, velocity, age, axes = fix
        heading = None
        if aiding.mocap is not None and self._source == "mocap":
            heading = mocap_heading_rad(aiding.mocap.quaternion)
        elif aiding.mag_gauss is not None and self._source != "mocap":
            heading = magnetometer_heading_rad(aiding.mag_gauss, nav.attitude.quaternion)
        baro_down = None
        if (aiding.pressure_altitude_m is not None and self._baro_zero_m is not None
                and self._source != "mocap"):
            baro_down = self._rest_down_m - (aiding.pressure_altitude_m - self._baro_zero_m)
        est = nav.update(accel, gyro, position, velocity, heading, baro_down, age, axes)
        return QuadState(est, self._drag.update(accel, gyro), self._angle.update(accel, gyro),
                         self._battery_v, True)
