"""training.vec_env.WalkerVecEnv against the SB3 stack it replaces, step for step."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from tendon_walker_env.evaluation.evaluator import make_env
from tendon_walker_env.tasks.metrics import EPISODE_METRICS_KEY
from tendon_walker_env.training.vec_env import ParallelWalkerVecEnv, WalkerVecEnv

ENV_ID = "TendonWalker-v0"


def _reference(env_kwargs, n_envs, max_episode_steps):
    factory = functools.partial(
        make_env, ENV_ID, env_kwargs, pass_info=False, max_episode_steps=max_episode_steps
    )
    return DummyVecEnv([lambda: Monitor(factory()) for _ in range(n_envs)])


def _assert_same_info(ours, theirs):
    assert set(ours) == set(theirs)
    for key, value in theirs.items():
        if key == "episode":  # "t" is the wall time since the env was made
            assert ours[key]["r"] == value["r"] and ours[key]["l"] == value["l"]
        elif key == "terminal_observation":
            np.testing.assert_array_equal(ours[key], value)
        elif key == EPISODE_METRICS_KEY:
            assert set(ours[key]) == set(value)
            for name, metric in value.items():
                assert ours[key][name] == pytest.approx(metric, nan_ok=True, rel=0, abs=0)
        else:
            assert ours[key] == value


def _step_both(ours, theirs, steps, scale, seed):
    """Step two VecEnvs with the same random actions, asserting the same returns; the episode
    ends and, of them, the terminations seen."""
    ours.seed(seed)
    theirs.seed(seed)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(seed)
    ends = terminations = 0
    for _ in range(steps):
        actions = rng.uniform(-scale, scale, (ours.num_envs, *ours.action_space.shape))
        actions = actions.astype(np.float32)
        obs, rewards, dones, infos = ours.step(actions)
        obs_ref, rewards_ref, dones_ref, infos_ref = theirs.step(actions)
        np.testing.assert_array_equal(obs, obs_ref)
        np.testing.assert_array_equal(rewards, rewards_ref)
        assert rewards.dtype == rewards_ref.dtype
        np.testing.assert_array_equal(dones, dones_ref)
        for info, info_ref in zip(infos, infos_ref, strict=True):
            _assert_same_info(info, info_ref)
            if "episode" in info_ref:
                ends += 1
                terminations += not info_ref["TimeLimit.truncated"]
    return ends, terminations


@pytest.mark.parametrize(
    ("env_kwargs", "scale"),
    [
        ({"accel_mps2": 0.7}, 0.3),  # walks: every episode ends by truncation
        ({"accel_mps2": 0.7, "residual_scale": 2.0}, 1.0),  # falls: terminations
    ],
)
def test_walker_vec_env_returns_what_the_sb3_stack_returns(env_kwargs, scale):
    n_envs, limit = 2, 40
    ours = WalkerVecEnv(ENV_ID, env_kwargs, n_envs, max_episode_steps=limit)
    theirs = _reference(env_kwargs, n_envs, limit)
    try:
        ends, terminations = _step_both(ours, theirs, 130, scale, 7)
    finally:
        ours.close()
        theirs.close()
    assert ends >= n_envs  # episode ends were compared
    if scale == 1.0:
        assert terminations >= 1


def test_walker_vec_env_works_under_vec_normalize_and_sb3_api():
    venv = WalkerVecEnv(ENV_ID, {}, 2)
    assert venv.max_episode_steps == 1000  # the registered episode length
    assert venv.get_attr("dt") == [env.dt for env in venv.envs]
    assert venv.env_is_wrapped(Monitor) == [False, False]
    assert venv.env_method("observation", indices=[1])[0].shape == venv.observation_space.shape
    normalized = VecNormalize(venv)
    normalized.seed(3)
    obs = normalized.reset()
    assert obs.shape == (2, *venv.observation_space.shape)
    obs, rewards, dones, infos = normalized.step(np.zeros((2, *venv.action_space.shape)))
    assert np.isfinite(obs).all() and rewards.shape == (2,) and not dones.any()
    assert infos == [{"TimeLimit.truncated": False}] * 2
    normalized.close()


def test_walker_vec_env_rejects_no_envs():
    with pytest.raises(ValueError, match="n_envs must be at least 1"):
        WalkerVecEnv(ENV_ID, {}, 0)


@pytest.mark.parametrize(("n_envs", "n_processes"), [(3, 2), (5, 3)])
def test_parallel_vec_env_returns_what_the_inline_one_returns(n_envs, n_processes):
    """Slices in worker processes, joined in env order: the same values as one process,
    through falls (terminations and resets inside the workers) and truncations."""
    kwargs, limit = {"accel_mps2": 0.7, "residual_scale": 2.0}, 30
    ours = ParallelWalkerVecEnv(
        ENV_ID, kwargs, n_envs, max_episode_steps=limit, n_processes=n_processes
    )
    theirs = WalkerVecEnv(ENV_ID, kwargs, n_envs, max_episode_steps=limit)
    assert ours.n_processes == n_processes and ours.max_episode_steps == limit
    try:
        ends, terminations = _step_both(ours, theirs, 70, 1.0, 11)
        assert ends >= n_envs and terminations >= 1
        ours.seed(2)
        theirs.seed(2)
        np.testing.assert_array_equal(ours.reset(), theirs.reset())
        assert len(ours.reset_infos) == n_envs
        for info, info_ref in zip(ours.reset_infos, theirs.reset_infos, strict=True):
            assert info.keys() == info_ref.keys()
            assert all(np.array_equal(info[k], info_ref[k]) for k in info)
        # The SB3 VecEnv methods reach the envs in the workers, in env order.
        assert ours.get_attr("dt") == theirs.get_attr("dt")
        assert ours.get_attr("np_random_seed", indices=[n_envs - 1, 0]) == theirs.get_attr(
            "np_random_seed", indices=[n_envs - 1, 0]
        )
        ours.set_attr("render_mode", None, indices=[n_envs - 1])
        np.testing.assert_array_equal(
            ours.env_method("observation", indices=[n_envs - 1])[0],
            theirs.env_method("observation", indices=[n_envs - 1])[0],
        )
        ours.seed(5)
        theirs.seed(5)
        np.testing.assert_array_equal(ours.reset(), theirs.reset())
    finally:
        ours.close()
        theirs.close()
    ours.close()  # closing twice is allowed


def test_threaded_vec_env_returns_what_one_thread_returns():
    kwargs, limit = {"accel_mps2": 0.7, "residual_scale": 2.0}, 30
    ours = WalkerVecEnv(ENV_ID, kwargs, 3, max_episode_steps=limit, n_threads=2)
    theirs = WalkerVecEnv(ENV_ID, kwargs, 3, max_episode_steps=limit)
    try:
        ends, terminations = _step_both(ours, theirs, 70, 1.0, 3)
        assert ends >= 3 and terminations >= 1
    finally:
        ours.close()
        theirs.close()


def test_parallel_vec_env_rejects_bad_counts():
    with pytest.raises(ValueError, match=r"n_processes must be in \[1, n_envs=2\], got 3"):
        ParallelWalkerVecEnv(ENV_ID, {}, 2, n_processes=3)
    with pytest.raises(ValueError, match="n_envs must be at least 1"):
        ParallelWalkerVecEnv(ENV_ID, {}, 0)
    with pytest.raises(ValueError, match=r"n_threads must be in \[1, n_envs=2\], got 0"):
        WalkerVecEnv(ENV_ID, {}, 2, n_threads=0)


def test_parallel_vec_env_worker_error_is_raised_here():
    """A bad action fails in the worker that steps it; the error reaches the caller, and the
    env still closes."""
    venv = ParallelWalkerVecEnv(ENV_ID, {}, 2, n_processes=2)
    try:
        venv.reset()
        actions = np.zeros((2, *venv.action_space.shape))
        actions[1, 0] = np.nan
        with pytest.raises(ValueError, match="non-finite"):
            venv.step(actions)
    finally:
        venv.close()
