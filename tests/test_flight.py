"""The hidden flight graph: every edge hidden and in the corridor, by the reference rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import build, instance_dict
from tcover.flight import level_altitudes, segment_pieces
from tcover.los import segment_blocked_reference


def corridor_violations(problem, max_edges=None):
    """Edges whose samples (end points included) leave the hidden corridor, by the reference
    line-of-sight rule and the instance's flight limits."""
    t, ex, flight = problem.terrain, problem.exposure, problem.instance.flight
    adj = problem.graph.adjacency.tocoo()
    upper = adj.row < adj.col
    pairs = list(zip(adj.row[upper], adj.col[upper], strict=True))[:max_edges]
    bad = []
    for u, v in pairs:
        a, b = problem.graph.xyz[u], problem.graph.xyz[v]
        pieces = segment_pieces(a[0], a[1], b[0], b[1], t.dx, t.dy)
        for s in range(pieces + 1):
            q = a + (b - a) * (s / pieces)
            ground = float(t.height_at(q[0], q[1]))
            if q[2] < ground + flight.clearance - 1e-9 or q[2] > ground + flight.max_agl + 1e-9:
                bad.append((u, v, "corridor"))
            for eye, reach in zip(ex.eyes, ex.ranges, strict=True):
                if np.hypot(q[0] - eye[0], q[1] - eye[1]) > reach:
                    continue
                if not segment_blocked_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, eye, q):
                    bad.append((u, v, "seen"))
    return bad, len(pairs)


def test_every_edge_of_the_demo_is_hidden_and_in_the_corridor(demo_problem):
    bad, checked = corridor_violations(demo_problem)
    assert checked == demo_problem.graph.n_edges > 1000
    assert bad == []


@settings(max_examples=12)
@given(family=st.sampled_from(["hills", "valleys", "ridges", "undulations", "mixed"]),
       seed=st.integers(0, 10_000), levels=st.integers(1, 3),
       ox=st.floats(0, 1), oy=st.floats(0, 1), mast=st.floats(0, 20))
def test_every_edge_is_hidden_on_random_terrains(family, seed, levels, ox, oy, mast):
    problem = build(instance_dict(
        terrain={"generator": {"family": family, "seed": seed, "rows": 12, "cols": 15,
                               "relief": 50}, "cell_size": [9, 13]},
        outposts=[{"x": ox * 126, "y": oy * 143, "mast": mast},
                  {"x": (1 - ox) * 126, "y": 70, "mast": 2, "range": 90}],
        flight={"clearance": 3, "max_agl": 60, "margin": 0.5, "levels": levels}))
    bad, _ = corridor_violations(problem)
    assert bad == []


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

    from tcover.flight import build_flight_graph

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
