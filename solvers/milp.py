"""``milp``: the multi-UAV covering-path problem solved exactly with HiGHS.

Model (``docs/design.md`` §12.8 places it among the solvers).  Viewpoints ``V`` (candidates
of the active components that see a target of ``S_c``), flight distances ``d``, ``m`` UAVs.

Without start positions (undirected, a virtual depot gives free starts and ends):

* ``y_i`` visit, ``x_ij`` edge between viewpoints of one component, ``z_i in {0,1,2}`` the path
  ends at ``i`` (``2``: a one-viewpoint path); minimise ``sum d_ij x_ij``;
* degree ``x(δ(i)) + z_i = 2 y_i``; at most ``m`` paths ``sum z_i <= 2m``; ``x_ij <= y_i, y_j``;
* coverage ``sum_{N(p)} y_i + sum_{Q(p)} w_ab >= 1`` for every target ``p`` (``N`` its normal
  viewers, ``Q`` its pairs of partial viewers more than ``opposite_deg`` apart, ``w_ab <= y_a,
  y_b`` continuous);
* generalised subtour cuts ``x(δ(S)) + z(S) >= 2 y_k`` and covering cuts ``x(δ(S)) + z(S) >= 2``
  for ``S`` holding every viewer of a target, separated by max-flow/min-cut.

With start positions (directed): arcs ``a_uv``; each start leaves once (to a viewpoint or the
sink), ``in(i) = out(i) = y_i``; cuts ``a(δ⁻(S)) >= y_k`` and ``a(δ⁻(S)) >= 1``.

Solving: a root cut loop on the LP relaxation (separate, add rows, re-solve), then the MILP, then
re-solving while the integer solution still has cycles that no path reaches (adding their subtour
cuts).  ``pdv`` runs first (the fallback); the best of its plan, ``decoupled-b``'s, a short
``decoupled-a``'s and ``alns``'s is the first incumbent (a MIP start), so a time limit always
returns a plan; an incumbent with cycles is repaired into real paths (cycles broken at their longest edge,
then paths joined cheapest first).  The lower bound is the larger of the cut loop's LP bound and
HiGHS's dual bound, both valid for the full problem.

The root cut loop is deterministic: its LP solves are HiGHS's serial dual simplex
(:data:`LP_OPTIONS`), its separation has no randomness, and it stops by its own rules —
``cut_rounds`` rounds, no violated cut, or stalled (ten rounds that moved the bound by less
than 1e-6 relative) — unless the clock caps it first; ``statistics.root_stopped_by`` says which
(``"cut_rounds"``, ``"no violated cut"``, ``"stalled"``, ``"time"``).  The bound after round
``k`` is the same in every run; only where a time limit cuts the loop depends on the machine.
HiGHS's own ``time_limit`` counts its run clock over every solve of one model, so each solve
is given that clock plus the time the deadline leaves (:meth:`_MILPRun._limit_highs`).

Reductions that keep optimality (:func:`solvers.cover.reduce_views`): viewpoints that see no
target of ``S_c`` are dropped; a target ``q`` is dropped when some target ``p`` without partial
pairs has ``N(p) ⊆ N(q)``; a target with a single normal viewer and no pair fixes that viewer.
Viewpoints whose view is contained in another's are kept — routing can make them the better
choice.

Max-flow runs on integer capacities (scipy, ``int32``, ``CAP_SCALE`` units per unit of flow);
every cut found is re-checked in floating point before it is added.

Fleet model (a ``fleet`` with launch sites, returns or limits; the makespan objective is not
modelled, and the capabilities refuse it).  Three cases (:class:`FleetData`): *tours* (launch
sites and return: closed tours from each site, the sorties of the UAVs taking off there pooled),
*cycles* (return without launch sites: each UAV's base is one of its viewpoints, its sorties
closed tours through it) and *paths* (open sorties: each UAV flies one path from its launch site
or first viewpoint, cut into sorties where it lands and swaps its battery).  Links between
viewpoints of one component, from and back to the sites, sortie counts per UAV at most
``sorties``; every limit is a :class:`Resource` — seconds (legs, take-off climb, landing
descent, captures, exactly as :mod:`tcover.model.missions` flies them) or metres — accumulated
by arrival variables with big-M links (MTZ-style ranks when there is no limit, only to exclude
subtours), against the fleet's limit less a small slack (:data:`LIMIT_SLACK_REL`,
:data:`LIMIT_SLACK_ABS`).  When the limits keep every plan from seeing all of ``S_c`` a
*partial* model maximises the targets seen, then minimises the objective.  ``pdv``'s sorties
(and ``decoupled-a``'s) are the incumbents; every answer is flown by the library and
re-checked against the limits before it is returned.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import (
    breadth_first_order,
    connected_components,
    csgraph_from_dense,
    dijkstra,
    maximum_flow,
)

from solvers.alns import ALNSSolver
from solvers.alns_search.kernels import KERNELS
from solvers.cover import CoverData, admissible_pairs, reduce_views
from solvers.decoupled_a import DecoupledASolver
from solvers.decoupled_b import DecoupledBSolver
from solvers.highs import highspy_module, quiet_highs
from solvers.pdv import PDVSolver
from tcover import deadline
from tcover.deadline import DeadlineExpired, wait_for
from tcover.errors import InputError
from tcover.model.coverage import coverable_by
from tcover.model.missions import ground_height, mission_plan
from tcover.solver import (
    BOUND_SCOPE,
    Capabilities,
    Param,
    SolverResult,
    importable,
    needed_capabilities,
    resolve_params,
)

CAP_SCALE = 10**6
TOL = 1e-6
#: HiGHS options of the root cut loop's LP solves (:meth:`_MILPRun._root_cut_loop`).
LP_OPTIONS = {"solver": "simplex", "simplex_strategy": 1, "parallel": "off"}


# --------------------------------------------------------------------------------------------
# Data: viewpoints, targets with their viewers and pairs, distances, after the reductions.


def cover_data(problem, uavs: int, distances: bool = True) -> CoverData:
    """Viewpoints, targets and distances of the model, with the safe reductions applied.

    With ``distances`` false ``d`` is left ``None`` (:func:`add_distances` fills it in).  The
    loops over targets check the current deadline (:class:`~tcover.deadline.DeadlineExpired`).
    """
    data = reduce_views(problem, *cover_views(problem, uavs))
    return add_distances(problem, data) if distances else data


def cover_views(problem, uavs: int):
    """The coverable targets, the normal and partial views of them from the active
    components' candidates, and which candidates see any (the viewpoints of the model)."""
    vis, cands = problem.visibility, problem.candidates
    coverage = problem.coverage_for(uavs)
    targets = np.flatnonzero(coverage.coverable)
    active = np.isin(cands.component, coverage.active_components)
    normal = vis.dense()[:, targets] & active[:, None]
    partial = (vis.dense(partial=True)[:, targets] & active[:, None]) if vis.cones is not None \
        else np.zeros_like(normal)
    keep = normal.any(axis=1) | partial.any(axis=1)
    return targets, normal, partial, keep


def add_distances(problem, data: CoverData) -> CoverData:
    """Fill in ``data.d``: the viewpoints' flight distances, symmetrised (Dijkstra rows agree
    only to the last bits); the oracle checks the current deadline between its rows."""
    nodes = problem.candidates.graph_node[data.cand]
    d = problem.distances.site_rows(nodes)[:, data.cand] if data.n else np.zeros((0, 0))
    data.d = (d + d.T) / 2
    return data


# --------------------------------------------------------------------------------------------
# The HiGHS model, undirected or directed.


@dataclass
class Model:
    """Column layout of the model and the HiGHS object."""

    h: object
    n: int
    y: np.ndarray  # column of y_i
    links: np.ndarray  # (L, 2) endpoints of each edge/arc (node ids; depot/starts/sink below)
    link_cols: np.ndarray
    z: np.ndarray | None  # undirected: column of z_i
    directed: bool
    starts: int = 0  # directed: nodes n .. n+starts-1 are the starts, n+starts the sink
    pairs: list = field(default_factory=list)  # (column of w_ab, a, b)
    fixed_links: np.ndarray | None = None  # link columns fixed to 0 by reduced-cost fixing
    base_rows: int = 0  # rows of the model itself; cut rows come after
    cuts: dict = field(default_factory=lambda: {"subtour": 0, "covering": 0})

    @property
    def depot(self) -> int:
        return self.n if not self.directed else self.n + self.starts


def _add_cols(h, cost, lower, upper, integer: bool) -> np.ndarray:
    highspy = highspy_module()
    first = h.getNumCol()
    k = len(cost)
    h.addCols(k, np.asarray(cost, float), np.asarray(lower, float), np.asarray(upper, float), 0,
              np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0))
    cols = np.arange(first, first + k, dtype=np.int32)
    if integer and k:
        h.changeColsIntegrality(k, cols, np.full(k, highspy.HighsVarType.kInteger))
    return cols


def _add_row(h, lower, upper, cols, vals):
    h.addRow(float(lower), float(upper), len(cols), np.asarray(cols, np.int32),
             np.asarray(vals, float))


def build_model(data: CoverData, uavs: int, start_rows: np.ndarray | None,
                start_comps: np.ndarray | None) -> Model:
    """The HiGHS model of the covering paths (directed when start rows are given)."""
    highspy = highspy_module()
    inf = highspy.kHighsInf
    h = quiet_highs()
    n = data.n
    lower = np.zeros(n)
    lower[data.fixed] = 1.0
    y = _add_cols(h, np.zeros(n), lower, np.ones(n), integer=True)
    directed = start_rows is not None
    same = data.comp[:, None] == data.comp[None, :]
    if not directed:
        i, j = np.nonzero(np.triu(same, 1))
        links = np.column_stack([i, j])
        cost = data.d[i, j]
        z = _add_cols(h, np.zeros(n), np.zeros(n), np.full(n, 2.0), integer=True)
        link_cols = _add_cols(h, cost, np.zeros(len(cost)), np.ones(len(cost)), integer=True)
        model = Model(h, n, y, links, link_cols, z, False)
        incident = [[] for _ in range(n)]
        for col, (a, b) in zip(link_cols, links, strict=True):
            incident[a].append(col)
            incident[b].append(col)
        for k in range(n):  # degree
            _add_row(h, 0, 0, incident[k] + [z[k], y[k]], [1.0] * len(incident[k]) + [1.0, -2.0])
        _add_row(h, -inf, 2 * uavs, z, np.ones(n))
    else:
        m = len(start_rows)
        sink = n + m
        i, j = np.nonzero(same & ~np.eye(n, dtype=bool))
        arcs = [np.column_stack([i, j]), np.column_stack([np.arange(n), np.full(n, sink)])]
        costs = [data.d[i, j], np.zeros(n)]
        for v in range(m):
            mine = np.flatnonzero(data.comp == start_comps[v])
            arcs += [np.column_stack([np.full(len(mine), n + v), mine]), np.array([[n + v, sink]])]
            costs += [start_rows[v, mine], np.zeros(1)]
        links = np.concatenate(arcs)
        cost = np.concatenate(costs)
        link_cols = _add_cols(h, cost, np.zeros(len(cost)), np.ones(len(cost)), integer=True)
        model = Model(h, n, y, links, link_cols, None, True, starts=m)
        for k in range(n):  # in(k) = y_k, out(k) = y_k
            for side in (1, 0):
                cols = link_cols[links[:, side] == k]
                _add_row(h, 0, 0, list(cols) + [y[k]], [1.0] * len(cols) + [-1.0])
        for v in range(m):  # each start leaves once
            cols = link_cols[links[:, 0] == n + v]
            _add_row(h, 1, 1, cols, np.ones(len(cols)))
    # Coverage, with pair variables shared by every target that admits the pair.
    pair_col: dict[tuple[int, int], int] = {}
    for normal, pairs in zip(data.normal, data.pairs, strict=True):
        cols = [int(y[k]) for k in normal]
        for a, b in pairs:
            if (a, b) not in pair_col:
                w = int(_add_cols(h, [0.0], [0.0], [1.0], integer=False)[0])
                _add_row(h, -inf, 0, [w, y[a]], [1.0, -1.0])
                _add_row(h, -inf, 0, [w, y[b]], [1.0, -1.0])
                pair_col[(a, b)] = w
                model.pairs.append((w, a, b))
            cols.append(pair_col[(a, b)])
        _add_row(h, 1, inf, cols, np.ones(len(cols)))
    model.base_rows = h.getNumRow()
    return model


def drop_slack_cuts(model: Model) -> int:
    """Delete the cut rows not tight at an LP solution (the LP bound stays; the MIP gets a
    smaller model — dense cut rows make HiGHS's MIP setup slow and deaf to its time limit)."""
    h = model.h
    activity = np.array(h.getSolution().row_value)
    rows = np.arange(model.base_rows, h.getNumRow())
    if rows.size == 0 or len(activity) != h.getNumRow():  # cuts added since the last solve
        return 0
    lp = h.getLp()
    lo = np.array(lp.row_lower_)[rows]
    hi = np.array(lp.row_upper_)[rows]
    act = activity[rows]
    slack = np.minimum(np.where(np.isfinite(lo), act - lo, np.inf),
                       np.where(np.isfinite(hi), hi - act, np.inf))
    drop = rows[slack > 1e-6].astype(np.int32)
    if drop.size:
        h.deleteRows(len(drop), drop)
    return int(drop.size)


# --------------------------------------------------------------------------------------------
# Separation.


def _capacity_graph(model: Model, values: np.ndarray, extra: int = 0):
    """Integer capacity matrix of the support graph; ``extra`` spare nodes at the end."""
    size = model.n + (model.starts + 1 if model.directed else 1) + extra
    x = values[model.link_cols]
    a, b = model.links[:, 0], model.links[:, 1]
    rows, cols, caps = [a], [b], [x]
    if not model.directed:
        rows.append(b)
        cols.append(a)
        caps.append(x)
        zv = values[model.z]
        depot = np.full(model.n, model.depot)
        rows += [np.arange(model.n), depot]
        cols += [depot, np.arange(model.n)]
        caps += [zv, zv]
    cap = np.floor(np.concatenate(caps) * CAP_SCALE + 1e-9).astype(np.int64)
    mat = sparse.coo_matrix((cap, (np.concatenate(rows), np.concatenate(cols))),
                            shape=(size, size)).tocsr()
    mat.sum_duplicates()
    return mat


def _reachable(residual: sparse.csr_matrix, source: int) -> np.ndarray:
    reach = np.zeros(residual.shape[0], dtype=bool)
    reach[breadth_first_order(residual, source, directed=True, return_predecessors=False)] = True
    return reach


def _min_cut_side(cap: sparse.csr_matrix, source: int, sink: int) -> tuple[float, np.ndarray]:
    """Max-flow value (in flow units) and the source side of a minimum cut."""
    result = maximum_flow(cap.astype(np.int32), source, sink)
    residual = cap - result.flow
    residual.data[residual.data < 0] = 0
    residual.eliminate_zeros()
    return result.flow_value / CAP_SCALE, _reachable(residual, source)


def _cut_value(model: Model, values: np.ndarray, inside: np.ndarray,
               covering: bool = False) -> float:
    """``x(δ(S)) + z(S)`` (undirected) or ``a(δ⁻(S))`` (directed) at ``values``; for a
    covering cut of the fleet model's ``cycles``, plus the one-viewpoint sorties in ``S``."""
    x = values[model.link_cols]
    a, b = model.links[:, 0], model.links[:, 1]
    in_a = np.zeros(len(a), bool)
    in_b = np.zeros(len(b), bool)
    ok_a, ok_b = a < model.n, b < model.n
    in_a[ok_a] = inside[a[ok_a]]
    in_b[ok_b] = inside[b[ok_b]]
    if model.directed:
        value = float(x[in_b & ~in_a].sum())
        loops = getattr(model, "loops", None)
        if covering and loops is not None:  # cycles: one-viewpoint sorties inside S
            value += float(values[loops][inside].sum())
        return value
    return float(x[in_a != in_b].sum() + values[model.z][inside].sum())


def _add_cut(model: Model, inside: np.ndarray, k: int | None) -> None:
    """``x(δ(S)) + z(S) >= 2 y_k`` / ``>= 2`` (undirected) or ``a(δ⁻(S)) >= y_k`` / ``>= 1``.

    Undirected cuts are written in whichever of two equivalent forms has fewer nonzeros: the
    crossing edges, or — by the degree equations ``x(δ(i)) + z_i = 2 y_i`` — the edges inside,
    ``x(E(S)) <= y(S) - y_k`` (``<= y(S) - 1``).  Large ``S`` make the first form dense.
    """
    highspy = highspy_module()
    inf = highspy.kHighsInf
    a, b = model.links[:, 0], model.links[:, 1]
    in_a = np.zeros(len(a), bool)
    in_b = np.zeros(len(b), bool)
    in_a[a < model.n] = inside[a[a < model.n]]
    in_b[b < model.n] = inside[b[b < model.n]]
    model.cuts["covering" if k is None else "subtour"] += 1
    # Links fixed to 0 by reduced-cost fixing add nothing to a cut: leave them out.
    keep = np.ones(len(a), bool) if model.fixed_links is None else ~model.fixed_links
    if model.directed:
        cols = list(model.link_cols[in_b & ~in_a & keep])
        loops = getattr(model, "loops", None)
        if k is None:
            if loops is not None:  # cycles: a one-viewpoint sortie in S sees it too
                cols += list(loops[inside])
            _add_row(model.h, 1.0, inf, cols, np.ones(len(cols)))
        elif loops is not None:  # cycles: unless k is flown alone, a sortie enters S
            _add_row(model.h, 0.0, inf, cols + [model.y[k], loops[k]],
                     [1.0] * len(cols) + [-1.0, 1.0])
        else:
            _add_row(model.h, 0.0, inf, cols + [model.y[k]], [1.0] * len(cols) + [-1.0])
        return
    crossing = model.link_cols[(in_a != in_b) & keep]
    inner = model.link_cols[in_a & in_b & keep]
    members = np.flatnonzero(inside)
    if len(inner) + len(members) < len(crossing) + len(members):
        cols = list(inner) + list(model.y[members])
        vals = [1.0] * len(inner) + [-1.0] * len(members)
        if k is None:  # x(E(S)) - y(S) <= -1
            _add_row(model.h, -inf, -1.0, cols, vals)
        else:  # x(E(S)) - y(S) + y_k <= 0
            vals[cols.index(model.y[k])] += 1.0
            _add_row(model.h, -inf, 0.0, cols, vals)
        return
    cols = list(crossing) + list(model.z[members])
    vals = [1.0] * len(cols)
    if k is None:
        _add_row(model.h, 2.0, inf, cols, vals)
    else:
        _add_row(model.h, 0.0, inf, cols + [model.y[k]], vals + [-2.0])


def _link_bounds(model: Model, values: np.ndarray) -> int:
    """Add the violated ``x_e <= y_i`` rows (edges at most their ends' visits)."""
    highspy = highspy_module()
    x = values[model.link_cols]
    yv = values[model.y]
    added = 0
    for side in (0, 1):
        ends = model.links[:, side]
        ok = ends < model.n
        violated = np.flatnonzero(ok & (x > yv[np.minimum(ends, model.n - 1)] + TOL))
        for e in violated:
            _add_row(model.h, -highspy.kHighsInf, 0, [model.link_cols[e], model.y[ends[e]]],
                     [1.0, -1.0])
        added += len(violated)
    model.cuts["link"] = model.cuts.get("link", 0) + added
    return added


def separate(model: Model, data: CoverData, values: np.ndarray) -> int:
    """Add the violated subtour, covering and edge-bound cuts at an LP point; returns how
    many.  Stops early (with the cuts found so far) when the current deadline expires."""
    clock = deadline.current()
    n, seen = model.n, set()
    added = _link_bounds(model, values)
    yv = values[model.y]
    need = 1.0 if model.directed else 2.0
    # The fleet model's cycles: a viewpoint flown alone needs no sortie into it.
    loops = getattr(model, "loops", None)
    if loops is not None:
        yv = yv - values[loops]
    if model.directed:
        cap = _capacity_graph(model, values, extra=2)
        source, target = cap.shape[0] - 2, cap.shape[0] - 1
        big = CAP_SCALE * (n + 2)
        base = cap.tolil()
        for v in range(model.starts):
            base[source, n + v] = big
    else:
        cap = _capacity_graph(model, values, extra=1)
        source = cap.shape[0] - 1
        big = CAP_SCALE * 4
        base = cap.tolil()
    cover_base = base
    if loops is not None:  # for covering cuts the one-viewpoint sorties enter S too
        cover_base = base.copy()
        solo = np.floor(values[loops] * CAP_SCALE + 1e-9).astype(np.int64)
        for i in np.flatnonzero(solo > 0):
            cover_base[n, int(i)] = cover_base[n, int(i)] + int(solo[i])
    for k in np.argsort(-yv, kind="stable"):
        if clock.expired():
            return added
        if yv[k] < TOL or int(k) in seen:
            continue
        if model.directed:  # flow from the starts into k
            graph = base.copy()
            graph[k, target] = big
            flow, side = _min_cut_side(graph.tocsr(), source, target)
            inside = ~side[:n]
        else:  # flow from k to the depot
            flow, side = _min_cut_side(cap, int(k), model.depot)
            inside = side[:n]
        if flow < need * yv[k] - TOL and _cut_value(model, values, inside) < need * yv[k] - TOL:
            _add_cut(model, inside, int(k))
            seen.update(np.flatnonzero(inside).tolist())
            added += 1
    for viewers in data.viewers:
        if clock.expired():
            return added
        graph = cover_base.copy()
        if model.directed:
            for i in viewers:
                graph[int(i), target] = big
            flow, side = _min_cut_side(graph.tocsr(), source, target)
            inside = ~side[:n]
        else:
            for i in viewers:
                graph[source, int(i)] = big
            flow, side = _min_cut_side(graph.tocsr(), source, model.depot)
            inside = side[:n]
        if flow < need - TOL and _cut_value(model, values, inside, True) < need - TOL:
            _add_cut(model, inside, None)
            added += 1
    return added


def cycles_without_ends(model: Model, values: np.ndarray) -> list[np.ndarray]:
    """Groups of visited viewpoints an integer solution reaches from no path end (subtours)."""
    n = model.n
    chosen = values[model.link_cols] > 0.5
    links = model.links[chosen]
    size = model.n + (model.starts + 1 if model.directed else 1)
    adj = sparse.coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])),
                            shape=(size, size)).tocsr()
    visited = values[model.y] > 0.5
    if model.directed:
        reach = np.zeros(size, bool)
        for v in range(model.starts):
            reach |= _reachable(adj, n + v)
        lost = visited & ~reach[:n]
        if not lost.any():
            return []
        sub = adj[:n, :n][lost][:, lost]
        _, label = connected_components(sub, directed=False)
        idx = np.flatnonzero(lost)
        return [idx[label == c] for c in range(label.max() + 1)]
    ends = values[model.z] > 0.5
    _, label = connected_components(adj[:n, :n], directed=False)
    out = []
    for c in np.unique(label[visited]):
        members = np.flatnonzero((label == c) & visited)
        if not ends[members].any():
            out.append(members)
    return out


# --------------------------------------------------------------------------------------------
# From variable values to routes, and back.


def routes_of(model: Model, data: CoverData, values: np.ndarray, uavs: int) -> list[list[int]]:
    """Viewpoint orders (model indices) of an integer solution; cycles that no path reaches are
    broken at their longest edge and joined to the paths cheapest first."""
    n = model.n
    chosen = values[model.link_cols] > 0.5
    links = model.links[chosen]
    visited = set(np.flatnonzero(values[model.y] > 0.5).tolist())
    if model.directed:
        succ = {int(a): int(b) for a, b in links}
        routes = []
        for v in range(model.starts):
            route, node = [], succ.get(n + v)
            while node is not None and node < n and node not in route:
                route.append(node)
                node = succ.get(node)
            routes.append(route)
        placed = {k for r in routes for k in r}
        pieces = _cycle_pieces(links[(links[:, 0] < n) & (links[:, 1] < n)], visited - placed,
                               data.d)
        for piece in pieces:  # append each to the cheapest route end in its component
            options = [(data.d[r[-1], piece[0]] if r else np.inf, v) for v, r in enumerate(routes)
                       if (r and data.comp[r[0]] == data.comp[piece[0]])]
            if not options:
                options = [(0.0, v) for v, r in enumerate(routes) if not r]
            routes[min(options)[1]].extend(piece)
        return routes
    neighbours = {k: [] for k in visited}
    for a, b in links:
        neighbours[int(a)].append(int(b))
        neighbours[int(b)].append(int(a))
    ends = [k for k in sorted(visited) if values[model.z][k] > 0.5]
    paths, placed = [], set()
    for start in ends:
        if start in placed:
            continue
        path, prev = [start], None
        placed.add(start)
        while True:
            nxt = [k for k in neighbours[path[-1]] if k != prev and k not in placed]
            if not nxt:
                break
            prev = path[-1]
            path.append(nxt[0])
            placed.add(nxt[0])
        paths.append(path)
    inner = links[np.isin(links[:, 0], list(visited - placed)) | np.isin(links[:, 1],
                                                                          list(visited - placed))]
    paths += _cycle_pieces(inner, visited - placed, data.d)
    return _join_paths(paths, data, uavs)


def _cycle_pieces(links: np.ndarray, nodes: set, d: np.ndarray) -> list[list[int]]:
    """The cycles formed by ``links`` over ``nodes``, each opened at its longest edge."""
    pieces, left = [], set(nodes)
    neighbours = {k: [] for k in nodes}
    for a, b in links:
        if int(a) in neighbours and int(b) in neighbours:
            neighbours[int(a)].append(int(b))
            neighbours[int(b)].append(int(a))
    while left:
        start = min(left)
        cycle, prev = [start], None
        left.discard(start)
        while True:
            nxt = [k for k in neighbours[cycle[-1]] if k != prev and k in left]
            if not nxt:
                break
            prev = cycle[-1]
            cycle.append(nxt[0])
            left.discard(nxt[0])
        if len(cycle) > 1:
            edges = [d[cycle[i], cycle[(i + 1) % len(cycle)]] for i in range(len(cycle))]
            cut = int(np.argmax(edges))
            cycle = cycle[cut + 1:] + cycle[:cut + 1]
        pieces.append(cycle)
    return pieces


def _join_paths(paths: list[list[int]], data: CoverData, uavs: int) -> list[list[int]]:
    """Join paths of one component, cheapest connection first, until there are ``uavs``."""
    paths = [p for p in paths if p]
    while len(paths) > uavs:
        best = None
        for i in range(len(paths)):
            for j in range(i + 1, len(paths)):
                a, b = paths[i], paths[j]
                if data.comp[a[0]] != data.comp[b[0]]:
                    continue
                for cost, joined in ((data.d[a[-1], b[0]], a + b), (data.d[a[-1], b[-1]], a + b[::-1]),
                                     (data.d[a[0], b[0]], a[::-1] + b), (data.d[a[0], b[-1]], b + a)):
                    if best is None or cost < best[0]:
                        best = (cost, i, j, joined)
        if best is None:
            break
        _, i, j, joined = best
        paths = [p for k, p in enumerate(paths) if k not in (i, j)] + [joined]
    return paths + [[] for _ in range(uavs - len(paths))]


def values_of(model: Model, routes: list[list[int]], n_cols: int) -> np.ndarray:
    """Variable values of routes (model indices), for a MIP start."""
    values = np.zeros(n_cols)
    index = {(int(a), int(b)): int(c) for (a, b), c in zip(model.links, model.link_cols,
                                                            strict=True)}
    for v, route in enumerate(routes):
        values[model.y[route]] = 1.0
        if model.directed:
            chain = [model.n + v] + route + [model.depot]
            for a, b in zip(chain[:-1], chain[1:], strict=True):
                values[index[(a, b)]] = 1.0
            continue
        if route:
            values[model.z[route[0]]] += 1
            values[model.z[route[-1]]] += 1
        for a, b in zip(route[:-1], route[1:], strict=True):
            values[index[(min(a, b), max(a, b))]] = 1.0
    for w, a, b in model.pairs:
        values[w] = min(values[model.y[a]], values[model.y[b]])
    return values


def _length(routes: list[list[int]], d: np.ndarray) -> float:
    return float(sum(d[a, b] for r in routes for a, b in zip(r[:-1], r[1:], strict=True)))


# --------------------------------------------------------------------------------------------
# The fleet model (issue 12, docs/design.md §14): sorties from launch sites, returns, limits.

#: Taken off every limit in the model (relative, then absolute: seconds or metres), so that
#: rounding — HiGHS's tolerances, sums in another order — never makes a sortie overrun.
LIMIT_SLACK_REL = 1e-6
LIMIT_SLACK_ABS = 1e-4
#: What a sortie may exceed a limit by as :mod:`tcover.model.missions` flies it (relative, and
#: absolute seconds or metres): float rounding at a limit met exactly (the library refuses
#: only beyond ten times as much).
ROUNDING = 1e-10
#: HiGHS's feasibility and integrality tolerances on fleet models (big-M rows leak
#: ``M × tolerance``; the defaults would leak more than the slack above).
FLEET_TOLERANCE = 1e-9


@dataclass
class Resource:
    """What a sortie accumulates against one limit: arrival values ``a_i`` at its stops.

    ``arc[i, j]`` is the leg ``i → j`` between viewpoints, ``start[b, j]`` the leg from launch
    site ``b`` to ``j`` and ``end[b, i]`` the leg back (launch sites only), ``up``/``down`` the
    take-off and landing at a viewpoint (``base_up``/``base_down`` at a launch site), ``stop``
    each stop's own share (the capture)."""

    name: str  # "time", "length", or "order" (no limit: MTZ ranks, only to exclude subtours)
    limit: float  # the model's limit: the fleet's less the slack
    arc: np.ndarray
    start: np.ndarray | None
    end: np.ndarray | None
    up: np.ndarray
    down: np.ndarray
    base_up: np.ndarray
    base_down: np.ndarray
    stop: float = 0.0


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
        return self.cover.n

    def limited(self) -> bool:
        return any(r.name != "order" for r in self.resources)


def _slackened(limit: float, slack: bool) -> float:
    return limit * (1 - LIMIT_SLACK_REL) - LIMIT_SLACK_ABS if slack else limit


def fleet_data(problem, data: CoverData, uavs: int, slack: bool = False) -> FleetData:
    """The sortie costs of the viewpoints of ``data`` (its distances already filled in): the
    legs' metres and seconds exactly as :mod:`tcover.model.missions` flies them; the limits the
    fleet's own, or with ``slack`` a little less (:data:`LIMIT_SLACK_REL`)."""
    fleet = problem.instance.fleet
    n = data.n
    dist = problem.distances
    nodes = problem.candidates.graph_node[data.cand]
    starts = problem.start_nodes
    launch = starts is not None
    case = ("tours" if launch else "cycles") if fleet.return_to_launch else "paths"
    if launch:
        bases = np.array(list(dict.fromkeys(int(s) for s in starts)), dtype=np.int64)
        base_uavs = [[u for u in range(uavs) if int(starts[u]) == b] for b in bases]
        base_comp = np.array([problem.graph.component_of(b) for b in bases])
        start_len = dist.site_rows(bases)[:, data.cand]
    else:
        bases, base_uavs = np.zeros(0, dtype=np.int64), []
        base_comp, start_len = np.zeros(0, dtype=np.int64), None
    n_b = len(bases)
    speed = fleet.speed
    ground = np.array([ground_height(problem, int(k)) for k in nodes])
    agl = np.maximum(problem.candidates.xyz[data.cand, 2] - ground, 0.0)
    base_agl = np.array([max(problem.graph.xyz[b, 2] - ground_height(problem, int(b)), 0.0)
                         for b in bases])
    zeros_v, zeros_b = np.zeros(n), np.zeros(n_b)
    resources = []
    if fleet.endurance is not None:
        t = np.stack([dist.site_time_rows(int(k))[0][data.cand] for k in nodes]) if n \
            else np.zeros((0, 0))
        t = np.array(t)
        out = back = None
        if launch:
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
        resources.append(Resource(
            "time", _slackened(fleet.endurance, slack), t, out, back, agl / speed.climb,
            agl / speed.descent, base_agl / speed.climb, base_agl / speed.descent,
            float(speed.capture)))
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


class _Rows:
    """Rows gathered as sparse triplets and added to HiGHS at once."""

    def __init__(self):
        self.r, self.c, self.v, self.lo, self.hi = [], [], [], [], []
        self.count = 0

    def block(self, lo, hi, *terms) -> None:
        """``len(lo)`` rows; each term ``(cols, vals)`` gives one entry per row (arrays of
        that length; ``vals`` may be a scalar)."""
        lo = np.atleast_1d(np.asarray(lo, float))
        k = len(lo)
        hi = np.broadcast_to(np.asarray(hi, float), (k,))
        rows = np.arange(self.count, self.count + k)
        for cols, vals in terms:
            self.r.append(rows)
            self.c.append(np.broadcast_to(np.asarray(cols, np.int64), (k,)))
            self.v.append(np.broadcast_to(np.asarray(vals, float), (k,)))
        self.lo.append(np.broadcast_to(lo, (k,)))
        self.hi.append(hi)
        self.count += k

    def sums(self, lo, hi, groups, cols, vals) -> None:
        """One row per group id ``0..len(lo)-1``: the sum of ``vals × cols`` over the entries
        whose ``groups`` is that id."""
        lo = np.atleast_1d(np.asarray(lo, float))
        k = len(lo)
        self.r.append(np.asarray(groups, np.int64) + self.count)
        self.c.append(np.asarray(cols, np.int64))
        self.v.append(np.broadcast_to(np.asarray(vals, float), (len(groups),)))
        self.lo.append(lo)
        self.hi.append(np.broadcast_to(np.asarray(hi, float), (k,)))
        self.count += k

    def flush(self, h) -> None:
        if not self.count:
            return
        mat = sparse.coo_matrix((np.concatenate(self.v), (np.concatenate(self.r),
                                                          np.concatenate(self.c))),
                                shape=(self.count, h.getNumCol())).tocsr()
        mat.sum_duplicates()
        mat.eliminate_zeros()
        h.addRows(self.count, np.concatenate(self.lo), np.concatenate(self.hi), mat.nnz,
                  mat.indptr[:-1].astype(np.int32), mat.indices.astype(np.int32),
                  mat.data.astype(float))
        self.__init__()


@dataclass
class FleetModel(Model):
    """The fleet model's columns beyond :class:`Model`'s (module docstring).

    Links: ``kind`` 0 a leg between viewpoints, 1 from a source (a launch site; or the
    virtual source choosing a path's first viewpoint, or in ``cycles`` a base with a sortie
    beyond itself: gamma_i), 2 into the sink (back to site ``src``, or an open path's
    end)."""

    fd: FleetData | None = None
    kind: np.ndarray | None = None
    src: np.ndarray | None = None
    loops: np.ndarray | None = None  # cycles: one-viewpoint sorties at a base
    based: np.ndarray | None = None  # cycles: beta_i, i is a UAV's base
    bounds: np.ndarray | None = None  # paths with sorties: r_i, a sortie ends at i
    index: np.ndarray | None = None  # paths with sorties: sigma_i, the sortie i is in
    flows: list = field(default_factory=list)  # per resource and link: its value's column
    legs: list = field(default_factory=list)  # per resource and link: the leg it adds
    resets: list = field(default_factory=list)  # per resource: rho_i (paths with sorties, cycles)
    hopeless: bool = False  # a viewpoint that must be visited cannot be, in any sortie
    labels: np.ndarray | None = None  # the launch site / base a viewpoint is flown from
    captures: np.ndarray | None = None  # cycles with sorties: per link, carries the base's photo
    seen: np.ndarray | None = None  # partial: s_p, coverage row p is seen
    objective: np.ndarray | None = None  # column costs (length)


def _infinite_to(values: np.ndarray, big: float) -> np.ndarray:
    return np.where(np.isfinite(values), values, big)


def build_fleet_model(fd: FleetData, partial: bool = False,
                      skeleton: bool = False) -> FleetModel:
    """The HiGHS model of the fleet's sorties (module docstring, "Fleet model").

    ``partial``: coverage may fall short (columns ``seen``).  ``skeleton``: only the routing
    (visits, links, degrees, sortie counts, coverage) — its LP is quick to re-solve, and its
    columns are the full model's first ones, so cuts found on it carry over."""
    highspy = highspy_module()
    inf = highspy.kHighsInf
    data, case, K = fd.cover, fd.case, fd.sorties
    n = data.n
    h = quiet_highs()
    lower = np.zeros(n)
    if not partial:
        lower[data.fixed] = 1.0
    y = _add_cols(h, np.zeros(n), lower, np.ones(n), integer=True)
    same = data.comp[:, None] == data.comp[None, :]
    vi, vj = np.nonzero(same & ~np.eye(n, dtype=bool))
    n_src = len(fd.bases) if fd.launch else 1
    sink = n + n_src
    links, costs, kinds, srcs = [np.column_stack([vi, vj])], [data.d[vi, vj]], \
        [np.zeros(len(vi), int)], [np.full(len(vi), -1)]
    if fd.launch:
        for b in range(len(fd.bases)):
            mine = np.flatnonzero(data.comp == fd.base_comp[b])
            links.append(np.column_stack([np.full(len(mine), n + b), mine]))
            costs.append(fd.start_len[b, mine])
            kinds.append(np.ones(len(mine), int))
            srcs.append(np.full(len(mine), b))
            if case == "tours":
                links.append(np.column_stack([mine, np.full(len(mine), sink)]))
                costs.append(fd.start_len[b, mine])
                kinds.append(np.full(len(mine), 2))
                srcs.append(np.full(len(mine), b))
    else:
        links.append(np.column_stack([np.full(n, n), np.arange(n)]))
        costs.append(np.zeros(n))
        kinds.append(np.ones(n, int))
        srcs.append(np.zeros(n, int))
    if case == "paths":
        links.append(np.column_stack([np.arange(n), np.full(n, sink)]))
        costs.append(np.zeros(n))
        kinds.append(np.full(n, 2))
        srcs.append(np.full(n, -1))
    links = np.concatenate(links).astype(np.int64)
    cost = np.concatenate(costs)
    kind = np.concatenate(kinds)
    src = np.concatenate(srcs)
    link_cols = _add_cols(h, cost, np.zeros(len(cost)), np.ones(len(cost)), integer=True)
    model = FleetModel(h, n, y, links, link_cols, None, True, starts=n_src, fd=fd,
                       kind=kind, src=src)
    if case == "cycles":
        model.loops = _add_cols(h, np.zeros(n), np.zeros(n), np.ones(n), integer=True)
        model.based = _add_cols(h, np.zeros(n), np.zeros(n), np.ones(n), integer=True)
    _fleet_coverage(model, data, fd.weights if partial else None)
    rows = _Rows()
    head, tail = links[:, 0], links[:, 1]
    vp = np.flatnonzero(kind == 0)
    first = np.flatnonzero(kind == 1)
    last = np.flatnonzero(kind == 2)
    into = tail < n
    outof = head < n
    ids = np.arange(n)
    if case == "cycles":
        gamma = np.full(n, -1)
        gamma[tail[first]] = link_cols[first]
        beta, loops = model.based, model.loops
        # in(i) = out(i) over legs between viewpoints; a visited viewpoint that is no base
        # has out(i) = 1, a base gamma_i <= out(i) <= K gamma_i; gamma_i, loop_i <= beta_i
        # <= gamma_i + loop_i; beta_i <= y_i; at most one base per UAV.
        rows.sums(np.zeros(n), np.zeros(n), np.concatenate([tail[vp], head[vp]]),
                  np.concatenate([link_cols[vp], link_cols[vp]]),
                  np.concatenate([np.ones(len(vp)), -np.ones(len(vp))]))
        for lo, hi, k in ((0.0, inf, 1.0), (-inf, 0.0, float(K))):
            rows.sums(np.full(n, lo), np.full(n, hi),
                      np.concatenate([head[vp], ids, ids, ids]),
                      np.concatenate([link_cols[vp], y, beta, gamma]),
                      np.concatenate([np.ones(len(vp)), -np.ones(n), np.ones(n),
                                      np.full(n, -k)]))
        rows.block(np.full(n, -inf), 0.0, (gamma, 1.0), (beta, -1.0))
        rows.block(np.full(n, -inf), 0.0, (loops, 1.0), (beta, -1.0))
        rows.block(np.full(n, -inf), 0.0, (beta, 1.0), (gamma, -1.0), (loops, -1.0))
        rows.block(np.full(n, -inf), 0.0, (beta, 1.0), (y, -1.0))
        if K == 1:  # a base flies its one sortie: alone, or with more
            rows.block(np.zeros(n), 0.0, (beta, 1.0), (gamma, -1.0), (loops, -1.0))
        rows.sums([-inf], [fd.uavs], np.zeros(n, int), beta, 1.0)
    else:
        for side, mask in ((1, into), (0, outof)):  # in(i) = y_i, out(i) = y_i
            e = np.flatnonzero(mask)
            ends = links[e, side]
            rows.sums(np.zeros(n), np.zeros(n), np.concatenate([ends, ids]),
                      np.concatenate([link_cols[e], y]),
                      np.concatenate([np.ones(len(e)), -np.ones(n)]))
        if fd.launch:
            per_base = [len(u) * (K if case == "tours" else 1) for u in fd.base_uavs]
            rows.sums(np.full(len(fd.bases), -inf), np.array(per_base, float), src[first],
                      link_cols[first], 1.0)
            if case == "tours":  # every tour returns to its own site
                rows.sums(np.zeros(len(fd.bases)), np.zeros(len(fd.bases)),
                          np.concatenate([src[last], src[first]]),
                          np.concatenate([link_cols[last], link_cols[first]]),
                          np.concatenate([np.ones(len(last)), -np.ones(len(first))]))
        else:
            rows.sums([-inf], [fd.uavs], np.zeros(len(first), int), link_cols[first], 1.0)
    if skeleton:
        rows.flush(h)
        model.objective = np.array(h.getLp().col_cost_)
        model.base_rows = h.getNumRow()
        return model
    # Sorties along an open path: r_i ends one at i, the next takes off there; sigma_i counts.
    chunked = case == "paths" and K > 1
    if chunked:
        r = _add_cols(h, np.zeros(n), np.zeros(n), np.ones(n), integer=True)
        sigma = _add_cols(h, np.zeros(n), np.ones(n), np.full(n, float(K)), integer=False)
        model.bounds, model.index = r, sigma
        end_col = np.full(n, -1)
        end_col[head[last]] = link_cols[last]
        rows.block(np.full(n, -inf), 0.0, (r, 1.0), (end_col, 1.0), (y, -1.0))
        rows.block(np.full(n, -inf), float(K), (sigma, 1.0), (r, 1.0))
        rows.block(np.full(len(vp), -float(K)), inf, (sigma[tail[vp]], 1.0),
                   (sigma[head[vp]], -1.0), (r[head[vp]], -1.0), (link_cols[vp], -float(K)))
    # The base's photo rides on one of its sorties (cycles with several sorties and captures).
    time_res = [res for res in fd.resources if res.name == "time"]
    carry = case == "cycles" and K > 1 and time_res and time_res[0].stop > 0
    if carry:
        c = _add_cols(h, np.zeros(len(vp)), np.zeros(len(vp)), np.ones(len(vp)), integer=True)
        model.captures = np.full(len(links), -1)
        model.captures[vp] = c
        rows.block(np.full(len(vp), -inf), 0.0, (c, 1.0), (link_cols[vp], -1.0))
        rows.sums(np.zeros(n), np.zeros(n), np.concatenate([head[vp], ids, ids]),
                  np.concatenate([c, model.loops, beta]),
                  np.concatenate([np.ones(len(vp)), np.ones(n), -np.ones(n)]))
    for res in fd.resources:
        U, kap = res.limit, res.stop
        lb, rb = _resource_bounds(res, fd, chunked)
        # each link's leg (with the take-off for a source link, the landing for a sink link)
        leg = np.zeros(len(links))
        i, j = head[vp], tail[vp]
        leg[vp] = _infinite_to(res.arc[i, j], 2 * U + 1)
        if case != "cycles":
            leg[first] = _first_legs(res, fd, src[first], tail[first], U)
            if case == "tours":
                leg[last] = _infinite_to(res.end[src[last], head[last]], 2 * U + 1) \
                    + res.base_down[src[last]]
            else:
                leg[last] = res.down[head[last]]
        carried = np.arange(len(links)) if case != "cycles" else vp
        flow_of = np.full(len(links), -1)
        if case == "cycles":
            flow_of[vp] = _add_cols(h, np.zeros(len(vp)), np.zeros(len(vp)),
                                    np.full(len(vp), max(U, 0.0)), integer=False)
        else:
            flow_of[:] = _add_cols(h, np.zeros(len(links)), np.zeros(len(links)),
                                   np.full(len(links), max(U, 0.0)), integer=False)
        model.flows.append(flow_of)
        model.legs.append(leg)
        # What no sortie can fly: viewpoints, and links, beyond the limit in every sortie.
        restart = chunked or case == "cycles"
        low = np.minimum(lb + kap, res.up) if restart else lb + kap
        into = np.minimum(rb, res.down) if case == "cycles" else rb
        beyond = _beyond(U)
        visitable = _visitable(res, fd, lb, rb)
        dead = np.zeros(len(links), bool)
        dead[vp] = low[i] + leg[vp] + into[j] > beyond
        if case != "cycles":
            dead[first] = leg[first] + rb[tail[first]] > beyond
            dead[last] = lb[head[last]] + kap + leg[last] > beyond
        dead |= ~visitable[np.minimum(head, n - 1)] & (head < n)
        dead |= ~visitable[np.minimum(tail, n - 1)] & (tail < n)
        _fix_zero(h, link_cols[dead])
        if (~visitable).any():
            if (~visitable[data.fixed]).any() if len(data.fixed) and not partial else False:
                model.hopeless = True
            else:
                _fix_zero(h, y[~visitable])
        if case == "cycles":
            _fix_zero(h, model.loops[res.up + kap + res.down > beyond])
        fc = flow_of
        # flow conservation at every viewpoint: out - in = (stop + leg) over the links out
        e_out = carried[head[carried] < n]
        e_in = carried[tail[carried] < n]
        groups = [head[e_out], tail[e_in], head[e_out]]
        cols = [fc[e_out], fc[e_in], link_cols[e_out]]
        vals = [np.ones(len(e_out)), -np.ones(len(e_in)), -(kap + leg[e_out])]
        if restart:  # rho_i: a sortie ends at i and the next takes off there (or at a base)
            switch = r if chunked else beta
            big = 2 * U + kap + float(leg.max(initial=0.0)) + 1.0
            rho = _add_cols(h, np.zeros(n), np.full(n, -big), np.full(n, big), integer=False)
            rows.block(np.full(n, -inf), 0.0, (rho, 1.0), (switch, -big))
            rows.block(np.full(n, -inf), 0.0, (rho, -1.0), (switch, -big))
            groups.append(ids)
            cols.append(rho)
            vals.append(np.ones(n))
            model.resets.append(rho)
        else:
            model.resets.append(None)
        rows.sums(np.zeros(n), np.zeros(n), np.concatenate(groups), np.concatenate(cols),
                  np.concatenate(vals))
        # bounds of each leg's value: the arrival at its head viewpoint
        rows.block(np.zeros(len(vp)), inf, (fc[vp], 1.0), (link_cols[vp], -(low[i] + leg[vp])))
        rows.block(np.zeros(len(vp)), inf, (fc[vp], 1.0), (link_cols[vp], -lb[j]))
        cap_in = np.maximum(U - into[j], 0.0)
        if case == "cycles":
            # the arrival at a non-base j leaves rb_j; at a base, its landing
            rows.block(np.full(len(vp), -inf), 0.0, (fc[vp], 1.0), (link_cols[vp], -cap_in))
            extra = np.maximum(rb[j] - res.down[j], 0.0)
            rows.block(np.full(len(vp), -inf), 0.0, (fc[vp], 1.0),
                       (link_cols[vp], -np.maximum(U - rb[j], 0.0)), (beta[j], -extra))
            # into a base: the sortie lands there
            rows.block(np.full(len(vp), -inf), U + res.down[j], (fc[vp], 1.0),
                       (link_cols[vp], res.down[j]), (beta[j], res.down[j]))
            # out of a base: a fresh take-off (with the base's photo on one sortie)
            q = res.up[i] + leg[vp]
            terms = [(fc[vp], 1.0), (link_cols[vp], -q), (beta[i], -q)]
            if carry and res.name == "time":
                terms.append((model.captures[vp], -kap))
                rows.block(-q, inf, *terms)
            else:
                terms[1] = (link_cols[vp], -(q + kap))
                terms[2] = (beta[i], -(q + kap))
                rows.block(-(q + kap), inf, *terms)
            continue
        rows.block(np.full(len(vp), -inf), 0.0, (fc[vp], 1.0), (link_cols[vp], -cap_in))
        rows.block(np.zeros(len(first)), np.zeros(len(first)), (fc[first], 1.0),
                   (link_cols[first], -leg[first]))
        rows.block(np.full(len(last), -inf), 0.0, (fc[last], 1.0), (link_cols[last], -U))
        rows.block(np.zeros(len(last)), inf, (fc[last], 1.0),
                   (link_cols[last], -(lb[head[last]] + kap + leg[last])))
        if chunked:  # after a battery swap at i: a fresh take-off; landing at i first
            q = res.up[i] + leg[vp]
            rows.block(-q, inf, (fc[vp], 1.0), (link_cols[vp], -q), (r[i], -q))
            rows.sums(np.full(n, -inf), np.full(n, U), np.concatenate([tail[e_in], ids]),
                      np.concatenate([fc[e_in], r]),
                      np.concatenate([np.ones(len(e_in)), kap + res.down]))
        # The sorties' sum within the limit times their number (a valid aggregate).
        if res.name == "order":
            continue
        parts_c = [link_cols[vp], link_cols[first], link_cols[last], y]
        parts_v = [leg[vp], leg[first] - U, leg[last], np.full(n, kap)]
        if chunked:
            parts_c.append(r)
            parts_v.append(res.down + res.up - U)
        cols = np.concatenate(parts_c)
        rows.sums([-inf], [0.0], np.zeros(len(cols), int), cols, np.concatenate(parts_v))
    # Launch sites sharing a component: a tour returns to the site it left (labels).
    if case == "tours":
        shared = [b for b in range(len(fd.bases)) if (fd.base_comp == fd.base_comp[b]).sum() > 1]
        if shared:
            big = float(len(fd.bases) - 1)
            lab = _add_cols(h, np.zeros(n), np.zeros(n), np.full(n, big), integer=False)
            model.labels = lab
            comps = set(fd.base_comp[shared].tolist())
            e = np.flatnonzero(np.isin(kind, (1, 2)) & np.isin(src, shared))
            v = np.where(kind[e] == 1, tail[e], head[e])
            rows.block(np.full(len(e), -inf), src[e] + big, (lab[v], 1.0), (link_cols[e], big))
            rows.block(np.full(len(e), -inf), -src[e] + big, (lab[v], -1.0), (link_cols[e], big))
            e = vp[np.isin(data.comp[head[vp]], list(comps))]
            for sign in (1.0, -1.0):
                rows.block(np.full(len(e), -inf), big, (lab[tail[e]], sign),
                           (lab[head[e]], -sign), (link_cols[e], big))
    if case == "cycles" and fd.uavs > 1:  # a sortie returns to the base it left
        big = float(max(n - 1, 1))
        lab = _add_cols(h, np.zeros(n), np.zeros(n), np.full(n, big), integer=False)
        model.labels = lab
        for sign in (1.0, -1.0):
            rows.block(np.full(len(vp), -inf), big, (lab[tail[vp]], sign),
                       (lab[head[vp]], -sign), (link_cols[vp], big))
        rows.block(np.full(n, -inf), ids + big, (lab, 1.0), (beta, big))
        rows.block(np.full(n, -inf), -ids + big, (lab, -1.0), (beta, big))
    rows.flush(h)
    model.objective = np.array(h.getLp().col_cost_)
    model.base_rows = h.getNumRow()
    return model


def carry_cuts(source: Model, target: Model) -> int:
    """Add the cut rows of ``source`` (a skeleton) to ``target`` (its full model: the same
    first columns), and its columns fixed to zero; returns how many rows."""
    highspy = highspy_module()
    lp = source.h.getLp()
    m = lp.a_matrix_
    parts = (np.array(m.value_), np.array(m.index_), np.array(m.start_))
    if m.format_ == highspy.MatrixFormat.kRowwise:
        mat = sparse.csr_matrix(parts, shape=(lp.num_row_, lp.num_col_))
    else:
        mat = sparse.csc_matrix(parts, shape=(lp.num_row_, lp.num_col_)).tocsr()
    rows = np.arange(source.base_rows, lp.num_row_)
    upper = np.array(lp.col_upper_)
    _fix_zero(target.h, np.flatnonzero(upper <= 0.0))
    if not len(rows):
        return 0
    cut = mat[rows]
    cut.sort_indices()
    target.h.addRows(len(rows), np.array(lp.row_lower_)[rows], np.array(lp.row_upper_)[rows],
                     cut.nnz, cut.indptr[:-1].astype(np.int32), cut.indices.astype(np.int32),
                     cut.data.astype(float))
    for key, value in source.cuts.items():
        target.cuts[key] = target.cuts.get(key, 0) + value
    return len(rows)


def _fix_zero(h, cols) -> None:
    cols = np.asarray(cols, dtype=np.int32)
    if len(cols):
        h.changeColsBounds(len(cols), cols, np.zeros(len(cols)), np.zeros(len(cols)))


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


def _resource_bounds(res: Resource, fd: FleetData, chunked: bool):
    """Valid bounds per viewpoint ``j`` for every sortie that visits it: ``lb_j`` the least
    value on arrival at ``j``, ``rb_j`` the least from arrival (its own stop included) to the
    landing — shortest paths over the legs, so they hold though flight times along
    shortest-length paths need not obey the triangle inequality."""
    kap, case = res.stop, fd.case
    comp = fd.cover.comp
    same = comp[:, None] == comp[None, :]
    np.fill_diagonal(same, False)
    w = np.where(same, res.arc, np.inf)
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
    return _shortest(init, w + kap), _shortest(final, (w + kap).T)


def _beyond(U: float) -> float:
    """What is clearly beyond the limit ``U``, rounding aside."""
    return U + 1e-9 * max(1.0, U)


def _visitable(res: Resource, fd: FleetData, lb: np.ndarray, rb: np.ndarray) -> np.ndarray:
    """The viewpoints some sortie within ``res``'s limit can visit (from its bounds)."""
    ok = lb + rb <= _beyond(res.limit)
    if fd.case == "cycles":  # as a base: take off there, the photo, then on or land
        ok |= res.up + np.minimum(rb, res.stop + res.down) <= _beyond(res.limit)
    return ok


def visitable_viewpoints(fd: FleetData) -> np.ndarray:
    """``(n,)`` bool: the viewpoints that some sortie within every limit can visit."""
    chunked = fd.case == "paths" and fd.sorties > 1
    ok = np.ones(fd.n, bool)
    for res in fd.resources:
        ok &= _visitable(res, fd, *_resource_bounds(res, fd, chunked))
    return ok


def _first_legs(res: Resource, fd: FleetData, src: np.ndarray, j: np.ndarray,
                U: float) -> np.ndarray:
    """The arrival value at the first stop ``j`` of a sortie that takes off at source
    ``src``: the take-off and the first leg (a launch site), or the take-off at ``j``."""
    if fd.launch:
        return res.base_up[src] + _infinite_to(res.start[src, j], 2 * U + 1)
    return res.up[j]


def _fleet_coverage(model: FleetModel, data: CoverData, weights) -> None:
    """Coverage rows (pair variables shared); with ``weights`` each row may go unseen, its
    ``s_p`` column saying whether it is seen."""
    highspy = highspy_module()
    inf = highspy.kHighsInf
    h, y = model.h, model.y
    pair_col: dict = {}
    rows = _Rows()
    if weights is not None:
        model.seen = _add_cols(h, np.zeros(len(data.normal)), np.zeros(len(data.normal)),
                               np.ones(len(data.normal)), integer=False)
    for p, (normal, pairs) in enumerate(zip(data.normal, data.pairs, strict=True)):
        cols = [int(y[k]) for k in normal]
        for a, b in pairs:
            if (a, b) not in pair_col:
                w = int(_add_cols(h, [0.0], [0.0], [1.0], integer=False)[0])
                rows.block([-inf], 0.0, (w, 1.0), (y[a], -1.0))
                rows.block([-inf], 0.0, (w, 1.0), (y[b], -1.0))
                pair_col[(a, b)] = w
                model.pairs.append((w, a, b))
            cols.append(pair_col[(a, b)])
        if weights is None:
            rows.sums([1.0], [inf], np.zeros(len(cols), int), cols, 1.0)
        else:
            rows.sums([0.0], [inf], np.zeros(len(cols) + 1, int), cols + [model.seen[p]],
                      [1.0] * len(cols) + [-1.0])
    rows.flush(h)


# --------------------------------------------------------------------------------------------
# Fleet solutions: from variable values to sorties, and back.


def _base_of_uav(fd: FleetData) -> dict[int, int]:
    return {u: b for b, group in enumerate(fd.base_uavs) for u in group}


def fleet_sorties(model: FleetModel, values: np.ndarray) -> list[list[list[int]]]:
    """Each UAV's sorties (model indices) in an integer solution.

    Raises
    ------
    ValueError
        If the chosen links do not make sorties (a subtour, a stop entered twice): the
        model excludes both, so only a numerical accident could.
    """
    fd, n = model.fd, model.n
    chosen = np.flatnonzero(values[model.link_cols] > 0.5)
    out: dict[int, list[int]] = {}
    for e in chosen:
        out.setdefault(int(model.links[e, 0]), []).append(int(e))
    sink = n + model.starts

    def walk(e: int, home: int | None) -> list[int]:
        stops = []
        while True:
            node = int(model.links[e, 1])
            if node == sink or node == home:
                return stops
            if node in stops or len(stops) > n:
                raise ValueError("the chosen links revisit a viewpoint")
            stops.append(node)
            nxt = out.get(node, [])
            if len(nxt) != 1:
                raise ValueError(f"viewpoint {node} has {len(nxt)} successors")
            e = nxt[0]

    plans: list[list[list[int]]] = [[] for _ in range(fd.uavs)]
    if fd.case == "cycles":
        bases = np.flatnonzero(values[model.based] > 0.5).tolist()
        loops = values[model.loops] > 0.5
        for u, v in enumerate(bases):
            tours = [walk(e, v) for e in out.get(v, []) if model.kind[e] == 0]
            carried = [model.captures is not None and values[model.captures[e]] > 0.5
                       for e in out.get(v, []) if model.kind[e] == 0]
            if loops[v]:
                tours, carried = [[]] + tours, [True] + carried
            k = int(np.argmax(carried)) if any(carried) else 0
            tours.insert(0, tours.pop(k))
            plans[u] = [[v] + tours[0]] + tours[1:]
        return plans
    for s in range(model.starts):
        pieces = [walk(e, None) for e in out.get(n + s, [])]
        uavs = fd.base_uavs[s] if fd.launch else list(range(fd.uavs))
        if fd.case == "tours":  # pooled: round robin over the site's UAVs
            for k, tour in enumerate(pieces):
                plans[uavs[k % len(uavs)]].append(tour)
            continue
        ends = values[model.bounds] > 0.5 if model.bounds is not None else np.zeros(n, bool)
        for k, path in enumerate(pieces):
            sorties, current = [], []
            for stop in path:
                current.append(stop)
                if ends[stop]:
                    sorties.append(current)
                    current = []
            if current:
                sorties.append(current)
            plans[uavs[k]] = sorties
    return plans


def fleet_values(model: FleetModel, plans: list[list[list[int]]]) -> np.ndarray | None:
    """Column values of a plan (per UAV its sorties, model indices), for a MIP start and for
    checking a plan against the model; ``None`` if the model cannot express it (a stop
    visited twice, a UAV's later sortie through its base in ``cycles``, a link excluded)."""
    fd, n = model.fd, model.n
    h = model.h
    values = np.zeros(h.getNumCol())
    sink = n + model.starts
    first_col = int(model.link_cols[0])
    col = {(int(a), int(b), int(s)): int(c) - first_col for (a, b), s, c in
           zip(model.links, model.src, model.link_cols, strict=True)}
    visited: set[int] = set()
    owner = _base_of_uav(fd)
    sorties = []  # (links in order, fresh value per resource of the first)

    def link(a, b, s=-1):
        return col[(a, b, s)]

    def fresh(e, at=None, photo=False):
        """Per resource, the value on arrival over link ``e``: a source link's own, or a
        take-off at viewpoint ``at`` and the leg (and the base's photo)."""
        out = []
        for res, leg in zip(fd.resources, model.legs, strict=True):
            out.append(leg[e] if at is None else
                       res.up[at] + leg[e] + (res.stop if photo else 0.0))
        return out

    try:
        for u, uav in enumerate(plans):
            uav = [[int(k) for k in s] for s in uav if len(s)]
            if not uav:
                continue
            stops_all = [k for s in uav for k in s]
            if len(set(stops_all)) != len(stops_all) or visited & set(stops_all):
                return None
            visited |= set(stops_all)
            values[model.y[stops_all]] = 1.0
            if fd.case == "tours":
                b = owner[u]
                for stops in uav:
                    chain = [link(n + b, stops[0], b)] + \
                        [link(i, j) for i, j in zip(stops[:-1], stops[1:], strict=True)] + \
                        [link(stops[-1], sink, b)]
                    sorties.append((chain, fresh(chain[0])))
                    if model.labels is not None:
                        values[model.labels[stops]] = b
            elif fd.case == "paths":
                path = stops_all
                s = owner[u] if fd.launch else 0
                if len(uav) > 1 and model.bounds is None:
                    return None
                ends = [sum(len(x) for x in uav[:k + 1]) - 1 for k in range(len(uav) - 1)]
                chain, start = [link(n + s, path[0], s)], None
                for k in range(1, len(path) + 1):
                    if k - 1 in ends or k == len(path):
                        if k == len(path):
                            chain.append(link(path[-1], sink))
                        sorties.append((chain, fresh(chain[0]) if start is None
                                        else fresh(chain[0], at=start)))
                        if k == len(path):
                            break
                        start = path[k - 1]
                        chain = []
                    chain.append(link(path[k - 1], path[k]))
                if model.bounds is not None:
                    values[model.bounds[[path[k] for k in ends]]] = 1.0
                    for k, stops in enumerate(uav):
                        values[model.index[stops]] = k + 1
            else:
                v = uav[0][0]
                if any(v in x for x in uav[1:]):
                    return None
                tours = [uav[0][1:]] + uav[1:]
                values[model.based[v]] = 1.0
                if any(tours):
                    values[model.link_cols[link(n, v, 0)]] = 1.0
                if model.labels is not None:
                    values[model.labels[stops_all]] = v
                for k, stops in enumerate(tours):
                    if not stops:
                        if k:
                            return None
                        values[model.loops[v]] = 1.0
                        continue
                    chain = [link(v, stops[0])] + \
                        [link(i, j) for i, j in zip(stops[:-1], stops[1:], strict=True)] + \
                        [link(stops[-1], v)]
                    if k == 0 and model.captures is not None:
                        values[model.captures[chain[0]]] = 1.0
                    sorties.append((chain[:-1] + [chain[-1]],
                                    fresh(chain[0], at=v, photo=k == 0)))
    except KeyError:
        return None
    for chain, start in sorties:
        values[model.link_cols[chain]] = 1.0
        for r, res in enumerate(fd.resources):
            flow, leg = model.flows[r], model.legs[r]
            value = start[r]
            values[flow[chain[0]]] = value
            for e in chain[1:]:
                value += res.stop + leg[e]
                values[flow[e]] = value
    # rho_i from the conservation rows: out - in - (stop + leg) x over the links out + rho = 0
    links, x = model.links, values[model.link_cols]
    for r, res in enumerate(fd.resources):
        rho = model.resets[r]
        if rho is None:
            continue
        flow = model.flows[r]
        has = flow >= 0
        f = np.where(has, values[np.maximum(flow, 0)], 0.0)
        net = np.zeros(n + model.starts + 1)
        np.add.at(net, links[has, 0], f[has] - (res.stop + model.legs[r][has]) * x[has])
        np.add.at(net, links[has, 1], -f[has])
        values[rho] = -net[:n]
    if model.bounds is not None:
        sigma = values[model.index]
        values[model.index] = np.maximum(sigma, 1.0)
    for w, a, b in model.pairs:
        values[w] = min(values[model.y[a]], values[model.y[b]])
    if model.seen is not None:
        yv = values[model.y]
        pair = {(a, b): values[w] for w, a, b in model.pairs}
        for p, (normal, pairs) in enumerate(zip(fd.cover.normal, fd.cover.pairs, strict=True)):
            values[model.seen[p]] = min(1.0, yv[normal].sum() + sum(pair[q] for q in pairs))
    return values


def feasible_values(h, values: np.ndarray, tol: float = 1e-7) -> bool:
    """Whether column values keep every bound and row of the HiGHS model (and integrality)."""
    lp = h.getLp()
    lo, hi = np.array(lp.col_lower_), np.array(lp.col_upper_)
    if len(values) != len(lo) or (values < lo - tol).any() or (values > hi + tol).any():
        return False
    integer = np.array([int(t) for t in lp.integrality_]) if len(lp.integrality_) else None
    if integer is not None and integer.size:
        ints = integer == 1
        if (np.abs(values[ints] - np.round(values[ints])) > tol).any():
            return False
    m = lp.a_matrix_
    highspy = highspy_module()
    parts = (np.array(m.value_), np.array(m.index_), np.array(m.start_))
    if m.format_ == highspy.MatrixFormat.kRowwise:
        mat = sparse.csr_matrix(parts, shape=(lp.num_row_, lp.num_col_))
    else:
        mat = sparse.csc_matrix(parts, shape=(lp.num_row_, lp.num_col_))
    act = mat @ values
    rlo, rhi = np.array(lp.row_lower_), np.array(lp.row_upper_)
    scale = tol * np.maximum(1.0, np.abs(act))
    return bool(((act >= rlo - scale) & (act <= rhi + scale)).all())


# --------------------------------------------------------------------------------------------
# The solver.


class MILPSolver:
    """Exact covering paths with HiGHS: root cut loop, MILP, subtour re-solves."""

    name = "milp"
    description = ("exact: HiGHS MILP with subtour and covering cuts (root cut loop, re-solves "
                   "until no subtour); proven lower bound and gap")
    capabilities = Capabilities(cones=True, starts=True, exact=True, launch=True, returns=True,
                                endurance=True, sorties=True)
    #: The kernels of alns, whose plan is one of the first incumbents (compiled before the clock).
    kernels = (KERNELS,)
    parameters = (
        Param("cut_rounds", int, 1000, "at most this many rounds of the root cut loop", 0),
        Param("max_viewpoints", int, 400, "refuse models with more viewpoints than this", 1),
        Param("mip_rel_gap", float, 1e-7, "relative gap at which HiGHS stops", 0.0, 1.0),
    )

    def available(self) -> bool:
        return importable("highspy")

    def solve(self, problem, uavs, params, seed, time_limit):
        return _MILPRun(problem, uavs, params, seed, time_limit).run()


class _MILPRun:
    """One solve.  The time limit bounds all of it (:mod:`tcover.deadline`): the reductions,
    ``pdv`` (the fallback plan, run first), the distance matrix, the other heuristics, the root
    cut loop and the MILP; each HiGHS call runs in a worker thread (:func:`wait_for`) with its
    ``time_limit`` set to what remains and an interrupt callback that stops it when the
    deadline expires.  Cut before a covering plan exists, the run returns ``pdv``'s plan so far
    (status ``time_limit``, no bound); never ``infeasible`` for want of time."""

    def __init__(self, problem, uavs, params, seed, time_limit):
        self.problem, self.uavs, self.params, self.seed = problem, uavs, params, seed
        self.start = time.perf_counter()
        self.clock = deadline.current().within(time_limit)
        self.stats: dict = {"optimal_on": BOUND_SCOPE}
        self._stop_highs = False
        self._lp_seconds = 0.0  # the longest LP solve of the root cut loop

    def _left(self) -> float:
        return self.clock.remaining()

    def _limit_highs(self, h) -> None:
        """Set HiGHS's ``time_limit`` to what the deadline leaves.  HiGHS measures the limit on
        its run clock, which adds up over every ``run()`` of one ``Highs`` (highspy 1.16): a
        limit of the time left alone stops a re-solve as soon as the earlier solves have taken
        that long, however much time the deadline still has (the root cut loop then ended
        early, at a round that depended on the machine's speed).  So the limit is the run
        clock so far plus the time left."""
        h.setOptionValue("time_limit", float(min(h.getRunTime() + self._left(), 1e7)))

    def run(self) -> SolverResult:
        with deadline.active(self.clock):
            return self._run()

    def _stopped(self, fallback: list[list[int]] | None, where: str) -> SolverResult:
        """The result when the deadline struck before a covering plan of the model's own: the
        fallback routes (candidate indices) or nothing."""
        self.stats.update(stopped_in=where, seconds=time.perf_counter() - self.start)
        routes = fallback if fallback is not None else [[] for _ in range(self.uavs)]
        return SolverResult([list(r) for r in routes], "time_limit", None, self.stats)

    def _count(self, data: CoverData) -> CoverData:
        self.stats.update(viewpoints=data.n, targets=len(data.normal),
                          dropped_viewpoints=data.dropped_viewpoints,
                          dropped_targets=data.dropped_targets, fixed_viewpoints=len(data.fixed))
        return data

    def _highs_run(self, h) -> None:
        """``h.run()`` in a worker thread; stopped through the interrupt callbacks once the
        deadline expires."""
        if not getattr(h, "_tcover_interrupts", False):
            def interrupt(event):
                if self._stop_highs:
                    event.interrupt()

            for callbacks in (h.cbSimplexInterrupt, h.cbIpmInterrupt, h.cbMipInterrupt):
                callbacks.subscribe(interrupt)
            h._tcover_interrupts = True
        self._stop_highs = False

        def stop():
            self._stop_highs = True

        wait_for(h.run, stop, self.clock)
        if self._stop_highs:
            self.stats["stopped_in"] = "highs"

    def _run(self) -> SolverResult:
        highspy = highspy_module()
        problem, uavs = self.problem, self.uavs
        views = cover_views(problem, uavs)
        n = int(views[3].sum())
        if n > self.params["max_viewpoints"]:  # refused before any work
            raise InputError("--solver", f"milp: {n} viewpoints is more than max_viewpoints="
                             f"{self.params['max_viewpoints']} (use a coarser candidates stride "
                             "or raise the parameter)")
        if not len(views[0]):
            self._count(reduce_views(problem, *views))
            return SolverResult([[] for _ in range(uavs)], "optimal", 0.0, self.stats)
        fleet = problem.instance.fleet
        if fleet is not None and (fleet.limited or fleet.return_to_launch):
            return self._run_fleet(views)
        # pdv first: its plan (whole or cut short) is the answer if nothing better comes in time.
        pdv = PDVSolver().solve(problem, uavs, {"alpha": 0.7, "beta": 0.22}, self.seed, None)
        if self.clock.expired():
            return self._stopped(pdv.routes, "pdv")
        try:
            data = self._count(reduce_views(problem, *views))
        except DeadlineExpired:
            return self._stopped(pdv.routes, "reductions")
        start_rows = start_comps = None
        self.clock.note(f"milp: distance rows of {data.n} viewpoints")
        try:
            add_distances(problem, data)
            if problem.start_nodes is not None:
                start_rows = problem.distances.site_rows(problem.start_nodes)[:, data.cand]
                start_comps = np.array([problem.graph.component_of(s)
                                        for s in problem.start_nodes])
        except DeadlineExpired:
            return self._stopped(pdv.routes, "distances")
        incumbent, best_len, source = None, np.inf, None
        for name, routes in self._heuristic_routes(data, pdv):
            length = self._routes_length(routes, data, start_rows)
            if length < best_len - 1e-9:
                incumbent, best_len, source = routes, length, name
        if incumbent is None:  # only when the deadline cut pdv: the others need more time
            return self._stopped(pdv.routes, "heuristics")
        if self.clock.expired():  # the best heuristic plan, without a bound
            self.stats["first_incumbent"] = {"solver": source, "length": best_len}
            return self._stopped([[int(data.cand[k]) for k in r] for r in incumbent],
                                 "heuristics")
        model = build_model(data, uavs, start_rows, start_comps)
        h = model.h
        self.stats.update(columns=h.getNumCol(), rows=h.getNumRow())
        self.stats["first_incumbent"] = {"solver": source, "length": best_len}
        self.clock.note("milp: root cut loop (HiGHS LP)")
        lower = self._root_cut_loop(model, data, best_len)
        self.stats["root_bound"] = lower
        # No MIP presolve: on dense cut rows it takes long and does not check the time limit
        # (measured: 22 s past a 4 s limit), and without it the solves here were as fast.
        h.setOptionValue("presolve", "off")
        h.setOptionValue("mip_rel_gap", float(self.params["mip_rel_gap"]))
        h.setOptionValue("mip_abs_gap", 1e-6)
        h.setOptionValue("random_seed", int(self.seed) % 2**31)
        solves, proven, infeasible = 0, False, False
        # The MILP starts by solving the root LP again: with less time left than that took, it
        # could only overrun the limit, and the root bound stands.
        if not self.clock.expired() and self._left() < self._lp_seconds:
            self.stats.update(mip_skipped="less time left than one LP solve",
                              stopped_in="root cut loop")
        elif not self.clock.expired():
            self.clock.note("milp: HiGHS MILP")
        while not self.clock.expired() and "mip_skipped" not in self.stats:
            self._limit_highs(h)
            h.setSolution(_solution(values_of(model, incumbent, h.getNumCol())))
            self._highs_run(h)
            solves += 1
            status = h.getModelStatus()
            info = h.getInfo()
            if info.mip_dual_bound > -np.inf:
                lower = max(lower, float(info.mip_dual_bound))
            feasible = info.primal_solution_status == highspy.SolutionStatus.kSolutionStatusFeasible
            if not feasible:
                infeasible = status == highspy.HighsModelStatus.kInfeasible
                break
            values = np.array(h.getSolution().col_value)
            lost = cycles_without_ends(model, values)
            candidate = routes_of(model, data, values, uavs)
            length = self._routes_length(candidate, data, start_rows)
            if length < best_len - 1e-9:
                incumbent, best_len = candidate, length
            if not lost:
                proven = status == highspy.HighsModelStatus.kOptimal
                break
            for group in lost:
                inside = np.zeros(model.n, bool)
                inside[group] = True
                _add_cut(model, inside, int(group[0]))
        self.stats.update(mip_solves=solves, cuts=dict(model.cuts),
                          seconds=time.perf_counter() - self.start)
        if infeasible and not proven:
            self.stats["highs_status"] = "infeasible"
        routes = [[int(data.cand[k]) for k in r] for r in incumbent]
        # The bound is HiGHS's (or the root LP's): optimal means within mip_rel_gap of it.
        bound = min(lower, best_len) if (lower > 0 or proven) else None
        return SolverResult(routes, "optimal" if proven else "time_limit", bound, self.stats)

    # ----------------------------------------------------------------------------------------
    # Fleet instances (the fleet model, module docstring)

    def _fleet_plans(self) -> list[tuple[str, list[list[list[int]]]]]:
        """Plans of the heuristics that support this instance's fleet (``pdv`` first; each
        within the run's deadline), each checked against the limits as the library flies it:
        the fallback, and candidates for the first incumbent."""
        needs = [c for c, _ in needed_capabilities(self.problem.instance)]
        plans, errors = [], {}
        for solver, wanted in ((PDVSolver(), {"alpha": 0.7, "beta": 0.22}),
                               (DecoupledASolver(), {"solutions": 50, "max_seconds": 2.0}),
                               (DecoupledBSolver(), {})):
            if self.clock.expired():
                break
            if not solver.available() or not all(getattr(solver.capabilities, c, False)
                                                  for c in needs):
                continue
            name, params = solver.name, resolve_params(solver, wanted)
            try:
                result = solver.solve(self.problem, self.uavs, params, self.seed,
                                      self.clock.seconds())
            except DeadlineExpired:
                break
            except Exception as error:  # a heuristic's bug must not sink the exact solver
                errors[name] = f"{type(error).__name__}: {error}"
                continue
            sorties = result.sorties if result.sorties is not None else \
                [[r] if len(r) else [] for r in result.routes]
            if len(sorties) == self.uavs and self._within_limits(sorties) is not None:
                plans.append((name, [[[int(k) for k in s] for s in u if len(s)]
                                     for u in sorties]))
        if errors:
            self.stats["heuristic_errors"] = errors
        return plans

    def _within_limits(self, sorties) -> float | None:
        """The total length of a plan (candidate indices) as :mod:`tcover.model.missions` flies it,
        or ``None`` if a sortie breaks a limit or the count of sorties."""
        problem = self.problem
        fleet, starts = problem.instance.fleet, problem.start_nodes
        total = 0.0
        for u, uav in enumerate(sorties):
            uav = [s for s in uav if len(s)]
            if len(uav) > fleet.sorties:
                return None
            plan = mission_plan(problem, uav, None if starts is None else int(starts[u]))
            for sortie in plan.sorties:
                for limit, value in ((fleet.endurance, sortie.flight_time_s),
                                     (fleet.max_length, sortie.length)):
                    if limit is not None and value > limit * (1 + ROUNDING) + ROUNDING:
                        return None
            total += plan.length
        return total

    def _seen(self, sorties) -> int:
        coverage = self.problem.coverage_for(self.uavs)
        visited = np.array(sorted({int(k) for u in sorties for s in u for k in s}),
                           dtype=np.int64)
        return int((coverable_by(self.problem.visibility, self.problem.candidates, visited)
                    & coverage.coverable).sum())

    def _fleet_stopped(self, plans, where: str) -> SolverResult:
        """The best heuristic plan (most seen, then shortest), or nothing, status
        ``time_limit``: the deadline struck before the model had a plan of its own."""
        self.stats.update(stopped_in=where, seconds=time.perf_counter() - self.start)
        best = self._best_plan(plans)
        if best is None:
            return SolverResult.of_sorties([[] for _ in range(self.uavs)], "time_limit",
                                           statistics=self.stats)
        self.stats["fallback"] = best[0]
        return SolverResult.of_sorties(best[1], "time_limit", statistics=self.stats)

    def _best_plan(self, plans):
        scored = [(-self._seen(p), self._within_limits(p), k) for k, (_, p) in enumerate(plans)]
        if not scored:
            return None
        return plans[min(scored)[2]]

    def _to_model(self, data: CoverData, plan) -> list | None:
        index = {int(c): k for k, c in enumerate(data.cand)}
        if any(int(k) not in index for u in plan for s in u for k in s):
            return None
        return [[[index[int(k)] for k in s] for s in u] for u in plan]

    def _to_candidates(self, data: CoverData, plan) -> list:
        return [[[int(data.cand[k]) for k in s] for s in u] for u in plan]

    def _fleet_solve(self, model: FleetModel, incumbent: np.ndarray | None, stage: str):
        """One HiGHS MILP solve of a fleet model from ``incumbent``; returns ``(status, values
        or None)``."""
        h = model.h
        self._limit_highs(h)
        if incumbent is not None:
            h.setSolution(_solution(incumbent))
        self.clock.note(f"milp: HiGHS MILP ({stage})")
        self._highs_run(h)
        self.stats["mip_solves"] = self.stats.get("mip_solves", 0) + 1
        info = h.getInfo()
        highspy = highspy_module()
        feasible = info.primal_solution_status == highspy.SolutionStatus.kSolutionStatusFeasible
        values = np.array(h.getSolution().col_value) if feasible else None
        return h.getModelStatus(), values

    def _fleet_options(self, h) -> None:
        h.setOptionValue("presolve", "off")
        h.setOptionValue("mip_rel_gap", float(self.params["mip_rel_gap"]))
        h.setOptionValue("mip_abs_gap", 1e-6)
        h.setOptionValue("random_seed", int(self.seed) % 2**31)
        h.setOptionValue("mip_feasibility_tolerance", FLEET_TOLERANCE)
        h.setOptionValue("primal_feasibility_tolerance", FLEET_TOLERANCE)

    def _run_fleet(self, views) -> SolverResult:
        """A fleet instance with a limit or returns: the fleet model, and when the limits
        keep it from seeing all of ``S_c``, the partial model (most seen, then shortest).
        The limits are the fleet's own; should the optimum of the model break one as the
        library flies it (rounding at the limit), the model is solved again with the limits
        less :data:`LIMIT_SLACK_REL` and :data:`LIMIT_SLACK_ABS`."""
        problem, uavs = self.problem, self.uavs
        plans = self._fleet_plans()
        if self.clock.expired():
            return self._fleet_stopped(plans, "heuristics")
        try:
            data = self._count(reduce_views(problem, *views))
            self.clock.note(f"milp: distance rows of {data.n} viewpoints")
            add_distances(problem, data)
            exact = fleet_data(problem, data, uavs)
        except DeadlineExpired:
            return self._fleet_stopped(plans, "distances")
        outcome = self._fleet_slack(data, exact, plans, problem.coverage_for(uavs).n_coverable)
        if outcome != "infeasible":
            return outcome
        self.stats["full_coverage"] = "infeasible within the fleet's limits"
        # Most often the limits only keep some viewpoints out of every sortie: then the plans
        # that see most see exactly what the others see, and the same model finds the
        # shortest of them.
        try:
            reach = self._reachable_views(views, data, exact)
        except DeadlineExpired:
            return self._fleet_stopped(plans, "distances")
        if reach is not None:
            rdata, count = reach
            record = {"coverage_proven": True, "targets_seen": count, "length_proven": False,
                      "model": "the targets some sortie can see"}
            self.stats["partial"] = record
            if not rdata.n or not rdata.normal:
                record["length_proven"] = True
                return SolverResult.of_sorties([[] for _ in range(uavs)], "partial",
                                               statistics=self.stats)
            outcome = self._fleet_slack(rdata, fleet_data(problem, rdata, uavs), plans, count,
                                        record)
            if outcome != "infeasible":
                return outcome
            del self.stats["partial"]
        return self._run_partial(views, plans)

    def _fleet_slack(self, data: CoverData, exact: FleetData, plans, need: int,
                     record: dict | None = None):
        """:meth:`_fleet_exact` with the fleet's limits, then, should its optimum break one
        as flown, with the limits less the slack."""
        for slack in (False, True):
            fd = exact if not slack else fleet_data(self.problem, data, self.uavs, slack=True)
            outcome = self._fleet_exact(fd, data, plans, slack, need, record)
            if outcome != "retry":
                return outcome
            self.stats["limit_slack"] = [LIMIT_SLACK_REL, LIMIT_SLACK_ABS]
        return self._fleet_stopped(plans, "checking")

    def _reachable_views(self, views, data: CoverData, fd: FleetData):
        """The covering data of the targets that viewpoints some sortie can visit see, and
        how many targets of ``S_c`` they are; ``None`` if that is all of them."""
        problem = self.problem
        targets, normal, partial, keep = views
        ok = np.zeros(problem.candidates.count, bool)
        ok[data.cand[visitable_viewpoints(fd)]] = True
        seen = coverable_by(problem.visibility, problem.candidates, np.flatnonzero(ok))
        chosen = seen[targets]
        if chosen.all():
            return None
        normal = normal[:, chosen] & ok[:, None]
        partial = partial[:, chosen] & ok[:, None]
        keep = normal.any(axis=1) | partial.any(axis=1)
        rdata = reduce_views(problem, targets[chosen], normal, partial, keep)
        add_distances(problem, rdata)
        return rdata, int(chosen.sum())

    def _fleet_exact(self, fd: FleetData, data: CoverData, plans, slack: bool, need: int,
                     record: dict | None = None):
        """Solve the fleet model: a result, or ``"infeasible"`` (no plan within the limits
        sees all of its targets), or ``"retry"`` (its optimum broke a limit as flown).  A plan
        must see ``need`` targets of ``S_c`` to be an incumbent; with ``record`` the model
        is that of the targets some sortie can see, and its optimum is ``partial``."""
        highspy = highspy_module()
        model = build_fleet_model(fd)
        h = model.h
        if model.hopeless:  # a target's only viewpoint is beyond every sortie
            return "infeasible"
        self.stats["fleet_model"] = {"case": fd.case, "limits": [r.name for r in fd.resources],
                                     "sorties_per_uav": fd.sorties}
        self.stats.update(columns=h.getNumCol(), rows=h.getNumRow())
        incumbent, best_len, source = None, np.inf, None
        for name, plan in plans:
            if self._seen(plan) < need:
                continue
            mine = self._to_model(data, plan)
            values = None if mine is None else fleet_values(model, mine)
            if values is not None and feasible_values(h, values):
                length = float(model.objective @ values)
                if length < best_len - 1e-9:
                    incumbent, best_len, source = values, length, name
        if source is not None:
            self.stats["first_incumbent"] = {"solver": source, "length": best_len}
        if self.clock.expired():
            return self._fleet_stopped(plans, "model")
        # The cut loop on the routing skeleton first (its LP re-solves fast), then on the
        # full model with the skeleton's cuts.
        self.clock.note("milp: root cut loop (HiGHS LP, routing skeleton)")
        skeleton = build_fleet_model(fd, skeleton=True)
        lower = self._root_cut_loop(skeleton, data, best_len)
        self.stats["skeleton"] = {"bound": lower, "rounds": self.stats.get("cut_rounds"),
                                  "stopped_by": self.stats.get("root_stopped_by"),
                                  "cuts": carry_cuts(skeleton, model)}
        del skeleton
        if not self.clock.expired():
            self.clock.note("milp: root cut loop (HiGHS LP, fleet model)")
            lower = max(lower, self._root_cut_loop(model, data, best_len))
        self.stats["root_bound"] = lower
        self._fleet_options(h)
        status, values = None, None
        if not self.clock.expired():
            status, values = self._fleet_solve(model, incumbent, "fleet")
            info = h.getInfo()
            if info.mip_dual_bound > -np.inf:
                lower = max(lower, float(info.mip_dual_bound))
        if status == highspy.HighsModelStatus.kInfeasible:
            return "infeasible"
        proven = status == highspy.HighsModelStatus.kOptimal
        best = None
        if values is not None:
            try:
                best = self._to_candidates(data, fleet_sorties(model, values))
            except ValueError as error:
                self.stats["rejected"] = str(error)
            if best is not None and self._within_limits(best) is None:
                self.stats["rejected"] = "the MILP's plan broke a limit as flown"
                best = None
                if proven and not slack:
                    return "retry"
            proven = proven and best is not None
        if best is None and incumbent is not None:
            best = self._to_candidates(data, fleet_sorties(model, incumbent))
        self.stats["seconds"] = time.perf_counter() - self.start
        if best is None:
            return self._fleet_stopped(plans, self.stats.get("stopped_in", "highs"))
        length = self._within_limits(best)
        bound = min(lower, length) if (lower > 0 or proven) else None
        if record is not None:  # the shortest of the plans that see most: no bound claimed
            record["length_proven"] = proven
            if bound is not None:
                record["length_bound"] = bound
            return SolverResult.of_sorties(best, "partial" if proven else "time_limit",
                                           statistics=self.stats)
        return SolverResult.of_sorties(best, "optimal" if proven else "time_limit",
                                       lower_bound=bound, statistics=self.stats)

    def _run_partial(self, views, plans) -> SolverResult:
        """The limits keep every plan from seeing all of ``S_c`` (the fleet model is
        infeasible): first the most targets any plan within the limits sees, then the
        shortest plan that sees that many.  Status ``partial`` when both are proven,
        ``time_limit`` otherwise; no lower bound either way (the length bound at that coverage
        is in the statistics as ``partial.length_bound``)."""
        problem, uavs = self.problem, self.uavs
        try:
            data, weights = partial_views(problem, *views)
            add_distances(problem, data)
            exact = fleet_data(problem, data, uavs)
        except DeadlineExpired:
            return self._fleet_stopped(plans, "partial model")
        for slack in (False, True):
            fd = exact if not slack else fleet_data(problem, data, uavs, slack=True)
            fd.weights = weights
            outcome = self._partial_exact(fd, data, plans, slack)
            if outcome != "retry":
                return outcome
            self.stats["limit_slack"] = [LIMIT_SLACK_REL, LIMIT_SLACK_ABS]
        return self._fleet_stopped(plans, "checking")

    def _partial_exact(self, fd: FleetData, data: CoverData, plans, slack: bool):
        highspy = highspy_module()
        model = build_fleet_model(fd, partial=True)
        h = model.h
        self._fleet_options(h)
        ncol = h.getNumCol()
        weights = fd.weights
        seen_cost = np.zeros(ncol)
        seen_cost[model.seen] = -weights
        all_cols = np.arange(ncol, dtype=np.int32)
        h.changeColsCost(ncol, all_cols, seen_cost)
        h.setOptionValue("mip_abs_gap", 0.5)  # the count is an integer
        start, best_seen = None, -1.0
        for _, plan in plans:
            mine = self._to_model(data, plan)
            values = None if mine is None else fleet_values(model, mine)
            if values is not None and feasible_values(h, values):
                seen = float(-seen_cost @ values)
                if seen > best_seen:
                    start, best_seen = values, seen
        record = {"coverage_proven": False, "length_proven": False}
        self.stats["partial"] = record
        status, values = None, None
        if not self.clock.expired():
            status, values = self._fleet_solve(model, start, "most seen")
        if values is None:
            values = start
        if values is None:
            return self._fleet_stopped(plans, self.stats.get("stopped_in", "partial model"))
        most = int(round(float(-seen_cost @ values)))
        record["coverage_proven"] = status == highspy.HighsModelStatus.kOptimal
        record["targets_seen"] = most
        final = values
        if record["coverage_proven"] and not self.clock.expired():
            _add_row(h, most - 0.5, highspy.kHighsInf, model.seen, weights)
            h.changeColsCost(ncol, all_cols, model.objective)
            h.setOptionValue("mip_abs_gap", 1e-6)
            status, shorter = self._fleet_solve(model, values, "shortest at that coverage")
            if shorter is not None:
                final = shorter
            record["length_proven"] = status == highspy.HighsModelStatus.kOptimal
            bound = h.getInfo().mip_dual_bound
            if np.isfinite(bound):
                record["length_bound"] = float(bound)
        try:
            best = self._to_candidates(data, fleet_sorties(model, final))
        except ValueError as error:
            self.stats["rejected"] = str(error)
            return self._fleet_stopped(plans, "decoding")
        length = self._within_limits(best)
        if length is None:
            self.stats["rejected"] = "the MILP's plan broke a limit as flown"
            return "retry" if not slack else self._fleet_stopped(plans, "checking")
        self.stats["seconds"] = time.perf_counter() - self.start
        proven = record["coverage_proven"] and record["length_proven"]
        if "length_bound" in record:
            record["length_bound"] = min(record["length_bound"], length)
        return SolverResult.of_sorties(best, "partial" if proven else "time_limit",
                                       statistics=self.stats)

    def _heuristic_routes(self, data: CoverData, pdv: SolverResult):
        """The covering plans of ``pdv`` (run before, with the run's deadline: it is the
        fallback), then ``decoupled-b``, a short ``decoupled-a`` and ``alns`` at its default
        budget but one start (one search: the other starts would take a share of the limit
        the proof needs) while time is left, in model indices: candidates for the first incumbent (an
        upper bound for reduced-cost fixing and for pruning: the closer it is to the optimum,
        the sooner the proof).  Plans that do not see all of ``S_c`` are skipped."""
        index = {int(c): k for k, c in enumerate(data.cand)}
        runs = [(DecoupledBSolver(), {}),
                (DecoupledASolver(), {"solutions": 50, "max_seconds": 2.0}),
                (ALNSSolver(), resolve_params(ALNSSolver(), {"starts": 1}))]
        results = [("pdv", pdv)]
        for solver, params in runs:
            if self.clock.expired():
                break
            results.append((solver.name, solver.solve(self.problem, self.uavs, params, self.seed,
                                                      self.clock.seconds())))
        for name, result in results:
            if result.status == "feasible" and all(k in index for r in result.routes for k in r):
                yield name, [[index[k] for k in r] for r in result.routes]

    def _routes_length(self, routes, data: CoverData, start_rows) -> float:
        length = _length(routes, data.d)
        if start_rows is not None:
            length += sum(start_rows[v, r[0]] for v, r in enumerate(routes) if r)
        return length

    def _root_cut_loop(self, model: Model, data: CoverData, upper: float) -> float:
        """Solve the LP relaxation, add violated cuts, repeat; returns the final LP bound.

        The LP is the model with integrality switched off (so HiGHS hot-starts its simplex
        after each round of rows).  After each round, reduced-cost fixing: a column whose
        reduced cost would lift the bound above ``upper`` (a known plan's length) is zero in
        every better plan, so its upper bound becomes 0.
        """
        highspy = highspy_module()
        h = model.h
        ncol = h.getNumCol()
        integrality = [h.getColIntegrality(j)[1] for j in range(ncol)]
        h.changeColsIntegrality(ncol, np.arange(ncol, dtype=np.int32),
                                np.full(ncol, highspy.HighsVarType.kContinuous))
        # The same pivots on any machine: HiGHS's serial dual simplex, never an algorithm or a
        # parallel simplex "choose" would pick by the model's size or the cores (restored for
        # the MILP below).
        before = {option: h.getOptionValue(option)[1] for option in LP_OPTIONS}
        for option, value in LP_OPTIONS.items():
            h.setOptionValue(option, value)
        bound, history, fixed = 0.0, [], 0
        fixable = np.concatenate([model.link_cols, model.y])
        model.fixed_links = np.zeros(len(model.link_cols), bool)
        stopped_by = "cut_rounds"
        for _ in range(int(self.params["cut_rounds"])):
            if self.clock.expired():
                stopped_by = "time"
                break
            self._limit_highs(h)
            started = time.perf_counter()
            self._highs_run(h)
            self._lp_seconds = max(self._lp_seconds, time.perf_counter() - started)
            status = h.getModelStatus()
            if status != highspy.HighsModelStatus.kOptimal:
                stopped_by = "time" if self.clock.expired() else \
                    f"LP {h.modelStatusToString(status)}"
                break
            bound = float(h.getInfo().objective_function_value)
            history.append(bound)
            solution = h.getSolution()
            values = np.array(solution.col_value)
            reduced = np.array(solution.col_dual)[fixable]
            lifts = (bound + reduced > upper + TOL) & (values[fixable] < TOL)
            if lifts.any():
                cols = fixable[lifts].astype(np.int32)
                h.changeColsBounds(len(cols), cols, np.zeros(len(cols)), np.zeros(len(cols)))
                fixed += len(cols)
                model.fixed_links[lifts[:len(model.link_cols)]] = True
            if separate(model, data, values) == 0:
                # separation stops early (with what it found) when the deadline expires
                stopped_by = "time" if self.clock.expired() else "no violated cut"
                break
            # Stop tailing off: ten rounds that moved the bound by less than 1e-6 (relative).
            if len(history) > 10 and history[-1] - history[-11] <= 1e-6 * max(1.0, abs(bound)):
                stopped_by = "stalled"
                break
        dropped = drop_slack_cuts(model) if history else 0
        for option, value in before.items():
            h.setOptionValue(option, value)
        # Back to a MIP: restore integrality of the original columns (cuts add rows only).
        h.changeColsIntegrality(ncol, np.arange(ncol, dtype=np.int32), np.array(integrality))
        self.stats.update(cut_rounds=len(history), root_cuts=dict(model.cuts), fixed_columns=fixed,
                          slack_cuts_dropped=dropped, root_stopped_by=stopped_by)
        return bound


def _solution(values: np.ndarray):
    highspy = highspy_module()
    solution = highspy.HighsSolution()
    solution.col_value = values.tolist()
    return solution
