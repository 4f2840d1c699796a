"""Identification that survives a real rig (issue 31), offline: each sensor's imperfections as
normal operation (offset, gain error, low-frequency noise, wild codes), white noise of 2 and 4
sensor steps rms, and the identification of a changed plant (motor mass +10 %, k_j +15 %, F_c 5 N,
backlash 0.25 mm) from such readings, each imperfection alone and all together.

The records come from the compiled offline loop (``experiment.offline_run``: the samples of the
step-by-step loop that mirrors the graph, the same draws, test_closed_loop; the graph's bridge
reads the same codes: test_node_ticks). References:
the true plant and the issue's tolerances (the 2-mass parameters 5 %, F_c and the backlash 10 %);
numpy's generators drawn independently of the DSP for the readings' statistics.
"""

from dataclasses import replace
import functools
import math

import numpy as np
import pytest

from wire_bringup.identify import sensor_paragraph
from wire_core.dsp import DRIFT_STREAMS, OUTLIER_STREAMS, SENSOR_NOISE_STREAMS, Dsp, DspConfig
from wire_core.excitation import Triangle
from wire_core.experiment import offline_run
from wire_core.identification import Recording, identify, resonance, wild_readings
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters
from wire_core.reference import Reference
from wire_core.validation import ConfigError

from conftest import REPO

TICK = 200e-6
DEFAULT = PlantParameters.identified()
CHANGED = DEFAULT.replace(motor_mass=1.1 * DEFAULT.motor_mass, wire_stiffness=1.15 * DEFAULT.wire_stiffness,
                          coulomb_friction=5.0, backlash=0.25e-3)
STEPS = (0.5e-3, 1.5e-3)                    # the sensors' steps: 0.5 mm, 1.5 mrad
SWEEP = Reference("triangle", 0.2, 10.0, 0.0)
SLOW = Reference("triangle", 0.25, 1.0, 0.0)
TOLERANCES = {"motor_mass": 0.05, "load_mass": 0.05, "wire_stiffness": 0.05, "coulomb_friction": 0.10,
              "backlash": 0.10, "resonance": 0.02}
DATA_SHEET = {"gain_error": 0.01, "offset": 20.0, "outlier_rate": 0.001}   # offset in steps


def sensors(seed: int = 0, **each) -> DspConfig:
    """The DSP with both sensors' ``each`` set: noise, offset and drift in sensor steps, the others as they are."""
    config = DspConfig(noise_seed=seed)
    channels = []
    for channel, step in zip((config.motor_sensor, config.load_sensor), STEPS):
        values = {name: value * step if name in ("noise", "offset", "drift") else value for name, value in each.items()}
        channels.append(replace(channel, **values))
    return config.replace(motor_sensor=channels[0], load_sensor=channels[1])


def record(plant, dsp, law_name, reference, seconds):
    law = load_law_file(REPO / "config/controllers" / f"{law_name}.yaml")
    trace = offline_run(law, reference, seconds, plant, dsp)
    return law, Recording.from_trace(trace, getattr(law, "excitation", None), dsp, readings=True)


def triangle_of(reference, seconds):
    return Triangle(reference.amplitude, 4.0 * reference.amplitude * reference.frequency, reference.offset,
                    max(1, math.ceil(seconds * reference.frequency)))


@functools.cache
def identified(dsp: DspConfig, plant: PlantParameters = CHANGED):
    """The documented experiment (docs/identification.md: the excitation on its +-10 rad sweep for
    10.5 s, the slow triangle for 8 s) on ``plant`` with ``dsp``'s sensors, identified."""
    law, excitation = record(plant, dsp, "identify", SWEEP, 10.5)
    _, slow = record(plant, dsp, "identify_triangle", SLOW, 8.0)
    return identify(excitation, law.signal, slow, triangle_of(SLOW, 8.0), sweep=triangle_of(SWEEP, 10.5),
                    base=DEFAULT)


def within(result, truth, scale: float = 1.0):
    """Every parameter of TOLERANCES within its tolerance (times ``scale``) of the truth."""
    for name, tolerance in TOLERANCES.items():
        value = resonance(result.plant) if name == "resonance" else getattr(result.plant, name)
        true = resonance(truth) if name == "resonance" else getattr(truth, name)
        assert value == pytest.approx(true, rel=tolerance * scale), (name, value, true)


# ------------------------------------------------------------------------------------------
# The imperfections, in normal operation

def readings(dsp: DspConfig, values: np.ndarray, sensor: int = 0) -> np.ndarray:
    """The codes a DSP reads of ``values`` on one sensor, back in SI."""
    reader = Dsp(dsp, TICK)
    channel = (dsp.motor_sensor, dsp.load_sensor)[sensor]
    return np.array([channel.value(reader.sensor_code(sensor, value)) for value in values])


def test_no_imperfection_reads_the_quantized_value_and_draws_nothing():
    values = np.linspace(-0.05, 0.05, 5000)
    dsp = sensors(seed=7)
    plain = readings(dsp, values)
    assert np.array_equal(plain, [dsp.motor_sensor.value(dsp.motor_sensor.counts(v)) for v in values])
    reader = Dsp(dsp, TICK)
    reader.sample(0.01, 0.2)
    assert list(reader.counts[6:8]) == [4096, 4096]       # no block drawn


def test_white_noise_alone_reads_as_before_from_its_own_stream():
    """noise only: value + noise * N(0, 1) from [noise_seed, 2], one draw a reading (the readings of
    the runs before the other imperfections existed, to the bit)."""
    values = np.full(5000, 0.0123)
    dsp = sensors(seed=3, noise=2.0)
    draws = np.random.default_rng([3, SENSOR_NOISE_STREAMS[0]]).standard_normal(5000)
    expected = [dsp.motor_sensor.value(dsp.motor_sensor.counts(v + 2.0 * STEPS[0] * n)) for v, n in zip(values, draws)]
    assert np.array_equal(readings(dsp, values), expected)


def test_offset_and_gain_error_move_and_scale_the_readings():
    values = np.linspace(-0.04, 0.04, 4001)
    read = readings(sensors(offset=20.0, gain_error=0.01), values)
    slope, intercept = np.polyfit(values, read, 1)
    assert slope == pytest.approx(1.01, abs=2e-4) and intercept == pytest.approx(20 * STEPS[0], abs=STEPS[0] / 4)


def test_low_frequency_noise_has_its_rms_and_correlation_time():
    """A first-order Gauss-Markov process from [noise_seed, 4]: rms ``drift``, autocorrelation
    exp(-1) one time constant apart; the same draws, filtered independently, give the same values."""
    dsp = sensors(seed=5, drift=8.0, drift_time_constant=0.05)
    read = readings(dsp, np.zeros(100_000))
    sigma, lag = 8.0 * STEPS[0], round(0.05 / TICK)
    assert np.std(read) == pytest.approx(sigma, rel=0.1)
    assert np.corrcoef(read[:-lag], read[lag:])[0, 1] == pytest.approx(math.exp(-1.0), abs=0.08)
    channel = dsp.motor_sensor
    assert np.array_equal(read, [channel.value(channel.counts(value)) for value in drift_of(5, 0, sigma, 0.05, 100_000)])


def drift_of(seed: int, sensor: int, sigma: float, time_constant: float, samples: int) -> np.ndarray:
    """A sensor's low-frequency noise, filtered here from the draws of its stream [seed, DRIFT_STREAMS]."""
    m = np.random.default_rng([seed, DRIFT_STREAMS[sensor]]).standard_normal(samples)
    a = math.exp(-TICK / time_constant)
    d = np.empty_like(m)
    d[0] = sigma * m[0]
    for k in range(1, len(m)):
        d[k] = a * d[k - 1] + sigma * math.sqrt(1 - a * a) * m[k]
    return d


def test_wild_codes_come_at_their_rate_anywhere_in_the_adcs_range():
    dsp = sensors(seed=11, outlier_rate=0.01)
    read = readings(dsp, np.full(50_000, 0.01))
    wild = read != dsp.motor_sensor.value(dsp.motor_sensor.counts(0.01))
    u = np.random.default_rng([11, OUTLIER_STREAMS[0]]).random(50_000)
    assert np.array_equal(wild, (u < 0.01) & (np.floor(u / 0.01 * 16384) != dsp.motor_sensor.counts(0.01)))
    assert abs(read[wild].mean()) < 0.01 and read[wild].min() < -0.08 and read[wild].max() > 0.08


@pytest.mark.parametrize("change, message", [
    ({"offset": 1.0}, "motor_sensor.offset: must be in [-0.1, 0.1] (got 1.0)"),
    ({"gain_error": -0.7}, "motor_sensor.gain_error: must be in [-0.5, 0.5] (got -0.7)"),
    ({"drift": -1e-3}, "motor_sensor.drift: must be >= 0 (got -0.001)"),
    ({"drift_time_constant": 0.0}, "motor_sensor.drift_time_constant: must be > 0 (got 0.0)"),
    ({"outlier_rate": 1.5}, "motor_sensor.outlier_rate: must be in [0, 1] (got 1.5)"),
])
def test_bad_imperfections_are_one_line(change, message):
    with pytest.raises(ConfigError) as error:
        replace(DspConfig().motor_sensor, **change)
    assert str(error.value) == message


def test_wild_readings_are_found_and_no_good_one_is():
    """The changed plant's sweep read twice, at 4 steps of noise, with and without 0.1 % wild codes
    (the same noise draws): every wild code more than 80 steps (20 of the noise's standard
    deviations) from its reading without is found, and no reading that is not wild is taken."""
    clean = sensors(noise=4.0, seed=2)
    law = load_law_file(REPO / "config/controllers/identify.yaml")
    trace = offline_run(law, SWEEP, 3.0, CHANGED, clean)
    noisy = Recording.from_trace(trace, law.excitation, sensors(noise=4.0, outlier_rate=0.001, seed=2), readings=True)
    truth = Recording.from_trace(trace, law.excitation, clean, readings=True)
    for values, true, step in ((noisy.motor_position, truth.motor_position, STEPS[0]),
                               (noisy.output_angle, truth.output_angle, STEPS[1])):
        found, wild = wild_readings(values, step), values != true
        assert np.all(found[np.abs(values - true) > 80 * step]) and not np.any(found[~wild])
        assert np.count_nonzero(np.abs(values - true) > 80 * step) > 5


# ------------------------------------------------------------------------------------------
# Identification through them

@pytest.mark.parametrize("noise, seed", [(2.0, 0), (4.0, 0), (4.0, 1)])
def test_white_noise_of_2_and_4_steps_identifies_the_changed_plant(noise, seed):
    """The issue's cases, within the tolerances. Before: at 2 steps a traceback ("SVD did not
    converge" in the eq. (2) fit); at 4 steps seed 0 stopped in a side valley along the mass split
    (L +20 %, k_j +21 %: the grid's other finalists now find the lower one) and seed 1 was refused
    as not converging (the final stage's first undamped steps threw it into that valley)."""
    within(identified(sensors(noise=noise, seed=seed)), CHANGED)


@pytest.mark.parametrize("imperfection", ["offset", "gain_error"])
def test_an_offset_or_a_gain_error_at_a_data_sheets_level(imperfection):
    """At 1 step of white noise: an offset of 20 steps (estimated with the plant: the report's
    offsets), a gain error of 1 % on both sensors (the masses, stiffness and dampings come out
    scaled by 1/(1 + g), the backlash by 1 + g, F_c and the resonance as they are: not
    identifiable against k_f, as the report says)."""
    result = identified(sensors(noise=1.0, **{imperfection: DATA_SHEET[imperfection]}))
    within(result, CHANGED)
    if imperfection == "offset":
        for replayed in result.output_error.records:
            assert replayed.offsets == pytest.approx([20 * STEPS[0], 20 * STEPS[1]], rel=0.05)
    else:
        scaled = {name: getattr(CHANGED, name) / 1.01 for name in ("motor_mass", "load_mass", "wire_stiffness")}
        for name, value in scaled.items():
            assert getattr(result.plant, name) == pytest.approx(value, rel=0.01), name
        assert result.plant.backlash == pytest.approx(1.01 * CHANGED.backlash, rel=0.01)


def test_wild_codes_at_a_data_sheets_rate_are_left_out_and_counted():
    """0.1 % of wild codes on both sensors at 1 step of white noise, the default plant: within the
    tolerances, as without them, and the count left out is near the rate's (a wild code within
    the noise of its reading's place stays: it does no harm)."""
    result = identified(sensors(noise=1.0, outlier_rate=DATA_SHEET["outlier_rate"]), DEFAULT)
    within(result, DEFAULT)
    for record, samples in (("excitation", 10.5 / TICK), ("triangle", 8.0 / TICK)):
        for count in result.outliers[record]:
            assert 0.6 * 0.001 * samples < count <= 1.1 * 0.001 * samples + 5, (record, result.outliers)


def test_every_imperfection_of_the_data_sheet_together():
    """Gain error 1 %, offset 20 steps, 0.1 % wild codes, 1 step of white noise, the default plant:
    F_c and the resonance within the tolerances, the masses and the stiffness at their 1/(1 + g)
    (the gain is not identifiable against k_f: docs/identification.md), the offsets estimated."""
    result = identified(sensors(noise=1.0, **DATA_SHEET), DEFAULT)
    gain = 1.0 + DATA_SHEET["gain_error"]
    for name in ("motor_mass", "load_mass", "wire_stiffness"):
        assert getattr(result.plant, name) == pytest.approx(getattr(DEFAULT, name) / gain, rel=0.01), name
    assert result.plant.backlash == pytest.approx(gain * DEFAULT.backlash, rel=0.02)
    for name in ("coulomb_friction", "resonance"):
        found = resonance(result.plant) if name == "resonance" else getattr(result.plant, name)
        true = resonance(DEFAULT) if name == "resonance" else getattr(DEFAULT, name)
        assert found == pytest.approx(true, rel=TOLERANCES[name]), name
    for replayed in result.output_error.records:     # the offsets read through the gain
        assert replayed.offsets == pytest.approx([20 * STEPS[0], 20 * STEPS[1]], rel=0.1)


def test_low_frequency_noise_of_a_step_is_fitted_as_drifting_zeros():
    """1 step rms of low-frequency noise (1 s correlation) on both sensors, the default plant.
    Before: refused as a misfit (843 times the noise: a constant zero cannot follow it). Now the
    sensors' zeros are fitted as piecewise-linear functions (knots 1 s apart): the plant within
    the tolerances, and the fitted zeros follow the sensors' drift (regenerated from the DSP's
    draws) as those functions can: the motor's within 0.05 step rms of the drift's own
    least-squares fit on them; the output's correlated with it (its zero also takes the slow part
    of the output's replay error, about half a step rms)."""
    result = identified(sensors(drift=1.0), DEFAULT)
    within(result, DEFAULT)
    for replayed in result.output_error.records:
        samples = len(replayed.zeros)
        time = np.arange(samples) * TICK
        knots = np.linspace(0.0, time[-1], round(time[-1]) + 1)      # evenly, about 1 s apart
        hats = np.array([np.interp(time, knots, unit) for unit in np.eye(len(knots))]).T
        fitted = [hats @ np.linalg.lstsq(hats, drift_of(0, sensor, step, 1.0, samples), rcond=None)[0]
                  for sensor, step in enumerate(STEPS)]
        assert np.std(replayed.zeros[:, 0] - fitted[0]) < 0.05 * STEPS[0]
        assert np.corrcoef(replayed.zeros[:, 1], fitted[1])[0, 1] > 0.75
    assert "the readings drift, and the zeros were fitted as piecewise-linear functions of time, knots 1 s apart" in \
        sensor_paragraph(result, result.output_error)
    plain = identified(sensors(noise=1.0, outlier_rate=DATA_SHEET["outlier_rate"]), DEFAULT)   # the wild codes' test's
    assert "the readings drift" not in sensor_paragraph(plain, plain.output_error)


def test_a_clipped_sensor_is_one_line_and_no_model():
    """The output sensor's ADC spans +-8 rad, the sweep +-10 rad: its readings sit on the last
    code where the output goes past 8 rad. One line naming the sensor, its range and what to do;
    the same record without the range (not read from an ADC) is not refused for it."""
    config = DspConfig()
    clipping = config.replace(load_sensor=replace(config.load_sensor, full_scale=8.0))
    law, excitation = record(DEFAULT, clipping, "identify", SWEEP, 10.5)
    _, slow = record(DEFAULT, clipping, "identify_triangle", SLOW, 8.0)
    low, high = clipping.load_sensor.limits
    assert (low, high) == (-8.0, 8.0 - 8.0 / 8192) and excitation.sensor_ranges[1] == (low, high)
    at_limit = np.count_nonzero(np.abs(excitation.output_angle) >= high)
    assert at_limit > 100
    with pytest.raises(ConfigError) as error:
        identify(excitation, law.signal, slow, triangle_of(SLOW, 8.0), sweep=triangle_of(SWEEP, 10.5), base=DEFAULT)
    message = str(error.value)
    assert message.startswith(f"identification: the output sensor reads the end of its range (-8 .. {high:g} rad) "
                              f"in {at_limit} samples of the excitation record (first at ") and "\n" not in message
    assert message.endswith("it clipped; lower the amplitude, or use a sensor with a larger range")
    from wire_core.identification import refuse_clipped
    refuse_clipped("excitation", replace(excitation, sensor_ranges=None))      # nothing to compare with
