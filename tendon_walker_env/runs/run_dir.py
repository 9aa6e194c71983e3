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

A checkpoint directory holds ``model.zip`` (SB3's PPO zip, of which only the weights
``policy.pth`` and ``policy.optimizer.pth`` are ever read, as weights only:
:mod:`runs.model`), ``statistics.npz`` (the VecNormalize statistics at the same step, plain
arrays read with ``allow_pickle=False``: :func:`vec_normalize.load_statistics`) and
``checkpoint.json``, its manifest: format version, steps, gradient updates, why it was
written, the observation and action shapes, and the SHA-256 of both files, so statistics that
do not belong to the model are refused on load.  Nothing a loader reads is unpickled.  A
checkpoint of the old format (``vecnormalize.pkl``, a pickle) is refused with the command that
converts its run (``train/convert_run.py RUN_DIR --trust-pickles``, which says it unpickles).

Faults end cleanly:

- A run directory is created in a temporary sibling and renamed into place once
  ``config.yaml`` and ``metadata.json`` are complete; one left by an older version with
  ``config.yaml`` alone is recognised as incomplete (:func:`is_incomplete_run_dir`) and
  replaced by ``--overwrite``.
- A training holds ``RUN_DIR/.lock`` (``fcntl.flock``) for all its work: a second writer is
  refused (:func:`lock`).
- A checkpoint is written into a temporary directory and exchanged with the one it replaces
  in one atomic ``renameat2(RENAME_EXCHANGE)`` (or, where the file system lacks it, two
  renames with SIGINT and SIGTERM held back, and a kill between them leaves the previous
  checkpoint as ``.old-NAME.PID``, which loaders read and the next resume restores); every
  text file is written to a temporary file and renamed: an interrupted process, even by a
  second Ctrl-C or a full disk, leaves the previous state, never a half-written file.
"""

from __future__ import annotations

import contextlib
import ctypes
import datetime
import errno
import hashlib
import json
import os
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

from tendon_walker_env.config.train import NoAliasLoader, TrainConfig

if TYPE_CHECKING:
    from gymnasium import spaces

FORMAT_VERSION = 1
"""Version of the run directory's layout, in ``metadata.json``."""
CHECKPOINT_FORMAT_VERSION = 2
"""Version of a checkpoint's files, in every ``checkpoint.json`` (1: ``vecnormalize.pkl``)."""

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
STATISTICS_FILE = "statistics.npz"
LEGACY_STATISTICS_FILE = "vecnormalize.pkl"
MANIFEST_FILE = "checkpoint.json"
LOCK_FILE = ".lock"
CONVERT_COMMAND = "python train/convert_run.py {run_dir} --trust-pickles"
"""The conversion of a run directory of the old (pickle) checkpoint format."""
MAX_JSON_BYTES = 64 << 20
"""A larger ``metadata.json`` or ``checkpoint.json`` is refused before it is read."""

CORE_PACKAGES = ("tendon_walker_env", "stable-baselines3", "torch", "gymnasium", "mujoco", "numpy")
"""Packages a policy's numbers depend on: every record of versions starts with them."""
PACKAGES = (*CORE_PACKAGES, "tensorboard", "pyyaml")
"""Packages whose versions ``metadata.json`` records."""

_TEMP_MARK = ".tmp-"
_OLD_MARK = ".old-"


class RunDirError(ValueError):
    """A run directory or checkpoint that is missing, incomplete, corrupt or mismatched; the
    message names the file."""


class RunDirWriteError(OSError):
    """Writing a run directory failed (e.g. a full disk); the message is one line naming the
    file and saying what the run keeps."""


def legacy_checkpoint_message(checkpoint: Path) -> str:
    """The one line refusing a checkpoint of the old (pickle) format."""
    run = run_of_checkpoint(checkpoint)
    return (
        f"{checkpoint} is a checkpoint of the old format ({LEGACY_STATISTICS_FILE}, a pickle, "
        "which this version never loads); convert the run, if you trust where it came from, "
        f"with: {CONVERT_COMMAND.format(run_dir=shlex.quote(str(run)))}"
    )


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


def _shape(value: Any) -> bool:
    return (
        isinstance(value, list)
        and len(value) <= 8
        and all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in value)
    )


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
    :func:`checkpoint_path`, restored by :func:`remove_leftovers`)."""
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


def is_incomplete_run_dir(path: Path) -> bool:
    """Whether ``path`` is a run directory whose creation was interrupted: ``config.yaml``
    without ``metadata.json`` and nothing else of a run (an older version created runs in
    place; this one renames a complete directory into place)."""
    path = Path(path)
    if not path.is_dir() or not (path / CONFIG_FILE).is_file() or (path / METADATA_FILE).exists():
        return False
    allowed = {CONFIG_FILE, LOCK_FILE, COMMAND_FILE}
    return all(e.name in allowed or e.name.startswith(_TEMP_MARK) for e in path.iterdir())


def incomplete_message(run_dir: Path) -> str:
    return (
        f"{run_dir} is an incomplete run directory ({CONFIG_FILE} without {METADATA_FILE}: "
        "its creation was interrupted, nothing was trained); pass --overwrite to replace it"
    )


def create(
    run_dir: Path, config: TrainConfig, env_layout: Mapping[str, Any], *, overwrite: bool
) -> RunLock:
    """Make ``run_dir`` a new run of ``config`` (config, metadata; no session yet) and return
    its lock, held.

    ``env_layout`` is :func:`env_layout` of the task.  The directory is written as a
    temporary sibling and renamed into place when complete.  An existing ``run_dir`` is
    refused (``RunDirError``) unless ``overwrite`` and it is a run directory, an incomplete
    one (:func:`is_incomplete_run_dir`) or empty, so that no other directory is ever deleted;
    a run another process holds (:func:`lock`) is refused too.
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


def dump_config(config: TrainConfig) -> str:
    """``config.yaml``'s text."""
    header = "# Resolved training configuration: every hyperparameter and env keyword.\n"
    return header + yaml.safe_dump(config.to_dict(), sort_keys=False)


def check_run_dir(run_dir: Path) -> None:
    """``RunDirError`` saying what is missing unless ``run_dir`` holds a run's config and
    metadata (a deleted ``metadata.json`` is named as such)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        what = "does not exist" if not run_dir.exists() else "is not a directory"
        raise RunDirError(f"{run_dir} is not a run directory: it {what}")
    config, metadata = (run_dir / CONFIG_FILE).is_file(), (run_dir / METADATA_FILE).is_file()
    if not config and not metadata:
        raise RunDirError(
            f"{run_dir} is not a run directory (it has neither {CONFIG_FILE} nor {METADATA_FILE})"
        )
    if not config:
        raise RunDirError(f"{run_dir / CONFIG_FILE} is missing (the run's configuration)")
    if not metadata:
        raise RunDirError(
            f"{run_dir / METADATA_FILE} is missing (the run's env layout and sessions): "
            "the run directory is incomplete or damaged"
        )


CONFIG_KEYS_ADDED: dict[tuple[str, str], Any] = {
    ("policy_kwargs", "fused_adam"): False,
    ("ppo", "learning_rate_end"): None,
}
"""Config keys added after runs were written, with the value that such a run had (section,
key): a ``config.yaml`` without one means that value, not today's default."""


def _with_added_keys(data: dict[str, Any]) -> dict[str, Any]:
    data = dict(data)
    for (section, key), value in CONFIG_KEYS_ADDED.items():
        part = data.get(section)
        if isinstance(part, dict) and key not in part:
            data[section] = {**part, key: value}
    return data


def load_config(run_dir: Path) -> TrainConfig:
    """The run's :class:`TrainConfig`; ``RunDirError`` naming the file if absent or invalid."""
    path = Path(run_dir) / CONFIG_FILE
    check_run_dir(run_dir)
    try:
        raw = path.read_bytes()
        if len(raw) > MAX_JSON_BYTES:
            raise RunDirError(f"{path} is larger than {MAX_JSON_BYTES} bytes")
        data = yaml.load(raw.decode("utf-8"), Loader=NoAliasLoader)  # plain data, no aliases
        if not isinstance(data, dict):
            raise RunDirError(
                f"{path} is not a valid training configuration: it holds a "
                f"{type(data).__name__}, not a mapping"
            )
        return TrainConfig.from_dict(_with_added_keys(data), where=str(path))
    except UnicodeDecodeError as err:
        raise RunDirError(f"{path} is not UTF-8 text (byte {err.start})") from None
    except OSError as err:
        raise RunDirError(f"{path} cannot be read: {err.strerror or err}") from None
    except RunDirError:
        raise
    except (yaml.YAMLError, ValueError, TypeError, RecursionError) as err:
        text = str(err)
        text = text if len(text) <= 500 else text[:500] + " ..."
        raise RunDirError(f"{path} is not a valid training configuration: {text}") from None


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
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            return list(csv.DictReader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise RunDirError(f"{path} cannot be read: {err}") from None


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
