"""Identification from the DSP's readings (issue 21), offline: sensor noise as normal operation,
the readings of a record, and the output-error fit of the 2-mass model to quantized, noisy
readings.

The records come from the offline loop that mirrors the graph (``simulation.simulate``: plant, DSP
with its 14-bit ADC, the sensors' noise and the 12-bit DAC, the shipped identify law on its
+-10 rad sweep). References: the true parameters the runs were given, the issue's tolerances
(M, L, k_j 5 %; k_a, d_j 15 %; F_c, b 10 %; the resonance 2 %; each true value within 4
standard errors), the DSP's own readings, the compiled loop.
"""

from dataclasses import replace
import functools
import math

import numpy as np
import pytest

from wire_core import closed_loop
from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.experiment import offline_run
from wire_core.faults import PlantFaults
from wire_core.identification import (TWO_MASS, Recording, fit_output_error, fit_two_mass, identify, noise_floor,
                                      resonance)
from wire_core.laws import build_law, load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate
from wire_core.validation import ConfigError

from conftest import REPO

TICK = 200e-6
SWEEP = Reference("triangle", 0.2, 10.0, 0.0)          # the experiment's +-10 rad sweep at 8 rad/s
DEFAULT = PlantParameters.identified()
PLANTS = {"default": DEFAULT,
          "other": DEFAULT.replace(wire_stiffness=0.7 * DEFAULT.wire_stiffness, coulomb_friction=3.0, backlash=0.5e-3),
          "heavy": DEFAULT.replace(load_mass=1.2 * DEFAULT.load_mass, wire_damping=2.0 * DEFAULT.wire_damping)}
NOISE = (0.25e-3, 0.75e-3)                             # half a sensor step rms: 0.25 mm, 0.75 mrad


def noisy(motor: float = NOISE[0], load: float = NOISE[1], seed: int = 0) -> DspConfig:
    config = DspConfig()
    return config.replace(motor_sensor=replace(config.motor_sensor, noise=motor),
                          load_sensor=replace(config.load_sensor, noise=load), noise_seed=seed)


def identify_law(**excitation):
    """The shipped identify law, its excitation's fields changed."""
    document = load_law_file(REPO / "config/controllers/identify.yaml").coefficients
    return build_law({"law": "identify", "sample_period": TICK,
                      "coefficients": {**document, "excitation": {**document["excitation"], **excitation}}})


@functools.cache
def recorded(name: str, seconds: float = 10.5, dsp: DspConfig = None, periods: int = 20, f1: float = 300.0,
             faults: PlantFaults = None):
    """(law, readings record) of the experiment on plant ``name``, offline."""
    law, dsp = identify_law(periods=periods, f1=f1), dsp or noisy()
    trace = (offline_run(law, SWEEP, seconds, PLANTS[name], dsp) if faults is None else    # compiled: test_closed_loop
             simulate(WirePlant(PLANTS[name], tick=TICK, faults=faults), Dsp(dsp, TICK),
                      Controller({"identify": law}, SWEEP), round(seconds / TICK)))
    return law, Recording.from_trace(trace, law.excitation, dsp, readings=True)


def check_within_tolerances(found: PlantParameters, errors: dict, truth: PlantParameters):
    tolerances = {"motor_mass": 0.05, "load_mass": 0.05, "wire_stiffness": 0.05, "motor_damping": 0.15,
                  "wire_damping": 0.15, "coulomb_friction": 0.10, "backlash": 0.10, "resonance": 0.02}
    for name in (*TWO_MASS, "resonance"):
        value = resonance(found) if name == "resonance" else getattr(found, name)
        true = resonance(truth) if name == "resonance" else getattr(truth, name)
        if name in tolerances:
            assert value == pytest.approx(true, rel=tolerances[name]), name
        assert abs(value - true) <= 4.0 * errors[name], (name, value, true, errors[name])


# ------------------------------------------------------------------------------------------
# Sensor noise as normal operation

def run_pd(dsp: DspConfig, ticks: int = 2500):
    law = load_law_file(REPO / "config/controllers/pd.yaml")
    return simulate(WirePlant(DEFAULT, tick=TICK), Dsp(dsp, TICK), Controller({"pd": law}, Reference()), ticks)


def test_no_sensor_noise_changes_nothing_to_the_bit():
    """noise 0 (the default), whatever the seed: the trace of today's loop, equal to the compiled
    loop's (which has no noise at all)."""
    plain, seeded = run_pd(DspConfig()), run_pd(noisy(0.0, 0.0, seed=12345))
    law = load_law_file(REPO / "config/controllers/pd.yaml")
    compiled = closed_loop.run(closed_loop.LoopSetup.of(law, Reference()), DEFAULT, 2500)
    for column in ("motor_position", "load_angle", "command"):
        assert np.array_equal(getattr(plain, column), getattr(seeded, column)), column
        assert np.array_equal(getattr(plain, column), getattr(compiled, column)), column


class RecordingDsp(Dsp):
    """A Dsp that keeps what it read (test only)."""

    def __init__(self, *args):
        super().__init__(*args)
        self.read = []

    def sample(self, motor_position, load_angle):
        reading = super().sample(motor_position, load_angle)
        self.read.append((reading.motor_position, reading.load_angle))
        return reading


def test_sensor_noise_is_seeded_per_channel_and_reaches_the_readings():
    """The readings' error is the quantization and the noise, sqrt(sigma^2 + step^2/12) rms per
    channel; the same seed reads the same, another seed otherwise; Recording.from_trace with
    readings gives what the DSP read, sample by sample."""
    dsp = noisy()
    bridge = RecordingDsp(dsp, TICK)
    law = identify_law()
    trace = simulate(WirePlant(DEFAULT, tick=TICK), bridge, Controller({"identify": law}, SWEEP), 10000)
    read = np.array(bridge.read)
    record = Recording.from_trace(trace, law.excitation, dsp, readings=True)
    assert np.array_equal(read[:, 0], record.motor_position) and np.array_equal(read[:, 1], record.output_angle)
    assert record.sensor_steps == (0.5e-3, 1.5e-3) and record.readings
    error = read - np.column_stack([trace.motor_position, trace.load_angle])
    for column, (sigma, step) in enumerate(zip(NOISE, record.sensor_steps)):
        assert np.std(error[:, column]) == pytest.approx(math.hypot(sigma, step / math.sqrt(12)), rel=0.03)
        assert noise_floor(read[:, column], step) == pytest.approx(np.std(error[:, column]), rel=0.05)
    assert abs(np.corrcoef(error.T)[0, 1]) < 0.05           # independent streams
    again = simulate(WirePlant(DEFAULT, tick=TICK), Dsp(dsp, TICK), Controller({"identify": identify_law()}, SWEEP),
                     10000)
    other = simulate(WirePlant(DEFAULT, tick=TICK), Dsp(dsp.replace(noise_seed=1), TICK),
                     Controller({"identify": identify_law()}, SWEEP), 10000)
    assert np.array_equal(again.command, trace.command) and not np.array_equal(other.command, trace.command)


def test_offline_run_runs_sensor_noise_compiled_with_the_step_by_step_loops_samples():
    law = load_law_file(REPO / "config/controllers/pd.yaml")
    assert np.array_equal(offline_run(law, Reference(), 0.5, DEFAULT, noisy()).command, run_pd(noisy()).command)


@pytest.mark.parametrize("change, message", [
    (dict(motor=-1e-3), "motor_sensor.noise: must be >= 0 (got -0.001)"),
    (dict(load=float("nan")), "load_sensor.noise: must be finite (got nan)"),
    (dict(seed=-1), "noise_seed: must be in 0..4294967295 (got -1)"),
    (dict(seed=1.5), "noise_seed: must be a whole number (got 1.5)"),
])
def test_bad_sensor_noise_values_are_one_line_errors(change, message):
    with pytest.raises(ConfigError) as error:
        noisy(**change)
    assert str(error.value) == message


# ------------------------------------------------------------------------------------------
# The output-error fit

@pytest.mark.parametrize("name", PLANTS)
def test_the_output_error_fit_finds_each_plant_from_noisy_readings(name):
    """10.5 s of the experiment, quantized readings with half a step of noise: within the issue's
    tolerances and each true value within 4 standard errors, from a start the record gives (the
    fit knows only k_f: ``base`` is eq. (2)'s plant whatever the plant)."""
    law, record = recorded(name)
    result = identify(record, law.signal, None, None)
    assert result.estimator == "output error" and result.two_mass is None
    fit = result.output_error
    check_within_tolerances(fit.parameters, fit.standard_errors, PLANTS[name])
    for replayed in fit.records:       # the residuals are the readings' own noise: the model explains the rest
        assert np.allclose(replayed.residual_rms, replayed.noise_floor, rtol=0.05)
        assert np.allclose(replayed.offsets, 0.0, atol=0.1 * np.array(record.sensor_steps))


def test_more_data_comes_closer_to_the_truth():
    """Consistency: 5.5, 10.5 and 20.5 s of one experiment (the first seconds of the longest
    record): every standard error falls with each doubling, by a quarter or more from 5.5 to
    20.5 s (1/sqrt(T) is 0.52; what the replay's drift tells falls faster, L's as T^-1.2 here),
    and each estimate stays within 4 of them and within the tolerances."""
    law, record = recorded("default", 20.5, periods=40)
    errors = {}
    for seconds in (5.5, 10.5, 20.5):
        samples = round(seconds / TICK)
        part = Recording(record.time[:samples], record.command[:samples], record.motor_position[:samples],
                         record.output_angle[:samples], record.excitation[:samples], record.command_delay,
                         record.k_t, record.sensor_steps)
        fit = fit_output_error([part], law.signal.band(TICK))
        check_within_tolerances(fit.parameters, fit.standard_errors, DEFAULT)
        errors[seconds] = fit.standard_errors
    for name in (*TWO_MASS, "resonance"):
        assert errors[20.5][name] / errors[5.5][name] < 0.75, name      # sqrt(5.5 / 20.5) = 0.52
        assert errors[20.5][name] < errors[10.5][name] < errors[5.5][name], name


def test_without_noise_the_block_sandwich_still_holds_where_the_naive_errors_do_not():
    """Readings without sensor noise: the quantization error of a slowly moving signal is no white
    noise, (J^T J)^-1 s^2 is then several times too small; the block sandwich is not."""
    law, record = recorded("default", dsp=DspConfig())
    fit = fit_output_error([record], law.signal.band(TICK))
    check_within_tolerances(fit.parameters, fit.standard_errors, DEFAULT)
    naive = max(abs(getattr(fit.parameters, n) - getattr(DEFAULT, n)) / fit.naive_errors[n] for n in TWO_MASS)
    assert naive > 4.0


def test_the_triangle_record_folds_into_the_fit():
    """identify with a triangle record fits both records together: closer, smaller errors."""
    law, record = recorded("other")
    triangle_law = load_law_file(REPO / "config/controllers/identify_triangle.yaml")
    trace = offline_run(triangle_law, Reference("triangle", 0.25, 1.0, 0.0), 8.0, PLANTS["other"], noisy())
    triangle = Recording.from_trace(trace, None, noisy(), readings=True)
    alone, both = identify(record, law.signal, None, None), identify(record, law.signal, triangle, None)
    assert len(both.output_error.records) == 2
    check_within_tolerances(both.plant, both.standard_errors, PLANTS["other"])
    for name in ("load_mass", "wire_stiffness", "coulomb_friction", "backlash"):
        assert both.standard_errors[name] < alone.standard_errors[name], name


# ------------------------------------------------------------------------------------------
# Records the fit cannot identify: one line naming what is wrong

def refusal(call) -> str:
    with pytest.raises(ConfigError) as error:
        call()
    text = str(error.value)
    assert text.startswith("identification: ") and "\n" not in text
    return text


def test_a_record_that_does_not_excite_the_resonance_is_refused():
    """A multisine up to 20 Hz: the fit finds the resonance from transients, the record does not
    excite it."""
    law, record = recorded("default", f1=20.0)
    assert refusal(lambda: identify(record, law.signal, None, None)).startswith(
        "identification: the record does not excite the resonance: its excitation reaches 20 Hz (126 rad/s), less "
        "than 1.5 times the resonance the fit finds from transients alone")


def test_a_plant_that_changed_during_the_run_is_refused():
    """A friction spike from 5 s on: no one plant explains the readings."""
    law, record = recorded("default", faults=PlantFaults(friction_spike=1.0, start=5.0))
    text = refusal(lambda: identify(record, law.signal, None, None))
    assert "the identified model does not explain the readings: the output's residual is" in text


def test_a_fit_that_does_not_converge_is_refused():
    law, record = recorded("default")
    assert "the output-error fit did not converge in 1 iterations" in refusal(
        lambda: fit_output_error([record], law.signal.band(TICK), max_iterations=1))


def test_the_two_mass_fit_refuses_readings_and_names_the_output_error_fit():
    _, record = recorded("default")
    assert "this record holds the DSP's readings: fit them by output error" in refusal(lambda: fit_two_mass(record))
