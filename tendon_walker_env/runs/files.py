"""The files of a run directory, written so that a fault leaves the previous state and read
so that a damaged one is one error naming it.

- Every text file is written to a temporary file beside it and renamed
  (:func:`atomic_write_text`): an interrupted process, even by a second Ctrl-C or a full
  disk, leaves the previous file, never a half-written one.
- A finished directory (a checkpoint, a run replaced by ``--overwrite``) is exchanged with
  the one it replaces in one atomic ``renameat2(RENAME_EXCHANGE)`` or, where the file system
  lacks it, two renames with SIGINT and SIGTERM held back; a kill between them leaves the
  previous directory as ``.old-NAME.PID``, which loaders read and :func:`remove_leftovers`
  (called by the next resume) restores.
- A JSON file is read only when it is at most :data:`MAX_JSON_BYTES`, UTF-8 and an object
  (:func:`read_json_object`); a file's identity is its SHA-256 (:func:`file_sha256`).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import os
import shutil
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from tendon_walker_env.runs.layout import (
    _OLD_MARK,
    _TEMP_MARK,
    CHECKPOINTS_DIR,
    MANIFEST_FILE,
    RunDirError,
)

MAX_JSON_BYTES = 64 << 20
"""A larger ``metadata.json`` or ``checkpoint.json`` is refused before it is read."""


def read_json_object(path: Path, what: str = "") -> dict[str, Any]:
    """The JSON object in ``path``; ``RunDirError`` naming the file for one that is missing,
    too large, not UTF-8, not JSON, or not an object."""
    path = Path(path)
    what = f" ({what})" if what else ""
    try:
        if not path.is_file():
            raise RunDirError(f"{path} is missing{what}")
        if path.stat().st_size > MAX_JSON_BYTES:
            raise RunDirError(f"{path} is larger than {MAX_JSON_BYTES} bytes")
        raw = path.read_bytes()
    except OSError as err:
        raise RunDirError(f"{path} cannot be read: {err.strerror or err}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise RunDirError(f"{path} is corrupt: not UTF-8 text (byte {err.start})") from None
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as err:
        raise RunDirError(f"{path} is corrupt (not valid JSON: {str(err)[:200]})") from None
    if not isinstance(data, dict):
        raise RunDirError(f"{path} is corrupt: a JSON {type(data).__name__}, not an object")
    return data


def file_sha256(path: Path) -> str:
    """The SHA-256 of the file ``path``, hex (read in 1 MiB blocks)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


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
    """Write ``text`` to ``path`` through a temporary file in the same directory and a rename
    (a failed write, e.g. a full disk, removes the temporary file and leaves ``path``)."""
    path = Path(path)
    temp = path.with_name(f"{_TEMP_MARK}{path.name}.{os.getpid()}")
    try:
        temp.write_text(text)
        os.replace(temp, path)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where
    the system or file system has no such call (nothing is changed then)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    done = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if done == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _replace_dir(temp: Path, dest: Path) -> None:
    """Move the finished directory ``temp`` to ``dest``, replacing an existing ``dest`` so
    that a complete ``dest`` exists at every moment: an atomic exchange, or two renames of
    which a kill between leaves the previous ``dest`` as ``.old-NAME.PID`` (read by
    :func:`checkpoints.checkpoint_path`, restored by :func:`remove_leftovers`)."""
    old = dest.with_name(f"{_OLD_MARK}{dest.name}.{os.getpid()}")
    with _signals_held():
        if dest.exists():
            if _exchange(temp, dest):
                shutil.rmtree(temp, ignore_errors=True)  # the previous dest, now at temp
                return
            os.replace(dest, old)
        os.replace(temp, dest)
    shutil.rmtree(old, ignore_errors=True)


def _previous(dest: Path) -> Path | None:
    """The complete previous copy of ``dest`` (``.old-NAME.PID`` with a manifest) that an
    interrupted replacement left, newest first; None if there is none."""
    if not dest.parent.is_dir():
        return None
    found = [
        entry
        for entry in dest.parent.glob(f"{_OLD_MARK}{dest.name}.*")
        if (entry / MANIFEST_FILE).is_file()
    ]
    return max(found, key=lambda e: e.stat().st_mtime) if found else None


def remove_leftovers(run_dir: Path) -> None:
    """Tidy what an interrupted process left in ``run_dir``: a checkpoint whose replacement
    was cut between its two renames is restored from its previous copy (``.old-NAME``), and
    other temporary files and directories are deleted.  Call it with the run's lock held."""
    for folder in (run_dir, run_dir / CHECKPOINTS_DIR):
        if not folder.is_dir():
            continue
        for entry in sorted(folder.iterdir()):
            if not entry.name.startswith(_OLD_MARK) or not entry.is_dir():
                continue
            name = entry.name[len(_OLD_MARK) :].rpartition(".")[0]
            dest = folder / name
            if name and not dest.exists() and (entry / MANIFEST_FILE).is_file():
                os.replace(entry, dest)
        for entry in folder.iterdir():
            if entry.name.startswith((_TEMP_MARK, _OLD_MARK)):
                if entry.is_dir():
                    shutil.rmtree(entry, ignore_errors=True)
                else:
                    entry.unlink(missing_ok=True)
