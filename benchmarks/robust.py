"""The cost and the worth of robustness: robust plans against today's on the real DEMs, in
worlds drawn within the errors; figures for ``reports/robust.md``.

Run from the repository root::

    python benchmarks/robust.py --worlds 1000 -o /tmp/robust-worlds.md
    python benchmarks/robust.py --sweep -o /tmp/robust-sweep.md --plot reports/robust-cost.png

For each DEM of ``instances/real/`` and each error level it builds the instance with the errors
stated (every outpost's ``position_error`` and ``mast_error``, ``terrain.vertical_error``,
``flight.navigation_error``), solves it with pdv, verifies the plan (``tcover verify``'s rules,
timed), and draws ``--worlds`` worlds within the same bounds (``tcover risk``'s rules, seed 0)
for the robust plan and for today's plan (pdv on the instance without errors).  It prints and
writes a Markdown table: build time, flyable nodes, ``|S_c|``, length, verification, and the
share of worlds in which each plan is seen or leaves the corridor; and for each DEM's multirotor
mission variant the makespan and coverage of both plans.

With ``--sweep`` it varies one error at a time (outposts 0/25/50/100/200 m, DEM 0/2/5/10 m,
navigation 0/2/5/10 m horizontal with 0.6 of it vertical) on the real DEMs and on six
generated terrains in the style of suite45 that are not in the repository, and tabulates and
plots what robustness costs: flyable nodes, ``|S_c|`` and pdv's verified length.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import matplotlib as mpl
import numpy as np
from machine import describe

from tcover.formats.files import write_text_atomic
from tcover.formats.instance import NavigationError, parse_instance, read_instance
from tcover.model.problem import build_problem
from tcover.risk import assess_risk, stated_errors
from tcover.solve import solve
from tcover.verify import verify_solution

ROOT = Path(__file__).resolve().parent.parent
DEMS = ("jacksboro", "rmnp", "topobathy")
#: (outpost position, mast, DEM, navigation horizontal, navigation vertical) in metres.
LEVELS = {"issue": (50.0, 2.0, 3.0, 5.0, 3.0)}
#: The held-out terrains' level: their 20 m cells and 1.26 km extent make 50 m a large error.
HELD_OUT_LEVEL = (25.0, 2.0, 2.0, 3.0, 2.0)
#: Segments per world re-checked with the plain reference, and the worlds coverage is
#: measured in (seed 1).
REFERENCE_SAMPLE, COVERAGE_WORLDS = 5, 100
#: One error at a time: its name, its levels (m) and the error tuple each level makes.
SWEEP = {
    "outposts": ((0, 25, 50, 100, 200), lambda e: (e, 0.0, 0.0, 0.0, 0.0)),
    "DEM": ((0, 2, 5, 10), lambda e: (0.0, 0.0, e, 0.0, 0.0)),
    "navigation": ((0, 2, 5, 10), lambda e: (0.0, 0.0, 0.0, e, 0.6 * e)),
}
FAMILIES = ("hills", "valleys", "ridges", "undulations", "mixed", "hills")


def held_out(k: int):
    """Generated terrain ``k`` (0-5) in the style of suite45, seeded 9001 + k: not in the
    repository.  64 x 64 nodes of 20 m, relief 150 m, two outposts with 10 m masts and 600 m
    range at seeded positions, sensor range 500 m, every third node a viewpoint (at most 300)."""
    rng = np.random.default_rng(9001 + k)
    data = {"format": "tcover-instance/1", "name": f"held-out-{k + 1}-{FAMILIES[k]}", "uavs": 3,
            "terrain": {"generator": {"family": FAMILIES[k], "seed": 9001 + k, "rows": 64,
                                      "cols": 64, "relief": 150}, "cell_size": 20},
            "outposts": [{"x": float(rng.uniform(100, 1160)), "y": float(rng.uniform(100, 1160)),
                          "mast": 10, "range": 600} for _ in range(2)],
            "flight": {"clearance": 10, "max_agl": 120, "margin": 2},
            "sensor": {"range": 500}, "candidates": {"stride": 3, "max": 300}}
    return parse_instance(json.dumps(data))


def with_errors(instance, outpost: float, mast: float, dem: float, horizontal: float,
                vertical: float):
    """The instance with these errors stated."""
    outposts = tuple(dataclasses.replace(o, position_error=outpost, mast_error=mast)
                     for o in instance.outposts)
    return dataclasses.replace(
        instance, name=instance.name + "-robust", outposts=outposts,
        terrain=dataclasses.replace(instance.terrain, vertical_error=dem),
        flight=dataclasses.replace(instance.flight, navigation_error=NavigationError(
            horizontal=horizontal, vertical=vertical)), sha256=None)


def mission_row(name: str, level: tuple[float, ...]) -> dict:
    """The multirotor variant of a DEM, today and robust: pdv's verified makespan and coverage."""
    nominal = read_instance(ROOT / "instances" / "real" / f"{name}-multirotor.json")
    row = {"dem": name}
    for kind, instance in (("today", nominal), ("robust", with_errors(nominal, *level))):
        problem = build_problem(instance)
        solution = solve(problem, "pdv")
        report = verify_solution(instance, solution, problem, check_digest=False)
        row[f"{kind}_valid"] = report.valid
        row[f"{kind}_makespan_min"] = (report.makespan_s or 0.0) / 60
        row[f"{kind}_seen"] = report.seen
        row[f"{kind}_coverable"] = report.coverable
    print(row, file=sys.stderr, flush=True)
    return row


def cost_row(instance, level: tuple[float, ...]) -> dict:
    """One instance at one error level: model figures and pdv's verified length."""
    robust = with_errors(instance, *level) if any(level) else instance
    start = time.perf_counter()
    problem = build_problem(robust)
    build = time.perf_counter() - start
    solution = solve(problem, "pdv")
    report = verify_solution(robust, solution, problem, check_digest=False)
    return {"build_s": build, "flyable": int(problem.exposure.flyable.sum()),
            "coverable": problem.coverage.n_coverable, "length_km": solution.total_length / 1000,
            "valid": report.valid and report.seen == report.coverable}


def sweep(names: list[str], factors: list[str]) -> dict:
    """``{factor: {terrain: [row per level]}}`` over the real DEMs and the held-out terrains."""
    terrains = [(n, read_instance(ROOT / "instances" / "real" / f"{n}.json")) for n in names]
    terrains += [(held_out(k).name, held_out(k)) for k in range(len(FAMILIES))]
    out: dict = {}
    for factor in factors:
        levels, make = SWEEP[factor]
        out[factor] = {}
        for name, instance in terrains:
            out[factor][name] = [cost_row(instance, make(float(e))) for e in levels]
            print(factor, name, out[factor][name], file=sys.stderr, flush=True)
    return out


def mission_sweep(names: list[str], factors: list[str]) -> dict:
    """``{factor: {dem: [row per level]}}``: each DEM's multirotor variant, one error at a time:
    pdv's verified makespan and what it sees of ``S_c``."""
    out: dict = {}
    for factor in factors:
        levels, make = SWEEP[factor]
        out[factor] = {}
        for name in names:
            nominal = read_instance(ROOT / "instances" / "real" / f"{name}-multirotor.json")
            rows = []
            for e in levels:
                level = make(float(e))
                instance = with_errors(nominal, *level) if any(level) else nominal
                problem = build_problem(instance)
                solution = solve(problem, "pdv")
                report = verify_solution(instance, solution, problem, check_digest=False)
                rows.append({"makespan_min": (report.makespan_s or 0.0) / 60,
                             "seen": report.seen, "coverable": report.coverable,
                             "valid": report.valid})
            out[factor][f"{name}-multirotor"] = rows
            print(factor, name, rows, file=sys.stderr, flush=True)
    return out


def mission_sweep_table(results: dict) -> str:
    parts = []
    for factor in results:
        levels = SWEEP[factor][0]
        parts.append(f"### {factor}: the multirotor missions\n\npdv's makespan (min) / targets "
                     "seen of `|S_c|` at each level (the 25-minute multirotor reaches a part of "
                     "`S_c` from its one launch site: `reports/missions.md`); every plan verifies "
                     "robustly unless marked ✗.\n\n| mission | "
                     + " | ".join(f"{e:g} m" for e in levels) + " |\n|---|"
                     + "---:|" * len(levels))
        for name, rows in results[factor].items():
            parts[-1] += f"\n| {name} | " + " | ".join(
                f"{r['makespan_min']:.1f} / {r['seen']:,} of {r['coverable']:,}"
                f"{'' if r['valid'] else ' ✗'}" for r in rows) + " |"
    return "\n\n".join(parts) + "\n"


def sweep_table(results: dict) -> str:
    parts = []
    for factor in results:
        levels = SWEEP[factor][0]
        head = "| terrain | " + " | ".join(f"{e:g} m" for e in levels) + " |"
        parts.append(f"### {factor}\n\n`|S_c|` / pdv's length (km) / flyable nodes / build s "
                     "at each level; every plan verifies robustly unless marked ✗.\n\n" + head
                     + "\n|---|" + "---:|" * len(levels))
        for name, rows in results[factor].items():
            cells = [f"{r['coverable']:,} / {r['length_km']:.1f} / {r['flyable']:,} / "
                     f"{r['build_s']:.1f}{'' if r['valid'] else ' ✗'}" for r in rows]
            parts[-1] += f"\n| {name} | " + " | ".join(cells) + " |"
    return "\n\n".join(parts) + "\n"


def sweep_plot(results: dict, path: str) -> None:
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(results), figsize=(5 * len(results), 8), sharey="row",
                             squeeze=False)
    for c, factor in enumerate(results):
        levels = SWEEP[factor][0]
        for name, rows in results[factor].items():
            held = name.startswith("held-out")
            style = {"color": "0.6", "lw": 1} if held else {"lw": 2.2}
            label = None if held and name != next(n for n in results[factor]
                                                  if n.startswith("held-out")) else (
                "held-out terrains" if held else name)
            axes[0, c].plot(levels, [r["coverable"] / rows[0]["coverable"] for r in rows],
                            marker="o", label=label, **style)
            axes[1, c].plot(levels, [r["length_km"] / rows[0]["length_km"] for r in rows],
                            marker="o", **style)
        axes[0, c].set_title(f"{factor} error")
        axes[1, c].set_xlabel("error (m)")
    axes[0, 0].set_ylabel("|S_c| relative to no error")
    axes[1, 0].set_ylabel("pdv length relative to no error")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(nominal, level: tuple[float, ...], worlds: int) -> dict:
    name = nominal.name
    robust = with_errors(nominal, *level)
    row = {"dem": name}
    plans = {}
    for kind, instance in (("today", nominal), ("robust", robust)):
        start = time.perf_counter()
        problem = build_problem(instance)
        row[f"{kind}_build_s"] = time.perf_counter() - start
        row[f"{kind}_flyable"] = int(problem.exposure.flyable.sum())
        row[f"{kind}_coverable"] = problem.coverage.n_coverable
        solution = solve(problem, "pdv")
        start = time.perf_counter()
        report = verify_solution(instance, solution, problem, check_digest=False)
        row[f"{kind}_verify_s"] = time.perf_counter() - start
        row[f"{kind}_valid"] = report.valid and report.seen == report.coverable
        row[f"{kind}_length_km"] = solution.total_length / 1000
        plans[kind] = (solution, problem.terrain)
    errors = stated_errors(robust, plans["robust"][1])
    for kind, (solution, terrain) in plans.items():
        start = time.perf_counter()
        risk = assess_risk(nominal, terrain, solution, errors, worlds, seed=0,
                           reference_sample=REFERENCE_SAMPLE)
        row[f"{kind}_risk_s"] = time.perf_counter() - start
        row[f"{kind}_seen"] = risk.seen_worlds
        row[f"{kind}_outside"] = risk.outside_worlds
        row[f"{kind}_seen_m"] = float(risk.seen_length.mean())
        row[f"{kind}_reference"] = risk.reference_checked
        if kind == "robust":  # every error at its bound, the DEM field mostly at its bounds
            hardest = dataclasses.replace(errors, dem_sigma=2 * errors.dem_bound, extremes=True)
            edge = assess_risk(nominal, terrain, solution, hardest, worlds, seed=2)
            row["extreme_seen"], row["extreme_outside"] = edge.seen_worlds, edge.outside_worlds
        seen = assess_risk(nominal, terrain, solution, errors, COVERAGE_WORLDS, seed=1,
                           coverage=True)
        row[f"{kind}_coverage"] = float(seen.coverage.mean())
        row[f"{kind}_coverage_min"] = float(seen.coverage.min())
    print(row, file=sys.stderr, flush=True)
    return row


def table(rows: list[dict], worlds: int, level: tuple[float, ...]) -> str:
    head = (f"Errors: outposts within {level[0]:g} m, masts ±{level[1]:g} m, DEM ±{level[2]:g} m "
            f"(σ {level[2] / 2:g} m, correlation length 10 cells), navigation {level[3]:g} m "
            f"horizontal / {level[4]:g} m vertical; {worlds} worlds (seed 0); pdv.\n\n")
    lines = ["| DEM | plan | build s | flyable nodes | \\|S_c\\| | length km | verifies (robustly) "
             "| verify s | seen in worlds | left corridor | mean seen m | reference checks "
             f"| coverage kept ({COVERAGE_WORLDS} worlds: mean, worst) |",
             "|---|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        for kind in ("today", "robust"):
            lines.append(
                f"| {r['dem']} | {kind} | {r[f'{kind}_build_s']:.1f} | {r[f'{kind}_flyable']:,} "
                f"| {r[f'{kind}_coverable']:,} | {r[f'{kind}_length_km']:.1f} | "
                f"{'yes' if r[f'{kind}_valid'] else 'no'} | {r[f'{kind}_verify_s']:.1f} | "
                f"{r[f'{kind}_seen']} of {worlds} | {r[f'{kind}_outside']} of {worlds} | "
                f"{r[f'{kind}_seen_m']:.1f} | {r[f'{kind}_reference']:,} | "
                f"{r[f'{kind}_coverage']:.2%}, {r[f'{kind}_coverage_min']:.2%} |")
    lines.append("")
    lines += [f"At the bounds ({worlds} worlds, seed 2: outposts on their circles, masts at their "
              "highest, every flight vertex on its horizontal circle and at ±the vertical error, "
              "the DEM field with σ twice its bound, so mostly at ±the bound), the robust plans "
              "are seen in " + ", ".join(f"{r['dem']} {r['extreme_seen']}" for r in rows)
              + " and leave the corridor in " + ", ".join(f"{r['dem']} {r['extreme_outside']}"
                                                           for r in rows) + "."]
    return head + "\n".join(lines) + "\n"


def mission_table(rows: list[dict]) -> str:
    lines = ["| DEM (multirotor) | plan | makespan min | seen of \\|S_c\\| | verifies |",
             "|---|---|---:|---:|---|"]
    for r in rows:
        for kind in ("today", "robust"):
            lines.append(f"| {r['dem']} | {kind} | {r[f'{kind}_makespan_min']:.1f} | "
                         f"{r[f'{kind}_seen']:,} of {r[f'{kind}_coverable']:,} | "
                         f"{'yes' if r[f'{kind}_valid'] else 'no'} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", type=int, default=1000)
    parser.add_argument("--dems", default=",".join(DEMS))
    parser.add_argument("--held-out-worlds", type=int, default=0,
                        help="also the six held-out terrains, in this many worlds each")
    parser.add_argument("--sweep", action="store_true", help="the cost per error level instead")
    parser.add_argument("--missions", action="store_true",
                        help="with --sweep: the multirotor missions' makespan per level instead")
    parser.add_argument("--plot", default=None, help="with --sweep: the figure's file")
    parser.add_argument("--factors", default=",".join(SWEEP), help="with --sweep: which errors")
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    level = LEVELS["issue"]
    names = [n for n in args.dems.split(",") if n]
    if args.sweep and args.missions:
        text = (f"# The cost of robustness: missions\n\n{describe()}\n\n"
                + mission_sweep_table(mission_sweep(names, args.factors.split(","))))
    elif args.sweep:
        results = sweep(names, args.factors.split(","))
        if args.plot:
            sweep_plot(results, args.plot)
        text = f"# The cost of robustness\n\n{describe()}\n\n" + sweep_table(results)
    else:
        rows = [run(read_instance(ROOT / "instances" / "real" / f"{name}.json"), level,
                    args.worlds) for name in names]
        missions = [mission_row(name, level) for name in names]
        held = [run(held_out(k), HELD_OUT_LEVEL, args.held_out_worlds)
                for k in range(len(FAMILIES))] if args.held_out_worlds else []
        text = (f"# Robust plans on the real DEMs\n\n{describe()}\n\n"
                + table(rows, args.worlds, level) + "\n" + mission_table(missions)
                + ("" if not held else "\n## Held-out terrains\n\n"
                   + table(held, args.held_out_worlds, HELD_OUT_LEVEL)))
    write_text_atomic(args.output, text, overwrite=args.overwrite)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
