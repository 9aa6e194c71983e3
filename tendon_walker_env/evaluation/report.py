"""The evaluation suite's rows as files: the CSV (:func:`write_csv`), the markdown summary
(:func:`markdown`: mean and range over seeds, the policy's change, the distance to the
analytic model) and the figure (:func:`plot`)."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tendon_walker_env.evaluation.matching import distances
from tendon_walker_env.evaluation.suite import ACCEL_STEP_MPS2, COLUMNS, METRICS, SPEED_STEP_MPS


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path, columns=COLUMNS) -> None:
    """``rows`` with ``columns`` (floats at full precision, NaN as ``nan``)."""
    with Path(path).open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def _values(rows, column: str, **match) -> np.ndarray:
    """``column`` of the rows whose keys equal ``match``'s values."""
    chosen = [r[column] for r in rows if all(r[k] == v for k, v in match.items())]
    return np.array(chosen, dtype=float)


def _stat(values: np.ndarray) -> str:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return "n/a"
    if finite.size == 1:
        return f"{finite[0]:.3g}"
    return f"{finite.mean():.3g} ± {finite.std(ddof=1):.2g}"


def _mean(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan


def markdown(rows: Sequence[Mapping[str, Any]], header: str) -> str:
    """``evaluation.md``: per case, each metric's mean ± SD over seeds for the policy, the
    nominal and the analytic model matched to each, the policy's gain; then the distances
    of both MuJoCo controllers from the model."""
    episodes = [r for r in rows if r["level"] == "episode"]
    cases = sorted({(r["mass_kg"], r["speed_mps"], r["accel_mps2"]) for r in episodes})
    lines = [header, ""]
    for mass, speed, accel in cases:
        where = {"mass_kg": mass, "speed_mps": speed, "accel_mps2": accel}
        seeds = len(_values(episodes, controller="nominal", column="seed", **where))
        profile = f"accel_mps2 {accel:g} (the run's speed profile)" if accel else "steady"
        lines += [
            f"### {mass:g} kg, initial speed {speed:g} m/s, {profile} ({seeds} seeds)",
            "",
            "| metric | policy | nominal | policy - nominal | analytic at the policy's "
            "cycles | analytic at the nominal's cycles |",
            "|---|---|---|---|---|---|",
        ]
        for column, label in METRICS:
            policy = _values(episodes, controller="policy", column=column, **where)
            nominal = _values(episodes, controller="nominal", column=column, **where)
            gain = _mean(policy) - _mean(nominal)
            change = "n/a"
            if math.isfinite(gain):
                base = _mean(nominal)
                change = f"{gain:+.3g}" + (f" ({gain / abs(base):+.0%})" if base else "")
            model = []
            for matched in ("policy", "nominal"):
                values = _values(
                    episodes, controller="analytic", matched_to=matched, column=column, **where
                )
                model.append(_stat(values) if column in _MODEL_COLUMNS else "-")
            lines.append(
                f"| {label} | {_stat(policy)} | {_stat(nominal)} | {change} | "
                f"{model[0]} | {model[1]} |"
            )
        lines.append("")
    lines += [
        "### Distance from the analytic model",
        "",
        "Per cycle, MuJoCo minus the analytic walker at the same mass, start speed and "
        f"achieved acceleration (binned to {SPEED_STEP_MPS:g} m/s and {ACCEL_STEP_MPS2:g} "
        "m/s^2), over the cycles where both are valid (all cases):",
        "",
        "| controller | quantity | cycles | mean difference | RMS difference |",
        "|---|---|---|---|---|",
    ]
    for d in distances(rows):
        lines.append(
            f"| {d['controller']} | {d['column']} | {d['cycles']} | {d['mean']:+.3f} | "
            f"{d['rms']:.3f} |"
        )
    return "\n".join(lines) + "\n"


_MODEL_COLUMNS = ("recovery_ratio", "recovery_ratio_cavagna", "cost_of_transport")


# --------------------------------------------------------------------------- plots
def _case_means(episodes, column: str, controller: str, matched: str, mass, speed, sign=1.0):
    """(commanded accelerations, mean, SD over seeds of ``sign * column``) of one
    controller's episodes at one mass and start speed, one entry per commanded acceleration."""
    accels = sorted(
        {r["accel_mps2"] for r in episodes if (r["mass_kg"], r["speed_mps"]) == (mass, speed)}
    )
    means, sds = [], []
    for accel in accels:
        v = sign * _values(
            episodes,
            controller=controller,
            matched_to=matched,
            column=column,
            mass_kg=mass,
            speed_mps=speed,
            accel_mps2=accel,
        )
        v = v[np.isfinite(v)]
        means.append(v.mean() if v.size else np.nan)
        sds.append(v.std(ddof=1) if v.size > 1 else 0.0)
    return np.array(accels), means, sds


def _ramp_panel(ax, episodes, groups, styles) -> None:
    """The MuJoCo controllers' acceleration achieved over the up ramps (filled markers,
    solid) and the magnitude of that over the down ramps (open markers, dashed) against
    the commanded magnitude: one mean over directions would let over-braking pass for
    tracking."""
    for controller in ("policy", "nominal"):
        colour, marker, name = styles[(controller, "")]
        for mass, speed in groups:
            first = (mass, speed) == groups[0]
            for column, sign, style in (
                ("achieved_up_accel_mps2", 1.0, {"ls": "-", "mfc": colour}),
                ("achieved_down_accel_mps2", -1.0, {"ls": "--", "mfc": "none"}),
            ):
                accels, means, sds = _case_means(
                    episodes, column, controller, "", mass, speed, sign
                )
                direction = "up" if sign > 0 else "|down|"
                ax.errorbar(
                    accels + (-0.01 if controller == "policy" else 0.01),
                    means,
                    yerr=sds,
                    color=colour,
                    marker=marker,
                    ms=5,
                    capsize=2,
                    lw=1,
                    label=f"{name}, {direction}" if first else None,
                    **style,
                )
    grid = np.array(sorted({r["accel_mps2"] for r in episodes}))
    ax.plot(grid, np.abs(grid), color="0.6", lw=0.8, ls=":", label="commanded")
    ax.legend(fontsize=6)


def plot(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """Two rows of panels: each episode metric against the commanded acceleration (mean ±
    SD over seeds; policy, nominal, and the analytic model at each one's cycles), then every
    ok cycle's recovery ratios and cost of transport against its achieved acceleration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = [r for r in rows if r["level"] == "episode"]
    cycles = [r for r in rows if r["level"] == "cycle" and r["status"] == "ok"]
    groups = sorted({(r["mass_kg"], r["speed_mps"]) for r in episodes})
    top = [
        ("recovery_ratio", "recovery ratio (generalised)"),
        ("recovery_ratio_cavagna", "recovery ratio (Cavagna)"),
        ("cost_of_transport", "cost of transport"),
        ("tracking_rms_rad", "tracking RMS [rad]"),
        ("speed_error_mps", "speed error RMS [m/s]"),
        ("achieved_accel_mps2", "ramp accel. achieved, up and |down| [m/s²]"),
    ]
    styles = {
        ("policy", ""): ("tab:blue", "o", "policy"),
        ("nominal", ""): ("tab:orange", "s", "nominal"),
        ("analytic", "policy"): ("tab:blue", "x", "analytic at policy's cycles"),
        ("analytic", "nominal"): ("tab:orange", "+", "analytic at nominal's cycles"),
    }
    fig, axes = plt.subplots(2, 6, figsize=(19, 6.4))
    for ax, (column, label) in zip(axes[0], top, strict=True):
        # The ramp panel draws up and down ramps apart; the others one curve per controller.
        curves = () if column == "achieved_accel_mps2" else styles.items()
        if column == "achieved_accel_mps2":
            _ramp_panel(ax, episodes, groups, styles)
        for (controller, matched), (colour, marker, name) in curves:
            if controller == "analytic" and column not in _MODEL_COLUMNS:
                continue
            for mass, speed in groups:
                accels, means, sds = _case_means(episodes, column, controller, matched, mass, speed)
                shift = {"policy": -0.01, "nominal": 0.01}.get(matched or controller, 0.0)
                ax.errorbar(
                    accels + shift,
                    means,
                    yerr=sds,
                    color=colour,
                    marker=marker,
                    ls="-" if controller != "analytic" else ":",
                    ms=5,
                    capsize=2,
                    lw=1,
                    label=name if (mass, speed) == groups[0] else None,
                )
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("commanded ramp accel. [m/s²]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    # A cycle that barely moves has a huge cost of transport: clip the axis, not the data.
    cot = np.array([r["cost_of_transport"] for r in cycles], dtype=float)
    cot = cot[np.isfinite(cot)]
    cot_top = 1.1 * float(np.percentile(cot, 98)) if cot.size else 1.0
    bottom = [
        ("recovery_ratio", "generalised RR per cycle", (-0.2, 1.2)),
        ("recovery_ratio_cavagna", "Cavagna RR per cycle", (0.0, 1.0)),
        ("cost_of_transport", "CoT per cycle (to its 98th pct.)", (0.0, cot_top)),
    ]
    for k, (column, label, ylim) in enumerate(bottom):
        for j, controller in enumerate(("policy", "nominal")):
            ax = axes[1][2 * k + j]
            mine = [r for r in cycles if r["controller"] == controller]
            model = [r for r in cycles if r["matched_to"] == controller]
            colour = styles[(controller, "")][0]
            ax.scatter(
                [r["achieved_accel_mps2"] for r in mine],
                [r[column] for r in mine],
                s=6,
                color=colour,
                alpha=0.5,
                label=f"{controller} (MuJoCo)",
            )
            ax.scatter(
                [r["achieved_accel_mps2"] for r in model],
                [r[column] for r in model],
                s=6,
                color="k",
                marker="x",
                alpha=0.5,
                label="analytic, same bin",
            )
            ax.set_title(f"{label}: {controller}", fontsize=9)
            ax.set_xlabel("achieved accel. a_aver [m/s²]", fontsize=8)
            if ylim:
                ax.set_ylim(*ylim)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    masses = ", ".join(f"{m:g} kg at {v:g} m/s" for m, v in groups)
    fig.suptitle(f"Policy vs nominal vs analytic model ({masses}), held-out seeds", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
