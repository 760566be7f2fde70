"""``tcover make-instance`` and ``tcover exposure`` on GeoTIFFs the tests write: ``utm``
(EPSG:32633, 25 m cells) and ``geo`` (EPSG:4326, 1 arc-second cells), 20 × 24 hills."""

from __future__ import annotations

import json

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
from pyproj import Transformer  # noqa: E402
from rasterio.transform import Affine  # noqa: E402

from tcover.cli import main  # noqa: E402
from tcover.formats.instance import read_instance  # noqa: E402
from tcover.model.exposure import compute_exposure  # noqa: E402
from tcover.model.generate import generate_heights  # noqa: E402
from tcover.model.terrain import load_terrain  # noqa: E402

ROWS, COLS = 20, 24
ARCSEC = 1 / 3600


def _dem(tmp_path, crs, transform, name):
    heights = generate_heights("hills", ROWS, COLS, relief=40, seed=3).astype(np.float32)
    path = tmp_path / "dem" / name
    path.parent.mkdir(exist_ok=True)
    with rasterio.open(path, "w", driver="GTiff", width=COLS, height=ROWS, count=1,
                       dtype="float32", crs=crs, transform=transform) as dst:
        dst.write(heights, 1)
    return path


@pytest.fixture
def utm(tmp_path):
    return _dem(tmp_path, "EPSG:32633", Affine(25, 0, 500000, 0, -25, 5150000), "utm.tif")


@pytest.fixture
def geo(tmp_path):
    return _dem(tmp_path, "EPSG:4326", Affine(ARCSEC, 0, 14.0, 0, -ARCSEC, 46.51), "geo.tif")


def test_lonlat_outposts_land_on_the_right_metres(utm, tmp_path):
    lon, lat = Transformer.from_crs("EPSG:32633", "EPSG:4326", always_xy=True).transform(
        500200.0, 5149800.0)
    out = tmp_path / "inst" / "utm.json"
    out.parent.mkdir()
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "2",
                 f"--outpost={lon},{lat},5,300", "--sensor-range", "150", "--cones"]) == 0
    data = json.loads(out.read_text())
    assert data["terrain"] == {"file": "../dem/utm.tif"}  # relative to the instance
    (outpost,) = data["outposts"]
    assert outpost["x"] == pytest.approx(500200, abs=1e-3)
    assert outpost["y"] == pytest.approx(5149800, abs=1e-3)
    assert outpost["mast"] == 5 and outpost["range"] == 300
    instance = read_instance(out)
    assert instance.uavs == 2 and instance.sensor.cones is not None
    assert instance.sensor.range == 150


def test_outposts_in_the_dems_own_coordinates(geo, tmp_path):
    out = tmp_path / "geo.json"
    assert main(["make-instance", str(geo), "-o", str(out), "--uavs", "1", "--frame", "crs",
                 "--outpost", "14.0010,46.5050,5"]) == 0
    terrain = load_terrain(read_instance(out).terrain, out.parent)
    (outpost,) = json.loads(out.read_text())["outposts"]
    lon, lat = terrain.georef.to_lonlat(outpost["x"], outpost["y"])
    assert lon == pytest.approx(14.0010, abs=1e-7) and lat == pytest.approx(46.5050, abs=1e-7)


@pytest.mark.parametrize("args, message", [
    (["--outpost=13.0,46.5,5"], "--outpost 1: (13.0, 46.5, 5) lies outside"),
    (["--outpost", "14.001,46.505"], "--outpost: expected 3 or 4 finite numbers"),
    (["--outpost", "a,b,c"], "--outpost: expected numbers"),
])
def test_bad_outposts_are_refused_with_one_line(geo, tmp_path, capsys, args, message):
    out = tmp_path / "bad.json"
    assert main(["make-instance", str(geo), "-o", str(out), "--uavs", "1", *args]) == 2
    err = capsys.readouterr().err
    assert message.split(" (")[0] in err and err.count("\n") == 1 and not out.exists()


def test_a_dem_without_crs_cannot_take_lonlat(tmp_path, capsys):
    np.save(tmp_path / "h.npy", np.zeros((5, 5)))
    out = tmp_path / "h.json"
    assert main(["make-instance", str(tmp_path / "h.npy"), "-o", str(out), "--uavs", "1",
                 "--cell-size", "10", "--outpost", "1,1,5"]) == 2
    assert "no CRS" in capsys.readouterr().err
    assert main(["make-instance", str(tmp_path / "h.npy"), "-o", str(out), "--uavs", "1",
                 "--cell-size", "10", "--frame", "crs", "--outpost", "20,20,5"]) == 0
    assert json.loads(out.read_text())["outposts"][0]["x"] == 20


def test_exposure_raster_is_georeferenced_and_matches_the_model(utm, tmp_path):
    inst = tmp_path / "utm.json"
    assert main(["make-instance", str(utm), "-o", str(inst), "--uavs", "1", "--frame", "crs",
                 "--outpost", "500200,5149800,5"]) == 0
    out = tmp_path / "ceiling.tif"
    assert main(["exposure", str(inst), "-o", str(out)]) == 0
    instance = read_instance(inst)
    terrain = load_terrain(instance.terrain, instance.base_dir)
    expected = compute_exposure(terrain, instance.outposts, instance.flight).exposure_ceiling
    with rasterio.open(out) as src, rasterio.open(utm) as dem:
        assert src.crs == dem.crs and src.transform == dem.transform
        band = src.read(1)
    assert np.allclose(band[::-1], expected.astype(np.float32), equal_nan=True)
    assert np.isfinite(band).any() and np.isinf(band).sum() == np.isinf(expected).sum()
    assert main(["exposure", str(inst), "-o", str(out)]) == 2  # kept without --overwrite
    npy = tmp_path / "agl.npy"
    assert main(["exposure", str(inst), "-o", str(npy), "--layer", "hidden-agl"]) == 0
    assert np.allclose(np.load(npy), expected - terrain.heights, equal_nan=True)


def _sparse(path, rows, cols):
    """A valid GeoTIFF of ``rows × cols`` cells with no tile written (tiny on disk)."""
    with rasterio.open(path, "w", driver="GTiff", width=cols, height=rows, count=1,
                       dtype="float32", crs="EPSG:32633", tiled=True, sparse_ok=True,
                       transform=Affine(10, 0, 500000, 0, -10, 6000000)):
        pass
    return path


def test_a_dem_too_large_for_memory_is_refused_from_its_header(tmp_path, capsys, monkeypatch):
    from tcover.errors import InputError
    from tcover.planner.make_instance import make_instance

    dem = _sparse(tmp_path / "sparse.tif", 100_000, 100_000)
    read = []
    monkeypatch.setattr("tcover.model.terrain.read_geotiff", lambda path: read.append(path))
    with pytest.raises(InputError, match=r"sparse\.tif: a 100000×100000 grid needs about"):
        make_instance(dem, tmp_path / "out.json", uavs=1, outposts=[], frame="crs")
    assert read == []  # never read, let alone allocated


def test_the_output_is_checked_before_the_dem_is_opened(tmp_path, capsys):
    import os

    os.mkfifo(tmp_path / "dem.npy")  # opening it would block
    (tmp_path / "out.json").mkdir()
    assert main(["make-instance", str(tmp_path / "dem.npy"), "-o", str(tmp_path / "out.json"),
                 "--uavs", "1", "--cell-size", "10"]) == 2
    assert capsys.readouterr().err.strip() == (f"tcover: error: {tmp_path / 'out.json'}: is a "
                                               "folder; give a file name")
    assert main(["make-instance", str(tmp_path / "dem.npy"), "-o", str(tmp_path / "x.json"),
                 "--uavs", "1", "--cell-size", "10"]) == 2
    assert capsys.readouterr().err.strip() == (f"tcover: error: {tmp_path / 'dem.npy'}: is a FIFO, "
                                               "not a regular file")


@pytest.mark.parametrize("args, message", [
    (["--uavs", "10000000"], "uavs: must be at most 1000, got 10000000"),
    (["--uavs", "1", "--max-agl", "1e308"], "flight.max_agl: must be at most 10000 m, got 1e+308"),
    (["--uavs", "1", "--clearance", "inf"], "argument --clearance: must be finite, got inf"),
    (["--uavs", "1", "--cell-size", "5e-324"],
     "terrain.cell_size[0]: must be at least 0.001 m, got 4.94066e-324"),
    (["--uavs", "1", "--stride", "1" + "0" * 20],
     "candidates.stride: must be at most 100000, got 1.00e+20"),
])
def test_options_outside_the_instance_ranges_are_refused(args, message, tmp_path, capsys):
    np.save(tmp_path / "h.npy", np.zeros((5, 5)))
    out = tmp_path / "h.json"
    extra = [] if "--cell-size" in args else ["--cell-size", "10"]
    assert main(["make-instance", str(tmp_path / "h.npy"), "-o", str(out), "--frame", "crs",
                 *extra, *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and not out.exists()


# --------------------------------------------------------------------------------------------
# Fleet sections (docs/design.md §14)

FLEET_OPTIONS = ["--cruise", "12", "--climb", "4", "--descent", "3", "--capture", "2",
                 "--endurance", "1500", "--return", "--sorties", "6", "--turnaround", "300",
                 "--objective", "makespan"]


def test_launch_sites_round_trip_and_the_fleet_keys_are_written(geo, tmp_path):
    out = tmp_path / "fleet.json"
    assert main(["make-instance", str(geo), "-o", str(out), "--uavs", "3",
                 "--launch=14.0031,46.5047", *FLEET_OPTIONS]) == 0
    data = json.loads(out.read_text())
    assert data["fleet"] == {"speed": {"cruise": 12, "climb": 4, "descent": 3, "capture": 2},
                             "launch": data["fleet"]["launch"], "return": True,
                             "endurance": 1500, "sorties": 6, "turnaround": 300,
                             "objective": "makespan"}
    instance = read_instance(out)
    fleet = instance.fleet
    assert fleet.shared_launch and fleet.launch_sites(3) == fleet.launch * 3
    terrain = load_terrain(instance.terrain, out.parent)
    lon, lat = terrain.georef.to_lonlat(*fleet.launch[0])
    assert lon == pytest.approx(14.0031, abs=1e-7) and lat == pytest.approx(46.5047, abs=1e-7)
    assert (fleet.speed.cruise, fleet.speed.climb, fleet.speed.descent, fleet.speed.capture) == \
        (12, 4, 3, 2)
    assert (fleet.return_to_launch, fleet.endurance, fleet.sorties, fleet.turnaround,
            fleet.objective, fleet.max_length) == (True, 1500, 6, 300, "makespan", None)
    from tcover.model.problem import build_problem

    problem = build_problem(instance)  # the site is flyable: the model builds
    assert len(set(problem.start_nodes.tolist())) == 1


def test_one_launch_site_per_uav_in_the_dems_own_coordinates(utm, tmp_path):
    out = tmp_path / "two.json"
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "2", "--frame", "crs",
                 "--launch", "500100,5149700", "--launch", "500300,5149900",
                 "--max-length", "2000"]) == 0
    fleet = read_instance(out).fleet
    assert not fleet.shared_launch and fleet.launch == ((500100, 5149700), (500300, 5149900))
    assert fleet.max_length == 2000 and fleet.endurance is None and fleet.sorties == 1
    assert json.loads(out.read_text())["fleet"] == {
        "launch": [[500100, 5149700], [500300, 5149900]], "max_length": 2000}


def test_without_fleet_options_there_is_no_fleet_section(geo, tmp_path):
    out = tmp_path / "plain.json"
    assert main(["make-instance", str(geo), "-o", str(out), "--uavs", "1"]) == 0
    assert "fleet" not in json.loads(out.read_text()) and read_instance(out).fleet is None


@pytest.mark.parametrize("args, message", [
    (["--launch=13.0,46.5"], "--launch: (13.0, 46.5) lies outside the DEM"),
    (["--launch=14.001"], "--launch: expected 2 finite numbers"),
    (["--launch=14.0031,46.5047", "--launch=14.0032,46.5047"],
     "fleet.launch: has 2 sites but uavs is 3"),
    (["--launch=14.0031,46.5047", "--cruise", "0"], "fleet.speed.cruise: must be positive"),
    (["--sorties", "0"], "fleet.sorties: must be at least 1"),
    (["--endurance", "-5"], "fleet.endurance: must be positive"),
    (["--reserve", "60"], "fleet.reserve: is endurance kept in hand, so it needs "
                          "fleet.endurance"),
    (["--endurance", "600", "--reserve", "600"], "fleet.reserve: 600 s leaves nothing"),
    (["--outpost=14.0031,46.5047,5", "--launch=14.0031,46.5047"],
     "--launch: the node nearest"),  # on the outpost: in its view
])
def test_bad_fleet_options_are_refused_naming_the_key(geo, tmp_path, capsys, args, message):
    out = tmp_path / "bad.json"
    assert main(["make-instance", str(geo), "-o", str(out), "--uavs", "3", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and not out.exists()


def test_make_instance_says_what_it_built(utm, tmp_path, capsys):
    from tcover.model.problem import build_problem

    out = tmp_path / "utm.json"
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "1", "--frame", "crs",
                 "--outpost=500200,5149800,5", "--launch=500100,5149600"]) == 0
    captured = capsys.readouterr()
    assert captured.out == f"wrote {out}\n"
    instance = read_instance(out)
    terrain = load_terrain(instance.terrain, out.parent)
    problem = build_problem(instance)
    lon, lat = terrain.georef.to_lonlat(500200.0, 5149800.0)
    ground = float(terrain.height_at(500200.0, 5149800.0))
    lines = captured.err.splitlines()
    assert lines[0] == ("tcover: utm: 20 × 24 nodes (480 valid), cells 25 × 25 m, CRS WGS 84 "
                        "/ UTM zone 33N (projected)")
    assert lines[1] == (f"tcover: outpost 1 at (500200.0, 5149800.0) m = lon {float(lon):.6f}, "
                        f"lat {float(lat):.6f}, ground {ground:.1f} m, mast 5 m")
    assert lines[2].startswith("tcover: launch site 1 at (500100.0, 5149600.0) m = lon ")
    cov = problem.coverage
    assert lines[3] == (f"tcover: {problem.candidates.count:,} candidate viewpoints (stride 1); "
                        f"|S_c| = {cov.n_coverable:,} of 480 targets "
                        f"({cov.n_coverable / 480:.1%})")
    # --quiet: only the file written
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "1", "--frame", "crs",
                 "--outpost=500200,5149800,5", "--overwrite", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == f"wrote {out}\n"


def test_make_instance_on_a_large_grid_says_how_to_get_s_c(geo, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("tcover.cli.make_instance.MAKE_INSTANCE_BUILD_NODES", 100)  # 20 × 24 is "large"
    monkeypatch.setattr("tcover.cli.make_instance.build_problem", lambda *a, **k: pytest.fail("built"))
    out = tmp_path / "geo.json"
    assert main(["make-instance", str(geo), "-o", str(out), "--uavs", "1", "--stride", "3",
                 "--max-candidates", "50", "--outpost=14.003,46.505,5"]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("tcover: geo: 20 × 24 nodes (480 valid), cells ")
    assert lines[0].endswith(" m, CRS WGS 84 (geographic)")
    assert lines[1].startswith("tcover: outpost 1 at (") and "lon 14.003000, lat 46.505000" \
        in lines[1]
    assert lines[2] == (f"tcover: candidates: stride 3, at most 50; |S_c| needs the model built: "
                        f"tcover info {out}")


def test_outside_a_projected_dem_gives_its_extent_in_lonlat_and_in_its_crs(utm, tmp_path,
                                                                           capsys):
    out = tmp_path / "bad.json"
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "1",
                 "--outpost=15.0,46.4,5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tcover: error: --outpost 1: (15.0, 46.4) lies outside the DEM, "
                          "which spans lon 15.0001") and "(WGS 84)\n" in err
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "1", "--frame", "crs",
                 "--outpost=5149800,500200,5"]) == 2
    assert capsys.readouterr().err == (
        "tcover: error: --outpost 1: (5149800.0, 500200.0) lies outside the DEM, which spans "
        "x 500012.5..500587.5, y 5149512.5..5149987.5 in its CRS (WGS 84 / UTM zone 33N); "
        "swapped? (500200.0, 5149800.0) is inside: write the x (easting) first\n")
    assert not out.exists()


def test_a_fleet_solve_would_refuse_is_refused_before_the_instance_is_written(utm, tmp_path,
                                                                             capsys):
    """The limits are checked as solve checks them (the build's check_reach), so an instance
    make-instance writes is one solve accepts."""
    out = tmp_path / "short.json"
    site = ["--frame", "crs", "--outpost=500200,5149800,5", "--launch=500100,5149600"]
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "1", *site,
                 "--endurance", "10"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tcover: error: --endurance: 10 s is shorter than any flight from "
                          "the launch site to a viewpoint (the quickest takes ")
    assert err.count("\n") == 1 and not out.exists()
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "1", *site,
                 "--endurance", "600", "--reserve", "590"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tcover: error: --reserve: 590 s leaves 10 s of fleet.endurance "
                          "600 s, which is shorter than any flight from the launch site")
    # what it accepts, solve accepts
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "1", *site,
                 "--endurance", "600", "--reserve", "120", "--quiet"]) == 0
    assert json.loads(out.read_text())["fleet"]["reserve"] == 120
    assert main(["solve", str(out), "--solver", "pdv", "--quiet"]) == 0


def test_a_large_grids_fleet_is_checked_against_a_bound_and_says_so(utm, tmp_path, capsys,
                                                                     monkeypatch):
    monkeypatch.setattr("tcover.cli.make_instance.MAKE_INSTANCE_BUILD_NODES", 100)
    monkeypatch.setattr("tcover.cli.make_instance.build_problem",
                        lambda *a, **k: pytest.fail("built"))
    out = tmp_path / "large.json"
    site = ["--frame", "crs", "--outpost=500200,5149800,5", "--launch=500100,5149600",
            "--clearance", "12", "--climb", "3", "--descent", "2", "--capture", "1"]
    # no sortie beats 12 m up at 3 m/s, one capture and 12 m down at 2 m/s: 4 + 1 + 6 s
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "1", *site,
                 "--endurance", "10.5"]) == 2
    assert capsys.readouterr().err == (
        "tcover: error: --endurance: 10.5 s is shorter than any sortie: the climb to the "
        "clearance (12 m at 3 m/s), one capture (1 s) and the descent (2 m/s) take 11.0 s\n")
    assert not out.exists()
    assert main(["make-instance", str(utm), "-o", str(out), "--uavs", "1", *site,
                 "--endurance", "11"]) == 0
    assert capsys.readouterr().err.splitlines()[-1] == (
        "tcover: fleet limits checked against a bound only (the grid has 480 nodes, more than "
        "100): every sortie takes at least 11.0 s; solve checks that one reaches a viewpoint")


def test_a_camera_is_written_and_bad_values_are_refused(geo, tmp_path, capsys):
    out = tmp_path / "camera.json"
    assert main(["make-instance", str(geo), "-o", str(out), "--uavs", "1", "--camera",
                 "71.6,56.8,-90,35,1.5", "--quiet"]) == 0
    assert json.loads(out.read_text())["sensor"]["camera"] == {
        "hfov": 71.6, "vfov": 56.8, "pitch": [-90, 35], "photo_time": 1.5}
    assert read_instance(out).sensor.camera.pitch == (-90.0, 35.0)
    short = tmp_path / "short.json"
    assert main(["make-instance", str(geo), "-o", str(short), "--uavs", "1", "--camera",
                 "70,50", "--quiet"]) == 0
    assert json.loads(short.read_text())["sensor"]["camera"] == {"hfov": 70, "vfov": 50}
    for value, message in (("70", "--camera: expected 2 or 4 or 5 finite numbers"),
                           ("70,0", "sensor.camera.vfov: must be positive")):
        bad = tmp_path / "bad.json"
        assert main(["make-instance", str(geo), "-o", str(bad), "--uavs", "1", "--camera",
                     value]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1 and not bad.exists()
