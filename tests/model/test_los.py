"""The line-of-sight kernels agree with the plain reference rule on every pair."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from conftest import height_grids
from tcover.model.los import (
    LOS_EPS,
    crossings_reference,
    required_height,
    required_height_reference,
    segment_blocked,
    segment_blocked_reference,
    segments_blocked,
    segments_blocked_reference_batch,
)

terrains = height_grids


def _point(draw, hl, x0, y0, dx, dy, z_lo=-5.0, z_hi=40.0):
    ny, nx = hl.shape
    x = draw(st.floats(x0, x0 + (nx - 1) * dx))
    y = draw(st.floats(y0, y0 + (ny - 1) * dy))
    return x, y, draw(st.floats(z_lo, z_hi))


@given(data=st.data(), grid=terrains())
def test_segment_blocked_matches_reference_on_random_segments(data, grid):
    hl, x0, y0, dx, dy = grid
    for _ in range(20):
        a = _point(data.draw, hl, x0, y0, dx, dy)
        b = _point(data.draw, hl, x0, y0, dx, dy)
        fast = segment_blocked(hl, x0, y0, dx, dy, *a, *b, LOS_EPS)
        assert fast == segment_blocked_reference(hl, x0, y0, dx, dy, a, b)


@given(grid=terrains(), lift=st.floats(0.0, 15.0))
def test_segment_blocked_matches_reference_on_every_node_pair(grid, lift):
    """All node-to-node sight lines, viewers lifted above the ground as viewpoints are."""
    hl, x0, y0, dx, dy = grid
    ny, nx = hl.shape
    i, j = np.divmod(np.arange(ny * nx), nx)
    nodes = np.column_stack([x0 + j * dx, y0 + i * dy, hl.ravel()])
    viewers = nodes + [0.0, 0.0, lift]
    a = np.repeat(viewers, len(nodes), axis=0)
    b = np.tile(nodes, (len(nodes), 1))
    fast = segments_blocked(hl, x0, y0, dx, dy, a, b, LOS_EPS)
    slow = [segment_blocked_reference(hl, x0, y0, dx, dy, p, q) for p, q in zip(a, b, strict=True)]
    assert fast.tolist() == slow


@given(data=st.data(), grid=terrains())
def test_required_height_matches_reference(data, grid):
    hl, x0, y0, dx, dy = grid
    for _ in range(20):
        eye = _point(data.draw, hl, x0, y0, dx, dy, 0.0, 40.0)
        qx, qy, _ = _point(data.draw, hl, x0, y0, dx, dy)
        fast = required_height(hl, x0, y0, dx, dy, *eye, qx, qy, LOS_EPS)
        slow = required_height_reference(hl, x0, y0, dx, dy, eye, qx, qy)
        assert fast == slow or (math.isinf(fast) and math.isinf(slow))


@given(data=st.data(), grid=terrains())
def test_required_height_is_the_blocking_threshold(data, grid):
    """Below the required height the sight line is blocked, above it it is not."""
    hl, x0, y0, dx, dy = grid
    eye = _point(data.draw, hl, x0, y0, dx, dy, 0.0, 40.0)
    qx, qy, _ = _point(data.draw, hl, x0, y0, dx, dy)
    need = required_height_reference(hl, x0, y0, dx, dy, eye, qx, qy)
    if math.isinf(need):
        assert not segment_blocked_reference(hl, x0, y0, dx, dy, eye, (qx, qy, -1e3))
        return
    assert segment_blocked_reference(hl, x0, y0, dx, dy, eye, (qx, qy, need - 0.01))
    assert not segment_blocked_reference(hl, x0, y0, dx, dy, eye, (qx, qy, need + 0.01))


def test_a_ridge_between_blocks_and_clearing_it_does_not():
    # Three columns; the middle one is a 10 m wall.
    hl = np.array([[0.0, 10.0, 0.0], [0.0, 10.0, 0.0]])
    assert segment_blocked_reference(hl, 0, 0, 1, 1, (0, 0.5, 5), (2, 0.5, 5))
    assert segment_blocked(hl, 0, 0, 1, 1, 0, 0.5, 5, 2, 0.5, 5, LOS_EPS)
    assert not segment_blocked_reference(hl, 0, 0, 1, 1, (0, 0.5, 10.5), (2, 0.5, 10.5))
    # Touching the wall's top exactly does not block (terrain must be strictly above).
    assert not segment_blocked_reference(hl, 0, 0, 1, 1, (0, 0.5, 10), (2, 0.5, 10))


def test_grid_lines_through_the_end_points_never_block():
    hl = np.array([[50.0, 0.0], [0.0, 0.0]])
    # From node (0, 0) itself at its own 50 m height: its own lines are left out.
    assert crossings_reference(hl, 0, 0, 1, 1, 0, 0, 1, 1) == []
    assert not segment_blocked(hl, 0, 0, 1, 1, 0, 0, 50, 1, 1, 0, LOS_EPS)


@given(data=st.data(), grid=terrains())
def test_batch_reference_matches_the_scalar_reference(data, grid):
    hl, x0, y0, dx, dy = grid
    a = np.array([_point(data.draw, hl, x0, y0, dx, dy) for _ in range(25)])
    b = np.array([_point(data.draw, hl, x0, y0, dx, dy) for _ in range(25)])
    b[:3, 0] = a[:3, 0]  # segments along a grid direction, and a vertical one
    b[2:5, 1] = a[2:5, 1]
    batch = segments_blocked_reference_batch(hl, x0, y0, dx, dy, a, b, max_elements=40)
    assert batch.tolist() == [segment_blocked_reference(hl, x0, y0, dx, dy, p, q)
                              for p, q in zip(a, b, strict=True)]
