"""Building the whole model: stages, timings, start positions and the memory estimate."""

from __future__ import annotations

import json

import pytest

from conftest import build, instance_dict
from tcover.errors import InputError
from tcover.formats.instance import parse_instance
from tcover.model.problem import PAPER_RULES, check_memory, estimate_build_bytes


def test_every_stage_is_built_and_timed(hills_problem):
    assert set(hills_problem.timings) == {"terrain", "exposure", "flight_graph", "candidates",
                                          "visibility", "coverage"}
    assert all(v >= 0 for v in hills_problem.timings.values())
    s = hills_problem.summary()
    assert s["targets"] == 16 * 20
    assert s["flyable"] == hills_problem.candidates.count  # stride 1: every flyable node
    assert s["coverable"] + s["uncoverable"] == s["targets"]


def test_candidates_follow_the_stride_and_the_budget():
    wide = build(instance_dict(candidates={"stride": 3}))
    rows, cols = divmod(wide.graph.node_flat[wide.candidates.graph_node], 20)
    lattice = (rows % 3 == 0) & (cols % 3 == 0)
    # Off-lattice candidates are only the representatives of components the lattice misses.
    assert len(set(wide.candidates.component[~lattice])) == (~lattice).sum()
    assert set(wide.candidates.component) == set(range(wide.graph.n_components))
    capped = build(instance_dict(candidates={"max": 25}))
    assert capped.candidates.count <= 25 and capped.candidates.stride >= 2


def test_start_positions_map_to_flyable_graph_nodes(hills_problem):
    flyable = hills_problem.graph.node_flat[:2]
    xs, ys = hills_problem.terrain.node_xy(flyable)
    problem = build(instance_dict(starts=[[float(xs[0]) + 2, float(ys[0]) + 3],
                                          [float(xs[1]), float(ys[1])]]))
    assert problem.start_nodes.tolist() == [0, 1]


def test_a_uav_count_that_does_not_match_the_starts_is_refused():
    with pytest.raises(InputError, match="start positions"):
        build(instance_dict(starts=[[0, 0], [10, 10]]), uavs=3)
    with pytest.raises(InputError, match="at least 1"):
        build(instance_dict(), uavs=0)


def test_a_grid_too_large_for_memory_is_refused_before_anything_is_allocated():
    inst = parse_instance(json.dumps(instance_dict()))
    need = estimate_build_bytes((16, 20), inst)
    check_memory((16, 20), inst, available=2 * need)
    with pytest.raises(InputError, match=r"terrain: a 16×20 grid needs about"):
        check_memory((16, 20), inst, available=need)
    # Candidates dominate: a stride or budget shrinks the estimate.
    big = parse_instance(json.dumps(instance_dict(candidates={"stride": 1})))
    capped = parse_instance(json.dumps(instance_dict(candidates={"max": 10})))
    assert estimate_build_bytes((2000, 2000), capped) < estimate_build_bytes((2000, 2000), big)


def test_a_budget_below_the_component_count_ends_with_at_most_that_many_candidates():
    """More hidden components than ``candidates.max``: the stride stops growing once the lattice
    is a single node (it used to grow for ever), and the budget still holds."""
    data = instance_dict(
        name="many-components",
        terrain={"generator": {"family": "valleys", "seed": 0, "rows": 20, "cols": 23,
                               "relief": 60}, "cell_size": [10, 12]},
        outposts=[{"x": 40, "y": 50, "mast": 5}], uavs=2,
        flight={"clearance": 5, "max_agl": 80, "margin": 1, "levels": 2},
        candidates={"max": 3})
    problem = build(data)
    assert problem.graph.n_components > 3  # the case that looped
    assert 1 <= problem.candidates.count <= 3


def test_the_papers_problem_is_the_mission_rules_with_their_defaults():
    paper = build(instance_dict())
    assert not paper.missions and paper.rules is PAPER_RULES
    assert (paper.rules.sorties, paper.rules.endurance, paper.rules.max_length,
            paper.rules.return_to_launch, paper.rules.objective, paper.rules.launch) == \
        (1, None, None, False, "length", None)
    fleet = {"speed": {"cruise": 10, "climb": 2, "descent": 2, "capture": 1}, "sorties": 3,
             "endurance": 900, "return": True}
    missions = build(instance_dict(fleet=fleet))
    assert missions.missions and missions.rules is missions.instance.fleet
    assert (missions.rules.sorties, missions.rules.endurance, missions.rules.return_to_launch) \
        == (3, 900, True)
