"""A second opinion on flight segments by dense sampling — an audit, not a proof.

:mod:`tcover.model.hidden` decides exactly whether every point of a segment is hidden and in the
corridor.  This module checks the same rules the naive way, at many sample points per cell side
with the point line-of-sight rule (the numba kernel :func:`tcover.model.los.segment_blocked`, which
the tests hold equal to the plain reference bit for bit), so that the tests and
``benchmarks/hidden.py`` can confirm that nothing the exact test accepts is seen at any sample.
A sampled check can miss what lies between samples; that is why the exact test exists and why
this one is only used to audit it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tcover.model.los import LOS_EPS, segment_blocked
from tcover.model.viewshed import in_threads


@njit(cache=True, inline="always")
def _bilinear(hl, x0, y0, dx, dy, x, y):
    ny, nx = hl.shape
    fx = min(max((x - x0) / dx, 0.0), nx - 1.0)
    fy = min(max((y - y0) / dy, 0.0), ny - 1.0)
    j = min(int(math.floor(fx)), nx - 2)
    i = min(int(math.floor(fy)), ny - 2)
    u, v = fx - j, fy - i
    south = hl[i, j] + u * (hl[i, j + 1] - hl[i, j])
    north = hl[i + 1, j] + u * (hl[i + 1, j + 1] - hl[i + 1, j])
    return south + v * (north - south)


@njit(cache=True, nogil=True)
def _audit(hl, x0, y0, dx, dy, a, b, eyes, reach, clearance, max_agl, raise_by, per_cell,
           eps, slack, out, lo, hi):
    """Rows ``lo .. hi-1`` of the counts (releases the GIL: :func:`in_threads` runs ranges of
    segments side by side)."""
    step = min(dx, dy) / per_cell
    for k in range(lo, hi):
        length = math.hypot(b[k, 0] - a[k, 0], b[k, 1] - a[k, 1])
        pieces = max(1, int(math.ceil(length / step)))
        for p in range(pieces + 1):
            f = p / pieces
            qx = a[k, 0] + f * (b[k, 0] - a[k, 0])
            qy = a[k, 1] + f * (b[k, 1] - a[k, 1])
            qz = a[k, 2] + f * (b[k, 2] - a[k, 2])
            ground = _bilinear(hl, x0, y0, dx, dy, qx, qy)
            if qz < ground + clearance - slack:
                out[k, 1] += 1
            if qz > ground + max_agl + slack:
                out[k, 2] += 1
            for o in range(eyes.shape[0]):
                if math.hypot(qx - eyes[o, 0], qy - eyes[o, 1]) > reach[o]:
                    continue
                if not segment_blocked(hl, x0, y0, dx, dy, eyes[o, 0], eyes[o, 1], eyes[o, 2],
                                       qx, qy, qz + raise_by, eps):
                    out[k, 0] += 1
                    break


def audit_segments(terrain, exposure, flight, a, b, *, per_cell: int = 1000,
                   raise_by: float = 0.0, slack: float = 1e-7) -> np.ndarray:
    """``(k, 3)`` counts per segment ``a[k] → b[k]``: samples seen by some outpost (raised by
    ``raise_by`` metres), samples below the floor, samples above ``max_agl`` (beyond ``slack``).

    Samples are ``per_cell`` per smaller cell side along the horizontal projection, end points
    included (a vertical segment is sampled at its two ends).
    """
    a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 3)
    out = np.zeros((len(a), 3), dtype=np.int64)  # samples seen, below the floor, above max_agl
    t = terrain
    hl = t.los_heights
    eyes = np.ascontiguousarray(exposure.eyes, dtype=np.float64)
    reach = np.ascontiguousarray(exposure.ranges, dtype=np.float64)
    x0, y0, dx, dy = float(t.x0), float(t.y0), float(t.dx), float(t.dy)
    in_threads(len(a), lambda lo, hi: _audit(
        hl, x0, y0, dx, dy, a, b, eyes, reach, float(flight.clearance),
        float(flight.max_agl), float(raise_by), int(per_cell), LOS_EPS, float(slack), out, lo,
        hi))
    return out


def graph_edges(graph) -> tuple[np.ndarray, np.ndarray]:
    """End points ``(a, b)`` (``(m, 3)`` metres) of every edge of a flight graph, each once."""
    adj = graph.adjacency.tocoo()
    upper = adj.row < adj.col
    return graph.xyz[adj.row[upper]], graph.xyz[adj.col[upper]]


def flight_segments(flight: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End points of the segments of a polyline (a single vertex is one segment of length 0)."""
    flight = np.asarray(flight, dtype=np.float64).reshape(-1, 3)
    if len(flight) == 1:
        return flight, flight
    return flight[:-1], flight[1:]
