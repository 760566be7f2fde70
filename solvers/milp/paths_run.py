"""Solving the paper's covering-path model (:mod:`solvers.milp.model`).

A root cut loop on the LP relaxation (separate, add rows, re-solve), then the MILP, then
re-solving while the integer solution still has cycles that no path reaches (adding their subtour
cuts).  ``pdv`` runs first (the fallback); the best of its plan, ``decoupled-b``'s, a short
``decoupled-a``'s and ``alns``'s is the first incumbent (a MIP start), so a time limit always
returns a plan; an incumbent with cycles is repaired into real paths (cycles broken at their
longest edge, then paths joined cheapest first).  The lower bound is the larger of the cut loop's
LP bound and HiGHS's dual bound, both valid for the full problem.
"""

from __future__ import annotations

import time

import numpy as np

from solvers.alns import ALNSSolver
from solvers.decoupled_a import DecoupledASolver
from solvers.decoupled_b import DecoupledBSolver
from solvers.milp.cuts import add_cut, cycles_without_ends
from solvers.milp.highs_run import HighsRun, highs_solution
from solvers.milp.model import Model, add_distances, build_model
from solvers.milp.routes import routes_length, routes_of, values_of
from solvers.pdv import PDVSolver
from solvers.shared.cover import CoverData, reduce_views
from solvers.shared.highs import highspy_module
from tcover.deadline import DeadlineExpired
from tcover.solver import SolverResult, resolve_params


class PathsRun(HighsRun):
    """One solve of the covering-path model.  Cut before a covering plan exists, the run
    returns ``pdv``'s plan so far (status ``time_limit``, no bound); never ``infeasible`` for
    want of time."""

    def _run_paths(self, views) -> SolverResult:
        """Solve the instance whose views (:func:`~solvers.milp.model.cover_views`) are
        ``views``."""
        problem, uavs = self.problem, self.uavs
        # pdv first: its plan (whole or cut short) is the answer if nothing better comes in time.
        pdv = PDVSolver().solve(problem, uavs, {"alpha": 0.7, "beta": 0.22}, self.seed, None)
        if self.clock.expired():
            return self._stopped(pdv.routes, "pdv")
        try:
            data = self._count(reduce_views(problem, *views))
        except DeadlineExpired:
            return self._stopped(pdv.routes, "reductions")
        self.clock.note(f"milp: distance rows of {data.n} viewpoints")
        try:
            start_rows, start_comps = self._distances(data)
        except DeadlineExpired:
            return self._stopped(pdv.routes, "distances")
        incumbent, best_len, source = None, np.inf, None
        for name, routes in self._heuristic_routes(data, pdv):
            length = self._routes_length(routes, data, start_rows)
            if length < best_len - 1e-9:
                incumbent, best_len, source = routes, length, name
        if incumbent is None:  # only when the deadline cut pdv: the others need more time
            return self._stopped(pdv.routes, "heuristics")
        if self.clock.expired():  # the best heuristic plan, without a bound
            self.stats["first_incumbent"] = {"solver": source, "length": best_len}
            return self._stopped([[int(data.cand[k]) for k in r] for r in incumbent],
                                 "heuristics")
        model = build_model(data, uavs, start_rows, start_comps)
        h = model.h
        self.stats.update(columns=h.getNumCol(), rows=h.getNumRow())
        self.stats["first_incumbent"] = {"solver": source, "length": best_len}
        self.clock.note("milp: root cut loop (HiGHS LP)")
        lower = self._root_cut_loop(model, data, best_len)
        self.stats["root_bound"] = lower
        return self._solve_mip(model, data, start_rows, incumbent, best_len, lower)

    def _stopped(self, fallback: list[list[int]] | None, where: str) -> SolverResult:
        """The result when the deadline struck before a covering plan of the model's own: the
        fallback routes (candidate indices) or nothing."""
        self.stats.update(stopped_in=where, seconds=time.perf_counter() - self.start)
        routes = fallback if fallback is not None else [[] for _ in range(self.uavs)]
        return SolverResult([list(r) for r in routes], "time_limit", None, self.stats)

    def _distances(self, data: CoverData):
        """Fill in the viewpoints' distances; with start positions, the rows from the starts
        to the viewpoints and the starts' components (else ``None, None``)."""
        problem = self.problem
        add_distances(problem, data)
        if problem.start_nodes is None:
            return None, None
        start_rows = problem.distances.site_rows(problem.start_nodes)[:, data.cand]
        start_comps = np.array([problem.graph.component_of(s) for s in problem.start_nodes])
        return start_rows, start_comps

    def _solve_mip(self, model: Model, data: CoverData, start_rows, incumbent, best_len: float,
                   lower: float) -> SolverResult:
        """The MILP from ``incumbent`` (model indices, of length ``best_len``), re-solved with
        the subtour cuts of the cycles its solution holds until none is left; ``lower`` the
        root cut loop's bound."""
        highspy = highspy_module()
        h, uavs = model.h, self.uavs
        # No MIP presolve: on dense cut rows it takes long and does not check the time limit
        # (measured: 22 s past a 4 s limit), and without it the solves here were as fast.
        h.setOptionValue("presolve", "off")
        h.setOptionValue("mip_rel_gap", float(self.params["mip_rel_gap"]))
        h.setOptionValue("mip_abs_gap", 1e-6)
        h.setOptionValue("random_seed", int(self.seed) % 2**31)
        solves, proven, infeasible = 0, False, False
        # The MILP starts by solving the root LP again: with less time left than that took, it
        # could only overrun the limit, and the root bound stands.
        if not self.clock.expired() and self._left() < self._lp_seconds:
            self.stats.update(mip_skipped="less time left than one LP solve",
                              stopped_in="root cut loop")
        elif not self.clock.expired():
            self.clock.note("milp: HiGHS MILP")
        while not self.clock.expired() and "mip_skipped" not in self.stats:
            self._limit_highs(h)
            h.setSolution(highs_solution(values_of(model, incumbent, h.getNumCol())))
            self._highs_run(h)
            solves += 1
            status = h.getModelStatus()
            info = h.getInfo()
            if info.mip_dual_bound > -np.inf:
                lower = max(lower, float(info.mip_dual_bound))
            feasible = info.primal_solution_status == highspy.SolutionStatus.kSolutionStatusFeasible
            if not feasible:
                infeasible = status == highspy.HighsModelStatus.kInfeasible
                break
            values = np.array(h.getSolution().col_value)
            lost = cycles_without_ends(model, values)
            candidate = routes_of(model, data, values, uavs)
            length = self._routes_length(candidate, data, start_rows)
            if length < best_len - 1e-9:
                incumbent, best_len = candidate, length
            if not lost:
                proven = status == highspy.HighsModelStatus.kOptimal
                break
            for group in lost:
                inside = np.zeros(model.n, bool)
                inside[group] = True
                add_cut(model, inside, int(group[0]))
        self.stats.update(mip_solves=solves, cuts=dict(model.cuts),
                          seconds=time.perf_counter() - self.start)
        if infeasible and not proven:
            self.stats["highs_status"] = "infeasible"
        routes = [[int(data.cand[k]) for k in r] for r in incumbent]
        # The bound is HiGHS's (or the root LP's): optimal means within mip_rel_gap of it.
        bound = min(lower, best_len) if (lower > 0 or proven) else None
        return SolverResult(routes, "optimal" if proven else "time_limit", bound, self.stats)

    def _heuristic_routes(self, data: CoverData, pdv: SolverResult):
        """The covering plans of ``pdv`` (run before, with the run's deadline: it is the
        fallback), then ``decoupled-b``, a short ``decoupled-a`` and ``alns`` at its default
        budget but one start (one search: the other starts would take a share of the limit
        the proof needs) while time is left, in model indices: candidates for the first
        incumbent (an upper bound for reduced-cost fixing and for pruning: the closer it is to
        the optimum, the sooner the proof).  Plans that do not see all of ``S_c`` are
        skipped."""
        index = {int(c): k for k, c in enumerate(data.cand)}
        runs = [(DecoupledBSolver(), {}),
                (DecoupledASolver(), {"solutions": 50, "max_seconds": 2.0}),
                (ALNSSolver(), resolve_params(ALNSSolver(), {"starts": 1}))]
        results = [("pdv", pdv)]
        for solver, params in runs:
            if self.clock.expired():
                break
            results.append((solver.name, solver.solve(self.problem, self.uavs, params, self.seed,
                                                      self.clock.seconds())))
        for name, result in results:
            if result.status == "feasible" and all(k in index for r in result.routes for k in r):
                yield name, [[index[k] for k in r] for r in result.routes]

    def _routes_length(self, routes, data: CoverData, start_rows) -> float:
        """The length (metres) of routes in model indices, the legs from the starts
        included."""
        length = routes_length(routes, data.d)
        if start_rows is not None:
            length += sum(start_rows[v, r[0]] for v, r in enumerate(routes) if r)
        return length
