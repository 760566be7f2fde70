"""Instance suites: a checked-in spec (``tcover-suite/1``) expanded into instance files.

A spec holds ``defaults`` (any instance keys) and a list of ``instances``, each a partial
instance merged over the defaults (objects merge key by key, everything else replaces).  An
instance's ``outposts`` may be a list, or ``{"random": n, "seed": s, "mast": m}`` (optional
``range``, ``margin`` in metres kept from the border): ``n`` outposts placed uniformly at random
from the seed inside the terrain's extent.  Every expanded instance is parsed (so a bad spec is
refused with the key that is wrong) and written as ``DIR/<name>.json``.  The same spec always
gives the same files.
"""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from tcover.errors import InputError
from tcover.files import write_text_atomic
from tcover.instance import parse_instance, read_text
from tcover.validate import check_keys, integer, number

FORMAT = "tcover-suite/1"


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _extent(terrain: dict, where: str) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) of a generated terrain (only generators can place random outposts)."""
    gen = terrain.get("generator")
    if not isinstance(gen, dict):
        raise InputError(f"{where}.outposts", "random outposts need a generated terrain")
    cell = terrain.get("cell_size")
    dx, dy = (cell, cell) if isinstance(cell, (int, float)) else tuple(cell)
    x0, y0 = terrain.get("origin", (0.0, 0.0))
    return (x0, y0, x0 + (gen.get("cols", 64) - 1) * dx, y0 + (gen.get("rows", 64) - 1) * dy)


def _random_outposts(spec: Any, terrain: dict, where: str) -> list[dict]:
    where = f"{where}.outposts"
    check_keys(spec, where, ("random", "seed", "mast", "range", "margin"), ("random", "seed"))
    count = integer(spec, "random", where, minimum=0)
    rng = np.random.default_rng(integer(spec, "seed", where, minimum=0))
    mast = number(spec, "mast", where, 10.0, nonnegative=True)
    reach = number(spec, "range", where, None, positive=True, nullable=True)
    margin = number(spec, "margin", where, 0.0, nonnegative=True)
    x0, y0, x1, y1 = _extent(terrain, where)
    outposts = []
    for _ in range(count):
        x, y = rng.uniform([x0 + margin, y0 + margin], [x1 - margin, y1 - margin])
        outposts.append({"x": round(float(x), 3), "y": round(float(y), 3), "mast": mast,
                         **({"range": reach} if reach is not None else {})})
    return outposts


def expand_suite(text: str, source: str = "suite") -> list[dict]:
    """The instance objects of a suite spec, in order (each validated by the instance parser)."""
    try:
        spec = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(source, f"not valid JSON ({exc.msg} at line {exc.lineno}, column "
                         f"{exc.colno})") from None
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
    instances = expand_suite(read_text(spec_path), source=str(spec_path))
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / f"{data['name']}.json" for data in instances]
    if not overwrite:
        for path in paths:
            if path.exists():
                raise InputError(str(path), "already exists (pass --overwrite to replace it)")
    for data, path in zip(instances, paths, strict=True):
        write_text_atomic(path, json.dumps(data, indent=1) + "\n", overwrite=True)
    return paths


def suite_instances(folder: str | os.PathLike) -> list[Path]:
    """The instance files of a suite folder (``*.json`` other than known side files), sorted."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(str(folder), "is not a folder of instance files")
    skip = {"optima.json", "gaps.json", "spec.json", "suite.json"}
    paths = sorted(p for p in folder.glob("*.json") if p.name not in skip)
    if not paths:
        raise InputError(str(folder), "holds no instance files")
    return paths
