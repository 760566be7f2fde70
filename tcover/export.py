"""Ground-station missions and map files from a solution (``tcover export``).

One file per UAV, ``uav<k>.<ext>`` (k from 1), in WGS 84 longitude/latitude with absolute
altitudes: the solution's heights are the DEM's, so a mission's altitudes are in the DEM's
vertical datum, which MAVLink's frame 0 (``MAV_FRAME_GLOBAL``) reads as above mean sea level.

Every mission takes off vertically at the first flight vertex, flies through every vertex of
the hidden flight polyline (the corridor is hidden from the ground up to its ceiling, so the
vertical climb and descent are hidden too), triggers the camera once at each viewpoint
(``MAV_CMD_IMAGE_START_CAPTURE``), and lands at the last vertex.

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
    """One UAV's mission in WGS 84: home on the ground, then the items."""

    uav: int
    home: tuple[float, float, float]  # lat, lon, ground altitude
    items: tuple[MissionItem, ...]
    path: np.ndarray  # (n, 3) lon, lat, altitude of the flight vertices
    viewpoints: np.ndarray  # (k, 3) lon, lat, altitude
    length_m: float


def _lonlatalt(points: np.ndarray, georef: Georeference) -> np.ndarray:
    if len(points) == 0:
        return np.zeros((0, 3))
    lon, lat = georef.to_lonlat(points[:, 0], points[:, 1])
    return np.column_stack([np.atleast_1d(lon), np.atleast_1d(lat), points[:, 2]])


def build_missions(solution: Solution, terrain: Terrain, georef: Georeference) -> list[Mission]:
    """The missions of every UAV that flies (a UAV with no viewpoints gets none)."""
    nan = float("nan")
    missions = []
    for u, plan in enumerate(solution.uavs):
        if len(plan.viewpoints) == 0:
            continue
        flight = plan.flight if len(plan.flight) else plan.viewpoints[:1]
        path = _lonlatalt(flight, georef)
        views = _lonlatalt(plan.viewpoints, georef)
        shots = viewpoint_vertices(flight, plan.viewpoints)
        if None in shots:
            raise InputError("solution", f"UAV {u + 1}: a viewpoint is not a vertex of its "
                             "flight")
        ground = terrain.height_at(flight[[0, -1], 0], flight[[0, -1], 1])
        first, last = path[0], path[-1]
        items = [MissionItem(MAV_CMD_NAV_TAKEOFF, MAV_FRAME_GLOBAL,
                             (0.0, 0.0, 0.0, nan, first[1], first[0], first[2]))]
        for k, (lon, lat, alt) in enumerate(path):
            items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL,
                                     (0.0, 0.0, 0.0, nan, lat, lon, alt)))
            for _ in range(shots.count(k)):
                items.append(MissionItem(MAV_CMD_IMAGE_START_CAPTURE, MAV_FRAME_MISSION,
                                         (0.0, 0.0, 1.0, 0.0, nan, nan, nan)))
        items.append(MissionItem(MAV_CMD_NAV_LAND, MAV_FRAME_GLOBAL,
                                 (0.0, 0.0, 0.0, nan, last[1], last[0], float(ground[1]))))
        missions.append(Mission(uav=u + 1, home=(first[1], first[0], float(ground[0])),
                                items=tuple(items), path=path, viewpoints=views,
                                length_m=plan.length))
    return missions


def _json_number(value: float):
    return None if np.isnan(value) else float(value)


def format_plan(mission: Mission, *, firmware: str = "px4", cruise_speed: float = 15.0,
                hover_speed: float = 5.0) -> str:
    """QGroundControl ``.plan`` JSON of one mission."""
    items = [{"type": "SimpleItem", "autoContinue": True, "command": item.command,
              "doJumpId": k + 1, "frame": item.frame,
              "params": [_json_number(p) for p in item.params]}
             for k, item in enumerate(mission.items)]
    plan = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"version": 2, "firmwareType": FIRMWARE[firmware],
                        "vehicleType": MAV_TYPE_QUADROTOR, "cruiseSpeed": cruise_speed,
                        "hoverSpeed": hover_speed, "plannedHomePosition": list(mission.home),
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
    features = [{"type": "Feature", "geometry": {"type": "LineString",
                                                 "coordinates": mission.path.tolist()},
                 "properties": {**common, "kind": "path", "length_m": mission.length_m,
                                "viewpoints": len(mission.viewpoints)}}]
    features += [{"type": "Feature", "geometry": {"type": "Point", "coordinates": v.tolist()},
                  "properties": {**common, "kind": "viewpoint", "order": k + 1}}
                 for k, v in enumerate(mission.viewpoints)]
    return json.dumps({"type": "FeatureCollection", "features": features}, indent=1) + "\n"


def format_kml(mission: Mission) -> str:
    """KML of one mission: the path and its viewpoints at absolute altitudes."""
    def coords(points):
        return " ".join(f"{lon!r},{lat!r},{alt!r}" for lon, lat, alt in points.tolist())

    marks = [f"""  <Placemark><name>UAV {mission.uav} path ({mission.length_m:.1f} m)</name>
   <LineString><altitudeMode>absolute</altitudeMode><coordinates>{coords(mission.path)}</coordinates></LineString>
  </Placemark>"""]
    marks += [f"""  <Placemark><name>UAV {mission.uav} viewpoint {k + 1}</name>
   <Point><altitudeMode>absolute</altitudeMode><coordinates>{coords(v[None])}</coordinates></Point>
  </Placemark>""" for k, v in enumerate(mission.viewpoints)]
    return ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n <Document>\n"
            f"  <name>tcover UAV {mission.uav}</name>\n"
            f"  <description>{escape(ALTITUDE_NOTE)}</description>\n"
            + "\n".join(marks) + "\n </Document>\n</kml>\n")


def export(solution: Solution, terrain: Terrain, georef: Georeference, fmt: str,
           folder: str | os.PathLike, *, overwrite: bool = False, **plan_options) -> list[Path]:
    """Write one ``uav<k>.<ext>`` per flying UAV into ``folder``; returns the paths."""
    if fmt not in FORMATS:
        raise InputError("--format", f"must be one of {', '.join(FORMATS)}, not {fmt!r}")
    missions = build_missions(solution, terrain, georef)
    if not missions:
        raise InputError("solution", "no UAV visits a viewpoint; there is nothing to export")
    folder = Path(folder)
    paths = [folder / f"uav{m.uav}.{fmt}" for m in missions]
    if not overwrite:
        for path in paths:
            if path.exists():
                raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    folder.mkdir(parents=True, exist_ok=True)
    crs_name = georef.crs_name
    for mission, path in zip(missions, paths, strict=True):
        text = {"plan": lambda m: format_plan(m, **plan_options),
                "waypoints": format_waypoints,
                "geojson": lambda m: format_geojson(m, crs_name),
                "kml": format_kml}[fmt](mission)
        write_text_atomic(path, text, overwrite=True)
    return paths
