"""Exact hiddenness of straight flight segments: every point of them, not samples.

A UAV flies straight 3D segments ``P(s) = A + s (B - A)``, ``s`` in ``[0, 1]``.  A segment is
*hidden with raise* ``r`` iff for every ``s`` and every outpost whose horizontal range reaches
``P(s)``, the sight line from the outpost's eye to ``P(s) + (0, 0, r)`` is blocked by the
line-of-sight rule of docs/design.md §3 (some grid-line crossing strictly inside the sight line,
``t`` in ``(eps, 1 - eps)``, with the terrain on that grid line strictly above it).  It is *in
the corridor* iff every point is at least ``clearance`` and at most ``max_agl`` above the
bilinear terrain.  Both are decided along the whole segment, not at samples:

* **Range.**  The points within an outpost's range ``R`` form one interval of ``s`` (the roots
  of a quadratic); only that interval needs to be blocked.
* **Blocking.**  Take one grid line ``x = x_j`` (the ``y`` lines are the same with the axes
  swapped).  With ``D(s) = P_x(s) - e_x`` and ``w = x_j - e_x``, the sight line crosses it at
  ``t = w / D(s)``, at fractional row ``f(s) = F(s) / D(s)`` with ``F`` linear in ``s``.  While
  the crossing stays between two grid nodes ``i`` and ``i + 1`` (a *piece*), the terrain there
  minus the sight line's height, times ``D(s)``, is a linear function ``G(s)``; the line blocks
  exactly where ``sign(w) G(s) > 0``.  Piece ends (``f(s)`` integer) and the ends of the
  crossing's validity (``t = eps`` or ``1 - eps``) are roots of linear functions too.  So every
  grid line blocks on a union of intervals whose ends are found exactly, and the segment is
  hidden iff these intervals cover the in-range interval.
* **Corridor.**  Between the grid lines the segment crosses, it stays in one cell, where the
  bilinear terrain along it is a quadratic in ``s``; its distance to the segment's height is
  checked against the clearance and ``max_agl`` at its exact minimum.

Two implementations of that one rule:

* :func:`exposed_parameter_reference` and :func:`corridor_violation_reference` — plain numpy:
  every grid line and every piece, intervals collected, sorted and swept.  The verifier uses
  them.
* :func:`hidden_segments` (numba, parallel over segments) — a greedy cover: at the current
  ``s`` walk the sight line from the far end until a grid line blocks, follow that line's
  blocking piece by piece to where it ends, continue from there.  It never claims more than
  the reference (tests compare them), and typically needs one or two walks per segment.

Floating point: all decisions lean to *exposed*.  The build tests segments raised by
``margin - RAISE_SLACK`` (graph nodes sit exactly ``margin`` below the lowest visible altitude, so
raising them by the full margin would put them on it), widens each range by ``RANGE_SLACK``, and
allows the corridor ``CORRIDOR_SLACK``: each slack is a micrometre or less, far below any
physical tolerance, and far above the rounding of the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tcover.model.los import LOS_EPS
from tcover.model.viewshed import in_threads

#: Metres less than the margin by which the build raises a segment before testing it.
RAISE_SLACK = 1e-6
#: Metres by which an outpost's detection range is widened (points just beyond count as in it).
RANGE_SLACK = 1e-6
#: Metres a segment may dip below the floor or rise above ``max_agl`` (rounding only).
CORRIDOR_SLACK = 1e-9
#: Greedy-cover steps after which a segment is declared exposed (never reached in practice).
MAX_STEPS = 10_000


def raise_for(margin: float, slack: float = RAISE_SLACK) -> float:
    """Metres a segment is raised for the margin test: ``margin - slack`` (at most half less)."""
    return margin - min(slack, margin / 2)


# --------------------------------------------------------------------------------------------
# Shared closed forms


@njit(cache=True)
def range_interval(ax, ay, bx, by, ex, ey, reach):
    """``(lo, hi)``: the parameters ``s`` in ``[0, 1]`` of the points of ``A → B`` within the
    horizontal distance ``reach`` of ``(ex, ey)``; ``lo > hi`` when there are none."""
    if reach == np.inf:
        return 0.0, 1.0
    ux, uy = bx - ax, by - ay
    px, py = ax - ex, ay - ey
    qa = ux * ux + uy * uy
    qb = 2.0 * (ux * px + uy * py)
    qc = px * px + py * py - reach * reach
    if qa == 0.0:
        return (0.0, 1.0) if qc <= 0.0 else (1.0, 0.0)
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return 1.0, 0.0
    root = math.sqrt(disc)
    q = -0.5 * (qb + root) if qb >= 0.0 else -0.5 * (qb - root)  # no cancellation
    r1 = q / qa
    r2 = qc / q if q != 0.0 else r1
    return max(min(r1, r2), 0.0), min(max(r1, r2), 1.0)


# --------------------------------------------------------------------------------------------
# Fast kernels (numba): a greedy cover of the in-range interval by blocking grid lines.


@njit(cache=True, inline="always")
def _lines_between(a, b, origin, step, n):
    """Grid lines ``origin + k*step`` that may lie between ``a`` and ``b`` (one extra either
    side for rounding), ordered from ``b`` towards ``a``: first index, direction, count."""
    lo = max(int(math.floor((min(a, b) - origin) / step)) - 1, 0)
    hi = min(int(math.floor((max(a, b) - origin) / step)) + 2, n - 1)
    if hi < lo:
        return 0, 1, 0
    if b > a:
        return hi, -1, hi - lo + 1
    return lo, 1, hi - lo + 1


@njit(cache=True)
def _line_block_end(hl, j, i, s, w, sig, d0, d1, f0, f1, ez, z0, z1, eps):
    """How far line ``j`` keeps blocking from ``s`` on (its crossing in piece ``i`` at ``s``).

    Returns ``e``: the line blocks every point of ``[s, e)``; ``e == s`` if it does not block
    at ``s``.  Follows the crossing from piece to piece (the terrain on the line is continuous,
    so blocking carries over a node) until ``sign(w) G`` reaches 0 or the crossing leaves
    ``t`` in ``(eps, 1 - eps)`` or the grid.
    """
    ny = hl.shape[0]
    aw = abs(w)
    sd0, sd1 = sig * d0, sig * d1
    valid_end = math.inf  # where sign(w) D(s) leaves (|w| / (1 - eps), |w| / eps)
    if sd1 > 0.0:
        valid_end = (aw / eps - sd0) / sd1
    elif sd1 < 0.0:
        valid_end = (aw / (1.0 - eps) - sd0) / sd1
    direction = f1 * d0 - f0 * d1  # the sign of df/ds, constant along the segment
    cur = s
    while True:
        h0 = hl[i, j]
        dh = hl[i + 1, j] - h0
        c = h0 - ez
        g0 = c * d0 + (f0 - i * d0) * dh - w * z0
        g1 = c * d1 + (f1 - i * d1) * dh - w * z1
        if sig * (g0 + g1 * cur) <= 0.0:
            return cur
        end = valid_end
        if sig * g1 < 0.0:
            end = min(end, -g0 / g1)
        # where the crossing reaches the node ending this piece: f(s) = k, i.e. F - k D = 0
        # (a root behind cur means f never gets there, unless rounding already put it there)
        exit_at = math.inf
        if direction != 0.0:
            k = i + 1 if direction > 0.0 else i
            den = f1 - k * d1
            root = -(f0 - k * d0) / den if den != 0.0 else -math.inf
            if root > cur:
                exit_at = root
            else:
                f = (f0 + f1 * cur) / (d0 + d1 * cur)
                if (f >= k) if direction > 0.0 else (f <= k):
                    exit_at = cur
        if exit_at >= end:
            return end
        nxt = i + 1 if direction > 0.0 else i - 1
        if nxt < 0 or nxt > ny - 2:
            return exit_at
        i = nxt
        cur = exit_at


@njit(cache=True)
def _block_end_on_x_lines(hl, x0, y0, dx, dy, ex, ey, ez, ax, ay, az, bx, by, bz, s, eps):
    """The farthest ``e`` such that one ``x = x_j`` line blocks all of ``[s, e)``, looking at
    the lines from the sight line's far end towards the eye and stopping at the first that
    makes progress; ``s`` if none blocks at ``s``."""
    ny, nx = hl.shape
    d0, d1 = ax - ex, bx - ax
    d = d0 + d1 * s
    best = s
    if d == 0.0:
        return best
    z0, z1 = az - ez, bz - az
    ey0 = ey - y0
    first, step, count = _lines_between(ex, ex + d, x0, dx, nx)
    j = first
    for _ in range(count):
        w = x0 + j * dx - ex
        if w != 0.0:
            sig = 1.0 if w > 0.0 else -1.0
            aw = abs(w)
            sd = sig * d
            if aw / (1.0 - eps) < sd < aw / eps:
                f0 = (ey0 * d0 + w * (ay - ey)) / dy
                f1 = (ey0 * d1 + w * (by - ay)) / dy
                i = min(max(int(math.floor((f0 + f1 * s) / d)), 0), ny - 2)
                e = _line_block_end(hl, j, i, s, w, sig, d0, d1, f0, f1, ez, z0, z1, eps)
                if e > best:
                    return e
        j += step
    return best


@njit(cache=True)
def outpost_hides_segment(hl, x0, y0, dx, dy, ex, ey, ez, reach, ax, ay, az, bx, by, bz, eps):
    """Whether every in-range point of ``A → B`` is blocked from the eye (module docstring)."""
    return _outpost_hides(hl, np.ascontiguousarray(hl.T), x0, y0, dx, dy, ex, ey, ez, reach, ax,
                          ay, az, bx, by, bz, eps)


@njit(cache=True)
def _outpost_hides(hl, hlT, x0, y0, dx, dy, ex, ey, ez, reach, ax, ay, az, bx, by, bz, eps):
    """:func:`outpost_hides_segment` with ``hlT``, ``hl``'s transpose as a C-contiguous copy:
    the y-lines are then walked on the same array layout as the x-lines, and numba compiles
    one specialisation of the walk instead of two (``hl.T`` has another layout)."""
    lo, hi = range_interval(ax, ay, bx, by, ex, ey, reach)
    if lo > hi:
        return True
    s = lo
    for _ in range(MAX_STEPS):
        e = _block_end_on_x_lines(hl, x0, y0, dx, dy, ex, ey, ez, ax, ay, az, bx, by, bz, s, eps)
        if e <= s:
            e = _block_end_on_x_lines(hlT, y0, x0, dy, dx, ey, ex, ez, ay, ax, az, by, bx, bz,
                                      s, eps)
        if e <= s:
            return False
        if e > hi:
            return True
        s = e
    return False


@njit(cache=True, inline="always")
def _quadratic_min(q0, q1, q2, s0, s1):
    """Minimum of ``q0 + q1 s + q2 s²`` over ``[s0, s1]``."""
    low = min(q0 + s0 * (q1 + s0 * q2), q0 + s1 * (q1 + s1 * q2))
    if q2 > 0.0:
        vertex = -q1 / (2.0 * q2)
        if s0 < vertex < s1:
            low = min(low, q0 + vertex * (q1 + vertex * q2))
    return low


@njit(cache=True)
def _cell_breaks(a, b, origin, step, n):
    """Parameters in ``(0, 1)``, ascending, where ``a + s (b - a)`` crosses a grid line.

    ``s`` is monotone in the line index (each step of the arithmetic rounds monotonically), so
    walking the lines from ``a`` towards ``b`` gives the parameters in order, with no sort."""
    if a == b:
        return np.empty(0)
    first, _, count = _lines_between(a, b, origin, step, n)
    out = np.empty(count)
    m = 0
    for k in range(count - 1, -1, -1):  # _lines_between orders the lines from b towards a
        s = (origin + (first - k if b > a else first + k) * step - a) / (b - a)
        if 0.0 < s < 1.0:
            out[m] = s
            m += 1
    return out[:m]


@njit(cache=True)
def segment_in_corridor(hl, x0, y0, dx, dy, ax, ay, az, bx, by, bz, clearance, max_agl, slack):
    """Whether every point of ``A → B`` is within ``[clearance, max_agl]`` above the bilinear
    terrain, up to ``slack`` metres (module docstring)."""
    ny, nx = hl.shape
    # The cells along the segment: between consecutive breaks of the merged, ascending
    # x-line and y-line crossings, from 0 to 1.
    xs = _cell_breaks(ax, bx, x0, dx, nx)
    ys = _cell_breaks(ay, by, y0, dy, ny)
    ux, uy, uz = bx - ax, by - ay, bz - az
    i_x = 0
    i_y = 0
    s0 = 0.0
    for _ in range(xs.size + ys.size + 1):
        if i_x < xs.size and (i_y >= ys.size or xs[i_x] <= ys[i_y]):
            s1 = xs[i_x]
            i_x += 1
        elif i_y < ys.size:
            s1 = ys[i_y]
            i_y += 1
        else:
            s1 = 1.0
        mid = 0.5 * (s0 + s1)
        j = min(max(int(math.floor((ax + mid * ux - x0) / dx)), 0), nx - 2)
        i = min(max(int(math.floor((ay + mid * uy - y0) / dy)), 0), ny - 2)
        u0, u1 = (ax - (x0 + j * dx)) / dx, ux / dx
        v0, v1 = (ay - (y0 + i * dy)) / dy, uy / dy
        h00 = hl[i, j]
        a1 = hl[i, j + 1] - h00
        a2 = hl[i + 1, j] - h00
        a3 = hl[i + 1, j + 1] - hl[i, j + 1] - hl[i + 1, j] + h00
        g0 = h00 + a1 * u0 + a2 * v0 + a3 * u0 * v0
        g1 = a1 * u1 + a2 * v1 + a3 * (u0 * v1 + u1 * v0)
        g2 = a3 * u1 * v1
        # above the floor: az + s uz - ground(s) - clearance >= 0
        if _quadratic_min(az - g0 - clearance, uz - g1, -g2, s0, s1) < -slack:
            return False
        # below max_agl: ground(s) + max_agl - az - s uz >= 0
        if _quadratic_min(g0 + max_agl - az, g1 - uz, g2, s0, s1) < -slack:
            return False
        s0 = s1
    return True


@njit(cache=True)
def _enters_footprint(footprints, ax, ay, bx, by):
    """Whether ``A → B`` comes within some footprint's radius (its horizontal projection)."""
    for f in range(footprints.shape[0]):
        lo, hi = range_interval(ax, ay, bx, by, footprints[f, 0], footprints[f, 1],
                                footprints[f, 2])
        if lo <= hi:
            return True
    return False


@njit(cache=True, nogil=True)
def _segments_hidden(hl, hlT, below, above, one_grid, x0, y0, dx, dy, a, b, eyes, reach,
                     tests, footprints, offsets, clearance, max_agl, raise_by, eps, slack, out, lo, hi):
    """``out[k]`` for the segments ``lo .. hi-1`` (releases the GIL:
    :func:`tcover.model.viewshed.in_threads` runs ranges of segments side by side);
    ``one_grid``: the floor and ``max_agl`` are measured from the same grid, ``below``."""
    for k in range(lo, hi):
        ax, ay, az, bx, by, bz = a[k, 0], a[k, 1], a[k, 2], b[k, 0], b[k, 1], b[k, 2]
        if one_grid:
            ok = segment_in_corridor(below, x0, y0, dx, dy, ax, ay, az, bx, by, bz, clearance,
                                     max_agl, slack)
        else:
            ok = (segment_in_corridor(below, x0, y0, dx, dy, ax, ay, az, bx, by, bz, clearance,
                                      np.inf, slack)
                  and segment_in_corridor(above, x0, y0, dx, dy, ax, ay, az, bx, by, bz,
                                          -np.inf, max_agl, slack))
        if ok and footprints.shape[0]:
            ok = not _enters_footprint(footprints, ax, ay, bx, by)
        t = 0
        while ok and t < tests.shape[0]:
            o, s = tests[t, 0], tests[t, 1]
            ox, oy = offsets[s, 0], offsets[s, 1]
            ok = _outpost_hides(hl, hlT, x0, y0, dx, dy, eyes[o, 0], eyes[o, 1], eyes[o, 2],
                                reach[o], ax + ox, ay + oy, az + raise_by, bx + ox, by + oy,
                                bz + raise_by, eps)
            t += 1
        out[k] = ok


def hidden_segments(terrain, exposure, flight, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(k,)`` bool: whether each straight segment ``a[k] → b[k]`` (``(k, 3)`` metres, end
    points inside the grid) is in the corridor and hidden even ``margin + allowance -
    RAISE_SLACK`` higher, at every point, in every test of the exposure's (an eye, the segment
    shifted by an offset: docs/design.md §18), and stays out of its footprints.

    Parameters
    ----------
    terrain
        The :class:`~tcover.model.terrain.Terrain`.
    exposure
        Its :class:`~tcover.model.exposure.Exposure` (eyes, ranges, tests, offsets,
        footprints, the vertical allowance and the corridor's grids).
    flight
        The instance's :class:`~tcover.formats.instance.FlightSpec` (clearance, max_agl, margin).
    a, b
        Segment end points, metres.
    """
    a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 3)
    if len(a) == 0:
        return np.zeros(0, dtype=bool)
    t = terrain
    hl = np.ascontiguousarray(t.los_heights, dtype=np.float64)
    hlT = np.ascontiguousarray(hl.T)
    one_grid = exposure.corridor_above is exposure.corridor_below
    below = np.ascontiguousarray(exposure.corridor_below, dtype=np.float64)
    above = below if one_grid else np.ascontiguousarray(exposure.corridor_above, dtype=np.float64)
    x0, y0, dx, dy = float(t.x0), float(t.y0), float(t.dx), float(t.dy)
    eyes = np.ascontiguousarray(exposure.eyes, dtype=np.float64)
    reach = np.ascontiguousarray(exposure.ranges + RANGE_SLACK, dtype=np.float64)
    tests = np.ascontiguousarray(exposure.tests, dtype=np.int64).reshape(-1, 2)
    footprints = np.ascontiguousarray(exposure.footprints, dtype=np.float64).reshape(-1, 3)
    offsets = np.ascontiguousarray(exposure.offsets, dtype=np.float64).reshape(-1, 2)
    allowance = float(exposure.allowance)
    clearance = float(flight.clearance) + allowance
    max_agl = float(flight.max_agl) - allowance
    raise_by = float(raise_for(flight.margin + allowance))
    out = np.empty(a.shape[0], dtype=np.bool_)
    in_threads(a.shape[0], lambda lo, hi: _segments_hidden(
        hl, hlT, below, above, one_grid, x0, y0, dx, dy, a, b, eyes, reach, tests, footprints,
        offsets, clearance, max_agl, raise_by, LOS_EPS, CORRIDOR_SLACK, out, lo, hi))
    return out


@njit(cache=True, nogil=True)
def _world_checks(hl, hlT, x0, y0, dx, dy, a, b, eyes, reach, clearance, max_agl, eps, slack,
                  seen, outside, lo, hi):
    """For the segments ``lo .. hi-1``: ``seen[k]`` whether some eye sees a point of it (no
    raise), ``outside[k]`` whether it leaves the corridor."""
    for k in range(lo, hi):
        outside[k] = not segment_in_corridor(hl, x0, y0, dx, dy, a[k, 0], a[k, 1], a[k, 2],
                                             b[k, 0], b[k, 1], b[k, 2], clearance, max_agl, slack)
        hidden = True
        o = 0
        while hidden and o < eyes.shape[0]:
            hidden = _outpost_hides(hl, hlT, x0, y0, dx, dy, eyes[o, 0], eyes[o, 1], eyes[o, 2],
                                    reach[o], a[k, 0], a[k, 1], a[k, 2], b[k, 0], b[k, 1],
                                    b[k, 2], eps)
            o += 1
        seen[k] = not hidden


def segments_in_world(hl: np.ndarray, x0: float, y0: float, dx: float, dy: float,
                      a: np.ndarray, b: np.ndarray, eyes: np.ndarray, ranges: np.ndarray,
                      clearance: float, max_agl: float) -> tuple[np.ndarray, np.ndarray]:
    """``(seen, outside)``, ``(k,)`` bool each: whether each segment ``a[k] → b[k]`` is seen
    at some point by some eye (exactly, no margin; the kernel never claims a segment hidden
    that the reference sees) and whether it leaves ``[clearance, max_agl]`` above the bilinear
    terrain ``hl`` — one world of ``tcover risk``."""
    a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 3)
    hl = np.ascontiguousarray(hl, dtype=np.float64)
    hlT = np.ascontiguousarray(hl.T)
    eyes = np.ascontiguousarray(eyes, dtype=np.float64).reshape(-1, 3)
    reach = np.ascontiguousarray(ranges, dtype=np.float64) + RANGE_SLACK
    seen = np.zeros(len(a), dtype=np.bool_)
    outside = np.zeros(len(a), dtype=np.bool_)
    in_threads(len(a), lambda lo, hi: _world_checks(
        hl, hlT, float(x0), float(y0), float(dx), float(dy), a, b, eyes, reach,
        float(clearance), float(max_agl), LOS_EPS, CORRIDOR_SLACK, seen, outside, lo, hi))
    return seen, outside


# --------------------------------------------------------------------------------------------
# Plain reference (numpy): every grid line, every piece, intervals swept.


def _where_positive(c0, c1, lo, hi, lo_open, hi_open, strict):
    """Elementwise: where ``c0 + c1 s >= 0`` (``> 0`` when ``strict``) within the interval from
    ``lo`` to ``hi`` (each end open where its flag says so).  Returns the new ends and their
    flags; an empty result has ``lo' > hi'``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        root = -c0 / c1
    cut_lo = (c1 > 0) & (root >= lo)
    cut_hi = (c1 < 0) & (root <= hi)
    new_lo = np.where(cut_lo, root, lo)
    new_hi = np.where(cut_hi, root, hi)
    # a root equal to an end that is already open stays open; a strict root is open itself
    new_lo_open = np.where(cut_lo, strict | ((root == lo) & lo_open), lo_open)
    new_hi_open = np.where(cut_hi, strict | ((root == hi) & hi_open), hi_open)
    never = (c1 == 0) & ((c0 <= 0) if strict else (c0 < 0))
    return (np.where(never, np.inf, new_lo), np.where(never, -np.inf, new_hi),
            new_lo_open, new_hi_open)


def _blocked_intervals_reference(hl, x0, y0, dx, dy, eye, a, b, lo, hi, eps):
    """``(starts, ends, start_open, end_open)`` of the parameter intervals on which some
    ``x = x_j`` line blocks the sight line from ``eye`` to ``a + s (b - a)`` (within
    ``[lo, hi]``).  Blocking is strict, as the rule says: the crossing strictly inside the sight
    line and the terrain strictly above it, so the ends those conditions make are open; the
    ends of a piece (a grid node) are closed."""
    ny, nx = hl.shape
    ex, ey, ez = eye
    ax, ay, az = a
    bx, by, bz = b
    j = np.arange(nx)
    w = x0 + j * dx - ex
    near = (w != 0) & (x0 + j * dx >= min(ex, ax, bx) - dx) & (x0 + j * dx <= max(ex, ax, bx) + dx)
    j, w = j[near], w[near]
    sig, aw = np.sign(w), np.abs(w)
    d0, d1 = ax - ex, bx - ax
    closed = np.zeros(j.size, dtype=bool)
    lo_all, hi_all = np.full(j.size, lo), np.full(j.size, hi)
    # the crossing lies strictly inside the sight line: t = w / D(s) in (eps, 1 - eps)
    valid = _where_positive(sig * d0 - aw / (1 - eps), sig * d1, lo_all, hi_all, closed, closed,
                            True)
    valid = _where_positive(aw / eps - sig * d0, -sig * d1, *valid, True)
    valid_lo, valid_hi, valid_lo_open, valid_hi_open = valid
    f0 = ((ey - y0) * d0 + w * (ay - ey)) / dy
    f1 = ((ey - y0) * d1 + w * (by - ay)) / dy
    with np.errstate(divide="ignore", invalid="ignore"):
        f_lo = (f0 + f1 * valid_lo) / (d0 + d1 * valid_lo)
        f_hi = (f0 + f1 * valid_hi) / (d0 + d1 * valid_hi)
    ok = (valid_lo <= valid_hi) & np.isfinite(f_lo) & np.isfinite(f_hi)
    f_lo, f_hi = np.where(ok, f_lo, 0.0), np.where(ok, f_hi, 0.0)
    first = np.clip(np.floor(np.minimum(f_lo, f_hi)), 0, ny - 2).astype(np.int64)
    last = np.clip(np.floor(np.maximum(f_lo, f_hi)), 0, ny - 2).astype(np.int64)
    parts = []
    for k in range(int((last - first)[ok].max(initial=-1)) + 1):
        i = first + k
        m = ok & (i <= last)
        if not m.any():
            continue
        jj, ii, s_w = j[m], i[m], sig[m]
        h0 = hl[ii, jj]
        dh = hl[ii + 1, jj] - h0
        g0 = (h0 - ez) * d0 + (f0[m] - ii * d0) * dh - w[m] * (az - ez)
        g1 = (h0 - ez) * d1 + (f1[m] - ii * d1) * dh - w[m] * (bz - az)
        piece = valid_lo[m], valid_hi[m], valid_lo_open[m], valid_hi_open[m]
        # f >= i and f <= i + 1, except at the grid's first and last node, where a crossing
        # of an in-grid sight line is on the node and only rounding can put it a hair beyond
        # (a sight line along the border line): that piece is extended, as the kernel does
        first_piece, last_piece = ii == 0, ii == ny - 2
        for c0, c1, strict in ((np.where(first_piece, np.inf, s_w * (f0[m] - ii * d0)),
                                np.where(first_piece, 0.0, s_w * (f1[m] - ii * d1)), False),
                               (np.where(last_piece, np.inf, s_w * ((ii + 1) * d0 - f0[m])),
                                np.where(last_piece, 0.0, s_w * ((ii + 1) * d1 - f1[m])),
                                False),
                               (s_w * g0, s_w * g1, True)):                           # blocked
            piece = _where_positive(c0, c1, *piece, strict)
        p_lo, p_hi, p_lo_open, p_hi_open = piece
        keep = (p_lo < p_hi) | ((p_lo == p_hi) & ~p_lo_open & ~p_hi_open)
        parts.append(tuple(v[keep] for v in piece))
    if not parts:
        return np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(4))


def _first_uncovered(lo, hi, starts, ends, start_open, end_open):
    """The first ``s`` of ``[lo, hi]`` (closed; a single point when ``lo == hi``) that no
    interval covers, or ``None`` when they cover all of it.  An open end does not cover its
    own point, so a point where the blocking only touches zero (the terrain exactly on the
    sight line) is uncovered: decisions lean to exposed."""
    covered, included = lo, False  # everything before `covered` is covered; `included`: it too
    for k in np.lexsort((start_open, starts)):  # by start, a closed start before an open one
        if starts[k] > covered or (starts[k] == covered and start_open[k] and not included):
            return covered
        if ends[k] > covered:
            covered, included = ends[k], not end_open[k]
        elif ends[k] == covered:
            included = included or not end_open[k]
        if covered >= hi and included:
            return None
    return covered


def exposed_parameter_reference(hl, x0, y0, dx, dy, a, b, eye, reach, eps=LOS_EPS):
    """The first ``s`` in ``[0, 1]`` at which the outpost at ``eye`` (horizontal range
    ``reach``, inclusive) sees the point ``a + s (b - a)`` (metres, already raised as wanted),
    or ``None`` when every point of the segment is hidden from it.

    Every grid line in reach and every piece of it (module docstring) gives the interval on
    which it blocks; the in-range interval — a single point where the segment only touches the
    range circle — is swept for the first point no interval covers.
    """
    a = [float(v) for v in a]
    b = [float(v) for v in b]
    eye = [float(v) for v in eye]
    lo, hi = range_interval.py_func(a[0], a[1], b[0], b[1], eye[0], eye[1], float(reach))
    if lo > hi:
        return None
    xs = _blocked_intervals_reference(hl, x0, y0, dx, dy, eye, a, b, lo, hi, eps)
    swap = [1, 0, 2]
    ys = _blocked_intervals_reference(hl.T, y0, x0, dy, dx, [eye[k] for k in swap],
                                      [a[k] for k in swap], [b[k] for k in swap], lo, hi, eps)
    return _first_uncovered(lo, hi, *(np.concatenate([x, y]) for x, y in zip(xs, ys, strict=True)))


def exposed_fraction_reference(hl, x0, y0, dx, dy, a, b, eye, reach, eps=LOS_EPS) -> float:
    """The share of the segment ``a → b`` (by its parameter, so its length) that the outpost
    at ``eye`` sees: the measure of the in-range interval no blocking interval covers (the
    intervals of :func:`exposed_parameter_reference`; single points do not count)."""
    a = [float(v) for v in a]
    b = [float(v) for v in b]
    eye = [float(v) for v in eye]
    lo, hi = range_interval.py_func(a[0], a[1], b[0], b[1], eye[0], eye[1], float(reach))
    if lo >= hi:
        return 0.0
    xs = _blocked_intervals_reference(hl, x0, y0, dx, dy, eye, a, b, lo, hi, eps)
    swap = [1, 0, 2]
    ys = _blocked_intervals_reference(hl.T, y0, x0, dy, dx, [eye[k] for k in swap],
                                      [a[k] for k in swap], [b[k] for k in swap], lo, hi, eps)
    starts = np.concatenate([xs[0], ys[0]])
    ends = np.concatenate([xs[1], ys[1]])
    covered, reached = 0.0, lo
    for k in np.argsort(starts, kind="stable"):
        start, end = max(starts[k], reached), min(ends[k], hi)
        if end > start:
            covered += end - start
            reached = end
    return max(hi - lo - covered, 0.0)


def corridor_violation_reference(hl, x0, y0, dx, dy, a, b, clearance, max_agl, slack):
    """``None`` if every point of ``a → b`` is within ``[clearance, max_agl]`` above the
    bilinear terrain (up to ``slack`` metres); otherwise ``(kind, s, agl)`` for the worst
    point of the first cell where it is not: ``kind`` is ``"floor"`` or ``"ceiling"``, ``s``
    the segment parameter and ``agl`` its height above the terrain there."""
    ny, nx = hl.shape
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    u = b - a
    breaks = [0.0, 1.0]
    for axis, origin, step, n in ((0, x0, dx, nx), (1, y0, dy, ny)):
        if u[axis] != 0:
            s = (origin + np.arange(n) * step - a[axis]) / u[axis]
            breaks.extend(s[(s > 0) & (s < 1)].tolist())
    breaks = sorted(breaks)
    for s0, s1 in zip(breaks[:-1], breaks[1:], strict=True):
        if s1 <= s0:
            continue
        mid = a + 0.5 * (s0 + s1) * u
        j = min(max(math.floor((mid[0] - x0) / dx), 0), nx - 2)
        i = min(max(math.floor((mid[1] - y0) / dy), 0), ny - 2)
        # the bilinear terrain along the segment in cell (i, j): ground(s) = g0 + g1 s + g2 s²
        p, q = (a[0] - (x0 + j * dx)) / dx, u[0] / dx
        r, v = (a[1] - (y0 + i * dy)) / dy, u[1] / dy
        h00, h10, h01, h11 = hl[i, j], hl[i, j + 1], hl[i + 1, j], hl[i + 1, j + 1]
        twist = h11 - h10 - h01 + h00
        g = np.array([h00 + (h10 - h00) * p + (h01 - h00) * r + twist * p * r,
                      (h10 - h00) * q + (h01 - h00) * v + twist * (p * v + q * r),
                      twist * q * v])
        agl = np.array([a[2], u[2], 0.0]) - g  # height above the terrain, a quadratic in s
        for kind, poly in (("floor", agl - [clearance, 0, 0]), ("ceiling", [max_agl, 0, 0] - agl)):
            where = [s0, s1]
            if poly[2] > 0 and s0 < -poly[1] / (2 * poly[2]) < s1:
                where.append(-poly[1] / (2 * poly[2]))
            values = [poly[0] + poly[1] * s + poly[2] * s * s for s in where]
            worst = int(np.argmin(values))
            if values[worst] < -slack:
                s = where[worst]
                return kind, s, agl[0] + agl[1] * s + agl[2] * s * s
    return None
