"""The memory estimate: checked before anything large is allocated, it counts what grows --
grid nodes, outposts, candidates and the flight graph's altitude levels."""

from __future__ import annotations

import json
import tracemalloc

import pytest

from conftest import instance_dict
from tcover.distances import ROW_CACHE_BYTES
from tcover.errors import InputError
from tcover.instance import parse_instance
from tcover.problem import (
    BYTES_PER_NODE_LEVEL,
    build_problem,
    check_memory,
    estimate_build_bytes,
)


def _instance(levels: int, **over):
    over.setdefault("candidates", {"stride": 50})  # so that the graph, not visibility, dominates
    return parse_instance(json.dumps(instance_dict(flight={"levels": levels}, **over)))


def test_every_flight_level_adds_a_copy_of_the_graph_to_the_estimate():
    shape = (300, 400)
    one, two, sixteen = (estimate_build_bytes(shape, _instance(n)) for n in (1, 2, 16))
    assert two - one == 300 * 400 * BYTES_PER_NODE_LEVEL
    assert sixteen - one == 15 * (two - one)


def test_a_grid_that_fits_with_one_level_is_refused_with_sixteen():
    shape = (1000, 1000)
    available = 2 * estimate_build_bytes(shape, _instance(1))
    check_memory(shape, _instance(1), available=available)
    with pytest.raises(InputError, match=r"^terrain: a 1000×1000 grid needs about .* fewer "
                       r"flight\.levels\)$"):
        check_memory(shape, _instance(16), available=available)


@pytest.mark.parametrize("levels", [1, 3])
def test_the_estimate_bounds_what_a_build_allocates(levels):
    """On open flat terrain every node is flyable: the flight graph at its largest."""
    instance = _instance(levels, outposts=[], candidates={}, terrain={
        "generator": {"family": "flat", "seed": 1, "rows": 48, "cols": 48}, "cell_size": 10})
    build_problem(instance)  # compile and warm caches outside the measurement
    tracemalloc.start()
    try:
        build_problem(instance)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # the distance rows are cached later, on demand
    assert peak < estimate_build_bytes((48, 48), instance) - ROW_CACHE_BYTES
