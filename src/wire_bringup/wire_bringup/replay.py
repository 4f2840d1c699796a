"""Republishing a bag on a DDS domain with its original timing (``/clock`` comes from the bag)."""

import importlib
import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions

from wire_graph import contract

from wire_recorder_node.bagfile import read_messages

LOCKSTEP_TOPICS = {"/" + name.lstrip("/") for name in (contract.CLOCK, contract.JOINT_STATES, contract.ADC,
                                                        contract.MEASURED_JOINT_STATES, contract.COMMAND, contract.PWM)}
DISCOVERY_WAIT = 5.0  # s to wait for subscribers before the first message


def message_class(type_name: str):
    package, _, name = type_name.partition("/msg/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def replay_bag(bag, topics: dict, domain_id: int, rate: float, loop: bool) -> int:
    """Publish every message of ``topics`` ({topic: type}) at log time / rate; return how many."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("wire_replay", context=context)
        publishers = {topic: node.create_publisher(message_class(type_name), topic,
                                                   contract.LOCKSTEP_QOS if topic in LOCKSTEP_TOPICS
                                                   else QoSProfile(depth=100))
                      for topic, type_name in topics.items()}
        deadline = time.monotonic() + DISCOVERY_WAIT
        while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in publishers.values()):
            time.sleep(0.05)
        count = 0
        while True:
            start_wall, start_log = time.monotonic(), None
            for topic, _, log_time, data in read_messages(bag, topics=list(topics)):
                start_log = log_time if start_log is None else start_log
                delay = start_wall + (log_time - start_log) * 1e-9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                publishers[topic].publish(data)
                count += 1
            if not loop:
                break
        for publisher in publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=5.0))
        return count
    finally:
        rclpy.try_shutdown(context=context)
