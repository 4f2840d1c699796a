"""The three nodes as real processes over DDS: the lockstep loop, determinism, bad parameters."""

import json
import subprocess

import numpy as np
import pytest

from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate

from conftest import REPO, ros_environment

TICK = 200e-6


def wire_sim(env, *args, timeout=300):
    return subprocess.run(["wire-sim", *args], env=env, capture_output=True, text=True, timeout=timeout)


def read_trace(path):
    return np.genfromtxt(path, delimiter=",", names=True)


@pytest.fixture(scope="module")
def square_runs(tmp_path_factory):
    """Two identical 2.2 s runs of the default loop (PD, square), each on its own domain."""
    runs = []
    for _ in range(2):
        env = ros_environment()
        trace = tmp_path_factory.mktemp("run") / "trace.csv"
        result = wire_sim(env, "run", "--duration", "2.2", "--json", "--trace", str(trace))
        assert result.returncode == 0, result.stderr
        runs.append((json.loads(result.stdout), read_trace(trace)))
    return runs


def test_tick_count_is_duration_over_tick(square_runs):
    summary, trace = square_runs[0]
    assert summary["ticks"] == round(2.2 / TICK) == len(trace)
    assert np.allclose(np.diff(trace["time"]), TICK, rtol=0, atol=1e-12)


def test_output_follows_the_square_wave(square_runs):
    _, trace = square_runs[0]
    reference = Reference()
    plateaus = reference.plateaus(2.2)
    for start, end, level in plateaus[:2]:
        late = (trace["time"] >= end - 0.2) & (trace["time"] < end)
        # PD without integral action: Coulomb friction leaves an error of at most F_c/(k_f k_p) rad
        assert np.all(np.abs(trace["load_angle"][late] - level) < 6.0 / 17.0 / 6.0 + 0.01)
    assert np.array_equal(trace["reference"], [reference(t) for t in trace["time"]])


def test_two_identical_runs_give_identical_samples(square_runs):
    (_, first), (_, second) = square_runs
    for name in first.dtype.names:
        assert np.array_equal(first[name], second[name]), name


def test_graph_adds_transport_and_nothing_else(square_runs):
    """The graph's samples equal the offline loop built from the same core pieces."""
    _, trace = square_runs[0]
    offline = simulate(WirePlant(PlantParameters.identified(), tick=TICK), Dsp(DspConfig(), TICK),
                       Controller(load_law_file(REPO / "config/controllers/pd.yaml"), Reference()),
                       ticks=len(trace))
    for name in trace.dtype.names:
        assert np.array_equal(trace[name], getattr(offline, name)), name


def test_no_node_left_after_runs(square_runs, ros_env):
    """ros_env's teardown asserts that no node process of this workspace is alive."""
    assert square_runs


@pytest.mark.parametrize("package, argument, parameter", [
    ("wire_plant_node", "motor_mass:=-1.0", "motor_mass: must be in [0.001, 100] (got -1.0)"),
    ("wire_plant_node", "tick:=0.0", "tick"),
    ("dsp_bridge_node", "load_sensor.resolution:=0.0", "load_sensor.resolution"),
    ("wire_controller_node", "reference.shape:=sawtooth", "reference.shape"),
    ("wire_plant_node", "motor_mass:=heavy", "motor_mass: must be a number"),          # wrong type
    ("dsp_bridge_node", "watchdog_timeout:=-1.0", "watchdog_timeout: must be > 0"),
    ("dsp_bridge_node", "faults.sensor:=frozen", "faults.sensor: must be one of"),
    ("wire_controller_node", "gain:=2.0", "gain: unknown parameter"),  # unknown
    ("dsp_bridge_node", "faults.command_loss:=1.5", "faults.command_loss: must be in [0, 1] (got 1.5)"),
    ("wire_plant_node", "faults.friction_spike:=-1.0", "faults.friction_spike: must be >= 0"),
    ("wire_plant_node", "faults.duration:=.inf", "faults.duration: must be finite (got inf)"),
    ("wire_plant_node", "motor_mass:=.inf", "motor_mass: must be finite (got inf)"),          # a descriptor range
    ("wire_plant_node", "backlash:=1", "backlash: must be in [0, 0.01] (got 1.0)"),
    ("wire_controller_node", "reference.amplitude:=1e9", "reference.amplitude: must be in [0, 11.788] rad"),
    ("wire_controller_node", "reference.frequency:=1e6", "reference.frequency: must be in (0, 2500) Hz"),
    ("wire_controller_node", "law:=5", "law: must be a string (got 5)"),                      # static types
    ("wire_controller_node", "controllers_dir:=5", "controllers_dir: must be a string (got 5)"),
    ("wire_plant_node", "duration:=0.0001", "duration: must be in [0.0002, 3600] s: at least one 0.0002 s tick, "
                                            "or 0 to run until stopped (got 0.0001)"),
    ("wire_plant_node", "duration:=heavy", "duration: must be a number (got 'heavy')"),
    ("wire_plant_node", "real_time_factor:=nan", "real_time_factor: must be finite (got nan)"),
    ("dsp_bridge_node", "lockstep_observers:=one", "lockstep_observers: must be a whole number (got 'one')"),
])
def test_bad_parameter_is_refused_with_one_line(ros_env, package, argument, parameter):
    from ament_index_python.packages import get_package_prefix
    executable = f"{get_package_prefix(package)}/lib/{package}/{package}"
    result = subprocess.run([executable, "--ros-args", "-p", argument], env=ros_env, capture_output=True,
                            text=True, timeout=30)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2
    assert len(lines) == 1 and lines[0].startswith(f"{package.removesuffix('_node')}: {parameter}"), result.stderr


def test_cli_refuses_unknown_reference_shape(ros_env):
    result = wire_sim(ros_env, "run", "--reference", "sawtooth", timeout=30)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "reference.shape" in result.stderr


@pytest.mark.parametrize("args, reason", [
    (("run", "--duration", "abc"), "wire-sim run: argument --duration: must be a number (got 'abc')"),
    (("run", "--duration", "0.0001"), "wire-sim run: argument --duration: must be in [0.0002, 3600] s: at least one "
                                      "0.0002 s tick, or 0 to run until stopped (got 0.0001)"),
    (("run", "--duration", "inf"), "wire-sim run: argument --duration: must be finite (got inf)"),
    (("run", "--timeout", "-1"), "wire-sim run: argument --timeout: must be > 0 (got -1.0)"),
    (("run", "--real-time-factor", "nan"), "wire-sim run: argument --real-time-factor: must be finite (got nan)"),
    (("run", "--switch", "0.5:hinf,0.5:smc"), "wire-sim: switch: 0.5:hinf and 0.5:smc fall on the same sample: "
                                              "hinf would never run"),
    (("run", "--switch", "5.0:hinf", "--duration", "1"), "wire-sim: switch: 5:hinf is at or after the end of the "
                                                         "1 s run: it would never happen"),
    (("replay", "bag", "--rate", "nan"), "wire-sim replay: argument --rate: must be finite (got nan)"),
    (("replay", "bag", "--rate", "inf"), "wire-sim replay: argument --rate: must be finite (got inf)"),
    (("replay", "bag", "--rate", "0"), "wire-sim replay: argument --rate: must be > 0 (got 0.0)"),
    (("run", "--switch", "1.0"), "wire-sim: switch: expected TIME:LAW items separated by commas (got '1.0')"),
    (("param", "wire_plant", "backlash", "[1,"), "wire-sim: value: not a YAML value: '[1,'"),
    (("param", "wire_nope", "backlash", "1"), "wire-sim param: argument node: invalid choice: 'wire_nope'"),
    (("frob",), "wire-sim: argument command: invalid choice: 'frob'"),
])
def test_bad_command_line_gives_one_line_before_starting_anything(ros_env, args, reason):
    result = wire_sim(ros_env, *args, timeout=30)
    assert result.returncode == 2 and result.stderr.startswith(reason), result.stderr
    assert result.stderr.count("\n") == 1 and not result.stdout


def test_ctrl_c_stops_every_node(ros_env):
    """SIGINT to wire-sim mid-run (--processes): it stops the three nodes and exits 130; ros_env
    checks none is left."""
    import signal
    import time
    from conftest import running_nodes
    process = subprocess.Popen(["wire-sim", "run", "--duration", "60", "--processes"], env=ros_env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while len(running_nodes(int(ros_env["ROS_DOMAIN_ID"]))) < 3 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert len(running_nodes(int(ros_env["ROS_DOMAIN_ID"]))) == 3
    time.sleep(2.0)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 130 and "interrupted" in stderr


def test_ctrl_c_of_a_composed_run_prints_the_summary_so_far(ros_env):
    """SIGINT to a composed run: it ends at the next batch, prints the summary of the ticks run and exits 130."""
    import signal
    import time
    from conftest import LiveRun
    run = LiveRun(ros_env, "--duration", "60", "--json").wait_running()
    time.sleep(1.0)
    run.send_signal(signal.SIGINT)
    stdout, stderr = run.communicate(timeout=30)
    assert run.returncode == 130 and stderr.splitlines()[-1] == "wire-sim: interrupted; nodes stopped"
    summary = json.loads(stdout)
    assert summary["interrupted"] and 1000 < summary["ticks"] < 300000
