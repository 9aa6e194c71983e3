"""Benchmark: the README's main job, from process start to its final line, against plain SB3
PPO on Walker2d-v5 for as many steps, measured in the same sitting.

    python bench/bench_main_job.py [--steps 450000] [--previous]

Each is a fresh process, run one after the other on an otherwise idle machine, and timed
from its start to its exit:

1. the reference: ``stable_baselines3.PPO("MlpPolicy", "Walker2d-v5")`` with SB3's defaults
   (one env, rollouts of 2,048 steps, minibatches of 64, 10 epochs), one torch thread,
   ``--steps`` env steps (default 450,000: the main job's);
2. the main job, ``python train/ppo.py --accel 0.7`` (into a temporary run directory);
3. with ``--previous``, the same command on the baseline configuration that the current
   training defaults replaced (``bench_train.PREVIOUS_DEFAULT`` over the benchmark's
   hyperparameter file).

This machine's speed drifts 3-7x from day to day, so a wall time means something only next
to the reference's from the same sitting: the ratio main job / reference is the figure
(target <= 0.25), beside the wall times themselves (target <= 90 s).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_train import PREVIOUS_DEFAULT  # noqa: E402

from tendon_walker_env import cli  # noqa: E402

STEPS = cli.bounded_int(2048, 10_000_000)

REFERENCE = """
import sys, time, torch
torch.set_num_threads(1)
from stable_baselines3 import PPO
steps = int(sys.argv[1])
start = time.perf_counter()
model = PPO("MlpPolicy", "Walker2d-v5", seed=0, device="cpu", verbose=0)
model.learn(steps)
print(f"{steps / (time.perf_counter() - start):.0f} fps inside learn", flush=True)
"""


def timed(command: list[str], label: str) -> float:
    """Run ``command`` (its output to this one's), return its wall time [s]."""
    print(f"{label}: {' '.join(command)}", flush=True)
    start = time.perf_counter()
    subprocess.run(command, cwd=ROOT, check=True)
    seconds = time.perf_counter() - start
    print(f"{label}: {seconds:.1f} s", flush=True)
    return seconds


def previous_file(directory: Path) -> Path:
    """``bench_train.PREVIOUS_DEFAULT`` as a hyperparameter file over the benchmark's."""
    ppo, policy = PREVIOUS_DEFAULT["ppo"], PREVIOUS_DEFAULT["policy_kwargs"]
    path = directory / "previous_default.yml"
    path.write_text(
        "TendonWalker-v0:\n"
        "  base: ppo\n"
        f"  n_envs: {PREVIOUS_DEFAULT['n_envs']}\n"
        f"  vec_env: {PREVIOUS_DEFAULT['vec_env']}\n"
        "  ppo: {" + ", ".join(f"{k}: {v!r}" for k, v in ppo.items()) + "}\n"
        f"  policy_kwargs: {{fused_adam: {str(policy['fused_adam']).lower()}}}\n"
    )
    return path


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="bench_main_job.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--steps",
        type=STEPS,
        default=450_000,
        help=f"the reference's env steps, {STEPS.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--previous", action="store_true", help="also time the previous default configuration"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        where = Path(scratch)
        python = sys.executable
        reference = timed([python, "-c", REFERENCE, str(args.steps)], "reference")
        job = [python, "train/ppo.py", "--accel", "0.7", "--overwrite"]
        main_job = timed([*job, "--run-dir", str(where / "main_job")], "main job")
        print(
            f"main job {main_job:.1f} s (target <= 90 s); reference ({args.steps:,} steps of "
            f"Walker2d-v5) {reference:.1f} s; ratio {main_job / reference:.3f} (target <= 0.25)"
        )
        if args.previous:
            hyperparams = str(previous_file(where))
            before = timed(
                [*job, "--hyperparams", hyperparams, "--run-dir", str(where / "previous")],
                "previous default",
            )
            print(
                f"previous default {before:.1f} s, ratio {before / reference:.3f}; the main job "
                f"takes {main_job / before:.3f} of its time ({before / main_job:.2f}x faster)"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
