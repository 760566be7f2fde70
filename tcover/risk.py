"""How often a plan is seen in worlds that differ from its instance: Monte Carlo over the errors
(docs/design.md §18.4).

Each world draws, from one seeded generator, in this order: every outpost's true position
(uniformly in its disc) and mast (uniformly within ± its error, at least 0); a DEM error field
(white noise smoothed by a Gaussian of the stated correlation length, scaled to the stated
standard deviation and clipped to ± the stated bound); and per flight vertex a navigation
offset (horizontally uniform in the disc, vertically uniform within ±), the UAV flying straight
between its displaced vertices.  Every segment is then checked exactly in that world — against
every outpost at every point (:func:`tcover.model.hidden.segments_in_world`), and inside
``[clearance, max_agl]`` above the true terrain — and where it is seen, the seen share of its
length is measured by the plain reference (:func:`tcover.model.hidden.exposed_fraction_reference`).

Coverage is credited to a plan from its planned viewpoints over the DEM (docs/design.md §18.3);
with ``coverage=True`` each world also recomputes what the displaced viewpoints see over the
true terrain (the model's fast rows and pairing rule), so the share of the plan's nominally seen
targets still seen — and which targets the errors may cost — is measured, not assumed.  With
``reference_sample`` that many segments of each world, drawn at random, are checked again with
the plain reference (:func:`tcover.model.hidden.exposed_parameter_reference`, every point); a
disagreement with the kernel raises.

It works on any plan, robust or not, with any error model: that is how a team compares them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter

from tcover.formats.instance import Instance
from tcover.formats.solution import Solution, viewpoint_vertices
from tcover.model.camera import cut_to_photos
from tcover.model.candidates import Candidates
from tcover.model.coverage import coverable_by
from tcover.model.hidden import (
    corridor_violation_reference,
    exposed_fraction_reference,
    exposed_parameter_reference,
    segments_in_world,
)
from tcover.model.terrain import Terrain
from tcover.model.visibility import compute_visibility


@dataclass(frozen=True)
class ErrorModel:
    """The errors the worlds are drawn with (metres).

    Attributes
    ----------
    outpost_position
        Radius of the disc each outpost stands in, uniformly.
    mast
        Each mast within ± this, uniformly (never below 0).
    dem_sigma
        Standard deviation of the DEM error field before clipping.
    dem_bound
        The field is clipped to ± this.
    correlation_length
        Standard deviation (m) of the Gaussian the white noise is smoothed with.
    nav_horizontal, nav_vertical
        Each flight vertex is displaced uniformly within this horizontal disc and vertical
        range.
    extremes
        Draw every error at its bound instead: outposts and flight vertices on their circles
        (uniform bearing), masts at their highest, vertices at ``±nav_vertical`` (the DEM
        field as above: give a ``dem_sigma`` above ``dem_bound`` to push it to its bounds).
        The worlds the sampled steps of docs/design.md §18.2 would miss are there if anywhere.
    """

    outpost_position: float = 0.0
    mast: float = 0.0
    dem_sigma: float = 0.0
    dem_bound: float = 0.0
    correlation_length: float = 0.0
    nav_horizontal: float = 0.0
    nav_vertical: float = 0.0
    extremes: bool = False

    def describe(self) -> str:
        return (("at their bounds: " if self.extremes else "")
                + f"outposts within {self.outpost_position:g} m, masts ±{self.mast:g} m, DEM error "
                f"σ {self.dem_sigma:g} m clipped to ±{self.dem_bound:g} m (correlation length "
                f"{self.correlation_length:g} m), navigation {self.nav_horizontal:g} m horizontal "
                f"/ {self.nav_vertical:g} m vertical")


def stated_errors(instance: Instance, terrain: Terrain) -> ErrorModel:
    """The error model an instance states: its largest outpost and mast errors, the DEM's
    bound (σ half of it, correlated over 10 cells) and its navigation error."""
    outposts = instance.outposts
    bound = instance.terrain.vertical_error
    nav = instance.flight.navigation_error
    return ErrorModel(
        outpost_position=max((o.position_error for o in outposts), default=0.0),
        mast=max((o.mast_error for o in outposts), default=0.0),
        dem_sigma=bound / 2, dem_bound=bound,
        correlation_length=10 * float(min(terrain.dx, terrain.dy)),
        nav_horizontal=nav.horizontal, nav_vertical=nav.vertical)


@dataclass(frozen=True)
class Risk:
    """What the worlds showed.

    Attributes
    ----------
    worlds
        How many worlds were drawn.
    seen_worlds
        In how many some point of the plan was seen by some outpost.
    outside_worlds
        In how many some point left the corridor (below the clearance or above ``max_agl``
        over the true terrain).
    seen_length
        ``(worlds,)`` metres of flight seen in each world.
    segment_seen
        Per UAV, ``(segments,)`` the share of worlds in which each segment was seen.
    coverage
        ``(worlds,)`` the share of the targets the plan sees over the DEM that it still sees in
        each world (``None`` unless asked for).
    target_missed
        ``(targets,)`` per valid node (ascending flat grid index), the share of worlds in which
        a target the plan sees over the DEM was not seen (``None`` unless asked for).
    reference_checked
        Segments checked again with the plain reference (all agreed with the kernel).
    """

    worlds: int
    seen_worlds: int
    outside_worlds: int
    seen_length: np.ndarray
    segment_seen: list[np.ndarray]
    coverage: np.ndarray | None = None
    target_missed: np.ndarray | None = None
    reference_checked: int = 0

    @property
    def seen_share(self) -> float:
        return self.seen_worlds / self.worlds if self.worlds else 0.0

    def to_dict(self, errors: ErrorModel, seed: int) -> dict:
        return {"format": "tcover-risk/1", "worlds": self.worlds, "seed": seed,
                "errors": errors.__dict__, "seen_worlds": self.seen_worlds,
                "outside_worlds": self.outside_worlds, "seen_share": self.seen_share,
                "expected_seen_length_m": float(self.seen_length.mean()) if self.worlds else 0.0,
                "seen_length_m": self.seen_length.tolist(),
                "segment_seen": [p.tolist() for p in self.segment_seen],
                "reference_checked": self.reference_checked,
                **({} if self.coverage is None else self._coverage_dict())}

    def _coverage_dict(self) -> dict:
        """What the errors may cost of the coverage: per world the share kept, and which
        targets (by their index among the valid nodes) were missed in how many worlds."""
        missed = np.flatnonzero(self.target_missed > 0)
        return {"coverage": self.coverage.tolist(),
                "targets_missed_in_a_tenth_of_worlds": int((self.target_missed >= 0.1).sum()),
                "targets_missed": {"target": missed.tolist(),
                                   "share": self.target_missed[missed].tolist()}}


def _dem_error(rng: np.random.Generator, terrain: Terrain, errors: ErrorModel) -> np.ndarray:
    noise = rng.standard_normal(terrain.shape)
    if errors.correlation_length > 0:
        noise = gaussian_filter(noise, (errors.correlation_length / terrain.dy,
                                        errors.correlation_length / terrain.dx), mode="reflect")
        noise /= max(float(noise.std()), 1e-12)
    return np.clip(errors.dem_sigma * noise, -errors.dem_bound, errors.dem_bound)


def _in_disc(rng: np.random.Generator, radius: float, n: int, edge: bool) -> np.ndarray:
    """``(n, 2)`` offsets uniformly in the disc (on its circle with ``edge``)."""
    angle = rng.uniform(0.0, 2 * math.pi, n)
    distance = radius * (np.ones(n) if edge else np.sqrt(rng.uniform(0.0, 1.0, n)))
    return np.column_stack([distance * np.cos(angle), distance * np.sin(angle)])


def _world_sees(terrain: Terrain, error: np.ndarray | None, viewpoints: np.ndarray,
                instance: Instance, photos) -> np.ndarray:
    """``(targets,)`` bool over the valid nodes: what ``viewpoints`` see together over the
    terrain raised by ``error`` (the model's rows and pairing rule; with a camera, inside
    each viewpoint's ``photos``)."""
    world = terrain if error is None else dataclasses.replace(
        terrain, heights=terrain.heights + error, los_heights=terrain.los_heights + error)
    k = len(viewpoints)
    if k == 0:
        return np.zeros(int(terrain.valid.sum()), dtype=bool)
    chosen = Candidates(graph_node=np.arange(k), xyz=np.asarray(viewpoints, dtype=float),
                        component=np.zeros(k, dtype=np.int64), stride=1)
    visibility = compute_visibility(world, chosen, instance.sensor)
    if instance.sensor.camera is not None:
        visibility = cut_to_photos(visibility, chosen.xyz, photos, instance.sensor.camera)
    return coverable_by(visibility, chosen, np.arange(k))


def _reference_agrees(hl, t, a, b, eyes, ranges, clearance, max_agl, seen, outside) -> bool:
    grid = (hl, t.x0, t.y0, t.dx, t.dy)
    exposed = any(exposed_parameter_reference(*grid, a, b, eye, reach) is not None
                  for eye, reach in zip(eyes, ranges, strict=True))
    leaves = corridor_violation_reference(*grid, a, b, clearance, max_agl, 1e-9) is not None
    return exposed == seen and leaves == outside


def assess_risk(instance: Instance, terrain: Terrain, solution: Solution, errors: ErrorModel,
                worlds: int, seed: int, progress=None, *, coverage: bool = False,
                reference_sample: int = 0) -> Risk:
    """Draw ``worlds`` worlds with ``errors`` (seeded by ``seed``) and check the plan in each.

    ``progress(done, worlds)`` is called after each world.  ``coverage`` also measures what the
    plan still sees in each world; ``reference_sample`` re-checks that many segments per world
    with the plain reference.  The same seed gives the same worlds and the same figures on any
    machine.

    Raises
    ------
    AssertionError
        If the plain reference and the kernel disagree on a re-checked segment.
    """
    rng = np.random.default_rng(seed)
    pick = np.random.default_rng([seed, 1])  # the re-checked segments: the worlds stay the same
    flights = [np.asarray(p.flight, dtype=float) for p in solution.uavs]
    at = [viewpoint_vertices(f, p.viewpoints, 1e-6) for f, p in zip(flights, solution.uavs,
                                                                     strict=True)]
    views = [[v for v in a if v is not None] for a in at]
    # each viewpoint's photos, in the order of views (none recorded: nothing credited)
    photos = [p.photos[i] if p.photos is not None else np.zeros((0, 2))
              for p, a in zip(solution.uavs, at, strict=True)
              for i, v in enumerate(a) if v is not None]
    spec, outposts = instance.flight, instance.outposts
    t = terrain
    seen_length = np.zeros(worlds)
    counts = [np.zeros(max(len(f) - 1, 1)) for f in flights]
    nominal = None
    if coverage:
        planned = [f[v] for f, v in zip(flights, views, strict=True) if len(v)]
        nominal = _world_sees(t, None, np.concatenate(planned) if planned else np.zeros((0, 3)),
                              instance, photos)
        shares, missed = np.zeros(worlds), np.zeros(nominal.shape)
    seen_worlds = outside_worlds = checked = 0
    ranges = np.array([np.inf if o.range is None else o.range for o in outposts])
    for w in range(worlds):
        edge = errors.extremes
        shift = _in_disc(rng, errors.outpost_position, len(outposts), edge)
        masts = np.array([max(o.mast + (errors.mast if edge else
                                        rng.uniform(-errors.mast, errors.mast)), 0.0)
                          for o in outposts])
        error = _dem_error(rng, t, errors) if errors.dem_bound else None
        hl = t.los_heights if error is None else t.los_heights + error
        ground = dataclasses.replace(t, los_heights=hl).height_at
        eyes = np.array([(o.x + dx, o.y + dy, float(ground(o.x + dx, o.y + dy)) + m)
                         for o, (dx, dy), m in zip(outposts, shift, masts, strict=True)]
                        ).reshape(-1, 3)
        any_seen = any_outside = False
        displaced_views = []
        for u, flight in enumerate(flights):
            if len(flight) == 0:
                continue
            moved = flight.copy()
            moved[:, :2] += _in_disc(rng, errors.nav_horizontal, len(flight), edge)
            moved[:, 2] += (errors.nav_vertical * rng.choice([-1.0, 1.0], len(flight)) if edge
                            else rng.uniform(-errors.nav_vertical, errors.nav_vertical,
                                             len(flight)))
            moved[:, 0] = np.clip(moved[:, 0], t.x0, t.x1)
            moved[:, 1] = np.clip(moved[:, 1], t.y0, t.y1)
            displaced_views.append(moved[views[u]])
            a, b = (moved[:-1], moved[1:]) if len(moved) > 1 else (moved, moved)
            seen, outside = segments_in_world(hl, t.x0, t.y0, t.dx, t.dy, a, b, eyes, ranges,
                                              spec.clearance, spec.max_agl)
            counts[u] += seen
            any_seen |= bool(seen.any())
            any_outside |= bool(outside.any())
            for k in np.flatnonzero(seen):
                share = max(exposed_fraction_reference(hl, t.x0, t.y0, t.dx, t.dy, a[k], b[k],
                                                       eye, reach)
                            for eye, reach in zip(eyes, ranges, strict=True))
                seen_length[w] += share * float(np.linalg.norm(b[k] - a[k]))
            for k in pick.choice(len(a), size=min(reference_sample, len(a)), replace=False):
                checked += 1
                assert _reference_agrees(hl, t, a[k], b[k], eyes, ranges, spec.clearance,
                                         spec.max_agl, bool(seen[k]), bool(outside[k])), \
                    f"world {w}: the reference and the kernel disagree on UAV {u + 1} segment {k + 1}"
        if coverage:
            still = _world_sees(t, error, np.concatenate(displaced_views) if displaced_views
                                else np.zeros((0, 3)), instance, photos)
            lost = nominal & ~still
            shares[w] = 1.0 - lost.sum() / max(int(nominal.sum()), 1)
            missed += lost
        seen_worlds += any_seen
        outside_worlds += any_outside
        if progress is not None:
            progress(w + 1, worlds)
    return Risk(worlds=worlds, seen_worlds=seen_worlds, outside_worlds=outside_worlds,
                seen_length=seen_length,
                segment_seen=[c / worlds if worlds else c for c in counts],
                coverage=shares if coverage else None,
                target_missed=missed / worlds if coverage and worlds else None,
                reference_checked=checked)
