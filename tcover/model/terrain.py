"""The height field: loading it from any source, nodata, and the metre frame (docs/design.md §2).

Node ``(i, j)`` sits at ``x = x0 + j*dx``, ``y = y0 + i*dy`` (metres); row ``i`` grows northwards.
Sources whose first row is the northern one (ESRI ``.asc``, images, most rasters) are flipped on
load.  Nodata nodes are never targets or flyable; for line of sight they take the highest
neighbouring valid height (repeatedly, so wide holes fill from their rims), which never opens a
view that real terrain might block.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from tcover.errors import InputError
from tcover.formats.files import check_input_file
from tcover.formats.geo import Georeference, georeference_for, geotiff_shape, read_geotiff
from tcover.formats.instance import (
    MAX_ABS_HEIGHT_M,
    MAX_ABS_POSITION_M,
    MAX_CELL_M,
    MIN_CELL_M,
    TerrainSpec,
    read_text,
)
from tcover.model import memory
from tcover.model.generate import generate_heights

#: Bytes per node that loading a terrain needs at its peak (the stored array, its float64
#: copy, the flipped copy, masks and the nodata-filled heights), rounded up.
LOAD_BYTES_PER_NODE = 64


@dataclass(frozen=True)
class Terrain:
    """A height field on a regular grid.

    Attributes
    ----------
    heights
        ``(ny, nx)`` float64 heights in metres, NaN at nodata nodes.
    valid
        ``(ny, nx)`` bool, True where the height is known (the targets).
    los_heights
        Heights used for line of sight and the floor: ``heights`` with nodata filled by the
        highest neighbouring valid height.
    dx, dy
        Cell size in metres along x (columns) and y (rows).
    x0, y0
        Metre position of node ``(0, 0)``.
    georef
        Where the frame sits on the Earth (:class:`tcover.formats.geo.Georeference`), when the source
        has a CRS.
    """

    heights: np.ndarray
    valid: np.ndarray
    los_heights: np.ndarray
    dx: float
    dy: float
    x0: float = 0.0
    y0: float = 0.0
    georef: Georeference | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape

    @property
    def ny(self) -> int:
        return self.heights.shape[0]

    @property
    def nx(self) -> int:
        return self.heights.shape[1]

    @property
    def x1(self) -> float:
        """Metre x of the last column."""
        return self.x0 + (self.nx - 1) * self.dx

    @property
    def y1(self) -> float:
        """Metre y of the last row."""
        return self.y0 + (self.ny - 1) * self.dy

    def node_xy(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Metre coordinates of nodes given by flat (row-major) index."""
        i, j = np.divmod(np.asarray(flat), self.nx)
        return self.x0 + j * self.dx, self.y0 + i * self.dy

    def contains(self, x: float, y: float, tol: float = 1e-9) -> bool:
        """Whether ``(x, y)`` lies inside the grid's extent (nodes on the border included)."""
        return (self.x0 - tol * self.dx <= x <= self.x1 + tol * self.dx
                and self.y0 - tol * self.dy <= y <= self.y1 + tol * self.dy)

    def nearest_node(self, x: float, y: float) -> tuple[int, int]:
        """Row and column of the node nearest to ``(x, y)`` (which must be inside)."""
        j = int(np.clip(round((x - self.x0) / self.dx), 0, self.nx - 1))
        i = int(np.clip(round((y - self.y0) / self.dy), 0, self.ny - 1))
        return i, j

    def height_at(self, x, y) -> np.ndarray:
        """Bilinear interpolation of ``los_heights`` at metre positions (arrays or scalars).

        Bilinear interpolation is linear along every grid line, so it agrees with the terrain
        model of the line-of-sight rule (docs/design.md §3) on the grid lines.
        """
        fx = np.clip((np.asarray(x, dtype=float) - self.x0) / self.dx, 0.0, self.nx - 1.0)
        fy = np.clip((np.asarray(y, dtype=float) - self.y0) / self.dy, 0.0, self.ny - 1.0)
        j = np.minimum(np.floor(fx).astype(np.int64), self.nx - 2)
        i = np.minimum(np.floor(fy).astype(np.int64), self.ny - 2)
        u = fx - j
        v = fy - i
        h = self.los_heights
        south = h[i, j] + u * (h[i, j + 1] - h[i, j])
        north = h[i + 1, j] + u * (h[i + 1, j + 1] - h[i + 1, j])
        return south + v * (north - south)


# --------------------------------------------------------------------------------------------
# ESRI ASCII grids: parse (text → grid) and read (path → text → grid).


@dataclass(frozen=True)
class AscGrid:
    """An ESRI ASCII grid as written: rows north first, ``x0, y0`` the lower-left node centre."""

    heights: np.ndarray
    cell_size: tuple[float, float]
    origin: tuple[float, float]
    nodata: float | None


_ASC_KEYS = ("ncols", "nrows", "xllcorner", "yllcorner", "xllcenter", "yllcenter", "cellsize",
             "dx", "dy", "nodata_value")


def _asc_origin(header: dict[str, float], axis: str, cell: float, where: str) -> float:
    """The lower-left node centre along ``axis`` from ``{axis}llcenter`` or ``{axis}llcorner``
    (a corner is half a cell outside the first node)."""
    if f"{axis}llcenter" in header:
        return header[f"{axis}llcenter"]
    if f"{axis}llcorner" in header:
        return header[f"{axis}llcorner"] + cell / 2
    raise InputError(where, f"header lacks {axis}llcorner or {axis}llcenter")


def _asc_count(key: str, text: str, where: str) -> int:
    """``ncols``/``nrows``: a positive integer written as one (``4.5``, ``1e400`` are refused)."""
    if not text.isascii() or not text.isdigit() or int(text) < 1:
        raise InputError(where, f"header {key} must be a positive integer, got {text!r}")
    return int(text)


def _asc_value(key: str, text: str, where: str) -> float:
    """A header number: finite, except that ``NODATA_value`` may be NaN."""
    try:
        value = float(text)
    except ValueError:
        raise InputError(where, f"header {key} value {text!r} is not a number") from None
    if math.isinf(value) or (math.isnan(value) and key.lower() != "nodata_value"):
        raise InputError(where, f"header {key} value {text!r} is not a finite number")
    return value


def _asc_header(lines: list[str], where: str) -> tuple[dict[str, float], int]:
    """The header of an ESRI ASCII grid and the index of its first data line.

    ``ncols`` and ``nrows`` are checked as integers (:func:`_asc_count`), every other value as a
    finite number.
    """
    header: dict[str, float] = {}
    k = 0
    while k < len(lines):
        parts = lines[k].split()
        if not parts:
            k += 1
            continue
        key = parts[0].lower()
        if key not in _ASC_KEYS:
            break
        if len(parts) != 2:
            raise InputError(where, f"header line {k + 1} must be 'key value'")
        if key in ("ncols", "nrows"):
            header[key] = _asc_count(parts[0], parts[1], where)
        else:
            header[key] = _asc_value(parts[0], parts[1], where)
        k += 1
    for key in ("ncols", "nrows"):
        if key not in header:
            raise InputError(where, f"header lacks {key}")
    return header, k


def parse_asc(text: str, where: str = "asc") -> AscGrid:
    """Parse an ESRI ASCII grid (``ncols``, ``nrows``, ``xll{corner,center}``,
    ``yll{corner,center}``, ``cellsize`` or ``dx``/``dy``, optional ``NODATA_value``)."""
    lines = text.splitlines()
    header, k = _asc_header(lines, where)
    if "cellsize" in header:
        cell = (header["cellsize"], header["cellsize"])
    elif "dx" in header and "dy" in header:
        cell = (header["dx"], header["dy"])
    else:
        raise InputError(where, "header lacks cellsize (or dx and dy)")
    if min(cell) <= 0:
        raise InputError(where, "cell size must be positive")
    nx, ny = header["ncols"], header["nrows"]
    x0 = _asc_origin(header, "x", cell[0], where)
    y0 = _asc_origin(header, "y", cell[1], where)
    try:
        values = np.array(" ".join(lines[k:]).split(), dtype=np.float64)
    except ValueError:
        raise InputError(where, "grid values must all be numbers") from None
    if values.size != nx * ny:
        raise InputError(where, f"has {values.size} values but the header says {ny} rows × {nx} "
                         f"columns = {nx * ny}")
    return AscGrid(heights=values.reshape(ny, nx), cell_size=cell, origin=(x0, y0),
                   nodata=header.get("nodata_value"))


def _asc_shape(path: Path) -> tuple[int, int]:
    """``(nrows, ncols)`` of an ESRI ASCII grid, from its header lines only."""
    head = []
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            if line.split() and line.split()[0].lower() not in _ASC_KEYS:
                break
            head.append(line)
            if len(head) > 4 * len(_ASC_KEYS):  # blank lines aside, a header is short
                break
    header, _ = _asc_header(head, f"terrain.file ({path.name})")
    return int(header["nrows"]), int(header["ncols"])


def read_asc(path: str | Path) -> AscGrid:
    """Read an ESRI ASCII grid file."""
    return parse_asc(read_text(path), where=str(path))


# --------------------------------------------------------------------------------------------
# Loading


def _resolve(spec: TerrainSpec, base_dir: Path | None) -> Path:
    """The terrain file's path; refused unless it is a regular file (a folder, FIFO, device or
    symlink loop says so, and a FIFO is never opened)."""
    path = Path(spec.file)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    return check_input_file(path, "terrain.file")


def _npz_array_name(archive_names: list[str], spec: TerrainSpec, where: str) -> str:
    """The name (without ``.npy``) of the heights in an ``.npz``; every member must be a
    ``.npy`` array, as numpy writes them (anything else would be read as raw bytes)."""
    others = [n for n in archive_names if not n.endswith(".npy")]
    if others:
        raise InputError(where, f"member {others[0]!r} is not a .npy array (an .npz holds only "
                         ".npy members)")
    names = [n[:-4] for n in archive_names]
    if spec.array is not None:
        if spec.array not in names:
            raise InputError("terrain.array", f"no array {spec.array!r} in the file (it has "
                             f"{', '.join(names)})")
        return spec.array
    two_d = [n for n in names if n in ("elevation", "heights", "dem", "z", "topo")]
    if len(names) == 1:
        return names[0]
    if len(two_d) == 1:
        return two_d[0]
    raise InputError("terrain.array", f"the .npz file holds several arrays ({', '.join(names)}); "
                     "name the heights with 'array'")


def _npy_header_shape(handle) -> tuple[int, ...]:
    """The shape in a ``.npy`` header (the file's or an ``.npz`` member's), values unread."""
    version = np.lib.format.read_magic(handle)
    read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                   else np.lib.format.read_array_header_2_0)
    return read_header(handle)[0]


def _file_shape(path: Path, suffix: str, spec: TerrainSpec) -> tuple[int, ...]:
    """The array shape a terrain file declares, from its header alone: a file that claims
    100000×100000 is refused by the memory check, never mapped or read."""
    if suffix == ".npy":
        with open(path, "rb") as handle:
            return _npy_header_shape(handle)
    if suffix in (".tif", ".tiff"):
        return geotiff_shape(path)
    if suffix == ".npz":
        with zipfile.ZipFile(path) as archive:
            name = _npz_array_name(archive.namelist(), spec, f"terrain.file ({path.name})")
            with archive.open(name + ".npy") as member:
                return _npy_header_shape(member)
    return _asc_shape(path)


def terrain_shape(spec: TerrainSpec, base_dir: Path | None = None) -> tuple[int, int]:
    """The grid size ``(rows, cols)`` of a terrain source, read without loading its values.

    Used to estimate memory before any large array is allocated.
    """
    if spec.heights is not None:
        return spec.heights.shape
    if spec.generator is not None:
        return spec.generator.rows, spec.generator.cols
    path = _resolve(spec, base_dir)
    suffix = path.suffix.lower()
    try:
        shape = _file_shape(path, suffix, spec)
    except InputError:
        raise
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError("terrain.file", f"{path.name} cannot be read as {suffix} ({exc})") from None
    if len(shape) != 2:
        raise InputError("terrain.file", f"{path.name}: heights must be a 2-D array, got shape "
                         f"{tuple(shape)}")
    return int(shape[0]), int(shape[1])


@dataclass
class _Raw:
    """A source's heights as stored, with what it says of its grid."""

    heights: np.ndarray
    cell: tuple[float, float] | None
    origin: tuple[float, float] | None
    nodata: float | None
    where: str
    north_first: bool
    crs: str | None


def _raw_heights(spec: TerrainSpec, base_dir: Path | None) -> _Raw:
    """Heights as stored (first row as the source has it), cell size, origin, nodata, CRS."""
    cell, origin, nodata = spec.cell_size, spec.origin, spec.nodata
    north_first = spec.first_row == "north"
    if spec.heights is not None:
        return _Raw(spec.heights, cell, origin, nodata, "terrain.heights", north_first, spec.crs)
    if spec.generator is not None:
        g = spec.generator
        heights = generate_heights(g.family, g.rows, g.cols, relief=g.relief, seed=g.seed)
        return _Raw(heights, cell, origin, nodata, "terrain.generator", north_first, spec.crs)
    path = _resolve(spec, base_dir)
    suffix = path.suffix.lower()
    where = f"terrain.file ({path.name})"
    crs = spec.crs
    try:
        if suffix in (".tif", ".tiff"):
            tif = read_geotiff(path)
            if tif.crs is not None and spec.crs is not None:
                raise InputError("terrain.crs", "the GeoTIFF has its own CRS; remove crs")
            heights, cell, origin = tif.heights, tif.cell, tif.origin
            nodata = tif.nodata if nodata is None else nodata
            north_first, crs = not tif.south_first, tif.crs or spec.crs
        elif suffix == ".npy":
            with open(path, "rb") as handle:  # the .npy format only (np.load also takes zips)
                heights = np.lib.format.read_array(handle, allow_pickle=False)
        elif suffix == ".npz":
            with zipfile.ZipFile(path) as archive:
                name = _npz_array_name(archive.namelist(), spec, where)
            with np.load(path, allow_pickle=False) as archive:
                heights = archive[name]
        else:
            grid = read_asc(path)
            prj = path.with_suffix(".prj")
            if crs is None and prj.is_file():  # ESRI's sidecar holds the grid's CRS
                crs = prj.read_text(encoding="utf-8", errors="replace").strip() or None
            heights = grid.heights
            # The instance's own values, when given, override the header (for example metres
            # for a grid whose header is in degrees).
            cell = cell or grid.cell_size
            origin = origin or grid.origin
            nodata = grid.nodata if nodata is None else nodata
    except InputError:
        raise
    except MemoryError:  # a header that lies about its size, past the memory check's margin
        raise InputError(where, "does not fit in memory") from None
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(where, f"cannot be read ({exc})") from None
    if not np.issubdtype(heights.dtype, np.number) or np.issubdtype(heights.dtype, np.complexfloating):
        raise InputError(where, f"heights must be real numbers, not {heights.dtype}")
    return _Raw(heights, cell, origin, nodata, where, north_first, crs)


def fill_nodata(heights: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Give every nodata node the highest height among its filled 8-neighbours, ring by ring.

    Returns a copy; valid nodes keep their heights.
    """
    filled = np.where(valid, heights, -np.inf)
    known = valid.copy()
    footprint = np.ones((3, 3), dtype=bool)
    while not known.all():
        grown = ndimage.grey_dilation(filled, footprint=footprint, mode="constant", cval=-np.inf)
        ring = ~known & np.isfinite(grown)
        filled[ring] = grown[ring]
        known |= ring
    return filled


def _check_load_memory(shape: tuple[int, int], where: str) -> None:
    """Refuse a grid whose loading alone would not fit in memory, before reading its values.

    Callers that build a model check the whole build first (:func:`tcover.model.problem.check_memory`);
    this guards every other use of :func:`load_terrain`.
    """
    need = shape[0] * shape[1] * LOAD_BYTES_PER_NODE
    have = memory.available_memory()
    if need > 0.8 * have:
        raise InputError(where, f"a {shape[0]}×{shape[1]} grid needs about "
                         f"{memory.format_bytes(need)} to load, more than the "
                         f"{memory.format_bytes(have)} available")


def _check_heights(heights: np.ndarray, valid: np.ndarray, where: str, stored_row) -> None:
    """Refuse valid heights beyond ±:data:`~tcover.formats.instance.MAX_ABS_HEIGHT_M`, naming the first
    such node as the source stores it (``stored_row`` maps a row back)."""
    beyond = valid & (np.abs(heights) > MAX_ABS_HEIGHT_M)
    if not beyond.any():
        return
    i, j = (int(v) for v in np.argwhere(beyond)[0])
    value = f"{heights[i, j]:g}"
    if where == "terrain.heights":
        raise InputError(f"terrain.heights[{stored_row(i)}][{j}]", f"must be within "
                         f"±{MAX_ABS_HEIGHT_M:g} m, got {value}")
    raise InputError(where, f"heights must be within ±{MAX_ABS_HEIGHT_M:g} m; row {stored_row(i)}, "
                     f"column {j} (as stored) is {value}")


def _check_frame(cell: tuple[float, float], origin: tuple[float, float], cell_where: str,
                 origin_where: str) -> None:
    """Refuse a metre cell size or origin outside the sane ranges (README), as they are once a
    CRS's units, a GeoTIFF's transform or an ``.asc`` header are turned into metres."""
    if not all(MIN_CELL_M <= c <= MAX_CELL_M for c in cell):
        raise InputError(cell_where, f"the cell size is {cell[0]:g} × {cell[1]:g} m once in "
                         f"metres, outside {MIN_CELL_M:g} to {MAX_CELL_M:g} m")
    if not all(abs(c) <= MAX_ABS_POSITION_M for c in origin):
        raise InputError(origin_where, f"the origin is ({origin[0]:g}, {origin[1]:g}) m once in "
                         f"metres, beyond ±{MAX_ABS_POSITION_M:g} m")


def load_terrain(spec: TerrainSpec, base_dir: Path | None = None) -> Terrain:
    """Build the :class:`Terrain` of a terrain source.

    Raises
    ------
    InputError
        For a missing or unreadable file, a grid too large to load in memory (checked before
        its values are read), a grid smaller than 2×2, NaN without a declared ``nodata``,
        infinite heights or heights beyond ±1e5 m, a grid that is all nodata, or a cell size or
        origin outside the sane ranges once in metres.
    """
    if spec.heights is None:
        _check_load_memory(terrain_shape(spec, base_dir), "terrain")
    source = _raw_heights(spec, base_dir)
    raw, cell, origin, nodata, where = (source.heights, source.cell, source.origin,
                                        source.nodata, source.where)
    if raw.ndim != 2:
        raise InputError(where, f"heights must be a 2-D grid, got {raw.ndim} dimensions")
    if raw.shape[0] < 2 or raw.shape[1] < 2:
        raise InputError(where, f"the grid must be at least 2×2 nodes, got {raw.shape[0]}×"
                         f"{raw.shape[1]}")
    heights = np.array(raw, dtype=np.float64)
    if source.north_first:
        heights = heights[::-1].copy()
    if np.isinf(heights).any():
        raise InputError(where, "heights contain infinite values")
    missing = np.isnan(heights)
    if missing.any() and nodata is None:
        raise InputError(where, f"{int(missing.sum())} heights are NaN/null but terrain.nodata is "
                         "not set (set it to mark missing values)")
    if nodata is not None and not math.isnan(nodata):
        missing |= heights == nodata
    if missing.all():
        raise InputError(where, "every height is nodata")
    valid = ~missing
    heights[missing] = np.nan
    ny = heights.shape[0]
    _check_heights(heights, valid, where,
                   (lambda i: ny - 1 - i) if source.north_first else (lambda i: i))
    if cell is None:
        raise InputError("terrain.cell_size", "missing required key")
    origin = origin or (0.0, 0.0)
    georef = None
    if source.crs is not None:
        dx, dy, x0, y0, georef = georeference_for(source.crs, cell, origin, heights.shape,
                                                  "terrain.crs")
        cell, origin = (dx, dy), (x0, y0)
    _check_frame(cell, origin, "terrain.cell_size" if spec.cell_size is not None else where,
                 "terrain.origin" if spec.origin is not None else where)
    return Terrain(heights=heights, valid=valid, los_heights=fill_nodata(heights, valid),
                   dx=float(cell[0]), dy=float(cell[1]), x0=float(origin[0]), y0=float(origin[1]),
                   georef=georef)
