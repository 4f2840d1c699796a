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


def _exit_probe(before: str) -> subprocess.CompletedProcess:
    """A fresh process that runs `before`, imports wire_core.jit, and reports at its very exit."""
    probe = (f"import atexit, gc, sys\n{before}\n"
             "atexit.register(lambda: print('frozen', gc.get_freeze_count() > 0))   # runs last\n"
             "import wire_core.jit\n"
             "from numba.misc import coverage_support\n"
             "print('numba sees coverage', coverage_support.coverage_available)\n"
             "print('coverage imported', 'coverage' in sys.modules)\n")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return result


def test_numba_loads_without_coverage_and_the_process_ends_without_its_last_collections():
    lines = _exit_probe("").stdout.splitlines()
    assert lines == ["numba sees coverage False", "coverage imported False", "frozen True"]


def test_a_running_coverage_measurement_is_still_seen_by_numba():
    """coverage imported before the kernels (as `coverage run` and pytest-cov do) stays numba's."""
    lines = _exit_probe("import coverage").stdout.splitlines()
    assert lines == ["numba sees coverage True", "coverage imported True", "frozen True"]


def test_coverage_imports_after_the_kernels_have_loaded():
    result = subprocess.run([sys.executable, "-c", "import wire_core.jit, coverage; print(coverage.__name__)"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and result.stdout.strip() == "coverage", result.stderr


def test_each_node_in_its_own_process_loads_its_own_kernels_before_it_starts(ros_env, tmp_path):
    """--processes with two switches (pd, then hinf and observer): every kernel a node's process
    loads from numba's cache (NUMBA_DEBUG_CACHE's lines in its log) is loaded before its "peers
    matched" line, and each loads only the kernels of its role (its module's own, not the
    others')."""
    logs = tmp_path / "logs"
    result = subprocess.run(["wire-sim", "run", "--processes", "--duration", "0.3", "--switch", "0.1:hinf,0.2:observer",
                             "--log-dir", str(logs)], env=dict(ros_env, NUMBA_DEBUG_CACHE="1"), capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    kernels = {}
    for role in ("plant", "bridge", "controller"):
        lines = (logs / f"{role}.log").read_text().splitlines()
        started = next(number for number, line in enumerate(lines) if "peers matched" in line)
        loads = [line for line in lines if "[cache] data loaded" in line]
        assert loads and all("[cache]" not in line for line in lines[started:]), role
        kernels[role] = {line.split("__pycache__/")[1].split("-")[0] for line in loads}
    assert all(name.startswith(("node_ticks.plant_", "plant.")) for name in kernels["plant"]), kernels["plant"]
    assert all(name.startswith(("node_ticks.bridge_", "dsp.")) for name in kernels["bridge"]), kernels["bridge"]
    assert all(name.startswith(("node_ticks.controller_", "base.law_", "reference.")) for name in kernels["controller"]), \
        kernels["controller"]
