"""tcover: plan hidden paths for a team of UAVs that together see every visible terrain point.

The model (DESIGN.md) flows one way: an :class:`~tcover.formats.instance.Instance` is built into a
:class:`~tcover.model.problem.Problem` (terrain, exposure surface, hidden flight graph, candidates,
visibility, coverable set), which solvers turn into viewpoint orders.
"""

from tcover.errors import InputError
from tcover.formats.instance import Instance, parse_instance, read_instance, write_instance
from tcover.model.problem import Problem, build_problem

__all__ = ["InputError", "Instance", "Problem", "build_problem", "parse_instance",
           "read_instance", "write_instance"]
__version__ = "0.1.0"
