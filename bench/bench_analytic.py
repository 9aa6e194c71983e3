"""Benchmark: the whole Fig. 5 grid of the analytic walker, against the same walks one by one.

    python bench/bench_analytic.py [--repeats 5]

The requirement: the grid (2 masses x 4 speeds x 25 accelerations = 200 walks,
each 8 settling cycles and one measured cycle) in at most 2 s wall on one core.  The peer
is the same code run walk by walk (batches of one), timed in the same process on a sample
of walks and scaled to the grid, so the ratio says what the vectorised batch buys.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from tendon_walker_env import cli  # noqa: E402
from tendon_walker_env.analysis import analytic, curves  # noqa: E402

REPEATS = cli.bounded_int(1, 100)
"""Timed runs of the grid (about 1.2 s each)."""
SAMPLE = cli.bounded_int(1, len(curves.Grid().walks()))
"""Walks timed one by one (about 0.35 s each), at most the grid's 200."""


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="bench_analytic.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--repeats",
        type=REPEATS,
        default=5,
        help=f"timed runs of the grid, {REPEATS.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--sample",
        type=SAMPLE,
        default=8,
        help=f"walks timed one by one, {SAMPLE.allowed} (default %(default)s)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    grid = curves.Grid()
    walks = grid.walks()
    params = {m: analytic.WalkerParams.for_mass(m) for m in grid.masses_kg}
    batch_s = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        curves.analytic_rows(grid)
        batch_s.append(time.perf_counter() - start)
    step = max(1, len(walks) // args.sample)
    sample = walks[::step][: args.sample]
    start = time.perf_counter()
    for mass, speed, accel in sample:
        analytic.simulate_walk(params[mass], speed, accel)
    single_s = (time.perf_counter() - start) / len(sample) * len(walks)
    best = min(batch_s)
    print(
        f"Fig. 5 grid, {len(walks)} walks: batch best {best:.3f} s, median "
        f"{statistics.median(batch_s):.3f} s over {args.repeats} runs "
        f"(requirement <= 2 s): {'PASS' if best <= 2.0 else 'FAIL'}"
    )
    print(
        f"walk by walk (extrapolated from {len(sample)}): {single_s:.2f} s; "
        f"batch is {single_s / best:.0f}x faster"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
