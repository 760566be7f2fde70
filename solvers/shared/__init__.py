"""What several solvers share, kept out of the plug-ins: covering data and its reductions
(:mod:`~solvers.shared.cover`), HiGHS access (:mod:`~solvers.shared.highs`), the greedy and
exact guard sets (:mod:`~solvers.shared.guards`), and filling the sorties a UAV has left
(:mod:`~solvers.shared.sortie_fill`).  No plug-in here: the entry points name the solvers'
own modules."""
