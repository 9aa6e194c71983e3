"""Argument checks shared by every config: one wording for every error.

Each check raises ``ValueError`` naming the field, the value it got and what is
allowed, so a bad flag or keyword is caught where it enters, never deep inside
the simulation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np


def short_repr(value: object, limit: int = 200) -> str:
    """``repr(value)`` of at most about ``limit`` characters, on one line, built without the
    whole repr of a huge or deeply nested value (so an error message stays small)."""
    import reprlib

    short = reprlib.Repr()
    short.maxlevel, short.maxstring, short.maxother, short.maxlong = 3, limit, limit, 40
    short.maxlist = short.maxtuple = short.maxdict = short.maxset = 8
    text = " ".join(short.repr(value).splitlines())
    return text if len(text) <= limit else f"{text[:limit]}..."


REAL_TYPES = (int, float, np.integer, np.floating)
"""What a real-valued field accepts; ``bool`` (an ``int`` subclass) is refused separately."""


def check_finite(name: str, value: float) -> float:
    """Return ``value`` as float, or raise unless it is a finite int or float.

    Strings (even ``"30"``), ``None``, booleans, complex numbers and sequences are refused
    here rather than converted, so that a wrong type fails where it enters, naming the field.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, REAL_TYPES):
        raise ValueError(
            f"{name}={value!r} is not a real number ({type(value).__name__}); "
            "expected a finite int or float"
        )
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range
        number = math.inf
    if not math.isfinite(number):
        raise ValueError(f"{name}={value!r} is not finite; expected a finite real")
    return number


def check_range(
    name: str,
    value: float,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
) -> float:
    """Return ``value`` as float, or raise if it lies outside the stated interval."""
    number = check_finite(name, value)
    below = number < low if low_inclusive else number <= low
    above = number > high if high_inclusive else number >= high
    if below or above:
        left = "[" if low_inclusive else "("
        right = "]" if high_inclusive else ")"
        raise ValueError(
            f"{name}={value!r} is outside the allowed range {left}{low}, {high}{right}"
        )
    return number


def check_positive(name: str, value: float) -> float:
    """Return ``value`` as float, or raise unless it is finite and > 0."""
    return check_range(name, value, 0.0, math.inf, low_inclusive=False)


def check_non_negative(name: str, value: float) -> float:
    """Return ``value`` as float, or raise unless it is finite and >= 0."""
    return check_range(name, value, 0.0, math.inf)


def check_choice(name: str, value: object, allowed: Iterable[object]) -> object:
    """Return ``value``, or raise if it is not one of ``allowed``."""
    options = tuple(allowed)
    if value not in options:
        listed = ", ".join(repr(option) for option in options)
        raise ValueError(f"{name}={value!r} is not allowed; expected one of {listed}")
    return value


def check_int_range(name: str, value: int, low: int, high: int | None = None) -> int:
    """Return ``value`` as int, or raise unless it is an integer (not a bool) in [low, high]."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name}={value!r} is not an integer ({type(value).__name__})")
    value = int(value)
    if value < low or (high is not None and value > high):
        upper = "inf" if high is None else str(high)
        raise ValueError(f"{name}={value!r} is outside the allowed range [{low}, {upper}]")
    return value
