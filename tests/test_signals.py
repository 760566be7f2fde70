"""Limits and interrupts that hold (issue 11 §3): real signals sent to real ``tcover`` processes.

Each test starts ``tcover solve`` as a subprocess, waits on its stderr for the stage it wants to
interrupt (the solvers report their long stages there), sends the signal and checks what the
process does: Ctrl-C stops every solver, writes nothing (an existing file under
``--overwrite`` is left as it was) and exits 130, or with ``--save-interrupted`` writes the
best plan so far, marked; SIGTERM during the atomic write leaves no temporary file.

No test here measures how fast: a run would last ten times :data:`CAP` without the signal (a
time limit, a routing cap, a sleep), so ending within ``CAP`` seconds of it is the signal's
doing, on a loaded machine too, or its plan shows that it was cut short.  The latency itself is
measured in ``reports/limits.md`` (``benchmarks/limits.py``).
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import instances
from conftest import ROOT
from tcover.cli import main

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")]

#: Seconds the process may take to end after the signal: a cap no machine reaches (the target
#: is 1 s; ``reports/limits.md`` measures it), a tenth of what the run would last without it.
CAP = 60.0

#: Instances whose stage of interest lasts long (each solver would run 30 s or more here).
#: demo, every second node a candidate: CP-SAT searches for its whole limit, decoupled-a routes
#: for as long as it is allowed.
DEMO2 = dict(instances.demo(), uavs=2, candidates={"stride": 2})
#: 32×32 hills under cones with one UAV: HiGHS's MILP runs for the whole limit.
HILLS_CONES = {
    "format": "tcover-instance/1", "name": "hills-32-s2-1c",
    "terrain": {"generator": {"family": "hills", "seed": 3, "rows": 32, "cols": 32,
                              "relief": 80}, "cell_size": 10},
    "outposts": [{"x": 46.5, "y": 155.0, "mast": 3}, {"x": 263.5, "y": 93.0, "mast": 3}],
    "uavs": 1, "flight": {"clearance": 5, "max_agl": 60, "margin": 1},
    "sensor": {"range": 80, "cones": {"theta0_deg": 35, "theta_max_deg": 70}},
    "candidates": {"stride": 2}}
RMNP = ROOT / "instances" / "real" / "rmnp.json"


class Solve:
    """A ``tcover solve`` subprocess whose stderr lines are collected as they come."""

    def __init__(self, *args, prefix=()):
        command = [sys.executable, *prefix] if prefix else [sys.executable, "-m", "tcover.cli"]
        self.process = subprocess.Popen([*command, "solve", *map(str, args)],
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True, cwd=ROOT)
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.stderr: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        try:
            for line in self.process.stderr:
                self.lines.put(line)
        except ValueError:  # the test closed the pipe (communicate) while this thread read it
            pass
        self.lines.put(None)

    def wait_for(self, text: str, timeout: float = 120.0) -> None:
        """Block until a stderr line contains ``text``."""
        end = time.monotonic() + timeout
        while True:
            try:
                line = self.lines.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                line = ""
            if line is None or time.monotonic() > end:
                self.process.kill()
                raise AssertionError(f"never saw {text!r}; stderr: {''.join(self.stderr)}")
            self.stderr.append(line)
            if text in line:
                return

    def signal_and_wait(self, signum: int) -> tuple[int, str]:
        """Send ``signum``; returns the exit status and stdout (a process still running
        :data:`CAP` seconds later is killed and the test fails)."""
        self.process.send_signal(signum)
        try:
            stdout, _ = self.process.communicate(timeout=CAP)
        except subprocess.TimeoutExpired:
            self.process.kill()
            raise AssertionError(f"still running {CAP:g} s after the signal") from None
        return self.process.returncode, stdout


def _instance(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / f"{data['name']}.json"
    path.write_text(json.dumps(data))
    return path


CASES = {
    "cpsat": (DEMO2, ["--solver", "cpsat", "--time-limit", "600"], "cpsat: CP-SAT search"),
    "milp": (HILLS_CONES, ["--solver", "milp", "--time-limit", "600"], "milp: HiGHS MILP"),
    "decoupled-a": (DEMO2, ["--solver", "decoupled-a", "--param", "solutions=100000000",
                            "--param", "max_seconds=600"], "decoupled-a: routing"),
}


@pytest.mark.parametrize("solver", sorted(CASES))
def test_ctrl_c_stops_the_search_promptly_writes_nothing_and_exits_130(solver, tmp_path):
    data, args, stage = CASES[solver]
    out = tmp_path / "plan.json"
    run = Solve(_instance(tmp_path, data), *args, "-o", out)
    run.wait_for(stage)
    time.sleep(0.5)  # well inside the stage
    status, stdout = run.signal_and_wait(signal.SIGINT)
    assert status == 130, run.stderr
    assert not out.exists() and not list(tmp_path.glob(".*.tmp"))
    assert stdout == ""  # nothing printed either: no plan was asked for


@pytest.mark.parametrize("solver", sorted(CASES))
def test_sigterm_stops_the_search_promptly_and_exits_143(solver, tmp_path):
    data, args, stage = CASES[solver]
    out = tmp_path / "plan.json"
    run = Solve(_instance(tmp_path, data), *args, "-o", out, "--save-interrupted")
    run.wait_for(stage)
    time.sleep(0.5)
    status, _ = run.signal_and_wait(signal.SIGTERM)
    assert status == 143, run.stderr
    assert not out.exists()  # SIGTERM is no Ctrl-C: nothing is saved
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("solver", ["cpsat", "milp"])
def test_ctrl_c_leaves_an_existing_file_alone_under_overwrite(solver, tmp_path):
    data, args, stage = CASES[solver]
    out = tmp_path / "plan.json"
    out.write_text("an earlier plan\n")
    run = Solve(_instance(tmp_path, data), *args, "-o", out, "--overwrite")
    run.wait_for(stage)
    time.sleep(0.5)
    status, _ = run.signal_and_wait(signal.SIGINT)
    assert status == 130
    assert out.read_text() == "an earlier plan\n"
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("solver, where", [("cpsat", "search"), ("milp", "highs")])
def test_save_interrupted_writes_the_best_plan_so_far_marked(solver, where, tmp_path):
    data, args, stage = CASES[solver]
    path = _instance(tmp_path, data)
    out = tmp_path / "plan.json"
    out.write_text("an earlier plan\n")
    run = Solve(path, *args, "-o", out, "--overwrite", "--save-interrupted")
    run.wait_for(stage)
    time.sleep(0.5)
    status, stdout = run.signal_and_wait(signal.SIGINT)
    assert status == 130
    plan = json.loads(out.read_text())
    assert plan["status"] == "time_limit"
    assert plan["statistics"]["interrupted"] is True
    assert plan["statistics"]["stopped_in"] == where  # it was the library's search we stopped
    assert plan["coverage"]["seen"] == plan["coverage"]["coverable"]  # the incumbent covers
    assert "status       time_limit" in stdout and f"wrote        {out}" in stdout
    assert main(["verify", str(path), str(out)]) == 0


#: alns on DEMO2 with budgets no run reaches before the signal.
ALNS = ["--solver", "alns", "--time-limit", "600", "--param", "max_seconds=600"]


@pytest.mark.parametrize("stage, budget", [("alns: iteration", "iterations=100000000"),
                                           ("decoupled-a: routing", "init_solutions=1000000")])
def test_ctrl_c_stops_alns_with_its_best_plan_marked(stage, budget, tmp_path):
    """In the search, and in its initial plans (decoupled-a's routing, after pdv's plan): the
    plan written is the best so far, complete and hidden, and says it was interrupted."""
    path = _instance(tmp_path, DEMO2)
    out = tmp_path / "plan.json"
    run = Solve(path, *ALNS, "--param", budget, "-o", out, "--save-interrupted")
    run.wait_for(stage)
    time.sleep(0.5)
    status, stdout = run.signal_and_wait(signal.SIGINT)
    assert status == 130, run.stderr
    plan = json.loads(out.read_text())
    assert plan["status"] == "time_limit" and plan["statistics"]["interrupted"] is True
    assert plan["statistics"]["stopped_by"] == "time_limit"
    assert plan["coverage"]["seen"] == plan["coverage"]["coverable"]
    assert f"wrote        {out}" in stdout
    assert main(["verify", str(path), str(out)]) == 0


def test_ctrl_c_stops_pdv_on_a_real_dem(tmp_path):
    """pdv on rmnp takes about 0.5 s on bounded distance rows: in the child each of its
    searches (a few hundred bounded rows and A* point searches) is slowed by 30 ms, so that it
    lasts about 10 s and a Ctrl-C after 1 s lands inside the greedy; the geometry stays fast."""
    slow_searches = "\n".join([
        "import sys, time",
        "from tcover.model.distances import DistanceOracle",
        "def slowed(real):",
        "    def method(self, *args, **kwargs):",
        "        time.sleep(0.03)",
        "        return real(self, *args, **kwargs)",
        "    return method",
        "DistanceOracle.site_row_within = slowed(DistanceOracle.site_row_within)",
        "DistanceOracle.site_distances = slowed(DistanceOracle.site_distances)",
        "from tcover.cli import main",
        "sys.argv[0] = 'tcover'",
        "sys.exit(main())"])
    out = tmp_path / "plan.json"
    run = Solve(RMNP, "--solver", "pdv", "-o", out, "--save-interrupted",
                prefix=("-c", slow_searches))
    run.wait_for("solving with pdv")
    time.sleep(1.0)  # pdv needs about 10 s here (slowed)
    status, _ = run.signal_and_wait(signal.SIGINT)
    assert status == 130
    plan = json.loads(out.read_text())
    assert plan["status"] == "time_limit" and plan["statistics"]["interrupted"]
    assert 0 < plan["coverage"]["seen"] < plan["coverage"]["coverable"]  # cut short, and says so


def test_sigterm_during_the_atomic_write_leaves_no_temporary_file(tmp_path):
    """The write is slowed down in the child (its fsync sleeps first), so SIGTERM lands in it."""
    path = _instance(tmp_path, dict(instances.small_hills(), name="hills"))
    out = tmp_path / "plan.json"
    slow_fsync = ("import os, sys, time; real = os.fsync; "
                  "os.fsync = lambda fd: (time.sleep(600), real(fd)); "
                  "from tcover.cli import main; sys.argv[0] = 'tcover'; sys.exit(main())")
    run = Solve(path, "--solver", "pdv", "-o", out, prefix=("-c", slow_fsync))
    end = time.monotonic() + 120
    while not list(tmp_path.glob(".plan.json.*.tmp")):
        assert run.process.poll() is None and time.monotonic() < end, "never started the write"
        time.sleep(0.01)
    status, _ = run.signal_and_wait(signal.SIGTERM)
    assert status == 143
    assert not out.exists()
    assert not list(tmp_path.glob(".*.tmp"))


def _sigint_caught_by_the_kernel() -> bool:
    """Whether this process's SIGINT disposition is a handler (``SigCgt`` in /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))
    raise AssertionError("no SigCgt")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
@pytest.mark.skipif(threading.current_thread() is not threading.main_thread(),
                    reason="signal handlers need the main thread")
@pytest.mark.parametrize("solver", ["cpsat", "milp"])
def test_after_a_solve_ctrl_c_is_pythons_again(solver, tmp_path):
    """OR-Tools used to take SIGINT and leave it at the kernel default after CP-SAT's search, so
    the next Ctrl-C killed the process without any cleanup."""
    before = signal.getsignal(signal.SIGINT)
    path = _instance(tmp_path, dict(instances.small_hills(), name="hills"))
    assert main(["solve", str(path), "--solver", solver, "--time-limit", "1", "--quiet"]) == 0
    assert signal.getsignal(signal.SIGINT) is before
    assert _sigint_caught_by_the_kernel()
    with pytest.raises(KeyboardInterrupt):  # and a Ctrl-C now is Python's KeyboardInterrupt
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)


def test_ctrl_c_stops_a_bench_even_inside_routing(tmp_path):
    """Outside ``tcover solve`` Ctrl-C is a KeyboardInterrupt; routing (which keeps the GIL and
    would lose it in its callback) is cancelled and the interrupt raised after it."""
    suite = tmp_path / "suite"
    suite.mkdir()
    _instance(suite, DEMO2)
    process = subprocess.Popen(
        [sys.executable, "-m", "tcover.cli", "bench", str(suite), "-o", str(tmp_path / "out"),
         "--solvers", "decoupled-a", "--param", "solutions=100000000", "--param",
         "max_seconds=600", "--workers", "1", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    time.sleep(5)  # imports, the model, the guards: then 600 s of routing
    assert process.poll() is None
    process.send_signal(signal.SIGINT)
    try:
        _, stderr = process.communicate(timeout=CAP)
    except subprocess.TimeoutExpired:
        process.kill()
        raise AssertionError(f"still running {CAP:g} s after the signal") from None
    assert process.returncode == 130, stderr
    assert not (tmp_path / "out" / "results.jsonl").exists() or \
        (tmp_path / "out" / "results.jsonl").read_text() == ""
