"""``tcover bench``: one verified row per run, resume, failures recorded, local and Dask engines.

The benches run on ``mini``: three instances of ``instances/small`` (with their optima).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from tcover.cli import main
from tcover.formats.instance import read_instance
from tcover.harness import bench as bench_module
from tcover.harness.bench import read_results, run_key
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import Verification

SMALL = ROOT / "instances" / "small"
MINI = ("small-01-hills", "small-02-valleys", "small-03-ridges")


@pytest.fixture
def mini(tmp_path):
    folder = tmp_path / "mini"
    folder.mkdir()
    for name in MINI:
        shutil.copy(SMALL / f"{name}.json", folder)
    shutil.copy(SMALL / "optima.json", folder)
    return folder


def _bench(suite, out, *extra) -> int:
    return main(["bench", str(suite), "-o", str(out), "--quiet", "--workers", "1", *extra])


def _lengths(rows):
    """Per run its length; a run a clock stopped (decoupled-a's ``max_seconds``) fails here
    by name: its length would be the machine's, not the solver's."""
    rows = list(rows)
    capped = [run_key(r) for r in rows if r["status"] == "time_limit"]
    assert not capped, f"stopped by a clock, the machine is too slow for the test: {capped}"
    return {run_key(r): r["length"] for r in rows}


def test_one_verified_row_per_run_with_the_solvers_lengths(mini, tmp_path):
    out = tmp_path / "out"
    assert _bench(mini, out, "--solvers", "pdv,decoupled-b", "--uavs", "1,2") == 0
    rows = read_results(out)
    assert len(rows) == 3 * 2 * 2 and len({run_key(r) for r in rows}) == 12
    assert all(r["verified"] and r["seen"] == r["coverable"] for r in rows)
    # the recorded length is the one the solver gives on its own
    problem = build_problem(read_instance(mini / "small-02-valleys.json"))
    alone = solve(problem, "decoupled-b", uavs=1, seed=0).total_length
    row = next(r for r in rows if r["instance"] == "small-02-valleys"
               and r["solver"] == "decoupled-b" and r["uavs"] == 1)
    assert row["length"] == pytest.approx(alone, rel=1e-12)
    assert row["family"] == "valleys"  # from the instance's generator
    # the optimum is attached only where it applies: the instance's own UAV count (2)
    assert row["optimum"] is None
    own = next(r for r in rows if r["instance"] == "small-02-valleys" and r["uavs"] == 2)
    optima = json.loads((ROOT / "instances" / "small" / "optima.json").read_text())
    assert own["optimum"] == pytest.approx(optima["instances"]["small-02-valleys"]["optimum"])
    config = json.loads((out / "bench.json").read_text())
    assert config["commands"][0]["command"].startswith("tcover bench ")


def test_rerun_skips_finished_runs_and_adds_only_new_ones(mini, tmp_path, capsys):
    out = tmp_path / "out"
    assert _bench(mini, out, "--solvers", "pdv") == 0
    before = (out / "results.jsonl").read_text()
    assert _bench(mini, out, "--solvers", "pdv") == 0
    assert (out / "results.jsonl").read_text() == before
    assert "0 runs" in capsys.readouterr().out
    assert _bench(mini, out, "--solvers", "pdv,decoupled-b") == 0
    rows = read_results(out)
    assert len(rows) == 6 and len({run_key(r) for r in rows}) == 6


def test_an_instance_changed_since_its_runs_is_refused(mini, tmp_path, capsys):
    out = tmp_path / "out"
    assert _bench(mini, out, "--solvers", "pdv") == 0
    assert all(r["sha256"] for r in read_results(out))
    path = mini / "small-02-valleys.json"
    data = json.loads(path.read_text())
    data["flight"]["clearance"] += 1
    path.write_text(json.dumps(data))
    before = (out / "results.jsonl").read_text()
    assert _bench(mini, out, "--solvers", "pdv,decoupled-b") == 2
    assert "small-02-valleys.json: changed since its runs" in capsys.readouterr().err
    assert (out / "results.jsonl").read_text() == before


def test_a_line_cut_short_by_a_crash_is_dropped_and_redone(mini, tmp_path):
    out = tmp_path / "out"
    assert _bench(mini, out, "--solvers", "pdv") == 0
    full = (out / "results.jsonl").read_text()
    lines = full.splitlines(keepends=True)
    (out / "results.jsonl").write_text("".join(lines[:1]) + lines[1][:40])
    assert _bench(mini, out, "--solvers", "pdv") == 0
    rows = read_results(out)
    assert len(rows) == 3
    assert _lengths(rows) == _lengths(json.loads(line) for line in lines)


def _bench_until_first_row(suite, out, *args) -> subprocess.Popen:
    """A ``tcover bench`` subprocess, returned once its first row is on disk."""
    command = [sys.executable, "-m", "tcover.cli", "bench", str(suite), "-o", str(out),
               "--quiet", *args]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = out / "results.jsonl"
    deadline = time.monotonic() + 120
    while not (results.exists() and results.read_text().count("\n") >= 1):
        assert process.poll() is None and time.monotonic() < deadline, "bench ended early"
        time.sleep(0.02)
    return process


def test_killed_bench_resumes_without_duplicates(mini, tmp_path):
    out = tmp_path / "out"
    process = _bench_until_first_row(mini, out, "--solvers", "pdv,decoupled-a,decoupled-b",
                                     "--uavs", "1,2,3", "--seeds", "4", "--workers", "1")
    process.send_signal(signal.SIGKILL)
    process.wait()
    written = len(read_results(out))
    assert 0 < written < 3 * 3 * 3 * 4  # it was stopped midway
    assert _bench(mini, out, "--solvers", "pdv,decoupled-a,decoupled-b", "--uavs", "1,2,3",
                  "--seeds", "4") == 0
    rows = read_results(out)
    assert len(rows) == 108 and len({run_key(r) for r in rows}) == 108
    assert all(r["verified"] for r in rows)


def _children(pid: int) -> set[int]:
    found = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        found |= {int(t) for t in text}
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_terminated_bench_stops_its_worker_processes(mini, tmp_path):
    out = tmp_path / "out"
    process = _bench_until_first_row(mini, out, "--solvers", "pdv,decoupled-a", "--uavs",
                                     "1,2,3", "--seeds", "6", "--workers", "2")
    workers = _children(process.pid)
    assert workers
    process.terminate()
    assert process.wait(timeout=30) == 143  # 128 + SIGTERM, after cleaning up
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers)
    assert _bench(mini, out, "--solvers", "pdv,decoupled-a", "--uavs", "1,2,3",
                  "--seeds", "6") == 0
    assert len({run_key(r) for r in read_results(out)}) == len(read_results(out)) == 108


def test_a_sweep_applies_to_the_solvers_that_have_the_parameter(mini, tmp_path):
    out = tmp_path / "out"
    assert _bench(mini, out, "--solvers", "pdv,decoupled-b", "--param", "alpha=0,0.7,1") == 0
    rows = read_results(out)
    assert sorted(r["params"].get("alpha", -1) for r in rows if r["instance"] == MINI[0]) == \
        [-1, 0, 0.7, 1]
    assert all(r["params"] == {} for r in rows if r["solver"] == "decoupled-b")


@pytest.mark.parametrize("args, message", [
    (["--param", "gamma=1"], "--param gamma: none of pdv has this parameter"),
    (["--param", "alpha=2"], "alpha"),
    (["--param", "alpha"], "expected name=v1,v2"),
    (["--uavs", "0,2"], "--uavs: expected positive integers"),
    (["--uavs", "two"], "--uavs: expected integers"),
    (["--solvers", "nosuch"], "nosuch"),
])
def test_bad_options_are_refused_with_one_line(mini, tmp_path, capsys, args, message):
    assert _bench(mini, tmp_path / "out", *(["--solvers", "pdv"] + args)) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "out" / "results.jsonl").exists()


def test_an_output_that_is_a_file_is_refused(mini, tmp_path, capsys):
    (tmp_path / "taken").write_text("mine")
    assert _bench(mini, tmp_path / "taken", "--solvers", "pdv") == 2
    assert "is a file" in capsys.readouterr().err
    assert (tmp_path / "taken").read_text() == "mine"


def test_cones_everywhere_are_recorded_and_drop_the_full_visibility_optimum(mini, tmp_path):
    out = tmp_path / "out"
    assert _bench(mini, out, "--solvers", "pdv", "--cones") == 0
    rows = read_results(out)
    assert all(r["cones"] and r["optimum"] is None and r["verified"] for r in rows)


def test_a_solution_that_does_not_verify_is_recorded_failed(mini, tmp_path, monkeypatch):
    def refuse(instance, solution, problem=None, **_):
        report = Verification()
        report.add("exposure", "UAV 1, segment 1: seen by outpost 1")
        return report

    monkeypatch.setattr(bench_module, "verify_solution", refuse)
    out = tmp_path / "out"
    assert _bench(mini, out, "--solvers", "pdv") == 1
    rows = read_results(out)
    assert all(not r["verified"] and r["length"] is None for r in rows)
    assert rows[0]["violations"] == ["UAV 1, segment 1: seen by outpost 1"]


def test_a_run_the_instance_cannot_take_is_an_error_row(tmp_path):
    suite = tmp_path / "starts"
    suite.mkdir()
    shutil.copy(SMALL / "small-19-ridges.json", suite)
    out = tmp_path / "out"
    assert _bench(suite, out, "--solvers", "pdv", "--uavs", "1,2") == 1
    rows = {r["uavs"]: r for r in read_results(out)}
    assert rows[2]["verified"] and rows[1]["status"] == "error"
    assert "start positions" in rows[1]["error"]


def test_local_processes_give_the_same_rows_as_one_process(mini, tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    assert _bench(mini, one, "--solvers", "pdv,decoupled-a", "--uavs", "1,2") == 0
    assert main(["bench", str(mini), "-o", str(two), "--quiet", "--workers", "2",
                 "--solvers", "pdv,decoupled-a", "--uavs", "1,2"]) == 0
    assert _lengths(read_results(one)) == _lengths(read_results(two))


@pytest.fixture
def dask_cluster(tmp_path):
    """A real Dask scheduler and worker as subprocesses on 127.0.0.1."""
    pytest.importorskip("distributed")
    scheduler_file = tmp_path / "scheduler.json"
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", "0", "--no-dashboard", "--scheduler-file", str(scheduler_file)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    processes = [scheduler]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists():
            assert time.monotonic() < deadline and scheduler.poll() is None, "no scheduler"
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written; let it be complete
        address = json.loads(scheduler_file.read_text())["address"]
        processes.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "1",
             "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


def test_dask_scheduler_gives_the_same_verified_results_as_local(mini, tmp_path, dask_cluster):
    local, remote = tmp_path / "local", tmp_path / "remote"
    args = ["--solvers", "pdv,decoupled-b", "--uavs", "1,2"]
    assert _bench(mini, local, *args) == 0
    assert _bench(mini, remote, *args, "--scheduler", dask_cluster) == 0
    local_rows, remote_rows = read_results(local), read_results(remote)
    assert all(r["verified"] for r in remote_rows)
    assert _lengths(local_rows) == _lengths(remote_rows)
    engine = json.loads((remote / "bench.json").read_text())["commands"][0]["engine"]
    assert engine == dask_cluster


def test_an_unreachable_scheduler_is_refused(mini, tmp_path, capsys):
    pytest.importorskip("distributed")
    assert _bench(mini, tmp_path / "out", "--solvers", "pdv", "--scheduler",
                  "tcp://127.0.0.1:9") == 2
    assert "--scheduler: cannot reach" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs Linux /proc")
def test_a_worker_killed_by_sigkill_is_an_erred_run_and_the_next_bench_retries_it(mini, tmp_path):
    """The out-of-memory killer sends SIGKILL: the bench must notice the dead worker, record
    its run as erred, finish the others, and the next bench must run it again."""
    out, hold = tmp_path / "out", tmp_path / "held.json"
    args = ["--solvers", "pdv,decoupled-b"]
    env = dict(os.environ, **{bench_module.HOLD_ENV: str(hold)})
    process = subprocess.Popen([sys.executable, "-m", "tcover.cli", "bench", str(mini), "-o",
                                str(out), "--quiet", "--workers", "2", *args], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not hold.exists():  # a worker holds its first run and says who it is
        assert process.poll() is None and time.monotonic() < deadline, process.stderr.read()
        time.sleep(0.02)
    held = json.loads(hold.read_text())
    assert held["pid"] in _children(process.pid)
    os.kill(held["pid"], signal.SIGKILL)
    try:
        stdout, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.terminate()  # the bench stops its workers on the way out
            process.wait(30)
    assert process.returncode == 1, stderr  # one run erred
    assert "6 runs: 5 verified, 1 failed" in stdout
    rows = read_results(out)
    assert len(rows) == 6 and len({run_key(r) for r in rows}) == 6
    erred = [r for r in rows if r["status"] == "error"]
    assert len(erred) == 1
    assert (erred[0]["instance"], erred[0]["solver"]) == (held["instance"], held["solver"])
    assert "worker process running it died (killed by SIGKILL" in erred[0]["error"]
    assert all(r["verified"] for r in rows if r is not erred[0])
    # The next bench of the same command runs the erred run again; its row supersedes.
    assert _bench(mini, out, *args) == 0
    rows = read_results(out)
    assert len(rows) == 7 and rows[-1]["verified"] and run_key(rows[-1]) == run_key(erred[0])
    current = bench_module.current_rows(rows)
    assert len(current) == 6 and all(r["verified"] for r in current)
    assert _bench(mini, out, *args) == 0 and len(read_results(out)) == 7  # nothing left to do
    assert main(["report", str(out)]) == 0
    assert "Failed runs" not in (out / "report.md").read_text()


def test_a_worker_that_dies_between_runs_loses_no_other_run(monkeypatch):
    """The runs of a task after the one its worker died in go to another worker."""
    task = bench_module.Task("x.json", "x", False, 1, (("pdv", {}, 0), ("pdv", {}, 1),
                                                       ("pdv", {}, 2)), None, None)
    row = bench_module._error_row(task, "pdv", {}, 1, "the worker process running it died "
                                  f"({bench_module._death(-signal.SIGKILL)})")
    assert row["status"] == "error" and not row["verified"]
    assert "killed by SIGKILL (the out-of-memory killer sends it)" in row["error"]
    assert bench_module._death(1) == "exit status 1"


def test_current_rows_keep_the_last_row_of_each_run():
    a = {"instance": "i", "solver": "pdv", "params": {}, "uavs": 1, "seed": 0, "cones": False}
    b = dict(a, seed=1)
    rows = [dict(a, status="error"), dict(b, status="feasible"), dict(a, status="feasible")]
    assert bench_module.current_rows(rows) == rows[1:]


def _npy_suite(tmp_path, heights):
    suite = tmp_path / "npy"
    suite.mkdir(exist_ok=True)
    np.save(suite / "terrain.npy", heights)
    data = {"format": "tcover-instance/1", "name": "plateau", "uavs": 1,
            "terrain": {"file": "terrain.npy", "cell_size": 10},
            "outposts": [{"x": 30, "y": 40, "mast": 5}],
            "flight": {"clearance": 5, "max_agl": 80, "margin": 1}}
    (suite / "plateau.json").write_text(json.dumps(data))
    return suite


def test_the_digest_covers_the_terrain_file_an_instance_names(tmp_path, capsys):
    """Two versions of a terrain file under one instance text gave two |S_c| under one digest;
    ``data_sha256`` tells them apart, and the bench refuses to mix them."""
    y, x = np.mgrid[0:16, 0:20]
    first = 40 * np.sin(x / 3.0) * np.cos(y / 4.0) + 50
    suite = _npy_suite(tmp_path, first)
    instance = read_instance(suite / "plateau.json")
    before = bench_module.data_digest(instance)
    out = tmp_path / "out"
    assert _bench(suite, out, "--solvers", "pdv") == 0
    row, = read_results(out)
    assert row["data_sha256"] == before and row["sha256"] == instance.sha256
    _npy_suite(tmp_path, first[::-1].copy())  # same instance text, other heights
    changed = read_instance(suite / "plateau.json")
    assert changed.sha256 == instance.sha256 and bench_module.data_digest(changed) != before
    capsys.readouterr()
    assert _bench(suite, out, "--solvers", "pdv,decoupled-b") == 2
    assert "its terrain file 'terrain.npy' changed since its runs" in capsys.readouterr().err
    assert len(read_results(out)) == 1
    # Rows from before data_sha256 existed only have the text digest: still readable, and
    # benched on (the terrain file cannot be checked for them).
    old = {k: v for k, v in row.items() if k != "data_sha256"}
    (out / "results.jsonl").write_text(json.dumps(old) + "\n")
    assert _bench(suite, out, "--solvers", "pdv,decoupled-b") == 0
    assert len(read_results(out)) == 2
