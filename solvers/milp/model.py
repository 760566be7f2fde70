"""The paper's covering-path model: its data and its HiGHS model.

Viewpoints ``V`` (candidates of the active components that see a target of ``S_c``), flight
distances ``d``, ``m`` UAVs.

Without start positions (undirected, a virtual depot gives free starts and ends):

* ``y_i`` visit, ``x_ij`` edge between viewpoints of one component, ``z_i in {0,1,2}`` the path
  ends at ``i`` (``2``: a one-viewpoint path); minimise ``sum d_ij x_ij``;
* degree ``x(δ(i)) + z_i = 2 y_i``; at most ``m`` paths ``sum z_i <= 2m``; ``x_ij <= y_i, y_j``;
* coverage ``sum_{N(p)} y_i + sum_{Q(p)} w_ab >= 1`` for every target ``p`` (``N`` its normal
  viewers, ``Q`` its pairs of partial viewers more than ``opposite_deg`` apart, ``w_ab <= y_a,
  y_b`` continuous);
* generalised subtour cuts ``x(δ(S)) + z(S) >= 2 y_k`` and covering cuts ``x(δ(S)) + z(S) >= 2``
  for ``S`` holding every viewer of a target, separated by max-flow/min-cut
  (:mod:`solvers.milp.cuts`).

With start positions (directed): arcs ``a_uv``; each start leaves once (to a viewpoint or the
sink), ``in(i) = out(i) = y_i``; cuts ``a(δ⁻(S)) >= y_k`` and ``a(δ⁻(S)) >= 1``.

Reductions that keep optimality (:func:`solvers.shared.cover.reduce_views`): viewpoints that see no
target of ``S_c`` are dropped; a target ``q`` is dropped when some target ``p`` without partial
pairs has ``N(p) ⊆ N(q)``; a target with a single normal viewer and no pair fixes that viewer.
Viewpoints whose view is contained in another's are kept — routing can make them the better
choice.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

from solvers.shared.cover import CoverData, reduce_views
from solvers.shared.highs import highspy_module, quiet_highs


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
        """The node paths end at: the virtual depot (undirected) or the sink (directed)."""
        return self.n if not self.directed else self.n + self.starts


def add_cols(h, cost, lower, upper, integer: bool) -> np.ndarray:
    """Add columns to the HiGHS model ``h``; returns their indices."""
    highspy = highspy_module()
    first = h.getNumCol()
    k = len(cost)
    h.addCols(k, np.asarray(cost, float), np.asarray(lower, float), np.asarray(upper, float), 0,
              np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0))
    cols = np.arange(first, first + k, dtype=np.int32)
    if integer and k:
        h.changeColsIntegrality(k, cols, np.full(k, highspy.HighsVarType.kInteger))
    return cols


def add_row(h, lower, upper, cols, vals) -> None:
    """Add the row ``lower <= sum vals × cols <= upper`` to the HiGHS model ``h``."""
    h.addRow(float(lower), float(upper), len(cols), np.asarray(cols, np.int32),
             np.asarray(vals, float))


def lp_matrix(lp):
    """The constraint matrix of a ``highspy.HighsLp``, sparse in the layout HiGHS keeps it
    (rows: CSR, columns: CSC)."""
    highspy = highspy_module()
    m = lp.a_matrix_
    parts = (np.array(m.value_), np.array(m.index_), np.array(m.start_))
    if m.format_ == highspy.MatrixFormat.kRowwise:
        return sparse.csr_matrix(parts, shape=(lp.num_row_, lp.num_col_))
    return sparse.csc_matrix(parts, shape=(lp.num_row_, lp.num_col_))


def build_model(data: CoverData, uavs: int, start_rows: np.ndarray | None,
                start_comps: np.ndarray | None) -> Model:
    """The HiGHS model of the covering paths (directed when start rows are given)."""
    h = quiet_highs()
    n = data.n
    lower = np.zeros(n)
    lower[data.fixed] = 1.0
    y = add_cols(h, np.zeros(n), lower, np.ones(n), integer=True)
    if start_rows is None:
        model = _undirected_paths(h, data, uavs, y)
    else:
        model = _directed_paths(h, data, y, start_rows, start_comps)
    _coverage_rows(model, data)
    model.base_rows = h.getNumRow()
    return model


def _undirected_paths(h, data: CoverData, uavs: int, y: np.ndarray) -> Model:
    """Edges and end counts ``z``, the degree rows and at most ``uavs`` paths."""
    inf = highspy_module().kHighsInf
    n = data.n
    same = data.comp[:, None] == data.comp[None, :]
    i, j = np.nonzero(np.triu(same, 1))
    links = np.column_stack([i, j])
    cost = data.d[i, j]
    z = add_cols(h, np.zeros(n), np.zeros(n), np.full(n, 2.0), integer=True)
    link_cols = add_cols(h, cost, np.zeros(len(cost)), np.ones(len(cost)), integer=True)
    model = Model(h, n, y, links, link_cols, z, False)
    incident = [[] for _ in range(n)]
    for col, (a, b) in zip(link_cols, links, strict=True):
        incident[a].append(col)
        incident[b].append(col)
    for k in range(n):  # degree
        add_row(h, 0, 0, incident[k] + [z[k], y[k]], [1.0] * len(incident[k]) + [1.0, -2.0])
    add_row(h, -inf, 2 * uavs, z, np.ones(n))
    return model


def _directed_paths(h, data: CoverData, y: np.ndarray, start_rows: np.ndarray,
                    start_comps: np.ndarray) -> Model:
    """Arcs between viewpoints, from the starts and into the sink; in and out degrees."""
    n = data.n
    m = len(start_rows)
    sink = n + m
    same = data.comp[:, None] == data.comp[None, :]
    i, j = np.nonzero(same & ~np.eye(n, dtype=bool))
    arcs = [np.column_stack([i, j]), np.column_stack([np.arange(n), np.full(n, sink)])]
    costs = [data.d[i, j], np.zeros(n)]
    for v in range(m):
        mine = np.flatnonzero(data.comp == start_comps[v])
        arcs += [np.column_stack([np.full(len(mine), n + v), mine]), np.array([[n + v, sink]])]
        costs += [start_rows[v, mine], np.zeros(1)]
    links = np.concatenate(arcs)
    cost = np.concatenate(costs)
    link_cols = add_cols(h, cost, np.zeros(len(cost)), np.ones(len(cost)), integer=True)
    model = Model(h, n, y, links, link_cols, None, True, starts=m)
    for k in range(n):  # in(k) = y_k, out(k) = y_k
        for side in (1, 0):
            cols = link_cols[links[:, side] == k]
            add_row(h, 0, 0, list(cols) + [y[k]], [1.0] * len(cols) + [-1.0])
    for v in range(m):  # each start leaves once
        cols = link_cols[links[:, 0] == n + v]
        add_row(h, 1, 1, cols, np.ones(len(cols)))
    return model


def _coverage_rows(model: Model, data: CoverData) -> None:
    """Coverage, with pair variables shared by every target that admits the pair."""
    inf = highspy_module().kHighsInf
    h, y = model.h, model.y
    pair_col: dict[tuple[int, int], int] = {}
    for normal, pairs in zip(data.normal, data.pairs, strict=True):
        cols = [int(y[k]) for k in normal]
        for a, b in pairs:
            if (a, b) not in pair_col:
                w = int(add_cols(h, [0.0], [0.0], [1.0], integer=False)[0])
                add_row(h, -inf, 0, [w, y[a]], [1.0, -1.0])
                add_row(h, -inf, 0, [w, y[b]], [1.0, -1.0])
                pair_col[(a, b)] = w
                model.pairs.append((w, a, b))
            cols.append(pair_col[(a, b)])
        add_row(h, 1, inf, cols, np.ones(len(cols)))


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
