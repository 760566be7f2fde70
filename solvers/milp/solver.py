"""The ``milp`` plug-in: :class:`MILPSolver`, and one solve of it (:class:`_MILPRun`)."""

from __future__ import annotations

from solvers.alns_search.kernels import KERNELS
from solvers.milp.fleet_run import FleetRun
from solvers.milp.model import cover_views
from solvers.milp.paths_run import PathsRun
from solvers.shared.cover import reduce_views
from tcover import deadline
from tcover.errors import InputError
from tcover.solver import Capabilities, Param, SolverResult, importable


class MILPSolver:
    """Exact covering paths with HiGHS: root cut loop, MILP, subtour re-solves."""

    name = "milp"
    description = ("exact: HiGHS MILP with subtour and covering cuts (root cut loop, re-solves "
                   "until no subtour); proven lower bound and gap")
    capabilities = Capabilities(cones=True, starts=True, exact=True, launch=True, returns=True,
                                endurance=True, sorties=True)
    #: The kernels of alns, whose plan is one of the first incumbents (compiled before the clock).
    kernels = (KERNELS,)
    parameters = (
        Param("cut_rounds", int, 1000, "at most this many rounds of the root cut loop", 0),
        Param("max_viewpoints", int, 400, "refuse models with more viewpoints than this", 1),
        Param("mip_rel_gap", float, 1e-7, "relative gap at which HiGHS stops", 0.0, 1.0),
    )

    def available(self) -> bool:
        return importable("highspy")

    def solve(self, problem, uavs, params, seed, time_limit):
        return _MILPRun(problem, uavs, params, seed, time_limit).run()


class _MILPRun(PathsRun, FleetRun):
    """One solve.  The time limit bounds all of it (:mod:`tcover.deadline`): the reductions,
    the heuristics' plans, the distance matrix, the root cut loop and the MILP.  A fleet with a
    limit or returns is solved by the fleet model (:class:`~solvers.milp.fleet_run.FleetRun`),
    anything else by the covering-path model (:class:`~solvers.milp.paths_run.PathsRun`)."""

    def run(self) -> SolverResult:
        with deadline.active(self.clock):
            return self._run()

    def _run(self) -> SolverResult:
        """Refuse too large a model, answer an instance with nothing to see, and send the
        rest to the fleet model or the covering-path model."""
        problem, uavs = self.problem, self.uavs
        views = cover_views(problem, uavs)
        n = int(views[3].sum())
        if n > self.params["max_viewpoints"]:  # refused before any work
            raise InputError("param max_viewpoints", f"milp: {n} viewpoints are more than "
                             f"{self.params['max_viewpoints']} (use a coarser candidates stride "
                             "or raise the parameter)")
        if not len(views[0]):
            self._count(reduce_views(problem, *views))
            return SolverResult([[] for _ in range(uavs)], "optimal", 0.0, self.stats)
        rules = problem.rules
        if rules.limited or rules.return_to_launch:
            return self._run_fleet(views)
        return self._run_paths(views)
