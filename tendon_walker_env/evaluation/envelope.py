"""The nominal walk's speed envelope: the steady speeds the nominal controller holds at a
mass, with the default walk and with the push-off walk (``eval/envelope.py`` is the command
line).

A speed is held when, on every held-out seed, the nominal controller walking steadily at it
(``accel_mps2=0`` with both speed bounds at it, zero residual) does not fall and covers
between :data:`MIN_DISTANCE_RATIO` and :data:`MAX_DISTANCE_RATIO` of the target's travel.
The envelope is the slowest and the fastest held speed of a speed grid; speeds are given for
the 30 kg walker and moved to each mass at the same Froude number, so the grid is the same
walk at every mass.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tendon_walker_env.evaluation.pool import run_jobs

MIN_DISTANCE_RATIO = 0.9
"""A held speed's walk covers at least this share of the target's travel."""
MAX_DISTANCE_RATIO = 1.1
"""... and at most this share (faster than commanded is not holding it either)."""
WALKS = {"default": {}, "push_off": {"pre_push_off": True}}
"""The nominal walks whose envelopes are measured, by name: their env keywords."""
REFERENCE_MASS_KG = 30.0
"""The walker whose speeds the grid gives; other masses walk them at the same Froude number."""


def nominal_steady_episodes(
    env_kwargs: Mapping[str, Any], speed_mps: float, seeds: Sequence[int]
) -> tuple[dict[str, float], ...]:
    """The episode metrics of the nominal controller (zero residual) of the walker
    ``env_kwargs`` builds walking steadily at ``speed_mps`` on ``seeds``: the target holds
    (``accel_mps2=0``, the ``single`` profile) with both speed bounds at it."""
    from tendon_walker_env.evaluation.evaluator import Evaluator

    walk = {
        **env_kwargs,
        "speed_mps": speed_mps,
        "speed_min_mps": speed_mps,
        "speed_max_mps": speed_mps,
        "accel_mps2": 0.0,
        "speed_profile": "single",
    }
    evaluator = Evaluator("TendonWalker-v0", walk, seeds)
    try:
        return evaluator.nominal()
    finally:
        evaluator.close()


def speed_at_mass_mps(speed_mps: float, mass_kg: float) -> float:
    """``speed_mps`` of the :data:`REFERENCE_MASS_KG` walker moved to the walker of
    ``mass_kg`` at the same Froude number [m/s]."""
    from tendon_walker_env.analysis import scaling

    return scaling.speed_at_same_froude_mps(
        speed_mps, scaling.leg_length_m(REFERENCE_MASS_KG), scaling.leg_length_m(mass_kg)
    )


def steady_episodes(
    mass_kg: float, walk: str, speed_mps: float, seeds: Sequence[int]
) -> dict[str, Any]:
    """The nominal controller of the ``walk`` walker of ``mass_kg`` at ``speed_mps`` on
    ``seeds``: falls, the distance ratio's range and the mean cost of transport, and whether
    the speed is held (the module docstring)."""
    episodes = nominal_steady_episodes({**WALKS[walk], "mass_kg": mass_kg}, speed_mps, seeds)
    ratios = np.array([float(e["distance_ratio"]) for e in episodes])
    falls = int(sum(float(e["fell"]) > 0.0 for e in episodes))
    cost = [float(e["cost_of_transport"]) for e in episodes]
    return {
        "mass_kg": mass_kg,
        "walk": walk,
        "speed_mps": speed_mps,
        "falls": falls,
        "episodes": len(episodes),
        "distance_ratio_min": float(ratios.min()),
        "distance_ratio_max": float(ratios.max()),
        "cost_of_transport": float(np.nanmean(cost)) if np.isfinite(cost).any() else math.nan,
        "held": falls == 0
        and bool(ratios.min() >= MIN_DISTANCE_RATIO)
        and bool(ratios.max() <= MAX_DISTANCE_RATIO),
    }


def envelope_rows(
    masses_kg: Sequence[float],
    walks: Sequence[str],
    speeds_30kg_mps: Sequence[float],
    seeds: Sequence[int],
    workers: int = 2,
) -> list[dict[str, Any]]:
    """:func:`steady_episodes` for every mass, walk and speed (moved to the mass at the same
    Froude number, :func:`speed_at_mass_mps`), in that order, on ``workers`` processes."""
    for walk in walks:
        if walk not in WALKS:
            raise ValueError(f"walk {walk!r} is not allowed; expected one of {', '.join(WALKS)}")
    jobs = [
        (float(mass), walk, speed_at_mass_mps(speed, mass), tuple(int(s) for s in seeds))
        for mass in masses_kg
        for walk in walks
        for speed in speeds_30kg_mps
    ]
    return run_jobs(steady_episodes, jobs, workers)


def envelopes(
    rows: Sequence[Mapping[str, Any]],
) -> dict[tuple[float, str], tuple[float, float] | None]:
    """The slowest and fastest held speed [m/s] by (mass, walk); None if none is held.  The
    held speeds need not be contiguous: the table shows every speed."""
    out: dict[tuple[float, str], tuple[float, float] | None] = {}
    for row in rows:
        key = (float(row["mass_kg"]), str(row["walk"]))
        out.setdefault(key, None)
        if row["held"]:
            low, high = out[key] or (math.inf, -math.inf)
            out[key] = (min(low, row["speed_mps"]), max(high, row["speed_mps"]))
    return out


def markdown(rows: Sequence[Mapping[str, Any]], header: str) -> str:
    """The envelopes, then every (mass, walk, speed) with its falls, distance ratios and
    cost of transport."""
    lines = [header, "", "| mass [kg] | walk | slowest held [m/s] | fastest held [m/s] |"]
    lines.append("|---|---|---|---|")
    for (mass, walk), span in envelopes(rows).items():
        walked = [r["speed_mps"] for r in rows if (r["mass_kg"], r["walk"]) == (mass, walk)]
        if span is None:
            cells = ["none", "none"]
        else:  # a bound of the grid held: the envelope reaches at least that far
            cells = [
                ("<= " if span[0] == min(walked) else "") + f"{span[0]:.2f}",
                (">= " if span[1] == max(walked) else "") + f"{span[1]:.2f}",
            ]
        lines.append(f"| {mass:g} | {walk} | {cells[0]} | {cells[1]} |")
    lines += [
        "",
        "| mass [kg] | walk | speed [m/s] | falls | distance / target (range) | cost of transport "
        "| held |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['mass_kg']:g} | {row['walk']} | {row['speed_mps']:.2f} "
            f"| {row['falls']}/{row['episodes']} "
            f"| {row['distance_ratio_min']:.3f}-{row['distance_ratio_max']:.3f} "
            f"| {row['cost_of_transport']:.3f} | {'yes' if row['held'] else 'no'} |"
        )
    return "\n".join(lines) + "\n"
