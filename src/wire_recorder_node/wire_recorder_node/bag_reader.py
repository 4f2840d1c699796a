"""The one bag reader: every tool reads a bag through it, in one pass, in log-time order, in memory
that does not grow with the bag.

A bag is its files in order (the ones metadata.yaml lists, or a lone .mcap file). Each file's data
section is first walked by its record headers alone, seeking over the chunks (``scan``), for its
chunks' time ranges and its top-level metadata records. The chunks are then read and decompressed
one after another, their records walked by one compiled kernel (``wire_core.mcap_records``), and
their messages released in log-time order as soon as no piece still to come can hold an earlier
one: memory holds the chunks that overlap in time (none with wire-sim's writer, which writes in
log-time order; a few for a recorder that writes in arrival order), not the bag. Equal log times
keep the order the messages stand in the files (their arrival order). A file cut short gives
every message of its complete chunks; ``problem`` then says where and why.
"""

from dataclasses import dataclass, field
import io
from pathlib import Path
import struct
import sys

import numpy as np

from .errors import BagError

MAGIC = b"\x89MCAP0\r\n"
SCHEMA, CHANNEL, MESSAGE, CHUNK, METADATA = 0x03, 0x04, 0x05, 0x06, 0x0C
DATA_SECTION_ENDS = (0x02, 0x0F)       # footer, data end: the summary follows (not read)
LOOSE = (SCHEMA, CHANNEL, MESSAGE)     # records that may stand outside chunks
STRETCH = 4 << 20                      # bytes of records outside chunks read as one piece
RELEASE = 16384                        # messages gathered before a batch is released
HEADER = struct.Struct("<BQ")
CHUNK_HEAD = struct.Struct("<QQQII")   # start, end, uncompressed size, crc, compression name's length


@dataclass
class Piece:
    """A run of records to read: a chunk, or a stretch of records that stand outside chunks."""
    file: int                  # index into the bag's files
    offset: int                # where its bytes start in the file
    size: int
    compression: str           # "" for bytes stored as they are
    uncompressed: int
    start: int | None = None   # log time range of its messages (None: it holds none)
    end: int | None = None


@dataclass
class FileLayout:
    pieces: list
    metadata: list             # (name, {key: value}) of the top-level metadata records
    error: str | None          # why the data section ends before its end record (cut short), or None


def scan(file: Path, index: int = 0) -> FileLayout:
    """The layout of one MCAP file from its record headers (the chunks' contents are skipped)."""
    import mcap.records
    from mcap.data_stream import ReadDataStream
    pieces, metadata, records, error = [], [], 0, None
    size = file.stat().st_size
    with open(file, "rb") as stream:
        magic = stream.read(len(MAGIC))
        if magic != MAGIC:
            raise BagError(f"{file}: not an MCAP file (it does not start with the MCAP magic bytes)")
        position, loose = len(MAGIC), None
        while True:
            header = stream.read(HEADER.size)
            if len(header) < HEADER.size:
                error = "cut short"
                break
            opcode, length = HEADER.unpack(header)
            content = position + HEADER.size
            if length > size - content:
                error = "cut short"
                break
            if opcode in DATA_SECTION_ENDS:
                records += 1
                break
            if opcode in LOOSE:
                if loose is None or content + length - loose.offset > STRETCH:
                    loose = Piece(index, position, 0, "", 0)
                    pieces.append(loose)
                loose.size = loose.uncompressed = content + length - loose.offset
                if opcode == MESSAGE and length >= 22:
                    log_time = struct.unpack("<Q", stream.read(22)[6:14])[0]
                    loose.start = log_time if loose.start is None else min(loose.start, log_time)
                    loose.end = log_time if loose.end is None else max(loose.end, log_time)
            else:
                loose = None
                if opcode == CHUNK and length < CHUNK_HEAD.size + 8:
                    error = "a chunk record too short for its header"
                    break
                if opcode == CHUNK:
                    start, end, uncompressed, _, name_length = CHUNK_HEAD.unpack(stream.read(CHUNK_HEAD.size))
                    compression = stream.read(name_length).decode(errors="replace")
                    (data_length,) = struct.unpack("<Q", stream.read(8))
                    data_offset = content + CHUNK_HEAD.size + name_length + 8
                    if data_offset + data_length > content + length:
                        error = "a chunk longer than its record"
                        break
                    pieces.append(Piece(index, data_offset, data_length, compression, uncompressed, start, end))
                elif opcode == METADATA:
                    record = mcap.records.Metadata.read(ReadDataStream(io.BytesIO(stream.read(length))))
                    metadata.append((record.name, dict(record.metadata)))
            records += 1
            position = content + length
            stream.seek(position)
    if not records:
        raise BagError(f"{file}: not an MCAP file ({error})")
    return FileLayout(pieces, metadata, error)


@dataclass
class Batch:
    """Messages in log-time order, as columns: ``topic`` (index into ``topics``, (name, type)),
    ``time`` (log time, ns) and where each message's bytes are (``buffer``, ``start``, ``length``)."""
    topics: list
    topic: np.ndarray
    time: np.ndarray
    buffer: np.ndarray
    start: np.ndarray
    length: np.ndarray
    buffers: dict              # buffer index -> (bytes, the same as a uint8 array)

    def __len__(self) -> int:
        return len(self.time)

    def payload(self, index: int) -> bytes:
        start = self.start[index]
        return self.buffers[self.buffer[index]][0][start:start + self.length[index]]

    def messages(self):
        """(topic, type, log time, data) of each message."""
        topics, buffers = self.topics, self.buffers
        for topic, time, buffer, start, length in zip(self.topic.tolist(), self.time.tolist(), self.buffer.tolist(),
                                                      self.start.tolist(), self.length.tolist()):
            yield (*topics[topic], time, buffers[buffer][0][start:start + length])

    def of(self, topic: str) -> np.ndarray:
        """The indexes of the messages on ``topic``."""
        numbers = [number for number, (name, _) in enumerate(self.topics) if name == topic]
        return np.flatnonzero(np.isin(self.topic, numbers))

    def rows(self, indexes: np.ndarray, size: int) -> np.ndarray:
        """The first ``size`` bytes of each message of ``indexes``, one a row (zeros past its end)."""
        rows = np.zeros((len(indexes), size), np.uint8)
        span = np.arange(size)
        owners = self.buffer[indexes]
        for owner in np.unique(owners):
            chosen = np.flatnonzero(owners == owner)
            data = self.buffers[owner][1]
            where = self.start[indexes[chosen], None] + span
            inside = span < self.length[indexes[chosen], None]
            rows[chosen] = np.where(inside, data[np.minimum(where, len(data) - 1)], 0)
        return rows


@dataclass
class BagReader:
    """One pass over ``files`` (a bag's, in order) in log-time order: ``batches()`` or
    ``messages()``; only ``topics`` when given. ``progress``: a tqdm bar's label (shown on a
    terminal when the reading takes more than 2 s), or None."""
    files: list
    topics: object = None
    progress: str | None = None
    layouts: list = field(init=False)
    table: list = field(init=False, default_factory=list)      # (topic, type) per topic index
    readable: list = field(init=False)                           # messages read per file, on every topic
    problem: tuple | None = field(init=False, default=None)     # (file, messages readable, reason)

    def __post_init__(self):
        self.files = [Path(file) for file in self.files]
        self.layouts = [scan(file, index) for index, file in enumerate(self.files)]
        self.readable = [0] * len(self.files)
        self._numbers = {}                                        # (topic, type) -> topic index
        self._wanted = np.zeros(0, dtype=bool)
        self._channels = [np.full(1 << 16, -1, np.int32) for _ in self.files]   # channel id -> topic index
        self._schema_names = [{} for _ in self.files]                           # schema id -> type

    @property
    def size(self) -> int:
        """Bytes of the pieces to read (what the progress bar counts)."""
        return sum(piece.size for layout in self.layouts for piece in layout.pieces)

    def messages(self):
        """(topic, type, log time, data) of every message, in log-time order."""
        for batch in self.batches():
            yield from batch.messages()

    def batches(self):
        """The messages in log-time order, a Batch at a time."""
        from tqdm import tqdm
        pieces = [piece for layout in self.layouts for piece in layout.pieces]
        # the earliest log time any piece from i on can hold: what may be released after piece i - 1
        after = np.full(len(pieces) + 1, np.iinfo(np.int64).max, dtype=np.int64)
        for number in range(len(pieces) - 1, -1, -1):
            start = pieces[number].start
            after[number] = after[number + 1] if start is None else min(after[number + 1], start)
        pending = [np.zeros(0, np.int32), np.zeros(0, np.int64), np.zeros(0, np.int32), np.zeros(0, np.int64),
                   np.zeros(0, np.int64)]
        buffers = {}
        bar = tqdm(total=self.size, unit="B", unit_scale=True, desc=self.progress, file=sys.stderr, delay=2.0,
                   disable=self.progress is None or not sys.stderr.isatty(), leave=False)
        streams = {}
        try:
            for number, piece in enumerate(pieces):
                if piece.file in streams and streams[piece.file] is None:
                    continue                                        # the file failed earlier
                columns = self._read(piece, number, streams)
                bar.update(piece.size)
                if columns is None:
                    continue
                buffers[number] = columns.pop()
                pending = [np.concatenate(pair) for pair in zip(pending, columns)]
                if len(pending[1]) >= RELEASE or number == len(pieces) - 1:
                    batch, pending = self._release(pending, buffers, after[number + 1])
                    if len(batch):
                        yield batch
            batch, _ = self._release(pending, buffers, np.iinfo(np.int64).max)
            if len(batch):
                yield batch
        finally:
            bar.close()
            for stream in streams.values():
                if stream is not None:
                    stream.close()
        for file, layout in zip(self.files, self.layouts):
            if layout.error and self.problem is None:
                self.problem = (file, self.readable[self.files.index(file)], layout.error)

    def _release(self, pending: list, buffers: dict, threshold: int):
        """(the pending messages stamped before ``threshold`` as a Batch, in log-time order, the rest)."""
        early = pending[1] < threshold
        order = np.flatnonzero(early)
        order = order[np.argsort(pending[1][order], kind="stable")]
        batch = Batch(self.table, *(column[order] for column in pending),
                      {owner: buffers[owner] for owner in np.unique(pending[2][order]).tolist()})
        rest = [column[~early] for column in pending]
        for owner in set(buffers) - set(np.unique(rest[2]).tolist()):
            del buffers[owner]
        return batch, rest

    def _read(self, piece: Piece, number: int, streams: dict):
        """[topic, time, buffer, start, length, (bytes, uint8 array)] of the wanted messages of one
        piece, or None once its file turned out unreadable there (its layout notes why)."""
        from wire_core.mcap_records import walk
        file = self.files[piece.file]
        if piece.file not in streams:
            streams[piece.file] = open(file, "rb")
        stream = streams[piece.file]
        stream.seek(piece.offset)
        try:
            data = _decompressed(stream.read(piece.size), piece)
        except BagError as error:
            raise BagError(f"{file}: {error}") from None
        except Exception as error:   # a corrupt chunk: zstandard's and lz4's errors
            return self._fail(piece, streams, f"a chunk that does not decompress ({error})")
        array = np.frombuffer(data, np.uint8)
        opcodes, starts, lengths, channels, times, end = walk(array)
        if end != len(data):
            return self._fail(piece, streams, "a chunk whose records are cut short")
        for record in np.flatnonzero((opcodes == SCHEMA) | (opcodes == CHANNEL)).tolist():
            self._define(piece.file, opcodes[record], data[starts[record]:starts[record] + lengths[record]])
        messages = np.flatnonzero(opcodes == MESSAGE)
        self.readable[piece.file] += len(messages)
        topics = self._channels[piece.file][channels[messages]]
        chosen = topics >= 0
        chosen[chosen] = self._wanted[topics[chosen]]
        messages, topics = messages[chosen], topics[chosen]
        return [topics, times[messages], np.full(len(messages), number, np.int32), starts[messages] + 22,
                lengths[messages] - 22, (data, array)]

    def _fail(self, piece: Piece, streams: dict, reason: str):
        layout = self.layouts[piece.file]
        layout.error = layout.error or reason
        streams[piece.file].close()
        streams[piece.file] = None
        return None

    def _define(self, file: int, opcode: int, content: bytes) -> None:
        """A schema or channel record of ``file``: its channel ids mapped to topic indexes."""
        import mcap.records
        from mcap.data_stream import ReadDataStream
        stream = ReadDataStream(io.BytesIO(content))
        if opcode == SCHEMA:
            record = mcap.records.Schema.read(stream)
            self._schema_names[file][record.id] = record.name
            return
        record = mcap.records.Channel.read(stream)
        key = (record.topic, self._schema_names[file].get(record.schema_id, ""))
        if key not in self._numbers:
            self._numbers[key] = len(self.table)
            self.table.append(key)
            self._wanted = np.append(self._wanted, self.topics is None or record.topic in self.topics)
        self._channels[file][record.id] = self._numbers[key]


def _decompressed(raw: bytes, piece: Piece) -> bytes:
    if piece.compression == "":
        return raw
    if piece.compression == "zstd":
        import zstandard
        return zstandard.ZstdDecompressor().decompress(raw, max_output_size=piece.uncompressed)
    if piece.compression == "lz4":
        import lz4.frame
        return lz4.frame.decompress(raw)
    raise BagError(f"a chunk compressed with {piece.compression}: wire-sim reads zstd, lz4 and uncompressed chunks")
