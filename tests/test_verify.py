"""The verifier catches what it must, names it, and exits 1; bad files exit 2."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import instances
from conftest import ROOT, build
from tcover.cli import main
from tcover.errors import InputError
from tcover.instance import parse_instance
from tcover.solution import UAVPlan, write_solution
from tcover.solve import solve
from tcover.verify import verify_solution


@pytest.fixture(scope="module")
def demo(demo_problem):
    """The shipped demo as read from its file (so its digest matches), and its pdv plan."""
    return demo_problem, solve(demo_problem, "pdv")


def _replace_plan(solution, u, **changes):
    plans = list(solution.uavs)
    plans[u] = dataclasses.replace(plans[u], **changes)
    return dataclasses.replace(solution, uavs=tuple(plans))


def _kinds(report):
    return {v.kind for v in report.violations}


def test_the_untouched_solution_is_valid(demo):
    problem, solution = demo
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid and report.samples > 100


def test_a_viewpoint_moved_into_an_outposts_view_is_caught(demo):
    problem, solution = demo
    t, ex = problem.terrain, problem.exposure
    # The valid node nearest the first outpost whose ground it sees: in plain view.
    visible = t.valid & (ex.z_vis[0] <= t.heights + 1e-9)
    i, j = np.argwhere(visible)[np.argmin(np.hypot(*(np.argwhere(visible) * [t.dy, t.dx]
                                                      - ex.eyes[0][1::-1]).T))]
    spot = np.array([t.x0 + j * t.dx, t.y0 + i * t.dy, t.heights[i, j] + 20.0])
    plan = solution.uavs[0]
    k = int(np.flatnonzero((plan.flight == plan.viewpoints[0]).all(axis=1))[0])
    flight = plan.flight.copy()
    flight[k] = spot
    viewpoints = plan.viewpoints.copy()
    viewpoints[0] = spot
    moved = _replace_plan(solution, 0, viewpoints=viewpoints, flight=flight)
    report = verify_solution(problem.instance, moved, problem)
    seen = [v for v in report.violations if v.kind == "seen"]
    assert seen and all(v.uav == 0 for v in seen)
    assert any("seen by outpost 1" in v.message for v in seen)
    assert any(v.segment in (k - 1, k) for v in seen)


def test_a_cut_flight_that_skips_a_viewpoint_is_caught(demo):
    problem, solution = demo
    u = int(np.argmax([len(p.viewpoints) for p in solution.uavs]))
    plan = solution.uavs[u]
    k = int(np.flatnonzero((plan.flight == plan.viewpoints[3]).all(axis=1))[0])
    cut = _replace_plan(solution, u, flight=np.delete(plan.flight, [k], axis=0))
    report = verify_solution(problem.instance, cut, problem)
    messages = [v.message for v in report.violations if v.kind == "viewpoint"]
    assert messages == [f"UAV {u + 1}: viewpoint 4 {_point(plan.viewpoints[3])} is not on its "
                        "flight (after the previous viewpoint)"]
    assert "length" in _kinds(report)  # the stated length no longer matches the flight


def _point(p):
    return "(" + ", ".join(f"{c:.1f}" for c in p) + ")"


def test_a_flight_jumping_between_isolated_regions_is_seen():
    """Paper Fig. 2: crossing the exposed middle in a straight line is caught."""
    data = instances.two_shadows(uavs=2)
    problem = build(data)
    solution = solve(problem, "pdv")
    a, b = solution.uavs
    joined = UAVPlan(viewpoints=np.concatenate([a.viewpoints, b.viewpoints]),
                     flight=np.concatenate([a.flight, b.flight]), length=a.length + b.length)
    jumped = dataclasses.replace(solution, uavs=(joined, dataclasses.replace(b, flight=b.flight[:1],
                                                                             viewpoints=b.viewpoints[:1])))
    report = verify_solution(parse_instance(json.dumps(data)), jumped, problem)
    jump = len(a.flight) - 1
    assert any(v.kind == "seen" and v.segment == jump and v.uav == 0 for v in report.violations)


def test_a_dropped_viewpoint_leaves_coverage_short(demo):
    problem, solution = demo
    plan = solution.uavs[0]
    dropped = _replace_plan(solution, 0, viewpoints=plan.viewpoints[1:])
    report = verify_solution(problem.instance, dropped, problem)
    missing = report.coverable - report.seen
    assert missing > 0
    assert [v.message for v in report.violations if v.message.startswith("coverage:")] == [
        f"coverage: {missing} of {report.coverable} coverable targets are not seen "
        f"({report.seen / report.coverable:.1%} seen)"]
    assert any(v.message.startswith("coverage misstated") for v in report.violations)


def test_a_misstated_length_is_caught(demo):
    problem, solution = demo
    longer = _replace_plan(solution, 1, length=solution.uavs[1].length + 5.0)
    report = verify_solution(problem.instance, longer, problem)
    assert [v.uav for v in report.violations] == [1]
    assert report.violations[0].message.startswith("UAV 2: the solution states")
    total = dataclasses.replace(solution, total_length=solution.total_length * 0.9)
    assert [v.kind for v in verify_solution(problem.instance, total, problem).violations] == [
        "length"]


def test_a_solution_for_another_instance_is_refused(demo):
    problem, solution = demo
    other = dataclasses.replace(solution, instance_sha256="0" * 64)
    with pytest.raises(InputError, match="was made for instance 'demo'"):
        verify_solution(problem.instance, other, problem)
    assert verify_solution(problem.instance, other, problem, check_digest=False).valid


def test_starts_are_checked():
    data = instances.with_starts()
    problem = build(data)
    solution = solve(problem, "pdv")
    late = _replace_plan(solution, 0, flight=solution.uavs[0].flight[1:])
    report = verify_solution(parse_instance(json.dumps(data)), late, problem)
    assert "start" in _kinds(report)


def test_verify_command_exit_codes(demo, tmp_path, capsys):
    problem, solution = demo
    inst = str(ROOT / "instances" / "demo.json")
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    write_solution(solution, good)
    write_solution(_replace_plan(solution, 0, length=1.0), bad)
    assert main(["verify", inst, str(good)]) == 0
    assert capsys.readouterr().out.startswith("valid: 3 UAVs")
    assert main(["verify", inst, str(bad)]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "invalid: 1 violation" and out[1].startswith("- UAV 1: the solution states")
    (tmp_path / "broken.json").write_text('{"format": "tcover-solution/1"}')
    assert main(["verify", inst, str(tmp_path / "broken.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tcover: error: ") and "instance: missing required key" in err
    assert main(["verify", inst, str(tmp_path / "absent.json")]) == 2


@pytest.mark.parametrize("tamper, message", [
    ("moved", "is seen by outpost 1"),
    ("cut", "is not on its flight"),
    ("dropped", "coverable targets are not seen"),
    ("length", "the solution states"),
])
def test_each_tampering_exits_1_with_its_message(demo, tmp_path, capsys, tamper, message):
    problem, solution = demo
    plan = solution.uavs[0]
    if tamper == "moved":
        flight = plan.flight.copy()
        k = int(np.flatnonzero((flight == plan.viewpoints[0]).all(axis=1))[0])
        flight[k, 2] += 400.0  # far above max_agl, in plain view
        changed = _replace_plan(solution, 0, flight=flight)
    elif tamper == "cut":
        k = int(np.flatnonzero((plan.flight == plan.viewpoints[1]).all(axis=1))[0])
        changed = _replace_plan(solution, 0, flight=np.delete(plan.flight, [k], axis=0))
    elif tamper == "dropped":
        changed = _replace_plan(solution, 0, viewpoints=plan.viewpoints[1:])
    else:
        changed = _replace_plan(solution, 0, length=plan.length * 2)
    path = tmp_path / "tampered.json"
    write_solution(changed, path)
    assert main(["verify", str(ROOT / "instances" / "demo.json"), str(path)]) == 1
    out = capsys.readouterr().out
    assert out.startswith("invalid: ") and message in out
