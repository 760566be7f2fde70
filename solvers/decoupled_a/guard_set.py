"""The guard set both of ``decoupled-a``'s paths route: the paper's greedy one, or the smallest."""

from __future__ import annotations

from solvers.shared.guards import exact_guards, greedy_guards

#: Guard sets: ``greedy`` (the paper's) or ``exact`` (the smallest, :func:`exact_guards`).
GUARD_SETS = ("greedy", "exact")


def choose_guards(problem, targets, allowed, params, tracker=None):
    """The guard set ``params["guards"]`` asks for.

    Parameters
    ----------
    problem
        The problem.
    targets
        The targets to see (a boolean mask, ``S_c``).
    allowed
        The candidates that may be guards (a boolean mask).
    params
        The solver's resolved parameters.
    tracker
        A :class:`~tcover.model.coverage.SeenTracker` to record the picks in, if any.

    Returns
    -------
    guards, unseen, statistics
        The guards (candidate indices, in the greedy's order), the targets left unseen, and
        figures of an exact set (empty for ``greedy``: the paper's plans and files stay as
        they were).
    """
    if params.get("guards", "greedy") == "exact":
        guards, unseen, info = exact_guards(problem, targets, allowed, tracker)
        return guards, unseen, info.statistics()
    guards, unseen = greedy_guards(problem, targets, allowed, tracker)
    return guards, unseen, {}
