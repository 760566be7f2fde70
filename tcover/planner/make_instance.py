"""An instance file for a DEM (``tcover make-instance``).

The instance refers to the DEM by its path relative to the instance file, so the two can move
together.  Outposts are given by longitude and latitude (WGS 84) or in the DEM's own
coordinates, and written in the instance's metre frame (docs/design.md §2): the DEM's CRS for a
projected DEM, the local frame of :mod:`tcover.formats.geo` for a geographic one.

A fleet section (docs/design.md §14) is written when any of its keys is given: launch sites placed
like the outposts (one shared by all UAVs, or one per UAV), and the speeds, limits, sorties,
turnaround, ``return`` and objective as given (the others keep the format's defaults).  Launch
sites must be inside the DEM and flyable: the node nearest each must be hidden from every
outpost with room between floor and ceiling, which is checked here (exposure and flight graph
only) so that a bad site is refused when the instance is made, not when it is first solved.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from tcover.errors import InputError
from tcover.formats.files import check_input_file
from tcover.formats.instance import parse_instance
from tcover.model.exposure import compute_exposure
from tcover.model.flight import build_flight_graph
from tcover.model.problem import check_memory
from tcover.model.terrain import load_terrain, terrain_shape
from tcover.model.uncertainty import errors_of

#: The fleet keys ``make_instance`` takes (``fleet=``), beside ``launch``.
FLEET_KEYS = ("cruise", "climb", "descent", "capture", "return", "endurance", "reserve",
              "max_length", "sorties", "turnaround", "objective")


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
                  candidates: dict | None = None, launch: list[list[float]] | None = None,
                  fleet: dict | None = None, errors: dict | None = None,
                  camera: dict | None = None) -> str:
    """The text of the instance (validated, terrain loaded, outposts inside it).

    ``outposts`` are ``[u, v, mast]`` or ``[u, v, mast, range]``: ``u, v`` longitude and
    latitude (``frame="lonlat"``) or the DEM's coordinates (``frame="crs"``); metres for mast
    and range.  ``launch`` holds ``[u, v]`` launch sites in the same frame: one shared by all
    UAVs, or one per UAV.  ``fleet`` maps :data:`FLEET_KEYS` to values (``None``: not given);
    with ``launch`` or any of them the instance gets a ``fleet`` section.  ``errors`` may give
    ``position`` and ``mast`` (every outpost's ``position_error`` and ``mast_error``), ``dem``
    (``terrain.vertical_error``) and ``navigation`` (``[horizontal, vertical]``), in metres
    (docs/design.md §18); unset or 0 writes no key.  ``camera`` is the ``sensor.camera``
    object (docs/design.md §19), written as given.

    Raises
    ------
    InputError
        For a DEM that is not a regular file (missing, a folder, a FIFO, a symlink loop), one too
        large to build in memory (checked from its header, before any value is read), options
        outside the instance format's ranges, outposts or launch sites outside the DEM, or a
        launch site that is not flyable.
    """
    dem, output = check_input_file(dem), Path(output)
    terrain: dict = {"file": os.path.relpath(dem.resolve(), output.resolve().parent)}
    if cell_size is not None:
        terrain["cell_size"] = cell_size
    if crs is not None:
        terrain["crs"] = crs
    if nodata is not None:
        terrain["nodata"] = nodata
    errors = {k: v for k, v in (errors or {}).items() if v}
    if "dem" in errors:
        terrain["vertical_error"] = errors["dem"]
    flight = dict(flight or {})
    if "navigation" in errors:
        flight["navigation_error"] = dict(zip(("horizontal", "vertical"), errors["navigation"],
                                              strict=True))
    data = {"format": "tcover-instance/1", "name": name or dem.stem, "uavs": uavs,
            "terrain": terrain, "flight": flight,
            "sensor": {"range": sensor_range, **({"cones": {}} if cones else {}),
                       **({"camera": camera} if camera else {})},
            "candidates": {k: v for k, v in (candidates or {}).items() if v is not None}}
    instance = parse_instance(json.dumps(data), base_dir=output.resolve().parent)
    _check_dem_memory(dem, instance)
    grid = load_terrain(instance.terrain, instance.base_dir)
    placed = []
    for k, (u, v, mast, *reach) in enumerate(outposts):
        x, y = _place(grid, frame, u, v, f"outpost {k + 1}", "outpost")
        placed.append({"x": round(x, 3), "y": round(y, 3), "mast": mast,
                       **({"range": reach[0]} if reach else {}),
                       **({"position_error": errors["position"]} if "position" in errors else {}),
                       **({"mast_error": errors["mast"]} if "mast" in errors else {})})
    data["outposts"] = placed
    section = _fleet_section(grid, frame, launch or [], fleet or {})
    if section is not None:
        data["fleet"] = section
    text = json.dumps(data, indent=1) + "\n"
    instance = parse_instance(text, base_dir=output.resolve().parent)
    if instance.fleet is not None and instance.fleet.launch is not None:
        _check_flyable(instance, grid)
    return text


def frame_metres(grid, frame: str, u: float, v: float) -> tuple[float, float]:
    """Metres in the instance's frame of a position given in ``frame`` (``lonlat``: needs the
    DEM's CRS; otherwise the CRS's own coordinates, or metres for a DEM without one)."""
    if frame == "lonlat":
        x, y = grid.georef.from_lonlat(u, v)
    elif grid.georef is not None:
        x, y = grid.georef.from_source(u, v)
    else:
        x, y = u, v
    return float(x), float(y)


def _place(grid, frame: str, u: float, v: float, where: str, option: str) -> tuple[float, float]:
    """Metres in the instance's frame of a position given in ``frame``, inside the DEM."""
    if frame == "lonlat" and grid.georef is None:
        raise InputError(option, "the DEM has no CRS, so longitude/latitude cannot "
                         "be placed; give --crs, or --frame crs with its coordinates")
    x, y = frame_metres(grid, frame, u, v)
    if not grid.contains(x, y):
        raise InputError(where, f"({u}, {v}) lies outside the DEM "
                         f"(x {grid.x0:.1f}..{grid.x1:.1f} m, y {grid.y0:.1f}..{grid.y1:.1f} "
                         "m in its frame)")
    return x, y


def _fleet_section(grid, frame: str, launch: list[list[float]], given: dict) -> dict | None:
    """The ``fleet`` object of the given keys (``None`` when none is given)."""
    unknown = set(given) - set(FLEET_KEYS)
    if unknown:
        raise TypeError(f"unknown fleet keys {sorted(unknown)}")
    given = {k: v for k, v in given.items() if v is not None}
    if not launch and not given:
        return None
    section: dict = {}
    speed = {k: given[k] for k in ("cruise", "climb", "descent", "capture") if k in given}
    if speed:
        section["speed"] = speed
    sites = []
    for k, (u, v) in enumerate(launch):
        x, y = _place(grid, frame, u, v, "launch" if len(launch) == 1 else f"launch {k + 1}",
                      "launch")
        sites.append([round(x, 3), round(y, 3)])
    if sites:
        section["launch"] = sites[0] if len(sites) == 1 else sites
    for key in ("return", "endurance", "reserve", "max_length", "sorties", "turnaround",
                "objective"):
        if key in given:
            section[key] = given[key]
    return section


def _check_flyable(instance, grid) -> None:
    """Refuse a launch site whose nearest node is not in the flight graph."""
    exposure = compute_exposure(grid, instance.outposts, instance.flight, errors_of(instance))
    graph = build_flight_graph(grid, exposure, instance.flight)
    sites = instance.fleet.launch
    for k, (x, y) in enumerate(sites):
        i, j = grid.nearest_node(x, y)
        if graph.graph_id[i * grid.nx + j] < 0:
            where = "launch" if len(sites) == 1 else f"launch {k + 1}"
            raise InputError(where, f"the node nearest ({x:.1f}, {y:.1f}) m is not flyable "
                             "(exposed to an outpost, nodata, or no room between floor and "
                             "ceiling)")
