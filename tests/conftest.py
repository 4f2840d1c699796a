"""Shared test fixtures: a DDS domain of each test's own, and a check that no node is left running."""

import itertools
import os
from pathlib import Path
import signal
import subprocess

import pytest

REPO = Path(__file__).resolve().parents[1]
# A shell without job control starts background jobs with SIGINT ignored, and children inherit
# that: the tests that stop processes with SIGINT need it handled, so install the handler (a
# handler, unlike SIG_IGN, is reset to the default in every child).
signal.signal(signal.SIGINT, signal.default_int_handler)
NODE_PATTERN = "wire_plant_node|dsp_bridge_node|wire_controller_node|wire_recorder|rerun"
_domains = itertools.count(10 + (os.getpid() % 8) * 10)


def running_nodes() -> list[str]:
    """Command lines of node processes of this workspace still alive."""
    found = subprocess.run(["pgrep", "-af", NODE_PATTERN], capture_output=True, text=True).stdout
    return [line for line in found.splitlines() if str(REPO) in line]


def ros_environment() -> dict:
    """Environment for the processes of one test: a ROS_DOMAIN_ID of its own, discovery on localhost."""
    return dict(os.environ, ROS_DOMAIN_ID=str(next(_domains) % 101), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                WIRE_SIM_CONFIG=str(REPO / "config"))


@pytest.fixture
def ros_env():
    """ros_environment() for one test; afterwards, no node process may be left running."""
    yield ros_environment()
    leftovers = running_nodes()
    for line in leftovers:
        subprocess.run(["kill", "-9", line.split()[0]], check=False)
    assert not leftovers, f"node processes left running: {leftovers}"
