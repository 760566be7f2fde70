"""Instance files (``tcover-instance/1``): parse (text → data), read (path → data), write.

An instance says *what* to plan for: the terrain, the outposts, how many UAVs, how they may fly,
what their sensor sees and where viewpoints may be.  Nothing here computes geometry; the built
problem (:mod:`tcover.model.problem`) does that.  Every key, its unit and default is documented in the
README; a file that breaks the format raises :class:`~tcover.errors.InputError` naming the key and
the reason.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tcover.errors import InputError
from tcover.formats.files import read_regular_bytes, write_text_atomic
from tcover.formats.fleet import Fleet, fleet_to_dict, parse_fleet
from tcover.formats.validate import check_keys, integer, join_key, load_json, number, pair, type_name

FORMAT = "tcover-instance/1"
FAMILIES = ("hills", "valleys", "ridges", "flat", "undulations", "mixed")
TERRAIN_FILE_SUFFIXES = (".npy", ".npz", ".asc", ".tif", ".tiff")

# Sane ranges of every quantity (the README's instance tables state them).  They are far wider
# than any real use -- deeper than the Mariana Trench and higher than Everest, with room -- and
# exist so that a typo or a hostile file (1e308, 5e-324) is refused naming its key instead of
# overflowing, or running for hours, somewhere inside the build.
#: At most this many UAVs (a swarm of a thousand is beyond any plan this model makes).
MAX_UAVS = 1000
#: Cell size range in metres (1 mm to 100 km), after any conversion from a CRS's units.
MIN_CELL_M, MAX_CELL_M = 1e-3, 1e5
#: Heights (valid nodes) within this many metres of 0.
MAX_ABS_HEIGHT_M = 1e5
#: Positions (origin, outposts, starts) within this many metres of the CRS's origin: 100,000 km,
#: more than any projected coordinate on Earth.
MAX_ABS_POSITION_M = 1e8
#: Heights above the terrain -- outpost masts, clearance, max_agl, margin: 10 km.
MAX_ABOVE_TERRAIN_M = 1e4
#: Detection and sensor ranges: 1,000 km.
MAX_RANGE_M = 1e6
#: Widest field of view a camera may state, degrees (a pinhole's frustum needs < 180°).
MAX_FOV_DEG = 170.0
#: Longest photo, seconds.
MAX_PHOTO_S = 3600.0
#: Height scale of a generated terrain (its heights stay within about 9x this).
MAX_RELIEF_M = 1e4
#: Generated grids: at most this many nodes a side (and within memory: tcover.model.problem).
MAX_GRID_SIDE = 1_000_000
#: Altitude levels of the flight graph; every level adds a copy of the graph.
MAX_LEVELS = 16
#: Candidate lattice stride in nodes; a stride wider than the grid keeps one candidate per
#: flight-graph component.
MAX_STRIDE = 100_000

_POSITION = {"minimum": -MAX_ABS_POSITION_M, "maximum": MAX_ABS_POSITION_M, "unit": "m"}
#: Errors of positions, masts, the DEM and navigation: at most 10 km.
_ERROR = {"maximum": MAX_ABOVE_TERRAIN_M, "unit": "m"}


@dataclass(frozen=True)
class GeneratorSpec:
    """A seeded synthetic terrain (:mod:`tcover.model.generate`).

    Attributes
    ----------
    family
        One of :data:`FAMILIES`.
    seed
        Seed of the random generator; the same seed gives the same terrain.
    rows, cols
        Grid size in nodes, 2 to :data:`MAX_GRID_SIDE` (and within memory).
    relief
        Height scale of the terrain features, 0 to :data:`MAX_RELIEF_M` metres.
    """

    family: str
    seed: int
    rows: int
    cols: int
    relief: float = 100.0


@dataclass(frozen=True)
class TerrainSpec:
    """Where the height field comes from and how its grid sits in the metre frame.

    Exactly one of ``heights`` (inline rows), ``file`` (relative to the instance file) or
    ``generator`` is set.  ``cell_size`` is ``(dx, dy)`` in metres, :data:`MIN_CELL_M` to
    :data:`MAX_CELL_M`; ``None`` only for ``.asc`` files, whose header gives it.  ``origin`` is
    the metre position of node ``(0, 0)``, within ±:data:`MAX_ABS_POSITION_M`.  Valid heights
    must lie within ±:data:`MAX_ABS_HEIGHT_M` (checked on load).
    ``crs`` is the coordinate reference system the grid is given in (a GeoTIFF's own, if it
    has one, comes from the file); with a geographic CRS, ``cell_size`` and ``origin`` are
    degrees and the loader turns them into metres (:mod:`tcover.formats.geo`).
    ``vertical_error`` (m, default 0): every true height lies within ± this of the DEM's
    (docs/design.md §18).
    """

    heights: np.ndarray | None = None
    file: str | None = None
    array: str | None = None
    generator: GeneratorSpec | None = None
    cell_size: tuple[float, float] | None = None
    origin: tuple[float, float] | None = None
    nodata: float | None = None
    first_row: str = "south"
    crs: str | None = None
    vertical_error: float = 0.0


@dataclass(frozen=True)
class Outpost:
    """A hostile observer: position (metres, within ±:data:`MAX_ABS_POSITION_M`), mast height
    above the terrain (0 to :data:`MAX_ABOVE_TERRAIN_M` metres) and an optional horizontal
    detection range (metres, at most :data:`MAX_RANGE_M`; ``None`` = unlimited).

    ``position_error`` (m): the outpost may stand anywhere within this horizontal distance of
    ``(x, y)``; ``mast_error`` (m): its mast anywhere within ± this of ``mast`` (both 0 to
    :data:`MAX_ABOVE_TERRAIN_M`, default 0: known exactly; docs/design.md §18).
    """

    x: float
    y: float
    mast: float
    range: float | None = None
    position_error: float = 0.0
    mast_error: float = 0.0


@dataclass(frozen=True)
class NavigationError:
    """How far the UAV may be from its planned position (metres, 0 to
    :data:`MAX_ABOVE_TERRAIN_M`): anywhere within ``horizontal`` of it horizontally and
    ``vertical`` of it vertically (docs/design.md §18)."""

    horizontal: float = 0.0
    vertical: float = 0.0


@dataclass(frozen=True)
class FlightSpec:
    """Flight corridor: ``clearance`` above the terrain (floor), at most ``max_agl`` above it,
    and ``margin`` below the lowest altitude any outpost sees (all metres, at most
    :data:`MAX_ABOVE_TERRAIN_M`); ``levels`` altitude levels of the flight graph in that
    corridor, 1 to :data:`MAX_LEVELS` (:mod:`tcover.model.flight`); ``navigation_error`` how
    far the UAV may stray from its plan."""

    clearance: float = 10.0
    max_agl: float = 120.0
    margin: float = 1.0
    levels: int = 2
    navigation_error: NavigationError = NavigationError()


@dataclass(frozen=True)
class ConeSpec:
    """Viewing cones around the terrain normal (paper §III.D).

    A view within ``theta0_deg`` of the normal is normal; up to ``theta_max_deg`` it is partial
    and counts ``partial_weight``; two partial views whose directions, projected on the tangent
    plane, differ by more than ``opposite_deg`` see the point.
    """

    theta0_deg: float = 30.0
    theta_max_deg: float = 60.0
    partial_weight: float = 0.5
    opposite_deg: float = 120.0


@dataclass(frozen=True)
class CameraSpec:
    """A gimballed camera (docs/design.md §19): the full fields of view ``hfov`` and ``vfov``
    (degrees, each in (0, 170]), the gimbal's ``pitch`` range ``(min, max)`` (degrees above the
    horizontal, -90 straight down; within [-90, 90]), and ``photo_time`` (seconds a photo
    takes, hovering).  The aircraft's heading is free (a multirotor yaws to each photo)."""

    hfov: float
    vfov: float
    pitch: tuple[float, float] = (-90.0, 0.0)
    photo_time: float = 1.0


@dataclass(frozen=True)
class SensorSpec:
    """What a viewpoint sees: 3D ``range`` in metres (at most :data:`MAX_RANGE_M`; ``None`` =
    unlimited), optional cones, and optionally a ``camera`` whose photos alone see (without
    one, a viewpoint sees in every direction)."""

    range: float | None = None
    cones: ConeSpec | None = None
    camera: CameraSpec | None = None


@dataclass(frozen=True)
class CandidateSpec:
    """Candidate viewpoints: flyable nodes on a lattice of ``stride`` nodes (1 to
    :data:`MAX_STRIDE`), at most ``max``."""

    stride: int = 1
    max: int | None = None


@dataclass(frozen=True)
class Instance:
    """A parsed, validated instance file.

    ``uavs`` is 1 to :data:`MAX_UAVS`.  ``base_dir`` is the folder terrain files are relative
    to; ``sha256`` is the digest of the instance text (solutions record it).
    """

    name: str
    terrain: TerrainSpec
    uavs: int
    outposts: tuple[Outpost, ...] = ()
    flight: FlightSpec = field(default_factory=FlightSpec)
    sensor: SensorSpec = field(default_factory=SensorSpec)
    candidates: CandidateSpec = field(default_factory=CandidateSpec)
    starts: tuple[tuple[float, float], ...] | None = None
    fleet: Fleet | None = None
    base_dir: Path | None = None
    sha256: str | None = None


# --------------------------------------------------------------------------------------------
# Sections


def _parse_heights(value: Any, where: str) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise InputError(where, "must be a non-empty list of rows")
    width = None
    for i, row in enumerate(value):
        if not isinstance(row, list) or not row:
            raise InputError(f"{where}[{i}]", "must be a non-empty list of numbers")
        if width is None:
            width = len(row)
        elif len(row) != width:
            raise InputError(f"{where}[{i}]", f"has {len(row)} values but row 0 has {width} (ragged)")
        for j, h in enumerate(row):
            if h is None:  # JSON null is a missing value, the same as NaN
                continue
            if isinstance(h, bool) or not isinstance(h, (int, float)):
                raise InputError(f"{where}[{i}][{j}]", f"must be a number, not {type_name(h)}")
    rows = [[math.nan if h is None else h for h in row] for row in value]
    return np.asarray(rows, dtype=np.float64)


def _parse_generator(obj: Any, where: str) -> GeneratorSpec:
    check_keys(obj, where, ("family", "seed", "rows", "cols", "relief"), ("family", "seed"))
    family = obj["family"]
    if family not in FAMILIES:
        raise InputError(join_key(where, "family"), f"unknown family {family!r} (expected one of "
                         f"{', '.join(FAMILIES)})")
    return GeneratorSpec(
        family=family,
        seed=integer(obj, "seed", where, minimum=0),
        rows=integer(obj, "rows", where, 64, minimum=2, maximum=MAX_GRID_SIDE),
        cols=integer(obj, "cols", where, 64, minimum=2, maximum=MAX_GRID_SIDE),
        relief=number(obj, "relief", where, 100.0, nonnegative=True, maximum=MAX_RELIEF_M,
                      unit="m"),
    )


def _parse_cell_size(value: Any, maybe_crs_units: bool) -> tuple[float, float]:
    """``[dx, dy]``: metres within the sane range, or -- when a CRS may apply (given, or an
    ``.asc`` file's ``.prj`` sidecar) -- positive numbers in its units, whose metre size the
    loader checks once converted (:func:`tcover.model.terrain.load_terrain`).
    """
    if not maybe_crs_units:
        return pair(value, "terrain.cell_size", positive=True, minimum=MIN_CELL_M,
                    maximum=MAX_CELL_M, unit="m")
    return pair(value, "terrain.cell_size", positive=True, maximum=MAX_CELL_M)


def _parse_nodata(value: Any) -> float:
    """The nodata marker: any finite number (markers such as -3.4e38 are common) or NaN."""
    if value is None or (isinstance(value, str) and value.lower() == "nan"):
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError("terrain.nodata", f"must be a number or \"nan\", not {type_name(value)}")
    try:
        nodata = float(value)
    except OverflowError:
        nodata = math.inf
    if not math.isfinite(nodata) and not math.isnan(nodata):
        raise InputError("terrain.nodata", "must be a finite number or \"nan\"")
    return nodata


def _parse_terrain(obj: Any) -> TerrainSpec:
    where = "terrain"
    check_keys(obj, where, ("heights", "file", "array", "generator", "cell_size", "origin",
                             "nodata", "first_row", "crs", "vertical_error"))
    sources = [key for key in ("heights", "file", "generator") if key in obj]
    if len(sources) != 1:
        raise InputError(where, "needs exactly one of heights, file or generator"
                         + (f" (got {', '.join(sources)})" if sources else ""))
    heights = file = generator = array = None
    if "heights" in obj:
        heights = _parse_heights(obj["heights"], "terrain.heights")
    elif "file" in obj:
        file = obj["file"]
        if not isinstance(file, str) or not file:
            raise InputError("terrain.file", "must be a non-empty path string")
        if "\0" in file:
            raise InputError("terrain.file", "must not contain a NUL character")
        if Path(file).suffix.lower() not in TERRAIN_FILE_SUFFIXES:
            raise InputError("terrain.file", f"unsupported terrain file type {Path(file).suffix!r} "
                             f"(expected {', '.join(TERRAIN_FILE_SUFFIXES)})")
    else:
        generator = _parse_generator(obj["generator"], "terrain.generator")
    if "array" in obj:
        array = obj["array"]
        if file is None or not file.lower().endswith(".npz"):
            raise InputError("terrain.array", "only applies to an .npz terrain file")
        if not isinstance(array, str):
            raise InputError("terrain.array", "must be the name of an array in the .npz file")

    is_asc = file is not None and file.lower().endswith(".asc")
    is_tif = file is not None and file.lower().endswith((".tif", ".tiff"))
    if is_tif:
        for key in ("cell_size", "origin", "first_row"):
            if key in obj:
                raise InputError(f"terrain.{key}", "comes from the GeoTIFF's georeference; "
                                 "remove it")
    crs = obj.get("crs")
    if crs is not None and (not isinstance(crs, str) or not crs.strip()):
        raise InputError("terrain.crs", "must be a CRS string such as \"EPSG:32633\"")
    cell_size = None
    if "cell_size" in obj:
        cell_size = _parse_cell_size(obj["cell_size"], crs is not None or is_asc)
    elif not (is_asc or is_tif):
        raise InputError("terrain.cell_size", "missing required key (metres per cell, a number "
                         "or [dx, dy])")
    origin = pair(obj["origin"], "terrain.origin", **_POSITION) if "origin" in obj else None
    nodata = _parse_nodata(obj["nodata"]) if "nodata" in obj else None
    first_row = obj.get("first_row", "north" if is_asc else "south")
    if first_row not in ("south", "north"):
        raise InputError("terrain.first_row", f"must be \"south\" or \"north\", not {first_row!r}")
    if is_asc and first_row != "north":
        raise InputError("terrain.first_row", "an ESRI .asc file always lists its northern row first")
    return TerrainSpec(heights=heights, file=file, array=array, generator=generator,
                       cell_size=cell_size, origin=origin, nodata=nodata, first_row=first_row,
                       crs=crs, vertical_error=number(obj, "vertical_error", where, 0.0,
                                                      nonnegative=True, **_ERROR))


def _parse_outposts(value: Any) -> tuple[Outpost, ...]:
    if not isinstance(value, list):
        raise InputError("outposts", f"must be a list of outposts, not {type_name(value)}")
    out = []
    for k, item in enumerate(value):
        where = f"outposts[{k}]"
        check_keys(item, where, ("x", "y", "mast", "range", "position_error", "mast_error"),
                   ("x", "y", "mast"))
        out.append(Outpost(
            x=number(item, "x", where, **_POSITION),
            y=number(item, "y", where, **_POSITION),
            mast=number(item, "mast", where, nonnegative=True, maximum=MAX_ABOVE_TERRAIN_M,
                        unit="m"),
            range=number(item, "range", where, None, positive=True, nullable=True,
                         maximum=MAX_RANGE_M, unit="m"),
            position_error=number(item, "position_error", where, 0.0, nonnegative=True,
                                  **_ERROR),
            mast_error=number(item, "mast_error", where, 0.0, nonnegative=True, **_ERROR),
        ))
    return tuple(out)


def _parse_navigation(obj: Any) -> NavigationError:
    where = "flight.navigation_error"
    check_keys(obj, where, ("horizontal", "vertical"))
    return NavigationError(
        horizontal=number(obj, "horizontal", where, 0.0, nonnegative=True, **_ERROR),
        vertical=number(obj, "vertical", where, 0.0, nonnegative=True, **_ERROR))


def _parse_flight(obj: Any) -> FlightSpec:
    check_keys(obj, "flight", ("clearance", "max_agl", "margin", "levels", "navigation_error"))
    default = FlightSpec()
    above = {"maximum": MAX_ABOVE_TERRAIN_M, "unit": "m"}
    spec = FlightSpec(
        clearance=number(obj, "clearance", "flight", default.clearance, nonnegative=True,
                         **above),
        max_agl=number(obj, "max_agl", "flight", default.max_agl, positive=True, **above),
        # A margin of 0 would put the ceiling exactly on the lowest visible altitude, which the
        # outpost sees (a sight line is blocked only by terrain strictly above it).
        margin=number(obj, "margin", "flight", default.margin, positive=True, **above),
        levels=integer(obj, "levels", "flight", default.levels, minimum=1, maximum=MAX_LEVELS),
        navigation_error=_parse_navigation(obj.get("navigation_error", {})),
    )
    if spec.max_agl - spec.margin < spec.clearance:
        raise InputError("flight.max_agl", f"{spec.max_agl:g} m minus the margin {spec.margin:g} m "
                         f"is below the clearance {spec.clearance:g} m: nothing is flyable")
    return spec


def _parse_cones(obj: Any) -> ConeSpec:
    where = "sensor.cones"
    check_keys(obj, where, ("theta0_deg", "theta_max_deg", "partial_weight", "opposite_deg"))
    d = ConeSpec()
    spec = ConeSpec(
        theta0_deg=number(obj, "theta0_deg", where, d.theta0_deg, positive=True),
        theta_max_deg=number(obj, "theta_max_deg", where, d.theta_max_deg, positive=True),
        partial_weight=number(obj, "partial_weight", where, d.partial_weight, nonnegative=True),
        opposite_deg=number(obj, "opposite_deg", where, d.opposite_deg, nonnegative=True),
    )
    if spec.theta0_deg > spec.theta_max_deg:
        raise InputError(f"{where}.theta0_deg", f"{spec.theta0_deg:g}° is larger than theta_max_deg "
                         f"{spec.theta_max_deg:g}° (cone angles out of order)")
    if spec.theta_max_deg > 90:
        raise InputError(f"{where}.theta_max_deg", f"must be at most 90°, got {spec.theta_max_deg:g}°")
    if spec.partial_weight > 1:
        raise InputError(f"{where}.partial_weight", f"must be at most 1, got {spec.partial_weight:g}")
    if spec.opposite_deg >= 180:
        raise InputError(f"{where}.opposite_deg", f"must be below 180°, got {spec.opposite_deg:g}°")
    return spec


def _parse_camera(obj: Any) -> CameraSpec:
    where = "sensor.camera"
    check_keys(obj, where, ("hfov", "vfov", "pitch", "photo_time"), ("hfov", "vfov"))
    fov = {"positive": True, "maximum": MAX_FOV_DEG, "unit": "degrees"}
    # one number: a gimbal fixed at that pitch
    low, high = pair(obj.get("pitch", list(CameraSpec.pitch)), f"{where}.pitch", minimum=-90.0,
                     maximum=90.0, unit="degrees")
    if low > high:
        raise InputError(f"{where}.pitch", f"[{low:g}, {high:g}] is out of order (min first)")
    return CameraSpec(hfov=number(obj, "hfov", where, **fov), vfov=number(obj, "vfov", where, **fov),
                      pitch=(low, high),
                      photo_time=number(obj, "photo_time", where, CameraSpec.photo_time,
                                        nonnegative=True, maximum=MAX_PHOTO_S, unit="s"))


def _parse_sensor(obj: Any) -> SensorSpec:
    check_keys(obj, "sensor", ("range", "cones", "camera"))
    cones, camera = obj.get("cones"), obj.get("camera")
    return SensorSpec(
        range=number(obj, "range", "sensor", None, positive=True, nullable=True,
                     maximum=MAX_RANGE_M, unit="m"),
        cones=None if cones is None else _parse_cones(cones),
        camera=None if camera is None else _parse_camera(camera),
    )


def _parse_candidates(obj: Any) -> CandidateSpec:
    check_keys(obj, "candidates", ("stride", "max"))
    return CandidateSpec(
        stride=integer(obj, "stride", "candidates", 1, minimum=1, maximum=MAX_STRIDE),
        max=integer(obj, "max", "candidates", None, minimum=1, nullable=True),
    )


def _parse_starts(value: Any, uavs: int) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, list):
        raise InputError("starts", f"must be a list of [x, y] positions, not {type_name(value)}")
    if len(value) != uavs:
        raise InputError("starts", f"has {len(value)} positions but uavs is {uavs} (one per UAV)")
    return tuple(pair(item, f"starts[{k}]", **_POSITION) for k, item in enumerate(value))


# --------------------------------------------------------------------------------------------
# parse / read / write


def _check_room_for_errors(terrain: TerrainSpec, flight: FlightSpec) -> None:
    """Refuse vertical errors that leave no corridor: the floor rises and the ceiling falls by
    the DEM's and the navigation's vertical errors each (docs/design.md §18)."""
    allowance = terrain.vertical_error + flight.navigation_error.vertical
    if allowance and flight.max_agl - flight.margin - 2 * allowance < flight.clearance:
        raise InputError("flight.navigation_error", f"the vertical errors (DEM {terrain.vertical_error:g} m, "
                         f"navigation {flight.navigation_error.vertical:g} m) raise the floor and "
                         f"lower the ceiling by {allowance:g} m each: max_agl {flight.max_agl:g} m "
                         f"minus the margin {flight.margin:g} m leaves no room above the clearance "
                         f"{flight.clearance:g} m")


def parse_instance(text: str, *, base_dir: str | os.PathLike | None = None,
                   name: str | None = None, source: str | None = None) -> Instance:
    """Parse the text of an instance file.

    Parameters
    ----------
    text
        The JSON text.
    base_dir
        Folder that relative terrain file paths are resolved against.
    name
        Name used when the file has no ``name`` key (the file's stem, usually).
    source
        Where the text came from (a path), for error messages.

    Raises
    ------
    InputError
        When the text is not JSON (or nests too deeply, or repeats a key in an object) or
        breaks the format (an unknown or missing key, a wrong type, a value outside its sane
        range); the message names the key and why.
    """
    data = load_json(text, source or name or "instance")
    check_keys(data, "", ("format", "name", "terrain", "outposts", "uavs", "flight", "sensor",
                           "candidates", "starts", "fleet"), ("format", "terrain", "uavs"))
    if data["format"] != FORMAT:
        raise InputError("format", f"must be {FORMAT!r}, not {data['format']!r}")
    inst_name = data.get("name", name or "instance")
    if not isinstance(inst_name, str) or not inst_name:
        raise InputError("name", "must be a non-empty string")
    uavs = integer(data, "uavs", "", minimum=1, maximum=MAX_UAVS)
    starts = data.get("starts")
    fleet = None if data.get("fleet") is None else parse_fleet(data["fleet"], uavs, _POSITION)
    if fleet is not None and fleet.launch is not None and starts is not None:
        raise InputError("fleet.launch", "and starts both place the UAVs; give one of them "
                         "(launch sites are the take-off positions of a fleet)")
    terrain, flight = _parse_terrain(data["terrain"]), _parse_flight(data.get("flight", {}))
    _check_room_for_errors(terrain, flight)
    return Instance(
        name=inst_name,
        terrain=terrain,
        uavs=uavs,
        outposts=_parse_outposts(data.get("outposts", [])),
        flight=flight,
        sensor=_parse_sensor(data.get("sensor", {})),
        candidates=_parse_candidates(data.get("candidates", {})),
        starts=None if starts is None else _parse_starts(starts, uavs),
        fleet=fleet,
        base_dir=Path(base_dir) if base_dir is not None else None,
        sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
    )


def read_text(path: str | os.PathLike) -> str:
    """Read a UTF-8 text file.

    Raises
    ------
    InputError
        Naming the path, for a missing or unreadable file, a folder, a FIFO or device (never
        waited on), a symlink loop, or text that is not UTF-8.
    """
    path = Path(path)
    data = read_regular_bytes(path)
    try:
        # universal newlines, as Path.read_text gives them
        return data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError:
        raise InputError(str(path), "is not UTF-8 text") from None


def read_instance(path: str | os.PathLike) -> Instance:
    """Read and parse an instance file; terrain files are resolved relative to it."""
    path = Path(path)
    return parse_instance(read_text(path), base_dir=path.parent, name=path.stem, source=str(path))


def _outpost_to_dict(o: Outpost) -> dict:
    """An outpost's object; its errors only when stated, so files without them are unchanged."""
    out = {"x": o.x, "y": o.y, "mast": o.mast, "range": o.range}
    for key in ("position_error", "mast_error"):
        if getattr(o, key):
            out[key] = getattr(o, key)
    return out


def instance_to_dict(instance: Instance) -> dict:
    """The JSON object of an instance, with every key written out (defaults included)."""
    spec = instance.terrain
    terrain: dict[str, Any] = {}
    if spec.heights is not None:
        terrain["heights"] = [[None if math.isnan(h) else float(h) for h in row]
                              for row in spec.heights.tolist()]
    elif spec.file is not None:
        terrain["file"] = spec.file
        if spec.array is not None:
            terrain["array"] = spec.array
    else:
        g = spec.generator
        terrain["generator"] = {"family": g.family, "seed": g.seed, "rows": g.rows,
                                "cols": g.cols, "relief": g.relief}
    if spec.cell_size is not None:
        terrain["cell_size"] = list(spec.cell_size)
    if spec.origin is not None:
        terrain["origin"] = list(spec.origin)
    if spec.nodata is not None:
        terrain["nodata"] = "nan" if math.isnan(spec.nodata) else spec.nodata
    if spec.crs is not None:
        terrain["crs"] = spec.crs
    if not (spec.file or "").lower().endswith((".tif", ".tiff")):
        terrain["first_row"] = spec.first_row
    out: dict[str, Any] = {
        "format": FORMAT,
        "name": instance.name,
        "terrain": terrain,
        "outposts": [_outpost_to_dict(o) for o in instance.outposts],
        "uavs": instance.uavs,
        "flight": {"clearance": instance.flight.clearance, "max_agl": instance.flight.max_agl,
                   "margin": instance.flight.margin, "levels": instance.flight.levels},
        "sensor": {"range": instance.sensor.range},
        "candidates": {"stride": instance.candidates.stride, "max": instance.candidates.max},
    }
    cones = instance.sensor.cones
    if cones is not None:
        out["sensor"]["cones"] = {"theta0_deg": cones.theta0_deg,
                                  "theta_max_deg": cones.theta_max_deg,
                                  "partial_weight": cones.partial_weight,
                                  "opposite_deg": cones.opposite_deg}
    camera = instance.sensor.camera
    if camera is not None:
        out["sensor"]["camera"] = {"hfov": camera.hfov, "vfov": camera.vfov,
                                   "pitch": list(camera.pitch), "photo_time": camera.photo_time}
    if spec.vertical_error:
        terrain["vertical_error"] = spec.vertical_error
    navigation = instance.flight.navigation_error
    if navigation != NavigationError():
        out["flight"]["navigation_error"] = {"horizontal": navigation.horizontal,
                                             "vertical": navigation.vertical}
    if instance.starts is not None:
        out["starts"] = [list(s) for s in instance.starts]
    if instance.fleet is not None:
        out["fleet"] = fleet_to_dict(instance.fleet)
    return out


def format_instance(instance: Instance) -> str:
    """The instance as JSON text (the inverse of :func:`parse_instance`)."""
    return json.dumps(instance_to_dict(instance), indent=1) + "\n"


def write_instance(instance: Instance, path: str | os.PathLike, *, overwrite: bool = False) -> None:
    """Write an instance file atomically; an existing file is kept unless ``overwrite``."""
    write_text_atomic(path, format_instance(instance), overwrite=overwrite)
