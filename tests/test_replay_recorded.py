"""``wire-sim replay BAG --law LAW`` re-runs what was recorded: the reference of every sample, the
plant's run-time changes at their ticks, the law file from the run's controllers_dir; the recorded
run is labelled with every law it used; what cannot be reproduced is refused in one line.

The recordings are read back with rosbags (an independent reader) and re-run with the core.
"""

import json
import shutil
import subprocess

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
from rosbags.highlevel import AnyReader
import yaml

from wire_recorder_node.bagfile import EVENT_TIMES_KEY, BagWriter, read_messages_list, read_metadata
from wire_bringup.parameters_client import ParameterClient
from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.faults import PlantFaults
from wire_core.laws import load_law_file
from wire_core.metrics import tracking_metrics
from wire_core.plant import PlantParameters, WirePlant
from wire_core.recorded_run import RecordedReference, rerun
from wire_core.reference import Reference
from wire_core.simulation import simulate
from wire_graph.contract import LOCKSTEP_QOS

from conftest import REPO, LiveRun, ros_environment

TICK_NS = 200_000
SCHEDULE = "0.2:hinf,0.4:smc"
MODES = {"composed": [], "processes": ["--processes"]}


def wire_sim(env, *args, timeout=300):
    return subprocess.run(["wire-sim", *args], env=env, capture_output=True, text=True, timeout=timeout)


def recorded(bag):
    """With rosbags: output angle per tick, reference per command, law per command (by stamp) and
    the parameter changes [(log time, node, {name: value})] of a bag."""
    angles, references, laws, changes = {}, {}, {}, []
    with AnyReader([next(bag.glob("*.mcap"))]) as reader:
        for connection, log_time, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == "/wire/joint_states":
                angles[log_time] = message.position[1]
            elif connection.topic == "/controller/command":
                references[log_time], laws[log_time] = message.reference, message.law
            elif connection.topic == "/parameter_events" and message.changed_parameters:
                changes.append((log_time, message.node.rsplit("/", 1)[-1],
                                {p.name: p.value.double_value for p in message.changed_parameters}))
    stamps = sorted(angles)
    assert stamps == [k * TICK_NS for k in range(len(stamps))]
    return np.array([angles[s] for s in stamps]), references, laws, changes


@pytest.fixture(scope="module", params=list(MODES))
def changed_run(request, tmp_path_factory):
    """A 2 s run of a PD law of its own (``pd_run``, only in the run's controllers_dir) on a 2 Hz
    sine, paced to a tenth of real time (20 s), whose amplitude (0.5 -> 0.3 rad) and motor friction
    (6 -> 9 N) are changed through the parameter services while it runs (the two calls, seconds
    apart on a loaded machine, then land mid-run: at a quarter of real time two suites at once
    took the friction's at 1.52 s, too late for the checks after it)."""
    folder = tmp_path_factory.mktemp(f"changed-{request.param}")
    laws = folder / "controllers"
    laws.mkdir()
    shutil.copy(REPO / "config/controllers/pd.yaml", laws / "pd_run.yaml")
    parameters = folder / "graph.yaml"
    parameters.write_text(yaml.safe_dump({"wire_controller": {"ros__parameters": {"controllers_dir": str(laws)}}}))
    env, bag = ros_environment(), folder / "bag"
    with LiveRun(env, "--params", str(parameters), "--law", "pd_run", "--reference", "sine", "--frequency", "2",
                 "--duration", "2", "--real-time-factor", "0.1", "--bag", str(bag), "--log-dir", str(folder / "logs"),
                 *MODES[request.param]) as run:
        run.wait_running()
        with ParameterClient(int(env["ROS_DOMAIN_ID"])) as client:
            assert client.set("wire_controller", "reference.amplitude", 0.3) is None
            assert client.set("wire_plant", "coulomb_friction", 9.0) is None
        _, stderr = run.communicate(timeout=300)
    assert run.returncode == 0, stderr
    return bag, laws


def test_replay_through_the_recorded_law_reproduces_a_run_changed_while_it_ran(changed_run, ros_env):
    bag, laws = changed_run
    result = wire_sim(ros_env, "replay", str(bag), "--law", "pd_run", "--json")
    assert result.returncode == 0 and result.stderr == "", result.stderr
    replay = json.loads(result.stdout)
    # every tick the same: the same RMS error, peak error, ... to the last bit
    assert replay["metrics"]["pd_run (recorded)"] == replay["metrics"]["pd_run (re-run)"]
    assert replay["recorded_laws"] == [{"time": 0.0, "law": "pd_run"}]
    assert replay["law_file"] == str(laws / "pd_run.yaml")
    angles, references, _, changes = recorded(bag)
    (amplitude_time, _, amplitude), = [change for change in changes if change[1] == "wire_controller"]
    (friction_time, _, friction), = [change for change in changes if change[1] == "wire_plant"]
    assert amplitude == {"reference.amplitude": 0.3} and friction == {"coulomb_friction": 9.0}
    assert replay["plant_changes"] == [{"time": friction_time * 1e-9, "name": "coulomb_friction", "value": 9.0}]
    ticks = len(angles)
    friction_tick = friction_time // TICK_NS
    assert ticks == 10000 and 0 < friction_tick < ticks - 2500     # mid-run, at least 0.5 s before its end
    # the recorded reference is not the start-up one: the wave narrows to 0.5 +- 0.3 rad
    late = [r for stamp, r in references.items() if stamp > amplitude_time + 0.25e9]
    assert min(late) == pytest.approx(0.2, abs=1e-3) and max(late) == pytest.approx(0.8, abs=1e-3)
    # what the replay needed both for: without either, the core's re-run is another run
    law = load_law_file(laws / "pd_run.yaml")
    identified, changed = PlantParameters.identified(), PlantParameters.identified().replace(coulomb_friction=9.0)
    per_tick = RecordedReference([references[k * TICK_NS] for k in range(ticks)], TICK_NS * 1e-9, 2.0, sine=True)
    at_its_tick = {friction_tick: (changed, PlantFaults())}
    exact = rerun(law, per_tick, ticks, identified, PlantFaults(), DspConfig(), at_its_tick)
    assert np.array_equal(exact.load_angle, angles)
    # the replay took its metrics a batch at a time as it read: those of the whole run at once
    time = np.arange(ticks) * TICK_NS * 1e-9
    assert replay["metrics"]["pd_run (recorded)"] == tracking_metrics(time, per_tick.values, angles, per_tick)
    unchanged_plant = rerun(law, per_tick, ticks, identified, PlantFaults(), DspConfig(), {})
    assert not np.array_equal(unchanged_plant.load_angle, angles)
    start_up = RecordedReference([Reference("sine", 2.0)(k * TICK_NS * 1e-9) for k in range(ticks)],
                                 TICK_NS * 1e-9, 2.0, sine=True)
    start_up_reference = rerun(law, start_up, ticks, identified, PlantFaults(), DspConfig(), at_its_tick)
    assert not np.array_equal(start_up_reference.load_angle, angles)


def test_a_law_file_the_run_did_not_have_is_named(changed_run, ros_env):
    """The run's controllers_dir has no hinf.yaml (config/controllers has one): one line naming it."""
    bag, laws = changed_run
    assert (REPO / "config/controllers/hinf.yaml").is_file()
    result = wire_sim(ros_env, "replay", str(bag), "--law", "hinf")
    assert result.returncode == 2
    assert result.stderr == (f"wire-sim: --law: no coefficient file {laws / 'hinf.yaml'} "
                             "(the recorded run's controllers_dir)\n")
    assert not (bag / "replay-hinf.png").exists()


@pytest.fixture(scope="module")
def switched_run(tmp_path_factory):
    bag = tmp_path_factory.mktemp("switched") / "switched"
    result = wire_sim(ros_environment(), "run", "--duration", "0.6", "--switch", SCHEDULE, "--bag", str(bag),
                      "--log-dir", str(bag.parent / "logs"))
    assert result.returncode == 0, result.stderr
    return bag


def test_the_recorded_run_is_labelled_with_every_law_it_used(switched_run, ros_env):
    _, _, laws, _ = recorded(switched_run)
    first = {}
    for stamp in sorted(laws):
        first.setdefault(laws[stamp], stamp * 1e-9)
    assert first == {"pd": 0.0, "hinf": pytest.approx(0.2), "smc": pytest.approx(0.4)}   # the schedule
    result = wire_sim(ros_env, "replay", str(switched_run), "--law", "pd", "--json")
    assert result.returncode == 0, result.stderr
    replay = json.loads(result.stdout)
    assert replay["recorded_laws"] == [{"time": t, "law": name} for name, t in first.items()]
    assert set(replay["metrics"]) == {"pd->hinf->smc (recorded)", "pd (re-run)"}
    text = wire_sim(ros_env, "replay", str(switched_run), "--law", "pd", "--out", str(switched_run.with_name("text.png")))
    assert text.returncode == 0, text.stderr
    lines = text.stdout.splitlines()
    assert lines[0].startswith("pd->hinf->smc (recorded)  RMS error ")
    assert "recorded laws  pd from 0 s, hinf from 0.2 s, smc from 0.4 s" in lines
    assert switched_run.with_name("text.png").stat().st_size > 10000


def copy_with_event(source, bag, node: str, name: str, value: float, log_time: int, description: dict):
    """``source``'s messages in a new bag, with a /parameter_events message from ``node`` changing
    ``name`` to ``value`` at ``log_time``."""
    writer = BagWriter(bag, description)
    messages, error = read_messages_list(source)
    assert error is None
    topics = {topic: type_name for topic, type_name, _, _ in messages}
    for topic, type_name in topics.items():
        writer.add_topic(topic, type_name, LOCKSTEP_QOS)
    event = ParameterEvent(node=f"/{node}", changed_parameters=[Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    for topic, _, stamp, data in messages:
        writer.write(topic, data, stamp)
        if stamp == log_time and topic == "/clock":
            writer.write("/parameter_events", serialize_message(event), log_time)
    writer.close()


@pytest.mark.parametrize("node, name, keep_marker, reason", [
    ("dsp_bridge", "faults.noise", True,
     "dsp_bridge changed faults.noise at 0.1000 s: the offline re-run cannot reproduce a DSP change made during "
     "the run"),
    ("wire_plant", "coulomb_friction", False,
     "wire_plant changed coulomb_friction at 0.1000 s, in a bag recorded before changes were logged at their "
     "ticks: the re-run cannot place it")])
def test_a_change_the_re_run_cannot_reproduce_is_refused_in_one_line(switched_run, tmp_path, ros_env, node, name,
                                                                     keep_marker, reason):
    description = read_metadata(switched_run)
    if not keep_marker:
        description.pop(EVENT_TIMES_KEY)
    bag = tmp_path / "changed"
    copy_with_event(switched_run, bag, node, name, 0.01 if name.startswith("faults.") else 9.0, 500 * TICK_NS,
                    description)
    result = wire_sim(ros_env, "replay", str(bag), "--law", "pd")
    assert result.returncode == 2
    assert result.stderr == f"wire-sim: {bag / 'changed_0.mcap'}: {reason}\n"
    assert sorted(path.name for path in bag.iterdir()) == ["changed_0.mcap", "metadata.yaml"]   # no plot


def test_a_plant_fault_set_while_the_run_ran_is_applied_from_its_tick(switched_run, tmp_path, ros_env):
    """A friction spike set during the rise (faults.friction_spike 5 N at tick 100): the re-run is the
    core's step-by-step loop with that fault among its start-up parameters, acting from tick 100."""
    bag = tmp_path / "spiked"
    copy_with_event(switched_run, bag, "wire_plant", "faults.friction_spike", 5.0, 100 * TICK_NS,
                    read_metadata(switched_run))
    result = wire_sim(ros_env, "replay", str(bag), "--law", "pd", "--json")
    assert result.returncode == 0, result.stderr
    replay = json.loads(result.stdout)
    assert replay["plant_changes"] == [{"time": 100 * TICK_NS * 1e-9, "name": "faults.friction_spike", "value": 5.0}]
    tick = TICK_NS * 1e-9
    plant = WirePlant(PlantParameters.identified(), tick=tick, faults=PlantFaults(friction_spike=5.0, start=99.5 * tick))
    law = load_law_file(REPO / "config/controllers/pd.yaml")
    trace = simulate(plant, Dsp(DspConfig(), tick), Controller(law, Reference()), 3000)
    expected = tracking_metrics(trace.time, trace.reference, trace.load_angle, Reference())
    assert replay["metrics"]["pd (re-run)"] == expected
    assert replay["metrics"]["pd->hinf->smc (recorded)"] != expected     # the spike changed the run


@pytest.mark.parametrize("total", [7, 20_000, 20_001, 1_234_567])
def test_a_plot_line_given_in_blocks_keeps_every_bucket_s_first_time_minimum_and_maximum(total):
    """Envelope, fed in blocks of random sizes, against each bucket's extremes taken on the whole line."""
    from wire_bringup.bag_commands import PLOT_POINTS, Envelope
    generator = np.random.default_rng(total)
    time, values = np.arange(total) * 2e-4, generator.standard_normal(total).cumsum()
    line, start = Envelope(total), 0
    while start < total:
        size = int(generator.integers(1, 40_000))
        line.add(time[start:start + size], values[start:start + size])
        start += size
    drawn_time, drawn = line.line()
    if total <= PLOT_POINTS:
        assert np.array_equal(drawn_time, time) and np.array_equal(drawn, values)
        return
    size = -(-total // (PLOT_POINTS // 2))
    starts = np.arange(0, total, size)
    assert len(starts) <= PLOT_POINTS // 2
    assert np.array_equal(drawn_time, np.repeat(time[starts], 2))
    assert np.array_equal(drawn[0::2], [values[k:k + size].min() for k in starts])
    assert np.array_equal(drawn[1::2], [values[k:k + size].max() for k in starts])


def test_law_switches_given_in_blocks_are_those_of_the_whole_run():
    from wire_bringup.recorded import LawSwitches
    laws = np.array([-1, -1, 0, 0, 1, 1, 1, 0, 2, 2], dtype=np.int32)
    time = np.arange(len(laws)) * 0.1
    whole, blocks = LawSwitches(), LawSwitches()
    whole.add(time, laws, ["pd", "hinf", "smc"])
    for start in range(0, len(laws), 3):
        blocks.add(time[start:start + 3], laws[start:start + 3], ["pd", "hinf", "smc"])
    expected = [(time[2], "pd"), (time[4], "hinf"), (time[7], "pd"), (time[8], "smc")]
    assert whole.found == expected and blocks.found == expected
