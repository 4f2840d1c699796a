"""Every shell block of README.md and docs/*.md runs as written (issue 29), each in a sandbox as a
new user's working directory: a copy of config/ (WIRE_SIM_CONFIG names it, so the commands' default
outputs land there) and of docs/, the repository's examples/, bench/ and src/ beside them, a ROS
domain of its own. A block that cannot run here says why in its info string (``bash not-run:
WHY``); a block that looks like shell but is not marked as one is refused, so none slips by.
References: each command's exit status; for the tuning, the committed file it claims to rewrite
byte for byte.
"""

import shutil
import subprocess

import pytest

from conftest import REPO, claim_domain, ros_environment
from docs_blocks import PAGES, blocks, shell_blocks

RUN = [block for page in PAGES for block in shell_blocks(page) if not block.not_run]
SHELL_WORDS = ("wire-sim ", "python ", "make ", "pip ", "colcon ", "ros2 ", "source ", "cp ")


def test_every_block_is_marked_for_what_it_is():
    """A fenced block whose first line is a command has a shell info string (so it runs, or says why not)."""
    for page in PAGES:
        for block in blocks(page):
            first = next((line.strip() for line in block.text.splitlines() if line.strip()), "")
            assert block.language or not first.startswith(SHELL_WORDS), f"{block}: a shell block without ```bash"
    assert RUN, "no runnable block found"


@pytest.fixture
def sandbox(tmp_path):
    (tmp_path / "work").mkdir()
    work = tmp_path / "work"
    shutil.copytree(REPO / "config", work / "config")
    shutil.copytree(REPO / "docs", work / "docs")
    for name in ("examples", "bench", "src"):
        (work / name).symlink_to(REPO / name)
    claim = claim_domain()
    yield work, dict(ros_environment(claim), WIRE_SIM_CONFIG=str(work / "config"))
    claim.release()


@pytest.mark.parametrize("block", RUN, ids=str)
def test_the_block_runs_as_written(block, sandbox):
    work, env = sandbox
    result = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", block.text], cwd=work, env=env,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"{block}:\n{block.text}\n{result.stdout[-2000:]}{result.stderr[-3000:]}"
    if "wire-sim tune observer --overwrite" in block.text:   # "byte-identical on a rerun"
        for law in ("observer", "smc"):
            assert (work / f"config/controllers/{law}.yaml").read_bytes() == \
                (REPO / f"config/controllers/{law}.yaml").read_bytes(), law
