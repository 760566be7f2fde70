"""Writes the verifier's test plans (``python tests/data/verify/make.py``; see README.md here).

Each file is a plan that ``tcover verify`` must reject, for one reason the tests name.
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(ROOT))

from tcover.formats.instance import read_instance  # noqa: E402
from tcover.formats.solution import write_solution  # noqa: E402
from tcover.model.problem import build_problem  # noqa: E402
from tcover.solve import solve  # noqa: E402


def main() -> None:
    demo = build_problem(read_instance(ROOT / "instances" / "demo.json"))
    plan = solve(demo, "pdv")
    write = lambda name, sol: write_solution(sol, HERE / name, overwrite=True)  # noqa: E731

    far = [dataclasses.replace(p) for p in plan.uavs]
    flight = far[0].flight.copy()
    flight[2, 0] = 1e9  # one vertex a million kilometres east
    far[0] = dataclasses.replace(far[0], flight=flight)
    write("demo-far-vertex.solution.json", dataclasses.replace(plan, uavs=tuple(far)))
    length = plan.total_length
    write("demo-heuristic-claims-optimal.solution.json",
          dataclasses.replace(plan, status="optimal", lower_bound=length, gap=0.0))
    write("demo-bound-above-length.solution.json",
          dataclasses.replace(plan, lower_bound=10 * length, gap=-9.0, solver="milp"))
    write("demo-complete-plan-claims-infeasible.solution.json",
          dataclasses.replace(plan, status="infeasible", total_length=np.inf))

    # a 1-UAV plan on a 3-UAV instance: complete for one UAV's coverable set only
    s45 = build_problem(read_instance(ROOT / "instances" / "suite45" / "s45-03-hills-r80.json"),
                        uavs=1)
    write("s45-03-one-uav.solution.json", solve(s45, "pdv", uavs=1))

    # made by the sampled edge test of commit e2517cd: flies in view of outpost 1
    old = Path("/tmp/scratch/s45-11-pdv-old.json")
    if old.exists():
        shutil.copy(old, HERE / "s45-11-pdv-sampled-graph.solution.json")


if __name__ == "__main__":
    main()
