"""``decoupled-b``: the paper's method B — distance first, then visibility (paper §I, §IV.A).

1. The candidates (the exposure surface's viewpoints) are clustered by distance into one
   cluster per UAV, inside each active flight-graph component: every active component gets at
   least one cluster and the rest go to components in proportion to their candidates (largest
   remainder).  Clustering is k-means (k-means++ seeding from the solver's seed, scipy) on the
   candidates' horizontal positions.  *Why k-means on position rather than k-medoids on flight
   distance:* k-medoids needs the flight distance between every pair of candidates — one
   Dijkstra row per candidate, seconds to minutes on our instances — while inside one component
   hidden flight distance follows horizontal distance closely; clusters never span components.
2. For each cluster, a greedy guard set (:func:`~solvers.shared.guards.greedy_guards`) for the targets
   of ``S_c`` that the cluster's candidates see, guards taken from that cluster only.  Targets
   that only a pair of partial views from two clusters can see are then covered by a greedy
   repair over all candidates, each repair guard joining its own cluster.
3. For each cluster, a Christofides tour (``networkx``) over the metric closure of its guards
   (flight distances), opened into a path by dropping its longest edge.  With start positions,
   clusters are the start positions' nearest candidates within their component, the tour
   includes the start, and it is opened at the start (the longer of its two edges dropped).
   Several UAVs at one start node split its candidates by k-means (seeded as above).

Missions (a ``fleet`` section, docs/design.md §14): what fits the method naturally, and nothing more.

* **Launch sites** are start positions: the UAV's cluster is the candidates nearest its site in
  its component, and a site several UAVs share (one shared launch site, say) has its candidates
  split among them by k-means, one cluster each — without that, the first UAV at a site would
  get every candidate and the others none.
* **return**: the Christofides tour is kept closed instead of opened — through the launch site
  when there is one (the sortie takes off there and returns), otherwise from the cluster's
  first guard (the one seeing the most), which becomes the UAV's base.  Each UAV flies one
  sortie, its cluster's tour.
* **Refused** (not declared, so ``tcover solve`` says so before building anything): endurance
  or ``max_length``, several sorties, and the makespan objective.  The method fixes one
  cluster per UAV and one tour per cluster before any flight time is known; cutting tours
  into sorties or balancing finishing times would be a different method, not method B.

The redundancy the paper blames for B's poor results — targets seen by the guards of several
clusters — is counted in the statistics (``redundant_targets``).

The time limit bounds the whole run (:mod:`tcover.deadline`): the greedy covers and the
distance rows check it.  When it strikes, every cluster not yet toured keeps the guards whose
distance rows are known (the first chosen, which see the most), chained nearest-neighbour first,
status ``time_limit`` — never guards whose geometry would need rows the deadline did not allow.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
from scipy.cluster.vq import kmeans2

from solvers.shared.guards import greedy_guards, nearest_chain
from tcover import deadline
from tcover.deadline import DeadlineExpired
from tcover.model.coverage import coverable_by
from tcover.solver import Capabilities, SolverResult


def cluster_counts(sizes: list[int], uavs: int) -> list[int]:
    """Clusters per component: at least one each, the rest by size (largest remainder), never
    more than a component's candidates."""
    counts = [1] * len(sizes)
    spare = uavs - len(sizes)
    while spare > 0:
        room = [s - c for s, c in zip(sizes, counts, strict=True)]
        if max(room, default=0) <= 0:
            break
        share = [s / c if r > 0 else -1.0 for s, c, r in zip(sizes, counts, room, strict=True)]
        counts[int(np.argmax(share))] += 1
        spare -= 1
    return counts


def kmeans_labels(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """k-means labels ``0..k-1`` of ``points`` with no empty cluster (an empty one takes the
    point farthest from its cluster's centre)."""
    if k <= 1:
        return np.zeros(len(points), dtype=int)
    if len(points) <= k:  # one point a cluster (cluster_counts never asks for more)
        return np.arange(len(points))
    centres, labels = kmeans2(points, k, minit="++", seed=rng, missing="warn")
    for empty in [c for c in range(k) if not (labels == c).any()]:
        far = np.linalg.norm(points - centres[labels], axis=1)
        far[np.bincount(labels, minlength=k)[labels] <= 1] = -1.0
        labels[int(np.argmax(far))] = empty
    return labels


def open_tour(nodes: list[int], d: np.ndarray, fixed: int | None = None) -> list[int]:
    """A Christofides tour over ``nodes`` (indices into the symmetric metric ``d``) opened into
    a path: at its longest edge, or at ``fixed`` (dropping the longer of its two edges)."""
    if len(nodes) <= 2:
        return list(nodes) if fixed is None else [fixed] + [n for n in nodes if n != fixed]
    graph = nx.Graph()
    graph.add_weighted_edges_from((a, b, float(d[a, b])) for i, a in enumerate(nodes)
                                  for b in nodes[i + 1:])
    cycle = nx.algorithms.approximation.christofides(graph, weight="weight")[:-1]
    n = len(cycle)
    if fixed is None:
        cut = max(range(n), key=lambda i: (d[cycle[i], cycle[(i + 1) % n]], -i))
        return cycle[cut + 1:] + cycle[:cut + 1]
    at = cycle.index(fixed)
    ring = cycle[at:] + cycle[:at]  # starts at fixed
    # Leaving fixed forwards drops its edge to the last node, and backwards the one to ring[1].
    return ring if d[fixed, ring[-1]] >= d[fixed, ring[1]] else [fixed] + ring[1:][::-1]


def closed_tour(nodes: list[int], d: np.ndarray, fixed: int | None = None) -> list[int]:
    """A Christofides tour over ``nodes`` (indices into the symmetric metric ``d``) kept
    closed: the cycle's nodes in order from ``fixed`` (default: the first of ``nodes``), the
    return to it implied."""
    if not nodes:
        return []
    first = nodes[0] if fixed is None else fixed
    if len(nodes) <= 3:  # every order is the same cycle
        return [first] + [n for n in nodes if n != first]
    graph = nx.Graph()
    graph.add_weighted_edges_from((a, b, float(d[a, b])) for i, a in enumerate(nodes)
                                  for b in nodes[i + 1:])
    cycle = nx.algorithms.approximation.christofides(graph, weight="weight")[:-1]
    at = cycle.index(first)
    return cycle[at:] + cycle[:at]


class DecoupledBSolver:
    """Method B of the paper: cluster by distance, guard each cluster, Christofides paths."""

    name = "decoupled-b"
    description = ("method B: k-means clusters of the exposure surface, a greedy guard set per "
                   "cluster, Christofides tours opened into paths (kept closed with return)")
    capabilities = Capabilities(cones=True, starts=True, exact=False, launch=True, returns=True)
    parameters = ()

    def available(self) -> bool:
        return True

    def _clusters(self, problem, uavs, rng) -> list[np.ndarray]:
        cands = problem.candidates
        coverage = problem.coverage_for(uavs)
        xy = cands.xyz[:, :2]
        if problem.start_nodes is not None:
            return self._placed_clusters(problem, uavs, rng)
        active = list(coverage.active_components)
        members = [np.flatnonzero(cands.component == c) for c in active]
        clusters = []
        for idx, k in zip(members, cluster_counts([len(m) for m in members], uavs), strict=True):
            labels = kmeans_labels(xy[idx], k, rng)
            clusters += [idx[labels == c] for c in range(k)]
        return clusters + [np.zeros(0, dtype=np.int64)] * (uavs - len(clusters))

    @staticmethod
    def _placed_clusters(problem, uavs, rng) -> list[np.ndarray]:
        """Clusters when the UAVs' start positions or launch sites are given: each candidate
        goes to the nearest (horizontally) distinct site in its component; the candidates of a
        site several UAVs share are split among them by k-means."""
        cands = problem.candidates
        xy = cands.xyz[:, :2]
        nodes = [int(n) for n in problem.start_nodes]
        sites = list(dict.fromkeys(nodes))  # distinct, in UAV order
        where = problem.graph.xyz[sites, :2]
        comps = [problem.graph.component_of(n) for n in sites]
        owner = np.full(cands.count, -1)
        for c in set(comps):
            mine = np.flatnonzero(cands.component == c)
            ids = [i for i in range(len(sites)) if comps[i] == c]
            near = np.argmin(np.linalg.norm(xy[mine, None] - where[None, ids], axis=2), axis=1)
            owner[mine] = np.array(ids)[near]
        clusters: list[np.ndarray] = [np.zeros(0, dtype=np.int64)] * uavs
        for i, site in enumerate(sites):
            members = np.flatnonzero(owner == i)
            sharing = [u for u in range(uavs) if nodes[u] == site]
            labels = kmeans_labels(xy[members], min(len(sharing), max(len(members), 1)), rng) \
                if len(sharing) > 1 else np.zeros(len(members), dtype=int)
            for j, u in enumerate(sharing):
                clusters[u] = members[labels == j]
        return clusters

    @staticmethod
    def _metric(problem, chosen: list[int], start: int | None) -> np.ndarray:
        """Symmetric flight distances among the guards (and the start, last)."""
        oracle = problem.distances
        nodes = problem.candidates.graph_node[chosen]
        n = len(chosen) + (start is not None)
        d = np.zeros((n, n))
        if chosen:
            d[:len(chosen), :len(chosen)] = oracle.site_rows(nodes)[:, chosen]
        if start is not None and chosen:
            d[-1, :-1] = d[:-1, -1] = oracle.site_rows([start])[0, chosen]
        return (d + d.T) / 2  # Dijkstra rows agree only to the last bits

    def solve(self, problem, uavs, params, seed, time_limit):
        clock = deadline.current().within(time_limit)
        with deadline.active(clock):
            return self._solve(problem, uavs, seed, clock)

    @staticmethod
    def _known_chain(problem, chosen: list[int]) -> list[int]:
        """The guards of ``chosen`` whose distance rows are known, chained nearest first."""
        cands, oracle = problem.candidates, problem.distances
        known = [g for g in chosen if oracle.has_site_row(cands.graph_node[g])]
        if not known:
            return []
        d = oracle.site_rows(cands.graph_node[known])[:, known]  # cached: computes nothing
        return [known[i] for i in nearest_chain((d + d.T) / 2)]

    def _solve(self, problem, uavs, seed, clock):
        rng = np.random.default_rng(seed)
        vis, cands = problem.visibility, problem.candidates
        coverable = problem.coverage_for(uavs).coverable
        clusters = self._clusters(problem, uavs, rng)
        guards = []
        for members in clusters:
            allowed = np.zeros(cands.count, dtype=bool)
            allowed[members] = True
            wanted = coverable_by(vis, cands, members) & coverable
            chosen, _ = greedy_guards(problem, wanted, allowed)
            guards.append(chosen)
        covered = coverable_by(vis, cands, np.array([g for gs in guards for g in gs], dtype=int))
        in_clusters = np.zeros(cands.count, dtype=bool)
        in_clusters[np.concatenate(clusters)] = True
        repair, unseen = greedy_guards(problem, coverable & ~covered, in_clusters)
        cluster_of = {int(k): u for u, members in enumerate(clusters) for k in members}
        for k in repair:
            guards[cluster_of[k]].append(k)
        seen_by = [coverable_by(vis, cands, np.array(g, dtype=int)) & coverable for g in guards]
        multiplicity = np.sum(seen_by, axis=0) if seen_by else np.zeros(vis.n_targets)
        closed = problem.rules.return_to_launch
        routes, timed_out = [], False
        clock.note(f"decoupled-b: tours of {len(guards)} clusters")
        for u, chosen in enumerate(guards):
            timed_out = timed_out or clock.expired()
            if not timed_out:
                fixed = None if problem.start_nodes is None else int(problem.start_nodes[u])
                try:
                    metric = self._metric(problem, chosen, fixed)
                except DeadlineExpired:
                    timed_out = True
                else:
                    tour = closed_tour if closed else open_tour
                    order = tour(list(range(len(metric))), metric,
                                 fixed=None if fixed is None else len(chosen))
                    routes.append([chosen[i] for i in order if i < len(chosen)])
                    continue
            routes.append(self._known_chain(problem, chosen))  # best so far
        status = "time_limit" if timed_out else ("feasible" if not unseen else "infeasible")
        return SolverResult(routes, status, statistics={
            "clusters": [len(m) for m in clusters],
            "guards_per_cluster": [len(g) for g in guards],
            "guards": sum(len(g) for g in guards),
            "repair_guards": len(repair),
            "redundant_targets": int((multiplicity >= 2).sum()),
            "redundant_views": int(np.maximum(multiplicity - 1, 0).sum()),
        })
