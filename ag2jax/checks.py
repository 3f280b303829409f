"""Small input checks shared by the config dataclasses and CLIs: positive ints, the annotated
types of a dataclass's fields, unknown keys."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from typing import Any


def is_positive_int(v: Any, int_types: tuple[type, ...] = (int,)) -> bool:
    """True for an integer ``v >= 1`` of one of ``int_types``; bools are never integers here."""
    return not isinstance(v, bool) and isinstance(v, int_types) and v >= 1


def type_ok(v: Any, tp: Any) -> bool:
    """Whether ``v`` has the annotated type ``tp`` (bool is not a number; floats finite)."""
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        return any(type_ok(v, a) for a in typing.get_args(tp))
    if tp is type(None):
        return v is None
    if tp is bool:
        return isinstance(v, bool)
    if tp is int:
        return isinstance(v, int) and not isinstance(v, bool)
    if tp is float:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if origin is tuple:
        item = typing.get_args(tp)[0]
        return isinstance(v, (tuple, list)) and all(type_ok(x, item) for x in v)
    return isinstance(v, tp) if isinstance(tp, type) else True


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if tp is type(None):
        return "null"
    if origin is tuple:
        return f"a list of {_type_name(typing.get_args(tp)[0]).removeprefix('an ')}s"
    return {bool: "true or false", int: "an int", float: "a number", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


def check_field_types(obj: Any, where: str) -> None:
    """A ValueError naming the first field of dataclass ``obj`` whose value does not have its
    annotated type (so a bad config value fails at load time, in one line)."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if not type_ok(v, hints[f.name]):
            raise ValueError(f"{where}{f.name} must be {_type_name(hints[f.name])}, got {v!r}")


def reject_unknown_keys(cls: type, d: Mapping[str, Any], where: str) -> None:
    """A ValueError naming the keys of ``d`` that are not fields of dataclass ``cls``."""
    valid = sorted(f.name for f in dataclasses.fields(cls))
    bad = sorted(set(d) - set(valid))
    if bad:
        raise ValueError(f"{where}: unknown key(s) {bad}; valid keys: {valid}")
