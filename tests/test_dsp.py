"""DSP emulation against the paper's converter specifications (section 5.1)."""

import math

import numpy as np
import pytest

from wire_core.dsp import AdcChannel, Dsp, DspConfig
from wire_core.validation import ConfigError

TICK = 200e-6


def test_adc_has_14_bits_and_the_sensor_resolutions_of_the_paper():
    config = DspConfig()
    for channel, resolution in ((config.motor_sensor, 0.5e-3), (config.load_sensor, 0.0015)):
        assert channel.bits == 14
        assert channel.counts(-1e9) == 0 and channel.counts(1e9) == 2 ** 14 - 1
        # the quantization error of a reading is at most half the sensor resolution plus half an LSB
        values = np.linspace(-0.9, 0.9, 10001) * channel.full_scale
        errors = [abs(channel.value(channel.counts(v)) - v) for v in values]
        assert max(errors) <= resolution / 2 + channel.lsb / 2 + 1e-15
        assert max(errors) > 0.4 * resolution  # the sensor resolution dominates, not the ADC


def test_rotary_potentiometer_lsb_is_its_resolution():
    assert DspConfig().load_sensor.lsb == pytest.approx(0.0015, rel=1e-12)


def test_dac_is_12_bit_offset_binary_and_pwm_reproduces_the_command():
    dsp = Dsp(DspConfig(), TICK)
    for command in np.linspace(-1.0, 1.0, 4097):
        output = dsp.write(command)
        assert 0 <= output.dac_counts <= 4095
        # offset binary: codes reach -1 exactly but +1 only to 2047/2048
        assert abs(output.command - min(command, 2047 / 2048)) <= 0.5 / 2048 + 1e-15
        assert output.sign == (output.dac_counts >= 2048)
        assert 0.0 <= output.duty <= 1.0
    assert dsp.write(0.0).dac_counts == 2048 and dsp.write(0.0).duty == 0.0


def test_output_takes_effect_after_adc_compute_and_dac_conversion():
    dsp = Dsp(DspConfig(compute_time=20e-6), TICK)
    assert dsp.write(0.3).delay == pytest.approx(5e-6 + 20e-6 + 5e-6, abs=1e-18)
    held = dsp.hold()
    assert held.delay == 0.0 and held.dac_counts == dsp.write(0.3).dac_counts


def test_samples_follow_the_period_of_each_write():
    dsp = Dsp(DspConfig(sample_period=1e-3), TICK)
    samples = []
    for k in range(20):
        if dsp.is_sample_tick(k):
            samples.append(k)
            dsp.write(0.1, sample_period=None if k < 10 else 4e-4)  # a law switch to 400 us at tick 10
    assert samples == [0, 5, 10, 12, 14, 16, 18]


@pytest.mark.parametrize("build, field", [
    (lambda: AdcChannel("load_sensor", full_scale=12.0, resolution=0.0), "load_sensor.resolution"),
    (lambda: DspConfig(sample_period=-1.0), "sample_period"),
    (lambda: Dsp(DspConfig(sample_period=300e-6), TICK), "sample_period"),
    (lambda: DspConfig(compute_time=1e-3), "compute_time"),
])
def test_bad_dsp_values_are_refused_naming_the_field(build, field):
    with pytest.raises(ConfigError, match=f"^{field}:"):
        build()


def test_a_command_out_of_range_is_clipped_and_nan_is_no_drive():
    """A command beyond +-1 saturates the DAC on its side (also +-inf and +-1e300, whose float-to-integer
    conversion would otherwise wrap), and NaN writes the zero code: PWM 0, no drive."""
    dsp = Dsp(DspConfig(), 200e-6)
    top = (1 << DspConfig().dac_bits) - 1
    zero = 1 << (DspConfig().dac_bits - 1)
    for command, code in ((1e300, top), (math.inf, top), (3.0, top), (-1e300, 0), (-math.inf, 0), (-3.0, 0),
                          (math.nan, zero)):
        output = dsp.write(command)
        assert output.dac_counts == code, command
    assert dsp.write(math.nan).duty == 0.0
