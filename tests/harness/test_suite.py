"""Suite specs (``tcover-suite/1``): the same spec gives the same files, and a hostile spec --
a name that writes outside the folder, a margin with no room, a string cell size -- is refused
naming the key, before any file is written."""

from __future__ import annotations

import json

import pytest

from conftest import ROOT
from tcover.cli import main
from tcover.errors import InputError
from tcover.harness.suite import expand_suite, write_suite


def _spec(**instance) -> dict:
    """A one-instance spec: a 10×10 generated terrain of 10 m cells with random outposts."""
    item = {"name": "one", "terrain": {"generator": {"family": "hills", "seed": 1, "rows": 10,
                                                      "cols": 10}, "cell_size": 10},
            "outposts": {"random": 2, "seed": 1, "mast": 3, "margin": 10}, "uavs": 1}
    item.update(instance)
    return {"format": "tcover-suite/1", "instances": [item]}


@pytest.mark.parametrize("folder", ["small", "suite45"])
def test_the_shipped_specs_expand_to_the_committed_files_byte_for_byte(folder, tmp_path):
    source = ROOT / "instances" / folder
    for path in write_suite(source / "spec.json", tmp_path / folder):
        assert path.read_bytes() == (source / path.name).read_bytes(), path.name


@pytest.mark.parametrize("name", ["../escape", "sub/dir", "/tmp/absolute", "..", ".hidden",
                                  "a\\\\b", "", "optima", "spec"])
def test_instance_names_must_be_plain_file_stems(name):
    with pytest.raises(InputError) as info:
        expand_suite(json.dumps(_spec(name=name)))
    assert str(info.value).startswith("instances[0].name: ")


@pytest.mark.parametrize("instance, message", [
    ({"outposts": {"random": 1, "seed": 1, "margin": 46}},
     "instances[0].outposts.margin: 46 m leaves no room: the terrain is 90 × 90 m, so the margin "
     "can be at most half its narrower side, 45 m"),
    ({"terrain": {"generator": {"family": "hills", "seed": 1}, "cell_size": "10"}},
     "instances[0].terrain.cell_size: must be a number or a list of two numbers, not a string"),
    ({"terrain": {"generator": {"family": "hills", "seed": 1}, "cell_size": 1e308}},
     "instances[0].terrain.cell_size[0]: must be at most 100000, got 1e+308"),
    ({"terrain": {"generator": {"family": "hills", "seed": 1}}},
     "instances[0].terrain.cell_size: missing required key"),
    ({"outposts": {"random": 10**9, "seed": 1}},
     "instances[0].outposts.random: must be at most 1000, got 1000000000"),
    ({"outposts": {"random": 1, "seed": 1, "mast": 1e308}},
     "instances[0].outposts.mast: must be at most 10000 m, got 1e+308"),
    ({"uavs": 10**7}, "instances[0] (one): uavs: must be at most 1000, got 10000000"),
])
def test_hostile_instances_are_refused_naming_the_key(instance, message):
    with pytest.raises(InputError) as info:
        expand_suite(json.dumps(_spec(**instance)))
    assert str(info.value) == message


def test_a_margin_of_half_the_terrain_puts_the_outposts_in_its_centre():
    (data,) = expand_suite(json.dumps(_spec(outposts={"random": 2, "seed": 1, "margin": 45})))
    assert [(o["x"], o["y"]) for o in data["outposts"]] == [(45.0, 45.0), (45.0, 45.0)]


@pytest.mark.parametrize("text, message", [
    ('{"format": "tcover-suite/1", "instances": [], "instances": []}',
     "instances: duplicate key"),
    ("[" * 100_000 + "]" * 100_000, "spec.json: is nested too deeply"),
])
def test_a_spec_with_repeated_keys_or_deep_nesting_is_refused(text, message, tmp_path, capsys):
    spec = tmp_path / "spec.json"
    spec.write_text(text)
    assert main(["suite", str(spec), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not (tmp_path / "out").exists()


def test_a_name_that_would_escape_the_folder_writes_nothing(tmp_path, capsys):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(_spec(name="../escaped")))
    assert main(["suite", str(spec), "-o", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.startswith("tcover: error: instances[0].name: '../escaped' "
                                              "is not a plain file name")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.json"]
