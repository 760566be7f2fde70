"""The ``alns`` solver: its coverage counts, each operator on a hand-made case whose effect is
known, acceptance and weights, and the solver on the model (verified plans, determinism,
limits, parameters)."""

from __future__ import annotations

import itertools
import json
import time

import numpy as np
import pytest

import instances
from conftest import ROOT, build
from solvers.alns_search import kernels as kn
from solvers.alns_search.accept import (
    ACCEPTED,
    BEST,
    REJECTED,
    RecordToRecord,
    RouletteWheel,
    SimulatedAnnealing,
)
from solvers.alns_search.model import SearchModel, Views
from solvers.alns_search.operators import exchange_descent, try_exchange
from solvers.alns_search.plan import Infeasible, Plan
from solvers.alns_search.search import start_rng
from solvers.alns_search.state import CoverageState, recount
from solvers.decoupled_a import DecoupledASolver
from tcover import deadline
from tcover.errors import InputError
from tcover.formats.instance import read_instance
from tcover.formats.solution import format_solution
from tcover.model.coverage import coverable_by
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

# --------------------------------------------------------------------------------------------
# Hand-made models: points in the plane (Euclidean distances) and who sees which target.


def plane_model(points, normal, n_targets, m=1, partial=None, starts=None):
    pts = np.asarray(points, dtype=float)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    sep_out = None
    if starts is not None:
        sep_out = np.linalg.norm(np.asarray(starts, float)[:, None] - pts[None], axis=2)
    return SearchModel.from_matrix(d, [np.asarray(s, dtype=np.int64) for s in normal],
                                   n_targets, m=m, partial=partial, sep_out=sep_out)


def open_length(points, order):
    pts = np.asarray(points, dtype=float)
    steps = zip(order[:-1], order[1:], strict=True)
    return float(sum(np.linalg.norm(pts[a] - pts[b]) for a, b in steps))


def best_paths(points, m):
    """Shortest total of ``m`` free open paths over all the points (brute force)."""
    n = len(points)
    best = np.inf
    for perm in itertools.permutations(range(n)):
        for cuts in itertools.combinations(range(1, n), m - 1):
            bounds = (0, *cuts, n)
            pieces = zip(bounds[:-1], bounds[1:], strict=True)
            total = sum(open_length(points, perm[a:b]) for a, b in pieces)
            best = min(best, total)
    return best


# --------------------------------------------------------------------------------------------
# Coverage counts


def random_views(rng, k, t, partial=True):
    normal, part = [], []
    for _ in range(k):
        seen = np.flatnonzero(rng.random(t) < 0.15)
        normal.append(seen)
        rest = np.setdiff1d(np.arange(t), seen)
        p = rest[rng.random(rest.size) < 0.3] if partial else rest[:0]
        part.append((p, rng.uniform(-180, 180, p.size)))
    return Views.from_lists(t, normal, part)


@pytest.mark.parametrize("seed", range(4))
def test_counts_equal_a_recount_after_any_changes(seed):
    rng = np.random.default_rng(seed)
    views = random_views(rng, 14, 40)
    cov = CoverageState(views, 120.0)
    # start with room for one partial viewer per target: the lists must grow as needed
    cov.CP, cov.CPA = cov.CP[:, :1].copy(), cov.CPA[:, :1].copy()
    cov._pack()
    for _ in range(120):
        v = int(rng.integers(14))
        cov.remove(v) if cov.chosen[v] else cov.add(v)
        ref = recount(views, cov.chosen, 120.0)
        assert (cov.covered_mask() == ref["covered"]).all()
        assert (cov.unique == ref["unique"]).all()
        assert cov.uncovered == int((~ref["covered"]).sum())
    assert cov.CPA.shape[1] > 1


def test_two_partial_views_see_a_target_only_more_than_120_degrees_apart():
    partial = [(np.array([0]), np.array([0.0])), (np.array([0]), np.array([100.0])),
               (np.array([0]), np.array([-150.0]))]
    views = Views.from_lists(1, [np.zeros(0, np.int64)] * 3, partial)
    cov = CoverageState(views, 120.0)
    cov.add(0)
    cov.add(1)
    assert cov.uncovered == 1  # 100° apart
    cov.add(2)  # 150° from the first (and 110° from the second, across ±180)
    assert cov.uncovered == 0
    assert list(cov.unique) == [1, 0, 1]  # the pair (0, 2) sees it; 1 is not needed
    cov.remove(0)
    assert cov.uncovered == 1


def test_the_counts_match_the_library_coverage_on_a_cone_instance():
    problem = build(instances.NAMED["cones"]())
    model = SearchModel.from_problem(problem, problem.uavs)
    cov = CoverageState(model.views, model.opposite_deg)
    rng = np.random.default_rng(3)
    for v in rng.choice(model.n, size=model.n // 3, replace=False):
        cov.add(int(v))
    lib = coverable_by(problem.visibility, problem.candidates, model.orig[cov.chosen])
    assert (lib[problem.coverage.coverable] == cov.covered_mask()).all()
    assert model.views.has_partial


# --------------------------------------------------------------------------------------------
# Operators on hand-made cases


def test_a_redundant_viewpoint_is_dropped_the_costliest_first():
    # targets 0..2 on a line; 1 sees {0, 1}, 3 sees {1, 2}; 0 and 2 see {1} only: redundant
    points = [(0, 5), (0, 0), (10, 5), (20, 0)]
    model = plane_model(points, [[1], [0, 1], [1], [1, 2]], 3)
    plan = Plan(model, [[1, 0, 2, 3]])
    assert plan.drop_redundant() == 2
    assert plan.routes() == [[1, 3]]
    assert plan.feasible()


def test_a_swap_replaces_a_viewpoint_by_one_on_the_way():
    # 2 at (10, 30) is a detour; 3 at (10, 0) sees the same target on the way
    points = [(0, 0), (20, 0), (10, 30), (10, 0)]
    model = plane_model(points, [[0], [1], [2], [2]], 3)
    plan = Plan(model, [[0, 2, 1]])
    assert try_exchange(plan, [2])
    assert sorted(plan.routes()[0]) == [0, 1, 3] and plan.feasible()
    assert plan.cost() == pytest.approx(20.0)
    assert not try_exchange(plan, [3])  # nothing better left


def test_two_viewpoints_merge_into_one_that_sees_both_sets():
    # 1 and 2 see {1} and {2}; 4 in between sees both
    points = [(-10, 0), (0, 10), (0, -10), (10, 0), (0, 0)]
    model = plane_model(points, [[0], [1], [2], [3], [1, 2]], 4)
    plan = Plan(model, [[0, 1, 2, 3]])
    assert try_exchange(plan, [1, 2])
    assert plan.routes() == [[0, 4, 3]] and plan.feasible()
    assert plan.cost() == pytest.approx(20.0)
    # the descent gets there too (a swap of 1 for 4 makes 2 redundant, then it is dropped)
    plan = Plan(model, [[0, 1, 2, 3]])
    done = exchange_descent(plan, k=4)
    assert done["swaps"] + done["merges"] >= 1
    assert plan.routes() == [[0, 4, 3]]


def test_no_merge_when_the_one_candidate_does_not_see_both_sets():
    points = [(-10, 0), (0, 10), (0, -10), (10, 0), (0, 0)]
    model = plane_model(points, [[0], [1], [2], [3], [1]], 4)
    plan = Plan(model, [[0, 1, 2, 3]])
    assert not try_exchange(plan, [1, 2])
    assert sorted(plan.viewpoints().tolist()) == [0, 1, 2, 3]
    assert exchange_descent(plan, k=4)["merges"] == 0  # 4 may replace 1, never 1 and 2
    assert 2 in plan.viewpoints() and plan.feasible()


def test_two_opt_uncrosses_a_path():
    # the corners of a square visited crosswise
    points = [(0, 0), (10, 10), (10, 0), (0, 10)]
    model = plane_model(points, [[0], [1], [2], [3]], 4)
    plan = Plan(model, [[0, 1, 2, 3]])
    before = plan.cost()
    plan.activate_all()
    assert plan.improve() >= 1
    assert plan.cost() < before
    assert plan.cost() == pytest.approx(30.0)
    assert plan.cost() == pytest.approx(best_paths(points, 1))


def test_or_opt_moves_a_point_to_its_place():
    points = [(x, 0) for x in range(6)]
    model = plane_model(points, [[k] for k in range(6)], 6)
    plan = Plan(model, [[0, 1, 4, 2, 3, 5]])
    plan.activate_all()
    plan.improve()
    assert plan.cost() == pytest.approx(5.0)
    assert plan.routes()[0] in ([0, 1, 2, 3, 4, 5], [5, 4, 3, 2, 1, 0])


def test_viewpoints_move_between_paths_and_idle_uavs_are_used():
    # two clusters far apart, all in one UAV's path: the second UAV takes one cluster
    points = [(0, 0), (1, 0), (2, 0), (100, 0), (101, 0), (102, 0)]
    model = plane_model(points, [[k] for k in range(6)], 6, m=2)
    plan = Plan(model, [[0, 3, 1, 4, 2, 5], []])
    plan.activate_all()
    plan.improve()
    assert plan.cost() == pytest.approx(4.0)
    routes = [sorted(r) for r in plan.routes()]
    assert sorted(routes) == [[0, 1, 2], [3, 4, 5]]


def test_a_path_split_by_moving_its_separator_reaches_the_proven_optimum():
    """suite45's s45-28-flat-r80 with 2 UAVs: milp proves 1496.919 m optimal (60 s); the
    optimum hands a column of five viewpoints from one UAV to the other, which only a move of
    the separator between their paths does in one step (alns stopped at 1686.4 m without it)."""
    instance = read_instance(ROOT / "instances" / "suite45" / "s45-28-flat-r80.json")
    problem = build_problem(instance, uavs=2)
    solution = solve(problem, "alns", uavs=2, seed=0)
    assert verify_solution(instance, solution, problem, uavs=2).valid
    assert solution.total_length == pytest.approx(1496.919367036796, rel=1e-9)


def three_component_model(m=4, starts=None):
    """Component 0: five points on a line with one 48 m gap; component 1: four points 1 m
    apart; component 2: one point; no flight between components (``inf``)."""
    pts = np.array([(0, 0), (1, 0), (2, 0), (50, 0), (51, 0),
                    (1000, 0), (1001, 0), (1002, 0), (1003, 0), (5000, 0)], dtype=float)
    component = np.array([0] * 5 + [1] * 4 + [2])
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    d[component[:, None] != component[None]] = np.inf
    sep_out = None
    if starts is not None:
        sep_out = np.linalg.norm(np.asarray(starts, float)[:, None] - pts[None], axis=2)
    model = SearchModel.from_matrix(d, [np.array([k]) for k in range(10)], 10, m=m,
                                    sep_out=sep_out)
    model.component = component
    return model


def test_a_uav_moves_to_the_component_where_it_saves_more():
    """Every UAV flies: one path over the gap in component 0 (51 m), two in component 1
    (1 m each, not neighbours in the giant tour), one in component 2.  Joining component 1's
    paths costs 1 m and splitting the gap saves 48 m, but no move of the local search does
    both (the join alone costs): the transfer does."""
    model = three_component_model()
    start = [[5, 6], [0, 1, 2, 3, 4], [7, 8], [9]]
    plan = Plan(model, start)
    plan.activate_all()
    plan.improve()
    assert plan.cost() == pytest.approx(53.0)
    assert plan.transfer()
    plan.improve()
    assert plan.cost() == pytest.approx(6.0)
    assert sorted(sorted(r) for r in plan.routes()) == [[0, 1, 2], [3, 4], [5, 6, 7, 8], [9]]
    assert not plan.transfer()  # nothing left to gain
    again = Plan(model, start)
    assert again.finish() == pytest.approx(6.0)  # finish() transfers until nothing gains


def test_no_transfer_when_uavs_start_at_given_positions():
    model = three_component_model(starts=[(1000, 0), (0, 0), (1003, 0), (5000, 0)])
    plan = Plan(model, [[5, 6], [0, 1, 2, 3, 4], [7, 8], [9]])
    assert not plan.transfer()


def test_exchange_between_paths():
    # each UAV holds a point of the other's cluster: exchanging them fixes both
    points = [(0, 0), (1, 0), (100, 0), (101, 0)]
    model = plane_model(points, [[k] for k in range(4)], 4, m=2)
    plan = Plan(model, [[0, 2], [3, 1]])
    plan.activate_all()
    plan.improve()
    assert plan.cost() == pytest.approx(2.0)


def test_paths_begin_at_their_start_positions():
    # start at the origin: the path must run outwards, so the reversed order is fixed
    points = [(10, 0), (20, 0), (30, 0)]
    model = plane_model(points, [[0], [1], [2]], 3, starts=[(0, 0)])
    assert model.asymmetric
    plan = Plan(model, [[2, 1, 0]])
    assert plan.cost() == pytest.approx(50.0)
    plan.activate_all()
    plan.improve()
    assert plan.routes() == [[0, 1, 2]] and plan.cost() == pytest.approx(30.0)


def test_two_starts_share_the_work_by_position():
    points = [(1, 0), (2, 0), (101, 0), (102, 0)]
    model = plane_model(points, [[k] for k in range(4)], 4, m=2, starts=[(0, 0), (100, 0)])
    plan = Plan(model, [[2, 3, 0, 1], []])
    plan.activate_all()
    plan.improve()
    assert plan.routes() == [[0, 1], [2, 3]]
    assert plan.cost() == pytest.approx(4.0)


def line_plan(n=10, m=1):
    points = [(10 * x, 0) for x in range(n)]
    model = plane_model(points, [[k] for k in range(n)], n, m=m)
    return Plan(model, [list(range(n))] + [[] for _ in range(m - 1)])


@pytest.mark.parametrize("kind", [kn.RANDOM, kn.RELATED, kn.WORST, kn.SEGMENT, kn.OVERLAP])
def test_each_ruin_removes_q_viewpoints_and_reports_what_they_uncover(kind):
    plan = line_plan()
    rng = np.random.default_rng(5)
    uncovered = plan.destroy(kind, 4, rng)
    assert plan.removed.size == 4 and np.unique(plan.removed).size == 4
    assert sorted(uncovered.tolist()) == sorted(plan.removed.tolist())  # target k is k's own
    assert not np.isin(plan.tour, plan.removed).any()
    assert plan.cov.uncovered == 4


def test_related_ruin_removes_a_viewpoint_and_its_nearest():
    plan = line_plan()
    plan.destroy(kn.RELATED, 3, np.random.default_rng(1))
    removed = sorted(plan.removed.tolist())
    assert removed[-1] - removed[0] == 2  # three neighbours on the line


def test_segment_ruin_removes_consecutive_viewpoints_of_one_path():
    plan = line_plan(m=2)
    plan.destroy(kn.SEGMENT, 4, np.random.default_rng(2))
    removed = sorted(plan.removed.tolist())
    assert removed == list(range(removed[0], removed[0] + 4))


def test_worst_ruin_prefers_the_largest_detour():
    points = [(0, 0), (10, 0), (20, 50), (30, 0), (40, 0)]
    model = plane_model(points, [[k] for k in range(5)], 5)
    hits = 0
    for seed in range(40):
        plan = Plan(model, [[0, 1, 2, 3, 4]])
        plan.destroy(kn.WORST, 1, np.random.default_rng(seed))
        hits += plan.removed.tolist() == [2]
    assert hits >= 20  # rank 0 with probability 5**(-1/3) = 58%; others at most 10% each


def test_overlap_ruin_removes_the_viewpoints_that_share_targets():
    points = [(0, 0), (10, 0), (20, 0), (30, 0)]
    # 0 and 2 share targets {0, 1}, 1 and 3 share {2}: a ruin of two takes one pair
    model = plane_model(points, [[0, 1], [2, 4], [0, 1, 3], [2, 5]], 6)
    seen = set()
    for seed in range(10):
        plan = Plan(model, [[0, 1, 2, 3]])
        plan.destroy(kn.OVERLAP, 2, np.random.default_rng(seed))
        pair = tuple(sorted(plan.removed.tolist()))
        assert pair in ((0, 2), (1, 3))
        seen.add(pair)
    assert len(seen) == 2


def test_swap_and_merge_ruins_remove_one_and_two_neighbours():
    plan = line_plan()
    plan.destroy(kn.SWAP, 5, np.random.default_rng(0))
    assert plan.removed.size == 1
    plan = line_plan()
    plan.destroy(kn.MERGE, 5, np.random.default_rng(0), k=1)
    a, b = sorted(plan.removed.tolist())
    assert b - a == 1


def test_recreate_covers_by_coverage_per_added_distance():
    # target 1 is seen by 1 (far off the way) and 2 (on the way): the cheap one is chosen;
    # targets 2 and 3 by 3 (both, a detour of 2) or 4 and 5 (one each, on the way, free)
    points = [(0, 0), (5, 20), (5, 0), (10, 1), (10, 0), (12, 0), (20, 0)]
    normal = [[0], [1], [1], [2, 3], [2], [3], [4]]
    model = plane_model(points, normal, 5)
    plan = Plan(model, [[0, 6]])
    plan.recreate(np.array([1, 2, 3]))
    chosen = sorted(plan.viewpoints().tolist())
    assert 2 in chosen and 1 not in chosen
    assert plan.feasible()


def test_recreate_with_single_prefers_one_candidate_that_covers_everything():
    points = [(0, 0), (10, 0), (5, 3), (4, 0), (6, 0)]
    normal = [[0], [1], [2, 3], [2], [3]]
    model = plane_model(points, normal, 4)
    plan = Plan(model, [[0, 1]])
    plan.recreate(np.array([2, 3]), single=True)
    assert sorted(plan.viewpoints().tolist()) == [0, 1, 2]


def test_recreate_avoids_banned_viewpoints_unless_only_they_can_cover():
    points = [(0, 0), (5, 0), (5, 1), (10, 0)]
    model = plane_model(points, [[0], [1], [1], [2]], 3)
    plan = Plan(model, [[0, 1, 3]])
    uncovered = plan.remove([1])
    plan.recreate(uncovered, banned=np.array([1]))
    assert sorted(plan.viewpoints().tolist()) == [0, 2, 3]
    # only 2 sees target 1 now: banned or not, it comes back
    model = plane_model(points, [[0], [1], [], [2]], 3)
    plan = Plan(model, [[0, 1, 3]])
    uncovered = plan.remove([1])
    plan.recreate(uncovered, banned=np.array([1]))
    assert sorted(plan.viewpoints().tolist()) == [0, 1, 3]


def test_recreate_raises_when_nothing_can_cover():
    points = [(0, 0), (10, 0)]
    model = plane_model(points, [[0], [1]], 3)  # nobody sees target 2
    plan = Plan(model, [[0, 1]])
    with pytest.raises(Infeasible):
        plan.recreate(np.array([2]))


# --------------------------------------------------------------------------------------------
# Acceptance and weights


def test_annealing_accepts_improvements_always_and_worse_plans_less_as_it_cools():
    rng = np.random.default_rng(0)
    sa = SimulatedAnnealing(reference=100.0, iterations=1000, start=0.01, end=0.0001)
    assert sa(rng, 100.0, 100.0, 99.0, 500)
    early = np.mean([sa(rng, 100.0, 100.0, 101.0, 0) for _ in range(2000)])
    late = np.mean([sa(rng, 100.0, 100.0, 101.0, 1000) for _ in range(2000)])
    assert early == pytest.approx(0.5, abs=0.05)  # 1% worse at the start: probability 1/2
    assert late < 0.01


def test_record_to_record_accepts_within_the_threshold_of_the_best():
    rr = RecordToRecord(reference=100.0, iterations=100, start=0.02, end=0.0)
    rng = np.random.default_rng(0)
    assert rr(rng, 100.0, 100.0, 101.9, 0) and not rr(rng, 100.0, 100.0, 102.1, 0)
    assert not rr(rng, 100.0, 100.0, 100.5, 100)


def test_roulette_weights_move_towards_the_scores():
    wheel = RouletteWheel(2, 2, scores=(10, 5, 1, 0), decay=0.5)
    wheel.update(0, 1, BEST)
    wheel.update(1, 0, REJECTED)
    assert wheel.destroy[0] == pytest.approx(5.5) and wheel.destroy[1] == pytest.approx(0.5)
    rng = np.random.default_rng(0)
    picks = [wheel.select(rng)[0] for _ in range(2000)]
    assert np.mean(picks) == pytest.approx(0.5 / 6.0, abs=0.03)
    wheel.update(0, 0, ACCEPTED)
    assert wheel.destroy[0] == pytest.approx(3.25)


# --------------------------------------------------------------------------------------------
# The solver on the model


def _text(solution) -> str:
    data = json.loads(format_solution(solution))
    data["runtime_s"] = 0
    data["statistics"] = {k: v for k, v in data["statistics"].items() if "seconds" not in k}
    return json.dumps(data, sort_keys=True)


@pytest.mark.parametrize("case", ["small-hills", "cones", "with-starts", "small-21-cones-starts"])
def test_plans_verify_see_everything_and_are_no_longer_than_the_start(case):
    data = instances.NAMED[case]()
    problem = build(data)
    solution = solve(problem, "alns", seed=3, params={"iterations": 300})
    assert solution.status == "feasible"
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    assert report.seen == report.coverable == solution.coverage.seen
    stats = solution.statistics
    assert solution.total_length <= min(stats["init_lengths"].values()) + 1e-6
    assert solution.total_length == pytest.approx(stats["length"], rel=1e-9)
    assert stats["iterations"] == 3 * 300  # the default: three starts of 300
    assert stats["stopped_by"] == "iterations"
    assert set(stats["operators"]["destroy"]) == {"random", "related", "worst", "segment",
                                                  "overlap", "swap", "merge"}


def test_the_same_seed_gives_the_same_file_and_another_seed_may_not():
    data = instances.NAMED["cones"]()
    first = solve(build(data), "alns", seed=11, params={"iterations": 200})
    warm = build(data)
    solve(warm, "pdv")  # rows already cached must not change the plan
    again = solve(warm, "alns", seed=11, params={"iterations": 200})
    assert _text(first) == _text(again)


def test_the_clock_only_caps_and_says_so():
    problem = build(instances.NAMED["small-hills"]())
    capped = solve(problem, "alns", params={"iterations": 10**7, "max_seconds": 0.3})
    assert capped.status == "time_limit"
    assert capped.statistics["stopped_by"] == "time_limit"
    assert capped.coverage.seen == capped.coverage.coverable  # the best plan, complete
    assert verify_solution(problem.instance, capped, problem).valid


def test_iterations_zero_is_the_polished_start():
    problem = build(instances.NAMED["small-hills"]())
    polished = solve(problem, "alns", params={"iterations": 0, "init": "pdv"})
    pdv = solve(problem, "pdv")
    assert polished.total_length <= pdv.total_length + 1e-9
    assert polished.statistics["init"] == "pdv"


def test_start_zero_draws_from_the_seed_itself_and_the_others_from_their_own_streams():
    first = [start_rng(7, s).random() for s in range(3)]
    assert first[0] == np.random.default_rng(7).random()
    assert len(set(first)) == 3
    assert start_rng(7, 2).random() == first[2]  # deterministic


def test_more_starts_keep_the_best_search_and_report_each():
    problem = build(instances.NAMED["cones"]())
    one = solve(problem, "alns", seed=5, params={"iterations": 150, "starts": 1})
    three = solve(problem, "alns", seed=5, params={"iterations": 150, "starts": 3})
    stats = three.statistics
    assert [s["iterations"] for s in stats["starts"]] == [150, 150, 150]
    assert stats["iterations"] == 450 and stats["stopped_by"] == "iterations"
    # start 0 is the single search, to the last digit; the plan kept is the best start's
    assert stats["starts"][0]["best"] == one.statistics["length"]
    bests = [s["best"] for s in stats["starts"]]
    assert stats["length"] == min(bests) == bests[stats["best_start"]]
    assert three.total_length <= one.total_length + 1e-9
    assert verify_solution(problem.instance, three, problem).valid
    lengths = [value for _, value in stats["trajectory"]]
    its = [it for it, _ in stats["trajectory"]]
    assert lengths == sorted(lengths, reverse=True) and len(set(lengths)) == len(lengths)
    assert its == sorted(its) and its[-1] <= 450
    assert lengths[-1] == pytest.approx(stats["length"])
    def used(solution):
        return sum(v["used"] for v in solution.statistics["operators"]["destroy"].values())

    assert used(one) < used(three) <= 450  # summed over the starts


def test_a_second_start_leaves_the_basin_the_first_stays_in():
    """suite45's s45-37 with 5 UAVs: the search from seed 0 stays 10% above milp's proven
    optimum (715.88 m, reports/alns.md) whatever its iterations; another stream reaches it."""
    problem = build_problem(read_instance(ROOT / "instances" / "suite45" /
                                          "s45-37-undulations-r80.json"))
    one = solve(problem, "alns", uavs=5, seed=0, params={"starts": 1})
    three = solve(problem, "alns", uavs=5, seed=0)  # the default: 3 starts
    assert one.total_length > 780.0
    assert three.total_length == pytest.approx(715.88, abs=0.01)
    assert three.statistics["best_start"] > 0


def test_the_clock_caps_all_starts_together():
    problem = build(instances.NAMED["small-hills"]())
    capped = solve(problem, "alns", params={"iterations": 10**7, "max_seconds": 0.3,
                                            "starts": 4})
    assert capped.status == "time_limit"
    assert len(capped.statistics["starts"]) == 1  # the first start had the whole budget
    assert verify_solution(problem.instance, capped, problem).valid


def test_a_time_limit_leaves_the_search_its_share(monkeypatch):
    """The second initial plan gets at most half of what the limit leaves, the search the
    rest: here decoupled-a takes all the time it is given (it waits for its deadline, as on a
    real DEM under load) and the search still runs (reports/limits.md measures jacksboro)."""
    real = DecoupledASolver.solve

    def all_it_is_given(self, problem, uavs, params, seed, time_limit):
        clock = deadline.current().within(time_limit)
        while not clock.expired():
            time.sleep(0.01)
        return real(self, problem, uavs, params, seed, 0.0)

    monkeypatch.setattr(DecoupledASolver, "solve", all_it_is_given)
    problem = build(instances.NAMED["small-hills"]())
    solution = solve(problem, "alns", time_limit=2.0, params={"iterations": 10**7})
    stats = solution.statistics
    assert 0 < stats["init_limit_seconds"]["decoupled-a"] <= 1.0
    assert stats["init_status"]["decoupled-a"] == "time_limit" and stats["init"] == "pdv"
    assert stats["iterations"] > 0
    assert solution.status == "time_limit" and stats["stopped_by"] == "time_limit"
    assert verify_solution(problem.instance, solution, problem).valid


def test_a_limit_that_does_not_strike_changes_nothing():
    """The shares are caps: under a limit far above what the run takes, the same plan to the
    last digit as without one (the initial plans' limits aside, recorded)."""
    problem = build(instances.NAMED["cones"]())
    free = solve(problem, "alns", seed=2, params={"iterations": 30})
    capped = solve(build(instances.NAMED["cones"]()), "alns", seed=2, time_limit=600,
                   params={"iterations": 30})
    assert "init_limit_seconds" not in free.statistics
    assert 290 < capped.statistics.pop("init_limit_seconds")["decoupled-a"] <= 300
    assert capped.status == free.status == "feasible"
    assert _text(capped) == _text(free)


@pytest.mark.parametrize("given, key", [(["init=greedy"], "param init"),
                                        (["iterations=-1"], "param iterations"),
                                        (["accept=tabu"], "param accept"),
                                        (["ruin=1.5"], "param ruin"),
                                        (["k=0"], "param k"),
                                        (["starts=0"], "param starts")])
def test_parameters_are_range_checked(given, key):
    problem = build(instances.NAMED["small-hills-25"]())
    with pytest.raises(InputError, match=key):
        solve(problem, "alns", params=given)


def test_record_to_record_and_decoupled_start_work_too():
    problem = build(instances.NAMED["with-starts"]())
    solution = solve(problem, "alns", params={"accept": "record", "init": "decoupled-a",
                                              "iterations": 200})
    assert solution.statistics["init"] == "decoupled-a"
    assert verify_solution(problem.instance, solution, problem).valid


# --------------------------------------------------------------------------------------------
# Fleet rules: launch sites, sorties that return, several sorties allowed


def closed_length(points, base, order):
    pts = np.asarray(points, dtype=float)
    stops = [np.asarray(base, float)] + [pts[k] for k in order] + [np.asarray(base, float)]
    return float(sum(np.linalg.norm(a - b) for a, b in zip(stops[:-1], stops[1:], strict=True)))


def test_closed_paths_return_to_their_launch_site():
    points = [(10, 0), (10, 10), (0, 10)]
    model = plane_model(points, [[0], [1], [2]], 3, starts=[(0, 0)])
    model.returns = True
    model.set_bases(model.sep_out.copy())
    plan = Plan(model, [[1, 0, 2]])
    assert plan.mode == kn.FIXED
    assert plan.cost() == pytest.approx(closed_length(points, (0, 0), [1, 0, 2]))
    plan.activate_all()
    plan.improve()
    assert plan.cost() == pytest.approx(40.0)  # around the square


def test_an_anchor_moves_along_its_closed_tour_for_free():
    points = [(0, 0), (10, 0), (10, 10), (0, 10), (5, -3)]
    model = plane_model(points, [[k] for k in range(5)], 5)
    model.returns = model.anchored = True
    plan = Plan(model, [[0, 4, 1, 2, 3]])
    assert list(plan.anchors) == [0] and plan.viewpoints().tolist() == [4, 1, 2, 3]
    before = plan.cost()
    assert before == pytest.approx(closed_length(points, points[0], [4, 1, 2, 3]))
    rng = np.random.default_rng(0)
    for _ in range(5):
        assert plan.rebase(rng)
        assert plan.cost() == pytest.approx(before)
        route = plan.routes()[0]
        assert sorted(route) == [0, 1, 2, 3, 4]
        assert closed_length(points, points[route[0]], route[1:]) == pytest.approx(before)
    # the old anchor is an ordinary viewpoint now: a ruin can take it
    assert 0 in plan.viewpoints()


def fleet_demo(**fleet) -> dict:
    data = instances.demo()
    data["candidates"] = {"stride": 2}
    data["fleet"] = {"speed": {"cruise": 12, "climb": 4, "descent": 3, "capture": 2}, **fleet}
    return data


@pytest.mark.parametrize("fleet", [{"launch": [940, 220]},
                                   {"launch": [[940, 220], [900, 300], [940, 220]],
                                    "return": True},
                                   {"return": True},
                                   {"return": True, "sorties": 3},
                                   {"launch": [940, 220], "sorties": 2}],
                         ids=["launch", "launch-return", "return", "return-sorties",
                              "launch-sorties"])
def test_fleet_plans_verify_and_are_no_longer_than_pdv(fleet):
    problem = build(fleet_demo(**fleet))
    solution = solve(problem, "alns", seed=1, params={"iterations": 150})
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    assert solution.status == "feasible" and report.seen == report.coverable
    assert solution.makespan_s is not None
    pdv = solve(problem, "pdv")
    assert solution.total_length <= pdv.total_length + 1e-6
    if fleet.get("return"):
        for plan in solution.uavs:
            for sortie in plan.sorties:
                assert np.allclose(sortie.flight[0], sortie.flight[-1])


def test_limits_and_the_makespan_objective_are_supported():
    """The mission rules alns splits routes for (tests/solvers/test_alns_fleet.py has the cases)."""
    for fleet in ({"launch": [940, 220], "return": True, "endurance": 400, "sorties": 4},
                  {"objective": "makespan"}):
        problem = build(fleet_demo(**fleet))
        solution = solve(problem, "alns", seed=1, params={"iterations": 50})
        report = verify_solution(problem.instance, solution, problem)
        assert report.valid, [v.message for v in report.violations]
        assert solution.total_length <= solve(problem, "pdv").total_length + 1e-6 or \
            solution.makespan_s <= solve(problem, "pdv").makespan_s + 1e-6
