"""Do ``--time-limit`` and Ctrl-C hold?  Every solver on every real DEM, and ``alns`` under
tight limits and interrupts, written to ``reports/limits.md``.

Run from the repository root::

    python benchmarks/limits.py -o reports/limits.md --overwrite

For each instance of ``instances/real/`` the model is built once (not timed); then each
registered solver runs with each limit (``--limits``, default 2 and 10 s) on that model, from an
empty distance cache each time (a fresh :class:`~tcover.model.distances.DistanceOracle`: no row of an
earlier run is reused).  The time measured is the whole :func:`tcover.solve.solve` call — the
solver and the geometry of its plan — on the wall clock.  The target (issue 11 §3): an overrun
of at most ``10% of the limit + 1 s``.  ``milp`` runs with ``max_viewpoints=1000`` so that it
takes ``topobathy`` (404 viewpoints) instead of refusing it.

``alns``'s share of a limit: on jacksboro with ``--alns-limits`` (default 60 and 120 s), how the
limit went to the initial plans and the search (``statistics.init_seconds``,
``init_limit_seconds``, ``iterations``).

Ctrl-C: ``tcover solve --solver alns --save-interrupted`` runs as a subprocess on each of
``--interrupt-instances`` (default jacksboro and rmnp); when its progress line shows the stage,
it gets SIGINT a second later.  *Solver* is the time from the signal until the solver returned
(the solve's start is read from the progress line's elapsed seconds, so ±0.1 s), *exit* until
the process ended — the plan's geometry, printing, writing and the interpreter's exit
included.  The target (issue 20): the exit within 1 s.
"""

from __future__ import annotations

import argparse
import datetime
import json
import queue
import re
import signal
import subprocess
import sys
import tempfile
import threading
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
#: The real DEMs (their fleet variants, ``*-fixedwing.json`` and ``*-multirotor.json``, are
#: ``reports/missions.md``'s).
INSTANCES = [ROOT / "instances" / "real" / f"{name}.json"
             for name in ("jacksboro", "rmnp", "topobathy")]
#: Parameters that let a solver take every real instance.
PARAMS = {"milp": {"max_viewpoints": 1000}}
#: Where ``alns`` is interrupted: the text of the progress line that starts the stage, and the
#: parameters that make the stage come early or last (``init=pdv`` reaches the search first).
STAGES = (("pdv's greedy (first initial plan)", "alns: initial plan by pdv", []),
          ("decoupled-a's distance rows", "decoupled-a: distance rows", []),
          ("decoupled-a's routing", "decoupled-a: routing", []),
          ("the search", "alns: iteration", ["--param", "init=pdv"]))
#: Seconds from the stage's progress line to the signal.
INTO_STAGE = 1.0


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
                problem.distances = DistanceOracle(problem.graph, problem.candidates.graph_node,
                                                   speeds=problem.distances.speeds)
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


def alns_shares(path: Path, limits, progress) -> list[dict]:
    """``alns`` on one instance under each limit: how the limit was shared out."""
    problem = build_problem(read_instance(path))
    rows = []
    for limit in limits:
        progress(f"{path.stem}: alns, --time-limit {limit:g}")
        problem.distances = DistanceOracle(problem.graph, problem.candidates.graph_node,
                                           speeds=problem.distances.speeds)
        solution = solve(problem, "alns", time_limit=limit)
        st = solution.statistics
        rows.append({"instance": path.stem, "limit": limit, "solver_s": solution.runtime_s,
                     "init_s": st.get("init_seconds"), "init_status": st.get("init_status", {}),
                     "share_s": st.get("init_limit_seconds", {}).get("decoupled-a"),
                     "iterations": st.get("iterations", 0), "status": solution.status,
                     "length": solution.total_length, "init": st.get("init")})
    return rows


def interrupt(path: Path, stage: str, extra: list[str]) -> dict:
    """One ``tcover solve --solver alns`` interrupted a second into ``stage``."""
    with tempfile.TemporaryDirectory(prefix="tcover-limits-") as folder:
        return _interrupt(path, stage, extra, Path(folder) / "plan.json")


def _interrupt(path: Path, stage: str, extra: list[str], out: Path) -> dict:
    process = subprocess.Popen([sys.executable, "-m", "tcover.cli", "solve", str(path),
                                "--solver", "alns", *extra, "-o", str(out),
                                "--save-interrupted"], cwd=ROOT, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    lines: queue.Queue = queue.Queue()

    def read() -> None:
        for line in process.stderr:
            lines.put((time.monotonic(), line))
        lines.put((time.monotonic(), None))  # the process closed stderr: it ended

    threading.Thread(target=read, daemon=True).start()
    started = None
    end = time.monotonic() + 600
    while started is None:
        try:
            seen, line = lines.get(timeout=max(0.1, end - time.monotonic()))
        except queue.Empty:
            line = None
        if line is None:
            process.kill()
            process.wait()
            return {"stage": stage, "error": "never reached the stage"}
        found = re.search(r"\[(\d+\.\d) s\]$", line.strip())
        if stage in line and found:
            started = seen - float(found.group(1))  # when the solve began, by its own clock
    time.sleep(INTO_STAGE)
    signalled = time.monotonic()
    process.send_signal(signal.SIGINT)
    process.communicate(timeout=600)
    ended = time.monotonic()
    plan = json.loads(out.read_text()) if out.exists() else {}
    st = plan.get("statistics", {})
    return {"stage": stage, "exit_code": process.returncode, "exit_s": ended - signalled,
            "solver_s": started + plan["runtime_s"] - signalled if plan else None,
            "status": plan.get("status"), "interrupted": st.get("interrupted", False)}


def interrupts(paths, repeats: int, progress) -> list[dict]:
    rows = []
    for path in paths:
        for name, stage, extra in STAGES:
            for k in range(repeats):
                progress(f"{path.stem}: Ctrl-C in {name} ({k + 1} of {repeats})")
                row = interrupt(path, stage, extra)
                rows.append(dict(row, instance=path.stem, where=name))
                progress(f"  exit after {row.get('exit_s', float('nan')):.2f} s")
    return rows


def format_shares(rows: list[dict]) -> list[str]:
    lines = ["## `alns` under a tight limit", "",
             "The first initial plan (`pdv`) may use the whole limit, the second (`decoupled-a`) "
             "at most half of what is left (*share*), the polish's swaps and merges a quarter "
             "of what is left then; the search has the rest (`solvers/alns.py`). *Initial* is "
             "the seconds both initial plans took; *iterations* the search's, over its three "
             "starts.", "",
             "| instance | limit s | solver s | initial s | decoupled-a's share s | "
             "decoupled-a | start | iterations | status | length km |",
             "|---|---:|---:|---:|---:|---|---|---:|---|---:|"]
    for r in rows:
        share = "—" if r["share_s"] is None else f"{r['share_s']:.1f}"
        lines.append(f"| {r['instance']} | {r['limit']:g} | {r['solver_s']:.1f} | "
                     f"{r['init_s']:.1f} | {share} | "
                     f"{r['init_status'].get('decoupled-a', '—')} | {r['init'] or '—'} | "
                     f"{r['iterations']:,} | {r['status']} | {r['length'] / 1000:,.1f} |")
    return lines + [""]


def format_interrupts(rows: list[dict]) -> list[str]:
    done = [r for r in rows if "error" not in r]
    worst = max((r["exit_s"] for r in done), default=float("nan"))
    lines = ["## Ctrl-C on `alns`", "",
             f"SIGINT {INTO_STAGE:g} s into each stage of `tcover solve --solver alns "
             "--save-interrupted` (the search reached with `init=pdv`). *Solver*: from the "
             "signal until the solver returned its best plan (±0.1 s); *exit*: until the "
             "process ended, with the plan's geometry, printing, writing and the interpreter's "
             "exit. Target: exit within 1 s.", "",
             f"**Largest exit latency {worst:.2f} s.**", "",
             "| instance | stage | solver s | exit s | exit status | plan |",
             "|---|---|---:|---:|---:|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['instance']} | {r['where']} | — | — | — | {r['error']} |")
            continue
        solver = "—" if r["solver_s"] is None else f"{max(r['solver_s'], 0.0):.2f}"
        plan = f"{r['status']}, interrupted" if r["interrupted"] else (r["status"] or "none")
        lines.append(f"| {r['instance']} | {r['where']} | {solver} | {r['exit_s']:.2f} | "
                     f"{r['exit_code']} | {plan} |")
    return lines + [""]


def format_report(rows: list[dict], command: str, shares=(), stops=()) -> str:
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
              + ", ".join(f"{k} {v:.1f} s" for k, v in builds.items()) + ".", ""]
    if shares:
        lines += format_shares(shares)
    if stops:
        lines += format_interrupts(stops)
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--limits", default="2,10", help="seconds, comma-separated")
    parser.add_argument("--solvers", default=",".join(solver_names()))
    parser.add_argument("--alns-limits", default="60,120",
                        help="seconds for alns on jacksboro, comma-separated ('' for none)")
    parser.add_argument("--interrupt-instances", default="jacksboro,rmnp",
                        help="instances of instances/real/ for the Ctrl-C part ('' for none)")
    parser.add_argument("--interrupt-repeats", type=int, default=2)
    parser.add_argument("instances", nargs="*", type=Path, default=INSTANCES)
    args = parser.parse_args(argv)
    if Path(args.output).exists() and not args.overwrite:
        print(f"limits.py: {args.output} already exists (pass --overwrite)", file=sys.stderr)
        return 2
    limits = [float(v) for v in args.limits.split(",") if v.strip()]
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    def progress(text):
        print(f"limits.py: {text}", file=sys.stderr, flush=True)

    rows = measure(args.instances, solvers, limits, progress)
    real = ROOT / "instances" / "real"
    alns_limits = [float(v) for v in args.alns_limits.split(",") if v.strip()]
    shares = alns_shares(real / "jacksboro.json", alns_limits, progress) if alns_limits else []
    stops = interrupts([real / f"{name.strip()}.json"
                        for name in args.interrupt_instances.split(",") if name.strip()],
                       args.interrupt_repeats, progress)
    command = "python benchmarks/limits.py -o " + args.output + " --overwrite" + "".join(
        f" {flag} {value}" for flag, value, default in (
            ("--limits", args.limits, "2,10"), ("--alns-limits", args.alns_limits, "60,120"),
            ("--interrupt-instances", args.interrupt_instances, "jacksboro,rmnp"),
            ("--interrupt-repeats", str(args.interrupt_repeats), "2")) if value != default)
    write_text_atomic(args.output, format_report(rows, command, shares, stops),
                      overwrite=args.overwrite)
    print(f"wrote {args.output}")
    return 0 if all(r["wall"] - r["limit"] <= allowed(r["limit"]) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
