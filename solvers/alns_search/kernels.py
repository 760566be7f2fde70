"""Every numba kernel of the search, in one module.

One module because numba's cache (``cache=True``) is invalidated by a change to the file that
defines a function only: a kernel calling kernels of another file would keep a stale copy of
them compiled in.  Sections:

1. **Coverage state** (:mod:`~solvers.alns_search.state` explains the counts): choosing and
   un-choosing a viewpoint, the targets left uncovered, the gains of candidates.
2. **The giant tour** (:mod:`~solvers.alns_search.plan` explains it): edge costs, tour costs,
   cheapest insertion, removal savings and the local search (2-opt, or-opt, exchange).
3. **The phases of an iteration**: destroy, recreate, finish (drop redundant viewpoints and
   local search), the set-exchange delta, restoring a chosen set.
4. **Sorties** (:mod:`~solvers.alns_search.missions` explains them): the split of a route
   into sorties within the fleet's limits.
5. **What a solve calls**, compiled before its clock starts.

Kernels take few arrays each, packed in tuples: ``V`` the view lists
(:meth:`~solvers.alns_search.model.Views.arrays`), ``S = (chosen, TS, CP, CPA, unique,
counters)`` the coverage state, ``D = (K, m, slot, R)`` the distances
(:meth:`~solvers.alns_search.model.SearchModel.dist_arrays`).  (numba compiles a function that
touches many distinct arrays in its loops markedly slower, so hot loops sit in small functions.)

Random numbers come from the search's generator: each call is handed a 64-bit seed drawn from
it (:func:`stream`) and expands it with SplitMix64, so a run depends on the search's seed alone.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba import types as nt

from tcover.solver import Kernels

# ============================================================================================
# 1. Coverage state


@njit(cache=True, inline="always")
def opposite(a, b, opp):
    """Whether azimuths ``a`` and ``b`` (degrees, in ``[-180, 180]`` as
    :func:`tcover.model.visibility.azimuths` gives them) are more than ``opp`` apart around the
    circle — the arithmetic of :mod:`tcover.model.coverage`, whose ``% 360`` changes nothing for
    such azimuths (a difference of 360 gives 0 either way) and is left out."""
    diff = abs(a - b)
    return min(diff, 360.0 - diff) > opp


# The arrays of the state tuple ``S = (chosen, TS, CP, CPA, unique, counters)``: ``TS[t]`` is
# ``(cnt_n, sum_n, pairs, cp_n)``, ``CP[t, j]`` ``(viewer, opposite partners)`` and ``CPA[t, j]``
# the azimuth of target ``t``'s ``j``-th chosen partial viewer.  (Few arrays per kernel: numba
# compiles accesses to many arrays in one function markedly slower.)
CNT, SUM, PAIRS, NP = 0, 1, 2, 3


@njit(cache=True)
def _critical(t, TS, CP):
    """The (at most two) chosen viewpoints critical for target ``t``; ``-1`` for none."""
    r1, r2 = -1, -1
    cnt = TS[t, 0]
    pairs = TS[t, 2]
    if cnt == 1:
        if pairs == 0:
            r1 = TS[t, 1]
    elif cnt == 0 and pairs > 0:
        for j in range(TS[t, 3]):
            if CP[t, j, 1] == pairs:
                if r1 < 0:
                    r1 = CP[t, j, 0]
                else:
                    r2 = CP[t, j, 0]
    return r1, r2


@njit(cache=True, inline="always")
def _shift(unique, a1, a2, b1, b2):
    """Critical viewers ``a1, a2`` lose a target of their own, ``b1, b2`` gain one (``-1``:
    none).  (Inlined: its calls with the constant ``-1`` would each compile a specialisation
    of their own.)"""
    if a1 >= 0:
        unique[a1] -= 1
    if a2 >= 0:
        unique[a2] -= 1
    if b1 >= 0:
        unique[b1] += 1
    if b2 >= 0:
        unique[b2] += 1


@njit(cache=True)
def add_viewpoint(v, V, S, opp):
    """Choose viewpoint ``v``.  Returns ``False`` (and changes nothing) when a target's list of
    chosen partial viewers is full (the caller grows it and tries again)."""
    cand_n_ptr, cand_n_tgt, cand_p_ptr, cand_p_tgt, cand_p_az = V[0], V[1], V[2], V[3], V[4]
    chosen, TS, CP, CPA, unique, counters = S
    cap = CPA.shape[1]
    for idx in range(cand_p_ptr[v], cand_p_ptr[v + 1]):
        if TS[cand_p_tgt[idx], 3] >= cap:
            return False
    chosen[v] = True
    for idx in range(cand_n_ptr[v], cand_n_ptr[v + 1]):
        t = cand_n_tgt[idx]
        c = TS[t, 0]
        if c >= 2:
            pass
        elif c == 1:
            if TS[t, 2] == 0:  # the one normal viewer was critical; now nobody is
                unique[TS[t, 1]] -= 1
        elif TS[t, 2] > 0:  # seen by pairs only: their critical viewers are no more
            a1, a2 = _critical(t, TS, CP)
            _shift(unique, a1, a2, -1, -1)
        else:  # unseen until now: v alone sees it
            unique[v] += 1
            counters[0] -= 1
        TS[t, 0] = c + 1
        TS[t, 1] += v
    for idx in range(cand_p_ptr[v], cand_p_ptr[v + 1]):
        t = cand_p_tgt[idx]
        az = cand_p_az[idx]
        was = TS[t, 0] > 0 or TS[t, 2] > 0
        a1, a2 = _critical(t, TS, CP)
        n = TS[t, 3]
        pw = 0
        for j in range(n):
            if opposite(az, CPA[t, j], opp):
                CP[t, j, 1] += 1
                pw += 1
        CP[t, n, 0] = v
        CP[t, n, 1] = pw
        CPA[t, n] = az
        TS[t, 3] = n + 1
        TS[t, 2] += pw
        b1, b2 = _critical(t, TS, CP)
        _shift(unique, a1, a2, b1, b2)
        if not was and (TS[t, 0] > 0 or TS[t, 2] > 0):
            counters[0] -= 1
    return True


@njit(cache=True)
def remove_viewpoint(v, V, S, opp):
    """Un-choose viewpoint ``v``."""
    cand_n_ptr, cand_n_tgt, cand_p_ptr, cand_p_tgt = V[0], V[1], V[2], V[3]
    chosen, TS, CP, CPA, unique, counters = S
    chosen[v] = False
    for idx in range(cand_n_ptr[v], cand_n_ptr[v + 1]):
        t = cand_n_tgt[idx]
        c = TS[t, 0]
        TS[t, 0] = c - 1
        TS[t, 1] -= v
        if c >= 3:
            pass
        elif c == 2:
            if TS[t, 2] == 0:  # the other normal viewer becomes critical
                unique[TS[t, 1]] += 1
        elif TS[t, 2] > 0:  # pairs still see it: their critical viewers become so
            b1, b2 = _critical(t, TS, CP)
            _shift(unique, -1, -1, b1, b2)
        else:  # v alone saw it
            unique[v] -= 1
            counters[0] += 1
    for idx in range(cand_p_ptr[v], cand_p_ptr[v + 1]):
        t = cand_p_tgt[idx]
        was = TS[t, 0] > 0 or TS[t, 2] > 0
        a1, a2 = _critical(t, TS, CP)
        n = TS[t, 3]
        j = 0
        while CP[t, j, 0] != v:
            j += 1
        az = CPA[t, j]
        for i in range(n):
            if i != j and opposite(az, CPA[t, i], opp):
                CP[t, i, 1] -= 1
        TS[t, 2] -= CP[t, j, 1]
        last = n - 1
        CP[t, j, 0] = CP[t, last, 0]
        CP[t, j, 1] = CP[t, last, 1]
        CPA[t, j] = CPA[t, last]
        TS[t, 3] = last
        b1, b2 = _critical(t, TS, CP)
        _shift(unique, a1, a2, b1, b2)
        if was and not (TS[t, 0] > 0 or TS[t, 2] > 0):
            counters[0] += 1


@njit(cache=True)
def uncovered_of(nodes, V, S, mark):
    """The uncovered targets among the targets of ``nodes`` (each once; ``mark`` is a scratch
    ``(T,)`` bool array left all false)."""
    cand_n_ptr, cand_n_tgt, cand_p_ptr, cand_p_tgt = V[0], V[1], V[2], V[3]
    TS = S[1]
    total = 0
    for v in nodes:
        total += cand_n_ptr[v + 1] - cand_n_ptr[v] + cand_p_ptr[v + 1] - cand_p_ptr[v]
    out = np.empty(total, dtype=np.int64)
    n = 0
    for v in nodes:
        for idx in range(cand_n_ptr[v], cand_n_ptr[v + 1]):
            t = cand_n_tgt[idx]
            if not mark[t] and TS[t, 0] == 0 and TS[t, 2] == 0:
                mark[t] = True
                out[n] = t
                n += 1
        for idx in range(cand_p_ptr[v], cand_p_ptr[v + 1]):
            t = cand_p_tgt[idx]
            if not mark[t] and TS[t, 0] == 0 and TS[t, 2] == 0:
                mark[t] = True
                out[n] = t
                n += 1
    for i in range(n):
        mark[out[i]] = False
    return out[:n]


@njit(cache=True)
def still_uncovered(U, S):
    """The targets of ``U`` that are still uncovered."""
    TS = S[1]
    keep = np.empty(U.size, dtype=np.int64)
    n = 0
    for t in U:
        if TS[t, 0] == 0 and TS[t, 2] == 0:
            keep[n] = t
            n += 1
    return keep[:n]


@njit(cache=True)
def gains(U, V, S, opp, gc, gp, mark):
    """What each unchosen viewpoint would add for the uncovered targets ``U``.

    Returns ``(cands, cover, partial)``: the viewpoints that see some target of ``U``, how many
    of ``U`` each would cover (a normal view, or a partial view opposite to a chosen partial
    viewer), and how many it would only see partially.  ``gc``, ``gp`` (``(K,)`` int) and
    ``mark`` (``(K,)`` bool) are scratch arrays, left zero.
    """
    tgt_n_ptr, tgt_p_ptr = V[5], V[7]
    total = 0
    for t in U:
        total += tgt_n_ptr[t + 1] - tgt_n_ptr[t] + tgt_p_ptr[t + 1] - tgt_p_ptr[t]
    touched = np.empty(total, dtype=np.int64)
    n = _fill_gains(U, V, S, opp, gc, gp, mark, touched)
    cands = touched[:n].copy()
    cover = np.empty(n, dtype=np.int64)
    part = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cands[i]
        cover[i] = gc[c]
        part[i] = gp[c]
        gc[c] = 0
        gp[c] = 0
        mark[c] = False
    return cands, cover, part




# ============================================================================================
# 2. The giant tour

#: An improvement smaller than this (metres) is not one.
EPS = 1e-7


@njit(cache=True)
def dist(a, b, D):
    """Cost of the tour edge ``a → b``."""
    K, m, slot, R = D
    if a < K:
        if b < K:
            if a == b:
                return 0.0
            sa = slot[a]
            sb = slot[b]
            if sa >= 0 and (sb < 0 or a < b):
                return R[sa, b]
            return R[sb, a]
        return R[m + b - K, a]
    if b < K:
        return R[a - K, b]
    return 0.0


@njit(cache=True)
def tour_cost(tour, D):
    total = 0.0
    L = tour.size
    for i in range(L):
        total += dist(tour[i], tour[(i + 1) % L], D)
    return total


@njit(cache=True)
def insertion_costs(tour, cands, D):
    """Cheapest insertion of each candidate: ``(cost, position)`` — insert before position
    (``tour.size``: at the end)."""
    L = tour.size
    edge = np.empty(L)
    for i in range(L):
        edge[i] = dist(tour[i], tour[(i + 1) % L], D)
    cost = np.full(cands.size, np.inf)
    pos = np.full(cands.size, -1, dtype=np.int64)
    for ci in range(cands.size):
        c = cands[ci]
        best = np.inf
        bp = -1
        for i in range(L):
            delta = dist(tour[i], c, D) + dist(c, tour[(i + 1) % L], D) - edge[i]
            if delta < best:
                best = delta
                bp = i + 1
        cost[ci] = best
        pos[ci] = bp
    return cost, pos


@njit(cache=True)
def removal_savings(tour, D):
    """For each position, what removing its node saves (``-inf`` for separators)."""
    K = D[0]
    L = tour.size
    out = np.full(L, -np.inf)
    for i in range(1, L):
        v = tour[i]
        if v >= K:
            continue
        p = tour[i - 1]
        n = tour[(i + 1) % L]
        out[i] = dist(p, v, D) + dist(v, n, D) - dist(p, n, D)
    return out


@njit(cache=True)
def _sep_correction(tour, pos, lo, hi, D, m):
    """Change of the internal edges of ``tour[lo..hi]`` when reversed (only separator edges
    differ by direction)."""
    K = D[0]
    corr = 0.0
    for u in range(m):
        p = pos[K + u]
        if p < lo or p > hi:
            continue
        s = K + u
        if p - 1 >= lo:
            x = tour[p - 1]
            corr += dist(s, x, D) - dist(x, s, D)
        if p + 1 <= hi:
            y = tour[p + 1]
            corr += dist(y, s, D) - dist(s, y, D)
    return corr


#: Separator modes of the local search: every edge symmetric; some separator edges differ
#: by direction (start positions: a reversal across a separator is corrected for it); the
#: separators' order is fixed (sorties that return: the edge into separator ``u + 1`` is
#: the return of path ``u`` to its base, so no reversal may carry a separator).
SYMMETRIC, ASYMMETRIC, FIXED = 0, 1, 2


@njit(cache=True)
def _holds_separator(pos, lo, hi, K, m):
    for u in range(m):
        p = pos[K + u]
        if lo <= p <= hi:
            return True
    return False


@njit(cache=True)
def _activate(active, tour, i):
    L = tour.size
    active[tour[(i - 1) % L]] = True
    active[tour[i % L]] = True
    active[tour[(i + 1) % L]] = True


@njit(cache=True)
def _best_move(tour, pos, i, D, m, mode, use_2opt, use_oropt, use_exchange):
    """The best improving move that involves the node at position ``i``.

    Returns ``(delta, kind, p, q, r)``: kind 0 none, 1 2-opt reversing ``tour[p..q]``, 2 or-opt
    moving ``tour[p..q]`` after position ``r`` (``r < 0``: reversed, after ``-r - 1``),
    3 exchange of positions ``p`` and ``q``.
    """
    K = D[0]
    L = tour.size
    best = -EPS
    kind, bp, bq, br = 0, 0, 0, 0
    if use_2opt:
        for x in (i - 1, i):
            if x < 0:
                x = L - 1
            for y in range(L):
                lo = min(x, y)
                hi = max(x, y)
                if hi - lo < 2:
                    continue
                # reverse tour[lo+1 .. hi]
                if mode == FIXED and _holds_separator(pos, lo + 1, hi, K, m):
                    continue
                a, b = tour[lo], tour[lo + 1]
                c, d = tour[hi], tour[(hi + 1) % L]
                delta = dist(a, c, D) + dist(b, d, D) - dist(a, b, D) - dist(c, d, D)
                if mode == ASYMMETRIC:
                    delta += _sep_correction(tour, pos, lo + 1, hi, D, m)
                if delta < best:
                    best = delta
                    kind, bp, bq = 1, lo + 1, hi
    if use_oropt:
        for s in range(1, 4):
            for p0 in (i, i - s + 1):
                p1 = p0 + s - 1
                if p0 < 1 or p1 > L - 1:
                    continue
                ok = True
                for k in range(p0, p1 + 1):
                    # A separator moves alone, and only where the separators' order is free:
                    # moving one hands a path's end to the neighbouring UAV (a path split or
                    # joined), which no move on viewpoints alone can do in one step.
                    if tour[k] >= K and (s > 1 or mode == FIXED):
                        ok = False
                if not ok:
                    continue
                s0, sl = tour[p0], tour[p1]
                prev, nxt = tour[p0 - 1], tour[(p1 + 1) % L]
                gain = dist(prev, s0, D) + dist(sl, nxt, D) - dist(prev, nxt, D)
                for j in range(L):
                    if p0 - 1 <= j <= p1:
                        continue
                    a, b = tour[j], tour[(j + 1) % L]
                    base = dist(a, b, D)
                    delta = dist(a, s0, D) + dist(sl, b, D) - base - gain
                    if delta < best:
                        best = delta
                        kind, bp, bq, br = 2, p0, p1, j
                    if s > 1:
                        delta = dist(a, sl, D) + dist(s0, b, D) - base - gain
                        if delta < best:
                            best = delta
                            kind, bp, bq, br = 2, p0, p1, -j - 1
                if p0 == i - s + 1 and s == 1:
                    break
    if use_exchange and i >= 1 and tour[i] < K:
        v = tour[i]
        pv, nv = tour[i - 1], tour[(i + 1) % L]
        for j in range(1, L):
            w = tour[j]
            if j == i or w >= K:
                continue
            pw, nw = tour[j - 1], tour[(j + 1) % L]
            if j == i + 1:
                old = dist(pv, v, D) + dist(v, w, D) + dist(w, nw, D)
                new = dist(pv, w, D) + dist(w, v, D) + dist(v, nw, D)
            elif j == i - 1:
                old = dist(pw, w, D) + dist(w, v, D) + dist(v, nv, D)
                new = dist(pw, v, D) + dist(v, w, D) + dist(w, nv, D)
            else:
                old = dist(pv, v, D) + dist(v, nv, D) + dist(pw, w, D) + dist(w, nw, D)
                new = dist(pv, w, D) + dist(w, nv, D) + dist(pw, v, D) + dist(v, nw, D)
            delta = new - old
            if delta < best:
                best = delta
                kind, bp, bq = 3, min(i, j), max(i, j)
    return best, kind, bp, bq, br


@njit(cache=True)
def local_search(tour, active, D, m, mode, use_2opt, use_oropt, use_exchange, max_moves):
    """Improve ``tour`` in place (its length never changes) until no move involving an
    *active* node improves it; returns the number of moves made.  ``active`` (``(K + m,)``
    bool, by node) says where to look: the nodes next to the changes the caller made.  Each
    active node gets its best improving move; the nodes around a move become active."""
    L = tour.size
    pos = np.empty(active.size, dtype=np.int64)
    for i in range(L):
        pos[tour[i]] = i
    moves = 0
    busy = True
    while busy and moves < max_moves:
        busy = False
        for i in range(L):
            node = tour[i]
            if not active[node]:
                continue
            delta, kind, p, q, r = _best_move(tour, pos, i, D, m, mode, use_2opt, use_oropt,
                                              use_exchange)
            if kind == 0:
                active[node] = False
                continue
            busy = True
            moves += 1
            if kind == 1:
                _activate(active, tour, p - 1)
                _activate(active, tour, q)
                lo, hi = p, q
                while lo < hi:
                    t = tour[lo]
                    tour[lo] = tour[hi]
                    tour[hi] = t
                    lo += 1
                    hi -= 1
                for k in range(p, q + 1):
                    pos[tour[k]] = k
            elif kind == 2:
                rev = r < 0
                j = -r - 1 if rev else r
                _activate(active, tour, p - 1)
                _activate(active, tour, q + 1)
                _activate(active, tour, j)
                _activate(active, tour, j + 1)
                # element loops, not slice copies: those compile numba's shape-mismatch
                # message (seconds on a first run) for checks these ranges never fail
                s = q - p + 1
                seg = np.empty(s, dtype=tour.dtype)
                for k in range(s):
                    seg[k] = tour[q - k] if rev else tour[p + k]
                rest = np.empty(L - s, dtype=tour.dtype)
                for k in range(p):
                    rest[k] = tour[k]
                for k in range(q + 1, L):
                    rest[k - s] = tour[k]
                jj = j if j < p else j - s
                for k in range(jj + 1):
                    tour[k] = rest[k]
                for k in range(s):
                    tour[jj + 1 + k] = seg[k]
                for k in range(jj + 1, L - s):
                    tour[k + s] = rest[k]
                for k in range(L):
                    pos[tour[k]] = k
            else:
                _activate(active, tour, p)
                _activate(active, tour, q)
                t = tour[p]
                tour[p] = tour[q]
                tour[q] = t
                pos[tour[p]] = p
                pos[tour[q]] = q
            if moves >= max_moves:
                break
    for i in range(active.size):
        active[i] = False
    return moves


@njit(cache=True)
def paths_of(tour, K, m):
    """Each UAV's viewpoints in order, as (flat viewpoints, offsets by UAV)."""
    L = tour.size
    counts = np.zeros(m, dtype=np.int64)
    u = 0
    for i in range(L):
        a = tour[i]
        if a >= K:
            u = a - K
        else:
            counts[u] += 1
    offs = np.zeros(m + 1, dtype=np.int64)
    for u in range(m):
        offs[u + 1] = offs[u] + counts[u]
    fill = offs[:m].copy()
    flat = np.empty(offs[m], dtype=np.int64)
    for i in range(L):
        a = tour[i]
        if a >= K:
            u = a - K
        else:
            flat[fill[u]] = a
            fill[u] += 1
    return flat, offs




# ============================================================================================
# 3. The phases of an iteration

#: Destroy kinds.
RANDOM, RELATED, WORST, SEGMENT, OVERLAP, SWAP, MERGE = range(7)
#: Recreate outcomes.
DONE, NEED_ROW, INFEASIBLE, FULL = range(4)
#: Metres added to an insertion cost before dividing a gain by it (a free insertion wins).
FREE_COST = 1e-3


def stream(rng: np.random.Generator) -> np.ndarray:
    """A kernel's random stream, seeded from the search's generator."""
    return np.array([rng.integers(0, 2**63, dtype=np.int64)], dtype=np.uint64)


@njit(cache=True, inline="always")
def _draw(rand):
    """A uniform in ``[0, 1)`` from the SplitMix64 stream ``rand`` (advanced)."""
    s = rand[0] + np.uint64(0x9E3779B97F4A7C15)
    rand[0] = s
    z = (s ^ (s >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def _before(a, b):
    """``a`` sorts strictly before ``b``: numpy's order for floats (NaN last)."""
    return a < b or (b != b and a == a)


@njit(cache=True)
def stable_order(keys):
    """``np.argsort(keys, kind="mergesort")``: the same permutation (a stable sort in numpy's
    order, so equal keys keep their index order), by a bottom-up merge of index runs.  numba's
    own mergesort took 6 s to compile on a first run, this a fraction of a second."""
    n = keys.size
    idx = np.arange(n)
    tmp = np.empty(n, dtype=np.int64)
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i, j, k = lo, mid, lo
            while i < mid and j < hi:
                if _before(keys[idx[j]], keys[idx[i]]):  # only a strictly smaller key jumps
                    tmp[k] = idx[j]
                    j += 1
                else:
                    tmp[k] = idx[i]
                    i += 1
                k += 1
            while i < mid:
                tmp[k] = idx[i]
                i += 1
                k += 1
            while j < hi:
                tmp[k] = idx[j]
                j += 1
                k += 1
        idx, tmp = tmp, idx
        width *= 2
    return idx


@njit(cache=True)
def _activate_around(tour, i, active):
    L = tour.size
    if L == 0:
        return
    active[tour[(i - 1) % L]] = True
    active[tour[i % L]] = True
    active[tour[(i + 1) % L]] = True


@njit(cache=True)
def remove_nodes(tour, nodes, V, S, opp, active):
    """The tour without ``nodes`` (viewpoints), their coverage removed, their neighbours
    active."""
    chosen = S[0]
    L = tour.size
    gone = np.zeros(L, dtype=np.bool_)
    for v in nodes:
        for i in range(L):
            if tour[i] == v:
                gone[i] = True
    n_keep = 0
    for i in range(L):
        if not gone[i]:
            n_keep += 1
        else:
            p = (i - 1) % L
            q = (i + 1) % L
            if not gone[p]:
                active[tour[p]] = True
            if not gone[q]:
                active[tour[q]] = True
    out = np.empty(n_keep, dtype=tour.dtype)
    j = 0
    for i in range(L):
        if not gone[i]:
            out[j] = tour[i]
            j += 1
    for v in nodes:
        if chosen[v]:
            remove_viewpoint(v, V, S, opp)
    return out


@njit(cache=True)
def insert_node(tour, v, position, V, S, opp, active):
    """The tour with ``v`` before ``position``; ``None``-like empty array when the coverage
    lists are full (nothing changed then)."""
    if not add_viewpoint(v, V, S, opp):
        return tour, False
    L = tour.size
    if not 0 <= position <= L:
        raise IndexError("insertion position outside the tour")
    out = np.empty(L + 1, dtype=tour.dtype)
    for k in range(position):  # element loops: see local_search
        out[k] = tour[k]
    out[position] = v
    for k in range(position, L):
        out[k + 1] = tour[k]
    _activate_around(out, position, active)
    return out, True


@njit(cache=True)
def destroy(kind, tour, q, rand, V, S, D, opp, k, active, tmark):
    """Remove about ``q`` viewpoints chosen by ``kind`` (see :mod:`operators`); returns the
    new tour, the removed viewpoints and the targets that became uncovered."""
    K, slot, R = D[0], D[2], D[3]
    L = tour.size
    n = 0
    for i in range(L):
        if tour[i] < K:
            n += 1
    where = np.empty(n, dtype=np.int64)
    j = 0
    for i in range(L):
        if tour[i] < K:
            where[j] = i
            j += 1
    nodes = tour[where]
    q = min(q, n)
    if q <= 0:
        return tour, nodes[:0], np.zeros(0, dtype=np.int64)
    picked = np.empty(q, dtype=np.int64)
    m = 0
    if kind == RANDOM or kind == SWAP:
        if kind == SWAP:
            q = 1
        pool = nodes.copy()
        for s in range(q):
            r = s + int(_draw(rand) * (n - s))
            pool[s], pool[r] = pool[r], pool[s]
            picked[m] = pool[s]
            m += 1
    elif kind == RELATED or kind == MERGE:
        seed = nodes[int(_draw(rand) * n)]
        row = R[slot[seed]]
        d = np.empty(n)
        for i in range(n):
            d[i] = -1.0 if nodes[i] == seed else row[nodes[i]]
        order = stable_order(d)
        if kind == RELATED:
            for i in range(q):
                picked[m] = nodes[order[i]]
                m += 1
        else:
            picked[m] = seed
            m += 1
            near = min(k, n - 1)
            if near > 0:
                picked[m] = nodes[order[1 + int(_draw(rand) * near)]]
                m += 1
    elif kind == WORST:
        save = removal_savings(tour, D)[where]
        order = stable_order(-save)
        left = list(order)
        for _ in range(q):
            u = _draw(rand)
            r = int(len(left) * u * u * u)
            picked[m] = nodes[left.pop(r)]
            m += 1
    elif kind == SEGMENT:
        i0 = int(_draw(rand) * n)
        start = where[i0]
        i = start
        while i < L and tour[i] < K and m < q:
            picked[m] = tour[i]
            m += 1
            i += 1
        i = start - 1
        while m < q and i >= 1 and tour[i] < K:
            picked[m] = tour[i]
            m += 1
            i -= 1
    else:  # OVERLAP
        seed = nodes[int(_draw(rand) * n)]
        cand_n_ptr, cand_n_tgt, cand_p_ptr, cand_p_tgt = V[0], V[1], V[2], V[3]
        for idx in range(cand_n_ptr[seed], cand_n_ptr[seed + 1]):
            tmark[cand_n_tgt[idx]] = True
        for idx in range(cand_p_ptr[seed], cand_p_ptr[seed + 1]):
            tmark[cand_p_tgt[idx]] = True
        shared = np.zeros(n)
        for i in range(n):
            v = nodes[i]
            if v == seed:
                shared[i] = -1e18
                continue
            c = 0
            for idx in range(cand_n_ptr[v], cand_n_ptr[v + 1]):
                if tmark[cand_n_tgt[idx]]:
                    c += 1
            for idx in range(cand_p_ptr[v], cand_p_ptr[v + 1]):
                if tmark[cand_p_tgt[idx]]:
                    c += 1
            shared[i] = c
        for idx in range(cand_n_ptr[seed], cand_n_ptr[seed + 1]):
            tmark[cand_n_tgt[idx]] = False
        for idx in range(cand_p_ptr[seed], cand_p_ptr[seed + 1]):
            tmark[cand_p_tgt[idx]] = False
        order = stable_order(-shared)
        picked[m] = seed
        m += 1
        for i in range(q - 1):
            picked[m] = nodes[order[i]]
            m += 1
    picked = picked[:m]
    out = remove_nodes(tour, picked, V, S, opp, active)
    return out, picked, uncovered_of(picked, V, S, tmark)


@njit(cache=True)
def _fill_gains(U, V, S, opp, gc, gp, kmark, touched):
    """Gains of the unchosen viewers of the uncovered targets of ``U`` into the scratch
    arrays; returns how many viewpoints were touched (listed in ``touched``)."""
    tgt_n_ptr, tgt_n_cand, tgt_p_ptr, tgt_p_cand, tgt_p_az = V[5], V[6], V[7], V[8], V[9]
    chosen, TS, CPA = S[0], S[1], S[3]
    n = 0
    for t in U:
        if TS[t, 0] > 0 or TS[t, 2] > 0:
            continue
        for idx in range(tgt_n_ptr[t], tgt_n_ptr[t + 1]):
            c = tgt_n_cand[idx]
            if chosen[c]:
                continue
            if not kmark[c]:
                kmark[c] = True
                touched[n] = c
                n += 1
            gc[c] += 1
        for idx in range(tgt_p_ptr[t], tgt_p_ptr[t + 1]):
            c = tgt_p_cand[idx]
            if chosen[c]:
                continue
            if not kmark[c]:
                kmark[c] = True
                touched[n] = c
                n += 1
            az = tgt_p_az[idx]
            done = False
            for j in range(TS[t, 3]):
                if opposite(az, CPA[t, j], opp):
                    done = True
                    break
            if done:
                gc[c] += 1
            else:
                gp[c] += 1
    return n


@njit(cache=True)
def _full_insertion(tour, c, D):
    """Cheapest insertion of ``c``: ``(cost, a, b)``, the edge ``a → b`` it breaks."""
    L = tour.size
    best = np.inf
    ba, bb = -1, -1
    for i in range(L):
        a = tour[i]
        b = tour[(i + 1) % L]
        delta = dist(a, c, D) + dist(c, b, D) - dist(a, b, D)
        if delta < best:
            best = delta
            ba, bb = a, b
    return best, ba, bb


@njit(cache=True)
def _cached_insertion(tour, cands, D, IC, ICC, log, step):
    """Cheapest insertion of each candidate, from what the earlier steps of this repair knew:
    ``IC[c] = (edge from, edge to, step evaluated)`` and ``ICC[c]`` its cost; ``log[s]`` the
    insertion of step ``s`` (``a``, new node, ``b``).  A candidate whose edge was broken since
    is evaluated again in full, the others check the new edges only."""
    cost = np.empty(cands.size)
    for ci in range(cands.size):
        c = cands[ci]
        fresh = IC[c, 2] < 0
        if not fresh:
            for s in range(IC[c, 2], step):
                a, x, b = log[s, 0], log[s, 1], log[s, 2]
                if IC[c, 0] == a and IC[c, 1] == b:
                    fresh = True
                    break
                for e0, e1 in ((a, x), (x, b)):
                    delta = dist(e0, c, D) + dist(c, e1, D) - dist(e0, e1, D)
                    if delta < ICC[c]:
                        ICC[c] = delta
                        IC[c, 0] = e0
                        IC[c, 1] = e1
        if fresh:
            ICC[c], IC[c, 0], IC[c, 1] = _full_insertion(tour, c, D)
        IC[c, 2] = step
        cost[ci] = ICC[c]
    return cost


@njit(cache=True)
def _position_of(tour, a):
    for i in range(tour.size):
        if tour[i] == a:
            return i + 1
    return -1


@njit(cache=True)
def _live(cands, gc, gp, weight):
    """The candidates that add something, and their gains ``cover + weight * partial``; when
    none does (``weight`` 0 and only partial views left), those with partial views, by their
    count."""
    nc = cands.size
    out = np.empty(nc, dtype=np.int64)
    gain = np.empty(nc)
    n = 0
    for ci in range(nc):
        c = cands[ci]
        g = gc[c] + weight * gp[c]
        if g > 0:
            out[n] = c
            gain[n] = g
            n += 1
    if n == 0:
        for ci in range(nc):
            c = cands[ci]
            if gp[c] > 0:
                out[n] = c
                gain[n] = gp[c]
                n += 1
    return out[:n], gain[:n]


@njit(cache=True)
def _scores(cands, gain, cost, gc, power, noise, single, n_left, rand):
    """``gain**power / (cost + FREE_COST)`` per candidate (``-inf`` where it cannot be
    inserted), times ``1 ± noise``; and with ``single`` the cheapest that covers all
    ``n_left`` targets (``-1`` if none)."""
    nc = cands.size
    score = np.full(nc, -np.inf)
    full_best, full_pick = np.inf, -1
    for ci in range(nc):
        best = cost[ci]
        if not np.isfinite(best):
            continue
        if best < 0.0:
            best = 0.0
        g = gain[ci]
        if power == 1.0:
            w = g
        elif power == 2.0:
            w = g * g
        elif power == 0.5:
            w = np.sqrt(g)
        else:
            w = g**power
        sc = w / (best + FREE_COST)
        if noise > 0:
            sc *= 1.0 + noise * (2.0 * _draw(rand) - 1.0)
        score[ci] = sc
        if single and gc[cands[ci]] == n_left and best < full_best:
            full_best, full_pick = best, ci
    return score, full_pick


@njit(cache=True)
def _completes(t, az, x, CP, CPA, TS, opp):
    """Whether a partial view at azimuth ``az`` is opposite to a chosen partial viewer of
    ``t`` other than ``x``."""
    for j in range(TS[t, 3]):
        if CP[t, j, 0] != x and opposite(az, CPA[t, j], opp):
            return True
    return False


@njit(cache=True)
def _drop_target(t, x, V, S, opp, gc, gp):
    """Target ``t`` just became covered (by ``x``): its viewers gain nothing from it now."""
    tgt_n_ptr, tgt_n_cand, tgt_p_ptr, tgt_p_cand, tgt_p_az = V[5], V[6], V[7], V[8], V[9]
    chosen, TS, CP, CPA = S[0], S[1], S[2], S[3]
    for idx in range(tgt_n_ptr[t], tgt_n_ptr[t + 1]):
        c = tgt_n_cand[idx]
        if not chosen[c]:
            gc[c] -= 1
    for idx in range(tgt_p_ptr[t], tgt_p_ptr[t + 1]):
        c = tgt_p_cand[idx]
        if not chosen[c]:
            if _completes(t, tgt_p_az[idx], x, CP, CPA, TS, opp):
                gc[c] -= 1
            else:
                gp[c] -= 1


@njit(cache=True)
def _gains_after_insert(x, V, S, opp, gc, gp, umark):
    """Update the gains (over the targets marked in ``umark``, the uncovered ones) after
    viewpoint ``x`` was chosen: what it covered counts for nobody now, and partial views
    opposite to its own partial views now complete their targets."""
    cand_n_ptr, cand_n_tgt, cand_p_ptr, cand_p_tgt, cand_p_az = V[0], V[1], V[2], V[3], V[4]
    tgt_p_ptr, tgt_p_cand, tgt_p_az = V[7], V[8], V[9]
    chosen, TS, CP, CPA = S[0], S[1], S[2], S[3]
    for idx in range(cand_n_ptr[x], cand_n_ptr[x + 1]):
        t = cand_n_tgt[idx]
        if umark[t]:
            umark[t] = False
            _drop_target(t, x, V, S, opp, gc, gp)
    for idx in range(cand_p_ptr[x], cand_p_ptr[x + 1]):
        t = cand_p_tgt[idx]
        if not umark[t]:
            continue
        if TS[t, 0] > 0 or TS[t, 2] > 0:
            umark[t] = False
            _drop_target(t, x, V, S, opp, gc, gp)
            continue
        ax = cand_p_az[idx]
        for j in range(tgt_p_ptr[t], tgt_p_ptr[t + 1]):
            c = tgt_p_cand[j]
            if chosen[c]:
                continue
            az = tgt_p_az[j]
            if opposite(az, ax, opp) and not _completes(t, az, x, CP, CPA, TS, opp):
                gp[c] -= 1
                gc[c] += 1
    gc[x] = 0
    gp[x] = 0


@njit(cache=True)
def _pick(score, blink, rand):
    """The best score, each best in turn passed over with probability ``blink`` while others
    are left; ``-1`` when none is finite."""
    nc = score.size
    while True:
        best_score = -np.inf
        pick = -1
        for ci in range(nc):
            if score[ci] > best_score:
                best_score = score[ci]
                pick = ci
        if pick < 0 or not (blink > 0 and _draw(rand) < blink):
            return pick
        for ci in range(nc):
            if ci != pick and score[ci] > -np.inf:
                score[pick] = -np.inf
                break
        else:
            return pick


@njit(cache=True)
def _reset(touched, nt, gc, gp, kmark, U, umark):
    for i in range(nt):
        c = touched[i]
        gc[c] = 0
        gp[c] = 0
        kmark[c] = False
    for t in U:
        umark[t] = False


@njit(cache=True)
def recreate(tour, U, V, S, D, opp, weight, power, noise, blink, single, by_target, rand,
             active, gc, gp, kmark, touched, umark):
    """Cover ``U`` again by cheapest insertions, best ``gain**power / cost`` first (see
    :meth:`Plan.recreate`).  Returns ``(tour, U, outcome, candidate, position)``: ``DONE``;
    ``NEED_ROW`` — the chosen candidate has no distance row yet: the caller gets it, inserts
    it at ``position`` and calls again; ``INFEASIBLE`` — nothing can cover what is left;
    ``FULL`` — a coverage list must grow first.

    The gains are counted once over ``U`` and then kept up to date after each insertion
    (:func:`_gains_after_insert`); insertion costs likewise (:func:`_cached_insertion`).
    ``gc``, ``gp``, ``kmark``, ``touched`` (``(K,)``) and ``umark`` (``(T,)``) are scratch
    arrays, left clear."""
    K, slot = D[0], D[2]
    tgt_n_ptr, tgt_n_cand, tgt_p_ptr, tgt_p_cand = V[5], V[6], V[7], V[8]
    U = still_uncovered(U, S)
    if U.size == 0:
        return tour, U, DONE, -1, -1
    nt = _fill_gains(U, V, S, opp, gc, gp, kmark, touched)
    for t in U:
        umark[t] = True
    IC = np.full((K, 3), -1, dtype=np.int64)
    ICC = np.full(K, np.inf)
    log = np.empty((16, 3), dtype=np.int64)
    step = np.int64(0)  # not the constant 0: numba would compile _cached_insertion for it too
    while U.size > 0:
        # the candidates to weigh: all touched, or the viewers of one random target
        cands = touched[:nt]
        if by_target:
            t = U[int(_draw(rand) * U.size)]
            sel = np.empty(nt, dtype=np.int64)
            ns = 0
            for idx in range(tgt_n_ptr[t], tgt_n_ptr[t + 1]):
                c = tgt_n_cand[idx]
                if kmark[c]:
                    sel[ns] = c
                    ns += 1
            for idx in range(tgt_p_ptr[t], tgt_p_ptr[t + 1]):
                c = tgt_p_cand[idx]
                if kmark[c]:
                    sel[ns] = c
                    ns += 1
            if ns > 0:
                cands = sel[:ns]
        cands, gain = _live(cands, gc, gp, weight)
        cost = _cached_insertion(tour, cands, D, IC, ICC, log, step)
        score, full_pick = _scores(cands, gain, cost, gc, power, noise, single, U.size, rand)
        pick = full_pick if full_pick >= 0 else _pick(score, blink, rand)
        if pick < 0:
            _reset(touched, nt, gc, gp, kmark, U, umark)
            return tour, U, INFEASIBLE, -1, -1
        c = cands[pick]
        pick_pos = _position_of(tour, IC[c, 0])
        if slot[c] < 0:
            _reset(touched, nt, gc, gp, kmark, U, umark)
            return tour, U, NEED_ROW, c, pick_pos
        tour, ok = insert_node(tour, c, pick_pos, V, S, opp, active)
        if not ok:
            _reset(touched, nt, gc, gp, kmark, U, umark)
            return tour, U, FULL, c, pick_pos
        _gains_after_insert(c, V, S, opp, gc, gp, umark)
        if step == log.shape[0]:
            grown = np.empty((2 * step, 3), dtype=np.int64)
            for k in range(step):  # element loops: see local_search
                grown[k, 0], grown[k, 1], grown[k, 2] = log[k, 0], log[k, 1], log[k, 2]
            log = grown
        log[step, 0] = IC[c, 0]
        log[step, 1] = c
        log[step, 2] = IC[c, 1]
        step += 1
        U = still_uncovered(U, S)
    _reset(touched, nt, gc, gp, kmark, U, umark)
    return tour, U, DONE, -1, -1


@njit(cache=True)
def drop_redundant(tour, V, S, D, opp, active):
    """Remove redundant viewpoints, the one whose removal saves most first, until none is
    left; returns the tour and how many were dropped."""
    K = D[0]
    unique = S[4]
    dropped = 0
    one = np.empty(1, dtype=np.int64)
    while True:
        save = removal_savings(tour, D)
        best = -np.inf
        bi = -1
        for i in range(1, tour.size):
            v = tour[i]
            if v < K and unique[v] == 0 and save[i] > best:
                best = save[i]
                bi = i
        if bi < 0:
            return tour, dropped
        one[0] = tour[bi]
        tour = remove_nodes(tour, one, V, S, opp, active)
        dropped += 1


@njit(cache=True)
def finish(tour, V, S, D, opp, active, m, mode, max_moves):
    """Drop the redundant viewpoints, then local search; returns the tour and its cost."""
    tour, _ = drop_redundant(tour, V, S, D, opp, active)
    if tour.size >= 3:
        # every move kind: a run-time flag, not the constant True, which would make numba
        # compile local_search a second time for literal arguments (with max_moves <= 0 it
        # moves nothing either way)
        every = max_moves > 0
        local_search(tour, active, D, m, mode, every, every, every, max_moves)
    else:
        active[:] = False
    return tour, tour_cost(tour, D)


@njit(cache=True)
def transfer(tour, D, comp, m):
    """Join the two paths of one component whose ends are closest, end to end (either one
    reversed), and split the longest edge of any path, when the edge is longer than the join;
    with an idle UAV only the split.  Free take-offs and landings only (``SYMMETRIC``: every
    separator edge costs 0).  Returns ``(tour, changed)``; the viewpoints stay."""
    K = D[0]
    flat, offs = paths_of(tour, K, m)
    idle = -1
    for u in range(m):
        if offs[u + 1] == offs[u]:
            idle = u
            break
    ju, jv, a_last, b_first, join_cost = -1, -1, True, True, 0.0
    if idle < 0:
        join_cost = np.inf
        for u in range(m):
            s_u, e_u = flat[offs[u]], flat[offs[u + 1] - 1]
            for v in range(u + 1, m):
                s_v, e_v = flat[offs[v]], flat[offs[v + 1] - 1]
                if comp[s_u] != comp[s_v]:
                    continue
                for ai in range(2):
                    a = e_u if ai == 0 else s_u
                    for bi in range(2):
                        b = s_v if bi == 0 else e_v
                        c = dist(a, b, D)
                        if c < join_cost:
                            join_cost, ju, jv, a_last, b_first = c, u, v, ai == 0, bi == 0
        if ju < 0:
            return tour, False
        idle = jv
    # The paths after the join (path jv empty, path ju = ju then jv), as flat2/offs2.
    flat2 = np.empty(flat.size, dtype=np.int64)
    offs2 = np.zeros(m + 1, dtype=np.int64)
    n = 0
    for w in range(m):
        if w == ju:
            for i in range(offs[ju + 1] - offs[ju]):
                flat2[n] = flat[offs[ju] + i] if a_last else flat[offs[ju + 1] - 1 - i]
                n += 1
            for i in range(offs[jv + 1] - offs[jv]):
                flat2[n] = flat[offs[jv] + i] if b_first else flat[offs[jv + 1] - 1 - i]
                n += 1
        elif w != jv:
            for i in range(offs[w], offs[w + 1]):
                flat2[n] = flat[i]
                n += 1
        offs2[w + 1] = n
    su, si, gain = -1, -1, 0.0
    for w in range(m):
        for i in range(offs2[w], offs2[w + 1] - 1):
            e = dist(flat2[i], flat2[i + 1], D)
            if e > gain:
                su, si, gain = w, i, e
    if su < 0 or gain - join_cost <= EPS * max(1.0, gain):
        return tour, False
    out = np.empty(tour.size, dtype=np.int64)
    n = 0
    for w in range(m):
        out[n] = K + w
        n += 1
        if w == su:
            lo, hi = offs2[w], si + 1
        elif w == idle:
            lo, hi = si + 1, offs2[su + 1]
        else:
            lo, hi = offs2[w], offs2[w + 1]
        for i in range(lo, hi):
            out[n] = flat2[i]
            n += 1
    return out, True


@njit(cache=True)
def set_chosen(target, V, S, opp):
    """Make the chosen set equal ``target``; ``False`` when a coverage list must grow first
    (call again after growing)."""
    chosen = S[0]
    for v in range(chosen.size):
        if chosen[v] and not target[v]:
            remove_viewpoint(v, V, S, opp)
    for v in range(chosen.size):
        if target[v] and not chosen[v]:
            if not add_viewpoint(v, V, S, opp):
                return False
    return True


@njit(cache=True)
def exchange_delta(tour, out, V, S, D, opp, gc, gp, kmark, touched, tmark):
    """What replacing the viewpoints ``out`` of the tour by the one candidate outside the plan
    that covers all they alone cover would change: ``(delta, candidate, position)``, the
    position in the tour without ``out``; candidate ``-1`` with the plain saving when they
    were redundant, or ``inf`` when no single candidate covers it all.  The plan is left as it
    was."""
    chosen = S[0]
    L = tour.size
    keep = np.ones(L, dtype=np.bool_)
    for i in range(L):
        for v in out:
            if tour[i] == v:
                keep[i] = False
    rest = tour[keep]
    saving = tour_cost(tour, D) - tour_cost(rest, D)
    for v in out:
        remove_viewpoint(v, V, S, opp)
    U = uncovered_of(out, V, S, tmark)
    delta, cand, pos = -saving, -1, -1
    if U.size > 0:
        delta = np.inf
        for v in out:  # not themselves
            chosen[v] = True
        nt = _fill_gains(U, V, S, opp, gc, gp, kmark, touched)
        for v in out:
            chosen[v] = False
        n_full = 0
        full = np.empty(nt, dtype=np.int64)
        for i in range(nt):
            c = touched[i]
            if gc[c] == U.size:
                full[n_full] = c
                n_full += 1
            gc[c] = 0
            gp[c] = 0
            kmark[c] = False
        if n_full > 0:
            cost, posn = insertion_costs(rest, full[:n_full], D)
            for i in range(n_full):
                if cost[i] - saving < delta:
                    delta = cost[i] - saving
                    cand = full[i]
                    pos = posn[i]
    for v in out:
        add_viewpoint(v, V, S, opp)  # room: they were just removed
    return delta, cand, pos


# ============================================================================================
# 4. Sorties (:mod:`~solvers.alns_search.missions` explains them)


@njit(cache=True)
def split_kernel(to_len, to_time, climb, cum_len, cum_time, back_len, back_time, descent,
                 capture, turnaround, most, endurance, max_length, by_time, photo_prefix):
    """The best split of a route of ``n`` stops into at most ``most`` sorties.

    Sortie ``i..j`` (stops, inclusive) flies ``to_*[i]`` from its take-off point to stop
    ``i`` (climbing ``climb[i]`` seconds first), the legs ``cum_*[j] - cum_*[i]``, then
    ``back_*[j]`` to its landing point and ``descent[j]`` seconds down, plus ``capture`` per
    stop and the stops' photo seconds, ``photo_prefix[j + 1] - photo_prefix[i]``
    (``photo_prefix``: ``(n + 1,)`` prefix sums of the stops' photo seconds along the route,
    ``photo_prefix[0] == 0``; all 0 without a camera).  Returns ``(seconds, metres, ends)``: the
    UAV's time (turnarounds included) and length, and the first stop after each sortie
    (``ends[-1] == n``); ``seconds = inf`` when no split keeps the limits.  ``by_time``
    minimises seconds then metres, else the reverse.
    """
    n = to_len.size
    photos = photo_prefix
    INF = np.inf
    f1 = np.full((most + 1, n + 1), INF)
    f2 = np.full((most + 1, n + 1), INF)
    parent = np.full((most + 1, n + 1), -1, dtype=np.int64)
    f1[0, 0] = 0.0
    f2[0, 0] = 0.0
    for c in range(1, most + 1):
        extra = turnaround if c > 1 else 0.0
        for i in range(n):
            if f1[c - 1, i] == INF:
                continue
            for j in range(i, n):
                part_t = climb[i] + to_time[i] + cum_time[j] - cum_time[i] \
                    + capture * (j - i + 1) + (photos[j + 1] - photos[i])
                part_l = to_len[i] + cum_len[j] - cum_len[i]
                if part_t > endurance or part_l > max_length:
                    break  # only grows with j
                t = part_t + back_time[j] + descent[j]
                ell = part_l + back_len[j]
                if t > endurance or ell > max_length:
                    continue
                if by_time:
                    a = f1[c - 1, i] + t + extra
                    b = f2[c - 1, i] + ell
                else:
                    a = f1[c - 1, i] + ell
                    b = f2[c - 1, i] + t + extra
                if a < f1[c, j + 1] or (a == f1[c, j + 1] and b < f2[c, j + 1]):
                    f1[c, j + 1] = a
                    f2[c, j + 1] = b
                    parent[c, j + 1] = i
    best_c = -1
    for c in range(1, most + 1):
        if f1[c, n] == INF:
            continue
        if best_c < 0 or f1[c, n] < f1[best_c, n] or (f1[c, n] == f1[best_c, n]
                                                      and f2[c, n] < f2[best_c, n]):
            best_c = c
    if best_c < 0:
        return INF, INF, np.zeros(0, dtype=np.int64)
    ends = np.empty(best_c, dtype=np.int64)
    j = n
    for c in range(best_c, 0, -1):
        ends[c - 1] = j
        j = parent[c, j]
    if by_time:
        return f1[best_c, n], f2[best_c, n], ends
    return f2[best_c, n], f1[best_c, n], ends


def split_signature():
    """``(split_kernel, argument types)`` as :meth:`Missions.split` calls it: eight float64
    arrays, then capture, turnaround, sorties, endurance, max_length, by_time and the photo
    seconds' prefix sums (a float64 array)."""
    return split_kernel, (*[nt.float64[::1]] * 8, nt.float64, nt.float64, nt.int64,
                          nt.float64, nt.float64, nt.boolean, nt.float64[::1])


# ============================================================================================
# 5. What a solve calls, compiled before its clock starts


def kernel_signatures(problem):
    """The ``(kernel, argument types)`` the search calls from Python, as its calls type them
    (:class:`tcover.solver.Kernels`): ``V``, ``S`` and ``D`` as the module docstring packs
    them, with the dtypes :mod:`~solvers.alns_search.model` and
    :mod:`~solvers.alns_search.state` give their arrays; with a fleet, the split into sorties
    (:func:`split_kernel`).  ``tests/test_compile.py`` checks
    that a solve after they are compiled compiles nothing."""
    i8, f8, b1 = nt.int64, nt.float64, nt.boolean
    I1, F1, B1, U1 = nt.int64[::1], nt.float64[::1], nt.boolean[::1], nt.uint64[::1]
    V = nt.Tuple((I1, I1, I1, I1, F1, I1, I1, I1, I1, F1))
    S = nt.Tuple((B1, nt.int64[:, ::1], nt.int64[:, :, ::1], nt.float64[:, ::1], I1, I1))
    D = nt.Tuple((i8, i8, I1, nt.float64[:, ::1]))
    yield add_viewpoint, (i8, V, S, f8)
    yield uncovered_of, (I1, V, S, B1)
    yield set_chosen, (B1, V, S, f8)
    yield remove_nodes, (I1, I1, V, S, f8, B1)
    yield insert_node, (I1, i8, i8, V, S, f8, B1)
    yield destroy, (i8, I1, i8, U1, V, S, D, f8, i8, B1, B1)
    yield recreate, (I1, I1, V, S, D, f8, f8, f8, f8, f8, b1, b1, U1, B1, I1, I1, B1, I1, B1)
    yield drop_redundant, (I1, V, S, D, f8, B1)
    yield local_search, (I1, B1, D, i8, i8, b1, b1, b1, i8)
    yield finish, (I1, V, S, D, f8, B1, i8, i8, i8)
    yield transfer, (I1, D, I1, i8)
    yield tour_cost, (I1, D)
    yield exchange_delta, (I1, I1, V, S, D, f8, I1, I1, B1, I1, B1)
    yield paths_of, (I1, i8, i8)
    if problem.missions:
        yield split_signature()


#: What the ``alns`` solver declares (``kernels``), and ``milp``, whose incumbents it finds.
KERNELS = Kernels("alns kernels", kernel_signatures)
