"""Turning a solver's orders into a solution: geometry, honesty about failure, bad orders."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import instances
from conftest import build
from tcover import deadline
from tcover.deadline import Deadline, DeadlineExpired
from tcover.errors import InputError
from tcover.formats.solution import format_solution
from tcover.solve import SolverError, solve, uav_plan
from tcover.solver import Capabilities, Param, SolverResult


class FixedRoutes:
    """A stand-in solver that returns whatever routes and status it is given."""

    name = "fixed"
    description = "returns preset routes"
    capabilities = Capabilities(cones=False, starts=False, exact=False)
    parameters = (Param("unused", float, 1.0, "nothing"),)

    def __init__(self, routes, status="feasible", lower_bound=None):
        self.routes, self.status, self.lower_bound = routes, status, lower_bound

    def available(self):
        return True

    def solve(self, problem, uavs, params, seed, time_limit):
        return SolverResult([list(r) for r in self.routes], self.status, self.lower_bound)


@pytest.fixture(scope="module")
def hills():
    return build(instances.small_hills())


def test_flights_follow_the_hidden_shortest_paths(hills):
    comp = hills.candidates.component
    route = np.flatnonzero(comp == comp[0])[:3].tolist()
    plan = uav_plan(hills, route, None)
    np.testing.assert_array_equal(plan.viewpoints, hills.candidates.xyz[route])
    d = hills.distances
    nodes = hills.candidates.graph_node[route]
    assert plan.length == pytest.approx(d.distance(nodes[0], nodes[1])
                                        + d.distance(nodes[1], nodes[2]), rel=1e-12)
    for v in plan.viewpoints:
        assert (plan.flight == v).all(axis=1).any()


def test_an_infeasible_result_reports_inf_never_a_length(hills):
    solution = solve(hills, FixedRoutes([[0], []], status="infeasible"))
    assert solution.total_length == math.inf
    assert json.loads(format_solution(solution))["total_length"] is None
    assert solution.coverage.seen < solution.coverage.coverable


def test_a_lower_bound_gives_the_gap(hills):
    solution = solve(hills, FixedRoutes([[0, 1], []], lower_bound=1.0))
    assert solution.gap == pytest.approx((solution.total_length - 1.0) / solution.total_length)


def test_orders_that_break_the_model_are_a_solver_error(hills):
    comp = hills.candidates.component
    across = [int(np.flatnonzero(comp == 0)[0]), int(np.flatnonzero(comp == 1)[0])]
    with pytest.raises(SolverError, match="crosses flight-graph components"):
        solve(hills, FixedRoutes([across, []]))
    with pytest.raises(SolverError, match="returned 1 routes for 2 UAVs"):
        solve(hills, FixedRoutes([[0]]))
    with pytest.raises(SolverError, match="does not exist"):
        solve(hills, FixedRoutes([[10_000], []]))


def test_unsupported_inputs_are_refused_before_solving():
    with pytest.raises(InputError, match="fixed does not support viewing cones"):
        solve(build(instances.cones()), FixedRoutes([[], []]))
    with pytest.raises(InputError, match="fixed does not support start positions"):
        solve(build(instances.with_starts()), FixedRoutes([[], []]))


class Recorder(FixedRoutes):
    """Records the deadline it runs under; optionally interrupts it (a Ctrl-C mid-solve) or
    lets :class:`DeadlineExpired` out."""

    def __init__(self, routes, *, interrupt=False, expire=False):
        super().__init__(routes)
        self.interrupt, self.expire, self.seen = interrupt, expire, None

    def solve(self, problem, uavs, params, seed, time_limit):
        self.seen = (deadline.current(), time_limit)
        if self.interrupt:
            deadline.current().interrupt()
        if self.expire:
            raise DeadlineExpired("time limit reached")
        return super().solve(problem, uavs, params, seed, time_limit)


def test_the_solver_runs_under_the_solves_deadline(hills):
    solver = Recorder([[0, 1], []])
    solution = solve(hills, solver, time_limit=30)
    clock, limit = solver.seen
    assert clock.limited and 29 < clock.remaining() <= 30 and 29 < limit <= 30
    assert solution.status == "feasible" and "interrupted" not in solution.statistics
    solve(hills, solver)
    assert not solver.seen[0].limited and solver.seen[1] is None
    assert not deadline.current().limited  # only while solving


def test_an_interrupted_solve_is_marked_time_limit_and_interrupted(hills):
    token = Deadline()
    solution = solve(hills, Recorder([[0, 1], []], interrupt=True), deadline=token)
    assert token.interrupted  # the solve's deadline shares the caller's flag
    assert solution.status == "time_limit" and solution.statistics["interrupted"] is True
    assert json.loads(format_solution(solution))["statistics"]["interrupted"] is True


def test_a_deadline_a_solver_lets_through_gives_an_empty_time_limit_plan(hills):
    solution = solve(hills, Recorder([[0, 1], []], expire=True), time_limit=5)
    assert solution.status == "time_limit" and solution.viewpoint_count == 0
    assert solution.total_length == 0 and solution.coverage.seen == 0


def test_a_partial_plan_a_sortie_left_could_extend_is_a_solver_error():
    """instances.line from its west end, 70 s per battery, three returning sorties: one sortie
    to viewpoint 1 leaves two sorties that reach viewpoints 0 and 2 — that is no partial plan;
    the plan that also flies them is (viewpoint 3 is beyond every sortie)."""
    problem = build(instances.line({"launch": [0, 10], "return": True, "endurance": 70,
                                    "sorties": 3}))
    missions = Capabilities(cones=False, starts=False, exact=False, launch=True, returns=True,
                            endurance=True, sorties=True)

    class Sorties(FixedRoutes):
        capabilities = missions

        def solve(self, problem, uavs, params, seed, time_limit):
            return SolverResult.of_sorties(self.routes, self.status)

    with pytest.raises(SolverError, match="one more sortie of a UAV with a sortie left would "
                                          "see 45 of the targets it leaves unseen"):
        solve(problem, Sorties([[[1]]], status="partial"))
    solution = solve(problem, Sorties([[[1], [0], [2]]], status="partial"))
    assert solution.coverage.unreached.beyond_one_sortie == 15
