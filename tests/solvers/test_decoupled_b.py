"""Method B: one cluster per UAV, paths inside their clusters, redundancy counted."""

from __future__ import annotations

import numpy as np
import pytest

import instances
from conftest import build
from solvers.decoupled_b import DecoupledBSolver, cluster_counts, kmeans_labels, open_tour
from tcover.model.coverage import coverable_by
from tcover.solve import solve


@pytest.fixture(scope="module")
def demo():
    return build(instances.demo())


@pytest.mark.parametrize("uavs", [3, 4, 6])
def test_exactly_one_cluster_per_uav_and_paths_stay_in_them(demo, uavs):
    solver = DecoupledBSolver()
    clusters = solver._clusters(demo, uavs, np.random.default_rng(5))
    assert len(clusters) == uavs and all(len(c) > 0 for c in clusters)
    assert sorted(np.concatenate(clusters).tolist()) == list(range(demo.candidates.count))
    for c in clusters:  # clusters never span components
        assert len(set(demo.candidates.component[c].tolist())) == 1
    result = solver.solve(demo, uavs, {}, 5, None)
    for route, members in zip(result.routes, clusters, strict=True):
        assert set(route) <= set(members.tolist())
    assert result.statistics["clusters"] == [len(c) for c in clusters]


def test_redundancy_is_counted_and_reported(demo):
    solution = solve(demo, "decoupled-b", uavs=4, seed=2)
    vis, cands, cov = demo.visibility, demo.candidates, demo.coverage_for(4).coverable
    stats = solution.statistics
    # Recomputed from the flown viewpoints: which clusters' guards see each target.
    seen = [coverable_by(vis, cands, np.flatnonzero((cands.xyz[:, None] == p.viewpoints[None])
                                                    .all(axis=2).any(axis=1))) & cov
            for p in solution.uavs]
    multiplicity = np.sum(seen, axis=0)
    assert stats["redundant_targets"] == int((multiplicity >= 2).sum()) > 0
    assert stats["redundant_views"] == int(np.maximum(multiplicity - 1, 0).sum())
    assert stats["guards"] == solution.viewpoint_count


def test_more_clusters_more_redundancy_on_the_demo(demo):
    """The paper's explanation of B's trend: more clusters, more guards seeing the same."""
    redundant = [solve(demo, "decoupled-b", uavs=m, seed=0).statistics["redundant_targets"]
                 for m in (3, 6, 9)]
    assert redundant[0] < redundant[-1]


def test_cluster_counts_give_every_component_one_and_the_rest_by_size():
    assert cluster_counts([100, 10], 2) == [1, 1]
    assert cluster_counts([100, 10], 5) == [4, 1]
    assert cluster_counts([3, 1], 9) == [3, 1]  # never more clusters than candidates


def test_kmeans_labels_have_no_empty_cluster_and_follow_the_seed():
    pts = np.random.default_rng(0).uniform(0, 10, size=(40, 2))
    a = kmeans_labels(pts, 5, np.random.default_rng(1))
    b = kmeans_labels(pts, 5, np.random.default_rng(1))
    assert (a == b).all() and set(a.tolist()) == set(range(5))


def test_tours_open_at_their_longest_edge_or_at_the_start():
    # Four corners of a 10×1 rectangle: the tour drops one long side.
    pts = np.array([[0, 0], [10, 0], [10, 1], [0, 1]], float)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    path = open_tour([0, 1, 2, 3], d)
    assert sum(d[a, b] for a, b in zip(path[:-1], path[1:], strict=True)) == pytest.approx(12)
    fixed = open_tour([0, 1, 2, 3], d, fixed=2)
    assert fixed[0] == 2 and sorted(fixed) == [0, 1, 2, 3]
    assert sum(d[a, b] for a, b in zip(fixed[:-1], fixed[1:], strict=True)) == pytest.approx(12)


# --------------------------------------------------------------------------------------------
# Missions (issue 12): launch sites and return; the rest refused


SPEED = {"cruise": 12, "climb": 4, "descent": 3, "capture": 2}


def demo_fleet(fleet: dict, uavs: int = 3) -> dict:
    data = instances.demo()
    data["candidates"] = {"stride": 2}
    data["uavs"] = uavs
    data["fleet"] = dict(fleet, speed=SPEED)
    return data


def _verified(data, **kwargs):
    from tcover.verify import verify_solution

    problem = build(data)
    solution = solve(problem, "decoupled-b", **kwargs)
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    assert solution.status == "feasible"
    return problem, solution


def test_decoupled_b_declares_launch_and_return_only():
    caps = DecoupledBSolver.capabilities
    assert caps.launch and caps.returns
    assert not (caps.endurance or caps.sorties or caps.makespan)


@pytest.mark.parametrize("fleet", [{"endurance": 600}, {"max_length": 5000},
                                   {"sorties": 2}, {"objective": "makespan"}])
def test_what_does_not_fit_method_b_is_refused(fleet):
    from tcover.errors import InputError

    problem = build(demo_fleet(fleet))
    with pytest.raises(InputError, match="decoupled-b does not support"):
        solve(problem, "decoupled-b")


@pytest.mark.parametrize("back", [True, False])
def test_a_shared_launch_site_is_split_among_its_uavs(back):
    problem, solution = _verified(demo_fleet({"launch": [940, 220], "return": back}))
    clusters = solution.statistics["clusters"]
    assert len(clusters) == 3 and all(c > 0 for c in clusters)
    assert all(len(p.viewpoints) > 0 for p in solution.uavs)  # every UAV flies
    launch = problem.graph.xyz[problem.start_nodes[0]]
    for plan in solution.uavs:
        (sortie,) = plan.sorties
        np.testing.assert_array_equal(sortie.flight[0], launch)
        if back:
            np.testing.assert_array_equal(sortie.flight[-1], launch)
        else:
            assert not np.array_equal(sortie.flight[-1], launch)


def test_return_without_a_launch_site_closes_each_tour_at_its_first_guard():
    problem, solution = _verified(demo_fleet({"return": True}))
    for plan in solution.uavs:
        if len(plan.viewpoints):
            np.testing.assert_array_equal(plan.flight[0], plan.viewpoints[0])
            np.testing.assert_array_equal(plan.flight[-1], plan.viewpoints[0])
    opened = solve(build(demo_fleet({})), "decoupled-b")
    # the same guards; closing each tour costs at least as much as the opened path
    assert solution.viewpoint_count == opened.viewpoint_count
    assert solution.total_length >= opened.total_length


def test_launch_sites_one_per_uav_are_start_positions():
    data = instances.with_starts()
    plain = solve(build(data), "decoupled-b", seed=4)
    starts = data.pop("starts")
    data["fleet"] = {"launch": starts}
    _, fleet = _verified(data, seed=4)
    for a, b in zip(plain.uavs, fleet.uavs, strict=True):
        np.testing.assert_array_equal(a.viewpoints, b.viewpoints)


def test_closed_tours_start_at_the_fixed_point_and_go_round():
    from solvers.decoupled_b import closed_tour

    pts = np.array([[0, 0], [10, 0], [10, 1], [0, 1], [5, 0]], float)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    tour = closed_tour([0, 1, 2, 3, 4], d, fixed=2)
    assert tour[0] == 2 and sorted(tour) == [0, 1, 2, 3, 4]
    ring = tour + tour[:1]
    assert sum(d[a, b] for a, b in zip(ring[:-1], ring[1:], strict=True)) == pytest.approx(22)
    assert closed_tour([3, 1], d) == [3, 1] and closed_tour([], d) == []


def _random_instance(seed: int, uavs: int) -> dict:
    from conftest import instance_dict

    family = ["hills", "ridges", "undulations", "valleys"][seed % 4]
    return instance_dict(
        name=f"b-{seed}", uavs=uavs, candidates={"max": 30},
        terrain={"generator": {"family": family, "seed": seed, "rows": 14, "cols": 16,
                               "relief": 50}, "cell_size": [10, 12]},
        outposts=[{"x": 10, "y": 10, "mast": 3}],
        flight={"clearance": 3, "max_agl": 50, "margin": 1, "levels": 2})


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
@pytest.mark.parametrize("kind", ["launch", "shared-launch", "shared-launch-return", "return"])
def test_declared_mission_capabilities_verify_on_random_instances(kind, seed):
    from tcover.verify import verify_solution

    uavs = 1 + seed % 3
    data = _random_instance(seed, uavs)
    plain = build(data)
    comp = plain.candidates.component
    pool = np.flatnonzero(comp == np.bincount(comp).argmax())
    picks = np.random.default_rng(seed).choice(pool, size=uavs)
    sites = plain.candidates.xyz[picks, :2].tolist()
    fleet = {"speed": SPEED, "return": kind.endswith("return")}
    if kind == "launch":
        fleet["launch"] = sites
    elif kind.startswith("shared"):
        fleet["launch"] = sites[0]
    data["fleet"] = fleet
    problem = build(data)
    solution = solve(problem, "decoupled-b", seed=seed)
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    assert solution.status == "feasible"
    for u, plan in enumerate(solution.uavs):
        for sortie in plan.sorties:
            if problem.start_nodes is not None:
                np.testing.assert_array_equal(sortie.flight[0],
                                              problem.graph.xyz[problem.start_nodes[u]])
            if fleet["return"]:
                np.testing.assert_array_equal(sortie.flight[0], sortie.flight[-1])
