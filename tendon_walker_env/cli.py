"""Argument types and checks shared by the command-line scripts in ``eval/`` and ``bench/``.

A bad flag ends a script with exit status 2 and one line naming the flag and what is
allowed, before any simulation runs and before anything is written:

- ``finite_float`` / ``bounded_int``: argparse types that refuse non-finite numbers and
  values outside a stated range (the range is part of each flag's ``--help``);
- ``output_dir``: the ``--out`` type; refuses an existing file, a path under a file and a
  location that cannot be written (probed without leaving anything behind), and
  ``output_directory`` creates the directory only for the writes at the end, removing what
  it created if they fail;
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
from tendon_walker_env.sim import native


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
        if text.isdigit():
            return int(text)
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; expected {allowed}")

    parse.__name__ = "checkpoint"  # argparse names the type in some messages
    return parse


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

WALK_FLAGS = {
    "mass_kg": "--mass",
    "speed_mps": "--speed",
    "speed_min_mps": "--speed-min",
    "speed_max_mps": "--speed-max",
    "accel_mps2": "--accel",
    "steady_cycles": "--steady-cycles",
}
"""Config field -> the flag that sets it, for error messages."""


def output_dir_problem(path: Path) -> str | None:
    """Why ``path`` cannot be (made into) a directory to write to, or None if it can.

    Probes writability by creating and removing a temporary entry, so a read-only file
    system or a permission is found even where ``os.access`` would say yes (as root).
    """
    if path.is_symlink() and not path.exists():
        return f"'{path}' is a broken symbolic link; expected a directory"
    if path.exists():
        if not path.is_dir():
            return f"'{path}' is an existing file; expected a directory (existing or new)"
        try:
            with tempfile.TemporaryFile(dir=path):
                pass
        except OSError as error:
            return f"'{path}' is not writable ({error.strerror})"
        return None
    ancestor = next(p for p in path.absolute().parents if p.exists() or p == p.parent)
    if not ancestor.is_dir():
        return f"'{path}' is under '{ancestor}', which is a file; expected a directory"
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".tendon-walker-probe-", dir=ancestor))
    except OSError as error:
        return (
            f"cannot create '{path}': no directory can be made in '{ancestor}' ({error.strerror})"
        )
    return None


def output_dir(text: str) -> Path:
    """argparse type of ``--out``: a directory that exists and is writable, or can be made."""
    path = Path(text)
    problem = output_dir_problem(path)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return path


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
