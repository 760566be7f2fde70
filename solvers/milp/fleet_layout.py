"""The fleet model's column layout (:class:`FleetModel`), its links by kind, and the row
builder its rows are gathered in (:class:`Rows`): what :mod:`solvers.milp.fleet_model` and
:mod:`solvers.milp.fleet_limits` share.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

from solvers.milp.fleet_data import FleetData
from solvers.milp.model import Model

#: Link kinds (``FleetModel.kind``).
LEG, SOURCE, SINK = 0, 1, 2


class Rows:
    """Rows gathered as sparse triplets and added to HiGHS at once."""

    def __init__(self):
        self.r, self.c, self.v, self.lo, self.hi = [], [], [], [], []
        self.count = 0

    def block(self, lo, hi, *terms) -> None:
        """``len(lo)`` rows; each term ``(cols, vals)`` gives one entry per row (arrays of
        that length; ``vals`` may be a scalar)."""
        lo = np.atleast_1d(np.asarray(lo, float))
        k = len(lo)
        hi = np.broadcast_to(np.asarray(hi, float), (k,))
        rows = np.arange(self.count, self.count + k)
        for cols, vals in terms:
            self.r.append(rows)
            self.c.append(np.broadcast_to(np.asarray(cols, np.int64), (k,)))
            self.v.append(np.broadcast_to(np.asarray(vals, float), (k,)))
        self.lo.append(np.broadcast_to(lo, (k,)))
        self.hi.append(hi)
        self.count += k

    def sums(self, lo, hi, groups, cols, vals) -> None:
        """One row per group id ``0..len(lo)-1``: the sum of ``vals × cols`` over the entries
        whose ``groups`` is that id."""
        lo = np.atleast_1d(np.asarray(lo, float))
        k = len(lo)
        self.r.append(np.asarray(groups, np.int64) + self.count)
        self.c.append(np.asarray(cols, np.int64))
        self.v.append(np.broadcast_to(np.asarray(vals, float), (len(groups),)))
        self.lo.append(lo)
        self.hi.append(np.broadcast_to(np.asarray(hi, float), (k,)))
        self.count += k

    def flush(self, h) -> None:
        """Add the rows gathered to the HiGHS model ``h``, and start afresh."""
        if not self.count:
            return
        mat = sparse.coo_matrix((np.concatenate(self.v), (np.concatenate(self.r),
                                                          np.concatenate(self.c))),
                                shape=(self.count, h.getNumCol())).tocsr()
        mat.sum_duplicates()
        mat.eliminate_zeros()
        h.addRows(self.count, np.concatenate(self.lo), np.concatenate(self.hi), mat.nnz,
                  mat.indptr[:-1].astype(np.int32), mat.indices.astype(np.int32),
                  mat.data.astype(float))
        self.__init__()


@dataclass
class FleetModel(Model):
    """The fleet model's columns beyond :class:`~solvers.milp.model.Model`'s.

    Links: ``kind`` :data:`LEG` a leg between viewpoints, :data:`SOURCE` from a source (a
    launch site; or the virtual source choosing a path's first viewpoint, or in ``cycles`` a
    base with a sortie beyond itself: gamma_i), :data:`SINK` into the sink (back to site
    ``src``, or an open path's end)."""

    fd: FleetData | None = None
    kind: np.ndarray | None = None
    src: np.ndarray | None = None
    loops: np.ndarray | None = None  # cycles: one-viewpoint sorties at a base
    based: np.ndarray | None = None  # cycles: beta_i, i is a UAV's base
    bounds: np.ndarray | None = None  # paths with sorties: r_i, a sortie ends at i
    index: np.ndarray | None = None  # paths with sorties: sigma_i, the sortie i is in
    flows: list = field(default_factory=list)  # per resource and link: its value's column
    legs: list = field(default_factory=list)  # per resource and link: the leg it adds
    resets: list = field(default_factory=list)  # per resource: rho_i (paths with sorties, cycles)
    hopeless: bool = False  # a viewpoint that must be visited cannot be, in any sortie
    labels: np.ndarray | None = None  # the launch site / base a viewpoint is flown from
    captures: np.ndarray | None = None  # cycles with sorties: per link, carries the base's photo
    seen: np.ndarray | None = None  # partial: s_p, coverage row p is seen
    objective: np.ndarray | None = None  # column costs (length)


@dataclass
class Links:
    """A fleet model's links by kind (positions in ``model.links``), and their ends."""

    head: np.ndarray  # per link: the node it leaves
    tail: np.ndarray  # per link: the node it enters
    vp: np.ndarray  # the legs between viewpoints
    first: np.ndarray  # the links out of a source
    last: np.ndarray  # the links into the sink

    @classmethod
    def of(cls, model: FleetModel) -> Links:
        """The links of ``model`` by kind."""
        return cls(model.links[:, 0], model.links[:, 1], np.flatnonzero(model.kind == LEG),
                   np.flatnonzero(model.kind == SOURCE), np.flatnonzero(model.kind == SINK))


def fix_zero(h, cols) -> None:
    """Fix the columns ``cols`` of the HiGHS model ``h`` to zero."""
    cols = np.asarray(cols, dtype=np.int32)
    if len(cols):
        h.changeColsBounds(len(cols), cols, np.zeros(len(cols)), np.zeros(len(cols)))
