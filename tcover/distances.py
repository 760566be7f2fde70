"""Hidden flight distances ``d(a, b)`` and their polylines, rows on demand (DESIGN.md §4).

A row is one Dijkstra run (scipy) from a source graph node over the flight graph; it gives the
distance to every node and the predecessor tree for polylines.  Full rows are kept in a bounded
least-recently-used cache; the distances from a source to the *sites* (the candidate
viewpoints, usually) are small and kept for good.  Nobody builds an all-pairs matrix over the
whole surface.  Unreachable pairs (other components) are ``inf``.

Deadlines (:mod:`tcover.deadline`): before computing rows the oracle checks the current solve's
deadline and raises :class:`~tcover.deadline.DeadlineExpired` when it has expired; rows already
computed stay cached.  Batches of rows are sized to take about :data:`BATCH_SECONDS` (from the
rows timed so far), so a deadline or Ctrl-C waits at most about that long.  A row is the same
whether it was computed alone or in a batch.  Bounded searches for polylines are not checked:
they make the geometry of a plan already chosen.
"""

from __future__ import annotations

import time
from collections import OrderedDict

import numpy as np
from scipy.sparse import csgraph

from tcover import deadline
from tcover.flight import FlightGraph

#: Default memory budget of the full-row cache, bytes.
ROW_CACHE_BYTES = 256 * 2**20
#: Seconds one batch of :meth:`DistanceOracle.site_rows` should take (at most 64 rows).
BATCH_SECONDS = 0.25


class DistanceOracle:
    """Shortest hidden flight distances on a :class:`~tcover.flight.FlightGraph`.

    Parameters
    ----------
    graph
        The flight graph.
    sites
        Graph nodes whose mutual distances are asked for most (the candidates).
    cache_bytes
        Budget of the full-row cache in bytes; at least a few rows are always kept.
    """

    def __init__(self, graph: FlightGraph, sites: np.ndarray, cache_bytes: int = ROW_CACHE_BYTES):
        self.graph = graph
        self.sites = np.asarray(sites, dtype=np.int64)
        self._rows: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        row_bytes = max(1, graph.n_nodes * 12)
        self._max_rows = max(4, cache_bytes // row_bytes)
        self._site_rows: dict[int, np.ndarray] = {}
        self._site_index: dict[int, int] | None = None  # graph node → site, built when asked
        self.dijkstra_runs = 0
        self.seconds = 0.0  # spent in Dijkstra

    # -- full rows ----------------------------------------------------------------------------

    def _run(self, sources: list[int]) -> None:
        start = time.perf_counter()
        dist, pred = csgraph.dijkstra(self.graph.adjacency, directed=True, indices=sources,
                                      return_predecessors=True)
        self.seconds += time.perf_counter() - start
        self.dijkstra_runs += len(sources)
        for k, source in enumerate(sources):
            self._site_rows.setdefault(source, dist[k, self.sites].copy())
            self._rows[source] = (dist[k], pred[k].astype(np.int32))
            self._rows.move_to_end(source)
        while len(self._rows) > self._max_rows:
            self._rows.popitem(last=False)

    def row(self, source: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances (metres) from graph node ``source`` to every node, and predecessors."""
        source = int(source)
        if source not in self._rows:
            deadline.current().check()
            self._run([source])
        else:
            self._rows.move_to_end(source)
        return self._rows[source]

    def distance(self, a: int, b: int) -> float:
        """``d(a, b)`` between graph nodes in metres (``inf`` across components)."""
        a, b = int(a), int(b)
        if a == b:
            return 0.0
        for source, target in ((a, b), (b, a)):
            if source in self._rows:
                return float(self._rows[source][0][target])
        return float(self.row(a)[0][b])

    def path(self, a: int, b: int) -> np.ndarray:
        """Graph nodes of a shortest hidden path from ``a`` to ``b`` (both included).

        Raises
        ------
        ValueError
            If ``b`` cannot be reached from ``a``.
        """
        a, b = int(a), int(b)
        if a == b:
            return np.array([a], dtype=np.int64)
        dist, pred = self._rows[a] if a in self._rows else self._bounded_row(a, b)
        if not np.isfinite(dist[b]):
            raise ValueError(f"graph node {b} cannot be reached from {a} (another component)")
        nodes = [b]
        while nodes[-1] != a:
            nodes.append(int(pred[nodes[-1]]))
        return np.array(nodes[::-1], dtype=np.int64)

    def _known_distance(self, a: int, b: int) -> float | None:
        """``d(a, b)`` if a site row already holds it (the graph's edges go both ways)."""
        if self._site_index is None:
            self._site_index = {int(n): k for k, n in enumerate(self.sites)}
        for source, target in ((a, b), (b, a)):
            k = self._site_index.get(target)
            if k is not None and source in self._site_rows:
                return float(self._site_rows[source][k])
        return None

    def _bounded_row(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances and predecessors from ``a``, settled only as far as ``d(a, b)`` when that
        is known (a polyline between nearby viewpoints then costs a small search, not a full
        row); not cached, being partial.  Dijkstra settles nodes in the same order either way,
        so the path is the full row's."""
        bound = self._known_distance(a, b)
        if bound is None or not np.isfinite(bound):
            return self.row(a)
        start = time.perf_counter()
        dist, pred = csgraph.dijkstra(self.graph.adjacency, directed=True, indices=a,
                                      return_predecessors=True,
                                      limit=bound * (1 + 1e-9) + 1e-9)
        self.seconds += time.perf_counter() - start
        self.dijkstra_runs += 1
        return dist, pred

    def polyline(self, a: int, b: int) -> np.ndarray:
        """``(k, 3)`` metre positions of the shortest hidden path from ``a`` to ``b``."""
        return self.graph.xyz[self.path(a, b)]

    # -- site rows ----------------------------------------------------------------------------

    def _batch_size(self) -> int:
        """Rows per batch: about :data:`BATCH_SECONDS` at the speed measured so far."""
        if self.dijkstra_runs == 0 or self.seconds <= 0:
            return 1
        return int(min(64, max(1, BATCH_SECONDS * self.dijkstra_runs / self.seconds)))

    def has_site_row(self, source: int) -> bool:
        """Whether the distances from ``source`` to the sites are already known."""
        return int(source) in self._site_rows

    def site_row(self, source: int) -> np.ndarray:
        """Distances in metres from graph node ``source`` to every site (read-only view)."""
        source = int(source)
        if source not in self._site_rows:
            deadline.current().check()
            self._run([source])
        row = self._site_rows[source]
        row.flags.writeable = False
        return row

    def site_rows(self, sources) -> np.ndarray:
        """``(len(sources), n_sites)`` distances, computing missing rows in batches (the
        current deadline is checked before each)."""
        sources = [int(s) for s in sources]
        missing = list(dict.fromkeys(s for s in sources if s not in self._site_rows))
        start = 0
        while start < len(missing):
            deadline.current().check()
            size = self._batch_size()
            self._run(missing[start:start + size])
            start += size
        if not sources:
            return np.zeros((0, self.sites.size))
        return np.stack([self._site_rows[s] for s in sources])
