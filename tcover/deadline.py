"""One cooperative deadline per solve: its time limit and the user's interrupt (Ctrl-C).

A :class:`Deadline` is a point in time (``perf_counter``; ``inf`` without a limit) and an
interrupt flag.  It has *expired* when the time is past or an interrupt was asked for; the
solve then returns the best plan found so far with status ``time_limit``.  The clock only caps
the work: a run the deadline does not cut does exactly the same steps as one without it.

How it reaches the work:

* :func:`tcover.solve.solve` makes the solve's deadline (``--time-limit``, and the CLI's
  interrupt token as its parent) and makes it :func:`current` while the solver runs.  The
  solver's ``time_limit`` argument is the same limit in seconds, for plug-ins that know nothing
  of this module.
* Solvers poll ``current()`` in their loops (``expired()``), hand ``remaining()`` to the time
  limits of the libraries they call, and narrow it for a sub-step with :meth:`Deadline.within`
  (a heuristic's own cap): a narrowed deadline shares the interrupt flag of its parent.
* The distance oracle (:mod:`tcover.model.distances`) checks ``current()`` before each batch of
  Dijkstra rows and raises :class:`DeadlineExpired`; rows finished before stay cached.  Solvers
  catch it where a partial result still makes a plan.
* A blocking C call (HiGHS, CP-SAT) runs through :func:`wait_for`: in a worker thread while this
  thread waits, so that signal handlers run at once, and the library is told to stop (its own
  stop call) as soon as the deadline expires.  Libraries that keep the GIL (OR-Tools routing)
  are stopped from one of their callbacks instead.
* :func:`sigint_interrupts` turns the first Ctrl-C into an interrupt of a deadline (the second
  raises :class:`KeyboardInterrupt` as usual) and restores the previous handler afterwards.

A solver that finds the deadline expired must not report a misleading number: the plan it
returns is one it has (possibly seeing less than ``S_c``, which its coverage states), and a
lower bound only when one was proven.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")


class DeadlineExpired(Exception):
    """The deadline of the current solve passed, or an interrupt was asked for."""


class _Flag:
    """An interrupt flag shared by a deadline and the deadlines narrowed from it (a plain
    attribute: setting it from a signal handler takes no lock)."""

    __slots__ = ("raised",)

    def __init__(self):
        self.raised = False


class Deadline:
    """The time limit of a solve and its interrupt flag.

    Parameters
    ----------
    seconds
        Seconds from now (``None``: no time limit; an interrupt still expires it).
    parent
        A deadline this one narrows: it expires no later than the parent, and shares its
        interrupt flag and progress reporter.
    progress
        Called with a short text when the work enters a long stage (:meth:`note`); the CLI
        prints it on stderr.
    """

    def __init__(self, seconds: float | None = None, *, parent: Deadline | None = None,
                 progress: Callable[[str], Any] | None = None):
        now = time.perf_counter()
        end = math.inf if seconds is None else now + max(float(seconds), 0.0)
        self._flag = _Flag() if parent is None else parent._flag
        self.end = end if parent is None else min(end, parent.end)
        self.started = now
        if progress is None and parent is not None:
            progress = parent._progress
        self._progress = progress

    @property
    def limited(self) -> bool:
        """Whether there is a time limit (not only an interrupt flag)."""
        return math.isfinite(self.end)

    @property
    def interrupted(self) -> bool:
        """Whether an interrupt was asked for."""
        return self._flag.raised

    def interrupt(self) -> None:
        """Ask the work to stop now (safe in a signal handler and from any thread)."""
        self._flag.raised = True

    def expired(self) -> bool:
        """Past the time limit, or interrupted."""
        return self._flag.raised or time.perf_counter() >= self.end

    def remaining(self) -> float:
        """Seconds left (``inf`` without a limit, ``0`` once interrupted)."""
        if self._flag.raised:
            return 0.0
        return max(self.end - time.perf_counter(), 0.0)

    def seconds(self, cap: float | None = None) -> float | None:
        """The seconds a step may use: ``remaining()`` capped at ``cap``; ``None`` when there
        is neither a limit nor a cap."""
        left = self.remaining()
        if cap is not None:
            left = min(left, float(cap))
        return None if math.isinf(left) else left

    def within(self, seconds: float | None) -> Deadline:
        """A deadline at most ``seconds`` from now and no later than this one, sharing its
        interrupt flag (``None``: this one's end)."""
        return Deadline(seconds, parent=self)

    def note(self, stage: str) -> None:
        """Report that the work enters ``stage`` (``"cpsat: search"``), if anyone listens."""
        if self._progress is not None:
            self._progress(stage)

    def check(self) -> None:
        """Raise :class:`DeadlineExpired` if expired."""
        if self.expired():
            raise DeadlineExpired("interrupted" if self.interrupted else "time limit reached")


_CURRENT: contextvars.ContextVar[Deadline | None] = contextvars.ContextVar("tcover_deadline",
                                                                          default=None)


def current() -> Deadline:
    """The deadline of the solve running in this thread (an unlimited one outside a solve)."""
    return _CURRENT.get() or Deadline()


@contextlib.contextmanager
def active(deadline: Deadline) -> Iterator[Deadline]:
    """Make ``deadline`` :func:`current` inside the block (in this thread)."""
    token = _CURRENT.set(deadline)
    try:
        yield deadline
    finally:
        _CURRENT.reset(token)


def wait_for(call: Callable[[], T], stop: Callable[[], Any], deadline: Deadline | None = None,
             *, poll: float = 0.02, grace: float = 0.2) -> T:
    """``call()`` in a worker thread while this thread waits; ``stop()`` at once on an
    interrupt, and ``grace`` seconds after the time limit.

    For blocking C calls that release the GIL (HiGHS ``run``, CP-SAT ``solve``): this thread
    stays in Python, so a signal handler (Ctrl-C) runs at once and the library is stopped with
    its own call, returning its best result so far.  The library is given the remaining time
    as its own limit; stopping it a little after the deadline is the backstop for a library
    deaf to that limit, and leaves alone a run that its own limit ends.  An exception in this
    thread while waiting (a second Ctrl-C, SIGTERM) stops the call too, waits a few seconds for
    it and propagates.  Exceptions of ``call`` are re-raised here.
    """
    deadline = current() if deadline is None else deadline
    box: dict[str, Any] = {}
    context = contextvars.copy_context()
    # An Event, not Thread.join: a join cut short by an exception from a signal handler can
    # leave the thread looking finished while it still runs (and a process that exits with a
    # library's thread running aborts).
    done = threading.Event()

    def work():
        try:
            box["value"] = context.run(call)
        except BaseException as exc:  # noqa: BLE001 - handed to the waiting thread
            box["error"] = exc
        finally:
            done.set()

    threading.Thread(target=work, name="tcover-solver", daemon=True).start()
    stopped = False
    try:
        while not done.wait(poll):
            if not stopped and (deadline.interrupted
                                or time.perf_counter() >= deadline.end + grace):
                stopped = True
                stop()
    except BaseException:
        if not stopped:
            stop()
        done.wait(10.0)
        raise
    if "error" in box:
        raise box["error"]
    return box["value"]


@contextlib.contextmanager
def sigint_interrupts(deadline: Deadline) -> Iterator[Deadline]:
    """Inside the block the first SIGINT (Ctrl-C) interrupts ``deadline`` instead of raising;
    a second one raises :class:`KeyboardInterrupt` (stop at once, cleaning up on the way out).
    The previous handler is restored on leaving, however the block ends.  Outside the main
    thread (where Python cannot set handlers) the block runs with the handler unchanged."""
    if threading.current_thread() is not threading.main_thread():
        yield deadline
        return

    def handler(signum, frame):
        if deadline.interrupted:
            raise KeyboardInterrupt
        deadline.interrupt()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield deadline
    finally:
        # None: the handler was set from C (not by Python); Python's own handler is the one
        # that makes Ctrl-C clean up, so that is what comes back then.
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)
