"""The ceiling of the graph in separate processes: what its nodes send, with nothing computed.

    python bench/raw_graph_chain.py ROLE [--ticks N]   (ROLE: plant | bridge | controller | observer)

Per tick the graph's six lockstep messages as its nodes publish them (CDR bytes, pd's, from
``inprocess_chain.graph_payloads``), over the graph's topics and QoS: the plant publishes /clock and
its state and waits for the PWM; the bridge answers the state with an ADC sample and a measurement,
and the command with the PWM; the controller answers the measurement with a command; the observer
(the run monitor's process) takes all six. Each process takes raw on one rcl wait set, as the
nodes' pump does, with rclpy's take_message (bare rclpy: the nodes take with wire_graph.rcl_take),
and the bridge and the controller also hold a /clock reader, outside that wait set, emptied every
SERVICE_PERIOD of wall time (the nodes decode its last message then, before they serve parameters). loop_rate.py starts the four processes; the plant prints the
ticks/s as JSON.
"""

import argparse
import json
import time

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand, AdcSample, PwmCommand

from wire_graph import contract
from wire_graph.contract import LOCKSTEP_QOS
from wire_graph.runtime import SERVICE_PERIOD

from inprocess_chain import graph_payloads, rclpy_take_all

TOPICS = (contract.CLOCK, contract.JOINT_STATES, contract.ADC, contract.MEASURED_JOINT_STATES, contract.COMMAND,
          contract.PWM)
TYPES = (Clock, JointState, AdcSample, JointState, ActuatorCommand, PwmCommand)
# role -> (topics read, {topic read: topics published in answer})
ROLES = {"plant": ((5,), {}), "bridge": ((1, 4, 0), {1: (2, 3), 4: (5,)}), "controller": ((3, 0), {3: (4,)}),
         "observer": ((0, 1, 2, 3, 4, 5), {})}
OUTPUTS = {"plant": (0, 1), "bridge": (2, 3, 5), "controller": (4,), "observer": ()}
READERS = {0: 3, 1: 2, 2: 1, 3: 2, 4: 2, 5: 2}   # subscribers per topic: the readers, the observer


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("role", choices=ROLES)
    parser.add_argument("--ticks", type=int, default=5000)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node(f"bench_graph_chain_{args.role}")
    inputs, answers = ROLES[args.role]
    subscriptions = [(index, node.create_subscription(TYPES[index], TOPICS[index], lambda _m: None, LOCKSTEP_QOS,
                                                      raw=True)) for index in inputs]
    publishers = {index: node.create_publisher(TYPES[index], TOPICS[index], LOCKSTEP_QOS)
                  for index in OUTPUTS[args.role]}
    payloads = [graph_payloads(tick) for tick in range(args.ticks)]
    while (any(publisher.get_subscription_count() < READERS[index] for index, publisher in publishers.items())
           or any(subscription.get_publisher_count() < 1 for _, subscription in subscriptions)):
        time.sleep(0.01)
    clocks = [subscription for index, subscription in subscriptions if index == 0 and args.role != "observer"]
    subscriptions = [(index, subscription) for index, subscription in subscriptions if subscription not in clocks]
    wait_set = _rclpy.WaitSet(len(subscriptions), 0, 0, 0, 0, 0, node.context.handle)
    counts = [0] * len(TOPICS)
    next_clock = 0.0

    def receive() -> list:
        """[(topic index, message)] of every message pending, after waiting for one (and the /clock
        reader emptied, every SERVICE_PERIOD)."""
        nonlocal next_clock
        if clocks and time.monotonic() >= next_clock:
            rclpy_take_all(clocks[0], False)
            next_clock = time.monotonic() + SERVICE_PERIOD
        while True:
            taken = [(index, data) for index, subscription in subscriptions
                     for data in rclpy_take_all(subscription, False)]
            if taken:
                return taken
            wait_set.clear_entities()
            for _, subscription in subscriptions:
                wait_set.add_subscription(subscription.handle)
            wait_set.wait(1_000_000_000)

    if args.role == "plant":
        time.sleep(0.5)                          # every process matched: the observer too
        start = time.perf_counter()
        for tick in range(args.ticks):
            publishers[0].handle.publish_raw(payloads[tick][0])
            publishers[1].handle.publish_raw(payloads[tick][1])
            while not any(index == 5 for index, _ in receive()):
                pass
        rate = args.ticks / (time.perf_counter() - start)
        print(json.dumps({"ticks_per_s": rate}), flush=True)
        time.sleep(0.5)
    else:
        expected = {"observer": args.ticks * len(TOPICS), "bridge": 2 * args.ticks, "controller": args.ticks}
        while sum(counts) < expected[args.role]:
            for index, _ in receive():
                counts[index] += 1
                tick = counts[index] - 1
                for out in answers.get(index, ()):
                    publishers[out].handle.publish_raw(payloads[tick][out])
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
