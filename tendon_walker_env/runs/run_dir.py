"""The run directory: everything a training run leaves, and all that evaluation and export read.

Layout (names are the constants below)::

    RUN_DIR/
      config.yaml        the resolved TrainConfig: every hyperparameter and every env keyword
      metadata.json      format version, env id, observation and action layout (the slices of
                         observation_structure, actuator names), env step [s], git commit,
                         package versions, Python, platform, and one entry per session
      command.txt        one line per session: start time, start step, the command
      tb/                TensorBoard event files of all sessions (one run, one step axis)
      evaluations.csv    one row per periodic evaluation: steps, policy_* and nominal_* means
      summary.json       the last session's summary (status, steps, wall time, fps, best)
      checkpoints/
        step_000102400/  a checkpoint (below), every checkpoint_every_steps and at Ctrl-C
      best/              the checkpoint with the best periodic evaluation (its evaluation inside)
      final/             the checkpoint at the end of the run

A checkpoint directory holds ``model.zip`` (SB3 PPO), ``vecnormalize.pkl`` (the VecNormalize
statistics at the same step) and ``checkpoint.json``, its manifest: steps, why it was written,
the observation and action shapes, and the SHA-256 of both files, so statistics that do not
belong to the model are refused on load.  A checkpoint is written into a temporary directory
and renamed into place (replacing an older one with SIGINT and SIGTERM held back for the two
renames), and every text file is written to a temporary file and renamed: an interrupted
process, even by a second Ctrl-C, leaves the previous state, never a half-written file.
"""

from __future__ import annotations

import contextlib
import datetime
import hashlib
import json
import os
import pickle
import platform
import shlex
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from tendon_walker_env.config.train import TrainConfig

if TYPE_CHECKING:
    from gymnasium import spaces

FORMAT_VERSION = 1
"""Version of this layout, in ``metadata.json`` and every manifest."""

CONFIG_FILE = "config.yaml"
METADATA_FILE = "metadata.json"
COMMAND_FILE = "command.txt"
TB_DIR = "tb"
EVALUATIONS_FILE = "evaluations.csv"
SUMMARY_FILE = "summary.json"
CHECKPOINTS_DIR = "checkpoints"
BEST_DIR = "best"
FINAL_DIR = "final"
MODEL_FILE = "model.zip"
STATISTICS_FILE = "vecnormalize.pkl"
MANIFEST_FILE = "checkpoint.json"

CORE_PACKAGES = ("tendon_walker_env", "stable-baselines3", "torch", "gymnasium", "mujoco", "numpy")
"""Packages a policy's numbers depend on: every record of versions starts with them."""
PACKAGES = (*CORE_PACKAGES, "tensorboard", "pyyaml")
"""Packages whose versions ``metadata.json`` records."""

_TEMP_MARK = ".tmp-"
_OLD_MARK = ".old-"


class RunDirError(ValueError):
    """A run directory or checkpoint that is missing, incomplete, corrupt or mismatched; the
    message names the file."""


def space_shape(space: spaces.Space[Any]) -> tuple[int, ...]:
    """The shape of a gymnasium space (a policy's or an env's observation or action space);
    ``TypeError`` for a space without one (gymnasium types ``Space.shape`` as optional)."""
    shape = space.shape
    if shape is None:
        raise TypeError(f"{space!r} has no shape")
    return tuple(shape)


# --------------------------------------------------------------------------- atomic writes
@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM wait (the OS keeps them pending) until the block is done."""
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory and a rename."""
    path = Path(path)
    temp = path.with_name(f"{_TEMP_MARK}{path.name}.{os.getpid()}")
    temp.write_text(text)
    os.replace(temp, path)


def _replace_dir(temp: Path, dest: Path) -> None:
    """Move the finished directory ``temp`` to ``dest``, replacing an existing ``dest``."""
    old = dest.with_name(f"{_OLD_MARK}{dest.name}.{os.getpid()}")
    with _signals_held():
        if dest.exists():
            os.replace(dest, old)
        os.replace(temp, dest)
    shutil.rmtree(old, ignore_errors=True)


def remove_leftovers(run_dir: Path) -> None:
    """Delete temporary files and directories an interrupted process left in ``run_dir``."""
    for folder in (run_dir, run_dir / CHECKPOINTS_DIR):
        if not folder.is_dir():
            continue
        for entry in folder.iterdir():
            if entry.name.startswith((_TEMP_MARK, _OLD_MARK)):
                if entry.is_dir():
                    shutil.rmtree(entry, ignore_errors=True)
                else:
                    entry.unlink(missing_ok=True)


def file_sha256(path: Path) -> str:
    """The SHA-256 of the file ``path``, hex (read in 1 MiB blocks)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# --------------------------------------------------------------------------- run directory
def is_run_dir(path: Path) -> bool:
    """Whether ``path`` holds a run (its config and metadata)."""
    path = Path(path)
    return (path / CONFIG_FILE).is_file() and (path / METADATA_FILE).is_file()


def create(
    run_dir: Path, config: TrainConfig, env_layout: Mapping[str, Any], *, overwrite: bool
) -> None:
    """Make ``run_dir`` a new run of ``config`` (config, metadata; no session yet).

    ``env_layout`` is :func:`env_layout` of the task.  An existing ``run_dir`` is refused
    (``RunDirError``) unless ``overwrite`` and it is a run directory or empty, so that no
    other directory is ever deleted.
    """
    run_dir = Path(run_dir)
    if run_dir.exists():
        if not overwrite:
            raise RunDirError(
                f"run directory {run_dir} exists; resume it with --resume {run_dir}, choose "
                "another --run-dir, or pass --overwrite to replace it"
            )
        if not run_dir.is_dir() or (any(run_dir.iterdir()) and not is_run_dir(run_dir)):
            raise RunDirError(
                f"--overwrite refuses to replace {run_dir}: it is not a run directory "
                f"(no {CONFIG_FILE} and {METADATA_FILE})"
            )
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)
    atomic_write_text(run_dir / CONFIG_FILE, dump_config(config))
    info = {
        "format_version": FORMAT_VERSION,
        "created": _now(),
        "env_id": config.env_id,
        "env": dict(env_layout),
        "git": git_state(),
        "packages": package_versions(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "sessions": [],
    }
    write_metadata(run_dir, info)


def dump_config(config: TrainConfig) -> str:
    """``config.yaml``'s text."""
    header = "# Resolved training configuration: every hyperparameter and env keyword.\n"
    return header + yaml.safe_dump(config.to_dict(), sort_keys=False)


def load_config(run_dir: Path) -> TrainConfig:
    """The run's :class:`TrainConfig`; ``RunDirError`` naming the file if absent or invalid."""
    path = Path(run_dir) / CONFIG_FILE
    if not is_run_dir(run_dir):
        raise RunDirError(
            f"{run_dir} is not a run directory (it lacks {CONFIG_FILE} or {METADATA_FILE})"
        )
    try:
        data = yaml.safe_load(path.read_text())
        return TrainConfig.from_dict(data, where=str(path))
    except (yaml.YAMLError, ValueError) as err:
        raise RunDirError(f"{path} is not a valid training configuration: {err}") from None


def load_metadata(run_dir: Path) -> dict[str, Any]:
    path = Path(run_dir) / METADATA_FILE
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise RunDirError(f"{path} cannot be read: {err}") from None


def write_metadata(run_dir: Path, info: Mapping[str, Any]) -> None:
    atomic_write_text(Path(run_dir) / METADATA_FILE, json.dumps(info, indent=2) + "\n")


def record_session(run_dir: Path, command: Sequence[str] | None, start_step: int) -> None:
    """Append this session (time, start step, command, git commit) to the metadata and to
    ``command.txt``.  ``command`` None means a call from Python (e.g. a Tune trial)."""
    run_dir = Path(run_dir)
    text = "(train() called from Python)" if command is None else shlex.join(command)
    started = _now()
    info = load_metadata(run_dir)
    info["sessions"].append(
        {"started": started, "start_step": start_step, "command": text, "git": git_state()}
    )
    write_metadata(run_dir, info)
    path = run_dir / COMMAND_FILE
    previous = path.read_text() if path.exists() else ""
    atomic_write_text(path, previous + f"{started} step {start_step}: {text}\n")


def env_layout(env: Any) -> dict[str, Any]:
    """What a checkpoint's user must know of the env it was trained on: the observation and
    action shapes and layout, the env step [s], and the settings of the nominal walk the
    residual corrects (``env.nominal_settings()``)."""
    inner = env.unwrapped
    return {
        "observation_shape": list(env.observation_space.shape),
        "action_shape": list(env.action_space.shape),
        "observation_structure": {
            name: [block.start, block.stop] for name, block in inner.observation_structure.items()
        },
        "actuator_names": list(inner.actuator_names),
        "dt_s": float(inner.dt),
        "controller": type(inner.controller).__name__,
        "settings": inner.nominal_settings(),
    }


def git_state() -> dict[str, Any]:
    """The commit of the source tree this package runs from and whether it had local changes
    (None for both outside a git checkout)."""
    root = Path(__file__).resolve().parents[2]

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10
            )
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def package_versions(names: Sequence[str] = PACKAGES) -> dict[str, str | None]:
    """The installed version of each distribution in ``names`` (None if not installed)."""
    versions: dict[str, str | None] = {}
    for name in names:
        try:
            versions[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def write_summary(run_dir: Path, summary: Mapping[str, Any]) -> None:
    atomic_write_text(Path(run_dir) / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


# --------------------------------------------------------------------------- evaluations.csv
def read_evaluations(run_dir: Path) -> list[dict[str, str]]:
    """The rows of ``evaluations.csv`` (empty if none yet)."""
    import csv

    path = Path(run_dir) / EVALUATIONS_FILE
    if not path.exists():
        return []
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def write_evaluations(run_dir: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    import csv
    import io

    columns = list(dict.fromkeys(key for row in rows for key in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(Path(run_dir) / EVALUATIONS_FILE, buffer.getvalue())


# --------------------------------------------------------------------------- checkpoints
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
    goes into the manifest (e.g. the evaluation that made it the best).
    """
    dest = Path(dest)
    temp = dest.with_name(f"{_TEMP_MARK}{dest.name}.{os.getpid()}")
    shutil.rmtree(temp, ignore_errors=True)
    temp.mkdir(parents=True)
    model.save(temp / MODEL_FILE)
    statistics.save(str(temp / STATISTICS_FILE))
    manifest = {
        "format_version": FORMAT_VERSION,
        "steps": int(model.num_timesteps),
        "reason": reason,
        "written": _now(),
        "observation_shape": list(model.observation_space.shape),
        "action_shape": list(model.action_space.shape),
        "sha256": {name: file_sha256(temp / name) for name in (MODEL_FILE, STATISTICS_FILE)},
        **(extra or {}),
    }
    (temp / MANIFEST_FILE).write_text(json.dumps(manifest, indent=2) + "\n")
    _replace_dir(temp, dest)
    return dest


def read_manifest(checkpoint: Path) -> dict[str, Any]:
    """The manifest of a complete checkpoint whose files match it; ``RunDirError`` naming the
    file otherwise."""
    checkpoint = Path(checkpoint)
    path = checkpoint / MANIFEST_FILE
    if not path.is_file():
        raise RunDirError(f"{checkpoint} is not a complete checkpoint: {MANIFEST_FILE} is missing")
    try:
        manifest = json.loads(path.read_text())
        hashes = manifest["sha256"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as err:
        raise RunDirError(f"{path} is corrupt: {err}") from None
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
            steps = int(json.loads(manifest.read_text())["steps"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        entries.append(CheckpointEntry(path, steps))
    return sorted(entries, key=lambda e: (e.steps, e.path.name != FINAL_DIR))


def checkpoint_path(run_dir: Path, which: str | int) -> Path:
    """The checkpoint directory of ``which``: ``"best"``, ``"final"``, ``"latest"`` (most
    steps among ``checkpoints/`` and ``final/``) or a step count of ``checkpoints/``."""
    run_dir = Path(run_dir)
    if which in (BEST_DIR, FINAL_DIR):
        return run_dir / str(which)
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
    """The VecNormalize of a ``vecnormalize.pkl`` without an env (``set_venv`` to attach one;
    ``normalize_obs`` works without), as the suite's ``WalkerVecNormalize``."""
    from stable_baselines3.common.vec_env import VecNormalize

    from tendon_walker_env.runs.vec_normalize import compiled

    try:
        with open(path, "rb") as handle:
            statistics = pickle.load(handle)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as err:
        raise RunDirError(f"{path} cannot be loaded: {err}") from None
    if not isinstance(statistics, VecNormalize):
        raise RunDirError(
            f"{path} holds a {type(statistics).__name__}, not VecNormalize statistics"
        )
    return compiled(statistics)


def load_checkpoint(checkpoint: Path, *, env: Any = None, device: str = "cpu") -> LoadedCheckpoint:
    """Load the checkpoint ``checkpoint`` (a directory), checking that its files match their
    manifest and each other (observation and action shapes, step count).

    With ``env`` (a VecEnv), the statistics wrap it and the model is attached to them, ready
    to continue training; without, the model is for inference and the statistics have
    ``training = False`` and ``norm_reward = False``.  Raises ``RunDirError`` naming the file.
    """
    from stable_baselines3 import PPO

    checkpoint = Path(checkpoint)
    manifest = read_manifest(checkpoint)
    statistics = load_statistics(checkpoint / STATISTICS_FILE)
    model_file = checkpoint / MODEL_FILE
    if env is not None:
        statistics.set_venv(env)
    else:
        statistics.training, statistics.norm_reward = False, False
    try:
        model = PPO.load(model_file, env=statistics if env is not None else None, device=device)
    except (ValueError, KeyError, OSError, RuntimeError) as err:
        raise RunDirError(f"{model_file} cannot be loaded: {err}") from None
    shape = space_shape(model.observation_space)
    stats_shape = tuple(statistics.obs_rms.mean.shape) if statistics.norm_obs else shape
    if stats_shape != shape or list(shape) != manifest["observation_shape"]:
        raise RunDirError(
            f"{checkpoint / STATISTICS_FILE} normalises observations of shape {stats_shape} "
            f"but {model_file} takes {shape} (manifest: {manifest['observation_shape']})"
        )
    if list(space_shape(model.action_space)) != manifest["action_shape"]:
        raise RunDirError(f"{model_file} action shape differs from {checkpoint / MANIFEST_FILE}")
    if int(model.num_timesteps) != int(manifest["steps"]):
        raise RunDirError(
            f"{model_file} was saved at {model.num_timesteps} steps but "
            f"{checkpoint / MANIFEST_FILE} says {manifest['steps']}"
        )
    return LoadedCheckpoint(checkpoint, model, statistics, manifest)
