"""The layout of a run directory: the names of its files and directories, the format
versions, the errors naming a bad file, and whether a path holds a run.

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
        step_000102400/  a checkpoint (:mod:`runs.checkpoints`), every checkpoint_every_steps
                         and at Ctrl-C
      best/              the checkpoint with the best periodic evaluation (its evaluation inside)
      final/             the checkpoint at the end of the run

A checkpoint directory holds ``model.zip``, ``statistics.npz`` and ``checkpoint.json``, its
manifest (``vecnormalize.pkl`` in the old format).  A path is a run directory when it holds
``config.yaml`` and ``metadata.json`` (:func:`is_run_dir`; :func:`check_run_dir` names what
is missing); ``config.yaml`` alone, with nothing else of a run, is a creation that was interrupted
(:func:`is_incomplete_run_dir`).  Temporary files and directories start with
``.tmp-``, the previous copy of a directory whose replacement was cut with ``.old-``
(:mod:`runs.files`).  Every ``metadata.json`` and ``checkpoint.json`` records observation and
action shapes as lists of sizes.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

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

_TEMP_MARK = ".tmp-"
_OLD_MARK = ".old-"


class RunDirError(ValueError):
    """A run directory or checkpoint that is missing, incomplete, corrupt or mismatched; the
    message names the file."""


class RunDirWriteError(OSError):
    """Writing a run directory failed (e.g. a full disk); the message is one line naming the
    file and saying what the run keeps."""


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


def is_run_dir(path: Path) -> bool:
    """Whether ``path`` holds a run (its config and metadata)."""
    path = Path(path)
    return (path / CONFIG_FILE).is_file() and (path / METADATA_FILE).is_file()


def is_incomplete_run_dir(path: Path) -> bool:
    """Whether ``path`` is a run directory whose creation was interrupted: ``config.yaml``
    without ``metadata.json`` and nothing else of a run (what a creation in place leaves
    when interrupted; :func:`run_dir.create` renames a complete directory into place and
    never leaves one)."""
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
