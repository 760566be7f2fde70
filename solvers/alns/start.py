"""What both of ``alns``'s runs share (:mod:`solvers.alns`): the initial plans, each within its share
of a time limit, the polish's clock, whether a clock capped the solve, the fallback answer, and
the search's settings and statistics."""

from __future__ import annotations

from typing import Any

from solvers.alns_search.search import Settings
from solvers.decoupled_a import DecoupledASolver
from solvers.pdv import PDVSolver
from tcover import deadline
from tcover.deadline import Deadline
from tcover.solver import SolverResult, resolve_params

INITS = ("best", "pdv", "decoupled-a")
#: With a time limit, the second initial plan gets at most this share of the time left.
INIT_SHARE = 0.5
#: With a time limit, the set-exchange descent of the polish gets at most this share of the
#: time left.
POLISH_SHARE = 0.25


class Start:
    """What both of alns's runs share: the initial plans within their shares of the time
    limit, the polish's clock, whether a clock capped the solve, and the fallback answer
    (:mod:`solvers.alns`).

    Parameters
    ----------
    problem, uavs, params, seed
        As :meth:`ALNSSolver.solve` gets them (``params`` resolved).
    clock
        The solve's :class:`~tcover.deadline.Deadline` (active).
    """

    def __init__(self, problem, uavs, params, seed, clock):
        self.problem = problem
        self.uavs = uavs
        self.params = params
        self.seed = int(seed)
        self.clock = clock
        self.stats: dict[str, Any] = {}

    def initial_results(self) -> dict[str, SolverResult]:
        """The initial plans ``init`` asks for, by solver name, each within its share of the
        time limit (module docstring)."""
        which = self.params["init"]
        names = ["pdv", "decoupled-a"] if which == "best" else [which]
        out = {}
        for name in names:
            solver = PDVSolver() if name == "pdv" else DecoupledASolver()
            if not solver.available():
                continue
            given = {}
            if name == "decoupled-a":  # a solution count, not seconds, ends its search
                given = {"solutions": self.params["init_solutions"], "max_seconds": 1e6}
            # The first plan is the fallback, and the search needs one that sees everything:
            # it may use the whole limit.  A second one gets a share of what is left, so that
            # the search still runs (without a limit the share is unlimited too).
            clock = self.clock
            if out:
                clock = self.clock.within(INIT_SHARE * self.clock.remaining())
                if self.clock.limited:
                    self.stats.setdefault("init_limit_seconds", {})[name] = clock.seconds()
            self.clock.note(f"alns: initial plan by {name}")
            with deadline.active(clock):
                result = solver.solve(self.problem, self.uavs, resolve_params(solver, given),
                                      self.seed, clock.seconds())
            out[name] = result
            if self.clock.expired():
                break
        return out

    def polish_clock(self, search_clock: Deadline) -> Deadline:
        """The deadline of the set-exchange descent on the initial plan: the search's, and
        with a time limit at most :data:`POLISH_SHARE` of what is left of it."""
        return search_clock.within(POLISH_SHARE * self.clock.remaining())

    def start_cut(self, inits: dict[str, SolverResult], polish_cut: bool) -> bool:
        """Whether a clock cut the start short — an initial plan (its share or the limit) or
        the polish's descent (``polish_cut``): the plan then depends on the machine's speed, so
        the answer is ``time_limit`` like that of a search the clock stopped."""
        return polish_cut or any(r.status == "time_limit" for r in inits.values())

    def capped(self, inits: dict[str, SolverResult], polish_cut: bool) -> bool:
        """Whether a clock capped the solve (the search, the limit or the start); if so,
        ``statistics.stopped_by`` says ``time_limit``."""
        capped = self.stats["stopped_by"] == "time_limit" or self.clock.expired() or \
            self.start_cut(inits, polish_cut)
        if capped:
            self.stats["stopped_by"] = "time_limit"
        return capped

    def fallback(self, inits: dict[str, SolverResult], why: str) -> SolverResult:
        """The best initial plan as it is (status ``time_limit`` when a limit cut it)."""
        name = "pdv" if "pdv" in inits else next(iter(inits))
        result = inits[name]
        self.stats.update(init=name, stopped_by="time_limit" if self.clock.expired() else why,
                          iterations=0)
        status = result.status if result.status != "feasible" or not self.clock.expired() \
            else "time_limit"
        return SolverResult(result.routes, status, statistics=self.stats)


def search_statistics(result, init_seconds: float, missions: bool = False) -> dict:
    """The statistics of a search (:class:`~solvers.alns_search.search.SearchResult`);
    ``init_seconds`` is what the initial plans took; ``missions`` adds the mission rules'
    figures."""
    stats = dict(iterations=result.iterations, stopped_by=result.stopped_by,
                 accepted=result.accepted, operators=result.operators,
                 exchanges=result.exchanges, trajectory=result.trajectory,
                 trajectory_seconds=result.trajectory_seconds,
                 search_seconds=result.seconds - init_seconds)
    if missions:
        stats.update(rejected_by_limits=result.rejected_limits, balance_moves=result.balanced)
    stats.update(starts=result.starts, best_start=result.winner)
    return stats


def search_settings(params: dict) -> Settings:
    """The search loop's settings from the solver's resolved parameters."""
    p = params
    return Settings(iterations=int(p["iterations"]), ruin=float(p["ruin"]),
                    ruin_max=int(p["ruin_max"]), ruin_min=int(p["ruin_min"]), k=int(p["k"]),
                    noise=float(p["noise"]), accept=p["accept"],
                    start_worse=float(p["start_worse"]), end_worse=float(p["end_worse"]),
                    decay=float(p["decay"]), restart=int(p["restart"]))
