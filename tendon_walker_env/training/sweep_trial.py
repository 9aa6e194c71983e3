"""One trial of a sweep: Tune's trainable (:func:`run_trial`).

Every trial is one call of :func:`tendon_walker_env.training.trainer.train`, the function
``train/ppo.py`` calls, with the trial's complete :class:`TrainConfig`, resolved by the
driver and passed with ``tune.with_parameters`` (a restored trial runs in another worker,
whose environment is not the driver's; Tune's ``param_space`` holds only the trial's name or
sampled values).  It leaves a normal run directory, which evaluation and export read unchanged.
Each periodic evaluation is reported to Tune (:func:`report_metrics`: ``steps`` and the
``policy_*`` / ``nominal_*`` means of ``evaluations.csv``) with a copy of the run's
checkpoint written at that step; the last report carries ``final/``.

The run directory, not Tune's copy, is the trial's state: a retried or resumed trial calls
``train(..., resume=True)``, which continues from the run's latest complete checkpoint (or
returns a finished run as it is), so repeating a trial from any report is safe.  Trials
evaluate and checkpoint at the same period (``eval_every_steps``), so every report but the
first (step 0) has a checkpoint.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tendon_walker_env.runs import layout, results
from tendon_walker_env.training.sweep_dir import RUNS_DIR
from tendon_walker_env.training.sweep_spec import trial_config, trial_name


def report_metrics(row: Mapping[str, Any]) -> dict[str, Any]:
    """What a trial reports for one evaluation: ``steps`` and the ``policy_*`` and
    ``nominal_*`` means, as in a row of ``evaluations.csv`` (``row``)."""
    metrics: dict[str, Any] = {"steps": int(row["steps"])}
    for key, value in row.items():
        if key.startswith(("policy_", "nominal_")):
            metrics[key] = float(value) if value not in (None, "") else math.nan
    return metrics


def _evaluation_row(evaluation: Any) -> dict[str, Any]:
    row: dict[str, Any] = {"steps": evaluation.steps}
    row.update({f"policy_{k}": v for k, v in evaluation.policy.items()})
    row.update({f"nominal_{k}": v for k, v in evaluation.nominal.items()})
    return row


def run_trial(
    params: dict[str, Any], *, configs: Mapping[str, Mapping[str, Any]], sweep_dir: str
) -> None:
    """Tune's trainable: train one trial into its run directory, reporting each evaluation.

    ``params`` is the trial's entry of :func:`sweep_spec.param_space`; ``configs`` and ``sweep_dir``
    come through ``tune.with_parameters`` (nothing is read from the worker's environment,
    which on a cluster or after a restore is not the driver's).  The final evaluation is
    reported after ``final/`` is written, with it as the checkpoint; a run that a previous
    attempt finished is reported from its ``evaluations.csv`` without training.
    """
    import ray
    from ray import tune

    from tendon_walker_env.training.trainer import train

    context = tune.get_context()
    name = trial_name(params, context.get_trial_id())
    config = trial_config(params, configs)
    run = Path(sweep_dir) / RUNS_DIR / name
    where = {"node_id": ray.get_runtime_context().get_node_id(), "pid": os.getpid()}
    deferred: list[dict[str, Any]] = []

    def on_evaluation(evaluation: Any, checkpoint: Path | None) -> None:
        row = _evaluation_row(evaluation)
        if evaluation.steps >= config.total_timesteps:
            deferred.append(row)  # reported below, with final/
            return
        tune.report(
            {**report_metrics(row), **where},
            checkpoint=None if checkpoint is None else tune.Checkpoint.from_directory(checkpoint),
        )

    summary = train(config, run, resume=True, verbose=0, on_evaluation=on_evaluation)
    if summary.status != "finished":
        raise RuntimeError(f"trial {name}: training stopped early ({summary.status})")
    rows = deferred or results.read_evaluations(run)[-1:]
    if not rows:
        raise RuntimeError(f"trial {name}: {run / layout.EVALUATIONS_FILE} has no evaluation")
    tune.report(
        {**report_metrics(rows[-1]), **where},
        checkpoint=tune.Checkpoint.from_directory(run / layout.FINAL_DIR),
    )
