"""Solvers are found through the tcover.solvers entry points, lazily and by name."""

from __future__ import annotations

import sys

import pytest

from tcover.errors import InputError
from tcover.registry import get_solver, solver_names
from tcover.solver import Solver


def test_builtin_solvers_are_registered_through_entry_points():
    assert "pdv" in solver_names()
    solver = get_solver("pdv")
    assert isinstance(solver, Solver)
    assert solver.capabilities.cones and solver.capabilities.starts
    assert not solver.capabilities.exact


def test_unknown_solver_names_the_registered_ones():
    with pytest.raises(InputError, match=r"^solver: unknown solver 'nope' \(registered: .*pdv"):
        get_solver("nope")


def test_listing_names_does_not_import_solver_modules():
    import importlib.metadata

    importlib.metadata.entry_points(group="tcover.solvers")  # warm the metadata cache
    loaded = {name for name in sys.modules if name.startswith("solvers.")}
    solver_names()
    assert {name for name in sys.modules if name.startswith("solvers.")} == loaded
