"""Delay compensation (predictor.DelayPredictor): the measurement system's Smith predictor.

The compiled twin is compared bit for bit in tests/test_native.py (the delay-compensated
cases); these tests check what the predictor is for: it predicts the present state, it
makes the walk independent of the latency, and it changes nothing when it is off.
"""

from __future__ import annotations

import dataclasses

import gymnasium
import mujoco
import numpy as np
import pytest

import tendon_walker_env  # noqa: F401
from tendon_walker_env.config import ControllerConfig, EnvConfig, SensorConfig, WalkerConfig
from tendon_walker_env.sim.model import build_model
from tendon_walker_env.sim.predictor import DelayPredictor
from tendon_walker_env.sim.rollout import run_nominal_walk
from tendon_walker_env.sim.sensors import MeasurementSystem
from tendon_walker_env.sim.simulation import Simulation


def _walk(latency_s, compensated, seed, seconds=10.0):
    return run_nominal_walk(
        sensors=SensorConfig(latency_s=latency_s),
        controller=ControllerConfig(delay_compensation=compensated),
        seconds=seconds,
        seed=seed,
    )


def _prediction_errors(latency_s, ticks=600):
    """Max-abs errors against the true state, per tick, of the delayed estimate and of the
    prediction the controller sees, (q, qd) each, on the compensated nominal walk with
    noise-free sensors."""
    sensors = SensorConfig(
        latency_s=latency_s,
        angle_noise_std_rad=0.0,
        position_noise_std_m=0.0,
        gyro_noise_std_radps=0.0,
    )
    sim = Simulation(WalkerConfig(), None, sensors, ControllerConfig(delay_compensation=True))
    sim.reset(np.random.default_rng(3), 1.0)
    parameters = MeasurementSystem(sim.model, sensors, 0.002).export_parameters()
    qpos_adr, dof_adr = parameters["qpos_adr"], parameters["dof_adr"]
    errors = {name: [] for name in ("q_estimate", "qd_estimate", "q", "qd")}
    zero = np.zeros(sim.model.nu)
    for _ in range(ticks):
        sim.step(zero)
        state = sim.controller.export_state()
        for name, values in errors.items():
            true = sim.data.qvel[dof_adr] if name.startswith("qd") else sim.data.qpos[qpos_adr]
            values.append(np.abs(state[f"sensor_{name}"] - true).max())
    return {name: np.array(values) for name, values in errors.items()}


def test_the_prediction_is_closer_to_the_present_than_the_delayed_estimate():
    # 10 ms of latency: the delayed estimate lags the state by 6 physics steps; the
    # prediction steps the model through them.  What remains is the velocity filter's lag,
    # the encoder quantisation and the contacts at touchdown.
    errors = _prediction_errors(0.01)
    for name in ("q", "qd"):
        delayed, predicted = errors[f"{name}_estimate"], errors[name]
        assert np.median(predicted) < 0.3 * np.median(delayed)
        assert np.percentile(predicted, 90) < 0.5 * np.percentile(delayed, 90)


def test_compensation_makes_the_walk_independent_of_the_latency():
    for seed in (1, 2):
        reference = _walk(None, False, seed)  # one tick of latency, uncompensated
        assert not reference.fell
        for latency_s in (0.01, 0.02):
            assert _walk(latency_s, False, seed).fell  # the loop dies from 6 ms on
            walk = _walk(latency_s, True, seed)
            assert not walk.fell
            assert walk.distance_m == pytest.approx(reference.distance_m, rel=0.03)
            assert walk.flight_fraction() < 0.01
            assert walk.rms_tracking_error_rad() <= reference.rms_tracking_error_rad()


def test_the_compensated_latency_must_be_the_latency():
    # The predictor steps over compensated_latency_s; by default the modelled latency.
    seed = 1
    default = _walk(0.01, True, seed)
    explicit = run_nominal_walk(
        sensors=SensorConfig(latency_s=0.01, compensated_latency_s=0.01),
        controller=ControllerConfig(delay_compensation=True),
        seconds=10.0,
        seed=seed,
    )
    np.testing.assert_array_equal(explicit.series["x_m"], default.series["x_m"])
    short = run_nominal_walk(
        sensors=SensorConfig(latency_s=0.01, compensated_latency_s=0.0),
        controller=ControllerConfig(delay_compensation=True),
        seconds=10.0,
        seed=seed,
    )
    assert short.fell  # one physics step of prediction does not cover 10 ms


def test_without_compensation_the_controller_sees_the_delayed_estimate():
    model = build_model(WalkerConfig())
    sensors = MeasurementSystem(model, SensorConfig(latency_s=0.01), 0.002)
    assert sensors.predictor is None
    assert sensors.export_parameters()["predict"] is False
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    sensors.reset(data, np.random.default_rng(0))
    for _ in range(10):
        mujoco.mj_step(model, data)
        sensors.measure(data)
        state = sensors.export_state()
        np.testing.assert_array_equal(state["q"], state["q_estimate"])
        np.testing.assert_array_equal(state["qd"], state["qd_estimate"])


def test_the_predictor_keeps_the_nominal_robot():
    model = build_model(WalkerConfig())
    predictor = MeasurementSystem(model, SensorConfig(), 0.002, predict_substeps=1).predictor
    assert predictor is not None and predictor.physics_steps == 2  # one tick + one step
    trunk = model.body("trunk").id
    nominal_kg = float(model.body_mass[trunk])
    model.body_mass[trunk] *= 1.3  # a payload, as domain randomisation adds it
    assert predictor.model.body_mass[trunk] == nominal_kg
    assert predictor.model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    assert not predictor.model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def test_a_diverging_prediction_is_not_used():
    model = build_model(WalkerConfig())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    sensors = MeasurementSystem(model, SensorConfig(latency_s=0.004), 0.002, predict_substeps=1)
    predictor = sensors.predictor
    predictor.reset(data)
    q = np.array(data.qpos[sensors.export_parameters()["qpos_adr"]])
    qd = np.full(model.nv, 1e200)  # the solver cannot step this
    predictor.predict(data, q_before := q.copy(), qd_before := qd.copy())
    np.testing.assert_array_equal(q_before, q)
    np.testing.assert_array_equal(qd_before, qd)


def test_compensation_needs_non_ideal_sensors():
    model = build_model(WalkerConfig())
    with pytest.raises(ValueError, match="not allowed with ideal sensors"):
        MeasurementSystem(model, SensorConfig(ideal=True), 0.002, predict_substeps=1)
    with pytest.raises(ValueError, match="delay_compensation=True is not allowed with ideal"):
        EnvConfig.from_kwargs({"delay_compensation": True, "ideal_sensors": True})
    with pytest.raises(ValueError, match="delay_compensation=1 is not allowed"):
        ControllerConfig(delay_compensation=1)


def test_a_predictor_needs_the_whole_state():
    model = build_model(WalkerConfig())
    with pytest.raises(ValueError, match="whole state"):
        DelayPredictor(model, 1, 1, np.arange(model.nq - 1), np.arange(model.nv))


def test_the_env_walks_at_10_ms_with_compensation():
    env = gymnasium.make(
        "TendonWalker-v0", sensor_latency_s=0.01, delay_compensation=True, max_episode_steps=300
    )
    env.reset(seed=5)
    zero = np.zeros(env.action_space.shape)
    for _ in range(300):
        _, _, terminated, truncated, info = env.step(zero)
        assert not terminated
        if truncated:
            break
    assert truncated and info["x_position"] > 3.0
    assert env.unwrapped.controller_config == dataclasses.replace(
        ControllerConfig(), delay_compensation=True
    )
    env.close()
