"""Independent verification of a solution against its instance (docs/design.md §15).

Nothing in the solution is trusted but its flight polylines and viewpoints.  From the instance
this recomputes, with the *plain reference* implementations (never the fast kernels):

* every vertex is finite and inside the terrain — checked first, before any other work;
* every flight segment, at *every* point (decided exactly, :mod:`tcover.model.hidden`), is at least
  ``clearance`` and at most ``max_agl`` above the bilinear terrain, and hidden from every
  outpost in range even ``margin`` higher up (less :data:`MARGIN_SLACK`); a point within the
  margin but still hidden is reported as a margin violation, a point in view as seen;
* each UAV's flight passes through its viewpoints in order and, with start positions, begins at
  its start;
* each UAV's length and the total, from the polylines;
* what the viewpoints see (range, cones and sight lines by the reference rule, the 120° rule for
  partial pairs by :func:`~tcover.model.visibility.views_opposite`), and so the coverage of ``S_c``
  for the instance's UAV count (or the count the caller gives), never the solution's own;
* the claims: no more UAVs than that count, a lower bound no larger than the length, a gap that
  is the one the bound gives, ``optimal`` only with a bound equal to the length, and a bound or
  ``optimal`` only with the model it holds on stated (``statistics.optimal_on``, recorded by the
  exact solvers: the file says it, not the plug-ins installed here; :data:`BUILT_IN_EXACT`'s
  older files excepted), ``infeasible`` only for a
  plan that does not see everything.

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
from tcover.formats.instance import Instance
from tcover.formats.solution import Solution, polyline_length, viewpoint_vertices
from tcover.model.coverage import coverable_by
from tcover.model.hidden import corridor_violation_reference, exposed_parameter_reference, raise_for
from tcover.model.problem import Problem, build_problem, check_uavs, placed_sites
from tcover.model.visibility import (
    NORMAL_VIEW,
    PARTIAL_VIEW,
    terrain_targets,
    view_bits,
    view_kinds_reference_batch,
    views_opposite,
)
from tcover.verify_photos import outside_photos, plan_views
from tcover.verify_worlds import CheckedWorlds, checked_worlds

#: Metres of slack for comparing positions and corridor bounds.
TOLERANCE = 1e-6
#: Metres less than the margin by which flights are raised for the margin test: twice the
#: build's (:data:`tcover.model.hidden.RAISE_SLACK`), so rounding differences between the two
#: implementations never turn a flight-graph edge into a violation.
MARGIN_SLACK = 2e-6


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

    ``flown_lengths`` and the coverage counts are recomputed; ``segments`` is the number of
    flight segments checked at every point against the corridor and every outpost.
    """

    violations: list[Violation] = field(default_factory=list)
    flown_lengths: list[float] = field(default_factory=list)
    seen: int = 0
    coverable: int = 0
    targets: int = 0
    uncoverable: int = 0
    segments: int = 0
    makespan_s: float | None = None
    incomplete: str | None = None
    worlds: str = ""

    @property
    def valid(self) -> bool:
        """No violation: hidden, in the corridor, within the limits, and every claim true —
        including, for a plan that sees only part of ``S_c``, why (:attr:`incomplete`)."""
        return not self.violations

    @property
    def complete(self) -> bool:
        """Valid and seeing every coverable target (what a comparison of lengths counts)."""
        return self.valid and self.seen == self.coverable

    @property
    def total_length(self) -> float:
        return float(sum(self.flown_lengths))

    def add(self, kind: str, message: str, uav: int | None = None, segment: int | None = None):
        self.violations.append(Violation(kind, message, uav, segment))


def _fmt(point) -> str:
    return "(" + ", ".join(f"{c:.1f}" for c in point) + ")"


def _outside_vertices(report: Verification, terrain, solution: Solution) -> None:
    """One violation per UAV whose flight or viewpoints have a vertex that is not finite or
    lies outside the terrain (checked before anything costly)."""
    t = terrain
    for u, plan in enumerate(solution.uavs):
        for what, points in (("flight", plan.flight), ("viewpoints", plan.viewpoints)):
            if len(points) == 0:
                continue
            inside = (np.isfinite(points).all(axis=1)
                      & (points[:, 0] >= t.x0 - TOLERANCE) & (points[:, 0] <= t.x1 + TOLERANCE)
                      & (points[:, 1] >= t.y0 - TOLERANCE) & (points[:, 1] <= t.y1 + TOLERANCE))
            if not inside.all():
                k = int(np.flatnonzero(~inside)[0])
                report.add("outside", f"UAV {u + 1}: {what} vertex {k + 1} {_fmt(points[k])} is "
                           f"outside the terrain (x {t.x0:g}..{t.x1:g} m, y {t.y0:g}..{t.y1:g} m)"
                           f"{f' and {int((~inside).sum()) - 1} more' if (~inside).sum() > 1 else ''}",
                           u)


def _footprint_entered(a: np.ndarray, b: np.ndarray, centre, radius: float) -> bool:
    """Whether the horizontal projection of ``a → b`` comes within ``radius`` of ``centre``."""
    d = np.asarray(b[:2], dtype=float) - a[:2]
    c = centre - a[:2]
    s = 0.0 if not d.any() else min(max(float(c @ d) / float(d @ d), 0.0), 1.0)
    return math.hypot(*(a[:2] + s * d - centre)) <= radius


def _check_corridor(report: Verification, problem: Problem, worlds: CheckedWorlds, u: int,
                    s: int, where: str, a: np.ndarray, b: np.ndarray) -> None:
    t, spec = problem.terrain, problem.instance.flight
    floor, top = spec.clearance + worlds.allowance, spec.max_agl - worlds.allowance
    grids = [(worlds.below, floor, top)] if worlds.below is worlds.above else \
        [(worlds.below, floor, math.inf), (worlds.above, -math.inf, top)]
    for grid, low, high in grids:
        bad = corridor_violation_reference(grid, t.x0, t.y0, t.dx, t.dy, a, b, low, high,
                                           TOLERANCE)
        if bad is not None:
            kind, at, agl = bad
            limit = (f"below the clearance {spec.clearance:g} m" if kind == "floor"
                     else f"above max_agl {spec.max_agl:g} m")
            if worlds.below is not worlds.above or worlds.allowance:
                limit += " in some world the errors allow"
            report.add(kind, f"{where} is {agl:.2f} m above the terrain at "
                       f"{_fmt(a + at * (b - a))}, {limit}", u, s)
            return


def _check_flight(report: Verification, problem: Problem, worlds: CheckedWorlds, u: int,
                  flight: np.ndarray) -> None:
    """Corridor and outpost checks of one UAV's flight at every point of every segment (a
    single vertex is a segment of length 0), in every world checked, one violation per
    segment and kind."""
    t, spec = problem.terrain, problem.instance.flight
    grid = (t.los_heights, t.x0, t.y0, t.dx, t.dy)
    ends = zip(flight[:-1], flight[1:], strict=True) if len(flight) > 1 else [(flight[0],) * 2]
    for s, (a, b) in enumerate(ends):
        report.segments += 1
        where = f"UAV {u + 1}, segment {s + 1} {_fmt(a)} → {_fmt(b)}"
        _check_corridor(report, problem, worlds, u, s, where, a, b)
        for cx, cy, radius, k in worlds.footprints:
            if _footprint_entered(a, b, np.array([cx, cy]), radius):
                report.add("seen", f"{where} comes within {radius:.1f} m of outpost "
                           f"{int(k) + 1}, which may stand there", u, s)
        for o in range(len(problem.instance.outposts)):
            _check_outpost(report, worlds, spec.margin, grid, u, s, where, o, a, b)


def _check_outpost(report: Verification, worlds: CheckedWorlds, margin: float, grid, u: int,
                   s: int, where: str, o: int, a: np.ndarray, b: np.ndarray) -> None:
    """One segment against one outpost's tests (an eye, the segment shifted by an offset): one
    violation at the first that sees it or comes within the margin."""
    seen_lift = np.array([0.0, 0.0, worlds.allowance])
    lift = np.array([0.0, 0.0, raise_for(margin + worlds.allowance, MARGIN_SLACK)])
    for e, j in worlds.tests:
        if worlds.owner[e] != o:
            continue
        eye, reach = worlds.eyes[e], worlds.ranges[e]
        d = np.array([worlds.offsets[j][0], worlds.offsets[j][1], 0.0])
        at = exposed_parameter_reference(*grid, a + d + lift, b + d + lift, eye, reach)
        if at is None:
            continue
        seen = exposed_parameter_reference(*grid, a + d + seen_lift, b + d + seen_lift,
                                           eye, reach)
        if seen is not None:
            report.add("seen", f"{where} is seen by outpost {o + 1} at "
                       f"{_fmt(a + seen * (b - a))}", u, s)
        else:
            report.add("margin", f"{where} comes within the margin {margin:g} m of "
                       f"outpost {o + 1}'s view at {_fmt(a + at * (b - a))}", u, s)
        return


def _check_order(report: Verification, u: int, viewpoints: np.ndarray, flight: np.ndarray):
    """The flight passes through the viewpoints in their order."""
    for v, vertex in enumerate(viewpoint_vertices(flight, viewpoints, TOLERANCE)):
        if vertex is None:
            report.add("viewpoint", f"UAV {u + 1}: viewpoint {v + 1} {_fmt(viewpoints[v])} is "
                       "not on its flight (after the previous viewpoint)", u)


def _check_start(report: Verification, problem: Problem, site: tuple[float, float], u: int,
                 flight: np.ndarray, what: str):
    """The flight takes off at the node nearest its start position or launch site."""
    i, j = problem.terrain.nearest_node(*site)
    node = (problem.terrain.x0 + j * problem.terrain.dx, problem.terrain.y0 + i * problem.terrain.dy)
    if not len(flight) or math.hypot(flight[0, 0] - node[0], flight[0, 1] - node[1]) > TOLERANCE:
        where = _fmt(flight[0]) if len(flight) else "nowhere (no flight)"
        report.add("start", f"UAV {u + 1} starts at {where}, not at its {what} "
                   f"({node[0]:.1f}, {node[1]:.1f})", u)


def _same_point(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.linalg.norm(np.asarray(a) - np.asarray(b)) <= TOLERANCE)


def _check_photos(report: Verification, problem: Problem, u: int, plan) -> None:
    """A camera's photos: recorded for every viewpoint, each at a pitch the gimbal reaches;
    none without a camera."""
    camera = problem.instance.sensor.camera
    if camera is None:
        if plan.photos is not None:
            report.add("photos", f"UAV {u + 1} records photos, but the instance has no camera "
                       "(sensor.camera)", u)
        return
    if plan.photos is None:
        if len(plan.viewpoints):
            report.add("photos", f"UAV {u + 1}: the instance's camera sees only in photos, and "
                       "the plan records none (each viewpoint's photos)", u)
        return
    low, high = camera.pitch
    for k, shots in enumerate(plan.photos):
        bad = [p for p in shots[:, 1].tolist() if not low - 1e-9 <= p <= high + 1e-9]
        if bad:
            report.add("photos", f"UAV {u + 1} viewpoint {k + 1}: a photo at pitch {bad[0]:g}°, "
                       f"beyond the gimbal's {low:g}..{high:g}°", u)


def _sortie_seconds(problem: Problem, flight: np.ndarray, captures: int,
                    photos: int = 0) -> float:
    """Flight time of a sortie by the rule of docs/design.md §14.2, computed here, plainly: take-off
    climb from the ground, each segment the slower of horizontal at cruise and vertical at the
    climb or descent rate, landing descent, the captures, and with a camera ``photo_time`` for
    each of its ``photos``."""
    speed = problem.instance.fleet.speed
    ground = problem.terrain.height_at
    seconds = max(flight[0][2] - float(ground(flight[0][0], flight[0][1])), 0.0) / speed.climb
    for a, b in zip(flight[:-1], flight[1:], strict=True):
        rise = b[2] - a[2]
        vertical = rise / speed.climb if rise > 0 else -rise / speed.descent
        seconds += max(math.hypot(b[0] - a[0], b[1] - a[1]) / speed.cruise, vertical)
    seconds += max(flight[-1][2] - float(ground(flight[-1][0], flight[-1][1])), 0.0) / speed.descent
    seconds += captures * speed.capture
    camera = problem.instance.sensor.camera
    return seconds if camera is None else seconds + photos * camera.photo_time


def _check_sorties(report: Verification, problem: Problem, u: int, plan) -> list[float]:
    """One UAV's sorties: they make up its plan, take off where the last landed, return when
    they must, keep their limits and state their lengths and times; the times recomputed."""
    fleet = problem.instance.fleet
    sorties = plan.sorties or ()
    name = f"UAV {u + 1}"
    if plan.sorties is None and len(plan.flight):
        report.add("sorties", f"{name}: a fleet plan must state its sorties", u)
        return []
    if len(sorties) > fleet.sorties:
        report.add("sorties", f"{name} flies {len(sorties)} sorties, at most {fleet.sorties} "
                   "allowed (fleet.sorties)", u)
    if sorties:
        flight = np.concatenate([sorties[0].flight] + [s.flight[1:] for s in sorties[1:]])
        views = np.concatenate([s.viewpoints for s in sorties])
        if flight.shape != plan.flight.shape or not np.allclose(flight, plan.flight, rtol=0,
                                                                atol=TOLERANCE) \
                or views.shape != plan.viewpoints.shape \
                or not np.allclose(views, plan.viewpoints, rtol=0, atol=TOLERANCE):
            report.add("sorties", f"{name}: its flight and viewpoints are not those of its "
                       "sorties, one after the other", u)
    times = []
    for k, sortie in enumerate(sorties):
        where = f"{name} sortie {k + 1}"
        if k and not _same_point(sortie.flight[0], sorties[k - 1].flight[-1]):
            report.add("sorties", f"{where} takes off at {_fmt(sortie.flight[0])}, not where "
                       f"sortie {k} landed {_fmt(sorties[k - 1].flight[-1])}", u)
        if fleet.return_to_launch and not _same_point(sortie.flight[0], sortie.flight[-1]):
            report.add("return", f"{where} lands at {_fmt(sortie.flight[-1])}, not where it "
                       f"took off {_fmt(sortie.flight[0])} (fleet.return)", u)
        _check_order(report, u, sortie.viewpoints, sortie.flight)
        length = polyline_length(sortie.flight)
        seconds = _sortie_seconds(problem, sortie.flight, len(sortie.viewpoints),
                                  sum(len(p) for p in plan.sortie_photos(k)))
        times.append(seconds)
        if abs(sortie.length - length) > TOLERANCE * max(1.0, length):
            report.add("length", f"{where}: states {sortie.length:.6f} m, flies {length:.6f} m", u)
        if abs(sortie.flight_time_s - seconds) > 1e-6 * max(1.0, seconds):
            report.add("time", f"{where}: states {sortie.flight_time_s:.3f} s of flight, takes "
                       f"{seconds:.3f} s", u)
        if fleet.endurance is not None and seconds > (fleet.endurance - fleet.reserve) \
                + 1e-6 * fleet.endurance:
            kept = f" less its {fleet.reserve:g} s reserve" if fleet.reserve else ""
            report.add("endurance", f"{where} takes {seconds:.1f} s, beyond the endurance "
                       f"{fleet.endurance:g} s{kept}", u)
        if fleet.max_length is not None and length > fleet.max_length * (1 + 1e-9) + TOLERANCE:
            report.add("endurance", f"{where} flies {length:.1f} m, beyond max_length "
                       f"{fleet.max_length:g} m", u)
    total = sum(times) + fleet.turnaround * max(len(times) - 1, 0)
    if plan.flight_time_s is None or abs(plan.flight_time_s - total) > 1e-6 * max(1.0, total):
        stated = "none" if plan.flight_time_s is None else f"{plan.flight_time_s:.3f} s"
        report.add("time", f"{name}: states {stated} from first take-off to last landing, "
                   f"takes {total:.3f} s", u)
    return [total]


def reference_seen(problem: Problem, viewpoints: np.ndarray, wanted: np.ndarray,
                   photos=None) -> np.ndarray:
    """``(N,)`` bool: which of the targets ``wanted`` the viewpoints ``(k, 3)`` see, every view
    confirmed by the reference rules (the fast rows only propose candidates).  With a camera
    a view counts only inside one of the viewpoint's ``photos`` (one ``(j, 2)`` array of
    ``(yaw, pitch)`` per viewpoint; none given: no view counts)."""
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
    if sensor.camera is not None:
        outside = outside_photos(sensor.camera, viewpoints, photos or ((),) * len(viewpoints),
                                 proposed, targets.xyz)
        normal &= ~outside
        proposed &= ~outside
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
                    *, uavs: int | None = None, check_digest: bool = True) -> Verification:
    """Check a solution against its instance (see the module docstring).

    Parameters
    ----------
    instance
        The instance the solution claims to be for.
    solution
        The solution to check.
    problem
        The instance's built model, if already at hand (it is built otherwise).
    uavs
        The number of UAVs the plan must cover ``S_c`` with and may use at most: by default the
        problem's (when given) or the instance's.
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
    if uavs is None:
        uavs = problem.uavs if problem is not None else instance.uavs
    if not solution.uavs:
        report.add("uavs", "the solution has no UAVs")
        return report
    check_uavs(uavs, None if instance.starts is None else len(instance.starts))
    key, sites = placed_sites(instance, uavs)
    if len(solution.uavs) > uavs:
        report.add("uavs", f"the solution has {len(solution.uavs)} UAVs but the instance allows "
                   f"{uavs}" + ("" if problem is not None else " (verify --uavs checks another "
                                "count)"))
    if problem is None:
        problem = build_problem(instance, uavs=uavs)
    _outside_vertices(report, problem.terrain, solution)
    if report.violations:  # nothing else is meaningful, and sampling far vertices is unbounded
        return report
    uav_times: list[float] = []
    worlds = checked_worlds(problem)
    report.worlds = worlds.description
    for u, plan in enumerate(solution.uavs):
        flight = plan.flight
        if len(flight):
            _check_flight(report, problem, worlds, u, flight)
        _check_order(report, u, plan.viewpoints, flight)
        _check_photos(report, problem, u, plan)
        if u < len(sites) and (len(flight) or key == "starts"):  # a fleet UAV may stay down
            _check_start(report, problem, sites[u], u, flight,
                         "start position" if key == "starts" else "launch site")
        if instance.fleet is not None:
            uav_times.extend(_check_sorties(report, problem, u, plan))
        flown = polyline_length(flight)
        report.flown_lengths.append(flown)
        if abs(plan.length - flown) > TOLERANCE * max(1.0, flown):
            report.add("length", f"UAV {u + 1}: the solution states {plan.length:.6f} m but its "
                       f"flight is {flown:.6f} m long", u)
    if math.isfinite(solution.total_length) and abs(solution.total_length - report.total_length) \
            > TOLERANCE * max(1.0, report.total_length):
        report.add("length", f"total length stated as {solution.total_length:.6f} m, flown "
                   f"{report.total_length:.6f} m")
    if instance.fleet is not None:
        _check_makespan(report, solution, uav_times)
    _check_coverage(report, problem, solution, uavs)
    _check_claims(report, solution)
    return report


def _check_makespan(report: Verification, solution: Solution, uav_times: list[float]) -> None:
    report.makespan_s = max(uav_times, default=0.0)
    stated = solution.makespan_s
    if stated is None or abs(stated - report.makespan_s) > 1e-6 * max(1.0, report.makespan_s):
        report.add("time", f"makespan stated as {'none' if stated is None else f'{stated:.3f} s'},"
                   f" the last UAV lands after {report.makespan_s:.3f} s")


def _check_coverage(report: Verification, problem: Problem, solution: Solution, uavs: int):
    """What the viewpoints see of ``S_c`` for ``uavs`` UAVs, and the coverage the file states.

    A plan that leaves targets unseen is valid only as what it says it is: stopped by the
    time limit (``time_limit``), or cut short by a fleet's limits (``partial``, whose
    ``coverage.unreached`` is then decided from the instance: :func:`_check_unreached`).
    """
    coverage = problem.coverage_for(uavs)
    viewpoints = np.concatenate([p.viewpoints for p in solution.uavs]) \
        if solution.viewpoint_count else np.zeros((0, 3))
    points, photos = plan_views(solution.uavs)
    seen = reference_seen(problem, points, coverage.coverable, photos)
    seen &= coverage.coverable
    report.seen = int(seen.sum())
    report.coverable = coverage.n_coverable
    report.targets = problem.visibility.n_targets
    report.uncoverable = coverage.n_uncoverable
    missing = report.coverable - report.seen
    unreached = solution.coverage.unreached
    fleet = problem.instance.fleet
    stated = solution.coverage
    if (stated.seen, stated.coverable, stated.targets, stated.uncoverable) != \
            (report.seen, report.coverable, report.targets, report.uncoverable):
        report.add("coverage", f"coverage misstated: the solution says {stated.seen}/"
                   f"{stated.coverable} seen of {stated.targets} targets ({stated.uncoverable} "
                   f"uncoverable), the verifier counts {report.seen}/{report.coverable} of "
                   f"{report.targets} ({report.uncoverable} uncoverable)")
    if not missing:
        if unreached is not None:
            report.add("coverage", f"coverage.unreached counts {unreached.targets} targets, but "
                       "every coverable target is seen")
        return
    unseen = coverage.coverable & ~seen
    if solution.status == "time_limit" or (solution.status == "partial" and fleet is not None):
        if fleet is not None and (unreached is not None or solution.status == "partial"):
            _check_unreached(report, problem, solution, unseen, viewpoints)
        report.incomplete = (f"{missing} of {report.coverable} coverable targets unseen, "
                             + ("stopped by the time limit" if solution.status == "time_limit"
                                else "cut short by the fleet's limits")
                             + (f": {unreached.reason(solution.status)}"
                                if unreached is not None else ""))
        return
    what = ("status partial needs a fleet section; " if solution.status == "partial" else "")
    report.add("coverage", f"coverage: {what}{missing} of {report.coverable} coverable targets "
               f"are not seen ({report.seen / max(report.coverable, 1):.1%} seen)")


# --------------------------------------------------------------------------------------------
# What a fleet plan leaves unseen, and why (decided from the instance)


def _node_at(problem: Problem, point: np.ndarray) -> int | None:
    """The flight-graph node at ``point`` (metres), or ``None`` when no node is there."""
    near = np.flatnonzero(np.abs(problem.graph.xyz - point).max(axis=1) <= TOLERANCE)
    return int(near[0]) if near.size else None


def _candidates_at(problem: Problem, points: np.ndarray) -> np.ndarray:
    """Indices of the candidates at ``points`` (metres; points that are not candidates are
    left out)."""
    index = {tuple(p): k for k, p in enumerate(problem.candidates.xyz.tolist())}
    return np.array(sorted({index[tuple(p)] for p in np.asarray(points).tolist()
                            if tuple(p) in index}), dtype=np.int64)


def _one_sortie_reach(problem: Problem, takeoff: int | None) -> np.ndarray:
    """``(n_candidates,)`` bool: the candidates one sortie taking off at graph node
    ``takeoff`` can visit within the fleet's endurance and length (both inclusive), by the
    flight-time rule of docs/design.md §14.2 over the hidden flight distances; ``takeoff=None``: a
    sortie that takes off and lands at the candidate itself.  The verifier's own statement of
    the rule, as :func:`_sortie_seconds` is of the flight time: it does not call the
    library's (:func:`tcover.model.missions.single_sortie_reach`), whose answers it checks."""
    fleet, cand = problem.instance.fleet, problem.candidates
    speed = fleet.speed
    ground = problem.terrain.heights.ravel()[problem.graph.node_flat[
        cand.graph_node % problem.graph.n_flyable]]
    up = np.maximum(cand.xyz[:, 2] - ground, 0.0)
    if takeoff is None:
        length, seconds = np.zeros(cand.count), up / speed.climb + up / speed.descent
    else:
        rise = max(problem.graph.xyz[takeoff, 2] - float(problem.terrain.heights.ravel()[
            problem.graph.node_flat[takeoff % problem.graph.n_flyable]]), 0.0)
        out, back = problem.distances.site_time_rows(takeoff)
        dist = np.asarray(problem.distances.site_row(takeoff))
        if fleet.return_to_launch:
            length, seconds = 2 * dist, rise / speed.climb + out + back + rise / speed.descent
        else:
            length, seconds = dist, rise / speed.climb + out + up / speed.descent
    seconds = seconds + speed.capture
    camera = problem.instance.sensor.camera
    if camera is not None:  # the photos of each candidate's capture plan, each photo_time long
        seconds = seconds + problem.captures.count * camera.photo_time
    ok = np.isfinite(length) & np.isfinite(seconds)
    if fleet.max_length is not None:
        ok &= length <= fleet.max_length
    if fleet.endurance is not None:
        ok &= seconds <= fleet.endurance - fleet.reserve
    return ok


def _seen_from(problem: Problem, chosen: np.ndarray) -> np.ndarray:
    """Targets the candidates ``chosen`` see together, by the model's rows and rules."""
    return coverable_by(problem.visibility, problem.candidates, chosen)


def _takeoffs(problem: Problem, solution: Solution) -> tuple[list, list]:
    """The plan's bases (where its sorties take off from when they return, or its launch
    sites; ``[None]`` when a sortie may take off at any viewpoint) and, per UAV with a sortie
    left, ``(uav, sorties flown, where its next sortie would take off)``.

    A take-off that is not a flight-graph node is ``"off"`` (its reach cannot be read from the
    distance rows)."""
    fleet, starts = problem.instance.fleet, problem.start_nodes

    def node(point):
        found = _node_at(problem, point)
        return "off" if found is None else found

    bases, left = [], []
    for u, plan in enumerate(solution.uavs):
        sorties = plan.sorties or ()
        launch = None if starts is None or u >= len(starts) else int(starts[u])
        first = node(sorties[0].flight[0]) if sorties else None
        base = launch if launch is not None else (first if fleet.return_to_launch else None)
        if launch is not None or (base is not None and fleet.return_to_launch):
            bases.append(base)
        if len(sorties) < fleet.sorties:
            nxt = base if fleet.return_to_launch or not sorties else node(sorties[-1].flight[-1])
            left.append((u, len(sorties), nxt))
    return (list(dict.fromkeys(bases)) or [None]), left


def _check_unreached(report: Verification, problem: Problem, solution: Solution,
                     unseen: np.ndarray, viewpoints: np.ndarray) -> None:
    """A fleet plan's account of what it leaves unseen, decided from the instance (one line
    for the first claim that is false):

    * ``coverage.unreached`` counts the unseen targets;
    * ``beyond_one_sortie`` is exactly the number of them that no viewpoint within one sortie
      of the plan's bases sees (the bases' distance rows and the fleet's limits tell);
    * for a ``partial`` plan, the rest (``not_flown``) is left only because the sorties ran
      out: a UAV with a sortie left whose next sortie (from where it would take off) reaches a
      viewpoint that sees one of them — alone or with the plan's own viewpoints — makes the
      plan incomplete, not partial.

    Reach is a fact of the model, as ``S_c`` is: the hidden flight distances from the take-off
    nodes and the visibility rows of the candidates.
    """
    unreached, status = solution.coverage.unreached, solution.status
    missing = int(unseen.sum())
    if unreached is None or unreached.targets != missing or \
            unreached.beyond_one_sortie + unreached.not_flown != unreached.targets:
        report.add("coverage", f"coverage: {missing} of {report.coverable} coverable targets are "
                   "not seen, and coverage.unreached does not say so (targets = beyond_one_sortie"
                   f" + not_flown = {missing})")
        return
    bases, left = _takeoffs(problem, solution)
    if "off" in bases or any(nxt == "off" for _, _, nxt in left):
        report.add("coverage", "coverage.unreached: a sortie takes off away from every node of "
                   "the flight graph, so what one sortie from there reaches cannot be decided")
        return
    reach = np.zeros(problem.candidates.count, dtype=bool)
    for base in bases:
        reach |= _one_sortie_reach(problem, base)
    beyond = int((unseen & ~_seen_from(problem, np.flatnonzero(reach))).sum())
    if unreached.beyond_one_sortie != beyond:
        where = ("the launch sites" if problem.start_nodes is not None else
                 "the UAVs' bases" if bases != [None] else "any viewpoint")
        report.add("coverage", f"coverage.unreached: {unreached.beyond_one_sortie} of the "
                   f"{missing} unseen targets are said to be beyond one sortie's reach, but "
                   f"{beyond} are: the other {missing - beyond} are seen from viewpoints one "
                   f"sortie from {where} reaches")
        return
    if status != "partial" or beyond == missing:
        return
    visited = _candidates_at(problem, viewpoints)
    for u, flown, takeoff in left:
        within = np.flatnonzero(_one_sortie_reach(problem, takeoff))
        could = unseen & _seen_from(problem, np.union1d(visited, within))
        if could.any():
            where = ("anywhere" if takeoff is None else
                     _fmt(problem.graph.xyz[takeoff]))
            report.add("coverage", f"status partial, but UAV {u + 1} has flown {flown} of "
                       f"{problem.instance.fleet.sorties} sorties, and one more from {where} "
                       f"reaches viewpoints that see {int(could.sum())} of the unseen targets: "
                       "the plan is incomplete, not cut short by the fleet's limits", u)
            return


#: tcover's own exact solvers: their files from before they recorded ``optimal_on`` state a
#: bound without it, and stay valid.
BUILT_IN_EXACT = ("milp", "cpsat")


def _states_its_bound(solution: Solution) -> bool:
    """Whether the file says what its lower bound holds on (``statistics.optimal_on``, which
    exact solvers record), or comes from one of :data:`BUILT_IN_EXACT`.  The file decides,
    not the plug-ins installed here: it verifies the same on every machine."""
    return "optimal_on" in solution.statistics or solution.solver in BUILT_IN_EXACT


def _check_claims(report: Verification, solution: Solution) -> None:
    """The status, lower bound and gap must agree with the plan as flown."""
    flown, bound, gap, status = (report.total_length, solution.lower_bound, solution.gap,
                                 solution.status)
    slack = TOLERANCE * max(1.0, flown)
    if (bound is not None or status == "optimal") and not _states_its_bound(solution):
        report.add("claim", "the solution claims " + ("optimality" if status == "optimal"
                                                      else f"a lower bound of {bound:g} m")
                   + f", but {solution.solver!r} does not state what its bound holds on "
                   "(statistics.optimal_on, which exact solvers record)")
    if bound is not None and bound > flown + slack:
        report.add("claim", f"the lower bound {bound:.6f} m exceeds the length flown "
                   f"{flown:.6f} m")
    if gap is not None:
        expected = None if bound is None else max(0.0, (flown - bound) / flown) if flown > 0 \
            else 0.0
        if gap < 0:
            report.add("claim", f"the gap {gap:g} is negative")
        elif expected is None:
            report.add("claim", f"a gap ({gap:g}) is stated without a lower bound")
        elif abs(gap - expected) > 1e-6:
            report.add("claim", f"the gap {gap:g} is not the one the lower bound gives "
                       f"({expected:g})")
    if status == "optimal" and (bound is None or abs(flown - bound) > slack):
        report.add("claim", "status optimal needs a lower bound equal to the length flown "
                   f"({flown:.6f} m), " + ("but none is stated" if bound is None
                                           else f"not {bound:.6f} m"))
    if status == "infeasible" and report.coverable and report.seen == report.coverable:
        report.add("claim", "status infeasible, yet the plan sees every coverable target")
    if status == "partial" and report.seen == report.coverable:
        report.add("claim", "status partial, yet the plan sees every coverable target")
