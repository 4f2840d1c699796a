"""Bags in the rosbag2 layout: a directory with ``<name>_0.mcap`` (and, split, ``<name>_1.mcap``,
...) and ``metadata.yaml``.

A directory is read as rosbag2 reads it, through its metadata.yaml (``bag_metadata``: what
rosbag2 refuses is refused in one line), its files one bag; a lone .mcap file is read from its own
records. Every reader goes through one streaming reader (``bag_reader.BagReader``).

The MCAP file has profile ``ros2``, ``ros2msg`` schemas with their dependencies, ``cdr``
messages, channel metadata ``offered_qos_profiles``, zstd chunks, message indexes and a
summary, as ``ros2 bag record -s mcap`` writes them; log and publish times are simulated time.
Messages are stored as received (serialized CDR), so nothing is re-encoded on the way.
metadata.yaml is version 9 as rosbag2 Jazzy writes it: each topic's ``offered_qos_profiles`` a
YAML sequence of profiles with the rmw policy names; the MCAP channel metadata holds the same
sequence as YAML text (what rosbag2_storage_mcap writes and parses).
"""

from dataclasses import dataclass
import fcntl
import heapq
import itertools
from pathlib import Path
import os
import pickle
import re
import struct
import subprocess
import sys

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType
import yaml

from wire_core.outputs import Outputs
from wire_core.validation import ConfigError, filesystem_path, read_yaml

from .bag_reader import BagReader, scan
from .errors import BagError
from .mcap_messages import add_message, fast_writer


CHUNK_SIZE = 256 * 1024  # bytes: after a SIGKILL at most one chunk (~0.1 s of a run) is lost
# ns of log time the writer holds messages back to write them in log-time order, the bag's one
# reordering: a recorder receives them a little out of order (a composed run's by topic, 100 ticks at a
# time: 20 ms; the shared topics, several publishers, up to the recorder's SHARED_WINDOW = half this)
REORDER_WINDOW = 2_000_000_000
# The run description's note that /parameter_events are logged at the tick from which each change
# applies (the recorder's rule; a replay needs it to apply them there)
EVENT_TIMES_KEY, EVENT_TIMES = "parameter_event_times", "the tick each change applies from"
SEPARATOR = "=" * 80 + "\n"
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
              "uint32", "int64", "uint64", "string", "wstring"}


def bag_paths(path) -> tuple[Path, Path]:
    """(bag directory, its .mcap file) for a bag directory, a .mcap file, or a new name."""
    path = Path(path)
    if path.suffix == ".mcap":
        return (path.parent, path) if path.is_file() else (path.with_suffix(""), path.with_suffix("") / f"{path.stem}_0.mcap")
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagError(f"{path}: no .mcap file in this bag directory")
        return path, files[0]
    return path, path / f"{path.name}_0.mcap"


def message_definition(type_name: str) -> str:
    """The ros2msg schema text of ``pkg/msg/Type``: its .msg file, then every dependency once."""
    seen, parts, pending = set(), [], [type_name]
    while pending:
        name = pending.pop(0)
        if name in seen:
            continue
        seen.add(name)
        package, _, message = name.partition("/msg/")
        try:
            text = (Path(get_package_share_directory(package)) / "msg" / f"{message}.msg").read_text()
        except (PackageNotFoundError, OSError):
            raise BagError(f"{name}: message definition not found") from None
        parts.append(text if not parts else f"{SEPARATOR}MSG: {package}/{message}\n{text}")
        for field_type in re.findall(r"^\s*([A-Za-z_][\w/]*)(?:\[[^\]]*\])?\s+\w", text, re.MULTILINE):
            if field_type in PRIMITIVES or field_type.startswith("string<") or "=" in field_type:
                continue
            if "/" not in field_type:
                field_type = f"{package}/{field_type}"
            if field_type == "Header":
                field_type = "std_msgs/Header"
            dependency_package, _, dependency = field_type.partition("/")
            pending.append(f"{dependency_package}/msg/{dependency.split('/')[-1]}")
    return "".join(parts)


def stamp_ns(data: bytes) -> int:
    """Simulated time of a serialized message whose first field is a Time (every type recorded here):
    bytes 4..12 after the CDR encapsulation header."""
    little = data[1] == 1
    sec, nanosec = struct.unpack("<iI" if little else ">iI", data[4:12])
    return sec * 1_000_000_000 + nanosec


class _PlainDumper(yaml.SafeDumper):
    """YAML without anchors and aliases (rosbag2 writes each QoS field out)."""

    def ignore_aliases(self, data):
        return True


def _plain_yaml(data) -> str:
    return yaml.dump(data, Dumper=_PlainDumper, sort_keys=False)


def offered_qos_profiles(profile) -> list[dict]:
    """A publisher's QoSProfile as rosbag2 Jazzy records it (rosbag2_storage qos.cpp,
    ``convert<rclcpp::QoS>::encode`` for version 9): policies by their rmw names
    (``rmw_qos_*_policy_to_str``, which are rclpy's short keys), durations as {sec, nsec}
    ({0, 0}: unspecified, the rmw default)."""
    def duration(value) -> dict:
        sec, nsec = divmod(value.nanoseconds, 1_000_000_000)
        return {"sec": sec, "nsec": nsec}
    return [{"history": profile.history.short_key, "depth": int(profile.depth),
             "reliability": profile.reliability.short_key, "durability": profile.durability.short_key,
             "deadline": duration(profile.deadline), "lifespan": duration(profile.lifespan),
             "liveliness": profile.liveliness.short_key,
             "liveliness_lease_duration": duration(profile.liveliness_lease_duration),
             "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions)}]


class BagWriter:
    """Writes one bag, in log-time order: each message is held until one REORDER_WINDOW later in log
    time has come (at most REORDER_WINDOW of messages in memory), so messages given no more than
    REORDER_WINDOW behind the newest given before them are written in log-time order (equal log
    times in the order given); one given later than that is written at once (out of order, which
    MCAP allows and every reader here sorts). Split as rosbag2's SequentialWriter
    splits (``ros2 bag record --max-bag-size/--max-bag-duration``): before a message, once the file
    holds ``max_bag_size`` bytes or the message is more than ``max_bag_duration`` s after the
    file's first, the file is completed and ``NAME_<n>.mcap`` opened; metadata.yaml is then written
    (replaced atomically) listing the files completed so far, and at ``close`` all of them. A file
    that exists is never replaced."""

    def __init__(self, path, metadata: dict | None = None, max_bag_size: int = 0, max_bag_duration: float = 0.0):
        self.directory, self.file = bag_paths(path)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.description = {key: str(value) for key, value in (metadata or {}).items()}
        self.max_bag_size, self.max_bag_duration = int(max_bag_size), round(max_bag_duration * 1e9)
        self.topics = {}     # topic -> [type, offered QoS profiles, count]
        self.files = []      # per file: [name, first log time, last log time, messages] (rosbag2's FileInformation)
        self.held = []       # heap of (log time, arrival, topic, data) not written yet
        self.arrivals = 0
        self.first = self.last = None
        self._open(self.file)

    def _open(self, file: Path) -> None:
        self.stream = open(file, "xb")
        self.writer = fast_writer(self.stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library="wire_recorder_node")
        if self.description:
            self.writer.add_metadata("wire_sim", self.description)
        self.files.append([file.name, None, None, 0])
        self.channels = {topic: self._register(topic, *entry[:2]) for topic, entry in self.topics.items()}

    def _register(self, topic: str, type_name: str, offered: list) -> int:
        schema = self.writer.register_schema(type_name, "ros2msg", message_definition(type_name).encode())
        return self.writer.register_channel(topic, "cdr", schema, {"offered_qos_profiles": _plain_yaml(offered)})

    def add_topic(self, topic: str, type_name: str, qos) -> None:
        """``qos``: the offered QoSProfile, or its offered_qos_profiles list."""
        offered = qos if isinstance(qos, list) else offered_qos_profiles(qos)
        self.topics[topic] = [type_name, offered, 0]
        self.channels[topic] = self._register(topic, type_name, offered)

    def write(self, topic: str, data: bytes, log_time: int | None = None) -> None:
        """Store one serialized message; its log and publish time is its stamp unless ``log_time`` is given."""
        if topic not in self.topics:
            raise KeyError(topic)
        time = stamp_ns(data) if log_time is None else log_time
        heapq.heappush(self.held, (time, self.arrivals, topic, data))
        self.arrivals += 1
        newest = time if self.last is None else max(self.last, time)
        while self.held and self.held[0][0] < newest - REORDER_WINDOW:
            self._write(*heapq.heappop(self.held))

    def _write(self, time: int, _, topic: str, data: bytes) -> None:
        current = self.files[-1]
        if current[3] and ((self.max_bag_size and self.stream.tell() >= self.max_bag_size)
                           or (self.max_bag_duration and time - current[1] > self.max_bag_duration)):
            self._complete()
            self._write_metadata({"recording": f"going on into {self.directory.name}_{len(self.files)}.mcap: the "
                                               "files listed are complete"})
            self._open(self.directory / f"{self.directory.name}_{len(self.files)}.mcap")
            current = self.files[-1]
        entry = self.topics[topic]
        entry[2] += 1
        add_message(self.writer, self.channels[topic], time, data, time, entry[2])
        current[1] = time if current[1] is None else min(current[1], time)
        current[2] = time if current[2] is None else max(current[2], time)
        current[3] += 1
        self.first = time if self.first is None else min(self.first, time)
        self.last = time if self.last is None else max(self.last, time)

    def _complete(self) -> None:
        self.writer.finish()
        self.stream.close()

    def close(self, custom_data: dict | None = None) -> None:
        while self.held:
            self._write(*heapq.heappop(self.held))
        self._complete()
        self._write_metadata(custom_data or {})

    def _write_metadata(self, custom_data: dict) -> None:
        """metadata.yaml (version 9, as rosbag2 Jazzy writes it) of the files completed: every file
        and message written so far (the writer is between two files, or closed)."""
        def span(first, last) -> dict:   # in the order of rosbag2's FileInformation
            return {"starting_time": {"nanoseconds_since_epoch": first or 0},
                    "duration": {"nanoseconds": (last or 0) - (first or 0)}}
        whole = span(self.first, self.last)
        info = {"rosbag2_bagfile_information": {
            "version": 9, "storage_identifier": "mcap", "duration": whole["duration"],
            "starting_time": whole["starting_time"],
            "message_count": sum(entry[2] for entry in self.topics.values()),
            "topics_with_message_count": [
                {"topic_metadata": {"name": topic, "type": entry[0], "serialization_format": "cdr",
                                    "offered_qos_profiles": entry[1], "type_description_hash": ""},
                 "message_count": entry[2]} for topic, entry in self.topics.items()],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [name for name, *_ in self.files],
            "files": [{"path": name, **span(first, last), "message_count": count}
                      for name, first, last, count in self.files],
            "custom_data": {key: str(value) for key, value in custom_data.items()},
            "ros_distro": "jazzy"}}
        with Outputs() as files:   # the output policy's: a temporary sibling, then one rename
            files.write(files.recording_file("metadata.yaml", self.directory / "metadata.yaml"), _plain_yaml(info))


class BackgroundBagWriter:
    """A BagWriter in a child process (``python -m wire_recorder_node.bagfile``), so that the MCAP
    encoding (pure Python, about 10 us a message) runs on another core than the loop: ``write``
    keeps the message and sends them in batches, pickled through the child's stdin, in order;
    ``close`` sends the rest and waits for the complete bag. The child is in a session of its own
    (a Ctrl-C goes to the recorder, which closes it) and, should this process die, completes the
    bag with what it received (end of file on its stdin)."""

    BATCH = 400   # messages per send (about 60 ticks)
    # bytes of the pipe to the child (Linux's default is 64 KiB, about 1.5 sends): the loop then goes
    # on while the child is off its core for a moment, instead of waiting on a full pipe
    PIPE_SIZE = 1 << 20

    def __init__(self, path, metadata: dict | None = None, max_bag_size: int = 0, max_bag_duration: float = 0.0):
        self.directory, self.file = bag_paths(path)
        self.process = subprocess.Popen([sys.executable, "-m", "wire_recorder_node.bagfile"], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, start_new_session=True)
        try:
            fcntl.fcntl(self.process.stdin.fileno(), fcntl.F_SETPIPE_SZ, self.PIPE_SIZE)
        except OSError:   # above the system's pipe-max-size: the default pipe, which only waits more often
            pass
        self.pending = []
        self._send(("open", str(path), metadata, max_bag_size, max_bag_duration))

    def _send(self, item) -> None:
        try:
            pickle.dump(item, self.process.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.process.stdin.flush()
        except (BrokenPipeError, OSError):
            raise BagError(f"{self.file}: the bag writer process ended (exit status {self.process.poll()})") from None

    def add_topic(self, topic: str, type_name: str, qos) -> None:
        self._send(("topic", topic, type_name, offered_qos_profiles(qos)))

    def write(self, topic: str, data: bytes, log_time: int) -> None:
        self.pending.append((topic, data, log_time))
        if len(self.pending) >= self.BATCH:
            self.flush()

    def write_many(self, topic: str, messages: list, log_times: list) -> None:
        """``write`` of each of ``messages`` of one topic, with its log time."""
        self.pending.extend(zip(itertools.repeat(topic), messages, log_times))
        if len(self.pending) >= self.BATCH:
            self.flush()

    def flush(self) -> None:
        if self.pending:
            self._send(("messages", self.pending))
            self.pending = []

    def close(self, custom_data: dict | None = None) -> None:
        try:
            self.flush()
            self._send(("close", custom_data or {}))
            self.process.stdin.close()
            answer = self.process.stdout.read()
        finally:
            self.process.wait(timeout=120)
        if answer.strip() != b"closed":
            raise BagError(f"{self.file}: the bag writer process ended before the bag was closed "
                           f"(exit status {self.process.returncode})")


def _serve_writer() -> None:
    """The child of BackgroundBagWriter: pickled items on stdin, "closed" on stdout at the end."""
    source = sys.stdin.buffer
    _, *options = pickle.load(source)
    writer = BagWriter(*options)
    custom_data = {"closed": "the recording process ended without closing the bag"}
    try:
        while True:
            try:
                kind, *body = pickle.load(source)
            except EOFError:
                break
            if kind == "messages":
                for topic, data, log_time in body[0]:
                    writer.write(topic, data, log_time)
            elif kind == "topic":
                writer.add_topic(*body)
            else:
                custom_data = body[0]
                break
    finally:
        writer.close(custom_data)
    try:
        sys.stdout.write("closed\n")
        sys.stdout.flush()
    except BrokenPipeError:   # the recording process is gone (kill -9): the bag is closed all the same
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())   # nor a second one at exit


@dataclass
class TopicInfo:
    topic: str
    type: str
    count: int


def bag_files(path) -> list[Path]:
    """The MCAP files to read for ``path``, in order: a file itself (as rosbag2 reads a lone storage
    file, from its own records), or the files a bag directory's metadata.yaml lists (``bag_metadata``);
    also ``NAME.mcap`` for the directory ``NAME`` that ``--bag NAME.mcap`` records."""
    path = filesystem_path("bag", path)
    try:
        return _bag_files(path)
    except OSError as error:   # a name too long, a loop of links, a folder it may not enter
        raise BagError(f"{path}: cannot read ({error.strerror or error})") from None


def beside_bag(path, tail: str) -> Path:
    """A command's default output for the bag ``path``, beside it, never inside: BAG{tail} beside
    a bag folder, NAME{tail} beside a lone file NAME.mcap."""
    file = bag_file(path).absolute()
    if Path(path).is_file():
        return file.with_name(f"{file.stem}{tail}")
    return file.parent.with_name(f"{file.parent.name}{tail}")


def bag_file(path) -> Path:
    """The first of ``bag_files``: the file a bag is named by (its folder is the bag's)."""
    return bag_files(path)[0]


def _bag_files(path: Path) -> list[Path]:
    if path.is_file():
        files = [path]
    elif path.is_dir() or (path.suffix == ".mcap" and path.with_suffix("").is_dir()):
        files = bag_metadata(path if path.is_dir() else path.with_suffix(""))[1]
    else:
        raise BagError(f"{path}: no such bag (neither an MCAP file nor a bag directory)")
    for file in files:
        if file.stat().st_size == 0:
            raise BagError(f"{file}: empty file, not an MCAP bag")
    return files


def _is_scalar(value) -> bool:
    """What yaml-cpp converts to a string: any scalar but null."""
    return value is not None and not isinstance(value, (dict, list))


def _is_count(value) -> bool:
    """What yaml-cpp converts to uint64_t."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


_MISSING = object()


def _field(mapping, dotted: str):
    for key in dotted.split("."):
        mapping = mapping.get(key, _MISSING) if isinstance(mapping, dict) else _MISSING
    return mapping


# The fields rosbag2's decoder reads (rosbag2_storage yaml.hpp, Jazzy), from the version that
# introduced them: (version, field, check, what it must be). Every field is required from its version on.
COUNT, TEXT = (_is_count, "a whole number >= 0"), (_is_scalar, "a string")
BAG_FIELDS = [(0, "storage_identifier", *TEXT), (0, "duration.nanoseconds", *COUNT),
              (0, "starting_time.nanoseconds_since_epoch", *COUNT), (0, "message_count", *COUNT),
              (0, "topics_with_message_count", lambda v: isinstance(v, list), "a list"),
              (0, "relative_file_paths", lambda v: isinstance(v, list) and all(map(_is_scalar, v)),
               "a list of file names"),
              (3, "compression_format", *TEXT), (3, "compression_mode", *TEXT),
              (5, "files", lambda v: isinstance(v, list), "a list"),
              (6, "custom_data", lambda v: v is None or isinstance(v, dict), "a mapping"),
              (8, "ros_distro", *TEXT)]
# offered_qos_profiles: a YAML string up to version 8, a list from version 9 (wire-sim's version 9
# bags written before it wrote the list hold a string: read as well, rosbag2 refuses them)
TOPIC_FIELDS = [(0, "topic_metadata.name", *TEXT), (0, "topic_metadata.type", *TEXT),
                (0, "topic_metadata.serialization_format", *TEXT),
                (4, "topic_metadata.offered_qos_profiles", lambda v: isinstance(v, (str, list)), "a string or a list"),
                (7, "topic_metadata.type_description_hash", *TEXT), (0, "message_count", *COUNT)]
FILE_FIELDS = [(0, "path", *TEXT), (0, "starting_time.nanoseconds_since_epoch", *COUNT),
               (0, "duration.nanoseconds", *COUNT), (0, "message_count", *COUNT)]


def _field_problems(entry, rules, version: int, prefix: str = ""):
    for since, name, check, wanted in rules:
        if version >= since:
            value = _field(entry, name)
            if value is _MISSING:
                yield f"{prefix}{name}: missing"
            elif not check(value):
                yield f"{prefix}{name}: must be {wanted} (got {value!r})"


def _metadata_problems(info: dict, version: int):
    """What rosbag2's decoder cannot read in rosbag2_bagfile_information, in the order it reads it."""
    yield from _field_problems(info, BAG_FIELDS, version)
    if next(_field_problems(info, BAG_FIELDS, version), None):
        return
    for index, topic in enumerate(info["topics_with_message_count"]):
        yield from _field_problems(topic, TOPIC_FIELDS, version, f"topics_with_message_count[{index}].")
    for index, entry in enumerate(info["files"] if version >= 5 else []):
        yield from _field_problems(entry, FILE_FIELDS, version, f"files[{index}].")
    for key, value in (info["custom_data"] or {}).items() if version >= 6 else ():
        if not (_is_scalar(key) and _is_scalar(value)):
            yield f"custom_data: {key!r}: must be a string (got {value!r})"


def bag_metadata(directory: Path) -> tuple[dict, list[Path]]:
    """(rosbag2_bagfile_information, its MCAP files in order) of a bag directory, refused in one line
    where rosbag2 refuses it: no metadata.yaml, a field its decoder needs missing or of the wrong
    kind, topics of different serialization formats, a file that is not there. And where wire-sim
    cannot read what rosbag2 can: storage other than mcap, non-CDR messages, compressed files."""
    path = directory / "metadata.yaml"
    if not path.is_file():
        found = sorted(directory.glob("*.mcap"))
        hint = f": give {found[0]} itself" if found else ""
        raise BagError(f"{directory}: no metadata.yaml, not a rosbag2 bag (a recording cut short leaves none{hint})")
    try:
        document = read_yaml(path)
    except ConfigError as error:
        raise BagError(str(error)) from None
    info = document.get("rosbag2_bagfile_information") if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{path}: no rosbag2_bagfile_information mapping")
    version = info.get("version")
    if not _is_count(version):
        raise BagError(f"{path}: version: must be a whole number (got {version!r})")
    problem = next(_metadata_problems(info, version), None)
    if problem:
        raise BagError(f"{path}: {problem}")
    formats = sorted({str(topic["topic_metadata"]["serialization_format"])
                      for topic in info["topics_with_message_count"]})
    if len(formats) > 1:
        raise BagError(f"{path}: topics of different serialization formats ({', '.join(formats)})")
    if formats and formats != ["cdr"]:
        raise BagError(f"{path}: serialization format {formats[0]}: wire-sim reads cdr")
    if str(info["storage_identifier"]) != "mcap":
        raise BagError(f"{path}: storage_identifier {info['storage_identifier']}: wire-sim reads mcap bags")
    if str(info.get("compression_mode", "")).upper() not in ("", "NONE"):
        raise BagError(f"{path}: compression_mode {info['compression_mode']}: wire-sim reads uncompressed bags")
    names = [str(name) for name in info["relative_file_paths"]]
    if not names:
        raise BagError(f"{path}: relative_file_paths is empty: the bag has no file to read")
    # rosbag2 resolves the names against the bag directory (its parent before version 4), and reads
    # them one after another (SequentialReader); an absolute name stays as it is
    files = [(directory if version >= 4 else directory.parent) / name for name in names]
    for name, file in zip(names, files):
        if not file.is_file():
            raise BagError(f"{path}: relative_file_paths names {name}, and {file} is not there")
    return info, files


def cut_short(file: Path, readable: int, reason: str) -> BagError:
    """The one line for a file whose end is missing, with the one count every command gives: the
    messages of its complete chunks, on every topic."""
    return BagError(f"{file}: not a complete MCAP bag ({reason}): {readable} messages readable from its "
                    "complete chunks")


def open_bag(path, topics=None, progress: str | None = None) -> BagReader:
    """The bag at ``path`` (a directory, split or not, or a file) to read in one pass (``BagReader``);
    ``check`` it at the end."""
    return BagReader(bag_files(path), topics, progress)


def check(reader: BagReader) -> None:
    """BagError (``cut_short``) if a file of the bag read turned out cut short."""
    if reader.problem:
        raise cut_short(*reader.problem)


def bag_info(path) -> dict:
    """Topics with types and counts, start, duration and size of a bag, and ``per_file`` the same of
    each of its files (path, size_bytes, start_ns, duration_ns, message_count), from each file's
    MCAP summary."""
    files = bag_files(path)
    topics, start, end, total, per_file = {}, None, None, 0, []
    for file in files:
        with open(file, "rb") as stream:
            try:
                summary = make_reader(stream).get_summary()
            except (McapError, ValueError, EOFError, struct.error, OSError):   # OSError: shorter than the footer
                summary = None
        if summary is None or summary.statistics is None:
            reader = BagReader([file], topics=())
            for _ in reader.batches():
                pass
            raise cut_short(file, reader.readable[0], (reader.problem or (0, 0, "no summary section"))[2])
        statistics = summary.statistics
        for channel_id, channel in sorted(summary.channels.items()):
            key = (channel.topic, summary.schemas[channel.schema_id].name)
            topics[key] = topics.get(key, 0) + statistics.channel_message_counts.get(channel_id, 0)
        if statistics.message_count:
            start = statistics.message_start_time if start is None else min(start, statistics.message_start_time)
            end = statistics.message_end_time if end is None else max(end, statistics.message_end_time)
        total += statistics.message_count
        counted = statistics.message_count > 0
        per_file.append({"path": str(file), "size_bytes": file.stat().st_size,
                         "start_ns": statistics.message_start_time if counted else 0,
                         "duration_ns": statistics.message_end_time - statistics.message_start_time if counted else 0,
                         "message_count": statistics.message_count})
    return {"file": str(files[0]), "files": [str(file) for file in files], "per_file": per_file,
            "size_bytes": sum(file.stat().st_size for file in files), "start_ns": start or 0,
            "duration_ns": (end or 0) - (start or 0), "message_count": total,
            "topics": [TopicInfo(topic, type_name, count) for (topic, type_name), count in topics.items()]}


def read_messages(path, topics=None):
    """(topic, type, log time ns, serialized data) of every message, in log-time order; after those
    of a file cut short, BagError says it was (``cut_short``)."""
    reader = open_bag(path, topics)
    yield from reader.messages()
    check(reader)


def read_messages_list(path, topics=None):
    """([(topic, type, log time ns, serialized data)] in log-time order, error or None): every message
    of the complete chunks, also of a file cut short by a crash."""
    reader = open_bag(path, topics)
    messages = list(reader.messages())
    return messages, reader.problem[2] if reader.problem else None


def read_metadata(path) -> dict:
    """The run description wire-sim stores in the bag (MCAP metadata record ``wire_sim`` of its first
    file, written before the first chunk); {} if it has none, ``cut_short`` if it may have been in
    the part that is missing."""
    file = bag_file(path)
    layout = scan(file)
    found = [values for name, values in layout.metadata if name == "wire_sim"]
    if found:
        return found[0]
    if layout.error:
        reader = BagReader([file], topics=())
        for _ in reader.batches():
            pass
        raise cut_short(file, reader.readable[0], layout.error)
    return {}


def recorder_counts(path) -> dict:
    """What the recorder wrote in metadata.yaml: messages received and lost per topic."""
    directory, _ = bag_paths(path)
    try:
        info = yaml.safe_load((directory / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        custom = info.get("custom_data") or {}
        return {"received": yaml.safe_load(custom.get("received", "{}")), "lost": yaml.safe_load(custom.get("lost", "{}"))}
    except (OSError, KeyError, TypeError, yaml.YAMLError) as error:
        raise BagError(f"{directory / 'metadata.yaml'}: unreadable ({error})") from None


if __name__ == "__main__":
    _serve_writer()
