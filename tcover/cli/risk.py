"""``tcover risk``: how often a plan is seen in worlds drawn within the errors (Monte Carlo)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tcover.cli.common import EXIT_OK, floats
from tcover.cli.inputs import read_pair
from tcover.errors import InputError
from tcover.formats.files import write_bytes_atomic, write_text_atomic
from tcover.model.problem import check_memory, terrain_shape
from tcover.model.terrain import load_terrain
from tcover.planner.plot import plot_risk
from tcover.risk import ErrorModel, assess_risk, stated_errors
from tcover.verify import check_instance_digest


def error_model(args: argparse.Namespace, stated: ErrorModel) -> ErrorModel:
    """The worlds' errors: each option given, else what the instance states."""
    nav = (stated.nav_horizontal, stated.nav_vertical) if args.navigation is None else \
        floats(args.navigation, "--navigation", (2,))
    if min(nav) < 0:
        raise InputError("--navigation", f"{args.navigation}: errors are at least 0 m")
    bound = stated.dem_bound if args.dem_error is None else args.dem_error
    sigma = args.dem_sigma if args.dem_sigma is not None else (
        stated.dem_sigma if args.dem_error is None else bound / 2)
    return ErrorModel(
        outpost_position=_pick(args.outpost_error, stated.outpost_position),
        mast=_pick(args.mast_error, stated.mast),
        dem_sigma=sigma, dem_bound=bound,
        correlation_length=_pick(args.correlation_length, stated.correlation_length),
        nav_horizontal=nav[0], nav_vertical=nav[1], extremes=args.extremes)


def _pick(given, stated):
    """The option's value if given, else the instance's."""
    return stated if given is None else given


def cmd_risk(args: argparse.Namespace) -> int:
    instance, solution = read_pair(args, "risk")
    check_instance_digest(instance, solution, hint="")
    check_memory(terrain_shape(instance.terrain, instance.base_dir), instance)
    terrain = load_terrain(instance.terrain, instance.base_dir)
    errors = error_model(args, stated_errors(instance, terrain))
    step = max(args.worlds // 10, 1)

    def progress(done: int, total: int) -> None:
        if done % step == 0 or done == total:
            print(f"tcover: {done} of {total} worlds checked", file=sys.stderr)

    risk = assess_risk(instance, terrain, solution, errors, args.worlds, args.seed, progress,
                       coverage=args.coverage, reference_sample=args.reference_sample)
    flights = [np.asarray(p.flight, dtype=float) for p in solution.uavs]
    worst = sorted(((float(share), u, k) for u, shares in enumerate(risk.segment_seen)
                    for k, share in enumerate(shares) if share > 0), reverse=True)[:5]
    lines = [f"worlds       {risk.worlds} (seed {args.seed}): {errors.describe()}",
             f"seen         in {risk.seen_worlds} of {risk.worlds} worlds "
             f"({risk.seen_share:.1%}); expected seen length {risk.seen_length.mean():.1f} m "
             f"(at least: per segment the longest part one outpost sees)",
             f"corridor     left (below the clearance or above max_agl over the true terrain) "
             f"in {risk.outside_worlds} of {risk.worlds} worlds"]
    if risk.coverage is not None:
        lines.append(f"coverage     of the targets the plan sees over the DEM, it still sees "
                     f"{risk.coverage.mean():.2%} on average, {risk.coverage.min():.2%} at worst; "
                     f"{int((risk.target_missed >= 0.1).sum())} targets are missed in a tenth of "
                     "the worlds or more")
    if risk.reference_checked:
        lines.append(f"reference    {risk.reference_checked} segments re-checked with the plain "
                     "reference, every point: all agree with the kernel")
    lines += [f"segment      UAV {u + 1} segment {k + 1}: seen in {share:.1%} of the worlds"
              for share, u, k in worst]
    print("\n".join(lines))
    if args.output:
        write_text_atomic(args.output, json.dumps(risk.to_dict(errors, args.seed), indent=1)
                          + "\n", overwrite=args.overwrite)
        print(f"wrote {args.output}")
    if args.map:
        title = (f"{instance.name}: {solution.solver} plan seen in {risk.seen_share:.1%} of "
                 f"{risk.worlds} worlds\n{errors.describe()}")
        write_bytes_atomic(args.map, plot_risk(terrain, instance.outposts, flights,
                                               risk.segment_seen, title,
                                               fmt=Path(args.map).suffix.lower()[1:]),
                           overwrite=args.overwrite)
        print(f"wrote {args.map}")
    return EXIT_OK
