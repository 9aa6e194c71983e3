"""Speed-tracking acceptance table of the nominal controller: steady targets and ramps.

For each mass, target profile and seed: fell or not, the mean forward COM speed over the
last 10 s against the target, the per-cycle acceleration achieved during a ramp and its
lag, the RMS per-cycle speed error, the RMS joint tracking error, cost of transport and
recovery ratio.  Default (non-ideal) sensors, initial-state noise scale 1.  Example::

    python eval/speed_tracking.py --seeds 5 --seconds 20

Every flag is checked before the walks (11 cases x --seeds walks of --seconds each).
"""

from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor

from tendon_walker_env import cli
from tendon_walker_env.config import GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.rollout import run_nominal_walk, speed_tracking

CASES = (
    (30.0, 0.6, 0.0, 0.5, 1.0),
    (30.0, 0.8, 0.0, 0.5, 1.0),
    (30.0, 1.0, 0.0, 0.5, 1.0),
    (30.0, 0.5, 0.7, 0.5, 1.0),
    (30.0, 1.0, -0.7, 0.5, 1.0),
    (80.0, 0.6, 0.0, 0.5, 1.0),
    (80.0, 0.8, 0.0, 0.5, 1.0),
    (80.0, 1.0, 0.0, 0.5, 1.0),
    (80.0, 0.5, 0.7, 0.5, 1.0),
    (80.0, 1.0, -0.7, 0.5, 1.0),
    (0.5, 0.5, 0.0, 0.3, 0.6),
)
"""(mass [kg], initial speed [m/s], accel [m/s^2], speed min, speed max [m/s])."""


def run_case(args: tuple) -> dict:
    """One walk of ``(mass, speed, accel, speed_min, speed_max, seed, seconds, ideal)``."""
    mass, speed, accel, low, high, seed, seconds, ideal = args
    gait = GaitConfig(speed_mps=speed, accel_mps2=accel, speed_min_mps=low, speed_max_mps=high)
    result = run_nominal_walk(
        WalkerConfig(mass_kg=mass), gait, SensorConfig(ideal=ideal), seconds=seconds, seed=seed
    )
    track = speed_tracking(result)
    summary = result.summary()
    return {
        "mass": mass,
        "profile": f"{speed:g}"
        if accel == 0
        else f"{speed:g}{accel:+g}->{high if accel > 0 else low:g}",
        "seed": seed,
        "fell": result.fell,
        "mean_last": track.mean_speed_last_mps,
        "target_last": track.target_last_mps,
        "ramp_accel": track.ramp_accel_mps2,
        "lag": track.lag_s,
        "rms_speed": track.rms_cycle_error_mps,
        "rms_joint": summary["rms_tracking_error_rad"],
        "cot": summary["cost_of_transport"],
        "rr": summary["recovery_ratio_mean"],
    }


SEEDS = cli.bounded_int(1, 50)
SECONDS = cli.finite_float(10.0, 600.0, low_inclusive=False)
"""Simulated time per walk [s]: more than the last-10-s window the table reports."""
WORKERS = cli.bounded_int(1, os.cpu_count() or 1, "cores")
"""Processes: at most one per core of this machine."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="speed_tracking.py", description=__doc__.splitlines()[0])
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
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    jobs = [
        (*case, seed, args.seconds, args.ideal_sensors)
        for case in CASES
        for seed in range(args.seeds)
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(run_case, jobs))
    print(
        "| mass [kg] | target [m/s] | seed | fell | mean speed last 10 s [m/s] (target) | "
        "ramp accel [m/s^2] | lag [s] | RMS cycle speed error [m/s] | RMS joint error [rad] "
        "| CoT | recovery ratio |"
    )
    print("|" + "---|" * 11)
    for r in rows:
        print(
            f"| {r['mass']:g} | {r['profile']} | {r['seed']} | {r['fell']} | "
            f"{r['mean_last']:.3f} ({r['target_last']:.2f}) | {r['ramp_accel']:.2f} | "
            f"{r['lag']:.2f} | {r['rms_speed']:.3f} | {r['rms_joint']:.4f} | {r['cot']:.2f} | "
            f"{r['rr']:.3f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
