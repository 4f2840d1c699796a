"""Identification through the graph (issue 15): the experiment recorded by `wire-sim run --law
identify` (composed graph, DSP quantization in the loop), identified by `wire-sim identify` from
the plant's exact positions (/wire/joint_states), on the default plant. A plant that is not the
default goes through the graph in test_identify_readings_graph.py (from the DSP's readings, what
hardware gives); from exact positions it is test_identification.py's, offline.

References: the true parameters the runs were given, the issue's tolerances; python-control's
frequency response of the true linear plant for the measured motor channel (over the steady
parts of the sweep the Coulomb frictions are constant forces; the backlash remains, near the
resonance).
"""

import json
import shutil
import subprocess

import control
import numpy as np
import pytest
import yaml

from wire_core.identification import resonance
from wire_core.plant import PlantParameters

from conftest import REPO, ros_environment
from docs_blocks import shell_blocks

DEFAULT = PlantParameters.identified()
EXCITATION = ["--law", "identify", "--reference", "triangle", "--amplitude", "10", "--offset", "0",
              "--frequency", "0.2", "--duration", "10.5"]
TRIANGLE = ["--law", "identify_triangle", "--reference", "triangle", "--amplitude", "1", "--offset", "0",
            "--frequency", "0.25", "--duration", "8"]
TOLERANCES = {"resonance": 0.01, "motor_mass": 0.05, "load_mass": 0.05, "wire_stiffness": 0.05,
              "motor_damping": 0.15, "wire_damping": 0.15, "coulomb_friction": 0.10, "backlash": 0.10}


def wire_sim(env, cwd, *args):
    return subprocess.run(["wire-sim", *map(str, args)], env=env, cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def plant_file(path, values):
    path.write_text(yaml.safe_dump({"wire_plant": {"ros__parameters": values}}))
    return path


SQUARE = {"shape": "square", "frequency": 0.5, "amplitude": 0.5, "offset": 0.5}   # the paper's: 0 to 1 rad


def designed_and_run(env, folder, true_plant, run_file) -> dict:
    """The section-4 design (`wire-sim design hinf`) on the identified plant (folder/plant.yaml) and
    on ``true_plant``, into folder/controllers, then each law run 4 s in the graph with ``run_file``
    (the true plant, the square wave SQUARE): {"identified"|"true": the run's summary}. Checked:
    no warning, gamma < 1 for the identified design, every run stable, bounded by its 1 rad steps
    and settled on each (LSB 1.5 mrad)."""
    controllers = folder / "controllers"
    for name, plant in (("identified", folder / "plant.yaml"), ("true", true_plant)):
        designed = wire_sim(env, folder, "design", "hinf", "--plant", plant, "--out", controllers / f"{name}.yaml")
        assert designed.returncode == 0, designed.stderr
        assert "WARNING" not in designed.stdout
    assert yaml.safe_load((controllers / "identified.yaml").read_text())["provenance"]["synthesis"]["gamma"] < 1.0
    summaries = {}
    for name in ("identified", "true"):
        ran = wire_sim(env, folder, "run", "--params", run_file, "--law", name, "--duration", "4", "--json")
        assert ran.returncode == 0, ran.stderr
        summaries[name] = json.loads(ran.stdout)
    for summary in summaries.values():
        assert summary["ticks"] == 20000 and summary["safe_state_samples"] == 0
        assert summary["max_abs_error"] < 1.1 and summary["steady_state_error"] < 0.01
    return summaries


@pytest.fixture(scope="module")
def experiment(tmp_path_factory):
    """(true plant, folder, identify's result) of the recorded experiment on the default plant."""
    folder = tmp_path_factory.mktemp("default")
    env = ros_environment()
    for bag, args in (("ident", EXCITATION), ("triangle", TRIANGLE)):
        result = wire_sim(env, folder, "run", *args, "--bag", folder / bag)
        assert result.returncode == 0, result.stderr
    identified = wire_sim(env, folder, "identify", folder / "ident", "--triangle", folder / "triangle",
                          "--out", folder / "plant.yaml")
    return DEFAULT, folder, identified


def test_identify_finds_the_true_plant_within_the_issues_tolerances(experiment):
    truth, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    assert sorted(path.name for path in folder.glob("plant*")) == [
        "plant-figure3.png", "plant-friction.png", "plant-response.png", "plant.md", "plant.yaml"]
    values = yaml.safe_load((folder / "plant.yaml").read_text())["wire_plant"]["ros__parameters"]
    found = PlantParameters.identified().replace(**values)
    for name, tolerance in TOLERANCES.items():
        value = resonance(found) if name == "resonance" else getattr(found, name)
        true = resonance(truth) if name == "resonance" else getattr(truth, name)
        assert value == pytest.approx(true, rel=tolerance), name


def test_the_measured_motor_response_is_the_true_linear_plant(experiment):
    """The report's motor channel against python-control's response of the true eq. (1) (u -> y_m
    = (L s^2 + d_j s + k_j) k_f / (s (M L s^3 + ...))): within 5 % in magnitude where coherent."""
    from wire_bringup.experiment import Experiment
    from wire_core.identification import excitation_response, steady_mask
    truth, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    run = Experiment(folder / "ident", REPO / "config", progress=False)
    response = excitation_response(run.recording, run.law.signal, keep=steady_mask(run.recording, run.triangle))
    M, L, k_a, k_j, d_j, k_f = (truth.motor_mass, truth.load_mass, truth.motor_damping, truth.wire_stiffness,
                                truth.wire_damping, truth.force_constant)
    motor = control.tf([k_f * L, k_f * d_j, k_f * k_j],
                       np.polymul([M * L, (M + L) * d_j + L * k_a, (M + L) * k_j + k_a * d_j, k_a * k_j], [1, 0]))
    true = control.frequency_response(motor, response.omega).complex.ravel()
    coherent = response.motor_coherence > 0.9
    assert np.count_nonzero(coherent) > 0.8 * len(coherent)
    error = np.abs(np.abs(response.motor) / np.abs(true) - 1)
    near = np.abs(np.log(response.omega / resonance(truth))) < np.log(2.0)
    assert np.max(error[coherent & ~near]) < 0.05
    # within an octave of the resonance the wire crosses its backlash every cycle: the measured
    # curve is the best linear approximation, off by up to about 12 % on the default plant
    assert np.max(error[coherent & near]) < 0.25
    assert np.median(error[coherent]) < 0.01


def test_figure_3_draws_the_lag_near_the_resonance_as_lag(experiment):
    """The redrawn Figure 3's measured phase near the resonance: the backlash makes the output lag
    the identified model by a little more than half a turn there; drawn as a lag (within -270..+90
    deg of the model), not folded up by a whole turn into a lead."""
    from wire_bringup.experiment import Experiment
    from wire_bringup.identify import measured_phase, response_coefficients
    from wire_core.identification import _models, identify
    truth, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    run = Experiment(folder / "ident", REPO / "config", progress=False)
    triangle = Experiment(folder / "triangle", REPO / "config", progress=False, role="triangle")
    result = identify(run.recording, run.law.signal, triangle.recording, triangle.triangle, sweep=run.triangle,
                      force_constant=run.plant.force_constant)
    omega = result.response.omega
    model = _models(response_coefficients(result.plant), 1j * omega)[0]
    deviation = np.degrees(measured_phase(result.response.output, model) - np.unwrap(np.angle(model)))
    near = np.abs(np.log(omega / resonance(truth))) < np.log(2.0)
    assert np.all((deviation > -270.0) & (deviation <= 90.0))
    assert np.min(deviation[near]) < -150.0 and np.max(deviation[near]) < 90.0


def test_the_written_plant_file_runs_the_graph(experiment, ros_env):
    _, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    result = wire_sim(ros_env, folder, "run", "--params", folder / "plant.yaml", "--duration", "0.5", "--json")
    assert result.returncode == 0, result.stderr
    assert '"ticks": 2500' in result.stdout


def without_description(source, target):
    """The bag's messages in a bag of their own, as ``ros2 bag record`` of the topics writes it:
    no wire-sim run description (law, parameters, reference)."""
    from rclpy.qos import QoSProfile
    from wire_recorder_node.bagfile import BagWriter, read_messages_list, read_metadata
    messages, error = read_messages_list(source)
    assert error is None
    writer, topics = BagWriter(target), set()
    for topic, type_name, log_time, data in messages:
        if topic not in topics:
            writer.add_topic(topic, type_name, QoSProfile(depth=10))
            topics.add(topic)
        writer.write(topic, data, log_time)
    writer.close()
    assert "parameters" in read_metadata(source) and read_metadata(target) == {}
    return target


def test_a_bag_recorded_elsewhere_identifies_the_same_plant(experiment, tmp_path):
    """Without the run description, the law comes from /controller/command and --controllers-dir,
    the triangles from the recorded reference: the same plant as from wire-sim's own bags."""
    truth, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    bags = [without_description(folder / name, tmp_path / name) for name in ("ident", "triangle")]
    result = wire_sim(ros_environment(), tmp_path, "identify", bags[0], "--triangle", bags[1], "--out",
                      tmp_path / "plant.yaml", "--controllers-dir", REPO / "config/controllers")
    assert result.returncode == 0, result.stderr
    ours = yaml.safe_load((folder / "plant.yaml").read_text())["wire_plant"]["ros__parameters"]
    theirs = yaml.safe_load((tmp_path / "plant.yaml").read_text())["wire_plant"]["ros__parameters"]
    assert theirs == pytest.approx(ours, rel=1e-4)


def test_a_bag_that_goes_on_past_the_experiment_is_read_to_its_end(experiment, tmp_path, monkeypatch):
    """identify reads the excitation run up to the excitation's last sample and the triangle run
    for at most TRIANGLE_RECORD s, whatever the bag's length (bounded memory, issue 23): the same
    experiment recorded 3 s longer, split into 4 s files, gives the same record and the same
    identified plant, to the bit, and says in one line what it did not read. Reference: the
    recording of the experiment alone (runs are deterministic)."""
    from wire_bringup import experiment as reading
    truth, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    longer = tmp_path / "longer"
    recorded = wire_sim(ros_environment(), tmp_path, "run", *EXCITATION[:-1], "13.5", "--bag", longer,
                        "--max-bag-duration", "4")
    assert recorded.returncode == 0, recorded.stderr
    assert len(list(longer.glob("longer_*.mcap"))) == 4
    alone = reading.Experiment(folder / "ident", REPO / "config", progress=False)
    past = reading.Experiment(longer, REPO / "config", progress=False)
    assert past.cut and not alone.cut
    for name in ("time", "command", "motor_position", "output_angle", "excitation"):
        assert np.array_equal(getattr(past.recording, name), getattr(alone.recording, name)), name
    result = wire_sim(ros_environment(), tmp_path, "identify", longer, "--triangle", folder / "triangle",
                      "--out", tmp_path / "plant.yaml")
    assert result.returncode == 0, result.stderr
    assert yaml.safe_load((tmp_path / "plant.yaml").read_text()) == yaml.safe_load((folder / "plant.yaml").read_text())
    assert result.stderr == (f"wire-sim identify: {longer}: read the excitation run's first {alone.recording.duration:g} s of "
                             f"{past.recorded:g} s (the excitation ends there)\n")
    # the triangle run's bound, set below its 8 s: the first 4 s of the whole record
    whole = reading.Experiment(folder / "triangle", REPO / "config", progress=False, role="triangle")
    monkeypatch.setattr(reading, "TRIANGLE_RECORD", 4.0)
    bounded = reading.Experiment(folder / "triangle", REPO / "config", progress=False, role="triangle")
    kept = whole.recording.time - whole.recording.time[0] < 4.0 - 1e-9
    assert bounded.cut and not whole.cut and bounded.recording.duration == pytest.approx(4.0)
    for name in ("time", "command", "motor_position", "output_angle"):
        assert np.array_equal(getattr(bounded.recording, name), getattr(whole.recording, name)[kept]), name


@pytest.mark.parametrize("case", ["no excitation", "missing bag", "excitation as the triangle", "existing report"])
def test_bad_input_is_one_line_and_leaves_nothing(experiment, case, tmp_path):
    """One line, status 2, nothing written and nothing changed: the triangle run given as the
    excitation run, a missing bag, the excitation run given as the triangle run (its excitation
    would bias the friction test: a backlash 5 % off with an error of nanometres), and a report
    file that exists already (refused before the bags are read)."""
    _, folder, _ = experiment
    env = ros_environment()
    out = tmp_path / "plant.yaml"
    if case == "existing report":
        out.with_suffix(".md").write_text("an earlier report")
    bags = {"no excitation": ([folder / "triangle"], "the run's law identify_triangle adds no excitation"),
            "missing bag": ([folder / "nothing"], "nothing"),
            "excitation as the triangle": ([folder / "ident", "--triangle", folder / "ident"],
                                           "the triangle run (the excitation run itself) has law identify, which "
                                           "adds an excitation at the actuator input"),
            "existing report": ([folder / "ident", "--triangle", folder / "triangle"],
                                f"--out: {out.with_suffix('.md')} exists already; name another, or give --overwrite")}
    words, reason = bags[case]
    before = {path.name: path.read_bytes() for path in tmp_path.iterdir()}
    result = wire_sim(env, tmp_path, "identify", *words, "--out", out)
    assert result.returncode == 2
    assert result.stderr.startswith("wire-sim: ") and result.stderr.count("\n") == 1 and reason in result.stderr
    assert "Traceback" not in result.stderr
    assert {path.name: path.read_bytes() for path in tmp_path.iterdir()} == before


def test_the_documented_workflow_runs_as_written(experiment, tmp_path):
    """The first block of docs/identification.md, typed as it is (in a folder with a copy of
    config/): its two recordings are the ones this module made (the same arguments, checked), the
    rest runs, the identified design included, on the plant and on the identified model."""
    _, folder, identified = experiment
    assert identified.returncode == 0, identified.stderr
    commands = shell_blocks(REPO / "docs/identification.md")[0].commands()
    recordings = [words for words in commands if "--bag" in words]
    assert [words[2:words.index("--bag")] for words in recordings] == [EXCITATION, TRIANGLE]
    (tmp_path / "bags").mkdir()
    for words, made in zip(recordings, ("ident", "triangle")):
        (tmp_path / words[words.index("--bag") + 1]).symlink_to(folder / made)
    shutil.copytree(REPO / "config", tmp_path / "config")
    env = dict(ros_environment(), WIRE_SIM_CONFIG=str(tmp_path / "config"))
    for words in commands[len(recordings):]:
        result = subprocess.run(words, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, f"{' '.join(words)}: {result.stderr}"
        if words[:2] == ["wire-sim", "run"] and "--law" in words:
            assert "law hinf_identified" in result.stdout and "WATCHDOG" not in result.stdout


def test_a_bag_too_short_for_its_sweep_is_one_line(ros_env, tmp_path):
    """1.5 s of the experiment hold no sweep of the 5 s triangle between turns: refused, named."""
    bag, out = tmp_path / "short", tmp_path / "out"
    out.mkdir()
    recorded = wire_sim(ros_env, tmp_path, "run", *EXCITATION[:-1], "1.5", "--bag", bag)
    assert recorded.returncode == 0, recorded.stderr
    result = wire_sim(ros_env, tmp_path, "identify", bag, "--out", out / "plant.yaml")
    assert result.returncode == 2
    assert result.stderr == (f"wire-sim: {bag}: the excitation record's sweep: the record holds 0 sweep(s) between "
                             "turns of the motor; need at least 2, one each way: 6.25 s or more of this 5 s triangle, "
                             "plus the loop's lag at each turn\n")
    assert list(out.iterdir()) == []
