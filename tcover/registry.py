"""Solvers found by name through the ``tcover.solvers`` entry-point group, loaded lazily.

Built-in solvers are registered the same way (``pyproject.toml``), so a third-party package
adds one by declaring an entry point ``name = "package.module:SolverClass"``.  A solver module
is imported only when that solver is asked for (or listed).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from functools import cache
from importlib.metadata import EntryPoint, entry_points

from tcover.errors import InputError
from tcover.solver import Solver

GROUP = "tcover.solvers"


def _entry_points() -> dict[str, EntryPoint]:
    return {ep.name: ep for ep in entry_points(group=GROUP)}


def solver_names() -> list[str]:
    """Names of the registered solvers, sorted."""
    return sorted(_entry_points())


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """``"; did you mean 'pdv'?"`` for the nearest of ``choices`` (``difflib``), or ``""``."""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def check_solver_name(name: str) -> None:
    """Refuse a name no solver is registered under, suggesting the nearest one
    (``--solver: unknown solver 'pvd'; did you mean 'pdv'? (registered: ...)``).  Reads the
    entry points only: no solver module is imported.

    Raises
    ------
    InputError
        Naming ``--solver``.
    """
    names = solver_names()
    if name not in names:
        raise InputError("solver", f"unknown solver {name!r}{did_you_mean(name, names)} "
                         f"(registered: {', '.join(names) or 'none'})")


@cache
def get_solver(name: str) -> Solver:
    """The solver registered as ``name`` (an instance of its class).

    Raises
    ------
    InputError
        If no solver has that name, or what is registered is not a solver.
    """
    points = _entry_points()
    if name not in points:
        raise InputError("solver", f"unknown solver {name!r} (registered: "
                         f"{', '.join(sorted(points)) or 'none'})")
    target = points[name].load()
    solver = target() if isinstance(target, type) else target
    if not isinstance(solver, Solver) or solver.name != name:
        raise InputError("solver", f"entry point {name!r} ({points[name].value}) is not a "
                         "tcover solver of that name")
    return solver
