"""``alns``: adaptive large neighbourhood search over viewpoint sets and paths.

Beyond the paper: a ruin-and-recreate search that starts from the paper's own plans and makes
them shorter while they keep seeing every coverable target.

1. **Initial plans.**  ``init=pdv``, ``decoupled-a`` or ``best`` (both; the shorter after
   polishing, ``pdv`` on a tie).  Each is polished: redundant viewpoints dropped, the local
   search run over the whole tour, then the set-exchange descent.
2. **One giant tour.**  All UAVs' paths are one cyclic sequence with a separator per UAV
   (:mod:`solvers.alns_search.routing`): take-off and landing are free (or the distance from
   the start position), so 2-opt, or-opt and exchange also move viewpoints between UAVs and
   swap path ends, and an idle UAV is used at no cost.  Costs across flight-graph components
   are infinite, so no path ever crosses one.
3. **Coverage counts** (:mod:`solvers.alns_search.state`): per target the chosen normal
   viewers and the azimuths of the chosen partial viewers (the 120° rule decided from them),
   per viewpoint the targets only it covers — "is this viewpoint redundant?" and "what does
   removing it uncover?" cost only its own views.
4. **The search** (:mod:`solvers.alns_search.search`): destroy (random, related by distance,
   worst detour, a segment of a path, overlapping views, a 1-for-1 swap, a 2-for-1 merge) and
   repair (cheapest insertion by coverage per added distance, in four weightings), redundant
   viewpoints dropped, local search from the changed places, simulated annealing (or
   record-to-record) acceptance, adaptive operator weights; the set-exchange descent on new
   best plans.

Distances come from the model's oracle only, as rows from the viewpoints that enter a tour
(:class:`~solvers.alns_search.model.DistanceRows`), never a matrix over all candidates.

Determinism: the work is set by ``iterations`` and the seed (NumPy's PCG64, passed to every
operator), so the same seed and budget give the same plan on any machine.  The clock only caps
it: ``max_seconds`` bounds the search after the initial plans, ``--time-limit`` the whole
solve; a capped run has status ``time_limit`` and ``statistics.stopped_by: "time_limit"``.
When the limit strikes while the initial plan is built, that plan so far is the answer (as
``pdv``'s is).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from solvers.alns_search.model import SearchModel
from solvers.alns_search.operators import exchange_descent
from solvers.alns_search.plan import Plan
from solvers.alns_search.search import Settings, search
from solvers.decoupled_a import DecoupledASolver
from solvers.pdv import PDVSolver
from tcover import deadline
from tcover.deadline import DeadlineExpired
from tcover.errors import InputError
from tcover.solver import Capabilities, Param, SolverResult, resolve_params

INITS = ("best", "pdv", "decoupled-a")
ACCEPTS = ("annealing", "record")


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
            raise InputError(f"--param {self.name}", f"must be one of {', '.join(self.choices)},"
                             f" not {value!r}")


class ALNSSolver:
    """Adaptive large neighbourhood search (see the module docstring)."""

    name = "alns"
    description = ("adaptive large neighbourhood search from the paper's plans: ruin and "
                   "recreate of viewpoint sets, set exchanges, 2-opt/or-opt over one giant tour")
    capabilities = Capabilities(cones=True, starts=True, exact=False, launch=True, returns=True,
                                sorties=True)
    parameters = (
        ChoiceParam("init", "best", "initial plan: pdv, decoupled-a or best (both)", INITS),
        Param("init_solutions", int, 50, "decoupled-a's routing stops after this many "
              "solutions (never by its clock, so the start is the same on any machine)", 1,
              1_000_000),
        Param("iterations", int, 2000, "search iterations (the work; the clock only caps it)",
              0, 100_000_000),
        Param("max_seconds", float, 600.0, "and at the latest after this many seconds of search",
              0.0, 1e7),
        ChoiceParam("accept", "annealing", "acceptance: annealing or record (record-to-record)",
                    ACCEPTS),
        Param("start_worse", float, 0.01, "worsening (share of the length) accepted with "
              "probability 1/2 at the start (annealing) or the record threshold", 0.0, 1.0),
        Param("end_worse", float, 0.0001, "the same at the end of the budget", 0.0, 1.0),
        Param("ruin", float, 0.2, "largest share of the viewpoints one ruin removes", 0.0, 1.0),
        Param("ruin_max", int, 12, "and at most this many", 1, 100_000),
        Param("ruin_min", int, 3, "but up to this many on small plans", 1, 100_000),
        Param("k", int, 8, "nearest tour viewpoints a merge pairs a viewpoint with", 1, 100_000),
        Param("noise", float, 0.1, "relative noise on the recreate scores", 0.0, 1.0),
        Param("decay", float, 0.8, "operator weights: share kept at each update", 0.0, 1.0),
        Param("restart", int, 0, "back to the best plan after this many iterations without "
              "a new one (0: never)", 0, 100_000_000),
    )

    def available(self) -> bool:
        return True

    def solve(self, problem, uavs, params, seed, time_limit):
        clock = deadline.current().within(time_limit)
        with deadline.active(clock):
            return _Run(problem, uavs, params, seed, clock).run()


class _Run:
    def __init__(self, problem, uavs, params, seed, clock):
        self.problem = problem
        self.uavs = uavs
        self.params = params
        self.seed = int(seed)
        self.clock = clock
        self.stats: dict[str, Any] = {}

    def _initial_results(self) -> dict[str, SolverResult]:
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
            self.clock.note(f"alns: initial plan by {name}")
            result = solver.solve(self.problem, self.uavs, resolve_params(solver, given),
                                  self.seed, self.clock.seconds())
            out[name] = result
            if self.clock.expired():
                break
        return out

    def run(self) -> SolverResult:
        start = time.perf_counter()
        inits = self._initial_results()
        init_seconds = time.perf_counter() - start
        self.stats.update(init_seconds=init_seconds,
                          init_status={k: r.status for k, r in inits.items()})
        if not inits:
            return SolverResult([[] for _ in range(self.uavs)], "time_limit",
                                statistics=self.stats)
        try:
            model = SearchModel.from_problem(self.problem, self.uavs)
            plans = {}
            for name, result in inits.items():
                plan = Plan(model, [model.local(r) for r in result.routes])
                plans[name] = plan
        except DeadlineExpired:
            return self._fallback(inits, "the deadline, building the search model")
        feasible = {k: p for k, p in plans.items() if p.feasible()}
        if not feasible:
            # the initial plans were cut short (or cannot see everything): the best of them
            return self._fallback(inits, "no complete initial plan")
        self.stats["init_lengths"] = {k: plans[k].cost() for k in plans}
        try:
            for plan in feasible.values():
                plan.drop_redundant()
                plan.activate_all()
                plan.improve()
            self.stats["polished_lengths"] = {k: p.cost() for k, p in feasible.items()}
            name = min(feasible, key=lambda k: (feasible[k].cost(), list(INITS).index(k)))
            plan = feasible[name]
            self.stats["init"] = name
            search_clock = self.clock.within(self.params["max_seconds"])
            snap = plan.snapshot()
            try:
                self.stats["init_exchanges"] = exchange_descent(plan, k=self.params["k"],
                                                                deadline=search_clock)
            except DeadlineExpired:
                plan.restore(snap)
            self.stats["init_polished_length"] = plan.cost()
            settings = Settings(
                iterations=int(self.params["iterations"]), ruin=float(self.params["ruin"]),
                ruin_max=int(self.params["ruin_max"]), ruin_min=int(self.params["ruin_min"]),
                k=int(self.params["k"]),
                noise=float(self.params["noise"]), accept=self.params["accept"],
                start_worse=float(self.params["start_worse"]),
                end_worse=float(self.params["end_worse"]), decay=float(self.params["decay"]),
                restart=int(self.params["restart"]))
            rng = np.random.default_rng(self.seed)
            self.clock.note("alns: search")
            result = search(plan, settings, rng, search_clock, started=start)
        except DeadlineExpired:  # in the polish: the best complete plan as it stands
            plan = min(feasible.values(), key=lambda p: p.cost())
            result = None
        routes = [model.orig[np.asarray(r, dtype=np.int64)].tolist() for r in plan.routes()]
        stats = self.stats
        if result is not None:
            stats.update(iterations=result.iterations, stopped_by=result.stopped_by,
                         accepted=result.accepted, operators=result.operators,
                         exchanges=result.exchanges, trajectory=result.trajectory,
                         trajectory_seconds=result.trajectory_seconds,
                         search_seconds=result.seconds - init_seconds)
        else:
            stats.update(iterations=0, stopped_by="time_limit")
        stats.update(length=plan.cost(), distance_rows=model.rows.count - 2 * model.m)
        capped = stats["stopped_by"] == "time_limit" or self.clock.expired()
        if capped:
            stats["stopped_by"] = "time_limit"
        return SolverResult(routes, "time_limit" if capped else "feasible", statistics=stats)

    def _fallback(self, inits: dict[str, SolverResult], why: str) -> SolverResult:
        """The best initial plan as it is (status ``time_limit`` when a limit cut it)."""
        name = "pdv" if "pdv" in inits else next(iter(inits))
        result = inits[name]
        self.stats.update(init=name, stopped_by="time_limit" if self.clock.expired() else why,
                          iterations=0)
        status = result.status if result.status != "feasible" or not self.clock.expired() \
            else "time_limit"
        return SolverResult(result.routes, status, statistics=self.stats)
