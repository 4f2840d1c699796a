"""Running the graph on a private DDS domain, watching the run, stopping cleanly.

Two ways, the same nodes and the same samples (to the bit):

- composed (default): the plant, bridge and controller nodes, the run monitor and the recorder in
  this process, one rclpy context, ticked by ``wire_graph.composition.Container``: the
  single-process deployment of a ROS 2 component container, and the one fast enough for real time;
- processes: what ``ros2 run PKG EXE`` does, done directly (find PKG's prefix through the ament
  index and exec PREFIX/lib/PKG/EXE), one process per node and for the recorder, watched by the
  monitor in this process.

Either way the nodes are on one ROS_DOMAIN_ID with discovery limited to localhost, and SIGINT or
SIGTERM (Ctrl-C) at any moment of the run, also while it starts or closes the bag, and also a
second time, ends it early with every node stopped, the bag closed complete and ``interrupted``
set: the monitor then holds what was received so far.
"""

from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.node import Node
from rcl_interfaces.msg import Log, ParameterEvent
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_parameter_events
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
import yaml

from wire_core.simulation import JOINT_NAMES, RunLog, Trace
from wire_core.validation import ConfigError, NumberDumper
from wire_graph import contract, diagnostics, wire_format
from wire_graph.pump import OBSERVER_GATHER, SubscriptionPump
from wire_graph.runtime import FINAL_ACK_WAIT, STOP_SIGNALS, stop_on_signals
from wire_graph.tally import LockstepTally, StampGuard
from wire_interfaces.msg import ActuatorCommand, AdcSample, ControllerStatus, PwmCommand

from wire_recorder_node.bagfile import stamp_ns
from wire_recorder_node.errors import BagError

from .domains import held_descriptors
from .errors import GraphError

EXECUTABLES = {"plant": ("wire_plant_node", "wire_plant_node"),
               "bridge": ("dsp_bridge_node", "dsp_bridge_node"),
               "controller": ("wire_controller_node", "wire_controller_node"),
               "recorder": ("wire_recorder_node", "wire_recorder")}
DASHBOARD_BATCH = 500   # ticks (0.1 s simulated) per live dashboard update
RECORDER_DRAIN = 120.0  # s of wall time the recorder may take to write its last messages
STOP_GRACE = FINAL_ACK_WAIT + 5.0  # s between SIGINT and SIGKILL: a node's last acknowledgement wait, and its exit
PLANT_DRAIN = 1.0  # s of quiet after the plant has finished before the monitor stops receiving
COMMAND_DRAIN = 10.0  # the same while samples still await a command and the watchdog never tripped
LOG_NAME = "graph"  # composed: every node's log in <log dir>/graph_<pid>_<time>.log
LOCKSTEP_TOPICS = ["/" + topic.lstrip("/") for topic in (contract.CLOCK, contract.JOINT_STATES, contract.ADC,
                                                         contract.MEASURED_JOINT_STATES, contract.COMMAND, contract.PWM)]
RUN_NODES = {*contract.NODE_NAMES.values(), "wire_sim_monitor", "wire_recorder"}


def node_classes() -> dict:
    """The three lockstep node classes by role (imported here: the CLI starts without them)."""
    from dsp_bridge_node.node import DspBridgeNode
    from wire_controller_node.node import WireControllerNode
    from wire_plant_node.node import WirePlantNode
    return {"controller": WireControllerNode, "bridge": DspBridgeNode, "plant": WirePlantNode}


@dataclass
class GraphRun:
    """One lockstep run: node parameters per role (plant, bridge, controller) and a domain."""

    parameters: dict
    domain_id: int
    duration: float
    tick: float = 200e-6
    timeout: float = 600.0        # wall-clock limit for the whole run
    log_dir: Path | None = None   # where the nodes' logs and the parameter file go (default: a temp dir)
    bag: Path | None = None       # record every topic to this bag
    description: dict = field(default_factory=dict)  # what the run was, stored in the bag
    bag_split: dict = field(default_factory=dict)    # the recorder's max_bag_size, max_bag_duration (0: one file)
    dashboard: object = None      # a dashboard.Dashboard fed live, a batch of ticks at a time
    progress: bool = False
    composed: bool = True         # False: one process per node (and for the recorder)
    processes: dict = field(default_factory=dict)
    node_figures: dict = field(default_factory=dict)  # node name -> {figure: value} at the end
    misses: int | None = None     # composed: passes of the schedule that had to wait
    interrupted: bool = False     # a SIGINT/SIGTERM came during the run: it ended there
    timed_out: bool = False       # the run reached its wall-clock limit (timeout): it ended there
    container: object = None      # composed: the Container, once it exists
    outside_subscribers: dict = field(default_factory=dict)  # Monitor.outside_subscribers at the end
    monitor: object = None        # the run's Monitor, once it exists

    def environment(self) -> dict:
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def parameter_file(self, directory: Path) -> Path:
        """One ROS parameters file for the graph, in the ``node: ros__parameters:`` form."""
        document = {}
        observers = 2 if self.bag and not self.composed else 1   # composed, the monitor reads the recorder's
        for role, values in self.parameters.items():
            node_parameters = {"lockstep_observers": observers, **values}
            if role in ("plant", "bridge"):
                node_parameters["tick"] = self.tick
            node_parameters["use_sim_time"] = True   # the plant too: its logs and parameter events on /clock
            document[contract.NODE_NAMES[role]] = {"ros__parameters": node_parameters}
        if self.bag:
            document["wire_recorder"] = {"ros__parameters": {
                "bag": str(self.bag), "expected_ticks": round(self.duration / self.tick), "tick": self.tick,
                "run_description": json.dumps(self.description, sort_keys=True), **self.bag_split}}
        path = directory / "graph_parameters.yaml"
        path.write_text(yaml.dump(document, Dumper=NumberDumper, sort_keys=True))   # "1e-3" stays a string
        return path

    def run(self) -> "Monitor":
        """Start the nodes, record every tick until the plant finishes or a SIGINT/SIGTERM
        (``interrupted``); return the monitor. After an interrupt, later ones are ignored for good:
        the summary still to be printed is not cut short."""
        with stop_on_signals(self.interrupt, ignore_once_stopped=True), \
                tempfile.TemporaryDirectory(prefix="wire-sim-") as scratch:
            directory = Path(self.log_dir or scratch)
            directory.mkdir(parents=True, exist_ok=True)
            parameter_file = self.parameter_file(directory)
            try:
                if self.composed:
                    return self.run_composed(parameter_file, directory)
                return self.run_processes(parameter_file, directory)
            except GraphError:
                if self.bag and not (self.monitor is not None and len(self.monitor.log)):
                    remove_empty_bag(self.bag)
                raise

    def run_composed(self, parameter_file: Path, directory: Path) -> "Monitor":
        """Every node in this process; an interrupt ends the run at the next batch, or before the
        first one, and the bag is closed complete either way."""
        from wire_graph.composition import Container

        from wire_recorder_node.node import Recorder
        os.environ["ROS_LOG_DIR"] = str(directory)
        rclpy.init(args=["wire-sim", "--ros-args", "--params-file", str(parameter_file),
                         "--log-file-name", LOG_NAME, "--disable-stdout-logs"],
                   domain_id=self.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        monitor = recorder = None
        try:
            if self.bag:
                try:
                    recorder = Recorder()
                except ConfigError as error:
                    raise GraphError(f"{Recorder.NODE_NAME}: {error}") from None
            monitor = self.monitor = Monitor(tick=self.tick, recorder=recorder)
            observers = [monitor] + ([recorder] if recorder else [])
            try:
                self.container = container = Container(node_classes(), observers)
            except ConfigError as error:
                raise GraphError(str(error)) from None
            if self.interrupted:   # before the container existed
                container.stop()
            for reason in container.nodes["controller"].skipped.values():
                print(f"wire-sim: warning: {contract.NODE_NAMES['controller']} skipped {reason}", file=sys.stderr)
            watch = self.watcher(monitor)
            try:
                container.run(on_batch=lambda: watch(container.plant.finished))
            except ConfigError as error:   # a node's refusal at run time (another graph's message)
                raise GraphError(str(error)) from None
            self.misses = container.schedule.misses if container.schedule else None
            self.node_figures = {node.get_name(): {"publish_waits": node.publish_waits,
                                                   "publish_wait_s": node.publish_wait_time}
                                 for node in container.nodes.values()}
            self.node_figures[container.plant.get_name()].update(container.plant.pace_figures())
            self.node_figures[container.nodes["controller"].get_name()].update(container.nodes["controller"].pil_figures())
            watch(True)
            self.outside_subscribers = monitor.outside_subscribers()
            return monitor
        finally:
            if recorder is not None:
                recorder.close()
                recorder.destroy_node()
            if self.container is not None:
                self.container.destroy()
            if monitor is not None:
                monitor.destroy_node()
            rclpy.try_shutdown()

    def interrupt(self) -> None:
        """Stop the run as SIGINT/SIGTERM do (it only sets flags: a signal handler calls it)."""
        self.interrupted = True
        if self.container is not None:
            self.container.stop()

    @property
    def stopped(self) -> bool:
        """The run was ended early: interrupted, or out of wall time."""
        return self.interrupted or self.timed_out

    def watcher(self, monitor: "Monitor"):
        """watch(final): progress, live dashboard and the wall-clock limit, called between batches."""
        deadline = time.monotonic() + self.timeout
        next_report = 0.0

        announced = False

        def watch(final: bool = False) -> None:
            nonlocal next_report, announced
            if len(monitor.log) and not announced:
                announced = True
                print(f"wire-sim: graph running on ROS_DOMAIN_ID {self.domain_id} "
                      f"({'composed' if self.composed else 'processes'})", file=sys.stderr, flush=True)
            if monitor.foreign:
                raise GraphError(foreign_line(monitor, self.domain_id))
            if time.monotonic() > deadline and not final and not self.timed_out:
                self.timed_out = True   # stopped as an interrupt stops it: the summary and files of what ran
                if self.container is not None:
                    self.container.stop()
            if self.dashboard is not None and (final or len(monitor.log) - monitor.shown >= DASHBOARD_BATCH):
                monitor.show(self.dashboard)
            if time.monotonic() >= next_report or final:   # final: a short run's outside subscribers too
                monitor.look_around()
                if self.progress and len(monitor.log):
                    simulated = len(monitor.log) * self.tick
                    print(f"\r  simulated {simulated:6.2f} / {self.duration:g} s", end="", file=sys.stderr, flush=True)
                next_report = time.monotonic() + 0.25
            if final and self.progress:
                print(file=sys.stderr)
        return watch

    def run_processes(self, parameter_file: Path, directory: Path) -> "Monitor":
        """One process per node; the monitor here, in a context of its own. An interrupt stops the
        nodes, then the recorder (which closes its bag), the monitor taking what still comes."""
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=self.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        monitor = self.monitor = Monitor(context, self.tick)
        try:
            for role in (["recorder"] if self.bag else []) + ["controller", "bridge", "plant"]:
                self.start(role, parameter_file, directory)
            self.watch(monitor, directory)
            self.outside_subscribers = monitor.outside_subscribers()
            if self.stopped:
                self.stop(monitor)
            if self.bag:
                self.wait_for_recorder(directory)
            self.node_figures = monitor.diagnostics
            return monitor
        finally:
            self.stop()
            monitor.destroy_node()
            rclpy.try_shutdown(context=context)

    def start(self, role: str, parameter_file: Path, directory: Path) -> None:
        package, executable = EXECUTABLES[role]
        path = Path(get_package_prefix(package)) / "lib" / package / executable
        log = open(directory / f"{role}.log", "w")
        # The child starts with SIGINT and SIGTERM blocked, until its stop_on_signals: one sent while
        # it still imports waits for it instead of killing it (the recorder before it has a bag).
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        try:
            self.processes[role] = subprocess.Popen(
                [str(path), "--ros-args", "--params-file", str(parameter_file)],
                env=self.environment(), stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                start_new_session=True, pass_fds=held_descriptors(self.domain_id))  # the domain stays
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)

    def watch(self, monitor: "Monitor", directory: Path) -> "Monitor":
        expected = round(self.duration / self.tick)
        watch = self.watcher(monitor)
        plant_done_at = None
        while not self.stopped and not (expected and monitor.tally.complete(expected)):  # 0: until stopped
            received = monitor.pump.pump(timeout_sec=0.05)
            if self.processes["plant"].poll() == 0:   # the run is over (with samples the watchdog
                if received or plant_done_at is None:  # answered, or cut short): drain until quiet
                    plant_done_at = time.monotonic()
                if time.monotonic() - plant_done_at > (COMMAND_DRAIN if monitor.commands_owed() else PLANT_DRAIN):
                    break
            for role, process in self.processes.items():
                code = process.poll()
                if code is not None and code < 0:
                    raise GraphError(f"{EXECUTABLES[role][1]} was killed (signal {-code}); every node stopped")
                if code not in (None, 0):
                    raise GraphError(failure_line(role, directory))
            watch()
        status_deadline = time.monotonic() + 1.0
        while (monitor.status is None or contract.NODE_NAMES["plant"] not in monitor.diagnostics) \
                and time.monotonic() < status_deadline and not self.stopped:
            monitor.pump.pump(timeout_sec=0.05)
        watch(True)
        return monitor

    def wait_for_recorder(self, directory: Path) -> None:
        """The recorder stops by itself once it has every message (or once stopped, or once the
        nodes of a run stopped early are gone: GRAPH_ENDED); a failure is the run's failure."""
        from wire_recorder_node.node import GRAPH_ENDED
        try:
            code = self.processes["recorder"].wait(timeout=RECORDER_DRAIN)
        except subprocess.TimeoutExpired:
            raise GraphError(f"recorder did not finish within {RECORDER_DRAIN:g} s") from None
        if code != 0 and not (code == GRAPH_ENDED and self.stopped):
            raise GraphError(failure_line("recorder", directory))

    def stop(self, monitor: "Monitor | None" = None) -> None:
        """SIGINT the nodes, then the recorder (it writes what it has and closes the bag); SIGKILL a
        node still there after STOP_GRACE, the recorder after RECORDER_DRAIN. ``monitor`` (the run
        stopped early) takes what still comes meanwhile."""
        for roles, grace in ((("controller", "bridge", "plant"), STOP_GRACE), (("recorder",), RECORDER_DRAIN)):
            running = [self.processes[role] for role in roles
                       if role in self.processes and self.processes[role].poll() is None]
            for process in running:
                os.killpg(process.pid, signal.SIGINT)
            deadline = time.monotonic() + grace
            while any(process.poll() is None for process in running) and time.monotonic() < deadline:
                if monitor is None:
                    time.sleep(0.02)
                else:
                    monitor.pump.pump(timeout_sec=0.02)
            for process in running:
                if process.poll() is None:
                    os.killpg(process.pid, signal.SIGKILL)
                    process.wait()


def remove_empty_bag(bag) -> None:
    """The bag of a run refused before its first tick (a node refused its parameters): no tick was
    recorded (at most the nodes' parameter declarations and start-up reports), so the folder this
    run made goes, and the same command, corrected, is not refused for it. A folder holding
    anything but the recorder's files, or a tick, stays."""
    from wire_recorder_node.bagfile import bag_paths, recorder_counts
    directory, file = bag_paths(bag)
    if not directory.is_dir() or {path.name for path in directory.iterdir()} - {"metadata.yaml", file.name}:
        return
    try:
        counts = recorder_counts(bag)
    except BagError:
        return
    if not counts["received"].get("/" + contract.CLOCK.lstrip("/"), 0):
        shutil.rmtree(directory)


def foreign_line(monitor: "Monitor", domain_id: int) -> str:
    """The one line of a run stopped by another graph's traffic on its domain."""
    return (f"{monitor.foreign} {domain_id} (a graph on another machine, or one not started by wire-sim): "
            f"this run stopped at t = {len(monitor.log) * monitor.tick:.4f} s; its bag holds none of the other's "
            "messages. Give each graph its own --domain-id")


def failure_line(role: str, directory: Path) -> str:
    """The last line a failed node wrote (its one-line reason), named by role."""
    lines = [line for line in (directory / f"{role}.log").read_text().splitlines() if line.strip()]
    return lines[-1] if lines else f"{EXECUTABLES[role][1]} exited without a message"


class Monitor(Node):
    """Observer of the lockstep loop: keeps every state and every command, by tick, and the last
    /diagnostics values of each node. It takes the lockstep topics as CDR bytes and decodes them
    with the nodes' own codecs; a message of another graph on the domain is refused
    (``StampGuard``: ``foreign`` says so, and the run stops). It also keeps the controller's
    run-time changes of the reference and puts the run's nodes' ERROR log lines on the terminal.

    Composed with a recorder (``recorder``), it reads the lockstep topics' batches the recorder took,
    stacked as the recorder stacked them, instead of taking them a second time (``Recorder.observer``):
    the nodes then wait for one lockstep observer, the recorder."""

    def __init__(self, context=None, tick: float = 200e-6, recorder=None):
        super().__init__("wire_sim_monitor", context=context)
        self.tick = tick
        self.log = RunLog()           # every state, command and DSP output, compactly
        self.tally = LockstepTally()
        self.guard = StampGuard({"/" + topic.lstrip("/") for topic in contract.EVERY_TICK}, round(tick * 1e9))
        self.compute_times = []       # (time, compute time) not yet shown
        self.shown = 0                # ticks already sent to a dashboard
        self.held = (0.0, 0.0, "")    # (reference, command, law) in effect at the last shown tick
        self.status = None  # the last controller/status
        self.diagnostics = {}         # node name -> {key: value} of its last report
        self.watchdog_tripped = False  # the bridge reported a fault (a sample answered with the safe state)
        self.outside = {}             # subscribers outside the run: name -> {topics}
        self.reference_changes = []   # (about when, s; {name: value}) of the controller's reference
        self.first_wall = self.last_wall = None
        qos = contract.LOCKSTEP_QOS
        self.create_subscription(ControllerStatus, "controller/status", self.on_status, 10)
        self.create_subscription(DiagnosticArray, diagnostics.TOPIC, self.on_diagnostics, 10)
        self.create_subscription(ParameterEvent, "/parameter_events", self.on_parameter_event,
                                 qos_profile_parameter_events)
        self.create_subscription(Log, "/rosout", self.on_log, QoSProfile(depth=100))
        # A lockstep observer subscribes to every lockstep topic: the nodes wait for it on each. Each
        # topic's messages are taken a batch at a time (``on_batch``).
        self.state_codec = wire_format.joint_state_codec(JOINT_NAMES, contract.STATE_SHAPE)
        self.kept = {}
        batches = {}
        for topic, message_type, kept in ((contract.JOINT_STATES, JointState, self.on_states),
                                          (contract.COMMAND, ActuatorCommand, self.on_commands),
                                          (contract.PWM, PwmCommand, self.on_pwms),
                                          (contract.CLOCK, Clock, self.tally.clock_batch),
                                          (contract.ADC, AdcSample, self.tally.adc_batch),
                                          (contract.MEASURED_JOINT_STATES, JointState, self.tally.measurement_batch)):
            name = "/" + topic.lstrip("/")
            self.kept[name] = kept
            if recorder is None:
                subscription = self.create_subscription(message_type, topic, lambda _data: None, qos, raw=True)
                batches[subscription] = lambda batch, name=name: self.on_batch(name, batch)
        if recorder is not None:
            recorder.observer = self.on_batch
        self.pump = SubscriptionPump(self.context, self.subscriptions, batches=batches, gather=OBSERVER_GATHER)

    @property
    def foreign(self) -> str | None:
        """Another graph's message on a lockstep topic, in words (None: none seen)."""
        return self.guard.foreign

    def on_batch(self, topic: str, batch: list, rows=None, stamps=None) -> None:
        """The messages of one lockstep topic taken at once: the stamps guarded together (each one
        alone if one is off the run's timeline: ``StampGuard``), then the topic's handler
        (``kept[topic](messages, rows)``) with the messages accepted (``rows``: them stacked, when
        all have one size; a recorder that took them gives them and their ``stamps``)."""
        kept = self.kept[topic]
        if rows is None:
            rows = wire_format.stacked(batch, len(batch[0]))
            stamps = wire_format.row_stamps(rows) if rows is not None else None
        if rows is not None and self.guard.accept_all(topic, stamps):
            kept(batch, rows)
            return
        accepted = [data for data in batch if self.guard.accept(topic, stamp_ns(data))]
        if accepted:
            kept(accepted, wire_format.stacked(accepted, len(accepted[0])))

    def on_parameter_event(self, event: ParameterEvent) -> None:
        if event.node.rsplit("/", 1)[-1] != contract.NODE_NAMES["controller"]:
            return
        changes = {p.name.removeprefix("reference."): parameter_value_to_python(p.value)
                   for p in event.changed_parameters if p.name.startswith("reference.")}
        if changes:
            self.reference_changes.append((self.log.last_stamp() * 1e-9, changes))

    def on_log(self, record: Log) -> None:
        if record.level >= Log.ERROR and record.name in contract.NODE_NAMES.values():
            print(f"wire-sim: {record.name}: {record.msg}", file=sys.stderr, flush=True)

    def drain(self) -> None:
        self.pump.dispatch()

    def on_states(self, batch: list, rows) -> None:
        now = time.monotonic()
        self.first_wall = self.first_wall or now
        self.last_wall = now
        columns, shaped = self.state_codec.unpack_rows(rows) if rows is not None else (None, None)
        if shaped is not None and shaped.all():
            self.log.add_states(wire_format.row_stamps(rows), columns[2:])
        else:
            for data in batch:
                self.log.add_state(*wire_format.decode_joint_state(data, JOINT_NAMES, contract.STATE_SHAPE))
        self.tally.states += len(batch)

    def on_commands(self, batch: list, rows) -> None:
        law = wire_format.decode_command(batch[0])[3]
        columns, shaped = wire_format.command_codec(law).unpack_rows(rows) if rows is not None else (None, None)
        if shaped is not None and shaped.all():   # one law's commands: as columns
            stamps = wire_format.row_stamps(rows)
            self.log.add_commands(stamps, columns[3], columns[2], law)
            self.tally.commands_batch(stamps.tolist())
            return
        decoded = [wire_format.decode_command(data) for data in batch]
        for stamp, command, reference, name, _, _ in decoded:
            self.log.add_command(stamp, reference, command, name)
        self.tally.commands_batch([fields[0] for fields in decoded])

    def on_pwms(self, batch: list, rows) -> None:
        columns, shaped = wire_format.PWM.unpack_rows(rows) if rows is not None else (None, None)
        if shaped is not None and shaped.all():
            stamps, duties, signs, sampled = wire_format.row_stamps(rows), columns[3], columns[4], columns[6]
        else:
            fields = [wire_format.decode_pwm(data) for data in batch]
            stamps, duties, signs, sampled = (np.array([row[i] for row in fields]) for i in (0, 2, 3, 5))
        self.log.add_pwms(stamps, duties, signs)
        self.tally.pwm_batch(stamps, sampled.astype(bool))

    def outside_subscribers(self) -> dict:
        """{node (reliability): [lockstep topics]} of the subscribers seen so far (``look_around``)
        that are not part of the run (undeclared observers, in any process): a reliable one that
        falls behind holds the loop back."""
        self.look_around()
        return {name: sorted(topics) for name, topics in self.outside.items()}

    def look_around(self) -> None:
        """Note the subscribers on the lockstep topics that are not part of the run."""
        found = self.outside
        for topic in LOCKSTEP_TOPICS:
            for endpoint in self.get_subscriptions_info_by_topic(topic):
                name = endpoint.node_name
                if name not in RUN_NODES and not name.startswith("_"):
                    # discovery tells a remote reader's reliability, not its history
                    kind = ("reliable" if endpoint.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                            else "best-effort")
                    found.setdefault(f"{endpoint.node_namespace.rstrip('/')}/{name} ({kind})", set()).add(topic)

    def on_status(self, message: ControllerStatus):
        self.status = message
        self.compute_times.append((contract.nanoseconds(message.header.stamp) * 1e-9, message.compute_time_mean))

    def commands_owed(self) -> bool:
        """Samples still await their command and the bridge's watchdog never answered one: the
        commands are on their way from a live controller (a starved one can be seconds late)."""
        return bool(self.tally.awaiting_command) and not self.watchdog_tripped

    def on_diagnostics(self, message: DiagnosticArray):
        for status in message.status:
            self.diagnostics[status.name] = {value.key: value.value for value in status.values}
            if status.name == contract.NODE_NAMES["bridge"]:
                self.watchdog_tripped |= self.diagnostics[status.name].get("fault") == "True"

    def show(self, dashboard) -> None:
        """Send the ticks not shown yet (and the compute times) to the dashboard."""
        from .dashboard import ticks_from_log
        if len(self.log) > self.shown:
            ticks = ticks_from_log(self.log, self.shown, last=self.held)
            dashboard.send(ticks)
            self.held = (ticks.reference[-1], ticks.command[-1], ticks.laws[-1])
            self.shown = len(self.log)
        dashboard.compute_time(*zip(*self.compute_times) if self.compute_times else ((), ()))
        self.compute_times = []

    def law_per_tick(self) -> list[str]:
        """The law in charge at each tick (the one that answered the last sample)."""
        return self.log.law_per_tick()

    def trace(self) -> Trace:
        return self.log.trace()

    def wall_seconds(self) -> float:
        return (self.last_wall - self.first_wall) if self.first_wall else 0.0
