"""Fault injection: each fault's effect in the core, and the graph applying them as parameters."""

from dataclasses import replace
import subprocess

import numpy as np
import pytest
import yaml

from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.faults import DspFaults, PlantFaults
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate
from wire_core.validation import ConfigError

from conftest import REPO

TICK = 200e-6
PARAMS = PlantParameters.identified()


def readings(faults, values, channel="load"):
    """The DSP's readings of a sequence of true values (one sample per tick) of one channel."""
    dsp = Dsp(DspConfig(faults=faults), TICK)
    out = []
    for value in values:
        reading = dsp.sample(0.01, value) if channel == "load" else dsp.sample(value, 0.5)
        dsp.write(0.0)
        out.append(reading.load_angle if channel == "load" else reading.motor_position)
    return np.array(out)


def test_stuck_sensor_holds_the_value_it_read_at_the_start():
    ramp = np.linspace(0.0, 1.0, 2000)
    values = readings(DspFaults(sensor="stuck", sensor_start=0.1), ramp)
    start = round(0.1 / TICK)
    clean = readings(DspFaults(), ramp)
    assert np.array_equal(values[:start], clean[:start])
    assert np.all(values[start:] == clean[start]) and clean[-1] > clean[start] + 0.5


def test_noisy_sensor_has_the_given_spread_and_is_repeatable():
    constant = np.full(20000, 0.5)
    noisy = readings(DspFaults(sensor="noise", noise=0.02, seed=4), constant)
    assert np.std(noisy) == pytest.approx(0.02, rel=0.05)              # >> the 1.5 mrad resolution
    assert np.mean(noisy) == pytest.approx(0.5, abs=0.002)
    assert np.array_equal(noisy, readings(DspFaults(sensor="noise", noise=0.02, seed=4), constant))
    assert not np.array_equal(noisy, readings(DspFaults(sensor="noise", noise=0.02, seed=5), constant))


def test_dropped_out_motor_sensor_reads_zero():
    values = readings(DspFaults(sensor="dropout", channel="motor", sensor_start=0.05), np.full(1000, 0.02),
                      channel="motor")
    start = round(0.05 / TICK)
    assert np.all(values[:start] == readings(DspFaults(), [0.02], channel="motor")[0]) and values[0] > 0.019
    assert np.all(values[start:] == 0.0)


def test_lost_commands_keep_the_previous_dac_code():
    dsp = Dsp(DspConfig(faults=DspFaults(command_loss=0.3, seed=1)), TICK)
    rng = np.random.default_rng(0)
    codes, held = [], 0
    for command in rng.uniform(-1, 1, 20000):
        before = dsp.held.dac_counts
        dsp.sample(0.0, 0.0)
        after = dsp.write(float(command)).dac_counts
        held += after == before
        codes.append(after)
    assert dsp.lost_commands / 20000 == pytest.approx(0.3, abs=0.015)
    assert held >= dsp.lost_commands                                      # every lost one held
    plain = Dsp(DspConfig(), TICK)
    expected = [plain.write(float(c)).dac_counts for c in np.random.default_rng(0).uniform(-1, 1, 20000)]
    lost = np.array(codes) != np.array(expected)
    assert lost.sum() <= dsp.lost_commands


def test_the_safe_state_is_zero_whatever_the_command_loss():
    """The watchdog's DAC zero is the DSP's own output: lost commands cannot keep the last one."""
    dsp = Dsp(DspConfig(faults=DspFaults(command_loss=1.0)), TICK)
    zero = Dsp(DspConfig(), TICK).write(0.0)
    assert dsp.write(0.7).dac_counts == zero.dac_counts      # every command lost: the DAC holds
    dsp.held = Dsp(DspConfig(), TICK).write(0.7)             # a DAC left at 0.7 by the last command
    safe = [dsp.write_zero() for _ in range(5)]
    assert all(out.dac_counts == zero.dac_counts and out.duty == 0.0 for out in safe)
    assert dsp.lost_commands == 1 and dsp.next_sample == 6


def test_plant_faults_act_in_their_window_only():
    faults = PlantFaults(extra_backlash=0.5e-3, friction_spike=6.0, start=0.1, duration=0.1)
    faulted, base = WirePlant(PARAMS, faults=faults), WirePlant(PARAMS)
    spiked = WirePlant(PARAMS.replace(backlash=0.8e-3, coulomb_friction=12.0))
    command = [0.5 if (k // 250) % 2 else -0.5 for k in range(1500)]
    stepped = [replace(faulted.step(u)) for u in command]
    states = np.array([state.as_array() for state in stepped])
    clean = np.array([base.step(u).as_array() for u in command])
    assert np.array_equal(states[:500], clean[:500])                      # before 0.1 s: the plant itself
    window = WirePlant(PARAMS)
    for u in command[:500]:
        window.step(u)
    window.params = spiked.params                                         # the faulted plant from 0.1 s
    inside = np.array([window.step(u).as_array() for u in command[500:1000]])
    assert np.array_equal(states[500:1000], inside)
    assert not np.allclose(states[1000:], clean[1000:])                   # the after-effects remain,
    after = WirePlant(PARAMS, state=replace(stepped[999]))                # but from 0.2 s it is the
    assert np.array_equal(states[1000:], [after.step(u).as_array() for u in command[1000:]])  # plant again


@pytest.mark.parametrize("faults, reason", [
    (dict(sensor="frozen"), "faults.sensor: must be one of"),
    (dict(channel="wire"), "faults.channel: must be one of"),
    (dict(command_loss=1.5), "faults.command_loss: must be in [0, 1]"),
    (dict(noise=-0.1), "faults.noise: must be >= 0"),
    (dict(seed=-1), "faults.seed: must be in 0..4294967295"),
    (dict(seed=1.5), "faults.seed: must be a whole number"),
])
def test_bad_faults_are_refused(faults, reason):
    with pytest.raises(ConfigError, match=reason.replace("[", r"\[").replace("]", r"\]")):
        DspFaults(**faults)


def test_graph_applies_the_fault_parameters_like_the_offline_loop(tmp_path, ros_env):
    """Faults given as ROS parameters to the nodes give the offline loop's samples, to the bit."""
    dsp_faults = DspFaults(sensor="noise", noise=0.01, sensor_start=0.3, command_loss=0.2, seed=7)
    plant_faults = PlantFaults(friction_spike=4.0, extra_backlash=0.3e-3, start=0.5, duration=0.4)
    parameters = {"wire_plant": {"ros__parameters": {"faults": vars(plant_faults)}},
                  "dsp_bridge": {"ros__parameters": {"faults": vars(dsp_faults)}}}
    file = tmp_path / "faults.yaml"
    file.write_text(yaml.safe_dump(parameters))
    trace = tmp_path / "trace.csv"
    result = subprocess.run(["wire-sim", "run", "--duration", "1.2", "--params", str(file), "--trace", str(trace)],
                            env=ros_env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    graph = np.genfromtxt(trace, delimiter=",", names=True)
    offline = simulate(WirePlant(PARAMS, tick=TICK, faults=plant_faults),
                       Dsp(DspConfig(faults=dsp_faults), TICK),
                       Controller(load_law_file(REPO / "config/controllers/pd.yaml"), Reference()), len(graph))
    clean = simulate(WirePlant(PARAMS, tick=TICK), Dsp(DspConfig(), TICK),
                     Controller(load_law_file(REPO / "config/controllers/pd.yaml"), Reference()), len(graph))
    for name in graph.dtype.names:
        assert np.array_equal(graph[name], getattr(offline, name)), name
    assert not np.array_equal(graph["command"], clean.command)


def test_faults_command_writes_the_table_and_the_plot(tmp_path):
    out = tmp_path / "faults.md"
    result = subprocess.run(["wire-sim", "faults", "--laws", "pd,hinf", "--duration", "1.5", "--out", str(out)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    text = out.read_text()
    from wire_core.fault_study import SCENARIOS
    assert all(f"| {scenario} |" in text for scenario in SCENARIOS) and "| fault | pd | hinf |" in text
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    assert "[14/14]" in result.stderr
