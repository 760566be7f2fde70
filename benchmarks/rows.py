"""Bounded distance rows (issue 14): pdv on bounded against full rows, written to ``reports/rows.md``.

Run from the repository root::

    python benchmarks/rows.py -o reports/rows.md --overwrite

For each instance (default ``instances/real/jacksboro.json``) the model is built once (timed
apart, not in the solve times); then ``pdv`` runs ``--repeats`` times (default 3) with each row
mode on that model, each time from an empty distance cache (a fresh
:class:`~tcover.model.distances.DistanceOracle`: no row of an earlier run is reused), alternating the
modes so that the machine's noise falls on both.  ``full`` is the reference
(``rows="full"``: every row a full single-source Dijkstra); ``bounded`` is the default.  The
time measured is the whole :func:`tcover.solve.solve` call — the solver and the geometry of its
plan — on the wall clock, and the solver's own seconds.  The counts are the oracle's: full rows,
bounded site searches, A* point searches, and the graph nodes they settled.  *Identical* compares
the two plans' solution files to the last digit (timings aside): viewpoints, polylines,
lengths, coverage, pdv's trace.  The target (issue 14): the jacksboro solve in at most 5 s wall,
with the full-rows plan.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import sys
import time
from pathlib import Path

from machine import describe

from tcover.formats.files import write_text_atomic
from tcover.formats.instance import read_instance
from tcover.formats.solution import format_solution
from tcover.model.distances import DistanceOracle
from tcover.model.problem import build_problem
from tcover.solve import solve

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = [ROOT / "instances" / "real" / "jacksboro.json"]
MODES = ("full", "bounded")
#: Seconds of wall the jacksboro solve may take on bounded rows (issue 14).
TARGET = 5.0



def plan_text(solution) -> str:
    """The solution file without its timings: what must be the same to the last digit."""
    data = json.loads(format_solution(solution))
    data["runtime_s"] = 0
    data["statistics"] = {k: v for k, v in data["statistics"].items() if "seconds" not in k}
    return json.dumps(data, sort_keys=True)


def measure(paths, repeats: int, progress) -> list[dict]:
    out = []
    for path in paths:
        progress(f"building {path.name}")
        start = time.perf_counter()
        problem = build_problem(read_instance(path))
        build_s = time.perf_counter() - start
        fleet = problem.instance.fleet
        runs = {mode: [] for mode in MODES}
        plans = {mode: set() for mode in MODES}
        for rep in range(repeats):
            for mode in (MODES if rep % 2 == 0 else MODES[::-1]):
                progress(f"{path.stem}: pdv on {mode} rows, run {rep + 1} of {repeats}")
                oracle = DistanceOracle(problem.graph, problem.candidates.graph_node, rows=mode,
                                        speeds=None if fleet is None else fleet.speed)
                problem.distances = oracle
                start = time.perf_counter()
                solution = solve(problem, "pdv", seed=0)
                wall = time.perf_counter() - start
                plans[mode].add(plan_text(solution))
                runs[mode].append({
                    "wall": wall, "solver_s": solution.runtime_s,
                    "distance_s": solution.statistics.get("distance_seconds", float("nan")),
                    "full_rows": oracle.full_runs, "bounded": oracle.bounded_runs,
                    "astar": oracle.astar_runs, "settled": oracle.settled,
                    "searches": oracle.dijkstra_runs, "status": solution.status,
                    "length": solution.total_length, "seen": solution.coverage.seen,
                    "coverable": solution.coverage.coverable})
                progress(f"  {wall:.2f} s wall, {oracle.full_runs} full rows, "
                         f"{oracle.bounded_runs} bounded, {oracle.astar_runs} A*")
        out.append({"instance": path.stem, "build_s": build_s,
                    "candidates": problem.candidates.count, "nodes": problem.graph.n_nodes,
                    "edges": int(problem.graph.adjacency.nnz),
                    "shape": f"{problem.terrain.ny}×{problem.terrain.nx}",
                    "runs": runs, "deterministic": all(len(p) == 1 for p in plans.values()),
                    "identical": plans["full"] == plans["bounded"] and len(plans["full"]) == 1})
    return out


def format_report(results: list[dict], command: str, repeats: int) -> str:
    lines = [
        "# Bounded distance rows: pdv against full rows", "",
        f"Written by `{command}` on {datetime.date.today().isoformat()}: "
        f"{describe()}. The machine is shared: other jobs ran beside "
        "this one, so the times are noisy (the median and the range of the runs are given).",
        "",
        f"`pdv` (default parameters, seed 0) runs {repeats} times per row mode on a model built "
        "once per instance (the build is not timed), each time from an empty distance cache, "
        "the modes alternating. *Wall* is the whole `solve()` call — solver and the geometry of "
        "its plan; *solver* the solver's own seconds (`runtime_s`), *rows* its seconds in "
        "distance searches. *Full rows*, *bounded*, *A\\** count the oracle's full "
        "single-source Dijkstra rows, bounded site searches (Dijkstra stopped at a radius) and "
        "A* point searches; *settled* the graph nodes they settled in all. *Identical*: the "
        "bounded plan's solution file equals the full-rows plan's to the last digit "
        "(viewpoints, polylines, lengths, coverage, trace; timings aside), in every run.", ""]
    for r in results:
        full = r["runs"]["full"]
        bounded = r["runs"]["bounded"]
        wall_b = statistics.median(x["wall"] for x in bounded)
        wall_f = statistics.median(x["wall"] for x in full)
        verdict = []
        if r["instance"] == "jacksboro":
            verdict.append(f"target ≤ {TARGET:g} s wall: "
                           f"{'**met**' if wall_b <= TARGET else '**not met**'}")
        verdict.append(f"same plan: {'**yes**' if r['identical'] else '**no**'}")
        lines += [
            f"## {r['instance']}", "",
            f"{r['shape']} DEM, {r['candidates']:,} candidates, flight graph {r['nodes']:,} "
            f"nodes and {r['edges']:,} edges; model build {r['build_s']:.1f} s (not timed "
            "below).", "",
            f"Bounded rows: median {wall_b:.2f} s wall against {wall_f:.2f} s on full rows "
            f"({wall_f / wall_b:.1f}× faster); " + "; ".join(verdict) + ".", "",
            "| rows | wall s (median) | wall s (range) | solver s | rows s | full rows | "
            "bounded | A* | settled nodes | status | seen / `|S_c|` | length km |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|"]
        for mode in MODES:
            runs = r["runs"][mode]
            first = runs[0]
            walls = [x["wall"] for x in runs]
            lines.append(
                f"| {mode} | {statistics.median(walls):.2f} | {min(walls):.2f}–{max(walls):.2f} "
                f"| {statistics.median(x['solver_s'] for x in runs):.2f} "
                f"| {statistics.median(x['distance_s'] for x in runs):.2f} "
                f"| {first['full_rows']:,} | {first['bounded']:,} | {first['astar']:,} "
                f"| {first['settled']:,} | {first['status']} "
                f"| {first['seen']:,} / {first['coverable']:,} | {first['length'] / 1000:,.3f} |")
        lines += ["", f"Runs deterministic within each mode: {'yes' if r['deterministic'] else 'no'}.",
                  ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("instances", nargs="*", type=Path, default=DEFAULT)
    args = parser.parse_args(argv)
    if Path(args.output).exists() and not args.overwrite:
        print(f"rows.py: {args.output} already exists (pass --overwrite)", file=sys.stderr)
        return 2
    results = measure(args.instances, max(1, args.repeats),
                      lambda text: print(f"rows.py: {text}", file=sys.stderr, flush=True))
    command = "python benchmarks/rows.py -o " + args.output + " --overwrite"
    if args.repeats != 3:
        command += f" --repeats {args.repeats}"
    if [Path(p).resolve() for p in args.instances] != DEFAULT:
        command += " " + " ".join(os.path.relpath(Path(p).resolve(), ROOT)
                                  for p in args.instances)
    text = format_report(results, command, max(1, args.repeats))
    write_text_atomic(args.output, text, overwrite=args.overwrite)
    print(text)
    print(f"wrote {args.output}")
    ok = all(r["identical"] for r in results)
    jack = [r for r in results if r["instance"] == "jacksboro"]
    if jack:
        ok &= statistics.median(x["wall"] for x in jack[0]["runs"]["bounded"]) <= TARGET
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
