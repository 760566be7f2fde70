"""The report's numbers, recomputed from a hand-made results file (tests/data/bench/).

The fixture ``results.jsonl`` (20 rows, two instances: ``i1`` of the hills family, ``i2`` of
valleys):

- full visibility, 2 UAVs: A 100/200, B 150/250, C 80/120 (optima 80/100);
- full visibility, 3 UAVs: A 90/160, B fails to verify on i1 and is 300 on i2, C 70/100;
- cones, 1 UAV, i1 only: A 300, C 240;
- ``pdv`` with alpha 0.5/0.7/1.0 on 2 UAVs: i1 110/100/100, i2 90/99/120.

The expected figures below are worked out by hand from those numbers.
"""

from __future__ import annotations

import json
import math
import shutil

import pytest

from conftest import ROOT
from tcover.cli import main
from tcover.harness.bench import read_results
from tcover.harness.report import alpha_study, by_family, comparison, gaps, runtimes

FIXTURE = ROOT / "tests" / "data" / "bench"


@pytest.fixture
def rows():
    return read_results(FIXTURE)


def test_table1_means_stds_and_shorter_than_a(rows):
    table = comparison(rows, cones=False)
    two = table[2]
    assert two["cases"] == 2 and two["dropped"] == 0
    a, b, c = (two["methods"][s] for s in ("decoupled-a", "decoupled-b", "pdv"))
    assert (a["mean"], b["mean"], c["mean"]) == (150, 200, 100)
    assert a["std"] == pytest.approx(math.sqrt(5000))  # sample std of 100 and 200
    assert c["shorter_than_a"] == pytest.approx(100 / 3)  # (150 - 100) / 150
    assert c["shorter_than_a_per_case"] == pytest.approx(30)  # mean of 20% and 40%
    assert c["wins_vs_a"] == 100 and b["wins_vs_a"] == 0
    assert b["shorter_than_a"] == pytest.approx(-100 / 3)
    assert c["coverage"] == 1.0


def test_a_case_where_one_method_failed_leaves_every_method(rows):
    three = comparison(rows, cones=False)[3]
    assert three["cases"] == 1 and three["dropped"] == 1
    assert three["methods"]["decoupled-a"]["mean"] == 160  # i2 only, not (90 + 160) / 2
    assert three["methods"]["pdv"]["shorter_than_a"] == pytest.approx(37.5)
    assert three["methods"]["decoupled-b"]["std"] == 0.0


def test_table2_uses_only_cone_rows(rows):
    table = comparison(rows, cones=True)
    assert list(table) == [1]
    assert table[1]["methods"]["pdv"]["shorter_than_a"] == pytest.approx(20)


def test_by_family_pairs_cases_over_all_uav_counts(rows):
    families = by_family(rows, cones=False)
    assert families["hills"]["pdv"]["cases"] == 1  # i1 with 3 UAVs lost B, so it is left out
    assert families["hills"]["pdv"]["shorter_than_a_per_case"] == pytest.approx(20)
    valleys = families["valleys"]
    assert valleys["pdv"]["mean"] == 110  # 120 and 100
    assert valleys["pdv"]["shorter_than_a_per_case"] == pytest.approx(38.75)  # 40%, 37.5%
    assert valleys["decoupled-b"]["shorter_than_a_per_case"] == pytest.approx(-56.25)
    assert valleys["decoupled-b"]["wins_vs_a"] == 0
    assert "wins_vs_a" not in valleys["decoupled-a"]


def test_alpha_study_counts_ties_for_each_and_the_cost_of_fixing_07(rows):
    study = alpha_study(rows)
    assert study["cases"] == 2 and study["alphas"] == [0.5, 0.7, 1.0]
    assert study["best_share"] == {0.5: 50.0, 0.7: 50.0, 1.0: 50.0}
    shares = {(b["from"], b["to"]): b["share"] for b in study["increase_bins"]}
    assert shares[(0, 5)] == 50.0 and shares[(10, 15)] == 50.0  # 0% on i1, 10% on i2
    assert study["mean_increase"] == pytest.approx(5.0)
    assert study["max_increase"] == pytest.approx(10.0)


def test_gaps_use_only_rows_with_an_optimum(rows):
    found = gaps(rows)
    assert found["pdv"]["runs"] == 2
    assert found["pdv"]["mean"] == pytest.approx(0.1)  # 0% and 20%
    assert found["decoupled-a"]["mean"] == pytest.approx(0.625)  # 25% and 100%
    assert found["decoupled-b"]["max"] == pytest.approx(1.5)


def test_runtimes_per_method_and_uavs(rows):
    times = runtimes(rows)
    assert times[("decoupled-a", 2, False)] == {"runs": 2, "mean": 1.0, "median": 1.0,
                                                 "max": 1.0}
    assert times[("decoupled-b", 3, False)]["runs"] == 1  # the failed run is not timed


def test_report_command_writes_markdown_and_figures(tmp_path, capsys):
    folder = tmp_path / "bench"
    shutil.copytree(FIXTURE, folder)
    assert main(["report", str(folder)]) == 0
    text = (folder / "report.md").read_text()
    assert "| pdv (C) | 2 | 2 | 10 | 100.0 | 28.3 | 100.0% | +33.3% | +30.0% | 100% |" in text
    assert "| decoupled-b (B) | 3 | 1 | 10 | 300.0 | 0.0 | 100.0% | -87.5% | -87.5% | 0% |" in text
    assert "| pdv (C) | 2 | 10.00% | 20.00% |" in text
    assert "| 0.7 | 50.0% |" in text
    assert "| valleys | pdv (C) | 2 | 110.0 | +38.8% | 100% |" in text
    assert "seen by outpost 1" in text  # the failed run is listed with its reason
    for name in ("fig4.png", "fig4-cones.png", "fig5.png", "fig6.png"):
        assert (folder / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["report", str(folder)]) == 2  # an existing report is kept
    assert "already exists" in capsys.readouterr().err
    assert main(["report", str(folder), "--overwrite"]) == 0


def test_report_refuses_a_folder_without_results(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no results" in capsys.readouterr().err
    (tmp_path / "file.txt").write_text("x")
    assert main(["report", str(tmp_path / "file.txt")]) == 2
    assert "not a bench folder" in capsys.readouterr().err


def test_a_line_that_is_not_a_row_is_refused_with_its_number(tmp_path, capsys):
    shutil.copytree(FIXTURE, tmp_path / "bench")
    with open(tmp_path / "bench" / "results.jsonl", "a") as handle:
        handle.write('{"instance": "i1"}\n')
    assert main(["report", str(tmp_path / "bench")]) == 2
    assert "results.jsonl:21" in capsys.readouterr().err


def _guards_rows(a_settings):
    """Rows of a bench that ran ``decoupled-a`` with each of ``a_settings`` (``{"guards": ...}``
    overrides and their lengths on i1 and i2) beside ``pdv`` with its defaults (80 and 120), 2
    UAVs, full visibility."""
    rows = []
    for solver, params, lengths in [("decoupled-a", p, ls) for p, ls in a_settings] + \
            [("pdv", {}, (80, 120))]:
        for instance, length in zip(("i1", "i2"), lengths, strict=True):
            rows.append({"instance": instance, "solver": solver, "params": params, "uavs": 2,
                         "seed": 0, "cones": False, "verified": True, "status": "feasible",
                         "length": length, "seen": 10, "coverable": 10, "runtime_s": 1.0,
                         "optimum": None, "family": "hills"})
    return rows


def test_a_guards_sweep_gives_a_row_per_value_and_a_is_its_default():
    # tcover bench ... --param guards=greedy,exact: no row without overrides, greedy is the default
    rows = _guards_rows([({"guards": "greedy"}, (100, 200)), ({"guards": "exact"}, (90, 210))])
    methods = comparison(rows, cones=False)[2]["methods"]
    assert list(methods) == ["decoupled-a guards=exact", "decoupled-a guards=greedy", "pdv"]
    assert methods["decoupled-a guards=greedy"]["shorter_than_a"] == 0
    exact = methods["decoupled-a guards=exact"]
    assert exact["mean"] == 150 and exact["shorter_than_a"] == pytest.approx(0)
    assert exact["shorter_than_a_per_case"] == pytest.approx(2.5)  # +10% on i1, -5% on i2
    assert exact["wins_vs_a"] == 50
    assert methods["pdv"]["shorter_than_a"] == pytest.approx(100 / 3)  # against greedy's 150
    family = by_family(rows, cones=False)["hills"]
    assert family["pdv"]["shorter_than_a_per_case"] == pytest.approx(30)
    assert "wins_vs_a" not in family["decoupled-a guards=greedy"]


@pytest.mark.parametrize("a_settings, note", [
    ([({"guards": "greedy"}, (100, 200)), ({"guards": "exact"}, (90, 210))],
     "A is `decoupled-a guards=greedy`."),
    ([({"guards": "exact"}, (90, 210))], "A is `decoupled-a guards=exact`."),
    ([({"max_seconds": 20.0}, (100, 200)), ({"max_seconds": 30.0}, (90, 210))],
     "decoupled-a ran with 2 settings, none of them its defaults: no column compares with A."),
])
def test_report_keeps_method_a_whatever_it_swept(tmp_path, a_settings, note):
    folder = tmp_path / "bench"
    folder.mkdir()
    (folder / "results.jsonl").write_text(
        "".join(json.dumps(r) + "\n" for r in _guards_rows(a_settings)))
    assert main(["report", str(folder)]) == 0
    text = (folder / "report.md").read_text()
    table1 = text[text.index("## Table 1"):text.index("## Runtime")]
    for params, lengths in a_settings:
        name = " ".join(f"{k}={v}" for k, v in params.items())
        assert f"| decoupled-a (A) {name} | 2 | 2 | 10 | {sum(lengths) / 2:.1f} |" in table1
    assert "| pdv (C) | 2 | 2 | 10 | 100.0 |" in table1
    assert note in table1


def test_a_valid_plan_that_sees_less_is_left_out_of_every_mean(rows):
    """Issue 20: a plan stopped by the time limit verifies as incomplete; its length is no
    covering plan's, so its case leaves the paired means and the gaps (as a failure would)."""
    stopped = [dict(r) for r in rows]
    for r in stopped:
        if (r["instance"], r["solver"], r["uavs"], r["cones"]) == ("i1", "pdv", 2, False) \
                and "alpha" not in r["params"]:
            r.update(status="time_limit", seen=r["coverable"] - 1, length=10.0)
    two = comparison(stopped, cones=False)[2]
    assert two["cases"] == 1 and two["dropped"] == 1
    assert two["methods"]["pdv"]["mean"] == 120  # i2 only
    assert gaps(stopped)["pdv"]["runs"] == gaps(rows)["pdv"]["runs"] - 1
