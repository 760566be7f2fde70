"""``tcover solvers``: the registered solvers, what each supports, and their parameters."""

from __future__ import annotations

import argparse

from tcover.cli.common import EXIT_OK
from tcover.registry import get_solver, solver_names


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
