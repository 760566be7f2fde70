"""The ``tcover`` command: a thin layer over the library.

Bad input never produces a traceback: it is refused with one line naming what is wrong and why,
and exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shlex
import signal
import sys
import threading
import time
import types
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tcover.deadline import Deadline, sigint_interrupts
from tcover.errors import InputError
from tcover.formats.instance import read_instance
from tcover.formats.make_instance import frame_metres
from tcover.formats.solution import Solution, read_solution, write_solution
from tcover.model.problem import build_problem
from tcover.registry import get_solver, solver_names
from tcover.solve import check_before_build, named_solver, solve
from tcover.verify import Verification, check_instance_digest, verify_solution

EXIT_OK, EXIT_INVALID, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``tcover: error: ...``), exit status 2."""

    def error(self, message: str):
        raise InputError(self.prog, message)


def _stderr_progress(stage: str) -> None:
    print(f"tcover: building {stage.replace('_', ' ')}...", file=sys.stderr, flush=True)


def _format_info(summary: dict, path: str) -> str:
    s = summary
    t = s["timings"]
    lines = [
        f"instance     {s['name']} ({path})",
        f"grid         {s['grid'][0]} × {s['grid'][1]} nodes, cells {s['cell_size'][0]:g} × "
        f"{s['cell_size'][1]:g} m, origin ({s['origin'][0]:g}, {s['origin'][1]:g}) m",
        f"frame        {s['frame']} metres" + (f" ({s['crs']})" if s["crs"] else ""),
        f"targets      {s['targets']} valid nodes ({s['nodata']} nodata)",
        f"outposts     {s['outposts']}",
        *([f"fleet        {s['fleet']}"] if s.get("fleet") else []),
        f"flyable      {s['flyable']} nodes, {s['flight_edges']} hidden flight edges "
        f"({s['flight_levels']} altitude levels)",
        f"components   {s['components']}; {s['uavs']} UAVs fly {s['active_components']} of them",
        f"candidates   {s['candidates']} viewpoints (lattice stride {s['candidate_stride']})",
        f"coverable    |S_c| = {s['coverable']} of {s['targets']} targets"
        + (" (cone model)" if s["cones"] else ""),
        f"uncoverable  {s['uncoverable']} targets ({s['uncoverable_inactive_components']} of them "
        "seen only from components without a UAV)",
    ]
    check = s.get("coverage_check")
    if check is not None:
        lines.append(
            f"budget       {check['lost_to_candidates']} of them seen from flyable nodes that "
            "are not candidates (" + ("exact" if check["lost_to_candidates_exact"] else
                                      f"at least; {check['flyable_checked']} of "
                                      f"{check['flyable_not_candidates']} such nodes checked")
            + ")")
    lines += [
        f"visibility   {s['visibility_bytes'] / 2**20:.2f} MiB of bit rows",
        "timings      " + ", ".join(f"{k.replace('_', ' ')} {v:.3f} s" for k, v in t.items()),
    ]
    return "\n".join(lines)


#: ``info`` and ``solve`` warn when ``|S_c|`` is less than this share of the targets.
SMALL_COVERABLE_SHARE = 0.25
#: They warn when more than this share of the uncoverable targets is seen by flyable nodes that
#: are not candidates (lost to the candidate budget, not to the outposts) ...
CANDIDATE_LOSS_SHARE = 0.5
#: ... and those targets are at least this share of all targets.
CANDIDATE_LOSS_MIN_SHARE = 0.01
#: Flyable nodes that are not candidates whose visibility rows are computed to find what the
#: candidate budget loses: all of them when there are no more, else this many spread evenly
#: over them (the count is then a lower bound).
BUDGET_SAMPLE = 256


def coverage_check(problem, uavs: int | None = None) -> dict:
    """How much of the ground ``S_c`` is, and where the uncoverable targets are lost: to the
    components without a UAV, to the candidate budget (targets some flyable node of an active
    component sees but no candidate does: the visibility rows of the flyable nodes that are not
    candidates, all of them or :data:`BUDGET_SAMPLE` spread over them), or to the rest (the
    outposts, the terrain, the sensor).  Returns the figures (JSON-ready) and ``warnings``, one
    line each (without the ``tcover: warning:`` prefix)."""
    from tcover.model.coverage import coverable_by
    from tcover.model.visibility import Targets, view_bits

    cov = problem.coverage if uavs is None else problem.coverage_for(uavs)
    vis, graph, cands = problem.visibility, problem.graph, problem.candidates
    instance = problem.instance
    targets = vis.n_targets
    flyable = graph.n_flyable
    is_candidate = np.zeros(flyable, dtype=bool)
    is_candidate[cands.graph_node[cands.graph_node < flyable]] = True
    active = np.isin(graph.component[:flyable], np.asarray(cov.active_components, dtype=np.int64))
    pool = np.flatnonzero(active & ~is_candidate)
    chosen = pool
    if pool.size > BUDGET_SAMPLE:
        chosen = pool[np.unique(np.linspace(0, pool.size - 1, BUDGET_SAMPLE).round()
                                .astype(np.int64))]
    lost = 0
    if chosen.size and targets:
        rows = Targets(flat=vis.target_flat, xyz=vis.target_xyz, normals=vis.normals,
                       tangent_u=vis.tangent_u, tangent_v=vis.tangent_v)
        normal, partial = view_bits(problem.terrain, graph.xyz[chosen], rows, instance.sensor)
        sample = dataclasses.replace(vis, normal_bits=normal, partial_bits=partial)
        points = types.SimpleNamespace(xyz=graph.xyz[chosen])
        seen = coverable_by(sample, points, np.arange(chosen.size))  # the model's own rules
        lost = int((seen & ~cov.coverable).sum())
    cones = instance.sensor.cones is not None
    exact = chosen.size == pool.size and not cones  # with cones: pairs within the sample only
    share = cov.n_coverable / targets if targets else 1.0
    figures = {
        "coverable_share": round(share, 6),
        "small_share_threshold": SMALL_COVERABLE_SHARE,
        "uncoverable": cov.n_uncoverable,
        "lost_to_inactive_components": cov.n_lost_to_inactive,
        "lost_to_candidates": lost,
        "lost_to_candidates_exact": bool(exact),
        "flyable_not_candidates": int(pool.size),
        "flyable_checked": int(chosen.size),
    }
    spec = instance.candidates
    budget = (f"a smaller candidates.stride (now {cands.stride})"
              + (f" or a larger candidates.max (now {spec.max})" if spec.max is not None else ""))
    how = ("exact: every flyable node that is not a candidate checked" if exact else
           f"at least: {chosen.size:,} of the {pool.size:,} flyable nodes that are not "
           "candidates checked" + (", partial views paired among them only" if cones else ""))
    warnings = []
    if targets and share < SMALL_COVERABLE_SHARE:
        hints = []
        if lost:  # some flyable node sees what no candidate does
            hints.append(budget)
        if cones:
            hints.append("wider viewing cones (sensor.cones theta_max_deg)")
        if cov.n_lost_to_inactive:
            hints.append(f"more UAVs (--uavs; {cov.n_lost_to_inactive:,} targets are seen only "
                         "from components without one)")
        if not hints:
            hints.append("the outposts expose the rest: tcover exposure shows where")
        warnings.append(f"|S_c| is only {cov.n_coverable:,} of {targets:,} targets "
                        f"({share:.1%}, below {SMALL_COVERABLE_SHARE:.0%}): a plan that sees all "
                        f"of S_c sees little of the ground; try {'; '.join(hints)}")
    if (cov.n_uncoverable and lost > CANDIDATE_LOSS_SHARE * cov.n_uncoverable
            and lost >= CANDIDATE_LOSS_MIN_SHARE * targets):
        warnings.append(f"{lost:,} of the {cov.n_uncoverable:,} uncoverable targets "
                        f"({lost / cov.n_uncoverable:.0%}) are seen from flyable nodes that are "
                        f"not candidates ({how}): they are lost to the candidate budget, not to "
                        f"the outposts; {budget} covers them"
                        + ("" if not cones else ", as do wider viewing cones"))
    figures["warnings"] = warnings
    return figures


def _warn(lines: list[str]) -> None:
    for line in lines:
        print(f"tcover: warning: {line}", file=sys.stderr, flush=True)


def cmd_info(args: argparse.Namespace) -> int:
    instance = read_instance(args.instance)
    problem = build_problem(instance, uavs=args.uavs,
                            progress=None if args.quiet else _stderr_progress,
                            scheduler=args.scheduler)
    summary = problem.summary()
    check = coverage_check(problem)
    summary["coverage_check"] = check
    _warn(check["warnings"])
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(_format_info(summary, args.instance))
    return EXIT_OK


def cmd_solvers(args: argparse.Namespace) -> int:
    names = solver_names()
    width = max((len(n) for n in names), default=4)
    for name in names:
        solver = get_solver(name)
        state = "" if solver.available() else "  [not installed]"
        print(f"{name:<{width}}  {solver.description}{state}")
        print(f"{'':<{width}}  supports: {solver.capabilities.describe()}")
        for p in solver.parameters:
            print(f"{'':<{width}}  --param {p.name}={p.default}  {p.help}")
    return EXIT_OK


def _format_solution(solution: Solution, build_s: float) -> str:
    params = ", ".join(f"{k}={v}" for k, v in solution.params.items())
    fleet = solution.makespan_s is not None
    lines = [f"{solution.instance_name}: {solution.solver} ({params}), seed {solution.seed}, "
             f"{len(solution.uavs)} UAVs", "",
             "  UAV  viewpoints    length m" + ("  sorties  flight time" if fleet else "")]
    for u, plan in enumerate(solution.uavs):
        line = f"  {u + 1:>3}  {len(plan.viewpoints):>10}  {plan.length:>10.1f}"
        if fleet:
            line += f"  {len(plan.sorties):>7}  {_clock(plan.flight_time_s):>11}"
        lines.append(line)
        if fleet and len(plan.sorties) > 1:
            for k, sortie in enumerate(plan.sorties):
                lines.append(f"       s{k + 1:<3} {len(sortie.viewpoints):>6}  "
                             f"{sortie.length:>10.1f}  {'':>7}  "
                             f"{_clock(sortie.flight_time_s):>11}")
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
                     f"{c.unreached.reason()}")
    if fleet:
        lines.append(f"makespan     {_clock(solution.makespan_s)} (the last UAV lands)")
    lines += [
        f"status       {solution.status}"
        + ("" if solution.lower_bound is None else
           f"; lower bound {solution.lower_bound:.1f} m, gap {solution.gap:.2%}"),
        f"runtime      solver {solution.runtime_s:.3f} s, model build {build_s:.3f} s",
    ]
    return "\n".join(lines)


def _clock(seconds: float) -> str:
    """``h:mm:ss`` for a duration in seconds."""
    whole = int(round(seconds))
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def cmd_solve(args: argparse.Namespace) -> int:
    from tcover.formats.files import check_output_file

    if args.output:  # refused now, not after the whole solve
        check_output_file(args.output, args.overwrite)
    solver = named_solver(args.solver)  # a typo is refused before the instance is read
    instance = read_instance(args.instance)
    # before the model is built: support, parameter names and values, limits
    _, limit_warnings = check_before_build(solver, instance, args.param)
    _warn(limit_warnings)
    progress = None if args.quiet else _stderr_progress
    problem = build_problem(instance, uavs=args.uavs, progress=progress,
                            scheduler=args.scheduler)
    _warn(coverage_check(problem, args.uavs)["warnings"])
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

    def __init__(self, name: str, problem, stream=None, *, interval: float = PROGRESS_INTERVAL_S,
                 heartbeat: float = HEARTBEAT_S):
        self.name, self.problem = name, problem
        self.stream = sys.stderr if stream is None else stream
        self.interval, self.heartbeat = interval, heartbeat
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


def _format_verification(report: Verification, solution: Solution) -> str:
    if report.valid:
        return (f"valid: {len(solution.uavs)} UAVs, {solution.viewpoint_count} viewpoints, "
                f"{report.total_length:.1f} m flown; {report.seen} of {report.coverable} "
                f"coverable targets seen ({report.uncoverable} of {report.targets} uncoverable); "
                f"hidden along every segment ({report.segments} segments, every point checked, "
                "the margin held) and in the corridor"
                + ("" if report.makespan_s is None else
                   f"; sorties within the fleet's limits, makespan {_clock(report.makespan_s)}"))
    lines = [f"invalid: {len(report.violations)} violation"
             f"{'s' if len(report.violations) != 1 else ''}"]
    lines += [f"- {v.message}" for v in report.violations]
    return "\n".join(lines)


def _format_of(path: str) -> str | None:
    """The ``format`` a JSON file states, or ``None`` (unreadable, not JSON, no format); only
    regular files are opened."""
    from tcover.formats.files import input_problem
    from tcover.formats.instance import read_text
    from tcover.formats.validate import load_json

    if input_problem(path) is not None:
        return None
    try:
        data = load_json(read_text(path), str(path))
    except InputError:
        return None
    value = data.get("format") if isinstance(data, dict) else None
    return value if isinstance(value, str) else None


def _read_pair(args: argparse.Namespace, command: str):
    """The instance and solution of ``tcover COMMAND INSTANCE SOLUTION``; the two files given
    the other way round are refused saying so."""
    try:
        instance = read_instance(args.instance)
    except InputError:
        first, second = _format_of(args.instance), _format_of(args.solution)
        if (first or "").startswith("tcover-solution/") and \
                (second or "").startswith("tcover-instance/"):
            raise InputError(command, f"the two files are swapped: {args.instance} is a "
                             f"solution and {args.solution} an instance; write tcover "
                             f"{command} {args.solution} {args.instance}") from None
        raise
    return instance, read_solution(args.solution)


def cmd_verify(args: argparse.Namespace) -> int:
    instance, solution = _read_pair(args, "verify")
    report = verify_solution(instance, solution, uavs=args.uavs,
                             check_digest=not args.any_instance)
    print(_format_verification(report, solution))
    return EXIT_OK if report.valid else EXIT_INVALID


def cmd_suite(args: argparse.Namespace) -> int:
    from tcover.formats.files import check_output_folder
    from tcover.harness.suite import write_suite

    check_output_folder(args.output)
    paths = write_suite(args.spec, args.output, overwrite=args.overwrite)
    print(f"wrote {len(paths)} instances to {args.output}")
    return EXIT_OK


def cmd_optima(args: argparse.Namespace) -> int:
    from tcover.formats.files import check_output_file
    from tcover.harness.optima import write_optima

    output = args.output or str(Path(args.suite) / "optima.json")
    check_output_file(output, args.overwrite)
    data = write_optima(args.suite, output, time_limit=args.time_limit,
                        cross_check=not args.no_cpsat, overwrite=args.overwrite,
                        progress=None if args.quiet else
                        (lambda name: print(f"tcover: certifying {name}...", file=sys.stderr,
                                            flush=True)))
    records = data["instances"].values()
    certified = sum(r["certified"] for r in records)
    print(f"{certified} of {len(records)} optima certified (time limit {args.time_limit:g} s); "
          f"wrote {output}")
    return EXIT_OK


def cmd_gaps(args: argparse.Namespace) -> int:
    from tcover.formats.files import check_output_file
    from tcover.harness.gaps import mean_gaps, write_gaps

    for output in (args.output, args.record):  # refused now, not after every run
        if output is not None:
            check_output_file(output, args.overwrite)
    optima = args.optima or str(Path(args.suite) / "optima.json")
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    for name in solvers:
        named_solver(name)
    rows = write_gaps(args.suite, optima, solvers, args.output, args.record,
                      time_limit=args.time_limit, overwrite=args.overwrite,
                      progress=None if args.quiet else
                      (lambda what: print(f"tcover: {what}...", file=sys.stderr, flush=True)))
    for name, m in mean_gaps(rows).items():
        gap = "—" if m["mean_gap"] is None else f"{100 * m['mean_gap']:.2f}%"
        print(f"{name:<12} mean gap {gap:>8}  failed {m['failed']}/{m['runs']}")
    print(f"wrote {args.output}" + (f" and {args.record}" if args.record else ""))
    return EXIT_OK


def _int_list(text: str, what: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(what, f"expected integers separated by commas, got {text!r}") from None
    if not values or min(values) < 1:
        raise InputError(what, f"expected positive integers, got {text!r}")
    return sorted(set(values))


class Terminated(KeyboardInterrupt):
    """SIGTERM as an exception, so that everything on the way out cleans up (the atomic
    writer's temporary file, a bench's worker processes); exit status 143."""


def _interrupt(signum, frame):
    raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt


def cmd_bench(args: argparse.Namespace) -> int:
    from tcover.formats.files import check_output_folder
    from tcover.harness.bench import bench, parse_param_grid

    check_output_folder(args.output)
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    for name in solvers:
        named_solver(name)
    uavs = None if args.uavs is None else _int_list(args.uavs, "--uavs")
    grid = parse_param_grid(args.param, solvers)
    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            from tqdm import tqdm

            bar = tqdm(total=total, unit="run", file=sys.stderr, dynamic_ncols=True,
                       desc="tcover bench", mininterval=1.0)
        bar.update(done - bar.n)

    command = "tcover " + shlex.join(args.argv)
    try:  # SIGTERM raises Terminated (main): a killed bench stops its workers too
        counts = bench(args.suite, args.output, solvers, uavs=uavs, grid=grid, seeds=args.seeds,
                       cones=args.cones, time_limit=args.time_limit, workers=args.workers,
                       scheduler=args.scheduler, command=command,
                       progress=None if args.quiet else progress)
    finally:
        if bar is not None:
            bar.close()
    print(f"{counts['runs']} runs: {counts['verified']} verified, {counts['failed']} failed; "
          f"{counts['skipped']} already in {Path(args.output) / 'results.jsonl'}")
    return EXIT_INVALID if counts["failed"] else EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    from tcover.harness.report import write_report

    for path in write_report(args.folder, overwrite=args.overwrite):
        print(f"wrote {path}")
    return EXIT_OK


def _floats(text: str, what: str, counts: tuple[int, ...]) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(what, f"expected numbers separated by commas, got {text!r}") from None
    if len(values) not in counts or not all(math.isfinite(v) for v in values):
        raise InputError(what, f"expected {' or '.join(map(str, counts))} finite numbers, "
                         f"got {text!r}")
    return values


def _georef_for(terrain, origin: str | None):
    """The terrain's own georeference, or the local one ``--origin LON,LAT`` sets up."""
    from tcover.formats.geo import local_georeference

    if origin is not None:
        if terrain.georef is not None:
            raise InputError("--origin", "the instance's terrain has its own CRS; drop --origin")
        return local_georeference(*_floats(origin, "--origin", (2,)))
    if terrain.georef is None:
        raise InputError("--origin", "the instance has no CRS (its terrain is in local metres); "
                         "give --origin LON,LAT, the longitude and latitude of its (0, 0)")
    return terrain.georef


def _export_altitude(args: argparse.Namespace, terrain, margin: float):
    """The vertical datum of ``tcover export`` (the DEM's, or ``--vertical-datum``; ``None``
    when unknown), refusing ``--altitude amsl`` without one, and the line saying on stderr
    which reference the missions use."""
    from tcover.formats.geo import crs_vertical_datum, parse_vertical_datum

    declared = parse_vertical_datum(args.vertical_datum) if args.vertical_datum else None
    stated = crs_vertical_datum(terrain.georef.crs) if terrain.georef is not None else None
    if declared is not None and stated is not None and declared.name != stated.name:
        raise InputError("--vertical-datum", f"the DEM's CRS states {stated.name!r}, not "
                         f"{declared.name!r}; drop --vertical-datum")
    datum = stated or declared
    if args.altitude == "amsl":
        if datum is None:
            where = ("local metres placed with --origin" if terrain.georef is None else
                     f"its CRS {terrain.georef.crs_name!r} has no vertical part")
            raise InputError("--altitude", f"amsl needs the DEM's vertical datum, which it does "
                             f"not state ({where}); declare it with --vertical-datum (EGM96, "
                             "NAVD88, EPSG:5773, ...) or fly --altitude relative (the default)")
        if datum.metres != 1.0:
            raise InputError("--altitude", f"amsl: the DEM's heights are in {datum.name!r}, "
                             "not metres")
    if args.altitude == "relative":
        note = ("tcover: altitudes relative to each mission's take-off point (--altitude "
                "relative, MAVLink frame 3): arm each vehicle on the ground where its mission "
                "takes off" + ("" if datum else "; the DEM's vertical datum is unknown, so "
                               "--altitude amsl is not offered"))
    elif args.altitude == "terrain":
        note = ("tcover: warning: --altitude terrain (MAVLink frame 10): the autopilot flies "
                "these heights above its own terrain data, not this DEM; where the two differ "
                f"by more than the hidden margin ({margin:g} m) the flight leaves the hidden "
                "corridor")
    else:
        note = (f"tcover: altitudes above mean sea level in {datum.name} ({datum.source}; "
                "MAVLink frame 0): the autopilot's altitude must agree with it within the "
                f"hidden margin ({margin:g} m)")
    return datum, note


def cmd_export(args: argparse.Namespace) -> int:
    from tcover.formats.export import (
        build_missions,
        check_items,
        item_count,
        mission_paths,
        nofly_paths,
        write_missions,
    )
    from tcover.formats.files import check_output_folder
    from tcover.model.terrain import load_terrain

    check_output_folder(args.output)
    if args.write_solution is not None:
        if not args.simplify:
            raise InputError("--write-solution", "writes the simplified flight; add --simplify "
                             "(without it the solution file is already what is flown)")
        from tcover.formats.files import check_output_file

        check_output_file(args.write_solution, args.overwrite)  # before any work
    if args.altitude == "terrain" and args.format == "plan" and args.firmware == "px4":
        raise InputError("--altitude", "terrain: PX4 refuses terrain-frame mission items "
                         "(MAV_FRAME_GLOBAL_TERRAIN_ALT); export for ArduPilot (--firmware "
                         "ardupilot) or fly --altitude relative")
    instance, solution = _read_pair(args, "export")
    fleet = instance.fleet
    if fleet is not None and args.cruise_speed is not None:
        raise InputError("--cruise-speed", f"the instance's fleet sets the cruise speed "
                         f"(fleet.speed.cruise, {fleet.speed.cruise:g} m/s), which its flight "
                         "times assume; drop --cruise-speed")
    fleet_cruise = None if fleet is None else fleet.speed.cruise
    mission_paths(solution, args.format, args.output, overwrite=args.overwrite)  # before work
    if not args.no_fence and not args.overwrite:
        for path in nofly_paths(args.format, args.output):
            if path.exists():
                raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    terrain = load_terrain(instance.terrain, instance.base_dir)  # the datum, before the build
    _georef_for(terrain, args.origin)
    datum, altitude_line = _export_altitude(args, terrain, instance.flight.margin)
    problem = build_problem(instance, uavs=args.uavs)
    georef = _georef_for(problem.terrain, args.origin)
    if not args.no_verify:
        report = verify_solution(instance, solution, problem)
        if not report.valid:
            print(_format_verification(report, solution))
            print("tcover: refusing to export a plan that does not verify (--no-verify exports "
                  "it anyway)", file=sys.stderr)
            return EXIT_INVALID
    if args.simplify:
        from tcover.formats.simplify import simplify_solution

        fits = None if args.max_items is None else (
            lambda flight, views: item_count(len(flight), len(views), fleet_cruise is not None)
            <= args.max_items)
        simpler = simplify_solution(problem, solution, fits=fits)
        report = verify_solution(instance, simpler, problem)  # new geometry: checked again
        if not report.valid:
            print(_format_verification(report, simpler))
            print("tcover: the simplified flight does not verify; export without --simplify",
                  file=sys.stderr)
            return EXIT_INVALID
        for u, (old, new) in enumerate(zip(solution.uavs, simpler.uavs, strict=True)):
            if old.sorties is not None and new.sorties is not None:
                for k, (a, b) in enumerate(zip(old.sorties, new.sorties, strict=True)):
                    print(f"uav{u + 1}-s{k + 1}: {len(a.flight)} → {len(b.flight)} flight "
                          f"vertices, {a.length:.1f} → {b.length:.1f} m, "
                          f"{_clock(a.flight_time_s)} → {_clock(b.flight_time_s)}")
            elif len(old.viewpoints):
                print(f"UAV {u + 1}: {len(old.flight)} → {len(new.flight)} flight vertices, "
                      f"{old.length:.1f} → {new.length:.1f} m")
        solution = simpler
        if args.write_solution is not None:  # written with the missions, below
            solution = dataclasses.replace(
                solution, statistics={**solution.statistics,
                                      "simplified": {"from": str(args.solution)}})
    missions = build_missions(solution, problem.terrain, georef, fleet_cruise=fleet_cruise,
                              altitude=args.altitude, datum=datum.name if datum else None)
    if args.max_items is not None:
        check_items(missions, args.max_items, simplified=args.simplify)
    nofly = None
    if not args.no_fence:
        from tcover.formats.nofly import nofly_mask, nofly_polygons

        t = problem.terrain
        tolerance = max(t.dx, t.dy) if args.fence_tolerance is None else args.fence_tolerance
        flights = [plan.flight for plan in solution.uavs if len(plan.flight)]  # as flown
        nofly = nofly_polygons(t, nofly_mask(problem), tolerance, flights)
        if nofly.conflicts:
            print(f"tcover: warning: {nofly.conflicts} flight segment"
                  f"{'s' if nofly.conflicts != 1 else ''} meet the no-fly polygons (they pass "
                  "between two exposed nodes); a geofence would trip there: check them, or "
                  "export with --no-fence", file=sys.stderr)
    plan_options = {}
    if args.format == "plan":
        plan_options = {"firmware": args.firmware, "hover_speed": args.hover_speed,
                        "cruise_speed": 15.0 if args.cruise_speed is None else args.cruise_speed}
    print(altitude_line, file=sys.stderr)
    paths = write_missions(missions, args.format, args.output, crs_name=georef.crs_name,
                           overwrite=args.overwrite, nofly=nofly, georef=georef, **plan_options)
    width = max(len(str(p)) for p in paths)
    timed = any(m.flight_time_s is not None for m in missions)
    print(f"{'file':<{width}}  {'items':>6}  {'length m':>10}" + ("  flight time" if timed else ""))
    for path, mission in zip(paths, missions, strict=True):
        line = f"{str(path):<{width}}  {len(mission.items):>6}  {mission.length_m:>10.1f}"
        if mission.flight_time_s is not None:
            line += f"  {_clock(mission.flight_time_s):>11}"
        print(line)
    if timed and solution.makespan_s is not None:
        print(f"makespan {_clock(solution.makespan_s)} (the last UAV lands)")
    if args.write_solution is not None:  # what is flown is what was verified
        write_solution(solution, args.write_solution, overwrite=args.overwrite)
        print(f"wrote {args.write_solution}: the simplified flight as a solution (verified)")
    if nofly is not None:
        files = " and ".join(str(p) for p in nofly_paths(args.format, args.output))
        where = " and every .plan's geoFence" if args.format == "plan" else ""
        if nofly.polygons:
            print(f"no-fly: {len(nofly.polygons)} exclusion polygon"
                  f"{'s' if len(nofly.polygons) != 1 else ''}, {nofly.vertices:,} vertices "
                  f"(tolerance {nofly.tolerance:.4g} m) over {nofly.nodes:,} exposed nodes, in "
                  f"{files}{where}")
        else:
            print(f"no-fly: none (no exposed ground); {files} is empty")
    return EXIT_OK


EXPOSURE_LAYERS = ("exposure", "ceiling", "hidden-agl")


def cmd_exposure(args: argparse.Namespace) -> int:
    from tcover.formats.geo import write_raster
    from tcover.model.exposure import compute_exposure
    from tcover.model.problem import check_memory
    from tcover.model.terrain import load_terrain, terrain_shape

    if Path(args.output).suffix.lower() not in (".tif", ".tiff", ".npy"):
        raise InputError(args.output, "must end in .tif, .tiff or .npy")
    from tcover.formats.files import check_output_file

    check_output_file(args.output, args.overwrite)
    instance = read_instance(args.instance)
    check_memory(terrain_shape(instance.terrain, instance.base_dir), instance)
    terrain = load_terrain(instance.terrain, instance.base_dir)
    exposure = compute_exposure(terrain, instance.outposts, instance.flight)
    layer = {"exposure": exposure.exposure_ceiling, "ceiling": exposure.ceiling,
             "hidden-agl": exposure.exposure_ceiling - terrain.heights}[args.layer]
    values = np.where(terrain.valid, layer, np.nan)
    write_raster(args.output, values, terrain, overwrite=args.overwrite)
    if terrain.georef is None and not args.output.endswith(".npy"):
        print("tcover: note: the instance has no CRS; the raster is in its local metres",
              file=sys.stderr)
    seen = np.isfinite(values)
    print(f"wrote {args.output}: {args.layer}, {terrain.ny} × {terrain.nx} cells, "
          f"{int(seen.sum())} seen by an outpost at some altitude, "
          f"{int((terrain.valid & ~seen).sum())} never (+inf)")
    return EXIT_OK


#: ``make-instance`` builds the model to state the candidates and ``|S_c|`` when the grid has
#: at most this many nodes (a few seconds); for larger grids it says to run ``tcover info``.
MAKE_INSTANCE_BUILD_NODES = 50_000


def _dem_terrain(args: argparse.Namespace):
    """The DEM of ``make-instance`` loaded as its instance will load it."""
    from tcover.formats.instance import parse_instance
    from tcover.model.terrain import load_terrain

    spec = {"file": str(Path(args.dem).resolve()),
            **{k: v for k, v in (("cell_size", args.cell_size), ("crs", args.crs),
                                 ("nodata", args.nodata)) if v is not None}}
    instance = parse_instance(json.dumps({"format": "tcover-instance/1", "uavs": 1,
                                          "terrain": spec}), base_dir=Path.cwd())
    return load_terrain(instance.terrain, instance.base_dir)


def _lonlat_extent(grid) -> tuple[float, float, float, float]:
    """West, east, south, north of a georeferenced grid in WGS 84 degrees (its border
    sampled: a projected grid's edges are curves in longitude and latitude)."""
    t = np.linspace(0.0, 1.0, 33)
    xs = np.concatenate([grid.x0 + t * (grid.x1 - grid.x0), np.full(33, grid.x1),
                         grid.x0 + t * (grid.x1 - grid.x0), np.full(33, grid.x0)])
    ys = np.concatenate([np.full(33, grid.y0), grid.y0 + t * (grid.y1 - grid.y0),
                         np.full(33, grid.y1), grid.y0 + t * (grid.y1 - grid.y0)])
    lon, lat = grid.georef.to_lonlat(xs, ys)
    return float(lon.min()), float(lon.max()), float(lat.min()), float(lat.max())


def _outside_why(grid, frame: str, u: float, v: float) -> str:
    """Why ``(u, v)`` given in ``frame`` is outside the DEM: its extent in that frame, and a
    hint when the two coordinates swapped would fall inside."""

    def inside(a: float, b: float) -> bool:
        with np.errstate(all="ignore"):
            x, y = frame_metres(grid, frame, a, b)
        return math.isfinite(x) and math.isfinite(y) and grid.contains(x, y)

    if frame == "lonlat":
        w, e, s, n = _lonlat_extent(grid)
        extent = f"lon {w:.5f}..{e:.5f}, lat {s:.5f}..{n:.5f} (WGS 84)"
        order = "longitude first"
    elif grid.georef is not None:
        (a0, a1), (b0, b1) = (grid.georef.to_source(np.array([grid.x0, grid.x1]),
                                                    np.array([grid.y0, grid.y1])))
        (a0, a1), (b0, b1) = sorted((float(a0), float(a1))), sorted((float(b0), float(b1)))
        if grid.georef.kind == "geographic":
            extent = f"lon {a0:.5f}..{a1:.5f}, lat {b0:.5f}..{b1:.5f}"
            order = "longitude first"
        else:
            extent = f"x {a0:.10g}..{a1:.10g}, y {b0:.10g}..{b1:.10g}"
            order = "x (easting) first"
        extent += f" in its CRS ({grid.georef.crs_name})"
    else:
        extent = f"x {grid.x0:g}..{grid.x1:g} m, y {grid.y0:g}..{grid.y1:g} m"
        order = "x first"
    why = f"({u}, {v}) lies outside the DEM, which spans {extent}"
    if inside(v, u):
        why += f"; swapped? ({v}, {u}) is inside: write the {order}"
    return why


def _explain_outside(exc: InputError, args: argparse.Namespace, outposts, launch) -> InputError:
    """``make-instance``'s refusal of a position outside the DEM, restated with the DEM's
    extent in the frame the position was given in (and a hint at swapped coordinates)."""
    where = exc.where.split()
    if "lies outside the DEM" not in exc.why or where[0] not in ("--outpost", "--launch"):
        return exc
    points = outposts if where[0] == "--outpost" else launch
    k = int(where[1]) - 1 if len(where) > 1 else 0
    try:
        grid = _dem_terrain(args)
        why = _outside_why(grid, args.frame, points[k][0], points[k][1])
    except (InputError, IndexError, ValueError):
        return exc
    return InputError(exc.where, why)


def _describe_instance(args: argparse.Namespace) -> list[str]:
    """What ``make-instance`` built, for stderr: grid, CRS, cells, each outpost (and launch
    site) with its ground height, candidates and ``|S_c|`` (the model is built for small
    grids only)."""
    from tcover.model.terrain import load_terrain

    instance = read_instance(args.output)
    t = load_terrain(instance.terrain, instance.base_dir)
    crs = ("no CRS (local metres)" if t.georef is None else
           f"CRS {t.georef.crs_name} ({t.georef.kind})")
    lines = [f"{instance.name}: {t.ny} × {t.nx} nodes ({int(t.valid.sum()):,} valid), cells "
             f"{t.dx:.6g} × {t.dy:.6g} m, {crs}"]

    def where(x: float, y: float) -> str:
        place = f"({x:.1f}, {y:.1f}) m"
        if t.georef is not None:
            lon, lat = t.georef.to_lonlat(x, y)
            place += f" = lon {float(lon):.6f}, lat {float(lat):.6f}"
        return f"{place}, ground {float(t.height_at(x, y)):.1f} m"

    for k, o in enumerate(instance.outposts):
        lines.append(f"outpost {k + 1} at {where(o.x, o.y)}, mast {o.mast:g} m"
                     + ("" if o.range is None else f", range {o.range:g} m"))
    fleet = instance.fleet
    if fleet is not None and fleet.launch is not None:
        for k, (x, y) in enumerate(dict.fromkeys(fleet.launch_sites(instance.uavs))):
            lines.append(f"launch site {k + 1} at {where(x, y)}")
    if t.ny * t.nx <= MAKE_INSTANCE_BUILD_NODES:
        try:
            problem = build_problem(instance)
        except InputError as exc:
            lines.append(f"candidates and |S_c| not computed: {exc}")
        else:
            cov = problem.coverage
            lines.append(f"{problem.candidates.count:,} candidate viewpoints (stride "
                         f"{problem.candidates.stride}); |S_c| = {cov.n_coverable:,} of "
                         f"{problem.visibility.n_targets:,} targets "
                         f"({cov.n_coverable / max(problem.visibility.n_targets, 1):.1%})")
            lines += [f"warning: {w}" for w in coverage_check(problem)["warnings"]]
    else:
        spec = instance.candidates
        lines.append(f"candidates: stride {spec.stride}"
                     + ("" if spec.max is None else f", at most {spec.max}")
                     + f"; |S_c| needs the model built: tcover info {args.output}")
    return lines


def cmd_make_instance(args: argparse.Namespace) -> int:
    from tcover.formats.files import check_output_file
    from tcover.formats.make_instance import make_instance

    check_output_file(args.output, args.overwrite)  # before the DEM is read
    outposts = [_floats(o, "--outpost", (3, 4)) for o in args.outpost]
    launch = [_floats(site, "--launch", (2,)) for site in args.launch]
    try:
        text = _make_instance_text(args, make_instance, outposts, launch)
    except InputError as exc:
        raise _explain_outside(exc, args, outposts, launch) from None
    from tcover.formats.files import write_text_atomic

    write_text_atomic(args.output, text, overwrite=args.overwrite)
    if not args.quiet:
        for line in _describe_instance(args):
            print(f"tcover: {line}", file=sys.stderr, flush=True)
    print(f"wrote {args.output}")
    return EXIT_OK


def _make_instance_text(args: argparse.Namespace, make_instance, outposts, launch) -> str:
    return make_instance(args.dem, args.output, uavs=args.uavs,
                         outposts=outposts,
                         frame=args.frame, name=args.name, cell_size=args.cell_size,
                         crs=args.crs, nodata=args.nodata,
                         flight={"clearance": args.clearance, "max_agl": args.max_agl,
                                 "margin": args.margin},
                         sensor_range=args.sensor_range, cones=args.cones,
                         candidates={"stride": args.stride, "max": args.max_candidates},
                         launch=launch,
                         fleet={"cruise": args.cruise, "climb": args.climb,
                                "descent": args.descent, "capture": args.capture,
                                "return": True if args.return_ else None,
                                "endurance": args.endurance, "max_length": args.max_length,
                                "sorties": args.sorties, "turnaround": args.turnaround,
                                "objective": args.objective})


def cmd_plot(args: argparse.Namespace) -> int:
    from tcover.formats.files import check_output_file, write_bytes_atomic
    from tcover.formats.plot import plot_map

    check_output_file(args.output, args.overwrite)  # before the model is built
    if args.coverage_by_uav and not args.solution:
        raise InputError("--coverage-by-uav", "colours what each UAV of a plan sees; give the "
                         "solution file too")
    if args.solution:
        instance, solution = _read_pair(args, "plot")
    else:
        instance, solution = read_instance(args.instance), None
    if solution is not None:
        check_instance_digest(instance, solution, hint="")
    uavs = len(solution.uavs) if solution is not None and solution.uavs else None
    problem = build_problem(instance, uavs=uavs)
    if args.output.lower().endswith(".html"):
        from tcover.formats.plot import plot_html

        data = plot_html(problem, solution).encode("utf-8")
    else:
        data = plot_map(problem, solution, view=args.view, coverage_by_uav=args.coverage_by_uav)
    write_bytes_atomic(args.output, data, overwrite=args.overwrite)
    print(f"wrote {args.output}")
    return EXIT_OK


def _number_at_least(kind: type, minimum: float, what: str):
    """An argparse type: a finite ``kind`` number that is at least ``minimum`` (``inf``, or
    ``1e400``, which reads as it, would overflow whatever it is given to)."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text}")
        if not value >= minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {text}")
        return value

    return parse


_positive_int = _number_at_least(int, 1, "an integer")
_non_negative_float = _number_at_least(float, 0.0, "a number")


def _positive_float(text: str) -> float:
    """An argparse type: a finite number above 0 (speeds, time limits)."""
    value = _non_negative_float(text)
    if value == 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tcover", description="Hidden multi-UAV terrain coverage.")
    parser.add_argument("--version", action="version", version=f"tcover {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    info = sub.add_parser("info", help="build an instance's model and print its figures",
                          description="Build the model of an instance (exposure surface, hidden "
                          "flight graph, candidates, visibility) and print its figures.")
    info.add_argument("instance", help="instance file (tcover-instance/1 JSON)")
    info.add_argument("--uavs", type=_positive_int, default=None,
                      help="number of UAVs (default: the instance's)")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.add_argument("--quiet", action="store_true", help="no progress on stderr")
    info.add_argument("--scheduler", default=None, metavar="ADDRESS",
                      help="compute the visibility rows on this Dask distributed scheduler, "
                      "e.g. tcp://host:8786 (the dask extra)")
    info.set_defaults(func=cmd_info)

    solvers = sub.add_parser("solvers", help="list the registered solvers",
                             description="List the registered solvers, what they support and "
                             "their parameters.")
    solvers.set_defaults(func=cmd_solvers)

    solve_cmd = sub.add_parser("solve", help="plan paths with a solver",
                               description="Plan hidden covering paths with a solver, print a "
                               "table per UAV and the totals, and write the solution file.")
    solve_cmd.add_argument("instance", help="instance file (tcover-instance/1 JSON)")
    solve_cmd.add_argument("--solver", required=True, help="solver name (see tcover solvers)")
    solve_cmd.add_argument("--uavs", type=_positive_int, default=None,
                           help="number of UAVs (default: the instance's)")
    solve_cmd.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                           help="a solver parameter (repeatable)")
    solve_cmd.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    solve_cmd.add_argument("--time-limit", type=_positive_float, default=None,
                           metavar="SECONDS", help="stop and return the best plan so far")
    solve_cmd.add_argument("-o", "--output", default=None, help="write the solution file here")
    solve_cmd.add_argument("--overwrite", action="store_true", help="replace an existing file")
    solve_cmd.add_argument("--save-interrupted", action="store_true",
                           help="after Ctrl-C, still print and write (-o) the best plan so far "
                           "(marked: status time_limit, statistics.interrupted); exit status "
                           "130 all the same")
    solve_cmd.add_argument("--quiet", action="store_true", help="no progress on stderr")
    solve_cmd.add_argument("--scheduler", default=None, metavar="ADDRESS",
                           help="compute the visibility rows on this Dask distributed "
                           "scheduler, e.g. tcp://host:8786 (the dask extra)")
    solve_cmd.set_defaults(func=cmd_solve)

    verify = sub.add_parser("verify", help="check a solution against its instance",
                            description="Check a solution with the reference line-of-sight "
                            "rule: exit 0 if valid, 1 with the violations, 2 for bad input.")
    verify.add_argument("instance", help="instance file")
    verify.add_argument("solution", help="solution file (tcover-solution/1 JSON)")
    verify.add_argument("--uavs", type=_positive_int, default=None,
                        help="UAVs the plan must cover the coverable set with and may use at most "
                        "(default: the instance's)")
    verify.add_argument("--any-instance", action="store_true",
                        help="check even if the solution records another instance's digest")
    verify.set_defaults(func=cmd_verify)

    suite = sub.add_parser("suite", help="write the instance files of a suite spec",
                           description="Expand a suite spec (tcover-suite/1) into one instance "
                           "file per instance; the same spec always gives the same files.")
    suite.add_argument("spec", help="suite spec file (tcover-suite/1 JSON)")
    suite.add_argument("-o", "--output", required=True, help="folder for the instance files")
    suite.add_argument("--overwrite", action="store_true", help="replace existing files")
    suite.set_defaults(func=cmd_suite)

    optima = sub.add_parser("optima", help="certify the optimum of every instance of a suite",
                            description="Solve every instance of a suite folder with milp "
                            "(cross-checked by cpsat), verify, and write the optima file.")
    optima.add_argument("suite", help="folder of instance files")
    optima.add_argument("-o", "--output", default=None,
                        help="optima file (default SUITE/optima.json)")
    optima.add_argument("--time-limit", type=_positive_float, default=60.0,
                        help="seconds per instance and exact solver (default 60)")
    optima.add_argument("--no-cpsat", action="store_true", help="skip the CP-SAT cross-check")
    optima.add_argument("--overwrite", action="store_true")
    optima.add_argument("--quiet", action="store_true")
    optima.set_defaults(func=cmd_optima)

    gaps = sub.add_parser("gaps", help="optimality gaps of solvers on a suite with optima",
                          description="Run solvers on every instance of a suite, verify, and "
                          "write the gap report (and a JSON record for regression tests).")
    gaps.add_argument("suite", help="folder of instance files")
    gaps.add_argument("--optima", default=None, help="optima file (default SUITE/optima.json)")
    gaps.add_argument("--solvers", default="pdv,decoupled-a,decoupled-b,milp,cpsat")
    gaps.add_argument("-o", "--output", default="reports/gaps.md")
    gaps.add_argument("--record", default=None, help="also write the gaps as JSON here")
    gaps.add_argument("--time-limit", type=_positive_float, default=60.0)
    gaps.add_argument("--overwrite", action="store_true")
    gaps.add_argument("--quiet", action="store_true")
    gaps.set_defaults(func=cmd_gaps)

    bench = sub.add_parser("bench", help="run solvers over a suite and record verified results",
                           description="Run every (instance, solver, parameters, UAVs, seed) "
                           "of a suite, verify each solution and append one row per run to "
                           "OUTPUT/results.jsonl; rerunning skips finished runs.")
    bench.add_argument("suite", help="folder of instance files")
    bench.add_argument("--solvers", default="pdv,decoupled-a,decoupled-b")
    bench.add_argument("--uavs", default=None,
                       help="UAV counts, e.g. 2,3,4,5 (default: each instance's own)")
    bench.add_argument("--cones", action="store_true",
                       help="use viewing cones (the instance's, or the defaults) everywhere")
    bench.add_argument("--param", action="append", default=[], metavar="NAME=V1,V2,...",
                       help="sweep a parameter of the solvers that have it (repeatable)")
    bench.add_argument("--seeds", type=_positive_int, default=1, help="seeds 0..N-1 (1)")
    bench.add_argument("--time-limit", type=_positive_float, default=None,
                       help="seconds per run (default: the solvers' own caps)")
    bench.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1,
                       help="local processes (default: one per core)")
    bench.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on this Dask distributed scheduler, e.g. tcp://host:8786")
    bench.add_argument("-o", "--output", required=True, help="folder for results.jsonl")
    bench.add_argument("--quiet", action="store_true", help="no progress bar")
    bench.set_defaults(func=cmd_bench)

    exp = sub.add_parser("export", help="ground-station missions and map files of a solution",
                         description="Write one file per mission into a folder: per UAV "
                         "(uav1.plan, ...), or per sortie of a fleet plan (uav1-s1.plan, "
                         "uav1-s2.plan, ...): QGroundControl plans, QGC WPL 110 waypoints, "
                         "GeoJSON or KML, in WGS 84, altitudes relative to each mission's "
                         "take-off point unless --altitude says otherwise; and the no-fly "
                         "area as no-fly.geojson (and the .plan's geofence). The solution is "
                         "verified first.")
    exp.add_argument("instance", help="instance file")
    exp.add_argument("solution", help="solution file")
    exp.add_argument("--format", required=True, choices=("plan", "waypoints", "geojson", "kml"))
    exp.add_argument("-o", "--output", required=True, help="folder for the files")
    exp.add_argument("--origin", default=None, metavar="LON,LAT",
                     help="for an instance without CRS: where its (0, 0) metres are")
    exp.add_argument("--firmware", default="px4", choices=("px4", "ardupilot", "generic"))
    exp.add_argument("--cruise-speed", type=_positive_float, default=None,
                     help="m/s (default 15) for the .plan; a fleet instance sets its own")
    exp.add_argument("--hover-speed", type=_positive_float, default=5.0, help="m/s")
    exp.add_argument("--uavs", type=_positive_int, default=None,
                     help="UAV count the plan is verified for (default: the instance's)")
    exp.add_argument("--no-verify", action="store_true", help="export even if it does not verify")
    exp.add_argument("--simplify", action="store_true",
                     help="replace runs of flight vertices by hidden straight chords (fewer "
                     "waypoints); the result is verified again")
    exp.add_argument("--max-items", type=_positive_int, default=None, metavar="N",
                     help="refuse a mission of more than N items (exit 2), or with --simplify "
                     "simplify further until it fits")
    exp.add_argument("--write-solution", default=None, metavar="FILE",
                     help="with --simplify: also write the simplified flight as a solution "
                     "file (verify and plot accept it)")
    exp.add_argument("--altitude", default="relative", choices=("relative", "terrain", "amsl"),
                     help="altitude reference: relative to each mission's take-off point "
                     "(MAVLink frame 3, the default), terrain-following above the ground "
                     "(frame 10, ArduPilot), or above mean sea level (frame 0; needs the DEM's "
                     "vertical datum)")
    exp.add_argument("--vertical-datum", default=None, metavar="DATUM",
                     help="the DEM's vertical datum when its CRS does not state it (EGM96, "
                     "EGM2008, NAVD88, EPSG:5773, ...)")
    exp.add_argument("--fence-tolerance", type=_non_negative_float, default=None, metavar="M",
                     help="metres the no-fly polygons may be simplified by (default: one cell; "
                     "0: unsimplified)")
    exp.add_argument("--no-fence", action="store_true",
                     help="no geofence in the .plan and no no-fly files")
    exp.add_argument("--overwrite", action="store_true")
    exp.set_defaults(func=cmd_export)

    ras = sub.add_parser("exposure", help="the exposure surface as a georeferenced raster",
                         description="Write the exposure surface of all outposts (the lowest "
                         "altitude any outpost sees above each cell; +inf where none does) as a "
                         "GeoTIFF in the DEM's CRS, or .npy.")
    ras.add_argument("instance", help="instance file")
    ras.add_argument("-o", "--output", required=True, help="a .tif/.tiff or .npy file")
    ras.add_argument("--layer", default="exposure", choices=EXPOSURE_LAYERS,
                     help="exposure (m), ceiling (highest hidden flight altitude, m) or "
                     "hidden-agl (exposure minus terrain, m)")
    ras.add_argument("--overwrite", action="store_true")
    ras.set_defaults(func=cmd_exposure)

    plot = sub.add_parser("plot", help="a map of an instance and (optionally) its plan",
                          description="Hillshade, the no-fly (exposed) area, outposts, launch "
                          "sites, each UAV's path, viewpoints and landings, and coverage (seen, "
                          "unseen, uncoverable; or by UAV) as a PNG, in the DEM's coordinates.")
    plot.add_argument("instance", help="instance file")
    plot.add_argument("solution", nargs="?", default=None, help="solution file (optional)")
    plot.add_argument("-o", "--output", required=True,
                      help="PNG file, or .html for an interactive 3D view (needs plotly)")
    plot.add_argument("--view", default="2d", choices=("2d", "3d"),
                      help="3d adds a perspective view beside the map")
    plot.add_argument("--coverage-by-uav", action="store_true",
                      help="colour the seen ground by the UAV that sees it (who sees what)")
    plot.add_argument("--overwrite", action="store_true")
    plot.set_defaults(func=cmd_plot)

    make = sub.add_parser("make-instance", help="an instance file for a DEM",
                          description="Write a tcover-instance/1 file for a DEM (GeoTIFF, "
                          ".asc, .npy, .npz) with outposts (and a fleet's launch sites) by "
                          "longitude/latitude or in the DEM's CRS.")
    make.add_argument("dem", help="the DEM file; the instance refers to it by relative path")
    make.add_argument("-o", "--output", required=True, help="instance file to write")
    make.add_argument("--uavs", type=_positive_int, required=True)
    make.add_argument("--outpost", action="append", default=[], metavar="LON,LAT,MAST[,RANGE]",
                      help="an outpost (repeatable); metres for mast and range")
    make.add_argument("--frame", default="lonlat", choices=("lonlat", "crs"),
                      help="outposts in longitude/latitude (default) or the DEM's own "
                      "coordinates")
    make.add_argument("--name", default=None)
    make.add_argument("--cell-size", type=float, default=None,
                      help="for .npy/.npz: cell size in the DEM's units")
    make.add_argument("--crs", default=None, help="the DEM's CRS when the file has none")
    make.add_argument("--nodata", type=float, default=None, help="value marking missing cells")
    make.add_argument("--clearance", type=_non_negative_float, default=10.0)
    make.add_argument("--max-agl", type=_non_negative_float, default=120.0)
    make.add_argument("--margin", type=_non_negative_float, default=2.0)
    make.add_argument("--sensor-range", type=_non_negative_float, default=None)
    make.add_argument("--cones", action="store_true", help="use the default viewing cones")
    make.add_argument("--stride", type=_positive_int, default=1)
    make.add_argument("--max-candidates", type=_positive_int, default=None)
    fleet = make.add_argument_group(
        "fleet", "any of these writes a fleet section (missions: launch sites, speeds, limits, "
        "sorties); the instance's checks name its keys (fleet.speed.cruise, ...)")
    finite = _number_at_least(float, -math.inf, "a number")
    fleet.add_argument("--launch", action="append", default=[], metavar="LON,LAT",
                       help="a launch site, in the outposts' frame: once for one site shared by "
                       "all UAVs, or once per UAV; it must be flyable")
    fleet.add_argument("--cruise", type=finite, default=None, metavar="M/S",
                       help="horizontal speed (default 12)")
    fleet.add_argument("--climb", type=finite, default=None, metavar="M/S",
                       help="vertical climb speed (default 3)")
    fleet.add_argument("--descent", type=finite, default=None, metavar="M/S",
                       help="vertical descent speed (default 2)")
    fleet.add_argument("--capture", type=finite, default=None, metavar="S",
                       help="seconds hovering per viewpoint (default 0)")
    fleet.add_argument("--endurance", type=finite, default=None, metavar="S",
                       help="seconds of flight per sortie")
    fleet.add_argument("--max-length", type=finite, default=None, metavar="M",
                       help="metres of flight per sortie")
    fleet.add_argument("--sorties", type=_number_at_least(int, -2**31, "an integer"),
                       default=None, metavar="N", help="most sorties per UAV (default 1)")
    fleet.add_argument("--turnaround", type=finite, default=None, metavar="S",
                       help="seconds between two sorties (default 0)")
    fleet.add_argument("--return", dest="return_", action="store_true",
                       help="every sortie lands where it took off (closed tours)")
    fleet.add_argument("--objective", default=None, choices=("length", "makespan"),
                       help="sum of lengths (default) or the time the last UAV lands")
    make.add_argument("--overwrite", action="store_true")
    make.add_argument("--quiet", action="store_true",
                      help="do not describe what was built on stderr")
    make.set_defaults(func=cmd_make_instance)

    report = sub.add_parser("report", help="tables and figures from a bench's results",
                            description="Write FOLDER/report.md and PNG figures recomputed "
                            "from FOLDER/results.jsonl.")
    report.add_argument("folder", help="a bench's output folder")
    report.add_argument("--overwrite", action="store_true")
    report.set_defaults(func=cmd_report)
    return parser


def package_version() -> str:
    """The installed package's version (``importlib.metadata``; the source's when tcover runs
    uninstalled)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tcover")
    except PackageNotFoundError:
        from tcover import __version__

        return __version__


#: Options whose value is a list of coordinates that may begin with a minus sign.
COORDINATE_OPTIONS = ("--outpost", "--launch", "--origin")


def check_negative_values(argv: Sequence[str]) -> None:
    """Refuse ``--outpost -105.6,40.3,5`` (argparse reads a value that starts with ``-`` as an
    option and would say only "expected one argument"), explaining the ``=``."""
    for option, value in zip(argv[:-1], argv[1:], strict=True):
        if option in COORDINATE_OPTIONS and value.startswith("-") and len(value) > 1 \
                and (value[1].isdigit() or value[1] == "."):
            raise InputError(option, f"the value {value!r} starts with '-', which reads as an "
                             f"option; write {option}={value}")


def _on_sigterm():
    """Make SIGTERM raise :class:`Terminated` (main thread only); returns what to restore."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.signal(signal.SIGTERM, _interrupt)
    return signal.SIG_DFL if previous is None else previous


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``tcover`` command; returns the exit status (130 after Ctrl-C, 143 after
    SIGTERM: both clean up on the way out)."""
    previous_sigterm = _on_sigterm()
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        check_negative_values(argv)
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # --version, --help: printed, nothing to run
            return exc.code if isinstance(exc.code, int) else EXIT_OK
        args.argv = argv
        status = args.func(args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below
        return status
    except InputError as exc:
        print(f"tcover: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Terminated:
        print("tcover: terminated", file=sys.stderr)
        return 143  # 128 + SIGTERM
    except KeyboardInterrupt:
        print("tcover: interrupted", file=sys.stderr)
        return 130  # 128 + SIGINT
    except BrokenPipeError:  # the reader went away (| head): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    finally:
        if previous_sigterm is not None:
            signal.signal(signal.SIGTERM, previous_sigterm)


if __name__ == "__main__":
    sys.exit(main())
