"""File formats, inputs and exports: what comes in from disk and what goes out.

Instance and solution files (parsing, validating, writing), terrain files and their place on
the Earth, ``tcover make-instance``, and the mission files, no-fly polygons, simplified routes
and plots made from a plan.  In the flow model -> solvers -> solution -> verify -> report ->
CLI it sits at both ends of the model: it parses what the model is built from, and holds and
writes what the solvers produced and the verifier checked.
"""
