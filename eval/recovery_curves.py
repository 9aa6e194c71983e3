"""Reproduce the paper's Fig. 5: recovery ratio against average acceleration, two walker sizes.

    python eval/recovery_curves.py --source analytic --out DIR

writes ``DIR/recovery_curves.csv`` (one row per walk; invalid walks are kept with their
status and ``valid=False``), ``DIR/recovery_curves.png`` (the generalised recovery ratio of
eqs. 1-4), ``DIR/recovery_curves_cavagna.png`` (Cavagna's classic form) and
``DIR/claims.md`` (whether the paper's three claims about Fig. 5 hold, with the numbers;
only for two masses).  Every flag is checked first; the directory is created only when the
walks are done and the claims checked.
"""

from __future__ import annotations

import argparse
import sys
import time

from tendon_walker_env import cli, curves

MAX_MASSES = 6
MAX_SPEEDS = 20
ACCEL_COUNT = cli.bounded_int(2, 1001)
MAX_WALKS = 10_000
"""Walks per run: about 6 ms and 50 kB each on this machine (one minute, 0.5 GB)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="recovery_curves.py", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "--source", default="analytic", choices=sorted(curves.SOURCES), help="walker model"
    )
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--masses",
        type=cli.MASS_KG,
        nargs="+",
        default=list(curves.FIG5_MASSES_KG),
        help=f"walker masses [kg], each {cli.MASS_KG.allowed}, distinct, at most {MAX_MASSES} "
        "(the claims need exactly two; default 0.5 30)",
    )
    parser.add_argument(
        "--speeds",
        type=cli.SPEED_MPS,
        nargs="+",
        default=list(curves.FIG5_SPEEDS_MPS),
        help=f"initial speeds [m/s], each {cli.SPEED_MPS.allowed}, distinct, at most "
        f"{MAX_SPEEDS} (a speed that is not a walk gives invalid rows; default 0.6 0.7 0.8 0.9)",
    )
    parser.add_argument(
        "--accel-count",
        type=ACCEL_COUNT,
        default=curves.FIG5_ACCEL_COUNT,
        help=f"accelerations per curve, evenly over [-1.2, 1.2] m/s^2, {ACCEL_COUNT.allowed}; "
        f"masses x speeds x accelerations at most {MAX_WALKS} walks (default %(default)s)",
    )
    return parser


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The flags, with the ``grid`` of walks added; a bad value exits 2 naming its flag."""
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.check_list(parser, "--masses", args.masses, MAX_MASSES)
    cli.check_list(parser, "--speeds", args.speeds, MAX_SPEEDS)
    walks = len(args.masses) * len(args.speeds) * args.accel_count
    if walks > MAX_WALKS:
        parser.error(
            f"--masses x --speeds x --accel-count = {len(args.masses)} x {len(args.speeds)} x "
            f"{args.accel_count} = {walks} walks; at most {MAX_WALKS}"
        )
    flags = {"masses_kg": "--masses", "mass_kg": "--masses", "speed_mps": "--speeds"}
    with cli.flag_errors(parser, {**flags, "accel_count": "--accel-count"}):
        args.grid = curves.Grid.with_accel_count(args.masses, args.speeds, args.accel_count)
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
    walks = len(args.grid.walks())
    print(
        f"[recovery_curves] {args.source}: {walks} walks ({len(args.grid.masses_kg)} masses x "
        f"{len(args.grid.speeds_mps)} speeds x {len(args.grid.accels_mps2)} accelerations)...",
        flush=True,
    )
    start = time.perf_counter()
    rows = curves.rows_for(args.source, args.grid)
    elapsed = time.perf_counter() - start
    claims = None
    if len(args.grid.masses_kg) == 2:
        claims = (
            claims_markdown(rows, "recovery_ratio")
            + "\n"
            + claims_markdown(rows, "recovery_ratio_cavagna")
        )
    with cli.output_directory(args.out) as out:
        curves.write_csv(rows, out / "recovery_curves.csv")
        curves.plot_recovery_curves(rows, out / "recovery_curves.png")
        curves.plot_recovery_curves(
            rows, out / "recovery_curves_cavagna.png", column="recovery_ratio_cavagna"
        )
        if claims is not None:
            (out / "claims.md").write_text(claims)
    if claims is not None:
        print(claims, end="")
    valid = sum(bool(r["valid"]) for r in rows)
    print(
        f"[recovery_curves] wrote {args.out / 'recovery_curves.csv'} ({len(rows)} walks, "
        f"{valid} valid, {elapsed:.2f} s simulated) and recovery_curves.png to {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
