"""``pdv`` on an instance with a ``fleet`` section (docs/design.md §14; an extension of Listing 1).

Without ``fleet`` nothing here applies: the code path is the paper's (:mod:`solvers.pdv.greedy`),
and its plans are the same to the last digit.  With one, each UAV builds its *sorties*
(:mod:`solvers.pdv.sortie`) one after the other and every insertion goes into its current (last)
sortie:

* **Sorties.**  A UAV with a launch site (``problem.start_nodes[u]``) starts with an empty
  sortie taking off there; there is no spread-out phase.  Without launch sites the spread-out
  phase chooses the bases as the paper's greedy does — several UAVs may share a component, and
  how many each active component gets is the spread-out's choice — among the viewpoints that
  make a sortie on their own (take off there, capture, land), and a UAV's first sortie is its
  base.  With ``return`` a sortie is a closed tour from its take-off point (its launch site or
  base), and every edge-breaking insertion, the closing edge included, keeps it closed;
  nothing is inserted before the take-off point.  Without ``return`` a sortie is an open path
  from its take-off point (which, for a first sortie without a launch site, may itself move: an
  insertion in front of it, as in the paper).
* **Limits.**  An insertion is a candidate only if the sortie, with it, stays within
  ``endurance`` — seconds exactly as :func:`tcover.model.fleet.sortie_time` counts them: the
  take-off climb, the legs, the landing descent and a capture per viewpoint, plus the
  viewpoint's photo seconds, ``problem.photo_seconds`` — and within ``max_length``.  Every
  slot of the sortie (take-off, each edge, landing) is considered and the cheapest one that
  keeps the limits wins (front-most among equal costs).
* **Δ, the insertion cost in the metric.**  For ``objective: length`` it is the length increase
  in metres (the paper's ``Δd``), the slot chosen by length.  For ``objective: makespan`` the
  slot is chosen by the sortie's time increase, and ``Δ`` is the time at which the UAV would
  then land, counted from the earliest time any UAV lands now: ``Δ = T_u + ΔT_u − min_v T_v``
  (``T`` a UAV's time from first take-off to last landing, turnarounds included; ``ΔT_u``
  includes the turnaround and the take-off and landing of a sortie the insertion would open).
  *Why:* for the least-loaded UAV it is its own time increase — the paper's metric on time, so
  a single UAV plans for the shortest flight — while every other UAV also pays its lead over
  the least-loaded one, so work flows to the UAVs that would finish first and the finishing
  times balance.  (How the alternatives compared: reports/solver_notes.md.)
* **New sorties.**  When no viewpoint with ``V > 0`` fits the current sortie of any UAV, each
  UAV whose current sortie is not empty and that has sorties left (``sorties``) opens a new
  one, taking off where its last landed (at its launch site or base with ``return``); the
  metric then chooses among them as among the UAVs.  When none can open one, the run stops
  with status ``partial``; the library counts what is left (``coverage.unreached``).  A sortie
  left empty is not flown.
* **Exactness.**  Ranking uses the rows of the sortie's stops: metres
  (:meth:`~tcover.model.distances.DistanceOracle.site_row`) and seconds out and back along each
  stop's shortest-path tree (``site_time_rows``); never bounded rows.  The leg *into* a stop
  ``y`` is ranked by ``y``'s tree reversed: exact when ``y`` is the launch site (the library
  draws that leg reversed from it), otherwise the time of the path the library flies whenever
  the shortest path is unique.  The chosen insertion is then confirmed with the candidate's own
  rows — every leg exactly as :mod:`tcover.model.missions` draws it — and when that breaks a
  limit the insertion is dropped from that slot (counted in ``statistics.rejected_insertions``)
  and the choice is made again.  So every sortie returned keeps its limits as the library
  recomputes them.
* Status ``feasible`` when all of ``S_c`` is seen, ``time_limit`` when the deadline cut the
  run, ``partial`` when the limits did.  ``statistics.trace`` gains the sortie and the
  insertion's seconds; ``statistics.stopped`` says why the run ended.
"""

from __future__ import annotations

import time

import numpy as np

from solvers.pdv.greedy import GreedyRun
from solvers.pdv.route import best_on_route, better_pick
from solvers.pdv.sortie import Sortie, Stop, UAVPlan
from tcover.deadline import DeadlineExpired
from tcover.model.missions import ground_height, reachable_candidates
from tcover.solver import SolverResult


class FleetRun(GreedyRun):
    """The greedy for an instance with a ``fleet`` section (module docstring)."""

    bounded_allowed = False  # sorties rank on full rows and their shortest-path trees

    def __init__(self, problem, uavs, params, time_limit):
        super().__init__(problem, uavs, params, time_limit)
        fleet = problem.rules
        self.fleet = fleet
        self.objective = fleet.objective
        self.endurance = np.inf if fleet.flight_limit is None else float(fleet.flight_limit)
        self.max_length = np.inf if fleet.max_length is None else float(fleet.max_length)
        speed = fleet.speed
        self.capture = float(speed.capture)
        # each candidate's own photo seconds, beside the capture (all 0 without a camera)
        self.photo = np.asarray(problem.photo_seconds, dtype=np.float64)
        nodes = problem.candidates.graph_node
        rise = np.array([self._rise(n) for n in nodes])
        self.climb_s = rise / speed.climb  # take-off climb to each candidate, seconds
        self.descent_s = rise / speed.descent  # landing descent from it
        self.site_of = {int(n): k for k, n in enumerate(nodes)}
        self.rejected = 0

    def _rise(self, node: int) -> float:
        """Metres from the ground up to graph node ``node``."""
        return max(float(self.problem.graph.xyz[node, 2]) - ground_height(self.problem, node),
                   0.0)

    def photo_of(self, seq, visit) -> float:
        """Seconds of the photos at the viewpoints ``seq`` visits (``visit`` true)."""
        return float(sum(self.photo[s.site] for s, v in zip(seq, visit, strict=True) if v))

    def node_climb(self, node: int) -> float:
        """Seconds of the take-off climb to graph node ``node``."""
        return self._rise(node) / self.fleet.speed.climb

    def node_descent(self, node: int) -> float:
        """Seconds of the landing descent from graph node ``node``."""
        return self._rise(node) / self.fleet.speed.descent

    def _stop(self, node: int) -> Stop:
        """Graph node ``node`` as a sortie's stop, with its metre and second rows."""
        node = int(node)
        self.rows_requested += 1
        oracle = self.problem.distances
        dist = oracle.site_row(node)
        out, back = oracle.site_time_rows(node)
        return Stop(node, self.site_of.get(node, -1), dist, out, back)

    # -- the UAVs' first sorties ---------------------------------------------------------------

    def _launch_plans(self) -> list[UAVPlan | None]:
        """Every UAV's empty first sortie from its launch site."""
        closed = self.fleet.return_to_launch
        stops: dict[int, Stop] = {}
        plans = []
        try:
            for node in self.problem.start_nodes:
                node = int(node)
                if node not in stops:
                    stops[node] = self._stop(node)
                launch = stops[node]
                plans.append(UAVPlan(Sortie(self, launch, False, launch, closed, False),
                                     self.fleet.turnaround))
        except DeadlineExpired:
            self.timed_out = True
            return [None] * self.uavs
        return plans

    def _spread_plans(self) -> list[UAVPlan | None]:
        """The UAVs' bases by the spread-out phase, each the first sortie's first viewpoint."""
        blocked = ~reachable_candidates(self.problem, None) & ~self.chosen
        self.chosen |= blocked  # a base must be a sortie on its own
        routes = self._spread()
        self.chosen &= ~blocked
        closed = self.fleet.return_to_launch
        plans: list[UAVPlan | None] = []
        for route in routes:
            if route is None:
                plans.append(None)
                continue
            k = route.stops[0]
            head = self._stop(self.problem.candidates.graph_node[k])  # cached: no new row
            plans.append(UAVPlan(Sortie(self, head, True, None, closed, not closed),
                                 self.fleet.turnaround))
        return plans

    # -- allocation ----------------------------------------------------------------------------

    def _costs(self, plans) -> list[np.ndarray | None]:
        """Per UAV the insertion cost ``Δ`` of every candidate into its current sortie at the
        slot :meth:`Sortie.rank` chose (module docstring): metres for ``length``; for
        ``makespan``, seconds from the earliest time any UAV lands now to the time this UAV
        would land with the candidate."""
        if self.objective == "length":
            return [None if plan is None else np.maximum(plan.current.best_len, 0.0)
                    for plan in plans]
        times = [None if plan is None else plan.seconds() for plan in plans]
        earliest = min((t for t in times if t is not None), default=0.0)
        return [None if plan is None else
                np.maximum(now + plan.increase(plan.current.best_time) - earliest, 0.0)
                for plan, now in zip(plans, times, strict=True)]

    def _choose_fleet(self, plans) -> tuple[int, int] | None:
        """The (candidate, UAV) maximising ``V^alpha / Δ^(1-alpha)`` over candidates with
        ``V > 0`` that fit the UAV's current sortie; free insertions first when
        ``alpha < 1``; ties to the lower candidate, then the lower UAV (as :meth:`_choose`)."""
        gain = self._gains()
        best = None
        for u, cost in enumerate(self._costs(plans)):
            if cost is None:
                continue
            ok = (gain > 0) & plans[u].current.fits & np.isfinite(cost)
            if not ok.any():
                continue
            key, k = best_on_route(gain, cost, ok, self.alpha < 1, self._pdv)
            if better_pick(key, k, best):
                best = (key, k, u)
        return None if best is None else (best[1], best[2])

    def _open_sorties(self, plans) -> bool:
        """A new sortie for every UAV whose current one is not empty and has sorties left."""
        opened = False
        for plan in plans:
            if plan is None or plan.current.empty or len(plan.sorties) >= self.fleet.sorties:
                continue
            cur = plan.current
            head = cur.seq[0] if cur.closed else cur.seq[-1]
            plan.sorties.append(Sortie(self, head, False, cur.launch, cur.closed, False))
            opened = True
        return opened

    def _insert(self, plans, k: int, u: int) -> None:
        """Candidate ``k`` into UAV ``u``'s current sortie at its chosen slot, once its exact
        legs confirm the limits; otherwise that slot is banned for it."""
        cur = plans[u].current
        p = int(cur.best_slot[k])
        gain, dlen, dt = float(self.seen.gain[k]), float(cur.best_len[k]), \
            float(cur.best_time[k])
        stop = self._stop(self.problem.candidates.graph_node[k])
        trial = cur.trial(stop, p)
        if not cur.limits_hold(trial):  # an estimated leg was not the leg flown
            self.rejected += 1
            cur.ban(k, p)
            return
        cur.insert(p, trial)
        self.chosen[k] = True
        self.seen.see(k)
        self.trace.append(["allocate", k, u, len(plans[u].sorties) - 1, gain, dlen, dt])
        self._progress()

    def _allocate_to_sorties(self, plans) -> str:
        """The allocation phase into the UAVs' current sorties, opening new ones when nothing
        fits; returns why it stopped (``statistics.stopped``)."""
        try:
            while self.seen.remaining and not self._late():
                picked = self._choose_fleet(plans)
                if picked is not None:
                    self._insert(plans, *picked)
                elif not self._open_sorties(plans):
                    stuck = self.fleet.limited and (self._gains() > 0).any()
                    return "nothing fits" if stuck else "nothing sees more"
        except DeadlineExpired:
            self.timed_out = True
        return "time limit" if self.timed_out and self.seen.remaining else "everything seen"

    def _run(self) -> SolverResult:
        start = time.perf_counter()
        seconds_before = self.problem.distances.seconds
        plans = (self._launch_plans() if self.problem.start_nodes is not None
                 else self._spread_plans())
        spread_s = time.perf_counter() - start
        stopped = self._allocate_to_sorties(plans)
        return self._sortie_result(plans, stopped, spread_s, seconds_before)

    def _sortie_result(self, plans, stopped: str, spread_s: float,
                       seconds_before: float) -> SolverResult:
        """The sorties and their statistics (``spread_s``: seconds of the first sorties;
        ``seconds_before``: the oracle's search seconds when the run began)."""
        if not self.seen.remaining:
            status = "feasible"
        elif self.timed_out:
            status = "time_limit"
        else:
            status = "partial" if stopped == "nothing fits" else "infeasible"
        sorties = [[] if plan is None else [s.visits for s in plan.sorties] for plan in plans]
        trace = [t if t[0] != "spread" else [t[0], t[1], t[2], 0, t[3], t[4], None]
                 for t in self.trace]
        oracle = self.problem.distances
        return SolverResult.of_sorties(sorties, status, statistics={
            "spread_points": self.spread_points,
            "allocation_steps": sum(1 for t in self.trace if t[0] == "allocate"),
            "trace": trace,
            "trace_columns": ["phase", "candidate", "uav", "sortie", "gain", "insertion_m",
                              "insertion_s"],
            "unseen_left": self.seen.remaining,
            "stopped": stopped,
            "rejected_insertions": self.rejected,
            "sorties_per_uav": [0 if plan is None else
                                sum(not s.empty for s in plan.sorties) for plan in plans],
            "distance_rows": self.rows_requested,
            "distance_seconds": oracle.seconds - seconds_before,
            "spread_seconds": spread_s,
        })
