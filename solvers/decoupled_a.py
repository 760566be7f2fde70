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

The time limit bounds the whole run (:mod:`tcover.deadline`): the greedy cover and the guards'
distance rows check it, routing gets what remains as its time limit, and an interrupt stops
routing from its solution callback (``CancelSearch``; routing keeps the GIL, so it runs in this
thread).  When the deadline strikes before the distance rows of all guards are known, the plan
is the guards whose rows are known — the first ones the greedy chose, which see the most —
chained nearest-neighbour first per component, status ``time_limit``: a smaller plan, never one
whose geometry would need the rows the deadline did not allow.
"""

from __future__ import annotations

import signal
import threading
import time

import numpy as np

from solvers.guards import greedy_guards
from tcover import deadline
from tcover.deadline import DeadlineExpired
from tcover.solver import Capabilities, Param, SolverResult, importable

#: Integer scale of routing costs: millimetres.
SCALE = 1000


def route_guards(distances: np.ndarray, components: np.ndarray, uavs: int, *,
                 start_distances: np.ndarray | None = None,
                 start_components: np.ndarray | None = None, solutions: int = 200,
                 seconds: float = 10.0, seed: int = 0,
                 stop_when=None) -> tuple[list[list[int]] | None, dict]:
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
    stop_when
        A function polled at every solution; when it returns true the search stops
        (``CancelSearch``) with the best solution so far (``routing_stopped_by: "deadline"``).
        SIGINT stops it the same way, and is raised again once the search has returned.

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
    cancelled, hits = [], []

    def at_solution():
        if not cancelled and (hits or (stop_when is not None and stop_when())):
            cancelled.append(True)
            routing.CancelSearch()

    routing.AddAtSolutionCallback(at_solution)
    start = time.perf_counter()
    # Routing keeps the GIL: Python runs only in its callbacks, where an exception from a
    # signal handler (KeyboardInterrupt, the CLI's SIGTERM exception) would be lost.  So while
    # it runs, SIGINT and SIGTERM handled in Python only make a note, the callback cancels the
    # search, and the signals are raised again afterwards for the handlers they were meant for.
    saved = {}
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(signum)
            if callable(handler):  # not SIG_DFL or SIG_IGN (a bench worker ignores SIGINT)
                saved[signum] = signal.signal(signum, lambda num, frame: hits.append(num))
    try:
        solution = routing.SolveWithParameters(params)
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)
    for signum in dict.fromkeys(hits):
        signal.raise_signal(signum)
    elapsed = time.perf_counter() - start
    if solution is None:  # the time limit struck before a first solution
        return None, {"routing_seconds": elapsed,
                      "routing_stopped_by": "deadline" if cancelled else "time"}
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
             "routing_stopped_by": "deadline" if cancelled else
             "time" if elapsed >= seconds * 0.98 else "solutions"}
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
        clock = deadline.current().within(time_limit)
        with deadline.active(clock):
            return self._solve(problem, uavs, params, seed, clock)

    def _solve(self, problem, uavs, params, seed, clock):
        start = time.perf_counter()
        coverage = problem.coverage_for(uavs)
        cands = problem.candidates
        allowed = np.isin(cands.component, coverage.active_components)
        guards, unseen = greedy_guards(problem, coverage.coverable, allowed)
        guard_seconds = time.perf_counter() - start
        stats = {"guards": len(guards), "guard_seconds": guard_seconds, "unseen_left": unseen}
        cut = unseen > 0 and clock.expired()  # the greedy stopped early
        if not guards:
            status = "time_limit" if cut else "feasible" if not unseen else "infeasible"
            return SolverResult([[] for _ in range(uavs)], status, statistics=stats)
        nodes = cands.graph_node[guards]
        starts = problem.start_nodes
        clock.note(f"decoupled-a: distance rows of {len(guards)} guards")
        try:
            if cut:
                raise DeadlineExpired
            d = problem.distances.site_rows(nodes)[:, guards]
            extra = {}
            if starts is not None:
                extra = {"start_distances": problem.distances.site_rows(starts)[:, guards],
                         "start_components": np.array([problem.graph.component_of(s)
                                                       for s in starts])}
        except DeadlineExpired:
            return self._known_rows_plan(problem, uavs, guards, stats)
        budget = float(params["max_seconds"])
        remaining = clock.remaining()
        limited = remaining < budget
        budget = min(budget, remaining)
        clock.note("decoupled-a: routing")
        routes, route_stats = route_guards(d, cands.component[guards], uavs,
                                           solutions=params["solutions"], seconds=budget,
                                           seed=seed, stop_when=clock.expired, **extra)
        stats.update(route_stats)
        status = "feasible" if not unseen else "infeasible"
        if (limited and route_stats["routing_stopped_by"] == "time") \
                or route_stats["routing_stopped_by"] == "deadline":
            status = "time_limit"
        if routes is None:
            routes = chain_routes(d, cands.component[guards], uavs, extra.get("start_components"))
            stats["routing_fallback"] = "nearest-neighbour chains"
        return SolverResult([[guards[g] for g in route] for route in routes], status,
                            statistics=stats)

    @staticmethod
    def _known_rows_plan(problem, uavs, guards, stats) -> SolverResult:
        """The plan when the deadline struck before every guard's row: the guards with known
        rows, chained per component (see the module docstring)."""
        cands, oracle = problem.candidates, problem.distances
        known = [g for g in guards if oracle.has_site_row(cands.graph_node[g])]
        stats.update(routing_fallback="deadline before the guards' distances",
                     guards_routed=len(known))
        if not known:
            return SolverResult([[] for _ in range(uavs)], "time_limit", statistics=stats)
        d = oracle.site_rows(cands.graph_node[known])[:, known]  # cached: computes nothing
        start_components = None
        if problem.start_nodes is not None:
            start_components = np.array([problem.graph.component_of(s)
                                         for s in problem.start_nodes])
        routes = chain_routes(d, cands.component[known], uavs, start_components)
        return SolverResult([[known[g] for g in route] for route in routes], "time_limit",
                            statistics=stats)
