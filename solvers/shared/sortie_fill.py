"""One more sortie while one can see more: the last step of a fleet plan the limits cut short.

A plan is ``partial`` only when the fleet's limits cut it short: no UAV with a sortie left can
see, in one more sortie from where it would take off, a target the plan leaves unseen
(:func:`tcover.model.missions.one_more_sortie_sees`; the verifier decides the same from the
instance).  A heuristic that routes a guard set chosen from the launch sites' reach
(``decoupled-a``) or keeps the coverage of its initial plans (``alns``) can stop short of that:
open sorties take off where the last one landed, so a UAV's later sorties reach farther than
one sortie from its launch site.  :func:`fill_sorties` then flies the sorties left.

* UAV by UAV, in index order, and again while any UAV gained: a new sortie from its next
  take-off (:func:`tcover.model.missions.next_takeoffs`), built greedily — the reachable
  viewpoint that sees the most unseen targets (normal and partial views counted alike: a
  partial view is half of a pair) per second it adds to the sortie, appended before the
  landing (or the return), while the sortie keeps ``endurance`` and ``max_length``.
* Seconds and metres are the oracle's rows of the legs (out of a stop along its tree; the
  return along the take-off's tree reversed), the take-off climb and landing descent, and per
  stop a capture plus the viewpoint's photo seconds, ``problem.photo_seconds`` (as
  :func:`tcover.model.fleet.sortie_time` counts them); the sortie is then confirmed by the
  library's own flight of the UAV's plan (:func:`tcover.model.missions.mission_plan`); a stop
  that breaks a limit there is dropped from the end.
* Every viewpoint a sortie adds sees an unseen target and a one-viewpoint sortie to any
  reachable viewpoint fits (that is what reachable means), so a UAV that could see more does:
  the plan returned sees at least what it saw, keeps every limit, and is complete or partial.
"""

from __future__ import annotations

import copy

import numpy as np

from tcover.model.coverage import SeenTracker
from tcover.model.missions import ground_height, mission_plan, next_takeoffs, reachable_candidates

#: Relative and absolute slack of a limit, as :func:`tcover.solve.make_solution` checks it.
LIMIT_SLACK = 1e-9


def fill_sorties(problem, sorties: list[list[list[int]]], uavs: int
                 ) -> tuple[list[list[list[int]]], int]:
    """The plan ``sorties`` (per UAV, its sorties as candidate indices) with the sorties left
    flown while one can see more (module docstring), and how many sorties were added.

    Raises
    ------
    tcover.deadline.DeadlineExpired
        When the deadline passes while distance rows are needed.
    """
    coverage = problem.coverage_for(uavs)
    plan = [[[int(k) for k in s] for s in uav if len(s)] for uav in sorties]
    tracker = SeenTracker(problem.visibility, problem.candidates, coverage.coverable, 1.0)
    for k in dict.fromkeys(k for uav in plan for s in uav for k in s):
        tracker.see(k)
    allowed = np.isin(problem.candidates.component, np.asarray(coverage.active_components))
    added, grew = 0, True
    while grew and tracker.remaining:
        grew = False
        for u, takeoff in next_takeoffs(problem, plan):
            stops = _new_sortie(problem, plan, u, takeoff, tracker, allowed)
            if stops:
                plan[u].append(stops)
                for k in stops:
                    tracker.see(k)
                added += 1
                grew = True
    return plan, added


def _new_sortie(problem, plan, u: int, takeoff: int | None, tracker: SeenTracker,
                allowed: np.ndarray) -> list[int]:
    """UAV ``u``'s next sortie from ``takeoff``: greedy stops, confirmed by the library's flight
    (module docstring); ``[]`` when no reachable viewpoint sees anything unseen."""
    pool = allowed & (tracker.gain > 0) & reachable_candidates(problem, takeoff)
    while pool.any():
        stops = _greedy_stops(problem, takeoff, copy.deepcopy(tracker), pool)
        if not stops:
            return []
        first = stops[0]
        while stops and not _fits(problem, plan, u, stops):
            stops.pop()
        if stops:
            return stops
        pool[first] = False  # it does not fit even alone as the library flies it: left out
    return []


def _rise(problem, node: int) -> float:
    """Metres from the ground up to graph node ``node``."""
    return max(float(problem.graph.xyz[node, 2]) - ground_height(problem, node), 0.0)


def _greedy_stops(problem, takeoff: int | None, tracker: SeenTracker, pool: np.ndarray
                  ) -> list[int]:
    """Stops of one sortie from ``takeoff`` by the most newly seen targets per added second,
    within the limits as the rows count them (``tracker`` is updated as stops are taken)."""
    fleet, cand, oracle = problem.rules, problem.candidates, problem.distances
    speed = fleet.speed
    endurance = np.inf if fleet.flight_limit is None else fleet.flight_limit
    longest = np.inf if fleet.max_length is None else fleet.max_length
    up = np.array([_rise(problem, int(n)) for n in cand.graph_node])
    photos = problem.photo_seconds  # each stop's photos, beside its capture (0: no camera)
    closed = fleet.return_to_launch and takeoff is not None
    if closed:
        _, back = oracle.site_time_rows(takeoff)
        back_m = np.asarray(oracle.site_row(takeoff))
        landing, landing_m = back + _rise(problem, takeoff) / speed.descent, back_m
    else:
        landing, landing_m = up / speed.descent, np.zeros(cand.count)
    stops: list[int] = []
    taken = np.zeros(cand.count, dtype=bool)
    seconds = length = 0.0
    current = 0.0  # the sortie's seconds with its landing, as it stands
    while True:
        if stops:
            out, _ = oracle.site_time_rows(int(cand.graph_node[stops[-1]]))
            step, step_m = out, np.asarray(oracle.site_row(int(cand.graph_node[stops[-1]])))
        elif takeoff is not None:
            out, _ = oracle.site_time_rows(takeoff)
            step = out + _rise(problem, takeoff) / speed.climb
            step_m = np.asarray(oracle.site_row(takeoff))
        else:  # no base: the first stop is where the sortie takes off
            step, step_m = up / speed.climb, np.zeros(cand.count)
        total = seconds + step + speed.capture + photos + landing
        metres = length + step_m + landing_m
        fits = (pool & ~taken & (tracker.gain > 0) & np.isfinite(total) & np.isfinite(metres)
                & (total <= endurance * (1 + LIMIT_SLACK)) & (metres <= longest))
        if not fits.any():
            return stops
        added = np.maximum(total - current, 1e-9)
        score = np.where(fits, tracker.gain / added, -np.inf)
        k = int(np.argmax(score))  # the lowest index among equals
        stops.append(k)
        taken[k] = True
        seconds += float(step[k]) + speed.capture + float(photos[k])
        length += float(step_m[k])
        current = float(total[k])
        tracker.see(k)


def _fits(problem, plan, u: int, stops: list[int]) -> bool:
    """Whether UAV ``u``'s plan with ``stops`` as one more sortie keeps the limits as the
    library flies it."""
    fleet = problem.rules
    launch = None if problem.start_nodes is None else int(problem.start_nodes[u])
    flown = mission_plan(problem, plan[u] + [stops], launch).sorties[-1]
    return all(limit is None or value <= limit * (1 + LIMIT_SLACK) + LIMIT_SLACK
               for limit, value in ((fleet.flight_limit, flown.flight_time_s),
                                    (fleet.max_length, flown.length)))
