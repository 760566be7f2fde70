"""Where the coverable set falls short: how much of the ground ``S_c`` is, and where the
uncoverable targets are lost (``tcover info``'s and ``solve``'s warnings)."""

from __future__ import annotations

import dataclasses
import types

import numpy as np

from tcover.model.coverage import coverable_by
from tcover.model.visibility import Targets, view_bits

#: ``info`` and ``solve`` warn when ``|S_c|`` is less than this share of the targets.
SMALL_COVERABLE_SHARE = 0.25


#: They warn when more than this share of the uncoverable targets is seen by flyable nodes that
#: are not candidates (lost to the candidate budget, not to the outposts) ...
CANDIDATE_LOSS_SHARE = 0.5


#: ... and those targets are at least this share of all targets.
CANDIDATE_LOSS_MIN_SHARE = 0.01


#: Flyable nodes that are not candidates whose visibility rows are computed to find what the
#: candidate budget loses: all of them when there are no more, else this many spread evenly
#: over them (the count is then a lower bound).
BUDGET_SAMPLE = 256


def coverage_check(problem, uavs: int | None = None) -> dict:
    """How much of the ground ``S_c`` is, and where the uncoverable targets are lost: to the
    components without a UAV, to the candidate budget (targets some flyable node of an active
    component sees but no candidate does: the visibility rows of the flyable nodes that are not
    candidates, all of them or :data:`BUDGET_SAMPLE` spread over them), or to the rest (the
    outposts, the terrain, the sensor).  Returns the figures (JSON-ready) and ``warnings``, one
    line each (without the ``tcover: warning:`` prefix)."""
    cov = problem.coverage if uavs is None else problem.coverage_for(uavs)
    vis, graph, cands = problem.visibility, problem.graph, problem.candidates
    instance = problem.instance
    targets = vis.n_targets
    flyable = graph.n_flyable
    is_candidate = np.zeros(flyable, dtype=bool)
    is_candidate[cands.graph_node[cands.graph_node < flyable]] = True
    active = np.isin(graph.component[:flyable], np.asarray(cov.active_components, dtype=np.int64))
    pool = np.flatnonzero(active & ~is_candidate)
    chosen = pool
    if pool.size > BUDGET_SAMPLE:
        chosen = pool[np.unique(np.linspace(0, pool.size - 1, BUDGET_SAMPLE).round()
                                .astype(np.int64))]
    lost = 0
    if chosen.size and targets:
        rows = Targets(flat=vis.target_flat, xyz=vis.target_xyz, normals=vis.normals,
                       tangent_u=vis.tangent_u, tangent_v=vis.tangent_v)
        normal, partial = view_bits(problem.terrain, graph.xyz[chosen], rows, instance.sensor)
        sample = dataclasses.replace(vis, normal_bits=normal, partial_bits=partial)
        points = types.SimpleNamespace(xyz=graph.xyz[chosen])
        seen = coverable_by(sample, points, np.arange(chosen.size))  # the model's own rules
        lost = int((seen & ~cov.coverable).sum())
    cones = instance.sensor.cones is not None
    exact = chosen.size == pool.size and not cones  # with cones: pairs within the sample only
    share = cov.n_coverable / targets if targets else 1.0
    figures = {
        "coverable_share": round(share, 6),
        "small_share_threshold": SMALL_COVERABLE_SHARE,
        "uncoverable": cov.n_uncoverable,
        "lost_to_inactive_components": cov.n_lost_to_inactive,
        "lost_to_candidates": lost,
        "lost_to_candidates_exact": bool(exact),
        "flyable_not_candidates": int(pool.size),
        "flyable_checked": int(chosen.size),
    }
    spec = instance.candidates
    budget = (f"a smaller candidates.stride (now {cands.stride})"
              + (f" or a larger candidates.max (now {spec.max})" if spec.max is not None else ""))
    how = ("exact: every flyable node that is not a candidate checked" if exact else
           f"at least: {chosen.size:,} of the {pool.size:,} flyable nodes that are not "
           "candidates checked" + (", partial views paired among them only" if cones else ""))
    warnings = []
    if targets and share < SMALL_COVERABLE_SHARE:
        hints = []
        if lost:  # some flyable node sees what no candidate does
            hints.append(budget)
        if cones:
            hints.append("wider viewing cones (sensor.cones theta_max_deg)")
        if cov.n_lost_to_inactive:
            hints.append(f"more UAVs (--uavs; {cov.n_lost_to_inactive:,} targets are seen only "
                         "from components without one)")
        if not hints:
            hints.append("the outposts expose the rest: tcover exposure shows where")
        warnings.append(f"|S_c| is only {cov.n_coverable:,} of {targets:,} targets "
                        f"({share:.1%}, below {SMALL_COVERABLE_SHARE:.0%}): a plan that sees all "
                        f"of S_c sees little of the ground; try {'; '.join(hints)}")
    if (cov.n_uncoverable and lost > CANDIDATE_LOSS_SHARE * cov.n_uncoverable
            and lost >= CANDIDATE_LOSS_MIN_SHARE * targets):
        warnings.append(f"{lost:,} of the {cov.n_uncoverable:,} uncoverable targets "
                        f"({lost / cov.n_uncoverable:.0%}) are seen from flyable nodes that are "
                        f"not candidates ({how}): they are lost to the candidate budget, not to "
                        f"the outposts; {budget} covers them"
                        + ("" if not cones else ", as do wider viewing cones"))
    figures["warnings"] = warnings
    return figures
