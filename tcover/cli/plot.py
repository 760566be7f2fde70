"""``tcover plot``: a map of an instance and its plan (an image in the format of the output's
extension), or an interactive 3D view (HTML)."""

from __future__ import annotations

import argparse
from pathlib import Path

from tcover.cli.common import EXIT_OK
from tcover.cli.inputs import read_pair
from tcover.errors import InputError
from tcover.formats.files import write_bytes_atomic
from tcover.formats.instance import read_instance
from tcover.model.problem import build_problem
from tcover.planner.plot import plot_html, plot_map
from tcover.verify import check_instance_digest

#: What ``plot -o`` writes, by its extension: images matplotlib's Agg canvas renders in that
#: format, or an interactive 3D page.
PLOT_SUFFIXES = (".png", ".jpg", ".jpeg", ".pdf", ".svg", ".tif", ".tiff", ".webp", ".html")


def cmd_plot(args: argparse.Namespace) -> int:

    if args.coverage_by_uav and not args.solution:
        raise InputError("--coverage-by-uav", "colours what each UAV of a plan sees; give the "
                         "solution file too")
    if args.solution:
        instance, solution = read_pair(args, "plot")
    else:
        instance, solution = read_instance(args.instance), None
    if solution is not None:
        check_instance_digest(instance, solution, hint="")
    suffix = Path(args.output).suffix.lower()
    if suffix not in PLOT_SUFFIXES:  # before the model is built
        raise InputError("-o", f"{args.output}: must end in {', '.join(PLOT_SUFFIXES[:-1])} "
                         "(an image in that format) or .html (an interactive 3D view)")
    uavs = len(solution.uavs) if solution is not None and solution.uavs else None
    problem = build_problem(instance, uavs=uavs)
    if suffix == ".html":
        data = plot_html(problem, solution).encode("utf-8")
    else:
        data = plot_map(problem, solution, view=args.view, coverage_by_uav=args.coverage_by_uav,
                        fmt=suffix[1:])
    write_bytes_atomic(args.output, data, overwrite=args.overwrite)
    print(f"wrote {args.output}")
    return EXIT_OK
