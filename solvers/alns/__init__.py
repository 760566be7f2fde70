"""``alns``: adaptive large neighbourhood search over viewpoint sets and paths.

Beyond the paper: a ruin-and-recreate search that starts from the paper's own plans and makes
them shorter while they keep seeing every coverable target.

1. **Initial plans.**  ``init=pdv``, ``decoupled-a`` or ``best`` (both; the shorter after
   polishing, ``pdv`` on a tie).  Each is polished: redundant viewpoints dropped, the local
   search run over the whole tour, then the set-exchange descent.
2. **One giant tour.**  All UAVs' paths are one cyclic sequence with a separator per UAV
   (:mod:`solvers.alns_search.routing`): take-off and landing are free (or the distance from
   the start position), so 2-opt, or-opt and exchange also move viewpoints between UAVs and
   swap path ends, and an idle UAV is used at no cost.  Costs across flight-graph components
   are infinite, so no path ever crosses one.
3. **Coverage counts** (:mod:`solvers.alns_search.state`): per target the chosen normal
   viewers and the azimuths of the chosen partial viewers (the 120° rule decided from them),
   per viewpoint the targets only it covers — "is this viewpoint redundant?" and "what does
   removing it uncover?" cost only its own views.
4. **The search** (:mod:`solvers.alns_search.search`): destroy (random, related by distance,
   worst detour, a segment of a path, overlapping views, a 1-for-1 swap, a 2-for-1 merge) and
   repair (cheapest insertion by coverage per added distance, in four weightings), redundant
   viewpoints dropped, local search from the changed places, simulated annealing (or
   record-to-record) acceptance, adaptive operator weights; the set-exchange descent on new
   best plans.

5. **Independent starts** (``starts``): the search runs that many times from the polished
   plan, each with its own random stream and the whole ``iterations``, and the best plan is
   kept (:func:`~solvers.alns_search.search.best_of_starts`).  A search that settles in a poor
   basin tends to stay there however long it runs; another stream from the same plan often
   does not (the case that showed it: reports/solver_notes.md).  Start 0 is the single search
   itself.

Distances come from the model's oracle only, as rows from the viewpoints that enter a tour
(:class:`~solvers.alns_search.model.DistanceRows`), never a matrix over all candidates.

Determinism: the work is set by ``iterations`` and the seed (NumPy's PCG64, passed to every
operator), so the same seed and budget give the same plan on any machine.  The clock only caps
it: ``max_seconds`` bounds the search after the initial plans, ``--time-limit`` the whole
solve; a capped run has status ``time_limit`` and ``statistics.stopped_by: "time_limit"``.
When the limit strikes while the initial plan is built, that plan so far is the answer (as
``pdv``'s is).

Sharing a time limit.  With ``--time-limit`` the start must leave the search time to run: the
first initial plan (``pdv`` under ``init=best``: the fallback, and the search needs a plan that
sees everything) may use the whole limit, the second (``decoupled-a``) at most
:data:`INIT_SHARE` of the time left when it starts (``statistics.init_limit_seconds``; cut
there, its best routing so far is still a start when it sees everything), and the polish's
set-exchange descent at most :data:`POLISH_SHARE` of the time left; the rest is the search's.
A start that a share cut short depends on the machine's speed, so the answer is then
``time_limit`` (``stopped_by: "time_limit"``) even when the search ran all its iterations.
Without a limit nothing is shared out and the plans are those of a run without these rules,
to the last digit.

Two runs, behind one seam: :mod:`solvers.alns.paths_run` (the paper's problem, and fleets
whose rules neither limit a sortie nor ask for the makespan) and
:mod:`solvers.alns.missions_run` (the search judged by the sorties the library flies); what
both use is :mod:`solvers.alns.start`.
"""


from __future__ import annotations

from solvers.alns.missions_run import MissionRun
from solvers.alns.paths_run import PathsRun
from solvers.alns.start import INITS
from solvers.alns_search.kernels import KERNELS
from tcover import deadline
from tcover.solver import Capabilities, ChoiceParam, Param

__all__ = ["ALNSSolver"]

ACCEPTS = ("annealing", "record")


class ALNSSolver:
    """Adaptive large neighbourhood search (see the module docstring)."""

    name = "alns"
    description = ("adaptive large neighbourhood search from the paper's plans: ruin and "
                   "recreate of viewpoint sets, set exchanges, 2-opt/or-opt over one giant tour")
    capabilities = Capabilities(cones=True, starts=True, exact=False, launch=True, returns=True,
                                endurance=True, sorties=True, makespan=True)
    #: The search's kernels, compiled before the time limit's clock (tcover.solver.Kernels).
    kernels = (KERNELS,)
    parameters = (
        ChoiceParam("init", "best", "initial plan: pdv, decoupled-a or best (both)", INITS),
        Param("init_solutions", int, 50, "decoupled-a's routing stops after this many "
              "solutions (never by its clock, so the start is the same on any machine)", 1,
              1_000_000),
        Param("iterations", int, 2000, "search iterations (the work; the clock only caps it)",
              0, 100_000_000),
        Param("max_seconds", float, 600.0, "and at the latest after this many seconds of search",
              0.0, 1e7),
        ChoiceParam("accept", "annealing", "acceptance: annealing or record (record-to-record)",
                    ACCEPTS),
        Param("start_worse", float, 0.01, "worsening (share of the length) accepted with "
              "probability 1/2 at the start (annealing) or the record threshold", 0.0, 1.0),
        Param("end_worse", float, 0.0001, "the same at the end of the budget", 0.0, 1.0),
        Param("ruin", float, 0.2, "largest share of the viewpoints one ruin removes", 0.0, 1.0),
        Param("ruin_max", int, 12, "and at most this many", 1, 100_000),
        # 6, not 3: plans of 15 viewpoints then lose up to 40% in one ruin, as ALNS for
        # routing draws (Ropke & Pisinger 2006); how 6 compared with 3: reports/solver_notes.md.
        Param("ruin_min", int, 6, "but up to this many on small plans", 1, 100_000),
        Param("k", int, 8, "nearest tour viewpoints a merge pairs a viewpoint with", 1, 100_000),
        Param("noise", float, 0.1, "relative noise on the recreate scores", 0.0, 1.0),
        Param("decay", float, 0.8, "operator weights: share kept at each update", 0.0, 1.0),
        Param("restart", int, 0, "back to the best plan after this many iterations without "
              "a new one (0: never)", 0, 100_000_000),
        Param("starts", int, 3, "independent searches from the polished plan, each with its "
              "own random stream and the full iterations; the best is kept", 1, 10_000),
    )

    def available(self) -> bool:
        return True

    def solve(self, problem, uavs, params, seed, time_limit):
        clock = deadline.current().within(time_limit)
        with deadline.active(clock):
            rules = problem.rules
            run = MissionRun if rules.limited or rules.objective == "makespan" else PathsRun
            return run(problem, uavs, params, seed, clock).run()
