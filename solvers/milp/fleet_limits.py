"""The fleet model's limits: per resource, the arrival values along the sorties.

Each :class:`~solvers.milp.fleet_data.Resource` (seconds, metres, or ranks without a limit)
gets a column per link for its value on arrival over it, flow conservation at the viewpoints
(with resets where a sortie ends and the next takes off), big-M bounds that tie the values to
the chosen links, and the links and viewpoints no sortie can fly within the limit fixed to zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solvers.milp.fleet_data import FleetData, Resource, beyond_limit, resource_bounds, visitable
from solvers.milp.fleet_layout import FleetModel, Links, Rows, fix_zero
from solvers.milp.model import add_cols
from solvers.shared.highs import highspy_module


def _infinite_to(values: np.ndarray, big: float) -> np.ndarray:
    """``values`` with ``big`` for the infinite ones (legs no flight joins)."""
    return np.where(np.isfinite(values), values, big)


@dataclass
class _Accrual:
    """One resource's figures on a fleet model's links and viewpoints (its units)."""

    res: Resource
    lb: np.ndarray  # per viewpoint: the least value on arrival
    rb: np.ndarray  # per viewpoint: the least from arrival (its stop included) to the landing
    leg: np.ndarray  # per link: the leg it adds (take-off on a source link, landing on a sink link)
    leave: np.ndarray  # per viewpoint: the least value on leaving it (or a fresh take-off there)
    remain: np.ndarray  # per viewpoint: the least from arrival on (or the landing at a base)
    flow: np.ndarray  # per link: the column of its arrival value (-1: none)


def resource_rows(model: FleetModel, rows: Rows, lk: Links, res: Resource, chunked: bool,
                   carry: bool, partial: bool) -> None:
    """The arrival values of one resource: their columns, what no sortie can fly fixed to
    zero, conservation at the viewpoints, and their bounds on every link."""
    fd = model.fd
    restart = chunked or fd.case == "cycles"
    lb, rb = resource_bounds(res, fd, chunked)
    leg = _link_legs(model, lk, res)
    flow = _flow_columns(model, lk, res.limit)
    model.flows.append(flow)
    model.legs.append(leg)
    leave = np.minimum(lb + res.stop, res.up) if restart else lb + res.stop
    remain = np.minimum(rb, res.down) if fd.case == "cycles" else rb
    acc = _Accrual(res, lb, rb, leg, leave, remain, flow)
    _fix_beyond_limit(model, lk, acc, partial)
    _conservation_rows(model, rows, lk, acc, chunked, restart)
    inf = highspy_module().kHighsInf
    vp, link_cols = lk.vp, model.link_cols
    i, j = lk.head[vp], lk.tail[vp]
    # bounds of each leg's value: the arrival at its head viewpoint
    rows.block(np.zeros(len(vp)), inf, (flow[vp], 1.0), (link_cols[vp], -(leave[i] + leg[vp])))
    rows.block(np.zeros(len(vp)), inf, (flow[vp], 1.0), (link_cols[vp], -lb[j]))
    if fd.case == "cycles":
        _base_arrival_rows(model, rows, lk, acc, carry)
    else:
        _sortie_arrival_rows(model, rows, lk, acc, chunked)


def _link_legs(model: FleetModel, lk: Links, res: Resource) -> np.ndarray:
    """Per link, the leg it adds to ``res`` (with the take-off for a source link, the landing
    for a sink link); a leg no flight joins counts as twice the limit and more."""
    fd, U = model.fd, res.limit
    head, tail, vp, first, last, src = lk.head, lk.tail, lk.vp, lk.first, lk.last, model.src
    leg = np.zeros(len(model.links))
    leg[vp] = _infinite_to(res.arc[head[vp], tail[vp]], 2 * U + 1)
    if fd.case != "cycles":
        leg[first] = _first_legs(res, fd, src[first], tail[first], U)
        if fd.case == "tours":
            leg[last] = _infinite_to(res.end[src[last], head[last]], 2 * U + 1) \
                + res.base_down[src[last]]
        else:
            leg[last] = res.down[head[last]]
    return leg


def _first_legs(res: Resource, fd: FleetData, src: np.ndarray, j: np.ndarray,
                U: float) -> np.ndarray:
    """The arrival value at the first stop ``j`` of a sortie that takes off at source
    ``src``: the take-off and the first leg (a launch site), or the take-off at ``j``."""
    if fd.launch:
        return res.base_up[src] + _infinite_to(res.start[src, j], 2 * U + 1)
    return res.up[j]


def _flow_columns(model: FleetModel, lk: Links, U: float) -> np.ndarray:
    """Per link, a new column for its arrival value in ``[0, U]`` (``cycles``: legs between
    viewpoints only; elsewhere -1)."""
    h, count = model.h, len(model.links)
    flow = np.full(count, -1)
    if model.fd.case == "cycles":
        k = len(lk.vp)
        flow[lk.vp] = add_cols(h, np.zeros(k), np.zeros(k), np.full(k, max(U, 0.0)),
                               integer=False)
    else:
        flow[:] = add_cols(h, np.zeros(count), np.zeros(count), np.full(count, max(U, 0.0)),
                           integer=False)
    return flow


def _fix_beyond_limit(model: FleetModel, lk: Links, acc: _Accrual, partial: bool) -> None:
    """Fix to zero what no sortie can fly within the limit: links and viewpoints (and in
    ``cycles`` one-viewpoint sorties); a viewpoint the model must visit among them makes the
    model ``hopeless``."""
    h, n, fd, data = model.h, model.n, model.fd, model.fd.cover
    res, lb, rb, leg = acc.res, acc.lb, acc.rb, acc.leg
    head, tail, vp, first, last = lk.head, lk.tail, lk.vp, lk.first, lk.last
    beyond = beyond_limit(res.limit)
    ok = visitable(res, fd, lb, rb)
    dead = np.zeros(len(model.links), bool)
    dead[vp] = acc.leave[head[vp]] + leg[vp] + acc.remain[tail[vp]] > beyond
    if fd.case != "cycles":
        dead[first] = leg[first] + rb[tail[first]] > beyond
        dead[last] = lb[head[last]] + res.stop[head[last]] + leg[last] > beyond
    dead |= ~ok[np.minimum(head, n - 1)] & (head < n)
    dead |= ~ok[np.minimum(tail, n - 1)] & (tail < n)
    fix_zero(h, model.link_cols[dead])
    if (~ok).any():
        if (~ok[data.fixed]).any() if len(data.fixed) and not partial else False:
            model.hopeless = True
        else:
            fix_zero(h, model.y[~ok])
    if fd.case == "cycles":
        fix_zero(h, model.loops[res.up + res.stop + res.down > beyond])


def _conservation_rows(model: FleetModel, rows: Rows, lk: Links, acc: _Accrual,
                       chunked: bool, restart: bool) -> None:
    """Flow conservation at every viewpoint: out - in = (stop_i + leg) over the links out of
    i; where sorties restart, rho_i (a sortie ends at i and the next takes off there, or at a
    base)."""
    inf = highspy_module().kHighsInf
    n, link_cols, flow, leg = model.n, model.link_cols, acc.flow, acc.leg
    U, kap = acc.res.limit, acc.res.stop
    head, tail = lk.head, lk.tail
    ids = np.arange(n)
    carried = np.arange(len(model.links)) if model.fd.case != "cycles" else lk.vp
    e_out = carried[head[carried] < n]
    e_in = carried[tail[carried] < n]
    groups = [head[e_out], tail[e_in], head[e_out]]
    cols = [flow[e_out], flow[e_in], link_cols[e_out]]
    vals = [np.ones(len(e_out)), -np.ones(len(e_in)), -(kap[head[e_out]] + leg[e_out])]
    if restart:  # rho_i: a sortie ends at i and the next takes off there (or at a base)
        switch = model.bounds if chunked else model.based
        big = 2 * U + float(kap.max(initial=0.0)) + float(leg.max(initial=0.0)) + 1.0
        rho = add_cols(model.h, np.zeros(n), np.full(n, -big), np.full(n, big), integer=False)
        rows.block(np.full(n, -inf), 0.0, (rho, 1.0), (switch, -big))
        rows.block(np.full(n, -inf), 0.0, (rho, -1.0), (switch, -big))
        groups.append(ids)
        cols.append(rho)
        vals.append(np.ones(n))
        model.resets.append(rho)
    else:
        model.resets.append(None)
    rows.sums(np.zeros(n), np.zeros(n), np.concatenate(groups), np.concatenate(cols),
              np.concatenate(vals))


def _base_arrival_rows(model: FleetModel, rows: Rows, lk: Links, acc: _Accrual,
                       carry: bool) -> None:
    """``cycles``: the arrival at a non-base viewpoint leaves room for the rest of the
    sortie, at a base for its landing; out of a base, a fresh take-off (with the base's photo
    on one sortie)."""
    inf = highspy_module().kHighsInf
    res, flow, leg, rb = acc.res, acc.flow, acc.leg, acc.rb
    U, kap = res.limit, res.stop
    vp, link_cols, beta = lk.vp, model.link_cols, model.based
    i, j = lk.head[vp], lk.tail[vp]
    cap_in = np.maximum(U - acc.remain[j], 0.0)
    # the arrival at a non-base j leaves rb_j; at a base, its landing
    rows.block(np.full(len(vp), -inf), 0.0, (flow[vp], 1.0), (link_cols[vp], -cap_in))
    extra = np.maximum(rb[j] - res.down[j], 0.0)
    rows.block(np.full(len(vp), -inf), 0.0, (flow[vp], 1.0),
               (link_cols[vp], -np.maximum(U - rb[j], 0.0)), (beta[j], -extra))
    # into a base: the sortie lands there
    rows.block(np.full(len(vp), -inf), U + res.down[j], (flow[vp], 1.0),
               (link_cols[vp], res.down[j]), (beta[j], res.down[j]))
    # out of a base: a fresh take-off (with the base's photo on one sortie)
    q = res.up[i] + leg[vp]
    if carry and res.name == "time":
        rows.block(-q, inf, (flow[vp], 1.0), (link_cols[vp], -q), (beta[i], -q),
                   (model.captures[vp], -kap[i]))
    else:
        rows.block(-(q + kap[i]), inf, (flow[vp], 1.0), (link_cols[vp], -(q + kap[i])),
                   (beta[i], -(q + kap[i])))


def _sortie_arrival_rows(model: FleetModel, rows: Rows, lk: Links, acc: _Accrual,
                         chunked: bool) -> None:
    """``tours`` and ``paths``: arrival values within the limit, a source link's its leg, a
    sink link's at least the last stop's and its landing; after a battery swap a fresh
    take-off; and the sorties' sum within the limit times their number."""
    inf = highspy_module().kHighsInf
    n, y, link_cols = model.n, model.y, model.link_cols
    res, flow, leg = acc.res, acc.flow, acc.leg
    U, kap = res.limit, res.stop
    head, tail, vp, first, last = lk.head, lk.tail, lk.vp, lk.first, lk.last
    i, j = head[vp], tail[vp]
    cap_in = np.maximum(U - acc.remain[j], 0.0)
    rows.block(np.full(len(vp), -inf), 0.0, (flow[vp], 1.0), (link_cols[vp], -cap_in))
    rows.block(np.zeros(len(first)), np.zeros(len(first)), (flow[first], 1.0),
               (link_cols[first], -leg[first]))
    rows.block(np.full(len(last), -inf), 0.0, (flow[last], 1.0), (link_cols[last], -U))
    rows.block(np.zeros(len(last)), inf, (flow[last], 1.0),
               (link_cols[last], -(acc.lb[head[last]] + kap[head[last]] + leg[last])))
    r = model.bounds
    if chunked:  # after a battery swap at i: a fresh take-off; landing at i first
        e_in = np.flatnonzero(tail < n)
        q = res.up[i] + leg[vp]
        rows.block(-q, inf, (flow[vp], 1.0), (link_cols[vp], -q), (r[i], -q))
        rows.sums(np.full(n, -inf), np.full(n, U), np.concatenate([tail[e_in], np.arange(n)]),
                  np.concatenate([flow[e_in], r]),
                  np.concatenate([np.ones(len(e_in)), kap + res.down]))
    if res.name == "order":
        return
    # The sorties' sum within the limit times their number (a valid aggregate).
    parts_c = [link_cols[vp], link_cols[first], link_cols[last], y]
    parts_v = [leg[vp], leg[first] - U, leg[last], kap]
    if chunked:
        parts_c.append(r)
        parts_v.append(res.down + res.up - U)
    cols = np.concatenate(parts_c)
    rows.sums([-inf], [0.0], np.zeros(len(cols), int), cols, np.concatenate(parts_v))
