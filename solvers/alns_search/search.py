"""The adaptive large neighbourhood search loop.

Each iteration draws a destroy and a repair operator from the roulette wheel, removes ``q``
viewpoints (``q`` uniform in ``1 .. min(viewpoints, ruin_max, max(ruin_min, ruin *
viewpoints))``), covers what they
uncovered again, drops the viewpoints that became redundant, improves the tour by local search
from the changed places, and accepts or rejects the result
(:mod:`~solvers.alns_search.accept`).  Every new best plan is also given the set-exchange
descent (:func:`~solvers.alns_search.operators.exchange_descent`), at most once every
``exchange_gap`` iterations.  With ``restart`` the search returns to the best plan after that
many iterations without a new best.  With closed paths and no launch sites, a tenth of the
iterations first move an anchor along its tour (:meth:`~solvers.alns_search.plan.Plan.rebase`).

:func:`best_of_starts` runs several such searches from the same plan, each with its own random
stream (:func:`start_rng`), and keeps the best: one search that settles in a poor basin stays
there however long it runs, while another stream from the same start often does not.

The iteration budget decides the work; the deadline only caps it (``stopped_by:
"time_limit"``).  Distance rows asked for by an insertion may raise
:class:`~tcover.deadline.DeadlineExpired`: the iteration is undone and the search ends.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from solvers.alns_search.accept import (
    ACCEPTED,
    BEST,
    BETTER,
    REJECTED,
    RecordToRecord,
    RouletteWheel,
    SimulatedAnnealing,
)
from solvers.alns_search.missions import balance, lex_less
from solvers.alns_search.operators import destroy_operators, exchange_descent, repair_operators
from solvers.alns_search.plan import Infeasible, Plan
from solvers.alns_search.routing import EPS
from tcover.deadline import Deadline, DeadlineExpired

#: Share of the iterations that first move an anchor along its closed tour (anchored plans).
REBASE = 0.1


@dataclass
class Settings:
    iterations: int = 2000
    ruin: float = 0.2
    ruin_max: int = 12
    ruin_min: int = 6
    k: int = 8
    noise: float = 0.1
    accept: str = "annealing"
    start_worse: float = 0.01
    end_worse: float = 0.0001
    decay: float = 0.8
    restart: int = 0
    exchange_gap: int = 50


@dataclass
class SearchResult:
    iterations: int = 0
    stopped_by: str = "iterations"
    best: float = float("inf")
    trajectory: list = field(default_factory=list)
    trajectory_seconds: list = field(default_factory=list)
    operators: dict = field(default_factory=dict)
    accepted: int = 0
    exchanges: dict = field(default_factory=lambda: {"swaps": 0, "merges": 0})
    seconds: float = 0.0
    starts: list = field(default_factory=list)  # per start, by best_of_starts
    winner: int = 0  # the start whose plan is kept
    rejected_limits: int = 0  # search_missions: moves whose routes fit no split
    balanced: int = 0  # search_missions: makespan balance moves


def _acceptance(settings: Settings, reference: float):
    if settings.accept == "record":
        return RecordToRecord(reference, settings.iterations, settings.start_worse,
                              settings.end_worse)
    return SimulatedAnnealing(reference, settings.iterations, settings.start_worse,
                              settings.end_worse)


def _descend(plan: Plan, settings: Settings, clock: Deadline, out: SearchResult) -> None:
    """The set-exchange descent on ``plan``; undone if the deadline strikes inside."""
    snap = plan.snapshot()
    try:
        done = exchange_descent(plan, k=settings.k, deadline=clock)
    except DeadlineExpired:
        plan.restore(snap)
        return
    for key, value in done.items():
        out.exchanges[key] += value


def _operators(settings: Settings):
    """The destroy and repair operators, their roulette wheel and their outcome counts."""
    destroy = destroy_operators(settings.k)
    repair = repair_operators(settings.noise)
    wheel = RouletteWheel(len(destroy), len(repair), decay=settings.decay)
    stats = {"destroy": {op.name: [0, 0, 0, 0] for op in destroy},
             "repair": {op.name: [0, 0, 0, 0] for op in repair}}
    return destroy, repair, wheel, stats


def _operator_report(stats: dict, destroy, repair, wheel: RouletteWheel) -> dict:
    """Per operator its uses and outcomes, and the final weights (for the statistics)."""
    report = {
        kind: {name: {"used": sum(c), "best": c[BEST], "better": c[BETTER],
                      "accepted": c[ACCEPTED], "rejected": c[REJECTED]}
               for name, c in table.items()}
        for kind, table in stats.items()}
    report["weights"] = {
        "destroy": {op.name: round(float(w), 6) for op, w in zip(destroy, wheel.destroy,
                                                                 strict=True)},
        "repair": {op.name: round(float(w), 6) for op, w in zip(repair, wheel.repair,
                                                                strict=True)}}
    return report


def search(plan: Plan, settings: Settings, rng: np.random.Generator, clock: Deadline,
           started: float | None = None) -> SearchResult:
    """Improve ``plan`` (feasible: it sees every coverable target); on return it holds the
    best plan found."""
    started = time.perf_counter() if started is None else started
    out = SearchResult()
    destroy, repair, wheel, stats = _operators(settings)
    best_snap = plan.snapshot()
    best = current = plan.cost()
    accept = _acceptance(settings, current)
    out.trajectory.append([0, best])
    out.trajectory_seconds.append(time.perf_counter() - started)
    last_best, last_exchange = 0, -settings.exchange_gap
    for it in range(1, settings.iterations + 1):
        if clock.expired():
            out.stopped_by = "time_limit"
            break
        clock.note(f"alns: iteration {it} of {settings.iterations}, best {best:.1f} m")
        n_views = int((plan.tour < plan.model.n).sum())
        if n_views == 0:
            break
        q_max = min(n_views, settings.ruin_max,
                    max(settings.ruin_min, int(round(settings.ruin * n_views))))
        q = int(rng.integers(1, q_max + 1))
        d, r = wheel.select(rng)
        if plan.model.anchored and rng.random() < REBASE:
            plan.rebase(rng)  # free: the same closed tours
        snap = plan.snapshot()
        try:
            uncovered = destroy[d](plan, rng, q)
            banned = plan.removed if rng.random() < destroy[d].ban else None
            repair[r](plan, uncovered, rng, banned)
        except Infeasible:
            plan.restore(snap)
            wheel.update(d, r, REJECTED)
            out.iterations = it
            continue
        except DeadlineExpired:
            plan.restore(snap)
            out.stopped_by = "time_limit"
            break
        cost = plan.finish()
        if cost < best - EPS:
            outcome = BEST
        elif cost < current - EPS:
            outcome = BETTER
        elif accept(rng, best, current, cost, it):
            outcome = ACCEPTED
        else:
            outcome = REJECTED
        if outcome == REJECTED:
            plan.restore(snap)
        else:
            current = cost
            out.accepted += 1
        if outcome == BEST:
            if it - last_exchange >= settings.exchange_gap:
                last_exchange = it
                _descend(plan, settings, clock, out)
                current = cost = plan.cost()
            best, best_snap, last_best = cost, plan.snapshot(), it
            out.trajectory.append([it, best])
            out.trajectory_seconds.append(time.perf_counter() - started)
        wheel.update(d, r, outcome)
        stats["destroy"][destroy[d].name][outcome] += 1
        stats["repair"][repair[r].name][outcome] += 1
        if settings.restart and it - last_best >= settings.restart and current > best + EPS:
            plan.restore(best_snap)
            current = best
            last_best = it
        out.iterations = it
    plan.restore(best_snap)
    out.best = best
    out.seconds = time.perf_counter() - started
    out.operators = _operator_report(stats, destroy, repair, wheel)
    return out


# --------------------------------------------------------------------------------------------
# Independent starts


def start_rng(seed: int, start: int) -> np.random.Generator:
    """The random stream of start ``start``: start 0 draws from ``seed`` itself (one start is
    exactly the single search), start ``s > 0`` from ``SeedSequence([seed, s])``."""
    return np.random.default_rng(seed if start == 0 else [seed, start])


def best_of_starts(plan: Plan, starts: int, seed: int, clock: Deadline, run, better
                   ) -> SearchResult:
    """Up to ``starts`` searches ``run(plan, rng)`` (:func:`search` or
    :func:`search_missions` with their other arguments bound), each from ``plan`` as given and
    with :func:`start_rng`'s stream; on return ``plan`` holds the best one's plan
    (``better(a, b)``: result ``a``'s best beats ``b``'s; the earlier start on a tie).

    The clock caps them all together: a start that it stops ends the run.  The statistics are
    :func:`merge_starts`'s.
    """
    base = plan.snapshot()
    results: list[SearchResult] = []
    kept = None  # (index, snapshot) of the best start so far
    for s in range(starts):
        if s:
            if clock.expired():
                results[-1].stopped_by = "time_limit"
                break
            plan.restore(base)
        result = run(plan, start_rng(seed, s))
        results.append(result)
        if kept is None or better(result.best, results[kept[0]].best):
            kept = (s, plan.snapshot())
        if result.stopped_by == "time_limit":
            break
    plan.restore(kept[1])
    return merge_starts(results, kept[0], better)


def merge_starts(results: list[SearchResult], winner: int, better) -> SearchResult:
    """One :class:`SearchResult` for several starts: iterations, acceptances, exchanges and
    operator outcomes summed; the trajectory is the best so far over all of them, its
    iterations counted on from start to start; the operator weights are the winner's; and
    ``starts`` lists each start's iterations, best and why it stopped."""
    out = SearchResult(best=results[winner].best, seconds=results[-1].seconds)
    out.stopped_by = "time_limit" if any(r.stopped_by == "time_limit" for r in results) \
        else results[-1].stopped_by
    done = 0
    for result in results:
        for (it, value), seconds in zip(result.trajectory, result.trajectory_seconds,
                                        strict=True):
            if not out.trajectory or better(value, out.trajectory[-1][1]):
                out.trajectory.append([done + it, value])
                out.trajectory_seconds.append(seconds)
        done += result.iterations
        out.accepted += result.accepted
        for key, value in result.exchanges.items():
            out.exchanges[key] += value
    out.iterations = done
    out.operators = {kind: {name: {what: sum(r.operators[kind][name][what] for r in results)
                                   for what in counts}
                            for name, counts in table.items()}
                     for kind, table in results[winner].operators.items() if kind != "weights"}
    out.operators["weights"] = results[winner].operators["weights"]
    out.rejected_limits = sum(r.rejected_limits for r in results)
    out.balanced = sum(r.balanced for r in results)
    out.starts = [{"iterations": r.iterations, "best": r.best, "stopped_by": r.stopped_by}
                  for r in results]
    out.winner = winner
    return out


# --------------------------------------------------------------------------------------------
# Missions: sorties within the limits, the makespan (solvers.alns_search.missions)

#: Weight of the second part of a mission key in the acceptance's one number.
TIE = 1e-6


def _scalar(key: tuple[float, float]) -> float:
    return key[0] + TIE * key[1]


def search_missions(plan: Plan, missions, settings: Settings, rng: np.random.Generator,
                    clock: Deadline, best_key: tuple[float, float], exact,
                    started: float | None = None) -> SearchResult:
    """:func:`search` for a fleet that limits its sorties or asks for the makespan: the same
    destroy, repair and local search on the giant tour, but each result is judged by its
    split into sorties (:meth:`~solvers.alns_search.missions.Missions.evaluate`) — a plan with
    a route no split fits is rejected, acceptance and the best plan compare the missions'
    keys (``(makespan, length)`` or ``(length, makespan)``) — and a new best plan counts only
    once ``exact(plan)`` (the library's own sortie times) confirms it keeps the limits.

    ``plan`` fits (its key is ``best_key``, confirmed); on return it holds the best plan.
    """
    started = time.perf_counter() if started is None else started
    out = SearchResult()
    destroy, repair, wheel, stats = _operators(settings)
    best_snap = plan.snapshot()
    best = current = best_key
    accept = _acceptance(settings, _scalar(current))
    out.trajectory.append([0, list(best)])
    out.trajectory_seconds.append(time.perf_counter() - started)
    last_best, last_exchange = 0, -settings.exchange_gap

    def judged():
        got = missions.evaluate(plan.routes())
        return None if got is None else got[0]

    for it in range(1, settings.iterations + 1):
        if clock.expired():
            out.stopped_by = "time_limit"
            break
        clock.note(f"alns: iteration {it} of {settings.iterations}, best "
                   + ", ".join(f"{value:.1f}" for value in best))
        n_views = int((plan.tour < plan.model.n).sum())
        if n_views == 0:
            break
        q_max = min(n_views, settings.ruin_max,
                    max(settings.ruin_min, int(round(settings.ruin * n_views))))
        q = int(rng.integers(1, q_max + 1))
        d, r = wheel.select(rng)
        snap = plan.snapshot()  # before a rebase: the base decides the sorties
        if plan.model.anchored and rng.random() < REBASE:
            plan.rebase(rng)
        try:
            uncovered = destroy[d](plan, rng, q)
            banned = plan.removed if rng.random() < destroy[d].ban else None
            repair[r](plan, uncovered, rng, banned)
            mid = plan.snapshot()
            plan.finish()
            if missions.by_time:
                out.balanced += balance(plan, missions)
            cost = judged()
            if cost is None:  # the local search's order fits no split: the repair's may
                plan.restore(mid)
                plan.drop_redundant()
                cost = judged()
        except Infeasible:
            cost = None
        except DeadlineExpired:
            plan.restore(snap)
            out.stopped_by = "time_limit"
            break
        if cost is None:
            out.rejected_limits += 1
            outcome = REJECTED
        elif lex_less(cost, best):
            outcome = BEST
        elif lex_less(cost, current):
            outcome = BETTER
        elif accept(rng, _scalar(best), _scalar(current), _scalar(cost), it):
            outcome = ACCEPTED
        else:
            outcome = REJECTED
        if outcome == BEST:
            try:
                confirmed = exact(plan)
            except DeadlineExpired:
                plan.restore(snap)
                out.stopped_by = "time_limit"
                break
            if confirmed is None:  # a figure was not the library's: never returned
                outcome = REJECTED
            else:
                cost = confirmed
        if outcome == REJECTED:
            plan.restore(snap)
        else:
            current = cost
            out.accepted += 1
        if outcome == BEST:
            if it - last_exchange >= settings.exchange_gap:
                last_exchange = it
                here = plan.snapshot()
                _descend(plan, settings, clock, out)
                try:
                    after = judged()
                    after = exact(plan) if after is not None and lex_less(after, cost) \
                        else None
                except DeadlineExpired:
                    after = None
                if after is None:
                    plan.restore(here)
                else:
                    current = cost = after
            best, best_snap, last_best = cost, plan.snapshot(), it
            out.trajectory.append([it, list(best)])
            out.trajectory_seconds.append(time.perf_counter() - started)
        wheel.update(d, r, outcome)
        stats["destroy"][destroy[d].name][outcome] += 1
        stats["repair"][repair[r].name][outcome] += 1
        if settings.restart and it - last_best >= settings.restart and lex_less(best, current):
            plan.restore(best_snap)
            current = best
            last_best = it
        out.iterations = it
    plan.restore(best_snap)
    out.best = best
    out.seconds = time.perf_counter() - started
    out.operators = _operator_report(stats, destroy, repair, wheel)
    return out
