"""Instance suites: a checked-in spec (``tcover-suite/1``) expanded into instance files.

A spec holds ``defaults`` (any instance keys) and a list of ``instances``, each a partial
instance merged over the defaults (objects merge key by key, everything else replaces).  An
instance's ``outposts`` may be a list, or ``{"random": n, "seed": s, "mast": m}`` (optional
``range``, ``margin`` in metres kept from the border): ``n`` outposts placed uniformly at random
from the seed inside the terrain's extent (the margin at most half its narrower side).  Every
expanded instance is parsed (so a bad spec is refused with the key that is wrong) and written as
``DIR/<name>.json``; a name must therefore be a plain file stem (no ``/``, ``\\``, ``..`` or
leading ``.``), so no spec writes outside ``DIR``.  The same spec always gives the same files.
"""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from tcover.errors import InputError
from tcover.formats.files import check_output_folder, write_text_atomic
from tcover.formats.instance import (
    MAX_ABOVE_TERRAIN_M,
    MAX_ABS_POSITION_M,
    MAX_CELL_M,
    MAX_GRID_SIDE,
    MAX_RANGE_M,
    parse_instance,
    read_text,
)
from tcover.formats.validate import check_keys, integer, load_json, number, pair

FORMAT = "tcover-suite/1"
#: File stems a suite folder keeps for its own files (not instances; never overwritten by one).
SIDE_FILES = ("optima", "gaps", "spec", "suite")
#: At most this many random outposts per instance.
MAX_RANDOM_OUTPOSTS = 1000


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _extent(terrain: Any, where: str) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) of a generated terrain (only generators can place random outposts);
    ``where`` is the instance's key path."""
    gen = terrain.get("generator") if isinstance(terrain, dict) else None
    if not isinstance(gen, dict):
        raise InputError(f"{where}.outposts", "random outposts need a generated terrain")
    if "cell_size" not in terrain:
        raise InputError(f"{where}.terrain.cell_size", "missing required key")
    # the instance format's ranges, so that the extent is finite (the instance parser checks
    # the rest once the outposts are drawn)
    dx, dy = pair(terrain["cell_size"], f"{where}.terrain.cell_size", positive=True,
                  maximum=MAX_CELL_M)
    x0, y0 = pair(terrain.get("origin", 0.0), f"{where}.terrain.origin",
                  minimum=-MAX_ABS_POSITION_M, maximum=MAX_ABS_POSITION_M, unit="m")
    cols = integer(gen, "cols", f"{where}.terrain.generator", 64, minimum=2,
                   maximum=MAX_GRID_SIDE)
    rows = integer(gen, "rows", f"{where}.terrain.generator", 64, minimum=2,
                   maximum=MAX_GRID_SIDE)
    return x0, y0, x0 + (cols - 1) * dx, y0 + (rows - 1) * dy


def _check_margin(margin: float, extent: tuple[float, float, float, float], where: str) -> None:
    """Refuse a border margin that leaves no room inside the terrain (over half its narrower
    side: the draw would silently fall outside the margin, or the terrain)."""
    width, height = extent[2] - extent[0], extent[3] - extent[1]
    if 2 * margin > min(width, height):
        raise InputError(f"{where}.margin", f"{margin:g} m leaves no room: the terrain is "
                         f"{width:g} × {height:g} m, so the margin can be at most half its "
                         f"narrower side, {min(width, height) / 2:g} m")


def _random_outposts(spec: Any, terrain: dict, where: str) -> list[dict]:
    extent = _extent(terrain, where)
    where = f"{where}.outposts"
    check_keys(spec, where, ("random", "seed", "mast", "range", "margin"), ("random", "seed"))
    count = integer(spec, "random", where, minimum=0, maximum=MAX_RANDOM_OUTPOSTS)
    rng = np.random.default_rng(integer(spec, "seed", where, minimum=0))
    mast = number(spec, "mast", where, 10.0, nonnegative=True, maximum=MAX_ABOVE_TERRAIN_M,
                  unit="m")
    reach = number(spec, "range", where, None, positive=True, nullable=True,
                   maximum=MAX_RANGE_M, unit="m")
    margin = number(spec, "margin", where, 0.0, nonnegative=True)
    _check_margin(margin, extent, where)
    x0, y0, x1, y1 = extent
    outposts = []
    for _ in range(count):
        x, y = rng.uniform([x0 + margin, y0 + margin], [x1 - margin, y1 - margin])
        outposts.append({"x": round(float(x), 3), "y": round(float(y), 3), "mast": mast,
                         **({"range": reach} if reach is not None else {})})
    return outposts


def _check_name(name: str, where: str) -> None:
    """Refuse an instance name that is not a plain file stem: it becomes ``<name>.json`` in
    the output folder, so ``../x`` or ``/tmp/x`` would write outside it."""
    if (not name or "/" in name or "\\" in name or ".." in name or "\0" in name
            or name.startswith(".")):
        raise InputError(f"{where}.name", f"{name!r} is not a plain file name (no '/', '\\', "
                         "'..' or leading '.'): it names the instance's file in the output folder")
    if name in SIDE_FILES:
        raise InputError(f"{where}.name", f"{name!r} is reserved for the suite folder's "
                         f"{name}.json")


def expand_suite(text: str, source: str = "suite") -> list[dict]:
    """The instance objects of a suite spec, in order (each validated by the instance parser).

    Raises
    ------
    InputError
        Naming the key: for text that is not JSON (or nested too deeply, or with a repeated
        key), an unknown or missing key, a name that is not a plain file stem or appears twice,
        random outposts whose margin leaves no room, or an instance the instance format refuses.
    """
    spec = load_json(text, source)
    check_keys(spec, "", ("format", "description", "defaults", "instances"),
               ("format", "instances"), root="suite")
    if spec["format"] != FORMAT:
        raise InputError("format", f"must be {FORMAT!r}, not {spec['format']!r}")
    defaults = spec.get("defaults", {})
    if not isinstance(defaults, dict) or not isinstance(spec["instances"], list):
        raise InputError("instances", "defaults must be an object and instances a list")
    out, names = [], set()
    for k, item in enumerate(spec["instances"]):
        where = f"instances[{k}]"
        if not isinstance(item, dict) or not isinstance(item.get("name"), str):
            raise InputError(where, "must be an object with a name")
        _check_name(item["name"], where)
        data = _merge({"format": "tcover-instance/1"} | defaults, item)
        if isinstance(data.get("outposts"), dict):
            data["outposts"] = _random_outposts(data["outposts"], data.get("terrain", {}), where)
        if data["name"] in names:
            raise InputError(f"{where}.name", f"{data['name']!r} appears twice")
        names.add(data["name"])
        try:
            parse_instance(json.dumps(data))
        except InputError as exc:
            raise InputError(f"{where} ({data['name']}): {exc.where}", exc.why) from None
        out.append(data)
    return out


def write_suite(spec_path: str | os.PathLike, folder: str | os.PathLike, *,
                overwrite: bool = False) -> list[Path]:
    """Expand a suite spec into instance files in ``folder``; returns their paths."""
    folder = check_output_folder(folder)
    instances = expand_suite(read_text(spec_path), source=str(spec_path))
    paths = [folder / f"{data['name']}.json" for data in instances]
    if not overwrite:
        for path in paths:
            if path.exists() or path.is_symlink():
                raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    folder.mkdir(parents=True, exist_ok=True)
    for data, path in zip(instances, paths, strict=True):
        write_text_atomic(path, json.dumps(data, indent=1) + "\n", overwrite=True)
    return paths


def suite_instances(folder: str | os.PathLike) -> list[Path]:
    """The instance files of a suite folder (``*.json`` other than known side files), sorted."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(str(folder), "is not a folder of instance files")
    skip = {f"{name}.json" for name in SIDE_FILES}
    paths = sorted(p for p in folder.glob("*.json") if p.name not in skip)
    if not paths:
        raise InputError(str(folder), "holds no instance files")
    return paths
