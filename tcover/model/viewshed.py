"""Exact viewsheds by an upper-envelope sweep, decided the way the R3 walk decides them.

:func:`tcover.model.los.segment_blocked` walks the grid lines between a viewpoint ``E`` and a target
``P`` one by one.  A viewshed asks that question for every target, and most of the work can be
shared: this module computes, per viewpoint, the exact horizon of every target in one pass over
the grid, and walks only the pairs whose horizon is too close to call.

**The geometry.**  Work in index units around ``E`` (``X = (x - ex)/dx``, ``Y = (y - ey)/dy``) and
split the plane into four sectors: right ``X > 0, |Y| <= X``, left (``X < 0``), top
``Y > 0, |X| < |Y|`` and bottom.  In the right sector the x-lines are the *major* lines and the
y-lines the *minor* ones; map every point with ``X > 0`` to

    ``u = Y / X``   (direction, ``-1 <= u <= 1`` in the sector),
    ``s = (z - ez) / X``   (slope of the sight line, measured against ``X``).

Along a ray from ``E`` the Chebyshev distance is ``X``, linear in the segment parameter ``t``, so
a crossing ``C`` of the segment ``E -> P`` blocks it exactly when ``s(C) > s(P)`` (R3: the terrain
strictly above the segment at a crossing strictly inside it).  The map ``(X, Y, z) -> (u, s)`` is
a central projection from ``E``, so it sends straight lines to straight lines: the terrain on a
major line (linear between its nodes, constant ``X``) becomes a polyline with a vertex per node,
and a minor edge between two nodes of consecutive major lines becomes a straight segment.

**The sweep.**  Major line ``m`` lies at ``X_m``.  The crossings of ``E -> P`` for a target ``P`` on
line ``m`` are exactly the network points with ``0 < X < X_m`` in ``P``'s direction, and none of
them lies in the last band ``X_{m-1} < X < X_m`` (a ray in the sector gains less than one minor
line per unit of ``X``).  So, with the *horizon* ``env_{m-1}(u)`` = the upper envelope of every
major line up to ``m - 1`` and every minor edge up to band ``m - 1``,

    ``P`` is blocked  ⇔  ``s(P) < env_{m-1}(u(P))``  (exactly, in real arithmetic).

The sweep keeps ``env`` as a piecewise-linear function of ``u`` on ``[-1, 1]`` and, line by line,
reads it at the line's nodes (the queries) and merges in the line's polyline and its band's minor
edges (a linear merge of two sorted piecewise-linear functions).  A minor edge is merged only
where it can rise above both major lines it joins; otherwise the major lines already dominate it.
Where the grid ends inside a sector the polyline is extended flat: no sight line to a target
inside the grid passes there.  The cost is linear in the number of nodes plus the horizon's
vertices, instead of the walk's crossings per pair.

**Exact decisions.**  The envelope is computed in floating point, and the walk makes its own
rounding errors, so a target is decided by the sweep only with a margin: visible when
``s(P) - env > slack``, hidden when ``s(P) - env < -slack``, and otherwise walked with
:func:`tcover.model.los.segment_blocked` itself — the decision then *is* the kernel's.  ``slack`` bounds,
with a safety factor, the height error of the walk's crossing arithmetic (``t`` and the row
coordinate amplified by the grid size, heights, the coordinate magnitudes) divided by the
smallest ``X`` the sweep uses, plus the sweep's own rounding.  A decision outside the slack is the
one both computations make, so every row equals the kernel's (and so the reference's) bit for
bit; the tests compare every row.

**Where the work goes.**  Most of a horizon is far above the line being merged (the ground in
the shadow of a ridge): the horizon's vertices are kept in groups of :data:`_GROUP` with each
group's lowest value, and a group that everything the line adds over its span stays below is
copied unchanged, its nodes hidden by that lowest value alone (or read exactly when close to
it).  Only the groups the line may rise into are merged vertex by vertex.  The targets on a
sector's first line (nothing lies between them and the viewpoint) and every pair the margin
leaves open are walked.

**What it takes.**  The sweep applies to a viewpoint inside the grid whose coordinates are, on
each axis, either exactly a node coordinate (``x == x0 + j*dx`` as the targets compute it) or at
least :data:`KAPPA` of a cell away from every grid line, in a frame whose coordinates are small
enough (in cells) for the walk's ``t`` to keep its end lines on their side of ``LOS_EPS``; other
viewpoints (and grids thinner than 2 nodes) are walked pair by pair, as before.  Sensor range
and cones are applied per pair with the walking kernel's arithmetic first; the farthest target
they let through bounds the sweep, and when the asked targets are few and near (their walks
shorter than a few times the area the sweep would cover) they are simply walked.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
from numba import njit

from tcover.model.los import segment_blocked

#: Unit roundoff of float64.
_EPS = 2.0**-53
#: Safety factor on the float error bound.
_SAFETY = 16.0
#: Decision codes of the sweep per node.
HIDDEN, VISIBLE, UNDECIDED = 0, 1, 2
#: Placeholder value of the horizon before any terrain is merged (below every slope).
_FLOOR = -1e300
#: A viewpoint off the grid lines must be at least this far (in cells) from every one of them
#: for the sweep to take it (closer, the walk's own arithmetic is too ill-conditioned to call).
KAPPA = 0.02
#: With a range or cones, the asked targets are walked instead of swept when the walks' total
#: length (cells) is below this many times the area the sweep would cover (nodes): a walk
#: stops at its first blocker, and a swept node costs a few crossings' worth.
_WALK_OR_SWEEP = 4.0


#: Horizon vertices per group: a group whose lowest value is above everything a line adds
#: there is copied as it is.
_GROUP = 12


@njit(cache=True)
def _node_u(w, wl, wr, diag_l, diag_r, gw, inv_x):
    """Direction ``u`` of node ``w`` of the current line (exactly -1 or 1 on the diagonals)."""
    if w == wl and diag_l:
        return -1.0
    if w == wr and diag_r:
        return 1.0
    u = (w - gw) * inv_x
    return min(max(u, -1.0), 1.0)


@njit(cache=True)
def _minor(Y, first, X, inv_x, inv_prev, xx, x_prev, s_l, s_w, s_r, p_l, p_w, p_r, inv_y_w,
           h_w, h_back, ez):
    """The minor edge of the current band that ends at a node: ``(kind, slope, u_end)`` with
    kind 1 (it rises above both major lines it joins, ``Y > 0``), 2 (the same, ``Y < 0``) or 0
    (the major lines dominate it).  ``s_l, s_w, s_r``: slopes of the node and its neighbours on
    this line, ``p_*`` on the previous line; ``h_w``, ``h_back``: heights of the node and of its
    neighbour behind it (first line only).  For the first line the edge starts on the
    viewpoint's side and is clipped at ``|u| = 1``; there is no previous line, so it counts
    wherever it rises above this line.  (Scalars only: array arguments would cost reference
    counting on every call.)"""
    if first:
        ay = abs(Y)
        if Y == 0.0 or not ay < X:
            return 0, 0.0, 0.0
        u_w = min(max(Y * inv_x, -1.0), 1.0)
        h_c = h_w + (ay - X) * (h_w - h_back)
        u_c = 1.0 if Y > 0 else -1.0
        if u_w == u_c:
            # |Y| < X by less than u_w's rounding (a viewpoint on its cell's diagonal): the
            # edge spans no representable u, and its values differ from the node's by a few
            # roundoffs of s_w and D / X -- far inside the slack.  The node's piece stands for it.
            return 0, 0.0, u_c
        sl_c = ((h_c - ez) / ay - s_w) / (u_c - u_w)
        if Y > 0 and sl_c > (s_r - s_w) * X:
            return 1, sl_c, u_c
        if Y < 0 and sl_c < (s_w - s_l) * X:
            return 2, sl_c, u_c
        return 0, sl_c, u_c
    sl_c = (p_w - s_w) * xx * inv_y_w
    u_c = Y * inv_prev
    if Y > 0.0:
        if (s_r - s_w) * X < sl_c and sl_c < (p_w - p_l) * x_prev:
            return 1, sl_c, u_c
    elif Y < 0.0:
        if (p_r - p_w) * x_prev < sl_c and sl_c < (s_w - s_l) * X:
            return 2, sl_c, u_c
    return 0, sl_c, u_c


@njit(cache=True)
def _sweep_sector(G, transposed, nminor, gm, gw, sign, strict, ez, slack, x_limit, dec,
                  BU, BS, BL, GMIN, PU, PV, PS, PQ, PI, SA, SB, inv_y, stats):
    """Sweep one sector, writing :data:`VISIBLE`/:data:`HIDDEN` into ``dec`` (flat node index of
    the original grid) for the targets it decides; the others keep their value.

    ``G[m, w]``: heights with the sector's major lines as rows (``transposed``: ``G`` is the
    grid's transpose, the x-sectors).  ``gm``, ``gw``: the viewpoint's index coordinates along the
    major and minor axes (exact integers on a grid line).  ``sign``: direction of the sweep along
    the major axis.  ``strict``: queries only ``|Y| < X`` (the y-sectors; ties belong to the
    x-sectors).  ``x_limit``: no line beyond this ``X`` is needed.  The remaining arrays are
    scratch space.  ``stats[1]``: the largest horizon (vertices) so far; ``stats[2]`` counts
    sectors given up (horizon buffer full: their remaining nodes stay undecided, so walked).

    Line by line, the horizon's vertices are taken in groups of :data:`_GROUP`; a group whose
    lowest value is above everything the line adds over its span (node slopes, and the minor
    edges that can rise above both lines they join) is copied unchanged and its nodes decided
    from its lowest value or, near it, from the exact horizon; any other group is merged with
    the line's pieces exactly.
    """
    nmajor = G.shape[0]
    cap = BU.shape[1] - 2 * _GROUP - 4
    cur = 0
    EU, ES, EL = BU[0], BS[0], BL[0]
    OU, OS, OL = BU[1], BS[1], BL[1]
    S, SP = SA, SB  # slopes of this line's and the previous line's nodes, index w + 1
    if sign > 0:
        m0 = int(math.floor(gm)) + 1
    else:
        m0 = int(math.ceil(gm)) - 1
    if m0 < 0 or m0 >= nmajor:
        return
    # The horizon starts empty: one segment at _FLOOR.
    K = 1
    EU[0] = -1.0
    ES[0] = _FLOOR
    EL[0] = 0.0
    EU[1] = 1.0
    GMIN[0] = _FLOOR
    last = nminor - 1
    m = m0
    x_prev = 0.0
    inv_prev = 0.0
    while 0 <= m < nmajor:
        X = sign * (m - gm)
        if X > x_limit:
            break
        inv_x = 1.0 / X
        first = m == m0
        xx = X * x_prev
        row = G[m]
        prow = G[m - sign] if first else row
        # Slopes of the nodes |Y| <= X + 1 (the next line's minor edges, the boundary), with
        # flat pads beyond the grid.
        sa = max(int(math.ceil(gw - X)) - 1, 0)
        sb = min(int(math.floor(gw + X)) + 1, last)
        for w in range(sa, sb + 1):
            S[w + 1] = (row[w] - ez) * inv_x
        if sa == 0:
            S[0] = S[1]
        if sb == last:
            S[last + 2] = S[last + 1]
        # In-sector nodes |w - gw| <= X (exact test, as the other sectors make it).
        wl = max(int(math.ceil(gw - X)), 0)
        while wl > 0 and abs((wl - 1) - gw) <= X:
            wl -= 1
        while wl <= last and wl - gw < 0 and abs(wl - gw) > X:
            wl += 1
        wr = min(int(math.floor(gw + X)), last)
        while wr < last and abs((wr + 1) - gw) <= X:
            wr += 1
        while wr >= 0 and wr - gw > 0 and abs(wr - gw) > X:
            wr -= 1
        diag_l = wl <= wr and (wl - gw) == -X
        diag_r = wl <= wr and (wr - gw) == X
        # The line's value at u = -1 when no node is there: on the edge across the diagonal,
        # or flat beyond the grid.
        v_left = 0.0
        sl_left0 = 0.0
        if not diag_l:
            pos = gw - X
            if pos <= 0.0:
                v_left = S[1]
            else:
                i0 = int(math.floor(pos))
                sl_left0 = (S[i0 + 2] - S[i0 + 1]) * X
                v_left = S[i0 + 1] + (pos - i0) * (S[i0 + 2] - S[i0 + 1])
        v_right = _FLOOR
        if wl <= wr and not diag_r:
            v_right = S[wr + 1] + (1.0 - _node_u(wr, wl, wr, diag_l, diag_r, gw, inv_x)) * (
                (S[wr + 2] - S[wr + 1]) * X)
        elif wl > wr:
            v_right = v_left + 2.0 * sl_left0

        # Nodes to answer: all in-sector ones but the y-sectors' diagonal nodes.
        ql = wl + 1 if strict and diag_l else wl
        qr = wr - 1 if strict and diag_r else wr
        c = 0
        last_src = -(1 << 40)  # what the last vertex follows: horizon segment k, or piece
        # -(PI + 2) (PI: 4 w + 0, 1, 2 for node w's pieces, -1 the left end's)
        overflow = False
        w_ptr = wl
        n_groups = (K + _GROUP - 1) // _GROUP
        for r in range(n_groups):
            v0 = r * _GROUP
            v1 = min(v0 + _GROUP, K)
            lo = EU[v0]
            hi = EU[v1]
            gmin = GMIN[r]
            # The nodes of this group: u in [lo, hi).
            wa = w_ptr
            # First guess from u = (w - gw) / X, then the exact test decides.
            w_ptr = min(max(int(math.ceil(gw + hi * X)), wa), wr + 1)
            while w_ptr > wa and _node_u(w_ptr - 1, wl, wr, diag_l, diag_r, gw, inv_x) >= hi:
                w_ptr -= 1
            while w_ptr <= wr and _node_u(w_ptr, wl, wr, diag_l, diag_r, gw, inv_x) < hi:
                w_ptr += 1
            wb = w_ptr
            if c + 2 * (v1 - v0) + 4 > cap:
                overflow = True
                break
            # Can the line rise above the group?  The line between nodes wa - 1 and wb
            # (or the ends) spans [lo, hi).
            skip = not first
            if skip:
                fa = max(wa - 1, wl)
                fb = min(wb, wr)
                if wa == wl and v_left >= gmin:
                    skip = False
                elif wb > wr and v_right >= gmin:
                    skip = False
                else:
                    top = _FLOOR
                    top_prev = _FLOOR
                    for w in range(fa + 1, fb + 2):
                        top = max(top, S[w])
                        top_prev = max(top_prev, SP[w])
                    if top >= gmin:
                        skip = False
                    elif top_prev >= gmin:
                        for w in range(fa, fb + 1):
                            if SP[w + 1] >= gmin:
                                kind, _, _ = _minor(w - gw, first, X, inv_x, inv_prev, xx,
                                                    x_prev, S[w], S[w + 1], S[w + 2], SP[w],
                                                    SP[w + 1], SP[w + 2], inv_y[w], row[w],
                                                    prow[w], ez)
                                if kind != 0:
                                    skip = False
                                    break
            if skip:
                # Nothing rises above this group: copy it, answer its nodes.
                for k in range(v0, v1):
                    OU[c] = EU[k]
                    OS[c] = ES[k]
                    OL[c] = EL[k]
                    c += 1
                last_src = v1 - 1
                k = v0
                low = gmin - slack
                for w in range(max(wa, ql), min(wb, qr + 1)):
                    f = w * nmajor + m if transposed else m * nminor + w
                    vq = S[w + 1]
                    if vq < low:
                        dec[f] = HIDDEN
                        continue
                    uq = _node_u(w, wl, wr, diag_l, diag_r, gw, inv_x)
                    while k + 1 < v1 and EU[k + 1] <= uq:
                        k += 1
                    d = vq - (ES[k] + (uq - EU[k]) * EL[k])
                    if d > slack:
                        dec[f] = VISIBLE
                    elif d < -slack:
                        dec[f] = HIDDEN
                continue

            # The line's pieces over [lo, hi): nodes wa - 1 .. wb (and the ends).
            n = 0
            fa = max(wa - 1, wl)
            fb = min(wb, wr)
            if fa == wl and not diag_l:
                PU[0] = -1.0
                PV[0] = v_left
                PS[0] = sl_left0
                PQ[0] = -1
                PI[0] = -1
                n = 1
            for w in range(fa, fb + 1):
                u_w = _node_u(w, wl, wr, diag_l, diag_r, gw, inv_x)
                s_w = S[w + 1]
                sl_right = (S[w + 2] - s_w) * X
                kind, sl_c, u_c = _minor(w - gw, first, X, inv_x, inv_prev, xx, x_prev, S[w],
                                         s_w, S[w + 2], SP[w], SP[w + 1], SP[w + 2],
                                         inv_y[w], row[w], prow[w], ez)
                if kind == 2:
                    u_before = (-1.0 if w == wl else
                                _node_u(w - 1, wl, wr, diag_l, diag_r, gw, inv_x))
                    uc = max(u_c, u_before)
                    if uc < u_w:
                        PU[n] = uc
                        PV[n] = s_w + (uc - u_w) * sl_c
                        PS[n] = sl_c
                        PQ[n] = -1
                        PI[n] = 4 * w
                        n += 1
                PU[n] = u_w
                PV[n] = s_w
                PS[n] = sl_right
                PI[n] = 4 * w + 1
                if first or (strict and not abs(w - gw) < X):
                    PQ[n] = -1
                else:
                    PQ[n] = w * nmajor + m if transposed else m * nminor + w
                n += 1
                if kind == 1:
                    u_next = 1.0 if w == wr else _node_u(w + 1, wl, wr, diag_l, diag_r, gw,
                                                         inv_x)
                    uc = min(u_c, u_next)
                    if uc > u_w:
                        PS[n - 1] = sl_c  # the node's piece is the minor edge, then A resumes
                        PU[n] = uc
                        PV[n] = s_w + (uc - u_w) * sl_right
                        PS[n] = sl_right
                        PQ[n] = -1
                        PI[n] = 4 * w + 2
                        n += 1
            if n == 0:  # no node at all on this line's sector: one piece across
                PU[0] = -1.0
                PV[0] = v_left
                PS[0] = sl_left0
                PQ[0] = -1
                PI[0] = -1
                n = 1
            n_seg = n
            PU[n_seg] = 1.0
            # Exact merge over [lo, hi).
            jm = 0
            while jm + 1 < n_seg and PU[jm + 1] <= lo and PU[jm] < lo:
                jm += 1
            k = v0
            while jm < n_seg and PU[jm] < hi:
                pu = PU[jm]
                ua = pu if pu > lo else lo
                ub = PU[jm + 1]
                if ub > hi:
                    ub = hi
                sl = PS[jm]
                va = PV[jm] + (ua - pu) * sl
                while k + 1 < v1 and EU[k + 1] <= ua:
                    k += 1
                p = ua
                np_ = va
                ep = ES[k] + (p - EU[k]) * EL[k]
                f = PQ[jm]
                if f >= 0 and pu >= lo:
                    d = va - ep
                    if d > slack:
                        dec[f] = VISIBLE
                    elif d < -slack:
                        dec[f] = HIDDEN
                while p < ub:
                    eu_next = EU[k + 1]
                    q = ub if ub < eu_next else eu_next
                    el = EL[k]
                    nq = va + (q - ua) * sl
                    eq = ES[k] + (q - EU[k]) * el
                    dp = np_ - ep
                    dq = nq - eq
                    win_n = dp > 0.0 or (dp == 0.0 and sl > el)
                    src = -(PI[jm] + 2) if win_n else k
                    if src != last_src:
                        if c > 0 and OU[c - 1] == p:
                            c -= 1
                        OU[c] = p
                        if win_n:
                            OS[c] = np_
                            OL[c] = sl
                        else:
                            OS[c] = ep
                            OL[c] = el
                        c += 1
                        last_src = src
                    if (dp > 0.0 and dq < 0.0) or (dp < 0.0 and dq > 0.0):
                        # Equal slopes can pass this sign test by rounding; the crossing is
                        # then at +-inf, as IEEE division gives it (numba would raise).
                        if el != sl:
                            x = p + dp / (el - sl)
                        else:
                            x = math.inf if dp > 0.0 else -math.inf
                        if x < p:
                            x = p
                        if x < q:
                            if win_n:
                                if c > 0 and OU[c - 1] == x:
                                    c -= 1
                                OU[c] = x
                                OS[c] = ep + (x - p) * el
                                OL[c] = el
                                c += 1
                                last_src = k
                            else:
                                if c > 0 and OU[c - 1] == x:
                                    c -= 1
                                OU[c] = x
                                OS[c] = np_ + (x - p) * sl
                                OL[c] = sl
                                c += 1
                                last_src = -(PI[jm] + 2)
                    if c >= cap:
                        overflow = True
                        break
                    if q >= ub:
                        break
                    k += 1
                    p = q
                    np_ = nq
                    ep = ES[k]
                if overflow:
                    break
                if PU[jm + 1] > hi:
                    break  # the piece continues into the next group
                jm += 1
            if overflow:
                break
        if overflow:
            stats[2] += 1
            break
        # Nodes at u = 1 (the diagonal node ends the last group).
        if not first:
            kk = K - 1
            for w in range(w_ptr, wr + 1):
                if strict and not abs(w - gw) < X:
                    continue
                uq = _node_u(w, wl, wr, diag_l, diag_r, gw, inv_x)
                f = w * nmajor + m if transposed else m * nminor + w
                d = S[w + 1] - (ES[kk] + (uq - EU[kk]) * EL[kk])
                if d > slack:
                    dec[f] = VISIBLE
                elif d < -slack:
                    dec[f] = HIDDEN
        # The new horizon: swap the buffers and find each group's lowest value.
        K = c
        OU[c] = 1.0
        for r in range((K + _GROUP - 1) // _GROUP):
            v0 = r * _GROUP
            v1 = min(v0 + _GROUP, K)
            lowest = OS[v1 - 1] + (OU[v1] - OU[v1 - 1]) * OL[v1 - 1]
            for k in range(v0, v1):
                if OS[k] < lowest:
                    lowest = OS[k]
            GMIN[r] = lowest
        cur = 1 - cur
        EU, ES, EL = BU[cur], BS[cur], BL[cur]
        OU, OS, OL = BU[1 - cur], BS[1 - cur], BL[1 - cur]
        if K > stats[1]:
            stats[1] = K
        S, SP = SP, S
        x_prev = X
        inv_prev = inv_x
        m += sign


@njit(cache=True)
def _axis_position(e, origin, step, n, kappa):
    """Index coordinate of ``e`` on one axis: the exact integer when ``e`` is a node coordinate
    (``origin + j*step`` as the targets compute it), the fraction when it is at least ``kappa``
    from every grid line; ``nan`` otherwise (the sweep does not apply)."""
    g = (e - origin) / step
    j = int(round(g))
    if 0 <= j < n and origin + j * step == e:
        return float(j), True
    if g < 0.0 or g > n - 1:
        return np.nan, False
    frac = g - math.floor(g)
    if frac < kappa or frac > 1.0 - kappa:
        return np.nan, False
    return g, False


@njit(cache=True)
def _coordinate_scale(nx, ny, x0, y0, dx, dy):
    """``(n, g)``: the grid's size and the magnitude of its node coordinates, in cells."""
    n = max(nx, ny) + 2.0
    g = max(abs(x0) / dx + nx, abs(y0) / dy + ny) + 2.0
    return n, g


@njit(cache=True)
def _slack(n, g, ez, h_abs, h_step, kappa_e):
    """The margin, in slope units, beyond which the sweep's decision is the walk's.

    With ``u`` the unit roundoff, ``n`` the grid size and ``g`` the coordinates' magnitude (in
    cells), ``kappa_e`` the viewpoint's distance to the nearest grid line it is not on (1 on a
    node), ``H`` the largest ``|height|``, ``D`` the largest step between neighbouring nodes and
    ``Z = |ez| + H``, first in metres at a crossing (the walk compares heights):

    * the walk's ``t = u0 + j*u1`` is off by at most ``dt = 8 u n / kappa_e`` (``|u0|, |j u1|
      <= n / |X_P|`` and ``|X_P| >= kappa_e``); the sight line's height then by ``Z dt``, the row
      coordinate ``f = c0 + t c1`` by ``9 u n + n dt`` and the terrain there by ``2 D`` times
      that;
    * the walk works on the float node coordinates, up to ``u g`` cells from the grid positions
      the sweep uses: ``t`` moves by ``2 u g / kappa_e``, the sight line by ``Z`` times that and
      the row by ``(1 + 2 n / kappa_e) u g``;
    * the heights themselves carry ``4 u (H + D)`` and ``6 u Z``.

    Dividing by the smallest ``X`` in the sweep (``kappa_e``) gives slope units; the sweep's own
    rounding adds at most ``16 u n (2 Z + n D) / kappa_e`` (values and slopes of the horizon's
    pieces, a vertex re-derived at most once per line).  The sum times :data:`_SAFETY`.
    """
    u = _EPS
    z = abs(ez) + h_abs
    dt = 8.0 * u * n / kappa_e
    walk = (z * dt + 2.0 * h_step * (9.0 * u * n + n * dt)
            + z * 2.0 * u * g / kappa_e + 2.0 * h_step * (1.0 + 2.0 * n / kappa_e) * u * g
            + 4.0 * u * (h_abs + h_step) + 6.0 * u * z)
    sweep = 16.0 * u * n * (2.0 * z + n * h_step) / kappa_e
    return _SAFETY * (walk / kappa_e + sweep)


@njit(cache=True)
def sweep_decisions(hl, hlT, x0, y0, dx, dy, ex, ey, ez, h_abs, h_step, x_limit_m, dec, stats):
    """Per node of the grid, :data:`VISIBLE`, :data:`HIDDEN` or :data:`UNDECIDED` for the sight
    line from ``(ex, ey, ez)`` (``dec``, flat row-major, is overwritten).  Returns ``False``
    (and leaves every node undecided) when the sweep does not apply to this viewpoint.

    ``h_abs``: largest absolute height; ``h_step``: largest height difference between
    neighbouring nodes; ``x_limit_m``: no target farther than this (metres, horizontally) is
    needed (``inf`` for all).
    """
    ny, nx = hl.shape
    dec[:] = UNDECIDED
    if nx < 2 or ny < 2:
        return False
    # The walk leaves out crossings within LOS_EPS (1e-9) of either end; its t, off by at
    # most (8 u n + 2 u g) / kappa_e, must keep every real crossing and every end line on
    # their side of that cut with room to spare.
    n, g = _coordinate_scale(nx, ny, x0, y0, dx, dy)
    kappa = max(KAPPA, (32.0 * _EPS * n + 8.0 * _EPS * g) / 1e-9)
    if kappa > 1.0:
        return False
    gx, on_x = _axis_position(ex, x0, dx, nx, kappa)
    gy, on_y = _axis_position(ey, y0, dy, ny, kappa)
    if math.isnan(gx) or math.isnan(gy):
        return False
    kappa_e = 1.0
    if not on_x:
        kappa_e = min(kappa_e, gx - math.floor(gx), math.ceil(gx) - gx)
    if not on_y:
        kappa_e = min(kappa_e, gy - math.floor(gy), math.ceil(gy) - gy)
    slack = _slack(n, g, ez, h_abs, h_step, kappa_e)
    if not slack < np.inf:
        return False
    nmax = max(nx, ny)
    cap = 8 * (nmax + 8) + 4 * _GROUP
    BU = np.empty((2, cap + 2))
    BS = np.empty((2, cap + 2))
    BL = np.empty((2, cap + 2))
    GMIN = np.empty(cap // _GROUP + 2)
    nn = 4 * (nmax + 8)
    PU = np.empty(nn)
    PV = np.empty(nn)
    PS = np.empty(nn)
    PQ = np.empty(nn, dtype=np.int64)
    PI = np.empty(nn, dtype=np.int64)
    SA = np.empty(nmax + 3)
    SB = np.empty(nmax + 3)
    inv_y = np.empty(nmax)
    lim_x = x_limit_m / dx + 2.0
    lim_y = x_limit_m / dy + 2.0
    # x-sectors (0, 1): major lines are columns (rows of hl.T), minor coordinate y; y-sectors
    # (2, 3): major lines are rows, strict (the diagonal belongs to the x-sectors).  One call
    # site with run-time flags, so that numba compiles one specialisation, not one per literal.
    for sector in range(4):
        transposed = sector < 2
        if sector % 2 == 0:
            g_minor = gy if transposed else gx
            for w in range(ny if transposed else nx):
                inv_y[w] = 1.0 / (w - g_minor) if w - g_minor != 0.0 else 0.0
        _sweep_sector(hlT if transposed else hl, transposed, ny if transposed else nx,
                      gx if transposed else gy, gy if transposed else gx,
                      1 if sector % 2 == 0 else -1, not transposed, ez, slack,
                      lim_x if transposed else lim_y, dec, BU, BS, BL, GMIN, PU, PV, PS, PQ, PI,
                      SA, SB, inv_y, stats)
    return True


@njit(cache=True)
def sensor_kind(ex, ey, ez, targ, normals, p, range2, use_cones, cos0, cosmax):
    """What the sensor makes of the pair eye ``(ex, ey, ez)`` → target ``p`` before the sight
    line: 0 (out of range; with cones, outside both or the eye on the target), 1 (a normal
    view) or 2 (a partial view).  ``range2``: the range squared, m² (``inf``: none);
    ``normals`` is read with cones only.  The one arithmetic of both kernels, so that their
    rows agree bit for bit."""
    ddx, ddy, ddz = ex - targ[p, 0], ey - targ[p, 1], ez - targ[p, 2]
    d2 = ddx * ddx + ddy * ddy + ddz * ddz
    if d2 > range2:
        return 0
    if not use_cones:
        return 1
    dist = math.sqrt(d2)
    if dist == 0.0:
        return 0
    c = (ddx * normals[p, 0] + ddy * normals[p, 1] + ddz * normals[p, 2]) / dist
    if c > cos0:
        return 1
    if c > cosmax:
        return 2
    return 0


@njit(cache=True)
def _row_bits(hl, hlT, x0, y0, dx, dy, e, targ_flat, targ, normals, range2, use_cones, cos0,
              cosmax, eps, h_abs, h_step, normal_row, partial_row, dec, kinds, stats):
    """One viewpoint's packed rows: range and cones per pair as in the walking kernel, line of
    sight from the sweep where it decided and from :func:`segment_blocked` otherwise.  ``dec``
    (one per node) and ``kinds`` (one per target: with a range or cones, ``4 p + kind`` of the
    targets they let through) are scratch."""
    ex, ey, ez = e[0], e[1], e[2]
    n_targets = targ.shape[0]
    walked = 0
    if not (range2 < np.inf or use_cones):
        sweep_decisions(hl, hlT, x0, y0, dx, dy, ex, ey, ez, h_abs, h_step, np.inf, dec, stats)
        every_node = n_targets == dec.shape[0]  # no nodata: target p is node p
        for p in range(n_targets):
            d = dec[p] if every_node else dec[targ_flat[p]]
            if d == HIDDEN:
                continue
            if d == UNDECIDED:
                walked += 1
                if segment_blocked(hl, x0, y0, dx, dy, ex, ey, ez, targ[p, 0], targ[p, 1],
                                   targ[p, 2], eps):
                    continue
            normal_row[p >> 3] |= np.uint8(1 << (p & 7))
        stats[0] += n_targets - walked
        stats[3] += walked
        return
    # Range and cones first, with the walking kernel's arithmetic; the farthest target they let
    # through bounds the sweep.  ``kinds`` lists the asked targets and their kinds.
    limit = 0.0
    asked = 0
    reach = 0.0  # the walks' length, in cells
    for p in range(n_targets):
        kind = sensor_kind(ex, ey, ez, targ, normals, p, range2, use_cones, cos0, cosmax)
        if kind == 0:
            continue
        kinds[asked] = 4 * p + kind
        asked += 1
        ddx, ddy = ex - targ[p, 0], ey - targ[p, 1]
        h = max(abs(ddx), abs(ddy))
        if h > limit:
            limit = h
        reach += max(abs(ddx) / dx, abs(ddy) / dy)
    if asked == 0:
        return
    # Nodes beyond are never asked (and a target the sweep does not reach is walked anyway).
    limit = limit * (1.0 + 1e-9) + max(dx, dy)
    ny, nx = hl.shape
    area = min(2.0 * limit / dx + 1.0, nx) * min(2.0 * limit / dy + 1.0, ny)
    # Few targets, near: walking them is cheaper than sweeping the disk they span.
    swept = (reach >= _WALK_OR_SWEEP * area
             and sweep_decisions(hl, hlT, x0, y0, dx, dy, ex, ey, ez, h_abs, h_step, limit,
                                 dec, stats))
    for a in range(asked):
        p = kinds[a] >> 2
        kind = kinds[a] & 3
        d = dec[targ_flat[p]] if swept else UNDECIDED
        if d == HIDDEN:
            continue
        if d == UNDECIDED:
            walked += 1
            if segment_blocked(hl, x0, y0, dx, dy, ex, ey, ez, targ[p, 0], targ[p, 1],
                               targ[p, 2], eps):
                continue
        bit = np.uint8(1 << (p & 7))
        if kind == 1:
            normal_row[p >> 3] |= bit
        else:
            partial_row[p >> 3] |= bit
    stats[0] += asked - walked
    stats[3] += walked


@njit(cache=True, nogil=True)
def sweep_rows(hl, hlT, x0, y0, dx, dy, cand, targ_flat, targ, normals, range2, use_cones, cos0,
               cosmax, eps, h_abs, h_step, normal_out, partial_out, stats_out, lo, hi):
    """Packed visibility rows of the viewpoints ``cand[lo:hi]`` (``cand`` ``(K, 3)``) over the
    targets, equal bit for bit to the walking kernel's, written into rows ``lo .. hi-1`` of
    ``normal_out`` and ``partial_out``.  ``hlT``: ``hl``'s transpose, C-contiguous;
    ``h_abs``, ``h_step``: the largest absolute height and step between neighbouring nodes
    (:func:`height_bounds`).  ``stats_out[k]``: asked pairs the sweep decided, largest horizon,
    sectors given up, pairs walked.  Releases the GIL: :func:`in_threads` runs ranges of
    viewpoints side by side."""
    ny, nx = hl.shape
    filtered = range2 < np.inf or use_cones
    dec = np.empty(ny * nx, dtype=np.int8)
    kinds = np.empty(targ.shape[0] if filtered else 0, dtype=np.int64)
    for k in range(lo, hi):
        partial_row = partial_out[k] if use_cones else normal_out[k]
        _row_bits(hl, hlT, x0, y0, dx, dy, cand[k], targ_flat, targ, normals, range2, use_cones,
                  cos0, cosmax, eps, h_abs, h_step, normal_out[k], partial_row, dec, kinds,
                  stats_out[k])


@njit(cache=True)
def height_bounds(hl):
    """The largest ``|height|`` of a grid and the largest height difference between
    neighbouring nodes (along a row or a column), metres: what the sweep's margin needs (a
    loop: numpy's differences would hold two grids)."""
    ny, nx = hl.shape
    h_abs = 0.0
    h_step = 0.0
    for i in range(ny):
        for j in range(nx):
            h_abs = max(h_abs, abs(hl[i, j]))
            if j + 1 < nx:
                h_step = max(h_step, abs(hl[i, j + 1] - hl[i, j]))
            if i + 1 < ny:
                h_step = max(h_step, abs(hl[i + 1, j] - hl[i, j]))
    return h_abs, h_step


#: Ranges per thread :func:`in_threads` cuts the work into (see there).
SHARES = 16


def in_threads(count: int, work) -> None:
    """Run ``work(lo, hi)`` over the ranges of ``0 .. count-1`` on ``numba.get_num_threads()``
    threads (so ``numba.set_num_threads`` in a thread rules it there too).

    ``work`` calls a kernel compiled with ``nogil=True``, so the threads run side by side.
    ``0 .. count-1`` is cut into :data:`SHARES` ranges per thread, and each thread takes the
    next range when it is done with one: a range's cost depends on its place -- a viewshed on
    the horizon it builds, an exposure row and a flight segment on their distance to the
    outposts and whether they are in range -- so shares fixed in advance would finish
    unequally.  (numba's ``parallel=True`` would share the work too, at a compile cost of
    seconds per kernel on a first run.)  An exception in ``work`` reaches the caller.
    """
    threads = numba.get_num_threads()
    pieces = min(count, threads * SHARES)
    if count <= 0:
        return
    if threads <= 1 or pieces <= 1:
        work(0, count)
        return
    bounds = [count * r // pieces for r in range(pieces + 1)]
    with ThreadPoolExecutor(threads, thread_name_prefix="tcover-kernel") as pool:
        futures = [pool.submit(work, bounds[r], bounds[r + 1]) for r in range(pieces)]
        for future in futures:
            future.result()


def sweep_view_bits(hl, x0, y0, dx, dy, points, target_flat, target_xyz, normals, range2,
                    use_cones, cos0, cosmax, eps):
    """Packed normal and partial rows (``(K, ceil(N/8))`` uint8 each; the partial one is empty
    without cones) of the viewpoints ``points`` over the targets, and per viewpoint the counts
    ``[decided by the sweep, largest horizon, sectors given up, pairs walked]``.

    The same arguments and conventions as the walking kernel
    (:func:`tcover.model.visibility._visibility_bits`), whose rows these equal bit for bit.
    """
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    n_bytes = (target_flat.size + 7) // 8
    normal_bits = np.zeros((points.shape[0], n_bytes), dtype=np.uint8)
    partial_bits = (np.zeros_like(normal_bits) if use_cones
                    else np.zeros((0, n_bytes), dtype=np.uint8))
    stats = np.zeros((points.shape[0], 4), dtype=np.int64)
    hl = np.ascontiguousarray(hl, dtype=np.float64)
    hlT = np.ascontiguousarray(hl.T)
    h_abs, h_step = height_bounds(hl)
    target_flat = np.ascontiguousarray(target_flat, dtype=np.int64)
    target_xyz = np.ascontiguousarray(target_xyz, dtype=np.float64)
    normals = np.ascontiguousarray(normals, dtype=np.float64)

    def rows(lo, hi):
        sweep_rows(hl, hlT, float(x0), float(y0), float(dx), float(dy), points, target_flat,
                   target_xyz, normals, float(range2), bool(use_cones), float(cos0),
                   float(cosmax), float(eps), h_abs, h_step, normal_bits, partial_bits, stats,
                   lo, hi)

    in_threads(points.shape[0], rows)
    return normal_bits, partial_bits, stats
