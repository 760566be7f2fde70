"""Seeded synthetic terrains in the paper's families (hills, valleys, ridges, flat, undulations)
plus ``mixed`` (a blend of two of them).

Each family is a sum of a few random features on a smooth noise background, scaled so the
highest feature is about ``relief`` metres and the lowest node is at 0 m.  The same
``(family, rows, cols, relief, seed)`` always gives the same heights.  Rows are south first.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

_BASE_FAMILIES = ("hills", "valleys", "ridges", "flat", "undulations")


def _grid(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates in units of the larger side, so features stay round on oblong grids."""
    side = max(rows, cols) - 1
    v, u = np.mgrid[0:rows, 0:cols].astype(np.float64) / side
    return u, v


def _smooth_noise(rng: np.random.Generator, rows: int, cols: int, scale: float) -> np.ndarray:
    """Gaussian-filtered white noise with unit standard deviation; ``scale`` is the correlation
    length as a fraction of the larger side."""
    noise = rng.standard_normal((rows, cols))
    smooth = ndimage.gaussian_filter(noise, sigma=max(scale * max(rows, cols), 0.5), mode="reflect")
    std = smooth.std()
    return smooth / std if std > 0 else smooth


def _hills(rng, rows, cols, relief):
    u, v = _grid(rows, cols)
    h = 0.05 * relief * _smooth_noise(rng, rows, cols, 0.05)
    for _ in range(rng.integers(4, 9)):
        cu, cv = rng.uniform(0.05, 0.95, size=2) * [u.max(), v.max()]
        sigma = rng.uniform(0.06, 0.16)
        h += rng.uniform(0.4, 1.0) * relief * np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / (2 * sigma**2))
    return h


def _distance_to_curve(u, v, rng):
    """Distance to a gently wandering line across the grid, and the line's coordinate along."""
    angle = rng.uniform(0, np.pi)
    cu, cv = rng.uniform(0.3, 0.7, size=2) * [u.max(), v.max()]
    along = (u - cu) * np.cos(angle) + (v - cv) * np.sin(angle)
    across = -(u - cu) * np.sin(angle) + (v - cv) * np.cos(angle)
    wander = rng.uniform(0.02, 0.08) * np.sin(2 * np.pi * along / rng.uniform(0.4, 1.0)
                                              + rng.uniform(0, 2 * np.pi))
    return np.abs(across - wander), along


def _valleys(rng, rows, cols, relief):
    u, v = _grid(rows, cols)
    h = relief + 0.05 * relief * _smooth_noise(rng, rows, cols, 0.05)
    for _ in range(rng.integers(2, 4)):
        dist, _ = _distance_to_curve(u, v, rng)
        width = rng.uniform(0.05, 0.12)
        h -= rng.uniform(0.5, 1.0) * relief * np.exp(-(dist**2) / (2 * width**2))
    return h


def _ridges(rng, rows, cols, relief):
    u, v = _grid(rows, cols)
    ridged = 1.0 - np.abs(np.tanh(_smooth_noise(rng, rows, cols, 0.04)))
    h = 0.15 * relief * ridged
    for _ in range(rng.integers(2, 5)):
        dist, along = _distance_to_curve(u, v, rng)
        half_length = rng.uniform(0.25, 0.5)
        beyond = np.maximum(np.abs(along) - half_length, 0.0)
        width = rng.uniform(0.03, 0.07)
        h += rng.uniform(0.5, 1.0) * relief * np.exp(-(dist**2 + beyond**2) / (2 * width**2))
    return h


def _flat(rng, rows, cols, relief):
    u, v = _grid(rows, cols)
    h = 0.03 * relief * _smooth_noise(rng, rows, cols, 0.08)
    for _ in range(2):
        cu, cv = rng.uniform(0.2, 0.8, size=2) * [u.max(), v.max()]
        sigma = rng.uniform(0.15, 0.3)
        h += 0.15 * relief * np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / (2 * sigma**2))
    return h


def _undulations(rng, rows, cols, relief):
    u, v = _grid(rows, cols)
    h = 0.03 * relief * _smooth_noise(rng, rows, cols, 0.03)
    for _ in range(rng.integers(3, 7)):
        angle = rng.uniform(0, np.pi)
        wavelength = rng.uniform(0.15, 0.5)
        phase = rng.uniform(0, 2 * np.pi)
        along = u * np.cos(angle) + v * np.sin(angle)
        h += rng.uniform(0.1, 0.25) * relief * np.sin(2 * np.pi * along / wavelength + phase)
    return h


def _mixed(rng, rows, cols, relief):
    first, second = rng.choice(len(_BASE_FAMILIES), size=2, replace=False)
    weight = rng.uniform(0.3, 0.7)
    a = _FAMILY_BUILDERS[_BASE_FAMILIES[first]](rng, rows, cols, relief)
    b = _FAMILY_BUILDERS[_BASE_FAMILIES[second]](rng, rows, cols, relief)
    return weight * a + (1 - weight) * b


_FAMILY_BUILDERS = {
    "hills": _hills,
    "valleys": _valleys,
    "ridges": _ridges,
    "flat": _flat,
    "undulations": _undulations,
    "mixed": _mixed,
}


def generate_heights(family: str, rows: int, cols: int, *, relief: float = 100.0,
                     seed: int = 0) -> np.ndarray:
    """A synthetic height field.

    Parameters
    ----------
    family
        ``hills``, ``valleys``, ``ridges``, ``flat``, ``undulations`` or ``mixed``.
    rows, cols
        Grid size in nodes (at least 2 each).
    relief
        Height scale of the features in metres.
    seed
        Seed of the random generator.

    Returns
    -------
    numpy.ndarray
        ``(rows, cols)`` float64 heights in metres, south row first, lowest node at 0 m.
    """
    if family not in _FAMILY_BUILDERS:
        raise ValueError(f"unknown terrain family {family!r}")
    rng = np.random.default_rng(seed)
    heights = _FAMILY_BUILDERS[family](rng, rows, cols, float(relief))
    return heights - heights.min()
