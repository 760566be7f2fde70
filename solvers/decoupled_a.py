"""``decoupled-a``: the paper's method A — guards first, then routes (paper §I, §IV.A, §IV.D).

1. A greedy guard set for all of ``S_c`` (:func:`~solvers.guards.greedy_guards`); with
   ``--param guards=exact`` the smallest one instead (:func:`~solvers.guards.exact_guards`: a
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

Fleet instances (docs/design.md §14; without a ``fleet`` section everything above holds unchanged,
to the last digit).  Decisions:

* **Guards.**  The same greedy guard set, over the candidates one sortie can reach
  (:func:`tcover.model.missions.reachable_candidates` from the launch sites, or — without them —
  taking off and landing at the candidate): a viewpoint no sortie can reach is no guard, and
  what only such viewpoints see is left unseen (status ``partial``).
* **Vehicles.**  One routing vehicle per UAV, flying all its sorties one after another, with
  *battery swaps* between them — not one vehicle per (UAV, sortie): OR-Tools vehicles start at
  fixed nodes, and an open sortie takes off where the previous one landed, which only a chain
  can say; one vehicle per UAV also makes the makespan one span per vehicle (below).  A swap
  is a pair of nodes, a landing and the take-off that must follow it.  With ``return`` the
  swaps are at the UAV's base (its launch site, or its base viewpoint): ``sorties - 1`` of
  them in every route (at most twice the UAV's share of its component's guards), and the
  sortie between two may be empty, so that local search opens and closes sorties by moving
  guards.  For open sorties a swap sits at a guard ("land there, take off there again"),
  optional, right after it, at most ``sorties - 1`` per vehicle (a dimension); local search
  moves a swap with its guard and drops one that buys nothing (one millimetre of cost each),
  but does not add one — the first solution opens the sorties (declaring the pairs as pickup
  and delivery would let it, at three times the search time, with no better plans on the demo
  or the real DEMs).
* **Where UAVs fly.**  With launch sites, a UAV's vehicle flies in its site's component.
  Without, every component with a guard gets a UAV (coverage first) and further UAVs go, one
  at a time, to the component with the most work per UAV (a nearest-neighbour chain's flight
  time plus its captures); with ``return`` the bases are chosen there by k-medoids on flight
  distance among the guards whose one-viewpoint sortie fits the endurance, and a base is the
  first viewpoint of the UAV's first sortie.
* **Times and lengths, exact and rounded up.**  Leg times are the oracle's times of the legs
  the library draws (:mod:`tcover.model.missions`): ``site_time_rows(a)[0][b]`` for a leg between
  viewpoints, ``site_time_rows(L)`` out of and back into a launch site ``L`` (a leg into it is
  its tree reversed); a leg into a viewpoint on a launch node counts the slower and longer of
  its two drawings.  A sortie's time is the take-off climb at its first node, its legs, the
  landing descent at its last and a capture per viewpoint, as :func:`tcover.model.fleet.sortie_time`
  adds them up.  Arcs carry these as integers rounded **up** (milliseconds, millimetres) and
  the limits are rounded **down**, so a plan the model admits keeps every limit as the library
  recomputes it.
* **Limits.**  Endurance and ``max_length`` are dimensions that count what is *left* of the
  sortie's battery and length (negative transits, capacity the limit), refilled only by the
  slack of a swap's landing node — before its take-off leg, which the fresh battery pays.
* **Objective.**  ``length``: millimetres.  ``makespan``: a clock dimension (sortie times plus
  turnarounds between sorties that fly) with ``SetGlobalSpanCostCoefficient``: one vehicle per
  UAV, so its span is the UAV's time and the global span the makespan; a second of makespan
  weighs as much as :data:`MAKESPAN_WEIGHT` seconds of cruising length, which breaks ties.
  The library recomputes the plan's times and makespan exactly; the integers only guide the
  search.
* **Coverage first.**  With a limit per sortie every guard is optional (``AddDisjunction``):
  dropping one costs more than any plan's whole objective, times the targets it saw first in
  the greedy cover.  A plan that misses part of ``S_c`` then flies the sorties it has left while
  one more sortie can see more (:func:`solvers.sortie_fill.fill_sorties`: the guards were
  chosen within one sortie of the launch sites, but an open sortie takes off where the last
  one landed, and routing may drop a guard it could still fly), and is ``partial``: the
  fleet's limits, not the routing, left the rest unseen (``statistics.sorties_filled``).
* **Search.**  The first solution is :func:`greedy_fleet` (nearest guard that still fits,
  a swap when none does), then guided local search, stopped after ``solutions`` solutions
  as above; routing found nothing in time, or the deadline struck in the rows: that greedy's
  plan (on the guards whose rows are known), status ``time_limit``.
"""

from __future__ import annotations

import dataclasses
import signal
import threading
import time
from dataclasses import dataclass

import numpy as np

from solvers.guards import exact_guards, greedy_guards, nearest_chain
from solvers.sortie_fill import fill_sorties
from tcover import deadline
from tcover.deadline import DeadlineExpired
from tcover.model.coverage import SeenTracker, coverable_by
from tcover.model.missions import ground_height, reachable_candidates
from tcover.solver import Capabilities, ChoiceParam, Param, SolverResult, importable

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
    from ortools.constraint_solver import pywrapcp  # lazy: optional (available() checks it)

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
             "routing_stopped_by": "deadline" if cancelled else
             "time" if elapsed >= seconds * 0.98 else "solutions"}
    return routes, stats


def search_parameters(solutions: int, seconds: float):
    """Routing's search: cheapest arc first, then guided local search, ended by ``solutions``
    solutions or ``seconds`` (at least a millisecond), whichever comes first."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2  # lazy: optional

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    params.solution_limit = int(solutions)
    params.time_limit.FromMilliseconds(max(1, int(seconds * 1000)))
    return params


def run_search(routing, params, stop_when=None, initial=None):
    """``routing.SolveWithParameters(params)``, stoppable: ``stop_when`` (polled at every
    solution) and SIGINT/SIGTERM cancel the search from its solution callback
    (``CancelSearch``), the signals raised again once it has returned.

    Returns
    -------
    solution, elapsed, cancelled
        The assignment (``None`` without one), the seconds the search took, and whether it
        was cancelled.
    """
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
        solution = routing.SolveWithParameters(params) if initial is None else \
            routing.SolveFromAssignmentWithParameters(initial, params)
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)
    for signum in dict.fromkeys(hits):
        signal.raise_signal(signum)
    return solution, time.perf_counter() - start, bool(cancelled)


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


# --------------------------------------------------------------------------------------------
# Fleet instances (docs/design.md §14): sorties, endurance, launch sites, makespan

#: Integer scale of flight times in the fleet model: milliseconds (lengths stay in millimetres).
TIME_SCALE = 1000
#: With the makespan objective one second of makespan weighs as much as the length flown in
#: this many seconds at cruise speed (total length is the tie-break).
MAKESPAN_WEIGHT = 100
#: Largest objective the model may reach (int64 with room to spare).
OBJECTIVE_CAP = 2 ** 61


def _up(values, scale: int) -> np.ndarray:
    """Seconds or metres as integers rounded up (``inf`` → 0: such arcs are removed)."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    return np.where(finite, np.ceil(np.where(finite, values, 0.0) * scale), 0).astype(np.int64)


@dataclass
class FleetBase:
    """Where some UAVs' sorties take off and land: a launch site, or (``return`` without launch
    sites) a base viewpoint.  Arrays are over the routed guards; ``back_*`` is ``None`` for open
    sorties (they land at their last viewpoint)."""

    component: int
    out_t: np.ndarray  # seconds of the leg base → guard
    out_l: np.ndarray  # metres of it
    back_t: np.ndarray | None  # seconds of the leg guard → base
    back_l: np.ndarray | None
    takeoff_t: float  # take-off climb at the base
    land_t: float  # landing descent at the base
    first_t: float = 0.0  # more on the first take-off: the base viewpoint's capture
    base_guard: int | None = None  # candidate index of a base viewpoint (first of sortie 1)


@dataclass
class FleetVehicle:
    """One routing vehicle: one UAV and all its sorties, one after another."""

    uav: int
    base: int | None  # index into FleetModel.bases; None: takes off at its first viewpoint
    component: int | None = None  # without a base: the component it flies in


@dataclass
class FleetModel:
    """The routing data of a fleet instance (module docstring): routed guards, exact leg
    times and lengths (floats, from the distance oracle's rows), bases and vehicles."""

    guards: list[int]  # candidate indices
    component: np.ndarray  # (n,)
    leg_t: np.ndarray  # (n, n) seconds of the leg a → b as the library draws it (inf across)
    leg_l: np.ndarray  # (n, n) metres
    climb_t: np.ndarray  # (n,) take-off climb at each guard
    descent_t: np.ndarray  # (n,) landing descent at each guard
    weight: np.ndarray  # (n,) worth of each guard when guards must be dropped
    bases: list[FleetBase]
    vehicles: list[FleetVehicle]
    capture: float
    closed: bool  # fleet.return
    sorties: int
    endurance: float | None
    max_length: float | None
    turnaround: float
    makespan: bool
    cruise: float

    @property
    def optional(self) -> bool:
        """Whether guards may be dropped (a limit per sortie may keep some out of reach)."""
        return self.endurance is not None or self.max_length is not None


def _height_above_ground(problem, node: int) -> float:
    return max(float(problem.graph.xyz[int(node), 2]) - ground_height(problem, int(node)), 0.0)


def _uav_counts(leg_t: np.ndarray, components: np.ndarray, uavs: int, capture: float,
                eligible: np.ndarray) -> dict[int, int]:
    """How many UAVs each component gets when no launch site says (coverage first): one per
    component with an ``eligible`` guard, in the guards' order; then each further UAV to the
    component with the most work per UAV — the flight time of a nearest-neighbour chain over
    its guards plus their captures, over its UAV count — at most one UAV per eligible guard."""
    comps = list(dict.fromkeys(int(c) for c in components[eligible]))[:uavs]
    work = {}
    for c in comps:
        idx = np.flatnonzero(components == c)
        chain = nearest_chain(leg_t[np.ix_(idx, idx)])
        work[c] = capture * len(idx) + float(sum(leg_t[idx[a], idx[b]] for a, b in
                                                 zip(chain[:-1], chain[1:], strict=True)))
    count = dict.fromkeys(comps, 1)
    for _ in range(uavs - len(comps)):
        open_ = [c for c in comps if count[c] < int(((components == c) & eligible).sum())]
        if not open_:
            break
        best = max(open_, key=lambda c: (work[c] / count[c], -comps.index(c)))
        count[best] += 1
    return count


def _return_bases(leg_t: np.ndarray, leg_l: np.ndarray, components: np.ndarray, uavs: int,
                  capture: float, eligible: np.ndarray) -> list[int]:
    """Base viewpoints for ``return`` without launch sites (indices into the guards): as many
    per component as :func:`_uav_counts` gives, by k-medoids on flight distance among its
    eligible guards (from the medoid and then the farthest guards, at most 20 rounds)."""
    count = _uav_counts(leg_t, components, uavs, capture, eligible)
    comps = list(count)
    members = {c: np.flatnonzero((components == c) & eligible) for c in comps}
    bases: list[int] = []
    for c in comps:
        idx, k = members[c], count[c]
        d = leg_l[np.ix_(idx, idx)]
        chosen = [int(np.argmin(d.sum(axis=1)))]
        while len(chosen) < k:
            chosen.append(int(np.argmax(d[:, chosen].min(axis=1))))
        for _ in range(20):
            nearest = np.asarray(chosen)[np.argmin(d[:, chosen], axis=1)]
            moved = []
            for m in chosen:
                cluster = np.flatnonzero(nearest == m)
                moved.append(int(cluster[np.argmin(d[np.ix_(cluster, cluster)].sum(axis=1))])
                             if len(cluster) else m)
            if moved == chosen:
                break
            chosen = moved
        bases.extend(int(idx[m]) for m in chosen)
    return bases


def fleet_model(problem, guards: list[int], uavs: int, weight: np.ndarray | None = None,
                bases_known_only: bool = False) -> FleetModel:
    """The routing data for ``guards`` (candidate indices) on a fleet instance.

    Leg times are the oracle's exact times of the legs :mod:`tcover.model.missions` draws: a leg
    ``a → b`` between viewpoints follows ``a``'s tree (``site_time_rows(a)[0][b]``); a leg into
    a launch site is its tree reversed (``site_time_rows(L)[1]``); a leg into a viewpoint that
    sits on a launch node may be drawn either way, so it counts the slower (and longer) of the
    two.  With ``bases_known_only`` (a deadline struck while the rows were computed) UAVs whose
    launch site has no row yet get no vehicle.
    """
    fleet = problem.instance.fleet
    speed = fleet.speed
    cands, oracle = problem.candidates, problem.distances
    guards = [int(g) for g in guards]
    gidx = np.asarray(guards, dtype=np.int64)
    nodes = cands.graph_node[gidx]
    n = len(guards)
    leg_l = oracle.site_rows(nodes)[:, gidx].astype(np.float64) if n else np.zeros((0, 0))
    leg_t = (np.stack([oracle.site_time_rows(v)[0][gidx] for v in nodes]).astype(np.float64)
             if n else np.zeros((0, 0)))
    up = np.array([_height_above_ground(problem, v) for v in nodes])
    climb_t, descent_t = up / speed.climb, up / speed.descent
    component = cands.component[gidx] if n else np.zeros(0, dtype=np.int64)
    weight = np.ones(n) if weight is None else np.asarray(weight, dtype=np.float64)
    starts = problem.start_nodes
    bases: list[FleetBase] = []
    vehicles: list[FleetVehicle] = []
    if starts is not None:
        usable = [int(s) for s in dict.fromkeys(int(s) for s in starts)
                  if not bases_known_only or oracle.has_site_row(s)]
        rows = {s: (oracle.site_time_rows(s), oracle.site_row(s)) for s in usable}
        for j, v in enumerate(nodes):
            if int(v) in rows:  # a viewpoint on a launch node: either drawing of a leg into it
                (_, back), dist = rows[int(v)]
                leg_t[:, j] = np.maximum(leg_t[:, j], back[gidx])
                leg_l[:, j] = np.maximum(leg_l[:, j], dist[gidx])
        which = {}
        for s in usable:
            (out, back), dist = rows[s]
            height = _height_above_ground(problem, s)
            which[s] = len(bases)
            bases.append(FleetBase(
                component=problem.graph.component_of(s), out_t=out[gidx].astype(np.float64),
                out_l=dist[gidx].astype(np.float64),
                back_t=back[gidx].astype(np.float64) if fleet.return_to_launch else None,
                back_l=dist[gidx].astype(np.float64) if fleet.return_to_launch else None,
                takeoff_t=height / speed.climb, land_t=height / speed.descent))
        vehicles = [FleetVehicle(u, which[int(s)]) for u, s in enumerate(starts)
                    if int(s) in which]
    elif fleet.return_to_launch and n:
        # A base must fly its one-viewpoint sortie within the limits as the model rounds it.
        alone = _up(climb_t + speed.capture + descent_t, TIME_SCALE)
        eligible = np.ones(n, dtype=bool) if fleet.endurance is None else \
            alone <= int(np.floor(fleet.endurance * TIME_SCALE))
        chosen = _return_bases(leg_t, leg_l, component, uavs, speed.capture, eligible)
        routed = np.setdiff1d(np.arange(n), chosen)
        for u, b in enumerate(chosen):
            bases.append(FleetBase(
                component=int(component[b]), out_t=leg_t[b, routed], out_l=leg_l[b, routed],
                back_t=leg_t[routed, b], back_l=leg_l[routed, b], takeoff_t=climb_t[b],
                land_t=descent_t[b], first_t=speed.capture, base_guard=guards[b]))
            vehicles.append(FleetVehicle(u, u))
        guards = [guards[k] for k in routed]
        leg_t, leg_l = leg_t[np.ix_(routed, routed)], leg_l[np.ix_(routed, routed)]
        climb_t, descent_t = climb_t[routed], descent_t[routed]
        component, weight = component[routed], weight[routed]
    elif n:
        count = _uav_counts(leg_t, component, uavs, speed.capture, np.ones(n, dtype=bool))
        comps = [c for c, k in count.items() for _ in range(k)]
        vehicles = [FleetVehicle(u, None, c) for u, c in enumerate(comps)]
    return FleetModel(guards=guards, component=np.asarray(component), leg_t=leg_t, leg_l=leg_l,
                      climb_t=climb_t, descent_t=descent_t, weight=weight, bases=bases,
                      vehicles=vehicles, capture=speed.capture, closed=fleet.return_to_launch,
                      sorties=fleet.sorties, endurance=fleet.endurance,
                      max_length=fleet.max_length, turnaround=fleet.turnaround,
                      makespan=fleet.objective == "makespan", cruise=speed.cruise)


@dataclass
class _Network:
    """The routing nodes of a :class:`FleetModel` and their integer arc matrices.

    Nodes: ``0..n-1`` the guards (in the model's order); then ``n_swaps`` battery swaps, each
    a pair of nodes — a *landing* node ``n + k`` and a *take-off* node ``n + n_swaps + k`` that
    must follow it; then one start and one end per vehicle.  A swap is either

    * *at a guard* (open sorties): "land at guard g, take off there again", optional, only
      right after g; or
    * *at a base* (``return``): "back at the base, take off from it again", one vehicle's,
      always in its route; a sortie between two of them may be empty (no flight).

    The per-sortie limits are refilled between a landing and its take-off (the landing node's
    slack), so the take-off leg is paid from the fresh battery."""

    n: int
    swap_of: np.ndarray  # (n_swaps,) the guard a swap lands at (open), or -1
    swap_vehicle: np.ndarray  # (n_swaps,) the vehicle a base swap belongs to, or -1
    start: list[int]
    end: list[int]
    ok: np.ndarray  # (N, N) bool: arcs that exist
    time_ms: np.ndarray  # (N, N) sortie seconds an arc adds, rounded up, in ms
    length_mm: np.ndarray  # (N, N) metres, rounded up, in mm
    clock_ms: np.ndarray  # (N, N) time_ms and the turnarounds, for the makespan

    @property
    def size(self) -> int:
        return len(self.ok)

    @property
    def swaps(self) -> int:
        return len(self.swap_of)

    @property
    def at_guards(self) -> bool:
        """Whether the swaps are at guards (open sorties) rather than at bases."""
        return bool(self.swaps) and self.swap_of[0] >= 0

    def landing(self, k: int) -> int:
        return self.n + k

    def takeoff(self, k: int) -> int:
        return self.n + self.swaps + k

    def is_landing(self, node: int) -> bool:
        return self.n <= node < self.n + self.swaps


def _base_swaps(model: FleetModel) -> list[int]:
    """The vehicle of each base swap (``return``): ``sorties - 1`` per vehicle, but no more
    than twice its share of its component's guards (more sorties than guards buy nothing)."""
    share = {}
    for v in model.vehicles:
        c = model.bases[v.base].component
        share[c] = share.get(c, 0) + 1
    owners = []
    for v, vehicle in enumerate(model.vehicles):
        c = model.bases[vehicle.base].component
        guards = int((model.component == c).sum())
        owners += [v] * min(model.sorties - 1, 2 * -(-guards // share[c]))
    return owners


def _network(model: FleetModel) -> _Network:
    n, cap = len(model.guards), model.capture
    comp = model.component
    vehicles, bases = model.vehicles, model.bases
    n_veh = len(vehicles)
    empty = np.zeros(0, dtype=np.int64)
    if model.sorties == 1 or not model.optional:  # one sortie holds everything: no swaps
        swap_of, swap_vehicle = empty, empty
    elif not model.closed:
        swap_of, swap_vehicle = np.arange(n), np.full(n, -1)
    else:
        swap_vehicle = np.asarray(_base_swaps(model), dtype=np.int64)
        swap_of = np.full(len(swap_vehicle), -1)
    n_sw = len(swap_of)
    start = [n + 2 * n_sw + v for v in range(n_veh)]
    end = [n + 2 * n_sw + n_veh + v for v in range(n_veh)]
    size = n + 2 * n_sw + 2 * n_veh
    ok = np.zeros((size, size), dtype=bool)
    sec = np.zeros((size, size))
    met = np.zeros((size, size))
    turn = np.zeros((size, size))
    same = (comp[:, None] == comp[None, :]) & ~np.eye(n, dtype=bool)
    same &= np.isfinite(model.leg_t) & np.isfinite(model.leg_l)
    g = slice(0, n)
    ok[g, g] = same
    sec[g, g] = model.leg_t + cap
    met[g, g] = model.leg_l
    for k in range(n_sw):
        land, take = n + k, n + n_sw + k
        ok[land, take] = True
        if swap_of[k] >= 0:  # land at guard a, take off there again
            a = int(swap_of[k])
            ok[a, land] = True
            sec[a, land] = model.descent_t[a]
            turn[land, take] = model.turnaround
            ok[take, g] = same[a]
            sec[take, g] = model.climb_t[a] + model.leg_t[a] + cap
            met[take, g] = model.leg_l[a]
            continue
        v = int(swap_vehicle[k])  # back at vehicle v's base, take off from it again
        base = bases[vehicles[v].base]
        inside = comp == base.component
        ok[g, land] = inside
        sec[g, land] = base.back_t + base.land_t
        met[g, land] = base.back_l
        ok[take, g] = inside
        sec[take, g] = base.takeoff_t + base.out_t + cap
        met[take, g] = base.out_l
        turn[take, g] = model.turnaround  # between two sorties that fly
        mine = n + np.flatnonzero(swap_vehicle == v)
        ok[take, mine[mine != land]] = True  # an empty sortie
        ok[take, end[v]] = True
        ok[start[v], land] = True  # an empty first sortie (or the base viewpoint alone)
        sec[start[v], land] = base.takeoff_t + base.first_t + base.land_t \
            if base.base_guard is not None else 0.0
    for v, vehicle in enumerate(vehicles):
        st, en = start[v], end[v]
        ok[st, en] = True
        if vehicle.base is None:  # takes off at its first viewpoint, lands at its last
            inside = comp == vehicle.component
            ok[st, g] = inside
            sec[st, g] = model.climb_t + cap
            ok[g, en] = inside
            sec[g, en] = model.descent_t
            continue
        base = bases[vehicle.base]
        inside = comp == base.component
        ok[st, g] = inside
        sec[st, g] = base.takeoff_t + base.first_t + base.out_t + cap
        met[st, g] = base.out_l
        ok[g, en] = inside
        if base.back_t is None:  # open: lands at its last viewpoint
            sec[g, en] = model.descent_t
        else:
            sec[g, en] = base.back_t + base.land_t
            met[g, en] = base.back_l
        if base.base_guard is not None:  # the base viewpoint alone
            sec[st, en] = base.takeoff_t + base.first_t + base.land_t
    time_ms = np.where(ok, _up(sec, TIME_SCALE), 0)
    length_mm = np.where(ok, _up(met, SCALE), 0)
    clock_ms = time_ms + np.where(ok, _up(turn, TIME_SCALE), 0)
    return _Network(n=n, swap_of=swap_of, swap_vehicle=swap_vehicle, start=start, end=end,
                    ok=ok, time_ms=time_ms, length_mm=length_mm, clock_ms=clock_ms)


def _limits(model: FleetModel) -> tuple[int | None, int | None]:
    """The endurance (ms) and ``max_length`` (mm) per sortie, rounded down."""
    e = None if model.endurance is None else int(np.floor(model.endurance * TIME_SCALE))
    m = None if model.max_length is None else int(np.floor(model.max_length * SCALE))
    return e, m


def _decode(model: FleetModel, net: _Network, uavs: int,
            vehicle_routes: list[list[int]]) -> list[list[list[int]]]:
    """Each UAV's sorties (candidate indices) from its vehicle's route (network nodes); empty
    sorties are dropped."""
    sorties: list[list[list[int]]] = [[] for _ in range(uavs)]
    for vehicle, route in zip(model.vehicles, vehicle_routes, strict=True):
        base = None if vehicle.base is None else model.bases[vehicle.base]
        current = [] if base is None or base.base_guard is None else [base.base_guard]
        flights = [current]
        for node in route:
            if node < net.n:
                current.append(model.guards[node])
            elif net.is_landing(node):
                current = []
                flights.append(current)
        sorties[vehicle.uav] = [s for s in flights if s]
    return sorties


def greedy_fleet(model: FleetModel, net: _Network | None = None) -> list[list[int]]:
    """A quick plan within the limits — the search's first solution, and the plan when routing
    had no time: a vehicle flies to the nearest guard left whose leg still lets its sortie end
    within the limits, and swaps the battery when none fits and sorties are left.  With the
    length objective each vehicle flies until it is done, then the next; with the makespan the
    vehicle that has flown the least time moves next.  Routes of network nodes per vehicle,
    valid in the routing model (a vehicle's unused base swaps close its route)."""
    net = _network(model) if net is None else net
    n = net.n
    e_max, l_max = _limits(model)
    e_max = np.inf if e_max is None else e_max
    l_max = np.inf if l_max is None else l_max
    left = np.ones(n, dtype=bool)
    spare = {v: [k for k in range(net.swaps) if net.swap_vehicle[k] == v]
             for v in range(len(model.vehicles))}

    def fits(v, frm, t0, l0):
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


def single_visits(model: FleetModel, net: _Network) -> np.ndarray:
    """``(n,)`` bool: the guards some sortie of the model can fly to and back from alone, within
    the limits as the model rounds them (a guard that fails is beyond every sortie: routing it
    would only slow the search)."""
    e_max, l_max = _limits(model)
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


def route_fleet(model: FleetModel, net: _Network | None = None, *, solutions: int = 200,
                seconds: float = 10.0, stop_when=None,
                initial: list[list[int]] | None = None) -> tuple[list[list[int]] | None, dict]:
    """The fleet routing model (module docstring) solved with OR-Tools.

    ``initial`` (network nodes per vehicle, e.g. :func:`greedy_fleet`'s) replaces the first
    solution strategy.

    Returns
    -------
    routes, statistics
        Network nodes per vehicle in visiting order (``None`` if the time ran out before a
        first solution), and figures of the search.
    """
    from ortools.constraint_solver import pywrapcp  # lazy: optional (available() checks it)

    net = _network(model) if net is None else net
    n, n_veh, n_sw = net.n, len(model.vehicles), net.swaps
    manager = pywrapcp.RoutingIndexManager(net.size, n_veh, net.start, net.end)
    routing = pywrapcp.RoutingModel(manager)
    # Arc costs: millimetres, and one more per swap at a guard, so that a swap that buys
    # nothing (open sorties: the flight is the same) goes.
    cost = net.length_mm.copy()
    if net.at_guards:
        for k in range(n_sw):
            cost[net.landing(k), net.takeoff(k)] += 1
    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitMatrix(cost.tolist()))
    # Arcs that do not exist; guards and base swaps a vehicle may not visit.
    index_of = np.array([manager.NodeToIndex(k) for k in range(net.size)], dtype=np.int64)
    for v in range(n_veh):
        index_of[net.start[v]] = routing.Start(v)
        index_of[net.end[v]] = routing.End(v)
    targets = np.setdiff1d(np.arange(net.size), net.start)
    ends = set(net.end)
    for i in range(net.size):
        if i in ends:
            continue
        # An inactive (dropped) node is its own next: that value stays.
        banned = index_of[targets[~net.ok[i, targets] & (targets != i)]]
        if len(banned):
            routing.NextVar(int(index_of[i])).RemoveValues(banned.tolist())
    for v, vehicle in enumerate(model.vehicles):
        base = None if vehicle.base is None else model.bases[vehicle.base]
        component = vehicle.component if base is None else base.component
        for k in np.flatnonzero(model.component != component):
            routing.VehicleVar(int(index_of[k])).RemoveValue(v)
    for k in np.flatnonzero(net.swap_vehicle >= 0):
        for node in (net.landing(int(k)), net.takeoff(int(k))):
            routing.VehicleVar(int(index_of[node])).SetValue(int(net.swap_vehicle[k]))
    # Limits per sortie: what is left of the endurance and the length, refilled only from a
    # landing to its take-off.
    e_max, l_max = _limits(model)
    landings = {int(index_of[net.landing(k)]) for k in range(n_sw)}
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
    if net.at_guards:  # optional swaps: at most sorties - 1 per vehicle
        counts = [1 if net.is_landing(k) else 0 for k in range(net.size)]
        routing.AddDimension(routing.RegisterUnaryTransitVector(counts), 0,
                             model.sorties - 1, True, "sorties")
        # Optional: local search drops a pair it does not need (as a chain); it does not add
        # pairs (declared as pickup and delivery it could, at three times the search time and
        # no better plans on the demo and the real DEMs), so the first solution opens them.
        for k in range(n_sw):
            for node in (net.landing(k), net.takeoff(k)):
                routing.AddDisjunction([int(index_of[node])], 0)
    span = 0
    clock_bound = max(int(net.clock_ms.max(axis=1, initial=0).sum()), 1)
    if model.makespan:
        span = max(1, int(round(MAKESPAN_WEIGHT * model.cruise)))  # mm per ms of makespan
        routing.AddDimension(routing.RegisterTransitMatrix(net.clock_ms.tolist()), 0,
                             clock_bound, True, "clock")
        routing.GetDimensionOrDie("clock").SetGlobalSpanCostCoefficient(span)
    if model.optional and n:
        # Coverage first: dropping a guard costs more than any plan's routing objective, times
        # the targets it saw first in the greedy cover.
        unit = int(cost.max(axis=1, initial=0).sum()) + span * clock_bound + 1
        weight = np.maximum(np.ceil(model.weight), 1.0)
        if unit * weight.sum() > OBJECTIVE_CAP:
            weight = np.maximum(np.floor(weight * OBJECTIVE_CAP / (2 * unit * weight.sum())),
                                1.0)
        for k in range(n):
            routing.AddDisjunction([int(index_of[k])], int(unit * weight[k]))
    params = search_parameters(solutions, seconds)
    assignment = None
    if initial is not None:
        routing.CloseModelWithParameters(params)
        assignment = routing.ReadAssignmentFromRoutes(
            [[int(index_of[k]) for k in route] for route in initial], True)
    solution, elapsed, cancelled = run_search(routing, params, stop_when, assignment)
    stats = {"routing_seconds": elapsed,
             "routing_stopped_by": "deadline" if cancelled else
             "time" if elapsed >= seconds * 0.98 else "solutions",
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


def take_guards(model: FleetModel, order: np.ndarray) -> FleetModel:
    """The model with its guards ``order`` (indices: a permutation, or the ones kept)."""
    o = np.asarray(order, dtype=np.int64)

    def take(a):
        return None if a is None else a[o]

    bases = [dataclasses.replace(b, out_t=b.out_t[o], out_l=b.out_l[o], back_t=take(b.back_t),
                                 back_l=take(b.back_l)) for b in model.bases]
    return dataclasses.replace(model, guards=[model.guards[k] for k in o],
                               component=model.component[o], leg_t=model.leg_t[np.ix_(o, o)],
                               leg_l=model.leg_l[np.ix_(o, o)], climb_t=model.climb_t[o],
                               descent_t=model.descent_t[o], weight=model.weight[o], bases=bases)


class _GainTracker(SeenTracker):
    """A :class:`~tcover.model.coverage.SeenTracker` that records how many targets each pick saw
    first (the worth of a guard when some must be dropped)."""

    def __init__(self, *args):
        super().__init__(*args)
        self.gains: list[int] = []

    def see(self, k: int) -> int:
        done = super().see(k)
        self.gains.append(done)
        return done


#: Guard sets: ``greedy`` (the paper's) or ``exact`` (the smallest, :func:`exact_guards`).
GUARD_SETS = ("greedy", "exact")


def choose_guards(problem, targets, allowed, params, tracker=None):
    """The guard set ``params["guards"]`` asks for: ``(guards, unseen, statistics)``; the
    statistics are empty for ``greedy`` (the paper's plans and files stay as they were)."""
    if params.get("guards", "greedy") == "exact":
        guards, unseen, info = exact_guards(problem, targets, allowed, tracker)
        return guards, unseen, info.statistics()
    guards, unseen = greedy_guards(problem, targets, allowed, tracker)
    return guards, unseen, {}


class DecoupledASolver:
    """Method A of the paper: greedy guard set, then OR-Tools open-path multi-TSP."""

    name = "decoupled-a"
    description = ("method A: greedy guard set for S_c, then an open-path multi-TSP over the "
                   "guards with OR-Tools routing")
    capabilities = Capabilities(cones=True, starts=True, exact=False, launch=True, returns=True,
                                endurance=True, sorties=True, makespan=True)
    parameters = (
        Param("solutions", int, 200, "guided local search stops after this many solutions", 1),
        Param("max_seconds", float, 10.0, "and at the latest after this many seconds", 0.0),
        ChoiceParam("guards", "greedy", "guard set: greedy (the paper's) or exact (the "
                    "smallest, cvxpy + HiGHS, at most 60 s and half the time limit)", GUARD_SETS),
    )

    def available(self) -> bool:
        return importable("ortools.constraint_solver.pywrapcp")

    def solve(self, problem, uavs, params, seed, time_limit):
        clock = deadline.current().within(time_limit)
        with deadline.active(clock):
            return self._solve(problem, uavs, params, seed, clock)

    def _solve(self, problem, uavs, params, seed, clock):
        if problem.instance.fleet is not None:
            return self._solve_fleet(problem, uavs, params, seed, clock)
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
                         "start_components": np.array([problem.graph.component_of(s)
                                                       for s in starts])}
        except DeadlineExpired:
            return self._known_rows_plan(problem, uavs, guards, stats)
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

    # -- fleet instances ------------------------------------------------------------------------

    def _solve_fleet(self, problem, uavs, params, seed, clock):
        start = time.perf_counter()
        fleet = problem.instance.fleet
        coverage = problem.coverage_for(uavs)
        cands = problem.candidates
        allowed = np.isin(cands.component, coverage.active_components)
        stats: dict = {}
        empty = [[] for _ in range(uavs)]
        if fleet.limited:  # viewpoints no single sortie can reach are no guards
            bases = [None] if problem.start_nodes is None else \
                list(dict.fromkeys(int(s) for s in problem.start_nodes))
            reach = np.zeros(cands.count, dtype=bool)
            try:
                for base in bases:
                    reach |= reachable_candidates(problem, base)
            except DeadlineExpired:
                stats["routing_fallback"] = "deadline before the launch sites' rows"
                return SolverResult.of_sorties(empty, "time_limit", statistics=stats)
            stats["candidates_beyond_one_sortie"] = int((allowed & ~reach).sum())
            allowed &= reach
        cones = problem.instance.sensor.cones
        tracker = _GainTracker(problem.visibility, cands, coverage.coverable,
                               cones.partial_weight if cones is not None else 1.0)
        guards, unseen, guard_stats = choose_guards(problem, coverage.coverable, allowed, params,
                                                    tracker)
        weight = np.asarray(tracker.gains, dtype=np.float64)
        stats.update(guards=len(guards), guard_seconds=time.perf_counter() - start,
                     unseen_left=unseen, **guard_stats)
        cut = unseen > 0 and clock.expired()  # the greedy stopped early
        short = "partial" if fleet.limited else "infeasible"
        if not guards:
            status = "time_limit" if cut else "feasible" if not unseen else short
            return SolverResult.of_sorties(empty, status, statistics=stats)
        clock.note(f"decoupled-a: distance and time rows of {len(guards)} guards")
        try:
            if cut:
                raise DeadlineExpired
            problem.distances.site_rows(cands.graph_node[guards])
            model = fleet_model(problem, guards, uavs, weight)
        except DeadlineExpired:
            return self._known_rows_fleet_plan(problem, uavs, guards, weight, stats)
        model = take_guards(model, np.random.default_rng(seed).permutation(len(model.guards)))
        net = _network(model)
        fits = single_visits(model, net)
        if not fits.all():  # guards no sortie of the model can fly: left out
            model = take_guards(model, np.flatnonzero(fits))
            net = _network(model)
        stats["guards_beyond_every_sortie"] = int((~fits).sum())
        budget = min(float(params["max_seconds"]), clock.remaining())
        clock.note("decoupled-a: routing the sorties")
        first = greedy_fleet(model, net)
        if len(model.guards):
            routes, route_stats = route_fleet(model, net, solutions=params["solutions"],
                                              seconds=budget, stop_when=clock.expired,
                                              initial=first)
        else:  # nothing to route (the bases' own sorties, if any, are the plan)
            routes, route_stats = first, {"routing_seconds": 0.0,
                                          "routing_stopped_by": "nothing to route"}
        stats.update(route_stats)
        if routes is None:
            routes = first
            stats["routing_fallback"] = "greedy sorties"
        sorties = _decode(model, net, uavs, routes)
        status = self._fleet_status(problem, uavs, sorties, short)
        if route_stats["routing_stopped_by"] in ("time", "deadline"):
            status = "time_limit"
        elif status == "partial":  # the sorties left, flown while one can see more
            try:
                sorties, stats["sorties_filled"] = fill_sorties(problem, sorties, uavs)
            except DeadlineExpired:
                status = "time_limit"
            else:
                status = self._fleet_status(problem, uavs, sorties, short)
        self._fleet_statistics(stats, model, sorties)
        return SolverResult.of_sorties(sorties, status, statistics=stats)

    @staticmethod
    def _fleet_status(problem, uavs, sorties, short) -> str:
        """``feasible`` when the sorties see all of ``S_c``, else ``short``."""
        coverage = problem.coverage_for(uavs)
        visited = np.asarray([k for uav in sorties for s in uav for k in s], dtype=np.int64)
        seen = coverable_by(problem.visibility, problem.candidates, visited) & coverage.coverable
        return "feasible" if int(seen.sum()) == coverage.n_coverable else short

    @staticmethod
    def _fleet_statistics(stats, model, sorties) -> None:
        flown = sum(len(s) for uav in sorties for s in uav)
        bases = sum(1 for b in model.bases if b.base_guard is not None)
        stats.update(guards_routed=len(model.guards) + bases,
                     guards_dropped=len(model.guards) + bases - flown,
                     sorties_flown=sum(len(uav) for uav in sorties))

    def _known_rows_fleet_plan(self, problem, uavs, guards, weight, stats) -> SolverResult:
        """The plan when the deadline struck before every row: greedy sorties over the guards
        whose rows are known, from the launch sites whose rows are known."""
        oracle, nodes = problem.distances, problem.candidates.graph_node
        keep = [k for k, g in enumerate(guards) if oracle.has_site_row(nodes[g])]
        stats.update(routing_fallback="deadline before the guards' rows, greedy sorties",
                     guards_routed=len(keep))
        if not keep:
            return SolverResult.of_sorties([[] for _ in range(uavs)], "time_limit",
                                           statistics=stats)
        model = fleet_model(problem, [guards[k] for k in keep], uavs, weight[keep],
                            bases_known_only=True)
        net = _network(model)
        sorties = _decode(model, net, uavs, greedy_fleet(model, net))
        return SolverResult.of_sorties(sorties, "time_limit", statistics=stats)
