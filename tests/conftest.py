"""Shared fixtures: named instances and small terrains, and a deterministic hypothesis profile."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from tcover.formats.instance import parse_instance
from tcover.model.problem import build_problem
from tcover.model.terrain import Terrain, fill_nodata

# Same input, same output: hypothesis draws the same examples on every run.
settings.register_profile("tcover", derandomize=True, deadline=None, max_examples=60,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("tcover")

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"


def make_terrain(heights, dx=1.0, dy=1.0, x0=0.0, y0=0.0, valid=None) -> Terrain:
    """A :class:`Terrain` straight from an array (rows south first)."""
    heights = np.array(heights, dtype=float)
    valid = np.isfinite(heights) if valid is None else np.asarray(valid, bool)
    heights = np.where(valid, heights, np.nan)
    return Terrain(heights=heights, valid=valid, los_heights=fill_nodata(heights, valid),
                   dx=float(dx), dy=float(dy), x0=float(x0), y0=float(y0))


@st.composite
def height_grids(draw, max_height=20.0, max_cell=3.0, max_offset=50.0):
    """``(heights, x0, y0, dx, dy)``: a random small height field (3–9 nodes a side) with
    distinct cell sizes ``dx != dy`` and an offset origin."""
    ny = draw(st.integers(3, 9))
    nx = draw(st.integers(3, 9))
    values = draw(st.lists(st.floats(0, max_height, allow_nan=False), min_size=ny * nx,
                           max_size=ny * nx))
    dx = draw(st.floats(0.5, max_cell))
    dy = draw(st.floats(0.5, max_cell).filter(lambda v: abs(v - dx) > 1e-3))
    x0 = draw(st.floats(-max_offset, max_offset))
    y0 = draw(st.floats(-max_offset, max_offset))
    return np.array(values).reshape(ny, nx), x0, y0, dx, dy


def instance_dict(**overrides) -> dict:
    """A small valid instance as a dict; keyword arguments replace top-level keys."""
    base = {
        "format": "tcover-instance/1",
        "name": "small",
        "terrain": {"generator": {"family": "hills", "seed": 1, "rows": 16, "cols": 20,
                                  "relief": 60}, "cell_size": [10, 12]},
        "outposts": [{"x": 20, "y": 30, "mast": 5}],
        "uavs": 2,
        "flight": {"clearance": 5, "max_agl": 80, "margin": 1},
    }
    base.update(overrides)
    return base


def build(inst: dict, **kwargs):
    """Parse and build an instance dict."""
    return build_problem(parse_instance(json.dumps(inst)), **kwargs)


@pytest.fixture(scope="session")
def demo_problem():
    """The shipped demo instance, built."""
    from tcover.formats.instance import read_instance

    return build_problem(read_instance(ROOT / "instances" / "demo.json"))


@pytest.fixture(scope="session")
def hills_problem():
    """A 16×20 hills terrain with non-square cells and one outpost."""
    return build(instance_dict())


@pytest.fixture(scope="session")
def cone_problem():
    """A 14×14 undulating terrain with viewing cones and a sensor range."""
    return build(instance_dict(
        terrain={"generator": {"family": "undulations", "seed": 4, "rows": 14, "cols": 14,
                               "relief": 40}, "cell_size": [8, 6]},
        outposts=[{"x": 10, "y": 10, "mast": 3}],
        sensor={"range": 120, "cones": {"theta0_deg": 35, "theta_max_deg": 75}}))
