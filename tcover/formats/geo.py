"""Where the metre frame sits on the Earth: georeferences, GeoTIFF input, rasters out.

An instance's frame is metres (docs/design.md §2).  A :class:`Georeference` maps it to longitude and
latitude (WGS 84, EPSG:4326) and back, in one of two ways:

- ``projected``: the frame *is* a projected CRS (a GeoTIFF in UTM, say, or the local azimuthal
  equidistant projection that ``--origin LON,LAT`` sets up), scaled from the CRS's linear unit
  to metres.  The conversion is pyproj's, exact.
- ``geographic``: the DEM's grid is regular in longitude and latitude.  Node ``(i, j)`` is at
  ``lon0 + j*dlon``, ``lat0 + i*dlat`` exactly, and at ``x = j*dx``, ``y = i*dy`` metres, where
  ``dx`` and ``dy`` are the geodesic lengths of one cell along the parallel and the meridian
  through the raster's centre (on the CRS's ellipsoid).  The frame is therefore exact at the
  nodes and along the central parallel; east-west distances away from it are off by a relative
  ``tan(lat) * (lat - lat_c)`` (in radians): 0.04% 1 km north of the centre at 40°N.  Cells
  need not be square.

GeoTIFFs are read with rasterio: north-up rasters only (no rotation), the first band, nodata
from the file (or the instance), rows flipped so that row 0 is the southern one.  They are opened
with GDAL's GTiff driver only, so a file named ``.tif`` that is something else -- a VRT, which
can read any other file or URL -- is refused rather than followed.

pyproj and rasterio are imported where a georeferenced input or output needs them, not at the
top: every build imports this module, and the two load PROJ and GDAL (about 0.2 s and 0.5 s
here), which a generated or ``.npy`` terrain never uses.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tcover.errors import InputError
from tcover.formats.files import write_bytes_atomic

GEOTIFF_SUFFIXES = (".tif", ".tiff")
WGS84 = "EPSG:4326"
#: The only GDAL driver DEMs are opened with (see the module docstring).
GEOTIFF_DRIVER = "GTiff"


def _crs(text: str, where: str):
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        return CRS.from_user_input(text)
    except CRSError as exc:
        raise InputError(where, f"is not a coordinate reference system pyproj knows ({exc})") \
            from None


@dataclass(frozen=True)
class Georeference:
    """How the frame's metres map to the Earth (see the module docstring).

    ``crs`` is the source CRS as WKT.  ``projected``: ``unit`` metres per CRS unit.
    ``geographic``: ``lon0``/``lat0`` the degrees of node ``(0, 0)``, ``dlon``/``dlat`` degrees
    per cell, ``dx``/``dy`` metres per cell, ``x0``/``y0`` the frame position of node (0, 0).
    """

    kind: str
    crs: str
    unit: float = 1.0
    lon0: float = 0.0
    lat0: float = 0.0
    dlon: float = 1.0
    dlat: float = 1.0
    dx: float = 1.0
    dy: float = 1.0
    x0: float = 0.0
    y0: float = 0.0

    @property
    def crs_name(self) -> str:
        """The source CRS's name (for messages and files)."""
        return _crs(self.crs, "crs").name

    def _to_wgs84(self):
        from pyproj import Transformer

        return Transformer.from_crs(_crs(self.crs, "crs"), WGS84, always_xy=True)

    def to_source(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Frame metres to the source CRS's coordinates (its units, or degrees)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        if self.kind == "projected":
            return x / self.unit, y / self.unit
        return (self.lon0 + (x - self.x0) / self.dx * self.dlon,
                self.lat0 + (y - self.y0) / self.dy * self.dlat)

    def from_source(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        """The source CRS's coordinates to frame metres."""
        u, v = np.asarray(u, float), np.asarray(v, float)
        if self.kind == "projected":
            return u * self.unit, v * self.unit
        return (self.x0 + (u - self.lon0) / self.dlon * self.dx,
                self.y0 + (v - self.lat0) / self.dlat * self.dy)

    def to_lonlat(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Frame metres to WGS 84 longitude and latitude, degrees."""
        u, v = self.to_source(x, y)
        lon, lat = self._to_wgs84().transform(u, v)
        return np.asarray(lon, float), np.asarray(lat, float)

    def from_lonlat(self, lon, lat) -> tuple[np.ndarray, np.ndarray]:
        """WGS 84 longitude and latitude, degrees, to frame metres."""
        u, v = self._to_wgs84().transform(np.asarray(lon, float), np.asarray(lat, float),
                                          direction="INVERSE")
        return self.from_source(u, v)


def local_georeference(lon: float, lat: float) -> Georeference:
    """A frame whose ``(0, 0)`` is at ``lon``, ``lat``: the azimuthal equidistant projection
    centred there (distances and directions from the centre exact)."""
    if not (-180 <= lon <= 180 and -90 < lat < 90):
        raise InputError("origin", f"longitude {lon} / latitude {lat} out of range")
    crs = _crs(f"+proj=aeqd +lat_0={lat!r} +lon_0={lon!r} +datum=WGS84 +units=m +no_defs",
               "origin")
    return Georeference(kind="projected", crs=crs.to_wkt())


def georeference_for(crs_text: str, cell: tuple[float, float], origin: tuple[float, float],
                     shape: tuple[int, int], where: str):
    """The metre frame of a grid given in ``crs_text``: cell size and origin (node (0, 0),
    south-west) in the CRS's units; returns ``(dx, dy, x0, y0, georeference)`` in metres."""
    crs = _crs(crs_text, where)
    if crs.is_geographic:
        from pyproj import Geod

        _check_latitudes(origin[1], cell[1], shape[0])
        geod = Geod(ellps="WGS84") if crs.ellipsoid is None else crs.get_geod()
        ny, nx = shape
        lon_c = origin[0] + cell[0] * (nx - 1) / 2
        lat_c = origin[1] + cell[1] * (ny - 1) / 2
        dx = geod.inv(lon_c - cell[0] / 2, lat_c, lon_c + cell[0] / 2, lat_c)[2]
        dy = geod.inv(lon_c, lat_c - cell[1] / 2, lon_c, lat_c + cell[1] / 2)[2]
        ref = Georeference(kind="geographic", crs=crs.to_wkt(), lon0=origin[0],
                           lat0=origin[1], dlon=cell[0], dlat=cell[1], dx=dx, dy=dy)
        return dx, dy, 0.0, 0.0, ref
    if not crs.is_projected:
        raise InputError(where, f"{crs.name!r} is neither geographic nor projected")
    unit = crs.axis_info[0].unit_conversion_factor
    ref = Georeference(kind="projected", crs=crs.to_wkt(), unit=unit)
    return cell[0] * unit, cell[1] * unit, origin[0] * unit, origin[1] * unit, ref


def _check_latitudes(lat0: float, dlat: float, rows: int) -> None:
    """Refuse a geographic grid whose rows run beyond the poles (its metres would be NaN)."""
    north = lat0 + dlat * (rows - 1)
    if not (-90 <= lat0 <= 90 and -90 <= north <= 90):
        raise InputError("terrain.origin", f"the grid's rows span latitudes {lat0:g}° to "
                         f"{north:g}°, beyond ±90°")


@dataclass(frozen=True)
class GeoTiff:
    """A north-up GeoTIFF's first band, rows as stored (north first unless ``south_first``)."""

    heights: np.ndarray
    nodata: float | None
    cell: tuple[float, float]
    origin: tuple[float, float]
    crs: str | None
    south_first: bool


def _rasterio():
    """The rasterio module, or a one-line refusal when it is not installed."""
    try:
        import rasterio
    except ImportError:
        raise InputError("terrain.file", "GeoTIFF terrains need rasterio (pip install "
                         "rasterio)") from None
    return rasterio


def _not_geotiff(path: Path, exc: Exception) -> InputError:
    """The refusal of a file GDAL's GTiff driver cannot open, saying what it is if known."""
    where = f"terrain.file ({path.name})"
    with open(path, "rb") as handle:
        head = handle.read(64).lstrip()
    if head.startswith(b"<VRTDataset"):
        return InputError(where, "is a GDAL VRT, not a GeoTIFF (a VRT reads other files; "
                          "refused)")
    return InputError(where, f"cannot be read as GeoTIFF ({exc})")


def geotiff_shape(path: str | os.PathLike) -> tuple[int, int]:
    """``(rows, cols)`` of a GeoTIFF, from its header (no values are read)."""
    rasterio = _rasterio()
    path = Path(path)
    try:
        with rasterio.open(path, driver=GEOTIFF_DRIVER) as src:
            return src.height, src.width
    except rasterio.errors.RasterioError as exc:
        raise _not_geotiff(path, exc) from None


def read_geotiff(path: str | os.PathLike) -> GeoTiff:
    """Read the first band of a GeoTIFF with its georeference.

    ``cell`` and ``origin`` are in the CRS's units; ``origin`` is the centre of the south-west
    pixel (node (0, 0) once the rows are south first).  Only GDAL's GTiff driver is used.
    """
    rasterio = _rasterio()
    path = Path(path)
    where = f"terrain.file ({path.name})"
    try:
        with rasterio.open(path, driver=GEOTIFF_DRIVER) as src:
            t = src.transform
            if t.b != 0 or t.d != 0:
                raise InputError(where, "is rotated or sheared; only north-up rasters are "
                                 "supported (warp it first, e.g. gdalwarp)")
            if t.a <= 0:
                raise InputError(where, "has columns running west; only north-up rasters are "
                                 "supported")
            heights = src.read(1)
            nodata = src.nodata
            crs = src.crs.to_wkt() if src.crs else None
    except rasterio.errors.RasterioError as exc:
        raise _not_geotiff(path, exc) from None
    ny = heights.shape[0]
    south_first = t.e > 0
    dlat = abs(t.e)
    west = t.c + t.a / 2
    south = t.f + t.e / 2 if south_first else t.f + t.e * (ny - 0.5)
    return GeoTiff(heights=heights, nodata=None if nodata is None else float(nodata),
                   cell=(t.a, dlat), origin=(west, south), crs=crs, south_first=south_first)


def write_raster(path: str | os.PathLike, values: np.ndarray, terrain, *,
                 overwrite: bool = False) -> None:
    """Write a ``(ny, nx)`` grid (row 0 south, NaN for no value) as ``.npy`` or a GeoTIFF.

    The GeoTIFF is north-up, float32, nodata NaN, in the terrain's CRS (its georeference) or,
    for a frame without one, in plain frame metres with no CRS.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npy":
        buffer = io.BytesIO()
        np.save(buffer, values)
        write_bytes_atomic(path, buffer.getvalue(), overwrite=overwrite)
        return
    if suffix not in GEOTIFF_SUFFIXES:
        raise InputError(str(path), "must end in .tif, .tiff or .npy")
    rasterio = _rasterio()
    from rasterio.io import MemoryFile
    from rasterio.transform import Affine

    ref = terrain.georef
    ny, nx = values.shape
    if ref is not None and ref.kind == "geographic":
        cell = (ref.dlon, ref.dlat)
        west, south = ref.to_source(terrain.x0, terrain.y0)
    else:
        unit = ref.unit if ref is not None else 1.0
        cell = (terrain.dx / unit, terrain.dy / unit)
        west, south = terrain.x0 / unit, terrain.y0 / unit
    north = float(south) + (ny - 0.5) * cell[1]
    transform = Affine(cell[0], 0, float(west) - cell[0] / 2, 0, -cell[1], north)
    profile = {"driver": "GTiff", "width": nx, "height": ny, "count": 1, "dtype": "float32",
               "nodata": float("nan"), "transform": transform,
               "crs": rasterio.crs.CRS.from_wkt(ref.crs) if ref is not None else None}
    with MemoryFile() as memory:
        with memory.open(**profile) as dst:
            dst.write(values[::-1].astype(np.float32), 1)
        write_bytes_atomic(path, memory.read(), overwrite=overwrite)



# --------------------------------------------------------------------------------------------
# Vertical datums (``tcover export --altitude amsl``)
#
# A DEM's heights are above *some* surface; MAVLink's frame 0 (``MAV_FRAME_GLOBAL``) reads a
# mission's altitudes as above mean sea level.  tcover knows the DEM's vertical datum only
# when it is stated: by the DEM's CRS (a compound CRS with a vertical part, e.g. a GeoTIFF in
# ``EPSG:32633+5773`` "WGS 84 / UTM zone 33N + EGM96 height", or an instance's ``terrain.crs``
# written so), or declared on the command line (``--vertical-datum EGM96``).  A 2D CRS (such
# as plain EPSG:4326), a 3D one (its heights are ellipsoidal, not above sea level), local
# metres placed with ``--origin``: unknown.  Heights are never converted between datums.

#: Short names accepted by ``--vertical-datum``, besides anything pyproj reads as a vertical CRS.
VERTICAL_ALIASES = {"EGM96": "EPSG:5773", "EGM2008": "EPSG:3855", "EGM08": "EPSG:3855",
                    "NAVD88": "EPSG:5703", "MSL": "EPSG:5714"}


@dataclass(frozen=True)
class VerticalDatum:
    """A vertical CRS: ``name`` (pyproj's, e.g. ``"EGM96 height"``), ``metres`` per unit of
    its heights, and where tcover learnt it (``source``)."""

    name: str
    metres: float
    source: str


def _vertical(crs) -> VerticalDatum | None:
    parts = crs.sub_crs_list if crs.is_compound else [crs]
    for part in parts:
        if part.is_vertical:
            unit = part.axis_info[0].unit_conversion_factor if part.axis_info else 1.0
            return VerticalDatum(name=part.name, metres=float(unit), source="")
    return None


def crs_vertical_datum(crs_text: str | None) -> VerticalDatum | None:
    """The vertical datum a CRS states (its vertical part), or ``None``."""
    if not crs_text:
        return None
    found = _vertical(_crs(crs_text, "crs"))
    if found is None:
        return None
    return VerticalDatum(name=found.name, metres=found.metres, source="the DEM's CRS")


def parse_vertical_datum(text: str, where: str = "vertical_datum") -> VerticalDatum:
    """A declared vertical datum: an alias (:data:`VERTICAL_ALIASES`), an EPSG code, a name
    or WKT that pyproj reads as a vertical CRS (``"EGM96 height"``, ``"EPSG:5703"``)."""
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    wanted = VERTICAL_ALIASES.get(text.strip().upper().replace(" ", ""), text.strip())
    crs = None
    for attempt in (wanted, f"{wanted} height"):
        try:
            crs = CRS.from_user_input(attempt)
            break
        except CRSError:
            continue
    found = None if crs is None else _vertical(crs)
    if found is None:
        raise InputError(where, f"{text!r} is not a vertical datum (a vertical CRS pyproj knows: "
                         "EGM96, EGM2008, NAVD88, EPSG:5773, ...)")
    return VerticalDatum(name=found.name, metres=found.metres, source=where)
