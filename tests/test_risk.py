"""Monte Carlo worlds within the errors (tcover.risk, tcover risk): the same seed draws the same
worlds, robust plans stay hidden in worlds within their bounds while today's plans are seen, and
the command writes what it says."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ROOT
from tcover.cli import main
from tcover.formats.instance import parse_instance
from tcover.formats.solution import read_solution, write_solution
from tcover.model.problem import build_problem
from tcover.risk import ErrorModel, assess_risk, stated_errors
from tcover.solve import solve
from tcover.verify import verify_solution

DEMO = ROOT / "instances" / "demo.json"
#: Errors stated on the demo (metres): outposts, masts, DEM, navigation horizontal / vertical.
ERRORS = {"position_error": 10.0, "mast_error": 1.0}


def robust_demo() -> dict:
    data = json.loads(DEMO.read_text())
    for o in data["outposts"]:
        o.update(ERRORS)
    data["terrain"]["vertical_error"] = 1.0
    data["flight"]["navigation_error"] = {"horizontal": 2.0, "vertical": 1.0}
    data["name"] = "demo-robust"
    return data


@pytest.fixture(scope="module")
def plans(demo_problem):
    """Today's demo plan and the robust demo's, with the robust instance and its terrain."""
    robust = parse_instance(json.dumps(robust_demo()))
    problem = build_problem(robust)
    return demo_problem, solve(demo_problem, "pdv"), problem, solve(problem, "pdv")


def test_a_robust_plan_verifies_in_every_world_it_states(plans):
    _, _, problem, robust_plan = plans
    report = verify_solution(problem.instance, robust_plan, problem)
    assert report.valid and report.seen == report.coverable
    assert "outposts within 10 m" in report.worlds and "DEM ±1 m" in report.worlds


def test_todays_plan_is_refused_by_the_robust_instance(plans):
    today, plan, problem, _ = plans
    report = verify_solution(problem.instance, plan, problem, check_digest=False)
    kinds = {v.kind for v in report.violations}
    assert not report.valid and "seen" in kinds
    assert any("in some world the errors allow" in v.message for v in report.violations)


def test_robust_plans_stay_hidden_in_worlds_within_their_bounds_and_todays_do_not(plans):
    today, plan, problem, robust_plan = plans
    errors = stated_errors(problem.instance, problem.terrain)
    assert errors == ErrorModel(10.0, 1.0, 0.5, 1.0, 200.0, 2.0, 1.0)
    robust = assess_risk(today.instance, today.terrain, robust_plan, errors, 150, seed=3)
    nominal = assess_risk(today.instance, today.terrain, plan, errors, 150, seed=3)
    assert robust.seen_worlds == robust.outside_worlds == 0 and robust.seen_length.sum() == 0
    assert nominal.seen_worlds > 100 and nominal.seen_length.mean() > 10
    seen = np.concatenate(nominal.segment_seen)
    assert seen.max() > 0.5 and (seen >= 0).all() and (seen <= 1).all()


def test_without_errors_a_verified_plan_is_never_seen(plans):
    today, plan, _, _ = plans
    risk = assess_risk(today.instance, today.terrain, plan, ErrorModel(), 5, seed=0)
    assert risk.seen_worlds == risk.outside_worlds == 0


def test_the_same_seed_draws_the_same_worlds(plans):
    today, plan, problem, _ = plans
    errors = stated_errors(problem.instance, problem.terrain)
    first = assess_risk(today.instance, today.terrain, plan, errors, 20, seed=7)
    again = assess_risk(today.instance, today.terrain, plan, errors, 20, seed=7)
    other = assess_risk(today.instance, today.terrain, plan, errors, 20, seed=8)
    assert first.to_dict(errors, 7) == again.to_dict(errors, 7)
    assert first.seen_length.tolist() != other.seen_length.tolist()


def test_the_command_prints_writes_the_figures_and_a_map(plans, tmp_path, capsys):
    today, plan, _, _ = plans
    solution = tmp_path / "plan.json"
    write_solution(plan, solution)
    out, image = tmp_path / "risk.json", tmp_path / "risk.png"
    argv = ["risk", str(DEMO), str(solution), "--worlds", "12", "--seed", "4",
            "--outpost-error", "10", "--mast-error", "1", "--dem-error", "1",
            "--navigation", "2,1", "--coverage", "-o", str(out), "--map", str(image)]
    assert main(argv) == 0
    printed = capsys.readouterr()
    assert "of 12 worlds" in printed.out and "12 of 12 worlds checked" in printed.err
    data = json.loads(out.read_text())
    assert data["format"] == "tcover-risk/1" and data["worlds"] == 12 and data["seed"] == 4
    assert data["errors"]["outpost_position"] == 10 and data["errors"]["dem_sigma"] == 0.5
    assert len(data["segment_seen"]) == len(read_solution(solution).uavs)
    missed = data["targets_missed"]
    assert len(data["coverage"]) == 12 and len(missed["target"]) == len(missed["share"])
    assert all(0 < share <= 1 for share in missed["share"])
    assert "it still sees" in printed.out
    assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # nothing is overwritten without --overwrite, and bad options are one line, exit 2
    assert main(argv) == 2
    assert "exists" in capsys.readouterr().err
    for bad, message in ((["--navigation", "2"], "--navigation"),
                         (["--map", str(tmp_path / "m.gif")], "--map"),
                         (["--dem-error", "-1"], "--dem-error")):
        assert main(["risk", str(DEMO), str(solution), *bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0]


def test_coverage_in_worlds_and_the_reference_cross_check(plans):
    today, _, problem, robust_plan = plans
    errors = stated_errors(problem.instance, problem.terrain)
    plain = assess_risk(today.instance, today.terrain, robust_plan, errors, 8, seed=5)
    full = assess_risk(today.instance, today.terrain, robust_plan, errors, 8, seed=5,
                       coverage=True, reference_sample=6)
    # the cross-check and the coverage draw nothing from the worlds' generator
    assert plain.seen_length.tolist() == full.seen_length.tolist()
    assert full.reference_checked == 8 * 6 * sum(len(p.flight) > 1 for p in robust_plan.uavs)
    assert 0.9 < full.coverage.min() <= full.coverage.max() <= 1.0
    assert full.target_missed.shape == (problem.visibility.n_targets,)
    exact = assess_risk(today.instance, today.terrain, robust_plan, ErrorModel(), 2, seed=5,
                        coverage=True)
    assert exact.coverage.tolist() == [1.0, 1.0] and not exact.target_missed.any()


def test_robust_plans_stay_hidden_with_every_error_at_its_bound(plans):
    today, _, problem, robust_plan = plans
    stated = stated_errors(problem.instance, problem.terrain)
    hardest = ErrorModel(**{**stated.__dict__, "dem_sigma": 2 * stated.dem_bound,
                            "extremes": True})
    risk = assess_risk(today.instance, today.terrain, robust_plan, hardest, 100, seed=11)
    assert risk.seen_worlds == risk.outside_worlds == 0
