"""``mcap.writer.Writer.add_message`` in three Python calls instead of about twenty.

The mcap library builds a ``Message`` record object per message and writes each of its fields
through a call of its own (``RecordBuilder.write2`` ...), then seeks back to write the record's
length: about 10 us a message, the cost of recording in the bag writer's process. ``add_message``
here keeps the same statistics and message index, and writes the same record bytes (opcode,
length, channel, sequence, log time, publish time, data) with one ``struct`` pack, into the same
chunk, finalized by the writer at the same size: the file is byte for byte the library's
(``tests/test_bags.py`` compares the two). It reaches the writer's private state, so it is tied to
the pinned mcap version (``MCAP_VERSION``; another version is refused when the writer is made).
"""

import struct

import mcap
from mcap.records import MessageIndex
from mcap.writer import Writer

MCAP_VERSION = "1.6.0"          # the version whose Writer internals add_message follows
MESSAGE_OPCODE = 0x05
MESSAGE_HEADER = struct.Struct("<BQHIQQ")   # opcode, record length, channel, sequence, log time, publish time
MESSAGE_FIELDS = MESSAGE_HEADER.size - 9    # the record length's part before the data


def fast_writer(*args, **kwargs) -> Writer:
    """A ``Writer`` for ``add_message``; RuntimeError under another mcap version than MCAP_VERSION."""
    if mcap.__version__ != MCAP_VERSION:
        raise RuntimeError(f"mcap {mcap.__version__}: the bag writer follows the internals of mcap {MCAP_VERSION}")
    return Writer(*args, **kwargs)


def add_message(writer: Writer, channel_id: int, log_time: int, data: bytes, publish_time: int,
                sequence: int) -> None:
    """``writer.add_message(channel_id, log_time, data, publish_time, sequence)`` (chunked writer)."""
    statistics = writer._Writer__statistics
    if statistics.message_count == 0:
        statistics.message_start_time = log_time
    elif log_time < statistics.message_start_time:
        statistics.message_start_time = log_time
    if log_time > statistics.message_end_time:
        statistics.message_end_time = log_time
    statistics.channel_message_counts[channel_id] += 1
    statistics.message_count += 1
    chunk = writer._Writer__chunk_builder
    if chunk.num_messages == 0:
        chunk.message_start_time = log_time
    elif log_time < chunk.message_start_time:
        chunk.message_start_time = log_time
    if log_time > chunk.message_end_time:
        chunk.message_end_time = log_time
    buffer = chunk.record_writer._buffer
    index = chunk.message_indices.get(channel_id)
    if not index:
        index = chunk.message_indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
    index.records.append((log_time, buffer.tell()))
    chunk.num_messages += 1
    buffer.write(MESSAGE_HEADER.pack(MESSAGE_OPCODE, MESSAGE_FIELDS + len(data), channel_id, sequence, log_time,
                                     publish_time))
    buffer.write(data)
    if buffer.tell() > writer._Writer__chunk_size:
        writer._Writer__finalize_chunk()
