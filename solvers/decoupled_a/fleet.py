"""Method A on an instance with a ``fleet`` section (docs/design.md §14): guards, then sorties.

Without a ``fleet`` section nothing here applies (:mod:`solvers.decoupled_a.paths`), to the last
digit.  With one:

* **Guards.**  The same greedy guard set, over the candidates one sortie can reach
  (:func:`tcover.model.missions.reachable_candidates` from the launch sites, or — without them —
  taking off and landing at the candidate): a viewpoint no sortie can reach is no guard, and
  what only such viewpoints see is left unseen (status ``partial``).  Each guard is worth the
  targets it saw first in the greedy cover (its weight when guards must be dropped).
* **The model** (:mod:`solvers.decoupled_a.fleet_model`): exact leg times and lengths, where
  the UAVs fly and their bases; the guards enter it in an order the seed permutes, and a guard
  no sortie of the model can fly to and back from alone is left out.
* **The network** (:mod:`solvers.decoupled_a.fleet_network`): one routing vehicle per UAV
  flying all its sorties, with battery swaps between them; times and lengths as integers
  rounded up, limits rounded down.
* **Routing** (:mod:`solvers.decoupled_a.fleet_routing`): the limits as dimensions, the length
  or makespan objective, coverage first.
* **Search.**  The first solution is :func:`~solvers.decoupled_a.fleet_routing.greedy_fleet`
  (nearest guard that still fits, a swap when none does), then guided local search, stopped
  after ``solutions`` solutions as without a fleet; routing found nothing in time, or the
  deadline struck in the rows: that greedy's plan (on the guards whose rows are known), status
  ``time_limit``.
* **Coverage first.**  A plan that misses part of ``S_c`` then flies the sorties it has left
  while one more sortie can see more (:func:`solvers.shared.sortie_fill.fill_sorties`: the guards were
  chosen within one sortie of the launch sites, but an open sortie takes off where the last one
  landed, and routing may drop a guard it could still fly), and is ``partial``: the fleet's
  limits, not the routing, left the rest unseen (``statistics.sorties_filled``).
"""

from __future__ import annotations

import time

import numpy as np

from solvers.decoupled_a.fleet_model import FleetModel, fleet_model, take_guards
from solvers.decoupled_a.fleet_network import Network, build_network, decode_routes
from solvers.decoupled_a.fleet_routing import greedy_fleet, route_fleet, single_visits
from solvers.decoupled_a.guard_set import choose_guards
from solvers.shared.sortie_fill import fill_sorties
from tcover.deadline import DeadlineExpired
from tcover.model.coverage import SeenTracker, coverable_by
from tcover.model.missions import reachable_candidates
from tcover.solver import SolverResult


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


def solve_fleet(problem, uavs: int, params: dict, seed: int, clock) -> SolverResult:
    """Method A's sorties on a fleet instance (module docstring).

    Parameters
    ----------
    problem
        The problem (with a ``fleet`` section).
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
    fleet = problem.rules
    coverage = problem.coverage_for(uavs)
    cands = problem.candidates
    allowed = np.isin(cands.component, coverage.active_components)
    stats: dict = {}
    empty = [[] for _ in range(uavs)]
    if fleet.limited:  # viewpoints no single sortie can reach are no guards
        try:
            reach = _one_sortie_reach(problem)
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
        return _known_rows_plan(problem, uavs, guards, weight, stats)
    model, net = _routable(model, seed, stats)
    sorties, stopped = _route_sorties(model, net, uavs, params, clock, stats)
    status = _coverage_status(problem, uavs, sorties, short)
    if stopped in ("time", "deadline"):
        status = "time_limit"
    elif status == "partial":  # the sorties left, flown while one can see more
        try:
            sorties, stats["sorties_filled"] = fill_sorties(problem, sorties, uavs)
        except DeadlineExpired:
            status = "time_limit"
        else:
            status = _coverage_status(problem, uavs, sorties, short)
    _sortie_statistics(stats, model, sorties)
    return SolverResult.of_sorties(sorties, status, statistics=stats)


def _one_sortie_reach(problem) -> np.ndarray:
    """The candidates one sortie can reach: from a launch site, or (without them) taking off
    and landing at the candidate."""
    bases = [None] if problem.start_nodes is None else \
        list(dict.fromkeys(int(s) for s in problem.start_nodes))
    reach = np.zeros(problem.candidates.count, dtype=bool)
    for base in bases:
        reach |= reachable_candidates(problem, base)
    return reach


def _routable(model: FleetModel, seed: int, stats: dict) -> tuple[FleetModel, Network]:
    """The model in the seed's guard order, without the guards no sortie of it can fly
    (``statistics.guards_beyond_every_sortie``), and its network."""
    model = take_guards(model, np.random.default_rng(seed).permutation(len(model.guards)))
    net = build_network(model)
    fits = single_visits(model, net)
    if not fits.all():  # guards no sortie of the model can fly: left out
        model = take_guards(model, np.flatnonzero(fits))
        net = build_network(model)
    stats["guards_beyond_every_sortie"] = int((~fits).sum())
    return model, net


def _route_sorties(model: FleetModel, net: Network, uavs: int, params: dict, clock,
                   stats: dict) -> tuple[list[list[list[int]]], str]:
    """Each UAV's sorties by routing from the greedy first solution (the greedy's own plan
    when routing found none), and what stopped the search."""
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
    return decode_routes(model, net, uavs, routes), route_stats["routing_stopped_by"]


def _coverage_status(problem, uavs: int, sorties, short: str) -> str:
    """``feasible`` when the sorties see all of ``S_c``, else ``short``."""
    coverage = problem.coverage_for(uavs)
    visited = np.asarray([k for uav in sorties for s in uav for k in s], dtype=np.int64)
    seen = coverable_by(problem.visibility, problem.candidates, visited) & coverage.coverable
    return "feasible" if int(seen.sum()) == coverage.n_coverable else short


def _sortie_statistics(stats: dict, model: FleetModel, sorties) -> None:
    """Guards routed (the base viewpoints included) and dropped, and sorties flown."""
    flown = sum(len(s) for uav in sorties for s in uav)
    bases = sum(1 for b in model.bases if b.base_guard is not None)
    stats.update(guards_routed=len(model.guards) + bases,
                 guards_dropped=len(model.guards) + bases - flown,
                 sorties_flown=sum(len(uav) for uav in sorties))


def _known_rows_plan(problem, uavs: int, guards: list[int], weight: np.ndarray,
                     stats: dict) -> SolverResult:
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
    net = build_network(model)
    sorties = decode_routes(model, net, uavs, greedy_fleet(model, net))
    return SolverResult.of_sorties(sorties, "time_limit", statistics=stats)
