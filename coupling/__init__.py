"""Everything beyond the two solvers: the LLP, its case files, runs, studies, figures, the ``llp`` command.

The subpackages, bottom to top; each imports only from those below it (and from
``llpmodel.chem`` and ``llpmodel.mech``, which import nothing of this package):

- :mod:`~llpmodel.coupling.files`, :mod:`~llpmodel.coupling.limits`: whole-or-absent files and the
  largest run accepted; :mod:`~llpmodel.coupling.stats`: designs, emulators, Sobol' indices and
  history matching on the unit cube.  They import nothing of the package.
- :mod:`~llpmodel.coupling.llp`: the primordium itself: layout, meshes, polarity, activation,
  c4 readings, fields between meshes, units.
- :mod:`~llpmodel.coupling.cases`: case and sweep files, validated on load.
- :mod:`~llpmodel.coupling.figures`: every figure (and the reproduction report's page).
- :mod:`~llpmodel.coupling.run`: the co-simulation loop, the chemistry sources, the three run
  types, their trackers, checkpoints and run folders.
- :mod:`~llpmodel.coupling.studies`: many runs: the reproduction report, sweeps on Dask, the
  robustness map, the paper's conclusions and the calibration (``llp calibrate``).
- :mod:`~llpmodel.coupling.api`: the Python API; :mod:`~llpmodel.coupling.cli`: the ``llp`` command
  on top of it.

``tests/test_layers.py`` holds the package to this order.
"""

from pathlib import Path

#: the folder that holds ``chem/``, ``mech/``, ``coupling/`` and ``cases/``: the repository in a
#: checkout, ``site-packages/llpmodel`` in an installed wheel
ROOT = Path(__file__).resolve().parent.parent
#: where ``llp report`` and ``llp robustness`` write their pages by default: the checkout's docs/,
#: or, in an installed wheel (which carries none), ``docs`` in the working folder
DOCS = ROOT / "docs" if (ROOT / "docs").is_dir() else Path("docs")
