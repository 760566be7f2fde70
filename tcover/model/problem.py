"""The built problem: every stage of the model, computed once from an instance.

``instance → terrain → exposure → flight graph → candidates → visibility → coverage``, each in its
own module; this one runs them in order, times them, and checks what can only be checked once
the terrain is known (outposts inside it, start positions flyable, memory).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numba
import numpy as np

from tcover.errors import InputError
from tcover.formats.fleet import Fleet
from tcover.formats.instance import MAX_UAVS, Instance
from tcover.formats.validate import show_number
from tcover.model import memory
from tcover.model.camera import CapturePlans, capture_plans, describe_camera, no_camera
from tcover.model.candidates import Candidates, select_candidates
from tcover.model.cluster import client_for, cluster_view_bits
from tcover.model.coverage import Coverage, choose_coverage, fixed_coverage
from tcover.model.distances import ROW_CACHE_BYTES, DistanceOracle
from tcover.model.exposure import Exposure, compute_exposure
from tcover.model.flight import EDGE_CHUNK, FlightGraph, build_flight_graph
from tcover.model.missions import check_reach
from tcover.model.terrain import Terrain, load_terrain, terrain_shape
from tcover.model.uncertainty import describe_errors, errors_of
from tcover.model.visibility import Visibility, compute_visibility, view_bits

#: Segments the flight graph tests at a time, each holding about this many bytes while it is
#: tested (end points, indices, mask, kept lengths; :data:`tcover.model.flight.EDGE_CHUNK`).
CHUNK_SEGMENT_BYTES = 170
#: Bytes a build holds beyond the arrays counted: numba's compiled kernels, loaded at the first
#: build (about 50 MiB measured), interpreter objects, per-thread arenas.
FIXED_BYTES = 64 * 2**20
#: Allocator slack on the counted arrays: freed small and mid-sized blocks stay in the process
#: (peak resident size / counted bytes measured at most 1.1 from 128² to 2048²,
#: ``reports/perf.md``).
SLACK = 1.2

#: The paper's problem as mission rules: one sortie (an open path) per UAV, no endurance or
#: length limit, no return, the objective the sum of lengths.
PAPER_RULES = Fleet()


@dataclass
class Problem:
    """An instance with its whole model built.

    Attributes
    ----------
    instance
        The instance it was built from.
    terrain, exposure, graph, candidates, visibility
        The stages (see their modules).
    coverage
        Active components and ``S_c`` for :attr:`uavs` UAVs.
    distances
        Hidden flight distances, rows on demand; sites are the candidates' graph nodes.
    start_nodes
        Graph node of each given start position, or ``None``.
    captures
        Each candidate's capture plan (:mod:`tcover.model.camera`).
    timings
        Seconds spent in each stage.
    """

    instance: Instance
    terrain: Terrain
    exposure: Exposure
    graph: FlightGraph
    candidates: Candidates
    visibility: Visibility
    coverage: Coverage
    distances: DistanceOracle
    start_nodes: np.ndarray | None
    captures: CapturePlans
    timings: dict[str, float] = field(default_factory=dict)
    _coverage_cache: dict[int, Coverage] = field(default_factory=dict, repr=False)

    @property
    def uavs(self) -> int:
        return self.coverage.uavs

    @property
    def missions(self) -> bool:
        """Whether the instance has a ``fleet`` section: its plans are sorties, flown and timed
        (take-off, legs, captures, landing) within the section's limits (docs/design.md §14)."""
        return self.instance.fleet is not None

    @property
    def rules(self) -> Fleet:
        """The mission rules every plan keeps, in one place for the solvers: the instance's
        ``fleet`` section, or without one the paper's problem as those rules' defaults
        (:data:`PAPER_RULES`: one open path per UAV, no limit, no return, the sum of lengths)."""
        return PAPER_RULES if self.instance.fleet is None else self.instance.fleet

    @property
    def photo_seconds(self) -> np.ndarray:
        """``(n_candidates,)`` seconds the camera's photos take at each candidate, beside the
        fleet's ``speed.capture`` per viewpoint (all 0 without a camera): what a sortie's time
        adds for visiting it (docs/design.md §14.2)."""
        return self.captures.photo_seconds

    def coverage_for(self, uavs: int) -> Coverage:
        """Active components and ``S_c`` for another number of UAVs."""
        check_uavs(uavs)
        if uavs not in self._coverage_cache:
            self._coverage_cache[uavs] = plan_coverage(self.visibility, self.candidates,
                                                       self.graph, self.start_nodes, uavs)
        return self._coverage_cache[uavs]

    def summary(self) -> dict:
        """The figures ``tcover info`` prints (JSON-ready; ``errors`` only when stated)."""
        t, cov = self.terrain, self.coverage
        errors = describe_errors(self.instance, len(self.exposure.eyes),
                                 len(self.exposure.offsets))
        return {
            "name": self.instance.name,
            "grid": [t.ny, t.nx],
            "cell_size": [t.dx, t.dy],
            "origin": [t.x0, t.y0],
            "outposts": len(self.instance.outposts),
            **({} if errors is None else {"errors": errors}),
            **({} if self.instance.sensor.camera is None else
               {"camera": describe_camera(self.instance.sensor.camera, self.captures)}),
            "uavs": cov.uavs,
            "targets": int(t.valid.sum()),
            "nodata": int((~t.valid).sum()),
            "flyable": self.graph.n_flyable,
            "flight_levels": self.graph.levels,
            "flight_edges": self.graph.n_edges,
            "components": self.graph.n_components,
            "active_components": len(cov.active_components),
            "candidates": self.candidates.count,
            "candidate_stride": self.candidates.stride,
            "coverable": cov.n_coverable,
            "uncoverable": cov.n_uncoverable,
            "uncoverable_inactive_components": cov.n_lost_to_inactive,
            "cones": self.instance.sensor.cones is not None,
            "fleet": self.rules.describe() if self.missions else None,
            "crs": None if t.georef is None else t.georef.crs_name,
            "frame": "local" if t.georef is None else t.georef.kind,
            "visibility_bytes": self.visibility.nbytes,
            "timings": {k: round(v, 6) for k, v in self.timings.items()},
        }


def check_uavs(uavs: int, starts: int | None = None) -> None:
    """Refuse a UAV count outside ``1 ..`` :data:`~tcover.formats.instance.MAX_UAVS` before any work
    (ten million UAVs would otherwise run for minutes), or one that differs from the number of
    start positions the instance gives (``starts``; ``None``: it gives none)."""
    if uavs < 1:
        raise InputError("uavs", f"must be at least 1, got {uavs}")
    if uavs > MAX_UAVS:
        raise InputError("uavs", f"must be at most {MAX_UAVS}, got {show_number(uavs)}")
    if starts is not None and uavs != starts:
        raise InputError("uavs", f"{uavs} UAVs but the instance gives {starts} start positions")


def candidate_budget(shape: tuple[int, int], instance: Instance) -> int:
    """The most candidates a build of this instance can have: its lattice (or budget)."""
    ny, nx = shape
    stride = instance.candidates.stride
    candidates = math.ceil(ny / stride) * math.ceil(nx / stride)
    if instance.candidates.max is not None:
        candidates = min(candidates, instance.candidates.max)
    return candidates


def build_memory(shape: tuple[int, int], instance: Instance, *, targets: int | None = None,
                 flyable: int | None = None, threads: int | None = None) -> dict[str, int]:
    """Bytes in use at the peak of each build stage (what every earlier stage keeps plus what
    the stage holds at its worst moment), before allocator slack.

    ``N`` grid nodes, ``V`` targets (valid nodes; default ``N``), ``F`` flyable nodes (default
    ``V``, the worst case: every node flyable), ``L`` flight levels, ``O`` outposts, ``K``
    candidates (:func:`candidate_budget`), ``B = K · ceil(V/8) · R`` visibility bytes (``R`` = 2
    bit rows with cones, else 1), ``T`` numba threads, ``E = 8 L F + (L - 1) F`` flight edges
    at most (8 forward neighbours a level, every one hidden, plus the vertical moves), ``C``
    segments per edge-test chunk:

    ====================  ===================================================================
    stage                 bytes at its peak
    ====================  ===================================================================
    ``terrain``           64 N  (stored values, float64 copy, flipped copy, masks, filled)
    ``exposure``          17 N (terrain) + (8 O + 27) N  (``z_vis`` per outpost, exposure
                          ceiling, ceiling, floor, flyable mask and its temporaries)
    ``flight_graph``      kept + 8 N + 8 F + 24 L F + the largest of: 272 F (neighbour pairs,
                          int64 lists and their concatenation), 64 F + 16 E + 170 C (pairs as
                          int32, the kept edges' arrays -- two int32 nodes and a float64
                          length --, one chunk of segments), 40 E + 36 L F (the kept edges
                          beside the CSR matrix being filled: 24 bytes an edge)
    ``candidates``        kept + 64 F
    ``visibility``        kept + 40 K + the larger of 152 V (targets: positions, normals and
                          their tangent bases with temporaries) and 104 V + B + 32 K + 8 N +
                          T (N + 8 V) (kept targets, the bit rows and the sweep's counts, its
                          transposed grid and per-thread decisions; 8 V only with a range
                          or cones)
    ``coverage``          kept + B / R + 4 V + 48 K (a copy of the normal rows being OR-ed,
                          unpacked masks; + 320 V with cones: 256 partial rows unpacked)
    ====================  ===================================================================

    With stated errors the exposure stage also holds a scratch grid (8 N) while it folds an
    outpost's eyes and the UAV's offsets in, and with a horizontal navigation error keeps the
    two corridor grids (16 N) after 40 N of slope grids.

    where *kept* is what the earlier stages keep: 17 N, (8 O + 25) N, the graph ``8 N + 16 F
    + 28 L F + 24 E`` (grid index, nodes, components, positions, CSR rows, two entries an
    edge), 40 K, the targets ``104 V + B``.  With cones the partial views :mod:`tcover.model.coverage`
    pairs up also depend on the data (how many there are), which no bound before the build
    knows.
    """
    ny, nx = shape
    n = ny * nx
    v = n if targets is None else int(targets)
    f = v if flyable is None else int(flyable)
    levels = instance.flight.levels
    outposts = len(instance.outposts)
    k = candidate_budget(shape, instance)
    cones = instance.sensor.cones is not None
    rows = 2 if cones else 1
    bits = k * math.ceil(v / 8) * rows
    t = numba.get_num_threads() if threads is None else int(threads)
    filtered = cones or instance.sensor.range is not None

    lf = levels * f
    edges = 8 * lf + (levels - 1) * f
    terrain = 17 * n
    # stated errors (docs/design.md §18): a scratch z_vis grid while an outpost's eyes or the
    # UAV's offsets are folded in; with a horizontal error also the two corridor grids (kept)
    # and the slope grids behind them (differences, padded copies and sums: 40 N at most)
    horizontal = instance.flight.navigation_error.horizontal > 0
    several = horizontal or any(o.position_error for o in instance.outposts)
    exposure = (8 * outposts + 25 + (16 if horizontal else 0)) * n
    folding = (8 * n if several else 0) + (40 * n if horizontal else 0)
    graph = 8 * n + 16 * f + 28 * lf + 24 * edges
    candidates = 40 * k
    vis = 104 * v + bits
    peaks = {
        "terrain": 64 * n,
        "exposure": terrain + exposure + 2 * n + folding,
        "flight_graph": terrain + exposure + 8 * n + 8 * f + 24 * lf + max(
            272 * f, 64 * f + 16 * edges + CHUNK_SEGMENT_BYTES * min(EDGE_CHUNK, 8 * f),
            40 * edges + 36 * lf),
        "candidates": terrain + exposure + graph + 64 * f,
    }
    before = terrain + exposure + graph + candidates
    peaks["visibility"] = before + max(
        152 * v, 104 * v + bits + 32 * k + 8 * n + t * (n + (8 * v if filtered else 0)))
    peaks["coverage"] = (before + vis + bits // rows + 4 * v + 48 * k
                         + (320 * v if cones else 0))
    return peaks


def estimate_build_bytes(shape: tuple[int, int], instance: Instance, *,
                         targets: int | None = None, flyable: int | None = None) -> int:
    """Upper estimate of the memory a build of this instance and its distance rows need, in
    bytes: the largest stage peak of :func:`build_memory` (by default every node a target and
    flyable, the worst case, known from the grid's shape alone) with allocator slack, plus the
    distance oracle's row cache and a fixed allowance."""
    peak = max(build_memory(shape, instance, targets=targets, flyable=flyable).values())
    return int(SLACK * peak) + ROW_CACHE_BYTES + FIXED_BYTES


def check_memory(shape: tuple[int, int], instance: Instance, available: int | None = None):
    """Refuse a build that would not fit in memory, before allocating anything large."""
    need = estimate_build_bytes(shape, instance)
    have = memory.available_memory() if available is None else available
    if need > 0.8 * have:
        raise InputError("terrain", f"a {shape[0]}×{shape[1]} grid needs about "
                         f"{memory.format_bytes(need)} to build, more than the {memory.format_bytes(have)} "
                         "available (use a coarser grid, a candidates stride/max or fewer "
                         "flight.levels)")


def placed_sites(instance: Instance, uavs: int) -> tuple[str, tuple[tuple[float, float], ...]]:
    """Where the UAVs take off, if the instance says: ``("starts", sites)`` for start positions,
    ``("fleet.launch", sites)`` for a fleet's launch sites (one per UAV), or ``("", ())``."""
    if instance.starts is not None:
        return "starts", instance.starts
    if instance.fleet is not None and instance.fleet.launch is not None:
        return "fleet.launch", instance.fleet.launch_sites(uavs)
    return "", ()


def _site_key(instance: Instance, key: str, k: int) -> str:
    """The key a message names for site ``k`` (a shared launch site is the one key)."""
    shared = key == "fleet.launch" and instance.fleet.shared_launch
    return key if shared else f"{key}[{k}]"


def _check_positions(instance: Instance, terrain: Terrain, uavs: int) -> None:
    extent = (f"(the terrain spans x {terrain.x0:g}..{terrain.x1:g} m, "
              f"y {terrain.y0:g}..{terrain.y1:g} m)")
    for k, o in enumerate(instance.outposts):
        if not terrain.contains(o.x, o.y):
            raise InputError(f"outposts[{k}]", f"({o.x:g}, {o.y:g}) m is outside the terrain {extent}")
    key, sites = placed_sites(instance, uavs)
    for k, (x, y) in enumerate(sites):
        if not terrain.contains(x, y):
            raise InputError(_site_key(instance, key, k), f"({x:g}, {y:g}) m is outside the "
                             f"terrain {extent}")


def _start_nodes(instance: Instance, terrain: Terrain, graph: FlightGraph,
                 uavs: int) -> np.ndarray | None:
    """The ceiling graph node each UAV takes off from (start positions or launch sites)."""
    key, sites = placed_sites(instance, uavs)
    if not key:
        return None
    nodes = []
    for k, (x, y) in enumerate(sites):
        i, j = terrain.nearest_node(x, y)
        node = int(graph.graph_id[i * terrain.nx + j])
        if node < 0:
            raise InputError(_site_key(instance, key, k), f"the node nearest ({x:g}, {y:g}) m is "
                             "not flyable (exposed to an outpost, nodata, or no room between "
                             "floor and ceiling)")
        nodes.append(node)
    return np.array(nodes, dtype=np.int64)


def plan_coverage(visibility: Visibility, candidates: Candidates, graph: FlightGraph,
                  start_nodes: np.ndarray | None, uavs: int) -> Coverage:
    """The coverage for ``uavs`` UAVs: chosen components, or the start positions' ones."""
    if start_nodes is None:
        return choose_coverage(visibility, candidates, uavs)
    check_uavs(uavs, len(start_nodes))
    return fixed_coverage(visibility, candidates, uavs,
                          [graph.component_of(n) for n in start_nodes])


def build_problem(instance: Instance, *, uavs: int | None = None,
                  progress: Callable[[str], None] | None = None,
                  scheduler=None) -> Problem:
    """Build every stage of the model for an instance.

    Parameters
    ----------
    instance
        A parsed instance.
    uavs
        Number of UAVs to choose the active components for (default: the instance's).
    progress
        Called with each stage's name before it starts (for progress on stderr).
    scheduler
        Run the visibility stage on this Dask distributed cluster (:mod:`tcover.model.cluster`): the
        scheduler's address (``tcp://host:8786``; connected to before any work, closed after)
        or a ``distributed.Client``.  The rows are the local build's, bit for bit.

    Raises
    ------
    InputError
        For a terrain that cannot be loaded, positions outside it, unflyable start positions or
        launch sites, a start count that does not match ``uavs``, a build too large for memory,
        a fleet whose limits let no sortie reach any viewpoint, or (``--scheduler``) a
        scheduler that cannot be reached, Dask distributed not installed, or a cluster task
        that failed.
    """
    uavs = instance.uavs if uavs is None else uavs
    check_uavs(uavs, None if instance.starts is None else len(instance.starts))
    timings: dict[str, float] = {}

    def stage(name, func, *args):
        if progress is not None:
            progress(name)
        start = time.perf_counter()
        result = func(*args)
        timings[name] = time.perf_counter() - start
        return result

    check_memory(terrain_shape(instance.terrain, instance.base_dir), instance)
    with client_for(scheduler) as client:  # an unreachable scheduler is refused before work
        terrain = stage("terrain", load_terrain, instance.terrain, instance.base_dir)
        _check_positions(instance, terrain, uavs)
        exposure = stage("exposure", compute_exposure, terrain, instance.outposts,
                         instance.flight, errors_of(instance))
        graph = stage("flight_graph", build_flight_graph, terrain, exposure, instance.flight)
        start_nodes = _start_nodes(instance, terrain, graph, uavs)
        candidates = stage("candidates", select_candidates, graph, terrain.nx,
                           instance.candidates)
        bits = view_bits if client is None else partial(cluster_view_bits, client)
        visibility = stage("visibility", partial(compute_visibility, bits=bits), terrain,
                           candidates, instance.sensor)
    captures = no_camera(candidates.count)
    if instance.sensor.camera is not None:
        captures, visibility = stage("camera", capture_plans, visibility, candidates,
                                     instance.sensor.camera)
    coverage = stage("coverage", plan_coverage, visibility, candidates, graph, start_nodes, uavs)
    fleet = instance.fleet
    distances = DistanceOracle(graph, candidates.graph_node,
                               speeds=None if fleet is None else fleet.speed)
    problem = Problem(instance=instance, terrain=terrain, exposure=exposure, graph=graph,
                      candidates=candidates, visibility=visibility, coverage=coverage,
                      distances=distances, start_nodes=start_nodes,
                      captures=captures, timings=timings)
    problem._coverage_cache[uavs] = coverage
    if fleet is not None:
        check_reach(problem)
    return problem
