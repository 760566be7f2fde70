"""Line of sight over a height field: the one rule (docs/design.md §3), plainly and fast.

A segment A→B is *blocked* iff at some crossing of its horizontal projection with a grid line
(``x = x_j`` or ``y = y_i``) strictly inside the segment (parameter ``t`` in
``(eps, 1 - eps)``), the terrain height interpolated linearly on that grid line is strictly above
the segment's height there.  This is Franklin's R3 model.

Two forms of the rule are used:

* :func:`segment_blocked` — is A→B blocked?  (visibility, verification)
* :func:`required_height` — the lowest altitude of the end point B above which the segment from
  an eye E to B is unblocked: ``max_t (E_z + (h(t) - E_z) / t)`` over the crossings, ``-inf``
  if there are none.  ``B_z < required_height`` iff E→B is blocked.  (exposure, flight edges)

Each has a plain reference (``*_reference``: Python loops over every grid line, the rule as
written) and a numba kernel that visits only the grid lines between the end points, nearest the
far end first (blockers of a sight line from an elevated viewpoint to the ground are usually near
the ground), and stops at the first blocker.  Both compute a crossing with the same arithmetic —
``t = u0 + k*u1`` along the segment, ``f = c0 + t*c1`` across the grid line, with ``u0, u1,
c0, c1`` from the end points and the reciprocal cell sizes — so they agree bit for bit; the tests
check that they do.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Crossings closer than this (as a fraction of the segment) to either end are ignored, so the
#: grid lines through the end points themselves never block.
LOS_EPS = 1e-9


# --------------------------------------------------------------------------------------------
# Reference implementation: every grid line, the rule as written.


def crossings_reference(hl, x0, y0, dx, dy, ax, ay, bx, by, eps=LOS_EPS):
    """All crossings of the horizontal projection of A→B with grid lines, as ``(t, h)`` pairs.

    Parameters
    ----------
    hl
        ``(ny, nx)`` heights in metres (nodata already filled).
    x0, y0, dx, dy
        The grid's origin and cell size in metres.
    ax, ay, bx, by
        End points of the segment's horizontal projection, metres.
    eps
        Crossings with ``t <= eps`` or ``t >= 1 - eps`` are left out.
    """
    ny, nx = hl.shape
    # Plain Python floats: overflow on near-degenerate segments gives inf silently, as in numba.
    x0, y0, dx, dy, ax, ay, bx, by = (float(v) for v in (x0, y0, dx, dy, ax, ay, bx, by))
    found = []
    if bx != ax:
        # x = x0 + j*dx is crossed at t = u0 + j*u1, at fractional row f = c0 + t*c1.
        inv, rdy = 1.0 / (bx - ax), 1.0 / dy
        u0, u1 = (x0 - ax) * inv, dx * inv
        c0, c1 = (ay - y0) * rdy, (by - ay) * rdy
        for j in range(nx):
            t = u0 + j * u1
            if eps < t < 1.0 - eps:
                f = c0 + t * c1
                i = min(max(math.floor(f), 0), ny - 2)
                found.append((t, hl[i, j] + (f - i) * (hl[i + 1, j] - hl[i, j])))
    if by != ay:
        inv, rdx = 1.0 / (by - ay), 1.0 / dx
        u0, u1 = (y0 - ay) * inv, dy * inv
        c0, c1 = (ax - x0) * rdx, (bx - ax) * rdx
        for i in range(ny):
            t = u0 + i * u1
            if eps < t < 1.0 - eps:
                f = c0 + t * c1
                j = min(max(math.floor(f), 0), nx - 2)
                found.append((t, hl[i, j] + (f - j) * (hl[i, j + 1] - hl[i, j])))
    return found


def segment_blocked_reference(hl, x0, y0, dx, dy, a, b, eps=LOS_EPS) -> bool:
    """Whether the 3D segment ``a → b`` (metres) is blocked by the terrain (the rule as written)."""
    ax, ay, az = a
    bx, by, bz = b
    dz = bz - az
    return any(h > az + t * dz for t, h in crossings_reference(hl, x0, y0, dx, dy, ax, ay, bx, by,
                                                                eps))


def required_height_reference(hl, x0, y0, dx, dy, eye, qx, qy, eps=LOS_EPS) -> float:
    """Lowest altitude at ``(qx, qy)`` from which the sight line to ``eye`` is unblocked.

    ``-inf`` when the segment crosses no grid line (nothing can block it).
    """
    ex, ey, ez = eye
    best = -math.inf
    for t, h in crossings_reference(hl, x0, y0, dx, dy, ex, ey, qx, qy, eps):
        best = max(best, ez + (h - ez) / t)
    return best


def segments_blocked_reference_batch(hl, x0, y0, dx, dy, a, b, eps=LOS_EPS,
                                     max_elements=2**22) -> np.ndarray:
    """:func:`segment_blocked_reference` for many segments ``a[k] → b[k]`` (``(n, 3)``).

    The same rule and arithmetic over every grid line, vectorised with numpy over the segments
    (in chunks of at most ``max_elements`` crossings) so the verifier can afford it; it agrees
    with the scalar reference bit for bit (tested).
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    ny, nx = hl.shape
    out = np.zeros(a.shape[0], dtype=bool)
    step = max(1, max_elements // max(nx, ny))
    for start in range(0, a.shape[0], step):
        part = slice(start, start + step)
        out[part] = (_blocked_on_lines(hl, x0, y0, dx, dy, a[part], b[part], eps, across=False)
                     | _blocked_on_lines(hl, x0, y0, dx, dy, a[part], b[part], eps, across=True))
    return out


def _blocked_on_lines(hl, x0, y0, dx, dy, a, b, eps, across):
    """Blocked at a crossing with the x-lines (``across=False``) or the y-lines (``True``)."""
    ny, nx = hl.shape
    if across:  # y = y0 + i*dy: swap the roles of x and y
        hl = hl.T
        x0, y0, dx, dy = y0, x0, dy, dx
        a, b = a[:, [1, 0, 2]], b[:, [1, 0, 2]]
        ny, nx = nx, ny
    ax, ay, az = a.T
    bx, by, bz = b.T
    moves = bx != ax
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        inv = 1.0 / np.where(moves, bx - ax, 1.0)
        rdy = 1.0 / dy
        u0, u1 = (x0 - ax) * inv, dx * inv
        c0, c1 = (ay - y0) * rdy, (by - ay) * rdy
        lines = np.arange(nx)
        t = u0[:, None] + lines[None, :] * u1[:, None]
        inside = moves[:, None] & (t > eps) & (t < 1.0 - eps)
        f = np.where(inside, c0[:, None] + t * c1[:, None], 0.0)
        i = np.clip(np.floor(f), 0, ny - 2).astype(np.int64)
        h = hl[i, lines] + (f - i) * (hl[i + 1, lines] - hl[i, lines])
        above = h > az[:, None] + t * (bz - az)[:, None]
    return (inside & above).any(axis=1)


# --------------------------------------------------------------------------------------------
# Fast kernels (numba): same crossings and arithmetic, only the grid lines in range.


@njit(cache=True, inline="always")
def _line_walk(a, b, origin, inv_step, n):
    """First index, direction and count of the grid lines between ``a`` and ``b`` (one extra
    either side, so rounding never drops one), walking from ``b`` towards ``a``."""
    lo = max(int((min(a, b) - origin) * inv_step) - 1, 0)
    hi = min(int((max(a, b) - origin) * inv_step) + 2, n - 1)
    if b > a:
        return hi, -1, hi - lo + 1
    return lo, 1, hi - lo + 1


# Each kernel walks the x-lines ``x = x0 + j*dx``; the y-lines are the x-lines of the transposed
# grid with x and y swapped, which gives exactly the reference's arithmetic for them.


@njit(cache=True, inline="always")
def _blocked_on_x_lines(hl, x0, y0, dx, dy, ax, ay, az, bx, by, dz, eps):
    ny, nx = hl.shape
    inv, rdy = 1.0 / (bx - ax), 1.0 / dy
    u0, u1 = (x0 - ax) * inv, dx * inv
    c0, c1 = (ay - y0) * rdy, (by - ay) * rdy
    j, step, count = _line_walk(ax, bx, x0, 1.0 / dx, nx)
    for _ in range(count):
        t = u0 + j * u1
        if eps < t < 1.0 - eps:
            f = c0 + t * c1
            i = min(max(int(f), 0), ny - 2)  # int() then clamp equals floor() then clamp
            h = hl[i, j]
            if h + (f - i) * (hl[i + 1, j] - h) > az + t * dz:
                return True
        j += step
    return False


@njit(cache=True)
def segment_blocked(hl, x0, y0, dx, dy, ax, ay, az, bx, by, bz, eps):
    """Fast :func:`segment_blocked_reference` for one segment (stops at the first blocker)."""
    dz = bz - az
    if bx != ax and _blocked_on_x_lines(hl, x0, y0, dx, dy, ax, ay, az, bx, by, dz, eps):
        return True
    return by != ay and _blocked_on_x_lines(hl.T, y0, x0, dy, dx, ay, ax, az, by, bx, dz, eps)


@njit(cache=True, inline="always")
def _required_on_x_lines(hl, x0, y0, dx, dy, ex, ey, ez, qx, qy, eps):
    ny, nx = hl.shape
    inv, rdy = 1.0 / (qx - ex), 1.0 / dy
    u0, u1 = (x0 - ex) * inv, dx * inv
    c0, c1 = (ey - y0) * rdy, (qy - ey) * rdy
    j, step, count = _line_walk(ex, qx, x0, 1.0 / dx, nx)
    best = -np.inf
    for _ in range(count):
        t = u0 + j * u1
        if eps < t < 1.0 - eps:
            f = c0 + t * c1
            i = min(max(int(f), 0), ny - 2)
            h = hl[i, j]
            best = max(best, ez + (h + (f - i) * (hl[i + 1, j] - h) - ez) / t)
        j += step
    return best


@njit(cache=True)
def required_height(hl, x0, y0, dx, dy, ex, ey, ez, qx, qy, eps):
    """Fast :func:`required_height_reference` for one end point."""
    best = -np.inf
    if qx != ex:
        best = _required_on_x_lines(hl, x0, y0, dx, dy, ex, ey, ez, qx, qy, eps)
    if qy != ey:
        best = max(best, _required_on_x_lines(hl.T, y0, x0, dy, dx, ey, ex, ez, qy, qx, eps))
    return best


@njit(cache=True)
def segments_blocked(hl, x0, y0, dx, dy, a, b, eps):
    """:func:`segment_blocked` for many segments ``a[k] → b[k]`` (``(n, 3)`` arrays)."""
    out = np.empty(a.shape[0], dtype=np.bool_)
    for k in range(a.shape[0]):
        out[k] = segment_blocked(hl, x0, y0, dx, dy, a[k, 0], a[k, 1], a[k, 2],
                                 b[k, 0], b[k, 1], b[k, 2], eps)
    return out


@njit(cache=True)
def required_heights(hl, x0, y0, dx, dy, eye, q, eps):
    """:func:`required_height` from one eye ``(3,)`` to many points ``q`` (``(n, 2)``)."""
    out = np.empty(q.shape[0])
    for k in range(q.shape[0]):
        out[k] = required_height(hl, x0, y0, dx, dy, eye[0], eye[1], eye[2], q[k, 0], q[k, 1], eps)
    return out
