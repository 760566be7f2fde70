"""``pdv`` with a ``fleet`` section (issue 12): hand-made missions with known answers, every
declared capability on small random instances, exactness of the limits, deadlines."""

from __future__ import annotations

import json

import numpy as np
import pytest

import instances
from conftest import build, instance_dict
from instances import KNIGHT, SPEED, UP_DOWN, line  # noqa: F401 - alns's tests import them from here
from solvers.pdv import PDVSolver
from tcover.errors import InputError
from tcover.model import distances
from tcover.solve import solve
from tcover.verify import verify_solution


def run(data: dict, **kwargs):
    problem = build(data)
    solution = solve(problem, "pdv", **kwargs)
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    return problem, solution


def xs(sortie) -> list[float]:
    """The viewpoints of a sortie by their x (metres)."""
    return np.round(sortie.viewpoints[:, 0], 6).tolist()


def test_the_line_has_four_viewpoints_each_needed():
    problem = build(line({}))
    assert problem.candidates.xyz.tolist() == [[0, 0, 5], [100, 0, 5], [200, 0, 5], [300, 0, 5]]
    assert problem.coverage.n_coverable == 93
    vis = problem.visibility.dense() & problem.coverage.coverable
    only = vis & (vis.sum(axis=0) == 1)
    assert only.sum(axis=1).tolist() == [15, 27, 27, 15]


# --------------------------------------------------------------------------------------------
# Hand-made missions with known answers


def test_endurance_forces_exactly_two_sorties():
    """From a launch site at the west end (0, 10) and back, 90 s per battery.  One sortie
    over all four viewpoints takes 105.5 s; the greedy fills its first sortie with the three
    nearest (76.2 s; the fourth would make it 105.5 s) and flies the far one alone (75.5 s)."""
    fleet = {"launch": [0, 10], "return": True, "endurance": 90, "sorties": 3}
    problem, solution = run(line(fleet))
    all_four = 2 * (KNIGHT + 280) / 10 + UP_DOWN + 4 * 10
    assert all_four == pytest.approx(105.472, abs=1e-3) and all_four > 90
    assert solution.status == "feasible" and solution.coverage.seen == 93
    (plan,) = solution.uavs
    assert [xs(s) for s in plan.sorties] == [[200, 100, 0], [300]]
    first = KNIGHT + 180 + 200 + 10  # (0, 10) → 200 → 100 → 0 → (0, 10)
    second = 2 * (KNIGHT + 280)  # (0, 10) → 300 → (0, 10)
    assert [s.length for s in plan.sorties] == pytest.approx([first, second], rel=1e-12)
    assert [s.flight_time_s for s in plan.sorties] == pytest.approx(
        [first / 10 + UP_DOWN + 30, second / 10 + UP_DOWN + 10], rel=1e-12)
    launch = problem.graph.xyz[problem.start_nodes[0]]
    for sortie in plan.sorties:  # both take off at the launch site and return to it
        np.testing.assert_array_equal(sortie.flight[0], launch)
        np.testing.assert_array_equal(sortie.flight[-1], launch)
    assert solution.makespan_s == pytest.approx(sum(s.flight_time_s for s in plan.sorties))
    assert solution.statistics["sorties_per_uav"] == [2]
    # With one battery only, the far viewpoint is left: 15 targets, for want of a sortie.
    _, one = run(line(dict(fleet, sorties=1)))
    assert one.status == "partial" and [xs(s) for s in one.uavs[0].sorties] == [[200, 100, 0]]
    assert (one.coverage.seen, one.coverage.unreached.targets) == (78, 15)
    assert one.coverage.unreached.not_flown == 15 and one.coverage.unreached.beyond_one_sortie == 0


def test_two_uavs_sharing_a_launch_site_split_the_work_under_makespan():
    """Two UAVs launched at (150, 10), mid-line, returning: for the makespan each takes one
    side (55.5 s each); for the paper's length objective one UAV flies everything (105.5 s)."""
    fleet = {"launch": [150, 10], "return": True, "objective": "makespan"}
    problem, solution = run(line(fleet, uavs=2), uavs=2)
    assert solution.status == "feasible"
    sides = [sorted(xs(p.sorties[0])) for p in solution.uavs]
    assert sides == [[0, 100], [200, 300]]
    one_side = (KNIGHT + 130) + 100 + (KNIGHT + 30)  # (150, 10) → 0 → 100 → (150, 10)
    for plan in solution.uavs:
        assert len(plan.sorties) == 1
        assert plan.length == pytest.approx(one_side, rel=1e-12)
        assert plan.flight_time_s == pytest.approx(one_side / 10 + UP_DOWN + 20, rel=1e-12)
    assert solution.makespan_s == pytest.approx(one_side / 10 + UP_DOWN + 20, rel=1e-12)
    assert solution.makespan_s == pytest.approx(55.472, abs=1e-3)
    # The same team for the total length: UAV 1 takes all, UAV 2 stays on the ground.
    _, by_length = run(line(dict(fleet, objective="length"), uavs=2), uavs=2)
    assert [len(p.viewpoints) for p in by_length.uavs] == [4, 0]
    everything = 2 * (KNIGHT + 130) + 300
    assert by_length.total_length == pytest.approx(everything, rel=1e-12)
    assert by_length.makespan_s == pytest.approx(everything / 10 + UP_DOWN + 40, rel=1e-12)
    assert by_length.total_length < solution.total_length  # the trade: shorter, but later
    assert by_length.makespan_s > 1.9 * solution.makespan_s


def test_an_endurance_too_short_to_reach_a_viewpoint_leaves_it_unreached_and_says_so():
    """70 s per battery from the west end: the far viewpoint needs a 75.5 s round trip, so
    no sortie can reach it; the plan sees the rest in two sorties and says what is left."""
    fleet = {"launch": [0, 10], "return": True, "endurance": 70, "sorties": 3}
    problem, solution = run(line(fleet))
    assert 2 * (KNIGHT + 280) / 10 + UP_DOWN + 10 > 70
    assert solution.status == "partial"
    assert solution.statistics["stopped"] == "nothing fits"
    (plan,) = solution.uavs
    assert [xs(s) for s in plan.sorties] == [[100, 0], [200]]
    assert all(s.flight_time_s <= 70 for s in plan.sorties)
    coverage = solution.coverage
    assert (coverage.seen, coverage.coverable) == (78, 93)
    assert coverage.unreached.targets == 15  # the five columns only viewpoint 3 sees
    assert coverage.unreached.beyond_one_sortie == 15 and coverage.unreached.not_flown == 0
    assert "beyond one sortie" in coverage.unreached.reason("partial")


def test_open_sorties_take_off_where_the_last_landed():
    """No launch site, open paths, 50 s per battery: the base is the spread-out point (200);
    each later sortie takes off where the previous one landed."""
    fleet = {"return": False, "endurance": 50, "sorties": 3}
    _, solution = run(line(fleet))
    (plan,) = solution.uavs
    assert [xs(s) for s in plan.sorties] == [[200, 100], [0], [300]]
    assert [s.flight_time_s for s in plan.sorties] == pytest.approx([35, 25, 45], rel=1e-12)
    for before, after in zip(plan.sorties[:-1], plan.sorties[1:], strict=True):
        np.testing.assert_array_equal(after.flight[0], before.flight[-1])
    assert plan.flight_time_s == pytest.approx(105, rel=1e-12)


def test_turnarounds_count_in_the_makespan():
    fleet = {"launch": [0, 10], "return": True, "endurance": 90, "sorties": 3, "turnaround": 120}
    _, solution = run(line(fleet))
    (plan,) = solution.uavs
    assert len(plan.sorties) == 2
    assert solution.makespan_s == pytest.approx(
        sum(s.flight_time_s for s in plan.sorties) + 120, rel=1e-12)


def test_max_length_is_a_limit_like_endurance():
    """400 m per sortie from mid-line: a round trip to either end takes 304.7 m, one over all
    four 604.7 m.  The greedy's first sortie takes the two middle viewpoints (204.7 m), and
    each end then needs a sortie of its own (adding either to the first makes 404.7 m)."""
    fleet = {"launch": [150, 10], "return": True, "max_length": 400, "sorties": 3}
    _, solution = run(line(fleet))
    (plan,) = solution.uavs
    assert [xs(s) for s in plan.sorties] == [[200, 100], [0], [300]]
    assert [s.length for s in plan.sorties] == pytest.approx(
        [2 * (KNIGHT + 30) + 100, 2 * (KNIGHT + 130), 2 * (KNIGHT + 130)], rel=1e-12)
    assert (KNIGHT + 30) + 100 + 100 + (KNIGHT + 130) > 400  # (150, 10) → 200 → 100 → 0 → back
    _, two = run(line(dict(fleet, sorties=2)))
    assert two.status == "partial" and two.coverage.unreached.not_flown == 15


# --------------------------------------------------------------------------------------------
# Listing 1 is the special case


@pytest.mark.parametrize("name", ["demo", "cones", "with-starts"])
def test_a_fleet_that_asks_nothing_gives_the_papers_plan(name):
    """Open paths, no limits, one sortie, the length objective: the extension makes the same
    picks as the paper's greedy (start positions become launch sites)."""
    paper = instances.NAMED[name]()
    data = json.loads(json.dumps(paper))
    starts = data.pop("starts", None)
    data["fleet"] = {} if starts is None else {"launch": starts}
    plain = solve(build(paper), "pdv")
    fleet = solve(build(data), "pdv")
    for a, b in zip(plain.uavs, fleet.uavs, strict=True):
        np.testing.assert_array_equal(a.viewpoints, b.viewpoints)
    assert fleet.total_length == pytest.approx(plain.total_length, rel=1e-12)


def test_pdv_declares_every_mission_capability():
    caps = PDVSolver.capabilities
    assert all((caps.launch, caps.returns, caps.endurance, caps.sorties, caps.makespan))


# --------------------------------------------------------------------------------------------
# Every capability on small random instances, the verifier judging


def _random_fleet_instance(seed: int, uavs: int, fleet: dict) -> dict:
    family = ["hills", "ridges", "undulations", "valleys"][seed % 4]
    return instance_dict(
        name=f"fleet-{seed}", uavs=uavs, candidates={"max": 30},
        terrain={"generator": {"family": family, "seed": seed, "rows": 14, "cols": 16,
                               "relief": 50}, "cell_size": [10, 12]},
        outposts=[{"x": 10, "y": 10, "mast": 3}],
        flight={"clearance": 3, "max_agl": 50, "margin": 1, "levels": 2},
        fleet=dict(fleet, speed={"cruise": 8, "climb": 3, "descent": 2, "capture": 2}))


def _launch_sites(seed: int, uavs: int, shared: bool):
    """Launch sites on candidates of the largest component of the instance without them."""
    problem = build(_random_fleet_instance(seed, uavs, {}))
    comp = problem.candidates.component
    pool = np.flatnonzero(comp == np.bincount(comp).argmax())
    picks = np.random.default_rng(seed).choice(pool, size=1 if shared else uavs)
    sites = problem.candidates.xyz[picks, :2].tolist()
    return sites[0] if shared else sites


FLEETS = {
    "launch": lambda s, m: {"launch": _launch_sites(s, m, shared=False)},
    "shared-launch-returns": lambda s, m: {"launch": _launch_sites(s, m, True), "return": True},
    "returns": lambda s, m: {"return": True},
    "endurance": lambda s, m: {"launch": _launch_sites(s, m, True), "return": True,
                               "endurance": 150},
    "sorties": lambda s, m: {"launch": _launch_sites(s, m, True), "return": True,
                             "endurance": 120, "sorties": 4, "turnaround": 30},
    "open-sorties": lambda s, m: {"endurance": 60, "sorties": 3},
    "reserve": lambda s, m: {"launch": _launch_sites(s, m, True), "return": True,
                             "endurance": 150, "reserve": 30, "sorties": 4},
    "max-length": lambda s, m: {"return": True, "max_length": 400, "sorties": 3},
    "makespan": lambda s, m: {"launch": _launch_sites(s, m, True), "return": True,
                              "endurance": 150, "sorties": 3, "objective": "makespan"},
    "makespan-free": lambda s, m: {"objective": "makespan", "return": True},
}


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("kind", list(FLEETS))
def test_every_capability_on_random_instances_verifies(kind, seed):
    uavs = 1 + seed % 3
    data = _random_fleet_instance(seed, uavs, FLEETS[kind](seed, uavs))
    try:
        problem = build(data)
    except InputError as error:  # a limit no sortie can fly: refused at build time
        assert "fleet." in str(error)
        pytest.skip(str(error))
    solution = solve(problem, "pdv")
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    fleet = problem.instance.fleet
    assert solution.status in ("feasible", "partial")
    assert (solution.status == "feasible") == (solution.coverage.seen ==
                                               solution.coverage.coverable)
    if solution.status == "partial":
        assert solution.coverage.unreached.targets == \
            solution.coverage.coverable - solution.coverage.seen
    for u, plan in enumerate(solution.uavs):
        assert len(plan.sorties) <= fleet.sorties
        for k, sortie in enumerate(plan.sorties):
            if fleet.endurance is not None:
                assert sortie.flight_time_s <= fleet.flight_limit * (1 + 1e-9)
            if fleet.max_length is not None:
                assert sortie.length <= fleet.max_length * (1 + 1e-9)
            if fleet.return_to_launch:
                np.testing.assert_allclose(sortie.flight[0], sortie.flight[-1], atol=1e-9)
            if k == 0 and problem.start_nodes is not None:
                np.testing.assert_array_equal(sortie.flight[0],
                                              problem.graph.xyz[problem.start_nodes[u]])
    assert solution.makespan_s == pytest.approx(report.makespan_s, rel=1e-9)
    again = solve(build(data), "pdv")
    assert [p.viewpoints.tolist() for p in again.uavs] == \
        [p.viewpoints.tolist() for p in solution.uavs]


def test_several_sorties_are_flown_when_the_endurance_asks():
    seed, uavs = 3, 1
    data = _random_fleet_instance(seed, uavs, dict(FLEETS["sorties"](seed, uavs), endurance=80))
    _, solution = run(data)
    assert len(solution.uavs[0].sorties) > 1


def test_makespan_balances_a_shared_launch_site():
    seed, uavs = 3, 3
    base = FLEETS["shared-launch-returns"](seed, uavs)
    _, by_length = run(_random_fleet_instance(seed, uavs, base))
    _, by_makespan = run(_random_fleet_instance(seed, uavs, dict(base, objective="makespan")))
    assert by_makespan.makespan_s < by_length.makespan_s
    assert sum(len(p.viewpoints) > 0 for p in by_makespan.uavs) == uavs


# --------------------------------------------------------------------------------------------
# Exactness and deadlines


def test_a_wrong_time_estimate_never_breaks_the_endurance(monkeypatch):
    """The return legs into a base that is not a launch site are ranked by the base's tree
    reversed; here those estimates are made far too low, so the greedy proposes insertions
    that break the endurance: each is confirmed with the viewpoint's own rows and dropped."""
    real = distances.DistanceOracle.site_time_rows
    problem = build(line({"return": True, "endurance": 70, "sorties": 3}))
    candidates = set(problem.candidates.graph_node.tolist())

    def optimistic(self, source):
        out, back = real(self, source)
        return (out, back * 0.2) if int(source) in candidates else (out, back)

    monkeypatch.setattr(distances.DistanceOracle, "site_time_rows", optimistic)
    solution = solve(problem, "pdv")
    assert solution.statistics["rejected_insertions"] > 0
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    assert all(s.flight_time_s <= 70 for p in solution.uavs for s in p.sorties)


def test_a_deadline_gives_a_marked_plan_within_the_limits():
    data = instances.demo()
    data["candidates"] = {"stride": 2}
    data["fleet"] = {"launch": [940, 220], "return": True, "endurance": 300, "sorties": 3,
                     "speed": {"cruise": 12, "climb": 4, "descent": 3, "capture": 2}}
    problem = build(data)
    solution = solve(problem, "pdv", time_limit=0.0)
    assert solution.status == "time_limit"
    report = verify_solution(problem.instance, solution, problem)
    assert {v.kind for v in report.violations} <= {"coverage"}
    full = solve(problem, "pdv")
    assert full.status in ("feasible", "partial")
    assert verify_solution(problem.instance, full, problem).valid
