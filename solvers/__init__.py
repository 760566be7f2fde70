"""Solver plug-ins for tcover, one module per solver.

Solvers are registered through the ``tcover.solvers`` entry-point group (see
``pyproject.toml``).  They receive a built :class:`tcover.model.problem.Problem` and return viewpoint
orders; they never compute geometry themselves.
"""
