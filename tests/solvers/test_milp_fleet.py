"""The exact MILP on fleet instances (issue 12): launch sites, returns, endurance and length
limits, several sorties — against an exhaustive oracle written on the library's own flights.

The oracle (:class:`Oracle`) enumerates every plan the mission rules allow over the viewpoints
of tiny instances (at most six that see ``S_c``: a stop is a photo, as in the model) and asks
:func:`tcover.model.missions.mission_plan` — the code that flies a solver's sorties — for each
sortie's length and flight time; it shares nothing with the model but the built problem.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from conftest import build
from tcover.model.coverage import coverable_by
from tcover.model.missions import mission_plan
from tcover.solve import solve
from tcover.verify import verify_solution
from tiny import TINY

SPEED = {"cruise": 8, "climb": 2, "descent": 1.5, "capture": 2}


# --------------------------------------------------------------------------------------------
# The oracle


class Oracle:
    """Every plan of the fleet's rules over the (at most six) viewpoints that see ``S_c``."""

    def __init__(self, problem, uavs: int):
        self.problem, self.uavs = problem, uavs
        fleet = problem.instance.fleet
        self.fleet = fleet
        cands, vis = problem.candidates, problem.visibility
        coverage = problem.coverage_for(uavs)
        self.coverable = coverage.coverable
        sees = vis.dense()[:, coverage.coverable].any(axis=1)
        if vis.cones is not None:
            sees |= vis.dense(partial=True)[:, coverage.coverable].any(axis=1)
        active = np.isin(cands.component, coverage.active_components)
        self.views = np.flatnonzero(sees & active)
        self.n = len(self.views)
        assert self.n <= 7, self.n
        self.full = 1 << self.n
        self.comp = cands.component[self.views]
        self._memo: dict = {}
        starts = problem.start_nodes
        self.launch = None if starts is None else [int(s) for s in starts]

    def seen(self, mask: int) -> int:
        chosen = self.views[[i for i in range(self.n) if mask >> i & 1]]
        return int((coverable_by(self.problem.visibility, self.problem.candidates, chosen)
                    & self.coverable).sum())

    def sortie(self, prefix: tuple, stops: tuple, launch) -> float:
        """Length of the sortie ``stops`` (viewpoint positions) flown after the sorties
        ``prefix``, or ``inf`` beyond a limit."""
        key = (prefix, stops, launch)
        if key not in self._memo:
            idx = [[int(self.views[k]) for k in s] for s in prefix + (stops,)]
            plan = mission_plan(self.problem, idx, launch)
            s = plan.sorties[-1]
            ok = all(limit is None or value <= limit * (1 + 1e-9) + 1e-9 for limit, value in
                     ((self.fleet.endurance, s.flight_time_s),
                      (self.fleet.max_length, s.length)))
            self._memo[key] = s.length if ok else math.inf
        return self._memo[key]

    def _orders(self, mask: int):
        members = [i for i in range(self.n) if mask >> i & 1]
        if len({int(self.comp[i]) for i in members}) > 1:
            return
        yield from itertools.permutations(members)

    def _uav_costs(self, launch) -> np.ndarray:
        """Per set of viewpoints, the shortest plan of one UAV (from ``launch``) visiting it."""
        K, cost = self.fleet.sorties, np.full(self.full, math.inf)
        cost[0] = 0.0
        if self.fleet.return_to_launch and launch is not None:
            tour = self._tours(launch, ())
            return _pool(tour, K, self.full)
        if self.fleet.return_to_launch:  # cycles: the base is the first viewpoint
            for v in range(self.n):
                later = _pool(self._tours(None, ((v,),), exclude=v), K - 1, self.full)
                for mask in range(self.full):
                    if not mask >> v & 1:
                        continue
                    rest = mask & ~(1 << v)
                    for sub in _submasks(rest):
                        first = min([self.sortie((), order, None)
                                     for order in self._orders(sub | 1 << v)
                                     if order[0] == v] or [math.inf]) \
                            if sub else self.sortie((), (v,), None)
                        cost[mask] = min(cost[mask], first + later[rest & ~sub])
            return cost
        for mask in range(1, self.full):  # open paths cut into at most K sorties
            for order in self._orders(mask):
                for cuts in range(min(K, len(order))):
                    for at in itertools.combinations(range(1, len(order)), cuts):
                        bounds = (0,) + at + (len(order),)
                        total = 0.0
                        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
                            prefix = () if a == 0 else ((order[a - 1],),)
                            total += self.sortie(prefix, tuple(order[a:b]), launch)
                            if total >= cost[mask]:
                                break
                        cost[mask] = min(cost[mask], total)
        return cost

    def _tours(self, launch, prefix, exclude=None) -> np.ndarray:
        """Per set, its shortest sortie after ``prefix`` (from ``launch``), or from the base
        ``exclude`` (a viewpoint: the set then lies in its component, without it)."""
        tour = np.full(self.full, math.inf)
        for mask in range(1, self.full):
            if exclude is not None and (mask >> exclude & 1 or any(
                    mask >> i & 1 and self.comp[i] != self.comp[exclude] for i in range(self.n))):
                continue
            tour[mask] = min([self.sortie(prefix, order, launch) for order in
                              self._orders(mask)] or [math.inf])
        return tour

    def solve(self) -> tuple[int, float]:
        """``(targets seen, length)``: the most any plan sees, then the shortest such plan."""
        combined = np.full(self.full, math.inf)
        combined[0] = 0.0
        if self.fleet.return_to_launch and self.launch is not None:
            groups: dict[int, int] = {}
            for node in self.launch:
                groups[node] = groups.get(node, 0) + 1
            for node, count in groups.items():  # a site's tours are pooled
                pooled = _pool(self._tours(node, ()), self.fleet.sorties * count, self.full)
                combined = _join(combined, pooled, self.full)
        else:
            memo = {}
            for u in range(self.uavs):
                launch = None if self.launch is None else self.launch[u]
                if launch not in memo:
                    memo[launch] = self._uav_costs(launch)
                combined = _join(combined, memo[launch], self.full)
        best = max(self.seen(m) for m in range(self.full) if math.isfinite(combined[m]))
        length = min(combined[m] for m in range(self.full)
                     if math.isfinite(combined[m]) and self.seen(m) == best)
        return best, float(length)


def _submasks(mask: int):
    sub = mask
    while True:
        yield sub
        if sub == 0:
            return
        sub = (sub - 1) & mask


def _join(f: np.ndarray, g: np.ndarray, full: int) -> np.ndarray:
    """Min-plus over disjoint unions."""
    out = np.full(full, math.inf)
    for mask in range(full):
        for sub in _submasks(mask):
            out[mask] = min(out[mask], f[sub] + g[mask ^ sub])
    return out


def _pool(tour: np.ndarray, most: int, full: int) -> np.ndarray:
    """Per set, the shortest way to split it into at most ``most`` tours."""
    best = np.full(full, math.inf)
    best[0] = 0.0
    for _ in range(max(most, 0)):
        best = np.minimum(best, _join(best, tour, full))
    return best


# --------------------------------------------------------------------------------------------
# Tiny fleet instances


def fleet_instance(name: str, fleet: dict, *, launch: str | None = "node", uavs=None,
                   most: int = 10) -> dict:
    """A tiny instance with a fleet section; ``launch``: ``"node"`` (a flyable node that is
    no candidate), ``"candidate"`` (a candidate's own node), ``"two"`` (two sites) or
    ``None``."""
    data = json.loads(json.dumps(TINY[name]))
    data["candidates"] = {"max": most}
    if uavs is not None:
        data["uavs"] = uavs
    fleet = {"speed": SPEED, **fleet}
    if launch is not None:
        problem = build(data)
        comp = problem.coverage.active_components[0]
        nodes = np.flatnonzero(problem.graph.component[:problem.graph.n_flyable] == comp)
        cand = set(problem.candidates.graph_node.tolist())
        free = [int(k) for k in nodes if int(k) not in cand]
        if launch == "candidate":
            mine = np.flatnonzero(problem.candidates.component == comp)
            sites = [problem.candidates.xyz[mine[len(mine) // 2], :2].tolist()]
        elif launch == "two":
            sites = [problem.graph.xyz[free[0], :2].tolist(),
                     problem.graph.xyz[free[-1], :2].tolist()]
            data["uavs"] = 2
        else:
            sites = [problem.graph.xyz[free[len(free) // 2], :2].tolist()]
        fleet["launch"] = sites[0] if len(sites) == 1 else sites
    data["fleet"] = fleet
    data["name"] = f"{name}-fleet"
    return data


def _scale_limits(data: dict, factor: float, kind: str) -> dict:
    """Set ``endurance`` or ``max_length`` to ``factor`` times the cheapest one-viewpoint
    sortie that reaches the farthest viewpoint (so every viewpoint is within reach)."""
    problem = build({**data, "fleet": {k: v for k, v in data["fleet"].items()
                                       if k not in ("endurance", "max_length")}})
    starts = problem.start_nodes
    launch = None if starts is None else int(starts[0])
    comp = problem.candidates.component
    mine = np.flatnonzero(comp == (problem.coverage.active_components[0] if launch is None
                                   else problem.graph.component_of(launch)))
    sorties = [mission_plan(problem, [[int(k)]], launch).sorties[0] for k in mine]
    top = max(s.flight_time_s if kind == "endurance" else s.length for s in sorties)
    if kind == "max_length" and top <= 0:  # without a base, lengths of one stop are 0
        top = 50.0
    data = json.loads(json.dumps(data))
    data["fleet"][kind] = round(top * factor, 3)
    return data


def _check_against_oracle(data: dict):
    problem = build(data)
    uavs = problem.uavs
    solution = solve(problem, "milp", time_limit=60)
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    seen, length = Oracle(problem, uavs).solve()
    assert solution.coverage.seen == seen
    if seen == problem.coverage_for(uavs).n_coverable:
        assert solution.status == "optimal"
        assert solution.lower_bound == pytest.approx(length, rel=1e-6, abs=1e-6)
    else:
        assert solution.status == "partial"
        assert solution.coverage.unreached is not None
    assert solution.total_length == pytest.approx(length, rel=1e-6, abs=1e-6)
    return problem, solution


CASES = [
    # (tiny instance, fleet keys, launch, limit, factor, uavs)
    ("tiny-hills-1uav", {"return": True, "sorties": 3}, "node", "endurance", 1.4, 1),
    ("tiny-hills-1uav", {"return": True, "sorties": 2}, "candidate", "endurance", 1.2, 1),
    ("tiny-ridges-2uav", {"return": True, "sorties": 2}, "node", "endurance", 1.3, 2),
    ("tiny-ridges-2uav", {"return": True, "sorties": 2}, "two", "max_length", 1.3, 2),
    ("tiny-valleys-3uav", {"return": True, "sorties": 1}, "node", "endurance", 2.0, 3),
    ("tiny-undulations-cones", {"return": True, "sorties": 2}, "node", "endurance", 1.5, 2),
    ("tiny-hills-1uav", {"return": False, "sorties": 3}, "node", "endurance", 1.3, 1),
    ("tiny-ridges-2uav", {"return": False, "sorties": 2}, "two", "endurance", 1.2, 2),
    ("tiny-hills-1uav", {"return": False, "sorties": 2}, None, "endurance", 2.5, 1),
    ("tiny-ridges-2uav", {"return": False, "sorties": 1}, None, "max_length", 2.0, 2),
    ("tiny-hills-1uav", {"return": True, "sorties": 2}, None, "endurance", 2.5, 1),
    ("tiny-ridges-2uav", {"return": True, "sorties": 1}, None, "endurance", 3.0, 2),
    ("tiny-hills-1uav", {"return": True, "sorties": 1}, "node", None, 0, 1),
    ("tiny-valleys-3uav", {"return": True, "sorties": 1}, None, None, 0, 2),
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[2]}-{c[3]}-{c[1]}")
def test_milp_equals_the_exhaustive_oracle(case):
    name, keys, launch, limit, factor, uavs = case
    data = fleet_instance(name, keys, launch=launch, uavs=uavs)
    if limit is not None:
        data = _scale_limits(data, factor, limit)
    _check_against_oracle(data)
