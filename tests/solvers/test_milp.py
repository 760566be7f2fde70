"""The exact MILP against independent oracles, its reductions and its time limit."""

from __future__ import annotations

import time

import highspy
import numpy as np
import pytest

import instances
from conftest import build
from solvers.milp.cuts import cycles_without_ends
from solvers.milp.highs_run import HighsRun
from solvers.milp.model import build_model, cover_data
from solvers.milp.routes import routes_of, values_of
from solvers.shared.highs import quiet_highs
from tcover.errors import InputError
from tcover.solve import solve
from tcover.verify import verify_solution
from tiny import TINY, exhaustive_optimum, flow_optimum


@pytest.fixture(scope="module", params=sorted(TINY))
def tiny(request):
    return build(TINY[request.param])


def test_tiny_instances_are_tiny(tiny):
    assert 3 <= tiny.candidates.count <= 10
    assert tiny.coverage.n_coverable > 0


def test_milp_equals_exhaustive_enumeration(tiny):
    solution = solve(tiny, "milp", time_limit=60)
    assert solution.status == "optimal"
    assert verify_solution(tiny.instance, solution, tiny).valid
    expected = exhaustive_optimum(tiny, tiny.uavs)
    assert solution.total_length == pytest.approx(expected, rel=1e-6, abs=1e-6)
    assert solution.lower_bound == pytest.approx(expected, rel=1e-6, abs=1e-6)


def test_compact_flow_formulation_agrees(tiny):
    if tiny.start_nodes is not None:
        pytest.skip("the flow formulation here has free starts")
    milp = solve(tiny, "milp", time_limit=60)
    assert flow_optimum(tiny, tiny.uavs) == pytest.approx(milp.total_length, rel=1e-6,
                                                             abs=1e-6)


def test_milp_with_start_positions_equals_enumeration():
    data = dict(TINY["tiny-ridges-2uav"])
    problem = build(data)
    xy = problem.graph.xyz[problem.candidates.graph_node[[0, -1]], :2]
    data = dict(data, name="tiny-starts", starts=xy.tolist())
    problem = build(data)
    solution = solve(problem, "milp", time_limit=60)
    assert solution.status == "optimal"
    assert verify_solution(problem.instance, solution, problem).valid
    assert solution.total_length == pytest.approx(exhaustive_optimum(problem, 2), rel=1e-6)


def test_reductions_keep_only_what_can_matter():
    problem = build(instances.small_hills())
    data = cover_data(problem, problem.uavs)
    normal = problem.visibility.dense()
    # Dropped viewpoints see nothing of S_c or lie where no UAV flies; no kept target is
    # dominated by another.
    kept = set(data.cand.tolist())
    active = set(problem.coverage.active_components)
    for k in range(problem.candidates.count):
        if k not in kept:
            assert (int(problem.candidates.component[k]) not in active
                    or not (normal[k] & problem.coverage.coverable).any())
    sets = [set(s.tolist()) for s in data.normal]
    for a, sa in enumerate(sets):
        for b, sb in enumerate(sets):
            assert a == b or not (sa < sb)
    # A target seen by a single viewpoint fixes it.
    for k in data.fixed:
        assert any(len(s) == 1 and k in s for s in sets)
    assert data.dropped_targets > 0


def test_a_short_time_limit_returns_a_verified_incumbent_and_bound():
    data = instances.demo()
    data["candidates"] = {"stride": 2}
    problem = build(data, uavs=2)
    start = time.perf_counter()
    solution = solve(problem, "milp", time_limit=3.0)
    elapsed = time.perf_counter() - start
    # a cap no machine reaches (reports/limits.md measures the overrun): that it stopped, not
    # how fast the machine is
    assert elapsed < 3.0 + 15.0
    assert solution.status == "time_limit"
    assert verify_solution(problem.instance, solution, problem).valid
    assert 0 < solution.lower_bound <= solution.total_length
    assert 0 < solution.gap < 1


def test_statistics_report_cuts_and_bounds():
    problem = build(instances.small_hills())
    stats = solve(problem, "milp", time_limit=60).statistics
    assert stats["cut_rounds"] >= 1 and stats["mip_solves"] >= 1
    assert stats["cuts"]["subtour"] + stats["cuts"]["covering"] > 0
    assert stats["root_bound"] > 0 and stats["viewpoints"] <= problem.candidates.count
    assert np.isfinite(stats["first_incumbent"]["length"])


def test_the_first_incumbent_is_the_shortest_heuristic_plan_alns_included():
    """small-13-hills: pdv is 63% and decoupled-a 22% above the optimum, alns at it; milp
    starts from alns's plan (a better first incumbent fixes more columns and prunes more),
    alns's at one start."""
    problem = build(instances.small_suite("small-13-hills")())
    alns = solve(problem, "alns", params={"starts": 1})
    solution = solve(problem, "milp", time_limit=60)
    first = solution.statistics["first_incumbent"]
    assert first["solver"] == "alns"
    assert first["length"] == pytest.approx(alns.total_length, rel=1e-9)
    assert solution.status == "optimal"
    assert solution.total_length == pytest.approx(alns.total_length, rel=1e-6)


def test_cycles_no_path_reaches_are_repaired_into_paths():
    """A timed-out incumbent may hold subtours: they are cut open and joined to the paths."""
    problem = build(instances.small_hills(), uavs=1)
    data = cover_data(problem, 1)
    model = build_model(data, 1, None, None)
    ncol = model.h.getNumCol()
    nodes = list(range(min(data.n, 6)))
    assert len(nodes) >= 5
    path, cycle = nodes[:2], nodes[2:5]
    values = values_of(model, [path], ncol)
    index = {(int(a), int(b)): int(c) for (a, b), c in zip(model.links, model.link_cols,
                                                            strict=True)}
    for a, b in zip(cycle, cycle[1:] + cycle[:1], strict=True):
        values[index[(min(a, b), max(a, b))]] = 1.0
    values[model.y[cycle]] = 1.0
    lost = cycles_without_ends(model, values)
    assert [sorted(g.tolist()) for g in lost] == [sorted(cycle)]
    routes = routes_of(model, data, values, 1)
    assert len(routes) == 1 and sorted(routes[0]) == sorted(path + cycle)
    # The repaired plan is a real path: no cycle is left.
    assert cycles_without_ends(model, values_of(model, routes, ncol)) == []


@pytest.mark.slow
def test_the_root_cut_loop_gives_the_same_bound_run_after_run():
    """with-starts-25: 15 rounds until no cut is violated.  The loop's stops are its own
    (rounds, no violated cut, stalled) unless the clock caps it, which the statistics say: two
    runs, one under a generous limit, give the same bound to the last digit, and so do two
    runs cut by a round budget."""
    data = instances.NAMED["with-starts-25"]()
    runs = [solve(build(data), "milp", time_limit=limit).statistics for limit in (None, 600)]
    keys = ("root_bound", "cut_rounds", "root_stopped_by", "fixed_columns", "root_cuts")
    assert runs[0]["root_stopped_by"] == "no violated cut" and runs[0]["cut_rounds"] > 5
    assert [r[k] for r in runs[:1] for k in keys] == [r[k] for r in runs[1:] for k in keys]
    cut = [solve(build(data), "milp", params={"cut_rounds": 4}).statistics for _ in range(2)]
    assert cut[0]["root_stopped_by"] == "cut_rounds" and cut[0]["cut_rounds"] == 4
    assert cut[0]["root_bound"] == cut[1]["root_bound"] <= runs[0]["root_bound"]


def test_highs_time_limits_count_from_its_own_run_clock():
    """HiGHS compares ``time_limit`` with its run clock, which adds up over every ``run()`` of
    one ``Highs``: a limit of only the time left stopped the root cut loop's re-solves early
    ("Time limit reached" with most of a 60 s limit left).  The limit set is the run clock so
    far plus what the deadline leaves."""
    h = quiet_highs()
    h.addVars(2, np.zeros(2), np.full(2, 10.0))
    h.changeColsCost(2, np.arange(2, dtype=np.int32), np.ones(2))
    h.addRow(1.0, highspy.kHighsInf, 2, np.arange(2, dtype=np.int32), np.ones(2))
    while h.getRunTime() < 0.2:  # re-solves until the run clock shows (a few thousand)
        h.run()
    ran = h.getRunTime()
    run = HighsRun(None, 1, {}, 0, 30.0)
    run._limit_highs(h)
    limit = h.getOptionValue("time_limit")[1]
    assert ran + 29.9 < limit <= ran + 30.0  # the time left alone would be at most 30
    h.run()
    assert h.getModelStatus() == highspy.HighsModelStatus.kOptimal


def test_a_model_larger_than_max_viewpoints_is_refused_naming_the_parameter(demo_problem):
    with pytest.raises(InputError, match=r"^param max_viewpoints: milp: \d+ viewpoints are more "
                       r"than 5 \(use a coarser"):
        solve(demo_problem, "milp", params={"max_viewpoints": 5})
