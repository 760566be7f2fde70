"""Loading terrains from every source, nodata, orientation and the metre frame."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from conftest import make_terrain
from tcover.errors import InputError
from tcover.formats.instance import parse_instance
from tcover.model.terrain import fill_nodata, load_terrain, parse_asc, terrain_shape

ASC_CORNER = """ncols 3
nrows 2
xllcorner 100
yllcorner 200
cellsize 10
NODATA_value -9999
1 2 3
4 -9999 6
"""

ASC_CENTER = """NCOLS 3
NROWS 2
XLLCENTER 105
YLLCENTER 205
DX 10
DY 20
1 2 3
4 5 6
"""


def _spec(tmp_path, terrain: dict):
    inst = parse_instance(json.dumps({"format": "tcover-instance/1", "uavs": 1,
                                      "terrain": terrain}), base_dir=tmp_path)
    return inst.terrain


def test_asc_with_corner_origin_and_nodata_is_flipped_north_up(tmp_path):
    (tmp_path / "dem.asc").write_text(ASC_CORNER)
    terrain = load_terrain(_spec(tmp_path, {"file": "dem.asc"}), tmp_path)
    # The file lists its northern row first; row 0 of the terrain is the southern one.
    np.testing.assert_array_equal(terrain.valid, [[True, False, True], [True, True, True]])
    assert terrain.heights[0, 0] == 4 and terrain.heights[1, 2] == 3
    assert (terrain.x0, terrain.y0, terrain.dx, terrain.dy) == (105, 205, 10, 10)
    assert terrain_shape(_spec(tmp_path, {"file": "dem.asc"}), tmp_path) == (2, 3)


def test_asc_with_centre_origin_no_nodata_and_non_square_cells(tmp_path):
    (tmp_path / "dem.asc").write_text(ASC_CENTER)
    terrain = load_terrain(_spec(tmp_path, {"file": "dem.asc"}), tmp_path)
    assert terrain.valid.all()
    assert (terrain.x0, terrain.y0, terrain.dx, terrain.dy) == (105, 205, 10, 20)
    np.testing.assert_array_equal(terrain.heights, [[4, 5, 6], [1, 2, 3]])


def test_asc_with_a_prj_sidecar_in_degrees_gets_metres_and_a_georeference(tmp_path):
    pytest.importorskip("pyproj")
    from pyproj import CRS

    text = ASC_CORNER.replace("cellsize 10", "cellsize 0.001").replace(
        "xllcorner 100", "xllcorner 8.5").replace("yllcorner 200", "yllcorner 47.4")
    assert "0.001" in text and "8.5" in text
    (tmp_path / "dem.asc").write_text(text)
    (tmp_path / "dem.prj").write_text(CRS("EPSG:4326").to_wkt("WKT1_ESRI"))
    terrain = load_terrain(_spec(tmp_path, {"file": "dem.asc"}), tmp_path)
    assert terrain.georef.kind == "geographic"
    assert 74 < terrain.dx < 76 and 111 < terrain.dy < 112  # metres per 0.001° at 47.4°N
    lon, lat = terrain.georef.to_lonlat(0, 0)
    assert lon == pytest.approx(8.5005) and lat == pytest.approx(47.4005)


def test_instance_values_override_the_asc_header(tmp_path):
    (tmp_path / "dem.asc").write_text(ASC_CENTER)
    terrain = load_terrain(_spec(tmp_path, {"file": "dem.asc", "cell_size": [3, 4],
                                            "origin": [0, 0]}), tmp_path)
    assert (terrain.x0, terrain.y0, terrain.dx, terrain.dy) == (0, 0, 3, 4)


def test_asc_header_errors_name_the_problem():
    with pytest.raises(InputError, match="header lacks cellsize"):
        parse_asc("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\n1 2 3 4\n")
    with pytest.raises(InputError, match="grid values must all be numbers"):
        parse_asc("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 x\n")


def test_npy_and_npz_files_load_relative_to_the_instance(tmp_path):
    heights = np.arange(12.0).reshape(3, 4)
    np.save(tmp_path / "dem.npy", heights)
    np.savez(tmp_path / "one.npz", heights)
    np.savez(tmp_path / "many.npz", elevation=heights, dx=np.float64(1.0))
    np.savez(tmp_path / "other.npz", a=heights, b=heights)
    for name in ("dem.npy", "one.npz", "many.npz"):
        terrain = load_terrain(_spec(tmp_path, {"file": name, "cell_size": 2}), tmp_path)
        np.testing.assert_array_equal(terrain.heights, heights)
    named = _spec(tmp_path, {"file": "other.npz", "array": "b", "cell_size": 2})
    assert terrain_shape(named, tmp_path) == (3, 4)
    np.testing.assert_array_equal(load_terrain(named, tmp_path).heights, heights)
    with pytest.raises(InputError, match="name the heights with 'array'"):
        load_terrain(_spec(tmp_path, {"file": "other.npz", "cell_size": 2}), tmp_path)
    with pytest.raises(InputError, match="no array 'c'"):
        load_terrain(_spec(tmp_path, {"file": "other.npz", "array": "c", "cell_size": 2}),
                     tmp_path)


def test_first_row_north_flips_arrays(tmp_path):
    heights = np.arange(6.0).reshape(2, 3)
    np.save(tmp_path / "dem.npy", heights)
    terrain = load_terrain(_spec(tmp_path, {"file": "dem.npy", "cell_size": 1,
                                            "first_row": "north"}), tmp_path)
    np.testing.assert_array_equal(terrain.heights, heights[::-1])


def test_nodata_value_masks_and_three_d_arrays_are_refused(tmp_path):
    np.save(tmp_path / "cube.npy", np.zeros((2, 2, 2)))
    with pytest.raises(InputError, match="2-D"):
        load_terrain(_spec(tmp_path, {"file": "cube.npy", "cell_size": 1}), tmp_path)
    terrain = load_terrain(_spec(tmp_path, {"heights": [[1, -1], [2, 3]], "cell_size": 1,
                                            "nodata": -1}), tmp_path)
    assert terrain.valid.sum() == 3
    with pytest.raises(InputError, match="every height is nodata"):
        load_terrain(_spec(tmp_path, {"heights": [[-1, -1], [-1, -1]], "cell_size": 1,
                                      "nodata": -1}), tmp_path)


def test_nodata_takes_the_highest_neighbouring_height_ring_by_ring():
    heights = np.array([[1.0, 2.0, 3.0, 4.0, 5.0]] * 5)
    valid = np.ones((5, 5), bool)
    valid[1:4, 1:4] = False  # a 3×3 hole
    filled = fill_nodata(np.where(valid, heights, np.nan), valid)
    np.testing.assert_array_equal(filled[valid], heights[valid])
    # The ring next to the rim takes its highest neighbour; the centre the highest of the ring.
    assert filled[2, 1] == 1.0 and filled[2, 3] == 5.0 and filled[1, 2] == 4.0
    assert filled[2, 2] == 5.0


def test_bilinear_heights_are_exact_on_nodes_and_linear_on_grid_lines():
    terrain = make_terrain([[0.0, 10.0], [20.0, 40.0]], dx=2.0, dy=4.0, x0=1.0, y0=1.0)
    assert terrain.height_at(1.0, 1.0) == 0.0 and terrain.height_at(3.0, 5.0) == 40.0
    assert terrain.height_at(2.0, 1.0) == pytest.approx(5.0)
    assert terrain.height_at(3.0, 3.0) == pytest.approx(25.0)
    assert terrain.height_at(2.0, 3.0) == pytest.approx(17.5)
    assert terrain.nearest_node(2.9, 4.0) == (1, 1)
    assert terrain.contains(3.0, 5.0) and not terrain.contains(3.1, 5.0)


# --------------------------------------------------------------------------------------------
# Hostile terrain files: refused naming the file and why, before anything large is allocated.

@pytest.mark.parametrize("value", ["4.5", "1e400", "inf", "nan", "0", "-3", "+4", "4_0", "٣"])
def test_asc_counts_must_be_positive_integers_written_as_such(value, tmp_path):
    text = ASC_CENTER.replace("NCOLS 3", f"NCOLS {value}")
    with pytest.raises(InputError, match=re.escape(f"header NCOLS must be a positive integer, got "
                                                   f"'{value}'")):
        parse_asc(text)
    (tmp_path / "dem.asc").write_text(text)
    with pytest.raises(InputError, match="header NCOLS must be a positive integer"):
        terrain_shape(_spec(tmp_path, {"file": "dem.asc"}), tmp_path)


def test_asc_header_numbers_must_be_finite_but_nodata_may_be_nan(tmp_path):
    with pytest.raises(InputError, match=r"header DX value '1e400' is not a finite number"):
        parse_asc(ASC_CENTER.replace("DX 10", "DX 1e400"))
    grid = parse_asc(ASC_CENTER.replace("DY 20", "DY 20\nNODATA_value nan"))
    assert np.isnan(grid.nodata)
    (tmp_path / "dem.asc").write_text(ASC_CENTER.replace("DX 10", "DX 5e-324"))
    with pytest.raises(InputError, match=r"terrain\.file \(dem\.asc\): the cell size is "
                       r"4\.94066e-324 × 20 m once in metres, outside 0\.001 to 100000 m"):
        load_terrain(_spec(tmp_path, {"file": "dem.asc"}), tmp_path)


def test_an_npz_member_that_is_not_an_npy_array_is_refused(tmp_path):
    import zipfile

    with zipfile.ZipFile(tmp_path / "dem.npz", "w") as archive:
        archive.writestr("heights.npy", b"")
        archive.writestr("notes.txt", "1 2 3 4")
    spec = _spec(tmp_path, {"file": "dem.npz", "array": "heights", "cell_size": 1})
    message = r"terrain\.file \(dem\.npz\): member 'notes\.txt' is not a \.npy array"
    with pytest.raises(InputError, match=message):
        terrain_shape(spec, tmp_path)
    with pytest.raises(InputError, match=message):
        load_terrain(spec, tmp_path)


def test_an_npy_header_is_read_without_mapping_or_reading_the_values(tmp_path, monkeypatch):
    with open(tmp_path / "big.npy", "wb") as handle:  # claims 80 GB, holds none of it
        np.lib.format.write_array_header_1_0(handle, {"descr": "<f8", "fortran_order": False,
                                                      "shape": (100_000, 100_000)})
    spec = _spec(tmp_path, {"file": "big.npy", "cell_size": 1})
    assert terrain_shape(spec, tmp_path) == (100_000, 100_000)
    # load_terrain alone (no build) still refuses it before reading a value
    monkeypatch.setattr("tcover.model.memory.available_memory", lambda: 8 * 2**30)
    with pytest.raises(InputError, match=r"^terrain: a 100000×100000 grid needs about 596\.0 GiB "
                       r"to load, more than the 8\.0 GiB available$"):
        load_terrain(spec, tmp_path)


def test_a_generated_grid_too_large_to_load_is_refused_before_it_is_generated(monkeypatch):
    monkeypatch.setattr("tcover.model.memory.available_memory", lambda: 2**30)
    spec = parse_instance(json.dumps({"format": "tcover-instance/1", "uavs": 1, "terrain": {
        "generator": {"family": "hills", "seed": 1, "rows": 10_000, "cols": 10_000},
        "cell_size": 1}})).terrain
    with pytest.raises(InputError, match=r"^terrain: a 10000×10000 grid needs about"):
        load_terrain(spec)


def test_a_zip_named_npy_is_not_read_as_an_archive(tmp_path):
    np.savez(tmp_path / "dem.npz", heights=np.zeros((3, 3)))
    (tmp_path / "dem.npz").rename(tmp_path / "dem.npy")
    with pytest.raises(InputError, match=r"terrain\.file"):
        load_terrain(_spec(tmp_path, {"file": "dem.npy", "cell_size": 1}), tmp_path)


def test_heights_in_a_file_beyond_the_sane_range_are_refused_but_nodata_markers_are_not(tmp_path):
    heights = np.zeros((3, 4))
    heights[2, 1] = 1e308
    np.save(tmp_path / "dem.npy", heights)
    with pytest.raises(InputError, match=r"terrain\.file \(dem\.npy\): heights must be within "
                       r"±100000 m; row 2, column 1 \(as stored\) is 1e\+308"):
        load_terrain(_spec(tmp_path, {"file": "dem.npy", "cell_size": 1}), tmp_path)
    with pytest.raises(InputError, match=r"row 2, column 1 \(as stored\)"):  # flipped on load
        load_terrain(_spec(tmp_path, {"file": "dem.npy", "cell_size": 1, "first_row": "north"}),
                     tmp_path)
    heights[2, 1] = -3.4028234663852886e38  # float32's lowest, a common nodata marker
    np.save(tmp_path / "dem.npy", heights)
    terrain = load_terrain(_spec(tmp_path, {"file": "dem.npy", "cell_size": 1,
                                            "nodata": -3.4028234663852886e38}), tmp_path)
    assert terrain.valid.sum() == 11


@pytest.mark.parametrize("make, why", [
    (lambda path: path.mkdir(), "is a folder, not a file"),
    (lambda path: path.symlink_to(path.name), "is a symlink loop"),
    (lambda path: path.symlink_to("elsewhere.npy"), "is a symlink to a missing file"),
    (lambda path: __import__("os").mkfifo(path), "is a FIFO, not a regular file"),
])
def test_a_terrain_file_that_is_not_a_regular_file_says_what_it_is(make, why, tmp_path):
    make(tmp_path / "dem.npy")
    spec = _spec(tmp_path, {"file": "dem.npy", "cell_size": 1})
    for read in (terrain_shape, load_terrain):
        with pytest.raises(InputError) as info:
            read(spec, tmp_path)
        assert str(info.value) == f"terrain.file: '{tmp_path / 'dem.npy'}': {why}"
