"""Replay: every solver gives the plans it gave when ``tests/data/replay.json`` was recorded.

A refactoring of a solver or of the model must not change a plan: this test holds each solver to
its recorded solutions on shipped instances (the paper's problem and a mission instance) and on
generated terrains that are not in ``instances/`` (with cones, start positions and a fleet).  A
change that *should* alter plans (a bug fix) re-records the file and says why in its commit::

    python tests/test_replay.py --record

The comparison is the whole solution file (routes, sorties, flight polylines, coverage, bounds,
the solver's deterministic statistics) except timings: integers and text exactly, numbers to 1e-9
relative, which allows a different processor's last-bit rounding and nothing a plan can notice.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from functools import cache

import pytest

from conftest import DATA, ROOT, build, instance_dict
from tcover.formats.instance import read_instance
from tcover.formats.solution import format_solution
from tcover.model.problem import build_problem
from tcover.solve import solve

RECORD = DATA / "replay.json"


def generated_ridges() -> dict:
    """24×24 ridges (a seed no shipped instance uses), two outposts, three UAVs."""
    return instance_dict(name="gen-ridges",
                         terrain={"generator": {"family": "ridges", "seed": 917, "rows": 24,
                                                "cols": 24, "relief": 70}, "cell_size": 15},
                         outposts=[{"x": 40, "y": 300, "mast": 4}, {"x": 330, "y": 60, "mast": 8}],
                         uavs=3, candidates={"max": 30})


def generated_cones_starts() -> dict:
    """20×18 undulations under viewing cones and a sensor range, start positions given."""
    return instance_dict(name="gen-cones-starts",
                         terrain={"generator": {"family": "undulations", "seed": 4242, "rows": 20,
                                                "cols": 18, "relief": 45}, "cell_size": [9, 11]},
                         outposts=[{"x": 80, "y": 100, "mast": 3}], uavs=2,
                         starts=[[0, 0], [150, 200]], candidates={"max": 30},
                         sensor={"range": 140, "cones": {"theta0_deg": 30, "theta_max_deg": 70}})


def generated_fleet() -> dict:
    """22×22 mixed terrain flown in sorties from one launch site, back to it, on one battery."""
    return instance_dict(name="gen-fleet",
                         terrain={"generator": {"family": "mixed", "seed": 31337, "rows": 22,
                                                "cols": 22, "relief": 50}, "cell_size": 12},
                         outposts=[{"x": 250, "y": 250, "mast": 5}], uavs=2,
                         candidates={"max": 30},
                         fleet={"speed": {"cruise": 10, "climb": 3, "descent": 2, "capture": 2},
                                "launch": [10, 10], "return": True, "endurance": 240,
                                "sorties": 3, "turnaround": 60})


GENERATED = {"gen-ridges": generated_ridges, "gen-cones-starts": generated_cones_starts,
             "gen-fleet": generated_fleet}
SHIPPED = {"demo": "instances/demo.json", "small-03-ridges": "instances/small/small-03-ridges.json",
           "s45-01-hills-r80": "instances/suite45/s45-01-hills-r80.json",
           "topobathy-multirotor": "instances/real/topobathy-multirotor.json"}

#: The search solvers' work, in iterations and solutions, kept small; their clocks set beyond
#: reach, so that a loaded machine gives the same plans (a clock that stopped a run would show
#: as a changed plan and statistics, and fail).
NEVER = "max_seconds=1000000"
QUICK = {"alns": ["iterations=150", "starts=1", NEVER], "decoupled-a": ["solutions=100", NEVER],
         "cpsat": [NEVER]}
EVERY = ("pdv", "decoupled-a", "decoupled-b", "alns", "milp", "cpsat")
HEURISTICS = ("pdv", "decoupled-a", "decoupled-b", "alns")
MISSIONS = ("pdv", "decoupled-a", "alns", "milp")
#: (instance, solvers): the exact ones where they prove an optimum in seconds.
CASES = [("demo", HEURISTICS), ("small-03-ridges", EVERY), ("s45-01-hills-r80", HEURISTICS + ("milp",)),
         ("gen-ridges", EVERY), ("gen-cones-starts", EVERY), ("gen-fleet", MISSIONS),
         ("topobathy-multirotor", ("pdv", "decoupled-a", "alns"))]
SLOW = {"topobathy-multirotor", "demo"}


@cache
def problem(name: str):
    if name in GENERATED:
        return build(GENERATED[name]())
    return build_problem(read_instance(ROOT / SHIPPED[name]))


def replayed(name: str, solver: str) -> dict:
    """The solution of ``solver`` on ``name`` as its file states it, timings left out."""
    solution = solve(problem(name), solver, params=QUICK.get(solver, ()), seed=7)
    data = json.loads(format_solution(solution))
    del data["runtime_s"]
    data["statistics"] = {k: v for k, v in data["statistics"].items() if "seconds" not in k}
    return data


def differences(recorded, now, where: str = "") -> list[str]:
    """Where ``now`` differs from ``recorded``: floats to 1e-9 relative, all else exactly."""
    if isinstance(recorded, dict) and isinstance(now, dict):
        if recorded.keys() != now.keys():
            return [f"{where}: keys {sorted(recorded)} became {sorted(now)}"]
        return [d for key in recorded for d in differences(recorded[key], now[key], f"{where}.{key}")]
    if isinstance(recorded, list) and isinstance(now, list):
        if len(recorded) != len(now):
            return [f"{where}: {len(recorded)} items became {len(now)}"]
        pairs = enumerate(zip(recorded, now, strict=True))
        return [d for k, (a, b) in pairs for d in differences(a, b, f"{where}[{k}]")]
    if isinstance(recorded, float) and isinstance(now, float | int) and not isinstance(now, bool):
        same = math.isclose(recorded, now, rel_tol=1e-9, abs_tol=1e-9)
        return [] if same else [f"{where}: {recorded!r} became {now!r}"]
    same = recorded == now and type(recorded) is type(now)
    return [] if same else [f"{where}: {recorded!r} became {now!r}"]


def _params():
    for name, solvers in CASES:
        marks = [pytest.mark.slow] if name in SLOW else []
        for solver in solvers:
            yield pytest.param(name, solver, id=f"{name}-{solver}", marks=marks)


@pytest.mark.parametrize("name, solver", list(_params()))
def test_a_solver_replays_its_recorded_plan(name, solver):
    recorded = json.loads(RECORD.read_text())[f"{name}/{solver}"]
    found = differences(recorded, replayed(name, solver))
    assert not found, f"{name}/{solver} changed its plan:\n" + "\n".join(found[:10])


def test_the_comparison_notices_a_moved_viewpoint_and_a_changed_length():
    recorded = {"uavs": [{"viewpoints": [3, 5], "length": 120.5}], "status": "feasible"}
    assert differences(recorded, recorded) == []
    assert differences(recorded, {"uavs": [{"viewpoints": [3, 6], "length": 120.5}],
                                  "status": "feasible"}) == [".uavs[0].viewpoints[1]: 5 became 6"]
    assert differences(recorded, {"uavs": [{"viewpoints": [3, 5], "length": 120.5 + 1e-6}],
                                  "status": "feasible"})
    assert not differences(recorded, {"uavs": [{"viewpoints": [3, 5], "length": 120.5 * (1 + 1e-12)}],
                                      "status": "feasible"})


def record() -> None:
    """Write every case's solution to ``tests/data/replay.json`` (atomically)."""
    plans = {}
    for name, solvers in CASES:
        for solver in solvers:
            print(f"replay: {name} / {solver}", file=sys.stderr)
            plans[f"{name}/{solver}"] = replayed(name, solver)
    fd, tmp = tempfile.mkstemp(dir=RECORD.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as out:
        json.dump(plans, out, indent=1, sort_keys=True)
        out.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, RECORD)


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_replay.py --record")
    record()
