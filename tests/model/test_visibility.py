"""Visibility rows agree with the reference rules; cone geometry matches closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import build, instance_dict, make_terrain
from tcover.formats.instance import ConeSpec, SensorSpec
from tcover.model.visibility import (
    NO_VIEW,
    NORMAL_VIEW,
    PARTIAL_VIEW,
    azimuth_gap,
    azimuths,
    tangent_basis,
    terrain_normals,
    view_kind_reference,
    view_kinds_reference_batch,
    view_reference,
    views_opposite,
)


def reference_rows(problem):
    """(K, N) view kinds by the reference rules."""
    vis, sensor = problem.visibility, problem.instance.sensor
    kinds = np.zeros((problem.candidates.count, vis.n_targets), dtype=int)
    for k, e in enumerate(problem.candidates.xyz):
        for p in range(vis.n_targets):
            kinds[k, p] = view_reference(problem.terrain, e, vis.target_xyz[p], vis.normals[p],
                                         sensor)
    return kinds


def assert_rows_match_reference(problem):
    kinds = reference_rows(problem)
    vis = problem.visibility
    np.testing.assert_array_equal(vis.dense(), kinds == NORMAL_VIEW)
    np.testing.assert_array_equal(vis.dense(partial=True), kinds == PARTIAL_VIEW)


@settings(max_examples=10)
@given(family=st.sampled_from(["hills", "valleys", "ridges", "flat", "undulations"]),
       seed=st.integers(0, 10_000), cones=st.booleans(), sensor_range=st.none() | st.floats(30, 200),
       ox=st.floats(0, 1), oy=st.floats(0, 1))
def test_visibility_rows_match_reference_on_random_terrains(family, seed, cones, sensor_range,
                                                            ox, oy):
    sensor = {"range": sensor_range}
    if cones:
        sensor["cones"] = {"theta0_deg": 25, "theta_max_deg": 65}
    problem = build(instance_dict(
        terrain={"generator": {"family": family, "seed": seed, "rows": 11, "cols": 13,
                               "relief": 40}, "cell_size": [7, 11]},
        outposts=[{"x": ox * 84, "y": oy * 110, "mast": 3}], sensor=sensor))
    assert_rows_match_reference(problem)


def test_cone_fixture_rows_match_reference_with_both_kinds(cone_problem):
    assert_rows_match_reference(cone_problem)
    normal, partial = cone_problem.visibility.counts()
    assert normal.sum() > 0 and partial.sum() > 0


def test_nodata_nodes_are_not_targets():
    heights = np.full((8, 8), 2.0)
    heights[3, 4] = -9999
    problem = build(instance_dict(terrain={"heights": heights.tolist(), "cell_size": 5,
                                           "nodata": -9999}, outposts=[]))
    assert problem.visibility.n_targets == 63
    assert 3 * 8 + 4 not in problem.visibility.target_flat


@pytest.mark.parametrize("slope", [(0.0, 0.0), (0.5, 0.0), (0.3, -0.8), (-1.2, 0.4)])
def test_normals_on_tilted_planes_match_the_closed_form(slope):
    a, b = slope
    y, x = np.mgrid[0:6, 0:7]
    dx, dy = 2.0, 3.0
    terrain = make_terrain(a * x * dx + b * y * dy, dx, dy)
    expected = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    normals = terrain_normals(terrain)
    np.testing.assert_allclose(normals.reshape(-1, 3), np.tile(expected, (42, 1)), atol=1e-12)
    u, v = tangent_basis(normals)
    np.testing.assert_allclose(np.einsum("...i,...i", u, normals), 0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("...i,...i", v, normals), 0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 1, atol=1e-12)


def _rotate_towards(normal, tangent, theta_deg):
    t = math.radians(theta_deg)
    return math.cos(t) * np.asarray(normal) + math.sin(t) * np.asarray(tangent)


@pytest.mark.parametrize("slope", [(0.0, 0.0), (0.7, -0.2)])
def test_view_kind_follows_the_angle_to_the_normal(slope):
    a, b = slope
    normal = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    tangent = np.cross(normal, [0.0, 1.0, 0.0])
    tangent /= np.linalg.norm(tangent)
    cos0, cosmax = math.cos(math.radians(30)), math.cos(math.radians(60))
    target = np.array([5.0, 5.0, 1.0])
    for theta, kind in [(0, NORMAL_VIEW), (29.9, NORMAL_VIEW), (30.1, PARTIAL_VIEW),
                        (59.9, PARTIAL_VIEW), (60.1, NO_VIEW), (120, NO_VIEW)]:
        viewpoint = target + 40 * _rotate_towards(normal, tangent, theta)
        assert view_kind_reference(viewpoint, target, normal, cos0, cosmax) == kind, theta


@pytest.mark.parametrize("slope", [(0.0, 0.0), (0.6, 0.3)])
def test_opposite_views_rule_with_hand_placed_viewpoints(slope):
    a, b = slope
    normal = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    (u,), (v,) = tangent_basis(normal[None, :])
    target = np.zeros(3)

    def at(azimuth_deg, lift=0.8):
        az = math.radians(azimuth_deg)
        return target + 10 * (math.cos(az) * u + math.sin(az) * v) + 10 * lift * normal

    for first, second, opposite in [(0, 130, True), (0, 110, False), (0, 180, True),
                                    (170, -60, True), (170, 60, False), (-150, 60, True), (45, 45, False)]:
        pa, pb = at(first), at(second)
        assert views_opposite(target, normal, pa, pb, 120.0) is opposite
        az = azimuths(np.stack([pa, pb]), np.zeros((2, 3)), np.stack([u, u]),
                      np.stack([v, v]))
        assert azimuth_gap(az, [first, second]).max() < 1e-9
        assert (azimuth_gap(az[0], az[1]) > 120.0) == opposite


def test_without_cones_every_view_is_normal(hills_problem):
    assert hills_problem.visibility.partial_bits is None
    assert hills_problem.visibility.partial_targets(0).size == 0
    normal, partial = hills_problem.visibility.counts()
    assert normal.sum() > 0 and partial.sum() == 0


def test_rows_unpack_to_the_dense_matrix(cone_problem):
    vis = cone_problem.visibility
    dense = vis.dense()
    for k in range(0, vis.n_candidates, 7):
        np.testing.assert_array_equal(vis.normal_targets(k), np.flatnonzero(dense[k]))
    assert vis.nbytes == 2 * vis.n_candidates * math.ceil(vis.n_targets / 8)


def test_sensor_range_is_three_dimensional():
    terrain = make_terrain(np.zeros((3, 3)), 10.0, 10.0)
    sensor = SensorSpec(range=25.0)
    # 20 m across and 15 m up: 25 m away, just in range; 16 m up is out of range.
    assert view_reference(terrain, (20.0, 0.0, 15.0), (0.0, 0.0, 0.0), (0, 0, 1), sensor) == 1
    assert view_reference(terrain, (20.0, 0.0, 16.0), (0.0, 0.0, 0.0), (0, 0, 1), sensor) == 0
    coned = SensorSpec(range=None, cones=ConeSpec(theta0_deg=30, theta_max_deg=60))
    assert view_reference(terrain, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0, 0, 1), coned) == 0


def test_batch_reference_view_kinds_match_the_scalar_reference(cone_problem):
    vis, cands = cone_problem.visibility, cone_problem.candidates
    rng = np.random.default_rng(2)
    k = rng.integers(cands.count, size=400)
    p = rng.integers(vis.n_targets, size=400)
    batch = view_kinds_reference_batch(cone_problem.terrain, cands.xyz[k], vis.target_xyz[p],
                                       vis.normals[p], cone_problem.instance.sensor)
    scalar = [view_reference(cone_problem.terrain, cands.xyz[a], vis.target_xyz[b],
                             vis.normals[b], cone_problem.instance.sensor) for a, b in zip(k, p, strict=True)]
    assert batch.tolist() == scalar
    assert {NO_VIEW, NORMAL_VIEW, PARTIAL_VIEW} <= set(scalar)


def test_sweep_rows_equal_the_walking_kernel_on_the_fixtures(hills_problem, cone_problem,
                                                             demo_problem):
    """The model's rows (the kernel :func:`walk_or_sweep` picks), the viewshed sweep's and the
    pair-by-pair kernel's are the same, bit for bit."""
    from tcover.model.visibility import terrain_targets, view_bits

    for problem in (hills_problem, cone_problem, demo_problem):
        vis, sensor = problem.visibility, problem.instance.sensor
        targets = terrain_targets(problem.terrain)
        walk_normal, walk_partial = view_bits(problem.terrain, problem.candidates.xyz, targets,
                                              sensor, method="walk")
        sweep_normal, sweep_partial = view_bits(problem.terrain, problem.candidates.xyz,
                                                targets, sensor, method="sweep")
        np.testing.assert_array_equal(vis.normal_bits, walk_normal)
        np.testing.assert_array_equal(sweep_normal, walk_normal)
        if sensor.cones is None:
            assert vis.partial_bits is None and walk_partial is None and sweep_partial is None
        else:
            np.testing.assert_array_equal(vis.partial_bits, walk_partial)
            np.testing.assert_array_equal(sweep_partial, walk_partial)


def test_small_jobs_are_walked_and_large_ones_swept():
    """``auto`` walks a job of at most WALK_WORK pair-cells on a grid of at most WALK_NODES
    nodes (the demo's size) and sweeps the others; a sensor range shortens what a sight line
    spans, so more pairs are walked."""
    from tcover.model.visibility import WALK_NODES, WALK_WORK, walk_or_sweep

    demo = make_terrain(np.zeros((48, 48)), 20.0, 20.0)
    assert walk_or_sweep(demo, 644, 48 * 48, SensorSpec(range=600.0)) == "walk"
    assert walk_or_sweep(demo, 48 * 48, 48 * 48, SensorSpec()) == "sweep"
    # the work is viewpoints × targets in range × cells spanned: one viewpoint more is a sweep
    side = 100
    grid = make_terrain(np.zeros((side, side)), 10.0, 10.0)
    assert side * side <= WALK_NODES
    most = int(WALK_WORK // (side * side * side))
    assert walk_or_sweep(grid, most, side * side, SensorSpec()) == "walk"
    assert walk_or_sweep(grid, most + 1, side * side, SensorSpec()) == "sweep"
    assert walk_or_sweep(grid, 10 * most, side * side, SensorSpec(range=200.0)) == "walk"
    # a large grid (Jacksboro's) is swept whatever its job
    large = make_terrain(np.zeros((344, 403)), 74.4, 92.7)
    assert walk_or_sweep(large, 1, 344 * 403, SensorSpec(range=300.0)) == "sweep"
