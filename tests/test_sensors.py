"""The IMU model's error stream: what the plant adds to the ideal IMU, drawn ahead or not."""

from __future__ import annotations

import numpy as np

from sitl.sensors import ImuModel, ImuSpec


def test_error_is_what_sample_adds_across_blocks():
    a, b = ImuModel(ImuSpec(), 250.0, seed=3), ImuModel(ImuSpec(), 250.0, seed=3)
    truth_a, truth_g = np.array([0.5, -0.2, -9.8]), np.array([0.01, 0.0, -0.03])
    for _ in range(2500):  # more than two blocks of 1024
        ea, eg = a.error()
        sa, sg = b.sample(truth_a, truth_g)
        assert np.array_equal(sa, truth_a + ea) and np.array_equal(sg, truth_g + eg)
    assert np.array_equal(a.accel_bias, b.accel_bias) and np.array_equal(a.gyro_bias, b.gyro_bias)
