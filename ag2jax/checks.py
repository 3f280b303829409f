"""Small input checks shared by the config dataclasses and CLIs."""

from __future__ import annotations

from typing import Any


def is_positive_int(v: Any, int_types: tuple[type, ...] = (int,)) -> bool:
    """True for an integer ``v >= 1`` of one of ``int_types``; bools are never integers here."""
    return not isinstance(v, bool) and isinstance(v, int_types) and v >= 1
