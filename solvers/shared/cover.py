"""The covering data the exact models share, and the reductions that keep their optimum.

Not a plug-in: ``milp``'s covering-path model and the guard models of :mod:`solvers.shared.guards`
both start from :class:`CoverData`, built by :func:`reduce_views` from the views of the
candidates that may be visited.  A target is covered by one normal view, or (with cones) by two
partial views more than ``opposite_deg`` apart (:func:`admissible_pairs`), the rule of
:class:`~tcover.model.coverage.SeenTracker`.

Reductions (:func:`reduce_views`): viewpoints that see no target are dropped; a target ``q`` is
dropped when some target ``p`` without partial pairs has ``N(p) ⊆ N(q)``; a target with a single
normal viewer and no pair fixes that viewer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcover import deadline
from tcover.model.visibility import azimuth_gap, azimuths


@dataclass
class CoverData:
    """The reduced covering data: viewpoint ``k`` is candidate ``cand[k]``."""

    cand: np.ndarray
    comp: np.ndarray
    d: np.ndarray | None  # (n, n) flight distances, symmetric (None until they are added)
    normal: list[np.ndarray]  # per target: viewpoint indices seeing it normally
    pairs: list[list[tuple[int, int]]]  # per target: admissible partial pairs
    viewers: list[np.ndarray]  # per target: every viewpoint seeing it (for covering cuts)
    fixed: np.ndarray  # viewpoints that must be visited
    dropped_viewpoints: int = 0
    dropped_targets: int = 0

    @property
    def n(self) -> int:
        return len(self.cand)


def admissible_pairs(problem, p: int, partial: np.ndarray, opposite: float) -> list[tuple]:
    """The pairs of the partial viewers ``partial`` (candidate indices) of target ``p`` more
    than ``opposite`` degrees apart around it: each pair sees ``p`` together."""
    vis, cands = problem.visibility, problem.candidates
    if len(partial) < 2:
        return []
    az = azimuths(cands.xyz[partial], np.repeat(vis.target_xyz[p][None], len(partial), 0),
                  np.repeat(vis.tangent_u[p][None], len(partial), 0),
                  np.repeat(vis.tangent_v[p][None], len(partial), 0))
    gap = azimuth_gap(az[:, None], az[None, :])
    a, b = np.nonzero(np.triu(gap > opposite, 1))
    return [(int(partial[i]), int(partial[j])) for i, j in zip(a, b, strict=True)]


def reduce_views(problem, targets, normal, partial, keep) -> CoverData:
    """The covering data of ``targets`` with the reductions applied, without distances.

    ``normal`` and ``partial`` are ``(K, len(targets))`` bool, the views of the targets from
    each candidate; ``keep`` ``(K,)`` bool, the candidates that become viewpoints (those that
    see any).  The loops over targets check the current deadline
    (:class:`~tcover.deadline.DeadlineExpired`).
    """
    clock = deadline.current()
    vis, cands = problem.visibility, problem.candidates
    index = np.full(cands.count, -1)
    index[keep] = np.arange(keep.sum())
    opposite = vis.cones.opposite_deg if vis.cones is not None else 0.0
    rows_n, rows_p, rows_v = [], [], []
    for t, p in enumerate(targets):
        if t % 1024 == 0:
            clock.check()
        rows_n.append(index[np.flatnonzero(normal[:, t])])
        pairs = [(index[a], index[b]) for a, b in
                 admissible_pairs(problem, p, np.flatnonzero(partial[:, t]), opposite)]
        rows_p.append(pairs)
        rows_v.append(index[np.flatnonzero(normal[:, t] | partial[:, t])])
    n = int(keep.sum())
    # Dominance: q is covered whenever a pair-free p is, if N(p) ⊆ N(q).
    masks = np.zeros((len(targets), n), dtype=bool)
    for t, idx in enumerate(rows_n):
        masks[t, idx] = True
    alive = np.ones(len(targets), dtype=bool)
    order = np.argsort(masks.sum(axis=1), kind="stable")
    for step, t in enumerate(order):
        if step % 256 == 0:
            clock.check()
        if not alive[t] or rows_p[t] or not masks[t].any():
            continue
        contains = (masks[:, masks[t]].all(axis=1)) & alive
        contains[t] = False
        alive &= ~contains
    fixed = sorted({int(rows_n[t][0]) for t in np.flatnonzero(alive)
                    if len(rows_n[t]) == 1 and not rows_p[t]})
    return CoverData(cand=np.flatnonzero(keep), comp=cands.component[keep], d=None,
                     normal=[rows_n[t] for t in np.flatnonzero(alive)],
                     pairs=[rows_p[t] for t in np.flatnonzero(alive)],
                     viewers=[rows_v[t] for t in np.flatnonzero(alive)],
                     fixed=np.array(fixed, dtype=np.int64),
                     dropped_viewpoints=int(cands.count - n),
                     dropped_targets=int(len(targets) - alive.sum()))
