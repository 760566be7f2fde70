"""Solver plug-ins for tcover, a module or a folder per solver, and the code they share.

The plug-ins -- ``pdv``, ``decoupled_a``, ``decoupled_b``, ``milp``, ``cpsat``, ``alns`` (with
its search engine ``alns_search``) -- are registered through the ``tcover.solvers`` entry-point
group (see ``pyproject.toml``).  They receive a built :class:`tcover.model.problem.Problem` and
return viewpoint orders; they never compute geometry themselves.  What several of them use is
in :mod:`solvers.shared`, not in a plug-in.
"""
