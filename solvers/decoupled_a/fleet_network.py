"""The routing network of a :class:`~solvers.decoupled_a.fleet_model.FleetModel`: nodes, battery
swaps and integer arc matrices, and the sorties a vehicle's route over it flies.

One routing vehicle per UAV flies all its sorties one after another, with *battery swaps*
between them — not one vehicle per (UAV, sortie): OR-Tools vehicles start at fixed nodes, and an
open sortie takes off where the previous one landed, which only a chain can say; one vehicle per
UAV also makes the makespan one span per vehicle.  A swap is a pair of nodes, a landing and the
take-off that must follow it.  With ``return`` the swaps are at the UAV's base (its launch site,
or its base viewpoint): ``sorties - 1`` of them in every route (at most twice the UAV's share of
its component's guards), and the sortie between two may be empty, so that local search opens and
closes sorties by moving guards.  For open sorties a swap sits at a guard ("land there, take off
there again"), optional, right after it.

Arcs carry a sortie's time — the take-off climb at its first node, its legs, the landing descent
at its last and a capture per viewpoint plus the viewpoint's photo seconds,
``problem.photo_seconds`` (on the arc into it), as :func:`tcover.model.fleet.sortie_time` adds
them up — and its length as integers rounded **up** (milliseconds, millimetres), and the limits
(:func:`sortie_limits`) are rounded **down**, so a plan the model admits keeps every limit as the
library recomputes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solvers.decoupled_a.fleet_model import TIME_SCALE, FleetModel, round_up
from solvers.decoupled_a.search import SCALE


@dataclass
class Network:
    """The routing nodes of a :class:`~solvers.decoupled_a.fleet_model.FleetModel` and their
    integer arc matrices.

    Nodes: ``0..n-1`` the guards (in the model's order); then ``n_swaps`` battery swaps, each
    a pair of nodes — a *landing* node ``n + k`` and a *take-off* node ``n + n_swaps + k`` that
    must follow it; then one start and one end per vehicle.  A swap is either

    * *at a guard* (open sorties): "land at guard g, take off there again", optional, only
      right after g; or
    * *at a base* (``return``): "back at the base, take off from it again", one vehicle's,
      always in its route; a sortie between two of them may be empty (no flight).

    The per-sortie limits are refilled between a landing and its take-off (the landing node's
    slack), so the take-off leg is paid from the fresh battery."""

    n: int
    swap_of: np.ndarray  # (n_swaps,) the guard a swap lands at (open), or -1
    swap_vehicle: np.ndarray  # (n_swaps,) the vehicle a base swap belongs to, or -1
    start: list[int]
    end: list[int]
    ok: np.ndarray  # (N, N) bool: arcs that exist
    time_ms: np.ndarray  # (N, N) sortie seconds an arc adds, rounded up, in ms
    length_mm: np.ndarray  # (N, N) metres, rounded up, in mm
    clock_ms: np.ndarray  # (N, N) time_ms and the turnarounds, for the makespan

    @property
    def size(self) -> int:
        return len(self.ok)

    @property
    def swaps(self) -> int:
        return len(self.swap_of)

    @property
    def at_guards(self) -> bool:
        """Whether the swaps are at guards (open sorties) rather than at bases."""
        return bool(self.swaps) and self.swap_of[0] >= 0

    def landing(self, k: int) -> int:
        return self.n + k

    def takeoff(self, k: int) -> int:
        return self.n + self.swaps + k

    def is_landing(self, node: int) -> bool:
        return self.n <= node < self.n + self.swaps


@dataclass
class _Arcs:
    """The arcs of a network under construction: which exist, and the sortie seconds, metres
    and turnaround seconds each adds (floats, rounded up at the end)."""

    ok: np.ndarray
    sec: np.ndarray
    met: np.ndarray
    turn: np.ndarray

    @classmethod
    def none(cls, size: int) -> _Arcs:
        return cls(np.zeros((size, size), dtype=bool), np.zeros((size, size)),
                   np.zeros((size, size)), np.zeros((size, size)))


def _base_swaps(model: FleetModel) -> list[int]:
    """The vehicle of each base swap (``return``): ``sorties - 1`` per vehicle, but no more
    than twice its share of its component's guards (more sorties than guards buy nothing)."""
    share = {}
    for v in model.vehicles:
        c = model.bases[v.base].component
        share[c] = share.get(c, 0) + 1
    owners = []
    for v, vehicle in enumerate(model.vehicles):
        c = model.bases[vehicle.base].component
        guards = int((model.component == c).sum())
        owners += [v] * min(model.sorties - 1, 2 * -(-guards // share[c]))
    return owners


def _swaps(model: FleetModel) -> tuple[np.ndarray, np.ndarray]:
    """``(swap_of, swap_vehicle)`` of :class:`Network`: none when one sortie holds everything,
    one per guard for open sorties, :func:`_base_swaps` with ``return``."""
    n = len(model.guards)
    empty = np.zeros(0, dtype=np.int64)
    if model.sorties == 1 or not model.optional:  # one sortie holds everything: no swaps
        return empty, empty
    if not model.closed:
        return np.arange(n), np.full(n, -1)
    swap_vehicle = np.asarray(_base_swaps(model), dtype=np.int64)
    return np.full(len(swap_vehicle), -1), swap_vehicle


def build_network(model: FleetModel) -> Network:
    """The routing network of ``model`` (:class:`Network`)."""
    n, cap = len(model.guards), model.capture
    comp = model.component
    n_veh = len(model.vehicles)
    swap_of, swap_vehicle = _swaps(model)
    n_sw = len(swap_of)
    start = [n + 2 * n_sw + v for v in range(n_veh)]
    end = [n + 2 * n_sw + n_veh + v for v in range(n_veh)]
    arcs = _Arcs.none(n + 2 * n_sw + 2 * n_veh)
    same = (comp[:, None] == comp[None, :]) & ~np.eye(n, dtype=bool)
    same &= np.isfinite(model.leg_t) & np.isfinite(model.leg_l)
    g = slice(0, n)
    arcs.ok[g, g] = same
    arcs.sec[g, g] = model.leg_t + cap + model.photo[None, :]  # the photos at the guard entered
    arcs.met[g, g] = model.leg_l
    for k in range(n_sw):
        land, take = n + k, n + n_sw + k
        arcs.ok[land, take] = True
        if swap_of[k] >= 0:
            _guard_swap_arcs(model, arcs, int(swap_of[k]), land, take, same)
        else:
            v = int(swap_vehicle[k])
            mine = n + np.flatnonzero(swap_vehicle == v)
            _base_swap_arcs(model, arcs, v, land, take, mine, start[v], end[v])
    for v in range(n_veh):
        _vehicle_arcs(model, arcs, v, start[v], end[v])
    time_ms = np.where(arcs.ok, round_up(arcs.sec, TIME_SCALE), 0)
    length_mm = np.where(arcs.ok, round_up(arcs.met, SCALE), 0)
    clock_ms = time_ms + np.where(arcs.ok, round_up(arcs.turn, TIME_SCALE), 0)
    return Network(n=n, swap_of=swap_of, swap_vehicle=swap_vehicle, start=start, end=end,
                   ok=arcs.ok, time_ms=time_ms, length_mm=length_mm, clock_ms=clock_ms)


def _guard_swap_arcs(model: FleetModel, arcs: _Arcs, a: int, land: int, take: int,
                     same: np.ndarray) -> None:
    """A swap at guard ``a`` (open sorties): land at it, take off there again."""
    g = slice(0, len(model.guards))
    arcs.ok[a, land] = True
    arcs.sec[a, land] = model.descent_t[a]
    arcs.turn[land, take] = model.turnaround
    arcs.ok[take, g] = same[a]
    arcs.sec[take, g] = model.climb_t[a] + model.leg_t[a] + model.capture + model.photo
    arcs.met[take, g] = model.leg_l[a]


def _base_swap_arcs(model: FleetModel, arcs: _Arcs, v: int, land: int, take: int,
                    mine: np.ndarray, start: int, end: int) -> None:
    """A swap of vehicle ``v`` at its base (``return``): back at the base, take off from it
    again; ``mine`` are the landing nodes of all its swaps (an empty sortie joins two)."""
    g = slice(0, len(model.guards))
    base = model.bases[model.vehicles[v].base]
    inside = model.component == base.component
    arcs.ok[g, land] = inside
    arcs.sec[g, land] = base.back_t + base.land_t
    arcs.met[g, land] = base.back_l
    arcs.ok[take, g] = inside
    arcs.sec[take, g] = base.takeoff_t + base.out_t + model.capture + model.photo
    arcs.met[take, g] = base.out_l
    arcs.turn[take, g] = model.turnaround  # between two sorties that fly
    arcs.ok[take, mine[mine != land]] = True  # an empty sortie
    arcs.ok[take, end] = True
    arcs.ok[start, land] = True  # an empty first sortie (or the base viewpoint alone)
    arcs.sec[start, land] = base.takeoff_t + base.first_t + base.land_t \
        if base.base_guard is not None else 0.0


def _vehicle_arcs(model: FleetModel, arcs: _Arcs, v: int, st: int, en: int) -> None:
    """Vehicle ``v``'s start ``st`` and end ``en``: its first take-off and last landing."""
    g = slice(0, len(model.guards))
    vehicle = model.vehicles[v]
    arcs.ok[st, en] = True
    if vehicle.base is None:  # takes off at its first viewpoint, lands at its last
        inside = model.component == vehicle.component
        arcs.ok[st, g] = inside
        arcs.sec[st, g] = model.climb_t + model.capture + model.photo
        arcs.ok[g, en] = inside
        arcs.sec[g, en] = model.descent_t
        return
    base = model.bases[vehicle.base]
    inside = model.component == base.component
    arcs.ok[st, g] = inside
    arcs.sec[st, g] = base.takeoff_t + base.first_t + base.out_t + model.capture + model.photo
    arcs.met[st, g] = base.out_l
    arcs.ok[g, en] = inside
    if base.back_t is None:  # open: lands at its last viewpoint
        arcs.sec[g, en] = model.descent_t
    else:
        arcs.sec[g, en] = base.back_t + base.land_t
        arcs.met[g, en] = base.back_l
    if base.base_guard is not None:  # the base viewpoint alone
        arcs.sec[st, en] = base.takeoff_t + base.first_t + base.land_t


def sortie_limits(model: FleetModel) -> tuple[int | None, int | None]:
    """The endurance (ms) and ``max_length`` (mm) per sortie, rounded down."""
    e = None if model.endurance is None else int(np.floor(model.endurance * TIME_SCALE))
    m = None if model.max_length is None else int(np.floor(model.max_length * SCALE))
    return e, m


def decode_routes(model: FleetModel, net: Network, uavs: int,
                  vehicle_routes: list[list[int]]) -> list[list[list[int]]]:
    """Each UAV's sorties (candidate indices) from its vehicle's route (network nodes); empty
    sorties are dropped."""
    sorties: list[list[list[int]]] = [[] for _ in range(uavs)]
    for vehicle, route in zip(model.vehicles, vehicle_routes, strict=True):
        base = None if vehicle.base is None else model.bases[vehicle.base]
        current = [] if base is None or base.base_guard is None else [base.base_guard]
        flights = [current]
        for node in route:
            if node < net.n:
                current.append(model.guards[node])
            elif net.is_landing(node):
                current = []
                flights.append(current)
        sorties[vehicle.uav] = [s for s in flights if s]
    return sorties
