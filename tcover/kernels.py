"""The compile stage of a solve: the numba kernels it calls, compiled before its clock starts.

A first run after install (or after a kernel changed) compiles every kernel it calls; compiled
inside a solver, that would spend the time limit.  :func:`tcover.solve.solve` therefore compiles
what the solve declares first -- the model's kernels (:data:`MODEL_KERNELS`) and the solver's own
(its optional ``kernels`` attribute, :class:`tcover.solver.Kernels`) -- with a progress line of
its own when numba really compiles; loading them from numba's cache takes milliseconds.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any

from numba.core import event

from tcover.model.coverage import kernel_signatures as coverage_signatures
from tcover.model.distances import kernel_signatures as distance_signatures
from tcover.model.problem import Problem
from tcover.solver import Kernels


def _model_signatures(problem: Problem) -> Iterable[tuple[Any, tuple]]:
    """The distance oracle's and the coverage's kernels."""
    yield from distance_signatures(problem.distances)
    yield from coverage_signatures(problem.visibility)


#: The model's kernels every solve calls: the distance oracle's searches, coverage with cones.
MODEL_KERNELS = Kernels("model kernels", _model_signatures)


def solve_kernels(solver) -> tuple[Kernels, ...]:
    """What a solve with ``solver`` compiles before its clock starts: :data:`MODEL_KERNELS`
    and the solver's own ``kernels`` (if it declares any)."""
    return (MODEL_KERNELS, *getattr(solver, "kernels", ()))


class _FirstCompile(event.Listener):
    """Says ``compiling <name>`` through ``progress`` when numba first compiles one of a set's
    signatures (not when they load from the cache)."""

    def __init__(self, name: str, progress: Callable[[str], Any] | None):
        self.name, self.progress = name, progress

    def on_start(self, _event) -> None:
        if self.progress is not None:
            self.progress(f"compiling {self.name} (first run after install; cached afterwards)")
            self.progress = None

    def on_end(self, _event) -> None:
        pass


def compile_kernels(kernels: Iterable[Kernels], problem: Problem,
                    progress: Callable[[str], Any] | None = None,
                    interrupted: Callable[[], bool] | None = None) -> float:
    """Compile every signature the kernels declare for ``problem``, or load it from numba's
    cache (``cache=True``: milliseconds); returns the seconds it took.

    ``progress`` is told once per set, when numba starts compiling one of its signatures (a
    first run after install, or after a kernel changed), not when they load from the cache.
    Once ``interrupted()`` is true (Ctrl-C) the rest is left to compile when called.
    """
    start = time.perf_counter()
    for kernel_set in kernels:
        with event.install_listener("numba:compile", _FirstCompile(kernel_set.name, progress)):
            for dispatcher, types in kernel_set.signatures(problem):
                if interrupted is not None and interrupted():
                    return time.perf_counter() - start
                if hasattr(dispatcher, "compile"):  # not a plain function (NUMBA_DISABLE_JIT,
                    dispatcher.compile(tuple(types))  # a test's stand-in): nothing to compile
    return time.perf_counter() - start
