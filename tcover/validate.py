"""Typed getters for JSON objects whose errors name the key path and the reason.

Shared by the instance and solution file formats: every refusal is an
:class:`~tcover.errors.InputError` such as ``outposts[1].x: must be a number, not a string``.
"""

from __future__ import annotations

import math
from typing import Any

from tcover.errors import InputError


def check_keys(obj: Any, path: str, allowed: tuple[str, ...], required: tuple[str, ...] = (),
               root: str = "instance"):
    """Refuse a non-object, an unknown key or a missing required key at ``path``."""
    if not isinstance(obj, dict):
        raise InputError(path or root, f"must be an object, not {type_name(obj)}")
    for key in obj:
        if key not in allowed:
            raise InputError(join_key(path, key), f"unknown key (expected one of {', '.join(allowed)})")
    for key in required:
        if key not in obj:
            raise InputError(join_key(path, key), "missing required key")


def join_key(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def type_name(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


_ABSENT = object()


def _lookup(obj: dict, key: str, path: str, default: Any, nullable: bool):
    """The value at ``key``, or ``_ABSENT`` with the default to return instead."""
    if key not in obj:
        if default is ...:
            raise InputError(join_key(path, key), "missing required key")
        return _ABSENT, default
    if obj[key] is None and nullable:
        return _ABSENT, None
    return obj[key], None


def number(obj: dict, key: str, path: str, default: Any = ..., *, positive: bool = False,
           nonnegative: bool = False, nullable: bool = False) -> float | None:
    """A finite number at ``key`` (``default`` if absent; ``...`` = required)."""
    value, fallback = _lookup(obj, key, path, default, nullable)
    if value is _ABSENT:
        return fallback
    where = join_key(path, key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(where, f"must be a number, not {type_name(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(where, "must be finite")
    if positive and value <= 0:
        raise InputError(where, f"must be positive, got {value:g}")
    if nonnegative and value < 0:
        raise InputError(where, f"must not be negative, got {value:g}")
    return value


def integer(obj: dict, key: str, path: str, default: Any = ..., *, minimum: int | None = None,
            nullable: bool = False) -> int | None:
    """An integer at ``key`` (a float with an integer value is accepted)."""
    value, fallback = _lookup(obj, key, path, default, nullable)
    if value is _ABSENT:
        return fallback
    where = join_key(path, key)
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise InputError(where, f"must be an integer, not {type_name(value)}")
    if minimum is not None and value < minimum:
        raise InputError(where, f"must be at least {minimum}, got {value}")
    return value


def pair(value: Any, where: str, *, positive: bool = False) -> tuple[float, float]:
    """A number (used for both) or a list of two numbers."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value, value]
    if not (isinstance(value, list) and len(value) == 2):
        raise InputError(where, f"must be a number or a list of two numbers, not {type_name(value)}")
    out = []
    for k, item in enumerate(value):
        if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
            raise InputError(f"{where}[{k}]", "must be a finite number")
        if positive and item <= 0:
            raise InputError(f"{where}[{k}]", f"must be positive, got {item:g}")
        out.append(float(item))
    return out[0], out[1]
