"""Terrain-following missions (``tcover/planner/terrain_frame.py``): the path an autopilot flies
in MAVLink frame 10 stays under the verified straight flight, above the floor, hidden.

The flown path is rebuilt independently of the module's own algebra: sampled points of the
height above the bilinear terrain interpolated along each leg, checked with the point
line-of-sight rule (:func:`tcover.harness.audit.audit_segments`)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import ROOT
from tcover.cli import main
from tcover.formats.fleet import Speeds
from tcover.formats.instance import read_instance
from tcover.formats.solution import read_solution
from tcover.harness.audit import audit_segments
from tcover.model.fleet import segment_times
from tcover.model.hidden import raise_for
from tcover.model.los import segment_blocked_reference
from tcover.model.problem import build_problem
from tcover.model.terrain import Terrain
from tcover.planner.simplify import simplify_solution
from tcover.planner.terrain_frame import (
    _arc,
    check_followed,
    flown_envelope,
    flown_samples,
    follow_flight,
    follow_leg,
    followed_cost,
)

DEMO = ROOT / "instances" / "demo.json"


def _terrain(seed: int, shape=(7, 9), cell=(30.0, 20.0), relief=40.0) -> Terrain:
    h = np.random.default_rng(seed).uniform(0, relief, shape)
    return Terrain(heights=h, valid=np.ones(shape, bool), los_heights=h, dx=cell[0], dy=cell[1])


def _chord_agl(terrain, a, b, s):
    """Height above the terrain of the straight chord ``a -> b`` at parameters ``s``."""
    xy = a[:2] + s[:, None] * (b[:2] - a[:2])
    return a[2] + s * (b[2] - a[2]) - terrain.height_at(xy[:, 0], xy[:, 1])


def _flown_agl(way, s):
    """The flown height above the terrain at ``s``: linear between the waypoints."""
    return np.interp(s, [w[0] for w in way], [w[1] for w in way])


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), ends=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4))
def test_the_flown_height_stays_between_the_chords_lowest_and_the_chord(seed, ends):
    terrain = _terrain(seed)
    a = np.array([ends[0] * terrain.x1, ends[1] * terrain.y1, 0.0])
    b = np.array([ends[2] * terrain.x1, ends[3] * terrain.y1, 0.0])
    a[2] = terrain.height_at(a[0], a[1]) + 60  # a chord at least 20 m above the terrain
    b[2] = terrain.height_at(b[0], b[1]) + 60
    way = follow_leg(terrain, a, b)
    assert way[0] == (0.0, pytest.approx(60.0)) and way[-1][0] == 1.0
    assert all(s1 > s0 for (s0, _), (s1, _) in zip(way[:-1], way[1:], strict=True))
    s = np.union1d(np.linspace(0.0, 1.0, 4001), [w[0] for w in way])
    chord, flown = _chord_agl(terrain, a, b, s), _flown_agl(way, s)
    assert (flown <= chord + 1e-9).all()  # nowhere above the verified chord
    assert flown.min() >= chord.min() - 1e-4  # nowhere below the chord's lowest (sampled)


def test_over_a_ridge_waypoints_are_added_and_without_them_the_flight_would_rise():
    h = np.zeros((3, 5))
    h[:, 2] = 50.0  # a ridge across the track
    terrain = Terrain(heights=h, valid=np.ones(h.shape, bool), los_heights=h, dx=10.0, dy=10.0)
    a, b = np.array([0.0, 10.0, 80.0]), np.array([40.0, 10.0, 80.0])  # 30 m over the crest
    s = np.linspace(0.0, 1.0, 401)
    naive = _flown_agl([(0.0, 80.0), (1.0, 80.0)], s)  # as frame 10 flies the two vertices
    assert (naive - _chord_agl(terrain, a, b, s)).max() == pytest.approx(50.0)
    way = follow_leg(terrain, a, b)
    assert len(way) > 2
    assert (_flown_agl(way, s) <= _chord_agl(terrain, a, b, s) + 1e-9).all()


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 10_000), eye=st.tuples(st.floats(0, 1), st.floats(0, 1)),
       q=st.tuples(st.floats(0, 1), st.floats(0, 1)), z=st.floats(-20, 80),
       drop=st.floats(0, 50))
def test_a_hidden_point_stays_hidden_lower_down(seed, eye, q, z, drop):
    """The monotonicity the terrain frame leans on: lowering a point never brings it into
    view (the rule's crossings depend on horizontal positions only)."""
    terrain = _terrain(seed)
    t = terrain
    e = (eye[0] * t.x1, eye[1] * t.y1, 50.0)
    p = (q[0] * t.x1, q[1] * t.y1, z)
    grid = (t.los_heights, t.x0, t.y0, t.dx, t.dy)
    if segment_blocked_reference(*grid, e, p):
        assert segment_blocked_reference(*grid, e, (p[0], p[1], z - drop))


def test_the_arc_length_and_flight_time_are_the_flown_curves():
    assert _arc(3.0, 4.0, 0.0, 0.0, 1.0) == pytest.approx(5.0)
    s = np.linspace(0.2, 0.9, 200_001)
    z = 7.0 * s - 11.0 * s**2
    numeric = np.hypot(np.diff(40.0 * s), np.diff(z)).sum()
    assert _arc(40.0, 7.0, -11.0, 0.2, 0.9) == pytest.approx(numeric, rel=1e-9)
    # on a flat terrain the flown path is the straight flight: same length, same time
    h = np.zeros((4, 4))
    terrain = Terrain(heights=h, valid=np.ones(h.shape, bool), los_heights=h, dx=10.0, dy=10.0)
    flight = np.array([[0.0, 0.0, 20.0], [30.0, 10.0, 25.0], [30.0, 10.0, 40.0],
                       [5.0, 30.0, 30.0]])
    followed = follow_flight(terrain, flight)
    assert followed.added == 0
    speed = Speeds(cruise=10.0, climb=2.0, descent=1.0)
    length, seconds = followed_cost(terrain, flight, followed, speed)
    assert length == pytest.approx(np.linalg.norm(np.diff(flight, axis=0), axis=1).sum())
    assert seconds == pytest.approx(segment_times(flight, speed).sum())


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    path = tmp_path_factory.mktemp("terrain") / "demo.solution.json"
    assert main(["solve", str(DEMO), "--solver", "pdv", "-o", str(path), "--quiet"]) == 0
    instance = read_instance(DEMO)
    return instance, build_problem(instance), read_solution(path), path


def _audit(problem, points, agl):
    """Samples of the terrain-following path through ``points`` at heights ``agl``: how many
    are in view (raised by the margin), below the floor, above ``max_agl``."""
    t, spec = problem.terrain, problem.instance.flight
    q, _ = flown_samples(t, points, agl, min(t.dx, t.dy) / 50)
    counts = audit_segments(t, problem.exposure, spec, q, q, per_cell=1,
                            raise_by=raise_for(spec.margin))
    return (counts > 0).sum(axis=0)


def test_the_demo_plans_terrain_following_path_is_hidden_where_its_vertices_alone_are_not(demo):
    _, problem, solution, _ = demo
    t = problem.terrain
    naive_seen = 0
    for plan in solution.uavs:
        if not len(plan.flight):
            continue
        ground = t.height_at(plan.flight[:, 0], plan.flight[:, 1])
        naive_seen += _audit(problem, plan.flight, plan.flight[:, 2] - ground)[0]
        followed = follow_flight(t, plan.flight)
        assert np.array_equal(followed.points[followed.vertex], plan.flight)
        assert _audit(problem, followed.points, followed.agl).tolist() == [0, 0, 0]
        found = check_followed(problem, plan.flight, followed)
        assert found.ok and found.pieces >= len(followed.points) - 1
    assert naive_seen > 0  # flown from its vertices alone, frame 10 leaves the corridor


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), ends=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4),
       rise=st.floats(-30.0, 30.0))
def test_the_envelope_lies_between_the_flown_path_and_the_verified_chord(seed, ends, rise):
    terrain = _terrain(seed)
    t = terrain
    a = np.array([ends[0] * t.x1, ends[1] * t.y1, 0.0])
    b = np.array([ends[2] * t.x1, ends[3] * t.y1, 0.0])
    a[2] = t.height_at(a[0], a[1]) + 60
    b[2] = t.height_at(b[0], b[1]) + 60 + rise
    flight = np.array([a, b])
    followed = follow_flight(t, flight)
    starts, ends_ = flown_envelope(t, flight, followed)
    run = np.hypot(*(b[:2] - a[:2]))
    if run == 0:
        return
    assert len(starts) >= len(followed.points) - 1
    for p, q in zip(starts, ends_, strict=True):
        s0, s1 = (np.hypot(*(p[:2] - a[:2])) / run, np.hypot(*(q[:2] - a[:2])) / run)
        s = np.linspace(s0, s1, 40)
        top = p[2] + (s - s0) / (s1 - s0) * (q[2] - p[2])
        assert (top <= a[2] + s * (b[2] - a[2]) + 1e-9).all()  # under the verified chord
        xy = a[:2] + s[:, None] * (b[:2] - a[:2])
        flown = t.height_at(xy[:, 0], xy[:, 1]) + np.interp(s, followed.s0.tolist() + [1.0],
                                                            followed.agl)
        assert (flown <= top + 1e-9).all()  # over the flown path


def test_exported_terrain_waypoints_fly_hidden(demo, tmp_path, capsys):
    """The .waypoints file itself: its positions and frame-10 altitudes, flown as ArduPilot
    flies them over the DEM, are hidden and above the floor."""
    from tcover.formats.geo import local_georeference

    _, problem, solution, path = demo
    assert main(["export", str(DEMO), str(path), "--format", "waypoints", "-o",
                 str(tmp_path / "wp"), "--origin=14,46", "--altitude", "terrain"]) == 0
    georef = local_georeference(14.0, 46.0)
    for u, plan in enumerate(solution.uavs):
        if not len(plan.viewpoints):
            continue
        rows = [line.split("\t") for line in
                (tmp_path / "wp" / f"uav{u + 1}.waypoints").read_text().splitlines()[2:]]
        way = np.array([[float(r[8]), float(r[9]), float(r[10])] for r in rows
                        if r[3] == "16"])
        assert {r[2] for r in rows if r[3] in ("16", "21", "22")} == {"10"}
        x, y = georef.from_lonlat(way[:, 1], way[:, 0])
        points = np.column_stack([x, y, way[:, 2]])
        assert len(points) > len(plan.flight) or u > 0
        assert _audit(problem, points, way[:, 2]).tolist() == [0, 0, 0]
    assert "waypoints are added" in capsys.readouterr().err



@pytest.mark.slow
def test_a_real_dems_terrain_export_flies_hidden(tmp_path):
    """topobathy (a real DEM, 2.4 km cells): every mission's written waypoints, flown in frame
    10 over the DEM, hidden with the margin at every sample and above the floor; flown from
    the plan's vertices alone they would be seen."""
    path = ROOT / "instances" / "real" / "topobathy.json"
    pytest.importorskip("rasterio")
    plan_path = tmp_path / "pdv.json"
    assert main(["solve", str(path), "--solver", "pdv", "--quiet", "-o", str(plan_path)]) == 0
    assert main(["export", str(path), str(plan_path), "--format", "waypoints", "-o",
                 str(tmp_path / "wp"), "--altitude", "terrain", "--no-fence", "--simplify"]) == 0
    problem = build_problem(read_instance(path))
    t = problem.terrain
    naive = 0
    for u, plan in enumerate(simplify_solution(problem, read_solution(plan_path)).uavs):
        if not len(plan.viewpoints):
            continue
        rows = [line.split("\t") for line in
                (tmp_path / "wp" / f"uav{u + 1}.waypoints").read_text().splitlines()[2:]]
        way = np.array([[float(r[8]), float(r[9]), float(r[10])] for r in rows if r[3] == "16"])
        x, y = t.georef.from_lonlat(way[:, 1], way[:, 0])
        assert _audit(problem, np.column_stack([x, y, way[:, 2]]), way[:, 2]).tolist() == [0, 0, 0]
        ground = t.height_at(plan.flight[:, 0], plan.flight[:, 1])
        naive += _audit(problem, plan.flight, plan.flight[:, 2] - ground)[0]
    assert naive > 0
