"""Reproduce the paper's Fig. 5: recovery ratio against average acceleration, two walker sizes.

    python eval/recovery_curves.py --source analytic --out DIR

writes ``DIR/recovery_curves.csv`` (one row per walk; invalid walks are kept with their
status and ``valid=False``), ``DIR/recovery_curves.png`` (the generalised recovery ratio of
eqs. 1-4), ``DIR/recovery_curves_cavagna.png`` (Cavagna's classic form) and
``DIR/claims.md`` (whether the paper's three claims about Fig. 5 hold, with the numbers).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tendon_walker_env import curves


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--source", default="analytic", choices=sorted(curves.SOURCES), help="walker model"
    )
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument(
        "--masses", type=float, nargs="+", default=list(curves.FIG5_MASSES_KG), help="[kg]"
    )
    parser.add_argument(
        "--speeds", type=float, nargs="+", default=list(curves.FIG5_SPEEDS_MPS), help="[m/s]"
    )
    parser.add_argument(
        "--accel-count",
        type=int,
        default=curves.FIG5_ACCEL_COUNT,
        help="accelerations per curve, evenly over [-1.2, 1.2] m/s^2",
    )
    args = parser.parse_args(argv)
    try:
        args.grid = curves.Grid.with_accel_count(args.masses, args.speeds, args.accel_count)
    except ValueError as error:
        parser.error(str(error))
    return args


def claims_markdown(rows, column: str) -> str:
    lines = [f"Claims about Fig. 5 on `{column}`:", ""]
    for check in curves.check_claims(rows, column):
        lines.append(
            f"- {check.claim}: **{'holds' if check.holds else 'does not hold'}**. {check.evidence}"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    walks = len(args.grid.walks())
    print(
        f"[recovery_curves] {args.source}: {walks} walks ({len(args.grid.masses_kg)} masses x "
        f"{len(args.grid.speeds_mps)} speeds x {len(args.grid.accels_mps2)} accelerations)...",
        flush=True,
    )
    start = time.perf_counter()
    rows = curves.rows_for(args.source, args.grid)
    elapsed = time.perf_counter() - start
    csv_path = args.out / "recovery_curves.csv"
    curves.write_csv(rows, csv_path)
    curves.plot_recovery_curves(rows, args.out / "recovery_curves.png")
    curves.plot_recovery_curves(
        rows, args.out / "recovery_curves_cavagna.png", column="recovery_ratio_cavagna"
    )
    if len(args.grid.masses_kg) == 2:
        text = (
            claims_markdown(rows, "recovery_ratio")
            + "\n"
            + claims_markdown(rows, "recovery_ratio_cavagna")
        )
        (args.out / "claims.md").write_text(text)
        print(text, end="")
    valid = sum(bool(r["valid"]) for r in rows)
    print(
        f"[recovery_curves] wrote {csv_path} ({len(rows)} walks, {valid} valid, "
        f"{elapsed:.2f} s simulated) and recovery_curves.png to {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
