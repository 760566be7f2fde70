"""``tcover export --simplify``: fewer flight vertices, every viewpoint kept, still hidden."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ROOT, instance_dict
from tcover.cli import main
from tcover.instance import parse_instance, read_instance
from tcover.problem import build_problem
from tcover.simplify import simplify_solution
from tcover.solve import solve
from tcover.verify import verify_solution

DEMO = ROOT / "instances" / "demo.json"


def _contains_in_order(flight: np.ndarray, viewpoints: np.ndarray) -> bool:
    start = 0
    for v in viewpoints:
        hits = np.flatnonzero(np.abs(flight[start:] - v).max(axis=1) < 1e-9)
        if not len(hits):
            return False
        start += int(hits[0])
    return True


def test_demo_flights_get_fewer_vertices_keep_viewpoints_and_verify():
    instance = read_instance(DEMO)
    problem = build_problem(instance)
    solution = solve(problem, "pdv", seed=0)
    simpler = simplify_solution(problem, solution)
    assert verify_solution(instance, simpler, problem).valid
    before = sum(len(p.flight) for p in solution.uavs)
    after = sum(len(p.flight) for p in simpler.uavs)
    assert after < 0.7 * before
    for old, new in zip(solution.uavs, simpler.uavs, strict=True):
        assert _contains_in_order(new.flight, old.viewpoints)
        assert new.length <= old.length + 1e-9
        assert np.array_equal(new.flight[0], old.flight[0])
        assert np.array_equal(new.flight[-1], old.flight[-1])
    assert simpler.lower_bound is None and simpler.coverage == solution.coverage


def test_open_flat_ground_flies_straight_between_viewpoints():
    data = instance_dict(name="open", terrain={"heights": np.zeros((12, 30)).tolist(),
                                               "cell_size": 10},
                         outposts=[], uavs=1, sensor={"range": 60},
                         flight={"clearance": 5, "max_agl": 40, "margin": 1, "levels": 1},
                         candidates={"stride": 5})
    instance = parse_instance(json.dumps(data))
    problem = build_problem(instance)
    solution = solve(problem, "pdv", seed=0)
    simpler = simplify_solution(problem, solution)
    (plan,) = simpler.uavs
    assert len(plan.flight) == len(plan.viewpoints)  # every vertex is a viewpoint
    assert verify_solution(instance, simpler, problem).valid


def test_export_with_simplify_writes_fewer_waypoints(tmp_path, capsys):
    pytest.importorskip("rasterio")
    solution = tmp_path / "demo.solution.json"
    assert main(["solve", str(DEMO), "--solver", "pdv", "-o", str(solution), "--quiet"]) == 0
    full, short = tmp_path / "full", tmp_path / "short"
    origin = ["--origin", "8.5,47.4"]
    assert main(["export", str(DEMO), str(solution), "--format", "waypoints", "-o", str(full),
                 *origin]) == 0
    assert main(["export", str(DEMO), str(solution), "--format", "waypoints", "-o", str(short),
                 "--simplify", *origin]) == 0
    assert "flight vertices" in capsys.readouterr().out
    lines = lambda folder: len((folder / "uav1.waypoints").read_text().splitlines())  # noqa: E731
    assert lines(short) < lines(full)
