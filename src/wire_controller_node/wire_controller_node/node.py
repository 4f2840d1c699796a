"""wire_controller node: runs the active control law on each DSP sample.

Subscribes to the DSP's measurement (dsp/measured_joint_states, SI units), evaluates the
reference at the sample instant, runs the law loaded from ``<controllers_dir>/<law>.yaml``
and publishes the saturated command (controller/command) stamped with the same instant.
"""

from pathlib import Path

from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand

from wire_core.controller import Controller
from wire_core.laws import Measurement, load_law_file
from wire_core.reference import Reference
from wire_core.validation import ConfigError
from wire_graph import contract
from wire_graph.parameters import declare_config
from wire_graph.runtime import LockstepNode, run


class WireControllerNode(LockstepNode):
    NODE_NAME = contract.NODE_NAMES["controller"]

    def __init__(self):
        super().__init__(self.NODE_NAME)
        law_name = self.declare_parameter("law", "pd").value
        directory = Path(self.declare_parameter("controllers_dir", "config/controllers").value)
        reference = declare_config(self, Reference(), "reference.")
        path = directory / f"{law_name}.yaml"
        if not path.is_file():
            raise ConfigError(f"law: no coefficient file {path} for law {law_name!r}")
        self.controller = Controller(load_law_file(path), reference)
        self.command_publisher = self.create_publisher(ActuatorCommand, contract.COMMAND, contract.LOCKSTEP_QOS)
        self.measurement_subscription = None
        self.command_message = ActuatorCommand()

    def required_peers(self):
        return [(self.command_publisher, 1 + self.observers)]

    def start(self):
        self.measurement_subscription = self.create_subscription(
            JointState, contract.MEASURED_JOINT_STATES, self.on_measurement, contract.LOCKSTEP_QOS)

    def on_measurement(self, message: JointState):
        now = contract.nanoseconds(message.header.stamp) * 1e-9
        output = self.controller.sample(now, Measurement(message.position[0], message.position[1]))
        reply = self.command_message
        reply.header.stamp = message.header.stamp
        reply.command, reply.reference = output.command, output.reference
        self.command_publisher.publish(reply)


def main(argv=None):
    run(WireControllerNode, argv)
