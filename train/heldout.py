"""Judge a trained run on held-out seeds: its policy against the nominal controller alone.

    python train/heldout.py RUN_DIR [RUN_DIR ...] [--checkpoint best] [--seeds 10]
        [--out DIR] [--env-kwargs KEY=VALUE ...]

Loads the checkpoint (its model and its own VecNormalize statistics, checked to belong
together), the run's env keywords and its env layout (checked against the env this version
builds: ``evaluation.load_run``) from ``RUN_DIR`` alone, runs one deterministic episode
per seed for the policy and for the nominal controller (zero residual) on the same seeds
(``tendon_walker_env.evaluation.evaluator.evaluate_run``; seeds from 2,000,000 on, never used
in training or in the periodic evaluation), and prints a markdown table: each metric's mean
and range over the seeds for both, and the policy's change.  ``--env-kwargs`` evaluates both
on a variant of the run's task (e.g. ``hold_cycles=3``: longer holds between the ramps,
which the cycle-averaged ramp estimator can resolve); the table's first line names it.
With ``--out`` it also writes ``DIR/heldout.md`` and ``DIR/heldout.csv`` (one row per
controller and seed).  Given several run directories (the same command on several training
seeds), it judges each on the same held-out seeds and adds a table of every run's policy
mean side by side with their mean and range and the nominal's: how much the training seed
moves the result; the CSV then starts with a ``run`` column.  A missing or corrupt run
directory or checkpoint, or a bad env keyword, exits 2 naming it, before anything is
written.  ``eval/evaluate.py`` runs the same episodes over more cases, per cycle, and
against the analytic model too.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

from tendon_walker_env import cli
from tendon_walker_env.config.train import env_kwargs_from_strings
from tendon_walker_env.evaluation import grid
from tendon_walker_env.evaluation.evaluator import HELD_OUT_FIRST_SEED, evaluate_run, held_out_seeds
from tendon_walker_env.runs import checkpoints, layout

SEEDS = cli.bounded_int(1, 100)
WORKERS = cli.bounded_int(1, 16)
SPEED = cli.SPEED_MPS
ACCEL = cli.finite_float(0.0, 1.2, low_inclusive=False)
ROWS = (
    ("fell", "falls (fraction of episodes)"),
    ("return", "episode return"),
    ("cost_of_transport", "cost of transport (positive work) [-]"),
    ("recovery_ratio", "recovery ratio, generalised (eqs. 1-4) [-]"),
    ("recovery_ratio_cavagna", "recovery ratio, Cavagna's form [-]"),
    ("tracking_rms_rad", "joint tracking RMS [rad]"),
    ("speed_error_rms_mps", "speed error RMS [m/s]"),
    ("ramp_accel_mps2", "acceleration over each ramp, cycle windows, commanded sign [m/s^2]"),
    ("ramp_up_accel_mps2", "the same over the up ramps [m/s^2]"),
    ("ramp_down_accel_mps2", "the same over the down ramps [m/s^2]"),
    ("ramp_target_accel_mps2", "the same estimator on the target speed's track [m/s^2]"),
    ("ramp_accel_error_rms_mps2", "ramp by ramp, achieved minus the target's, RMS [m/s^2]"),
    ("ramps", "complete ramps per episode"),
    ("ramp_time_fraction", "time on ramps (fraction of the episode) [-]"),
    ("distance_m", "distance [m]"),
    ("target_distance_m", "the target speed's travel over the episode [m]"),
    ("distance_ratio", "distance / target travel [-]"),
    ("residual_ratio", "residual / nominal command [-]"),
)
"""The table's rows: metric key and label."""


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="heldout.py", description=__doc__.splitlines()[0])
    parser.add_argument(
        "run_dirs",
        type=cli.run_dir_in,
        nargs="+",
        metavar="RUN_DIR",
        help="run directories of train/ppo.py",
    )
    cli.add_checkpoint_flag(parser)
    parser.add_argument(
        "--seeds",
        type=SEEDS,
        default=10,
        help=f"held-out episodes, {SEEDS.allowed}, seeds {HELD_OUT_FIRST_SEED}.. (default 10)",
    )
    parser.add_argument("--out", type=cli.output_dir, default=None, help="write the table here")
    parser.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="a variant of the run's task: these env keywords over the run's, typed by the "
        "env's config (e.g. hold_cycles=3); default: the run's task",
    )
    grid = parser.add_argument_group(
        "task grid", "judge the policy cell by cell over the walker's command envelope"
    )
    grid.add_argument(
        "--grid",
        action="store_true",
        help="the task grid (tendon_walker_env.evaluation.grid) instead of the run's task: "
        "alternating ramps, levels, random and steady cells, each on the held-out seeds; "
        "writes grid.md and grid.csv to --out",
    )
    grid.add_argument(
        "--grid-speeds",
        type=SPEED,
        nargs=2,
        metavar=("SLOW", "FAST"),
        default=None,
        help="the grid's slowest and fastest speeds [m/s] (default: the run's task's bounds)",
    )
    grid.add_argument(
        "--grid-accel",
        type=ACCEL,
        default=None,
        help="the levels and random cells' acceleration [m/s^2] (default: the run's task's)",
    )
    grid.add_argument(
        "--workers",
        type=WORKERS,
        default=2,
        help=f"processes the grid's cells are spread over, {WORKERS.allowed} (default 2)",
    )
    return parser


def _cell(values: list[float]) -> str:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return "n/a"
    mean = sum(finite) / len(finite)
    return f"{mean:.3g} ({min(finite):.3g} to {max(finite):.3g})"


def best_criterion(run_dir: Path) -> str | None:
    """The criterion that picked ``run_dir``'s ``best/`` (its manifest's ``best_metric``), or
    None where the manifest does not say."""
    try:
        manifest = checkpoints.read_manifest(Path(run_dir) / layout.BEST_DIR)
    except layout.RunDirError:
        return None
    criterion = manifest.get("best_metric")
    return criterion if isinstance(criterion, str) else None


def table(evaluation, env_overrides: dict | None = None, criterion: str | None = None) -> str:
    """The markdown table of an ``Evaluation``: mean (range) per metric, and the change;
    ``env_overrides``: the task variant it ran, named in the first line; ``criterion``: the
    best-checkpoint criterion that chose the checkpoint, named there too."""
    variant = ""
    if env_overrides:
        shown = ", ".join(f"{key}={value!r}" for key, value in env_overrides.items())
        variant = f" on the run's task with {shown}"
    chosen = f" (best by {criterion})" if criterion else ""
    lines = [
        f"{len(evaluation.seeds)} held-out seeds ({evaluation.seeds[0]}...){variant}, "
        f"checkpoint at {evaluation.steps:,} steps{chosen}; mean (min to max) over the seeds:",
        "",
        "| metric | policy | nominal controller | change |",
        "|---|---|---|---|",
    ]
    for key, label in ROWS:
        policy = [e[key] for e in evaluation.policy_episodes]
        nominal = [e[key] for e in evaluation.nominal_episodes]
        p, n = evaluation.policy[key], evaluation.nominal[key]
        change = "n/a"
        if math.isfinite(p) and math.isfinite(n):
            change = f"{p - n:+.3g}" + (f" ({(p - n) / abs(n):+.0%})" if n != 0 else "")
        lines.append(f"| {label} | {_cell(policy)} | {_cell(nominal)} | {change} |")
    return "\n".join(lines) + "\n"


def runs_table(names: list[str], evaluations: list) -> str:
    """The markdown table of several runs' evaluations on the same held-out seeds: each run's
    policy mean per metric, their mean (min to max), and the nominal's mean: one value when
    every run has the nominal walk of the same task, else each run's, in the runs' order."""
    lines = [
        f"{len(evaluations)} runs on the same {len(evaluations[0].seeds)} held-out seeds; "
        "each run's policy mean over the seeds:",
        "",
        "| metric | " + " | ".join(names) + " | runs: mean (min to max) | nominal controller |",
        "|---|" + "---|" * (len(names) + 2),
    ]
    for key, label in ROWS:
        means = [e.policy[key] for e in evaluations]
        nominal = [e.nominal[key] for e in evaluations]
        cells = [f"{m:.3g}" if math.isfinite(m) else "n/a" for m in [*means, math.nan]]
        cells[-1] = _cell(means)
        texts = [f"{n:.3g}" if math.isfinite(n) else "n/a" for n in nominal]
        cells.append(texts[0] if len(set(texts)) == 1 else " / ".join(texts))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for run_dir in args.run_dirs:
        try:
            layout.check_run_dir(run_dir)  # names what is missing (config.yaml, metadata.json)
        except layout.RunDirError as error:
            parser.error(str(error))
    seeds = held_out_seeds(args.seeds)
    if args.grid:
        return _grid(parser, args, seeds)
    if args.grid_speeds is not None or args.grid_accel is not None:
        parser.error("--grid-speeds and --grid-accel go with --grid")
    evaluations = []
    try:
        overrides = env_kwargs_from_strings(cli.key_value_pairs(args.env_kwargs))
        for run_dir in args.run_dirs:
            evaluations.append(evaluate_run(run_dir, args.checkpoint, seeds, overrides))
    except (layout.RunDirError, ValueError) as error:
        parser.error(str(error))
    texts = []
    for run_dir, evaluation in zip(args.run_dirs, evaluations, strict=True):
        criterion = best_criterion(run_dir) if args.checkpoint == layout.BEST_DIR else None
        text = table(evaluation, overrides, criterion)
        texts.append(text if len(evaluations) == 1 else f"{run_dir}: {text}")
    if len(evaluations) > 1:
        texts.append(runs_table([Path(r).name for r in args.run_dirs], evaluations))
    text = "\n".join(texts)
    print(text, end="")
    if args.out is not None:
        several = len(evaluations) > 1
        with cli.output_directory(args.out) as out:
            (out / "heldout.md").write_text(text)
            with open(out / "heldout.csv", "w", newline="") as handle:
                writer = csv.writer(handle)
                keys = [key for key, _ in ROWS]
                writer.writerow([*(["run"] if several else []), "controller", "seed", *keys])
                for run_dir, evaluation in zip(args.run_dirs, evaluations, strict=True):
                    run = [str(run_dir)] if several else []
                    for name, episodes in (
                        ("policy", evaluation.policy_episodes),
                        ("nominal", evaluation.nominal_episodes),
                    ):
                        for seed, episode in zip(evaluation.seeds, episodes, strict=True):
                            writer.writerow([*run, name, seed, *(episode[k] for k in keys)])
    return 0


def _grid(parser: argparse.ArgumentParser, args: argparse.Namespace, seeds) -> int:
    """``--grid``: every run's task grid, printed, and written to ``--out`` (to
    ``--out/<run name>`` for several runs)."""
    if args.env_kwargs:
        parser.error("--env-kwargs does not go with --grid: the grid's cells set the task")
    results = []
    try:
        for run_dir in args.run_dirs:
            low, high, accel = grid.run_task_bounds(run_dir)
            low, high = args.grid_speeds or (low, high)
            if args.grid_accel is not None:
                accel = args.grid_accel
            elif accel == 0.0:
                parser.error(f"{run_dir}: its task has no acceleration; give --grid-accel A")
            envelope = grid.Envelope(low, high, accel)
            cells, evaluations = grid.evaluate_grid(
                run_dir, args.checkpoint, seeds, envelope, args.workers
            )
            results.append((run_dir, envelope, cells, evaluations))
    except (layout.RunDirError, ValueError) as error:
        parser.error(str(error))
    several = len(results) > 1
    for run_dir, envelope, cells, evaluations in results:
        text = grid.grid_table(cells, evaluations, envelope)
        print(f"{run_dir}: {text}" if several else text, end="")
        if args.out is not None:
            with cli.output_directory(
                Path(args.out) / Path(run_dir).name if several else args.out
            ) as out:
                grid.write_grid(out, cells, evaluations, envelope)
    return 0


if __name__ == "__main__":
    sys.exit(main())
