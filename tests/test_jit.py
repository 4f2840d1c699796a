"""wire_core.jit: the kernels load without numba's BLAS check importing scipy.linalg, and a kernel
that calls BLAS is refused at its compilation with the module's one line."""

import subprocess
import sys

import numpy as np
import pytest

from wire_core.jit import NO_BLAS, njit


def test_loading_every_kernel_imports_no_scipy_linalg():
    """A fresh process that loads every kernel of the graph (what each node does at start-up)."""
    probe = ("import sys; from wire_core.kernels import load_kernels; load_kernels(); "
             "print(sorted(name for name in sys.modules if name.startswith('scipy.linalg')))")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_a_kernel_that_calls_blas_is_refused_in_one_line():
    @njit
    def product(vector):
        return np.dot(vector, vector)
    with pytest.raises(ImportError) as refused:
        product(np.ones(3))
    assert str(refused.value) == NO_BLAS
