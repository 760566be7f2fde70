"""What a camera costs a mission: the real DEMs with the omnidirectional sensor and with a survey
camera, per solver, written to ``reports/vehicles.md``.

Run from the repository root::

    python benchmarks/vehicles.py -o reports/vehicles.md --overwrite

For each DEM of ``instances/real/`` (jacksboro, rmnp, topobathy) it takes two instances: the
multirotor mission variant (``instances/real/README.md``: 25-minute sorties from one launch
site, which reach only part of ``S_c``) and the paper-style instance flown at the multirotor's
speeds without limits (one open path per UAV: every plan sees all of ``S_c``, so lengths and
makespans compare like for like).  Each is planned with the shipped omnidirectional sensor, with
``sensor.camera`` = :data:`CAMERA` (a 20 MP survey camera's field of view: the Mavic 3
Enterprise's wide camera, 4/3 CMOS at 24 mm equivalent, 84° diagonal, 4:3: 71.6° × 56.8°; its
gimbal's -90..+35°; 1.5 s a photo) and, on the paper-style instance, with the same camera
fixed straight down (:data:`NADIR`, a mapping camera).  It builds each, solves with ``pdv``
and ``alns`` (alns capped at ``--time-limit`` seconds, stated; pdv runs to its end), verifies
every plan with ``tcover verify``'s rules, and tabulates length, makespan, sorties, viewpoints,
photos and coverage, and what the camera costs against the omnidirectional model.  Only
verified figures are written.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time
from pathlib import Path

from tcover.formats.files import write_text_atomic
from tcover.formats.fleet import Fleet
from tcover.formats.instance import CameraSpec, read_instance
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

ROOT = Path(__file__).resolve().parent.parent
DEMS = ("jacksboro", "rmnp", "topobathy")
SOLVERS = ("pdv", "alns")
#: The Mavic 3 Enterprise's wide camera (module docstring).
CAMERA = CameraSpec(hfov=71.6, vfov=56.8, pitch=(-90.0, 35.0), photo_time=1.5)
#: The same camera fixed straight down.
NADIR = dataclasses.replace(CAMERA, pitch=(-90.0, -90.0))
#: The sensors of each instance: (name, camera or None).
SENSORS = {"mission": (("omnidirectional", None), ("camera", CAMERA)),
           "paper": (("omnidirectional", None), ("camera", CAMERA), ("nadir camera", NADIR))}


def clock(seconds: float | None) -> str:
    if seconds is None:
        return "—"
    whole = int(round(seconds))
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


def variant(dem: str, kind: str, camera: CameraSpec | None):
    """The multirotor mission variant (``mission``) or the paper-style instance flown at its
    speeds without limits (``paper``), with ``camera``."""
    mission = read_instance(ROOT / "instances" / "real" / f"{dem}-multirotor.json")
    instance = mission if kind == "mission" else dataclasses.replace(
        read_instance(ROOT / "instances" / "real" / f"{dem}.json"),
        fleet=Fleet(speed=mission.fleet.speed))
    return dataclasses.replace(instance, sensor=dataclasses.replace(instance.sensor,
                                                                    camera=camera))


#: pdv's cap, seconds: beyond any run here, so its plans are the same on any machine.
PDV_CAP = 3600.0


def plan_row(problem, solver: str, time_limit: float) -> dict:
    start = time.perf_counter()
    solution = solve(problem, solver, seed=0,
                     time_limit=PDV_CAP if solver == "pdv" else time_limit)
    wall = time.perf_counter() - start
    report = verify_solution(problem.instance, solution, problem)
    photos = sum(len(p) for plan in solution.uavs for p in (plan.photos or ()))
    index = {tuple(x): k for k, x in enumerate(problem.candidates.xyz.tolist())}
    own = sum(len(problem.captures.photos[index[tuple(v)]])  # each viewpoint's own plan
              for plan in solution.uavs for v in plan.viewpoints.tolist())
    return {"solver": solver, "status": solution.status, "verified": report.valid,
            "violations": [v.message for v in report.violations[:3]],
            "sorties": sum(len(p.sorties) for p in solution.uavs),
            "km": report.total_length / 1000, "makespan": report.makespan_s,
            "seen": report.seen, "coverable": report.coverable,
            "viewpoints": solution.viewpoint_count, "photos": photos, "own_photos": own,
            "wall": wall}


def measure(dem: str, time_limit: float, say) -> list[dict]:
    rows = []
    for kind, sensors in SENSORS.items():
        for sensor, camera in sensors:
            start = time.perf_counter()
            problem = build_problem(variant(dem, kind, camera))
            build = time.perf_counter() - start
            counts = problem.captures.count
            for solver in SOLVERS:
                row = plan_row(problem, solver, time_limit)
                row.update(dem=dem, kind=kind, sensor=sensor, build=build,
                           candidates=problem.candidates.count,
                           camera_stage=problem.timings.get("camera"),
                           photos_per_candidate=(int(counts.min()), float(counts.mean()),
                                                 int(counts.max())) if camera else None)
                say(f"{dem} {kind} {sensor} {solver}: {row['status']}, {row['km']:.1f} km, "
                    f"makespan {clock(row['makespan'])}, {row['seen']}/{row['coverable']}, "
                    f"{row['photos']} photos, verified {row['verified']}")
                rows.append(row)
    return rows


def _table(rows: list[dict]) -> list[str]:
    out = ["| DEM | sensor | solver | status | sorties | length km | makespan | viewpoints | "
           "photos (own plans) | seen / S_c | solve s | verified |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        photos = f"{r['photos']} ({r['own_photos']})" if r["own_photos"] else "—"
        out.append(f"| {r['dem']} | {r['sensor']} | {r['solver']} | {r['status']} | "
                   f"{r['sorties']} | {r['km']:.1f} | {clock(r['makespan'])} | "
                   f"{r['viewpoints']} | {photos} | {r['seen']:,} / "
                   f"{r['coverable']:,} ({r['seen'] / max(r['coverable'], 1):.1%}) | "
                   f"{r['wall']:.1f} | {'yes' if r['verified'] else 'NO'} |")
    return out


def _costs(rows: list[dict], kind: str) -> list[str]:
    out = ["| DEM | sensor | solver | S_c | seen | length | makespan | viewpoints | "
           "photos per viewpoint |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] != kind or r["sensor"] == "omnidirectional":
            continue
        omni = next(o for o in rows if (o["dem"], o["kind"], o["solver"], o["sensor"]) ==
                    (r["dem"], kind, r["solver"], "omnidirectional"))
        out.append(
            f"| {r['dem']} | {r['sensor']} | {r['solver']} | "
            f"{r['coverable'] / omni['coverable'] - 1:+.2%} | "
            f"{r['seen'] - omni['seen']:+,} | {r['km'] / omni['km'] - 1:+.1%} | "
            f"{r['makespan'] / omni['makespan'] - 1:+.1%} | "
            f"{r['viewpoints'] - omni['viewpoints']:+d} | "
            f"{r['photos'] / max(r['viewpoints'], 1):.1f} |")
    return out


def _span(values: list[float]) -> str:
    if not values:
        return "—"
    low, high = f"{min(values):+.1%}", f"{max(values):+.1%}"
    return low if low == high else f"{low} to {high}"


def _reading(rows: list[dict]) -> list[str]:
    """What the tables say, from their figures."""
    def against(r):
        return next(o for o in rows if (o["dem"], o["kind"], o["solver"], o["sensor"]) ==
                    (r["dem"], r["kind"], r["solver"], "omnidirectional"))

    out = ["## Reading it", ""]
    for sensor in ("camera", "nadir camera"):
        paper = [r for r in rows if r["kind"] == "paper" and r["sensor"] == sensor]
        if not paper:
            continue
        coverable = [r["coverable"] / against(r)["coverable"] - 1 for r in paper]
        out.append(
            f"- *{sensor}*, paper-style: S_c {_span(coverable)}, "
            f"length {_span([r['km'] / against(r)['km'] - 1 for r in paper])}, makespan "
            f"{_span([r['makespan'] / against(r)['makespan'] - 1 for r in paper])}, "
            f"{sum(r['photos'] for r in paper) / max(sum(r['viewpoints'] for r in paper), 1):.1f} "
            "photos per viewpoint, against the omnidirectional sensor (same solver)"
            + (": a camera fixed straight down credits only the footprint under each "
               "viewpoint, so S_c becomes what the candidates' footprints cover (mapping "
               "needs denser candidates: `candidates.stride`, `candidates.max`)."
               if sensor == "nadir camera" else "."))
    shot = [r for r in rows if r["own_photos"]]
    if shot:
        out.append("- The plans' joint photos against their viewpoints' own capture plans: "
                   f"{_span([r['photos'] / r['own_photos'] - 1 for r in shot])} "
                   f"({sum(r['photos'] for r in shot):,} photos for "
                   f"{sum(r['own_photos'] for r in shot):,} over every plan above).")
    mission = [r for r in rows if r["kind"] == "mission" and r["sensor"] == "camera"]
    if mission:
        out.append(
            "- *camera*, mission variants: targets seen in the same six sorties "
            f"{_span([r['seen'] / against(r)['seen'] - 1 for r in mission])}: each viewpoint's "
            "photos take sortie time that would have reached other viewpoints.")
    out += ["- alns is capped by the clock; where its camera plan is shorter than its "
            "omnidirectional one, that is the search, not the camera.",
            "- Fixed-wing and VTOL vehicles (`fleet.vehicle`) are not built yet: this report "
            "has the multirotor only."]
    return out


def write_report(rows: list[dict], path: Path, time_limit: float, overwrite: bool) -> None:
    unverified = [r for r in rows if not r["verified"]]
    if unverified:
        raise SystemExit(f"not written: {len(unverified)} plans do not verify: "
                         f"{unverified[0]['violations']}")
    lines = [
        "# Vehicles and cameras: what a survey camera costs a mission",
        "",
        f"`python benchmarks/vehicles.py -o {path} --overwrite` on {platform.node()} "
        f"({platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}); "
        f"alns capped at {time_limit:g} s (a clock cap: its figures may differ on another "
        f"machine), pdv at {PDV_CAP:g} s, which no run here reaches (its figures do not). "
        "Every plan below verifies (`tcover verify`'s "
        "rules: hidden at every point, coverage recomputed inside the recorded photos, flight "
        "times with the photos).",
        "",
        "The camera is a 20 MP survey camera's field of view: the Mavic 3 Enterprise wide "
        "camera (4/3 CMOS, 24 mm equivalent, 84° diagonal, 4:3), hfov 71.6°, vfov 56.8°, gimbal "
        "pitch -90..+35°, 1.5 s a photo; photos are taken at yaws every 35.8° and pitches every "
        "28.4° at most (docs/design.md §19), each viewpoint's capture plan a greedy cover of what "
        "its photos can hold; a plan's photos are one greedy cover over all its viewpoints "
        "together, none taking more than its own plan (the photos column; in brackets what "
        "the viewpoints' own plans would take). The *nadir camera* is the same camera fixed "
        "straight down, as a mapping camera flies.",
        "",
        "## Paper-style instances at the multirotor's speeds (everything seen)",
        "",
        "One open path per UAV, no endurance: every plan sees all of S_c, so the camera's cost "
        "is in S_c, length and makespan (12 m/s, 4 m/s up, 3 m/s down, 2 s hover per "
        "viewpoint, plus 1.5 s a photo).",
        "",
        *_table([r for r in rows if r["kind"] == "paper"]),
        "",
        "Against the omnidirectional sensor, same solver:",
        "",
        *_costs(rows, "paper"),
        "",
        "## The multirotor mission variants (one launch site, 25-minute sorties)",
        "",
        "Two UAVs, six sorties each from one launch site (`instances/real/README.md`): no plan "
        "sees all of S_c (`partial`: the rest is beyond one sortie's reach, docs/design.md "
        "§14.5), so the camera's cost shows as targets not seen in the same sorties.",
        "",
        *_table([r for r in rows if r["kind"] == "mission"]),
        "",
        "Against the omnidirectional sensor, same solver:",
        "",
        *_costs(rows, "mission"),
        "",
        "## The build",
        "",
        "| DEM | instance | camera | candidates | photos per candidate (min / mean / max) | "
        "camera stage s | build s |",
        "|---|---|---|---|---|---|---|",
    ]
    seen = set()
    for r in rows:
        key = (r["dem"], r["kind"], r["sensor"])
        if key in seen or r["photos_per_candidate"] is None:
            continue
        seen.add(key)
        lo, mean, hi = r["photos_per_candidate"]
        lines.append(f"| {r['dem']} | {r['kind']} | {r['sensor']} | {r['candidates']} | {lo} / "
                     f"{mean:.1f} / {hi} | {r['camera_stage']:.2f} | {r['build']:.1f} |")
    lines += ["", *_reading(rows), ""]
    write_text_atomic(path, "\n".join(lines), overwrite=overwrite)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--output", default="reports/vehicles.md")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--dems", default=",".join(DEMS))
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    rows = []
    for dem in args.dems.split(","):
        rows += measure(dem, args.time_limit, lambda line: print(line, file=sys.stderr))
    write_report(rows, Path(args.output), args.time_limit, args.overwrite)
    print(f"wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
