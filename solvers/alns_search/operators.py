"""Destroy and repair operators, and the set-exchange descent.

An operator is a small object with a ``name`` and a call taking the plan and the random
generator (always passed in, never global, as the ``alns`` library does), so the search can
weigh them adaptively (:mod:`~solvers.alns_search.accept`).

Destroy operators (:class:`Destroy`) take ``q`` viewpoints out of the tour and return what they
uncovered; with probability ``ban`` (always for ``swap`` and ``merge``, half the time for the
others) the repair may not simply put them back:

* ``random``: any ``q``;
* ``related``: a random viewpoint and the ``q - 1`` tour viewpoints nearest to it (hidden
  distance, from its row);
* ``worst``: the viewpoints whose detour costs most (randomised rank, ``rank = n * u**3``);
* ``segment``: ``q`` consecutive viewpoints of one path;
* ``overlap``: a random viewpoint and those sharing most targets with it;
* ``swap``: one viewpoint (``q = 1``), for a 1-for-1 exchange;
* ``merge``: a viewpoint and one of its ``k`` nearest in the tour, for a 2-for-1 exchange.

Repair operators (:class:`Repair`) cover the uncovered targets again by cheapest insertion,
choosing candidates by ``gain**power / added distance`` (:meth:`Plan.recreate`): ``ratio``
(power 1), ``gain`` (power 2: large views first), ``cheap`` (power 0.5: short detours first),
``single`` (a candidate that covers everything left, if any, cheapest first: the second half
of a swap or a merge), ``blink`` (the ratio, passing over each best candidate with
probability 0.1) and ``target`` (one random uncovered target at a time, by the best ratio of
its viewers).  All but ``single`` multiply the scores by ``1 ± noise``.

:func:`exchange_descent` is the deterministic set exchange: for each viewpoint the best
1-for-1 swap and, with each of its ``k`` nearest tour neighbours, the best 2-for-1 merge —
one candidate outside the plan that covers what they alone covered — applied while it
shortens the plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from solvers.alns_search import kernels as kn
from solvers.alns_search.plan import FREE_COST, Infeasible, Plan
from solvers.alns_search.routing import EPS


class Destroy(Protocol):
    name: str
    #: Probability that the repair may not put back what this removed.
    ban: float

    def __call__(self, plan: Plan, rng: np.random.Generator, q: int) -> np.ndarray:
        """Remove about ``q`` viewpoints; return the targets they leave uncovered."""


class Repair(Protocol):
    name: str

    def __call__(self, plan: Plan, uncovered: np.ndarray, rng: np.random.Generator,
                 banned: np.ndarray | None = None) -> None:
        """Cover ``uncovered`` again, if possible without the ``banned`` viewpoints (raise
        :class:`Infeasible` if impossible)."""


def _tour_viewpoints(plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """Positions and nodes of the tour's viewpoints."""
    where = np.flatnonzero(plan.tour < plan.model.n)
    return where, plan.tour[where]


@dataclass
class Removal:
    """A destroy operator: one of the kinds of :mod:`~solvers.alns_search.kernels`."""

    name: str
    kind: int
    k: int = 8
    ban: float = 0.5

    def __call__(self, plan, rng, q):
        return plan.destroy(self.kind, q, rng, self.k)


def _nearest_in_tour(plan: Plan, seed: int, nodes: np.ndarray) -> np.ndarray:
    """``nodes`` ordered by hidden distance from ``seed`` (ties: tour order)."""
    row = plan.model.rows.row(seed)
    return nodes[np.argsort(row[nodes], kind="stable")]


@dataclass
class GreedyRepair:
    name: str = "ratio"
    power: float = 1.0
    noise: float = 0.1
    single: bool = False
    by_target: bool = False
    blink: float = 0.0

    def __call__(self, plan, uncovered, rng, banned=None):
        plan.recreate(uncovered, rng, power=self.power, noise=self.noise, single=self.single,
                      by_target=self.by_target, blink=self.blink, banned=banned)


def destroy_operators(k: int = 8) -> list[Destroy]:
    return [Removal("random", kn.RANDOM), Removal("related", kn.RELATED),
            Removal("worst", kn.WORST), Removal("segment", kn.SEGMENT),
            Removal("overlap", kn.OVERLAP), Removal("swap", kn.SWAP, ban=1.0),
            Removal("merge", kn.MERGE, k, ban=1.0)]


def repair_operators(noise: float = 0.1, blink: float = 0.1) -> list[Repair]:
    return [GreedyRepair("ratio", 1.0, noise), GreedyRepair("gain", 2.0, noise),
            GreedyRepair("cheap", 0.5, noise), GreedyRepair("single", 1.0, noise, single=True),
            GreedyRepair("blink", 1.0, noise, blink=blink),
            GreedyRepair("target", 1.0, noise, by_target=True)]


# ------------------------------------------------------------------------------------------
# Set exchanges


def try_exchange(plan: Plan, out: list[int]) -> bool:
    """Replace the viewpoints ``out`` by the one candidate that covers what they alone cover,
    if that shortens the plan (or drop them if they were redundant); ``False`` leaves the
    plan as it was."""
    cov = plan.cov
    out = np.asarray(out, dtype=np.int64)
    delta, c, position = kn.exchange_delta(plan.tour, out, cov.V, cov.S, plan.D, cov.opp,
                                              cov.gc, cov.gp, cov.kmark, plan._touched,
                                              cov.tmark)
    if not delta < -EPS:
        return False
    plan.remove(out)
    if c >= 0:
        plan.insert(int(c), int(position))
    return True


def exchange_descent(plan: Plan, k: int = 8, rounds: int = 3, deadline=None) -> dict:
    """Apply improving 1-for-1 swaps and 2-for-1 merges (module docstring), each followed by
    the local search, until a round finds none (at most ``rounds`` rounds).  Returns counts
    ``{"swaps": ..., "merges": ...}``."""
    done = {"swaps": 0, "merges": 0}
    for _ in range(rounds):
        changed = False
        for v in plan.viewpoints().tolist():
            if deadline is not None and deadline.expired():
                return done
            if not plan.cov.chosen[v]:
                continue
            if try_exchange(plan, [v]):
                done["swaps"] += 1
                changed = True
                plan.drop_redundant()
                plan.improve()
                continue
            _, nodes = _tour_viewpoints(plan)
            near = _nearest_in_tour(plan, v, nodes[nodes != v])[:k]
            for w in near.tolist():
                if try_exchange(plan, [v, w]):
                    done["merges"] += 1
                    changed = True
                    plan.drop_redundant()
                    plan.improve()
                    break
        if not changed:
            break
    return done


__all__ = ["Destroy", "Repair", "destroy_operators", "repair_operators", "exchange_descent",
           "try_exchange", "Infeasible", "FREE_COST"]
