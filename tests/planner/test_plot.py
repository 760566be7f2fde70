"""``tcover plot``: a real PNG, different with a plan than without, coverage codes that match
the verifier's."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from conftest import ROOT
from tcover.cli import main
from tcover.formats.instance import read_instance
from tcover.formats.solution import read_solution
from tcover.model.problem import build_problem
from tcover.planner.plot import _nice_length, coverage_grid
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
    from tcover.formats.solution import parse_solution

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
    from tcover.planner.plot import _plotly_colour

    # each UAV's path and viewpoints in the map's colour for that UAV
    assert all(text.count(f'"color":"{_plotly_colour(k)}"') >= 2 for k in flying)


# --------------------------------------------------------------------------------------------
# Fleet plans (docs/design.md §14): launch sites, landings, sorties

@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    from test_simplify import fleet_case

    return fleet_case(tmp_path_factory.mktemp("fleet"))


def test_a_fleet_map_draws_launch_sites_landings_and_each_sortie(fleet, tmp_path):
    import dataclasses

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tcover.planner.plot import _map_axes, plot_map, sortie_style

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


# --------------------------------------------------------------------------------------------
# Maps that show the mission (issue 15)

def _geo_problem(tmp_path, kind):
    pytest.importorskip("rasterio")
    from test_export import _mission

    instance, solution = _mission(tmp_path, kind)
    sol = read_solution(solution)
    return build_problem(read_instance(instance), uavs=len(sol.uavs)), sol, instance, solution


@pytest.mark.parametrize("kind", ["geo", "utm"])
def test_axes_are_in_the_dems_coordinates(tmp_path, kind):
    import matplotlib.pyplot as plt

    from tcover.planner.plot import map_figure

    problem, solution, _, _ = _geo_problem(tmp_path, kind)
    fig = map_figure(problem, solution)
    ax = fig.axes[0]
    fig.canvas.draw()
    xlabels = [t.get_text() for t in ax.get_xticklabels()]
    ylabels = [t.get_text() for t in ax.get_yticklabels()]
    ref = problem.terrain.georef
    if kind == "geo":
        assert ax.get_xlabel().startswith("longitude") and ax.get_ylabel().startswith("latitude")
        assert all(x.endswith("°E") for x in xlabels) and all(y.endswith("°N") for y in ylabels)
        # a tick sits where its label's longitude / latitude is
        for tick, text in zip(ax.get_xticks(), xlabels, strict=True):
            lon, _ = ref.to_lonlat(np.array([tick]), np.array([problem.terrain.y0]))
            assert abs(float(lon[0]) - float(text[:-2])) < 1e-9 + 10 ** -len(text.split(".")[-1])
        for tick, text in zip(ax.get_yticks(), ylabels, strict=True):
            _, lat = ref.to_lonlat(np.array([problem.terrain.x0]), np.array([tick]))
            assert abs(float(lat[0]) - float(text[:-2])) < 1e-9 + 10 ** -len(text.split(".")[-1])
        assert len(xlabels) >= 2 and len(ylabels) >= 2
    else:
        assert ax.get_xlabel() == "easting (WGS 84 / UTM zone 33N)"
        assert ax.get_ylabel() == "northing (WGS 84 / UTM zone 33N)"
        assert all(float(t.replace(" ", "")) >= 500000 for t in xlabels)
    plt.close(fig)


def test_legend_scale_bar_and_north_arrow_are_outside_the_data_area(fleet):
    import matplotlib.pyplot as plt
    from matplotlib.text import Annotation
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    from tcover.planner.plot import map_figure

    _, _, problem, _, solution = fleet
    for view in ("2d", "3d"):
        fig = map_figure(problem, solution, view=view)
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        ax = fig.axes[0]
        data = ax.get_window_extent(renderer)
        legend = ax.get_legend() or fig.legends[0]
        scale = [a for a in ax.artists if isinstance(a, AnchoredSizeBar)]
        north = [t for t in ax.texts if isinstance(t, Annotation) and t.get_text() == "N"]
        assert len(scale) == 1 and len(north) == 1
        for artist in (legend, scale[0], north[0]):
            box = artist.get_window_extent(renderer)
            assert not box.overlaps(data), (view, artist)
        plt.close(fig)


def test_the_title_states_seen_of_coverable_and_coverable_of_targets(demo_solution):
    from tcover.planner.plot import _title

    instance = read_instance(DEMO)
    solution = read_solution(demo_solution)
    problem = build_problem(instance, uavs=len(solution.uavs))
    grid = coverage_grid(problem, solution)
    report = verify_solution(instance, solution, problem)
    title = _title(problem, solution, grid)
    assert f"seen {report.seen:,} of {report.coverable:,} coverable" in title
    assert f"coverable {report.coverable:,} of {int((grid > 0).sum()):,} targets" in title
    assert "targets" in _title(problem, None, coverage_grid(problem, None))


def test_overlay_colours_read_apart_from_each_other_the_terrain_and_the_uavs():
    from matplotlib.colors import rgb_to_hsv

    from tcover.planner.plot import NOFLY, SEEN, UNCOVERABLE, UNSEEN, uav_colour

    overlays = [SEEN[:3], UNSEEN[:3], NOFLY]
    uavs = [uav_colour(u) for u in range(6)]
    for a in overlays + uavs:
        for b in overlays:
            if a is not b:
                assert np.linalg.norm(np.subtract(a, b)) > 0.3, (a, b)
    # the terrain is grey: every overlay and UAV colour has a hue the hillshade lacks
    for colour in overlays + uavs[:4]:
        assert rgb_to_hsv(np.array(colour))[1] > 0.5
    assert rgb_to_hsv(np.array(UNCOVERABLE[:3]))[1] == 0  # dark grey: "nothing to see here"


def test_coverage_by_uav_says_who_sees_what(tmp_path, demo_solution, capsys):
    from tcover.planner.plot import uav_coverage_grid

    instance = read_instance(DEMO)
    solution = read_solution(demo_solution)
    problem = build_problem(instance, uavs=len(solution.uavs))
    grid = coverage_grid(problem, solution)
    who = uav_coverage_grid(problem, solution)
    assert np.array_equal((who >= 0) | (who == -2), grid == 1)  # every seen target, by someone
    flying = [u for u, p in enumerate(solution.uavs) if len(p.viewpoints)]
    assert set(np.unique(who[who >= 0])) <= set(flying) and len(set(np.unique(who))) > 2
    plain, by_uav = tmp_path / "plain.png", tmp_path / "by.png"
    assert main(["plot", str(DEMO), str(demo_solution), "-o", str(plain)]) == 0
    assert main(["plot", str(DEMO), str(demo_solution), "-o", str(by_uav),
                 "--coverage-by-uav"]) == 0
    a, b = _pixels(plain), _pixels(by_uav)
    assert not (a.shape == b.shape and np.allclose(a, b))
    capsys.readouterr()
    assert main(["plot", str(DEMO), "-o", str(tmp_path / "x.png"), "--coverage-by-uav"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tcover: error: --coverage-by-uav") and err.count("\n") == 1


def test_the_3d_view_draws_the_flights_above_the_terrain(fleet):
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3D, Poly3DCollection

    from tcover.planner.plot import map_figure

    _, _, problem, _, solution = fleet
    fig = map_figure(problem, solution, view="3d")
    ax3 = next(a for a in fig.axes if a.name == "3d")
    assert ax3.computed_zorder is False  # drawn in zorder: the surface first, then the paths
    surface = [c for c in ax3.collections if isinstance(c, Poly3DCollection)]
    lines = [x for x in ax3.get_children() if isinstance(x, Line3D)]
    assert len(surface) == 1 and lines
    assert min(x.get_zorder() for x in lines) > surface[0].get_zorder()
    # and the flights are flown above the ground (at least the clearance)
    t = problem.terrain
    for plan in solution.uavs:
        f = plan.flight
        if len(f):
            ground = t.height_at(f[:, 0], f[:, 1])
            assert (f[:, 2] >= ground + problem.instance.flight.clearance - 1e-6).all()
    plt.close(fig)


def test_the_map_draws_the_no_fly_boundary_of_the_geofence(demo_solution):
    import matplotlib.pyplot as plt

    from tcover.planner.nofly import nofly_mask
    from tcover.planner.plot import map_figure

    instance = read_instance(DEMO)
    solution = read_solution(demo_solution)
    problem = build_problem(instance, uavs=len(solution.uavs))
    fig = map_figure(problem, solution)
    labels = [h.get_label() for h in fig.axes[0].get_legend().legend_handles]
    assert "no-fly (exposed; the geofence)" in labels and "seen" in labels
    assert nofly_mask(problem).any()
    plt.close(fig)


@pytest.mark.parametrize("suffix, magic", [(".jpg", b"\xff\xd8\xff"), (".PDF", b"%PDF"),
                                           (".svg", b"<?xml")])
def test_the_map_is_written_in_the_format_its_extension_names(tmp_path, suffix, magic):
    out = tmp_path / f"map{suffix}"
    assert main(["plot", str(DEMO), "-o", str(out)]) == 0
    assert out.read_bytes().startswith(magic)


def test_an_extension_matplotlib_is_not_asked_for_is_refused_before_the_model_is_built(
        tmp_path, capsys, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a model was built before the output was checked")

    monkeypatch.setattr("tcover.cli.plot.build_problem", refuse)
    for name in ("map.bmp", "map", "map.png.gz"):
        out = tmp_path / name
        assert main(["plot", str(DEMO), "-o", str(out)]) == 2
        assert capsys.readouterr().err == (
            f"tcover: error: -o: {out}: must end in .png, .jpg, .jpeg, .pdf, .svg, .tif, .tiff, "
            ".webp (an image in that format) or .html (an interactive 3D view)\n")
        assert not out.exists()
