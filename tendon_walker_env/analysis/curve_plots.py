"""The Fig. 5 figures: the analytic curves (:func:`plot_recovery_curves`), the MuJoCo bins
(:func:`plot_binned_curves`) and both overlaid, a panel per mass and speed
(:func:`plot_combined`).  Invalid walks and accelerations that no bin reaches are marked,
never extrapolated.  Matplotlib is imported, with its Agg backend, only to draw.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tendon_walker_env.analysis.curves import _curve, _valid_bins

if TYPE_CHECKING:
    from matplotlib.artist import Artist


def plot_recovery_curves(rows, path: Path, column: str = "recovery_ratio") -> None:
    """Fig. 5: one panel per mass, recovery ratio against average acceleration, a curve per speed.

    Invalid walks are left out of the curves and marked with a cross on the axis, so a gap
    in a curve is visibly a walk that fell, stalled or ran, not a missing computation.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masses = sorted({r["mass_kg"] for r in rows})
    speeds = sorted({r["speed_mps"] for r in rows})
    sources = sorted({str(r["source"]) for r in rows})
    fig, axes = plt.subplots(len(masses), 1, figsize=(6.4, 3.2 * len(masses)), sharex=True)
    axes = np.atleast_1d(axes)
    colours = plt.cm.viridis(np.linspace(0.05, 0.85, len(speeds)))
    for ax, mass in zip(axes, masses, strict=True):
        for colour, speed in zip(colours, speeds, strict=True):
            a, y = _curve(rows, mass, speed, column)
            ax.plot(a, y, "o-", ms=3, color=colour, label=f"{speed:g} m/s")
            failed = [
                r["accel_mps2"]
                for r in rows
                if r["mass_kg"] == mass and r["speed_mps"] == speed and not r["valid"]
            ]
            ax.plot(failed, np.zeros(len(failed)), "x", color=colour, ms=4)
        ax.set_title(f"{mass:g} kg walker ({', '.join(sources)})", fontsize=10)
        ax.set_ylabel("recovery ratio" if column == "recovery_ratio" else column)
        ax.set_ylim(0.0, 1.0)
        ax.axvline(0.0, color="0.8", lw=0.8, zorder=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, title="initial speed", title_fontsize=8, loc="lower right", ncol=2)
    axes[-1].set_xlabel("average acceleration over the cycle a_aver [m/s²]")
    fig.text(
        0.01, 0.005, "x on the axis: walk not valid (fell, stalled or left walking)", fontsize=7
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_binned_curves(
    binned,
    path: Path,
    column: str = "recovery_ratio",
    masses: Sequence[float] | None = None,
    notes: Mapping[float, str] | None = None,
) -> None:
    """Fig. 5 from MuJoCo cycles: one panel per mass, mean ± SD of ``column`` per drawn bin
    (a curve per speed), the acceleration range no bin reaches shaded, never extrapolated;
    ``notes`` (mass -> text) is written into a panel (e.g. why it has no curve)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masses = sorted(masses or {r["mass_kg"] for r in binned})
    speeds = sorted({r["speed_mps"] for r in binned})
    sources = sorted({str(r["source"]) for r in binned})
    fig, axes = plt.subplots(len(masses), 1, figsize=(6.4, 3.2 * len(masses)), sharex=True)
    axes = np.atleast_1d(axes)
    colours = plt.cm.viridis(np.linspace(0.05, 0.85, max(len(speeds), 1)))
    half = _half_width(binned)
    for ax, mass in zip(axes, masses, strict=True):
        for k, speed in enumerate(speeds):  # none when no cycle is complete (short episodes)
            colour = colours[k]
            pts = _valid_bins(binned, mass, speed)
            if not pts:
                continue
            a = np.array([r["accel_mps2"] for r in pts]) + (k - len(speeds) / 2) * 0.012
            ax.errorbar(
                a,
                [r[column] for r in pts],
                yerr=[r[f"{column}_sd"] for r in pts],
                fmt="o-",
                ms=3,
                lw=1,
                capsize=2,
                color=colour,
                label=f"{speed:g} m/s",
            )
        _shade_unreached(ax, binned, mass, half)
        ax.set_title(f"{mass:g} kg walker, MuJoCo ({', '.join(sources)})", fontsize=10)
        ax.set_ylabel(
            "recovery ratio" if column == "recovery_ratio" else "recovery ratio (Cavagna)"
        )
        ax.set_ylim(0.0, 1.0)
        ax.set_xlim(-1.3, 1.3)
        ax.axvline(0.0, color="0.8", lw=0.8, zorder=0)
        ax.grid(alpha=0.3)
        if notes and mass in notes:
            ax.text(
                0.5,
                0.5,
                textwrap.fill(notes[mass], 60),
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=8,
                wrap=True,
            )
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, title="start speed", title_fontsize=8, loc="lower right", ncol=2)
    axes[-1].set_xlabel("achieved average acceleration over the cycle a_aver [m/s²]")
    fig.text(
        0.01,
        0.005,
        "mean ± SD over cycles per bin; grey: no bin with enough cycles (not reached)",
        fontsize=7,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _half_width(binned) -> float:
    accels = np.unique([r["accel_mps2"] for r in binned])
    return float(np.min(np.diff(accels)) / 2) if accels.size > 1 else 0.1


def _shade_unreached(ax, binned, mass: float, half: float) -> None:
    """Grey over the accelerations where no bin of ``mass`` (any speed) has enough cycles."""
    drawn = {r["accel_mps2"] for r in binned if r["mass_kg"] == mass and r["valid"]}
    for a in sorted({r["accel_mps2"] for r in binned}):
        if a not in drawn:
            ax.axvspan(a - half, a + half, color="0.85", zorder=0, lw=0)


def plot_combined(
    analytic_rows,
    binned,
    path: Path,
    column: str = "recovery_ratio",
    notes: Mapping[float, str] | None = None,
    reach: Mapping[tuple[float, float], tuple[float, float]] | None = None,
) -> None:
    """Analytic curves, nominal and policy bins overlaid: a row of panels per mass, a
    panel per speed; the accelerations no MuJoCo bin of the panel reaches shaded, and
    ``reach`` ((mass, speed) -> (lowest, highest) acceleration, e.g.
    :func:`curve_coverage.panel_reach`'s) as dashed lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masses = sorted({r["mass_kg"] for r in binned} | {r["mass_kg"] for r in analytic_rows})
    speeds = sorted({r["speed_mps"] for r in binned})
    fig, axes = plt.subplots(
        len(masses),
        len(speeds),
        figsize=(3.2 * len(speeds), 2.7 * len(masses)),
        sharex=True,
        sharey=True,
        squeeze=False,
    )
    style = {"nominal": ("tab:orange", "s"), "policy": ("tab:blue", "o")}
    half = _half_width(binned)
    for i, mass in enumerate(masses):
        for j, speed in enumerate(speeds):
            ax = axes[i][j]
            a, y = _curve(analytic_rows, mass, speed, column)
            if a.size:
                ax.plot(a, y, "-", color="k", lw=1.2, label="analytic (eqs. 6-7)")
            for source, (colour, marker) in style.items():
                pts = _valid_bins(binned, mass, speed, source)
                if pts:
                    ax.errorbar(
                        [r["accel_mps2"] for r in pts],
                        [r[column] for r in pts],
                        yerr=[r[f"{column}_sd"] for r in pts],
                        fmt=marker,
                        ms=4,
                        lw=1,
                        capsize=2,
                        color=colour,
                        label=f"MuJoCo, {source}",
                    )
            mujoco = [r for r in binned if r["mass_kg"] == mass and r["speed_mps"] == speed]
            if mujoco:
                _shade_unreached(ax, mujoco, mass, half)
            for k, bound in enumerate((reach or {}).get((mass, speed), ())):
                label = "reach of one cycle (MuJoCo walks' speed range)" if k == 0 else None
                ax.axvline(bound, color="tab:red", ls="--", lw=0.9, label=label)
            if notes and mass in notes and j == 0:
                text = textwrap.fill(notes[mass], 40)
                ax.text(0.03, 0.04, text, transform=ax.transAxes, fontsize=6.5, va="bottom")
            ax.set_title(f"{mass:g} kg, {speed:g} m/s", fontsize=9)
            ax.set_ylim(0.0, 1.0)
            ax.set_xlim(-1.3, 1.3)
            ax.axvline(0.0, color="0.8", lw=0.8, zorder=0)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("RR generalised" if column == "recovery_ratio" else "RR Cavagna")
            if i == len(masses) - 1:
                ax.set_xlabel("a_aver [m/s²]")
    handles: dict[str, Artist] = {}
    for ax in axes.flat:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    fig.legend(list(handles.values()), list(handles.keys()), loc="upper center", ncol=4, fontsize=8)
    fig.text(
        0.01,
        0.003,
        "MuJoCo: mean ± SD over cycles binned by achieved a_aver and start "
        "speed; grey: accelerations no MuJoCo bin of the panel reaches; dashed: what one "
        "cycle of the panel can reach within the speeds the MuJoCo walks covered",
        fontsize=7,
    )
    fig.tight_layout(rect=(0, 0.02, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
