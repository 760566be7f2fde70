"""Cut separation by max-flow/min-cut, for the covering-path model and the fleet model.

Subtour cuts ``x(δ(S)) + z(S) >= 2 y_k`` / ``a(δ⁻(S)) >= y_k`` and covering cuts ``>= 2`` /
``>= 1`` for ``S`` holding every viewer of a target (:mod:`solvers.milp.model`), the edge
bounds ``x_e <= y_i``, and the cycles an integer solution holds that no path reaches.  The fleet
model's ``cycles`` case (:mod:`solvers.milp.fleet_model`) adds its one-viewpoint sorties
(``model.loops``): a viewpoint flown alone needs no sortie into it.

Max-flow runs on integer capacities (scipy, ``int32``, ``CAP_SCALE`` units per unit of flow);
every cut found is re-checked in floating point before it is added.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import breadth_first_order, connected_components, maximum_flow

from solvers.milp.model import Model, add_row
from solvers.shared.cover import CoverData
from solvers.shared.highs import highspy_module
from tcover import deadline

CAP_SCALE = 10**6
TOL = 1e-6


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


def reachable(residual: sparse.csr_matrix, source: int) -> np.ndarray:
    """``(nodes,)`` bool: the nodes a directed path from ``source`` reaches in ``residual``."""
    reach = np.zeros(residual.shape[0], dtype=bool)
    reach[breadth_first_order(residual, source, directed=True, return_predecessors=False)] = True
    return reach


def _min_cut_side(cap: sparse.csr_matrix, source: int, sink: int) -> tuple[float, np.ndarray]:
    """Max-flow value (in flow units) and the source side of a minimum cut."""
    result = maximum_flow(cap.astype(np.int32), source, sink)
    residual = cap - result.flow
    residual.data[residual.data < 0] = 0
    residual.eliminate_zeros()
    return result.flow_value / CAP_SCALE, reachable(residual, source)


def _ends_inside(model: Model, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per link: whether its first and its second end is a viewpoint in ``S``."""
    a, b = model.links[:, 0], model.links[:, 1]
    in_a = np.zeros(len(a), bool)
    in_b = np.zeros(len(b), bool)
    ok_a, ok_b = a < model.n, b < model.n
    in_a[ok_a] = inside[a[ok_a]]
    in_b[ok_b] = inside[b[ok_b]]
    return in_a, in_b


def _cut_value(model: Model, values: np.ndarray, inside: np.ndarray,
               covering: bool = False) -> float:
    """``x(δ(S)) + z(S)`` (undirected) or ``a(δ⁻(S))`` (directed) at ``values``; for a
    covering cut of the fleet model's ``cycles``, plus the one-viewpoint sorties in ``S``."""
    x = values[model.link_cols]
    in_a, in_b = _ends_inside(model, inside)
    if model.directed:
        value = float(x[in_b & ~in_a].sum())
        loops = getattr(model, "loops", None)
        if covering and loops is not None:  # cycles: one-viewpoint sorties inside S
            value += float(values[loops][inside].sum())
        return value
    return float(x[in_a != in_b].sum() + values[model.z][inside].sum())


def add_cut(model: Model, inside: np.ndarray, k: int | None) -> None:
    """``x(δ(S)) + z(S) >= 2 y_k`` / ``>= 2`` (undirected) or ``a(δ⁻(S)) >= y_k`` / ``>= 1``
    (directed) for ``S`` the viewpoints ``inside``; a covering cut when ``k`` is ``None``."""
    in_a, in_b = _ends_inside(model, inside)
    model.cuts["covering" if k is None else "subtour"] += 1
    # Links fixed to 0 by reduced-cost fixing add nothing to a cut: leave them out.
    keep = np.ones(len(in_a), bool) if model.fixed_links is None else ~model.fixed_links
    if model.directed:
        _add_directed_cut(model, inside, k, model.link_cols[in_b & ~in_a & keep])
    else:
        _add_undirected_cut(model, inside, k, model.link_cols[(in_a != in_b) & keep],
                            model.link_cols[in_a & in_b & keep])


def _add_directed_cut(model: Model, inside: np.ndarray, k: int | None,
                      entering: np.ndarray) -> None:
    """``a(δ⁻(S)) >= y_k`` / ``>= 1`` over the arcs ``entering`` ``S``."""
    inf = highspy_module().kHighsInf
    cols = list(entering)
    loops = getattr(model, "loops", None)
    if k is None:
        if loops is not None:  # cycles: a one-viewpoint sortie in S sees it too
            cols += list(loops[inside])
        add_row(model.h, 1.0, inf, cols, np.ones(len(cols)))
    elif loops is not None:  # cycles: unless k is flown alone, a sortie enters S
        add_row(model.h, 0.0, inf, cols + [model.y[k], loops[k]],
                [1.0] * len(cols) + [-1.0, 1.0])
    else:
        add_row(model.h, 0.0, inf, cols + [model.y[k]], [1.0] * len(cols) + [-1.0])


def _add_undirected_cut(model: Model, inside: np.ndarray, k: int | None, crossing: np.ndarray,
                        inner: np.ndarray) -> None:
    """``x(δ(S)) + z(S) >= 2 y_k`` / ``>= 2``, in whichever of two equivalent forms has fewer
    nonzeros: the ``crossing`` edges, or — by the degree equations ``x(δ(i)) + z_i = 2 y_i`` —
    the ``inner`` edges, ``x(E(S)) <= y(S) - y_k`` (``<= y(S) - 1``).  Large ``S`` make the
    first form dense."""
    inf = highspy_module().kHighsInf
    members = np.flatnonzero(inside)
    if len(inner) + len(members) < len(crossing) + len(members):
        cols = list(inner) + list(model.y[members])
        vals = [1.0] * len(inner) + [-1.0] * len(members)
        if k is None:  # x(E(S)) - y(S) <= -1
            add_row(model.h, -inf, -1.0, cols, vals)
        else:  # x(E(S)) - y(S) + y_k <= 0
            vals[cols.index(model.y[k])] += 1.0
            add_row(model.h, -inf, 0.0, cols, vals)
        return
    cols = list(crossing) + list(model.z[members])
    vals = [1.0] * len(cols)
    if k is None:
        add_row(model.h, 2.0, inf, cols, vals)
    else:
        add_row(model.h, 0.0, inf, cols + [model.y[k]], vals + [-2.0])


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
            add_row(model.h, -highspy.kHighsInf, 0, [model.link_cols[e], model.y[ends[e]]],
                    [1.0, -1.0])
        added += len(violated)
    model.cuts["link"] = model.cuts.get("link", 0) + added
    return added


@dataclass
class _Support:
    """The support graph of an LP point, set up for the max-flow problems of separation."""

    cap: sparse.csr_matrix  # the capacities of the support graph, two spare nodes (one undirected)
    base: sparse.lil_matrix  # the same, editable; directed: the starts fed from ``source``
    cover_base: sparse.lil_matrix  # for covering cuts (cycles: the one-viewpoint sorties too)
    source: int
    target: int | None  # directed: the spare node flow goes to
    big: int  # a capacity no cut crosses
    need: float  # the right-hand side of a cut per unit of y_k: 1 directed, 2 undirected


def _support(model: Model, values: np.ndarray) -> _Support:
    """The capacity graphs of separation at ``values``."""
    n = model.n
    loops = getattr(model, "loops", None)
    if model.directed:
        cap = _capacity_graph(model, values, extra=2)
        source, target = cap.shape[0] - 2, cap.shape[0] - 1
        big = CAP_SCALE * (n + 2)
        base = cap.tolil()
        for v in range(model.starts):
            base[source, n + v] = big
    else:
        cap = _capacity_graph(model, values, extra=1)
        source, target = cap.shape[0] - 1, None
        big = CAP_SCALE * 4
        base = cap.tolil()
    cover_base = base
    if loops is not None:  # for covering cuts the one-viewpoint sorties enter S too
        cover_base = base.copy()
        solo = np.floor(values[loops] * CAP_SCALE + 1e-9).astype(np.int64)
        for i in np.flatnonzero(solo > 0):
            cover_base[n, int(i)] = cover_base[n, int(i)] + int(solo[i])
    return _Support(cap, base, cover_base, source, target, big,
                    1.0 if model.directed else 2.0)


def _subtour_cuts(model: Model, values: np.ndarray, graph: _Support, clock) -> int:
    """Add the violated subtour cuts, the most visited viewpoints first (one per ``S``)."""
    n, seen, added = model.n, set(), 0
    yv = values[model.y]
    # The fleet model's cycles: a viewpoint flown alone needs no sortie into it.
    loops = getattr(model, "loops", None)
    if loops is not None:
        yv = yv - values[loops]
    need = graph.need
    for k in np.argsort(-yv, kind="stable"):
        if clock.expired():
            return added
        if yv[k] < TOL or int(k) in seen:
            continue
        if model.directed:  # flow from the starts into k
            flows = graph.base.copy()
            flows[k, graph.target] = graph.big
            flow, side = _min_cut_side(flows.tocsr(), graph.source, graph.target)
            inside = ~side[:n]
        else:  # flow from k to the depot
            flow, side = _min_cut_side(graph.cap, int(k), model.depot)
            inside = side[:n]
        if flow < need * yv[k] - TOL and _cut_value(model, values, inside) < need * yv[k] - TOL:
            add_cut(model, inside, int(k))
            seen.update(np.flatnonzero(inside).tolist())
            added += 1
    return added


def _covering_cuts(model: Model, data: CoverData, values: np.ndarray, graph: _Support,
                   clock) -> int:
    """Add the violated covering cuts, one per target's viewers."""
    n, added, need = model.n, 0, graph.need
    for viewers in data.viewers:
        if clock.expired():
            return added
        flows = graph.cover_base.copy()
        if model.directed:
            for i in viewers:
                flows[int(i), graph.target] = graph.big
            flow, side = _min_cut_side(flows.tocsr(), graph.source, graph.target)
            inside = ~side[:n]
        else:
            for i in viewers:
                flows[graph.source, int(i)] = graph.big
            flow, side = _min_cut_side(flows.tocsr(), graph.source, model.depot)
            inside = side[:n]
        if flow < need - TOL and _cut_value(model, values, inside, True) < need - TOL:
            add_cut(model, inside, None)
            added += 1
    return added


def separate(model: Model, data: CoverData, values: np.ndarray) -> int:
    """Add the violated subtour, covering and edge-bound cuts at an LP point; returns how
    many.  Stops early (with the cuts found so far) when the current deadline expires."""
    clock = deadline.current()
    added = _link_bounds(model, values)
    graph = _support(model, values)
    added += _subtour_cuts(model, values, graph, clock)
    if clock.expired():
        return added
    return added + _covering_cuts(model, data, values, graph, clock)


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
            reach |= reachable(adj, n + v)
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
