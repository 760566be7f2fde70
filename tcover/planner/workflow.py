"""From a plan to what the field flies: the steps of ``tcover export`` as one library call.

:func:`prepare_export` verifies the plan (refusing one that does not verify), optionally flies
it by hidden chords (:mod:`tcover.planner.simplify`, verified again), builds the missions
(:mod:`tcover.planner.export`), checks a terrain frame's flown paths exactly and the missions'
item counts, and fits the no-fly polygons (:mod:`tcover.planner.nofly`).  It writes nothing:
the caller writes the missions and says what happened.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from tcover.formats.geo import Georeference
from tcover.formats.solution import Solution
from tcover.model.problem import Problem
from tcover.planner.export import (
    Mission,
    build_missions,
    check_items,
    check_terrain_missions,
    item_count,
    item_limit_warnings,
    items_per_photo,
)
from tcover.planner.nofly import NoFly, fitted_nofly
from tcover.planner.simplify import simplify_solution
from tcover.planner.terrain_frame import follow_flight
from tcover.verify import Verification, verify_solution


@dataclass(frozen=True)
class ExportOptions:
    """How the plan is flown and fenced.

    Attributes
    ----------
    altitude
        ``relative``, ``amsl`` or ``terrain`` (:mod:`tcover.planner.export`).
    datum
        The vertical datum's name for ``amsl`` (``None``: unknown).
    verify
        Verify the plan first, and a terrain frame's flown paths (``False``: trust them).
    simplify
        Fly the plan by hidden chords (verified again).
    simplified_from
        With ``simplify``: the solution file the simplified one is recorded as coming from
        (``statistics.simplified.from``), or ``None`` to leave its statistics as they are.
    max_items
        Refuse a mission with more items than this (``None``: warn past the firmware's).
    firmware
        ``px4``, ``ardupilot``, ``generic`` or ``None`` (the item warnings' autopilot).
    fence
        ``None``: no no-fly polygons; else the firmware whose geofence they must fit
        (``""``: none to fit, as for map files).
    fence_tolerance
        Metres the polygons may be simplified by (``None``: one cell, widened to fit).
    gimbal
        How a camera's photos are commanded (:data:`tcover.planner.export.GIMBALS`).
    item_limits
        Warn about missions beyond what the autopilot stores (not for DJI missions, which
        :mod:`tcover.planner.wpml` splits itself).
    """

    altitude: str = "relative"
    datum: str | None = None
    verify: bool = True
    simplify: bool = False
    simplified_from: str | None = None
    max_items: int | None = None
    firmware: str | None = None
    fence: str | None = ""
    fence_tolerance: float | None = None
    gimbal: str = "manager"
    item_limits: bool = True


@dataclass
class PreparedExport:
    """What :func:`prepare_export` made.

    ``refused`` is the report of the plan that did not verify (the given one, or the
    simplified one when ``simplified`` is set), and nothing else is made then.  Otherwise
    ``solution`` is what the missions fly (the simplified plan with ``simplify``, compared
    sortie by sortie with ``original``), ``report`` the given plan's verification (``None``
    without ``verify``), ``warnings`` lines for the user.
    """

    solution: Solution
    original: Solution
    report: Verification | None = None
    refused: Verification | None = None
    simplified: bool = False
    missions: list[Mission] = field(default_factory=list)
    nofly: NoFly | None = None
    warnings: list[str] = field(default_factory=list)


def _simplified(problem: Problem, solution: Solution, options: ExportOptions,
                cruise: float | None) -> Solution:
    """The plan flown by hidden chords, each mission within ``max_items`` where it can be
    (``cruise``: the fleet's cruise speed, whose speed item a mission then carries)."""

    def waypoints(flight):  # the terrain frame adds waypoints on the legs
        if options.altitude != "terrain":
            return len(flight)
        return len(follow_flight(problem.terrain, flight).points)

    def photo_items(photos):  # the items of the flight's recorded photos (a camera's)
        return None if photos is None else \
            items_per_photo(options.gimbal) * sum(len(p) for p in photos)

    fits = None if options.max_items is None else (
        lambda flight, views, photos: item_count(waypoints(flight), len(views),
                                                 cruise is not None, photo_items(photos))
        <= options.max_items)
    simpler = simplify_solution(problem, solution, fits=fits)
    if options.simplified_from is None:
        return simpler
    return dataclasses.replace(simpler, statistics={
        **simpler.statistics, "simplified": {"from": options.simplified_from}})


def prepare_export(problem: Problem, solution: Solution, georef: Georeference,
                   options: ExportOptions,
                   warn: Callable[[str], Any] | None = None) -> PreparedExport:
    """The missions, no-fly polygons and warnings of a plan (module docstring).

    ``warn`` is called with each warning as it arises (before a later step may refuse the
    plan); :attr:`PreparedExport.warnings` keeps them all.

    Raises
    ------
    InputError
        A terrain frame's flown path breaks what was verified (``altitude``), a mission has
        more than ``max_items`` items (``max_items``), or the geofence cannot hold the
        polygons (``fence_tolerance``).
    """
    out = PreparedExport(solution=solution, original=solution)

    def say(lines: list[str]) -> None:
        out.warnings.extend(lines)
        for line in lines if warn is not None else ():
            warn(line)

    if options.verify:
        out.report = verify_solution(problem.instance, solution, problem)
        if not out.report.valid:
            out.refused = out.report
            return out
        if out.report.incomplete is not None:
            say([f"the plan is incomplete ({out.report.incomplete}); the missions see only "
                 "what it sees"])
    rules = problem.rules
    cruise, speed = (rules.speed.cruise, rules.speed) if problem.missions else (None, None)
    if options.simplify:
        out.simplified = True
        out.solution = _simplified(problem, solution, options, cruise)
        again = verify_solution(problem.instance, out.solution, problem)  # new geometry
        if not again.valid:
            out.refused = again
            return out
    out.missions = build_missions(out.solution, problem.terrain, georef, fleet_cruise=cruise,
                                  altitude=options.altitude, datum=options.datum, speed=speed,
                                  camera=problem.instance.sensor.camera, gimbal=options.gimbal)
    if options.altitude == "terrain" and options.verify:
        check_terrain_missions(problem, out.missions)  # what is flown, decided exactly
    if options.max_items is not None:
        check_items(out.missions, options.max_items, simplified=options.simplify)
    else:
        say(item_limit_warnings(out.missions, options.firmware) if options.item_limits else [])
    if options.fence is not None:
        # as flown: a terrain frame's added waypoints lie on these horizontal tracks
        flights = [plan.flight for plan in out.solution.uavs if len(plan.flight)]
        out.nofly = fitted_nofly(problem, flights, firmware=options.fence or None,
                                 tolerance=options.fence_tolerance)
        if out.nofly.conflicts:
            say([f"{out.nofly.conflicts} flight segment{'s' if out.nofly.conflicts != 1 else ''} "
                 "meet the no-fly polygons (they pass between two exposed nodes); a geofence "
                 "would trip there: check them, or export with --no-fence"])
    return out
