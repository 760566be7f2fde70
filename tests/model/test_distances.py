"""Hidden flight distances: a metric on each component, inf across, close to straight lines."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from conftest import build, instance_dict
from tcover.model.distances import BATCH_SECONDS, DistanceOracle


def test_distances_are_symmetric_and_satisfy_the_triangle_inequality(demo_problem):
    oracle = demo_problem.distances
    sites = demo_problem.candidates.graph_node[::23]
    d = oracle.site_rows(sites)[:, ::23]
    assert d.shape == (len(sites), len(sites))
    finite = np.isfinite(d)
    np.testing.assert_allclose(d[finite], d.T[finite], rtol=1e-12)
    assert (finite == finite.T).all()
    for a, b, c in itertools.permutations(range(len(sites)), 3):
        if finite[a, b] and finite[b, c]:
            assert d[a, c] <= d[a, b] + d[b, c] + 1e-9


def test_distances_are_inf_exactly_across_components(demo_problem):
    comp = demo_problem.candidates.component
    sites = demo_problem.candidates.graph_node
    assert len(set(comp)) >= 2
    row = demo_problem.distances.site_row(sites[0])
    assert np.isinf(row[comp != comp[0]]).all()
    assert np.isfinite(row[comp == comp[0]]).all()


def test_polyline_follows_graph_edges_and_has_the_distance_as_length(demo_problem):
    oracle = demo_problem.distances
    comp = demo_problem.candidates.component
    sites = demo_problem.candidates.graph_node[comp == comp[0]]
    a, b = sites[0], sites[-1]
    path = oracle.path(a, b)
    assert path[0] == a and path[-1] == b
    adj = demo_problem.graph.adjacency
    assert all(adj[u, v] > 0 for u, v in zip(path[:-1], path[1:], strict=True))
    line = oracle.polyline(a, b)
    length = np.linalg.norm(np.diff(line, axis=0), axis=1).sum()
    assert length == pytest.approx(oracle.distance(a, b), rel=1e-12)
    with pytest.raises(ValueError):
        oracle.path(a, demo_problem.candidates.graph_node[comp != comp[0]][0])


@pytest.mark.parametrize("size", [(30, 30), (17, 41)])
def test_flat_terrain_without_outposts_is_within_3_percent_of_straight(size):
    problem = build(instance_dict(terrain={"heights": np.full(size, 5.0).tolist(),
                                           "cell_size": 10}, outposts=[], uavs=1))
    cands = problem.candidates
    rows = problem.distances.site_rows(cands.graph_node[[0, len(cands.graph_node) // 3]])
    for k, source in enumerate([0, len(cands.graph_node) // 3]):
        straight = np.linalg.norm(cands.xyz - cands.xyz[source], axis=1)
        ratio = rows[k][straight > 0] / straight[straight > 0]
        assert ratio.min() >= 1 - 1e-12
        assert ratio.max() <= 1.03


def test_rows_are_cached_and_reused(hills_problem):
    oracle = hills_problem.distances
    source = hills_problem.candidates.graph_node[0]
    before = oracle.dijkstra_runs
    first = oracle.site_row(source)
    oracle.site_row(source)
    oracle.distance(source, hills_problem.candidates.graph_node[-1])
    assert oracle.dijkstra_runs - before <= 1
    with pytest.raises(ValueError):
        first[0] = 1.0  # read-only: callers cannot corrupt the cache


def test_a_bounded_search_gives_the_full_rows_path(demo_problem):
    sites = demo_problem.candidates.graph_node
    comp = demo_problem.candidates.component
    same = sites[comp == comp[0]]
    pairs = [(same[k], same[-1 - 2 * k]) for k in range(0, min(10, len(same) // 3))]
    # a fresh oracle knows the site rows (so it searches only as far as d(a, b)) but holds no
    # full row of a; the reference oracle computes the full row first
    bounded = DistanceOracle(demo_problem.graph, sites, cache_bytes=0)
    full = DistanceOracle(demo_problem.graph, sites)
    for a, b in pairs:
        bounded.site_row(b)
        bounded._rows.clear()  # only the site rows remain
        runs = bounded.dijkstra_runs
        got = bounded.path(a, b)
        assert bounded.dijkstra_runs == runs + 1 and a not in bounded._rows
        full.row(a)
        np.testing.assert_array_equal(got, full.path(a, b))


def test_a_batch_of_site_rows_is_sized_by_what_full_rows_cost(demo_problem):
    """Bounded searches and A* are far cheaper than a full row: a batch sized from them would
    hold 64 full rows and keep a deadline (Ctrl-C, a time limit) waiting seconds."""
    oracle = DistanceOracle(demo_problem.graph, demo_problem.candidates.graph_node)
    assert oracle._batch_size() == 1  # nothing measured yet: one row
    oracle.seconds, oracle.dijkstra_runs = 0.01, 1000  # a thousand cheap bounded searches
    oracle.full_runs, oracle.full_seconds = 3, 3 * BATCH_SECONDS  # full rows: 0.25 s each
    assert oracle._batch_size() == 1
    oracle.full_seconds = 3 * BATCH_SECONDS / 10
    assert oracle._batch_size() == 10
    oracle.full_seconds = 1e-9
    assert oracle._batch_size() == 64
