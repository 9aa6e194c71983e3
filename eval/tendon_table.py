"""Do the strings store and return energy?  The same walk with and without them, both actuations.

Writes DIR/tendon_table.md (markdown, for the README) and DIR/tendon_table.csv: for each of
proximal/direct x with/without tendons, the per-cycle peak elastic energy and work the
strings return (mean over complete cycles), and the cost of transport (eq. 5, positive and
absolute actuator work).  Example::

    python eval/tendon_table.py --mass 30 --speed 1.0 --seconds 20 --out runs/tendons
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from tendon_walker_env.config import GaitConfig, SensorConfig, WalkerConfig
from tendon_walker_env.rollout import run_nominal_walk, tendon_cycle_stats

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


def table_rows(mass_kg: float, speed_mps: float, seconds: float, seed: int) -> list[dict]:
    """One row per actuation x tendons on the same gait, seed and initial state."""
    gait = GaitConfig(
        speed_mps=speed_mps, speed_min_mps=min(0.5, speed_mps), speed_max_mps=max(1.0, speed_mps)
    )
    rows = []
    for actuation in ("proximal", "direct"):
        for tendons in (True, False):
            walker = WalkerConfig(mass_kg=mass_kg, tendons=tendons, actuation=actuation)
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
                    "peak_tendon_energy_j": float(np.mean(stats.peak_energy_j)),
                    "tendon_returned_work_j": float(np.mean(stats.returned_work_j)),
                    "cost_of_transport": summary["cost_of_transport"],
                    "cost_of_transport_abs": summary["cost_of_transport_abs"],
                    "rms_tracking_error_rad": summary["rms_tracking_error_rad"],
                    "recovery_ratio": summary["recovery_ratio_mean"],
                }
            )
    return rows


def markdown(rows: list[dict], mass_kg: float, speed_mps: float, seconds: float) -> str:
    head = (
        f"Nominal controller, {mass_kg:g} kg, target {speed_mps:g} m/s, {seconds:g} s, "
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
    return head + "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mass", type=float, default=30.0, help="total mass [kg]")
    parser.add_argument("--speed", type=float, default=1.0, help="target speed [m/s]")
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--seed", type=int, default=0, help="seed of all randomness")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error(f"--seconds={args.seconds} must be > 0")
    try:
        rows = table_rows(args.mass, args.speed, args.seconds, args.seed)
    except ValueError as err:
        print(f"tendon_table.py: error: {err}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    text = markdown(rows, args.mass, args.speed, args.seconds)
    (args.out / "tendon_table.md").write_text(text)
    with open(args.out / "tendon_table.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
