"""A plan under search: the giant tour and the coverage state of its viewpoints, kept in step.

Every viewpoint in the tour has its distance row (asked for when it enters), so the cost of any
edge of the tour, and of any insertion of a candidate into it, is known.  Changes mark the nodes
around them *active* for the local search (:func:`~solvers.alns_search.kernels.local_search`).
The work is done by the kernels of :mod:`~solvers.alns_search.kernels`; this class keeps their
arrays together and asks the oracle for rows when a kernel needs one.
"""

from __future__ import annotations

import numpy as np

from solvers.alns_search import kernels as kn
from solvers.alns_search import routing
from solvers.alns_search.model import SearchModel
from solvers.alns_search.state import CoverageState

FREE_COST = kn.FREE_COST
#: Local-search moves allowed per call (a safeguard; never reached in practice).
MAX_MOVES = 1_000_000


class Infeasible(Exception):
    """Nothing can cover what is left uncovered (the plan must be restored)."""


class Plan:
    """The tour and its coverage state (see the module docstring).

    With closed paths and no launch sites (:attr:`SearchModel.anchored`) each UAV's base is
    the first viewpoint of its route, its *anchor*: chosen (it counts for coverage) but not a
    tour node; the separator rows are its distance row, installed whenever this plan works
    (:attr:`D`).  A closed tour costs the same whichever of its viewpoints is the base, so
    :meth:`rebase` moves an anchor along its tour for free, which lets the search remove the
    old anchor like any viewpoint.  A UAV without viewpoints has no anchor and does not fly.
    """

    def __init__(self, model: SearchModel, routes: list[list[int]] | None = None):
        self.model = model
        self.cov = CoverageState(model.views, model.opposite_deg)
        self.mode = kn.FIXED if model.returns else (
            kn.ASYMMETRIC if model.asymmetric else kn.SYMMETRIC)
        self.active = np.zeros(model.n + model.m, dtype=np.bool_)
        routes = [list(r) for r in (routes or [[] for _ in range(model.m)])]
        self.anchors = np.full(model.m, -1, dtype=np.int64)
        if model.anchored:
            for u, route in enumerate(routes):
                if route:
                    self.anchors[u] = int(route[0])
                    routes[u] = route[1:]
        self.tour = routing.tour_of(routes, model.n)
        members = np.concatenate([self.viewpoints(), self.anchors[self.anchors >= 0]])
        model.rows.ensure(members.tolist())
        for v in members:
            self.cov.add(int(v))
        self.active[self.tour] = True
        self._touched = np.zeros(model.n, dtype=np.int64)
        self.removed = np.zeros(0, dtype=np.int64)
        if model.anchored:
            self._install()

    def _install(self) -> None:
        """Make this plan's anchors the bases of the closed paths."""
        rows = self.model.rows
        bases = np.full((self.model.m, self.model.n), np.inf)
        for u, a in enumerate(self.anchors):
            if a >= 0:
                bases[u] = rows.R[rows.slot[a]]
        self.model.set_bases(bases)
        self.model.installed = self

    # -- reading --------------------------------------------------------------------------

    @property
    def D(self) -> tuple:
        if self.model.anchored and self.model.installed is not self:
            self._install()
        return self.model.dist_arrays()

    def viewpoints(self) -> np.ndarray:
        return self.tour[self.tour < self.model.n]

    def cost(self) -> float:
        return float(kn.tour_cost(self.tour, self.D))

    def routes(self) -> list[list[int]]:
        routes = routing.routes_of(self.tour, self.model.n, self.model.m)
        if self.model.anchored:
            routes = [([int(a)] if a >= 0 else []) + r for a, r in zip(self.anchors, routes,
                                                                       strict=True)]
        return routes

    def feasible(self) -> bool:
        return self.cov.uncovered == 0

    # -- changing -------------------------------------------------------------------------

    def snapshot(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.tour.copy(), self.cov.chosen.copy(), self.anchors.copy()

    def restore(self, snap: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        tour, chosen, anchors = snap
        while not kn.set_chosen(chosen, self.cov.V, self.cov.S, self.cov.opp):
            self.cov._grow()
        self.tour = tour.copy()
        self.active[:] = False
        if self.model.anchored and not np.array_equal(anchors, self.anchors):
            self.anchors = anchors.copy()
            self._install()

    def rebase(self, rng: np.random.Generator) -> bool:
        """Move one UAV's anchor to another viewpoint of its closed tour (the same tour, the
        same cost); ``False`` when no UAV has a viewpoint besides its anchor."""
        K = self.model.n
        seps = np.flatnonzero(self.tour >= K)
        bounds = list(zip(seps, list(seps[1:]) + [self.tour.size], strict=True))
        busy = [(int(self.tour[a]) - K, a, b) for a, b in bounds
                if b - a > 1 and self.anchors[int(self.tour[a]) - K] >= 0]
        if not busy:
            return False
        u, a, b = busy[int(rng.integers(len(busy)))]
        path = self.tour[a + 1:b].tolist()
        j = int(rng.integers(len(path)))
        self.tour[a + 1:b] = path[j + 1:] + [int(self.anchors[u])] + path[:j]
        self.anchors[u] = path[j]
        self._install()
        self.active[self.tour[a:b]] = True
        return True

    def remove(self, nodes) -> np.ndarray:
        """Take viewpoints out of the tour; returns the targets that became uncovered."""
        nodes = np.unique(np.asarray(nodes, dtype=np.int64))
        if nodes.size == 0:
            return np.zeros(0, dtype=np.int64)
        self.tour = kn.remove_nodes(self.tour, nodes, self.cov.V, self.cov.S, self.cov.opp,
                                       self.active)
        return self.cov.uncovered_of(nodes)

    def destroy(self, kind: int, q: int, rng: np.random.Generator, k: int = 8) -> np.ndarray:
        """Remove about ``q`` viewpoints by one of the destroy kinds of
        :mod:`~solvers.alns_search.kernels`; returns the targets that became uncovered (the
        viewpoints removed are :attr:`removed`)."""
        self.tour, self.removed, uncovered = kn.destroy(
            kind, self.tour, q, kn.stream(rng), self.cov.V, self.cov.S, self.D, self.cov.opp,
            k, self.active, self.cov.tmark)
        return uncovered

    def insert(self, v: int, position: int) -> None:
        """Put viewpoint ``v`` before ``position`` of the tour (its row is asked for first)."""
        self.model.rows.ensure([int(v)])
        while True:
            self.tour, ok = kn.insert_node(self.tour, int(v), int(position), self.cov.V,
                                              self.cov.S, self.cov.opp, self.active)
            if ok:
                return
            self.cov._grow()

    def drop_redundant(self) -> int:
        """Remove redundant viewpoints (seeing nothing only they see), the one whose removal
        saves most first, until none is left; returns how many."""
        self.tour, dropped = kn.drop_redundant(self.tour, self.cov.V, self.cov.S, self.D,
                                                  self.cov.opp, self.active)
        return int(dropped)

    def improve(self) -> int:
        """Local search from the active nodes (2-opt, or-opt, exchange)."""
        if self.tour.size < 3:
            self.active[:] = False
            return 0
        return int(kn.local_search(self.tour, self.active, self.D, self.model.m,
                                   self.mode, True, True, True, MAX_MOVES))

    def finish(self) -> float:
        """Drop the redundant viewpoints and run the local search, then move UAVs between
        components while that shortens the plan (:meth:`transfer`); returns the cost."""
        while True:
            self.tour, cost = kn.finish(self.tour, self.cov.V, self.cov.S, self.D,
                                        self.cov.opp, self.active, self.model.m, self.mode,
                                        MAX_MOVES)
            if not self.transfer():
                return float(cost)

    def transfer(self) -> bool:
        """One UAV leaves a component for another, or a component's paths are cut elsewhere
        (:func:`~solvers.alns_search.kernels.transfer`): two paths of one component joined end
        to end, a path split at its longest edge, when that is shorter.  The local search
        cannot find this when every UAV flies (the join alone costs, and the two paths need not
        be neighbours in the giant tour).  Free take-offs and landings only.  Returns whether
        the plan changed (then its every node is active)."""
        if self.mode != kn.SYMMETRIC or self.model.m < 2:
            return False
        self.tour, changed = kn.transfer(self.tour, self.D, self.model.component,
                                         self.model.m)
        if changed:
            self.active[self.tour] = True
        return bool(changed)

    def activate_all(self) -> None:
        self.active[self.tour] = True

    def recreate(self, uncovered: np.ndarray, rng: np.random.Generator | None = None,
                 power: float = 1.0, noise: float = 0.0, single: bool = False,
                 by_target: bool = False, blink: float = 0.0,
                 banned: np.ndarray | None = None) -> None:
        """Cover ``uncovered`` again by cheapest insertions, choosing by coverage per added
        distance ``gain**power / cost``.  Randomised by ``noise`` (scores times ``1 ± noise``)
        and ``blink`` (each candidate, best first, is passed over with that probability).
        With ``single``, a candidate that covers all that is left wins when there is one (the
        cheapest); with ``by_target``, each step covers one uncovered target drawn at random,
        by the best of its viewers.  Viewpoints in ``banned`` (those just removed, so that the
        repair does not simply put them back) are not inserted unless nothing else can cover
        what is left.

        Raises
        ------
        Infeasible
            If no candidate can be inserted that sees something left.
        """
        U = np.asarray(uncovered, dtype=np.int64)
        if banned is not None and len(banned):
            banned = np.asarray(banned, dtype=np.int64)
            banned = banned[~self.cov.chosen[banned]]
            snap = self.snapshot()
            self.cov.chosen[banned] = True  # seen as taken by the gains: never picked
            try:
                self._recreate(U, rng, power, noise, single, by_target, blink)
                return
            except Infeasible:
                pass
            finally:
                self.cov.chosen[banned] = False
            self.restore(snap)
        self._recreate(U, rng, power, noise, single, by_target, blink)

    def _recreate(self, U, rng, power, noise, single, by_target, blink) -> None:
        """The repair; when it gets stuck — typically an idle UAV taken by a viewpoint of a
        component that had a path already, so that another component's targets have nowhere
        to go — it starts again from where it began, the stuck targets first."""
        snap = self.snapshot()
        try:
            self._recreate_once(U, rng, power, noise, single, by_target, blink)
        except Infeasible as stuck:
            left = stuck.args[0] if stuck.args else None
            if left is None or not len(left):
                raise
            self.restore(snap)
            self._recreate_once(left, rng, power, noise, single, by_target, blink)
            self._recreate_once(U, rng, power, noise, single, by_target, blink)

    def _recreate_once(self, U, rng, power, noise, single, by_target, blink) -> None:
        cov = self.cov
        while True:
            rand = kn.stream(rng) if rng is not None else np.zeros(1, dtype=np.uint64)
            self.tour, U, outcome, c, position = kn.recreate(
                self.tour, U, cov.V, cov.S, self.D, cov.opp, self.model.partial_weight,
                float(power), float(noise) if rng is not None else 0.0,
                float(blink) if rng is not None else 0.0, bool(single), bool(by_target), rand,
                self.active, cov.gc, cov.gp, cov.kmark, self._touched, cov.tmark)
            if outcome == kn.DONE:
                return
            if outcome == kn.INFEASIBLE:
                raise Infeasible(U.copy())
            if outcome == kn.NEED_ROW:
                self.insert(int(c), int(position))
            else:  # FULL
                cov._grow()
