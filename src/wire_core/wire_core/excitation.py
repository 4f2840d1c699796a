"""Excitation signals of the identification experiment (paper section 2: "parameter identification
as a 2-mass model"; docs/identification.md).

The plant has an integrator, so an open-loop test drifts. The experiment therefore runs a
low-bandwidth stabilizing position loop and adds the excitation r at the actuator input:
u = law(reference, measurement) + r. ``Chirp``, ``Multisine`` and ``Prbs`` are such signals, in
normalized command units (1 = 17 N); ``ExcitedLaw`` adds one to a law's output. ``Triangle`` is a
slow position reference for the same loop: constant low speed between velocity reversals, the test
for Coulomb friction and backlash.

Each signal is a frozen dataclass validated at construction (one line naming
``excitation.FIELD``), gives its samples for a sample period (``samples``) and says its band in Hz
(``band``). A frequency that the sample period cannot carry (at or above Nyquist), or a period
that is not a whole number of samples, is refused there.
"""

from dataclasses import dataclass
import math

import numpy as np

from .laws import ControlLaw, Measurement
from .validation import MAX_DURATION, TICK, ConfigError, finite, positive, whole_number, within


def _below_nyquist(name: str, frequency: float, sample_period: float) -> None:
    nyquist = 0.5 / positive("sample_period", sample_period)
    if frequency >= nyquist:
        raise ConfigError(f"{name}: must be below the Nyquist frequency {nyquist:g} Hz of the "
                          f"{sample_period:g} s sample period (got {frequency!r})")


def _band(f0: float, f1: float) -> None:
    positive("excitation.f0", f0)
    positive("excitation.f1", f1)
    if f1 <= f0:
        raise ConfigError(f"excitation.f1: must be above f0 = {f0:g} Hz (got {f1!r})")
    _below_nyquist("excitation.f1", f1, TICK)   # of the fastest sampling: a bound on the lines' number


def _lasting(name: str, duration: float) -> float:
    """An excitation's whole duration (s), at most the MAX_DURATION a run may last: its samples are
    made in memory before the run."""
    if duration > MAX_DURATION:
        raise ConfigError(f"{name}: the excitation would last {duration:g} s, more than the {MAX_DURATION:g} s a "
                          "run may")
    return duration


def _count(name: str, duration: float, sample_period: float) -> int:
    """duration / sample_period as a whole number of samples, or ConfigError."""
    samples = _lasting(name, duration) / positive("sample_period", sample_period)
    count = round(samples)
    if count < 1 or abs(samples - count) > 1e-6 * samples:
        raise ConfigError(f"{name}: {duration:g} s must be a whole number of {sample_period:g} s "
                          f"samples (got {samples:.6g})")
    return count


@dataclass(frozen=True)
class Chirp:
    """Logarithmic sweep from f0 to f1 Hz in ``duration`` s: r(t) = A sin(2 pi f0 D (e^(t/D) - 1)),
    D = duration / ln(f1/f0); every octave gets the same time."""

    f0: float = 1.0          # Hz
    f1: float = 300.0        # Hz
    duration: float = 10.0   # s
    amplitude: float = 0.5   # peak, normalized command

    def __post_init__(self):
        _band(self.f0, self.f1)
        _lasting("excitation.duration", positive("excitation.duration", self.duration))
        within("excitation.amplitude", self.amplitude, 0.0, 1.0)

    @property
    def periods(self) -> int:
        """A sweep is one period of its own (``ExcitationTable``)."""
        return 1

    def band(self, sample_period: float) -> tuple[float, float]:
        _below_nyquist("excitation.f1", self.f1, sample_period)
        return (float(self.f0), float(self.f1))

    def samples(self, sample_period: float) -> np.ndarray:
        self.band(sample_period)
        t = np.arange(_count("excitation.duration", self.duration, sample_period)) * sample_period
        rate = self.duration / math.log(self.f1 / self.f0)
        return self.amplitude * np.sin(2.0 * math.pi * self.f0 * rate * np.expm1(t / rate))


@dataclass(frozen=True)
class Multisine:
    """Sum of equal cosines on the lines k * resolution in [f0, f1] Hz, with Schroeder's phases
    phi_k = -pi k (k - 1) / K (a crest factor near 1.7 instead of sqrt(2 K)), scaled to the peak
    ``amplitude``. Periodic over 1/resolution s: a window of whole periods has no leakage."""

    f0: float = 1.0           # Hz, lowest line (rounded up to a multiple of resolution)
    f1: float = 300.0         # Hz, highest line (rounded down)
    resolution: float = 1.0   # Hz between lines; the period is 1/resolution
    amplitude: float = 0.6    # peak, normalized command
    periods: int = 6

    def __post_init__(self):
        _band(self.f0, self.f1)
        _lasting("excitation.resolution", 1.0 / positive("excitation.resolution", self.resolution))
        if self.f0 < self.resolution * (1.0 - 1e-9):
            raise ConfigError(f"excitation.f0: must be at least the resolution {self.resolution:g} Hz "
                              f"(the first line is one period's frequency) (got {self.f0!r})")
        if not self.lines.size:
            raise ConfigError(f"excitation.resolution: no line k * {self.resolution:g} Hz between "
                              f"f0 = {self.f0:g} and f1 = {self.f1:g} Hz (got {self.resolution!r})")
        within("excitation.amplitude", self.amplitude, 0.0, 1.0)
        whole_number("excitation.periods", self.periods, 1)
        _lasting("excitation.periods", self.duration)

    @property
    def period(self) -> float:
        """s: the signal repeats after this."""
        return 1.0 / self.resolution

    @property
    def duration(self) -> float:
        return self.periods * self.period

    @property
    def harmonics(self) -> np.ndarray:
        """Line numbers k (frequency k * resolution) of the excited lines."""
        first = math.ceil(self.f0 / self.resolution - 1e-9)
        last = math.floor(self.f1 / self.resolution + 1e-9)
        return np.arange(first, last + 1)

    @property
    def lines(self) -> np.ndarray:
        """Hz: the excited frequencies."""
        return self.harmonics * self.resolution

    def band(self, sample_period: float) -> tuple[float, float]:
        _below_nyquist("excitation.f1", float(self.lines[-1]), sample_period)
        return (float(self.lines[0]), float(self.lines[-1]))

    def samples(self, sample_period: float) -> np.ndarray:
        self.band(sample_period)
        count = _count("excitation.resolution", self.period, sample_period)
        harmonics = self.harmonics
        k = np.arange(1, len(harmonics) + 1)
        spectrum = np.zeros(count // 2 + 1, dtype=complex)
        spectrum[harmonics] = np.exp(-1j * math.pi * k * (k - 1) / len(k))
        one_period = np.fft.irfft(spectrum, count)
        return np.tile(one_period * (self.amplitude / np.max(np.abs(one_period))), self.periods)


# Feedback taps of a maximum-length Fibonacci shift register for each order n (the primitive
# polynomial x^n + sum x^tap + 1, as tabulated for LFSRs).
PRBS_TAPS = {5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4), 9: (9, 5), 10: (10, 7), 11: (11, 9),
             12: (12, 11, 10, 4), 13: (13, 12, 11, 8), 14: (14, 13, 12, 2), 15: (15, 14),
             16: (16, 15, 13, 4)}


@dataclass(frozen=True)
class Prbs:
    """Maximum-length pseudo-random binary sequence of +-amplitude: 2^order - 1 bits, each held
    for ``clock_divider`` samples. Its power is within 3 dB of flat from the lowest line
    f_clock / (2^order - 1) up to 0.443 f_clock (f_clock = 1 / (clock_divider * sample period));
    periodic over its 2^order - 1 bits."""

    order: int = 12
    clock_divider: int = 4
    amplitude: float = 0.5
    periods: int = 2

    def __post_init__(self):
        if self.order not in PRBS_TAPS:
            raise ConfigError(f"excitation.order: must be a whole number in {min(PRBS_TAPS)}..{max(PRBS_TAPS)} "
                              f"(got {self.order!r})")
        whole_number("excitation.clock_divider", self.clock_divider, 1)
        within("excitation.amplitude", self.amplitude, 0.0, 1.0)
        whole_number("excitation.periods", self.periods, 1)

    def band(self, sample_period: float) -> tuple[float, float]:
        clock = 1.0 / (self.clock_divider * positive("sample_period", sample_period))
        return (clock / (2 ** self.order - 1), 0.443 * clock)

    def bits(self) -> np.ndarray:
        """One period of the sequence as +-1 (the register starts all ones)."""
        register, length = (1 << self.order) - 1, (1 << self.order) - 1
        out = np.empty(length)
        for i in range(length):
            out[i] = 1.0 if register & 1 else -1.0
            feedback = 0
            for tap in PRBS_TAPS[self.order]:
                feedback ^= register >> (self.order - tap)
            register = (register >> 1) | ((feedback & 1) << (self.order - 1))
        return out

    def samples(self, sample_period: float) -> np.ndarray:
        self.band(sample_period)
        _lasting("excitation.order, clock_divider, periods", (2 ** self.order - 1) * self.clock_divider * self.periods
                 * sample_period)
        return self.amplitude * np.tile(np.repeat(self.bits(), self.clock_divider), self.periods)


@dataclass(frozen=True)
class Triangle:
    """Slow triangular position reference (rad of output angle) for friction and backlash: from
    ``offset`` up to offset + amplitude, down to offset - amplitude and back, at ``speed`` rad/s,
    ``cycles`` times. Between reversals the loop moves at constant low speed; at each reversal both
    the velocity and the wire's pulling side change sign."""

    amplitude: float = 1.0   # rad
    speed: float = 1.0       # rad/s
    offset: float = 0.0      # rad
    cycles: int = 2

    def __post_init__(self):
        positive("excitation.amplitude", self.amplitude)
        positive("excitation.speed", self.speed)
        finite("excitation.offset", self.offset)
        whole_number("excitation.cycles", self.cycles, 1)
        _lasting("excitation.cycles", self.duration)

    @property
    def period(self) -> float:
        return 4.0 * self.amplitude / self.speed

    @property
    def duration(self) -> float:
        return self.cycles * self.period

    def band(self, sample_period: float) -> tuple[float, float]:
        """The fundamental; the triangle's odd harmonics fall off as 1/n^2."""
        positive("sample_period", sample_period)
        return (1.0 / self.period, 1.0 / self.period)

    def __call__(self, t):
        """Reference angle at t (s, a number or an array): usable as a Controller's reference."""
        phase = np.mod(np.asarray(t) / self.period + 0.25, 1.0)   # + 0.25: start at the offset, rising
        value = self.offset + self.amplitude * (1.0 - 4.0 * np.abs(phase - 0.5))
        return float(value) if value.ndim == 0 else value

    def samples(self, sample_period: float) -> np.ndarray:
        return self(np.arange(_count("excitation.duration", self.duration, sample_period)) * sample_period)


@dataclass(frozen=True)
class ExcitationTable:
    """r_k for the k-th sample since a law started: 0 for ``delay`` samples, then one ``period``
    of the signal repeated ``periods`` times, then 0 (what the generated C keeps: one period)."""

    delay: int
    period: np.ndarray
    periods: int

    @classmethod
    def of(cls, signal, start: float, sample_period: float) -> "ExcitationTable":
        """The table of a signal (Chirp, Multisine, Prbs) started ``start`` s after the law."""
        samples = signal.samples(sample_period)
        return cls(round(start / sample_period), samples[:samples.size // signal.periods], signal.periods)

    def samples(self) -> np.ndarray:
        """r_k from k = 0 up to its last nonzero stretch."""
        return np.concatenate([np.zeros(self.delay), np.tile(self.period, self.periods)])


class ExcitedLaw:
    """A stabilizing law with an excitation added at its output, the actuator input:
    u_k = law(reference, measurement)_k + r_k for the k-th sample since the law started, 0 after
    the last sample of r. It has the interface the Controller uses (sample_period, reset, update,
    track), so it runs in ``simulation.simulate`` and wherever a law does."""

    def __init__(self, law: ControlLaw, excitation: np.ndarray):
        self.law = law
        self.name = law.name
        self.sample_period = law.sample_period
        self.excitation = np.asarray(excitation, dtype=float)
        self.samples = 0
        self._added = 0.0

    def _next(self) -> float:
        return float(self.excitation[self.samples]) if self.samples < self.excitation.size else 0.0

    def reset(self, measurement: Measurement, reference: float, command: float) -> None:
        self.law.reset(measurement, reference, command - self._next())

    def update(self, measurement: Measurement, reference: float) -> float:
        self._added = self._next()
        self.samples += 1
        return self.law.update(measurement, reference) + self._added

    def track(self, applied: float) -> None:
        self.law.track(applied - self._added)
