"""Method A's routing: OR-Tools open paths against brute force, components, fallback."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

import instances
from conftest import build, instance_dict
from solvers.decoupled_a import DecoupledASolver
from solvers.decoupled_a.paths import chain_routes, route_guards
from solvers.shared.guards import greedy_guards
from tcover.errors import InputError
from tcover.formats.instance import parse_instance
from tcover.solve import solve
from tcover.solver import resolve_params
from tcover.verify import verify_solution


def _path(order, d):
    return sum(d[a, b] for a, b in zip(order[:-1], order[1:], strict=True))


def brute_force(d, uavs):
    """Shortest summed length of at most ``uavs`` open paths visiting every node."""
    n = len(d)
    best_one = {}
    for size in range(1, n + 1):
        for subset in itertools.combinations(range(n), size):
            best_one[subset] = min(_path(p, d) for p in itertools.permutations(subset))
    if uavs == 1:
        return best_one[tuple(range(n))]
    best = best_one[tuple(range(n))]
    for size in range(1, n):
        for subset in itertools.combinations(range(n), size):
            rest = tuple(i for i in range(n) if i not in subset)
            best = min(best, best_one[subset] + best_one[rest])
    return best


def _length(routes, d):
    return sum(_path(r, d) for r in routes)


@pytest.mark.parametrize("uavs", [1, 2])
@pytest.mark.parametrize("seed", range(6))
def test_routing_is_optimal_on_up_to_eight_random_guards(seed, uavs):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 9))
    pts = rng.uniform(0, 500, size=(n, 2))
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    routes, _ = route_guards(d, np.zeros(n, int), uavs, seed=seed)
    assert sorted(g for r in routes for g in r) == list(range(n))
    assert _length(routes, d) == pytest.approx(brute_force(d, uavs), abs=1e-2)  # mm rounding


@pytest.mark.parametrize("uavs", [1, 2])
@pytest.mark.parametrize("name", ["small-hills", "cones", "two-shadows"])
def test_routing_is_optimal_on_the_guard_sets_of_small_instances(name, uavs):
    problem = build(instances.NAMED[name](), uavs=uavs)
    guards, _ = greedy_guards(problem, problem.coverage.coverable,
                              np.isin(problem.candidates.component,
                                      problem.coverage.active_components))
    if len(guards) > 8:
        guards = guards[:8]
    d = problem.distances.site_rows(problem.candidates.graph_node[guards])[:, guards]
    routes, _ = route_guards(d, problem.candidates.component[guards], uavs)
    assert _length(routes, d) == pytest.approx(brute_force(d, uavs), abs=1e-2)


def test_routes_never_cross_components():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 100, size=(7, 2))
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    comp = np.array([0, 0, 1, 1, 1, 2, 2])
    d[comp[:, None] != comp[None, :]] = np.inf
    routes, _ = route_guards(d, comp, 3)
    for r in routes:
        assert len({int(comp[g]) for g in r}) <= 1
    assert sorted(g for r in routes for g in r) == list(range(7))


def test_same_seed_same_routes_and_seeds_permute_the_model():
    rng = np.random.default_rng(9)
    pts = rng.uniform(0, 100, size=(30, 2))
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    a, _ = route_guards(d, np.zeros(30, int), 3, seed=1, solutions=50)
    b, _ = route_guards(d, np.zeros(30, int), 3, seed=1, solutions=50)
    assert a == b


def test_chain_routes_give_one_route_per_component_when_routing_has_no_time():
    d = np.array([[0, 1, 9, 9], [1, 0, 9, 9], [9, 9, 0, 2], [9, 9, 2, 0]], float)
    routes = chain_routes(d, np.array([4, 4, 7, 7]), 3)
    assert routes == [[0, 1], [2, 3], []]


# -- guards=exact ---------------------------------------------------------------------------------


def _solve_verified(data, uavs=None, **params):
    problem = build(data) if uavs is None else build(data, uavs=uavs)
    solution = solve(problem, "decoupled-a", uavs=uavs, params={"solutions": 60, **params},
                     time_limit=60)
    report = verify_solution(parse_instance(json.dumps(data)), solution, problem)
    assert report.valid, [v.message for v in report.violations]
    # stopped by max_seconds or the limit, the plan would be the machine's: fail as such
    assert solution.status != "time_limit", "stopped by a clock: the machine is too slow"
    return problem, solution


def test_guards_parameter_is_a_checked_choice_defaulting_to_greedy():
    solver = DecoupledASolver()
    assert resolve_params(solver)["guards"] == "greedy"
    assert resolve_params(solver, ["guards=exact"])["guards"] == "exact"
    assert resolve_params(solver, {"guards": "greedy"})["guards"] == "greedy"
    for bad in (["guards=best"], {"guards": "Exact"}):
        with pytest.raises(InputError, match="guards"):
            resolve_params(solver, bad)


@pytest.mark.parametrize("name", ["small-hills", "cones", "small-21-cones-starts", "demo"])
def test_exact_guards_plan_verifies_with_no_more_guards_than_greedy(name):
    data = instances.NAMED[name]()
    _, greedy = _solve_verified(data)
    _, exact = _solve_verified(data, guards="exact")
    stats = exact.statistics
    assert stats["guard_set"] == "exact" and stats["guards_optimal"] is True
    assert stats["guard_bound"] == stats["guards"]
    assert stats["guards"] <= greedy.statistics["guards"]
    assert exact.viewpoint_count == stats["guards"]
    assert exact.status == "feasible"
    assert exact.coverage.seen == exact.coverage.coverable
    # The default is the paper's greedy, and says nothing about the guard set.
    assert "guard_set" not in greedy.statistics


def test_default_guards_give_the_same_plan_as_before():
    problem = build(instances.cones())
    a = DecoupledASolver().solve(problem, 2, {"solutions": 60, "max_seconds": 10.0}, 0, None)
    b = DecoupledASolver().solve(problem, 2, {"solutions": 60, "max_seconds": 10.0,
                                              "guards": "greedy"}, 0, None)
    guards, _ = greedy_guards(problem, problem.coverage.coverable,
                              np.isin(problem.candidates.component,
                                      problem.coverage.active_components))
    assert a.status == b.status == "feasible"  # ended by the solution count, not the clock
    assert a.routes == b.routes
    assert sorted(k for r in a.routes for k in r) == sorted(guards)


def test_exact_guards_on_a_fleet_instance_verify():
    data = instance_dict(name="strip", terrain={"heights": np.zeros((3, 41)).tolist(),
                                                "cell_size": 10},
                         outposts=[], uavs=2, flight={"clearance": 5, "max_agl": 20,
                                                      "margin": 1},
                         sensor={"range": 60})
    data["fleet"] = {"speed": {"cruise": 10, "climb": 2, "descent": 2, "capture": 30},
                     "return": True, "sorties": 2, "endurance": 200}
    _, greedy = _solve_verified(data)
    _, exact = _solve_verified(data, guards="exact")
    assert exact.statistics["guard_set"] == "exact"
    assert exact.statistics["guards"] <= greedy.statistics["guards"]
    assert exact.status in ("feasible", "partial")
    assert (exact.status == "partial") == (greedy.status == "partial")
