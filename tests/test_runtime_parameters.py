"""A running graph over DDS: switching, reloading and plant parameters through the parameter services."""

import json
import shutil
import signal
import subprocess
import time

import numpy as np
import yaml

from wire_recorder_node.bagfile import read_messages_list
from wire_bringup.parameters_client import ParameterClient

from conftest import REPO, LiveRun, node_logs


def graph_files(tmp_path):
    """A controllers directory with two PD laws, and a parameter file pointing the graph at it."""
    laws = tmp_path / "controllers"
    laws.mkdir()
    shutil.copy(REPO / "config/controllers/pd.yaml", laws / "pd.yaml")
    soft = yaml.safe_load((laws / "pd.yaml").read_text())
    soft["coefficients"]["kp"] = 3.0
    (laws / "pd_soft.yaml").write_text(yaml.safe_dump(soft))
    (laws / "broken.yaml").write_text("law: pd\ncoefficients: [\n")   # logged, skipped; the others load
    params = tmp_path / "graph.yaml"
    params.write_text(yaml.safe_dump({"wire_controller": {"ros__parameters": {"controllers_dir": str(laws)}}}))
    return laws, params


def call(env, *args):
    return subprocess.run(["wire-sim", *args, "--domain-id", env["ROS_DOMAIN_ID"]], env=env,
                          capture_output=True, text=True, timeout=60)


def test_switch_reload_and_plant_parameters_at_run_time(tmp_path, ros_env):
    """Good changes apply; each refused one gives its reason and leaves the node's last good value
    (read back through GetParameters), the running law, and a bag that loses nothing."""
    laws, params = graph_files(tmp_path)
    logs, bag = tmp_path / "logs", tmp_path / "bag"
    with LiveRun(ros_env, "--params", str(params), "--duration", "0", "--json", "--real-time-factor", "1",
                 "--log-dir", str(logs), "--bag", str(bag), "--domain-id", ros_env["ROS_DOMAIN_ID"]) as run:
        # until stopped: every call lands while it runs, however long the calls take
        run.wait_running()
        time.sleep(1.0)  # the loop is ticking (in real time): the switch lands mid-run
        switched = call(ros_env, "switch", "pd_soft")
        assert switched.returncode == 0, switched.stderr
        unknown = call(ros_env, "switch", "fuzzy")
        assert unknown.returncode == 2 and "unknown law 'fuzzy'" in unknown.stderr
        assert unknown.stderr.count("\n") == 1
        # the rest through one client in this process (discovery once, not per call)
        with ParameterClient(int(ros_env["ROS_DOMAIN_ID"])) as client:
            good = (laws / "pd_soft.yaml").read_bytes()
            (laws / "pd_soft.yaml").write_bytes(b"\xff\xfe" + good)    # not text: one line, the graph goes on
            assert client.set("wire_controller", "reload", "pd_soft") == (
                f"{laws / 'pd_soft.yaml'}: not a text file (byte 0xff at offset 0 is not UTF-8)")
            (laws / "pd_soft.yaml").write_text("law: pd\ncoefficients: {kp: [1, 2\n")
            assert "pd_soft.yaml: malformed YAML" in client.set("wire_controller", "reload", "pd_soft")
            assert client.set("wire_plant", "coulomb_friction", 3.0) is None
            refused = {("wire_plant", "coulomb_friction", -1.0): "coulomb_friction: must be in [0, 100] (got -1.0)",
                       ("wire_plant", "backlash", float("inf")): "backlash: must be finite (got inf)",
                       ("wire_plant", "frictoin", 1.0): "frictoin: unknown parameter",
                       ("wire_controller", "reference.shape", "sawtooth"): "reference.shape",
                       ("wire_controller", "law", 5): "law: must be a string (got 5)",
                       ("wire_plant", "tick", 1e-4): "tick: fixed at start-up",
                       ("wire_plant", "real_time_factor", 1.0): "real_time_factor: fixed at start-up",
                       ("wire_controller", "bumpless_time_constant", 0.5): "bumpless_time_constant: fixed at start-up",
                       ("dsp_bridge", "sample_period", 1e-3): "sample_period: fixed at start-up",
                       ("dsp_bridge", "faults.command_loss", 1.5): "faults.command_loss: must be in [0, 1]"}
            before = {key: client.get(key[0], key[1]) for key in refused if key[1] != "frictoin"}
            for (node, name, value), reason in refused.items():
                assert client.set(node, name, value).startswith(reason)
            assert {key: client.get(key[0], key[1]) for key in before} == before
            assert before[("wire_plant", "coulomb_friction", -1.0)] == 3.0     # the last good value
            assert client.get("wire_controller", "law") == "pd_soft"
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=300)
    assert run.returncode == 130, stderr
    summary = json.loads(stdout)
    assert set(summary["laws"]) == {"pd", "pd_soft"}          # the refused switch and reload changed nothing
    assert summary["ticks"] > summary["laws"]["pd_soft"]["first_tick"] > 0
    states = [stamp for topic, _, stamp, _ in read_messages_list(bag)[0] if topic == "/wire/joint_states"]
    # the bag lost nothing: every tick's state from 0 (Ctrl-C can cut the last tick's pass after its
    # state went out and before its command came back: the summary counts the ticks answered)
    assert states == [k * 200_000 for k in range(len(states))] and len(states) - summary["ticks"] in (0, 1)
    assert summary["lost_messages"] == 0
    skipped = [line for line in node_logs(logs).splitlines() if "skipped" in line]
    assert len(skipped) == 1 and "broken.yaml: malformed YAML at line" in skipped[0]


def test_bad_parameter_file_is_refused_with_one_line(tmp_path, ros_env):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"wire_plant": {"ros__parameters": {"frictoin": 1.0}}}))
    result = call(ros_env, "run", "--params", str(bad), "--duration", "0.1")
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "frictoin" in result.stderr
    bad.write_text("wire_plant:\n  ros__parameters: [1, 2\n")
    result = call(ros_env, "run", "--params", str(bad), "--duration", "0.1")
    assert result.returncode == 2 and "malformed YAML" in result.stderr and result.stderr.count("\n") == 1


def test_graph_parameter_file_matches_the_node_defaults():
    """config/wire_actuator.yaml lists each node's defaults, so a run with it equals a run without it."""
    from dataclasses import asdict
    from wire_core.dsp import DspConfig
    from wire_core.plant import PlantParameters
    from wire_core.reference import Reference
    document = yaml.safe_load((REPO / "config/wire_actuator.yaml").read_text())
    plant = document["wire_plant"]["ros__parameters"]
    for name, value in asdict(PlantParameters.identified()).items():
        assert plant[name] == value, name
    bridge = document["dsp_bridge"]["ros__parameters"]
    defaults = DspConfig()
    for name in ("sample_period", "adc_conversion", "dac_conversion", "compute_time", "dac_bits"):
        assert bridge[name] == getattr(defaults, name), name
    for sensor in ("motor_sensor", "load_sensor"):
        for name in ("full_scale", "resolution", "bits"):
            assert bridge[sensor][name] == getattr(getattr(defaults, sensor), name), (sensor, name)
    assert document["wire_controller"]["ros__parameters"]["reference"] == asdict(Reference())


REFUSED_AT_RUN_TIME = [("wire_controller", "reference.amplitude", "1e9"),
                       ("wire_controller", "reference.frequency", "1e6"),
                       ("wire_plant", "motor_mass", ".inf"), ("wire_plant", "motor_mass", "1000.0"),
                       ("wire_controller", "gain", "2.0"), ("wire_controller", "law", "5")]


def nested(name: str, value) -> dict:
    """{"a": {"b": value}} for the ROS parameter name "a.b"."""
    head, _, rest = name.partition(".")
    return {head: nested(rest, value) if rest else value}


def test_run_time_refusals_read_as_the_start_up_ones(tmp_path, ros_env):
    """`wire-sim param NODE NAME VALUE` against a running graph gets, for each bad value, exactly
    the line `wire-sim run --params` gets for it at start-up, exit 2, whether the core refuses it
    (the reference), the descriptor's range (motor_mass), the name (undeclared) or the type (law);
    and the graph keeps every value: its samples are the offline loop's with the defaults."""
    from wire_core.controller import Controller
    from wire_core.dsp import Dsp, DspConfig
    from wire_core.laws import load_law_file
    from wire_core.plant import PlantParameters, WirePlant
    from wire_core.reference import Reference
    from wire_core.simulation import simulate
    from wire_core.validation import load_yaml
    start_up = {}
    for index, (node, name, value) in enumerate(REFUSED_AT_RUN_TIME):
        params = tmp_path / f"{node}-{name}-{value}.yaml"
        params.write_text(yaml.safe_dump({node: {"ros__parameters": nested(name, load_yaml(value))}}))
        result = call(ros_env, "run", "--params", str(params), "--duration", "0.1", "--log-dir",
                      str(tmp_path / f"refused-{index}"))
        assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
        start_up[node, name, value] = result.stderr
    assert start_up[REFUSED_AT_RUN_TIME[0]].startswith("wire-sim: wire_controller: reference.amplitude: must be in")
    trace = tmp_path / "trace.csv"
    with LiveRun(ros_env, "--duration", "0", "--real-time-factor", "1", "--json", "--trace", str(trace),
                 "--log-dir", str(tmp_path / "logs"), "--domain-id", ros_env["ROS_DOMAIN_ID"]) as run:
        run.wait_running()
        for node, name, value in REFUSED_AT_RUN_TIME:
            result = call(ros_env, "param", node, name, value)
            assert (result.returncode, result.stderr, result.stdout) == (2, start_up[node, name, value], "")
        with ParameterClient(int(ros_env["ROS_DOMAIN_ID"])) as client:
            assert [client.get("wire_controller", f"reference.{name}") for name in ("amplitude", "frequency")] == [0.5, 0.5]
            assert client.get("wire_plant", "motor_mass") == PlantParameters.identified().motor_mass
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=60)
    assert run.returncode == 130, stderr
    samples = np.genfromtxt(trace, delimiter=",", names=True)
    assert json.loads(stdout)["ticks"] == len(samples) > 5000
    offline = simulate(WirePlant(PlantParameters.identified(), tick=200e-6), Dsp(DspConfig(), 200e-6),
                       Controller(load_law_file(REPO / "config/controllers/pd.yaml"), Reference()), ticks=len(samples))
    # Ctrl-C can cut the last tick's pass after its state went out and before its command came
    # back: the trace ends on the last tick the loop answered
    for name in samples.dtype.names:
        assert np.array_equal(samples[name], getattr(offline, name)), name
