"""The fleet model's solutions: from variable values to sorties, and back.

:func:`fleet_sorties` reads each UAV's sorties off an integer solution; :func:`fleet_values`
writes a plan (a heuristic's, say) as column values — a MIP start — and
:func:`feasible_values` checks such values against every row of the model.
"""

from __future__ import annotations

import numpy as np

from solvers.milp.fleet_data import FleetData
from solvers.milp.fleet_layout import LEG, FleetModel
from solvers.milp.model import lp_matrix


def _base_of_uav(fd: FleetData) -> dict[int, int]:
    """Per UAV, the index of its launch site."""
    return {u: b for b, group in enumerate(fd.base_uavs) for u in group}


def fleet_sorties(model: FleetModel, values: np.ndarray) -> list[list[list[int]]]:
    """Each UAV's sorties (model indices) in an integer solution.

    Raises
    ------
    ValueError
        If the chosen links do not make sorties (a subtour, a stop entered twice): the
        model excludes both, so only a numerical accident could.
    """
    fd, n = model.fd, model.n
    chosen = np.flatnonzero(values[model.link_cols] > 0.5)
    out: dict[int, list[int]] = {}
    for e in chosen:
        out.setdefault(int(model.links[e, 0]), []).append(int(e))
    sink = n + model.starts

    def walk(e: int, home: int | None) -> list[int]:
        stops = []
        while True:
            node = int(model.links[e, 1])
            if node == sink or node == home:
                return stops
            if node in stops or len(stops) > n:
                raise ValueError("the chosen links revisit a viewpoint")
            stops.append(node)
            nxt = out.get(node, [])
            if len(nxt) != 1:
                raise ValueError(f"viewpoint {node} has {len(nxt)} successors")
            e = nxt[0]

    plans: list[list[list[int]]] = [[] for _ in range(fd.uavs)]
    if fd.case == "cycles":
        bases = np.flatnonzero(values[model.based] > 0.5).tolist()
        loops = values[model.loops] > 0.5
        for u, v in enumerate(bases):
            tours = [walk(e, v) for e in out.get(v, []) if model.kind[e] == LEG]
            carried = [model.captures is not None and values[model.captures[e]] > 0.5
                       for e in out.get(v, []) if model.kind[e] == LEG]
            if loops[v]:
                tours, carried = [[]] + tours, [True] + carried
            k = int(np.argmax(carried)) if any(carried) else 0
            tours.insert(0, tours.pop(k))
            plans[u] = [[v] + tours[0]] + tours[1:]
        return plans
    for s in range(model.starts):
        pieces = [walk(e, None) for e in out.get(n + s, [])]
        uavs = fd.base_uavs[s] if fd.launch else list(range(fd.uavs))
        if fd.case == "tours":  # pooled: round robin over the site's UAVs
            for k, tour in enumerate(pieces):
                plans[uavs[k % len(uavs)]].append(tour)
            continue
        ends = values[model.bounds] > 0.5 if model.bounds is not None else np.zeros(n, bool)
        for k, path in enumerate(pieces):
            sorties, current = [], []
            for stop in path:
                current.append(stop)
                if ends[stop]:
                    sorties.append(current)
                    current = []
            if current:
                sorties.append(current)
            plans[uavs[k]] = sorties
    return plans


def fleet_values(model: FleetModel, plans: list[list[list[int]]]) -> np.ndarray | None:
    """Column values of a plan (per UAV its sorties, model indices), for a MIP start and for
    checking a plan against the model; ``None`` if the model cannot express it (a stop
    visited twice, a UAV's later sortie through its base in ``cycles``, a link excluded)."""
    values = np.zeros(model.h.getNumCol())
    try:
        sorties = _routing_values(model, plans, values)
    except KeyError:  # a link the model does not have
        return None
    if sorties is None:
        return None
    _arrival_values(model, values, sorties)
    _reset_values(model, values)
    if model.bounds is not None:
        sigma = values[model.index]
        values[model.index] = np.maximum(sigma, 1.0)
    _coverage_values(model, values)
    return values


def _routing_values(model: FleetModel, plans, values: np.ndarray) -> list | None:
    """Set the visits, links and per-case columns of ``plans`` in ``values``; returns the
    sorties as ``(links in order, per resource the value on arrival over the first)``, or
    ``None`` if the model cannot express the plan.

    Raises
    ------
    KeyError
        If the plan flies a link the model does not have.
    """
    fd = model.fd
    first_col = int(model.link_cols[0])
    link = {(int(a), int(b), int(s)): int(c) - first_col for (a, b), s, c in
            zip(model.links, model.src, model.link_cols, strict=True)}
    owner = _base_of_uav(fd)
    encode = {"tours": _tour_sorties, "paths": _path_sorties, "cycles": _cycle_sorties}[fd.case]
    visited: set[int] = set()
    sorties = []
    for u, uav in enumerate(plans):
        uav = [[int(k) for k in s] for s in uav if len(s)]
        if not uav:
            continue
        stops_all = [k for s in uav for k in s]
        if len(set(stops_all)) != len(stops_all) or visited & set(stops_all):
            return None
        visited |= set(stops_all)
        values[model.y[stops_all]] = 1.0
        mine = encode(model, link, owner[u] if fd.launch else 0, uav, values)
        if mine is None:
            return None
        sorties += mine
    return sorties


def _legs_between(link: dict, stops: list[int]) -> list[int]:
    """The positions of the legs between consecutive ``stops``."""
    return [link[(i, j, -1)] for i, j in zip(stops[:-1], stops[1:], strict=True)]


def _fresh(model: FleetModel, e: int, at: int | None = None, photo: bool = False) -> list:
    """Per resource, the value on arrival over link ``e``: a source link's own, or a take-off
    at viewpoint ``at`` and the leg (and the base's photo)."""
    return [leg[e] if at is None else res.up[at] + leg[e] + (res.stop[at] if photo else 0.0)
            for res, leg in zip(model.fd.resources, model.legs, strict=True)]


def _tour_sorties(model: FleetModel, link: dict, site: int, uav, values: np.ndarray) -> list:
    """``tours``: each sortie from the UAV's launch site ``site`` and back to it."""
    n, sink = model.n, model.n + model.starts
    sorties = []
    for stops in uav:
        chain = [link[(n + site, stops[0], site)]] + _legs_between(link, stops) + \
            [link[(stops[-1], sink, site)]]
        sorties.append((chain, _fresh(model, chain[0])))
        if model.labels is not None:
            values[model.labels[stops]] = site
    return sorties


def _path_sorties(model: FleetModel, link: dict, site: int, uav,
                  values: np.ndarray) -> list | None:
    """``paths``: one path from the source ``site``, each later sortie taking off where the
    one before landed; ``None`` for several sorties where the model has only one."""
    n, sink = model.n, model.n + model.starts
    if len(uav) > 1 and model.bounds is None:
        return None
    sorties, landed = [], None
    for k, stops in enumerate(uav):
        first = link[(n + site, stops[0], site)] if landed is None else link[(landed, stops[0], -1)]
        chain = [first] + _legs_between(link, stops)
        if k == len(uav) - 1:
            chain.append(link[(stops[-1], sink, -1)])
        sorties.append((chain, _fresh(model, first) if landed is None
                        else _fresh(model, first, at=landed)))
        landed = stops[-1]
    if model.bounds is not None:
        values[model.bounds[[stops[-1] for stops in uav[:-1]]]] = 1.0
        for k, stops in enumerate(uav):
            values[model.index[stops]] = k + 1
    return sorties


def _cycle_sorties(model: FleetModel, link: dict, site: int, uav,
                   values: np.ndarray) -> list | None:
    """``cycles``: the first stop is the UAV's base, every sortie a closed tour through it
    (the first with the base's photo); ``None`` if a later sortie visits the base again."""
    n = model.n
    v = uav[0][0]
    if any(v in x for x in uav[1:]):
        return None
    tours = [uav[0][1:]] + uav[1:]
    values[model.based[v]] = 1.0
    if any(tours):
        values[model.link_cols[link[(n, v, 0)]]] = 1.0
    if model.labels is not None:
        values[model.labels[[k for s in uav for k in s]]] = v
    sorties = []
    for k, stops in enumerate(tours):
        if not stops:
            if k:
                return None
            values[model.loops[v]] = 1.0
            continue
        chain = [link[(v, stops[0], -1)]] + _legs_between(link, stops) + \
            [link[(stops[-1], v, -1)]]
        if k == 0 and model.captures is not None:
            values[model.captures[chain[0]]] = 1.0
        sorties.append((chain, _fresh(model, chain[0], at=v, photo=k == 0)))
    return sorties


def _arrival_values(model: FleetModel, values: np.ndarray, sorties: list) -> None:
    """The chosen links, and per resource the value on arrival over each link of a sortie."""
    for chain, start in sorties:
        values[model.link_cols[chain]] = 1.0
        for r, res in enumerate(model.fd.resources):
            flow, leg = model.flows[r], model.legs[r]
            value = start[r]
            values[flow[chain[0]]] = value
            for e in chain[1:]:  # leaving a stop: its own share, then the leg
                value += res.stop[model.links[e, 0]] + leg[e]
                values[flow[e]] = value


def _reset_values(model: FleetModel, values: np.ndarray) -> None:
    """rho_i from the conservation rows: out - in - (stop_i + leg) x over the links out + rho
    = 0."""
    n, links, x = model.n, model.links, values[model.link_cols]
    for r, res in enumerate(model.fd.resources):
        rho = model.resets[r]
        if rho is None:
            continue
        flow = model.flows[r]
        has = flow >= 0
        f = np.where(has, values[np.maximum(flow, 0)], 0.0)
        net = np.zeros(n + model.starts + 1)
        # each link's head's share; sources and the sink have none (their rows are not kept)
        stop = np.concatenate([res.stop, np.zeros(model.starts + 1)])
        np.add.at(net, links[has, 0], f[has] - (stop[links[has, 0]] + model.legs[r][has]) * x[has])
        np.add.at(net, links[has, 1], -f[has])
        values[rho] = -net[:n]


def _coverage_values(model: FleetModel, values: np.ndarray) -> None:
    """The pair variables from the visits, and (partial) which coverage rows are seen."""
    for w, a, b in model.pairs:
        values[w] = min(values[model.y[a]], values[model.y[b]])
    if model.seen is None:
        return
    cover = model.fd.cover
    yv = values[model.y]
    pair = {(a, b): values[w] for w, a, b in model.pairs}
    for p, (normal, pairs) in enumerate(zip(cover.normal, cover.pairs, strict=True)):
        values[model.seen[p]] = min(1.0, yv[normal].sum() + sum(pair[q] for q in pairs))


def feasible_values(h, values: np.ndarray, tol: float = 1e-7) -> bool:
    """Whether column values keep every bound and row of the HiGHS model (and integrality)."""
    lp = h.getLp()
    lo, hi = np.array(lp.col_lower_), np.array(lp.col_upper_)
    if len(values) != len(lo) or (values < lo - tol).any() or (values > hi + tol).any():
        return False
    integer = np.array([int(t) for t in lp.integrality_]) if len(lp.integrality_) else None
    if integer is not None and integer.size:
        ints = integer == 1
        if (np.abs(values[ints] - np.round(values[ints])) > tol).any():
            return False
    act = lp_matrix(lp) @ values
    rlo, rhi = np.array(lp.row_lower_), np.array(lp.row_upper_)
    scale = tol * np.maximum(1.0, np.abs(act))
    return bool(((act >= rlo - scale) & (act <= rhi + scale)).all())
