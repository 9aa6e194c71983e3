"""Benchmark: SB3 PPO training throughput on TendonWalker-v0, against the previous default
configuration or against Gymnasium's Walker2d-v5.

    python bench/bench_train.py [--rounds 30] [--baseline previous|walker2d]
                                [--hyperparams NAME|FILE] [--vec-env KIND]
                                [--concurrent SWAPS] [--normalize compiled|stock]
                                [--walker2d-normalize stock|compiled] [--breakdown]

Both train in this one process.  A round is one PPO iteration of each (one rollout of
``n_envs x n_steps`` env steps and its update, ``model.learn`` of one rollout after one
warm-up rollout), back to back, alternating which goes first; the ratio of their env steps
per second is taken within each round, whose two timings share the machine's load of that
moment, so that a shared machine's load, which drifts over seconds to minutes, cancels.
Reported: the median round's ratio with the middle half of the rounds' ratios, and the
ratio of the summed timings.

- ``--baseline previous`` (default): the hyperparameter file's configuration (default: the
  benchmark's, ``ppo``) against the baseline :data:`PREVIOUS_DEFAULT`, the configuration
  the current training defaults replaced (2 envs in this process, rollouts of 2 x 1,024
  steps, minibatches of 64, 10 epochs, step size 3e-4, torch's unfused Adam and its
  distribution checks, the evaluations in the training process), both on TendonWalker-v0
  through the training suite's env stack and per-episode metrics callback
  (``tendon_walker_env.training.trainer``), as ``train/ppo.py`` does, without the periodic
  evaluations and checkpoints (timed separately: one evaluation's wall time).  Target: 5x.
- ``--baseline walker2d``: the configuration on TendonWalker-v0 against the same PPO
  settings on Walker2d-v5 with plain SB3 (``Monitor``, ``DummyVecEnv``, ``VecNormalize``), or
  ``--walker2d-normalize compiled`` with the suite's ``VecNormalize``; ``--vec-env`` and
  ``--normalize stock`` choose TendonWalker's stack.  Target: >= 0.95x.

fps = env steps per wall second, updates included (and per CPU second of this process,
which the other processes of a shared machine disturb less; with worker processes, the
training process's CPU alone).

``--concurrent SWAPS`` (against Walker2d-v5) measures the other way round: the two train at
the same time, each in its own process pinned to its own core (``--rounds`` iterations
each), so that they share the machine's load of the same seconds; then they swap cores,
``SWAPS`` times in all.  The ratio of each run's summed timings is reported per core
assignment, and their geometric mean (which cancels a difference between the two cores).
Needs two cores and a configuration stepping its envs in one process.

``--breakdown`` reports instead where an env step's time goes on each, from the wall time of
SB3's own calls inside the same iterations (the envs' ``step_wait``, VecNormalize's share,
the policy's forward pass, the rollout buffer, the rest of the rollout, the update), and the
share of the wall time spent stepping the envs (the physics, the compiled controller and the
env's Python; on every core at once with ``vec_env: parallel``).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import time

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from tendon_walker_env import cli
from tendon_walker_env.config.hyperparameters import DEFAULT_HYPERPARAMETERS, resolve_train_config
from tendon_walker_env.config.train import VEC_ENVS
from tendon_walker_env.evaluation.evaluator import policy_act
from tendon_walker_env.runs.model import distribution_checks
from tendon_walker_env.training.callbacks import EpisodeMetricsCallback
from tendon_walker_env.training.trainer import (
    make_evaluator,
    make_ppo,
    make_training_env,
    normalize,
)

NORMALIZE = ("compiled", "stock")
BASELINES = ("previous", "walker2d")

PREVIOUS_DEFAULT = {
    "n_envs": 2,
    "vec_env": "inline",
    "ppo": {
        "n_steps": 1024,
        "batch_size": 64,
        "n_epochs": 10,
        "learning_rate": 3.0e-4,
        "learning_rate_end": None,
    },
    "policy_kwargs": {"fused_adam": False},
    "check_distributions": True,
    "eval_background": False,
}
"""The baseline of ``--baseline previous``, over the same hyperparameter file: the training
configuration the current defaults replaced, its env count, env stack, rollout, minibatch,
epochs, step size, optimiser kernel, distribution checks and evaluations in place."""

ROUNDS = cli.bounded_int(3, 1000)
SWAPS = cli.bounded_int(2, 100)


class Trainer:
    """One PPO model and the callback its ``learn`` gets; :meth:`iterate` times one PPO
    iteration (a rollout and its update), with torch's distribution checks as its config
    asks (``TrainConfig.check_distributions``, as ``trainer.train`` runs it)."""

    def __init__(self, model, config, callback=None) -> None:
        self.model, self.callback = model, callback
        self.check_distributions = config.check_distributions
        self.steps = model.n_steps * model.n_envs
        self.iterate()  # warm-up

    def iterate(self) -> tuple[float, float]:
        """(wall, CPU) seconds of one ``learn`` of one rollout."""
        with distribution_checks(self.check_distributions):
            wall, cpu = time.perf_counter(), time.process_time()
            self.model.learn(self.steps, callback=self.callback, reset_num_timesteps=False)
            return time.perf_counter() - wall, time.process_time() - cpu


def tendon_walker(config, seed: int, compiled: bool = True) -> Trainer:
    venv = normalize(make_training_env(config, seed=seed), config, compiled=compiled)
    return Trainer(make_ppo(config, venv), config, EpisodeMetricsCallback())


def walker2d(config, seed: int, compiled: bool = False) -> Trainer:
    env = DummyVecEnv(
        [lambda: Monitor(gymnasium.make("Walker2d-v5")) for _ in range(config.n_envs)]
    )
    env.seed(seed)
    return Trainer(make_ppo(config, normalize(env, config, compiled=compiled)), config)


def _concurrent_worker(
    which: str, core: int, config, compiled: bool, rounds: int, barrier, results
) -> None:
    """One side of ``--concurrent``: train ``which`` on ``core`` after both are ready."""
    os.sched_setaffinity(0, {core})
    torch.set_num_threads(config.torch_threads)
    make = tendon_walker if which == "ours" else walker2d
    trainer = make(config, 0, compiled)
    barrier.wait()
    results.put((which, sum(trainer.iterate()[0] for _ in range(rounds))))


def concurrent(config, compiled: dict[str, bool], rounds: int, swaps: int) -> None:
    """``--concurrent``: both at once, one per core, swapping cores ``swaps`` times."""
    context = multiprocessing.get_context("spawn")
    ratios = []
    for swap in range(swaps):
        cores = (0, 1) if swap % 2 == 0 else (1, 0)
        barrier, results = context.Barrier(2), context.Queue()
        workers = [
            context.Process(
                target=_concurrent_worker,
                args=(which, core, config, compiled[which], rounds, barrier, results),
            )
            for which, core in zip(("ours", "theirs"), cores, strict=True)
        ]
        for worker in workers:
            worker.start()
        seconds = dict(results.get() for _ in workers)
        for worker in workers:
            worker.join()
        ratios.append(seconds["theirs"] / seconds["ours"])
        print(
            f"TendonWalker-v0 on core {cores[0]}, Walker2d-v5 on core {cores[1]}: ratio "
            f"{ratios[-1]:.3f}x",
            flush=True,
        )
    print(
        f"ratio, geometric mean over the {swaps} runs: "
        f"{math.exp(np.mean(np.log(ratios))):.3f}x; target >= 0.95"
    )


class _Timed:
    """Replaces ``owner.name`` by a wrapper that adds each call's wall time to ``seconds``."""

    def __init__(self, owner, name: str) -> None:
        self.seconds, self._call = 0.0, getattr(owner, name)
        setattr(owner, name, self)

    def __call__(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return self._call(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - start


BREAKDOWN = (
    ("the envs (the VecEnv's step_wait)", "env"),
    ("VecNormalize's own share of step_wait", "normalize"),
    ("the policy's forward pass", "forward"),
    ("the rollout buffer's add", "buffer"),
    ("the rest of the rollout (callbacks, SB3's loop)", "rest"),
    ("the update (PPO.train)", "update"),
)


def breakdown(trainers: dict[str, Trainer], rounds: int) -> None:
    """``--breakdown``: where one env step's time goes, for each, over ``rounds`` iterations
    alternated between them (wall time of SB3's calls, timed from outside)."""
    timed = {}
    for which, trainer in trainers.items():
        model = trainer.model
        timed[which] = {
            "collect": _Timed(model, "collect_rollouts"),
            "step": _Timed(model.env, "step_wait"),
            "env": _Timed(model.env.venv, "step_wait"),
            "forward": _Timed(model.policy, "forward"),
            "buffer": _Timed(model.rollout_buffer, "add"),
            "update": _Timed(model, "train"),
        }
    for r in range(rounds):
        for trainer in trainers.values() if r % 2 == 0 else reversed(trainers.values()):
            trainer.iterate()
    steps = {which: trainer.steps * rounds for which, trainer in trainers.items()}
    us = {}  # per env step [us]
    for which, t in timed.items():
        seconds = {key: timer.seconds for key, timer in t.items()}
        seconds["normalize"] = seconds["step"] - seconds["env"]
        seconds["rest"] = seconds["collect"] - sum(
            seconds[key] for key in ("step", "forward", "buffer")
        )
        us[which] = {key: 1e6 * value / steps[which] for key, value in seconds.items()}
    names = list(trainers)
    print(f"per env step [us], {rounds} iterations each: " + " / ".join(names))
    for label, key in BREAKDOWN:
        print(f"  {label:50s} " + " / ".join(f"{us[n][key]:6.1f}" for n in names))
    totals = [us[n]["collect"] + us[n]["update"] for n in names]
    print(f"  {'in all':50s} " + " / ".join(f"{t:6.1f}" for t in totals))
    shares = [100 * us[n]["env"] / total for n, total in zip(names, totals, strict=True)]
    print(
        f"  {'share of the wall time stepping the envs [%]':50s} "
        + " / ".join(f"{share:6.1f}" for share in shares)
    )


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="bench_train.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--rounds",
        type=ROUNDS,
        default=30,
        help=f"paired PPO iterations, {ROUNDS.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--baseline",
        choices=BASELINES,
        default="previous",
        help="compare against the previous default configuration (default) or Walker2d-v5",
    )
    parser.add_argument(
        "--hyperparams",
        default=DEFAULT_HYPERPARAMETERS,
        metavar="NAME|FILE",
        help="a shipped hyperparameter file by name or a YAML path (default %(default)s)",
    )
    parser.add_argument(
        "--vec-env", choices=VEC_ENVS, help="TendonWalker's VecEnv (default: the file's)"
    )
    parser.add_argument(
        "--concurrent",
        type=SWAPS,
        metavar="SWAPS",
        help=f"train both at once, one per core, swapping cores SWAPS times, {SWAPS.allowed} "
        "(with --baseline walker2d)",
    )
    parser.add_argument(
        "--normalize",
        choices=NORMALIZE,
        default="compiled",
        help="TendonWalker's VecNormalize: the suite's (compiled step) or SB3's (stock)",
    )
    parser.add_argument(
        "--walker2d-normalize",
        choices=NORMALIZE,
        default="stock",
        help="Walker2d's VecNormalize: SB3's (stock, the target's) or the suite's (compiled)",
    )
    parser.add_argument(
        "--breakdown",
        action="store_true",
        help="instead of the ratio: where an env step's time goes, on each (see above)",
    )
    return parser


def _describe(name: str, config) -> str:
    ppo = config.ppo
    rate = f"{ppo.learning_rate:g}"
    if ppo.learning_rate_end is not None:
        rate += f" to {ppo.learning_rate_end:g}"
    return (
        f"{name}: {config.n_envs} envs ({config.vec_env}), n_steps {ppo.n_steps}, batch "
        f"{ppo.batch_size}, {ppo.n_epochs} epochs, learning rate {rate}, net "
        f"{list(config.policy_kwargs.net_arch.pi)} {config.policy_kwargs.activation_fn}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    compiled = {
        "ours": args.normalize == "compiled",
        "theirs": args.walker2d_normalize == "compiled",
    }
    try:
        config = resolve_train_config(args.hyperparams)
    except (OSError, ValueError) as error:
        parser.error(f"--hyperparams: {error}")
    if args.vec_env is not None:
        config = config.replace(vec_env=args.vec_env)
    if args.concurrent is not None:
        if args.baseline != "walker2d":
            parser.error("--concurrent compares against Walker2d-v5: add --baseline walker2d")
        if config.vec_env == "parallel":
            parser.error("--concurrent pins each side to one core: add --vec-env inline")
        if len(os.sched_getaffinity(0)) < 2:
            parser.error("--concurrent needs two cores")
        concurrent(config, compiled, args.rounds, args.concurrent)
        return 0
    torch.set_num_threads(config.torch_threads)
    ours = tendon_walker(config, 0, compiled["ours"])
    if args.baseline == "previous":
        previous = resolve_train_config(args.hyperparams, overrides=PREVIOUS_DEFAULT)
        names = ("TendonWalker-v0", "previous default")
        print(_describe(names[0], config), flush=True)
        print(_describe(names[1], previous), flush=True)
        theirs = tendon_walker(previous, 0, compiled["ours"])
        target = 5.0
    else:
        names = ("TendonWalker-v0", "Walker2d-v5")
        print(
            _describe("both", config) + f"; VecNormalize: TendonWalker-v0 {args.normalize}, "
            f"Walker2d-v5 {args.walker2d_normalize}",
            flush=True,
        )
        theirs = walker2d(config, 0, compiled["theirs"])
        target = 0.95
    print(
        f"{config.torch_threads} torch thread(s), device {config.device}; {args.rounds} rounds "
        "of one PPO iteration each",
        flush=True,
    )
    if args.breakdown:
        breakdown(dict(zip(names, (ours, theirs), strict=True)), args.rounds)
        ours.model.get_env().close()
        theirs.model.get_env().close()
        return 0
    times = np.zeros((args.rounds, 4))  # our wall, CPU; their wall, CPU [s]
    for r in range(args.rounds):
        if r % 2 == 0:
            times[r, :2], times[r, 2:] = ours.iterate(), theirs.iterate()
        else:
            times[r, 2:], times[r, :2] = theirs.iterate(), ours.iterate()
    fps = {
        "ours": ours.steps / times[:, 0],
        "theirs": theirs.steps / times[:, 2],
        "ours_cpu": ours.steps / times[:, 1],
        "theirs_cpu": theirs.steps / times[:, 3],
    }
    ratios = fps["ours"] / fps["theirs"]
    cpu_ratios = fps["ours_cpu"] / fps["theirs_cpu"]
    summed = (ours.steps * args.rounds / times[:, 0].sum()) / (
        theirs.steps * args.rounds / times[:, 2].sum()
    )
    q1, median, q3 = np.percentile(ratios, [25, 50, 75])
    print(
        f"{names[0]} {ours.steps * args.rounds / times[:, 0].sum():.0f} fps, {names[1]} "
        f"{theirs.steps * args.rounds / times[:, 2].sum():.0f} fps over all rounds"
    )
    print(
        f"ratio: median round {median:.3f}x (middle half of the rounds {q1:.3f}-{q3:.3f}; "
        f"summed timings {summed:.3f}x; per CPU second of the training process, median "
        f"{np.median(cpu_ratios):.3f}x); target >= {target}"
    )
    print("every round: " + ", ".join(f"{x:.2f}" for x in ratios))

    evaluator = make_evaluator(config)
    model = ours.model
    act = policy_act(model.policy, model.get_vec_normalize_env())  # as the callback's
    evaluator.nominal()
    start = time.perf_counter()
    evaluator.evaluate(act, 0)
    evaluation_s = time.perf_counter() - start
    evaluator.close()
    training_s = config.eval_every_steps * times[:, 0].sum() / (ours.steps * args.rounds)
    print(
        f"one periodic evaluation ({config.eval_episodes} episodes): "
        f"{evaluation_s:.2f} s, {100 * evaluation_s / training_s:.1f} % of the "
        f"{config.eval_every_steps:,} steps of training between two"
    )
    model.get_env().close()
    theirs.model.get_env().close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
