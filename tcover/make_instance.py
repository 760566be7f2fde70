"""An instance file for a DEM (``tcover make-instance``).

The instance refers to the DEM by its path relative to the instance file, so the two can move
together.  Outposts are given by longitude and latitude (WGS 84) or in the DEM's own
coordinates, and written in the instance's metre frame (DESIGN.md §1): the DEM's CRS for a
projected DEM, the local frame of :mod:`tcover.geo` for a geographic one.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from tcover.errors import InputError
from tcover.files import check_input_file
from tcover.instance import parse_instance
from tcover.problem import check_memory
from tcover.terrain import load_terrain, terrain_shape


def _check_dem_memory(dem: Path, instance) -> None:
    """Refuse a DEM whose instance could not be built in memory, naming the DEM (an instance
    nobody can build is no use, and loading it alone may not fit)."""
    try:
        check_memory(terrain_shape(instance.terrain, instance.base_dir), instance)
    except InputError as exc:
        if exc.where != "terrain":
            raise
        raise InputError(str(dem), exc.why) from None


def make_instance(dem: str | os.PathLike, output: str | os.PathLike, *, uavs: int,
                  outposts: list[list[float]], frame: str = "lonlat", name: str | None = None,
                  cell_size: float | None = None, crs: str | None = None,
                  nodata: float | None = None, flight: dict | None = None,
                  sensor_range: float | None = None, cones: bool = False,
                  candidates: dict | None = None) -> str:
    """The text of the instance (validated, terrain loaded, outposts inside it).

    ``outposts`` are ``[u, v, mast]`` or ``[u, v, mast, range]``: ``u, v`` longitude and
    latitude (``frame="lonlat"``) or the DEM's coordinates (``frame="crs"``); metres for mast
    and range.

    Raises
    ------
    InputError
        For a DEM that is not a regular file (missing, a folder, a FIFO, a symlink loop), one too
        large to build in memory (checked from its header, before any value is read), options
        outside the instance format's ranges, or outposts outside the DEM.
    """
    dem, output = check_input_file(dem), Path(output)
    terrain: dict = {"file": os.path.relpath(dem.resolve(), output.resolve().parent)}
    if cell_size is not None:
        terrain["cell_size"] = cell_size
    if crs is not None:
        terrain["crs"] = crs
    if nodata is not None:
        terrain["nodata"] = nodata
    data = {"format": "tcover-instance/1", "name": name or dem.stem, "uavs": uavs,
            "terrain": terrain, "flight": flight or {},
            "sensor": {"range": sensor_range, **({"cones": {}} if cones else {})},
            "candidates": {k: v for k, v in (candidates or {}).items() if v is not None}}
    instance = parse_instance(json.dumps(data), base_dir=output.resolve().parent)
    _check_dem_memory(dem, instance)
    grid = load_terrain(instance.terrain, instance.base_dir)
    placed = []
    for k, (u, v, mast, *reach) in enumerate(outposts):
        if frame == "lonlat":
            if grid.georef is None:
                raise InputError("--outpost", "the DEM has no CRS, so longitude/latitude cannot "
                                 "be placed; give --crs, or --frame crs with its coordinates")
            x, y = grid.georef.from_lonlat(u, v)
        elif grid.georef is not None:
            x, y = grid.georef.from_source(u, v)
        else:
            x, y = u, v
        x, y = float(x), float(y)
        if not grid.contains(x, y):
            raise InputError(f"--outpost {k + 1}", f"({u}, {v}) lies outside the DEM "
                             f"(x {grid.x0:.1f}..{grid.x1:.1f} m, y {grid.y0:.1f}..{grid.y1:.1f} "
                             "m in its frame)")
        placed.append({"x": round(x, 3), "y": round(y, 3), "mast": mast,
                       **({"range": reach[0]} if reach else {})})
    data["outposts"] = placed
    text = json.dumps(data, indent=1) + "\n"
    parse_instance(text, base_dir=output.resolve().parent)
    return text
