"""The ``tcover`` argument parser: every command, its options and their types.

Light on purpose: it imports nothing of the model, so a mistyped option or a value out of range
is answered before numba and scipy load.  Each command names the function that runs it
(:data:`COMMANDS`); :func:`tcover.cli.main` loads its module only after the arguments parse.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version

from tcover import __version__
from tcover.errors import InputError
from tcover.formats.files import check_input_file, check_output_file, check_output_folder
from tcover.registry import check_solver_name

#: The function that runs each command, ``module:function`` (loaded after the arguments parse).
COMMANDS = {
    "info": "tcover.cli.info:cmd_info",
    "solvers": "tcover.cli.solvers:cmd_solvers",
    "solve": "tcover.cli.solve:cmd_solve",
    "verify": "tcover.cli.verify:cmd_verify",
    "risk": "tcover.cli.risk:cmd_risk",
    "suite": "tcover.cli.suites:cmd_suite",
    "optima": "tcover.cli.suites:cmd_optima",
    "gaps": "tcover.cli.suites:cmd_gaps",
    "bench": "tcover.cli.suites:cmd_bench",
    "report": "tcover.cli.suites:cmd_report",
    "export": "tcover.cli.export:cmd_export",
    "exposure": "tcover.cli.exposure:cmd_exposure",
    "plot": "tcover.cli.plot:cmd_plot",
    "make-instance": "tcover.cli.make_instance:cmd_make_instance",
}

class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``tcover: error: ...``), exit status 2."""

    def error(self, message: str):
        raise InputError(self.prog, message)


def number_at_least(kind: type, minimum: float, what: str):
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


positive_int = number_at_least(int, 1, "an integer")


non_negative_float = number_at_least(float, 0.0, "a number")


def positive_float(text: str) -> float:
    """An argparse type: a finite number above 0 (speeds, time limits)."""
    value = non_negative_float(text)
    if value == 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


EXPOSURE_LAYERS = ("exposure", "ceiling", "hidden-agl")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="tcover", description="Hidden multi-UAV terrain coverage.")
    parser.add_argument("--version", action="version", version=f"tcover {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    _model_commands(sub)
    _suite_commands(sub)
    _export_command(sub)
    _map_commands(sub)
    _make_instance_command(sub)
    return parser


def _model_commands(sub) -> None:
    """The commands info, solvers, solve and verify: the model and one plan."""
    info = sub.add_parser("info", help="build an instance's model and print its figures",
                          description="Build the model of an instance (exposure surface, hidden "
                          "flight graph, candidates, visibility) and print its figures.")
    info.add_argument("instance", help="instance file (tcover-instance/1 JSON)")
    info.add_argument("--uavs", type=positive_int, default=None,
                      help="number of UAVs (default: the instance's)")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.add_argument("--quiet", action="store_true", help="no progress on stderr")
    info.add_argument("--scheduler", default=None, metavar="ADDRESS",
                      help="compute the visibility rows on this Dask distributed scheduler, "
                      "e.g. tcp://host:8786 (the dask extra)")

    sub.add_parser("solvers", help="list the registered solvers",
                   description="List the registered solvers, what they support and "
                   "their parameters.")

    solve_cmd = sub.add_parser("solve", help="plan paths with a solver",
                               description="Plan hidden covering paths with a solver, print a "
                               "table per UAV and the totals, and write the solution file.")
    solve_cmd.add_argument("instance", help="instance file (tcover-instance/1 JSON)")
    solve_cmd.add_argument("--solver", required=True, help="solver name (see tcover solvers)")
    solve_cmd.add_argument("--uavs", type=positive_int, default=None,
                           help="number of UAVs (default: the instance's)")
    solve_cmd.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                           help="a solver parameter (repeatable)")
    solve_cmd.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    solve_cmd.add_argument("--time-limit", type=positive_float, default=None,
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

    verify = sub.add_parser("verify", help="check a solution against its instance",
                            description="Check a solution with the reference line-of-sight "
                            "rule: exit 0 if valid, 1 with the violations, 2 for bad input.")
    verify.add_argument("instance", help="instance file")
    verify.add_argument("solution", help="solution file (tcover-solution/1 JSON)")
    verify.add_argument("--uavs", type=positive_int, default=None,
                        help="UAVs the plan must cover the coverable set with and may use at most "
                        "(default: the instance's)")
    verify.add_argument("--any-instance", action="store_true",
                        help="check even if the solution records another instance's digest")
    _risk_command(sub)


def _risk_command(sub) -> None:
    """The command risk: a plan checked in worlds drawn within the errors."""
    risk = sub.add_parser("risk", help="how often a plan is seen in worlds within the errors",
                          description="Draw worlds that differ from the instance within the "
                          "errors (outposts moved in their discs, masts, a correlated DEM error "
                          "field, navigation offsets per flight vertex; by default the errors "
                          "the instance states), check the plan exactly in each, and print the "
                          "share of worlds in which it is seen, the expected seen length and "
                          "the segments seen most often (docs/design.md §18.4).")
    risk.add_argument("instance", help="instance file")
    risk.add_argument("solution", help="solution file (any plan, robust or not)")
    risk.add_argument("--worlds", type=positive_int, default=100, help="worlds to draw (100)")
    risk.add_argument("--seed", type=number_at_least(int, 0, "an integer"), default=0,
                      help="seed of the worlds (0): the same seed draws the same worlds")
    risk.add_argument("--outpost-error", type=non_negative_float, default=None,
                      help="m: each outpost uniformly within this of its position")
    risk.add_argument("--mast-error", type=non_negative_float, default=None,
                      help="m: each mast uniformly within ± this")
    risk.add_argument("--dem-error", type=non_negative_float, default=None,
                      help="m: the DEM error field is clipped to ± this (its σ is half of it "
                      "unless --dem-sigma)")
    risk.add_argument("--dem-sigma", type=non_negative_float, default=None,
                      help="m: standard deviation of the DEM error field")
    risk.add_argument("--correlation-length", type=non_negative_float, default=None,
                      help="m: the DEM error's correlation length (default 10 cells)")
    risk.add_argument("--navigation", default=None, metavar="H,V",
                      help="m: each flight vertex uniformly within H horizontally and ±V "
                      "vertically of its plan")
    risk.add_argument("--extremes", action="store_true",
                      help="draw every error at its bound (outposts and vertices on their "
                      "circles, masts at their highest, vertices at ±V): the hardest worlds")
    risk.add_argument("--coverage", action="store_true",
                      help="also measure what the plan still sees in each world (slower)")
    risk.add_argument("--reference-sample", type=number_at_least(int, 0, "an integer"),
                      default=0, metavar="K",
                      help="re-check K random segments of each world with the plain reference "
                      "(0)")
    risk.add_argument("-o", "--output", default=None,
                      help="write the figures as JSON (tcover-risk/1: per world the seen "
                      "length, per segment the share of worlds it is seen in)")
    risk.add_argument("--map", default=None, help="a map of the segments coloured by how often "
                      "they are seen (.png, .jpg, .pdf, .svg)")
    risk.add_argument("--overwrite", action="store_true")


def _suite_commands(sub) -> None:
    """The commands suite, optima, gaps, bench and report: suites of instances and their tables."""
    suite = sub.add_parser("suite", help="write the instance files of a suite spec",
                           description="Expand a suite spec (tcover-suite/1) into one instance "
                           "file per instance; the same spec always gives the same files.")
    suite.add_argument("spec", help="suite spec file (tcover-suite/1 JSON)")
    suite.add_argument("-o", "--output", required=True, help="folder for the instance files")
    suite.add_argument("--overwrite", action="store_true", help="replace existing files")

    optima = sub.add_parser("optima", help="certify the optimum of every instance of a suite",
                            description="Solve every instance of a suite folder with milp "
                            "(cross-checked by cpsat), verify, and write the optima file.")
    optima.add_argument("suite", help="folder of instance files")
    optima.add_argument("-o", "--output", default=None,
                        help="optima file (default SUITE/optima.json)")
    optima.add_argument("--time-limit", type=positive_float, default=60.0,
                        help="seconds per instance and exact solver (default 60)")
    optima.add_argument("--no-cpsat", action="store_true", help="skip the CP-SAT cross-check")
    optima.add_argument("--overwrite", action="store_true")
    optima.add_argument("--quiet", action="store_true")

    gaps = sub.add_parser("gaps", help="optimality gaps of solvers on a suite with optima",
                          description="Run solvers on every instance of a suite, verify, and "
                          "write the gap report (and a JSON record for regression tests).")
    gaps.add_argument("suite", help="folder of instance files")
    gaps.add_argument("--optima", default=None, help="optima file (default SUITE/optima.json)")
    gaps.add_argument("--solvers", default="pdv,decoupled-a,decoupled-b,milp,cpsat")
    gaps.add_argument("-o", "--output", default="reports/gaps.md")
    gaps.add_argument("--record", default=None, help="also write the gaps as JSON here")
    gaps.add_argument("--time-limit", type=positive_float, default=60.0)
    gaps.add_argument("--overwrite", action="store_true")
    gaps.add_argument("--quiet", action="store_true")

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
    bench.add_argument("--seeds", type=positive_int, default=1, help="seeds 0..N-1 (1)")
    bench.add_argument("--time-limit", type=positive_float, default=None,
                       help="seconds per run (default: the solvers' own caps)")
    bench.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1,
                       help="local processes (default: one per core)")
    bench.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on this Dask distributed scheduler, e.g. tcp://host:8786")
    bench.add_argument("-o", "--output", required=True, help="folder for results.jsonl")
    bench.add_argument("--quiet", action="store_true", help="no progress bar")

    report = sub.add_parser("report", help="tables and figures from a bench's results",
                            description="Write FOLDER/report.md and PNG figures recomputed "
                            "from FOLDER/results.jsonl.")
    report.add_argument("folder", help="a bench's output folder")
    report.add_argument("--overwrite", action="store_true")


def _export_command(sub) -> None:
    """The commands export: ground-station missions and map files."""
    exp = sub.add_parser("export", help="ground-station missions and map files of a solution",
                         description="Write one file per mission into a folder: per UAV "
                         "(uav1.plan, ...), or per sortie of a fleet plan (uav1-s1.plan, "
                         "uav1-s2.plan, ...): QGroundControl plans, QGC WPL 110 waypoints, "
                         "GeoJSON, KML or DJI KMZ, in WGS 84, altitudes relative to each mission's "
                         "take-off point unless --altitude says otherwise; and the no-fly "
                         "area as no-fly.geojson (and the .plan's geofence). The solution is "
                         "verified first.")
    exp.add_argument("instance", help="instance file")
    exp.add_argument("solution", help="solution file")
    exp.add_argument("--format", required=True,
                     choices=("plan", "waypoints", "geojson", "kml", "kmz"),
                     help="plan (QGroundControl), waypoints (QGC WPL 110), geojson, kml, or kmz "
                     "(DJI WPML for Pilot 2 and FlightHub 2, one archive per mission)")
    exp.add_argument("--drone", default="m3e",
                     choices=("m3e", "m3t", "m3m", "m30", "m30t", "m3d", "m3td"),
                     help="with --format kmz: the DJI aircraft the missions declare (default "
                     "m3e, Mavic 3 Enterprise)")
    exp.add_argument("-o", "--output", required=True, help="folder for the files")
    exp.add_argument("--origin", default=None, metavar="LON,LAT",
                     help="for an instance without CRS: where its (0, 0) metres are")
    exp.add_argument("--firmware", default=None, choices=("px4", "ardupilot", "generic"),
                     help="the autopilot the missions are for: the .plan's firmware type (PX4 "
                     "unless given), the mission items and geofence vertices it stores "
                     "(without it: warned against the smallest of PX4's and ArduPilot's)")
    exp.add_argument("--gimbal", default="manager", choices=("manager", "mount"),
                     help="with a camera (sensor.camera): point each photo with MAVLink's "
                     "gimbal manager (DO_GIMBAL_MANAGER_PITCHYAW, yaw locked to north: PX4, "
                     "ArduPilot 4.3+; the default) or, for older ArduPilot, the aircraft's "
                     "heading (CONDITION_YAW) and the mount's pitch (DO_MOUNT_CONTROL)")
    exp.add_argument("--cruise-speed", type=positive_float, default=None,
                     help="m/s (default 15) for a .plan or .kmz; a fleet instance sets its own")
    exp.add_argument("--hover-speed", type=positive_float, default=5.0, help="m/s")
    exp.add_argument("--uavs", type=positive_int, default=None,
                     help="UAV count the plan is verified for (default: the instance's)")
    exp.add_argument("--no-verify", action="store_true", help="export even if it does not verify")
    exp.add_argument("--simplify", action="store_true",
                     help="replace runs of flight vertices by hidden straight chords (fewer "
                     "waypoints); the result is verified again")
    exp.add_argument("--max-items", type=positive_int, default=None, metavar="N",
                     help="refuse a mission of more than N items (exit 2), or with --simplify "
                     "simplify further until it fits (without it: a warning per mission "
                     "beyond what the --firmware stores)")
    exp.add_argument("--write-solution", default=None, metavar="FILE",
                     help="with --simplify: also write the simplified flight as a solution "
                     "file (verify and plot accept it)")
    exp.add_argument("--altitude", default="relative", choices=("relative", "terrain", "amsl"),
                     help="altitude reference: relative to each mission's take-off point "
                     "(MAVLink frame 3, the default), terrain-following above the ground "
                     "(frame 10, ArduPilot), or above mean sea level (frame 0; needs the DEM's "
                     "vertical datum)")
    exp.add_argument("--vertical-datum", default=None, metavar="DATUM",
                     help="with --altitude amsl: the DEM's vertical datum when its CRS does not "
                     "state it (EGM96, EGM2008, NAVD88, EPSG:5773, ...)")
    exp.add_argument("--fence-tolerance", type=non_negative_float, default=None, metavar="M",
                     help="metres the no-fly polygons may be simplified by (default: one cell, "
                     "doubled for a .plan until the firmware's geofence holds them; 0: "
                     "unsimplified)")
    exp.add_argument("--no-fence", action="store_true",
                     help="no geofence in the .plan and no no-fly files")
    exp.add_argument("--overwrite", action="store_true")


def _map_commands(sub) -> None:
    """The commands exposure and plot: rasters and maps."""
    ras = sub.add_parser("exposure", help="the exposure surface as a georeferenced raster",
                         description="Write the exposure surface of all outposts (the lowest "
                         "altitude any outpost sees above each cell; +inf where none does; with "
                         "stated errors, the lowest planned altitude some world they allow sees) "
                         "as a GeoTIFF in the DEM's CRS, or .npy.")
    ras.add_argument("instance", help="instance file")
    ras.add_argument("-o", "--output", required=True, help="a .tif/.tiff or .npy file")
    ras.add_argument("--layer", default="exposure", choices=EXPOSURE_LAYERS,
                     help="exposure (m), ceiling (highest hidden flight altitude, m) or "
                     "hidden-agl (exposure minus terrain, m)")
    ras.add_argument("--overwrite", action="store_true")

    plot = sub.add_parser("plot", help="a map of an instance and (optionally) its plan",
                          description="Hillshade, the no-fly (exposed) area, outposts, launch "
                          "sites, each UAV's path, viewpoints and landings, and coverage (seen, "
                          "unseen, uncoverable; or by UAV) as an image (PNG, JPEG, PDF, SVG, "
                          "TIFF or WebP, by the output's extension), in the DEM's coordinates.")
    plot.add_argument("instance", help="instance file")
    plot.add_argument("solution", nargs="?", default=None, help="solution file (optional)")
    plot.add_argument("-o", "--output", required=True,
                      help="image file (.png, .jpg, .pdf, .svg, .tif, .webp: written in that "
                      "format), or .html for an interactive 3D view (needs plotly)")
    plot.add_argument("--view", default="2d", choices=("2d", "3d"),
                      help="3d adds a perspective view beside the map")
    plot.add_argument("--coverage-by-uav", action="store_true",
                      help="colour the seen ground by the UAV that sees it (who sees what)")
    plot.add_argument("--overwrite", action="store_true")


def _make_instance_command(sub) -> None:
    """The commands make-instance: an instance file for a DEM."""
    make = sub.add_parser("make-instance", help="an instance file for a DEM",
                          description="Write a tcover-instance/1 file for a DEM (GeoTIFF, "
                          ".asc, .npy, .npz) with outposts (and a fleet's launch sites) by "
                          "longitude/latitude or in the DEM's CRS.")
    make.add_argument("dem", help="the DEM file; the instance refers to it by relative path")
    make.add_argument("-o", "--output", required=True, help="instance file to write")
    make.add_argument("--uavs", type=positive_int, required=True)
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
    make.add_argument("--clearance", type=non_negative_float, default=10.0)
    make.add_argument("--max-agl", type=non_negative_float, default=120.0)
    make.add_argument("--margin", type=non_negative_float, default=2.0)
    make.add_argument("--sensor-range", type=non_negative_float, default=None)
    make.add_argument("--cones", action="store_true", help="use the default viewing cones")
    make.add_argument("--camera", default=None, metavar="HFOV,VFOV[,PMIN,PMAX[,T]]",
                      help="a gimballed camera (sensor.camera): full fields of view in "
                      "degrees, the gimbal's pitch range (default -90,0) and seconds a photo "
                      "(default 1); photos alone then see")
    make.add_argument("--stride", type=positive_int, default=1)
    make.add_argument("--max-candidates", type=positive_int, default=None)
    errors = make.add_argument_group(
        "errors", "what the instance is unsure of: plans for it are hidden in every world these "
        "allow (docs/design.md §18); default 0, known exactly")
    errors.add_argument("--outpost-error", type=non_negative_float, default=None, metavar="M",
                        help="every outpost anywhere within this horizontal distance")
    errors.add_argument("--mast-error", type=non_negative_float, default=None, metavar="M",
                        help="every mast within ± this")
    errors.add_argument("--dem-error", type=non_negative_float, default=None, metavar="M",
                        help="every true height within ± this of the DEM's")
    errors.add_argument("--navigation-error", default=None, metavar="H,V",
                        help="the UAV within H m horizontally and V m vertically of its plan")
    fleet = make.add_argument_group(
        "fleet", "any of these writes a fleet section (missions: launch sites, speeds, limits, "
        "sorties); the instance's checks name its keys (fleet.speed.cruise, ...)")
    finite = number_at_least(float, -math.inf, "a number")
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
    fleet.add_argument("--reserve", type=finite, default=None, metavar="S",
                       help="seconds of endurance every sortie lands with (needs --endurance)")
    fleet.add_argument("--max-length", type=finite, default=None, metavar="M",
                       help="metres of flight per sortie")
    fleet.add_argument("--sorties", type=number_at_least(int, -2**31, "an integer"),
                       default=None, metavar="N", help="most sorties per UAV (default 1)")
    fleet.add_argument("--turnaround", type=finite, default=None, metavar="S",
                       help="seconds between two sorties (default 0)")
    fleet.add_argument("--return", dest="return_", action="store_true",
                       help="every sortie lands where it took off (closed tours)")
    fleet.add_argument("--objective", default=None, choices=("length", "makespan"),
                       help="sum of lengths (default) or the time the last UAV lands")
    make.add_argument("--overwrite", action="store_true")
    make.add_argument("--quiet", action="store_true",
                      help="do not describe what was built on stderr")


def package_version() -> str:
    """The installed package's version (``importlib.metadata``; the source's when tcover runs
    uninstalled)."""
    try:
        return version("tcover")
    except PackageNotFoundError:
        return __version__


#: Options whose value is a list of coordinates that may begin with a minus sign.
COORDINATE_OPTIONS = ("--outpost", "--launch", "--origin")


def check_negative_values(argv: Sequence[str]) -> None:
    """Refuse ``--outpost -105.6,40.3,5`` (argparse reads a value that starts with ``-`` as an
    option and would say only "expected one argument"), explaining the ``=``."""
    for option, value in zip(argv[:-1], argv[1:], strict=True):
        if option in COORDINATE_OPTIONS and value.startswith("-") and len(value) > 1 \
                and (value[1].isdigit() or value[1] == "."):
            raise InputError(option, f"the value {value!r} starts with '-', which reads as an "
                             f"option; write {option}={value}")


#: The arguments that name files a command reads.
INPUT_FILES = ("instance", "solution", "spec", "dem")
#: The commands whose ``-o`` names a file they write, and those whose ``-o`` is a folder
#: (``exposure``, ``optima`` and ``gaps`` check theirs themselves: a suffix, a default path).
OUTPUT_FILES = ("solve", "plot", "make-instance", "risk")
#: Image formats ``tcover risk --map`` writes.
RISK_MAP_SUFFIXES = (".png", ".jpg", ".pdf", ".svg")
OUTPUT_FOLDERS = ("export", "suite", "bench")


def check_arguments(args: argparse.Namespace) -> None:
    """Refuse what the arguments alone decide, before the command's module (and the model's
    libraries) load: an output that could not be written (first: nothing is read before it
    is known that the result can be kept), an unknown solver name (``--solver``, or one of
    ``--solvers``) and an input file that is missing or not a regular file.

    Raises
    ------
    InputError
        Naming the option or the file.
    """
    output = getattr(args, "output", None)
    if output is not None and args.command in OUTPUT_FILES:
        check_output_file(output, args.overwrite)
    if output is not None and args.command in OUTPUT_FOLDERS:
        check_output_folder(output)
    risk_map = getattr(args, "map", None)
    if risk_map is not None:
        if os.path.splitext(risk_map)[1].lower() not in RISK_MAP_SUFFIXES:
            raise InputError("--map", f"{risk_map}: must end in {', '.join(RISK_MAP_SUFFIXES)}")
        check_output_file(risk_map, args.overwrite)
    names = [getattr(args, "solver", None)] + (getattr(args, "solvers", "") or "").split(",")
    for name in names:
        if name and name.strip():
            check_solver_name(name.strip())
    for key in INPUT_FILES:
        path = getattr(args, key, None)
        if path is not None:
            check_input_file(path)
