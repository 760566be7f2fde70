"""Exact hiddenness of flight segments: the kernel, the plain reference, and what sampling missed."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import height_grids, make_terrain
from tcover.formats.instance import FlightSpec, Outpost
from tcover.harness.audit import audit_segments
from tcover.model.exposure import compute_exposure
from tcover.model.generate import generate_heights
from tcover.model.hidden import (
    corridor_violation_reference,
    exposed_fraction_reference,
    exposed_parameter_reference,
    hidden_segments,
    outpost_hides_segment,
    raise_for,
    range_interval,
    segments_in_world,
)
from tcover.model.los import LOS_EPS, required_height_reference, segments_blocked_reference_batch


def _random_segments(rng, terrain, eye, count):
    """Segments with ends near the lowest altitude the eye sees there (hidden, or nearly)."""
    t = terrain
    ends = []
    for _ in range(2 * count):
        x, y = rng.uniform(t.x0, t.x1), rng.uniform(t.y0, t.y1)
        ground = float(t.height_at(x, y))
        need = required_height_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, eye, x, y)
        top = ground + 15.0 if not math.isfinite(need) else max(need, ground)
        ends.append((x, y, rng.uniform(ground, top + 2.0)))
    ends = np.array(ends)
    return ends[:count], ends[count:]


def _terrain_and_outpost_position(grid, seed):
    """The drawn terrain, a generator seeded ``seed`` and an outpost position drawn on it."""
    heights, x0, y0, dx, dy = grid
    t = make_terrain(heights, dx, dy, x0, y0)
    rng = np.random.default_rng(seed)
    return t, rng, rng.uniform(t.x0, t.x1), rng.uniform(t.y0, t.y1)


@settings(max_examples=40)
@given(grid=height_grids(), seed=st.integers(0, 2**31), mast=st.floats(0, 15),
       reach=st.one_of(st.just(math.inf), st.floats(1, 30)))
def test_the_kernel_and_the_reference_agree_on_random_terrains(grid, seed, mast, reach):
    t, rng, ox, oy = _terrain_and_outpost_position(grid, seed)
    eye = np.array([ox, oy, float(t.height_at(ox, oy)) + mast])
    a, b = _random_segments(rng, t, eye, 25)
    hidden_by_kernel = [outpost_hides_segment(t.los_heights, t.x0, t.y0, t.dx, t.dy, *eye, reach,
                                              *a[k], *b[k], LOS_EPS) for k in range(len(a))]
    hidden_by_reference = [exposed_parameter_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy,
                                                       a[k], b[k], eye, reach) is None
                           for k in range(len(a))]
    assert hidden_by_kernel == hidden_by_reference


@settings(max_examples=25)
@given(grid=height_grids(), seed=st.integers(0, 2**31), mast=st.floats(0, 15),
       reach=st.one_of(st.just(math.inf), st.floats(1, 30)))
def test_accepted_segments_are_hidden_at_2000_samples_per_cell(grid, seed, mast, reach):
    t, rng, ox, oy = _terrain_and_outpost_position(grid, seed)
    outposts = (Outpost(ox, oy, mast, None if math.isinf(reach) else reach),)
    flight = FlightSpec(clearance=0.0, max_agl=1e4, margin=0.25)
    exposure = compute_exposure(t, outposts, flight)
    a, b = _random_segments(rng, t, exposure.eyes[0], 40)
    ok = hidden_segments(t, exposure, flight, a, b)
    counts = audit_segments(t, exposure, flight, a[ok], b[ok], per_cell=2000,
                            raise_by=raise_for(flight.margin))
    assert counts.sum() == 0


def test_range_interval_is_the_chord_inside_the_circle():
    lo, hi = range_interval(-20.0, 0.0, 20.0, 0.0, 0.0, 3.0, 5.0)
    assert (lo, hi) == (0.5 - 0.1, 0.5 + 0.1)
    lo, hi = range_interval(10.0, 10.0, 12.0, 10.0, 0.0, 0.0, 5.0)
    assert lo > hi
    assert range_interval(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, math.inf) == (0.0, 1.0)


# --------------------------------------------------------------------------------------------
# Hand-made cases that quarter-cell samples (the old build and verifier) missed.


def _wall_terrain(notch: bool):
    """Flat ground with a 10 m (or 20 m) wall along the grid line x = 100 m; 10 m cells."""
    heights = np.zeros((11, 31))
    heights[:, 10] = 20.0 if notch else 10.0
    if notch:
        heights[5, 10] = 0.0  # a one-node notch at y = 50 m
    return make_terrain(heights, 10.0, 10.0)


def _quarter_cell_samples_see_nothing(terrain, exposure, flight, a, b):
    return audit_segments(terrain, exposure, flight, a, b, per_cell=4,
                          raise_by=raise_for(flight.margin))[:, 0].sum() == 0


def test_a_sliver_inside_a_range_circle_between_samples_is_caught():
    """The segment leaves the outpost's 204.5 m range at x = 204.5 m while still above the
    wall's shadow (z >= 10 m), and enters the shadow at x = 203 m: exposed on 1.5 m, between the
    quarter-cell samples at x = 205 (out of range) and 202.5 (in the shadow)."""
    terrain = _wall_terrain(notch=False)
    flight = FlightSpec(clearance=1.0, max_agl=100.0, margin=0.5)
    exposure = compute_exposure(terrain, (Outpost(0.0, 50.0, 10.0, 204.5),), flight)
    a, b = np.array([[210.0, 50.0, 20.0]]), np.array([[200.0, 50.0, 5.0]])
    assert _quarter_cell_samples_see_nothing(terrain, exposure, flight, a, b)
    assert audit_segments(terrain, exposure, flight, a, b, raise_by=0.5)[0, 0] > 0
    assert not hidden_segments(terrain, exposure, flight, a, b)[0]
    at = exposed_parameter_reference(terrain.los_heights, 0.0, 0.0, 10.0, 10.0, a[0] + [0, 0, 0.5],
                                     b[0] + [0, 0, 0.5], exposure.eyes[0], 204.5)
    np.testing.assert_allclose(a[0] + at * (b[0] - a[0]), [204.5, 50.0, 11.75])
    # lower down the same flight is in the wall's shadow all along: hidden
    assert hidden_segments(terrain, exposure, flight, a - [0, 0, 11], b - [0, 0, 3])[0]


def test_a_narrow_notch_in_a_ridge_between_samples_is_caught():
    """A one-node notch in a 20 m wall lets the outpost (eye 1 m up) see a 2.3 m wide wedge
    behind it; the flight crosses the wedge between two quarter-cell samples."""
    terrain = _wall_terrain(notch=True)
    flight = FlightSpec(clearance=1.0, max_agl=100.0, margin=0.1)
    exposure = compute_exposure(terrain, (Outpost(0.0, 50.0, 1.0),), flight)
    a, b = np.array([[120.0, 41.2, 2.0]]), np.array([[120.0, 61.2, 2.0]])
    assert _quarter_cell_samples_see_nothing(terrain, exposure, flight, a, b)
    assert audit_segments(terrain, exposure, flight, a, b, raise_by=0.1)[0, 0] > 0
    assert not hidden_segments(terrain, exposure, flight, a, b)[0]
    at = exposed_parameter_reference(terrain.los_heights, 0.0, 0.0, 10.0, 10.0, a[0] + [0, 0, 0.1],
                                     b[0] + [0, 0, 0.1], exposure.eyes[0], math.inf)
    # the wedge: the sight line to (120, y, 2.1) clears the notch for |y - 50| < 1.15 m
    assert abs(a[0, 1] + at * (b[0, 1] - a[0, 1]) - (50 - 1.15)) < 1e-9


def test_a_dip_below_the_floor_over_a_spike_between_samples_is_caught():
    """A 100 m spike at one node: the flight passes 4 m over it (clearance 5 m) but samples
    at x = 0.8 and 1.05 m are 24 and 9 m above the terrain."""
    heights = np.zeros((3, 4))
    heights[1, 1] = 100.0
    terrain = make_terrain(heights, 1.0, 1.0)
    flight = FlightSpec(clearance=5.0, max_agl=200.0, margin=1.0)
    exposure = compute_exposure(terrain, (), flight)
    a, b = np.array([[0.3, 1.0, 104.0]]), np.array([[2.3, 1.0, 104.0]])
    assert audit_segments(terrain, exposure, flight, a, b, per_cell=4)[0, 1] == 0
    assert not hidden_segments(terrain, exposure, flight, a, b)[0]
    kind, s, agl = corridor_violation_reference(terrain.los_heights, 0.0, 0.0, 1.0, 1.0, a[0],
                                                b[0], 5.0, 200.0, 1e-9)
    assert kind == "floor" and abs(s - 0.35) < 1e-12 and abs(agl - 4.0) < 1e-9


def test_a_segment_above_max_agl_over_a_valley_is_caught():
    heights = np.full((3, 3), 50.0)
    heights[1, 1] = 0.0
    terrain = make_terrain(heights, 10.0, 10.0)
    flight = FlightSpec(clearance=5.0, max_agl=60.0, margin=1.0)
    exposure = compute_exposure(terrain, (), flight)
    a, b = np.array([[0.0, 10.0, 100.0]]), np.array([[20.0, 10.0, 100.0]])
    assert not hidden_segments(terrain, exposure, flight, a, b)[0]
    kind, s, agl = corridor_violation_reference(terrain.los_heights, 0.0, 0.0, 10.0, 10.0, a[0],
                                                b[0], 5.0, 60.0, 1e-9)
    assert (kind, s, agl) == ("ceiling", 0.5, 100.0)


def _tested_edges(problem):
    """Every neighbour segment the build tests (all levels), hidden or not."""
    from tcover.model.flight import _neighbour_pairs

    g, t = problem.graph, problem.terrain
    tail, head = _neighbour_pairs(g.node_flat, g.graph_id, t.ny, t.nx)
    offsets = (np.arange(g.levels) * g.n_flyable)[:, None]
    return g.xyz[(tail + offsets).ravel()], g.xyz[(head + offsets).ravel()]


def test_kernel_and_reference_agree_on_the_demos_candidate_edges(demo_problem):
    """The build's own segments hug the exposure ceiling, where the greedy cover needs the most
    steps: on 600 of them (hidden and exposed) the kernel decides as the plain reference."""
    p = demo_problem
    t, flight = p.terrain, p.instance.flight
    a, b = _tested_edges(p)
    pick = np.random.default_rng(0).choice(len(a), 600, replace=False)
    a, b = a[pick], b[pick]
    lift = np.array([0.0, 0.0, raise_for(flight.margin)])
    kernel = hidden_segments(t, p.exposure, flight, a, b)
    reference = [corridor_violation_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, a[k], b[k],
                                              flight.clearance, flight.max_agl, 1e-9) is None
                 and all(exposed_parameter_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy,
                                                     a[k] + lift, b[k] + lift, eye, reach + 1e-6)
                         is None for eye, reach in zip(p.exposure.eyes, p.exposure.ranges, strict=True))
                 for k in range(len(a))]
    assert kernel.tolist() == reference
    assert 0.5 < kernel.mean() < 1.0


def _both_decide(t, eye, reach, a, b):
    """(reference exposed?, kernel exposed?) for one outpost and one segment."""
    reference = exposed_parameter_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, a, b, eye,
                                            reach)
    kernel = not outpost_hides_segment(t.los_heights, t.x0, t.y0, t.dx, t.dy, *eye, reach, *a,
                                       *b, LOS_EPS)
    return reference, kernel


def test_a_segment_touching_the_range_circle_in_plain_view_is_exposed():
    # flat ground, the segment y = 3 touches the 1 m range circle around (2, 2) at (2, 3) only
    t = make_terrain(np.zeros((5, 5)))
    reference, kernel = _both_decide(t, (2.0, 2.0, 1.0), 1.0, (1.0, 3.0, 0.5), (3.0, 3.0, 0.5))
    assert reference == 0.5
    assert kernel


def test_a_point_exactly_at_the_lowest_visible_altitude_is_exposed():
    # a ridge of height 1 on x = 2; the eye at height 1 sees along the ridge's top: terrain
    # exactly on the sight line does not block it (the rule needs it strictly above)
    heights = np.zeros((5, 5))
    heights[:, 2] = 1.0
    t = make_terrain(heights)
    eye = (0.5, 2.0, 1.0)
    need = required_height_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, eye, 3.5, 2.0)
    assert need == 1.0
    for a, b in (((3.5, 2.0, 1.0), (3.5, 2.0, 1.0)), ((3.2, 2.0, 1.0), (3.8, 2.0, 1.0))):
        reference, kernel = _both_decide(t, eye, math.inf, a, b)
        assert reference == 0.0
        assert kernel
    # a micrometre lower it is hidden, by both
    reference, kernel = _both_decide(t, eye, math.inf, (3.2, 2.0, 1.0 - 1e-6),
                                     (3.8, 2.0, 1.0 - 1e-6))
    assert reference is None and not kernel


@settings(max_examples=25, deadline=None)
@given(grid=height_grids(), seed=st.integers(0, 2**31), mast=st.floats(0, 15))
def test_the_exposed_fraction_is_the_share_of_dense_samples_in_view(grid, seed, mast):
    t, rng, ox, oy = _terrain_and_outpost_position(grid, seed)
    eye = np.array([ox, oy, float(t.height_at(ox, oy)) + mast])
    a, b = _random_segments(rng, t, eye, 8)
    s = (np.arange(4000) + 0.5) / 4000
    for k in range(len(a)):
        fraction = exposed_fraction_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, a[k], b[k],
                                              eye, math.inf)
        points = a[k] + s[:, None] * (b[k] - a[k])
        blocked = segments_blocked_reference_batch(t.los_heights, t.x0, t.y0, t.dx, t.dy,
                                                   np.repeat(eye[None], len(s), axis=0),
                                                   points)
        assert abs(fraction - (~blocked).mean()) <= 0.01
        assert (fraction == 0) == (exposed_parameter_reference(
            t.los_heights, t.x0, t.y0, t.dx, t.dy, a[k], b[k], eye, math.inf) is None) or \
            fraction < 1e-3


@settings(max_examples=25, deadline=None)
@given(grid=height_grids(), seed=st.integers(0, 2**31), mast=st.floats(0, 15))
def test_one_worlds_segment_checks_agree_with_the_reference(grid, seed, mast):
    t, rng, ox, oy = _terrain_and_outpost_position(grid, seed)
    eye = np.array([ox, oy, float(t.height_at(ox, oy)) + mast])
    a, b = _random_segments(rng, t, eye, 20)
    seen, outside = segments_in_world(t.los_heights, t.x0, t.y0, t.dx, t.dy, a, b, eye[None],
                                      np.array([math.inf]), 0.5, 30.0)
    for k in range(len(a)):
        grid_args = (t.los_heights, t.x0, t.y0, t.dx, t.dy)
        assert seen[k] == (exposed_parameter_reference(*grid_args, a[k], b[k], eye, math.inf)
                           is not None)
        assert outside[k] == (corridor_violation_reference(*grid_args, a[k], b[k], 0.5, 30.0,
                                                           1e-9) is not None)


def test_a_sight_line_along_the_border_line_is_decided_alike_by_kernel_and_reference():
    """held-out-2 of benchmarks/robust.py at 200 m: an eye moved onto the east edge and a point
    on the north-east corner node; rounding put the crossings a hair beyond the last node, and
    the reference dropped them (it said exposed where the kernel, rightly, said hidden)."""
    heights = generate_heights("valleys", 64, 64, relief=150, seed=9002)
    t = make_terrain(heights, 20.0, 20.0)
    eye = np.array([1260.0, 422.547986, 286.57190932])
    for z in (250.0, 259.7335, 266.0):
        p = np.array([1260.0, 1260.0, z])
        need = required_height_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, eye, *p[:2])
        hidden = exposed_parameter_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy, p, p, eye,
                                             math.inf) is None
        assert hidden == (z < need) == outpost_hides_segment(
            t.los_heights, t.x0, t.y0, t.dx, t.dy, *eye, math.inf, *p, *p, LOS_EPS)
