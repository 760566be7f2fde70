"""The memory estimate: checked before anything large is allocated, it bounds the peak of every
build stage -- terrain, exposure, the flight graph (its edge test in chunks), candidates,
visibility rows and coverage -- and the chunked flight graph is the graph of one chunk."""

from __future__ import annotations

import json
import tracemalloc

import numpy as np
import pytest
from scipy import sparse
from scipy.sparse import csgraph

from conftest import instance_dict
from tcover.errors import InputError
from tcover.formats.instance import parse_instance
from tcover.model import flight
from tcover.model.distances import ROW_CACHE_BYTES
from tcover.model.exposure import compute_exposure
from tcover.model.flight import _components, _symmetric_csr, build_flight_graph
from tcover.model.problem import (
    FIXED_BYTES,
    SLACK,
    build_memory,
    build_problem,
    check_memory,
    estimate_build_bytes,
)
from tcover.model.terrain import load_terrain


def _instance(levels: int, **over):
    over.setdefault("candidates", {"stride": 50})  # so that the graph, not visibility, dominates
    return parse_instance(json.dumps(instance_dict(flight={"levels": levels}, **over)))


def test_every_flight_level_adds_the_same_bytes_to_the_flight_graph_s_peak():
    shape = (300, 400)
    two, three, four, sixteen = (build_memory(shape, _instance(n))["flight_graph"]
                                 for n in (2, 3, 4, 16))
    # positions, CSR rows and eight edges (24 bytes each, 16 more while the CSR is filled)
    # a node per level, and a vertical move
    assert three - two >= 300 * 400 * 9 * 40
    assert four - three == three - two and sixteen - two == 14 * (three - two)
    estimates = [estimate_build_bytes(shape, _instance(n)) for n in (1, 2, 3, 16)]
    assert estimates == sorted(estimates) and estimates[-1] > 2 * estimates[0]


def test_a_grid_that_fits_with_one_level_is_refused_with_sixteen():
    shape = (1000, 1000)
    available = 2 * estimate_build_bytes(shape, _instance(1))
    check_memory(shape, _instance(1), available=available)
    with pytest.raises(InputError, match=r"^terrain: a 1000×1000 grid needs about .* fewer "
                       r"flight\.levels\)$"):
        check_memory(shape, _instance(16), available=available)


def test_the_issue_s_2000_squared_build_fits_in_8_gb():
    """2000×2000, three outposts, two levels, 1,000 candidates: even with every node flyable
    the estimate stays below the 80% of 8 GB that check_memory allows."""
    instance = parse_instance(json.dumps(instance_dict(
        candidates={"max": 1000}, outposts=[{"x": 10, "y": 10, "mast": 5}] * 3,
        flight={"levels": 2})))
    check_memory((2000, 2000), instance, available=8 * 10**9)
    assert estimate_build_bytes((2000, 2000), instance) < 0.8 * 8 * 10**9


def test_the_worst_case_is_every_node_a_flyable_target():
    instance = _instance(2, candidates={"max": 500})
    shape = (800, 600)
    assert estimate_build_bytes(shape, instance) == estimate_build_bytes(
        shape, instance, targets=480_000, flyable=480_000)
    assert estimate_build_bytes(shape, instance, flyable=100_000) < estimate_build_bytes(
        shape, instance)
    stages = build_memory(shape, instance)
    assert list(stages) == ["terrain", "exposure", "flight_graph", "candidates", "visibility",
                            "coverage"]


def _traced_stage_peaks(instance):
    """tracemalloc's peak during each build stage, and the problem."""
    build_problem(instance)  # compile and warm caches outside the measurement
    peaks, current = {}, [None]

    def progress(name):
        if current[0] is not None:
            peaks[current[0]] = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        current[0] = name

    tracemalloc.start()
    try:
        problem = build_problem(instance, progress=progress)
        progress(None)
    finally:
        tracemalloc.stop()
    return peaks, problem


FLAT = {"generator": {"family": "flat", "seed": 1, "rows": 72, "cols": 72}, "cell_size": 10}
HILLS = {"generator": {"family": "hills", "seed": 1, "rows": 96, "cols": 96, "relief": 60},
         "cell_size": [10, 12]}


@pytest.mark.parametrize("case", [
    # open flat terrain, every node flyable and a candidate: the graph and the rows at their
    # largest
    {"levels": 1, "outposts": [], "candidates": {}, "terrain": FLAT},
    {"levels": 3, "outposts": [], "candidates": {"max": 200}, "terrain": FLAT},
    # outposts, a range and cones
    {"levels": 2, "outposts": [{"x": 100, "y": 100, "mast": 5}, {"x": 800, "y": 500,
                                                                  "mast": 5, "range": 600}],
     "candidates": {"max": 300}, "terrain": HILLS, "sensor": {"range": 300, "cones": {}}},
    # every error stated (docs/design.md §18): eyes on a polygon, UAV offsets, corridor grids
    {"levels": 2, "outposts": [{"x": 100, "y": 100, "mast": 5, "position_error": 12,
                                "mast_error": 1}], "candidates": {"max": 300},
     "terrain": dict(HILLS, vertical_error=1),
     "navigation_error": {"horizontal": 2, "vertical": 1}},
])
def test_the_estimate_bounds_every_stage_a_build_allocates(case):
    case = dict(case)
    levels = case.pop("levels")
    navigation = case.pop("navigation_error", {})
    instance = parse_instance(json.dumps(instance_dict(
        flight={"clearance": 5, "max_agl": 80, "margin": 1, "levels": levels,
                "navigation_error": navigation}, **case)))
    peaks, problem = _traced_stage_peaks(instance)
    shape = problem.terrain.shape
    model = build_memory(shape, instance, targets=problem.visibility.n_targets,
                         flyable=problem.graph.n_flyable)
    assert set(peaks) == set(model)
    for stage, peak in peaks.items():  # each stage's formula holds its arrays (numpy's, traced)
        assert peak <= 1.05 * model[stage], stage
    # not absurdly high: the largest stage within 1.3× of what it holds (with errors, whose
    # graphs reject more edges than the worst case counts, the stage they change)
    stage = "exposure" if navigation else max(model, key=model.get)
    assert model[stage] <= 1.3 * (peaks[stage] if navigation else max(peaks.values()))
    # and the estimate (the worst case: every node flyable) bounds the whole build
    assert max(peaks.values()) < estimate_build_bytes(shape, instance) - ROW_CACHE_BYTES


def test_slack_and_fixed_allowance_are_what_the_docstrings_say():
    assert 1.0 < SLACK <= 1.5 and FIXED_BYTES <= 128 * 2**20


def _graph(levels=2, family="ridges", reach=None):
    instance = parse_instance(json.dumps(instance_dict(
        terrain={"generator": {"family": family, "seed": 5, "rows": 40, "cols": 33,
                               "relief": 50}, "cell_size": [9, 11]},
        outposts=[{"x": 30, "y": 40, "mast": 4}, {"x": 250, "y": 300, "mast": 3,
                                                  "range": reach or 200}],
        flight={"clearance": 3, "max_agl": 60, "margin": 0.5, "levels": levels})))
    terrain = load_terrain(instance.terrain)
    return terrain, compute_exposure(terrain, instance.outposts, instance.flight), \
        instance.flight


def _same_graph(a, b):
    return (np.array_equal(a.adjacency.indptr, b.adjacency.indptr)
            and np.array_equal(a.adjacency.indices, b.adjacency.indices)
            and a.adjacency.indices.dtype == b.adjacency.indices.dtype
            and np.array_equal(a.adjacency.data.view(np.uint64), b.adjacency.data.view(np.uint64))
            and np.array_equal(a.component, b.component) and a.n_components == b.n_components
            and a.edges_tested == b.edges_tested and np.array_equal(a.xyz, b.xyz))


@pytest.mark.parametrize("levels", [1, 2, 3])
def test_the_edge_test_in_chunks_gives_the_graph_of_one_chunk(levels):
    terrain, exposure, flight = _graph(levels)
    whole = build_flight_graph(terrain, exposure, flight, chunk=10**9)
    assert whole.n_edges > 1000 and whole.n_components > 1
    for chunk in (97, 5000):
        assert _same_graph(build_flight_graph(terrain, exposure, flight, chunk=chunk), whole)


@pytest.mark.parametrize("small_graph", [0, flight.SMALL_GRAPH])
def test_the_csr_build_is_scipy_s_and_its_components_are_scipy_s(small_graph, monkeypatch):
    """The in-place CSR is what ``coo_matrix(...).tocsr()`` gives (sorted columns, the same
    index type, the same lengths), and the components are labelled as scipy labels them --
    the in-place kernels (``SMALL_GRAPH = 0``) as the small graph's path does."""
    monkeypatch.setattr(flight, "SMALL_GRAPH", small_graph)
    rng = np.random.default_rng(1)
    size = 500
    pairs = np.unique(np.sort(rng.integers(0, size, (400, 2)), axis=1), axis=0)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    rng.shuffle(pairs)
    tail, head = pairs[:, 0].astype(np.int32), pairs[:, 1].astype(np.int32)
    length = rng.uniform(1, 30, tail.size)
    ours = _symmetric_csr(size, tail, head, length)
    theirs = sparse.coo_matrix((np.concatenate([length, length]),
                                (np.concatenate([tail, head]), np.concatenate([head, tail]))),
                               shape=(size, size)).tocsr()
    assert ours.indptr.dtype == theirs.indptr.dtype and ours.indices.dtype == theirs.indices.dtype
    assert np.array_equal(ours.indptr, theirs.indptr)
    assert np.array_equal(ours.indices, theirs.indices)
    assert np.array_equal(ours.data, theirs.data)
    count, label = _components(ours.indptr, ours.indices, size)
    expected_count, expected = csgraph.connected_components(theirs, directed=False)
    assert count == expected_count > 10
    assert np.array_equal(label, expected)
