"""How far the greedy guard set is from the smallest one, written to ``reports/guards.md``.

Run from the repository root::

    python benchmarks/guards.py -o reports/guards.md --overwrite

On small generated instances (12×14 nodes, every flyable node a candidate, with and without
viewing cones) it compares the greedy guard set shared by ``decoupled-a`` and ``decoupled-b``
with the exact minimum (HiGHS), and with the greedy's worst-case factor ``H(d)``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from solvers.guards import exact_guard_count, greedy_bound, greedy_guards
from tcover.files import write_text_atomic
from tcover.instance import parse_instance
from tcover.problem import build_problem

FAMILIES = ("hills", "valleys", "ridges", "flat", "undulations")


def small_instance(family: str, seed: int, cones: bool) -> dict:
    sensor = {"range": 60}
    if cones:
        sensor["cones"] = {"theta0_deg": 35, "theta_max_deg": 70}
    return {"format": "tcover-instance/1", "name": f"{family}-{seed}{'-cones' if cones else ''}",
            "terrain": {"generator": {"family": family, "seed": seed, "rows": 12, "cols": 14,
                                      "relief": 50}, "cell_size": 10},
            "outposts": [{"x": 10, "y": 60, "mast": 4}], "uavs": 2,
            "flight": {"clearance": 5, "max_agl": 80, "margin": 1}, "sensor": sensor}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="reports/guards.md")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    rows, ratios = [], {False: [], True: []}
    for cones in (False, True):
        for family in FAMILIES:
            for seed in (1, 2):
                data = small_instance(family, seed, cones)
                print(f"guards: {data['name']}", file=sys.stderr, flush=True)
                problem = build_problem(parse_instance(json.dumps(data)))
                cov = problem.coverage.coverable
                start = time.perf_counter()
                guards, unseen = greedy_guards(problem, cov)
                greedy_s = time.perf_counter() - start
                start = time.perf_counter()
                optimum, proven = exact_guard_count(problem, cov)
                exact_s = time.perf_counter() - start
                bound = "" if cones else f"{greedy_bound(problem, cov):.2f}"
                ratio = len(guards) / optimum
                ratios[cones].append(ratio)
                rows.append(f"| {data['name']} | {problem.candidates.count} | {cov.sum()} | "
                            f"{len(guards)} | {optimum}{'' if proven else ' (not proven)'} | "
                            f"{ratio:.2f} | {bound} | {greedy_s * 1e3:.1f} | {exact_s:.2f} |")
                assert unseen == 0
    lines = ["# Greedy guard set against the exact minimum", "",
             "Written by `python benchmarks/guards.py -o reports/guards.md --overwrite`. "
             "12×14 generated terrains, 10 m cells, one outpost, sensor range 60 m, every "
             "flyable node a candidate; with cones: 35°/70°, partial pairs more than 120° apart. "
             "*Greedy* is the guard set of `decoupled-a` and `decoupled-b` "
             "(`solvers/guards.py`); *exact* is HiGHS's proven minimum (with cones, partial "
             "pairs as pair variables). `H(d)` is the greedy's worst-case factor for plain set "
             "cover (`d` = most targets one candidate sees); it does not apply to the cone "
             "model.", "",
             "| instance | candidates | targets of S_c | greedy | exact | ratio | H(d) | "
             "greedy ms | exact s |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|", *rows, "",
             f"Mean ratio without cones **{statistics.mean(ratios[False]):.3f}** (max "
             f"{max(ratios[False]):.2f}); with cones **{statistics.mean(ratios[True]):.3f}** "
             f"(max {max(ratios[True]):.2f}). Every greedy set sees all of `S_c` "
             "(checked by the tests with the verifier's reference count).", "",
             "With cones the greedy is much further from the minimum. A partial view counts "
             "`partial_weight` in the gain (the paper's rule, shared with `pdv`) whether or not "
             "an opposite view will ever complete its target, so the greedy collects candidates "
             "that see many targets from one side; the exact cover pairs opposite views "
             "deliberately.", ""]
    write_text_atomic(args.output, "\n".join(lines), overwrite=args.overwrite)
    print(f"guards: wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
