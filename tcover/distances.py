"""Hidden flight distances ``d(a, b)`` and their polylines, rows on demand (DESIGN.md §4).

A row is one Dijkstra run (scipy) from a source graph node over the flight graph; it gives the
distance to every node and the predecessor tree for polylines.  Full rows are kept in a bounded
least-recently-used cache; the distances from a source to the *sites* (the candidate
viewpoints, usually) are small and kept for good.  Nobody builds an all-pairs matrix over the
whole surface.  Unreachable pairs (other components) are ``inf``.

Flight times (fleet instances, :mod:`tcover.fleet`): with ``speeds`` each row also gives the
seconds along its shortest-path tree, out from the source and back to it along the same paths
reversed (climbs and descents swap, so the two differ).  :meth:`DistanceOracle.time` is the time
of the polyline :meth:`DistanceOracle.polyline` draws.

Deadlines (:mod:`tcover.deadline`): before computing rows the oracle checks the current solve's
deadline and raises :class:`~tcover.deadline.DeadlineExpired` when it has expired; rows already
computed stay cached.  Batches of rows are sized to take about :data:`BATCH_SECONDS` (from the
rows timed so far), so a deadline or Ctrl-C waits at most about that long.  A row is the same
whether it was computed alone or in a batch.  Bounded searches for polylines are not checked:
they make the geometry of a plan already chosen.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict

import numpy as np
from numba import njit
from scipy.sparse import csgraph

from tcover import deadline
from tcover.fleet import Speeds, segment_times
from tcover.flight import FlightGraph

#: Default memory budget of the full-row cache, bytes.
ROW_CACHE_BYTES = 256 * 2**20
#: Seconds one batch of :meth:`DistanceOracle.site_rows` should take (at most 64 rows).
BATCH_SECONDS = 0.25


@njit(cache=True)
def tree_times(pred, dist, xyz, source, cruise, climb, descent):
    """Seconds along a shortest-path tree (scipy's predecessors ``pred``): ``out[v]`` from
    ``source`` to ``v``, ``back[v]`` from ``v`` to ``source`` along the same path reversed;
    ``inf`` where ``dist`` is.  Each segment takes the slower of its horizontal leg at
    ``cruise`` and its vertical leg at ``climb`` (up) or ``descent`` (down) m/s."""
    n = pred.size
    out = np.full(n, np.inf)
    back = np.full(n, np.inf)
    out[source] = 0.0
    back[source] = 0.0
    stack = np.empty(n, dtype=np.int64)
    for v in range(n):
        if not np.isfinite(dist[v]) or np.isfinite(out[v]):
            continue
        m, u = 0, v
        while not np.isfinite(out[u]):  # up the tree to a node whose time is known
            stack[m] = u
            m += 1
            u = pred[u]
        while m > 0:
            m -= 1
            w = stack[m]
            p = pred[w]
            flat = math.hypot(xyz[w, 0] - xyz[p, 0], xyz[w, 1] - xyz[p, 1]) / cruise
            dz = xyz[w, 2] - xyz[p, 2]
            up, down = (dz / climb, dz / descent) if dz > 0 else (-dz / descent, -dz / climb)
            out[w] = out[p] + max(flat, up)
            back[w] = back[p] + max(flat, down)
    return out, back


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
    speeds
        The fleet's speeds, for flight times (``None``: distances only).
    """

    def __init__(self, graph: FlightGraph, sites: np.ndarray, cache_bytes: int = ROW_CACHE_BYTES,
                 speeds: Speeds | None = None):
        self.graph = graph
        self.sites = np.asarray(sites, dtype=np.int64)
        self.speeds = speeds
        self._site_times: dict[int, tuple[np.ndarray, np.ndarray]] = {}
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
            if self.speeds is not None and source not in self._site_times:
                out, back = tree_times(pred[k], dist[k], self.graph.xyz, source,
                                       self.speeds.cruise, self.speeds.climb,
                                       self.speeds.descent)
                self._site_times[source] = (out[self.sites], back[self.sites])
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

    def time(self, a: int, b: int) -> float:
        """Seconds of flight along :meth:`polyline` ``(a, b)`` (``inf`` across components).

        Raises
        ------
        ValueError
            Without ``speeds``.
        """
        if self.speeds is None:
            raise ValueError("this oracle has no speeds (the instance has no fleet section)")
        if not np.isfinite(self.distance(a, b)):
            return math.inf
        return float(segment_times(self.polyline(a, b), self.speeds).sum())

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

    def site_time_rows(self, source: int) -> tuple[np.ndarray, np.ndarray]:
        """Seconds from graph node ``source`` to every site along the polylines
        :meth:`polyline` draws from it, and from every site back to ``source`` along the same
        polylines reversed (read-only views).

        The second is the time of the legs a sortie flies *into* ``source`` when they are drawn
        as reversed paths from it (:mod:`tcover.missions` does that for launch sites); a leg
        ``site → source`` drawn from the site's own row follows the same path whenever the
        shortest path is unique.

        Raises
        ------
        ValueError
            Without ``speeds``.
        """
        if self.speeds is None:
            raise ValueError("this oracle has no speeds (the instance has no fleet section)")
        source = int(source)
        if source not in self._site_times:
            deadline.current().check()
            self._run([source])
        out, back = self._site_times[source]
        out.flags.writeable = back.flags.writeable = False
        return out, back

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
