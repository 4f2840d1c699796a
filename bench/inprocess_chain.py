"""The ceiling of a composed lockstep loop in rclpy: the graph's four hops in one process, nothing else.

Three bare nodes in one context (one DDS participant), the graph's topics' message types and QoS
(reliable, keep-all): plant -> bridge -> controller -> bridge -> plant, each hop one publish and
one take right after it (Fast DDS delivers inside the publish), in one thread. ``messages``
publishes and takes message objects; ``bytes`` the CDR bytes of wire_graph.wire_format, as the
graph does. An observer node may take all four topics (and /clock, with ``clock``) serialized
after every tick and write them to an MCAP bag. With ``clock``, the plant also publishes /clock
every tick and the bridge and the controller run on simulated time (rclpy's TimeSource: a /clock reader each), whose readers are
taken and dispatched every tick (``"every_tick"``) or every ``BATCH`` ticks (``"every_batch"``, as the
composed graph does). Counts the takes that found nothing (0 expected).

``graph_chain_rate`` is the chain that sends what the composed graph sends, nothing computed: per tick
the graph's six lockstep messages as its nodes publish them (/clock, state, ADC sample,
measurement, command, PWM; pd's bytes), each taken by the node the graph has reading it, the three
nodes' /clock readers emptied every ``BATCH`` ticks (``pump.latest_message``, as the graph does), and one
lockstep observer's readers of all six topics taken every ``BATCH`` ticks, a batch per topic: the run
monitor's, or with ``record`` the recorder's, which takes them with their message info and hands them
to its MCAP writer process (``BackgroundBagWriter``), as a recorded run does. The graph's ceiling on this transport: the composed graph over it is the
share of its time the graph's own work leaves. It takes with rclpy's ``take_message``, as bare rclpy
does; with ``takes="rcl_take"`` as the graph itself takes (``wire_graph.rcl_take``: the loop in C).
"""

from pathlib import Path
import tempfile
import time

import rclpy
from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand, PwmCommand

from wire_recorder_node.bagfile import BackgroundBagWriter, BagWriter, stamp_ns
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from wire_core.simulation import JOINT_NAMES
from wire_graph import contract, rcl_take, wire_format
from wire_graph.composition import OBSERVER_BATCH as BATCH   # the container's ticks between two drains
from wire_graph.contract import LOCKSTEP_QOS
from wire_graph.pump import clock_batches
from wire_interfaces.msg import AdcSample

TOPICS = ("bench/state", "bench/measured", "bench/command", "bench/pwm")
TYPES = (JointState, JointState, ActuatorCommand, PwmCommand)
ROUTE = (("plant", "bridge"), ("bridge", "controller"), ("controller", "bridge"), ("bridge", "plant"))


def payloads(kind: str, tick: int) -> list:
    stamp = tick * 200_000
    if kind == "bytes":
        return [wire_format.encode_joint_state(stamp, JOINT_NAMES, (0.1, 0.2), (0.3, 0.4), (0.5, 0.6)),
                wire_format.encode_joint_state(stamp, JOINT_NAMES, (0.1, 0.2)),
                wire_format.encode_command(stamp, 0.1, 0.5, "pd", 2e-4, False),
                wire_format.encode_pwm(stamp, 2100, 0.1, True, 1e-5, True)]
    state = JointState(name=list(JOINT_NAMES), position=[0.1, 0.2], velocity=[0.3, 0.4], effort=[0.5, 0.6])
    measured = JointState(name=list(JOINT_NAMES), position=[0.1, 0.2])
    command = ActuatorCommand(command=0.1, reference=0.5, law="pd", sample_period=2e-4)
    pwm = PwmCommand(dac_counts=2100, duty=0.1, sign=True, delay=1e-5, sampled=True)
    messages = [state, measured, command, pwm]
    for message in messages:
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
    return messages


def chain_rate(ticks: int, domain_id: int, kind: str = "bytes", record: bool = False, clock: str | None = None) -> dict:
    """{"ticks_per_s", "misses"} of the bare in-process chain."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    sim_time = [Parameter("use_sim_time", value=True)] if clock else []
    nodes = {role: rclpy.create_node(f"bench_{role}", context=context,
                                     parameter_overrides=sim_time if role != "plant" else [])
             for role in ("plant", "bridge", "controller")}
    clock_publisher = nodes["plant"].create_publisher(Clock, "/clock", LOCKSTEP_QOS) if clock else None
    clock_readers = [subscription for role in ("bridge", "controller") for subscription in nodes[role].subscriptions
                     if subscription.topic_name == "/clock"]
    clock_every = {"every_tick": 1, "every_batch": 50}.get(clock, 0)
    publishers, subscriptions = [], []
    for topic, message_type, (source, target) in zip(TOPICS, TYPES, ROUTE):
        publishers.append(nodes[source].create_publisher(message_type, topic, LOCKSTEP_QOS))
        subscriptions.append(nodes[target].create_subscription(message_type, topic, lambda _m: None,
                                                                LOCKSTEP_QOS, raw=kind == "bytes"))
    with tempfile.TemporaryDirectory() as directory:
        writer = observed = None
        if record:
            observer = rclpy.create_node("bench_observer", context=context)
            writer = BagWriter(Path(directory) / "chain")
            observed = []
            recorded = list(zip(TOPICS, TYPES)) + ([("clock", Clock)] if clock else [])
            for topic, message_type in recorded:
                writer.add_topic("/" + topic, f"{message_type.__module__.split('.')[0]}/msg/{message_type.__name__}",
                                 LOCKSTEP_QOS)
                observed.append(("/" + topic, observer.create_subscription(message_type, "/" + topic if topic == "clock"
                                                                           else topic, lambda _m: None,
                                                                           LOCKSTEP_QOS, raw=True)))
        needed = 2 if record else 1
        while any(p.get_subscription_count() < needed for p in publishers) or (
                record and clock_publisher is not None and clock_publisher.get_subscription_count() < 3):
            time.sleep(0.01)
        prepared = [payloads(kind, tick) for tick in range(ticks)]
        misses = 0
        start = time.perf_counter()
        for tick in range(ticks):
            if clock_publisher is not None:
                clock_publisher.publish(wire_format.encode_clock(tick * 200_000))
                if tick % clock_every == 0:
                    for reader in clock_readers:
                        taken = reader.handle.take_message(reader.msg_type, reader.raw)
                        if taken is not None:
                            reader.callback(taken[0])
            for publisher, subscription, payload in zip(publishers, subscriptions, prepared[tick]):
                publisher.publish(payload)
                misses += subscription.handle.take_message(subscription.msg_type, subscription.raw) is None
            if observed:
                for topic, subscription in observed:
                    while (taken := subscription.handle.take_message(subscription.msg_type, True)) is not None:
                        writer.write(topic, taken[0], stamp_ns(taken[0]))
        rate = ticks / (time.perf_counter() - start)
        if writer:
            writer.close()
    for node in nodes.values():
        node.destroy_node()
    rclpy.try_shutdown(context=context)
    return {"ticks_per_s": rate, "misses": misses}


# The graph's lockstep hops in its schedule's order: (topic, type, publishing node, reading node or None)
GRAPH_HOPS = ((contract.CLOCK, Clock, "plant", None), (contract.JOINT_STATES, JointState, "plant", "bridge"),
              (contract.ADC, AdcSample, "bridge", None),
              (contract.MEASURED_JOINT_STATES, JointState, "bridge", "controller"),
              (contract.COMMAND, ActuatorCommand, "controller", "bridge"), (contract.PWM, PwmCommand, "bridge", "plant"))


def graph_payloads(tick: int) -> list:
    """The six messages of one tick, as the graph's nodes publish them (wire_format)."""
    stamp = tick * 200_000
    return [wire_format.encode_clock(stamp),
            wire_format.encode_joint_state(stamp, JOINT_NAMES, (0.1, 0.2), (0.3, 0.4), (0.5, 0.6)),
            wire_format.encode_adc(stamp, 8200, 8300),
            wire_format.encode_joint_state(stamp, JOINT_NAMES, (0.1, 0.2)),
            wire_format.encode_command(stamp, 0.1, 0.5, "pd", 2e-4, False),
            wire_format.encode_pwm(stamp, 2100, 0.1, True, 1e-5, True)]


def rclpy_take(subscription):
    """The next serialized message of ``subscription`` (None: none), taken by rclpy."""
    taken = subscription.handle.take_message(subscription.msg_type, True)
    return None if taken is None else taken[0]


def rclpy_take_all(subscription, with_info: bool):
    """Every message pending on ``subscription``, taken by rclpy one at a time: the messages, or
    ``with_info`` (messages, source timestamps, publication sequence numbers), as ``rcl_take``."""
    taken = []
    while (message := subscription.handle.take_message(subscription.msg_type, True)) is not None:
        taken.append(message)
    if not with_info:
        return [data for data, _ in taken]
    return ([data for data, _ in taken], [info["source_timestamp"] for _, info in taken],
            [info["publication_sequence_number"] for _, info in taken])


def rcl_take_one(subscription):
    """``rclpy_take`` with ``wire_graph.rcl_take``, as the graph takes."""
    return rcl_take.take(subscription.handle.pointer)


def rcl_take_all(subscription, with_info: bool):
    """``rclpy_take_all`` in one call (``wire_graph.rcl_take``), as the graph takes."""
    pointer = subscription.handle.pointer
    return rcl_take.take_all_with_info(pointer) if with_info else rcl_take.take_all(pointer)


def graph_chain_rate(ticks: int, domain_id: int, record: bool = False, takes: str = "rclpy") -> dict:
    """{"ticks_per_s", "misses"} of the chain that sends what the composed graph sends, its one
    lockstep observer taking every message as the graph's does: the run monitor's, or with ``record``
    the recorder's, whose writer stores them (the graph's monitor then reads the recorder's batches).
    ``takes``: "rclpy" (``take_message``) or "rcl_take" (as the graph takes)."""
    take, take_all = (rcl_take_one, rcl_take_all) if takes == "rcl_take" else (rclpy_take, rclpy_take_all)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    sim_time = [Parameter("use_sim_time", value=True)]
    roles = ("plant", "bridge", "controller") + (("recorder",) if record else ("monitor",))
    nodes = {role: rclpy.create_node(f"bench_graph_{role}", context=context, parameter_overrides=sim_time)
             for role in roles}
    clocks = clock_batches([subscription for node in nodes.values() for subscription in node.subscriptions])
    hops, observed = [], []
    for topic, message_type, source, target in GRAPH_HOPS:
        publisher = nodes[source].create_publisher(message_type, topic, LOCKSTEP_QOS)
        reader = (nodes[target].create_subscription(message_type, topic, lambda _m: None, LOCKSTEP_QOS, raw=True)
                  if target else None)
        hops.append((publisher, reader))
        for observer in roles[3:]:
            observed.append((observer, "/" + topic.lstrip("/"),
                             nodes[observer].create_subscription(message_type, topic, lambda _m: None, LOCKSTEP_QOS,
                                                                 raw=True)))
    with tempfile.TemporaryDirectory() as directory:
        writer = None
        if record:
            writer = BackgroundBagWriter(Path(directory) / "chain")
            for topic, message_type, _, _ in GRAPH_HOPS:
                writer.add_topic("/" + topic.lstrip("/"),
                                 f"{message_type.__module__.split('.')[0]}/msg/{message_type.__name__}", LOCKSTEP_QOS)
        while any(publisher.get_subscription_count() < (reader is not None) + len(roles) - 3
                  for publisher, reader in hops):
            time.sleep(0.01)
        prepared = [graph_payloads(tick) for tick in range(ticks)]
        misses = 0
        start = time.perf_counter()
        for tick in range(ticks):
            for (publisher, reader), payload in zip(hops, prepared[tick]):
                publisher.handle.publish_raw(payload)
                if reader is not None:
                    misses += take(reader) is None
            if tick % BATCH == BATCH - 1:
                for reader, latest in clocks.items():   # as pump.SubscriptionPump.dispatch does
                    if messages := take_all(reader, False):
                        latest(messages)
                for observer, topic, subscription in observed:
                    if observer == "recorder":
                        if messages := take_all(subscription, True)[0]:
                            writer.write_many(topic, messages, [stamp_ns(data) for data in messages])
                    else:
                        take_all(subscription, False)
        rate = ticks / (time.perf_counter() - start)
        if writer:
            writer.close()
    for node in nodes.values():
        node.destroy_node()
    rclpy.try_shutdown(context=context)
    return {"ticks_per_s": rate, "misses": misses}
