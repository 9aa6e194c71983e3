"""Run the nominal controller alone and write DIR/nominal_walk.csv plus a one-line summary.

Example::

    python eval/nominal_walk.py --mass 30 --speed 1.0 --accel 0.0 --seconds 20 --out runs/walk

The target speed starts at --speed; with a non-zero --accel it ramps (after
--steady-cycles cycles) until --speed-max (accel > 0) or --speed-min (accel < 0).  The
speeds not given are derived from --mass by dynamic similarity (the 30 kg walker's 0.8,
0.5 and 1.0 m/s at the same Froude number).  Every flag is checked before the walk;
the output directory is created only when the walk is done.
"""

from __future__ import annotations

import argparse
import sys

from tendon_walker_env import cli
from tendon_walker_env.config import ACTUATIONS, SensorConfig, WalkerConfig
from tendon_walker_env.sim.rollout import run_nominal_walk, summary_line, write_csv

SECONDS = cli.finite_float(5.0, 600.0)
"""Simulated time [s]: at least one complete walking cycle at every mass (the first ends
after about 1.3 s at 30 kg, 3.3 s at 500 kg), at most 780,000 control ticks (0.1 kg)."""
NOISE_SCALE = cli.finite_float(0.0, 10.0)
"""Initial-state noise multiplier [-] (see ``simulation.initial_state``)."""


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="nominal_walk.py", description=__doc__.splitlines()[0])
    cli.add_walk_flags(parser, steady_cycles=True)
    parser.add_argument(
        "--seconds",
        type=SECONDS,
        default=20.0,
        help=f"simulated time [s], {SECONDS.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--seed", type=cli.SEED, default=0, help=f"seed of all randomness, {cli.SEED.allowed}"
    )
    parser.add_argument(
        "--noise-scale",
        type=NOISE_SCALE,
        default=1.0,
        help=f"initial-state noise, see simulation.initial_state, {NOISE_SCALE.allowed}",
    )
    parser.add_argument("--ideal-sensors", action="store_true", help="controller sees truth")
    parser.add_argument("--no-strings", action="store_true", help="remove the elastic strings")
    parser.add_argument("--actuation", choices=ACTUATIONS, default=WalkerConfig.actuation)
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    return parser


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The flags, with ``walker``, ``gait`` (resolved) and ``sensors`` configs added; a bad
    value exits 2 naming its flag."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.walker, args.gait = cli.walk_configs(
        parser, args, strings=not args.no_strings, actuation=args.actuation
    )
    args.sensors = SensorConfig(ideal=args.ideal_sensors)
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    result = run_nominal_walk(
        args.walker,
        args.gait,
        args.sensors,
        seconds=args.seconds,
        seed=args.seed,
        noise_scale=args.noise_scale,
    )
    with cli.output_directory(args.out) as out:
        write_csv(result, out / "nominal_walk.csv")
    print(summary_line(result))
    if result.summary()["cycles"] == 0:
        ended = f"fell at {result.fall_time_s:.2f} s" if result.fell else "ended"
        print(
            f"nominal_walk.py: note: the walk {ended} before completing a walking cycle; "
            "the recovery ratio needs one and is not computed"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
