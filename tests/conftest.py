"""Shared test fixtures: a DDS domain of each test's own, and a check that no node is left running."""

import itertools
import os
from pathlib import Path
import signal
import subprocess

import pytest

from wire_bringup import domains

REPO = Path(__file__).resolve().parents[1]
# A shell without job control starts background jobs with SIGINT ignored, and children inherit
# that: the tests that stop processes with SIGINT need it handled, so install the handler (a
# handler, unlike SIG_IGN, is reset to the default in every child).
signal.signal(signal.SIGINT, signal.default_int_handler)
NODE_PATTERN = "wire_plant_node|dsp_bridge_node|wire_controller_node|wire_recorder|rerun"
# Successive tests take successive domains (a killed node's endpoints linger in its domain for a
# while), each claimed so that no other session or run on the machine shares it (domains.py).
_start = os.getpid() % len(domains.DOMAINS)
_next_domain = itertools.cycle([*domains.DOMAINS[_start:], *domains.DOMAINS[:_start]])
_session_claims = []   # claims held for the whole session (module-scoped fixtures)


def running_nodes() -> list[str]:
    """Command lines of node processes of this workspace still alive."""
    found = subprocess.run(["pgrep", "-af", NODE_PATTERN], capture_output=True, text=True).stdout
    return [line for line in found.splitlines() if str(REPO) in line]


def claim_domain() -> domains.DomainClaim:
    return domains.claim("test", next(_next_domain))


def ros_environment(claim: domains.DomainClaim | None = None) -> dict:
    """Environment for the processes of one test: a ROS_DOMAIN_ID of its own (by default claimed
    for the rest of the session), discovery on localhost."""
    if claim is None:
        _session_claims.append(claim_domain())
        claim = _session_claims[-1]
    return dict(os.environ, ROS_DOMAIN_ID=str(claim.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                WIRE_SIM_CONFIG=str(REPO / "config"))


@pytest.fixture
def ros_env():
    """ros_environment() for one test, on a domain claimed for the test; afterwards, no node
    process may be left running."""
    with claim_domain() as claim:
        yield ros_environment(claim)
        leftovers = running_nodes()
        for line in leftovers:
            subprocess.run(["kill", "-9", line.split()[0]], check=False)
    assert not leftovers, f"node processes left running: {leftovers}"
