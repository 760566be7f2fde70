"""Instance files: parse (text → data), read (path → data), write, and their defaults."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import ROOT, instance_dict
from tcover.errors import InputError
from tcover.instance import (
    ConeSpec,
    FlightSpec,
    format_instance,
    parse_instance,
    read_instance,
    write_instance,
)


def _same(a, b):
    """Instances equal in every field but where they were read from."""
    fields = [f.name for f in dataclasses.fields(a) if f.name not in ("base_dir", "sha256",
                                                                       "terrain")]
    assert all(getattr(a, f) == getattr(b, f) for f in fields)
    ta, tb = a.terrain, b.terrain
    assert (ta.heights is None) == (tb.heights is None)
    if ta.heights is not None:
        np.testing.assert_array_equal(ta.heights, tb.heights)
    assert dataclasses.replace(ta, heights=None) == dataclasses.replace(tb, heights=None)


def test_defaults_fill_every_optional_key():
    inst = parse_instance(json.dumps({"format": "tcover-instance/1", "uavs": 1,
                                      "terrain": {"heights": [[0, 1], [2, 3]], "cell_size": 5}}))
    assert inst.outposts == ()
    assert inst.flight == FlightSpec(clearance=10.0, max_agl=120.0, margin=1.0, levels=2)
    assert inst.sensor.range is None and inst.sensor.cones is None
    assert inst.candidates.stride == 1 and inst.candidates.max is None
    assert inst.starts is None
    assert inst.terrain.cell_size == (5.0, 5.0) and inst.terrain.origin is None
    assert inst.terrain.first_row == "south"
    assert inst.name == "instance"


def test_cones_take_their_defaults_key_by_key():
    inst = parse_instance(json.dumps(instance_dict(sensor={"cones": {"theta0_deg": 20}})))
    assert inst.sensor.cones == ConeSpec(theta0_deg=20.0, theta_max_deg=60.0,
                                         partial_weight=0.5, opposite_deg=120.0)


def test_cell_size_may_differ_along_x_and_y():
    inst = parse_instance(json.dumps(instance_dict()))
    assert inst.terrain.cell_size == (10.0, 12.0)


@pytest.mark.parametrize("extra", [
    {},
    {"sensor": {"range": 300, "cones": {"theta0_deg": 25, "theta_max_deg": 70,
                                        "partial_weight": 0.4, "opposite_deg": 110}},
     "starts": [[10, 20], [30, 40]], "candidates": {"stride": 2, "max": 50}},
    {"terrain": {"heights": [[1, None], [3, 4]], "cell_size": [2, 3], "origin": [100, 200],
                 "nodata": "nan", "first_row": "north"}},
])
def test_write_then_parse_gives_the_same_instance(tmp_path, extra):
    inst = parse_instance(json.dumps(instance_dict(**extra)))
    path = tmp_path / "again.json"
    write_instance(inst, path)
    _same(inst, read_instance(path))
    assert format_instance(read_instance(path)) == format_instance(inst)


def test_write_refuses_to_overwrite_unless_asked(tmp_path):
    inst = parse_instance(json.dumps(instance_dict()))
    path = tmp_path / "inst.json"
    write_instance(inst, path)
    with pytest.raises(InputError, match="already exists"):
        write_instance(inst, path)
    write_instance(dataclasses.replace(inst, uavs=5), path, overwrite=True)
    assert read_instance(path).uavs == 5
    assert [p.name for p in tmp_path.iterdir()] == ["inst.json"]  # no temporary files left


def test_read_records_the_digest_and_the_folder(tmp_path):
    text = json.dumps(instance_dict())
    (tmp_path / "a.json").write_text(text)
    inst = read_instance(tmp_path / "a.json")
    assert inst.base_dir == tmp_path
    assert len(inst.sha256) == 64
    assert inst.sha256 == parse_instance(text).sha256
    assert inst.name == "small"


def test_the_shipped_demo_reads():
    inst = read_instance(ROOT / "instances" / "demo.json")
    assert inst.name == "demo" and inst.uavs == 3 and len(inst.outposts) == 2


def test_heights_null_is_nodata_when_declared():
    inst = parse_instance(json.dumps(instance_dict(terrain={"heights": [[1, None], [3, 4]],
                                                            "cell_size": 1, "nodata": "nan"})))
    assert np.isnan(inst.terrain.heights[0, 1])


def test_written_files_get_the_usual_permissions(tmp_path):
    import os
    import stat

    inst = parse_instance(json.dumps(instance_dict()))
    path = tmp_path / "inst.json"
    write_instance(inst, path)
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
