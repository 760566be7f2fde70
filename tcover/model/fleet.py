"""The operational mission model (docs/design.md §14): how the ``fleet`` section of an instance
(:mod:`tcover.formats.fleet`) is flown.

Without a ``fleet`` section an instance is the paper's problem: open paths, one sum of lengths.
With one, each UAV flies up to ``sorties`` *sorties* (one battery each), ``turnaround`` seconds
apart, within ``endurance`` seconds and/or ``max_length`` metres each, from a launch site and
(with ``return``) back to it, and the objective may be the *makespan*.  Decisions, written down
here and in the README's model section:

* **Flight time** of a sortie: the vertical climb from the ground to its first vertex at
  ``speed.climb``, then per segment ``max(horizontal / cruise, climb / climb rate or descent /
  descent rate)``, then the descent from its last vertex to the ground at ``speed.descent``, plus
  ``speed.capture`` seconds per viewpoint it visits, plus with a camera ``photo_time`` per photo
  of each viewpoint's capture plan (:mod:`tcover.model.camera`).  Take-off and landing count because the
  battery pays for them.  :func:`sortie_time` is the one function that computes it; the
  verifier has its own.
* **Where sorties begin.**  A UAV's first sortie takes off at its launch site (the flight-graph
  node nearest it, at the ceiling level, as start positions are), or, without one, at its
  first viewpoint.  Every later sortie takes off where the previous one landed — the battery is
  swapped where the UAV is.  With ``return`` every sortie lands where it took off, so all of a
  UAV's sorties share that base.
* **Makespan** of a UAV: the sum of its sorties' flight times plus ``turnaround`` between
  consecutive ones; of the plan, the largest over the UAVs.
"""


from __future__ import annotations

import numpy as np

from tcover.formats.fleet import Speeds


def segment_times(points: np.ndarray, speed: Speeds) -> np.ndarray:
    """Seconds for each segment of a polyline ``(n, 3)``: the slower of its horizontal leg at
    cruise speed and its vertical leg at the climb or descent speed."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 2:
        return np.zeros(0)
    step = np.diff(points, axis=0)
    horizontal = np.hypot(step[:, 0], step[:, 1]) / speed.cruise
    dz = step[:, 2]
    vertical = np.where(dz > 0, dz / speed.climb, -dz / speed.descent)
    return np.maximum(horizontal, vertical)


def sortie_time(flight: np.ndarray, speed: Speeds, captures: int, ground_first: float,
                ground_last: float, photo_seconds: float = 0.0) -> float:
    """Seconds of flight of one sortie (module docstring): climb from ``ground_first`` (metres)
    to its first vertex, the polyline, descent to ``ground_last``, ``captures`` captures and
    ``photo_seconds``, the camera's photos at its viewpoints (:mod:`tcover.model.camera`; 0
    without a camera)."""
    flight = np.asarray(flight, dtype=np.float64).reshape(-1, 3)
    if len(flight) == 0:
        return 0.0
    climb = max(flight[0, 2] - ground_first, 0.0) / speed.climb
    descent = max(flight[-1, 2] - ground_last, 0.0) / speed.descent
    return float(climb + segment_times(flight, speed).sum() + descent + captures * speed.capture
                 + photo_seconds)


def uav_time(sortie_times: list[float], turnaround: float) -> float:
    """Seconds from a UAV's first take-off to its last landing."""
    return float(sum(sortie_times) + turnaround * max(len(sortie_times) - 1, 0))


def makespan(uav_times: list[float]) -> float:
    """Seconds until the last UAV lands."""
    return max(uav_times, default=0.0)

