"""Sweeps of training runs on Ray Tune: one run per combination, or a hyperparameter search.

    export RAY_USAGE_STATS_ENABLED=0 RAY_USAGE_STATS_REPORT_URL=http://127.0.0.1:1/
    python train/sweep.py --accel -1.2 -0.6 0 0.6 1.2 --mass 0.5 30 --seeds 3 \\
        --total-timesteps 300000 --out runs/sweeps/fig5      # 30 trials, on this machine
    python train/sweep.py ... --address auto                # the same on a running cluster
    python train/sweep.py --search --trials 16 --accel 0.7 --total-timesteps 200000 \\
        --out runs/sweeps/search                             # PPO hyperparameters, ASHA
    python train/ppo.py --hyperparams runs/sweeps/search/best_hyperparams.yml --accel 0.7
    python train/sweep.py --hyperparams strings --accel 0.7 --mass 30 80 --seeds 3 \\
        --out runs/sweeps/strings                            # every string design (variant)

Each trial is train/ppo.py's training (the same function, the same hyperparameter file and
flags) into SWEEP_DIR/runs/<trial>, a normal run directory. A hyperparameter file with
variants (strings: the string designs) trains each of them (--variants: some of them) as
one more axis of the grid; eval/string_designs.py judges such a sweep on held-out seeds.
SWEEP_DIR/sweep.csv and sweep.md list every trial (configuration, final and best
evaluation, wall time, status, error). Run the same command again to resume an interrupted
sweep: finished trials are kept, the others continue from their last checkpoint. A failed
trial is retried up to --max-failures times and then reported with its error; the others
go on. Ctrl-C: Tune stops the trials, saves its state and the tables list them as
unfinished. Exit status: 0 when every trial finished (or was stopped early by the search),
1 when some failed or are unfinished, 2 for a bad flag or without Ray (install it with pip
install -e ".[sweep]"), 130 if a second Ctrl-C quits before Tune has saved.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from tendon_walker_env import cli
from tendon_walker_env.config.goals import METRIC_GOALS
from tendon_walker_env.config.hyperparameters import DEFAULT_HYPERPARAMETERS
from tendon_walker_env.config.train import EnvConfig

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ppo import non_negative_int, positive_int

SWEEP_TRAIN_FLAGS = ("total_timesteps", "n_envs", "eval_every_steps", "eval_episodes")
"""train/ppo.py flags a sweep passes to every trial (the rest come from --hyperparams)."""


def build_parser() -> argparse.ArgumentParser:
    env = EnvConfig().keywords()
    parser = cli.ArgumentParser(
        prog="sweep.py",
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    task = parser.add_argument_group("what to sweep")
    task.add_argument(
        "--accel",
        type=float,
        nargs="+",
        metavar="A",
        help=f"ramp accelerations [m/s^2], one trial each (default the env's, {env['accel_mps2']})",
    )
    task.add_argument(
        "--mass",
        type=float,
        nargs="+",
        metavar="M",
        help=f"walker masses [kg], one trial each (default the env's, {env['mass_kg']})",
    )
    task.add_argument(
        "--seeds",
        type=positive_int,
        default=1,
        metavar="N",
        help="seeds per combination: the file's seed + 0 ... N-1 (default 1)",
    )
    task.add_argument(
        "--variants",
        nargs="+",
        metavar="NAME",
        help="the --hyperparams file's variants to train, one trial each (default: all of "
        "them in a grid, none in a search)",
    )
    task.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="other env keywords for every trial, typed as in train/ppo.py",
    )

    run = parser.add_argument_group(
        f"every trial's training (default: from {DEFAULT_HYPERPARAMETERS})"
    )
    run.add_argument(
        "--total-timesteps", type=positive_int, metavar="N", help="env steps per trial [steps]"
    )
    run.add_argument("--n-envs", type=positive_int, metavar="N", help="envs per trial")
    run.add_argument(
        "--eval-every-steps",
        type=positive_int,
        metavar="N",
        help="evaluation (and checkpoint) period [steps]; each evaluation is reported to Tune",
    )
    run.add_argument(
        "--eval-episodes", type=positive_int, metavar="N", help="evaluation episodes (seeds)"
    )
    run.add_argument(
        "--hyperparams",
        default=DEFAULT_HYPERPARAMETERS,
        metavar="NAME|FILE",
        help="hyperparameters, as train/ppo.py's: a shipped file by name or a YAML path "
        f"(default {DEFAULT_HYPERPARAMETERS})",
    )

    search = parser.add_argument_group("search mode (PPO hyperparameters, ASHA early stopping)")
    search.add_argument(
        "--search", action="store_true", help="search hyperparameters on one task instead of a grid"
    )
    search.add_argument(
        "--trials", type=positive_int, default=16, metavar="N", help="trial budget (default 16)"
    )
    ranked = [name for name, goal in METRIC_GOALS.items() if goal is not None]
    search.add_argument(
        "--metric",
        choices=ranked,
        default="return",
        help="evaluation metric to rank trials by (default return)",
    )
    search.add_argument(
        "--grace-steps",
        type=positive_int,
        metavar="N",
        help="ASHA: steps before a trial may be stopped (default 1/9 of the budget, at least "
        "one evaluation period)",
    )
    search.add_argument(
        "--reduction-factor",
        type=positive_int,
        default=3,
        metavar="N",
        help="ASHA: 1/N of the trials go on at each rung (default 3)",
    )
    search.add_argument(
        "--search-seed",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="seed of the sampling (default 0)",
    )
    search.add_argument(
        "--best-out",
        type=cli.output_file(".yml", ".yaml"),
        metavar="FILE",
        help="where the best hyperparameters go (default SWEEP_DIR/best_hyperparams.yml)",
    )

    where = parser.add_argument_group("where it runs")
    where.add_argument(
        "--out",
        type=cli.output_dir,
        required=True,
        metavar="SWEEP_DIR",
        help="the sweep directory; an existing one of the same sweep is resumed",
    )
    where.add_argument(
        "--address",
        default="local",
        help="'local' (default: Ray in this process, a trial per core), 'auto' (the cluster "
        "this machine joined), HOST:PORT or ray://HOST:PORT",
    )
    where.add_argument(
        "--node-ip-address",
        metavar="IP",
        help="with --address local: the address Ray's processes talk on (default Ray's choice; "
        "127.0.0.2 keeps them on loopback)",
    )
    where.add_argument(
        "--max-concurrent",
        type=positive_int,
        metavar="N",
        help="trials at once (default: as many as the cluster's CPUs)",
    )
    where.add_argument(
        "--max-failures",
        type=non_negative_int,
        default=2,
        metavar="N",
        help="retries of a failed trial before it is reported as an error (default 2)",
    )
    where.add_argument(
        "--verbose", type=int, choices=(0, 1, 2), default=1, help="Tune's output (default 1)"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    args = parser.parse_args(argv)
    if importlib.util.find_spec("ray") is None:
        print(
            'sweep.py: error: Ray Tune is not installed; install it with pip install -e ".[sweep]"',
            file=sys.stderr,
        )
        return 2

    from tendon_walker_env import ENV_ID
    from tendon_walker_env.config.hyperparameters import (
        hyperparameter_file,
        hyperparameter_variants,
    )
    from tendon_walker_env.config.train import env_kwargs_from_strings
    from tendon_walker_env.training import sweep, sweep_dir, sweep_spec

    try:
        overrides = {
            name: getattr(args, name)
            for name in SWEEP_TRAIN_FLAGS
            if getattr(args, name) is not None
        }
        hyperparams = str(hyperparameter_file(args.hyperparams).resolve())
        variants = args.variants
        if variants is None:
            variants = [] if args.search else list(hyperparameter_variants(hyperparams, ENV_ID))
        known = hyperparameter_variants(hyperparams, ENV_ID)
        unknown = [name for name in variants if name not in known]
        if unknown:
            raise ValueError(
                f"--variants {' '.join(unknown)}: not in {args.hyperparams} "
                f"(its variants: {', '.join(known) or 'none'})"
            )
        spec = sweep_spec.SweepSpec(
            mode="search" if args.search else "grid",
            accels_mps2=tuple(args.accel or ()),
            masses_kg=tuple(args.mass or ()),
            seeds=args.seeds,
            hyperparams=hyperparams,
            variants=tuple(variants),
            env_kwargs=env_kwargs_from_strings(cli.key_value_pairs(args.env_kwargs)),
            overrides=overrides,
            trials=args.trials if args.search else 1,
            metric=args.metric,
            grace_steps=args.grace_steps,
            reduction_factor=args.reduction_factor,
            search_seed=args.search_seed,
            max_failures=args.max_failures,
        )
        outcome = sweep.run_sweep(
            spec,
            args.out,
            address=args.address,
            max_concurrent=args.max_concurrent,
            best_out=args.best_out,
            node_ip_address=args.node_ip_address,
            verbose=args.verbose,
        )
    except ValueError as err:
        parser.error(str(err))  # exits with status 2
    except KeyboardInterrupt:
        print(
            f"sweep.py: interrupted; run the same command again to resume {args.out}",
            file=sys.stderr,
        )
        return 130

    rows = outcome.rows
    done = sum(row["status"] == "finished" for row in rows)
    print(
        f"sweep {'resumed' if outcome.restored else 'ran'}: {len(rows)} trials, {done} finished, "
        f"{len(outcome.failed)} failed, in {outcome.wall_time_s:.0f} s; "
        f"{Path(args.out) / sweep_dir.CSV_FILE}, {Path(args.out) / sweep_dir.MD_FILE}"
    )
    for row in outcome.failed:
        print(f"  {row['trial']}: {row['error']}", file=sys.stderr)
    if outcome.best_hyperparams is not None:
        print(f"best hyperparameters: {outcome.best_hyperparams}")
    unfinished = [row for row in rows if row["status"] == "unfinished"]
    if unfinished:
        print(f"{len(unfinished)} trials unfinished: run the same command again to resume them")
    return 1 if outcome.failed or unfinished else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
