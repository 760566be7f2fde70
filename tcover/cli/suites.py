"""The harness commands: ``suite``, ``optima``, ``gaps``, ``bench`` and ``report``."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from tqdm import tqdm

from tcover.cli.common import EXIT_INVALID, EXIT_OK
from tcover.errors import InputError
from tcover.formats.files import check_output_file
from tcover.harness.bench import bench, parse_param_grid
from tcover.harness.gaps import mean_gaps, write_gaps
from tcover.harness.optima import write_optima
from tcover.harness.report import write_report
from tcover.harness.suite import write_suite
from tcover.solve import named_solver


def cmd_suite(args: argparse.Namespace) -> int:

    paths = write_suite(args.spec, args.output, overwrite=args.overwrite)
    print(f"wrote {len(paths)} instances to {args.output}")
    return EXIT_OK


def cmd_optima(args: argparse.Namespace) -> int:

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


def cmd_bench(args: argparse.Namespace) -> int:

    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    for name in solvers:
        named_solver(name)
    uavs = None if args.uavs is None else _int_list(args.uavs, "--uavs")
    grid = parse_param_grid(args.param, solvers)
    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:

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

    for path in write_report(args.folder, overwrite=args.overwrite):
        print(f"wrote {path}")
    return EXIT_OK
