"""wire_recorder node: records every topic of the graph to a bag (rosbag2 layout, MCAP).

A lockstep observer, in its own process or composed with the graph (``drain``): it subscribes to the six lockstep topics (the nodes wait for it before
tick 0) and to controller/status, /diagnostics and /parameter_events, writes each message as
received (serialized), and counts what it received against the publishers' sequence numbers.
It stops by itself once it has every message of ``expected_ticks`` ticks, or on SIGINT/SIGTERM;
either way the bag is closed and complete.
"""

import json
import sys

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events, QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand, AdcSample, ControllerStatus, PwmCommand

from wire_core.validation import ConfigError
from wire_graph import contract, diagnostics, wire_format
from wire_graph.parameters import refuse
from wire_graph.pump import SubscriptionPump
from wire_graph.tally import LockstepTally

from .bagfile import BackgroundBagWriter, stamp_ns

STATUS_QOS = QoSProfile(depth=10)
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


class Recorder(Node):
    NODE_NAME = "wire_recorder"

    def __init__(self):
        super().__init__(self.NODE_NAME)
        path = self.declare_parameter("bag", "").value
        if not path:
            raise ConfigError("bag: a bag path is required")
        self.expected_ticks = self.declare_parameter("expected_ticks", 0).value
        description = json.loads(self.declare_parameter("run_description", "{}").value or "{}")
        self.bag = BackgroundBagWriter(path, description)
        self.tally = LockstepTally()
        self.clock_ns = 0
        self.received, self.lost, self.next_sequence = {}, {}, {}
        for topic, message_type, qos in TOPICS:
            resolved = self.resolve_topic_name(topic)
            self.bag.add_topic(resolved, type_name(message_type), qos)
            self.received[resolved], self.lost[resolved], self.next_sequence[resolved] = 0, 0, 1
            self.create_subscription(message_type, topic, self.recorder_for(resolved, message_type), qos, raw=True)
        self.pump = SubscriptionPump(self.context, self.subscriptions, with_info=True)

    def drain(self) -> None:
        """Write every message pending (in a composed graph, between two batches of ticks)."""
        self.pump.dispatch()

    def recorder_for(self, topic: str, message_type):
        single_publisher = topic not in (diagnostics.TOPIC, "/parameter_events")
        # parameter events carry their node's clock (the plant's is the wall clock): log them at
        # the simulated time of the last /clock instead
        on_sim_clock = topic != "/parameter_events"

        def record(data: bytes, info: dict):
            time = stamp_ns(data) if on_sim_clock else self.clock_ns
            if topic == "/clock":
                self.clock_ns = time
            self.bag.write(topic, data, time)
            self.received[topic] += 1
            sequence = info.get("publication_sequence_number")
            if single_publisher and sequence:
                self.lost[topic] += max(0, sequence - self.next_sequence[topic])
                self.next_sequence[topic] = sequence + 1
            if topic == "/clock":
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

    def close(self) -> None:
        self.bag.close({"received": json.dumps(self.received, sort_keys=True),
                        "lost": json.dumps(self.lost, sort_keys=True)})
        lost = {topic: count for topic, count in self.lost.items() if count}
        self.get_logger().info(f"bag {self.bag.directory}: {sum(self.received.values())} messages, "
                               f"lost {sum(lost.values())} {lost or ''}")


def main(argv=None):
    rclpy.init(args=sys.argv if argv is None else argv)
    recorder = None
    try:
        try:
            recorder = Recorder()
        except ConfigError as error:
            refuse(Recorder.NODE_NAME, error)
        expected = recorder.expected_ticks
        while rclpy.ok() and not (expected and recorder.tally.complete(expected)):
            recorder.pump.pump(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if recorder is not None:
            recorder.close()
            recorder.destroy_node()
        rclpy.try_shutdown()
