"""Terrain-following missions that fly what was verified (``tcover export --altitude terrain``).

*What the autopilot flies.*  In MAVLink frame 10 (``MAV_FRAME_GLOBAL_TERRAIN_ALT``) a waypoint's
altitude is a height above the terrain, and between two waypoints ArduPilot holds the height
above the terrain *interpolated linearly along the leg*: AC_WPNav moves its target along the
straight line from one waypoint to the next in (east, north, height above terrain) and adds
the terrain height under the vehicle (``target_pos.z += terr_offset``).  Over the bilinear DEM
a leg from ``(P, alpha_0)`` to ``(Q, alpha_1)`` is therefore flown as the curve::

    z(s) = H(P + s (Q - P)) + alpha_0 + s (alpha_1 - alpha_0),   s in [0, 1]

(``H`` the bilinear terrain), which is quadratic in ``s`` within each cell and is *not* the
straight 3D chord the plan was verified on.  Flying a verified plan's vertices in this frame
leaves the hidden corridor: over a ridge the curve rises with the terrain while the chord
stays low.

*How the missions stay hidden.*  Hiddenness is monotone in altitude: the line-of-sight rule
(docs/design.md §3) blocks a sight line where some grid-line crossing strictly inside it has terrain
strictly above it, and lowering the target point lowers the sight line at every crossing (the
crossings and their ``t`` depend on the horizontal positions only) while the range is
horizontal.  So every point at or below a point that is hidden even ``margin`` higher is
hidden even ``margin`` higher too.  Along each verified leg ``A -> B`` (hidden with the margin and
in the corridor at every point, by the verifier) this module places waypoints on the same
horizontal track so that the flown curve is nowhere above the chord and nowhere below the
floor: with ``a(s)`` the chord's height above the terrain (quadratic per cell), the flown
height above the terrain ``alpha(s)`` is piecewise linear through the waypoints, and it must
satisfy ``clearance <= alpha(s) <= a(s)``.  Where ``a`` is concave in a cell (the terrain
convex along the track, a valley) the chord of ``a`` lies below it, so waypoints at the cell's
grid crossings on the chord suffice; where ``a`` is convex (the terrain concave, a ridge) the
tangents of the parabola ``a`` lie below it, and waypoints at the meeting points of the tangents
at the cell's ends (and at the parabola's lowest point when it lies inside the cell) keep
``alpha`` under ``a`` -- and above the parabola's minimum, which the verified chord keeps above
the floor.  Of these candidate waypoints the ones that a straight ``alpha`` reaches past are
dropped again, greedily, each skip checked exactly per cell (a quadratic's minimum).  The
plan's own vertices are all kept, with their altitudes (the viewpoints above all).

*What is checked* (:func:`check_followed`).  Independently of how the waypoints were chosen:
per flown leg and per cell, the curve's height above the terrain is linear between the two
waypoints' (so at least ``clearance`` where both are, and at most ``max_agl``), it is nowhere
above the verified chord (exact quadratic minimum), and the straight pieces of
``min(chord of the curve raised by its bulge, verified chord)`` -- an upper envelope of the
curve, in the corridor -- pass the flight graph's exact segment test
(:func:`tcover.model.hidden.hidden_segments`: hidden with the margin at every point).
``benchmarks/hidden.py`` runs the same envelope through the plain references.

*What the guarantee assumes* (beyond the verified plan): the autopilot's terrain is this DEM,
bilinearly interpolated (ArduPilot's own terrain data -- SRTM tiles from the ground station on
its own grid, or a rangefinder -- differs from it; every metre of difference is a metre of the
margin); it interpolates the height above the terrain linearly along each leg between its two
waypoints as above, on the straight horizontal track in the instance's metre frame; it tracks
that path exactly (the margin is the only allowance, as in the other frames); and it takes off
and lands vertically at the first and last vertex.  PX4 does not fly the frame at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tcover.model.hidden import hidden_segments

#: Metres the flown curve may rise above the verified chord, or the height above the terrain
#: fall below the floor, by rounding (the corridor's slack of :mod:`tcover.model.hidden`).
FOLLOW_SLACK = 1e-9
#: Candidate waypoints a straight height above the terrain is tried across (greedy skips).
WINDOW = 64


@dataclass(frozen=True)
class Followed:
    """A flight prepared for the terrain frame.

    ``points`` ``(n, 3)`` metres: the mission's waypoints, the verified flight's vertices
    exactly as they are and the added ones on its legs (at their terrain height plus ``agl``);
    ``agl`` ``(n,)`` each waypoint's height above the terrain (its frame-10 altitude);
    ``vertex`` ``(m,)`` the index in ``points`` of each vertex of the verified flight;
    ``leg`` ``(n - 1,)`` the verified leg each flown leg lies on, from parameter ``s0`` to
    ``s1`` along it.
    """

    points: np.ndarray
    agl: np.ndarray
    vertex: np.ndarray
    leg: np.ndarray
    s0: np.ndarray
    s1: np.ndarray

    @property
    def added(self) -> int:
        """Waypoints added to the verified flight's vertices."""
        return len(self.points) - len(self.vertex)


def ground_pieces(terrain, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bilinear terrain under the horizontal track of ``a -> b``, cell by cell.

    Returns ``breaks`` ``(k + 1,)``, the parameters ``s`` from 0 to 1 where the track crosses
    a grid line, and ``coef`` ``(k, 3)``: the terrain at ``a + s (b - a)`` is
    ``coef[p, 0] + coef[p, 1] s + coef[p, 2] s**2`` for ``s`` in ``[breaks[p], breaks[p + 1]]``
    (the same cell polynomial as :func:`tcover.model.hidden.corridor_violation_reference`).
    """
    t = terrain
    hl = t.los_heights
    ny, nx = hl.shape
    u = b - a
    cuts = [np.array([0.0, 1.0])]
    for axis, origin, step, n in ((0, t.x0, t.dx, nx), (1, t.y0, t.dy, ny)):
        if u[axis] != 0:
            with np.errstate(over="ignore"):  # a track all but parallel to the grid lines
                s = (origin + np.arange(n) * step - a[axis]) / u[axis]
            cuts.append(s[(s > 0) & (s < 1)])
    breaks = np.unique(np.concatenate(cuts))
    mid = 0.5 * (breaks[:-1] + breaks[1:])
    j = np.clip(np.floor((a[0] + mid * u[0] - t.x0) / t.dx), 0, nx - 2).astype(np.int64)
    i = np.clip(np.floor((a[1] + mid * u[1] - t.y0) / t.dy), 0, ny - 2).astype(np.int64)
    p, q = (a[0] - (t.x0 + j * t.dx)) / t.dx, u[0] / t.dx
    r, v = (a[1] - (t.y0 + i * t.dy)) / t.dy, u[1] / t.dy
    h00, h10, h01, h11 = hl[i, j], hl[i, j + 1], hl[i + 1, j], hl[i + 1, j + 1]
    twist = h11 - h10 - h01 + h00
    coef = np.column_stack([h00 + (h10 - h00) * p + (h01 - h00) * r + twist * p * r,
                            (h10 - h00) * q + (h01 - h00) * v + twist * (p * v + q * r),
                            twist * q * v])
    return breaks, coef


def _quadratic_min(c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Elementwise minimum of ``c[:, 0] + c[:, 1] s + c[:, 2] s**2`` over ``[lo, hi]``."""
    def value(s):
        return c[:, 0] + s * (c[:, 1] + s * c[:, 2])

    low = np.minimum(value(lo), value(hi))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        vertex = -c[:, 1] / (2 * c[:, 2])
    inside = (c[:, 2] > 0) & (vertex > lo) & (vertex < hi)
    return np.where(inside, np.minimum(low, value(np.where(inside, vertex, lo))), low)


def _agl_coef(a: np.ndarray, b: np.ndarray, ground: np.ndarray) -> np.ndarray:
    """Per cell, the chord's height above the terrain ``a(s)`` as a quadratic in ``s``."""
    return np.column_stack([a[2] - ground[:, 0], (b[2] - a[2]) - ground[:, 1], -ground[:, 2]])


def _room(breaks, agl, s0, alpha0, s1, alpha1) -> float:
    """The least of ``a(s) - alpha(s)`` over ``[s0, s1]`` (``alpha`` the straight height above the
    terrain from ``alpha0`` at ``s0`` to ``alpha1`` at ``s1``): negative where the flown curve
    would rise above the chord."""
    if s1 <= s0:
        return 0.0
    first = max(int(np.searchsorted(breaks, s0, "right")) - 1, 0)
    last = min(int(np.searchsorted(breaks, s1, "left")), len(breaks) - 1)
    lo = np.maximum(breaks[first:last], s0)
    hi = np.minimum(breaks[first + 1:last + 1], s1)
    slope = (alpha1 - alpha0) / (s1 - s0)
    c = agl[first:last].copy()
    c[:, 0] -= alpha0 - slope * s0
    c[:, 1] -= slope
    return float(_quadratic_min(c, lo, hi).min(initial=math.inf))


def _candidates(breaks, agl) -> list[tuple[float, float]]:
    """``(s, height above the terrain)`` of the candidate waypoints of one leg (module
    docstring): every grid crossing on the chord, and in every cell where the chord's height
    above the terrain is convex the meeting points of the tangents at the cell's ends (and at
    its lowest point inside the cell)."""
    def value(c, s):
        return c[0] + s * (c[1] + s * c[2])

    out = [(0.0, float(value(agl[0], 0.0)))]
    for p in range(len(agl)):
        c, lo, hi = agl[p], breaks[p], breaks[p + 1]
        if c[2] > 0:
            touch = [lo]
            bottom = -c[1] / (2 * c[2])
            if lo < bottom < hi:
                touch.append(bottom)
            touch.append(hi)
            for x, y in zip(touch[:-1], touch[1:], strict=True):
                # tangents of a parabola at x and y meet half-way between them
                slope = c[1] + 2 * c[2] * x
                out.append((0.5 * (x + y), float(value(c, x) + slope * 0.5 * (y - x))))
        out.append((float(hi), float(value(c, hi))))
    return out


def follow_leg(terrain, a: np.ndarray, b: np.ndarray) -> list[tuple[float, float]]:
    """The waypoints ``(s, height above the terrain)`` of the verified leg ``a -> b`` (``s``
    from 0 to 1, both ends included) whose terrain-following flight is nowhere above the chord
    (module docstring)."""
    breaks, ground = ground_pieces(terrain, a, b)
    agl = _agl_coef(a, b, ground)
    cand = _candidates(breaks, agl)
    kept = [0]
    while kept[-1] < len(cand) - 1:
        i = kept[-1]
        best = i + 1  # safe by construction (tangents lie below a convex parabola)
        for j in range(min(len(cand) - 1, i + WINDOW), i + 1, -1):
            if _room(breaks, agl, *cand[i], *cand[j]) >= -FOLLOW_SLACK:
                best = j
                break
        kept.append(best)
    return [cand[k] for k in kept]


def follow_flight(terrain, flight: np.ndarray) -> Followed:
    """The terrain-frame waypoints of a verified flight polyline ``(m, 3)`` (module docstring):
    its vertices, and on each leg the waypoints :func:`follow_leg` adds."""
    flight = np.asarray(flight, dtype=np.float64).reshape(-1, 3)
    ground = terrain.height_at(flight[:, 0], flight[:, 1])
    points, agl, vertex, leg, s0, s1 = [flight[:1]], [flight[:1, 2] - ground[:1]], [0], [], [], []
    for k in range(len(flight) - 1):
        a, b = flight[k], flight[k + 1]
        way = follow_leg(terrain, a, b)
        inner = np.array(way[1:-1]).reshape(-1, 2)
        xy = a[:2] + inner[:, :1] * (b[:2] - a[:2])
        under = terrain.height_at(xy[:, 0], xy[:, 1])
        points += [np.column_stack([xy, under + inner[:, 1]]), flight[k + 1:k + 2]]
        agl += [inner[:, 1], flight[k + 1:k + 2, 2] - ground[k + 1:k + 2]]
        params = [0.0, *inner[:, 0].tolist(), 1.0]
        leg += [k] * (len(params) - 1)
        s0 += params[:-1]
        s1 += params[1:]
        vertex.append(vertex[-1] + len(inner) + 1)
    return Followed(points=np.vstack(points), agl=np.concatenate(agl),
                    vertex=np.array(vertex, dtype=np.int64), leg=np.array(leg, dtype=np.int64),
                    s0=np.array(s0), s1=np.array(s1))


def flown_samples(terrain, points: np.ndarray, agl: np.ndarray, spacing: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Points of the path a terrain-following autopilot flies through waypoints ``points``
    (``(n, 3)`` metres; only their horizontal positions are used) at heights ``agl`` above the
    terrain: each leg sampled at most ``spacing`` metres apart horizontally, ends included.
    Returns the ``(k, 3)`` points and the horizontal length (m) each one stands for (the
    samples' spacing), for audits by sampling."""
    out, lengths = [points[:1, :2]], [np.zeros(1)]
    heights = [agl[:1]]
    for k in range(len(points) - 1):
        run = float(np.hypot(*(points[k + 1, :2] - points[k, :2])))
        n = max(1, math.ceil(run / spacing))
        s = np.arange(1, n + 1)[:, None] / n
        out.append(points[k, :2] + s * (points[k + 1, :2] - points[k, :2]))
        heights.append(agl[k] + s[:, 0] * (agl[k + 1] - agl[k]))
        lengths.append(np.full(n, run / n))
    xy, height = np.vstack(out), np.concatenate(heights)
    return (np.column_stack([xy, terrain.height_at(xy[:, 0], xy[:, 1]) + height]),
            np.concatenate(lengths))


def flown_envelope(terrain, flight: np.ndarray, followed: Followed
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Straight segments ``(starts, ends)`` (``(k, 3)`` metres) that lie nowhere below the
    terrain-following flight of ``followed`` and nowhere above the verified ``flight``'s
    chords: per flown leg and cell, the curve's chord raised by its bulge (the curve is
    quadratic there; ``-g2 (s1 - s0)**2 / 4`` where it is concave, nothing where it is convex)
    and cut down to the verified chord where that is lower.  Where the curve is hidden, so is
    every point below the envelope's pieces; :func:`check_followed` tests them."""
    flight = np.asarray(flight, dtype=np.float64).reshape(-1, 3)
    starts, ends = [], []
    for k in range(len(flight) - 1):
        a, b = flight[k], flight[k + 1]
        breaks, ground = ground_pieces(terrain, a, b)
        for w in np.flatnonzero(followed.leg == k):
            lo, hi = followed.s0[w], followed.s1[w]
            alpha0, alpha1 = followed.agl[w], followed.agl[w + 1]
            inside = (breaks[1:] > lo) & (breaks[:-1] < hi)
            s_lo = np.maximum(breaks[:-1][inside], lo)
            s_hi = np.minimum(breaks[1:][inside], hi)
            g = ground[inside]
            slope = (alpha1 - alpha0) / (hi - lo) if hi > lo else 0.0

            def curve(s, g=g, alpha0=alpha0, lo=lo, slope=slope):
                return g[:, 0] + s * (g[:, 1] + s * g[:, 2]) + alpha0 + (s - lo) * slope

            bulge = np.maximum(-g[:, 2], 0.0) * (s_hi - s_lo) ** 2 / 4
            top0, top1 = curve(s_lo) + bulge, curve(s_hi) + bulge
            chord0, chord1 = a[2] + s_lo * (b[2] - a[2]), a[2] + s_hi * (b[2] - a[2])
            # where the raised chord and the verified chord cross, the envelope bends
            d0, d1 = top0 - chord0, top1 - chord1
            with np.errstate(divide="ignore", invalid="ignore"):
                cross = np.where(d0 * d1 < 0, s_lo + (s_hi - s_lo) * d0 / (d0 - d1), np.nan)
            for m in range(len(s_lo)):
                knots = [s_lo[m]] + ([cross[m]] if np.isfinite(cross[m]) else []) + [s_hi[m]]
                for x, y in zip(knots[:-1], knots[1:], strict=True):
                    if y <= x:
                        continue
                    z = [min(top0[m] + (s - s_lo[m]) / (s_hi[m] - s_lo[m]) * (top1[m] - top0[m]),
                             a[2] + s * (b[2] - a[2])) for s in (x, y)]
                    starts.append([a[0] + x * (b[0] - a[0]), a[1] + x * (b[1] - a[1]), z[0]])
                    ends.append([a[0] + y * (b[0] - a[0]), a[1] + y * (b[1] - a[1]), z[1]])
    if not starts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.array(starts), np.array(ends)


def _arc(h: float, e1: float, e2: float, lo: float, hi: float) -> float:
    """Length of the curve ``(h s, e1 s + e2 s**2)`` for ``s`` from ``lo`` to ``hi`` (closed
    form: ``integral of sqrt(h**2 + u**2)`` with ``u = e1 + 2 e2 s``)."""
    if h == 0.0:
        return abs((e1 + e2 * (hi + lo)) * (hi - lo))
    if e2 == 0.0:
        return math.hypot(h, e1) * (hi - lo)

    def primitive(u):
        return 0.5 * (u * math.hypot(h, u) + h * h * math.asinh(u / h))

    return abs(primitive(e1 + 2 * e2 * hi) - primitive(e1 + 2 * e2 * lo)) / (2 * abs(e2))


def followed_cost(terrain, flight: np.ndarray, followed: Followed, speed=None
                  ) -> tuple[float, float]:
    """Length (m) and time in the air (s; ``speed`` a fleet's
    :class:`~tcover.formats.fleet.Speeds`, else 0) of the terrain-following flight of
    ``followed``, take-off and landing excluded: the curve's exact arc length, and the fleet's
    time model (:func:`tcover.model.fleet.segment_times`: the slower of the horizontal leg at
    cruise speed and the vertical one at the climb or descent rate) applied to each piece on
    which the curve only climbs or only descends (per cell, split at its highest or lowest
    point), as it is applied to each straight segment."""
    flight = np.asarray(flight, dtype=np.float64).reshape(-1, 3)
    length = seconds = 0.0
    for k in range(len(flight) - 1):
        a, b = flight[k], flight[k + 1]
        run = float(np.hypot(*(b[:2] - a[:2])))
        breaks, ground = ground_pieces(terrain, a, b)
        for w in np.flatnonzero(followed.leg == k):
            lo, hi = followed.s0[w], followed.s1[w]
            slope = (followed.agl[w + 1] - followed.agl[w]) / (hi - lo) if hi > lo else 0.0
            for p in np.flatnonzero((breaks[1:] > lo) & (breaks[:-1] < hi)):
                g = ground[p]
                e1, e2 = g[1] + slope, g[2]  # the curve z(s) = e0 + e1 s + e2 s**2
                knots = [max(breaks[p], lo), min(breaks[p + 1], hi)]
                if e2 != 0.0 and knots[0] < -e1 / (2 * e2) < knots[1]:
                    knots.insert(1, -e1 / (2 * e2))
                for x, y in zip(knots[:-1], knots[1:], strict=True):
                    length += _arc(run, e1, e2, x, y)
                    if speed is not None:
                        dz = e1 * (y - x) + e2 * (y * y - x * x)
                        vertical = dz / speed.climb if dz > 0 else -dz / speed.descent
                        seconds += max(run * (y - x) / speed.cruise, vertical)
    return length, seconds


@dataclass(frozen=True)
class FollowCheck:
    """What :func:`check_followed` found, over all flown legs: ``above_chord`` the legs whose
    curve rises above the verified chord by more than :data:`FOLLOW_SLACK`; ``low`` the
    waypoints below the floor (or above ``max_agl``); ``exposed`` the envelope pieces the exact
    segment test does not prove hidden and in the corridor; ``pieces`` how many it tested."""

    above_chord: int
    low: int
    exposed: int
    pieces: int

    @property
    def ok(self) -> bool:
        return self.above_chord == 0 and self.low == 0 and self.exposed == 0


def check_followed(problem, flight: np.ndarray, followed: Followed) -> FollowCheck:
    """Check the terrain-following flight of ``followed`` against the verified ``flight``
    (module docstring), with the fast exact kernel for the envelope."""
    spec = problem.instance.flight
    flight = np.asarray(flight, dtype=np.float64).reshape(-1, 3)
    above = 0
    for k in range(len(flight) - 1):
        a, b = flight[k], flight[k + 1]
        breaks, ground = ground_pieces(problem.terrain, a, b)
        agl = _agl_coef(a, b, ground)
        for w in np.flatnonzero(followed.leg == k):
            room = _room(breaks, agl, followed.s0[w], followed.agl[w], followed.s1[w],
                         followed.agl[w + 1])
            above += room < -FOLLOW_SLACK
    low = int(((followed.agl < spec.clearance - FOLLOW_SLACK)
               | (followed.agl > spec.max_agl + FOLLOW_SLACK)).sum())
    starts, ends = flown_envelope(problem.terrain, flight, followed)
    ok = hidden_segments(problem.terrain, problem.exposure, spec, starts, ends)
    return FollowCheck(above_chord=int(above), low=low, exposed=int((~ok).sum()),
                       pieces=len(starts))
