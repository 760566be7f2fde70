"""Guard sets for the decoupled baselines: the greedy cover they share, and an exact one.

:func:`greedy_guards` is the Eidenbenz-style greedy set cover the paper's methods A and B use:
repeatedly the candidate that sees the most still-unseen targets of the set to cover, a
partial view counting the instance's ``partial_weight`` and a target becoming seen by a normal
view or by a partial view opposite (the 120° rule) to an earlier one — the same bookkeeping as
``pdv`` (:class:`~tcover.coverage.SeenTracker`).  Without cones this is the classic greedy, whose
size is at most ``H(d)`` times the optimum (``d`` the most targets one candidate sees, ``H`` the
harmonic number); :func:`greedy_bound` gives that factor.

:func:`exact_guard_count` solves the set cover exactly with HiGHS (small instances; for
measuring the greedy's ratio), partial pairs modelled with pair variables.
"""

from __future__ import annotations

import itertools
import os
import sys

import numpy as np

from tcover import deadline
from tcover.coverage import SeenTracker
from tcover.visibility import views_opposite


def greedy_guards(problem, targets: np.ndarray, allowed: np.ndarray | None = None,
                  tracker: SeenTracker | None = None) -> tuple[list[int], int]:
    """Greedy guard set.

    Parameters
    ----------
    problem
        The built problem.
    targets
        ``(N,)`` bool, the targets to cover.
    allowed
        ``(K,)`` bool, the candidates that may be guards (default: all).
    tracker
        Continue from this tracker's state (it is updated); a new one by default.

    Returns
    -------
    guards, unseen
        The guards in the order chosen (ties: lower candidate index), and how many targets are
        left unseen because no allowed candidate sees them any more — or because the current
        deadline (:mod:`tcover.deadline`) expired, which it checks before every pick: callers
        tell the two apart by asking the deadline.
    """
    cands = problem.candidates
    allowed = np.ones(cands.count, dtype=bool) if allowed is None else allowed.copy()
    if tracker is None:
        cones = problem.instance.sensor.cones
        tracker = SeenTracker(problem.visibility, cands, targets,
                              cones.partial_weight if cones is not None else 1.0)
    guards: list[int] = []
    clock = deadline.current()
    while tracker.remaining and not clock.expired():
        gain = np.where(allowed, tracker.gain, 0.0)
        if not (gain > 0).any():
            gain = np.zeros(cands.count)
            open_ = np.flatnonzero(allowed)
            gain[open_] = tracker.completions(open_)
            if not (gain > 0).any():
                break
        k = int(np.argmax(gain))
        tracker.see(k)
        allowed[k] = False
        guards.append(k)
    return guards, tracker.remaining


def nearest_chain(d: np.ndarray) -> list[int]:
    """An open path over the ``n`` points of the metric ``d``: from point 0, always to the
    nearest point left (ties: the lower index)."""
    n = len(d)
    if n == 0:
        return []
    left = list(range(1, n))
    route = [0]
    while left:
        route.append(left.pop(int(np.argmin(d[route[-1], left]))))
    return route


def greedy_bound(problem, targets: np.ndarray) -> float:
    """``H(d)``: the greedy set cover is at most this many times the optimum (no cones)."""
    d = int((problem.visibility.dense() & targets).sum(axis=1).max(initial=0))
    return float(sum(1.0 / i for i in range(1, d + 1)))


def quiet_highs():
    """A ``highspy.Highs`` with its output off.  HiGHS 1.16 prints a banner from its constructor,
    before any option can be set, so standard output is silenced at the descriptor while it is
    built (it would otherwise land in ``tcover ... --json`` output)."""
    import highspy

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), 1)
            h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    h.setOptionValue("output_flag", False)
    return h


def exact_guard_count(problem, targets: np.ndarray, time_limit: float = 60.0) -> tuple[int, bool]:
    """The fewest guards that see ``targets`` (HiGHS), and whether optimality was proven.

    A target is covered by one normal view, or (with cones) by two partial views more than
    ``opposite_deg`` apart: ``sum y_normal + sum w_pair >= 1`` with ``w_ab <= y_a, y_b``.
    """
    import highspy

    vis, cands = problem.visibility, problem.candidates
    normal, partial = vis.dense(), vis.dense(partial=True)
    h = quiet_highs()
    h.setOptionValue("time_limit", float(time_limit))
    k = cands.count
    inf = highspy.kHighsInf
    h.addVars(k, np.zeros(k), np.ones(k))
    h.changeColsIntegrality(k, np.arange(k), np.full(k, highspy.HighsVarType.kInteger))
    h.changeColsCost(k, np.arange(k), np.ones(k))
    opposite = vis.cones.opposite_deg if vis.cones is not None else None
    n_vars = k
    for p in np.flatnonzero(targets):
        cols = list(np.flatnonzero(normal[:, p]))
        viewers = np.flatnonzero(partial[:, p]) if opposite is not None else []
        for a, b in itertools.combinations(viewers, 2):
            if views_opposite(vis.target_xyz[p], vis.normals[p], cands.xyz[a], cands.xyz[b],
                              opposite):
                h.addVar(0.0, 1.0)
                for y in (a, b):  # w_ab <= y
                    h.addRow(-inf, 0.0, 2, np.array([n_vars, y]), np.array([1.0, -1.0]))
                cols.append(n_vars)
                n_vars += 1
        h.addRow(1.0, inf, len(cols), np.array(cols, dtype=np.int32), np.ones(len(cols)))
    h.run()
    status = h.getModelStatus()
    value = h.getInfo().objective_function_value
    return int(round(value)), status == highspy.HighsModelStatus.kOptimal
