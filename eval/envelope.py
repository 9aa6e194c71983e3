"""The nominal walk's speed envelope: the steady speeds the nominal controller holds, per mass,
with the default walk and the push-off walk.

    python eval/envelope.py --out DIR [--masses 0.5 30 80] [--seeds 5] [--workers 2]

Walks the nominal controller steadily at each speed of ``--speeds`` (given for the 30 kg
walker, moved to each mass at the same Froude number) on held-out seeds (2,000,000, ...);
a speed is held when no episode falls and each covers 90-110 % of the target's travel
(``tendon_walker_env.evaluation.envelope``).  Writes ``DIR/envelope.md`` (the slowest and
fastest held speed per mass and walk, "<=" / ">=" where the grid's own bound held, then
every speed) and ``DIR/envelope.csv``.  A bad
flag exits 2 before anything runs; the directory is written when every walk is done.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time

from tendon_walker_env import cli
from tendon_walker_env.evaluation import envelope
from tendon_walker_env.evaluation.evaluator import HELD_OUT_FIRST_SEED, held_out_seeds

SEEDS = cli.bounded_int(1, 100)
WORKERS = cli.bounded_int(1, 8)
SPEED = cli.finite_float(0.1, 1.8)
DEFAULT_SPEEDS = [round(0.2 + 0.1 * k, 1) for k in range(14)]  # 0.2 ... 1.5 m/s at 30 kg


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="envelope.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--masses",
        type=cli.MASS_KG,
        nargs="+",
        default=[0.5, 30.0, 80.0],
        help=f"walker masses [kg], each {cli.MASS_KG.allowed} (default 0.5 30 80)",
    )
    parser.add_argument(
        "--walks",
        nargs="+",
        choices=list(envelope.WALKS),
        default=list(envelope.WALKS),
        help="the nominal walks (default both)",
    )
    parser.add_argument(
        "--speeds",
        type=SPEED,
        nargs="+",
        default=DEFAULT_SPEEDS,
        help=f"steady speeds of the 30 kg walker [m/s], each {SPEED.allowed} (default 0.2 to "
        "1.5 by 0.1), moved to each mass at the same Froude number",
    )
    parser.add_argument(
        "--seeds",
        type=SEEDS,
        default=5,
        help=f"held-out episodes per speed, {SEEDS.allowed}, seeds {HELD_OUT_FIRST_SEED}.. "
        "(default %(default)s)",
    )
    parser.add_argument(
        "--workers", type=WORKERS, default=2, help=f"processes, {WORKERS.allowed} (default 2)"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for flag, values in (("--masses", args.masses), ("--speeds", args.speeds)):
        cli.check_list(parser, flag, values, 20)
    started = time.monotonic()
    rows = envelope.envelope_rows(
        args.masses, args.walks, args.speeds, held_out_seeds(args.seeds), args.workers
    )
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "envelope.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    header = (
        "# The nominal walk's speed envelope\n\n"
        f"`python eval/envelope.py --seeds {args.seeds}`: steady walks of the nominal "
        "controller, speeds of the 30 kg walker moved to each mass at the same Froude "
        f"number; held = no fall and 90-110 % of the target's travel on all {args.seeds} "
        "held-out seeds."
    )
    (args.out / "envelope.md").write_text(envelope.markdown(rows, header))
    for (mass, walk), span in envelope.envelopes(rows).items():
        text = "none held" if span is None else f"{span[0]:.2f}-{span[1]:.2f} m/s"
        print(f"{mass:g} kg, {walk} walk: {text}")
    print(f"{len(rows)} speeds in {time.monotonic() - started:.0f} s; {args.out / 'envelope.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
