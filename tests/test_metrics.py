"""Tracking metrics against analytic responses."""

import math

import numpy as np
import pytest

from wire_core.metrics import tracking_metrics
from wire_core.reference import Reference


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
