"""Mission rules for the search: sorties within the limits, the makespan (docs/design.md §14).

The giant tour keeps one route per UAV (:mod:`~solvers.alns_search.routing`).  With a fleet
that limits its sorties (``endurance``, ``max_length``) or asks for the ``makespan``, each
route is *split* into at most ``sorties`` consecutive sorties by :meth:`Missions.split` (a
dynamic programme over the route's order, Prins' split for vehicle routing, run by
:func:`~solvers.alns_search.kernels.split_kernel`): the split with the least UAV time
(``makespan``; length breaks ties) or the least length (``length``; time breaks ties) among
those whose every sortie keeps both limits.  A route no split fits is *infeasible*: the
search rejects the move that made it.

Sorties are flown as :mod:`tcover.model.missions` flies them: a UAV's first sortie takes off at its
launch site, or without one at its first viewpoint; every later one where the previous landed
(its base with ``return``); with ``return`` a sortie lands where it took off, else at its last
viewpoint.  A sortie's seconds are :func:`tcover.model.fleet.sortie_time`'s: the take-off climb, the
legs, the landing descent and a capture per viewpoint, plus the viewpoint's photo seconds,
``problem.photo_seconds`` (prefix sums along the route).  The legs' metres and seconds come from
the oracle's rows of the leg's first stop (``site_row``, ``site_time_rows``) — the polyline
the library draws — except that a leg *into* a launch site is the launch site's tree reversed,
as the library draws it.  Those figures are the library's to rounding; the plan the search
returns is nevertheless checked with the library's own :func:`tcover.model.missions.mission_plan`
(:meth:`Missions.exact_key`), so a wrong figure can cost a move, never a limit.
"""

from __future__ import annotations

import math

import numpy as np

from solvers.alns_search import routing
from solvers.alns_search.kernels import EPS, split_kernel
from tcover.model.fleet import makespan
from tcover.model.missions import ground_height, mission_plan

#: Slack of the library's own limit check (:func:`tcover.solve._mission_plans`).
REL_SLACK, ABS_SLACK = 1e-9, 1e-9


def within(value: float, limit: float) -> bool:
    """``value`` keeps ``limit`` as :mod:`tcover.solve` judges it."""
    return not math.isfinite(limit) or value <= limit * (1 + REL_SLACK) + ABS_SLACK


def lex_less(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Key ``a`` better than key ``b``: (primary, secondary) lexicographically, primaries
    within :data:`~solvers.alns_search.kernels.EPS` (relative to their size) counting as
    equal."""
    tol = EPS * max(1.0, abs(b[0]))
    if a[0] < b[0] - tol:
        return True
    return abs(a[0] - b[0]) <= tol and a[1] < b[1] - EPS * max(1.0, abs(b[1]))


class Missions:
    """The fleet's rules for one search model (module docstring)."""

    def __init__(self, problem, model):
        fleet = problem.rules
        self.problem = problem
        self.model = model
        self.fleet = fleet
        self.endurance = math.inf if fleet.flight_limit is None else float(fleet.flight_limit)
        self.max_length = math.inf if fleet.max_length is None else float(fleet.max_length)
        self.by_time = fleet.objective == "makespan"
        self.closed = bool(fleet.return_to_launch)
        self.most = int(fleet.sorties)
        self.turnaround = float(fleet.turnaround)
        speed = fleet.speed
        self.capture = float(speed.capture)
        self.oracle = problem.distances
        self.orig = model.orig
        # each local viewpoint's photo seconds, beside its capture (all 0 without a camera)
        self.photo = np.asarray(problem.photo_seconds, dtype=np.float64)[model.orig]
        graph = problem.graph
        self.nodes = problem.candidates.graph_node[model.orig].astype(np.int64)

        def rise(node):
            return max(float(graph.xyz[node, 2]) - ground_height(problem, node), 0.0)

        self._rise = rise
        up = np.array([rise(int(n)) for n in self.nodes])
        self.climb = up / speed.climb
        self.descent = up / speed.descent
        self._speed = speed
        self._rows: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._cache: dict[tuple, tuple] = {}
        starts = problem.start_nodes
        self.launch: list[dict | None] = [None] * model.m
        if starts is not None:
            sites: dict[int, dict] = {}
            for u, node in enumerate(starts):
                node = int(node)
                if node not in sites:
                    out, back = self.oracle.site_time_rows(node)
                    here = np.flatnonzero(self.nodes == node)
                    sites[node] = {"node": node, "dist": np.asarray(self.oracle.site_row(node))
                                   [self.orig], "out": np.asarray(out)[self.orig],
                                   "back": np.asarray(back)[self.orig],
                                   "climb": rise(node) / speed.climb,
                                   "descent": rise(node) / speed.descent,
                                   "at": int(here[0]) if here.size else -1}
                self.launch[u] = sites[node]
        self.exact_checks = 0
        self.exact_failures = 0

    # -- legs ---------------------------------------------------------------------------------

    def rows(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Metres and seconds from viewpoint ``k`` (local) to every viewpoint, along its tree."""
        k = int(k)
        got = self._rows.get(k)
        if got is None:
            node = int(self.nodes[k])
            dist = np.asarray(self.oracle.site_row(node))[self.orig]
            out = np.asarray(self.oracle.site_time_rows(node)[0])[self.orig]
            got = self._rows[k] = (dist, out)
        return got

    def leg(self, a: int, b: int, site: dict | None) -> tuple[float, float]:
        """Metres and seconds of the leg from viewpoint ``a`` to viewpoint ``b``."""
        if self.nodes[a] == self.nodes[b]:
            return 0.0, 0.0
        if site is not None and self.nodes[b] == site["node"]:
            return float(site["dist"][a]), float(site["back"][a])
        dist, out = self.rows(a)
        return float(dist[b]), float(out[b])

    # -- splitting ----------------------------------------------------------------------------

    def split(self, u: int, route) -> tuple[float, float, list[list[int]]] | None:
        """UAV ``u``'s route (local viewpoints, in order) split into sorties: ``(seconds,
        metres, sorties)``, or ``None`` when no split keeps the limits."""
        route = [int(k) for k in route]
        if not route:
            return 0.0, 0.0, []
        key = (u, tuple(route))
        got = self._cache.get(key)
        if got is not None:
            return got
        out = self._split(u, route)
        if len(self._cache) > 200_000:
            self._cache.clear()
        self._cache[key] = out
        return out

    def _split(self, u: int, route: list[int]):
        n = len(route)
        site = self.launch[u]
        legs = [self.leg(a, b, site) for a, b in zip(route[:-1], route[1:], strict=True)]
        cum_len = np.zeros(n)
        cum_time = np.zeros(n)
        if n > 1:
            cum_len[1:] = np.cumsum([x[0] for x in legs])
            cum_time[1:] = np.cumsum([x[1] for x in legs])
        r = np.asarray(route, dtype=np.int64)
        to_len, to_time, climb = np.zeros(n), np.zeros(n), np.zeros(n)
        back_len, back_time, descent = np.zeros(n), np.zeros(n), np.zeros(n)
        for i in range(n):
            # where sortie i.. takes off
            if site is not None and (i == 0 or self.closed):
                same = self.nodes[r[i]] == site["node"]
                to_len[i] = 0.0 if same else site["dist"][r[i]]
                to_time[i] = 0.0 if same else site["out"][r[i]]
                climb[i] = site["climb"]
            elif i == 0:  # at its first viewpoint
                climb[i] = self.climb[r[0]]
            else:
                origin = r[0] if self.closed else r[i - 1]
                to_len[i], to_time[i] = self.leg(int(origin), int(r[i]), site)
                climb[i] = self.climb[origin]
        for j in range(n):
            if not self.closed:  # lands at its last viewpoint
                descent[j] = self.descent[r[j]]
            elif site is not None:
                same = self.nodes[r[j]] == site["node"]
                back_len[j] = 0.0 if same else site["dist"][r[j]]
                back_time[j] = 0.0 if same else site["back"][r[j]]
                descent[j] = site["descent"]
            else:  # back to the first viewpoint, its base
                back_len[j], back_time[j] = self.leg(int(r[j]), int(r[0]), site)
                descent[j] = self.descent[r[0]]
        photo_prefix = np.zeros(n + 1)  # the photos of stops i..j: [j + 1] - [i]
        photo_prefix[1:] = np.cumsum(self.photo[r])
        seconds, metres, ends = split_kernel(
            to_len, to_time, climb, cum_len, cum_time, back_len, back_time, descent,
            self.capture, self.turnaround, self.most, self.endurance, self.max_length,
            self.by_time, photo_prefix)
        if not math.isfinite(seconds):
            return None
        sorties, start = [], 0
        for end in ends:
            sorties.append(route[start:int(end)])
            start = int(end)
        return float(seconds), float(metres), sorties

    def evaluate(self, routes) -> tuple[tuple[float, float], list] | None:
        """The key of a plan's routes — ``(makespan, length)`` or ``(length, makespan)`` —
        and each UAV's sorties; ``None`` when a route fits no split."""
        sorties, times, lengths = [], [], []
        for u, route in enumerate(routes):
            got = self.split(u, route)
            if got is None:
                return None
            times.append(got[0])
            lengths.append(got[1])
            sorties.append(got[2])
        span, total = max(times, default=0.0), float(sum(lengths))
        return ((span, total) if self.by_time else (total, span)), sorties

    # -- the library's own check --------------------------------------------------------------

    def exact_key(self, sorties_orig) -> tuple[float, float] | None:
        """The key of a plan given as problem candidates per UAV per sortie, flown by
        :func:`tcover.model.missions.mission_plan`; ``None`` when a sortie breaks a limit."""
        self.exact_checks += 1
        starts = self.problem.start_nodes
        plans = [mission_plan(self.problem, uav, None if starts is None else int(starts[u]))
                 for u, uav in enumerate(sorties_orig)]
        for plan in plans:
            for s in plan.sorties:
                if not (within(s.flight_time_s, self.endurance)
                        and within(s.length, self.max_length)):
                    self.exact_failures += 1
                    return None
        span = makespan([p.flight_time_s for p in plans])
        total = float(sum(p.length for p in plans))
        return (span, total) if self.by_time else (total, span)


def _insertion(missions: Missions, u: int, route: list[int], v: int, lo: int,
               base: int | None) -> tuple[float, int]:
    """The cheapest place (by metres) for viewpoint ``v`` in UAV ``u``'s route, at position
    ``lo`` or later: ``(added metres, position)``."""
    site = missions.launch[u]

    def d(a, b):
        if a is None or b is None:
            x = b if a is None else a
            if site is not None and (a is None or missions.closed):
                return float(site["dist"][x])
            if a is not None and missions.closed and base is not None:
                return missions.leg(x, base, site)[0]
            return 0.0
        return missions.leg(a, b, site)[0]

    best = (math.inf, lo)
    for p in range(lo, len(route) + 1):
        a = route[p - 1] if p > 0 else None
        b = route[p] if p < len(route) else None
        add = d(a, v) + d(v, b) - (d(a, b) if (a is not None or b is not None) else 0.0)
        if add < best[0]:
            best = (add, p)
    return best


def balance(plan, missions: Missions, most: int = 25) -> int:
    """For ``makespan``: move viewpoints off the UAV that lands last, each to its cheapest
    place in another UAV's route, while that lowers the key (the best move first); returns
    how many moved.  The chosen set, hence the coverage, is unchanged."""
    model = plan.model
    if model.m < 2:
        return 0
    got = missions.evaluate(plan.routes())
    if got is None:
        return 0
    key = got[0]
    lo = 1 if model.anchored else 0
    moves = 0
    while moves < most:
        routes = plan.routes()
        times = [missions.split(u, r)[0] for u, r in enumerate(routes)]
        c = int(np.argmax(times))
        best = None
        for i in range(lo, len(routes[c])):
            v = routes[c][i]
            rest = routes[c][:i] + routes[c][i + 1:]
            for w in range(model.m):
                if w == c or (model.anchored and not routes[w]):
                    continue
                if routes[w] and model.component[routes[w][0]] != model.component[v]:
                    continue
                base = routes[w][0] if model.anchored else None
                add, p = _insertion(missions, w, routes[w], v, lo, base)
                if not math.isfinite(add):
                    continue
                cand = list(routes)
                cand[c] = rest
                cand[w] = routes[w][:p] + [v] + routes[w][p:]
                ev = missions.evaluate(cand)
                if ev is not None and lex_less(ev[0], key) and (
                        best is None or lex_less(ev[0], best[0])):
                    best = (ev[0], cand)
        if best is None:
            break
        key, routes = best
        inner = [r[lo:] if lo and r else r for r in routes]
        plan.tour = routing.tour_of(inner, model.n)
        plan.active[plan.tour] = True
        moves += 1
    return moves
