"""The model: an instance's terrain and everything built from it.

The terrain grid (read from a DEM, or seeded: :mod:`tcover.model.generate`), the outposts'
exposure surface, line of sight and viewsheds, the exactly hidden flight graph and its
distances, candidate viewpoints, visibility rows and coverage, gathered into a
:class:`~tcover.model.problem.Problem`; and the fleet rules and the missions that fly a plan.
It is the first stage of the flow model -> solvers -> solution -> verify -> report -> CLI:
built from a parsed instance (:mod:`tcover.formats.instance`, terrain files read through
:mod:`tcover.formats`), read by the solvers; it never imports the solvers, verify, the report
or the CLI.
"""
