"""The ``tcover`` command: a thin layer over the library.

Bad input never produces a traceback: it is refused with one line naming what is wrong and why,
and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from tcover.errors import InputError
from tcover.instance import read_instance
from tcover.problem import build_problem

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
                            progress=None if args.quiet else _stderr_progress)
    summary = problem.summary()
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(_format_info(summary, args.instance))
    return EXIT_OK


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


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
    info.set_defaults(func=cmd_info)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``tcover`` command; returns the exit status."""
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except InputError as exc:
        print(f"tcover: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("tcover: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
