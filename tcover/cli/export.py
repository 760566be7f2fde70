"""``tcover export``: ground-station missions, map files and the no-fly area of a verified plan."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from tcover.cli.common import EXIT_INVALID, EXIT_OK, clock, floats, warn
from tcover.cli.inputs import read_pair
from tcover.cli.verify import format_verification
from tcover.errors import InputError
from tcover.formats.files import check_output_file
from tcover.formats.geo import crs_vertical_datum, local_georeference, parse_vertical_datum
from tcover.formats.solution import write_solution
from tcover.model.fleet import makespan, uav_time
from tcover.model.problem import build_problem
from tcover.model.terrain import load_terrain
from tcover.planner.export import (
    build_missions,
    check_items,
    check_terrain_missions,
    item_count,
    item_limit_warnings,
    mission_paths,
    nofly_paths,
    write_missions,
)
from tcover.planner.nofly import fitted_nofly
from tcover.planner.simplify import simplify_solution
from tcover.planner.terrain_frame import follow_flight
from tcover.verify import verify_solution


def _georef_for(terrain, origin: str | None):
    """The terrain's own georeference, or the local one ``--origin LON,LAT`` sets up."""

    if origin is not None:
        if terrain.georef is not None:
            raise InputError("--origin", "the instance's terrain has its own CRS; drop --origin")
        return local_georeference(*floats(origin, "--origin", (2,)))
    if terrain.georef is None:
        raise InputError("--origin", "the instance has no CRS (its terrain is in local metres); "
                         "give --origin LON,LAT, the longitude and latitude of its (0, 0)")
    return terrain.georef


def _export_altitude(args: argparse.Namespace, terrain, margin: float):
    """The vertical datum of ``tcover export`` (the DEM's, or ``--vertical-datum``; ``None``
    when unknown), refusing ``--altitude amsl`` without one, and the line saying on stderr
    which reference the missions use."""

    declared = parse_vertical_datum(args.vertical_datum, "--vertical-datum") if args.vertical_datum else None
    stated = crs_vertical_datum(terrain.georef.crs) if terrain.georef is not None else None
    if declared is not None and stated is not None and declared.name != stated.name:
        raise InputError("--vertical-datum", f"the DEM's CRS states {stated.name!r}, not "
                         f"{declared.name!r}; drop --vertical-datum")
    datum = stated or declared
    if args.altitude == "amsl":
        if datum is None:
            where = ("local metres placed with --origin" if terrain.georef is None else
                     f"its CRS {terrain.georef.crs_name!r} has no vertical part")
            raise InputError("--altitude", f"amsl needs the DEM's vertical datum, which it does "
                             f"not state ({where}); declare it with --vertical-datum (EGM96, "
                             "NAVD88, EPSG:5773, ...) or fly --altitude relative (the default)")
        if datum.metres != 1.0:
            raise InputError("--altitude", f"amsl: the DEM's heights are in {datum.name!r}, "
                             "not metres")
    if args.altitude == "relative":
        note = ("tcover: altitudes relative to each mission's take-off point (--altitude "
                "relative, MAVLink frame 3): arm each vehicle on the ground where its mission "
                "takes off" + ("" if datum else "; the DEM's vertical datum is unknown, so "
                               "--altitude amsl is not offered"))
    elif args.altitude == "terrain":
        note = ("tcover: warning: --altitude terrain (MAVLink frame 10): waypoints are added so "
                "that the terrain-following path, checked exactly, stays under the verified "
                "one over this DEM; the autopilot flies these heights above its own terrain "
                "data, and where that differs from this DEM by more than the hidden margin "
                f"({margin:g} m) the flight leaves the hidden corridor")
    else:
        note = (f"tcover: altitudes above mean sea level in {datum.name} ({datum.source}; "
                "MAVLink frame 0): the autopilot's altitude must agree with it within the "
                f"hidden margin ({margin:g} m)")
    return datum, note


def _check_options(args: argparse.Namespace) -> None:
    """Refuse option combinations ``export`` cannot honour, before any file is read."""
    if args.vertical_datum is not None and args.altitude != "amsl":
        raise InputError("--vertical-datum", f"only --altitude amsl uses the DEM's vertical "
                         f"datum; --altitude {args.altitude} heights are differences of the "
                         "DEM's own heights, whatever its datum: drop --vertical-datum or add "
                         "--altitude amsl")
    if args.write_solution is not None:
        if not args.simplify:
            raise InputError("--write-solution", "writes the simplified flight; add --simplify "
                             "(without it the solution file is already what is flown)")
        check_output_file(args.write_solution, args.overwrite)  # before any work
    if args.altitude == "terrain" and args.format == "plan" and args.firmware in (None, "px4"):
        raise InputError("--altitude", "terrain: PX4 refuses terrain-frame mission items "
                         "(MAV_FRAME_GLOBAL_TERRAIN_ALT); export for ArduPilot (--firmware "
                         "ardupilot) or fly --altitude relative")


def _check_outputs(args: argparse.Namespace, solution) -> None:
    """Refuse, before the model is built, to overwrite mission or no-fly files."""
    mission_paths(solution, args.format, args.output, overwrite=args.overwrite)
    if not args.no_fence and not args.overwrite:
        for path in nofly_paths(args.format, args.output):
            if path.exists():
                raise InputError(str(path), "already exists (pass --overwrite to replace it)")


def _verified(args: argparse.Namespace, instance, problem, solution) -> bool:
    """Whether the plan verifies (printing why not); ``--no-verify`` skips the check."""
    if args.no_verify:
        return True
    report = verify_solution(instance, solution, problem)
    if not report.valid:
        print(format_verification(report, solution))
        print("tcover: refusing to export a plan that does not verify (--no-verify exports "
              "it anyway)", file=sys.stderr)
        return False
    if report.incomplete is not None:
        warn([f"the plan is incomplete ({report.incomplete}); the missions see only what "
              "it sees"])
    return True


def _simplified(args: argparse.Namespace, instance, problem, solution, fleet_cruise):
    """``--simplify``: the plan flown by hidden chords, verified again and compared sortie by
    sortie on stdout; ``None`` when it does not verify."""

    def waypoints(flight):  # the terrain frame adds waypoints on the legs
        if args.altitude != "terrain":
            return len(flight)
        return len(follow_flight(problem.terrain, flight).points)

    fits = None if args.max_items is None else (
        lambda flight, views: item_count(waypoints(flight), len(views),
                                         fleet_cruise is not None) <= args.max_items)
    simpler = simplify_solution(problem, solution, fits=fits)
    report = verify_solution(instance, simpler, problem)  # new geometry: checked again
    if not report.valid:
        print(format_verification(report, simpler))
        print("tcover: the simplified flight does not verify; export without --simplify",
              file=sys.stderr)
        return None
    for u, (old, new) in enumerate(zip(solution.uavs, simpler.uavs, strict=True)):
        if old.sorties is not None and new.sorties is not None:
            for k, (a, b) in enumerate(zip(old.sorties, new.sorties, strict=True)):
                print(f"uav{u + 1}-s{k + 1}: {len(a.flight)} → {len(b.flight)} flight "
                      f"vertices, {a.length:.1f} → {b.length:.1f} m, "
                      f"{clock(a.flight_time_s)} → {clock(b.flight_time_s)}")
        elif len(old.viewpoints):
            print(f"UAV {u + 1}: {len(old.flight)} → {len(new.flight)} flight vertices, "
                  f"{old.length:.1f} → {new.length:.1f} m")
    if args.write_solution is None:
        return simpler
    return dataclasses.replace(simpler, statistics={**simpler.statistics,
                                                    "simplified": {"from": str(args.solution)}})


def _fence(args: argparse.Namespace, problem, solution):
    """The no-fly polygons (``None`` with ``--no-fence``), clear of the flights as flown (a
    terrain frame's added waypoints lie on these horizontal tracks), fitted to a ``.plan``'s
    geofence (:func:`tcover.planner.nofly.fitted_nofly`)."""
    if args.no_fence:
        return None
    flights = [plan.flight for plan in solution.uavs if len(plan.flight)]
    firmware = (args.firmware or "px4") if args.format == "plan" else None
    try:
        nofly = fitted_nofly(problem, flights, firmware=firmware, tolerance=args.fence_tolerance)
    except InputError as exc:  # the library's fence_tolerance: with or without the option
        raise InputError("--fence-tolerance", exc.why) from None
    if nofly.conflicts:
        print(f"tcover: warning: {nofly.conflicts} flight segment"
              f"{'s' if nofly.conflicts != 1 else ''} meet the no-fly polygons (they pass "
              "between two exposed nodes); a geofence would trip there: check them, or "
              "export with --no-fence", file=sys.stderr)
    return nofly


def _print_missions(args: argparse.Namespace, paths, missions, solution, fleet) -> None:
    """The table of mission files written, and the makespan as flown."""
    width = max(len(str(p)) for p in paths)
    timed = any(m.flight_time_s is not None for m in missions)
    print(f"{'file':<{width}}  {'items':>6}  {'length m':>10}" + ("  flight time" if timed else ""))
    for path, mission in zip(paths, missions, strict=True):
        line = f"{str(path):<{width}}  {len(mission.items):>6}  {mission.length_m:>10.1f}"
        if mission.flight_time_s is not None:
            line += f"  {clock(mission.flight_time_s):>11}"
        print(line)
    if timed and solution.makespan_s is not None:
        last = solution.makespan_s
        if args.altitude == "terrain":  # the flown paths' times, not the chords'
            last = makespan([uav_time([m.flight_time_s for m in missions if m.uav == u + 1],
                                      fleet.turnaround) for u in range(len(solution.uavs))])
        print(f"makespan {clock(last)} (the last UAV lands)")


def _print_nofly(args: argparse.Namespace, nofly) -> None:
    files = " and ".join(str(p) for p in nofly_paths(args.format, args.output))
    where = " and every .plan's geoFence" if args.format == "plan" else ""
    if nofly.polygons:
        print(f"no-fly: {len(nofly.polygons)} exclusion polygon"
              f"{'s' if len(nofly.polygons) != 1 else ''}, {nofly.vertices:,} vertices "
              f"(tolerance {nofly.tolerance:.4g} m) over {nofly.nodes:,} exposed nodes, in "
              f"{files}{where}")
    else:
        print(f"no-fly: none (no exposed ground); {files} is empty")


def cmd_export(args: argparse.Namespace) -> int:

    _check_options(args)
    instance, solution = read_pair(args, "export")
    fleet = instance.fleet
    if fleet is not None and args.cruise_speed is not None:
        raise InputError("--cruise-speed", f"the instance's fleet sets the cruise speed "
                         f"(fleet.speed.cruise, {fleet.speed.cruise:g} m/s), which its flight "
                         "times assume; drop --cruise-speed")
    fleet_cruise = None if fleet is None else fleet.speed.cruise
    _check_outputs(args, solution)
    terrain = load_terrain(instance.terrain, instance.base_dir)  # the datum, before the build
    _georef_for(terrain, args.origin)
    datum, altitude_line = _export_altitude(args, terrain, instance.flight.margin)
    problem = build_problem(instance, uavs=args.uavs)
    georef = _georef_for(problem.terrain, args.origin)
    if not _verified(args, instance, problem, solution):
        return EXIT_INVALID
    if args.simplify:
        solution = _simplified(args, instance, problem, solution, fleet_cruise)
        if solution is None:
            return EXIT_INVALID
    missions = build_missions(solution, problem.terrain, georef, fleet_cruise=fleet_cruise,
                              altitude=args.altitude, datum=datum.name if datum else None,
                              speed=None if fleet is None else fleet.speed)
    if args.altitude == "terrain" and not args.no_verify:
        check_terrain_missions(problem, missions)  # what is flown, decided exactly
    if args.max_items is not None:
        check_items(missions, args.max_items, simplified=args.simplify)
    else:
        warn(item_limit_warnings(missions, args.firmware))
    nofly = _fence(args, problem, solution)
    plan_options = {}
    if args.format == "plan":
        plan_options = {"firmware": args.firmware or "px4", "hover_speed": args.hover_speed,
                        "cruise_speed": 15.0 if args.cruise_speed is None else args.cruise_speed}
    print(altitude_line, file=sys.stderr)
    paths = write_missions(missions, args.format, args.output, crs_name=georef.crs_name,
                           overwrite=args.overwrite, nofly=nofly, georef=georef, **plan_options)
    _print_missions(args, paths, missions, solution, fleet)
    if args.write_solution is not None:  # what is flown is what was verified
        write_solution(solution, args.write_solution, overwrite=args.overwrite)
        print(f"wrote {args.write_solution}: the simplified flight as a solution (verified)")
    if nofly is not None:
        _print_nofly(args, nofly)
    return EXIT_OK
