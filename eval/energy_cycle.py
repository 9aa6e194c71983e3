"""Reproduce the paper's Fig. 4: COM energies over one accelerating and one decelerating cycle.

    python eval/energy_cycle.py --out DIR

simulates the analytic walker (m = 80 kg, v_in = 1.5 m/s, a_aver = +0.71 and -0.71 m/s^2
by default; at another --mass the default v_in is 1.5 m/s moved to the same Froude number,
so the walk is the same one scaled) and writes ``DIR/energy_cycle.csv`` (columns
``accel_mps2, t_s, e_kv_j, e_kf_j, e_p_j, e_elastic_j``: the uniformly spaced samples of
each cycle), ``DIR/energy_cycle_summary.csv`` (``accel_mps2, recovery_ratio,
recovery_ratio_cavagna`` computed from exactly those samples) and ``DIR/energy_cycle.png``
(energies relative to the cycle's start, as the paper plots them).
Every flag is checked first; the directory is created only when every walk is valid (exit
status 1, nothing written, if one is not).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from tendon_walker_env import cli
from tendon_walker_env.analysis import analytic, energetics, scaling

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
        "--mass",
        type=cli.MASS_KG,
        default=FIG4_MASS_KG,
        help=f"walker mass [kg], {cli.MASS_KG.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--speed",
        type=cli.SPEED_MPS,
        default=None,
        help=f"initial speed v_in [m/s], {cli.SPEED_MPS.allowed} and a walk (Froude <= 0.5); "
        "default: 1.5 m/s at 80 kg, the same Froude number at other masses",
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
    """The flags, ``speed`` resolved and ``params`` (the walker) added; a bad value exits 2
    naming its flag."""
    parser = build_parser()
    args = parser.parse_args(argv)
    cli.check_list(parser, "--accels", args.accels, MAX_ACCELS)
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
    return args


def plot(results: list[analytic.WalkResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 1, figsize=(6.4, 3.0 * len(results)), squeeze=False)
    labels = {
        "e_kf_j": "forward kinetic E_kf",
        "e_kv_j": "vertical kinetic E_kv",
        "e_p_j": "potential E_p",
        "e_elastic_j": "elastic (leg spring)",
    }
    for ax, result in zip(axes[:, 0], results, strict=True):
        traj = result.trajectory
        for key, style in (("e_kf_j", "-"), ("e_p_j", "-"), ("e_kv_j", "--"), ("e_elastic_j", ":")):
            series = getattr(traj, key)
            ax.plot(traj.t_s, series - series[0], style, label=labels[key])
        ext = traj.e_kv_j + traj.e_kf_j + traj.e_p_j
        ax.plot(traj.t_s, ext - ext[0], "k-", lw=1.6, label="external E_kv+E_kf+E_p")
        kind = "steady"
        if result.accel_mps2 != 0.0:
            kind = "accelerating" if result.accel_mps2 > 0 else "decelerating"
        ax.set_title(
            f"{kind} cycle: m={result.params.mass_kg:g} kg, v_in={result.speed_mps:g} m/s, "
            f"a_aver={result.accel_mps2:+.2f} m/s² — RR={result.recovery.recovery_ratio:.3f}",
            fontsize=9,
        )
        ax.set_ylabel("energy - start [J]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=3, loc="best", framealpha=0.6)
    axes[-1, 0].set_xlabel("time in the cycle [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_tables(results: list[analytic.WalkResult], out: Path) -> list[str]:
    """Write energy_cycle.csv and energy_cycle_summary.csv; one summary phrase per cycle."""
    with (out / "energy_cycle.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["accel_mps2", "t_s", *SERIES])
        for r in results:
            traj = r.trajectory
            for k in range(traj.t_s.size):
                writer.writerow([r.accel_mps2, traj.t_s[k], *(getattr(traj, s)[k] for s in SERIES)])
    summary = []
    with (out / "energy_cycle_summary.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["accel_mps2", "recovery_ratio", "recovery_ratio_cavagna"])
        for r in results:
            traj = r.trajectory
            rr = energetics.recovery_ratio(traj.e_kv_j, traj.e_kf_j, traj.e_p_j).recovery_ratio
            rc = energetics.recovery_ratio_cavagna(
                traj.e_kv_j, traj.e_kf_j, traj.e_p_j
            ).recovery_ratio
            writer.writerow([r.accel_mps2, rr, rc])
            summary.append(f"a={r.accel_mps2:+g}: RR={rr:.3f} (Cavagna {rc:.3f})")
    return summary


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    print(
        f"[energy_cycle] {args.mass:g} kg walker at v_in={args.speed:g} m/s, "
        f"a_aver={', '.join(f'{a:+g}' for a in args.accels)} m/s^2...",
        flush=True,
    )
    results = analytic.simulate_walks(
        [args.params] * len(args.accels),
        [args.speed] * len(args.accels),
        args.accels,
        keep_trajectory=True,
    )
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
    samples = results[0].trajectory.t_s.size
    print(
        f"[energy_cycle] wrote energy_cycle.csv ({len(results)} cycles x {samples} samples), "
        f"energy_cycle_summary.csv and energy_cycle.png to {args.out}: " + "; ".join(summary)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
