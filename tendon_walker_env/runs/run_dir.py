"""Creating a run directory, the one place a training run starts (its layout:
:mod:`runs.layout`).

A run directory is created in a temporary sibling and renamed into place once
``config.yaml`` and ``metadata.json`` are complete, so that a run directory is complete or
absent.  ``--overwrite`` replaces only a run directory whose creation was interrupted
(``config.yaml`` alone: :func:`layout.is_incomplete_run_dir`) or an empty
directory, never another; a run another process holds (:func:`locking.lock`) is refused.
"""

from __future__ import annotations

import os
import platform
import shutil
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tendon_walker_env.config.train import TrainConfig
from tendon_walker_env.runs.config_file import dump_config
from tendon_walker_env.runs.files import _replace_dir, atomic_write_text
from tendon_walker_env.runs.layout import (
    _TEMP_MARK,
    CONFIG_FILE,
    FORMAT_VERSION,
    LOCK_FILE,
    METADATA_FILE,
    RunDirError,
    incomplete_message,
    is_incomplete_run_dir,
    is_run_dir,
)
from tendon_walker_env.runs.locking import RunLock, lock
from tendon_walker_env.runs.metadata import _now, git_state, package_versions, write_metadata


def create(
    run_dir: Path, config: TrainConfig, env_layout: Mapping[str, Any], *, overwrite: bool
) -> RunLock:
    """Make ``run_dir`` a new run of ``config`` (config, metadata; no session yet) and return
    its lock, held.

    ``env_layout`` is :func:`metadata.env_layout` of the task.  The directory is written as
    a temporary sibling and renamed into place when complete.  An existing ``run_dir`` is
    refused (``RunDirError``) unless ``overwrite`` and it is a run directory, an incomplete
    one (:func:`layout.is_incomplete_run_dir`) or empty, so that no other directory is ever
    deleted; a run another process holds (:func:`locking.lock`) is refused too.
    """
    run_dir = Path(run_dir)
    existing: RunLock | None = None
    if run_dir.exists() or run_dir.is_symlink():
        if not overwrite:
            if is_incomplete_run_dir(run_dir):
                raise RunDirError(incomplete_message(run_dir))
            raise RunDirError(
                f"run directory {run_dir} exists; resume it with --resume {run_dir}, choose "
                "another --run-dir, or pass --overwrite to replace it"
            )
        if (
            run_dir.is_symlink()
            or not run_dir.is_dir()
            or (
                any(run_dir.iterdir())
                and not is_run_dir(run_dir)
                and not is_incomplete_run_dir(run_dir)
            )
        ):
            raise RunDirError(
                f"--overwrite refuses to replace {run_dir}: it is not a run directory "
                f"(no {CONFIG_FILE} and {METADATA_FILE})"
            )
        existing = lock(run_dir)
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_siblings(run_dir)
    temp = run_dir.with_name(f"{_TEMP_MARK}{run_dir.name}.{os.getpid()}")
    shutil.rmtree(temp, ignore_errors=True)
    try:
        temp.mkdir()
        held = lock(temp)
        atomic_write_text(temp / CONFIG_FILE, dump_config(config))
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
        write_metadata(temp, info)
        if existing is not None:
            _replace_dir(temp, run_dir)
            existing.release()
        else:
            try:
                os.rename(temp, run_dir)
            except OSError as err:  # another process created it meanwhile
                raise RunDirError(
                    f"run directory {run_dir} appeared while this run was being created "
                    f"({err.strerror}); choose another --run-dir"
                ) from None
    except BaseException:
        shutil.rmtree(temp, ignore_errors=True)
        if existing is not None:
            existing.release()
        raise
    held.path = run_dir / LOCK_FILE
    return held


def _remove_stale_siblings(run_dir: Path) -> None:
    """Delete temporary siblings an interrupted :func:`create` of ``run_dir`` left (those
    whose lock nobody holds)."""
    for entry in run_dir.parent.glob(f"{_TEMP_MARK}{run_dir.name}.*"):
        if not entry.is_dir() or entry.is_symlink():
            continue
        try:
            held = lock(entry)
        except RunDirError:
            continue
        held.release()
        shutil.rmtree(entry, ignore_errors=True)
