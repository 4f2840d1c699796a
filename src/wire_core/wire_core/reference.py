"""Reference signals of the paper's experiments (section 5.1): 0.5 Hz square and sine, 1 rad wide,
and the triangle of the identification experiment (docs/identification.md).

Every shape swings between ``offset - amplitude`` and ``offset + amplitude``:
the square starts at the top, the sine at the bottom (so a run from rest starts
without a jump), the step is at the top for all t >= 0, the triangle starts at the offset
rising, at the constant speed 4 amplitude frequency (``excitation.Triangle``'s wave).
"""

from dataclasses import dataclass
import math

from .jit import njit

from .dsp import DspConfig
from .validation import ConfigError, finite, one_of

SHAPES = ("square", "sine", "step", "triangle")
WAVES = ("sine", "triangle")   # the shapes without plateaus: no step to measure an overshoot on
_DSP = DspConfig()
SENSOR_RANGE = _DSP.load_sensor.full_scale   # rad: the output angle sensor reads +-12.288 rad
NYQUIST = 0.5 / _DSP.sample_period           # Hz: 2500 at the DSP's 200 us sample


@njit(cache=True)
def reference_value(shape, frequency, amplitude, offset, t):
    """Reference angle (rad) at t (s); shape is the index in SHAPES."""
    if shape == 2:
        return offset + amplitude
    if shape == 3:
        rising = (t * frequency + 0.25) % 1.0
        return offset + amplitude * (1.0 - 4.0 * abs(rising - 0.5))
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
        """Only a reference the DSP can measure and sample: offset +- amplitude within the load
        sensor's range (beyond it the ADC clips, and the loop would chase an angle it cannot
        see), and a frequency below the Nyquist frequency of its 200 us sampling (above it the
        sampled wave is another, slower one)."""
        one_of("reference.shape", self.shape, SHAPES)
        if not 0.0 < finite("reference.frequency", self.frequency) < NYQUIST:
            raise ConfigError(f"reference.frequency: must be in (0, {NYQUIST:g}) Hz, below the Nyquist frequency "
                              f"of the DSP's {_DSP.sample_period * 1e6:g} us sampling (got {self.frequency!r})")
        offset = finite("reference.offset", self.offset)
        if not -SENSOR_RANGE <= offset <= SENSOR_RANGE:
            raise ConfigError(f"reference.offset: must be in [{-SENSOR_RANGE:g}, {SENSOR_RANGE:g}] rad, "
                              f"the load sensor's range (got {self.offset!r})")
        room = SENSOR_RANGE - abs(offset)
        if not 0.0 <= finite("reference.amplitude", self.amplitude) <= room:
            raise ConfigError(f"reference.amplitude: must be in [0, {room:g}] rad, so that offset {offset:g} "
                              f"+- amplitude stays within the load sensor's +-{SENSOR_RANGE:g} rad "
                              f"(got {self.amplitude!r})")

    def __call__(self, t: float) -> float:
        """Reference output angle (rad) at time t (s)."""
        return reference_value(*self.arguments, t)

    @property
    def arguments(self) -> tuple:
        """(shape index, frequency, amplitude, offset): the compiled ``reference_value``'s arguments."""
        return (SHAPES.index(self.shape), float(self.frequency), float(self.amplitude), float(self.offset))

    def plateaus(self, duration: float) -> list[tuple[float, float, float]]:
        """(start, end, level) of each constant stretch up to duration; empty for the sine and
        the triangle."""
        if self.shape in WAVES:
            return []
        if self.shape == "step":
            return [(0.0, duration, self(0.0))]
        half = 0.5 / self.frequency
        count = max(1, math.ceil(duration / half - 1e-12))
        return [(i * half, min((i + 1) * half, duration), self(i * half)) for i in range(count)]
