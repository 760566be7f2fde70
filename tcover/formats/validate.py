"""Typed getters for JSON objects whose errors name the key path and the reason.

Shared by the instance, solution and suite file formats: every refusal is an
:class:`~tcover.errors.InputError` such as ``outposts[1].x: must be a number, not a string``.
:func:`load_json` parses the text itself, refusing what :func:`json.loads` would take silently
(a repeated key: the last would win) or crash on (nesting deep enough to exhaust the stack).
"""

from __future__ import annotations

import json
import math
from typing import Any

from tcover.errors import InputError

#: Deepest nesting of arrays and objects accepted in a JSON file.  tcover's formats need at most
#: five levels (a solution's flight points); this leaves room for solver statistics while
#: keeping every later recursive step (copying, merging, writing) far from Python's stack limit.
MAX_JSON_DEPTH = 64


class _RepeatedKeys(dict):
    """A JSON object in which the key ``repeated`` appeared more than once."""

    repeated: str


def _too_deep(data: Any, limit: int) -> bool:
    """Whether arrays and objects nest more than ``limit`` levels (iterative: no recursion)."""
    level, depth = [data], 0
    while level:
        level = [v for v in level if isinstance(v, (list, dict))]
        if not level:
            return False
        depth += 1
        if depth > limit:
            return True
        level = [child for v in level for child in (v.values() if isinstance(v, dict) else v)]
    return False


def _path_of(data: Any, target: dict) -> str:
    """The key path of the object ``target`` inside ``data`` (found by identity)."""
    stack: list[tuple[Any, str]] = [(data, "")]
    while stack:
        value, path = stack.pop()
        if value is target:
            return path
        if isinstance(value, dict):
            stack.extend((v, join_key(path, k)) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, join_key(path, k)) for k, v in enumerate(value))
    return ""


def load_json(text: str, source: str) -> Any:
    """Parse JSON text as one of tcover's files.

    Parameters
    ----------
    text
        The file's text.
    source
        What the file is called in messages (its path, usually).

    Raises
    ------
    InputError
        For text that is not JSON (naming ``source``, line and column), nesting deeper than
        :data:`MAX_JSON_DEPTH` (naming ``source``), or a key repeated in one object (naming the
        key's path: which of the two values was meant cannot be known).
    """
    repeated: list[_RepeatedKeys] = []

    def object_from(pairs: list[tuple[str, Any]]) -> dict:
        obj = dict(pairs)
        if len(obj) == len(pairs):
            return obj
        seen: set[str] = set()
        flagged = _RepeatedKeys(obj)
        flagged.repeated = next(k for k, _ in pairs if k in seen or seen.add(k))
        repeated.append(flagged)
        return flagged

    try:
        data = json.loads(text, object_pairs_hook=object_from)
    except json.JSONDecodeError as exc:
        raise InputError(source, f"not valid JSON ({exc.msg} at line {exc.lineno}, column "
                         f"{exc.colno})") from None
    except RecursionError:
        raise InputError(source, f"is nested too deeply (more than {MAX_JSON_DEPTH} levels of "
                         "arrays and objects)") from None
    except ValueError as exc:  # an integer with more digits than Python converts
        raise InputError(source, f"not valid JSON ({str(exc).split(':')[0]})") from None
    if _too_deep(data, MAX_JSON_DEPTH):
        raise InputError(source, f"is nested too deeply (more than {MAX_JSON_DEPTH} levels of "
                         "arrays and objects)")
    if repeated:
        first = repeated[-1] if len(repeated) == 1 else _first_by_path(data, repeated)
        raise InputError(join_key(_path_of(data, first), first.repeated),
                         "duplicate key (a key may appear only once in an object)")
    return data


def _first_by_path(data: Any, flagged: list[_RepeatedKeys]) -> _RepeatedKeys:
    """Of several objects with repeated keys, the one whose path sorts first (deterministic)."""
    return min(flagged, key=lambda obj: _path_of(data, obj))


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


def show_number(value: int | float) -> str:
    """A number for a message: ``%g`` for floats, integers in full unless very long."""
    if isinstance(value, int):
        digits = str(abs(value))
        if len(digits) <= 20:
            return str(value)
        return f"{'-' if value < 0 else ''}{digits[0]}.{digits[1:3]}e+{len(digits) - 1}"
    return f"{value:g}"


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


def _as_float(value: int | float) -> float:
    """A JSON number as a float; an integer beyond the double range becomes ``±inf``."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""


def check_range(value: float, where: str, *, positive: bool = False, nonnegative: bool = False,
                minimum: float | None = None, maximum: float | None = None,
                unit: str = "") -> float:
    """Refuse a non-finite ``value`` or one outside its sane range, naming ``where``.

    ``positive``/``nonnegative`` say so; ``minimum``/``maximum`` (inclusive, in ``unit``) are the
    range a real use can need, so that absurd magnitudes (``1e308``, ``5e-324``) are refused
    with the range instead of overflowing later.
    """
    if math.isnan(value):
        raise InputError(where, "must be a number, not NaN")
    if positive and value <= 0:
        raise InputError(where, f"must be positive, got {value:g}")
    if nonnegative and value < 0:
        raise InputError(where, f"must not be negative, got {value:g}")
    if minimum is not None and value < minimum:
        raise InputError(where, f"must be at least {minimum:g}{_unit(unit)}, got {value:g}")
    if maximum is not None and value > maximum:
        raise InputError(where, f"must be at most {maximum:g}{_unit(unit)}, got {value:g}")
    if not math.isfinite(value):
        raise InputError(where, "must be finite")
    return value


def number(obj: dict, key: str, path: str, default: Any = ..., *, positive: bool = False,
           nonnegative: bool = False, nullable: bool = False, minimum: float | None = None,
           maximum: float | None = None, unit: str = "") -> float | None:
    """A finite number at ``key`` (``default`` if absent; ``...`` = required), within
    ``[minimum, maximum]`` when given (see :func:`check_range`)."""
    value, fallback = _lookup(obj, key, path, default, nullable)
    if value is _ABSENT:
        return fallback
    where = join_key(path, key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(where, f"must be a number, not {type_name(value)}")
    return check_range(_as_float(value), where, positive=positive, nonnegative=nonnegative,
                       minimum=minimum, maximum=maximum, unit=unit)


def integer(obj: dict, key: str, path: str, default: Any = ..., *, minimum: int | None = None,
            maximum: int | None = None, nullable: bool = False) -> int | None:
    """An integer at ``key`` (a float with an integer value is accepted), at least ``minimum``
    and at most ``maximum`` when given."""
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
        raise InputError(where, f"must be at least {minimum}, got {show_number(value)}")
    if maximum is not None and value > maximum:
        raise InputError(where, f"must be at most {maximum}, got {show_number(value)}")
    return value


def pair(value: Any, where: str, *, positive: bool = False, minimum: float | None = None,
         maximum: float | None = None, unit: str = "") -> tuple[float, float]:
    """A number (used for both) or a list of two numbers, each within ``[minimum, maximum]``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value, value]
    if not (isinstance(value, list) and len(value) == 2):
        raise InputError(where, f"must be a number or a list of two numbers, not {type_name(value)}")
    out = []
    for k, item in enumerate(value):
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            raise InputError(f"{where}[{k}]", "must be a finite number")
        item = _as_float(item)
        if positive and item <= 0:
            raise InputError(f"{where}[{k}]", f"must be positive, got {item:g}")
        if not math.isfinite(item) and minimum is None and maximum is None:
            raise InputError(f"{where}[{k}]", "must be a finite number")
        out.append(check_range(item, f"{where}[{k}]", minimum=minimum, maximum=maximum,
                               unit=unit))
    return out[0], out[1]
