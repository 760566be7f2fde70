"""The solver protocol's parameters and results."""

from __future__ import annotations

import pytest

from tcover.errors import InputError
from tcover.registry import get_solver
from tcover.solver import SolverResult, resolve_params


def test_defaults_fill_unset_parameters():
    assert resolve_params(get_solver("pdv")) == {"alpha": 0.7, "beta": 0.22}
    assert resolve_params(get_solver("pdv"), ["alpha=0.5"]) == {"alpha": 0.5, "beta": 0.22}
    assert resolve_params(get_solver("pdv"), {"beta": 1}) == {"alpha": 0.7, "beta": 1}


@pytest.mark.parametrize("given, message", [
    (["gamma=1"], "param gamma: pdv has no such parameter (it has alpha, beta)"),
    (["alpha=high"], "param alpha: must be a number, not 'high'"),
    (["alpha=1.5"], "param alpha: must be at most 1, got 1.5"),
    (["beta=-0.1"], "param beta: must be at least 0, got -0.1"),
    (["alpha"], "param: expected name=value, got 'alpha'"),
    (["alpha=nan"], "param alpha: must be finite"),
])
def test_bad_parameters_are_refused_with_the_reason(given, message):
    with pytest.raises(InputError) as info:
        resolve_params(get_solver("pdv"), given)
    assert str(info.value) == message


def test_results_only_take_known_statuses():
    with pytest.raises(ValueError):
        SolverResult(routes=[], status="done")


def test_importable_tells_installed_modules_from_missing_ones():
    from tcover.solver import importable

    assert importable("numpy") and importable("ortools.sat.python.cp_model")
    assert not importable("no_such_module_tcover")
    assert not importable("no_such_package_tcover.sub")
