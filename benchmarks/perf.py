"""Benchmark of the model build and of the ``pdv`` solver, written to ``reports/perf.md``.

Run from the repository root::

    python benchmarks/perf.py -o reports/perf.md --overwrite

It prints progress on stderr and writes a Markdown report with the machine, the sizes, the
seconds of every build stage and of the solver.  Every figure is measured in this one run, after
a JIT warm-up; each measurement is repeated and the median reported (the machine is shared and
noisy).  Solver times exclude the model build, which is reported separately.

``--sections`` (or ``--only``) runs a part: ``model``, ``pdv``, ``visibility`` (default: all).
The visibility section times the exact viewshed sweep, the pair-by-pair walk it replaced and,
when GDAL's Python bindings can be imported, GDAL's ``ViewshedGenerate`` on the same viewpoints
in the same run (single thread, CPU time, interleaved).  GDAL is looked for in this environment
and then in Debian's ``python3-gdal`` (``apt-get install python3-gdal``), whose
``/usr/lib/python3/dist-packages`` is appended to ``sys.path`` for the import only; without it
the section reports tcover alone.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from tcover.files import write_text_atomic
from tcover.instance import SensorSpec, parse_instance, read_instance
from tcover.problem import build_problem
from tcover.solve import solve
from tcover.visibility import NORMAL_VIEW, terrain_targets, view_bits, view_kinds_reference_batch

STAGES = ("terrain", "exposure", "flight_graph", "candidates", "visibility", "coverage")
FAMILIES = ("hills", "valleys", "ridges", "flat", "undulations", "mixed")
#: Mean Earth radius (m) for the local equirectangular frame of the geographic DEM.
EARTH_RADIUS = 6_371_008.8


def log(message: str) -> None:
    print(f"perf: {message}", file=sys.stderr, flush=True)


def machine() -> list[str]:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return [
        f"- date: {datetime.datetime.now(datetime.UTC).strftime('%Y-%m-%d %H:%M UTC')}",
        f"- CPU: {cpu}, {os.cpu_count()} logical cores, numba threads: "
        f"{numba.get_num_threads()}",
        f"- Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}",
        f"- platform: {platform.platform()}",
    ]


def generated(n: int, family: str, seed: int = 1, candidates: dict | None = None) -> dict:
    """The benchmark's generated instance: ``n``×``n`` nodes of 10 m, 150 m relief, three
    outposts with 5 m masts at fixed relative positions, unlimited sensor range."""
    side = (n - 1) * 10.0
    return {
        "format": "tcover-instance/1",
        "name": f"{family}-{n}",
        "terrain": {"generator": {"family": family, "seed": seed, "rows": n, "cols": n,
                                  "relief": 150}, "cell_size": 10},
        "outposts": [{"x": 0.1 * side, "y": 0.1 * side, "mast": 5},
                     {"x": 0.9 * side, "y": 0.4 * side, "mast": 5},
                     {"x": 0.4 * side, "y": 0.9 * side, "mast": 5}],
        "uavs": 3,
        "flight": {"clearance": 5, "max_agl": 100, "margin": 1},
        "candidates": candidates or {"stride": 1},
    }


def timed_builds(instance, repeats: int):
    """Build ``repeats`` times; median seconds per stage and in total, and the last problem."""
    per_stage = {s: [] for s in STAGES}
    totals = []
    problem = None
    for _ in range(repeats):
        start = time.perf_counter()
        problem = build_problem(instance)
        totals.append(time.perf_counter() - start)
        for s in STAGES:
            per_stage[s].append(problem.timings[s])
    return {s: statistics.median(v) for s, v in per_stage.items()}, statistics.median(totals), \
        problem


def section_64(repeats: int) -> list[str]:
    lines = ["## 64×64, 3 outposts, every flyable node a candidate, unlimited range", "",
             "Target: the whole build under 2 s after JIT warm-up. Median of "
             f"{repeats} builds per row.", "",
             "| family | flyable | components | candidates | pairs | exposure s | flight graph s "
             "| visibility s | coverage s | whole build s |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    worst = 0.0
    for family in FAMILIES:
        log(f"64×64 {family}")
        stages, total, p = timed_builds(parse_instance(json.dumps(generated(64, family))),
                                        repeats)
        worst = max(worst, total)
        pairs = p.candidates.count * p.visibility.n_targets
        lines.append(f"| {family} | {p.graph.n_flyable} | {p.graph.n_components} | "
                     f"{p.candidates.count} | {pairs:,} | {stages['exposure']:.3f} | "
                     f"{stages['flight_graph']:.3f} | {stages['visibility']:.3f} | "
                     f"{stages['coverage']:.3f} | **{total:.3f}** |")
    lines += ["", f"Slowest whole build: **{worst:.2f} s** "
              f"({'meets' if worst < 2 else 'misses'} the 2 s target).", ""]
    return lines


def section_growth(repeats: int, budget: int) -> list[str]:
    lines = [f"## Growth with the grid: hills, candidate budget {budget}", "",
             f"`candidates.max = {budget}`: the lattice stride grows until at most {budget} "
             "flyable nodes remain (plus one per component the lattice misses). Median of "
             f"{repeats} builds.", "",
             "| grid | targets | flyable | edges | candidates (stride) | exposure s | "
             "flight graph s | visibility s | coverage s | whole build s |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    previous = None
    growth = []
    for n in (64, 128, 256):
        log(f"growth {n}×{n}")
        inst = parse_instance(json.dumps(generated(n, "hills", candidates={"max": budget})))
        stages, total, p = timed_builds(inst, repeats)
        lines.append(f"| {n}² | {p.visibility.n_targets:,} | {p.graph.n_flyable:,} | "
                     f"{p.graph.n_edges:,} | {p.candidates.count} ({p.candidates.stride}) | "
                     f"{stages['exposure']:.3f} | {stages['flight_graph']:.3f} | "
                     f"{stages['visibility']:.3f} | {stages['coverage']:.3f} | {total:.3f} |")
        if previous is not None:
            growth.append((n, {s: stages[s] / max(previous[s], 1e-9) for s in STAGES},
                           total / previous["total"]))
        previous = dict(stages, total=total)
    lines += ["", "Growth factor per doubling of the side (4× the nodes):", "",
              "| to | exposure | flight graph | visibility | whole build |",
              "|---|---:|---:|---:|---:|"]
    for n, f, t in growth:
        lines.append(f"| {n}² | {f['exposure']:.1f}× | {f['flight_graph']:.1f}× | "
                     f"{f['visibility']:.1f}× | {t:.1f}× |")
    lines += ["", "Exposure and every flight-graph sample trace one sight line per node and "
              "outpost (O(n) grid lines each), so they grow like nodes × side ≈ 8× per doubling; "
              "visibility (one viewshed sweep per candidate, linear in the grid) grows like "
              "candidates × targets.",
              ""]
    return lines


def jacksboro_instance(folder: Path) -> tuple[Path, dict]:
    """matplotlib's Jacksboro fault DEM in a local equirectangular metre frame, 3 outposts on
    local high points, 1,000 candidates."""
    from matplotlib import cbook

    dem = cbook.get_sample_data("jacksboro_fault_dem.npz")
    heights = dem["elevation"].astype(np.float64)
    lat0 = (float(dem["ymin"]) + float(dem["ymax"])) / 2
    dy = EARTH_RADIUS * math.radians(float(dem["dy"]))
    dx = EARTH_RADIUS * math.cos(math.radians(lat0)) * math.radians(float(dem["dx"]))
    np.save(folder / "jacksboro.npy", heights)
    south_up = heights[::-1]
    ny, nx = south_up.shape
    outposts = []
    for fi, fj in ((0.25, 0.25), (0.7, 0.5), (0.35, 0.8)):
        i0, j0, w = int(fi * ny), int(fj * nx), 30
        window = south_up[i0 - w:i0 + w, j0 - w:j0 + w]
        di, dj = np.unravel_index(window.argmax(), window.shape)
        outposts.append({"x": (j0 - w + dj) * dx, "y": (i0 - w + di) * dy, "mast": 10})
    spec = {"format": "tcover-instance/1", "name": "jacksboro",
            "terrain": {"file": "jacksboro.npy", "first_row": "north", "cell_size": [dx, dy]},
            "outposts": outposts, "uavs": 3,
            "flight": {"clearance": 20, "max_agl": 150, "margin": 2},
            "candidates": {"max": 1000}}
    path = folder / "jacksboro.json"
    path.write_text(json.dumps(spec, indent=1))
    info = {"lat0": lat0, "dx": dx, "dy": dy, "shape": heights.shape,
            "dlon": float(dem["dx"]), "dlat": float(dem["dy"])}
    return path, info


def section_jacksboro(repeats: int) -> list[str]:
    with tempfile.TemporaryDirectory() as tmp:
        path, info = jacksboro_instance(Path(tmp))
        log("jacksboro")
        stages, total, p = timed_builds(read_instance(path), repeats)
        cones = json.loads(path.read_text())
        cones["sensor"] = {"cones": {"theta0_deg": 30, "theta_max_deg": 60}}
        path.write_text(json.dumps(cones))
        log("jacksboro with cones")
        cone_stages, _, pc = timed_builds(read_instance(path), 1)
    pairs = p.candidates.count * p.visibility.n_targets
    normal, _ = p.visibility.counts()
    rate = pairs / stages["visibility"]
    return [
        "## Real DEM: matplotlib's `jacksboro_fault_dem.npz`", "",
        f"{info['shape'][0]}×{info['shape'][1]} nodes of {info['dlon'] * 3600:.1f}″ × "
        f"{info['dlat'] * 3600:.1f}″, converted to metres in a local equirectangular frame at "
        f"latitude {info['lat0']:.3f}° (mean Earth radius): cells **{info['dx']:.2f} m × "
        f"{info['dy']:.2f} m** (not square). Three outposts with 10 m masts on local high "
        "points; clearance 20 m, max AGL 150 m, margin 2 m; `candidates.max = 1000`; unlimited "
        f"sensor range. Median of {repeats} builds.", "",
        "| stage | seconds |", "|---|---:|",
        *[f"| {s.replace('_', ' ')} | {stages[s]:.3f} |" for s in STAGES],
        f"| **whole build** | **{total:.3f}** |", "",
        f"- exposure for the 3 outposts: **{stages['exposure']:.3f} s** (target: under 1 s)",
        f"- flyable nodes {p.graph.n_flyable:,}, hidden flight edges {p.graph.n_edges:,}, "
        f"components {p.graph.n_components}",
        f"- visibility rows: {p.candidates.count} candidates × {p.visibility.n_targets:,} "
        f"targets = {pairs:,} pairs in {stages['visibility']:.2f} s = "
        f"**{rate / 1e6:.1f} M pairs/s** ({stages['visibility'] / p.candidates.count * 1e3:.1f} "
        "ms per exact viewshed on 2 threads); "
        f"{normal.sum() / pairs:.1%} of the pairs see each other.",
        "- the rows are exact under the R3 rule (the viewshed sweep, equal bit for bit to the "
        "pair-by-pair walk and the reference); *Visibility beside GDAL* below times them against "
        "GDAL's viewshed in the same run.",
        f"- with viewing cones (30°/60°) the visibility stage took "
        f"{cone_stages['visibility']:.2f} s (the cone test rejects pairs before the sight line "
        "is traced).",
        "",
        "## Memory", "",
        f"- visibility without cones: {p.visibility.nbytes:,} bytes for {pairs:,} pairs = "
        f"**{p.visibility.nbytes / pairs:.3f} bytes per (candidate, target)** (one bit);",
        f"- with cones: {pc.visibility.nbytes:,} bytes = "
        f"{pc.visibility.nbytes / (pc.candidates.count * pc.visibility.n_targets):.3f} bytes per "
        "pair (normal and partial bits).", "",
    ]


# --------------------------------------------------------------------------------------------
# Visibility beside GDAL.

#: Where Debian's python3-gdal installs the ``osgeo`` package.
DEBIAN_DIST_PACKAGES = "/usr/lib/python3/dist-packages"


def load_gdal():
    """GDAL's Python bindings (single-threaded), or ``None`` when they cannot be imported.

    This environment is tried first, then Debian's ``python3-gdal``: its ``dist-packages`` is
    appended to ``sys.path`` (after this environment's own packages) for the import and removed
    again.  Only ``gdal`` itself is used, with raw ``ReadRaster``/``WriteRaster`` buffers:
    Debian's ``gdal_array`` is built for Debian's numpy 1.x and does not load beside numpy 2.
    """
    os.environ["GDAL_NUM_THREADS"] = "1"
    try:
        from osgeo import gdal
    except ImportError:
        if not Path(DEBIAN_DIST_PACKAGES).is_dir() or DEBIAN_DIST_PACKAGES in sys.path:
            return None
        sys.path.append(DEBIAN_DIST_PACKAGES)
        try:
            from osgeo import gdal
        except ImportError:
            return None
        finally:
            sys.path.remove(DEBIAN_DIST_PACKAGES)
    gdal.UseExceptions()
    gdal.SetConfigOption("GDAL_NUM_THREADS", "1")
    return gdal


class GdalViewshed:
    """``gdal.ViewshedGenerate`` on a terrain held as an in-memory raster, with settings
    comparable to tcover's: the observer at the viewpoint's altitude (observer height = altitude
    minus the DEM at its cell), targets on the ground (target height 0), unlimited range, no
    earth curvature, the default ``GVM_Edge`` mode."""

    def __init__(self, gdal, terrain):
        self.gdal = gdal
        self.terrain = terrain
        ny, nx = terrain.shape
        self.dataset = gdal.GetDriverByName("MEM").Create("", nx, ny, 1, gdal.GDT_Float64)
        top = terrain.y0 + (ny - 1) * terrain.dy
        self.dataset.SetGeoTransform([terrain.x0 - terrain.dx / 2, terrain.dx, 0.0,
                                      top + terrain.dy / 2, 0.0, -terrain.dy])
        self.band = self.dataset.GetRasterBand(1)
        north_first = np.ascontiguousarray(terrain.los_heights[::-1], dtype=np.float64)
        self.band.WriteRaster(0, 0, nx, ny, north_first.tobytes())

    def __call__(self, viewpoint) -> np.ndarray:
        """``(ny, nx)`` bool, rows south first: the cells GDAL marks visible."""
        t = self.terrain
        x, y, z = (float(v) for v in viewpoint)
        i, j = t.nearest_node(x, y)
        out = self.gdal.ViewshedGenerate(self.band, "MEM", "", [], x, y,
                                         z - float(t.los_heights[i, j]), 0.0, 255.0, 0.0, 0.0,
                                         -1.0, 0.0, self.gdal.GVM_Edge, 0.0)
        raster = out.GetRasterBand(1).ReadRaster()
        ny, nx = t.shape
        return np.frombuffer(raster, dtype=np.uint8).reshape(ny, nx)[::-1] == 255


def jacksboro_visibility_problem():
    """``instances/real/jacksboro.json`` with ``candidates.max = 1000`` and unlimited range."""
    path = Path(__file__).resolve().parent.parent / "instances" / "real" / "jacksboro.json"
    spec = json.loads(path.read_text())
    spec["candidates"] = {"stride": 1, "max": 1000}
    spec.pop("sensor", None)
    return build_problem(parse_instance(json.dumps(spec), base_dir=path.parent,
                                        name="jacksboro"))


def _unpack(bits: np.ndarray, n: int) -> np.ndarray:
    return np.unpackbits(bits, axis=-1, count=n, bitorder="little").astype(bool)


def measure_visibility(problem, repeats: int, gdal, chunk: int = 48, old_every: int = 8) -> dict:
    """Single-thread CPU time per viewpoint of the sweep, the walk and GDAL (interleaved chunk
    by chunk, the order rotating between repeats; medians over the repeats), the sweep's counts,
    its rows against the walk's (every pair) and the reference's (a sample), and GDAL's
    agreement with the exact rows."""
    terrain, points = problem.terrain, problem.candidates.xyz
    targets = terrain_targets(terrain)
    sensor = SensorSpec()
    n, k = targets.flat.size, len(points)
    viewshed = GdalViewshed(gdal, terrain) if gdal is not None else None
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        view_bits(terrain, points[:2], targets, sensor)
        view_bits(terrain, points[:2], targets, sensor, method="walk")
        rows = np.zeros((k, (n + 7) // 8), dtype=np.uint8)
        gdal_rows = np.zeros_like(rows)
        counts = np.zeros((k, 4), dtype=np.int64)
        old_idx = np.arange(0, k, old_every)
        times = {"sweep": [], "walk": [], "gdal": []}
        for rep in range(repeats):
            spent = {"sweep": 0.0, "walk": 0.0, "gdal": 0.0}
            for start in range(0, k, chunk):
                part = np.arange(start, min(start + chunk, k))
                olds = part[np.isin(part, old_idx)]
                order = ["sweep", "walk", "gdal"]
                order = order[rep % 3:] + order[:rep % 3]
                for what in order:
                    if what == "sweep":
                        t0 = time.process_time()
                        bits, _, c = view_bits(terrain, points[part], targets, sensor,
                                               stats=True)
                        spent["sweep"] += time.process_time() - t0
                        if rep == 0:
                            rows[part], counts[part] = bits, c
                    elif what == "walk" and olds.size:
                        t0 = time.process_time()
                        view_bits(terrain, points[olds], targets, sensor, method="walk")
                        spent["walk"] += time.process_time() - t0
                    elif what == "gdal" and viewshed is not None:
                        for q in part:
                            t0 = time.process_time()
                            seen = viewshed(points[q])
                            spent["gdal"] += time.process_time() - t0
                            if rep == 0:
                                gdal_rows[q] = np.packbits(seen.ravel()[targets.flat],
                                                           bitorder="little")
            times["sweep"].append(spent["sweep"] / k)
            times["walk"].append(spent["walk"] / max(len(old_idx), 1))
            times["gdal"].append(spent["gdal"] / k)
    finally:
        numba.set_num_threads(threads)
    # Every row against the walking kernel (both threads).
    t0 = time.perf_counter()
    walk_rows, _ = view_bits(terrain, points, targets, sensor, method="walk")
    walk_wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    view_bits(terrain, points, targets, sensor)
    sweep_wall = time.perf_counter() - t0
    mismatched = int(np.unpackbits(rows ^ walk_rows).sum())
    # A sample of pairs against the plain reference rule.
    rng = np.random.default_rng(0)
    vp = rng.integers(k, size=4000)
    tp = rng.integers(n, size=4000)
    kinds = view_kinds_reference_batch(terrain, points[vp], targets.xyz[tp], targets.normals[tp],
                                       sensor)
    ours = (rows[vp, tp >> 3] >> (tp & 7)) & 1
    ref_mismatched = int(((kinds == NORMAL_VIEW) != ours.astype(bool)).sum())
    result = {
        "targets": n, "viewpoints": k, "old_viewpoints": len(old_idx),
        "sweep_ms": statistics.median(times["sweep"]) * 1e3,
        "walk_ms": statistics.median(times["walk"]) * 1e3,
        "gdal_ms": statistics.median(times["gdal"]) * 1e3 if viewshed is not None else None,
        "decided": counts[:, 0].sum() / (n * k), "walked": counts[:, 3].sum() / (n * k),
        "given_up": int(counts[:, 2].sum()), "horizon": int(counts[:, 1].max()),
        "mismatched": mismatched, "ref_pairs": len(vp), "ref_mismatched": ref_mismatched,
        "visible": np.unpackbits(rows).sum() / (n * k),
        "sweep_wall_2t": sweep_wall / k * 1e3, "walk_wall_2t": walk_wall / k * 1e3,
        "threads": threads,
    }
    if viewshed is not None:
        agree = inter = union = 0
        for q in range(k):
            ours, g = _unpack(rows[q], n), _unpack(gdal_rows[q], n)
            agree += int((ours == g).sum())
            inter += int((ours & g).sum())
            union += int((ours | g).sum())
        result["gdal_agreement"] = agree / (n * k)
        result["gdal_iou"] = inter / max(union, 1)
        result["gdal_version"] = gdal.__version__
    return result


def section_visibility(repeats: int) -> list[str]:
    gdal = load_gdal()
    log("visibility: GDAL " + (gdal.__version__ if gdal is not None else "not available"))
    cases = []
    log("visibility: building jacksboro")
    cases.append(("Jacksboro 344×403 (`instances/real/jacksboro.json`, `candidates.max = "
                  "1000`, no range)", jacksboro_visibility_problem(), 2.0))
    log("visibility: building hills 512²")
    cases.append(("hills 512² (generated, `candidates.max = 500`)",
                  build_problem(parse_instance(json.dumps(
                      generated(512, "hills", candidates={"max": 500})))), 3.0))
    results = []
    for label, problem, target in cases:
        log(f"visibility: measuring {label}")
        results.append((label, measure_visibility(problem, repeats, gdal), target))
    have_gdal = gdal is not None
    lines = ["## Visibility beside GDAL", "",
             "Exact visibility rows per viewpoint, unlimited sensor range, no cones: the "
             "viewshed sweep (`tcover/viewshed.py`, *tcover-new*), the pair-by-pair walk it "
             "replaced (`view_bits(..., method=\"walk\")`, *tcover-old*) and "
             + (f"GDAL {gdal.__version__}'s `ViewshedGenerate` (Debian `python3-gdal`, in this "
                "process, `GDAL_NUM_THREADS=1`; observer at the viewpoint's altitude, target "
                "height 0, no curvature, `GVM_Edge`)"
                if have_gdal else "GDAL's `ViewshedGenerate` — **not available here** "
                "(`apt-get install python3-gdal` to compare)")
             + ". Single thread (`numba.set_num_threads(1)`), CPU time (`time.process_time`) "
             f"per viewpoint; the three are interleaved in chunks of 48 viewpoints, the order "
             f"rotating, and each figure is the median of {repeats} passes. tcover-old is timed "
             "on every 8th viewpoint (it is slow). Rows are tcover-new's; *mismatches* counts "
             "the pairs where they differ from tcover-old over **every** pair (and from the "
             "plain reference rule on a random sample of pairs).", "",
             "| terrain | targets | viewpoints | GDAL ms | tcover-new ms | new / GDAL | "
             "tcover-old ms | old / GDAL | old / new | decided by the sweep | walked | "
             "mismatches vs old | vs reference | GDAL agreement | GDAL IoU |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    verdicts = []
    for label, r, target in results:
        g = r["gdal_ms"]
        gdal_cells = (f"{g:.2f}", f"**{r['sweep_ms'] / g:.2f}×**", f"{r['walk_ms'] / g:.1f}×",
                      f"{r['gdal_agreement']:.2%}", f"{r['gdal_iou']:.3f}") if g else ("–",) * 5
        lines.append(
            f"| {label} | {r['targets']:,} | {r['viewpoints']} | {gdal_cells[0]} | "
            f"{r['sweep_ms']:.2f} | {gdal_cells[1]} | {r['walk_ms']:.2f} | {gdal_cells[2]} | "
            f"{r['walk_ms'] / r['sweep_ms']:.1f}× | {r['decided']:.3%} | {r['walked']:.3%} | "
            f"**{r['mismatched']}** | {r['ref_mismatched']}/{r['ref_pairs']:,} | "
            f"{gdal_cells[3]} | {gdal_cells[4]} |")
        name = label.split(" (")[0]
        tail = (f"{r['walk_ms'] / r['sweep_ms']:.1f}× faster than tcover-old; "
                f"{r['visible']:.1%} of the pairs see each other; largest horizon "
                f"{r['horizon']} vertices; {r['given_up']} sectors given up; on {r['threads']} "
                f"threads tcover-new takes {r['sweep_wall_2t']:.2f} ms per viewpoint (wall "
                f"clock), tcover-old {r['walk_wall_2t']:.2f} ms.")
        if g:
            ok = r["sweep_ms"] / g <= target
            verdicts.append(f"- {name}: tcover-new at **{r['sweep_ms'] / g:.2f}× GDAL** "
                            f"({'meets' if ok else 'misses'} the ≤ {target:.1f}× target), "
                            + tail)
        else:
            verdicts.append(f"- {name}: tcover-new {r['sweep_ms']:.2f} ms per viewpoint, " + tail)
    lines += ["", *verdicts, "",
              "*Decided by the sweep*: the share of (viewpoint, target) pairs whose sight line "
              "the exact horizon settled with a margin beyond its float error bound; the rest "
              "(the targets next to the viewpoint, near ties, viewpoints the sweep does not take) "
              "are walked with the line-of-sight kernel itself, so tcover-new's rows are "
              "tcover-old's bit for bit. GDAL interpolates the horizon between neighbouring "
              "cells and is not exact under the R3 rule; its agreement is over every pair, its "
              "IoU that of the visible sets pooled over all viewpoints.", ""]
    return lines


def timed_solves(problem, uavs: int, repeats: int, **params):
    """Median solver seconds over ``repeats`` solves, and the last solution."""
    seconds, solution = [], None
    for _ in range(repeats):
        solution = solve(problem, "pdv", uavs=uavs, params=params)
        seconds.append(solution.runtime_s)
    return statistics.median(seconds), solution


def _pdv_row(label, problem, uavs, seconds, solution) -> str:
    share = solution.statistics["distance_seconds"] / max(solution.runtime_s, 1e-12)
    return (f"| {label} | {problem.candidates.count:,} | {uavs} | {solution.viewpoint_count} | "
            f"{solution.total_length:,.0f} | {solution.coverage.seen:,}/"
            f"{solution.coverage.coverable:,} | {solution.statistics['distance_rows']} | "
            f"{share:.0%} | **{seconds:.3f}** |")


_PDV_HEADER = ["| instance | candidates | UAVs | viewpoints | length m | seen/S_c | distance rows "
               "| time in distance rows | pdv s |",
               "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]


def section_pdv(repeats: int) -> list[str]:
    lines = ["## `pdv` solver", "",
             "Solver seconds only (the model is built once beforehand), median of "
             f"{repeats} solves; `alpha = 0.7`, `beta = 0.22`. *Distance rows* are the Dijkstra "
             "rows the greedy asked for (one per viewpoint); *time in distance rows* is their "
             "share of the solver's time (first solve of a problem; later solves reuse cached "
             "rows).", "",
             "### 64×64, every flyable node a candidate, 4 UAVs (target: under 1 s)", "",
             *_PDV_HEADER]
    worst = 0.0
    for family in FAMILIES:
        log(f"pdv 64×64 {family}")
        problem = build_problem(parse_instance(json.dumps(generated(64, family))))
        first = solve(problem, "pdv", uavs=4)
        seconds, _ = timed_solves(problem, 4, repeats)
        worst = max(worst, seconds, first.runtime_s)
        lines.append(_pdv_row(f"{family} 64²", problem, 4, max(seconds, first.runtime_s), first))
    lines += ["", f"Slowest: **{worst:.3f} s** ({'meets' if worst < 1 else 'misses'} the 1 s "
              "target; the larger of the first solve and the median).", "",
              "### 128×128 with a few thousand candidates, 4 UAVs (target: under 10 s)", "",
              "`candidates.max = 4000` (the lattice stride grows until at most 4,000 remain).", "",
              *_PDV_HEADER]
    worst = 0.0
    for family in ("undulations", "ridges", "hills"):
        log(f"pdv 128×128 {family}")
        problem = build_problem(parse_instance(json.dumps(
            generated(128, family, candidates={"max": 4000}))))
        first = solve(problem, "pdv", uavs=4)
        worst = max(worst, first.runtime_s)
        lines.append(_pdv_row(f"{family} 128²", problem, 4, first.runtime_s, first))
    lines += ["", f"Slowest: **{worst:.3f} s** ({'meets' if worst < 10 else 'misses'} the 10 s "
              "target).", "",
              "### Growth with UAVs (undulations 64², 2,881 candidates)", "", *_PDV_HEADER]
    for uavs in (1, 2, 4, 8, 16):
        log(f"pdv uavs {uavs}")
        problem = build_problem(parse_instance(json.dumps(generated(64, "undulations"))))
        first = solve(problem, "pdv", uavs=uavs)
        seconds, _ = timed_solves(problem, uavs, repeats)
        lines.append(_pdv_row("undulations 64²", problem, uavs, max(seconds, first.runtime_s),
                              first))
    lines += ["", "### Growth with candidates (undulations 128², 4 UAVs)", "", *_PDV_HEADER]
    for stride in (4, 3, 2, 1):
        log(f"pdv stride {stride}")
        problem = build_problem(parse_instance(json.dumps(
            generated(128, "undulations", candidates={"stride": stride}))))
        first = solve(problem, "pdv", uavs=4)
        lines.append(_pdv_row(f"stride {stride}", problem, 4, first.runtime_s, first))
    lines += ["", "Each step scores every (candidate, UAV) pair with numpy (O(K·m)) and updates the "
              "gains from the bytes of the targets just seen; each viewpoint costs one Dijkstra "
              "row over the flight graph (all altitude levels), so the time grows roughly with "
              "viewpoints × (candidates + flight-graph size).", ""]
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="reports/perf.md")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--overwrite", action="store_true", help="replace an existing report")
    parser.add_argument("--sections", "--only", dest="sections",
                        default="model,pdv,visibility",
                        help="comma-separated sections to run: model, pdv, visibility")
    args = parser.parse_args(argv)
    sections = set(args.sections.split(","))
    unknown = sections - {"model", "pdv", "visibility"}
    if unknown:
        parser.error(f"unknown section(s) {', '.join(sorted(unknown))}; "
                     "choose from model, pdv, visibility")

    log("JIT warm-up")
    build_problem(parse_instance(json.dumps(generated(16, "hills"))))
    cones = generated(16, "hills")
    cones["sensor"] = {"cones": {}}
    build_problem(parse_instance(json.dumps(cones)))

    lines = ["# Performance", "",
             "Written by `python benchmarks/perf.py -o reports/perf.md --overwrite`.", "",
             "## Machine", "", *machine(), ""]
    if "model" in sections:
        lines += ["# Model build", ""]
        lines += section_64(args.repeats)
        lines += section_growth(args.repeats, args.budget)
        lines += section_jacksboro(args.repeats)
    if "pdv" in sections:
        lines += section_pdv(args.repeats)
    if "visibility" in sections:
        lines += section_visibility(args.repeats)
    write_text_atomic(args.output, "\n".join(lines), overwrite=args.overwrite)
    log(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
