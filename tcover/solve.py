"""Run a solver and turn its viewpoint orders into a :class:`~tcover.formats.solution.Solution`.

Solvers return candidate orders only; here they become flight polylines (the hidden shortest
paths between consecutive stops, from :mod:`tcover.model.distances`), lengths (recomputed from the
polylines) and coverage (what the visited viewpoints see of ``S_c``).  Orders that break the
model — an unknown candidate, a route across components, a wrong number of UAVs — are a bug
in the solver and raise :class:`SolverError`.

Limits and interrupts (:mod:`tcover.deadline`): :func:`solve` makes one deadline for the whole
solve — ``time_limit`` seconds from the call, no later than the caller's ``deadline`` (the CLI's
Ctrl-C token), sharing its interrupt flag — and makes it current while the solver runs, so the
distance rows, the heuristics, the exact solvers' starts and the libraries' searches all stop
by it.  The geometry of the returned plan comes after: its polylines follow distance rows the
solver already has, so it costs little.  A solve that was interrupted returns the best plan so
far with status ``time_limit`` and ``statistics.interrupted: true``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from tcover import deadline as deadlines
from tcover.deadline import Deadline, DeadlineExpired
from tcover.errors import InputError
from tcover.formats.instance import Instance
from tcover.formats.solution import CoverageFigures, Solution, UAVPlan, polyline_length
from tcover.kernels import compile_kernels, solve_kernels
from tcover.model.camera import joint_photos, time_of_photos
from tcover.model.coverage import coverable_by
from tcover.model.fleet import makespan
from tcover.model.missions import mission_plan, one_more_sortie_sees, unreached_figures
from tcover.model.problem import Problem, candidate_budget, check_uavs
from tcover.model.terrain import terrain_shape
from tcover.registry import check_solver_name, did_you_mean, get_solver
from tcover.solver import Solver, SolverResult, needed_capabilities, resolve_params


class SolverError(RuntimeError):
    """A solver returned something that is not a plan for the problem it was given."""


def check_support(solver: Solver, instance: Instance) -> None:
    """Refuse an instance that needs what the solver does not support or has not installed
    (from the instance alone, so the CLI can refuse before building anything)."""
    if not solver.available():
        raise InputError("solver", f"{solver.name} is not available here (its dependencies "
                         "are not installed)")
    for capability, what in needed_capabilities(instance):
        if not getattr(solver.capabilities, capability):
            raise InputError("solver", f"{solver.name} does not support {what}")


def named_solver(name: str) -> Solver:
    """The registered solver ``name``; an unknown name is refused suggesting the nearest one
    (:func:`tcover.registry.check_solver_name`)."""
    check_solver_name(name)
    return get_solver(name)


def check_param_names(solver: Solver, params: Mapping[str, Any] | Iterable[str]) -> None:
    """Refuse a parameter the solver does not declare, suggesting the nearest name."""
    declared = [p.name for p in solver.parameters]
    names = (list(params) if isinstance(params, Mapping)
             else [text.partition("=")[0].strip() for text in params])
    for name in names:
        if name and name not in declared:
            raise InputError(f"param {name}", f"{solver.name} has no such parameter"
                             f"{did_you_mean(name, declared)} (it has "
                             f"{', '.join(declared) or 'none'})")


def check_before_build(solver: Solver, instance: Instance,
                       params: Mapping[str, Any] | Iterable[str] = ()) -> tuple[dict, list[str]]:
    """Everything about a solve that the instance alone decides, before the model is built:
    the solver supports the instance and is installed, its parameters exist and their values
    fit.  Returns the resolved parameters and warnings (one line each, without the
    ``tcover: warning:`` prefix) about limits the build may break: a ``max_viewpoints``
    parameter below the most candidates the instance's lattice can have (whether the solve is
    refused depends on how many of them see ``S_c``, known only after the build).

    Raises
    ------
    InputError
        Naming ``--solver`` or ``--param NAME``.
    """
    check_support(solver, instance)
    check_param_names(solver, params)
    values = resolve_params(solver, params)
    warnings = []
    limit = values.get("max_viewpoints")
    if isinstance(limit, int):
        shape = terrain_shape(instance.terrain, instance.base_dir)  # the header only
        budget = candidate_budget(shape, instance)
        if budget > limit:
            spec = instance.candidates
            what = (f"candidates.max {spec.max}" if spec.max is not None and spec.max == budget
                    else f"the candidates lattice (stride {spec.stride} on the {shape[0]} × "
                    f"{shape[1]} grid) has {budget} nodes")
            warnings.append(
                f"{solver.name}: {what}, more than max_viewpoints={limit}: if more than {limit} "
                "candidates see S_c the solve is refused after the model build (set "
                f"candidates.max to {limit} or less, a coarser candidates.stride, or --param "
                "max_viewpoints=N)")
    return values, warnings


def _check_routes(problem: Problem, result: SolverResult, uavs: int, name: str) -> None:
    if len(result.routes) != uavs:
        raise SolverError(f"{name} returned {len(result.routes)} routes for {uavs} UAVs")
    if result.sorties is not None and not problem.missions:
        raise SolverError(f"{name} returned sorties for an instance without a fleet")
    most = problem.rules.sorties
    for r, sorties in enumerate(result.sorties or []):
        if len(sorties) > most:
            raise SolverError(f"{name}: UAV {r + 1} flies {len(sorties)} sorties, at most {most} "
                              "allowed")
    comp = problem.candidates.component
    for r, route in enumerate(result.routes):
        if any(not (0 <= int(k) < problem.candidates.count) for k in route):
            raise SolverError(f"{name}: route {r} names a candidate that does not exist")
        stops = set(comp[np.asarray(route, dtype=np.int64)].tolist())
        if problem.start_nodes is not None:
            stops.add(problem.graph.component_of(problem.start_nodes[r]))
        if len(stops) > 1:
            raise SolverError(f"{name}: route {r} crosses flight-graph components {sorted(stops)}")


def uav_plan(problem: Problem, route: Iterable[int], start_node: int | None) -> UAVPlan:
    """The flight of one UAV through its viewpoints (after its start node, if any)."""
    route = np.asarray(list(route), dtype=np.int64)
    nodes = problem.candidates.graph_node[route].tolist()
    if start_node is not None:
        nodes = [int(start_node)] + nodes
    pieces = [problem.graph.xyz[nodes[:1]]] if nodes else []
    for a, b in zip(nodes[:-1], nodes[1:], strict=True):
        pieces.append(problem.distances.polyline(a, b)[1:])
    flight = np.concatenate(pieces) if pieces else np.zeros((0, 3))
    return UAVPlan(viewpoints=problem.candidates.xyz[route], flight=flight,
                   length=polyline_length(flight))


def coverage_figures(problem: Problem, routes: Iterable[Iterable[int]], uavs: int) -> CoverageFigures:
    """How much of ``S_c`` (for ``uavs`` UAVs) the viewpoints of these routes see."""
    coverage = problem.coverage_for(uavs)
    visited = np.unique(np.concatenate([np.asarray(list(r), dtype=np.int64) for r in routes]
                                       or [np.zeros(0, dtype=np.int64)]))
    seen = coverable_by(problem.visibility, problem.candidates, visited) & coverage.coverable
    return CoverageFigures(seen=int(seen.sum()), coverable=coverage.n_coverable,
                           targets=problem.visibility.n_targets,
                           uncoverable=coverage.n_uncoverable)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _mission_plans(problem: Problem, result: SolverResult, name: str,
                   photos: list[list[np.ndarray]] | None) -> tuple[UAVPlan, ...]:
    """A fleet plan's sorties flown (:mod:`tcover.model.missions`; ``photos``: each UAV's
    photos per visit, or ``None`` without a camera), each checked against the limits (a sortie
    that breaks one is a bug in the solver)."""
    fleet, starts = problem.rules, problem.start_nodes
    sorties = result.sorties if result.sorties is not None else [[r] for r in result.routes]
    camera = problem.instance.sensor.camera
    plans = tuple(mission_plan(problem, uav, None if starts is None else int(starts[u]),
                               None if photos is None else
                               [time_of_photos(camera, (p,)) for p in photos[u]])
                  for u, uav in enumerate(sorties))
    for u, plan in enumerate(plans):
        for k, sortie in enumerate(plan.sorties):
            for limit, value, unit in ((fleet.flight_limit, sortie.flight_time_s, "s"),
                                       (fleet.max_length, sortie.length, "m")):
                if limit is not None and value > limit * (1 + 1e-9) + 1e-9:
                    raise SolverError(f"{name}: UAV {u + 1} sortie {k + 1} takes {value:.3f} "
                                      f"{unit}, beyond the fleet's {limit:g} {unit}")
    return plans


def _check_partial(problem: Problem, result: SolverResult, uavs: int, name: str) -> None:
    """A ``partial`` plan is one the fleet's limits cut short: no UAV with a sortie left could
    see more in one more sortie (:func:`tcover.model.missions.one_more_sortie_sees`); one that
    could is a bug in the solver."""
    if not problem.missions:
        raise SolverError(f"{name} returned status partial for an instance without a fleet")
    sorties = result.sorties if result.sorties is not None else [[r] for r in result.routes]
    more = one_more_sortie_sees(problem, sorties, uavs)
    if more:
        raise SolverError(f"{name} returned status partial, but one more sortie of a UAV with "
                          f"a sortie left would see {more} of the targets it leaves unseen")


def _plan_photos(problem: Problem, result: SolverResult,
                 uavs: int) -> list[list[np.ndarray]] | None:
    """With a camera, each UAV's photos per visit (docs/design.md §19.2): the plan's joint
    capture plan over ``S_c``, a candidate's photos at its first visit (UAVs in order), none at
    a later one; ``None`` without a camera."""
    camera = problem.instance.sensor.camera
    if camera is None:
        return None
    visits = result.routes if result.sorties is None else \
        [[c for s in uav for c in s] for uav in result.sorties]
    joint = joint_photos(problem.visibility, problem.candidates, camera, problem.captures,
                         [c for route in visits for c in route],
                         problem.coverage_for(uavs).coverable)
    out, taken = [], set()
    for route in visits:
        out.append([])
        for c in (int(c) for c in route):
            out[-1].append(joint[c] if c not in taken else np.zeros((0, 2)))
            taken.add(c)
    return out


def make_solution(problem: Problem, result: SolverResult, *, solver: str, params: Mapping,
                  seed: int, runtime_s: float) -> Solution:
    """The solution of a solver's result: geometry, lengths, coverage, bounds and gap (and for
    a fleet: sorties, flight times, the makespan and what is left unreached)."""
    uavs = len(result.routes)
    starts = problem.start_nodes
    photos = _plan_photos(problem, result, uavs)
    if not problem.missions:
        plans = tuple(uav_plan(problem, route, None if starts is None else starts[r])
                      for r, route in enumerate(result.routes))
    else:
        plans = _mission_plans(problem, result, solver, photos)
    if photos is not None:
        plans = tuple(dataclasses.replace(plan, photos=tuple(shots))
                      for plan, shots in zip(plans, photos, strict=True))
    total = math.inf if result.status == "infeasible" else sum(p.length for p in plans)
    gap = None
    if result.lower_bound is not None and math.isfinite(total):
        gap = 0.0 if total <= 0 else max(0.0, (total - result.lower_bound) / total)
    coverage = problem.coverage_for(uavs)
    statistics = dict(result.statistics)
    statistics.setdefault("viewpoints", sum(len(r) for r in result.routes))
    statistics["active_components"] = list(coverage.active_components)
    statistics["uncoverable_inactive_components"] = coverage.n_lost_to_inactive
    figures = coverage_figures(problem, result.routes, uavs)
    if result.status == "partial":
        _check_partial(problem, result, uavs, solver)
    if problem.missions:
        figures = dataclasses.replace(figures,
                                      unreached=unreached_figures(problem, result.routes, uavs))
    return Solution(
        instance_name=problem.instance.name, instance_sha256=problem.instance.sha256,
        solver=solver, params=_jsonable(dict(params)), seed=int(seed), status=result.status,
        uavs=plans, total_length=total, coverage=figures, runtime_s=float(runtime_s),
        lower_bound=result.lower_bound, gap=gap, statistics=_jsonable(statistics),
        makespan_s=makespan([p.flight_time_s for p in plans]) if problem.missions else None)


def solve(problem: Problem, solver: str | Solver, *, uavs: int | None = None,
          params: Mapping[str, Any] | Iterable[str] = (), seed: int = 0,
          time_limit: float | None = None, deadline: Deadline | None = None,
          progress: Callable[[str], Any] | None = None) -> Solution:
    """Plan with the named (or given) solver and return the checked solution.

    Parameters
    ----------
    problem
        The built problem.
    solver
        A registered solver's name, or a solver object.
    uavs
        Number of UAVs (default: the problem's).
    params
        Solver parameters, as a mapping or ``name=value`` strings; defaults fill the rest.
    seed
        Seed passed to the solver; the same seed gives the same solution.
    time_limit
        Seconds the whole solve may use (``None``: no limit): the solver stops by then and
        returns its best plan so far (status ``time_limit``).  The clock starts once the
        kernels the solve calls are compiled (:func:`tcover.kernels.compile_kernels`: the
        solver's declared ones and the model's), which a first run after install does; their
        seconds are ``statistics.compile_seconds``, outside the limit and ``runtime_s``.
    deadline
        An outer deadline (:class:`~tcover.deadline.Deadline`): the solve stops by it too, and
        when it is interrupted (:meth:`~tcover.deadline.Deadline.interrupt`, from a Ctrl-C
        handler or another thread) the solver stops promptly; the solution is then marked
        ``statistics.interrupted: true`` with status ``time_limit``.
    progress
        Called with a short text (``"cpsat: search"``) as the solver enters each long stage,
        and before the clock when kernels must be compiled (``"compiling alns kernels (first
        run after install; cached afterwards)"``).

    Raises
    ------
    InputError
        For an unknown solver or parameter, a value out of range, or a problem the solver does
        not support.
    """
    solver = named_solver(solver) if isinstance(solver, str) else solver
    uavs = problem.uavs if uavs is None else uavs
    check_uavs(uavs, None if problem.start_nodes is None else len(problem.start_nodes))
    if time_limit is not None and not (time_limit >= 0):
        raise InputError("time_limit", f"must be a non-negative number of seconds, got {time_limit}")
    check_support(solver, problem.instance)
    check_param_names(solver, params)
    values = resolve_params(solver, params)
    # The kernels the solve calls are compiled (or loaded from numba's cache) before its
    # clock starts: a first run after install keeps the time limit as a warm one does.
    compile_seconds = compile_kernels(solve_kernels(solver), problem, progress,
                                      None if deadline is None else (lambda: deadline.interrupted))
    start = time.perf_counter()
    clock = Deadline(time_limit, parent=deadline, progress=progress)
    with deadlines.active(clock):
        try:
            result = solver.solve(problem, uavs, values, seed, clock.seconds())
        except DeadlineExpired:  # a solver that let it through: it has no plan to give
            result = SolverResult([[] for _ in range(uavs)], "time_limit",
                                  statistics={"stopped": "the deadline, inside the solver"})
    runtime = time.perf_counter() - start
    result.statistics = dict(result.statistics, compile_seconds=compile_seconds)
    _check_routes(problem, result, uavs, solver.name)
    if clock.interrupted:
        result.statistics = dict(result.statistics, interrupted=True)
        if result.status != "infeasible":
            result.status = "time_limit"
    return make_solution(problem, result, solver=solver.name, params=values, seed=seed,
                         runtime_s=runtime)
