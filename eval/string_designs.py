"""Judge the string designs of a sweep by their trained policies, on held-out seeds.

    python train/sweep.py --hyperparams strings --accel 0.7 --mass 30 80 --seeds 3 \\
        --out runs/sweeps/strings
    python eval/string_designs.py runs/sweeps/strings [SWEEP_DIR ...] --out DIR [--seeds 10]

Every finished trial of the sweeps (a run directory with ``final/``; a sweep still running
is judged on the trials it has finished; a grid of every design on one seed, then a second
sweep of the leading designs on more seeds, are judged together) walks its own task on the
held-out seeds (2,000,000, ...) with its checkpoint (``--checkpoint``, default final:
every design after the same training budget; ``best/`` is picked by the task's criteria
against the nominal controller of the same walker, a bar that moves with the design, and a
policy that never passes it keeps an early checkpoint), and the nominal controller of the
same walker walks the same seeds (``tendon_walker_env.evaluation.designs``). Writes
``DIR/string_designs.md`` (per mass, each design's cost of transport, both recovery
ratios, speed error, falls and distance, policy and nominal, with the range over training
seeds; the cost of transport by joint and the energy each string stores and returns per
cycle; the goal against the walker without strings, seed by seed),
``DIR/string_designs.csv`` (the summary), ``DIR/string_designs_episodes.csv`` (every
episode), ``DIR/string_stiffness.png`` (the metrics against each string's stiffness) and
``DIR/string_work.png`` (the positive work by joint of every design), the strings' energy
split by the phase of their own foot (``DIR/string_designs_phases.csv`` and a table: what
a string returns before its foot leaves the ground can drive the push-off); with
``--speeds``, the nominal controller's steady walks on every design
(``DIR/string_designs_steady.csv`` and a table). A directory that is not a sweep's, or one
without a finished trial, exits 2 before anything is written.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tendon_walker_env import cli
from tendon_walker_env.evaluation import designs
from tendon_walker_env.evaluation.evaluator import HELD_OUT_FIRST_SEED, held_out_seeds
from tendon_walker_env.training.sweep_dir import finished_trials

SEEDS = cli.bounded_int(1, 100)
WORKERS = cli.bounded_int(1, 8)
REDUCTION = cli.finite_float(0.0, 1.0)
SPEED = cli.finite_float(0.1, 1.5)


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="string_designs.py", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "sweep_dirs",
        type=cli.sweep_dir_in,
        nargs="+",
        metavar="SWEEP_DIR",
        help="sweep directories (a grid, then more seeds of its leading designs: a trial "
        "finished in several is judged once, from the first)",
    )
    cli.add_checkpoint_flag(parser, "of every trial", default="final")
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--seeds",
        type=SEEDS,
        default=10,
        help=f"held-out episodes per trial, {SEEDS.allowed}, seeds {HELD_OUT_FIRST_SEED}.. "
        "(default %(default)s)",
    )
    parser.add_argument(
        "--reduction",
        type=REDUCTION,
        default=0.2,
        help="the goal: cost of transport this share below the walker without strings, "
        f"{REDUCTION.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--speeds",
        type=SPEED,
        nargs="*",
        default=[0.6, 0.8, 1.0],
        help="steady walks of the nominal controller on every design, at these speeds of the "
        "30 kg walker moved to each mass at the same Froude number [m/s] (none: skip; "
        "default 0.6 0.8 1.0)",
    )
    parser.add_argument(
        "--workers", type=WORKERS, default=2, help=f"processes, {WORKERS.allowed} (default 2)"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    runs: dict[str, tuple[str, Path]] = {}
    unfinished: list[str] = []
    try:
        for sweep_dir in args.sweep_dirs:
            finished, others = finished_trials(sweep_dir)
            for name, variant, run in finished:
                runs.setdefault(name, (variant, run))
            unfinished += others
        trials = [
            designs.trial_of_run(n, v or "default", run) for n, (v, run) in sorted(runs.items())
        ]
    except ValueError as err:
        parser.error(str(err))
    unfinished = sorted(set(unfinished) - set(runs))
    if not trials:
        parser.error(f"{' '.join(map(str, args.sweep_dirs))}: no finished trial to judge")
    started = time.monotonic()
    rows = designs.judge(trials, args.checkpoint, held_out_seeds(args.seeds), args.workers)
    summary = designs.summarise(rows)
    verdicts = designs.verdicts(rows, args.reduction)
    best = designs.best_variant(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    designs.write_csv(rows, args.out / "string_designs_episodes.csv")
    designs.write_csv(summary, args.out / "string_designs.csv")
    header = (
        f"# String designs judged by trained policies\n\n"
        f"`python eval/string_designs.py {' '.join(map(str, args.sweep_dirs))} "
        f"--seeds {args.seeds}`: "
        f"{len(trials)} finished trials"
        + (f" ({len(unfinished)} not finished: {', '.join(unfinished)})" if unfinished else "")
        + f", checkpoint `{args.checkpoint}`, {args.seeds} held-out seeds each; "
        "design = the string stiffnesses k L / (m g) as built. "
        + (f"Best design at equal task performance: `{best}`." if best else "")
    )
    text = designs.markdown(summary, verdicts, header, args.reduction)
    phases = designs.judge_phases(trials, args.checkpoint, held_out_seeds(args.seeds), args.workers)
    designs.write_csv(phases, args.out / "string_designs_phases.csv")
    text += "\n" + designs.phases_markdown(phases)
    if args.speeds:
        steady = designs.steady_rows(trials, args.speeds, held_out_seeds(args.seeds), args.workers)
        designs.write_csv(steady, args.out / "string_designs_steady.csv")
        text += "\n" + designs.steady_markdown(steady, args.seeds)
    (args.out / "string_designs.md").write_text(text)
    designs.plot_stiffness(summary, args.out / "string_stiffness.png")
    shown = [designs.BASELINE, "today", *sorted({row["variant"] for row in summary})]
    shown = [v for v in dict.fromkeys(shown) if any(r["variant"] == v for r in summary)]
    designs.plot_work(summary, shown, args.out / "string_work.png")
    met = [v for v in verdicts if v["meets_goal"]]
    print(
        f"{len(trials)} trials judged in {time.monotonic() - started:.0f} s; best design: "
        f"{best or 'no design at equal task performance'}; goal met on {len(met)} of "
        f"{len(verdicts)} (design, mass, seed) pairs; {args.out / 'string_designs.md'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
