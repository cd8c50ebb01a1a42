"""Everything beyond the two solvers: the LLP, its case files, runs, studies, figures, the ``llp`` command.

The subpackages, bottom to top; each imports only from those below it (and from
``llpmodel.chem`` and ``llpmodel.mech``, which import nothing of this package):

- :mod:`~llpmodel.coupling.files`, :mod:`~llpmodel.coupling.limits`: whole-or-absent files and the
  largest run accepted; :mod:`~llpmodel.coupling.stats`: designs, emulators, Sobol' indices and
  history matching on the unit cube; :mod:`~llpmodel.coupling.stops`: how the command takes a stop,
  and the mark of its dask workers.  They import nothing of the package.
- :mod:`~llpmodel.coupling.llp`: the primordium itself: layout, meshes, polarity, activation,
  c4 readings, fields between meshes, units.
- :mod:`~llpmodel.coupling.cases`: case and sweep files, validated on load.
- :mod:`~llpmodel.coupling.figures`: every figure (and the reproduction report's page).
- :mod:`~llpmodel.coupling.run`: the co-simulation loop, the chemistry sources, the three run
  types, their trackers, checkpoints and run folders.
- :mod:`~llpmodel.coupling.studies`: many runs: the reproduction report, sweeps on Dask, the
  robustness map, the paper's conclusions and the calibration (``llp calibrate``).
- :mod:`~llpmodel.coupling.api`: the Python API; :mod:`~llpmodel.coupling.cli`: the ``llp`` command
  on top of it; :mod:`~llpmodel.coupling.launch`: its entry point, which catches a stop while the
  rest loads.

``tests/test_layers.py`` holds the package to this order.
"""

import os
import signal
import threading
from pathlib import Path

from llpmodel.coupling.stops import WORKER_MARK

# A worker process of llp's own dask cluster (marked so in its environment by
# llpmodel.coupling.studies.sweep.local_cluster) ignores SIGINT from here on, its first import of
# llpmodel, before it loads its libraries: the command stops its workers itself, and a Ctrl-C at the
# terminal, which reaches the whole process group, ended a worker still loading in a traceback on the
# command's stderr.  Its mesher children inherit the mark, and ignore it too, as their worker does.
if os.environ.get(WORKER_MARK) == "1" and threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGINT, signal.SIG_IGN)

#: the folder that holds ``chem/``, ``mech/``, ``coupling/`` and ``cases/``: the repository in a
#: checkout, ``site-packages/llpmodel`` in an installed wheel
ROOT = Path(__file__).resolve().parent.parent
#: where ``llp report`` and ``llp robustness`` write their pages by default: the checkout's docs/,
#: or, in an installed wheel (which carries none), ``docs`` in the working folder
DOCS = ROOT / "docs" if (ROOT / "docs").is_dir() else Path("docs")
