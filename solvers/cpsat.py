"""``cpsat``: a second, independent exact model with OR-Tools CP-SAT, to cross-check ``milp``.

Node 0 is a depot; ``add_multiple_circuit`` over the depot and the viewpoints makes every
circuit through the depot an open path (its depot arcs cost nothing).  A viewpoint left out is a
self-loop with the negation of its visit literal.  At most ``m`` arcs leave the depot.  Every
target of ``S_c`` is covered by ``add_bool_or`` over its normal viewers and its admissible
partial pairs (a pair literal implies both visits).  Arcs join viewpoints of one component only.
With start positions, each start is a mandatory node entered only from the depot, the depot
leads only to starts, and every circuit is start → viewpoints → depot.

Nothing is shared with ``milp`` but the built problem: no reductions, its own pair list, its own
decoding.  Costs are integers in micrometres, so the optimum of the rounded costs is within
``n`` micrometres of the true one; the reported lower bound subtracts that.  One search worker
and the seed make the run deterministic unless the time limit stops it.

The time limit bounds the whole run (:mod:`tcover.deadline`): ``pdv``'s plan (the hint, and the
answer when nothing better comes in time) is made first under it, then the distance rows and
the model, whose loops check it, then the search with what remains (``max_seconds`` caps the
search alone).  The search runs in a worker thread with ``catch_sigint_signal`` off — OR-Tools
would otherwise take over SIGINT and leave it at the kernel default afterwards — and this
thread stops it with ``stop_search`` when the deadline expires or Ctrl-C interrupts it.  Cut
before the search has a solution, the result is ``pdv``'s plan (status ``time_limit``, no
bound).
"""

from __future__ import annotations

import numpy as np

from solvers.pdv import PDVSolver
from tcover import deadline
from tcover.deadline import DeadlineExpired, wait_for
from tcover.model.visibility import azimuth_gap, azimuths
from tcover.solver import BOUND_SCOPE, Capabilities, Param, SolverResult, importable

SCALE = 10**6  # micrometres


def _pairs(problem, p: int, viewers: np.ndarray, opposite: float) -> list[tuple[int, int]]:
    vis, xyz = problem.visibility, problem.candidates.xyz
    if len(viewers) < 2:
        return []
    rep = len(viewers)
    az = azimuths(xyz[viewers], np.tile(vis.target_xyz[p], (rep, 1)),
                  np.tile(vis.tangent_u[p], (rep, 1)), np.tile(vis.tangent_v[p], (rep, 1)))
    return [(int(viewers[i]), int(viewers[j])) for i in range(rep) for j in range(i + 1, rep)
            if azimuth_gap(az[i], az[j]) > opposite]


class CPSATSolver:
    """Exact covering paths with CP-SAT (multiple circuit with optional nodes)."""

    name = "cpsat"
    description = ("exact: OR-Tools CP-SAT, multiple circuit through a depot with optional "
                   "viewpoints; an independent check of milp")
    capabilities = Capabilities(cones=True, starts=True, exact=True)
    parameters = (
        Param("max_seconds", float, 60.0, "stop after this many seconds (and --time-limit)", 0.0),
        Param("workers", int, 1, "search workers (1 is deterministic)", 1),
    )

    def available(self) -> bool:
        return importable("ortools.sat.python.cp_model")

    def solve(self, problem, uavs, params, seed, time_limit):
        clock = deadline.current().within(time_limit)
        with deadline.active(clock):
            return self._solve(problem, uavs, params, seed, clock)

    def _solve(self, problem, uavs, params, seed, clock):
        cands, vis = problem.candidates, problem.visibility
        coverage = problem.coverage_for(uavs)
        targets = np.flatnonzero(coverage.coverable)
        active = np.isin(cands.component, coverage.active_components)
        normal = vis.dense()[:, targets] & active[:, None]
        partial = (vis.dense(partial=True)[:, targets] & active[:, None]
                   if vis.cones is not None else np.zeros_like(normal))
        views = np.flatnonzero((normal | partial).any(axis=1))  # viewpoint k is candidate views[k]
        n = len(views)
        if not len(targets):
            return SolverResult([[] for _ in range(uavs)], "optimal", 0.0,
                                {"viewpoints": 0, "optimal_on": BOUND_SCOPE})
        clock.note("cpsat: pdv's plan (the hint)")
        hint = PDVSolver().solve(problem, uavs, {"alpha": 0.7, "beta": 0.22}, seed, None)
        stats = {"viewpoints": n}
        try:
            clock.check()
            clock.note(f"cpsat: distance rows and model, {n} viewpoints")
            model, succ, visit, pairs = self._model(problem, uavs, views, normal, partial,
                                                     targets, clock)
        except DeadlineExpired:
            stats["stopped_in"] = "model"
            return SolverResult(hint.routes, "time_limit", None, stats)
        return self._search(model, succ, visit, pairs, problem, uavs, params, seed, clock, views,
                            hint)

    @staticmethod
    def _model(problem, uavs, views, normal, partial, targets, clock):
        """The CP-SAT model (distance rows and loops check ``clock``)."""
        from ortools.sat.python import cp_model  # lazy: optional (available() checks it)

        cands, vis = problem.candidates, problem.visibility
        n = len(views)
        d = problem.distances.site_rows(cands.graph_node[views])[:, views]
        cost = np.round(np.where(np.isfinite(d), d, 0) * SCALE).astype(np.int64)
        comp = cands.component[views]
        starts = problem.start_nodes
        model = cp_model.CpModel()
        visit = [model.new_bool_var(f"y{k}") for k in range(n)]
        arcs, objective, succ = [], [], {}

        def arc(a, b, c):
            lit = model.new_bool_var(f"a{a}_{b}")
            arcs.append((a, b, lit))
            succ[(a, b)] = lit
            if c:
                objective.append(c * lit)
            return lit

        for k in range(n):
            if k % 16 == 0:
                clock.check()
            arcs.append((k + 1, k + 1, ~visit[k]))
            for j in range(n):
                if j != k and comp[j] == comp[k]:
                    arc(k + 1, j + 1, int(cost[k, j]))
            arc(k + 1, 0, 0)
        if starts is None:
            leave = [arc(0, k + 1, 0) for k in range(n)]
            model.add(sum(leave) <= uavs)
        else:
            srow = problem.distances.site_rows(starts)[:, views]
            for v, node in enumerate(starts):
                s = n + 1 + v
                arc(0, s, 0)
                model.add(succ[(0, s)] == 1)
                arc(s, 0, 0)
                for k in np.flatnonzero(comp == problem.graph.component_of(node)):
                    arc(s, int(k) + 1, int(round(srow[v, k] * SCALE)))
        model.add_multiple_circuit(arcs)
        opposite = vis.cones.opposite_deg if vis.cones is not None else 0.0
        index = {int(c): k for k, c in enumerate(views)}
        pair_lit: dict[tuple[int, int], object] = {}
        for t, p in enumerate(targets):
            if t % 1024 == 0:
                clock.check()
            lits = [visit[index[int(c)]] for c in np.flatnonzero(normal[:, t])]
            for a, b in _pairs(problem, p, np.flatnonzero(partial[:, t]), opposite):
                key = (index[a], index[b])
                if key not in pair_lit:
                    w = model.new_bool_var(f"w{key[0]}_{key[1]}")
                    model.add_implication(w, visit[key[0]])
                    model.add_implication(w, visit[key[1]])
                    pair_lit[key] = w
                lits.append(pair_lit[key])
            model.add_bool_or(lits)
        model.minimize(sum(objective))
        return model, succ, visit, (len(pair_lit), len(arcs))

    def _search(self, model, succ, visit, sizes, problem, uavs, params, seed, clock, views,
                hint):
        from ortools.sat.python import cp_model  # lazy: optional (available() checks it)

        n, starts = len(views), problem.start_nodes
        index = {int(c): k for k, c in enumerate(views)}
        self._hint(model, hint, visit, succ, index, starts, n)
        solver = cp_model.CpSolver()
        limit = min(float(params["max_seconds"]), clock.remaining())
        solver.parameters.max_time_in_seconds = max(limit, 0.001)
        solver.parameters.num_workers = int(params["workers"])
        solver.parameters.random_seed = int(seed) % 2**31
        solver.parameters.catch_sigint_signal = False
        clock.note("cpsat: CP-SAT search")
        stopped = []

        def stop():
            stopped.append(True)
            solver.stop_search()

        status = wait_for(lambda: solver.solve(model), stop, clock)
        stats = {"viewpoints": n, "pairs": sizes[0], "arcs": sizes[1],
                 "cp_status": solver.status_name(status), "wall_seconds": solver.wall_time,
                 "optimal_on": BOUND_SCOPE}
        if stopped:
            stats["stopped_in"] = "search"
        if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            if status == cp_model.INFEASIBLE:
                return SolverResult([[] for _ in range(uavs)], "infeasible", None, stats)
            stats["fallback"] = "pdv"
            return SolverResult(hint.routes, "time_limit", None, stats)
        routes = self._decode(solver, succ, views, n, uavs, starts)
        bound = max(solver.best_objective_bound / SCALE - n * 0.5 / SCALE, 0.0)
        return SolverResult(routes, "optimal" if status == cp_model.OPTIMAL else "time_limit",
                            bound, stats)

    @staticmethod
    def _decode(solver, succ, views, n, uavs, starts):
        chosen = [(a, b) for (a, b), lit in succ.items() if solver.boolean_value(lit)]
        nxt = {a: b for a, b in chosen if a != 0}  # the depot alone has several successors
        firsts = (sorted(b for a, b in chosen if a == 0) if starts is None
                  else [nxt.get(n + 1 + v, 0) for v in range(len(starts))])
        routes = []
        for node in firsts:
            route = []
            while 0 < node <= n:
                route.append(int(views[node - 1]))
                node = nxt[node]
            routes.append(route)
        return routes + [[] for _ in range(uavs - len(routes))]

    @staticmethod
    def _hint(model, result, visit, succ, index, starts, n):
        """pdv's plan as a solution hint (it speeds up the first incumbent)."""
        routes = [[index[k] for k in r if k in index] for r in result.routes]
        used = set()
        for v, route in enumerate(routes):
            chain = ([0] if starts is None else [0, n + 1 + v]) + [k + 1 for k in route] + [0]
            if starts is None and not route:
                continue
            used.update(zip(chain[:-1], chain[1:], strict=True))
        for key, lit in succ.items():
            model.add_hint(lit, key in used)
        visited = {k for r in routes for k in r}
        for k in range(n):
            model.add_hint(visit[k], k in visited)
