"""Reference signals of the paper's experiments (section 5.1): 0.5 Hz square and sine, 1 rad wide.

Every shape swings between ``offset - amplitude`` and ``offset + amplitude``:
the square starts at the top, the sine at the bottom (so a run from rest starts
without a jump), the step is at the top for all t >= 0.
"""

from dataclasses import dataclass
import math

from numba import njit

from .validation import finite, non_negative, one_of, positive

SHAPES = ("square", "sine", "step")


@njit(cache=True)
def reference_value(shape, frequency, amplitude, offset, t):
    """Reference angle (rad) at t (s); shape is the index in SHAPES."""
    if shape == 2:
        return offset + amplitude
    phase = (t * frequency) % 1.0
    if shape == 0:
        return offset + (amplitude if phase < 0.5 else -amplitude)
    return offset - amplitude * math.cos(2.0 * math.pi * phase)


@dataclass(frozen=True)
class Reference:
    shape: str = "square"
    frequency: float = 0.5   # Hz
    amplitude: float = 0.5   # rad, half of the 1 rad peak-to-peak width
    offset: float = 0.5      # rad

    def __post_init__(self):
        one_of("reference.shape", self.shape, SHAPES)
        positive("reference.frequency", self.frequency)
        non_negative("reference.amplitude", self.amplitude)
        finite("reference.offset", self.offset)

    def __call__(self, t: float) -> float:
        """Reference output angle (rad) at time t (s)."""
        return reference_value(*self.arguments, t)

    @property
    def arguments(self) -> tuple:
        """(shape index, frequency, amplitude, offset): the compiled ``reference_value``'s arguments."""
        return (SHAPES.index(self.shape), float(self.frequency), float(self.amplitude), float(self.offset))

    def plateaus(self, duration: float) -> list[tuple[float, float, float]]:
        """(start, end, level) of each constant stretch up to duration; empty for the sine."""
        if self.shape == "sine":
            return []
        if self.shape == "step":
            return [(0.0, duration, self(0.0))]
        half = 0.5 / self.frequency
        count = math.ceil(duration / half - 1e-12)
        return [(i * half, min((i + 1) * half, duration), self(i * half)) for i in range(count)]
