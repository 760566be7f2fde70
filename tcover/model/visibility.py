"""What each candidate viewpoint sees (docs/design.md §9): one packed bit row per candidate.

Candidate ``e`` sees target ``p`` (a valid node on the terrain) iff the sight line ``e → p`` is
unblocked (:mod:`tcover.model.los`), ``|e - p| <= range`` when a range is set, and, in the cone model,
the angle ``theta`` between ``e - p`` and the terrain normal at ``p`` is below ``theta_max``:
``theta < theta0`` is a *normal* view, ``theta0 <= theta < theta_max`` a *partial* one.  Without
cones every view is normal.  Two partial views see ``p`` when their directions, projected on the
tangent plane at ``p``, differ by more than ``opposite_deg`` (:func:`views_opposite`).

Rows are bits over the targets (``numpy.packbits`` order, little-endian within a byte): 1 bit per
(candidate, target) pair, two with cones.

The rows are computed by the viewshed sweep of :mod:`tcover.model.viewshed`: per viewpoint, an exact
horizon decides almost every sight line without walking it, and the few pairs too close to call
are walked with :func:`tcover.model.los.segment_blocked`, so every row equals the pair-by-pair walk
(``view_bits(..., method="walk")``, :func:`_visibility_bits`) and the reference
(:func:`view_reference`) bit for bit.  Range and cones are applied per pair, with the same
arithmetic, before the sight line.  Small jobs on small grids (:func:`walk_or_sweep`) take the
walk itself: about as fast there, and its kernels compile in a seventh of the sweep's time on a
first run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from tcover.formats.instance import SensorSpec
from tcover.model.candidates import Candidates
from tcover.model.los import (
    LOS_EPS,
    segment_blocked,
    segment_blocked_reference,
    segments_blocked_reference_batch,
)
from tcover.model.terrain import Terrain
from tcover.model.viewshed import in_threads, sensor_kind, sweep_view_bits

NO_VIEW, NORMAL_VIEW, PARTIAL_VIEW = 0, 1, 2


# --------------------------------------------------------------------------------------------
# Terrain normals, view angles and the opposite-views rule.


def terrain_normals(terrain: Terrain) -> np.ndarray:
    """``(ny, nx, 3)`` unit upward normals by central differences (one-sided on the border).

    The gradient uses the line-of-sight heights, so nodata neighbours count with their filled
    height.
    """
    h = terrain.los_heights
    gx = np.empty_like(h)
    gy = np.empty_like(h)
    gx[:, 1:-1] = (h[:, 2:] - h[:, :-2]) / (2 * terrain.dx)
    gx[:, 0] = (h[:, 1] - h[:, 0]) / terrain.dx
    gx[:, -1] = (h[:, -1] - h[:, -2]) / terrain.dx
    gy[1:-1] = (h[2:] - h[:-2]) / (2 * terrain.dy)
    gy[0] = (h[1] - h[0]) / terrain.dy
    gy[-1] = (h[-1] - h[-2]) / terrain.dy
    norm = np.sqrt(gx * gx + gy * gy + 1.0)
    return np.stack([-gx / norm, -gy / norm, 1.0 / norm], axis=-1)


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangent vectors ``(u, v)`` per normal: ``u`` is east projected on the
    tangent plane, ``v = n × u``.  Azimuths on the tangent plane are measured from ``u``."""
    n = normals.reshape(-1, 3)
    u = np.zeros_like(n)
    u[:, 0] = 1.0
    u -= n[:, :1] * n
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(n, u)
    return u.reshape(normals.shape), v.reshape(normals.shape)


def view_kind_reference(viewpoint, target, normal, cos_theta0: float, cos_theta_max: float) -> int:
    """:data:`NORMAL_VIEW`, :data:`PARTIAL_VIEW` or :data:`NO_VIEW` by the cone angles alone.

    ``theta < theta0`` ⇔ ``cos theta > cos theta0`` (angles in ``[0°, 180°]``).
    """
    d = [viewpoint[k] - target[k] for k in range(3)]
    dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if dist == 0.0:
        return NO_VIEW
    cos_theta = (d[0] * normal[0] + d[1] * normal[1] + d[2] * normal[2]) / dist
    if cos_theta > cos_theta0:
        return NORMAL_VIEW
    if cos_theta > cos_theta_max:
        return PARTIAL_VIEW
    return NO_VIEW


def views_opposite(target, normal, a, b, opposite_deg: float) -> bool:
    """Whether viewpoints ``a`` and ``b``, seen from ``target`` and projected on its tangent
    plane, are more than ``opposite_deg`` apart (the 120° rule of paper §III.D)."""
    n = np.asarray(normal, dtype=float)
    pa = np.asarray(a, dtype=float) - target
    pb = np.asarray(b, dtype=float) - target
    pa = pa - pa.dot(n) * n
    pb = pb - pb.dot(n) * n
    cos_angle = pa.dot(pb) / (np.linalg.norm(pa) * np.linalg.norm(pb))
    return math.degrees(math.acos(max(-1.0, min(1.0, cos_angle)))) > opposite_deg


def azimuths(viewpoints, targets_xyz, tangent_u, tangent_v) -> np.ndarray:
    """Azimuth in degrees ``(-180, 180]`` of each viewpoint around its target on the target's
    tangent plane (``viewpoints`` ``(3,)`` or ``(n, 3)``, the rest ``(n, 3)``).  Two partial
    views are opposite iff their :func:`azimuth_gap` exceeds ``opposite_deg``."""
    d = np.asarray(viewpoints, dtype=float) - targets_xyz
    return np.degrees(np.arctan2(np.einsum("ij,ij->i", d, tangent_v),
                                 np.einsum("ij,ij->i", d, tangent_u)))


def azimuth_gap(a, b):
    """Circular difference of azimuths in degrees, in ``[0, 180]``."""
    diff = np.abs(np.asarray(a) - np.asarray(b)) % 360.0
    return np.minimum(diff, 360.0 - diff)


# --------------------------------------------------------------------------------------------
# Visibility rows.


@dataclass(frozen=True)
class Visibility:
    """Packed visibility rows.

    Attributes
    ----------
    target_flat
        ``(N,)`` flat grid index of each target (the valid nodes, ascending).
    target_xyz
        ``(N, 3)`` target positions on the terrain, metres.
    normals, tangent_u, tangent_v
        ``(N, 3)`` unit normal and tangent basis at each target.
    normal_bits
        ``(K, ceil(N/8))`` uint8, bit ``p`` of row ``k``: candidate ``k`` sees target ``p``
        normally (every view without cones).
    partial_bits
        Same shape, partial views; ``None`` without cones.
    cones
        The cone settings, or ``None``.
    """

    target_flat: np.ndarray
    target_xyz: np.ndarray
    normals: np.ndarray
    tangent_u: np.ndarray
    tangent_v: np.ndarray
    normal_bits: np.ndarray
    partial_bits: np.ndarray | None
    cones: object | None

    @property
    def n_targets(self) -> int:
        return self.target_flat.shape[0]

    @property
    def n_candidates(self) -> int:
        return self.normal_bits.shape[0]

    def _unpack(self, bits: np.ndarray, k: int) -> np.ndarray:
        return np.flatnonzero(np.unpackbits(bits[k], count=self.n_targets, bitorder="little"))

    def normal_targets(self, k: int) -> np.ndarray:
        """Targets candidate ``k`` sees normally (every view without cones)."""
        return self._unpack(self.normal_bits, k)

    def partial_targets(self, k: int) -> np.ndarray:
        """Targets candidate ``k`` sees partially (empty without cones)."""
        if self.partial_bits is None:
            return np.zeros(0, dtype=np.int64)
        return self._unpack(self.partial_bits, k)

    def dense(self, partial: bool = False) -> np.ndarray:
        """``(K, N)`` bool matrix of normal (or partial) views."""
        bits = self.partial_bits if partial else self.normal_bits
        if bits is None:
            return np.zeros((self.n_candidates, self.n_targets), dtype=bool)
        return np.unpackbits(bits, axis=1, count=self.n_targets, bitorder="little").astype(bool)

    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Per candidate, the number of normal and of partial views."""
        table = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(1)
        normal = table[self.normal_bits].sum(axis=1)
        partial = (table[self.partial_bits].sum(axis=1) if self.partial_bits is not None
                   else np.zeros_like(normal))
        return normal, partial

    @property
    def nbytes(self) -> int:
        return self.normal_bits.nbytes + (0 if self.partial_bits is None else
                                          self.partial_bits.nbytes)


@njit(cache=True)
def _walk_row(hl, x0, y0, dx, dy, ex, ey, ez, targ, normals, range2, use_cones, cos0, cosmax, eps,
              normal_row, partial_row):
    """One viewpoint's packed rows by the walking kernel (a function of its own: as the body of
    the loop over viewpoints it ran 11% slower, measured)."""
    for p in range(targ.shape[0]):
        kind = sensor_kind(ex, ey, ez, targ, normals, p, range2, use_cones, cos0, cosmax)
        if kind == 0:
            continue
        if segment_blocked(hl, x0, y0, dx, dy, ex, ey, ez, targ[p, 0], targ[p, 1], targ[p, 2],
                           eps):
            continue
        bit = np.uint8(1 << (p & 7))
        if kind == 1:
            normal_row[p >> 3] |= bit
        else:
            partial_row[p >> 3] |= bit


@njit(cache=True, nogil=True)
def _visibility_bits(hl, x0, y0, dx, dy, cand, targ, normals, range2, use_cones, cos0, cosmax,
                     eps, normal_out, partial_out, lo, hi):
    """The walking kernel: rows ``lo .. hi-1`` of the packed normal and partial views, every
    pair walked with :func:`~tcover.model.los.segment_blocked` (releases the GIL:
    :func:`~tcover.model.viewshed.in_threads` runs ranges of viewpoints side by side)."""
    for k in range(lo, hi):
        _walk_row(hl, x0, y0, dx, dy, cand[k, 0], cand[k, 1], cand[k, 2], targ, normals, range2,
                  use_cones, cos0, cosmax, eps, normal_out[k],
                  partial_out[k] if use_cones else normal_out[k])


def _cone_cosines(sensor: SensorSpec) -> tuple[float, float]:
    cones = sensor.cones
    return math.cos(math.radians(cones.theta0_deg)), math.cos(math.radians(cones.theta_max_deg))


@dataclass(frozen=True)
class Targets:
    """The valid nodes as targets: flat index, position on the terrain, normal and tangent
    basis, all ``(N, ...)`` arrays."""

    flat: np.ndarray
    xyz: np.ndarray
    normals: np.ndarray
    tangent_u: np.ndarray
    tangent_v: np.ndarray


def target_normals(terrain: Terrain, flat: np.ndarray) -> np.ndarray:
    """``(len(flat), 3)``: :func:`terrain_normals` at the nodes ``flat`` only, with the same
    arithmetic (so the same bits), without the three ``(ny, nx)`` gradient grids and the
    ``(ny, nx, 3)`` one."""
    h = terrain.los_heights
    ny, nx = h.shape
    i, j = np.divmod(flat, nx)
    # x: central differences inside, one-sided on the first and last column.
    gx = np.empty(flat.size)
    inner = (j > 0) & (j < nx - 1)
    gx[inner] = (h[i[inner], j[inner] + 1] - h[i[inner], j[inner] - 1]) / (2 * terrain.dx)
    first, last = j == 0, j == nx - 1
    gx[first] = (h[i[first], 1] - h[i[first], 0]) / terrain.dx
    gx[last] = (h[i[last], nx - 1] - h[i[last], nx - 2]) / terrain.dx
    gy = np.empty(flat.size)
    inner = (i > 0) & (i < ny - 1)
    gy[inner] = (h[i[inner] + 1, j[inner]] - h[i[inner] - 1, j[inner]]) / (2 * terrain.dy)
    first, last = i == 0, i == ny - 1
    gy[first] = (h[1, j[first]] - h[0, j[first]]) / terrain.dy
    gy[last] = (h[ny - 1, j[last]] - h[ny - 2, j[last]]) / terrain.dy
    del i, j, inner, first, last
    norm = np.sqrt(gx * gx + gy * gy + 1.0)
    return np.stack([-gx / norm, -gy / norm, 1.0 / norm], axis=-1)


def terrain_targets(terrain: Terrain) -> Targets:
    """The targets of a terrain: its valid nodes (ascending flat index), their positions,
    normals (:func:`terrain_normals`) and tangent bases, computed at the targets only."""
    flat = np.flatnonzero(terrain.valid)
    xs, ys = terrain.node_xy(flat)
    xyz = np.column_stack([xs, ys, terrain.heights.ravel()[flat]])
    del xs, ys
    normals = target_normals(terrain, flat)
    u, v = tangent_basis(normals)
    return Targets(flat=flat, xyz=xyz, normals=normals, tangent_u=u, tangent_v=v)


#: Kernels of :func:`view_bits`: ``auto`` (the default: :func:`walk_or_sweep` picks one of the
#: others), the viewshed sweep and the pair-by-pair walk.
METHODS = ("auto", "sweep", "walk")
#: ``auto`` walks every pair on a grid of at most this many nodes when the job is at most
#: :data:`WALK_WORK` pair-cells (viewpoints × targets in range × cells a sight line in range
#: spans).  Measured on this machine (``reports/perf.md``, *Cold start*): on the demo and the
#: small suites the walk takes 0.6-1.3× the sweep's time, at most tens of milliseconds, and the
#: walk's kernels compile in 3 s on a first run, the sweep's in 20 s; the walk's cost per pair
#: grows with what the terrain lets be seen (4 ns a pair-cell on Jacksboro, 2 on the demo), so
#: larger grids keep the sweep, whatever their job.
WALK_NODES = 128 * 128
#: See :data:`WALK_NODES`: at most about 0.4 s of walking on one thread.
WALK_WORK = 1e8


def walk_or_sweep(terrain: Terrain, viewpoints: int, targets: int, sensor: SensorSpec) -> str:
    """``"walk"`` for a job on a small grid (:data:`WALK_NODES`, :data:`WALK_WORK`), else
    ``"sweep"``: the kernel :func:`view_bits` uses by default (both give the same rows bit for
    bit)."""
    if terrain.nx * terrain.ny > WALK_NODES:
        return "sweep"
    side = max(terrain.nx, terrain.ny)
    in_range = targets
    if sensor.range is not None:
        side = min(side, sensor.range / min(terrain.dx, terrain.dy))
        in_range = min(targets, math.pi * sensor.range**2 / (terrain.dx * terrain.dy))
    return "walk" if viewpoints * in_range * side <= WALK_WORK else "sweep"


def view_bits(terrain: Terrain, points: np.ndarray, targets: Targets, sensor: SensorSpec, *,
              method: str = "auto", stats: bool = False):
    """Packed normal and partial (``None`` without cones) view rows of arbitrary viewpoints
    ``points`` ``(K, 3)`` over the targets (fast kernels).

    ``method="sweep"`` (:mod:`tcover.model.viewshed`) decides most pairs from an exact horizon per
    viewpoint and walks the rest; ``"walk"`` walks every pair with
    :func:`~tcover.model.los.segment_blocked`; ``"auto"`` takes the one
    :func:`walk_or_sweep` picks for the job's size.  All give the same rows bit for bit.  With
    ``stats=True`` the kernel's ``(K, 4)`` counts come as a third value (pairs decided by the
    sweep, largest horizon, sectors given up, pairs walked; the walk walks every pair).
    """
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if method == "auto":
        method = walk_or_sweep(terrain, points.shape[0], targets.flat.size, sensor)
    use_cones = sensor.cones is not None
    range2 = np.inf if sensor.range is None else sensor.range**2
    cos0, cosmax = _cone_cosines(sensor) if use_cones else (0.0, 0.0)
    if method == "sweep":
        normal_bits, partial_bits, counts = sweep_view_bits(
            terrain.los_heights, terrain.x0, terrain.y0, terrain.dx, terrain.dy, points,
            targets.flat, targets.xyz, targets.normals, range2, use_cones, cos0, cosmax,
            LOS_EPS)
    elif method == "walk":
        n_bytes = (targets.flat.size + 7) // 8
        normal_bits = np.zeros((points.shape[0], n_bytes), dtype=np.uint8)
        partial_bits = (np.zeros_like(normal_bits) if use_cones
                        else np.zeros((0, n_bytes), np.uint8))
        t = terrain
        hl = np.ascontiguousarray(t.los_heights, dtype=np.float64)
        xyz = np.ascontiguousarray(targets.xyz, dtype=np.float64)
        normals = np.ascontiguousarray(targets.normals, dtype=np.float64)
        in_threads(points.shape[0], lambda lo, hi: _visibility_bits(
            hl, float(t.x0), float(t.y0), float(t.dx), float(t.dy), points, xyz, normals,
            float(range2), use_cones, float(cos0), float(cosmax), LOS_EPS, normal_bits,
            partial_bits, lo, hi))
        counts = np.zeros((points.shape[0], 4), dtype=np.int64)
        counts[:, 3] = targets.flat.size
    else:
        raise ValueError(f"unknown visibility method {method!r}; choose from {METHODS}")
    rows = normal_bits, (partial_bits if use_cones else None)
    return (*rows, counts) if stats else rows


def compute_visibility(terrain: Terrain, candidates: Candidates, sensor: SensorSpec, *,
                       bits=view_bits) -> Visibility:
    """Visibility rows of every candidate over every valid target.

    ``bits`` computes the packed rows, called as :func:`view_bits` is (the default: the kernel
    :func:`walk_or_sweep` picks for the job's size); the build passes
    :func:`tcover.model.cluster.cluster_view_bits` bound to a Dask client to compute them on
    its cluster, in chunks of candidates, with the same kernel: the same rows bit for bit.
    """
    targets = terrain_targets(terrain)
    normal_bits, partial_bits = bits(terrain, candidates.xyz, targets, sensor)
    return Visibility(target_flat=targets.flat, target_xyz=targets.xyz, normals=targets.normals,
                      tangent_u=targets.tangent_u, tangent_v=targets.tangent_v,
                      normal_bits=normal_bits, partial_bits=partial_bits, cones=sensor.cones)


def view_kinds_reference_batch(terrain: Terrain, viewpoints: np.ndarray, targets: np.ndarray,
                               normals: np.ndarray, sensor: SensorSpec) -> np.ndarray:
    """:func:`view_reference` for pairs ``viewpoints[k]``, ``targets[k]`` (``(n, 3)`` each):
    the same rules and arithmetic, vectorised (the sight line by
    :func:`~tcover.model.los.segments_blocked_reference_batch`)."""
    viewpoints = np.asarray(viewpoints, dtype=np.float64).reshape(-1, 3)
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    d = viewpoints - targets
    d2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]
    kinds = np.full(len(d), NORMAL_VIEW)
    if sensor.range is not None:
        kinds[d2 > sensor.range**2] = NO_VIEW
    if sensor.cones is not None:
        cos0, cosmax = _cone_cosines(sensor)
        dist = np.sqrt(d2)
        with np.errstate(divide="ignore", invalid="ignore"):
            cos = (d[:, 0] * normals[:, 0] + d[:, 1] * normals[:, 1]
                   + d[:, 2] * normals[:, 2]) / dist
        cone = np.where(cos > cos0, NORMAL_VIEW, np.where(cos > cosmax, PARTIAL_VIEW, NO_VIEW))
        cone[dist == 0.0] = NO_VIEW
        kinds = np.where(kinds == NO_VIEW, NO_VIEW, cone)
    check = kinds != NO_VIEW
    t = terrain
    blocked = segments_blocked_reference_batch(t.los_heights, t.x0, t.y0, t.dx, t.dy,
                                               viewpoints[check], targets[check])
    kinds[np.flatnonzero(check)[blocked]] = NO_VIEW
    return kinds


def view_reference(terrain: Terrain, viewpoint, target, normal, sensor: SensorSpec) -> int:
    """What ``viewpoint`` sees of ``target`` by the reference rules: a view kind constant."""
    d = [viewpoint[k] - target[k] for k in range(3)]
    d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    if sensor.range is not None and d2 > sensor.range**2:
        return NO_VIEW
    kind = NORMAL_VIEW
    if sensor.cones is not None:
        kind = view_kind_reference(viewpoint, target, normal, *_cone_cosines(sensor))
        if kind == NO_VIEW:
            return NO_VIEW
    t = terrain
    if segment_blocked_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, viewpoint, target):
        return NO_VIEW
    return kind
