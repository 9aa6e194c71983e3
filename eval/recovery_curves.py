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

import numpy as np

from tendon_walker_env import cli
from tendon_walker_env.analysis import (
    curve_bins,
    curve_claims,
    curve_comparison,
    curve_coverage,
    curve_csv,
    curve_plots,
    curves,
)
from tendon_walker_env.config.train import env_kwargs_from_strings
from tendon_walker_env.evaluation import evaluator as evaluation
from tendon_walker_env.evaluation import suite
from tendon_walker_env.runs import layout

MAX_MASSES = 6
MAX_SPEEDS = 20
ACCEL_COUNT = cli.bounded_int(2, 1001)
MAX_WALKS = 10_000
"""Walks per run: about 6 ms and 50 kB each on this machine (one minute, 0.5 GB)."""
SEEDS = cli.bounded_int(1, 100)
MIN_CYCLES = cli.bounded_int(1, 10_000)
WORKERS = cli.bounded_int(1, 8)
STEPS = cli.bounded_int(10, 100_000)
MAX_RUNS = 20
SOURCE_CHOICES = (*sorted(curves.SOURCES), *curve_bins.MUJOCO_SOURCES, "combined")


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="recovery_curves.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", default="analytic", choices=SOURCE_CHOICES, help="walker model")
    parser.add_argument(
        "--run-dir",
        type=cli.run_dir_in,
        action="append",
        default=[],
        help=f"a run directory of train/ppo.py (--source policy; repeat, at most {MAX_RUNS})",
    )
    cli.add_checkpoint_flag(parser, "of every run")
    parser.add_argument(
        "--policy-tasks",
        choices=suite.POLICY_TASKS,
        default="own",
        help="what each policy walks: its run's own task, or the nominal source's walks at "
        "its mass (--speeds, --ramp-accels; default %(default)s)",
    )
    parser.add_argument(
        "--seeds",
        type=SEEDS,
        default=8,
        help=f"MuJoCo episodes per walk, {SEEDS.allowed}, held-out seeds "
        f"{evaluation.HELD_OUT_FIRST_SEED}.. (default %(default)s)",
    )
    parser.add_argument(
        "--ramp-accels",
        type=cli.ACCEL_MPS2,
        nargs="+",
        default=list(suite.CURVE_RAMP_ACCELS_MPS2),
        help="ramp accelerations of the nominal walks (and of --policy-tasks nominal) "
        "[m/s^2], each "
        f"{cli.ACCEL_MPS2.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="--source nominal: these env keywords over every walk's, typed by the env's "
        "config (e.g. pre_push_off=true: the push-off preset); not the keywords the curve "
        f"walks set ({', '.join(suite.NOMINAL_CURVE_KEYWORDS)}), nor mass_kg with --task; "
        "default: the env's defaults",
    )
    parser.add_argument(
        "--task",
        default=None,
        metavar="HYPERPARAMETERS",
        help="--source nominal: walk the task of this hyperparameter file (a shipped name, "
        "e.g. fig5, or a path) at each of --masses, one walk per seed, instead of the "
        "steady and --ramp-accels walks; the nominal on the policies' training task "
        "(--env-kwargs over it; default: the curve walks)",
    )
    parser.add_argument(
        "--min-cycles",
        type=MIN_CYCLES,
        default=curve_bins.MIN_CYCLES,
        help=f"fewest cycles of a drawn bin, {MIN_CYCLES.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--max-episode-steps",
        type=STEPS,
        default=None,
        help=f"MuJoCo episode length [env steps], {STEPS.allowed} (default: the env's, 1000)",
    )
    parser.add_argument(
        "--workers",
        type=WORKERS,
        default=suite.default_workers(),
        help=f"processes for MuJoCo walks, {WORKERS.allowed} (default %(default)s)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--masses",
        type=cli.MASS_KG,
        nargs="+",
        default=list(curves.FIG5_MASSES_KG),
        help=f"walker masses [kg], each {cli.MASS_KG.allowed}, distinct, at most {MAX_MASSES} "
        "(the claims need two: the first two; default 0.5 30; for policy: the masses drawn, "
        "the runs' by default)",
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
        default=None,
        help=f"accelerations per curve (MuJoCo: bin centres), evenly over [-1.2, 1.2] m/s^2, "
        f"{ACCEL_COUNT.allowed}; masses x speeds x accelerations at most {MAX_WALKS} walks "
        f"(default {curves.FIG5_ACCEL_COUNT}; MuJoCo {curve_bins.MUJOCO_ACCEL_COUNT})",
    )
    return parser


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The flags, with the ``grid`` of walks added; a bad value exits 2 naming its flag."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    mujoco = args.source in (*curve_bins.MUJOCO_SOURCES, "combined")
    if args.accel_count is None:
        args.accel_count = curve_bins.MUJOCO_ACCEL_COUNT if mujoco else curves.FIG5_ACCEL_COUNT
    if args.run_dir and args.source != "policy":
        parser.error("--run-dir is for --source policy")
    if args.source == "policy":
        if not args.run_dir:
            parser.error("--source policy needs at least one --run-dir")
        if len(args.run_dir) > MAX_RUNS:
            parser.error(f"--run-dir given {len(args.run_dir)} times; at most {MAX_RUNS}")
        try:
            args.jobs = suite.policy_curve_jobs(
                args.run_dir,
                evaluation.held_out_seeds(args.seeds),
                args.checkpoint,
                args.max_episode_steps,
                tasks=args.policy_tasks,
                speeds_mps=args.speeds,
                ramp_accels_mps2=args.ramp_accels,
            )
        except (layout.RunDirError, ValueError) as error:
            parser.error(str(error))
        if "--masses" not in args.argv:
            args.masses = sorted({job.case.mass_kg for job in args.jobs})
    cli.check_list(parser, "--masses", args.masses, MAX_MASSES)
    cli.check_list(parser, "--ramp-accels", args.ramp_accels, MAX_SPEEDS)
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
        args.bins = curve_bins.Bins(args.grid.speeds_mps, args.grid.accels_mps2, args.min_cycles)
    if args.env_kwargs and args.source != "nominal":
        parser.error("--env-kwargs is for --source nominal (a policy walks its run's task)")
    if args.task is not None and args.source != "nominal":
        parser.error("--task is for --source nominal (a policy walks its run's task)")
    if args.task is not None and args.ramp_accels != list(suite.CURVE_RAMP_ACCELS_MPS2):
        parser.error("--ramp-accels is for the curve walks; --task walks the file's task")
    if args.source == "nominal":
        try:
            overrides = env_kwargs_from_strings(cli.key_value_pairs(args.env_kwargs))
            seeds = evaluation.held_out_seeds(args.seeds)
            if args.task is None:
                args.jobs = suite.nominal_curve_jobs(
                    args.grid.masses_kg,
                    args.grid.speeds_mps,
                    seeds,
                    args.ramp_accels,
                    args.max_episode_steps,
                    overrides,
                )
            else:
                args.jobs = suite.nominal_task_jobs(
                    args.grid.masses_kg, seeds, args.task, args.max_episode_steps, overrides
                )
        except ValueError as error:
            parser.error(f"{'--task ' + args.task + ': ' if args.task else ''}{error}")
        with cli.flag_errors(parser, {"mass_kg": "--masses", "speed_mps": "--speeds"}):
            for job in args.jobs:
                evaluation.make_env(job.env_id, job.env_kwargs).close()
    if args.source == "combined":
        for name in ("recovery_curves.csv", "recovery_curves_mujoco_nominal.csv"):
            if not (args.out / name).is_file():
                parser.error(
                    f"--source combined needs {args.out / name}: run --source "
                    f"{'analytic' if name == 'recovery_curves.csv' else 'nominal'} first"
                )
    return args


def claims_markdown(rows, column: str) -> str:
    lines = [f"Claims about Fig. 5 on `{column}`:", ""]
    for check in curve_claims.check_claims(rows, column):
        lines.append(
            f"- {check.claim}: **{'holds' if check.holds else 'does not hold'}**. {check.evidence}"
        )
    return "\n".join(lines) + "\n"


def mujoco_notes(args, cycle_rows, binned) -> dict[float, str]:
    """mass -> why its panel has no curve: no policy run at that mass, no cycles, or where
    its valid cycles' start speeds lie when no bin has enough of them."""
    notes = {}
    for mass in args.grid.masses_kg:
        mine = [r for r in cycle_rows if r["mass_kg"] == mass and r["valid"]]
        if args.source == "policy" and not any(r["mass_kg"] == mass for r in cycle_rows):
            notes[mass] = f"no policy run at {mass:g} kg among the --run-dir given: not drawn"
        elif not mine:
            notes[mass] = f"no valid cycles at {mass:g} kg"
        elif curve_coverage.reached_range(binned, mass) is None:
            low, high = np.percentile([r["speed_mps"] for r in mine], [5, 95])
            notes[mass] = (
                f"no bin with {args.min_cycles} cycles: {len(mine)} valid cycles, start "
                f"speeds {low:.2f}-{high:.2f} m/s (5-95 %), below or beside the bins"
            )
    return notes


def walk_health(rows, source: str, mass: float) -> str:
    """How the walks of ``source`` at ``mass`` went: episodes, falls, flight (suite rows)."""
    episodes = [
        r
        for r in rows
        if r["level"] == "episode" and r["controller"] == source and r["mass_kg"] == mass
    ]
    if not episodes:
        return ""
    falls = sum(float(r["fell"]) > 0.0 for r in episodes)
    flight = np.array([float(r["flight_fraction"]) for r in episodes])
    return (
        f"; {len(episodes)} walks, {falls} fell; flight (no foot touching, steps) mean "
        f"{100 * np.nanmean(flight):.1f} %, worst walk {100 * np.nanmax(flight):.1f} %"
    )


def mujoco_claims(args, binned, notes, cycle_rows, rows=()) -> str:
    """The header (cycles, bins, reached ranges, falls and flight of the walks of ``rows``),
    each panel's coverage and the reach of one cycle from its speed, and the claims on every
    pair of masses whose panels have drawn bins, the first pair being the paper's."""
    drawn = [r for r in binned if r["valid"]]
    lines = [
        f"MuJoCo walker, {args.source}: bins of {2 * args.bins.speed_half_width:g} m/s (start "
        f"speed) x {2 * args.bins.accel_half_width:g} m/s^2 (achieved a_aver) with at least "
        f"{args.min_cycles} cycles: {len(drawn)} of {len(binned)} drawn.",
        "",
    ]
    for mass in args.grid.masses_kg:
        span = curve_coverage.reached_range(binned, mass)
        reach = f"bins drawn from {span[0]:+.1f} to {span[1]:+.1f} m/s^2" if span else ""
        health = walk_health(rows, args.source, mass)
        lines.append(f"- {mass:g} kg: {notes.get(mass, reach)}{health}")
    lines.append("")
    lines.append(
        "Coverage of each panel: the longest gap-free span of drawn acceleration bins "
        "[m/s^2] (`curves.panel_coverage`; `+`: more drawn bins beyond a gap):"
    )
    lines.append("")
    lines.append(curve_coverage.coverage_markdown(binned, args.grid.masses_kg))
    lines.append(
        "Reach of one cycle from each panel's speed: the accelerations [m/s^2] that would "
        "take a cycle of the panel's median duration (in brackets) to the slowest and the "
        "fastest cycle speed of these walks at that mass (`curves.panel_reach`); coverage "
        "beyond them needs a wider speed range or shorter cycles, not better tracking:"
    )
    lines.append("")
    lines.append(
        curve_coverage.reach_markdown(
            cycle_rows, args.grid.masses_kg, args.grid.speeds_mps, args.bins.speed_half_width
        )
    )
    masses = [m for m in args.grid.masses_kg if curve_coverage.reached_range(binned, m) is not None]
    pairs = [(a, b) for i, a in enumerate(masses) for b in masses[i + 1 :]]
    first = tuple(sorted(args.grid.masses_kg[:2]))
    if len(first) < 2:
        lines += ["Claims not judged: they compare two masses; the grid has one.", ""]
    elif first not in [tuple(sorted(p)) for p in pairs]:
        lines.append(
            f"Claims on {first[0]:g} vs {first[-1]:g} kg (the paper's pair) not judged: "
            "they need drawn bins at both masses."
        )
        lines.append("")
    for pair in sorted(pairs, key=lambda pair: tuple(sorted(pair)) != first):
        judged = [r for r in binned if r["mass_kg"] in pair]
        small, large = sorted(pair)
        lines.append(f"#### {small:g} kg (small) vs {large:g} kg (large)")
        lines.append("")
        lines.append(claims_markdown(judged, "recovery_ratio"))
        lines.append(claims_markdown(judged, "recovery_ratio_cavagna"))
    return "\n".join(lines).rstrip() + "\n"


def main_mujoco(args) -> int:
    source = args.source
    print(
        f"[recovery_curves] {source}: {len(args.jobs)} MuJoCo walks x {args.seeds} seeds...",
        flush=True,
    )
    start = time.perf_counter()
    rows = suite.walk(args.jobs, workers=args.workers, progress=not args.no_progress)
    elapsed = time.perf_counter() - start
    cycle_rows = curve_bins.cycle_curve_rows(rows, source)
    binned = [
        r
        for r in curve_bins.bin_cycles(cycle_rows, args.bins)
        if r["mass_kg"] in args.grid.masses_kg
    ]
    notes = mujoco_notes(args, cycle_rows, binned)
    valid = sum(r["valid"] for r in cycle_rows)
    claims = (
        f"{len(cycle_rows)} cycles ({valid} valid) from {len(args.jobs)} walks x {args.seeds} "
        f"seeds. Command: `python eval/recovery_curves.py {' '.join(args.argv)}`.\n\n"
        + mujoco_claims(args, binned, notes, cycle_rows, rows)
    )
    with cli.output_directory(args.out) as out:
        curve_csv.write_mujoco_csv(cycle_rows, out / f"recovery_curves_mujoco_{source}.csv")
        for column, suffix in (("recovery_ratio", ""), ("recovery_ratio_cavagna", "_cavagna")):
            curve_plots.plot_binned_curves(
                binned,
                out / f"recovery_curves_mujoco_{source}{suffix}.png",
                column=column,
                masses=args.grid.masses_kg,
                notes=notes,
            )
        (out / f"claims_mujoco_{source}.md").write_text(claims)
    print(claims, end="")
    print(
        f"[recovery_curves] wrote recovery_curves_mujoco_{source}.csv ({len(cycle_rows)} "
        f"cycles, {elapsed:.1f} s walked), the figures and claims to {args.out}"
    )
    return 0


def main_combined(args) -> int:
    analytic_rows = curve_csv.read_csv(args.out / "recovery_curves.csv")
    cycle_rows = curve_csv.read_mujoco_csv(args.out / "recovery_curves_mujoco_nominal.csv")
    policy = args.out / "recovery_curves_mujoco_policy.csv"
    notes = {}
    if policy.is_file():
        cycle_rows += curve_csv.read_mujoco_csv(policy)
    masses = set(args.grid.masses_kg)
    binned = [r for r in curve_bins.bin_cycles(cycle_rows, args.bins) if r["mass_kg"] in masses]
    for mass in args.grid.masses_kg:
        parts = []
        for source in curve_bins.MUJOCO_SOURCES:
            mine = [r for r in cycle_rows if r["source"] == source and r["mass_kg"] == mass]
            drawn = [r for r in binned if r["source"] == source and r["mass_kg"] == mass]
            valid = [r["speed_mps"] for r in mine if r["valid"]]
            if source == "policy" and not mine:
                parts.append(f"no policy run at {mass:g} kg")
            elif valid and not any(r["valid"] for r in drawn):
                low, high = np.percentile(valid, [5, 95])
                parts.append(
                    f"{source}: no bin with {args.min_cycles} cycles (starts {low:.2f}-"
                    f"{high:.2f} m/s)"
                )
        if parts:
            notes[mass] = "; ".join(parts)
    analytic_rows = [r for r in analytic_rows if r["mass_kg"] in masses]
    missing = sorted(masses - {r["mass_kg"] for r in analytic_rows})
    if missing:  # e.g. 80 kg beside the committed 0.5 and 30 kg table: walked here (< 1 s)
        grid = curves.Grid.with_accel_count(missing, args.grid.speeds_mps, curves.FIG5_ACCEL_COUNT)
        analytic_rows += curves.analytic_rows(grid)
    reach = {}
    for mass in args.grid.masses_kg:
        for speed in args.grid.speeds_mps:
            found = curve_coverage.panel_reach(cycle_rows, mass, speed, args.bins.speed_half_width)
            if found is not None:
                reach[mass, speed] = found[:2]
    for column, suffix in (("recovery_ratio", ""), ("recovery_ratio_cavagna", "_cavagna")):
        curve_plots.plot_combined(
            analytic_rows,
            binned,
            args.out / f"recovery_curves_combined{suffix}.png",
            column=column,
            notes=notes,
            reach=reach,
        )
    text = [
        "MuJoCo bins (at least "
        f"{args.min_cycles} cycles; {2 * args.bins.speed_half_width:g} m/s x "
        f"{2 * args.bins.accel_half_width:g} m/s^2) against the analytic walker at the same "
        "accelerations (`curves.compare_to_analytic`). Command: `python eval/recovery_curves.py "
        f"{' '.join(args.argv)}`.",
        "",
    ]
    for column in ("recovery_ratio", "recovery_ratio_cavagna"):
        comparisons = curve_comparison.compare_to_analytic(analytic_rows, binned, column)
        text.append(curve_comparison.comparison_markdown(comparisons))
        for source in curve_bins.MUJOCO_SOURCES:
            mine = [c for c in comparisons if c["source"] == source]
            if not mine:
                continue
            mean = np.mean([c["mean_difference"] for c in mine])
            zero = [c["difference_at_zero"] for c in mine if np.isfinite(c["difference_at_zero"])]
            ratio = [
                c["slope"] / c["slope_analytic"]
                for c in mine
                if np.isfinite(c["slope"])
                and np.isfinite(c["slope_analytic"])
                and c["slope_analytic"] != 0.0
            ]
            text.append(
                f"{source}, {column}: mean difference over {len(mine)} curves {mean:+.3f}; at "
                f"a = 0 {np.mean(zero):+.3f} (range {min(zero):+.3f} to {max(zero):+.3f})"
                if zero
                else f"{source}, {column}: mean difference over {len(mine)} curves {mean:+.3f}"
            )
            if ratio:
                text[-1] += f"; slope ratio MuJoCo/analytic median {np.median(ratio):.2f}"
            text[-1] += "."
            text.append("")
    for column in ("recovery_ratio", "recovery_ratio_cavagna", "cost_of_transport"):
        diff = curve_comparison.bin_differences(binned, "policy", "nominal", column)
        if diff.size:
            text.append(
                f"policy - nominal, {column}, over the {diff.size} bins both drew: mean "
                f"{diff.mean():+.3f} (range {diff.min():+.3f} to {diff.max():+.3f}; policy "
                f"higher in {int((diff > 0).sum())})."
            )
            text.append("")
    (args.out / "recovery_curves_combined.md").write_text("\n".join(text))
    print("\n".join(text))
    print(f"[recovery_curves] wrote recovery_curves_combined.png, _cavagna.png, .md to {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.source in curve_bins.MUJOCO_SOURCES:
        return main_mujoco(args)
    if args.source == "combined":
        return main_combined(args)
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
        curve_csv.write_csv(rows, out / "recovery_curves.csv")
        curve_plots.plot_recovery_curves(rows, out / "recovery_curves.png")
        curve_plots.plot_recovery_curves(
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
