"""What a planner would fly: the real DEMs' mission variants, per solver, written to
``reports/missions.md``.

Run from the repository root::

    python benchmarks/missions.py -o reports/missions.md --overwrite

For each DEM of ``instances/real/`` (jacksboro, rmnp, topobathy) it solves the paper-style
instance (open paths, one per UAV, no limits) and its two mission variants (a multirotor and a
fixed wing: ``instances/real/README.md``) with every registered solver that supports what the
variant asks for and is not exact (the exact solvers do not scale to these DEMs), verifies every
plan with ``tcover verify``'s rules, and tabulates per plan: sorties per UAV, total length, each
UAV's time from first take-off to last landing, the makespan, coverage and what is left
unreached. The paper-style plan is timed at the multirotor's speeds, as one sortie per UAV, to
show what flying it would take.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time
from pathlib import Path

from tcover.formats.files import write_text_atomic
from tcover.formats.fleet import Fleet
from tcover.formats.instance import read_instance
from tcover.model.problem import build_problem
from tcover.registry import get_solver, solver_names
from tcover.solve import needed_capabilities, solve
from tcover.verify import verify_solution

ROOT = Path(__file__).resolve().parent.parent
DEMS = ("jacksboro", "rmnp", "topobathy")
VARIANTS = ("paper", "multirotor", "fixedwing")


def clock(seconds: float | None) -> str:
    if seconds is None:
        return "—"
    whole = int(round(seconds))
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def variant_instance(dem: str, variant: str):
    """The instance to plan: a mission variant, or the paper-style one timed at the
    multirotor's speeds (a fleet with speeds only changes no plan)."""
    if variant != "paper":
        return read_instance(ROOT / "instances" / "real" / f"{dem}-{variant}.json")
    base = read_instance(ROOT / "instances" / "real" / f"{dem}.json")
    speeds = read_instance(ROOT / "instances" / "real" / f"{dem}-multirotor.json").fleet.speed
    return dataclasses.replace(base, fleet=Fleet(speed=speeds))


def capable_solvers(instance) -> list[str]:
    need = [c for c, _ in needed_capabilities(instance)]
    return [name for name in solver_names()
            if not get_solver(name).capabilities.exact
            and all(getattr(get_solver(name).capabilities, c) for c in need)]


def plan_row(dem: str, variant: str, solver: str, problem, time_limit: float) -> dict:
    start = time.perf_counter()
    solution = solve(problem, solver, seed=0, time_limit=time_limit)
    wall = time.perf_counter() - start
    report = verify_solution(problem.instance, solution, problem)
    c = solution.coverage
    return {"dem": dem, "variant": variant, "solver": solver, "status": solution.status,
            "verified": report.valid, "violations": [v.message for v in report.violations[:3]],
            "sorties": [len(p.sorties) for p in solution.uavs],
            "lengths_km": [p.length / 1000 for p in solution.uavs],
            "times": [p.flight_time_s for p in solution.uavs],
            "total_km": report.total_length / 1000, "makespan": report.makespan_s,
            "seen": c.seen, "coverable": c.coverable,
            "unreached": None if c.unreached is None else c.unreached,
            "viewpoints": solution.viewpoint_count, "wall_s": wall}


def render(rows: list[dict], settings: dict, command: str, time_limit: float) -> str:
    lines = ["# Missions on the real DEMs: what a planner would fly", "",
             f"Written by `{command}` on {platform.node()} ({platform.platform()}, Python "
             f"{platform.python_version()}, {os.cpu_count()} CPUs); every plan verified by "
             f"`tcover verify`'s rules, each solve capped at {time_limit:g} s (seed 0).", "",
             "*paper*: the paper's problem (open paths, one per UAV, no limits), timed at the "
             "multirotor's speeds as one sortie per UAV. *multirotor* and *fixedwing*: the "
             "mission variants of `instances/real/README.md`.", ""]
    for dem in DEMS:
        lines += [f"## {dem}", ""]
        for variant in VARIANTS:
            if (dem, variant) in settings:
                lines.append(f"- *{variant}*: {settings[dem, variant]}")
        lines += ["", "| variant | solver | status | sorties per UAV | total km | km per UAV | "
                  "time per UAV | makespan | seen / `|S_c|` | unreached (beyond reach / not "
                  "flown) | viewpoints | solve s |",
                  "|---|---|---|---|---:|---|---|---:|---:|---|---:|---:|"]
        for r in (r for r in rows if r["dem"] == dem):
            u = r["unreached"]
            unreached = "—" if u is None else f"{u.targets} ({u.beyond_one_sortie} / {u.not_flown})"
            ok = "" if r["verified"] else " **not verified**: " + "; ".join(r["violations"])
            lines.append(
                f"| {r['variant']} | {r['solver']} | {r['status']}{ok} | "
                f"{', '.join(map(str, r['sorties']))} | {r['total_km']:.1f} | "
                f"{', '.join(f'{v:.1f}' for v in r['lengths_km'])} | "
                f"{', '.join(clock(t) for t in r['times'])} | {clock(r['makespan'])} | "
                f"{r['seen']} / {r['coverable']} ({100 * r['seen'] / max(r['coverable'], 1):.1f}%)"
                f" | {unreached} | {r['viewpoints']} | {r['wall_s']:.1f} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="reports/missions.md")
    parser.add_argument("--time-limit", type=float, default=120.0, help="seconds per solve")
    parser.add_argument("--solvers", default=None, help="only these (comma-separated)")
    parser.add_argument("--dems", default=",".join(DEMS))
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    only = None if args.solvers is None else set(args.solvers.split(","))
    rows, settings = [], {}
    for dem in args.dems.split(","):
        for variant in VARIANTS:
            instance = variant_instance(dem, variant)
            settings[dem, variant] = instance.fleet.describe()
            print(f"missions: {dem} {variant}: building", file=sys.stderr, flush=True)
            problem = build_problem(instance)
            for solver in capable_solvers(instance):
                if only is not None and solver not in only:
                    continue
                print(f"missions: {dem} {variant}: {solver}", file=sys.stderr, flush=True)
                rows.append(plan_row(dem, variant, solver, problem, args.time_limit))
    command = "python benchmarks/missions.py " + " ".join(argv or sys.argv[1:])
    write_text_atomic(args.output, render(rows, settings, command, args.time_limit),
                      overwrite=args.overwrite)
    bad = sum(not r["verified"] for r in rows)
    print(f"{len(rows)} plans, {bad} not verified; wrote {args.output}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
