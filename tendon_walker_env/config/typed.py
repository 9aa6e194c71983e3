"""Typed loading of plain YAML values into the frozen configs: :func:`check_type` checks (and
converts: ints as floats, lists as tuples) one value against a type annotation,
:func:`from_mapping` builds a dataclass from a mapping of its fields (an unknown key or a
value of the wrong type raises ``ValueError`` naming it, the value and what is expected), and
:func:`plain` turns a config's ``asdict`` back into plain YAML values."""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from collections.abc import Mapping
from typing import Any

from tendon_walker_env._validate import short_repr


def is_optional(kind: Any) -> bool:
    return typing.get_origin(kind) in (types.UnionType, typing.Union) and type(None) in (
        typing.get_args(kind)
    )


_NUMBER_STRING = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def check_type(where: str, value: Any, kind: Any) -> Any:
    """``value`` if it has type ``kind`` (ints accepted as floats, lists as tuples), converted;
    else ``ValueError`` naming ``where``, the value and the expected type."""

    def wrong(expected: str) -> ValueError:
        hint = ""
        if isinstance(value, str) and _NUMBER_STRING.fullmatch(value.strip()):
            hint = " (YAML reads an exponent without a decimal point, e.g. 3e-4, as a string: "
            hint += "write 3.0e-4)"
        return ValueError(
            f"{where}={short_repr(value)} has type {type(value).__name__}; expected "
            f"{expected}{hint}"
        )

    if kind is Any:
        return value
    if is_optional(kind):
        if value is None:
            return None
        (kind,) = (a for a in typing.get_args(kind) if a is not type(None))
    if kind is bool:
        if isinstance(value, bool):
            return value
        raise wrong("true or false")
    if kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise wrong("an integer")
    if kind is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        raise wrong("a number")
    if kind is str:
        if isinstance(value, str):
            return value
        raise wrong("a string")
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise wrong("a list")
        if args[-1] is Ellipsis:
            return tuple(check_type(f"{where}[{i}]", v, args[0]) for i, v in enumerate(value))
        if len(value) != len(args):
            raise wrong(f"a list of {len(args)}")
        return tuple(
            check_type(f"{where}[{i}]", v, a)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin is dict:
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise wrong("a mapping with string keys")
        return dict(value)
    if isinstance(kind, type) and dataclasses.is_dataclass(kind):  # a dataclass, not one's instance
        return from_mapping(kind, value, where)
    raise TypeError(f"{where}: unsupported field type {kind}")  # a bug in this module


def from_mapping(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, Mapping):
        raise ValueError(
            f"{where}={short_repr(data)} has type {type(data).__name__}; expected a mapping"
        )
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = [key for key in data if key not in hints]
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {short_repr(unknown)[1:-1]}; allowed: {', '.join(names)}"
        )
    values = {key: check_type(f"{where}.{key}", value, hints[key]) for key, value in data.items()}
    return cls(**values)


def plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [plain(item) for item in value]
    return value
