"""The hidden flight graph and its components (docs/design.md §5).

Every flyable node ``n`` has a flight corridor ``[floor, ceiling]``.  The graph has ``L`` levels
(``flight.levels``, default 2) in that corridor: level ``k`` flies at
``floor + (1 - k/L) * (ceiling - floor)`` — level 0 at the ceiling, where viewpoints are, the
lower ones in between, never on the floor itself.  Within a level each node is joined to its
16 neighbours ``(±1,0), (0,±1), (±1,±1), (±1,±2), (±2,±1)`` by a straight 3D segment, kept only
if *every point* of it (decided exactly, :mod:`tcover.model.hidden`) is

* at least ``clearance`` and at most ``max_agl`` above the bilinear terrain, and
* hidden from every outpost in range even ``margin`` higher up (less a micrometre:
  :data:`tcover.model.hidden.RAISE_SLACK`; the nodes themselves sit exactly ``margin`` below the
  lowest visible altitude),

the conditions the nodes meet.  The levels of one node are joined by vertical segments, always
hidden: at a fixed position a sight line is blocked exactly below one altitude, so everything
under the ceiling is hidden.  Any path of the graph is therefore hidden at every point.

Why levels: the ceiling is jagged between nodes (it follows sight lines grazing the terrain), so
on rugged terrain most straight segments *at* the ceiling dip into view, while the same segment
half-way down the corridor is hidden; docs/design.md §5 allows flying under the surface where that
keeps the guarantee.  ``levels = 1`` gives the plain ceiling graph.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import sparse
from scipy.sparse import csgraph

from tcover.formats.instance import FlightSpec
from tcover.model.exposure import Exposure
from tcover.model.hidden import hidden_segments
from tcover.model.terrain import Terrain

#: The forward half of the 16-neighbourhood, as (row, column) offsets.
FORWARD_OFFSETS = ((0, 1), (1, 0), (1, 1), (1, -1), (1, 2), (1, -2), (2, 1), (2, -1))
#: Up to this many matrix entries (two per edge) the graph's CSR matrix and components come from
#: scipy (``coo_matrix(...).tocsr()``, ``connected_components``: the same matrix and labels,
#: tested); above, from the in-place kernels :func:`_csr_fill` and :func:`_components`, which
#: hold no copies of the edges (the memory of a large graph), but compile in 1.5 s on a first run.
SMALL_GRAPH = 2**17
#: Segments the exact kernel tests per call: their end points (48 bytes a segment) are the only
#: per-segment floats the test holds, so the build's peak does not grow with the segment count.
EDGE_CHUNK = 1 << 18


@dataclass(frozen=True)
class FlightGraph:
    """Hidden flight graph over the flyable nodes, in ``levels`` altitude levels.

    Graph node ``level * F + k`` is flyable node ``k`` at that level; ``0 .. F-1`` are the
    ceiling nodes, which is where candidates are.

    Attributes
    ----------
    node_flat
        ``(F,)`` flat grid index of each flyable node.
    graph_id
        ``(ny*nx,)`` ceiling graph node of each grid node, ``-1`` where not flyable.
    levels
        Number of altitude levels ``L``.
    xyz
        ``(L*F, 3)`` graph node positions in metres.
    adjacency
        ``(L*F, L*F)`` symmetric CSR matrix of edge lengths in metres.
    component
        ``(F,)`` component label of each flyable node (its levels share it).
    n_components
        Number of components.
    edges_tested
        Neighbour segments (all levels) that were checked.
    """

    node_flat: np.ndarray
    graph_id: np.ndarray
    levels: int
    xyz: np.ndarray
    adjacency: sparse.csr_matrix
    component: np.ndarray
    n_components: int
    edges_tested: int

    @property
    def n_flyable(self) -> int:
        return self.node_flat.shape[0]

    @property
    def n_nodes(self) -> int:
        """Graph nodes over all levels."""
        return self.xyz.shape[0]

    @property
    def n_edges(self) -> int:
        return self.adjacency.nnz // 2

    def component_of(self, node: int) -> int:
        """Component of a graph node at any level."""
        return int(self.component[int(node) % self.n_flyable])

    def component_sizes(self) -> np.ndarray:
        """Flyable nodes per component."""
        return np.bincount(self.component, minlength=self.n_components)


def level_altitudes(floor: np.ndarray, ceiling: np.ndarray, levels: int) -> np.ndarray:
    """``(levels, n)`` flight altitudes: level ``k`` at ``floor + (1 - k/levels) * (c - f)``."""
    frac = 1.0 - np.arange(levels) / levels
    return floor[None, :] + frac[:, None] * (ceiling - floor)[None, :]


def _neighbour_pairs(node_flat: np.ndarray, graph_id: np.ndarray, ny: int, nx: int):
    """Flyable-node index pairs ``(tail, head)`` that are 16-neighbours, each pair once."""
    rows, cols = np.divmod(node_flat, nx)
    tails, heads = [], []
    for di, dj in FORWARD_OFFSETS:
        i2, j2 = rows + di, cols + dj
        inside = (i2 < ny) & (j2 >= 0) & (j2 < nx)
        other = np.full(node_flat.size, -1, dtype=np.int64)
        other[inside] = graph_id[i2[inside] * nx + j2[inside]]
        keep = other >= 0
        tails.append(np.flatnonzero(keep))
        heads.append(other[keep])
    return np.concatenate(tails), np.concatenate(heads)


@njit(cache=True)
def _csr_fill(size, tail, head, length, indptr, indices, data):
    """Fill ``indices``/``data`` of the symmetric matrix with entries ``(tail, head)`` and
    ``(head, tail)`` = ``length`` (``indptr`` given), columns ascending within each row."""
    fill = indptr[:-1].astype(np.int64)
    for e in range(tail.shape[0]):
        t, h = tail[e], head[e]
        indices[fill[t]] = h
        data[fill[t]] = length[e]
        fill[t] += 1
        indices[fill[h]] = t
        data[fill[h]] = length[e]
        fill[h] += 1
    for r in range(size):  # rows hold at most 2 * 16 + 2 entries: insertion sort
        first = indptr[r]
        for k in range(first + 1, indptr[r + 1]):
            c, v = indices[k], data[k]
            m = k - 1
            while m >= first and indices[m] > c:
                indices[m + 1] = indices[m]
                data[m + 1] = data[m]
                m -= 1
            indices[m + 1] = c
            data[m + 1] = v


def _symmetric_csr(size: int, tail: np.ndarray, head: np.ndarray,
                   length: np.ndarray) -> sparse.csr_matrix:
    """The symmetric ``size × size`` CSR matrix with ``length[e]`` at ``(tail[e], head[e])`` and
    ``(head[e], tail[e])`` (no pair twice): the matrix ``coo_matrix(...).tocsr()`` gives, with
    its index types and sorted columns, built in place (no COO copies, no sort of all entries);
    up to :data:`SMALL_GRAPH` entries, scipy's own."""
    nnz = 2 * tail.size
    if nnz <= SMALL_GRAPH:
        return sparse.coo_matrix((np.concatenate([length, length]),
                                  (np.concatenate([tail, head]), np.concatenate([head, tail]))),
                                 shape=(size, size)).tocsr()
    degree = np.bincount(tail, minlength=size) + np.bincount(head, minlength=size)
    index = np.int32 if max(nnz, size) < 2**31 else np.int64
    indptr = np.zeros(size + 1, dtype=index)
    np.cumsum(degree, out=indptr[1:])
    del degree
    indices = np.empty(nnz, dtype=index)
    data = np.empty(nnz)
    _csr_fill(size, tail, head, length, indptr, indices, data)
    matrix = sparse.csr_matrix((data, indices, indptr), shape=(size, size), copy=False)
    matrix.has_sorted_indices = True
    return matrix


@njit(cache=True)
def _components(indptr, indices, size):
    """Connected components of a symmetric CSR graph, labelled in the order of their smallest
    node (the labels of scipy's ``connected_components(..., directed=False)``) without its
    transposed copy of the matrix."""
    label = np.full(size, -1, dtype=np.int64)
    stack = np.empty(size, dtype=np.int64)
    count = 0
    for v in range(size):
        if label[v] >= 0:
            continue
        label[v] = count
        stack[0] = v
        top = 1
        while top > 0:
            top -= 1
            u = stack[top]
            for k in range(indptr[u], indptr[u + 1]):
                w = indices[k]
                if label[w] < 0:
                    label[w] = count
                    stack[top] = w
                    top += 1
        count += 1
    return count, label


def _hidden_edges(terrain: Terrain, exposure: Exposure, flight: FlightSpec, xyz: np.ndarray,
                  pair_tail: np.ndarray, pair_head: np.ndarray, levels: int, n: int,
                  chunk: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every edge of the graph: the neighbour segments of every level that pass the exact test,
    then the vertical moves between consecutive levels; ``(tail, head, length)``.

    The kernel (:func:`tcover.model.hidden.hidden_segments`, on the threads) is called on
    ``chunk`` segments at a time, so that only one chunk's end points (48 bytes a segment)
    exist at once.  The kept edges are written into
    arrays sized for every segment passing: untouched pages of a large ``numpy.empty`` are
    never resident, so this holds what is kept and nothing else (no list of per-chunk pieces
    to concatenate, no heap left fragmented by them).
    """
    index = pair_tail.dtype.type
    bound = levels * pair_tail.size + (levels - 1) * n
    tails = np.empty(bound, dtype=index)
    heads = np.empty(bound, dtype=index)
    lengths = np.empty(bound)
    kept = 0
    for level in range(levels):
        offset = index(level * n)
        for start in range(0, pair_tail.size, chunk):
            tail = pair_tail[start:start + chunk] + offset
            head = pair_head[start:start + chunk] + offset
            a, b = xyz[tail], xyz[head]
            ok = hidden_segments(terrain, exposure, flight, a, b)
            m = int(np.count_nonzero(ok))
            tails[kept:kept + m] = tail[ok]
            heads[kept:kept + m] = head[ok]
            lengths[kept:kept + m] = np.linalg.norm(a[ok] - b[ok], axis=1)
            kept += m
            del a, b, tail, head, ok
    # Vertical moves between consecutive levels of a node: hidden and above the floor.
    below = np.arange(n, levels * n, dtype=index)
    m = below.size
    tails[kept:kept + m] = below - n
    heads[kept:kept + m] = below
    lengths[kept:kept + m] = np.linalg.norm(xyz[below - n] - xyz[below], axis=1)
    kept += m
    return tails[:kept], heads[:kept], lengths[:kept]


def build_flight_graph(terrain: Terrain, exposure: Exposure, flight: FlightSpec, *,
                       chunk: int = EDGE_CHUNK) -> FlightGraph:
    """Validate every neighbour segment of every level and assemble the graph.

    ``chunk`` segments are tested at a time (:data:`EDGE_CHUNK`); the graph does not depend on
    it.
    """
    ny, nx = terrain.shape
    node_flat = np.flatnonzero(exposure.flyable)
    n = node_flat.size
    levels = flight.levels
    graph_id = np.full(ny * nx, -1, dtype=np.int64)
    graph_id[node_flat] = np.arange(n)
    xs, ys = terrain.node_xy(node_flat)
    alt = level_altitudes(exposure.floor.ravel()[node_flat], exposure.ceiling.ravel()[node_flat],
                          levels)
    xyz = np.column_stack([np.tile(xs, levels), np.tile(ys, levels), alt.ravel()])
    del xs, ys, alt

    # Node indices as int32 where the graph allows: the kept edges are most of the memory.
    index = np.int32 if levels * n < 2**31 else np.int64
    pair_tail, pair_head = (p.astype(index) for p in _neighbour_pairs(node_flat, graph_id, ny, nx))
    tested = levels * int(pair_tail.size)
    tail, head, length = _hidden_edges(terrain, exposure, flight, xyz, pair_tail, pair_head,
                                       levels, n, max(int(chunk), 1))
    del pair_tail, pair_head
    # A corridor of zero thickness still gets an edge (explicit zeros would vanish).
    np.maximum(length, 1e-9, out=length)
    size = levels * n
    adjacency = _symmetric_csr(size, tail, head, length)
    del tail, head, length
    if adjacency.nnz <= SMALL_GRAPH:
        n_components, label = csgraph.connected_components(adjacency, directed=False)
        label = label.astype(np.int64)
    else:
        n_components, label = _components(adjacency.indptr, adjacency.indices, size)
    # Levels of a node are joined vertically, so the ceiling node's label is the node's.
    component = np.unique(label[:n], return_inverse=True)[1].astype(np.int64) if n else label
    return FlightGraph(node_flat=node_flat, graph_id=graph_id, levels=levels, xyz=xyz,
                       adjacency=adjacency, component=component,
                       n_components=int(component.max() + 1) if n else 0, edges_tested=tested)
