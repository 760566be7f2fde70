"""OR-Tools routing's search, as both of ``decoupled-a``'s paths run it.

Cheapest arc first (or a given first solution), then guided local search, ended by a solution
count — which makes the run deterministic — or by seconds, whichever comes first; stoppable from
its solution callback by a deadline and by SIGINT/SIGTERM.
"""

from __future__ import annotations

import signal
import threading
import time

#: Integer scale of routing lengths: millimetres.
SCALE = 1000


def search_parameters(solutions: int, seconds: float):
    """Routing's search: cheapest arc first, then guided local search, ended by ``solutions``
    solutions or ``seconds`` (at least a millisecond), whichever comes first."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2  # lazy: optional

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    params.solution_limit = int(solutions)
    params.time_limit.FromMilliseconds(max(1, int(seconds * 1000)))
    return params


def run_search(routing, params, stop_when=None, initial=None):
    """``routing.SolveWithParameters(params)``, stoppable: ``stop_when`` (polled at every
    solution) and SIGINT/SIGTERM cancel the search from its solution callback
    (``CancelSearch``), the signals raised again once it has returned.

    Parameters
    ----------
    routing
        The ``RoutingModel``.
    params
        Its search parameters (:func:`search_parameters`).
    stop_when
        A function polled at every solution; the search stops when it returns true.
    initial
        An assignment to start from instead of the first solution strategy.

    Returns
    -------
    solution, elapsed, cancelled
        The assignment (``None`` without one), the seconds the search took, and whether it
        was cancelled.
    """
    cancelled, hits = [], []

    def at_solution():
        if not cancelled and (hits or (stop_when is not None and stop_when())):
            cancelled.append(True)
            routing.CancelSearch()

    routing.AddAtSolutionCallback(at_solution)
    start = time.perf_counter()
    # Routing keeps the GIL: Python runs only in its callbacks, where an exception from a
    # signal handler (KeyboardInterrupt, the CLI's SIGTERM exception) would be lost.  So while
    # it runs, SIGINT and SIGTERM handled in Python only make a note, the callback cancels the
    # search, and the signals are raised again afterwards for the handlers they were meant for.
    saved = {}
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(signum)
            if callable(handler):  # not SIG_DFL or SIG_IGN (a bench worker ignores SIGINT)
                saved[signum] = signal.signal(signum, lambda num, frame: hits.append(num))
    try:
        solution = routing.SolveWithParameters(params) if initial is None else \
            routing.SolveFromAssignmentWithParameters(initial, params)
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)
    for signum in dict.fromkeys(hits):
        signal.raise_signal(signum)
    return solution, time.perf_counter() - start, bool(cancelled)


def stopped_by(cancelled: bool, elapsed: float, seconds: float) -> str:
    """What ended a search (``statistics.routing_stopped_by``): ``deadline`` (cancelled),
    ``time`` (it used its ``seconds``, to 2 %) or ``solutions``."""
    return "deadline" if cancelled else "time" if elapsed >= seconds * 0.98 else "solutions"
