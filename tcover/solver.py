"""What a solver is: a small protocol that plug-ins match without inheriting (docs/design.md §12).

A solver takes the built :class:`~tcover.model.problem.Problem`, the number of UAVs, its parameters, a
seed and a time limit, and returns for each UAV the ordered candidate viewpoints it visits.  It
never computes geometry: :mod:`tcover.solve` turns the orders into flight polylines, lengths and
coverage.  Solvers declare what they support and their parameters, so the CLI can refuse what a
solver cannot do before running it.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from tcover.errors import InputError

#: Statuses a solver may report.  ``feasible``: every coverable target is seen; ``optimal``: and
#: proven shortest; ``time_limit``: stopped by the time limit, the best plan so far (it may not
#: see everything); ``partial``: a plan within a fleet's limits (endurance, length, sorties) that
#: cannot see everything, the rest counted in ``coverage.unreached``; ``infeasible``: the solver
#: established that it cannot see every coverable target (its length is reported as ``inf``).
STATUSES = ("feasible", "optimal", "time_limit", "partial", "infeasible")

#: What an exact solver's optimum and lower bound range over, recorded in its statistics as
#: ``optimal_on``: plans whose flights follow tcover's hidden flight graph (its 16-neighbour
#: segments at its altitude levels, each proven hidden at every point), not every hidden flight
#: a UAV could fly.
BOUND_SCOPE = "tcover's flight graph"


@dataclass(frozen=True)
class Capabilities:
    """What a solver supports.

    ``cones``: viewing cones; ``starts``: user-given start positions; ``exact``: it proves
    optimality (and lower bounds).  The mission model of a ``fleet`` section (docs/design.md §14):
    ``launch``: launch sites (several UAVs may share a site and a component); ``returns``:
    sorties that end where they took off; ``endurance``: a per-sortie limit on flight time or
    length; ``sorties``: more than one sortie per UAV; ``makespan``: the makespan objective.
    The mission fields default to ``False``, so a plug-in written before them still declares
    what it supports.
    """

    cones: bool
    starts: bool
    exact: bool
    launch: bool = False
    returns: bool = False
    endurance: bool = False
    sorties: bool = False
    makespan: bool = False

    #: Names in the order ``tcover solvers`` lists them.
    NAMES = ("cones", "starts", "exact", "launch", "returns", "endurance", "sorties", "makespan")

    def describe(self) -> str:
        return ", ".join(f"{name} {'yes' if getattr(self, name) else 'no'}" for name in self.NAMES)


def needed_capabilities(instance) -> list[tuple[str, str]]:
    """What an instance asks of a solver.

    Parameters
    ----------
    instance : tcover.formats.instance.Instance
        The instance as read (nothing built: the CLI refuses an unsupported one before the
        model).

    Returns
    -------
    list of (str, str)
        ``(capability, the key that asks)`` pairs, a capability being a field of
        :class:`Capabilities`.
    """
    need = []
    if instance.sensor.cones is not None:
        need.append(("cones", "viewing cones (sensor.cones)"))
    if instance.starts is not None:
        need.append(("starts", "start positions (starts)"))
    fleet = instance.fleet
    if fleet is not None:
        if fleet.launch is not None:
            need.append(("launch", "launch sites (fleet.launch)"))
        if fleet.return_to_launch:
            need.append(("returns", "sorties that return (fleet.return)"))
        if fleet.limited:
            need.append(("endurance", "a limit per sortie (fleet.endurance or max_length)"))
        if fleet.sorties > 1:
            need.append(("sorties", "several sorties per UAV (fleet.sorties)"))
        if fleet.objective == "makespan":
            need.append(("makespan", "the makespan objective (fleet.objective)"))
    return need


@dataclass(frozen=True)
class Param:
    """A solver parameter: its type (``float``, ``int`` or ``bool``), default and bounds."""

    name: str
    kind: type
    default: Any
    help: str
    low: float | None = None
    high: float | None = None

    def parse(self, text: str) -> Any:
        """The value of ``--param name=text``; :class:`InputError` if it does not fit."""
        where = f"param {self.name}"
        if self.kind is bool:
            if text.lower() in ("1", "true", "yes", "on"):
                return True
            if text.lower() in ("0", "false", "no", "off"):
                return False
            raise InputError(where, f"must be true or false, not {text!r}")
        try:
            value = self.kind(text)
        except ValueError:
            raise InputError(where, f"must be {'an integer' if self.kind is int else 'a number'}, "
                             f"not {text!r}") from None
        self.check(value)
        return value

    def check(self, value: Any) -> None:
        where = f"param {self.name}"
        if self.kind is not bool and not math.isfinite(value):
            raise InputError(where, "must be finite")
        if self.low is not None and value < self.low:
            raise InputError(where, f"must be at least {self.low:g}, got {value:g}")
        if self.high is not None and value > self.high:
            raise InputError(where, f"must be at most {self.high:g}, got {value:g}")


class ChoiceParam(Param):
    """A parameter that takes one of a few names (``Param`` knows numbers and booleans)."""

    def __init__(self, name: str, default: str, help: str, choices: tuple[str, ...]):
        super().__init__(name, str, default, help)
        object.__setattr__(self, "choices", tuple(choices))

    def parse(self, text: str) -> Any:
        self.check(text)
        return text

    def check(self, value: Any) -> None:
        if value not in self.choices:
            raise InputError(f"param {self.name}", f"must be one of {', '.join(self.choices)},"
                             f" not {value!r}")


@dataclass
class SolverResult:
    """What a solver returns.

    Attributes
    ----------
    routes
        One list per UAV of candidate indices in visiting order (after the UAV's start position,
        when the instance gives one); with ``sorties``, their concatenation.
    status
        One of :data:`STATUSES`.
    lower_bound
        A proven lower bound on the total length in metres, or ``None``.
    statistics
        Solver-specific figures (JSON-ready), recorded in the solution file.
    sorties
        For a fleet instance: one list per UAV of its sorties, each a list of candidate indices
        in visiting order (where each sortie takes off and lands follows from the fleet's rules,
        :mod:`tcover.model.missions`); ``None`` makes every UAV fly one sortie, its route.
    """

    routes: list[list[int]]
    status: str
    lower_bound: float | None = None
    statistics: dict[str, Any] = field(default_factory=dict)
    sorties: list[list[list[int]]] | None = None

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"unknown status {self.status!r}")
        if self.sorties is not None:
            flat = [[int(k) for sortie in uav for k in sortie] for uav in self.sorties]
            if flat != [[int(k) for k in route] for route in self.routes]:
                raise ValueError("routes must be the concatenation of each UAV's sorties")

    @classmethod
    def of_sorties(cls, sorties: list[list[list[int]]], status: str, **kwargs) -> SolverResult:
        """A result given by its sorties (empty sorties dropped); routes are their
        concatenation."""
        sorties = [[[int(k) for k in s] for s in uav if len(s)] for uav in sorties]
        return cls([[k for s in uav for k in s] for uav in sorties], status, sorties=sorties,
                   **kwargs)


@dataclass(frozen=True)
class Kernels:
    """Compiled code a solve runs, compiled (or loaded from numba's cache) before its clock.

    A solver declares what its own code needs in an optional ``kernels`` attribute, a tuple of
    these (none: a plug-in written without it still works, its kernels compile when first
    called, inside its time limit); :func:`tcover.kernels.solve_kernels` adds the model's, which
    every solve uses, and :func:`tcover.kernels.compile_kernels` compiles them.

    Attributes
    ----------
    name
        What the progress line calls them (``"alns kernels"``).
    signatures
        Given the built :class:`~tcover.model.problem.Problem`, the ``(dispatcher, argument
        types)`` pairs the solve will call from Python -- numba specialisations, exactly as
        the calls type their arguments (``tests/test_compile.py`` checks that a solve after
        :func:`~tcover.kernels.compile_kernels` compiles nothing).
    """

    name: str
    signatures: Callable[[Any], Iterable[tuple[Any, tuple]]]


@runtime_checkable
class Solver(Protocol):
    """A route planner for the built problem.

    Besides these members a solver may declare ``kernels``, a tuple of :class:`Kernels` its
    solve calls (read with ``getattr``, so it is optional): :func:`tcover.solve.solve`
    compiles them before the time limit's clock starts.
    """

    name: str
    description: str
    capabilities: Capabilities
    parameters: tuple[Param, ...]

    def available(self) -> bool:
        """Whether everything the solver needs is installed."""

    def solve(self, problem, uavs: int, params: Mapping[str, Any], seed: int,
              time_limit: float | None) -> SolverResult:
        """Plan routes for ``uavs`` UAVs on ``problem`` within ``time_limit`` seconds.

        The limit is for the whole call.  The same limit, and the user's interrupt (Ctrl-C),
        are also :func:`tcover.deadline.current` while the call runs: a solver polls it in its
        loops and returns its best plan so far (status ``time_limit``) once it has expired.
        The distance oracle raises :class:`~tcover.deadline.DeadlineExpired` when asked for new
        rows after that; a solver that lets it through is taken to have no plan at all.
        """


def resolve_params(solver: Solver, given: Mapping[str, Any] | Iterable[str] = ()) -> dict:
    """The solver's parameters with defaults filled in.

    ``given`` is either a mapping of values or ``name=value`` strings (``--param``).  Unknown
    names and values out of range raise :class:`InputError`.
    """
    declared = {p.name: p for p in solver.parameters}
    values = {p.name: p.default for p in solver.parameters}
    items = given.items() if isinstance(given, Mapping) else [_split(text) for text in given]
    for name, value in items:
        if name not in declared:
            known = ", ".join(declared) or "none"
            raise InputError(f"param {name}", f"{solver.name} has no such parameter (it has "
                             f"{known})")
        param = declared[name]
        if isinstance(value, str):
            value = param.parse(value)
        else:
            param.check(value)
        values[name] = value
    return values


def _split(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise InputError("param", f"expected name=value, got {text!r}")
    return name.strip(), value.strip()


def importable(module: str) -> bool:
    """Whether ``module`` can be imported (a solver's :meth:`Solver.available`)."""
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # a parent package is missing
        return False
