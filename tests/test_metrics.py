"""Tracking metrics against analytic responses."""

import math
import warnings

import numpy as np
import pytest

from wire_core.metrics import tracking_metrics
from wire_core.reference import Reference
from wire_core.validation import ConfigError


def second_order_step(t, zeta, omega):
    """Unit step response of omega^2 / (s^2 + 2 zeta omega s + omega^2)."""
    wd = omega * math.sqrt(1 - zeta ** 2)
    return 1 - np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta * omega / wd * np.sin(wd * t))


def test_overshoot_and_settling_of_a_second_order_step():
    zeta, omega = 0.3, 40.0
    reference = Reference("step", amplitude=0.5, offset=0.5)
    t = np.arange(0, 1.0, 1e-5)
    metrics = tracking_metrics(t, np.ones_like(t), second_order_step(t, zeta, omega), reference)
    assert metrics["overshoot_percent"] == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)),
                                                         rel=1e-4)
    # the 2 % envelope exp(-zeta omega t) / sqrt(1 - zeta^2) bounds the settling time from above
    envelope_time = -math.log(0.02 * math.sqrt(1 - zeta ** 2)) / (zeta * omega)
    assert 0.8 * envelope_time < metrics["settling_time"] <= envelope_time
    assert metrics["steady_state_error"] <= math.exp(-zeta * omega * 0.9) / math.sqrt(1 - zeta ** 2)


def test_square_wave_reference_of_the_paper():
    reference = Reference()
    assert reference(0.0) == 1.0 and reference(1.0) == 0.0 and reference(2.0) == 1.0  # 0.5 Hz, 1 rad wide
    assert [level for _, _, level in reference.plateaus(4.0)] == [1.0, 0.0, 1.0, 0.0]


def test_sine_metrics_give_the_peak_error_of_the_last_period():
    reference = Reference("sine")
    t = np.arange(0, 6.0, 1e-3)
    r = np.array([reference(x) for x in t])
    metrics = tracking_metrics(t, r, r - 0.01 * np.sin(3 * t), reference)
    assert metrics["overshoot_percent"] is None
    assert metrics["steady_state_error"] == pytest.approx(0.01, rel=1e-3)
    assert metrics["rms_error"] == pytest.approx(0.01 / math.sqrt(2), rel=2e-2)


def test_reference_stays_within_what_the_dsp_measures_and_samples():
    """The paper's DSP (section 5.1): the output angle sensor reads +-12.288 rad, and a 200 us
    sample gives a 2500 Hz Nyquist frequency. Offset +- amplitude may reach the sensor's range,
    not pass it; the frequency stays below Nyquist. A refusal names the parameter."""
    for accepted in (Reference(amplitude=12.288, offset=0.0), Reference(amplitude=2.288, offset=-10.0),
                     Reference(amplitude=0.0, offset=12.288), Reference("sine", frequency=2499.0)):
        assert abs(accepted.offset) + accepted.amplitude <= 12.288 and accepted.frequency < 2500.0
    refused = {"reference.amplitude": [dict(amplitude=1e9), dict(amplitude=12.3, offset=0.0),
                                       dict(amplitude=2.3, offset=-10.0), dict(amplitude=-0.1)],
               "reference.offset": [dict(offset=12.3, amplitude=0.0), dict(offset=-math.inf)],
               "reference.frequency": [dict(frequency=1e6), dict(frequency=2500.0), dict(frequency=0.0)]}
    for name, changes in refused.items():
        for change in changes:
            with pytest.raises(ConfigError) as error:
                Reference(**change)
            assert str(error.value).startswith(f"{name}: must be"), (change, error.value)
            assert str(error.value).endswith(f"(got {list(change.values())[0]!r})")
    with pytest.raises(ConfigError, match=r"reference.amplitude: must be in \[0, 11.788\] rad, so that offset 0.5 "):
        Reference(amplitude=1e9)


@pytest.mark.parametrize("shape", ["square", "sine", "step"])
@pytest.mark.parametrize("frequency", [2499.9, 1250.0, 0.5, 1e-13])
@pytest.mark.parametrize("amplitude, offset", [(0.5, 0.5), (0.0, 0.0), (12.288, 0.0)])
def test_every_accepted_reference_gives_finite_metrics_and_no_warning(shape, frequency, amplitude, offset):
    """A tracking lag of 0.01 rad: the errors are 0.01 rad, the metrics numbers or None (never nan),
    and numpy warns of nothing, however short a plateau is (near Nyquist: one sample or none)."""
    reference = Reference(shape, frequency=frequency, amplitude=amplitude, offset=offset)
    t = np.arange(0, 0.05, 2e-4)
    r = np.array([reference(x) for x in t])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        metrics = tracking_metrics(t, r, r - 0.01, reference)
    assert metrics["rms_error"] == pytest.approx(0.01) and metrics["max_abs_error"] == pytest.approx(0.01)
    assert all(value is None or math.isfinite(value) for value in metrics.values()), metrics
    assert metrics["steady_state_error"] is not None


def test_a_square_slower_than_the_run_is_measured_as_the_step():
    """A square wave whose first half period outlasts the run is a step at offset + amplitude."""
    t = np.arange(0, 1.0, 1e-4)
    output = 0.9 * second_order_step(t, 0.3, 40.0)
    square, step = Reference(frequency=1e-13), Reference("step")
    assert tracking_metrics(t, np.ones_like(t), output, square) == tracking_metrics(t, np.ones_like(t), output, step)
    assert tracking_metrics(t, np.ones_like(t), output, step)["overshoot_percent"] is not None


def test_no_sample_gives_no_metric():
    """A run stopped before its first tick: every metric None (n/a), no error."""
    assert set(tracking_metrics([], [], [], Reference()).values()) == {None}


@pytest.mark.parametrize("shape", ["square", "sine", "step", "triangle"])
def test_a_recorded_reference_given_in_blocks_has_the_metrics_of_its_shape(shape):
    """What replay --law computes of a recorded run (``TrackingMetrics`` over the recorded
    reference's values, a block at a time, told whether the shape is a wave without plateaus,
    ``reference.WAVES``) against ``tracking_metrics`` of the Reference itself: the same figures.
    A triangle's every tick is a new value, not a plateau: no plateau is kept (bounded memory)."""
    from wire_core.metrics import TrackingMetrics
    from wire_core.reference import WAVES
    reference = Reference(shape, 0.5, 1.0, 0.0)
    tick = 200e-6
    t = np.arange(round(6.0 / tick)) * tick
    r = np.array([reference(x) for x in t])
    y = np.convolve(r, np.full(200, 1 / 200))[:len(t)] + 1e-3 * np.sin(40 * t)   # a lagging, wavy output
    streamed = TrackingMetrics(shape in WAVES, reference.frequency)
    for start in range(0, len(t), 7001):
        block = slice(start, start + 7001)
        streamed.add(t[block], r[block], y[block], r[block])
    assert len(streamed.figures) <= len(reference.plateaus(6.0))
    expected = tracking_metrics(t, r, y, reference)
    found = streamed.result()
    assert found.keys() == expected.keys()
    for name, value in expected.items():
        assert found[name] == pytest.approx(value, rel=1e-9, abs=1e-12) if value is not None else found[name] is None, name
