"""Identification from the DSP's readings through the graph (issue 21): the experiment recorded by
`wire-sim run` with sensor noise on both channels (half a step rms: 0.25 mm, 0.75 mrad), its
bags rewritten without /wire/joint_states (what a hardware recording holds), identified by
`wire-sim identify` on three plants: the default; wire stiffness -30 %, friction 3 N, backlash
0.5 mm; load mass +20 %, wire damping x2. Then the paper's workflow on the identified plant, and
the bags the fit cannot use.

References: the true parameters the runs were given and the issue's tolerances (M, L, k_j 5 %;
k_a, d_j 15 %; F_c, b 10 %; the resonance 2 %; each true value within 4 standard errors of its
estimate, as the report gives them); the H-infinity design on the true plant.
"""

import shutil
import subprocess

import numpy as np
import pytest
import yaml

from wire_core.identification import resonance
from wire_core.plant import PlantParameters

from conftest import REPO, ros_environment
from docs_blocks import shell_blocks
from test_identify_graph import EXCITATION, SQUARE, TRIANGLE, designed_and_run, plant_file, wire_sim

DEFAULT = PlantParameters.identified()
PLANTS = {"default": {},
          "other": {"wire_stiffness": 0.7 * DEFAULT.wire_stiffness, "coulomb_friction": 3.0, "backlash": 0.0005},
          "heavy": {"load_mass": 1.2 * DEFAULT.load_mass, "wire_damping": 2.0 * DEFAULT.wire_damping}}
NOISE = {"motor_sensor": {"noise": 0.00025}, "load_sensor": {"noise": 0.00075}}
TOLERANCES = {"resonance": 0.02, "motor_mass": 0.05, "load_mass": 0.05, "wire_stiffness": 0.05,
              "motor_damping": 0.15, "wire_damping": 0.15, "coulomb_friction": 0.10, "backlash": 0.10}
ESTIMATED = ("motor_mass", "load_mass", "motor_damping", "wire_stiffness", "wire_damping", "coulomb_friction",
             "load_coulomb_friction", "backlash", "resonance")


def run_file(path, plant: dict, bridge: dict = NOISE, controller: dict | None = None):
    """A --params file: the plant's changes, the bridge's sensor noise (and the controller's)."""
    document = {"wire_plant": {"ros__parameters": plant}, "dsp_bridge": {"ros__parameters": bridge}}
    if plant == {}:
        document.pop("wire_plant")
    if controller:
        document["wire_controller"] = {"ros__parameters": controller}
    path.write_text(yaml.safe_dump(document))
    return path


def without_topics(source, target, drop=("/wire/joint_states",)):
    """The bag with the topics ``drop`` left out, its run description kept: a hardware recording
    has no /wire/joint_states."""
    from rclpy.qos import QoSProfile
    from wire_recorder_node.bagfile import BagWriter, read_messages_list, read_metadata
    messages, error = read_messages_list(source)
    assert error is None
    writer, topics = BagWriter(target, read_metadata(source)), set()
    for topic, type_name, log_time, data in messages:
        if topic in drop:
            continue
        if topic not in topics:
            writer.add_topic(topic, type_name, QoSProfile(depth=10))
            topics.add(topic)
        writer.write(topic, data, log_time)
    writer.close()
    return target


def report_errors(report: str) -> dict:
    """{parameter: (identified, standard error)} of the report's table."""
    rows = {}
    for line in report.splitlines():
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        if len(cells) == 8 and cells[0] in ESTIMATED:
            rows[cells[0]] = (float(cells[2]), float(cells[3]))
    return rows


@pytest.fixture(scope="module", params=list(PLANTS))
def experiment(request, tmp_path_factory):
    """(plant's name, true plant, folder, identify's result on the bags without /wire/joint_states)
    of one plant: the two runs of docs/identification.md with the sensors' noise, as on hardware."""
    folder = tmp_path_factory.mktemp(request.param)
    env = ros_environment()
    params = run_file(folder / "true.yaml", PLANTS[request.param])
    for bag, args in (("ident", EXCITATION), ("triangle", TRIANGLE)):
        result = wire_sim(env, folder, "run", *args, "--params", params, "--bag", folder / bag)
        assert result.returncode == 0, result.stderr
    (folder / "hardware").mkdir()
    for bag in ("ident", "triangle"):
        without_topics(folder / bag, folder / "hardware" / bag)
    identified = wire_sim(env, folder, "identify", folder / "hardware/ident", "--triangle", folder / "hardware/triangle",
                          "--out", folder / "plant.yaml")
    return request.param, DEFAULT.replace(**PLANTS[request.param]), folder, identified


def test_identify_from_readings_finds_the_plant_within_the_issues_tolerances(experiment):
    """Within the tolerances, each true value within 4 of the report's standard errors; the
    report says which estimator ran and draws the readings against the model."""
    name, truth, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    assert "output error on the DSP's readings" in identified.stdout
    assert sorted(path.name for path in folder.glob("plant*")) == [
        "plant-figure3.png", "plant-readings.png", "plant-response.png", "plant.md", "plant.yaml"]
    values = yaml.safe_load((folder / "plant.yaml").read_text())["wire_plant"]["ros__parameters"]
    found = PlantParameters.identified().replace(**values)
    report = (folder / "plant.md").read_text()
    assert "Estimator: **output error on the DSP's readings**" in report and "holds no /wire/joint_states" in report
    table = report_errors(report)
    assert sorted(table) == sorted(ESTIMATED)
    for parameter in ESTIMATED:
        value = resonance(found) if parameter == "resonance" else getattr(found, parameter)
        true = resonance(truth) if parameter == "resonance" else getattr(truth, parameter)
        if parameter in TOLERANCES:
            assert value == pytest.approx(true, rel=TOLERANCES[parameter]), parameter
        assert table[parameter][0] == pytest.approx(value, rel=1e-4), parameter      # the table is the file's plant
        assert abs(value - true) <= 4.0 * table[parameter][1], (parameter, value, true, table[parameter][1])
    for parameter in PLANTS[name]:          # it identifies, and does not return the defaults
        assert abs(getattr(found, parameter) / getattr(DEFAULT, parameter) - 1) > 0.15, parameter


@pytest.mark.parametrize("experiment", ["default"], indirect=True)
def test_the_documented_readings_commands_run_as_written(experiment, tmp_path):
    """docs/identification.md's block for the readings, typed as it is: its two recordings are this
    module's (the same arguments, the noise of config/sensor_noise.yaml), and its identify, with
    --readings on the bags as recorded (with /wire/joint_states), gives the plant of the bags
    without them, to the last digit."""
    _, _, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    commands = shell_blocks(REPO / "docs/identification.md")[1].commands()
    recordings = [words for words in commands if "--bag" in words]
    noise = ["--params", "config/sensor_noise.yaml"]
    assert [words[2:words.index("--bag")] for words in recordings] == [EXCITATION + noise, TRIANGLE + noise]
    shipped = yaml.safe_load((REPO / "config/sensor_noise.yaml").read_text())
    assert shipped == {"dsp_bridge": {"ros__parameters": {**NOISE, "noise_seed": 0}}}
    (tmp_path / "bags").mkdir()
    for words, made in zip(recordings, ("ident", "triangle")):
        (tmp_path / words[words.index("--bag") + 1]).symlink_to(folder / made)
    (identify,) = [words for words in commands if words[:2] == ["wire-sim", "identify"]]
    assert "--readings" in identify
    result = subprocess.run(identify, env=ros_environment(), cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    ours, theirs = (yaml.safe_load(path.read_text())["wire_plant"]["ros__parameters"]
                    for path in (folder / "plant.yaml", tmp_path / "plant.yaml"))
    assert theirs == ours
    assert "were not used" in (tmp_path / "plant.md").read_text()


@pytest.mark.parametrize("experiment", ["default"], indirect=True)
def test_the_graphs_readings_are_the_offline_loops_to_the_bit(experiment):
    """The sensors' noise is the same in the graph and offline: the readings of the bag (its
    /dsp/adc codes through the run's converters) are those of simulation.simulate with the same
    DSP (the bridge's recorded parameters, noise and seed included), sample by sample."""
    from wire_bringup.experiment import Experiment
    from wire_core.controller import Controller
    from wire_core.dsp import Dsp
    from wire_core.identification import Recording
    from wire_core.plant import WirePlant
    from wire_core.simulation import simulate
    _, truth, folder, _ = experiment
    run = Experiment(folder / "hardware/ident", REPO / "config", progress=False, readings=True)
    assert run.dsp.motor_sensor.noise == NOISE["motor_sensor"]["noise"]
    assert run.dsp.load_sensor.noise == NOISE["load_sensor"]["noise"]
    ticks = len(run.recording.time)
    trace = simulate(WirePlant(truth, tick=200e-6), Dsp(run.dsp, 200e-6), Controller({"identify": run.law},
                     run.reference), ticks)
    offline = Recording.from_trace(trace, run.law.excitation, run.dsp, readings=True)
    for name in ("command", "motor_position", "output_angle"):
        assert np.array_equal(getattr(run.recording, name), getattr(offline, name)), name
    assert run.recording.sensor_ranges == offline.sensor_ranges     # the ADCs' ends, for the clipping refusal


def test_the_papers_workflow_end_to_end_from_readings(experiment, ros_env):
    """Identify from the readings, design H-infinity on the identified plant (gamma < 1), run it in
    the graph on the true plant: its steady-state error on the paper's square wave (0.5 Hz, 0 to
    1 rad, 4 s) within a factor of 1.5 of the design on the true plant."""
    name, truth, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    true_plant = plant_file(folder / "truth.yaml", {name: getattr(truth, name) for name in
                                                    ("wire_stiffness", "coulomb_friction", "backlash", "load_mass",
                                                     "wire_damping")})
    params = run_file(folder / "square.yaml", PLANTS[name], NOISE, {"controllers_dir": "controllers",
                                                                    "reference": SQUARE})
    summaries = designed_and_run(ros_env, folder, true_plant, params)
    controllers = folder / "controllers"
    assert yaml.safe_load((controllers / "identified.yaml").read_text())["provenance"]["plant"]["file"] == \
        str(folder / "plant.yaml")
    assert summaries["identified"]["steady_state_error"] <= 1.5 * summaries["true"]["steady_state_error"]
    gammas = [yaml.safe_load((controllers / f"{law}.yaml").read_text())["provenance"]["synthesis"]["gamma"]
              for law in ("identified", "true")]
    print(f"docs/identification.md row: gamma {gammas[0]:.4f} / {gammas[1]:.4f}, steady-state error "
          f"{1e3 * summaries['identified']['steady_state_error']:.3f} / {1e3 * summaries['true']['steady_state_error']:.3f}"
          f" mrad, overshoot {summaries['identified']['overshoot_percent']:.1f} / "
          f"{summaries['true']['overshoot_percent']:.1f} %")


@pytest.fixture(scope="module")
def unusable(tmp_path_factory):
    """Bags the output-error fit cannot use, recorded with the sensors' noise: an excitation that
    stops at 20 Hz (a copy of config/ with such an identify law), and a sweep too fast for the
    actuator (saturated most of the time)."""
    folder = tmp_path_factory.mktemp("unusable")
    shutil.copytree(REPO / "config", folder / "config")
    law = folder / "config/controllers/identify.yaml"
    law.write_text(law.read_text().replace("f1: 300.0", "f1: 20.0"))
    env = dict(ros_environment(), WIRE_SIM_CONFIG=str(folder / "config"))
    params = run_file(folder / "noise.yaml", {})
    low = wire_sim(env, folder, "run", *EXCITATION, "--params", params, "--bag", folder / "low")
    fast = EXCITATION[:EXCITATION.index("--frequency") + 1] + ["1.0", "--duration", "3"]
    saturated = wire_sim(env, folder, "run", *fast, "--params", params, "--bag", folder / "fast")
    assert low.returncode == 0 and saturated.returncode == 0, low.stderr + saturated.stderr
    for bag in ("low", "fast"):
        without_topics(folder / bag, folder / f"{bag}-hardware")
    return folder


@pytest.mark.parametrize("case", ["no adc", "no pwm", "not converging", "not exciting the resonance", "saturated"])
@pytest.mark.parametrize("experiment", ["default"], indirect=True)
def test_bags_the_fit_cannot_use_are_one_line_and_leave_nothing(experiment, unusable, case, tmp_path):
    """One line naming what is missing or wrong, status 2, nothing written."""
    _, _, folder, _ = experiment
    bags = {"no adc": (without_topics(folder / "hardware/ident", tmp_path / "no-adc", ("/dsp/adc",)), [],
                       "no /dsp/adc messages: identify from the DSP's readings needs /dsp/adc, /dsp/pwm, "
                       "/controller/command"),
            "no pwm": (without_topics(folder / "hardware/ident", tmp_path / "no-pwm", ("/dsp/pwm",)), [],
                       "no /dsp/pwm messages: identify from the DSP's readings needs /dsp/adc, /dsp/pwm, "
                       "/controller/command"),
            "not converging": (folder / "hardware/ident", ["--max-iterations", "1"],
                               "the output-error fit did not converge in 1 iterations"),
            "not exciting the resonance": (unusable / "low-hardware", [],
                                           "the record does not excite the resonance: its excitation reaches 20 Hz "
                                           "(126 rad/s), less than 1.5 times the resonance"),
            "saturated": (unusable / "fast-hardware", [], "of the excitation record: the loop was saturated")}
    bag, options, reason = bags[case]
    out = tmp_path / "out"
    out.mkdir()
    env = dict(ros_environment(), WIRE_SIM_CONFIG=str(unusable / "config"))
    result = wire_sim(env, tmp_path, "identify", bag, *options, "--out", out / "plant.yaml")
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.startswith("wire-sim: ") and result.stderr.count("\n") == 1 and reason in result.stderr, \
        result.stderr
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("bridge, message", [
    ({"motor_sensor": {"noise": -0.001}}, "wire-sim: dsp_bridge: motor_sensor.noise: must be >= 0 (got -0.001)\n"),
    ({"noise_seed": -1}, "wire-sim: dsp_bridge: noise_seed: must be in 0..4294967295 (got -1)\n"),
    ({"load_sensor": {"noise": "much"}}, "wire-sim: dsp_bridge: load_sensor.noise: must be a number (got 'much')\n"),
])
def test_bad_sensor_noise_is_one_line_before_the_run(ros_env, tmp_path, bridge, message):
    result = wire_sim(ros_env, tmp_path, "run", "--params", run_file(tmp_path / "bad.yaml", {}, bridge), "--duration",
                      "0.1")
    assert result.returncode == 2 and result.stderr == message
