"""wire_recorder node: records every topic of the graph to a bag (rosbag2 layout, MCAP).

A lockstep observer, in its own process or composed with the graph (``drain``): it subscribes to the six lockstep topics (the nodes wait for it before
tick 0) and to controller/status, /diagnostics and /parameter_events, writes each message as
received (serialized; the bag writer writes them in log-time order, ``bagfile.REORDER_WINDOW``), and counts what it received against the publishers' sequence numbers.
The bag is split as ``ros2 bag record`` splits it (``max_bag_size`` bytes, ``max_bag_duration`` s;
0: one file): NAME_0.mcap, NAME_1.mcap, ... in one metadata.yaml, rewritten at each split.
It stops by itself once it has every message of ``expected_ticks`` ticks, or on SIGINT/SIGTERM;
either way the bag is closed and complete. Should the graph end before every message of those
ticks came (its nodes gone, what they sent and nobody received lost with them), it stops too,
closes the bag with what came, and exits with status GRAPH_ENDED (3) and one line saying how many
ticks came (``wire-sim run --processes`` takes it for the end of a run it stopped itself). Messages
of another graph on the same domain (or of a replay) on the lockstep topics are never written (``StampGuard``): the first is named in the log and
in metadata.yaml's ``custom_data.foreign``, and the bag keeps this run's messages, tick-complete.

A parameter event is logged at the tick from whose integration on its change applies: the
stamp of the last /clock published before it (by their source timestamps; the plant changes its
parameters between publishing tick k and integrating it), so that a replay can apply it there.
"""

from collections import deque
import json
import sys

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, ParameterEvent
import rclpy
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events, QoSProfile
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand, AdcSample, ControllerStatus, PwmCommand

from wire_core.validation import ConfigError, bag_duration, bag_size
from wire_graph import contract, diagnostics, wire_format
from wire_graph.parameters import OneLineRefusals, refuse
from wire_graph.pump import OBSERVER_GATHER, SubscriptionPump
from wire_graph.runtime import stop_on_signals
from wire_graph.tally import LockstepTally, StampGuard

from .bagfile import EVENT_TIMES, EVENT_TIMES_KEY, REORDER_WINDOW, BackgroundBagWriter, stamp_ns

GRAPH_ENDED = 3   # exit status: every publisher gone before the messages of expected_ticks came
STATUS_QOS = QoSProfile(depth=10)
# /clock stamps kept with their source timestamps to place parameter events: 10,000 ticks (2 s
# simulated), far more than a lockstep observer can fall behind the plant
CLOCK_HISTORY = 10_000
# ns: a status, diagnostics or parameter event of this run is stamped within this of the last /clock
# (every node runs on simulated time); another graph's, on its own timeline, is not recorded. Half
# the writer's window: a message accepted is then never more than REORDER_WINDOW behind the newest
# written (the last /clock, or a lockstep message of a few ticks after it), so the bag is in log-time order
SHARED_WINDOW = REORDER_WINDOW // 2
TOPICS = [(contract.CLOCK, Clock, contract.LOCKSTEP_QOS),
          (contract.JOINT_STATES, JointState, contract.LOCKSTEP_QOS),
          (contract.ADC, AdcSample, contract.LOCKSTEP_QOS),
          (contract.MEASURED_JOINT_STATES, JointState, contract.LOCKSTEP_QOS),
          (contract.COMMAND, ActuatorCommand, contract.LOCKSTEP_QOS),
          (contract.PWM, PwmCommand, contract.LOCKSTEP_QOS),
          ("controller/status", ControllerStatus, STATUS_QOS),
          (diagnostics.TOPIC, DiagnosticArray, STATUS_QOS),
          ("/parameter_events", ParameterEvent, qos_profile_parameter_events)]


def type_name(message_type) -> str:
    module = message_type.__module__.split(".")[0]
    return f"{module}/msg/{message_type.__name__}"


class Recorder(OneLineRefusals, Node):
    NODE_NAME = "wire_recorder"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        path = self.declare_parameter("bag", "").value
        if not path:
            raise ConfigError("bag: a bag path is required")
        self.expected_ticks = self.declare_parameter("expected_ticks", 0).value
        tick = self.declare_parameter("tick", 200e-6).value
        self.guard = StampGuard({self.resolve_topic_name(topic) for topic in contract.EVERY_TICK}, round(tick * 1e9))
        lockstep = {self.resolve_topic_name(topic) for topic, _, qos in TOPICS if qos is contract.LOCKSTEP_QOS}
        description = json.loads(self.declare_parameter("run_description", "{}").value or "{}")
        anything = ParameterDescriptor(dynamic_typing=True)   # any value reaches the rule, refused in its words
        split = {name: rule(name, self.declare_parameter(name, 0, anything).value)
                 for name, rule in (("max_bag_size", bag_size), ("max_bag_duration", bag_duration))}
        self.bag = BackgroundBagWriter(path, {**description, EVENT_TIMES_KEY: EVENT_TIMES}, **split)
        self.tally = LockstepTally()
        self.clocks = deque(maxlen=CLOCK_HISTORY)   # (source timestamp, stamp) of the last /clock messages
        self.pending_events = []                    # (source timestamp, data) published after the last /clock
        self.received, self.lost, self.next_sequence = {}, {}, {}
        batches = {}
        self.lockstep_subscriptions = []
        for topic, message_type, qos in TOPICS:
            resolved = self.resolve_topic_name(topic)
            self.bag.add_topic(resolved, type_name(message_type), qos)
            self.received[resolved], self.lost[resolved], self.next_sequence[resolved] = 0, 0, 1
            record = self.recorder_for(resolved, resolved in lockstep)
            subscription = self.create_subscription(message_type, topic, record, qos, raw=True)
            if resolved in lockstep:
                self.lockstep_subscriptions.append(subscription)
                batches[subscription] = lambda messages, sources, sequences, topic=resolved, record=record: (
                    self.record_batch(topic, messages, sources, sequences, record))
        self.pump = SubscriptionPump(self.context, self.subscriptions, with_info=True, batches=batches,
                                     gather=OBSERVER_GATHER)
        # observer(topic, messages, rows, stamps) of each lockstep batch taken (a monitor in this process;
        # ``rows``, ``stamps``: wire_format.stacked and row_stamps of them, or None)
        self.observer = None

    def graph_gone(self) -> bool:
        """The graph this recorder heard has ended: ticks came, and no lockstep topic has a
        publisher left."""
        return self.tally.clocks > 0 and not any(subscription.get_publisher_count()
                                                 for subscription in self.lockstep_subscriptions)

    def drain(self) -> None:
        """Write every message pending (in a composed graph, between two batches of ticks)."""
        self.pump.dispatch()

    def recorder_for(self, topic: str, lockstep: bool):
        single_publisher = topic not in (diagnostics.TOPIC, "/parameter_events")

        def record(data: bytes, info: dict):
            refused = self.guard.refused
            if not (self.guard.accept(topic, stamp_ns(data)) if lockstep else self.on_timeline(topic, data)):
                if refused == 0 and self.guard.refused == 1:   # the first of another graph's messages
                    self.get_logger().error(f"{self.guard.foreign}: not recorded")
                return
            if topic == "/parameter_events":
                self.parameter_event(data, info["source_timestamp"])
            else:
                self.bag.write(topic, data, stamp_ns(data))
            self.received[topic] += 1
            sequence = info.get("publication_sequence_number")
            if single_publisher and sequence:
                self.lost[topic] += max(0, sequence - self.next_sequence[topic])
                self.next_sequence[topic] = sequence + 1
            if topic == "/clock":
                self.clock(info["source_timestamp"], stamp_ns(data))
                self.tally.clock()
            elif topic.endswith(contract.MEASURED_JOINT_STATES):
                self.tally.measurement()
            elif topic.endswith(contract.ADC):
                self.tally.adc()
            elif topic.endswith(contract.JOINT_STATES):
                self.tally.state()
            elif topic.endswith(contract.COMMAND):
                self.tally.command(stamp_ns(data))
            elif topic.endswith(contract.PWM):
                self.tally.pwm(stamp_ns(data), wire_format.decode_pwm(data)[5])
        return record

    def record_batch(self, topic: str, messages: list, sources: list, sequences: list, record) -> None:
        """The messages of one lockstep topic taken at once, with their source timestamps and
        publication sequence numbers: when every stamp follows the topic's rule
        (``StampGuard.accept_all``), written and counted together; else each through ``record``, as
        it came."""
        rows = wire_format.stacked(messages, len(messages[0]))
        stamps = wire_format.row_stamps(rows) if rows is not None else None
        if self.observer is not None:
            self.observer(topic, messages, rows, stamps)
        if stamps is None or not self.guard.accept_all(topic, stamps):
            for data, source, sequence in zip(messages, sources, sequences):
                record(data, {"source_timestamp": source, "publication_sequence_number": sequence})
            return
        stamp_list = stamps.tolist()
        self.bag.write_many(topic, messages, stamp_list)
        count = len(messages)
        self.received[topic] += count
        first, last = sequences[0], sequences[-1]
        if first and last:   # one publisher's increasing numbers: the gaps before and inside the batch
            self.lost[topic] += max(0, first - self.next_sequence[topic]) + (last - first + 1 - count)
            self.next_sequence[topic] = last + 1
        if topic == "/clock":
            if self.pending_events:
                for source, stamp in zip(sources, stamp_list):
                    self.clock(source, stamp)
            else:
                self.clocks.extend(zip(sources, stamp_list))
            self.tally.clocks += count
        elif topic.endswith(contract.MEASURED_JOINT_STATES):
            self.tally.measurements += count
        elif topic.endswith(contract.ADC):
            self.tally.adc_samples += count
        elif topic.endswith(contract.JOINT_STATES):
            self.tally.states += count
        elif topic.endswith(contract.COMMAND):
            self.tally.commands_batch(stamp_list)
        elif topic.endswith(contract.PWM):
            columns, shaped = wire_format.PWM.unpack_rows(rows)
            sampled = (columns[6] if shaped.all() else
                       np.array([wire_format.decode_pwm(data)[5] for data in messages])).astype(bool)
            self.tally.pwm_batch(stamps, sampled)

    def on_timeline(self, topic: str, data: bytes) -> bool:
        """A message of a topic every node publishes on (status, diagnostics, parameter events) on
        this run's simulated time: within SHARED_WINDOW of the last /clock; else another graph's
        (counted in the guard), but for a parameter event that only declares parameters: a node
        declares use_sim_time before its clock follows /clock, so that event is stamped on the wall
        clock (rclpy's Node), and a node started during the run (a parameter client) sends one.
        It is no change and no other graph, and it is left out: its stamp would break the bag's
        order on the messages' own time."""
        stamp = stamp_ns(data)
        now = self.clocks[-1][1] if self.clocks else 0
        if abs(stamp - now) <= SHARED_WINDOW:
            return True
        if topic == "/parameter_events" and declarations_only(data):
            return False
        if self.guard.foreign is None:
            self.guard.foreign = (f"{topic} carried a message stamped {stamp * 1e-9:.4f} s where this run is at "
                                  f"{now * 1e-9:.4f} s: another graph publishes on this ROS_DOMAIN_ID")
        self.guard.refused += 1
        return False

    def clock(self, published: int, stamp: int) -> None:
        """A /clock published at ``published`` (ns, wall clock): the pending events published
        before it are placed at the previous tick."""
        previous = self.clocks[-1][1] if self.clocks else 0
        self.clocks.append((published, stamp))
        later = []
        for source, data in self.pending_events:
            if source < published:
                self.bag.write("/parameter_events", data, previous)
            else:
                later.append((source, data))
        self.pending_events = later

    def parameter_event(self, data: bytes, published: int) -> None:
        """Log at the stamp of the last /clock published before the event (0 before the first);
        if no /clock published after it has arrived yet, once one has."""
        if not self.clocks or self.clocks[-1][0] <= published:
            self.pending_events.append((published, data))
            return
        earlier = [stamp for source, stamp in self.clocks if source <= published]
        self.bag.write("/parameter_events", data, earlier[-1] if earlier else self.clocks[0][1])

    def close(self) -> None:
        """Take what was delivered and not yet written (a run that a node's refusal stopped between
        two drains leaves this run's last messages in the readers), then close the bag."""
        if self.context.ok():
            self.drain()
        for _, data in self.pending_events:
            self.bag.write("/parameter_events", data, self.clocks[-1][1] if self.clocks else 0)
        self.pending_events = []
        self.bag.close({"received": json.dumps(self.received, sort_keys=True),
                        "lost": json.dumps(self.lost, sort_keys=True),
                        **({"foreign": json.dumps({"refused": self.guard.refused, "first": self.guard.foreign})}
                           if self.guard.foreign else {})})
        lost = {topic: count for topic, count in self.lost.items() if count}
        self.get_logger().info(f"bag {self.bag.directory}: {sum(self.received.values())} messages, "
                               f"lost {sum(lost.values())} {lost or ''}")


def declarations_only(data: bytes) -> bool:
    """Whether a ParameterEvent (CDR) only declares parameters: none changed, none deleted."""
    from rclpy.serialization import deserialize_message
    event = deserialize_message(data, ParameterEvent)
    return not event.changed_parameters and not event.deleted_parameters


def main(argv=None):
    recorder = None
    stopped = False

    def stop():
        nonlocal stopped
        stopped = True

    with stop_on_signals(stop, ignore_after=True):   # a signal ends the loop: no KeyboardInterrupt inside a take,
        # the close or the exit
        rclpy.init(args=sys.argv if argv is None else argv, signal_handler_options=SignalHandlerOptions.NO)
        try:
            try:
                recorder = Recorder()
            except ConfigError as error:
                refuse(Recorder.NODE_NAME, error)
            expected = recorder.expected_ticks
            while not stopped and not (expected and recorder.tally.complete(expected)):
                if not recorder.pump.pump(timeout_sec=0.1) and expected and recorder.graph_gone():
                    break
        finally:
            if recorder is not None:
                recorder.close()
                recorder.destroy_node()
            rclpy.try_shutdown()
        if not stopped and expected and not recorder.tally.complete(expected):
            print(f"{Recorder.NODE_NAME}: the graph ended with {recorder.tally.clocks} of {expected} ticks received "
                  f"(every lockstep publisher gone); the bag {recorder.bag.directory} holds what came", file=sys.stderr,
                  flush=True)
            sys.exit(GRAPH_ENDED)
