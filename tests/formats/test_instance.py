"""Instance files: parse (text → data), read (path → data), write, and their defaults."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import ROOT, instance_dict
from tcover.errors import InputError
from tcover.formats.instance import (
    ConeSpec,
    FlightSpec,
    NavigationError,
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
    {"terrain": {"heights": [[1, 2], [3, 4]], "cell_size": 5, "vertical_error": 1.5},
     "outposts": [{"x": 1, "y": 2, "mast": 3, "position_error": 25, "mast_error": 2}],
     "flight": {"clearance": 5, "max_agl": 80, "margin": 1,
                "navigation_error": {"horizontal": 5, "vertical": 3}}},
])
def test_write_then_parse_gives_the_same_instance(tmp_path, extra):
    inst = parse_instance(json.dumps(instance_dict(**extra)))
    path = tmp_path / "again.json"
    write_instance(inst, path)
    _same(inst, read_instance(path))
    assert format_instance(read_instance(path)) == format_instance(inst)


def test_errors_default_to_zero_and_are_written_only_when_stated():
    inst = parse_instance(json.dumps(instance_dict()))
    assert inst.terrain.vertical_error == 0 and inst.outposts[0].position_error == 0
    assert inst.outposts[0].mast_error == 0 and inst.flight.navigation_error == NavigationError()
    text = format_instance(inst)
    for key in ("vertical_error", "position_error", "mast_error", "navigation_error"):
        assert key not in text


@pytest.mark.parametrize("flight, message", [
    ({"navigation_error": {"vertical": 40}}, "flight.navigation_error: the vertical errors"),
    ({"navigation_error": {"sideways": 1}}, "flight.navigation_error.sideways: unknown key"),
    ({"navigation_error": 5}, "flight.navigation_error: must be an object"),
])
def test_errors_that_leave_no_corridor_or_are_malformed_are_refused(flight, message):
    data = instance_dict()
    data["flight"] = dict(data["flight"], **flight)
    with pytest.raises(InputError) as info:
        parse_instance(json.dumps(data))
    assert str(info.value).startswith(message)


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


# --------------------------------------------------------------------------------------------
# Sane ranges: the values at each end are accepted, one step beyond is refused naming the key.

def _with(path: str, value, **others) -> dict:
    """``instance_dict()`` with the value at a dotted key path (``flight.levels``, ``outposts.0.x``)
    set, and ``others`` (``flight={...}``) merged into their sections first."""
    data = instance_dict(sensor={}, candidates={})
    for section, keys in others.items():
        data[section] = {**data[section], **keys}
    *parents, last = path.split(".")
    node = data
    for key in parents:
        node = node[int(key)] if key.isdigit() else node[key]
    node[int(last) if last.isdigit() else last] = value
    return data


@pytest.mark.parametrize("path, lowest, highest, beyond, message, others", [
    ("uavs", 1, 1000, 1001, "uavs: must be at most 1000, got 1001", {}),
    ("flight.levels", 1, 16, 17, "flight.levels: must be at most 16, got 17", {}),
    ("candidates.stride", 1, 100_000, 10**20,
     "candidates.stride: must be at most 100000, got 1.00e+20", {}),
    ("terrain.cell_size", 1e-3, 1e5, 5e-324,
     "terrain.cell_size[0]: must be at least 0.001 m, got 4.94066e-324", {}),
    ("terrain.cell_size", 1e-3, 1e5, 1e308,
     "terrain.cell_size[0]: must be at most 100000 m, got 1e+308", {}),
    ("terrain.origin", [-1e8, -1e8], [1e8, 1e8], [0, -1e308],
     "terrain.origin[1]: must be at least -1e+08 m, got -1e+308", {}),
    ("terrain.generator.relief", 0, 1e4, 1e308,
     "terrain.generator.relief: must be at most 10000 m, got 1e+308", {}),
    ("terrain.generator.rows", 2, 1_000_000, 10**7,
     "terrain.generator.rows: must be at most 1000000, got 10000000", {}),
    ("outposts.0.mast", 0, 1e4, 1e308, "outposts[0].mast: must be at most 10000 m, got 1e+308", {}),
    ("outposts.0.range", 1e-9, 1e6, 1e308, "outposts[0].range: must be at most 1e+06 m", {}),
    ("outposts.0.x", -1e8, 1e8, 1e308, "outposts[0].x: must be at most 1e+08 m", {}),
    ("starts", [[-1e8, 0], [0, 1e8]], [[1e8, 0], [0, -1e8]], [[0, 0], [1e308, 0]],
     "starts[1][0]: must be at most 1e+08 m", {}),
    ("flight.clearance", 0, 9990, 1e308, "flight.clearance: must be at most 10000 m",
     {"flight": {"max_agl": 1e4}}),
    ("flight.max_agl", 7, 1e4, 1e308, "flight.max_agl: must be at most 10000 m", {}),
    ("flight.margin", 1e-9, 75, 1e308, "flight.margin: must be at most 10000 m", {}),
    ("sensor.range", 1e-9, 1e6, 1e308, "sensor.range: must be at most 1e+06 m", {}),
    ("outposts.0.position_error", 0, 1e4, 1e308,
     "outposts[0].position_error: must be at most 10000 m", {}),
    ("outposts.0.mast_error", 0, 1e4, -1, "outposts[0].mast_error: must not be negative", {}),
    ("terrain.vertical_error", 0, 30, -0.5, "terrain.vertical_error: must not be negative", {}),
    ("flight.navigation_error", {"horizontal": 0}, {"horizontal": 1e4}, {"horizontal": -1},
     "flight.navigation_error.horizontal: must not be negative", {}),
])
def test_every_quantity_has_a_stated_sane_range(path, lowest, highest, beyond, message, others):
    for value in (lowest, highest):
        parse_instance(json.dumps(_with(path, value, **others)))  # accepted
    with pytest.raises(InputError) as info:
        parse_instance(json.dumps(_with(path, beyond, **others)))
    assert str(info.value).startswith(message)


# JSON that Python reads as inf, NaN or an integer beyond any double.
_RAW = ('{"format": "tcover-instance/1", "uavs": %(uavs)s, "terrain": {"heights": [[0, 1], '
        '[1, 2]], "cell_size": %(cell)s, "nodata": %(nodata)s}, "outposts": [{"x": 0, "y": 0, '
        '"mast": %(mast)s}]}')
_OK = {"uavs": "1", "cell": "1", "nodata": "-9999", "mast": "5"}


@pytest.mark.parametrize("key, text, message", [
    ("uavs", "1e400", "uavs: must be an integer, not a number"),
    ("cell", "1e400", "terrain.cell_size[0]: must be at most 100000 m, got inf"),
    ("cell", "[1, NaN]", "terrain.cell_size[1]: must be a number, not NaN"),
    ("mast", "1" + "0" * 400, "outposts[0].mast: must be at most 10000 m, got inf"),
    ("nodata", "-1" + "0" * 400, "terrain.nodata: must be a finite number or \"nan\""),
    ("nodata", "Infinity", "terrain.nodata: must be a finite number or \"nan\""),
])
def test_numbers_beyond_a_double_are_refused_not_overflowed(key, text, message):
    parse_instance(_RAW % _OK)
    with pytest.raises(InputError) as info:
        parse_instance(_RAW % {**_OK, key: text})
    assert str(info.value) == message


def test_a_repeated_key_is_refused_with_its_path():
    text = json.dumps(instance_dict(), indent=1)
    with pytest.raises(InputError, match=r"^uavs: duplicate key"):
        parse_instance(text.replace('"uavs": 2', '"uavs": 2, "uavs": 3'))
    with pytest.raises(InputError, match=r"^outposts\[0\]\.mast: duplicate key"):
        parse_instance(text.replace('"mast": 5', '"mast": 5, "mast": 500'))
    with pytest.raises(InputError, match=r"^terrain\.generator\.seed: duplicate key"):
        parse_instance(text.replace('"seed": 1', '"seed": 1, "seed": 2'))


def test_nesting_deeper_than_the_stack_is_refused_with_one_line():
    # 100,000 levels exhaust json's own stack; 65 would exhaust later recursive steps' sooner
    # or later, and no instance needs more than 4
    valid = json.dumps(instance_dict())
    for text in ("[" * 100_000 + "]" * 100_000, '{"a": ' * 100_000 + "1" + "}" * 100_000,
                 valid[:-1] + ', "name": ' + "[" * 65 + "]" * 65 + "}"):
        with pytest.raises(InputError) as info:
            parse_instance(text, source="deep.json")
        assert str(info.value) == ("deep.json: is nested too deeply (more than 64 levels of "
                                   "arrays and objects)")


def test_an_instance_that_is_not_a_regular_file_is_refused_without_waiting(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo.json")
    (tmp_path / "loop.json").symlink_to("loop.json")
    (tmp_path / "dangling.json").symlink_to("nowhere.json")
    (tmp_path / "folder.json").mkdir()
    for name, why in (("fifo.json", "is a FIFO, not a regular file"),
                      ("loop.json", "is a symlink loop"),
                      ("dangling.json", "is a symlink to a missing file"),
                      ("folder.json", "is a folder, not a file"),
                      ("absent.json", "no such file")):
        with pytest.raises(InputError) as info:
            read_instance(tmp_path / name)
        assert str(info.value) == f"{tmp_path / name}: {why}"


def test_reading_keeps_the_digest_of_the_text_with_universal_newlines(tmp_path):
    text = json.dumps(instance_dict(), indent=1)
    (tmp_path / "crlf.json").write_bytes(text.replace("\n", "\r\n").encode())
    assert read_instance(tmp_path / "crlf.json").sha256 == parse_instance(text).sha256
