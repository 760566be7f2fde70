"""What the search reads of the problem: views, separators and distance rows.

The search works on *local* viewpoint indices ``0 .. K-1`` (the candidates of the active
components, :attr:`SearchModel.orig` maps them back) and *compact* target indices ``0 .. T-1``
(the coverable set ``S_c`` only).

Views are kept as compressed lists both ways (:class:`Views`): per viewpoint the targets it sees
normally and those it sees partially with the azimuth of the view on the target's tangent plane
(the same :func:`tcover.model.visibility.azimuths` the library's coverage uses), and per target its
normal and partial viewers.  The 120° rule is then decided per target from the azimuths of its
chosen partial viewers (:mod:`~solvers.alns_search.state`); pairs are never listed.

Distances come from the model's oracle only, as rows from the viewpoints the search has asked
for (:class:`DistanceRows`): a viewpoint gets its row when it enters a tour, so every pair of
tour members, and every (tour member, candidate) pair, is known without a matrix over all
candidates.  ``d(a, b)`` is read from the row of the lower index when both are known
(:func:`solvers.alns_search.kernels.dist`), so it is symmetric to the last bit.

The giant tour has one *separator* per UAV (:attr:`SearchModel.sep_out`): the cost of leaving
separator ``u`` for viewpoint ``k`` is ``0`` for a free take-off or the distance from UAV ``u``'s
start position; arriving at a separator (landing) costs ``0``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tcover.model.visibility import azimuths


@dataclass
class Views:
    """Who sees what, as compressed lists (``*_ptr`` are offsets, CSR style).

    ``cand_n_*``: per viewpoint its normal targets; ``cand_p_*``: its partial targets and their
    azimuths (degrees); ``tgt_n_*`` and ``tgt_p_*``: per target its viewers, likewise.
    """

    n_candidates: int
    n_targets: int
    cand_n_ptr: np.ndarray
    cand_n_tgt: np.ndarray
    cand_p_ptr: np.ndarray
    cand_p_tgt: np.ndarray
    cand_p_az: np.ndarray
    tgt_n_ptr: np.ndarray
    tgt_n_cand: np.ndarray
    tgt_p_ptr: np.ndarray
    tgt_p_cand: np.ndarray
    tgt_p_az: np.ndarray

    def arrays(self) -> tuple:
        """The arrays in the order the kernels take them."""
        return (self.cand_n_ptr, self.cand_n_tgt, self.cand_p_ptr, self.cand_p_tgt,
                self.cand_p_az, self.tgt_n_ptr, self.tgt_n_cand, self.tgt_p_ptr,
                self.tgt_p_cand, self.tgt_p_az)

    @property
    def has_partial(self) -> bool:
        return self.cand_p_tgt.size > 0

    def normal_of(self, k: int) -> np.ndarray:
        return self.cand_n_tgt[self.cand_n_ptr[k]:self.cand_n_ptr[k + 1]]

    def max_partial_viewers(self) -> int:
        return int(np.diff(self.tgt_p_ptr).max(initial=0))

    @classmethod
    def from_lists(cls, n_targets: int, normal: Sequence[np.ndarray],
                   partial: Sequence[tuple[np.ndarray, np.ndarray]] | None = None) -> Views:
        """Views from per-viewpoint lists: ``normal[k]`` target indices, ``partial[k]`` a pair
        (target indices, azimuths in degrees)."""
        k_count = len(normal)
        if partial is None:
            partial = [(np.zeros(0, np.int64), np.zeros(0))] * k_count
        n_lists = [np.asarray(a, dtype=np.int64) for a in normal]
        p_lists = [np.asarray(t, dtype=np.int64) for t, _ in partial]
        a_lists = [np.asarray(a, dtype=np.float64) for _, a in partial]
        cand_n_ptr = np.zeros(k_count + 1, dtype=np.int64)
        cand_n_ptr[1:] = np.cumsum([a.size for a in n_lists])
        cand_p_ptr = np.zeros(k_count + 1, dtype=np.int64)
        cand_p_ptr[1:] = np.cumsum([a.size for a in p_lists])

        def cat(parts, dtype):
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)

        cand_n_tgt = cat(n_lists, np.int64)
        cand_p_tgt = cat(p_lists, np.int64)
        cand_p_az = cat(a_lists, np.float64)
        tgt_n_ptr, tgt_n_cand, _ = _transpose(cand_n_ptr, cand_n_tgt, None, n_targets)
        tgt_p_ptr, tgt_p_cand, tgt_p_az = _transpose(cand_p_ptr, cand_p_tgt, cand_p_az, n_targets)
        return cls(k_count, n_targets, cand_n_ptr, cand_n_tgt, cand_p_ptr, cand_p_tgt,
                   cand_p_az, tgt_n_ptr, tgt_n_cand, tgt_p_ptr, tgt_p_cand, tgt_p_az)


def _transpose(ptr: np.ndarray, tgt: np.ndarray, az: np.ndarray | None, n_targets: int):
    """Per-target lists (viewers ascending) from per-viewpoint lists."""
    owner = np.repeat(np.arange(ptr.size - 1, dtype=np.int64), np.diff(ptr))
    order = np.lexsort((owner, tgt))
    out_ptr = np.zeros(n_targets + 1, dtype=np.int64)
    out_ptr[1:] = np.cumsum(np.bincount(tgt, minlength=n_targets))
    out_az = np.zeros(0) if az is None else az[order].astype(np.float64)
    return out_ptr, owner[order], out_az


class DistanceRows:
    """Distance rows from the viewpoints the search asked for, to every viewpoint.

    The separators' edge costs are the first rows of the same array (``R[u]`` out of
    separator ``u``, ``R[m + u]`` into it): the distance kernel then reads two arrays only,
    which numba compiles to a few instructions.

    Parameters
    ----------
    n
        Number of viewpoints ``K``.
    provider
        ``provider(ks)`` → ``(len(ks), K)`` distances in metres from each local viewpoint of
        ``ks`` (``inf`` across components).  For a problem, the oracle's site rows; it may raise
        :class:`~tcover.deadline.DeadlineExpired`.
    """

    def __init__(self, n: int, provider: Callable[[list[int]], np.ndarray],
                 sep_out: np.ndarray, sep_in: np.ndarray):
        self.n = int(n)
        self.m = int(sep_out.shape[0])
        self.provider = provider
        self.slot = np.full(self.n, -1, dtype=np.int64)
        # rows 0..m-1: out of the separators, m..2m-1: into them, then one per viewpoint
        self.R = np.zeros((2 * self.m + min(max(8, self.n), 64), self.n))
        self.R[:self.m] = sep_out
        self.R[self.m:2 * self.m] = sep_in
        self.count = 2 * self.m

    def has(self, k: int) -> bool:
        return self.slot[int(k)] >= 0

    def ensure(self, ks) -> None:
        """Make sure the rows of these viewpoints are known (one batch for the missing)."""
        missing = [int(k) for k in dict.fromkeys(int(k) for k in ks) if self.slot[int(k)] < 0]
        if not missing:
            return
        rows = np.asarray(self.provider(missing), dtype=np.float64).reshape(len(missing), self.n)
        if self.count + len(missing) > self.R.shape[0]:
            grown = np.zeros((max(2 * self.R.shape[0], self.count + len(missing)), self.n))
            grown[:self.count] = self.R[:self.count]
            self.R = grown
        for k, row in zip(missing, rows, strict=True):
            self.R[self.count] = row
            self.slot[k] = self.count
            self.count += 1

    def row(self, k: int) -> np.ndarray:
        """The row of viewpoint ``k`` (computed if needed)."""
        self.ensure([k])
        return self.R[self.slot[int(k)]]


@dataclass
class SearchModel:
    """Everything the search needs to know about one problem.

    Attributes
    ----------
    n
        Viewpoints ``K`` (local indices).
    m
        Paths (UAVs), one separator each; separator ``u`` is tour node ``K + u``.
    views
        :class:`Views` over the coverable targets.
    rows
        :class:`DistanceRows`.
    sep_out, sep_in
        ``(m, K)`` (properties, rows of ``rows.R``): cost of the edge separator ``u`` →
        viewpoint (take-off, or from the start position) and viewpoint → separator ``u``
        (landing).
    partial_weight, opposite_deg
        The cone model's worth of a partial view and the opposite angle.
    orig
        ``(K,)`` the problem's candidate index of each local viewpoint.
    component
        ``(K,)`` flight-graph component of each viewpoint.
    returns
        Paths are closed (a fleet's ``return``): the edge into separator ``u + 1`` is the
        return of path ``u`` to its base, so the separators keep their order.
    anchored
        With ``returns`` and no launch sites: each UAV's base is a viewpoint of its own, its
        *anchor* (:class:`~solvers.alns_search.plan.Plan` keeps them), not in the tour.
    """

    n: int
    m: int
    views: Views
    rows: DistanceRows
    partial_weight: float = 0.5
    opposite_deg: float = 120.0
    orig: np.ndarray | None = None
    component: np.ndarray | None = None
    returns: bool = False
    anchored: bool = False
    #: the plan whose anchors' rows are the separator rows now (anchored models)
    installed: object | None = None

    @property
    def sep_out(self) -> np.ndarray:
        return self.rows.R[:self.m]

    @property
    def sep_in(self) -> np.ndarray:
        return self.rows.R[self.m:2 * self.m]

    @property
    def asymmetric(self) -> bool:
        """Whether some separator edge costs differ by direction (start positions)."""
        return bool(np.any(self.sep_out != 0) or np.any(self.sep_in != 0))

    def set_bases(self, bases: np.ndarray) -> None:
        """Closed paths from these bases: ``bases[u]`` the ``(K,)`` distances from UAV ``u``'s
        base (``inf`` everywhere: UAV ``u`` does not fly)."""
        self.rows.R[:self.m] = bases
        self.rows.R[self.m:2 * self.m] = np.roll(bases, 1, axis=0)  # into u + 1: back to u

    def dist_arrays(self) -> tuple:
        """``(K, m, slot, R)`` for the routing kernels (rebuild after rows grow)."""
        return (self.n, self.m, self.rows.slot, self.rows.R)

    def local(self, candidates: Sequence[int]) -> list[int]:
        """Local indices of problem candidates (all must be in the search)."""
        where = {int(c): k for k, c in enumerate(self.orig)}
        return [where[int(c)] for c in candidates]

    @classmethod
    def from_matrix(cls, d: np.ndarray, normal: Sequence[np.ndarray], n_targets: int, m: int = 1,
                    partial: Sequence[tuple[np.ndarray, np.ndarray]] | None = None,
                    sep_out: np.ndarray | None = None, partial_weight: float = 0.5,
                    opposite_deg: float = 120.0) -> SearchModel:
        """A hand-made model: a distance matrix and view lists (for tests and examples)."""
        d = np.asarray(d, dtype=np.float64)
        k = d.shape[0]
        views = Views.from_lists(n_targets, normal, partial)
        out = np.zeros((m, k)) if sep_out is None else np.asarray(sep_out, dtype=np.float64)
        rows = DistanceRows(k, lambda ks: d[np.asarray(ks, dtype=np.int64)], out,
                            np.zeros((m, k)))
        return cls(k, m, views, rows, partial_weight, opposite_deg, np.arange(k),
                   np.zeros(k, dtype=np.int64))

    @classmethod
    def from_problem(cls, problem, uavs: int, keep: np.ndarray | None = None) -> SearchModel:
        """The model of a built problem for ``uavs`` UAVs (start rows are computed here, so
        this may raise :class:`~tcover.deadline.DeadlineExpired`).  ``keep`` (bool per target
        of the problem) narrows the targets to cover to those of ``S_c`` it marks (a plan the
        fleet's limits keep from seeing all of ``S_c`` is improved on what it sees)."""
        coverage = problem.coverage_for(uavs)
        cands, vis = problem.candidates, problem.visibility
        orig = np.flatnonzero(np.isin(cands.component, coverage.active_components))
        target_of = np.full(vis.n_targets, -1, dtype=np.int64)
        wanted = np.flatnonzero(coverage.coverable if keep is None
                                else coverage.coverable & np.asarray(keep, dtype=bool))
        target_of[wanted] = np.arange(wanted.size)
        n_total = vis.n_targets
        normal, partial = [], []
        for c in orig:
            seen = np.flatnonzero(np.unpackbits(vis.normal_bits[c], count=n_total,
                                                bitorder="little"))
            seen = target_of[seen]
            normal.append(seen[seen >= 0])
            if vis.partial_bits is not None:
                part = np.flatnonzero(np.unpackbits(vis.partial_bits[c], count=n_total,
                                                    bitorder="little"))
                part = part[target_of[part] >= 0]
                az = azimuths(cands.xyz[c], vis.target_xyz[part], vis.tangent_u[part],
                              vis.tangent_v[part]) if part.size else np.zeros(0)
                partial.append((target_of[part], az))
        views = Views.from_lists(int(wanted.size), normal, partial or None)
        nodes = cands.graph_node[orig]
        oracle = problem.distances

        def provider(ks):
            return oracle.site_rows(nodes[np.asarray(ks, dtype=np.int64)])[:, orig]

        k = int(orig.size)
        sep_out = np.zeros((uavs, k))
        if problem.start_nodes is not None:
            sep_out = np.array(oracle.site_rows(problem.start_nodes)[:, orig], dtype=np.float64)
        cones = problem.instance.sensor.cones
        returns = problem.rules.return_to_launch
        model = cls(k, uavs, views, DistanceRows(k, provider, sep_out, np.zeros((uavs, k))),
                    float(cones.partial_weight) if cones is not None else 1.0,
                    float(cones.opposite_deg) if cones is not None else 120.0, orig,
                    cands.component[orig].astype(np.int64), returns=returns,
                    anchored=returns and problem.start_nodes is None)
        if returns and problem.start_nodes is not None:
            model.set_bases(sep_out)  # back to the launch site (lengths are symmetric)
        return model
