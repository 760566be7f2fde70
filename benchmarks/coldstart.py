"""Cold start: a first run after install (an empty numba cache) beside warm runs, for
``reports/perf.md`` (its section *Cold start*).

Run from the repository root::

    python benchmarks/perf.py --sections coldstart -o reports/perf.md --overwrite

or on its own, printing the section and with ``-o`` writing it into the report (``--before DIR``
adds the same commands run on the code in ``DIR``, e.g. an earlier commit unpacked with ``git
archive`` and named in ``DIR/REVISION``; ``--repeats`` warm runs each)::

    python benchmarks/coldstart.py [-o reports/perf.md] [--repeats 3] [--before DIR]

Three whole ``tcover solve`` commands: the demo's first solve (``pdv``), the Jacksboro solve
(``pdv``) and a first ``alns`` with ``--time-limit 10`` on rmnp.  Each runs first in a fresh,
empty ``NUMBA_CACHE_DIR`` (cold: numba compiles every kernel the command runs, as after an
install) and then ``--repeats`` times with that cache (warm: the kernels load).  A run is timed
from outside, as a process: wall seconds and CPU seconds (user + system, the operating system's
count), so a loaded machine shows as wall above CPU.  The solution file gives the solver's own
seconds (``runtime_s``, what the time limit bounds) and the compile stage's
(``statistics.compile_seconds``).  Then each command's library calls (``build_problem`` and
``solve``, what the command runs) run once more cold, in another fresh cache, with numba's
compile events summed by the stage they fall in: each build stage, the solve's compile stage
(before its clock) and the solver's own call (inside the limit: the promise is none).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import describe

ROOT = Path(__file__).resolve().parent.parent
#: ``(label, instance, solver arguments)`` of the commands timed.
COMMANDS = (
    ("demo, first solve (pdv)", "instances/demo.json", ["--solver", "pdv"]),
    ("Jacksboro (pdv)", "instances/real/jacksboro.json", ["--solver", "pdv"]),
    ("rmnp, alns --time-limit 10", "instances/real/rmnp.json",
     ["--solver", "alns", "--time-limit", "10"]),
)
#: The issue's bound on the demo's first solve, wall seconds.
DEMO_TARGET = 20.0


def log(message: str) -> None:
    print(f"coldstart: {time.strftime('%H:%M:%S')} {message}", file=sys.stderr, flush=True)


def _env(cache: str, code: Path | None) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    if code is not None:  # the earlier code first on the path (its tcover and solvers)
        env["PYTHONPATH"] = os.pathsep.join([str(code), env.get("PYTHONPATH", "")])
    return env


def _revision(code: Path) -> str:
    """What the earlier code is: the commit named in its ``REVISION`` file (write it beside the
    unpacked ``git archive``), else the folder."""
    marker = code / "REVISION"
    if marker.exists():
        return f"commit {marker.read_text().strip()}"
    return f"the code in `{code}`"


def run_command(instance: str, solver_args: list[str], cache: str, code: Path | None,
                out: Path) -> dict:
    """One whole ``tcover solve`` process: wall and CPU seconds, and its solution's figures."""
    tcover = Path(sys.executable).with_name("tcover")
    argv = [str(tcover), "solve", instance, *solver_args, "--quiet", "-o", str(out),
            "--overwrite"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=ROOT, env=_env(cache, code), capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed:\n{done.stderr[-2000:]}")
    solution = json.loads(out.read_text())
    return {"wall": wall, "cpu": (after.ru_utime - before.ru_utime) + (after.ru_stime
                                                                          - before.ru_stime),
            "solver_s": solution["runtime_s"], "status": solution["status"],
            "compile_stage_s": solution.get("statistics", {}).get("compile_seconds")}


def run_stages(instance: str, solver_args: list[str], cache: str, code: Path | None) -> dict:
    """The command's library calls in a child (:func:`_child`), cold in ``cache``."""
    spec = {"instance": str(ROOT / instance), "solver": solver_args[1],
            "time_limit": (float(solver_args[3]) if "--time-limit" in solver_args else None)}
    done = subprocess.run([sys.executable, __file__, "--child", json.dumps(spec)], cwd=ROOT,
                          env=_env(cache, code), capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"stages of {instance} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _child(spec: dict) -> None:
    """Build and solve as ``tcover solve`` does, summing the seconds (wall and CPU) of numba's
    outermost compile events by the stage they fall in; prints them with the model's sizes."""
    from numba.core import event

    from tcover.formats.instance import read_instance
    from tcover.model.problem import build_problem
    from tcover.registry import get_solver
    from tcover.solve import solve

    stage = ["import"]
    spent: dict[str, list[float]] = {}
    open_events: list[tuple[float, float]] = []

    class Compiles(event.Listener):
        def on_start(self, _event):
            open_events.append((time.perf_counter(), time.process_time()))

        def on_end(self, _event):
            wall, cpu = open_events.pop()
            if not open_events:  # the outermost: its callees' compilation is in it
                got = spent.setdefault(stage[0], [0.0, 0.0, 0])
                got[0] += time.perf_counter() - wall
                got[1] += time.process_time() - cpu
                got[2] += 1

    inner = get_solver(spec["solver"])

    class InTheSolver:
        """The solver, marking its own call as a stage."""

        def __getattr__(self, name):
            return getattr(inner, name)

        def solve(self, *args):
            stage[0] = "inside the solver"
            try:
                return inner.solve(*args)
            finally:
                stage[0] = "geometry"

    with event.install_listener("numba:compile", Compiles()):
        instance = read_instance(spec["instance"])
        problem = build_problem(instance, progress=lambda name: stage.__setitem__(0, name))
        stage[0] = "compile stage"
        solution = solve(problem, InTheSolver(), time_limit=spec["time_limit"])
    summary = problem.summary()
    print(json.dumps({"spent": spent, "status": solution.status, "solver_s": solution.runtime_s,
                      "sizes": {k: summary[k] for k in ("grid", "targets", "flyable",
                                                        "flight_edges", "candidates")}}))


def measure(repeats: int, code: Path | None = None) -> list[dict]:
    """Every command cold, then ``repeats`` times warm; then its stages cold."""
    results = []
    for label, instance, solver_args in COMMANDS:
        with tempfile.TemporaryDirectory(prefix="tcover-cold-") as cache, \
                tempfile.TemporaryDirectory(prefix="tcover-stages-") as stages_cache, \
                tempfile.TemporaryDirectory(prefix="tcover-out-") as out:
            log(f"{label}: cold" + ("" if code is None else f" ({code})"))
            target = Path(out) / "solution.json"
            cold = run_command(instance, solver_args, cache, code, target)
            warm = []
            for r in range(repeats):
                log(f"{label}: warm {r + 1} of {repeats}")
                warm.append(run_command(instance, solver_args, cache, code, target))
            log(f"{label}: compile seconds by stage (cold)")
            stages = run_stages(instance, solver_args, stages_cache, code)
        results.append({"label": label, "instance": instance, "args": solver_args,
                        "cold": cold, "warm": warm, "stages": stages})
    return results


def _spread(values: list[float]) -> str:
    return (f"{statistics.median(values):.1f} ({min(values):.1f}–{max(values):.1f})"
            if len(values) > 1 else f"{values[0]:.1f}")


def _stage_names(results: list[dict]) -> list[str]:
    order = ["terrain", "exposure", "flight_graph", "candidates", "visibility", "coverage",
             "compile stage", "inside the solver", "geometry"]
    seen = {name for r in results for name in r["stages"]["spent"]}
    return [name for name in order if name in seen] + sorted(seen - set(order))


def section(repeats: int = 3, before: Path | None = None) -> list[str]:
    """The report's *Cold start* section (Markdown lines)."""
    results = measure(repeats)
    old = measure(repeats, before) if before is not None else None
    lines = ["# Cold start", "", f"Machine: {describe()}.", "",
             "Whole `tcover solve` processes, timed from outside: *cold* in a fresh, empty "
             "`NUMBA_CACHE_DIR` (numba compiles every kernel the command runs, as on a first run "
             f"after install), then *warm* {repeats} times with that cache (median, min–max).  "
             "CPU is user + system seconds; wall above CPU is the machine's other load.  "
             "*Solver* is the solution's `runtime_s` (what `--time-limit` bounds); *compile "
             "stage* is `statistics.compile_seconds`, before the solver's clock.", ""]
    runs = [("This version", results)]
    if old is not None:
        runs.append((f"Before ({_revision(before)})", old))
    for title, rows in runs:
        lines += [f"## {title}", "", "| command | grid | candidates | cold wall s | cold CPU s "
                  "| warm wall s | warm CPU s | solver s cold / warm | compile stage s cold / "
                  "warm |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
        for r in rows:
            sizes = r["stages"]["sizes"]
            cold, warm = r["cold"], r["warm"]
            stage_s = ("–" if cold["compile_stage_s"] is None else
                       f"{cold['compile_stage_s']:.1f} / "
                       f"{statistics.median(w['compile_stage_s'] for w in warm):.2f}")
            lines.append(
                f"| {r['label']} | {sizes['grid'][0]}×{sizes['grid'][1]} | "
                f"{sizes['candidates']:,} | **{cold['wall']:.1f}** | {cold['cpu']:.1f} | "
                f"{_spread([w['wall'] for w in warm])} | {_spread([w['cpu'] for w in warm])} | "
                f"{cold['solver_s']:.1f} / {_spread([w['solver_s'] for w in warm])} | {stage_s} |")
        names = _stage_names(rows)
        lines += ["", "Seconds numba spent compiling, by stage, in another cold run of each "
                  "command's library calls (the outermost compile events, wall; CPU in the "
                  "total):", "",
                  "| command | " + " | ".join(n.replace("_", " ") for n in names)
                  + " | total wall (CPU) |", "|---|" + "---:|" * (len(names) + 1)]
        for r in rows:
            spent = r["stages"]["spent"]
            cells = [f"{spent[n][0]:.1f}" if n in spent else "0" for n in names]
            total = sum(v[0] for v in spent.values())
            cpu = sum(v[1] for v in spent.values())
            lines.append(f"| {r['label']} | " + " | ".join(cells)
                         + f" | **{total:.1f}** ({cpu:.1f}) |")
        lines.append("")
    demo = results[0]["cold"]["wall"]
    alns = results[2]
    lines += [f"- The demo's first solve: **{demo:.1f} s** wall cold "
              f"({'within' if demo <= DEMO_TARGET else 'above'} the issue's {DEMO_TARGET:g} s).",
              f"- The first `alns` with `--time-limit 10`: solver {alns['cold']['solver_s']:.1f} s "
              f"cold, at most {max(w['solver_s'] for w in alns['warm']):.1f} s warm; numba "
              "compilations inside the solver's call in the cold run of its library calls: "
              f"{alns['stages']['spent'].get('inside the solver', [0, 0, 0])[2]}.", ""]
    return lines


def write_section(report: Path, body: str) -> None:
    """Put ``body`` between the report's ``coldstart`` markers (the format of
    ``benchmarks/perf.py``), replacing what was there, or at its end."""
    start, stop = "<!-- perf:section coldstart -->", "<!-- perf:end coldstart -->"
    text = report.read_text(encoding="utf-8")
    block = f"{start}\n{body.rstrip()}\n{stop}\n"
    if start in text and stop in text:
        text = text[:text.index(start)] + block + text[text.index(stop) + len(stop) + 1:]
    else:
        text = text.rstrip("\n") + "\n\n" + block
    report.write_text(text, encoding="utf-8")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="warm runs of each command")
    parser.add_argument("--before", type=Path, default=None,
                        help="also run the commands on the code in this directory")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="write the section into this report (reports/perf.md)")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child is not None:
        _child(json.loads(args.child))
        return 0
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    body = "\n".join([f"Measured {stamp}, load average {os.getloadavg()[0]:.1f} on "
                      f"{os.cpu_count()} cores at the start.", "",
                      *section(max(1, args.repeats), args.before)])
    print(body)
    if args.output is not None:
        write_section(args.output, body)
        log(f"wrote {args.output} (section coldstart)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
