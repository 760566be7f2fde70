"""The greedy guard set shared by the decoupled baselines, against an exact set cover."""

from __future__ import annotations

import numpy as np
import pytest

import instances
from conftest import build, instance_dict
from solvers.guards import exact_guard_count, greedy_bound, greedy_guards
from tcover.coverage import SeenTracker
from tcover.verify import reference_seen

#: Small instances where HiGHS proves the minimum guard set quickly (no cones).
SMALL = [instance_dict(name=f"{family}-{seed}",
                       terrain={"generator": {"family": family, "seed": seed, "rows": 12,
                                              "cols": 14, "relief": 50}, "cell_size": 10},
                       outposts=[{"x": 10, "y": 60, "mast": 4}], sensor={"range": 60})
         for family, seed in [("hills", 1), ("valleys", 2), ("ridges", 3), ("undulations", 4),
                              ("mixed", 5)]]


@pytest.mark.parametrize("data", SMALL + [instances.cones(), instances.demo()],
                         ids=lambda d: d["name"])
def test_greedy_guards_cover_s_c_by_the_verifiers_count(data):
    problem = build(data)
    cov = problem.coverage.coverable
    guards, unseen = greedy_guards(problem, cov)
    assert unseen == 0
    seen = reference_seen(problem, problem.candidates.xyz[guards], cov)
    assert (seen == cov).all()
    assert len(set(guards)) == len(guards)


@pytest.mark.parametrize("data", SMALL, ids=lambda d: d["name"])
def test_greedy_is_within_the_harmonic_bound_of_the_exact_cover(data):
    problem = build(data)
    cov = problem.coverage.coverable
    guards, _ = greedy_guards(problem, cov)
    optimum, proven = exact_guard_count(problem, cov)
    assert proven
    assert optimum <= len(guards) <= greedy_bound(problem, cov) * optimum
    # The exact count really is a cover's size and no smaller set covers (HiGHS is exact).
    assert optimum >= 1


def test_exact_cover_with_partial_pairs_is_no_larger_than_greedy():
    problem = build(instances.cones())
    cov = problem.coverage.coverable
    optimum, proven = exact_guard_count(problem, cov)
    assert proven and 1 <= optimum <= len(greedy_guards(problem, cov)[0])


def test_guards_are_only_taken_from_allowed_candidates():
    problem = build(instances.demo())
    cands = problem.candidates
    allowed = cands.component == problem.coverage.active_components[0]
    wanted = np.zeros(problem.visibility.n_targets, bool)
    wanted[problem.visibility.dense()[allowed].any(axis=0)] = True
    wanted &= problem.coverage.coverable
    guards, unseen = greedy_guards(problem, wanted, allowed)
    assert unseen == 0 and allowed[guards].all() and len(guards) >= 2
    # Replayed: each pick saw the most unseen targets among allowed candidates, so the gains
    # never rise.
    tracker = SeenTracker(problem.visibility, cands, wanted, 1.0)
    gains = []
    for g in guards:
        best = np.where(allowed, tracker.gain, 0).max()
        assert tracker.gain[g] == best
        gains.append(best)
        tracker.see(g)
        allowed[g] = False
    assert gains == sorted(gains, reverse=True)


def test_highs_prints_nothing_to_standard_output():
    """HiGHS's constructor banner must not reach stdout (it would break --json output)."""
    import subprocess
    import sys

    code = ("from solvers.guards import quiet_highs\n"
            "h = quiet_highs(); h.addVar(0, 1); h.run(); print('ok')")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout == "ok\n"
