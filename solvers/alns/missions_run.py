"""``alns`` under mission rules that limit a sortie or ask for the makespan: the search judged
by the sorties the library flies (:mod:`solvers.alns_search.missions`)."""

from __future__ import annotations

import time

import numpy as np

from solvers.alns.start import INITS, Start, search_settings, search_statistics
from solvers.alns_search.missions import Missions, lex_less
from solvers.alns_search.model import SearchModel
from solvers.alns_search.operators import exchange_descent
from solvers.alns_search.plan import Plan
from solvers.alns_search.search import best_of_starts, search_missions
from solvers.shared.sortie_fill import fill_sorties
from tcover.deadline import DeadlineExpired
from tcover.model.coverage import coverable_by
from tcover.solver import SolverResult


class MissionRun(Start):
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
        ``partial`` means the limits cut it short (:mod:`solvers.shared.sortie_fill`)."""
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
        inits = self.initial_results()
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
            return self.fallback(inits, "the deadline, judging the initial plans")
        if not judged:
            return self.fallback(inits, "no initial plan within the limits")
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
        capped = self.capped(inits, polish_cut)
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
            polish = self.polish_clock(search_clock)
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
