"""The search's result: ``best_hyperparams.yml``, the best trial's hyperparameters as an entry
of a hyperparameter file that ``train/ppo.py --hyperparams`` reads: the file's entry at the
task's mass, the searched values over it, and the task's env keywords.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from tendon_walker_env.config.hyperparameters import load_hyperparameters
from tendon_walker_env.config.train import ENV_FLAG_KEYWORDS, MASS_KEYWORD, TrainConfig
from tendon_walker_env.runs import files
from tendon_walker_env.training.sweep_spec import SEARCH_SPACE, SweepSpec
from tendon_walker_env.training.sweep_tables import _best_row


def best_hyperparameters_entry(
    spec: SweepSpec, base: TrainConfig, values: Mapping[str, Any]
) -> dict[str, Any]:
    """The hyperparameter file entry for ``values`` (``section.key`` -> value): the file's
    entry at the task's mass, the searched values over it, and the task's env keywords.  The
    schedule (``total_timesteps``, ...) is the file's, not the sweep's budget."""
    entry = load_hyperparameters(spec.hyperparams, base.env_id, base.mass_kg)
    entry = json.loads(json.dumps(entry))
    for dotted, value in values.items():
        section, key = dotted.split(".")
        entry.setdefault(section, {})[key] = value
    task = dict(entry.get("env_kwargs") or {})
    task.update(spec.env_kwargs)
    if spec.accels_mps2:
        task[ENV_FLAG_KEYWORDS["accel"]] = spec.accels_mps2[0]
    if spec.masses_kg:
        task[MASS_KEYWORD] = spec.masses_kg[0]
    entry["env_kwargs"] = task
    TrainConfig.from_dict(entry, where="best hyperparameters")  # what train/ppo.py will check
    return entry


def _write_best(
    spec: SweepSpec, base: TrainConfig, rows: Sequence[Mapping[str, Any]], path: Path | str
) -> Path | None:
    best = _best_row(spec, rows)
    if best is None:
        return None
    values = {dotted: best[dotted] for dotted in SEARCH_SPACE}
    entry = best_hyperparameters_entry(spec, base, values)
    header = (
        f"# Best of a {spec.trials}-trial search (train/sweep.py --search) by the periodic\n"
        f"# evaluation's {spec.metric}: trial {best['trial']}, {best[f'best_{spec.metric}']:.4g} "
        f"after {best['steps']:,} steps.\n"
        f"# Searched: {', '.join(SEARCH_SPACE)}; the rest is {Path(spec.hyperparams).stem}'s.\n"
        "# Train with it: python train/ppo.py --hyperparams THIS_FILE\n"
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = header + yaml.safe_dump({base.env_id: entry}, sort_keys=False)
    files.atomic_write_text(path, text)
    return path
