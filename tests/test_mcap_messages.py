"""The bag writer's add_message writes the file the mcap library's own Writer.add_message writes."""

import io
import random

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from wire_recorder_node.mcap_messages import add_message, fast_writer


def written(fast: bool, messages: list, chunk_size: int) -> bytes:
    stream = io.BytesIO()
    writer = (fast_writer if fast else Writer)(stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    writer.start(profile="ros2", library="test")
    schema = writer.register_schema("std_msgs/msg/Empty", "ros2msg", b"")
    channels = [writer.register_channel(f"/topic{index}", "cdr", schema, {"k": "v"}) for index in range(3)]
    for channel, log_time, data, sequence in messages:
        if fast:
            add_message(writer, channels[channel], log_time, data, log_time, sequence)
        else:
            writer.add_message(channels[channel], log_time=log_time, data=data, publish_time=log_time,
                               sequence=sequence)
    writer.finish()
    return stream.getvalue()


def test_the_file_is_byte_for_byte_the_librarys():
    """Messages on three channels, some out of log-time order, of sizes 0 to 300 bytes, over many chunks."""
    draw = random.Random(7)
    messages = [(draw.randrange(3), max(0, index * 1000 + draw.randrange(-5000, 5000)),
                 bytes(draw.randrange(256) for _ in range(draw.randrange(300))), index) for index in range(3000)]
    for chunk_size in (1024, 64 * 1024):
        reference = written(False, messages, chunk_size)
        assert written(True, messages, chunk_size) == reference
        summary = make_reader(io.BytesIO(reference)).get_summary()
        assert len(summary.chunk_indexes) > 3 and summary.statistics.message_count == len(messages)
