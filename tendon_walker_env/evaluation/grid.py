"""The task grid: a run's policy against its nominal controller on every command pattern of
a walker's speed envelope, cell by cell (``train/heldout.py RUN --grid``).

A cell is one command pattern (:func:`grid_cells`), walked on the same held-out seeds by
the policy and by the nominal controller alone (``evaluator.evaluate_run``):

- alternating ramps at 0.3, 0.5, 0.7 and 1.0 m/s^2 between the envelope's slowest and
  fastest speeds;
- the ``levels`` and the ``random`` profiles at the envelope's largest acceleration;
- steady walking at the envelope's slowest, middle and fastest speeds.

Every cell walks the unperturbed robot (``robustness.NOMINAL_PLANT``: no randomisation,
pushes or other perturbations, the default latency and noise), whatever the run trained on:
the grid judges the command, the robustness curves the plant.

:func:`judge` holds each cell to :data:`CRITERIA`: no fall; a cost of transport at most
:data:`COST_RATIO_MAX` of the nominal's; both recovery ratios and the speed error no worse
than the nominal's (means over the seeds); every seed's distance within
:data:`DISTANCE_TOLERANCE` of the target's travel.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium

from tendon_walker_env.evaluation.evaluator import Evaluation, evaluate_run
from tendon_walker_env.evaluation.pool import run_jobs
from tendon_walker_env.evaluation.robustness import NOMINAL_PLANT
from tendon_walker_env.runs.config_file import load_config

ALTERNATING_ACCELS_MPS2 = (0.3, 0.5, 0.7, 1.0)
"""The alternating cells' ramp accelerations [m/s^2]."""
COST_RATIO_MAX = 0.6
"""Largest cost of transport of the policy over the nominal's that a cell passes [-]."""
DISTANCE_TOLERANCE = 0.05
"""Largest |distance / target's travel - 1| on any seed that a cell passes [-]."""
CRITERIA = (
    "no fall",
    f"cost of transport <= {COST_RATIO_MAX}x nominal",
    "recovery ratio >= nominal",
    "Cavagna's recovery ratio >= nominal",
    "speed error <= nominal",
    f"distance within {DISTANCE_TOLERANCE:.0%} of the target's",
)
"""What a cell is judged on, in the order :func:`judge` reports misses."""


@dataclass(frozen=True)
class Envelope:
    """The speeds and the largest acceleration the grid's cells span."""

    speed_min_mps: float
    speed_max_mps: float
    accel_max_mps2: float

    def __post_init__(self) -> None:
        if not 0.0 < self.speed_min_mps < self.speed_max_mps:
            raise ValueError(
                f"the grid's speeds {self.speed_min_mps!r} to {self.speed_max_mps!r} m/s are not "
                "allowed; expected 0 < slowest < fastest"
            )
        if not 0.0 < self.accel_max_mps2 <= 1.2:
            raise ValueError(
                f"the grid's acceleration {self.accel_max_mps2!r} m/s^2 is not allowed; "
                "expected one in (0, 1.2]"
            )


@dataclass(frozen=True)
class Cell:
    """One command pattern: its name and the env keywords that make it."""

    name: str
    env_kwargs: Mapping[str, Any]


def run_task_bounds(run_dir: Path | str) -> tuple[float, float, float]:
    """``run_dir``'s task's slowest and fastest target speeds [m/s] and its largest
    acceleration [m/s^2], resolved for its walker (a run without ``command_profiles`` has
    its profile's bounds and acceleration)."""
    config = load_config(Path(run_dir))
    env = gymnasium.make(config.env_id, **config.env_kwargs)
    try:
        gait = env.unwrapped.command.envelope  # type: ignore[attr-defined]
        return gait.speed_min_mps, gait.speed_max_mps, abs(gait.accel_mps2)
    finally:
        env.close()


def run_envelope(run_dir: Path | str) -> Envelope:
    """The envelope of ``run_dir``'s task (:func:`run_task_bounds`)."""
    return Envelope(*run_task_bounds(run_dir))


def grid_cells(envelope: Envelope) -> tuple[Cell, ...]:
    """The grid's cells over ``envelope``, in table order."""
    low, high = envelope.speed_min_mps, envelope.speed_max_mps
    bounds = {
        **NOMINAL_PLANT,
        "speed_min_mps": low,
        "speed_max_mps": high,
        "command_profiles": (),
    }
    cells = [
        Cell(
            f"alternating {a:g} m/s^2",
            {**bounds, "speed_profile": "alternating", "speed_mps": low, "accel_mps2": a},
        )
        for a in ALTERNATING_ACCELS_MPS2
    ]
    top = envelope.accel_max_mps2
    for profile in ("levels", "random"):
        cells.append(
            Cell(
                f"{profile} {top:g} m/s^2",
                {**bounds, "speed_profile": profile, "speed_mps": low, "accel_mps2": top},
            )
        )
    for label, speed in (("slow", low), ("middle", 0.5 * (low + high)), ("fast", high)):
        cells.append(
            Cell(
                f"steady {speed:.2f} m/s ({label})",
                {**bounds, "speed_profile": "single", "speed_mps": speed, "accel_mps2": 0.0},
            )
        )
    return tuple(cells)


def evaluate_grid(
    run_dir: Path | str,
    checkpoint: str | int,
    seeds: Sequence[int],
    envelope: Envelope | None = None,
    workers: int = 2,
) -> tuple[tuple[Cell, ...], list[Evaluation]]:
    """Every cell of the grid over ``envelope`` (default: the run's own,
    :func:`run_envelope`): the policy of ``checkpoint`` and the nominal on ``seeds``,
    cells spread over ``workers`` processes."""
    cells = grid_cells(run_envelope(run_dir) if envelope is None else envelope)
    jobs = [(run_dir, checkpoint, tuple(seeds), dict(cell.env_kwargs)) for cell in cells]
    return cells, run_jobs(evaluate_run, jobs, workers)


def judge(evaluation: Evaluation) -> list[str]:
    """The :data:`CRITERIA` that ``evaluation``'s cell misses (empty: it passes).  A metric
    the nominal has no value of (NaN) is not compared; one only the policy lacks misses."""
    p, n = evaluation.policy, evaluation.nominal
    missed = []
    if any(e["fell"] for e in evaluation.policy_episodes):
        missed.append(CRITERIA[0])

    def worse(metric: str, limit: float, higher_is_better: bool) -> bool:
        if math.isnan(n[metric]):
            return False
        if math.isnan(p[metric]):
            return True
        return p[metric] < limit if higher_is_better else p[metric] > limit

    if worse("cost_of_transport", COST_RATIO_MAX * n["cost_of_transport"], False):
        missed.append(CRITERIA[1])
    if worse("recovery_ratio", n["recovery_ratio"], True):
        missed.append(CRITERIA[2])
    if worse("recovery_ratio_cavagna", n["recovery_ratio_cavagna"], True):
        missed.append(CRITERIA[3])
    if worse("speed_error_rms_mps", n["speed_error_rms_mps"], False):
        missed.append(CRITERIA[4])
    ratios = [e["distance_ratio"] for e in evaluation.policy_episodes]
    if not all(abs(r - 1.0) <= DISTANCE_TOLERANCE for r in ratios):
        missed.append(CRITERIA[5])
    return missed


COLUMNS = (
    ("fell", "falls"),
    ("cost_of_transport", "cost of transport"),
    ("recovery_ratio", "recovery ratio"),
    ("recovery_ratio_cavagna", "Cavagna's ratio"),
    ("speed_error_rms_mps", "speed error RMS [m/s]"),
    ("distance_ratio", "distance / target"),
)
"""The table's metrics: key and header; each cell shows the policy's / the nominal's."""


def _number(value: float) -> str:
    return f"{value:.3g}" if math.isfinite(value) else "n/a"


def grid_table(cells: Sequence[Cell], evaluations: Sequence[Evaluation], envelope: Envelope) -> str:
    """The grid as a markdown table: per cell, each metric's policy / nominal mean over the
    seeds (falls as counts, the distance with its range over the seeds), the cost ratio
    and what the cell misses."""
    first = evaluations[0]
    lines = [
        f"Task grid over {envelope.speed_min_mps:.2f}-{envelope.speed_max_mps:.2f} m/s (up to "
        f"{envelope.accel_max_mps2:g} m/s^2): {len(first.seeds)} held-out seeds "
        f"({first.seeds[0]}...) per cell, checkpoint at {first.steps:,} steps; policy / "
        "nominal, means over the seeds.",
        "",
        "| cell | " + " | ".join(header for _, header in COLUMNS) + " | CoT ratio | verdict |",
        "|---|" + "---|" * (len(COLUMNS) + 2),
    ]
    passed = 0
    for cell, evaluation in zip(cells, evaluations, strict=True):
        texts = []
        for key, _ in COLUMNS:
            if key == "fell":
                falls = [
                    sum(bool(e["fell"]) for e in episodes)
                    for episodes in (evaluation.policy_episodes, evaluation.nominal_episodes)
                ]
                texts.append(f"{falls[0]} / {falls[1]}")
                continue
            text = f"{_number(evaluation.policy[key])} / {_number(evaluation.nominal[key])}"
            if key == "distance_ratio":
                ratios = [e[key] for e in evaluation.policy_episodes]
                text += f" ({_number(min(ratios))}-{_number(max(ratios))})"
            texts.append(text)
        nominal_cost = evaluation.nominal["cost_of_transport"]
        ratio = evaluation.policy["cost_of_transport"] / nominal_cost if nominal_cost else math.nan
        missed = judge(evaluation)
        passed += not missed
        verdict = "pass" if not missed else "misses: " + "; ".join(missed)
        lines.append(f"| {cell.name} | " + " | ".join(texts) + f" | {_number(ratio)} | {verdict} |")
    lines += ["", f"{passed} of {len(cells)} cells pass every criterion ({', '.join(CRITERIA)})."]
    return "\n".join(lines) + "\n"


def write_grid(
    out: Path, cells: Sequence[Cell], evaluations: Sequence[Evaluation], envelope: Envelope
) -> None:
    """``out/grid.md`` (:func:`grid_table`) and ``out/grid.csv``: one row per cell,
    controller and seed, with the cell's profile, initial speed and acceleration."""
    (out / "grid.md").write_text(grid_table(cells, evaluations, envelope))
    keys = [*(key for key, _ in COLUMNS), "tracking_rms_rad"]
    with open(out / "grid.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            ["cell", "speed_profile", "speed_mps", "accel_mps2", "controller", "seed", *keys]
        )
        for cell, evaluation in zip(cells, evaluations, strict=True):
            kw = cell.env_kwargs
            head = [cell.name, kw["speed_profile"], kw["speed_mps"], kw["accel_mps2"]]
            for name, episodes in (
                ("policy", evaluation.policy_episodes),
                ("nominal", evaluation.nominal_episodes),
            ):
                for seed, episode in zip(evaluation.seeds, episodes, strict=True):
                    writer.writerow([*head, name, seed, *(episode[k] for k in keys)])
