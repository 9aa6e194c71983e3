"""The reward's optimum is the task: walks that do not follow the commanded speed profile, or
that inflate one form of the recovery ratio, score below the nominal controller on it.

Each walker is driven through the env itself on the benchmark task (``accel_mps2=0.7`` with
the benchmark's env keywords of the shipped hyperparameters ``ppo``), on the same seeds as the
nominal controller commanded the task, and compared by the episode's return.
"""

from __future__ import annotations

import dataclasses

import gymnasium
import mujoco
import numpy as np
import pytest

import tendon_walker_env
from tendon_walker_env.config import EnvConfig
from tendon_walker_env.config.hyperparameters import DEFAULT_HYPERPARAMETERS, resolve_train_config

ENV_ID = tendon_walker_env.ENV_ID
SEEDS = (1_000_000, 1_000_001)
"""Two of the periodic evaluation's seeds: the nominal walks the whole episode on both."""

RECOVERY_ONLY_ACTION = (
    0.08217701239287258,
    -0.13812797174167782,
    -0.2754158856382832,
    -0.2900834186828825,
    0.18796214352016344,
    0.24765334636663303,
    0.06398146546030792,
    0.13769793659039903,
    0.026174994879253722,
    0.2610434542726609,
)
"""A constant residual that raises the generalised recovery ratio above the nominal's: the
best of 60 random constant actions (``np.random.default_rng(0)``, each uniform in [-1, 1]
times 0.3, 0.6 or 1) by the episode's mean generalised ratio on seed 1,000,000 among those
that walked the whole episode (the first), a stand-in for a policy that maximises that
ratio alone.  Its Cavagna ratio falls below the nominal's: the exploit the reward closes."""


def _benchmark_kwargs(**overrides):
    config = resolve_train_config(DEFAULT_HYPERPARAMETERS, env_kwargs={"accel_mps2": 0.7})
    kwargs = dict(config.env_kwargs)
    kwargs.update(overrides)
    return kwargs


def _episode(env, seed, action=None):
    """(return, metrics) of one episode; ``action(env, obs)`` -> action, zero by default."""
    obs, info = env.reset(seed=seed)
    x0 = info["x_position"]
    total, general, cavagna, steps = 0.0, [], [], 0
    while True:
        a = np.zeros(env.action_space.shape) if action is None else action(env, obs)
        obs, reward, terminated, truncated, info = env.step(a)
        total += reward
        steps += 1
        if info["recovery_ratio"] is not None:
            general.append(info["recovery_ratio"])
            cavagna.append(info["recovery_ratio_cavagna"])
        if terminated or truncated:
            break
    return total, {
        "distance_m": info["x_position"] - x0,
        "cost_of_transport": info["cost_of_transport"],
        "recovery_ratio": float(np.mean(general)) if general else 0.0,
        "recovery_ratio_cavagna": float(np.mean(cavagna)) if cavagna else 0.0,
        "steps": steps,
        "terminated": terminated,
    }


def _run(seed, action=None, **overrides):
    env = gymnasium.make(ENV_ID, **_benchmark_kwargs(**overrides))
    try:
        return _episode(env, seed, action)
    finally:
        env.close()


@pytest.fixture(scope="module")
def nominal():
    """The nominal controller commanded the task: (return, metrics) per seed."""
    return {seed: _run(seed) for seed in SEEDS}


@pytest.mark.parametrize("factor", [0.5, 0.75])
def test_the_nominal_commanded_slower_than_the_task_scores_below_it(nominal, factor):
    """Told to walk at 0.5x or 0.75x the task's speeds (``nominal_speed_factor``), the
    nominal walks a shorter distance on the same gait; it must earn less on every seed."""
    for seed in SEEDS:
        slow_return, slow = _run(seed, nominal_speed_factor=factor)
        task_return, task = nominal[seed]
        assert not slow["terminated"] and slow["distance_m"] < task["distance_m"]
        assert slow_return < task_return - 300.0, (seed, slow_return, task_return)


def test_a_walk_nearer_the_target_at_no_more_work_per_metre_scores_above_the_nominal(nominal):
    """The nominal lags the task; commanded 1.2x its speeds it walks nearer the target profile
    at a cost of transport no higher: that walk must earn more."""
    for seed in SEEDS:
        fast_return, fast = _run(seed, nominal_speed_factor=1.2)
        task_return, task = nominal[seed]
        assert fast["distance_m"] > task["distance_m"]
        assert fast["cost_of_transport"] <= task["cost_of_transport"]
        assert fast_return > task_return, (seed, fast_return, task_return)


def _stand(env, obs):
    """Hold the walker in its starting double-stance pose, at rest, before every step (a
    robot on a test stand): it stays up but goes nowhere."""
    u = env.unwrapped
    if not hasattr(u, "_stand_qpos"):
        u._stand_qpos = u.data.qpos.copy()
    u.data.qpos[:] = u._stand_qpos
    u.data.qvel[:] = 0.0
    mujoco.mj_forward(u.model, u.data)
    return np.zeros(env.action_space.shape)


def test_a_stander_scores_below_the_nominal(nominal):
    for seed in SEEDS:
        stand_return, stand = _run(seed, _stand)
        assert not stand["terminated"] and abs(stand["distance_m"]) < 0.5
        assert stand_return < 0.5 * nominal[seed][0], (seed, stand_return)


def test_a_shuffler_scores_below_the_nominal(nominal, monkeypatch):
    """A shuffle: the swing knee bent 0.5 rad instead of 0.9, the foot barely lifted.  It
    walks on and costs less per metre than the nominal, but recovers less energy: the
    reward ranks it below the nominal."""
    commanded = EnvConfig.commanded_gait

    def shuffle(self, leg_length_m, gravity_mps2):
        gait = commanded(self, leg_length_m, gravity_mps2)
        return dataclasses.replace(gait, swing_knee_flexion_rad=0.5)

    monkeypatch.setattr(EnvConfig, "commanded_gait", shuffle)
    for seed in SEEDS:
        shuffle_return, shuffled = _run(seed)
        task_return, task = nominal[seed]
        assert not shuffled["terminated"]
        assert shuffled["recovery_ratio_cavagna"] < task["recovery_ratio_cavagna"]
        assert shuffle_return < task_return, (seed, shuffle_return, task_return)


def test_inflating_the_generalised_recovery_ratio_alone_scores_below_the_nominal(nominal):
    """The constant residual that raises the generalised ratio lets the Cavagna ratio
    collapse (and walks a fraction of the distance): the reward ranks it below the nominal."""
    seed = SEEDS[0]
    action = np.array(RECOVERY_ONLY_ACTION)
    inflated_return, inflated = _run(seed, lambda env, obs: action)
    task_return, task = nominal[seed]
    assert inflated["recovery_ratio"] > task["recovery_ratio"] + 0.05
    assert inflated["recovery_ratio_cavagna"] < task["recovery_ratio_cavagna"]
    assert inflated_return < task_return - 500.0, (inflated_return, task_return)


def test_the_best_checkpoint_criterion_never_prefers_a_slower_costlier_walk():
    """``task_return`` (the default ``best_metric``) ranks an evaluation whose policy walks
    slower or costlier than the nominal below every one that is no worse, whatever its
    return: here the metrics of real episodes (the nominal commanded 0.75x the task's speeds
    as the "policy", its return raised above the nominal's)."""
    from tendon_walker_env.config.goals import TASK_RETURN
    from tendon_walker_env.config.train import TrainConfig
    from tendon_walker_env.evaluation.evaluator import Evaluation, Evaluator, mean_metrics

    assert TrainConfig().best_metric == TASK_RETURN
    assert resolve_train_config(DEFAULT_HYPERPARAMETERS).best_metric == TASK_RETURN

    def episodes(**overrides):
        evaluator = Evaluator(ENV_ID, _benchmark_kwargs(**overrides), SEEDS)
        try:
            return evaluator.nominal()
        finally:
            evaluator.close()

    nominal = episodes()

    def evaluation(walk, return_offset=0.0):
        policy = mean_metrics(walk)
        policy["return"] += return_offset
        return Evaluation(
            steps=0,
            seeds=SEEDS,
            policy=policy,
            nominal=mean_metrics(nominal),
            policy_episodes=walk,
            nominal_episodes=nominal,
        )

    slow = evaluation(episodes(nominal_speed_factor=0.75), return_offset=5000.0)
    same = evaluation(nominal)
    assert slow.policy["distance_m"] < same.policy["distance_m"]
    assert slow.policy["return"] > same.policy["return"]
    assert not slow.qualifies() and same.qualifies()  # the nominal is no worse than itself
    assert same.score(TASK_RETURN) > slow.score(TASK_RETURN)
    assert slow.score("return") > same.score("return")  # what "return" alone would pick
    for metric in ("fell", "cost_of_transport", "recovery_ratio"):  # each criterion counts
        worse = evaluation(nominal)
        worse.policy[metric] += 0.01 if metric != "recovery_ratio" else -0.01
        assert not worse.qualifies(), metric
