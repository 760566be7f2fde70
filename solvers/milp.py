"""``milp``: the multi-UAV covering-path problem solved exactly with HiGHS.

Model (``../shared/notes/solvers.md``).  Viewpoints ``V`` (candidates of the active components
that see a target of ``S_c``), flight distances ``d``, ``m`` UAVs.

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
cuts).  ``pdv``'s plan is the first incumbent (a MIP start), so a time limit always returns a
plan; an incumbent with cycles is repaired into real paths (cycles broken at their longest edge,
then paths joined cheapest first).  The lower bound is the larger of the cut loop's LP bound and
HiGHS's dual bound, both valid for the full problem.

Reductions that keep optimality: viewpoints that see no target of ``S_c`` are dropped; a target
``q`` is dropped when some target ``p`` without partial pairs has ``N(p) ⊆ N(q)``; a target
with a single normal viewer and no pair fixes that viewer.  Viewpoints whose view is contained in
another's are kept — routing can make them the better choice.

Max-flow runs on integer capacities (scipy, ``int32``, ``CAP_SCALE`` units per unit of flow);
every cut found is re-checked in floating point before it is added.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components, maximum_flow

from solvers.guards import quiet_highs
from solvers.pdv import PDVSolver
from tcover import deadline
from tcover.deadline import DeadlineExpired, wait_for
from tcover.errors import InputError
from tcover.solver import BOUND_SCOPE, Capabilities, Param, SolverResult, importable
from tcover.visibility import azimuth_gap, azimuths

CAP_SCALE = 10**6
TOL = 1e-6


# --------------------------------------------------------------------------------------------
# Data: viewpoints, targets with their viewers and pairs, distances, after the reductions.


@dataclass
class CoverData:
    """The reduced covering data: viewpoint ``k`` is candidate ``cand[k]``."""

    cand: np.ndarray
    comp: np.ndarray
    d: np.ndarray | None  # (n, n) flight distances, symmetric (None until add_distances)
    normal: list[np.ndarray]  # per target: viewpoint indices seeing it normally
    pairs: list[list[tuple[int, int]]]  # per target: admissible partial pairs
    viewers: list[np.ndarray]  # per target: every viewpoint seeing it (for covering cuts)
    fixed: np.ndarray  # viewpoints that must be visited
    dropped_viewpoints: int = 0
    dropped_targets: int = 0

    @property
    def n(self) -> int:
        return len(self.cand)


def _admissible_pairs(problem, p: int, partial: np.ndarray, opposite: float) -> list[tuple]:
    vis, cands = problem.visibility, problem.candidates
    if len(partial) < 2:
        return []
    az = azimuths(cands.xyz[partial], np.repeat(vis.target_xyz[p][None], len(partial), 0),
                  np.repeat(vis.tangent_u[p][None], len(partial), 0),
                  np.repeat(vis.tangent_v[p][None], len(partial), 0))
    gap = azimuth_gap(az[:, None], az[None, :])
    a, b = np.nonzero(np.triu(gap > opposite, 1))
    return [(int(partial[i]), int(partial[j])) for i, j in zip(a, b, strict=True)]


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


def reduce_views(problem, targets, normal, partial, keep) -> CoverData:
    """:func:`cover_data` without the distances, from :func:`cover_views`."""
    clock = deadline.current()
    vis, cands = problem.visibility, problem.candidates
    index = np.full(cands.count, -1)
    index[keep] = np.arange(keep.sum())
    opposite = vis.cones.opposite_deg if vis.cones is not None else 0.0
    rows_n, rows_p, rows_v = [], [], []
    for t, p in enumerate(targets):
        if t % 1024 == 0:
            clock.check()
        rows_n.append(index[np.flatnonzero(normal[:, t])])
        pairs = [(index[a], index[b]) for a, b in
                 _admissible_pairs(problem, p, np.flatnonzero(partial[:, t]), opposite)]
        rows_p.append(pairs)
        rows_v.append(index[np.flatnonzero(normal[:, t] | partial[:, t])])
    n = int(keep.sum())
    # Dominance: q is covered whenever a pair-free p is, if N(p) ⊆ N(q).
    masks = np.zeros((len(targets), n), dtype=bool)
    for t, idx in enumerate(rows_n):
        masks[t, idx] = True
    alive = np.ones(len(targets), dtype=bool)
    order = np.argsort(masks.sum(axis=1), kind="stable")
    for step, t in enumerate(order):
        if step % 256 == 0:
            clock.check()
        if not alive[t] or rows_p[t] or not masks[t].any():
            continue
        contains = (masks[:, masks[t]].all(axis=1)) & alive
        contains[t] = False
        alive &= ~contains
    fixed = sorted({int(rows_n[t][0]) for t in np.flatnonzero(alive)
                    if len(rows_n[t]) == 1 and not rows_p[t]})
    return CoverData(cand=np.flatnonzero(keep), comp=cands.component[keep], d=None,
                     normal=[rows_n[t] for t in np.flatnonzero(alive)],
                     pairs=[rows_p[t] for t in np.flatnonzero(alive)],
                     viewers=[rows_v[t] for t in np.flatnonzero(alive)],
                     fixed=np.array(fixed, dtype=np.int64),
                     dropped_viewpoints=int(cands.count - n),
                     dropped_targets=int(len(targets) - alive.sum()))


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
    link_cost: np.ndarray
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
    import highspy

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
    import highspy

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
        model = Model(h, n, y, links, link_cols, cost, z, False)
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
        model = Model(h, n, y, links, link_cols, cost, None, True, starts=m)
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
    from scipy.sparse.csgraph import breadth_first_order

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


def _cut_value(model: Model, values: np.ndarray, inside: np.ndarray) -> float:
    """``x(δ(S)) + z(S)`` (undirected) or ``a(δ⁻(S))`` (directed) at ``values``."""
    x = values[model.link_cols]
    a, b = model.links[:, 0], model.links[:, 1]
    in_a = np.zeros(len(a), bool)
    in_b = np.zeros(len(b), bool)
    ok_a, ok_b = a < model.n, b < model.n
    in_a[ok_a] = inside[a[ok_a]]
    in_b[ok_b] = inside[b[ok_b]]
    if model.directed:
        return float(x[in_b & ~in_a].sum())
    return float(x[in_a != in_b].sum() + values[model.z][inside].sum())


def _add_cut(model: Model, inside: np.ndarray, k: int | None) -> None:
    """``x(δ(S)) + z(S) >= 2 y_k`` / ``>= 2`` (undirected) or ``a(δ⁻(S)) >= y_k`` / ``>= 1``.

    Undirected cuts are written in whichever of two equivalent forms has fewer nonzeros: the
    crossing edges, or — by the degree equations ``x(δ(i)) + z_i = 2 y_i`` — the edges inside,
    ``x(E(S)) <= y(S) - y_k`` (``<= y(S) - 1``).  Large ``S`` make the first form dense.
    """
    import highspy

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
        if k is None:
            _add_row(model.h, 1.0, inf, cols, np.ones(len(cols)))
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
    import highspy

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
        graph = base.copy()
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
        if flow < need - TOL and _cut_value(model, values, inside) < need - TOL:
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
# The solver.


class MILPSolver:
    """Exact covering paths with HiGHS: root cut loop, MILP, subtour re-solves."""

    name = "milp"
    description = ("exact: HiGHS MILP with subtour and covering cuts (root cut loop, re-solves "
                   "until no subtour); proven lower bound and gap")
    capabilities = Capabilities(cones=True, starts=True, exact=True)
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
        import highspy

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
            left = self._left()
            h.setOptionValue("time_limit", float(min(left, 1e7)))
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

    def _heuristic_routes(self, data: CoverData, pdv: SolverResult):
        """The covering plans of ``pdv`` (run before, with the run's deadline: it is the
        fallback), then ``decoupled-b`` and a short ``decoupled-a`` while time is left, in
        model indices: candidates for the first incumbent (an upper bound for reduced-cost
        fixing).  Plans that do not see all of ``S_c`` are skipped."""
        from solvers.decoupled_a import DecoupledASolver
        from solvers.decoupled_b import DecoupledBSolver

        index = {int(c): k for k, c in enumerate(data.cand)}
        runs = [("decoupled-b", DecoupledBSolver(), {}),
                ("decoupled-a", DecoupledASolver(), {"solutions": 50, "max_seconds": 2.0})]
        results = [("pdv", pdv)]
        for name, solver, params in runs:
            if self.clock.expired():
                break
            results.append((name, solver.solve(self.problem, self.uavs, params, self.seed,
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
        import highspy

        h = model.h
        ncol = h.getNumCol()
        integrality = [h.getColIntegrality(j)[1] for j in range(ncol)]
        h.changeColsIntegrality(ncol, np.arange(ncol, dtype=np.int32),
                                np.full(ncol, highspy.HighsVarType.kContinuous))
        bound, history, fixed = 0.0, [], 0
        fixable = np.concatenate([model.link_cols, model.y])
        model.fixed_links = np.zeros(len(model.link_cols), bool)
        for _ in range(int(self.params["cut_rounds"])):
            if self.clock.expired():
                break
            h.setOptionValue("time_limit", float(min(self._left(), 1e7)))
            started = time.perf_counter()
            self._highs_run(h)
            self._lp_seconds = max(self._lp_seconds, time.perf_counter() - started)
            if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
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
                break
            # Stop tailing off: ten rounds that moved the bound by less than 1e-6 (relative).
            if len(history) > 10 and history[-1] - history[-11] <= 1e-6 * max(1.0, abs(bound)):
                break
        dropped = drop_slack_cuts(model) if history else 0
        # Back to a MIP: restore integrality of the original columns (cuts add rows only).
        h.changeColsIntegrality(ncol, np.arange(ncol, dtype=np.int32), np.array(integrality))
        self.stats.update(cut_rounds=len(history), root_cuts=dict(model.cuts), fixed_columns=fixed,
                          slack_cuts_dropped=dropped)
        return bound


def _solution(values: np.ndarray):
    import highspy

    solution = highspy.HighsSolution()
    solution.col_value = values.tolist()
    return solution
