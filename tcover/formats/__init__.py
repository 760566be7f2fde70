"""File formats: what comes in from disk and the plans that go back out as files.

Instance files and their sections (parsing, validating, writing; the ``fleet`` section in
:mod:`~tcover.formats.fleet`), solution files, terrain files' paths and their place on the Earth
(:mod:`~tcover.formats.geo`).  In the flow instance -> built problem -> solver -> solution ->
verify -> report -> CLI it sits at the start: the model is built from what it parses, and it
imports nothing of the model.  What a planner makes from a verified plan (missions, no-fly
polygons, maps) is :mod:`tcover.planner`'s.
"""
