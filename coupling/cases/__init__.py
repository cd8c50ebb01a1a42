"""Case files and sweep files: TOML read through one ``Reader``, validated and converted on load.

A chemistry case (:mod:`.case`), a mechanics case (:mod:`.mechcase`), a coupled case made of the
two (:mod:`.runcase`), and a sweep over any of them (:mod:`.sweepspec`).  Every bad value is
refused in one line naming the file, the key and the value.  Modules here import
:mod:`llpmodel.coupling.llp`, the solvers' parameter types and the base modules; never a run.
"""
