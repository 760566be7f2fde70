"""Method A on the paper's problem: guards first, then open paths (paper §I, §IV.A, §IV.D).

1. A greedy guard set for all of ``S_c`` (:func:`~solvers.shared.guards.greedy_guards`); with
   ``--param guards=exact`` the smallest one instead (:func:`~solvers.shared.guards.exact_guards`: a
   cvxpy model solved by HiGHS, at most 60 s and half of what the deadline leaves; unproven,
   HiGHS's incumbent if no larger than the greedy set, else the greedy set), recorded in the
   statistics as ``guard_set`` (``exact`` or ``greedy-fallback``), ``guards_optimal`` and
   ``guard_bound``.  The guards are ordered greedily over the set, so everything below —
   including the fleet case's guard weights — works unchanged.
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

import time

import numpy as np

from solvers.decoupled_a.guard_set import choose_guards
from solvers.decoupled_a.search import SCALE, run_search, search_parameters, stopped_by
from tcover.deadline import DeadlineExpired
from tcover.solver import SolverResult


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
        With start positions: ``(uavs, n)`` distances from each start to each guard (metres),
        and each start's component.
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
    from ortools.constraint_solver import pywrapcp  # lazy: optional (available() checks it)

    n = len(distances)
    order = np.random.default_rng(seed).permutation(n)
    cost = _arc_costs(distances, order, uavs, start_distances)
    if start_distances is not None:
        manager = pywrapcp.RoutingIndexManager(len(cost), uavs, [n + 1 + v for v in range(uavs)],
                                               [0] * uavs)
    else:
        manager = pywrapcp.RoutingIndexManager(len(cost), uavs, 0)
    routing = pywrapcp.RoutingModel(manager)
    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitMatrix(cost.tolist()))
    comp = components[order]
    _keep_within_components(routing, manager, comp)
    if start_distances is not None:
        _keep_starts_within_components(routing, manager, comp, start_components, uavs)
    params = search_parameters(solutions, seconds)
    solution, elapsed, cancelled = run_search(routing, params, stop_when)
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
             "routing_stopped_by": stopped_by(cancelled, elapsed, seconds)}
    return routes, stats


def _millimetres(metres: np.ndarray) -> np.ndarray:
    """Metres as integer millimetres, rounded (``inf`` → 0: such arcs are removed)."""
    finite = np.isfinite(metres)
    return np.where(finite, np.round(np.where(finite, metres, 0) * SCALE), 0).astype(np.int64)


def _arc_costs(distances: np.ndarray, order: np.ndarray, uavs: int,
               start_distances: np.ndarray | None) -> np.ndarray:
    """The routing nodes' arc costs in millimetres: node 0 the depot (free end, and free start
    without start positions), ``1..n`` the guards in ``order``, then one node per start."""
    n = len(distances)
    n_nodes = 1 + n + (uavs if start_distances is not None else 0)
    cost = np.zeros((n_nodes, n_nodes), dtype=np.int64)
    cost[1:n + 1, 1:n + 1] = _millimetres(distances)[np.ix_(order, order)]
    if start_distances is not None:
        cost[n + 1:, 1:n + 1] = _millimetres(start_distances[:, order])
    return cost


def _keep_within_components(routing, manager, comp: np.ndarray) -> None:
    """No arc between guards (routing nodes ``1..n``) of different components."""
    n = len(comp)
    for a in range(n):
        index = manager.NodeToIndex(a + 1)
        others = [manager.NodeToIndex(b + 1) for b in range(n) if b != a and comp[b] != comp[a]]
        if others:
            routing.NextVar(index).RemoveValues(others)


def _keep_starts_within_components(routing, manager, comp: np.ndarray,
                                   start_components: np.ndarray, uavs: int) -> None:
    """Each of the ``uavs`` vehicles visits only the guards of its start's component."""
    n = len(comp)
    for v in range(uavs):
        start = routing.Start(v)
        foreign = [manager.NodeToIndex(b + 1) for b in range(n)
                   if comp[b] != start_components[v]]
        if foreign:
            routing.NextVar(start).RemoveValues(foreign)
        for b in np.flatnonzero(comp != start_components[v]):
            routing.VehicleVar(manager.NodeToIndex(int(b) + 1)).RemoveValue(v)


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


def _start_components(problem) -> np.ndarray | None:
    """The flight-graph component of each UAV's start position (``None`` without them)."""
    if problem.start_nodes is None:
        return None
    return np.array([problem.graph.component_of(s) for s in problem.start_nodes])


def solve_paths(problem, uavs: int, params: dict, seed: int, clock) -> SolverResult:
    """Method A on an instance without a ``fleet`` (module docstring).

    Parameters
    ----------
    problem
        The problem.
    uavs
        Number of UAVs.
    params
        The solver's resolved parameters.
    seed
        Permutes the guards' order in the routing model.
    clock
        The run's :class:`~tcover.deadline.Deadline` (active).
    """
    start = time.perf_counter()
    coverage = problem.coverage_for(uavs)
    cands = problem.candidates
    allowed = np.isin(cands.component, coverage.active_components)
    guards, unseen, guard_stats = choose_guards(problem, coverage.coverable, allowed, params)
    guard_seconds = time.perf_counter() - start
    stats = {"guards": len(guards), "guard_seconds": guard_seconds, "unseen_left": unseen,
             **guard_stats}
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
                     "start_components": _start_components(problem)}
    except DeadlineExpired:
        return _known_rows_plan(problem, uavs, guards, stats)
    budget = min(float(params["max_seconds"]), clock.remaining())
    clock.note("decoupled-a: routing")
    routes, route_stats = route_guards(d, cands.component[guards], uavs,
                                       solutions=params["solutions"], seconds=budget,
                                       seed=seed, stop_when=clock.expired, **extra)
    stats.update(route_stats)
    status = "feasible" if not unseen else "infeasible"
    # a search the clock stopped (max_seconds or the limit) depends on the machine's speed
    if route_stats["routing_stopped_by"] in ("time", "deadline"):
        status = "time_limit"
    if routes is None:
        routes = chain_routes(d, cands.component[guards], uavs, extra.get("start_components"))
        stats["routing_fallback"] = "nearest-neighbour chains"
    return SolverResult([[guards[g] for g in route] for route in routes], status,
                        statistics=stats)


def _known_rows_plan(problem, uavs: int, guards: list[int], stats: dict) -> SolverResult:
    """The plan when the deadline struck before every guard's row: the guards with known
    rows, chained per component (see the module docstring)."""
    cands, oracle = problem.candidates, problem.distances
    known = [g for g in guards if oracle.has_site_row(cands.graph_node[g])]
    stats.update(routing_fallback="deadline before the guards' distances",
                 guards_routed=len(known))
    if not known:
        return SolverResult([[] for _ in range(uavs)], "time_limit", statistics=stats)
    d = oracle.site_rows(cands.graph_node[known])[:, known]  # cached: computes nothing
    routes = chain_routes(d, cands.component[known], uavs, _start_components(problem))
    return SolverResult([[known[g] for g in route] for route in routes], "time_limit",
                        statistics=stats)
