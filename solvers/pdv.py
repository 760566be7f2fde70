"""``pdv``: the paper's coupled greedy (Mohan et al., §III.B–D, Listing 1).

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

Decisions the paper leaves open (DESIGN.md is silent on them too):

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
changed path are updated from its two new edges, recomputing the minimum only for candidates
whose best edge was the one broken.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tcover import deadline
from tcover.coverage import SeenTracker
from tcover.deadline import DeadlineExpired
from tcover.solver import Capabilities, Param, SolverResult

#: An insertion cheaper than this (metres) is free: the viewpoint lies on the way.
FREE = 1e-9


@dataclass
class Route:
    """An open path with its edge-breaking insertion costs for every candidate.

    ``slot`` ``s`` inserts before stop ``s`` (``0``: at the front, ``len``: at the end); the
    cheapest slot wins, the front-most among equal costs.  With a fixed head (a start position)
    nothing goes in front of it.
    """

    stops: list[int]  # candidate indices; -1 for a fixed start node
    rows: list[np.ndarray]  # distances from each stop to every candidate (metres)
    options: list[np.ndarray]  # insertion cost at each slot, per candidate
    best: np.ndarray
    best_slot: np.ndarray
    fixed_head: bool

    @classmethod
    def start(cls, stop: int, row: np.ndarray, fixed_head: bool) -> Route:
        front = np.full_like(row, np.inf) if fixed_head else row.copy()
        options = [front, row.copy()]
        best = np.minimum(front, row)
        best_slot = np.where(front <= row, 0, 1)
        return cls([stop], [row], options, best, best_slot, fixed_head)

    def _edge(self, a: int, b: int) -> np.ndarray:
        """Cost of inserting each candidate between stops ``a`` and ``b`` (positions)."""
        ra, rb = self.rows[a], self.rows[b]
        return np.maximum(ra + rb - ra[self.stops[b]], 0.0)

    def insert(self, k: int, row: np.ndarray) -> None:
        """Insert candidate ``k`` at its cheapest slot; update the costs incrementally."""
        s = int(self.best_slot[k])
        broken = self.best_slot == s
        self.stops.insert(s, k)
        self.rows.insert(s, row)
        # The broken slot s becomes two: before k (slot s) and after k (slot s + 1).
        before = row.copy() if s == 0 else self._edge(s - 1, s)
        after = row.copy() if s == len(self.stops) - 1 else self._edge(s, s + 1)
        self.options[s:s + 1] = [before, after]
        self.best_slot[self.best_slot > s] += 1
        for slot, cost in ((s, before), (s + 1, after)):
            # Cheapest slot, the front-most among equal costs (as a scan from the front).
            better = ((cost < self.best) | ((cost == self.best) & (slot < self.best_slot))) & ~broken
            self.best[better] = cost[better]
            self.best_slot[better] = slot
        # Candidates whose best slot was the broken one: their minimum over every slot.
        stale = np.flatnonzero(broken)
        if stale.size:
            table = np.stack([o[stale] for o in self.options])
            self.best_slot[stale] = table.argmin(axis=0)
            self.best[stale] = table.min(axis=0)

    @property
    def visits(self) -> list[int]:
        return [k for k in self.stops if k >= 0]


class PDVSolver:
    """The paper's coupled per-distance-visibility greedy (see the module docstring)."""

    name = "pdv"
    description = ("coupled greedy of the paper: spread-out start points, then allocation by "
                   "V^alpha / dd^(1-alpha) with edge-breaking insertion")
    capabilities = Capabilities(cones=True, starts=True, exact=False)
    parameters = (
        Param("alpha", float, 0.7, "coupling of visibility and distance in V^a / dd^(1-a)",
              0.0, 1.0),
        Param("beta", float, 0.22, "spread-out coupling in dd^(1-b) * V^b", 0.0, 1.0),
    )

    def available(self) -> bool:
        return True

    def solve(self, problem, uavs, params, seed, time_limit):
        return _PDVRun(problem, uavs, params, time_limit).run()


class _PDVRun:
    """One run of the greedy."""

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

    def _late(self) -> bool:
        self.timed_out = self.deadline.expired()
        return self.timed_out

    def _row(self, graph_node: int) -> np.ndarray:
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
            free = ok & (cost <= FREE) if free_first else np.zeros_like(ok)
            if free.any():
                value = np.where(free, gain, -np.inf)
                k = int(np.argmax(value))
                key = (1, float(value[k]))
            else:
                score = np.full(gain.shape, -np.inf)
                score[ok] = metric(gain[ok], cost[ok])
                k = int(np.argmax(score))
                key = (0, float(score[k]))
            if best is None or key > best[0] or (key == best[0] and k < best[1]):
                best = (key, k, r)
        return None if best is None else (best[1], best[2])

    def _visit(self, k: int, r: int, route: Route, kind: str) -> None:
        gain, cost = float(self.seen.gain[k]), float(route.best[k])
        route.insert(k, self._row(self.problem.candidates.graph_node[k]))
        self.chosen[k] = True
        self.seen.see(k)
        self.trace.append([kind, k, r, gain, cost])

    def _spread(self) -> list[Route | None]:
        """Start points: one per active component by visibility, then by ``dd^(1-b) V^b``."""
        cands = self.problem.candidates
        starts: list[int] = []
        paths: dict[int, Route] = {}
        try:
            for c in self.active:
                if len(starts) == self.uavs or self._late():
                    break
                gain = np.where(self.chosen | (cands.component != c), 0.0, self.seen.gain)
                if not (gain > 0).any():
                    continue
                k = int(np.argmax(gain))
                row = self._row(cands.graph_node[k])  # first: a cut here changes nothing
                self.trace.append(["spread", k, len(starts), float(gain[k]), None])
                paths[c] = Route.start(k, row, fixed_head=False)
                self.chosen[k] = True
                self.seen.see(k)
                starts.append(k)
            comps = list(paths)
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
        routes: list[Route | None] = [Route.start(k, self._row(cands.graph_node[k]), False)
                                      for k in starts]
        return routes + [None] * (self.uavs - len(routes))

    def _fixed_starts(self) -> list[Route | None]:
        try:
            return [Route.start(-1, self._row(node), fixed_head=True)
                    for node in self.problem.start_nodes]
        except DeadlineExpired:  # not even the starts' rows: nothing is planned
            self.timed_out = True
            return [None] * self.uavs

    def run(self) -> SolverResult:
        with deadline.active(self.deadline):  # the oracle checks this run's own limit
            return self._run()

    def _run(self) -> SolverResult:
        start = time.perf_counter()
        seconds_before = self.problem.distances.seconds
        if self.problem.start_nodes is not None:
            routes = self._fixed_starts()
        else:
            routes = self._spread()
        spread_s = time.perf_counter() - start
        try:
            while self.seen.remaining and not self._late():
                picked = self._choose(routes, self._pdv, free_first=self.alpha < 1)
                if picked is None:
                    break
                k, r = picked
                self._visit(k, r, routes[r], "allocate")
        except DeadlineExpired:
            self.timed_out = True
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
