"""The fleet model: sorties from launch sites, returns and limits, as a HiGHS MILP.

Beyond the paper (``docs/design.md`` §14): a ``fleet`` with launch sites, returns or limits; the
makespan objective is not modelled, and the capabilities refuse it.  Three cases
(:class:`~solvers.milp.fleet_data.FleetData`): *tours* (launch sites and return: closed tours
from each site, the sorties of the UAVs taking off there pooled), *cycles* (return without
launch sites: each UAV's base is one of its viewpoints, its sorties closed tours through it) and
*paths* (open sorties: each UAV flies one path from its launch site or first viewpoint, cut into
sorties where it lands and swaps its battery).  Links between viewpoints of one component, from
and back to the sites, sortie counts per UAV at most ``sorties``; every limit is a
:class:`~solvers.milp.fleet_data.Resource` accumulated by arrival variables with big-M links
(MTZ-style ranks when there is no limit, only to exclude subtours), against the fleet's limit
less a small slack (:data:`~solvers.milp.fleet_data.LIMIT_SLACK_REL`,
:data:`~solvers.milp.fleet_data.LIMIT_SLACK_ABS`).  When the limits keep every plan from seeing
all of ``S_c`` a *partial* model maximises the targets seen, then minimises the objective.

The model extends the covering-path model's column layout
(:class:`~solvers.milp.fleet_layout.FleetModel` is a :class:`~solvers.milp.model.Model`), so the
cut separation of :mod:`solvers.milp.cuts` runs on it unchanged (directed, with the ``cycles``
case's one-viewpoint sorties).  Here: the links, coverage, degrees and sortie counts (the
routing skeleton), the sorties of an open path, the base's photo, and the labels that bring a
sortie back to where it took off; the limits are :mod:`solvers.milp.fleet_limits`'s.
"""

from __future__ import annotations

import numpy as np

from solvers.milp.fleet_data import FleetData
from solvers.milp.fleet_layout import LEG, SINK, SOURCE, FleetModel, Links, Rows, fix_zero
from solvers.milp.fleet_limits import resource_rows
from solvers.milp.model import Model, add_cols, lp_matrix
from solvers.shared.cover import CoverData
from solvers.shared.highs import highspy_module, quiet_highs


def build_fleet_model(fd: FleetData, partial: bool = False,
                      skeleton: bool = False) -> FleetModel:
    """The HiGHS model of the fleet's sorties (module docstring).

    ``partial``: coverage may fall short (columns ``seen``).  ``skeleton``: only the routing
    (visits, links, degrees, sortie counts, coverage) — its LP is quick to re-solve, and its
    columns are the full model's first ones, so cuts found on it carry over."""
    data, case, K = fd.cover, fd.case, fd.sorties
    n = data.n
    h = quiet_highs()
    lower = np.zeros(n)
    if not partial:
        lower[data.fixed] = 1.0
    y = add_cols(h, np.zeros(n), lower, np.ones(n), integer=True)
    links, cost, kind, src = _fleet_links(fd)
    link_cols = add_cols(h, cost, np.zeros(len(cost)), np.ones(len(cost)), integer=True)
    model = FleetModel(h, n, y, links, link_cols, None, True,
                       starts=len(fd.bases) if fd.launch else 1, fd=fd, kind=kind, src=src)
    if case == "cycles":
        model.loops = add_cols(h, np.zeros(n), np.zeros(n), np.ones(n), integer=True)
        model.based = add_cols(h, np.zeros(n), np.zeros(n), np.ones(n), integer=True)
    _fleet_coverage(model, data, fd.weights if partial else None)
    rows = Rows()
    lk = Links.of(model)
    if case == "cycles":
        _base_degree_rows(model, rows, lk)
    else:
        _sortie_degree_rows(model, rows, lk)
    if skeleton:
        return _finish(model, rows)
    chunked = case == "paths" and K > 1
    if chunked:
        _battery_swap_rows(model, rows, lk)
    time_res = [res for res in fd.resources if res.name == "time"]
    carry = bool(case == "cycles" and K > 1 and time_res and (time_res[0].stop > 0).any())
    if carry:
        _capture_rows(model, rows, lk)
    for res in fd.resources:
        resource_rows(model, rows, lk, res, chunked, carry, partial)
    if case == "tours":
        _site_label_rows(model, rows, lk)
    if case == "cycles" and fd.uavs > 1:
        _base_label_rows(model, rows, lk)
    return _finish(model, rows)


def _finish(model: FleetModel, rows: Rows) -> FleetModel:
    """Add the rows gathered; note the objective and where the cut rows will begin."""
    rows.flush(model.h)
    model.objective = np.array(model.h.getLp().col_cost_)
    model.base_rows = model.h.getNumRow()
    return model


def _fleet_links(fd: FleetData):
    """The links of the fleet model: per link its ends, cost (metres), kind and source.

    Nodes ``n .. n + sources - 1`` are the sources (the launch sites, or one virtual source
    choosing a sortie's first viewpoint), ``n + sources`` the sink."""
    data, case = fd.cover, fd.case
    n = data.n
    same = data.comp[:, None] == data.comp[None, :]
    vi, vj = np.nonzero(same & ~np.eye(n, dtype=bool))
    sink = n + (len(fd.bases) if fd.launch else 1)
    links, costs, kinds, srcs = [np.column_stack([vi, vj])], [data.d[vi, vj]], \
        [np.full(len(vi), LEG)], [np.full(len(vi), -1)]
    if fd.launch:
        for b in range(len(fd.bases)):
            mine = np.flatnonzero(data.comp == fd.base_comp[b])
            links.append(np.column_stack([np.full(len(mine), n + b), mine]))
            costs.append(fd.start_len[b, mine])
            kinds.append(np.full(len(mine), SOURCE))
            srcs.append(np.full(len(mine), b))
            if case == "tours":
                links.append(np.column_stack([mine, np.full(len(mine), sink)]))
                costs.append(fd.start_len[b, mine])
                kinds.append(np.full(len(mine), SINK))
                srcs.append(np.full(len(mine), b))
    else:
        links.append(np.column_stack([np.full(n, n), np.arange(n)]))
        costs.append(np.zeros(n))
        kinds.append(np.full(n, SOURCE))
        srcs.append(np.zeros(n, int))
    if case == "paths":
        links.append(np.column_stack([np.arange(n), np.full(n, sink)]))
        costs.append(np.zeros(n))
        kinds.append(np.full(n, SINK))
        srcs.append(np.full(n, -1))
    return (np.concatenate(links).astype(np.int64), np.concatenate(costs),
            np.concatenate(kinds), np.concatenate(srcs))


def _fleet_coverage(model: FleetModel, data: CoverData, weights) -> None:
    """Coverage rows (pair variables shared); with ``weights`` each row may go unseen, its
    ``s_p`` column saying whether it is seen."""
    inf = highspy_module().kHighsInf
    h, y = model.h, model.y
    pair_col: dict = {}
    rows = Rows()
    if weights is not None:
        model.seen = add_cols(h, np.zeros(len(data.normal)), np.zeros(len(data.normal)),
                              np.ones(len(data.normal)), integer=False)
    for p, (normal, pairs) in enumerate(zip(data.normal, data.pairs, strict=True)):
        cols = [int(y[k]) for k in normal]
        for a, b in pairs:
            if (a, b) not in pair_col:
                w = int(add_cols(h, [0.0], [0.0], [1.0], integer=False)[0])
                rows.block([-inf], 0.0, (w, 1.0), (y[a], -1.0))
                rows.block([-inf], 0.0, (w, 1.0), (y[b], -1.0))
                pair_col[(a, b)] = w
                model.pairs.append((w, a, b))
            cols.append(pair_col[(a, b)])
        if weights is None:
            rows.sums([1.0], [inf], np.zeros(len(cols), int), cols, 1.0)
        else:
            rows.sums([0.0], [inf], np.zeros(len(cols) + 1, int), cols + [model.seen[p]],
                      [1.0] * len(cols) + [-1.0])
    rows.flush(h)


# --------------------------------------------------------------------------------------------
# Routing: degrees, sortie counts, the sorties of an open path, the base's photo.
def _base_degree_rows(model: FleetModel, rows: Rows, lk: Links) -> None:
    """``cycles``: in(i) = out(i) over legs between viewpoints; a visited viewpoint that is no
    base has out(i) = 1, a base gamma_i <= out(i) <= K gamma_i; gamma_i, loop_i <= beta_i <=
    gamma_i + loop_i; beta_i <= y_i; at most one base per UAV."""
    inf = highspy_module().kHighsInf
    n, K, y, link_cols = model.n, model.fd.sorties, model.y, model.link_cols
    head, tail, vp, first = lk.head, lk.tail, lk.vp, lk.first
    ids = np.arange(n)
    gamma = np.full(n, -1)
    gamma[tail[first]] = link_cols[first]
    beta, loops = model.based, model.loops
    rows.sums(np.zeros(n), np.zeros(n), np.concatenate([tail[vp], head[vp]]),
              np.concatenate([link_cols[vp], link_cols[vp]]),
              np.concatenate([np.ones(len(vp)), -np.ones(len(vp))]))
    for lo, hi, k in ((0.0, inf, 1.0), (-inf, 0.0, float(K))):
        rows.sums(np.full(n, lo), np.full(n, hi),
                  np.concatenate([head[vp], ids, ids, ids]),
                  np.concatenate([link_cols[vp], y, beta, gamma]),
                  np.concatenate([np.ones(len(vp)), -np.ones(n), np.ones(n),
                                  np.full(n, -k)]))
    rows.block(np.full(n, -inf), 0.0, (gamma, 1.0), (beta, -1.0))
    rows.block(np.full(n, -inf), 0.0, (loops, 1.0), (beta, -1.0))
    rows.block(np.full(n, -inf), 0.0, (beta, 1.0), (gamma, -1.0), (loops, -1.0))
    rows.block(np.full(n, -inf), 0.0, (beta, 1.0), (y, -1.0))
    if K == 1:  # a base flies its one sortie: alone, or with more
        rows.block(np.zeros(n), 0.0, (beta, 1.0), (gamma, -1.0), (loops, -1.0))
    rows.sums([-inf], [model.fd.uavs], np.zeros(n, int), beta, 1.0)


def _sortie_degree_rows(model: FleetModel, rows: Rows, lk: Links) -> None:
    """``tours`` and ``paths``: in(i) = out(i) = y_i; sorties per launch site at most its
    UAVs' (times ``K`` for pooled tours), every tour back to its own site; at most one path
    per UAV without launch sites."""
    inf = highspy_module().kHighsInf
    fd, n, y, link_cols, links = model.fd, model.n, model.y, model.link_cols, model.links
    K, src, first, last = fd.sorties, model.src, lk.first, lk.last
    ids = np.arange(n)
    for side, mask in ((1, lk.tail < n), (0, lk.head < n)):  # in(i) = y_i, out(i) = y_i
        e = np.flatnonzero(mask)
        ends = links[e, side]
        rows.sums(np.zeros(n), np.zeros(n), np.concatenate([ends, ids]),
                  np.concatenate([link_cols[e], y]),
                  np.concatenate([np.ones(len(e)), -np.ones(n)]))
    if not fd.launch:
        rows.sums([-inf], [fd.uavs], np.zeros(len(first), int), link_cols[first], 1.0)
        return
    per_base = [len(u) * (K if fd.case == "tours" else 1) for u in fd.base_uavs]
    rows.sums(np.full(len(fd.bases), -inf), np.array(per_base, float), src[first],
              link_cols[first], 1.0)
    if fd.case == "tours":  # every tour returns to its own site
        rows.sums(np.zeros(len(fd.bases)), np.zeros(len(fd.bases)),
                  np.concatenate([src[last], src[first]]),
                  np.concatenate([link_cols[last], link_cols[first]]),
                  np.concatenate([np.ones(len(last)), -np.ones(len(first))]))


def _battery_swap_rows(model: FleetModel, rows: Rows, lk: Links) -> None:
    """Sorties along an open path (``paths`` with ``K > 1``): r_i ends one at i, the next
    takes off there; sigma_i counts them."""
    inf = highspy_module().kHighsInf
    h, n, K, y, link_cols = model.h, model.n, model.fd.sorties, model.y, model.link_cols
    head, tail, vp, last = lk.head, lk.tail, lk.vp, lk.last
    r = add_cols(h, np.zeros(n), np.zeros(n), np.ones(n), integer=True)
    sigma = add_cols(h, np.zeros(n), np.ones(n), np.full(n, float(K)), integer=False)
    model.bounds, model.index = r, sigma
    end_col = np.full(n, -1)
    end_col[head[last]] = link_cols[last]
    rows.block(np.full(n, -inf), 0.0, (r, 1.0), (end_col, 1.0), (y, -1.0))
    rows.block(np.full(n, -inf), float(K), (sigma, 1.0), (r, 1.0))
    rows.block(np.full(len(vp), -float(K)), inf, (sigma[tail[vp]], 1.0),
               (sigma[head[vp]], -1.0), (r[head[vp]], -1.0), (link_cols[vp], -float(K)))


def _capture_rows(model: FleetModel, rows: Rows, lk: Links) -> None:
    """The base's photo rides on one of its sorties (``cycles`` with several sorties and
    captures): one leg out of the base carries it, or the base is flown alone."""
    inf = highspy_module().kHighsInf
    h, n, link_cols = model.h, model.n, model.link_cols
    head, vp = lk.head, lk.vp
    ids = np.arange(n)
    c = add_cols(h, np.zeros(len(vp)), np.zeros(len(vp)), np.ones(len(vp)), integer=True)
    model.captures = np.full(len(model.links), -1)
    model.captures[vp] = c
    rows.block(np.full(len(vp), -inf), 0.0, (c, 1.0), (link_cols[vp], -1.0))
    rows.sums(np.zeros(n), np.zeros(n), np.concatenate([head[vp], ids, ids]),
              np.concatenate([c, model.loops, model.based]),
              np.concatenate([np.ones(len(vp)), np.ones(n), -np.ones(n)]))


# --------------------------------------------------------------------------------------------
# Labels: a sortie returns to the launch site or base it left.
def _site_label_rows(model: FleetModel, rows: Rows, lk: Links) -> None:
    """``tours`` from launch sites sharing a component: a tour returns to the site it left
    (each viewpoint labelled with its site)."""
    inf = highspy_module().kHighsInf
    fd, n, data, link_cols = model.fd, model.n, model.fd.cover, model.link_cols
    kind, src, head, tail, vp = model.kind, model.src, lk.head, lk.tail, lk.vp
    shared = [b for b in range(len(fd.bases)) if (fd.base_comp == fd.base_comp[b]).sum() > 1]
    if not shared:
        return
    big = float(len(fd.bases) - 1)
    lab = add_cols(model.h, np.zeros(n), np.zeros(n), np.full(n, big), integer=False)
    model.labels = lab
    comps = set(fd.base_comp[shared].tolist())
    e = np.flatnonzero(np.isin(kind, (SOURCE, SINK)) & np.isin(src, shared))
    v = np.where(kind[e] == SOURCE, tail[e], head[e])
    rows.block(np.full(len(e), -inf), src[e] + big, (lab[v], 1.0), (link_cols[e], big))
    rows.block(np.full(len(e), -inf), -src[e] + big, (lab[v], -1.0), (link_cols[e], big))
    e = vp[np.isin(data.comp[head[vp]], list(comps))]
    for sign in (1.0, -1.0):
        rows.block(np.full(len(e), -inf), big, (lab[tail[e]], sign),
                   (lab[head[e]], -sign), (link_cols[e], big))


def _base_label_rows(model: FleetModel, rows: Rows, lk: Links) -> None:
    """``cycles`` with several UAVs: a sortie returns to the base it left (each viewpoint
    labelled with its base's index)."""
    inf = highspy_module().kHighsInf
    n, link_cols, beta = model.n, model.link_cols, model.based
    head, tail, vp = lk.head, lk.tail, lk.vp
    ids = np.arange(n)
    big = float(max(n - 1, 1))
    lab = add_cols(model.h, np.zeros(n), np.zeros(n), np.full(n, big), integer=False)
    model.labels = lab
    for sign in (1.0, -1.0):
        rows.block(np.full(len(vp), -inf), big, (lab[tail[vp]], sign),
                   (lab[head[vp]], -sign), (link_cols[vp], big))
    rows.block(np.full(n, -inf), ids + big, (lab, 1.0), (beta, big))
    rows.block(np.full(n, -inf), -ids + big, (lab, -1.0), (beta, big))


def carry_cuts(source: Model, target: Model) -> int:
    """Add the cut rows of ``source`` (a skeleton) to ``target`` (its full model: the same
    first columns), and its columns fixed to zero; returns how many rows."""
    lp = source.h.getLp()
    mat = lp_matrix(lp).tocsr()
    rows = np.arange(source.base_rows, lp.num_row_)
    upper = np.array(lp.col_upper_)
    fix_zero(target.h, np.flatnonzero(upper <= 0.0))
    if not len(rows):
        return 0
    cut = mat[rows]
    cut.sort_indices()
    target.h.addRows(len(rows), np.array(lp.row_lower_)[rows], np.array(lp.row_upper_)[rows],
                     cut.nnz, cut.indptr[:-1].astype(np.int32), cut.indices.astype(np.int32),
                     cut.data.astype(float))
    for key, value in source.cuts.items():
        target.cuts[key] = target.cuts.get(key, 0) + value
    return len(rows)
