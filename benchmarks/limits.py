"""Does ``--time-limit`` hold?  Every solver on every real DEM, written to ``reports/limits.md``.

Run from the repository root::

    python benchmarks/limits.py -o reports/limits.md --overwrite

For each instance of ``instances/real/`` the model is built once (not timed); then each
registered solver runs with each limit (``--limits``, default 2 and 10 s) on that model, from an
empty distance cache each time (a fresh :class:`~tcover.model.distances.DistanceOracle`: no row of an
earlier run is reused).  The time measured is the whole :func:`tcover.solve.solve` call — the
solver and the geometry of its plan — on the wall clock.  The target (issue 11 §3): an overrun
of at most ``10% of the limit + 1 s``.  ``milp`` runs with ``max_viewpoints=1000`` so that it
takes ``topobathy`` (404 viewpoints) instead of refusing it.
"""

from __future__ import annotations

import argparse
import datetime
import sys
import time
from pathlib import Path

from machine import describe

from tcover.formats.files import write_text_atomic
from tcover.formats.instance import read_instance
from tcover.model.distances import DistanceOracle
from tcover.model.problem import build_problem
from tcover.registry import solver_names
from tcover.solve import solve

ROOT = Path(__file__).resolve().parent.parent
INSTANCES = sorted((ROOT / "instances" / "real").glob("*.json"))
#: Parameters that let a solver take every real instance.
PARAMS = {"milp": {"max_viewpoints": 1000}}


def allowed(limit: float) -> float:
    """The largest overrun the target allows, seconds."""
    return 0.1 * limit + 1.0



def measure(paths, solvers, limits, progress) -> list[dict]:
    rows = []
    for path in paths:
        progress(f"building {path.name}")
        start = time.perf_counter()
        problem = build_problem(read_instance(path))
        build_s = time.perf_counter() - start
        for name in solvers:
            for limit in limits:
                progress(f"{path.stem}: {name}, --time-limit {limit:g}")
                problem.distances = DistanceOracle(problem.graph, problem.candidates.graph_node)
                start = time.perf_counter()
                solution = solve(problem, name, params=PARAMS.get(name, {}), time_limit=limit)
                wall = time.perf_counter() - start
                rows.append({"instance": path.stem, "candidates": problem.candidates.count,
                             "build_s": build_s, "solver": name, "limit": limit, "wall": wall,
                             "solver_s": solution.runtime_s, "status": solution.status,
                             "seen": solution.coverage.seen,
                             "coverable": solution.coverage.coverable,
                             "length": solution.total_length,
                             "stopped_in": solution.statistics.get("stopped_in")})
                progress(f"  {wall:.2f} s, {solution.status}")
    return rows


def format_report(rows: list[dict], command: str) -> str:
    worst = max(rows, key=lambda r: r["wall"] - r["limit"])
    ok = all(r["wall"] - r["limit"] <= allowed(r["limit"]) for r in rows)
    lines = [
        "# Time limits on the real DEMs", "",
        f"Written by `{command}` on {datetime.date.today().isoformat()}: "
        f"{describe()}.", "",
        "Each solver runs with `--time-limit` on a model built once per instance (the build is "
        "not timed) and an empty distance cache. *Wall* is the whole `solve()` call — solver "
        "and the geometry of its plan; *solver* the solver's own seconds (`runtime_s`). The "
        "target: overrun (wall − limit) at most 10% of the limit + 1 s. `milp` runs with "
        "`max_viewpoints=1000`. *Seen* is the plan's coverage of `S_c`: a plan cut by the "
        "limit sees less, and says so.", "",
        f"**{'Every run meets the target.' if ok else 'Not every run meets the target.'}** "
        f"Largest overrun: {worst['wall'] - worst['limit']:+.2f} s ({worst['solver']} on "
        f"{worst['instance']}, limit {worst['limit']:g} s).", "",
        "| instance | candidates | solver | limit s | wall s | solver s | overrun s | target s "
        "| met | status | seen / `|S_c|` | length km |",
        "|---|---:|---|---:|---:|---:|---:|---:|:-:|---|---:|---:|"]
    for r in rows:
        over = r["wall"] - r["limit"]
        lines.append(
            f"| {r['instance']} | {r['candidates']} | {r['solver']} | {r['limit']:g} | "
            f"{r['wall']:.2f} | {r['solver_s']:.2f} | {over:+.2f} | {allowed(r['limit']):.1f} "
            f"| {'yes' if over <= allowed(r['limit']) else '**no**'} | {r['status']} | "
            f"{r['seen']:,} / {r['coverable']:,} | {r['length'] / 1000:,.1f} |")
    builds = {r["instance"]: r["build_s"] for r in rows}
    lines += ["", "Model builds (not in the times above): "
              + ", ".join(f"{k} {v:.1f} s" for k, v in builds.items()) + "."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--limits", default="2,10", help="seconds, comma-separated")
    parser.add_argument("--solvers", default=",".join(solver_names()))
    parser.add_argument("instances", nargs="*", type=Path, default=INSTANCES)
    args = parser.parse_args(argv)
    if Path(args.output).exists() and not args.overwrite:
        print(f"limits.py: {args.output} already exists (pass --overwrite)", file=sys.stderr)
        return 2
    limits = [float(v) for v in args.limits.split(",") if v.strip()]
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    rows = measure(args.instances, solvers, limits,
                   lambda text: print(f"limits.py: {text}", file=sys.stderr, flush=True))
    command = "python benchmarks/limits.py -o " + args.output + " --overwrite" + (
        f" --limits {args.limits}" if args.limits != "2,10" else "")
    write_text_atomic(args.output, format_report(rows, command), overwrite=args.overwrite)
    print(f"wrote {args.output}")
    return 0 if all(r["wall"] - r["limit"] <= allowed(r["limit"]) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
