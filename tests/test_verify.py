"""The verifier catches what it must, names it, and exits 1; bad files exit 2."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import instances
from conftest import ROOT, build, instance_dict
from tcover.cli import main
from tcover.errors import InputError
from tcover.formats.instance import parse_instance
from tcover.formats.solution import UAVPlan, Unreached, write_solution
from tcover.model.missions import plan_of_sorties
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.solver import BOUND_SCOPE
from tcover.verify import Violation, verify_solution
from tcover.verify_worlds import checked_worlds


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
    assert report.valid and report.segments == sum(max(len(p.flight) - 1, 1) for p in solution.uavs) > 50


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


VERIFY_DATA = ROOT / "tests" / "data" / "verify"


def _verify_file(instance, name, *extra, capsys):
    status = main(["verify", str(ROOT / "instances" / instance), str(VERIFY_DATA / name),
                   *extra])
    return status, capsys.readouterr().out


def test_a_plan_of_the_sampled_flight_graph_is_caught_in_view(capsys):
    """pdv on s45-11 as the quarter-cell-sampled graph of commit e2517cd built it: one edge
    crosses into outpost 1's view between two samples (issue 11)."""
    status, out = _verify_file("suite45/s45-11-valleys-r80.json",
                               "s45-11-pdv-sampled-graph.solution.json", capsys=capsys)
    assert status == 1
    assert ("- UAV 1, segment 115 (1240.0, 60.0, 189.1) → (1240.0, 80.0, 76.7) is seen by "
            "outpost 1 at (1240.0, 75.6, 101.5)") in out.splitlines()


def test_a_one_uav_plan_is_judged_by_the_instances_uav_count(capsys):
    status, out = _verify_file("suite45/s45-03-hills-r80.json", "s45-03-one-uav.solution.json",
                               capsys=capsys)
    assert status == 1 and "coverage: 1764 of 3650 coverable targets are not seen" in out
    status, out = _verify_file("suite45/s45-03-hills-r80.json", "s45-03-one-uav.solution.json",
                               "--uavs", "1", capsys=capsys)
    assert status == 0 and out.startswith("valid: 1 UAVs")


def test_more_uavs_than_allowed_are_a_violation(demo):
    problem, solution = demo
    report = verify_solution(problem.instance, solution, uavs=2)
    assert [v.message for v in report.violations if v.kind == "uavs"] == [
        "the solution has 3 UAVs but the instance allows 2 (verify --uavs checks another count)"]


@pytest.mark.parametrize("x", [1e9, 1e15, float("inf")])
def test_a_far_vertex_is_refused_before_any_other_check(demo, x):
    problem, solution = demo
    flight = solution.uavs[0].flight.copy()
    flight[2, 0] = x
    report = verify_solution(problem.instance, _replace_plan(solution, 0, flight=flight), problem)
    assert [v.kind for v in report.violations] == ["outside"]
    assert report.segments == 0  # nothing was sampled or walked
    assert report.violations[0].message.startswith("UAV 1: flight vertex 3 (")


def test_the_far_vertex_file_exits_1(capsys):
    status, out = _verify_file("demo.json", "demo-far-vertex.solution.json", capsys=capsys)
    assert status == 1 and out.splitlines() == [
        "invalid: 1 violation",
        "- UAV 1: flight vertex 3 (1000000000.0, 880.0, 65.9) is outside the terrain "
        "(x 0..940 m, y 0..940 m)"]


@pytest.mark.parametrize("name, messages", [
    ("demo-heuristic-claims-optimal.solution.json",
     ["the solution claims optimality, but 'pdv' does not state what its bound holds on "
      "(statistics.optimal_on, which exact solvers record)"]),
    ("demo-bound-above-length.solution.json",
     ["the lower bound 22928.627045 m exceeds the length flown 2292.862704 m",
      "the gap -9 is negative"]),
    ("demo-complete-plan-claims-infeasible.solution.json",
     ["status infeasible, yet the plan sees every coverable target"]),
])
def test_claims_the_plan_contradicts_are_violations(name, messages, capsys):
    status, out = _verify_file("demo.json", name, capsys=capsys)
    assert status == 1
    assert [line[2:] for line in out.splitlines()[1:]] == messages


def test_optimal_needs_a_bound_equal_to_the_length(demo):
    problem, solution = demo
    claims = dataclasses.replace(solution, solver="milp", status="optimal",
                                 lower_bound=0.9 * solution.total_length, gap=0.1,
                                 statistics={"optimal_on": BOUND_SCOPE})
    report = verify_solution(problem.instance, claims, problem)
    assert [v.message for v in report.violations] == [
        f"status optimal needs a lower bound equal to the length flown "
        f"({solution.total_length:.6f} m), not {0.9 * solution.total_length:.6f} m"]
    honest = dataclasses.replace(claims, status="time_limit")
    assert verify_solution(problem.instance, honest, problem).valid


def test_a_bound_is_judged_by_what_the_file_states_not_by_the_plug_ins_installed(demo):
    """An exact solver records what its bound holds on (statistics.optimal_on); a file that
    states it verifies whatever solvers are installed here, and one that does not is refused
    (unless it is one of tcover's own exact solvers' files from before they recorded it)."""
    problem, solution = demo
    bound = 0.9 * solution.total_length
    stated = dataclasses.replace(solution, solver="a plug-in not installed here",
                                 status="time_limit", lower_bound=bound, gap=0.1,
                                 statistics={"optimal_on": BOUND_SCOPE})
    assert verify_solution(problem.instance, stated, problem).valid
    unstated = dataclasses.replace(stated, statistics={})
    assert [v.message for v in verify_solution(problem.instance, unstated, problem).violations] \
        == [f"the solution claims a lower bound of {bound:g} m, but 'a plug-in not installed "
            "here' does not state what its bound holds on (statistics.optimal_on, which exact "
            "solvers record)"]
    older = dataclasses.replace(unstated, solver="milp")  # milp's files before optimal_on
    assert verify_solution(problem.instance, older, problem).valid


def test_a_sliver_in_view_between_samples_is_a_violation():
    """The range-circle case of tests/model/test_hidden.py as a plan: the verifier's own plain
    implementation finds the point in view."""
    heights = np.zeros((11, 31))
    heights[:, 10] = 10.0
    data = {"format": "tcover-instance/1", "name": "wall", "uavs": 1,
            "terrain": {"heights": heights.tolist(), "cell_size": 10},
            "outposts": [{"x": 0, "y": 50, "mast": 10, "range": 204.5}],
            "flight": {"clearance": 1, "max_agl": 100, "margin": 0.5}}
    instance = parse_instance(json.dumps(data))
    problem = build(data)
    flight = np.array([[210.0, 50.0, 20.0], [200.0, 50.0, 5.0]])
    plan = UAVPlan(viewpoints=flight[:1], flight=flight, length=float(np.linalg.norm(flight[1] - flight[0])))
    solution = solve(problem, "pdv")
    report = verify_solution(instance, dataclasses.replace(solution, uavs=(plan,)), problem)
    assert ("UAV 1, segment 1 (210.0, 50.0, 20.0) → (200.0, 50.0, 5.0) is seen by outpost 1 at "
            "(204.5, 50.0, 11.8)") in [v.message for v in report.violations]


# --------------------------------------------------------------------------------------------
# A plan that sees only part of S_c is valid only as what it says it is (issue 20)


@pytest.fixture(scope="module")
def cut_short():
    """instances.line from its west end, 70 s per battery, three returning sorties: the far
    viewpoint is beyond any sortie, so pdv's honest plan (two sorties) leaves 15 targets
    unseen, all beyond one sortie's reach."""
    problem = build(instances.line({"launch": [0, 10], "return": True, "endurance": 70,
                                    "sorties": 3}))
    return problem, solve(problem, "pdv")


def _forged(problem, solution, sorties, beyond, not_flown):
    """``solution`` with UAV 1 flying only ``sorties`` and its coverage restated to add up."""
    plan = plan_of_sorties(list(sorties), problem.instance.fleet.turnaround)
    forged = dataclasses.replace(solution, uavs=(plan,), total_length=plan.length,
                                 makespan_s=plan.flight_time_s)
    seen = verify_solution(problem.instance, forged, problem).seen
    coverage = dataclasses.replace(solution.coverage, seen=seen,
                                   unreached=Unreached(beyond + not_flown, beyond, not_flown))
    return dataclasses.replace(forged, coverage=coverage)


def _coverage_lines(report):
    return [v.message for v in report.violations if v.kind == "coverage"]


def test_an_honest_partial_plan_is_valid_and_says_why(cut_short):
    problem, solution = cut_short
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid and not report.complete
    assert report.incomplete == ("15 of 93 coverable targets unseen, cut short by the fleet's "
                                 "limits: 15 beyond one sortie's reach")


def test_a_plan_in_which_no_uav_flies_cannot_claim_everything_is_out_of_reach(cut_short):
    problem, solution = cut_short
    report = verify_solution(problem.instance, _forged(problem, solution, [], 93, 0), problem)
    assert _coverage_lines(report) == [
        "coverage.unreached: 93 of the 93 unseen targets are said to be beyond one sortie's "
        "reach, but 15 are: the other 78 are seen from viewpoints one sortie from the launch "
        "sites reaches"]
    assert len(report.violations) == 1


def test_a_dropped_sortie_makes_the_plan_incomplete_not_partial(cut_short):
    problem, solution = cut_short
    (plan,) = solution.uavs
    forged = _forged(problem, solution, plan.sorties[:1], 15, 30)
    report = verify_solution(problem.instance, forged, problem)
    assert report.violations == [
        Violation("coverage", "status partial, but UAV 1 has flown 1 of 3 sorties, and one more "
                  "from (0.0, 10.0, 5.0) reaches viewpoints that see 30 of the unseen targets: "
                  "the plan is incomplete, not cut short by the fleet's limits", 0)]


def test_targets_beyond_reach_cannot_be_claimed_as_not_flown(cut_short):
    problem, solution = cut_short
    (plan,) = solution.uavs
    report = verify_solution(problem.instance, _forged(problem, solution, plan.sorties, 0, 15),
                             problem)
    assert _coverage_lines(report) == [
        "coverage.unreached: 0 of the 15 unseen targets are said to be beyond one sortie's "
        "reach, but 15 are: the other 0 are seen from viewpoints one sortie from the launch "
        "sites reaches"]


def test_a_plan_stopped_by_the_time_limit_verifies_as_incomplete(cut_short, tmp_path, capsys):
    """The honest plan's first sortie only, stopped by the time limit: the 30 targets only the
    second sortie saw were not flown, which a time limit explains (a partial plan could
    not)."""
    problem, solution = cut_short
    (plan,) = solution.uavs
    stopped = dataclasses.replace(_forged(problem, solution, plan.sorties[:1], 15, 30),
                                  status="time_limit")
    report = verify_solution(problem.instance, stopped, problem)
    assert report.valid and not report.complete
    assert report.incomplete == (
        "45 of 93 coverable targets unseen, stopped by the time limit: 15 beyond one sortie's "
        "reach; 30 not flown: the time limit stopped the solve")


def test_an_incomplete_plan_without_a_fleet_is_valid_only_when_stopped(demo):
    problem, solution = demo
    plan = solution.uavs[0]
    short = _replace_plan(solution, 0, viewpoints=plan.viewpoints[:1])
    seen = verify_solution(problem.instance, short, problem).seen
    short = dataclasses.replace(short, coverage=dataclasses.replace(short.coverage, seen=seen))
    assert _kinds(verify_solution(problem.instance, short, problem)) == {"coverage"}
    stopped = verify_solution(problem.instance, dataclasses.replace(short, status="time_limit"),
                              problem)
    assert stopped.valid and stopped.incomplete.endswith("stopped by the time limit")


def _robust_instance(**errors):
    """The small instance of the tests with these errors stated on its outpost, DEM and UAVs."""
    data = instance_dict()
    data["outposts"] = [dict(o, position_error=errors.get("outpost", 0.0),
                             mast_error=errors.get("mast", 0.0)) for o in data["outposts"]]
    data["terrain"] = dict(data["terrain"], vertical_error=errors.get("dem", 0.0))
    data["flight"] = dict(data["flight"], navigation_error={
        "horizontal": errors.get("horizontal", 0.0), "vertical": errors.get("vertical", 0.0)})
    return parse_instance(json.dumps(data))


@pytest.mark.parametrize("errors", [{}, {"outpost": 25.0, "mast": 2.0},
                                    {"dem": 1.5, "vertical": 1.0}, {"horizontal": 3.0},
                                    {"outpost": 12.0, "mast": 1.0, "dem": 1.0,
                                     "horizontal": 2.0, "vertical": 1.0}])
def test_the_verifier_computes_the_same_worlds_as_the_model_with_its_own_code(errors):
    problem = build_problem(_robust_instance(**errors))
    worlds, ex = checked_worlds(problem), problem.exposure
    assert np.allclose(worlds.eyes, ex.eyes, rtol=0, atol=1e-9)
    assert np.array_equal(worlds.ranges, ex.ranges) or np.allclose(worlds.ranges, ex.ranges,
                                                                   rtol=1e-12, atol=0)
    assert worlds.owner.tolist() == ex.eye_outpost.tolist()
    assert worlds.tests.tolist() == ex.tests.tolist()
    assert np.allclose(worlds.offsets, ex.offsets, rtol=0, atol=1e-9)
    assert np.allclose(worlds.footprints[:, :3], ex.footprints, rtol=0, atol=1e-9)
    assert worlds.allowance == ex.allowance
    assert np.allclose(worlds.below, ex.corridor_below) and np.allclose(worlds.above,
                                                                        ex.corridor_above)
    assert bool(worlds.description) == bool(errors)


def test_a_flight_into_a_footprint_is_refused():
    problem = build_problem(_robust_instance(outpost=25.0))
    solution = solve(problem, "pdv")
    assert verify_solution(problem.instance, solution, problem).valid
    o = problem.instance.outposts[0]
    u = next(k for k, p in enumerate(solution.uavs) if len(p.flight) > 1)
    flight = solution.uavs[u].flight.copy()
    flight[-1, :2] = (o.x + 5.0, o.y)
    forged = _replace_plan(solution, u, flight=flight)
    report = verify_solution(problem.instance, forged, problem)
    assert any("which may stand there" in v.message for v in report.violations)
