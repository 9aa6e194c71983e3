"""Block (d): quantisation step, latency and ideal mode of the measurement system."""

import mujoco
import numpy as np
import pytest

from tendon_walker_env.config import SensorConfig, WalkerConfig
from tendon_walker_env.sim.model import build_model
from tendon_walker_env.sim.sensors import POSITION_JOINTS, MeasurementSystem

PERIOD_S = 0.002


@pytest.fixture(scope="module")
def model():
    return build_model(WalkerConfig())


def _data(model, knee_rad):
    data = mujoco.MjData(model)
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "knee_left")
    data.qpos[model.jnt_qposadr[joint]] = knee_rad
    mujoco.mj_forward(model, data)
    return data


def test_readings_are_quantised_to_the_encoder_step(model):
    cfg = SensorConfig(
        encoder_counts_per_rev=1024, angle_noise_std_rad=0.0, position_noise_std_m=0.0
    )
    sensors = MeasurementSystem(model, cfg, PERIOD_S)
    knee = POSITION_JOINTS.index("knee_left")
    for true_rad in np.linspace(0.1, 0.2, 7):
        data = _data(model, true_rad)
        sensors.reset(data, np.random.default_rng(0))
        counts = sensors.q[knee] / cfg.angle_step_rad
        assert counts == pytest.approx(round(counts), abs=1e-9)
        assert abs(sensors.q[knee] - true_rad) <= 0.5 * cfg.angle_step_rad + 1e-12
    assert cfg.angle_step_rad == pytest.approx(2 * np.pi / 1024)


def test_latency_delays_readings_by_the_configured_time(model):
    cfg = SensorConfig(latency_s=0.006, angle_noise_std_rad=0.0)
    sensors = MeasurementSystem(model, cfg, PERIOD_S)
    assert sensors.latency_ticks == 3
    knee = POSITION_JOINTS.index("knee_left")
    sensors.reset(_data(model, 0.1), np.random.default_rng(0))
    moved = _data(model, 0.5)
    seen = []
    for _ in range(6):
        sensors.measure(moved)
        seen.append(sensors.q[knee])
    # The new angle shows up on the tick taken latency_s after the change.
    assert seen[:3] == pytest.approx([sensors.step[knee] * round(0.1 / sensors.step[knee])] * 3)
    assert seen[3] == pytest.approx(0.5, abs=cfg.angle_step_rad)


def test_noise_is_drawn_from_the_given_rng(model):
    data = _data(model, 0.3)
    readings = []
    for seed in (1, 1, 2):
        sensors = MeasurementSystem(model, SensorConfig(angle_noise_std_rad=0.01), PERIOD_S)
        sensors.reset(data, np.random.default_rng(seed))
        readings.append(sensors.q.copy())
    np.testing.assert_array_equal(readings[0], readings[1])
    assert not np.array_equal(readings[0], readings[2])


def test_velocity_is_estimated_not_read(model):
    cfg = SensorConfig(angle_noise_std_rad=0.0, latency_s=0.0)
    sensors = MeasurementSystem(model, cfg, PERIOD_S)
    knee = POSITION_JOINTS.index("knee_left")
    sensors.reset(_data(model, 0.1), np.random.default_rng(0))
    rate_radps = 2.0
    for tick in range(1, 200):
        # qvel stays zero in these states: a non-zero estimate can only come from positions.
        sensors.measure(_data(model, 0.1 + rate_radps * PERIOD_S * tick))
    assert sensors.qd[knee] == pytest.approx(rate_radps, rel=0.05)


def test_ideal_sensors_see_the_true_state(model):
    data = _data(model, 0.1234567)
    sensors = MeasurementSystem(model, SensorConfig(ideal=True), PERIOD_S)
    sensors.reset(data, np.random.default_rng(0))
    sensors.measure(data)
    assert sensors.latency_ticks == 0
    assert sensors.q[POSITION_JOINTS.index("knee_left")] == pytest.approx(0.1234567, abs=1e-12)


def test_latency_jitter_delivers_each_reading_within_a_tick_of_the_latency(model):
    """With +-1 tick of jitter at 3 ticks of latency, each tick delivers the reading taken 2,
    3 or 4 ticks ago, about a third of the ticks each (the draw binned at the normal's
    thirds), and the next reading's age is independent of the last one's."""
    cfg = SensorConfig(latency_s=0.006, latency_jitter_ticks=1, angle_noise_std_rad=0.0)
    sensors = MeasurementSystem(model, cfg, PERIOD_S)
    assert (sensors.latency_ticks, sensors.jitter_ticks) == (3, 1)
    assert sensors.jitter_thresholds == pytest.approx([-0.4307273, 0.4307273])
    knee = POSITION_JOINTS.index("knee_left")
    step = 64 * sensors.step[knee]  # a knee that moves 64 encoder counts a tick
    sensors.reset(_data(model, 0.0), np.random.default_rng(5))
    ages = []
    for tick in range(1, 3001):
        sensors.measure(_data(model, tick * step))
        if tick > 4:  # the history is full of real readings
            ages.append(round(tick - sensors.q[knee] / step))
    counts = np.bincount(ages, minlength=5)
    assert set(ages) == {2, 3, 4}
    assert np.all(np.abs(counts[2:] / len(ages) - 1 / 3) < 0.03)
    pairs = np.array(ages)
    same = np.mean(pairs[1:] == pairs[:-1])
    assert same == pytest.approx(1 / 3, abs=0.03)


def test_no_jitter_is_the_fixed_latency_and_draws_nothing_more(model):
    cfg = SensorConfig(latency_s=0.006)
    fixed = MeasurementSystem(model, cfg, PERIOD_S)
    assert fixed.jitter_ticks == 0 and fixed.export_parameters()["noise_per_tick"] == 10
    jittered = MeasurementSystem(
        model, SensorConfig(latency_s=0.006, latency_jitter_ticks=2), PERIOD_S
    )
    assert jittered.export_parameters()["noise_per_tick"] == 11
    assert len(jittered.jitter_thresholds) == 4


@pytest.mark.parametrize("ticks", [-1, 4, 1.5])
def test_a_bad_jitter_is_refused_by_name(ticks):
    with pytest.raises(ValueError, match="latency_jitter_ticks"):
        SensorConfig(latency_jitter_ticks=ticks)
