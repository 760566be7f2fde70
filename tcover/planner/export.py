"""Ground-station missions and map files from a solution (``tcover export``).

One file per mission, in WGS 84 longitude/latitude, with altitudes in one of three references
(:data:`ALTITUDES`, ``--altitude``):

- ``relative`` (the default; MAVLink frame 3, ``MAV_FRAME_GLOBAL_RELATIVE_ALT``): metres above
  the mission's *home*, the ground under its take-off vertex -- where the vehicle is armed,
  which is where PX4 and ArduPilot set home.  That is a fleet's launch site for a UAV's first
  sortie (and, with ``return``, for every sortie); a later sortie without ``return`` takes off,
  after its battery swap, where the previous one landed, and its altitudes are relative to that
  ground.  The model's heights are differences of the DEM's own heights here, so the DEM's
  vertical datum does not matter.
- ``terrain`` (frame 10, ``MAV_FRAME_GLOBAL_TERRAIN_ALT``): metres above the terrain, the
  vertex's altitude minus the DEM's height there (the model's AGL).  Between two waypoints the
  autopilot holds a height above the terrain interpolated along the leg, which is not the
  verified straight chord, so waypoints are added on the legs
  (:mod:`tcover.planner.terrain_frame`) until the flown path is nowhere above the verified one
  nor below the floor, and that path is checked exactly before anything is written; its length
  and flight time are the flown path's.  The guarantee assumes the autopilot's terrain is this
  DEM (ArduPilot follows its own terrain data: SRTM tiles from the ground station, or a
  rangefinder); PX4 refuses the frame.
- ``amsl`` (frame 0, ``MAV_FRAME_GLOBAL``): the DEM's heights, read by MAVLink as above mean
  sea level -- only where the DEM's vertical datum is known (:mod:`tcover.formats.geo`).

Each mission's home (the ``.plan``'s ``plannedHomePosition``, the WPL's row 0, GeoJSON's
``home_ground_m``) carries the DEM's height of that ground, for display.  A plan without sorties
(the paper's problem) has one mission per flying UAV, ``uav<k>.<ext>`` (k from 1); a fleet plan
(docs/design.md §14) one per sortie, ``uav<k>-s<j>.<ext>`` (sortie j of UAV k, both from 1), since
each sortie is one battery and one upload.

Every mission takes off vertically at its first flight vertex (a fleet's launch site for a
UAV's first sortie), flies through every vertex of the hidden flight polyline (the corridor is
hidden from the ground up to its ceiling, so the vertical climb and descent are hidden too),
holds there for the fleet's ``speed.capture`` seconds (the waypoint's hold time, param 1: the
hover the flight time counts) and triggers the camera once at each viewpoint
(``MAV_CMD_IMAGE_START_CAPTURE``), and lands at its
last vertex (``MAV_CMD_NAV_LAND``).  With the fleet's ``return`` that last vertex is where it
took off: the return leg is flown as waypoints along the hidden path, never as
``MAV_CMD_NAV_RETURN_TO_LAUNCH``, whose straight line home at the autopilot's return altitude
would leave the hidden corridor.  A fleet mission sets its cruise speed right after the
take-off (``MAV_CMD_DO_CHANGE_SPEED``, ground speed, the fleet's ``speed.cruise``: the speed its
flight time assumes); climb and descent rates are the autopilot's own parameters.

- ``plan``: QGroundControl's JSON plan (``fileType: Plan``, version 1); NaN parameters are
  written as ``null``, as QGroundControl does; the no-fly area (:mod:`tcover.planner.nofly`) as the
  ``geoFence``'s exclusion polygons.
- ``waypoints``: ``QGC WPL 110`` text (tab-separated; row 0 the home position), which
  QGroundControl, Mission Planner and pymavlink read; unused parameters are 0.
- ``geojson``: RFC 7946, one ``LineString`` (lon, lat, altitude) and one ``Point`` per viewpoint,
  the reference in their properties.
- ``kml``: a ``LineString`` and viewpoint placemarks, ``altitudeMode`` ``absolute`` for
  ``amsl``, else ``relativeToGround`` with the model's height above the ground (KML has no
  "above the launch point").

Beside the missions, ``no-fly.geojson`` (and for KML ``no-fly.kml``) holds the same no-fly
polygons as the ``.plan``'s fence: every exposed node inside, no point of these missions'
flights (:mod:`tcover.planner.nofly`).

Autopilots store few items (:data:`ITEM_LIMITS`, :func:`item_limit_warnings`) and few geofence
vertices (:data:`tcover.planner.nofly.FENCE_LIMITS`); ``tcover export`` warns about the first
and fits or refuses the second.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np
from pyproj import Geod

from tcover.errors import InputError
from tcover.formats.files import write_bytes_atomic, write_text_atomic
from tcover.formats.geo import Georeference
from tcover.formats.solution import Solution, viewpoint_vertices
from tcover.model.camera import time_of_photos
from tcover.model.terrain import Terrain
from tcover.planner.terrain_frame import Followed, check_followed, follow_flight, followed_cost

#: The formats, each also its files' extension (``kmz``: DJI WPML, :mod:`tcover.planner.wpml`,
#: whose archives the caller renders).
FORMATS = ("plan", "waypoints", "geojson", "kml", "kmz")

MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_DELAY = 93
MAV_CMD_CONDITION_YAW = 115
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_MOUNT_CONTROL = 205
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW = 1000
SPEED_TYPE_GROUNDSPEED = 1
MAV_CMD_IMAGE_START_CAPTURE = 2000
#: GIMBAL_MANAGER_FLAGS_YAW_LOCK: the yaw angle is absolute to north (earth frame).
GIMBAL_MANAGER_FLAGS_YAW_LOCK = 16
#: MAV_MOUNT_MODE_MAVLINK_TARGETING: the mount points where DO_MOUNT_CONTROL says.
MAV_MOUNT_MODE_MAVLINK_TARGETING = 2
#: How a photo's orientation is commanded (``--gimbal``): MAVLink's gimbal manager (PX4,
#: ArduPilot 4.3 and later), or for older ArduPilot the aircraft's heading (CONDITION_YAW)
#: and the mount's pitch (DO_MOUNT_CONTROL).
GIMBALS = ("manager", "mount")
MAV_TYPE_QUADROTOR = 2
FIRMWARE = {"px4": 12, "ardupilot": 3, "generic": 0}

#: The altitude references (``--altitude``) and their MAVLink frames.
ALTITUDES = {"relative": MAV_FRAME_GLOBAL_RELATIVE_ALT, "terrain": MAV_FRAME_GLOBAL_TERRAIN_ALT,
             "amsl": MAV_FRAME_GLOBAL}
#: KML's altitude mode per reference (KML cannot say "above the launch point").
KML_MODES = {"relative": "relativeToGround", "terrain": "relativeToGround", "amsl": "absolute"}
#: The name of the no-fly files beside the missions.
NOFLY_NAME = "no-fly"


def altitude_note(altitude: str, datum: str | None) -> str:
    """One sentence: what a mission's altitudes are (written into the map files)."""
    known = f"vertical datum {datum}" if datum else "vertical datum unknown"
    if altitude == "relative":
        return ("altitudes are metres above the mission's take-off point, its home where the "
                "vehicle arms (MAVLink frame 3, MAV_FRAME_GLOBAL_RELATIVE_ALT); home_ground_m is "
                f"the DEM's height there ({known})")
    if altitude == "terrain":
        return ("altitudes are metres above the terrain, the model's height above this DEM "
                "(MAVLink frame 10, MAV_FRAME_GLOBAL_TERRAIN_ALT; the autopilot flies them over "
                f"its own terrain data; DEM {known})")
    return (f"altitudes are metres above mean sea level in the DEM's {known} (MAVLink frame 0, "
            "MAV_FRAME_GLOBAL)")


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
    home: tuple[float, float, float]  # lat, lon, the DEM's ground height there
    items: tuple[MissionItem, ...]
    path: np.ndarray  # (n, 3) lon, lat, altitude (in the reference) of the flight vertices
    viewpoints: np.ndarray  # (k, 3) lon, lat, altitude (in the reference)
    length_m: float
    sortie: int | None = None
    flight_time_s: float | None = None
    cruise_speed: float | None = None
    altitude: str = "relative"  # the reference, a key of ALTITUDES
    datum: str | None = None  # the DEM's vertical datum, when known
    photos: tuple[np.ndarray, ...] | None = None  # per viewpoint (k, 2) true heading, pitch
    shots: tuple[int, ...] = ()  # the path vertex of each viewpoint
    hold_s: float = 0.0  # seconds hovering at each viewpoint (the fleet's speed.capture)
    photo_time_s: float = 0.0  # seconds each photo holds the vehicle (sensor.camera)
    path_agl: np.ndarray | None = None  # (n,) height above the DEM of each flight vertex
    viewpoints_agl: np.ndarray | None = None  # (k,)
    part: int | None = None  # a DJI mission split in parts (tcover.planner.wpml): this one's
    vertices: range | None = None  # the path vertices a part flies (None: all)
    verified: np.ndarray | None = None  # terrain frame: the verified flight (m, 3), metres
    followed: Followed | None = None  # terrain frame: its waypoints (the frame's module)

    @property
    def frame(self) -> int:
        """The MAVLink frame of the mission's positions."""
        return ALTITUDES[self.altitude]

    @property
    def name(self) -> str:
        """``uav<k>`` or ``uav<k>-s<j>``: the file's name without its extension."""
        return (f"uav{self.uav}" + ("" if self.sortie is None else f"-s{self.sortie}")
                + ("" if self.part is None else f"-p{self.part}"))

    @property
    def title(self) -> str:
        """``UAV k`` or ``UAV k sortie j``, for map files."""
        return f"UAV {self.uav}" + ("" if self.sortie is None else f" sortie {self.sortie}")


def item_count(vertices: int, viewpoints: int, change_speed: bool,
               photo_items: int | None = None) -> int:
    """Mission items (the home position not counted) of a flight with ``vertices`` vertices and
    ``viewpoints`` camera triggers: take-off, the speed item of a fleet mission, a waypoint per
    vertex, a trigger per viewpoint (with a camera: ``photo_items``, its photos' items instead,
    :func:`photo_items`), landing."""
    return 2 + int(change_speed) + vertices + (viewpoints if photo_items is None else photo_items)


def items_per_photo(gimbal: str) -> int:
    """Items :func:`photo_items` writes per photo with ``gimbal``."""
    return 4 if gimbal == "mount" else 3


def _lonlatalt(points: np.ndarray, georef: Georeference) -> np.ndarray:
    if len(points) == 0:
        return np.zeros((0, 3))
    lon, lat = georef.to_lonlat(points[:, 0], points[:, 1])
    return np.column_stack([np.atleast_1d(lon), np.atleast_1d(lat), points[:, 2]])


def _flights(solution: Solution):
    """``(uav, sortie or None, flight, viewpoints, length, flight time or None, photos or
    None)`` of every mission: a plan's sorties when it states them, else each UAV that visits a
    viewpoint."""
    for u, plan in enumerate(solution.uavs):
        if plan.sorties is not None:
            for k, sortie in enumerate(plan.sorties):
                photos = None if plan.photos is None else plan.sortie_photos(k)
                yield (u, k, sortie.flight, sortie.viewpoints, sortie.length,
                       sortie.flight_time_s, photos)
        elif len(plan.viewpoints):
            flight = plan.flight if len(plan.flight) else plan.viewpoints[:1]
            yield u, None, flight, plan.viewpoints, plan.length, None, plan.photos


def true_headings(georef: Georeference, points: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Degrees clockwise from true north, in ``[-180, 180)``, of yaws measured from the
    frame's +y axis at ``points`` ``(n, 2)`` metres (one yaw per point): the frame's grid north
    differs from true north by the meridian convergence there (a degree or two in UTM)."""
    if len(points) == 0:
        return np.zeros(0)
    lon0, lat0 = georef.to_lonlat(points[:, 0], points[:, 1])
    lon1, lat1 = georef.to_lonlat(points[:, 0], points[:, 1] + 10.0)
    grid_north = Geod(ellps="WGS84").inv(np.atleast_1d(lon0), np.atleast_1d(lat0),
                                         np.atleast_1d(lon1), np.atleast_1d(lat1))[0]
    return (np.asarray(yaw) + np.asarray(grid_north) + 180.0) % 360.0 - 180.0


def _true_photos(georef: Georeference, viewpoints: np.ndarray, photos) -> tuple:
    """Each viewpoint's photos ``(k, 2)`` with their yaws turned to true headings there."""
    north = true_headings(georef, viewpoints[:, :2], np.zeros(len(viewpoints)))
    return tuple(np.column_stack([(p[:, 0] + north[i] + 180.0) % 360.0 - 180.0, p[:, 1]])
                 for i, p in enumerate(photos))


def photo_items(photos: np.ndarray, photo_time: float, gimbal: str) -> list[MissionItem]:
    """The items of one viewpoint's photos ``(k, 2)`` (true heading, pitch; degrees): per
    photo, the orientation (``gimbal``: :data:`GIMBALS`), a ``NAV_DELAY`` of ``photo_time``
    seconds (the hover the flight time counts; a NAV item, so that PX4 and ArduPilot both
    finish turning before the capture that follows it), and ``IMAGE_START_CAPTURE``."""
    nan = float("nan")
    items = []
    for heading, pitch in np.asarray(photos).reshape(-1, 2).tolist():
        if gimbal == "manager":
            items.append(MissionItem(MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, MAV_FRAME_MISSION,
                                     (pitch, heading, nan, nan,
                                      float(GIMBAL_MANAGER_FLAGS_YAW_LOCK), 0.0, 0.0)))
        else:
            items.append(MissionItem(MAV_CMD_CONDITION_YAW, MAV_FRAME_MISSION,
                                     (heading % 360.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
            items.append(MissionItem(MAV_CMD_DO_MOUNT_CONTROL, MAV_FRAME_MISSION,
                                     (pitch, 0.0, 0.0, 0.0, 0.0, 0.0,
                                      float(MAV_MOUNT_MODE_MAVLINK_TARGETING))))
        items.append(MissionItem(MAV_CMD_NAV_DELAY, MAV_FRAME_MISSION,
                                 (float(photo_time), -1.0, -1.0, -1.0, 0.0, 0.0, 0.0)))
        items.append(MissionItem(MAV_CMD_IMAGE_START_CAPTURE, MAV_FRAME_MISSION,
                                 (0.0, 0.0, 1.0, 0.0, nan, nan, nan)))
    return items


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
                   fleet_cruise: float | None = None, altitude: str = "relative",
                   datum: str | None = None, speed=None, camera=None,
                   gimbal: str = "manager") -> list[Mission]:
    """The missions of a solution: one per sortie of a fleet plan, else one per UAV that flies
    (a UAV with no viewpoints gets none).  ``fleet_cruise`` (m/s, the fleet's
    ``speed.cruise``) adds a ``DO_CHANGE_SPEED`` item after the take-off; the fleet's
    ``speed`` (a :class:`~tcover.formats.fleet.Speeds`) gives each viewpoint's waypoint its
    ``capture`` seconds of hold.  With a ``camera`` (the instance's ``sensor.camera``) each
    viewpoint's recorded photos become :func:`photo_items` (``gimbal``), their yaws turned to
    true headings (:func:`true_headings`).  ``altitude`` is the
    reference (module docstring; the caller checks that ``amsl`` has a ``datum``).  For
    ``terrain`` the waypoints are :func:`tcover.planner.terrain_frame.follow_flight`'s, and
    length and flight time (with the fleet's ``speed``, a
    :class:`~tcover.formats.fleet.Speeds`) the flown path's; :func:`check_terrain_missions`
    checks them."""
    if altitude not in ALTITUDES:
        raise InputError("altitude", f"must be one of {', '.join(ALTITUDES)}, not {altitude!r}")
    frame = ALTITUDES[altitude]
    nan = float("nan")
    missions = []
    if gimbal not in GIMBALS:
        raise InputError("gimbal", f"must be one of {', '.join(GIMBALS)}, not {gimbal!r}")
    for u, k, flight, viewpoints, length, seconds, photos in _flights(solution):
        name = f"UAV {u + 1}" + ("" if k is None else f" sortie {k + 1}")
        if not len(flight):
            raise InputError("solution", f"{name}: the flight is empty")
        shots = viewpoint_vertices(flight, viewpoints)
        if None in shots:
            raise InputError("solution", f"{name}: a viewpoint is not a vertex of its flight")
        verified = followed = None
        if altitude == "terrain":
            verified, followed = flight, follow_flight(terrain, flight)
            shots = [int(followed.vertex[v]) for v in shots]
            flight = followed.points
            length, flown_s = followed_cost(terrain, verified, followed, speed)
            if seconds is not None and speed is not None:
                seconds = (float(followed.agl[0]) / speed.climb + flown_s
                           + float(followed.agl[-1]) / speed.descent
                           + len(viewpoints) * speed.capture)
                seconds += time_of_photos(camera, photos or ())
        ground = terrain.height_at(flight[:, 0], flight[:, 1])
        home_ground = float(ground[0])
        path_agl = flight[:, 2] - ground if followed is None else followed.agl
        views_agl = viewpoints[:, 2] - terrain.height_at(viewpoints[:, 0], viewpoints[:, 1]) \
            if len(viewpoints) else np.zeros(0)
        # altitude of a point in the reference: absolute, above home, or above the ground
        shift = {"amsl": np.zeros(len(flight)), "relative": np.full(len(flight), home_ground),
                 "terrain": ground}[altitude]
        alt_path = flight.copy()
        alt_path[:, 2] = flight[:, 2] - shift if followed is None else followed.agl
        alt_views = viewpoints.copy()
        if len(viewpoints):
            alt_views[:, 2] = {"amsl": viewpoints[:, 2],
                               "relative": viewpoints[:, 2] - home_ground,
                               "terrain": views_agl}[altitude]
        path = _lonlatalt(alt_path, georef)
        views = _lonlatalt(alt_views, georef)
        first, last = path[0], path[-1]
        land_alt = float(ground[-1] - shift[-1]) if altitude != "terrain" else 0.0
        items = [MissionItem(MAV_CMD_NAV_TAKEOFF, frame,
                             (0.0, 0.0, 0.0, nan, first[1], first[0], first[2]))]
        if fleet_cruise is not None:
            items.append(MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION,
                                     (float(SPEED_TYPE_GROUNDSPEED), float(fleet_cruise), -1.0,
                                      0.0, 0.0, 0.0, 0.0)))
        capture = 0.0 if speed is None else float(speed.capture)
        photo_time = 0.0 if camera is None else float(camera.photo_time)
        if camera is not None and photos is None:
            raise InputError("solution", f"{name}: the instance's camera sees only in photos, "
                             "and the plan records none")
        if camera is not None:
            photos = _true_photos(georef, viewpoints, photos)
        for v, (lon, lat, alt) in enumerate(path):
            # param 1, hold: the capture seconds the flight time counts hovering there
            items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, frame,
                                     (capture * shots.count(v), 0.0, 0.0, nan, lat, lon, alt)))
            for i in (i for i, at in enumerate(shots) if at == v):
                items += (photo_items(photos[i], photo_time, gimbal) if camera is not None else
                          [MissionItem(MAV_CMD_IMAGE_START_CAPTURE, MAV_FRAME_MISSION,
                                       (0.0, 0.0, 1.0, 0.0, nan, nan, nan))])
        items.append(MissionItem(MAV_CMD_NAV_LAND, frame,
                                 (0.0, 0.0, 0.0, nan, last[1], last[0], land_alt)))
        missions.append(Mission(uav=u + 1, home=(first[1], first[0], home_ground),
                                items=tuple(items), path=path, viewpoints=views,
                                length_m=length, sortie=None if k is None else k + 1,
                                flight_time_s=seconds, cruise_speed=fleet_cruise,
                                altitude=altitude, datum=datum,
                                photos=photos if camera is not None else None,
                                shots=tuple(int(v) for v in shots), hold_s=capture,
                                photo_time_s=photo_time, path_agl=path_agl,
                                viewpoints_agl=views_agl, verified=verified,
                                followed=followed))
    return missions


def check_terrain_missions(problem, missions: list[Mission]) -> None:
    """Refuse terrain-frame missions whose flown path is not what was verified: above the
    verified chord, below the floor, not hidden by the exact segment test
    (:func:`tcover.planner.terrain_frame.check_followed`), or, for a fleet, beyond the
    sortie's ``endurance`` or ``max_length`` (the flown path is longer than the chords).

    Raises
    ------
    InputError
        Naming ``--altitude`` and the first mission that fails.
    """
    fleet = problem.rules
    for mission in missions:
        if mission.followed is None:
            continue
        found = check_followed(problem, mission.verified, mission.followed)
        if not found.ok:
            raise InputError("altitude", f"terrain: {mission.name}'s terrain-following path "
                             f"does not check ({found.above_chord} legs above the verified "
                             f"flight, {found.low} waypoints outside the corridor, "
                             f"{found.exposed} of {found.pieces} pieces not proven hidden); "
                             "fly --altitude relative")
        if not problem.missions or mission.sortie is None:
            continue
        if fleet.flight_limit is not None and mission.flight_time_s > fleet.flight_limit:
            less = f" less fleet.reserve {fleet.reserve:g} s" if fleet.reserve else ""
            raise InputError("altitude", f"terrain: {mission.name} flown terrain-following "
                             f"takes {mission.flight_time_s:,.0f} s, more than fleet.endurance "
                             f"{fleet.endurance:g} s{less}; fly --altitude relative")
        if fleet.max_length is not None and mission.length_m > fleet.max_length:
            raise InputError("altitude", f"terrain: {mission.name} flown terrain-following "
                             f"is {mission.length_m:,.0f} m long, more than fleet.max_length "
                             f"{fleet.max_length:g} m; fly --altitude relative")


#: Mission items (the home position not counted) an autopilot stores, per ``--firmware``.
#: PX4: ``CONFIG_NUM_MISSION_ITMES_SUPPORTED``, default 500 (src/modules/dataman/Kconfig: "This
#: limit always applies if mission items are stored on the SD card or in RAM"; PX4 keeps home
#: outside the mission).  ArduPilot: 718 commands in Copter's mission storage on a Pixhawk
#: (libraries/StorageManager/StorageManager.cpp: "On Pixhawk this gives 718 waypoints", as
#: AP_Mission stores ``(bytes - 4) / 15`` commands), command 0 being home; boards with more
#: storage, or a mission on the SD card (``BRD_SD_MISSION``), hold more.
ITEM_LIMITS = {"px4": 500, "ardupilot": 717}


def item_limit_warnings(missions: list[Mission], firmware: str | None) -> list[str]:
    """One line per mission with more items than its autopilot stores (:data:`ITEM_LIMITS`):
    ``firmware``'s, or for ``None`` and ``generic`` the smallest of them (the mission may go to
    either), naming the mission and its count."""
    if firmware in ITEM_LIMITS:
        limit, who = ITEM_LIMITS[firmware], {"px4": "PX4", "ardupilot": "ArduPilot"}[firmware]
        holds = f"{who} stores {limit:,}"
    else:
        limit = min(ITEM_LIMITS.values())
        holds = (f"PX4 stores {ITEM_LIMITS['px4']:,}, ArduPilot (Copter on a Pixhawk) "
                 f"{ITEM_LIMITS['ardupilot']:,}")
    return [f"{m.name} has {len(m.items):,} mission items; {holds} (--simplify replaces runs of "
            "vertices by hidden chords, --max-items N refuses or simplifies to fit)"
            for m in missions if len(m.items) > limit]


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
    raise InputError("max_items", f"{first.name} has {len(first.items):,} items, more than "
                     f"{max_items:,}{more}; {hint}")


def _json_number(value: float):
    return None if np.isnan(value) else float(value)


def fence_polygons(nofly, georef: Georeference) -> list[np.ndarray]:
    """The no-fly polygons (:class:`tcover.planner.nofly.NoFly`, frame metres) as ``(n, 2)``
    longitude/latitude rings, counter-clockwise, not closed."""
    out = []
    for ring in nofly.polygons:
        lon, lat = georef.to_lonlat(ring[:, 0], ring[:, 1])
        out.append(np.column_stack([np.atleast_1d(lon), np.atleast_1d(lat)]))
    return out


def format_plan(mission: Mission, *, firmware: str = "px4", cruise_speed: float = 15.0,
                hover_speed: float = 5.0, fence: list[np.ndarray] | None = None) -> str:
    """QGroundControl ``.plan`` JSON of one mission (a fleet mission's own cruise speed
    replaces ``cruise_speed``); ``fence`` (longitude/latitude rings) become the geofence's
    exclusion polygons."""
    if mission.cruise_speed is not None:
        cruise_speed = mission.cruise_speed
    items = [{"type": "SimpleItem", "autoContinue": True, "command": item.command,
              "doJumpId": k + 1, "frame": item.frame,
              "params": [_json_number(p) for p in item.params]}
             for k, item in enumerate(mission.items)]
    polygons = [{"inclusion": False, "polygon": [[float(lat), float(lon)] for lon, lat in ring],
                 "version": 1} for ring in (fence or [])]
    plan = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"version": 2, "firmwareType": FIRMWARE[firmware],
                        "vehicleType": MAV_TYPE_QUADROTOR, "cruiseSpeed": float(cruise_speed),
                        "hoverSpeed": float(hover_speed), "plannedHomePosition": list(mission.home),
                        "items": items},
            "geoFence": {"version": 2, "circles": [], "polygons": polygons},
            "rallyPoints": {"version": 2, "points": []}}
    return json.dumps(plan, indent=1) + "\n"


def format_waypoints(mission: Mission) -> str:
    """``QGC WPL 110`` text of one mission: home in row 0 (frame 0, the DEM's ground height,
    as QGroundControl writes it), then the items in the mission's frame."""
    def row(seq, current, item):
        params = [0.0 if np.isnan(p) else p for p in item.params]
        cells = [seq, current, item.frame, item.command, *(repr(float(p)) for p in params), 1]
        return "\t".join(str(c) for c in cells)

    lat, lon, alt = mission.home
    home = MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, (0, 0, 0, 0, lat, lon, alt))
    lines = ["QGC WPL 110", row(0, 1, home)]
    lines += [row(k + 1, 0, item) for k, item in enumerate(mission.items)]
    return "\n".join(lines) + "\n"


def _altitude_properties(mission: Mission) -> dict:
    return {"altitude": altitude_note(mission.altitude, mission.datum),
            "altitude_reference": mission.altitude, "mavlink_frame": mission.frame,
            "home_ground_m": mission.home[2], "vertical_datum": mission.datum}


def format_geojson(mission: Mission, crs_name: str) -> str:
    """RFC 7946 GeoJSON of one mission: the path and its viewpoints, altitudes in the
    mission's reference (its properties say which)."""
    common = {"uav": mission.uav, **_altitude_properties(mission), "source_crs": crs_name}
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


def _kml_points(mission: Mission, points: np.ndarray, agl: np.ndarray | None) -> np.ndarray:
    """KML coordinates: absolute altitudes for ``amsl``, else heights above the ground."""
    if mission.altitude == "amsl" or agl is None:
        return points
    return np.column_stack([points[:, :2], agl]) if len(points) else points


def format_kml(mission: Mission) -> str:
    """KML of one mission: the path and its viewpoints (``altitudeMode`` per reference)."""
    def coords(points):
        return " ".join(f"{lon!r},{lat!r},{alt!r}" for lon, lat, alt in points.tolist())

    mode = KML_MODES[mission.altitude]
    path = _kml_points(mission, mission.path, mission.path_agl)
    views = _kml_points(mission, mission.viewpoints, mission.viewpoints_agl)
    marks = [f"""  <Placemark><name>{mission.title} path ({mission.length_m:.1f} m)</name>
   <LineString><altitudeMode>{mode}</altitudeMode><coordinates>{coords(path)}</coordinates></LineString>
  </Placemark>"""]
    marks += [f"""  <Placemark><name>{mission.title} viewpoint {k + 1}</name>
   <Point><altitudeMode>{mode}</altitudeMode><coordinates>{coords(v[None])}</coordinates></Point>
  </Placemark>""" for k, v in enumerate(views)]
    shown = ("" if mission.altitude == "amsl" else
             " This KML draws the same flight at its height above the ground (relativeToGround).")
    return ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n <Document>\n"
            f"  <name>tcover {mission.title}</name>\n"
            f"  <description>{escape(altitude_note(mission.altitude, mission.datum) + '.' + shown)}"
            "</description>\n"
            + "\n".join(marks) + "\n </Document>\n</kml>\n")


def format_nofly_geojson(fence: list[np.ndarray], nofly, crs_name: str) -> str:
    """RFC 7946 GeoJSON of the no-fly polygons: one ``Polygon`` feature each (closed,
    counter-clockwise), the same as the ``.plan``'s geofence."""
    features = []
    for k, ring in enumerate(fence):
        closed = np.vstack([ring, ring[:1]])
        features.append({"type": "Feature",
                         "geometry": {"type": "Polygon", "coordinates": [closed.tolist()]},
                         "properties": {"kind": "no-fly", "inclusion": False, "polygon": k + 1,
                                        "vertices": len(ring),
                                        "tolerance_m": nofly.tolerances[k],
                                        "source_crs": crs_name,
                                        "meaning": "holds exposed ground (no altitude "
                                        "between the floor and the ceiling is hidden from every "
                                        "outpost), and simplified may take in hidden ground "
                                        "these missions do not fly over"}})
    return json.dumps({"type": "FeatureCollection", "features": features}, indent=1) + "\n"


def format_nofly_kml(fence: list[np.ndarray]) -> str:
    """KML of the no-fly polygons, clamped to the ground."""
    def coords(ring):
        closed = np.vstack([ring, ring[:1]])
        return " ".join(f"{lon!r},{lat!r}" for lon, lat in closed.tolist())

    marks = [f"""  <Placemark><name>no-fly {k + 1}</name><styleUrl>#nofly</styleUrl>
   <Polygon><altitudeMode>clampToGround</altitudeMode><outerBoundaryIs><LinearRing><coordinates>{coords(r)}</coordinates></LinearRing></outerBoundaryIs></Polygon>
  </Placemark>""" for k, r in enumerate(fence)]
    return ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n <Document>\n"
            "  <name>tcover no-fly area</name>\n"
            "  <description>Exposed ground: outside the hidden corridor.</description>\n"
            "  <Style id=\"nofly\"><LineStyle><color>ff1c1cd0</color><width>2</width></LineStyle>"
            "<PolyStyle><color>551c1cd0</color></PolyStyle></Style>\n"
            + "\n".join(marks) + "\n </Document>\n</kml>\n")


def nofly_paths(fmt: str, folder: str | os.PathLike) -> list[Path]:
    """The no-fly files written beside the missions of format ``fmt``."""
    folder = Path(folder)
    return [folder / f"{NOFLY_NAME}.geojson"] + ([folder / f"{NOFLY_NAME}.kml"]
                                                  if fmt == "kml" else [])


def write_missions(missions: list[Mission], fmt: str, folder: str | os.PathLike, *,
                   crs_name: str = "", overwrite: bool = False, nofly=None,
                   georef: Georeference | None = None, archive=None,
                   **plan_options) -> list[Path]:
    """Write ``<mission name>.<fmt>`` for every mission into ``folder``; returns the paths.
    With ``nofly`` (:class:`tcover.planner.nofly.NoFly`, and the ``georef`` to place it), the
    ``.plan``'s geofence holds its polygons and :func:`nofly_paths` are written too (not
    among the returned paths).  ``kmz`` files are ``archive(mission)``'s bytes.  Nothing is
    written when one of the files exists (unless ``overwrite``)."""
    if fmt not in FORMATS:
        raise InputError("format", f"must be one of {', '.join(FORMATS)}, not {fmt!r}")
    if fmt == "kmz" and archive is None:
        raise InputError("format", "kmz needs the archive of each mission "
                         "(tcover.planner.wpml.kmz_bytes)")
    if not missions:
        raise InputError("solution", "no UAV visits a viewpoint; there is nothing to export")
    folder = Path(folder)
    paths = [folder / f"{m.name}.{fmt}" for m in missions]
    extra = nofly_paths(fmt, folder) if nofly is not None else []
    if not overwrite:
        for path in paths + extra:
            if path.exists():
                raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    fence = fence_polygons(nofly, georef) if nofly is not None else None
    folder.mkdir(parents=True, exist_ok=True)
    for mission, path in zip(missions, paths, strict=True):
        if fmt == "kmz":
            write_bytes_atomic(path, archive(mission), overwrite=True)
            continue
        text = {"plan": lambda m: format_plan(m, fence=fence, **plan_options),
                "waypoints": format_waypoints,
                "geojson": lambda m: format_geojson(m, crs_name),
                "kml": format_kml}[fmt](mission)
        write_text_atomic(path, text, overwrite=True)
    if fence is not None:
        write_text_atomic(extra[0], format_nofly_geojson(fence, nofly, crs_name), overwrite=True)
        if fmt == "kml":
            write_text_atomic(extra[1], format_nofly_kml(fence), overwrite=True)
    return paths
