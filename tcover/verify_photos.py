"""The verifier's own statement of what a camera's photos see (docs/design.md §19.3): the
pinhole frustum of a recorded photo, edges included, computed here with its own arithmetic and
never the model's (:mod:`tcover.model.camera`), whose credit it checks.
"""

from __future__ import annotations

import math

import numpy as np


def in_photo_reference(directions: np.ndarray, yaw: float, pitch: float, camera) -> np.ndarray:
    """``(n,)`` bool: directions ``(n, 3)`` (metres, x east, y north, z up) inside the photo
    at ``yaw`` (degrees clockwise from north) and gimbal ``pitch`` (degrees above the
    horizontal) of ``camera``, edges included (docs/design.md §19): the verifier's own
    statement, turning each direction into the camera's frame (yaw about z, then pitch about
    the camera's right axis) and comparing with the half fields of view."""
    psi, theta = math.radians(yaw), math.radians(pitch)
    x, y, z = directions[:, 0], directions[:, 1], directions[:, 2]
    side = x * math.cos(psi) - y * math.sin(psi)  # to the camera's right
    level = x * math.sin(psi) + y * math.cos(psi)  # along the heading, horizontally
    ahead = level * math.cos(theta) + z * math.sin(theta)
    above = z * math.cos(theta) - level * math.sin(theta)
    return ((ahead > 0) & (np.abs(side) <= ahead * math.tan(math.radians(camera.hfov) / 2))
            & (np.abs(above) <= ahead * math.tan(math.radians(camera.vfov) / 2)))


def outside_photos(camera, viewpoints: np.ndarray, photos, proposed: np.ndarray,
                   targets_xyz: np.ndarray) -> np.ndarray:
    """``(k, N)`` bool: the ``proposed`` views ``(k, N)`` of viewpoint ``k`` outside every one
    of its ``photos[k]`` (what ``camera`` does not credit), by :func:`in_photo_reference`."""
    outside = np.zeros_like(proposed)
    for k, shots in enumerate(photos):
        idx = np.flatnonzero(proposed[k])
        d = targets_xyz[idx] - viewpoints[k]
        inside = np.zeros(idx.size, dtype=bool)
        for yaw, pitch in np.asarray(shots).reshape(-1, 2).tolist():
            inside |= in_photo_reference(d, yaw, pitch, camera)
        outside[k, idx[~inside]] = True
    return outside


def plan_views(plans) -> tuple[np.ndarray, tuple | None]:
    """The distinct viewpoints ``(k, 3)`` of these UAV plans and, when they record photos,
    each one's photos ``(j, 2)`` (those of every visit to it together)."""
    plans = [p for p in plans if len(p.viewpoints)]
    if not plans:
        return np.zeros((0, 3)), None
    points, where = np.unique(np.concatenate([p.viewpoints for p in plans]), axis=0,
                              return_inverse=True)
    if any(p.photos is None for p in plans):
        return points, None
    shots = [s for p in plans for s in p.photos]
    return points, tuple(np.concatenate([np.zeros((0, 2))] + [shots[i] for i in
                                                              np.flatnonzero(where.ravel() == k)])
                         for k in range(len(points)))
