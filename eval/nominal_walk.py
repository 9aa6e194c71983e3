"""Run the nominal controller alone and write DIR/nominal_walk.csv plus a one-line summary.

Example::

    python eval/nominal_walk.py --mass 30 --speed 1.0 --accel 0.0 --seconds 20 --out runs/walk

The target speed starts at --speed; with a non-zero --accel it ramps (after
--steady-cycles cycles) until --speed-max (accel > 0) or --speed-min (accel < 0).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tendon_walker_env.config import GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.rollout import run_nominal_walk, summary_line, write_csv


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mass", type=float, default=30.0, help="total mass [kg]")
    parser.add_argument("--speed", type=float, default=1.0, help="initial target speed [m/s]")
    parser.add_argument("--accel", type=float, default=0.0, help="average acceleration [m/s^2]")
    parser.add_argument(
        "--speed-min",
        type=float,
        default=None,
        help="lowest target speed [m/s] (default: min(0.5, speed))",
    )
    parser.add_argument(
        "--speed-max",
        type=float,
        default=None,
        help="highest target speed [m/s] (default: max(1.0, speed))",
    )
    parser.add_argument(
        "--steady-cycles", type=int, default=2, help="cycles at the initial speed before the ramp"
    )
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--seed", type=int, default=0, help="seed of all randomness")
    parser.add_argument(
        "--noise-scale",
        type=float,
        default=1.0,
        help="initial-state noise, see controller.initial_state",
    )
    parser.add_argument("--ideal-sensors", action="store_true", help="controller sees truth")
    parser.add_argument("--no-tendons", action="store_true", help="remove the elastic strings")
    parser.add_argument("--actuation", choices=("proximal", "direct"), default="proximal")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error(f"--seconds={args.seconds} must be > 0")
    if args.noise_scale < 0:
        parser.error(f"--noise-scale={args.noise_scale} must be >= 0")
    return args


def configs(args: argparse.Namespace) -> tuple[WalkerConfig, GaitConfig, SensorConfig]:
    """The frozen configs the flags describe (ValueError on a bad value)."""
    walker = WalkerConfig(mass_kg=args.mass, tendons=not args.no_tendons, actuation=args.actuation)
    speed_min = min(0.5, args.speed) if args.speed_min is None else args.speed_min
    speed_max = max(1.0, args.speed) if args.speed_max is None else args.speed_max
    gait = GaitConfig(
        speed_mps=args.speed,
        accel_mps2=args.accel,
        speed_min_mps=speed_min,
        speed_max_mps=speed_max,
        steady_cycles=args.steady_cycles,
    )
    return walker, gait, SensorConfig(ideal=args.ideal_sensors)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        walker, gait, sensors = configs(args)
        result = run_nominal_walk(
            walker,
            gait,
            sensors,
            seconds=args.seconds,
            seed=args.seed,
            noise_scale=args.noise_scale,
        )
    except ValueError as err:
        print(f"nominal_walk.py: error: {err}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(result, args.out / "nominal_walk.csv")
    print(summary_line(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
