"""The coverable set ``S_c`` and which flight-graph components get a UAV (DESIGN.md §3, §5).

A target is coverable by a set of candidates if one of them sees it normally, or two of them see
it partially from directions more than ``opposite_deg`` apart.  A UAV never leaves its component,
so with ``m`` UAVs only ``m`` components can be flown.  The active components are chosen
greedily: each step takes the component that adds the most targets not coverable from the
components chosen so far (ties: more targets coverable from it alone, then the lower label),
stopping after ``m`` or when no component adds anything.  This is DESIGN.md's "most exclusively
coverable points", read as the points only that component adds, which also handles several
components that see the same area.  When the instance gives start positions, the UAVs' components
are those of their starts (:func:`fixed_coverage`).  Targets seen only from the other components
are reported as uncoverable, not silently lost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from tcover.candidates import Candidates
from tcover.visibility import Visibility


@njit(cache=True)
def _azimuth(ex, ey, ez, p, targ, tu, tv):
    d0, d1, d2 = ex - targ[p, 0], ey - targ[p, 1], ez - targ[p, 2]
    return np.degrees(np.arctan2(d0 * tv[p, 0] + d1 * tv[p, 1] + d2 * tv[p, 2],
                                 d0 * tu[p, 0] + d1 * tu[p, 1] + d2 * tu[p, 2]))


@njit(cache=True)
def _partial_pairs_cover(partial_bits, chosen, cand_xyz, targ, tu, tv, needed, opposite_deg):
    """Targets in ``needed`` seen partially by two chosen candidates more than
    ``opposite_deg`` apart (azimuth difference on the tangent plane)."""
    n_targets = needed.shape[0]
    count = np.zeros(n_targets + 1, dtype=np.int64)
    for k in chosen:
        row = partial_bits[k]
        for b in range(row.shape[0]):
            byte = row[b]
            while byte:
                bit = 0
                while not (byte >> bit) & 1:
                    bit += 1
                byte &= ~np.uint8(1 << bit)
                p = b * 8 + bit
                if needed[p]:
                    count[p + 1] += 1
    start = np.cumsum(count)
    az = np.empty(start[-1])
    fill = start[:-1].copy()
    for k in chosen:
        row = partial_bits[k]
        for b in range(row.shape[0]):
            byte = row[b]
            while byte:
                bit = 0
                while not (byte >> bit) & 1:
                    bit += 1
                byte &= ~np.uint8(1 << bit)
                p = b * 8 + bit
                if needed[p]:
                    az[fill[p]] = _azimuth(cand_xyz[k, 0], cand_xyz[k, 1], cand_xyz[k, 2], p,
                                           targ, tu, tv)
                    fill[p] += 1
    covered = np.zeros(n_targets, dtype=np.bool_)
    for p in range(n_targets):
        lo, hi = start[p], start[p + 1]
        if hi - lo < 2:
            continue
        angles = np.sort(az[lo:hi])
        n = angles.shape[0]
        for a in range(n):
            # The best partner of an azimuth is the one nearest to the opposite direction.
            want = angles[a] + 180.0
            if want >= 180.0:
                want -= 360.0
            idx = np.searchsorted(angles, want)
            for c in (idx - 1, idx):
                diff = abs(angles[a] - angles[c % n]) % 360.0
                if min(diff, 360.0 - diff) > opposite_deg:
                    covered[p] = True
                    break
            if covered[p]:
                break
    return covered


def coverable_by(visibility: Visibility, candidates: Candidates, chosen: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: targets the candidates ``chosen`` (indices) can see together."""
    chosen = np.asarray(chosen, dtype=np.int64)
    n = visibility.n_targets
    if chosen.size == 0:
        return np.zeros(n, dtype=bool)
    normal_or = np.bitwise_or.reduce(visibility.normal_bits[chosen], axis=0)
    covered = np.unpackbits(normal_or, count=n, bitorder="little").astype(bool)
    if visibility.partial_bits is not None:
        covered |= _partial_pairs_cover(
            visibility.partial_bits, chosen, candidates.xyz, visibility.target_xyz,
            visibility.tangent_u, visibility.tangent_v, ~covered,
            float(visibility.cones.opposite_deg))
    return covered


@dataclass(frozen=True)
class Coverage:
    """What ``m`` UAVs can cover.

    Attributes
    ----------
    uavs
        The number of UAVs this was computed for.
    active_components
        Flight-graph components that get a UAV, in the order they were chosen.
    coverable
        ``(N,)`` bool over targets: the coverable set ``S_c``.
    coverable_anywhere
        ``(N,)`` bool: coverable if every component had a UAV.
    """

    uavs: int
    active_components: tuple[int, ...]
    coverable: np.ndarray
    coverable_anywhere: np.ndarray

    @property
    def n_coverable(self) -> int:
        return int(self.coverable.sum())

    @property
    def n_uncoverable(self) -> int:
        return int(self.coverable.size - self.coverable.sum())

    @property
    def n_lost_to_inactive(self) -> int:
        """Targets that only components without a UAV could see."""
        return int((self.coverable_anywhere & ~self.coverable).sum())


def fixed_coverage(visibility: Visibility, candidates: Candidates, uavs: int,
                   components: list[int]) -> Coverage:
    """The coverage when the UAVs' components are given (by their start positions)."""
    sees_any = visibility.normal_bits.any(axis=1)
    if visibility.partial_bits is not None:
        sees_any |= visibility.partial_bits.any(axis=1)
    active = tuple(dict.fromkeys(int(c) for c in components))
    pool = np.flatnonzero(np.isin(candidates.component, active))
    everything = coverable_by(visibility, candidates, np.flatnonzero(sees_any))
    return Coverage(uavs, active, coverable_by(visibility, candidates, pool), everything)


def choose_coverage(visibility: Visibility, candidates: Candidates, uavs: int) -> Coverage:
    """Active components for ``uavs`` UAVs and the coverable set (see the module docstring)."""
    sees_any = visibility.normal_bits.any(axis=1)
    if visibility.partial_bits is not None:
        sees_any |= visibility.partial_bits.any(axis=1)
    members = {int(c): np.flatnonzero(candidates.component == c)
               for c in np.unique(candidates.component[sees_any])}
    everything = coverable_by(visibility, candidates, np.flatnonzero(sees_any))
    alone = {c: int(coverable_by(visibility, candidates, idx).sum()) for c, idx in members.items()}
    if len(members) <= uavs:
        active = tuple(sorted(members, key=lambda c: (-alone[c], c)))
        return Coverage(uavs, active, everything, everything)
    chosen: list[int] = []
    covered = np.zeros(visibility.n_targets, dtype=bool)
    for _ in range(uavs):
        best_key, best_cover = None, None
        for c, idx in members.items():
            if c in chosen:
                continue
            pool = np.concatenate([members[x] for x in chosen] + [idx])
            cover = coverable_by(visibility, candidates, pool)
            key = (int(cover.sum() - covered.sum()), alone[c], -c)
            if best_key is None or key > best_key:
                best_key, best_cover = key, cover
        if best_key is None or best_key[0] <= 0:
            break
        chosen.append(-best_key[2])
        covered = best_cover
    return Coverage(uavs, tuple(chosen), covered, everything)
