"""The worlds the verifier checks a flight in, stated from the instance's error bounds with the
verifier's own code (docs/design.md §18.2): not the model's :mod:`tcover.model.uncertainty`,
which a test compares it with, so that a slip in either shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tcover.model.problem import Problem


@dataclass(frozen=True)
class CheckedWorlds:
    """The worlds the verifier checks a flight in, computed here from the instance's error
    bounds with this module's own code (docs/design.md §18); with no errors, the instance's
    own world.

    Attributes
    ----------
    eyes
        ``(n, 3)`` metres: per outpost its eye, and with a position error the vertices of the
        polygon circumscribed about its disc, at the highest ground under it plus the mast's
        upper bound plus twice the DEM's error.
    ranges, owner
        ``(n,)``: each eye's horizontal range (widened by the disc) and its outpost.
    tests
        ``(t, 2)`` ``(eye, offset)`` pairs: an outpost known exactly with every offset; each
        polygon vertex with the offset nearest its bearing, and each offset left over with the
        vertex nearest its own.
    offsets
        ``(k, 2)`` metres: the vertices of the polygon about the UAV's horizontal error, or
        ``(0, 0)``.
    footprints
        ``(f, 4)`` ``(x, y, radius, outpost)``: discs the flight may not enter.
    allowance
        Metres every point is tested higher, the floor raised and ``max_agl`` lowered.
    below, above
        Grids the corridor's floor and ``max_agl`` are measured from.
    description
        The errors checked against, in words (empty without errors).
    """

    eyes: np.ndarray
    ranges: np.ndarray
    owner: np.ndarray
    tests: np.ndarray
    offsets: np.ndarray
    footprints: np.ndarray
    allowance: float
    below: np.ndarray
    above: np.ndarray
    description: str


def _polygon(radius: float, spacing: float) -> tuple[float, list[tuple[float, float]]]:
    """The circumradius and the vertices (offsets from the centre) of the regular polygon
    circumscribed about a disc, at most ``spacing`` apart on its circle (4 to 64 of them)."""
    n = min(max(math.ceil(2 * math.pi * radius / spacing), 4), 64)
    outer = radius / math.cos(math.pi / n)
    return outer, [(outer * math.cos(2 * math.pi * k / n), outer * math.sin(2 * math.pi * k / n))
                   for k in range(n)]


def _pairs(vertices: int, offsets: int) -> list[tuple[int, int]]:
    """Vertex ``k`` of ``n`` (bearing ``k/n`` of a turn) with offset ``j`` of ``m`` (bearing
    ``j/m``) nearest it, then every offset no vertex chose with its nearest vertex; bearings
    compared in whole units of ``1/(n m)`` of a turn, ties to the lower index."""
    n, m = vertices, offsets
    if m == 1:
        return [(k, 0) for k in range(n)]
    turn = n * m
    apart = [[min((k * m - j * n) % turn, (j * n - k * m) % turn) for j in range(m)]
             for k in range(n)]
    chosen = set()
    for k in range(n):
        best = 0
        for j in range(1, m):
            if apart[k][j] < apart[k][best]:
                best = j
        chosen.add((k, best))
    for j in range(m):
        if all(pair[1] != j for pair in chosen):
            best = 0
            for k in range(1, n):
                if apart[k][j] < apart[best][j]:
                    best = k
            chosen.add((best, j))
    return sorted(chosen)


def _steepest_near(t, reach: float) -> np.ndarray:
    """Per node the steepest cell (gradient bound, m/m) whose lower-left node lies within the
    window of cells reaching ``reach`` plus a cell diagonal from it."""
    hl = t.los_heights
    sx = np.maximum(abs(hl[:-1, 1:] - hl[:-1, :-1]), abs(hl[1:, 1:] - hl[1:, :-1])) / t.dx
    sy = np.maximum(abs(hl[1:, :-1] - hl[:-1, :-1]), abs(hl[1:, 1:] - hl[:-1, 1:])) / t.dy
    cells = np.sqrt(sx * sx + sy * sy)
    far = reach + math.hypot(t.dx, t.dy)
    my, mx = math.ceil(far / t.dy) + 1, math.ceil(far / t.dx) + 1
    out = np.zeros(hl.shape)
    for i in range(-my, my):
        for j in range(-mx, mx):
            rows = np.clip(np.arange(t.ny) + i, 0, t.ny - 2)
            cols = np.clip(np.arange(t.nx) + j, 0, t.nx - 2)
            np.maximum(out, cells[np.ix_(rows, cols)], out=out)
    return out


def checked_worlds(problem: Problem) -> CheckedWorlds:
    """The worlds a flight of this instance must be hidden in (see :class:`CheckedWorlds`)."""
    instance, t = problem.instance, problem.terrain
    dem = instance.terrain.vertical_error
    nav = instance.flight.navigation_error
    spacing = min(t.dx, t.dy)
    stray, offsets = _polygon(nav.horizontal, spacing) if nav.horizontal else (0.0, [(0.0, 0.0)])
    eyes, ranges, owner, tests, footprints = [], [], [], [], []
    for k, o in enumerate(instance.outposts):
        places, outer = [(0.0, 0.0)], 0.0
        ground = float(t.height_at(o.x, o.y))
        first = len(eyes)
        if o.position_error:
            outer, places = _polygon(o.position_error, spacing)
            tests += [(first + v, j) for v, j in _pairs(len(places), len(offsets))]
            # the nodes of every cell that meets the square of half-side `outer`
            cols = np.abs(t.x0 + np.arange(t.nx) * t.dx - o.x) <= outer + t.dx
            rows = np.abs(t.y0 + np.arange(t.ny) * t.dy - o.y) <= outer + t.dy
            ground = float(t.los_heights[np.ix_(rows, cols)].max())
            footprints.append((o.x, o.y, outer + stray, k))
        else:
            tests += [(first, j) for j in range(len(offsets))]
        reach = math.inf if o.range is None else o.range + o.position_error + outer
        for px, py in places:
            x, y = o.x + px, o.y + py  # on the DEM: the instance's outposts stand on it
            eyes.append((t.x0 if x < t.x0 else t.x1 if x > t.x1 else x,
                         t.y0 if y < t.y0 else t.y1 if y > t.y1 else y,
                         ground + o.mast + o.mast_error + 2 * dem))
            ranges.append(reach)
            owner.append(k)
    allowance = dem + nav.vertical
    below = above = t.los_heights
    if nav.horizontal:
        steep = stray * _steepest_near(t, stray)
        below, above = t.los_heights + steep, t.los_heights - steep
    errors = sorted({f"outposts within {o.position_error:g} m" for o in instance.outposts
                     if o.position_error}) + sorted({f"masts ±{o.mast_error:g} m"
                                                     for o in instance.outposts if o.mast_error})
    description = ", ".join(errors + [f"DEM ±{dem:g} m"] * bool(dem)
                            + [f"navigation {nav.horizontal:g} m horizontal, {nav.vertical:g} m "
                               "vertical"] * bool(nav.horizontal or nav.vertical))
    return CheckedWorlds(
        eyes=np.array(eyes, dtype=float).reshape(-1, 3), ranges=np.array(ranges, dtype=float),
        owner=np.array(owner, dtype=int), tests=np.array(tests, dtype=int).reshape(-1, 2),
        offsets=np.array(offsets, dtype=float), footprints=np.array(footprints).reshape(-1, 4),
        allowance=allowance, below=below, above=above,
        description=description)


