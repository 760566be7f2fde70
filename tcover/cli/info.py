"""``tcover info``: build an instance's model and print its figures."""

from __future__ import annotations

import argparse
import json

from tcover.cli.common import EXIT_OK, build_progress, warn
from tcover.formats.instance import read_instance
from tcover.model.coverage_check import coverage_check
from tcover.model.problem import build_problem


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
        *([f"errors       {s['errors']}"] if s.get("errors") else []),
        *([f"fleet        {s['fleet']}"] if s.get("fleet") else []),
        *([f"camera       {s['camera']}"] if s.get("camera") else []),
        f"flyable      {s['flyable']} nodes, {s['flight_edges']} hidden flight edges "
        f"({s['flight_levels']} altitude levels)",
        f"components   {s['components']}; {s['uavs']} UAVs fly {s['active_components']} of them",
        f"candidates   {s['candidates']} viewpoints (lattice stride {s['candidate_stride']})",
        f"coverable    |S_c| = {s['coverable']} of {s['targets']} targets"
        + (" (cone model)" if s["cones"] else ""),
        f"uncoverable  {s['uncoverable']} targets ({s['uncoverable_inactive_components']} of them "
        "seen only from components without a UAV)",
    ]
    check = s.get("coverage_check")
    if check is not None:
        lines.append(
            f"budget       {check['lost_to_candidates']} of them seen from flyable nodes that "
            "are not candidates (" + ("exact" if check["lost_to_candidates_exact"] else
                                      f"at least; {check['flyable_checked']} of "
                                      f"{check['flyable_not_candidates']} such nodes checked")
            + ")")
    lines += [
        f"visibility   {s['visibility_bytes'] / 2**20:.2f} MiB of bit rows",
        "timings      " + ", ".join(f"{k.replace('_', ' ')} {v:.3f} s" for k, v in t.items()),
    ]
    return "\n".join(lines)


def cmd_info(args: argparse.Namespace) -> int:
    instance = read_instance(args.instance)
    problem = build_problem(instance, uavs=args.uavs,
                            progress=None if args.quiet else build_progress,
                            scheduler=args.scheduler)
    summary = problem.summary()
    check = coverage_check(problem)
    summary["coverage_check"] = check
    warn(check["warnings"])
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(_format_info(summary, args.instance))
    return EXIT_OK
