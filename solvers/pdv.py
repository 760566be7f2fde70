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

Decisions the paper leaves open (the first design note was silent on them too):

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

Bounded rows (issue 14; the oracle's default ``rows="bounded"``, not with a ``fleet``)
    The plan is the one full rows give, to the last digit — the same picks, slots, costs and
    trace — for a fraction of the distance searches.  How:

    * **Rows that stop early.**  A stop's row comes from
      :meth:`~tcover.model.distances.DistanceOracle.site_row_within`: exact (bit for bit the full
      row's value) for every candidate within its reach, elsewhere only known to be farther.
      :class:`Route` keeps, per stop, the row with a *lower bound* where the distance is not
      known — the larger of the reach and the straight 3D distance
      (:meth:`~tcover.model.distances.DistanceOracle.straight_bound`) — and where it is exact.  The
      insertion costs are computed by the same formulas from these rows; every operation in
      them is monotone, rounding included, so they are lower bounds of the full-rows costs,
      and bit for bit those costs wherever every operand is exact.  The length of every edge
      of a path is always exact: a new stop's row is made to know the stop after it (an A*
      point search, :meth:`~tcover.model.distances.DistanceOracle.site_distances`, when that is
      beyond its reach).
    * **Proven picks.**  Among the pairs whose cheapest slot is exact, the best is taken as the
      full rows rank it (free first, ``V^alpha / dd^(1-alpha)``, lower candidate, lower UAV).
      A pair known only by a lower bound of ``dd`` has an upper bound of its metric (times
      ``1 + METRIC_SLACK`` for the rounding of ``pow``); the pick stands only when no such
      bound can beat it under the same tie rule.  Otherwise the rows of the stops whose slots
      keep such a threat undecided are widened (at least ``ROW_GROWTH``, at most ``ROW_LEAP``
      times their reach, or just the threats' exact distances by A* when that is cheaper) and
      the choice is made again.  Every row only ever gets farther, so this ends — at worst on
      full rows.  With ``alpha = 1`` distance plays no part: only the pick's own cost must be
      exact (it goes into the trace and chooses the slot).
    * **Independent of the cache.**  What the oracle already holds (full rows, wider rows,
      A* values of an earlier run or solver) only makes more pairs exact sooner: the pick is
      the one the proof allows, which is the full rows' pick, whatever was known.
      ``tests/model/test_rows.py`` checks this with caches warmed at random.
    * The spread-out phase (more UAVs than components) ranks ``dd^(1-beta) V^beta``, which
      favours far candidates: it takes full rows of its start points.

Missions (an instance with a ``fleet`` section, docs/design.md §14; an extension of Listing 1)
    Without ``fleet`` nothing below applies: the code path is the paper's, and its plans are
    the same to the last digit.  With one, each UAV builds its *sorties* one after the other
    and every insertion goes into its current (last) sortie:

    * **Sorties.**  A UAV with a launch site (``problem.start_nodes[u]``) starts with an empty
      sortie taking off there; there is no spread-out phase.  Without launch sites the
      spread-out phase chooses the bases as above — several UAVs may share a component, and
      how many each active component gets is the spread-out's choice — among the viewpoints
      that make a sortie on their own (take off there, capture, land), and a UAV's first
      sortie is its base.  With ``return`` a sortie is a closed tour from its take-off point
      (its launch site or base), and every edge-breaking insertion, the closing edge
      included, keeps it closed; nothing is inserted before the take-off point.  Without
      ``return`` a sortie is an open path from its take-off point (which, for a first sortie
      without a launch site, may itself move: an insertion in front of it, as in the paper).
    * **Limits.**  An insertion is a candidate only if the sortie, with it, stays within
      ``endurance`` — seconds exactly as :func:`tcover.model.fleet.sortie_time` counts them: the
      take-off climb, the legs, the landing descent and a capture per viewpoint — and within
      ``max_length``.  Every slot of the sortie (take-off, each edge, landing) is considered
      and the cheapest one that keeps the limits wins (front-most among equal costs).
    * **Δ, the insertion cost in the metric.**  For ``objective: length`` it is the length
      increase in metres (the paper's ``Δd``), the slot chosen by length.  For
      ``objective: makespan`` the slot is chosen by the sortie's time increase, and ``Δ`` is
      the time at which the UAV would then land, counted from the earliest time any UAV lands
      now: ``Δ = T_u + ΔT_u − min_v T_v`` (``T`` a UAV's time from first take-off to last
      landing, turnarounds included; ``ΔT_u`` includes the turnaround and the take-off and
      landing of a sortie the insertion would open).  *Why:* for the least-loaded UAV it is
      its own time increase — the paper's metric on time, so a single UAV plans for the
      shortest flight — while every other UAV also pays its lead over the least-loaded one,
      so work flows to the UAVs that would finish first and the finishing times balance.
      Measured against the alternatives on 180 random instances (generated 40×40 terrains,
      2–4 UAVs, five fleet settings, all fully covered): the increase of the plan's
      makespan with the UAV's own time increase breaking ties — zero for every UAV but the
      last to land, so most insertions rank as free and their distance is ignored — gave
      4 % longer makespans; the time increase plus the makespan increase, 16 % longer (it
      leaves UAVs idle); the UAV's plain completion time ``T_u + ΔT_u``, 1 % longer (it
      forgets distance as ``T_u`` grows; with one UAV it degenerates to the largest ``V``).
    * **New sorties.**  When no viewpoint with ``V > 0`` fits the current sortie of any UAV,
      each UAV whose current sortie is not empty and that has sorties left (``sorties``)
      opens a new one, taking off where its last landed (at its launch site or base with
      ``return``); the metric then chooses among them as among the UAVs.  When none can
      open one, the run stops with status ``partial``; the library counts what is left
      (``coverage.unreached``).  A sortie left empty is not flown.
    * **Exactness.**  Ranking uses the rows of the sortie's stops: metres
      (:meth:`~tcover.model.distances.DistanceOracle.site_row`) and seconds out and back along
      each stop's shortest-path tree (``site_time_rows``).  The leg *into* a stop ``y`` is
      ranked by ``y``'s tree reversed: exact when ``y`` is the launch site (the library draws
      that leg reversed from it), otherwise the time of the path the library flies whenever
      the shortest path is unique.  The chosen insertion is then confirmed with the
      candidate's own rows — every leg exactly as :mod:`tcover.model.missions` draws it — and
      when that breaks a limit the insertion is dropped from that slot (counted in
      ``statistics.rejected_insertions``) and the choice is made again.  So every sortie
      returned keeps its limits as the library recomputes them.
    * Status ``feasible`` when all of ``S_c`` is seen, ``time_limit`` when the deadline cut
      the run, ``partial`` when the limits did.  ``statistics.trace`` gains the sortie and
      the insertion's seconds; ``statistics.stopped`` says why the run ended.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from tcover import deadline
from tcover.deadline import DeadlineExpired
from tcover.model.coverage import SeenTracker
from tcover.model.missions import ground_height, reachable_candidates
from tcover.solver import Capabilities, Param, SolverResult

#: An insertion cheaper than this (metres) is free: the viewpoint lies on the way.
FREE = 1e-9
#: Bounded rows: relative slack on the upper bound of the metric of a candidate whose ``dd`` is
#: known only from below (``pow`` and the division round: 1e-12 is thousands of ulps).
METRIC_SLACK = 1e-12
#: Bounded rows: a new stop's row first reaches this many times the median straight distance
#: from a candidate to its nearest neighbour (and at least its next stop).
FIRST_REACH = 3.0
#: Bounded rows: a row that must reach farther is searched to at least ``ROW_GROWTH`` and at
#: most ``ROW_LEAP`` times its reach (beyond what the bound asks for, a winner is found sooner).
ROW_GROWTH = 2.0
ROW_LEAP = 4.0
#: Bounded rows: an A* search to a candidate at straight distance ``s`` settles about this
#: times ``s^2`` nodes per the density of a row of reach ``s`` (measured on the real DEMs); the
#: exact distances to a stop's few threats are searched that way when it costs less than
#: widening the row.
POINT_COST = 0.3


@dataclass
class Route:
    """An open path with its edge-breaking insertion costs for every candidate.

    ``slot`` ``s`` inserts before stop ``s`` (``0``: at the front, ``len``: at the end); the
    cheapest slot wins, the front-most among equal costs.  With a fixed head (a start position)
    nothing goes in front of it.

    Bounded rows (``known`` given): a stop's row holds the exact distance where ``known`` and
    a lower bound elsewhere; the costs computed from them by the same formulas are then lower
    bounds (every operation is monotone, rounding included) and exact where every operand is;
    ``best_known`` says where the cheapest slot and its cost are the exact ones.  The length of
    every edge of the path (the earlier stop's row at the later stop) must be exact.
    """

    stops: list[int]  # candidate indices; -1 for a fixed start node
    rows: list[np.ndarray]  # distances from each stop to every candidate (metres)
    options: list[np.ndarray]  # insertion cost at each slot, per candidate
    best: np.ndarray
    best_slot: np.ndarray
    fixed_head: bool
    known: list[np.ndarray] | None = None  # per stop, where its row is exact (None: all)
    slot_known: list[np.ndarray] | None = None  # per slot, where its cost is exact
    best_known: np.ndarray | None = None  # where best and best_slot are exact

    @classmethod
    def start(cls, stop: int, row: np.ndarray, fixed_head: bool,
              known: np.ndarray | None = None) -> Route:
        front = np.full_like(row, np.inf) if fixed_head else row.copy()
        options = [front, row.copy()]
        best = np.minimum(front, row)
        best_slot = np.where(front <= row, 0, 1)
        route = cls([stop], [row], options, best, best_slot, fixed_head)
        if known is not None:
            head = np.ones_like(known) if fixed_head else known.copy()
            route.known = [known]
            route.slot_known = [head, known.copy()]
            route.best_known = np.where(best_slot == 0, head, known)
        return route

    def _edge(self, a: int, b: int) -> np.ndarray:
        """Cost of inserting each candidate between stops ``a`` and ``b`` (positions)."""
        ra, rb = self.rows[a], self.rows[b]
        return np.maximum(ra + rb - ra[self.stops[b]], 0.0)

    def _slot_cost(self, s: int) -> tuple[np.ndarray, np.ndarray | None]:
        """The cost of slot ``s`` for every candidate and where it is exact."""
        n = len(self.stops)
        known = self.known
        if s == 0:
            if self.fixed_head:
                cost = np.full_like(self.rows[0], np.inf)
                return cost, None if known is None else np.ones_like(known[0])
            return self.rows[0].copy(), None if known is None else known[0].copy()
        if s == n:
            return self.rows[-1].copy(), None if known is None else known[-1].copy()
        return self._edge(s - 1, s), None if known is None else known[s - 1] & known[s]

    def _reselect(self, idx: np.ndarray) -> None:
        """Cheapest slot (the front-most among equal costs) of candidates ``idx``, anew."""
        table = np.stack([o[idx] for o in self.options])
        i = table.argmin(axis=0)
        self.best_slot[idx] = i
        self.best[idx] = table.min(axis=0)
        if self.known is not None:
            self.best_known[idx] = np.stack([k[idx] for k in self.slot_known])[
                i, np.arange(idx.size)]

    def _improve(self, slot: int, cost: np.ndarray, known, skip: np.ndarray | None) -> None:
        """Candidates for which slot ``slot`` is now the cheapest (front-most among equal)."""
        better = (cost < self.best) | ((cost == self.best) & (slot < self.best_slot))
        if skip is not None:
            better &= ~skip
        self.best[better] = cost[better]
        self.best_slot[better] = slot
        if known is not None:
            self.best_known[better] = known[better]

    def insert(self, k: int, row: np.ndarray, known: np.ndarray | None = None) -> None:
        """Insert candidate ``k`` at its cheapest slot; update the costs incrementally."""
        s = int(self.best_slot[k])
        broken = self.best_slot == s
        self.stops.insert(s, k)
        self.rows.insert(s, row)
        if self.known is not None:
            self.known.insert(s, known)
        # The broken slot s becomes two: before k (slot s) and after k (slot s + 1).
        before, known_before = self._slot_cost(s)
        after, known_after = self._slot_cost(s + 1)
        self.options[s:s + 1] = [before, after]
        if self.known is not None:
            self.slot_known[s:s + 1] = [known_before, known_after]
        self.best_slot[self.best_slot > s] += 1
        # Cheapest slot, the front-most among equal costs (as a scan from the front).
        self._improve(s, before, known_before, broken)
        self._improve(s + 1, after, known_after, broken)
        # Candidates whose best slot was the broken one: their minimum over every slot.
        stale = np.flatnonzero(broken)
        if stale.size:
            self._reselect(stale)

    def refresh(self, p: int, row: np.ndarray, known: np.ndarray) -> None:
        """Stop ``p``'s row is known farther (bounded rows only): its two slots anew.

        The new bounds are no lower than the old ones, so only candidates whose cheapest slot
        was one of the two need the minimum over every slot again; the others are checked for
        an improvement all the same."""
        self.rows[p] = row
        self.known[p] = known
        affected = (self.best_slot == p) | (self.best_slot == p + 1)
        for s in (p, p + 1):
            self.options[s], self.slot_known[s] = self._slot_cost(s)
        for s in (p, p + 1):
            self._improve(s, self.options[s], self.slot_known[s], affected)
        stale = np.flatnonzero(affected)
        if stale.size:
            self._reselect(stale)

    @property
    def visits(self) -> list[int]:
        return [k for k in self.stops if k >= 0]


class PDVSolver:
    """The paper's coupled per-distance-visibility greedy (see the module docstring)."""

    name = "pdv"
    description = ("coupled greedy of the paper: spread-out start points, then allocation by "
                   "V^alpha / dd^(1-alpha) with edge-breaking insertion; with a fleet, into "
                   "sorties within their endurance")
    capabilities = Capabilities(cones=True, starts=True, exact=False, launch=True, returns=True,
                                endurance=True, sorties=True, makespan=True)
    parameters = (
        Param("alpha", float, 0.7, "coupling of visibility and distance in V^a / dd^(1-a)",
              0.0, 1.0),
        Param("beta", float, 0.22, "spread-out coupling in dd^(1-b) * V^b", 0.0, 1.0),
    )

    def available(self) -> bool:
        return True

    def solve(self, problem, uavs, params, seed, time_limit):
        if problem.instance.fleet is not None:
            return _FleetRun(problem, uavs, params, time_limit).run()
        return _PDVRun(problem, uavs, params, time_limit).run()


def _best_on_route(gain, cost, allowed, free_first: bool, metric):
    """The best candidate for one route among ``allowed``: ``(key, k)`` with ``key = (1, V)``
    for a free insertion (``dd <= FREE``, with ``free_first``: the largest gain ``V`` among
    them) and ``(0, metric(V, dd))`` otherwise; ``argmax`` takes the lowest index on ties.
    Keys compare across routes (a free insertion beats any other)."""
    free = allowed & (cost <= FREE) if free_first else None
    if free is not None and free.any():
        value = np.where(free, gain, -np.inf)
        k = int(np.argmax(value))
        return (1, float(value[k])), k
    score = np.full(gain.shape, -np.inf)
    score[allowed] = metric(gain[allowed], cost[allowed])
    k = int(np.argmax(score))
    return (0, float(score[k])), k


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
        oracle = problem.distances
        # Bounded rows (module docstring): the oracle's ``rows`` says; the fleet keeps full ones.
        self.bounded = getattr(oracle, "rows", "full") == "bounded"
        self.rounds = 0  # certifications that had to widen rows
        self.point_queries = 0
        if self.bounded:
            self.reach: dict[int, float] = {}  # graph node → how far its row reaches
            self.site_comp = oracle.site_component()
            self._all_known = np.ones(problem.candidates.count, dtype=bool)
            self._all_known.flags.writeable = False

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
            key, k = _best_on_route(gain, cost, ok, free_first, metric)
            if best is None or key > best[0] or (key == best[0] and k < best[1]):
                best = (key, k, r)
        return None if best is None else (best[1], best[2])

    # -- bounded rows (module docstring) ----------------------------------------------------

    def _first_reach(self) -> float:
        """How far a new stop's row reaches first: :data:`FIRST_REACH` times the median
        straight distance from a candidate to its nearest neighbour (computed once)."""
        if not hasattr(self, "_reach0"):
            xyz = self.problem.graph.xyz[self.problem.candidates.graph_node]
            if len(xyz) < 2:
                self._reach0 = 1.0
            else:
                gap = cKDTree(xyz).query(xyz, k=2)[0][:, 1]
                self._reach0 = max(FIRST_REACH * float(np.median(gap)), 1.0)
        return self._reach0

    def _stop_row(self, node: int, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """A stop's bounded row as :class:`Route` takes it: the exact distance to every
        candidate within the row's reach (and ``inf`` to other components), elsewhere the
        larger of the reach and the straight distance (both lower bounds); and where it is
        exact."""
        oracle = self.problem.distances
        node = int(node)
        row, reach = oracle.site_row_within(node, radius, grow=ROW_GROWTH)
        self.reach[node] = reach
        if not np.isfinite(reach):
            return row, self._all_known
        known = (row < np.inf) | (self.site_comp != self.problem.graph.component_of(node))
        return np.where(known, row, np.maximum(reach, oracle.straight_bound(node))), known

    def _next_stop_row(self, k: int, route: Route) -> tuple[np.ndarray, np.ndarray]:
        """The bounded row of candidate ``k`` about to be inserted at its cheapest slot: it
        must hold the new edge to the stop after it exactly."""
        s = int(route.best_slot[k])
        node = int(self.problem.candidates.graph_node[k])
        self.rows_requested += 1
        if s == len(route.stops):  # at the end: no edge out of k
            return self._stop_row(node, self._first_reach())
        after = route.stops[s]  # a candidate (a fixed head is never after anything)
        row, known = self._stop_row(node, self._first_reach())
        if not known[after]:  # a far edge: its exact length by an A* search
            self.point_queries += 1
            self.problem.distances.site_distances(node, [after])
            row, known = self._stop_row(node, self.reach[node])
        return row, known

    def _choose_bounded(self, routes: list[Route | None]):
        """:meth:`_choose` of the allocation on bounded rows: the same pick, proven.

        Pairs whose ``dd`` is exact are ranked as :meth:`_choose` ranks them; a pair known only
        by a lower bound of its ``dd`` has an upper bound of its metric (and may be free only
        if the bound is).  The best exact pair is the pick when every other pair's bound falls
        short of it under the tie rule; otherwise the rows that could change that are widened
        (:meth:`_widen`) and the choice made again.  With ``alpha = 1`` the metric is ``V``
        whatever ``dd`` is: only the pick's own ``dd`` must be made exact."""
        free_first = self.alpha < 1
        flat = self.alpha == 1.0
        while True:
            gain = self._gains()
            positive = gain > 0
            winner = None  # (key, k, r) of the best pair whose key is exact
            open_pairs = []  # (r, candidates) whose key is not exact
            for r, route in enumerate(routes):
                if route is None:
                    continue
                cost = route.best
                ok = positive & np.isfinite(cost)
                if not ok.any():
                    continue
                exact = ok if flat else ok & route.best_known
                if not flat and not exact.all() and (ok & ~exact).any():
                    open_pairs.append((r, np.flatnonzero(ok & ~exact)))
                if not exact.any():
                    continue
                key, k = _best_on_route(gain, cost, exact, free_first, self._pdv)
                if winner is None or key > winner[0] or (key == winner[0] and k < winner[1]):
                    winner = (key, k, r)
            threats = []  # (r, candidates, thresholds): pairs that may still beat the winner
            for r, idx in open_pairs:
                lower = routes[r].best[idx]
                tier = (lower <= FREE) if free_first else np.zeros(idx.size, dtype=bool)
                if winner is None:
                    threats.append((r, idx, np.full(idx.size, np.inf)))
                    continue
                (wtier, wvalue), wk, wr = winner
                with np.errstate(divide="ignore"):
                    upper = np.where(tier, gain[idx],
                                     self._pdv(gain[idx], lower) * (1 + METRIC_SLACK))
                before = (idx < wk) | ((idx == wk) & (r < wr))
                beats = (tier > wtier) | ((tier == wtier) & (
                    (upper > wvalue) | ((upper == wvalue) & before)))
                if not beats.any():
                    continue
                idx = idx[beats]
                if wtier == 1:  # only a free insertion beats a free one: dd must exceed FREE
                    limit = np.full(idx.size, FREE)
                else:  # the dd at which the metric falls to the winner's
                    limit = (gain[idx] ** self.alpha / wvalue) ** (1 / (1 - self.alpha))
                    limit = np.maximum(limit * (1 + 1e-9), FREE)
                threats.append((r, idx, limit))
            if not threats:
                if winner is None:
                    return None
                _, k, r = winner
                if routes[r].best_known[k]:
                    return k, r
                threats = [(r, np.array([k]), np.array([np.inf]))]  # flat: k's own dd
            self.rounds += 1
            self._widen(routes, threats)

    def _widen(self, routes: list[Route | None], threats) -> None:
        """Make the rows of the stops whose slots keep a threat undecided know more.

        A threat ``e`` on route ``r`` with threshold ``t`` (it loses once its ``dd`` exceeds
        ``t``) is undecided at every slot whose bound is at most ``min(t, c)``, ``c`` its
        cheapest exact slot (a slot bounded above that cannot be the cheapest), and at the
        slot of its cheapest bound.  Each such slot's stops that do not know ``e`` need to:
        either the exact ``d(stop, e)`` (an A* search, when the few threats of a stop cost
        less that way) or a row reaching far enough for the bound to pass ``t`` — an end stop
        ``t``; the two stops of an edge ``(a, b)`` of length ``l`` ``(t + l) / 2`` each, or
        ``t + l - d(b, e)`` when ``d(b, e)`` is known — at least :data:`ROW_GROWTH` and at
        most :data:`ROW_LEAP` times the reach it has."""
        asks: dict[int, tuple[float, set]] = {}  # graph node → (radius, threat candidates)
        for r, idx, limit in threats:
            route = routes[r]
            n = len(route.stops)
            options = np.stack(route.options)[:, idx]
            sk = np.stack(route.slot_known)[:, idx]
            bound = np.minimum(limit, np.where(sk, options, np.inf).min(axis=0))
            need = options <= bound
            need[route.best_slot[idx], np.arange(idx.size)] = True  # the cheapest bound's slot
            need &= ~sk
            t = np.where(np.isfinite(bound), bound, 0.0)[None, :]  # 0: just widen
            kn = np.stack(route.known)[:, idx]
            ask = np.zeros((n, idx.size), dtype=bool)
            want = np.full((n, idx.size), -np.inf)
            if not route.fixed_head:
                ask[0] |= need[0]
                want[0] = np.where(need[0], t[0], want[0])
            ask[n - 1] |= need[n]
            want[n - 1] = np.where(need[n], np.maximum(want[n - 1], t[0]), want[n - 1])
            if n > 1:
                rows = np.stack(route.rows)[:, idx]
                length = np.array([route.rows[q][route.stops[q + 1]]
                                   for q in range(n - 1)])[:, None]
                half = (t + length) / 2
                edge = need[1:n]
                before = edge & ~kn[:-1]  # the stop before each edge does not know e
                after = edge & ~kn[1:]
                ta = np.where(kn[1:], t + length - rows[1:], half)
                tb = np.where(kn[:-1], t + length - rows[:-1], half)
                ask[:-1] |= before
                ask[1:] |= after
                want[:-1] = np.where(before, np.maximum(want[:-1], ta), want[:-1])
                want[1:] = np.where(after, np.maximum(want[1:], tb), want[1:])
            for q in np.flatnonzero(ask.any(axis=1)):
                node = self._stop_node(route, r, int(q))
                radius, cands = asks.get(node, (0.0, set()))
                cands.update(idx[ask[q]].tolist())
                asks[node] = (max(radius, float(want[q][ask[q]].max())), cands)
        oracle = self.problem.distances
        nodes = self.problem.candidates.graph_node
        xyz = self.problem.graph.xyz
        grown: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for node, (target, cands) in asks.items():
            reach = self.reach[node]
            radius = min(max(target * (1 + 1e-9), ROW_GROWTH * reach), ROW_LEAP * reach)
            cands = np.array(sorted(cands), dtype=np.int64)
            straight = np.linalg.norm(xyz[nodes[cands]] - xyz[node], axis=1)
            if POINT_COST * float((straight**2).sum()) < radius**2 - reach**2:
                self.point_queries += cands.size
                oracle.site_distances(node, cands)
                grown[node] = self._stop_row(node, reach)
            else:
                grown[node] = self._stop_row(node, radius)
        for r, route in enumerate(routes):
            if route is None:
                continue
            for p in range(len(route.stops)):
                node = self._stop_node(route, r, p)
                if node in grown:
                    route.refresh(p, *grown[node])

    def _stop_node(self, route: Route, r: int, p: int) -> int:
        stop = route.stops[p]
        if stop < 0:
            return int(self.problem.start_nodes[r])
        return int(self.problem.candidates.graph_node[stop])

    def _visit(self, k: int, r: int, route: Route, kind: str) -> None:
        gain, cost = float(self.seen.gain[k]), float(route.best[k])
        node = self.problem.candidates.graph_node[k]
        if route.known is None:
            route.insert(k, self._row(node))
        else:
            route.insert(k, *self._next_stop_row(k, route))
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
                # first: a cut here changes nothing
                path = self._start_route(k, cands.graph_node[k], False)
                self.trace.append(["spread", k, len(starts), float(gain[k]), None])
                paths[c] = path
                self.chosen[k] = True
                self.seen.see(k)
                starts.append(k)
            comps = list(paths)
            if len(starts) < self.uavs and comps and self.bounded:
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

    def _fixed_starts(self) -> list[Route | None]:
        try:
            return [self._start_route(-1, node, True) for node in self.problem.start_nodes]
        except DeadlineExpired:  # not even the starts' rows: nothing is planned
            self.timed_out = True
            return [None] * self.uavs

    def _start_route(self, stop: int, node: int, fixed_head: bool) -> Route:
        if not self.bounded:
            return Route.start(stop, self._row(node), fixed_head)
        self.rows_requested += 1
        row, known = self._stop_row(node, self._first_reach())
        return Route.start(stop, row, fixed_head, known)

    def run(self) -> SolverResult:
        with deadline.active(self.deadline):  # the oracle checks this run's own limit
            return self._run()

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
        try:
            while self.seen.remaining and not self._late():
                if self.bounded:
                    picked = self._choose_bounded(routes)
                else:
                    picked = self._choose(routes, self._pdv, free_first=self.alpha < 1)
                if picked is None:
                    break
                k, r = picked
                self._visit(k, r, routes[r], "allocate")
                self._progress()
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


# --------------------------------------------------------------------------------------------
# The fleet extension (issue 12)


@dataclass
class _Stop:
    """A node a sortie passes (a viewpoint, a launch site, a take-off point) and its rows:
    metres to every candidate, seconds out to every candidate along its shortest-path tree and
    back along the same paths reversed (:meth:`~tcover.model.distances.DistanceOracle.site_time_rows`).
    """

    node: int
    site: int  # the candidate at this node, -1 for none
    dist: np.ndarray
    out: np.ndarray
    back: np.ndarray


class _Sortie:
    """One sortie under construction: its nodes from take-off to landing, their legs' exact
    lengths and times, and for every slot the insertion cost of every candidate in metres and
    seconds (see the module docstring)."""

    def __init__(self, run, head: _Stop, head_visit: bool, launch: _Stop | None, closed: bool,
                 free_head: bool):
        self.run = run
        self.launch = launch
        self.closed = closed
        self.free_head = free_head
        self.seq = [head] + ([head] if closed else [])
        self.visit = [head_visit] + ([False] if closed else [])
        self.edges = [(0.0, 0.0)] if closed else []
        self._totals()
        self.slots = [self._slot(p) for p in range(len(self.seq) + 1)]
        self.rank()

    @property
    def visits(self) -> list[int]:
        return [s.site for s, v in zip(self.seq, self.visit, strict=True) if v]

    @property
    def empty(self) -> bool:
        return not any(self.visit)

    def _totals(self) -> None:
        run = self.run
        self.length = float(sum(e[0] for e in self.edges))
        self.seconds = (run.node_climb(self.seq[0].node) + sum(e[1] for e in self.edges)
                        + run.node_descent(self.seq[-1].node) + run.capture * sum(self.visit))

    def _allowed(self, p: int) -> bool:
        n = len(self.seq)
        if p == 0:
            return self.free_head
        if p == n:
            return not self.closed
        return True

    def _slot(self, p: int):
        """``(metres, seconds, banned)`` of inserting each candidate at position ``p`` of
        ``seq``, or ``None`` where nothing may go."""
        if not self._allowed(p):
            return None
        run, seq = self.run, self.seq
        if p == 0:  # a new take-off point (open paths without a launch site only)
            y = seq[0]
            dlen = np.array(y.dist, dtype=np.float64)
            dt = run.climb_s - run.node_climb(y.node) + y.back + run.capture
        elif p == len(seq):  # a new landing point (open paths)
            x = seq[-1]
            dlen = np.array(x.dist, dtype=np.float64)
            dt = x.out + run.descent_s - run.node_descent(x.node) + run.capture
        else:
            x, y = seq[p - 1], seq[p]
            length, seconds = self.edges[p - 1]
            dlen = np.maximum(x.dist + y.dist - length, 0.0)  # as Route._edge
            # The leg into y: exact when y is the launch site (drawn reversed from it), else
            # the time along y's tree reversed — the same path when it is unique.
            dt = x.out + y.back - seconds + run.capture
        return dlen, dt, np.zeros(dlen.shape, dtype=bool)

    def leg(self, a: _Stop, b: _Stop) -> tuple[float, float]:
        """Exact metres and seconds of the leg ``a → b`` as :mod:`tcover.model.missions` draws it:
        into the launch site reversed from it, otherwise along ``a``'s tree."""
        if a.node == b.node:
            return 0.0, 0.0
        if self.launch is not None and b.node == self.launch.node:
            return float(self.launch.dist[a.site]), float(self.launch.back[a.site])
        assert b.site >= 0, "a leg ends at a viewpoint or at the launch site"
        return float(a.dist[b.site]), float(a.out[b.site])

    def trial(self, e: _Stop, p: int) -> tuple[list, list, list]:
        """``seq``, ``visit`` and ``edges`` with ``e`` inserted at ``p`` (exact legs)."""
        seq = self.seq[:p] + [e] + self.seq[p:]
        visit = self.visit[:p] + [True] + self.visit[p:]
        if p == 0:
            edges = [self.leg(e, self.seq[0])] + self.edges
        elif p == len(self.seq):
            edges = self.edges + [self.leg(self.seq[-1], e)]
        else:
            edges = (self.edges[:p - 1] + [self.leg(self.seq[p - 1], e),
                                          self.leg(e, self.seq[p])] + self.edges[p:])
        return seq, visit, edges

    def limits_hold(self, trial) -> bool:
        """Whether the sortie of a :meth:`trial` keeps the endurance and length limits."""
        run = self.run
        seq, visit, edges = trial
        length = float(sum(x[0] for x in edges))
        seconds = (run.node_climb(seq[0].node) + sum(x[1] for x in edges)
                   + run.node_descent(seq[-1].node) + run.capture * sum(visit))
        return length <= run.max_length and seconds <= run.endurance

    def insert(self, p: int, trial) -> None:
        """Make a :meth:`trial` at slot ``p`` the sortie; update the slots it changed."""
        self.seq, self.visit, self.edges = trial
        self._totals()
        self.slots[p:p + 1] = [self._slot(p), self._slot(p + 1)]
        self.rank()

    def ban(self, k: int, p: int) -> None:
        """Candidate ``k`` may not go at slot ``p`` (its exact legs break a limit)."""
        self.slots[p][2][k] = True
        self.rank()

    def rank(self) -> None:
        """Per candidate, the cheapest slot that keeps the limits (by the estimates), the
        front-most among equal costs: in metres for ``length``, in seconds for ``makespan``."""
        run = self.run
        ps = [p for p, s in enumerate(self.slots) if s is not None]
        tl = np.stack([self.slots[p][0] for p in ps])
        tt = np.stack([self.slots[p][1] for p in ps])
        ok = np.isfinite(tl) & np.isfinite(tt) & ~np.stack([self.slots[p][2] for p in ps])
        if np.isfinite(run.max_length):
            ok &= self.length + tl <= run.max_length
        if np.isfinite(run.endurance):
            ok &= self.seconds + tt <= run.endurance
        key = np.where(ok, tl if run.objective == "length" else tt, np.inf)
        i = key.argmin(axis=0)
        cols = np.arange(key.shape[1])
        self.best_slot = np.asarray(ps)[i]
        self.best_len = tl[i, cols]
        self.best_time = tt[i, cols]
        self.fits = ok[i, cols]


class _UAVPlan:
    """A UAV's sorties so far; the last is the one insertions go into."""

    def __init__(self, first: _Sortie, turnaround: float):
        self.sorties = [first]
        self.turnaround = turnaround

    @property
    def current(self) -> _Sortie:
        return self.sorties[-1]

    def seconds(self) -> float:
        """From the first take-off to the last landing (empty sorties do not fly)."""
        flown = [s.seconds for s in self.sorties if not s.empty]
        return float(sum(flown) + self.turnaround * max(len(flown) - 1, 0))

    def increase(self, sortie_increase: np.ndarray) -> np.ndarray:
        """The UAV's time increase for each candidate inserted into its current sortie."""
        cur = self.current
        if not cur.empty:
            return sortie_increase
        before = any(not s.empty for s in self.sorties[:-1])
        return (self.turnaround if before else 0.0) + cur.seconds + sortie_increase


class _FleetRun(_PDVRun):
    """The greedy for an instance with a ``fleet`` section (module docstring)."""

    def __init__(self, problem, uavs, params, time_limit):
        super().__init__(problem, uavs, params, time_limit)
        self.bounded = False  # sorties rank on full rows and their shortest-path trees
        fleet = problem.instance.fleet
        self.fleet = fleet
        self.objective = fleet.objective
        self.endurance = np.inf if fleet.endurance is None else float(fleet.endurance)
        self.max_length = np.inf if fleet.max_length is None else float(fleet.max_length)
        speed = fleet.speed
        self.capture = float(speed.capture)
        self._ground = ground_height
        nodes = problem.candidates.graph_node
        rise = np.array([self._rise(n) for n in nodes])
        self.climb_s = rise / speed.climb  # take-off climb to each candidate, seconds
        self.descent_s = rise / speed.descent  # landing descent from it
        self.site_of = {int(n): k for k, n in enumerate(nodes)}
        self.rejected = 0

    def _rise(self, node: int) -> float:
        """Metres from the ground up to graph node ``node``."""
        return max(float(self.problem.graph.xyz[node, 2]) - self._ground(self.problem, node),
                   0.0)

    def node_climb(self, node: int) -> float:
        return self._rise(node) / self.fleet.speed.climb

    def node_descent(self, node: int) -> float:
        return self._rise(node) / self.fleet.speed.descent

    def _stop(self, node: int) -> _Stop:
        node = int(node)
        self.rows_requested += 1
        oracle = self.problem.distances
        dist = oracle.site_row(node)
        out, back = oracle.site_time_rows(node)
        return _Stop(node, self.site_of.get(node, -1), dist, out, back)

    # -- the UAVs' first sorties ---------------------------------------------------------------

    def _launch_plans(self) -> list[_UAVPlan | None]:
        closed = self.fleet.return_to_launch
        stops: dict[int, _Stop] = {}
        plans = []
        try:
            for node in self.problem.start_nodes:
                node = int(node)
                if node not in stops:
                    stops[node] = self._stop(node)
                launch = stops[node]
                plans.append(_UAVPlan(_Sortie(self, launch, False, launch, closed, False),
                                      self.fleet.turnaround))
        except DeadlineExpired:
            self.timed_out = True
            return [None] * self.uavs
        return plans

    def _spread_plans(self) -> list[_UAVPlan | None]:
        blocked = ~reachable_candidates(self.problem, None) & ~self.chosen
        self.chosen |= blocked  # a base must be a sortie on its own
        routes = self._spread()
        self.chosen &= ~blocked
        closed = self.fleet.return_to_launch
        plans: list[_UAVPlan | None] = []
        for route in routes:
            if route is None:
                plans.append(None)
                continue
            k = route.stops[0]
            head = self._stop(self.problem.candidates.graph_node[k])  # cached: no new row
            plans.append(_UAVPlan(_Sortie(self, head, True, None, closed, not closed),
                                  self.fleet.turnaround))
        return plans

    # -- allocation ----------------------------------------------------------------------------

    def _costs(self, plans) -> list[np.ndarray | None]:
        """Per UAV the insertion cost ``Δ`` of every candidate into its current sortie at the
        slot :meth:`_Sortie.rank` chose (module docstring): metres for ``length``; for
        ``makespan``, seconds from the earliest time any UAV lands now to the time this UAV
        would land with the candidate."""
        if self.objective == "length":
            return [None if plan is None else np.maximum(plan.current.best_len, 0.0)
                    for plan in plans]
        times = [None if plan is None else plan.seconds() for plan in plans]
        earliest = min((t for t in times if t is not None), default=0.0)
        return [None if plan is None else
                np.maximum(now + plan.increase(plan.current.best_time) - earliest, 0.0)
                for plan, now in zip(plans, times, strict=True)]

    def _choose_fleet(self, plans) -> tuple[int, int] | None:
        """The (candidate, UAV) maximising ``V^alpha / Δ^(1-alpha)`` over candidates with
        ``V > 0`` that fit the UAV's current sortie; free insertions first when
        ``alpha < 1``; ties to the lower candidate, then the lower UAV (as :meth:`_choose`)."""
        gain = self._gains()
        best = None
        for u, cost in enumerate(self._costs(plans)):
            if cost is None:
                continue
            ok = (gain > 0) & plans[u].current.fits & np.isfinite(cost)
            if not ok.any():
                continue
            key, k = _best_on_route(gain, cost, ok, self.alpha < 1, self._pdv)
            if best is None or key > best[0] or (key == best[0] and k < best[1]):
                best = (key, k, u)
        return None if best is None else (best[1], best[2])

    def _open_sorties(self, plans) -> bool:
        """A new sortie for every UAV whose current one is not empty and has sorties left."""
        opened = False
        for plan in plans:
            if plan is None or plan.current.empty or len(plan.sorties) >= self.fleet.sorties:
                continue
            cur = plan.current
            head = cur.seq[0] if cur.closed else cur.seq[-1]
            plan.sorties.append(_Sortie(self, head, False, cur.launch, cur.closed, False))
            opened = True
        return opened

    def _run(self) -> SolverResult:
        start = time.perf_counter()
        seconds_before = self.problem.distances.seconds
        plans = (self._launch_plans() if self.problem.start_nodes is not None
                 else self._spread_plans())
        spread_s = time.perf_counter() - start
        stopped = "everything seen"
        try:
            while self.seen.remaining and not self._late():
                picked = self._choose_fleet(plans)
                if picked is None:
                    if self._open_sorties(plans):
                        continue
                    stuck = self.fleet.limited and (self._gains() > 0).any()
                    stopped = "nothing fits" if stuck else "nothing sees more"
                    break
                k, u = picked
                cur = plans[u].current
                p = int(cur.best_slot[k])
                gain, dlen, dt = float(self.seen.gain[k]), float(cur.best_len[k]), \
                    float(cur.best_time[k])
                stop = self._stop(self.problem.candidates.graph_node[k])
                trial = cur.trial(stop, p)
                if not cur.limits_hold(trial):  # an estimated leg was not the leg flown
                    self.rejected += 1
                    cur.ban(k, p)
                    continue
                cur.insert(p, trial)
                self.chosen[k] = True
                self.seen.see(k)
                self.trace.append(["allocate", k, u, len(plans[u].sorties) - 1, gain, dlen, dt])
                self._progress()
        except DeadlineExpired:
            self.timed_out = True
        if self.timed_out and self.seen.remaining:
            stopped = "time limit"
        if not self.seen.remaining:
            status = "feasible"
        elif self.timed_out:
            status = "time_limit"
        else:
            status = "partial" if stopped == "nothing fits" else "infeasible"
        sorties = [[] if plan is None else [s.visits for s in plan.sorties] for plan in plans]
        trace = [t if t[0] != "spread" else [t[0], t[1], t[2], 0, t[3], t[4], None]
                 for t in self.trace]
        oracle = self.problem.distances
        return SolverResult.of_sorties(sorties, status, statistics={
            "spread_points": self.spread_points,
            "allocation_steps": sum(1 for t in self.trace if t[0] == "allocate"),
            "trace": trace,
            "trace_columns": ["phase", "candidate", "uav", "sortie", "gain", "insertion_m",
                              "insertion_s"],
            "unseen_left": self.seen.remaining,
            "stopped": stopped,
            "rejected_insertions": self.rejected,
            "sorties_per_uav": [0 if plan is None else
                                sum(not s.empty for s in plan.sorties) for plan in plans],
            "distance_rows": self.rows_requested,
            "distance_seconds": oracle.seconds - seconds_before,
            "spread_seconds": spread_s,
        })
