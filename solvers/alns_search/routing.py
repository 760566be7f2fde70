"""The giant tour (the kernels on it are in :mod:`~solvers.alns_search.kernels`, section 2).

All paths live in one cyclic sequence ``[sep_0, path_0, sep_1, path_1, ...]`` of tour nodes:
viewpoints ``0 .. K-1`` and separators ``K + u``.  Separator ``u`` begins UAV ``u``'s path;
an edge into a separator (a landing) costs ``sep_in``, out of it ``sep_out`` (``0`` for a free
take-off, the distance from the start position otherwise), and separator to separator (an
empty path) ``0``.  So plain moves on one sequence also move viewpoints between UAVs and swap
path ends (a 2-opt across a separator), and an idle UAV is used for free.  Position ``0``
always holds ``sep_0``.

``D = (K, m, slot, R)`` (:meth:`~solvers.alns_search.model.SearchModel.dist_arrays`):
viewpoint distances come from the rows in ``R`` (its first ``2m`` rows are the separators'
costs); every pair in a tour has at least one row.
Costs across components are ``inf``, so no improving move ever makes a path cross one.
"""

from __future__ import annotations

import numpy as np

from solvers.alns_search.kernels import EPS, paths_of

__all__ = ["EPS", "routes_of", "tour_of"]


def routes_of(tour: np.ndarray, k: int, m: int) -> list[list[int]]:
    """The giant tour as one list of viewpoints per UAV."""
    flat, offs = paths_of(tour, k, m)
    return [flat[offs[u]:offs[u + 1]].tolist() for u in range(m)]


def tour_of(routes: list[list[int]], k: int) -> np.ndarray:
    """The giant tour of per-UAV routes."""
    nodes: list[int] = []
    for u, route in enumerate(routes):
        nodes.append(k + u)
        nodes.extend(int(v) for v in route)
    return np.array(nodes, dtype=np.int64)
