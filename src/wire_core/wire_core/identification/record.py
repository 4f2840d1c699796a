"""The record of one identification experiment (``Recording``) and the refusals every estimator
shares: one line, ``identification: REASON`` (a ConfigError)."""

from dataclasses import dataclass

import numpy as np

from ..dsp import DspConfig, dac_code, pwm_command
from ..simulation import Trace
from ..validation import ConfigError, non_negative, positive

__all__ = ["FORCE_CONSTANT", "SATURATED", "SATURATED_SHARE", "Recording", "refuse_clipped", "refuse_saturated"]

FORCE_CONSTANT = 17.0          # N per unit command: k_f, the free scale (docs/plant-model.md)
SATURATED = 1.0 - 1.0 / 2048   # |u| at or above this is the actuator's limit (the 12-bit DAC's last code)
SATURATED_SHARE = 0.5          # a record saturated longer than this share of it is refused


def _fail(reason: str, kind: type[ConfigError] = ConfigError):
    raise kind(f"identification: {reason}")


@dataclass(frozen=True)
class Recording:
    """One experiment, one row per sample (the plant tick in the graph's bags).

    ``command`` is the command in effect from ``time + command_delay`` to the next sample's
    (the DSP's ADC + compute + DAC time, 10 us by default), so the record carries the zero-order
    hold exactly. The positions are the plant's own (``sensor_steps`` None: /wire/joint_states,
    only a simulation has them) or the DSP's readings (``sensor_steps`` = the resolutions of the
    motor and the output sensor, m and rad: /dsp/adc, quantized and noisy, what hardware gives).
    """

    time: np.ndarray             # s, uniform
    command: np.ndarray          # applied u, normalized
    motor_position: np.ndarray   # y_m, m
    output_angle: np.ndarray     # y = k_t y_p, rad
    excitation: np.ndarray | None = None   # r, normalized command added at the actuator input
    command_delay: float = 10e-6           # s
    k_t: float = 200.0                     # rad/m, wire position to output angle (Table 1)
    sensor_steps: tuple | None = None      # (motor m, output rad) when the positions are readings
    sensor_ranges: tuple | None = None     # ((low, high) m, (low, high) rad): the ADCs' first and last codes

    def __post_init__(self):
        names = ["time", "command", "motor_position", "output_angle"]
        if self.excitation is not None:
            names.append("excitation")
        for name in names:
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))
        length = len(self.time)
        for name in names:
            values = getattr(self, name)
            if values.shape != (length,):
                _fail(f"{name}: must be one value per sample like time ({length}) (got shape {values.shape})")
            if not np.all(np.isfinite(values)):
                _fail(f"{name}: must be finite (got {np.count_nonzero(~np.isfinite(values))} bad values)")
        if length < 16:
            _fail(f"record: need at least 16 samples (got {length})")
        steps = np.diff(self.time)
        if not np.all(np.abs(steps - steps[0]) <= 1e-6 * steps[0]) or steps[0] <= 0.0:
            _fail(f"time: samples must be evenly spaced and increasing (steps {steps.min():g} .. {steps.max():g} s)")
        non_negative("identification: command_delay", self.command_delay)
        if self.command_delay >= steps[0]:
            _fail(f"command_delay: must be shorter than the sample period {steps[0]:g} s "
                  f"(got {self.command_delay!r})")
        positive("identification: k_t", self.k_t)
        if self.sensor_steps is not None:
            steps = tuple(positive(f"identification: sensor_steps[{i}]", step) for i, step in
                          enumerate(self.sensor_steps))
            if len(steps) != 2:
                _fail(f"sensor_steps: must be (motor m, output rad) (got {self.sensor_steps!r})")
            object.__setattr__(self, "sensor_steps", steps)
        if self.sensor_ranges is not None:
            ranges = tuple(tuple(map(float, limits)) for limits in self.sensor_ranges)
            if len(ranges) != 2 or any(len(limits) != 2 or not limits[0] < limits[1] for limits in ranges):
                _fail(f"sensor_ranges: must be ((low, high) m, (low, high) rad) (got {self.sensor_ranges!r})")
            object.__setattr__(self, "sensor_ranges", ranges)

    @classmethod
    def from_trace(cls, trace: Trace, excitation=None, dsp: DspConfig | None = None,
                   k_t: float = 200.0, readings: bool = False) -> "Recording":
        """From an offline run (``simulation.simulate``, the DSP sampling every tick): the
        controller's command through the DSP's DAC and PWM (what the plant applied), the excitation
        of each sample, and the plant's positions, or with ``readings`` what the DSP read of them
        (``DspConfig.readings`` of the run's DSP, its sensors' imperfections with their own generators: the
        run's readings exactly)."""
        dsp = dsp or DspConfig()
        zero = 1 << (dsp.dac_bits - 1)
        applied = np.array([pwm_command(dac_code(u, zero, 2 * zero - 1), zero) for u in trace.command])
        if excitation is not None:       # ExcitedLaw adds nothing after its last sample
            excitation = np.asarray(excitation, dtype=float)[:len(trace)]
            excitation = np.concatenate([excitation, np.zeros(len(trace) - len(excitation))])
        positions, steps, ranges = (trace.motor_position, trace.load_angle), None, None
        if readings:
            if dsp.faults.active:
                _fail("readings: the DSP's faults are not reproduced here (faults.* must be none)")
            positions = dsp.readings(*positions)
            steps = (dsp.motor_sensor.resolution, dsp.load_sensor.resolution)
            ranges = tuple(channel.limits for channel in (dsp.motor_sensor, dsp.load_sensor))
        return cls(trace.time, applied, *positions, excitation, dsp.output_delay, k_t, steps, ranges)

    @property
    def sample_period(self) -> float:
        return float(self.time[1] - self.time[0])

    @property
    def duration(self) -> float:
        return len(self.time) * self.sample_period

    @property
    def load_position(self) -> np.ndarray:
        """y_p = y / k_t, m."""
        return self.output_angle / self.k_t

    @property
    def readings(self) -> bool:
        """Whether the positions are the DSP's readings (quantized, noisy), not the plant's own."""
        return self.sensor_steps is not None


def refuse_saturated(name: str, record: Recording) -> None:
    """Refuse a record whose command is at the actuator's limit in more than SATURATED_SHARE of its
    samples: the loop did not apply the excitation."""
    share = float(np.mean(np.abs(record.command) >= SATURATED))
    if share > SATURATED_SHARE:
        _fail(f"the command is at the actuator's limit in {share:.0%} of the {name} record: the loop was "
              "saturated; lower the excitation amplitude or the speed")


def refuse_clipped(name: str, record: Recording) -> None:
    """Refuse a record of readings in which a sensor reads its ADC's first or last code at two
    samples in a row or more (a wild code there is alone): the sensor clipped, and the fit would
    take its flat tops for the plant's motion."""
    if record.sensor_ranges is None:
        return
    for sensor, values, (low, high) in zip(("motor", "output"), (record.motor_position, record.output_angle),
                                            record.sensor_ranges):
        margin = 0.5 * (high - low) / (1 << 20)
        limit = (values <= low + margin) | (values >= high - margin)
        clipped = limit[1:] & limit[:-1]
        if clipped.any():
            first = record.time[int(np.argmax(clipped))] - record.time[0]
            _fail(f"the {sensor} sensor reads the end of its range ({low:g} .. {high:g} "
                  f"{'m' if sensor == 'motor' else 'rad'}) in {int(np.count_nonzero(limit))} samples of the {name} "
                  f"record (first at {first:.3f} s): it clipped; lower the amplitude, or use a sensor with a larger "
                  "range")
