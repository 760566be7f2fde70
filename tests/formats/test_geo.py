"""GeoTIFF terrains and georeferences: orientation, cell sizes in metres, nodata, lon/lat.

Every test writes its own small rasters with rasterio: ``utm`` (EPSG:32633, 30 m cells) and
``geographic`` (EPSG:4326, 1 arc-second cells at 46.5°N), each 6 rows × 8 columns whose heights
encode their row and column (``100 * row_from_north + col``), with one nodata cell.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
from pyproj import Geod, Transformer  # noqa: E402
from rasterio.transform import Affine  # noqa: E402

from tcover.errors import InputError  # noqa: E402
from tcover.formats.geo import local_georeference, write_raster  # noqa: E402
from tcover.formats.instance import parse_instance  # noqa: E402
from tcover.model.terrain import load_terrain  # noqa: E402

ROWS, COLS = 6, 8
NODATA = -9999.0
ARCSEC = 1 / 3600


def _heights() -> np.ndarray:
    rows, cols = np.mgrid[0:ROWS, 0:COLS]
    heights = (100.0 * rows + cols).astype(np.float32)  # row 0 is the northern one, as stored
    heights[2, 3] = NODATA
    return heights


def _write(path, crs, transform, heights=None, nodata=NODATA):
    heights = _heights() if heights is None else heights
    with rasterio.open(path, "w", driver="GTiff", width=COLS, height=ROWS, count=1,
                       dtype="float32", crs=crs, transform=transform, nodata=nodata) as dst:
        dst.write(heights, 1)
    return path


@pytest.fixture
def utm(tmp_path):
    return _write(tmp_path / "utm.tif", "EPSG:32633", Affine(30, 0, 500000, 0, -30, 5150000))


@pytest.fixture
def geographic(tmp_path):
    return _write(tmp_path / "geo.tif", "EPSG:4326",
                  Affine(ARCSEC, 0, 14.0, 0, -ARCSEC, 46.5 + ROWS * ARCSEC))


def _terrain(path, **terrain):
    text = json.dumps({"format": "tcover-instance/1", "uavs": 1,
                       "terrain": {"file": path.name, **terrain}})
    instance = parse_instance(text, base_dir=path.parent)
    return load_terrain(instance.terrain, instance.base_dir)


def test_projected_geotiff_loads_south_first_with_its_cells_and_nodata(utm):
    t = _terrain(utm)
    assert t.shape == (ROWS, COLS) and (t.dx, t.dy) == (30, 30)
    # row 0 is the southern one: stored last (row 5 from the north)
    assert t.heights[0, 0] == 500 and t.heights[ROWS - 1, 0] == 0 and t.heights[0, 7] == 507
    assert not t.valid[ROWS - 1 - 2, 3] and t.valid.sum() == ROWS * COLS - 1
    # node (0, 0) is the centre of the south-west pixel, in the CRS's metres
    assert (t.x0, t.y0) == (500015, 5150000 - 6 * 30 + 15)
    assert t.georef.kind == "projected"


def test_projected_node_lonlat_matches_pyproj_on_the_pixel_centre(utm):
    t = _terrain(utm)
    with rasterio.open(utm) as src:
        x, y = src.xy(1, 6)  # stored row 1 from the north = row 4 from the south
    lon, lat = Transformer.from_crs("EPSG:32633", "EPSG:4326", always_xy=True).transform(x, y)
    got = t.georef.to_lonlat(t.x0 + 6 * t.dx, t.y0 + 4 * t.dy)
    assert got[0] == pytest.approx(lon, abs=1e-9) and got[1] == pytest.approx(lat, abs=1e-9)
    back = t.georef.from_lonlat(lon, lat)
    assert back[0] == pytest.approx(x, abs=1e-6) and back[1] == pytest.approx(y, abs=1e-6)


def test_geographic_geotiff_gets_metre_cells_that_differ_east_and_north(geographic):
    t = _terrain(geographic)
    geod = Geod(ellps="WGS84")
    lat_c = 46.5 + 0.5 * ARCSEC + (ROWS - 1) / 2 * ARCSEC
    assert t.dy == pytest.approx(geod.inv(14, lat_c - ARCSEC / 2, 14, lat_c + ARCSEC / 2)[2])
    lon_c = 14.0 + 0.5 * ARCSEC + (COLS - 1) / 2 * ARCSEC
    assert t.dx == pytest.approx(geod.inv(lon_c - ARCSEC / 2, lat_c, lon_c + ARCSEC / 2, lat_c)[2])
    # on the ellipsoid, N cos(lat) / M: within 0.5% of the spherical cos(lat)
    assert t.dx == pytest.approx(t.dy * math.cos(math.radians(lat_c)), rel=5e-3)
    assert t.dx < 0.7 * t.dy  # non-square: 21.3 m by 30.9 m
    assert (t.x0, t.y0) == (0, 0) and t.georef.kind == "geographic"
    assert t.heights[0, 0] == 500 and not t.valid[3, 3]


def test_geographic_nodes_map_to_their_pixel_centres_and_metres_within_half_a_metre(geographic):
    t = _terrain(geographic)
    with rasterio.open(geographic) as src:
        lon_sw, lat_sw = src.xy(ROWS - 1, 0)
        lon, lat = src.xy(0, COLS - 1)  # the north-east pixel: node (5, 7)
    got = t.georef.to_lonlat(7 * t.dx, 5 * t.dy)
    assert got[0] == pytest.approx(lon, abs=1e-9) and got[1] == pytest.approx(lat, abs=1e-9)
    geod = Geod(ellps="WGS84")
    east = geod.inv(lon_sw, lat, lon, lat)[2]  # along the node's own parallel
    north = geod.inv(lon, lat_sw, lon, lat)[2]
    assert abs(east - 7 * t.dx) < 0.5 and abs(north - 5 * t.dy) < 0.5


def test_instance_keys_the_geotiff_owns_are_refused(utm):
    for key, value in (("cell_size", 30), ("origin", [0, 0]), ("first_row", "north")):
        with pytest.raises(InputError, match=f"terrain.{key}.*GeoTIFF"):
            _terrain(utm, **{key: value})
    with pytest.raises(InputError, match="terrain.crs.*own CRS"):
        _terrain(utm, crs="EPSG:32633")


def test_a_rotated_raster_is_refused(tmp_path):
    path = _write(tmp_path / "rot.tif", "EPSG:32633", Affine(30, 5, 500000, 5, -30, 5150000))
    with pytest.raises(InputError, match="rotated"):
        _terrain(path)


def test_a_raster_without_crs_takes_the_instance_crs(tmp_path):
    path = _write(tmp_path / "plain.tif", None, Affine(30, 0, 500000, 0, -30, 5150000))
    assert _terrain(path).georef is None
    t = _terrain(path, crs="EPSG:32633")
    assert t.georef.kind == "projected" and t.x0 == 500015


def test_an_npy_grid_in_degrees_with_a_geographic_crs(tmp_path):
    np.save(tmp_path / "deg.npy", _heights()[::-1].astype(float))
    t = _terrain(tmp_path / "deg.npy", cell_size=ARCSEC, origin=[14.0, 46.5], crs="EPSG:4326",
                 nodata=NODATA)
    assert 20 < t.dx < 22 and 30 < t.dy < 31.5
    assert t.georef.to_lonlat(0, 0)[0] == pytest.approx(14.0)


def test_a_bad_crs_is_refused_with_its_key(tmp_path):
    np.save(tmp_path / "h.npy", np.zeros((3, 3)))
    with pytest.raises(InputError, match="terrain.crs"):
        _terrain(tmp_path / "h.npy", cell_size=1, crs="EPSG:nope")


def test_local_georeference_puts_the_frame_origin_at_the_given_point():
    ref = local_georeference(8.5, 47.4)
    lon, lat = ref.to_lonlat(0.0, 0.0)
    assert lon == pytest.approx(8.5, abs=1e-12) and lat == pytest.approx(47.4, abs=1e-12)
    lon, lat = ref.to_lonlat(1000.0, 0.0)
    assert Geod(ellps="WGS84").inv(8.5, 47.4, lon, lat)[2] == pytest.approx(1000, abs=1e-6)
    with pytest.raises(InputError, match="^origin: longitude 200"):
        local_georeference(200, 0)


def test_written_raster_reads_back_north_up_in_the_terrains_crs(utm, tmp_path):
    t = _terrain(utm)
    values = np.where(t.valid, t.heights + 1, np.nan)
    write_raster(tmp_path / "out.tif", values, t)
    with rasterio.open(tmp_path / "out.tif") as src, rasterio.open(utm) as original:
        assert src.crs == original.crs and src.transform == original.transform
        band = src.read(1)
    assert band[0, 0] == 1 and band[ROWS - 1, 0] == 501 and np.isnan(band[2, 3])
    with pytest.raises(InputError, match="already exists"):
        write_raster(tmp_path / "out.tif", values, t)
    write_raster(tmp_path / "out.npy", values, t)
    assert np.array_equal(np.load(tmp_path / "out.npy"), values, equal_nan=True)


def test_written_raster_of_a_geographic_terrain_keeps_its_degrees(geographic, tmp_path):
    t = _terrain(geographic)
    write_raster(tmp_path / "out.tif", np.where(t.valid, t.heights, np.nan), t)
    with rasterio.open(tmp_path / "out.tif") as src, rasterio.open(geographic) as original:
        assert src.crs == original.crs
        assert np.allclose(tuple(src.transform), tuple(original.transform), atol=1e-12)


def test_a_projected_crs_in_feet_gets_metres(tmp_path):
    path = _write(tmp_path / "ft.tif", "EPSG:2229", Affine(100, 0, 6400000, 0, -100, 1900000))
    t = _terrain(path)
    foot = 1200 / 3937  # the US survey foot of EPSG:2229
    assert t.dx == pytest.approx(100 * foot) and t.dy == pytest.approx(100 * foot)
    assert t.x0 == pytest.approx((6400000 + 50) * foot)
    with rasterio.open(path) as src:
        x, y = src.xy(0, 0)
    lon, lat = Transformer.from_crs("EPSG:2229", "EPSG:4326", always_xy=True).transform(x, y)
    got = t.georef.to_lonlat(t.x0, t.y0 + (ROWS - 1) * t.dy)
    assert got[0] == pytest.approx(lon, abs=1e-9) and got[1] == pytest.approx(lat, abs=1e-9)


def test_a_vrt_named_tif_is_refused_although_gdal_would_follow_it(utm, tmp_path):
    vrt = tmp_path / "disguised.tif"
    vrt.write_text(f'<VRTDataset rasterXSize="{COLS}" rasterYSize="{ROWS}"><GeoTransform>500000, '
                   '30, 0, 5150000, 0, -30</GeoTransform><VRTRasterBand '
                   'dataType="Float32" band="1"><SimpleSource><SourceFilename relativeToVRT="1">'
                   f'{utm.name}</SourceFilename><SourceBand>1</SourceBand></SimpleSource>'
                   '</VRTRasterBand></VRTDataset>')
    with rasterio.open(vrt) as src:  # any driver: GDAL reads the other raster through it
        assert src.driver == "VRT" and src.read(1)[0, 0] == 0
    with pytest.raises(InputError, match=r"^terrain\.file \(disguised\.tif\): is a GDAL VRT, not a "
                       r"GeoTIFF"):
        _terrain(vrt)


def test_a_file_that_is_no_geotiff_is_refused_by_the_gtiff_driver(tmp_path):
    path = tmp_path / "dem.tif"
    np.save(path.with_suffix(".npy"), np.zeros((3, 3)))
    path.write_bytes(path.with_suffix(".npy").read_bytes())
    with pytest.raises(InputError, match=r"^terrain\.file \(dem\.tif\): cannot be read as GeoTIFF"):
        _terrain(path)


def test_a_geotiff_whose_cells_are_absurd_in_metres_is_refused(tmp_path):
    path = _write(tmp_path / "huge.tif", "EPSG:32633", Affine(1e300, 0, 0, 0, -1e300, 0))
    with pytest.raises(InputError, match=r"^terrain\.file \(huge\.tif\): the cell size is 1e\+300 × "
                       r"1e\+300 m once in metres, outside 0\.001 to 100000 m$"):
        _terrain(path)


def test_a_geographic_grid_beyond_the_poles_is_refused(tmp_path):
    np.save(tmp_path / "deg.npy", np.zeros((4, 4)))
    with pytest.raises(InputError, match=r"^terrain\.origin: the grid's rows span latitudes 89\.9° "
                       r"to 92\.9°, beyond ±90°$"):
        _terrain(tmp_path / "deg.npy", cell_size=1, origin=[0, 89.9], crs="EPSG:4326")
    with pytest.raises(InputError, match=r"^terrain\.cell_size: the cell size is 0 × 0 m once in "
                       r"metres"):
        _terrain(tmp_path / "deg.npy", cell_size=5e-324, crs="EPSG:4326")
