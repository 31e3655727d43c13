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


def test_sensor_schedules_keep_their_rates_and_ticks():
    """A rate that divides the IMU's samples once every n ticks, at its phase; motion capture's
    100 Hz at 250 Hz on two ticks out of five, 2 and 3 apart."""
    from sitl.world import _schedule
    baro = _schedule(50.0, 250.0, 0)
    assert [k for k in range(15) if baro.due(k)] == [0, 5, 10]
    gps = _schedule(10.0, 250.0, 3)
    assert [k for k in range(60) if gps.due(k)] == [3, 28, 53]
    mocap = _schedule(100.0, 250.0, 1)
    ticks = [k for k in range(250) if mocap.due(k)]
    assert len(ticks) == 100 and set(np.diff(ticks)) == {2, 3} and ticks[:3] == [1, 4, 6]
    assert _schedule(500.0, 250.0, 0).due(7)   # faster than the IMU: every tick


def test_the_wings_world_has_its_gps_and_no_other_fix():
    """The wing's airframe flies with a GPS (10 Hz) and a battery the plant does not model: no
    motion capture, no power module, the sensors of the pinned flights (tests/test_pinned.py)."""
    from sitl.world import World, WorldOptions
    world = World(WorldOptions(airframe="wing"))
    due = []
    for _ in range(250):
        due.append((world.gps_due(), world.mocap_due(), world.battery_due()))
        world.advance()
    assert sum(g for g, _, _ in due) == 10 and not any(m or b for _, m, b in due)
    assert world.position_source == "gps" and world.plant.battery_truth() is None
