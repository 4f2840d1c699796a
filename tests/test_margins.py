"""wire_core.margins, the one margins implementation, against closed forms and python-control."""

import math

import control
import numpy as np
import pytest

from wire_core.margins import frequency_function, loop_margins


def test_a_third_order_loop_against_its_closed_form_and_python_control():
    """L = K / (s (s + 1) (s + 2)): Im L = 0 at w = sqrt(2), where |L| = K / 6: GM = 6 / K."""
    K = 2.0
    L = control.tf([K], [1.0, 3.0, 2.0, 0.0])
    response = frequency_function(L)
    found = loop_margins(lambda w: response(1j * w), 1e-3, 1e3)
    assert found["gain_margin_db"] == pytest.approx(20 * math.log10(6.0 / K), abs=1e-9)
    assert found["gain_margin_frequency_rad_s"] == pytest.approx(math.sqrt(2.0), rel=1e-9)
    gm, pm, _, w180, wc, _ = control.stability_margins(L)
    assert found["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
    assert found["crossover_rad_s"] == pytest.approx(wc, rel=1e-6)
    assert found["lower_gain_margin_db"] is None


def test_a_loop_above_one_at_its_phase_crossing_has_only_a_lower_margin():
    """K = 12: |L(j sqrt 2)| = 2, the loop is unstable and only a gain reduction by 2 stabilizes it."""
    response = frequency_function(control.tf([12.0], [1.0, 3.0, 2.0, 0.0]))
    found = loop_margins(lambda w: response(1j * w), 1e-3, 1e3)
    assert found["gain_margin_db"] is None
    assert found["lower_gain_margin_db"] == pytest.approx(-20 * math.log10(2.0), abs=1e-9)


def test_a_sampled_loop_real_at_nyquist_has_its_phase_crossover_there():
    """L(z) = k / (z + 1/2) is real at z = -1, L = -2 k: with k = 1/4, GM = 20 log10 2 at pi / T."""
    period = 1e-3
    loop = lambda w: 0.25 / (np.exp(1j * w * period) + 0.5)
    nyquist = math.pi / period
    found = loop_margins(loop, 1e-2, nyquist, nyquist=True)
    assert found["gain_margin_db"] == pytest.approx(20 * math.log10(2.0), abs=1e-12)
    assert found["gain_margin_frequency_rad_s"] == nyquist
    assert loop_margins(loop, 1e-2, nyquist)["gain_margin_db"] is None   # the end point is not looked at
