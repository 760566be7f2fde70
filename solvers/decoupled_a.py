"""``decoupled-a``: the paper's method A — guards first, then routes (paper §I, §IV.A, §IV.D).

1. A greedy guard set for all of ``S_c`` (:func:`~solvers.guards.greedy_guards`).
2. An open-path multi-TSP over the guards for ``m`` UAVs minimising the sum of lengths, with
   OR-Tools routing: a dummy depot joined to every guard by zero-cost arcs gives each UAV a
   free start and end; distances are the hidden flight distances in millimetres (integers);
   arcs between guards of different flight-graph components are removed, so no UAV crosses
   one.  ``PATH_CHEAPEST_ARC`` builds the first solution and guided local search improves it.

With start positions each UAV's route begins at its start node (a vehicle start) and ends
anywhere (zero-cost arcs to the depot as the common end).  With ``m = 1`` and viewing cones this
is the paper's adaptation of Danner & Kavraki's inspection planner, randomisation removed
(Table 2).

Guided local search never stops by itself.  It stops after ``solutions`` solutions, which makes
the run deterministic, or when the time limit (or ``max_seconds``) strikes first — then the
status is ``time_limit`` and the result depends on the machine's speed.  The seed permutes the
order in which guards enter the model, so different seeds explore differently.
"""

from __future__ import annotations

import time

import numpy as np

from solvers.guards import greedy_guards
from tcover.solver import Capabilities, Param, SolverResult, importable

#: Integer scale of routing costs: millimetres.
SCALE = 1000


def route_guards(distances: np.ndarray, components: np.ndarray, uavs: int, *,
                 start_distances: np.ndarray | None = None,
                 start_components: np.ndarray | None = None, solutions: int = 200,
                 seconds: float = 10.0, seed: int = 0) -> tuple[list[list[int]] | None, dict]:
    """Open paths over ``n`` guards for ``uavs`` vehicles minimising the summed length.

    Parameters
    ----------
    distances
        ``(n, n)`` guard-to-guard flight distances in metres (``inf`` across components).
    components
        ``(n,)`` component of each guard.
    uavs
        Number of vehicles.
    start_distances, start_components
        With start positions: ``(uavs, n)`` distances from each start to each guard, and each
        start's component.
    solutions, seconds
        Stop guided local search after this many solutions or seconds, whichever first.
    seed
        Permutes the guards' order in the model.

    Returns
    -------
    routes, statistics
        Guard indices per vehicle in visiting order (``None`` if the time ran out before a
        first solution), and figures of the search.
    """
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = len(distances)
    order = np.random.default_rng(seed).permutation(n)
    with_starts = start_distances is not None
    # Nodes: 0 the depot (free end, and free start without start positions), 1..n the guards
    # in permuted order, then one node per start.
    n_nodes = 1 + n + (uavs if with_starts else 0)
    cost = np.zeros((n_nodes, n_nodes), dtype=np.int64)
    finite = np.isfinite(distances)
    scaled = np.where(finite, np.round(np.where(finite, distances, 0) * SCALE), 0).astype(np.int64)
    cost[1:n + 1, 1:n + 1] = scaled[np.ix_(order, order)]
    if with_starts:
        sd = start_distances[:, order]
        cost[n + 1:, 1:n + 1] = np.where(np.isfinite(sd), np.round(np.where(np.isfinite(sd), sd, 0)
                                                                    * SCALE), 0).astype(np.int64)
        manager = pywrapcp.RoutingIndexManager(n_nodes, uavs, [n + 1 + v for v in range(uavs)],
                                               [0] * uavs)
    else:
        manager = pywrapcp.RoutingIndexManager(n_nodes, uavs, 0)
    routing = pywrapcp.RoutingModel(manager)
    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitMatrix(cost.tolist()))
    comp = components[order]
    for a in range(n):
        index = manager.NodeToIndex(a + 1)
        others = [manager.NodeToIndex(b + 1) for b in range(n) if b != a and comp[b] != comp[a]]
        if others:
            routing.NextVar(index).RemoveValues(others)
    if with_starts:
        for v in range(uavs):
            start = routing.Start(v)
            foreign = [manager.NodeToIndex(b + 1) for b in range(n)
                       if comp[b] != start_components[v]]
            if foreign:
                routing.NextVar(start).RemoveValues(foreign)
            for b in np.flatnonzero(comp != start_components[v]):
                routing.VehicleVar(manager.NodeToIndex(int(b) + 1)).RemoveValue(v)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    params.solution_limit = int(solutions)
    params.time_limit.FromMilliseconds(max(1, int(seconds * 1000)))
    start = time.perf_counter()
    solution = routing.SolveWithParameters(params)
    elapsed = time.perf_counter() - start
    if solution is None:  # the time limit struck before a first solution
        return None, {"routing_seconds": elapsed, "routing_stopped_by": "time"}
    routes = []
    for v in range(uavs):
        index, route = routing.Start(v), []
        while not routing.IsEnd(index):
            node = manager.IndexToNode(index)
            if 1 <= node <= n:
                route.append(int(order[node - 1]))
            index = solution.Value(routing.NextVar(index))
        routes.append(route)
    stats = {"routing_objective_m": solution.ObjectiveValue() / SCALE,
             "routing_seconds": elapsed,
             "routing_stopped_by": "time" if elapsed >= seconds * 0.98 else "solutions"}
    return routes, stats


def chain_routes(distances: np.ndarray, components: np.ndarray, uavs: int,
                 start_components: np.ndarray | None = None) -> list[list[int]]:
    """A quick plan when routing had no time: per component, one vehicle chains its guards
    nearest-neighbour first (from the first guard)."""
    routes: list[list[int]] = [[] for _ in range(uavs)]
    for c in dict.fromkeys(components.tolist()):
        if start_components is not None:
            vehicle = int(np.flatnonzero(start_components == c)[0])
        else:
            vehicle = next(v for v, r in enumerate(routes) if not r)
        left = [int(g) for g in np.flatnonzero(components == c)]
        route = [left.pop(0)]
        while left:
            route.append(left.pop(int(np.argmin(distances[route[-1], left]))))
        routes[vehicle] = route
    return routes


class DecoupledASolver:
    """Method A of the paper: greedy guard set, then OR-Tools open-path multi-TSP."""

    name = "decoupled-a"
    description = ("method A: greedy guard set for S_c, then an open-path multi-TSP over the "
                   "guards with OR-Tools routing")
    capabilities = Capabilities(cones=True, starts=True, exact=False)
    parameters = (
        Param("solutions", int, 200, "guided local search stops after this many solutions", 1),
        Param("max_seconds", float, 10.0, "and at the latest after this many seconds", 0.0),
    )

    def available(self) -> bool:
        return importable("ortools.constraint_solver.pywrapcp")

    def solve(self, problem, uavs, params, seed, time_limit):
        start = time.perf_counter()
        coverage = problem.coverage_for(uavs)
        cands = problem.candidates
        allowed = np.isin(cands.component, coverage.active_components)
        guards, unseen = greedy_guards(problem, coverage.coverable, allowed)
        guard_seconds = time.perf_counter() - start
        stats = {"guards": len(guards), "guard_seconds": guard_seconds, "unseen_left": unseen}
        if not guards:
            return SolverResult([[] for _ in range(uavs)], "feasible" if not unseen else
                                "infeasible", statistics=stats)
        nodes = cands.graph_node[guards]
        d = problem.distances.site_rows(nodes)[:, guards]
        budget = float(params["max_seconds"])
        limited = False
        if time_limit is not None:
            remaining = time_limit - (time.perf_counter() - start)
            limited = remaining < budget
            budget = min(budget, max(remaining, 0.0))
        extra = {}
        if problem.start_nodes is not None:
            extra = {"start_distances": problem.distances.site_rows(problem.start_nodes)[:, guards],
                     "start_components": np.array([problem.graph.component_of(s)
                                                   for s in problem.start_nodes])}
        routes, route_stats = route_guards(d, cands.component[guards], uavs,
                                           solutions=params["solutions"], seconds=budget,
                                           seed=seed, **extra)
        stats.update(route_stats)
        status = "feasible" if not unseen else "infeasible"
        if limited and route_stats["routing_stopped_by"] == "time":
            status = "time_limit"
        if routes is None:
            routes = chain_routes(d, cands.component[guards], uavs, extra.get("start_components"))
            stats["routing_fallback"] = "nearest-neighbour chains"
        return SolverResult([[guards[g] for g in route] for route in routes], status,
                            statistics=stats)
