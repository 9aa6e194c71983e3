"""The sweep directory: where a sweep keeps its trials, Tune's experiment and its tables, and
whether a directory holds the sweep to resume or can take a new one.

::

    SWEEP_DIR/sweep.json     the sweep's specification; rerunning with the same one resumes
             runs/<trial>/   one run directory per trial (grid:
                             [<variant>_]accel<a>_mass<m>kg_seed<s>;
                             search: search_<Tune trial id>)
             tune/           Tune's experiment: its state, each trial's results, checkpoints
             tune_state.json the SHA-256 of every file of tune/ when this code ended
                             the sweep (a restore is refused unless they match:
                             :mod:`.sweep_tune_state`)
             sweep.csv       one row per trial: configuration, final and best evaluation,
                             wall time, sessions, status, error (:mod:`.sweep_tables`)
             sweep.md        the same as a table, and the best trial
             best_hyperparams.yml   (search) the best trial's hyperparameters, a file
                             ``train/ppo.py --hyperparams`` reads (:mod:`.sweep_best`)
"""

from __future__ import annotations

import json
from pathlib import Path

from tendon_walker_env.runs import files, layout
from tendon_walker_env.training.sweep_spec import SweepSpec, trial_variant

SWEEP_FILE, CSV_FILE, MD_FILE = "sweep.json", "sweep.csv", "sweep.md"
BEST_HYPERPARAMS_FILE = "best_hyperparams.yml"
RUNS_DIR, TUNE_DIR = "runs", "tune"
TUNE_STATE_FILE = "tune_state.json"
"""Beside ``tune/``: the SHA-256 of each of its files when this code ended the sweep."""


def check_sweep_dir(sweep_dir: Path, spec: SweepSpec) -> bool:
    """Whether ``sweep_dir`` holds ``spec`` already (resume) or can take it (False);
    ``ValueError`` for another sweep or a directory that is not a sweep's.  Writes nothing."""
    path = sweep_dir / SWEEP_FILE
    if path.is_file():
        try:
            stored = SweepSpec.from_dict(json.loads(path.read_text()))
        except (OSError, ValueError, TypeError) as err:
            raise ValueError(f"{path} is not a sweep specification: {err}") from None
        mine, theirs = spec.to_dict(), stored.to_dict()
        differ = sorted(key for key in mine if mine[key] != theirs[key])
        if differ:
            detail = "; ".join(f"{k}: {theirs[k]!r} there, {mine[k]!r} now" for k in differ)
            raise ValueError(
                f"{sweep_dir} holds another sweep ({detail}); rerun its own command to resume "
                "it, or choose another --out"
            )
        return True
    if sweep_dir.exists() and (not sweep_dir.is_dir() or any(sweep_dir.iterdir())):
        raise ValueError(f"--out {sweep_dir} exists and is not a sweep directory (no {SWEEP_FILE})")
    return False


def prepare_sweep_dir(sweep_dir: Path, spec: SweepSpec) -> bool:
    """Create ``sweep_dir`` for ``spec`` or check that it holds the same sweep; return whether
    it already did (resume).  ``ValueError`` for another sweep or a directory that is not a
    sweep's, before anything is written."""
    if check_sweep_dir(sweep_dir, spec):
        return True
    sweep_dir.mkdir(parents=True, exist_ok=True)
    files.atomic_write_text(sweep_dir / SWEEP_FILE, json.dumps(spec.to_dict(), indent=2) + "\n")
    return False


def finished_trials(sweep_dir: Path | str) -> tuple[list[tuple[str, str, Path]], list[str]]:
    """The finished trials of the sweep in ``sweep_dir`` (a ``final/`` checkpoint in their run
    directory) as (name, variant, run directory), in name order, and the names of the others
    (still running, failed or never started).  The variant is ``""`` in a sweep without
    variants.  Raises ``ValueError`` if ``sweep_dir`` holds no sweep specification."""
    sweep_dir = Path(sweep_dir)
    try:
        spec = SweepSpec.from_dict(json.loads((sweep_dir / SWEEP_FILE).read_text()))
    except (OSError, ValueError, TypeError) as err:
        raise ValueError(f"{sweep_dir}: not a sweep directory ({SWEEP_FILE}: {err})") from None
    finished, other = [], []
    for run in sorted((sweep_dir / RUNS_DIR).glob("*")):
        if (run / layout.FINAL_DIR).is_dir():
            finished.append((run.name, trial_variant(spec, run.name), run))
        else:
            other.append(run.name)
    return finished, other
