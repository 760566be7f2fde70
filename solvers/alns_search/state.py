"""The coverage state of a set of chosen viewpoints, kept incrementally.

Per target ``t`` (compact indices of ``S_c``):

* ``cnt_n[t]`` chosen viewpoints that see it normally, and ``sum_n[t]`` the sum of their
  indices — when ``cnt_n[t] == 1`` that sum *is* the one viewer;
* the ``cp_n[t]`` chosen viewpoints that see it partially, with their azimuths and for each
  the number of the others that are opposite to it (more than ``opposite_deg`` apart, the 120°
  rule), and ``pairs[t]``, the number of opposite pairs.

``t`` is covered iff ``cnt_n[t] > 0 or pairs[t] > 0``.  A chosen viewpoint is *critical* for
``t`` when removing it uncovers ``t``: the only normal viewer of a target no opposite pair
sees, or, for a target only pairs see, a partial viewer that is in every pair (at most two
are).  ``unique[v]`` counts the targets ``v`` is critical for, so ``v`` is redundant iff
``unique[v] == 0``, and what removing it uncovers is its targets ``v`` is critical for.  Adding
or removing ``v`` touches only ``v``'s targets, each in time linear in its chosen partial
viewers (usually a handful); pairs are never materialised.

Everything here is a function of the chosen *set* (not of the order of the changes), which
:func:`recount` checks from scratch in the tests.  The arrays are ``TS[t] = (cnt_n, sum_n,
pairs, cp_n)``, ``CP[t, j] = (viewer, opposite partners)`` and ``CPA[t, j]`` (azimuth); the
kernels are in :mod:`~solvers.alns_search.kernels`.
"""

from __future__ import annotations

import numpy as np

from solvers.alns_search import kernels as kn
from solvers.alns_search.kernels import CNT, PAIRS
from solvers.alns_search.model import Views


class CoverageState:
    """The incremental coverage counts of a chosen set (module docstring).

    Parameters
    ----------
    views
        The model's :class:`~solvers.alns_search.model.Views`.
    opposite_deg
        The cone model's opposite angle.
    """

    def __init__(self, views: Views, opposite_deg: float = 120.0):
        self.views = views
        self.V = views.arrays()
        self.opp = float(opposite_deg)
        k, t = views.n_candidates, views.n_targets
        cap = max(1, min(views.max_partial_viewers(), 16))
        self.chosen = np.zeros(k, dtype=np.bool_)
        self.TS = np.zeros((t, 4), dtype=np.int64)
        self.CP = np.zeros((t, cap, 2), dtype=np.int64)
        self.CPA = np.zeros((t, cap), dtype=np.float64)
        self.unique = np.zeros(k, dtype=np.int64)
        self.counters = np.array([t], dtype=np.int64)  # uncovered targets
        self._pack()
        self.gc = np.zeros(k, dtype=np.int64)
        self.gp = np.zeros(k, dtype=np.int64)
        self.kmark = np.zeros(k, dtype=np.bool_)
        self.tmark = np.zeros(t, dtype=np.bool_)

    def _pack(self):
        self.S = (self.chosen, self.TS, self.CP, self.CPA, self.unique, self.counters)

    @property
    def cnt_n(self) -> np.ndarray:
        return self.TS[:, CNT]

    @property
    def pairs(self) -> np.ndarray:
        return self.TS[:, PAIRS]

    def _grow(self):
        t, cap = self.CPA.shape
        new = min(2 * cap, max(self.views.max_partial_viewers(), 1))
        CP = np.zeros((t, new, 2), dtype=np.int64)
        CP[:, :cap] = self.CP
        CPA = np.zeros((t, new))
        CPA[:, :cap] = self.CPA
        self.CP, self.CPA = CP, CPA
        self._pack()

    @property
    def uncovered(self) -> int:
        return int(self.counters[0])

    def add(self, v: int) -> None:
        while not kn.add_viewpoint(int(v), self.V, self.S, self.opp):
            self._grow()

    def remove(self, v: int) -> None:
        kn.remove_viewpoint(int(v), self.V, self.S, self.opp)

    def uncovered_of(self, nodes) -> np.ndarray:
        return kn.uncovered_of(np.asarray(nodes, dtype=np.int64), self.V, self.S, self.tmark)

    def still_uncovered(self, targets: np.ndarray) -> np.ndarray:
        return kn.still_uncovered(targets, self.S)

    def gains(self, targets: np.ndarray):
        return kn.gains(targets, self.V, self.S, self.opp, self.gc, self.gp, self.kmark)

    def covered_mask(self) -> np.ndarray:
        return (self.cnt_n > 0) | (self.pairs > 0)


def recount(views: Views, chosen: np.ndarray, opposite_deg: float = 120.0) -> dict:
    """The counts of a chosen set from scratch, by brute force (for tests): ``covered`` per
    target and ``unique`` per viewpoint (the targets removing it alone would uncover)."""

    def covered_by(mask):
        cov = np.zeros(views.n_targets, dtype=bool)
        part: dict[int, list[float]] = {}
        for k in np.flatnonzero(mask):
            cov[views.normal_of(k)] = True
            lo, hi = views.cand_p_ptr[k], views.cand_p_ptr[k + 1]
            for t, a in zip(views.cand_p_tgt[lo:hi], views.cand_p_az[lo:hi], strict=True):
                part.setdefault(int(t), []).append(float(a))
        for t, azs in part.items():
            for i in range(len(azs)):
                for j in range(i):
                    d = abs(azs[i] - azs[j]) % 360.0
                    if min(d, 360.0 - d) > opposite_deg:
                        cov[t] = True
        return cov

    chosen = np.asarray(chosen, dtype=bool)
    cov = covered_by(chosen)
    unique = np.zeros(views.n_candidates, dtype=np.int64)
    for k in np.flatnonzero(chosen):
        without = chosen.copy()
        without[k] = False
        unique[k] = int((cov & ~covered_by(without)).sum())
    return {"covered": cov, "unique": unique}
