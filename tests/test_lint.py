"""The code has no unused import, no undefined name and no shadowed definition (pyflakes)."""

import subprocess
import sys

from conftest import REPO


def test_pyflakes_finds_nothing():
    result = subprocess.run([sys.executable, "-m", "pyflakes", "src", "tests", "bench", "examples", "tools"],
                            cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and not result.stdout, result.stdout + result.stderr
