"""Sorties over a fleet network: the greedy first plan, and the OR-Tools routing model.

* **Limits.**  Endurance and ``max_length`` are dimensions that count what is *left* of the
  sortie's battery and length (negative transits, capacity the limit), refilled only by the
  slack of a swap's landing node — before its take-off leg, which the fresh battery pays.
* **Swaps at guards** (open sorties) are optional, at most ``sorties - 1`` per vehicle (a
  dimension); local search moves a swap with its guard and drops one that buys nothing (one
  millimetre of cost each), but does not add one — the first solution opens the sorties (why
  not pickup-and-delivery pairs: reports/solver_notes.md).
* **Objective.**  ``length``: millimetres.  ``makespan``: a clock dimension (sortie times plus
  turnarounds between sorties that fly) with ``SetGlobalSpanCostCoefficient``: one vehicle per
  UAV, so its span is the UAV's time and the global span the makespan; a second of makespan
  weighs as much as :data:`MAKESPAN_WEIGHT` seconds of cruising length, which breaks ties.
  The library recomputes the plan's times and makespan exactly; the integers only guide the
  search.
* **Coverage first.**  With a limit per sortie every guard is optional (``AddDisjunction``):
  dropping one costs more than any plan's whole objective, times the targets it saw first in
  the greedy cover.
"""

from __future__ import annotations

import numpy as np

from solvers.decoupled_a.fleet_model import FleetModel
from solvers.decoupled_a.fleet_network import Network, build_network, sortie_limits
from solvers.decoupled_a.search import run_search, search_parameters, stopped_by

#: With the makespan objective one second of makespan weighs as much as the length flown in
#: this many seconds at cruise speed (total length is the tie-break).
MAKESPAN_WEIGHT = 100
#: Largest objective the model may reach (int64 with room to spare).
OBJECTIVE_CAP = 2 ** 61


def greedy_fleet(model: FleetModel, net: Network | None = None) -> list[list[int]]:
    """A quick plan within the limits — the search's first solution, and the plan when routing
    had no time: a vehicle flies to the nearest guard left whose leg still lets its sortie end
    within the limits, and swaps the battery when none fits and sorties are left.  With the
    length objective each vehicle flies until it is done, then the next; with the makespan the
    vehicle that has flown the least time moves next.  Routes of network nodes per vehicle,
    valid in the routing model (a vehicle's unused base swaps close its route)."""
    net = build_network(model) if net is None else net
    n = net.n
    e_max, l_max = sortie_limits(model)
    e_max = np.inf if e_max is None else e_max
    l_max = np.inf if l_max is None else l_max
    left = np.ones(n, dtype=bool)
    spare = {v: [k for k in range(net.swaps) if net.swap_vehicle[k] == v]
             for v in range(len(model.vehicles))}

    def fits(v, frm, t0, l0):
        """The guards left that vehicle ``v`` may fly to from node ``frm`` with ``t0`` ms and
        ``l0`` mm of its sortie used, and still land within the limits."""
        end = net.end[v]
        good = left & net.ok[frm, :n] & net.ok[:n, end]
        good &= t0 + net.time_ms[frm, :n] + net.time_ms[:n, end] <= e_max
        good &= l0 + net.length_mm[frm, :n] + net.length_mm[:n, end] <= l_max
        return np.flatnonzero(good)

    # Per vehicle: where it is, what its sortie has used, sorties flown, clock, route.
    state = [[net.start[v], 0, 0, 1, 0, []] for v in range(len(model.vehicles))]
    active = list(range(len(model.vehicles)))
    while active:
        v = min(active, key=lambda u: (state[u][4], u)) if model.makespan else active[0]
        at, used_t, used_l, flown, clock, route = state[v]
        options = fits(v, at, used_t, used_l)
        if not len(options) and flown < model.sorties and route and at < n:
            swap = at if net.at_guards else spare[v][0] if spare[v] else None
            if swap is not None and len(fits(v, net.takeoff(swap), 0, 0)):
                if not net.at_guards:
                    spare[v].pop(0)
                land, take = net.landing(swap), net.takeoff(swap)
                clock += int(net.clock_ms[at, land] + net.clock_ms[land, take])
                state[v] = [take, 0, 0, flown + 1, clock, route + [land, take]]
                continue
        if not len(options):
            active.remove(v)
            continue
        q = int(options[np.argmin(net.length_mm[at, options])])
        left[q] = False
        state[v] = [q, used_t + int(net.time_ms[at, q]), used_l + int(net.length_mm[at, q]),
                    flown, clock + int(net.clock_ms[at, q]), route + [q]]
    routes = [s[5] for s in state]
    for v, route in enumerate(routes):
        for k in spare[v]:  # empty sorties
            route += [net.landing(k), net.takeoff(k)]
    return routes


def single_visits(model: FleetModel, net: Network) -> np.ndarray:
    """``(n,)`` bool: the guards some sortie of the model can fly to and back from alone, within
    the limits as the model rounds them (a guard that fails is beyond every sortie: routing it
    would only slow the search)."""
    e_max, l_max = sortie_limits(model)
    n = net.n
    if not n:
        return np.zeros(0, dtype=bool)
    origins = list(net.start) + [net.takeoff(k) for k in range(net.swaps)]
    closings = list(net.end) + [net.landing(k) for k in range(net.swaps)]
    fits = np.ones(n, dtype=bool)
    for limit, matrix in ((e_max, net.time_ms), (l_max, net.length_mm)):
        if limit is None:
            continue
        big = np.iinfo(np.int64).max // 4
        into = np.where(net.ok[origins, :n], matrix[origins, :n], big).min(axis=0)
        out = np.where(net.ok[:n, closings], matrix[:n, closings], big).min(axis=1)
        fits &= into + out <= limit
    return fits


def route_fleet(model: FleetModel, net: Network | None = None, *, solutions: int = 200,
                seconds: float = 10.0, stop_when=None,
                initial: list[list[int]] | None = None) -> tuple[list[list[int]] | None, dict]:
    """The fleet routing model (module docstring) solved with OR-Tools.

    Parameters
    ----------
    model, net
        The routing data and its network (built from ``model`` when not given).
    solutions, seconds
        Stop guided local search after this many solutions or seconds, whichever first.
    stop_when
        A function polled at every solution; when it returns true the search stops.
    initial
        Network nodes per vehicle (e.g. :func:`greedy_fleet`'s) replacing the first solution
        strategy.

    Returns
    -------
    routes, statistics
        Network nodes per vehicle in visiting order (``None`` if the time ran out before a
        first solution), and figures of the search.
    """
    from ortools.constraint_solver import pywrapcp  # lazy: optional (available() checks it)

    net = build_network(model) if net is None else net
    n_veh = len(model.vehicles)
    manager = pywrapcp.RoutingIndexManager(net.size, n_veh, net.start, net.end)
    routing = pywrapcp.RoutingModel(manager)
    cost = _arc_costs(net)
    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitMatrix(cost.tolist()))
    index_of = np.array([manager.NodeToIndex(k) for k in range(net.size)], dtype=np.int64)
    for v in range(n_veh):
        index_of[net.start[v]] = routing.Start(v)
        index_of[net.end[v]] = routing.End(v)
    _remove_missing_arcs(routing, net, index_of)
    _assign_vehicles(routing, model, net, index_of)
    _add_sortie_limits(routing, model, net, index_of)
    if net.at_guards:
        _add_optional_swaps(routing, model, net, index_of)
    span, clock_bound = _add_makespan(routing, model, net)
    if model.optional and net.n:
        _add_coverage_penalties(routing, model, index_of, cost, span * clock_bound)
    params = search_parameters(solutions, seconds)
    assignment = None
    if initial is not None:
        routing.CloseModelWithParameters(params)
        assignment = routing.ReadAssignmentFromRoutes(
            [[int(index_of[k]) for k in route] for route in initial], True)
    solution, elapsed, cancelled = run_search(routing, params, stop_when, assignment)
    stats = {"routing_seconds": elapsed,
             "routing_stopped_by": stopped_by(cancelled, elapsed, seconds),
             "routing_nodes": net.size,
             "routing_first_solution": "greedy sorties" if assignment is not None
             else "path cheapest arc"}
    if solution is None:
        return None, stats
    routes = []
    for v in range(n_veh):
        idx, route = solution.Value(routing.NextVar(routing.Start(v))), []
        while not routing.IsEnd(idx):
            route.append(manager.IndexToNode(idx))
            idx = solution.Value(routing.NextVar(idx))
        routes.append(route)
    stats["routing_objective"] = solution.ObjectiveValue()
    return routes, stats


def _arc_costs(net: Network) -> np.ndarray:
    """Arc costs: millimetres, and one more per swap at a guard, so that a swap that buys
    nothing (open sorties: the flight is the same) goes."""
    cost = net.length_mm.copy()
    if net.at_guards:
        for k in range(net.swaps):
            cost[net.landing(k), net.takeoff(k)] += 1
    return cost


def _remove_missing_arcs(routing, net: Network, index_of: np.ndarray) -> None:
    """No next node along an arc the network does not have."""
    targets = np.setdiff1d(np.arange(net.size), net.start)
    ends = set(net.end)
    for i in range(net.size):
        if i in ends:
            continue
        # An inactive (dropped) node is its own next: that value stays.
        banned = index_of[targets[~net.ok[i, targets] & (targets != i)]]
        if len(banned):
            routing.NextVar(int(index_of[i])).RemoveValues(banned.tolist())


def _assign_vehicles(routing, model: FleetModel, net: Network, index_of: np.ndarray) -> None:
    """Guards only for the vehicles of their component; base swaps only for their own."""
    for v, vehicle in enumerate(model.vehicles):
        base = None if vehicle.base is None else model.bases[vehicle.base]
        component = vehicle.component if base is None else base.component
        for k in np.flatnonzero(model.component != component):
            routing.VehicleVar(int(index_of[k])).RemoveValue(v)
    for k in np.flatnonzero(net.swap_vehicle >= 0):
        for node in (net.landing(int(k)), net.takeoff(int(k))):
            routing.VehicleVar(int(index_of[node])).SetValue(int(net.swap_vehicle[k]))


def _add_sortie_limits(routing, model: FleetModel, net: Network, index_of: np.ndarray) -> None:
    """Limits per sortie: what is left of the endurance and the length, refilled only from a
    landing to its take-off."""
    e_max, l_max = sortie_limits(model)
    landings = {int(index_of[net.landing(k)]) for k in range(net.swaps)}
    for name, limit, matrix in (("endurance", e_max, net.time_ms),
                                ("length", l_max, net.length_mm)):
        if limit is None:
            continue
        routing.AddDimension(routing.RegisterTransitMatrix((-matrix).tolist()), limit, limit,
                             False, name)
        dim = routing.GetDimensionOrDie(name)
        for idx in range(routing.Size()):
            if idx not in landings:
                dim.SlackVar(idx).SetValue(0)


def _add_optional_swaps(routing, model: FleetModel, net: Network, index_of: np.ndarray) -> None:
    """Swaps at guards: at most ``sorties - 1`` per vehicle, each optional (local search drops
    a pair it does not need, as a chain; it does not add pairs, so the first solution opens
    them)."""
    counts = [1 if net.is_landing(k) else 0 for k in range(net.size)]
    routing.AddDimension(routing.RegisterUnaryTransitVector(counts), 0,
                         model.sorties - 1, True, "sorties")
    for k in range(net.swaps):
        for node in (net.landing(k), net.takeoff(k)):
            routing.AddDisjunction([int(index_of[node])], 0)


def _add_makespan(routing, model: FleetModel, net: Network) -> tuple[int, int]:
    """With the makespan objective, the clock dimension and its global span cost.

    Returns
    -------
    span, clock_bound
        Millimetres per millisecond of makespan (0 without the makespan objective), and the
        largest clock a route can reach (ms).
    """
    span = 0
    clock_bound = max(int(net.clock_ms.max(axis=1, initial=0).sum()), 1)
    if model.makespan:
        span = max(1, int(round(MAKESPAN_WEIGHT * model.cruise)))  # mm per ms of makespan
        routing.AddDimension(routing.RegisterTransitMatrix(net.clock_ms.tolist()), 0,
                             clock_bound, True, "clock")
        routing.GetDimensionOrDie("clock").SetGlobalSpanCostCoefficient(span)
    return span, clock_bound


def _add_coverage_penalties(routing, model: FleetModel, index_of: np.ndarray,
                            cost: np.ndarray, span_cost: int) -> None:
    """Coverage first: dropping a guard costs more than any plan's routing objective (its arc
    costs and ``span_cost``, the largest makespan cost), times the targets it saw first in the
    greedy cover."""
    unit = int(cost.max(axis=1, initial=0).sum()) + span_cost + 1
    weight = np.maximum(np.ceil(model.weight), 1.0)
    if unit * weight.sum() > OBJECTIVE_CAP:
        weight = np.maximum(np.floor(weight * OBJECTIVE_CAP / (2 * unit * weight.sum())), 1.0)
    for k in range(len(model.guards)):
        routing.AddDisjunction([int(index_of[k])], int(unit * weight[k]))
