"""Offline experiment tools: exact plant sampling with the DSP delay, loop margins, HF activity."""

import math
import subprocess

import control
import numpy as np
import pytest
import yaml

from wire_core.experiment import (discrete_plant, high_frequency_command_rms, linear_loop, offline_run)
from wire_core.laws import build_law, load_law_file
from wire_core.plant import PlantParameters
from wire_core.reference import Reference
from wire_core.simulation import Trace

from conftest import REPO


def test_sampled_plant_with_delay_splits_the_zero_order_hold():
    """G0 = ZOH input matrix over T - d; G0 + G1 = ZOH input matrix over T (python-control c2d)."""
    params = PlantParameters.identified()
    plant = control.ss(*params.linear_state_space())
    period, delay = 200e-6, 10e-6
    a, b, c = discrete_plant(params, period, delay)
    full, late = control.c2d(plant, period, "zoh"), control.c2d(plant, period - delay, "zoh")
    assert np.allclose(a[:4, :4], full.A, rtol=1e-12, atol=1e-15)
    assert np.allclose(b[:4], late.B, rtol=1e-12, atol=1e-18)
    assert np.allclose(b[:4] + a[:4, 4:], full.B, rtol=1e-12, atol=1e-18)
    assert np.array_equal(c @ np.array([1.0, 0, 2.0, 0, 0]), [1.0, 2.0 * params.k_t])


def test_pd_margins_agree_with_the_continuous_loop():
    """Discrete loop at 200 us vs the continuous PD * eq. (2) loop: same crossover, GM within 0.2 dB."""
    law = load_law_file(REPO / "config/controllers/pd.yaml")
    loop = linear_loop(law)
    s = control.tf("s")
    kp, kd, tau = (law.coefficients[k] for k in ("kp", "kd", "derivative_time_constant"))
    plant = control.tf([5608, 7852444], [1, 364, 320733, 43960000, 0]) * 200
    gm, pm, _, wc = control.margin((float(kp) + float(kd) * s / (float(tau) * s + 1)) * plant)
    assert loop.stable
    assert loop.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=0.2)
    assert loop.crossover == pytest.approx(wc, rel=0.01)
    # sampling and the 10 us delay cost phase: about wc * (T/2 + d) rad
    assert pm - loop.phase_margin_deg == pytest.approx(math.degrees(wc * (100e-6 + 10e-6)), abs=0.5)


def test_an_unstable_gain_is_reported_unstable():
    law = build_law({"law": "pd", "sample_period": 2e-4,
                     "coefficients": {"kp": 40.0, "kd": 0.0, "derivative_time_constant": 0.003}})
    loop = linear_loop(law)
    assert not loop.stable and loop.gain_margin_db < 0


def test_high_frequency_activity_is_the_rms_above_100_hz():
    t = np.arange(20000) * 200e-6
    zeros = np.zeros_like(t)
    trace = Trace(t, *([zeros] * 6), zeros, 0.3 * np.sin(2 * np.pi * 200 * t) + 0.5 * np.sin(2 * np.pi * 20 * t))
    assert high_frequency_command_rms(trace) == pytest.approx(0.3 / math.sqrt(2), rel=1e-9)


def test_offline_run_samples_at_the_law_period(tmp_path):
    document = yaml.safe_load((REPO / "config/controllers/pd.yaml").read_text())
    document["sample_period"] = 1e-3
    trace = offline_run(build_law(document), Reference(), 0.02)
    changes = np.nonzero(np.diff(trace.command))[0] + 1
    assert len(trace) == 100 and np.all(changes % 5 == 0)


def test_compare_writes_the_table_and_the_figure(tmp_path, ros_env):
    out = tmp_path / "results.md"
    result = subprocess.run(["wire-sim", "compare", "--laws", "pd", "--duration", "0.5", "--out", str(out)],
                            env=ros_env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    text = out.read_text()
    assert "## Square wave" in text and "## Sine wave" in text and "| pd |" in text
    assert out.with_suffix(".png").stat().st_size > 10000
    assert "[2/2]" in result.stderr  # progress


def test_compare_refuses_an_unknown_law(tmp_path, ros_env):
    result = subprocess.run(["wire-sim", "compare", "--laws", "fuzzy", "--out", str(tmp_path / "r.md")],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "fuzzy" in result.stderr and result.stderr.count("\n") == 1


@pytest.fixture(scope="module")
def paper_comparison():
    """The laws on the paper's 0.5 Hz, 1 rad square and sine, offline on the default nonlinear plant."""
    from wire_core.report import compare
    files = {law: REPO / f"config/controllers/{law}.yaml" for law in ("hinf", "observer", "smc")}
    return {(result.law, result.reference): result for result in compare(files, ["square", "sine"], 4.0)}


def test_hinf_tracks_the_square_wave_with_no_steady_state_error(paper_comparison):
    """Paper 5.2: "There is no steady state error" (H-infinity); within one 0.0015 rad sensor step."""
    assert paper_comparison["hinf", "square"].metrics["steady_state_error"] < 0.0015


@pytest.mark.parametrize("shape", ["square", "sine"])
def test_hinf_is_quieter_than_the_observer_law(paper_comparison, shape):
    """Paper 5.2: the observer law makes "noisy sound", the H-infinity law does not: less command above 100 Hz."""
    hinf, observer = paper_comparison["hinf", shape], paper_comparison["observer", shape]
    assert hinf.metrics["hf_command_rms"] < observer.metrics["hf_command_rms"]


def test_sliding_mode_shows_a_steady_state_error(paper_comparison):
    """Paper 5.2: "there is a steady state error" (sliding mode): more than ten sensor steps."""
    result = paper_comparison["smc", "square"]
    assert result.stable and result.metrics["steady_state_error"] > 10 * 0.0015


@pytest.mark.parametrize("law", ["pd", "observer", "smc", "hinf"])
def test_every_shipped_law_is_stable_on_the_nominal_linear_plant(law):
    """Discrete closed-loop eigenvalues inside the unit circle; margins reported. (hinf_paper, eq. (21),
    is unstable on eq. (2): tests/test_hinf.py and docs/hinf-design.md.)"""
    loop = linear_loop(load_law_file(REPO / f"config/controllers/{law}.yaml"))
    assert loop.pole_radius < 1.0
    assert loop.gain_margin_db > 3.0 and loop.phase_margin_deg > 30.0 and loop.crossover > 0


def test_the_results_figure_says_what_u_is_and_zooms_on_the_first_step(paper_comparison):
    """docs/results.png: u = 1 is the motor's 17 N (paper section 5.1: "about 17N"); the last column
    shows the square wave's first step, from rest to 1 rad, where its overshoot and settling time
    (here from the trace itself: peak beyond 1 rad; first sample after the last one outside +-2 %)
    and the error r - y can be seen."""
    from wire_core.report import ZOOM, figure
    fig = figure(list(paper_comparison.values()))
    assert "command u: u = 1 is 17 N" in [text.get_text() for text in fig.legends[0].get_texts()]
    laws = list(dict.fromkeys(law for law, _ in paper_comparison))
    grid = np.array(fig.axes).reshape(2 * len(laws), 3)
    assert [ax.get_title() for ax in grid[0]] == [f"{laws[0]}, square", f"{laws[0]}, sine",
                                                  f"{laws[0]}, square: zoom on the first step"]
    seen = set()
    for row, law in enumerate(laws):
        zoom, error = grid[2 * row, 2], grid[2 * row + 1, 2]
        trace = paper_comparison[law, "square"].trace
        plateau = trace.time < 1.0
        t, y = trace.time[plateau], trace.load_angle[plateau]
        overshoot = 100.0 * max(0.0, y.max() - 1.0)
        last_outside = np.nonzero(np.abs(y - 1.0) > 0.02)[0][-1]
        settled = t[last_outside + 1] if last_outside + 1 < len(t) else None
        texts = " ".join(text.get_text() for text in zoom.texts)
        assert zoom.get_xlim() == (0.0, ZOOM)
        band = zoom.patches[0]
        assert (band.get_y(), band.get_y() + band.get_height()) == pytest.approx((0.98, 1.02))
        if overshoot > 0.0:
            assert f"overshoot {overshoot:.3g} %" in texts and zoom.get_ylim()[1] > y.max()
        else:
            assert "no overshoot" in texts
        dashed = [line.get_xdata()[0] for line in zoom.lines if line.get_linestyle() == "--"]
        if settled is None:
            assert "not within 2 % by the end of the plateau" in texts and dashed == []
        else:
            assert f"settled within 2 % after {settled:.3g} s" in texts and dashed == [pytest.approx(settled)]
        shown = trace.time <= ZOOM
        drawn = next(line for line in error.lines if line.get_color() == "C3")
        assert np.array_equal(drawn.get_ydata(), 1e3 * (trace.reference[shown] - trace.load_angle[shown]))
        assert error.get_ylabel() == "r - y [mrad]"
        seen.add((overshoot > 0.0, settled is not None))
    assert {(True, True), (True, False), (False, False)} <= seen     # hinf, observer, smc
