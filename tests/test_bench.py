"""``tcover bench``: one verified row per run, resume, failures recorded, local and Dask engines.

The benches run on ``mini``: three instances of ``instances/small`` (with their optima).
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT
from tcover import bench as bench_module
from tcover.bench import read_results, run_key
from tcover.cli import main
from tcover.instance import read_instance
from tcover.problem import build_problem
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
    assert own["optimum"] == pytest.approx(220.741370249618)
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
    assert process.wait(timeout=30) == 130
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
