"""``tcover export``: ground-station missions, map files and the no-fly area of a verified plan."""

from __future__ import annotations

import argparse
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
from tcover.planner.export import mission_paths, nofly_paths, write_missions
from tcover.planner.workflow import ExportOptions, PreparedExport, prepare_export
from tcover.planner.wpml import DEFAULT_SPEED, DRONES, check_kmz_altitude, kmz_bytes, split_missions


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
    if args.format == "kmz":
        check_kmz_altitude(args.altitude)
        if args.max_items is not None:
            raise InputError("--max-items", "counts MAVLink items; a DJI KMZ is split into "
                             "parts where WPML's numbering ends (drop --max-items)")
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


def _export_options(args: argparse.Namespace, datum) -> ExportOptions:
    fence = None if args.no_fence else ((args.firmware or "px4") if args.format == "plan" else "")
    return ExportOptions(altitude=args.altitude, datum=datum.name if datum else None,
                         verify=not args.no_verify, simplify=args.simplify,
                         simplified_from=None if args.write_solution is None else str(args.solution),
                         max_items=args.max_items, firmware=args.firmware, fence=fence,
                         fence_tolerance=args.fence_tolerance, gimbal=args.gimbal,
                         item_limits=args.format != "kmz")


def _print_refusal(prepared: PreparedExport) -> None:
    """Why a plan (or its simplified flight) is not exported."""
    shown = prepared.solution if prepared.simplified else prepared.original
    print(format_verification(prepared.refused, shown))
    if prepared.simplified:
        print("tcover: the simplified flight does not verify; export without --simplify",
              file=sys.stderr)
    else:
        print("tcover: refusing to export a plan that does not verify (--no-verify exports "
              "it anyway)", file=sys.stderr)


def _print_simplified(prepared: PreparedExport) -> None:
    """The simplified flight beside the verified one, sortie by sortie."""
    pairs = zip(prepared.original.uavs, prepared.solution.uavs, strict=True)
    for u, (old, new) in enumerate(pairs):
        if old.sorties is not None and new.sorties is not None:
            for k, (a, b) in enumerate(zip(old.sorties, new.sorties, strict=True)):
                print(f"uav{u + 1}-s{k + 1}: {len(a.flight)} → {len(b.flight)} flight "
                      f"vertices, {a.length:.1f} → {b.length:.1f} m, "
                      f"{clock(a.flight_time_s)} → {clock(b.flight_time_s)}")
        elif len(old.viewpoints):
            print(f"UAV {u + 1}: {len(old.flight)} → {len(new.flight)} flight vertices, "
                  f"{old.length:.1f} → {new.length:.1f} m")


def _print_missions(args: argparse.Namespace, paths, missions, solution, fleet) -> None:
    """The table of mission files written, and the makespan as flown."""
    width = max(len(str(p)) for p in paths)
    timed = any(m.flight_time_s is not None for m in missions)
    kmz = args.format == "kmz"  # a DJI mission counts waypoints, not MAVLink items
    print(f"{'file':<{width}}  {'waypoints' if kmz else 'items':>6}  {'length m':>10}"
          + ("  flight time" if timed else ""))
    for path, mission in zip(paths, missions, strict=True):
        count = len(mission.vertices) if kmz else len(mission.items)
        line = f"{str(path):<{width}}  {count:>6}  {mission.length_m:>10.1f}"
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
    _check_outputs(args, solution)
    terrain = load_terrain(instance.terrain, instance.base_dir)  # the datum, before the build
    _georef_for(terrain, args.origin)
    datum, altitude_line = _export_altitude(args, terrain, instance.flight.margin)
    problem = build_problem(instance, uavs=args.uavs)
    georef = _georef_for(problem.terrain, args.origin)
    try:
        prepared = prepare_export(problem, solution, georef, _export_options(args, datum),
                                  lambda line: warn([line]))
    except InputError as exc:  # the library's fence_tolerance: with or without the option
        if exc.where != "fence_tolerance":
            raise
        raise InputError("--fence-tolerance", exc.why) from None
    if prepared.refused is not None:
        _print_refusal(prepared)
        return EXIT_INVALID
    if prepared.simplified:
        _print_simplified(prepared)
    missions, nofly, solution = prepared.missions, prepared.nofly, prepared.solution
    plan_options = {}
    if args.format == "plan":
        plan_options = {"firmware": args.firmware or "px4", "hover_speed": args.hover_speed,
                        "cruise_speed": 15.0 if args.cruise_speed is None else args.cruise_speed}
    if args.format == "kmz":
        missions = split_missions(missions)
        drone = DRONES[args.drone]
        speed = DEFAULT_SPEED if args.cruise_speed is None else args.cruise_speed
        plan_options = {"archive": lambda mission: kmz_bytes(mission, drone, speed)}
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
