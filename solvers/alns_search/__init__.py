"""The parts of the ``alns`` solver (:mod:`solvers.alns`), one module per concern.

* :mod:`~solvers.alns_search.model`: what the search reads of the problem — who sees what
  (compact lists per viewpoint and per target, partial views with their azimuths), the
  separators of the giant tour, and the distance rows it has asked the oracle for;
* :mod:`~solvers.alns_search.state`: the solution state with incremental coverage counts;
* :mod:`~solvers.alns_search.plan`: a plan under search — the giant tour of all paths and its
  coverage state kept in step (:mod:`~solvers.alns_search.routing`: the tour's layout);
* :mod:`~solvers.alns_search.kernels`: every numba kernel (coverage counts, tour costs,
  cheapest insertion, the local search — 2-opt, or-opt, exchange —, the phases of an
  iteration and the split of a route into sorties), in one module so that numba's cache
  never keeps a stale one;
* :mod:`~solvers.alns_search.missions`: the fleet's rules — sorties within the limits, the
  makespan — and how plans' keys compare;
* :mod:`~solvers.alns_search.operators`: the destroy and repair operators, and the
  set-exchange descent (1-for-1 swaps, 2-for-1 merges);
* :mod:`~solvers.alns_search.accept`: acceptance criteria and the adaptive operator weights;
* :mod:`~solvers.alns_search.search`: the loop that ties them together.
"""
