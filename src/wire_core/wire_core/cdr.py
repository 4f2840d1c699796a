"""CDR messages of a fixed shape read and written by compiled code (numba), without message objects.

A ``FixedMessage`` is one message shape (the lockstep topics' layouts of ``wire_graph.wire_format``):
the bytes of a message with every value zero (its constants: the encapsulation header, empty
``frame_id``, joint names, sequence lengths, a law's name), which bytes are constants, and the
offset of each value. The node ticks (``node_ticks``) keep one output buffer per shape, filled with
those constants once, and write only the values each tick; an input is checked byte for byte
against the constants (``matches``), so a message of another shape goes the interpreted way.

Little-endian CDR (XCDR1) as ``rclpy.serialization`` writes it: each primitive at an offset
aligned to its size, counted from the end of the 4-byte encapsulation header.
"""

from dataclasses import dataclass

from .jit import njit
import numpy as np

BILLION = 1_000_000_000


@dataclass(frozen=True)
class FixedMessage:
    """One message shape: ``template`` (uint8, the padded size), ``constant`` (bool per byte),
    ``at`` (int64, each value's offset in pack order) and ``unpadded`` (the size without the
    trailing padding, as ``serialize_message`` gives it)."""

    template: np.ndarray
    constant: np.ndarray
    at: np.ndarray
    unpadded: int

    def buffer(self) -> np.ndarray:
        """A buffer for messages of this shape: the constants in place, every value zero."""
        return self.template.copy()


@njit(cache=True)
def matches(data, template, constant, unpadded):
    """Whether ``data`` (bytes) has this shape: padded or unpadded size, the constants equal."""
    size = len(data)
    if size != template.shape[0] and size != unpadded:
        return False
    for i in range(size):
        if constant[i] and data[i] != template[i]:
            return False
    return True


@njit(cache=True)
def get_u(data, at, size):
    """Unsigned little-endian integer of ``size`` bytes at ``at``."""
    value = 0
    for i in range(size - 1, -1, -1):
        value = (value << 8) | data[at + i]
    return value


@njit(cache=True)
def get_i32(data, at):
    value = get_u(data, at, 4)
    return value - (1 << 32) if value >= (1 << 31) else value


@njit(cache=True)
def get_f64(data, at, scratch):
    """float64 at ``at`` (``scratch``: 8 bytes of uint8 to reinterpret through)."""
    for i in range(8):
        scratch[i] = data[at + i]
    return scratch.view(np.float64)[0]


@njit(cache=True)
def get_stamp(data, at):
    """The header's stamp in ns: sec (int32) at at[0], nanosec (uint32) at at[1]."""
    return get_i32(data, at[0]) * BILLION + get_u(data, at[1], 4)


@njit(cache=True)
def put_u(buffer, at, size, value):
    for i in range(size):
        buffer[at + i] = (value >> (8 * i)) & 0xFF


@njit(cache=True)
def put_f64(buffer, at, value, scratch):
    scratch.view(np.float64)[0] = value
    for i in range(8):
        buffer[at + i] = scratch[i]


@njit(cache=True)
def put_stamp(buffer, at, stamp_ns):
    """sec at at[0], nanosec at at[1] of a stamp >= 0 in ns."""
    put_u(buffer, at[0], 4, stamp_ns // BILLION)
    put_u(buffer, at[1], 4, stamp_ns % BILLION)
