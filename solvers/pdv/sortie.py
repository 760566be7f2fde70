"""The sorties ``pdv`` builds on a fleet instance, and their insertion costs in metres and seconds.

A :class:`Sortie` is one flight from take-off to landing under construction; a :class:`UAVPlan`
is a UAV's sorties so far.  How the costs are ranked and the insertions confirmed is
:mod:`solvers.pdv.fleet`'s module docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solvers.pdv.route import detour


@dataclass
class Stop:
    """A node a sortie passes (a viewpoint, a launch site, a take-off point) and its rows:
    metres to every candidate, seconds out to every candidate along its shortest-path tree and
    back along the same paths reversed (:meth:`~tcover.model.distances.DistanceOracle.site_time_rows`).
    """

    node: int
    site: int  # the candidate at this node, -1 for none
    dist: np.ndarray  # metres
    out: np.ndarray  # seconds
    back: np.ndarray  # seconds


class Sortie:
    """One sortie under construction: its nodes from take-off to landing, their legs' exact
    lengths and times, and for every slot the insertion cost of every candidate in metres and
    seconds (:mod:`solvers.pdv.fleet`).

    Parameters
    ----------
    run
        The :class:`~solvers.pdv.fleet.FleetRun` it belongs to (speeds, limits, objective).
    head
        The take-off point.
    head_visit
        Whether the take-off point is a viewpoint of the sortie (a base).
    launch
        The UAV's launch site, if it has one.
    closed
        Whether the sortie lands where it took off (``return``).
    free_head
        Whether a candidate may be inserted in front of the take-off point (an open first
        sortie without a launch site).
    """

    def __init__(self, run, head: Stop, head_visit: bool, launch: Stop | None, closed: bool,
                 free_head: bool):
        self.run = run
        self.launch = launch
        self.closed = closed
        self.free_head = free_head
        self.seq = [head] + ([head] if closed else [])
        self.visit = [head_visit] + ([False] if closed else [])
        self.edges = [(0.0, 0.0)] if closed else []  # (metres, seconds) of each leg
        self._totals()
        self.slots = [self._slot(p) for p in range(len(self.seq) + 1)]
        self.rank()

    @property
    def visits(self) -> list[int]:
        """The sortie's viewpoints (candidate indices) in visiting order."""
        return [s.site for s, v in zip(self.seq, self.visit, strict=True) if v]

    @property
    def empty(self) -> bool:
        return not any(self.visit)

    def _totals(self) -> None:
        """The sortie's length (metres) and time (seconds, take-off and landing, captures and
        photos included)."""
        run = self.run
        self.length = float(sum(e[0] for e in self.edges))
        self.seconds = (run.node_climb(self.seq[0].node) + sum(e[1] for e in self.edges)
                        + run.node_descent(self.seq[-1].node) + run.capture * sum(self.visit)
                        + run.photo_of(self.seq, self.visit))

    def _allowed(self, p: int) -> bool:
        n = len(self.seq)
        if p == 0:
            return self.free_head
        if p == n:
            return not self.closed
        return True

    def _slot(self, p: int):
        """``(metres, seconds, banned)`` of inserting each candidate at position ``p`` of
        ``seq``, or ``None`` where nothing may go; the seconds include the candidate's capture
        and its photo seconds."""
        if not self._allowed(p):
            return None
        run, seq = self.run, self.seq
        if p == 0:  # a new take-off point (open paths without a launch site only)
            y = seq[0]
            dlen = np.array(y.dist, dtype=np.float64)
            dt = run.climb_s - run.node_climb(y.node) + y.back + run.capture + run.photo
        elif p == len(seq):  # a new landing point (open paths)
            x = seq[-1]
            dlen = np.array(x.dist, dtype=np.float64)
            dt = x.out + run.descent_s - run.node_descent(x.node) + run.capture + run.photo
        else:
            x, y = seq[p - 1], seq[p]
            length, seconds = self.edges[p - 1]
            dlen = detour(x.dist, y.dist, length)
            # The leg into y: exact when y is the launch site (drawn reversed from it), else
            # the time along y's tree reversed — the same path when it is unique.
            dt = x.out + y.back - seconds + run.capture + run.photo
        return dlen, dt, np.zeros(dlen.shape, dtype=bool)

    def leg(self, a: Stop, b: Stop) -> tuple[float, float]:
        """Exact metres and seconds of the leg ``a → b`` as :mod:`tcover.model.missions` draws it:
        into the launch site reversed from it, otherwise along ``a``'s tree."""
        if a.node == b.node:
            return 0.0, 0.0
        if self.launch is not None and b.node == self.launch.node:
            return float(self.launch.dist[a.site]), float(self.launch.back[a.site])
        assert b.site >= 0, "a leg ends at a viewpoint or at the launch site"
        return float(a.dist[b.site]), float(a.out[b.site])

    def trial(self, e: Stop, p: int) -> tuple[list, list, list]:
        """``seq``, ``visit`` and ``edges`` with ``e`` inserted at ``p`` (exact legs)."""
        seq = self.seq[:p] + [e] + self.seq[p:]
        visit = self.visit[:p] + [True] + self.visit[p:]
        if p == 0:
            edges = [self.leg(e, self.seq[0])] + self.edges
        elif p == len(self.seq):
            edges = self.edges + [self.leg(self.seq[-1], e)]
        else:
            edges = (self.edges[:p - 1] + [self.leg(self.seq[p - 1], e),
                                          self.leg(e, self.seq[p])] + self.edges[p:])
        return seq, visit, edges

    def limits_hold(self, trial) -> bool:
        """Whether the sortie of a :meth:`trial` keeps the endurance and length limits."""
        run = self.run
        seq, visit, edges = trial
        length = float(sum(x[0] for x in edges))
        seconds = (run.node_climb(seq[0].node) + sum(x[1] for x in edges)
                   + run.node_descent(seq[-1].node) + run.capture * sum(visit)
                   + run.photo_of(seq, visit))
        return length <= run.max_length and seconds <= run.endurance

    def insert(self, p: int, trial) -> None:
        """Make a :meth:`trial` at slot ``p`` the sortie; update the slots it changed."""
        self.seq, self.visit, self.edges = trial
        self._totals()
        self.slots[p:p + 1] = [self._slot(p), self._slot(p + 1)]
        self.rank()

    def ban(self, k: int, p: int) -> None:
        """Candidate ``k`` may not go at slot ``p`` (its exact legs break a limit)."""
        self.slots[p][2][k] = True
        self.rank()

    def rank(self) -> None:
        """Per candidate, the cheapest slot that keeps the limits (by the estimates), the
        front-most among equal costs: in metres for ``length``, in seconds for ``makespan``."""
        run = self.run
        ps = [p for p, s in enumerate(self.slots) if s is not None]
        tl = np.stack([self.slots[p][0] for p in ps])
        tt = np.stack([self.slots[p][1] for p in ps])
        ok = np.isfinite(tl) & np.isfinite(tt) & ~np.stack([self.slots[p][2] for p in ps])
        if np.isfinite(run.max_length):
            ok &= self.length + tl <= run.max_length
        if np.isfinite(run.endurance):
            ok &= self.seconds + tt <= run.endurance
        key = np.where(ok, tl if run.objective == "length" else tt, np.inf)
        i = key.argmin(axis=0)
        cols = np.arange(key.shape[1])
        self.best_slot = np.asarray(ps)[i]
        self.best_len = tl[i, cols]  # metres
        self.best_time = tt[i, cols]  # seconds
        self.fits = ok[i, cols]


class UAVPlan:
    """A UAV's sorties so far; the last is the one insertions go into.

    Parameters
    ----------
    first
        The UAV's first sortie.
    turnaround
        Seconds between a landing and the next take-off.
    """

    def __init__(self, first: Sortie, turnaround: float):
        self.sorties = [first]
        self.turnaround = turnaround

    @property
    def current(self) -> Sortie:
        return self.sorties[-1]

    def seconds(self) -> float:
        """From the first take-off to the last landing (empty sorties do not fly)."""
        flown = [s.seconds for s in self.sorties if not s.empty]
        return float(sum(flown) + self.turnaround * max(len(flown) - 1, 0))

    def increase(self, sortie_increase: np.ndarray) -> np.ndarray:
        """The UAV's time increase (seconds) for each candidate inserted into its current
        sortie, given the sortie's own increase: an empty sortie adds its take-off, landing
        and the turnaround before it."""
        cur = self.current
        if not cur.empty:
            return sortie_increase
        before = any(not s.empty for s in self.sorties[:-1])
        return (self.turnaround if before else 0.0) + cur.seconds + sortie_increase
