"""Every figure the package draws (matplotlib, no screen needed), and the reproduction report's page.

One module per kind of run or study: :mod:`.chem`, :mod:`.mech`, :mod:`.run` (and its movie),
:mod:`.report`, :mod:`.sweep`, :mod:`.robustness`.  Figures take arrays, summaries and meshes as
arguments; they import :mod:`llpmodel.coupling.llp` and the solvers' constants, never a run or a
study, so that runs and studies can both draw.
"""
