"""Benchmark of the model build and of the ``pdv`` solver, written to ``reports/perf.md``.

Run from the repository root::

    python benchmarks/perf.py -o reports/perf.md --overwrite

It prints progress on stderr and writes a Markdown report with the machine, the sizes, the
seconds of every build stage and of the solver.  Every figure is measured in this one run, after
a JIT warm-up; each measurement is repeated and the median reported (the machine is shared and
noisy).  Solver times exclude the model build, which is reported separately.

``--sections`` (or ``--only``) runs a part -- ``model``, ``pdv``, ``visibility``, ``growth``,
``threads``, ``large``, ``coldstart`` (default: all) -- and keeps the other sections of an existing report
(each section sits between ``<!-- perf:section NAME -->`` markers and carries the date and load
of its run).

``growth`` builds every stage from 128² to 2048² (each size in a fresh child process, so that
its peak resident size is its own), fits growth exponents in the nodes and says where the time
goes; ``threads`` times the parallel stages on 1 and 2 threads; ``large`` is the issue's
2000×2000 build with its memory, the same visibility rows through a local two-worker Dask cluster
(``distributed``, the dev extra) and a ``pdv`` solve.  They take about half an hour here.
``coldstart`` (:mod:`coldstart`) times whole first runs after install, each in an empty numba
cache, beside warm ones; it is the one section not measured after the warm-up.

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
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import coldstart
import numba
import numpy as np

from tcover.formats.files import write_text_atomic
from tcover.formats.instance import SensorSpec, parse_instance, read_instance
from tcover.model.problem import build_problem
from tcover.model.visibility import NORMAL_VIEW, terrain_targets, view_bits, view_kinds_reference_batch
from tcover.solve import solve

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
        view_bits(terrain, points[:2], targets, sensor, method="sweep")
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
                                               method="sweep", stats=True)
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
    view_bits(terrain, points, targets, sensor, method="sweep")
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
             "viewshed sweep (`tcover/model/viewshed.py`, *tcover-new*), the pair-by-pair walk it "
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


# --------------------------------------------------------------------------------------------
# Large grids: every stage from 128² to 2048², threads, and the 2000² build (child processes).

#: Grid sides of the growth section.
GROWTH_SIDES = (128, 256, 512, 1024, 2048)
#: Candidate budget of the growth and 2000² runs.
LARGE_BUDGET = 1000
#: Outposts' detection range as a fraction of the terrain's side (growth and 2000² runs).
LARGE_RANGE = 0.3
#: Seconds the 2000² pdv solve may take.
LARGE_PDV_SECONDS = 600.0


def large_instance(n: int, budget: int = LARGE_BUDGET, reach: float | None = LARGE_RANGE) -> dict:
    """:func:`generated` hills, ``n``×``n`` nodes of 10 m, with ``candidates.max = budget`` and
    the three outposts' detection range ``reach`` × the side (``None``: unlimited)."""
    spec = generated(n, "hills", candidates={"max": budget})
    if reach is not None:
        for o in spec["outposts"]:
            o["range"] = reach * (n - 1) * 10.0
    return spec


def _status_kib(key: str) -> int:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return 0


def _reset_peak_rss() -> bool:
    """Reset the process's peak resident size (``VmHWM``) to its current size (Linux)."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
        return True
    except OSError:
        return False


class _KernelClock:
    """Wraps a module function to add up the CPU seconds spent in it."""

    def __init__(self, module, name: str):
        self.module, self.name, self.cpu, self.calls = module, name, 0.0, 0
        self.inner = getattr(module, name)
        setattr(module, name, self)

    def __call__(self, *args, **kwargs):
        start = time.process_time()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.cpu += time.process_time() - start
            self.calls += 1


def _warm_up(spec: dict) -> None:
    """Compile (or load) every kernel the build of ``spec`` uses, on a 16² copy of it."""
    small = json.loads(json.dumps(spec))
    small["terrain"]["generator"].update(rows=16, cols=16)
    for o in small["outposts"]:
        o["x"], o["y"] = o["x"] % 150, o["y"] % 150
        if "range" in o:
            o["range"] = 60.0
    build_problem(parse_instance(json.dumps(small)))


def measure_build(spec: dict, *, dask: bool = False, pdv_seconds: float | None = None) -> dict:
    """Build ``spec`` once (in this process, after a warm-up) and measure every stage: CPU and
    wall seconds, the peak resident size over the size before the build, the CPU in the flight
    graph's segment kernel and in the visibility kernel; optionally the same rows through a
    local two-worker Dask cluster and a pdv solve.  Meant for a child process."""
    from tcover.model import flight as flight_module
    from tcover.model import visibility as visibility_module
    from tcover.model.problem import build_memory, estimate_build_bytes

    _warm_up(spec)
    instance = parse_instance(json.dumps(spec))
    segment_clock = _KernelClock(flight_module, "hidden_segments")
    rows_clock = _KernelClock(visibility_module, "view_bits")
    marks = []
    base_kib = _status_kib("VmRSS")
    resettable = _reset_peak_rss()

    def progress(name):
        marks.append((name, time.process_time(), time.perf_counter(), _status_kib("VmHWM")))
        _reset_peak_rss()

    load = os.getloadavg()[0]
    problem = build_problem(instance, progress=progress)
    progress("end")
    result = {
        "n": problem.terrain.shape[0], "nodes": problem.terrain.nx * problem.terrain.ny,
        "targets": problem.visibility.n_targets, "flyable": problem.graph.n_flyable,
        "edges": problem.graph.n_edges, "tested": problem.graph.edges_tested,
        "components": problem.graph.n_components, "candidates": problem.candidates.count,
        "stride": problem.candidates.stride, "threads": numba.get_num_threads(),
        "load_before": load, "load_after": os.getloadavg()[0], "rss_resettable": resettable,
        "stages": {}, "segment_kernel_cpu": segment_clock.cpu,
        "rows_kernel_cpu": rows_clock.cpu,
    }
    for (name, cpu0, wall0, _), (_, cpu1, wall1, hwm) in zip(marks, marks[1:], strict=False):
        result["stages"][name] = {"cpu": cpu1 - cpu0, "wall": wall1 - wall0,
                                  "peak_mib": (hwm - base_kib) / 1024}
    result["peak_mib"] = max(s["peak_mib"] for s in result["stages"].values())
    shape = problem.terrain.shape
    result["model_mib"] = {k: v / 2**20 for k, v in build_memory(
        shape, instance, targets=problem.visibility.n_targets,
        flyable=problem.graph.n_flyable).items()}
    from tcover.model.distances import ROW_CACHE_BYTES

    result["estimate_mib"] = (estimate_build_bytes(shape, instance, targets=result["targets"],
                                                   flyable=result["flyable"])
                              - ROW_CACHE_BYTES) / 2**20
    result["estimate_worst_mib"] = (estimate_build_bytes(shape, instance)
                                    - ROW_CACHE_BYTES) / 2**20
    result["row_cache_mib"] = ROW_CACHE_BYTES / 2**20
    if dask:
        result["dask"] = _dask_rows(problem)
    if pdv_seconds is not None:
        wall0, cpu0 = time.perf_counter(), time.process_time()
        solution = solve(problem, "pdv", time_limit=pdv_seconds)
        result["pdv"] = {
            "wall": time.perf_counter() - wall0, "cpu": time.process_time() - cpu0,
            "runtime_s": solution.runtime_s, "status": solution.status,
            "viewpoints": solution.viewpoint_count, "length": solution.total_length,
            "seen": solution.coverage.seen, "coverable": solution.coverage.coverable,
            "distance_rows": solution.statistics.get("distance_rows"),
            "distance_seconds": solution.statistics.get("distance_seconds"),
            "full_runs": problem.distances.full_runs,
            "bounded_runs": problem.distances.bounded_runs,
            "astar_runs": problem.distances.astar_runs,
            "limit": pdv_seconds}
    result["maxrss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    result["base_mib"] = base_kib / 1024
    return result


def _dask_rows(problem) -> dict:
    """The problem's visibility rows again, through a local two-worker Dask cluster (processes,
    one thread each), compared bit for bit with the local rows."""
    from distributed import Client, LocalCluster

    from tcover.model.cluster import cluster_view_bits
    from tcover.model.visibility import terrain_targets

    terrain, points, sensor = problem.terrain, problem.candidates.xyz, problem.instance.sensor
    wall0 = time.perf_counter()
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        started = time.perf_counter() - wall0
        # the workers load the kernels once (numba's cache), outside the measurement
        small = build_problem(parse_instance(json.dumps(generated(16, "hills"))))
        cluster_view_bits(client, small.terrain, small.candidates.xyz,
                          terrain_targets(small.terrain), sensor)
        worker_cpu0 = client.run(time.process_time)
        wall1 = time.perf_counter()
        targets = terrain_targets(terrain)
        normal, partial = cluster_view_bits(client, terrain, points, targets, sensor)
        wall = time.perf_counter() - wall1
        worker_cpu = sum(client.run(time.process_time).values()) - sum(worker_cpu0.values())
        worker_rss = client.run(
            lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    vis = problem.visibility
    same = bool(np.array_equal(normal, vis.normal_bits) and (
        (partial is None and vis.partial_bits is None)
        or (partial is not None and vis.partial_bits is not None
            and np.array_equal(partial, vis.partial_bits))))
    return {"wall": wall, "worker_cpu": worker_cpu, "cluster_start_s": started,
            "identical": same, "differing_bytes": int((normal != vis.normal_bits).sum()),
            "worker_peak_mib": max(worker_rss.values()), "workers": len(worker_rss),
            "local_wall": problem.timings["visibility"]}


def run_child(task: dict) -> dict:
    """Run one measurement in a fresh Python process (clean peak memory and caches) and return
    its JSON result."""
    command = [sys.executable, str(Path(__file__).resolve()), "--child", json.dumps(task)]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"perf child failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _child_main(task: dict) -> None:
    kind = task["kind"]
    if kind == "build":
        result = measure_build(task["spec"], dask=task.get("dask", False),
                               pdv_seconds=task.get("pdv_seconds"))
    elif kind == "threads":
        result = measure_threads(task["spec"], task["repeats"])
    else:
        raise ValueError(kind)
    print(json.dumps(result))


def fit_exponent(ns, values) -> float:
    """Least-squares slope of ``log(value)`` against ``log(n)``."""
    x, y = np.log(np.asarray(ns, float)), np.log(np.maximum(np.asarray(values, float), 1e-6))
    return float(np.polyfit(x, y, 1)[0])


GROWTH_STAGES = ("terrain", "exposure", "flight_graph", "candidates", "visibility", "coverage")


def section_growth(repeats: int, sides=GROWTH_SIDES) -> list[str]:
    """Every build stage from 128² to 2048²: CPU seconds, growth exponents in the nodes N,
    peak memory against the estimate, where the time goes."""
    runs = []
    for n in sides:
        times = 1 if n >= 1024 else repeats
        log(f"growth {n}×{n} ({times} build{'s' if times > 1 else ''}, child processes)")
        results = [run_child({"kind": "build", "spec": large_instance(n)}) for _ in range(times)]
        # the median build by total CPU, its stages as measured
        results.sort(key=lambda r: sum(s["cpu"] for s in r["stages"].values()))
        runs.append((n, results[len(results) // 2], times))
    nodes = [r["nodes"] for _, r, _ in runs]
    lines = [
        f"## Growth with the grid: every stage from {sides[0]}² to {sides[-1]}²", "",
        f"Generated hills (`{large_instance(sides[0])['terrain']['generator']['family']}`, "
        "10 m cells, 150 m relief), three outposts with 5 m masts and a detection range of "
        f"{LARGE_RANGE:g} × the side (the same scene at every size: the generator scales its "
        "features with the grid), clearance 5 m, max AGL 100 m, margin 1 m, two flight levels, "
        f"`candidates.max = {LARGE_BUDGET}`, unlimited sensor range. Each size is built in a "
        "fresh process after a JIT warm-up; **CPU seconds** (`time.process_time`, both threads "
        "together) per stage, the median of "
        f"{repeats} builds up to 512² and one build above; *peak* is the largest resident size "
        "during the build over the size before it (`VmHWM`, reset at every stage), beside the "
        "estimate `check_memory` uses (`tcover.model.problem.estimate_build_bytes` without the "
        "distance row cache; *worst* assumes every node flyable, as before the terrain is "
        "read). Wall seconds are in the second table; the machine was shared (load average "
        "in the table).", "",
        "| grid | nodes N | flyable | edges | candidates (stride) | terrain | exposure | "
        "flight graph | candidates | visibility | coverage | whole build | peak MiB | "
        "estimate MiB (worst) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for n, r, _ in runs:
        st = r["stages"]
        total = sum(s["cpu"] for s in st.values())
        lines.append(
            f"| {n}² | {r['nodes']:,} | {r['flyable']:,} | {r['edges']:,} | "
            f"{r['candidates']} ({r['stride']}) | "
            + " | ".join(f"{st[s]['cpu']:.2f}" for s in GROWTH_STAGES)
            + f" | **{total:.1f}** | {r['peak_mib']:,.0f} | {r['estimate_mib']:,.0f} "
              f"({r['estimate_worst_mib']:,.0f}) |")
    lines += ["", "| grid | exposure wall s | flight graph wall s | visibility wall s | whole "
              "build wall s | whole build CPU / wall | load average before, after |",
              "|---|---:|---:|---:|---:|---:|---|"]
    for n, r, _ in runs:
        st = r["stages"]
        wall = sum(s["wall"] for s in st.values())
        cpu = sum(s["cpu"] for s in st.values())
        lines.append(f"| {n}² | {st['exposure']['wall']:.2f} | {st['flight_graph']['wall']:.2f} "
                     f"| {st['visibility']['wall']:.2f} | {wall:.1f} | {cpu / wall:.2f} | "
                     f"{r['load_before']:.1f}, {r['load_after']:.1f} |")
    # exponents: over all sizes, and over the last two doublings
    lines += ["", "Growth exponents `b` in `CPU ∝ N^b` (least squares over the sizes; *upper* "
              "over the two largest doublings):", "",
              "| stage | b (all sizes) | b (upper) | at the largest grid: share of the build |",
              "|---|---:|---:|---:|"]
    big = runs[-1][1]
    big_total = sum(s["cpu"] for s in big["stages"].values())
    for s in GROWTH_STAGES + ("whole build",):
        if s == "whole build":
            values = [sum(x["cpu"] for x in r["stages"].values()) for _, r, _ in runs]
            share = 1.0
        else:
            values = [r["stages"][s]["cpu"] for _, r, _ in runs]
            share = big["stages"][s]["cpu"] / big_total
        upper = fit_exponent(nodes[-3:], values[-3:]) if len(nodes) >= 3 else float("nan")
        lines.append(f"| {s.replace('_', ' ')} | {fit_exponent(nodes, values):.2f} | "
                     f"{upper:.2f} | {share:.0%} |")
    mem = [r["peak_mib"] for _, r, _ in runs]
    lines += ["", f"Peak memory grows as N^{fit_exponent(nodes, mem):.2f} over the sizes "
              f"(N^{fit_exponent(nodes[-3:], mem[-3:]):.2f} over the two largest doublings).",
              ""]
    # where the time goes at the largest size
    st = big["stages"]
    seg = big["segment_kernel_cpu"]
    rows = big["rows_kernel_cpu"]
    n = runs[-1][0]
    per_seg = seg / max(big["tested"], 1) * 1e6
    lines += [
        f"Where the time goes at {n}² ({big['nodes']:,} nodes, {big['flyable']:,} flyable, "
        f"{big_total:.0f} s of CPU):", "",
        f"- **flight graph {st['flight_graph']['cpu'] / big_total:.0%}**: "
        f"{big['tested']:,} segments tested (8 forward neighbours × 2 levels × flyable nodes) "
        f"in {seg:.0f} s of CPU in the exact segment kernel (`tcover.model.hidden`, "
        f"{per_seg:.1f} µs a segment: a greedy cover of the in-range part by blocking grid "
        "lines, walked from the far end towards each outpost, so a segment costs about its "
        f"distance to the outposts in cells); the assembly around it (pairs, chunks, the CSR "
        f"matrix, components) {st['flight_graph']['cpu'] - seg:.1f} s.",
        f"- **visibility {st['visibility']['cpu'] / big_total:.0%}**: "
        f"{big['candidates']} exact viewsheds of {big['targets']:,} targets in {rows:.0f} s of "
        f"CPU ({rows / max(big['candidates'], 1) * 1e3:.0f} ms each, linear in the grid), the "
        f"targets' normals and tangents {st['visibility']['cpu'] - rows:.1f} s.",
        f"- **exposure {st['exposure']['cpu'] / big_total:.0%}**: one exact sight line per "
        f"node and outpost in range ({st['exposure']['cpu'] / big['nodes'] / 3 * 1e9:.0f} ns a "
        "node and outpost).",
        f"- coverage {st['coverage']['cpu'] / big_total:.0%}, terrain generation "
        f"{st['terrain']['cpu'] / big_total:.0%}, candidates "
        f"{st['candidates']['cpu'] / big_total:.0%}.", ""]
    lines += _memory_table(runs)
    return lines


def _memory_table(runs) -> list[str]:
    lines = ["Peak memory per stage (resident MiB over the size before the build, measured / "
             "`build_memory`'s formula with the measured counts, before allocator slack):", "",
             "| grid | " + " | ".join(s.replace("_", " ") for s in GROWTH_STAGES)
             + " | estimate / peak |", "|---|" + "---:|" * (len(GROWTH_STAGES) + 1)]
    for n, r, _ in runs:
        cells = [f"{r['stages'][s]['peak_mib']:,.0f} / {r['model_mib'][s]:,.0f}"
                 for s in GROWTH_STAGES]
        lines.append(f"| {n}² | " + " | ".join(cells)
                     + f" | {r['estimate_mib'] / max(r['peak_mib'], 1e-9):.2f} |")
    lines += ["", "The estimate is the largest stage's formula × 1.2 (allocator slack) + 64 MiB "
              "(numba's kernels loaded at the first build, interpreter objects); `check_memory` "
              "adds the distance oracle's 256 MiB row cache and refuses a build above 80% of the "
              "available memory. At small grids the fixed allowance dominates the ratio.", ""]
    return lines


def measure_threads(spec: dict, repeats: int) -> dict:
    """Wall and CPU seconds of exposure, the flight graph and visibility on 1 and 2 threads,
    with the work in ranges the threads take as they free up (as built) and in one range per
    thread (``SHARES = 1``: fixed shares, as numba's ``prange`` gives), and each thread's CPU.
    Meant for a child process."""
    from tcover.model import viewshed as viewshed_module
    from tcover.model.candidates import select_candidates
    from tcover.model.exposure import compute_exposure
    from tcover.model.flight import build_flight_graph
    from tcover.model.terrain import load_terrain
    from tcover.model.visibility import compute_visibility

    _warm_up(spec)
    instance = parse_instance(json.dumps(spec))
    terrain = load_terrain(instance.terrain)
    exposure = compute_exposure(terrain, instance.outposts, instance.flight)
    graph = build_flight_graph(terrain, exposure, instance.flight)
    candidates = select_candidates(graph, terrain.nx, instance.candidates)
    stages = {
        "exposure": lambda: compute_exposure(terrain, instance.outposts, instance.flight),
        "flight_graph": lambda: build_flight_graph(terrain, exposure, instance.flight),
        "visibility": lambda: compute_visibility(terrain, candidates, instance.sensor),
    }
    shares = viewshed_module.SHARES
    out = {"flyable": graph.n_flyable, "tested": graph.edges_tested,
           "candidates": candidates.count, "nodes": terrain.nx * terrain.ny,
           "load_before": os.getloadavg()[0], "runs": {}}
    threads_before = numba.get_num_threads()
    try:
        for rep in range(repeats):
            configs = [(t, d) for t in (1, 2) for d in ("taken", "fixed")]
            if rep % 2:
                configs.reverse()
            for threads, order in configs:
                numba.set_num_threads(threads)
                viewshed_module.SHARES = shares if order == "taken" else 1
                for name, func in stages.items():
                    wall0, cpu0 = time.perf_counter(), time.process_time()
                    func()
                    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
                    out["runs"].setdefault(f"{name}/{threads}/{order}", []).append(
                        {"wall": wall, "cpu": cpu})
    finally:
        numba.set_num_threads(threads_before)
        viewshed_module.SHARES = shares
    out["load_after"] = os.getloadavg()[0]
    return out


def section_threads(repeats: int, n: int = 512) -> list[str]:
    """Speed-up of the parallel stages on two threads, and what ranges taken as the threads
    free up buy over fixed shares."""
    from tcover.model.viewshed import SHARES

    spec = large_instance(n, reach=None)
    log(f"threads {n}×{n} ({repeats} rounds, child process)")
    r = run_child({"kind": "threads", "spec": spec, "repeats": repeats})

    def med(key, field):
        return statistics.median(x[field] for x in r["runs"][key])

    lines = [
        f"## Threads: the parallel stages on 1 and 2 threads ({n}² hills, unlimited range)", "",
        f"The growth section's scene at {n}² ({r['flyable']:,} flyable nodes, {r['tested']:,} "
        f"segments, {r['candidates']} candidates) but with **unlimited** outpost range, so that "
        "exposure has work to share. Each stage alone, on 1 and 2 threads "
        "(`numba.set_num_threads`; `tcover.model.viewshed.in_threads` runs the kernels, which "
        "release the GIL, on Python threads), with the work cut into "
        f"{SHARES} ranges per thread, each thread *taking* the next as it frees up (as built), "
        "and into one *fixed* range per thread (the shares numba's `prange` gives); medians of "
        f"{repeats} interleaved rounds. *Wall* speed-up = 1-thread wall / 2-thread wall, "
        "which the shared machine distorts (load average "
        f"{r['load_before']:.1f} before, {r['load_after']:.1f} after, on 2 cores); *CPU "
        "ratio* = 2-thread CPU / 1-thread CPU (the process's, every thread's included; above "
        "1: time lost to sharing caches and memory).", "",
        "| stage | 1 thread CPU s | 1 thread wall s | 2 threads wall s, ranges taken | "
        "speed-up | 2 threads wall s, fixed shares | speed-up | CPU ratio |",
        "|---|---:|---:|---:|---:|---:|---:|---:|"]
    verdicts = []
    for name in ("exposure", "flight_graph", "visibility"):
        one = f"{name}/1/taken"
        two = f"{name}/2/taken"
        plain_key = f"{name}/2/fixed"
        speed = med(one, "wall") / max(med(two, "wall"), 1e-9)
        fixed = med(one, "wall") / max(med(plain_key, "wall"), 1e-9)
        lines.append(f"| {name.replace('_', ' ')} | {med(one, 'cpu'):.2f} | "
                     f"{med(one, 'wall'):.2f} | {med(two, 'wall'):.2f} | {speed:.2f}× | "
                     f"{med(plain_key, 'wall'):.2f} | {fixed:.2f}× | "
                     f"{med(two, 'cpu') / max(med(one, 'cpu'), 1e-9):.2f} |")
        verdicts.append((name, speed, fixed))
    lines += ["", "The flight graph's wall includes its serial assembly (pairs, chunks, the CSR "
              "matrix) on the main thread. A fixed share is one band of rows, and bands "
              "cost unequally (distance to the outposts, in range or not, the horizon a "
              "viewshed builds); in ranges taken as the threads free up, neither waits long "
              "for the other. Speed-up, fixed shares → ranges taken: "
              + "; ".join(f"{n.replace('_', ' ')} {p:.2f}× → {d:.2f}×" for n, d, p in verdicts)
              + ".", ""]
    return lines


def section_large() -> list[str]:
    """The 2000×2000 build of the issue, its memory, the rows through a local two-worker Dask
    cluster, and a pdv solve."""
    spec = large_instance(2000)
    log("large 2000×2000 (child process: build, Dask rows, pdv; minutes)")
    r = run_child({"kind": "build", "spec": spec, "dask": True,
                   "pdv_seconds": LARGE_PDV_SECONDS})
    st = r["stages"]
    cpu = sum(s["cpu"] for s in st.values())
    wall = sum(s["wall"] for s in st.values())
    d, p = r["dask"], r["pdv"]
    total_wall = wall + p["wall"]
    lines = [
        "## 2000×2000: the whole build, the rows on a Dask cluster, pdv", "",
        f"The growth section's scene at 2000×2000 ({r['nodes']:,} nodes, outposts' range "
        f"{LARGE_RANGE * 1999 * 10 / 1000:.1f} km, `candidates.max = {LARGE_BUDGET}`), built once "
        f"in a fresh process on {r['threads']} threads (load average {r['load_before']:.1f} "
        f"before, {r['load_after']:.1f} after the build, on 2 cores).", "",
        "| stage | CPU s | wall s | peak MiB (resident over the start) |",
        "|---|---:|---:|---:|",
        *[f"| {s.replace('_', ' ')} | {st[s]['cpu']:.1f} | {st[s]['wall']:.1f} | "
          f"{st[s]['peak_mib']:,.0f} |" for s in GROWTH_STAGES],
        f"| **whole build** | **{cpu:.0f}** | **{wall:.0f}** | **{r['peak_mib']:,.0f}** |", "",
        f"- {r['flyable']:,} flyable nodes, {r['edges']:,} hidden flight edges of "
        f"{r['tested']:,} tested, {r['components']:,} components, {r['candidates']} candidates "
        f"(stride {r['stride']}), {r['targets']:,} targets.",
        f"- memory: peak {r['peak_mib']:,.0f} MiB over the {r['base_mib']:,.0f} MiB the process "
        f"held before the build (largest resident size of the process over the whole run, pdv "
        f"included: {r['maxrss_mib']:,.0f} MiB); the estimate `check_memory` uses says "
        f"{r['estimate_worst_mib'] + r['row_cache_mib']:,.0f} MiB with every node flyable "
        f"({r['estimate_mib'] + r['row_cache_mib']:,.0f} MiB with the flyable count "
        "measured), both with the 256 MiB distance row cache: **"
        + ("within" if r["maxrss_mib"] < 8 * 1024 else "over") + " 8 GB**.",
        f"- the same visibility rows through a local two-worker Dask cluster "
        f"(`LocalCluster(n_workers=2, processes=True, threads_per_worker=1)`, "
        f"`tcover.model.cluster`): **{'bit-identical' if d['identical'] else 'DIFFERENT'}** to the "
        f"local rows ({d['differing_bytes']} bytes differ), {d['wall']:.0f} s wall "
        f"({d['worker_cpu']:.0f} s of worker CPU) against {d['local_wall']:.0f} s for the local "
        f"stage; each worker peaked at {d['worker_peak_mib']:,.0f} MiB resident (the terrain, "
        f"the targets, one chunk's rows); the cluster took {d['cluster_start_s']:.1f} s to start.",
    ]
    finished = p["status"] != "time_limit"
    lines.append(
        f"- `pdv` (3 UAVs, defaults: bounded distance rows): {p['runtime_s']:.0f} s "
        + (f"to a plan seeing {p['seen']:,} of {p['coverable']:,} coverable targets with "
           f"{p['viewpoints']} viewpoints ({p['length'] / 1000:,.1f} km)"
           if finished else
           f"and stopped by its {p['limit']:.0f} s limit (status `time_limit`, "
           f"{p['seen']:,} of {p['coverable']:,} targets seen with {p['viewpoints']} "
           "viewpoints)")
        + f"; its {p['distance_rows']} distance rows took {p['distance_seconds']:.0f} s of it "
        f"({p.get('bounded_runs', 0)} bounded Dijkstra searches, {p.get('astar_runs', 0)} A* "
        f"point searches, {p.get('full_runs', 0)} full rows over the {2 * r['flyable']:,}-node "
        "flight graph). "
        f"Build plus solve: **{total_wall / 60:.1f} minutes** wall ("
        + ("under" if total_wall < 600 and finished else "over")
        + " the 10-minute target"
        + ("" if finished else "; the solve did not finish")
        + ").")
    lines.append("")
    return lines


# --------------------------------------------------------------------------------------------
# The report: sections between markers, so that a partial run keeps the others.

SECTIONS = ("model", "pdv", "visibility", "growth", "threads", "large", "coldstart")


def _marker(name: str, end: bool = False) -> str:
    return f"<!-- perf:{'end' if end else 'section'} {name} -->"


def split_sections(text: str) -> dict[str, str]:
    """The marked sections of an earlier report, by name."""
    out = {}
    for name in SECTIONS:
        start, stop = _marker(name), _marker(name, end=True)
        if start in text and stop in text:
            out[name] = text[text.index(start) + len(start):text.index(stop)].strip("\n")
    return out


def assemble(header: list[str], sections: dict[str, str]) -> str:
    lines = list(header)
    for name in SECTIONS:
        if name in sections:
            lines += [_marker(name), sections[name], _marker(name, end=True), ""]
    return "\n".join(lines)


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
    parser.add_argument("--overwrite", action="store_true", help="replace an existing report")
    parser.add_argument("--sections", "--only", dest="sections", default=",".join(SECTIONS),
                        help="comma-separated sections to run: " + ", ".join(SECTIONS)
                        + " (the others are kept from the existing report)")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child is not None:
        _child_main(json.loads(args.child))
        return 0
    sections = list(dict.fromkeys(args.sections.split(",")))
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        parser.error(f"unknown section(s) {', '.join(sorted(unknown))}; "
                     f"choose from {', '.join(SECTIONS)}")
    output = Path(args.output)
    kept = {}
    if output.exists() and args.overwrite and set(sections) != set(SECTIONS):
        kept = split_sections(output.read_text(encoding="utf-8"))
    if output.exists() and not args.overwrite:
        parser.error(f"{output} exists (use --overwrite)")

    log("JIT warm-up")
    build_problem(parse_instance(json.dumps(generated(16, "hills"))))
    cones = generated(16, "hills")
    cones["sensor"] = {"cones": {}}
    build_problem(parse_instance(json.dumps(cones)))

    stamp = (f"Measured {datetime.datetime.now(datetime.UTC).strftime('%Y-%m-%d %H:%M UTC')}, "
             f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the start.")
    builders = {
        "model": lambda: (["# Model build", ""] + section_64(args.repeats)
                          + section_jacksboro(args.repeats)),
        "pdv": lambda: section_pdv(args.repeats),
        "visibility": lambda: section_visibility(args.repeats),
        "growth": lambda: ["# Large grids", ""] + section_growth(args.repeats),
        "threads": lambda: section_threads(args.repeats),
        "large": section_large,
        "coldstart": lambda: coldstart.section(args.repeats),
    }
    for name in sections:
        body = builders[name]()
        kept[name] = "\n".join([stamp, "", *body]).rstrip("\n")
        # written after every section, so that a long run keeps what it measured
        header = ["# Performance", "",
                  "Written by `python benchmarks/perf.py -o reports/perf.md --overwrite` "
                  "(`--sections` reruns a part and keeps the others).", "",
                  "## Machine", "", *machine(), ""]
        write_text_atomic(args.output, assemble(header, kept), overwrite=True)
        log(f"wrote {args.output} ({name})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
