"""Domain claims: a domain another process holds is skipped, found by `wire-sim switch`, and
freed by the kernel when its holder dies (kill -9 included)."""

import os
import signal
import subprocess
import sys

import pytest

from wire_bringup import domains
from wire_core.validation import ConfigError

HOLDER = "import sys; from wire_bringup.domains import claim; c = claim(sys.argv[1]); print(c.domain_id, flush=True); sys.stdin.read()"


@pytest.fixture
def locks(tmp_path, monkeypatch):
    """A lock directory of this test's own, and no ROS_DOMAIN_ID in the environment."""
    monkeypatch.setenv("WIRE_SIM_DOMAIN_LOCKS", str(tmp_path / "locks"))
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    holders = []

    def hold(purpose):
        process = subprocess.Popen([sys.executable, "-c", HOLDER, purpose], stdin=subprocess.PIPE,
                                   stdout=subprocess.PIPE, text=True)
        holders.append(process)
        return process, int(process.stdout.readline())
    yield hold
    for process in holders:
        process.kill()
        process.wait()


def test_a_held_domain_is_skipped_and_freed_when_its_holder_is_killed(locks):
    holder, held = locks("run")
    assert domains.claimed("run") == [held] and domains.claimed("test") == []
    with domains.claim("test", first=held) as mine:
        assert mine.domain_id != held and mine.domain_id in domains.DOMAINS
        assert domains.claimed("run") == [held]        # my own claim is not another's
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    assert domains.claimed("run") == []
    with domains.claim("test", first=held) as mine:
        assert mine.domain_id == held


def test_the_running_graph_is_found_when_it_is_the_only_one(locks):
    with pytest.raises(ConfigError, match="--domain-id: needed, as none is going on this machine"):
        domains.running_graph_domain()
    _, first = locks("run")
    locks("test")                                     # a test's domain is not a run's
    assert domains.running_graph_domain() == first
    _, second = locks("run")
    with pytest.raises(ConfigError, match=rf"2 are going on this machine \(domains {min(first, second)}, "
                                          rf"{max(first, second)}\)"):
        domains.running_graph_domain()
    assert domains.running_graph_domain(7) == 7


def test_explicit_domains_win_and_are_checked(locks, monkeypatch):
    assert domains.own_domain_id(42) == 42
    monkeypatch.setenv("ROS_DOMAIN_ID", "17")
    assert domains.own_domain_id() == 17 and domains.running_graph_domain() == 17
    with pytest.raises(ConfigError, match=r"--domain-id: must be in 0\.\.232 \(got 300\)"):
        domains.own_domain_id(300)


def test_switch_without_a_running_graph_says_so_in_one_line(locks):
    result = subprocess.run(["wire-sim", "switch", "hinf"], env=dict(os.environ), capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert result.stderr == "wire-sim: --domain-id: needed, as none is going on this machine\n"
