"""The exposure surface (docs/design.md §4): per outpost the lowest visible altitude ``z_vis``, the
hidden ceiling, the floor and the flyable mask.

For a node ``p`` and outpost ``o`` (eye at ``H(o) + mast``), ``z_vis_o(p)`` is the lowest altitude
above ``p`` that ``o`` sees: ``max(H(p), required_height(eye, p))`` within the outpost's range and
``+inf`` beyond it.  Every altitude strictly below it is hidden from ``o``; at and above it the
sight line is unblocked (blocking needs terrain strictly above the line).  Hence

    ceiling c = min(H + max_agl, min_o z_vis_o) - margin,   floor f = H + clearance,

and a valid node is flyable iff ``c >= f``.  ``margin > 0`` keeps the ceiling strictly hidden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from tcover.formats.instance import FlightSpec, Outpost
from tcover.model.los import LOS_EPS, required_height, required_height_reference
from tcover.model.terrain import Terrain
from tcover.model.viewshed import in_threads


@dataclass(frozen=True)
class Exposure:
    """Exposure ceiling and flight corridor on the grid.

    Attributes
    ----------
    eyes
        ``(n_outposts, 3)`` eye positions in metres.
    ranges
        ``(n_outposts,)`` horizontal detection ranges in metres (``inf`` = unlimited).
    z_vis
        ``(n_outposts, ny, nx)`` lowest altitude each outpost sees above each node, metres.
    exposure_ceiling
        ``(ny, nx)`` ``min_o z_vis_o`` (``inf`` without outposts), metres: the exposure surface.
    ceiling
        ``(ny, nx)`` highest hidden flight altitude ``min(H + max_agl, exposure) - margin``.
    floor
        ``(ny, nx)`` lowest flight altitude ``H + clearance``.
    flyable
        ``(ny, nx)`` bool, valid nodes with ``ceiling >= floor``.
    """

    eyes: np.ndarray
    ranges: np.ndarray
    z_vis: np.ndarray
    exposure_ceiling: np.ndarray
    ceiling: np.ndarray
    floor: np.ndarray
    flyable: np.ndarray


def outpost_eyes(terrain: Terrain, outposts: tuple[Outpost, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Eye positions ``(x, y, H(x, y) + mast)`` and ranges (``inf`` when unset) of the outposts."""
    eyes = np.zeros((len(outposts), 3))
    ranges = np.full(len(outposts), np.inf)
    for k, o in enumerate(outposts):
        eyes[k] = (o.x, o.y, float(terrain.height_at(o.x, o.y)) + o.mast)
        if o.range is not None:
            ranges[k] = o.range
    return eyes, ranges


@njit(cache=True, nogil=True)
def _z_vis_rows(hl, x0, y0, dx, dy, ex, ey, ez, reach, eps, lo, hi, out):
    """``out[i, j]`` = ``z_vis`` of node ``(i, j)`` for the rows ``lo .. hi-1`` (releases the
    GIL: :func:`tcover.model.viewshed.in_threads` runs ranges of rows side by side)."""
    nx = hl.shape[1]
    for i in range(lo, hi):
        y = y0 + i * dy
        for j in range(nx):
            x = x0 + j * dx
            if math.hypot(x - ex, y - ey) > reach:
                out[i, j] = np.inf
            else:
                out[i, j] = max(hl[i, j], required_height(hl, x0, y0, dx, dy, ex, ey, ez, x, y, eps))


def z_vis_grid(terrain: Terrain, eye: np.ndarray, reach: float,
               out: np.ndarray | None = None) -> np.ndarray:
    """``z_vis`` of one outpost over the whole grid (fast kernel), metres (into ``out``, a
    ``(ny, nx)`` float64 array, when given)."""
    t = terrain
    if out is None:
        out = np.empty(t.shape)
    hl = t.los_heights
    ex, ey, ez = float(eye[0]), float(eye[1]), float(eye[2])
    x0, y0, dx, dy = float(t.x0), float(t.y0), float(t.dx), float(t.dy)
    in_threads(t.ny, lambda lo, hi: _z_vis_rows(hl, x0, y0, dx, dy, ex, ey, ez, float(reach),
                                                LOS_EPS, lo, hi, out))
    return out


def z_vis_reference(terrain: Terrain, eye, reach: float, i: int, j: int) -> float:
    """``z_vis`` of one outpost at node ``(i, j)``, by the reference rule."""
    t = terrain
    x, y = t.x0 + j * t.dx, t.y0 + i * t.dy
    if math.hypot(x - eye[0], y - eye[1]) > reach:
        return math.inf
    need = required_height_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, eye, x, y)
    return max(float(t.los_heights[i, j]), need)


def compute_exposure(terrain: Terrain, outposts: tuple[Outpost, ...],
                     flight: FlightSpec) -> Exposure:
    """The exposure ceiling, floor and flyable mask for these outposts and flight limits."""
    eyes, ranges = outpost_eyes(terrain, outposts)
    # One (ny, nx) grid per outpost, filled in place (no list of grids stacked into a copy).
    z_vis = np.empty((len(outposts),) + terrain.shape)
    for k in range(len(outposts)):
        z_vis_grid(terrain, eyes[k], ranges[k], out=z_vis[k])
    exposure_ceiling = z_vis.min(axis=0) if outposts else np.full(terrain.shape, np.inf)
    h = terrain.heights
    # ceiling = min(H + max_agl, exposure) - margin, computed in place (same operations).
    ceiling = h + flight.max_agl
    np.minimum(ceiling, exposure_ceiling, out=ceiling)
    ceiling -= flight.margin
    floor = h + flight.clearance
    with np.errstate(invalid="ignore"):
        flyable = terrain.valid & (ceiling >= floor)
    return Exposure(eyes=eyes, ranges=ranges, z_vis=z_vis, exposure_ceiling=exposure_ceiling,
                    ceiling=ceiling, floor=floor, flyable=flyable)
