"""``pdv``: the paper's coupled greedy (Mohan et al., §III.B–D, Listing 1), and its sortie version.

Two paths, one per kind of instance, sharing the greedy's phases and ranking:

* :mod:`solvers.pdv.greedy` — the paper's problem: spread-out start points, then allocation by
  ``V^alpha / dd^(1-alpha)`` with edge-breaking insertion into open paths
  (:mod:`solvers.pdv.route`); on bounded distance rows the picks are proven to be the full
  rows' (:mod:`solvers.pdv.bounded`).
* :mod:`solvers.pdv.fleet` — an instance with a ``fleet`` section: the same greedy, inserting
  into each UAV's current sortie (:mod:`solvers.pdv.sortie`) within endurance, length and
  sortie count.

Without ``fleet`` the sortie code is never reached, and the plans are the paper's greedy's to
the last digit.
"""

from __future__ import annotations

from solvers.pdv.fleet import FleetRun
from solvers.pdv.greedy import GreedyRun
from tcover.solver import Capabilities, Param

__all__ = ["PDVSolver"]


class PDVSolver:
    """The paper's coupled per-distance-visibility greedy (see the package docstring)."""

    name = "pdv"
    description = ("coupled greedy of the paper: spread-out start points, then allocation by "
                   "V^alpha / dd^(1-alpha) with edge-breaking insertion; with a fleet, into "
                   "sorties within their endurance")
    capabilities = Capabilities(cones=True, starts=True, exact=False, launch=True, returns=True,
                                endurance=True, sorties=True, makespan=True)
    parameters = (
        Param("alpha", float, 0.7, "coupling of visibility and distance in V^a / dd^(1-a)",
              0.0, 1.0),
        Param("beta", float, 0.22, "spread-out coupling in dd^(1-b) * V^b", 0.0, 1.0),
    )

    def available(self) -> bool:
        return True

    def solve(self, problem, uavs, params, seed, time_limit):
        if problem.missions:
            return FleetRun(problem, uavs, params, time_limit).run()
        return GreedyRun(problem, uavs, params, time_limit).run()
