"""Benchmark: env steps per second of the training VecEnvs alone (no policy, no update), by
kind and env count.

    python bench/bench_vec_env.py [--envs-per-core 1 2 4 8] [--rounds 3] [--steps 4096]

Every VecEnv of every kind and count is built first and stepped in turn, round after round,
in this one process (its workers in theirs), so that each round's figures share the
machine's load of that moment; the median round is reported.  Actions are uniform random
residuals in [-0.2, 0.2] (the walker walks; an episode that falls resets).  The kinds, each
returning the same values (``config.train.VEC_ENVS``):

- ``inline``: ``WalkerVecEnv``, every env in this process, one after the other;
- ``threads``: the same with one thread per core (``WalkerVecEnv(n_threads=...)``; the
  compiled step releases the GIL, the env's Python takes turns);
- ``parallel``: ``ParallelWalkerVecEnv``, one process per core (this one and forked
  workers), the default;
- ``subproc``: SB3's ``SubprocVecEnv``, one process per env (with ``--subproc``; slow to
  build at many envs).

The env count is ``envs-per-core x cores``; the figure per kind is env steps per wall second
and its ratio to ``inline`` at the same count.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from tendon_walker_env import cli
from tendon_walker_env.config.hyperparameters import resolve_train_config
from tendon_walker_env.training.trainer import make_training_env
from tendon_walker_env.training.vec_env import ParallelWalkerVecEnv, WalkerVecEnv

ROUNDS = cli.bounded_int(1, 50)
STEPS = cli.bounded_int(256, 1_000_000)
PER_CORE = cli.bounded_int(1, 64)


def build(kind: str, n_envs: int, cores: int, config):
    kwargs = dict(config.env_kwargs)
    if kind == "inline":
        return WalkerVecEnv(config.env_id, kwargs, n_envs)
    if kind == "threads":
        return WalkerVecEnv(config.env_id, kwargs, n_envs, n_threads=min(cores, n_envs))
    if kind == "parallel":
        return ParallelWalkerVecEnv(config.env_id, kwargs, n_envs, n_processes=min(cores, n_envs))
    return make_training_env(config.replace(n_envs=n_envs, vec_env="subproc"), seed=0)


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="bench_vec_env.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--envs-per-core",
        type=PER_CORE,
        nargs="+",
        default=[1, 2, 4, 8],
        help=f"env counts per core, each {PER_CORE.allowed} (default 1 2 4 8)",
    )
    parser.add_argument(
        "--rounds", type=ROUNDS, default=3, help=f"rounds, {ROUNDS.allowed} (default 3)"
    )
    parser.add_argument(
        "--steps",
        type=STEPS,
        default=4096,
        help=f"env steps per VecEnv and round, {STEPS.allowed} (default %(default)s)",
    )
    parser.add_argument("--subproc", action="store_true", help="also SB3's SubprocVecEnv")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    cores = len(os.sched_getaffinity(0))
    config = resolve_train_config()
    kinds = ["inline", "threads", "parallel"] + (["subproc"] if args.subproc else [])
    venvs = {
        (kind, per * cores): build(kind, per * cores, cores, config)
        for per in args.envs_per_core
        for kind in kinds
    }
    rng = np.random.default_rng(0)
    for venv in venvs.values():
        venv.seed(0)
        venv.reset()
    fps: dict[tuple[str, int], list[float]] = {key: [] for key in venvs}
    for _ in range(args.rounds):
        for (kind, n_envs), venv in venvs.items():
            vector_steps = max(1, args.steps // n_envs)
            actions = rng.uniform(-0.2, 0.2, (vector_steps, n_envs, *venv.action_space.shape))
            actions = actions.astype(np.float32)
            start = time.perf_counter()
            for k in range(vector_steps):
                venv.step(actions[k])
            fps[(kind, n_envs)].append(vector_steps * n_envs / (time.perf_counter() - start))
    for venv in venvs.values():
        venv.close()
    print(
        f"env steps per second, median of {args.rounds} rounds, {cores} cores "
        f"(ratio to inline at the same env count):"
    )
    print(f"  {'envs':>5s} {'per core':>8s} " + " ".join(f"{kind:>16s}" for kind in kinds))
    for per in args.envs_per_core:
        n_envs = per * cores
        base = float(np.median(fps[("inline", n_envs)]))
        cells = []
        for kind in kinds:
            value = float(np.median(fps[(kind, n_envs)]))
            cells.append(f"{value:8.0f} ({value / base:4.2f}x)")
        print(f"  {n_envs:5d} {per:8d} " + " ".join(f"{cell:>16s}" for cell in cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
