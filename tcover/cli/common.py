"""What every ``tcover`` command shares: exit statuses, lines on stderr, durations, number
lists, and SIGTERM as an exception.  Light: the argument errors are answered before any of the
model's libraries load."""

from __future__ import annotations

import math
import signal
import sys
import threading

from tcover.errors import InputError

EXIT_OK, EXIT_INVALID, EXIT_BAD_INPUT = 0, 1, 2


def build_progress(stage: str) -> None:
    print(f"tcover: building {stage.replace('_', ' ')}...", file=sys.stderr, flush=True)


def warn(lines: list[str]) -> None:
    for line in lines:
        print(f"tcover: warning: {line}", file=sys.stderr, flush=True)


def clock(seconds: float) -> str:
    """``h:mm:ss`` for a duration in seconds."""
    whole = int(round(seconds))
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def floats(text: str, what: str, counts: tuple[int, ...]) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(what, f"expected numbers separated by commas, got {text!r}") from None
    if len(values) not in counts or not all(math.isfinite(v) for v in values):
        raise InputError(what, f"expected {' or '.join(map(str, counts))} finite numbers, "
                         f"got {text!r}")
    return values


#: The library names the parameter it refuses (``uavs``, ``time_limit``, ``param alpha``,
#: ``outpost 2``); the command line names the option that set it (the first of these a
#: command has and was given).
OPTIONS = {"uavs": ("--uavs",), "time_limit": ("--time-limit",), "solver": ("--solver", "--solvers"),
           "param": ("--param",), "scheduler": ("--scheduler",), "altitude": ("--altitude",),
           "format": ("--format",), "max_items": ("--max-items",), "origin": ("--origin",),
           "vertical_datum": ("--vertical-datum",), "outpost": ("--outpost",),
           "launch": ("--launch",)}


def as_option(exc: InputError, args) -> InputError:
    """``exc`` naming the command-line option instead of the library's parameter, when the
    command has that option and it was set (a ``uavs`` error with no ``--uavs`` given is about
    the instance's own ``uavs`` key and stays so)."""
    head, _, rest = exc.where.partition(" ")
    for flag in OPTIONS.get(head, ()):
        if getattr(args, flag[2:].replace("-", "_"), None) not in (None, [], ()):
            return InputError(flag + (f" {rest}" if rest else ""), exc.why)
    return exc


class Terminated(KeyboardInterrupt):
    """SIGTERM as an exception, so that everything on the way out cleans up (the atomic
    writer's temporary file, a bench's worker processes); exit status 143."""


def interrupt(signum, frame):
    raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt


def on_sigterm():
    """Make SIGTERM raise :class:`Terminated` (main thread only); returns what to restore."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.signal(signal.SIGTERM, interrupt)
    return signal.SIG_DFL if previous is None else previous
