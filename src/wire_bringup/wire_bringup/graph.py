"""Starting the three node processes on a private DDS domain, watching the run, stopping cleanly.

What ``ros2 run PKG EXE`` does is done here directly: find PKG's prefix through the
ament index and exec PREFIX/lib/PKG/EXE, one process per node, all on one
ROS_DOMAIN_ID with discovery limited to localhost.
"""

from dataclasses import dataclass, field
from functools import partial
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

from ament_index_python.packages import get_package_prefix
import rclpy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
import yaml

from wire_core.simulation import Trace
from wire_graph import contract
from wire_graph.pump import SubscriptionPump
from wire_graph.tally import LockstepTally
from wire_interfaces.msg import ActuatorCommand, AdcSample, ControllerStatus, PwmCommand

from .dashboard import ticks_from_messages
from .domains import held_descriptors

EXECUTABLES = {"plant": ("wire_plant_node", "wire_plant_node"),
               "bridge": ("dsp_bridge_node", "dsp_bridge_node"),
               "controller": ("wire_controller_node", "wire_controller_node"),
               "recorder": ("wire_bringup", "wire_recorder")}
DASHBOARD_BATCH = 500   # ticks (0.1 s simulated) per live dashboard update
RECORDER_DRAIN = 120.0  # s of wall time the recorder may take to write its last messages
STOP_GRACE = 5.0  # s between SIGINT and SIGKILL
PLANT_DRAIN = 1.0  # s of wall time the monitor keeps receiving after the plant has finished


class GraphError(RuntimeError):
    """The graph could not run: a node refused its parameters, died, or the run timed out."""


@dataclass
class GraphRun:
    """One lockstep run: node parameters per role (plant, bridge, controller) and a domain."""

    parameters: dict
    domain_id: int
    duration: float
    tick: float = 200e-6
    timeout: float = 600.0        # wall-clock limit for the whole run
    log_dir: Path | None = None   # where the nodes' logs and the parameter file go (default: a temp dir)
    bag: Path | None = None       # record every topic to this bag (a fourth process)
    description: dict = field(default_factory=dict)  # what the run was, stored in the bag
    dashboard: object = None      # a dashboard.Dashboard fed live, a batch of ticks at a time
    progress: bool = False
    processes: dict = field(default_factory=dict)

    def environment(self) -> dict:
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def parameter_file(self, directory: Path) -> Path:
        """One ROS parameters file for the graph, in the ``node: ros__parameters:`` form."""
        document = {}
        observers = 2 if self.bag else 1
        for role, values in self.parameters.items():
            node_parameters = {"lockstep_observers": observers, **values}
            if role in ("plant", "bridge"):
                node_parameters["tick"] = self.tick
            if role != "plant":
                node_parameters["use_sim_time"] = True
            document[contract.NODE_NAMES[role]] = {"ros__parameters": node_parameters}
        if self.bag:
            document["wire_recorder"] = {"ros__parameters": {
                "bag": str(self.bag), "expected_ticks": round(self.duration / self.tick),
                "run_description": json.dumps(self.description, sort_keys=True)}}
        path = directory / "graph_parameters.yaml"
        path.write_text(yaml.safe_dump(document, sort_keys=True))
        return path

    def run(self) -> "Monitor":
        """Start the nodes, record every tick until the plant finishes; return the monitor."""
        context = rclpy.Context()
        # Signals stay Python's (KeyboardInterrupt), so that stop() always runs.
        rclpy.init(context=context, domain_id=self.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        monitor = Monitor(context)
        pump = SubscriptionPump(context, monitor.node.subscriptions)
        try:
            with tempfile.TemporaryDirectory(prefix="wire-sim-") as scratch:
                directory = Path(self.log_dir or scratch)
                directory.mkdir(parents=True, exist_ok=True)
                parameter_file = self.parameter_file(directory)
                for role in (["recorder"] if self.bag else []) + ["controller", "bridge", "plant"]:
                    self.start(role, parameter_file, directory)
                self.watch(monitor, pump, directory)
                if self.bag:
                    self.wait_for_recorder(directory)
                return monitor
        finally:
            self.stop()
            monitor.node.destroy_node()
            rclpy.try_shutdown(context=context)

    def start(self, role: str, parameter_file: Path, directory: Path) -> None:
        package, executable = EXECUTABLES[role]
        path = Path(get_package_prefix(package)) / "lib" / package / executable
        log = open(directory / f"{role}.log", "w")
        self.processes[role] = subprocess.Popen(
            [str(path), "--ros-args", "--params-file", str(parameter_file)],
            env=self.environment(), stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True, pass_fds=held_descriptors(self.domain_id))  # the domain stays

    def watch(self, monitor: "Monitor", pump: SubscriptionPump, directory: Path) -> "Monitor":
        expected = round(self.duration / self.tick)
        deadline = time.monotonic() + self.timeout
        next_report = 0.0
        plant_done_at = None
        while not monitor.tally.complete(expected):
            pump.pump(timeout_sec=0.05)
            if self.processes["plant"].poll() == 0:   # the run is over (with samples the watchdog
                plant_done_at = plant_done_at or time.monotonic()   # answered, or cut short): drain
                if time.monotonic() - plant_done_at > PLANT_DRAIN:
                    break
            for role, process in self.processes.items():
                code = process.poll()
                if code is not None and code < 0:
                    raise GraphError(f"{EXECUTABLES[role][1]} was killed (signal {-code}); every node stopped")
                if code not in (None, 0):
                    raise GraphError(failure_line(role, directory))
            if time.monotonic() > deadline:
                raise GraphError(f"run timed out after {self.timeout:g} s of wall time "
                                 f"({len(monitor.states)} of {expected} ticks)")
            if self.dashboard is not None and len(monitor.states) - monitor.shown >= DASHBOARD_BATCH:
                monitor.show(self.dashboard)
            if self.progress and monitor.states and time.monotonic() >= next_report:
                simulated = len(monitor.states) * self.tick
                print(f"\r  simulated {simulated:6.2f} / {self.duration:g} s", end="", file=sys.stderr,
                      flush=True)
                next_report = time.monotonic() + 0.25
        if self.progress:
            print(file=sys.stderr)
        status_deadline = time.monotonic() + 1.0
        while monitor.status is None and time.monotonic() < status_deadline:
            pump.pump(timeout_sec=0.05)
        if self.dashboard is not None:
            monitor.show(self.dashboard)
        return monitor

    def wait_for_recorder(self, directory: Path) -> None:
        """The recorder stops by itself once it has every message; a failure is the run's failure."""
        try:
            code = self.processes["recorder"].wait(timeout=RECORDER_DRAIN)
        except subprocess.TimeoutExpired:
            raise GraphError(f"recorder did not finish within {RECORDER_DRAIN:g} s") from None
        if code != 0:
            raise GraphError(failure_line("recorder", directory))

    def stop(self) -> None:
        """SIGINT every node, SIGKILL what is still there after the grace period."""
        for process in self.processes.values():
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)
        deadline = time.monotonic() + STOP_GRACE
        for process in self.processes.values():
            try:
                process.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


def failure_line(role: str, directory: Path) -> str:
    """The last line a failed node wrote (its one-line reason), named by role."""
    lines = [line for line in (directory / f"{role}.log").read_text().splitlines() if line.strip()]
    return lines[-1] if lines else f"{EXECUTABLES[role][1]} exited without a message"


class Monitor:
    """Observer of the lockstep loop: keeps every state and every command, by tick."""

    def __init__(self, context):
        self.node = rclpy.create_node("wire_sim_monitor", context=context)
        self.states = []
        self.commands = {}
        self.tally = LockstepTally()
        self.pwm = {}                 # stamp -> (duty, sign)
        self.compute_times = []       # (time, compute time) not yet shown
        self.shown = 0                # ticks already sent to a dashboard
        self.held = (0.0, 0.0, "")    # (reference, command, law) in effect at the last shown tick
        self.status = None  # the last controller/status
        self.node.create_subscription(ControllerStatus, "controller/status", self.on_status, 10)
        self.first_wall = self.last_wall = None
        self.node.create_subscription(JointState, contract.JOINT_STATES, self.on_state, contract.LOCKSTEP_QOS)
        self.node.create_subscription(ActuatorCommand, contract.COMMAND, self.on_command, contract.LOCKSTEP_QOS)
        self.node.create_subscription(PwmCommand, contract.PWM, self.on_pwm, contract.LOCKSTEP_QOS)
        # A lockstep observer subscribes to every lockstep topic: the nodes wait for it on each.
        self.counts = {contract.CLOCK: 0, contract.ADC: 0, contract.MEASURED_JOINT_STATES: 0}
        for topic, message_type in ((contract.CLOCK, Clock), (contract.ADC, AdcSample),
                                    (contract.MEASURED_JOINT_STATES, JointState)):
            self.node.create_subscription(message_type, topic, partial(self.count, topic), contract.LOCKSTEP_QOS)

    def count(self, topic, _message):
        self.counts[topic] += 1

    def on_state(self, message: JointState):
        now = time.monotonic()
        self.first_wall = self.first_wall or now
        self.last_wall = now
        self.states.append((contract.nanoseconds(message.header.stamp), tuple(message.position),
                            tuple(message.velocity), tuple(message.effort)))
        self.tally.state()

    def on_command(self, message: ActuatorCommand):
        stamp = contract.nanoseconds(message.header.stamp)
        self.commands[stamp] = (message.reference, message.command, message.law)
        self.tally.command(stamp)

    def on_status(self, message: ControllerStatus):
        self.status = message
        self.compute_times.append((contract.nanoseconds(message.header.stamp) * 1e-9, message.compute_time_mean))

    def show(self, dashboard) -> None:
        """Send the ticks not shown yet (and the compute times) to the dashboard."""
        new = self.states[self.shown:]
        if new:
            reference, command, law = self.held
            ticks = ticks_from_messages(new, self.commands, self.pwm, last_law=law, last=(reference, command))
            dashboard.send(ticks)
            self.held = (ticks.reference[-1], ticks.command[-1], ticks.laws[-1])
            self.shown = len(self.states)
        dashboard.compute_time(*zip(*self.compute_times) if self.compute_times else ((), ()))
        self.compute_times = []

    def law_per_tick(self) -> list[str]:
        """The law in charge at each tick (the one that answered the last sample)."""
        laws, current = [], ""
        for now_ns, *_ in self.states:
            current = self.commands.get(now_ns, (0, 0, current))[2]
            laws.append(current)
        return laws

    def on_pwm(self, message: PwmCommand):
        stamp = contract.nanoseconds(message.header.stamp)
        self.pwm[stamp] = (message.duty, message.sign)
        self.tally.pwm(stamp, message.sampled)

    def trace(self) -> Trace:
        return Trace.from_messages(self.states, self.commands)

    def wall_seconds(self) -> float:
        return (self.last_wall - self.first_wall) if self.first_wall else 0.0
