"""Identification (issue 15): the excitation signals, the frequency response against
python-control, the eq. (2) fit, the two-mass fit, Coulomb friction and backlash.

The records come from the offline loop that mirrors the graph (``simulation.simulate``: plant,
DSP with its 14-bit ADC and 12-bit DAC, controller), with the excitation added at the command of
a stabilizing PD loop on the output angle (``excitation.ExcitedLaw``). References: the true plant
parameters, python-control's response of the true linear plant, closed-form spectra.
"""

import functools
import math

import control
import numpy as np
import pytest
import scipy.signal

from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.excitation import Chirp, ExcitedLaw, Multisine, Prbs, Triangle
from wire_core.identification import (Recording, excitation_response, fit_transfer_function, fit_two_mass,
                                      frequency_response, friction_and_backlash, identify, resonance,
                                      steady_mask)
from wire_core.laws import Measurement, build_law, load_law_file
from wire_core.reference import Reference
from wire_core.plant import PlantParameters, WirePlant
from wire_core.simulation import simulate
from wire_core.validation import ConfigError

from conftest import REPO

TICK = 200e-6
# the stabilizing loop: crossover about 36 rad/s, 13.5 dB gain margin on eq. (2)
STABILIZER = {"law": "pd", "sample_period": TICK,
              "coefficients": {"kp": 1.0, "kd": 0.01, "derivative_time_constant": 0.003}}
SWEEP = Triangle(amplitude=10.0, speed=8.0, cycles=2)      # +-50 mm at 40 mm/s: both masses slide
MULTISINE = Multisine(f0=2.0, f1=300.0, resolution=2.0, amplitude=0.25, periods=20)   # on the sweep, 10 s
SLOW = Triangle(amplitude=1.0, speed=1.0, cycles=2)        # 5 mm/s, for friction and backlash

DEFAULT = PlantParameters.identified()
OTHER = DEFAULT.replace(wire_stiffness=0.7 * DEFAULT.wire_stiffness, coulomb_friction=3.0, backlash=0.5e-3)
LINEAR = DEFAULT.replace(coulomb_friction=0.0, load_coulomb_friction=0.0, backlash=0.0)


def run(params, reference, ticks, excitation=None):
    law = build_law(STABILIZER)
    if excitation is not None:
        law = ExcitedLaw(law, excitation)
    trace = simulate(WirePlant(params, tick=TICK), Dsp(DspConfig(), TICK), Controller({"pd": law}, reference), ticks)
    return Recording.from_trace(trace, excitation)


@functools.cache
def records(params):
    """(excitation record: the multisine on the sweep; slow triangle record) of one plant."""
    excitation = MULTISINE.samples(TICK)
    return (run(params, SWEEP, len(excitation), excitation),
            run(params, SLOW, round(SLOW.duration / TICK)))


@functools.cache
def identified(params):
    excitation, slow = records(params)
    return identify(excitation, MULTISINE, slow, SLOW, sweep=SWEEP)


def linear_response(params, omega):
    """python-control: u -> y_p and u -> y_m of the linear plant of eq. (1)."""
    A, B, C, D = params.linear_state_space()
    system = control.ss(A, B, np.vstack([C, [[1.0, 0.0, 0.0, 0.0]]]), np.zeros((2, 1)))
    response = control.frequency_response(system, omega)
    return response.complex[0, 0], response.complex[1, 0]


# ------------------------------------------------------------------------------------------
# Excitation signals

def test_multisine_excites_exactly_its_lines_with_a_low_crest_factor():
    signal = Multisine(f0=3.0, f1=250.0, resolution=1.0, amplitude=0.6, periods=2)
    samples = signal.samples(TICK)
    period = round(signal.period / TICK)
    assert len(samples) == 2 * period and np.max(np.abs(samples)) == pytest.approx(0.6)
    assert np.array_equal(samples[:period], samples[period:])                    # periodic
    spectrum = np.abs(np.fft.rfft(samples[:period]))
    lines = np.arange(3, 251)
    assert np.allclose(spectrum[lines], spectrum[lines].mean(), rtol=1e-9)      # flat
    others = np.delete(spectrum, lines)
    assert np.max(others) < 1e-9 * spectrum[lines].mean()                        # nothing else
    crest = np.max(np.abs(samples)) / np.std(samples)
    assert crest < 2.0 < math.sqrt(2 * len(lines))     # Schroeder phases: about 1.7, not sqrt(2 K)
    assert signal.band(TICK) == (3.0, 250.0)


def test_chirp_sweeps_logarithmically_from_f0_to_f1():
    """The local frequency from successive zero crossings is f0 (f1/f0)^(t/duration)."""
    chirp = Chirp(f0=20.0, f1=200.0, duration=2.0, amplitude=0.5)
    samples = chirp.samples(TICK)
    t = np.arange(len(samples)) * TICK
    upward = np.nonzero((samples[:-1] < 0) & (samples[1:] >= 0))[0]
    crossings = t[upward] + TICK * -samples[upward] / (samples[upward + 1] - samples[upward])
    middle, local = 0.5 * (crossings[1:] + crossings[:-1]), 1.0 / np.diff(crossings)
    assert np.allclose(local, 20.0 * 10.0 ** (middle / 2.0), rtol=0.005)   # equal time per decade
    assert local[0] < 22.0 and local[-1] > 195.0      # the first and last cycles
    assert np.max(np.abs(samples)) == pytest.approx(0.5, rel=1e-3) and chirp.band(TICK) == (20.0, 200.0)


@pytest.mark.parametrize("order", [5, 9, 12, 16])
def test_prbs_is_maximum_length(order):
    bits = Prbs(order=order).bits()
    length = 2 ** order - 1
    assert len(bits) == length and np.count_nonzero(bits > 0) == 2 ** (order - 1)
    circular = np.fft.ifft(np.abs(np.fft.fft(bits)) ** 2).real
    assert circular[0] == pytest.approx(length) and np.allclose(circular[1:], -1.0)


def test_prbs_power_is_within_3_db_over_its_band():
    prbs = Prbs(order=10, clock_divider=4, amplitude=0.3, periods=1)
    samples = prbs.samples(TICK)
    low, high = prbs.band(TICK)
    power = np.abs(np.fft.rfft(samples)) ** 2
    frequency = np.fft.rfftfreq(len(samples), TICK)
    inside = (frequency >= low - 1e-9) & (frequency <= high)
    assert 10 * np.log10(power[inside].max() / power[inside].min()) < 3.1
    assert power[np.argmin(np.abs(frequency - 1.2 * high))] < 0.5 * power[inside].max()
    assert set(np.unique(samples)) == {-0.3, 0.3} and len(samples) == 4 * 1023


def test_triangle_starts_at_its_offset_and_turns_at_constant_speed():
    triangle = Triangle(amplitude=2.0, speed=4.0, offset=0.5, cycles=1)
    samples = triangle.samples(TICK)
    assert triangle.period == 2.0 and len(samples) == 10000 and samples[0] == 0.5
    assert np.allclose(np.abs(np.diff(samples)), 4.0 * TICK)
    assert triangle(0.5) == pytest.approx(2.5) and triangle(1.5) == pytest.approx(-1.5)


@pytest.mark.parametrize("make, message", [
    (lambda: Chirp(f0=0.0), "excitation.f0: must be > 0 (got 0.0)"),
    (lambda: Chirp(f0=10.0, f1=5.0), "excitation.f1: must be above f0 = 10 Hz (got 5.0)"),
    (lambda: Chirp(amplitude=1.5), "excitation.amplitude: must be in [0, 1] (got 1.5)"),
    (lambda: Multisine(resolution=2.0, f0=1.0), "excitation.f0: must be at least the resolution 2 Hz"),
    (lambda: Multisine(periods=0), "excitation.periods: must be a whole number >= 1 (got 0)"),
    (lambda: Multisine(amplitude=float("nan")), "excitation.amplitude: must be finite (got nan)"),
    (lambda: Prbs(order=4), "excitation.order: must be a whole number in 5..16 (got 4)"),
    (lambda: Prbs(clock_divider=1.5), "excitation.clock_divider: must be a whole number >= 1 (got 1.5)"),
    (lambda: Triangle(speed=-1.0), "excitation.speed: must be > 0 (got -1.0)"),
    (lambda: Chirp(f1=3000.0).samples(TICK), "excitation.f1: must be below the Nyquist frequency 2500 Hz"),
    (lambda: Multisine(resolution=0.3).samples(TICK), "excitation.resolution: 3.33333 s must be a whole number"),
])
def test_bad_excitation_values_are_one_line_errors(make, message):
    with pytest.raises(ConfigError) as error:
        make()
    assert str(error.value).startswith(message) and "\n" not in str(error.value)


def test_excited_law_adds_the_excitation_at_the_actuator_input():
    """Same measurements: the excited law's command is the plain law's plus r, sample by sample,
    and its state follows the plain law's (track removes r again); nothing after r ends."""
    excitation = np.array([0.3, -0.2, 0.1])
    plain, excited = build_law(STABILIZER), ExcitedLaw(build_law(STABILIZER), excitation)
    rng = np.random.default_rng(1)
    for k in range(5):
        measurement = Measurement(float(rng.normal(0, 1e-3)), float(rng.normal(0, 0.05)))
        expected = plain.update(measurement, 0.2) + (excitation[k] if k < 3 else 0.0)
        assert excited.update(measurement, 0.2) == pytest.approx(expected, abs=1e-15)
        plain.track(0.5)
        excited.track(0.5 + (excitation[k] if k < 3 else 0.0))
        assert np.allclose(excited.law.x, plain.x)


def test_the_triangle_reference_is_the_excitation_triangle():
    """Reference shape triangle at frequency speed / (4 amplitude) is ``Triangle``'s wave, sample
    by sample (the compiled reference_value against the numpy one)."""
    triangle = Triangle(amplitude=10.0, speed=8.0, offset=-0.5, cycles=2)
    reference = Reference("triangle", 8.0 / 40.0, 10.0, -0.5)
    times = np.arange(0, round(triangle.duration / TICK)) * TICK
    assert np.allclose([reference(t) for t in times], triangle(times), rtol=0, atol=1e-12)
    assert reference.plateaus(4.0) == []
    with pytest.raises(ConfigError, match=r"reference.amplitude: must be in \[0, 2.288\] rad"):
        Reference("triangle", 0.2, 2.5, 10.0)


def test_the_shipped_identify_law_is_its_stabilizer_plus_the_excitation():
    """config/controllers/identify.yaml: the PD of identify_triangle.yaml plus the multisine
    delayed by ``start``; the excitation's peak and the stabilizer's output on the sweep stay
    inside the 17 N limit (the offline loop, as the graph runs it)."""
    law = load_law_file(REPO / "config/controllers/identify.yaml")
    plain = load_law_file(REPO / "config/controllers/identify_triangle.yaml")
    assert law.signal == MULTISINE and law.start == 0.5
    start = round(0.5 / TICK)
    expected = np.concatenate([np.zeros(start), MULTISINE.samples(TICK)])
    assert np.array_equal(law.excitation, expected)
    rng = np.random.default_rng(3)
    for k in range(start + 50):
        measurement = Measurement(float(rng.normal(0, 1e-3)), float(rng.normal(0, 0.05)))
        assert law.update(measurement, 0.1) == pytest.approx(plain.update(measurement, 0.1) + expected[k], abs=1e-14)
    reference = Reference("triangle", SWEEP.speed / (4 * SWEEP.amplitude), SWEEP.amplitude, 0.0)
    trace = simulate(WirePlant(DEFAULT, tick=TICK), Dsp(DspConfig(), TICK),
                     Controller({"identify": load_law_file(REPO / "config/controllers/identify.yaml")}, reference),
                     len(expected))
    assert np.max(np.abs(trace.command)) < 0.95


@pytest.mark.parametrize("change, message", [
    ({"excitation": {"shape": "noise"}}, "coefficients.excitation.shape: must be one of chirp, multisine, prbs"),
    ({"excitation": {"shape": "chirp", "f2": 3.0}}, "coefficients.excitation.f2: unknown field of a chirp"),
    ({"excitation": {"shape": "chirp", "f1": 3000.0}}, "coefficients.excitation.f1: must be below the Nyquist"),
    ({"start": -1.0}, "coefficients.start: must be >= 0"),
    ({"stabilizer": {"law": "pd", "coefficients": {"kp": -1.0, "kd": 0.0, "derivative_time_constant": 0.003}}},
     "coefficients.stabilizer: coefficients.kp: must be >= 0"),
    ({"stabilizer": "pd"}, "coefficients.stabilizer: must be a mapping"),
    ({"gain": 1.0}, "coefficients.gain: unknown coefficient for law identify"),
])
def test_bad_identify_files_are_one_line_errors(tmp_path, change, message):
    document = {"law": "identify", "sample_period": TICK,
                "coefficients": {"stabilizer": {k: v for k, v in STABILIZER.items() if k != "sample_period"},
                                 "excitation": {"shape": "multisine"}, **change}}
    with pytest.raises(ConfigError) as error:
        build_law(document, "identify.yaml")
    assert str(error.value).startswith(f"identify.yaml: {message}") and "\n" not in str(error.value)


# ------------------------------------------------------------------------------------------
# The frequency response

def test_the_excitation_as_instrument_removes_the_closed_loop_bias_of_h1():
    """A discrete loop y = G u + v, u = r - K y, G = 0.5 / (z - 0.9), white r and white output
    noise v: S_ry/S_ru is G; S_uy/S_uu is (G Phi_r - K Phi_v) / (Phi_r + K^2 Phi_v), the bias
    the docstring states."""
    rng = np.random.default_rng(7)
    count, gain, noise = 2 ** 20, 0.8, 0.5
    r, v = rng.normal(size=count), noise * rng.normal(size=count)
    # y (1 + K G) = G r + v, times (1 - 0.9/z): y (1 - 0.5/z) = 0.5 r / z + (1 - 0.9/z) v
    y = scipy.signal.lfilter([0.0, 0.5], [1.0, -0.5], r) + scipy.signal.lfilter([1.0, -0.9], [1.0, -0.5], v)
    u = r - gain * y
    time = np.arange(count) * TICK
    band, segment = (5.0, 2000.0), 1024 * TICK
    instrumented = frequency_response(Recording(time, u, y, y, r, 0.0, 1.0), band, segment)
    h1 = frequency_response(Recording(time, u, y, y, None, 0.0, 1.0), band, segment)
    omega = instrumented.omega
    z = np.exp(1j * omega * TICK)
    hold = (1 - 1 / z) / (1j * omega * TICK)          # the estimates come with the ZOH divided out
    plant = 0.5 / (z - 0.9)
    assert np.median(np.abs(instrumented.output * hold / plant - 1)) < 0.02
    ratio = noise ** 2
    biased = (plant - gain * ratio) / (1 + gain ** 2 * ratio)
    assert np.median(np.abs(h1.output * hold / biased - 1)) < 0.02
    assert np.median(np.abs(h1.output * hold / plant - 1)) > 0.2
    assert "instrument" in instrumented.estimator and "H1" in h1.estimator


def test_response_of_the_linear_plant_matches_python_control():
    """No friction, backlash or load friction: the measured u -> y_p and u -> y_m equal
    python-control's response of eq. (1) where the coherence is high, and the eq. (2) fit returns
    the plant (its coefficients are eq. (2)'s printed ones)."""
    excitation, _ = records(LINEAR)
    response = excitation_response(excitation, MULTISINE, keep=steady_mask(excitation, SWEEP))
    output, motor = linear_response(LINEAR, response.omega)
    for measured, true, coherence in ((response.output, output, response.output_coherence),
                                      (response.motor, motor, response.motor_coherence)):
        good = coherence > 0.99
        assert np.count_nonzero(good) > 0.9 * len(good)
        assert np.max(np.abs(measured[good] / true[good] - 1)) < 1e-3
    fit = fit_transfer_function(response)
    for name, printed in zip(("b1", "b0", "a2", "a1", "a0"), (5608.0, 7852444.0, 364.0, 320733.0, 43960000.0)):
        assert fit.coefficients[name] == pytest.approx(printed, rel=5e-3), name
    for name in ("motor_mass", "load_mass", "motor_damping", "wire_stiffness", "wire_damping"):
        assert getattr(fit.parameters, name) == pytest.approx(getattr(LINEAR, name), rel=5e-3), name
    assert resonance(fit.parameters) == pytest.approx(resonance(LINEAR), rel=1e-3)


# ------------------------------------------------------------------------------------------
# The nonlinear plant: the paper's and another

@pytest.mark.parametrize("params", [DEFAULT, OTHER], ids=["paper", "other"])
def test_identification_returns_the_plant(params):
    result = identified(params)
    plant, errors = result.plant, result.two_mass.standard_errors
    assert resonance(plant) == pytest.approx(resonance(params), rel=0.01)
    for name in ("motor_mass", "load_mass", "wire_stiffness"):
        assert getattr(plant, name) == pytest.approx(getattr(params, name), rel=0.05), name
    for name in ("motor_damping", "wire_damping"):
        assert getattr(plant, name) == pytest.approx(getattr(params, name), rel=0.15), name
    assert result.friction.coulomb_friction == pytest.approx(params.coulomb_friction, rel=0.10)
    assert result.friction.backlash == pytest.approx(params.backlash, rel=0.10)
    assert plant.coulomb_friction == result.friction.coulomb_friction
    assert plant.backlash == result.friction.backlash
    # the two-mass fit's own friction and backlash agree with the triangle's
    assert result.two_mass.parameters.coulomb_friction == pytest.approx(params.coulomb_friction, rel=0.10)
    assert result.two_mass.parameters.backlash == pytest.approx(params.backlash, rel=0.10)
    assert result.two_mass.parameters.load_coulomb_friction == pytest.approx(params.load_coulomb_friction, rel=0.10)
    assert all(math.isfinite(errors[name]) and errors[name] > 0 for name in errors)


def test_identification_tells_the_plants_apart():
    paper, other = identified(DEFAULT).plant, identified(OTHER).plant
    assert other.wire_stiffness < 0.8 * paper.wire_stiffness
    assert other.coulomb_friction < 0.6 * paper.coulomb_friction
    assert other.backlash > 1.5 * paper.backlash


@pytest.mark.parametrize("params", [DEFAULT, OTHER], ids=["paper", "other"])
def test_identified_model_has_the_true_linear_response(params):
    """python-control's response of the identified plant's eq. (1) against the true plant's."""
    omega = 2 * math.pi * np.geomspace(1.0, 300.0, 200)
    model, true = linear_response(identified(params).plant, omega), linear_response(params, omega)
    for fitted, reference in zip(model, true):
        assert np.max(np.abs(np.abs(fitted / reference) - 1)) < 0.01
        assert np.max(np.abs(np.angle(fitted / reference, deg=True))) < 1.0


@pytest.mark.parametrize("params", [DEFAULT, OTHER], ids=["paper", "other"])
def test_linear_fit_on_the_sweep_finds_the_motor_side(params):
    """On the sweep the frictions are constant forces: the best linear approximation has the
    motor's mass and damping; the wire's parameters it cannot have (backlash, see the module)."""
    fit = identified(params).linear_fit
    assert fit.parameters is not None
    assert fit.parameters.motor_mass == pytest.approx(params.motor_mass, rel=0.05)
    assert fit.parameters.motor_damping == pytest.approx(params.motor_damping, rel=0.05)


# ------------------------------------------------------------------------------------------
# Records that cannot be identified: one line naming what is missing

def message(call) -> str:
    with pytest.raises(ConfigError) as error:
        call()
    text = str(error.value)
    assert text.startswith("identification: ") and "\n" not in text
    return text


def test_a_record_too_short_for_the_lowest_frequency_is_refused():
    excitation, _ = records(DEFAULT)
    short = Recording(excitation.time[:4000], excitation.command[:4000], excitation.motor_position[:4000],
                      excitation.output_angle[:4000], excitation.excitation[:4000])
    text = message(lambda: excitation_response(short, Multisine(f0=0.5, resolution=0.5)))
    assert "record too short: 0.8 s holds 0 usable segment(s) of 2 s" in text


def test_a_record_without_excitation_is_refused():
    excitation, _ = records(DEFAULT)
    silent = Recording(excitation.time, excitation.command, excitation.motor_position, excitation.output_angle,
                       np.zeros_like(excitation.time))
    text = message(lambda: fit_transfer_function(excitation_response(silent, MULTISINE)))
    assert "too little coherent response to fit eq. (2): 0 output and 0 motor points" in text


def test_quantized_positions_cannot_give_the_two_mass_model():
    """The DSP's readings (0.5 mm motor steps) instead of the plant's positions."""
    excitation, _ = records(DEFAULT)
    dsp = DspConfig()
    quantized = [np.array([channel.value(channel.counts(x)) for x in values]) for channel, values in
                 ((dsp.motor_sensor, excitation.motor_position), (dsp.load_sensor, excitation.output_angle))]
    record = Recording(excitation.time, excitation.command, *quantized, excitation.excitation)
    assert "not quantized sensor readings" in message(lambda: fit_two_mass(record))


def test_a_triangle_record_without_two_sweeps_is_refused():
    _, slow = records(DEFAULT)
    cut = round(4.0 / TICK)
    short = Recording(slow.time[:cut], slow.command[:cut], slow.motor_position[:cut], slow.output_angle[:cut])
    assert "holds 1 sweep(s) between turns of the motor; need at least 2" in message(
        lambda: friction_and_backlash(short, SLOW, 95.0, 6000.0, 0.1))


def test_identify_names_the_record_too_short_for_its_sweep_or_triangle():
    excitation, slow = records(DEFAULT)
    cut = round(2.0 / TICK)
    short = Recording(excitation.time[:cut], excitation.command[:cut], excitation.motor_position[:cut],
                      excitation.output_angle[:cut], excitation.excitation[:cut])
    assert message(lambda: identify(short, MULTISINE, slow, SLOW, sweep=SWEEP)).startswith(
        "identification: the excitation record's sweep: the record holds 0 sweep(s) between turns of the motor")
    short = Recording(slow.time[:cut], slow.command[:cut], slow.motor_position[:cut], slow.output_angle[:cut])
    assert message(lambda: identify(excitation, MULTISINE, short, SLOW, sweep=SWEEP)).startswith(
        "identification: the triangle record: the record holds 0 sweep(s)")


def test_identify_refuses_a_saturated_loop_and_a_record_without_its_excitation():
    excitation, slow = records(DEFAULT)
    saturated = Recording(excitation.time, np.clip(5.0 * excitation.command, -1.0, 1.0), excitation.motor_position,
                          excitation.output_angle, excitation.excitation)
    share = np.mean(np.abs(saturated.command) >= 1.0 - 1.0 / 2048)
    assert f"the command is at the actuator's limit in {share:.0%} of the excitation record" in message(
        lambda: identify(saturated, MULTISINE, slow, SLOW, sweep=SWEEP))
    bare = Recording(excitation.time, excitation.command, excitation.motor_position, excitation.output_angle)
    assert "has no excitation r" in message(lambda: identify(bare, MULTISINE, slow, SLOW, sweep=SWEEP))


@pytest.mark.parametrize("change, text", [
    (dict(command=np.zeros(10)), "command: must be one value per sample like time (20) (got shape (10,))"),
    (dict(time=np.arange(20) * TICK + np.r_[np.zeros(10), np.full(10, 0.5 * TICK)]),
     "time: samples must be evenly spaced and increasing"),
    (dict(output_angle=np.r_[np.nan, np.zeros(19)]), "output_angle: must be finite (got 1 bad values)"),
    (dict(command_delay=TICK), "command_delay: must be shorter than the sample period 0.0002 s"),
])
def test_malformed_records_are_one_line_errors(change, text):
    base = dict(time=np.arange(20) * TICK, command=np.zeros(20), motor_position=np.zeros(20),
                output_angle=np.zeros(20))
    assert text in message(lambda: Recording(**{**base, **change}))


@pytest.mark.parametrize("frequency", [0.05, 0.07, 0.11, 0.2, 0.26, 0.33, 0.49])
def test_a_triangle_is_read_off_its_samples_at_any_frequency(frequency):
    """identify's reading of a bag without a run description: the reference that generated the
    samples, whether or not its turns fall on the 200 us grid."""
    from wire_bringup.experiment import recorded_triangle
    for amplitude, offset in ((1.0, 0.0), (10.0, 0.0), (0.5, 0.5)):
        truth = Reference("triangle", frequency, amplitude, offset)
        stamps = np.arange(round(2.2 / frequency / TICK)) * round(TICK * 1e9)
        found = recorded_triangle(stamps, np.array([truth(t * 1e-9) for t in stamps]))
        assert found.frequency == pytest.approx(frequency, rel=1e-6)
        assert (found.amplitude, found.offset) == pytest.approx((amplitude, offset), abs=1e-6 * amplitude)


@pytest.mark.parametrize("shape, seconds", [("square", 4.0), ("sine", 4.0), ("step", 4.0), ("triangle", 1.0)])
def test_what_is_no_triangle_is_not_read_as_one(shape, seconds):
    """A square or a step jumps, a sine has no one speed, 1 s of a 0.25 Hz triangle turns once."""
    from wire_bringup.experiment import recorded_triangle
    truth = Reference(shape, 0.25, 1.0, 0.0)
    stamps = np.arange(round(seconds / TICK)) * round(TICK * 1e9)
    assert recorded_triangle(stamps, np.array([truth(t * 1e-9) for t in stamps])) is None
