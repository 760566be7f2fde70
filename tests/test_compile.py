"""A cold start keeps the promises: what a solve calls is compiled before its clock starts.

:func:`tcover.solve.solve` compiles the kernels a solve declares (:class:`tcover.solver.Kernels`:
the model's and the solver's own) before it starts the time limit's clock.  These tests hold the
declarations to the calls -- after the compile stage a solve with every built-in solver compiles
and loads nothing -- and check that the compile stage's seconds stay outside the limit.  They
count numba's compile events and overloads, never seconds: the result does not depend on how
fast the machine is.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest
from numba import njit, types
from numba.core import event

from conftest import ROOT, build, instance_dict
from tcover import deadline
from tcover.registry import solver_names
from tcover.solve import solve
from tcover.solver import Capabilities, Kernels, SolverResult

#: The conformance suite's small instances -- plain, with cones (coverage's kernel), with start
#: positions (the search's asymmetric tour) -- and a fleet whose sorties return within an
#: endurance (the split into sorties, flight times).
CASES = ["small-hills-25", "cones-25", "with-starts-25", "fleet"]
FLEET = instance_dict(
    name="fleet", uavs=2, candidates={"max": 25},
    terrain={"generator": {"family": "ridges", "seed": 2, "rows": 14, "cols": 16, "relief": 50},
             "cell_size": [10, 12]},
    outposts=[{"x": 10, "y": 10, "mast": 3}],
    flight={"clearance": 3, "max_agl": 50, "margin": 1, "levels": 2},
    fleet={"return": True, "endurance": 150, "sorties": 3,
           "speed": {"cruise": 8, "climb": 3, "descent": 2, "capture": 2}})

#: Run in a fresh interpreter (an earlier test of this process may have loaded what a solve
#: calls): for each case, build, compile the declared kernels, then solve and report every
#: numba compilation and every specialisation loaded (from the cache or compiled) meanwhile.
PROBE = r"""
import json, sys
from numba.core import event
from numba.core.registry import CPUDispatcher
import instances
from conftest import build
from tcover.errors import InputError
from tcover.registry import get_solver
from tcover.solve import check_support, solve
from tcover.kernels import compile_kernels, solve_kernels

class Compiles(event.Listener):
    def __init__(self):
        self.names = []
    def on_start(self, ev):
        d = ev.data["dispatcher"]
        self.names.append(f"{d.py_func.__module__}.{d.py_func.__qualname__}{ev.data['args']}")
    def on_end(self, ev):
        pass

def overloads():
    out = {}
    for name, module in list(sys.modules.items()):
        if module is None or not name.startswith(("tcover", "solvers")):
            continue
        for value in list(vars(module).values()):
            if isinstance(value, CPUDispatcher):
                out[id(value)] = (value, set(value.overloads))
    return out

solver_name, cases, fleet = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
solver = get_solver(solver_name)
report = {}
for case in cases:
    problem = build(fleet if case == "fleet" else instances.NAMED[case]())
    try:
        check_support(solver, problem.instance)
    except InputError:
        report[case] = None
        continue
    compile_kernels(solve_kernels(solver), problem)
    before = overloads()
    compiles = Compiles()
    with event.install_listener("numba:compile", compiles):
        solve(problem, solver, seed=1, time_limit=300)
    loaded = []
    for key, (d, sigs) in overloads().items():
        for sig in sigs - before.get(key, (None, set()))[1]:
            loaded.append(f"{d.py_func.__module__}.{d.py_func.__qualname__}{sig}")
    report[case] = {"compiled": compiles.names, "loaded": sorted(loaded)}
print(json.dumps(report))
"""


def _probe(solver: str) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests"), env.get("PYTHONPATH", "")])
    done = subprocess.run([sys.executable, "-c", PROBE, solver, json.dumps(CASES),
                           json.dumps(FLEET)], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=1800)
    assert done.returncode == 0, done.stderr[-4000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize("solver", solver_names())
def test_a_solve_after_the_compile_stage_compiles_nothing(solver):
    """With every built-in solver, on plain, cone, start and fleet instances: once the
    declared kernels are compiled, the solve compiles no numba kernel and loads no
    specialisation it did not declare -- so a first run after install spends none of its time
    limit compiling, and the declared signatures cannot drift from the calls unnoticed."""
    report = _probe(solver)
    assert any(got is not None for got in report.values()), report
    for case, got in report.items():
        if got is not None:
            assert got == {"compiled": [], "loaded": []}, (case, got)


class _Compiles(event.Listener):
    """Counts numba compilations while installed."""

    def __init__(self):
        self.count = 0

    def on_start(self, _event):
        self.count += 1

    def on_end(self, _event):
        pass


def _fresh_kernel():
    """A kernel no earlier call compiled (``cache=False``: each one compiles afresh)."""

    @njit(cache=False)
    def step(x):
        return x + 1

    return step


class _PlugIn:
    """A third-party solver: declares a kernel (or not) and records what its solve saw."""

    name = "plug-in"
    description = "records the compile stage"
    capabilities = Capabilities(cones=True, starts=True, exact=False)
    parameters = ()

    def __init__(self, declare: bool):
        self.kernel = _fresh_kernel()
        self.seen: dict = {}
        if declare:
            self.kernels = (Kernels("plug-in kernels", lambda problem: [(self.kernel,
                                                                        (types.int64,))]),)

    def available(self) -> bool:
        return True

    def solve(self, problem, uavs, params, seed, time_limit):
        clock = deadline.current()
        self.seen.update(limit=time_limit, started=clock.started,
                         compiled_before=bool(self.kernel.signatures))
        compiles = _Compiles()
        with event.install_listener("numba:compile", compiles):
            self.kernel(1)
        self.seen["compiles_inside"] = compiles.count
        return SolverResult([[] for _ in range(uavs)], "time_limit")


@pytest.fixture(scope="module")
def small_problem():
    return build(instance_dict(candidates={"max": 10}))


def test_declared_kernels_compile_before_the_clock_with_their_own_progress_line(small_problem):
    """The plug-in's kernel is compiled before its solve is called and before the time
    limit's clock starts; the stage says so on the progress callback, and its seconds are in
    the statistics, not in ``runtime_s``.  A second solve loads nothing new and says nothing."""
    solver = _PlugIn(declare=True)
    lines = []

    def progress(text):
        lines.append((text, time.perf_counter()))

    solution = solve(small_problem, solver, time_limit=5.0, progress=progress)
    compiling = [(text, at) for text, at in lines if text.startswith("compiling")]
    assert [text for text, _ in compiling] == [
        "compiling plug-in kernels (first run after install; cached afterwards)"]
    assert solver.seen["compiled_before"] and solver.seen["compiles_inside"] == 0
    assert compiling[0][1] < solver.seen["started"]  # the clock started after the stage
    assert solution.statistics["compile_seconds"] > 0
    lines.clear()
    solve(small_problem, solver, time_limit=5.0, progress=progress)  # compiled already
    assert not [text for text, _ in lines if text.startswith("compiling")]
    assert solver.seen["compiles_inside"] == 0


def test_a_plug_in_without_declared_kernels_still_solves(small_problem):
    """``kernels`` is optional: a solver that declares none runs as before (its kernels
    compile when first called, inside its solve)."""
    solver = _PlugIn(declare=False)
    assert not hasattr(solver, "kernels")
    solution = solve(small_problem, solver, time_limit=5.0)
    assert not solver.seen["compiled_before"] and solver.seen["compiles_inside"] == 1
    assert "compile_seconds" in solution.statistics


#: A first solve after install, in a fresh interpreter with an empty numba cache: counts the
#: compilations of the build, of the compile stage and inside the solver's own call.
COLD = r"""
import json, sys
from numba.core import event
import instances
from conftest import build
from tcover.registry import get_solver
from tcover.solve import solve

phase = ["build"]
counts = {"build": 0, "stage": 0, "solver": 0, "after": 0}

class Compiles(event.Listener):
    def on_start(self, ev):
        counts[phase[0]] += 1
    def on_end(self, ev):
        pass

inner = get_solver(sys.argv[1])

class Timed:
    def __getattr__(self, name):
        return getattr(inner, name)
    def solve(self, *args):
        phase[0] = "solver"
        try:
            return inner.solve(*args)
        finally:
            phase[0] = "after"

lines = []
with event.install_listener("numba:compile", Compiles()):
    problem = build(instances.NAMED["small-hills-25"]())
    phase[0] = "stage"
    solution = solve(problem, Timed(), seed=1, time_limit=float(sys.argv[2]),
                     progress=lines.append)
print(json.dumps({"counts": counts, "lines": lines, "status": solution.status,
                  "compile_seconds": solution.statistics["compile_seconds"]}))
"""


@pytest.mark.slow
def test_a_cold_start_compiles_before_the_time_limit_starts(tmp_path):
    """With an empty kernel cache (a first run after install) and a time limit, ``pdv``'s
    kernels compile in the compile stage, with its progress line, and none inside the
    solver's call: the limit is the solver's, as on a warm start."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests"), env.get("PYTHONPATH", "")])
    done = subprocess.run([sys.executable, "-c", COLD, "pdv", "30"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr[-4000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert got["counts"]["build"] > 0 and got["counts"]["stage"] > 0, got
    assert got["counts"]["solver"] == 0 and got["counts"]["after"] == 0, got
    assert got["lines"][0] == "compiling model kernels (first run after install; cached afterwards)"
    assert got["status"] == "feasible" and got["compile_seconds"] > 0
