"""Process faults over DDS: the bridge's watchdog and its safe state, a controller that rejoins
after the fault is cleared, a plant that outlives its bridge. Real node processes, each test on
its own domain; every process is stopped at the end."""

import os
import signal
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from wire_bringup.graph import GraphRun, Monitor
from wire_graph.pump import SubscriptionPump

from conftest import REPO

SAMPLE_NS = 200_000


class Observed:
    """The graph's nodes started one by one, and a monitor of every topic plus /diagnostics."""

    def __init__(self, tmp_path, env, duration, **node_parameters):
        self.graph = GraphRun(parameters={
            "plant": {"duration": duration, "peer_timeout": 1.0, **node_parameters.get("plant", {})},
            "bridge": {"watchdog_timeout": 0.5, **node_parameters.get("bridge", {})},
            "controller": {"controllers_dir": str(REPO / "config/controllers")}},
            domain_id=int(env["ROS_DOMAIN_ID"]), duration=duration)
        self.directory = tmp_path
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.graph.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.monitor = Monitor(self.context)
        self.diagnostics = []   # (stamp ns, node, level, message)
        self.monitor.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 100)
        self.pump = SubscriptionPump(self.context, self.monitor.subscriptions, batches=self.monitor.pump.batches)
        # the operator's client on a node of its own: an executor spinning the monitor for the
        # service's answer would take the monitor's messages (the restarted controller's first
        # command) away from this pump
        self.operator = rclpy.create_node("operator", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.operator)
        self.clear = self.operator.create_client(Trigger, "/dsp_bridge/clear_fault")
        self.parameter_file = self.graph.parameter_file(tmp_path)
        for role in ("controller", "bridge", "plant"):
            self.graph.start(role, self.parameter_file, tmp_path)

    def on_diagnostics(self, message):
        for status in message.status:
            stamp = message.header.stamp.sec * 10 ** 9 + message.header.stamp.nanosec
            self.diagnostics.append((stamp, status.name, status.level, status.message))

    def until(self, condition, timeout, what):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            self.pump.pump(timeout_sec=0.05)

    def kill(self, role):
        process = self.graph.processes[role]
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=10)

    def clear_fault(self):
        assert self.clear.wait_for_service(timeout_sec=30.0)
        future = self.clear.call_async(Trigger.Request())
        self.executor.spin_until_future_complete(future, timeout_sec=30.0)
        return future.result()

    def errors(self, node):
        return [d for d in self.diagnostics if d[1] == node and d[2] == DiagnosticStatus.ERROR]

    def close(self):
        self.graph.stop()
        self.operator.destroy_node()
        self.monitor.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def observed(tmp_path, ros_env):
    graphs = []
    yield lambda duration, **parameters: graphs.append(Observed(tmp_path, ros_env, duration, **parameters)) or graphs[-1]
    for graph in graphs:
        graph.close()


def test_watchdog_zeroes_the_pwm_latches_and_a_restarted_controller_takes_over(observed):
    # with most commands lost on the way: the safe state's zero is the bridge's own, never lost. The
    # plant waits 3 s for a PWM, well past the watchdog's 0.5 s (as the defaults, 10 s past 3 s): with
    # 1 s, a loaded machine took the bridge's first safe-state PWM for a dead bridge
    run = observed(60.0, bridge={"faults": {"command_loss": 0.9}}, plant={"peer_timeout": 3.0})
    seen = run.monitor.log
    run.until(lambda: len(seen.command_stamps) >= 1500, 120, "the loop to run")
    run.kill("controller")
    run.until(lambda: run.errors("dsp_bridge"), 60, "the bridge's ERROR")
    # the bridge's report is stamped with the sample it answered with the safe state, the one after
    # the last command it had. The commands in flight die with the controller's process, each reader's
    # copy alone: this monitor may lack the last command the bridge had, or have the one the bridge
    # never got (that of the faulted sample itself)
    fault = run.errors("dsp_bridge")[0][0]
    run.until(lambda: len([s for s in seen.pwm_stamps if s >= fault]) >= 2000, 60, "ticks in the safe state")
    last_command = seen.command_stamps[-1]
    assert last_command <= fault
    stamps = list(seen.pwm_stamps)
    faulted = [(stamp, duty) for stamp, duty in zip(seen.pwm_stamps, seen.duties) if stamp >= fault]
    # the very sample the command did not come for (200 us after the last answered one) has PWM zero,
    # and every sample after it
    assert fault - SAMPLE_NS in stamps and faulted[0][0] == fault
    assert [stamp - fault for stamp, _ in faulted] == [SAMPLE_NS * k for k in range(len(faulted))]
    assert all(duty == 0.0 for _, duty in faulted)
    assert "controller silent" in run.errors("dsp_bridge")[0][3]
    # cleared with no live controller (the dead one's endpoints are still matched): it trips again
    assert run.clear_fault().success
    trips = len(run.errors("dsp_bridge"))
    run.until(lambda: len(run.errors("dsp_bridge")) > trips, 60, "the watchdog to trip again")
    assert seen.command_stamps[-1] == last_command
    run.graph.start("controller", run.parameter_file, run.directory)      # the operator restarts it
    log = run.directory / "controller.log"
    run.until(lambda: "peers matched" in log.read_text(), 60, "the restarted controller")
    # it subscribes to the measurements just after that line; let discovery match that subscription
    # before the operator clears the fault (a measurement sent before is not delivered to it)
    time.sleep(1.0)
    assert run.clear_fault().success
    run.until(lambda: seen.command_stamps[-1] > last_command, 60, "the restarted controller's commands")
    rejoined = [(stamp, command) for stamp, command in zip(seen.command_stamps, seen.commands) if stamp > fault]
    first = rejoined[0][1]
    # bumpless: it starts from the safe state's zero (on failure: the controller's join line, the first commands seen)
    assert abs(first) <= 1e-9, (log.read_text().splitlines()[-1][-90:], rejoined[:3])
    run.until(lambda: len([s for s in seen.command_stamps if s > last_command]) >= 2000, 120, "the law to act")
    later = [command for stamp, command in zip(seen.command_stamps, seen.commands) if stamp > last_command][1000:]
    assert max(abs(c) for c in later) > 0.01        # and the law took over from there
    run.until(lambda: any(d[1] == "dsp_bridge" and d[2] == DiagnosticStatus.OK and d[0] > rejoined[0][0]
                          for d in run.diagnostics), 60, "the bridge's OK after the fault")


def test_plant_stops_cleanly_when_its_bridge_is_killed(observed):
    run = observed(60.0)
    run.until(lambda: len(run.monitor.log) >= 1500, 120, "the loop to run")
    run.kill("bridge")
    plant = run.graph.processes["plant"]
    run.until(lambda: plant.poll() is not None, 30, "the plant to stop")
    assert plant.returncode == 0
    errors = run.errors("wire_plant")
    assert errors and "the DSP bridge is gone" in errors[0][3]
    assert run.graph.processes["controller"].poll() is None      # idle, stopped with the rest
