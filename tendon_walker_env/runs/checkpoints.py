"""Checkpoints: written atomically, read only when their files match their manifest, and
loaded without unpickling anything.

A checkpoint directory holds ``model.zip`` (SB3's PPO zip, of which only the weights
``policy.pth`` and ``policy.optimizer.pth`` are ever read, as weights only:
:mod:`runs.model`), ``statistics.npz`` (the VecNormalize statistics at the same step, plain
arrays read with ``allow_pickle=False``: :func:`vec_normalize.load_statistics`) and
``checkpoint.json``, its manifest: format version, steps, gradient updates, why it was
written, the observation and action shapes, and the SHA-256 of both files, so statistics that
do not belong to the model are refused on load.  A checkpoint of the old format
(``vecnormalize.pkl``, a pickle) is refused with the command that converts its run
(:data:`CONVERT_COMMAND`, which says it unpickles).

A run's checkpoints are ``checkpoints/step_NNNNNNNNN/``, ``best/`` and ``final/``
(:mod:`runs.layout`); :func:`checkpoint_path` finds one by name or step count.  A checkpoint
is written into a temporary directory and exchanged with the one it replaces
(:mod:`runs.files`): a kill at any moment leaves a complete checkpoint at its place or, for
``best/`` and ``final/``, as its previous copy, which :func:`checkpoint_path` reads.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tendon_walker_env.config.train import TrainConfig
from tendon_walker_env.runs.config_file import load_config
from tendon_walker_env.runs.files import (
    _previous,
    _replace_dir,
    atomic_write_text,
    file_sha256,
    read_json_object,
)
from tendon_walker_env.runs.layout import (
    _TEMP_MARK,
    BEST_DIR,
    CHECKPOINT_FORMAT_VERSION,
    CHECKPOINTS_DIR,
    FINAL_DIR,
    LEGACY_STATISTICS_FILE,
    MANIFEST_FILE,
    MODEL_FILE,
    STATISTICS_FILE,
    RunDirError,
    _shape,
    space_shape,
)
from tendon_walker_env.runs.metadata import _now

CONVERT_COMMAND = "python train/convert_run.py {run_dir} --trust-pickles"
"""The conversion of a run directory of the old (pickle) checkpoint format."""


def legacy_checkpoint_message(checkpoint: Path) -> str:
    """The one line refusing a checkpoint of the old (pickle) format."""
    run = run_of_checkpoint(checkpoint)
    return (
        f"{checkpoint} is a checkpoint of the old format ({LEGACY_STATISTICS_FILE}, a pickle, "
        "which this version never loads); convert the run, if you trust where it came from, "
        f"with: {CONVERT_COMMAND.format(run_dir=shlex.quote(str(run)))}"
    )


def checkpoint_name(steps: int) -> str:
    return f"step_{steps:09d}"


def save_checkpoint(
    dest: Path,
    model: Any,
    statistics: Any,
    *,
    reason: str,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``model`` and its VecNormalize ``statistics`` as the checkpoint ``dest``
    (replacing one there), atomically; return ``dest``.

    ``reason`` says why (``"periodic"``, ``"interrupt"``, ``"best"``, ``"final"``); ``extra``
    goes into the manifest (e.g. the evaluation that made it the best).  A failed write
    (``OSError``, e.g. a full disk) removes the partial copy and leaves the previous ``dest``.
    """
    from tendon_walker_env.runs.vec_normalize import save_statistics

    dest = Path(dest)
    temp = dest.with_name(f"{_TEMP_MARK}{dest.name}.{os.getpid()}")
    shutil.rmtree(temp, ignore_errors=True)
    try:
        temp.mkdir(parents=True)
        model.save(temp / MODEL_FILE)
        save_statistics(statistics, temp / STATISTICS_FILE)
        manifest = {
            "format_version": CHECKPOINT_FORMAT_VERSION,
            "steps": int(model.num_timesteps),
            "n_updates": int(getattr(model, "_n_updates", 0)),
            "reason": reason,
            "written": _now(),
            "observation_shape": list(model.observation_space.shape),
            "action_shape": list(model.action_space.shape),
            "sha256": {name: file_sha256(temp / name) for name in (MODEL_FILE, STATISTICS_FILE)},
            **(extra or {}),
        }
        (temp / MANIFEST_FILE).write_text(json.dumps(manifest, indent=2) + "\n")
        _replace_dir(temp, dest)
    except BaseException:
        shutil.rmtree(temp, ignore_errors=True)
        raise
    return dest


def write_manifest(checkpoint: Path, manifest: Mapping[str, Any]) -> None:
    atomic_write_text(Path(checkpoint) / MANIFEST_FILE, json.dumps(manifest, indent=2) + "\n")


def is_legacy_checkpoint(checkpoint: Path) -> bool:
    """Whether ``checkpoint`` is of the old format (``vecnormalize.pkl``)."""
    checkpoint = Path(checkpoint)
    if (checkpoint / LEGACY_STATISTICS_FILE).exists():
        return True
    try:
        manifest = read_json_object(checkpoint / MANIFEST_FILE)
    except RunDirError:
        return False
    hashes = manifest.get("sha256")
    return manifest.get("format_version") == 1 or (
        isinstance(hashes, dict) and LEGACY_STATISTICS_FILE in hashes
    )


def read_manifest(checkpoint: Path) -> dict[str, Any]:
    """The manifest of a complete checkpoint whose files match it; ``RunDirError`` naming the
    file otherwise (a checkpoint of the old format: :func:`legacy_checkpoint_message`)."""
    checkpoint = Path(checkpoint)
    path = checkpoint / MANIFEST_FILE
    if not checkpoint.is_dir():
        raise RunDirError(f"{checkpoint} is not a complete checkpoint: no such directory")
    if not path.is_file():
        if (checkpoint / LEGACY_STATISTICS_FILE).exists():
            raise RunDirError(legacy_checkpoint_message(checkpoint))
        raise RunDirError(f"{checkpoint} is not a complete checkpoint: {MANIFEST_FILE} is missing")
    manifest = read_json_object(path, "the checkpoint's manifest")
    if is_legacy_checkpoint(checkpoint):
        raise RunDirError(legacy_checkpoint_message(checkpoint))
    version = manifest.get("format_version")
    if version != CHECKPOINT_FORMAT_VERSION:
        raise RunDirError(
            f"{path}: format_version is {version!r}; this version reads {CHECKPOINT_FORMAT_VERSION}"
        )
    hashes = manifest.get("sha256")
    if not isinstance(hashes, dict):
        raise RunDirError(f"{path}: 'sha256' is missing or not an object")
    steps = manifest.get("steps")
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        raise RunDirError(f"{path}: 'steps' is {steps!r}, not a step count")
    updates = manifest.get("n_updates")
    if not isinstance(updates, int) or isinstance(updates, bool) or updates < 0:
        raise RunDirError(f"{path}: 'n_updates' is {updates!r}, not a count")
    for key in ("observation_shape", "action_shape"):
        if not _shape(manifest.get(key)):
            raise RunDirError(f"{path}: {key!r} is {manifest.get(key)!r}, not a list of sizes")
    for name in (MODEL_FILE, STATISTICS_FILE):
        file = checkpoint / name
        if not file.is_file():
            raise RunDirError(f"{file} is missing")
        if file_sha256(file) != hashes.get(name):
            raise RunDirError(
                f"{file} does not match {path} (SHA-256 differs): the file was changed or "
                "belongs to another checkpoint"
            )
    return manifest


@dataclass(frozen=True)
class CheckpointEntry:
    path: Path
    steps: int


def list_checkpoints(run_dir: Path) -> list[CheckpointEntry]:
    """Complete checkpoints of ``checkpoints/`` and ``final/`` (manifest present), by steps."""
    run_dir = Path(run_dir)
    candidates = [*sorted((run_dir / CHECKPOINTS_DIR).glob("step_*")), run_dir / FINAL_DIR]
    entries = []
    for path in candidates:
        manifest = path / MANIFEST_FILE
        if not manifest.is_file():
            continue
        try:
            steps = int(read_json_object(manifest)["steps"])
        except (RunDirError, ValueError, KeyError, TypeError):
            continue
        entries.append(CheckpointEntry(path, steps))
    return sorted(entries, key=lambda e: (e.steps, e.path.name != FINAL_DIR))


def checkpoint_path(run_dir: Path, which: str | int) -> Path:
    """The checkpoint directory of ``which``: ``"best"``, ``"final"``, ``"latest"`` (most
    steps among ``checkpoints/`` and ``final/``) or a step count of ``checkpoints/``.  A
    ``best/`` or ``final/`` whose replacement was cut between its two renames is its previous
    copy (``.old-best.PID``) until the next resume restores it."""
    run_dir = Path(run_dir)
    if which in (BEST_DIR, FINAL_DIR):
        path = run_dir / str(which)
        if not path.exists():
            return _previous(path) or path
        return path
    if which == "latest":
        entries = list_checkpoints(run_dir)
        if not entries:
            raise RunDirError(f"{run_dir} has no complete checkpoint yet")
        return entries[-1].path
    if isinstance(which, int) and not isinstance(which, bool):
        return run_dir / CHECKPOINTS_DIR / checkpoint_name(which)
    raise ValueError(f"checkpoint={which!r} is not allowed; expected best, final, latest or steps")


@dataclass
class LoadedCheckpoint:
    """A checkpoint's model, statistics and manifest, checked to belong together."""

    path: Path
    model: Any
    statistics: Any
    manifest: dict[str, Any]


def load_statistics(path: Path) -> Any:
    """The statistics of a ``statistics.npz`` without an env (``set_venv`` to attach one;
    ``normalize_obs`` works without), as the suite's ``WalkerVecNormalize``; read as data
    (``allow_pickle=False``).  ``RunDirError`` naming the file otherwise."""
    from tendon_walker_env.runs.vec_normalize import StatisticsError
    from tendon_walker_env.runs.vec_normalize import load_statistics as load

    path = Path(path)
    if path.name == LEGACY_STATISTICS_FILE:
        raise RunDirError(legacy_checkpoint_message(path.parent))
    try:
        return load(path)
    except StatisticsError as err:
        raise RunDirError(f"{path} is not checkpoint statistics: {err}") from None
    except OSError as err:
        raise RunDirError(f"{path} cannot be read: {err.strerror or err}") from None


def load_checkpoint(
    checkpoint: Path,
    *,
    env: Any = None,
    device: str = "cpu",
    config: TrainConfig | None = None,
) -> LoadedCheckpoint:
    """Load the checkpoint ``checkpoint`` (a directory), checking that its files match their
    manifest and each other (observation and action shapes, step count).

    Nothing is unpickled: the statistics are arrays, the model is a PPO built from the run's
    ``config`` (default: the ``config.yaml`` of the run the checkpoint belongs to) with the
    statistics' spaces, and ``model.zip``'s weights are read as weights only
    (:mod:`runs.model`).  With ``env`` (a VecEnv), the statistics wrap it, the model is built
    on them and gets the optimizer's state, the step count and the update count, ready to
    continue training; without, the model is for inference and the statistics have
    ``training = False`` and ``norm_reward = False``.  Raises ``RunDirError`` naming the file.
    """
    from tendon_walker_env.runs import model as weights

    checkpoint = Path(checkpoint)
    manifest = read_manifest(checkpoint)
    if config is None:
        config = load_config(run_of_checkpoint(checkpoint))
    statistics = load_statistics(checkpoint / STATISTICS_FILE)
    model_file = checkpoint / MODEL_FILE
    shape = space_shape(statistics.observation_space)
    if list(shape) != manifest["observation_shape"]:
        raise RunDirError(
            f"{checkpoint / STATISTICS_FILE} normalises observations of shape {shape} "
            f"but {checkpoint / MANIFEST_FILE} says {manifest['observation_shape']}"
        )
    if list(space_shape(statistics.action_space)) != manifest["action_shape"]:
        raise RunDirError(
            f"{checkpoint / STATISTICS_FILE} action shape differs from {checkpoint / MANIFEST_FILE}"
        )
    if env is not None:
        try:
            statistics.set_venv(env)
        except (AssertionError, ValueError) as err:
            raise RunDirError(
                f"{checkpoint / STATISTICS_FILE} does not fit this env: {err}"
            ) from None
    else:
        statistics.training, statistics.norm_reward = False, False
    try:
        if env is not None:
            model = weights.make_ppo(config.replace(device=device), statistics)
        else:
            model = weights.inference_ppo(
                config, statistics.observation_space, statistics.action_space, device=device
            )
        weights.load_weights(model, model_file, optimizer=env is not None, device=device)
    except weights.WeightsError as err:
        raise RunDirError(str(err)) from None
    model.num_timesteps = int(manifest["steps"])
    model._n_updates = int(manifest["n_updates"])
    return LoadedCheckpoint(checkpoint, model, statistics, manifest)


def run_of_checkpoint(checkpoint: Path) -> Path:
    """The run directory a checkpoint directory belongs to (``best/``, ``final/``,
    ``checkpoints/step_*`` or a ``.old-`` copy of one)."""
    checkpoint = Path(checkpoint)
    parent = checkpoint.parent
    return parent.parent if parent.name == CHECKPOINTS_DIR else parent
