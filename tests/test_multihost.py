"""Two hosts: plant and bridge in one network namespace, the controller in another, joined by a
veth pair; DDS over UDP only (shared memory would bypass the link). The loop runs across the
link; cutting it trips the bridge's watchdog and nothing crashes. Needs root (the test sets the
namespaces up and removes them)."""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest
import yaml
from ament_index_python.packages import get_package_prefix

from conftest import REPO

HOSTS = {"wsA": ("wsa", "10.231.0.1/24"), "wsB": ("wsb", "10.231.0.2/24")}
OBSERVER = """
import sys, rclpy
from diagnostic_msgs.msg import DiagnosticArray
from wire_interfaces.msg import ActuatorCommand, PwmCommand
from wire_graph.contract import LOCKSTEP_QOS
rclpy.init()
node = rclpy.create_node("netns_observer")
out = open(sys.argv[1], "w", buffering=1)
node.create_subscription(ActuatorCommand, "controller/command", lambda m: out.write("command\\n"), LOCKSTEP_QOS)
node.create_subscription(PwmCommand, "dsp/pwm", lambda m: out.write("pwm\\n"), LOCKSTEP_QOS)
node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: [out.write(
    f"diag {s.name} {s.level[0]} {s.message}\\n") for s in m.status], 100)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


def ip(*args):
    subprocess.run(["ip", *args], check=True, capture_output=True)


@pytest.fixture
def namespaces():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and iproute2 to create network namespaces")
    for name in HOSTS:
        subprocess.run(["ip", "netns", "delete", name], capture_output=True)
    try:
        for name in HOSTS:
            ip("netns", "add", name)
        ip("link", "add", "wsa", "type", "veth", "peer", "name", "wsb")
        for name, (device, address) in HOSTS.items():
            ip("link", "set", device, "netns", name)
            ip("netns", "exec", name, "ip", "addr", "add", address, "dev", device)
            ip("netns", "exec", name, "ip", "link", "set", "lo", "up")
            ip("netns", "exec", name, "ip", "link", "set", device, "up", "multicast", "on")
            ip("netns", "exec", name, "ip", "route", "add", "224.0.0.0/4", "dev", device)
        yield
    finally:
        for name in HOSTS:
            subprocess.run(["ip", "netns", "delete", name], capture_output=True)


def test_loop_across_a_link_and_the_watchdog_when_it_is_cut(namespaces, tmp_path, ros_env):
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", FASTDDS_BUILTIN_TRANSPORTS="UDPv4",
               PYTHONUNBUFFERED="1")
    parameters = tmp_path / "graph.yaml"
    parameters.write_text(yaml.safe_dump({
        "wire_plant": {"ros__parameters": {"duration": 600.0, "peer_timeout": 30.0}},
        "dsp_bridge": {"ros__parameters": {"watchdog_timeout": 1.0, "use_sim_time": True}},
        "wire_controller": {"ros__parameters": {"controllers_dir": str(REPO / "config/controllers"),
                                                "use_sim_time": True}}}))
    observed = tmp_path / "observed.txt"
    (tmp_path / "observer.py").write_text(OBSERVER)
    processes = {}

    def start(name, host, command):
        processes[name] = subprocess.Popen(["ip", "netns", "exec", host, *command], env=env, start_new_session=True,
                                           stdout=open(tmp_path / f"{name}.log", "w"), stderr=subprocess.STDOUT)

    def node(package):
        return [str(Path(get_package_prefix(package)) / "lib" / package / package), "--ros-args",
                "--params-file", str(parameters)]

    def lines(prefix):
        return [line for line in observed.read_text().splitlines() if line.startswith(prefix)] if observed.exists() else []

    def until(condition, timeout, what):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            time.sleep(0.2)

    try:
        start("observer", "wsA", [sys.executable, str(tmp_path / "observer.py"), str(observed)])
        start("controller", "wsB", node("wire_controller_node"))
        start("bridge", "wsA", node("dsp_bridge_node"))
        start("plant", "wsA", node("wire_plant_node"))
        until(lambda: len(lines("command")) >= 500, 120, "commands from the other host")
        ip("netns", "exec", "wsA", "ip", "link", "set", "wsa", "down")          # cut the link
        until(lambda: any("dsp_bridge" in line and "controller silent" in line for line in lines("diag")), 30,
              "the bridge's watchdog")
        commands, pwm = len(lines("command")), len(lines("pwm"))
        until(lambda: len(lines("pwm")) >= pwm + 2000, 60, "the plant's loop in the safe state")
        assert len(lines("command")) == commands                               # nothing crossed the cut link
        assert all(process.poll() is None for process in processes.values()), "a process died"
    finally:
        for process in processes.values():
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)
        for process in processes.values():
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
