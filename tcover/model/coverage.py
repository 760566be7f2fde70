"""The coverable set ``S_c`` and which flight-graph components get a UAV (docs/design.md §10).

A target is coverable by a set of candidates if one of them sees it normally, or two of them see
it partially from directions more than ``opposite_deg`` apart.  A UAV never leaves its component,
so with ``m`` UAVs only ``m`` components can be flown.  The active components are chosen
greedily: each step takes the component that adds the most targets not coverable from the
components chosen so far (ties: more targets coverable from it alone, then the lower label),
stopping after ``m`` or when no component adds anything.  This is the paper's "most
exclusively coverable points", read as the points only that component adds, which also handles
several components that see the same area.  When the instance gives start positions, the UAVs' components
are those of their starts (:func:`fixed_coverage`).  Targets seen only from the other components
are reported as uncoverable, not silently lost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numba import njit

from tcover.model.candidates import Candidates
from tcover.model.visibility import Visibility, azimuth_gap, azimuths

_POPCOUNT = np.array([bin(b).count("1") for b in range(256)], dtype=np.uint8)
#: Bytes of packed rows counted at a time: the ``rows & mask`` and popcount temporaries of a
#: whole (K, N/8) matrix would be 2 bytes per packed byte -- gigabytes on a 2000² DEM.
_COUNT_CHUNK_BYTES = 32 * 2**20


@njit(cache=True)
def _opposite_pair_in_groups(angles, starts, opposite_deg):
    """For each group ``angles[starts[g]:starts[g+1]]`` (sorted), whether two of its azimuths
    are more than ``opposite_deg`` apart around the circle."""
    out = np.zeros(starts.shape[0] - 1, dtype=np.bool_)
    for g in range(out.shape[0]):
        group = angles[starts[g]:starts[g + 1]]
        n = group.shape[0]
        for a in range(n):
            # The best partner of an azimuth is the one nearest to the opposite direction.
            want = group[a] + 180.0
            if want > 180.0:
                want -= 360.0
            idx = np.searchsorted(group, want)
            for c in (idx - 1, idx):
                diff = abs(group[a] - group[c % n]) % 360.0
                if min(diff, 360.0 - diff) > opposite_deg:
                    out[g] = True
            if out[g]:
                break
    return out


def kernel_signatures(visibility: Visibility):
    """The ``(kernel, argument types)`` :func:`coverable_by` calls (with cones only), as it
    types them (:class:`tcover.solver.Kernels`)."""
    if visibility.partial_bits is None:
        return
    yield _opposite_pair_in_groups, (numba.typeof(np.empty(0)),
                                     numba.typeof(np.empty(0, dtype=np.int64)),
                                     numba.types.float64)


def _partial_views(partial_bits, chosen, wanted, n_targets, block=256):
    """(candidate, target) pairs of partial views of the ``wanted`` targets."""
    mask = np.packbits(wanted, bitorder="little")
    ks, ps = [], []
    for start in range(0, len(chosen), block):
        rows = chosen[start:start + block]
        hit = np.unpackbits(partial_bits[rows] & mask, axis=1, count=n_targets,
                            bitorder="little")
        r, p = np.nonzero(hit)
        ks.append(rows[r])
        ps.append(p)
    return np.concatenate(ks), np.concatenate(ps)


def coverable_by(visibility: Visibility, candidates: Candidates, chosen: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: targets the candidates ``chosen`` (indices) can see together."""
    chosen = np.asarray(chosen, dtype=np.int64)
    n = visibility.n_targets
    if chosen.size == 0:
        return np.zeros(n, dtype=bool)
    normal_or = np.bitwise_or.reduce(visibility.normal_bits[chosen], axis=0)
    covered = np.unpackbits(normal_or, count=n, bitorder="little").astype(bool)
    if visibility.partial_bits is not None:
        k, p = _partial_views(visibility.partial_bits, chosen, ~covered, n)
        az = azimuths(candidates.xyz[k], visibility.target_xyz[p], visibility.tangent_u[p],
                      visibility.tangent_v[p])
        order = np.lexsort((az, p))
        p, az = p[order], az[order]
        targets, starts = np.unique(p, return_index=True)
        paired = _opposite_pair_in_groups(az, np.append(starts, len(p)),
                                          float(visibility.cones.opposite_deg))
        covered[targets[paired]] = True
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


class SeenTracker:
    """What a growing set of viewpoints has seen of ``S_c``, and every candidate's gain ``V``.

    Shared by the solvers: ``V`` counts the unseen targets a candidate sees normally plus
    ``partial_weight`` times those it sees partially (paper §III.D); :meth:`see` applies the
    model's rules (a normal view, or a partial view opposite to an earlier one) and updates the
    gains from the targets just seen only.

    Parameters
    ----------
    visibility
        The problem's :class:`~tcover.model.visibility.Visibility`.
    candidates
        The problem's candidates (positions, for partial-view directions).
    coverable
        ``(N,)`` bool, the targets to see.
    partial_weight
        Worth of a partial view in ``V``.
    """

    def __init__(self, visibility, candidates, coverable: np.ndarray, partial_weight: float):
        self.vis = visibility
        self.xyz = candidates.xyz
        self.weight = float(partial_weight)
        self.unseen = np.packbits(coverable, bitorder="little")
        self.remaining = int(coverable.sum())
        self.normal = visibility.normal_bits
        self.partial = visibility.partial_bits
        self.gain = self._count(self.normal, self.unseen).astype(np.float64)
        if self.partial is not None:
            self.gain += self.weight * self._count(self.partial, self.unseen)
        self.opposite = None if visibility.cones is None else float(visibility.cones.opposite_deg)
        self.azimuths: dict[int, list[float]] = {}

    @staticmethod
    def _count(rows: np.ndarray, mask: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
        """Per row, the set bits of ``rows & mask`` (over the byte columns ``cols`` only), in
        chunks of rows so that the temporaries stay small."""
        if cols is not None:
            mask = mask[cols]
        width = mask.size
        step = max(1, _COUNT_CHUNK_BYTES // max(width, 1))
        out = np.empty(rows.shape[0], dtype=np.int64)
        for lo in range(0, rows.shape[0], step):
            block = rows[lo:lo + step] if cols is None else rows[lo:lo + step, cols]
            out[lo:lo + step] = _POPCOUNT[block & mask].sum(axis=1, dtype=np.int64)
        return out

    def _targets(self, bits_row: np.ndarray) -> np.ndarray:
        return np.flatnonzero(np.unpackbits(bits_row & self.unseen, count=self.vis.n_targets,
                                            bitorder="little"))

    def see(self, k: int) -> int:
        """Record what candidate ``k`` sees; returns how many targets became seen."""
        newly = [self._targets(self.normal[k])]
        if self.partial is not None:
            newly.append(self._partial_views(k))
        done = np.unique(np.concatenate(newly))
        if done.size == 0:
            return 0
        delta = np.packbits(np.isin(np.arange(self.vis.n_targets), done), bitorder="little")
        cols = np.flatnonzero(delta)
        self.gain -= self._count(self.normal, delta, cols)
        if self.partial is not None:
            # Targets seen now no longer count for partial views either.
            self.gain -= self.weight * self._count(self.partial, delta, cols)
        self.unseen[cols] &= ~delta[cols]
        self.remaining -= done.size
        return int(done.size)

    def _partial_views(self, k: int, record: bool = True) -> np.ndarray:
        """Unseen targets that a partial view from ``k`` completes (opposite to an earlier
        partial view); with ``record``, the other targets remember its direction."""
        targets = self._targets(self.partial[k])
        if targets.size == 0:
            return targets
        vis = self.vis
        az = azimuths(self.xyz[k], vis.target_xyz[targets], vis.tangent_u[targets],
                      vis.tangent_v[targets])
        completed = []
        for p, a in zip(targets.tolist(), az.tolist(), strict=True):
            earlier = self.azimuths.get(p, [])
            if earlier and (azimuth_gap(a, np.array(earlier)) > self.opposite).any():
                completed.append(p)
            elif record:
                self.azimuths.setdefault(p, []).append(a)
        return np.array(completed, dtype=np.int64)

    def completions(self, ks: np.ndarray) -> np.ndarray:
        """For each candidate in ``ks``, how many targets it would complete now."""
        out = np.array([self._targets(self.normal[k]).size for k in ks], dtype=np.float64)
        if self.partial is not None:
            out += [self._partial_views(k, record=False).size for k in ks]
        return out
