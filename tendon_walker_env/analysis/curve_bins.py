"""The MuJoCo walker's curves: its walking cycles (``evaluation.suite``'s cycle rows) as curve
rows (:func:`cycle_curve_rows`, :data:`MUJOCO_COLUMNS`), binned by start speed and
*achieved* acceleration into the points of a curve (:class:`Bins`, :func:`bin_cycles`); a
bin with fewer than :data:`MIN_CYCLES` valid cycles is not a point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendon_walker_env._validate import check_choice, check_int_range
from tendon_walker_env.analysis import scaling
from tendon_walker_env.analysis.curves import CSV_COLUMNS

MUJOCO_SOURCES = ("nominal", "policy")
"""The MuJoCo walker under the nominal controller alone and under trained policies
(``evaluation.suite``): one row per walking cycle, binned here into curves."""


MUJOCO_COLUMNS = (*CSV_COLUMNS, "seed", "cycle", "profile_accel_mps2", "run")
"""A MuJoCo cycle's row: :data:`curves.CSV_COLUMNS` (``speed_mps`` the cycle's start speed,
``accel_mps2`` the same per-cycle estimator on the target speed, ``accel_achieved_mps2``
the walker's; ``k_v_j`` .. ``w_star_j`` and ``cost_of_transport_absolute`` NaN: the env does
not expose them), plus the reset seed, the cycle's index, the walk's commanded ramp
acceleration and the policy's run directory (empty for the nominal)."""


MUJOCO_ACCEL_COUNT = 13
"""Acceleration bins of a MuJoCo curve, centred evenly over [-1.2, 1.2] m/s^2 (0.2 wide)."""


MIN_CYCLES = 6
"""Fewest cycles a bin needs to be drawn or judged (the per-cycle acceleration's SD is
0.14-0.23 m/s^2 over steady cycles, so a bin of one or two says little)."""


def cycle_curve_rows(rows, source: str) -> list[dict[str, object]]:
    """``evaluation.suite`` cycle rows of ``source``'s controller as :data:`MUJOCO_COLUMNS`
    rows; ``valid`` when the cycle has an acceleration and a recovery ratio."""
    check_choice("source", source, MUJOCO_SOURCES)
    nan = float("nan")
    out = []
    for r in rows:
        if r["level"] != "cycle" or r["controller"] != source:
            continue
        speed = float(r["start_speed_mps"])
        leg = scaling.leg_length_m(float(r["mass_kg"]))
        froude = scaling.froude_number(speed, leg, scaling.STANDARD_GRAVITY_MPS2)
        out.append(
            {
                "source": source,
                "mass_kg": float(r["mass_kg"]),
                "speed_mps": speed,
                "accel_mps2": float(r["target_accel_mps2"]),
                "accel_achieved_mps2": float(r["achieved_accel_mps2"]),
                "froude": froude if np.isfinite(speed) else nan,
                "recovery_ratio": float(r["recovery_ratio"]),
                "recovery_ratio_cavagna": float(r["recovery_ratio_cavagna"]),
                "k_v_j": nan,
                "p_j": nan,
                "k_f_j": nan,
                "w_star_j": nan,
                "cost_of_transport": float(r["cost_of_transport"]),
                "cost_of_transport_absolute": nan,
                "cycle_duration_s": float(r["cycle_duration_s"]),
                "valid": r["status"] == "ok",
                "status": r["status"],
                "seed": int(r["seed"]),
                "cycle": int(r["cycle"]),
                "profile_accel_mps2": float(r["accel_mps2"]),
                "run": r["run"],
            }
        )
    return out


@dataclass(frozen=True)
class Bins:
    """How MuJoCo cycles are binned: by start speed around each of ``speeds_mps`` (within
    half the smallest spacing, 0.05 m/s if one speed) and by *achieved* acceleration around
    each of ``accels_mps2`` (within half their spacing); a bin with fewer than
    ``min_cycles`` valid cycles is not a point of the curve."""

    speeds_mps: tuple[float, ...]
    accels_mps2: tuple[float, ...]
    min_cycles: int = MIN_CYCLES

    def __post_init__(self) -> None:
        check_int_range("min_cycles", self.min_cycles, 1)
        if len(self.accels_mps2) < 2:
            raise ValueError("accels_mps2 needs at least two bin centres")

    @property
    def speed_half_width(self) -> float:
        speeds = np.sort(self.speeds_mps)
        return float(np.min(np.diff(speeds)) / 2) if speeds.size > 1 else 0.05

    @property
    def accel_half_width(self) -> float:
        return float(np.min(np.diff(np.sort(self.accels_mps2))) / 2)


def bin_cycles(rows, bins: Bins) -> list[dict[str, object]]:
    """One row per (source, mass, speed, acceleration bin) of the valid cycles in ``rows``:
    ``speed_mps`` and ``accel_mps2`` the bin's centres, the cycles' mean achieved
    acceleration, mean and SD of both recovery ratios and of the cost of transport,
    ``cycles`` the count, ``valid`` when ``cycles >= bins.min_cycles`` (only those feed
    :func:`curve_claims.check_claims` and the plots; the other bins keep NaN means)."""
    valid = [r for r in rows if r["valid"]]
    out = []
    for source in sorted({str(r["source"]) for r in valid}):
        for mass in sorted({r["mass_kg"] for r in valid if r["source"] == source}):
            mine = [r for r in valid if r["source"] == source and r["mass_kg"] == mass]
            speed = np.array([r["speed_mps"] for r in mine], dtype=float)
            accel = np.array([r["accel_achieved_mps2"] for r in mine], dtype=float)
            for v in bins.speeds_mps:
                for a in bins.accels_mps2:
                    inside = (np.abs(speed - v) <= bins.speed_half_width) & (
                        np.abs(accel - a) <= bins.accel_half_width
                    )
                    chosen = [r for r, k in zip(mine, inside, strict=True) if k]
                    enough = len(chosen) >= bins.min_cycles
                    row = {
                        "source": source,
                        "mass_kg": mass,
                        "speed_mps": float(v),
                        "accel_mps2": float(a),
                        "cycles": len(chosen),
                        "valid": enough,
                    }
                    for column in (
                        "accel_achieved_mps2",
                        "recovery_ratio",
                        "recovery_ratio_cavagna",
                        "cost_of_transport",
                    ):
                        values = np.array([r[column] for r in chosen], dtype=float)
                        row[column] = float(values.mean()) if enough else float("nan")
                        row[f"{column}_sd"] = float(values.std(ddof=1)) if enough else float("nan")
                    out.append(row)
    return out
