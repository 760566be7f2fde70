"""The ``tcover`` command: a thin layer over the library.

Bad input never produces a traceback: it is refused with one line naming what is wrong and why,
and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tcover.deadline import Deadline, sigint_interrupts
from tcover.errors import InputError
from tcover.instance import read_instance
from tcover.problem import build_problem
from tcover.registry import get_solver, solver_names
from tcover.solution import Solution, read_solution, write_solution
from tcover.solve import check_support, solve
from tcover.verify import Verification, check_instance_digest, verify_solution

EXIT_OK, EXIT_INVALID, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``tcover: error: ...``), exit status 2."""

    def error(self, message: str):
        raise InputError(self.prog, message)


def _stderr_progress(stage: str) -> None:
    print(f"tcover: building {stage.replace('_', ' ')}...", file=sys.stderr, flush=True)


def _format_info(summary: dict, path: str) -> str:
    s = summary
    t = s["timings"]
    lines = [
        f"instance     {s['name']} ({path})",
        f"grid         {s['grid'][0]} × {s['grid'][1]} nodes, cells {s['cell_size'][0]:g} × "
        f"{s['cell_size'][1]:g} m, origin ({s['origin'][0]:g}, {s['origin'][1]:g}) m",
        f"frame        {s['frame']} metres" + (f" ({s['crs']})" if s["crs"] else ""),
        f"targets      {s['targets']} valid nodes ({s['nodata']} nodata)",
        f"outposts     {s['outposts']}",
        f"flyable      {s['flyable']} nodes, {s['flight_edges']} hidden flight edges "
        f"({s['flight_levels']} altitude levels)",
        f"components   {s['components']}; {s['uavs']} UAVs fly {s['active_components']} of them",
        f"candidates   {s['candidates']} viewpoints (lattice stride {s['candidate_stride']})",
        f"coverable    |S_c| = {s['coverable']} of {s['targets']} targets"
        + (" (cone model)" if s["cones"] else ""),
        f"uncoverable  {s['uncoverable']} targets ({s['uncoverable_inactive_components']} of them "
        "seen only from components without a UAV)",
        f"visibility   {s['visibility_bytes'] / 2**20:.2f} MiB of bit rows",
        "timings      " + ", ".join(f"{k.replace('_', ' ')} {v:.3f} s" for k, v in t.items()),
    ]
    return "\n".join(lines)


def cmd_info(args: argparse.Namespace) -> int:
    instance = read_instance(args.instance)
    problem = build_problem(instance, uavs=args.uavs,
                            progress=None if args.quiet else _stderr_progress,
                            scheduler=args.scheduler)
    summary = problem.summary()
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(_format_info(summary, args.instance))
    return EXIT_OK


def cmd_solvers(args: argparse.Namespace) -> int:
    names = solver_names()
    width = max((len(n) for n in names), default=4)
    for name in names:
        solver = get_solver(name)
        state = "" if solver.available() else "  [not installed]"
        print(f"{name:<{width}}  {solver.description}{state}")
        print(f"{'':<{width}}  supports: {solver.capabilities.describe()}")
        for p in solver.parameters:
            print(f"{'':<{width}}  --param {p.name}={p.default}  {p.help}")
    return EXIT_OK


def _format_solution(solution: Solution, build_s: float) -> str:
    params = ", ".join(f"{k}={v}" for k, v in solution.params.items())
    fleet = solution.makespan_s is not None
    lines = [f"{solution.instance_name}: {solution.solver} ({params}), seed {solution.seed}, "
             f"{len(solution.uavs)} UAVs", "",
             "  UAV  viewpoints    length m" + ("  sorties  flight time" if fleet else "")]
    for u, plan in enumerate(solution.uavs):
        line = f"  {u + 1:>3}  {len(plan.viewpoints):>10}  {plan.length:>10.1f}"
        if fleet:
            line += f"  {len(plan.sorties):>7}  {_clock(plan.flight_time_s):>11}"
        lines.append(line)
        if fleet and len(plan.sorties) > 1:
            for k, sortie in enumerate(plan.sorties):
                lines.append(f"       s{k + 1:<3} {len(sortie.viewpoints):>6}  "
                             f"{sortie.length:>10.1f}  {'':>7}  "
                             f"{_clock(sortie.flight_time_s):>11}")
    c = solution.coverage
    total = "inf" if solution.total_length == float("inf") else f"{solution.total_length:.1f}"
    lines += [
        f"  all  {solution.viewpoint_count:>10}  {total:>10}",
        "",
        f"coverage     {c.seen} of {c.coverable} coverable targets seen ({c.fraction:.1%}); "
        f"{c.uncoverable} of {c.targets} targets uncoverable",
    ]
    if c.unreached is not None:
        lines.append(f"unreached    {c.unreached.targets} coverable targets: "
                     f"{c.unreached.reason()}")
    if fleet:
        lines.append(f"makespan     {_clock(solution.makespan_s)} (the last UAV lands)")
    lines += [
        f"status       {solution.status}"
        + ("" if solution.lower_bound is None else
           f"; lower bound {solution.lower_bound:.1f} m, gap {solution.gap:.2%}"),
        f"runtime      solver {solution.runtime_s:.3f} s, model build {build_s:.3f} s",
    ]
    return "\n".join(lines)


def _clock(seconds: float) -> str:
    """``h:mm:ss`` for a duration in seconds."""
    whole = int(round(seconds))
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def cmd_solve(args: argparse.Namespace) -> int:
    from tcover.files import check_output_file

    if args.output:  # refused now, not after the whole solve
        check_output_file(args.output, args.overwrite)
    instance = read_instance(args.instance)
    solver = get_solver(args.solver)
    check_support(solver, instance)  # before the model is built
    progress = None if args.quiet else _stderr_progress
    problem = build_problem(instance, uavs=args.uavs, progress=progress,
                            scheduler=args.scheduler)
    if not args.quiet:
        print(f"tcover: solving with {solver.name}...", file=sys.stderr, flush=True)
    # Ctrl-C while solving interrupts this token: the solver stops within a second or two with
    # its best plan so far; nothing is written unless --save-interrupted; exit status 130.
    stop = Deadline()
    with sigint_interrupts(stop):
        solution = solve(problem, solver, uavs=args.uavs, params=args.param, seed=args.seed,
                         time_limit=args.time_limit, deadline=stop,
                         progress=None if args.quiet else
                         (lambda stage: print(f"tcover: {stage}...", file=sys.stderr,
                                              flush=True)))
    if stop.interrupted and not args.save_interrupted:
        print("tcover: interrupted; nothing written (--save-interrupted writes the best plan "
              "so far)", file=sys.stderr)
        return 130
    print(_format_solution(solution, sum(problem.timings.values())))
    if args.output:
        write_solution(solution, args.output, overwrite=args.overwrite)
        print(f"wrote        {args.output}")
    if stop.interrupted:
        print("tcover: interrupted; the plan written is the best so far (status time_limit, "
              "statistics.interrupted)", file=sys.stderr)
        return 130
    return EXIT_OK


def _format_verification(report: Verification, solution: Solution) -> str:
    if report.valid:
        return (f"valid: {len(solution.uavs)} UAVs, {solution.viewpoint_count} viewpoints, "
                f"{report.total_length:.1f} m flown; {report.seen} of {report.coverable} "
                f"coverable targets seen ({report.uncoverable} of {report.targets} uncoverable); "
                f"hidden along every segment ({report.segments} segments, every point checked, "
                "the margin held) and in the corridor"
                + ("" if report.makespan_s is None else
                   f"; sorties within the fleet's limits, makespan {_clock(report.makespan_s)}"))
    lines = [f"invalid: {len(report.violations)} violation"
             f"{'s' if len(report.violations) != 1 else ''}"]
    lines += [f"- {v.message}" for v in report.violations]
    return "\n".join(lines)


def cmd_verify(args: argparse.Namespace) -> int:
    instance = read_instance(args.instance)
    solution = read_solution(args.solution)
    report = verify_solution(instance, solution, uavs=args.uavs,
                             check_digest=not args.any_instance)
    print(_format_verification(report, solution))
    return EXIT_OK if report.valid else EXIT_INVALID


def cmd_suite(args: argparse.Namespace) -> int:
    from tcover.files import check_output_folder
    from tcover.suite import write_suite

    check_output_folder(args.output)
    paths = write_suite(args.spec, args.output, overwrite=args.overwrite)
    print(f"wrote {len(paths)} instances to {args.output}")
    return EXIT_OK


def cmd_optima(args: argparse.Namespace) -> int:
    from tcover.files import check_output_file
    from tcover.optima import write_optima

    output = args.output or str(Path(args.suite) / "optima.json")
    check_output_file(output, args.overwrite)
    data = write_optima(args.suite, output, time_limit=args.time_limit,
                        cross_check=not args.no_cpsat, overwrite=args.overwrite,
                        progress=None if args.quiet else
                        (lambda name: print(f"tcover: certifying {name}...", file=sys.stderr,
                                            flush=True)))
    records = data["instances"].values()
    certified = sum(r["certified"] for r in records)
    print(f"{certified} of {len(records)} optima certified (time limit {args.time_limit:g} s); "
          f"wrote {output}")
    return EXIT_OK


def cmd_gaps(args: argparse.Namespace) -> int:
    from tcover.files import check_output_file
    from tcover.gaps import mean_gaps, write_gaps

    for output in (args.output, args.record):  # refused now, not after every run
        if output is not None:
            check_output_file(output, args.overwrite)
    optima = args.optima or str(Path(args.suite) / "optima.json")
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    for name in solvers:
        get_solver(name)
    rows = write_gaps(args.suite, optima, solvers, args.output, args.record,
                      time_limit=args.time_limit, overwrite=args.overwrite,
                      progress=None if args.quiet else
                      (lambda what: print(f"tcover: {what}...", file=sys.stderr, flush=True)))
    for name, m in mean_gaps(rows).items():
        gap = "—" if m["mean_gap"] is None else f"{100 * m['mean_gap']:.2f}%"
        print(f"{name:<12} mean gap {gap:>8}  failed {m['failed']}/{m['runs']}")
    print(f"wrote {args.output}" + (f" and {args.record}" if args.record else ""))
    return EXIT_OK


def _int_list(text: str, what: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(what, f"expected integers separated by commas, got {text!r}") from None
    if not values or min(values) < 1:
        raise InputError(what, f"expected positive integers, got {text!r}")
    return sorted(set(values))


class Terminated(KeyboardInterrupt):
    """SIGTERM as an exception, so that everything on the way out cleans up (the atomic
    writer's temporary file, a bench's worker processes); exit status 143."""


def _interrupt(signum, frame):
    raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt


def cmd_bench(args: argparse.Namespace) -> int:
    from tcover.bench import bench, parse_param_grid
    from tcover.files import check_output_folder

    check_output_folder(args.output)
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    for name in solvers:
        get_solver(name)
    uavs = None if args.uavs is None else _int_list(args.uavs, "--uavs")
    grid = parse_param_grid(args.param, solvers)
    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            from tqdm import tqdm

            bar = tqdm(total=total, unit="run", file=sys.stderr, dynamic_ncols=True,
                       desc="tcover bench", mininterval=1.0)
        bar.update(done - bar.n)

    command = "tcover " + shlex.join(args.argv)
    try:  # SIGTERM raises Terminated (main): a killed bench stops its workers too
        counts = bench(args.suite, args.output, solvers, uavs=uavs, grid=grid, seeds=args.seeds,
                       cones=args.cones, time_limit=args.time_limit, workers=args.workers,
                       scheduler=args.scheduler, command=command,
                       progress=None if args.quiet else progress)
    finally:
        if bar is not None:
            bar.close()
    print(f"{counts['runs']} runs: {counts['verified']} verified, {counts['failed']} failed; "
          f"{counts['skipped']} already in {Path(args.output) / 'results.jsonl'}")
    return EXIT_INVALID if counts["failed"] else EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    from tcover.report import write_report

    for path in write_report(args.folder, overwrite=args.overwrite):
        print(f"wrote {path}")
    return EXIT_OK


def _floats(text: str, what: str, counts: tuple[int, ...]) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(what, f"expected numbers separated by commas, got {text!r}") from None
    if len(values) not in counts or not all(math.isfinite(v) for v in values):
        raise InputError(what, f"expected {' or '.join(map(str, counts))} finite numbers, "
                         f"got {text!r}")
    return values


def _georef_for(terrain, origin: str | None):
    """The terrain's own georeference, or the local one ``--origin LON,LAT`` sets up."""
    from tcover.geo import local_georeference

    if origin is not None:
        if terrain.georef is not None:
            raise InputError("--origin", "the instance's terrain has its own CRS; drop --origin")
        return local_georeference(*_floats(origin, "--origin", (2,)))
    if terrain.georef is None:
        raise InputError("--origin", "the instance has no CRS (its terrain is in local metres); "
                         "give --origin LON,LAT, the longitude and latitude of its (0, 0)")
    return terrain.georef


def _export_altitude(args: argparse.Namespace, terrain, margin: float):
    """The vertical datum of ``tcover export`` (the DEM's, or ``--vertical-datum``; ``None``
    when unknown), refusing ``--altitude amsl`` without one, and the line saying on stderr
    which reference the missions use."""
    from tcover.geo import crs_vertical_datum, parse_vertical_datum

    declared = parse_vertical_datum(args.vertical_datum) if args.vertical_datum else None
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
        note = ("tcover: warning: --altitude terrain (MAVLink frame 10): the autopilot flies "
                "these heights above its own terrain data, not this DEM; where the two differ "
                f"by more than the hidden margin ({margin:g} m) the flight leaves the hidden "
                "corridor")
    else:
        note = (f"tcover: altitudes above mean sea level in {datum.name} ({datum.source}; "
                "MAVLink frame 0): the autopilot's altitude must agree with it within the "
                f"hidden margin ({margin:g} m)")
    return datum, note


def cmd_export(args: argparse.Namespace) -> int:
    from tcover.export import (
        build_missions,
        check_items,
        item_count,
        mission_paths,
        nofly_paths,
        write_missions,
    )
    from tcover.files import check_output_folder
    from tcover.terrain import load_terrain

    check_output_folder(args.output)
    if args.altitude == "terrain" and args.format == "plan" and args.firmware == "px4":
        raise InputError("--altitude", "terrain: PX4 refuses terrain-frame mission items "
                         "(MAV_FRAME_GLOBAL_TERRAIN_ALT); export for ArduPilot (--firmware "
                         "ardupilot) or fly --altitude relative")
    instance = read_instance(args.instance)
    fleet = instance.fleet
    if fleet is not None and args.cruise_speed is not None:
        raise InputError("--cruise-speed", f"the instance's fleet sets the cruise speed "
                         f"(fleet.speed.cruise, {fleet.speed.cruise:g} m/s), which its flight "
                         "times assume; drop --cruise-speed")
    fleet_cruise = None if fleet is None else fleet.speed.cruise
    solution = read_solution(args.solution)
    mission_paths(solution, args.format, args.output, overwrite=args.overwrite)  # before work
    if not args.no_fence and not args.overwrite:
        for path in nofly_paths(args.format, args.output):
            if path.exists():
                raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    terrain = load_terrain(instance.terrain, instance.base_dir)  # the datum, before the build
    _georef_for(terrain, args.origin)
    datum, altitude_line = _export_altitude(args, terrain, instance.flight.margin)
    problem = build_problem(instance, uavs=args.uavs)
    georef = _georef_for(problem.terrain, args.origin)
    if not args.no_verify:
        report = verify_solution(instance, solution, problem)
        if not report.valid:
            print(_format_verification(report, solution))
            print("tcover: refusing to export a plan that does not verify (--no-verify exports "
                  "it anyway)", file=sys.stderr)
            return EXIT_INVALID
    if args.simplify:
        from tcover.simplify import simplify_solution

        fits = None if args.max_items is None else (
            lambda flight, views: item_count(len(flight), len(views), fleet_cruise is not None)
            <= args.max_items)
        simpler = simplify_solution(problem, solution, fits=fits)
        report = verify_solution(instance, simpler, problem)  # new geometry: checked again
        if not report.valid:
            print(_format_verification(report, simpler))
            print("tcover: the simplified flight does not verify; export without --simplify",
                  file=sys.stderr)
            return EXIT_INVALID
        for u, (old, new) in enumerate(zip(solution.uavs, simpler.uavs, strict=True)):
            if old.sorties is not None and new.sorties is not None:
                for k, (a, b) in enumerate(zip(old.sorties, new.sorties, strict=True)):
                    print(f"uav{u + 1}-s{k + 1}: {len(a.flight)} → {len(b.flight)} flight "
                          f"vertices, {a.length:.1f} → {b.length:.1f} m, "
                          f"{_clock(a.flight_time_s)} → {_clock(b.flight_time_s)}")
            elif len(old.viewpoints):
                print(f"UAV {u + 1}: {len(old.flight)} → {len(new.flight)} flight vertices, "
                      f"{old.length:.1f} → {new.length:.1f} m")
        solution = simpler
    missions = build_missions(solution, problem.terrain, georef, fleet_cruise=fleet_cruise,
                              altitude=args.altitude, datum=datum.name if datum else None)
    if args.max_items is not None:
        check_items(missions, args.max_items, simplified=args.simplify)
    nofly = None
    if not args.no_fence:
        from tcover.nofly import nofly_mask, nofly_polygons

        t = problem.terrain
        tolerance = max(t.dx, t.dy) if args.fence_tolerance is None else args.fence_tolerance
        flights = [plan.flight for plan in solution.uavs if len(plan.flight)]  # as flown
        nofly = nofly_polygons(t, nofly_mask(problem), tolerance, flights)
        if nofly.conflicts:
            print(f"tcover: warning: {nofly.conflicts} flight segment"
                  f"{'s' if nofly.conflicts != 1 else ''} meet the no-fly polygons (they pass "
                  "between two exposed nodes); a geofence would trip there: check them, or "
                  "export with --no-fence", file=sys.stderr)
    plan_options = {}
    if args.format == "plan":
        plan_options = {"firmware": args.firmware, "hover_speed": args.hover_speed,
                        "cruise_speed": 15.0 if args.cruise_speed is None else args.cruise_speed}
    print(altitude_line, file=sys.stderr)
    paths = write_missions(missions, args.format, args.output, crs_name=georef.crs_name,
                           overwrite=args.overwrite, nofly=nofly, georef=georef, **plan_options)
    width = max(len(str(p)) for p in paths)
    timed = any(m.flight_time_s is not None for m in missions)
    print(f"{'file':<{width}}  {'items':>6}  {'length m':>10}" + ("  flight time" if timed else ""))
    for path, mission in zip(paths, missions, strict=True):
        line = f"{str(path):<{width}}  {len(mission.items):>6}  {mission.length_m:>10.1f}"
        if mission.flight_time_s is not None:
            line += f"  {_clock(mission.flight_time_s):>11}"
        print(line)
    if timed and solution.makespan_s is not None:
        print(f"makespan {_clock(solution.makespan_s)} (the last UAV lands)")
    if nofly is not None:
        files = " and ".join(str(p) for p in nofly_paths(args.format, args.output))
        where = " and every .plan's geoFence" if args.format == "plan" else ""
        if nofly.polygons:
            print(f"no-fly: {len(nofly.polygons)} exclusion polygon"
                  f"{'s' if len(nofly.polygons) != 1 else ''}, {nofly.vertices:,} vertices "
                  f"(tolerance {nofly.tolerance:.4g} m) over {nofly.nodes:,} exposed nodes, in "
                  f"{files}{where}")
        else:
            print(f"no-fly: none (no exposed ground); {files} is empty")
    return EXIT_OK


EXPOSURE_LAYERS = ("exposure", "ceiling", "hidden-agl")


def cmd_exposure(args: argparse.Namespace) -> int:
    from tcover.exposure import compute_exposure
    from tcover.geo import write_raster
    from tcover.problem import check_memory
    from tcover.terrain import load_terrain, terrain_shape

    if Path(args.output).suffix.lower() not in (".tif", ".tiff", ".npy"):
        raise InputError(args.output, "must end in .tif, .tiff or .npy")
    from tcover.files import check_output_file

    check_output_file(args.output, args.overwrite)
    instance = read_instance(args.instance)
    check_memory(terrain_shape(instance.terrain, instance.base_dir), instance)
    terrain = load_terrain(instance.terrain, instance.base_dir)
    exposure = compute_exposure(terrain, instance.outposts, instance.flight)
    layer = {"exposure": exposure.exposure_ceiling, "ceiling": exposure.ceiling,
             "hidden-agl": exposure.exposure_ceiling - terrain.heights}[args.layer]
    values = np.where(terrain.valid, layer, np.nan)
    write_raster(args.output, values, terrain, overwrite=args.overwrite)
    if terrain.georef is None and not args.output.endswith(".npy"):
        print("tcover: note: the instance has no CRS; the raster is in its local metres",
              file=sys.stderr)
    seen = np.isfinite(values)
    print(f"wrote {args.output}: {args.layer}, {terrain.ny} × {terrain.nx} cells, "
          f"{int(seen.sum())} seen by an outpost at some altitude, "
          f"{int((terrain.valid & ~seen).sum())} never (+inf)")
    return EXIT_OK


def cmd_make_instance(args: argparse.Namespace) -> int:
    from tcover.files import check_output_file
    from tcover.make_instance import make_instance

    check_output_file(args.output, args.overwrite)  # before the DEM is read
    text = make_instance(args.dem, args.output, uavs=args.uavs,
                         outposts=[_floats(o, "--outpost", (3, 4)) for o in args.outpost],
                         frame=args.frame, name=args.name, cell_size=args.cell_size,
                         crs=args.crs, nodata=args.nodata,
                         flight={"clearance": args.clearance, "max_agl": args.max_agl,
                                 "margin": args.margin},
                         sensor_range=args.sensor_range, cones=args.cones,
                         candidates={"stride": args.stride, "max": args.max_candidates},
                         launch=[_floats(site, "--launch", (2,)) for site in args.launch],
                         fleet={"cruise": args.cruise, "climb": args.climb,
                                "descent": args.descent, "capture": args.capture,
                                "return": True if args.return_ else None,
                                "endurance": args.endurance, "max_length": args.max_length,
                                "sorties": args.sorties, "turnaround": args.turnaround,
                                "objective": args.objective})
    from tcover.files import write_text_atomic

    write_text_atomic(args.output, text, overwrite=args.overwrite)
    print(f"wrote {args.output}")
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    from tcover.files import check_output_file, write_bytes_atomic
    from tcover.plot import plot_map

    check_output_file(args.output, args.overwrite)  # before the model is built
    if args.coverage_by_uav and not args.solution:
        raise InputError("--coverage-by-uav", "colours what each UAV of a plan sees; give the "
                         "solution file too")
    instance = read_instance(args.instance)
    solution = read_solution(args.solution) if args.solution else None
    if solution is not None:
        check_instance_digest(instance, solution, hint="")
    uavs = len(solution.uavs) if solution is not None and solution.uavs else None
    problem = build_problem(instance, uavs=uavs)
    if args.output.lower().endswith(".html"):
        from tcover.plot import plot_html

        data = plot_html(problem, solution).encode("utf-8")
    else:
        data = plot_map(problem, solution, view=args.view, coverage_by_uav=args.coverage_by_uav)
    write_bytes_atomic(args.output, data, overwrite=args.overwrite)
    print(f"wrote {args.output}")
    return EXIT_OK


def _number_at_least(kind: type, minimum: float, what: str):
    """An argparse type: a finite ``kind`` number that is at least ``minimum`` (``inf``, or
    ``1e400``, which reads as it, would overflow whatever it is given to)."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text}")
        if not value >= minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {text}")
        return value

    return parse


_positive_int = _number_at_least(int, 1, "an integer")
_non_negative_float = _number_at_least(float, 0.0, "a number")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tcover", description="Hidden multi-UAV terrain coverage.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    info = sub.add_parser("info", help="build an instance's model and print its figures",
                          description="Build the model of an instance (exposure surface, hidden "
                          "flight graph, candidates, visibility) and print its figures.")
    info.add_argument("instance", help="instance file (tcover-instance/1 JSON)")
    info.add_argument("--uavs", type=_positive_int, default=None,
                      help="number of UAVs (default: the instance's)")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.add_argument("--quiet", action="store_true", help="no progress on stderr")
    info.add_argument("--scheduler", default=None, metavar="ADDRESS",
                      help="compute the visibility rows on this Dask distributed scheduler, "
                      "e.g. tcp://host:8786 (the dask extra)")
    info.set_defaults(func=cmd_info)

    solvers = sub.add_parser("solvers", help="list the registered solvers",
                             description="List the registered solvers, what they support and "
                             "their parameters.")
    solvers.set_defaults(func=cmd_solvers)

    solve_cmd = sub.add_parser("solve", help="plan paths with a solver",
                               description="Plan hidden covering paths with a solver, print a "
                               "table per UAV and the totals, and write the solution file.")
    solve_cmd.add_argument("instance", help="instance file (tcover-instance/1 JSON)")
    solve_cmd.add_argument("--solver", required=True, help="solver name (see tcover solvers)")
    solve_cmd.add_argument("--uavs", type=_positive_int, default=None,
                           help="number of UAVs (default: the instance's)")
    solve_cmd.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                           help="a solver parameter (repeatable)")
    solve_cmd.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    solve_cmd.add_argument("--time-limit", type=_non_negative_float, default=None,
                           metavar="SECONDS", help="stop and return the best plan so far")
    solve_cmd.add_argument("-o", "--output", default=None, help="write the solution file here")
    solve_cmd.add_argument("--overwrite", action="store_true", help="replace an existing file")
    solve_cmd.add_argument("--save-interrupted", action="store_true",
                           help="after Ctrl-C, still print and write (-o) the best plan so far "
                           "(marked: status time_limit, statistics.interrupted); exit status "
                           "130 all the same")
    solve_cmd.add_argument("--quiet", action="store_true", help="no progress on stderr")
    solve_cmd.add_argument("--scheduler", default=None, metavar="ADDRESS",
                           help="compute the visibility rows on this Dask distributed "
                           "scheduler, e.g. tcp://host:8786 (the dask extra)")
    solve_cmd.set_defaults(func=cmd_solve)

    verify = sub.add_parser("verify", help="check a solution against its instance",
                            description="Check a solution with the reference line-of-sight "
                            "rule: exit 0 if valid, 1 with the violations, 2 for bad input.")
    verify.add_argument("instance", help="instance file")
    verify.add_argument("solution", help="solution file (tcover-solution/1 JSON)")
    verify.add_argument("--uavs", type=_positive_int, default=None,
                        help="UAVs the plan must cover the coverable set with and may use at most "
                        "(default: the instance's)")
    verify.add_argument("--any-instance", action="store_true",
                        help="check even if the solution records another instance's digest")
    verify.set_defaults(func=cmd_verify)

    suite = sub.add_parser("suite", help="write the instance files of a suite spec",
                           description="Expand a suite spec (tcover-suite/1) into one instance "
                           "file per instance; the same spec always gives the same files.")
    suite.add_argument("spec", help="suite spec file (tcover-suite/1 JSON)")
    suite.add_argument("-o", "--output", required=True, help="folder for the instance files")
    suite.add_argument("--overwrite", action="store_true", help="replace existing files")
    suite.set_defaults(func=cmd_suite)

    optima = sub.add_parser("optima", help="certify the optimum of every instance of a suite",
                            description="Solve every instance of a suite folder with milp "
                            "(cross-checked by cpsat), verify, and write the optima file.")
    optima.add_argument("suite", help="folder of instance files")
    optima.add_argument("-o", "--output", default=None,
                        help="optima file (default SUITE/optima.json)")
    optima.add_argument("--time-limit", type=_non_negative_float, default=60.0,
                        help="seconds per instance and exact solver (default 60)")
    optima.add_argument("--no-cpsat", action="store_true", help="skip the CP-SAT cross-check")
    optima.add_argument("--overwrite", action="store_true")
    optima.add_argument("--quiet", action="store_true")
    optima.set_defaults(func=cmd_optima)

    gaps = sub.add_parser("gaps", help="optimality gaps of solvers on a suite with optima",
                          description="Run solvers on every instance of a suite, verify, and "
                          "write the gap report (and a JSON record for regression tests).")
    gaps.add_argument("suite", help="folder of instance files")
    gaps.add_argument("--optima", default=None, help="optima file (default SUITE/optima.json)")
    gaps.add_argument("--solvers", default="pdv,decoupled-a,decoupled-b,milp,cpsat")
    gaps.add_argument("-o", "--output", default="reports/gaps.md")
    gaps.add_argument("--record", default=None, help="also write the gaps as JSON here")
    gaps.add_argument("--time-limit", type=_non_negative_float, default=60.0)
    gaps.add_argument("--overwrite", action="store_true")
    gaps.add_argument("--quiet", action="store_true")
    gaps.set_defaults(func=cmd_gaps)

    bench = sub.add_parser("bench", help="run solvers over a suite and record verified results",
                           description="Run every (instance, solver, parameters, UAVs, seed) "
                           "of a suite, verify each solution and append one row per run to "
                           "OUTPUT/results.jsonl; rerunning skips finished runs.")
    bench.add_argument("suite", help="folder of instance files")
    bench.add_argument("--solvers", default="pdv,decoupled-a,decoupled-b")
    bench.add_argument("--uavs", default=None,
                       help="UAV counts, e.g. 2,3,4,5 (default: each instance's own)")
    bench.add_argument("--cones", action="store_true",
                       help="use viewing cones (the instance's, or the defaults) everywhere")
    bench.add_argument("--param", action="append", default=[], metavar="NAME=V1,V2,...",
                       help="sweep a parameter of the solvers that have it (repeatable)")
    bench.add_argument("--seeds", type=_positive_int, default=1, help="seeds 0..N-1 (1)")
    bench.add_argument("--time-limit", type=_non_negative_float, default=None,
                       help="seconds per run (default: the solvers' own caps)")
    bench.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1,
                       help="local processes (default: one per core)")
    bench.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on this Dask distributed scheduler, e.g. tcp://host:8786")
    bench.add_argument("-o", "--output", required=True, help="folder for results.jsonl")
    bench.add_argument("--quiet", action="store_true", help="no progress bar")
    bench.set_defaults(func=cmd_bench)

    exp = sub.add_parser("export", help="ground-station missions and map files of a solution",
                         description="Write one file per mission into a folder: per UAV "
                         "(uav1.plan, ...), or per sortie of a fleet plan (uav1-s1.plan, "
                         "uav1-s2.plan, ...): QGroundControl plans, QGC WPL 110 waypoints, "
                         "GeoJSON or KML, in WGS 84, altitudes relative to each mission's "
                         "take-off point unless --altitude says otherwise; and the no-fly "
                         "area as no-fly.geojson (and the .plan's geofence). The solution is "
                         "verified first.")
    exp.add_argument("instance", help="instance file")
    exp.add_argument("solution", help="solution file")
    exp.add_argument("--format", required=True, choices=("plan", "waypoints", "geojson", "kml"))
    exp.add_argument("-o", "--output", required=True, help="folder for the files")
    exp.add_argument("--origin", default=None, metavar="LON,LAT",
                     help="for an instance without CRS: where its (0, 0) metres are")
    exp.add_argument("--firmware", default="px4", choices=("px4", "ardupilot", "generic"))
    exp.add_argument("--cruise-speed", type=_non_negative_float, default=None,
                     help="m/s (default 15) for the .plan; a fleet instance sets its own")
    exp.add_argument("--hover-speed", type=_non_negative_float, default=5.0, help="m/s")
    exp.add_argument("--uavs", type=_positive_int, default=None,
                     help="UAV count the plan is verified for (default: the instance's)")
    exp.add_argument("--no-verify", action="store_true", help="export even if it does not verify")
    exp.add_argument("--simplify", action="store_true",
                     help="replace runs of flight vertices by hidden straight chords (fewer "
                     "waypoints); the result is verified again")
    exp.add_argument("--max-items", type=_positive_int, default=None, metavar="N",
                     help="refuse a mission of more than N items (exit 2), or with --simplify "
                     "simplify further until it fits")
    exp.add_argument("--altitude", default="relative", choices=("relative", "terrain", "amsl"),
                     help="altitude reference: relative to each mission's take-off point "
                     "(MAVLink frame 3, the default), terrain-following above the ground "
                     "(frame 10, ArduPilot), or above mean sea level (frame 0; needs the DEM's "
                     "vertical datum)")
    exp.add_argument("--vertical-datum", default=None, metavar="DATUM",
                     help="the DEM's vertical datum when its CRS does not state it (EGM96, "
                     "EGM2008, NAVD88, EPSG:5773, ...)")
    exp.add_argument("--fence-tolerance", type=_non_negative_float, default=None, metavar="M",
                     help="metres the no-fly polygons may be simplified by (default: one cell; "
                     "0: unsimplified)")
    exp.add_argument("--no-fence", action="store_true",
                     help="no geofence in the .plan and no no-fly files")
    exp.add_argument("--overwrite", action="store_true")
    exp.set_defaults(func=cmd_export)

    ras = sub.add_parser("exposure", help="the exposure surface as a georeferenced raster",
                         description="Write the exposure surface of all outposts (the lowest "
                         "altitude any outpost sees above each cell; +inf where none does) as a "
                         "GeoTIFF in the DEM's CRS, or .npy.")
    ras.add_argument("instance", help="instance file")
    ras.add_argument("-o", "--output", required=True, help="a .tif/.tiff or .npy file")
    ras.add_argument("--layer", default="exposure", choices=EXPOSURE_LAYERS,
                     help="exposure (m), ceiling (highest hidden flight altitude, m) or "
                     "hidden-agl (exposure minus terrain, m)")
    ras.add_argument("--overwrite", action="store_true")
    ras.set_defaults(func=cmd_exposure)

    plot = sub.add_parser("plot", help="a map of an instance and (optionally) its plan",
                          description="Hillshade, the no-fly (exposed) area, outposts, launch "
                          "sites, each UAV's path, viewpoints and landings, and coverage (seen, "
                          "unseen, uncoverable; or by UAV) as a PNG, in the DEM's coordinates.")
    plot.add_argument("instance", help="instance file")
    plot.add_argument("solution", nargs="?", default=None, help="solution file (optional)")
    plot.add_argument("-o", "--output", required=True,
                      help="PNG file, or .html for an interactive 3D view (needs plotly)")
    plot.add_argument("--view", default="2d", choices=("2d", "3d"),
                      help="3d adds a perspective view beside the map")
    plot.add_argument("--coverage-by-uav", action="store_true",
                      help="colour the seen ground by the UAV that sees it (who sees what)")
    plot.add_argument("--overwrite", action="store_true")
    plot.set_defaults(func=cmd_plot)

    make = sub.add_parser("make-instance", help="an instance file for a DEM",
                          description="Write a tcover-instance/1 file for a DEM (GeoTIFF, "
                          ".asc, .npy, .npz) with outposts (and a fleet's launch sites) by "
                          "longitude/latitude or in the DEM's CRS.")
    make.add_argument("dem", help="the DEM file; the instance refers to it by relative path")
    make.add_argument("-o", "--output", required=True, help="instance file to write")
    make.add_argument("--uavs", type=_positive_int, required=True)
    make.add_argument("--outpost", action="append", default=[], metavar="LON,LAT,MAST[,RANGE]",
                      help="an outpost (repeatable); metres for mast and range")
    make.add_argument("--frame", default="lonlat", choices=("lonlat", "crs"),
                      help="outposts in longitude/latitude (default) or the DEM's own "
                      "coordinates")
    make.add_argument("--name", default=None)
    make.add_argument("--cell-size", type=float, default=None,
                      help="for .npy/.npz: cell size in the DEM's units")
    make.add_argument("--crs", default=None, help="the DEM's CRS when the file has none")
    make.add_argument("--nodata", type=float, default=None, help="value marking missing cells")
    make.add_argument("--clearance", type=_non_negative_float, default=10.0)
    make.add_argument("--max-agl", type=_non_negative_float, default=120.0)
    make.add_argument("--margin", type=_non_negative_float, default=2.0)
    make.add_argument("--sensor-range", type=_non_negative_float, default=None)
    make.add_argument("--cones", action="store_true", help="use the default viewing cones")
    make.add_argument("--stride", type=_positive_int, default=1)
    make.add_argument("--max-candidates", type=_positive_int, default=None)
    fleet = make.add_argument_group(
        "fleet", "any of these writes a fleet section (missions: launch sites, speeds, limits, "
        "sorties); the instance's checks name its keys (fleet.speed.cruise, ...)")
    finite = _number_at_least(float, -math.inf, "a number")
    fleet.add_argument("--launch", action="append", default=[], metavar="LON,LAT",
                       help="a launch site, in the outposts' frame: once for one site shared by "
                       "all UAVs, or once per UAV; it must be flyable")
    fleet.add_argument("--cruise", type=finite, default=None, metavar="M/S",
                       help="horizontal speed (default 12)")
    fleet.add_argument("--climb", type=finite, default=None, metavar="M/S",
                       help="vertical climb speed (default 3)")
    fleet.add_argument("--descent", type=finite, default=None, metavar="M/S",
                       help="vertical descent speed (default 2)")
    fleet.add_argument("--capture", type=finite, default=None, metavar="S",
                       help="seconds hovering per viewpoint (default 0)")
    fleet.add_argument("--endurance", type=finite, default=None, metavar="S",
                       help="seconds of flight per sortie")
    fleet.add_argument("--max-length", type=finite, default=None, metavar="M",
                       help="metres of flight per sortie")
    fleet.add_argument("--sorties", type=_number_at_least(int, -2**31, "an integer"),
                       default=None, metavar="N", help="most sorties per UAV (default 1)")
    fleet.add_argument("--turnaround", type=finite, default=None, metavar="S",
                       help="seconds between two sorties (default 0)")
    fleet.add_argument("--return", dest="return_", action="store_true",
                       help="every sortie lands where it took off (closed tours)")
    fleet.add_argument("--objective", default=None, choices=("length", "makespan"),
                       help="sum of lengths (default) or the time the last UAV lands")
    make.add_argument("--overwrite", action="store_true")
    make.set_defaults(func=cmd_make_instance)

    report = sub.add_parser("report", help="tables and figures from a bench's results",
                            description="Write FOLDER/report.md and PNG figures recomputed "
                            "from FOLDER/results.jsonl.")
    report.add_argument("folder", help="a bench's output folder")
    report.add_argument("--overwrite", action="store_true")
    report.set_defaults(func=cmd_report)
    return parser


def _on_sigterm():
    """Make SIGTERM raise :class:`Terminated` (main thread only); returns what to restore."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.signal(signal.SIGTERM, _interrupt)
    return signal.SIG_DFL if previous is None else previous


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``tcover`` command; returns the exit status (130 after Ctrl-C, 143 after
    SIGTERM: both clean up on the way out)."""
    previous_sigterm = _on_sigterm()
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        args = build_parser().parse_args(argv)
        args.argv = argv
        status = args.func(args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below
        return status
    except InputError as exc:
        print(f"tcover: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Terminated:
        print("tcover: terminated", file=sys.stderr)
        return 143  # 128 + SIGTERM
    except KeyboardInterrupt:
        print("tcover: interrupted", file=sys.stderr)
        return 130  # 128 + SIGINT
    except BrokenPipeError:  # the reader went away (| head): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    finally:
        if previous_sigterm is not None:
            signal.signal(signal.SIGTERM, previous_sigterm)


if __name__ == "__main__":
    sys.exit(main())
