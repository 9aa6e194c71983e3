"""Benchmark: sweep throughput on Ray Tune against one train/ppo.py run, and Ray's overhead.

    nice -n 10 python bench/bench_sweep.py [--steps 20480] [--trials 2] [--out DIR]

Three timings of the same training (the default hyperparameter file, ``--steps`` env steps
per run, an evaluation of one episode at the start and the end), each a fresh process, as
a user runs them:

1. ``train/ppo.py`` alone: one run;
2. ``train/sweep.py --max-concurrent 1``: ``--trials`` trials (accelerations 0.3, 0.5, ...)
   one after another, Ray started in the process (``--address local``);
3. ``train/sweep.py`` with ``--trials`` at once (``--max-concurrent`` = trials).

Throughput = env steps of all runs / the command's wall time (start-up, evaluations and
Ray's shutdown included).  Overhead per trial start = (the sequential sweep's wall time - the
sum of its trials' training time, ``summary.json``'s ``wall_time_s``) / trials, against the
same for train/ppo.py (the process start and imports): the difference is Ray's (its start-up
spread over the trials, a worker process per trial, Tune's bookkeeping).  The machine's load
average is printed beside: the timings are as good as the machine is quiet.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tendon_walker_env import cli
from tendon_walker_env.training.sweep_ray import TELEMETRY_ENV

ROOT = Path(__file__).resolve().parents[1]
PPO, SWEEP = ROOT / "train" / "ppo.py", ROOT / "train" / "sweep.py"


def timed(command: list[str]) -> float:
    """Wall time [s] of ``command``, which must succeed."""
    started = time.perf_counter()
    done = subprocess.run(command, env={**os.environ, **TELEMETRY_ENV}, capture_output=True)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        sys.exit(f"bench_sweep: {' '.join(command)} failed:\n{done.stderr.decode()[-2000:]}")
    return wall


def train_seconds(run: Path) -> float:
    return float(json.loads((run / "summary.json").read_text())["wall_time_s"])


STEPS = cli.bounded_int(64, 10_000_000)
TRIALS = cli.bounded_int(1, 64)


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="bench_sweep.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--steps", type=STEPS, default=20480, help=f"env steps per run, {STEPS.allowed}"
    )
    parser.add_argument(
        "--trials", type=TRIALS, default=2, help=f"trials per sweep, {TRIALS.allowed}"
    )
    parser.add_argument("--out", type=cli.output_dir, help="where the runs go (default a temp dir)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.out is not None and args.out.is_dir() and any(args.out.iterdir()):
        parser.error(f"argument --out: {args.out} is not empty; expected a new or empty directory")
    out = args.out or Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    common = ["--total-timesteps", str(args.steps), "--eval-every-steps", str(args.steps)]
    common += ["--eval-episodes", "1"]
    accels = [f"{0.3 + 0.2 * i:g}" for i in range(args.trials)]

    load = os.getloadavg()[0]
    ppo = [sys.executable, str(PPO), "--accel", accels[0], *common, "--no-progress-bar"]
    ppo_wall = timed([*ppo, "--run-dir", str(out / "ppo")])
    ppo_train = train_seconds(out / "ppo")
    walls, trains = {}, {}
    for concurrent in (1, args.trials):
        sweep_dir = out / f"sweep_{concurrent}"
        command = [sys.executable, str(SWEEP), "--accel", *accels, *common]
        command += ["--out", str(sweep_dir), "--max-concurrent", str(concurrent)]
        walls[concurrent] = timed([*command, "--verbose", "0"])
        runs = sorted((sweep_dir / "runs").iterdir())
        trains[concurrent] = sum(train_seconds(run) for run in runs)
    load = max(load, os.getloadavg()[0])

    total = args.steps * args.trials
    ppo_overhead = ppo_wall - ppo_train
    sweep_overhead = (walls[1] - trains[1]) / args.trials
    rows = [
        ("train/ppo.py, 1 run", ppo_wall, args.steps / ppo_wall, f"{ppo_overhead:.1f}"),
        (
            f"sweep, {args.trials} trials, 1 at a time",
            walls[1],
            total / walls[1],
            f"{sweep_overhead:.1f}",
        ),
        (
            f"sweep, {args.trials} trials at once",
            walls[args.trials],
            total / walls[args.trials],
            "",
        ),
    ]
    print(
        f"bench_sweep: {args.steps:,} env steps per run, {os.cpu_count()} cores, "
        f"load average up to {load:.1f}; runs in {out}"
    )
    print(f"{'':38s} {'wall [s]':>9s} {'steps/s':>9s} {'overhead per start [s]':>23s}")
    for name, wall, rate, overhead in rows:
        print(f"{name:38s} {wall:9.1f} {rate:9.0f} {overhead:>23s}")
    print(
        f"Ray's overhead per trial start: {sweep_overhead - ppo_overhead:.1f} s; "
        f"{args.trials} trials at once: {walls[1] / walls[args.trials]:.2f}x the sequential "
        f"sweep's throughput, {rows[2][2] / rows[0][2]:.2f}x one train/ppo.py run's"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
