"""Reproduce the paper's Fig. 4: COM energies over one accelerating and one decelerating cycle.

    python eval/energy_cycle.py --out DIR

simulates the analytic walker (m = 80 kg, v_in = 1.5 m/s, a_aver = +0.71 and -0.71 m/s^2
by default) and writes ``DIR/energy_cycle.csv`` (columns ``accel_mps2, t_s, e_kv_j, e_kf_j,
e_p_j, e_elastic_j``: the uniformly spaced samples of each cycle), ``DIR/energy_cycle_summary.csv``
(``accel_mps2, recovery_ratio, recovery_ratio_cavagna`` computed from exactly those samples)
and ``DIR/energy_cycle.png`` (energies relative to the cycle's start, as the paper plots them).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from tendon_walker_env import analytic, energetics
from tendon_walker_env._validate import check_range

SERIES = ("e_kv_j", "e_kf_j", "e_p_j", "e_elastic_j")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--mass", type=float, default=80.0, help="walker mass [kg]")
    parser.add_argument("--speed", type=float, default=1.5, help="initial speed v_in [m/s]")
    parser.add_argument(
        "--accels", type=float, nargs="+", default=[0.71, -0.71], help="a_aver values [m/s^2]"
    )
    args = parser.parse_args(argv)
    try:
        args.params = analytic.WalkerParams.for_mass(args.mass)
        if args.speed <= 0.0:
            raise ValueError(f"speed={args.speed!r} must be > 0 m/s")
        for accel in args.accels:
            check_range("accel", accel, -analytic.ACCEL_LIMIT_MPS2, analytic.ACCEL_LIMIT_MPS2)
    except ValueError as error:
        parser.error(str(error))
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


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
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
    with (args.out / "energy_cycle.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["accel_mps2", "t_s", *SERIES])
        for r in results:
            traj = r.trajectory
            for k in range(traj.t_s.size):
                writer.writerow([r.accel_mps2, traj.t_s[k], *(getattr(traj, s)[k] for s in SERIES)])
    summary = []
    with (args.out / "energy_cycle_summary.csv").open("w", newline="") as handle:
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
    plot(results, args.out / "energy_cycle.png")
    samples = results[0].trajectory.t_s.size
    print(
        f"[energy_cycle] wrote energy_cycle.csv ({len(results)} cycles x {samples} samples), "
        f"energy_cycle_summary.csv and energy_cycle.png to {args.out}: " + "; ".join(summary)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
