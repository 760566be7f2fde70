"""The mission model: the fleet section, sorties flown by the rules, flight times, the verifier."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import build, instance_dict
from tcover.errors import InputError
from tcover.formats.fleet import Speeds, parse_fleet
from tcover.formats.instance import format_instance, parse_instance
from tcover.formats.solution import format_solution, parse_solution
from tcover.model.fleet import segment_times, sortie_time
from tcover.solve import make_solution, solve
from tcover.solver import SolverResult
from tcover.verify import verify_solution

SPEEDS = {"cruise": 10, "climb": 2, "descent": 1, "capture": 3}


def line_instance(**fleet) -> dict:
    """Flat ground, 21 × 3 nodes of 10 m, no outposts: the ceiling is 19 m everywhere, and a
    viewpoint sees the nodes within 16 m (its 25 m sensor range)."""
    return instance_dict(name="line", terrain={"heights": np.zeros((3, 21)).tolist(),
                                               "cell_size": 10},
                         outposts=[], uavs=2, flight={"clearance": 5, "max_agl": 20, "margin": 1},
                         sensor={"range": 25}, fleet={"speed": SPEEDS, **fleet})


def _candidate(problem, x, y) -> int:
    xyz = problem.candidates.xyz
    return int(np.flatnonzero((xyz[:, 0] == x) & (xyz[:, 1] == y))[0])


def _made(data, sorties, status="time_limit"):
    """The plan flying ``sorties`` (viewpoints by ``(x, y)``), made by ``make_solution``; most of
    these plans leave targets a UAV could still see, so they are stopped by the time limit."""
    problem = build(data)
    idx = [[[_candidate(problem, x, y) for x, y in s] for s in uav] for uav in sorties]
    solution = make_solution(problem, SolverResult.of_sorties(idx, status), solver="pdv",
                             params={}, seed=0, runtime_s=0.0)
    return parse_instance(json.dumps(data)), problem, solution


def test_segment_times_take_the_slower_of_horizontal_and_vertical():
    speed = Speeds(cruise=10, climb=2, descent=1, capture=0)
    points = np.array([[0, 0, 0], [30, 40, 0], [30, 40, 10], [30, 40, 0], [60, 40, 1]])
    np.testing.assert_allclose(segment_times(points, speed), [5.0, 5.0, 10.0, 3.0])
    # take-off from 2 m below the first vertex, landing 4 m below the last, two captures
    assert sortie_time(points, speed, 2, -2.0, -3.0) == pytest.approx(1 + 23 + 4 + 0)


def test_a_return_sortie_from_a_launch_site_flies_out_and_back():
    data = line_instance(launch=[0, 10], **{"return": True})
    instance, problem, solution = _made(data, [[[(50, 10)]], []])
    plan = solution.uavs[0]
    (sortie,) = plan.sorties
    np.testing.assert_allclose(sortie.flight[0], [0, 10, 19])
    np.testing.assert_allclose(sortie.flight[-1], [0, 10, 19])
    assert sortie.length == pytest.approx(100.0)
    # climb 19 m at 2 m/s, 100 m at 10 m/s, land 19 m at 1 m/s, one 3 s capture
    assert sortie.flight_time_s == pytest.approx(9.5 + 10 + 19 + 3)
    assert solution.makespan_s == pytest.approx(41.5)
    assert solution.uavs[1].sorties == () and solution.uavs[1].flight_time_s == 0.0
    assert verify_solution(instance, solution, problem).valid


def test_later_sorties_take_off_where_the_last_landed_and_turnarounds_add_up():
    data = line_instance(sorties=3, turnaround=60)
    instance, problem, solution = _made(data, [[[(0, 10), (50, 10)], [(100, 10)]], []])
    first, second = solution.uavs[0].sorties
    np.testing.assert_allclose(second.flight[0], first.flight[-1])  # no launch site: chained
    assert second.length == pytest.approx(50.0)
    assert solution.uavs[0].flight_time_s == pytest.approx(
        first.flight_time_s + 60 + second.flight_time_s)
    assert verify_solution(instance, solution, problem).valid


def test_a_fleet_solution_file_round_trips_and_a_plain_one_gains_no_keys():
    data = line_instance(launch=[0, 10], **{"return": True}, sorties=2, endurance=400)
    _, _, solution = _made(data, [[[(50, 10)], [(100, 10)]], []])
    text = format_solution(solution)
    assert format_solution(parse_solution(text)) == text
    plain = build(instance_dict())
    plain_text = format_solution(solve(plain, "pdv"))
    for key in ("sorties", "flight_time_s", "makespan_s", "unreached"):
        assert key not in plain_text


def test_the_instance_writes_its_fleet_and_reads_it_back():
    data = line_instance(launch=[0, 10], endurance=500, objective="makespan")
    instance = parse_instance(json.dumps(data))
    assert parse_instance(format_instance(instance)).fleet == instance.fleet
    assert '"reserve"' not in format_instance(instance)  # written only when stated
    kept = parse_instance(json.dumps(line_instance(endurance=500, reserve=60)))
    assert '"reserve": 60' in format_instance(kept)
    assert parse_instance(format_instance(kept)).fleet.flight_limit == 440.0
    assert instance.fleet.launch_sites(3) == ((0.0, 10.0),) * 3
    with pytest.raises(InputError, match="fleet.launch: has 2 sites but the plan is for 3"):
        parse_fleet({"launch": [[0, 0], [1, 1]]}, 2).launch_sites(3)


@pytest.mark.parametrize("tamper, kind, message", [
    ("time", "time", "sortie 1: states 1.000 s of flight, takes 41.500 s"),
    ("makespan", "time", "makespan stated as 1.000 s, the last UAV lands after 41.500 s"),
    ("open", "return", "sortie 1 lands at (50.0, 10.0, 19.0), not where it took off"),
    ("bare", "sorties", "UAV 1: a fleet plan must state its sorties"),
])
def test_the_verifier_recomputes_every_mission_rule(tamper, kind, message):
    data = line_instance(launch=[0, 10], **{"return": True})
    instance, problem, solution = _made(data, [[[(50, 10)]], []])
    plan = solution.uavs[0]
    sortie = plan.sorties[0]
    if tamper == "time":
        plan = dataclasses.replace(plan, sorties=(dataclasses.replace(sortie, flight_time_s=1.0),))
    elif tamper == "open":
        cut = sortie.flight[:-5]
        plan = dataclasses.replace(plan, flight=cut, length=float(np.linalg.norm(
            np.diff(cut, axis=0), axis=1).sum()))
        plan = dataclasses.replace(plan, sorties=(dataclasses.replace(
            sortie, flight=cut, length=plan.length),))
    elif tamper == "bare":
        plan = dataclasses.replace(plan, sorties=None)
    changed = dataclasses.replace(solution, uavs=(plan,) + solution.uavs[1:])
    if tamper == "makespan":
        changed = dataclasses.replace(solution, makespan_s=1.0)
    report = verify_solution(instance, changed, problem)
    assert any(v.kind == kind and message in v.message for v in report.violations), \
        [v.message for v in report.violations]


def test_endurance_and_length_are_checked_per_sortie_and_unreached_is_stated():
    # a single viewpoint x metres out and back takes 31.5 + x / 5 s, two 34.5 + x / 5 s: 45 s
    # reach 60 m; the two sorties see every node to x = 70 m, all one sortie can see
    data = line_instance(launch=[0, 10], **{"return": True}, endurance=45, max_length=150)
    instance, problem, solution = _made(data, [[[(60, 10)]], [[(0, 10), (30, 10)]]], "partial")
    assert solution.status == "partial" and solution.coverage.unreached is not None
    u = solution.coverage.unreached
    assert u.targets == solution.coverage.coverable - solution.coverage.seen > 0
    # the nodes from x = 80 m on are seen only from viewpoints beyond 60 m
    assert u.beyond_one_sortie == 3 * 13 and u.not_flown == 0 == u.targets - u.beyond_one_sortie
    assert verify_solution(instance, solution, problem).valid
    tight = dataclasses.replace(instance, fleet=dataclasses.replace(instance.fleet,
                                                                    endurance=40.0))
    kinds = [v.message for v in verify_solution(tight, solution).violations]
    assert any("takes 43.5 s, beyond the endurance 40 s" in m for m in kinds)


@pytest.mark.parametrize("fleet, message", [
    ({"reserve": 10}, "fleet.reserve: is endurance kept in hand, so it needs fleet.endurance"),
    ({"endurance": 45, "reserve": 45}, "fleet.reserve: 45 s leaves nothing of fleet.endurance"),
    ({"endurance": 45, "reserve": -1}, "fleet.reserve: must not be negative, got -1"),
])
def test_a_reserve_needs_an_endurance_it_leaves_something_of(fleet, message):
    with pytest.raises(InputError, match=message):
        parse_fleet(fleet, 2)


def test_a_reserve_is_endurance_no_sortie_may_use():
    """Endurance 50 s with a 5 s reserve is a 45 s sortie: the 60 m viewpoint (43.5 s out and
    back) is in reach, the 70 m one (45.5 s) is not, as with endurance 45 alone; the plan the
    45 s fleet flies is valid, and the same plan without the reserve checked against it is not."""
    kept = line_instance(launch=[0, 10], **{"return": True}, endurance=50, reserve=5)
    plain = line_instance(launch=[0, 10], **{"return": True}, endurance=45)
    problem, bare = build(kept), build(plain)
    assert problem.rules.flight_limit == 45.0 and bare.rules.flight_limit == 45.0
    from tcover.model.missions import reachable_candidates
    base = int(problem.start_nodes[0])
    np.testing.assert_array_equal(reachable_candidates(problem, base),
                                  reachable_candidates(bare, base))
    instance, problem, solution = _made(kept, [[[(60, 10)]], [[(0, 10), (30, 10)]]], "partial")
    assert verify_solution(instance, solution, problem).valid
    assert solution.coverage.unreached.beyond_one_sortie == 3 * 13
    tighter = dataclasses.replace(instance.fleet, reserve=7.0)
    report = verify_solution(dataclasses.replace(instance, fleet=tighter), solution)
    assert any("takes 43.5 s, beyond the endurance 50 s less its 7 s reserve" in v.message
               for v in report.violations), [v.message for v in report.violations]
    with pytest.raises(InputError, match="fleet.reserve: 30 s leaves 20 s of fleet.endurance "
                                         "50 s, which is shorter than any round trip"):
        build(line_instance(launch=[0, 10], **{"return": True}, endurance=50, reserve=30))


def test_pdv_keeps_the_reserve():
    """pdv on the line with endurance 60 s: without a reserve some sortie flies beyond 45 s;
    with a 15 s reserve none does, and the plan sees all that 45 s sorties reach (the rest is
    stated beyond one sortie)."""
    fleet = {"launch": [0, 10], "return": True, "endurance": 60, "sorties": 6}
    free = solve(build(line_instance(**fleet)), "pdv")
    kept = solve(build(line_instance(**fleet, reserve=15)), "pdv")
    times = [[s.flight_time_s for p in sol.uavs for s in p.sorties] for sol in (free, kept)]
    assert max(times[0]) > 45.0 >= max(times[1])
    assert free.coverage.seen > kept.coverage.seen
    assert kept.status == "partial" and kept.coverage.unreached.not_flown == 0
    assert verify_solution(build(line_instance(**fleet, reserve=15)).instance, kept).valid


def test_a_solver_that_breaks_a_limit_is_a_bug_not_a_plan():
    from tcover.solve import SolverError

    data = line_instance(launch=[0, 10], **{"return": True}, endurance=45)
    with pytest.raises(SolverError, match="sortie 1 takes 46.500 s, beyond the fleet's 45 s"):
        _made(data, [[[(50, 10), (60, 10)]], []])


def test_a_solver_lacking_a_capability_is_refused_before_the_build(tmp_path, capsys):
    from tcover.cli import main
    from tcover.registry import get_solver, solver_names
    from tcover.solve import needed_capabilities

    data = line_instance(launch=[0, 10], **{"return": True}, sorties=2, endurance=300,
                         objective="makespan")
    data["terrain"] = {"file": "does-not-exist.npy", "cell_size": 10}  # never read
    need = [c for c, _ in needed_capabilities(parse_instance(json.dumps(data)))]
    lacking = [n for n in solver_names()
               if not all(getattr(get_solver(n).capabilities, c) for c in need)]
    if not lacking:
        pytest.skip("every registered solver supports the whole mission model")
    path = tmp_path / "fleet.json"
    path.write_text(json.dumps(data))
    assert main(["solve", str(path), "--solver", lacking[0]]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"tcover: error: --solver: {lacking[0]} does not support")
