"""One conformance suite for every registered solver: new solvers join without new test code.

For each solver and named instance: the solution verifies by the reference rules, sees all of
``S_c``, states exactly the lengths and coverage the verifier recounts, is the same for the same
seed, honours a time limit, and reports uncoverable targets and unsupported inputs honestly.
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

import instances
from conftest import build
from tcover.deadline import Deadline
from tcover.errors import InputError
from tcover.formats.instance import parse_instance
from tcover.formats.solution import format_solution
from tcover.model import distances
from tcover.registry import get_solver, solver_names
from tcover.solve import solve
from tcover.verify import verify_solution

SOLVERS = solver_names()
#: Instances small enough for every solver, exact ones included, to finish in seconds (CP-SAT
#: proves about 30 viewpoints): the behaviours, not the scale, are under test here.
CASES = ["small-hills-25", "cones-25", "two-shadows-25", "exposed", "with-starts-25",
         "small-21-cones-starts", "robust-hills-25"]
#: Seconds past its limit (or its interrupt) a stopped solve may take here: a cap no machine
#: reaches (a stop takes well under a second; ``reports/limits.md`` measures the overrun on the
#: real DEMs), so the tests check that the solver stopped, not how fast the machine is.
CAP = 15.0


@pytest.fixture(scope="module")
def problems():
    cache = {}

    def get(name):
        if name not in cache:
            data = instances.NAMED[name]()
            cache[name] = (parse_instance(json.dumps(data)), build(data))
        return cache[name]

    return get


def _supported(solver, problem) -> bool:
    caps = get_solver(solver).capabilities
    return ((problem.instance.sensor.cones is None or caps.cones)
            and (problem.start_nodes is None or caps.starts))


def _without_timings(solution) -> str:
    data = json.loads(format_solution(solution))
    data["runtime_s"] = 0
    data["statistics"] = {k: v for k, v in data["statistics"].items() if "seconds" not in k}
    return json.dumps(data, sort_keys=True)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("solver", SOLVERS)
def test_solution_verifies_and_states_what_the_verifier_recounts(solver, case, problems):
    instance, problem = problems(case)
    if not _supported(solver, problem):
        with pytest.raises(InputError, match="does not support"):
            solve(problem, solver, seed=1)
        return
    solution = solve(problem, solver, seed=1, time_limit=60)
    assert solution.status in ("feasible", "optimal")
    report = verify_solution(instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    assert solution.coverage.seen == solution.coverage.coverable == report.coverable
    assert report.seen == solution.coverage.seen
    assert solution.coverage.uncoverable == report.uncoverable
    assert solution.coverage.targets - solution.coverage.coverable == solution.coverage.uncoverable
    assert solution.total_length == pytest.approx(report.total_length, rel=1e-12, abs=1e-9)
    for plan, flown in zip(solution.uavs, report.flown_lengths, strict=True):
        assert plan.length == pytest.approx(flown, rel=1e-12, abs=1e-9)
    if solution.lower_bound is not None:
        assert solution.lower_bound <= solution.total_length + 1e-6


@pytest.mark.parametrize("solver", SOLVERS)
def test_same_seed_same_solution(solver, problems):
    _, problem = problems("small-hills-25")
    first = solve(problem, solver, seed=7, time_limit=60)
    again = solve(build(instances.NAMED["small-hills-25"]()), solver, seed=7, time_limit=60)
    # a run a clock stopped is the machine's, not the seed's: fail as such, not as a difference
    assert "time_limit" not in (first.status, again.status), "stopped by a clock: too slow"
    assert _without_timings(first) == _without_timings(again)


@pytest.mark.parametrize("solver", SOLVERS)
def test_time_limit_is_honoured_and_marked(solver):
    data = instances.demo()
    data["candidates"] = {"stride": 2}  # 158 candidates: too many to finish in no time
    problem = build(data, uavs=2)
    start = time.perf_counter()
    solution = solve(problem, solver, seed=0, time_limit=0.0)
    elapsed = time.perf_counter() - start
    assert elapsed < CAP  # the limit plus geometry and a little overhead
    assert solution.status in ("time_limit", "feasible", "optimal")
    if solution.status == "time_limit":
        # The best plan so far: hidden and honest about what it misses.
        report = verify_solution(problem.instance, solution, problem)
        assert {v.kind for v in report.violations} <= {"coverage"}
        assert report.seen == solution.coverage.seen <= solution.coverage.coverable


@pytest.fixture(scope="module")
def demo_stride_2():
    data = instances.demo()
    data["candidates"] = {"stride": 2}
    return build(data, uavs=2)


@pytest.mark.parametrize("solver", SOLVERS)
def test_an_interrupt_stops_the_solver_with_a_marked_hidden_plan(solver, demo_stride_2):
    """Ctrl-C (here: the token interrupted from another thread, or before the solve) stops
    every solver within a second or two, with the best plan so far, marked."""
    problem = demo_stride_2
    for delay in (None, 0.3):
        token = Deadline()
        if delay is None:
            token.interrupt()
        else:
            threading.Timer(delay, token.interrupt).start()
        start = time.perf_counter()
        solution = solve(problem, solver, seed=0, deadline=token)
        elapsed = time.perf_counter() - start
        assert elapsed < (delay or 0) + CAP
        if solution.statistics.get("interrupted"):
            assert solution.status == "time_limit"
        else:  # the solver finished before the interrupt came (the plan's geometry and
            # coverage, made after it, may take longer on a loaded machine)
            assert delay is not None and solution.runtime_s < delay + 0.1
        report = verify_solution(problem.instance, solution, problem)
        assert {v.kind for v in report.violations} <= {"coverage"}
        assert report.seen == solution.coverage.seen <= solution.coverage.coverable
    assert solve(problem, "pdv", seed=0, deadline=Deadline()).status == "feasible"


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_limit_inside_the_distance_rows_still_gives_a_hidden_plan(solver, monkeypatch):
    """On a real DEM a short limit strikes while the distance rows are computed (a full row
    costs about 0.1 s on jacksboro, and pdv's bounded searches add up to seconds): here every
    search made inside the solve — full rows, bounded rows, A* point searches — is slowed down
    to 0.08 s, and the whole solve, geometry included, must still end near the limit with a
    plan that is hidden and honest.  The geometry of the plan is made after the solve's
    deadline is gone (:func:`tcover.solve.solve`) and its searches stay fast."""
    from tcover import deadline
    data = instances.demo()
    data["candidates"] = {"stride": 2}
    problem = build(data, uavs=2)
    real_dijkstra = distances.csgraph.dijkstra
    real_astar = distances.astar_distance
    slowed = []

    def slow(count: int) -> None:
        if deadline.current().limited:  # inside the solve (its limit), not its geometry
            slowed.append(count)
            time.sleep(0.08 * count)

    class SlowRows:
        @staticmethod
        def dijkstra(*args, indices, limit=None, **kwargs):
            slow(int(np.size(indices)))
            return real_dijkstra(*args, indices=indices,
                                 limit=np.inf if limit is None else limit, **kwargs)

    def slow_astar(*args):
        slow(1)
        return real_astar(*args)

    monkeypatch.setattr(distances, "csgraph", SlowRows)
    monkeypatch.setattr(distances, "astar_distance", slow_astar)
    start = time.perf_counter()
    solution = solve(problem, solver, seed=0, time_limit=0.6)
    elapsed = time.perf_counter() - start
    assert slowed  # the limit struck among slowed searches, not elsewhere
    assert elapsed < 0.6 + CAP
    assert solution.status == "time_limit"
    report = verify_solution(problem.instance, solution, problem)
    assert {v.kind for v in report.violations} <= {"coverage"}
    assert report.seen == solution.coverage.seen < solution.coverage.coverable
    if solution.lower_bound is not None:
        assert solution.lower_bound <= solution.total_length + 1e-6


@pytest.mark.parametrize("solver", SOLVERS)
def test_uncoverable_targets_are_reported_not_hidden(solver, problems):
    _, problem = problems("two-shadows-25")
    solution = solve(problem, solver, seed=0, time_limit=60)
    assert solution.statistics["uncoverable_inactive_components"] > 50
    assert solution.coverage.uncoverable >= solution.statistics["uncoverable_inactive_components"]
    _, exposed = problems("exposed")
    empty = solve(exposed, solver, seed=0, time_limit=60)
    assert empty.coverage.coverable == 0 and empty.coverage.uncoverable == 64
    assert empty.total_length == 0 and all(len(p.flight) == 0 for p in empty.uavs)


@pytest.mark.parametrize("solver", SOLVERS)
def test_every_solver_declares_itself(solver):
    s = get_solver(solver)
    assert s.name == solver and s.description
    assert isinstance(s.available(), bool)
    assert {p.name for p in s.parameters} == set(s.parameters and [p.name for p in s.parameters])


# --------------------------------------------------------------------------------------------
# The mission model (issue 12): every capability a solver declares, judged by the verifier.

#: Fleet cases: the fleet keys added to a small instance, and the capabilities they ask for.
#: ``endurance`` is a factor of the longest single-viewpoint round trip from the launch site,
#: so the limit always admits a plan: 1.6 lets every viewpoint be reached but not all in one
#: sortie; 0.8 leaves some beyond reach (a ``partial`` plan).
#: The search solvers' own clocks beyond reach (their work is bounded by iterations).
UNTIMED = {name: ["max_seconds=1000000"] for name in ("alns", "decoupled-a", "cpsat")}

FLEET_CASES = {
    "speeds": {},
    "launch-return": {"launch": "site", "return": True},
    "endurance-sorties": {"launch": "site", "return": True, "endurance": 1.6, "sorties": 4,
                          "turnaround": 30},
    "endurance-too-short": {"launch": "site", "return": True, "endurance": 0.8, "sorties": 2},
    "open-sorties": {"endurance": 1.6, "sorties": 3},
    # 1.9 of the longest trip less a reserve of 0.3 of it: every viewpoint in reach once more
    "reserve-sorties": {"launch": "site", "return": True, "endurance": 1.9, "reserve": 0.3,
                        "sorties": 4},
    "makespan": {"launch": "site", "return": True, "objective": "makespan"},
    # the same on small-hills with every error stated (docs/design.md §18)
    "robust-endurance-sorties": {"launch": "site", "return": True, "endurance": 1.6,
                                 "sorties": 4, "turnaround": 30},
}


def _fleet_instance(case: str, terrain_seed: int) -> dict:
    """small-hills (robust-hills for the ``robust-`` cases; 25 viewpoints at most) with a
    fleet: the launch site is the flyable node
    nearest the centre of the largest flight-graph component."""
    make = instances.robust_hills if case.startswith("robust-") else instances.small_hills
    data = instances.capped(make, 25)()
    data["terrain"]["generator"]["seed"] = terrain_seed
    data["name"] = f"fleet-{case}-{terrain_seed}"
    base = build(data)
    g = base.graph
    xs, ys = base.terrain.node_xy(g.node_flat)
    big = g.component == np.bincount(g.component).argmax()
    cx, cy = xs[big].mean(), ys[big].mean()
    k = np.flatnonzero(big)[np.argmin(np.hypot(xs[big] - cx, ys[big] - cy))]
    fleet = {"speed": {"cruise": 8, "climb": 3, "descent": 2, "capture": 1}}
    for key, value in FLEET_CASES[case].items():
        fleet[key] = [float(xs[k]), float(ys[k])] if value == "site" else value
    if "endurance" in fleet:
        from tcover.model.missions import single_sortie_reach

        probe = dict(data, fleet={key: v for key, v in fleet.items()
                                  if key not in ("endurance", "reserve")})
        p = build(probe)
        bases = [None] if p.start_nodes is None else [int(p.start_nodes[0])]
        _, seconds = single_sortie_reach(p, bases[0])
        finite = seconds[np.isfinite(seconds)]
        fleet["endurance"] = round(float(finite.max()) * fleet["endurance"], 1)
        if "reserve" in fleet:
            fleet["reserve"] = round(float(finite.max()) * fleet["reserve"], 1)
    data["fleet"] = fleet
    return data


@pytest.mark.parametrize("terrain_seed", [1, 5])
@pytest.mark.parametrize("case", list(FLEET_CASES))
@pytest.mark.parametrize("solver", SOLVERS)
def test_every_declared_mission_capability_gives_verified_missions(solver, case, terrain_seed):
    from tcover.solve import needed_capabilities

    data = _fleet_instance(case, terrain_seed)
    instance = parse_instance(json.dumps(data))
    caps = get_solver(solver).capabilities
    problem = build(data)
    if not all(getattr(caps, c) for c, _ in needed_capabilities(instance)):
        with pytest.raises(InputError, match="does not support"):
            solve(problem, solver, seed=0)
        return
    # no clock: a loaded machine must give the same plan (the slowest case takes seconds)
    solution = solve(problem, solver, seed=0, params=UNTIMED.get(solver, ()))
    report = verify_solution(instance, solution, problem)
    assert report.valid, [v.message for v in report.violations]
    assert solution.status in ("feasible", "optimal", "partial")
    assert (solution.status == "partial") == (solution.coverage.seen < solution.coverage.coverable)
    assert all(len(p.sorties) <= instance.fleet.sorties for p in solution.uavs)
    if case.endswith("endurance-sorties") or case == "reserve-sorties":  # in reach, not at once
        assert solution.status != "partial"
    limit = instance.fleet.flight_limit
    assert limit is None or all(s.flight_time_s <= limit * (1 + 1e-9)
                                for p in solution.uavs for s in p.sorties)
    if case == "endurance-too-short":
        assert solution.coverage.unreached.beyond_one_sortie > 0
