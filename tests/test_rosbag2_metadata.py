"""Bags that rosbag2 on Jazzy reads: every bag wire-sim writes passes the checker that follows
rosbag2 Jazzy's decoder and reader (rosbag2_jazzy_metadata), a bag in the form written before
(each offered QoS as one YAML string in a version 9 file) is refused by it and still read by
wire-sim, and the checker holds to the decoder's rules on rosbag2's own files and samples."""

import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import time

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, ReliabilityPolicy
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2 import Reader
import yaml

from wire_bringup.replay import LOCKSTEP_TOPICS

from conftest import LiveRun, ros_environment
from rosbag2_jazzy_metadata import (DURATION_INFINITE, ENCODED_KEYS, Refused, check_bag, decode_metadata_text,
                                    read_mcap)

DATA = Path(__file__).parent / "data"
STRING_QOS_BAG = DATA / "string_qos_bag"   # written by wire-sim before the fix (tests/data/README.md)
# the contract: every lockstep topic is RELIABLE + KEEP_ALL + VOLATILE (wire_graph/contract.py)
LOCKSTEP = ("keep_all", "reliable", "volatile")


def wire_sim(env, *args, timeout=300):
    return subprocess.run(["wire-sim", *args], env=env, capture_output=True, text=True, timeout=timeout)


def finished_run(env, folder, *flags):
    result = wire_sim(env, "run", "--duration", "0.3", "--bag", str(folder / "bag"), "--log-dir",
                      str(folder / "logs"), *flags)
    assert result.returncode == 0, result.stderr


def interrupted_run(env, folder):
    """Ctrl-C once the graph runs: the bag is closed with what came until then."""
    run = LiveRun(env, "--duration", "60", "--bag", str(folder / "bag"), "--log-dir", str(folder / "logs"))
    run.wait_running()
    time.sleep(1.0)
    run.send_signal(signal.SIGINT)
    run.communicate(timeout=120)
    assert run.returncode == 130, "".join(run.stderr_lines)


def recorder_killed_run(env, folder):
    """kill -9 of the recorder: its writer process completes the bag with what it was sent."""
    run = LiveRun(env, "--duration", "60", "--bag", str(folder / "bag"), "--log-dir", str(folder / "logs"),
                  "--processes")
    run.wait_running()
    time.sleep(2.0)
    found = subprocess.run(["pgrep", "-af", "wire_recorder"], capture_output=True, text=True).stdout.splitlines()
    recorder = [line.split()[0] for line in found if str(folder) in line]
    assert recorder
    os.kill(int(recorder[0]), signal.SIGKILL)
    run.communicate(timeout=120)
    assert run.returncode == 2


MODES = {"composed": lambda env, folder: finished_run(env, folder),
         "processes": lambda env, folder: finished_run(env, folder, "--processes"),
         "switch schedule": lambda env, folder: finished_run(env, folder, "--switch", "0.1:observer,0.2:smc"),
         "interrupted": interrupted_run,
         "recorder killed": recorder_killed_run}


@pytest.fixture(scope="module", params=list(MODES))
def bag(request, tmp_path_factory):
    """A bag of each way wire-sim writes one (wire-sim run --bag is the only writer)."""
    folder = tmp_path_factory.mktemp(request.param.replace(" ", "_"))
    MODES[request.param](ros_environment(), folder)
    return folder / "bag"


def test_every_bag_wire_sim_writes_is_read_by_rosbag2_jazzy(bag):
    read = check_bag(bag)
    info = read.metadata
    assert (info["version"], info["storage_identifier"], info["ros_distro"]) == (9, "mcap", "jazzy")
    profiles = {topic["name"]: topic["offered_qos_profiles"] for topic in info["topics"]}
    for topic, offered in profiles.items():   # as a Jazzy recorder writes them (qos.cpp encode)
        assert [(profile["form"], profile["keys"]) for profile in offered] == [("names", ENCODED_KEYS)], topic
    assert set(profiles) >= LOCKSTEP_TOPICS
    for topic in LOCKSTEP_TOPICS:
        assert [(p["history"], p["reliability"], p["durability"]) for p in profiles[topic]] == [LOCKSTEP], topic
    # the MCAP plugin finds the same profiles in the channel metadata, and the counts that ros2 bag
    # info prints from metadata.yaml are those of the file's summary
    (file,) = read.files.values()
    assert file.offered_qos_profiles == profiles
    counts = {topic["name"]: topic["message_count"] for topic in info["topics"]}
    assert file.message_counts == counts and counts["/clock"] > 0
    assert info["message_count"] == sum(counts.values()) == info["files"][0]["message_count"]


def test_rosbags_reads_every_bag_wire_sim_writes(bag):
    counts = {topic["name"]: topic["message_count"] for topic in check_bag(bag).metadata["topics"]}
    with Reader(bag) as reader:
        assert {connection.topic: connection.msgcount for connection in reader.connections} == counts
        assert sum(1 for _ in reader.messages()) == sum(counts.values())
        for connection in reader.connections:
            if connection.topic in LOCKSTEP_TOPICS:
                (qos,) = connection.ext.offered_qos_profiles
                assert (qos.history, qos.reliability, qos.durability) == (
                    QosHistory.KEEP_ALL, QosReliability.RELIABLE, QosDurability.VOLATILE)


def test_a_bag_written_before_the_fix_is_refused():
    with pytest.raises(Refused) as refusal:
        check_bag(STRING_QOS_BAG)
    assert str(refusal.value) == (
        f"{STRING_QOS_BAG / 'metadata.yaml'}: topics_with_message_count[0].topic_metadata.offered_qos_profiles: "
        "a scalar '- history: 2\\n  depth: 10\\n  ...', not a sequence (the offered QoS profiles) "
        "(TypedBadConversion)")


def old_form(profiles: list) -> str:
    """offered_qos_profiles as versions 4-8 hold them: one YAML string, the policies by their
    integer values (rclpy's enums carry rmw's)."""
    policies = {"history": HistoryPolicy, "reliability": ReliabilityPolicy, "durability": DurabilityPolicy,
                "liveliness": LivelinessPolicy}
    return yaml.safe_dump([{key: policies[key].get_from_short_key(value) if key in policies else value
                            for key, value in profile.items()} for profile in profiles], sort_keys=False)


@pytest.fixture(scope="module")
def rewritten(tmp_path_factory):
    """A fresh bag whose metadata.yaml is rewritten with the QoS in the old form, as version 9
    (what wire-sim wrote before the fix) and as version 8 (where that form belongs)."""
    folder = tmp_path_factory.mktemp("rewritten")
    finished_run(ros_environment(), folder)
    document = yaml.safe_load((folder / "bag" / "metadata.yaml").read_text())
    for topic in document["rosbag2_bagfile_information"]["topics_with_message_count"]:
        topic["topic_metadata"]["offered_qos_profiles"] = old_form(topic["topic_metadata"]["offered_qos_profiles"])
    bags = {}
    for version in (8, 9):
        bags[version] = shutil.copytree(folder / "bag", folder / f"v{version}")
        document["rosbag2_bagfile_information"]["version"] = version
        (bags[version] / "metadata.yaml").write_text(yaml.safe_dump(document, sort_keys=False))
    return folder / "bag", bags


def test_the_old_form_is_refused_in_version_9_and_read_in_version_8(rewritten):
    fresh, bags = rewritten
    with pytest.raises(Refused, match=r"topics_with_message_count\[0\]\.topic_metadata\.offered_qos_profiles: "
                                      r"a scalar '- history: 2\\n.*', not a sequence"):
        check_bag(bags[9])
    old, new = check_bag(bags[8]).metadata["topics"], check_bag(fresh).metadata["topics"]
    assert [profile["form"] for topic in old for profile in topic["offered_qos_profiles"]] == ["integers"] * len(old)
    strip = [{key: value for key, value in profile.items() if key != "form"}
             for topic in old + new for profile in topic["offered_qos_profiles"]]
    assert strip[:len(old)] == strip[len(old):]   # the same profiles, in the other form


def test_wire_sim_still_reads_bags_with_the_string_form(rewritten, ros_env):
    counts = read_mcap(STRING_QOS_BAG / "string_qos_bag_0.mcap").message_counts
    result = wire_sim(ros_env, "bag", "info", str(STRING_QOS_BAG), "--json")
    assert result.returncode == 0, result.stderr
    assert {topic["topic"]: topic["count"] for topic in json.loads(result.stdout)["topics"]} == counts
    result = wire_sim(ros_env, "replay", str(STRING_QOS_BAG), "--rate", "50")
    assert result.returncode == 0, result.stderr
    result = wire_sim(ros_env, "replay", str(rewritten[1][9]), "--law", "pd", "--json")
    assert result.returncode == 0, result.stderr
    metrics = json.loads(result.stdout)["metrics"]
    assert metrics["pd (recorded)"] == metrics["pd (re-run)"]
    with Reader(STRING_QOS_BAG) as reader:
        assert {connection.topic: connection.msgcount for connection in reader.connections} == counts


# --- the checker against rosbag2's own files and samples, and the decoder's rules one by one ---

def test_the_checker_accepts_what_rosbag2_itself_wrote():
    """A version 8 metadata.yaml of rosbag2's recorder and a file of its MCAP plugin, from its tests."""
    recorded = DATA / "rosbag2_jazzy" / "bag_with_topics_and_service_events.metadata.yaml"
    info = decode_metadata_text(recorded.read_text())
    assert (info["version"], info["message_count"], len(info["topics"]), info["custom_data"]) == (8, 10, 5, {})
    profile = info["topics"][0]["offered_qos_profiles"][0]   # Fast DDS's offer as the recorder saw it
    assert (profile["form"], profile["history"], profile["reliability"], profile["liveliness"]) == (
        "integers", "unknown", "reliable", "automatic")
    assert profile["deadline"] == DURATION_INFINITE
    file = read_mcap(DATA / "rosbag2_jazzy" / "only_topics.mcap")
    assert file.message_counts == {"/rosout": 0, "/parameter_events": 7, "/events/write_split": 0}
    assert [len(file.offered_qos_profiles[topic]) for topic in file.message_counts] == [1, 2, 1]
    assert [record["message_count"] for record in file.rosbag2_records] == [0, 7]


# rosbag2_storage/test/rosbag2_storage/test_qos.cpp (jazzy): its version 9 profile
# (translates_bad_infinity_values) with each of the three Foxy "infinite" durations, and its
# version 4 profile (supports_version_4)
def names_profile(sec, nsec):
    duration = f"\n  sec: {sec}\n  nsec: {nsec}\n"
    return ("history: system_default\ndepth: 10\nreliability: reliable\ndurability: volatile\n"
            f"deadline:{duration}lifespan:{duration}liveliness: system_default\n"
            f"liveliness_lease_duration:{duration}avoid_ros_namespace_conventions: false\n")


VERSION_4_PROFILES = ("- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 0\n"
                      "    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 0\n"
                      "  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n"
                      "  avoid_ros_namespace_conventions: false\n")

# The version 8 file above as a Jazzy recorder writes it in version 9 (qos.cpp encode), one topic
JAZZY_V9 = """\
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 70653944
  starting_time:
    nanoseconds_since_epoch: 1699345836270074454
  message_count: 1
  topics_with_message_count:
    - topic_metadata:
        name: /test_topic1
        type: test_msgs/msg/Strings
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_eee55533636293ac7c94c62432eedb5777eb849847d2a17b4dcead8c4a20ab32
      message_count: 1
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - bag_0.mcap
  files:
    - path: bag_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1699345836270074454
      duration:
        nanoseconds: 70653944
      message_count: 1
  custom_data: ~
  ros_distro: jazzy
"""


def with_profiles(text: str) -> str:
    """JAZZY_V9 with the offered_qos_profiles given as YAML text (a sequence), at the same place."""
    start, end = JAZZY_V9.index("          - history"), JAZZY_V9.index("        type_description_hash")
    indented = "".join(f"          {line}\n" for line in text.splitlines())
    return JAZZY_V9[:start] + indented + JAZZY_V9[end:]


@pytest.mark.parametrize("infinite", [(0x7FFFFFFFFFFFFFFF // 10**9, 0x7FFFFFFFFFFFFFFF % 10**9),
                                      (0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)])
def test_rosbag2s_own_version_9_profile_is_read_with_infinite_durations(infinite):
    sequence = "- " + names_profile(*infinite).replace("\n", "\n  ").rstrip()
    (profile,) = decode_metadata_text(with_profiles(sequence))["topics"][0]["offered_qos_profiles"]
    assert (profile["form"], profile["history"], profile["depth"], profile["keys"]) == (
        "names", "system_default", None, ENCODED_KEYS)
    assert profile["deadline"] == profile["lifespan"] == profile["liveliness_lease_duration"] == DURATION_INFINITE


def as_version(version: int, text: str = JAZZY_V9) -> dict:
    """The document at another version: below 9 the profiles as one YAML string."""
    document = yaml.safe_load(text)
    info = document["rosbag2_bagfile_information"]
    info["version"] = version
    if version < 9:
        for topic in info["topics_with_message_count"]:
            metadata = topic["topic_metadata"]
            metadata["offered_qos_profiles"] = yaml.safe_dump(metadata["offered_qos_profiles"])
    return document


def test_rosbag2s_own_version_4_profile_is_read_as_a_string_up_to_version_8_only():
    for version in (4, 8, 9):
        document = as_version(version)
        document["rosbag2_bagfile_information"]["topics_with_message_count"][0]["topic_metadata"][
            "offered_qos_profiles"] = VERSION_4_PROFILES
        text = yaml.safe_dump(document)
        if version == 9:
            with pytest.raises(Refused, match="offered_qos_profiles: a scalar '- history: 1.*', not a sequence"):
                decode_metadata_text(text)
        else:
            (profile,) = decode_metadata_text(text)["topics"][0]["offered_qos_profiles"]
            assert (profile["form"], profile["history"], profile["depth"], profile["reliability"]) == (
                "integers", "keep_last", 10, "reliable")


# (field, the version that introduced it): absent one version before, refused from it on
GATES = [("compression_format", 3), ("compression_mode", 3), ("files", 5), ("custom_data", 6), ("ros_distro", 8),
         ("topic_metadata.type_description_hash", 7), ("topic_metadata.offered_qos_profiles", 4)]


@pytest.mark.parametrize("field, since", GATES)
def test_each_field_is_required_from_the_version_that_introduced_it(field, since):
    for version in (since - 1, since):
        document = as_version(version)
        info = document["rosbag2_bagfile_information"]
        if field.startswith("topic_metadata."):
            del info["topics_with_message_count"][0]["topic_metadata"][field.split(".")[1]]
            where = f"topics_with_message_count[0].{field}"
        else:
            del info[field]
            where = field
        if version < since:
            assert decode_metadata_text(yaml.safe_dump(document))["version"] == version
        else:
            with pytest.raises(Refused) as refusal:
                decode_metadata_text(yaml.safe_dump(document))
            assert str(refusal.value) == f"metadata.yaml: {where}: missing (InvalidNode)"


ALWAYS = ["version", "storage_identifier", "duration", "starting_time", "message_count", "topics_with_message_count",
          "relative_file_paths"]


@pytest.mark.parametrize("field", ALWAYS)
def test_the_fields_of_every_version_are_required(field):
    document = as_version(1)
    del document["rosbag2_bagfile_information"][field]
    with pytest.raises(Refused) as refusal:
        decode_metadata_text(yaml.safe_dump(document))
    assert str(refusal.value) == f"metadata.yaml: {field}: missing (InvalidNode)"


PROFILE = "            "   # the indentation of a profile's keys in JAZZY_V9
# (text in JAZZY_V9, replacement, the decoded value or the refusal): yaml-cpp's conversions
# and rosbag2's reading of each field
CASES = {
    "count quoted": ("  message_count: 1\n  topics", "  message_count: '12'\n  topics", ("message_count", 12)),
    "count hex": ("  message_count: 1\n  topics", "  message_count: 0x1f\n  topics", ("message_count", 31)),
    "count octal": ("  message_count: 1\n  topics", "  message_count: 017\n  topics", ("message_count", 15)),
    "count underscore": ("  message_count: 1\n  topics", "  message_count: 1_000\n  topics",
                         "message_count: a scalar '1_000', not a uint64_t"),
    "count negative": ("  message_count: 1\n  topics", "  message_count: -1\n  topics",
                       "message_count: a scalar '-1', not a uint64_t"),
    "count float": ("  message_count: 1\n  topics", "  message_count: 1.0\n  topics",
                    "message_count: a scalar '1.0', not a uint64_t"),
    "version text": ("  version: 9", "  version: nine", "version: a scalar 'nine', not an int"),
    "duration scalar": ("  duration:\n    nanoseconds: 70653944\n  starting", "  duration: 70653944\n  starting",
                        "duration: a scalar '70653944', not a mapping with nanoseconds (BadSubscript)"),
    "name null": ("name: /test_topic1", "name: ~", ("topic name", "null")),
    "topics mapping": ("  topics_with_message_count:\n", "  topics_with_message_count: {}\n  moved:\n",
                       "topics_with_message_count: a map, not a sequence"),
    "qos empty": (None, "[]", ("profiles", [])),
    "qos null": (None, "~", "offered_qos_profiles: a null, not a sequence"),
    "qos string": (None, "'- history: keep_all'",
                   "offered_qos_profiles: a scalar '- history: keep_all', not a sequence"),
    "history unknown int": ("- history: unknown", "- history: 3",
                            "reliability: a scalar 'reliable', not an int"),
    "history out of range": ("- history: unknown", "- history: 7",
                             "history: '7' is none of the names rosbag2 writes"),
    "reliability capitalized": ("reliability: reliable", "reliability: Reliable",
                                "reliability: 'Reliable' is none of the names rosbag2 writes (system_default, "
                                "reliable, best_effort, unknown, best_available): "
                                "rmw_qos_reliability_policy_from_str takes it as UNKNOWN"),
    "durability unknown": ("durability: volatile", "durability: unknown", ("durability", "unknown")),
    "liveliness by node": ("liveliness: automatic", "liveliness: manual_by_node",
                           "liveliness: 'manual_by_node' is none of the names"),
    "history keep_last reads depth": (f"- history: unknown\n{PROFILE}depth: 0",
                                      f"- history: keep_last\n{PROFILE}depth: 0x10", ("depth", 16)),
    "depth too large": (f"- history: unknown\n{PROFILE}depth: 0",
                        f"- history: keep_last\n{PROFILE}depth: 2147483648",
                        "depth: a scalar '2147483648', not an int"),
    "depth unread otherwise": (f"{PROFILE}depth: 0", f"{PROFILE}depth: lots", ("depth", None)),
    "deadline scalar": (f"{PROFILE}deadline:\n{PROFILE}  sec: 9223372036\n{PROFILE}  nsec: 854775807",
                        f"{PROFILE}deadline: 0", "deadline: a scalar '0', not a mapping with sec (BadSubscript)"),
    "deadline negative": (f"{PROFILE}deadline:\n{PROFILE}  sec: 9223372036", f"{PROFILE}deadline:\n{PROFILE}  sec: -1",
                          "deadline.sec: a scalar '-1', not a uint64_t"),
    "lifespan without nsec": (f"{PROFILE}lifespan:\n{PROFILE}  sec: 9223372036\n{PROFILE}  nsec: 854775807",
                              f"{PROFILE}lifespan:\n{PROFILE}  sec: 1", "lifespan.nsec: missing (InvalidNode)"),
    "avoid yes": ("avoid_ros_namespace_conventions: false", "avoid_ros_namespace_conventions: Yes", ("avoid", True)),
    "avoid upper": ("avoid_ros_namespace_conventions: false", "avoid_ros_namespace_conventions: OFF", ("avoid", False)),
    "avoid mixed case": ("avoid_ros_namespace_conventions: false", "avoid_ros_namespace_conventions: fALSE",
                         "avoid_ros_namespace_conventions: a scalar 'fALSE', not a bool"),
    "avoid number": ("avoid_ros_namespace_conventions: false", "avoid_ros_namespace_conventions: 0",
                     "avoid_ros_namespace_conventions: a scalar '0', not a bool"),
    "custom data mapping": ("  custom_data: ~", "  custom_data:\n    stopped: yes\n    lost: 0", ("custom_data",
                                                                                                 {"stopped": "yes",
                                                                                                  "lost": "0"})),
    "custom data list": ("  custom_data: ~", "  custom_data: [a]",
                         "custom_data: a sequence, not a mapping (its entries have no key: InvalidNode)"),
    "custom data nested": ("  custom_data: ~", "  custom_data:\n    a: {b: c}", "custom_data.a: a map, not a string"),
    "file paths scalar": ("  relative_file_paths:\n    - bag_0.mcap", "  relative_file_paths: bag_0.mcap",
                          "relative_file_paths: a scalar 'bag_0.mcap', not a sequence"),
    "not yaml": ("  version: 9", "  version: [9", "not YAML"),
}
DECODED = {"message_count": lambda info: info["message_count"],
           "topic name": lambda info: info["topics"][0]["name"],
           "profiles": lambda info: info["topics"][0]["offered_qos_profiles"],
           "durability": lambda info: info["topics"][0]["offered_qos_profiles"][0]["durability"],
           "depth": lambda info: info["topics"][0]["offered_qos_profiles"][0]["depth"],
           "avoid": lambda info: info["topics"][0]["offered_qos_profiles"][0]["avoid_ros_namespace_conventions"],
           "custom_data": lambda info: info["custom_data"]}


@pytest.mark.parametrize("case", CASES)
def test_each_field_is_converted_by_yaml_cpps_rules(case):
    old, new, expected = CASES[case]
    if old is None:   # the whole offered_qos_profiles value
        text = with_profiles(new)
    else:
        assert JAZZY_V9.count(old) == 1, old
        text = JAZZY_V9.replace(old, new)
    if isinstance(expected, tuple):
        field, value = expected
        assert DECODED[field](decode_metadata_text(text)) == value
    else:
        with pytest.raises(Refused) as refusal:
            decode_metadata_text(text)
        assert expected in str(refusal.value)


@pytest.mark.parametrize("version", [8, 9])
def test_the_checker_accepts_bags_of_another_writer_for_jazzy(tmp_path, version):
    """rosbags' writer, which follows rosbag2's formats: version 8 (QoS as a string of integers)
    and 9 (a sequence of names), custom_data null."""
    from rosbags.interfaces import Qos, QosLiveliness, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    clock, stamp = store.types["rosgraph_msgs/msg/Clock"], store.types["builtin_interfaces/msg/Time"]
    qos = Qos(QosHistory.KEEP_LAST, 10, QosReliability.BEST_EFFORT, QosDurability.TRANSIENT_LOCAL, QosTime(1, 5),
              QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)
    with Writer(tmp_path / "bag", version=version, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=store,
                                           offered_qos_profiles=[qos])
        for k in range(10):
            writer.write(connection, k * 200_000, store.serialize_cdr(clock(clock=stamp(sec=0, nanosec=k * 200_000)),
                                                                      "rosgraph_msgs/msg/Clock"))
    read = check_bag(tmp_path / "bag")
    (profile,) = read.metadata["topics"][0]["offered_qos_profiles"]
    assert profile["form"] == ("names" if version == 9 else "integers")
    assert (profile["history"], profile["depth"], profile["reliability"], profile["durability"], profile["deadline"],
            profile["liveliness"]) == ("keep_last", 10, "best_effort", "transient_local", (1, 5), "automatic")
    (file,) = read.files.values()
    assert file.offered_qos_profiles["/clock"] == [dict(profile, form=file.offered_qos_profiles["/clock"][0]["form"])]
    assert file.message_counts == {"/clock": 10}
