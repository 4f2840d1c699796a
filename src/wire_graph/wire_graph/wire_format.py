"""The lockstep topics' messages as CDR bytes, encoded and decoded without message objects.

rclpy converts every message between Python objects and C structures on publish and take
(about 15 us for a JointState); a published ``bytes`` object and a raw take skip that, and
``struct`` packs the fixed layout of each message in about 1 us. The bytes are exactly what
``rclpy.serialization.serialize_message`` gives for the same values (little-endian CDR,
XCDR1 alignment: each primitive aligned to its size, counted from the end of the 4-byte
encapsulation header), so every reader, in this process or another, sees standard messages.

Payloads end padded to a multiple of 4 bytes, as Fast DDS puts them on the wire, so a message
has the same bytes in every reader, in this process or another (and so in every bag).

A layout is fixed by the message's constant parts (empty ``frame_id``, joint names, sequence
lengths, the law's name); a message of another shape (from another publisher) is decoded
through rclpy instead, so any valid message is accepted.
"""

from functools import lru_cache
from operator import itemgetter
import re
import struct

import numpy as np
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from wire_interfaces.msg import ActuatorCommand, AdcSample, PwmCommand

from wire_core.cdr import FixedMessage

ENCAPSULATION = b"\x00\x01\x00\x00"   # CDR, little-endian, no options
SIZES = {"b": 1, "?": 1, "B": 1, "H": 2, "h": 2, "I": 4, "i": 4, "Q": 8, "q": 8, "d": 8}
DTYPES = {"b": "i1", "?": "?", "B": "u1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4", "Q": "<u8", "q": "<i8",
          "d": "<f8"}


class Layout:
    """A struct format for one message shape: ``value(code)`` adds a variable field, ``constant``
    and ``string`` bytes that every message of the shape shares."""

    def __init__(self):
        self.codes = ["<4s"]       # the encapsulation header is the first constant
        self.constants = [ENCAPSULATION]
        self.slots = [0]           # per struct argument: index into constants, or None (a value)
        self.offset = 0            # bytes after the encapsulation header
        self.pending = b""
        self.at = [0]              # per struct argument: its offset in the message

    def _align(self, size: int) -> None:
        """Padding: written as zeros, skipped when read (serializers leave it undefined)."""
        padding = (-self.offset) % size
        if padding:
            self._flush()
            self.codes.append(f"{padding}x")
            self.offset += padding

    def _flush(self) -> None:
        if self.pending:
            self.codes.append(f"{len(self.pending)}s")
            self.slots.append(len(self.constants))
            self.constants.append(self.pending)
            self.at.append(len(ENCAPSULATION) + self.offset - len(self.pending))
            self.pending = b""

    def value(self, code: str) -> "Layout":
        self._align(SIZES[code])
        self._flush()
        self.codes.append(code)
        self.slots.append(None)
        self.at.append(len(ENCAPSULATION) + self.offset)
        self.offset += SIZES[code]
        return self

    def constant(self, code: str, value) -> "Layout":
        self._align(SIZES[code])
        self.pending += struct.pack("<" + code, value)
        self.offset += SIZES[code]
        return self

    def string(self, text: str) -> "Layout":
        encoded = text.encode() + b"\0"
        self.constant("I", len(encoded))
        self.pending += encoded
        self.offset += len(encoded)
        return self

    def header(self) -> "Layout":
        """std_msgs/Header with an empty frame_id: stamp (sec, nanosec) are values."""
        return self.value("i").value("I").string("")

    def build(self) -> "Codec":
        """The codec; its bytes end padded to a multiple of 4, as Fast DDS sends every payload (a
        message taken from another process arrives so padded, one from this process as published)."""
        self._flush()
        padding = (-self.offset) % 4
        return Codec(struct.Struct("".join(self.codes) + (f"{padding}x" if padding else "")), self.constants,
                     self.slots, padding, self.at)


class Codec:
    """pack(*values) -> bytes; unpack(data) -> the values, or None if data has another shape;
    unpack_rows(rows) the same for many messages at once (a bag read in columns)."""

    def __init__(self, packer: struct.Struct, constants: list, slots: list, padding: int, at: list):
        self.struct = packer
        self.sizes = (packer.size, packer.size - padding)   # padded, or as serialize_message gives it
        values = [index for index, slot in enumerate(slots) if slot is None]
        constant_at = {index: constants[slot] for index, slot in enumerate(slots) if slot is not None}
        codes = _codes(packer.format)
        self._columns = [(at[index], np.dtype(DTYPES[codes[index]])) for index in values]
        self._constant_bytes = [(at[index], np.frombuffer(value, np.uint8)) for index, value in constant_at.items()]
        self._constants = _tuple_getter(list(constant_at))
        self._expected = tuple(constant_at.values())
        self._values = _tuple_getter(values)
        # pack: a generated argument list that puts the constants between the values
        arguments = ", ".join(f"c[{index}]" if index in constant_at else f"v[{values.index(index)}]"
                              for index in range(len(slots)))
        scope = {"s": packer, "c": constant_at}
        exec(f"def pack(*v):\n    return s.pack({arguments})", scope)   # noqa: S102 (fixed template)
        self.pack = scope["pack"]

    def fixed(self) -> FixedMessage:
        """The shape for compiled code (``wire_core.cdr``): the constants, and each value's offset."""
        template = np.frombuffer(self.pack(*[0] * len(self._columns)), np.uint8).copy()
        constant = np.zeros(len(template), dtype=np.bool_)
        for offset, value in self._constant_bytes:
            constant[offset:offset + len(value)] = True
        return FixedMessage(template, constant, np.array([offset for offset, _ in self._columns], dtype=np.int64),
                            self.sizes[1])

    def unpack_rows(self, rows: np.ndarray) -> tuple[list, np.ndarray]:
        """(value columns, shaped): ``rows`` holds one message a row (uint8, the padded size, a
        shorter message zero-filled); ``shaped`` marks the rows of this shape (the others'
        values are meaningless: decode them one by one)."""
        shaped = np.ones(len(rows), dtype=bool)
        for offset, constant in self._constant_bytes:
            shaped &= np.all(rows[:, offset:offset + len(constant)] == constant, axis=1)
        columns = [rows[:, offset:offset + kind.itemsize].copy().view(kind)[:, 0] for offset, kind in self._columns]
        return columns, shaped

    def unpack(self, data: bytes):
        if len(data) not in self.sizes:
            return None
        fields = self.struct.unpack(data if len(data) == self.sizes[0] else data + bytes(self.sizes[0] - len(data)))
        if self._constants(fields) != self._expected:
            return None
        return self._values(fields)


def _codes(format_text: str) -> list[str]:
    """The struct codes of a format, one per argument ("4s" is one, padding "3x" none)."""
    return [count + code if code == "s" else code
            for count, code in re.findall(r"(\d*)([a-zA-Z?])", format_text.lstrip("<")) if code != "x"]


def _tuple_getter(indexes: list):
    """operator.itemgetter that gives a tuple for any number of indexes."""
    if len(indexes) == 1:
        index = indexes[0]
        return lambda fields: (fields[index],)
    return itemgetter(*indexes)


def stacked(batch: list, size: int) -> np.ndarray | None:
    """Messages of ``size`` bytes as the rows of a uint8 array (None if one has another size)."""
    if any(len(data) != size for data in batch):
        return None
    return np.frombuffer(b"".join(batch), np.uint8).reshape(len(batch), size)


def row_stamps(rows: np.ndarray) -> np.ndarray:
    """The stamps (ns, int64) of messages whose first field is a Time (header or /clock), as rows."""
    seconds = rows[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
    return seconds * 1_000_000_000 + rows[:, 8:12].copy().view("<u4")[:, 0]


def stamp_parts(nanoseconds: int) -> tuple[int, int]:
    return nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000


CLOCK = Layout().value("i").value("I").build()
ADC = Layout().header().value("H").value("H").build()
PWM = Layout().header().value("H").value("d").value("?").value("d").value("?").build()


@lru_cache(maxsize=64)
def joint_state_codec(names: tuple, lengths: tuple) -> Codec:
    """JointState with these joint names and (position, velocity, effort) lengths."""
    layout = Layout().header().constant("I", len(names))
    for name in names:
        layout.string(name)
    for length in lengths:
        layout.constant("I", length)
        for _ in range(length):
            layout.value("d")
    return layout.build()


@lru_cache(maxsize=64)
def command_codec(law: str) -> Codec:
    return (Layout().header().value("d").value("d").string(law).value("d").value("?")).build()


def encode_clock(stamp_ns: int) -> bytes:
    return CLOCK.pack(*stamp_parts(stamp_ns))


def encode_joint_state(stamp_ns: int, names: tuple, positions, velocities=(), efforts=()) -> bytes:
    codec = joint_state_codec(names, (len(positions), len(velocities), len(efforts)))
    return codec.pack(*stamp_parts(stamp_ns), *positions, *velocities, *efforts)


def decode_joint_state(data: bytes, names: tuple, lengths: tuple) -> tuple:
    """(stamp ns, positions, velocities, efforts) of a JointState (any shape: others through rclpy)."""
    fields = joint_state_codec(names, lengths).unpack(data)
    if fields is None:
        message = deserialize_message(data, JointState)
        return (_ns(message.header.stamp), tuple(message.position), tuple(message.velocity),
                tuple(message.effort))
    positions, velocities = lengths[0], lengths[1]
    return (fields[0] * 1_000_000_000 + fields[1], tuple(fields[2:2 + positions]),
            tuple(fields[2 + positions:2 + positions + velocities]), tuple(fields[2 + positions + velocities:]))


def encode_adc(stamp_ns: int, motor_counts: int, load_counts: int) -> bytes:
    return ADC.pack(*stamp_parts(stamp_ns), motor_counts, load_counts)


def encode_command(stamp_ns: int, command: float, reference: float, law: str, sample_period: float,
                   saturated: bool) -> bytes:
    return command_codec(law).pack(*stamp_parts(stamp_ns), command, reference, sample_period, saturated)


def decode_command(data: bytes) -> tuple:
    """(stamp ns, command, reference, law, sample_period, saturated) of an ActuatorCommand."""
    if len(data) >= 40:
        law = data[40:40 + struct.unpack_from("<I", data, 36)[0] - 1].decode(errors="replace")
        fields = command_codec(law).unpack(data)
        if fields is not None:
            return (fields[0] * 1_000_000_000 + fields[1], fields[2], fields[3], law, fields[4], fields[5])
    message = deserialize_message(data, ActuatorCommand)
    return (_ns(message.header.stamp), message.command, message.reference, message.law, message.sample_period,
            message.saturated)


def encode_pwm(stamp_ns: int, dac_counts: int, duty: float, sign: bool, delay: float, sampled: bool) -> bytes:
    return PWM.pack(*stamp_parts(stamp_ns), dac_counts, duty, sign, delay, sampled)


def decode_pwm(data: bytes) -> tuple:
    """(stamp ns, dac_counts, duty, sign, delay, sampled) of a PwmCommand."""
    fields = PWM.unpack(data)
    if fields is None:
        message = deserialize_message(data, PwmCommand)
        return (_ns(message.header.stamp), message.dac_counts, message.duty, message.sign, message.delay,
                message.sampled)
    return (fields[0] * 1_000_000_000 + fields[1], *fields[2:])


def decode_adc(data: bytes) -> tuple:
    """(stamp ns, motor_counts, load_counts) of an AdcSample."""
    fields = ADC.unpack(data)
    if fields is None:
        message = deserialize_message(data, AdcSample)
        return (_ns(message.header.stamp), message.motor_counts, message.load_counts)
    return (fields[0] * 1_000_000_000 + fields[1], fields[2], fields[3])


def decode_clock(data: bytes) -> int:
    fields = CLOCK.unpack(data)
    if fields is None:
        return _ns(deserialize_message(data, Clock).clock)
    return fields[0] * 1_000_000_000 + fields[1]


def _ns(time) -> int:
    return time.sec * 1_000_000_000 + time.nanosec
