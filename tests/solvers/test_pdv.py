"""The paper's PDV greedy: Fig. 1, the metric replayed by brute force, starts, bookkeeping."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import instances
from conftest import build, instance_dict
from solvers.pdv import PDVSolver
from solvers.pdv.route import FREE, Route
from tcover.formats.instance import parse_instance
from tcover.model.coverage import SeenTracker, coverable_by
from tcover.model.visibility import NORMAL_VIEW, PARTIAL_VIEW, view_reference, views_opposite
from tcover.solve import solve
from tcover.verify import verify_solution

#: Paper Fig. 1 as a one-dimensional terrain: a profile (metres, 10 m apart) repeated on three
#: rows, flown at most 6 m above the ground with no outposts, viewpoints every second node.
FIG1_PROFILE = [0.0, 0.0, 0.0, 0.1, 0.7, 2.5, 6.7, 13.1, 19.1, 20.4, 16.1, 10.0, 6.6, 8.2, 13.5,
                18.2, 18.2, 13.3, 7.1, 2.8, 1.0, 2.0, 7.4, 11.0, 6.2]


def fig1_instance() -> dict:
    return instance_dict(name="fig1", terrain={"heights": [FIG1_PROFILE] * 3, "cell_size": 10},
                         outposts=[], uavs=2, candidates={"stride": 2},
                         flight={"clearance": 2, "max_agl": 6, "margin": 1, "levels": 1})


def _open_path(order, d) -> float:
    return sum(d[a, b] for a, b in zip(order[:-1], order[1:], strict=True))


def best_two_uav_plan(points, d) -> float:
    """Shortest total length of two open paths that together visit ``points`` (brute force)."""
    best = np.inf
    points = list(points)
    for mask in range(1 << (len(points) - 1)):
        groups = ([p for i, p in enumerate(points) if mask >> i & 1],
                  [p for i, p in enumerate(points) if not mask >> i & 1])
        best = min(best, sum(min((_open_path(o, d) for o in itertools.permutations(g)),
                                 default=0.0) for g in groups))
    return best


def test_fig1_visiting_more_points_beats_the_fewest_guards():
    problem = build(fig1_instance())
    cov = problem.coverage.coverable
    sees = problem.visibility.dense()[:, cov]
    d = problem.distances.site_rows(problem.candidates.graph_node)
    # The fewest guards: every minimum set cover, by enumeration.
    for size in range(1, 5):
        covers = [c for c in itertools.combinations(range(len(sees)), size)
                  if sees[list(c)].any(axis=0).all()]
        if covers:
            break
    assert size == 3
    guard_plan = min(best_two_uav_plan(c, d) for c in covers)
    solution = solve(problem, "pdv")
    assert verify_solution(problem.instance, solution, problem).valid
    # PDV visits more points than the fewest guards and flies about half as far.
    assert solution.viewpoint_count == 4
    assert [len(p.viewpoints) for p in solution.uavs] == [2, 2]
    assert solution.total_length < 0.6 * guard_plan
    assert guard_plan == pytest.approx(85.74, abs=0.01)


# --------------------------------------------------------------------------------------------
# The greedy replayed independently: every pick maximises the paper's metric.


def _slots(route, e, d, fixed_head=False):
    """(cost, position) of every edge-breaking insertion of ``e`` into ``route``.

    Distances are taken from the rows of the route's stops (``d[stop, e]``), as a route keeps
    them; Dijkstra distances are symmetric only to the last bits.
    """
    slots = [] if fixed_head else [(d[route[0], e], 0)]
    slots += [(max(d[a, e] + d[b, e] - d[a, b], 0.0), i + 1)
              for i, (a, b) in enumerate(zip(route[:-1], route[1:], strict=True))]
    return slots + [(d[route[-1], e], len(route))]


def _insertion(route, e, d, fixed_head=False) -> float:
    """Cheapest edge-breaking insertion of ``e`` into ``route`` (``inf`` for no route)."""
    return min(c for c, _ in _slots(route, e, d, fixed_head)) if route else np.inf


def _insert(route, e, d, fixed_head=False):
    """Insert at the cheapest slot, the front-most among equal costs."""
    slots = _slots(route, e, d, fixed_head)
    cost = min(c for c, _ in slots)
    route.insert(min(i for c, i in slots if c == cost), e)


def replay(problem, solution, alpha, beta):
    """Re-derive every pick of the trace from scratch; returns the replayed routes."""
    trace = solution.statistics["trace"]
    vis, cands = problem.visibility, problem.candidates
    normal = vis.dense()
    unseen = problem.coverage_for(len(solution.uavs)).coverable.copy()
    d = problem.distances.site_rows(cands.graph_node)
    chosen: list[int] = []

    def gains():
        v = (normal & unseen).sum(axis=1).astype(float)
        v[chosen] = 0
        return v

    def pick(k):
        chosen.append(k)
        unseen[normal[k]] = False

    starts, paths = [], {}
    allocation = [t for t in trace if t[0] == "allocate"]
    for phase, k, _r, gain, _cost in trace:
        if phase != "spread":
            break
        v = gains()
        comp = int(cands.component[k])
        if comp not in paths:  # first start of a component: by visibility alone
            assert gain == v[k] == v[cands.component == comp].max()
            paths[comp] = [k]
        else:
            dd = np.array([_insertion(paths[int(cands.component[e])], e, d)
                           for e in range(cands.count)])
            with np.errstate(invalid="ignore"):
                score = np.where((v > 0) & np.isfinite(dd), dd ** (1 - beta) * v ** beta,
                                 -np.inf)
            assert score[k] == pytest.approx(score.max(), rel=1e-12)
            _insert(paths[comp], k, d)
        starts.append(k)
        pick(k)
    routes = [[s] for s in starts]
    for _phase, k, r, gain, cost in allocation:
        v = gains()
        dd = np.array([[_insertion(route, e, d) for e in range(cands.count)] for route in routes])
        ok = (v > 0) & np.isfinite(dd)
        free = ok & (dd <= FREE) & (alpha < 1)
        if free.any():
            assert free[r, k] and v[k] == v[free.any(axis=0)].max()
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                score = np.where(ok, v ** alpha / dd ** (1 - alpha), -np.inf)
            assert score[r, k] == pytest.approx(score.max(), rel=1e-9)
        assert gain == v[k] and cost == pytest.approx(dd[r, k], rel=1e-9, abs=1e-9)
        _insert(routes[r], k, d)
        pick(k)
    assert not unseen.any()
    return routes


@pytest.mark.parametrize("alpha", [1.0, 0.7, 0.3, 0.0])
@pytest.mark.parametrize("name", ["small-hills", "demo"])
def test_every_pick_maximises_the_metric(name, alpha):
    problem = build(instances.NAMED[name](), uavs=3)
    solution = solve(problem, "pdv", params={"alpha": alpha}, uavs=3)
    routes = replay(problem, solution, alpha, beta=0.22)
    ordered = [problem.candidates.xyz[r] for r in routes]
    for plan, expected in zip(solution.uavs, ordered, strict=True):
        np.testing.assert_array_equal(plan.viewpoints, expected)


def test_alpha_one_picks_by_visibility_and_alpha_zero_by_distance():
    problem = build(instances.demo())
    by_view = solve(problem, "pdv", params={"alpha": 1.0}).statistics["trace"]
    by_distance = solve(problem, "pdv", params={"alpha": 0.0}).statistics["trace"]
    gains = [t[3] for t in by_view if t[0] == "allocate"]
    assert gains == sorted(gains, reverse=True)  # V only falls as targets get seen
    steps = [t[4] for t in by_distance if t[0] == "allocate"]
    assert np.median(steps) < np.median([t[4] for t in by_view if t[0] == "allocate"])


def test_spread_out_puts_a_start_in_every_active_component():
    problem = build(instances.two_shadows(uavs=2))
    solution = solve(problem, "pdv")
    comps = {int(problem.candidates.component[k]) for k in solution.statistics["spread_points"]}
    assert comps == set(problem.coverage.active_components) and len(comps) == 2


def test_start_positions_are_honoured():
    problem = build(instances.with_starts())
    solution = solve(problem, "pdv")
    for plan, node in zip(solution.uavs, problem.start_nodes, strict=True):
        np.testing.assert_array_equal(plan.flight[0], problem.graph.xyz[node])
    assert "spread" not in {t[0] for t in solution.statistics["trace"]}
    assert verify_solution(problem.instance, solution, problem).valid


def test_beta_controls_how_far_apart_the_starts_are():
    problem = build(instances.demo(), uavs=4)
    d = problem.distances
    spread = {}
    for beta in (0.0, 1.0):
        starts = solve(problem, "pdv", params={"beta": beta}, uavs=4).statistics["spread_points"]
        nodes = problem.candidates.graph_node[[s for s in starts if s is not None]]
        spread[beta] = np.mean([d.distance(a, b) for a, b in itertools.combinations(nodes, 2)
                                if np.isfinite(d.distance(a, b))])
    assert spread[0.0] > spread[1.0]


# --------------------------------------------------------------------------------------------
# Incremental bookkeeping against recomputation from scratch.


@given(seed=st.integers(0, 10_000), n=st.integers(3, 25), steps=st.integers(1, 12),
       fixed=st.booleans())
def test_route_insertion_costs_equal_recomputation(seed, n, steps, fixed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 100, size=(n + 1, 2))
    d = np.linalg.norm(pts[:, None] - pts[None, :], axis=2)  # row n: a fixed start
    head = n if fixed else 0
    route = Route.start(-1 if fixed else 0, d[head, :n].copy(), fixed_head=fixed)
    plain = [head]
    for k in rng.permutation([i for i in range(n) if fixed or i != 0])[:steps]:
        k = int(k)
        expected = [_insertion(plain, e, d, fixed_head=fixed) for e in range(n)]
        np.testing.assert_allclose(np.maximum(route.best, 0), expected, rtol=1e-12, atol=1e-9)
        route.insert(k, d[k, :n].copy())
        _insert(plain, k, d, fixed_head=fixed)
        assert [s if s >= 0 else n for s in route.stops] == plain


@pytest.mark.parametrize("name", ["cones", "small-hills"])
def test_gains_equal_recomputation_after_every_view(name):
    problem = build(instances.NAMED[name]())
    vis, cands = problem.visibility, problem.candidates
    cov = problem.coverage.coverable
    weight = 0.5
    tracker = SeenTracker(vis, cands, cov, weight)
    normal, partial = vis.dense(), vis.dense(partial=True)
    taken = []
    for k in np.random.default_rng(1).permutation(cands.count)[:40]:
        tracker.see(int(k))
        taken.append(int(k))
        seen = coverable_by(vis, cands, np.array(taken)) & cov
        unseen = cov & ~seen
        assert tracker.remaining == unseen.sum()
        expected = (normal & unseen).sum(1) + weight * (partial & unseen).sum(1)
        np.testing.assert_allclose(tracker.gain, expected)


def test_partial_views_count_only_in_opposite_pairs():
    """Every target the verifier counts as seen has a normal view or two partial views more
    than 120° apart, by the scalar reference rules over every viewpoint."""
    data = instances.cones()
    problem = build(data)
    solution = solve(problem, "pdv")
    report = verify_solution(parse_instance(json.dumps(data)), solution, problem)
    assert report.valid
    sensor, vis = problem.instance.sensor, problem.visibility
    viewpoints = np.concatenate([p.viewpoints for p in solution.uavs])
    seen = 0
    for p in np.flatnonzero(problem.coverage.coverable):
        kinds = [view_reference(problem.terrain, v, vis.target_xyz[p], vis.normals[p], sensor)
                 for v in viewpoints]
        partial = [v for v, kind in zip(viewpoints, kinds, strict=True) if kind == PARTIAL_VIEW]
        if NORMAL_VIEW in kinds or any(
                views_opposite(vis.target_xyz[p], vis.normals[p], a, b, 120.0)
                for a, b in itertools.combinations(partial, 2)):
            seen += 1
    assert seen == report.seen == solution.coverage.seen == problem.coverage.n_coverable
    pairs_only = solution.coverage.seen - int((vis.dense()[np.unique(
        [np.flatnonzero((problem.candidates.xyz == v).all(1))[0] for v in viewpoints])]
        .any(axis=0) & problem.coverage.coverable).sum())
    assert pairs_only > 0  # some targets are seen only through an opposite pair


# --------------------------------------------------------------------------------------------
# Missions (issue 12; tests/solvers/test_pdv_fleet.py has the rest): without a fleet, the paper's run.


def test_without_a_fleet_the_run_is_the_papers():
    """No ``fleet`` section: no sorties in the result, the paper's trace, the plan unchanged
    (the replay above holds it to every pick)."""
    problem = build(instances.demo())
    result = PDVSolver().solve(problem, 3, {"alpha": 0.7, "beta": 0.22}, 0, None)
    assert result.sorties is None
    assert result.statistics["trace_columns"] == ["phase", "candidate", "uav", "gain",
                                                  "insertion_m"]
    assert "stopped" not in result.statistics


def test_with_a_fleet_the_trace_names_the_sortie_and_its_seconds():
    data = instances.demo()
    data["fleet"] = {"launch": [940, 220], "return": True, "endurance": 600, "sorties": 3}
    problem = build(data)
    result = PDVSolver().solve(problem, 3, {"alpha": 0.7, "beta": 0.22}, 0, None)
    assert result.sorties is not None and len(result.sorties) == 3
    columns = result.statistics["trace_columns"]
    assert columns[3] == "sortie" and columns[-1] == "insertion_s"
    assert all(len(row) == len(columns) for row in result.statistics["trace"])
    assert result.statistics["stopped"] in ("everything seen", "nothing fits")
