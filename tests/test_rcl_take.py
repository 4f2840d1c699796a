"""wire_graph.rcl_take against rclpy's own take: the same messages, in the same order, with the
same source timestamps and publication sequence numbers, from two readers of one topic."""

import os
from pathlib import Path
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from wire_graph import rcl_take

KEEP_ALL = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
# sizes around and far beyond the take buffer's first 1,024 bytes (the middleware grows it)
SIZES = [0, 3, 1019, 1020, 1021, 5000, 70_000, 7]


@pytest.fixture
def node(ros_env):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("rcl_take_test", context=context)
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def readers_and_publisher(node, count: int):
    readers = [node.create_subscription(String, "rcl_take_test", lambda _m: None, KEEP_ALL, raw=True)
               for _ in range(count)]
    publisher = node.create_publisher(String, "rcl_take_test", KEEP_ALL)
    deadline = time.monotonic() + 10
    while publisher.get_subscription_count() < count and time.monotonic() < deadline:
        time.sleep(0.01)
    assert publisher.get_subscription_count() == count
    return readers, publisher


def publish_all(publisher) -> None:
    for index, size in enumerate(SIZES):
        publisher.publish(String(data=chr(ord("a") + index) * size))
    assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=10))


def rclpy_takes(reader) -> list:
    taken = []
    while (message := reader.handle.take_message(String, True)) is not None:
        taken.append(message)
    return taken


def test_take_all_with_info_gives_what_rclpy_takes(node):
    readers, publisher = readers_and_publisher(node, 2)
    publish_all(publisher)
    expected = rclpy_takes(readers[0])
    messages, sources, sequences = rcl_take.take_all_with_info(readers[1].handle.pointer)
    assert len(expected) == len(SIZES)
    assert messages == [data for data, _ in expected]
    assert sources == [info["source_timestamp"] for _, info in expected]
    assert sequences == [info["publication_sequence_number"] for _, info in expected] == list(range(1, 9))
    assert rcl_take.take_all_with_info(readers[1].handle.pointer) == ([], [], [])


def test_take_and_take_all_give_what_rclpy_takes(node):
    readers, publisher = readers_and_publisher(node, 3)
    publish_all(publisher)
    expected = [data for data, _ in rclpy_takes(readers[0])]
    one_by_one = []
    while (data := rcl_take.take(readers[1].handle.pointer)) is not None:
        one_by_one.append(data)
    assert one_by_one == expected == rcl_take.take_all(readers[2].handle.pointer)
    assert [deserialize_message(data, String).data for data in expected] == [
        chr(ord("a") + index) * size for index, size in enumerate(SIZES)]
    assert rcl_take.take(readers[2].handle.pointer) is None and rcl_take.take_all(readers[1].handle.pointer) == []


def test_a_null_subscription_is_refused(node):
    with pytest.raises(ValueError, match="null subscription"):
        rcl_take.take(0)


def test_a_build_without_rcl_headers_says_so_in_one_line():
    """wire_graph's build needs rcl's headers from a ROS prefix: without one on AMENT_PREFIX_PATH it
    stops with one line saying so, before it compiles anything."""
    package = Path(__file__).resolve().parents[1] / "src" / "wire_graph"
    result = subprocess.run([sys.executable, "setup.py", "--name"], cwd=package, capture_output=True, text=True,
                            env=dict(os.environ, AMENT_PREFIX_PATH=str(package)), timeout=60)
    assert result.returncode == 1
    assert result.stderr.strip() == ("wire_graph: no ROS prefix on AMENT_PREFIX_PATH has rcl's headers "
                                     "(include/rcl/rcl/subscription.h): build in a ROS 2 Jazzy environment (make setup)")
