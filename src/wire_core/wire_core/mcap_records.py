"""The records of a run of MCAP bytes (a chunk's records once decompressed, or a stretch of a file's
data section), walked by one compiled kernel.

Every bag tool reads through it (``wire_recorder_node.bag_reader``): where each record's content
starts, its opcode and length, and for a message its channel and log time. A Python walk costs
about 1 us a record, 17 s for the 17 M messages of a 10-minute bag; this one, a few ms per 100 MB.
"""

import numpy as np
from .jit import njit

MESSAGE = 0x05
RECORD_HEADER = 9        # opcode (1 byte) + content length (8)
MESSAGE_HEADER = 22      # channel id (2), sequence (4), log time (8), publish time (8)


@njit(cache=True)
def walk(data):
    """The complete records of ``data`` (uint8): (opcodes, content starts, content lengths, channel
    ids, log times, end). A record that is no message has channel -1 and log time 0; a message too
    short for its header is given opcode 0 (no record). ``end``: where the last complete record ends
    (a record cut short, and all after it, are left out)."""
    size = len(data)
    opcodes, starts, lengths = np.empty(0, np.uint8), np.empty(0, np.int64), np.empty(0, np.int64)
    channels, times = np.empty(0, np.int32), np.empty(0, np.int64)
    position = 0
    for sweep in range(2):                 # count the complete records, then fill their columns
        position, count = 0, 0
        while position + RECORD_HEADER <= size:
            length = 0
            for index in range(8):
                length |= np.int64(data[position + 1 + index]) << (8 * index)
            if length < 0 or length > size - position - RECORD_HEADER:
                break
            start = position + RECORD_HEADER
            if sweep == 1:
                opcode = data[position]
                if opcode == MESSAGE and length < MESSAGE_HEADER:
                    opcode = 0
                if opcode == MESSAGE:
                    channels[count] = np.int32(data[start]) | (np.int32(data[start + 1]) << 8)
                    time = 0
                    for index in range(8):
                        time |= np.int64(data[start + 6 + index]) << (8 * index)
                    times[count] = time
                opcodes[count], starts[count], lengths[count] = opcode, start, length
            position = start + length
            count += 1
        if sweep == 0:
            opcodes = np.empty(count, np.uint8)
            starts = np.empty(count, np.int64)
            lengths = np.empty(count, np.int64)
            channels = np.full(count, -1, np.int32)
            times = np.zeros(count, np.int64)
    return opcodes, starts, lengths, channels, times, position
