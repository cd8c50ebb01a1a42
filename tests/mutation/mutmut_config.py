"""mutmut 2 hook: each mutated module runs only the fast tests that exercise it,
with a fresh numba cache, so a mutant inside a compiled (@njit) function is
compiled anew and really runs (a cached machine-code copy of the original
would otherwise survive every mutant).  Copied into the work tree by run.py.
"""

import shutil
import sys
import tempfile
from pathlib import Path

#: module -> the fast tests that pin it (first the quickest, since pytest stops at the first failure)
TESTS = {
    "chem/model.py": ["test_chem_rhs.py", "test_chem_solver.py"],
    "chem/solver.py": ["test_chem_rhs.py", "test_chem_properties.py", "test_chem_solver.py"],
    "chem/stepping.py": ["test_chem_stepping.py"],
    "chem/fvmesh.py": ["test_chem_rhs.py", "test_chem_properties.py"],
    "mech/material.py": ["test_mech_closed_form.py", "test_mech_material.py", "test_mech_properties.py",
                         "test_mech_body.py"],
    "mech/body.py": ["test_mech_closed_form.py", "test_mech_properties.py", "test_mech_body.py"],
    "mech/fem.py": ["test_mech_fem.py", "test_mech_adhesion.py", "test_mech_quasistatic.py"],
    "coupling/activation.py": ["test_activation.py"],
    "coupling/polarity.py": ["test_polarity.py"],
    "coupling/geometry.py": ["test_geometry.py", "test_mech_adhesion.py", "test_mesh.py"],
}

_CACHE = Path(tempfile.gettempdir()) / "llp-mutation-numba"


def command(tests: list[str]) -> str:
    shutil.rmtree(_CACHE, ignore_errors=True)
    cache = tempfile.mkdtemp(prefix="cache-", dir=_CACHE.mkdir(parents=True, exist_ok=True) or _CACHE)
    paths = " ".join(f"tests/{t}" for t in tests)
    return (f"env NUMBA_CACHE_DIR={cache} {sys.executable} -m pytest -x -q -p no:cacheprovider "
            f"-m 'not slow' {paths}")


def pre_mutation(context) -> None:
    context.config.test_command = command(TESTS[Path(context.filename).as_posix()])
