"""The sorties left, flown while one can see more: what turns a plan cut short by a heuristic
into one cut short by the fleet's limits (``partial``), on a hand-made line and on random
fleets with sorties removed."""

from __future__ import annotations

import numpy as np
import pytest
from test_pdv_fleet import FLEETS, _random_fleet_instance

import instances
from conftest import build
from solvers.pdv import PDVSolver
from solvers.shared.sortie_fill import fill_sorties
from tcover.model.coverage import coverable_by
from tcover.model.missions import mission_plan, one_more_sortie_sees
from tcover.solver import resolve_params


def _limits_hold(problem, plan) -> bool:
    """Every sortie within the fleet's limits as the library flies it, and no UAV flying more
    sorties than allowed."""
    fleet = problem.instance.fleet
    for u, uav in enumerate(plan):
        launch = None if problem.start_nodes is None else int(problem.start_nodes[u])
        for sortie in mission_plan(problem, uav, launch).sorties:
            if fleet.endurance is not None and sortie.flight_time_s > fleet.endurance * (1 + 1e-9):
                return False
            if fleet.max_length is not None and sortie.length > fleet.max_length * (1 + 1e-9):
                return False
        if len(uav) > fleet.sorties:
            return False
    return True


def _seen(problem, plan) -> np.ndarray:
    visited = np.asarray([k for uav in plan for s in uav for k in s], dtype=np.int64)
    return coverable_by(problem.visibility, problem.candidates, visited)


def test_open_sorties_from_a_launch_site_reach_farther_one_by_one():
    """Open sorties of 40 s from the west end: the first reaches viewpoints 0 and 1 only, but
    each later sortie takes off where the last landed, so three sorties see the whole line."""
    problem = build(instances.line({"launch": [0, 10], "endurance": 40, "sorties": 3}))
    plan, added = fill_sorties(problem, [[[0, 1]]], problem.uavs)
    assert added == 2 and plan == [[[0, 1], [2], [3]]]
    assert _limits_hold(problem, plan)
    assert one_more_sortie_sees(problem, plan, problem.uavs) == 0
    assert _seen(problem, plan)[problem.coverage.coverable].all()


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
@pytest.mark.parametrize("kind", ["endurance", "sorties", "open-sorties", "max-length"])
def test_a_plan_with_sorties_removed_is_filled_within_the_limits(kind, seed):
    """pdv's plan on a random fleet (test_pdv_fleet's) with every UAV's last sortie removed:
    the fill keeps what was flown, keeps every limit, sees at least as much, and leaves no
    UAV whose next sortie could see more."""
    uavs = 1 + seed % 3
    problem = build(_random_fleet_instance(seed, uavs, FLEETS[kind](seed, uavs)))
    pdv = PDVSolver()
    result = pdv.solve(problem, uavs, resolve_params(pdv), seed, None)
    cut = [uav[:-1] for uav in result.sorties]
    plan, _ = fill_sorties(problem, cut, uavs)
    assert all(uav[:len(before)] == before for uav, before in zip(plan, cut, strict=True))
    assert _limits_hold(problem, plan)
    assert one_more_sortie_sees(problem, plan, uavs) == 0
    assert (_seen(problem, plan) >= _seen(problem, cut)).all()
