"""Judge a trained checkpoint against the nominal controller and the analytic model (eqs. 6-7).

    python eval/evaluate.py --run-dir RUN_DIR [--checkpoint best] --out DIR [--seeds 5]
        [--accels A ...] [--speeds V ...] [--masses M ...] [--workers 2]

Loads the checkpoint (its model and its own VecNormalize statistics, hashes checked against
``checkpoint.json``), the run's env keywords (``config.yaml``) and its env layout
(``metadata.json``, checked against the env this version builds), then runs one
deterministic episode per held-out seed (2,000,000, 2,000,001, ...) and case (masses x
speeds x commanded ramp accelerations; every other env keyword the run's) for the policy and
for the nominal controller alone, and matches the analytic walker to every cycle
(``tendon_walker_env.evaluation.suite``).  Writes ``DIR/PREFIX.csv`` (episode and cycle
rows, ``evaluation.suite.COLUMNS``), ``DIR/PREFIX.md`` (mean ± SD over seeds, the policy's
gain, the distance of both MuJoCo controllers from the model) and ``DIR/PREFIX.png``
(PREFIX ``evaluation`` unless ``--prefix``).  A missing, corrupt or mismatched file of the
run directory, or a bad flag, exits 2 naming it, before anything is written.
"""

from __future__ import annotations

import argparse
import sys
import time

from tendon_walker_env import cli
from tendon_walker_env.evaluation import evaluator as evaluation
from tendon_walker_env.evaluation import matching, report, suite
from tendon_walker_env.runs import layout

SEEDS = cli.bounded_int(1, 100)
WORKERS = cli.bounded_int(1, 8)
STEPS = cli.bounded_int(10, 100_000)
MAX_VALUES = 8
PREFIX = cli.file_stem(".csv", ".md", ".png")
OTHER_ACCELS_MPS2 = (0.0, 0.3, 1.2)
"""Commanded accelerations evaluated beside the run's own by default [m/s^2]: steady
walking, a gentle ramp and the paper's hardest."""


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="evaluate.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--run-dir", type=cli.run_dir_in, required=True, help="a run directory of ppo.py"
    )
    cli.add_checkpoint_flag(parser)
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--prefix",
        type=PREFIX,
        default="evaluation",
        help="file name stem of the outputs (default %(default)s)",
    )
    parser.add_argument(
        "--seeds",
        type=SEEDS,
        default=5,
        help=f"held-out episodes per case, {SEEDS.allowed}, seeds "
        f"{evaluation.HELD_OUT_FIRST_SEED}.. (default %(default)s)",
    )
    parser.add_argument(
        "--accels",
        type=cli.ACCEL_MPS2,
        nargs="+",
        default=None,
        help=f"commanded ramp accelerations [m/s^2], each {cli.ACCEL_MPS2.allowed}, distinct, "
        f"at most {MAX_VALUES} (default: the run's and "
        f"{', '.join(f'{a:g}' for a in OTHER_ACCELS_MPS2)})",
    )
    parser.add_argument(
        "--speeds",
        type=cli.SPEED_MPS,
        nargs="+",
        default=None,
        help=f"initial speeds [m/s], each {cli.SPEED_MPS.allowed}, distinct, at most "
        f"{MAX_VALUES} (default: the run's)",
    )
    parser.add_argument(
        "--masses",
        type=cli.MASS_KG,
        nargs="+",
        default=None,
        help=f"walker masses [kg], each {cli.MASS_KG.allowed}, distinct, at most {MAX_VALUES} "
        "(default: the run's; a policy walks any mass, but was trained at the run's)",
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
        default=suite.default_workers(),
        help=f"processes, {WORKERS.allowed} (default %(default)s: measured faster here)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[suite.Job]]:
    """The flags and the jobs; a bad flag or run directory exits 2 naming it."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        layout.check_run_dir(args.run_dir)  # names what is missing (config.yaml, metadata.json)
        config, checkpoint = evaluation.load_run(args.run_dir, args.checkpoint)
    except (layout.RunDirError, ValueError) as error:
        parser.error(str(error))
    base = dict(config.env_kwargs)
    accels = args.accels or sorted({float(base["accel_mps2"]), *OTHER_ACCELS_MPS2})
    speeds = args.speeds or [base["speed_mps"]]
    masses = args.masses or [float(base["mass_kg"])]
    for flag, values in (("--accels", accels), ("--speeds", speeds), ("--masses", masses)):
        cli.check_list(parser, flag, values, MAX_VALUES)
    seeds = evaluation.held_out_seeds(args.seeds)
    jobs = []
    flags = {"mass_kg": "--masses", "speed_mps": "--speeds", "accel_mps2": "--accels"}
    for mass in masses:
        for speed in speeds:
            for accel in accels:
                case = suite.Case(float(mass), speed, float(accel))
                kwargs = case.env_kwargs(base)
                with cli.flag_errors(parser, flags):
                    evaluation.make_env(config.env_id, kwargs).close()
                jobs.append(
                    suite.Job(
                        case,
                        kwargs,
                        seeds,
                        ("policy", "nominal"),
                        run_dir=str(args.run_dir),
                        checkpoint=args.checkpoint,
                        max_episode_steps=args.max_episode_steps,
                        env_id=config.env_id,
                    )
                )
    args.steps = int(checkpoint.manifest["steps"])
    return args, jobs


def main(argv: list[str] | None = None) -> int:
    args, jobs = parse_args(argv)
    print(
        f"[evaluate] {args.run_dir} ({args.checkpoint}, {args.steps:,} steps): {len(jobs)} "
        f"cases x {args.seeds} seeds x policy, nominal; {args.workers} worker(s)",
        flush=True,
    )
    start = time.perf_counter()
    rows = suite.walk(jobs, workers=args.workers, progress=not args.no_progress)
    walked = time.perf_counter() - start
    rows += matching.analytic_matches(rows)
    header = (
        f"Evaluation of `{args.run_dir}` ({args.checkpoint} checkpoint, {args.steps:,} steps) "
        f"on {args.seeds} held-out seeds ({evaluation.HELD_OUT_FIRST_SEED}...): mean ± SD "
        f"over seeds. Command: `python eval/evaluate.py {' '.join(sys.argv[1:])}`."
    )
    text = report.markdown(rows, header)
    with cli.output_directory(args.out) as out:
        report.write_csv(rows, out / f"{args.prefix}.csv")
        (out / f"{args.prefix}.md").write_text(text)
        report.plot(rows, out / f"{args.prefix}.png")
    print(text, end="")
    print(
        f"[evaluate] {len(rows)} rows; walks {walked:.1f} s, total "
        f"{time.perf_counter() - start:.1f} s; wrote {args.out / args.prefix}.csv/.md/.png"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
