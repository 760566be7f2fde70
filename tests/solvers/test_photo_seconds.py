"""Photo seconds: every solver that times sorties counts each visited viewpoint's
``problem.photo_seconds`` beside ``speed.capture`` (docs/design.md §14.2).

Small fleet instances get non-uniform photo seconds (0, 7.5, 15 or 22.5 s a viewpoint, drawn
from a seed) and an endurance set from the single-sortie reach *with* those photos, so that the
limit binds and a solver blind to them would fill a sortie past it.  Each solver that declares
what a case needs must keep the limit on its own (``tcover.solve`` refusing its plan is a
failure here), and its own estimates — ``alns``'s split, ``decoupled-a``'s one-guard sorties,
the greedy that flies the sorties left, ``milp``'s per-stop shares — must agree with the
library's figures.  ``milp`` stays exact: on a tiny case its optimum is the brute force's.
"""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest
from test_pdv_fleet import _random_fleet_instance

from conftest import build
from solvers.alns_search.missions import Missions
from solvers.alns_search.model import SearchModel
from solvers.decoupled_a.fleet_model import fleet_model
from solvers.decoupled_a.fleet_network import build_network
from solvers.decoupled_a.fleet_routing import single_visits
from solvers.milp.fleet_data import fleet_data
from solvers.milp.model import add_distances, cover_views
from solvers.shared.cover import reduce_views
from solvers.shared.sortie_fill import _greedy_stops
from tcover.model.camera import CapturePlans
from tcover.model.coverage import SeenTracker, coverable_by
from tcover.model.missions import (
    ground_height,
    mission_plan,
    reachable_candidates,
    single_sortie_reach,
)
from tcover.registry import get_solver, solver_names
from tcover.solve import needed_capabilities, solve

#: Seconds of one photo; a viewpoint takes 0 to 3 of them.
PHOTO = 7.5
#: The fleets flown, ``(fleet, seed, candidates, complete)``: the endurance a multiple of the
#: slowest one-viewpoint sortie *with* photos (``"site"``: the launch site,
#: :func:`_launch_site`), every viewpoint in reach but sorties full; ``complete``: sorties
#: enough that the plan must see all of ``S_c`` (open sorties may run out of them).
CASES = {
    "endurance-sorties": ({"launch": "site", "return": True, "endurance": 1.6, "sorties": 6,
                           "turnaround": 30}, 2, 25, True),
    "open-sorties": ({"endurance": 1.6, "sorties": 3}, 3, 20, False),
    "makespan": ({"launch": "site", "return": True, "endurance": 1.6, "sorties": 6,
                  "objective": "makespan"}, 1, 25, True),
}
SOLVERS = solver_names()
#: The search solvers' clocks beyond reach: a loaded machine gives the same plans.
UNTIMED = {name: ["max_seconds=1000000"] for name in ("alns", "decoupled-a", "cpsat")}


def with_photos(problem, seed: int):
    """``problem`` with a camera's capture plans: 0 to 3 photos of :data:`PHOTO` seconds at
    each candidate, drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    secs = rng.integers(0, 4, problem.candidates.count) * PHOTO
    problem.captures = CapturePlans(photos=tuple(np.zeros((int(k), 2)) for k in secs / PHOTO),
                                    photo_seconds=secs.astype(float))
    return problem


def _launch_site(data: dict) -> list[float]:
    """The flyable node nearest the centre of the largest flight-graph component (x, y)."""
    base = build(data)
    g = base.graph
    xs, ys = base.terrain.node_xy(g.node_flat)
    big = g.component == np.bincount(g.component).argmax()
    k = np.flatnonzero(big)[np.argmin(np.hypot(xs[big] - xs[big].mean(),
                                               ys[big] - ys[big].mean()))]
    return [float(xs[k]), float(ys[k])]


def photo_instance(fleet: dict, seed: int, most: int = 25, uavs: int = 2):
    """A random fleet instance of ``test_pdv_fleet`` (``most`` candidates, a 50 m sensor range:
    a dozen viewpoints or more to see ``S_c``) with ``fleet`` and photo seconds from ``seed``;
    its ``endurance`` (a factor) times the slowest one-viewpoint sortie with the photos."""
    data = _random_fleet_instance(seed, uavs, {})
    data["name"] = f"photos-{seed}-{most}"
    data["candidates"] = {"max": most}
    data["sensor"] = {"range": 50}
    fleet = dict(fleet, speed=data["fleet"]["speed"])
    if fleet.get("launch") == "site":
        fleet["launch"] = _launch_site(data)
    probe = with_photos(build(dict(data, fleet={k: v for k, v in fleet.items()
                                                if k != "endurance"})), seed)
    base = None if probe.start_nodes is None else int(probe.start_nodes[0])
    _, seconds = single_sortie_reach(probe, base)
    fleet["endurance"] = round(float(seconds[np.isfinite(seconds)].max()) * fleet["endurance"], 1)
    data["fleet"] = fleet
    problem = with_photos(build(data), seed)
    assert problem.candidates.count == probe.candidates.count
    return problem


def _bases(problem) -> list[int | None]:
    return [None] if problem.start_nodes is None else sorted({int(s) for s in problem.start_nodes})


def _all_in_reach(problem) -> bool:
    reach = np.zeros(problem.candidates.count, dtype=bool)
    for base in _bases(problem):
        reach |= reachable_candidates(problem, base)
    return bool(reach[np.isin(problem.candidates.component,
                              problem.coverage.active_components)].all())


def _declares(solver: str, problem) -> bool:
    caps = get_solver(solver).capabilities
    return all(getattr(caps, c) for c, _ in needed_capabilities(problem.instance))


def _sorties(solution, problem) -> list[list[list[int]]]:
    """The solution's sorties as candidate indices per UAV (its viewpoints' positions)."""
    where = {tuple(p): k for k, p in enumerate(problem.candidates.xyz.tolist())}
    return [[[where[tuple(v)] for v in s.viewpoints.tolist()] for s in p.sorties]
            for p in solution.uavs]


@pytest.fixture(scope="module")
def problems():
    cache = {}

    def get(case: str):
        if case not in cache:
            fleet, seed, most, _ = CASES[case]
            cache[case] = photo_instance(fleet, seed, most)
        return cache[case]

    return get


# --------------------------------------------------------------------------------------------
# Every solver keeps the limit with the photos counted


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("solver", SOLVERS)
def test_every_solver_keeps_the_endurance_with_photo_seconds(solver, case, problems):
    problem = problems(case)
    if not _declares(solver, problem):
        pytest.skip(f"{solver} does not declare {case}")
    assert problem.photo_seconds.std() > 0  # non-uniform
    solution = solve(problem, solver, seed=0, params=UNTIMED.get(solver, ()))  # no SolverError
    limit = problem.rules.flight_limit
    times = [s.flight_time_s for p in solution.uavs for s in p.sorties]
    assert times and max(times) <= limit * (1 + 1e-9)
    assert max(times) > 0.9 * limit  # the limit binds: sorties are full
    if CASES[case][3] and _all_in_reach(problem):
        assert solution.status != "partial"


# --------------------------------------------------------------------------------------------
# The solvers' own estimates agree with the library's


def test_alns_splits_time_sorties_with_their_photos(problems):
    """``alns``'s split (one sortie per route) times each of ``pdv``'s sorties as the library
    flies it, photos included."""
    problem = problems("endurance-sorties")
    model = SearchModel.from_problem(problem, problem.uavs)
    m = Missions(problem, model)
    m.most = 1  # the route is one sortie: its time, or None when it breaks a limit
    solution = solve(problem, "pdv", seed=0)
    checked = 0
    for u, (uav, plan) in enumerate(zip(_sorties(solution, problem), solution.uavs,
                                        strict=True)):
        for stops, sortie in zip(uav, plan.sorties, strict=True):
            got = m.split(u, model.local(stops))
            assert got is not None
            assert got[0] == pytest.approx(sortie.flight_time_s, rel=1e-9)
            checked += problem.photo_seconds[stops].sum() > 0
    assert checked


def test_decoupled_a_single_guard_sorties_agree_with_the_library_reach():
    """Endurance below the slowest one-viewpoint sortie with photos: the guards
    ``decoupled-a`` can fly alone are the library's reach (to a millisecond's rounding)."""
    fleet = {"launch": "site", "return": True, "endurance": 0.85, "sorties": 2}
    problem = photo_instance(fleet, 2)
    base = int(problem.start_nodes[0])
    comp = problem.graph.component_of(base)
    guards = np.flatnonzero(problem.candidates.component == comp).tolist()
    model = fleet_model(problem, guards, problem.uavs)
    fits = single_visits(model, build_network(model))
    _, seconds = single_sortie_reach(problem, base)
    seconds = seconds[model.guards]
    limit = problem.rules.flight_limit
    blind = seconds - problem.photo_seconds[model.guards]
    assert ((blind <= limit) & (seconds > limit)).any()  # a photo-blind check would differ
    assert not fits[seconds > limit].any()
    assert fits[seconds <= limit - 0.01].all()


def test_the_sorties_left_are_filled_within_the_limit_with_photos():
    """The greedy that flies the sorties left (:mod:`solvers.shared.sortie_fill`) builds
    sorties that keep the limit as the library flies them: it needs to drop no stop."""
    problem = photo_instance({"endurance": 1.3, "sorties": 3}, 3)
    coverage = problem.coverage_for(problem.uavs)
    checked = 0
    for takeoff in [None] + problem.candidates.graph_node[:25:6].tolist():
        tracker = SeenTracker(problem.visibility, problem.candidates, coverage.coverable, 1.0)
        pool = (tracker.gain > 0) & reachable_candidates(problem, takeoff)
        stops = _greedy_stops(problem, takeoff, tracker, pool)
        if takeoff is not None and stops:
            # a sortie from a node: its take-off there, as the next sortie of an open plan
            at = int(np.flatnonzero(problem.candidates.graph_node == takeoff)[0])
            flown = mission_plan(problem, [[at], stops], None).sorties[-1]
        else:
            flown = mission_plan(problem, [stops], None).sorties[0]
        assert flown.flight_time_s <= problem.rules.flight_limit * (1 + 1e-9)
        checked += len(stops) > 1
    assert checked


def test_milp_stop_shares_are_the_capture_and_the_photos():
    """``milp``'s time resource charges each stop its capture and its own photo seconds, as
    :func:`tcover.model.fleet.sortie_time` counts them."""
    problem = photo_instance({"launch": "site", "return": True, "endurance": 1.6,
                              "sorties": 2}, 1)
    data = add_distances(problem, reduce_views(problem, *cover_views(problem, problem.uavs)))
    (res,) = fleet_data(problem, data, problem.uavs).resources
    assert res.name == "time"
    np.testing.assert_array_equal(res.stop, problem.rules.speed.capture
                                  + problem.photo_seconds[data.cand])


# --------------------------------------------------------------------------------------------
# milp stays exact


def _brute_force_length(problem) -> tuple[float, list[list[int]]]:
    """The shortest plan of one UAV, its sorties closed tours from its launch site within the
    endurance and at most ``fleet.sorties`` of them, that sees all of ``S_c``: every subset's
    every order (legs as the oracle's rows, photos per stop), then the best partition."""
    fleet, speed, oracle = problem.rules, problem.rules.speed, problem.distances
    site = int(problem.start_nodes[0])
    cands = np.flatnonzero(problem.candidates.component == problem.graph.component_of(site))
    nodes = problem.candidates.graph_node
    rise = max(float(problem.graph.xyz[site, 2]) - ground_height(problem, site), 0.0)
    out, back = oracle.site_time_rows(site)
    home = oracle.site_row(site)
    rows = {int(k): (oracle.site_row(int(nodes[k])), oracle.site_time_rows(int(nodes[k]))[0])
            for k in cands}
    fixed = rise / speed.climb + rise / speed.descent
    limit = fleet.flight_limit * (1 + 1e-9)
    tours: dict[frozenset, tuple[float, tuple]] = {}
    for size in range(1, len(cands) + 1):
        for subset in itertools.combinations(cands.tolist(), size):
            best = (np.inf, ())
            for order in itertools.permutations(subset):
                metres = home[order[0]] + home[order[-1]]
                secs = fixed + out[order[0]] + back[order[-1]]
                for a, b in itertools.pairwise(order):
                    metres += rows[a][0][b]
                    secs += rows[a][1][b]
                secs += size * speed.capture + problem.photo_seconds[list(order)].sum()
                if secs <= limit and metres < best[0]:
                    best = (metres, order)
            if np.isfinite(best[0]):
                tours[frozenset(subset)] = best
    coverage = problem.coverage_for(1)
    need = int(coverage.coverable.sum())
    plans = {frozenset(): (0.0, [])}
    for _ in range(fleet.sorties):  # one more sortie on every plan so far
        for done, (metres, sorties) in list(plans.items()):
            for subset, (m, order) in tours.items():
                key = done | subset
                if not done & subset and metres + m < plans.get(key, (np.inf,))[0]:
                    plans[key] = (metres + m, sorties + [list(order)])
    full = [(m, s) for key, (m, s) in plans.items() if key and int(
        (coverable_by(problem.visibility, problem.candidates, np.array(sorted(key)))
         & coverage.coverable).sum()) == need]
    return min(full, key=lambda x: x[0])


def test_milp_is_exact_with_photo_seconds():
    """Six viewpoints, one UAV, sorties back to the launch site within an endurance the
    photos make binding: ``milp``'s optimum is the brute force's, within the limits."""
    fleet = {"launch": "site", "return": True, "endurance": 1.3, "sorties": 4}
    problem = photo_instance(fleet, 6, most=8, uavs=1)
    assert problem.candidates.count <= 8
    length, sorties = _brute_force_length(problem)
    flown = mission_plan(problem, sorties, int(problem.start_nodes[0]))
    assert flown.length == pytest.approx(length, rel=1e-9)
    assert all(s.flight_time_s <= problem.rules.flight_limit * (1 + 1e-9)
               for s in flown.sorties)
    assert len(sorties) > 1  # the limit binds
    blind = copy.copy(problem)  # the photo-blind optimum is shorter: it breaks the limit
    blind.captures = CapturePlans(photos=problem.captures.photos,
                                  photo_seconds=np.zeros(problem.candidates.count))
    assert _brute_force_length(blind)[0] < length - 1e-6
    solution = solve(problem, "milp", seed=0)
    assert solution.status == "optimal"
    assert solution.total_length == pytest.approx(length, rel=1e-6)
    assert all(s.flight_time_s <= problem.rules.flight_limit * (1 + 1e-9)
               for p in solution.uavs for s in p.sorties)
    for name in ("pdv", "alns", "decoupled-a"):  # no heuristic beats the exact optimum
        assert solution.total_length <= solve(problem, name, seed=0,
                                              params=UNTIMED.get(name, ())).total_length + 1e-6
