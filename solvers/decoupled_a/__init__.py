"""``decoupled-a``: the paper's method A — guards first, then routes (paper §I, §IV.A, §IV.D).

Both paths choose a guard set for ``S_c`` (:mod:`solvers.decoupled_a.guard_set`) and route it
with OR-Tools (:mod:`solvers.decoupled_a.search`), one per kind of instance:

* :mod:`solvers.decoupled_a.paths` — the paper's problem: an open-path multi-TSP over the
  guards.
* :mod:`solvers.decoupled_a.fleet` — an instance with a ``fleet`` section: each UAV's sorties
  within endurance, length and sortie count, with battery swaps between them
  (:mod:`~solvers.decoupled_a.fleet_model`, :mod:`~solvers.decoupled_a.fleet_network`,
  :mod:`~solvers.decoupled_a.fleet_routing`).

Without ``fleet`` the sortie code is never reached, and the plans are the open paths' to the
last digit.
"""

from __future__ import annotations

from solvers.decoupled_a.fleet import solve_fleet
from solvers.decoupled_a.guard_set import GUARD_SETS
from solvers.decoupled_a.paths import solve_paths
from tcover import deadline
from tcover.solver import Capabilities, ChoiceParam, Param, importable

__all__ = ["DecoupledASolver"]


class DecoupledASolver:
    """Method A of the paper: greedy guard set, then OR-Tools open-path multi-TSP."""

    name = "decoupled-a"
    description = ("method A: greedy guard set for S_c, then an open-path multi-TSP over the "
                   "guards with OR-Tools routing")
    capabilities = Capabilities(cones=True, starts=True, exact=False, launch=True, returns=True,
                                endurance=True, sorties=True, makespan=True)
    parameters = (
        Param("solutions", int, 200, "guided local search stops after this many solutions", 1),
        Param("max_seconds", float, 10.0, "and at the latest after this many seconds", 0.0),
        ChoiceParam("guards", "greedy", "guard set: greedy (the paper's) or exact (the "
                    "smallest, cvxpy + HiGHS, at most 60 s and half the time limit)", GUARD_SETS),
    )

    def available(self) -> bool:
        return importable("ortools.constraint_solver.pywrapcp")

    def solve(self, problem, uavs, params, seed, time_limit):
        clock = deadline.current().within(time_limit)
        with deadline.active(clock):
            if problem.missions:
                return solve_fleet(problem, uavs, params, seed, clock)
            return solve_paths(problem, uavs, params, seed, clock)
