"""Reproduce the paper's Fig. 4: COM energies over one accelerating and one decelerating cycle.

    python eval/energy_cycle.py --out DIR
    python eval/energy_cycle.py --source nominal --out DIR
    python eval/energy_cycle.py --source policy --run-dir RUN --out DIR

``--source analytic`` (the default) simulates the analytic walker (m = 80 kg, v_in = 1.5 m/s,
a_aver = +0.71 and -0.71 m/s^2 by default; at another --mass the default v_in is 1.5 m/s
moved to the same Froude number, so the walk is the same one scaled) and writes
``DIR/energy_cycle.csv`` (columns ``accel_mps2, t_s, e_kv_j, e_kf_j, e_p_j, e_elastic_j``:
the uniformly spaced samples of each cycle), ``DIR/energy_cycle_summary.csv``
(``accel_mps2, recovery_ratio, recovery_ratio_cavagna`` computed from exactly those
samples) and ``DIR/energy_cycle.png`` (energies relative to the cycle's start, as the
paper plots them).

``--source nominal`` walks the MuJoCo walker (``TendonWalker-v0``, zero residual) at the same
mass: steady at v_in, then one cycle commanded to accelerate at a (a ramp as long as a
steady cycle, then held), from v_in again for each a (``evaluation.energy_cycle``).  It
walks the push-off walk (``pre_push_off=True``, said in the figures' titles: the default
walk does not reach 1.5 m/s at 80 kg, it tops at about 1.17 m/s; ``--env-kwargs
pre_push_off=false`` walks the default one).  ``--source policy`` walks the same commands
with a checkpoint of ``--run-dir`` acting (``--checkpoint``, the best by default), on the
run's own env keywords and mass under them; where v_in is outside the run's task, it says
what the task spans.  Of the commanded cycle and the one after it on each of ``--seeds``
held-out walks, the cycle drawn is the one whose a_aver (the change of its cycle-averaged
speed over its duration, as the MuJoCo Fig. 5 measures it) is closest to a.  A MuJoCo
cycle is two steps, the analytic one a stance of its virtual leg.

The MuJoCo sources write the same three files: ``energy_cycle.csv`` with ``e_string_j`` (the
strings' elastic energy, the MuJoCo walker's only elastic store) in place of
``e_elastic_j`` and the env's COM samples ``com_height_m, com_vx_mps, com_vz_mps``, one row
per env step; ``energy_cycle_summary.csv`` with the analytic columns first and then what was
commanded and achieved (:data:`SUMMARY_COLUMNS`); ``energy_cycle.png`` (the steps that end
in flight shaded); and ``energy_cycle_vs_analytic.png``, each MuJoCo cycle beside the
analytic one at the commanded mass, v_in and a.

Every flag is checked first; the directory is created only when every walk is valid (exit
status 1, one line and nothing written, if one is not: a walk that falls before the cycle,
a ramp end speed that is not a walk).
"""

from __future__ import annotations

import argparse
import csv
import sys
import textwrap
from pathlib import Path

import numpy as np

from tendon_walker_env import ENV_ID, cli
from tendon_walker_env.analysis import analytic, energetics, scaling
from tendon_walker_env.config.train import env_kwargs_from_strings
from tendon_walker_env.evaluation import energy_cycle
from tendon_walker_env.evaluation import evaluator as evaluation
from tendon_walker_env.runs import layout

SERIES = ("e_kv_j", "e_kf_j", "e_p_j", "e_elastic_j")
FIG4_MASS_KG = 80.0
"""The walker of the paper's Fig. 4 [kg]."""
FIG4_SPEED_MPS = 1.5
"""Its initial speed v_in [m/s] (Froude 0.23)."""
FIG4_ACCELS_MPS2 = (0.71, -0.71)
"""Its accelerating and decelerating cycle's a_aver [m/s^2]."""
ACCEL_MPS2 = cli.finite_float(-analytic.ACCEL_LIMIT_MPS2, analytic.ACCEL_LIMIT_MPS2)
MAX_ACCELS = 6
"""Cycles per run (one plot panel each)."""
SOURCES = ("analytic", "nominal", "policy")
SEEDS = cli.bounded_int(1, 100)
DEFAULT_SEEDS = 8
"""Held-out walks per acceleration of the MuJoCo sources (about 0.05 s each, nominal)."""
NOMINAL_KWARGS = {"pre_push_off": True}
"""The nominal source's env keywords: the push-off walk, which reaches Fig. 4's 1.5 m/s at
80 kg (the default walk's top steady speed there is about 1.17 m/s)."""
MUJOCO_SERIES = (
    "e_kv_j",
    "e_kf_j",
    "e_p_j",
    "e_string_j",
    "com_height_m",
    "com_vx_mps",
    "com_vz_mps",
)
COLUMN_HEADINGS = (
    "analytic walker (eqs. 6-7): a cycle is one stance of the virtual leg",
    "MuJoCo walker: a cycle is two steps (heel strike to the second after it)",
)
RUN_FLIGHT_FRACTION = 0.3
"""Above this fraction of a cycle's steps in flight the output calls the cycle a run (a
walk always has a foot on the ground; the push-off walk's top speeds fly 5-6 %)."""
SUMMARY_COLUMNS = (
    "accel_mps2",
    "recovery_ratio",
    "recovery_ratio_cavagna",
    "env_recovery_ratio",
    "env_recovery_ratio_cavagna",
    "analytic_recovery_ratio",
    "analytic_recovery_ratio_cavagna",
    "achieved_accel_mps2",
    "target_accel_mps2",
    "speed_mps",
    "steady_speed_mps",
    "start_speed_mps",
    "end_speed_mps",
    "cycle_speed_mps",
    "duration_s",
    "ramp_end_mps",
    "peak_string_j",
    "peak_e_kf_change_j",
    "e_kf_change_j",
    "flight_fraction",
    "source",
    "run",
    "pre_push_off",
    "seed",
    "cycle",
    "cycles_after_command",
    "candidates",
    "candidate_accel_median_mps2",
)
"""Columns of a MuJoCo source's ``energy_cycle_summary.csv``, one row per commanded a
(``accel_mps2``): ``recovery_ratio`` and ``recovery_ratio_cavagna`` from exactly the drawn
samples, ``env_*`` the env's for the cycle, ``analytic_*`` the analytic walker's at the
commanded (mass, v_in, a); ``achieved_accel_mps2`` the cycle's a_aver and
``target_accel_mps2`` the same estimator on the target speed; ``speed_mps`` the commanded
v_in, ``steady_speed_mps`` the walk's mean speed over the steady cycles before the ramp,
``start_speed_mps`` / ``end_speed_mps`` the cycle-averaged speeds the cycle goes between,
``cycle_speed_mps`` its distance over its duration; ``ramp_end_mps`` the command's bound
v_in + a T; ``peak_string_j`` the largest string energy in the cycle, ``peak_e_kf_change_j``
the largest |E_kf - E_kf(start)| and ``e_kf_change_j`` E_kf's change over the cycle [J];
``flight_fraction`` the fraction of its steps that end with no foot on the ground;
``seed``, ``cycle`` (its index in the walk) and ``cycles_after_command`` (0: the commanded
cycle) say which cycle it is, ``candidates`` how many it was picked from and
``candidate_accel_median_mps2`` their median a_aver."""


def fig4_speed_mps(mass_kg: float) -> float:
    """Fig. 4's v_in for a walker of ``mass_kg``: 1.5 m/s at 80 kg, the same Froude number
    elsewhere (0.64 m/s at 0.5 kg)."""
    return scaling.speed_at_same_froude_mps(
        FIG4_SPEED_MPS, scaling.leg_length_m(FIG4_MASS_KG), scaling.leg_length_m(mass_kg)
    )


def build_parser() -> argparse.ArgumentParser:
    parser = cli.ArgumentParser(prog="energy_cycle.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=cli.output_dir, required=True, help="output directory")
    parser.add_argument(
        "--source",
        choices=SOURCES,
        default="analytic",
        help="the analytic walker, or the MuJoCo walker under the nominal controller alone "
        "or under a policy (default %(default)s)",
    )
    parser.add_argument(
        "--run-dir",
        type=cli.run_dir_in,
        default=None,
        help="a run directory of train/ppo.py (--source policy); its env keywords, with "
        "the Fig. 4 walk's speed commands over them, and its mass",
    )
    parser.add_argument(
        "--checkpoint",
        type=cli.checkpoint_choice(),
        default=None,
        help="checkpoint of the run (--source policy): best, final, latest or a step count "
        "(default best)",
    )
    parser.add_argument(
        "--seeds",
        type=SEEDS,
        default=None,
        help=f"MuJoCo walks per acceleration, {SEEDS.allowed}, held-out seeds "
        f"{evaluation.HELD_OUT_FIRST_SEED}.. (MuJoCo sources; default {DEFAULT_SEEDS})",
    )
    parser.add_argument(
        "--env-kwargs",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="--source nominal: these env keywords over the nominal's (pre_push_off=true), "
        "typed by the env's config; not mass_kg (--mass) nor the keywords the Fig. 4 walk "
        f"sets ({', '.join(energy_cycle.FIG4_KEYWORDS)})",
    )
    parser.add_argument(
        "--mass",
        type=cli.MASS_KG,
        default=None,
        help=f"walker mass [kg], {cli.MASS_KG.allowed} (default {FIG4_MASS_KG:g}; --source "
        "policy: the run's)",
    )
    parser.add_argument(
        "--speed",
        type=cli.SPEED_MPS,
        default=None,
        help=f"initial speed v_in [m/s], {cli.SPEED_MPS.allowed} and a walk (Froude <= 0.5; "
        "MuJoCo: at most the walker's speed governor); default: 1.5 m/s at 80 kg, the same "
        "Froude number at other masses",
    )
    parser.add_argument(
        "--accels",
        type=ACCEL_MPS2,
        nargs="+",
        default=list(FIG4_ACCELS_MPS2),
        help=f"a_aver values [m/s^2], each {ACCEL_MPS2.allowed}, distinct, at most "
        f"{MAX_ACCELS} (default: +0.71 -0.71)",
    )
    return parser


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The flags, ``speed`` resolved and ``params`` (the walker) added, and for the MuJoCo
    sources ``env_id``, ``base`` (the walker's env keywords), ``act`` (None: the nominal
    alone), ``walker`` and ``seed_list``; a bad value exits 2 naming its flag."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    cli.check_list(parser, "--accels", args.accels, MAX_ACCELS)
    mujoco = args.source != "analytic"
    if args.run_dir is not None and args.source != "policy":
        parser.error("--run-dir is for --source policy")
    if args.source == "policy" and args.run_dir is None:
        parser.error("--source policy needs --run-dir RUN (a run directory of train/ppo.py)")
    if args.env_kwargs and args.source != "nominal":
        parser.error("--env-kwargs is for --source nominal (a policy walks its run's keywords)")
    if args.seeds is not None and not mujoco:
        parser.error("--seeds is for --source nominal or policy (the analytic walk is one)")
    if args.checkpoint is not None and args.source != "policy":
        parser.error("--checkpoint is for --source policy")
    args.seed_list = evaluation.held_out_seeds(args.seeds or DEFAULT_SEEDS)
    args.env_id, args.base, args.act, args.walker = ENV_ID, {}, None, None
    if args.source == "policy":
        try:
            config, checkpoint = evaluation.load_run(args.run_dir, args.checkpoint or "best")
        except (layout.RunDirError, ValueError) as error:
            parser.error(f"--run-dir {cli.bounded_text(str(error), 600)}")
        run_mass = float(config.env_kwargs["mass_kg"])
        if args.mass is not None and args.mass != run_mass:
            parser.error(f"--mass {args.mass:g}: --source policy walks its run's {run_mass:g} kg")
        args.mass = run_mass
        args.env_id, args.base = config.env_id, dict(config.env_kwargs)
        args.act = evaluation.checkpoint_act(checkpoint)
    if args.mass is None:
        args.mass = FIG4_MASS_KG
    if args.source == "nominal":
        try:
            extra = env_kwargs_from_strings(cli.key_value_pairs(args.env_kwargs))
        except ValueError as error:
            parser.error(f"--env-kwargs {cli.bounded_text(str(error), 600)}")
        taken = sorted(set(extra) & {"mass_kg", *energy_cycle.FIG4_KEYWORDS})
        if taken:
            parser.error(
                f"--env-kwargs {', '.join(taken)}: the Fig. 4 walk sets these itself (mass: "
                "--mass, speed: --speed, accelerations: --accels); give any other env keyword"
            )
        args.base = {**NOMINAL_KWARGS, **extra, "mass_kg": args.mass}
    with cli.flag_errors(parser, {"mass_kg": "--mass"}):
        args.params = analytic.WalkerParams.for_mass(args.mass)
    if args.speed is None:
        args.speed = fig4_speed_mps(args.mass)
    leg, g = args.params.leg_length_m, args.params.gravity_mps2
    if scaling.froude_number(args.speed, leg, g) > scaling.WALK_FROUDE_MAX:
        top = scaling.speed_at_froude(scaling.WALK_FROUDE_MAX, leg, g)
        parser.error(
            f"--speed {args.speed:g} m/s is not a walk for the {args.mass:g} kg walker: "
            f"expected at most {top:.3g} m/s (Froude {scaling.WALK_FROUDE_MAX:g})"
        )
    if mujoco:
        with cli.flag_errors(parser, {"speed_mps": "--speed", "mass_kg": "--mass"}):
            try:
                args.walker = energy_cycle.check_walker(args.env_id, args.base, args.speed)
            except energy_cycle.Fig4Error as error:
                parser.error(f"--speed {error}")
    return args


LABELS = {
    "e_kf_j": "forward kinetic E_kf",
    "e_kv_j": "vertical kinetic E_kv",
    "e_p_j": "potential E_p",
    "e_elastic_j": "elastic (leg spring)",
    "e_string_j": "elastic (strings)",
}
STYLES = (("e_kf_j", "-"), ("e_p_j", "-"), ("e_kv_j", "--"))


def _kind(accel_mps2: float) -> str:
    if accel_mps2 == 0.0:
        return "steady"
    return "accelerating" if accel_mps2 > 0 else "decelerating"


def _draw(ax, t_s, series: dict[str, np.ndarray], elastic: str, legend: bool = True) -> None:
    """The energies relative to the cycle's start, and the external energy."""
    for key, style in (*STYLES, (elastic, ":")):
        ax.plot(t_s, series[key] - series[key][0], style, label=LABELS[key])
    ext = series["e_kv_j"] + series["e_kf_j"] + series["e_p_j"]
    ax.plot(t_s, ext - ext[0], "k-", lw=1.6, label="external E_kv+E_kf+E_p")
    ax.set_ylabel("energy - start [J]")
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(fontsize=7, ncol=3, loc="best", framealpha=0.6)


def _figure_legend(fig, axes, elastic: str, ncol: int) -> None:
    """One legend under the panels (the MuJoCo cycles' curves cross every corner), of the
    curves of every panel of ``axes``."""
    shown: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            shown.setdefault(elastic if label.startswith("elastic") else label, handle)
    fig.legend(list(shown.values()), list(shown), loc="lower center", ncol=ncol, fontsize=8)


def _draw_analytic(
    ax, result: analytic.WalkResult, legend: bool = True, cavagna: bool = False
) -> None:
    if not result.valid or result.trajectory is None:
        ax.text(
            0.5,
            0.5,
            f"analytic walk not valid: {result.status}",
            ha="center",
            transform=ax.transAxes,
        )
        ax.set_title(f"analytic, a_aver={result.accel_mps2:+.2f} m/s²", fontsize=9)
        return
    traj = result.trajectory
    _draw(ax, traj.t_s, {k: getattr(traj, k) for k in SERIES}, "e_elastic_j", legend)
    assert result.recovery is not None and result.cavagna is not None
    title = (
        f"{_kind(result.accel_mps2)} cycle: m={result.params.mass_kg:g} kg, "
        f"v_in={result.speed_mps:g} m/s, a_aver={result.accel_mps2:+.2f} m/s² — "
        f"RR={result.recovery.recovery_ratio:.3f}"
    )
    if cavagna:
        title = title.replace(" — ", "\n") + f" (Cavagna {result.cavagna.recovery_ratio:.3f})"
    ax.set_title(title, fontsize=9)


def _draw_mujoco(ax, drawn: energy_cycle.DrawnCycle) -> None:
    series = {k: getattr(drawn, k) for k in MUJOCO_SERIES}
    _draw(ax, drawn.t_s, series, "e_string_j", legend=False)
    half = 0.5 * (drawn.t_s[1] - drawn.t_s[0])
    in_air = np.flatnonzero(~drawn.foot_contact)
    for k, t in zip(in_air, drawn.t_s[in_air], strict=True):
        label = "flight (no foot on the ground)" if k == in_air[0] else None
        ax.axvspan(t - half, t + half, color="0.85", lw=0, zorder=0, label=label)
    c = drawn.cycle
    after = ", the cycle after the commanded one" if drawn.offset else ""
    flight = f", {100 * drawn.flight_fraction:.0f} % in flight" if drawn.flight_fraction else ""
    ax.set_title(
        f"{_kind(drawn.accel_mps2)} cycle: commanded a={drawn.accel_mps2:+.2f}, achieved "
        f"a_aver={c['achieved_accel_mps2']:+.2f} m/s²{after}\n"
        f"v {c['start_speed_mps']:.2f}→{c['end_speed_mps']:.2f} m/s{flight} — "
        f"RR={drawn.recovery.recovery_ratio:.3f} (Cavagna {drawn.cavagna.recovery_ratio:.3f})",
        fontsize=9,
    )


def mujoco_title(args, steady: energy_cycle.SteadyWalk) -> str:
    """What walked, what was commanded, what it walked at."""
    walker = args.walker
    walk = "push-off walk (pre_push_off=True)" if walker.pre_push_off else "default walk"
    if args.source == "nominal":
        who = f"nominal controller alone, {walk}"
    else:
        who = f"policy {args.run_dir.name} ({args.checkpoint or 'best'} checkpoint), {walk}"
    low, high = walker.task_speeds_mps
    task = ""
    if args.source == "policy" and not low <= args.speed <= high:
        task = f"; its task spans {low:.3f}-{high:.3f} m/s"
    return (
        f"MuJoCo walker, {who}: {args.mass:g} kg, v_in={args.speed:g} m/s commanded, "
        f"{steady.speed_mps:.2f} m/s walked{task}"
    )


def plot(results: list[analytic.WalkResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 1, figsize=(6.4, 3.0 * len(results)), squeeze=False)
    for ax, result in zip(axes[:, 0], results, strict=True):
        _draw_analytic(ax, result)
    axes[-1, 0].set_xlabel("time in the cycle [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_mujoco(drawn, title: str, path: Path) -> None:
    """The MuJoCo cycles, one panel each (the analytic figure's layout)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(drawn), 1, figsize=(6.4, 3.2 * len(drawn)), squeeze=False)
    for ax, cycle in zip(axes[:, 0], drawn, strict=True):
        _draw_mujoco(ax, cycle)
    axes[-1, 0].set_xlabel("time in the cycle [s] (one sample per env step)")
    fig.suptitle("\n".join(textwrap.wrap(title, 70)), fontsize=9)
    _figure_legend(fig, axes[:, 0], LABELS["e_string_j"], ncol=3)
    fig.tight_layout(rect=(0.0, 0.15 / len(drawn), 1.0, 1.0))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_beside(results, drawn, title: str, path: Path) -> None:
    """Each commanded a in a row: the analytic cycle (left) beside the MuJoCo one (right),
    on one energy scale per row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(drawn), 2, figsize=(12.8, 3.4 * len(drawn)), squeeze=False, sharey="row"
    )
    for row, (result, cycle) in enumerate(zip(results, drawn, strict=True)):
        _draw_analytic(axes[row, 0], result, legend=False, cavagna=True)
        _draw_mujoco(axes[row, 1], cycle)
        axes[row, 1].yaxis.set_tick_params(labelleft=True)
    for ax, heading in zip(axes[0], COLUMN_HEADINGS, strict=True):
        ax.annotate(
            heading,
            (0.5, 1.22),
            xycoords="axes fraction",
            ha="center",
            fontsize=10,
            weight="bold",
        )
    for ax in axes[-1]:
        ax.set_xlabel("time in the cycle [s]")
    fig.suptitle(title, fontsize=10)
    _figure_legend(fig, axes[:, 1], "elastic: leg spring (analytic), strings (MuJoCo)", ncol=3)
    fig.tight_layout(rect=(0.0, 0.11 / len(drawn), 1.0, 1.0))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _trajectory(result: analytic.WalkResult) -> analytic.CycleTrajectory:
    """The samples of a valid walk kept with ``keep_trajectory``."""
    assert result.trajectory is not None
    return result.trajectory


def write_tables(results: list[analytic.WalkResult], out: Path) -> list[str]:
    """Write energy_cycle.csv and energy_cycle_summary.csv; one summary phrase per cycle."""
    with (out / "energy_cycle.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["accel_mps2", "t_s", *SERIES])
        for r in results:
            traj = _trajectory(r)
            for k in range(traj.t_s.size):
                writer.writerow([r.accel_mps2, traj.t_s[k], *(getattr(traj, s)[k] for s in SERIES)])
    summary = []
    with (out / "energy_cycle_summary.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["accel_mps2", "recovery_ratio", "recovery_ratio_cavagna"])
        for r in results:
            traj = _trajectory(r)
            rr = energetics.recovery_ratio(traj.e_kv_j, traj.e_kf_j, traj.e_p_j).recovery_ratio
            rc = energetics.recovery_ratio_cavagna(
                traj.e_kv_j, traj.e_kf_j, traj.e_p_j
            ).recovery_ratio
            writer.writerow([r.accel_mps2, rr, rc])
            summary.append(f"a={r.accel_mps2:+g}: RR={rr:.3f} (Cavagna {rc:.3f})")
    return summary


def analytic_walks(args) -> list[analytic.WalkResult]:
    return analytic.simulate_walks(
        [args.params] * len(args.accels),
        [args.speed] * len(args.accels),
        args.accels,
        keep_trajectory=True,
    )


def summary_row(args, drawn: energy_cycle.DrawnCycle, result: analytic.WalkResult) -> dict:
    """The row of :data:`SUMMARY_COLUMNS` of one drawn cycle."""
    c = drawn.cycle
    kf_change = drawn.e_kf_j - drawn.e_kf_j[0]
    rr = rc = float("nan")
    if result.valid and result.recovery is not None and result.cavagna is not None:
        rr, rc = result.recovery.recovery_ratio, result.cavagna.recovery_ratio
    return {
        "accel_mps2": drawn.accel_mps2,
        "recovery_ratio": drawn.recovery.recovery_ratio,
        "recovery_ratio_cavagna": drawn.cavagna.recovery_ratio,
        "env_recovery_ratio": c["recovery_ratio"],
        "env_recovery_ratio_cavagna": c["recovery_ratio_cavagna"],
        "analytic_recovery_ratio": rr,
        "analytic_recovery_ratio_cavagna": rc,
        "achieved_accel_mps2": c["achieved_accel_mps2"],
        "target_accel_mps2": c["target_accel_mps2"],
        "speed_mps": args.speed,
        "steady_speed_mps": drawn.steady_speed_mps,
        "start_speed_mps": c["start_speed_mps"],
        "end_speed_mps": c["end_speed_mps"],
        "cycle_speed_mps": c["cycle_speed_mps"],
        "duration_s": c["duration_s"],
        "ramp_end_mps": drawn.ramp_end_mps,
        "peak_string_j": float(np.max(drawn.e_string_j)),
        "peak_e_kf_change_j": float(np.max(np.abs(kf_change))),
        "e_kf_change_j": float(kf_change[-1]),
        "flight_fraction": drawn.flight_fraction,
        "source": args.source,
        "run": "" if args.run_dir is None else str(args.run_dir),
        "pre_push_off": args.walker.pre_push_off,
        "seed": drawn.seed,
        "cycle": int(c["cycle"]),
        "cycles_after_command": drawn.offset,
        "candidates": len(drawn.candidate_accels_mps2),
        "candidate_accel_median_mps2": float(np.median(drawn.candidate_accels_mps2)),
    }


def write_mujoco_tables(rows: list[dict], drawn, out: Path) -> None:
    """energy_cycle.csv (every drawn sample) and energy_cycle_summary.csv (``rows``)."""
    with (out / "energy_cycle.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["accel_mps2", "t_s", *MUJOCO_SERIES])
        for cycle in drawn:
            columns = [getattr(cycle, name) for name in MUJOCO_SERIES]
            for k in range(cycle.t_s.size):
                writer.writerow([cycle.accel_mps2, cycle.t_s[k], *(c[k] for c in columns)])
    with (out / "energy_cycle_summary.csv").open("w", newline="") as handle:
        table = csv.DictWriter(handle, fieldnames=SUMMARY_COLUMNS)
        table.writeheader()
        table.writerows(rows)


def describe(row: dict) -> str:
    """One cycle's numbers, for the terminal."""
    which = "the commanded cycle" if row["cycles_after_command"] == 0 else "the cycle after it"
    agree = (
        "both as the env's"
        if np.isclose(row["recovery_ratio"], row["env_recovery_ratio"], rtol=1e-9, atol=0)
        and np.isclose(
            row["recovery_ratio_cavagna"], row["env_recovery_ratio_cavagna"], rtol=1e-9, atol=0
        )
        else f"the env's {row['env_recovery_ratio']:.4f} and "
        f"{row['env_recovery_ratio_cavagna']:.4f}: not the drawn samples' window"
    )
    return (
        f"a={row['accel_mps2']:+g} m/s^2 commanded (ramp to {row['ramp_end_mps']:.3g} m/s; "
        f"the target's a_aver over the drawn cycle {row['target_accel_mps2']:+.3f}): achieved "
        f"{row['achieved_accel_mps2']:+.3f} m/s^2, speed {row['start_speed_mps']:.3f} -> "
        f"{row['end_speed_mps']:.3f} m/s (v_in {row['speed_mps']:g}, steady "
        f"{row['steady_speed_mps']:.3f}); seed {row['seed']}, {which} (of "
        f"{row['candidates']}, median a_aver {row['candidate_accel_median_mps2']:+.3f}); "
        f"RR {row['recovery_ratio']:.4f}, Cavagna {row['recovery_ratio_cavagna']:.4f} "
        f"({agree}; analytic {row['analytic_recovery_ratio']:.3f}, "
        f"{row['analytic_recovery_ratio_cavagna']:.3f}); peak string energy "
        f"{row['peak_string_j']:.1f} J, peak |E_kf change| {row['peak_e_kf_change_j']:.1f} J; "
        f"{100 * row['flight_fraction']:.0f} % of its steps in flight"
        + (" (a run, not a walk)" if row["flight_fraction"] > RUN_FLIGHT_FRACTION else "")
    )


def main_mujoco(args) -> int:
    walker = args.walker
    walk = "push-off walk" if walker.pre_push_off else "default walk"
    print(
        f"[energy_cycle] {args.source}: {args.mass:g} kg MuJoCo walker ({walk}), v_in="
        f"{args.speed:g} m/s, a_aver={', '.join(f'{a:+g}' for a in args.accels)} m/s^2, "
        f"{len(args.seed_list)} walks each...",
        flush=True,
    )
    try:
        steady, drawn = energy_cycle.draw_cycles(
            args.env_id, args.base, args.speed, args.accels, args.seed_list, args.act
        )
    except energy_cycle.Fig4Error as error:
        print(f"[energy_cycle] {error}", file=sys.stderr)
        return 1
    low, high = walker.task_speeds_mps
    if args.source == "policy" and not low <= args.speed <= high:
        print(
            f"[energy_cycle] the run's task spans {low:.3f}-{high:.3f} m/s: it does not reach "
            f"v_in={args.speed:g} m/s"
        )
    print(
        f"[energy_cycle] commanded v_in={args.speed:g} m/s, walked {steady.speed_mps:.3f} m/s "
        f"({steady.cycles} steady cycles of {steady.cycle_s:.3f} s on average)"
    )
    results = analytic_walks(args)
    rows = [summary_row(args, d, r) for d, r in zip(drawn, results, strict=True)]
    title = mujoco_title(args, steady)
    with cli.output_directory(args.out) as out:
        write_mujoco_tables(rows, drawn, out)
        plot_mujoco(drawn, title, out / "energy_cycle.png")
        plot_beside(results, drawn, title, out / "energy_cycle_vs_analytic.png")
    for row in rows:
        print(f"[energy_cycle] {describe(row)}")
    print(
        f"[energy_cycle] wrote energy_cycle.csv ({len(drawn)} cycles, "
        f"{'/'.join(str(d.t_s.size) for d in drawn)} samples), energy_cycle_summary.csv, "
        f"energy_cycle.png and energy_cycle_vs_analytic.png to {args.out}"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.source != "analytic":
        return main_mujoco(args)
    print(
        f"[energy_cycle] {args.mass:g} kg walker at v_in={args.speed:g} m/s, "
        f"a_aver={', '.join(f'{a:+g}' for a in args.accels)} m/s^2...",
        flush=True,
    )
    results = analytic_walks(args)
    bad = [r for r in results if not r.valid]
    if bad:
        for r in bad:
            print(
                f"[energy_cycle] a_aver={r.accel_mps2:+g} m/s^2 is not valid: {r.status}",
                file=sys.stderr,
            )
        return 1
    with cli.output_directory(args.out) as out:
        summary = write_tables(results, out)
        plot(results, out / "energy_cycle.png")
    samples = _trajectory(results[0]).t_s.size
    print(
        f"[energy_cycle] wrote energy_cycle.csv ({len(results)} cycles x {samples} samples), "
        f"energy_cycle_summary.csv and energy_cycle.png to {args.out}: " + "; ".join(summary)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
