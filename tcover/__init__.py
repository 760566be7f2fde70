"""tcover: plan hidden paths for a team of UAVs that together see every visible terrain point.

The model (docs/design.md) flows one way: an :class:`~tcover.formats.instance.Instance` is built into a
:class:`~tcover.model.problem.Problem` (terrain, exposure surface, hidden flight graph, candidates,
visibility, coverable set), which solvers turn into viewpoint orders.

The names below are loaded on first use (PEP 562), so that importing a light part of the
package — the command's argument parser, the errors, the solver registry — does not load numba
and scipy with the model.
"""

from importlib import import_module

__version__ = "0.1.0"

#: Public names and the module each comes from.
_EXPORTS = {
    "InputError": "tcover.errors",
    "Instance": "tcover.formats.instance",
    "parse_instance": "tcover.formats.instance",
    "read_instance": "tcover.formats.instance",
    "write_instance": "tcover.formats.instance",
    "Problem": "tcover.model.problem",
    "build_problem": "tcover.model.problem",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'tcover' has no attribute {name!r}")
    return getattr(import_module(_EXPORTS[name]), name)
