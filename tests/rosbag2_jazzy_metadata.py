"""A bag as rosbag2 on ROS 2 Jazzy reads it: a checker that follows the decoder and reader of
``ros2 bag info`` and ``ros2 bag play`` rule by rule, and refuses (``Refused``: one line naming
the field, what is wrong and the source line that throws) what they would throw on.

No rosbag2 can be installed here (there are no wheels for it), so this is a reading of its
source, in its order, from these versions: ros2/rosbag2 branch jazzy (64717ee8), ros2/rmw
branch jazzy (c90c2970), yaml-cpp 0.8.0 (f7320141, what yaml_cpp_vendor builds on Jazzy).

rosbag2_storage/src/rosbag2_storage/metadata_io.cpp 40-56, MetadataIo::read_metadata:
    YAML::LoadFile(<bag>/metadata.yaml)["rosbag2_bagfile_information"].as<BagMetadata>().
rosbag2_storage/include/rosbag2_storage/yaml.hpp
    277-307  convert<BagMetadata>::decode: version as<int>; storage_identifier as<std::string>;
             duration and starting_time (228-232, 245-251: nanoseconds, nanoseconds_since_epoch
             as<uint64_t>); message_count as<uint64_t>; topics_with_message_count (179-191: a
             sequence); relative_file_paths as<std::vector<std::string>>; from version 3
             compression_format and compression_mode, as<std::string>; from 5 files (207-215:
             path as<std::string>, starting_time, duration, message_count as<uint64_t>); from 6
             custom_data (61-67: every key and value as<std::string>); from 8 ros_distro.
    158-164  convert<TopicInformation>::decode: topic_metadata, message_count as<uint64_t>.
    125-143  convert<TopicMetadata>::decode: name, type, serialization_format as<std::string>;
             from version 9 offered_qos_profiles through decode_for_version<std::vector<
             rclcpp::QoS>>, which throws TypedBadConversion unless it is a YAML sequence;
             versions 4-8 as<std::string>, then to_rclcpp_qos_vector; from 7
             type_description_hash as<std::string>.
rosbag2_storage/include/rosbag2_storage/qos.hpp 101-115, decode_for_version: throws on an
    undefined node and on a decode that returns false.
rosbag2_storage/src/rosbag2_storage/qos.cpp
    447-452  to_rclcpp_qos_vector: "" is no profile, anything else YAML::Load-ed and decoded as
             a sequence of profiles.
    260-275  convert<std::vector<rclcpp::QoS>>::decode: false unless IsSequence().
    167-213  convert<rclcpp::QoS>::decode: ``history`` convertible to an int in 0..3
             (RMW_QOS_POLICY_HISTORY_SYSTEM_DEFAULT..UNKNOWN) is the integer form of versions
             <= 8, and reliability, durability, liveliness are read as<int>; otherwise all four
             as<std::string> through rmw_qos_*_policy_from_str (57-127); depth as<int>, for
             keep_last only; deadline, lifespan, liveliness_lease_duration (137-149: sec and
             nsec as<uint64_t>; Foxy's three "infinite" values become RMW_DURATION_INFINITE);
             avoid_ros_namespace_conventions as<bool>.
    151-165  convert<rclcpp::QoS>::encode for version 9, what a Jazzy recorder writes: the nine
             keys of ENCODED_KEYS, each policy by its rmw_qos_*_policy_to_str name or
             "unknown" (45-119).
rmw/src/qos_string_conversions.c 46-114 (to_str) and 153-224 (from_str): the names, exact
    matches; from_str gives *_UNKNOWN for any other string, without an error. rmw/include/rmw/
    types.h 370-514: the enum values. The decoder thus takes a misspelt name silently as
    UNKNOWN; this checker refuses every name rosbag2 cannot have written (any but the to_str
    names and "unknown"), and every integer that is no value of the enum.
rosbag2_cpp/src/rosbag2_cpp/readers/sequential_reader.cpp 35-58, 86-140, SequentialReader::open
    (ros2 bag play): relative_file_paths resolved against the bag directory (its parent before
    version 4; an absolute path as it is), each opened by the storage_identifier's plugin; one
    serialization format for every topic. rosbag2_py/src/rosbag2_py/_info.cpp 44-53 (ros2 bag
    info -v): opens "<bag>/" + each files[].path.
rosbag2_storage_mcap/src/mcap_storage.cpp 414-504 and 699-709, MCAPStorage::read_metadata
    (ros2 bag info on a lone .mcap, info -v, the reader's topic list): readSummary (a scan when
    the file has no summary), statistics().value(), each channel's schema, each channel's
    offered_qos_profiles text through to_rclcpp_qos_vector, a "rosbag2" metadata record's
    serialized_metadata through convert<BagMetadata>::decode (its root is the BagMetadata).
yaml-cpp 0.8.0: what as<T>() accepts (``Node`` and the as_* functions below):
    include/yaml-cpp/node/impl.h 58, 82, 138-160, 325: a key that is not there is a "zombie"
    node, and converting it or indexing into it throws InvalidNode; as<std::string> of a null
    is "null"; detail/impl.h 118-140: indexing a scalar throws BadSubscript, a null or a
    sequence by a name gives a zombie; convert.h 69-78 (strings: scalars), 168-226 (numbers:
    a scalar read by an iostream without the decimal flag, so 0x1f is hex and 017 octal, no
    leading blank, trailing blanks only, no '-' for unsigned types, in the type's range),
    302-320 (sequences); src/convert.cpp 27-76 (bool: y/n, yes/no, true/false, on/off in
    lower, upper or capitalized case); src/null.cpp and src/singledocparser.cpp 98 (a plain
    scalar "", "~", "null", "Null", "NULL" without a tag is null).

The YAML is parsed by PyYAML's composer (the node tree with each scalar's text, not resolved to
Python values) and the scalars are converted by yaml-cpp's rules: a quoted "5" is a number and
1_000 is not, as for yaml-cpp.
"""

from dataclasses import dataclass
from pathlib import Path
import re

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
import yaml


class Refused(Exception):
    """rosbag2 Jazzy throws here (or, for a policy name, takes it silently as UNKNOWN)."""


# rmw/include/rmw/types.h 370-514 (values) and rmw/src/qos_string_conversions.c (names)
POLICIES = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"},
    "liveliness": {0: "system_default", 1: "automatic", 2: "manual_by_node", 3: "manual_by_topic", 4: "unknown",
                   5: "best_available"},
}
# what qos.cpp 45-119 can write for version 9: the to_str names (MANUAL_BY_NODE has none) and "unknown"
POLICY_NAMES = {policy: [name for name in values.values() if name != "manual_by_node"]
                for policy, values in POLICIES.items()}
ENCODED_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                "liveliness_lease_duration", "avoid_ros_namespace_conventions")   # qos.cpp 151-165
DURATION_INFINITE = (9223372036, 854775807)   # rmw/time.h RMW_DURATION_INFINITE
FOXY_INFINITE = {(9223372036, 854775807), (0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}   # qos.cpp 37-39
STORAGE_PLUGINS = ("mcap",)   # the plugin modelled here (Jazzy also ships sqlite3)
NULL_TEXTS = ("", "~", "null", "Null", "NULL")
BLANKS = " \t\n\v\f\r"
INTEGER = re.compile(rf"([+-]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)[{BLANKS}]*\Z")
BOOLEANS = {"y": True, "n": False, "yes": True, "no": False, "true": True, "false": False, "on": True,
            "off": False}


@dataclass(frozen=True)
class Node:
    """A node as yaml-cpp sees it: a PyYAML node, or None for a key that is not there (a zombie);
    ``path`` names it in the messages."""
    raw: object
    path: str

    @property
    def kind(self) -> str:
        raw = self.raw
        if raw is None:
            return "missing"
        if isinstance(raw, yaml.ScalarNode):
            plain_null = raw.tag == "tag:yaml.org,2002:null" and raw.style is None and raw.value in NULL_TEXTS
            return "null" if plain_null else "scalar"
        return "sequence" if isinstance(raw, yaml.SequenceNode) else "map"

    def __getitem__(self, key: str) -> "Node":
        """``node[key]`` on a const node (yaml-cpp impl.h 325, detail/impl.h 118-140)."""
        path = f"{self.path}.{key}" if self.path else key
        if self.kind == "missing":
            raise Refused(f"{self.path}: missing (InvalidNode)")
        if self.kind == "scalar":
            raise Refused(f"{self.path or 'the document'}: a scalar {self.raw.value!r}, not a mapping with {key} "
                          "(BadSubscript)")
        if self.kind == "map":
            for key_node, value in self.raw.value:
                if Node(key_node, "").kind == "scalar" and key_node.value == key:
                    return Node(value, path)
        return Node(None, path)

    def elements(self) -> list["Node"]:
        return [Node(raw, f"{self.path}[{index}]") for index, raw in enumerate(self.raw.value)]

    def missing(self) -> Refused:
        return Refused(f"{self.path}: missing (InvalidNode)")

    def bad(self, wanted: str) -> Refused:
        if self.kind == "scalar":
            text = self.raw.value
            got = f"a scalar {text if len(text) <= 30 else text[:27] + '...'!r}"
        else:
            got = f"a {self.kind}"
        return Refused(f"{self.path}: {got}, not {wanted} (TypedBadConversion)")


def load(text: str) -> Node:
    """YAML::Load: the first document (an empty one is null)."""
    try:
        document = next(yaml.compose_all(text, Loader=yaml.SafeLoader), None)
    except yaml.YAMLError as error:
        raise Refused(f"not YAML ({str(error).splitlines()[0]}: YAML::ParserException)") from None
    return Node(document if document is not None else yaml.ScalarNode("tag:yaml.org,2002:null", ""), "")


def as_string(node: Node) -> str:
    """as<std::string> (impl.h 138-150)."""
    if node.kind == "missing":
        raise node.missing()
    if node.kind == "null":
        return "null"
    if node.kind != "scalar":
        raise node.bad("a string")
    return node.raw.value


def _integer(node: Node, bits: int, signed: bool) -> int | None:
    """convert<int/uint64_t>::decode (convert.h 168-226), None where it returns false."""
    if node.kind != "scalar":
        return None
    text = node.raw.value
    match = INTEGER.match(text)
    if not match or (not signed and text.startswith("-")):
        return None
    digits = match[2]
    base = 16 if digits[:2] in ("0x", "0X") else 8 if len(digits) > 1 and digits[0] == "0" else 10
    value = int(digits, base) * (-1 if match[1] == "-" else 1)
    low, high = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    return value if low <= value <= high else None


def as_int(node: Node) -> int:
    if node.kind == "missing":
        raise node.missing()
    value = _integer(node, 32, True)
    if value is None:
        raise node.bad("an int")
    return value


def as_uint64(node: Node) -> int:
    if node.kind == "missing":
        raise node.missing()
    value = _integer(node, 64, False)
    if value is None:
        raise node.bad("a uint64_t")
    return value


def as_bool(node: Node) -> bool:
    """convert<bool>::decode (src/convert.cpp 27-76)."""
    if node.kind == "missing":
        raise node.missing()
    text = node.raw.value if node.kind == "scalar" else None
    lower, upper = (lambda s: all("a" <= c <= "z" for c in s)), (lambda s: all("A" <= c <= "Z" for c in s))
    flexible = text is not None and (lower(text) or ("A" <= text[:1] <= "Z" and (lower(text[1:]) or upper(text[1:]))))
    if not flexible or text.lower() not in BOOLEANS:
        raise node.bad("a bool")
    return BOOLEANS[text.lower()]


def as_sequence(node: Node, wanted: str) -> list[Node]:
    """A std::vector's decode (convert.h 302-320; yaml.hpp 179-191; qos.cpp 260-275): false, so
    TypedBadConversion, unless the node is a sequence."""
    if node.kind == "missing":
        raise node.missing()
    if node.kind != "sequence":
        raise node.bad(f"a sequence ({wanted})")
    return node.elements()


def as_nanoseconds(node: Node, key: str) -> int:
    """std::chrono durations and time points (yaml.hpp 228-232, 245-251)."""
    if node.kind == "missing":
        raise node.missing()
    return as_uint64(node[key])


def as_custom_data(node: Node) -> dict:
    """convert<std::unordered_map<std::string, std::string>>::decode (yaml.hpp 61-67): it iterates
    the node (nothing for a null or a scalar; a sequence's entries have no key: InvalidNode)."""
    if node.kind == "missing":
        raise node.missing()
    if node.kind == "sequence" and node.raw.value:
        raise Refused(f"{node.path}: a sequence, not a mapping (its entries have no key: InvalidNode)")
    pairs = node.raw.value if node.kind == "map" else []
    data = {}
    for key, value in pairs:
        name = as_string(Node(key, f"{node.path} key"))
        data.setdefault(name, as_string(Node(value, f"{node.path}.{name}")))
    return data


def _policy(node: Node, policy: str, integer_form: bool) -> str:
    """One policy: as<int> in the integer form (qos.cpp 187-190), else as<std::string> through
    rmw_qos_*_policy_from_str (qos.cpp 57-127)."""
    if integer_form:
        value = as_int(node)
        if value not in POLICIES[policy]:
            raise Refused(f"{node.path}: {value} is no rmw_qos_{policy}_policy_e value ({sorted(POLICIES[policy])})")
        return POLICIES[policy][value]
    if node.kind == "missing":
        raise node.missing()
    name = as_string(node)
    if name not in POLICY_NAMES[policy]:
        raise Refused(f"{node.path}: {name!r} is none of the names rosbag2 writes ({', '.join(POLICY_NAMES[policy])}): "
                      f"rmw_qos_{policy}_policy_from_str takes it as UNKNOWN")
    return name


def _duration(node: Node) -> tuple[int, int]:
    """convert<rmw_time_t>::decode (qos.cpp 137-149)."""
    if node.kind == "missing":
        raise node.missing()
    value = (as_uint64(node["sec"]), as_uint64(node["nsec"]))
    return DURATION_INFINITE if value in FOXY_INFINITE else value


def decode_qos(node: Node) -> dict:
    """convert<rclcpp::QoS>::decode (qos.cpp 167-213), in its order. ``form`` says which of the
    two it found; ``keys`` are the mapping's keys, for a comparison with ENCODED_KEYS."""
    history_node = node["history"]
    if history_node.kind == "missing":   # convert<int>::decode calls Type() on it: InvalidNode
        raise history_node.missing()
    history_int = _integer(history_node, 32, True)
    integer_form = history_int is not None and 0 <= history_int <= 3
    history = POLICIES["history"][history_int] if integer_form else _policy(history_node, "history", False)
    profile = {"form": "integers" if integer_form else "names", "history": history}
    for policy in ("reliability", "durability", "liveliness"):
        profile[policy] = _policy(node[policy], policy, integer_form)
    profile["depth"] = as_int(node["depth"]) if history == "keep_last" else None
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        profile[key] = _duration(node[key])
    profile["avoid_ros_namespace_conventions"] = as_bool(node["avoid_ros_namespace_conventions"])
    profile["keys"] = tuple(key.value for key, _ in node.raw.value)
    return profile


def decode_qos_sequence(node: Node) -> list[dict]:
    """decode_for_version<std::vector<rclcpp::QoS>> (qos.hpp 101-115, qos.cpp 260-275)."""
    return [decode_qos(profile) for profile in as_sequence(node, "the offered QoS profiles")]


def decode_qos_text(text: str, where: str) -> list[dict]:
    """to_rclcpp_qos_vector (qos.cpp 447-452)."""
    if text == "":
        return []
    try:
        document = load(text)
    except Refused as refusal:
        raise Refused(f"{where}: {refusal}") from None
    return decode_qos_sequence(Node(document.raw, where))


def decode_topic(node: Node, version: int) -> dict:
    """convert<TopicInformation> and convert<TopicMetadata>::decode (yaml.hpp 158-164, 125-143)."""
    metadata = node["topic_metadata"]
    if metadata.kind == "missing":   # decode_for_version: not defined
        raise metadata.missing()
    topic = {key: as_string(metadata[key]) for key in ("name", "type", "serialization_format")}
    qos = metadata["offered_qos_profiles"]
    if version >= 9:
        topic["offered_qos_profiles"] = decode_qos_sequence(qos)
    elif version >= 4:
        topic["offered_qos_profiles"] = decode_qos_text(as_string(qos), qos.path)
    topic["type_description_hash"] = as_string(metadata["type_description_hash"]) if version >= 7 else ""
    topic["message_count"] = as_uint64(node["message_count"])
    return topic


def decode_file(node: Node) -> dict:
    """convert<FileInformation>::decode (yaml.hpp 207-215)."""
    return {"path": as_string(node["path"]),
            "starting_time": as_nanoseconds(node["starting_time"], "nanoseconds_since_epoch"),
            "duration": as_nanoseconds(node["duration"], "nanoseconds"),
            "message_count": as_uint64(node["message_count"])}


def decode_bag_metadata(node: Node) -> dict:
    """convert<BagMetadata>::decode (yaml.hpp 277-307), in its order, with its version gates."""
    if node.kind == "missing":
        raise node.missing()
    version = as_int(node["version"])
    info = {"version": version, "storage_identifier": as_string(node["storage_identifier"]),
            "duration": as_nanoseconds(node["duration"], "nanoseconds"),
            "starting_time": as_nanoseconds(node["starting_time"], "nanoseconds_since_epoch"),
            "message_count": as_uint64(node["message_count"])}
    info["topics"] = [decode_topic(topic, version)
                      for topic in as_sequence(node["topics_with_message_count"], "the topics")]
    info["relative_file_paths"] = [as_string(name) for name in as_sequence(node["relative_file_paths"], "file names")]
    if version >= 3:
        info["compression_format"] = as_string(node["compression_format"])
        info["compression_mode"] = as_string(node["compression_mode"])
    if version >= 5:
        info["files"] = [decode_file(entry) for entry in as_sequence(node["files"], "the files")]
    if version >= 6:
        info["custom_data"] = as_custom_data(node["custom_data"])
    if version >= 8:
        info["ros_distro"] = as_string(node["ros_distro"])
    return info


def decode_metadata_text(text: str, where: str = "metadata.yaml") -> dict:
    """MetadataIo::read_metadata (metadata_io.cpp 40-56) on the text of a metadata.yaml; the
    fields are named from rosbag2_bagfile_information down."""
    try:
        info = load(text)["rosbag2_bagfile_information"]
        return decode_bag_metadata(Node(info.raw, "") if info.raw is not None else info)
    except Refused as refusal:
        raise Refused(f"{where}: {refusal}") from None


@dataclass
class McapFile:
    """What MCAPStorage::read_metadata finds in one file: the offered QoS profiles of each channel's
    topic, message counts per topic, and the decoded "rosbag2" metadata records."""
    offered_qos_profiles: dict
    message_counts: dict
    rosbag2_records: list


def read_mcap(file: Path) -> McapFile:
    """MCAPStorage::open (READ_ONLY) and read_metadata (mcap_storage.cpp 414-504, 699-709)."""
    if not file.is_file():
        raise Refused(f"{file}: not there (MCAPStorage::open: the file cannot be opened)")
    with open(file, "rb") as stream:
        try:
            reader = make_reader(stream)
            summary = reader.get_summary()
            if summary is None:   # readSummary(AllowFallbackScan): the records themselves
                schemas, channels, counts = _scan(file)
            elif summary.statistics is None:
                raise Refused(f"{file}: the summary has no Statistics record (statistics().value() throws)")
            else:
                schemas, channels = summary.schemas, summary.channels
                counts = summary.statistics.channel_message_counts
            records = [record.metadata for record in reader.iter_metadata() if record.name == "rosbag2"]
        except (McapError, ValueError, EOFError) as error:
            raise Refused(f"{file}: not a readable MCAP file ({error})") from None
    decoded = []
    for index, record in enumerate(records):
        text = record.get("serialized_metadata", "")
        if text:
            try:
                decoded.append(decode_bag_metadata(load(text)))
            except Refused as refusal:
                raise Refused(f"{file}: rosbag2 metadata record {index}: {refusal}") from None
    # the channels' texts are decoded with the records' version (8 without one), which does not
    # matter: convert<rclcpp::QoS>::decode finds the form itself (qos.cpp 174-185)
    profiles, message_counts = {}, {}
    for channel_id, channel in sorted(channels.items()):
        if channel.schema_id not in schemas:
            raise Refused(f"{file}: channel {channel.topic}: Could not find schema for topic {channel.topic}")
        if "offered_qos_profiles" in channel.metadata:
            where = f"{file}: channel {channel.topic} offered_qos_profiles"
            profiles[channel.topic] = decode_qos_text(channel.metadata["offered_qos_profiles"], where)
        message_counts[channel.topic] = counts.get(channel_id, 0)
    return McapFile(profiles, message_counts, decoded)


def _scan(file: Path):
    schemas, channels, counts = {}, {}, {}
    with open(file, "rb") as stream:
        for record in StreamReader(stream, skip_magic=False).records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
    return schemas, channels, counts


@dataclass
class JazzyBag:
    """A bag directory as ros2 bag info (``metadata``, the decoded metadata.yaml) and ros2 bag
    play and info -v (``files``: each file they open, by its path, read by the MCAP plugin) read it."""
    metadata: dict
    files: dict


def check_bag(directory) -> JazzyBag:
    """Read a bag directory as ros2 bag info, info -v and play do on Jazzy; Refused where they throw."""
    directory = Path(directory)
    path = directory / "metadata.yaml"
    if not path.is_file():
        raise Refused(f"{directory}: Could not find metadata in bag directory (info.cpp 36-59)")
    info = decode_metadata_text(path.read_text(), str(path))
    if info["storage_identifier"] not in STORAGE_PLUGINS:
        raise Refused(f"{path}: storage_identifier {info['storage_identifier']!r}: not modelled by this checker")
    if info.get("compression_format"):
        raise Refused(f"{path}: compression_format {info['compression_format']!r}: not modelled by this checker")
    if not info["relative_file_paths"]:
        raise Refused(f"{path}: relative_file_paths is empty: ros2 bag play has no file to open "
                      "(\"No file paths were found in metadata.\")")
    formats = {topic["serialization_format"] for topic in info["topics"]}
    if len(formats) > 1:
        raise Refused(f"{path}: Topics with different rmw serialization format have been found ({sorted(formats)})")
    base = directory if info["version"] >= 4 else directory.parent
    opened = [base / name for name in info["relative_file_paths"]]   # an absolute name as it is
    opened += [Path(f"{directory}/{entry['path']}") for entry in info.get("files", [])]   # ros2 bag info -v
    return JazzyBag(info, {file: read_mcap(file) for file in dict.fromkeys(opened)})
