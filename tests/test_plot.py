"""``tcover plot``: a real PNG, different with a plan than without, coverage codes that match
the verifier's."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from conftest import ROOT
from tcover.cli import main
from tcover.instance import read_instance
from tcover.plot import _nice_length, coverage_grid
from tcover.problem import build_problem
from tcover.solution import read_solution
from tcover.verify import verify_solution

DEMO = ROOT / "instances" / "demo.json"


@pytest.fixture(scope="module")
def demo_solution(tmp_path_factory):
    path = tmp_path_factory.mktemp("plot") / "demo.solution.json"
    assert main(["solve", str(DEMO), "--solver", "pdv", "-o", str(path), "--quiet"]) == 0
    return path


def _pixels(path) -> np.ndarray:
    from matplotlib.image import imread

    return imread(io.BytesIO(path.read_bytes()), format="png")


def test_plot_writes_a_png_whose_pixels_change_with_the_plan(tmp_path, demo_solution):
    bare, planned = tmp_path / "bare.png", tmp_path / "planned.png"
    assert main(["plot", str(DEMO), "-o", str(bare)]) == 0
    assert main(["plot", str(DEMO), str(demo_solution), "-o", str(planned)]) == 0
    a, b = _pixels(bare), _pixels(planned)
    assert a.shape[0] > 500 and a.shape[1] > 500
    assert a.std() > 0.05  # a picture, not a blank canvas
    same = a.shape == b.shape and np.allclose(a, b)
    assert not same


def test_3d_view_adds_a_panel(tmp_path, demo_solution):
    flat, both = tmp_path / "flat.png", tmp_path / "both.png"
    assert main(["plot", str(DEMO), str(demo_solution), "-o", str(flat)]) == 0
    assert main(["plot", str(DEMO), str(demo_solution), "-o", str(both), "--view", "3d"]) == 0
    assert _pixels(both).shape[1] > 1.3 * _pixels(flat).shape[1]


def test_coverage_codes_agree_with_the_verifier(demo_solution):
    instance = read_instance(DEMO)
    solution = read_solution(demo_solution)
    problem = build_problem(instance, uavs=len(solution.uavs))
    grid = coverage_grid(problem, solution)
    report = verify_solution(instance, solution, problem)
    assert (grid == 1).sum() == report.seen and np.isin(grid, (1, 2)).sum() == report.coverable
    assert (grid == 0).sum() == (~problem.terrain.valid).sum()
    # a plan with its first UAV's viewpoints removed leaves coverage unseen
    data = json.loads(demo_solution.read_text())
    data["uavs"][0]["viewpoints"] = data["uavs"][0]["viewpoints"][:1]
    from tcover.solution import parse_solution

    fewer = coverage_grid(problem, parse_solution(json.dumps(data)))
    assert (fewer == 2).sum() > 0 and (fewer == 1).sum() < (grid == 1).sum()


def test_existing_png_is_kept_and_another_instances_plan_is_refused(tmp_path, demo_solution,
                                                                   capsys):
    out = tmp_path / "map.png"
    out.write_bytes(b"mine")
    assert main(["plot", str(DEMO), "-o", str(out)]) == 2
    assert out.read_bytes() == b"mine"
    other = tmp_path / "other.json"
    data = json.loads(DEMO.read_text())
    data["uavs"] = 2
    other.write_text(json.dumps(data))
    assert main(["plot", str(other), str(demo_solution), "-o", str(tmp_path / "x.png")]) == 2
    assert "was made for instance" in capsys.readouterr().err


@pytest.mark.parametrize("span, bar", [(1000, 200), (960, 100), (35000, 5000), (7, 1)])
def test_scale_bar_lengths_are_round(span, bar):
    assert _nice_length(span) == bar


def test_html_view_is_a_self_contained_plotly_page_with_every_uav(tmp_path, demo_solution):
    pytest.importorskip("plotly")
    out = tmp_path / "view.html"
    assert main(["plot", str(DEMO), str(demo_solution), "-o", str(out)]) == 0
    text = out.read_text()
    assert text.lstrip().lower().startswith("<!doctype html>") and "Plotly.newPlot" in text
    assert "plotly.js" in text  # inline: it opens offline
    flying = [k for k, p in enumerate(read_solution(demo_solution).uavs) if len(p.viewpoints)]
    assert flying and all(f"UAV {k + 1} viewpoints" in text for k in flying)
    assert "outposts" in text


# --------------------------------------------------------------------------------------------
# Fleet plans (DESIGN.md §9): launch sites, landings, sorties

@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    from test_simplify import fleet_case

    return fleet_case(tmp_path_factory.mktemp("fleet"))


def test_a_fleet_map_draws_launch_sites_landings_and_each_sortie(fleet, tmp_path):
    import dataclasses

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tcover.plot import _map_axes, plot_map, sortie_style

    instance_path, _, problem, solution_path, solution = fleet
    bare, planned = tmp_path / "bare.png", tmp_path / "planned.png"
    assert main(["plot", str(instance_path), "-o", str(bare)]) == 0
    assert main(["plot", str(instance_path), str(solution_path), "-o", str(planned)]) == 0
    a, b = _pixels(bare), _pixels(planned)
    assert not (a.shape == b.shape and np.allclose(a, b))
    # the same flights drawn as one line per UAV (no sorties) look different
    merged = dataclasses.replace(solution, uavs=tuple(
        dataclasses.replace(p, sorties=None, flight_time_s=None) for p in solution.uavs))
    c = _pixels_of(plot_map(problem, merged))
    assert not (c.shape == b.shape and np.allclose(c, b))
    # and without the fleet, no launch site is drawn
    plain = _pixels_of(plot_map(dataclasses.replace(problem, instance=dataclasses.replace(
        problem.instance, fleet=None)), None))
    assert not (plain.shape == a.shape and np.allclose(plain, a))

    fig, ax = plt.subplots()
    grid = coverage_grid(problem, solution)
    labels = [h.get_label() for h in _map_axes(ax, problem, solution, grid)]
    plt.close(fig)
    assert "launch site" in labels and "landing" in labels and "take-off" not in labels
    assert sum("sortie 1:" in x for x in labels) == 1  # UAV 2 flies one: no sortie entries
    assert any(x.startswith("UAV 1:") and "2 sorties" in x for x in labels)
    assert sortie_style((0.2, 0.4, 0.6), 1) != sortie_style((0.2, 0.4, 0.6), 0)
    assert sortie_style((0.2, 0.4, 0.6), 4)[0] != sortie_style((0.2, 0.4, 0.6), 0)[0]


def _pixels_of(png: bytes) -> np.ndarray:
    from matplotlib.image import imread

    return imread(io.BytesIO(png), format="png")
