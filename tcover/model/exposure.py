"""The exposure surface (docs/design.md §4): per outpost the lowest visible altitude ``z_vis``, the
hidden ceiling, the floor and the flyable mask.

For a node ``p`` and outpost ``o`` (eye at ``H(o) + mast``), ``z_vis_o(p)`` is the lowest altitude
above ``p`` that ``o`` sees: ``max(H(p), required_height(eye, p))`` within the outpost's range and
``+inf`` beyond it.  Every altitude strictly below it is hidden from ``o``; at and above it the
sight line is unblocked (blocking needs terrain strictly above the line).  Hence

    ceiling c = min(H + max_agl, min_o z_vis_o) - margin,   floor f = H + clearance,

and a valid node is flyable iff ``c >= f``.  ``margin > 0`` keeps the ceiling strictly hidden.
With stated errors (docs/design.md §18, :mod:`tcover.model.uncertainty`) each outpost is its
eyes, ``z_vis_o`` the lowest over its tests (an eye, the UAV shifted by an offset), less the
vertical allowance ``a``; the floor is ``a`` higher, ``max_agl`` ``a`` lower, and the footprints and the
border strip the UAV may stray across are not flyable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from tcover.formats.instance import FlightSpec, Outpost
from tcover.model.los import LOS_EPS, required_height, required_height_reference
from tcover.model.terrain import Terrain
from tcover.model.uncertainty import (
    EXACT,
    Errors,
    corridor_heights,
    in_footprints,
    near_border,
    outpost_eyes,
    uav_offsets,
)
from tcover.model.viewshed import in_threads


@dataclass(frozen=True)
class Exposure:
    """Exposure ceiling and flight corridor on the grid, for every world the instance's errors
    allow (:mod:`tcover.model.uncertainty`; with none, the nominal world).

    Attributes
    ----------
    eyes
        ``(n_eyes, 3)`` eye positions in metres: one per outpost, or its polygon's vertices.
    ranges
        ``(n_eyes,)`` horizontal detection ranges in metres (``inf`` = unlimited).
    eye_outpost
        ``(n_eyes,)`` the outpost each eye stands for.
    tests
        ``(n_tests, 2)`` ``(eye, offset)`` pairs every point is tested for.
    footprints
        ``(n, 3)`` ``(x, y, radius)`` discs, metres, no flight may enter.
    offsets
        ``(k, 2)`` horizontal offsets, metres, at which segments are tested (``(0, 0)`` alone
        without a horizontal error).
    allowance
        Metres by which every point is tested higher (the DEM's and the navigation's vertical
        errors); the floor is that much higher and ``max_agl`` that much lower.
    corridor_below, corridor_above
        ``(ny, nx)`` grids whose bilinear surfaces the corridor's floor and ``max_agl`` are
        measured from (the DEM's line-of-sight heights without a horizontal error).
    z_vis
        ``(n_outposts, ny, nx)`` lowest planned altitude above each node at which some allowed
        world of each outpost sees the UAV, metres.
    exposure_ceiling
        ``(ny, nx)`` ``min_o z_vis_o`` (``inf`` without outposts), metres: the exposure surface.
    ceiling
        ``(ny, nx)`` highest hidden flight altitude ``min(H + max_agl - a, exposure) - margin``.
    floor
        ``(ny, nx)`` lowest flight altitude ``H + clearance + a``.
    flyable
        ``(ny, nx)`` bool, valid nodes with ``ceiling >= floor`` outside every footprint.
    """

    eyes: np.ndarray
    ranges: np.ndarray
    eye_outpost: np.ndarray
    tests: np.ndarray
    footprints: np.ndarray
    offsets: np.ndarray
    allowance: float
    corridor_below: np.ndarray
    corridor_above: np.ndarray
    z_vis: np.ndarray
    exposure_ceiling: np.ndarray
    ceiling: np.ndarray
    floor: np.ndarray
    flyable: np.ndarray


@njit(cache=True)
def _ground(hl, x0, y0, dx, dy, x, y):
    """The bilinear line-of-sight terrain at ``(x, y)``, clamped into the grid."""
    ny, nx = hl.shape
    u = min(max((x - x0) / dx, 0.0), nx - 1.0)
    v = min(max((y - y0) / dy, 0.0), ny - 1.0)
    j, i = min(int(u), nx - 2), min(int(v), ny - 2)
    p, q = u - j, v - i
    return ((1 - q) * ((1 - p) * hl[i, j] + p * hl[i, j + 1])
            + q * ((1 - p) * hl[i + 1, j] + p * hl[i + 1, j + 1]))


@njit(cache=True, nogil=True)
def _z_vis_rows(hl, x0, y0, dx, dy, ex, ey, ez, reach, eps, ox, oy, lo, hi, out):
    """``out[i, j]`` = ``z_vis`` at node ``(i, j)`` shifted by ``(ox, oy)`` metres, for the rows
    ``lo .. hi-1`` (releases the GIL: :func:`tcover.model.viewshed.in_threads` runs ranges of
    rows side by side)."""
    nx = hl.shape[1]
    shifted = ox != 0.0 or oy != 0.0
    for i in range(lo, hi):
        y = y0 + i * dy + oy
        for j in range(nx):
            x = x0 + j * dx + ox
            if math.hypot(x - ex, y - ey) > reach:
                out[i, j] = np.inf
            else:
                ground = _ground(hl, x0, y0, dx, dy, x, y) if shifted else hl[i, j]
                out[i, j] = max(ground, required_height(hl, x0, y0, dx, dy, ex, ey, ez, x, y,
                                                        eps))


def z_vis_grid(terrain: Terrain, eye: np.ndarray, reach: float,
               out: np.ndarray | None = None, offset: tuple[float, float] = (0.0, 0.0)
               ) -> np.ndarray:
    """``z_vis`` of one eye over the whole grid (fast kernel), metres, at every node shifted
    by ``offset`` (into ``out``, a ``(ny, nx)`` float64 array, when given)."""
    t = terrain
    if out is None:
        out = np.empty(t.shape)
    hl = t.los_heights
    ex, ey, ez = float(eye[0]), float(eye[1]), float(eye[2])
    x0, y0, dx, dy = float(t.x0), float(t.y0), float(t.dx), float(t.dy)
    ox, oy = float(offset[0]), float(offset[1])
    in_threads(t.ny, lambda lo, hi: _z_vis_rows(hl, x0, y0, dx, dy, ex, ey, ez, float(reach),
                                                LOS_EPS, ox, oy, lo, hi, out))
    return out


def z_vis_reference(terrain: Terrain, eye, reach: float, i: int, j: int) -> float:
    """``z_vis`` of one outpost at node ``(i, j)``, by the reference rule."""
    t = terrain
    x, y = t.x0 + j * t.dx, t.y0 + i * t.dy
    if math.hypot(x - eye[0], y - eye[1]) > reach:
        return math.inf
    need = required_height_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, eye, x, y)
    return max(float(t.los_heights[i, j]), need)


def _outpost_z_vis(terrain: Terrain, eyes: np.ndarray, ranges: np.ndarray, tests: np.ndarray,
                   offsets: np.ndarray, out: np.ndarray) -> None:
    """Into ``out``: the lowest ``z_vis`` over one outpost's tests ``(eye, offset)``."""
    scratch = None
    for e, j in tests:
        if scratch is None:
            z_vis_grid(terrain, eyes[e], ranges[e], out=out, offset=offsets[j])
            scratch = np.empty(terrain.shape)
        else:
            np.minimum(out, z_vis_grid(terrain, eyes[e], ranges[e], out=scratch,
                                       offset=offsets[j]), out=out)


def compute_exposure(terrain: Terrain, outposts: tuple[Outpost, ...], flight: FlightSpec,
                     errors: Errors = EXACT) -> Exposure:
    """The exposure ceiling, floor and flyable mask for these outposts and flight limits, in
    every world ``errors`` allow (the nominal world by default)."""
    eyes, ranges, owner, tests, footprints = outpost_eyes(terrain, outposts, errors)
    offsets = uav_offsets(terrain, errors)
    # One (ny, nx) grid per outpost, filled in place (no list of grids stacked into a copy).
    z_vis = np.empty((len(outposts),) + terrain.shape)
    for k in range(len(outposts)):
        _outpost_z_vis(terrain, eyes, ranges, tests[owner[tests[:, 0]] == k], offsets, z_vis[k])
    z_vis -= errors.allowance
    exposure_ceiling = z_vis.min(axis=0) if outposts else np.full(terrain.shape, np.inf)
    corridor_below, corridor_above = corridor_heights(terrain, errors)
    # the nodes' floor and max_agl: the DEM's heights (NaN at nodata), or with a horizontal
    # error the corridor's bounds (one computation for both)
    below, above = ((corridor_below, corridor_above) if errors.horizontal
                    else (terrain.heights, terrain.heights))
    # ceiling = min(H + max_agl - a, exposure) - margin, computed in place (same operations).
    ceiling = above + flight.max_agl
    ceiling -= errors.allowance
    np.minimum(ceiling, exposure_ceiling, out=ceiling)
    ceiling -= flight.margin
    floor = below + flight.clearance
    floor += errors.allowance
    with np.errstate(invalid="ignore"):
        flyable = terrain.valid & (ceiling >= floor)
    if len(footprints):
        flyable &= ~in_footprints(terrain, footprints)
    border = near_border(terrain, errors)
    if border is not None:
        flyable &= ~border
    return Exposure(eyes=eyes, ranges=ranges, eye_outpost=owner, tests=tests,
                    footprints=footprints,
                    offsets=offsets, allowance=errors.allowance, corridor_below=corridor_below,
                    corridor_above=corridor_above, z_vis=z_vis, exposure_ceiling=exposure_ceiling,
                    ceiling=ceiling, floor=floor, flyable=flyable)
