"""The MuJoCo bins against the analytic curve at the same accelerations
(:func:`compare_to_analytic`, its table :func:`comparison_markdown`), and one source's bins
against another's (:func:`bin_differences`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendon_walker_env.analysis.curve_claims import _slope
from tendon_walker_env.analysis.curves import _curve, _valid_bins


def compare_to_analytic(analytic_rows, binned, column: str = "recovery_ratio") -> list[dict]:
    """Per MuJoCo source, mass and speed: its drawn bins against the analytic curve at the
    same accelerations (the curve interpolated at the bin centres it spans; bins outside it
    are left out): how many bins, the mean difference MuJoCo - analytic, the difference at
    the a = 0 bin, and both least-squares slopes dRR/da over those bins [s^2/m]."""
    out = []
    for source in sorted({str(r["source"]) for r in binned}):
        for mass in sorted({r["mass_kg"] for r in binned}):
            for speed in sorted({r["speed_mps"] for r in binned}):
                pts = _valid_bins(binned, mass, speed, source)
                a_model, y_model = _curve(analytic_rows, mass, speed, column)
                if not pts or a_model.size < 2:
                    continue
                a = np.array([r["accel_mps2"] for r in pts])
                y = np.array([r[column] for r in pts])
                inside = (a >= a_model.min()) & (a <= a_model.max())
                if not inside.any():
                    continue
                a, y = a[inside], y[inside]
                model = np.interp(a, a_model, y_model)
                zero = np.flatnonzero(np.isclose(a, 0.0))
                out.append(
                    {
                        "source": source,
                        "mass_kg": mass,
                        "speed_mps": speed,
                        "column": column,
                        "bins": int(a.size),
                        "span": (float(a.min()), float(a.max())),
                        "mean_difference": float(np.mean(y - model)),
                        "difference_at_zero": float(y[zero[0]] - model[zero[0]])
                        if zero.size
                        else float("nan"),
                        "slope": _slope(a, y),
                        "slope_analytic": _slope(a, model),
                    }
                )
    return out


def comparison_markdown(comparisons) -> str:
    """The table of :func:`compare_to_analytic` rows."""
    lines = [
        "| source | mass | speed | RR form | bins (a range) | MuJoCo - analytic, mean | at a = 0 "
        "| slope MuJoCo / analytic [s^2/m] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in comparisons:
        form = "generalised" if c["column"] == "recovery_ratio" else "Cavagna"
        lo, hi = c["span"]
        lines.append(
            f"| {c['source']} | {c['mass_kg']:g} kg | {c['speed_mps']:g} m/s | {form} | "
            f"{c['bins']} ({lo:+.1f} to {hi:+.1f}) | {c['mean_difference']:+.3f} | "
            f"{c['difference_at_zero']:+.3f} | {c['slope']:+.3f} / {c['slope_analytic']:+.3f} |"
        )
    return "\n".join(lines) + "\n"


def bin_differences(binned, source: str, reference: str, column: str) -> np.ndarray:
    """``source``'s minus ``reference``'s ``column`` over the bins (mass, speed, acceleration)
    both drew."""
    drawn: dict[tuple[float, float, float], dict[str, Any]] = {}
    for r in binned:
        if r["valid"] and r["source"] in (source, reference):
            drawn.setdefault((r["mass_kg"], r["speed_mps"], r["accel_mps2"]), {})[r["source"]] = r
    pairs = [v for v in drawn.values() if len(v) == 2]
    return np.array([v[source][column] - v[reference][column] for v in pairs], dtype=float)
