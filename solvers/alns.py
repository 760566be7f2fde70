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

5. **Independent starts** (``starts``): the search runs that many times from the polished
   plan, each with its own random stream and the whole ``iterations``, and the best plan is
   kept (:func:`~solvers.alns_search.search.best_of_starts`).  A search that settles in a poor
   basin tends to stay there however long it runs; another stream from the same plan often
   does not (the case that showed it: reports/solver_notes.md).  Start 0 is the single search
   itself.

Distances come from the model's oracle only, as rows from the viewpoints that enter a tour
(:class:`~solvers.alns_search.model.DistanceRows`), never a matrix over all candidates.

Determinism: the work is set by ``iterations`` and the seed (NumPy's PCG64, passed to every
operator), so the same seed and budget give the same plan on any machine.  The clock only caps
it: ``max_seconds`` bounds the search after the initial plans, ``--time-limit`` the whole
solve; a capped run has status ``time_limit`` and ``statistics.stopped_by: "time_limit"``.
When the limit strikes while the initial plan is built, that plan so far is the answer (as
``pdv``'s is).

Sharing a time limit.  With ``--time-limit`` the start must leave the search time to run: the
first initial plan (``pdv`` under ``init=best``: the fallback, and the search needs a plan that
sees everything) may use the whole limit, the second (``decoupled-a``) at most
:data:`INIT_SHARE` of the time left when it starts (``statistics.init_limit_seconds``; cut
there, its best routing so far is still a start when it sees everything), and the polish's
set-exchange descent at most :data:`POLISH_SHARE` of the time left; the rest is the search's.
A start that a share cut short depends on the machine's speed, so the answer is then
``time_limit`` (``stopped_by: "time_limit"``) even when the search ran all its iterations.
Without a limit nothing is shared out and the plans are those of a run without these rules,
to the last digit.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from solvers.alns_search.kernels import KERNELS
from solvers.alns_search.missions import Missions, lex_less
from solvers.alns_search.model import SearchModel
from solvers.alns_search.operators import exchange_descent
from solvers.alns_search.plan import Plan
from solvers.alns_search.routing import EPS
from solvers.alns_search.search import Settings, best_of_starts, search, search_missions
from solvers.decoupled_a import DecoupledASolver
from solvers.pdv import PDVSolver
from solvers.sortie_fill import fill_sorties
from tcover import deadline
from tcover.deadline import Deadline, DeadlineExpired
from tcover.model.coverage import coverable_by
from tcover.solver import Capabilities, ChoiceParam, Param, SolverResult, resolve_params

INITS = ("best", "pdv", "decoupled-a")
ACCEPTS = ("annealing", "record")
#: With a time limit, the second initial plan gets at most this share of the time left.
INIT_SHARE = 0.5
#: With a time limit, the set-exchange descent of the polish gets at most this share of the
#: time left.
POLISH_SHARE = 0.25


class ALNSSolver:
    """Adaptive large neighbourhood search (see the module docstring)."""

    name = "alns"
    description = ("adaptive large neighbourhood search from the paper's plans: ruin and "
                   "recreate of viewpoint sets, set exchanges, 2-opt/or-opt over one giant tour")
    capabilities = Capabilities(cones=True, starts=True, exact=False, launch=True, returns=True,
                                endurance=True, sorties=True, makespan=True)
    #: The search's kernels, compiled before the time limit's clock (tcover.solver.Kernels).
    kernels = (KERNELS,)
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
        # 6, not 3: plans of 15 viewpoints then lose up to 40% in one ruin, as ALNS for
        # routing draws (Ropke & Pisinger 2006); how 6 compared with 3: reports/solver_notes.md.
        Param("ruin_min", int, 6, "but up to this many on small plans", 1, 100_000),
        Param("k", int, 8, "nearest tour viewpoints a merge pairs a viewpoint with", 1, 100_000),
        Param("noise", float, 0.1, "relative noise on the recreate scores", 0.0, 1.0),
        Param("decay", float, 0.8, "operator weights: share kept at each update", 0.0, 1.0),
        Param("restart", int, 0, "back to the best plan after this many iterations without "
              "a new one (0: never)", 0, 100_000_000),
        Param("starts", int, 3, "independent searches from the polished plan, each with its "
              "own random stream and the full iterations; the best is kept", 1, 10_000),
    )

    def available(self) -> bool:
        return True

    def solve(self, problem, uavs, params, seed, time_limit):
        clock = deadline.current().within(time_limit)
        with deadline.active(clock):
            return _Run(problem, uavs, params, seed, clock).run()


class _Run:
    """One solve without mission rules (module docstring); :class:`_MissionRun` reuses its
    initial plans, clocks and fallback.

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

    def run(self) -> SolverResult:
        rules = self.problem.rules
        if rules.limited or rules.objective == "makespan":
            return _MissionRun(self).run()
        start = time.perf_counter()
        inits = self.initial_results()
        init_seconds = time.perf_counter() - start
        self.stats.update(init_seconds=init_seconds,
                          init_status={k: r.status for k, r in inits.items()})
        if not inits:
            return SolverResult([[] for _ in range(self.uavs)], "time_limit",
                                statistics=self.stats)
        try:
            model = SearchModel.from_problem(self.problem, self.uavs)
            plans = {name: Plan(model, [model.local(r) for r in result.routes])
                     for name, result in inits.items()}
        except DeadlineExpired:
            return self.fallback(inits, "the deadline, building the search model")
        feasible = {k: p for k, p in plans.items() if p.feasible()}
        if not feasible:
            # the initial plans were cut short (or cannot see everything): the best of them
            return self.fallback(inits, "no complete initial plan")
        self.stats["init_lengths"] = {k: plans[k].cost() for k in plans}
        plan, result, polish_cut = self._polish_and_search(feasible, start)
        routes = [model.orig[np.asarray(r, dtype=np.int64)].tolist() for r in plan.routes()]
        if result is not None:
            self.stats.update(search_statistics(result, init_seconds))
        else:
            self.stats.update(iterations=0, stopped_by="time_limit")
        self.stats.update(length=plan.cost(), distance_rows=model.rows.count - 2 * model.m)
        capped = self.capped(inits, polish_cut)
        return SolverResult(routes, "time_limit" if capped else "feasible",
                            statistics=self.stats)

    def _polish_and_search(self, feasible: dict[str, Plan], started: float):
        """Polish the complete initial plans, then search from the shortest.

        Returns
        -------
        plan, result, polish_cut
            The plan to answer with (the search's best; when the deadline struck in the
            polish, the shortest complete plan as it stands), the search's
            :class:`~solvers.alns_search.search.SearchResult` (``None`` without a search), and
            whether the polish's descent was cut by its clock.
        """
        polish_cut = False
        try:
            plan = self._polished_best(feasible)
            search_clock = self.clock.within(self.params["max_seconds"])
            polish_cut = self._exchange_polish(plan, search_clock)
            self.stats["init_polished_length"] = plan.cost()
            settings = search_settings(self.params)
            self.clock.note("alns: search")
            result = best_of_starts(
                plan, int(self.params["starts"]), self.seed, search_clock,
                lambda p, rng: search(p, settings, rng, search_clock, started=started),
                lambda a, b: a < b - EPS)
        except DeadlineExpired:  # in the polish: the best complete plan as it stands
            return min(feasible.values(), key=lambda p: p.cost()), None, polish_cut
        return plan, result, polish_cut

    def _polished_best(self, feasible: dict[str, Plan]) -> Plan:
        """Every complete initial plan without its redundant viewpoints and improved by the
        local search over its whole tour; the shortest (``pdv`` on a tie)."""
        for plan in feasible.values():
            plan.drop_redundant()
            plan.activate_all()
            plan.improve()
        self.stats["polished_lengths"] = {k: p.cost() for k, p in feasible.items()}
        name = min(feasible, key=lambda k: (feasible[k].cost(), list(INITS).index(k)))
        self.stats["init"] = name
        return feasible[name]

    def _exchange_polish(self, plan: Plan, search_clock: Deadline) -> bool:
        """The set-exchange descent on the start plan within :meth:`polish_clock`; a
        descent the deadline interrupts is undone.  Returns whether its clock cut it."""
        polish = self.polish_clock(search_clock)
        snap = plan.snapshot()
        try:
            self.stats["init_exchanges"] = exchange_descent(plan, k=self.params["k"],
                                                            deadline=polish)
        except DeadlineExpired:
            plan.restore(snap)
        return polish.expired()  # the descent returns when its deadline passes

    def fallback(self, inits: dict[str, SolverResult], why: str) -> SolverResult:
        """The best initial plan as it is (status ``time_limit`` when a limit cut it)."""
        name = "pdv" if "pdv" in inits else next(iter(inits))
        result = inits[name]
        self.stats.update(init=name, stopped_by="time_limit" if self.clock.expired() else why,
                          iterations=0)
        status = result.status if result.status != "feasible" or not self.clock.expired() \
            else "time_limit"
        return SolverResult(result.routes, status, statistics=self.stats)


class _MissionRun:
    """The search for a fleet that limits its sorties (``endurance``, ``max_length``) or asks
    for the ``makespan`` (:mod:`solvers.alns_search.missions`).

    1. The initial plans (``pdv``, ``decoupled-a``; both fly every mission rule) are judged
       *coverage first*: the one that sees most of ``S_c``, then the better mission key —
       ``(makespan, length)`` for ``makespan``, ``(length, makespan)`` for ``length`` — of
       its own sorties as the library flies them.  It is the plan to beat: the answer is
       never worse.
    2. When the limits keep it from seeing all of ``S_c``, the search covers what it sees
       (the model's targets narrowed to them) and the answer, with the sorties left flown
       while one more can see more, is ``partial``, as ``pdv``'s.
    3. Its routes (and the other initial plans that see as much) are polished on the giant
       tour as without a fleet, each step kept only if the split into sorties still fits and
       is no worse; then :func:`~solvers.alns_search.search.search_missions`.
    4. Every plan returned has been flown by :func:`tcover.model.missions.mission_plan` and kept
       the limits there.
    """

    def __init__(self, run: _Run):
        self.run_ = run
        self.problem, self.uavs, self.params = run.problem, run.uavs, run.params
        self.clock, self.seed, self.stats = run.clock, run.seed, run.stats

    def _seen(self, routes) -> np.ndarray:
        """The coverable targets the viewpoints of ``routes`` see (a boolean mask)."""
        coverage = self.problem.coverage_for(self.uavs)
        visited = np.unique(np.concatenate([np.asarray(r, dtype=np.int64) for r in routes]
                                           or [np.zeros(0, dtype=np.int64)]))
        return coverable_by(self.problem.visibility, self.problem.candidates,
                            visited) & coverage.coverable

    def _result(self, sorties, capped: bool, complete: bool, stats) -> SolverResult:
        """The answer; one that the limits keep from seeing everything first flies the sorties
        its UAVs have left while one more can see more (the search keeps the coverage of its
        initial plan, and a shorter split can leave a UAV a sortie that reaches more), so that
        ``partial`` means the limits cut it short (:mod:`solvers.sortie_fill`)."""
        if not capped and not complete:
            try:
                sorties, stats["sorties_filled"] = fill_sorties(self.problem, sorties,
                                                                self.uavs)
            except DeadlineExpired:
                capped = True
            else:
                routes = [[k for s in uav for k in s] for uav in sorties]
                complete = int(self._seen(routes).sum()) == \
                    self.problem.coverage_for(self.uavs).n_coverable
        status = "time_limit" if capped else ("feasible" if complete else "partial")
        return SolverResult.of_sorties(sorties, status, statistics=stats)

    def run(self) -> SolverResult:
        start = time.perf_counter()
        inits = self.run_.initial_results()
        init_seconds = time.perf_counter() - start
        stats = self.stats
        stats.update(init_seconds=init_seconds, init_status={k: r.status for k, r in inits.items()},
                     objective=self.problem.rules.objective)
        if not inits:
            return SolverResult([[] for _ in range(self.uavs)], "time_limit", statistics=stats)
        coverable = int(self.problem.coverage_for(self.uavs).coverable.sum())
        try:
            judged = self._judge(inits)
        except DeadlineExpired:
            return self.run_.fallback(inits, "the deadline, judging the initial plans")
        if not judged:
            return self.run_.fallback(inits, "no initial plan within the limits")
        order = list(INITS)
        ranked = sorted(judged, key=lambda k: (-judged[k][0], judged[k][1], order.index(k)))
        ref = ranked[0]
        n_seen, best_key, best_sorties, seen = judged[ref]
        stats.update(init_keys={k: list(v[1]) for k, v in judged.items()},
                     init_seen={k: v[0] for k, v in judged.items()}, init=ref)
        # The plan to beat, as problem candidates per UAV per sortie.
        incumbent = (best_key, [[list(map(int, s)) for s in uav] for uav in best_sorties])
        try:
            model = SearchModel.from_problem(self.problem, self.uavs,
                                             keep=None if n_seen == coverable else seen)
            missions = Missions(self.problem, model)
            starts = [self._polished_start(inits, name, model, missions)
                      for name in ranked if judged[name][0] >= n_seen]
            starts = [s for s in starts if s is not None]
        except DeadlineExpired:
            starts = []
            missions = None
        result, polish_cut = None, False
        if starts:
            key, _, name, plan = min(starts, key=lambda s: (s[0], s[1]))
            stats["search_start"] = name
            result, polish_cut = self._search(plan, key, missions, start)
            if result is not None:
                final = self._exact(missions, plan)  # the search's best, flown once more
                if final is not None and lex_less(final, incumbent[0]):
                    incumbent = (final, self._sorties(missions, plan))
                    stats["improved_on_init"] = True
        stats["improved_on_init"] = stats.get("improved_on_init", False)
        if result is not None:
            stats.update(search_statistics(result, init_seconds, missions=True))
        else:
            stats.update(iterations=0, stopped_by="time_limit" if self.clock.expired()
                         else "no search")
        if missions is not None:
            stats.update(exact_checks=missions.exact_checks,
                         exact_failures=missions.exact_failures,
                         distance_rows=model.rows.count - 2 * model.m)
        key, sorties = incumbent
        stats.update(key=list(key), length=key[1] if missions is not None and
                     missions.by_time else key[0])
        flat = [[k for s in uav for k in s] for uav in sorties]
        complete = bool(self._seen(flat).sum() == coverable)
        capped = self.run_.capped(inits, polish_cut)
        return self._result(sorties, capped, complete, stats)

    def _judge(self, inits: dict[str, SolverResult]) -> dict[str, tuple]:
        """The initial plans whose own sorties the library flies within the limits, by name:
        ``(targets seen, mission key, sorties, seen mask)``."""
        judged = {}
        probe = Missions(self.problem, SearchModel.from_problem(self.problem, self.uavs))
        for name, result in inits.items():
            own = result.sorties if result.sorties is not None else \
                [[r] for r in result.routes]
            seen = self._seen(result.routes)
            key = probe.exact_key(own)
            if key is not None:
                judged[name] = (int(seen.sum()), key, own, seen)
        return judged

    def _polished_start(self, inits: dict[str, SolverResult], name: str, model: SearchModel,
                        missions: Missions):
        """Initial plan ``name`` on the giant tour, its redundant viewpoints dropped and then
        the local search run over its whole tour, each step kept only if its sorties are no
        worse: ``(key, rank of name, name, plan)``, or ``None`` when it fits no split."""
        plan = Plan(model, [model.local(r) for r in inits[name].routes])
        if not plan.feasible():
            return None
        got = missions.evaluate(plan.routes())
        if got is None:
            return None
        key = got[0]
        snap = plan.snapshot()
        plan.drop_redundant()
        key = _no_worse(plan, key, missions, snap)
        snap = plan.snapshot()
        plan.activate_all()
        plan.improve()
        key = _no_worse(plan, key, missions, snap)
        return key, list(INITS).index(name), name, plan

    def _search(self, plan: Plan, key: tuple, missions: Missions, started: float):
        """The set-exchange descent (kept if no worse) and the search from ``plan``.

        Returns
        -------
        result, polish_cut
            The search's :class:`~solvers.alns_search.search.SearchResult` (``None`` when the
            deadline struck or the library did not confirm the start), and whether the
            descent was cut by its clock.
        """
        polish_cut = False
        try:
            search_clock = self.clock.within(self.params["max_seconds"])
            polish = self.run_.polish_clock(search_clock)
            snap = plan.snapshot()
            try:
                self.stats["init_exchanges"] = exchange_descent(plan, k=self.params["k"],
                                                                deadline=polish)
                polish_cut = polish.expired()
                _no_worse(plan, key, missions, snap)
            except DeadlineExpired:
                plan.restore(snap)
            confirmed = self._exact(missions, plan)
            if confirmed is None:
                return None, polish_cut
            self.clock.note("alns: search")
            settings = search_settings(self.params)
            return best_of_starts(
                plan, int(self.params["starts"]), self.seed, search_clock,
                lambda p, rng: search_missions(
                    p, missions, settings, rng, search_clock, confirmed,
                    lambda q: self._exact(missions, q), started=started),
                lex_less), polish_cut
        except DeadlineExpired:
            return None, polish_cut

    @staticmethod
    def _sorties(missions: Missions, plan: Plan) -> list[list[list[int]]] | None:
        """The plan's sorties as problem candidates per UAV (``None``: it fits no split)."""
        got = missions.evaluate(plan.routes())
        if got is None:
            return None
        orig = missions.model.orig
        return [[[int(orig[k]) for k in s] for s in uav] for uav in got[1]]

    def _exact(self, missions: Missions, plan: Plan):
        """The plan's mission key as the library flies its sorties (``None``: they break a
        limit or fit no split)."""
        sorties = self._sorties(missions, plan)
        return None if sorties is None else missions.exact_key(sorties)


def _no_worse(plan: Plan, key: tuple, missions: Missions, snap) -> tuple:
    """Keep the plan's change since ``snap`` if its sorties still fit a split and their key is
    no worse than ``key``, else restore ``snap``; returns the plan's key."""
    after = missions.evaluate(plan.routes())
    if after is None or lex_less(key, after[0]):
        plan.restore(snap)
        return key
    return after[0]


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
