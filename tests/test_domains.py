"""Domain claims: a domain another process holds is skipped, found by `wire-sim switch`, kept
while any node process of its run lives, and freed by the kernel when the last one dies
(kill -9 included)."""

import os
import signal
import subprocess
import sys
import time

import pytest

from wire_bringup import domains
from wire_core.validation import ConfigError

# claims a domain for a purpose and holds it until stdin closes
HOLDER = ("import sys; from wire_bringup.domains import claim; c = claim(sys.argv[1]); "
          "print(c.domain_id, flush=True); sys.stdin.read()")
# a wire-sim run in miniature: takes its domain (the one given, or a free one) and starts a
# "node" process that inherits the lock, as GraphRun.start does
RUN = ("import subprocess, sys; from wire_bringup.domains import held_descriptors, own_domain_id; "
       "d = own_domain_id(int(sys.argv[1]) if len(sys.argv) > 1 else None); "
       "node = subprocess.Popen(['sleep', '600'], pass_fds=held_descriptors(d)); "
       "print(d, node.pid, flush=True); sys.stdin.read()")


@pytest.fixture
def start(tmp_path, monkeypatch):
    """start(script, *args) -> (process, the integers it printed); a lock directory of this
    test's own, no ROS_DOMAIN_ID in the environment; every process is killed at the end."""
    monkeypatch.setenv("WIRE_SIM_DOMAIN_LOCKS", str(tmp_path / "locks"))
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    started = []

    def run(script, *args):
        process = subprocess.Popen([sys.executable, "-c", script, *args], stdin=subprocess.PIPE,
                                   stdout=subprocess.PIPE, text=True)
        started.append(process)
        run.processes.append(process)
        words = [int(word) for word in process.stdout.readline().split()]
        if len(words) > 1:
            started.append(words[1])          # the node's pid
        return process, words
    run.processes = []
    yield run
    for entry in started:
        if isinstance(entry, int):
            try:
                os.kill(entry, signal.SIGKILL)
            except ProcessLookupError:
                pass
        else:
            entry.kill()
            entry.wait()


def test_a_held_domain_is_skipped_and_freed_when_its_holder_is_killed(start):
    holder, (held,) = start(HOLDER, "run")
    assert domains.claimed("run") == [held] and domains.claimed("test") == []
    with domains.claim("test", first=held) as mine:
        assert mine.domain_id != held and mine.domain_id in domains.DOMAINS
        assert domains.claimed("test") == []          # this process's own claim is not another's
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    assert domains.claimed("run") == []
    with domains.claim("test", first=held) as mine:
        assert mine.domain_id == held


def test_the_domain_stays_claimed_while_a_node_of_the_run_lives(start):
    run, (domain, node) = start(RUN)
    os.kill(run.pid, signal.SIGKILL)                 # wire-sim killed: its node lives on
    run.wait()
    assert domains.claimed("run") == [domain]
    with domains.claim("test", first=domain) as mine:
        assert mine.domain_id != domain
    os.kill(node, signal.SIGKILL)                    # the last holder gone: the kernel frees it
    deadline = time.monotonic() + 10
    while domains.claimed("run") and time.monotonic() < deadline:
        time.sleep(0.05)
    assert domains.claimed("run") == []


def test_a_graph_lock_is_told_from_a_claim(start):
    """graph_held (how long a parameter call looks for a node): true while a run holds the domain's
    graph lock, false for a domain only claimed (a test session) and once the run is gone."""
    holder, (claimed,) = start(HOLDER, "test")
    run, (domain, node) = start(RUN)
    assert domains.graph_held(domain) and not domains.graph_held(claimed)
    assert domains.holder(claimed) is not None
    for process in (run.pid, node):
        os.kill(process, signal.SIGKILL)
    run.wait()
    deadline = time.monotonic() + 10
    while domains.graph_held(domain) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not domains.graph_held(domain)


def test_an_explicit_domain_is_claimed_when_free_and_refused_while_a_graph_is_on_it(start):
    """A domain given explicitly is claimed; a second graph on it is refused in one line naming the
    first, however the domain was reserved (here by a test session), until the first one's last
    process is gone."""
    _, (domain, node) = start(RUN, "42")
    assert domain == 42 and domains.claimed("run") == [42]
    with domains.claim("test", first=42) as mine:   # a test session would not take it
        assert mine.domain_id != 42
    second = subprocess.run([sys.executable, "-c", RUN, "42"], input="", capture_output=True, text=True, timeout=60)
    assert second.returncode == 1 and second.stderr.strip().splitlines()[-1].endswith(
        "ConfigError: --domain-id: ROS_DOMAIN_ID 42 is taken: wire-sim run (pid "
        f"{start.processes[0].pid}) publishes the graph's topics on it on this machine; choose another, or leave "
        "the domain out for a free one")
    with domains.claim("test") as reserved:          # a graph on a domain a test session reserved
        _, (first, _) = start(RUN, str(reserved.domain_id))
        again = subprocess.run([sys.executable, "-c", RUN, str(reserved.domain_id)], input="", capture_output=True,
                               text=True, timeout=60)
        assert first == reserved.domain_id and "is taken: wire-sim run" in again.stderr
    start.processes[0].kill()
    start.processes[0].wait()
    os.kill(node, signal.SIGKILL)                    # the last holder gone: the domain is free again
    deadline = time.monotonic() + 10
    while True:
        _, words = start(RUN, "42")
        if words or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    assert words[0] == 42


def test_the_running_graph_is_found_when_it_is_the_only_one(start):
    with pytest.raises(ConfigError, match="--domain-id: needed, as none is going on this machine"):
        domains.running_graph_domain()
    _, (first,) = start(HOLDER, "run")
    start(HOLDER, "test")                             # a test's domain is not a run's
    assert domains.running_graph_domain() == first
    _, (second,) = start(HOLDER, "run")
    with pytest.raises(ConfigError, match=rf"2 are going on this machine \(domains {min(first, second)}, "
                                          rf"{max(first, second)}\)"):
        domains.running_graph_domain()
    assert domains.running_graph_domain(7) == 7


def test_explicit_domains_win_and_are_checked(start, monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "17")
    assert domains.running_graph_domain() == 17
    with pytest.raises(ConfigError, match=r"--domain-id: must be in 0\.\.232 \(got 300\)"):
        domains.own_domain_id(300)
    monkeypatch.setenv("ROS_DOMAIN_ID", "seven")
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID: must be a whole number \\(got 'seven'\\)"):
        domains.own_domain_id()


def test_switch_without_a_running_graph_says_so_in_one_line(start):
    result = subprocess.run(["wire-sim", "switch", "hinf"], env=dict(os.environ), capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert result.stderr == "wire-sim: --domain-id: needed, as none is going on this machine\n"
