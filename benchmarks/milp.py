"""How far the exact MILP reaches, written to ``reports/milp.md``.

Run from the repository root::

    python benchmarks/milp.py -o reports/milp.md --overwrite

Part 1 lists, from ``instances/small/optima.json`` (made by ``tcover optima``), each small
instance's proof time, root-bound gap and CP-SAT's result.  Part 2 grows generated terrains
(every flyable node a candidate; 1 and 3 UAVs, with and without cones) until the MILP no longer
proves optimality within 60 s, to find the largest instance it solves here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from tcover.formats.files import write_text_atomic
from tcover.formats.instance import parse_instance
from tcover.harness.optima import read_optima
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

#: The terrain pool: (family, seed, side, stride); sorted by candidate count when run.
POOL = [(family, seed, side, stride) for family, seed in (("hills", 3), ("undulations", 5),
                                                          ("ridges", 7))
        for side in (24, 32, 40, 48) for stride in (1, 2)]


def scaling_instance(family: str, seed: int, side: int, stride: int, uavs: int,
                     cones: bool) -> dict:
    """A ``side``×``side`` terrain of 10 m cells with outposts at fixed relative positions."""
    sensor = {"range": 80}
    if cones:
        sensor["cones"] = {"theta0_deg": 35, "theta_max_deg": 70}
    extent = (side - 1) * 10.0
    return {"format": "tcover-instance/1",
            "name": f"{family}-{side}-s{stride}-{uavs}{'c' if cones else ''}",
            "terrain": {"generator": {"family": family, "seed": seed, "rows": side, "cols": side,
                                      "relief": 80}, "cell_size": 10},
            "outposts": [{"x": 0.15 * extent, "y": 0.5 * extent, "mast": 3},
                         {"x": 0.85 * extent, "y": 0.3 * extent, "mast": 3}],
            "uavs": uavs, "flight": {"clearance": 5, "max_agl": 60, "margin": 1},
            "sensor": sensor, "candidates": {"stride": stride}}


def part_small(optima_path: Path) -> list[str]:
    records = read_optima(optima_path)
    lines = ["## The small suite (`instances/small/`)", "",
             "From `instances/small/optima.json` (`tcover optima instances/small --time-limit "
             "60`). *Root gap*: `1 - root bound / optimum`, the root bound being the LP bound "
             "after the cut loop.", "",
             "| instance | candidates | viewpoints | UAVs | cones | starts | optimum m | milp s | "
             "root gap | cut rounds | MIP solves | cpsat |",
             "|---|---:|---:|---:|:-:|:-:|---:|---:|---:|---:|---:|---|"]
    proven, times, root_gaps = 0, [], []
    for name, r in records.items():
        proven += r["certified"] and r["milp_seconds"] <= 60
        times.append(r["milp_seconds"])
        root_gaps.append(r.get("root_gap", 0.0))
        cp = r["cpsat"]
        lines.append(
            f"| {name} | {r['candidates']} | {r['milp'].get('viewpoints')} | {r['uavs']} | "
            f"{'yes' if r['cones'] else ''} | {'yes' if r['starts'] else ''} | "
            f"{r['optimum']:.2f} | {r['milp_seconds']:.2f} | {100 * r.get('root_gap', 0):.2f}% | "
            f"{r['milp'].get('cut_rounds')} | {r['milp'].get('mip_solves')} | "
            f"{cp['status']} {cp['seconds']:.1f} s |")
    zero = sum(g <= 1e-9 for g in root_gaps)
    lines += ["", f"**{proven} of {len(records)}** proven optimal within 60 s "
              f"({100 * proven / len(records):.0f}%); MILP time max {max(times):.2f} s, mean "
              f"{sum(times) / len(times):.2f} s. Root bound equal to the optimum on {zero} of "
              f"{len(records)}; mean root gap {100 * sum(root_gaps) / len(root_gaps):.2f}% (the "
              "gaps are on cone instances: partial pairs weaken the LP).", ""]
    return lines


def part_scaling(time_limit: float, failures: int = 2) -> list[str]:
    lines = ["## How large an instance the MILP proves within 60 s", "",
             "A pool of generated terrains (hills, undulations, ridges; 24² to 48² nodes of "
             "10 m; candidate stride 1 or 2; two outposts at fixed relative positions; sensor "
             "range 80 m) sorted by candidate count; each series (UAVs × cones) runs upwards "
             f"until its {failures}nd instance not proven optimal within {time_limit:g} s. "
             "*Viewpoints* are the candidates left after the reductions.", "",
             "| series | terrain | candidates | viewpoints | status | seconds | gap | "
             "root bound / best |",
             "|---|---|---:|---:|---|---:|---:|---:|"]
    largest = {}
    for uavs in (1, 3):
        for cones in (False, True):
            pool = []
            for config in POOL:
                data = scaling_instance(*config, uavs, cones)
                problem = build_problem(parse_instance(json.dumps(data)))
                pool.append((problem.candidates.count, data["name"], problem))
            pool.sort(key=lambda item: (item[0], item[1]))
            series = f"{uavs} UAV{'s' if uavs > 1 else ''}{', cones' if cones else ''}"
            failed, seen = 0, set()
            for count, name, problem in pool:
                if count in seen or count < 40:
                    continue
                seen.add(count)
                print(f"milp: {series}: {name} ({count} candidates)", file=sys.stderr,
                      flush=True)
                start = time.perf_counter()
                solution = solve(problem, "milp", time_limit=time_limit,
                                 params={"max_viewpoints": 2000})
                seconds = time.perf_counter() - start
                valid = verify_solution(problem.instance, solution, problem).complete
                stats = solution.statistics
                ratio = (stats.get("root_bound", 0) / solution.total_length
                         if solution.total_length else 1.0)
                lines.append(f"| {series} | {name} | {count} | {stats.get('viewpoints')} | "
                             f"{solution.status}{'' if valid else ' (invalid!)'} | "
                             f"{seconds:.1f} | {100 * (solution.gap or 0):.2f}% | "
                             f"{ratio:.3f} |")
                if solution.status == "optimal":
                    largest[series] = max(largest.get(series, (0, "", 0.0)),
                                          (count, name, seconds))
                else:
                    failed += 1
                    if failed >= failures:
                        break
    lines += ["", "Largest instance proven optimal within the limit:", ""]
    for series, (count, name, seconds) in largest.items():
        lines.append(f"- {series}: **{count} candidates** ({name}, {seconds:.1f} s)")
    return lines + [""]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="reports/milp.md")
    parser.add_argument("--optima", default="instances/small/optima.json")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    lines = ["# The exact MILP: what it proves and how far it reaches", "",
             "Written by `python benchmarks/milp.py -o reports/milp.md --overwrite` on this "
             "2-core machine (HiGHS is serial in its MIP search).", ""]
    lines += part_small(Path(args.optima))
    lines += part_scaling(args.time_limit)
    write_text_atomic(args.output, "\n".join(lines), overwrite=args.overwrite)
    print(f"milp: wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
