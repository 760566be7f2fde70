"""The worlds a plan must stay hidden in when the instance states its errors (docs/design.md §18).

An instance may say how wrong it is: an outpost anywhere within ``position_error`` of its
position, its mast within ± ``mast_error``, every true height within ± ``terrain.vertical_error``
of the DEM's, and the UAV anywhere within ``flight.navigation_error`` of its plan.  A plan is
*robustly hidden* when it is hidden in every world those bounds allow.  This module turns the
bounds into the nominal model's own terms, so the exposure surface, the flight graph's exact
segment test, every solver and the exports need no second rule:

* **Vertical errors, exact.**  Blocking is monotone in the terrain, and raising either end of a
  sight line (at fixed horizontal positions) only lifts it (§6.6).  So the worst world lowers
  every blocker by the DEM error ``δ``, stands every eye ``δ`` higher on its ground with the
  longest mast, and lifts the UAV by its vertical error ``v``.  Shifting that world up by ``δ``
  leaves the DEM as it is: eyes ``mast_error + 2δ`` higher, the UAV tested ``v + δ`` higher
  (the *allowance* ``a``), the floor ``a`` higher and ``max_agl`` ``a`` lower.
* **An outpost in a disc, exact reduction, sampled boundary.**  For a UAV outside a horizontal
  convex face ``F`` at height ``Z`` with the terrain under ``F`` below ``Z``, the sight lines to
  the points of ``F`` along one bearing are hardest at ``F``'s boundary (below ``Z``: the nearest
  point, whose blockers every farther point keeps, under a lower line; above ``Z``: the farthest,
  since nothing inside ``F`` can block).  So an outpost anywhere in its disc is replaced by the
  vertices of a regular polygon circumscribed about the disc (:func:`ring`, at most a cell
  apart), each at the highest DEM height under the polygon plus the mast's upper bound, and the
  UAV never enters the disc of the polygon's circumradius (a *footprint*: from inside, an eye
  could stand right above it).
* **The UAV in a horizontal disc.**  The corridor is exact and conservative: floor and
  ``max_agl`` are measured from the DEM raised and lowered by the reach times the steepest
  slope near by (:func:`corridor_heights`).  By the same boundary argument, eye and UAV
  swapped (the UAV's disc has the terrain below it), the UAV's disc is the boundary of the
  polygon circumscribed about it (:func:`uav_offsets`), so with both errors the worlds to test
  are the pairs of a point on each boundary.  The model tests pairs of vertices: every vertex
  of each polygon at least once, each with the other polygon's vertex nearest its bearing
  (:func:`aligned_tests`), which shifts the whole sight line the farthest one way.  Testing
  vertices, and these pairs, is the sampled step: ``tcover risk`` measures what it leaves.

With every error 0 each rule is the nominal one with its defaults: one eye per outpost at its
mast, one offset ``(0, 0)``, an allowance of 0, the DEM as the corridor's terrain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter

from tcover.formats.instance import Instance, Outpost
from tcover.model.terrain import Terrain

#: Fewest and most vertices of a polygon standing for a disc.
RING_MIN, RING_MAX = 4, 64


@dataclass(frozen=True)
class Errors:
    """The instance's error bounds as the model applies them (metres).

    Attributes
    ----------
    allowance
        Vertical: the DEM's error plus the navigation's, by which the UAV is tested higher, the
        floor raised and ``max_agl`` lowered.
    dem
        The DEM's vertical error ``δ`` (eyes stand ``2δ`` higher).
    horizontal
        The navigation's horizontal error.
    """

    allowance: float
    dem: float
    horizontal: float

    @property
    def any(self) -> bool:
        return bool(self.allowance or self.horizontal)


#: No errors: the paper's exact world.
EXACT = Errors(allowance=0.0, dem=0.0, horizontal=0.0)


def errors_of(instance: Instance) -> Errors:
    """The error bounds an instance states (all 0 for the paper's exact world)."""
    nav = instance.flight.navigation_error
    dem = instance.terrain.vertical_error
    return Errors(allowance=dem + nav.vertical, dem=dem, horizontal=nav.horizontal)


def describe_errors(instance: Instance, eyes: int, offsets: int) -> str | None:
    """The instance's errors in words, with the eyes and UAV offsets they make, or ``None``."""
    parts = (sorted({f"outposts within {o.position_error:g} m" for o in instance.outposts
                     if o.position_error})
             + sorted({f"masts ±{o.mast_error:g} m" for o in instance.outposts if o.mast_error}))
    dem, nav = instance.terrain.vertical_error, instance.flight.navigation_error
    if dem:
        parts.append(f"DEM ±{dem:g} m")
    if nav.horizontal or nav.vertical:
        parts.append(f"navigation {nav.horizontal:g} m horizontal, {nav.vertical:g} m vertical")
    if not parts:
        return None
    return (", ".join(parts) + f" ({eyes} eyes for {len(instance.outposts)} outposts, "
            f"{offsets} UAV offset{'s' if offsets != 1 else ''})")


def ring_size(radius: float, spacing: float) -> int:
    """Vertices of the polygon standing for a disc of ``radius`` metres: enough that they are
    at most ``spacing`` apart on its circumscribed circle, within :data:`RING_MIN` ..
    :data:`RING_MAX`; 1 for a radius of 0."""
    if radius <= 0:
        return 1
    return int(min(max(math.ceil(2 * math.pi * radius / spacing), RING_MIN), RING_MAX))


def circumradius(radius: float, spacing: float) -> float:
    """Metres from the centre to the vertices of the polygon circumscribed about the disc."""
    n = ring_size(radius, spacing)
    return 0.0 if n == 1 else radius / math.cos(math.pi / n)


def ring(radius: float, spacing: float) -> np.ndarray:
    """``(n, 2)`` offsets (metres) of the vertices of the regular polygon circumscribed about a
    disc of ``radius``, the first due east; ``[[0, 0]]`` for a radius of 0."""
    n = ring_size(radius, spacing)
    if n == 1:
        return np.zeros((1, 2))
    angle = 2 * math.pi * np.arange(n) / n
    return circumradius(radius, spacing) * np.column_stack([np.cos(angle), np.sin(angle)])


def _spacing(terrain: Terrain) -> float:
    return float(min(terrain.dx, terrain.dy))


def uav_offsets(terrain: Terrain, errors: Errors) -> np.ndarray:
    """``(k, 2)`` horizontal offsets at which a planned segment is tested: the vertices of the
    polygon about the navigation error's disc (its boundary stands for the disc, as an
    outpost's does), or ``(0, 0)`` alone without a horizontal error."""
    return ring(errors.horizontal, _spacing(terrain))


def uav_reach(terrain: Terrain, errors: Errors) -> float:
    """Metres the UAV may stray horizontally as the polygons cover it (their circumradius)."""
    return circumradius(errors.horizontal, _spacing(terrain))


def _highest_under(terrain: Terrain, x: float, y: float, half: float) -> float:
    """The highest line-of-sight height of the nodes of every cell that meets the square of
    half-side ``half`` around ``(x, y)``: the nodes within ``half`` plus one cell of it along
    each axis (the bilinear terrain there is no higher)."""
    t = terrain
    cols = np.abs(t.x0 + np.arange(t.nx) * t.dx - x) <= half + t.dx
    rows = np.abs(t.y0 + np.arange(t.ny) * t.dy - y) <= half + t.dy
    return float(t.los_heights[np.ix_(rows, cols)].max())


def aligned_tests(vertices: int, offsets: int) -> list[tuple[int, int]]:
    """``(vertex, offset)`` pairs tested for one outpost: each vertex of its polygon (``n``,
    the first due east) with the UAV offset nearest its bearing, and each offset no vertex
    took with the vertex nearest its bearing; sorted.  Bearings are compared exactly, as
    integers (vertex ``k`` at ``k·m``, offset ``j`` at ``j·n`` on a circle of ``n·m``), ties
    to the lower index.  With one offset (no horizontal error) every vertex with it."""
    n, m = vertices, offsets
    if m == 1:
        return [(k, 0) for k in range(n)]

    def gap(k: int, j: int) -> int:
        d = abs(k * m - j * n) % (n * m)
        return min(d, n * m - d)

    pairs = {(k, min(range(m), key=lambda j: (gap(k, j), j))) for k in range(n)}
    taken = {j for _, j in pairs}
    pairs |= {(min(range(n), key=lambda k: (gap(k, j), k)), j) for j in range(m)
              if j not in taken}
    return sorted(pairs)


def outpost_eyes(terrain: Terrain, outposts: tuple[Outpost, ...], errors: Errors
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The eyes standing for every world the outposts' errors allow, and the tests to make.

    Returns
    -------
    eyes
        ``(n_eyes, 3)`` positions, metres: per outpost its position, or with a position error
        the vertices of its polygon (moved onto the DEM's edge where they lie beyond it: the
        outpost stands on the DEM), at ``H + mast + mast_error + 2 δ`` (``H``: its ground, or
        the highest ground under the polygon).
    ranges
        ``(n_eyes,)`` horizontal ranges (``inf`` = unlimited), widened by the disc's radius and
        the polygon's circumradius, so every point some position in the disc reaches is tested.
    owner
        ``(n_eyes,)`` the outpost each eye stands for.
    tests
        ``(n_tests, 2)`` ``(eye, offset)``: the UAV, shifted by offset ``j`` of
        :func:`uav_offsets`, is tested against eye ``e``: an outpost known exactly at every
        offset, a polygon's vertices by :func:`aligned_tests`.
    footprints
        ``(n_footprints, 3)`` ``(x, y, radius)`` discs the UAV's planned position must stay out
        of: an outpost's polygon widened by the UAV's own reach.
    """
    spacing = _spacing(terrain)
    shifts = len(uav_offsets(terrain, errors))
    eyes, ranges, owner, tests, footprints = [], [], [], [], []
    for k, o in enumerate(outposts):
        outer = circumradius(o.position_error, spacing)
        ground = (float(terrain.height_at(o.x, o.y)) if not o.position_error
                  else _highest_under(terrain, o.x, o.y, outer))
        z = ground + o.mast + o.mast_error + 2 * errors.dem
        reach = np.inf if o.range is None else o.range + o.position_error + outer
        first = len(eyes)
        for dx, dy in ring(o.position_error, spacing):
            # the outpost stands on the DEM: a vertex beyond its edge is moved onto it
            eyes.append((min(max(o.x + dx, terrain.x0), terrain.x1),
                         min(max(o.y + dy, terrain.y0), terrain.y1), z))
            ranges.append(reach)
            owner.append(k)
        if o.position_error:
            tests += [(first + v, j) for v, j in aligned_tests(len(eyes) - first, shifts)]
            footprints.append((o.x, o.y, outer + uav_reach(terrain, errors)))
        else:
            tests += [(first, j) for j in range(shifts)]
    return (np.array(eyes, dtype=float).reshape(-1, 3), np.array(ranges, dtype=float),
            np.array(owner, dtype=np.int64), np.array(tests, dtype=np.int64).reshape(-1, 2),
            np.array(footprints, dtype=float).reshape(-1, 3))


def _cell_slopes(terrain: Terrain) -> np.ndarray:
    """``(ny - 1, nx - 1)`` per cell a bound on the bilinear terrain's gradient (m/m): along
    each axis the steeper of the cell's two edges, combined as a vector."""
    hl = terrain.los_heights
    along_x = np.maximum(np.abs(np.diff(hl[:-1], axis=1)), np.abs(np.diff(hl[1:], axis=1)))
    along_y = np.maximum(np.abs(np.diff(hl[:, :-1], axis=0)), np.abs(np.diff(hl[:, 1:], axis=0)))
    return np.hypot(along_x / terrain.dx, along_y / terrain.dy)


def corridor_heights(terrain: Terrain, errors: Errors) -> tuple[np.ndarray, np.ndarray]:
    """``(below, above)`` grids whose bilinear surfaces bound the terrain anywhere the UAV may
    stray: ``los_heights ± r L``, with ``r`` the UAV's horizontal reach and ``L`` per node the
    steepest cell within ``r`` plus one cell diagonal of it.  Exact and conservative: from a
    point ``x`` the terrain at ``x + u`` differs by at most ``|u|`` times the steepest cell on
    the way, and every such cell is within that distance of each corner of ``x``'s cell, so the
    bilinear blend of the corners' bounds bounds it.  Without a horizontal error both are the
    DEM's ``los_heights`` itself (not copied)."""
    hl = terrain.los_heights
    if not errors.horizontal:
        return hl, hl
    reach = uav_reach(terrain, errors)
    far = reach + math.hypot(terrain.dx, terrain.dy)
    # node (i, j)'s cells within `far`: rows i - my .. i + my - 1 and columns likewise (a
    # cell's index is its lower-left node); padding repeats the border cells
    my, mx = math.ceil(far / terrain.dy) + 1, math.ceil(far / terrain.dx) + 1
    padded = np.pad(_cell_slopes(terrain), ((my, my), (mx, mx)), mode="edge")
    window = maximum_filter(padded, size=(2 * my, 2 * mx), mode="nearest")
    steepest = window[my:my + terrain.ny, mx:mx + terrain.nx]
    return hl + reach * steepest, hl - reach * steepest


def near_border(terrain: Terrain, errors: Errors) -> np.ndarray | None:
    """``(ny, nx)`` bool: nodes closer to the grid's edge than the UAV's horizontal reach (it
    could stray off the DEM there), or ``None`` without a horizontal error."""
    if not errors.horizontal:
        return None
    reach = uav_reach(terrain, errors)
    t = terrain
    x = t.x0 + np.arange(t.nx) * t.dx
    y = t.y0 + np.arange(t.ny) * t.dy
    near_x = (x - t.x0 < reach) | (t.x1 - x < reach)
    near_y = (y - t.y0 < reach) | (t.y1 - y < reach)
    return near_y[:, None] | near_x[None, :]


def in_footprints(terrain: Terrain, footprints: np.ndarray) -> np.ndarray:
    """``(ny, nx)`` bool: nodes within some footprint (inclusive)."""
    t = terrain
    x = t.x0 + np.arange(t.nx) * t.dx
    y = t.y0 + np.arange(t.ny) * t.dy
    inside = np.zeros(t.shape, dtype=bool)
    for cx, cy, radius in footprints:
        inside |= np.hypot(x[None, :] - cx, y[:, None] - cy) <= radius
    return inside
