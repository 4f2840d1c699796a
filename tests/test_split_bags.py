"""Split bags (wire-sim run --max-bag-size / --max-bag-duration) read as one bag by every reader, and
a replay's pace, checked against independent readers (rosbags, the rosbag2 Jazzy decoder port)."""

import json
from pathlib import Path
import re
import signal
import subprocess
import time

import numpy as np
import pytest
import rclpy
from rclpy.signals import SignalHandlerOptions
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
import yaml

import wire_sim
from wire_bringup.replay import LOCKSTEP_TOPICS, message_class
from wire_graph.contract import LOCKSTEP_QOS
from wire_graph.pump import SubscriptionPump
from wire_recorder_node.bagfile import read_messages_list, stamp_ns

from conftest import LiveRun, ros_environment
from rosbag2_jazzy_metadata import check_bag

DURATION, TICK_NS = 2.0, 200_000
TICKS = round(DURATION * 1e9 / TICK_NS)
RATE = 0.25   # the replay's, in the re-recording test
SPLITS = {"composed, by size": ("--max-bag-size", "262144"),
          "processes, by duration": ("--max-bag-duration", "1", "--processes")}


def wire_sim_command(env, *args, timeout=300):
    return subprocess.run(["wire-sim", *args], env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module", params=list(SPLITS))
def split(request, tmp_path_factory):
    bag = tmp_path_factory.mktemp(request.param.split(",")[0]) / "long"
    result = wire_sim_command(ros_environment(), "run", "--duration", str(DURATION), "--bag", str(bag), "--json",
                              *SPLITS[request.param])
    assert result.returncode == 0, result.stderr
    return bag, json.loads(result.stdout)


def listed_files(bag: Path) -> list[str]:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["relative_file_paths"]


def custom_data(bag: Path) -> dict:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"] or {}


def test_the_bag_is_split_into_the_files_its_metadata_lists(split):
    bag, _ = split
    files = listed_files(bag)
    assert len(files) >= 2 and files == [f"long_{n}.mcap" for n in range(len(files))]
    assert sorted(path.name for path in bag.glob("*.mcap")) == sorted(files)


def test_the_projects_reader_reads_the_split_bag_tick_complete_in_order(split):
    bag, summary = split
    messages, error = read_messages_list(bag)
    assert error is None
    times = [log_time for _, _, log_time, _ in messages]
    assert times == sorted(times)
    for topic in LOCKSTEP_TOPICS:   # PD samples every tick: one message of each topic a tick
        stamps = [log_time for name, _, log_time, _ in messages if name == topic]
        assert stamps == [k * TICK_NS for k in range(TICKS)], topic
    assert summary["lost_messages"] == 0 and summary["recorded_messages"] == len(messages)


def test_rosbags_reads_the_split_bag_tick_complete(split):
    bag, summary = split
    store = get_typestore(Stores.ROS2_JAZZY)
    clock = []
    with Reader(bag) as reader:
        counts = {connection.topic: connection.msgcount for connection in reader.connections}
        for connection, _, raw in reader.messages():
            if connection.topic == "/clock":
                stamp = store.deserialize_cdr(raw, connection.msgtype).clock
                clock.append(stamp.sec * 1_000_000_000 + stamp.nanosec)
    assert sum(counts.values()) == summary["recorded_messages"]
    assert sorted(clock) == [k * TICK_NS for k in range(TICKS)]


def test_the_rosbag2_decoder_accepts_the_split_bag(split):
    bag, summary = split
    read = check_bag(bag)
    info = read.metadata
    assert [Path(name).name for name in read.files] == listed_files(bag)
    totals = {}
    for file in read.files.values():   # each file's summary counts add up to metadata.yaml's
        for topic, count in file.message_counts.items():
            totals[topic] = totals.get(topic, 0) + count
    assert totals == {topic["name"]: topic["message_count"] for topic in info["topics"]}
    assert sum(entry["message_count"] for entry in info["files"]) == info["message_count"] == summary["recorded_messages"]
    spans = [(entry["starting_time"], entry["starting_time"] + entry["duration"]) for entry in info["files"]]
    assert all(end <= start for (_, end), (start, _) in zip(spans, spans[1:]))   # in log-time order


def test_bag_info_gives_each_file_of_the_split_bag(split, ros_env):
    """`bag info --json`'s per_file rows against the mcap library's reading of each file alone
    (its messages, first and last log time) and the file's size; the text lists every file."""
    from mcap.reader import make_reader
    bag, _ = split
    info = json.loads(wire_sim_command(ros_env, "bag", "info", str(bag), "--json").stdout)
    assert [Path(entry["path"]).name for entry in info["per_file"]] == listed_files(bag)
    for entry in info["per_file"]:
        with open(entry["path"], "rb") as stream:
            times = [message.log_time for _, _, message in make_reader(stream).iter_messages(log_time_order=False)]
        assert entry["message_count"] == len(times) > 0
        assert (entry["start_ns"], entry["duration_ns"]) == (min(times), max(times) - min(times))
        assert entry["size_bytes"] == Path(entry["path"]).stat().st_size
    assert sum(entry["message_count"] for entry in info["per_file"]) == info["message_count"]
    text = wire_sim_command(ros_env, "bag", "info", str(bag)).stdout
    rows = [line.split() for line in text.splitlines() if line.strip().startswith("long_")]
    assert [(row[0], int(row[-1])) for row in rows] == [(Path(e["path"]).name, e["message_count"]) for e in info["per_file"]]


def test_read_bag_and_the_bag_tools_read_the_split_bag_as_one(split, ros_env, tmp_path):
    bag, summary = split
    store = get_typestore(Stores.ROS2_JAZZY)
    positions = []
    with Reader(bag) as reader:   # the reference: the plant's positions as rosbags decodes them
        wanted = [connection for connection in reader.connections if connection.topic == "/wire/joint_states"]
        for connection, _, raw in reader.messages(connections=wanted):
            positions.append(store.deserialize_cdr(raw, connection.msgtype).position[:2])
    run = wire_sim.read_bag(bag)
    assert len(run.trace) == TICKS
    assert np.array_equal(np.column_stack([run.trace.motor_position, run.trace.load_angle]), np.array(positions))
    info = json.loads(wire_sim_command(ros_env, "bag", "info", str(bag), "--json").stdout)
    assert info["message_count"] == summary["recorded_messages"] and len(info["files"]) == len(listed_files(bag))
    result = wire_sim_command(ros_env, "rrd", str(bag), "-o", str(tmp_path / "long.rrd"))
    assert result.returncode == 0 and f"({TICKS} ticks)" in result.stdout, result.stderr
    result = wire_sim_command(ros_env, "replay", str(bag), "--law", "pd", "--json", "--out", str(tmp_path / "pd.png"))
    assert result.returncode == 0, result.stderr
    metrics = json.loads(result.stdout)["metrics"]
    assert metrics["pd (recorded)"] == metrics["pd (re-run)"]   # the whole run re-run, to the bit


@pytest.mark.parametrize("stop, status", [(signal.SIGINT, 130), (signal.SIGKILL, -signal.SIGKILL)])
def test_a_stop_mid_split_leaves_every_file_readable(ros_env, tmp_path, stop, status):
    """Ctrl-C, or kill -9 of wire-sim run (its bag writer process then completes the bag with what it
    was sent), once the third file is being written: every file listed and readable, the ticks from 0."""
    bag = tmp_path / "cut"
    run = LiveRun(ros_env, "--duration", "0", "--bag", str(bag), "--max-bag-size", "262144",
                  "--log-dir", str(tmp_path / "logs"))
    run.wait_running()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(bag.glob("*.mcap"))) < 3:
        time.sleep(0.2)
    run.send_signal(stop)
    run.communicate(timeout=120)
    assert run.returncode == status, "".join(run.stderr_lines)
    deadline = time.monotonic() + 60   # after a kill -9 the writer process closes the bag by itself
    while stop == signal.SIGKILL and time.monotonic() < deadline and "closed" not in custom_data(bag):
        time.sleep(0.2)
    files = listed_files(bag)
    assert len(files) >= 3 and sorted(path.name for path in bag.glob("*.mcap")) == sorted(files)
    check_bag(bag)
    messages, error = read_messages_list(bag)
    assert error is None
    clock = [log_time for topic, _, log_time, _ in messages if topic == "/clock"]
    assert len(clock) > 1000 and clock == [k * TICK_NS for k in range(len(clock))]


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory):
    """1 s of the default run, split: the replay reads its files as one bag."""
    bag = tmp_path_factory.mktemp("short") / "short"
    result = wire_sim_command(ros_environment(), "run", "--duration", "1", "--bag", str(bag), "--max-bag-size", "262144")
    assert result.returncode == 0, result.stderr
    assert len(listed_files(bag)) >= 2
    return bag


def re_recorded(short_bag, ros_env, copy, topics, ticks):
    """The recorder node (as ros2 run starts it) re-records ``wire-sim replay --rate RATE`` of
    ``short_bag`` into ``copy``, while a reader of this process notes each /clock's (source
    timestamp, stamp); returns those and the replay's (stdout, stderr)."""
    prefix = subprocess.run(["python", "-c", "from ament_index_python.packages import get_package_prefix;"
                             "print(get_package_prefix('wire_recorder_node'))"], env=ros_env, capture_output=True,
                            text=True, check=True).stdout.strip()
    recorder = subprocess.Popen([f"{prefix}/lib/wire_recorder_node/wire_recorder", "--ros-args", "-p",
                                 f"bag:={copy}", "-p", f"expected_ticks:={ticks}"], env=ros_env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]), signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("pace_check", context=context)
        arrivals = []
        clock = node.create_subscription(message_class("rosgraph_msgs/msg/Clock"), "/clock",
                                         lambda data, info: arrivals.append((info["source_timestamp"], stamp_ns(data))),
                                         LOCKSTEP_QOS, raw=True)
        pump = SubscriptionPump(context, [clock], with_info=True)   # takes as fast as the recorder does
        deadline = time.monotonic() + 60   # the recorder up before the replay starts (which waits for its subscriptions)
        while time.monotonic() < deadline and "wire_recorder" not in node.get_node_names():
            pump.pump(timeout_sec=0.05)
        replay = subprocess.Popen(["wire-sim", "replay", str(short_bag), "--rate", str(RATE), "--topics", *topics,
                                   "--domain-id", ros_env["ROS_DOMAIN_ID"], "--wait-for-subscribers", "60"],
                                  env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and (replay.poll() is None or pump.pump(timeout_sec=0.5)):
            pump.pump(timeout_sec=0.05)
        stdout, stderr = replay.communicate(timeout=60)
        assert replay.returncode == 0, stderr
        recorder.communicate(timeout=60)
        assert recorder.returncode == 0
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
        rclpy.try_shutdown(context=context)
    return arrivals, stdout, stderr


def test_a_replayed_bag_re_recorded_has_the_messages_in_order_at_the_recorded_spacing(short_bag, ros_env, tmp_path):
    """The recorder node (as ros2 run starts it) re-records a replay; a subscriber of this test notes
    when each /clock was published (its source timestamp: the replay's pace, not this reader's):
    never before its recorded time / rate, and at the recorded spacing (the span within 3 %) unless
    the replay says it did not hold RATE, and then at the rate it says it held (the replay's every
    message is checked in the re-recorded bag). RATE is one two cores hold (rate 1 is 30,000 messages/s to two subscribers here;
    bench/long_bag.py measures the rates held)."""
    expected = {}
    for topic, _, log_time, data in read_messages_list(short_bag, topics=list(LOCKSTEP_TOPICS))[0]:
        expected.setdefault(topic, []).append((log_time, bytes(data)))
    ticks = len(expected["/clock"])
    for attempt in range(3):
        copy = tmp_path / f"again{attempt}"
        arrivals, stdout, stderr = re_recorded(short_bag, ros_env, copy, list(expected), ticks)
        again = {}
        for topic, _, log_time, data in read_messages_list(copy, topics=list(LOCKSTEP_TOPICS))[0]:
            again.setdefault(topic, []).append((log_time, bytes(data)))
        assert again == expected   # the same bytes at the same times, in order, on every topic
        # this reader may be matched after the first messages (on a loaded machine the replay's
        # discovery of it once came 2.2 s after the recorder's, the replay waiting for one subscriber
        # a topic): the pace of those it got, which run on to the last, over at least half the
        # recording; again if it got fewer
        if len(arrivals) >= ticks // 2:
            break
    published, stamps = (np.array(column, dtype=np.int64) for column in zip(*arrivals))
    assert np.array_equal(stamps, [log_time for log_time, _ in expected["/clock"]][-len(stamps):])
    assert len(stamps) >= ticks // 2, f"{len(stamps)} of {ticks} /clock messages reached the test's reader"
    waited, due = (published - published[0]) * 1e-9, (stamps - stamps[0]) * 1e-9 / RATE
    assert np.min(waited - due) >= -0.05, stdout + stderr   # never ahead of its time (but the first one's latency)
    held = re.search(r"published at rate ([\d.e+-]+)", stderr)
    if held is None:   # it held the rate: the recorded spacing, the span within 3 %
        assert abs(waited[-1] - due[-1]) <= 0.03 * due[-1], stdout + stderr
    else:              # a machine too loaded for RATE: the rate it says it held is the one the subscriber saw
        assert waited[-1] == pytest.approx(due[-1] * RATE / float(held.group(1)), rel=0.05), stdout + stderr


@pytest.mark.parametrize("args, reason", [
    (("--max-bag-size", "10"), "wire-sim run: argument --max-bag-size: must be 0 (no splitting) or a whole number of "
                               "bytes >= 262144 (got 10)"),
    (("--max-bag-size", "1e8"), "wire-sim run: argument --max-bag-size: must be a whole number (got '1e8')"),
    (("--max-bag-duration", "3601"), "wire-sim run: argument --max-bag-duration: must be 0 (no splitting) or a whole "
                                     "number of seconds in 1..3600 (got 3601)"),
    (("--max-bag-duration", "0.5"), "wire-sim run: argument --max-bag-duration: must be a whole number (got '0.5')"),
    (("--max-bag-size", "262144"), "wire-sim: --max-bag-size: splits the bag of --bag, and no --bag was given"),
    (("--max-bag-duration", "1"), "wire-sim: --max-bag-duration: splits the bag of --bag, and no --bag was given")])
def test_bad_split_options_are_refused_in_one_line(ros_env, tmp_path, args, reason):
    result = subprocess.run(["wire-sim", "run", *args], env=ros_env, capture_output=True, text=True, timeout=60,
                            cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.strip() == reason
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("parameter, value", [("max_bag_size", "100"), ("max_bag_duration", "-1"),
                                              ("max_bag_size", "true")])
def test_the_recorder_node_refuses_a_bad_split_in_one_line(ros_env, tmp_path, parameter, value):
    from ament_index_python.packages import get_package_prefix
    executable = f"{get_package_prefix('wire_recorder_node')}/lib/wire_recorder_node/wire_recorder"
    result = subprocess.run([executable, "--ros-args", "-p", f"bag:={tmp_path / 'bag'}", "-p", f"{parameter}:={value}"],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2
    assert len(lines) == 1 and lines[0].startswith(f"wire_recorder: {parameter}: must be 0 (no splitting)"), lines
    assert not (tmp_path / "bag").exists()


@pytest.mark.parametrize("parameter, value, reason", [
    ("expected_ticks", "true", "expected_ticks: must be a whole number (got True)"),
    ("tick", "'x'", "tick: must be a floating-point number (got 'x')"),
    ("bag", "5", "bag: must be a string (got 5)")])
def test_the_recorder_node_refuses_a_parameter_of_the_wrong_type_in_one_line(ros_env, tmp_path, parameter, value,
                                                                             reason):
    """The recorder's parameters are refused as every node's are (OneLineRefusals), not by an rclpy traceback."""
    from ament_index_python.packages import get_package_prefix
    executable = f"{get_package_prefix('wire_recorder_node')}/lib/wire_recorder_node/wire_recorder"
    arguments = [] if parameter == "bag" else ["-p", f"bag:={tmp_path / 'bag'}"]
    result = subprocess.run([executable, "--ros-args", *arguments, "-p", f"{parameter}:={value}"],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and result.stderr == f"wire_recorder: {reason}\n", result.stderr
    assert not (tmp_path / "bag").exists()
