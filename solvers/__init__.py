"""Solver plug-ins for tcover, one module per solver, and the code they share.

The plug-ins -- ``pdv``, ``decoupled_a``, ``decoupled_b``, ``milp``, ``cpsat``, ``alns`` (with
its package ``alns_search``) -- are registered through the ``tcover.solvers`` entry-point group
(see ``pyproject.toml``).  They receive a built :class:`tcover.model.problem.Problem` and return
viewpoint orders; they never compute geometry themselves.  Shared modules: ``cover`` (the
covering data and its reductions), ``highs`` (HiGHS, optional, and its quiet options),
``guards`` (guard sets for the decoupled methods) and ``sortie_fill`` (one more sortie while
one can see more).
"""
