"""Hidden flight distances ``d(a, b)`` and their polylines, rows on demand (docs/design.md §7).

A row is one Dijkstra run (scipy) from a source graph node over the flight graph; it gives the
distance to every node and the predecessor tree for polylines.  Full rows are kept in a bounded
least-recently-used cache; the distances from a source to the *sites* (the candidate
viewpoints, usually) are small and kept for good.  Nobody builds an all-pairs matrix over the
whole surface.  Unreachable pairs (other components) are ``inf``.

Flight times (fleet instances, :mod:`tcover.model.fleet`): with ``speeds`` each row also gives the
seconds along its shortest-path tree, out from the source and back to it along the same paths
reversed (climbs and descents swap, so the two differ).  :meth:`DistanceOracle.time` is the time
of the polyline :meth:`DistanceOracle.polyline` draws.

Bounded rows: :meth:`DistanceOracle.site_row_within` searches only as far as a radius the
caller needs (scipy's ``limit``: Dijkstra settles exactly the nodes within it, each with the
distance the full row gives it, bit for bit) and says how far it searched, so that every site
it leaves unknown is known to be farther; a row is kept per source with its radius and grown
when a caller needs more.  :meth:`DistanceOracle.nearest_sites` gives the ``k`` nearest sites by
hidden distance on the same rows.  A row that reaches every node of its component *is* the full
row and is kept as a site row.  The straight 3D distance is a lower bound of every hidden
distance (the graph's edges are straight segments): :meth:`DistanceOracle.straight_bound`.
With ``rows="full"`` (a switch for comparisons, not for users) every bounded call returns the
full row instead.

Why the bounded values are the full rows' to the bit.  Dijkstra gives node ``v`` the least of
the rounded sums ``fl(d(u) + w(u, v))`` over its neighbours settled before it; a neighbour
settled after ``v``, or a relaxation beyond ``limit``, cannot lower it (``w > 0``), so a search
stopped at ``limit`` gives every node within it the same value.  :meth:`site_distances` runs A*
(:func:`astar_distance`) towards each target with the straight distance, scaled by
:data:`ASTAR_SCALE`, as heuristic: every edge's reduced cost is then at least a millionth of its
length, far above the rounding of ``f = g + h``, so every neighbour ``u`` whose sum could give
``v`` its value is settled before ``v`` and the least rounded sum is Dijkstra's.  That needs
edges no shorter than their straight segments (checked once, :func:`_edges_are_straight`; a
graph that breaks it gets full rows).  Paths come from the kept trees of bounded searches or
from a search stopped at the known distance; ``tests/model/test_rows.py`` compares values and paths
with full rows bit for bit on random terrains, flat ones (exact ties everywhere) included.

Deadlines (:mod:`tcover.deadline`): before computing rows the oracle checks the current solve's
deadline and raises :class:`~tcover.deadline.DeadlineExpired` when it has expired; rows already
computed stay cached.  Batches of rows are sized to take about :data:`BATCH_SECONDS` (from the
rows timed so far), so a deadline or Ctrl-C waits at most about that long.  A row is the same
whether it was computed alone or in a batch.  The deadline is checked before every bounded
site search too; bounded searches for polylines are not checked: they make the geometry of a
plan already chosen.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict

import numba
import numpy as np
from numba import njit
from scipy.sparse import csgraph

from tcover import deadline
from tcover.formats.fleet import Speeds
from tcover.model.fleet import segment_times
from tcover.model.flight import FlightGraph

#: Default memory budget of the full-row cache, bytes.
ROW_CACHE_BYTES = 256 * 2**20
#: Seconds one batch of :meth:`DistanceOracle.site_rows` should take (at most 64 rows).
BATCH_SECONDS = 0.25
#: Memory budget of the shortest-path trees kept from bounded searches (for polylines).
TREE_CACHE_BYTES = 64 * 2**20
#: A bounded row asked to reach farther is searched again to at least this many times its reach.
GROWTH = 2.0
#: Relative slack of :meth:`DistanceOracle.straight_bound` (a hidden distance is a sum of
#: rounded segment lengths; 1e-8 covers the rounding of paths of up to millions of edges).
STRAIGHT_SLACK = 1e-8
#: The two settings of ``rows``: ``bounded`` (the default) and ``full`` (every bounded call
#: answers with the full row: the reference the tests compare with).
ROW_MODES = ("bounded", "full")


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


#: The A* heuristic is the straight distance to the target times this (1 less a millionth):
#: every edge's reduced cost then exceeds a millionth of its length, far above the rounding
#: of the sums, so the search is exact to the bit (see :func:`astar_distance`).
ASTAR_SCALE = 1.0 - 1e-6


@njit(cache=True)
def astar_distance(indptr, indices, weights, xyz, source, target, g, touched, site_of, found):
    """``d(source, target)`` over the CSR graph by A* with the straight 3D distance to the
    target (times :data:`ASTAR_SCALE`) as heuristic; every site settled on the way gets its
    distance in ``found[site_of[node]]``.  Returns ``(distance, nodes settled)``.

    ``g`` (all ``inf``) and ``touched`` are workspaces of the graph's size, ``g`` left all
    ``inf`` again.  *Why exact to the bit:* the edges are straight segments, so the scaled
    heuristic is consistent with a margin of a millionth of every edge; a node is then settled
    only after every node of its shortest path, so its value is Dijkstra's: the least of
    ``fl(d(u) + w(u, v))`` over its neighbours, the same rounded sums in the same order."""
    tx, ty, tz = xyz[target, 0], xyz[target, 1], xyz[target, 2]
    cap = 1024
    hk = np.empty(cap)
    hg = np.empty(cap)
    hn = np.empty(cap, dtype=np.int64)
    g[source] = 0.0
    touched[0] = source
    n_t = 1
    hk[0] = 0.0
    hg[0] = 0.0
    hn[0] = source
    size = 1
    settled = 0
    result = np.inf
    while size > 0:
        gu = hg[0]
        u = hn[0]
        size -= 1
        if size > 0:  # the last entry sifts down from the root
            k, kg, kv = hk[size], hg[size], hn[size]
            i = 0
            while True:
                c = 2 * i + 1
                if c >= size:
                    break
                if c + 1 < size and hk[c + 1] < hk[c]:
                    c += 1
                if hk[c] < k:
                    hk[i], hg[i], hn[i] = hk[c], hg[c], hn[c]
                    i = c
                else:
                    break
            hk[i], hg[i], hn[i] = k, kg, kv
        if gu > g[u]:
            continue  # a stale entry
        settled += 1
        if site_of[u] >= 0:
            found[site_of[u]] = gu
        if u == target:
            result = gu
            break
        for j in range(indptr[u], indptr[u + 1]):
            v = indices[j]
            nd = gu + weights[j]
            if nd < g[v]:
                if g[v] == np.inf:
                    touched[n_t] = v
                    n_t += 1
                g[v] = nd
                dx, dy, dz = xyz[v, 0] - tx, xyz[v, 1] - ty, xyz[v, 2] - tz
                f = nd + ASTAR_SCALE * math.sqrt(dx * dx + dy * dy + dz * dz)
                if size == cap:  # grow the heap (element loops: a slice copy would
                    cap *= 2     # compile numba's shape-mismatch error message, seconds)
                    grown_k = np.empty(cap)
                    grown_g = np.empty(cap)
                    grown_n = np.empty(cap, dtype=np.int64)
                    for e in range(size):
                        grown_k[e] = hk[e]
                        grown_g[e] = hg[e]
                        grown_n[e] = hn[e]
                    hk, hg, hn = grown_k, grown_g, grown_n
                i = size
                size += 1
                while i > 0:  # sift up
                    parent = (i - 1) >> 1
                    if hk[parent] > f:
                        hk[i], hg[i], hn[i] = hk[parent], hg[parent], hn[parent]
                        i = parent
                    else:
                        break
                hk[i], hg[i], hn[i] = f, nd, v
    for i in range(n_t):
        g[touched[i]] = np.inf
    return result, settled


def _edges_are_straight(graph: FlightGraph) -> bool:
    """Whether no edge is shorter than the straight 3D distance between its ends (to within
    1e-9 of it): what makes :func:`astar_distance` exact.  The flight graph's edges are their
    straight segments' lengths, so this holds; a graph with other weights gets full rows."""
    adj = graph.adjacency
    if adj.nnz == 0:
        return True
    return bool(_no_edge_shorter_than_straight(adj.indptr, adj.indices, adj.data, graph.xyz))


@njit(cache=True)
def _no_edge_shorter_than_straight(indptr, indices, weights, xyz):
    """The loop of :func:`_edges_are_straight`, without materialising per-edge arrays (a
    2000² DEM's graph has 50 M edges: numpy's version held 2 GB of temporaries)."""
    for u in range(indptr.size - 1):
        for j in range(indptr[u], indptr[u + 1]):
            v = indices[j]
            dx = xyz[u, 0] - xyz[v, 0]
            dy = xyz[u, 1] - xyz[v, 1]
            dz = xyz[u, 2] - xyz[v, 2]
            if weights[j] < math.sqrt(dx * dx + dy * dy + dz * dz) * (1.0 - 1e-9):
                return False
    return True


def kernel_signatures(oracle: DistanceOracle):
    """The ``(kernel, argument types)`` the oracle calls, as its calls type them
    (:class:`tcover.solver.Kernels`): the A* search and its exactness check over the graph's
    CSR arrays (``int32`` or ``int64`` indices, as the graph's size makes them), and with
    speeds the flight times along scipy's shortest-path trees."""
    adj = oracle.graph.adjacency
    typeof = numba.typeof
    csr = (typeof(adj.indptr), typeof(adj.indices), typeof(adj.data), typeof(oracle.graph.xyz))
    i64, f64 = numba.types.int64, numba.types.float64
    f1, i1 = typeof(np.empty(0)), typeof(np.empty(0, dtype=np.int64))
    yield _no_edge_shorter_than_straight, csr
    yield astar_distance, (*csr, i64, i64, f1, i1, i1, f1)
    if oracle.speeds is not None:
        # the rows _run hands over: scipy's predecessors (their dtype is scipy's) and distances
        one = csgraph.dijkstra(np.zeros((1, 1)), indices=[0], return_predecessors=True)
        yield tree_times, (typeof(one[1][0]), typeof(one[0][0]), typeof(oracle.graph.xyz), i64,
                           f64, f64, f64)


class DistanceOracle:
    """Shortest hidden flight distances on a :class:`~tcover.model.flight.FlightGraph`.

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
    rows
        ``"bounded"`` (default): :meth:`site_row_within` and :meth:`nearest_sites` search only
        as far as needed, and solvers that can (``pdv``) rank on such rows.  ``"full"``: they
        answer with full rows, and those solvers take their full-row path — the reference the
        tests compare the bounded results with (not a user option).

    Attributes
    ----------
    dijkstra_runs, seconds
        Searches run (full rows, bounded rows, polylines) and the seconds spent in them.
    full_runs, bounded_runs, astar_runs, settled
        Full rows, bounded site searches and A* point searches run, and the graph nodes they
        settled in all (a full row settles its whole component; the bounded searches for
        polylines are not counted here).
    """

    def __init__(self, graph: FlightGraph, sites: np.ndarray, cache_bytes: int = ROW_CACHE_BYTES,
                 speeds: Speeds | None = None, rows: str = "bounded"):
        if rows not in ROW_MODES:
            raise ValueError(f"rows must be one of {ROW_MODES}, not {rows!r}")
        self.graph = graph
        self.sites = np.asarray(sites, dtype=np.int64)
        self.speeds = speeds
        self.rows = rows
        self._within: dict[int, tuple[np.ndarray, float]] = {}  # bounded site rows, reach
        self._site_xyz = graph.xyz[self.sites]
        self._site_component = graph.component[self.sites % max(graph.n_flyable, 1)]
        self._component_nodes = graph.component_sizes() * graph.levels
        self._site_times: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._rows: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        row_bytes = max(1, graph.n_nodes * 12)
        self._max_rows = max(4, cache_bytes // row_bytes)
        self._site_rows: dict[int, np.ndarray] = {}
        self._site_index: dict[int, int] | None = None  # graph node → site, built when asked
        self.dijkstra_runs = 0
        self.seconds = 0.0  # spent in Dijkstra
        self.full_runs = 0
        self.full_seconds = 0.0  # of which in full rows: what a batch of them costs
        self.bounded_runs = 0
        self.astar_runs = 0
        self.settled = 0
        self._trees: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._tree_bytes = 0
        self._g: np.ndarray | None = None  # A* workspaces, made when first needed

    # -- full rows ----------------------------------------------------------------------------

    def _run(self, sources: list[int]) -> None:
        start = time.perf_counter()
        dist, pred = csgraph.dijkstra(self.graph.adjacency, directed=True, indices=sources,
                                      return_predecessors=True)
        elapsed = time.perf_counter() - start
        self.seconds += elapsed
        self.full_seconds += elapsed
        self.dijkstra_runs += len(sources)
        self.full_runs += len(sources)
        self.settled += int(np.isfinite(dist).sum())
        for k, source in enumerate(sources):
            self._site_rows.setdefault(source, dist[k, self.sites].copy())
            if self.speeds is not None and source not in self._site_times:
                out, back = tree_times(pred[k], dist[k], self.graph.xyz, int(source),
                                       float(self.speeds.cruise), float(self.speeds.climb),
                                       float(self.speeds.descent))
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

    def _site_distance(self, a: int, b: int) -> float | None:
        """``d(a, b)`` from ``a``'s site row or bounded row when ``b`` is a site they hold."""
        if self._site_index is None:
            self._site_index = {int(n): k for k, n in enumerate(self.sites)}
        k = self._site_index.get(b)
        if k is None:
            return None
        if a in self._site_rows:
            return float(self._site_rows[a][k])
        have = self._within.get(a)
        if have is not None and have[0][k] < math.inf:
            return float(have[0][k])
        return None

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
        if a not in self._rows:
            kept = self._tree_path(a, b)
            if kept is not None:
                return kept
        dist, pred = self._rows[a] if a in self._rows else self._bounded_row(a, b)
        if not np.isfinite(dist[b]):
            raise ValueError(f"graph node {b} cannot be reached from {a} (another component)")
        nodes = [b]
        while nodes[-1] != a:
            nodes.append(int(pred[nodes[-1]]))
        return np.array(nodes[::-1], dtype=np.int64)

    def _known_distance(self, a: int, b: int) -> float | None:
        """``d(a, b)`` if a site row or a bounded row already holds it (the graph's edges go
        both ways)."""
        for source, target in ((a, b), (b, a)):
            known = self._site_distance(source, target)
            if known is not None:
                return known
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

    def _check_speeds(self) -> None:
        if self.speeds is None:
            raise ValueError("this oracle has no speeds (the instance has no fleet section)")

    def time(self, a: int, b: int) -> float:
        """Seconds of flight along :meth:`polyline` ``(a, b)`` (``inf`` across components).

        Raises
        ------
        ValueError
            Without ``speeds``.
        """
        self._check_speeds()
        if not np.isfinite(self.distance(a, b)):
            return math.inf
        return float(segment_times(self.polyline(a, b), self.speeds).sum())

    # -- site rows ----------------------------------------------------------------------------

    def _batch_size(self) -> int:
        """Full rows per batch: about :data:`BATCH_SECONDS` at the speed full rows took so far
        (not bounded searches' or A*'s: those are far cheaper, and counting them made batches
        of 64 full rows that kept the deadline waiting seconds)."""
        if self.full_runs == 0 or self.full_seconds <= 0:
            return 1
        return int(min(64, max(1, BATCH_SECONDS * self.full_runs / self.full_seconds)))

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
        as reversed paths from it (:mod:`tcover.model.missions` does that for launch sites); a leg
        ``site → source`` drawn from the site's own row follows the same path whenever the
        shortest path is unique.

        Raises
        ------
        ValueError
            Without ``speeds``.
        """
        self._check_speeds()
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

    # -- bounded rows -------------------------------------------------------------------------

    def straight_bound(self, source: int) -> np.ndarray:
        """A lower bound of ``d(source, site)`` for every site: the straight 3D distance, less
        :data:`STRAIGHT_SLACK` of it (a hidden path is a chain of straight graph edges; its
        length is a sum of rounded segment lengths)."""
        d = np.linalg.norm(self._site_xyz - self.graph.xyz[int(source)], axis=1)
        return d * (1.0 - STRAIGHT_SLACK)

    def site_component(self) -> np.ndarray:
        """Flight-graph component of every site (read-only view)."""
        comp = self._site_component
        comp.flags.writeable = False
        return comp

    def site_row_within(self, source: int, radius: float, *,
                        grow: float = GROWTH) -> tuple[np.ndarray, float]:
        """Distances from graph node ``source`` to the sites within ``radius``, and how far
        the row reaches.

        Returns ``(row, reach)`` with ``reach >= radius``: ``row[k]`` is ``d(source, site k)``
        — the value :meth:`site_row` gives, bit for bit — wherever it is finite: at every site
        within ``reach`` of the source, and at any other that :meth:`site_distances` found;
        every site left ``inf`` is farther than ``reach`` (or in another component).
        ``reach`` is ``inf`` when the row is complete: a full row is known, the search reached
        every node of the component, or ``rows="full"``.  A row that already reaches
        ``radius`` is returned as it is; otherwise the search runs again to
        ``max(radius, grow * reach)``, so a caller widening a row step by step pays a
        geometric series of searches.  The search keeps its shortest-path tree for
        :meth:`path` (within :data:`TREE_CACHE_BYTES`).  Read-only view.
        """
        source = int(source)
        radius = float(radius)
        if not radius >= 0:
            raise ValueError(f"radius must be non-negative, not {radius}")
        if self.rows == "full" or source in self._site_rows:
            return self.site_row(source), math.inf
        have = self._within.get(source)
        if have is not None and have[1] >= radius:
            return have
        limit = radius if have is None else max(radius, grow * have[1])
        if not math.isfinite(limit):
            return self.site_row(source), math.inf
        deadline.current().check()
        start = time.perf_counter()
        dist, pred = csgraph.dijkstra(self.graph.adjacency, directed=True, indices=source,
                                      limit=limit, return_predecessors=True)
        self.seconds += time.perf_counter() - start
        self.dijkstra_runs += 1
        self.bounded_runs += 1
        settled = np.flatnonzero(dist < math.inf)
        self.settled += settled.size
        row = dist[self.sites]
        if settled.size >= self._component_nodes[self.graph.component_of(source)]:
            self._site_rows[source] = row  # the whole component: this is the full row
            self._within.pop(source, None)
            return self.site_row(source), math.inf
        if have is not None:  # keep what site_distances found beyond the new reach
            row = np.where(row < math.inf, row, have[0])
        row.flags.writeable = False
        self._within[source] = (row, limit)
        self._keep_tree(source, settled, pred[settled])
        return row, limit

    def _keep_tree(self, source: int, nodes: np.ndarray, pred: np.ndarray) -> None:
        """Keep a bounded search's tree (its settled nodes, ascending, and their
        predecessors) for :meth:`path`; the least recently used go beyond the budget."""
        previous = self._trees.pop(source, None)
        if previous is not None:
            self._tree_bytes -= 8 * previous[0].size
        self._trees[source] = (nodes.astype(np.int32), pred.astype(np.int32))
        self._tree_bytes += 8 * nodes.size
        while self._tree_bytes > TREE_CACHE_BYTES and len(self._trees) > 1:
            _, (old, _) = self._trees.popitem(last=False)
            self._tree_bytes -= 8 * old.size

    def _tree_path(self, a: int, b: int) -> np.ndarray | None:
        """The path ``a → b`` in a kept tree of ``a``'s, if it holds ``b``."""
        tree = self._trees.get(a)
        if tree is None:
            return None
        nodes, pred = tree
        nodes_b = [b]
        while nodes_b[-1] != a:
            i = int(np.searchsorted(nodes, nodes_b[-1]))
            if i >= nodes.size or nodes[i] != nodes_b[-1]:
                return None  # b was not settled
            nodes_b.append(int(pred[i]))
        self._trees.move_to_end(a)
        return np.array(nodes_b[::-1], dtype=np.int64)

    def site_distances(self, source: int, targets) -> np.ndarray:
        """Exact ``d(source, site)`` for the sites ``targets`` (indices), each by an A*
        search towards it (:func:`astar_distance`: the value :meth:`site_row` gives, bit for
        bit, settling little more than the nodes near the straight line); the values — and
        those of the sites the searches settled on the way — join ``source``'s bounded row.
        The current deadline is checked before each search."""
        source = int(source)
        targets = np.asarray(targets, dtype=np.int64)
        if self.rows == "full" or source in self._site_rows:
            return self.site_row(source)[targets].copy()
        have = self._within.get(source)
        row = np.full(self.sites.size, np.inf) if have is None else have[0].copy()
        reach = 0.0 if have is None else have[1]
        comp = self.graph.component_of(source)
        if self._g is None:
            n = self.graph.n_nodes
            self._g = np.full(n, np.inf)
            self._touched = np.empty(n, dtype=np.int64)
            self._site_of = np.full(n, -1, dtype=np.int64)
            self._site_of[self.sites] = np.arange(self.sites.size)
            self._astar_exact = _edges_are_straight(self.graph)
        if not self._astar_exact:  # the heuristic would not be consistent: full rows
            return self.site_row(source)[targets].copy()
        adj = self.graph.adjacency
        for t in targets:
            t = int(t)
            if row[t] < math.inf or self._site_component[t] != comp:
                continue
            deadline.current().check()
            start = time.perf_counter()
            found = np.full(self.sites.size, np.inf)
            _, settled = astar_distance(adj.indptr, adj.indices, adj.data, self.graph.xyz,
                                        source, int(self.sites[t]), self._g, self._touched,
                                        self._site_of, found)
            self.seconds += time.perf_counter() - start
            self.dijkstra_runs += 1
            self.astar_runs += 1
            self.settled += settled
            row = np.where(found < math.inf, found, row)
        row.flags.writeable = False
        self._within[source] = (row, reach)
        return row[targets].copy()

    def nearest_sites(self, source: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` sites nearest graph node ``source`` by hidden distance, nearest first
        (ties to the lower site index), and their distances; fewer when ``source``'s
        component has fewer sites.  A site at ``source`` itself comes first, at 0.

        The row is searched as far as the ``k``-th site by straight distance (a first guess)
        and widened until ``k`` sites lie within its reach or the component is exhausted; the
        answer is the full row's."""
        source, k = int(source), int(k)
        same = self._site_component == self.graph.component_of(source)
        k = min(max(k, 0), int(same.sum()))
        if k == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        straight = self.straight_bound(source)[same]
        radius = float(np.partition(straight, k - 1)[k - 1]) * 1.25
        while True:
            row, reach = self.site_row_within(source, radius)
            within = np.flatnonzero(row <= reach)
            if within.size >= k or not math.isfinite(reach):
                break
            radius = 2.0 * reach
        order = np.lexsort((within, row[within]))[:k]
        nearest = within[order]
        return nearest, row[nearest].copy()
