"""What the MuJoCo curves reach: the accelerations a mass's drawn bins span
(:func:`reached_range`), the gap-free span of one panel (:func:`panel_coverage`), what one
cycle can reach from a panel's speed within the speeds the walks covered
(:func:`panel_reach`), and their tables (:func:`coverage_markdown`, :func:`reach_markdown`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def reached_range(binned, mass: float) -> tuple[float, float] | None:
    """The span of accelerations [m/s^2] of ``mass``'s drawn bins (any speed), or None."""
    accels = [r["accel_mps2"] for r in binned if r["mass_kg"] == mass and r["valid"]]
    return (min(accels), max(accels)) if accels else None


def panel_coverage(binned, mass: float, speed: float) -> tuple[float, float, bool] | None:
    """The gap-free span of accelerations of one Fig. 5 panel (``mass``, start ``speed``):
    (lowest, highest) drawn bin [m/s^2] of the longest unbroken run of drawn bins (of two
    equally long, the one nearer 0 m/s^2), and whether drawn bins lie outside it; None when
    the panel has no drawn bin."""
    rows = sorted(
        (r for r in binned if r["mass_kg"] == mass and r["speed_mps"] == speed),
        key=lambda r: r["accel_mps2"],
    )
    runs, start = [], None
    for k, row in enumerate([*rows, {"valid": False}]):
        if row["valid"] and start is None:
            start = k
        elif not row["valid"] and start is not None:
            runs.append((start, k - 1))
            start = None
    if not runs:
        return None

    def nearness(run: tuple[int, int]) -> float:
        low, high = rows[run[0]]["accel_mps2"], rows[run[1]]["accel_mps2"]
        return 0.0 if low <= 0.0 <= high else min(abs(low), abs(high))

    low, high = min(runs, key=lambda run: (-(run[1] - run[0]), nearness(run)))
    return float(rows[low]["accel_mps2"]), float(rows[high]["accel_mps2"]), len(runs) > 1


def panel_reach(
    cycle_rows, mass: float, speed: float, half_width_mps: float
) -> tuple[float, float, float] | None:
    """What one cycle can reach from a Fig. 5 panel's speed, given the walks' speed range:
    (lowest, highest) acceleration [m/s^2] and the cycle duration [s] they assume.

    A cycle's achieved acceleration is its change of cycle-averaged speed over its
    duration, so from the panel's start ``speed`` [m/s] a cycle of duration ``T`` can
    neither exceed ``(v_fastest - speed) / T`` nor fall below ``(v_slowest - speed) / T``:
    ``T`` the median duration of the valid cycles of ``mass`` starting within
    ``half_width_mps`` of ``speed``, ``v_fastest`` and ``v_slowest`` the extreme start
    speeds of all valid cycles of ``mass`` in ``cycle_rows``
    (:func:`curve_bins.cycle_curve_rows` rows).  None when the panel has no valid cycle.  A
    span of the panel's acceleration axis beyond these is out of the walker's reach in these
    walks unless its cycles get shorter or its speeds wider, whatever the controller does
    within a cycle."""
    mine = [r for r in cycle_rows if r["valid"] and r["mass_kg"] == mass]
    panel = [r for r in mine if abs(float(r["speed_mps"]) - speed) <= half_width_mps]
    if not panel:
        return None
    duration_s = float(np.median([float(r["cycle_duration_s"]) for r in panel]))
    speeds = [float(r["speed_mps"]) for r in mine]
    return (min(speeds) - speed) / duration_s, (max(speeds) - speed) / duration_s, duration_s


def _panel_table(masses: Sequence[float], speeds: Sequence[float], cell) -> str:
    """A markdown table, a row per mass and a column per start speed, of ``cell(mass,
    speed)``."""
    lines = [
        "| walker | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |",
        "|---|" + "---|" * len(speeds),
    ]
    for mass in masses:
        lines.append(f"| {mass:g} kg | " + " | ".join(cell(mass, v) for v in speeds) + " |")
    return "\n".join(lines) + "\n"


def reach_markdown(
    cycle_rows, masses: Sequence[float], speeds: Sequence[float], half_width_mps: float
) -> str:
    """A table of :func:`panel_reach`: a row per mass, a column per start speed, each cell
    ``low..high (T s)``."""

    def cell(mass: float, speed: float) -> str:
        reach = panel_reach(cycle_rows, mass, speed, half_width_mps)
        return "none" if reach is None else f"{reach[0]:+.2f}..{reach[1]:+.2f} ({reach[2]:.2f} s)"

    return _panel_table(masses, speeds, cell)


def coverage_markdown(binned, masses: Sequence[float]) -> str:
    """A table of :func:`panel_coverage`: a row per mass, a column per start speed; a
    span marked ``+`` has drawn bins beyond a gap as well."""

    def cell(mass: float, speed: float) -> str:
        span = panel_coverage(binned, mass, speed)
        if span is None:
            return "none"
        return f"{span[0]:+.1f}..{span[1]:+.1f}" + (" +" if span[2] else "")

    return _panel_table(masses, sorted({r["speed_mps"] for r in binned}), cell)
