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

*Terrain-following exports* (``--altitude terrain``, MAVLink frame 10; skipped with
``--no-terrain``).  For each real DEM without a fleet (jacksboro, rmnp, topobathy) the script
runs ``tcover solve --solver pdv -o`` and ``tcover export --format waypoints --altitude terrain
--firmware ardupilot``, with and without ``--simplify``, reads the written ``.waypoints`` back,
and checks the path ArduPilot flies through them over the DEM (the height above the bilinear
terrain interpolated along each leg, :mod:`tcover.planner.terrain_frame`): exactly, by the plain
references (:func:`tcover.model.hidden.exposed_parameter_reference` raised by the margin, and
:func:`tcover.model.hidden.corridor_violation_reference`) on the straight pieces of the flown
path's upper envelope, and by sampling it ``--per-cell`` times per cell side with each
outpost's lowest visible altitude (:func:`tcover.model.los.required_heights`).  The same
sampling of the path frame 10 flies through the plan's vertices alone (what export wrote before)
gives the *before* columns.  It also counts the geofence's vertices per ``--fence-tolerance``,
vetted against every flyable node (the fence for any plan, as before) and against these
missions' flights (what export writes now).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np
from machine import describe

from tcover.formats.files import write_text_atomic
from tcover.formats.instance import read_instance
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

ROOT = Path(__file__).resolve().parent.parent
#: The real DEMs whose terrain-following exports are checked.
REAL = ("jacksboro", "rmnp", "topobathy")
#: Fence tolerances counted, in cells (0: unsimplified).
FENCE_CELLS = (0, 1, 2, 4, 8)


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


def _read_waypoints(path: Path) -> np.ndarray:
    """``(n, 3)`` latitude, longitude, altitude of a ``.waypoints`` file's waypoints (16)."""
    rows = [line.split("\t") for line in path.read_text().splitlines()[2:]]
    return np.array([[float(r[8]), float(r[9]), float(r[10])] for r in rows if r[3] == "16"])


def exact_flown(problem, verified: np.ndarray, followed) -> dict:
    """The flown path's upper envelope through the plain references: pieces in view of an
    outpost (``seen``), within the margin of one (``margin``), below the floor, above
    ``max_agl``; and the flown heights above the terrain below the floor."""
    from tcover.model.hidden import (
        corridor_violation_reference,
        exposed_parameter_reference,
        raise_for,
    )
    from tcover.planner.terrain_frame import flown_envelope
    from tcover.verify import MARGIN_SLACK, TOLERANCE

    t, spec, ex = problem.terrain, problem.instance.flight, problem.exposure
    grid = (t.los_heights, t.x0, t.y0, t.dx, t.dy)
    lift = np.array([0.0, 0.0, raise_for(spec.margin, MARGIN_SLACK)])
    starts, ends = flown_envelope(t, verified, followed)
    out = {"pieces": len(starts), "seen": 0, "margin": 0, "low": 0, "high": 0,
           "waypoints_low": int((followed.agl < spec.clearance - TOLERANCE).sum())}
    for a, b in zip(starts, ends, strict=True):
        bad = corridor_violation_reference(*grid, a, b, spec.clearance, spec.max_agl, TOLERANCE)
        if bad is not None:
            out["low" if bad[0] == "floor" else "high"] += 1
        for eye, reach in zip(ex.eyes, ex.ranges, strict=True):
            if exposed_parameter_reference(*grid, a + lift, b + lift, eye, reach) is not None:
                seen = exposed_parameter_reference(*grid, a, b, eye, reach) is not None
                out["seen" if seen else "margin"] += 1
                break
    return out


def sampled_flown(problem, points: np.ndarray, agl: np.ndarray, per_cell: int) -> dict:
    """The terrain-following path through ``points`` at heights ``agl``, sampled ``per_cell``
    times per cell side: metres of it in view of an outpost (at or above its lowest visible
    altitude there), the most it rises above that altitude (m; negative: below it), and the
    samples below the floor."""
    from tcover.model.los import LOS_EPS, required_heights
    from tcover.planner.terrain_frame import flown_samples

    t, ex = problem.terrain, problem.exposure
    q, length = flown_samples(t, points, agl, min(t.dx, t.dy) / per_cell)
    lowest = np.full(len(q), np.inf)
    for eye, reach in zip(ex.eyes, ex.ranges, strict=True):
        need = required_heights(t.los_heights, t.x0, t.y0, t.dx, t.dy,
                                np.ascontiguousarray(eye, dtype=np.float64),
                                np.ascontiguousarray(q[:, :2]), LOS_EPS)
        near = np.hypot(q[:, 0] - eye[0], q[:, 1] - eye[1]) <= reach
        lowest = np.where(near, np.minimum(lowest, need), lowest)
    excess = q[:, 2] - lowest
    above = q[:, 2] - t.height_at(q[:, 0], q[:, 1])
    return {"samples": len(q), "seen_m": float(length[excess >= 0].sum()),
            "worst_m": float(excess[np.isfinite(excess)].max(initial=-np.inf)),
            "low": int((above < problem.instance.flight.clearance - 1e-6).sum())}


def terrain_exports(path: Path, per_cell: int) -> list[dict]:
    """The terrain-following exports of one real DEM (module docstring), with and without
    ``--simplify``: sizes, times, and the flown path checked."""
    import contextlib
    import io
    import tempfile

    from tcover.cli import main
    from tcover.formats.solution import read_solution
    from tcover.planner.export import build_missions
    from tcover.planner.simplify import simplify_solution

    instance = read_instance(path)
    problem = build_problem(instance)
    t = problem.terrain
    rows = []
    quiet = contextlib.redirect_stdout(io.StringIO())  # the commands' tables, not the report's
    with tempfile.TemporaryDirectory() as folder, quiet, contextlib.redirect_stderr(io.StringIO()):
        folder = Path(folder)
        plan = folder / "pdv.solution.json"
        start = time.perf_counter()
        assert main(["solve", str(path), "--solver", "pdv", "--quiet", "-o", str(plan)]) == 0
        solve_s = time.perf_counter() - start
        solution = read_solution(plan)
        for simplify in (False, True):
            out = folder / ("simplified" if simplify else "plain")
            start = time.perf_counter()
            assert main(["export", str(path), str(plan), "--format", "waypoints", "-o", str(out),
                         "--altitude", "terrain", "--firmware", "ardupilot", "--no-fence",
                         *(["--simplify"] if simplify else [])]) == 0
            export_s = time.perf_counter() - start
            flown = simplify_solution(problem, solution) if simplify else solution
            missions = build_missions(flown, t, t.georef, altitude="terrain")
            row = {"instance": path.stem, "simplify": simplify, "solve_s": solve_s,
                   "export_s": export_s, "missions": len(missions),
                   "vertices": sum(len(m.verified) for m in missions),
                   "waypoints": sum(len(m.followed.points) for m in missions),
                   "items_max": max(len(m.items) for m in missions),
                   "length_m": sum(m.length_m for m in missions)}
            start = time.perf_counter()
            exact, sampled, before = [], [], []
            for mission in missions:
                written = _read_waypoints(out / f"{mission.name}.waypoints")
                assert np.array_equal(written, mission.path[:, [1, 0, 2]]), mission.name
                x, y = t.georef.from_lonlat(written[:, 1], written[:, 0])
                points = np.column_stack([x, y, written[:, 2]])
                exact.append(exact_flown(problem, mission.verified, mission.followed))
                sampled.append(sampled_flown(problem, points, written[:, 2], per_cell))
                ground = t.height_at(mission.verified[:, 0], mission.verified[:, 1])
                before.append(sampled_flown(problem, mission.verified,
                                            mission.verified[:, 2] - ground, per_cell))
            row["check_s"] = time.perf_counter() - start
            for key in ("pieces", "seen", "margin", "low", "high", "waypoints_low"):
                row[f"exact_{key}"] = sum(e[key] for e in exact)
            for name, found in (("flown", sampled), ("before", before)):
                row[f"{name}_samples"] = sum(f["samples"] for f in found)
                row[f"{name}_seen_m"] = sum(f["seen_m"] for f in found)
                row[f"{name}_worst_m"] = max(f["worst_m"] for f in found)
                row[f"{name}_low"] = sum(f["low"] for f in found)
            rows.append(row)
        row = fence_counts(problem, [p.flight for p in solution.uavs if len(p.flight)])
        rows[0]["fence"] = row
    return rows


def fence_counts(problem, flights) -> dict:
    """The geofence's vertices per tolerance (:data:`FENCE_CELLS`), vetted against every
    flyable node (``any_plan``) and against these ``flights`` (``these``), and what fits."""
    from tcover.planner.nofly import fence_overflow, nofly_mask, nofly_polygons

    t = problem.terrain
    mask = nofly_mask(problem)
    cell = max(t.dx, t.dy)
    out = {"cell_m": cell, "nodes": int(mask.sum()), "any_plan": {}, "these": {}, "seconds": {}}
    for k in FENCE_CELLS:
        out["any_plan"][k] = nofly_polygons(t, mask, k * cell).vertices
        start = time.perf_counter()
        these = nofly_polygons(t, mask, k * cell, flights)
        out["seconds"][k] = time.perf_counter() - start
        out["these"][k] = these.vertices
        out["polygons"] = len(these.polygons)
        out.setdefault("fits", {})[k] = {f: fence_overflow(these, f) is None
                                         for f in ("px4", "ardupilot")}
    return out


def _fmt(value, spec="") -> str:
    return "—" if value is None else format(value, spec)


def render_terrain(rows: list[dict], per_cell: int) -> list[str]:
    """The report's section on terrain-following exports and the geofence."""
    lines = [
        "", "## Terrain-following exports (`--altitude terrain`, MAVLink frame 10)", "",
        "Between two waypoints an autopilot in frame 10 holds the height above the terrain "
        "interpolated along the leg, not the verified straight chord. `tcover export` adds "
        "waypoints on the legs (`tcover/planner/terrain_frame.py`) until that path is nowhere "
        "above the verified flight nor below the floor, and checks it exactly before writing. "
        "Here each real DEM is solved (`tcover solve --solver pdv -o`) and exported (`tcover "
        "export --format waypoints --altitude terrain --firmware ardupilot`, with and without "
        "`--simplify`); the written `.waypoints` are read back and the path ArduPilot flies "
        "through them over this DEM is checked: *exact* by the plain references "
        "(`exposed_parameter_reference` raised by the margin less 2 µm, "
        "`corridor_violation_reference`) on the straight pieces of an upper envelope of the "
        "flown path (per cell its chord raised by its bulge, cut down to the verified chord), "
        f"and *sampled* {per_cell} times per cell side against each outpost's lowest visible "
        "altitude. *Before*: the same sampling of the path frame 10 flies through the plan's "
        "vertices alone, which is what export wrote before. The guarantee assumes the "
        "autopilot's terrain is this DEM and that it interpolates the height above it linearly "
        "along each leg (ArduPilot's AC_WPNav); the module docstring says so in full.", "",
        "| instance | `--simplify` | missions | vertices → waypoints | most items | flown km "
        "| exact pieces | seen | in margin | below floor | above max_agl | sampled: seen m "
        "| highest above lowest visible, m | below floor | before: seen m | before: highest, m "
        "| solve s | export s | check s |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        "---:|---:|"]
    for r in rows:
        lines.append(
            f"| {r['instance']} | {'yes' if r['simplify'] else 'no'} | {r['missions']} | "
            f"{r['vertices']:,} → {r['waypoints']:,} | {r['items_max']:,} | "
            f"{r['length_m'] / 1000:.1f} | {r['exact_pieces']:,} | {r['exact_seen']} | "
            f"{r['exact_margin']} | {r['exact_low'] + r['exact_waypoints_low']} | "
            f"{r['exact_high']} | {r['flown_seen_m']:.0f} | {r['flown_worst_m']:.2f} | "
            f"{r['flown_low']} | {r['before_seen_m']:,.0f} | {r['before_worst_m']:.2f} | "
            f"{r['solve_s']:.1f} | {r['export_s']:.1f} | {r['check_s']:.1f} |")
    bad = sum(r["exact_seen"] + r["exact_margin"] + r["exact_low"] + r["exact_high"]
              + r["exact_waypoints_low"] + r["flown_low"] for r in rows)
    lines += ["", f"**Along the flown paths: {bad} pieces or samples seen, within the margin, "
              f"below the floor or above `max_agl`; {sum(r['flown_seen_m'] for r in rows):.0f} "
              "m seen by sampling** (the highest sample is the margin below the lowest visible "
              "altitude: the verified chords touch the margin at their vertices, and the flown "
              "path there with them). A leg's flown path is quadratic per cell; *pieces* are "
              "the envelope's straight segments, about one per cell crossed.", "",
              "## The geofence per `--fence-tolerance`", "",
              "Vertices of the no-fly polygons (`tcover/planner/nofly.py`) of the same plans "
              "(unsimplified flights). *Any plan*: every chord vetted against every flyable node, "
              "as export did before — past one cell the node separation, not the tolerance, "
              "binds. *These flights*: vetted against the missions' flights only, as export does "
              "now (every exposed node stays inside, no flight segment meets a polygon). A "
              ".plan's geofence must fit the firmware: PX4 stores 63 fence vertices, ArduPilot "
              "(Copter on a Pixhawk) 560 bytes (8 a vertex, 2 a polygon); a polygon keeps three "
              "vertices, so a fence of more than 21 polygons never fits PX4 and export refuses "
              "the `.plan` (naming `--fence-tolerance`, suggesting `--no-fence`).", "",
              "| instance | exposed nodes | polygons | cell m | "
              + " | ".join(f"{k} cells: any plan → these" if k else "unsimplified"
                           for k in FENCE_CELLS) + " | fits PX4 / ArduPilot | s (1 cell) |",
              "|---|---:|---:|---:|" + "---:|" * len(FENCE_CELLS) + "---|---:|"]
    for r in rows:
        fence = r.get("fence")
        if fence is None:
            continue
        cells = [f"{fence['these'][0]:,}"] + [
            f"{fence['any_plan'][k]:,} → {fence['these'][k]:,}" for k in FENCE_CELLS[1:]]
        fits = fence["fits"][FENCE_CELLS[-1]]
        lines.append(f"| {r['instance']} | {fence['nodes']:,} | {fence['polygons']} | "
                     f"{fence['cell_m']:.1f} | " + " | ".join(cells)
                     + f" | {'yes' if fits['px4'] else 'no'} / "
                     f"{'yes' if fits['ardupilot'] else 'no'} | {fence['seconds'][1]:.1f} |")
    return lines


def render(rows: list[dict], baseline: dict, per_cell: int, command: str,
           baseline_note: str = "", terrain: list[dict] | None = None) -> str:
    total = lambda key: sum(r.get(key, 0) for r in rows)  # noqa: E731
    lines = [
        "# Hidden at every point: the exact edge test, audited by dense sampling", "",
        f"Written by `{command}` on {describe()}.", "",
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
    if terrain:
        lines += render_terrain(terrain, per_cell)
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
    parser.add_argument("--no-terrain", action="store_true",
                        help="skip the terrain-following exports of the real DEMs")
    parser.add_argument("--terrain-json", default=None,
                        help="also write the terrain-following figures as JSON here")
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
    terrain = []
    if not args.no_terrain:
        for name in REAL:
            if args.only and args.only not in name:
                continue
            print(f"hidden: {name}, terrain-following exports", file=sys.stderr, flush=True)
            terrain += terrain_exports(ROOT / "instances" / "real" / f"{name}.json",
                                       args.per_cell)
    if args.json:
        write_text_atomic(args.json, json.dumps(rows, indent=1) + "\n", overwrite=args.overwrite)
    if args.terrain_json:
        write_text_atomic(args.terrain_json, json.dumps(terrain, indent=1) + "\n",
                          overwrite=args.overwrite)
    if args.output:
        command = "python benchmarks/hidden.py " + shlex.join(argv or sys.argv[1:])
        write_text_atomic(args.output, render(rows, baseline, args.per_cell, command,
                                              args.baseline_note, terrain),
                          overwrite=args.overwrite)
    bad = sum(r.get("edges_seen", 0) + r.get("edges_low", 0) + r.get("edges_high", 0)
              + r.get("plan_segments_bad", 0) for r in rows)
    bad += sum(r["exact_seen"] + r["exact_margin"] + r["exact_low"] + r["exact_high"]
               + r["exact_waypoints_low"] + r["flown_low"] for r in terrain)
    print(f"{len(rows)} instances; {bad} edges or plan segments with a violation")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
