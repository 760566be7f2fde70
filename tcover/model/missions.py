"""Missions of a fleet (docs/design.md §14): sorties into flights, flight times, makespan, reach.

A solver returns, per UAV, its sorties as lists of candidate viewpoints
(:class:`~tcover.solver.SolverResult`); the rules of :mod:`tcover.model.fleet` say where each takes
off and lands.  Here they become flight polylines, lengths and flight times:

* A UAV's *base* is its launch site's graph node, or without one the first viewpoint of its
  first sortie.  Its first sortie takes off there; every later sortie where the previous one
  landed.  With ``return`` a sortie lands where it took off.
* A leg between consecutive stops is the shortest hidden polyline
  (:meth:`~tcover.model.distances.DistanceOracle.polyline`), except that a leg *into* a launch site is
  drawn as the reversed path out of it, so that a sortie's return legs all follow the launch
  site's one shortest-path tree, whose times the oracle knows for every viewpoint
  (:meth:`~tcover.model.distances.DistanceOracle.site_time_rows`).
* A sortie's time is :func:`tcover.model.fleet.sortie_time` of its polyline (take-off climb, legs,
  landing descent, captures); a UAV's adds the turnarounds; the makespan is the largest.

:func:`check_reach` refuses at build time a fleet whose limits let no sortie reach any
viewpoint; :func:`unreached_figures` says, for a plan that sees only part of ``S_c``, how much
of the rest no single sortie can reach and how much the sorties ran out for.
"""

from __future__ import annotations

import math

import numpy as np

from tcover.errors import InputError
from tcover.formats.solution import Sortie, UAVPlan, Unreached, polyline_length
from tcover.model.coverage import coverable_by
from tcover.model.fleet import sortie_time, uav_time


def ground_height(problem, node: int) -> float:
    """Terrain height (metres) under a graph node."""
    flat = problem.graph.node_flat[int(node) % problem.graph.n_flyable]
    return float(problem.terrain.heights.ravel()[flat])


def photo_seconds(problem, stops) -> float:
    """Seconds the camera's photos take at the candidates ``stops`` (0 without a camera)."""
    return float(problem.photo_seconds[np.asarray(stops, dtype=np.int64)].sum())


def _leg(problem, a: int, b: int, base: int | None) -> np.ndarray:
    """The polyline of the leg ``a → b`` (first vertex ``a``)."""
    if base is not None and b == base and a != b:
        return problem.distances.polyline(b, a)[::-1]
    return problem.distances.polyline(a, b)


def _sortie_nodes(problem, stops: list[int], takeoff: int | None, closed: bool) -> list[int]:
    """Graph nodes of one sortie: take-off, stops, and back to take-off when ``closed``."""
    nodes = [int(n) for n in stops]
    if takeoff is not None and (not nodes or nodes[0] != takeoff):
        nodes = [takeoff] + nodes
    if closed and nodes and nodes[-1] != nodes[0]:
        nodes = nodes + [nodes[0]]
    return nodes


def mission_plan(problem, sorties: list[list[int]], launch_node: int | None,
                 photos: list[float] | None = None) -> UAVPlan:
    """One UAV's plan: its sorties (candidate indices) flown by the fleet's rules.  ``photos``:
    the seconds of photos at each stop, in visiting order (default: each candidate's own
    capture plan, :attr:`~tcover.model.problem.Problem.photo_seconds`)."""
    fleet = problem.rules
    nodes_of = problem.candidates.graph_node
    flown: list[Sortie] = []
    takeoff = launch_node
    done = 0  # stops flown so far, to index photos
    for stops in sorties:
        if not len(stops):
            continue
        shots = photo_seconds(problem, stops) if photos is None else \
            float(sum(photos[done:done + len(stops)]))
        done += len(stops)
        nodes = _sortie_nodes(problem, nodes_of[np.asarray(stops, dtype=np.int64)].tolist(),
                              takeoff, fleet.return_to_launch)
        pieces = [problem.graph.xyz[nodes[:1]]]
        for a, b in zip(nodes[:-1], nodes[1:], strict=True):
            pieces.append(_leg(problem, a, b, launch_node)[1:])
        flight = np.concatenate(pieces)
        seconds = sortie_time(flight, fleet.speed, len(stops), ground_height(problem, nodes[0]),
                              ground_height(problem, nodes[-1]), shots)
        flown.append(Sortie(viewpoints=problem.candidates.xyz[np.asarray(stops, dtype=np.int64)],
                            flight=flight, length=polyline_length(flight),
                            flight_time_s=seconds))
        takeoff = nodes[-1]
    return plan_of_sorties(flown, fleet.turnaround)


def plan_of_sorties(sorties: list[Sortie], turnaround: float) -> UAVPlan:
    """A UAV's plan from its sorties: viewpoints and flight are their concatenations (a sortie
    takes off where the previous landed, so that vertex is kept once)."""
    if not sorties:
        return UAVPlan(viewpoints=np.zeros((0, 3)), flight=np.zeros((0, 3)), length=0.0,
                       sorties=(), flight_time_s=0.0)
    flight = np.concatenate([sorties[0].flight] + [s.flight[1:] for s in sorties[1:]])
    return UAVPlan(viewpoints=np.concatenate([s.viewpoints for s in sorties]), flight=flight,
                   length=sum(s.length for s in sorties), sorties=tuple(sorties),
                   flight_time_s=uav_time([s.flight_time_s for s in sorties], turnaround))


# --------------------------------------------------------------------------------------------
# What a sortie can reach


def single_sortie_reach(problem, base: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Per candidate, the length (m) and flight time (s) of the cheapest sortie that visits
    only it: from ``base`` and back (``return``) or from ``base`` on (open), or, without a
    base, a take-off and landing at the candidate itself."""
    fleet = problem.rules
    speed = fleet.speed
    cand = problem.candidates
    up = np.array([max(z - ground_height(problem, n), 0.0) for n, z in
                   zip(cand.graph_node, cand.xyz[:, 2], strict=True)])
    photos = problem.photo_seconds
    if base is None:
        return np.zeros(cand.count), up / speed.climb + up / speed.descent + speed.capture + photos
    out, back = problem.distances.site_time_rows(base)
    dist = problem.distances.site_row(base)
    rise = max(problem.graph.xyz[base, 2] - ground_height(problem, base), 0.0)
    if fleet.return_to_launch:
        return 2 * dist, (rise / speed.climb + out + speed.capture + back + rise / speed.descent
                          + photos)
    return dist, rise / speed.climb + out + speed.capture + up / speed.descent + photos


def reachable_candidates(problem, base: int | None) -> np.ndarray:
    """``(n_candidates,)`` bool: the viewpoints one sortie from ``base`` can visit within the
    fleet's endurance and length (both inclusive)."""
    fleet = problem.rules
    length, seconds = single_sortie_reach(problem, base)
    ok = np.isfinite(length) & np.isfinite(seconds)
    if fleet.max_length is not None:
        ok &= length <= fleet.max_length
    if fleet.flight_limit is not None:
        ok &= seconds <= fleet.flight_limit
    return ok


def _bases(problem, routes: list[list[int]] | None = None) -> list[int | None]:
    """The bases sorties return to: the launch nodes; without launch sites, with ``return``,
    the first viewpoint of each flying UAV (given its ``routes``); otherwise ``[None]`` (a
    sortie may take off at any viewpoint, where the last one landed)."""
    starts = problem.start_nodes
    if starts is not None:
        return sorted(set(int(n) for n in starts))
    if routes is not None and problem.rules.return_to_launch:
        firsts = {int(problem.candidates.graph_node[r[0]]) for r in routes if len(r)}
        return sorted(firsts) or [None]
    return [None]


def check_reach(problem) -> None:
    """Refuse a fleet whose limits let no sortie from any base reach any viewpoint.

    Raises
    ------
    InputError
        Naming ``fleet.max_length`` or ``fleet.endurance`` and the cheapest sortie there is.
    """
    fleet = problem.rules
    if not fleet.limited or problem.candidates.count == 0:
        return
    lengths, times = [], []
    for base in _bases(problem):
        length, seconds = single_sortie_reach(problem, base)
        if base is not None:
            same = problem.candidates.component == problem.graph.component_of(base)
            length, seconds = length[same], seconds[same]
        lengths.append(length.min(initial=math.inf))
        times.append(seconds.min(initial=math.inf))
    trip = "round trip" if fleet.return_to_launch else "flight"
    where = "from the launch site" if problem.start_nodes is not None else "at any viewpoint"
    if fleet.max_length is not None and fleet.max_length < min(lengths):
        raise InputError("fleet.max_length", f"{fleet.max_length:g} m is shorter than any "
                         f"{trip} {where} to a viewpoint (the shortest is {min(lengths):.1f} m)")
    if fleet.flight_limit is not None and fleet.flight_limit < min(times):
        key, what = ("fleet.reserve", f"{fleet.reserve:g} s leaves {fleet.flight_limit:g} s of "
                     f"fleet.endurance {fleet.endurance:g} s, which") if fleet.reserve else \
            ("fleet.endurance", f"{fleet.endurance:g} s")
        raise InputError(key, f"{what} is shorter than any {trip} {where} to a viewpoint (the "
                         f"quickest takes {min(times):.1f} s)")


def unreached_figures(problem, routes: list[list[int]], uavs: int) -> Unreached | None:
    """For a fleet plan that does not see all of ``S_c``: how many targets are left, how many
    of them no viewpoint within one sortie of a UAV's base sees, and how many the plan ran
    out of sorties for (or was stopped before).  ``None`` when everything is seen."""
    coverage = problem.coverage_for(uavs)
    visited = np.unique(np.concatenate([np.asarray(r, dtype=np.int64) for r in routes]
                                       or [np.zeros(0, dtype=np.int64)]))
    seen = coverable_by(problem.visibility, problem.candidates, visited) & coverage.coverable
    left = int(coverage.coverable.sum() - seen.sum())
    if left == 0:
        return None
    reach = np.zeros(problem.candidates.count, dtype=bool)
    for base in _bases(problem, routes):
        reach |= reachable_candidates(problem, base)
    reachable = coverable_by(problem.visibility, problem.candidates, np.flatnonzero(reach))
    beyond = int((coverage.coverable & ~seen & ~reachable).sum())
    return Unreached(targets=left, beyond_one_sortie=beyond, not_flown=left - beyond)


def next_takeoffs(problem, sorties: list[list[list[int]]]) -> list[tuple[int, int | None]]:
    """Per UAV with a sortie left (fewer than ``fleet.sorties`` flown), ``(uav, node)``: the
    graph node its next sortie would take off at — its launch site or base with ``return`` (or
    before its first sortie), where its last sortie landed otherwise — or ``None`` when it may
    take off at any viewpoint (no launch site, nothing flown yet)."""
    fleet, starts = problem.rules, problem.start_nodes
    nodes = problem.candidates.graph_node
    out = []
    for u, uav in enumerate(sorties):
        flown = [s for s in uav if len(s)]
        if len(flown) >= fleet.sorties:
            continue
        launch = None if starts is None else int(starts[u])
        if not flown or (fleet.return_to_launch and launch is not None):
            out.append((u, launch))
        elif fleet.return_to_launch:
            out.append((u, int(nodes[flown[0][0]])))
        else:
            out.append((u, int(nodes[flown[-1][-1]])))
    return out


def one_more_sortie_sees(problem, sorties: list[list[list[int]]], uavs: int) -> int:
    """How many of the coverable targets a fleet plan leaves unseen one more sortie of some UAV
    with a sortie left could see: a viewpoint that sortie reaches from where it would take off
    (:func:`next_takeoffs`, :func:`reachable_candidates`) sees them, alone or with the plan's
    viewpoints.  A plan with such targets is incomplete, not cut short by the limits
    (status ``partial`` needs 0)."""
    coverage = problem.coverage_for(uavs)
    visited = np.unique(np.asarray([k for uav in sorties for s in uav for k in s],
                                   dtype=np.int64))
    unseen = coverage.coverable & ~coverable_by(problem.visibility, problem.candidates, visited)
    most = 0
    for _, takeoff in next_takeoffs(problem, sorties):
        if not unseen.any():
            break
        within = np.flatnonzero(reachable_candidates(problem, takeoff))
        could = unseen & coverable_by(problem.visibility, problem.candidates,
                                      np.union1d(visited, within))
        most = max(most, int(could.sum()))
    return most
