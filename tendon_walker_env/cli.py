"""The parser, argument types and checks shared by every command-line script (``train/``,
``eval/``, ``policies/``, ``bench/``).

A bad flag ends a script with exit status 2 and one line naming the flag and what is
allowed, before any simulation runs and before anything is written:

- ``ArgumentParser``: the parser of every script; refuses a flag given twice (one line
  naming it) and keeps every error message to one line of at most ``MAX_MESSAGE_CHARS``;
- ``output_dir`` / ``output_file`` / ``run_dir_in`` / ``export_dir_in``: path types of a
  directory or file to write and of a run directory or export to read; every one refuses
  an empty path, a path in ``/proc``, ``/sys`` or ``/dev``, a name over ``NAME_MAX`` bytes
  and a file given as a directory (or the reverse);

- ``finite_float`` / ``bounded_int``: argparse types that refuse non-finite numbers and
  values outside a stated range (the range is part of each flag's ``--help``);
- ``output_dir``: the ``--out`` type; refuses an existing file, a path under a file and a
  location that cannot be written (probed without leaving anything behind), and
  ``output_directory`` creates the directory only for the writes at the end, removing what
  it created if they fail;
- ``key_value_pairs``: the ``KEY=VALUE`` items of ``--env-kwargs`` as a mapping of
  strings (typed afterwards by ``config.train.env_kwargs_from_strings``);
- ``add_walk_flags`` / ``walk_configs``: the mass and target-speed flags of every script
  that walks, turned into a ``WalkerConfig`` and a resolved ``GaitConfig``; a config's
  ``ValueError`` becomes a parser error naming the flag (``speed_max_mps`` ->
  ``--speed-max``) through ``flag_errors``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import shutil
import tempfile
import unicodedata
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from tendon_walker_env.analysis.scaling import STANDARD_GRAVITY_MPS2
from tendon_walker_env.config import (
    ACCEL_RANGE_MPS2,
    MASS_RANGE_KG,
    GaitConfig,
    ResolvedGait,
    WalkerConfig,
)
from tendon_walker_env.config.env import WALK_FLAGS
from tendon_walker_env.sim import native

MAX_MESSAGE_CHARS = 1000
"""The longest error message a script prints (longer ones are cut, saying so)."""
NAME_MAX = 255
"""The longest file name [bytes] (Linux, every common file system)."""
SYSTEM_DIRS = (Path("/proc"), Path("/sys"), Path("/dev"))
"""Pseudo file systems no script reads a run from or writes to."""
REPEATABLE_ACTIONS = (argparse._AppendAction, argparse._CountAction, argparse._HelpAction)
"""Actions whose flag may be given more than once (``action="append"``, ``"count"``)."""


def bounded_text(text: object, limit: int = 200) -> str:
    """``str(text)`` on one line, cut to ``limit`` characters (saying how many were left)."""
    line = " ".join(str(text).split("\n"))
    line = line.replace("\r", " ")
    if len(line) <= limit:
        return line
    return f"{line[:limit]}... ({len(line) - limit} more characters)"


def bounded_repr(value: object, limit: int = 200) -> str:
    """``repr(value)`` cut to ``limit`` characters; never builds the repr of a huge value."""
    if isinstance(value, list | tuple | dict | set) and len(value) > 50:
        kind = type(value).__name__
        return f"<{kind} of {len(value)} items>"
    return bounded_text(reprlib_repr(value), limit)


def reprlib_repr(value: object) -> str:
    import reprlib

    short = reprlib.Repr()
    short.maxlevel, short.maxstring, short.maxother = 3, 160, 160
    short.maxlist = short.maxtuple = short.maxdict = short.maxset = 8
    return short.repr(value)


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` for every script: a flag given twice is refused (exit 2,
    one line naming it; ``action="append"`` and ``"count"`` flags excepted), and every error
    is one line of at most :data:`MAX_MESSAGE_CHARS` characters after the usage line."""

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        import sys

        argv = list(sys.argv[1:] if args is None else args)
        self._refuse_repeats(argv)
        return super().parse_known_args(argv, namespace)

    def _refuse_repeats(self, argv: Sequence[str]) -> None:
        seen: dict[argparse.Action, str] = {}
        for token in argv:
            if token == "--":
                break
            if not isinstance(token, str) or not token.startswith(tuple(self.prefix_chars)):
                continue
            parsed = self._parse_optional(token)
            options = parsed if isinstance(parsed, list) else [parsed]
            for option in options:
                if not option or option[0] is None:
                    continue
                action = option[0]
                if isinstance(action, REPEATABLE_ACTIONS):
                    continue
                flag = "/".join(action.option_strings)
                if action in seen:
                    self.error(
                        f"argument {flag}: given more than once ({seen[action]} and "
                        f"{bounded_text(token, 60)}); give each flag once (a flag that takes "
                        "several values takes them all after one flag)"
                    )
                seen[action] = bounded_text(token, 60)

    def error(self, message: str):  # type: ignore[override]
        super().error(bounded_text(message, MAX_MESSAGE_CHARS))


def _number(value: float) -> str:
    return f"{value:g}"


class FiniteFloat:
    """argparse type: a finite float in an interval; ``allowed`` says which, for ``--help``."""

    def __init__(
        self,
        low: float,
        high: float,
        *,
        low_inclusive: bool = True,
        high_inclusive: bool = True,
    ) -> None:
        self.low, self.high = low, high
        self.low_inclusive, self.high_inclusive = low_inclusive, high_inclusive

    @property
    def allowed(self) -> str:
        left = "[" if self.low_inclusive else "("
        right = "]" if self.high_inclusive else ")"
        return f"in {left}{_number(self.low)}, {_number(self.high)}{right}"

    def __call__(self, text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a number; expected a finite number {self.allowed}"
            ) from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(
                f"{text} is not finite; expected a finite number {self.allowed}"
            )
        below = value < self.low if self.low_inclusive else value <= self.low
        above = value > self.high if self.high_inclusive else value >= self.high
        if below or above:
            raise argparse.ArgumentTypeError(
                f"{text} is not allowed; expected a number {self.allowed}"
            )
        return value

    def __repr__(self) -> str:  # argparse names the type in some messages
        return f"finite_float({self.allowed})"


class BoundedInt:
    """argparse type: an integer in [low, high]; ``allowed`` says which, for ``--help``."""

    def __init__(self, low: int, high: int, high_name: str | None = None) -> None:
        self.low, self.high, self.high_name = low, high, high_name

    @property
    def allowed(self) -> str:
        """The interval, with the upper end by name where it depends on the machine."""
        return f"in [{self.low}, {self.high_name or self.high}]"

    def __call__(self, text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not an integer; expected an integer {self.allowed}"
            ) from None
        if not self.low <= value <= self.high:
            here = f" ({self.high} here)" if self.high_name else ""
            raise argparse.ArgumentTypeError(
                f"{text} is not allowed; expected an integer {self.allowed}{here}"
            )
        return value

    def __repr__(self) -> str:
        return f"bounded_int({self.allowed})"


def checkpoint_choice(names: tuple[str, ...] = ("best", "final", "latest")):
    """argparse type of ``--checkpoint``: one of ``names`` or a step count (an int)."""
    allowed = ", ".join(names) + " or a step count"

    def parse(text: str) -> str | int:
        if text in names:
            return text
        if text.isascii() and text.isdigit() and len(text) <= 15:
            return int(text)
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; expected {allowed}")

    parse.__name__ = "checkpoint"  # argparse names the type in some messages
    return parse


def add_checkpoint_flag(
    parser: argparse.ArgumentParser, what: str = "", default: str = "best"
) -> None:
    """``--checkpoint``: best, final, latest or a step count (default ``default``);
    ``what`` says whose (e.g. "of every run")."""
    whose = f" {what}" if what else ""
    parser.add_argument(
        "--checkpoint",
        type=checkpoint_choice(),
        default=default,
        help=f"checkpoint{whose}: best, final, latest or a step count (default %(default)s)",
    )


def finite_float(
    low: float, high: float, *, low_inclusive: bool = True, high_inclusive: bool = True
) -> FiniteFloat:
    """argparse type of a finite float in [low, high] (ends open where told)."""
    return FiniteFloat(low, high, low_inclusive=low_inclusive, high_inclusive=high_inclusive)


def bounded_int(low: int, high: int, high_name: str | None = None) -> BoundedInt:
    """argparse type of an integer in [low, high]; ``high_name`` (e.g. "cores") names an
    upper end that depends on the machine."""
    return BoundedInt(low, high, high_name)


MASS_KG = finite_float(*MASS_RANGE_KG)
"""``--mass`` [kg]: the masses the walker builder accepts."""
ACCEL_MPS2 = finite_float(*ACCEL_RANGE_MPS2)
"""``--accel`` [m/s^2]: the average accelerations of the paper's Fig. 5."""
SPEED_MPS = finite_float(0.0, 5.0, low_inclusive=False)
"""A target speed [m/s]; it must also be a walk for the mass (Froude <= 0.5), checked with
the mass: at most 0.73 m/s at 0.1 kg, 1.88 m/s at 30 kg, 3.0 m/s at 500 kg."""
SEED = bounded_int(0, 2**32 - 1)
"""``--seed``: what ``numpy.random.default_rng`` takes."""
STEADY_CYCLES = bounded_int(0, 1000)
"""``--steady-cycles``: ``GaitConfig.steady_cycles``."""
WALK_SPEED_PROFILE = "single"
"""The speed profile of the scripts' nominal walks (:func:`walk_configs`): one ramp at
``--accel`` to the bound it points at, then that bound held to the end."""


def _shown(path: Path | str) -> str:
    return bounded_text(repr(str(path)), 300)


def _text(text: str) -> Path:
    """``Path(text)``, refusing what ``Path`` would quietly turn into ``.`` (the empty
    string) or what names no file (``-``, blanks)."""
    if not text.strip() or text == "-":
        raise argparse.ArgumentTypeError(f"{text!r} is not a path; expected a file system path")
    return Path(text)


def path_problem(path: Path) -> str | None:
    """Why ``path`` names nothing a script may use, whatever it is for, or None: empty, a
    pseudo file system (``/proc``, ``/sys``, ``/dev``), a name over :data:`NAME_MAX` bytes."""
    text = str(path)
    if not text.strip() or text == "-":
        return f"{text!r} is not a path; expected a file system path"
    if "\0" in text:
        return f"{_shown(text)} contains a NUL character"
    try:
        absolute = Path(os.path.abspath(path))
        resolved = absolute.resolve()
    except (OSError, RuntimeError, ValueError) as error:
        return f"{_shown(path)} cannot be resolved ({error})"
    for system in SYSTEM_DIRS:
        if system in (absolute, *absolute.parents) or system in (resolved, *resolved.parents):
            return f"{_shown(path)} is in {system}; expected a path on a normal file system"
    for part in absolute.parts:
        size = len(os.fsencode(part))
        if size > NAME_MAX:
            return f"{_shown(path)} has a name of {size} bytes; at most {NAME_MAX} bytes per name"
    return None


def _created_problem(path: Path) -> str | None:
    """Why a path to be created is refused beyond :func:`path_problem`: control characters."""
    problem = path_problem(path)
    if problem is None and any(unicodedata.category(c) in ("Cc", "Cf") for c in str(path)):
        problem = (
            f"{_shown(path)} contains a control or format character (a newline, a direction "
            "override?); expected a plain name"
        )
    return problem


def output_dir_problem(path: Path) -> str | None:
    """Why ``path`` cannot be (made into) a directory to write to, or None if it can.

    Probes writability by creating and removing a temporary entry, so a read-only file
    system or a permission is found even where ``os.access`` would say yes (as root).
    """
    problem = _created_problem(path)
    if problem is not None:
        return problem
    if path.is_symlink() and not path.exists():
        return f"{_shown(path)} is a broken symbolic link; expected a directory"
    if path.exists():
        if not path.is_dir():
            return f"{_shown(path)} is an existing file; expected a directory (existing or new)"
        try:
            with tempfile.TemporaryFile(dir=path):
                pass
        except OSError as error:
            return f"{_shown(path)} is not writable ({error.strerror})"
        return None
    ancestor = next(p for p in path.absolute().parents if p.exists() or p == p.parent)
    if not ancestor.is_dir():
        return f"{_shown(path)} is under '{ancestor}', which is a file; expected a directory"
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".tendon-walker-probe-", dir=ancestor))
    except OSError as error:
        return (
            f"cannot create {_shown(path)}: no directory can be made in '{ancestor}' "
            f"({error.strerror})"
        )
    return None


def output_dir(text: str) -> Path:
    """argparse type of ``--out`` (and of a run directory to create): a directory that
    exists and is writable, or can be made; not in ``/proc``, ``/sys`` or ``/dev``."""
    path = _text(text)
    problem = output_dir_problem(path)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return path


def output_file_problem(path: Path, suffixes: tuple[str, ...] = ()) -> str | None:
    """Why ``path`` cannot be a file to write (its directory made if missing), or None."""
    problem = _created_problem(path)
    if problem is not None:
        return problem
    if suffixes and path.suffix.lower() not in suffixes:
        return f"{_shown(path)} does not end in {' or '.join(suffixes)}"
    if path.is_dir():
        return f"{_shown(path)} is a directory; expected a file name"
    if path.exists() and not path.is_file():
        return f"{_shown(path)} exists and is not a regular file"
    parent = path.parent
    problem = output_dir_problem(parent)
    if problem is not None:
        return f"its directory: {problem}"
    if path.exists() and not os.access(path, os.W_OK):
        return f"{_shown(path)} is not writable"
    return None


def output_file(*suffixes: str):
    """argparse type of a file to write (``--out FILE.png``): its directory exists and is
    writable or can be made, it is not a directory, and it ends in one of ``suffixes``."""

    def parse(text: str) -> Path:
        path = _text(text)
        problem = output_file_problem(path, tuple(suffixes))
        if problem is not None:
            raise argparse.ArgumentTypeError(problem)
        return path

    parse.__name__ = "output file"
    return parse


def input_file(text: str) -> Path:
    """argparse type of a file to read: an existing regular file."""
    path = _text(text)
    problem = path_problem(path)
    if problem is None:
        if not path.exists():
            problem = f"{_shown(path)} does not exist"
        elif not path.is_file():
            problem = f"{_shown(path)} is not a regular file"
        elif not os.access(path, os.R_OK):
            problem = f"{_shown(path)} cannot be read (permission)"
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return path


def _existing_dir_problem(path: Path, what: str, marker: str) -> str | None:
    problem = path_problem(path)
    if problem is not None:
        return problem
    if not path.exists():
        return f"{_shown(path)} does not exist; expected {what}"
    if not path.is_dir():
        return f"{_shown(path)} is a file; expected {what} (a directory)"
    if not (path / marker).is_file():
        return f"{_shown(path)} is not {what} (it has no {marker})"
    return None


RUN_DIR_MARKER = "config.yaml"
"""The file every run directory of ``train/ppo.py`` has (``runs.layout.CONFIG_FILE``)."""
EXPORT_MARKER = "manifest.json"
"""The file every export directory has (``export.manifest``)."""


def run_dir_in(text: str) -> Path:
    """argparse type of a run directory to read (``--run-dir RUN``): an existing directory
    with a ``config.yaml`` (what is in it is checked by its loader)."""
    path = _text(text)
    problem = _existing_dir_problem(path, "a run directory of train/ppo.py", RUN_DIR_MARKER)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return path


SWEEP_DIR_MARKER = "sweep.json"
"""The file every sweep directory of ``train/sweep.py`` has (``training.sweep_dir.SWEEP_FILE``)."""


def sweep_dir_in(text: str) -> Path:
    """argparse type of a sweep directory to read: an existing directory with a
    ``sweep.json`` (what is in it is checked by its loader)."""
    path = _text(text)
    problem = _existing_dir_problem(path, "a sweep directory of train/sweep.py", SWEEP_DIR_MARKER)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return path


def export_dir_in(text: str) -> Path:
    """argparse type of an export directory to read (``--policy DIR``): an existing
    directory with a ``manifest.json``."""
    path = _text(text)
    problem = _existing_dir_problem(path, "an export directory", EXPORT_MARKER)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return path


def file_stem(*suffixes: str):
    """argparse type of a file name stem (``--prefix``): a plain name, no ``/``, not ``.``
    or ``..``, no control character, and short enough that ``stem + suffix`` fits in
    :data:`NAME_MAX` bytes for each of ``suffixes``."""
    longest = max((len(os.fsencode(s)) for s in suffixes), default=0)

    def parse(text: str) -> str:
        allowed = f"a file name stem of 1 to {NAME_MAX - longest} bytes without '/'"
        if not text or text in (".", "..") or "/" in text or "\0" in text:
            raise argparse.ArgumentTypeError(f"{_shown(text)} is not allowed; expected {allowed}")
        if any(ord(c) < 32 or ord(c) == 127 for c in text):
            raise argparse.ArgumentTypeError(
                f"{_shown(text)} contains a control character; expected {allowed}"
            )
        try:
            size = len(os.fsencode(text))
        except UnicodeError:
            raise argparse.ArgumentTypeError(
                f"{_shown(text)} cannot be a file name here; expected {allowed}"
            ) from None
        if size + longest > NAME_MAX:
            raise argparse.ArgumentTypeError(
                f"{size} bytes is too long; expected {allowed} (the outputs add "
                f"{', '.join(suffixes)})"
            )
        return text

    parse.__name__ = "file name stem"
    return parse


@contextlib.contextmanager
def output_directory(path: Path) -> Iterator[Path]:
    """Create ``path`` (and missing parents) for the writes in the block; if the block
    raises, remove the directories it created (with what was written into them)."""
    chain = (path.absolute(), *path.absolute().parents)
    created = [p for p in chain if not p.exists()]
    path.mkdir(parents=True, exist_ok=True)
    try:
        yield path
    except BaseException:
        if created:
            shutil.rmtree(created[-1], ignore_errors=True)
        raise


def rename_fields(message: str, flags: Mapping[str, str]) -> str:
    """``message`` with every config field name of ``flags`` replaced by its flag."""
    for field, flag in flags.items():
        message = re.sub(rf"\b{re.escape(field)}\b", flag, message)
    return message


@contextlib.contextmanager
def flag_errors(parser: argparse.ArgumentParser, flags: Mapping[str, str]) -> Iterator[None]:
    """Turn a config's ``ValueError`` in the block into ``parser.error`` (exit status 2),
    with the config's field names replaced by the flags (``speed_max_mps`` -> ``--speed-max``)."""
    try:
        yield
    except ValueError as error:
        parser.error(rename_fields(str(error), flags))


def check_list(
    parser: argparse.ArgumentParser, flag: str, values: Sequence[float], max_count: int
) -> None:
    """Exit 2 unless ``values`` (of a ``nargs="+"`` flag) are at most ``max_count`` and
    distinct."""
    if len(values) > max_count:
        parser.error(f"{flag} takes at most {max_count} values; got {len(values)}")
    repeated = sorted({v for v in values if list(values).count(v) > 1})
    if repeated:
        listed = ", ".join(_number(v) for v in repeated)
        parser.error(f"{flag} repeats {listed}; give each value once")


def key_value_pairs(items: Sequence[str], flag: str = "--env-kwargs") -> dict[str, str]:
    """``["key=value", ...]`` -> ``{"key": "value"}``; ValueError naming ``flag`` on a
    malformed item or a key given twice."""
    pairs: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"{flag} {bounded_text(repr(item))}: expected KEY=VALUE")
        if key in pairs:
            raise ValueError(f"{flag}: {bounded_text(repr(key))} is given twice")
        pairs[key] = value
    return pairs


def add_walk_flags(
    parser: argparse.ArgumentParser, *, accel: bool = True, steady_cycles: bool = False
) -> None:
    """``--mass``, ``--speed``, ``--speed-min``, ``--speed-max`` (and ``--accel``,
    ``--steady-cycles`` when asked) with their bounds in ``--help``."""
    derived = "default: derived from --mass by dynamic similarity"
    parser.add_argument(
        "--mass",
        type=MASS_KG,
        default=WalkerConfig.mass_kg,
        help=f"total mass [kg], {MASS_KG.allowed} (default %(default)s)",
    )
    parser.add_argument(
        "--speed",
        type=SPEED_MPS,
        default=None,
        help=f"initial target speed [m/s], {SPEED_MPS.allowed} and a walk for the mass "
        f"(Froude <= 0.5); {derived} (0.8 m/s at 30 kg, 0.40 at 0.5 kg)",
    )
    parser.add_argument(
        "--speed-min",
        type=SPEED_MPS,
        default=None,
        help=f"lowest target speed [m/s], {SPEED_MPS.allowed}; {derived} (0.5 m/s at 30 kg), "
        "lowered to --speed if that is below",
    )
    parser.add_argument(
        "--speed-max",
        type=SPEED_MPS,
        default=None,
        help=f"highest target speed [m/s], {SPEED_MPS.allowed} and a walk for the mass; "
        f"{derived} (1.0 m/s at 30 kg), raised to --speed if that is above",
    )
    if accel:
        parser.add_argument(
            "--accel",
            type=ACCEL_MPS2,
            default=GaitConfig.accel_mps2,
            help=f"average acceleration of the ramp [m/s^2], {ACCEL_MPS2.allowed} "
            "(default %(default)s)",
        )
    if steady_cycles:
        parser.add_argument(
            "--steady-cycles",
            type=STEADY_CYCLES,
            default=GaitConfig.steady_cycles,
            help=f"cycles at the initial speed before the ramp, {STEADY_CYCLES.allowed} "
            "(default %(default)s)",
        )


def walk_configs(
    parser: argparse.ArgumentParser, args: argparse.Namespace, **walker: Any
) -> tuple[WalkerConfig, ResolvedGait]:
    """The ``WalkerConfig`` (``--mass`` and ``walker`` keywords) and the resolved
    ``GaitConfig`` of the walk flags, on the :data:`WALK_SPEED_PROFILE`; a value the configs
    refuse exits 2 naming its flag."""
    with flag_errors(parser, WALK_FLAGS):
        walker_cfg = WalkerConfig(mass_kg=args.mass, **walker)
        gait = GaitConfig(
            speed_mps=args.speed,
            accel_mps2=getattr(args, "accel", GaitConfig.accel_mps2),
            speed_min_mps=args.speed_min,
            speed_max_mps=args.speed_max,
            steady_cycles=getattr(args, "steady_cycles", GaitConfig.steady_cycles),
            speed_profile=WALK_SPEED_PROFILE,
        ).resolved(walker_cfg.leg_length_m, STANDARD_GRAVITY_MPS2)
    return walker_cfg, gait


def require_native(parser: argparse.ArgumentParser, why: str) -> None:
    """Exit 2 with the reason if the compiled controller cannot be used here."""
    error = native.load_error()
    if error is not None:
        parser.error(
            f"the compiled controller (tendon_walker_env.sim._native) is not available ({error}); "
            f"it is built by `pip install -e .` with a C compiler; {why}"
        )
