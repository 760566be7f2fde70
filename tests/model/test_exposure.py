"""The exposure surface: z_vis per outpost, the ceiling, the floor and the flyable mask."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from conftest import height_grids, make_terrain
from tcover.formats.instance import FlightSpec, Outpost
from tcover.model.exposure import compute_exposure, z_vis_grid, z_vis_reference
from tcover.model.los import segment_blocked_reference
from tcover.model.uncertainty import EXACT, outpost_eyes


@st.composite
def terrains_with_outpost(draw):
    hl, x0, y0, dx, dy = draw(height_grids(max_height=30.0, max_cell=4.0, max_offset=100.0))
    terrain = make_terrain(hl, dx, dy, x0=x0, y0=y0)
    outpost = Outpost(x=draw(st.floats(terrain.x0, terrain.x1)),
                      y=draw(st.floats(terrain.y0, terrain.y1)),
                      mast=draw(st.floats(0.0, 10.0)),
                      range=draw(st.none() | st.floats(0.5, 40.0)))
    return terrain, outpost


@given(terrains_with_outpost())
def test_z_vis_kernel_matches_reference_on_every_node(case):
    terrain, outpost = case
    eyes, ranges, *_ = outpost_eyes(terrain, (outpost,), EXACT)
    fast = z_vis_grid(terrain, eyes[0], ranges[0])
    for i in range(terrain.ny):
        for j in range(terrain.nx):
            assert fast[i, j] == z_vis_reference(terrain, eyes[0], ranges[0], i, j)


@given(terrains_with_outpost())
def test_z_vis_is_the_lowest_altitude_the_outpost_sees(case):
    """0.01 m above z_vis the outpost sees the point; 0.01 m below it does not."""
    terrain, outpost = case
    eyes, ranges, *_ = outpost_eyes(terrain, (outpost,), EXACT)
    z_vis = z_vis_grid(terrain, eyes[0], ranges[0])
    t = terrain
    for i in range(t.ny):
        for j in range(t.nx):
            z = z_vis[i, j]
            x, y = t.x0 + j * t.dx, t.y0 + i * t.dy
            if math.isinf(z):  # beyond the outpost's range
                assert math.hypot(x - eyes[0][0], y - eyes[0][1]) > ranges[0]
                continue
            assert not segment_blocked_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy,
                                                 eyes[0], (x, y, z + 0.01))
            if z > t.heights[i, j] + 0.01:  # the ground itself is hidden
                assert segment_blocked_reference(t.los_heights, t.x0, t.y0, t.dx, t.dy,
                                                 eyes[0], (x, y, z - 0.01))


def test_ceiling_floor_and_flyable_follow_the_formula():
    # A wall at column 2 hides the columns behind it from an outpost on the left.
    heights = np.zeros((3, 6))
    heights[:, 2] = 20.0
    terrain = make_terrain(heights, 10.0, 10.0)
    flight = FlightSpec(clearance=2.0, max_agl=30.0, margin=1.0)
    exposure = compute_exposure(terrain, (Outpost(x=0.0, y=10.0, mast=2.0),), flight)
    expected = np.minimum(heights + 30.0, exposure.z_vis.min(axis=0)) - 1.0
    np.testing.assert_array_equal(exposure.ceiling, expected)
    np.testing.assert_array_equal(exposure.floor, heights + 2.0)
    np.testing.assert_array_equal(exposure.flyable, expected >= heights + 2.0)
    # In front of the wall everything is exposed, behind it the valley is flyable.
    assert not exposure.flyable[:, :2].any()
    assert exposure.flyable[:, 4:].all()


def test_without_outposts_the_ceiling_is_max_agl_minus_margin():
    terrain = make_terrain(np.arange(12.0).reshape(3, 4), 5.0, 7.0)
    exposure = compute_exposure(terrain, (), FlightSpec(clearance=3, max_agl=50, margin=2))
    np.testing.assert_array_equal(exposure.ceiling, terrain.heights + 48.0)
    assert exposure.flyable.all()


def test_nodata_nodes_are_never_flyable():
    heights = np.zeros((4, 4))
    heights[1, 1] = np.nan
    terrain = make_terrain(heights, 1.0, 1.0)
    exposure = compute_exposure(terrain, (), FlightSpec())
    assert not exposure.flyable[1, 1]
    assert exposure.flyable.sum() == 15


def test_an_outpost_beyond_range_sees_nothing():
    terrain = make_terrain(np.zeros((3, 30)), 10.0, 10.0)
    exposure = compute_exposure(terrain, (Outpost(x=0.0, y=0.0, mast=5.0, range=100.0),),
                                FlightSpec(clearance=1, max_agl=40, margin=1))
    x = np.arange(30) * 10.0
    beyond = np.hypot(x[None, :], (np.arange(3) * 10.0)[:, None]) > 100.0
    assert np.isinf(exposure.z_vis[0][beyond]).all()
    assert exposure.flyable[beyond].all()
    assert not exposure.flyable[~beyond].any()  # flat ground in range is in plain view
