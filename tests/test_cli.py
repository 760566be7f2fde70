"""The ``tcover`` command: figures on good input, one clear line and exit 2 on bad input."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import DATA, ROOT
from tcover.cli import main
from tcover.cli import solve as cli_solve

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


def test_info_prints_the_fleet_of_a_mission_instance(capsys):
    assert main(["info", str(ROOT / "instances" / "real" / "rmnp-fixedwing.json"),
                 "--quiet"]) == 0
    fleet = [line for line in capsys.readouterr().out.splitlines() if line.startswith("fleet")]
    assert len(fleet) == 1 and "cruise 22 m/s" in fleet[0] and "endurance 5400 s" in fleet[0]
    assert main(["info", str(ROOT / "instances" / "demo.json"), "--json", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["fleet"] is None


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
    from tcover.formats.solution import read_solution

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


# --------------------------------------------------------------------------------------------
# Hostile inputs that cannot be committed (FIFOs, symlink loops, folders, huge or sparse files):
# tests/data/malformed/generated.json says what to make and what the one line must say.

GENERATED = json.loads((MALFORMED / "generated.json").read_text(encoding="utf-8"))


def _nested_json(path):
    path.write_text('{"format": "tcover-instance/1", "name": ' + "[" * 100_000 + "]" * 100_000
                    + "}")


def _npy_header_80gb(path):
    """A .npy of a few hundred bytes whose header claims 100000×100000 float64 values."""
    import numpy as np

    with open(path, "wb") as handle:
        np.lib.format.write_array_header_1_0(handle, {"descr": "<f8", "fortran_order": False,
                                                      "shape": (100_000, 100_000)})


def _sparse_geotiff(path):
    """A valid 100000×100000 GeoTIFF whose tiles are all absent (about 1 MB on disk)."""
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine

    with rasterio.open(path, "w", driver="GTiff", width=100_000, height=100_000, count=1,
                       dtype="float32", crs="EPSG:32633", tiled=True, sparse_ok=True,
                       transform=Affine(10, 0, 500_000, 0, -10, 6_000_000)):
        pass


def _vrt_as_tif(path):
    """A GDAL VRT named .tif that reads another raster of the same folder."""
    import numpy as np

    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine

    with rasterio.open(path.with_name("other.tif"), "w", driver="GTiff", width=4, height=3,
                       count=1, dtype="float32", crs="EPSG:32633",
                       transform=Affine(10, 0, 500_000, 0, -10, 6_000_000)) as dst:
        dst.write(np.ones((3, 4), np.float32), 1)
    path.write_text('<VRTDataset rasterXSize="4" rasterYSize="3"><VRTRasterBand '
                    'dataType="Float32" band="1"><SimpleSource><SourceFilename '
                    'relativeToVRT="1">other.tif</SourceFilename><SourceBand>1</SourceBand>'
                    '</SimpleSource></VRTRasterBand></VRTDataset>')


MAKERS = {
    "fifo": lambda path: os.mkfifo(path),
    "symlink_loop": lambda path: path.symlink_to(path.name),
    "folder": lambda path: path.mkdir(),
    "nested_json": _nested_json,
    "npy_header_80GB": _npy_header_80gb,
    "sparse_geotiff": _sparse_geotiff,
    "vrt_as_tif": _vrt_as_tif,
}


def _hostile_argv(case: dict, tmp_path) -> list[str]:
    """Make the case's file in ``tmp_path`` and the command that reads it."""
    made = tmp_path / ("instance.json" if case["as"] == "instance" else case["as"])
    MAKERS[case["make"]](made)
    cell = ["--cell-size", "10"] if made.suffix == ".npy" else []
    if case.get("command") == "make-instance":
        return ["make-instance", str(made), "-o", str(tmp_path / "out.json"), "--uavs", "1",
                "--frame", "crs", "--outpost=500010,5999990,5", *cell]
    if case["as"] == "instance":
        return ["info", str(made), "--quiet"]
    terrain = {"file": made.name, **({"cell_size": 10} if cell else {})}
    instance = tmp_path / "instance.json"
    instance.write_text(json.dumps({"format": "tcover-instance/1", "terrain": terrain, "uavs": 1}))
    return ["info", str(instance), "--quiet"]


@contextlib.contextmanager
def _deadline(seconds: int):
    """Fail instead of hanging forever (a FIFO opened for reading blocks until a writer comes)."""
    def expire(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


#: Seconds a refusal may take here: far beyond what one takes (under a second; the libraries'
#: import included) and far below the minutes the refused work would run, so the tests check
#: that nothing was attempted, not how fast the machine is.
REFUSAL_CAP = 30.0


@pytest.mark.parametrize("name", sorted(GENERATED))
def test_hostile_files_are_refused_at_once_with_one_line(name, tmp_path, capsys):
    case = GENERATED[name]
    argv = _hostile_argv(case, tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    start = time.perf_counter()
    with _deadline(30):
        assert main(argv) == 2
    assert time.perf_counter() - start < REFUSAL_CAP
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcover: error: "), captured.err
    for fragment in case["expect"]:
        assert fragment in lines[0]
    assert captured.out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_the_command_neither_hangs_on_a_fifo_nor_overflows_the_stack(tmp_path):
    os.mkfifo(tmp_path / "fifo.json")
    _nested_json(tmp_path / "deep.json")
    for name, message in (("fifo.json", "is a FIFO, not a regular file"),
                          ("deep.json", "is nested too deeply")):
        result = subprocess.run([sys.executable, "-m", "tcover.cli", "info",
                                 str(tmp_path / name)], capture_output=True, text=True,
                                check=False, timeout=60)
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert result.stderr.count("\n") == 1 and message in result.stderr


def test_ten_million_uavs_on_the_command_line_are_refused_at_once(capsys):
    start = time.perf_counter()
    for uavs in ("10000000", "1" + "0" * 30):
        assert main(["info", str(ROOT / "instances" / "demo.json"), "--quiet",
                     "--uavs", uavs]) == 2
    assert time.perf_counter() - start < REFUSAL_CAP
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "tcover: error: --uavs: must be at most 1000, got 10000000"
    assert err[1] == "tcover: error: --uavs: must be at most 1000, got 1.00e+30"


def test_non_finite_numbers_on_the_command_line_are_refused(capsys):
    assert main(["solve", str(ROOT / "instances" / "demo.json"), "--solver", "pdv",
                 "--time-limit", "1e400"]) == 2
    assert capsys.readouterr().err.strip() == ("tcover: error: tcover solve: argument "
                                               "--time-limit: must be finite, got 1e400")


# --------------------------------------------------------------------------------------------
# -o: refused before anything is built, naming the path; nothing is written.

DEMO = str(ROOT / "instances" / "demo.json")
SMALL = str(ROOT / "instances" / "small")


def _file_output_commands(tmp_path):
    """Each command that writes one file, as argv for an output path ``OUT``."""
    import numpy as np

    dem = tmp_path / "dem.npy"
    np.save(dem, np.zeros((4, 4)))
    return {
        "solve": ["solve", DEMO, "--solver", "pdv", "--quiet", "-o"],
        "exposure": ["exposure", DEMO, "-o"],
        "plot": ["plot", DEMO, "-o"],
        "make-instance": ["make-instance", str(dem), "--uavs", "1", "--cell-size", "10",
                          "--frame", "crs", "--outpost=10,10,5", "-o"],
        "optima": ["optima", SMALL, "--quiet", "-o"],
        "gaps": ["gaps", SMALL, "--quiet", "-o"],
        "gaps --record": ["gaps", SMALL, "--quiet", "-o", str(tmp_path / "gaps.md"),
                          "--record"],
    }


FOLDER_OUTPUT_COMMANDS = {
    "export": ["export", DEMO, "no-solution-needed-yet.json", "--format", "kml", "-o"],
    "suite": ["suite", str(ROOT / "instances" / "small" / "spec.json"), "-o"],
    "bench": ["bench", SMALL, "--quiet", "-o"],
}


@pytest.fixture
def no_building(monkeypatch):
    """Fail the test if a model is built (the output must be refused before)."""
    def refuse(*args, **kwargs):
        raise AssertionError("a model was built before the output was checked")

    for command in ("info", "solve", "export", "plot", "make_instance"):
        monkeypatch.setattr(f"tcover.cli.{command}.build_problem", refuse)


@pytest.fixture
def unwritable(tmp_path, monkeypatch):
    """A folder this process may not write to (mode 0500; ``os.access`` says so even as root)."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o500)
    real = os.access
    monkeypatch.setattr(os, "access",
                        lambda path, mode, **kw: Path(path) != folder and real(path, mode, **kw))
    yield folder
    folder.chmod(0o700)


def _refused(argv, capsys, tmp_path, message):
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    start = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - start < REFUSAL_CAP
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcover: error: "), captured.err
    assert message in lines[0]
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before


@pytest.mark.parametrize("command", ["solve", "exposure", "plot", "make-instance", "optima",
                                     "gaps", "gaps --record"])
@pytest.mark.parametrize("kind", ["folder", "missing folder", "unwritable folder"])
def test_an_output_file_that_cannot_be_written_is_refused_first(command, kind, tmp_path, capsys,
                                                                no_building, unwritable):
    name = "out.npy" if command == "exposure" else "out.json"
    out = {"folder": tmp_path / name, "missing folder": tmp_path / "missing" / name,
           "unwritable folder": unwritable / name}[kind]
    if kind == "folder":
        out.mkdir()
    message = {"folder": f"{out}: is a folder; give a file name",
               "missing folder": f"{out}: folder '{out.parent}' does not exist",
               "unwritable folder": f"{out}: folder '{unwritable}' is not writable"}[kind]
    _refused(_file_output_commands(tmp_path)[command] + [str(out)], capsys, tmp_path, message)


@pytest.mark.parametrize("command", sorted(FOLDER_OUTPUT_COMMANDS))
@pytest.mark.parametrize("kind", ["file", "under a file", "unwritable folder"])
def test_an_output_folder_that_cannot_be_written_is_refused_first(command, kind, tmp_path, capsys,
                                                                  no_building, unwritable):
    (tmp_path / "a-file").write_text("x")
    out = {"file": tmp_path / "a-file", "under a file": tmp_path / "a-file" / "out",
           "unwritable folder": unwritable / "out"}[kind]
    message = {"file": f"{out}: is a file; give a folder",
               "under a file": f"{out}: '{tmp_path / 'a-file'}' is not a folder",
               "unwritable folder": f"{out}: folder '{unwritable}' is not writable"}[kind]
    _refused(FOLDER_OUTPUT_COMMANDS[command] + [str(out)], capsys, tmp_path, message)


#: What an argument error must not wait for: the model's libraries.
HEAVY_MODULES = ("numba", "scipy", "tcover.model.problem", "solvers.pdv")


@pytest.mark.parametrize("argv", [
    ["solve", DEMO, "--solver", "pvd"],
    ["solve", "missing.json", "--solver", "pdv"],
    ["solve", DEMO, "--solver", "pdv", "--time-limit", "0"],
    ["verify", DEMO, "missing.json"],
    ["export", DEMO, DEMO, "--format", "shp", "-o", "out"],
])
def test_an_argument_error_is_answered_before_the_models_libraries_load(argv):
    """Argument errors (issue 20): the parser and its checks import nothing of the model, so
    the answer does not wait for numba and scipy (measured: 0.2 s of CPU, was 1.9 s)."""
    code = ("import sys; from tcover.cli import main; status = main(sys.argv[1:]); "
            f"loaded = [m for m in {HEAVY_MODULES!r} if m in sys.modules]; "
            "print(status, loaded)")
    result = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True,
                            text=True, cwd=ROOT, timeout=120)
    assert result.stdout.split("\n")[-2] == "2 []", result.stdout + result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("tcover: error: ")


# --------------------------------------------------------------------------------------------
# Fail fast, talk while working (issue 15). tests/data/mistakes.json: command-line mistakes and
# the exact line each gets; refused before any model is built, nothing written.

MISTAKES = {k: v for k, v in json.loads((DATA / "mistakes.json").read_text(encoding="utf-8"))
            .items() if not k.startswith("_")}


@pytest.fixture(scope="module")
def demo_solution(tmp_path_factory):
    path = tmp_path_factory.mktemp("demo") / "demo.solution.json"
    assert main(["solve", DEMO, "--solver", "pdv", "--quiet", "-o", str(path)]) == 0
    return path


def _geo_dem(path):
    """The 20 × 24 GeoTIFF of tests/planner/test_make_instance.py's ``geo`` (EPSG:4326)."""
    import numpy as np

    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine

    from tcover.model.generate import generate_heights

    heights = generate_heights("hills", 20, 24, relief=40, seed=3).astype(np.float32)
    with rasterio.open(path, "w", driver="GTiff", width=24, height=20, count=1,
                       dtype="float32", crs="EPSG:4326",
                       transform=Affine(1 / 3600, 0, 14.0, 0, -1 / 3600, 46.51)) as dst:
        dst.write(heights, 1)
    return path


@pytest.mark.parametrize("name", sorted(MISTAKES))
def test_command_line_mistakes_get_their_one_line_before_any_build(name, tmp_path, capsys,
                                                                    demo_solution, no_building):
    from tcover.registry import solver_names

    case = MISTAKES[name]
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    values = {"{DEMO}": DEMO, "{SOLUTION}": str(demo_solution),
              "{OUT}": str(tmp_path / "out"), "{INPUTS}": str(inputs), "{SOLVERS}": ", ".join(solver_names())}
    if any("{GEO}" in a for a in case["argv"]):
        values["{GEO}"] = str(_geo_dem(inputs / "geo.tif"))

    def fill(text):
        for key, value in values.items():
            text = text.replace(key, value)
        return text

    capsys.readouterr()
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    assert main([fill(a) for a in case["argv"]]) == 2
    captured = capsys.readouterr()
    assert captured.err == fill(case["line"]) + "\n"
    assert captured.out == ""
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before


def test_version_prints_the_installed_version(capsys):
    from importlib.metadata import version

    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"tcover {version('tcover')}\n"
    result = subprocess.run([sys.executable, "-m", "tcover.cli", "--version"],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0 and result.stdout.strip() == f"tcover {version('tcover')}"


def test_solver_limits_are_warned_before_the_model_is_built(capsys, monkeypatch):
    class Built(Exception):
        pass

    def build(*args, **kwargs):
        print("BUILD", file=sys.stderr)
        raise Built

    monkeypatch.setattr("tcover.cli.solve.build_problem", build)
    with pytest.raises(Built):
        main(["solve", DEMO, "--solver", "milp", "--quiet"])
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "tcover: warning: milp: the candidates lattice (stride 1 on the 48 × 48 grid) has 2304 "
        "nodes, more than max_viewpoints=400: if more than 400 candidates see S_c the solve is "
        "refused after the model build (set candidates.max to 400 or less, a coarser "
        "candidates.stride, or --param max_viewpoints=N)", "BUILD"]
    with pytest.raises(Built):  # within the limit: nothing to say
        main(["solve", DEMO, "--solver", "milp", "--quiet", "--param", "max_viewpoints=3000"])
    assert capsys.readouterr().err == "BUILD\n"


def _variant(tmp_path, name, **changes):
    """The demo instance with some sections replaced."""
    data = json.loads(Path(DEMO).read_text())
    data.update(changes)
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data))
    return str(path)


def test_info_and_solve_warn_when_s_c_is_a_small_share_of_the_targets(tmp_path, capsys):
    sparse = _variant(tmp_path, "sparse", candidates={"stride": 12},
                      sensor={"range": 600, "cones": {}})
    assert main(["info", sparse, "--json", "--quiet"]) == 0
    captured = capsys.readouterr()
    check = json.loads(captured.out)["coverage_check"]
    assert check["coverable_share"] < 0.25 and check["small_share_threshold"] == 0.25
    assert check["lost_to_candidates"] > 0 and not check["lost_to_candidates_exact"]
    warnings = [line for line in captured.err.splitlines()]
    assert warnings == [f"tcover: warning: {w}" for w in check["warnings"]]
    small = warnings[0]
    assert small.startswith("tcover: warning: |S_c| is only ") and "below 25%" in small
    assert "a smaller candidates.stride (now 12)" in small
    assert "wider viewing cones (sensor.cones theta_max_deg)" in small
    assert main(["solve", sparse, "--solver", "pdv", "--quiet"]) == 0  # the same lines
    assert capsys.readouterr().err.splitlines() == warnings


def test_uncoverable_targets_lost_to_the_candidate_budget_are_counted_exactly(
        tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("tcover.model.coverage_check.BUDGET_SAMPLE", 10**6)  # every flyable node: exact
    coarse = _variant(tmp_path, "coarse", candidates={"stride": 12})
    assert main(["info", coarse, "--json", "--quiet"]) == 0
    captured = capsys.readouterr()
    info = json.loads(captured.out)
    check = info["coverage_check"]
    assert check["lost_to_candidates_exact"]
    assert check["flyable_checked"] == check["flyable_not_candidates"] > 0
    lost = check["lost_to_candidates"]
    assert 0.5 * info["uncoverable"] < lost <= info["uncoverable"]
    line = (f"tcover: warning: {lost:,} of the {info['uncoverable']:,} uncoverable targets "
            f"({lost / info['uncoverable']:.0%}) are seen from flyable nodes that are not "
            "candidates (exact: every flyable node that is not a candidate checked): they are "
            "lost to the candidate budget, not to the outposts; a smaller candidates.stride "
            "(now 12) covers them")
    assert captured.err.splitlines() == [line]
    # Exactly those: with every flyable node a candidate they become coverable.
    from tcover.formats.instance import read_instance
    from tcover.model.problem import build_problem

    dense = build_problem(read_instance(_variant(tmp_path, "dense",
                                                 candidates={"stride": 1})))
    sparse = build_problem(read_instance(coarse))
    assert dense.coverage.active_components == sparse.coverage.active_components
    gained = dense.coverage.coverable & ~sparse.coverage.coverable
    assert int(gained.sum()) == lost
    # The demo itself: every flyable node is a candidate, nothing lost, no warning.
    assert main(["info", DEMO, "--json", "--quiet"]) == 0
    captured = capsys.readouterr()
    check = json.loads(captured.out)["coverage_check"]
    assert check["lost_to_candidates"] == 0 and check["lost_to_candidates_exact"]
    assert check["warnings"] == [] and captured.err == ""
    assert main(["info", DEMO, "--quiet"]) == 0
    assert "budget       0 of them seen from flyable nodes that are not candidates (exact)" \
        in capsys.readouterr().out


def test_progress_is_at_most_one_line_a_second_and_says_it_is_still_working():
    import io

    from tcover.cli.solve import SolveProgress

    stream = io.StringIO()
    problem = type("P", (), {"distances": type("D", (), {"dijkstra_runs": 7})()})()
    progress = SolveProgress("pdv", problem, stream, interval=0.3, heartbeat=0.6)
    try:
        start = time.perf_counter()
        for k in range(50):  # a burst: the first line at once, the latest one later
            progress.note(f"pdv: {k} viewpoints placed")
        assert stream.getvalue().splitlines()[0].startswith("tcover: pdv: 0 viewpoints placed")
        time.sleep(1.5)
        elapsed = time.perf_counter() - start
    finally:
        progress.close()
    lines = stream.getvalue().splitlines()
    assert 3 <= len(lines) <= elapsed / 0.3 + 1
    assert lines[1].startswith("tcover: pdv: 49 viewpoints placed...")
    assert "pdv: 49 viewpoints placed: still working, 7 distance rows so far..." in lines[-1]
    assert all(line.endswith(" s]") for line in lines)


def test_progress_does_not_change_the_plan_and_quiet_silences_it(tmp_path, capsys):
    from tcover.formats.solution import read_solution

    loud, quiet = tmp_path / "loud.json", tmp_path / "quiet.json"
    assert main(["solve", DEMO, "--solver", "decoupled-a", "-o", str(loud)]) == 0
    err = capsys.readouterr().err
    assert "tcover: solving with decoupled-a..." in err
    assert "tcover: decoupled-a: distance rows of 23 guards... [" in err
    assert main(["solve", DEMO, "--solver", "decoupled-a", "--quiet", "-o", str(quiet)]) == 0
    assert capsys.readouterr().err == ""
    a, b = read_solution(loud), read_solution(quiet)
    assert [p.flight.tolist() for p in a.uavs] == [p.flight.tolist() for p in b.uavs]
    assert a.total_length == b.total_length


def test_pdv_and_alns_say_how_far_they_got(tmp_path, capsys, monkeypatch):
    # every stage on its own line: with the usual one line a second, which stages show
    # depends on how fast the machine is
    monkeypatch.setattr(cli_solve, "PROGRESS_INTERVAL_S", 0.0)
    assert main(["solve", DEMO, "--solver", "pdv", "-o", str(tmp_path / "pdv.json")]) == 0
    assert "viewpoints placed" in capsys.readouterr().err
    assert main(["solve", DEMO, "--solver", "alns", "-o", str(tmp_path / "alns.json")]) == 0
    err = capsys.readouterr().err
    assert "alns: initial plan by pdv" in err and "tcover: alns: " in err


def test_export_simplify_writes_the_flown_flight_as_a_solution(tmp_path, capsys, demo_solution):
    from tcover.formats.solution import read_solution

    kept = tmp_path / "simplified.solution.json"
    assert main(["export", DEMO, str(demo_solution), "--format", "geojson", "-o",
                 str(tmp_path / "out"), "--origin=14,46", "--simplify", "--write-solution",
                 str(kept)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {kept}: the simplified flight as a solution (verified)" in out
    original, simpler = read_solution(demo_solution), read_solution(kept)
    assert sum(len(p.flight) for p in simpler.uavs) < sum(len(p.flight) for p in original.uavs)
    assert simpler.statistics["simplified"] == {"from": str(demo_solution)}
    assert simpler.total_length <= original.total_length
    assert main(["verify", DEMO, str(kept)]) == 0
    assert capsys.readouterr().out.startswith("valid: ")
    assert main(["plot", DEMO, str(kept), "-o", str(tmp_path / "map.png")]) == 0
    assert (tmp_path / "map.png").stat().st_size > 0
    # An existing file is kept unless --overwrite, and refused before any work.
    assert main(["export", DEMO, str(demo_solution), "--format", "geojson", "-o",
                 str(tmp_path / "again"), "--origin=14,46", "--simplify",
                 "--write-solution", str(kept)]) == 2
    assert capsys.readouterr().err == (f"tcover: error: {kept}: already exists (pass "
                                       "--overwrite to replace it)\n")


def test_a_plan_stopped_by_the_time_limit_verifies_and_exports_as_incomplete(demo_solution,
                                                                              tmp_path, capsys):
    """Issue 20: the demo's plan with its first UAV's viewpoints cut to one, marked
    time_limit and its coverage restated: valid, incomplete, exit 0; export (and --simplify)
    write it, warning that the missions see only what it sees."""
    import dataclasses

    from tcover.formats.instance import read_instance
    from tcover.formats.solution import read_solution, write_solution
    from tcover.verify import verify_solution

    solution = read_solution(demo_solution)
    plan = solution.uavs[0]
    cut = dataclasses.replace(plan, viewpoints=plan.viewpoints[:1])
    stopped = dataclasses.replace(solution, status="time_limit", uavs=(cut, *solution.uavs[1:]))
    seen = verify_solution(read_instance(DEMO), stopped).seen
    stopped = dataclasses.replace(stopped, coverage=dataclasses.replace(stopped.coverage,
                                                                        seen=seen))
    path = tmp_path / "stopped.json"
    write_solution(stopped, path)
    capsys.readouterr()
    assert main(["verify", DEMO, str(path)]) == 0
    missing = stopped.coverage.coverable - seen
    assert capsys.readouterr().out.startswith(
        f"valid, incomplete ({missing} of {stopped.coverage.coverable} coverable targets unseen, "
        "stopped by the time limit): ")
    for extra in ([], ["--simplify"]):
        out = tmp_path / f"missions{len(extra)}"
        assert main(["export", DEMO, str(path), "--format", "geojson", "-o", str(out),
                     "--origin", "8.5,47.3", *extra]) == 0
        err = capsys.readouterr().err
        assert "tcover: warning: the plan is incomplete (" in err
        assert sorted(p.name for p in out.glob("uav*.geojson")) == ["uav1.geojson",
                                                                     "uav2.geojson",
                                                                     "uav3.geojson"]
