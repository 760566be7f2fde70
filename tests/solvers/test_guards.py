"""The greedy guard set shared by the decoupled baselines, against an exact set cover."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import instances
from conftest import build, instance_dict
from solvers.shared.guards import exact_guard_count, exact_guards, greedy_bound, greedy_guards
from tcover import deadline
from tcover.model.coverage import SeenTracker, coverable_by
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

    code = ("from solvers.shared.highs import quiet_highs\n"
            "h = quiet_highs(); h.addVar(0, 1); h.run(); print('ok')")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout == "ok\n"


# -- the exact guard set (cvxpy + HiGHS) ---------------------------------------------------------

#: Generated terrains with viewing cones (the benchmark's setting: partial pairs matter).
SMALL_CONES = [instance_dict(name=f"{family}-{seed}-cones",
                             terrain={"generator": {"family": family, "seed": seed, "rows": 12,
                                                    "cols": 14, "relief": 50}, "cell_size": 10},
                             outposts=[{"x": 10, "y": 60, "mast": 4}],
                             sensor={"range": 60, "cones": {"theta0_deg": 35,
                                                            "theta_max_deg": 70}})
               for family, seed in [("hills", 2), ("valleys", 1), ("ridges", 2)]]

#: Shipped instances: the small suite (one with cones and starts) and the cone test instance.
SHIPPED = [instances.small_suite(name)() for name in
           ("small-01-hills", "small-04-flat", "small-09-ridges", "small-21-undulations")] \
    + [instances.cones()]


def _brute_force(problem, wanted, allowed_idx):
    """The fewest of ``allowed_idx`` that see all of ``wanted`` (library coverage rules)."""
    for size in range(0, len(allowed_idx) + 1):
        for subset in itertools.combinations(allowed_idx, size):
            seen = coverable_by(problem.visibility, problem.candidates, np.array(subset, int))
            if (seen | ~wanted).all():
                return size
    raise AssertionError("no cover")


@pytest.mark.parametrize("name,seed", [("small-hills", 0), ("small-hills", 1), ("cones", 0),
                                       ("cones", 1), ("cones", 2), ("two-shadows", 0)])
def test_exact_guards_equal_brute_force_on_tiny_cases(name, seed):
    """Eleven random candidates that see something; the targets they can see together."""
    problem = build(instances.NAMED[name]())
    cov = problem.coverage.coverable
    seeing = np.flatnonzero(problem.visibility.dense()[:, cov].any(axis=1)
                            | (problem.visibility.dense(partial=True)[:, cov].any(axis=1)
                               if problem.visibility.cones is not None else False))
    pick = np.sort(np.random.default_rng(seed).choice(seeing, min(11, len(seeing)),
                                                      replace=False))
    allowed = np.zeros(problem.candidates.count, bool)
    allowed[pick] = True
    wanted = cov & coverable_by(problem.visibility, problem.candidates, pick)
    guards, unseen, info = exact_guards(problem, wanted, allowed)
    assert info.method == "exact" and info.optimal and unseen == 0
    assert allowed[guards].all() and len(set(guards)) == len(guards)
    assert (coverable_by(problem.visibility, problem.candidates, np.array(guards))
            | ~wanted).all()
    assert len(guards) == _brute_force(problem, wanted, [int(k) for k in pick])
    # Targets no allowed candidate sees are counted unseen, not a reason to fail.
    guards2, unseen2, info2 = exact_guards(problem, cov, allowed)
    assert info2.optimal and unseen2 == int((cov & ~wanted).sum())
    assert len(guards2) == len(guards)


@pytest.mark.parametrize("data", SHIPPED + SMALL + SMALL_CONES, ids=lambda d: d["name"])
def test_exact_guards_are_a_proven_cover_no_larger_than_greedy(data):
    problem = build(data)
    cov = problem.coverage.coverable
    greedy, _ = greedy_guards(problem, cov)
    guards, unseen, info = exact_guards(problem, cov)
    assert info.method == "exact" and info.optimal and info.bound == len(guards)
    assert unseen == 0 and len(set(guards)) == len(guards)
    assert len(guards) <= len(greedy)
    seen = reference_seen(problem, problem.candidates.xyz[guards], cov)
    assert (seen == cov).all()  # the verifier's own count
    # The highspy model of the same cover (no reductions, pairs per target) agrees.
    optimum, proven = exact_guard_count(problem, cov, time_limit=30)
    assert not proven or optimum == len(guards)


def test_exact_guards_follow_the_tracker_in_greedy_order():
    """The set is returned in greedy order over itself: gains never rise, and a caller's
    tracker has seen all of it."""
    problem = build(instances.demo())
    cov = problem.coverage.coverable
    tracker = SeenTracker(problem.visibility, problem.candidates, cov, 1.0)
    guards, unseen, info = exact_guards(problem, cov, tracker=tracker)
    assert info.optimal and unseen == 0 and tracker.remaining == 0
    replay = SeenTracker(problem.visibility, problem.candidates, cov, 1.0)
    gains = []
    for g in guards:
        gains.append(replay.gain[g])
        replay.see(g)
    assert gains == sorted(gains, reverse=True)


def test_exact_guards_fall_back_to_greedy_when_the_deadline_has_passed():
    problem = build(instances.cones())
    cov = problem.coverage.coverable
    with deadline.active(deadline.Deadline(0)):
        guards, unseen, info = exact_guards(problem, cov)
    assert info.method == "greedy-fallback" and not info.optimal
    assert info.status == "deadline before the model"
    assert guards == [] and unseen == int(cov.sum())  # the greedy, cut by the same deadline


def test_exact_guards_cut_by_their_time_limit_still_cover():
    """HiGHS stopped at once: its incumbent if no larger than greedy, else the greedy set;
    either way a cover, and optimality is not claimed."""
    problem = build(SMALL_CONES[0])
    cov = problem.coverage.coverable
    greedy, _ = greedy_guards(problem, cov)
    guards, unseen, info = exact_guards(problem, cov, seconds=0.0)
    assert unseen == 0 and len(guards) <= len(greedy)
    assert (coverable_by(problem.visibility, problem.candidates, np.array(guards)) | ~cov).all()
    if info.method == "greedy-fallback":
        assert guards == greedy
    else:
        assert not info.optimal or info.bound == len(guards)


def test_exact_guards_print_nothing_to_standard_output():
    """cvxpy's HiGHS prints a banner at its first Highs(); it must not reach stdout."""
    import subprocess
    import sys

    code = ("import instances\n"
            "from conftest import build\n"
            "from solvers.shared.guards import exact_guards\n"
            "p = build(instances.cones())\n"
            "g, u, info = exact_guards(p, p.coverage.coverable)\n"
            "print(info.method)")
    import pathlib
    here = pathlib.Path(__file__).parent.parent
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True, cwd=here)
    assert result.stdout == "exact\n"
