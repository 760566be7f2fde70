"""The viewshed sweep gives the pair-by-pair kernel's and the reference's rows, bit for bit."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_terrain
from tcover.formats.instance import ConeSpec, SensorSpec
from tcover.model.viewshed import HIDDEN, UNDECIDED, VISIBLE, in_threads, sweep_decisions
from tcover.model.visibility import (
    NORMAL_VIEW,
    PARTIAL_VIEW,
    terrain_targets,
    view_bits,
    view_kinds_reference_batch,
)


def reference_bits(terrain, points, sensor):
    """Packed rows by the plain reference rules (every grid line, vectorised)."""
    targets = terrain_targets(terrain)
    k, n = len(points), targets.flat.size
    kinds = view_kinds_reference_batch(terrain, np.repeat(points, n, axis=0),
                                       np.tile(targets.xyz, (k, 1)),
                                       np.tile(targets.normals, (k, 1)), sensor).reshape(k, n)
    pack = lambda a: np.packbits(a, axis=1, bitorder="little")  # noqa: E731
    return pack(kinds == NORMAL_VIEW), pack(kinds == PARTIAL_VIEW)


def assert_rows_equal(terrain, points, sensor):
    """Sweep rows == walking kernel rows == reference rows; returns the sweep's counts."""
    targets = terrain_targets(terrain)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    normal, partial, counts = view_bits(terrain, points, targets, sensor, method="sweep",
                                        stats=True)
    walk_normal, walk_partial = view_bits(terrain, points, targets, sensor, method="walk")
    ref_normal, ref_partial = reference_bits(terrain, points, sensor)
    np.testing.assert_array_equal(normal, walk_normal)
    np.testing.assert_array_equal(normal, ref_normal)
    if sensor.cones is None:
        assert partial is None and walk_partial is None
    else:
        np.testing.assert_array_equal(partial, walk_partial)
        np.testing.assert_array_equal(partial, ref_partial)
    return counts


@st.composite
def terrains(draw, max_side=14):
    """Random terrains with ``dx != dy``, offset origins and near-tie-prone shapes: real-valued
    noise, integer heights, flat ground, ridges of equal height along grid and diagonal lines,
    planes, terraces, and some nodata."""
    ny = draw(st.integers(2, max_side))
    nx = draw(st.integers(2, max_side))
    kind = draw(st.sampled_from(["noise", "integer", "flat", "ridges", "plane", "terraces"]))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    i, j = np.mgrid[0:ny, 0:nx]
    if kind == "noise":
        h = rng.uniform(0, 20, (ny, nx))
    elif kind == "integer":
        h = rng.integers(0, 4, (ny, nx)).astype(float)
    elif kind == "flat":
        h = np.full((ny, nx), float(rng.integers(-3, 4)))
    elif kind == "ridges":
        h = np.zeros((ny, nx))
        for _ in range(rng.integers(1, 4)):
            height = float(rng.integers(1, 8))
            choice = rng.integers(0, 3)
            if choice == 0:
                h[:, rng.integers(0, nx)] = height
            elif choice == 1:
                h[rng.integers(0, ny), :] = height
            else:
                h[(i - j) == rng.integers(-ny + 1, nx)] = height
    elif kind == "plane":
        h = 1.5 * i - 0.5 * j + 2.0
    else:
        h = np.floor((i + 2 * j) / 3.0) * 2.0
    valid = None
    if draw(st.booleans()) and ny * nx > 4:
        valid = rng.random((ny, nx)) > 0.15
        valid.flat[0] = True
    dx = draw(st.floats(0.5, 3.0))
    dy = draw(st.floats(0.5, 3.0).filter(lambda v: abs(v - dx) > 1e-3))
    x0 = draw(st.sampled_from([0.0, -37.25, 13.5, 452_000.0]))
    y0 = draw(st.sampled_from([0.0, 21.75, -8.0, 421_000.0, 4_210_000.0]))
    heights = h if valid is None else np.where(valid, h, np.nan)
    return make_terrain(heights, dx, dy, x0, y0, valid=valid)


@st.composite
def viewpoints(draw, terrain, count=6):
    """Viewpoints on nodes (lifted by integers, fractions, nothing, or buried), anywhere on the
    terrain, on a grid line between nodes, a hair off a node, and outside the grid."""
    ny, nx = terrain.shape
    h = terrain.los_heights
    out = []
    for _ in range(count):
        i = draw(st.integers(0, ny - 1))
        j = draw(st.integers(0, nx - 1))
        fx = draw(st.floats(0, nx - 1))
        fy = draw(st.floats(0, ny - 1))
        lift = draw(st.sampled_from([0.0, 1.0, 2.0, 5.0, 0.37, 12.5, -1.0]))
        where = draw(st.sampled_from(["node", "node", "node", "free", "line-x", "line-y",
                                      "hair", "outside"]))
        x, y = terrain.x0 + j * terrain.dx, terrain.y0 + i * terrain.dy
        z = h[i, j] + lift
        if where == "free":
            x, y = terrain.x0 + fx * terrain.dx, terrain.y0 + fy * terrain.dy
            z = float(np.nanmax(h)) + lift
        elif where == "line-x":
            y = terrain.y0 + fy * terrain.dy
        elif where == "line-y":
            x = terrain.x0 + fx * terrain.dx
        elif where == "hair":
            x += 1e-11 * terrain.dx
        elif where == "outside":
            x = terrain.x0 - 0.5 * terrain.dx
        out.append((x, y, z))
    return np.array(out)


@settings(max_examples=600)
@given(data=st.data(), terrain=terrains())
def test_sweep_rows_match_the_kernel_and_the_reference(data, terrain):
    points = data.draw(viewpoints(terrain))
    assert_rows_equal(terrain, points, SensorSpec())


@settings(max_examples=200)
@given(data=st.data(), terrain=terrains(max_side=10),
       sensor_range=st.none() | st.floats(0.5, 30.0),
       cones=st.none() | st.sampled_from([(30.0, 60.0), (10.0, 85.0), (45.0, 90.0)]))
def test_sweep_rows_match_with_range_and_cones(data, terrain, sensor_range, cones):
    points = data.draw(viewpoints(terrain, count=4))
    spec = None if cones is None else ConeSpec(theta0_deg=cones[0], theta_max_deg=cones[1])
    assert_rows_equal(terrain, points, SensorSpec(range=sensor_range, cones=spec))


def _hills(ny, nx, seed):
    rng = np.random.default_rng(seed)
    i, j = np.mgrid[0:ny, 0:nx]
    h = 25 * np.sin(j / 6.0 + seed) * np.cos(i / 8.0) + 8 * np.sin((i + j) / 3.5)
    return h + rng.uniform(0, 2, (ny, nx))


@pytest.mark.parametrize("seed", [0, 1])
def test_sweep_decides_almost_every_pair_and_matches_the_reference(seed):
    """On a rolling 40×47 terrain the sweep decides nearly every pair itself (so the equality
    is not the walk's alone), from viewpoints on nodes and off them."""
    terrain = make_terrain(_hills(40, 47, seed), 7.0, 11.0, 100.0, -50.0)
    rng = np.random.default_rng(seed)
    h = terrain.los_heights
    points = []
    for _ in range(6):
        i, j = rng.integers(0, 40), rng.integers(0, 47)
        points.append((terrain.x0 + j * 7.0, terrain.y0 + i * 11.0, h[i, j] + 20.0))
    for _ in range(3):  # between grid lines (a viewpoint within kappa of one is walked)
        fi = rng.integers(3, 36) + rng.uniform(0.1, 0.9)
        fj = rng.integers(3, 43) + rng.uniform(0.1, 0.9)
        points.append((terrain.x0 + fj * 7.0, terrain.y0 + fi * 11.0, h.max() + 5.0))
    counts = assert_rows_equal(terrain, np.array(points), SensorSpec())
    n = terrain_targets(terrain).flat.size
    assert (counts[:, 0] >= 0.99 * n).all(), counts[:, 0] / n
    assert (counts[:, 2] == 0).all()


def test_exact_touch_is_walked_and_not_blocked():
    """A ridge whose top lies exactly on the sight line (a tie in R3: not strictly above) is
    too close to call for the sweep; the walk decides, and the target is seen."""
    h = np.zeros((5, 11))
    h[:, 5] = 5.0
    terrain = make_terrain(h, 2.0, 3.0)
    eye = (0.0, 2 * 3.0, 10.0)  # node (2, 0), 10 m up: the line to (2, 10) touches (2, 5)
    counts = assert_rows_equal(terrain, [eye], SensorSpec())
    targets = terrain_targets(terrain)
    normal, _ = view_bits(terrain, np.array([eye]), targets, SensorSpec(), method="sweep")
    seen = np.unpackbits(normal[0], count=targets.flat.size, bitorder="little").astype(bool)
    assert seen[2 * 11 + 10]
    assert counts[0, 3] > 0  # some pairs were walked


def test_decisions_agree_with_the_walk_where_made():
    """Every decision the sweep makes is the walking kernel's decision for that node."""
    from tcover.model.los import LOS_EPS, segment_blocked

    terrain = make_terrain(_hills(30, 33, 3), 4.0, 5.0)
    hl = terrain.los_heights
    ny, nx = hl.shape
    h_abs = float(np.abs(hl).max())
    h_step = float(max(np.abs(np.diff(hl, axis=0)).max(), np.abs(np.diff(hl, axis=1)).max()))
    dec = np.empty(ny * nx, dtype=np.int8)
    stats = np.zeros(4, dtype=np.int64)
    for ex, ey in [(12 * 4.0, 17 * 5.0), (0.0, 0.0), (5.3 * 4.0, 20.6 * 5.0)]:
        ez = 45.0
        assert sweep_decisions(hl, np.ascontiguousarray(hl.T), 0.0, 0.0, 4.0, 5.0, ex, ey, ez,
                               h_abs, h_step, math.inf, dec, stats)
        assert (dec != UNDECIDED).mean() > 0.98
        for f in range(ny * nx):
            i, j = divmod(f, nx)
            blocked = segment_blocked(hl, 0.0, 0.0, 4.0, 5.0, ex, ey, ez, j * 4.0, i * 5.0,
                                      hl[i, j], LOS_EPS)
            if dec[f] == VISIBLE:
                assert not blocked
            elif dec[f] == HIDDEN:
                assert blocked


def test_viewpoints_the_sweep_does_not_take_are_walked():
    """Off the grid or a hair off a grid line, every pair is walked, with the same rows."""
    terrain = make_terrain(_hills(12, 9, 5), 2.0, 1.5)
    h = terrain.los_heights
    points = np.array([(-1.0, 3.0, 40.0),               # outside the grid
                       (4.0 + 1e-12, 6.0, h[4, 2] + 3),  # a hair east of node (4, 2)
                       (4.0, 6.0, h[4, 2] + 3)])         # the node itself
    counts = assert_rows_equal(terrain, points, SensorSpec())
    n = terrain_targets(terrain).flat.size
    assert counts[0, 0] == 0 and counts[1, 0] == 0
    assert counts[2, 0] > 0.8 * n


def test_unknown_method_is_refused():
    terrain = make_terrain(np.zeros((3, 3)), 1.0, 2.0)
    with pytest.raises(ValueError, match="method"):
        view_bits(terrain, np.zeros((1, 3)), terrain_targets(terrain), SensorSpec(),
                  method="guess")


def test_sweep_with_range_and_cones_on_a_larger_terrain():
    """With a sensor range and wide cones the sweep still decides most asked pairs (it stops
    at the farthest target they let through), and the rows are the reference's."""
    terrain = make_terrain(_hills(40, 47, 2), 7.0, 11.0)
    h = terrain.los_heights
    points = np.array([(j * 7.0, i * 11.0, h[i, j] + 30.0) for i, j in
                       [(20, 23), (5, 40), (33, 8), (0, 0)]])
    sensor = SensorSpec(range=300.0, cones=ConeSpec(theta0_deg=20.0, theta_max_deg=88.0))
    counts = assert_rows_equal(terrain, points, sensor)
    assert (counts[:, 0] > 0.95 * (counts[:, 0] + counts[:, 3])).all()


def test_viewpoint_on_its_cells_diagonal_is_swept_without_a_division_by_zero():
    """Found by the property test: from (0.875, 0.525) on a 2×2 grid with ``dy = 0.6`` the first
    line's minor edge spans no representable direction (``Y / X`` rounds to -1); the sweep
    must still give the reference's rows -- and the rows of the viewpoints after it, which a
    failure inside the parallel loop used to leave empty."""
    terrain = make_terrain(np.array([[12.73923375, 5.39573428], [0.81947048, 0.33055271]]),
                           1.0, 0.6)
    z = 12.73923375
    points = [(0.0, 0.0, z)] * 3 + [(0.875, 0.525, z)] + [(0.0, 0.0, z)] * 2
    assert_rows_equal(terrain, points, SensorSpec())
    targets = terrain_targets(terrain)
    normal, _ = view_bits(terrain, np.array(points, dtype=float), targets, SensorSpec(),
                          method="sweep")
    assert (normal[:, 0] == 15).all()


def test_equal_slopes_that_round_into_a_crossing_are_no_division_by_zero():
    """Found by the property test: from (7, 4, 2) on this terrain the merge meets a horizon
    piece and a line piece of equal slope whose difference changes sign by rounding; their
    crossing is at infinity (the kernel raised ZeroDivisionError), and the rows are the
    reference's."""
    h = np.array([[3, np.nan, 3, 0, 1, 3, 3, 1, 2, 2, 2, 3, 3],
                  [0, 3, 3, 3, 1, 3, np.nan, 2, 2, 1, 3, 3, 2],
                  [1, 1, 2, 1, np.nan, 2, 2, 3, 3, 2, 3, np.nan, 0],
                  [2, 3, 1, 3, 3, 3, 0, 3, 1, np.nan, np.nan, 0, 1],
                  [0, 1, 1, np.nan, 3, 3, 3, 1, 0, 2, 1, 0, 2],
                  [2, 2, 3, 2, np.nan, 1, 0, 1, 1, 1, 3, 2, 3]], dtype=float)
    terrain = make_terrain(h, 1.0, 2.0)
    assert_rows_equal(terrain, [(7.0, 4.0, 2.0), (0.0, 0.0, 3.0)], SensorSpec())


@pytest.mark.parametrize("threads", [1, 2])
def test_the_threads_cover_every_index_once_and_pass_errors_on(threads):
    """``in_threads`` hands out every index of the work exactly once, on one thread or two, and
    an error in a range reaches the caller (a numba ``prange`` could drop it)."""
    before = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        for count in (0, 1, 2, 31, 1000):
            seen = np.zeros(count, dtype=np.int64)

            def work(lo, hi, seen=seen):
                seen[lo:hi] += 1

            in_threads(count, work)
            assert (seen == 1).all(), count

        def failing(lo, hi):
            if lo <= 500 < hi:
                raise ValueError("the range with 500")

        with pytest.raises(ValueError, match="the range with 500"):
            in_threads(1000, failing)
    finally:
        numba.set_num_threads(before)
