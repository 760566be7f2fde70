"""The ``tcover`` command: figures on good input, one clear line and exit 2 on bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import DATA, ROOT
from tcover.cli import main

MALFORMED = DATA / "malformed"
CASES = json.loads((MALFORMED / "cases.json").read_text(encoding="utf-8"))


def test_info_prints_the_model_figures(capsys):
    assert main(["info", str(ROOT / "instances" / "demo.json"), "--quiet"]) == 0
    out = capsys.readouterr().out
    for label in ("grid", "targets", "flyable", "components", "candidates", "coverable",
                  "uncoverable", "timings"):
        assert any(line.startswith(label) for line in out.splitlines()), label
    assert "48 × 48 nodes" in out


def test_info_json_has_the_documented_keys(capsys):
    assert main(["info", str(ROOT / "instances" / "demo.json"), "--json", "--uavs", "1"]) == 0
    captured = capsys.readouterr()
    info = json.loads(captured.out)
    for key in ("targets", "flyable", "components", "candidates", "coverable", "uncoverable",
                "timings"):
        assert key in info
    for stage in ("exposure", "flight_graph", "visibility"):
        assert info["timings"][stage] >= 0
    assert info["uavs"] == 1
    assert info["coverable"] + info["uncoverable"] == info["targets"]
    assert info["frame"] == "local" and info["crs"] is None  # a generated terrain
    assert "building visibility" in captured.err  # progress goes to stderr


def test_info_names_a_real_dems_frame_and_crs(capsys):
    pytest.importorskip("rasterio")
    assert main(["info", str(ROOT / "instances" / "real" / "rmnp.json"), "--json",
                 "--quiet"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frame"] == "geographic" and info["crs"] == "WGS 84"
    assert info["cell_size"][0] != info["cell_size"][1]  # metre cells of a degree grid


def test_a_closed_pipe_ends_quietly():
    # like `tcover solvers | true`: the reader is gone before tcover writes a byte
    process = subprocess.Popen([sys.executable, "-m", "tcover.cli", "solvers"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()
    err = process.stderr.read().decode()
    assert process.wait() == 141
    assert "Traceback" not in err and "BrokenPipeError" not in err


@pytest.mark.parametrize("name", sorted(CASES))
def test_malformed_input_is_refused_with_one_line_and_exit_2(name, capsys):
    assert main(["info", str(MALFORMED / name), "--quiet"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("tcover: error: ")
    assert CASES[name] in lines[0]
    assert captured.out == ""


def test_bad_options_are_one_line_too(capsys):
    assert main(["info", str(ROOT / "instances" / "demo.json"), "--uavs", "0"]) == 2
    assert main(["frobnicate"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("tcover: error: ") for line in err)


def test_the_installed_command_never_prints_a_traceback():
    result = subprocess.run([sys.executable, "-m", "tcover.cli", "info",
                             str(MALFORMED / "ragged_heights.json")],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert result.stderr.strip() == "tcover: error: " + CASES["ragged_heights.json"]


def test_solvers_lists_each_with_capabilities(capsys):
    assert main(["solvers"]) == 0
    out = capsys.readouterr().out
    from tcover.registry import solver_names

    names = [line.split()[0] for line in out.splitlines() if not line.startswith(" ")]
    assert names == solver_names()
    pdv = out[out.index("pdv "):]
    assert pdv.startswith("pdv          coupled greedy")
    assert "supports: cones yes, starts yes, exact no" in pdv
    assert "--param alpha=0.7" in pdv


def test_solve_prints_the_table_and_writes_the_solution(tmp_path, capsys):
    from tcover.solution import read_solution

    out_file = tmp_path / "demo.solution.json"
    args = ["solve", str(ROOT / "instances" / "demo.json"), "--solver", "pdv", "--quiet",
            "--param", "alpha=0.6", "--seed", "3", "-o", str(out_file)]
    assert main(args) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "demo: pdv (alpha=0.6, beta=0.22), seed 3, 3 UAVs"
    assert out[2].split() == ["UAV", "viewpoints", "length", "m"]
    solution = read_solution(out_file)
    rows = [line.split() for line in out[3:6]]
    assert [int(r[1]) for r in rows] == [len(p.viewpoints) for p in solution.uavs]
    assert [float(r[2]) for r in rows] == [round(p.length, 1) for p in solution.uavs]
    assert any(line.startswith("coverage     2046 of 2046") for line in out)
    assert any(line.startswith("status       feasible") for line in out)
    assert solution.seed == 3 and solution.params["alpha"] == 0.6
    # An existing file is kept: exit 2 and the file untouched.
    before = out_file.read_text()
    assert main(args) == 2
    assert "already exists" in capsys.readouterr().err
    assert out_file.read_text() == before
    assert main(args + ["--overwrite"]) == 0


@pytest.mark.parametrize("extra, message", [
    (["--solver", "nope"], "--solver: unknown solver 'nope'"),
    (["--solver", "pdv", "--param", "alpha=3"], "--param alpha: must be at most 1"),
    (["--solver", "pdv", "--time-limit", "-1"], "must be at least 0.0, got -1"),
    (["--solver", "pdv", "--uavs", "0"], "must be at least 1"),
])
def test_solve_refuses_bad_options_with_exit_2(extra, message, capsys):
    assert main(["solve", str(ROOT / "instances" / "demo.json"), "--quiet", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
