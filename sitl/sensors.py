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

from common.units import G_MPS2

# Samples whose errors are drawn together, in one generator call: 128 costs 0.4 us a sample and
# 50 us a block, less than a lockstep wait (1024 took 0.55 ms at once, longer than the node
# spins for an answer: its spin expired every 1024 ticks and it fell back to blocking waits).
_BLOCK = 128


@dataclass(frozen=True)
class ImuSpec:
    accel_noise_density_mps2_rthz: float = 400e-6 * G_MPS2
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
                 accel_bias_mps2: np.ndarray | None = None,
                 accel_offset_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 gyro_offset_radps: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """``accel_bias_mps2`` replaces the turn-on bias drawn from the seed; the offsets are
        added to the biases (a worse calibration than the spec's), the seed's draws unchanged."""
        self.spec = spec
        self.dt_s = 1.0 / rate_hz
        self._rng = np.random.default_rng(seed)
        # White noise over the sample bandwidth (Nyquist): sigma = density * sqrt(rate / 2).
        self._sa = spec.accel_noise_density_mps2_rthz * math.sqrt(rate_hz / 2.0)
        self._sg = spec.gyro_noise_density_radps_rthz * math.sqrt(rate_hz / 2.0)
        self.accel_bias = (self._rng.normal(0.0, spec.accel_turn_on_bias_mps2, 3)
                           if accel_bias_mps2 is None else np.asarray(accel_bias_mps2, float))
        self.gyro_bias = self._rng.normal(0.0, spec.gyro_turn_on_bias_radps, 3)
        if any(accel_offset_mps2):
            self.accel_bias = self.accel_bias + np.asarray(accel_offset_mps2, float)
        if any(gyro_offset_radps):
            self.gyro_bias = self.gyro_bias + np.asarray(gyro_offset_radps, float)
        self._walk_a = spec.accel_bias_walk_mps2_rts * math.sqrt(self.dt_s)
        self._walk_g = spec.gyro_bias_walk_radps_rts * math.sqrt(self.dt_s)
        self._refill()

    def _refill(self) -> None:
        """Draw the next block of errors at once: white noise plus the biases' random walk."""
        n = self._rng.standard_normal((_BLOCK, 12))
        accel_bias = self.accel_bias + np.cumsum(self._walk_a * n[:, 6:9], axis=0)
        gyro_bias = self.gyro_bias + np.cumsum(self._walk_g * n[:, 9:12], axis=0)
        self._accel_err = (accel_bias + self._sa * n[:, 0:3]).tolist()
        self._gyro_err = (gyro_bias + self._sg * n[:, 3:6]).tolist()
        self._accel_bias_block, self._gyro_bias_block = accel_bias, gyro_bias
        self._k = 0

    def error(self) -> tuple[list[float], list[float]]:
        """The next sample's error (bias + noise) on (accel, gyro): what ``sample`` adds."""
        if self._k == _BLOCK:
            self.accel_bias, self.gyro_bias = self._accel_bias_block[-1], self._gyro_bias_block[-1]
            self._refill()
        k = self._k
        self._k = k + 1
        return self._accel_err[k], self._gyro_err[k]

    def sample(self, accel_true_mps2, gyro_true_radps) -> tuple[np.ndarray, np.ndarray]:
        ea, eg = self.error()
        a, g = accel_true_mps2, gyro_true_radps
        return (np.array((a[0] + ea[0], a[1] + ea[1], a[2] + ea[2])),
                np.array((g[0] + eg[0], g[1] + eg[1], g[2] + eg[2])))
