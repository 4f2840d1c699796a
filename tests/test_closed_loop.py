"""The compiled closed loop against the step-by-step loop the ROS graph mirrors, sample for sample."""

from dataclasses import fields, replace

import numpy as np
import pytest

from wire_core import closed_loop
from wire_core.closed_loop import LoopSetup
from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate

from conftest import REPO

TICK = 200e-6
LAWS = ("pd", "observer", "smc", "hinf", "hinf_paper")


def stepwise(law_name, reference, params, ticks, dsp=None):
    law = load_law_file(REPO / f"config/controllers/{law_name}.yaml")
    dsp = (dsp or DspConfig()).replace(sample_period=law.sample_period)
    return simulate(WirePlant(params, tick=TICK), Dsp(dsp, TICK), Controller(law, reference), ticks)


@pytest.mark.parametrize("law_name", LAWS)
@pytest.mark.parametrize("reference", [Reference(), Reference("sine")], ids=["square", "sine"])
def test_compiled_loop_equals_the_stepwise_loop_to_the_bit(law_name, reference):
    params = PlantParameters.identified()
    expected = stepwise(law_name, reference, params, 4000)   # 0.8 s: the first edge, saturation
    law = load_law_file(REPO / f"config/controllers/{law_name}.yaml")
    trace = closed_loop.run(LoopSetup.of(law, reference), params, 4000)
    for field in fields(expected):
        assert np.array_equal(getattr(trace, field.name), getattr(expected, field.name)), field.name
    if reference.shape == "square" and law_name != "smc":     # the edge saturates: anti-windup ran
        assert np.max(np.abs(expected.command)) == 1.0


def test_compiled_loop_follows_the_dsp_timing_and_plant_changes():
    """A slower DSP (longer conversion) and another plant: still the same samples as step by step."""
    params = PlantParameters.identified(coulomb_friction=9.0, backlash=0.6e-3, load_coulomb_friction=0.0)
    dsp = DspConfig(compute_time=40e-6)
    expected = stepwise("pd", Reference(), params, 3000, dsp)
    law = load_law_file(REPO / "config/controllers/pd.yaml")
    trace = closed_loop.run(LoopSetup.of(law, Reference(), dsp), params, 3000)
    assert np.array_equal(trace.load_angle, expected.load_angle)
    assert np.array_equal(trace.command, expected.command)


def test_batch_equals_single_runs():
    """run_many over the cores gives each plant's single run, whatever its neighbours."""
    law = load_law_file(REPO / "config/controllers/hinf.yaml")
    setup = LoopSetup.of(law, Reference())
    base = PlantParameters.identified()
    plants = [base.replace(wire_stiffness=base.wire_stiffness * s, coulomb_friction=f)
              for s, f in [(0.7, 0.0), (1.0, 6.0), (1.3, 12.0), (1.1, 3.0), (0.9, 9.0)]]
    out, ok = closed_loop.run_many(setup, plants, 2500)
    assert ok.all()
    for i, params in enumerate(plants):
        single = closed_loop.run(setup, params, 2500)
        assert np.array_equal(out[i, :, 0], single.load_angle)
        assert np.array_equal(out[i, :, 1], single.reference)
        assert np.array_equal(out[i, :, 2], single.command)
    assert len({round(float(a), 9) for a in out[:, -1, 0]}) == len(plants)   # the plants did differ


IMPERFECT = {"noise": 2.0, "offset": 20.0, "gain_error": 0.01, "drift": 1.0, "outlier_rate": 0.002}  # in sensor steps


def imperfect(seed: int = 3, *names) -> DspConfig:
    """Both sensors with the imperfections ``names`` of IMPERFECT (noise, offset, drift times the sensor's step)."""
    config = DspConfig(noise_seed=seed)
    channels = [replace(channel, **{name: IMPERFECT[name] * (channel.resolution if name in ("noise", "offset", "drift")
                                                            else 1.0) for name in names})
                for channel in (config.motor_sensor, config.load_sensor)]
    return config.replace(motor_sensor=channels[0], load_sensor=channels[1])


@pytest.mark.parametrize("imperfections", [(), ("noise",), tuple(IMPERFECT)], ids=["none", "noise", "all"])
def test_the_identification_experiment_runs_compiled_to_the_bit(imperfections):
    """The identify law (its stabilizer's LawForm plus the excitation r_k, ExcitedLaw) with the
    sensors' imperfections, for 10,000 samples (past the 4,096 draws of one block of Dsp's): the
    step-by-step loop's samples, alone and in a batch (a sweep's), and through
    Recording.from_trace the DSP's readings of them."""
    from wire_core.identification import Recording
    params, dsp = PlantParameters.identified(coulomb_friction=5.0), imperfect(3, *imperfections)
    sweep = Reference("triangle", 0.2, 10.0, 0.0)
    expected = stepwise("identify", sweep, params, 10000, dsp)
    law = load_law_file(REPO / "config/controllers/identify.yaml")
    setup = LoopSetup.of(law, sweep, dsp)
    trace = closed_loop.run(setup, params, 10000)
    for field in fields(expected):
        assert np.array_equal(getattr(trace, field.name), getattr(expected, field.name)), field.name
    batch, ok = closed_loop.run_many(setup, [params.replace(backlash=0.0), params], 10000)   # a sweep's runs
    assert ok.all() and np.array_equal(batch[1, :, 2], expected.command)
    assert np.any(expected.command != closed_loop.run(LoopSetup.of(law.stabilizer, sweep, dsp), params, 10000).command)
    read, reader = Recording.from_trace(trace, law.excitation, dsp, readings=True), Dsp(dsp, TICK)
    samples = [reader.sample(motor, load) for motor, load in zip(expected.motor_position, expected.load_angle)]
    assert np.array_equal(read.motor_position, [sample.motor_position for sample in samples])
    assert np.array_equal(read.output_angle, [sample.load_angle for sample in samples])
    if imperfections:
        assert np.any(read.motor_position != [dsp.motor_sensor.value(dsp.motor_sensor.counts(value))
                                              for value in expected.motor_position])


def test_an_excitation_in_float_and_a_dsp_with_faults_are_one_line():
    from wire_core.faults import DspFaults
    from wire_core.validation import ConfigError
    law = load_law_file(REPO / "config/controllers/identify.yaml")
    with pytest.raises(ConfigError, match=r"^precision: law identify's excitation runs in double in the compiled "
                                          r"loop; its generated C runs in float \(sil.GeneratedLaw, --sil\)$"):
        LoopSetup.of(law, Reference(), precision="float")
    with pytest.raises(ConfigError, match=r"^faults: the compiled loop has no fault injection; use simulation.simulate$"):
        LoopSetup.of(law, Reference(), DspConfig(faults=DspFaults(sensor="stuck")))
