"""``tcover verify``: check a solution against its instance with the reference rules."""

from __future__ import annotations

import argparse

from tcover.cli.common import EXIT_INVALID, EXIT_OK, clock
from tcover.cli.inputs import read_pair
from tcover.formats.solution import Solution
from tcover.verify import Verification, verify_solution


def _photos(solution) -> str:
    """`` inside N recorded photos`` for a plan that records photos (a camera's), else ``""``."""
    if all(p.photos is None for p in solution.uavs):
        return ""
    count = sum(len(shot) for p in solution.uavs for shot in (p.photos or ()))
    return f" inside {count} recorded photos"


def format_verification(report: Verification, solution: Solution) -> str:
    if report.valid:
        return (("valid" if report.incomplete is None else
                 f"valid, incomplete ({report.incomplete})")
                + f": {len(solution.uavs)} UAVs, {solution.viewpoint_count} viewpoints, "
                f"{report.total_length:.1f} m flown; {report.seen} of {report.coverable} "
                f"coverable targets seen" + _photos(solution)
                + f" ({report.uncoverable} of {report.targets} uncoverable); "
                f"hidden along every segment ({report.segments} segments, every point checked, "
                "the margin held) and in the corridor"
                + (f", in every world within {report.worlds} (sampled where docs/design.md §18 "
                   "says)" if report.worlds else "")
                + ("" if report.makespan_s is None else
                   f"; sorties within the fleet's limits, makespan {clock(report.makespan_s)}"))
    lines = [f"invalid: {len(report.violations)} violation"
             f"{'s' if len(report.violations) != 1 else ''}"]
    lines += [f"- {v.message}" for v in report.violations]
    return "\n".join(lines)


def cmd_verify(args: argparse.Namespace) -> int:
    instance, solution = read_pair(args, "verify")
    report = verify_solution(instance, solution, uavs=args.uavs,
                             check_digest=not args.any_instance)
    print(format_verification(report, solution))
    return EXIT_OK if report.valid else EXIT_INVALID
