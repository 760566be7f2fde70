"""Ground-station missions and map files from a solution (``tcover export``).

One file per mission, in WGS 84 longitude/latitude with absolute altitudes: the solution's
heights are the DEM's, so a mission's altitudes are in the DEM's vertical datum, which
MAVLink's frame 0 (``MAV_FRAME_GLOBAL``) reads as above mean sea level.  A plan without sorties
(the paper's problem) has one mission per flying UAV, ``uav<k>.<ext>`` (k from 1); a fleet plan
(DESIGN.md §9) one per sortie, ``uav<k>-s<j>.<ext>`` (sortie j of UAV k, both from 1), since
each sortie is one battery and one upload.

Every mission takes off vertically at its first flight vertex (a fleet's launch site for a
UAV's first sortie), flies through every vertex of the hidden flight polyline (the corridor is
hidden from the ground up to its ceiling, so the vertical climb and descent are hidden too),
triggers the camera once at each viewpoint (``MAV_CMD_IMAGE_START_CAPTURE``), and lands at its
last vertex (``MAV_CMD_NAV_LAND``).  With the fleet's ``return`` that last vertex is where it
took off: the return leg is flown as waypoints along the hidden path, never as
``MAV_CMD_NAV_RETURN_TO_LAUNCH``, whose straight line home at the autopilot's return altitude
would leave the hidden corridor.  A fleet mission sets its cruise speed right after the
take-off (``MAV_CMD_DO_CHANGE_SPEED``, ground speed, the fleet's ``speed.cruise``: the speed its
flight time assumes); climb and descent rates are the autopilot's own parameters.

- ``plan``: QGroundControl's JSON plan (``fileType: Plan``, version 1); NaN parameters are
  written as ``null``, as QGroundControl does.
- ``waypoints``: ``QGC WPL 110`` text (tab-separated; row 0 the home position), which
  QGroundControl, Mission Planner and pymavlink read; unused parameters are 0.
- ``geojson``: RFC 7946, one ``LineString`` (lon, lat, altitude) and one ``Point`` per viewpoint.
- ``kml``: absolute-altitude ``LineString`` and viewpoint placemarks.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from tcover.errors import InputError
from tcover.files import write_text_atomic
from tcover.geo import Georeference
from tcover.solution import Solution, viewpoint_vertices
from tcover.terrain import Terrain

#: The formats, each also its files' extension.
FORMATS = ("plan", "waypoints", "geojson", "kml")

MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
SPEED_TYPE_GROUNDSPEED = 1
MAV_CMD_IMAGE_START_CAPTURE = 2000
MAV_TYPE_QUADROTOR = 2
FIRMWARE = {"px4": 12, "ardupilot": 3, "generic": 0}

ALTITUDE_NOTE = ("altitudes are metres in the DEM's vertical datum (absolute; MAVLink frame 0 "
                 "takes them as above mean sea level)")


@dataclass(frozen=True)
class MissionItem:
    """One mission command; ``params`` are MAVLink's seven (NaN: unused/unchanged)."""

    command: int
    frame: int
    params: tuple[float, float, float, float, float, float, float]


@dataclass(frozen=True)
class Mission:
    """One flight in WGS 84 (a UAV's, or one sortie of it): home on the ground, then the
    items.  ``sortie`` (from 1) and ``flight_time_s`` only for a fleet plan's sorties."""

    uav: int
    home: tuple[float, float, float]  # lat, lon, ground altitude
    items: tuple[MissionItem, ...]
    path: np.ndarray  # (n, 3) lon, lat, altitude of the flight vertices
    viewpoints: np.ndarray  # (k, 3) lon, lat, altitude
    length_m: float
    sortie: int | None = None
    flight_time_s: float | None = None
    cruise_speed: float | None = None

    @property
    def name(self) -> str:
        """``uav<k>`` or ``uav<k>-s<j>``: the file's name without its extension."""
        return f"uav{self.uav}" + ("" if self.sortie is None else f"-s{self.sortie}")

    @property
    def title(self) -> str:
        """``UAV k`` or ``UAV k sortie j``, for map files."""
        return f"UAV {self.uav}" + ("" if self.sortie is None else f" sortie {self.sortie}")


def item_count(vertices: int, viewpoints: int, change_speed: bool) -> int:
    """Mission items (the home position not counted) of a flight with ``vertices`` vertices and
    ``viewpoints`` camera triggers: take-off, the speed item of a fleet mission, a waypoint per
    vertex, a trigger per viewpoint, landing."""
    return 2 + int(change_speed) + vertices + viewpoints


def _lonlatalt(points: np.ndarray, georef: Georeference) -> np.ndarray:
    if len(points) == 0:
        return np.zeros((0, 3))
    lon, lat = georef.to_lonlat(points[:, 0], points[:, 1])
    return np.column_stack([np.atleast_1d(lon), np.atleast_1d(lat), points[:, 2]])


def _flights(solution: Solution):
    """``(uav, sortie or None, flight, viewpoints, length, flight time or None)`` of every
    mission: a plan's sorties when it states them, else each UAV that visits a viewpoint."""
    for u, plan in enumerate(solution.uavs):
        if plan.sorties is not None:
            for k, sortie in enumerate(plan.sorties):
                yield u, k, sortie.flight, sortie.viewpoints, sortie.length, sortie.flight_time_s
        elif len(plan.viewpoints):
            flight = plan.flight if len(plan.flight) else plan.viewpoints[:1]
            yield u, None, flight, plan.viewpoints, plan.length, None


def mission_paths(solution: Solution, fmt: str, folder: str | os.PathLike, *,
                  overwrite: bool = False) -> list[Path]:
    """The files :func:`write_missions` will write for this solution, refused now (before any
    work) when one exists and not ``overwrite``."""
    paths = [Path(folder) / (f"uav{u + 1}" + ("" if k is None else f"-s{k + 1}") + f".{fmt}")
             for u, k, *_ in _flights(solution)]
    if not overwrite:
        for path in paths:
            if path.exists():
                raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    return paths


def build_missions(solution: Solution, terrain: Terrain, georef: Georeference, *,
                   fleet_cruise: float | None = None) -> list[Mission]:
    """The missions of a solution: one per sortie of a fleet plan, else one per UAV that flies
    (a UAV with no viewpoints gets none).  ``fleet_cruise`` (m/s, the fleet's
    ``speed.cruise``) adds a ``DO_CHANGE_SPEED`` item after the take-off."""
    nan = float("nan")
    missions = []
    for u, k, flight, viewpoints, length, seconds in _flights(solution):
        name = f"UAV {u + 1}" + ("" if k is None else f" sortie {k + 1}")
        if not len(flight):
            raise InputError("solution", f"{name}: the flight is empty")
        path = _lonlatalt(flight, georef)
        views = _lonlatalt(viewpoints, georef)
        shots = viewpoint_vertices(flight, viewpoints)
        if None in shots:
            raise InputError("solution", f"{name}: a viewpoint is not a vertex of its flight")
        ground = terrain.height_at(flight[[0, -1], 0], flight[[0, -1], 1])
        first, last = path[0], path[-1]
        items = [MissionItem(MAV_CMD_NAV_TAKEOFF, MAV_FRAME_GLOBAL,
                             (0.0, 0.0, 0.0, nan, first[1], first[0], first[2]))]
        if fleet_cruise is not None:
            items.append(MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION,
                                     (float(SPEED_TYPE_GROUNDSPEED), float(fleet_cruise), -1.0,
                                      0.0, 0.0, 0.0, 0.0)))
        for v, (lon, lat, alt) in enumerate(path):
            items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL,
                                     (0.0, 0.0, 0.0, nan, lat, lon, alt)))
            for _ in range(shots.count(v)):
                items.append(MissionItem(MAV_CMD_IMAGE_START_CAPTURE, MAV_FRAME_MISSION,
                                         (0.0, 0.0, 1.0, 0.0, nan, nan, nan)))
        items.append(MissionItem(MAV_CMD_NAV_LAND, MAV_FRAME_GLOBAL,
                                 (0.0, 0.0, 0.0, nan, last[1], last[0], float(ground[1]))))
        missions.append(Mission(uav=u + 1, home=(first[1], first[0], float(ground[0])),
                                items=tuple(items), path=path, viewpoints=views,
                                length_m=length, sortie=None if k is None else k + 1,
                                flight_time_s=seconds, cruise_speed=fleet_cruise))
    return missions


def check_items(missions: list[Mission], max_items: int, *, simplified: bool = False) -> None:
    """Refuse missions with more than ``max_items`` items, naming the first and its count.

    Raises
    ------
    InputError
        Naming ``--max-items``.
    """
    over = [m for m in missions if len(m.items) > max_items]
    if not over:
        return
    first = over[0]
    more = f" (and {len(over) - 1} more mission{'s' if len(over) > 2 else ''})" \
        if len(over) > 1 else ""
    hint = "even simplified as far as hidden chords go" if simplified else \
        "--simplify replaces runs of vertices by hidden chords"
    raise InputError("--max-items", f"{first.name} has {len(first.items):,} items, more than "
                     f"{max_items:,}{more}; {hint}")


def _json_number(value: float):
    return None if np.isnan(value) else float(value)


def format_plan(mission: Mission, *, firmware: str = "px4", cruise_speed: float = 15.0,
                hover_speed: float = 5.0) -> str:
    """QGroundControl ``.plan`` JSON of one mission (a fleet mission's own cruise speed
    replaces ``cruise_speed``)."""
    if mission.cruise_speed is not None:
        cruise_speed = mission.cruise_speed
    items = [{"type": "SimpleItem", "autoContinue": True, "command": item.command,
              "doJumpId": k + 1, "frame": item.frame,
              "params": [_json_number(p) for p in item.params]}
             for k, item in enumerate(mission.items)]
    plan = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"version": 2, "firmwareType": FIRMWARE[firmware],
                        "vehicleType": MAV_TYPE_QUADROTOR, "cruiseSpeed": float(cruise_speed),
                        "hoverSpeed": float(hover_speed), "plannedHomePosition": list(mission.home),
                        "items": items},
            "geoFence": {"version": 2, "circles": [], "polygons": []},
            "rallyPoints": {"version": 2, "points": []}}
    return json.dumps(plan, indent=1) + "\n"


def format_waypoints(mission: Mission) -> str:
    """``QGC WPL 110`` text of one mission: home in row 0, then the items."""
    def row(seq, current, item):
        params = [0.0 if np.isnan(p) else p for p in item.params]
        cells = [seq, current, item.frame, item.command, *(repr(float(p)) for p in params), 1]
        return "\t".join(str(c) for c in cells)

    lat, lon, alt = mission.home
    home = MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, (0, 0, 0, 0, lat, lon, alt))
    lines = ["QGC WPL 110", row(0, 1, home)]
    lines += [row(k + 1, 0, item) for k, item in enumerate(mission.items)]
    return "\n".join(lines) + "\n"


def format_geojson(mission: Mission, crs_name: str) -> str:
    """RFC 7946 GeoJSON of one mission: the path and its viewpoints."""
    common = {"uav": mission.uav, "altitude": ALTITUDE_NOTE, "source_crs": crs_name}
    if mission.sortie is not None:
        common["sortie"] = mission.sortie
    timing = {} if mission.flight_time_s is None else {"flight_time_s": mission.flight_time_s,
                                                        "cruise_speed": mission.cruise_speed}
    features = [{"type": "Feature", "geometry": {"type": "LineString",
                                                 "coordinates": mission.path.tolist()},
                 "properties": {**common, "kind": "path", "length_m": mission.length_m,
                                "viewpoints": len(mission.viewpoints), **timing}}]
    features += [{"type": "Feature", "geometry": {"type": "Point", "coordinates": v.tolist()},
                  "properties": {**common, "kind": "viewpoint", "order": k + 1}}
                 for k, v in enumerate(mission.viewpoints)]
    return json.dumps({"type": "FeatureCollection", "features": features}, indent=1) + "\n"


def format_kml(mission: Mission) -> str:
    """KML of one mission: the path and its viewpoints at absolute altitudes."""
    def coords(points):
        return " ".join(f"{lon!r},{lat!r},{alt!r}" for lon, lat, alt in points.tolist())

    marks = [f"""  <Placemark><name>{mission.title} path ({mission.length_m:.1f} m)</name>
   <LineString><altitudeMode>absolute</altitudeMode><coordinates>{coords(mission.path)}</coordinates></LineString>
  </Placemark>"""]
    marks += [f"""  <Placemark><name>{mission.title} viewpoint {k + 1}</name>
   <Point><altitudeMode>absolute</altitudeMode><coordinates>{coords(v[None])}</coordinates></Point>
  </Placemark>""" for k, v in enumerate(mission.viewpoints)]
    return ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n <Document>\n"
            f"  <name>tcover {mission.title}</name>\n"
            f"  <description>{escape(ALTITUDE_NOTE)}</description>\n"
            + "\n".join(marks) + "\n </Document>\n</kml>\n")


def write_missions(missions: list[Mission], fmt: str, folder: str | os.PathLike, *,
                   crs_name: str = "", overwrite: bool = False, **plan_options) -> list[Path]:
    """Write ``<mission name>.<fmt>`` for every mission into ``folder``; returns the paths.
    Nothing is written when one of the files exists (unless ``overwrite``)."""
    if fmt not in FORMATS:
        raise InputError("--format", f"must be one of {', '.join(FORMATS)}, not {fmt!r}")
    if not missions:
        raise InputError("solution", "no UAV visits a viewpoint; there is nothing to export")
    folder = Path(folder)
    paths = [folder / f"{m.name}.{fmt}" for m in missions]
    if not overwrite:
        for path in paths:
            if path.exists():
                raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    folder.mkdir(parents=True, exist_ok=True)
    for mission, path in zip(missions, paths, strict=True):
        text = {"plan": lambda m: format_plan(m, **plan_options),
                "waypoints": format_waypoints,
                "geojson": lambda m: format_geojson(m, crs_name),
                "kml": format_kml}[fmt](mission)
        write_text_atomic(path, text, overwrite=True)
    return paths


def export(solution: Solution, terrain: Terrain, georef: Georeference, fmt: str,
           folder: str | os.PathLike, *, overwrite: bool = False,
           fleet_cruise: float | None = None, **plan_options) -> list[Path]:
    """Write one file per mission into ``folder`` (module docstring); returns the paths.
    ``fleet_cruise`` is a fleet's cruise speed (it adds the speed item and replaces the
    ``.plan``'s ``cruise_speed``)."""
    if fmt not in FORMATS:
        raise InputError("--format", f"must be one of {', '.join(FORMATS)}, not {fmt!r}")
    missions = build_missions(solution, terrain, georef, fleet_cruise=fleet_cruise)
    return write_missions(missions, fmt, folder, crs_name=georef.crs_name, overwrite=overwrite,
                          **plan_options)
