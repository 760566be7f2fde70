"""The covering-path model's solutions: from variable values to routes, and back.

An integer solution may hold cycles that no path reaches (a timed-out incumbent, or before the
subtour re-solves have cut them): :func:`routes_of` repairs them into real paths, each cycle
broken at its longest edge, then paths joined cheapest first.
"""

from __future__ import annotations

import numpy as np

from solvers.milp.model import Model
from solvers.shared.cover import CoverData


def routes_of(model: Model, data: CoverData, values: np.ndarray, uavs: int) -> list[list[int]]:
    """Viewpoint orders (model indices) of an integer solution; cycles that no path reaches are
    broken at their longest edge and joined to the paths cheapest first."""
    chosen = values[model.link_cols] > 0.5
    links = model.links[chosen]
    visited = set(np.flatnonzero(values[model.y] > 0.5).tolist())
    if model.directed:
        return _directed_routes(model, data, links, visited)
    neighbours = {k: [] for k in visited}
    for a, b in links:
        neighbours[int(a)].append(int(b))
        neighbours[int(b)].append(int(a))
    ends = [k for k in sorted(visited) if values[model.z][k] > 0.5]
    paths, placed = [], set()
    for start in ends:
        if start in placed:
            continue
        path, prev = [start], None
        placed.add(start)
        while True:
            nxt = [k for k in neighbours[path[-1]] if k != prev and k not in placed]
            if not nxt:
                break
            prev = path[-1]
            path.append(nxt[0])
            placed.add(nxt[0])
        paths.append(path)
    inner = links[np.isin(links[:, 0], list(visited - placed)) | np.isin(links[:, 1],
                                                                          list(visited - placed))]
    paths += _cycle_pieces(inner, visited - placed, data.d)
    return _join_paths(paths, data, uavs)


def _directed_routes(model: Model, data: CoverData, links: np.ndarray,
                     visited: set) -> list[list[int]]:
    """The routes of the chosen arcs ``links``, one per start; each cycle no start reaches is
    opened and appended to the cheapest route end in its component."""
    n = model.n
    succ = {int(a): int(b) for a, b in links}
    routes = []
    for v in range(model.starts):
        route, node = [], succ.get(n + v)
        while node is not None and node < n and node not in route:
            route.append(node)
            node = succ.get(node)
        routes.append(route)
    placed = {k for r in routes for k in r}
    pieces = _cycle_pieces(links[(links[:, 0] < n) & (links[:, 1] < n)], visited - placed,
                           data.d)
    for piece in pieces:  # append each to the cheapest route end in its component
        options = [(data.d[r[-1], piece[0]] if r else np.inf, v) for v, r in enumerate(routes)
                   if (r and data.comp[r[0]] == data.comp[piece[0]])]
        if not options:
            options = [(0.0, v) for v, r in enumerate(routes) if not r]
        routes[min(options)[1]].extend(piece)
    return routes


def _cycle_pieces(links: np.ndarray, nodes: set, d: np.ndarray) -> list[list[int]]:
    """The cycles formed by ``links`` over ``nodes``, each opened at its longest edge."""
    pieces, left = [], set(nodes)
    neighbours = {k: [] for k in nodes}
    for a, b in links:
        if int(a) in neighbours and int(b) in neighbours:
            neighbours[int(a)].append(int(b))
            neighbours[int(b)].append(int(a))
    while left:
        start = min(left)
        cycle, prev = [start], None
        left.discard(start)
        while True:
            nxt = [k for k in neighbours[cycle[-1]] if k != prev and k in left]
            if not nxt:
                break
            prev = cycle[-1]
            cycle.append(nxt[0])
            left.discard(nxt[0])
        if len(cycle) > 1:
            edges = [d[cycle[i], cycle[(i + 1) % len(cycle)]] for i in range(len(cycle))]
            cut = int(np.argmax(edges))
            cycle = cycle[cut + 1:] + cycle[:cut + 1]
        pieces.append(cycle)
    return pieces


def _join_paths(paths: list[list[int]], data: CoverData, uavs: int) -> list[list[int]]:
    """Join paths of one component, cheapest connection first, until there are ``uavs``."""
    paths = [p for p in paths if p]
    while len(paths) > uavs:
        best = None
        for i in range(len(paths)):
            for j in range(i + 1, len(paths)):
                a, b = paths[i], paths[j]
                if data.comp[a[0]] != data.comp[b[0]]:
                    continue
                for cost, joined in ((data.d[a[-1], b[0]], a + b), (data.d[a[-1], b[-1]], a + b[::-1]),
                                     (data.d[a[0], b[0]], a[::-1] + b), (data.d[a[0], b[-1]], b + a)):
                    if best is None or cost < best[0]:
                        best = (cost, i, j, joined)
        if best is None:
            break
        _, i, j, joined = best
        paths = [p for k, p in enumerate(paths) if k not in (i, j)] + [joined]
    return paths + [[] for _ in range(uavs - len(paths))]


def values_of(model: Model, routes: list[list[int]], n_cols: int) -> np.ndarray:
    """Variable values of routes (model indices), for a MIP start."""
    values = np.zeros(n_cols)
    index = {(int(a), int(b)): int(c) for (a, b), c in zip(model.links, model.link_cols,
                                                            strict=True)}
    for v, route in enumerate(routes):
        values[model.y[route]] = 1.0
        if model.directed:
            chain = [model.n + v] + route + [model.depot]
            for a, b in zip(chain[:-1], chain[1:], strict=True):
                values[index[(a, b)]] = 1.0
            continue
        if route:
            values[model.z[route[0]]] += 1
            values[model.z[route[-1]]] += 1
        for a, b in zip(route[:-1], route[1:], strict=True):
            values[index[(min(a, b), max(a, b))]] = 1.0
    for w, a, b in model.pairs:
        values[w] = min(values[model.y[a]], values[model.y[b]])
    return values


def routes_length(routes: list[list[int]], d: np.ndarray) -> float:
    """The length of routes (model indices) over the distances ``d``, start legs aside."""
    return float(sum(d[a, b] for r in routes for a, b in zip(r[:-1], r[1:], strict=True)))
