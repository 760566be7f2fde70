"""Solving a fleet instance: the fleet model (:mod:`solvers.milp.fleet_model`), and when the
limits keep every plan from seeing all of ``S_c``, the partial model.

``pdv``'s sorties (and ``decoupled-a``'s, ``decoupled-b``'s) are the fallback and the candidates
for the first incumbent; every answer is flown by the library (:mod:`tcover.model.missions`) and
re-checked against the limits before it is returned.  The limits are the fleet's own; should
the optimum of the model break one as flown (rounding at the limit), the model is solved again
with the limits less :data:`~solvers.milp.fleet_data.LIMIT_SLACK_REL` and
:data:`~solvers.milp.fleet_data.LIMIT_SLACK_ABS`.
"""

from __future__ import annotations

import time

import numpy as np

from solvers.decoupled_a import DecoupledASolver
from solvers.decoupled_b import DecoupledBSolver
from solvers.milp.fleet_data import (
    LIMIT_SLACK_ABS,
    LIMIT_SLACK_REL,
    FleetData,
    fleet_data,
    partial_views,
    visitable_viewpoints,
)
from solvers.milp.fleet_layout import FleetModel
from solvers.milp.fleet_model import build_fleet_model, carry_cuts
from solvers.milp.fleet_plans import feasible_values, fleet_sorties, fleet_values
from solvers.milp.highs_run import HighsRun, highs_solution
from solvers.milp.model import add_distances, add_row
from solvers.pdv import PDVSolver
from solvers.shared.cover import CoverData, reduce_views
from solvers.shared.highs import highspy_module
from tcover.deadline import DeadlineExpired
from tcover.model.coverage import coverable_by
from tcover.model.missions import mission_plan
from tcover.solver import SolverResult, needed_capabilities, resolve_params

#: What a sortie may exceed a limit by as :mod:`tcover.model.missions` flies it (relative, and
#: absolute seconds or metres): float rounding at a limit met exactly (the library refuses
#: only beyond ten times as much).
ROUNDING = 1e-10
#: HiGHS's feasibility and integrality tolerances on fleet models (big-M rows leak
#: ``M × tolerance``; the defaults would leak more than the limits' slack,
#: :data:`~solvers.milp.fleet_data.LIMIT_SLACK_ABS`).
FLEET_TOLERANCE = 1e-9


class FleetRun(HighsRun):
    """One solve of a fleet instance with a limit or returns."""

    def _fleet_plans(self) -> list[tuple[str, list[list[list[int]]]]]:
        """Plans of the heuristics that support this instance's fleet (``pdv`` first; each
        within the run's deadline), each checked against the limits as the library flies it:
        the fallback, and candidates for the first incumbent."""
        needs = [c for c, _ in needed_capabilities(self.problem.instance)]
        plans, errors = [], {}
        for solver, wanted in ((PDVSolver(), {"alpha": 0.7, "beta": 0.22}),
                               (DecoupledASolver(), {"solutions": 50, "max_seconds": 2.0}),
                               (DecoupledBSolver(), {})):
            if self.clock.expired():
                break
            if not solver.available() or not all(getattr(solver.capabilities, c, False)
                                                  for c in needs):
                continue
            name, params = solver.name, resolve_params(solver, wanted)
            try:
                result = solver.solve(self.problem, self.uavs, params, self.seed,
                                      self.clock.seconds())
            except DeadlineExpired:
                break
            except Exception as error:  # a heuristic's bug must not sink the exact solver
                errors[name] = f"{type(error).__name__}: {error}"
                continue
            sorties = result.sorties if result.sorties is not None else \
                [[r] if len(r) else [] for r in result.routes]
            if len(sorties) == self.uavs and self._within_limits(sorties) is not None:
                plans.append((name, [[[int(k) for k in s] for s in u if len(s)]
                                     for u in sorties]))
        if errors:
            self.stats["heuristic_errors"] = errors
        return plans

    def _within_limits(self, sorties) -> float | None:
        """The total length of a plan (candidate indices) as :mod:`tcover.model.missions` flies it,
        or ``None`` if a sortie breaks a limit or the count of sorties."""
        problem = self.problem
        fleet, starts = problem.rules, problem.start_nodes
        total = 0.0
        for u, uav in enumerate(sorties):
            uav = [s for s in uav if len(s)]
            if len(uav) > fleet.sorties:
                return None
            plan = mission_plan(problem, uav, None if starts is None else int(starts[u]))
            for sortie in plan.sorties:
                for limit, value in ((fleet.flight_limit, sortie.flight_time_s),
                                     (fleet.max_length, sortie.length)):
                    if limit is not None and value > limit * (1 + ROUNDING) + ROUNDING:
                        return None
            total += plan.length
        return total

    def _seen(self, sorties) -> int:
        """How many targets of ``S_c`` a plan (candidate indices) sees."""
        coverage = self.problem.coverage_for(self.uavs)
        visited = np.array(sorted({int(k) for u in sorties for s in u for k in s}),
                           dtype=np.int64)
        return int((coverable_by(self.problem.visibility, self.problem.candidates, visited)
                    & coverage.coverable).sum())

    def _fleet_stopped(self, plans, where: str) -> SolverResult:
        """The best heuristic plan (most seen, then shortest), or nothing, status
        ``time_limit``: the deadline struck before the model had a plan of its own."""
        self.stats.update(stopped_in=where, seconds=time.perf_counter() - self.start)
        best = self._best_plan(plans)
        if best is None:
            return SolverResult.of_sorties([[] for _ in range(self.uavs)], "time_limit",
                                           statistics=self.stats)
        self.stats["fallback"] = best[0]
        return SolverResult.of_sorties(best[1], "time_limit", statistics=self.stats)

    def _best_plan(self, plans):
        """The ``(name, plan)`` of ``plans`` that sees most, then is shortest; ``None`` if
        there is none."""
        scored = [(-self._seen(p), self._within_limits(p), k) for k, (_, p) in enumerate(plans)]
        if not scored:
            return None
        return plans[min(scored)[2]]

    def _to_model(self, data: CoverData, plan) -> list | None:
        """A plan in model indices, or ``None`` if it flies a candidate the model dropped."""
        index = {int(c): k for k, c in enumerate(data.cand)}
        if any(int(k) not in index for u in plan for s in u for k in s):
            return None
        return [[[index[int(k)] for k in s] for s in u] for u in plan]

    def _to_candidates(self, data: CoverData, plan) -> list:
        """A plan in candidate indices."""
        return [[[int(data.cand[k]) for k in s] for s in u] for u in plan]

    def _fleet_solve(self, model: FleetModel, incumbent: np.ndarray | None, stage: str):
        """One HiGHS MILP solve of a fleet model from ``incumbent``; returns ``(status, values
        or None)``."""
        h = model.h
        self._limit_highs(h)
        if incumbent is not None:
            h.setSolution(highs_solution(incumbent))
        self.clock.note(f"milp: HiGHS MILP ({stage})")
        self._highs_run(h)
        self.stats["mip_solves"] = self.stats.get("mip_solves", 0) + 1
        info = h.getInfo()
        highspy = highspy_module()
        feasible = info.primal_solution_status == highspy.SolutionStatus.kSolutionStatusFeasible
        values = np.array(h.getSolution().col_value) if feasible else None
        return h.getModelStatus(), values

    def _fleet_options(self, h) -> None:
        """HiGHS's MILP options for a fleet model (tolerances: :data:`FLEET_TOLERANCE`)."""
        h.setOptionValue("presolve", "off")
        h.setOptionValue("mip_rel_gap", float(self.params["mip_rel_gap"]))
        h.setOptionValue("mip_abs_gap", 1e-6)
        h.setOptionValue("random_seed", int(self.seed) % 2**31)
        h.setOptionValue("mip_feasibility_tolerance", FLEET_TOLERANCE)
        h.setOptionValue("primal_feasibility_tolerance", FLEET_TOLERANCE)

    def _run_fleet(self, views) -> SolverResult:
        """A fleet instance with a limit or returns: the fleet model, and when the limits
        keep it from seeing all of ``S_c``, the partial model (most seen, then shortest).
        The limits are the fleet's own; should the optimum of the model break one as the
        library flies it (rounding at the limit), the model is solved again with the limits
        less :data:`LIMIT_SLACK_REL` and :data:`LIMIT_SLACK_ABS`."""
        problem, uavs = self.problem, self.uavs
        plans = self._fleet_plans()
        if self.clock.expired():
            return self._fleet_stopped(plans, "heuristics")
        try:
            data = self._count(reduce_views(problem, *views))
            self.clock.note(f"milp: distance rows of {data.n} viewpoints")
            add_distances(problem, data)
            exact = fleet_data(problem, data, uavs)
        except DeadlineExpired:
            return self._fleet_stopped(plans, "distances")
        outcome = self._fleet_slack(data, exact, plans, problem.coverage_for(uavs).n_coverable)
        if outcome != "infeasible":
            return outcome
        self.stats["full_coverage"] = "infeasible within the fleet's limits"
        # Most often the limits only keep some viewpoints out of every sortie: then the plans
        # that see most see exactly what the others see, and the same model finds the
        # shortest of them.
        try:
            reach = self._reachable_views(views, data, exact)
        except DeadlineExpired:
            return self._fleet_stopped(plans, "distances")
        if reach is not None:
            rdata, count = reach
            record = {"coverage_proven": True, "targets_seen": count, "length_proven": False,
                      "model": "the targets some sortie can see"}
            self.stats["partial"] = record
            if not rdata.n or not rdata.normal:
                record["length_proven"] = True
                return SolverResult.of_sorties([[] for _ in range(uavs)], "partial",
                                               statistics=self.stats)
            outcome = self._fleet_slack(rdata, fleet_data(problem, rdata, uavs), plans, count,
                                        record)
            if outcome != "infeasible":
                return outcome
            del self.stats["partial"]
        return self._run_partial(views, plans)

    def _fleet_slack(self, data: CoverData, exact: FleetData, plans, need: int,
                     record: dict | None = None):
        """:meth:`_fleet_exact` with the fleet's limits, then, should its optimum break one
        as flown, with the limits less the slack."""
        for slack in (False, True):
            fd = exact if not slack else fleet_data(self.problem, data, self.uavs, slack=True)
            outcome = self._fleet_exact(fd, data, plans, slack, need, record)
            if outcome != "retry":
                return outcome
            self.stats["limit_slack"] = [LIMIT_SLACK_REL, LIMIT_SLACK_ABS]
        return self._fleet_stopped(plans, "checking")

    def _reachable_views(self, views, data: CoverData, fd: FleetData):
        """The covering data of the targets that viewpoints some sortie can visit see, and
        how many targets of ``S_c`` they are; ``None`` if that is all of them."""
        problem = self.problem
        targets, normal, partial, keep = views
        ok = np.zeros(problem.candidates.count, bool)
        ok[data.cand[visitable_viewpoints(fd)]] = True
        seen = coverable_by(problem.visibility, problem.candidates, np.flatnonzero(ok))
        chosen = seen[targets]
        if chosen.all():
            return None
        normal = normal[:, chosen] & ok[:, None]
        partial = partial[:, chosen] & ok[:, None]
        keep = normal.any(axis=1) | partial.any(axis=1)
        rdata = reduce_views(problem, targets[chosen], normal, partial, keep)
        add_distances(problem, rdata)
        return rdata, int(chosen.sum())

    def _fleet_exact(self, fd: FleetData, data: CoverData, plans, slack: bool, need: int,
                     record: dict | None = None):
        """Solve the fleet model: a result, or ``"infeasible"`` (no plan within the limits
        sees all of its targets), or ``"retry"`` (its optimum broke a limit as flown).  A plan
        must see ``need`` targets of ``S_c`` to be an incumbent; with ``record`` the model
        is that of the targets some sortie can see, and its optimum is ``partial``."""
        highspy = highspy_module()
        model = build_fleet_model(fd)
        h = model.h
        if model.hopeless:  # a target's only viewpoint is beyond every sortie
            return "infeasible"
        self.stats["fleet_model"] = {"case": fd.case, "limits": [r.name for r in fd.resources],
                                     "sorties_per_uav": fd.sorties}
        self.stats.update(columns=h.getNumCol(), rows=h.getNumRow())
        incumbent, best_len = self._fleet_incumbent(model, data, plans, need)
        if self.clock.expired():
            return self._fleet_stopped(plans, "model")
        lower = self._fleet_root_bound(fd, model, data, best_len)
        self._fleet_options(h)
        status, values = None, None
        if not self.clock.expired():
            status, values = self._fleet_solve(model, incumbent, "fleet")
            info = h.getInfo()
            if info.mip_dual_bound > -np.inf:
                lower = max(lower, float(info.mip_dual_bound))
        if status == highspy.HighsModelStatus.kInfeasible:
            return "infeasible"
        proven = status == highspy.HighsModelStatus.kOptimal
        best = None
        if values is not None:
            best, broke = self._flown_plan(model, data, values)
            if broke and proven and not slack:
                return "retry"
            proven = proven and best is not None
        if best is None and incumbent is not None:
            best = self._to_candidates(data, fleet_sorties(model, incumbent))
        self.stats["seconds"] = time.perf_counter() - self.start
        if best is None:
            return self._fleet_stopped(plans, self.stats.get("stopped_in", "highs"))
        return self._fleet_result(best, lower, proven, record)

    def _fleet_incumbent(self, model: FleetModel, data: CoverData, plans, need: int):
        """The shortest of the heuristic ``plans`` that see ``need`` targets and keep every row
        of ``model``, as column values, and its length (``None, inf`` if none does)."""
        incumbent, best_len, source = None, np.inf, None
        for name, plan in plans:
            if self._seen(plan) < need:
                continue
            mine = self._to_model(data, plan)
            values = None if mine is None else fleet_values(model, mine)
            if values is not None and feasible_values(model.h, values):
                length = float(model.objective @ values)
                if length < best_len - 1e-9:
                    incumbent, best_len, source = values, length, name
        if source is not None:
            self.stats["first_incumbent"] = {"solver": source, "length": best_len}
        return incumbent, best_len

    def _fleet_root_bound(self, fd: FleetData, model: FleetModel, data: CoverData,
                          upper: float) -> float:
        """The root cut loop on the routing skeleton first (its LP re-solves fast), then on
        the full ``model`` with the skeleton's cuts; returns the LP bound."""
        self.clock.note("milp: root cut loop (HiGHS LP, routing skeleton)")
        skeleton = build_fleet_model(fd, skeleton=True)
        lower = self._root_cut_loop(skeleton, data, upper)
        self.stats["skeleton"] = {"bound": lower, "rounds": self.stats.get("cut_rounds"),
                                  "stopped_by": self.stats.get("root_stopped_by"),
                                  "cuts": carry_cuts(skeleton, model)}
        del skeleton  # its HiGHS model is done with: free it before the full model's loop
        if not self.clock.expired():
            self.clock.note("milp: root cut loop (HiGHS LP, fleet model)")
            lower = max(lower, self._root_cut_loop(model, data, upper))
        self.stats["root_bound"] = lower
        return lower

    def _flown_plan(self, model: FleetModel, data: CoverData, values: np.ndarray):
        """The sorties (candidate indices) of the MILP's ``values``, or ``None`` when they do
        not make sorties or break a limit as flown (the reason in ``stats["rejected"]``); and
        whether they broke a limit."""
        try:
            best = self._to_candidates(data, fleet_sorties(model, values))
        except ValueError as error:
            self.stats["rejected"] = str(error)
            return None, False
        if self._within_limits(best) is None:
            self.stats["rejected"] = "the MILP's plan broke a limit as flown"
            return None, True
        return best, False

    def _fleet_result(self, best, lower: float, proven: bool, record: dict | None):
        """The result of the plan ``best`` (candidate indices) with the bound ``lower``: with
        ``record`` (the model of the targets some sortie can see) status ``partial`` and the
        bound in the record only."""
        length = self._within_limits(best)
        bound = min(lower, length) if (lower > 0 or proven) else None
        if record is not None:  # the shortest of the plans that see most: no bound claimed
            record["length_proven"] = proven
            if bound is not None:
                record["length_bound"] = bound
            return SolverResult.of_sorties(best, "partial" if proven else "time_limit",
                                           statistics=self.stats)
        return SolverResult.of_sorties(best, "optimal" if proven else "time_limit",
                                       lower_bound=bound, statistics=self.stats)

    def _run_partial(self, views, plans) -> SolverResult:
        """The limits keep every plan from seeing all of ``S_c`` (the fleet model is
        infeasible): first the most targets any plan within the limits sees, then the
        shortest plan that sees that many.  Status ``partial`` when both are proven,
        ``time_limit`` otherwise; no lower bound either way (the length bound at that coverage
        is in the statistics as ``partial.length_bound``)."""
        problem, uavs = self.problem, self.uavs
        try:
            data, weights = partial_views(problem, *views)
            add_distances(problem, data)
            exact = fleet_data(problem, data, uavs)
        except DeadlineExpired:
            return self._fleet_stopped(plans, "partial model")
        for slack in (False, True):
            fd = exact if not slack else fleet_data(problem, data, uavs, slack=True)
            fd.weights = weights
            outcome = self._partial_exact(fd, data, plans, slack)
            if outcome != "retry":
                return outcome
            self.stats["limit_slack"] = [LIMIT_SLACK_REL, LIMIT_SLACK_ABS]
        return self._fleet_stopped(plans, "checking")

    def _partial_exact(self, fd: FleetData, data: CoverData, plans, slack: bool):
        """Solve the partial model: the most targets seen, then (once that is proven) the
        shortest plan that sees as many; a result, or ``"retry"`` (the plan broke a limit as
        flown)."""
        highspy = highspy_module()
        model = build_fleet_model(fd, partial=True)
        h = model.h
        self._fleet_options(h)
        ncol = h.getNumCol()
        seen_cost = np.zeros(ncol)
        seen_cost[model.seen] = -fd.weights
        h.changeColsCost(ncol, np.arange(ncol, dtype=np.int32), seen_cost)
        h.setOptionValue("mip_abs_gap", 0.5)  # the count is an integer
        start = self._most_seen_start(model, data, plans, seen_cost)
        record = {"coverage_proven": False, "length_proven": False}
        self.stats["partial"] = record
        status, values = None, None
        if not self.clock.expired():
            status, values = self._fleet_solve(model, start, "most seen")
        if values is None:
            values = start
        if values is None:
            return self._fleet_stopped(plans, self.stats.get("stopped_in", "partial model"))
        most = int(round(float(-seen_cost @ values)))
        record["coverage_proven"] = status == highspy.HighsModelStatus.kOptimal
        record["targets_seen"] = most
        final = values
        if record["coverage_proven"] and not self.clock.expired():
            final = self._shortest_seeing(model, values, most, record)
        return self._partial_result(model, data, final, plans, slack, record)

    def _most_seen_start(self, model: FleetModel, data: CoverData, plans, seen_cost):
        """The heuristic plan that keeps every row of the partial ``model`` and sees most
        (``-seen_cost`` the targets per column), as column values; ``None`` if none does."""
        start, best_seen = None, -1.0
        for _, plan in plans:
            mine = self._to_model(data, plan)
            values = None if mine is None else fleet_values(model, mine)
            if values is not None and feasible_values(model.h, values):
                seen = float(-seen_cost @ values)
                if seen > best_seen:
                    start, best_seen = values, seen
        return start

    def _shortest_seeing(self, model: FleetModel, values: np.ndarray, most: int,
                         record: dict) -> np.ndarray:
        """The shortest plan that sees ``most`` targets, from ``values`` (the partial model
        re-solved for length with that coverage a row); its proof and bound in ``record``."""
        highspy = highspy_module()
        h = model.h
        ncol = h.getNumCol()
        add_row(h, most - 0.5, highspy.kHighsInf, model.seen, model.fd.weights)
        h.changeColsCost(ncol, np.arange(ncol, dtype=np.int32), model.objective)
        h.setOptionValue("mip_abs_gap", 1e-6)
        status, shorter = self._fleet_solve(model, values, "shortest at that coverage")
        record["length_proven"] = status == highspy.HighsModelStatus.kOptimal
        bound = h.getInfo().mip_dual_bound
        if np.isfinite(bound):
            record["length_bound"] = float(bound)
        return shorter if shorter is not None else values

    def _partial_result(self, model: FleetModel, data: CoverData, final: np.ndarray, plans,
                        slack: bool, record: dict):
        """The result of the partial model's ``final`` values, checked as flown: status
        ``partial`` when coverage and length are proven, ``time_limit`` otherwise."""
        try:
            best = self._to_candidates(data, fleet_sorties(model, final))
        except ValueError as error:
            self.stats["rejected"] = str(error)
            return self._fleet_stopped(plans, "decoding")
        length = self._within_limits(best)
        if length is None:
            self.stats["rejected"] = "the MILP's plan broke a limit as flown"
            return "retry" if not slack else self._fleet_stopped(plans, "checking")
        self.stats["seconds"] = time.perf_counter() - self.start
        proven = record["coverage_proven"] and record["length_proven"]
        if "length_bound" in record:
            record["length_bound"] = min(record["length_bound"], length)
        return SolverResult.of_sorties(best, "partial" if proven else "time_limit",
                                       statistics=self.stats)
