"""Method B: one cluster per UAV, paths inside their clusters, redundancy counted."""

from __future__ import annotations

import numpy as np
import pytest

import instances
from conftest import build
from solvers.decoupled_b import DecoupledBSolver, cluster_counts, kmeans_labels, open_tour
from tcover.coverage import coverable_by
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
