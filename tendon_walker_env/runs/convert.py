"""Converting a run directory of the old checkpoint format (``vecnormalize.pkl``, a pickled
``VecNormalize``) to this one (``statistics.npz``, plain arrays).

The conversion UNPICKLES every ``vecnormalize.pkl`` of the run, which runs whatever code the
file carries: convert only a run you trust (``train/convert_run.py RUN_DIR --trust-pickles``
is its command line).  Loaders never do this; they refuse an old checkpoint and name the
command.  Each checkpoint (``best/``, ``final/``, ``checkpoints/step_*``) is checked against
its manifest's hashes first, rewritten into a temporary directory (the same ``model.zip``,
the statistics as ``statistics.npz`` with bit-for-bit the same numbers, its manifest with the
new hashes and format version) and exchanged with the old one atomically.  The number of
gradient updates is read from the model zip's ``data`` entry as JSON (no unpickling).
"""

from __future__ import annotations

import datetime
import json
import os
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from tendon_walker_env.runs import checkpoints, files, layout, locking


def _n_updates(model_file: Path) -> int:
    """``_n_updates`` of an SB3 model zip, from its ``data`` entry read as JSON."""
    try:
        with zipfile.ZipFile(model_file) as archive:
            data = json.loads(archive.read("data").decode("utf-8"))
    except (OSError, KeyError, zipfile.BadZipFile, UnicodeDecodeError, ValueError) as err:
        raise layout.RunDirError(
            f"{model_file}: its data entry is not SB3's JSON ({err})"
        ) from None
    value = data.get("_n_updates", 0) if isinstance(data, dict) else None
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise layout.RunDirError(f"{model_file}: its data entry's _n_updates is {value!r}")
    return value


def legacy_checkpoints(run_dir: Path) -> list[Path]:
    """The checkpoints of ``run_dir`` in the old format."""
    run_dir = Path(run_dir)
    candidates = [run_dir / layout.BEST_DIR, run_dir / layout.FINAL_DIR]
    candidates += sorted((run_dir / layout.CHECKPOINTS_DIR).glob("step_*"))
    return [c for c in candidates if c.is_dir() and checkpoints.is_legacy_checkpoint(c)]


def _same_numbers(a: Any, b: Any) -> bool:
    """Whether two VecNormalize hold bit-for-bit the same statistics and settings."""
    pairs = [
        (a.obs_rms.mean, b.obs_rms.mean),
        (a.obs_rms.var, b.obs_rms.var),
        (a.obs_rms.count, b.obs_rms.count),
        (a.ret_rms.mean, b.ret_rms.mean),
        (a.ret_rms.var, b.ret_rms.var),
        (a.ret_rms.count, b.ret_rms.count),
        (a.observation_space.low, b.observation_space.low),
        (a.observation_space.high, b.observation_space.high),
        (a.action_space.low, b.action_space.low),
        (a.action_space.high, b.action_space.high),
    ]
    same = all(
        np.asarray(x).dtype == np.asarray(y).dtype
        and np.asarray(x).tobytes() == np.asarray(y).tobytes()
        for x, y in pairs
    )
    names = ("clip_obs", "clip_reward", "gamma", "epsilon", "norm_obs", "norm_reward")
    return same and all(getattr(a, n) == getattr(b, n) for n in names)


def convert_checkpoint(checkpoint: Path) -> Path:
    """Convert one old-format checkpoint in place (see the module docstring: it UNPICKLES
    ``vecnormalize.pkl``); return it."""
    from tendon_walker_env.runs.vec_normalize import (
        load_statistics,
        save_statistics,
        unpickle_statistics,
    )

    checkpoint = Path(checkpoint)
    manifest_path = checkpoint / layout.MANIFEST_FILE
    manifest = files.read_json_object(manifest_path, "the checkpoint's manifest")
    hashes = manifest.get("sha256")
    if not isinstance(hashes, dict):
        raise layout.RunDirError(f"{manifest_path}: 'sha256' is missing or not an object")
    for name in (layout.MODEL_FILE, layout.LEGACY_STATISTICS_FILE):
        file = checkpoint / name
        if not file.is_file():
            raise layout.RunDirError(f"{file} is missing")
        if files.file_sha256(file) != hashes.get(name):
            raise layout.RunDirError(
                f"{file} does not match {manifest_path} (SHA-256 differs); not converted"
            )
    steps = manifest.get("steps")
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        raise layout.RunDirError(f"{manifest_path}: 'steps' is {steps!r}, not a step count")
    old = unpickle_statistics(checkpoint / layout.LEGACY_STATISTICS_FILE)
    temp = checkpoint.with_name(f".tmp-{checkpoint.name}.{os.getpid()}")
    shutil.rmtree(temp, ignore_errors=True)
    try:
        temp.mkdir()
        shutil.copy2(checkpoint / layout.MODEL_FILE, temp / layout.MODEL_FILE)
        save_statistics(old, temp / layout.STATISTICS_FILE)
        if not _same_numbers(old, load_statistics(temp / layout.STATISTICS_FILE)):
            raise layout.RunDirError(
                f"{checkpoint}: the converted statistics differ; not converted"
            )
        new = dict(manifest)
        new["format_version"] = layout.CHECKPOINT_FORMAT_VERSION
        new["n_updates"] = _n_updates(checkpoint / layout.MODEL_FILE)
        new["sha256"] = {
            layout.MODEL_FILE: hashes[layout.MODEL_FILE],
            layout.STATISTICS_FILE: files.file_sha256(temp / layout.STATISTICS_FILE),
        }
        new["converted"] = {
            "from": layout.LEGACY_STATISTICS_FILE,
            "from_sha256": hashes[layout.LEGACY_STATISTICS_FILE],
            "at": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        }
        (temp / layout.MANIFEST_FILE).write_text(json.dumps(new, indent=2) + "\n")
        files._replace_dir(temp, checkpoint)
    except BaseException:
        shutil.rmtree(temp, ignore_errors=True)
        raise
    checkpoints.read_manifest(checkpoint)
    return checkpoint


def convert_run(run_dir: Path) -> list[Path]:
    """Convert every old-format checkpoint of ``run_dir`` (UNPICKLING their statistics: a
    trusted run only), holding the run's lock; return the checkpoints converted."""
    run_dir = Path(run_dir)
    layout.check_run_dir(run_dir)
    held = locking.lock(run_dir)
    try:
        return [convert_checkpoint(c) for c in legacy_checkpoints(run_dir)]
    finally:
        held.release()
