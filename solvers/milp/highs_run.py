"""One solve's clock, statistics and HiGHS calls, and the root cut loop both models share.

The root cut loop is deterministic: its LP solves are HiGHS's serial dual simplex
(:data:`LP_OPTIONS`), its separation has no randomness, and it stops by its own rules —
``cut_rounds`` rounds, no violated cut, or stalled (ten rounds that moved the bound by less
than 1e-6 relative) — unless the clock caps it first; ``statistics.root_stopped_by`` says which
(``"cut_rounds"``, ``"no violated cut"``, ``"stalled"``, ``"time"``).  The bound after round
``k`` is the same in every run; only where a time limit cuts the loop depends on the machine.
HiGHS's own ``time_limit`` counts its run clock over every solve of one model, so each solve
is given that clock plus the time the deadline leaves (:meth:`HighsRun._limit_highs`).
"""

from __future__ import annotations

import time

import numpy as np

from solvers.milp.cuts import TOL, separate
from solvers.milp.model import Model, drop_slack_cuts
from solvers.shared.cover import CoverData
from solvers.shared.highs import highspy_module
from tcover import deadline
from tcover.deadline import wait_for
from tcover.solver import BOUND_SCOPE

#: HiGHS options of the root cut loop's LP solves (:meth:`HighsRun._root_cut_loop`).
LP_OPTIONS = {"solver": "simplex", "simplex_strategy": 1, "parallel": "off"}


def highs_solution(values: np.ndarray):
    """Column values as a ``highspy.HighsSolution`` (a MIP start)."""
    highspy = highspy_module()
    solution = highspy.HighsSolution()
    solution.col_value = values.tolist()
    return solution


class HighsRun:
    """The state of one solve: the time limit bounds all of it (:mod:`tcover.deadline`); each
    HiGHS call runs in a worker thread (:func:`wait_for`) with its ``time_limit`` set to what
    remains and an interrupt callback that stops it when the deadline expires."""

    def __init__(self, problem, uavs, params, seed, time_limit):
        self.problem, self.uavs, self.params, self.seed = problem, uavs, params, seed
        self.start = time.perf_counter()
        self.clock = deadline.current().within(time_limit)
        self.stats: dict = {"optimal_on": BOUND_SCOPE}
        self._stop_highs = False
        self._lp_seconds = 0.0  # the longest LP solve of the root cut loop

    def _left(self) -> float:
        """Seconds the deadline leaves."""
        return self.clock.remaining()

    def _limit_highs(self, h) -> None:
        """Set HiGHS's ``time_limit`` to what the deadline leaves.  HiGHS measures the limit on
        its run clock, which adds up over every ``run()`` of one ``Highs`` (highspy 1.16): a
        limit of the time left alone would stop a re-solve as soon as the earlier solves have
        taken that long, however much time the deadline still has (the root cut loop would
        end early, at a round that depends on the machine's speed).  So the limit is the run
        clock so far plus the time left."""
        h.setOptionValue("time_limit", float(min(h.getRunTime() + self._left(), 1e7)))

    def _count(self, data: CoverData) -> CoverData:
        """Note the size of the model's data, and what the reductions took out, in the
        statistics."""
        self.stats.update(viewpoints=data.n, targets=len(data.normal),
                          dropped_viewpoints=data.dropped_viewpoints,
                          dropped_targets=data.dropped_targets, fixed_viewpoints=len(data.fixed))
        return data

    def _highs_run(self, h) -> None:
        """``h.run()`` in a worker thread; stopped through the interrupt callbacks once the
        deadline expires."""
        if not getattr(h, "_tcover_interrupts", False):
            def interrupt(event):
                if self._stop_highs:
                    event.interrupt()

            for callbacks in (h.cbSimplexInterrupt, h.cbIpmInterrupt, h.cbMipInterrupt):
                callbacks.subscribe(interrupt)
            h._tcover_interrupts = True
        self._stop_highs = False

        def stop():
            self._stop_highs = True

        wait_for(h.run, stop, self.clock)
        if self._stop_highs:
            self.stats["stopped_in"] = "highs"

    def _root_cut_loop(self, model: Model, data: CoverData, upper: float) -> float:
        """Solve the LP relaxation, add violated cuts, repeat; returns the final LP bound.

        The LP is the model with integrality switched off (so HiGHS hot-starts its simplex
        after each round of rows).  After each round, reduced-cost fixing: a column whose
        reduced cost would lift the bound above ``upper`` (a known plan's length) is zero in
        every better plan, so its upper bound becomes 0.
        """
        highspy = highspy_module()
        h = model.h
        ncol = h.getNumCol()
        integrality = [h.getColIntegrality(j)[1] for j in range(ncol)]
        h.changeColsIntegrality(ncol, np.arange(ncol, dtype=np.int32),
                                np.full(ncol, highspy.HighsVarType.kContinuous))
        # The same pivots on any machine: HiGHS's serial dual simplex, never an algorithm or a
        # parallel simplex "choose" would pick by the model's size or the cores (restored for
        # the MILP below).
        before = {option: h.getOptionValue(option)[1] for option in LP_OPTIONS}
        for option, value in LP_OPTIONS.items():
            h.setOptionValue(option, value)
        bound, history, fixed = 0.0, [], 0
        model.fixed_links = np.zeros(len(model.link_cols), bool)
        stopped_by = "cut_rounds"
        for _ in range(int(self.params["cut_rounds"])):
            if self.clock.expired():
                stopped_by = "time"
                break
            self._limit_highs(h)
            started = time.perf_counter()
            self._highs_run(h)
            self._lp_seconds = max(self._lp_seconds, time.perf_counter() - started)
            status = h.getModelStatus()
            if status != highspy.HighsModelStatus.kOptimal:
                stopped_by = "time" if self.clock.expired() else \
                    f"LP {h.modelStatusToString(status)}"
                break
            bound = float(h.getInfo().objective_function_value)
            history.append(bound)
            values = np.array(h.getSolution().col_value)
            fixed += _fix_by_reduced_cost(model, bound, upper, values)
            if separate(model, data, values) == 0:
                # separation stops early (with what it found) when the deadline expires
                stopped_by = "time" if self.clock.expired() else "no violated cut"
                break
            # Stop tailing off: ten rounds that moved the bound by less than 1e-6 (relative).
            if len(history) > 10 and history[-1] - history[-11] <= 1e-6 * max(1.0, abs(bound)):
                stopped_by = "stalled"
                break
        dropped = drop_slack_cuts(model) if history else 0
        for option, value in before.items():
            h.setOptionValue(option, value)
        # Back to a MIP: restore integrality of the original columns (cuts add rows only).
        h.changeColsIntegrality(ncol, np.arange(ncol, dtype=np.int32), np.array(integrality))
        self.stats.update(cut_rounds=len(history), root_cuts=dict(model.cuts), fixed_columns=fixed,
                          slack_cuts_dropped=dropped, root_stopped_by=stopped_by)
        return bound


def _fix_by_reduced_cost(model: Model, bound: float, upper: float, values: np.ndarray) -> int:
    """Fix to zero the links and visits at zero in the LP solution whose reduced cost would
    lift the LP ``bound`` above ``upper``; returns how many."""
    h = model.h
    fixable = np.concatenate([model.link_cols, model.y])
    reduced = np.array(h.getSolution().col_dual)[fixable]
    lifts = (bound + reduced > upper + TOL) & (values[fixable] < TOL)
    if not lifts.any():
        return 0
    cols = fixable[lifts].astype(np.int32)
    h.changeColsBounds(len(cols), cols, np.zeros(len(cols)), np.zeros(len(cols)))
    model.fixed_links[lifts[:len(model.link_cols)]] = True
    return len(cols)
