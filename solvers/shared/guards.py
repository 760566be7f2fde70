"""Guard sets for the decoupled baselines: the greedy cover they share, and an exact one.

:func:`greedy_guards` is the Eidenbenz-style greedy set cover the paper's methods A and B use:
repeatedly the candidate that sees the most still-unseen targets of the set to cover, a
partial view counting the instance's ``partial_weight`` and a target becoming seen by a normal
view or by a partial view opposite (the 120° rule) to an earlier one — the same bookkeeping as
``pdv`` (:class:`~tcover.model.coverage.SeenTracker`).  Without cones this is the classic greedy, whose
size is at most ``H(d)`` times the optimum (``d`` the most targets one candidate sees, ``H`` the
harmonic number); :func:`greedy_bound` gives that factor.

:func:`exact_guards` is the smallest guard set, a declarative model in cvxpy solved by HiGHS's
MILP (``decoupled-a --param guards=exact``): a boolean ``y_k`` per viewpoint, a continuous
``0 <= w_ab <= y_a, y_b`` per admissible pair of partial viewers (more than ``opposite_deg``
apart), ``sum_{N(p)} y + sum_{Q(p)} w >= 1`` per target, minimise ``sum y``.  The data are the
reduced covering data of ``milp`` (:func:`solvers.shared.cover.reduce_views`: viewpoints that see no
target dropped, dominated targets dropped, single-viewer targets fixed), so both exact models
decide coverage by the same rules as :class:`~tcover.model.coverage.SeenTracker`.

:func:`exact_guard_count` solves the same set cover with highspy directly (the benchmark's
cross-check of the cvxpy model).
"""

from __future__ import annotations

import contextlib
import itertools
import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

from solvers.shared.cover import reduce_views
from solvers.shared.highs import highspy_module, quiet_highs
from tcover import deadline
from tcover.deadline import DeadlineExpired, wait_for
from tcover.model.coverage import SeenTracker
from tcover.model.visibility import views_opposite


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


def exact_guard_count(problem, targets: np.ndarray, time_limit: float = 60.0) -> tuple[int, bool]:
    """The fewest guards that see ``targets`` (HiGHS), and whether optimality was proven.

    A target is covered by one normal view, or (with cones) by two partial views more than
    ``opposite_deg`` apart: ``sum y_normal + sum w_pair >= 1`` with ``w_ab <= y_a, y_b``.
    """
    highspy = highspy_module()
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


#: Longest the exact guard MILP runs (seconds) when the solve has no tighter deadline.
EXACT_SECONDS = 60.0


@dataclass
class GuardInfo:
    """How :func:`exact_guards` chose its set (recorded in ``decoupled-a``'s statistics).

    ``method``: ``exact`` (the MILP's set: proven minimum when ``optimal``, else HiGHS's best
    incumbent, used because it was no larger than the greedy set) or ``greedy-fallback`` (the
    MILP stopped with no incumbent, or a worse one, or the deadline struck first).
    ``bound``: a proven lower bound on the number of guards (``None`` when none was proven).
    """

    method: str
    optimal: bool
    bound: int | None
    status: str
    seconds: float
    viewpoints: int = 0
    targets: int = 0
    pairs: int = 0
    greedy: int | None = None  # the greedy set's size, when it was computed for comparison
    notes: list[str] = field(default_factory=list)

    def statistics(self) -> dict:
        out = {"guard_set": self.method, "guards_optimal": self.optimal,
               "guard_bound": self.bound, "guard_milp_status": self.status,
               "guard_milp_seconds": self.seconds,
               "guard_model": {"viewpoints": self.viewpoints, "targets": self.targets,
                               "pairs": self.pairs}}
        if self.greedy is not None:
            out["guards_greedy"] = self.greedy
        return out


def _guard_model(problem, targets: np.ndarray, allowed: np.ndarray):
    """The reduced covering data over the ``allowed`` candidates (``milp``'s reductions)."""
    vis = problem.visibility
    tidx = np.flatnonzero(targets)
    normal = vis.dense()[:, tidx] & allowed[:, None]
    partial = (vis.dense(partial=True)[:, tidx] & allowed[:, None]) if vis.cones is not None \
        else np.zeros_like(normal)
    keep = normal.any(axis=1) | partial.any(axis=1)
    return reduce_views(problem, tidx, normal, partial, keep)


def _solve_cover(data, seconds: float):
    """The cvxpy model of the cover over ``data``; returns ``(status, y or None, bound)``."""
    import cvxpy as cp  # lazy: heavy, and needed only for guards=exact

    rows = [t for t in range(len(data.normal)) if len(data.normal[t]) or data.pairs[t]]
    pair_col: dict[tuple[int, int], int] = {}
    rn, cn, rp, cp_ = [], [], [], []
    for r, t in enumerate(rows):
        rn += [r] * len(data.normal[t])
        cn += [int(k) for k in data.normal[t]]
        for a, b in data.pairs[t]:
            rp.append(r)
            cp_.append(pair_col.setdefault((min(a, b), max(a, b)), len(pair_col)))
    n, m = data.n, len(rows)
    y = cp.Variable(n, boolean=True)
    lhs = sparse.csr_matrix((np.ones(len(rn)), (rn, cn)), shape=(m, n)) @ y
    constraints = []
    if pair_col:
        ends = np.array(list(pair_col), dtype=np.int64)
        w = cp.Variable(len(pair_col), nonneg=True)
        lhs = lhs + sparse.csr_matrix((np.ones(len(rp)), (rp, cp_)),
                                      shape=(m, len(pair_col))) @ w
        constraints += [w <= y[ends[:, 0]], w <= y[ends[:, 1]]]
    constraints.append(lhs >= 1)
    if len(data.fixed):
        constraints.append(y[data.fixed] == 1)
    prob = cp.Problem(cp.Minimize(cp.sum(y)), constraints)
    quiet_highs()  # HiGHS prints its banner once per process, at the first Highs(): here
    try:
        with warnings.catch_warnings():  # "solution may be inaccurate" on a time-out
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=cp.HIGHS, time_limit=max(float(seconds), 0.01))
    except (cp.error.SolverError, ValueError) as exc:  # e.g. stopped with no solution at all
        return f"solver error: {exc}"[:200], None, None, (n, m, len(pair_col))
    bound = None
    extra = getattr(prob.solver_stats, "extra_stats", None)
    dual = getattr(extra, "mip_dual_bound", None)
    if dual is not None and math.isfinite(dual):
        bound = int(math.ceil(dual - 1e-6))
    value = None
    with contextlib.suppress(TypeError, ValueError):
        if y.value is not None:
            value = np.asarray(y.value, dtype=np.float64) > 0.5
    if value is not None:  # an incumbent must really cover every row of the model
        chosen = value.astype(np.float64)
        ok = all(chosen[data.normal[t]].sum() >= 1
                 or any(value[a] and value[b] for a, b in data.pairs[t]) for t in rows)
        value = value if ok else None
    return prob.status, value, bound, (n, m, len(pair_col))


def exact_guards(problem, targets: np.ndarray, allowed: np.ndarray | None = None,
                 tracker: SeenTracker | None = None, seconds: float = EXACT_SECONDS
                 ) -> tuple[list[int], int, GuardInfo]:
    """The smallest guard set (module docstring), as :func:`greedy_guards` returns one.

    The MILP gets ``seconds``, or half of what the current deadline leaves if that is less
    (routing needs the rest).  HiGHS under cvxpy cannot be stopped from outside (cvxpy keeps
    the ``Highs`` object to itself), so it is given that time as its own ``time_limit``; an
    interrupt (Ctrl-C) takes effect when it returns.  Unproven, its incumbent is used if it
    is a cover no larger than the greedy set, else the greedy set (``greedy-fallback``).

    Returns
    -------
    guards, unseen, info
        The guards in greedy order over the set (the guard seeing the most first, so a plan
        cut short keeps the best ones; ``tracker``, if given, follows that order), how many
        targets no allowed candidate can see, and :class:`GuardInfo`.
    """
    cands = problem.candidates
    allowed = np.ones(cands.count, dtype=bool) if allowed is None else np.asarray(allowed, bool)
    clock = deadline.current()
    start = time.perf_counter()

    def fallback(status, notes=(), **sizes):
        info = GuardInfo("greedy-fallback", False, None, status,
                         time.perf_counter() - start, notes=list(notes), **sizes)
        guards, unseen = greedy_guards(problem, targets, allowed, tracker)
        info.greedy = len(guards)
        return guards, unseen, info

    limit = seconds if not clock.limited else min(seconds, clock.remaining() / 2)
    try:
        clock.check()
        data = _guard_model(problem, targets, allowed)
        clock.note(f"guards: exact cover over {data.n} viewpoints (cvxpy, HiGHS)")
        status, value, bound, (n, m, pairs) = wait_for(
            lambda: _solve_cover(data, limit), stop=lambda: None, deadline=clock)
    except DeadlineExpired:
        return fallback("deadline before the model")
    sizes = {"viewpoints": n, "targets": m, "pairs": pairs}
    optimal = status == "optimal" and value is not None
    if value is None:
        return fallback(status, **sizes)
    chosen = np.zeros(cands.count, dtype=bool)
    chosen[data.cand[value]] = True
    greedy_size = None
    if not optimal:  # an unproven incumbent: only if the greedy set is no smaller
        with deadline.active(deadline.Deadline()):
            greedy_size = len(greedy_guards(problem, targets, allowed)[0])
        if greedy_size < chosen.sum():
            guards, unseen, info = fallback(status, ["greedy smaller than the incumbent"],
                                            **sizes)
            info.bound = bound
            return guards, unseen, info
    # The order: the greedy restricted to the chosen set (it picks all of a minimal cover); it
    # is a few picks, so it runs whole even past the deadline.
    with deadline.active(deadline.Deadline()):
        guards, unseen = greedy_guards(problem, targets, allowed & chosen, tracker)
    info = GuardInfo("exact", optimal, len(guards) if optimal else bound, status,
                     time.perf_counter() - start, greedy=greedy_size, **sizes)
    return guards, unseen, info
