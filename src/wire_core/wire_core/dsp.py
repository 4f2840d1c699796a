"""Emulation of the paper's DSP I/O (section 5.1): 14-bit ADC, 12-bit DAC, PWM + SIGN.

The TMS320C30 board samples the two position sensors with a 14-bit ADC, runs the
control law, and writes a 12-bit DAC whose value the motor driver turns into a PWM
duty cycle and a SIGN line. Each conversion takes 5 us, so a new output reaches the
motor ``adc_conversion + compute_time + dac_conversion`` after the sample instant.
"""

from dataclasses import dataclass, field, replace
import math

from numba import njit
import numpy as np

from .faults import DspFaults
from .validation import ConfigError, non_negative, positive, seed, whole_multiple

SENSOR_NOISE_STREAMS = (2, 3)   # the noise generators of the motor and the load channel: [noise_seed, stream]
NOISE_BLOCK = 4096              # N(0, 1) draws a sensor's generator gives at once (Dsp.noise_draws)
DRAWS = 6                       # Dsp.counts[DRAWS + sensor]: the index of the sensor's next draw


@njit(cache=True)
def adc_counts(value, resolution, lsb, zero_code, top):
    """ADC code of a physical value: round(round(value/resolution)*resolution / lsb) + zero, clipped."""
    sensed = math.floor(value / resolution + 0.5) * resolution
    code = math.floor(sensed / lsb + 0.5) + zero_code
    return min(max(code, 0), top)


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

    The sensor reads its value plus N(0, noise^2) (its own noise in normal operation: 0 by
    default, seeded by ``DspConfig.noise_seed``), quantizes that to ``resolution`` (mid-tread);
    the ADC maps [-full_scale, full_scale) onto codes 0 .. 2**bits - 1 with zero at 2**(bits-1)
    and clips outside that range.
    """

    name: str = field(metadata={"parameter": False})
    full_scale: float
    resolution: float
    bits: int = 14
    noise: float = 0.0    # rms of the sensor's noise, in the channel's unit (m, rad)

    def __post_init__(self):
        positive(f"{self.name}.full_scale", self.full_scale)
        positive(f"{self.name}.resolution", self.resolution)
        non_negative(f"{self.name}.noise", self.noise)
        if not isinstance(self.bits, int) or not 1 <= self.bits <= 24:
            raise ConfigError(f"{self.name}.bits: must be a whole number in 1..24 (got {self.bits!r})")

    @property
    def lsb(self) -> float:
        """Size of one ADC code in SI units: full_scale / 2**(bits-1)."""
        return self.full_scale / (1 << (self.bits - 1))

    @property
    def zero_code(self) -> int:
        return 1 << (self.bits - 1)

    @property
    def top_code(self) -> int:
        return (1 << self.bits) - 1

    def counts(self, value: float) -> int:
        """ADC code of a physical value (``adc_counts``)."""
        return adc_counts(value, self.resolution, self.lsb, self.zero_code, self.top_code)

    def read(self, value: float, generator: np.random.Generator) -> int:
        """ADC code of what the sensor reads at the true ``value``: value + noise * N(0, 1), the draw
        taken from ``generator`` only when noise > 0 (so a noiseless run draws nothing)."""
        if self.noise > 0.0:
            value += self.noise * generator.standard_normal()
        return self.counts(value)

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

    def noise_generators(self) -> list[np.random.Generator]:
        """The motor's and the load's sensor noise generators, [noise_seed, stream] each
        (SENSOR_NOISE_STREAMS): independent of each other and of the faults' streams."""
        return [np.random.default_rng([self.noise_seed, stream]) for stream in SENSOR_NOISE_STREAMS]

    @property
    def not_compiled(self) -> str:
        """Why the compiled loops (``closed_loop``) cannot emulate this DSP, '' if they can: they have
        no fault injection and no sensor noise (``simulation.simulate`` has both)."""
        if self.faults.active:
            return "faults: the compiled loop has no fault injection"
        noisy = [channel.name for channel in (self.motor_sensor, self.load_sensor) if channel.noise > 0.0]
        return f"{noisy[0]}.noise: the compiled loop has no sensor noise" if noisy else ""

    def replace(self, **changes) -> "DspConfig":
        return replace(self, **changes)


class Dsp:
    """The DSP's I/O on the plant tick: samples, then holds the DAC until the next sample.

    The next sample comes one sample period after the last (the active law's period, so a
    law switch changes the sampling on the sample boundary). Its state is one int64 array that
    compiled code shares (``wire_core.node_ticks``): ``counts`` = (next sample tick, held DAC code,
    whether the held code took effect after the output delay, the stamp of the next plant state
    expected, the stamp of the sample awaiting its command or -1, commands written, and per sensor
    the index of its next noise draw in ``noise_draws``, NOISE_BLOCK when they are used up).

    Each sensor's noise is drawn from its generator a block at a time: numpy's Generator fills an
    array draw by draw, so the readings are the same as with one draw per reading, and the
    compiled tick takes its draws from the same block as the interpreted one.
    """

    def __init__(self, config: DspConfig, tick: float):
        self.config = config
        self.tick = tick
        whole_multiple("sample_period", config.sample_period, tick)
        self._dac_zero = 1 << (config.dac_bits - 1)
        self.counts = np.array([0, self._dac_zero, 0, 0, -1, 0, NOISE_BLOCK, NOISE_BLOCK], dtype=np.int64)
        self.noise_draws = np.zeros((2, NOISE_BLOCK))   # each sensor's next N(0, 1) draws (``noise_draw``)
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

    def noise_draw(self, sensor: int) -> float:
        """The next N(0, 1) draw of a sensor's noise (0: motor, 1: load), the block refilled from its
        generator when used up."""
        index = self.counts[DRAWS + sensor]
        if index >= NOISE_BLOCK:
            self.noise_draws[sensor] = self._sensor_noise[sensor].standard_normal(NOISE_BLOCK)
            index = 0
        self.counts[DRAWS + sensor] = index + 1
        return float(self.noise_draws[sensor, index])

    def is_sample_tick(self, tick_index: int) -> bool:
        return tick_index >= self.counts[0]

    def sample(self, motor_position: float, load_angle: float) -> AdcReading:
        """Convert the true sensor values (m, rad), through the sensor fault if any (faults.py) and
        each sensor's own noise (``AdcChannel.noise``; nothing is drawn where it is 0), to ADC codes
        and back to SI."""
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
        if motor.noise > 0.0:
            motor_position += motor.noise * self.noise_draw(0)
        if load.noise > 0.0:
            load_angle += load.noise * self.noise_draw(1)
        motor_counts, load_counts = motor.counts(motor_position), load.counts(load_angle)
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
        """(channels, codes, noise, draws): resolution and lsb, and zero and top code, of the motor's
        and the load's channel, their noise's rms and the noise draws, as
        ``node_ticks.bridge_state_tick`` takes them."""
        motor, load = self.config.motor_sensor, self.config.load_sensor
        return (np.array([motor.resolution, motor.lsb, load.resolution, load.lsb]),
                np.array([motor.zero_code, motor.top_code, load.zero_code, load.top_code], dtype=np.int64),
                np.array([motor.noise, load.noise]), self.noise_draws)
