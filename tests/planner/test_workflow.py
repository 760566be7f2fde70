"""The export workflow as a library call: a verified plan becomes missions and a fence, a plan
that does not verify becomes nothing, and every warning is said as it arises."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tcover.errors import InputError
from tcover.formats.geo import local_georeference
from tcover.planner.workflow import ExportOptions, prepare_export
from tcover.solve import solve

GEOREF = local_georeference(8.5, 47.4)


@pytest.fixture(scope="module")
def demo_plan(demo_problem):
    return solve(demo_problem, "pdv", seed=0)


def test_a_verified_plan_gives_a_mission_per_flying_uav_and_a_fence(demo_problem, demo_plan):
    said = []
    prepared = prepare_export(demo_problem, demo_plan, GEOREF, ExportOptions(), said.append)
    assert prepared.refused is None and prepared.report.valid
    assert prepared.solution is demo_plan and not prepared.simplified
    assert len(prepared.missions) == sum(1 for p in demo_plan.uavs if len(p.viewpoints))
    assert prepared.nofly is not None and prepared.nofly.polygons
    assert said == prepared.warnings


def test_a_plan_that_does_not_verify_is_refused_with_its_report(demo_problem, demo_plan):
    moved = demo_plan.uavs[0]
    flight = moved.flight.copy()
    flight[:, 2] += 500.0  # far above the hidden ceiling
    forged = dataclasses.replace(demo_plan, uavs=(dataclasses.replace(moved, flight=flight),)
                                 + demo_plan.uavs[1:])
    prepared = prepare_export(demo_problem, forged, GEOREF, ExportOptions())
    assert prepared.refused is not None and not prepared.refused.valid
    assert prepared.missions == [] and prepared.nofly is None


def test_simplified_flights_are_verified_again_and_no_fence_is_made_without_one(demo_problem,
                                                                                 demo_plan):
    options = ExportOptions(simplify=True, simplified_from="plan.json", fence=None)
    prepared = prepare_export(demo_problem, demo_plan, GEOREF, options)
    assert prepared.refused is None and prepared.simplified and prepared.nofly is None
    assert prepared.solution.statistics["simplified"] == {"from": "plan.json"}
    assert sum(len(p.flight) for p in prepared.solution.uavs) <= \
        sum(len(p.flight) for p in demo_plan.uavs)
    assert np.isfinite(prepared.solution.total_length)


def test_too_many_items_are_refused_naming_the_parameter(demo_problem, demo_plan):
    with pytest.raises(InputError, match=r"^max_items: uav\d+ has \d+ items, more than 3"):
        prepare_export(demo_problem, demo_plan, GEOREF, ExportOptions(max_items=3))
