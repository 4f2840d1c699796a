"""A deliberately slow, undeclared observer: subscribes to every lockstep topic (reliable, keep all)
and sleeps in each callback. The messages are taken as their bytes (raw) by the project's lean
receive loop (no executor): the subscriber's own cost per message is then small beside its sleep.
Runs until SIGINT/SIGTERM; prints how many messages it took.

    python tests/slow_subscriber.py SECONDS_PER_MESSAGE
"""

import sys
import time

import rclpy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand, AdcSample, PwmCommand

from wire_graph import contract
from wire_graph.pump import SubscriptionPump
from wire_graph.runtime import stop_on_signals

TOPICS = {contract.CLOCK: Clock, contract.JOINT_STATES: JointState, contract.ADC: AdcSample,
          contract.MEASURED_JOINT_STATES: JointState, contract.COMMAND: ActuatorCommand, contract.PWM: PwmCommand}


def main():
    pause = float(sys.argv[1])
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)   # a signal only sets a flag: one raised inside
    stopped = []                                                  # rclpy's C++ is a traceback, not a stop
    node = rclpy.create_node("slow_subscriber")
    taken = []

    def slow(_message):
        taken.append(1)
        time.sleep(pause)
    for topic, message_type in TOPICS.items():
        node.create_subscription(message_type, topic, slow, contract.LOCKSTEP_QOS, raw=True)
    pump = SubscriptionPump(node.context, node.subscriptions)
    with stop_on_signals(lambda: stopped.append(True)):
        print("subscribed", flush=True)
        while not stopped:
            pump.pump(timeout_sec=0.05)
    print(f"taken {len(taken)}", flush=True)


if __name__ == "__main__":
    main()
