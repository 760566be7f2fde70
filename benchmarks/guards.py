"""How far the greedy guard set is from the smallest one, written to ``reports/guards.md``.

Run from the repository root::

    python benchmarks/guards.py -o reports/guards.md --overwrite

On small generated instances (12×14 nodes, every flyable node a candidate, with and without
viewing cones) it compares the greedy guard set shared by ``decoupled-a`` and ``decoupled-b``
with the exact minimum — ``decoupled-a --param guards=exact``'s cvxpy model solved by HiGHS
(:func:`solvers.shared.guards.exact_guards`), cross-checked against the same cover written for highspy
directly (:func:`solvers.shared.guards.exact_guard_count`, no reductions) — and with the greedy's
worst-case factor ``H(d)``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from solvers.shared.guards import exact_guard_count, exact_guards, greedy_bound, greedy_guards
from tcover.formats.files import write_text_atomic
from tcover.formats.instance import parse_instance
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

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
    import cvxpy  # noqa: F401 - imported before the clock starts (about a second)
    rows, ratios = [], {False: [], True: []}
    plans, shorter = [], {False: [], True: []}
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
                exact, unseen_exact, info = exact_guards(problem, cov, seconds=60.0)
                exact_s = time.perf_counter() - start
                optimum, proven = len(exact), info.optimal
                start = time.perf_counter()
                direct, direct_proven = exact_guard_count(problem, cov)
                direct_s = time.perf_counter() - start
                if proven and direct_proven:
                    assert direct == optimum, (data["name"], direct, optimum)
                bound = "" if cones else f"{greedy_bound(problem, cov):.2f}"
                ratio = len(guards) / optimum
                ratios[cones].append(ratio)
                model = f"{info.viewpoints}/{info.targets}/{info.pairs}"
                rows.append(f"| {data['name']} | {problem.candidates.count} | {cov.sum()} | "
                            f"{model} | {len(guards)} | "
                            f"{optimum}{'' if proven else ' (not proven)'} | "
                            f"{direct}{'' if direct_proven else ' (not proven)'} | "
                            f"{ratio:.2f} | {bound} | {greedy_s * 1e3:.1f} | {exact_s:.2f} | "
                            f"{direct_s:.2f} |")
                assert unseen == 0 and unseen_exact == 0 and info.method == "exact"
                # decoupled-a end to end with either guard set (the instance's 2 UAVs, seed 0,
                # default routing budget), every plan verified.
                lengths = []
                for which in ("greedy", "exact"):
                    solution = solve(problem, "decoupled-a", params={"guards": which}, seed=0)
                    report = verify_solution(problem.instance, solution, problem)
                    assert report.valid, (data["name"], which, report.violations)
                    assert solution.coverage.seen == solution.coverage.coverable
                    lengths.append(solution.total_length)
                change = lengths[1] / lengths[0] - 1
                shorter[cones].append(change)
                plans.append(f"| {data['name']} | {len(guards)} | {optimum} | {lengths[0]:.1f} | "
                             f"{lengths[1]:.1f} | {100 * change:+.1f}% |")
    lines = ["# Greedy guard set against the exact minimum", "",
             "Written by `python benchmarks/guards.py -o reports/guards.md --overwrite`. "
             "12×14 generated terrains, 10 m cells, one outpost, sensor range 60 m, every "
             "flyable node a candidate; with cones: 35°/70°, partial pairs more than 120° apart. "
             "*Greedy* is the guard set of `decoupled-a` and `decoupled-b` "
             "(`solvers/shared/guards.py`); *exact* is the minimum of `decoupled-a --param "
             "guards=exact` (`exact_guards`: a cvxpy model — boolean `y` per viewpoint, "
             "continuous `w <= y_a, y_b` per admissible partial pair — solved by HiGHS through "
             "cvxpy on `milp`'s reduced covering data, 60 s limit), its time including "
             "building the model; *highspy* is the same cover written for highspy directly "
             "without reductions (`exact_guard_count`, 60 s), a cross-check: where both prove "
             "optimality they agree (the benchmark asserts it). *model* is the reduced model's "
             "viewpoints/targets/distinct pairs. The ratio is greedy over exact. `H(d)` is the "
             "greedy's worst-case factor for plain set cover (`d` = most targets one candidate "
             "sees); it does not apply to the cone model.", "",
             "| instance | candidates | targets of S_c | model | greedy | exact | highspy | "
             "ratio | H(d) | greedy ms | exact s | highspy s |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|", *rows, "",
             f"Mean ratio without cones **{statistics.mean(ratios[False]):.3f}** (max "
             f"{max(ratios[False]):.2f}); with cones **{statistics.mean(ratios[True]):.3f}** "
             f"(max {max(ratios[True]):.2f}). Every greedy set sees all of `S_c` "
             "(checked by the tests with the verifier's reference count).", "",
             "With cones the greedy is much further from the minimum. A partial view counts "
             "`partial_weight` in the gain (the paper's rule, shared with `pdv`) whether or not "
             "an opposite view will ever complete its target, so the greedy collects candidates "
             "that see many targets from one side; the exact cover pairs opposite views "
             "deliberately.", "",
             "## decoupled-a with either guard set", "",
             "`decoupled-a` on the same instances (2 UAVs, seed 0, default routing: 200 "
             "solutions), `--param guards=greedy` (the default, the paper's) against "
             "`guards=exact`; every plan passes `tcover verify`'s rules and sees all of `S_c`. "
             "Fewer guards is not a shorter plan by itself: the minimum ignores where the "
             "guards are.", "",
             "| instance | greedy guards | exact guards | length greedy m | length exact m | "
             "change |", "|---|---:|---:|---:|---:|---:|", *plans, "",
             f"Mean change of the plan length without cones "
             f"**{100 * statistics.mean(shorter[False]):+.1f}%** (range "
             f"{100 * min(shorter[False]):+.1f}% to {100 * max(shorter[False]):+.1f}%); with cones "
             f"**{100 * statistics.mean(shorter[True]):+.1f}%** (range "
             f"{100 * min(shorter[True]):+.1f}% to {100 * max(shorter[True]):+.1f}%).", ""]
    write_text_atomic(args.output, "\n".join(lines), overwrite=args.overwrite)
    print(f"guards: wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
