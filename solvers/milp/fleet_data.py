"""The fleet model's data: what sorties cost, the bounds that follow, partial covering data.

A fleet with launch sites, returns or limits (``docs/design.md`` §14) is solved by the fleet
model (:mod:`solvers.milp.fleet_model`) rather than the paper's covering-path model.  Its data
(:class:`FleetData`) is the covering data of the viewpoints and, per limit, a
:class:`Resource`: seconds (legs, take-off climb, landing descent, and per stop a capture plus
the viewpoint's photo seconds, ``problem.photo_seconds``, exactly as :mod:`tcover.model.missions`
flies them) or metres, or without a limit MTZ-style ranks that only exclude subtours.  From a
resource follow bounds per viewpoint (:func:`resource_bounds`) that tell which viewpoints some
sortie can visit at all (:func:`visitable_viewpoints`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import csgraph_from_dense, dijkstra

from solvers.shared.cover import CoverData, admissible_pairs
from tcover import deadline
from tcover.model.missions import ground_height

#: Taken off every limit in the model (relative, then absolute: seconds or metres), so that
#: rounding — HiGHS's tolerances, sums in another order — never makes a sortie overrun.
LIMIT_SLACK_REL = 1e-6
LIMIT_SLACK_ABS = 1e-4


@dataclass
class Resource:
    """What a sortie accumulates against one limit: arrival values ``a_i`` at its stops.

    ``arc[i, j]`` is the leg ``i → j`` between viewpoints, ``start[b, j]`` the leg from launch
    site ``b`` to ``j`` and ``end[b, i]`` the leg back (launch sites only), ``up``/``down`` the
    take-off and landing at a viewpoint (``base_up``/``base_down`` at a launch site), ``stop``
    each stop's own share, per viewpoint (time: its capture and its photo seconds; ``None``:
    all 0)."""

    name: str  # "time", "length", or "order" (no limit: MTZ ranks, only to exclude subtours)
    limit: float  # the model's limit: the fleet's less the slack
    arc: np.ndarray
    start: np.ndarray | None
    end: np.ndarray | None
    up: np.ndarray
    down: np.ndarray
    base_up: np.ndarray
    base_down: np.ndarray
    stop: np.ndarray | None = None  # (n,)

    def __post_init__(self):
        # one share per viewpoint: the photos differ from stop to stop (a camera's plans)
        self.stop = np.zeros(len(self.up)) if self.stop is None else \
            np.asarray(self.stop, dtype=np.float64)


@dataclass
class FleetData:
    """The covering data of a fleet instance and what its sorties cost.

    ``case``: ``"tours"`` (launch sites and return: closed tours from a site, pooled per site),
    ``"cycles"`` (return without launch sites: each UAV's base is a viewpoint, its sorties
    closed tours through it), ``"paths"`` (open: each UAV flies one path from its launch site
    or its first viewpoint, cut into sorties where it lands and swaps its battery)."""

    cover: CoverData
    case: str
    launch: bool
    sorties: int
    uavs: int
    bases: np.ndarray  # (B,) distinct launch-site graph nodes
    base_uavs: list  # per site: the UAVs taking off there
    base_comp: np.ndarray  # (B,) their components
    start_len: np.ndarray | None  # (B, n) metres from each site to each viewpoint
    resources: list
    weights: np.ndarray | None = None  # partial: targets each coverage row stands for

    @property
    def n(self) -> int:
        """The number of viewpoints."""
        return self.cover.n


def _slackened(limit: float, slack: bool) -> float:
    """The model's ``limit``: with ``slack``, less :data:`LIMIT_SLACK_REL` and
    :data:`LIMIT_SLACK_ABS`."""
    return limit * (1 - LIMIT_SLACK_REL) - LIMIT_SLACK_ABS if slack else limit


def fleet_data(problem, data: CoverData, uavs: int, slack: bool = False) -> FleetData:
    """The sortie costs of the viewpoints of ``data`` (its distances already filled in): the
    legs' metres and seconds exactly as :mod:`tcover.model.missions` flies them; the limits the
    fleet's own, or with ``slack`` a little less (:data:`LIMIT_SLACK_REL`)."""
    fleet = problem.rules
    n = data.n
    launch = problem.start_nodes is not None
    case = ("tours" if launch else "cycles") if fleet.return_to_launch else "paths"
    bases, base_uavs, base_comp, start_len = _launch_sites(problem, data, uavs)
    n_b = len(bases)
    zeros_v, zeros_b = np.zeros(n), np.zeros(n_b)
    resources = []
    if fleet.flight_limit is not None:
        resources.append(_time_resource(problem, data, bases, base_comp, slack))
    if fleet.max_length is not None:
        resources.append(Resource("length", _slackened(fleet.max_length, slack), data.d, start_len,
                                  start_len, zeros_v, zeros_v, zeros_b, zeros_b))
    if not resources:  # return without limits: ranks only exclude subtours
        ones = np.ones((n_b, n)) if launch else None
        resources.append(Resource("order", n + 1.0, np.ones((n, n)), ones,
                                  None if ones is None else np.zeros((n_b, n)), zeros_v,
                                  zeros_v, zeros_b, zeros_b))
    return FleetData(cover=data, case=case, launch=launch, sorties=int(fleet.sorties),
                     uavs=uavs, bases=bases, base_uavs=base_uavs, base_comp=base_comp,
                     start_len=start_len, resources=resources)


def _launch_sites(problem, data: CoverData, uavs: int):
    """The distinct launch sites' graph nodes, the UAVs taking off at each, their components
    and the metres from each to each viewpoint (``None``); all empty without launch sites."""
    starts = problem.start_nodes
    if starts is None:
        return np.zeros(0, dtype=np.int64), [], np.zeros(0, dtype=np.int64), None
    bases = np.array(list(dict.fromkeys(int(s) for s in starts)), dtype=np.int64)
    base_uavs = [[u for u in range(uavs) if int(starts[u]) == b] for b in bases]
    base_comp = np.array([problem.graph.component_of(b) for b in bases])
    start_len = problem.distances.site_rows(bases)[:, data.cand]
    return bases, base_uavs, base_comp, start_len


def _time_resource(problem, data: CoverData, bases: np.ndarray, base_comp: np.ndarray,
                   slack: bool) -> Resource:
    """The flight time in seconds: legs, take-off climbs and landing descents, and per stop
    a capture plus its photo seconds (``problem.photo_seconds``)."""
    fleet, dist = problem.rules, problem.distances
    speed = fleet.speed
    n = data.n
    nodes = problem.candidates.graph_node[data.cand]
    ground = np.array([ground_height(problem, int(k)) for k in nodes])
    agl = np.maximum(problem.candidates.xyz[data.cand, 2] - ground, 0.0)
    base_agl = np.array([max(problem.graph.xyz[b, 2] - ground_height(problem, int(b)), 0.0)
                         for b in bases])
    t = np.stack([dist.site_time_rows(int(k))[0][data.cand] for k in nodes]) if n \
        else np.zeros((0, 0))
    t = np.array(t)
    out = back = None
    if problem.start_nodes is not None:
        rows = [dist.site_time_rows(int(b)) for b in bases]
        out = np.stack([r[0][data.cand] for r in rows])
        back = np.stack([r[1][data.cand] for r in rows])
        # A leg into a launch site is drawn as the reversed path out of it
        # (tcover.model.missions): a viewpoint on a site's node is entered that way by the
        # UAVs of that site, the normal way by the others (the slower then counts).
        for b, node in enumerate(bases):
            on = np.flatnonzero(nodes == node)
            here = base_comp == base_comp[b]
            for j in on:
                if (bases[here] == node).all():
                    t[:, j] = back[b]
                else:
                    t[:, j] = np.maximum(t[:, j], back[b])
        np.fill_diagonal(t, 0.0)
    return Resource("time", _slackened(fleet.flight_limit, slack), t, out, back, agl / speed.climb,
                    agl / speed.descent, base_agl / speed.climb, base_agl / speed.descent,
                    float(speed.capture) + problem.photo_seconds[data.cand])


def partial_views(problem, targets, normal, partial, keep) -> tuple[CoverData, np.ndarray]:
    """The covering data for a plan that may not see everything: no reductions that assume
    full coverage (dominated targets stay, nothing is fixed); targets with the same viewers
    and pairs are merged into one row of that weight."""
    vis = problem.visibility
    index = np.full(problem.candidates.count, -1)
    index[keep] = np.arange(keep.sum())
    opposite = vis.cones.opposite_deg if vis.cones is not None else 0.0
    rows: dict = {}
    clock = deadline.current()
    for t, p in enumerate(targets):
        if t % 1024 == 0:
            clock.check()
        key = (tuple(index[np.flatnonzero(normal[:, t])].tolist()),
               tuple((int(index[a]), int(index[b])) for a, b in
                     admissible_pairs(problem, p, np.flatnonzero(partial[:, t]), opposite)),
               tuple(index[np.flatnonzero(normal[:, t] | partial[:, t])].tolist()))
        rows[key] = rows.get(key, 0) + 1
    keys = list(rows)
    data = CoverData(cand=np.flatnonzero(keep), comp=problem.candidates.component[keep], d=None,
                     normal=[np.array(k[0], dtype=np.int64) for k in keys],
                     pairs=[list(k[1]) for k in keys],
                     viewers=[np.array(k[2], dtype=np.int64) for k in keys],
                     fixed=np.zeros(0, dtype=np.int64),
                     dropped_viewpoints=int(problem.candidates.count - keep.sum()))
    return data, np.array([rows[k] for k in keys], dtype=float)


# --------------------------------------------------------------------------------------------
# Bounds from the resources: what any sortie must accumulate.
def _shortest(init: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``v_j = min(init_j, min_i v_i + weight[i, j])`` (Dijkstra from a virtual source)."""
    n = len(init)
    if n == 0:
        return np.zeros(0)
    full = np.full((n + 1, n + 1), np.inf)
    full[:n, :n] = weight
    full[n, :n] = init
    graph = csgraph_from_dense(full, null_value=np.inf)
    return dijkstra(graph, directed=True, indices=n)[:n]


def resource_bounds(res: Resource, fd: FleetData, chunked: bool):
    """Valid bounds per viewpoint ``j`` for every sortie that visits it: ``lb_j`` the least
    value on arrival at ``j``, ``rb_j`` the least from arrival (its own stop included) to the
    landing — shortest paths over the legs, so they hold though flight times along
    shortest-length paths need not obey the triangle inequality.  ``chunked``: an open path
    cut into several sorties (a sortie may take off at a viewpoint)."""
    kap, case = res.stop, fd.case  # (n,) each stop's share
    comp = fd.cover.comp
    same = comp[:, None] == comp[None, :]
    np.fill_diagonal(same, False)
    w = np.where(same, res.arc, np.inf)
    wk = w + kap[:, None]  # stop i's share, then the leg i → j
    fresh = (res.up[:, None] + w).min(axis=0, initial=np.inf)  # a sortie from viewpoint i
    if case == "cycles":
        init = fresh
        final = kap + (w + res.down[None, :]).min(axis=1, initial=np.inf)
    else:
        if fd.launch:
            mine = fd.base_comp[:, None] == comp[None, :]
            init = np.where(mine, res.base_up[:, None] + res.start, np.inf).min(axis=0)
        else:
            init = res.up.copy()
        if chunked:
            init = np.minimum(init, fresh)
        if case == "tours":
            mine = fd.base_comp[:, None] == comp[None, :]
            final = kap + np.where(mine, res.end + res.base_down[:, None], np.inf).min(axis=0)
        else:
            final = kap + res.down
    return _shortest(init, wk), _shortest(final, wk.T)


def beyond_limit(U: float) -> float:
    """What is clearly beyond the limit ``U``, rounding aside."""
    return U + 1e-9 * max(1.0, U)


def visitable(res: Resource, fd: FleetData, lb: np.ndarray, rb: np.ndarray) -> np.ndarray:
    """The viewpoints some sortie within ``res``'s limit can visit (from its bounds)."""
    ok = lb + rb <= beyond_limit(res.limit)
    if fd.case == "cycles":  # as a base: take off there, the photo, then on or land
        ok |= res.up + np.minimum(rb, res.stop + res.down) <= beyond_limit(res.limit)
    return ok


def visitable_viewpoints(fd: FleetData) -> np.ndarray:
    """``(n,)`` bool: the viewpoints that some sortie within every limit can visit."""
    chunked = fd.case == "paths" and fd.sorties > 1
    ok = np.ones(fd.n, bool)
    for res in fd.resources:
        ok &= visitable(res, fd, *resource_bounds(res, fd, chunked))
    return ok
