"""HiGHS for the exact models: the one place that imports highspy, and a quiet ``Highs``.

Not a plug-in: ``milp`` and the guard models of :mod:`solvers.shared.guards` build their HiGHS models
through :func:`highspy_module` and :func:`quiet_highs`.
"""

from __future__ import annotations

import os
import sys


def highspy_module():
    """The ``highspy`` module, imported when a HiGHS model is first built."""
    import highspy  # lazy: optional, MILPSolver.available checks importable("highspy")

    return highspy


def quiet_highs():
    """A ``highspy.Highs`` with its output off.  HiGHS 1.16 prints a banner from its constructor,
    before any option can be set, so standard output is silenced at the descriptor while it is
    built (it would otherwise land in ``tcover ... --json`` output)."""
    highspy = highspy_module()
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), 1)
            h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    h.setOptionValue("output_flag", False)
    return h
