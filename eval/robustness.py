"""Robustness curves: a trained policy and the nominal controller over a magnitude sweep of
each perturbation family, on the same held-out seeds.

    python eval/robustness.py --run-dir RUN_DIR [--checkpoint best] --out DIR [--seeds 6]
        [--families F ...] [--max-episode-steps N] [--workers 2]

Loads the checkpoint (its model and statistics, checked as ``eval/evaluate.py`` does) and
the run's env keywords, then for each family of ``--families`` (default all:
the families of ``tendon_walker_env.tasks.perturbations`` that have a sweep,
``tasks.families`` for the built-in ones) and each magnitude of its sweep runs one
deterministic episode per held-out seed
(2,000,000, 2,000,001, ...) under the policy and under the nominal controller alone, the
same perturbation for both (the controller's internal model is never changed).  Writes
``DIR/robustness.md`` (the largest magnitude each controller survives on every seed per
family, then survival, cost of transport and speed error per magnitude),
``DIR/robustness.csv`` (those per magnitude and controller), ``DIR/robustness_episodes.csv``
(every episode) and ``DIR/robustness.png`` (one panel per family: survival and cost of
transport against magnitude, policy vs nominal).  ``--magnitudes`` replaces the sweep of a
single family.  ``--nominal-only`` walks the nominal controller alone on the run's task,
with ``--env-kwargs KEY=VALUE ...`` over the run's env keywords (the nominal with another
setting, e.g. ``capture_step=false``; the checkpoint is not loaded).  A bad flag or run
directory exits 2 naming it, before anything runs.
"""

from __future__ import annotations

import argparse
import sys
import time

import gymnasium

from tendon_walker_env import cli
from tendon_walker_env.config.train import env_kwargs_from_strings
from tendon_walker_env.evaluation import evaluator as evaluation
from tendon_walker_env.evaluation import robustness
from tendon_walker_env.runs import layout

SEEDS = cli.bounded_int(1, 100)
WORKERS = cli.bounded_int(1, 8)
STEPS = cli.bounded_int(10, 100_000)
MAGNITUDE = cli.finite_float(-1000.0, 1000.0)
MAX_MAGNITUDES = 12


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="robustness.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--run-dir", type=cli.run_dir_in, required=True, help="a run directory of train/ppo.py"
    )
    cli.add_checkpoint_flag(parser)
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--seeds",
        type=SEEDS,
        default=6,
        help=f"held-out episodes per magnitude, {SEEDS.allowed}, seeds "
        f"{evaluation.HELD_OUT_FIRST_SEED}.. (default %(default)s)",
    )
    parser.add_argument(
        "--families",
        nargs="+",
        choices=list(robustness.families()),
        default=list(robustness.families()),
        metavar="FAMILY",
        help=f"perturbation families, of {', '.join(robustness.families())} (default all)",
    )
    parser.add_argument(
        "--magnitudes",
        type=MAGNITUDE,
        nargs="+",
        default=None,
        help="with one family: the magnitudes to sweep instead of its own (distinct, at most "
        f"{MAX_MAGNITUDES}; the unperturbed walk is always run)",
    )
    parser.add_argument(
        "--max-episode-steps",
        type=STEPS,
        default=None,
        help=f"episode length [env steps], {STEPS.allowed} (default: the env's, 1000)",
    )
    parser.add_argument(
        "--workers",
        type=WORKERS,
        default=2,
        help=f"processes, {WORKERS.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--nominal-only",
        action="store_true",
        help="the nominal controller alone on the run's task (no policy)",
    )
    parser.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="with --nominal-only: these env keywords over the run's, typed by the env's "
        "config (e.g. capture_step=false)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def parse_args(argv: list[str] | None = None):
    """The flags, the run's config and the jobs; a bad flag or run directory exits 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.families = list(dict.fromkeys(args.families))
    magnitudes = None
    if args.magnitudes is not None:
        if len(args.families) != 1:
            parser.error("argument --magnitudes: give exactly one family with --families")
        cli.check_list(parser, "--magnitudes", args.magnitudes, MAX_MAGNITUDES)
        magnitudes = {args.families[0]: sorted(args.magnitudes)}
    if args.env_kwargs and not args.nominal_only:
        parser.error("argument --env-kwargs: only with --nominal-only (a policy walks its run's)")
    try:
        layout.check_run_dir(args.run_dir)
        config, checkpoint = evaluation.load_run(args.run_dir, args.checkpoint)
        overrides = env_kwargs_from_strings(cli.key_value_pairs(args.env_kwargs))
    except (layout.RunDirError, ValueError) as error:
        parser.error(str(error))
    jobs = robustness.make_jobs(
        args.families,
        {**config.env_kwargs, **overrides},
        evaluation.held_out_seeds(args.seeds),
        config.env_id,
        args.max_episode_steps,
        magnitudes,
    )
    for job in jobs:  # every job's env keywords and perturbation are the env's to check
        with cli.flag_errors(parser, {"sensor_latency_s": "--magnitudes (sensor_latency_s)"}):
            env = evaluation.make_env(job.env_id, job.env_kwargs)
            try:
                robustness.check_magnitude(job.family, job.magnitude)
            finally:
                env.close()
    args.steps = int(checkpoint.manifest["steps"])
    registered = gymnasium.spec(config.env_id).max_episode_steps
    args.episode_steps = args.max_episode_steps or registered
    return args, jobs


def main(argv: list[str] | None = None) -> int:
    args, jobs = parse_args(argv)
    controllers = ("nominal",) if args.nominal_only else robustness.CONTROLLERS
    print(
        f"[robustness] {args.run_dir} ({args.checkpoint}, {args.steps:,} steps): "
        f"{len(args.families)} families, {len(jobs)} walks x {args.seeds} seeds x "
        f"{', '.join(controllers)}; {args.workers} worker(s)",
        flush=True,
    )
    start = time.perf_counter()
    policy_run = None if args.nominal_only else str(args.run_dir)
    episodes = robustness.walk(
        jobs, policy_run, args.checkpoint, args.workers, progress=not args.no_progress
    )
    walked = time.perf_counter() - start
    episodes = robustness.expand(episodes, args.families, controllers)
    summary = robustness.summarise(episodes)
    who = (
        f"The nominal controller of `{args.run_dir}` alone"
        + (f" with {' '.join(args.env_kwargs)}" if args.env_kwargs else "")
        if args.nominal_only
        else f"Robustness of `{args.run_dir}` ({args.checkpoint} checkpoint, {args.steps:,} "
        "steps) against the nominal controller"
    )
    header = (
        f"{who}, one perturbation at a time, on {args.seeds} held-out "
        f"seeds ({evaluation.HELD_OUT_FIRST_SEED}...), episodes of {args.episode_steps} env "
        f"steps; walks {walked:.0f} s on {args.workers} worker(s). Command: "
        f"`python eval/robustness.py {' '.join(sys.argv[1:] if argv is None else argv)}`."
    )
    text = robustness.markdown(summary, args.families, header, controllers)
    title = (
        f"the nominal controller of {args.run_dir.name}, {args.seeds} held-out seeds"
        if args.nominal_only
        else f"{args.run_dir.name} ({args.checkpoint}) vs the nominal controller, "
        f"{args.seeds} held-out seeds"
    )
    with cli.output_directory(args.out) as out:
        robustness.write_csv(summary, robustness.SUMMARY_COLUMNS, out / "robustness.csv")
        columns = ("family", "magnitude", "controller", "seed", *robustness.EPISODE_COLUMNS)
        robustness.write_csv(episodes, columns, out / "robustness_episodes.csv")
        (out / "robustness.md").write_text(text)
        robustness.plot(summary, args.families, out / "robustness.png", title, controllers)
    print(text, end="")
    print(
        f"[robustness] walks {walked:.1f} s, total {time.perf_counter() - start:.1f} s; wrote "
        f"{args.out}/robustness.md/.csv/_episodes.csv/.png"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
