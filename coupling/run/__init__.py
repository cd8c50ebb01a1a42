"""Runs: the co-simulation loop (:mod:`.coupled`), the chemistry's sources (live or replayed), the
three run types (:mod:`.chemrun`, :mod:`.mechrun`, :mod:`.coupledrun`), the trackers that watch
them, checkpoints, and run folders written whole or not at all (:mod:`.output`).

Modules here import :mod:`llpmodel.coupling.llp`, :mod:`llpmodel.coupling.cases`,
:mod:`llpmodel.coupling.figures`, the solvers and the base modules; never a study.
"""
