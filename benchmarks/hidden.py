"""Every flight edge hidden at every point: a dense-sampling audit of the exact edge test.

Run from the repository root::

    python benchmarks/hidden.py -o reports/hidden.md --overwrite

For every instance of ``instances/suite45/`` and ``instances/real/`` it builds the model, samples
every flight-graph edge and every segment of a ``pdv`` plan ``--per-cell`` times per cell side
(100 by default) with the point line-of-sight rule, each sample raised by the margin (less the
build's micrometre), and counts the edges with a sample in view, below the floor or above
``max_agl`` — 0 wherever the exact test of :mod:`tcover.model.hidden` is right.  It also records the
graph (edges, components), ``|S_c|`` and the verified ``pdv`` length.

``--json FILE`` writes the figures as JSON; ``--baseline FILE`` adds the columns of another run's
JSON beside them (how the sampled test of an older checkout compared, for instance: run this
script with ``--no-audit --json old.json`` and ``PYTHONPATH`` pointing at that checkout).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from tcover.formats.files import write_text_atomic
from tcover.formats.instance import read_instance
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

ROOT = Path(__file__).resolve().parent.parent


def instance_paths() -> list[Path]:
    """suite45 and the real DEMs; the mission variants of a DEM share its flight graph, so
    only the instances without a fleet are audited."""
    suite = sorted((ROOT / "instances" / "suite45").glob("s45-*.json"))
    real = sorted(p for p in (ROOT / "instances" / "real").glob("*.json")
                  if '"fleet"' not in p.read_text())
    return suite + real


def measure(path: Path, per_cell: int, audit: bool) -> dict:
    instance = read_instance(path)
    problem = build_problem(instance)
    graph = problem.graph
    solution = solve(problem, "pdv")
    report = verify_solution(instance, solution, problem)
    row = {"instance": path.stem, "edges_tested": int(graph.edges_tested),
           "edges": int(graph.n_edges), "components": int(graph.n_components),
           "coverable": int(problem.coverage.n_coverable),
           "pdv_length": report.total_length if report.valid else None,
           "pdv_valid": report.valid, "flight_graph_s": problem.timings["flight_graph"]}
    if audit:
        from tcover.harness.audit import audit_segments, flight_segments, graph_edges
        from tcover.model.hidden import raise_for

        lift = raise_for(instance.flight.margin)
        start = time.perf_counter()
        a, b = graph_edges(graph)
        counts = audit_segments(problem.terrain, problem.exposure, instance.flight, a, b,
                                per_cell=per_cell, raise_by=lift)
        plan = [audit_segments(problem.terrain, problem.exposure, instance.flight,
                               *flight_segments(p.flight), per_cell=per_cell, raise_by=lift)
                for p in solution.uavs if len(p.flight)]
        plan = np.concatenate(plan) if plan else np.zeros((0, 3), dtype=np.int64)
        row.update(audit_s=time.perf_counter() - start,
                   edges_seen=int((counts[:, 0] > 0).sum()),
                   edges_low=int((counts[:, 1] > 0).sum()),
                   edges_high=int((counts[:, 2] > 0).sum()),
                   plan_segments=len(plan), plan_segments_bad=int(plan.any(axis=1).sum()))
    return row


def _fmt(value, spec="") -> str:
    return "—" if value is None else format(value, spec)


def render(rows: list[dict], baseline: dict, per_cell: int, command: str,
           baseline_note: str = "") -> str:
    total = lambda key: sum(r.get(key, 0) for r in rows)  # noqa: E731
    lines = [
        "# Hidden at every point: the exact edge test, audited by dense sampling", "",
        f"Written by `{command}` on {platform.node()} ({platform.platform()}, Python "
        f"{platform.python_version()}, {os.cpu_count()} CPUs).", "",
        "Every flight-graph edge and every segment of a `pdv` plan is sampled "
        f"{per_cell} times per cell side with the point line-of-sight rule, each sample raised "
        "by the margin (less the build's micrometre); an edge counts as *seen* (*low*, *high*) "
        "if any sample is in view of an outpost in range (below the floor, above `max_agl`). "
        "The flight graph keeps a segment only if the exact test of `tcover/model/hidden.py` proves "
        "every point of it hidden and in the corridor. *Segments tested* are the neighbour "
        "segments of every level the build checks; *graph edges* are those it kept plus the "
        "vertical moves between levels.", "",
        f"**Totals:** {total('edges')} edges audited, **{total('edges_seen')} seen, "
        f"{total('edges_low')} low, {total('edges_high')} high**; "
        f"{total('plan_segments')} plan segments, **{total('plan_segments_bad')}** with a "
        "violation.", ""]
    head = ("| instance | segments tested | graph edges | components | `|S_c|` | pdv m | "
            "seen | low | high | plan segments (bad) | build s | audit s |")
    rule = "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    if baseline:
        head += " before: graph edges | components | `|S_c|` | pdv m |"
        rule += "---:|---:|---:|---:|"
    lines += [head, rule]
    for r in rows:
        line = (f"| {r['instance']} | {r['edges_tested']} | {r['edges']} | {r['components']} | "
                f"{r['coverable']} | {_fmt(r['pdv_length'], '.1f')} | {r.get('edges_seen', '—')} | "
                f"{r.get('edges_low', '—')} | {r.get('edges_high', '—')} | "
                f"{r.get('plan_segments', '—')} ({r.get('plan_segments_bad', '—')}) | "
                f"{r['flight_graph_s']:.2f} | {_fmt(r.get('audit_s'), '.1f')} |")
        old = baseline.get(r["instance"])
        if baseline:
            line += (" — | — | — | — |" if old is None else
                     f" {old['edges']} | {old['components']} | {old['coverable']} | "
                     f"{_fmt(old['pdv_length'], '.1f')} |")
        lines.append(line)
    if baseline:
        lines += ["", f"*Before* columns: {baseline_note}.", "",
                  "Why the graphs moved both ways: the exact test rejects the edges that dipped "
                  "into view between two samples (the old graphs' defect), and it accepts edges "
                  "that lie exactly on an outpost's shadow plane (a ceiling linear along the "
                  "edge, as behind a straight ridge line): raised by the full margin such an "
                  "edge touches the lowest visible altitude all along, exactly as its end nodes "
                  "do, and the sampled test had rejected it or not by rounding. Raised by the "
                  "margin less a micrometre it is hidden, so the flight keeps the margin."]
        both = [(r, baseline[r["instance"]]) for r in rows if r["instance"] in baseline]
        moved = [(r["pdv_length"] - o["pdv_length"]) / o["pdv_length"] for r, o in both
                 if r["pdv_length"] and o["pdv_length"]]
        lines += ["", f"Against the baseline on {len(both)} instances: hidden edges "
                  f"{sum(r['edges'] for r, _ in both)} vs {sum(o['edges'] for _, o in both)}, "
                  f"components {sum(r['components'] for r, _ in both)} vs "
                  f"{sum(o['components'] for _, o in both)}, `|S_c|` changed on "
                  f"{sum(r['coverable'] != o['coverable'] for r, o in both)}; pdv length "
                  f"changed on {sum(abs(m) > 1e-9 for m in moved)} instances, by "
                  f"{100 * np.mean(moved):+.2f}% on average (from {100 * min(moved):+.2f}% to "
                  f"{100 * max(moved):+.2f}%)." if moved else ""]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default=None, help="Markdown report to write")
    parser.add_argument("--json", default=None, help="also write the figures as JSON here")
    parser.add_argument("--baseline", default=None, help="JSON of another run to compare with")
    parser.add_argument("--baseline-note", default="another run's figures",
                        help="what the baseline is, for the report")
    parser.add_argument("--per-cell", type=int, default=100, help="samples per cell side")
    parser.add_argument("--no-audit", action="store_true", help="skip the dense sampling")
    parser.add_argument("--only", default=None, help="instances whose name contains this")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    baseline = {}
    if args.baseline:
        baseline = {r["instance"]: r for r in json.loads(Path(args.baseline).read_text())}
    rows = []
    for path in instance_paths():
        if args.only and args.only not in path.stem:
            continue
        print(f"hidden: {path.stem}", file=sys.stderr, flush=True)
        rows.append(measure(path, args.per_cell, not args.no_audit))
    if args.json:
        write_text_atomic(args.json, json.dumps(rows, indent=1) + "\n", overwrite=args.overwrite)
    if args.output:
        command = "python benchmarks/hidden.py " + shlex.join(argv or sys.argv[1:])
        write_text_atomic(args.output, render(rows, baseline, args.per_cell, command,
                                              args.baseline_note), overwrite=args.overwrite)
    bad = sum(r.get("edges_seen", 0) + r.get("edges_low", 0) + r.get("edges_high", 0)
              + r.get("plan_segments_bad", 0) for r in rows)
    print(f"{len(rows)} instances; {bad} edges or plan segments with a violation")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
