"""The paper's coupled greedy on the paper's problem (Mohan et al., §III.B–D, Listing 1).

Spread-out phase
    Each active component first gets one start point, the candidate that sees the most unseen
    coverable targets (the very first point is chosen by visibility alone, as in the paper).
    Further UAVs take the candidate maximising ``S_o = dd^(1-beta) * V^beta``, where ``dd`` is
    the cheapest edge-breaking insertion of the candidate into the path through the start points
    already chosen in its component (at either end or between two consecutive points) and ``V``
    its visibility.  Every start point updates what is seen.
Allocation phase
    Repeatedly the (viewpoint, UAV) pair maximising ``M = V^alpha / dd^(1-alpha)``, with ``V``
    the unseen coverable targets the viewpoint sees (a partial view counts the instance's
    ``partial_weight``) and ``dd`` the cheapest insertion into that UAV's path, is inserted, until
    ``S_c`` is seen.

Decisions the paper leaves open:

* ``dd = 0`` (a viewpoint on the way, which costs nothing): when ``alpha < 1`` such a free
  viewpoint beats every costly one, and among free ones the largest ``V`` wins; with
  ``alpha = 1`` distance plays no part at all.  A viewpoint with ``V = 0`` is never inserted.
* A UAV stays in its component: insertion into a path in another component costs ``inf``.
* Ties go to the lower candidate index, then the lower UAV index, so the result is fully
  deterministic; the seed is recorded but not needed.
* With start positions (paper §IV.C) there is no spread-out phase; each path begins at its
  UAV's start and nothing is inserted before it.
* If every remaining gain is zero while targets are unseen (possible only with
  ``partial_weight = 0``), a viewpoint's gain is the number of targets it would complete.
* Time limit and interrupts: the run's deadline is the current solve's
  (:mod:`tcover.deadline`), narrowed to ``time_limit``; it is checked before every pick and
  by the distance oracle before every row.  When it expires the paths built so far are the
  result (status ``time_limit`` if they do not see all of ``S_c``); a pick is made only once
  its distance row is there, so a cut never leaves a half-made insertion.

Bookkeeping is incremental: after each insertion the gains drop by the views of the targets just
seen (bit operations on the rows of the changed bytes only), and the insertion costs of the
changed path are updated from its two new edges (:class:`~solvers.pdv.route.Route`).  On bounded
distance rows (the oracle's default) the picks are proven to be the full rows' ones
(:mod:`solvers.pdv.bounded`).
"""

from __future__ import annotations

import time

import numpy as np

from solvers.pdv.bounded import BoundedRows
from solvers.pdv.route import Route, best_on_route, better_pick
from tcover import deadline
from tcover.deadline import DeadlineExpired
from tcover.model.coverage import SeenTracker
from tcover.solver import SolverResult


class GreedyRun:
    """One run of the greedy (module docstring); :class:`~solvers.pdv.fleet.FleetRun` builds
    sorties with the same phases.

    Parameters
    ----------
    problem
        The problem to plan.
    uavs
        Number of UAVs.
    params
        The solver's resolved parameters (``alpha``, ``beta``).
    time_limit
        Seconds the run may take at most (``None``: the current solve's deadline only).
    """

    #: Whether the run ranks on bounded rows when the oracle gives them.
    bounded_allowed = True

    def __init__(self, problem, uavs, params, time_limit):
        self.problem = problem
        self.uavs = uavs
        self.alpha = float(params["alpha"])
        self.beta = float(params["beta"])
        self.deadline = deadline.current().within(time_limit)
        cones = problem.instance.sensor.cones
        coverage = problem.coverage_for(uavs)
        self.active = coverage.active_components
        self.seen = SeenTracker(problem.visibility, problem.candidates, coverage.coverable,
                                cones.partial_weight if cones is not None else 1.0)
        self.chosen = np.zeros(problem.candidates.count, dtype=bool)
        self.trace: list[list] = []
        self.timed_out = False
        self.rows_requested = 0
        self.spread_points: list[int] = []
        bounded = getattr(problem.distances, "rows", "full") == "bounded"
        self.bounded_rows = BoundedRows(problem) if bounded and self.bounded_allowed else None

    def run(self) -> SolverResult:
        """The plan, within the run's own deadline (the oracle checks it too)."""
        with deadline.active(self.deadline):
            return self._run()

    def _late(self) -> bool:
        """Whether the run's deadline has passed (kept in ``timed_out``)."""
        self.timed_out = self.deadline.expired()
        return self.timed_out

    def _row(self, graph_node: int) -> np.ndarray:
        """The full distance row (metres) of a new stop."""
        self.rows_requested += 1
        return self.problem.distances.site_row(graph_node)

    def _pdv(self, gain: np.ndarray, dd: np.ndarray) -> np.ndarray:
        """The per-distance visibility ``V^alpha / dd^(1-alpha)`` (paper eq. 1)."""
        return gain**self.alpha / dd ** (1 - self.alpha)

    def _spread_out(self, gain: np.ndarray, dd: np.ndarray) -> np.ndarray:
        """The spread-out factor ``dd^(1-beta) * V^beta``."""
        return dd ** (1 - self.beta) * gain**self.beta

    def _gains(self) -> np.ndarray:
        """``V`` of every candidate not yet chosen (completions if no gain is left)."""
        gain = np.where(self.chosen, 0.0, self.seen.gain)
        if not (gain > 0).any() and self.seen.remaining:
            open_ = np.flatnonzero(~self.chosen)
            gain[open_] = self.seen.completions(open_)
        return gain

    def _choose(self, routes: list[Route | None], metric, free_first: bool):
        """The (candidate, route) maximising ``metric(V, dd)`` over candidates with ``V > 0``
        and a finite ``dd``; with ``free_first``, free insertions (``dd = 0``) come first,
        largest ``V`` among them.  Ties: lower candidate, then lower route index."""
        gain = self._gains()
        best = None
        for r, route in enumerate(routes):
            if route is None:
                continue
            cost = route.best
            ok = (gain > 0) & np.isfinite(cost)
            if not ok.any():
                continue
            key, k = best_on_route(gain, cost, ok, free_first, metric)
            if better_pick(key, k, best):
                best = (key, k, r)
        return None if best is None else (best[1], best[2])

    def _allocation_pick(self, routes: list[Route | None]):
        """The allocation's next (candidate, route), on bounded rows when the run has them."""
        if self.bounded_rows is not None:
            return self.bounded_rows.choose(routes, self._gains(), self.alpha, self._pdv)
        return self._choose(routes, self._pdv, free_first=self.alpha < 1)

    def _visit(self, k: int, r: int, route: Route, kind: str) -> None:
        """Insert candidate ``k`` into route ``r`` at its cheapest slot; trace it as ``kind``."""
        gain, cost = float(self.seen.gain[k]), float(route.best[k])
        node = self.problem.candidates.graph_node[k]
        if route.known is None:
            route.insert(k, self._row(node))
        else:
            self.rows_requested += 1
            route.insert(k, *self.bounded_rows.next_stop_row(k, route))
        self.chosen[k] = True
        self.seen.see(k)
        self.trace.append([kind, k, r, gain, cost])

    def _start_route(self, stop: int, node: int, fixed_head: bool) -> Route:
        """A path of one stop at graph node ``node`` (candidate ``stop``, ``-1`` for none)."""
        if self.bounded_rows is None:
            return Route.start(stop, self._row(node), fixed_head)
        self.rows_requested += 1
        row, known = self.bounded_rows.start_row(node)
        return Route.start(stop, row, fixed_head, known)

    def _spread(self) -> list[Route | None]:
        """Start points: one per active component by visibility, then by ``dd^(1-b) V^b``."""
        cands = self.problem.candidates
        starts: list[int] = []
        try:
            paths = self._component_starts(starts)
            comps = list(paths)
            if len(starts) < self.uavs and comps and self.bounded_rows is not None:
                # dd^(1-b) V^b favours far candidates, which bounded rows cannot rank: the
                # spread-out ranks on full rows, one per start (as many as UAVs).
                for c in comps:
                    k = paths[c].stops[0]
                    row = self.problem.distances.site_row(cands.graph_node[k])
                    paths[c] = Route.start(k, row, fixed_head=False)
            while len(starts) < self.uavs and comps and not self._late():
                picked = self._choose([paths[c] for c in comps], self._spread_out,
                                      free_first=False)
                if picked is None:
                    break
                k, i = picked
                self._visit(k, len(starts), paths[comps[i]], "spread")
                starts.append(k)
        except DeadlineExpired:
            self.timed_out = True
        self.spread_points = list(starts)
        # Every start's row is cached by now: this computes nothing.
        routes: list[Route | None] = [self._start_route(k, cands.graph_node[k], False)
                                      for k in starts]
        return routes + [None] * (self.uavs - len(routes))

    def _component_starts(self, starts: list[int]) -> dict[int, Route]:
        """The first start point of every active component, by visibility alone (appended to
        ``starts`` as they are chosen, so that a deadline keeps the ones made): component →
        the path through it."""
        cands = self.problem.candidates
        paths: dict[int, Route] = {}
        for c in self.active:
            if len(starts) == self.uavs or self._late():
                break
            gain = np.where(self.chosen | (cands.component != c), 0.0, self.seen.gain)
            if not (gain > 0).any():
                continue
            k = int(np.argmax(gain))
            # first: a cut here changes nothing
            path = self._start_route(k, cands.graph_node[k], False)
            self.trace.append(["spread", k, len(starts), float(gain[k]), None])
            paths[c] = path
            self.chosen[k] = True
            self.seen.see(k)
            starts.append(k)
        return paths

    def _fixed_starts(self) -> list[Route | None]:
        """One path per UAV from its start position (nothing goes in front of it)."""
        try:
            return [self._start_route(-1, node, True) for node in self.problem.start_nodes]
        except DeadlineExpired:  # not even the starts' rows: nothing is planned
            self.timed_out = True
            return [None] * self.uavs

    def _progress(self) -> None:
        """Tell whoever listens (the CLI's throttled progress line) how far the greedy got."""
        placed = len(self.trace)  # spread points and allocations
        self.deadline.note(f"pdv: {placed} viewpoints placed, {self.seen.remaining} targets "
                           "still unseen")

    def _run(self) -> SolverResult:
        start = time.perf_counter()
        seconds_before = self.problem.distances.seconds
        if self.problem.start_nodes is not None:
            routes = self._fixed_starts()
        else:
            routes = self._spread()
        spread_s = time.perf_counter() - start
        self._allocate(routes)
        return self._result(routes, spread_s, seconds_before)

    def _allocate(self, routes: list[Route | None]) -> None:
        """The allocation phase: insert the best pair until everything is seen, nothing that
        sees more is left, or the deadline strikes."""
        try:
            while self.seen.remaining and not self._late():
                picked = self._allocation_pick(routes)
                if picked is None:
                    break
                k, r = picked
                self._visit(k, r, routes[r], "allocate")
                self._progress()
        except DeadlineExpired:
            self.timed_out = True

    def _result(self, routes: list[Route | None], spread_s: float,
                seconds_before: float) -> SolverResult:
        """The plan and its statistics (``spread_s``: seconds of the spread-out phase;
        ``seconds_before``: the oracle's search seconds when the run began)."""
        status = "time_limit" if self.timed_out and self.seen.remaining else "feasible"
        if self.seen.remaining and not self.timed_out:
            status = "infeasible"  # nothing left that sees what is unseen
        oracle = self.problem.distances
        return SolverResult(
            routes=[route.visits if route is not None else [] for route in routes],
            status=status,
            statistics={
                "spread_points": self.spread_points,
                "allocation_steps": sum(1 for t in self.trace if t[0] == "allocate"),
                "trace": self.trace,
                "trace_columns": ["phase", "candidate", "uav", "gain", "insertion_m"],
                "unseen_left": self.seen.remaining,
                "distance_rows": self.rows_requested,
                "distance_seconds": oracle.seconds - seconds_before,
                "spread_seconds": spread_s,
            })
