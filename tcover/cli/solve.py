"""``tcover solve``: plan with a solver, print the plan's figures, write the solution file."""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time

from tcover.cli.common import EXIT_OK, build_progress, clock, warn
from tcover.deadline import Deadline, sigint_interrupts
from tcover.formats.instance import read_instance
from tcover.formats.solution import Solution, write_solution
from tcover.model.coverage_check import coverage_check
from tcover.model.problem import build_problem
from tcover.solve import check_before_build, named_solver, solve


def _format_solution(solution: Solution, build_s: float) -> str:
    params = ", ".join(f"{k}={v}" for k, v in solution.params.items())
    fleet = solution.makespan_s is not None
    lines = [f"{solution.instance_name}: {solution.solver} ({params}), seed {solution.seed}, "
             f"{len(solution.uavs)} UAVs", "",
             "  UAV  viewpoints    length m" + ("  sorties  flight time" if fleet else "")]
    for u, plan in enumerate(solution.uavs):
        line = f"  {u + 1:>3}  {len(plan.viewpoints):>10}  {plan.length:>10.1f}"
        if fleet:
            line += f"  {len(plan.sorties):>7}  {clock(plan.flight_time_s):>11}"
        lines.append(line)
        if fleet and len(plan.sorties) > 1:
            for k, sortie in enumerate(plan.sorties):
                lines.append(f"       s{k + 1:<3} {len(sortie.viewpoints):>6}  "
                             f"{sortie.length:>10.1f}  {'':>7}  "
                             f"{clock(sortie.flight_time_s):>11}")
    c = solution.coverage
    total = "inf" if solution.total_length == float("inf") else f"{solution.total_length:.1f}"
    lines += [
        f"  all  {solution.viewpoint_count:>10}  {total:>10}",
        "",
        f"coverage     {c.seen} of {c.coverable} coverable targets seen ({c.fraction:.1%}); "
        f"{c.uncoverable} of {c.targets} targets uncoverable",
    ]
    if c.unreached is not None:
        lines.append(f"unreached    {c.unreached.targets} coverable targets: "
                     f"{c.unreached.reason(solution.status)}")
    if fleet:
        lines.append(f"makespan     {clock(solution.makespan_s)} (the last UAV lands)")
    lines += [
        f"status       {solution.status}"
        + ("" if solution.lower_bound is None else
           f"; lower bound {solution.lower_bound:.1f} m, gap {solution.gap:.2%}"),
        f"runtime      solver {solution.runtime_s:.3f} s, model build {build_s:.3f} s",
    ]
    return "\n".join(lines)


def cmd_solve(args: argparse.Namespace) -> int:

    solver = named_solver(args.solver)  # a typo is refused before the instance is read
    instance = read_instance(args.instance)
    # before the model is built: support, parameter names and values, limits
    _, limit_warnings = check_before_build(solver, instance, args.param)
    warn(limit_warnings)
    progress = None if args.quiet else build_progress
    problem = build_problem(instance, uavs=args.uavs, progress=progress,
                            scheduler=args.scheduler)
    warn(coverage_check(problem, args.uavs)["warnings"])
    if not args.quiet:
        print(f"tcover: solving with {solver.name}...", file=sys.stderr, flush=True)
    # Ctrl-C while solving interrupts this token: the solver stops within a second or two with
    # its best plan so far; nothing is written unless --save-interrupted; exit status 130.
    stop = Deadline()
    reporter = None if args.quiet else SolveProgress(solver.name, problem)
    try:
        with sigint_interrupts(stop):
            solution = solve(problem, solver, uavs=args.uavs, params=args.param,
                             seed=args.seed, time_limit=args.time_limit, deadline=stop,
                             progress=None if reporter is None else reporter.note)
    finally:
        if reporter is not None:
            reporter.close()
    if stop.interrupted and not args.save_interrupted:
        print("tcover: interrupted; nothing written (--save-interrupted writes the best plan "
              "so far)", file=sys.stderr)
        return 130
    print(_format_solution(solution, sum(problem.timings.values())))
    if args.output:
        write_solution(solution, args.output, overwrite=args.overwrite)
        print(f"wrote        {args.output}")
    if stop.interrupted:
        print("tcover: interrupted; the plan written is the best so far (status time_limit, "
              "statistics.interrupted)", file=sys.stderr)
        return 130
    return EXIT_OK


#: A solve prints at most one progress line per this many seconds (stages noted faster are
#: merged: the latest is printed when the interval is up).
PROGRESS_INTERVAL_S = 1.0


#: After this many seconds without a progress line a solve says it is still working (its stage,
#: the seconds elapsed and the distance rows computed so far).
HEARTBEAT_S = 10.0


class SolveProgress:
    """Progress of a solve on stderr: each stage the solver notes (``clock.note``), at most one
    line per :data:`PROGRESS_INTERVAL_S`, and a line every :data:`HEARTBEAT_S` of silence from
    a watcher thread.  It only reads the clock and the oracle's counters, so the solve does the
    same steps with it or without."""

    def __init__(self, name: str, problem, stream=None, *, interval: float | None = None,
                 heartbeat: float | None = None):
        self.name, self.problem = name, problem
        self.stream = sys.stderr if stream is None else stream
        self.interval = PROGRESS_INTERVAL_S if interval is None else interval
        self.heartbeat = HEARTBEAT_S if heartbeat is None else heartbeat
        self.started = time.perf_counter()
        self.stage = f"{name}: solving"
        self.printed = -math.inf  # when the last line went out
        self.pending: str | None = None
        self.lock = threading.Lock()
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._watch, name="tcover-progress", daemon=True)
        self.thread.start()

    def _line(self, text: str, now: float) -> None:
        print(f"tcover: {text}... [{now - self.started:.1f} s]", file=self.stream, flush=True)
        self.printed = now

    def note(self, stage: str) -> None:
        with self.lock:
            self.stage = stage
            now = time.perf_counter()
            if now - self.printed >= self.interval:
                self._line(stage, now)
                self.pending = None
            else:
                self.pending = stage

    def _watch(self) -> None:
        while not self.done.wait(min(0.25, self.interval)):
            with self.lock:
                now = time.perf_counter()
                if self.pending is not None and now - self.printed >= self.interval:
                    self._line(self.pending, now)
                    self.pending = None
                elif now - self.printed >= self.heartbeat:
                    rows = getattr(self.problem.distances, "dijkstra_runs", None)
                    self._line(f"{self.stage}: still working"
                               + ("" if rows is None else f", {rows:,} distance rows so far"),
                               now)

    def close(self) -> None:
        self.done.set()
        self.thread.join(timeout=2.0)
