"""The opt-in gait actions (``gait_actions=True``): step duration, foot placement, trunk lean.

Zero gait actions must give the walk without them exactly; each action must move what its
table row says by the amount its limit says; both controller backends must agree bit for bit
with the gait command changing under them (``tests/test_native.py``); bad actions change
nothing.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import tendon_walker_env  # noqa: F401
from tendon_walker_env.config import ControllerConfig, GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.sim import native
from tendon_walker_env.sim.simulation import (
    GAIT_ACTION_LIMITS,
    GAIT_ACTION_NAMES,
    Simulation,
)

BACKENDS = ["python"] + (["native"] if native.available() else [])
DURATION, PLACEMENT, LEAN = range(3)


def _gait_action(env, gait: list[float]) -> np.ndarray:
    action = np.zeros(env.action_space.shape)
    action[env.unwrapped.model.nu :] = gait
    return action


@pytest.mark.parametrize("backend", BACKENDS)
def test_zero_gait_actions_walk_exactly_as_without_them(backend):
    kwargs = {"accel_mps2": 0.7, "controller_backend": backend}
    with_gait = gymnasium.make("TendonWalker-v0", gait_actions=True, **kwargs)
    without = gymnasium.make("TendonWalker-v0", **kwargs)
    nu = without.unwrapped.model.nu
    assert with_gait.action_space.shape == (nu + len(GAIT_ACTION_NAMES),)
    assert without.action_space.shape == (nu,)
    residuals = np.random.default_rng(0).uniform(-0.3, 0.3, (250, nu))
    obs_g, _ = with_gait.reset(seed=11)
    obs, _ = without.reset(seed=11)
    np.testing.assert_array_equal(obs_g, obs)
    for k, residual in enumerate(residuals):
        obs_g, reward_g, term_g, _, info_g = with_gait.step(np.concatenate([residual, [0, 0, 0]]))
        obs, reward, term, _, info = without.step(residual)
        np.testing.assert_array_equal(obs_g, obs, err_msg=f"step {k}")
        assert reward_g == reward and term_g == term and info_g == info
    assert info["cycle_count"] >= 4


def test_step_duration_action_sets_each_new_steps_duration():
    env = gymnasium.make("TendonWalker-v0", gait_actions=True).unwrapped
    ctrl = env.controller
    for value in (1.0, -0.5):
        env.reset(seed=3)
        action = _gait_action(env, [value, 0.0, 0.0])
        checked, steps = 0, ctrl.step_count
        for _ in range(400):  # a steady walk: the planned speed does not change in a step
            env.step(action)
            if ctrl.step_count > steps:  # a touchdown in this step set the next duration
                steps = ctrl.step_count
                planned = ctrl.gait.step_duration_s(
                    ctrl.target_speed_mps + ctrl.step_speed_offset_mps
                )
                factor = 1.0 + value * GAIT_ACTION_LIMITS[DURATION]
                assert ctrl.step_duration_s == pytest.approx(planned * factor, rel=1e-12)
                checked += 1
        assert checked >= 5


def test_longer_steps_mean_a_lower_cadence():
    counts = {}
    for value in (-1.0, 0.0, 1.0):
        env = gymnasium.make("TendonWalker-v0", gait_actions=True).unwrapped
        env.reset(seed=4)
        action = _gait_action(env, [value, 0.0, 0.0])
        for _ in range(400):  # 8 s
            _, _, terminated, _, _ = env.step(action)
            assert not terminated
        counts[value] = env.controller.step_count
    assert counts[-1.0] > counts[0.0] > counts[1.0]


@pytest.mark.parametrize("backend", BACKENDS)
def test_placement_and_lean_actions_move_their_references_by_their_limits(backend):
    """One control tick from the same state: the swing thigh's and the trunk's references
    move by exactly the action times its limit (the thigh in its blend towards the touchdown
    angle, so by the blend's fraction of the change)."""
    walker, gait = WalkerConfig(mass_kg=30), GaitConfig(speed_mps=0.8)
    cfg = ControllerConfig(backend=backend)
    refs = {}
    commands = {"none": (0, 0, 0), "placement": (0, 0.5, 0), "lean": (0, 0, -1)}
    for name, gait_command in commands.items():
        sim = Simulation(walker, gait, SensorConfig(), cfg, gait_actions=True)
        sim.reset(np.random.default_rng(5), noise_scale=1.0)
        sim.step(np.concatenate([np.zeros(sim.model.nu), gait_command]))
        ctrl = sim.controller
        refs[name] = (ctrl.q_ref.copy(), ctrl.trunk_lean_ref_rad, 1 - ctrl.stance_side)
    q_none, lean_none, swing = refs["none"]
    q_lean, lean_lean, _ = refs["lean"]
    assert lean_lean - lean_none == pytest.approx(-GAIT_ACTION_LIMITS[LEAN], abs=1e-12)
    np.testing.assert_array_equal(q_lean[3 * swing], q_none[3 * swing])  # lean moves no thigh
    q_placement, lean_placement, _ = refs["placement"]
    assert lean_placement == lean_none
    moved = q_placement[3 * swing] - q_none[3 * swing]
    assert 0.0 < moved <= 0.5 * GAIT_ACTION_LIMITS[PLACEMENT] + 1e-12


def test_foot_placement_changes_step_length():
    lengths = {}
    for value in (-0.5, 0.5):
        env = gymnasium.make("TendonWalker-v0", gait_actions=True).unwrapped
        env.reset(seed=6)
        action = _gait_action(env, [0.0, value, 0.0])
        start_x, start_steps = None, 0
        for k in range(400):
            _, _, terminated, _, _ = env.step(action)
            assert not terminated
            if k == 100:  # past the start-up
                start_x, start_steps = float(env.data.qpos[0]), env.controller.step_count
        steps = env.controller.step_count - start_steps
        lengths[value] = (float(env.data.qpos[0]) - start_x) / steps
    assert lengths[0.5] > lengths[-0.5]


def test_gait_actions_are_clipped_to_their_range():
    sims = []
    for gait_command in ((1.0, -1.0, 1.0), (7.0, -3.0, 1e9)):
        sim = Simulation(WalkerConfig(), GaitConfig(), SensorConfig(), gait_actions=True)
        sim.reset(np.random.default_rng(7), noise_scale=1.0)
        sim.step(np.concatenate([np.zeros(sim.model.nu), gait_command]))
        sims.append(sim)
    np.testing.assert_array_equal(sims[0].data.qpos, sims[1].data.qpos)
    c = sims[1].controller
    command = (c.gait_duration_fraction, c.gait_placement_rad, c.gait_lean_rad)
    assert command == (GAIT_ACTION_LIMITS[0], -GAIT_ACTION_LIMITS[1], GAIT_ACTION_LIMITS[2])


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_bad_gait_action_changes_nothing(backend):
    env = gymnasium.make("TendonWalker-v0", gait_actions=True, controller_backend=backend)
    twin = gymnasium.make("TendonWalker-v0", gait_actions=True, controller_backend=backend)
    action = _gait_action(env, [0.2, -0.1, 0.3])
    for e in (env, twin):
        e.reset(seed=8)
        e.step(action)
    bad = action.copy()
    bad[-2] = np.nan
    with pytest.raises(ValueError, match=r"non-finite elements at \[11\]"):
        env.step(bad)
    with pytest.raises(ValueError, match=r"10 actuators .* then 3 gait actions .*step_duration"):
        env.step(action[:-1])
    for _ in range(5):
        obs, _, _, _, _ = env.step(action * 0.5)
        obs_twin, _, _, _, _ = twin.step(action * 0.5)
        np.testing.assert_array_equal(obs, obs_twin)


def test_the_env_docstring_states_the_limits_the_code_applies():
    from tendon_walker_env.envs.tendon_walker import TendonWalkerEnv

    doc = " ".join(TendonWalkerEnv.__doc__.split())
    duration, placement, lean = GAIT_ACTION_LIMITS
    assert f"{round(duration * 100)} % longer / shorter than the cadence law's" in doc
    assert f"{placement:g} rad further forward / back" in doc
    assert f"{lean:g} rad further forward / back" in doc
    for name in GAIT_ACTION_NAMES:
        assert f"| {name} " in doc
