"""``sweep.csv`` and ``sweep.md``: one row per trial of Tune's result grid, read from the
trial's run directory (its configuration, final, best and nominal evaluation of
:data:`CSV_METRICS`, steps, sessions, wall time, node, status and error), and the same as a
markdown table that names the best finished trial by the sweep's metric.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tendon_walker_env.config.goals import METRIC_GOALS
from tendon_walker_env.config.train import ENV_FLAG_KEYWORDS, TrainConfig
from tendon_walker_env.runs import checkpoints, files, layout, metadata, results
from tendon_walker_env.training.sweep_dir import CSV_FILE, MD_FILE, RUNS_DIR
from tendon_walker_env.training.sweep_spec import (
    SEARCH_SPACE,
    SweepSpec,
    sampled_values,
    trial_config,
    trial_variant,
)
from tendon_walker_env.training.sweep_trial import report_metrics

CSV_METRICS = (
    "return",
    "fell",
    "cost_of_transport",
    "recovery_ratio",
    "tracking_rms_rad",
    "speed_error_rms_mps",
)
"""Evaluation metrics in ``sweep.csv``: ``final_*`` (last evaluation), ``best_*`` (the run's
``best/``), ``nominal_*`` (the nominal controller on the same seeds)."""


def sweep_rows(
    spec: SweepSpec, grid: Any, configs: Mapping[str, TrainConfig], sweep_dir: Path
) -> list[dict[str, Any]]:
    """One ``sweep.csv`` row per trial of Tune's result grid, read from its run directory."""
    data = {name: config.to_dict() for name, config in configs.items()}
    rows = []
    for result in grid:
        name = Path(result.path).name
        run = sweep_dir / RUNS_DIR / name
        params = result.config or {}
        row: dict[str, Any] = {"trial": name}
        if spec.mode == "grid":
            config = configs[name]
            if spec.variants:
                row["variant"] = trial_variant(spec, name)
            row["accel_mps2"] = config.env_kwargs[ENV_FLAG_KEYWORDS["accel"]]
            row["mass_kg"] = config.mass_kg
            row["seed"] = config.seed
        else:
            row.update(sampled_values(params))
            config = trial_config(params, data)
        row.update(_run_columns(run, config))
        row["wall_time_s"] = round(float(result.metrics.get("time_total_s", math.nan)), 1)
        row["node_ip"] = result.metrics.get("node_ip", "")
        row["run_dir"] = str(run.relative_to(sweep_dir))
        error = result.error
        if error is not None:
            row["status"] = "error"
        elif row["steps"] >= config.total_timesteps:
            row["status"] = "finished"
        elif result.metrics and spec.mode == "search":
            row["status"] = "stopped early"
        else:
            row["status"] = "unfinished"
        row["error"] = "" if error is None else _one_line(error)
        rows.append(row)
    return sorted(rows, key=lambda row: row["trial"])


def _run_columns(run: Path, config: TrainConfig | None) -> dict[str, Any]:
    """Steps, sessions, final/best/nominal metrics of a run directory (empty if absent)."""
    columns: dict[str, Any] = {"steps": 0, "sessions": 0}
    for prefix in ("final", "best", "nominal"):
        columns.update({f"{prefix}_{m}": math.nan for m in CSV_METRICS})
    columns["best_steps"] = 0
    if not layout.is_run_dir(run):
        return columns
    columns["sessions"] = len(metadata.load_metadata(run).get("sessions", []))
    entries = checkpoints.list_checkpoints(run)
    columns["steps"] = entries[-1].steps if entries else 0
    evaluations = results.read_evaluations(run)
    if evaluations:
        last = report_metrics(evaluations[-1])
        for m in CSV_METRICS:
            columns[f"final_{m}"] = last.get(f"policy_{m}", math.nan)
            columns[f"nominal_{m}"] = last.get(f"nominal_{m}", math.nan)
    try:
        best = checkpoints.read_manifest(run / layout.BEST_DIR)
    except layout.RunDirError:
        return columns
    evaluation = best.get("evaluation", {})
    columns["best_steps"] = int(best["steps"])
    for m in CSV_METRICS:
        value = evaluation.get("policy", {}).get(m)
        columns[f"best_{m}"] = math.nan if value is None else float(value)
    return columns


def _one_line(error: BaseException) -> str:
    lines = [line.strip() for line in str(error).strip().splitlines() if line.strip()]
    text = f"{type(error).__name__}: {lines[-1] if lines else ''}"
    return text[:300]


def write_tables(sweep_dir: Path, spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> None:
    """``sweep.csv`` and ``sweep.md`` of ``rows``."""
    columns = list(dict.fromkeys(key for row in rows for key in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    files.atomic_write_text(sweep_dir / CSV_FILE, buffer.getvalue())
    files.atomic_write_text(sweep_dir / MD_FILE, sweep_markdown(spec, rows))


def sweep_markdown(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> str:
    """``sweep.md``: the trials as a table, then the best finished trial by the metric."""
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    status = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    lines = [
        f"# Sweep ({spec.mode}): {len(rows)} trials, {status}",
        "",
        f"Ranked by the periodic evaluation's `{spec.metric}` "
        f"({METRIC_GOALS[spec.metric]}); final = last evaluation, best = the run's `best/`; "
        "evaluations on the same seeds as the nominal controller.",
        "",
    ]
    keys = ["accel_mps2", "mass_kg", "seed"] if spec.mode == "grid" else list(SEARCH_SPACE)
    if spec.variants:
        keys.insert(0, "variant")
    head = ["trial", *keys, "status", "steps", "sessions", "wall_time_s"]
    head += [f"final_{m}" for m in CSV_METRICS] + [f"best_{spec.metric}", "nominal_return"]
    lines.append(
        "| " + " | ".join(h.replace("policy_kwargs.", "").replace("ppo.", "") for h in head) + " |"
    )
    lines.append("|" + "---|" * len(head))
    for row in rows:
        lines.append("| " + " | ".join(_cell(row.get(h, "")) for h in head) + " |")
    errors = [row for row in rows if row["error"]]
    if errors:
        lines += ["", "Errors:", ""]
        lines += [f"- `{row['trial']}`: {row['error']}" for row in errors]
    best = _best_row(spec, rows)
    if best is not None:
        lines += [
            "",
            f"Best finished trial by `{spec.metric}`: `{best['trial']}` "
            f"({best[f'best_{spec.metric}']:.4g}; run directory `{best['run_dir']}`).",
        ]
    return "\n".join(lines) + "\n"


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def _best_row(spec: SweepSpec, rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    key = f"best_{spec.metric}"
    sign = 1.0 if METRIC_GOALS[spec.metric] == "max" else -1.0
    done = [r for r in rows if r["status"] in ("finished", "stopped early")]
    done = [r for r in done if isinstance(r[key], float) and math.isfinite(r[key])]
    # A finished trial ran the whole budget; an early-stopped one's score is from fewer steps.
    return max(done, key=lambda r: (r["status"] == "finished", sign * r[key]), default=None)
