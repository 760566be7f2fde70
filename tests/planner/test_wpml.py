"""Missions with a camera: MAVLink gimbal, delay and capture items per photo, and DJI KMZ
(WPML) archives whose waypoints and actions are the sortie's.

The plan (``camera_case``) is ``test_simplify.fleet_case``'s — the demo terrain with two UAVs
and a fleet from the launch site at (940, 220) m with a 2 s capture, UAV 1 flying two sorties
and UAV 2 one over the eight viewpoints nearest the launch site, made by hand through
``make_solution`` (stopped by the time limit) — with a 20 MP survey camera's field of view
(73.7° × 53.1°, gimbal -90..0°, 1.5 s a photo) and a 3,000 s endurance, placed at 8.5°E 47.4°N
with ``--origin``.
"""

from __future__ import annotations

import io
import json
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from test_simplify import fleet_case

from conftest import ROOT
from tcover.cli import main
from tcover.formats.geo import local_georeference
from tcover.formats.solution import read_solution, viewpoint_vertices, write_solution
from tcover.planner.export import build_missions, true_headings
from tcover.planner.wpml import DRONES, WPML_NAMESPACE, kmz_bytes, split_missions

ORIGIN = ["--origin", "8.5,47.4"]
CAMERA = {"hfov": 73.7, "vfov": 53.1, "pitch": [-90, 0], "photo_time": 1.5}
NS = {"kml": "http://www.opengis.net/kml/2.2", "wpml": WPML_NAMESPACE}


@pytest.fixture(scope="module")
def camera_case(tmp_path_factory):
    """test_simplify's fleet plan with the camera and a 3,000 s endurance."""
    path, _, problem, solution_path, solution = fleet_case(
        tmp_path_factory.mktemp("camera"), camera=CAMERA, endurance=3000)
    return path, problem, solution_path, solution


def _items(plan_path) -> list[dict]:
    return json.loads(plan_path.read_text())["mission"]["items"]


@pytest.mark.parametrize("gimbal", ["manager", "mount"])
def test_each_photo_is_pointed_held_and_captured(camera_case, tmp_path, gimbal):
    path, problem, solution_path, solution = camera_case
    assert main(["export", str(path), str(solution_path), "--format", "plan", "-o",
                 str(tmp_path), *ORIGIN, "--gimbal", gimbal]) == 0
    georef = local_georeference(8.5, 47.4)
    total = 0
    for u, k in ((0, 0), (0, 1), (1, 0)):
        plan = solution.uavs[u]
        sortie = plan.sorties[k]
        items = _items(tmp_path / f"uav{u + 1}-s{k + 1}.plan")
        commands = [i["command"] for i in items]
        photos = plan.sortie_photos(k)
        total += sum(len(p) for p in photos)
        assert commands.count(2000) == sum(len(p) for p in photos)
        if not commands.count(2000):
            continue
        assert commands.count(93) == commands.count(2000)
        delays = [i["params"][0] for i in items if i["command"] == 93]
        assert delays == [1.5] * len(delays)  # the camera's photo_time, the hover timed
        shots = [(i["params"][0], i["params"][1]) for i in items if i["command"] == 1000] \
            if gimbal == "manager" else \
            list(zip([i["params"][0] for i in items if i["command"] == 115],
                     [i["params"][0] for i in items if i["command"] == 205], strict=True))
        wanted = np.concatenate([np.column_stack([true_headings(
            georef, np.repeat(sortie.viewpoints[j:j + 1, :2], len(p), axis=0), p[:, 0]),
            p[:, 1]]) for j, p in enumerate(photos)])
        if gimbal == "manager":  # pitch, then yaw locked to north
            np.testing.assert_allclose([s[0] for s in shots], wanted[:, 1])
            np.testing.assert_allclose([s[1] for s in shots], wanted[:, 0], atol=1e-9)
            assert {i["params"][4] for i in items if i["command"] == 1000} == {16.0}
        else:  # the aircraft's heading (0..360), then the mount's pitch
            np.testing.assert_allclose([s[0] for s in shots], wanted[:, 0] % 360.0, atol=1e-9)
            np.testing.assert_allclose([s[1] for s in shots], wanted[:, 1])
        # each viewpoint's waypoint holds the fleet's 2 s capture; its photos follow it
        first = commands.index(1000 if gimbal == "manager" else 115)
        assert items[first - 1]["command"] == 16 and items[first - 1]["params"][0] == 2.0
    assert total > 0


def test_headings_are_true_north_on_a_projected_grid():
    """In UTM zone 33 at about 17°E (2° east of its central meridian, 46.5°N) grid north is
    about 1.45° east of true north: a photo along the grid's +y is flown at a true heading of
    +1.45°, pyproj's own meridian convergence there; at the central meridian it is 0."""
    from pyproj import CRS, Proj

    from tcover.formats.geo import Georeference

    georef = Georeference(kind="projected", crs=CRS.from_epsg(32633).to_wkt())
    for x, y in ((653000.0, 5152000.0), (500000.0, 5152000.0)):
        heading = true_headings(georef, np.array([[x, y]]), np.array([0.0]))[0]
        lon, lat = georef.to_lonlat(x, y)
        factors = Proj("EPSG:32633").get_factors(float(lon), float(lat))
        assert heading == pytest.approx(factors.meridian_convergence, abs=0.01)
    assert true_headings(georef, np.array([[653000.0, 5152000.0]]), np.array([0.0]))[0] == \
        pytest.approx(1.45, abs=0.05)


def _kmz(path) -> tuple[ET.Element, ET.Element]:
    with zipfile.ZipFile(path) as archive:
        assert sorted(archive.namelist()) == ["wpmz/template.kml", "wpmz/waylines.wpml"]
        return (ET.fromstring(archive.read("wpmz/template.kml")),
                ET.fromstring(archive.read("wpmz/waylines.wpml")))


def test_a_kmz_unzips_into_wpml_whose_waypoints_and_actions_are_the_sorties(camera_case,
                                                                           tmp_path):
    path, problem, solution_path, solution = camera_case
    out = tmp_path / "kmz"
    assert main(["export", str(path), str(solution_path), "--format", "kmz", "-o", str(out),
                 *ORIGIN]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["no-fly.geojson", "uav1-s1.kmz",
                                                     "uav1-s2.kmz", "uav2-s1.kmz"]
    georef = local_georeference(8.5, 47.4)
    for u, k in ((0, 0), (0, 1), (1, 0)):
        plan = solution.uavs[u]
        sortie, photos = plan.sorties[k], plan.sortie_photos(k)
        template, waylines = _kmz(out / f"uav{u + 1}-s{k + 1}.kmz")
        folder = waylines.find("kml:Document/kml:Folder", NS)
        assert folder.find("wpml:executeHeightMode", NS).text == "relativeToStartPoint"
        assert folder.find("wpml:autoFlightSpeed", NS).text == "12.0"  # the fleet's cruise
        marks = folder.findall("kml:Placemark", NS)
        assert [int(m.find("wpml:index", NS).text) for m in marks] == list(range(len(sortie.flight)))
        lon, lat = georef.to_lonlat(sortie.flight[:, 0], sortie.flight[:, 1])
        coords = np.array([[float(c) for c in m.find("kml:Point/kml:coordinates", NS).text.split(",")]
                           for m in marks])
        np.testing.assert_allclose(coords, np.column_stack([lon, lat]), atol=1e-12)
        heights = np.array([float(m.find("wpml:executeHeight", NS).text) for m in marks])
        home = float(problem.terrain.height_at(sortie.flight[0, 0], sortie.flight[0, 1]))
        np.testing.assert_allclose(heights, sortie.flight[:, 2] - home, atol=1e-9)
        # one action group per viewpoint, at its vertex: a 2 s hover, then per photo the
        # heading, the gimbal's pitch, a 1.5 s hover and the photo
        at = viewpoint_vertices(sortie.flight, sortie.viewpoints)
        for j, vertex in enumerate(at):
            group = [g for g in marks[vertex].findall("wpml:actionGroup", NS)
                     if int(g.find("wpml:actionGroupId", NS).text) == j]
            assert len(group) == 1 and group[0].find("wpml:actionTrigger/wpml:actionTriggerType",
                                                     NS).text == "reachPoint"
            funcs = [a.find("wpml:actionActuatorFunc", NS).text
                     for a in group[0].findall("wpml:action", NS)]
            assert funcs == ["hover"] + ["rotateYaw", "gimbalRotate", "hover", "takePhoto"] * \
                len(photos[j])
            pitches = [float(a.find(".//wpml:gimbalPitchRotateAngle", NS).text)
                       for a in group[0].findall("wpml:action", NS)
                       if a.find("wpml:actionActuatorFunc", NS).text == "gimbalRotate"]
            np.testing.assert_allclose(pitches, photos[j][:, 1])
        config = waylines.find("kml:Document/wpml:missionConfig", NS)
        assert config.find("wpml:finishAction", NS).text == "autoLand"
        assert config.find("wpml:droneInfo/wpml:droneEnumValue", NS).text == "77"
        assert float(config.find("wpml:takeOffSecurityHeight", NS).text) <= heights[0] + 1e-9
        tfolder = template.find("kml:Document/kml:Folder", NS)
        assert tfolder.find("wpml:templateType", NS).text == "waypoint"
        assert len(tfolder.findall("kml:Placemark", NS)) == len(marks)
    again = tmp_path / "again"
    assert main(["export", str(path), str(solution_path), "--format", "kmz", "-o", str(again),
                 *ORIGIN]) == 0
    assert (again / "uav1-s1.kmz").read_bytes() == (out / "uav1-s1.kmz").read_bytes()


def test_a_long_mission_is_split_where_the_numbering_would_end(camera_case):
    """With at most 5 waypoints a part, a sortie becomes parts that share their end vertices;
    every part but the last ends hovering, each numbers its waypoints from 0, and every
    viewpoint is shot in exactly one part."""
    path, problem, _, solution = camera_case
    mission = build_missions(solution, problem.terrain, local_georeference(8.5, 47.4),
                             speed=problem.rules.speed, camera=problem.instance.sensor.camera,
                             fleet_cruise=12.0)[0]
    parts = split_missions([mission], max_waypoints=5)
    n = len(mission.path)
    assert len(parts) == -(-(n - 1) // 4) and [p.name for p in parts][:2] == ["uav1-s1-p1",
                                                                                "uav1-s1-p2"]
    assert parts[0].vertices.start == 0 and parts[-1].vertices.stop == n
    assert all(a.vertices.stop - 1 == b.vertices.start for a, b in zip(parts[:-1], parts[1:], strict=True))
    photos, finishes = 0, []
    for part in parts:
        _, waylines = _kmz(io.BytesIO(kmz_bytes(part, DRONES["m3e"])))
        marks = waylines.findall("kml:Document/kml:Folder/kml:Placemark", NS)
        assert [int(m.find("wpml:index", NS).text) for m in marks] == list(range(len(marks)))
        assert len(marks) <= 5
        photos += sum(a.text == "takePhoto" for a in waylines.iter(f"{{{WPML_NAMESPACE}}}"
                                                                   "actionActuatorFunc"))
        finishes.append(waylines.find("kml:Document/wpml:missionConfig/wpml:finishAction",
                                      NS).text)
    assert photos == sum(len(p) for p in mission.photos)
    assert finishes == ["noAction"] * (len(parts) - 1) + ["autoLand"]


@pytest.mark.parametrize("args, message", [
    (["--altitude", "amsl", "--vertical-datum", "EGM96"], "--altitude: amsl: a DJI KMZ is "
     "written relative to its take-off point"),
    (["--max-items", "100"], "--max-items: counts MAVLink items"),
])
def test_what_a_kmz_cannot_say_is_refused(camera_case, tmp_path, capsys, args, message):
    path, _, solution_path, _ = camera_case
    assert main(["export", str(path), str(solution_path), "--format", "kmz", "-o",
                 str(tmp_path / "k"), *ORIGIN, *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and not (tmp_path / "k").exists()


def test_a_plan_without_photos_is_not_exported_for_a_camera(camera_case, tmp_path, capsys):
    path, _, solution_path, solution = camera_case
    import dataclasses

    bare = dataclasses.replace(solution, uavs=tuple(dataclasses.replace(p, photos=None)
                                                    for p in solution.uavs))
    write_solution(bare, tmp_path / "bare.json")
    assert main(["export", str(path), str(tmp_path / "bare.json"), "--format", "kmz", "-o",
                 str(tmp_path / "k"), *ORIGIN]) == 1
    assert "photos" in capsys.readouterr().out
    assert read_solution(tmp_path / "bare.json").uavs[0].photos is None


def test_a_plan_without_a_fleet_flies_at_the_cruise_speed_asked_for(tmp_path):
    """The paper's problem (the demo, no fleet, no camera): one KMZ per flying UAV at
    ``--cruise-speed`` (15 m/s without it), one takePhoto per viewpoint."""
    demo = ROOT / "instances" / "demo.json"
    solution = tmp_path / "demo.solution.json"
    assert main(["solve", str(demo), "--solver", "pdv", "-o", str(solution), "--quiet"]) == 0
    for args, speed in (([], "15.0"), (["--cruise-speed", "9"], "9.0")):
        out = tmp_path / f"k{speed}"
        assert main(["export", str(demo), str(solution), "--format", "kmz", "-o", str(out),
                     *ORIGIN, *args]) == 0
        _, waylines = _kmz(out / "uav1.kmz")
        speeds = {e.text for e in waylines.iter(f"{{{WPML_NAMESPACE}}}waypointSpeed")}
        assert speeds == {speed}
        photos = sum(a.text == "takePhoto"
                     for a in waylines.iter(f"{{{WPML_NAMESPACE}}}actionActuatorFunc"))
        assert photos == len(read_solution(solution).uavs[0].viewpoints)


def test_a_viewpoint_without_photos_or_hover_gets_no_empty_action_group(camera_case):
    """Where the joint cover takes a viewpoint's targets elsewhere and the fleet does not
    hover, the waypoint carries no action group (WPML's groups hold at least one action)."""
    import dataclasses

    _, problem, _, solution = camera_case
    mission = build_missions(solution, problem.terrain, local_georeference(8.5, 47.4),
                             speed=problem.rules.speed, camera=problem.instance.sensor.camera,
                             fleet_cruise=12.0)[0]
    bare = dataclasses.replace(mission, hold_s=0.0,
                               photos=tuple(np.zeros((0, 2)) for _ in mission.photos))
    _, waylines = _kmz(io.BytesIO(kmz_bytes(split_missions([bare])[0], DRONES["m3e"])))
    assert not list(waylines.iter(f"{{{WPML_NAMESPACE}}}actionGroup"))
