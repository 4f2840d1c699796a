"""Republishing a bag on a DDS domain with its recorded timing (``/clock`` comes from the bag).

The recorded bytes are published as they are (no decode, no re-encode), read in one pass as the
replay goes. Message k goes out at start + (t_k - t_0) / rate of wall time: the replay sleeps only
while it is ahead, so it keeps the recorded timing at any rate this machine can publish at, and a
rate beyond that is said once, at the end, with the rate it held.
"""

from dataclasses import dataclass
import importlib
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions

from wire_graph import contract

from wire_recorder_node.bagfile import check, open_bag

LOCKSTEP_TOPICS = {"/" + name.lstrip("/") for name in (contract.CLOCK, contract.JOINT_STATES, contract.ADC,
                                                        contract.MEASURED_JOINT_STATES, contract.COMMAND, contract.PWM)}
HELD = 0.98           # a replay that takes longer than 1 / HELD of the recorded time / rate did not hold the rate


def message_class(type_name: str):
    package, _, name = type_name.partition("/msg/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


@dataclass
class Pace:
    """What a replay kept: messages published, the recorded time they span (s), the wall time their
    publishing took (s), and the latest a message went out after its time (s)."""
    messages: int = 0
    recorded: float = 0.0
    wall: float = 0.0
    worst_lag: float = 0.0

    def held(self) -> float | None:
        """The rate the replay held (None when its messages span no time)."""
        return self.recorded / self.wall if self.recorded and self.wall else None

    def kept(self, rate: float) -> bool:
        """Whether the replay held ``rate``: it took no longer than 1 / HELD of recorded / rate."""
        held = self.held()
        return held is None or held >= HELD * rate


def replay_bag(bag, topics: dict, domain_id: int, rate: float, loop: bool, progress: int = 0,
               wait_for_subscribers: float = 0.0) -> Pace:
    """Publish every message of ``topics`` ({topic: type}) at its log time / rate, in one pass over
    the bag each time round (``loop``: until stopped); what was kept (the last time round). The
    first message goes out at once, as ``ros2 bag play``'s does, or once every topic has a
    subscriber, waiting at most ``wait_for_subscribers`` s. ``progress``: the messages of one pass,
    for a bar of those published (on a terminal, once the replay has run 2 s)."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("wire_replay", context=context)
        publishers = {topic: node.create_publisher(message_class(type_name), topic,
                                                   contract.LOCKSTEP_QOS if topic in LOCKSTEP_TOPICS
                                                   else QoSProfile(depth=100))
                      for topic, type_name in topics.items()}
        deadline = time.monotonic() + wait_for_subscribers
        while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in publishers.values()):
            time.sleep(0.05)
        while True:
            pace = _publish(open_bag(bag, list(topics)), publishers, rate, progress)
            if not loop:
                break
        for publisher in publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=5.0))
        return pace
    finally:
        rclpy.try_shutdown(context=context)


def _publish(reader, publishers: dict, rate: float, messages: int = 0) -> Pace:
    from tqdm import tqdm
    bar = tqdm(total=messages, unit="msg", unit_scale=True, desc="replay", file=sys.stderr, delay=2.0,
               disable=not messages or not sys.stderr.isatty(), leave=False)
    step = max(1, messages // 200)   # messages between two updates of the bar
    pace, scale = Pace(), 1e-9 / rate
    start = first = last = None
    clock, sleep = time.monotonic, time.sleep
    for batch in reader.batches():
        # the reader's table holds every topic of the bag; a batch only those replayed
        targets = [publishers[topic].publish if topic in publishers else None for topic, _ in batch.topics]
        buffers = {owner: data for owner, (data, _) in batch.buffers.items()}
        for topic, stamp, owner, begin, length in zip(batch.topic.tolist(), batch.time.tolist(), batch.buffer.tolist(),
                                                      batch.start.tolist(), batch.length.tolist()):
            if start is None:
                start, first = clock(), stamp
            due = start + (stamp - first) * scale
            now = clock()
            if due > now:
                sleep(due - now)
            elif now - due > pace.worst_lag:
                pace.worst_lag = now - due
            targets[topic](buffers[owner][begin:begin + length])
            pace.messages += 1
            last = stamp
            if pace.messages % step == 0:
                bar.update(step)
    bar.close()
    check(reader)
    if start is not None:
        pace.recorded, pace.wall = (last - first) * 1e-9, clock() - start
    return pace
