"""Benchmark: SB3 PPO training throughput on TendonWalker-v0 against Gymnasium's Walker2d-v5.

    python bench/bench_train.py [--steps 16384] [--rounds 3] [--hyperparams FILE]

Both run in this one process with identical PPO settings (the hyperparameter file's
TendonWalker-v0 entry: n_envs, n_steps, batch size, epochs, network, VecNormalize on
observations and rewards, one torch thread), interleaved over ``--rounds`` rounds; the ratio
is taken within each round (whose timings share the machine's load at that moment) and the
median round is reported, with every round's ratio after it.

- TendonWalker-v0 trains through the training suite's own env stack and per-episode metrics
  callback (``tendon_walker_env.training.trainer``), as ``train/ppo.py`` does, without the
  periodic evaluations and checkpoints (timed separately: one evaluation's wall time);
- Walker2d-v5 trains with plain SB3 (``Monitor``, ``DummyVecEnv``, ``VecNormalize``).

Each timing is ``model.learn(--steps)`` after one warm-up rollout; fps = env steps per wall
second, updates included (and per CPU second of this process, which the other processes of a
shared machine disturb less).  The two alternate which runs first.

Target (issue 10): TendonWalker-v0 >= 0.95x Walker2d-v5.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from tendon_walker_env.training.callbacks import EpisodeMetricsCallback
from tendon_walker_env.training.config import DEFAULT_HYPERPARAMETERS, resolve_train_config
from tendon_walker_env.training.evaluation import Evaluator
from tendon_walker_env.training.trainer import make_ppo, make_training_env, normalize


def time_learn(model, steps: int, callback=None) -> tuple[float, float]:
    """Env steps per wall second and per CPU second of this process of ``model.learn(steps)``,
    after a one-rollout warm-up."""
    rollout = model.n_steps * model.n_envs
    model.learn(rollout, callback=callback, reset_num_timesteps=False)
    wall, cpu = time.perf_counter(), time.process_time()
    model.learn(steps, callback=callback, reset_num_timesteps=False)
    return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)


def train_tendon_walker(config, steps: int, seed: int) -> tuple[tuple[float, float], object]:
    model = make_ppo(config, normalize(make_training_env(config, seed=seed), config))
    rates = time_learn(model, steps, EpisodeMetricsCallback())
    model.get_env().close()
    return rates, model


def train_walker2d(config, steps: int, seed: int) -> tuple[float, float]:
    env = DummyVecEnv(
        [lambda: Monitor(gymnasium.make("Walker2d-v5")) for _ in range(config.n_envs)]
    )
    env.seed(seed)
    model = make_ppo(config, normalize(env, config))
    rates = time_learn(model, steps)
    env.close()
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=16384, help="timed env steps per run")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds")
    parser.add_argument("--hyperparams", type=Path, default=DEFAULT_HYPERPARAMETERS)
    args = parser.parse_args()
    config = resolve_train_config(args.hyperparams)
    torch.set_num_threads(config.torch_threads)
    ppo = config.ppo
    print(
        f"PPO: {config.n_envs} envs ({config.vec_env}), n_steps {ppo.n_steps}, batch "
        f"{ppo.batch_size}, {ppo.n_epochs} epochs, net {list(config.policy_kwargs.net_arch.pi)}, "
        f"{config.torch_threads} torch thread(s), device {config.device}; {args.steps} steps "
        f"x {args.rounds} rounds"
    )
    rounds = []
    for r in range(args.rounds):
        # Alternate which runs first, so that neither always meets the same moment's load.
        if r % 2 == 0:
            ours, ours_model = train_tendon_walker(config, args.steps, r)
            theirs = train_walker2d(config, args.steps, r)
        else:
            theirs = train_walker2d(config, args.steps, r)
            ours, ours_model = train_tendon_walker(config, args.steps, r)
        rounds.append((*ours, *theirs, ours[0] / theirs[0], ours[1] / theirs[1]))
        print(
            f"round {r + 1}: TendonWalker-v0 {ours[0]:6.0f} fps, Walker2d-v5 {theirs[0]:6.0f} "
            f"fps, ratio {ours[0] / theirs[0]:.2f} (per CPU second of this process: "
            f"{ours[1]:.0f} and {theirs[1]:.0f}, ratio {ours[1] / theirs[1]:.2f})",
            flush=True,
        )
    median = sorted(rounds, key=lambda row: row[4])[len(rounds) // 2]
    print(
        f"median round: TendonWalker-v0 {median[0]:.0f} fps, Walker2d-v5 {median[2]:.0f} fps, "
        f"ratio {median[4]:.2f}x (target >= 0.95); every round: "
        + ", ".join(f"{row[4]:.2f}" for row in rounds)
        + "; per CPU second: "
        + ", ".join(f"{row[5]:.2f}" for row in rounds)
    )

    evaluator = Evaluator(config.env_id, config.env_kwargs, range(config.eval_episodes))
    statistics_env = ours_model.get_vec_normalize_env()
    policy = ours_model.policy

    def act(obs: np.ndarray) -> np.ndarray:
        return policy.predict(statistics_env.normalize_obs(obs), deterministic=True)[0]

    evaluator.nominal()
    start = time.perf_counter()
    evaluator.evaluate(act, 0)
    evaluation_s = time.perf_counter() - start
    evaluator.close()
    training_s = config.eval_every_steps / median[0]
    print(
        f"one periodic evaluation ({config.eval_episodes} episodes): {evaluation_s:.2f} s, "
        f"{100 * evaluation_s / training_s:.1f} % of the {config.eval_every_steps:,} steps "
        "of training between two"
    )


if __name__ == "__main__":
    main()
