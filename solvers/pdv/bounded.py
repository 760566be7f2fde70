"""Bounded rows for the paper's greedy: the plan full rows give, for fewer distance searches.

Used when the distance oracle's ``rows`` is ``"bounded"`` (its default), never with a
``fleet``.  The plan is the one full rows give, to the last digit — the same picks, slots,
costs and trace.  How:

* **Rows that stop early.**  A stop's row comes from
  :meth:`~tcover.model.distances.DistanceOracle.site_row_within`: exact (bit for bit the full
  row's value) for every candidate within its reach, elsewhere only known to be farther.
  :class:`~solvers.pdv.route.Route` keeps, per stop, the row with a *lower bound* where the
  distance is not known — the larger of the reach and the straight 3D distance
  (:meth:`~tcover.model.distances.DistanceOracle.straight_bound`) — and where it is exact.  The
  insertion costs are computed by the same formulas from these rows; every operation in them
  is monotone, rounding included, so they are lower bounds of the full-rows costs, and bit for
  bit those costs wherever every operand is exact.  The length of every edge of a path is
  always exact: a new stop's row is made to know the stop after it (an A* point search,
  :meth:`~tcover.model.distances.DistanceOracle.site_distances`, when that is beyond its reach).
* **Proven picks.**  Among the pairs whose cheapest slot is exact, the best is taken as the
  full rows rank it (free first, ``V^alpha / dd^(1-alpha)``, lower candidate, lower UAV).  A
  pair known only by a lower bound of ``dd`` has an upper bound of its metric (times
  ``1 + METRIC_SLACK`` for the rounding of ``pow``); the pick stands only when no such bound
  can beat it under the same tie rule.  Otherwise the rows of the stops whose slots keep such
  a threat undecided are widened (at least ``ROW_GROWTH``, at most ``ROW_LEAP`` times their
  reach, or just the threats' exact distances by A* when that is cheaper) and the choice is
  made again.  Every row only ever gets farther, so this ends — at worst on full rows.  With
  ``alpha = 1`` distance plays no part: only the pick's own cost must be exact (it goes into
  the trace and chooses the slot).
* **Independent of the cache.**  What the oracle already holds (full rows, wider rows, A*
  values of an earlier run or solver) only makes more pairs exact sooner: the pick is the one
  the proof allows, which is the full rows' pick, whatever was known.
  ``tests/model/test_rows.py`` checks this with caches warmed at random.
* The spread-out phase (more UAVs than components) ranks ``dd^(1-beta) V^beta``, which
  favours far candidates: it takes full rows of its start points
  (:meth:`~solvers.pdv.greedy.GreedyRun._spread`).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from solvers.pdv.route import FREE, Route, best_on_route, better_pick

#: Relative slack on the upper bound of the metric of a candidate whose ``dd`` is known only
#: from below (``pow`` and the division round: 1e-12 is thousands of ulps).
METRIC_SLACK = 1e-12
#: A new stop's row first reaches this many times the median straight distance from a
#: candidate to its nearest neighbour (and at least its next stop).
FIRST_REACH = 3.0
#: A row that must reach farther is searched to at least ``ROW_GROWTH`` and at most
#: ``ROW_LEAP`` times its reach (beyond what the bound asks for, a winner is found sooner).
ROW_GROWTH = 2.0
ROW_LEAP = 4.0
#: An A* search to a candidate at straight distance ``s`` settles about this times ``s^2``
#: nodes per the density of a row of reach ``s`` (an empirical constant, reports/solver_notes.md);
#: the exact distances to a stop's few threats are searched that way when it costs less than
#: widening the row.
POINT_COST = 0.3


class BoundedRows:
    """The bounded rows of one greedy run's stops, and the proven pick on them.

    Parameters
    ----------
    problem
        The problem; its distance oracle gives the rows (``rows="bounded"``).
    """

    def __init__(self, problem):
        self.problem = problem
        self.reach: dict[int, float] = {}  # graph node → how far its row reaches (metres)
        self.site_comp = problem.distances.site_component()
        self.all_known = np.ones(problem.candidates.count, dtype=bool)
        self.all_known.flags.writeable = False

    @cached_property
    def first_reach(self) -> float:
        """How far a new stop's row reaches first (metres): :data:`FIRST_REACH` times the median
        straight distance from a candidate to its nearest neighbour."""
        xyz = self.problem.graph.xyz[self.problem.candidates.graph_node]
        if len(xyz) < 2:
            return 1.0
        gap = cKDTree(xyz).query(xyz, k=2)[0][:, 1]
        return max(FIRST_REACH * float(np.median(gap)), 1.0)

    def stop_row(self, node: int, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """A stop's bounded row as :class:`~solvers.pdv.route.Route` takes it.

        Parameters
        ----------
        node
            The stop's graph node.
        radius
            How far (metres) the row must reach at least.

        Returns
        -------
        row, known
            Metres to every candidate: exact within the row's reach (and ``inf`` to other
            components), elsewhere the larger of the reach and the straight distance (both
            lower bounds); and where it is exact.
        """
        oracle = self.problem.distances
        node = int(node)
        row, reach = oracle.site_row_within(node, radius, grow=ROW_GROWTH)
        self.reach[node] = reach
        if not np.isfinite(reach):
            return row, self.all_known
        known = (row < np.inf) | (self.site_comp != self.problem.graph.component_of(node))
        return np.where(known, row, np.maximum(reach, oracle.straight_bound(node))), known

    def start_row(self, node: int) -> tuple[np.ndarray, np.ndarray]:
        """The bounded row of a path's first stop (:meth:`stop_row` at the first reach)."""
        return self.stop_row(node, self.first_reach)

    def next_stop_row(self, k: int, route: Route) -> tuple[np.ndarray, np.ndarray]:
        """The bounded row of candidate ``k`` about to be inserted at its cheapest slot of
        ``route``: it must hold the new edge to the stop after it exactly (an A* search when
        that stop is beyond the first reach)."""
        node = int(self.problem.candidates.graph_node[k])
        row, known = self.start_row(node)
        s = int(route.best_slot[k])
        # The stop after k is a candidate (a fixed head is never after anything).
        if s < len(route.stops) and not known[route.stops[s]]:  # a far edge out of k
            self.problem.distances.site_distances(node, [route.stops[s]])
            row, known = self.stop_row(node, self.reach[node])
        return row, known

    # -- the proven pick -------------------------------------------------------------------

    def choose(self, routes: list[Route | None], gain: np.ndarray, alpha: float, metric):
        """The allocation's pick on bounded rows: the one full rows give, proven.

        Pairs whose ``dd`` is exact are ranked as on full rows; a pair known only by a lower
        bound of its ``dd`` has an upper bound of its metric (and may be free only if the
        bound is).  The best exact pair is the pick when every other pair's bound falls short
        of it under the tie rule; otherwise the rows that could change that are widened
        (:meth:`_widen`) and the choice made again.  With ``alpha = 1`` the metric is ``V``
        whatever ``dd`` is: only the pick's own ``dd`` must be made exact.

        Parameters
        ----------
        routes
            The UAVs' paths (``None``: a UAV without one).
        gain
            ``V`` of every candidate (zero for those not to be picked).
        alpha
            The coupling of ``V^alpha / dd^(1-alpha)``.
        metric
            That metric, ``metric(V, dd)``.

        Returns
        -------
        (k, r) or None
            The candidate and the route it goes into; ``None`` when no pair has ``V > 0`` and
            a finite ``dd``.
        """
        while True:
            winner, unsure = _exact_winner(routes, gain, alpha, metric)
            threats = []  # (r, candidates, thresholds): pairs that may still beat the winner
            for r, idx in unsure:
                threat = _threat(r, idx, routes[r].best[idx], gain, winner, alpha, metric)
                if threat is not None:
                    threats.append(threat)
            if not threats:
                if winner is None:
                    return None
                _, k, r = winner
                if routes[r].best_known[k]:
                    return k, r
                threats = [(r, np.array([k]), np.array([np.inf]))]  # alpha = 1: k's own dd
            self._widen(routes, threats)

    def _widen(self, routes: list[Route | None], threats) -> None:
        """Make the rows of the stops whose slots keep a threat undecided know more
        (:func:`_undecided_stops`), and refresh those stops on every route."""
        asks: dict[int, tuple[float, set]] = {}  # graph node → (radius, threat candidates)
        for r, idx, limit in threats:
            route = routes[r]
            ask, want = _undecided_stops(route, idx, limit)
            for q in np.flatnonzero(ask.any(axis=1)):
                node = self._stop_node(route, r, int(q))
                radius, cands = asks.get(node, (0.0, set()))
                cands.update(idx[ask[q]].tolist())
                asks[node] = (max(radius, float(want[q][ask[q]].max())), cands)
        grown = {node: self._grown_row(node, target, cands)
                 for node, (target, cands) in asks.items()}
        for r, route in enumerate(routes):
            if route is None:
                continue
            for p in range(len(route.stops)):
                node = self._stop_node(route, r, p)
                if node in grown:
                    route.refresh(p, *grown[node])

    def _grown_row(self, node: int, target: float, cands: set) -> tuple[np.ndarray, np.ndarray]:
        """Stop ``node``'s row knowing more: reaching ``target`` metres (at least
        :data:`ROW_GROWTH`, at most :data:`ROW_LEAP` times its reach), or — when A* point
        searches to the threats ``cands`` cost less (:data:`POINT_COST`) — the row it has with
        their exact distances."""
        oracle = self.problem.distances
        xyz = self.problem.graph.xyz
        reach = self.reach[node]
        radius = min(max(target * (1 + 1e-9), ROW_GROWTH * reach), ROW_LEAP * reach)
        cands = np.array(sorted(cands), dtype=np.int64)
        straight = np.linalg.norm(xyz[self.problem.candidates.graph_node[cands]] - xyz[node],
                                  axis=1)
        if POINT_COST * float((straight**2).sum()) < radius**2 - reach**2:
            oracle.site_distances(node, cands)
            return self.stop_row(node, reach)
        return self.stop_row(node, radius)

    def _stop_node(self, route: Route, r: int, p: int) -> int:
        """The graph node of stop ``p`` of route ``r`` (a fixed head: the UAV's start)."""
        stop = route.stops[p]
        if stop < 0:
            return int(self.problem.start_nodes[r])
        return int(self.problem.candidates.graph_node[stop])


def _exact_winner(routes: list[Route | None], gain: np.ndarray, alpha: float, metric):
    """The best pair whose key is exact, and the pairs whose key is not.

    Returns
    -------
    winner, unsure
        ``(key, k, r)`` as :func:`~solvers.pdv.route.best_on_route` keys it (``None``: no
        exact pair), and per route ``(r, candidates)`` with ``V > 0`` and a finite ``dd`` known
        only from below (none with ``alpha = 1``, where ``dd`` does not rank).
    """
    flat = alpha == 1.0
    positive = gain > 0
    winner = None
    unsure = []
    for r, route in enumerate(routes):
        if route is None:
            continue
        cost = route.best
        ok = positive & np.isfinite(cost)
        if not ok.any():
            continue
        exact = ok if flat else ok & route.best_known
        bounded = np.flatnonzero(ok & ~exact)
        if bounded.size:
            unsure.append((r, bounded))
        if not exact.any():
            continue
        key, k = best_on_route(gain, cost, exact, alpha < 1, metric)
        if better_pick(key, k, winner):
            winner = (key, k, r)
    return winner, unsure


def _threat(r: int, idx: np.ndarray, lower: np.ndarray, gain: np.ndarray, winner,
            alpha: float, metric):
    """Which of route ``r``'s unsure candidates ``idx`` may still beat ``winner``.

    Parameters
    ----------
    r, idx
        The route and its candidates whose ``dd`` is known only from below.
    lower
        Those lower bounds of ``dd`` (metres).
    gain
        ``V`` of every candidate.
    winner
        The best exact pair ``(key, k, r)``, or ``None``.
    alpha, metric
        The coupling and ``metric(V, dd)``.

    Returns
    -------
    (r, candidates, thresholds) or None
        The candidates whose upper bound of the metric beats the winner under the tie rule,
        each with the ``dd`` (metres) beyond which it loses (``inf`` without a winner);
        ``None`` when none may beat it.
    """
    if winner is None:
        return r, idx, np.full(idx.size, np.inf)
    tier = (lower <= FREE) if alpha < 1 else np.zeros(idx.size, dtype=bool)
    (wtier, wvalue), wk, wr = winner
    with np.errstate(divide="ignore"):
        upper = np.where(tier, gain[idx], metric(gain[idx], lower) * (1 + METRIC_SLACK))
    before = (idx < wk) | ((idx == wk) & (r < wr))
    beats = (tier > wtier) | ((tier == wtier) & (
        (upper > wvalue) | ((upper == wvalue) & before)))
    if not beats.any():
        return None
    idx = idx[beats]
    if wtier == 1:  # only a free insertion beats a free one: dd must exceed FREE
        limit = np.full(idx.size, FREE)
    else:  # the dd at which the metric falls to the winner's
        limit = (gain[idx] ** alpha / wvalue) ** (1 / (1 - alpha))
        limit = np.maximum(limit * (1 + 1e-9), FREE)
    return r, idx, limit


def _undecided_stops(route: Route, idx: np.ndarray, limit: np.ndarray):
    """The stops of ``route`` whose rows must reach farther to decide threats ``idx``.

    A threat ``e`` with threshold ``t`` (it loses once its ``dd`` exceeds ``t``) is undecided
    at every slot whose bound is at most ``min(t, c)``, ``c`` its cheapest exact slot (a slot
    bounded above that cannot be the cheapest), and at the slot of its cheapest bound.  Each
    such slot's stops that do not know ``e`` need to: a row reaching far enough for the bound
    to pass ``t`` — an end stop ``t``; the two stops of an edge ``(a, b)`` of length ``l``
    ``(t + l) / 2`` each, or ``t + l - d(b, e)`` when ``d(b, e)`` is known.

    Returns
    -------
    ask, want
        ``(stops, threats)``: whether the stop must learn the threat, and how far (metres)
        its row must then reach.
    """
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
        length = np.array([route.rows[q][route.stops[q + 1]] for q in range(n - 1)])[:, None]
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
    return ask, want
