"""The no-fly area as polygons: a geofence for ground stations (``tcover export``).

*What is no-fly.*  The valid grid nodes that are not flyable (:class:`tcover.model.exposure.Exposure`):
their hidden corridor is empty, ``min(H + max_agl, exposure) - margin < H + clearance``.  With
sane limits (``max_agl - margin >= clearance``) that happens only where an outpost sees lower
than the floor, so the area is the exposed ground; "no room between floor and ceiling" counts
too, because a UAV there is outside the hidden corridor whatever the reason.  Nodata nodes are
not fenced: they are not known to be exposed (the model never flies there either).

*The boundary.*  Marching squares (matplotlib's ``contourpy``, no new dependency) on the field
``-1`` at no-fly nodes, ``+1`` elsewhere, padded by one ring of ``+1`` around the DEM: the
boundary runs half-way between a no-fly node and its flyable neighbour along each grid line,
cutting corners diagonally, and half a cell beyond the DEM's edge.  Where four nodes alternate
(a saddle) the two flyable ones stay connected, since a diagonal flight edge runs between them.
Every no-fly node is at least ``dx dy / (2 sqrt(dx^2 + dy^2))`` inside (0.35 cell on square
cells) and every other node as far outside.

*No holes.*  A geofence polygon (QGroundControl's ``geoFence.polygons``, PX4's and ArduPilot's
fences) has no holes, but the exposed area often encloses flyable pockets, where UAVs may fly.
A polygon with a hole is therefore cut in two by a north-south line half-way between a column
through a node of the hole and the next column, which opens the hole; again until no piece has
a hole.  The pieces tile the same area (they meet along the cut lines, which never pass
through a node).

*Clear of the flights.*  A flight segment is hidden at every point (the exact test), yet may
pass closer to an exposed node than half a cell -- a ``--simplify`` chord on rmnp passes 31 m
from one, with 234 m cells -- and a fence drawn half-way would then cut it, and trip the
autopilot's breach action in flight.  So, given the missions' flights, each no-fly node's
boundary is pulled in towards it (its field value ``-a`` with ``a / (1 + a)`` the share of the
edge, at most 0.8 of the distance to the nearest flight over the longer cell side, at least
1%, at most a half), and every polygon is checked against every flight segment exactly.

*Simplified to a tolerance.*  Each piece's ring is simplified by Douglas-Peucker with
``tolerance`` metres; a chord is taken only when it moves no no-fly node of the piece out (nor
onto the boundary) and takes in no point of a flight.  Without flights (a fence for any plan)
it must not take in a flyable node either -- and then the tolerance hardly matters: at one cell
the boundary already runs as close to the nodes on both sides as the node separation allows,
and every longer chord would move a node across (``reports/hidden.md`` counts the vertices per
tolerance on the real DEMs).  Given the missions' flights, the fence may take in hidden ground
that no flight of them uses, so the tolerance shrinks it.  A ring that crosses itself or meets
a flight (the checks run on each finished ring, exactly) is simplified again with half the
tolerance, down to the unsimplified ring.  So for any tolerance every no-fly node lies inside
a polygon, the given flights' segments meet none (``NoFly.conflicts`` counts those that still
do: only a flight between two adjacent no-fly nodes could), and without flights every flyable
node lies outside all of them.

*What an autopilot stores* (:data:`FENCE_LIMITS`, :func:`fence_overflow`): a geofence goes to
the vehicle vertex by vertex, and the autopilots keep few: ``tcover export`` simplifies a
default fence further until it fits, and refuses a ``.plan`` whose fence does not.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import contourpy
import numpy as np
from matplotlib.path import Path
from scipy.spatial import cKDTree

from tcover.errors import InputError

#: Level of the contour: just below 0, so that a saddle's centre (0) is on the flyable side.
LEVEL = -1e-9

#: Geofence vertices an autopilot stores, per ``--firmware``.  PX4: one fence item per vertex,
#: ``DM_KEY_FENCE_POINTS_MAX = 64`` dataman slots (src/modules/dataman/dataman.h), of which the
#: MAVLink mission manager accepts ``DM_KEY_FENCE_POINTS_MAX - 1`` (mavlink_mission.h: "fence &
#: safe points use the first item for the stats").  ArduPilot: Copter's fence storage on a
#: Pixhawk is 560 bytes (libraries/StorageManager/StorageManager.cpp, 48 + 256 + 256, "70
#: fence points"; AC_PolyFence_loader::max_items is that over 8 bytes), written as a 4-byte
#: header, per polygon a type and a count byte and 8 bytes per vertex, and an end marker.
FENCE_LIMITS = {"px4": 63, "ardupilot": 560}


@dataclass(frozen=True)
class NoFly:
    """The no-fly area as hole-free polygons in the frame's metres.

    ``polygons``: counter-clockwise rings ``(n, 2)`` without the closing vertex; ``tolerance``
    the requested tolerance in metres and ``tolerances`` the one each polygon was simplified
    with (smaller where the check asked for it); ``nodes`` the no-fly nodes;
    ``raw_vertices`` the vertices before simplification; ``conflicts`` the flight segments that
    still meet a polygon (module docstring: 0 unless a flight passes between two adjacent
    no-fly nodes).
    """

    polygons: tuple[np.ndarray, ...]
    tolerance: float
    tolerances: tuple[float, ...]
    nodes: int
    raw_vertices: int
    conflicts: int = 0

    @property
    def vertices(self) -> int:
        return sum(len(p) for p in self.polygons)


def fence_overflow(nofly: NoFly, firmware: str) -> str | None:
    """Why ``firmware``'s geofence cannot hold these polygons (:data:`FENCE_LIMITS`; for
    ``generic`` both must), or ``None`` when it can."""
    sizes = [len(p) for p in nofly.polygons]
    for name in ("px4", "ardupilot") if firmware == "generic" else (firmware,):
        if name == "px4" and sum(sizes) > FENCE_LIMITS["px4"]:
            return f"PX4 stores {FENCE_LIMITS['px4']} fence vertices"
        if name == "ardupilot" and 5 + sum(2 + 8 * n for n in sizes) > FENCE_LIMITS["ardupilot"]:
            return (f"ArduPilot (Copter on a Pixhawk) stores {FENCE_LIMITS['ardupilot']} bytes of "
                    "fence, 8 a vertex and 2 a polygon")
    return None


#: Times the default fence tolerance is doubled, at most, to fit the autopilot's geofence.
FENCE_DOUBLINGS = 6


def fitted_nofly(problem, flights, *, firmware: str | None, tolerance: float | None) -> NoFly:
    """The no-fly polygons of a plan's flights, simplified to ``tolerance`` metres (default:
    one cell) and, for a ``firmware``'s geofence (``None``: no geofence to fit), fitted to it
    (:func:`fence_overflow`): a default tolerance is doubled until the polygons fit (at most
    :data:`FENCE_DOUBLINGS` times, while that still removes vertices).

    Raises
    ------
    InputError
        Naming ``fence_tolerance`` when the geofence cannot hold the polygons.
    """
    t = problem.terrain
    mask = nofly_mask(problem)
    nofly = nofly_polygons(t, mask, max(t.dx, t.dy) if tolerance is None else tolerance, flights)
    why = None if firmware is None else fence_overflow(nofly, firmware)
    if why is None:
        return nofly
    # a ring keeps three vertices: past that, no tolerance fits
    floor = replace(nofly, polygons=tuple(p[:3] for p in nofly.polygons))
    doublings = FENCE_DOUBLINGS if tolerance is None else 0
    while doublings and fence_overflow(floor, firmware) is None:
        doublings -= 1
        wider = nofly_polygons(t, mask, 2 * nofly.tolerance, flights)
        if wider.vertices >= nofly.vertices:
            break
        nofly = wider
        why = fence_overflow(nofly, firmware)
        if why is None:
            return nofly
    size = f"{nofly.vertices:,} vertices in {len(nofly.polygons):,} polygons"
    if fence_overflow(floor, firmware) is not None:
        raise InputError("fence_tolerance", f"the geofence's {len(nofly.polygons):,} no-fly "
                         f"polygons need at least three vertices each ({size} simplified to "
                         f"{nofly.tolerance:.4g} m), and {why}; export with --no-fence (or "
                         "--format geojson for the no-fly map)")
    if tolerance is not None:
        raise InputError("fence_tolerance", f"the geofence needs {size} simplified to "
                         f"{nofly.tolerance:.4g} m, and {why}; give a larger --fence-tolerance "
                         "or --no-fence")
    raise InputError("fence_tolerance", f"the geofence needs {size} even simplified to "
                     f"{nofly.tolerance:.4g} m, and {why}; export with --no-fence (or --format "
                     "geojson for the no-fly map)")


def nofly_mask(problem) -> np.ndarray:
    """``(ny, nx)`` bool: the valid nodes that are not flyable (module docstring)."""
    return problem.terrain.valid & ~problem.exposure.flyable


def _flight_points(flights, spacing: float) -> np.ndarray:
    """``(k, 2)`` points along the flights' segments, at most ``spacing`` apart."""
    out = []
    for f in flights or ():
        f = np.asarray(f, float)[:, :2]
        if len(f) == 1:
            out.append(f)
        for a, b in zip(f[:-1], f[1:], strict=True):
            n = max(1, int(np.ceil(np.hypot(*(b - a)) / spacing)))
            t = np.linspace(0.0, 1.0, n + 1)[:, None]
            out.append(a + t * (b - a))
    return np.vstack(out) if out else np.zeros((0, 2))


def _field(terrain, mask: np.ndarray, flights=None):
    """Node coordinates and the padded field: ``+1`` at the nodes that are not no-fly, ``-a``
    at the no-fly ones.  ``a = 1`` puts the boundary half-way to the flyable neighbours; near a
    flight (frame metres), ``a`` shrinks so that the boundary keeps between the node and the
    flight (module docstring)."""
    t = terrain
    xs = t.x0 + np.arange(-1, t.nx + 1) * t.dx
    ys = t.y0 + np.arange(-1, t.ny + 1) * t.dy
    z = np.ones((t.ny + 2, t.nx + 2))
    weights = np.ones(int(mask.sum()))
    spacing = min(t.dx, t.dy) / 8
    points = _flight_points(flights, spacing)
    if len(points):
        ii, jj = np.nonzero(mask)
        near, _ = cKDTree(points).query(np.column_stack([t.x0 + jj * t.dx, t.y0 + ii * t.dy]))
        # the boundary crosses a grid edge at a / (1 + a) of it from the no-fly node, and the
        # piece round an isolated node reaches at most that share of the longer edge
        share = np.clip(0.8 * (near - spacing / 2) / max(t.dx, t.dy), 0.01, 0.5)
        weights = share / (1 - share)
    z[1:-1, 1:-1][mask] = -weights
    return xs, ys, z


def _filled(xs: np.ndarray, ys: np.ndarray, z: np.ndarray) -> list[list[np.ndarray]]:
    """Per polygon of ``z <= LEVEL``: its outer ring, then its holes (closed rings)."""
    gen = contourpy.contour_generator(xs, ys, z, name="serial",
                                      fill_type=contourpy.FillType.OuterOffset)
    points, offsets = gen.filled(-2.0, LEVEL)
    return [[pts[a:b] for a, b in zip(off[:-1], off[1:], strict=True)]
            for pts, off in zip(points, offsets, strict=True)]


def _pieces(xs: np.ndarray, ys: np.ndarray, z: np.ndarray) -> list[np.ndarray]:
    """The hole-free pieces of the region ``z <= LEVEL`` (closed outer rings)."""
    out, todo = [], [(xs, z)]
    while todo:
        sx, sz = todo.pop()
        polygons = _filled(sx, ys, sz)
        holed = next((p for p in polygons if len(p) > 1), None)
        if holed is None:
            out += [p[0] for p in polygons]
            continue
        hole = Path(holed[1])
        ii, jj = np.nonzero(sz > 0)
        inside = hole.contains_points(np.column_stack([sx[jj], ys[ii]]))
        c = int(jj[np.flatnonzero(inside)[0]])  # a column through a node of the hole
        xm = 0.5 * (sx[c] + sx[c + 1])
        zm = 0.5 * (sz[:, c] + sz[:, c + 1])
        todo.append((np.append(sx[:c + 1], xm), np.column_stack([sz[:, :c + 1], zm])))
        todo.append((np.insert(sx[c + 1:], 0, xm), np.column_stack([zm, sz[:, c + 1:]])))
    return out


def _area2(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _open_ccw(ring: np.ndarray) -> np.ndarray:
    """A closed ring without its repeated last vertex, counter-clockwise."""
    if len(ring) > 1 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]
    return ring if _area2(ring) >= 0 else ring[::-1]


def _douglas_peucker(points: np.ndarray, tolerance: float, allowed=None) -> np.ndarray:
    """Indices kept by Douglas-Peucker on an open polyline (first and last kept).  A chord
    within ``tolerance`` of the vertices it replaces is taken only when ``allowed(a, b)``
    (if given) accepts replacing ``points[a..b]`` by it; else the run is split further."""
    n = len(points)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        p, q = points[a], points[b]
        mid = points[a + 1:b]
        d = q - p
        length = float(np.hypot(*d))
        if length == 0.0:
            dist = np.hypot(*(mid - p).T)
        else:
            dist = np.abs(d[0] * (mid[:, 1] - p[1]) - d[1] * (mid[:, 0] - p[0])) / length
        k = int(np.argmax(dist))
        if dist[k] > tolerance or (allowed is not None and not allowed(a, b)):
            keep[a + 1 + k] = True
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return np.flatnonzero(keep)


def simplify_ring(ring: np.ndarray, tolerance: float, allowed=None) -> np.ndarray:
    """Douglas-Peucker on a ring (open, counter-clockwise) split at its first vertex and the
    vertex farthest from it; at least a triangle stays.  ``allowed(chain, a, b)``, if given,
    vets each chord from ``chain[a]`` to ``chain[b]`` (``chain`` one of the two halves)."""
    if tolerance <= 0 or len(ring) <= 4:
        return ring
    far = int(np.argmax(np.hypot(*(ring - ring[0]).T)))
    halves = (ring[:far + 1], np.vstack([ring[far:], ring[:1]]))
    kept = []
    for half in halves:
        vet = None if allowed is None else (lambda a, b, h=half: allowed(h, a, b))
        kept.append(_douglas_peucker(half, tolerance, vet))
    kept = np.concatenate([kept[0], kept[1][1:-1] + far])
    return ring[kept] if len(kept) >= 3 else ring


def _inside_nodes(ring: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """``(len(ys), len(xs))`` bool: the nodes strictly inside a ring (even-odd scanlines; a
    node exactly on an edge counts by the half-open rule)."""
    inside = np.zeros((len(ys), len(xs)), dtype=bool)
    a, b = ring, np.roll(ring, -1, axis=0)
    lo, hi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    rows, cols_x = [], []
    for k in np.flatnonzero(hi > lo):
        # rows with lo <= y < hi cross this edge once
        i0, i1 = np.searchsorted(ys, lo[k], "left"), np.searchsorted(ys, hi[k], "left")
        if i1 <= i0:
            continue
        y = ys[i0:i1]
        t = (y - a[k, 1]) / (b[k, 1] - a[k, 1])
        rows.append(np.arange(i0, i1))
        cols_x.append(a[k, 0] + t * (b[k, 0] - a[k, 0]))
    if not rows:
        return inside
    rows, cols_x = np.concatenate(rows), np.concatenate(cols_x)
    order = np.lexsort((cols_x, rows))
    rows, cols_x = rows[order], cols_x[order]
    # crossings come in pairs per row: fill between the 1st and 2nd, 3rd and 4th, ...
    for start, stop, row in zip(cols_x[0::2], cols_x[1::2], rows[0::2], strict=True):
        j0, j1 = np.searchsorted(xs, start, "right"), np.searchsorted(xs, stop, "left")
        inside[row, j0:j1] = True
    return inside


def _crosses_itself(ring: np.ndarray) -> bool:
    """Whether two non-adjacent edges of a ring intersect (or touch)."""
    n = len(ring)
    if n < 4:
        return False
    a, b = ring, np.roll(ring, -1, axis=0)

    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    chunk = max(1, 4_000_000 // n)
    for s in range(0, n, chunk):
        i = np.arange(s, min(n, s + chunk))[:, None]
        j = np.arange(n)[None, :]
        pair = (j > i + 1) & ~((i == 0) & (j == n - 1))
        if not pair.any():
            continue
        ii, jj = np.broadcast_arrays(i, j)
        ii, jj = ii[pair], jj[pair]
        p1, p2, q1, q2 = a[ii], b[ii], a[jj], b[jj]
        # boxes first
        near = ((np.minimum(p1[:, 0], p2[:, 0]) <= np.maximum(q1[:, 0], q2[:, 0]))
                & (np.minimum(q1[:, 0], q2[:, 0]) <= np.maximum(p1[:, 0], p2[:, 0]))
                & (np.minimum(p1[:, 1], p2[:, 1]) <= np.maximum(q1[:, 1], q2[:, 1]))
                & (np.minimum(q1[:, 1], q2[:, 1]) <= np.maximum(p1[:, 1], p2[:, 1])))
        if not near.any():
            continue
        p1, p2, q1, q2 = p1[near], p2[near], q1[near], q2[near]
        d1, d2 = orient(p1, p2, q1), orient(p1, p2, q2)
        d3, d4 = orient(q1, q2, p1), orient(q1, q2, p2)
        if np.any((d1 * d2 <= 0) & (d3 * d4 <= 0)):
            return True
    return False


def _window(ring: np.ndarray, xs: np.ndarray, ys: np.ndarray):
    """The slices of ``xs`` and ``ys`` within the ring's box."""
    (x0, y0), (x1, y1) = ring.min(axis=0), ring.max(axis=0)
    cols = slice(int(np.searchsorted(xs, x0, "left")), int(np.searchsorted(xs, x1, "right")))
    rows = slice(int(np.searchsorted(ys, y0, "left")), int(np.searchsorted(ys, y1, "right")))
    return rows, cols


def _segment_distance(points: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    d = q - p
    length2 = float(d @ d)
    t = np.zeros(len(points)) if length2 == 0 else np.clip((points - p) @ d / length2, 0, 1)
    return np.hypot(*(points - (p + t[:, None] * d)).T)


def _cross(a1, a2, b1, b2) -> np.ndarray:
    """Whether segments ``a1-a2`` and ``b1-b2`` intersect or touch (broadcast)."""
    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    return (orient(a1, a2, b1) * orient(a1, a2, b2) <= 0) & \
        (orient(b1, b2, a1) * orient(b1, b2, a2) <= 0)


def flights_crossing(ring: np.ndarray, segments: tuple[np.ndarray, np.ndarray]) -> int:
    """How many flight segments (``(starts, ends)``, ``(k, 2)`` each) meet a ring's boundary
    or lie inside it."""
    starts, ends = segments
    if not len(starts):
        return 0
    (x0, y0), (x1, y1) = ring.min(axis=0), ring.max(axis=0)
    lo, hi = np.minimum(starts, ends), np.maximum(starts, ends)
    near = np.flatnonzero((lo[:, 0] <= x1) & (hi[:, 0] >= x0) & (lo[:, 1] <= y1)
                          & (hi[:, 1] >= y0))
    if not near.size:
        return 0
    a, b = ring, np.roll(ring, -1, axis=0)
    hit = np.zeros(near.size, dtype=bool)
    chunk = max(1, 2_000_000 // len(ring))
    for s in range(0, near.size, chunk):
        k = near[s:s + chunk]
        hit[s:s + chunk] = _cross(starts[k][:, None], ends[k][:, None], a[None], b[None]).any(1)
    hit &= (starts[near] != ends[near]).any(axis=1)  # a lone vertex: by containment alone
    inside = Path(ring).contains_points(starts[near])
    return int((hit | inside).sum())


def _segments(flights) -> tuple[np.ndarray, np.ndarray]:
    parts = [np.asarray(f, float)[:, :2] for f in flights or () if len(f)]
    starts = [f[:-1] if len(f) > 1 else f for f in parts]
    ends = [f[1:] if len(f) > 1 else f for f in parts]
    if not parts:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.vstack(starts), np.vstack(ends)


def nofly_polygons(terrain, mask: np.ndarray, tolerance: float, flights=None) -> NoFly:
    """The no-fly area ``mask`` as hole-free, counter-clockwise polygons simplified to
    ``tolerance`` metres and checked node by node (module docstring).  ``flights`` (``(n, 2+)``
    polylines, frame metres: the missions to be flown) are kept outside every polygon, which
    may then take in hidden ground they do not use; without them every flyable node is."""
    if not mask.any():
        return NoFly(polygons=(), tolerance=tolerance, tolerances=(), nodes=0, raw_vertices=0)
    xs, ys, z = _field(terrain, mask, flights)
    nx_, ny_ = xs[1:-1], ys[1:-1]  # the nodes
    touch = 1e-6 * min(terrain.dx, terrain.dy)
    # a fence for these flights may take in hidden ground they do not use; one for any plan not
    flyable_side = terrain.valid & ~mask if flights is None else np.zeros_like(mask)
    points = _flight_points(flights, min(terrain.dx, terrain.dy) / 8)
    segments = _segments(flights)
    polygons, tolerances, raw_vertices, conflicts = [], [], 0, 0
    for piece in _pieces(xs, ys, z):
        raw = _open_ccw(piece)
        raw_vertices += len(raw)
        rows, cols = _window(raw, nx_, ny_)
        held = np.zeros(mask.shape, dtype=bool)  # this piece's no-fly nodes
        held[rows, cols] = _inside_nodes(raw, nx_[cols], ny_[rows])
        forbidden = held | flyable_side  # nodes that must not change side

        def allowed(chain, a, b, forbidden=forbidden):
            """Whether the chord ``chain[a] -> chain[b]`` moves no forbidden node across the
            boundary (nor onto it), nor takes in a point of a flight."""
            between = chain[a:b + 1]
            (bx0, by0), (bx1, by1) = between.min(axis=0), between.max(axis=0)
            if len(points):
                near = points[(points[:, 0] >= bx0) & (points[:, 0] <= bx1)
                              & (points[:, 1] >= by0) & (points[:, 1] <= by1)]
                if len(near) and (Path(between).contains_points(near).any()
                                  or _segment_distance(near, chain[a], chain[b]).min() <= touch):
                    return False
            r, c = _window(between, nx_, ny_)
            if r.stop <= r.start or c.stop <= c.start:
                return True
            window = forbidden[r, c]
            if not window.any():
                return True
            if (_inside_nodes(between, nx_[c], ny_[r]) & window).any():
                return False
            ii, jj = np.nonzero(window)
            nodes = np.column_stack([nx_[c][jj], ny_[r][ii]])
            return bool(_segment_distance(nodes, chain[a], chain[b]).min() > touch)

        tol = tolerance
        while True:
            ring = simplify_ring(raw, tol, allowed)
            if ring is raw or not (_crosses_itself(ring) or flights_crossing(ring, segments)):
                break
            tol /= 2  # rare: two chords of a narrow neck cross, or one meets a flight
            if tol < 1e-3 * min(terrain.dx, terrain.dy):
                ring, tol = raw, 0.0
                break
        conflicts += flights_crossing(ring, segments)
        polygons.append(ring)
        tolerances.append(tol)
    return NoFly(polygons=tuple(polygons), tolerance=tolerance, tolerances=tuple(tolerances),
                 nodes=int(mask.sum()), raw_vertices=raw_vertices, conflicts=conflicts)


def nodes_inside(polygons, terrain) -> np.ndarray:
    """``(ny, nx)`` bool: the nodes inside any of the polygons (frame metres)."""
    xs = terrain.x0 + np.arange(terrain.nx) * terrain.dx
    ys = terrain.y0 + np.arange(terrain.ny) * terrain.dy
    out = np.zeros(terrain.shape, dtype=bool)
    for ring in polygons:
        rows, cols = _window(ring, xs, ys)
        out[rows, cols] |= _inside_nodes(ring, xs[cols], ys[rows])
    return out
