"""The worlds a robust plan must be hidden in (tcover.model.uncertainty): the exact vertical
forms against worlds drawn within the bounds and checked with the plain reference, the
corridor's bound, the outposts' polygons and footprints, and the defaults."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import sparse

from conftest import height_grids, instance_dict, make_terrain
from tcover.formats.instance import FlightSpec, NavigationError, Outpost, parse_instance
from tcover.model.exposure import compute_exposure
from tcover.model.hidden import (
    corridor_violation_reference,
    exposed_parameter_reference,
    hidden_segments,
)
from tcover.model.problem import build_problem
from tcover.model.uncertainty import (
    EXACT,
    Errors,
    aligned_tests,
    circumradius,
    corridor_heights,
    outpost_eyes,
    ring,
    ring_size,
    uav_reach,
)
from tcover.solve import solve
from tcover.verify import verify_solution


def _bilinear(hl, t, x, y):
    u = min(max((x - t.x0) / t.dx, 0.0), t.nx - 1.0)
    v = min(max((y - t.y0) / t.dy, 0.0), t.ny - 1.0)
    j, i = min(int(u), t.nx - 2), min(int(v), t.ny - 2)
    p, q = u - j, v - i
    return ((1 - q) * ((1 - p) * hl[i, j] + p * hl[i, j + 1])
            + q * ((1 - p) * hl[i + 1, j] + p * hl[i + 1, j + 1]))


def _candidate_segments(rng, terrain, exposure, count, above=0.0):
    """Segments between random nodes' points from the floor to ``above`` over the ceiling
    (hidden, or nearly: the segment test decides)."""
    t = terrain
    ends = []
    for _ in range(2 * count):
        i, j = rng.integers(0, t.ny), rng.integers(0, t.nx)
        low, high = exposure.floor[i, j], exposure.ceiling[i, j]
        if not (math.isfinite(low) and math.isfinite(high)) or high < low:
            low, high = t.los_heights[i, j], t.los_heights[i, j] + 20
        z = rng.uniform(low, high) if rng.uniform() < 0.5 else rng.uniform(high, high + above)
        ends.append((t.x0 + j * t.dx, t.y0 + i * t.dy, z))
    ends = np.array(ends)
    return ends[:count], ends[count:]


@settings(max_examples=40, deadline=None)
@given(grid=height_grids(), seed=st.integers(0, 2**31), mast=st.floats(0, 10),
       mast_error=st.floats(0, 3), dem=st.floats(0, 3), vertical=st.floats(0, 3))
def test_vertical_errors_are_exact_every_world_within_them_keeps_accepted_segments_hidden(
        grid, seed, mast, mast_error, dem, vertical):
    heights, x0, y0, dx, dy = grid
    t = make_terrain(heights, dx, dy, x0, y0)
    rng = np.random.default_rng(seed)
    ox, oy = rng.uniform(t.x0, t.x1), rng.uniform(t.y0, t.y1)
    outpost = Outpost(ox, oy, mast, mast_error=mast_error)
    flight = FlightSpec(clearance=0.5, max_agl=1e4, margin=0.25,
                        navigation_error=NavigationError(vertical=vertical))
    errors = Errors(allowance=dem + vertical, dem=dem, horizontal=0.0)
    exposure = compute_exposure(t, (outpost,), flight, errors)
    a, b = _candidate_segments(rng, t, exposure, 30, above=2 * (dem + vertical) + 1)
    ok = hidden_segments(t, exposure, flight, a, b)
    a, b = a[ok], b[ok]
    # the worst world (blockers lowest, the outpost's own cell highest, the longest mast, the
    # UAV highest and lowest) and random worlds within the bounds
    j = min(int((ox - t.x0) / t.dx), t.nx - 2)
    i = min(int((oy - t.y0) / t.dy), t.ny - 2)
    worst = np.full(t.shape, -dem)
    worst[i:i + 2, j:j + 2] = dem
    worlds = [(worst, mast + mast_error, vertical), (worst, mast + mast_error, -vertical)]
    worlds += [(rng.uniform(-dem, dem, t.shape), mast + rng.uniform(-mast_error, mast_error),
                None) for _ in range(6)]
    for error, true_mast, shift in worlds:
        hl = t.los_heights + error
        eye = np.array([ox, oy, _bilinear(hl, t, ox, oy) + max(true_mast, 0.0)])
        for k in range(len(a)):
            up = (np.array([shift] * 2) if shift is not None
                  else rng.uniform(-vertical, vertical, 2))
            pa, pb = a[k] + [0, 0, up[0]], b[k] + [0, 0, up[1]]
            grid_args = (hl, t.x0, t.y0, t.dx, t.dy)
            assert exposed_parameter_reference(*grid_args, pa, pb, eye, math.inf) is None
            assert corridor_violation_reference(*grid_args, pa, pb, flight.clearance,
                                                flight.max_agl, 1e-9) is None


@settings(max_examples=30, deadline=None)
@given(grid=height_grids(max_height=40.0), seed=st.integers(0, 2**31),
       horizontal=st.floats(0.05, 3.0))
def test_the_corridor_grids_bound_the_terrain_anywhere_the_uav_may_stray(grid, seed,
                                                                           horizontal):
    heights, x0, y0, dx, dy = grid
    t = make_terrain(heights, dx, dy, x0, y0)
    errors = Errors(allowance=0.0, dem=0.0, horizontal=horizontal)
    below, above = corridor_heights(t, errors)
    reach = uav_reach(t, errors)
    rng = np.random.default_rng(seed)
    for _ in range(300):
        x, y = rng.uniform(t.x0, t.x1), rng.uniform(t.y0, t.y1)
        angle, r = rng.uniform(0, 2 * math.pi), reach * math.sqrt(rng.uniform())
        sx = min(max(x + r * math.cos(angle), t.x0), t.x1)
        sy = min(max(y + r * math.sin(angle), t.y0), t.y1)
        true = _bilinear(t.los_heights, t, sx, sy)
        assert _bilinear(below, t, x, y) >= true - 1e-9
        assert _bilinear(above, t, x, y) <= true + 1e-9


def test_a_polygon_stands_for_a_disc_with_vertices_at_most_a_cell_apart():
    assert ring_size(0.0, 10.0) == 1 and ring(0.0, 10.0).tolist() == [[0.0, 0.0]]
    assert ring_size(1.0, 10.0) == 4  # never fewer than a square
    assert ring_size(50.0, 10.0) == math.ceil(2 * math.pi * 50 / 10)
    assert ring_size(1e4, 1.0) == 64  # never more
    vertices = ring(50.0, 10.0)
    assert np.allclose(np.hypot(*vertices.T), circumradius(50.0, 10.0))
    # every edge of the polygon touches or clears the disc: its midpoints are at the radius
    midpoints = (vertices + np.roll(vertices, -1, axis=0)) / 2
    assert np.allclose(np.hypot(*midpoints.T), 50.0)
    gaps = np.hypot(*(vertices - np.roll(vertices, -1, axis=0)).T)
    assert gaps.max() <= 2 * math.pi * circumradius(50.0, 10.0) / len(vertices) + 1e-9


def test_an_outpost_in_a_disc_has_eyes_on_its_polygon_at_the_highest_ground_and_a_footprint():
    heights = np.add.outer(np.arange(12.0), np.arange(14.0))  # a slope rising north-east
    t = make_terrain(heights, 10.0, 10.0)
    outpost = Outpost(60.0, 50.0, 4.0, range=200.0, position_error=15.0, mast_error=1.0)
    errors = Errors(allowance=0.5, dem=0.5, horizontal=2.0)
    eyes, ranges, owner, tests, footprints = outpost_eyes(t, (outpost,), errors)
    outer = circumradius(15.0, 10.0)
    assert len(eyes) == ring_size(15.0, 10.0) and (owner == 0).all()
    assert np.allclose(np.hypot(eyes[:, 0] - 60, eyes[:, 1] - 50), outer)
    # the highest node of the cells meeting the square of half-side `outer`
    top = heights[np.abs(np.arange(12) * 10.0 - 50) <= outer + 10][:, np.abs(
        np.arange(14) * 10.0 - 60) <= outer + 10].max()
    assert np.allclose(eyes[:, 2], top + 4.0 + 1.0 + 2 * 0.5)
    assert np.allclose(ranges, 200.0 + 15.0 + outer)
    assert footprints.tolist() == [[60.0, 50.0, outer + uav_reach(t, errors)]]
    assert tests.tolist() == [list(p) for p in aligned_tests(len(eyes), 4)]
    # known exactly, one eye at its own ground, tested at every offset
    eyes, _, _, tests, footprints = outpost_eyes(t, (Outpost(60.0, 50.0, 4.0),), errors)
    assert eyes.tolist() == [[60.0, 50.0, 11.0 + 4.0 + 1.0]] and len(footprints) == 0
    assert tests.tolist() == [[0, 0], [0, 1], [0, 2], [0, 3]]


@pytest.mark.parametrize("n, m", [(1, 1), (5, 1), (4, 4), (5, 4), (8, 4), (4, 8), (7, 5),
                                  (64, 4)])
def test_aligned_tests_pair_every_vertex_and_offset_with_the_nearest_bearing(n, m):
    pairs = aligned_tests(n, m)
    assert {k for k, _ in pairs} == set(range(n)) and {j for _, j in pairs} == set(range(m))
    assert len(pairs) <= n + m and pairs == sorted(set(pairs))

    def bearing(k, j):
        return min(abs(k / n - j / m) % 1, 1 - abs(k / n - j / m) % 1)

    for k in range(n):  # each vertex's chosen offset is (one of) the nearest
        chosen = min(bearing(k, j) for kk, j in pairs if kk == k)
        assert chosen <= min(bearing(k, j) for j in range(m)) + 1e-12


def test_no_flight_enters_an_outposts_footprint():
    data = instance_dict(outposts=[{"x": 100, "y": 100, "mast": 5, "position_error": 30}])
    problem = build_problem(parse_instance(json.dumps(data)))
    t, ex = problem.terrain, problem.exposure
    (cx, cy, radius), = ex.footprints
    x = t.x0 + np.arange(t.nx) * t.dx
    y = t.y0 + np.arange(t.ny) * t.dy
    assert not ex.flyable[np.hypot(x[None, :] - cx, y[:, None] - cy) <= radius].any()
    g = problem.graph
    xyz = g.xyz
    tail, head = sparse.triu(g.adjacency).nonzero()
    for a, b in zip(xyz[tail], xyz[head], strict=True):
        d = b[:2] - a[:2]
        s = 0.0 if not d.any() else np.clip((np.array([cx, cy]) - a[:2]) @ d / (d @ d), 0, 1)
        assert math.hypot(*(a[:2] + s * d - [cx, cy])) > radius


def test_errors_stated_as_zero_build_the_same_model_as_none():
    plain = instance_dict()
    zero = instance_dict(terrain=dict(plain["terrain"], vertical_error=0),
                         outposts=[dict(o, position_error=0, mast_error=0)
                                   for o in plain["outposts"]],
                         flight=dict(plain.get("flight", {}),
                                     navigation_error={"horizontal": 0, "vertical": 0}))
    a = build_problem(parse_instance(json.dumps(plain)))
    b = build_problem(parse_instance(json.dumps(zero)))
    for name in ("eyes", "ranges", "z_vis", "exposure_ceiling", "ceiling", "floor", "flyable"):
        assert np.array_equal(getattr(a.exposure, name), getattr(b.exposure, name),
                              equal_nan=True), name
    assert b.exposure.offsets.tolist() == [[0.0, 0.0]] and b.exposure.allowance == 0.0
    assert (a.graph.adjacency != b.graph.adjacency).nnz == 0
    assert np.array_equal(a.graph.xyz, b.graph.xyz)
    assert a.coverage.n_coverable == b.coverage.n_coverable


def test_each_error_costs_flyable_ground_and_none_adds_any():
    base = build_problem(parse_instance(json.dumps(instance_dict())))
    for change in ({"outposts": [{"x": 20, "y": 30, "mast": 5, "position_error": 20}]},
                   {"outposts": [{"x": 20, "y": 30, "mast": 5, "mast_error": 3}]},
                   {"terrain": dict(instance_dict()["terrain"], vertical_error=2)},
                   {"flight": dict(instance_dict().get("flight", {}),
                                   navigation_error={"horizontal": 3})},
                   {"flight": dict(instance_dict().get("flight", {}),
                                   navigation_error={"vertical": 2})}):
        robust = build_problem(parse_instance(json.dumps(instance_dict(**change))))
        assert not (robust.exposure.flyable & ~base.exposure.flyable).any(), change
        assert (robust.exposure.ceiling <= base.exposure.ceiling + 1e-9)[
            robust.exposure.flyable].all(), change
        assert robust.exposure.flyable.sum() < base.exposure.flyable.sum(), change


def test_exact_is_the_default_of_the_exposure():
    t = make_terrain(np.zeros((4, 4)))
    assert compute_exposure(t, (), FlightSpec()).allowance == EXACT.allowance == 0.0


def test_info_names_the_errors_and_what_they_make_only_when_stated():
    plain = build_problem(parse_instance(json.dumps(instance_dict())))
    assert "errors" not in plain.summary()
    data = instance_dict(outposts=[{"x": 20, "y": 30, "mast": 5, "position_error": 20,
                                    "mast_error": 1}])
    data["flight"] = dict(data["flight"], navigation_error={"horizontal": 2})
    summary = build_problem(parse_instance(json.dumps(data))).summary()
    assert summary["errors"].startswith("outposts within 20 m, masts ±1 m, navigation 2 m "
                                        "horizontal, 0 m vertical (")
    assert "1 outposts, 4 UAV offsets" in summary["errors"]


def test_an_outpost_near_the_edge_stands_on_the_dem_and_its_plans_verify():
    """held-out-2 of benchmarks/robust.py: an outpost 179 m from the edge, 200 m unsure of."""
    data = instance_dict(
        terrain={"generator": {"family": "valleys", "seed": 9002, "rows": 64, "cols": 64,
                               "relief": 150}, "cell_size": 20},
        outposts=[{"x": 1081.125, "y": 422.548, "mast": 10, "range": 600, "position_error": 200},
                  {"x": 568.750, "y": 840.791, "mast": 10, "range": 600, "position_error": 200}],
        flight={"clearance": 10, "max_agl": 120, "margin": 2}, sensor={"range": 500},
        candidates={"stride": 3, "max": 300}, uavs=3)
    instance = parse_instance(json.dumps(data))
    problem = build_problem(instance)
    t, eyes = problem.terrain, problem.exposure.eyes
    assert (eyes[:, 0] >= t.x0).all() and (eyes[:, 0] <= t.x1).all()
    assert (eyes[:, 0] == t.x1).sum() > 1  # vertices beyond the edge moved onto it
    solution = solve(problem, "pdv")
    report = verify_solution(instance, solution, problem)
    assert report.valid and report.seen == report.coverable > 0, report.violations[:3]
