"""The record of Tune's state that a restore of a sweep must match.

Tune's restore (``Tuner.restore``) unpickles ``tune/tuner.pkl`` (the Tuner, its trainable
and search space), the trials and search algorithm of ``tune/experiment_state-*.json`` and
``tune/basic-variant-state-*.json`` (cloudpickled entries), any ``searcher-state-*.pkl``,
and each trial's ``params.pkl``: files that can run code.  So when ``fit`` returns (or is
interrupted), :func:`record_tune_state` writes ``tune_state.json`` beside ``tune/`` with the
SHA-256 of every file in it, and before Ray touches the experiment, :func:`check_tune_state`
refuses a restore whose files differ from that record (changed, added or removed) or that
has no record (a sweep killed hard).  This ties Ray's files to the last run of this code on
them; it does not make a sweep directory from someone else trustworthy (its author can write
the record too): to rerun one, move its ``tune/`` away, and the trials continue from their
run directories, which load without unpickling.
"""

from __future__ import annotations

import json
from pathlib import Path

from tendon_walker_env.runs import files, layout
from tendon_walker_env.training.sweep_dir import TUNE_DIR, TUNE_STATE_FILE


def _tune_hashes(experiment: Path) -> dict[str, str]:
    return {
        path.relative_to(experiment).as_posix(): files.file_sha256(path)
        for path in sorted(experiment.rglob("*"))
        if path.is_file() and not path.is_symlink()
    }


def record_tune_state(sweep_dir: Path) -> None:
    """Write ``tune_state.json``: the SHA-256 of every file of ``sweep_dir/tune``."""
    experiment = Path(sweep_dir) / TUNE_DIR
    if not experiment.is_dir():
        return
    record = {"format_version": 1, "sha256": _tune_hashes(experiment)}
    files.atomic_write_text(Path(sweep_dir) / TUNE_STATE_FILE, json.dumps(record, indent=2) + "\n")


def check_tune_state(sweep_dir: Path) -> None:
    """``ValueError`` unless every file of ``sweep_dir/tune`` is the one
    :func:`record_tune_state` recorded (Ray unpickles them on restore)."""
    sweep_dir = Path(sweep_dir)
    experiment, path = sweep_dir / TUNE_DIR, sweep_dir / TUNE_STATE_FILE
    advice = (
        f"Ray would unpickle it, so it is not restored; move {experiment} away to rerun the "
        "sweep's unfinished trials from their run directories"
    )
    if any(p.is_symlink() for p in [experiment, *experiment.rglob("*")]):
        raise ValueError(f"{experiment} holds symbolic links; {advice}")
    try:
        record = files.read_json_object(path, "the record of Tune's state")
    except layout.RunDirError as err:
        raise ValueError(f"{err}; {advice}") from None
    recorded = record.get("sha256")
    if not isinstance(recorded, dict):
        raise ValueError(f"{path}: 'sha256' is missing or not an object; {advice}")
    found = _tune_hashes(experiment)
    if found != recorded:
        changed = sorted(k for k in set(found) | set(recorded) if found.get(k) != recorded.get(k))
        shown = ", ".join(changed[:3]) + (", ..." if len(changed) > 3 else "")
        raise ValueError(
            f"{experiment} differs from {path} ({len(changed)} files: {shown}): Tune's state "
            f"was changed after this code's last run of the sweep ended; {advice}"
        )
