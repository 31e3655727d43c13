"""Sensor models of the simulated world: a low-cost MEMS IMU, a barometer, a GPS receiver.

All seeded (``numpy.random.Generator``), so a run is repeatable. Defaults are those of an
InvenSense MPU-6000-class part, the IMU of most low-cost autopilot boards (datasheet: accel
noise 400 ug/sqrt(Hz), gyro 0.005 deg/s/sqrt(Hz)), with the residual bias a good start-up
calibration leaves (about 0.01 m/s^2 and 0.05 deg/s per axis) and a slow bias random walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G0 = 9.80665


@dataclass(frozen=True)
class ImuSpec:
    accel_noise_density_mps2_rthz: float = 400e-6 * G0
    gyro_noise_density_radps_rthz: float = math.radians(0.005)
    accel_turn_on_bias_mps2: float = 0.01         # 1-sigma per axis, after calibration
    gyro_turn_on_bias_radps: float = math.radians(0.05)
    accel_bias_walk_mps2_rts: float = 1e-4       # bias instability as a random walk
    gyro_bias_walk_radps_rts: float = math.radians(1e-3)

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"IMU {name} must be a finite non-negative number, got {value}")


class ImuModel:
    """Specific force and body rates with white noise, turn-on bias and bias random walk."""

    def __init__(self, spec: ImuSpec, rate_hz: float, seed: int,
                 accel_bias_mps2: np.ndarray | None = None) -> None:
        self.spec = spec
        self.dt_s = 1.0 / rate_hz
        self._rng = np.random.default_rng(seed)
        # White noise over the sample bandwidth (Nyquist): sigma = density * sqrt(rate / 2).
        self._sa = spec.accel_noise_density_mps2_rthz * math.sqrt(rate_hz / 2.0)
        self._sg = spec.gyro_noise_density_radps_rthz * math.sqrt(rate_hz / 2.0)
        self.accel_bias = (self._rng.normal(0.0, spec.accel_turn_on_bias_mps2, 3)
                           if accel_bias_mps2 is None else np.asarray(accel_bias_mps2, float))
        self.gyro_bias = self._rng.normal(0.0, spec.gyro_turn_on_bias_radps, 3)
        self._walk_a = spec.accel_bias_walk_mps2_rts * math.sqrt(self.dt_s)
        self._walk_g = spec.gyro_bias_walk_radps_rts * math.sqrt(self.dt_s)

    def sample(self, accel_true_mps2, gyro_true_radps) -> tuple[np.ndarray, np.ndarray]:
        n = self._rng.standard_normal(12)
        self.accel_bias = self.accel_bias + self._walk_a * n[6:9]
        self.gyro_bias = self.gyro_bias + self._walk_g * n[9:12]
        accel = np.asarray(accel_true_mps2) + self.accel_bias + self._sa * n[0:3]
        gyro = np.asarray(gyro_true_radps) + self.gyro_bias + self._sg * n[3:6]
        return accel, gyro
