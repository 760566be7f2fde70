"""Fewer waypoints for a hidden flight (``tcover export --simplify``).

A flight follows the hidden graph vertex by vertex, which on a real DEM can mean thousands of
waypoints, more than many autopilots store.  Greedily from each kept vertex, the farthest later
vertex (within ``window`` vertices, never past a viewpoint) whose straight chord passes the
flight graph's own exact edge test (:func:`tcover.hidden.hidden_segments`: every point in the
corridor and hidden with the margin) replaces the vertices in between.  Viewpoints stay
vertices, in order, so coverage is unchanged and a chord is never longer than the path it
replaces.  The result is a new plan; the caller verifies it with the
reference rules before it is used.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tcover.hidden import hidden_segments
from tcover.problem import Problem
from tcover.solution import Solution, UAVPlan, polyline_length, viewpoint_vertices


def simplify_flight(problem: Problem, flight: np.ndarray, viewpoints: np.ndarray, *,
                    window: int = 64) -> np.ndarray:
    """The kept vertices of ``flight`` (``(n, 3)``), first and last and every viewpoint's
    included."""
    n = len(flight)
    if n <= 2:
        return flight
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


def simplify_solution(problem: Problem, solution: Solution, *, window: int = 64) -> Solution:
    """The solution with every UAV's flight simplified and its lengths recomputed (bounds and
    gaps dropped: a chord may be shorter than any path of the graph they were proven on)."""
    plans = []
    for plan in solution.uavs:
        flight = simplify_flight(problem, plan.flight, plan.viewpoints, window=window) \
            if len(plan.flight) else plan.flight
        plans.append(UAVPlan(viewpoints=plan.viewpoints, flight=flight,
                             length=polyline_length(flight)))
    return dataclasses.replace(solution, uavs=tuple(plans),
                               total_length=sum(p.length for p in plans), lower_bound=None,
                               gap=None)
