"""Tiny instances (at most 10 candidates) and exact oracles written independently of the
solvers: an exhaustive enumeration by dynamic programming over subsets, and a compact
single-commodity flow MILP."""

from __future__ import annotations

import itertools

import numpy as np

from conftest import instance_dict

TINY = {
    "tiny-hills-1uav": instance_dict(
        name="tiny-hills-1uav", uavs=1, candidates={"max": 10},
        terrain={"generator": {"family": "hills", "seed": 3, "rows": 9, "cols": 9, "relief": 40},
                 "cell_size": 10}, outposts=[{"x": 0, "y": 40, "mast": 3}], sensor={"range": 40}),
    "tiny-ridges-2uav": instance_dict(
        name="tiny-ridges-2uav", uavs=2, candidates={"max": 10},
        terrain={"generator": {"family": "ridges", "seed": 5, "rows": 10, "cols": 8,
                               "relief": 40}, "cell_size": [10, 12]},
        outposts=[{"x": 30, "y": 0, "mast": 3}], sensor={"range": 45}),
    "tiny-undulations-cones": instance_dict(
        name="tiny-undulations-cones", uavs=2, candidates={"max": 10},
        terrain={"generator": {"family": "undulations", "seed": 8, "rows": 9, "cols": 9,
                               "relief": 30}, "cell_size": 10},
        outposts=[{"x": 40, "y": 0, "mast": 3}],
        sensor={"range": 60, "cones": {"theta0_deg": 35, "theta_max_deg": 75}}),
    "tiny-valleys-3uav": instance_dict(
        name="tiny-valleys-3uav", uavs=3, candidates={"max": 9},
        terrain={"generator": {"family": "valleys", "seed": 2, "rows": 9, "cols": 10,
                               "relief": 40}, "cell_size": 10},
        outposts=[{"x": 45, "y": 40, "mast": 3}], sensor={"range": 35}),
}


def _subsets(mask):
    sub = mask
    while sub:
        yield sub
        sub = (sub - 1) & mask


def exhaustive_optimum(problem, uavs: int) -> float:
    """The shortest total length of at most ``uavs`` open paths (from the start positions,
    if any) whose viewpoints see all of ``S_c``, by enumerating every subset of the active
    candidates and every way to split and order it."""
    from tcover.model.coverage import coverable_by

    cands = problem.candidates
    coverage = problem.coverage_for(uavs)
    nodes = np.flatnonzero(np.isin(cands.component, coverage.active_components))
    n = len(nodes)
    assert n <= 10
    d = problem.distances.site_rows(cands.graph_node[nodes])[:, nodes]
    d = (d + d.T) / 2  # so a path and its reverse have the same length
    full = 1 << n
    # paths[mask][last]: shortest open path over mask ending at last (free start).
    path = np.full((full, n), np.inf)
    for i in range(n):
        path[1 << i, i] = 0.0
    for mask in range(1, full):
        for last in range(n):
            if not np.isfinite(path[mask, last]):
                continue
            for nxt in range(n):
                if not mask >> nxt & 1:
                    cand = path[mask, last] + d[last, nxt]
                    if cand < path[mask | 1 << nxt, nxt]:
                        path[mask | 1 << nxt, nxt] = cand
    covers = [mask for mask in range(full) if (coverage.coverable <= coverable_by(
        problem.visibility, cands, nodes[[i for i in range(n) if mask >> i & 1]])).all()]
    if problem.start_nodes is None:
        best_path = np.min(path, axis=1)
        best_path[0] = 0.0
        f = best_path.copy()  # one path
        for _ in range(uavs - 1):
            g = f.copy()
            for mask in range(1, full):
                for sub in _subsets(mask):
                    g[mask] = min(g[mask], best_path[sub] + f[mask ^ sub])
            f = g
        return float(min(f[m] for m in covers))
    srow = problem.distances.site_rows(problem.start_nodes)[:, nodes]
    f = np.full(full, np.inf)
    f[0] = 0.0
    for v in range(uavs):
        start_path = np.full(full, np.inf)
        start_path[0] = 0.0
        for mask in range(1, full):  # from start v to `first`, then through mask (reversed)
            start_path[mask] = min(srow[v, first] + path[mask, first]
                                   for first in range(n) if mask >> first & 1)
        g = np.full(full, np.inf)
        for mask in range(full):
            g[mask] = min([f[mask]] + [start_path[sub] + f[mask ^ sub] for sub in _subsets(mask)])
        f = g
    return float(min(f[m] for m in covers))


def flow_optimum(problem, uavs: int) -> float:
    """The same optimum from a compact single-commodity flow MILP (no start positions)."""
    import highspy

    from solvers.shared.highs import quiet_highs

    vis, cands = problem.visibility, problem.candidates
    coverage = problem.coverage_for(uavs)
    nodes = np.flatnonzero(np.isin(cands.component, coverage.active_components))
    n = len(nodes)
    d = problem.distances.site_rows(cands.graph_node[nodes])[:, nodes]
    comp = cands.component[nodes]
    h = quiet_highs()
    inf = highspy.kHighsInf
    cols = 0

    def var(cost, lo, hi, integer):
        nonlocal cols
        h.addVar(lo, hi)
        h.changeColCost(cols, cost)
        if integer:
            h.changeColIntegrality(cols, highspy.HighsVarType.kInteger)
        cols += 1
        return cols - 1

    y = [var(0.0, 0, 1, True) for _ in range(n)]
    arcs = {}  # node n is the depot
    for i, j in itertools.permutations(range(n + 1), 2):
        if i < n and j < n and comp[i] != comp[j]:
            continue
        cost = d[i, j] if i < n and j < n else 0.0
        arcs[(i, j)] = (var(cost, 0, 1, True), var(0.0, 0, n, False))

    def row(lo, hi, pairs):
        h.addRow(lo, hi, len(pairs), np.array([p[0] for p in pairs], np.int32),
                 np.array([p[1] for p in pairs], float))

    for k in range(n):
        row(0, 0, [(arcs[(k, j)][0], 1.0) for j in range(n + 1) if (k, j) in arcs] + [(y[k], -1)])
        row(0, 0, [(arcs[(i, k)][0], 1.0) for i in range(n + 1) if (i, k) in arcs] + [(y[k], -1)])
        inflow = [(arcs[(i, k)][1], 1.0) for i in range(n + 1) if (i, k) in arcs]
        outflow = [(arcs[(k, j)][1], -1.0) for j in range(n + 1) if (k, j) in arcs]
        row(0, 0, inflow + outflow + [(y[k], -1.0)])  # each visited viewpoint absorbs one unit
    row(-inf, uavs, [(arcs[(n, j)][0], 1.0) for j in range(n)])
    for a, f in arcs.values():
        row(-inf, 0, [(f, 1.0), (a, -float(n))])
    targets = np.flatnonzero(coverage.coverable)
    normal = vis.dense()[:, targets][nodes]
    partial = vis.dense(partial=True)[:, targets][nodes]
    from tcover.model.visibility import views_opposite

    for t, p in enumerate(targets):
        terms = [(y[k], 1.0) for k in np.flatnonzero(normal[:, t])]
        for a, b in itertools.combinations(np.flatnonzero(partial[:, t]), 2):
            if views_opposite(vis.target_xyz[p], vis.normals[p], cands.xyz[nodes[a]],
                              cands.xyz[nodes[b]], vis.cones.opposite_deg):
                w = var(0.0, 0, 1, False)
                row(-inf, 0, [(w, 1.0), (y[a], -1.0)])
                row(-inf, 0, [(w, 1.0), (y[b], -1.0)])
                terms.append((w, 1.0))
        row(1, inf, terms)
    h.setOptionValue("mip_rel_gap", 1e-9)
    h.run()
    assert h.getModelStatus() == highspy.HighsModelStatus.kOptimal
    return float(h.getInfo().objective_function_value)
