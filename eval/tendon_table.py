"""Do the strings store and return energy?  The same walk with and without them, both actuations.

Writes DIR/tendon_table.md (markdown, for the README) and DIR/tendon_table.csv: for each of
proximal/direct x with/without tendons, the per-cycle peak elastic energy and work the
strings return (mean over complete cycles), and the cost of transport (eq. 5, positive and
absolute actuator work).  Example::

    python eval/tendon_table.py --mass 30 --speed 1.0 --seconds 20 --out runs/tendons

Speeds not given are derived from --mass by dynamic similarity.  Every flag is checked
before the four walks; the output directory is created only when they are done.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys

import numpy as np

from tendon_walker_env import cli
from tendon_walker_env.config import GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.sim.rollout import run_nominal_walk, tendon_cycle_stats

SECONDS = cli.finite_float(5.0, 600.0)
"""Simulated time of each of the four walks [s]: at least one complete walking cycle at
every mass (the first ends after about 1.3 s at 30 kg, 3.3 s at 500 kg)."""

COLUMNS = (
    "actuation",
    "tendons",
    "fell",
    "distance_m",
    "cycles",
    "peak_tendon_energy_j",
    "tendon_returned_work_j",
    "cost_of_transport",
    "cost_of_transport_abs",
    "rms_tracking_error_rad",
    "recovery_ratio",
)


def _mean(values: np.ndarray) -> float:
    return float(np.mean(values)) if values.size else math.nan


def table_rows(mass_kg: float, gait: GaitConfig, seconds: float, seed: int) -> list[dict]:
    """One row per actuation x tendons on the same gait, seed and initial state; the
    per-cycle means are NaN for a walk without a complete cycle (it fell or stalled)."""
    rows = []
    for actuation in ("proximal", "direct"):
        for tendons in (True, False):
            walker = WalkerConfig(mass_kg=mass_kg, strings=tendons, actuation=actuation)
            result = run_nominal_walk(walker, gait, SensorConfig(), seconds=seconds, seed=seed)
            stats = tendon_cycle_stats(result)
            summary = result.summary()
            rows.append(
                {
                    "actuation": actuation,
                    "tendons": tendons,
                    "fell": summary["fell"],
                    "distance_m": summary["distance_m"],
                    "cycles": len(stats.peak_energy_j),
                    "peak_tendon_energy_j": _mean(stats.peak_energy_j),
                    "tendon_returned_work_j": _mean(stats.returned_work_j),
                    "cost_of_transport": summary["cost_of_transport"],
                    "cost_of_transport_abs": summary["cost_of_transport_abs"],
                    "rms_tracking_error_rad": summary["rms_tracking_error_rad"],
                    "recovery_ratio": summary["recovery_ratio_mean"],
                }
            )
    return rows


def markdown(rows: list[dict], mass_kg: float, speed_mps: float, seconds: float) -> str:
    head = (
        f"Nominal controller, {mass_kg:g} kg, target {speed_mps:.3g} m/s, {seconds:g} s, "
        "default sensors; energies and work are means over complete walking cycles.\n\n"
    )
    titles = (
        "actuation",
        "tendons",
        "fell",
        "distance [m]",
        "cycles",
        "peak string energy per cycle [J]",
        "work strings return per cycle [J]",
        "CoT (positive work)",
        "CoT (absolute work)",
        "RMS tracking error [rad]",
        "recovery ratio",
    )
    lines = ["| " + " | ".join(titles) + " |", "|" + "---|" * len(titles)]
    for r in rows:
        lines.append(
            f"| {r['actuation']} | {'yes' if r['tendons'] else 'no'} | {r['fell']} | "
            f"{r['distance_m']:.2f} | {r['cycles']} | {r['peak_tendon_energy_j']:.2f} | "
            f"{r['tendon_returned_work_j']:.2f} | {r['cost_of_transport']:.3f} | "
            f"{r['cost_of_transport_abs']:.3f} | {r['rms_tracking_error_rad']:.4f} | "
            f"{r['recovery_ratio']:.3f} |"
        )
    if any(r["cycles"] == 0 for r in rows):
        lines.append("\nnan: the walk has no complete walking cycle (it fell or stalled first).")
    return head + "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="tendon_table.py", description=__doc__.splitlines()[0])
    cli.add_walk_flags(parser, accel=False)
    parser.add_argument(
        "--seconds",
        type=SECONDS,
        default=20.0,
        help=f"simulated time of each walk [s], {SECONDS.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--seed", type=cli.SEED, default=0, help=f"seed of all randomness, {cli.SEED.allowed}"
    )
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    return parser


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The flags, with the resolved ``gait`` added; a bad value exits 2 naming its flag."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _, args.gait = cli.walk_configs(parser, args)
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    rows = table_rows(args.mass, args.gait, args.seconds, args.seed)
    text = markdown(rows, args.mass, args.gait.speed_mps, args.seconds)
    with cli.output_directory(args.out) as out:
        (out / "tendon_table.md").write_text(text)
        with open(out / "tendon_table.csv", "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
