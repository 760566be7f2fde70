"""Candidate viewpoints (docs/design.md §8): flyable nodes at their ceiling altitude.

The candidates are the flyable nodes on the lattice ``i % s == 0 and j % s == 0`` for the stride
``s``; a component of the flight graph that has no lattice node gets one representative, its
highest node (the highest hidden point sees most; ties go to the lowest grid index).  With a
budget ``max``, the stride grows from the given one until lattice and representatives fit; if
even the representatives do not fit, the largest components keep theirs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcover.formats.instance import CandidateSpec
from tcover.model.flight import FlightGraph


@dataclass(frozen=True)
class Candidates:
    """Candidate viewpoints.

    Attributes
    ----------
    graph_node
        ``(K,)`` flight-graph node of each candidate (ascending; ceiling level, so also the
        index of its flyable node).
    xyz
        ``(K, 3)`` positions in metres.
    component
        ``(K,)`` flight-graph component of each candidate.
    stride
        The lattice stride actually used.
    """

    graph_node: np.ndarray
    xyz: np.ndarray
    component: np.ndarray
    stride: int

    @property
    def count(self) -> int:
        return self.graph_node.shape[0]


def _component_representatives(graph: FlightGraph, chosen: np.ndarray) -> np.ndarray:
    """Highest node of every component without a chosen node, largest components first."""
    if graph.n_flyable == 0:
        return np.zeros(0, dtype=np.int64)
    covered = np.zeros(graph.n_components, dtype=bool)
    covered[graph.component[chosen]] = True
    # Highest node per component: sort by (component, -altitude, node) and take the first.
    f = graph.n_flyable
    order = np.lexsort((np.arange(f), -graph.xyz[:f, 2], graph.component))
    first = order[np.r_[True, np.diff(graph.component[order]) != 0]]
    reps = first[~covered[graph.component[first]]]
    sizes = graph.component_sizes()
    return reps[np.argsort(-sizes[graph.component[reps]], kind="stable")]


def _lattice(graph: FlightGraph, nx: int, stride: int) -> np.ndarray:
    rows, cols = np.divmod(graph.node_flat, nx)
    return np.flatnonzero((rows % stride == 0) & (cols % stride == 0))


def select_candidates(graph: FlightGraph, nx: int, spec: CandidateSpec) -> Candidates:
    """Choose the candidate viewpoints of a flight graph on a grid ``nx`` columns wide."""
    stride = spec.stride
    # Beyond the grid's longer side the lattice is node (0, 0) alone and stops shrinking; more
    # components than ``max`` would otherwise keep the loop going for ever.
    side = max(nx, int(graph.node_flat.max()) // nx + 1 if graph.node_flat.size else 1)
    while True:
        chosen = _lattice(graph, nx, stride)
        reps = _component_representatives(graph, chosen)
        if (spec.max is None or chosen.size + reps.size <= spec.max or chosen.size == 0
                or stride > side):
            break
        stride += 1
    if spec.max is not None and chosen.size + reps.size > spec.max:
        reps = reps[: max(spec.max - chosen.size, 0)]
    nodes = np.sort(np.concatenate([chosen, reps]))
    return Candidates(graph_node=nodes, xyz=graph.xyz[nodes], component=graph.component[nodes],
                      stride=stride)
