"""DJI WPML missions (``tcover export --format kmz``): one KMZ per mission for DJI Pilot 2 and
FlightHub 2.

A KMZ is a ZIP holding ``wpmz/template.kml`` (the waypoint template, what Pilot 2 edits) and
``wpmz/waylines.wpml`` (what the aircraft executes), in the ``wpml`` namespace
``http://www.dji.com/wpmz/1.0.2`` (DJI Cloud API, "DJI WPML": overview, template.kml,
waylines.wpml and common elements).  Decisions:

* **Heights** are ``relativeToStartPoint`` (the take-off point, where the aircraft is powered
  on: the mission's home, as for MAVLink's relative frame).  WPML's other references are the
  WGS 84 ellipsoid, which needs a geoid model the DEM does not carry, and real-time surface
  following on the aircraft's own sensor, which is not the verified flight; both are refused
  before anything is written.
* ``template.kml`` states each waypoint's ``height`` (relative to the start point, what
  ``heightMode`` reads) and repeats it as the ``ellipsoidHeight`` WPML requires beside it: the
  DEM gives no ellipsoidal height, and Pilot 2 flies ``height`` in this mode.
* **Every flight vertex is a waypoint** flown in a straight line with a stop
  (``toPointAndStopWithDiscontinuityCurvature``), so the aircraft flies the verified chords
  and no curve cuts a corner; the heading follows the wayline except where a photo turns it.
* **Take-off** climbs vertically to ``takeOffSecurityHeight`` above the launch point (at most
  the first waypoint's height, so it never climbs above the hidden corridor there), then flies
  ``pointToPoint`` to the first waypoint, straight above it.  **The end** lands at the last
  waypoint (``autoLand``: with ``return`` the launch point), never ``goHome``, whose straight
  line home at the return height leaves the corridor; on a lost link the aircraft hovers
  (``executeLostAction`` / ``hover``) rather than flying home the same way.
* **At each viewpoint** an action group (``reachPoint``, in sequence): a ``hover`` of the
  fleet's ``speed.capture`` seconds, then per photo ``rotateYaw`` to its true heading,
  ``gimbalRotate`` to its pitch, a ``hover`` of the camera's ``photo_time`` and ``takePhoto``;
  without a camera one ``takePhoto``.
* **Limits.** WPML numbers waypoints, action groups and actions from 0 to 65535
  (:data:`MAX_WAYPOINTS`); DJI's Mobile SDK needs at least two waypoints.  A mission with more
  waypoints is split (:func:`split_missions`) into parts that each end where the next begins
  (``uav1-s1-p1.kmz``, ...;
  all but the last end hovering, ``noAction``, and the next part flies ``pointToPoint`` from
  there).  DJI documents no other count limit.
"""

from __future__ import annotations

import dataclasses
import io
import zipfile
from dataclasses import dataclass

import numpy as np

from tcover.errors import InputError
from tcover.planner.export import Mission

WPML_NAMESPACE = "http://www.dji.com/wpmz/1.0.2"
KML_NAMESPACE = "http://www.opengis.net/kml/2.2"
#: Waypoints, action groups and actions are numbered 0 to 65535 in WPML.
MAX_WAYPOINTS = 65536
#: takeOffSecurityHeight's documented range, metres.
TAKEOFF_HEIGHT_RANGE = (1.2, 1500.0)
#: m/s a mission without a fleet flies at (``--cruise-speed``'s default, as for a ``.plan``).
DEFAULT_SPEED = 15.0
#: The files inside a KMZ.
TEMPLATE_NAME, WAYLINES_NAME = "wpmz/template.kml", "wpmz/waylines.wpml"


@dataclass(frozen=True)
class Drone:
    """The aircraft and camera a KMZ declares (``droneInfo`` and ``payloadInfo``)."""

    name: str
    drone: int
    sub: int
    payload: int


#: The aircraft ``--drone`` names, with their WPML enumeration values (common elements).
DRONES = {d.name: d for d in (
    Drone("m3e", 77, 0, 66), Drone("m3t", 77, 1, 67), Drone("m3m", 77, 2, 68),
    Drone("m30", 67, 0, 52), Drone("m30t", 67, 1, 53),
    Drone("m3d", 91, 0, 80), Drone("m3td", 91, 1, 81))}


def split_missions(missions: list[Mission], max_waypoints: int = MAX_WAYPOINTS) -> list[Mission]:
    """The missions as KMZ files fly them: each whole (``vertices`` all of its path), or split
    into parts of at most ``max_waypoints`` waypoints sharing their end vertices (``part``
    from 1; module docstring).

    Raises
    ------
    InputError
        For a path of one vertex (WPML needs two waypoints).
    """
    if max_waypoints < 2:
        raise InputError("max_waypoints", f"must be at least 2, got {max_waypoints}")
    out = []
    for mission in missions:
        n = len(mission.path)
        if n < 2:
            raise InputError("solution", f"{mission.name}: a DJI mission needs at least two "
                             "waypoints, and this flight has one vertex")
        if n <= max_waypoints:
            out.append(dataclasses.replace(mission, vertices=range(n)))
            continue
        start, part = 0, 1
        while start < n - 1:
            stop = min(start + max_waypoints, n)
            out.append(dataclasses.replace(mission, part=part, vertices=range(start, stop)))
            start, part = stop - 1, part + 1
    return out


def _number(value: float) -> str:
    return repr(float(value))


def _mission_config(mission: Mission, drone: Drone, speed: float, first: bool,
                    last: bool) -> str:
    takeoff = float(np.clip(mission.path[0, 2], *TAKEOFF_HEIGHT_RANGE)) if first else \
        TAKEOFF_HEIGHT_RANGE[0]
    home = max(float(mission.path[:, 2].max()), TAKEOFF_HEIGHT_RANGE[0])
    return f"""  <wpml:missionConfig>
   <wpml:flyToWaylineMode>pointToPoint</wpml:flyToWaylineMode>
   <wpml:finishAction>{"autoLand" if last else "noAction"}</wpml:finishAction>
   <wpml:exitOnRCLost>executeLostAction</wpml:exitOnRCLost>
   <wpml:executeRCLostAction>hover</wpml:executeRCLostAction>
   <wpml:takeOffSecurityHeight>{_number(takeoff)}</wpml:takeOffSecurityHeight>
   <wpml:globalTransitionalSpeed>{_number(min(speed, 15.0))}</wpml:globalTransitionalSpeed>
   <wpml:globalRTHHeight>{_number(home)}</wpml:globalRTHHeight>
   <wpml:droneInfo>
    <wpml:droneEnumValue>{drone.drone}</wpml:droneEnumValue>
    <wpml:droneSubEnumValue>{drone.sub}</wpml:droneSubEnumValue>
   </wpml:droneInfo>
   <wpml:payloadInfo>
    <wpml:payloadEnumValue>{drone.payload}</wpml:payloadEnumValue>
    <wpml:payloadPositionIndex>0</wpml:payloadPositionIndex>
   </wpml:payloadInfo>
  </wpml:missionConfig>
"""


def _action(action_id: int, func: str, params: dict) -> str:
    body = "".join(f"<wpml:{k}>{v}</wpml:{k}>" for k, v in params.items())
    return (f"     <wpml:action><wpml:actionId>{action_id}</wpml:actionId>"
            f"<wpml:actionActuatorFunc>{func}</wpml:actionActuatorFunc>"
            f"<wpml:actionActuatorFuncParam>{body}</wpml:actionActuatorFuncParam></wpml:action>\n")


def viewpoint_actions(mission: Mission, viewpoint: int) -> list[tuple[str, dict]]:
    """The actions ``(function, parameters)`` at one viewpoint of a mission, in order (module
    docstring)."""
    actions: list[tuple[str, dict]] = []
    if mission.hold_s > 0:
        actions.append(("hover", {"hoverTime": _number(mission.hold_s)}))
    photo = {"payloadPositionIndex": 0, "fileSuffix": f"{mission.name}-v{viewpoint + 1}",
             "useGlobalPayloadLensIndex": 0}
    if mission.photos is None:
        return actions + [("takePhoto", photo)]
    for heading, pitch in mission.photos[viewpoint].tolist():
        actions.append(("rotateYaw", {"aircraftHeading": _number(heading),
                                      "aircraftPathMode": "clockwise"}))
        actions.append(("gimbalRotate", {
            "payloadPositionIndex": 0, "gimbalHeadingYawBase": "north",
            "gimbalRotateMode": "absoluteAngle", "gimbalPitchRotateEnable": 1,
            "gimbalPitchRotateAngle": _number(pitch), "gimbalRollRotateEnable": 0,
            "gimbalRollRotateAngle": 0, "gimbalYawRotateEnable": 0, "gimbalYawRotateAngle": 0,
            "gimbalRotateTimeEnable": 0, "gimbalRotateTime": 0}))
        if mission.photo_time_s > 0:
            actions.append(("hover", {"hoverTime": _number(mission.photo_time_s)}))
        actions.append(("takePhoto", photo))
    return actions


def _placemarks(mission: Mission, part: range, speed: float, template: bool) -> str:
    out = []
    for index, v in enumerate(part):
        lon, lat, alt = mission.path[v].tolist()
        height = (f"   <wpml:useGlobalHeight>0</wpml:useGlobalHeight>\n"
                  f"   <wpml:ellipsoidHeight>{_number(alt)}</wpml:ellipsoidHeight>\n"
                  f"   <wpml:height>{_number(alt)}</wpml:height>\n"
                  "   <wpml:useGlobalSpeed>1</wpml:useGlobalSpeed>\n"
                  "   <wpml:useGlobalHeadingParam>1</wpml:useGlobalHeadingParam>\n"
                  "   <wpml:useGlobalTurnParam>1</wpml:useGlobalTurnParam>\n") if template else (
            f"   <wpml:executeHeight>{_number(alt)}</wpml:executeHeight>\n"
            f"   <wpml:waypointSpeed>{_number(speed)}</wpml:waypointSpeed>\n"
            "   <wpml:waypointHeadingParam><wpml:waypointHeadingMode>followWayline"
            "</wpml:waypointHeadingMode><wpml:waypointHeadingPathMode>followBadArc"
            "</wpml:waypointHeadingPathMode></wpml:waypointHeadingParam>\n"
            "   <wpml:waypointTurnParam><wpml:waypointTurnMode>"
            "toPointAndStopWithDiscontinuityCurvature</wpml:waypointTurnMode>"
            "<wpml:waypointTurnDampingDist>0</wpml:waypointTurnDampingDist>"
            "</wpml:waypointTurnParam>\n")
        groups = ""
        # a viewpoint at a part's shared end vertex is shot in the part that reaches it first
        views = [i for i, at in enumerate(mission.shots) if at == v
                 and not (v == part.start and part.start > 0)]
        for i in views:
            actions = "".join(_action(a, func, params) for a, (func, params)
                              in enumerate(viewpoint_actions(mission, i)))
            if not actions:  # no hover and no photo there (the plan's other photos hold it)
                continue
            groups += (f"   <wpml:actionGroup>\n    <wpml:actionGroupId>{i}"
                       f"</wpml:actionGroupId>\n"
                       f"    <wpml:actionGroupStartIndex>{index}</wpml:actionGroupStartIndex>\n"
                       f"    <wpml:actionGroupEndIndex>{index}</wpml:actionGroupEndIndex>\n"
                       "    <wpml:actionGroupMode>sequence</wpml:actionGroupMode>\n"
                       "    <wpml:actionTrigger><wpml:actionTriggerType>reachPoint"
                       "</wpml:actionTriggerType></wpml:actionTrigger>\n"
                       f"{actions}   </wpml:actionGroup>\n")
        out.append(f"  <Placemark>\n   <Point><coordinates>{_number(lon)},{_number(lat)}"
                   f"</coordinates></Point>\n   <wpml:index>{index}</wpml:index>\n"
                   f"{height}{groups}  </Placemark>\n")
    return "".join(out)


def _document(body: str) -> str:
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="{KML_NAMESPACE}" '
            f'xmlns:wpml="{WPML_NAMESPACE}">\n <Document>\n{body} </Document>\n</kml>\n')


def _ends(mission: Mission) -> tuple[range, bool, bool]:
    """The vertices a (part of a) mission flies, and whether it takes off and lands."""
    part = mission.vertices if mission.vertices is not None else range(len(mission.path))
    return part, part.start == 0, part.stop == len(mission.path)


def format_template(mission: Mission, drone: Drone, speed: float) -> str:
    """``template.kml`` of a mission (or one part of it) flown at ``speed`` (m/s): the waypoint
    template, heights relative to the start point, every waypoint's height and actions its
    own."""
    part, first, last = _ends(mission)
    folder = f"""  <Folder>
   <wpml:templateType>waypoint</wpml:templateType>
   <wpml:templateId>0</wpml:templateId>
   <wpml:waylineCoordinateSysParam>
    <wpml:coordinateMode>WGS84</wpml:coordinateMode>
    <wpml:heightMode>relativeToStartPoint</wpml:heightMode>
   </wpml:waylineCoordinateSysParam>
   <wpml:autoFlightSpeed>{_number(speed)}</wpml:autoFlightSpeed>
   <wpml:globalHeight>{_number(mission.path[part.start, 2])}</wpml:globalHeight>
   <wpml:gimbalPitchMode>manual</wpml:gimbalPitchMode>
   <wpml:globalWaypointHeadingParam><wpml:waypointHeadingMode>followWayline</wpml:waypointHeadingMode><wpml:waypointHeadingPathMode>followBadArc</wpml:waypointHeadingPathMode></wpml:globalWaypointHeadingParam>
   <wpml:globalWaypointTurnMode>toPointAndStopWithDiscontinuityCurvature</wpml:globalWaypointTurnMode>
{_placemarks(mission, part, speed, True)}  </Folder>
"""
    return _document("  <wpml:author>tcover</wpml:author>\n"
                     + _mission_config(mission, drone, speed, first, last) + folder)


def format_waylines(mission: Mission, drone: Drone, speed: float) -> str:
    """``waylines.wpml`` of a mission (or one part of it) flown at ``speed`` (m/s): what the
    aircraft executes."""
    part, first, last = _ends(mission)
    folder = f"""  <Folder>
   <wpml:templateId>0</wpml:templateId>
   <wpml:executeHeightMode>relativeToStartPoint</wpml:executeHeightMode>
   <wpml:waylineId>0</wpml:waylineId>
   <wpml:autoFlightSpeed>{_number(speed)}</wpml:autoFlightSpeed>
{_placemarks(mission, part, speed, False)}  </Folder>
"""
    return _document(_mission_config(mission, drone, speed, first, last) + folder)


def kmz_bytes(mission: Mission, drone: Drone, speed: float = DEFAULT_SPEED) -> bytes:
    """The KMZ archive of a mission (or one part of it), stored in a fixed order with fixed
    times, so the same mission gives the same bytes; flown at the fleet's cruise speed, or
    without a fleet at ``speed`` (m/s)."""
    speed = mission.cruise_speed or speed
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, text in ((TEMPLATE_NAME, format_template(mission, drone, speed)),
                           (WAYLINES_NAME, format_waylines(mission, drone, speed))):
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, text)
    return buffer.getvalue()


def check_kmz_altitude(altitude: str) -> None:
    """Refuse an altitude reference WPML cannot be given (module docstring).

    Raises
    ------
    InputError
        Naming ``--altitude``.
    """
    if altitude != "relative":
        raise InputError("--altitude", f"{altitude}: a DJI KMZ is written relative to its "
                         "take-off point (WPML's other heights are WGS 84 ellipsoidal, or the "
                         "aircraft's own surface following); fly --altitude relative")
