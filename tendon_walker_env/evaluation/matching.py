"""Each MuJoCo walking cycle matched to the analytic walker of eqs. (6)-(7) at the same mass,
binned start speed and achieved acceleration (:func:`analytic_matches`), and the distance
between the two over the matched cycles (:func:`distances`)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from tendon_walker_env.analysis import analytic
from tendon_walker_env.evaluation.suite import ACCEL_STEP_MPS2, SPEED_STEP_MPS


def _bin(value: float, step: float) -> float:
    return round(round(value / step) * step, 10)


def analytic_matches(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The analytic walker at every MuJoCo cycle of ``rows`` whose status is ``ok``: one
    cycle at the cycle's mass, start speed and achieved acceleration, binned to
    :data:`SPEED_STEP_MPS` and :data:`ACCEL_STEP_MPS2` (each distinct bin simulated once,
    in one vectorised batch), and one episode row per (controller, case, seed)."""
    cycles = [r for r in rows if r["level"] == "cycle" and r["status"] == "ok"]
    keys: dict[tuple[float, float, float], None] = {}
    for row in cycles:
        speed = _bin(row["start_speed_mps"], SPEED_STEP_MPS)
        accel = _bin(row["achieved_accel_mps2"], ACCEL_STEP_MPS2)
        if speed > 0.0 and abs(accel) <= analytic.ACCEL_LIMIT_MPS2:
            keys[(row["mass_kg"], speed, accel)] = None
    walks = list(keys)
    params = {m: analytic.WalkerParams.for_mass(m) for m in {m for m, _, _ in walks}}
    results = (
        analytic.simulate_walks(
            [params[m] for m, _, _ in walks], [v for _, v, _ in walks], [a for _, _, a in walks]
        )
        if walks  # an episode too short for a whole cycle has nothing to match
        else []
    )
    model = dict(zip(walks, results, strict=True))
    out = []
    for row in cycles:
        bin_key = (
            row["mass_kg"],
            _bin(row["start_speed_mps"], SPEED_STEP_MPS),
            _bin(row["achieved_accel_mps2"], ACCEL_STEP_MPS2),
        )
        result = model.get(bin_key)
        out.append({**row, **_analytic_cycle(result), "matched_to": row["controller"]})
    episodes: dict[tuple, list[dict[str, Any]]] = {}
    for row in out:
        label = (row["matched_to"], row["run"], row["mass_kg"], row["speed_mps"])
        episodes.setdefault((*label, row["accel_mps2"], row["seed"]), []).append(row)
    for group in episodes.values():
        valid = [r for r in group if r["status"] == "ok"]
        first = group[0]
        summary = {**first, "level": "episode", "cycle": math.nan, "start_speed_mps": math.nan}
        # achieved_accel_mps2 stays NaN: the MuJoCo episode figure is over ramps only.
        summary["achieved_accel_mps2"] = math.nan
        for key in (
            "cycle_duration_s",
            "recovery_ratio",
            "recovery_ratio_cavagna",
            "cost_of_transport",
        ):
            summary[key] = float(np.mean([r[key] for r in valid])) if valid else math.nan
        summary["status"] = f"{len(valid)}/{len(group)} matched cycles valid"
        out.append(summary)
    return out


def _analytic_cycle(result: analytic.WalkResult | None) -> dict[str, Any]:
    nan = math.nan
    row = {
        "controller": "analytic",
        "target_accel_mps2": nan,
        "tracking_rms_rad": nan,
        "speed_error_mps": nan,
        "distance_m": nan,
        "fell": nan,
        "flight_fraction": nan,
        "return": nan,
    }
    if result is None:
        return {
            **row,
            "cycle_duration_s": nan,
            "achieved_accel_mps2": nan,
            "recovery_ratio": nan,
            "recovery_ratio_cavagna": nan,
            "cost_of_transport": nan,
            "status": "out_of_range",
        }
    return {
        **row,
        "start_speed_mps": result.speed_mps,
        "cycle_duration_s": result.cycle_duration_s,
        "achieved_accel_mps2": result.accel_achieved_mps2 if result.valid else nan,
        "recovery_ratio": result.recovery.recovery_ratio if result.recovery else nan,
        "recovery_ratio_cavagna": result.cavagna.recovery_ratio if result.cavagna else nan,
        "cost_of_transport": result.cost_of_transport if result.valid else nan,
        "distance_m": result.distance_m if result.valid else nan,
        "fell": float(result.status == analytic.STATUS_FELL),
        "status": result.status,
    }


def _cycle_key(controller: str, row: Mapping[str, Any]) -> tuple[Any, ...]:
    """What identifies one walking cycle of ``controller`` across the suite's rows."""
    keys = ("run", "mass_kg", "speed_mps", "accel_mps2", "seed", "cycle")
    return (controller, *(row[k] for k in keys))


def distances(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """For each MuJoCo controller and column: the mean and RMS over cycles of (MuJoCo -
    analytic at the same binned start speed and achieved acceleration), over the cycles
    where both are valid, and how many there were."""
    mujoco = {
        _cycle_key(r["controller"], r): r
        for r in rows
        if r["level"] == "cycle" and r["controller"] != "analytic" and r["status"] == "ok"
    }
    out = []
    for controller in ("policy", "nominal"):
        pairs = []
        for r in rows:
            if r["level"] != "cycle" or r["matched_to"] != controller or r["status"] != "ok":
                continue
            key = _cycle_key(controller, r)
            if key in mujoco:
                pairs.append((mujoco[key], r))
        for column in ("recovery_ratio", "recovery_ratio_cavagna", "cost_of_transport"):
            diff = np.array([m[column] - a[column] for m, a in pairs], dtype=float)
            diff = diff[np.isfinite(diff)]
            out.append(
                {
                    "controller": controller,
                    "column": column,
                    "cycles": int(diff.size),
                    "mean": float(diff.mean()) if diff.size else math.nan,
                    "rms": float(np.sqrt(np.mean(diff**2))) if diff.size else math.nan,
                }
            )
    return out
