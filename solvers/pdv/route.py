"""An open path of the greedy and the cheapest edge-breaking insertion of every candidate into it.

Both of ``pdv``'s paths rank their insertions with :func:`best_on_route`; the paper's greedy
(:mod:`solvers.pdv.greedy`) keeps its paths as :class:`Route` objects, whose insertion costs are
updated incrementally: after an insertion only the two new edges are costed, and the minimum over
every slot is recomputed only for the candidates whose cheapest slot was the edge just broken.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: An insertion cheaper than this (metres) is free: the viewpoint lies on the way.
FREE = 1e-9


@dataclass
class Route:
    """An open path with its edge-breaking insertion costs for every candidate.

    ``slot`` ``s`` inserts before stop ``s`` (``0``: at the front, ``len``: at the end); the
    cheapest slot wins, the front-most among equal costs.  With a fixed head (a start position)
    nothing goes in front of it.

    Bounded rows (``known`` given, :mod:`solvers.pdv.bounded`): a stop's row holds the exact
    distance where ``known`` and a lower bound elsewhere; the costs computed from them by the
    same formulas are then lower bounds (every operation is monotone, rounding included) and
    exact where every operand is; ``best_known`` says where the cheapest slot and its cost are
    the exact ones.  The length of every edge of the path (the earlier stop's row at the later
    stop) must be exact.
    """

    stops: list[int]  # candidate indices; -1 for a fixed start node
    rows: list[np.ndarray]  # distances from each stop to every candidate (metres)
    options: list[np.ndarray]  # insertion cost at each slot, per candidate (metres)
    best: np.ndarray  # per candidate, the cheapest slot's cost (metres)
    best_slot: np.ndarray
    fixed_head: bool
    known: list[np.ndarray] | None = None  # per stop, where its row is exact (None: all)
    slot_known: list[np.ndarray] | None = None  # per slot, where its cost is exact
    best_known: np.ndarray | None = None  # where best and best_slot are exact

    @classmethod
    def start(cls, stop: int, row: np.ndarray, fixed_head: bool,
              known: np.ndarray | None = None) -> Route:
        """A path of one stop.

        Parameters
        ----------
        stop
            The candidate index of the stop, ``-1`` for a fixed start node.
        row
            Metres from the stop to every candidate (with ``known``: lower bounds where not
            known).
        fixed_head
            Whether nothing may be inserted in front of the stop (a start position).
        known
            Bounded rows only: where ``row`` is exact.
        """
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
        """Cost (metres) of inserting each candidate between stops ``a`` and ``b`` (positions)."""
        ra = self.rows[a]
        return detour(ra, self.rows[b], ra[self.stops[b]])

    def _slot_cost(self, s: int) -> tuple[np.ndarray, np.ndarray | None]:
        """The cost (metres) of slot ``s`` for every candidate and where it is exact."""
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
        """Insert candidate ``k`` at its cheapest slot; update the costs incrementally.

        ``row`` is the new stop's row in metres (with ``known``, bounded rows: where it is
        exact; it must be exact at the stop after it)."""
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
        """The path's viewpoints (candidate indices) in visiting order."""
        return [k for k in self.stops if k >= 0]


def detour(row_a: np.ndarray, row_b: np.ndarray, edge: float) -> np.ndarray:
    """Metres added by inserting each candidate ``k`` into the edge ``a → b``:
    ``d(a, k) + d(k, b) - d(a, b)``, never below zero.

    Parameters
    ----------
    row_a, row_b
        Metres from ``a`` and from ``b`` to every candidate.
    edge
        ``d(a, b)``, metres.
    """
    return np.maximum(row_a + row_b - edge, 0.0)


def best_on_route(gain: np.ndarray, cost: np.ndarray, allowed: np.ndarray, free_first: bool,
                  metric) -> tuple[tuple[int, float], int]:
    """The best candidate for one route among ``allowed``.

    Parameters
    ----------
    gain
        ``V`` of every candidate (targets, a partial view counting the instance's weight).
    cost
        ``dd`` of every candidate: its insertion cost into the route (metres, or with a fleet
        and ``makespan`` seconds).
    allowed
        The candidates that may be picked.
    free_first
        Whether a free insertion (``dd <= FREE``) beats every costly one.
    metric
        ``metric(V, dd)`` of the costly insertions, larger is better.

    Returns
    -------
    key, k
        ``key = (1, V)`` for a free insertion (with ``free_first``: the largest gain among
        them), ``(0, metric(V, dd))`` otherwise; ``argmax`` takes the lowest index on ties.
        Keys compare across routes (a free insertion beats any other).
    """
    free = allowed & (cost <= FREE) if free_first else None
    if free is not None and free.any():
        value = np.where(free, gain, -np.inf)
        k = int(np.argmax(value))
        return (1, float(value[k])), k
    score = np.full(gain.shape, -np.inf)
    score[allowed] = metric(gain[allowed], cost[allowed])
    k = int(np.argmax(score))
    return (0, float(score[k])), k


def better_pick(key: tuple[int, float], k: int, best: tuple | None) -> bool:
    """Whether candidate ``k`` with ``key`` (:func:`best_on_route`) beats ``best``, the pick so
    far as ``(key, k, route)`` (``None``: none yet): a larger key, or the same key and a lower
    candidate.  Routes are scanned in order, so among equal keys and candidates the lower route
    index stays."""
    return best is None or key > best[0] or (key == best[0] and k < best[1])
