"""``tcover export --simplify``: fewer flight vertices, every viewpoint kept, still hidden."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ROOT, instance_dict
from tcover.cli import main
from tcover.formats.instance import parse_instance, read_instance
from tcover.model.problem import build_problem
from tcover.planner.simplify import simplify_solution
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


# --------------------------------------------------------------------------------------------
# Fleet plans (docs/design.md §14): simplified sortie by sortie

#: The demo terrain's fleet for these tests: (940, 220) is flyable, in its largest component.
FLEET = {"speed": {"cruise": 12, "climb": 4, "descent": 3, "capture": 2}, "launch": [940, 220],
         "return": True, "endurance": 600, "sorties": 3}


def fleet_case(folder, camera: dict | None = None, **fleet):
    """``(instance path, instance, problem, solution path, solution)``: the demo terrain with
    two UAVs, :data:`FLEET` (keys replaced by ``fleet``; ``launch=None`` drops it) and the
    ``sensor.camera`` given, and a plan
    made by hand — UAV 1 flies two sorties, UAV 2 one, over the eight viewpoints nearest the
    launch point, stopped by the time limit — through ``make_solution``, so no solver is
    needed."""
    from tcover.formats.solution import write_solution
    from tcover.solve import make_solution
    from tcover.solver import SolverResult

    data = json.loads(DEMO.read_text())
    data["uavs"] = 2
    data["fleet"] = {k: v for k, v in {**FLEET, **fleet}.items() if v is not None}
    if camera is not None:
        data["sensor"]["camera"] = camera
    path = folder / "fleet.json"
    path.write_text(json.dumps(data))
    instance = read_instance(path)
    problem = build_problem(instance)
    cand = problem.candidates
    near = np.argsort(np.hypot(cand.xyz[:, 0] - 940, cand.xyz[:, 1] - 220), kind="stable")
    comp = cand.component[near[0]] if problem.start_nodes is None else \
        problem.graph.component_of(problem.start_nodes[0])
    c = [int(k) for k in near if cand.component[k] == comp][:8]
    # stopped before it saw everything, with sorties left: valid as incomplete (issue 20)
    result = SolverResult.of_sorties([[[c[0], c[2], c[4]], [c[1], c[3]]], [[c[5], c[6], c[7]]]],
                                     "time_limit")
    solution = make_solution(problem, result, solver="pdv", params={}, seed=0, runtime_s=0.0)
    solution_path = folder / "fleet.solution.json"
    write_solution(solution, solution_path, overwrite=True)
    return path, instance, problem, solution_path, solution


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    return fleet_case(tmp_path_factory.mktemp("fleet"))


def test_a_fleet_plan_is_simplified_within_each_sortie_and_restates_its_times(fleet):
    from tcover.model.fleet import sortie_time

    _, instance, problem, _, solution = fleet
    assert verify_solution(instance, solution, problem).valid
    simpler = simplify_solution(problem, solution)
    assert verify_solution(instance, simpler, problem).valid  # lengths, times, makespan too
    launch = problem.graph.xyz[problem.start_nodes[0]]
    ground = problem.terrain.height_at
    for old, new in zip(solution.uavs, simpler.uavs, strict=True):
        assert len(new.sorties) == len(old.sorties)
        for a, b in zip(old.sorties, new.sorties, strict=True):
            assert len(b.flight) < len(a.flight)
            assert np.array_equal(b.flight[0], launch) and np.array_equal(b.flight[-1], launch)
            assert np.array_equal(b.viewpoints, a.viewpoints)
            assert _contains_in_order(b.flight, a.viewpoints)
            assert b.length <= a.length + 1e-9
            assert b.flight_time_s <= a.flight_time_s + 1e-9
            assert b.flight_time_s == pytest.approx(sortie_time(
                b.flight, instance.fleet.speed, len(b.viewpoints),
                float(ground(*b.flight[0, :2])), float(ground(*b.flight[-1, :2]))))
        assert new.flight_time_s == pytest.approx(sum(s.flight_time_s for s in new.sorties))
    assert simpler.makespan_s == max(p.flight_time_s for p in simpler.uavs)
    assert simpler.makespan_s < solution.makespan_s
    assert simpler.coverage == solution.coverage


def test_flights_that_do_not_fit_are_simplified_with_wider_windows(fleet):
    _, instance, problem, _, solution = fleet
    narrow = simplify_solution(problem, solution, window=1)  # keeps every vertex
    widest = simplify_solution(problem, solution, window=None)
    counts = lambda s: [len(x.flight) for p in s.uavs for x in p.sorties]  # noqa: E731
    assert sum(counts(widest)) < sum(counts(narrow))
    fitted = simplify_solution(problem, solution, window=1,
                               fits=lambda flight, views, photos: len(flight) <= 2 + len(views))
    assert counts(fitted) == counts(widest)  # tried every window, the last is unbounded
    assert verify_solution(instance, fitted, problem).valid
    easy = simplify_solution(problem, solution, window=1, fits=lambda flight, views, photos: True)
    assert counts(easy) == counts(narrow)  # it fits at once: no wider window
