"""wire_plant node: integrates the actuator and owns simulated time.

Publishes /clock and the true state (wire/joint_states) at t_k, then waits for the
DSP output belonging to t_k (dsp/pwm) before integrating to t_k+1: a lockstep loop
whose samples do not depend on the machine's speed. ``real_time_factor`` > 0 paces
the loop to the wall clock for a person watching.
"""

import time

from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from wire_interfaces.msg import PwmCommand

from wire_core.plant import PlantParameters, WirePlant
from wire_core.simulation import JOINT_NAMES, joint_state
from wire_core.validation import non_negative, positive
from wire_graph import contract
from wire_graph.parameters import declare_config
from wire_graph.runtime import LockstepNode, run


class WirePlantNode(LockstepNode):
    NODE_NAME = contract.NODE_NAMES["plant"]

    def __init__(self):
        super().__init__(self.NODE_NAME)
        params = declare_config(self, PlantParameters.identified())
        tick = positive("tick", self.declare_parameter("tick", 200e-6).value)
        duration = non_negative("duration", self.declare_parameter("duration", 4.0).value)
        self.real_time_factor = non_negative("real_time_factor",
                                             self.declare_parameter("real_time_factor", 0.0).value)
        self.plant = WirePlant(params, tick=tick)
        self.tick_ns = round(tick * 1e9)
        self.total_ticks = round(duration / tick)  # 0: run until stopped
        self.clock_publisher = self.create_publisher(Clock, contract.CLOCK, contract.LOCKSTEP_QOS)
        self.state_publisher = self.create_publisher(JointState, contract.JOINT_STATES, contract.LOCKSTEP_QOS)
        self.pwm_subscription = self.create_subscription(PwmCommand, contract.PWM, self.on_pwm,
                                                         contract.LOCKSTEP_QOS)
        self.clock_message = Clock()
        self.state_message = JointState(name=list(JOINT_NAMES))
        self.wall_start = None

    def required_peers(self):
        return [(self.state_publisher, 1 + self.observers), (self.clock_publisher, self.observers),
                (self.pwm_subscription, 1)]

    def start(self):
        self.wall_start = time.monotonic()
        self.publish_state()

    def publish_state(self):
        """/clock and the joint state at t_k."""
        now_ns = self.plant.ticks * self.tick_ns
        if self.real_time_factor > 0.0:
            delay = self.wall_start + now_ns * 1e-9 / self.real_time_factor - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
        stamp = contract.stamp(now_ns)
        self.clock_message.clock = stamp
        self.clock_publisher.publish(self.clock_message)
        message = self.state_message
        message.header.stamp = stamp
        message.position, message.velocity, message.effort = (list(v) for v in joint_state(self.plant))
        self.state_publisher.publish(message)

    def on_pwm(self, message: PwmCommand):
        if contract.nanoseconds(message.header.stamp) != self.plant.ticks * self.tick_ns:
            self.get_logger().warning("dsp/pwm for another tick ignored")
            return
        command = message.duty if message.sign else -message.duty
        self.plant.step(command, delay=message.delay)
        if self.total_ticks and self.plant.ticks >= self.total_ticks:
            for publisher in (self.clock_publisher, self.state_publisher):
                publisher.wait_for_all_acked(Duration(seconds=5.0))
            self.get_logger().info(f"run complete: {self.plant.ticks} ticks")
            self.finished = True
        else:
            self.publish_state()


def main(argv=None):
    run(WirePlantNode, argv)
