"""Sparse symmetric positive definite solves on a fixed pattern.

The Newton loop of :mod:`llpmodel.mech.quasistatic` refactorises the pinned tangent
of one mesh many times, always with the same sparsity pattern.  MKL PARDISO
(through pypardiso) splits the work accordingly: the fill-reducing ordering
and symbolic factorisation once per pattern, a numeric Cholesky per tangent
(17 ms against SuperLU's 150 ms at 28.5k DOFs, back-solve 2.3 against
5.5 ms; docs/benchmarks.md).  Where MKL is not installable (it has no
arm64 build) SuperLU with a symmetric ordering is used instead; both give
the same Newton iterates to the solve's rounding.

``single``: the factor in single precision (float32), to be used where its
solve is a Newton correction that the next iteration checks (mech/quasistatic.py):
the factorisation takes 0.77 and a back-solve 0.62 of the double-precision time
at 28.5k DOFs, and the solve's relative residual is about 1e-2 instead of 3e-11
(docs/benchmarks.md).  Residuals are still formed in double precision, so the
converged answer is the same to Newton's tolerance.

``threads``: the threads PARDISO runs on.  The ordering and symbolic factorisation
are made for that count, which is what makes the threaded phases pay: at 28.5k DOFs
on two threads the single-precision factorisation takes 10.6 against 20.2 ms and a
back-solve 0.95 against 1.9 ms; with the ordering made on one thread, the numeric
phases on two took 150 ms (docs/benchmarks.md).  For a fixed count the result is the
same to the bit from run to run (measured: one solution in 20 solves in each of 3
processes, also with 4 processes sharing the 2 cores), but it differs from that of
another count in the last bits, and so in Newton's iterates: the count is part of a
case's configuration, never taken from the machine.  MKL's dynamic adjustment, which
may use fewer threads than asked, is switched off for that reason.
"""

from __future__ import annotations

import ctypes
import weakref

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from threadpoolctl import ThreadpoolController

try:
    import pypardiso
    from pypardiso.pardiso_wrapper import PyPardisoError
except ImportError:            # no MKL wheel on this platform
    pypardiso = None


def available_backends() -> tuple[str, ...]:
    return ("pardiso", "superlu") if pypardiso is not None else ("superlu",)


class SymmetricSolver:
    """Factorise and solve symmetric positive definite matrices of one CSR pattern.

    ``pattern`` fixes indptr/indices (sorted); :meth:`factorise` takes a
    matrix with exactly that pattern.  ``single``: factorise in float32 (the solve
    returns float64).  ``threads``: PARDISO's thread count (SuperLU runs on one).
    """

    def __init__(self, pattern: sp.csr_matrix, backend: str = "auto", single: bool = False,
                 threads: int = 1) -> None:
        if backend == "auto":
            backend = available_backends()[0]
        if backend not in available_backends():
            raise ValueError(f"linear solver backend {backend!r} is not available here "
                             f"(have: {', '.join(available_backends())})")
        self.backend = backend
        self.n = pattern.shape[0]
        self.threads = threads
        self._dtype = np.float32 if single else np.float64
        rows = np.repeat(np.arange(self.n), np.diff(pattern.indptr))
        #: entries of the full pattern that form its upper triangle (PARDISO reads only those)
        self._upper = np.flatnonzero(pattern.indices >= rows)
        self._solver = None
        self._lu: spla.SuperLU | None = None
        #: factorisations PARDISO refused as not positive definite (done by SuperLU)
        self.indefinite = 0
        if backend == "pardiso":
            # the upper triangle in PARDISO's 1-based CSR: index arrays once, values per factorisation
            self._ia = (np.searchsorted(self._upper, pattern.indptr) + 1).astype(np.int32)
            self._ja = (pattern.indices[self._upper] + 1).astype(np.int32)
            self._data = np.ones(self._upper.size, dtype=self._dtype)
            self._solver = pypardiso.PyPardisoSolver(mtype=2)       # real symmetric positive definite
            self._mkl = ThreadpoolController().select(internal_api="mkl")
            self._solver.libmkl.MKL_Set_Dynamic(0)
            self._solver.set_iparm(1, 1)      # our settings below, zeros elsewhere
            self._solver.set_iparm(2, 2)      # nested-dissection ordering (METIS)
            self._solver.set_iparm(8, 0)      # no iterative refinement: Newton corrects
            self._solver.set_iparm(24, 1)     # two-level factorisation (-15 %; 10 misses indefinite matrices)
            self._solver.set_iparm(25, 2)     # its forward/backward solve (-15 %)
            self._solver.set_iparm(28, int(single))   # the precision of a, b, x and the factor
            self._pardiso(11)                 # ordering and symbolic factorisation, once, for ``threads``
            # MKL keeps the factor until told: release it with the solver (several large
            # solvers left alive in one process made a later Newton loop fail to converge)
            weakref.finalize(self, self._solver.free_memory, True)

    def _pardiso(self, phase: int, b: np.ndarray | None = None) -> np.ndarray:
        # MKL's pardiso() called as pypardiso does, on the index arrays made once
        # (pypardiso's own call converts the pattern at every solve)
        s, i32, f64 = self._solver, ctypes.POINTER(ctypes.c_int32), ctypes.POINTER(ctypes.c_double)
        b = np.zeros(self.n, self._dtype) if b is None else np.ascontiguousarray(b, dtype=self._dtype)
        x = np.empty_like(b)
        error = ctypes.c_int32(0)
        one = ctypes.byref(ctypes.c_int32(1))
        with self._mkl.limit(limits=self.threads):
            s._mkl_pardiso(s.pt.ctypes.data_as(ctypes.POINTER(s._pt_type[0])), one, one,
                           ctypes.byref(ctypes.c_int32(s.mtype)), ctypes.byref(ctypes.c_int32(phase)),
                           ctypes.byref(ctypes.c_int32(self.n)), self._data.ctypes.data_as(f64),
                           self._ia.ctypes.data_as(i32), self._ja.ctypes.data_as(i32),
                           s.perm.ctypes.data_as(i32), one, s.iparm.ctypes.data_as(i32),
                           ctypes.byref(ctypes.c_int32(0)), b.ctypes.data_as(f64), x.ctypes.data_as(f64),
                           ctypes.byref(error))
        if error.value != 0:
            raise PyPardisoError(error.value)
        return x

    def factorise(self, K: sp.csr_matrix) -> None:
        self._lu = None
        if self.backend == "pardiso":
            self._data[:] = K.data[self._upper]
            try:
                self._pardiso(22)
                return
            except PyPardisoError:
                # not positive definite (a compressed sliver, say): LU takes this one
                self.indefinite += 1
        # symmetric ordering with diagonal pivots: 35 % faster, 37 % less fill than COLAMD
        self._lu = spla.splu(K.tocsc().astype(self._dtype), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                             options={"SymmetricMode": True})

    def solve(self, b: np.ndarray) -> np.ndarray:
        if self._lu is None:
            return self._pardiso(33, b).astype(float, copy=False)
        return self._lu.solve(np.asarray(b, dtype=self._dtype)).astype(float, copy=False)
