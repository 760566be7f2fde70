"""The no-fly polygons (``tcover/planner/nofly.py``): hole-free pieces that tile the exposed area,
simplified within the tolerance, with every no-fly node inside and every other node outside."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path

from tcover.model.terrain import Terrain
from tcover.planner.nofly import _crosses_itself, _field, _filled, nodes_inside, nofly_polygons


def _terrain(mask: np.ndarray, dx: float = 20.0, dy: float = 20.0, x0=0.0, y0=0.0) -> Terrain:
    h = np.zeros(mask.shape)
    return Terrain(heights=h, valid=np.ones(mask.shape, bool), los_heights=h, dx=dx, dy=dy,
                   x0=x0, y0=y0)


def _segment_distance(points, a, b):
    d = b - a
    t = np.clip(((points - a) @ d) / max(d @ d, 1e-300), 0, 1)
    return np.hypot(*(points - (a + t[:, None] * d)).T)


def _ring_distance(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Distance of each point to a closed ring's boundary."""
    closed = np.vstack([ring, ring[:1]])
    return np.min([_segment_distance(points, closed[k], closed[k + 1])
                   for k in range(len(ring))], axis=0)


def _check(terrain: Terrain, mask: np.ndarray, tolerance: float):
    nofly = nofly_polygons(terrain, mask, tolerance)
    inside = nodes_inside(nofly.polygons, terrain)
    assert np.array_equal(inside, mask)  # every no-fly node inside, every other outside
    raw = nofly_polygons(terrain, mask, 0.0)
    for ring in nofly.polygons:
        assert len(ring) >= 3 and not _crosses_itself(ring)
        x, y = ring[:, 0], ring[:, 1]
        assert np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) > 0  # counter-clockwise
    assert np.array_equal(nodes_inside(raw.polygons, terrain), mask)
    # simplified within the tolerance: every raw boundary vertex is near a simplified ring
    if nofly.polygons:
        raw_points = np.vstack(raw.polygons)
        near = np.min([_ring_distance(raw_points, ring) for ring in nofly.polygons], axis=0)
        assert near.max() <= tolerance + 1e-9
    assert nofly.vertices <= raw.vertices
    return nofly


def test_a_hole_is_opened_by_a_cut_and_the_pieces_tile_the_area():
    mask = np.zeros((9, 11), bool)
    mask[1:8, 1:10] = True
    mask[4, 5] = False  # a flyable pocket, where a UAV may fly
    mask[3:5, 2] = False
    terrain = _terrain(mask)
    xs, ys, z = _field(terrain, mask)
    assert any(len(p) > 1 for p in _filled(xs, ys, z))  # one polygon with holes ...
    nofly = _check(terrain, mask, 0.0)
    assert len(nofly.polygons) >= 2  # ... becomes hole-free pieces
    for ring in nofly.polygons:
        pocket = Path(ring).contains_points([(5 * 20.0, 4 * 20.0), (2 * 20.0, 3 * 20.0)])
        assert not pocket.any()


def test_nodes_on_the_dem_edge_are_inside_and_saddles_keep_flyable_diagonals_open():
    mask = np.zeros((4, 4), bool)
    mask[0, 0] = mask[1, 1] = True  # diagonal no-fly pair, flyable (0,1) and (1,0)
    mask[3, :] = True  # the northern edge row
    terrain = _terrain(mask)
    nofly = _check(terrain, mask, 0.0)
    # the diagonal flight edge between the flyable (0, 1) and (1, 0) passes the saddle's
    # centre, which is outside every polygon
    centre = [(10.0, 10.0)]
    assert not any(Path(r).contains_points(centre)[0] for r in nofly.polygons)
    north = max(r[:, 1].max() for r in nofly.polygons)
    assert north == pytest.approx(3 * 20.0 + 20.0 / 2)  # half a cell beyond the edge


def test_simplification_cuts_vertices_and_shrinks_the_tolerance_only_where_needed():
    rng = np.random.default_rng(5)
    yy, xx = np.mgrid[0:60, 0:70]
    blob = (xx - 30) ** 2 / 400 + (yy - 28) ** 2 / 250 + 0.3 * rng.standard_normal((60, 70)) < 1
    terrain = _terrain(blob, dx=25.0, dy=31.0, x0=500000.0, y0=4_000_000.0)
    raw = nofly_polygons(terrain, blob, 0.0)
    simple = _check(terrain, blob, 31.0)
    assert simple.vertices < 0.6 * raw.vertices
    assert simple.tolerance == 31.0 and all(t <= 31.0 for t in simple.tolerances)


def test_nothing_exposed_gives_no_polygon():
    mask = np.zeros((5, 5), bool)
    nofly = nofly_polygons(_terrain(mask), mask, 20.0)
    assert nofly.polygons == () and nofly.nodes == 0


@settings(max_examples=40, deadline=None)
@given(st.integers(4, 14), st.integers(4, 14), st.integers(0, 2**32 - 1),
       st.floats(0.2, 0.8), st.sampled_from([0.0, 5.0, 20.0, 60.0]),
       st.sampled_from([(20.0, 20.0), (20.0, 33.0), (41.0, 17.0)]))
def test_random_masks_keep_every_node_on_its_side(ny, nx, seed, share, tolerance, cell):
    mask = np.random.default_rng(seed).random((ny, nx)) < share
    _check(_terrain(mask, *cell), mask, tolerance)


def test_the_polygons_keep_clear_of_the_flights_they_are_given():
    """A hidden chord may pass a third of a cell from an exposed node: half-way boundaries would
    cut it; given the flights, the boundary is pulled in towards that node."""
    from tcover.planner.nofly import _segments, flights_crossing

    mask = np.zeros((7, 9), bool)
    mask[2:5, 3:6] = True
    terrain = _terrain(mask, dx=234.0, dy=234.0)
    # a flight along the row y = 1.7 cells: 0.3 cell south of the block's southern nodes
    flight = np.array([[0.0, 1.7 * 234.0, 100.0], [8 * 234.0, 1.7 * 234.0, 100.0],
                       [8 * 234.0, 6 * 234.0, 100.0]])
    plain = nofly_polygons(terrain, mask, 0.0)
    assert sum(flights_crossing(r, _segments([flight])) for r in plain.polygons) > 0
    for tolerance in (0.0, 120.0, 500.0):
        aware = nofly_polygons(terrain, mask, tolerance, [flight])
        assert aware.conflicts == 0
        assert sum(flights_crossing(r, _segments([flight])) for r in aware.polygons) == 0
        assert np.array_equal(nodes_inside(aware.polygons, terrain), mask)


def test_a_flight_between_two_adjacent_exposed_nodes_is_reported():
    from tcover.planner.nofly import _segments, flights_crossing

    mask = np.zeros((5, 5), bool)
    mask[2, 1:4] = True
    terrain = _terrain(mask)
    flight = np.array([[50.0, 0.0], [50.0, 80.0]])  # north through (2, 2)-(2, 3)'s edge
    nofly = nofly_polygons(terrain, mask, 0.0, [flight])
    assert nofly.conflicts == 1
    assert np.array_equal(nodes_inside(nofly.polygons, terrain), mask)
    assert sum(flights_crossing(r, _segments([flight])) for r in nofly.polygons) == 1


def test_the_tolerance_shrinks_a_fence_given_its_flights():
    """Vetted against every flyable node (a fence for any plan), a jagged exposed area keeps
    about the same vertices whatever the tolerance; given the missions' flights the fence may
    take in hidden ground they do not use, and a larger tolerance gives fewer vertices -- with
    every exposed node still inside and no flight met."""
    from tcover.planner.nofly import _segments, flights_crossing

    rng = np.random.default_rng(11)
    yy, xx = np.mgrid[0:50, 0:60]
    mask = ((xx - 20) ** 2 / 150 + (yy - 25) ** 2 / 300 + 0.6 * rng.standard_normal((50, 60))
            < 1) | ((xx - 45) ** 2 / 60 + (yy - 12) ** 2 / 40 < 1)
    mask[43:48, :] = mask[:, 56:60] = mask[28:33, 30:] = False  # hidden lanes the UAV flies
    terrain = _terrain(mask, dx=30.0, dy=30.0)
    flight = np.array([[0.0, 45 * 30.0, 80.0], [58 * 30.0, 45 * 30.0, 80.0],
                       [58 * 30.0, 30 * 30.0, 80.0], [33 * 30.0, 30 * 30.0, 80.0]])
    any_plan = [nofly_polygons(terrain, mask, k * 30.0).vertices for k in (1, 4)]
    these = [nofly_polygons(terrain, mask, k * 30.0, [flight]) for k in (0, 1, 4)]
    assert any_plan[1] >= 0.9 * any_plan[0]  # the node separation binds, not the tolerance
    assert these[0].vertices > these[1].vertices > these[2].vertices
    assert these[2].vertices < 0.7 * any_plan[1]
    for nofly in these:
        inside = nodes_inside(nofly.polygons, terrain)
        assert inside[mask].all() and nofly.conflicts == 0
        assert sum(flights_crossing(r, _segments([flight])) for r in nofly.polygons) == 0
        assert not any(_crosses_itself(r) for r in nofly.polygons)


def test_a_fence_fits_px4_by_vertices_and_ardupilot_by_bytes():
    from tcover.planner.nofly import NoFly, fence_overflow

    def fence(*sizes):
        rings = tuple(np.zeros((n, 2)) for n in sizes)
        return NoFly(polygons=rings, tolerance=0.0, tolerances=(0.0,) * len(sizes), nodes=1,
                     raw_vertices=sum(sizes))

    assert fence_overflow(fence(60, 3), "px4") is None
    assert fence_overflow(fence(60, 4), "px4") == "PX4 stores 63 fence vertices"
    assert fence_overflow(fence(69), "ardupilot") is None  # 4 + 2 + 69 * 8 + 1 = 559 bytes
    assert fence_overflow(fence(70), "ardupilot").startswith("ArduPilot (Copter on a Pixhawk) "
                                                             "stores 560 bytes")
    assert fence_overflow(fence(33, 33, 3), "ardupilot").startswith("ArduPilot")  # 2 a polygon
    assert fence_overflow(fence(64), "generic") == "PX4 stores 63 fence vertices"
    assert fence_overflow(fence(63), "generic") is None
