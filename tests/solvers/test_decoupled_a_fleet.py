"""decoupled-a on fleet instances (issue 12): sorties, endurance, launch sites, the makespan.

Hand-made cases with known answers on a flat strip (viewpoints in a line, nothing hidden from
an outpost: there is none), every capability on small random instances, the model's integer
times against the library's exact ones, and deadlines.  The verifier judges every plan.
"""

from __future__ import annotations

import functools
import itertools
import json
import time

import numpy as np
import pytest

import instances
from conftest import build, instance_dict
from solvers.decoupled_a.fleet_model import fleet_model
from solvers.decoupled_a.fleet_network import build_network, decode_routes
from solvers.decoupled_a.fleet_routing import greedy_fleet, route_fleet
from solvers.shared.guards import greedy_guards
from tcover.formats.instance import parse_instance
from tcover.formats.solution import format_solution
from tcover.model import distances
from tcover.model.missions import mission_plan, reachable_candidates, single_sortie_reach
from tcover.solve import solve
from tcover.verify import verify_solution

#: Fewer solutions than the default: these instances are small.
FAST = {"solutions": 60}
SPEED = {"cruise": 10, "climb": 2, "descent": 2, "capture": 30}


def strip(fleet: dict, uavs: int = 1, cols: int = 41) -> dict:
    """A flat strip of 3 × ``cols`` nodes 10 m apart, no outpost, a 60 m sensor: the guards lie
    in a line, about one per 120 m."""
    data = instance_dict(name="strip", terrain={"heights": np.zeros((3, cols)).tolist(),
                                                "cell_size": 10},
                         outposts=[], uavs=uavs, flight={"clearance": 5, "max_agl": 20,
                                                         "margin": 1},
                         sensor={"range": 60})
    data["fleet"] = {"speed": SPEED, **fleet}
    return data


def solved(data: dict, seed: int = 0, **params):
    """Build, solve with decoupled-a, verify; the problem and solution."""
    problem = build(data)
    solution = solve(problem, "decoupled-a", seed=seed, params={**FAST, **params},
                     time_limit=60)
    report = verify_solution(parse_instance(json.dumps(data)), solution, problem)
    assert report.valid, [v.message for v in report.violations]
    # stopped by max_seconds or the limit, the plan would be the machine's: fail as such
    assert solution.status != "time_limit", "stopped by a clock: the machine is too slow"
    assert (solution.status == "partial") == (solution.coverage.seen
                                              < solution.coverage.coverable)
    return problem, solution


def sortie_counts(solution) -> list[int]:
    return [len(plan.sorties) for plan in solution.uavs]


# --------------------------------------------------------------------------------------------
# Known answers


def test_endurance_forces_exactly_two_sorties_on_a_line():
    fleet = {"launch": [0, 10], "return": True, "sorties": 3}
    problem, one = solved(strip(fleet))
    assert one.status == "feasible" and sortie_counts(one) == [1]
    n = one.viewpoint_count
    assert n >= 3
    # One sortie flies to the far end and back; the time left over is the captures.  Room for
    # half the captures (and a little): one sortie cannot hold them all, two can.
    travel = one.uavs[0].flight_time_s - n * SPEED["capture"]
    endurance = round(travel + -(-n // 2) * SPEED["capture"] + 1.0, 1)
    _, two = solved(strip({**fleet, "endurance": endurance}))
    assert two.status == "feasible"
    assert sortie_counts(two) == [2]
    assert all(s.flight_time_s <= endurance for s in two.uavs[0].sorties)
    assert sorted(len(s.viewpoints) for s in two.uavs[0].sorties) == [n // 2, -(-n // 2)]
    # Every sortie takes off and lands at the launch site.
    site = problem.graph.xyz[problem.start_nodes[0]]
    for sortie in two.uavs[0].sorties:
        assert np.allclose(sortie.flight[0], site) and np.allclose(sortie.flight[-1], site)


def test_two_uavs_sharing_a_launch_site_split_the_work_under_makespan():
    fleet = {"launch": [200, 10], "return": True}  # the middle of the strip
    _, by_length = solved(strip(fleet, uavs=2))
    _, by_makespan = solved(strip({**fleet, "objective": "makespan"}, uavs=2))
    assert by_makespan.status == "feasible"
    assert all(n >= 1 for n in sortie_counts(by_makespan))  # both fly
    alone = sum(p.flight_time_s for p in by_length.uavs)  # the work, flown by one
    assert by_makespan.makespan_s < 0.75 * alone
    assert by_makespan.makespan_s <= by_length.makespan_s + 1e-9
    # The split is one side each: no viewpoint is flown twice, and the lengths are close.
    times = sorted(p.flight_time_s for p in by_makespan.uavs)
    assert times[0] > 0.5 * times[1]


def test_an_endurance_too_short_for_a_viewpoint_leaves_it_unreached_and_says_so():
    fleet = {"launch": [0, 10], "return": True, "sorties": 4}
    problem, full = solved(strip(fleet))
    # Enough for the near viewpoints, not for a round trip to the far end of the strip.
    far = float(full.uavs[0].flight_time_s - (full.viewpoint_count - 1) * SPEED["capture"])
    data = strip({**fleet, "endurance": round(0.6 * far, 1)})
    short = build(data)
    reach = reachable_candidates(short, int(short.start_nodes[0]))
    assert reach.any() and not reach.all()
    _, solution = solved(data)
    assert solution.status == "partial"
    unreached = solution.coverage.unreached
    assert unreached is not None and unreached.beyond_one_sortie > 0
    assert unreached.targets == solution.coverage.coverable - solution.coverage.seen
    assert solution.statistics["candidates_beyond_one_sortie"] > 0
    assert len(solution.uavs[0].sorties) >= 1


def test_open_sorties_take_off_where_the_last_one_landed():
    _, solution = solved(strip({"endurance": 100.0, "sorties": 4}))
    sorties = solution.uavs[0].sorties
    assert solution.status == "feasible" and len(sorties) >= 2
    for a, b in itertools.pairwise(sorties):
        assert np.allclose(a.flight[-1], b.flight[0])


def test_return_without_launch_sites_closes_every_sortie_at_the_base_viewpoint():
    _, solution = solved(strip({"return": True, "endurance": 150.0, "sorties": 4}))
    sorties = solution.uavs[0].sorties
    assert len(sorties) >= 2
    base = sorties[0].viewpoints[0]
    for s in sorties:
        assert np.allclose(s.flight[0], base) and np.allclose(s.flight[-1], base)


# --------------------------------------------------------------------------------------------
# Every capability on small random instances


@functools.cache
def _random_site(seed: int) -> tuple[float, float]:
    """small-hills (25 viewpoints at most, terrain ``seed``, two UAVs) and the flyable node
    nearest the centre of its largest flight-graph component."""
    base = build(_random_data(seed))
    g = base.graph
    xs, ys = base.terrain.node_xy(g.node_flat)
    big = g.component == np.bincount(g.component).argmax()
    k = np.flatnonzero(big)[np.argmin(np.hypot(xs[big] - xs[big].mean(),
                                               ys[big] - ys[big].mean()))]
    return float(xs[k]), float(ys[k])


def _random_data(seed: int) -> dict:
    data = instances.capped(instances.small_hills, 25)()
    data["terrain"]["generator"]["seed"] = seed
    data["uavs"] = 2
    data["name"] = f"random-{seed}"
    return data


@functools.cache
def _longest_single_sortie(seed: int, launch: bool, back: bool) -> tuple[float, float]:
    """The longest one-viewpoint sortie's length and time (the limits are set from them)."""
    probe = build(_random_data(seed) | {"fleet": _random_fleet_keys(seed, launch, back)})
    start = None if probe.start_nodes is None else int(probe.start_nodes[0])
    length, seconds = single_sortie_reach(probe, start)
    return float(length[np.isfinite(length)].max()), float(seconds[np.isfinite(seconds)].max())


def _random_fleet_keys(seed: int, launch: bool, back: bool) -> dict:
    fleet = {"speed": {"cruise": 8, "climb": 3, "descent": 2, "capture": 1}, "return": back,
             "turnaround": 20}
    if launch:
        fleet["launch"] = list(_random_site(seed))
    return fleet


def _random_fleet(seed: int, launch: bool, back: bool, limit: str, sorties: int,
                  objective: str) -> dict:
    """A random small instance with a fleet: limits 1.3 times the longest one-viewpoint
    sortie, so every viewpoint can be reached but several sorties may be needed."""
    fleet = _random_fleet_keys(seed, launch, back) | {"sorties": sorties,
                                                       "objective": objective}
    length, seconds = _longest_single_sortie(seed, launch, back)
    if limit == "endurance":
        fleet["endurance"] = round(seconds * 1.3, 1)
    elif limit == "max_length":
        fleet["max_length"] = round(max(length * 1.3, 50.0), 1)
    return _random_data(seed) | {"fleet": fleet}


#: Every combination on one terrain; the several-sorties endurance cases on a second.
CASES = [(seed, launch, back, limit, sorties, objective)
         for seed, (launch, back), limit, sorties, objective in itertools.product(
             [2, 7], [(True, True), (True, False), (False, True), (False, False)],
             ["endurance", "max_length", "none"], [1, 3], ["length", "makespan"])
         if not (limit == "none" and sorties == 3)
         and (seed == 2 or (limit == "endurance" and sorties == 3))]


@pytest.mark.parametrize("seed,launch,back,limit,sorties,objective", CASES)
def test_every_capability_verifies_on_random_instances(seed, launch, back, limit, sorties,
                                                       objective):
    data = _random_fleet(seed, launch, back, limit, sorties, objective)
    problem, solution = solved(data)
    assert solution.status in ("feasible", "partial")
    assert all(n <= sorties for n in sortie_counts(solution))
    # The greedy first solution is one the routing model accepts.
    assert solution.statistics.get("routing_first_solution", "greedy sorties") == \
        "greedy sorties"
    if launch:
        site = problem.graph.xyz[problem.start_nodes[0]]
        for plan in solution.uavs:
            for s in plan.sorties[:1]:
                assert np.allclose(s.flight[0], site)


def test_the_model_times_bound_the_library_times_from_above():
    """Each sortie's time and length as the routing model adds them up (integers rounded up)
    is at least what the library computes for it, and within a millisecond per arc."""
    data = _random_fleet(7, True, True, "endurance", 3, "makespan")
    problem = build(data)
    cov = problem.coverage
    guards, _ = greedy_guards(problem, cov.coverable,
                              np.isin(problem.candidates.component, cov.active_components))
    model = fleet_model(problem, guards, problem.uavs)
    net = build_network(model)
    routes, _ = route_fleet(model, net, solutions=30, initial=greedy_fleet(model, net))
    sorties = decode_routes(model, net, problem.uavs, routes)
    checked = 0
    for v, route in enumerate(routes):
        nodes = [net.start[v], *route, net.end[v]]
        per_sortie, t, m, arcs = [], 0, 0, 0
        for a, b in itertools.pairwise(nodes):
            if net.is_landing(b) or b == net.end[v]:
                t += net.time_ms[a, b]
                m += net.length_mm[a, b]
                per_sortie.append((t, m, arcs + 1))
                t, m, arcs = 0, 0, 0
            elif not net.is_landing(a):
                t += net.time_ms[a, b]
                m += net.length_mm[a, b]
                arcs += 1
        flown = [s for s in per_sortie if s[2] > 1]  # empty sorties fly nothing
        plan = mission_plan(problem, sorties[model.vehicles[v].uav],
                            int(problem.start_nodes[model.vehicles[v].uav]))
        assert len(flown) == len(plan.sorties)
        for (t, m, arcs), sortie in zip(flown, plan.sorties, strict=True):
            assert t / 1000 >= sortie.flight_time_s - 1e-9
            assert t / 1000 <= sortie.flight_time_s + arcs * 1e-3 + 1e-9
            assert m / 1000 >= sortie.length - 1e-6
            assert sortie.flight_time_s <= model.endurance
            checked += 1
    assert checked >= 2


def test_a_viewpoint_on_the_launch_node_is_handled_exactly():
    data = strip({"return": True, "endurance": 200.0, "sorties": 3})
    problem = build(data)
    x, y, _ = problem.candidates.xyz[0]
    data["fleet"]["launch"] = [float(x), float(y)]
    data["flight"]["levels"] = 1
    problem, solution = solved(data)
    assert problem.start_nodes[0] in set(problem.candidates.graph_node.tolist())
    assert solution.status == "feasible"


# --------------------------------------------------------------------------------------------
# Search, determinism, deadlines


def test_same_seed_same_fleet_solution():
    data = _random_fleet(2, True, True, "endurance", 3, "makespan")

    def text(solution):
        d = json.loads(format_solution(solution))
        d["runtime_s"] = 0
        d["statistics"] = {k: v for k, v in d["statistics"].items() if "seconds" not in k}
        return json.dumps(d, sort_keys=True)

    assert text(solved(data, seed=3)[1]) == text(solved(data, seed=3)[1])


def test_greedy_sorties_keep_every_limit():
    data = strip({"launch": [0, 10], "return": True, "endurance": 200.0, "sorties": 3})
    problem = build(data)
    cov = problem.coverage
    guards, _ = greedy_guards(problem, cov.coverable, np.ones(problem.candidates.count, bool))
    model = fleet_model(problem, guards, 1)
    net = build_network(model)
    sorties = decode_routes(model, net, 1, greedy_fleet(model, net))
    plan = mission_plan(problem, sorties[0], int(problem.start_nodes[0]))
    assert 2 <= len(plan.sorties) <= 3
    assert all(s.flight_time_s <= 200.0 for s in plan.sorties)


@pytest.mark.parametrize("limit", [0.0, 0.3])
def test_a_deadline_gives_a_plan_within_the_limits(limit, monkeypatch):
    data = instances.demo()
    data["candidates"] = {"stride": 2}
    data["fleet"] = {"speed": {"cruise": 12, "climb": 4, "descent": 3, "capture": 2},
                     "launch": [940, 220], "return": True, "endurance": 300, "sorties": 3}
    problem = build(data)
    real = distances.csgraph.dijkstra

    class SlowRows:  # about 0.1 s per row, as on a real DEM
        @staticmethod
        def dijkstra(*args, indices, limit=None, **kwargs):
            if limit is None:
                time.sleep(0.05 * np.size(indices))
            return real(*args, indices=indices, limit=np.inf if limit is None else limit,
                        **kwargs)

    monkeypatch.setattr(distances, "csgraph", SlowRows)
    solution = solve(problem, "decoupled-a", seed=0, time_limit=limit)
    assert solution.status == "time_limit"
    report = verify_solution(problem.instance, solution, problem)
    assert {v.kind for v in report.violations} <= {"coverage"}
    assert all(s.flight_time_s <= 300 for p in solution.uavs for s in p.sorties)
