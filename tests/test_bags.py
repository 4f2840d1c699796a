"""Recording to MCAP and replaying bags, checked with independent readers (rosbags, rerun)."""

import io
import json
import os
import shutil
import signal
import subprocess
import time

from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
import pytest
import rclpy
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
import yaml
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from wire_recorder_node.bagfile import BagError, BagWriter, read_messages, read_messages_list
from wire_bringup.replay import LOCKSTEP_TOPICS, message_class
from wire_graph.contract import LOCKSTEP_QOS, nanoseconds
from wire_graph.pump import SubscriptionPump

from conftest import LiveRun, ros_environment, running_nodes

TICKS = 2500  # 0.5 s


def wire_sim(env, *args, timeout=300):
    return subprocess.run(["wire-sim", *args], env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    bag = tmp_path_factory.mktemp("bags") / "square"
    result = wire_sim(ros_environment(), "run", "--duration", "0.5", "--bag", str(bag), "--json")
    assert result.returncode == 0, result.stderr
    return bag, json.loads(result.stdout)


def test_independent_reader_decodes_every_message_with_its_type(recorded):
    bag, summary = recorded
    counts, types = {}, {}
    with AnyReader([bag / "square_0.mcap"]) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            types[connection.topic] = connection.msgtype
    for topic in LOCKSTEP_TOPICS:  # PD samples every tick
        assert counts[topic] == TICKS, topic
    assert types["/wire/joint_states"] == "sensor_msgs/msg/JointState"
    assert types["/dsp/pwm"] == "wire_interfaces/msg/PwmCommand"
    assert summary["lost_messages"] == 0 and summary["recorded_messages"] == sum(counts.values())


def test_rerun_accepts_the_bag(recorded):
    bag, _ = recorded
    result = subprocess.run(["rerun", "mcap", "check", str(bag / "square_0.mcap")], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


def test_metadata_is_in_the_rosbag2_layout(recorded):
    bag, _ = recorded
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["relative_file_paths"] == ["square_0.mcap"]
    by_topic = {entry["topic_metadata"]["name"]: entry for entry in info["topics_with_message_count"]}
    assert by_topic["/clock"]["message_count"] == TICKS
    qos = by_topic["/dsp/pwm"]["topic_metadata"]["offered_qos_profiles"]   # version 9: a sequence
    assert qos[0]["reliability"] == "reliable" and qos[0]["history"] == "keep_all"
    # from tick 0 to the plant's closing /diagnostics report, at the end time TICKS * 200 us
    assert info["duration"]["nanoseconds"] == TICKS * 200_000


def test_bag_info_lists_topics_counts_and_duration(recorded, ros_env):
    bag, _ = recorded
    result = wire_sim(ros_env, "bag", "info", str(bag), "--json")
    info = json.loads(result.stdout)
    counts = {topic["topic"]: topic["count"] for topic in info["topics"]}
    assert counts["/dsp/adc"] == TICKS and info["duration_ns"] == TICKS * 200_000  # to the closing report


def test_replay_republishes_exactly_the_recorded_messages_in_order(recorded, ros_env):
    bag, _ = recorded
    expected = {}
    for topic, _, _, data in read_messages_list(bag, topics=list(LOCKSTEP_TOPICS))[0]:
        expected.setdefault(topic, []).append(bytes(data))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]), signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("replay_check", context=context)
        received = {topic: [] for topic in expected}
        types = {"/clock": "rosgraph_msgs/msg/Clock", "/wire/joint_states": "sensor_msgs/msg/JointState",
                 "/dsp/adc": "wire_interfaces/msg/AdcSample", "/dsp/measured_joint_states": "sensor_msgs/msg/JointState",
                 "/controller/command": "wire_interfaces/msg/ActuatorCommand", "/dsp/pwm": "wire_interfaces/msg/PwmCommand"}
        subscriptions = {node.create_subscription(message_class(types[topic]), topic, received[topic].append,
                                                  LOCKSTEP_QOS, raw=True): received[topic].extend
                         for topic in expected}
        pump = SubscriptionPump(context, list(subscriptions), batches=subscriptions)   # an executor's spin_once
        # took a message a call: beside a busy process it could not take 15,000 of them in 2 minutes
        replay = subprocess.Popen(["wire-sim", "replay", str(bag), "--rate", "20", "--topics", *expected,
                                   "--domain-id", ros_env["ROS_DOMAIN_ID"], "--wait-for-subscribers", "60"],
                                  env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and any(len(received[t]) < len(expected[t]) for t in expected):
            pump.pump(timeout_sec=0.05)
        replay.communicate(timeout=60)
        assert replay.returncode == 0
        for topic in expected:
            assert [bytes(m) for m in received[topic]] == expected[topic], topic
    finally:
        rclpy.try_shutdown(context=context)


def test_replay_through_the_same_law_reproduces_the_recorded_run(recorded, ros_env):
    bag, _ = recorded
    result = wire_sim(ros_env, "replay", str(bag), "--law", "pd", "--json")
    assert result.returncode == 0, result.stderr
    metrics = json.loads(result.stdout)
    recorded_run, rerun = metrics["metrics"]["pd (recorded)"], metrics["metrics"]["pd (re-run)"]
    assert recorded_run == rerun
    assert os.path.getsize(metrics["plot"]) > 10000


@pytest.mark.parametrize("content, message", [
    (b"", "empty file"), (b"not an mcap file at all", "not an MCAP file")])
def test_bad_files_give_one_line(tmp_path, ros_env, content, message):
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    for args in (("bag", "info", str(path)), ("replay", str(path), "--law", "pd")):
        result = wire_sim(ros_env, *args)
        assert result.returncode == 2 and message in result.stderr and result.stderr.count("\n") == 1
        assert "Traceback" not in result.stderr


def test_bag_with_the_wrong_schema_gives_one_line(tmp_path, ros_env):
    """/wire/joint_states recorded as std_msgs/String: replay --law and rrd name the topic and type."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    description = {"law": "pd", "duration": 0.002, "reference": json.dumps({"shape": "square", "frequency": 0.5,
                   "amplitude": 0.5, "offset": 0.5}), "parameters": json.dumps({"plant": {}, "bridge": {}})}
    writer = BagWriter(tmp_path / "wrong", metadata=description)
    writer.add_topic("/wire/joint_states", "std_msgs/msg/String", LOCKSTEP_QOS)
    for k in range(10):
        writer.write("/wire/joint_states", serialize_message(String(data="not a joint state")), log_time=k * 200_000)
    writer.close()
    for args in (("replay", str(tmp_path / "wrong"), "--law", "pd"), ("rrd", str(tmp_path / "wrong"))):
        result = wire_sim(ros_env, *args)
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].endswith(
            "/wire/joint_states has type std_msgs/msg/String, not sensor_msgs/msg/JointState"), result.stderr


def test_truncated_bag_gives_one_line_and_its_complete_chunks(recorded, tmp_path, ros_env):
    bag, _ = recorded
    data = (bag / "square_0.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    result = wire_sim(ros_env, "bag", "info", str(cut))
    assert result.returncode == 2 and "not a complete MCAP bag" in result.stderr and result.stderr.count("\n") == 1
    messages, error = read_messages_list(cut)
    whole = messages_in_file_order(bag / "square_0.mcap")
    # MCAP keeps the write order of chunks, not log-time order across topics (a recorder writes
    # in arrival order): the readable part is the first messages written, sorted by log time.
    assert error and 0 < len(messages) < len(whole)
    assert messages == sorted(whole[:len(messages)], key=lambda entry: entry[2])
    with pytest.raises(BagError, match=rf"cut.mcap: not a complete MCAP bag \(cut short\): {len(messages)} messages"):
        list(read_messages(cut))


def messages_in_file_order(file):
    """[(topic, type, log time, data)] in the order the messages stand in the file."""
    schemas, channels, messages = {}, {}, []
    with open(file, "rb") as stream:
        for record in StreamReader(stream).records:
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic, schemas[record.schema_id])
            elif isinstance(record, Message):
                messages.append((*channels[record.channel_id], record.log_time, record.data))
    return messages


def test_bag_without_the_expected_topics_gives_one_line(tmp_path, ros_env):
    writer = BagWriter(tmp_path / "clock_only")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", QoSProfile(depth=10))
    writer.write("/clock", b"\x00\x01\x00\x00" + bytes(8))
    writer.close()
    result = wire_sim(ros_env, "replay", str(tmp_path / "clock_only"), "--law", "pd")
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "no run description" in result.stderr


def start_long_run(tmp_path, env, bag, *flags):
    """A 60 s run with a bag, returned once its loop is ticking."""
    return LiveRun(env, "--duration", "60", "--bag", str(bag), "--log-dir", str(tmp_path / "logs"),
                   *flags).wait_running()


def test_sigint_leaves_a_complete_bag(tmp_path, ros_env):
    bag = tmp_path / "stopped"
    process = start_long_run(tmp_path, ros_env, bag)
    time.sleep(3.0)
    process.send_signal(signal.SIGINT)
    process.communicate(timeout=60)
    info = json.loads(wire_sim(ros_env, "bag", "info", str(bag), "--json").stdout)
    counts = {topic["topic"]: topic["count"] for topic in info["topics"]}
    assert counts["/wire/joint_states"] > 100
    # every node reports on /diagnostics, and the controller its status
    from diagnostic_msgs.msg import DiagnosticArray
    reporters = {status.name for _, _, _, data in read_messages_list(bag, topics=["/diagnostics"])[0]
                 for status in deserialize_message(data, DiagnosticArray).status}
    assert reporters == {"wire_plant", "dsp_bridge", "wire_controller"}
    assert counts["/controller/status"] >= 1


def test_sigkill_of_the_recorder_leaves_a_complete_bag_of_what_it_received(tmp_path, ros_env):
    bag = tmp_path / "killed"
    process = start_long_run(tmp_path, ros_env, bag, "--processes")   # a recorder process to kill
    time.sleep(6.0)
    recorder = [line.split()[0] for line in subprocess.run(["pgrep", "-af", "wire_recorder"], capture_output=True,
                                                          text=True).stdout.splitlines() if str(tmp_path) in line]
    assert recorder
    os.kill(int(recorder[0]), signal.SIGKILL)
    _, stderr = process.communicate(timeout=60)          # wire-sim notices by itself and stops the nodes
    assert process.returncode == 2
    assert stderr.strip().splitlines()[-1] == "wire-sim: wire_recorder was killed (signal 9); every node stopped"
    # its writer process sees the end of its input and completes the bag with what it was sent
    messages, error = read_messages_list(bag)
    assert error is None
    assert_every_tick_up_to_the_last_chunk(messages)
    custom = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert custom == {"closed": "the recording process ended without closing the bag"}
    deadline = time.monotonic() + 30   # the writer's last word ("closed", to a recorder that is gone)
    while any("wire_recorder_node.bagfile" in line for line in running_nodes(int(ros_env["ROS_DOMAIN_ID"]))):
        assert time.monotonic() < deadline
        time.sleep(0.05)
    log = (tmp_path / "logs" / "recorder.log").read_text()
    assert "Traceback" not in log and "BrokenPipeError" not in log, log


def assert_every_tick_up_to_the_last_chunk(messages):
    """The readable part of a bag holds every tick from 0, none missing."""
    stamps = [nanoseconds(deserialize_message(data, JointState).header.stamp)
              for topic, _, _, data in messages if topic == "/wire/joint_states"]
    assert len(stamps) > 1000 and stamps == [k * 200_000 for k in range(len(stamps))]


@pytest.mark.parametrize("executable", ["wire_controller_node", "dsp_bridge_node"])
def test_sigkill_of_a_node_stops_the_run_with_a_complete_bag(tmp_path, ros_env, executable):
    bag = tmp_path / "killed"
    process = start_long_run(tmp_path, ros_env, bag, "--processes")   # a node process to kill
    time.sleep(6.0)
    pids = [line.split()[0] for line in subprocess.run(["pgrep", "-af", executable], capture_output=True,
                                                       text=True).stdout.splitlines() if str(tmp_path) in line]
    assert pids
    os.kill(int(pids[0]), signal.SIGKILL)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 2
    assert stderr.strip().splitlines()[-1] == f"wire-sim: {executable} was killed (signal 9); every node stopped"
    messages, error = read_messages_list(bag)        # the recorder was stopped, not killed: complete
    assert error is None
    assert_every_tick_up_to_the_last_chunk(messages)


def messages_in_complete_chunks(file, cut: int) -> int:
    """From the complete file's chunk index (its summary): the messages of the chunks that end
    within the first ``cut`` bytes, read chunk by chunk."""
    with open(file, "rb") as stream:
        summary = make_reader(stream).get_summary()
    data = file.read_bytes()
    count = 0
    for index in summary.chunk_indexes:
        end = index.chunk_start_offset + index.chunk_length
        if end <= cut:
            try:
                for record in StreamReader(io.BytesIO(data[index.chunk_start_offset:end]), skip_magic=True).records:
                    count += isinstance(record, Message)
            except EndOfFile:   # the chunk alone: no footer follows
                pass
    return count


@pytest.mark.parametrize("layout", ["file", "directory"])
def test_a_truncated_bag_gets_one_count_from_every_command(recorded, tmp_path, ros_env, layout):
    """Cut in the middle: bag info, replay (both ways) and rrd say the same line, with the messages of
    the complete chunks on every topic, and leave nothing behind."""
    bag, summary = recorded
    whole = bag / "square_0.mcap"
    cut = whole.stat().st_size // 2
    target = tmp_path / ("cut.mcap" if layout == "file" else "square")
    file = target if layout == "file" else target / "square_0.mcap"
    if layout == "directory":
        target.mkdir()
        shutil.copy(bag / "metadata.yaml", target / "metadata.yaml")
    file.write_bytes(whole.read_bytes()[:cut])
    readable = messages_in_complete_chunks(whole, cut)
    assert 0 < readable < summary["recorded_messages"]
    before = sorted(tmp_path.rglob("*"))
    line = (f"wire-sim: {file}: not a complete MCAP bag (cut short): {readable} messages readable from its "
            "complete chunks\n")
    for args in (("bag", "info", str(target)), ("replay", str(target), "--law", "pd"), ("rrd", str(target)),
                 ("replay", str(target))):
        result = wire_sim(ros_env, *args)
        assert (result.returncode, result.stderr) == (2, line), args
    assert sorted(tmp_path.rglob("*")) == before


def bag_with_metadata(source, folder, edit):
    """A copy of ``source`` with its rosbag2_bagfile_information edited (``edit(info)``)."""
    folder.mkdir()
    shutil.copy(source / "square_0.mcap", folder / "square_0.mcap")
    document = yaml.safe_load((source / "metadata.yaml").read_text())
    edit(document["rosbag2_bagfile_information"])
    (folder / "metadata.yaml").write_text(yaml.safe_dump(document, sort_keys=False))
    return folder


def first_topic(info):
    return info["topics_with_message_count"][0]


# What rosbag2 (Jazzy) refuses: its decoder (rosbag2_storage yaml.hpp) requires every field of the
# file's version, counts as uint64 and texts as strings; its reader (SequentialReader::open) needs
# the files relative_file_paths names, one serialization format, a storage plugin for the
# storage_identifier. rosbags, a lenient reader, refuses some of these too (True).
REFUSED_METADATA = {
    "storage": (lambda info: info.update(storage_identifier="sqlite3"),
                "storage_identifier sqlite3: wire-sim reads mcap bags", True),
    "file missing": (lambda info: info.update(relative_file_paths=["other_0.mcap"]),
                     "relative_file_paths names other_0.mcap, and {folder}/other_0.mcap is not there", True),
    "no duration": (lambda info: info.pop("duration"), "duration.nanoseconds: missing", True),
    "version": (lambda info: info.update(version="nine"), "version: must be a whole number (got 'nine')", True),
    "formats": (lambda info: first_topic(info)["topic_metadata"].update(serialization_format="json"),
                "topics of different serialization formats (cdr, json)", True),
    "negative count": (lambda info: first_topic(info).update(message_count=-1),
                       "topics_with_message_count[0].message_count: must be a whole number >= 0 (got -1)", False),
    "no type hash": (lambda info: first_topic(info)["topic_metadata"].pop("type_description_hash"),
                     "topics_with_message_count[0].topic_metadata.type_description_hash: missing", False),
    "no files": (lambda info: info.pop("files"), "files: missing", False),
    "no file named": (lambda info: info.update(relative_file_paths=[]),
                      "relative_file_paths is empty: the bag has no file to read", False),
}


@pytest.mark.parametrize("case", REFUSED_METADATA)
def test_a_bag_directory_rosbag2_refuses_is_refused_in_one_line(recorded, tmp_path, ros_env, case):
    from rosbags.rosbag2 import Reader
    edit, reason, lenient_refuses = REFUSED_METADATA[case]
    folder = bag_with_metadata(recorded[0], tmp_path / "edited", edit)
    for args in (("bag", "info", str(folder)), ("replay", str(folder), "--law", "pd"), ("rrd", str(folder))):
        result = wire_sim(ros_env, *args)
        assert (result.returncode, result.stderr) == (
            2, f"wire-sim: {folder / 'metadata.yaml'}: {reason.format(folder=folder)}\n"), args
    assert sorted(path.name for path in folder.iterdir()) == ["metadata.yaml", "square_0.mcap"]
    if lenient_refuses:
        with pytest.raises(Exception):
            Reader(folder).open()


def test_a_folder_without_metadata_is_refused_and_its_file_read_alone(recorded, tmp_path, ros_env):
    from rosbags.rosbag2 import Reader
    folder = tmp_path / "crashed"
    folder.mkdir()
    shutil.copy(recorded[0] / "square_0.mcap", folder / "square_0.mcap")
    result = wire_sim(ros_env, "bag", "info", str(folder))
    assert (result.returncode, result.stderr) == (
        2, f"wire-sim: {folder}: no metadata.yaml, not a rosbag2 bag (a recording cut short leaves none: give "
           f"{folder / 'square_0.mcap'} itself)\n")
    with pytest.raises(FileNotFoundError):
        Reader(folder)
    alone = wire_sim(ros_env, "bag", "info", str(folder / "square_0.mcap"), "--json")
    assert alone.returncode == 0 and json.loads(alone.stdout)["message_count"] == recorded[1]["recorded_messages"]
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    result = wire_sim(ros_env, "bag", "info", str(folder))
    assert (result.returncode, result.stderr) == (2, f"wire-sim: {folder / 'metadata.yaml'}: malformed YAML at line 2\n")
    result = wire_sim(ros_env, "bag", "info", str(tmp_path / "nothing"))
    assert (result.returncode, result.stderr) == (
        2, f"wire-sim: {tmp_path / 'nothing'}: no such bag (neither an MCAP file nor a bag directory)\n")


@pytest.mark.parametrize("version", [8, 9])
def test_bags_written_by_another_rosbag2_writer_are_read(tmp_path, ros_env, version):
    """rosbags' writer: metadata.yaml version 8 (QoS as a YAML string) and 9 (QoS as a list)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    clock, stamp = store.types["rosgraph_msgs/msg/Clock"], store.types["builtin_interfaces/msg/Time"]
    folder = tmp_path / f"v{version}"
    with Writer(folder, version=version, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=store)
        for k in range(10):
            writer.write(connection, k * 200_000, store.serialize_cdr(clock(clock=stamp(sec=0, nanosec=k * 200_000)),
                                                                      "rosgraph_msgs/msg/Clock"))
    result = wire_sim(ros_env, "bag", "info", str(folder), "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info["message_count"] == 10 and info["duration_ns"] == 9 * 200_000
    assert [(topic["topic"], topic["count"]) for topic in info["topics"]] == [("/clock", 10)]


def test_closing_the_recorder_writes_what_was_delivered_and_not_yet_taken(tmp_path, ros_env):
    """A run that stops between two of the recorder's drains (a node refusing another graph's
    message stops a composed run at once) leaves its last messages in the recorder's readers:
    closing the recorder takes and writes them, so the bag holds every message this run sent, in
    order, each topic's ticks 0, 1, 2 (a bag once lost /clock's tick 0 but kept the state's)."""
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Header
    from wire_recorder_node.node import Recorder
    from test_interrupts import read_back
    bag = tmp_path / "bag"
    rclpy.init(args=["recorder", "--ros-args", "-p", f"bag:={bag}"], domain_id=int(ros_env["ROS_DOMAIN_ID"]),
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        recorder = Recorder()
        node = rclpy.create_node("sender")
        publishers = [node.create_publisher(message_type, topic, LOCKSTEP_QOS)
                      for topic, message_type in (("/clock", Clock), ("wire/joint_states", JointState))]
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not all(p.get_subscription_count() for p in publishers):
            time.sleep(0.01)
        for tick in range(3):
            stamp = Time(nanosec=tick * 200_000)
            publishers[0].publish(Clock(clock=stamp))
            publishers[1].publish(JointState(header=Header(stamp=stamp), name=["motor"], position=[0.0]))
        for publisher in publishers:
            assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
        recorder.close()   # never pumped
        recorder.destroy_node()
    finally:
        rclpy.try_shutdown()
    messages = read_back(bag)
    for topic in ("/clock", "/wire/joint_states"):
        assert [log_time for name, log_time, _ in messages if name == topic] == [0, 200_000, 400_000], topic
