"""Fewer waypoints for a hidden flight (``tcover export --simplify``).

A flight follows the hidden graph vertex by vertex, which on a real DEM can mean thousands of
waypoints, more than many autopilots store.  Greedily from each kept vertex, the farthest later
vertex (within ``window`` vertices, never past a viewpoint) whose straight chord passes the
flight graph's own exact edge test (:func:`tcover.model.hidden.hidden_segments`: every point in the
corridor and hidden with the margin) replaces the vertices in between.  Viewpoints stay
vertices, in order, so coverage is unchanged and a chord is never longer than the path it
replaces.

A fleet plan (docs/design.md §14) is simplified sortie by sortie: each sortie keeps its take-off and
landing vertices (the launch site, with ``return`` the same one) and every viewpoint, and its
length and flight time are stated again (:func:`tcover.model.fleet.sortie_time`, the ground under
the first and last vertices as the verifier reads it); a chord is never slower than the path
it replaces (its horizontal and vertical legs are no longer than the path's), so the limits
still hold, and the UAV's time and the makespan are summed again.

With ``fits`` (a test of a simplified flight, such as a mission's item count against
``--max-items``), a flight that does not fit is simplified again with ever wider windows
(:data:`WINDOWS`, the last unbounded) until it fits or no window is left.  The result is a new
plan; the caller verifies it with the reference rules before it is used.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from tcover.formats.solution import Solution, Sortie, UAVPlan, polyline_length, viewpoint_vertices
from tcover.model.camera import time_of_photos
from tcover.model.fleet import makespan, sortie_time
from tcover.model.hidden import hidden_segments
from tcover.model.missions import plan_of_sorties
from tcover.model.problem import Problem

#: Windows tried in turn for a flight that does not fit (``None``: up to the next viewpoint).
WINDOWS = (64, 256, 1024, None)

#: ``fits(flight, viewpoints, photos) -> bool``: whether a simplified flight is short enough
#: (``photos``: its viewpoints' recorded photos, ``None`` without a camera).
Fits = Callable[[np.ndarray, np.ndarray, tuple | None], bool]


def simplify_flight(problem: Problem, flight: np.ndarray, viewpoints: np.ndarray, *,
                    window: int | None = 64) -> np.ndarray:
    """The kept vertices of ``flight`` (``(n, 3)``), first and last and every viewpoint's
    included; ``window=None`` looks as far as the next viewpoint."""
    n = len(flight)
    if n <= 2:
        return flight
    window = n if window is None else window
    # the caller verified the plan, so every viewpoint is a vertex
    must = sorted(set(viewpoint_vertices(flight, viewpoints)) | {0, n - 1})
    kept = [0]
    for stop in must[1:]:
        i = kept[-1]
        while i < stop:
            ends = np.arange(i + 1, min(stop, i + window) + 1)
            ok = hidden_segments(problem.terrain, problem.exposure, problem.instance.flight,
                                 np.repeat(flight[i][None], len(ends), axis=0), flight[ends])
            ok[0] = True  # the flight's own segment
            i = int(ends[np.flatnonzero(ok)[-1]])
            kept.append(i)
    return flight[kept]


def _fitted(problem: Problem, flight: np.ndarray, viewpoints: np.ndarray, photos,
            window: int | None, fits: Fits | None) -> np.ndarray:
    """``flight`` simplified with ``window``, then, while it does not ``fits`` (with the
    viewpoints' ``photos``), with the wider windows of :data:`WINDOWS` (the last try is
    returned either way)."""
    if not len(flight):
        return flight
    simpler = simplify_flight(problem, flight, viewpoints, window=window)
    if fits is None or window is None:
        return simpler
    for wider in WINDOWS:
        if fits(simpler, viewpoints, photos):
            break
        if wider is None or wider > window:
            simpler = simplify_flight(problem, flight, viewpoints, window=wider)
    return simpler


def _simplify_sorties(problem: Problem, plan: UAVPlan, window: int | None,
                      fits: Fits | None) -> UAVPlan:
    fleet = problem.rules
    ground = problem.terrain.height_at
    camera = problem.instance.sensor.camera
    sorties = []
    for k, sortie in enumerate(plan.sorties):
        photos = None if plan.photos is None else plan.sortie_photos(k)
        flight = _fitted(problem, sortie.flight, sortie.viewpoints, photos, window, fits)
        seconds = sortie_time(flight, fleet.speed, len(sortie.viewpoints),
                              float(ground(flight[0, 0], flight[0, 1])),
                              float(ground(flight[-1, 0], flight[-1, 1])),
                              time_of_photos(camera, photos or ()))
        sorties.append(Sortie(viewpoints=sortie.viewpoints, flight=flight,
                              length=polyline_length(flight), flight_time_s=seconds))
    return dataclasses.replace(plan_of_sorties(sorties, fleet.turnaround), photos=plan.photos)


def simplify_solution(problem: Problem, solution: Solution, *, window: int | None = 64,
                      fits: Fits | None = None) -> Solution:
    """The solution with every UAV's flight (a fleet plan's: every sortie's) simplified and its
    lengths (and flight times and makespan) recomputed; bounds and gaps dropped: a chord may be
    shorter than any path of the graph they were proven on.  ``fits``: module docstring."""
    plans = []
    for plan in solution.uavs:
        if plan.sorties is not None and problem.missions:
            plans.append(_simplify_sorties(problem, plan, window, fits))
            continue
        flight = _fitted(problem, plan.flight, plan.viewpoints, plan.photos, window, fits)
        plans.append(UAVPlan(viewpoints=plan.viewpoints, flight=flight,
                             length=polyline_length(flight), photos=plan.photos))
    changes = {}
    if problem.missions and solution.makespan_s is not None:
        changes["makespan_s"] = makespan([p.flight_time_s or 0.0 for p in plans])
    return dataclasses.replace(solution, uavs=tuple(plans),
                               total_length=sum(p.length for p in plans), lower_bound=None,
                               gap=None, **changes)
