"""Exclusive access to a run directory: a training holds ``RUN_DIR/.lock`` (an
``fcntl.flock``) for all its work, and a second writer, in another process or another
training in this one, is refused naming the run (:func:`lock`).  Releasing the lock removes
the file; a waiter never holds the lock of a removed file.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Any

from tendon_walker_env.runs.layout import LOCK_FILE, RunDirError


class RunLock:
    """An exclusive ``flock`` on a run's ``.lock`` file, held until :meth:`release` (which
    removes the file)."""

    def __init__(self, path: Path, handle: Any) -> None:
        self.path, self._handle = Path(path), handle

    def release(self) -> None:
        if self._handle is not None:
            # Unlinked before it is unlocked; lock() checks that it locked the file that is
            # still at the path, so a waiter never holds a removed file's lock.
            with contextlib.suppress(OSError):
                if os.stat(self.path).st_ino == os.fstat(self._handle.fileno()).st_ino:
                    os.unlink(self.path)
            self._handle.close()  # closing the file releases the lock
            self._handle = None


def lock(run_dir: Path) -> RunLock:
    """Take ``run_dir``'s lock (``.lock``, an ``fcntl.flock``); ``RunDirError`` naming the run
    if another process (or another training in this one) holds it."""
    import fcntl

    run_dir = Path(run_dir)
    path = run_dir / LOCK_FILE
    for _ in range(10):
        try:
            handle = open(path, "a")
        except OSError as err:
            raise RunDirError(f"cannot lock {run_dir}: {path}: {err.strerror or err}") from None
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            raise RunDirError(
                f"run directory {run_dir} is in use: another training holds its lock "
                f"({path}); wait until it ends (its own Ctrl-C saves a checkpoint), then resume"
            ) from None
        try:
            if os.stat(path).st_ino == os.fstat(handle.fileno()).st_ino:
                return RunLock(path, handle)
        except FileNotFoundError:
            pass
        handle.close()  # the holder removed it meanwhile: lock the new one
    raise RunDirError(f"cannot lock {run_dir}: {path} keeps being replaced")
