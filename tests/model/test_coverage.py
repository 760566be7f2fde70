"""The coverable set S_c and the components that get a UAV (paper Fig. 2)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from conftest import build, instance_dict
from tcover.model.coverage import coverable_by
from tcover.model.visibility import views_opposite


@pytest.fixture(scope="module")
def two_shadows():
    """Paper Fig. 2: an outpost between two hills; only the ground behind each hill is hidden,
    so the exposure surface splits into two isolated regions."""
    y, x = np.mgrid[0:20, 0:40].astype(float)
    hills = (40 * np.exp(-((x - 9) ** 2 + (y - 10) ** 2) / 18.0)
             + 40 * np.exp(-((x - 31) ** 2 + (y - 10) ** 2) / 18.0))
    return instance_dict(name="two-shadows",
                         terrain={"heights": hills.round(3).tolist(), "cell_size": 10},
                         outposts=[{"x": 200, "y": 100, "mast": 3}], uavs=1,
                         flight={"clearance": 2, "max_agl": 60, "margin": 1})


def test_isolated_regions_are_separate_components(two_shadows):
    problem = build(two_shadows)
    g = problem.graph
    assert g.n_components == 2
    cols = g.node_flat % 40
    # One region lies behind each hill; no component spans the exposed middle.
    for c in range(2):
        side = cols[g.component == c] < 20
        assert side.all() or not side.any()
    assert not ((cols > 14) & (cols < 26)).any()


def test_with_fewer_uavs_than_components_the_lost_targets_are_reported(two_shadows):
    one = build(two_shadows)
    two = build(two_shadows, uavs=2)
    assert len(one.coverage.active_components) == 1
    assert len(two.coverage.active_components) == 2
    lost = one.coverage.n_lost_to_inactive
    assert lost > 50
    assert two.coverage.n_lost_to_inactive == 0
    assert one.coverage.n_coverable + lost == two.coverage.n_coverable
    assert one.coverage.n_uncoverable == one.visibility.n_targets - one.coverage.n_coverable
    assert (one.coverage.coverable <= two.coverage.coverable).all()
    # The UAV goes to the component that covers more.
    alone = [coverable_by(one.visibility, one.candidates,
                          np.flatnonzero(one.candidates.component == c)).sum() for c in (0, 1)]
    assert one.coverage.active_components == (int(np.argmax(alone)),)
    assert one.summary()["uncoverable_inactive_components"] == lost


def test_coverage_for_another_uav_count_matches_a_fresh_build(two_shadows):
    one = build(two_shadows)
    np.testing.assert_array_equal(one.coverage_for(2).coverable, build(two_shadows, uavs=2)
                                  .coverage.coverable)


def test_partial_pairs_count_exactly_as_the_reference_rule(cone_problem):
    vis, cands = cone_problem.visibility, cone_problem.candidates
    opposite = vis.cones.opposite_deg
    normal, partial = vis.dense(), vis.dense(partial=True)
    rng = np.random.default_rng(5)
    for chosen in [np.arange(cands.count), rng.choice(cands.count, 12, replace=False),
                   rng.choice(cands.count, 4, replace=False)]:
        fast = coverable_by(vis, cands, chosen)
        for p in range(vis.n_targets):
            seen = normal[chosen, p].any() or any(
                views_opposite(vis.target_xyz[p], vis.normals[p], cands.xyz[a], cands.xyz[b],
                               opposite)
                for a, b in itertools.combinations(chosen[partial[chosen, p]], 2))
            assert fast[p] == seen, p
    assert coverable_by(vis, cands, np.arange(0)).sum() == 0


def test_targets_seen_only_partially_from_one_side_are_uncoverable(cone_problem):
    vis, cov = cone_problem.visibility, cone_problem.coverage
    only_partial = ~vis.dense().any(axis=0) & vis.dense(partial=True).any(axis=0)
    assert only_partial.any()
    # Every target with a partial view but no normal one is coverable only through a pair.
    assert (cov.coverable[only_partial] <= (vis.dense(partial=True)[:, only_partial].sum(0) >= 2)
            ).all()
