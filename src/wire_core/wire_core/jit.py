"""numba's ``njit`` and ``prange`` for the testbed's kernels, made cheap for a process to load and to end.

Every process that runs a kernel (each node, each command) imports this module first; it takes
three costs of numba off them, none of which a kernel needs:

- numba's numpy support checks that ``np.dot`` can call BLAS, which imports the whole of
  scipy.linalg (about 0.3 s). No kernel here calls BLAS (``np.dot``, ``@``, ``np.linalg``), so
  that check is answered "no BLAS" before numba asks it; a kernel that used one would fail at
  its compilation with NO_BLAS.
- numba imports ``coverage`` where it is installed (colcon installs it beside the testbed) to
  report the lines it compiles to a running coverage measurement: 0.08 s. A measurement that
  runs has imported ``coverage`` before this module, and numba then sees it as before.
- At exit, CPython's last collections walk the 100,000 objects of numba's compiler and the
  loaded kernels: 0.4 s of CPU a process. The objects are frozen (``gc.freeze``) when the exit
  handlers run instead; the process's memory is freed as it ends either way.
"""

import atexit
import gc
import sys

_COVERAGE_ABSENT = "coverage" not in sys.modules
if _COVERAGE_ABSENT:
    sys.modules["coverage"] = None   # `import coverage` raises ImportError while numba loads
try:
    import numba
    from numba import njit, prange
    import numba.np.linalg
finally:
    if _COVERAGE_ABSENT:
        del sys.modules["coverage"]

NO_BLAS = ("wire_core.jit: the kernels are compiled without BLAS (np.dot, @, np.linalg); "
           "write the product as a loop")


def _no_blas():
    raise ImportError(NO_BLAS)


numba.np.linalg.ensure_blas = _no_blas   # read once, by numba.np.arraymath's import
atexit.register(gc.freeze)

__all__ = ["njit", "numba", "prange"]
