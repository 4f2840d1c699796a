"""numba's ``njit`` and ``prange`` for the testbed's kernels, without numba's check for BLAS.

The first time a process compiles or loads a kernel, numba imports its numpy support, whose
check that ``np.dot`` can call BLAS imports the whole of scipy.linalg: about 0.3 s of every
process that runs a kernel (each node, each command). No kernel here calls BLAS (``np.dot``,
``@``, ``np.linalg``), so that check is answered "no BLAS" before numba asks it; a kernel that
used one would fail at its compilation with NO_BLAS.
"""

import numba
from numba import njit, prange
import numba.np.linalg

NO_BLAS = ("wire_core.jit: the kernels are compiled without BLAS (np.dot, @, np.linalg); "
           "write the product as a loop")


def _no_blas():
    raise ImportError(NO_BLAS)


numba.np.linalg.ensure_blas = _no_blas   # read once, by numba.np.arraymath's import

__all__ = ["njit", "prange"]
