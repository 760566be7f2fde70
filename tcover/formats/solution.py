"""Solution files (``tcover-solution/1``, docs/design.md §16): parse, read, write.

A solution holds, per UAV, the viewpoints in visiting order, the flight polyline through them
and its length, then the totals, coverage, runtime, bounds and the solver's statistics.
Coordinates are metres in the instance's frame.  Numbers are written with Python's shortest
round-tripping repr, so reading a written file gives back exactly the same values.

The stated ``length`` and ``total_length`` are what the file says; :meth:`UAVPlan.flown_length`
and :meth:`Solution.flown_length` recompute them from the polylines, and ``tcover verify``
reports any difference.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tcover.errors import InputError
from tcover.formats.files import write_text_atomic
from tcover.formats.instance import read_text
from tcover.formats.validate import check_keys, integer, load_json, number, type_name
from tcover.solver import STATUSES

FORMAT = "tcover-solution/1"


def polyline_length(points: np.ndarray) -> float:
    """Length in metres of a polyline given as ``(n, 3)`` points."""
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def viewpoint_vertices(flight: np.ndarray, viewpoints: np.ndarray,
                       tolerance: float = 1e-6) -> list[int | None]:
    """For each viewpoint in order, the index of the first flight vertex within ``tolerance``
    metres of it, searching on from the previous viewpoint's vertex; ``None`` where the flight
    does not pass it."""
    found: list[int | None] = []
    position = 0
    for point in viewpoints:
        dist = np.linalg.norm(flight[position:] - point, axis=1) if len(flight) else np.zeros(0)
        hits = np.flatnonzero(dist <= tolerance)
        if hits.size == 0:
            found.append(None)
            continue
        position += int(hits[0])
        found.append(position)
    return found


@dataclass(frozen=True)
class Sortie:
    """One battery's flight of a UAV (fleet instances): its ``viewpoints`` ``(k, 3)``, its
    ``flight`` ``(n, 3)`` from take-off to landing, the stated ``length`` (m) and
    ``flight_time_s`` (take-off climb, legs, landing descent and captures)."""

    viewpoints: np.ndarray
    flight: np.ndarray
    length: float
    flight_time_s: float


@dataclass(frozen=True)
class UAVPlan:
    """One UAV's plan: ``viewpoints`` ``(k, 3)``, ``flight`` ``(n, 3)`` and the stated length.

    For a fleet instance also its ``sorties`` (whose viewpoints and flights concatenate to the
    plan's; consecutive sorties share the vertex where one lands and the next takes off) and
    ``flight_time_s``, from its first take-off to its last landing (turnarounds included).
    With a camera (``sensor.camera``), ``photos``: per viewpoint the ``(k, 2)`` photos taken
    there, ``(yaw, pitch)`` in degrees (docs/design.md §19).
    """

    viewpoints: np.ndarray
    flight: np.ndarray
    length: float
    sorties: tuple[Sortie, ...] | None = None
    flight_time_s: float | None = None
    photos: tuple[np.ndarray, ...] | None = None

    def sortie_photos(self, k: int) -> tuple[np.ndarray, ...]:
        """The photos of sortie ``k``'s viewpoints (its slice of :attr:`photos`; empty
        without a camera)."""
        if self.photos is None or self.sorties is None:
            return ()
        start = sum(len(s.viewpoints) for s in self.sorties[:k])
        return self.photos[start:start + len(self.sorties[k].viewpoints)]

    @property
    def flown_length(self) -> float:
        """The length of the flight polyline, recomputed (metres)."""
        return polyline_length(self.flight)


@dataclass(frozen=True)
class Unreached:
    """Targets of ``S_c`` a fleet plan does not see (``targets``): ``beyond_one_sortie`` of them
    no viewpoint within one sortie of a UAV's base sees (endurance or length too short),
    ``not_flown`` the plan ran out of sorties for, or was stopped before."""

    targets: int
    beyond_one_sortie: int
    not_flown: int

    def reason(self, status: str) -> str:
        """In words, for a plan of ``status`` (``partial``: the sorties ran out;
        ``time_limit``: the solve was stopped)."""
        parts = []
        if self.beyond_one_sortie:
            parts.append(f"{self.beyond_one_sortie} beyond one sortie's reach")
        if self.not_flown:
            parts.append(f"{self.not_flown} " + ("not flown: the time limit stopped the solve"
                                                 if status == "time_limit" else
                                                 "left when the sorties ran out"))
        return "; ".join(parts)


@dataclass(frozen=True)
class CoverageFigures:
    """Targets seen out of the coverable set ``S_c``; all targets; those nobody can see; and,
    for a fleet plan that does not see all of ``S_c``, what is left and why."""

    seen: int
    coverable: int
    targets: int
    uncoverable: int
    unreached: Unreached | None = None

    @property
    def complete(self) -> bool:
        return self.seen == self.coverable

    @property
    def fraction(self) -> float:
        return 1.0 if self.coverable == 0 else self.seen / self.coverable


@dataclass(frozen=True)
class Solution:
    """A plan for every UAV with its figures.

    ``total_length`` is ``inf`` for an ``infeasible`` status (written as ``null``), and
    ``lower_bound``/``gap`` are ``None`` where unknown.  ``makespan_s`` (fleet instances) is
    the time at which the last UAV lands.
    """

    instance_name: str
    instance_sha256: str | None
    solver: str
    params: dict[str, Any]
    seed: int
    status: str
    uavs: tuple[UAVPlan, ...]
    total_length: float
    coverage: CoverageFigures
    runtime_s: float
    lower_bound: float | None = None
    gap: float | None = None
    statistics: dict[str, Any] = field(default_factory=dict)
    makespan_s: float | None = None

    def flown_length(self) -> float:
        """The sum of the flight polylines' lengths, recomputed (metres)."""
        return sum(plan.flown_length for plan in self.uavs)

    @property
    def viewpoint_count(self) -> int:
        return sum(len(plan.viewpoints) for plan in self.uavs)


# --------------------------------------------------------------------------------------------
# text ↔ data


def _points(value: Any, where: str) -> np.ndarray:
    if not isinstance(value, list):
        raise InputError(where, f"must be a list of [x, y, z] points, not {type_name(value)}")
    for k, point in enumerate(value):
        if (not isinstance(point, list) or len(point) != 3
                or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c)
                       for c in point)):
            raise InputError(f"{where}[{k}]", "must be a point [x, y, z] of three finite numbers")
    return np.array(value, dtype=np.float64).reshape(-1, 3)


def _parse_sortie(obj: Any, where: str) -> Sortie:
    keys = ("viewpoints", "flight", "length", "flight_time_s")
    check_keys(obj, where, keys, keys)
    flight = _points(obj["flight"], f"{where}.flight")
    if not len(flight):
        raise InputError(f"{where}.flight", "is empty (a sortie flies)")
    return Sortie(viewpoints=_points(obj["viewpoints"], f"{where}.viewpoints"), flight=flight,
                  length=number(obj, "length", where, nonnegative=True),
                  flight_time_s=number(obj, "flight_time_s", where, nonnegative=True))


def _parse_photos(value: Any, where: str, viewpoints: int) -> tuple[np.ndarray, ...]:
    if not isinstance(value, list) or len(value) != viewpoints:
        raise InputError(where, f"must be a list of one list of photos per viewpoint "
                         f"({viewpoints}), not {type_name(value)}"
                         + (f" of {len(value)}" if isinstance(value, list) else ""))
    out = []
    for k, shots in enumerate(value):
        if not isinstance(shots, list) or any(
                not isinstance(p, list) or len(p) != 2 or any(
                    isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c)
                    for c in p) for p in shots):
            raise InputError(f"{where}[{k}]", "must be a list of photos [yaw, pitch], two "
                             "finite numbers each (degrees)")
        out.append(np.array(shots, dtype=np.float64).reshape(-1, 2))
    return tuple(out)


def _parse_plan(obj: Any, where: str) -> UAVPlan:
    check_keys(obj, where, ("viewpoints", "flight", "length", "sorties", "flight_time_s",
                            "photos"), ("viewpoints", "flight", "length"))
    viewpoints = _points(obj["viewpoints"], f"{where}.viewpoints")
    flight = _points(obj["flight"], f"{where}.flight")
    if len(viewpoints) and not len(flight):
        raise InputError(f"{where}.flight", "is empty but the UAV has viewpoints")
    sorties = None
    if obj.get("sorties") is not None:
        if not isinstance(obj["sorties"], list):
            raise InputError(f"{where}.sorties", f"must be a list of sorties, not "
                             f"{type_name(obj['sorties'])}")
        sorties = tuple(_parse_sortie(item, f"{where}.sorties[{k}]")
                        for k, item in enumerate(obj["sorties"]))
    photos = None if obj.get("photos") is None else \
        _parse_photos(obj["photos"], f"{where}.photos", len(viewpoints))
    return UAVPlan(viewpoints=viewpoints, flight=flight,
                   length=number(obj, "length", where, nonnegative=True), sorties=sorties,
                   flight_time_s=number(obj, "flight_time_s", where, None, nonnegative=True,
                                        nullable=True), photos=photos)


def _parse_coverage(obj: Any) -> CoverageFigures:
    keys = ("seen", "coverable", "targets", "uncoverable")
    check_keys(obj, "coverage", keys + ("unreached",), keys)
    unreached = None
    if obj.get("unreached") is not None:
        parts = ("targets", "beyond_one_sortie", "not_flown")
        check_keys(obj["unreached"], "coverage.unreached", parts, parts)
        unreached = Unreached(*(integer(obj["unreached"], key, "coverage.unreached", minimum=0)
                                for key in parts))
    return CoverageFigures(*(integer(obj, key, "coverage", minimum=0) for key in keys),
                           unreached=unreached)


def parse_solution(text: str, source: str = "solution") -> Solution:
    """Parse the text of a solution file.

    Raises
    ------
    InputError
        When the text is not JSON (or nests too deeply, or repeats a key in an object) or
        breaks the format (naming the key and why).
    """
    data = load_json(text, source)
    keys = ("format", "instance", "solver", "params", "seed", "status", "uavs", "total_length",
            "coverage", "runtime_s", "lower_bound", "gap", "statistics", "makespan_s")
    check_keys(data, "", keys, keys[:-2], root="solution")
    if data["format"] != FORMAT:
        raise InputError("format", f"must be {FORMAT!r}, not {data['format']!r}")
    inst = data["instance"]
    check_keys(inst, "instance", ("name", "sha256"), ("name", "sha256"))
    if not isinstance(inst["name"], str):
        raise InputError("instance.name", "must be a string")
    if inst["sha256"] is not None and not isinstance(inst["sha256"], str):
        raise InputError("instance.sha256", "must be a hex digest string or null")
    if not isinstance(data["solver"], str) or not data["solver"]:
        raise InputError("solver", "must be the solver's name")
    for key in ("params", "statistics"):
        if key in data and not isinstance(data[key], dict):
            raise InputError(key, f"must be an object, not {type_name(data[key])}")
    if data["status"] not in STATUSES:
        raise InputError("status", f"must be one of {', '.join(STATUSES)}, not {data['status']!r}")
    if not isinstance(data["uavs"], list):
        raise InputError("uavs", f"must be a list of UAV plans, not {type_name(data['uavs'])}")
    total = number(data, "total_length", "", nonnegative=True, nullable=True)
    if total is None and data["status"] != "infeasible":
        raise InputError("total_length", "is null, which only an infeasible solution may state")
    return Solution(
        instance_name=inst["name"],
        instance_sha256=inst["sha256"],
        solver=data["solver"],
        params=data["params"],
        seed=integer(data, "seed", ""),
        status=data["status"],
        uavs=tuple(_parse_plan(p, f"uavs[{k}]") for k, p in enumerate(data["uavs"])),
        total_length=math.inf if total is None else total,
        coverage=_parse_coverage(data["coverage"]),
        runtime_s=number(data, "runtime_s", "", nonnegative=True),
        lower_bound=number(data, "lower_bound", "", nullable=True),
        gap=number(data, "gap", "", nullable=True),
        statistics=data.get("statistics", {}),
        makespan_s=number(data, "makespan_s", "", None, nonnegative=True, nullable=True),
    )


def _plan_to_dict(plan: UAVPlan) -> dict:
    out = {"viewpoints": plan.viewpoints.tolist(), "flight": plan.flight.tolist(),
           "length": plan.length}
    if plan.sorties is not None:
        out["sorties"] = [{"viewpoints": s.viewpoints.tolist(), "flight": s.flight.tolist(),
                           "length": s.length, "flight_time_s": s.flight_time_s}
                          for s in plan.sorties]
    if plan.flight_time_s is not None:
        out["flight_time_s"] = plan.flight_time_s
    if plan.photos is not None:
        out["photos"] = [p.tolist() for p in plan.photos]
    return out


def solution_to_dict(solution: Solution) -> dict:
    """The JSON object of a solution (the inverse of :func:`parse_solution`); the fleet keys
    (``sorties``, ``flight_time_s``, ``makespan_s``, ``coverage.unreached``) only when set, so a
    plan without a fleet is written exactly as before them."""
    c = solution.coverage
    coverage = {"seen": c.seen, "coverable": c.coverable, "targets": c.targets,
                "uncoverable": c.uncoverable}
    if c.unreached is not None:
        u = c.unreached
        coverage["unreached"] = {"targets": u.targets, "beyond_one_sortie": u.beyond_one_sortie,
                                 "not_flown": u.not_flown}
    out = {
        "format": FORMAT,
        "instance": {"name": solution.instance_name, "sha256": solution.instance_sha256},
        "solver": solution.solver,
        "params": solution.params,
        "seed": solution.seed,
        "status": solution.status,
        "uavs": [_plan_to_dict(plan) for plan in solution.uavs],
        "total_length": None if math.isinf(solution.total_length) else solution.total_length,
        "coverage": coverage,
        "runtime_s": solution.runtime_s,
        "lower_bound": solution.lower_bound,
        "gap": solution.gap,
        "statistics": solution.statistics,
    }
    if solution.makespan_s is not None:
        out["makespan_s"] = solution.makespan_s
    return out


def format_solution(solution: Solution) -> str:
    """The solution as JSON text (one point per line, so diffs stay readable)."""
    return json.dumps(solution_to_dict(solution), indent=1, allow_nan=False) + "\n"


def read_solution(path: str | os.PathLike) -> Solution:
    """Read and parse a solution file; errors name the file and the key."""
    path = Path(path)
    text = read_text(path)
    try:
        return parse_solution(text, source=str(path))
    except InputError as exc:
        if exc.where == str(path):
            raise
        raise InputError(f"{path}: {exc.where}", exc.why) from None


def write_solution(solution: Solution, path: str | os.PathLike, *, overwrite: bool = False):
    """Write a solution file atomically; an existing file is kept unless ``overwrite``."""
    write_text_atomic(path, format_solution(solution), overwrite=overwrite)
