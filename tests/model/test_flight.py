"""The hidden flight graph: every edge hidden and in the corridor, by the reference rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import build, instance_dict
from tcover.harness.audit import audit_segments, graph_edges
from tcover.model import flight
from tcover.model.flight import build_flight_graph, level_altitudes
from tcover.model.hidden import hidden_segments, raise_for


def dense_violations(problem, per_cell=1000):
    """Edges with a sample (``per_cell`` per cell side, end points included) that is seen by an
    outpost even ``margin`` higher up (less the build's micrometre), below the floor or above
    ``max_agl``; and the number of edges checked."""
    flight = problem.instance.flight
    a, b = graph_edges(problem.graph)
    counts = audit_segments(problem.terrain, problem.exposure, flight, a, b, per_cell=per_cell,
                            raise_by=raise_for(flight.margin))
    return np.flatnonzero(counts.any(axis=1)).tolist(), len(a)


def test_every_edge_of_the_demo_is_hidden_and_in_the_corridor(demo_problem):
    bad, checked = dense_violations(demo_problem)
    assert checked == demo_problem.graph.n_edges > 1000
    assert bad == []


@settings(max_examples=12)
@given(family=st.sampled_from(["hills", "valleys", "ridges", "undulations", "mixed"]),
       seed=st.integers(0, 10_000), levels=st.integers(1, 3),
       ox=st.floats(0, 1), oy=st.floats(0, 1), mast=st.floats(0, 20),
       reach=st.floats(20, 150))
def test_every_edge_is_hidden_at_every_dense_sample_on_random_terrains(family, seed, levels, ox,
                                                                        oy, mast, reach):
    """Random terrains with detection ranges: 1,000 samples per cell side along every edge find
    no point in view, below the floor or above max_agl."""
    problem = build(instance_dict(
        terrain={"generator": {"family": family, "seed": seed, "rows": 12, "cols": 15,
                               "relief": 50}, "cell_size": [9, 13]},
        outposts=[{"x": ox * 126, "y": oy * 143, "mast": mast, "range": reach},
                  {"x": (1 - ox) * 126, "y": 70, "mast": 2, "range": 90},
                  {"x": 60, "y": (1 - oy) * 143, "mast": 4}],
        flight={"clearance": 3, "max_agl": 60, "margin": 0.5, "levels": levels}))
    bad, _ = dense_violations(problem)
    assert bad == []


def test_vertical_moves_between_levels_pass_the_exact_test(demo_problem):
    """The build joins a node's levels without testing (a position is hidden below one
    altitude); the exact segment test agrees."""
    g = demo_problem.graph
    f = g.n_flyable
    ok = hidden_segments(demo_problem.terrain, demo_problem.exposure,
                         demo_problem.instance.flight, g.xyz[:f], g.xyz[f:2 * f])
    assert ok.all()


def test_levels_sit_in_the_corridor_and_are_joined_vertically(hills_problem):
    g, ex = hills_problem.graph, hills_problem.exposure
    f = g.n_flyable
    assert g.levels == 2 and g.n_nodes == 2 * f
    floor = ex.floor.ravel()[g.node_flat]
    ceiling = ex.ceiling.ravel()[g.node_flat]
    np.testing.assert_array_equal(g.xyz[:f, 2], ceiling)
    np.testing.assert_allclose(g.xyz[f:, 2], (floor + ceiling) / 2)
    vertical = g.adjacency[np.arange(f), np.arange(f) + f].A1
    np.testing.assert_allclose(vertical, np.maximum(ceiling - (floor + ceiling) / 2, 1e-9))


def test_level_altitudes_never_touch_the_floor():
    alt = level_altitudes(np.array([0.0]), np.array([12.0]), 3)
    np.testing.assert_allclose(alt.ravel(), [12.0, 8.0, 4.0])


def test_lower_levels_connect_what_the_ceiling_alone_cannot(demo_problem):
    """On rugged terrain the plain ceiling graph falls apart into many more components."""
    import dataclasses

    from tcover.model.flight import build_flight_graph

    one = dataclasses.replace(demo_problem.instance.flight, levels=1)
    plain = build_flight_graph(demo_problem.terrain, demo_problem.exposure, one)
    assert plain.n_components > demo_problem.graph.n_components
    assert plain.n_edges < demo_problem.graph.n_edges


@pytest.mark.parametrize("offset", [(0, 1), (1, 0), (1, 1), (1, 2), (2, 1), (1, -2)])
def test_flat_open_terrain_links_all_sixteen_neighbours(offset):
    problem = build(instance_dict(terrain={"heights": np.zeros((6, 6)).tolist(),
                                           "cell_size": 10}, outposts=[],
                                  flight={"levels": 1}))
    g = problem.graph
    assert g.n_components == 1
    a = g.graph_id[2 * 6 + 2]
    b = g.graph_id[(2 + offset[0]) * 6 + 2 + offset[1]]
    assert g.adjacency[a, b] == pytest.approx(10 * np.hypot(*offset))


def test_the_small_graph_path_builds_the_in_place_kernels_graph(demo_problem, monkeypatch):
    """Up to SMALL_GRAPH entries scipy builds the matrix and the components: the graph (edges,
    lengths, components) is the in-place kernels' to the last bit."""
    p = demo_problem
    assert 0 < p.graph.adjacency.nnz <= flight.SMALL_GRAPH
    monkeypatch.setattr(flight, "SMALL_GRAPH", 0)
    kernels = build_flight_graph(p.terrain, p.exposure, p.instance.flight)
    small = p.graph
    for name in ("indptr", "indices", "data"):
        got, want = getattr(small.adjacency, name), getattr(kernels.adjacency, name)
        assert got.dtype == want.dtype and np.array_equal(got, want), name
    assert small.component.dtype == kernels.component.dtype
    assert np.array_equal(small.component, kernels.component)
    assert small.n_components == kernels.n_components
