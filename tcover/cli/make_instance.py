"""``tcover make-instance``: an instance file for a DEM, outposts and launch sites placed by longitude
and latitude or in the DEM's CRS.  A fleet's limits are checked as ``solve`` checks them before
the file is written, or on grids too large to build here against a bound (:func:`_check_fleet`)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from tcover.cli.common import EXIT_OK, floats
from tcover.errors import InputError
from tcover.formats.files import write_text_atomic
from tcover.formats.instance import parse_instance, read_instance
from tcover.model.coverage_check import coverage_check
from tcover.model.problem import build_problem
from tcover.model.terrain import load_terrain, terrain_shape
from tcover.planner.make_instance import frame_metres, make_instance

#: ``make-instance`` builds the model to state the candidates and ``|S_c|``, and to check a
#: fleet's limits as ``solve`` will, when the grid has at most this many nodes (a few
#: seconds); for larger grids it says to run ``tcover info`` and checks the limits against a
#: bound (:func:`_quickest_sortie`).
MAKE_INSTANCE_BUILD_NODES = 50_000
#: The options of ``make-instance`` that set the fleet keys its checks name.
FLEET_OPTIONS = {"fleet.endurance": "--endurance", "fleet.reserve": "--reserve",
                 "fleet.max_length": "--max-length"}


def _dem_terrain(args: argparse.Namespace):
    """The DEM of ``make-instance`` loaded as its instance will load it."""

    spec = {"file": str(Path(args.dem).resolve()),
            **{k: v for k, v in (("cell_size", args.cell_size), ("crs", args.crs),
                                 ("nodata", args.nodata)) if v is not None}}
    instance = parse_instance(json.dumps({"format": "tcover-instance/1", "uavs": 1,
                                          "terrain": spec}), base_dir=Path.cwd())
    return load_terrain(instance.terrain, instance.base_dir)


def _lonlat_extent(grid) -> tuple[float, float, float, float]:
    """West, east, south, north of a georeferenced grid in WGS 84 degrees (its border
    sampled: a projected grid's edges are curves in longitude and latitude)."""
    t = np.linspace(0.0, 1.0, 33)
    xs = np.concatenate([grid.x0 + t * (grid.x1 - grid.x0), np.full(33, grid.x1),
                         grid.x0 + t * (grid.x1 - grid.x0), np.full(33, grid.x0)])
    ys = np.concatenate([np.full(33, grid.y0), grid.y0 + t * (grid.y1 - grid.y0),
                         np.full(33, grid.y1), grid.y0 + t * (grid.y1 - grid.y0)])
    lon, lat = grid.georef.to_lonlat(xs, ys)
    return float(lon.min()), float(lon.max()), float(lat.min()), float(lat.max())


def _outside_why(grid, frame: str, u: float, v: float) -> str:
    """Why ``(u, v)`` given in ``frame`` is outside the DEM: its extent in that frame, and a
    hint when the two coordinates swapped would fall inside."""

    def inside(a: float, b: float) -> bool:
        with np.errstate(all="ignore"):
            x, y = frame_metres(grid, frame, a, b)
        return math.isfinite(x) and math.isfinite(y) and grid.contains(x, y)

    if frame == "lonlat":
        w, e, s, n = _lonlat_extent(grid)
        extent = f"lon {w:.5f}..{e:.5f}, lat {s:.5f}..{n:.5f} (WGS 84)"
        order = "longitude first"
    elif grid.georef is not None:
        (a0, a1), (b0, b1) = (grid.georef.to_source(np.array([grid.x0, grid.x1]),
                                                    np.array([grid.y0, grid.y1])))
        (a0, a1), (b0, b1) = sorted((float(a0), float(a1))), sorted((float(b0), float(b1)))
        if grid.georef.kind == "geographic":
            extent = f"lon {a0:.5f}..{a1:.5f}, lat {b0:.5f}..{b1:.5f}"
            order = "longitude first"
        else:
            extent = f"x {a0:.10g}..{a1:.10g}, y {b0:.10g}..{b1:.10g}"
            order = "x (easting) first"
        extent += f" in its CRS ({grid.georef.crs_name})"
    else:
        extent = f"x {grid.x0:g}..{grid.x1:g} m, y {grid.y0:g}..{grid.y1:g} m"
        order = "x first"
    why = f"({u}, {v}) lies outside the DEM, which spans {extent}"
    if inside(v, u):
        why += f"; swapped? ({v}, {u}) is inside: write the {order}"
    return why


def _explain_outside(exc: InputError, args: argparse.Namespace, outposts, launch) -> InputError:
    """``make-instance``'s refusal of a position outside the DEM, restated with the DEM's
    extent in the frame the position was given in (and a hint at swapped coordinates)."""
    where = exc.where.split()
    if "lies outside the DEM" not in exc.why or where[0] not in ("outpost", "launch"):
        return exc
    points = outposts if where[0] == "outpost" else launch
    k = int(where[1]) - 1 if len(where) > 1 else 0
    try:
        grid = _dem_terrain(args)
        why = _outside_why(grid, args.frame, points[k][0], points[k][1])
    except (InputError, IndexError, ValueError):
        return exc
    return InputError(exc.where, why)


def _quickest_sortie(instance) -> float:
    """Seconds no sortie of the instance's fleet can beat, without a model: it climbs from the
    ground to at least the clearance (every flight-graph node is that high), captures at one
    viewpoint at least, and descends from at least the clearance."""
    fleet, floor = instance.fleet, instance.flight.clearance
    return floor / fleet.speed.climb + fleet.speed.capture + floor / fleet.speed.descent


def _check_fleet(instance, nodes: int):
    """Refuse, before the instance is written, a fleet whose limits ``solve`` would refuse:
    for a grid of at most :data:`MAKE_INSTANCE_BUILD_NODES` nodes by building the model, as
    ``solve`` does (:func:`tcover.model.missions.check_reach`, which the build runs); for a
    larger one against :func:`_quickest_sortie` only.  Returns the built problem (or ``None``)
    and the lines to say on stderr.

    Raises
    ------
    InputError
        Naming ``--endurance`` or ``--max-length`` (or what else the build refuses).
    """
    fleet = instance.fleet
    if fleet is None or not fleet.limited:
        return None, []
    if nodes <= MAKE_INSTANCE_BUILD_NODES:
        try:
            return build_problem(instance), []
        except InputError as exc:
            raise InputError(FLEET_OPTIONS.get(exc.where, exc.where), exc.why) from None
    quickest = _quickest_sortie(instance)
    if fleet.flight_limit is not None and fleet.flight_limit < quickest:
        speed = fleet.speed
        less = f" less the {fleet.reserve:g} s reserve" if fleet.reserve else ""
        raise InputError("--reserve" if fleet.reserve else "--endurance",
                         f"{fleet.endurance:g} s{less} is shorter than any sortie: the "
                         f"climb to the clearance ({instance.flight.clearance:g} m at "
                         f"{speed.climb:g} m/s), one capture ({speed.capture:g} s) and the "
                         f"descent ({speed.descent:g} m/s) take {quickest:.1f} s")
    return None, [f"fleet limits checked against a bound only (the grid has {nodes:,} nodes, "
                  f"more than {MAKE_INSTANCE_BUILD_NODES:,}): every sortie takes at least "
                  f"{quickest:.1f} s; solve checks that one reaches a viewpoint"]


def _describe_instance(args: argparse.Namespace, problem=None) -> list[str]:
    """What ``make-instance`` built, for stderr: grid, CRS, cells, each outpost (and launch
    site) with its ground height, candidates and ``|S_c|`` (the model is built for small
    grids only; ``problem`` when it already was)."""

    instance = read_instance(args.output)
    t = load_terrain(instance.terrain, instance.base_dir)
    crs = ("no CRS (local metres)" if t.georef is None else
           f"CRS {t.georef.crs_name} ({t.georef.kind})")
    lines = [f"{instance.name}: {t.ny} × {t.nx} nodes ({int(t.valid.sum()):,} valid), cells "
             f"{t.dx:.6g} × {t.dy:.6g} m, {crs}"]

    def where(x: float, y: float) -> str:
        place = f"({x:.1f}, {y:.1f}) m"
        if t.georef is not None:
            lon, lat = t.georef.to_lonlat(x, y)
            place += f" = lon {float(lon):.6f}, lat {float(lat):.6f}"
        return f"{place}, ground {float(t.height_at(x, y)):.1f} m"

    for k, o in enumerate(instance.outposts):
        lines.append(f"outpost {k + 1} at {where(o.x, o.y)}, mast {o.mast:g} m"
                     + ("" if o.range is None else f", range {o.range:g} m"))
    fleet = instance.fleet
    if fleet is not None and fleet.launch is not None:
        for k, (x, y) in enumerate(dict.fromkeys(fleet.launch_sites(instance.uavs))):
            lines.append(f"launch site {k + 1} at {where(x, y)}")
    if t.ny * t.nx <= MAKE_INSTANCE_BUILD_NODES:
        try:
            problem = problem or build_problem(instance)
        except InputError as exc:
            lines.append(f"candidates and |S_c| not computed: {exc}")
        else:
            cov = problem.coverage
            lines.append(f"{problem.candidates.count:,} candidate viewpoints (stride "
                         f"{problem.candidates.stride}); |S_c| = {cov.n_coverable:,} of "
                         f"{problem.visibility.n_targets:,} targets "
                         f"({cov.n_coverable / max(problem.visibility.n_targets, 1):.1%})")
            lines += [f"warning: {w}" for w in coverage_check(problem)["warnings"]]
    else:
        spec = instance.candidates
        lines.append(f"candidates: stride {spec.stride}"
                     + ("" if spec.max is None else f", at most {spec.max}")
                     + f"; |S_c| needs the model built: tcover info {args.output}")
    return lines


def cmd_make_instance(args: argparse.Namespace) -> int:

    outposts = [floats(o, "--outpost", (3, 4)) for o in args.outpost]
    launch = [floats(site, "--launch", (2,)) for site in args.launch]
    try:
        text = _make_instance_text(args, make_instance, outposts, launch)
    except InputError as exc:
        raise _explain_outside(exc, args, outposts, launch) from None
    instance = parse_instance(text, base_dir=Path(args.output).resolve().parent)
    rows, cols = terrain_shape(instance.terrain, instance.base_dir)
    problem, notes = _check_fleet(instance, rows * cols)  # what solve would refuse, first
    write_text_atomic(args.output, text, overwrite=args.overwrite)
    if not args.quiet:
        for line in _describe_instance(args, problem) + notes:
            print(f"tcover: {line}", file=sys.stderr, flush=True)
    print(f"wrote {args.output}")
    return EXIT_OK


def _camera(text: str | None) -> dict | None:
    """``--camera HFOV,VFOV[,PMIN,PMAX[,T]]`` as a ``sensor.camera`` object."""
    if text is None:
        return None
    values = floats(text, "--camera", (2, 4, 5))
    camera = {"hfov": values[0], "vfov": values[1]}
    if len(values) >= 4:
        camera["pitch"] = [values[2], values[3]]
    if len(values) == 5:
        camera["photo_time"] = values[4]
    return camera


def _make_instance_text(args: argparse.Namespace, make_instance, outposts, launch) -> str:
    return make_instance(args.dem, args.output, uavs=args.uavs,
                         outposts=outposts,
                         frame=args.frame, name=args.name, cell_size=args.cell_size,
                         crs=args.crs, nodata=args.nodata,
                         flight={"clearance": args.clearance, "max_agl": args.max_agl,
                                 "margin": args.margin},
                         sensor_range=args.sensor_range, cones=args.cones,
                         candidates={"stride": args.stride, "max": args.max_candidates},
                         launch=launch,
                         fleet={"cruise": args.cruise, "climb": args.climb,
                                "descent": args.descent, "capture": args.capture,
                                "return": True if args.return_ else None,
                                "endurance": args.endurance, "reserve": args.reserve,
                                "max_length": args.max_length,
                                "sorties": args.sorties, "turnaround": args.turnaround,
                                "objective": args.objective},
                         camera=_camera(args.camera),
                         errors={"position": args.outpost_error, "mast": args.mast_error,
                                 "dem": args.dem_error,
                                 "navigation": None if args.navigation_error is None else
                                 floats(args.navigation_error, "--navigation-error", (2,))})
