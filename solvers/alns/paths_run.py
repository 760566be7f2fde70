"""``alns`` without mission rules: the search over one giant tour of the paper's open paths."""

from __future__ import annotations

import time

import numpy as np

from solvers.alns.start import INITS, Start, search_settings, search_statistics
from solvers.alns_search.model import SearchModel
from solvers.alns_search.operators import exchange_descent
from solvers.alns_search.plan import Plan
from solvers.alns_search.routing import EPS
from solvers.alns_search.search import best_of_starts, search
from tcover.deadline import Deadline, DeadlineExpired
from tcover.solver import SolverResult


class PathsRun(Start):
    """The search without mission rules (or with rules that neither limit a sortie nor ask
    for the makespan): one giant tour of all UAVs' paths (:mod:`solvers.alns`)."""

    def run(self) -> SolverResult:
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
