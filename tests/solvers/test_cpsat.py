"""CP-SAT, the independent exact model, cross-checks the MILP."""

from __future__ import annotations

import pytest

from conftest import ROOT, build
from tcover.formats.instance import read_instance
from tcover.harness.optima import optimum_of, read_optima
from tcover.model.problem import build_problem
from tcover.solve import solve
from tcover.verify import verify_solution
from tiny import TINY, exhaustive_optimum

OPTIMA = read_optima(ROOT / "instances" / "small" / "optima.json")
#: Instances where CP-SAT proved optimality within 3 s when the optima were certified.
FAST = sorted(k for k, r in OPTIMA.items() if r["cpsat"]["status"] == "optimal"
              and r["cpsat"]["seconds"] <= 3.0)
SLOW = sorted(k for k in OPTIMA if k not in FAST)


@pytest.mark.parametrize("name", sorted(TINY))
def test_cpsat_equals_exhaustive_enumeration(name):
    problem = build(TINY[name])
    solution = solve(problem, "cpsat", time_limit=60)
    assert solution.status == "optimal"
    assert verify_solution(problem.instance, solution, problem).valid
    assert solution.total_length == pytest.approx(exhaustive_optimum(problem, problem.uavs),
                                                  rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("name", FAST)
def test_where_both_prove_optimality_they_agree(name):
    problem = build_problem(read_instance(ROOT / "instances" / "small" / f"{name}.json"))
    solution = solve(problem, "cpsat", time_limit=30)
    assert solution.status == "optimal"
    optimum = optimum_of(OPTIMA[name])
    assert solution.total_length == pytest.approx(optimum, rel=1e-6)
    assert solution.lower_bound <= optimum * (1 + 1e-6)


@pytest.mark.parametrize("name", SLOW)
def test_where_cpsat_cannot_prove_it_brackets_the_optimum(name):
    problem = build_problem(read_instance(ROOT / "instances" / "small" / f"{name}.json"))
    solution = solve(problem, "cpsat", time_limit=2.0)
    optimum = optimum_of(OPTIMA[name])
    assert verify_solution(problem.instance, solution, problem).valid
    assert solution.total_length >= optimum * (1 - 1e-6)
    assert solution.lower_bound <= optimum * (1 + 1e-6)


def test_the_certified_file_agrees_with_itself():
    for name, record in OPTIMA.items():
        cp = record["cpsat"]
        assert record["certified"] and cp["verified"], name
        if cp["status"] == "optimal":
            assert cp["length"] == pytest.approx(record["optimum"], rel=1e-6), name
        else:
            assert cp["length"] >= record["optimum"] * (1 - 1e-6), name
            assert cp["lower_bound"] <= record["optimum"] * (1 + 1e-6), name
