"""The camera (docs/design.md §19): what a photo sees, and each viewpoint's capture plan.

Without ``sensor.camera`` a viewpoint sees in every direction (the paper's sensor) and takes no
photo the model times: every plan is :func:`no_camera`'s.  With one:

* A photo is a pinhole frustum: yaw ``ψ`` (degrees clockwise from the frame's +y, north),
  gimbal pitch ``θ`` (degrees above the horizontal), full fields of view ``hfov`` × ``vfov``,
  no roll.  A direction ``d`` from the viewpoint is inside iff, in the camera's axes (forward
  ``f``, right ``r``, up ``u``), ``|d·r| ≤ (d·f) tan(hfov/2)`` and ``|d·u| ≤ (d·f) tan(vfov/2)``
  (:func:`in_photos`).
* A viewpoint may take photos at the orientations of a fixed grid (:func:`orientations`): yaws
  every ``hfov/2`` around the circle (the heading is free: a multirotor yaws to each photo),
  pitches from the gimbal's ``min`` to its ``max`` every ``vfov/2`` at most, so neighbouring
  photos overlap by half a field of view.  A target is *credited* to a viewpoint only when it
  sees it (the rows of :mod:`tcover.model.visibility`) inside one of those frusta, shrunk by
  :data:`FRUSTUM_SHRINK` so that the verifier's own plain test, inclusive at the edges, never
  disagrees on a target the model credits.  The rows are cut to the credited targets.
* The viewpoint's *capture plan* is a greedy set cover of its credited targets by those frusta
  (:func:`greedy_cover`: each step the photo adding the most), its photos in the grid's order
  (by yaw, then pitch from the top); each photo costs ``photo_time`` seconds of flight.
  It covers everything the viewpoint is credited with, whoever else sees it, so a viewpoint's
  seconds are known before any solver runs: what the solvers time.
* A plan's photos are then a *joint* cover over all its viewpoints together
  (:func:`joint_photos`): a target two viewpoints see is taken once, and no viewpoint takes
  more photos than its own plan, so the plan sees the same and no sortie is slower than its
  solver counted.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, replace

import numpy as np

from tcover.formats.instance import CameraSpec
from tcover.model.candidates import Candidates
from tcover.model.visibility import Visibility

#: Relative shrink of the frustum's tangents when the model credits a target: rounding in the
#: verifier's independent arithmetic (about 1e-15 relative) stays far inside it.
FRUSTUM_SHRINK = 1e-9
#: Targets a viewpoint's frusta are tested on at a time (bounds the ``(photos, targets)`` masks).
TARGET_CHUNK = 65536


@dataclass(frozen=True)
class CapturePlans:
    """Per candidate viewpoint, the photos taken there and the seconds they take.

    Attributes
    ----------
    photos
        One ``(k, 2)`` array per candidate: each photo's ``(yaw, pitch)`` in degrees (yaw
        clockwise from north, pitch above the horizontal, -90 straight down).
    photo_seconds
        ``(n_candidates,)`` seconds of photos at each candidate: ``photo_time`` times its
        photos (all 0 without a camera).
    """

    photos: tuple[np.ndarray, ...]
    photo_seconds: np.ndarray

    @property
    def count(self) -> np.ndarray:
        """``(n_candidates,)`` photos per candidate."""
        return np.array([len(p) for p in self.photos], dtype=np.int64)


def describe_camera(camera: CameraSpec, plans: CapturePlans) -> str:
    """One line for ``tcover info``: the camera and its capture plans."""
    count = plans.count
    mean = count.mean() if count.size else 0.0
    return (f"{camera.hfov:g}° × {camera.vfov:g}°, gimbal pitch {camera.pitch[0]:g}.."
            f"{camera.pitch[1]:g}°, {camera.photo_time:g} s a photo; {int(count.sum()):,} photos "
            f"over {count.size:,} viewpoints ({mean:.1f} each, at most "
            f"{int(count.max(initial=0))})")


def time_of_photos(camera: CameraSpec | None, photos) -> float:
    """Seconds the ``photos`` (one ``(k, 2)`` array per viewpoint) take: ``photo_time`` each;
    0 without a camera."""
    return 0.0 if camera is None else sum(len(p) for p in photos) * camera.photo_time


def no_camera(count: int) -> CapturePlans:
    """The plans of ``count`` candidates without a camera: no photo timed, no second spent."""
    empty = np.zeros((0, 2))
    return CapturePlans(photos=(empty,) * count, photo_seconds=np.zeros(count))


def orientations(camera: CameraSpec) -> np.ndarray:
    """``(m, 2)`` the ``(yaw, pitch)`` (degrees) a photo may be taken at (module docstring):
    yaws every ``hfov/2`` from 0, pitches evenly from the gimbal's ``max`` down to its ``min``,
    at most ``vfov/2`` apart (one pitch for a fixed gimbal)."""
    yaws = np.arange(math.ceil(360.0 / (camera.hfov / 2))) * (360.0 / math.ceil(
        360.0 / (camera.hfov / 2)))
    low, high = camera.pitch
    steps = math.ceil((high - low) / (camera.vfov / 2)) if high > low else 0
    pitches = np.linspace(high, low, steps + 1)
    yaw, pitch = np.meshgrid(yaws, pitches, indexing="ij")
    return np.column_stack([yaw.ravel(), pitch.ravel()])


def camera_axes(photos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward, right and up unit vectors ``(m, 3)`` of photos ``(m, 2)`` (yaw, pitch in
    degrees; x east, y north, z up)."""
    yaw, pitch = np.radians(photos[:, 0]), np.radians(photos[:, 1])
    sy, cy, sp, cp = np.sin(yaw), np.cos(yaw), np.sin(pitch), np.cos(pitch)
    forward = np.column_stack([sy * cp, cy * cp, sp])
    right = np.column_stack([cy, -sy, np.zeros_like(sy)])
    up = np.column_stack([-sy * sp, -cy * sp, cp])
    return forward, right, up


def in_photos(directions: np.ndarray, photos: np.ndarray, camera: CameraSpec,
              shrink: float = FRUSTUM_SHRINK) -> np.ndarray:
    """``(m, n)`` bool: direction ``n`` (rows of ``(n, 3)``, metres) inside photo ``m``'s frustum,
    its tangents shrunk by ``shrink`` (relative)."""
    forward, right, up = camera_axes(np.asarray(photos, dtype=np.float64).reshape(-1, 2))
    th = math.tan(math.radians(camera.hfov / 2)) * (1 - shrink)
    tv = math.tan(math.radians(camera.vfov / 2)) * (1 - shrink)
    ahead = forward @ directions.T
    return ((ahead > 0) & (np.abs(right @ directions.T) <= th * ahead)
            & (np.abs(up @ directions.T) <= tv * ahead))


def greedy_cover(members: np.ndarray) -> list[int]:
    """Columns of ``members`` ``(m, n)`` bool covered by few rows: each step the row covering
    the most columns still uncovered (lowest index on ties), until every column some row
    covers is covered.  Columns with one membership pattern are merged first."""
    if members.shape[1] == 0:
        return []
    patterns, weight = np.unique(np.packbits(members, axis=0).T, axis=0, return_counts=True)
    covers = np.unpackbits(patterns.T, axis=0, count=members.shape[0]).astype(bool)
    left = covers.any(axis=0)
    chosen = []
    while left.any():
        gains = (covers[:, left] * weight[left]).sum(axis=1)
        best = int(np.argmax(gains))
        chosen.append(best)
        left &= ~covers[best]
    return chosen


def viewpoint_plan(viewpoint: np.ndarray, targets_xyz: np.ndarray, camera: CameraSpec,
                   grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For one viewpoint ``(3,)`` and the targets ``(n, 3)`` it sees: which are credited (inside
    some frustum of ``grid``) and the photos ``(k, 2)`` of its capture plan."""
    members = np.zeros((len(grid), len(targets_xyz)), dtype=bool)
    for start in range(0, len(targets_xyz), TARGET_CHUNK):
        part = targets_xyz[start:start + TARGET_CHUNK] - viewpoint
        members[:, start:start + TARGET_CHUNK] = in_photos(part, grid, camera)
    return members.any(axis=0), grid[sorted(greedy_cover(members))]


def _seen(visibility: Visibility, k: int) -> np.ndarray:
    """Targets candidate ``k`` sees, normally or partially."""
    return np.union1d(visibility.normal_targets(k), visibility.partial_targets(k))


def _cut(visibility: Visibility, kept: list[np.ndarray]) -> Visibility:
    """The rows cut to the targets ``kept[k]`` of each candidate ``k``."""
    normal = visibility.normal_bits.copy()
    partial = None if visibility.partial_bits is None else visibility.partial_bits.copy()
    for k, targets in enumerate(kept):
        keep = np.zeros(visibility.n_targets, dtype=bool)
        keep[targets] = True
        mask = np.packbits(keep, bitorder="little")
        normal[k] &= mask
        if partial is not None:
            partial[k] &= mask
    return replace(visibility, normal_bits=normal, partial_bits=partial)


def capture_plans(visibility: Visibility, candidates: Candidates,
                  camera: CameraSpec | None) -> tuple[CapturePlans, Visibility]:
    """Every candidate's capture plan and the rows cut to the targets its photos credit
    (module docstring); without a camera :func:`no_camera` and the rows unchanged."""
    if camera is None:
        return no_camera(candidates.count), visibility
    grid = orientations(camera)
    photos, kept = [], []
    for k in range(candidates.count):
        seen = _seen(visibility, k)
        credited, plan = viewpoint_plan(candidates.xyz[k], visibility.target_xyz[seen], camera,
                                        grid)
        photos.append(plan)
        kept.append(seen[credited])
    seconds = np.array([len(p) for p in photos], dtype=np.float64) * camera.photo_time
    return (CapturePlans(photos=tuple(photos), photo_seconds=seconds),
            _cut(visibility, kept))


def cut_to_photos(visibility: Visibility, viewpoints: np.ndarray, photos, camera: CameraSpec
                  ) -> Visibility:
    """The rows of ``viewpoints`` ``(k, 3)`` cut to the targets inside their ``photos`` (one
    ``(j, 2)`` array per viewpoint): what a plan's photos credit from wherever the viewpoints
    are (``tcover risk`` moves them)."""
    kept = []
    for k, shots in enumerate(photos):
        seen = _seen(visibility, k)
        inside = in_photos(visibility.target_xyz[seen] - viewpoints[k], shots, camera)
        kept.append(seen[inside.any(axis=0)])
    return _cut(visibility, kept)


def _joint_sets(visibility: Visibility, candidates: Candidates, camera: CameraSpec,
                grid: np.ndarray, visited: list[int], wanted: np.ndarray) -> tuple[list, int]:
    """The photos the joint cover chooses from: per visited candidate and grid orientation,
    ``(candidate, orientation, element ids)``.  An element is a wanted target some visited
    candidate sees normally (any photo of such a candidate holding it will do), or a pair
    ``(candidate, target)`` of a wanted target seen only partially (cones: each of its partial
    views must stay credited, or a pair of them could be lost)."""
    normal_any = np.zeros(visibility.n_targets, dtype=bool)
    for c in visited:
        normal_any[visibility.normal_targets(c)] = True
    normal_any &= wanted
    sets, next_id = [], visibility.n_targets
    for c in visited:
        normal = visibility.normal_targets(c)
        normal = normal[wanted[normal]]
        partial = visibility.partial_targets(c)
        partial = partial[wanted[partial] & ~normal_any[partial]]
        pair_ids = next_id + np.arange(len(partial))
        next_id += len(partial)
        here = candidates.xyz[c]
        m_normal = in_photos(visibility.target_xyz[normal] - here, grid, camera)
        m_partial = in_photos(visibility.target_xyz[partial] - here, grid, camera)
        for o in range(len(grid)):
            sets.append((c, o, np.concatenate([normal[m_normal[o]], pair_ids[m_partial[o]]])))
    return sets, next_id


def joint_photos(visibility: Visibility, candidates: Candidates, camera: CameraSpec,
                 plans: CapturePlans, visited: list[int], wanted: np.ndarray
                 ) -> dict[int, np.ndarray]:
    """The photos a plan takes at each of its ``visited`` candidates (docs/design.md §19.2): a
    greedy cover, over the photos of every visited candidate's grid together, of what the plan
    is credited with among the ``wanted`` targets (``S_c``) — so a target two viewpoints
    see is taken once — each viewpoint's count capped by its own capture plan's (where the
    joint cover would take more there, its own plan, which holds everything it is credited
    with, is taken instead).  The plan sees what it saw with every viewpoint's own plan, and no
    viewpoint's photos take longer than the solvers counted.  Lazy greedy: each step the photo
    adding the most elements still uncovered, the earliest (candidate order, then the grid's)
    among equals."""
    visited = sorted(set(int(c) for c in visited))
    grid = orientations(camera)
    sets, size = _joint_sets(visibility, candidates, camera, grid, visited, wanted)
    covered = np.zeros(size, dtype=bool)
    heap = [(-len(ids), k) for k, (_, _, ids) in enumerate(sets) if len(ids)]
    heapq.heapify(heap)
    chosen: dict[int, list[int]] = {c: [] for c in visited}
    while heap:
        stale, k = heapq.heappop(heap)
        gain = int((~covered[sets[k][2]]).sum())
        if gain == 0:
            continue
        if gain < -stale:  # an old count: put it back with the true one
            heapq.heappush(heap, (-gain, k))
            continue
        covered[sets[k][2]] = True
        chosen[sets[k][0]].append(sets[k][1])
    return {c: grid[sorted(o)] if len(o) <= len(plans.photos[c]) else plans.photos[c]
            for c, o in chosen.items()}
