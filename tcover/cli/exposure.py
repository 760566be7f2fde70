"""``tcover exposure``: the exposure surface (or the hidden ceiling) as a georeferenced raster."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tcover.cli.common import EXIT_OK
from tcover.errors import InputError
from tcover.formats.files import check_output_file
from tcover.formats.geo import write_raster
from tcover.formats.instance import read_instance
from tcover.model.exposure import compute_exposure
from tcover.model.problem import check_memory
from tcover.model.terrain import load_terrain, terrain_shape
from tcover.model.uncertainty import errors_of


def cmd_exposure(args: argparse.Namespace) -> int:

    if Path(args.output).suffix.lower() not in (".tif", ".tiff", ".npy"):
        raise InputError(args.output, "must end in .tif, .tiff or .npy")

    check_output_file(args.output, args.overwrite)
    instance = read_instance(args.instance)
    check_memory(terrain_shape(instance.terrain, instance.base_dir), instance)
    terrain = load_terrain(instance.terrain, instance.base_dir)
    exposure = compute_exposure(terrain, instance.outposts, instance.flight, errors_of(instance))
    layer = {"exposure": exposure.exposure_ceiling, "ceiling": exposure.ceiling,
             "hidden-agl": exposure.exposure_ceiling - terrain.heights}[args.layer]
    values = np.where(terrain.valid, layer, np.nan)
    write_raster(args.output, values, terrain, overwrite=args.overwrite)
    if terrain.georef is None and not args.output.endswith(".npy"):
        print("tcover: note: the instance has no CRS; the raster is in its local metres",
              file=sys.stderr)
    seen = np.isfinite(values)
    print(f"wrote {args.output}: {args.layer}, {terrain.ny} × {terrain.nx} cells, "
          f"{int(seen.sum())} seen by an outpost at some altitude, "
          f"{int((terrain.valid & ~seen).sum())} never (+inf)")
    return EXIT_OK
