"""``milp``: the multi-UAV covering-path problem solved exactly with HiGHS.

``docs/design.md`` §12.8 places it among the solvers.  Two models, one solver:

* the paper's **covering-path model** — viewpoints, edges or arcs between them, path ends,
  coverage rows, subtour and covering cuts:

  * :mod:`~solvers.milp.model`: its data (the views and the reductions that keep the optimum,
    the distances) and its HiGHS model;
  * :mod:`~solvers.milp.cuts`: the cut separation by max-flow/min-cut (the fleet model's too);
  * :mod:`~solvers.milp.routes`: from variable values to routes, and back;
  * :mod:`~solvers.milp.paths_run`: the solve — heuristic incumbents, root cut loop, MILP,
    subtour re-solves;

* the **fleet model**, beyond the paper — sorties from launch sites, returns, endurance and
  length limits, several sorties per UAV (``docs/design.md`` §14):

  * :mod:`~solvers.milp.fleet_data`: what sorties cost (the resources), the bounds that follow,
    the covering data of partial plans;
  * :mod:`~solvers.milp.fleet_layout`: its column layout, links by kind and row builder;
  * :mod:`~solvers.milp.fleet_model`: its HiGHS model — routing, open paths, labels — and
    :mod:`~solvers.milp.fleet_limits`: the limits' arrival values;
  * :mod:`~solvers.milp.fleet_plans`: from variable values to sorties, and back;
  * :mod:`~solvers.milp.fleet_run`: the solve — full coverage, then the partial model when the
    limits keep every plan from seeing all of ``S_c``;

* shared: :mod:`~solvers.milp.highs_run` (a solve's clock, statistics, HiGHS calls and the
  root cut loop) and :mod:`~solvers.milp.solver`, the plug-in (:class:`MILPSolver`) that sends
  an instance to one model or the other.
"""

from solvers.milp.solver import MILPSolver

__all__ = ["MILPSolver"]
