"""``tcover export``: QGroundControl plans, WPL waypoints, GeoJSON and KML that land where they
should, at the altitudes of the reference asked for, with the no-fly area as geofence.

The missions are planned with ``pdv`` on ``hills-utm`` and ``hills-geo``: the same 20 × 24
generated hills terrain written by the tests as a GeoTIFF in EPSG:32633 (25 m cells) and in
EPSG:4326 (1 arc-second cells at 46.5°N), one outpost, two UAVs; on ``hills-cmp``, the UTM one
in the compound CRS EPSG:32633+5773 (UTM + EGM96 height: a DEM that states its vertical
datum); and on the local-metre ``small-hills`` instance with ``--origin``.

Since issue 15 the default altitude reference is ``relative`` (MAVLink frame 3, above each
mission's take-off point); the tests that pinned frame 0 ask for ``--altitude amsl`` with a
declared datum, or check frame 3 and the relative altitudes.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
from pyproj import Geod, Transformer  # noqa: E402
from rasterio.transform import Affine  # noqa: E402

from conftest import ROOT, instance_dict  # noqa: E402
from tcover.cli import main  # noqa: E402
from tcover.formats.instance import read_instance  # noqa: E402
from tcover.formats.solution import read_solution  # noqa: E402
from tcover.model.generate import generate_heights  # noqa: E402
from tcover.model.problem import build_problem  # noqa: E402

ROWS, COLS = 20, 24
ARCSEC = 1 / 3600
CRS = {"utm": ("EPSG:32633", Affine(25, 0, 500000, 0, -25, 5150000)),
       "geo": ("EPSG:4326", Affine(ARCSEC, 0, 14.0, 0, -ARCSEC, 46.5 + ROWS * ARCSEC)),
       "cmp": ("EPSG:32633+5773", Affine(25, 0, 500000, 0, -25, 5150000))}
AMSL = ["--altitude", "amsl", "--vertical-datum", "EGM96"]


def _mission(tmp_path, kind: str):
    """(instance path, solution path) of the named GeoTIFF instance, solved by pdv."""
    crs, transform = CRS[kind]
    heights = generate_heights("hills", ROWS, COLS, relief=40, seed=3).astype(np.float32) + 900
    dem = tmp_path / f"{kind}.tif"
    with rasterio.open(dem, "w", driver="GTiff", width=COLS, height=ROWS, count=1,
                       dtype="float32", crs=rasterio.crs.CRS.from_user_input(crs),
                       transform=transform) as dst:
        dst.write(heights, 1)
    with rasterio.open(dem) as src:
        lon, lat = Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(
            *src.xy(ROWS // 2, COLS // 2))[:2]
    path = tmp_path / f"hills-{kind}.json"
    assert main(["make-instance", str(dem), "-o", str(path), "--uavs", "2", "--clearance", "3",
                 "--max-agl", "60", "--margin", "1", "--sensor-range", "200",
                 f"--outpost={lon},{lat},3", "--quiet"]) == 0
    solution = tmp_path / f"hills-{kind}.solution.json"
    assert main(["solve", str(path), "--solver", "pdv", "-o", str(solution), "--quiet"]) == 0
    return path, solution


@pytest.fixture(params=["utm", "geo"])
def mission(request, tmp_path):
    return (request.param, *_mission(tmp_path, request.param))


def _export(instance, solution, fmt, out, *extra) -> int:
    return main(["export", str(instance), str(solution), "--format", fmt, "-o", str(out), *extra])


def _expected(instance, solution):
    """Per UAV, its flight vertices in lon/lat/alt, computed by pyproj from the metre frame."""
    inst = read_instance(instance)
    terrain = build_problem(inst).terrain
    ref = terrain.georef
    src = Transformer.from_crs(ref.crs, "EPSG:4326", always_xy=True)
    out = []
    for plan in read_solution(solution).uavs:
        if not len(plan.viewpoints):
            continue
        u, v = ref.to_source(plan.flight[:, 0], plan.flight[:, 1])
        lon, lat = src.transform(u, v)
        out.append((np.column_stack([lon, lat, plan.flight[:, 2]]), plan))
    return out, terrain


def check_plan(data: dict) -> None:
    """QGroundControl's required keys and types for a .plan file, strictly (the geofence as
    QGCFencePolygon reads it: version 1, a bool inclusion, at least three [lat, lon])."""
    assert data["fileType"] == "Plan" and data["version"] == 1
    assert isinstance(data["groundStation"], str)
    fence = data["geoFence"]
    assert set(fence) == {"version", "circles", "polygons"} and fence["version"] == 2
    assert fence["circles"] == []
    for polygon in fence["polygons"]:
        assert set(polygon) == {"inclusion", "polygon", "version"}
        assert polygon["version"] == 1 and polygon["inclusion"] is False
        assert len(polygon["polygon"]) >= 3 and polygon["polygon"][0] != polygon["polygon"][-1]
        for lat, lon in polygon["polygon"]:
            assert type(lat) is float and type(lon) is float and -90 <= lat <= 90
    assert data["rallyPoints"]["points"] == []
    mission = data["mission"]
    for key, kind in (("firmwareType", int), ("vehicleType", int), ("version", int),
                      ("cruiseSpeed", float), ("hoverSpeed", float)):
        assert type(mission[key]) is kind, key
    home = mission["plannedHomePosition"]
    assert len(home) == 3 and all(type(c) is float for c in home)
    for k, item in enumerate(mission["items"]):
        assert item["type"] == "SimpleItem" and item["doJumpId"] == k + 1
        assert type(item["autoContinue"]) is bool
        assert type(item["command"]) is int and type(item["frame"]) is int
        assert len(item["params"]) == 7
        assert all(p is None or type(p) is float for p in item["params"])


def test_plan_files_pass_the_strict_checker_and_round_trip_coordinates(mission, tmp_path):
    kind, instance, solution = mission
    assert _export(instance, solution, "plan", tmp_path / "plan") == 0
    expected, terrain = _expected(instance, solution)
    assert len(expected) == 2
    for k, (vertices, plan) in enumerate(expected):
        data = json.loads((tmp_path / "plan" / f"uav{k + 1}.plan").read_text())
        check_plan(data)
        items = data["mission"]["items"]
        assert [i["command"] for i in items[:2]] == [22, 16] and items[-1]["command"] == 21
        waypoints = [i for i in items if i["command"] == 16]
        assert len(waypoints) == len(vertices)
        got = np.array([[i["params"][5], i["params"][4], i["params"][6]] for i in waypoints])
        assert np.abs(got[:, :2] - vertices[:, :2]).max() < 1e-7
        # the default reference: above the take-off point's ground (MAVLink frame 3)
        home = float(terrain.height_at(plan.flight[0, 0], plan.flight[0, 1]))
        assert data["mission"]["plannedHomePosition"][2] == home
        assert np.allclose(got[:, 2], vertices[:, 2] - home)
        assert all(i["frame"] == 3 for i in waypoints)
        assert items[0]["frame"] == items[-1]["frame"] == 3
        shots = [i for i in items if i["command"] == 2000]
        assert len(shots) == len(plan.viewpoints)


def test_waypoints_load_in_pymavlink_with_counts_frames_commands_and_coordinates(mission,
                                                                                tmp_path):
    mavwp = pytest.importorskip("pymavlink.mavwp")
    kind, instance, solution = mission
    assert _export(instance, solution, "waypoints", tmp_path / "wp") == 0
    expected, terrain = _expected(instance, solution)
    for k, (vertices, plan) in enumerate(expected):
        loader = mavwp.MAVWPLoader()
        count = loader.load(str(tmp_path / "wp" / f"uav{k + 1}.waypoints"))
        items = [loader.wp(i) for i in range(count)]
        # home, take-off, one waypoint per vertex, a camera trigger per viewpoint, land
        assert count == 1 + 1 + len(vertices) + len(plan.viewpoints) + 1
        assert items[0].seq == 0 and items[0].current == 1
        assert [m.command for m in items[:2]] == [16, 22] and items[-1].command == 21
        waypoints = [m for m in items[2:] if m.command == 16]
        assert items[0].frame == 0  # the home row: absolute, as QGroundControl writes it
        assert all(m.frame == 3 for m in waypoints) and items[1].frame == items[-1].frame == 3
        got = np.array([[m.y, m.x, m.z] for m in waypoints])
        assert np.abs(got[:, :2] - vertices[:, :2]).max() < 1e-7
        # float32 in MAVLink's messages: the relative altitudes to a millimetre
        assert np.allclose(got[:, 2], vertices[:, 2] - items[0].z, atol=1e-3)
        assert sum(m.command == 2000 and m.frame == 2 for m in items) == len(plan.viewpoints)


def test_viewpoints_exported_and_converted_back_land_within_half_a_metre(mission, tmp_path):
    kind, instance, solution = mission
    assert _export(instance, solution, "geojson", tmp_path / "gj", *AMSL) == 0
    inst = read_instance(instance)
    terrain = build_problem(inst).terrain
    crs, transform = CRS[kind]
    back = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    geod = Geod(ellps="WGS84")
    with rasterio.open(tmp_path / f"{kind}.tif") as src:
        lon_sw, lat_sw = src.xy(ROWS - 1, 0)
    plans = [p for p in read_solution(solution).uavs if len(p.viewpoints)]
    assert len(plans) == 2
    for k, plan in enumerate(plans):
        data = json.loads((tmp_path / "gj" / f"uav{k + 1}.geojson").read_text())
        points = [f["geometry"]["coordinates"] for f in data["features"]
                  if f["geometry"]["type"] == "Point"]
        assert len(points) == len(plan.viewpoints)
        for (lon, lat, alt), (x, y, z) in zip(points, plan.viewpoints, strict=True):
            if kind == "utm":  # the frame is the CRS: pyproj's inverse gives the metres
                u, v = back.transform(lon, lat)
                assert abs(u - x) < 0.5 and abs(v - y) < 0.5
            else:  # metres from the south-west node, east along the parallel and north
                east = geod.inv(lon_sw, lat, lon, lat)[2]
                north = geod.inv(lon, lat_sw, lon, lat)[2]
                assert abs(east - (x - terrain.x0)) < 0.5 and abs(north - (y - terrain.y0)) < 0.5
            assert alt == z


def test_geojson_is_rfc7946_longitude_first_with_the_datum_stated(tmp_path):
    instance, solution = _mission(tmp_path, "geo")
    assert _export(instance, solution, "geojson", tmp_path / "gj") == 0
    data = json.loads((tmp_path / "gj" / "uav1.geojson").read_text())
    assert data["type"] == "FeatureCollection" and "crs" not in data
    line = data["features"][0]
    assert line["geometry"]["type"] == "LineString"
    lon, lat, alt = line["geometry"]["coordinates"][0]
    assert 14 < lon < 14.01 and 46.5 < lat < 46.51  # longitude first
    props = line["properties"]
    assert "vertical datum" in props["altitude"] and "frame 3" in props["altitude"]
    assert props["altitude_reference"] == "relative" and props["mavlink_frame"] == 3
    assert props["vertical_datum"] is None and props["home_ground_m"] > 900
    assert alt == pytest.approx(read_solution(solution).uavs[0].flight[0, 2]
                                - props["home_ground_m"])
    assert line["properties"]["length_m"] > 0


@pytest.mark.parametrize("altitude", ["relative", "amsl"])
def test_kml_paths_and_viewpoints_say_their_altitude_mode(tmp_path, altitude):
    instance, solution = _mission(tmp_path, "utm")
    extra = AMSL if altitude == "amsl" else []
    assert _export(instance, solution, "kml", tmp_path / "kml", *extra) == 0
    terrain = build_problem(read_instance(instance)).terrain
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    plans = [p for p in read_solution(solution).uavs if len(p.viewpoints)]
    for k, plan in enumerate(plans):
        root = ET.parse(tmp_path / "kml" / f"uav{k + 1}.kml").getroot()
        line = root.find(".//k:LineString", ns)
        mode = line.find("k:altitudeMode", ns).text
        coords = line.find("k:coordinates", ns).text.split()
        assert len(coords) == len(plan.flight)
        z = float(coords[0].split(",")[2])
        if altitude == "amsl":
            assert mode == "absolute" and z == plan.flight[0, 2]
            assert "EGM96" in root.find(".//k:description", ns).text
        else:  # KML has no "above the launch point": the same flight above the ground
            assert mode == "relativeToGround"
            agl = plan.flight[0, 2] - float(terrain.height_at(*plan.flight[0, :2]))
            assert z == pytest.approx(agl)
            assert "frame 3" in root.find(".//k:description", ns).text
        assert len(root.findall(".//k:Point", ns)) == len(plan.viewpoints)
    fence = ET.parse(tmp_path / "kml" / "no-fly.kml").getroot()
    assert fence.findall(".//k:Polygon", ns)


def test_a_local_instance_needs_origin(tmp_path, capsys):
    path = tmp_path / "local.json"
    path.write_text(json.dumps(instance_dict(name="small-hills")))
    solution = tmp_path / "local.solution.json"
    assert main(["solve", str(path), "--solver", "pdv", "-o", str(solution), "--quiet"]) == 0
    assert _export(path, solution, "plan", tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert "--origin" in err and "no CRS" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()
    assert _export(path, solution, "waypoints", tmp_path / "out", "--origin", "8.5,47.4") == 0
    mavwp = pytest.importorskip("pymavlink.mavwp")
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "out" / "uav1.waypoints"))
    first = read_solution(solution).uavs[0].flight[0]
    aeqd = Transformer.from_crs("EPSG:4326", "+proj=aeqd +lat_0=47.4 +lon_0=8.5 +datum=WGS84",
                                always_xy=True)
    x, y = aeqd.transform(loader.wp(2).y, loader.wp(2).x)
    assert abs(x - first[0]) < 0.5 and abs(y - first[1]) < 0.5
    # local metres have no vertical datum: "AMSL" there would be the DEM's tens of metres
    capsys.readouterr()
    assert _export(path, solution, "plan", tmp_path / "amsl", "--origin", "8.5,47.4",
                   "--altitude", "amsl") == 2
    err = capsys.readouterr().err
    assert err.startswith("tcover: error: --altitude: amsl needs the DEM's vertical datum")
    assert "--origin" in err and "--vertical-datum" in err and err.count("\n") == 1
    assert not (tmp_path / "amsl").exists()


def test_existing_files_are_kept_and_an_invalid_plan_is_not_exported(tmp_path, capsys):
    instance, solution = _mission(tmp_path, "utm")
    assert _export(instance, solution, "kml", tmp_path / "kml") == 0
    assert _export(instance, solution, "kml", tmp_path / "kml") == 2
    assert "already exists" in capsys.readouterr().err
    assert _export(instance, solution, "kml", tmp_path / "kml", "--overwrite") == 0
    data = json.loads(solution.read_text())
    data["uavs"][0]["length"] += 5.0  # a misstated length: the verifier refuses it
    data["total_length"] += 5.0
    solution.write_text(json.dumps(data))
    assert _export(instance, solution, "plan", tmp_path / "bad") == 1
    assert not (tmp_path / "bad").exists()
    assert _export(instance, solution, "plan", tmp_path / "bad", "--no-verify") == 0


# --------------------------------------------------------------------------------------------
# Fleet plans (docs/design.md §14): one mission per sortie

from test_simplify import fleet_case  # noqa: E402

from tcover.cli.common import clock as _clock  # noqa: E402

ORIGIN = ["--origin", "8.5,47.4"]


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    return fleet_case(tmp_path_factory.mktemp("fleet"))


def _lonlat(x, y):
    """WGS 84 of local metres around ORIGIN, as export's local georeference places them."""
    from tcover.formats.geo import local_georeference

    lon, lat = local_georeference(8.5, 47.4).to_lonlat(np.array([x]), np.array([y]))
    return float(np.atleast_1d(lon)[0]), float(np.atleast_1d(lat)[0])


def test_a_fleet_plan_exports_one_mission_per_sortie_from_the_launch_site_and_back(
        fleet, tmp_path, capsys):
    instance, _, problem, solution_path, solution = fleet
    assert _export(instance, solution_path, "plan", tmp_path / "plan", *ORIGIN) == 0
    names = sorted(p.name for p in (tmp_path / "plan").iterdir())
    assert names == ["no-fly.geojson", "uav1-s1.plan", "uav1-s2.plan", "uav2-s1.plan"]
    out = capsys.readouterr().out
    lon, lat = _lonlat(*problem.graph.xyz[problem.start_nodes[0], :2])
    for u, k in ((0, 0), (0, 1), (1, 0)):
        sortie = solution.uavs[u].sorties[k]
        data = json.loads((tmp_path / "plan" / f"uav{u + 1}-s{k + 1}.plan").read_text())
        check_plan(data)
        assert data["mission"]["cruiseSpeed"] == 12.0  # the fleet's, not --cruise-speed's
        items = data["mission"]["items"]
        assert [i["command"] for i in items[:3]] == [22, 178, 16]
        assert items[1]["params"] == [1.0, 12.0, -1.0, 0.0, 0.0, 0.0, 0.0]  # ground speed
        assert items[1]["frame"] == 2
        takeoff, land = items[0]["params"], items[-1]["params"]
        assert items[-1]["command"] == 21 and 20 not in [i["command"] for i in items]
        assert abs(takeoff[5] - lon) < 1e-9 and abs(takeoff[4] - lat) < 1e-9  # the launch site
        assert land[4:6] == takeoff[4:6]  # return: lands where it took off
        assert land[6] < takeoff[6]  # on the ground, below the flight altitude
        waypoints = [i for i in items if i["command"] == 16]
        assert len(waypoints) == len(sortie.flight)
        assert sum(i["command"] == 2000 for i in items) == len(sortie.viewpoints)
        # the fleet's 2 s capture is the hold of each viewpoint's waypoint, the one before
        # its trigger, and no other waypoint holds
        before = [items[k - 1] for k, i in enumerate(items) if i["command"] == 2000]
        assert all(w["command"] == 16 and w["params"][0] == 2.0 for w in before)
        assert sum(w["params"][0] for w in waypoints) == 2.0 * len(sortie.viewpoints)
        line = next(x for x in out.splitlines() if f"uav{u + 1}-s{k + 1}.plan" in x)
        assert line.split()[1:] == [str(len(items)), f"{sortie.length:.1f}",
                                    _clock(sortie.flight_time_s)]
    assert f"makespan {_clock(solution.makespan_s)}" in out


def test_fleet_waypoints_load_in_pymavlink_with_the_speed_item(fleet, tmp_path):
    mavwp = pytest.importorskip("pymavlink.mavwp")
    instance, _, _, solution_path, solution = fleet
    assert _export(instance, solution_path, "waypoints", tmp_path / "wp", *ORIGIN) == 0
    sortie = solution.uavs[0].sorties[1]
    loader = mavwp.MAVWPLoader()
    count = loader.load(str(tmp_path / "wp" / "uav1-s2.waypoints"))
    items = [loader.wp(i) for i in range(count)]
    # home, take-off, speed, one waypoint per vertex, a trigger per viewpoint, land
    assert count == 3 + len(sortie.flight) + len(sortie.viewpoints) + 1
    assert [m.command for m in items[:4]] == [16, 22, 178, 16]
    assert (items[2].param1, items[2].param2, items[2].param3) == (1, 12, -1)
    assert items[-1].command == 21 and (items[-1].x, items[-1].y) == (items[1].x, items[1].y)


def test_a_fleets_terrain_missions_state_the_flown_time_and_keep_the_limits(fleet, tmp_path,
                                                                          capsys):
    import dataclasses

    from tcover.errors import InputError
    from tcover.formats.geo import local_georeference
    from tcover.model.fleet import makespan, uav_time
    from tcover.planner.export import build_missions, check_terrain_missions
    from tcover.planner.terrain_frame import followed_cost

    instance, _, problem, solution_path, solution = fleet
    assert _export(instance, solution_path, "geojson", tmp_path / "gj", *ORIGIN, "--altitude",
                   "terrain") == 0
    out = capsys.readouterr().out
    speed = problem.instance.fleet.speed
    missions = build_missions(solution, problem.terrain, local_georeference(8.5, 47.4),
                              fleet_cruise=12, altitude="terrain", speed=speed)
    for mission in missions:
        props = json.loads((tmp_path / "gj" / f"{mission.name}.geojson").read_text())[
            "features"][0]["properties"]
        sortie = solution.uavs[mission.uav - 1].sorties[mission.sortie - 1]
        length, air = followed_cost(problem.terrain, sortie.flight, mission.followed, speed)
        agl = mission.followed.agl
        assert props["flight_time_s"] == pytest.approx(
            agl[0] / speed.climb + air + agl[-1] / speed.descent
            + len(sortie.viewpoints) * speed.capture)
        assert props["length_m"] == pytest.approx(length) and length >= sortie.length - 1e-6
    last = makespan([uav_time([m.flight_time_s for m in missions if m.uav == u], 0.0)
                     for u in (1, 2)])
    assert f"makespan {_clock(last)} (the last UAV lands)" in out  # the flown paths'
    check_terrain_missions(problem, missions)  # within the instance's 600 s
    longest = max(missions, key=lambda m: m.flight_time_s)
    tight = dataclasses.replace(problem.instance.fleet, endurance=longest.flight_time_s - 0.5)
    fake = dataclasses.replace(problem, instance=dataclasses.replace(problem.instance, fleet=tight))
    with pytest.raises(InputError, match=f"terrain: {longest.name} flown terrain-following "
                       "takes .* s, more than fleet.endurance"):
        check_terrain_missions(fake, missions)


def test_open_sorties_land_where_their_path_ends(tmp_path):
    instance, _, _, solution_path, solution = fleet_case(tmp_path, launch=None, **{"return": False})
    assert _export(instance, solution_path, "geojson", tmp_path / "gj", *ORIGIN) == 0
    first, second = (solution.uavs[0].sorties[k].flight for k in (0, 1))
    assert not np.array_equal(first[0], first[-1])  # open: no return leg
    assert np.array_equal(second[0], first[-1])  # the next takes off where it landed
    data = json.loads((tmp_path / "gj" / "uav1-s2.geojson").read_text())
    line = data["features"][0]
    assert line["properties"]["sortie"] == 2 and line["properties"]["cruise_speed"] == 12
    assert line["properties"]["flight_time_s"] == solution.uavs[0].sorties[1].flight_time_s
    assert line["geometry"]["coordinates"][-1][:2] == list(_lonlat(*second[-1, :2]))


def test_a_fleet_sets_the_cruise_speed_itself(fleet, tmp_path, capsys):
    instance, _, _, solution_path, _ = fleet
    assert _export(instance, solution_path, "plan", tmp_path / "x", *ORIGIN,
                   "--cruise-speed", "10") == 2
    err = capsys.readouterr().err
    assert "--cruise-speed" in err and "fleet.speed.cruise" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_max_items_refuses_naming_the_mission_or_simplifies_until_it_fits(fleet, tmp_path,
                                                                         capsys):
    from tcover.formats.geo import local_georeference
    from tcover.planner.export import build_missions
    from tcover.planner.simplify import simplify_solution

    instance, _, problem, solution_path, solution = fleet
    georef = local_georeference(8.5, 47.4)
    full = build_missions(solution, problem.terrain, georef, fleet_cruise=12)
    short = build_missions(simplify_solution(problem, solution, window=None), problem.terrain,
                           georef, fleet_cruise=12)
    limit = max(len(m.items) for m in short)
    over = [m for m in full if len(m.items) > limit]
    assert over
    assert _export(instance, solution_path, "plan", tmp_path / "a", *ORIGIN,
                   "--max-items", str(limit)) == 2
    err = capsys.readouterr().err
    assert f"--max-items: {over[0].name} has {len(over[0].items)} items, more than {limit}" in err
    # the plan is incomplete (stopped by the time limit): its warning, then one error line
    lines = err.splitlines()
    assert lines[0].startswith("tcover: warning: the plan is incomplete")
    assert [line for line in lines if line.startswith("tcover: error")] == lines[-1:]
    assert len(lines) == 2 and not (tmp_path / "a").exists()
    assert _export(instance, solution_path, "plan", tmp_path / "b", *ORIGIN,
                   "--max-items", str(limit), "--simplify") == 0
    out = capsys.readouterr().out
    assert "uav1-s1: " in out and "flight vertices" in out
    for path in (tmp_path / "b").glob("*.plan"):
        items = json.loads(path.read_text())["mission"]["items"]
        assert len(items) <= limit and items[1]["command"] == 178 and items[-1]["command"] == 21
    # fewer items than take-off, speed, a waypoint and a trigger per viewpoint and landing
    assert _export(instance, solution_path, "plan", tmp_path / "c", *ORIGIN,
                   "--max-items", "5", "--simplify") == 2
    err = capsys.readouterr().err
    assert "--max-items: uav1-s1 has" in err and "even simplified" in err
    assert not (tmp_path / "c").exists()


# --------------------------------------------------------------------------------------------
# Altitude references (issue 15): relative (frame 3, the default), terrain (10), amsl (0)

def _plan_items(folder, name="uav1"):
    data = json.loads((folder / f"{name}.plan").read_text())
    check_plan(data)
    return data, data["mission"]["items"]


def test_each_reference_writes_its_frame_and_its_altitudes(tmp_path, capsys):
    instance, solution = _mission(tmp_path, "utm")
    terrain = build_problem(read_instance(instance)).terrain
    plan = read_solution(solution).uavs[0]
    ground = terrain.height_at(plan.flight[:, 0], plan.flight[:, 1])
    home = float(ground[0])
    expected = {"relative": (3, plan.flight[:, 2] - home),
                "terrain": (10, plan.flight[:, 2] - ground),
                "amsl": (0, plan.flight[:, 2])}
    for altitude, (frame, alts) in expected.items():
        extra = ["--altitude", altitude, "--firmware", "ardupilot"]
        if altitude == "amsl":
            extra += ["--vertical-datum", "EGM96"]
        capsys.readouterr()
        assert _export(instance, solution, "plan", tmp_path / altitude, *extra) == 0
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"frame {frame}" in err  # said once, on stderr
        data, items = _plan_items(tmp_path / altitude)
        assert data["mission"]["plannedHomePosition"][2] == home  # the DEM's ground, always
        positions = [i for i in items if i["command"] in (16, 21, 22)]
        assert {i["frame"] for i in positions} == {frame}
        got = [i["params"][6] for i in items if i["command"] == 16]
        if altitude == "terrain":  # the flight's vertices, in order, among added waypoints
            lonlat = [(i["params"][5], i["params"][4]) for i in items if i["command"] == 16]
            ref = terrain.georef
            lon, lat = Transformer.from_crs(ref.crs, "EPSG:4326", always_xy=True).transform(
                *ref.to_source(plan.flight[:, 0], plan.flight[:, 1]))
            at = [-1]
            for a, b in zip(lon, lat, strict=True):
                at.append(lonlat.index((a, b), at[-1] + 1))
            at = at[1:]
            assert len(got) > len(alts)
            got = [got[k] for k in at]
        assert np.allclose(got, alts)
        land = items[-1]["params"][6]
        assert land == pytest.approx({"relative": float(ground[-1]) - home, "terrain": 0.0,
                                      "amsl": float(ground[-1])}[altitude])
        assert items[0]["params"][6] == pytest.approx(alts[0])  # the take-off's altitude
    # terrain-following: loud about the autopilot's own terrain data
    assert _export(instance, solution, "waypoints", tmp_path / "t-wp", "--altitude",
                   "terrain") == 0
    err = capsys.readouterr().err
    assert "warning" in err and "own terrain data" in err and "hidden margin" in err


def test_px4_plans_are_not_terrain_following(tmp_path, capsys):
    instance, solution = _mission(tmp_path, "utm")
    assert _export(instance, solution, "plan", tmp_path / "x", "--altitude", "terrain") == 2
    err = capsys.readouterr().err
    assert err.startswith("tcover: error: --altitude: terrain: PX4") and err.count("\n") == 1
    assert "--firmware ardupilot" in err and not (tmp_path / "x").exists()


def test_amsl_needs_a_vertical_datum_the_dem_states_or_the_user_declares(tmp_path, capsys):
    instance, solution = _mission(tmp_path, "geo")  # plain EPSG:4326: no datum
    assert _export(instance, solution, "plan", tmp_path / "x", "--altitude", "amsl") == 2
    err = capsys.readouterr().err
    assert err.startswith("tcover: error: --altitude: amsl needs the DEM's vertical datum")
    assert "'WGS 84' has no vertical part" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()
    assert _export(instance, solution, "plan", tmp_path / "x", "--altitude", "amsl",
                   "--vertical-datum", "banana") == 2
    assert capsys.readouterr().err.startswith("tcover: error: --vertical-datum: 'banana'")
    assert _export(instance, solution, "geojson", tmp_path / "y", "--altitude", "amsl",
                   "--vertical-datum", "NAVD88") == 0
    assert "NAVD88 height (--vertical-datum" in capsys.readouterr().err
    props = json.loads((tmp_path / "y" / "uav1.geojson").read_text())["features"][0]["properties"]
    assert props["vertical_datum"] == "NAVD88 height" and props["mavlink_frame"] == 0
    assert props["altitude_reference"] == "amsl" and "NAVD88" in props["altitude"]


def test_a_dem_in_a_compound_crs_states_its_datum(tmp_path, capsys):
    instance, solution = _mission(tmp_path, "cmp")  # EPSG:32633+5773
    assert _export(instance, solution, "waypoints", tmp_path / "wp", "--altitude", "amsl") == 0
    assert "EGM96 height (the DEM's CRS" in capsys.readouterr().err
    mavwp = pytest.importorskip("pymavlink.mavwp")
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "wp" / "uav1.waypoints"))
    plan = read_solution(solution).uavs[0]
    assert loader.wp(2).frame == 0 and abs(loader.wp(2).z - plan.flight[0, 2]) < 1e-3
    # the default stays relative, and says the datum is known
    assert _export(instance, solution, "geojson", tmp_path / "gj") == 0
    assert "not offered" not in capsys.readouterr().err
    props = json.loads((tmp_path / "gj" / "uav1.geojson").read_text())["features"][0]["properties"]
    assert props["vertical_datum"] == "EGM96 height" and props["mavlink_frame"] == 3
    # a declaration that contradicts the DEM is refused
    assert _export(instance, solution, "plan", tmp_path / "x", "--altitude", "amsl",
                   "--vertical-datum", "NAVD88") == 2
    err = capsys.readouterr().err
    assert "--vertical-datum: the DEM's CRS states 'EGM96 height'" in err


def test_open_sorties_are_relative_to_their_own_take_off(tmp_path):
    """Without return a sortie takes off (battery swapped, vehicle armed again) where the
    previous one landed: its altitudes are relative to that ground, not the launch site's."""
    instance, _, problem, solution_path, solution = fleet_case(tmp_path, launch=None,
                                                               **{"return": False})
    assert _export(instance, solution_path, "plan", tmp_path / "plan", *ORIGIN) == 0
    for k in (0, 1):
        sortie = solution.uavs[0].sorties[k]
        data, items = _plan_items(tmp_path / "plan", f"uav1-s{k + 1}")
        home = float(problem.terrain.height_at(*sortie.flight[0, :2]))
        assert data["mission"]["plannedHomePosition"][2] == home
        got = [i["params"][6] for i in items if i["command"] == 16]
        assert np.allclose(got, sortie.flight[:, 2] - home)
    second = solution.uavs[0].sorties[1].flight[0, :2]
    launch = solution.uavs[0].sorties[0].flight[0, :2]
    assert not np.array_equal(second, launch)


# --------------------------------------------------------------------------------------------
# The no-fly area: the .plan's geofence and no-fly.geojson (issue 15)

def test_the_geofence_holds_every_exposed_node_and_no_flight_vertex(tmp_path):
    from matplotlib.path import Path as MplPath

    from tcover.planner.nofly import nofly_mask

    instance, solution = _mission(tmp_path, "utm")
    assert _export(instance, solution, "plan", tmp_path / "plan") == 0
    problem = build_problem(read_instance(instance), uavs=2)
    terrain = problem.terrain
    mask = nofly_mask(problem)
    assert mask.any() and problem.exposure.flyable.any()
    data, items = _plan_items(tmp_path / "plan")
    fence = data["geoFence"]["polygons"]
    gj = json.loads((tmp_path / "plan" / "no-fly.geojson").read_text())
    assert len(gj["features"]) == len(fence) > 0
    for feature, polygon in zip(gj["features"], fence, strict=True):  # the same polygons
        ring = feature["geometry"]["coordinates"][0]
        assert feature["geometry"]["type"] == "Polygon" and ring[0] == ring[-1]
        assert [[lat, lon] for lon, lat in ring[:-1]] == polygon["polygon"]
        assert feature["properties"]["inclusion"] is False
        assert feature["properties"]["tolerance_m"] <= 25.0  # one cell by default
        x, y = np.array(ring).T
        assert np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) > 0  # RFC 7946: CCW
    paths = [MplPath([(lon, lat) for lat, lon in p["polygon"]]) for p in fence]

    def inside(lonlat):
        return np.any([p.contains_points(lonlat) for p in paths], axis=0)

    ii, jj = np.nonzero(mask)  # every no-fly node, placed on the Earth
    lon, lat = terrain.georef.to_lonlat(terrain.x0 + jj * terrain.dx, terrain.y0 + ii * terrain.dy)
    assert inside(np.column_stack([lon, lat])).all()
    # it may take in hidden ground these missions do not fly over, never their flights
    from tcover.planner.nofly import flights_crossing

    for k in (1, 2):  # the flight vertices, take-off and landing of every mission, and the
        _, items = _plan_items(tmp_path / "plan", f"uav{k}")  # segments between them
        points = np.array([(i["params"][5], i["params"][4]) for i in items
                           if i["command"] in (16, 21, 22)])
        assert not inside(points).any()
        segments = (points[:-1], points[1:])
        rings = [np.array([(lon, lat) for lat, lon in p["polygon"]]) for p in fence]
        assert sum(flights_crossing(ring, segments) for ring in rings) == 0


def test_no_fence_and_existing_no_fly_files(tmp_path, capsys):
    instance, solution = _mission(tmp_path, "utm")
    assert _export(instance, solution, "plan", tmp_path / "a", "--no-fence") == 0
    data, _ = _plan_items(tmp_path / "a")
    assert data["geoFence"]["polygons"] == [] and not (tmp_path / "a" / "no-fly.geojson").exists()
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "no-fly.geojson").write_text("mine")
    assert _export(instance, solution, "plan", tmp_path / "b") == 2
    assert "no-fly.geojson: already exists" in capsys.readouterr().err
    assert (tmp_path / "b" / "no-fly.geojson").read_text() == "mine"
    assert not (tmp_path / "b" / "uav1.plan").exists()
    assert _export(instance, solution, "geojson", tmp_path / "c", "--fence-tolerance", "0") == 0
    out = capsys.readouterr().out
    assert "no-fly: " in out and "tolerance 0 m" in out
    raw = json.loads((tmp_path / "c" / "no-fly.geojson").read_text())["features"]
    assert _export(instance, solution, "plan", tmp_path / "d") == 0  # one cell, or more to fit
    simple = json.loads((tmp_path / "d" / "uav1.plan").read_text())["geoFence"]["polygons"]
    assert sum(map(len, (p["polygon"] for p in simple))) <= 63  # what PX4 stores
    assert sum(map(len, (p["polygon"] for p in simple))) < sum(
        f["properties"]["vertices"] for f in raw)


# --------------------------------------------------------------------------------------------
# What autopilots store (issue 20): mission items and geofence vertices

DEMO_INSTANCE = str(ROOT / "instances" / "demo.json")


@pytest.fixture(scope="module")
def demo_plan(tmp_path_factory):
    path = tmp_path_factory.mktemp("demo-plan") / "demo.solution.json"
    assert main(["solve", DEMO_INSTANCE, "--solver", "pdv", "-o", str(path), "--quiet"]) == 0
    return path


def test_missions_beyond_what_the_autopilot_stores_are_warned_one_line_each(
        demo_plan, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("tcover.planner.export.ITEM_LIMITS", {"px4": 20, "ardupilot": 50})
    demo = ["export", DEMO_INSTANCE, str(demo_plan), "--origin=14,46", "--no-fence"]
    assert main(demo + ["--format", "plan", "-o", str(tmp_path / "a")]) == 0
    out, err = capsys.readouterr()
    items = {line.split()[0]: int(line.split()[1]) for line in out.splitlines()
             if line.split()[0].endswith(".plan")}
    over = {Path(k).stem: n for k, n in items.items() if n > 20}
    warnings = [line for line in err.splitlines() if line.startswith("tcover: warning: ")]
    assert len(over) >= 1 and len(warnings) == len(over)  # one line per mission, each named
    for (name, n), line in zip(sorted(over.items()), sorted(warnings), strict=True):
        assert line == (f"tcover: warning: {name} has {n} mission items; PX4 stores 20, "
                        "ArduPilot (Copter on a Pixhawk) 50 (--simplify replaces runs of "
                        "vertices by hidden chords, --max-items N refuses or simplifies to fit)")
    # a known firmware: its own limit; --max-items: its own refusal, no warning
    assert main(demo + ["--format", "waypoints", "-o", str(tmp_path / "b"),
                        "--firmware", "ardupilot"]) == 0
    err = capsys.readouterr().err
    assert all("ArduPilot stores 50 (" in line for line in err.splitlines() if "warning" in line)
    assert main(demo + ["--format", "geojson", "-o", str(tmp_path / "c"),
                        "--max-items", "10000"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_the_real_limits_are_pxs_500_and_copters_718_commands_less_home():
    from tcover.planner.export import ITEM_LIMITS
    from tcover.planner.nofly import FENCE_LIMITS

    assert ITEM_LIMITS == {"px4": 500, "ardupilot": 717}
    assert FENCE_LIMITS == {"px4": 63, "ardupilot": 560}


def test_a_plans_geofence_fits_the_firmware_or_is_refused(tmp_path, capsys, monkeypatch):
    instance, solution = _mission(tmp_path, "utm")
    raw = ["--fence-tolerance", "0"]
    assert _export(instance, solution, "geojson", tmp_path / "g", *raw) == 0
    vertices = sum(f["properties"]["vertices"] for f in json.loads(
        (tmp_path / "g" / "no-fly.geojson").read_text())["features"])
    assert vertices > 63  # unsimplified, more than PX4 stores
    capsys.readouterr()
    assert _export(instance, solution, "plan", tmp_path / "p", *raw) == 2
    err = capsys.readouterr().err
    assert err == (f"tcover: error: --fence-tolerance: the geofence needs {vertices} vertices "
                   f"in 2 polygons simplified to 0 m, and PX4 stores 63 fence vertices; give a "
                   "larger --fence-tolerance or --no-fence\n")
    assert not (tmp_path / "p").exists()
    # the default tolerance is simplified further until the fence fits, for either firmware
    for firmware in ("px4", "ardupilot", "generic"):
        assert _export(instance, solution, "plan", tmp_path / firmware, "--firmware",
                       firmware) == 0
        fence = json.loads((tmp_path / firmware / "uav1.plan").read_text())["geoFence"]
        sizes = [len(p["polygon"]) for p in fence["polygons"]]
        assert sum(sizes) <= 63 and 5 + sum(2 + 8 * n for n in sizes) <= 560
    # three vertices a polygon at the least: a fence no tolerance fits is refused at once
    monkeypatch.setattr("tcover.planner.nofly.FENCE_LIMITS", {"px4": 5, "ardupilot": 560})
    capsys.readouterr()
    assert _export(instance, solution, "plan", tmp_path / "q") == 2
    err = capsys.readouterr().err
    assert err.startswith("tcover: error: --fence-tolerance: the geofence's 2 no-fly polygons "
                          "need at least three vertices each (")
    assert err.endswith("and PX4 stores 5 fence vertices; export with --no-fence (or --format "
                        "geojson for the no-fly map)\n")
    assert not (tmp_path / "q").exists()


def test_the_vertical_datum_is_refused_unless_altitudes_are_above_sea_level(tmp_path, capsys):
    instance, solution = _mission(tmp_path, "utm")
    for altitude in ("relative", "terrain"):
        assert _export(instance, solution, "geojson", tmp_path / altitude, "--altitude",
                       altitude, "--vertical-datum", "EGM96") == 2
        assert capsys.readouterr().err == (
            f"tcover: error: --vertical-datum: only --altitude amsl uses the DEM's vertical "
            f"datum; --altitude {altitude} heights are differences of the DEM's own heights, "
            "whatever its datum: drop --vertical-datum or add --altitude amsl\n")
        assert not (tmp_path / altitude).exists()


def test_a_robust_instance_is_made_solved_verified_and_exported(tmp_path, capsys):
    crs, transform = CRS["utm"]
    heights = generate_heights("hills", ROWS, COLS, relief=40, seed=3).astype(np.float32) + 900
    dem = tmp_path / "utm.tif"
    with rasterio.open(dem, "w", driver="GTiff", width=COLS, height=ROWS, count=1,
                       dtype="float32", crs=rasterio.crs.CRS.from_user_input(crs),
                       transform=transform) as dst:
        dst.write(heights, 1)
    path, solution = tmp_path / "robust.json", tmp_path / "robust.solution.json"
    assert main(["make-instance", str(dem), "-o", str(path), "--uavs", "2", "--clearance", "3",
                 "--max-agl", "60", "--margin", "1", "--sensor-range", "200", "--frame", "crs",
                 "--outpost=500100,5149800,3", "--outpost-error", "20", "--mast-error", "1",
                 "--dem-error", "1", "--navigation-error", "2,1", "--quiet"]) == 0
    instance = read_instance(path)
    assert instance.outposts[0].position_error == 20 and instance.outposts[0].mast_error == 1
    assert instance.terrain.vertical_error == 1
    assert (instance.flight.navigation_error.horizontal,
            instance.flight.navigation_error.vertical) == (2, 1)
    assert main(["solve", str(path), "--solver", "pdv", "-o", str(solution), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["verify", str(path), str(solution)]) == 0
    assert "in every world within outposts within 20 m" in capsys.readouterr().out
    for altitude, extra in (("relative", []), ("terrain", ["--firmware", "ardupilot"])):
        out = tmp_path / f"missions-{altitude}"
        assert _export(path, solution, "plan", out, "--altitude", altitude, *extra) == 0
        assert list(out.glob("uav*.plan"))
