"""``alns`` with the mission rules it splits routes for: endurance and length limits per sortie
(several sorties), the makespan objective, and plans the limits keep partial.  Hand-made
missions with known answers (the line of ``test_pdv_fleet``), the split itself, exactness under
a wrong estimate, and every capability on random instances against ``pdv``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_pdv_fleet import FLEETS, KNIGHT, UP_DOWN, _random_fleet_instance, line, xs

from conftest import build
from solvers.alns_search import missions as alns_missions
from solvers.alns_search.kernels import split_kernel
from solvers.alns_search.missions import Missions, balance
from solvers.alns_search.model import SearchModel
from solvers.alns_search.plan import Plan
from tcover.errors import InputError
from tcover.formats.solution import format_solution
from tcover.model import distances
from tcover.solve import solve
from tcover.verify import verify_solution

FEW = {"iterations": 150}


def run(data: dict, params=FEW, **kwargs):
    problem = build(data)
    solution = solve(problem, "alns", seed=0, params=params, **kwargs)
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    return problem, solution


def key(solution, objective: str) -> tuple[float, float]:
    if objective == "makespan":
        return solution.makespan_s, solution.total_length
    return solution.total_length, solution.makespan_s


def no_worse(a: tuple, b: tuple) -> bool:
    """``a`` no worse than ``b`` lexicographically (to rounding)."""
    if a[0] < b[0] - 1e-6 * max(1.0, b[0]):
        return True
    return abs(a[0] - b[0]) <= 1e-6 * max(1.0, b[0]) and a[1] <= b[1] + 1e-6 * max(1.0, b[1])


# --------------------------------------------------------------------------------------------
# The split of a route into sorties


def _split(n, endurance=np.inf, most=3, by_time=False, turnaround=0.0):
    """A route of ``n`` stops each 10 m (1 s) from the base and from the next: sortie
    ``i..j`` takes ``1 + (j - i) + 1`` seconds and ten times as many metres."""
    one = np.full(n, 10.0)
    cum = 10.0 * np.arange(n)
    return split_kernel(one, one / 10, np.zeros(n), cum, cum / 10, one, one / 10, np.zeros(n),
                        0.0, turnaround, most, endurance, np.inf, by_time, np.zeros(n + 1))


def test_the_split_keeps_the_endurance():
    seconds, metres, ends = _split(4)  # all four in one sortie: 1 + 3 + 1 s
    assert (seconds, metres, ends.tolist()) == (5.0, 50.0, [4])
    seconds, metres, ends = _split(4, endurance=4.0)  # at most three stops a sortie
    assert (seconds, metres, len(ends), ends[-1]) == (6.0, 60.0, 2, 4)
    starts = [0] + ends[:-1].tolist()
    assert all(1 + (e - 1 - s) + 1 <= 4 for s, e in zip(starts, ends, strict=True))
    assert _split(4, endurance=4.0, most=1)[2].size == 0  # one sortie cannot
    seconds, _, ends = _split(4, endurance=1.5)  # a stop alone takes 2 s
    assert not np.isfinite(seconds) and ends.size == 0


def test_the_split_counts_turnarounds_under_the_makespan():
    one = _split(4, most=1, by_time=True)
    two = _split(4, most=2, by_time=True, turnaround=100.0)
    assert two[0] == one[0] == 5.0 and two[2].tolist() == [4]


# --------------------------------------------------------------------------------------------
# Hand-made missions with known answers


def test_endurance_forces_exactly_two_sorties():
    """From the west end and back, 90 s per battery: all four viewpoints in one sortie take
    105.5 s, so two sorties; every sortie keeps 90 s as the library flies it."""
    fleet = {"launch": [0, 10], "return": True, "endurance": 90, "sorties": 3}
    problem, solution = run(line(fleet))
    assert solution.status == "feasible" and solution.coverage.seen == 93
    (plan,) = solution.uavs
    assert len(plan.sorties) == 2
    assert sorted(x for s in plan.sorties for x in xs(s)) == [0, 100, 200, 300]
    assert all(s.flight_time_s <= 90 for s in plan.sorties)
    pdv = solve(problem, "pdv")
    assert solution.total_length <= pdv.total_length + 1e-9


def test_two_uavs_sharing_a_launch_site_split_the_work_under_makespan():
    """Launched mid-line at (150, 10), returning: each UAV takes one side (55.5 s)."""
    fleet = {"launch": [150, 10], "return": True, "objective": "makespan"}
    _, solution = run(line(fleet, uavs=2))
    sides = sorted(sorted(xs(p.sorties[0])) for p in solution.uavs)
    assert sides == [[0, 100], [200, 300]]
    one_side = (KNIGHT + 130) + 100 + (KNIGHT + 30)
    assert solution.makespan_s == pytest.approx(one_side / 10 + UP_DOWN + 20, rel=1e-12)
    _, by_length = run(line(dict(fleet, objective="length"), uavs=2))
    assert sorted(len(p.viewpoints) for p in by_length.uavs) == [0, 4]
    assert by_length.makespan_s > 1.9 * solution.makespan_s


def test_makespan_moves_work_off_the_uav_that_lands_last():
    """Started from a plan where one UAV flies everything (the length objective's), the
    search's balancing moves give each UAV a side."""
    fleet = {"launch": [150, 10], "return": True, "objective": "makespan",
             "speed": {"cruise": 10, "climb": 2, "descent": 2, "capture": 10}}
    problem = build(line(fleet, uavs=2))
    model = SearchModel.from_problem(problem, 2)
    plan = Plan(model, [model.local([0, 1, 2, 3]), []])
    m = Missions(problem, model)
    before = m.evaluate(plan.routes())[0]
    assert balance(plan, m) >= 1
    after = m.evaluate(plan.routes())[0]
    assert after[0] < 0.6 * before[0]
    assert sorted(len(r) for r in plan.routes()) == [2, 2]


def test_an_endurance_too_short_to_reach_a_viewpoint_leaves_it_unreached_and_says_so():
    fleet = {"launch": [0, 10], "return": True, "endurance": 70, "sorties": 3}
    problem, solution = run(line(fleet))
    assert solution.status == "partial"
    (plan,) = solution.uavs
    assert sorted(x for s in plan.sorties for x in xs(s)) == [0, 100, 200]
    assert all(s.flight_time_s <= 70 for s in plan.sorties)
    coverage = solution.coverage
    assert (coverage.seen, coverage.coverable) == (78, 93)
    assert coverage.unreached.targets == 15 and coverage.unreached.beyond_one_sortie == 15
    assert solution.total_length <= solve(problem, "pdv").total_length + 1e-9


def test_max_length_is_a_limit_like_endurance():
    fleet = {"launch": [150, 10], "return": True, "max_length": 400, "sorties": 3}
    _, solution = run(line(fleet))
    assert solution.status == "feasible"
    assert all(s.length <= 400 * (1 + 1e-9) for p in solution.uavs for s in p.sorties)
    assert len(solution.uavs[0].sorties) >= 2


def test_open_sorties_take_off_where_the_last_landed():
    fleet = {"endurance": 60, "sorties": 3}
    _, solution = run(line(fleet))
    assert solution.status == "feasible"
    (plan,) = solution.uavs
    for a, b in zip(plan.sorties[:-1], plan.sorties[1:], strict=False):
        np.testing.assert_array_equal(a.flight[-1], b.flight[0])
    assert all(s.flight_time_s <= 60 for s in plan.sorties)


# --------------------------------------------------------------------------------------------
# Exactness: a wrong estimate costs a move, never a limit


def test_a_wrong_time_estimate_never_breaks_the_endurance(monkeypatch):
    """The split's leg times are made far too low, so it proposes sorties that break the
    endurance; the library's own sortie times refuse each before it can be returned."""
    real_leg = alns_missions.Missions.leg

    def optimistic(self, a, b, site):
        metres, seconds = real_leg(self, a, b, site)
        return metres, seconds * 0.2

    real_rows = distances.DistanceOracle.site_time_rows

    def optimistic_rows(self, source):  # pdv's estimate too (its check confirms it)
        out, back = real_rows(self, source)
        return out, back * 0.2

    monkeypatch.setattr(alns_missions.Missions, "leg", optimistic)
    monkeypatch.setattr(distances.DistanceOracle, "site_time_rows", optimistic_rows)
    problem = build(line({"return": True, "endurance": 70, "sorties": 3}))
    solution = solve(problem, "alns", seed=0, params=FEW)
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    assert all(s.flight_time_s <= 70 for p in solution.uavs for s in p.sorties)
    assert solution.statistics["exact_failures"] > 0


def test_the_same_seed_gives_the_same_plan():
    fleet = {"launch": [150, 10], "return": True, "endurance": 70, "sorties": 3,
             "objective": "makespan"}

    def text(solution):
        data = json.loads(format_solution(solution))
        data["runtime_s"] = 0
        data["statistics"] = {k: v for k, v in data["statistics"].items() if "seconds" not in k}
        return json.dumps(data, sort_keys=True)

    _, first = run(line(fleet, uavs=2))
    _, again = run(line(fleet, uavs=2))
    assert text(first) == text(again)


@pytest.mark.parametrize("objective", ["length", "makespan"])
def test_more_starts_give_a_mission_no_worse_and_start_zero_is_the_single_search(objective):
    fleet = {"launch": [150, 10], "return": True, "endurance": 70, "sorties": 3,
             "objective": objective}
    _, one = run(line(fleet, uavs=2), params={**FEW, "starts": 1})
    _, three = run(line(fleet, uavs=2), params={**FEW, "starts": 3})
    starts = three.statistics["starts"]
    assert len(starts) == 3 and three.statistics["iterations"] == 450
    assert starts[0]["best"] == one.statistics["key"]
    assert no_worse(key(three, objective), key(one, objective))
    assert all(s.flight_time_s <= 70 for p in three.uavs for s in p.sorties)


# --------------------------------------------------------------------------------------------
# Every capability on random instances: verified, never worse than pdv on the objective


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("kind", ["endurance", "sorties", "open-sorties", "max-length",
                                  "makespan", "makespan-free", "reserve"])
def test_every_capability_on_random_instances_verifies_and_beats_pdv(kind, seed):
    uavs = 1 + seed % 3
    data = _random_fleet_instance(seed, uavs, FLEETS[kind](seed, uavs))
    try:
        problem = build(data)
    except InputError as error:
        pytest.skip(str(error))
    solution = solve(problem, "alns", seed=seed, params=FEW)
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    fleet = problem.instance.fleet
    assert solution.status in ("feasible", "partial")
    assert (solution.status == "feasible") == (solution.coverage.seen ==
                                               solution.coverage.coverable)
    for plan in solution.uavs:
        assert len(plan.sorties) <= fleet.sorties
        for sortie in plan.sorties:
            if fleet.endurance is not None:
                assert sortie.flight_time_s <= fleet.flight_limit * (1 + 1e-9)
            if fleet.max_length is not None:
                assert sortie.length <= fleet.max_length * (1 + 1e-9)
    pdv = solve(problem, "pdv")
    assert solution.coverage.seen >= pdv.coverage.seen  # coverage first
    if solution.coverage.seen == pdv.coverage.seen:
        assert no_worse(key(solution, fleet.objective), key(pdv, fleet.objective))
