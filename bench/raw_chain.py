"""The ceiling of a 3-process lockstep loop in rclpy: the graph's four hops with nothing else.

    python bench/raw_chain.py ROLE [--ticks N] [--observers K]   (ROLE: plant | bridge | controller | observer)

plant -> bridge -> controller -> bridge -> plant, one message per hop, the graph's own message
types (JointState, JointState, ActuatorCommand, PwmCommand) and QoS (reliable, keep-all), each
process blocking on one rcl wait set and taking with take_message: no executor, no model, no
side topics. ``observer`` subscribes to all four topics (as the recorder does). loop_rate.py
starts the processes; the plant prints the ticks/s as JSON.
"""

import argparse
import json
import time

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand, PwmCommand

from wire_graph.contract import LOCKSTEP_QOS

TOPICS = ("bench/state", "bench/measured", "bench/command", "bench/pwm")
TYPES = (JointState, JointState, ActuatorCommand, PwmCommand)
ROUTES = {"plant": ((3,), (0,)), "bridge": ((0, 2), (1, 3)), "controller": ((1,), (2,)),
          "observer": ((0, 1, 2, 3), ())}
STOP = 2 ** 31 - 1   # header.stamp.sec of the message that ends the run


def message(index: int):
    m = TYPES[index]()
    if index < 2:
        m.name, m.position, m.velocity, m.effort = ["motor", "load"], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
    return m


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("role", choices=ROUTES)
    parser.add_argument("--ticks", type=int, default=5000)
    parser.add_argument("--observers", type=int, default=0, help="observer processes every publisher waits for")
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node(f"bench_chain_{args.role}")
    inputs, outputs = ROUTES[args.role]
    subscriptions = [node.create_subscription(TYPES[i], TOPICS[i], lambda m: None, LOCKSTEP_QOS) for i in inputs]
    publishers = {i: node.create_publisher(TYPES[i], TOPICS[i], LOCKSTEP_QOS) for i in outputs}
    messages = {i: message(i) for i in outputs}
    while (any(p.get_subscription_count() < 1 + args.observers for p in publishers.values())
           or any(s.get_publisher_count() < 1 for s in subscriptions)):
        time.sleep(0.01)
    wait_set = _rclpy.WaitSet(len(subscriptions), 0, 0, 0, 0, 0, node.context.handle)

    def receive():
        while True:
            for k, subscription in enumerate(subscriptions):
                taken = subscription.handle.take_message(subscription.msg_type, False)
                if taken is not None:
                    return inputs[k], taken[0]
            wait_set.clear_entities()
            for subscription in subscriptions:
                wait_set.add_subscription(subscription.handle)
            wait_set.wait(1_000_000_000)

    def publish(index, stamp_sec, stamp_nanosec):
        m = messages[index]
        m.header.stamp.sec, m.header.stamp.nanosec = stamp_sec, stamp_nanosec
        publishers[index].publish(m)

    if args.role == "plant":
        time.sleep(0.5)                          # every process matched: the observer too
        start = time.perf_counter()
        for tick in range(args.ticks):
            publish(0, 0, tick)
            while receive()[1].header.stamp.nanosec != tick:
                pass
        rate = args.ticks / (time.perf_counter() - start)
        publish(0, STOP, 0)
        print(json.dumps({"ticks_per_s": rate}), flush=True)
        time.sleep(0.2)
    else:
        while True:
            index, m = receive()
            for out in {0: (1,), 2: (3,), 1: (2,)}.get(index, ()):
                if out in outputs:
                    publish(out, m.header.stamp.sec, m.header.stamp.nanosec)
            if m.header.stamp.sec == STOP:
                break
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
