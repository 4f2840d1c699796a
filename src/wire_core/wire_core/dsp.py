"""Emulation of the paper's DSP I/O (section 5.1): 14-bit ADC, 12-bit DAC, PWM + SIGN.

The TMS320C30 board samples the two position sensors with a 14-bit ADC, runs the
control law, and writes a 12-bit DAC whose value the motor driver turns into a PWM
duty cycle and a SIGN line. Each conversion takes 5 us, so a new output reaches the
motor ``adc_conversion + compute_time + dac_conversion`` after the sample instant.
"""

from dataclasses import dataclass, field, replace
import math

from .jit import njit
import numpy as np

from .faults import DspFaults
from .validation import ConfigError, non_negative, positive, seed, whole_multiple, within

SENSOR_NOISE_STREAMS = (2, 3)   # the noise generators of the motor and the load channel: [noise_seed, stream]
DRIFT_STREAMS = (4, 5)          # their low-frequency noise's generators
OUTLIER_STREAMS = (6, 7)        # their wild codes' generators
NOISE_BLOCK = 4096              # draws a sensor's generators give at once (Dsp.noise_draws)
DRAWS = 6                       # Dsp.counts[DRAWS + sensor]: the index of the sensor's next draws
# Dsp.imperfections[sensor]: what a reading adds to the true value (``sensor_reading``)
NOISE_RMS, GAIN_ERROR, ZERO_OFFSET, DRIFT_RMS, DRIFT_DECAY, OUTLIER_RATE = range(6)


@njit(cache=True)
def adc_counts(value, resolution, lsb, zero_code, top):
    """ADC code of a physical value: round(round(value/resolution)*resolution / lsb) + zero, clipped."""
    sensed = math.floor(value / resolution + 0.5) * resolution
    code = math.floor(sensed / lsb + 0.5) + zero_code
    return min(max(code, 0), top)


@njit(cache=True)
def sensor_reading(value, sensor, imperfections, drift_state, draws, index, top):
    """What the sensor reads at the true ``value`` (``AdcChannel``): (1 + gain error) value + offset
    + noise n_k + d_k, d its low-frequency noise, d_0 = drift m_0 and d_k = a d_k-1 + drift
    sqrt(1 - a^2) m_k (a = exp(-T / drift_time_constant): stationary, of rms ``drift``); n_k, m_k
    and the outlier's u_k are column ``index`` of the sensor's ``draws`` (N(0, 1), N(0, 1),
    U[0, 1)), ``drift_state[sensor]`` is d (NaN before the first reading). Returns (the value read,
    the code of a wild reading, or -1: u_k < outlier_rate gives the code floor(u_k / rate (top + 1)),
    any of the ADC's codes alike)."""
    p = imperfections[sensor]
    if p[GAIN_ERROR] != 0.0:
        value *= 1.0 + p[GAIN_ERROR]
    if p[ZERO_OFFSET] != 0.0:
        value += p[ZERO_OFFSET]
    if p[NOISE_RMS] > 0.0:
        value += p[NOISE_RMS] * draws[sensor, 0, index]
    if p[DRIFT_RMS] > 0.0:
        drift = drift_state[sensor]
        drift = p[DRIFT_RMS] * draws[sensor, 1, index] if drift != drift else \
            p[DRIFT_DECAY] * drift + p[DRIFT_RMS] * math.sqrt(1.0 - p[DRIFT_DECAY] ** 2) * draws[sensor, 1, index]
        drift_state[sensor] = drift
        value += drift
    wild = -1
    if p[OUTLIER_RATE] > 0.0 and draws[sensor, 2, index] < p[OUTLIER_RATE]:
        wild = min(int(draws[sensor, 2, index] / p[OUTLIER_RATE] * (top + 1)), top)
    return value, wild


@njit(cache=True)
def takes_draws(p) -> bool:
    """Whether a sensor's reading takes draws (``AdcChannel.draws``), of its row of imperfections."""
    return p[NOISE_RMS] > 0.0 or p[DRIFT_RMS] > 0.0 or p[OUTLIER_RATE] > 0.0


@njit(cache=True)
def read_code(value, sensor, imperfections, drift_state, draws, counts, channels, codes):
    """The ADC code of a sensor's reading of ``value`` (``Dsp.sensor_code``), its draws taken from
    column ``counts[DRAWS + sensor]`` of ``draws``; ``channels``, ``codes``: resolution and lsb,
    zero and top code of each sensor (``Dsp.kernel_arguments``)."""
    p = imperfections[sensor]
    if not (takes_draws(p) or p[GAIN_ERROR] != 0.0 or p[ZERO_OFFSET] != 0.0):
        return adc_counts(value, channels[2 * sensor], channels[2 * sensor + 1], codes[2 * sensor],
                          codes[2 * sensor + 1])
    index = 0
    if takes_draws(p):
        index = counts[DRAWS + sensor]
        counts[DRAWS + sensor] += 1
    value, wild = sensor_reading(value, sensor, imperfections, drift_state, draws, index, codes[2 * sensor + 1])
    if wild >= 0:
        return wild
    return adc_counts(value, channels[2 * sensor], channels[2 * sensor + 1], codes[2 * sensor], codes[2 * sensor + 1])


@njit(cache=True)
def read_codes(values, sensor, imperfections, draws, channels, codes):
    """``read_code`` of a sensor's successive ``values`` from a run's start (its draws from column 0)."""
    drift_state, counts = np.full(2, np.nan), np.zeros(DRAWS + 2, dtype=np.int64)
    out = np.empty(values.size, dtype=np.int64)
    for i in range(values.size):
        out[i] = read_code(values[i], sensor, imperfections, drift_state, draws, counts, channels, codes)
    return out


@njit(cache=True)
def dac_code(command, zero_code, top):
    """Offset-binary DAC code of a command in [-1, 1]: round(u 2**(bits-1)) + 2**(bits-1), clipped
    (a command beyond +-2 is taken as +-2, so its code is the top or 0; NaN gives the zero code: no
    drive)."""
    if command != command:
        return zero_code
    command = min(max(command, -2.0), 2.0)
    return min(max(math.floor(command * zero_code + 0.5) + zero_code, 0), top)


@njit(cache=True)
def pwm_command(code, zero_code):
    """The normalized command the motor driver applies for a DAC code: +duty with SIGN, else -duty."""
    offset = code - zero_code
    duty = min(abs(offset) / zero_code, 1.0)
    return duty if offset >= 0 else -duty


@dataclass(frozen=True)
class AdcChannel:
    """One sensor behind a bipolar ADC.

    The sensor reads (1 + gain_error) times its value, plus ``offset``, plus N(0, noise^2) (its
    white noise), plus its low-frequency noise (a first-order low-pass of white noise: rms
    ``drift``, time constant ``drift_time_constant``) (``sensor_reading``); it quantizes that to
    ``resolution`` (mid-tread); the ADC maps [-full_scale, full_scale) onto codes 0 .. 2**bits - 1
    with zero at 2**(bits-1) and clips outside that range. With probability ``outlier_rate`` a
    reading is a wild code instead, any of the ADC's codes alike. A calibration's and a data
    sheet's imperfections, in normal operation: all 0 by default (nothing drawn), seeded by
    ``DspConfig.noise_seed``.
    """

    name: str = field(metadata={"parameter": False})
    full_scale: float
    resolution: float
    bits: int = 14
    noise: float = 0.0                # rms of the sensor's white noise, in the channel's unit (m, rad)
    offset: float = 0.0               # its zero error, in the channel's unit
    gain_error: float = 0.0           # its gain's relative error: it reads (1 + gain_error) x
    drift: float = 0.0                # rms of its low-frequency noise, in the channel's unit
    drift_time_constant: float = 1.0  # s: that noise's correlation time
    outlier_rate: float = 0.0         # probability of a wild code per reading

    def __post_init__(self):
        positive(f"{self.name}.full_scale", self.full_scale)
        positive(f"{self.name}.resolution", self.resolution)
        non_negative(f"{self.name}.noise", self.noise)
        if not isinstance(self.bits, int) or not 1 <= self.bits <= 24:
            raise ConfigError(f"{self.name}.bits: must be a whole number in 1..24 (got {self.bits!r})")
        within(f"{self.name}.offset", self.offset, -self.full_scale, self.full_scale)
        within(f"{self.name}.gain_error", self.gain_error, -0.5, 0.5)
        non_negative(f"{self.name}.drift", self.drift)
        positive(f"{self.name}.drift_time_constant", self.drift_time_constant)
        within(f"{self.name}.outlier_rate", self.outlier_rate, 0.0, 1.0)

    def exact(self) -> "AdcChannel":
        """This channel without its imperfections: its quantization alone."""
        return replace(self, noise=0.0, offset=0.0, gain_error=0.0, drift=0.0, outlier_rate=0.0)

    @property
    def draws(self) -> bool:
        """Whether a reading takes draws (white or low-frequency noise, outliers)."""
        return self.noise > 0.0 or self.drift > 0.0 or self.outlier_rate > 0.0

    @property
    def imperfect(self) -> bool:
        """Whether the sensor reads anything but its value."""
        return self.draws or self.offset != 0.0 or self.gain_error != 0.0

    def imperfections(self, sample_period: float) -> list:
        """This channel's row of ``Dsp.imperfections`` (``sensor_reading``)."""
        return [self.noise, self.gain_error, self.offset, self.drift,
                math.exp(-sample_period / self.drift_time_constant), self.outlier_rate]

    @property
    def lsb(self) -> float:
        """Size of one ADC code in SI units: full_scale / 2**(bits-1)."""
        return self.full_scale / (1 << (self.bits - 1))

    @property
    def zero_code(self) -> int:
        return 1 << (self.bits - 1)

    @property
    def limits(self) -> tuple[float, float]:
        """The values of the first and the last code (a reading there may be clipped), SI units."""
        return self.value(0), self.value(self.top_code)

    @property
    def top_code(self) -> int:
        return (1 << self.bits) - 1

    def counts(self, value: float) -> int:
        """ADC code of a physical value (``adc_counts``)."""
        return adc_counts(value, self.resolution, self.lsb, self.zero_code, self.top_code)

    def value(self, counts: int) -> float:
        """Physical value of an ADC code, in SI units."""
        return (counts - self.zero_code) * self.lsb


@dataclass(frozen=True)
class AdcReading:
    """One sample of both channels: raw codes and their values in SI units (m, rad)."""

    motor_counts: int
    load_counts: int
    motor_position: float
    load_angle: float


@dataclass(frozen=True)
class PwmOutput:
    """What the DSP drives into the motor driver for one tick.

    ``delay`` is the time after the tick's start at which this output takes effect.
    """

    dac_counts: int
    duty: float
    sign: bool
    delay: float

    @property
    def command(self) -> float:
        """Normalized command the motor driver applies: +duty if SIGN else -duty."""
        return self.duty if self.sign else -self.duty


@dataclass(frozen=True)
class DspConfig:
    """DSP parameters; defaults are the paper's (section 5.1)."""

    sample_period: float = 200e-6
    adc_conversion: float = 5e-6
    dac_conversion: float = 5e-6
    compute_time: float = 0.0
    dac_bits: int = 12
    motor_sensor: AdcChannel = field(
        default_factory=lambda: AdcChannel("motor_sensor", full_scale=0.1, resolution=0.5e-3))
    load_sensor: AdcChannel = field(
        default_factory=lambda: AdcChannel("load_sensor", full_scale=12.288, resolution=0.0015))
    faults: DspFaults = field(default_factory=DspFaults)
    noise_seed: int = 0   # seed of both sensors' noise (independent streams, SENSOR_NOISE_STREAMS)

    def __post_init__(self):
        positive("sample_period", self.sample_period)
        seed("noise_seed", self.noise_seed)
        non_negative("adc_conversion", self.adc_conversion)
        non_negative("dac_conversion", self.dac_conversion)
        non_negative("compute_time", self.compute_time)
        if not isinstance(self.dac_bits, int) or not 2 <= self.dac_bits <= 24:
            raise ConfigError(f"dac_bits: must be a whole number in 2..24 (got {self.dac_bits!r})")
        if self.output_delay >= self.sample_period:
            raise ConfigError(
                f"compute_time: ADC + compute + DAC time ({self.output_delay:g} s) must be shorter "
                f"than sample_period ({self.sample_period:g} s)")

    @property
    def output_delay(self) -> float:
        """Time from the sample instant to the new output: ADC + compute + DAC conversion."""
        return self.adc_conversion + self.compute_time + self.dac_conversion

    def noise_generators(self) -> list[list[np.random.Generator]]:
        """Per sensor (motor, load), the generators of its white noise, its low-frequency noise and
        its outliers, [noise_seed, stream] each (SENSOR_NOISE_STREAMS, DRIFT_STREAMS,
        OUTLIER_STREAMS): independent of each other and of the faults' streams."""
        return [[np.random.default_rng([self.noise_seed, streams[sensor]])
                 for streams in (SENSOR_NOISE_STREAMS, DRIFT_STREAMS, OUTLIER_STREAMS)] for sensor in (0, 1)]

    @property
    def not_compiled(self) -> str:
        """Why the compiled loops (``closed_loop``) cannot emulate this DSP, '' if they can: they have
        no fault injection (``simulation.simulate`` has)."""
        return "faults: the compiled loop has no fault injection" if self.faults.active else ""

    @property
    def imperfections(self) -> np.ndarray:
        """Each sensor's row of imperfections (``AdcChannel.imperfections``, ``sensor_reading``)."""
        return np.array([channel.imperfections(self.sample_period) for channel in (self.motor_sensor, self.load_sensor)])

    @property
    def adc_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """(channels, codes) as ``read_code`` takes them: resolution and lsb, and zero and top code,
        of the motor's and the load's channel."""
        motor, load = self.motor_sensor, self.load_sensor
        return (np.array([motor.resolution, motor.lsb, load.resolution, load.lsb]),
                np.array([motor.zero_code, motor.top_code, load.zero_code, load.top_code], dtype=np.int64))

    def readings(self, motor_positions: np.ndarray, load_angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the DSP reads (SI) of the true values of a run's successive samples: ``Dsp.sample``
        of each from the run's start, the sensors' imperfections included, faults excluded."""
        arguments = (self.imperfections, self.run_draws(len(motor_positions)), *self.adc_tables)
        return tuple(channel.value(read_codes(np.ascontiguousarray(values, dtype=float), sensor, *arguments))
                     for sensor, (channel, values) in enumerate(((self.motor_sensor, motor_positions),
                                                                 (self.load_sensor, load_angles))))

    def run_draws(self, samples: int) -> np.ndarray:
        """The draws of ``samples`` readings of each sensor at once, (2, 3, samples): those that
        ``Dsp.next_draws`` takes block by block (numpy's Generator fills an array draw by draw), 0
        for a sensor that draws nothing (none at all when neither draws)."""
        channels = (self.motor_sensor, self.load_sensor)
        draws = np.zeros((2, 3, samples if any(channel.draws for channel in channels) else 0))
        for sensor, (channel, (white, drift, outlier)) in enumerate(zip(channels, self.noise_generators())):
            if channel.draws:
                draws[sensor] = white.standard_normal(samples), drift.standard_normal(samples), outlier.random(samples)
        return draws

    def replace(self, **changes) -> "DspConfig":
        return replace(self, **changes)


class Dsp:
    """The DSP's I/O on the plant tick: samples, then holds the DAC until the next sample.

    The next sample comes one sample period after the last (the active law's period, so a
    law switch changes the sampling on the sample boundary). Its state is one int64 array that
    compiled code shares (``wire_core.node_ticks``): ``counts`` = (next sample tick, held DAC code,
    whether the held code took effect after the output delay, the stamp of the next plant state
    expected, the stamp of the sample awaiting its command or -1, commands written, and per sensor
    the index of its next draws in ``noise_draws``, NOISE_BLOCK when they are used up).

    Each sensor's draws come from its generators a block at a time: numpy's Generator fills an
    array draw by draw, so the readings are the same as with one draw per reading, and the
    compiled tick takes its draws from the same block as the interpreted one.
    """

    def __init__(self, config: DspConfig, tick: float):
        self.config = config
        self.tick = tick
        whole_multiple("sample_period", config.sample_period, tick)
        self._dac_zero = 1 << (config.dac_bits - 1)
        self.counts = np.array([0, self._dac_zero, 0, 0, -1, 0, NOISE_BLOCK, NOISE_BLOCK], dtype=np.int64)
        self.noise_draws = np.zeros((2, 3, NOISE_BLOCK))   # each sensor's next draws (``next_draws``)
        self.imperfections = config.imperfections
        self.drift_state = np.full(2, np.nan)               # each sensor's low-frequency noise (``sensor_reading``)
        faults = config.faults
        self._noise = np.random.default_rng([faults.seed, 0])   # independent streams per fault
        self._loss = np.random.default_rng([faults.seed, 1])
        self._sensor_noise = config.noise_generators()
        self._stuck_value = None
        self.lost_commands = 0

    @property
    def next_sample(self) -> int:
        """Tick index of the next sample."""
        return int(self.counts[0])

    @property
    def held(self) -> PwmOutput:
        """The output in effect: the last DAC code written (its delay: the output delay once one was written)."""
        return self._pwm(int(self.counts[1]), self.config.output_delay if self.counts[2] else 0.0)

    @held.setter
    def held(self, output: PwmOutput) -> None:
        self.counts[1], self.counts[2] = output.dac_counts, output.delay != 0.0

    @property
    def config(self) -> DspConfig:
        return self._config

    @config.setter
    def config(self, config: DspConfig) -> None:
        """A new configuration (faults change at run time); ``compiled``: whether compiled code may
        sample and write for it (no fault: ``node_ticks.bridge_state_tick`` draws the sensors' noise)."""
        self._config = config
        self.compiled = not config.faults.active

    def next_draws(self, sensor: int) -> int:
        """The column of a sensor's next draws (0: motor, 1: load) in ``noise_draws``, the block
        refilled from its generators when used up (N(0, 1) of the white and of the low-frequency
        noise, U[0, 1) of the outliers)."""
        index = self.counts[DRAWS + sensor]
        if index >= NOISE_BLOCK:
            white, drift, outlier = self._sensor_noise[sensor]
            self.noise_draws[sensor] = (white.standard_normal(NOISE_BLOCK), drift.standard_normal(NOISE_BLOCK),
                                        outlier.random(NOISE_BLOCK))
            index = 0
        self.counts[DRAWS + sensor] = index + 1
        return int(index)

    def sensor_code(self, sensor: int, value: float) -> int:
        """The ADC code of what a sensor reads at the true ``value`` (``sensor_reading``: its
        imperfections; nothing drawn where they are 0)."""
        channel = (self.config.motor_sensor, self.config.load_sensor)[sensor]
        if not channel.imperfect:
            return channel.counts(value)
        index = self.next_draws(sensor) if channel.draws else 0
        value, wild = sensor_reading(value, sensor, self.imperfections, self.drift_state, self.noise_draws, index,
                                     channel.top_code)
        return wild if wild >= 0 else channel.counts(value)

    def is_sample_tick(self, tick_index: int) -> bool:
        return tick_index >= self.counts[0]

    def sample(self, motor_position: float, load_angle: float) -> AdcReading:
        """Convert the true sensor values (m, rad), through the sensor fault if any (faults.py) and
        each sensor's own imperfections (``sensor_code``), to ADC codes and back to SI."""
        faults = self.config.faults
        if faults.sensor != "none" and self.next_sample * self.tick >= faults.sensor_start:
            value = motor_position if faults.channel == "motor" else load_angle
            if faults.sensor == "noise":
                value += faults.noise * self._noise.standard_normal()
            elif faults.sensor == "stuck":
                self._stuck_value = value if self._stuck_value is None else self._stuck_value
                value = self._stuck_value
            else:                                   # dropout: the line reads zero
                value = 0.0
            motor_position, load_angle = (value, load_angle) if faults.channel == "motor" else (motor_position, value)
        motor, load = self.config.motor_sensor, self.config.load_sensor
        motor_counts, load_counts = self.sensor_code(0, motor_position), self.sensor_code(1, load_angle)
        return AdcReading(motor_counts, load_counts, motor.value(motor_counts), load.value(load_counts))

    def write(self, command: float, sample_period: float | None = None) -> PwmOutput:
        """DAC code of the controller's command in [-1, 1] (offset binary), then PWM duty + SIGN,
        held until the next sample, ``sample_period`` (default the configured one) after this
        one. With faults.command_loss the command may never arrive: the DAC then holds."""
        code = dac_code(command, self._dac_zero, (1 << self.config.dac_bits) - 1)
        loss = self.config.faults.command_loss
        if loss > 0.0 and self._loss.random() < loss:
            code = int(self.counts[1])
            self.lost_commands += 1
        return self._output(code, sample_period)

    def write_zero(self, sample_period: float | None = None) -> PwmOutput:
        """The safe state: DAC zero (PWM 0), the DSP's own output, so no command can be lost."""
        return self._output(self._dac_zero, sample_period)

    def _output(self, code: int, sample_period: float | None) -> PwmOutput:
        period = self.config.sample_period if sample_period is None else sample_period
        self.counts[0] += whole_multiple("sample_period", period, self.tick)
        self.counts[1], self.counts[2] = code, 1
        return self.held

    def hold(self) -> PwmOutput:
        """The output between samples: the last DAC code, already in effect from the tick's start."""
        return self._pwm(int(self.counts[1]), 0.0)

    def _pwm(self, code: int, delay: float) -> PwmOutput:
        command = pwm_command(code, self._dac_zero)
        return PwmOutput(code, abs(command), code >= self._dac_zero, delay)

    def kernel_arguments(self) -> tuple:
        """(channels, codes, imperfections, drift state, draws): resolution and lsb, and zero and top
        code, of the motor's and the load's channel, their imperfections and their draws, as
        ``node_ticks.bridge_state_tick`` takes them."""
        return (*self.config.adc_tables, self.imperfections, self.drift_state, self.noise_draws)
