"""Independent verification of a solution against its instance (DESIGN.md §8).

Nothing in the solution is trusted but its flight polylines and viewpoints.  From the instance
this recomputes, with the *reference* line-of-sight rule (never the fast kernels):

* every flight segment, sampled at most a quarter of the smaller cell apart (the flight graph's
  own sample points, end points included), is inside the terrain, at least ``clearance`` above
  it, at most ``max_agl`` above it, and blocked from every outpost in range;
* each UAV's flight passes through its viewpoints in order and, with start positions, begins at
  its start;
* each UAV's length and the total, from the polylines;
* what the viewpoints see (range, cones and sight lines by the reference rule, the 120° rule for
  partial pairs by :func:`~tcover.visibility.views_opposite`), and so the coverage of ``S_c``.

The coverable set ``S_c`` itself is a fact of the model built from the instance (it is the
denominator and the set that must be seen).  The fast rows only *propose* which viewpoint may
see a target; every view that is counted has been confirmed by the reference rule, so a
disagreement can only make the verifier count less, never more.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tcover.errors import InputError
from tcover.flight import segment_pieces
from tcover.instance import Instance
from tcover.los import segments_blocked_reference_batch
from tcover.problem import Problem, build_problem
from tcover.solution import Solution, polyline_length, viewpoint_vertices
from tcover.visibility import (
    NORMAL_VIEW,
    PARTIAL_VIEW,
    terrain_targets,
    view_bits,
    view_kinds_reference_batch,
    views_opposite,
)

#: Metres of slack for comparing positions and corridor bounds.
TOLERANCE = 1e-6


@dataclass(frozen=True)
class Violation:
    """One thing wrong with a solution: its kind, a message, and where (UAV, segment; 1-based
    in messages, 0-based here)."""

    kind: str
    message: str
    uav: int | None = None
    segment: int | None = None


@dataclass
class Verification:
    """What the verifier found.

    ``flown_lengths`` and the coverage counts are recomputed; ``samples`` is the number of flight
    samples checked against every outpost.
    """

    violations: list[Violation] = field(default_factory=list)
    flown_lengths: list[float] = field(default_factory=list)
    seen: int = 0
    coverable: int = 0
    targets: int = 0
    uncoverable: int = 0
    samples: int = 0

    @property
    def valid(self) -> bool:
        return not self.violations

    @property
    def total_length(self) -> float:
        return float(sum(self.flown_lengths))

    def add(self, kind: str, message: str, uav: int | None = None, segment: int | None = None):
        self.violations.append(Violation(kind, message, uav, segment))


def _fmt(point) -> str:
    return "(" + ", ".join(f"{c:.1f}" for c in point) + ")"


def _samples(flight: np.ndarray, dx: float, dy: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample points of a polyline (end points included) and the segment of each."""
    if len(flight) == 1:
        return flight.copy(), np.zeros(1, dtype=np.int64)
    points, segment = [], []
    for s in range(len(flight) - 1):
        a, b = flight[s], flight[s + 1]
        pieces = segment_pieces(a[0], a[1], b[0], b[1], dx, dy)
        f = np.arange(pieces + 1)[:, None] / pieces
        points.append(a + f * (b - a))
        segment.append(np.full(pieces + 1, s))
    return np.concatenate(points), np.concatenate(segment)


def _check_flight(report: Verification, problem: Problem, u: int, flight: np.ndarray) -> None:
    """Corridor and outpost checks of one UAV's flight, one violation per segment and kind."""
    t, flight_spec = problem.terrain, problem.instance.flight
    q, seg = _samples(flight, t.dx, t.dy)
    report.samples += len(q)
    found: dict[tuple[int, str], str] = {}
    inside = ((q[:, 0] >= t.x0 - TOLERANCE) & (q[:, 0] <= t.x1 + TOLERANCE)
              & (q[:, 1] >= t.y0 - TOLERANCE) & (q[:, 1] <= t.y1 + TOLERANCE))
    for k in np.flatnonzero(~inside):
        found.setdefault((int(seg[k]), "outside"), f"leaves the terrain at {_fmt(q[k])}")
    ground = t.height_at(q[:, 0], q[:, 1])
    low = inside & (q[:, 2] < ground + flight_spec.clearance - TOLERANCE)
    high = inside & (q[:, 2] > ground + flight_spec.max_agl + TOLERANCE)
    for k in np.flatnonzero(low):
        found.setdefault((int(seg[k]), "floor"), f"is {q[k, 2] - ground[k]:.2f} m above the "
                         f"terrain at {_fmt(q[k])}, below the clearance {flight_spec.clearance:g} m")
    for k in np.flatnonzero(high):
        found.setdefault((int(seg[k]), "ceiling"), f"is {q[k, 2] - ground[k]:.2f} m above the "
                         f"terrain at {_fmt(q[k])}, above max_agl {flight_spec.max_agl:g} m")
    for o, (eye, reach) in enumerate(zip(problem.exposure.eyes, problem.exposure.ranges,
                                         strict=True)):
        near = inside & (np.hypot(q[:, 0] - eye[0], q[:, 1] - eye[1]) <= reach)
        idx = np.flatnonzero(near)
        blocked = segments_blocked_reference_batch(t.los_heights, t.x0, t.y0, t.dx, t.dy,
                                                   np.repeat(eye[None, :], len(idx), 0), q[idx])
        for k in idx[~blocked]:
            found.setdefault((int(seg[k]), f"seen-{o}"), f"is seen by outpost {o + 1} at "
                             f"{_fmt(q[k])}")
    for (s, kind), text in sorted(found.items()):
        a, b = flight[s], flight[min(s + 1, len(flight) - 1)]
        report.add("seen" if kind.startswith("seen") else kind,
                   f"UAV {u + 1}, segment {s + 1} {_fmt(a)} → {_fmt(b)} {text}", u, s)


def _check_order(report: Verification, u: int, viewpoints: np.ndarray, flight: np.ndarray):
    """The flight passes through the viewpoints in their order."""
    for v, vertex in enumerate(viewpoint_vertices(flight, viewpoints, TOLERANCE)):
        if vertex is None:
            report.add("viewpoint", f"UAV {u + 1}: viewpoint {v + 1} {_fmt(viewpoints[v])} is "
                       "not on its flight (after the previous viewpoint)", u)


def _check_start(report: Verification, problem: Problem, u: int, flight: np.ndarray):
    x, y = problem.instance.starts[u]
    i, j = problem.terrain.nearest_node(x, y)
    node = (problem.terrain.x0 + j * problem.terrain.dx, problem.terrain.y0 + i * problem.terrain.dy)
    if not len(flight) or math.hypot(flight[0, 0] - node[0], flight[0, 1] - node[1]) > TOLERANCE:
        where = _fmt(flight[0]) if len(flight) else "nowhere (no flight)"
        report.add("start", f"UAV {u + 1} starts at {where}, not at its start position "
                   f"({node[0]:.1f}, {node[1]:.1f})", u)


def reference_seen(problem: Problem, viewpoints: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: which of the targets ``wanted`` the viewpoints ``(k, 3)`` see, every view
    confirmed by the reference rules (the fast rows only propose candidates)."""
    terrain, sensor = problem.terrain, problem.instance.sensor
    targets = terrain_targets(terrain)
    seen = np.zeros(targets.flat.size, dtype=bool)
    if len(viewpoints) == 0 or not wanted.any():
        return seen
    normal_bits, partial_bits = view_bits(terrain, viewpoints, targets, sensor)
    n = targets.flat.size
    normal = np.unpackbits(normal_bits, axis=1, count=n, bitorder="little").astype(bool)
    proposed = normal | (np.unpackbits(partial_bits, axis=1, count=n, bitorder="little")
                         .astype(bool) if partial_bits is not None else False)
    # First pass: one proposed normal view per target.
    first = wanted & normal.any(axis=0)
    p = np.flatnonzero(first)
    v = normal[:, p].argmax(axis=0)
    kinds = view_kinds_reference_batch(terrain, viewpoints[v], targets.xyz[p],
                                       targets.normals[p], sensor)
    seen[p[kinds == NORMAL_VIEW]] = True
    # Second pass: every proposed view of the targets still unseen.
    rest = np.flatnonzero(wanted & ~seen & proposed.any(axis=0))
    if rest.size == 0:
        return seen
    vv, pp = np.nonzero(proposed[:, rest])
    pp = rest[pp]
    kinds = view_kinds_reference_batch(terrain, viewpoints[vv], targets.xyz[pp],
                                       targets.normals[pp], sensor)
    seen[pp[kinds == NORMAL_VIEW]] = True
    opposite = sensor.cones.opposite_deg if sensor.cones is not None else None
    partial_views: dict[int, list[int]] = {}
    for a, b in zip(vv[kinds == PARTIAL_VIEW].tolist(), pp[kinds == PARTIAL_VIEW].tolist(),
                    strict=True):
        if not seen[b]:
            partial_views.setdefault(b, []).append(a)
    for target, views in partial_views.items():
        seen[target] = any(views_opposite(targets.xyz[target], targets.normals[target],
                                          viewpoints[a], viewpoints[b], opposite)
                           for i, a in enumerate(views) for b in views[i + 1:])
    return seen


def check_instance_digest(instance: Instance, solution: Solution, *,
                          hint: str = "; pass --any-instance to check it anyway") -> None:
    """Refuse a solution whose recorded instance digest is another file's (``hint`` ends the
    message).

    Raises
    ------
    InputError
        If both digests are known and differ.
    """
    if (solution.instance_sha256 and instance.sha256
            and solution.instance_sha256 != instance.sha256):
        raise InputError("solution", f"was made for instance {solution.instance_name!r} with "
                         f"sha256 {solution.instance_sha256[:12]}…, not this file "
                         f"({instance.sha256[:12]}…){hint}")


def verify_solution(instance: Instance, solution: Solution, problem: Problem | None = None,
                    *, check_digest: bool = True) -> Verification:
    """Check a solution against its instance (see the module docstring).

    Parameters
    ----------
    instance
        The instance the solution claims to be for.
    solution
        The solution to check.
    problem
        The instance's built model, if already at hand (it is built otherwise).
    check_digest
        Refuse a solution whose recorded instance digest differs from this instance's.

    Raises
    ------
    InputError
        If the solution was made for another instance.
    """
    if check_digest:
        check_instance_digest(instance, solution)
    report = Verification()
    uavs = len(solution.uavs)
    if uavs == 0:
        report.add("uavs", "the solution has no UAVs")
        return report
    if instance.starts is not None and uavs != len(instance.starts):
        report.add("uavs", f"the solution has {uavs} UAVs but the instance gives "
                   f"{len(instance.starts)} start positions")
        uavs = len(instance.starts)
    if problem is None:
        problem = build_problem(instance, uavs=uavs)
    for u, plan in enumerate(solution.uavs):
        flight = plan.flight
        if len(flight):
            _check_flight(report, problem, u, flight)
        _check_order(report, u, plan.viewpoints, flight)
        if instance.starts is not None and u < len(instance.starts):
            _check_start(report, problem, u, flight)
        flown = polyline_length(flight)
        report.flown_lengths.append(flown)
        if abs(plan.length - flown) > TOLERANCE * max(1.0, flown):
            report.add("length", f"UAV {u + 1}: the solution states {plan.length:.6f} m but its "
                       f"flight is {flown:.6f} m long", u)
    if math.isfinite(solution.total_length) and abs(solution.total_length - report.total_length) \
            > TOLERANCE * max(1.0, report.total_length):
        report.add("length", f"total length stated as {solution.total_length:.6f} m, flown "
                   f"{report.total_length:.6f} m")

    coverage = problem.coverage_for(uavs)
    viewpoints = np.concatenate([p.viewpoints for p in solution.uavs]) \
        if solution.viewpoint_count else np.zeros((0, 3))
    seen = reference_seen(problem, np.unique(viewpoints, axis=0), coverage.coverable)
    report.seen = int((seen & coverage.coverable).sum())
    report.coverable = coverage.n_coverable
    report.targets = problem.visibility.n_targets
    report.uncoverable = coverage.n_uncoverable
    missing = report.coverable - report.seen
    if missing:
        report.add("coverage", f"coverage: {missing} of {report.coverable} coverable targets are "
                   f"not seen ({report.seen / max(report.coverable, 1):.1%} seen)")
    stated = solution.coverage
    if (stated.seen, stated.coverable, stated.targets, stated.uncoverable) != \
            (report.seen, report.coverable, report.targets, report.uncoverable):
        report.add("coverage", f"coverage misstated: the solution says {stated.seen}/"
                   f"{stated.coverable} seen of {stated.targets} targets ({stated.uncoverable} "
                   f"uncoverable), the verifier counts {report.seen}/{report.coverable} of "
                   f"{report.targets} ({report.uncoverable} uncoverable)")
    return report
