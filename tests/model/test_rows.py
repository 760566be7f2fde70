"""Bounded distance rows (issue 14): the same numbers, paths and plans as full rows.

:class:`~tcover.model.distances.DistanceOracle` answers ``site_row_within``, ``site_distances`` and
``nearest_sites`` from searches that stop early (bounded Dijkstra, A* towards a point); pdv
ranks its insertions on such rows and proves each pick against lower bounds.  Every value here
is compared with the full rows of an oracle in ``rows="full"`` mode *bit for bit* (``==`` on
floats, ``array_equal`` on paths), and every pdv plan with the full-rows plan on the same flight
graph to the last digit — its trace, lengths, polylines and statistics, timings aside — on
shipped instances and on generated terrains that are not in the repository, with and without
start positions and fleets, and whatever rows an earlier run left cached.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import instances
from conftest import ROOT, build, instance_dict
from tcover.formats.instance import read_instance
from tcover.formats.solution import format_solution
from tcover.model.distances import DistanceOracle
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

FAMILIES = ["hills", "valleys", "ridges", "flat", "undulations"]


def generated(family: str, seed: int, rows: int = 36, cols: int = 40, *, levels: int = 2,
              uavs: int = 2, **overrides) -> dict:
    """A generated terrain not in the repository, one or two outposts."""
    outposts = [{"x": 40 + 7 * seed, "y": 50, "mast": 5}]
    if seed % 2:
        outposts.append({"x": 10 * cols - 60, "y": 12 * rows - 80, "mast": 8})
    data = instance_dict(
        name=f"gen-{family}-{seed}",
        terrain={"generator": {"family": family, "seed": seed, "rows": rows, "cols": cols,
                               "relief": 60 + 10 * seed}, "cell_size": [10, 12]},
        outposts=outposts, uavs=uavs,
        flight={"clearance": 5, "max_agl": 80, "margin": 1, "levels": levels})
    data.update(overrides)
    return data


def oracle(problem, rows: str) -> DistanceOracle:
    """A fresh oracle (empty caches) on the problem's own flight graph."""
    fleet = problem.instance.fleet
    return DistanceOracle(problem.graph, problem.candidates.graph_node, rows=rows,
                          speeds=None if fleet is None else fleet.speed)


def reference_path(full: DistanceOracle, a: int, b: int) -> np.ndarray:
    """The path ``a → b`` along the full row's own shortest-path tree."""
    dist, pred = full.row(a)
    assert np.isfinite(dist[b])
    nodes = [b]
    while nodes[-1] != a:
        nodes.append(int(pred[nodes[-1]]))
    return np.array(nodes[::-1], dtype=np.int64)


# --------------------------------------------------------------------------------------------
# The oracle: values and paths, property-style on random terrains

_problems: dict = {}


def _problem(family: str, seed: int, levels: int, flat: bool):
    key = (family, seed, levels, flat)
    if key not in _problems:
        if flat:  # a constant ceiling and no outpost: exact ties everywhere
            data = instance_dict(terrain={"heights": np.full((24, 31), 5.0).tolist(),
                                          "cell_size": [10, 12]}, outposts=[], uavs=1,
                                 flight={"clearance": 5, "max_agl": 80, "margin": 1,
                                         "levels": levels})
        else:
            data = generated(family, seed, 28, 32, levels=levels)
        _problems[key] = build(data)
    return _problems[key]


@given(family=st.sampled_from(FAMILIES), seed=st.integers(0, 3), levels=st.integers(1, 2),
       flat=st.booleans(), pick=st.integers(0, 10**6), radius=st.floats(0, 400),
       k=st.integers(0, 15), targets=st.lists(st.integers(0, 10**6), min_size=1, max_size=8))
def test_bounded_values_and_paths_are_the_full_rows_bit_for_bit(family, seed, levels, flat,
                                                                 pick, radius, k, targets):
    problem = _problem(family, seed, levels, flat)
    sites = problem.candidates.graph_node
    full, bounded = oracle(problem, "full"), oracle(problem, "bounded")
    source = int(sites[pick % sites.size])
    ref = full.site_row(source)
    row, reach = bounded.site_row_within(source, radius)
    assert reach >= radius
    known = np.isfinite(row)
    assert np.array_equal(row[known], ref[known])  # exact where known, bit for bit
    assert not (np.isfinite(ref) & (ref <= reach) & ~known).any()  # all within reach known
    assert ((ref[~known] > reach) | np.isinf(ref[~known])).all()  # farther, or unreachable
    if np.isinf(reach):
        assert np.array_equal(row, ref)
    wider, wider_reach = bounded.site_row_within(source, 2 * radius + 1)
    assert wider_reach >= 2 * radius + 1
    assert np.array_equal(wider[np.isfinite(wider)], ref[np.isfinite(wider)])
    # A* point searches: the full row's values, and they join the bounded row.
    idx = np.array([t % sites.size for t in targets])
    assert np.array_equal(bounded.site_distances(source, idx), ref[idx])
    after, _ = bounded.site_row_within(source, 0.0)
    assert np.array_equal(after[idx], ref[idx])
    # The k nearest sites: the full row's order (ties to the lower index) and values.
    near, dist = bounded.nearest_sites(source, k)
    same = np.flatnonzero(np.isfinite(ref))
    expect = same[np.lexsort((same, ref[same]))][:k]
    assert np.array_equal(near, expect) and np.array_equal(dist, ref[expect])
    # Paths from the kept bounded trees and from the polylines' own searches: the full row's.
    fresh = oracle(problem, "bounded")
    for t in idx:
        b = int(sites[t])
        if b == source or not np.isfinite(ref[t]):
            continue
        expect_path = reference_path(full, source, b)
        assert np.array_equal(bounded.path(source, b), expect_path)
        assert np.array_equal(fresh.path(source, b), expect_path)
        assert np.array_equal(bounded.polyline(source, b), full.polyline(source, b))


def test_a_full_mode_oracle_answers_every_bounded_call_with_the_full_row(hills_problem):
    full = oracle(hills_problem, "full")
    source = int(hills_problem.candidates.graph_node[3])
    row, reach = full.site_row_within(source, 1.0)
    assert np.isinf(reach) and np.array_equal(row, full.site_row(source))
    assert full.bounded_runs == 0 and full.astar_runs == 0
    with pytest.raises(ValueError, match="rows must be"):
        DistanceOracle(hills_problem.graph, hills_problem.candidates.graph_node, rows="half")


def test_a_search_that_reaches_its_whole_component_is_kept_as_the_full_row(hills_problem):
    bounded = oracle(hills_problem, "bounded")
    source = int(hills_problem.candidates.graph_node[0])
    row, reach = bounded.site_row_within(source, 1e9)
    assert np.isinf(reach) and bounded.has_site_row(source)
    assert np.array_equal(row, oracle(hills_problem, "full").site_row(source))


# --------------------------------------------------------------------------------------------
# pdv: the same plan to the last digit


def _plan(solution) -> str:
    data = json.loads(format_solution(solution))
    data["runtime_s"] = 0
    data["statistics"] = {k: v for k, v in data["statistics"].items() if "seconds" not in k}
    return json.dumps(data, sort_keys=True)


def _compare(problem, uavs=None, params=None, warm=None) -> dict:
    """Solve with full rows, then with bounded rows from a cold cache (and, with ``warm``,
    again on an oracle whose caches ``warm(oracle)`` filled first): the same plans, the same
    verified lengths.  Returns the bounded oracle's counters."""
    params = params or {}
    problem.distances = oracle(problem, "full")
    reference = solve(problem, "pdv", uavs=uavs, params=params, seed=0)
    full_report = verify_solution(problem.instance, reference, problem)
    problem.distances = cold = oracle(problem, "bounded")
    plan = solve(problem, "pdv", uavs=uavs, params=params, seed=0)
    assert _plan(plan) == _plan(reference)
    report = verify_solution(problem.instance, plan, problem)
    assert report.valid == full_report.valid
    assert report.flown_lengths == full_report.flown_lengths
    if warm is not None:
        problem.distances = warmed = oracle(problem, "bounded")
        warm(warmed)
        again = solve(problem, "pdv", uavs=uavs, params=params, seed=0)
        assert _plan(again) == _plan(reference)
    return {"bounded_runs": cold.bounded_runs, "astar_runs": cold.astar_runs,
            "full_rows": len(cold._site_rows)}


def _warm_at_random(seed: int):
    """Fill an oracle's caches with whatever a random earlier run might have left: full rows,
    bounded rows of random reaches, A* distances."""

    def warm(o: DistanceOracle) -> None:
        rng = np.random.default_rng(seed)
        sites = o.sites
        for node in rng.choice(sites, min(sites.size, 6), replace=False):
            o.site_row(int(node))
        for node in rng.choice(sites, min(sites.size, 12), replace=False):
            o.site_row_within(int(node), float(rng.uniform(0, 300)))
            o.site_distances(int(node), rng.choice(sites.size, 4))

    return warm


SHIPPED = ["demo", "small-hills", "cones", "two-shadows", "with-starts",
           "small-21-cones-starts"]


@pytest.mark.parametrize("name", SHIPPED)
def test_pdv_plans_the_same_on_bounded_rows_on_shipped_instances(name):
    _compare(build(instances.NAMED[name]()), warm=_warm_at_random(1))


@pytest.mark.parametrize("path", ["small/small-03-ridges.json", "small/small-06-mixed.json",
                                  "suite45/s45-01-hills-r80.json"])
def test_pdv_plans_the_same_on_bounded_rows_on_suite_instances(path):
    problem = build_problem(read_instance(ROOT / "instances" / path))
    _compare(problem)
    _compare(problem, uavs=4)


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("seed", [0, 1])
def test_pdv_plans_the_same_on_bounded_rows_on_generated_terrains(family, seed):
    """Larger than the shipped small instances, so that rows are really cut short and picks
    must be proven by widening rows and by point searches."""
    candidates = {"stride": 2} if seed else {"max": 300}
    problem = build(generated(family, seed, 56, 60, levels=1 + seed, candidates=candidates))
    counts = _compare(problem, warm=_warm_at_random(seed))
    assert counts["bounded_runs"] > 0  # the bounded path ran, not the full rows
    for uavs, params in [(1, {"alpha": 0.5}), (3, {"alpha": 1.0}),
                         (4, {"alpha": 0.2, "beta": 0.6})]:
        _compare(problem, uavs=uavs, params=params)


@pytest.mark.parametrize("family", ["hills", "undulations"])
def test_pdv_plans_the_same_on_bounded_rows_with_cones_and_start_positions(family):
    cones = {"range": 250, "cones": {"theta0_deg": 35, "theta_max_deg": 75}}
    problem = build(generated(family, 2, 32, 36, sensor=cones))
    _compare(problem, warm=_warm_at_random(2))
    data = generated(family, 3, 48, 50, uavs=3)
    xyz = build(data).candidates.xyz  # start positions on flyable nodes, spread out
    data["starts"] = [xyz[k, :2].tolist() for k in (0, len(xyz) // 2, len(xyz) - 1)]
    problem = build(data)
    assert problem.start_nodes is not None
    _compare(problem, warm=_warm_at_random(3))


@pytest.mark.parametrize("fleet", [
    {},  # the paper's plan (no limits)
    {"launch": "site", "return": True, "endurance": 900, "sorties": 3},
    {"return": False, "max_length": 900, "sorties": 2},
    {"launch": "site", "return": True, "objective": "makespan"},
])
def test_pdv_plans_the_same_on_bounded_rows_with_fleets(fleet):
    data = generated("hills", 4, 40, 44, candidates={"max": 120})
    fleet = dict(fleet)
    if fleet.get("launch") == "site":  # a flyable node in the middle of the candidates
        xyz = build(data).candidates.xyz
        fleet["launch"] = xyz[len(xyz) // 2, :2].tolist()
    data["fleet"] = fleet
    problem = build(data)
    _compare(problem, warm=_warm_at_random(4))


# (jacksboro itself is left out: its multirotor variant flies the same DEM, in 35 s, not 80)
@pytest.mark.slow
@pytest.mark.parametrize("name", ["topobathy", "rmnp", "jacksboro-multirotor"])
def test_pdv_plans_the_same_on_bounded_rows_on_the_real_dems(name):
    problem = build_problem(read_instance(Path(ROOT / "instances" / "real" / f"{name}.json")))
    _compare(problem)


@settings(max_examples=40)
@given(family=st.sampled_from(FAMILIES), seed=st.integers(0, 10**4), rows=st.integers(20, 44),
       uavs=st.integers(1, 4), alpha=st.sampled_from([0.0, 0.3, 0.7, 1.0]),
       beta=st.sampled_from([0.0, 0.22, 0.8]), levels=st.integers(1, 2))
def test_pdv_plans_the_same_on_bounded_rows_on_random_terrains(family, seed, rows, uavs, alpha,
                                                               beta, levels):
    # (a stride, not ``candidates.max``: a small max with many components loops for ever in
    # select_candidates, a bug of its own)
    problem = build(generated(family, seed % 7, rows, rows + 3, levels=levels, uavs=uavs,
                              candidates={"stride": 1 + seed % 3}))
    _compare(problem, params={"alpha": alpha, "beta": beta}, warm=_warm_at_random(seed))


def test_a_graph_with_edges_shorter_than_straight_gets_full_rows_not_astar(hills_problem):
    """A* is exact only with edges no shorter than their straight segments (the flight graph's
    are exactly their lengths); on any other graph the point searches fall back to full rows."""
    import dataclasses

    graph = hills_problem.graph
    adjacency = graph.adjacency.copy()
    adjacency.data = adjacency.data * np.where(np.arange(adjacency.nnz) % 3 == 0, 0.5, 1.0)
    shrunk = dataclasses.replace(graph, adjacency=adjacency)
    sites = hills_problem.candidates.graph_node
    bounded = DistanceOracle(shrunk, sites)
    full = DistanceOracle(shrunk, sites, rows="full")
    source = int(sites[0])
    targets = np.arange(0, sites.size, 3)
    assert np.array_equal(bounded.site_distances(source, targets), full.site_row(source)[targets])
    assert bounded.astar_runs == 0
