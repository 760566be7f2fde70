"""The hidden flight graph and its components (DESIGN.md §4).

Every flyable node ``n`` has a flight corridor ``[floor, ceiling]``.  The graph has ``L`` levels
(``flight.levels``, default 2) in that corridor: level ``k`` flies at
``floor + (1 - k/L) * (ceiling - floor)`` — level 0 at the ceiling, where viewpoints are, the
lower ones in between, never on the floor itself.  Within a level each node is joined to its
16 neighbours ``(±1,0), (0,±1), (±1,±1), (±1,±2), (±2,±1)`` by a straight 3D segment, kept only
if *every point* of it (decided exactly, :mod:`tcover.hidden`) is

* at least ``clearance`` and at most ``max_agl`` above the bilinear terrain, and
* hidden from every outpost in range even ``margin`` higher up (less a micrometre:
  :data:`tcover.hidden.RAISE_SLACK`; the nodes themselves sit exactly ``margin`` below the
  lowest visible altitude),

the conditions the nodes meet.  The levels of one node are joined by vertical segments, always
hidden: at a fixed position a sight line is blocked exactly below one altitude, so everything
under the ceiling is hidden.  Any path of the graph is therefore hidden at every point.

Why levels: the ceiling is jagged between nodes (it follows sight lines grazing the terrain), so
on rugged terrain most straight segments *at* the ceiling dip into view, while the same segment
half-way down the corridor is hidden; DESIGN.md §4 allows flying under the surface where that
keeps the guarantee.  ``levels = 1`` gives the plain ceiling graph.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from tcover.exposure import Exposure
from tcover.hidden import hidden_segments
from tcover.instance import FlightSpec
from tcover.terrain import Terrain

#: The forward half of the 16-neighbourhood, as (row, column) offsets.
FORWARD_OFFSETS = ((0, 1), (1, 0), (1, 1), (1, -1), (1, 2), (1, -2), (2, 1), (2, -1))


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


def build_flight_graph(terrain: Terrain, exposure: Exposure, flight: FlightSpec) -> FlightGraph:
    """Validate every neighbour segment of every level and assemble the graph."""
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

    pair_tail, pair_head = _neighbour_pairs(node_flat, graph_id, ny, nx)
    offsets = np.arange(levels)[:, None] * n
    tail = (pair_tail[None, :] + offsets).ravel()
    head = (pair_head[None, :] + offsets).ravel()
    ok = hidden_segments(terrain, exposure, flight, xyz[tail], xyz[head])
    tested = int(ok.size)
    tail, head = tail[ok], head[ok]
    # Vertical moves between consecutive levels of a node: hidden and above the floor.
    below = np.arange(n, levels * n)
    tail = np.concatenate([tail, below - n])
    head = np.concatenate([head, below])
    # A corridor of zero thickness still gets an edge (explicit zeros would vanish).
    length = np.maximum(np.linalg.norm(xyz[tail] - xyz[head], axis=1), 1e-9)
    size = levels * n
    adjacency = sparse.coo_matrix(
        (np.concatenate([length, length]), (np.concatenate([tail, head]),
                                            np.concatenate([head, tail]))),
        shape=(size, size)).tocsr()
    n_components, label = csgraph.connected_components(adjacency, directed=False)
    # Levels of a node are joined vertically, so the ceiling node's label is the node's.
    component = np.unique(label[:n], return_inverse=True)[1].astype(np.int64) if n else label
    return FlightGraph(node_flat=node_flat, graph_id=graph_id, levels=levels, xyz=xyz,
                       adjacency=adjacency, component=component,
                       n_components=int(component.max() + 1) if n else 0, edges_tested=tested)

