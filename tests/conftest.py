"""Shared test fixtures: a DDS domain of each test's own, and a check that no node is left running."""

import fcntl
import itertools
import os
from pathlib import Path
import signal
import subprocess
import threading
import time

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
# The files of a minute and more (their graph runs), longest first. pytest-xdist hands a worker
# the next file in collection order (make test passes --no-loadscope-reorder): these start first,
# so the suite does not end on one of them with the other workers idle. The rest keep their order.
LONG_FILES = ("test_identify_readings_graph.py", "test_identify_graph.py", "test_bags.py", "test_fuzz.py",
              "test_split_bags.py", "test_interrupts.py", "test_docs_blocks.py", "test_cli_input.py",
              "test_generated_docs.py", "test_runtime_parameters.py", "test_web_viewer.py", "test_sweep.py",
              "test_modes.py")


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items):
    rank = {name: index for index, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))    # stable: a file's own order kept


def running_nodes(domain_id: int | None = None) -> list[str]:
    """Command lines of node processes of this workspace still alive (with ``domain_id`` in their
    environment only, when given: another test, or another test session on this machine, has
    nodes of its own; every process a test starts has its domain there)."""
    found = subprocess.run(["pgrep", "-af", NODE_PATTERN], capture_output=True, text=True).stdout
    return [line for line in found.splitlines()
            if str(REPO) in line and (domain_id is None or _domain_of(int(line.split()[0])) == domain_id)]


def _domain_of(pid: int) -> int | None:
    """The ROS_DOMAIN_ID in a process's environment (None if it has none, or has ended since
    pgrep saw it)."""
    try:
        environment = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    except OSError:
        return None
    for entry in environment:
        if entry.startswith(b"ROS_DOMAIN_ID="):
            value = entry.split(b"=", 1)[1]
            return int(value) if value.isdigit() else None
    return None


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
def viewer_ports():
    """The Rerun viewer's fixed ports on 127.0.0.1 (dashboard.GRPC_PORT, WEB_VIEWER_PORT) for this
    test alone on this machine: a test of another suite on the same machine that serves or spawns
    a viewer waits for them (an flock, released when the test ends or its process dies)."""
    with open("/tmp/wire-sim-tests-viewer-ports.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


@pytest.fixture
def ros_env():
    """ros_environment() for one test, on a domain claimed for the test; afterwards, no node
    process may be left running."""
    with claim_domain() as claim:
        yield ros_environment(claim)
        leftovers = running_nodes(claim.domain_id)
        for line in leftovers:
            subprocess.run(["kill", "-9", line.split()[0]], check=False)
    assert not leftovers, f"node processes left running: {leftovers}"


RUNNING = "wire-sim: graph running on ROS_DOMAIN_ID"


class LiveRun:
    """``wire-sim run ARGS`` in the background, as a user starts it; ``wait_running`` returns once
    it says its graph is running. stderr is read as it comes (``stderr_lines``)."""

    def __init__(self, env, *args):
        self.process = subprocess.Popen(["wire-sim", "run", *args], env=env, stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True)
        self.stderr_lines = []
        self.running = threading.Event()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.process.stderr:
            self.stderr_lines.append(line)
            if line.startswith(RUNNING):
                self.running.set()

    def wait_running(self, timeout=60.0):
        deadline = time.monotonic() + timeout
        while not self.running.wait(0.1):
            assert self.process.poll() is None, "".join(self.stderr_lines)
            assert time.monotonic() < deadline, f"the graph did not start: {''.join(self.stderr_lines)}"
        return self

    def send_signal(self, signum):
        self.process.send_signal(signum)

    def communicate(self, timeout):
        """(stdout, stderr) once the run has ended."""
        try:
            stdout = self.process.stdout.read() if timeout is None else _read_with_timeout(self.process, timeout)
            self.process.wait(timeout=timeout)
        finally:
            if self.process.poll() is None:
                self.process.kill()
        self.reader.join(timeout=10)
        return stdout, "".join(self.stderr_lines)

    @property
    def returncode(self):
        return self.process.returncode

    def poll(self):
        return self.process.poll()

    def kill(self):
        self.process.kill()

    def __enter__(self):
        return self

    def __exit__(self, *_):
        """Leaving the block: a run still going (the test failed on the way) is killed."""
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()


class SimulatedClock:
    """The graph's /clock as a test sees it from outside, on the domain of ``env``: ``wait_until(t)``
    returns once the plant's simulated time reached t s. A best-effort reader of depth 1, looked at
    every 20 ms: it never holds the loop back, and it places a test's action by simulated time,
    which a loaded machine does not move (wall-clock sleeps it does)."""

    def __init__(self, env):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("simulated_clock_check", context=self.context)
        self.subscription = self.node.create_subscription(
            Clock, "/clock", lambda _: None, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))

    def now(self) -> float | None:
        """The latest simulated time received (s), None before the first /clock."""
        taken = self.subscription.handle.take_message(self.subscription.msg_type, False)
        if taken is None:
            return None
        clock = taken[0].clock
        return clock.sec + 1e-9 * clock.nanosec

    def wait_until(self, seconds: float, run: "LiveRun", timeout: float = 120.0) -> float:
        deadline, latest = time.monotonic() + timeout, 0.0
        while latest < seconds:
            assert run.poll() is None, "".join(run.stderr_lines)
            assert time.monotonic() < deadline, f"simulated time stayed at {latest} s (waiting for {seconds} s)"
            time.sleep(0.02)
            latest = self.now() or latest
        return latest

    def __enter__(self):
        return self

    def __exit__(self, *_):
        import rclpy
        rclpy.try_shutdown(context=self.context)


def _read_with_timeout(process, timeout):
    result = {}
    reader = threading.Thread(target=lambda: result.setdefault("out", process.stdout.read()), daemon=True)
    reader.start()
    reader.join(timeout)
    if reader.is_alive():
        process.kill()
        reader.join(10)
        raise subprocess.TimeoutExpired(process.args, timeout)
    return result["out"]


def node_logs(directory: Path) -> str:
    """Every node log of a run's log directory (one per process, or graph_*.log when composed)."""
    return "".join(path.read_text() for path in sorted(Path(directory).glob("*.log")))
