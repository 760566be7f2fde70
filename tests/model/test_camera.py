"""The camera (docs/design.md §19): frusta, the orientations a photo may take, each viewpoint's
capture plan, the rows cut to what photos credit, and the verifier's own check of them.

Hand-made cases on flat ground (``flat``: 9 × 9 nodes of 10 m, no outposts, the ceiling 19 m
above it, every node a candidate), where the answer is known from the geometry; property tests
on generated hills with random cameras, against the verifier's plain frustum test.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import ROOT, build, instance_dict
from tcover.errors import InputError
from tcover.formats.instance import CameraSpec, format_instance, parse_instance
from tcover.formats.solution import format_solution, parse_solution
from tcover.model.camera import cut_to_photos, greedy_cover, in_photos, orientations
from tcover.solve import solve
from tcover.verify import verify_solution
from tcover.verify_photos import in_photo_reference

HEIGHT = 19.0  # the flat ground's ceiling: max_agl 20 less the 1 m margin


def flat(camera: dict | None, **extra) -> dict:
    """9 × 9 nodes of 10 m on flat ground, no outposts, every node a candidate."""
    sensor = {"range": 60} if camera is None else {"range": 60, "camera": camera}
    return instance_dict(name="flat", terrain={"heights": np.zeros((9, 9)).tolist(),
                                               "cell_size": 10},
                         outposts=[], uavs=1, flight={"clearance": 5, "max_agl": 20, "margin": 1},
                         sensor=sensor, **extra)


def _centre(problem) -> int:
    xyz = problem.candidates.xyz
    return int(np.flatnonzero((xyz[:, 0] == 40) & (xyz[:, 1] == 40))[0])


def _row_offsets(problem, k) -> set[tuple[float, float]]:
    """Horizontal offsets (m) from candidate ``k`` of the targets its row credits."""
    xyz = problem.visibility.target_xyz[problem.visibility.normal_targets(k)]
    here = problem.candidates.xyz[k]
    return {(float(x - here[0]), float(y - here[1])) for x, y in xyz[:, :2]}


def test_the_orientation_grid_steps_half_a_field_of_view():
    grid = orientations(CameraSpec(hfov=90, vfov=40, pitch=(-90.0, 0.0)))
    yaws, pitches = np.unique(grid[:, 0]), np.unique(grid[:, 1])
    np.testing.assert_allclose(yaws, np.arange(8) * 45.0)  # 360 / 45: eight yaws
    np.testing.assert_allclose(pitches, [-90, -72, -54, -36, -18, 0])  # 90 / 20 → 5 steps
    assert len(grid) == 48
    fixed = orientations(CameraSpec(hfov=90, vfov=40, pitch=(-90.0, -90.0)))
    assert set(fixed[:, 1]) == {-90.0} and len(fixed) == 8


def test_a_target_above_the_gimbals_pitch_range_is_not_credited():
    """Gimbal -90..-60°, hfov 80°, vfov 20°: no photo looks higher than its top corners at the
    highest pitch, 36.2° below the horizontal (the corner ray f + tan 40° r + tan 10° u of a
    photo pitched -60°), so from 19 m up no target farther than 19 / tan 36.2° = 25.9 m is
    credited, though the sensor's 60 m reach farther; and every target at least 50° below
    (within 15.9 m: under the centre column of the -60° photo or steeper) is."""
    camera = {"hfov": 80, "vfov": 20, "pitch": [-90, -60]}
    problem, plain = build(flat(camera)), build(flat(None))
    k = _centre(problem)
    credited = _row_offsets(problem, k)
    f_z, u_z, t_h, t_v = -math.sin(math.radians(60)), math.cos(math.radians(60)), \
        math.tan(math.radians(40)), math.tan(math.radians(10))
    top = math.degrees(math.asin((f_z + t_v * u_z) / math.sqrt(1 + t_h**2 + t_v**2)))
    assert top == pytest.approx(-36.2, abs=0.05)
    farthest = HEIGHT / math.tan(math.radians(-top))
    assert all(math.hypot(*d) <= farthest for d in credited)
    near = {d for d in _row_offsets(plain, k) if math.hypot(*d) <= HEIGHT / math.tan(
        math.radians(50))}
    assert near <= credited and len(near) == 9
    assert len(_row_offsets(plain, k)) > len(credited) > 9  # the 60 m sensor sees far more


def test_two_photos_where_one_field_of_view_is_too_narrow():
    """A gimbal fixed straight down, hfov 90° and vfov 30°: the footprint from 19 m is ±19 m
    across and ±5.1 m along the heading.  With the sensor's range at 22 m the viewpoint sees
    the node below it and its four neighbours 10 m away (21.5 m off; the diagonals are 23.7 m),
    and one photo holds only the pair across its heading: two photos, one per axis."""
    camera = {"hfov": 90, "vfov": 30, "pitch": -90, "photo_time": 2}
    problem = build(flat(camera) | {"sensor": {"range": 22, "camera": camera}})
    k = _centre(problem)
    assert _row_offsets(problem, k) == {(0.0, 0.0), (10.0, 0.0), (-10.0, 0.0), (0.0, 10.0),
                                        (0.0, -10.0)}
    photos = problem.captures.photos[k]
    assert len(photos) == 2 and set(photos[:, 1]) == {-90.0}
    assert {round(y % 180.0) for y in photos[:, 0]} == {0, 90}  # one per axis
    assert problem.photo_seconds[k] == 4.0  # two photos of 2 s
    wide = dict(camera, vfov=90)  # a square footprint ±19 m: one photo holds all five
    square = build(flat(wide) | {"sensor": {"range": 22, "camera": wide}})
    assert len(square.captures.photos[k]) == 1


def test_the_greedy_cover_takes_the_largest_first_and_covers_everything():
    members = np.array([[1, 1, 0, 0, 0], [0, 0, 1, 1, 0], [1, 1, 1, 1, 0], [0, 0, 0, 0, 1]],
                       dtype=bool)
    assert greedy_cover(members) == [2, 3]
    assert greedy_cover(np.zeros((3, 0), dtype=bool)) == []


@settings(max_examples=200, deadline=None)
@given(st.floats(-180, 180), st.floats(-90, 30), st.floats(5, 170), st.floats(5, 170),
       st.integers(0, 2**31))
def test_the_models_frustum_is_the_verifiers_shrunk_a_hair(yaw, pitch, hfov, vfov, seed):
    """Every direction the model's (shrunk) frustum holds, the verifier's plain one (inclusive)
    holds too; and they differ only within 1e-6 (relative) of the edges."""
    camera = CameraSpec(hfov=hfov, vfov=vfov)
    d = np.random.default_rng(seed).normal(size=(400, 3))
    model = in_photos(d, np.array([[yaw, pitch]]), camera)[0]
    reference = in_photo_reference(d, yaw, pitch, camera)
    assert not (model & ~reference).any()
    wider = in_photos(d, np.array([[yaw, pitch]]), camera, shrink=-1e-6)[0]
    narrower = in_photos(d, np.array([[yaw, pitch]]), camera, shrink=1e-6)[0]
    assert not (reference & ~wider).any() and not (narrower & ~model).any()


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_every_credited_view_is_inside_a_photo_of_its_capture_plan(seed):
    """Generated hills with a camera drawn at random: each candidate's row is what it sees
    without a camera, cut to the targets inside one of its photos by the verifier's test (up
    to edge ties: a target inside a photo narrowed by 1e-6 is credited)."""
    rng = np.random.default_rng(seed)
    low = float(rng.uniform(-90, -30))
    camera = {"hfov": float(rng.uniform(20, 100)), "vfov": float(rng.uniform(15, 80)),
              "pitch": [low, float(rng.uniform(low, 20))]}
    data = instance_dict(sensor={"range": 150, "camera": camera})
    data["terrain"]["generator"]["seed"] = seed
    problem = build(data)
    plain = build(dict(data, sensor={"range": 150}))
    spec = problem.instance.sensor.camera
    narrow = dataclasses.replace(spec, hfov=spec.hfov * (1 - 1e-6), vfov=spec.vfov * (1 - 1e-6))
    vis = problem.visibility
    for k in range(problem.candidates.count):
        seen = plain.visibility.normal_targets(k)
        d = vis.target_xyz[seen] - problem.candidates.xyz[k]
        photos = problem.captures.photos[k]
        inside = np.zeros(len(seen), dtype=bool)
        surely = np.zeros(len(seen), dtype=bool)
        for yaw, pitch in photos.tolist():
            inside |= in_photo_reference(d, yaw, pitch, spec)
            surely |= in_photo_reference(d, yaw, pitch, narrow)
        credited = np.isin(seen, vis.normal_targets(k))
        assert not (credited & ~inside).any()
        assert not (surely & ~credited).any()
        assert np.isin(vis.normal_targets(k), seen).all()
        assert len(photos) == 0 or np.all((photos[:, 1] >= low) & (photos[:, 1] <= spec.pitch[1]))


def test_a_plan_records_its_photos_and_the_verifier_recomputes_the_credit():
    camera = {"hfov": 60, "vfov": 45, "pitch": [-90, 0]}
    problem = build(dict(instance_dict(), sensor={"range": 120, "camera": camera}))
    instance = problem.instance
    solution = parse_solution(format_solution(solve(problem, "pdv")))
    assert verify_solution(instance, solution, problem).valid
    plan = next(p for p in solution.uavs if len(p.viewpoints))
    assert plan.photos is not None and len(plan.photos) == len(plan.viewpoints)
    # one photo fewer at every viewpoint: targets only it covered are not credited any more
    cut = dataclasses.replace(plan, photos=tuple(p[:-1] for p in plan.photos))
    changed = dataclasses.replace(solution, uavs=tuple(cut if p is plan else p
                                                       for p in solution.uavs))
    report = verify_solution(instance, changed, problem)
    assert any(v.kind == "coverage" for v in report.violations)
    # a pitch the gimbal cannot reach
    tilted = dataclasses.replace(plan, photos=(np.array([[0.0, 10.0]]),) + plan.photos[1:])
    changed = dataclasses.replace(solution, uavs=tuple(tilted if p is plan else p
                                                       for p in solution.uavs))
    messages = [v.message for v in verify_solution(instance, changed, problem).violations]
    assert any("a photo at pitch 10°, beyond the gimbal's -90..0°" in m for m in messages)
    # no photos at all
    bare = dataclasses.replace(plan, photos=None)
    changed = dataclasses.replace(solution, uavs=tuple(bare if p is plan else p
                                                       for p in solution.uavs))
    assert any(v.kind == "photos" for v in verify_solution(instance, changed, problem).violations)


def test_without_a_camera_nothing_changes_and_no_photo_is_written():
    data = instance_dict()
    problem = build(data)
    assert problem.instance.sensor.camera is None and not problem.photo_seconds.any()
    assert "camera" not in format_instance(problem.instance)
    assert '"photos"' not in format_solution(solve(problem, "pdv"))


def test_the_camera_key_round_trips_and_bad_values_are_refused():
    data = flat({"hfov": 73.7, "vfov": 53.1, "pitch": [-90, 10], "photo_time": 1.5})
    instance = parse_instance(json.dumps(data))
    assert parse_instance(format_instance(instance)).sensor.camera == \
        CameraSpec(hfov=73.7, vfov=53.1, pitch=(-90.0, 10.0), photo_time=1.5)
    for camera, message in (({"hfov": 70}, "sensor.camera.vfov: missing required key"),
                            ({"hfov": 0, "vfov": 5}, "sensor.camera.hfov: must be positive"),
                            ({"hfov": 175, "vfov": 5}, "sensor.camera.hfov: must be at most 170"),
                            ({"hfov": 70, "vfov": 50, "pitch": [0, -90]}, "is out of order"),
                            ({"hfov": 70, "vfov": 50, "pitch": [-100, 0]},
                             "sensor.camera.pitch[0]: must be at least -90"),
                            ({"hfov": 70, "vfov": 50, "zoom": 2}, "sensor.camera.zoom: unknown")):
        with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")):
            parse_instance(json.dumps(flat(camera)))


def test_a_viewpoints_own_photos_credit_exactly_its_row():
    """The capture plan covers everything its viewpoint is credited with: cutting the
    camera-less rows to each candidate's recorded photos gives the model's rows bit for bit
    (what ``tcover risk`` relies on when it moves the viewpoints)."""
    camera = {"hfov": 50, "vfov": 40, "pitch": [-90, 10]}
    data = instance_dict(sensor={"range": 150, "camera": camera})
    problem, plain = build(data), build(dict(data, sensor={"range": 150}))
    cut = cut_to_photos(plain.visibility, problem.candidates.xyz, problem.captures.photos,
                        problem.instance.sensor.camera)
    np.testing.assert_array_equal(cut.normal_bits, problem.visibility.normal_bits)
    fewer = cut_to_photos(plain.visibility, problem.candidates.xyz,
                          [p[:1] for p in problem.captures.photos], problem.instance.sensor.camera)
    assert fewer.counts()[0].sum() < problem.visibility.counts()[0].sum()


def test_risk_credits_coverage_inside_the_plans_photos():
    from tcover.risk import ErrorModel, assess_risk

    camera = {"hfov": 60, "vfov": 45, "pitch": [-90, 0]}
    problem = build(dict(instance_dict(), sensor={"range": 120, "camera": camera}))
    solution = solve(problem, "pdv")
    exact = assess_risk(problem.instance, problem.terrain, solution, ErrorModel(), 2, seed=1,
                        coverage=True)
    assert exact.coverage.tolist() == [1.0, 1.0]
    moved = assess_risk(problem.instance, problem.terrain, solution,
                        ErrorModel(nav_horizontal=15.0), 4, seed=1, coverage=True)
    assert moved.coverage.min() < 1.0  # the photos point where the viewpoint was planned


def test_verify_says_the_coverage_was_counted_inside_the_photos(tmp_path, capsys):
    from tcover.cli import main
    from tcover.formats.solution import write_solution

    camera = {"hfov": 60, "vfov": 45, "pitch": [-90, 0]}
    data = dict(instance_dict(), sensor={"range": 120, "camera": camera})
    (tmp_path / "cam.json").write_text(json.dumps(data))
    problem = build(data)
    solution = solve(problem, "pdv")
    write_solution(solution, tmp_path / "cam.sol.json")
    assert main(["verify", str(tmp_path / "cam.json"), str(tmp_path / "cam.sol.json")]) == 0
    photos = sum(len(p) for plan in solution.uavs for p in plan.photos)
    assert f"coverable targets seen inside {photos} recorded photos" in capsys.readouterr().out


def test_a_camera_with_viewing_cones_cuts_both_kinds_of_view_and_verifies():
    """Partial views (cones) are credited inside photos too: a pdv plan on generated hills with
    cones and a camera verifies, and no row holds a view the camera-less rows do not."""
    camera = {"hfov": 60, "vfov": 45, "pitch": [-90, 0]}
    data = dict(instance_dict(), sensor={"range": 150, "cones": {}, "camera": camera})
    problem, plain = build(data), build(dict(data, sensor={"range": 150, "cones": {}}))
    changed = 0
    for bits in ("normal_bits", "partial_bits"):
        cut, full = getattr(problem.visibility, bits), getattr(plain.visibility, bits)
        assert not (cut & ~full).any()
        changed += int((cut != full).sum())
    assert changed > 0
    solution = solve(problem, "pdv")
    assert verify_solution(problem.instance, solution, problem).valid


def test_the_plans_joint_photos_see_what_every_viewpoints_own_plan_sees_with_fewer():
    """A fleet plan on the demo terrain with a camera: the photos it records (the joint cover)
    are fewer than its viewpoints' own capture plans together, none more at a viewpoint than
    its own plan, every sortie no slower than with the own plans, and the verifier counts the
    same coverage either way."""
    data = json.loads((ROOT / "instances" / "demo.json").read_text())
    data.update(uavs=2, fleet={"speed": {"capture": 1}, "launch": [940, 220], "return": True,
                               "endurance": 1500, "sorties": 4})
    data["sensor"]["camera"] = {"hfov": 60, "vfov": 45, "photo_time": 1.5}
    problem = build(data)
    solution = solve(problem, "pdv")
    report = verify_solution(problem.instance, solution, problem)
    assert report.valid and solution.status == "feasible"
    index = {tuple(x): k for k, x in enumerate(problem.candidates.xyz.tolist())}
    own = []
    for plan in solution.uavs:
        mine = tuple(problem.captures.photos[index[tuple(v)]] for v in plan.viewpoints.tolist())
        assert all(len(j) <= len(o) for j, o in zip(plan.photos, mine, strict=True))
        own.append(mine)
    joint = sum(len(p) for plan in solution.uavs for p in plan.photos)
    assert joint < 0.5 * sum(len(p) for mine in own for p in mine)
    # the same plan with every viewpoint's own photos: the same coverage, no quicker sortie
    from tcover.model.missions import mission_plan

    rebuilt = []
    for u, (plan, mine) in enumerate(zip(solution.uavs, own, strict=True)):
        stops = [[index[tuple(v)] for v in s.viewpoints.tolist()] for s in plan.sorties]
        slow = mission_plan(problem, stops, int(problem.start_nodes[u]))
        assert all(a.flight_time_s <= b.flight_time_s + 1e-9
                   for a, b in zip(plan.sorties, slow.sorties, strict=True))
        rebuilt.append(dataclasses.replace(slow, photos=mine))
    fuller = dataclasses.replace(solution, uavs=tuple(rebuilt),
                                 makespan_s=max(p.flight_time_s for p in rebuilt))
    again = verify_solution(problem.instance, fuller, problem)
    assert again.valid and again.seen == report.seen
