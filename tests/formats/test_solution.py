"""Solution files: written atomically, read back losslessly, malformed ones refused."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import instances
from conftest import build
from tcover.errors import InputError
from tcover.formats.solution import format_solution, parse_solution, read_solution, write_solution
from tcover.solve import solve


@pytest.fixture(scope="module")
def solution():
    return solve(build(instances.cones()), "pdv", seed=3)


def test_write_then_read_is_lossless(solution, tmp_path):
    path = tmp_path / "s.json"
    write_solution(solution, path)
    again = read_solution(path)
    for f in dataclasses.fields(solution):
        if f.name != "uavs":
            assert getattr(again, f.name) == getattr(solution, f.name), f.name
    for a, b in zip(again.uavs, solution.uavs, strict=True):
        np.testing.assert_array_equal(a.viewpoints, b.viewpoints)
        np.testing.assert_array_equal(a.flight, b.flight)
        assert a.length == b.length
    assert format_solution(again) == format_solution(solution)


def test_the_flown_length_is_recomputed_from_the_polylines_not_read_from_the_file(solution):
    """A reader's check of a file: ``flown_length`` sums the flights, whatever ``length`` says."""
    data = json.loads(format_solution(solution))
    data["uavs"][0]["length"] += 100.0
    data["total_length"] += 100.0
    forged = parse_solution(json.dumps(data))
    assert forged.total_length == pytest.approx(solution.total_length + 100.0)
    assert forged.flown_length() == pytest.approx(solution.total_length, rel=1e-12)
    assert forged.uavs[0].flown_length == pytest.approx(solution.uavs[0].length, rel=1e-12)


def test_the_file_has_the_documented_keys(solution):
    data = json.loads(format_solution(solution))
    assert data["format"] == "tcover-solution/1"
    assert set(data) == {"format", "instance", "solver", "params", "seed", "status", "uavs",
                         "total_length", "coverage", "runtime_s", "lower_bound", "gap",
                         "statistics"}
    assert set(data["instance"]) == {"name", "sha256"}
    assert set(data["uavs"][0]) == {"viewpoints", "flight", "length"}
    assert set(data["coverage"]) == {"seen", "coverable", "targets", "uncoverable"}
    assert data["lower_bound"] is None and data["gap"] is None
    assert data["params"] == {"alpha": 0.7, "beta": 0.22}


def test_existing_files_are_kept_unless_overwrite(solution, tmp_path):
    path = tmp_path / "s.json"
    path.write_text("precious")
    with pytest.raises(InputError, match="already exists"):
        write_solution(solution, path)
    assert path.read_text() == "precious"
    write_solution(solution, path, overwrite=True)
    assert read_solution(path).solver == "pdv"


def test_an_infeasible_solution_states_no_length(solution):
    failed = dataclasses.replace(solution, status="infeasible", total_length=math.inf)
    text = format_solution(failed)
    assert json.loads(text)["total_length"] is None
    assert parse_solution(text).total_length == math.inf


def _nested(depth: int) -> list:
    value: list = []
    for _ in range(depth - 1):
        value = [value]
    return value


def _broken(solution, edit):
    data = json.loads(format_solution(solution))
    edit(data)
    return json.dumps(data)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.pop("uavs"), "uavs: missing required key"),
    (lambda d: d.update(format="tcover-solution/0"), "format: must be 'tcover-solution/1'"),
    (lambda d: d.update(status="great"), "status: must be one of feasible"),
    (lambda d: d.update(total_length=None), "total_length: is null, which only an infeasible"),
    (lambda d: d["uavs"][0].update(flight=[[1, 2]]), "uavs[0].flight[0]: must be a point"),
    (lambda d: d["uavs"][1].update(length=-1), "uavs[1].length: must not be negative"),
    (lambda d: d["coverage"].pop("seen"), "coverage.seen: missing required key"),
    (lambda d: d.update(extra=1), "extra: unknown key"),
    (lambda d: d["uavs"][0].update(flight=[]), "uavs[0].flight: is empty but the UAV has"),
    (lambda d: d.update(statistics={"deep": _nested(100)}),
     "solution: is nested too deeply (more than 64 levels of arrays and objects)"),
])
def test_malformed_solutions_name_the_key(solution, edit, message):
    with pytest.raises(InputError) as info:
        parse_solution(_broken(solution, edit))
    assert message in str(info.value)


@pytest.mark.parametrize("edit, message", [
    # json.loads would raise RecursionError (a traceback) on these
    (lambda t: "[" * 100_000 + "]" * 100_000, "solution: is nested too deeply"),
    (lambda t: t.replace('"statistics": {', '"statistics": {"x": ' + "[" * 100_000
                         + "]" * 100_000 + ",", 1), "solution: is nested too deeply"),
    # json.loads would keep the last value silently
    (lambda t: t.replace('"seed": 3,', '"seed": 3, "seed": 4,', 1),
     "seed: duplicate key (a key may appear only once in an object)"),
    (lambda t: t.replace('"seen": ', '"seen": 0, "seen": ', 1), "coverage.seen: duplicate key"),
    (lambda t: t.replace('"length": ', '"length": 0, "length": ', 1),
     "uavs[0].length: duplicate key"),
])
def test_malformed_solution_text_is_refused_with_one_message(solution, edit, message):
    text = edit(format_solution(solution))
    with pytest.raises(InputError) as info:
        parse_solution(text)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_a_fifo_or_a_folder_is_refused_as_a_solution_without_waiting(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo.json")
    (tmp_path / "folder.json").mkdir()
    with pytest.raises(InputError, match=r"fifo\.json: is a FIFO, not a regular file"):
        read_solution(tmp_path / "fifo.json")
    with pytest.raises(InputError, match=r"folder\.json: is a folder, not a file"):
        read_solution(tmp_path / "folder.json")


def test_read_names_the_file(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"format": "tcover-solution/1"}')
    with pytest.raises(InputError, match=r"bad\.json: instance: missing required key"):
        read_solution(path)


def test_viewpoint_vertices_search_on_from_the_previous_viewpoint():
    from tcover.formats.solution import viewpoint_vertices

    flight = np.array([[0, 0, 5], [1, 0, 5], [2, 0, 5], [1, 0, 5], [3, 0, 5]], float)
    # the second [1, 0, 5] is found after [2, 0, 5], not at index 1
    assert viewpoint_vertices(flight, flight[[1, 2, 3]]) == [1, 2, 3]
    assert viewpoint_vertices(flight, np.array([[2, 0, 5], [0, 0, 5]])) == [2, None]
    assert viewpoint_vertices(np.zeros((0, 3)), flight[:1]) == [None]
