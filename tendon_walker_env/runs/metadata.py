"""``metadata.json`` and ``command.txt``: what a run was trained on, with what, and when.

``metadata.json`` holds the layout's format version, the creation time, the env id, the env
layout (observation and action shapes, the slices of ``observation_structure``, actuator
names, env step [s], the nominal walk's settings: :func:`env_layout`), the git commit
(:func:`git_state`), the versions of :data:`PACKAGES`, Python, the platform, and one entry
per session; ``command.txt`` one line per session: start time, start step, the command
(:func:`record_session`).  :func:`load_metadata` checks that it holds what readers use.
"""

from __future__ import annotations

import datetime
import json
import shlex
import subprocess
from collections.abc import Mapping, Sequence
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from tendon_walker_env.runs.files import atomic_write_text, read_json_object
from tendon_walker_env.runs.layout import COMMAND_FILE, METADATA_FILE, RunDirError, _shape

CORE_PACKAGES = ("tendon_walker_env", "stable-baselines3", "torch", "gymnasium", "mujoco", "numpy")
"""Packages a policy's numbers depend on: every record of versions starts with them."""
PACKAGES = (*CORE_PACKAGES, "tensorboard", "pyyaml")
"""Packages whose versions ``metadata.json`` records."""

METADATA_ENV_KEYS = ("observation_shape", "action_shape", "observation_structure", "actuator_names")


def load_metadata(run_dir: Path) -> dict[str, Any]:
    """The run's ``metadata.json``, checked to hold what readers use (the env layout's shapes,
    structure and actuators; the sessions); ``RunDirError`` naming the file and the key."""
    path = Path(run_dir) / METADATA_FILE
    info = read_json_object(path, "the run's env layout and sessions")
    env = info.get("env")
    if not isinstance(env, dict):
        raise RunDirError(f"{path}: 'env' is missing or not an object (the env layout)")
    for key in METADATA_ENV_KEYS:
        if key not in env:
            raise RunDirError(f"{path}: 'env' has no {key!r}")
    for key in ("observation_shape", "action_shape"):
        if not _shape(env[key]):
            raise RunDirError(f"{path}: env {key!r} is {env[key]!r}, not a list of sizes")
    structure = env["observation_structure"]
    if not isinstance(structure, dict) or not all(
        isinstance(v, list) and len(v) == 2 and all(isinstance(n, int) for n in v)
        for v in structure.values()
    ):
        raise RunDirError(f"{path}: env 'observation_structure' is not an object of [start, stop]")
    names = env["actuator_names"]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise RunDirError(f"{path}: env 'actuator_names' is not a list of names")
    if "settings" in env and not isinstance(env["settings"], dict):
        raise RunDirError(f"{path}: env 'settings' is not an object")
    if not isinstance(info.get("sessions", []), list):
        raise RunDirError(f"{path}: 'sessions' is not a list")
    return info


def write_metadata(run_dir: Path, info: Mapping[str, Any]) -> None:
    atomic_write_text(Path(run_dir) / METADATA_FILE, json.dumps(info, indent=2) + "\n")


def record_session(run_dir: Path, command: Sequence[str] | None, start_step: int) -> None:
    """Append this session (time, start step, command, git commit) to the metadata and to
    ``command.txt``.  ``command`` None means a call from Python (e.g. a Tune trial)."""
    run_dir = Path(run_dir)
    text = "(train() called from Python)" if command is None else shlex.join(command)
    started = _now()
    info = load_metadata(run_dir)
    info.setdefault("sessions", []).append(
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


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
