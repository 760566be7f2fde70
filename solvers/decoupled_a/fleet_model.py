"""The routing data of a fleet instance: guards, exact leg times and lengths, bases, vehicles.

Leg times are the oracle's times of the legs the library draws (:mod:`tcover.model.missions`):
``site_time_rows(a)[0][b]`` for a leg between viewpoints, ``site_time_rows(L)`` out of and back
into a launch site ``L`` (a leg into it is its tree reversed); a leg into a viewpoint on a launch
node counts the slower and longer of its two drawings.  A guard's own seconds are a capture
plus the viewpoint's photo seconds, ``problem.photo_seconds`` (:attr:`FleetModel.photo`).  Where
UAVs fly: with launch sites, a UAV's vehicle flies in its site's component; without, every
component with a guard gets a UAV (coverage first) and further UAVs go, one at a time, to the
component with the most work per UAV (a nearest-neighbour chain's flight time plus its captures
and photos); with ``return`` the bases are chosen there by k-medoids on flight distance among the
guards whose one-viewpoint sortie fits the endurance, and a base is the first viewpoint of the
UAV's first sortie.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from solvers.shared.guards import nearest_chain
from tcover.model.missions import ground_height

#: Integer scale of flight times in the fleet model: milliseconds (lengths stay in millimetres).
TIME_SCALE = 1000


def round_up(values, scale: int) -> np.ndarray:
    """Seconds or metres as integers rounded up (``inf`` → 0: such arcs are removed)."""
    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    return np.where(finite, np.ceil(np.where(finite, values, 0.0) * scale), 0).astype(np.int64)


@dataclass
class FleetBase:
    """Where some UAVs' sorties take off and land: a launch site, or (``return`` without launch
    sites) a base viewpoint.  Arrays are over the routed guards; ``back_*`` is ``None`` for open
    sorties (they land at their last viewpoint)."""

    component: int
    out_t: np.ndarray  # seconds of the leg base → guard
    out_l: np.ndarray  # metres of it
    back_t: np.ndarray | None  # seconds of the leg guard → base
    back_l: np.ndarray | None
    takeoff_t: float  # take-off climb at the base, seconds
    land_t: float  # landing descent at the base, seconds
    first_t: float = 0.0  # more on the first take-off: the base viewpoint's capture and photos, s
    base_guard: int | None = None  # candidate index of a base viewpoint (first of sortie 1)


@dataclass
class FleetVehicle:
    """One routing vehicle: one UAV and all its sorties, one after another."""

    uav: int
    base: int | None  # index into FleetModel.bases; None: takes off at its first viewpoint
    component: int | None = None  # without a base: the component it flies in


@dataclass
class FleetModel:
    """The routing data of a fleet instance (module docstring): routed guards, exact leg
    times and lengths (floats, from the distance oracle's rows), bases and vehicles."""

    guards: list[int]  # candidate indices
    component: np.ndarray  # (n,)
    leg_t: np.ndarray  # (n, n) seconds of the leg a → b as the library draws it (inf across)
    leg_l: np.ndarray  # (n, n) metres
    climb_t: np.ndarray  # (n,) take-off climb at each guard, seconds
    descent_t: np.ndarray  # (n,) landing descent at each guard, seconds
    weight: np.ndarray  # (n,) worth of each guard when guards must be dropped
    bases: list[FleetBase]
    vehicles: list[FleetVehicle]
    capture: float  # seconds per viewpoint
    photo: np.ndarray  # (n,) each guard's photo seconds, beside the capture (0: no camera)
    closed: bool  # fleet.return
    sorties: int
    endurance: float | None  # seconds per sortie
    max_length: float | None  # metres per sortie
    turnaround: float  # seconds between sorties
    makespan: bool
    cruise: float  # metres per second

    @property
    def optional(self) -> bool:
        """Whether guards may be dropped (a limit per sortie may keep some out of reach)."""
        return self.endurance is not None or self.max_length is not None


def height_above_ground(problem, node: int) -> float:
    """Metres from the ground up to graph node ``node``."""
    return max(float(problem.graph.xyz[int(node), 2]) - ground_height(problem, int(node)), 0.0)


def fleet_model(problem, guards: list[int], uavs: int, weight: np.ndarray | None = None,
                bases_known_only: bool = False) -> FleetModel:
    """The routing data for ``guards`` on a fleet instance.

    Parameters
    ----------
    problem
        The problem (with a ``fleet`` section).
    guards
        The guards to route (candidate indices).
    uavs
        Number of UAVs.
    weight
        The worth of each guard when some must be dropped (default: all 1).
    bases_known_only
        A deadline struck while the rows were computed: UAVs whose launch site has no row yet
        get no vehicle.
    """
    model = _guard_model(problem, guards, weight)
    n = len(model.guards)
    if problem.start_nodes is not None:
        return _with_launch_sites(problem, model, bases_known_only)
    if model.closed and n:
        return _with_base_viewpoints(model, uavs)
    if n:
        count = _uav_counts(model.leg_t, model.component, uavs, model.capture, model.photo,
                            np.ones(n, dtype=bool))
        comps = [c for c, k in count.items() for _ in range(k)]
        vehicles = [FleetVehicle(u, None, c) for u, c in enumerate(comps)]
        return dataclasses.replace(model, vehicles=vehicles)
    return model


def _guard_model(problem, guards: list[int], weight: np.ndarray | None) -> FleetModel:
    """The model of ``guards`` without bases or vehicles: their legs, climbs and descents."""
    fleet = problem.rules
    speed = fleet.speed
    cands, oracle = problem.candidates, problem.distances
    guards = [int(g) for g in guards]
    gidx = np.asarray(guards, dtype=np.int64)
    nodes = cands.graph_node[gidx]
    n = len(guards)
    leg_l = oracle.site_rows(nodes)[:, gidx].astype(np.float64) if n else np.zeros((0, 0))
    leg_t = (np.stack([oracle.site_time_rows(v)[0][gidx] for v in nodes]).astype(np.float64)
             if n else np.zeros((0, 0)))
    up = np.array([height_above_ground(problem, v) for v in nodes])
    component = cands.component[gidx] if n else np.zeros(0, dtype=np.int64)
    weight = np.ones(n) if weight is None else np.asarray(weight, dtype=np.float64)
    return FleetModel(guards=guards, component=np.asarray(component), leg_t=leg_t, leg_l=leg_l,
                      climb_t=up / speed.climb, descent_t=up / speed.descent, weight=weight,
                      bases=[], vehicles=[], capture=speed.capture,
                      photo=np.asarray(problem.photo_seconds, dtype=np.float64)[gidx],
                      closed=fleet.return_to_launch,
                      sorties=fleet.sorties, endurance=fleet.flight_limit,
                      max_length=fleet.max_length, turnaround=fleet.turnaround,
                      makespan=fleet.objective == "makespan", cruise=speed.cruise)


def _with_launch_sites(problem, model: FleetModel, bases_known_only: bool) -> FleetModel:
    """``model`` with a base per launch site and a vehicle per UAV flying from its own; a leg
    into a viewpoint that sits on a launch node may be drawn either way, so it counts the
    slower (and longer) of the two."""
    speed = problem.rules.speed
    oracle = problem.distances
    starts = problem.start_nodes
    gidx = np.asarray(model.guards, dtype=np.int64)
    nodes = problem.candidates.graph_node[gidx]
    usable = [int(s) for s in dict.fromkeys(int(s) for s in starts)
              if not bases_known_only or oracle.has_site_row(s)]
    rows = {s: (oracle.site_time_rows(s), oracle.site_row(s)) for s in usable}
    for j, v in enumerate(nodes):
        if int(v) in rows:  # a viewpoint on a launch node: either drawing of a leg into it
            (_, back), dist = rows[int(v)]
            model.leg_t[:, j] = np.maximum(model.leg_t[:, j], back[gidx])
            model.leg_l[:, j] = np.maximum(model.leg_l[:, j], dist[gidx])
    bases: list[FleetBase] = []
    which = {}
    for s in usable:
        (out, back), dist = rows[s]
        height = height_above_ground(problem, s)
        which[s] = len(bases)
        bases.append(FleetBase(
            component=problem.graph.component_of(s), out_t=out[gidx].astype(np.float64),
            out_l=dist[gidx].astype(np.float64),
            back_t=back[gidx].astype(np.float64) if model.closed else None,
            back_l=dist[gidx].astype(np.float64) if model.closed else None,
            takeoff_t=height / speed.climb, land_t=height / speed.descent))
    vehicles = [FleetVehicle(u, which[int(s)]) for u, s in enumerate(starts) if int(s) in which]
    return dataclasses.replace(model, bases=bases, vehicles=vehicles)


def _with_base_viewpoints(model: FleetModel, uavs: int) -> FleetModel:
    """``model`` (``return`` without launch sites) with a base viewpoint per UAV
    (:func:`_return_bases`), taken out of the routed guards: each is the first viewpoint of
    its UAV's first sortie, and every sortie of that UAV takes off and lands there."""
    n = len(model.guards)
    # A base must fly its one-viewpoint sortie within the limits as the model rounds it.
    alone = round_up(model.climb_t + model.capture + model.photo + model.descent_t, TIME_SCALE)
    eligible = np.ones(n, dtype=bool) if model.endurance is None else \
        alone <= int(np.floor(model.endurance * TIME_SCALE))
    chosen = _return_bases(model.leg_t, model.leg_l, model.component, uavs, model.capture,
                           model.photo, eligible)
    bases = [FleetBase(component=int(model.component[b]), out_t=model.leg_t[b],
                       out_l=model.leg_l[b], back_t=model.leg_t[:, b], back_l=model.leg_l[:, b],
                       takeoff_t=model.climb_t[b], land_t=model.descent_t[b],
                       first_t=model.capture + model.photo[b], base_guard=model.guards[b])
             for b in chosen]
    vehicles = [FleetVehicle(u, u) for u in range(len(chosen))]
    routed = np.setdiff1d(np.arange(n), chosen)
    return take_guards(dataclasses.replace(model, bases=bases, vehicles=vehicles), routed)


def _uav_counts(leg_t: np.ndarray, components: np.ndarray, uavs: int, capture: float,
                photo: np.ndarray, eligible: np.ndarray) -> dict[int, int]:
    """How many UAVs each component gets when no launch site says (coverage first): one per
    component with an ``eligible`` guard, in the guards' order; then each further UAV to the
    component with the most work per UAV — the flight time of a nearest-neighbour chain over
    its guards plus their captures (``capture`` seconds each) and photos (``photo``, seconds
    per guard), over its UAV count — at most one UAV per eligible guard."""
    comps = list(dict.fromkeys(int(c) for c in components[eligible]))[:uavs]
    work = {}
    for c in comps:
        idx = np.flatnonzero(components == c)
        chain = nearest_chain(leg_t[np.ix_(idx, idx)])
        work[c] = capture * len(idx) + float(photo[idx].sum()) + float(
            sum(leg_t[idx[a], idx[b]] for a, b in zip(chain[:-1], chain[1:], strict=True)))
    count = dict.fromkeys(comps, 1)
    for _ in range(uavs - len(comps)):
        open_ = [c for c in comps if count[c] < int(((components == c) & eligible).sum())]
        if not open_:
            break
        best = max(open_, key=lambda c: (work[c] / count[c], -comps.index(c)))
        count[best] += 1
    return count


def _return_bases(leg_t: np.ndarray, leg_l: np.ndarray, components: np.ndarray, uavs: int,
                  capture: float, photo: np.ndarray, eligible: np.ndarray) -> list[int]:
    """Base viewpoints for ``return`` without launch sites (indices into the guards): as many
    per component as :func:`_uav_counts` gives, by k-medoids on flight distance among its
    eligible guards (from the medoid and then the farthest guards, at most 20 rounds)."""
    count = _uav_counts(leg_t, components, uavs, capture, photo, eligible)
    comps = list(count)
    members = {c: np.flatnonzero((components == c) & eligible) for c in comps}
    bases: list[int] = []
    for c in comps:
        idx, k = members[c], count[c]
        d = leg_l[np.ix_(idx, idx)]
        chosen = [int(np.argmin(d.sum(axis=1)))]
        while len(chosen) < k:
            chosen.append(int(np.argmax(d[:, chosen].min(axis=1))))
        for _ in range(20):
            nearest = np.asarray(chosen)[np.argmin(d[:, chosen], axis=1)]
            moved = []
            for m in chosen:
                cluster = np.flatnonzero(nearest == m)
                moved.append(int(cluster[np.argmin(d[np.ix_(cluster, cluster)].sum(axis=1))])
                             if len(cluster) else m)
            if moved == chosen:
                break
            chosen = moved
        bases.extend(int(idx[m]) for m in chosen)
    return bases


def take_guards(model: FleetModel, order: np.ndarray) -> FleetModel:
    """The model with its guards ``order`` (indices: a permutation, or the ones kept)."""
    o = np.asarray(order, dtype=np.int64)

    def take(a):
        return None if a is None else a[o]

    bases = [dataclasses.replace(b, out_t=b.out_t[o], out_l=b.out_l[o], back_t=take(b.back_t),
                                 back_l=take(b.back_l)) for b in model.bases]
    return dataclasses.replace(model, guards=[model.guards[k] for k in o],
                               component=model.component[o], leg_t=model.leg_t[np.ix_(o, o)],
                               leg_l=model.leg_l[np.ix_(o, o)], climb_t=model.climb_t[o],
                               descent_t=model.descent_t[o], weight=model.weight[o],
                               photo=model.photo[o], bases=bases)
