"""Regression tests on optimality gaps over instances/small/ (certified optima).

A change that makes a heuristic's mean gap worse by more than one percentage point than
recorded in instances/small/gaps.json, or that breaks the exact solver's optimality, fails here.
Refresh the records with the commands in reports/README.md after an intended change.
"""

from __future__ import annotations

import json
import statistics

import pytest

from conftest import ROOT
from tcover.formats.instance import read_instance
from tcover.harness.optima import optimum_of, read_optima
from tcover.harness.suite import expand_suite, suite_instances
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution

SMALL = ROOT / "instances" / "small"
OPTIMA = read_optima(SMALL / "optima.json")
RECORD = json.loads((SMALL / "gaps.json").read_text())
HEURISTICS = ("pdv", "decoupled-a", "decoupled-b", "alns")
#: Seconds a solve may take at most: a cap no machine reaches (the solves take 0.1-2 s here);
#: a run it stops fails as such (``_uncapped``), never as a worse gap.
CAP = 600.0


def _uncapped(solution, name: str) -> None:
    """The run ended by its own budget (solutions, iterations, the proof), not by a clock:
    its plan is the one every machine finds."""
    assert solution.status != "time_limit", (
        f"{name}: {solution.solver} was stopped by a clock - the machine is too slow for the "
        "test, whose result would otherwise depend on its speed")


@pytest.fixture(scope="module")
def problems():
    return {path.stem: build_problem(read_instance(path)) for path in suite_instances(SMALL)}


def test_the_suite_is_what_its_spec_says():
    """instances/small/ is reproducible: the spec expands to exactly the committed files."""
    spec = expand_suite((SMALL / "spec.json").read_text())
    assert len(spec) >= 20
    for data in spec:
        committed = json.loads((SMALL / f"{data['name']}.json").read_text())
        assert committed == data
    assert sorted(d["name"] for d in spec) == sorted(OPTIMA)


def test_the_suite_has_the_promised_variety(problems):
    counts = [p.candidates.count for p in problems.values()]
    assert min(counts) >= 15 and max(counts) <= 60
    assert {p.uavs for p in problems.values()} == {1, 2, 3}
    assert sum(p.instance.sensor.cones is not None for p in problems.values()) >= 5
    assert sum(len(p.coverage.active_components) > 1 for p in problems.values()) >= 5
    assert sum(p.start_nodes is not None for p in problems.values()) >= 2


def test_every_optimum_was_certified_for_this_very_file(problems):
    for name, problem in problems.items():
        assert OPTIMA[name]["certified"]
        assert OPTIMA[name]["sha256"] == problem.instance.sha256


@pytest.mark.parametrize("solver", HEURISTICS)
def test_heuristic_gaps_do_not_regress(solver, problems):
    gaps = []
    for name, problem in problems.items():
        solution = solve(problem, solver, seed=0, time_limit=CAP)
        _uncapped(solution, name)
        report = verify_solution(problem.instance, solution, problem)
        assert report.valid, (name, [v.message for v in report.violations])
        optimum = optimum_of(OPTIMA[name])
        # No heuristic beats a proven lower bound.
        assert report.total_length >= optimum * (1 - 1e-6), name
        gaps.append((report.total_length - optimum) / optimum)
    recorded = RECORD["solvers"][solver]["mean_gap"]
    assert statistics.mean(gaps) <= recorded + 0.01, (statistics.mean(gaps), recorded)
    if solver == "alns":  # tcover's own search is held at the certified optimum everywhere
        worst = max(zip(gaps, problems, strict=True), key=lambda pair: pair[0])
        assert worst[0] <= 1e-4, worst


def test_the_milp_still_proves_every_optimum(problems):
    for name, problem in problems.items():
        solution = solve(problem, "milp", time_limit=CAP)
        _uncapped(solution, name)
        assert solution.status == "optimal", name
        assert solution.total_length == pytest.approx(optimum_of(OPTIMA[name]), rel=1e-6), name
        assert solution.lower_bound <= solution.total_length * (1 + 1e-9)


def test_gaps_command_reproduces_the_record_and_writes_the_report(tmp_path):
    import shutil

    from tcover.cli import main

    for name in ("small-01-hills", "small-02-valleys", "small-03-ridges"):
        shutil.copy(SMALL / f"{name}.json", tmp_path)
    report, record = tmp_path / "gaps.md", tmp_path / "gaps.json"
    assert main(["gaps", str(tmp_path), "--optima", str(SMALL / "optima.json"), "--solvers",
                 "pdv,decoupled-b", "-o", str(report), "--record", str(record), "--quiet"]) == 0
    recorded = {(r["instance"], r["solver"]): r for r in RECORD["rows"]}
    rows = json.loads(record.read_text())["rows"]
    assert len(rows) == 6
    for row in rows:
        old = recorded[(row["instance"], row["solver"])]
        assert row["status"] != "time_limit", row  # a clock would make it the machine's
        assert row["verified"] and row["length"] == pytest.approx(old["length"], rel=1e-12)
        assert row["gap"] == pytest.approx(old["gap"], abs=1e-12)
    assert "| pdv |" in report.read_text()
    assert main(["gaps", str(tmp_path), "--optima", str(SMALL / "optima.json"), "--solvers",
                 "pdv", "-o", str(report), "--quiet"]) == 2  # kept without --overwrite
