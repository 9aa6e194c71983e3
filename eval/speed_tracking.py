"""The acceptance table of the nominal controller over the paper's range: every requirement
row by row, met or not (``tendon_walker_env.evaluation.acceptance`` states them).

Writes OUT/acceptance.md (the summary, for the README), OUT/acceptance_runs.csv (every
walk) and OUT/acceptance.png.  Example (about 40 s on 2 cores)::

    python eval/speed_tracking.py --seeds 5 --seconds 20 --out docs/figures
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tendon_walker_env import cli
from tendon_walker_env.config import ControllerConfig, GaitConfig
from tendon_walker_env.evaluation.acceptance import (
    FIELDS,
    env_default_episode,
    figure,
    jobs,
    markdown,
    run_walk,
    summary_rows,
)

SEEDS = cli.bounded_int(1, 50)
SECONDS = cli.finite_float(10.0, 600.0, low_inclusive=False)
WORKERS = cli.bounded_int(1, os.cpu_count() or 1, "cores")


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="speed_tracking.py", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seeds",
        type=SEEDS,
        default=5,
        help=f"seeds 0..N-1 per case, N {SEEDS.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--seconds",
        type=SECONDS,
        default=20.0,
        help=f"simulated time per walk [s], {SECONDS.allowed} (default %(default)s)",
    )
    parser.add_argument("--ideal-sensors", action="store_true", help="controller sees truth")
    parser.add_argument(
        "--workers",
        type=WORKERS,
        default=min(2, WORKERS.high),
        help=f"processes, {WORKERS.allowed} ({WORKERS.high} here; default %(default)s)",
    )
    parser.add_argument(
        "--out", type=cli.output_dir, default=None, help="write the table and figure here"
    )
    parser.add_argument(
        "--params",
        type=cli.input_file,
        default=None,
        help="JSON of controller/gait keywords replacing the defaults (eval/tune_controller.py "
        "--out); the env row is then left out; files get the suffix _params",
    )
    return parser


def _load_params(parser: argparse.ArgumentParser, path: Path) -> dict:
    """The ``--params`` file's controller and gait keywords, checked by their configs (of
    its ``"mean"`` entry if it has one: ``eval/tune_controller.py``'s search mean)."""
    try:
        loaded = json.loads(path.read_text())
        loaded = loaded.get("mean", loaded)
        params = {"controller": loaded.get("controller", {}), "gait": loaded.get("gait", {})}
        ControllerConfig(**params["controller"])
        GaitConfig(**params["gait"])
    except (OSError, json.JSONDecodeError, AttributeError, TypeError, ValueError) as error:
        parser.error(f"argument --params: {path}: {error}")
    return params


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    params, suffix = {}, ""
    if args.params is not None:
        params, suffix = _load_params(parser, args.params), "_params"
    with ProcessPoolExecutor(args.workers) as pool:
        runs = list(pool.map(run_walk, jobs(args.seeds, args.seconds, args.ideal_sensors, params)))
        env_runs = [] if params else list(pool.map(env_default_episode, range(args.seeds)))
    rows = summary_rows(runs, env_runs)
    text = markdown(rows, args.seeds, args.seconds)
    if params:
        text = f"Parameters of {args.params}: {json.dumps(params)}.\n\n" + text
    print(text)
    if args.out is not None:
        with cli.output_directory(args.out) as out:
            (out / f"acceptance{suffix}.md").write_text(text)
            with open(out / f"acceptance{suffix}_runs.csv", "w", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=FIELDS)
                writer.writeheader()
                writer.writerows(runs)
            figure(runs, out / f"acceptance{suffix}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
