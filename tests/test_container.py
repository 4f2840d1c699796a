"""The composed container as `ros2 run wire_bringup wire_container` starts it, with the project's
parameter file, and a recorder in another process declared as a lockstep observer."""

from pathlib import Path
import subprocess

from ament_index_python.packages import get_package_prefix
import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
import yaml

from wire_recorder_node.bagfile import read_messages_list
from wire_recorder_node.node import GRAPH_ENDED
from wire_core.controller import Controller
from wire_core.dsp import Dsp, DspConfig
from wire_core.laws import load_law_file
from wire_core.plant import PlantParameters, WirePlant
from wire_core.reference import Reference
from wire_core.simulation import simulate
from wire_graph.contract import nanoseconds

from conftest import REPO

TICKS = 1500


def executable(package: str, name: str) -> str:
    """What `ros2 run PACKAGE NAME` executes."""
    return str(Path(get_package_prefix(package)) / "lib" / package / name)


def test_container_runs_the_graph_as_ros2_run_starts_it(tmp_path, ros_env):
    bag = tmp_path / "container"
    override = {node: {"ros__parameters": {"lockstep_observers": 1}}
                for node in ("wire_plant", "dsp_bridge", "wire_controller")}
    override["wire_plant"]["ros__parameters"]["duration"] = TICKS * 200e-6
    override["wire_recorder"] = {"ros__parameters": {"bag": str(bag), "expected_ticks": TICKS}}
    (tmp_path / "override.yaml").write_text(yaml.safe_dump(override))
    files = ["--ros-args", "--params-file", str(REPO / "config/wire_actuator.yaml"),
             "--params-file", str(tmp_path / "override.yaml")]
    recorder = subprocess.Popen([executable("wire_recorder_node", "wire_recorder"), *files], env=ros_env, cwd=REPO,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    container = subprocess.Popen([executable("wire_bringup", "wire_container"), *files], env=ros_env, cwd=REPO,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        container_log = container.communicate(timeout=120)[0]
        recorder_log = recorder.communicate(timeout=120)[0]
    finally:
        for process in (container, recorder):
            if process.poll() is None:
                process.kill()
    assert container.returncode == 0, container_log
    assert recorder.returncode == 0, recorder_log
    assert "peers matched, controller, bridge, plant started" in container_log
    messages, error = read_messages_list(bag, topics=["/wire/joint_states"])
    assert error is None
    states = [deserialize_message(data, JointState) for _, _, _, data in messages]
    assert [nanoseconds(state.header.stamp) for state in states] == [k * 200_000 for k in range(TICKS)]
    offline = simulate(WirePlant(PlantParameters.identified(), tick=200e-6), Dsp(DspConfig(), 200e-6),
                       Controller(load_law_file(REPO / "config/controllers/pd.yaml"), Reference()), TICKS)
    assert np.array_equal([state.position[1] for state in states], offline.load_angle)
    assert np.array_equal([state.position[0] for state in states], offline.motor_position)


def test_a_recorder_whose_graph_ended_short_of_its_ticks_closes_its_bag_in_one_line(tmp_path, ros_env):
    """The recorder expects more ticks than the graph runs: once the container is gone it stops by
    itself, status 3 and one line, and its bag holds every tick the graph ran."""
    bag = tmp_path / "short"
    override = {node: {"ros__parameters": {"lockstep_observers": 1}}
                for node in ("wire_plant", "dsp_bridge", "wire_controller")}
    override["wire_plant"]["ros__parameters"]["duration"] = 500 * 200e-6
    override["wire_recorder"] = {"ros__parameters": {"bag": str(bag), "expected_ticks": 800}}
    (tmp_path / "override.yaml").write_text(yaml.safe_dump(override))
    files = ["--ros-args", "--params-file", str(REPO / "config/wire_actuator.yaml"),
             "--params-file", str(tmp_path / "override.yaml")]
    recorder = subprocess.Popen([executable("wire_recorder_node", "wire_recorder"), *files], env=ros_env, cwd=REPO,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        container = subprocess.run([executable("wire_bringup", "wire_container"), *files], env=ros_env, cwd=REPO,
                                   capture_output=True, text=True, timeout=120)
        _, recorder_errors = recorder.communicate(timeout=120)
    finally:
        if recorder.poll() is None:
            recorder.kill()
    assert container.returncode == 0, container.stderr
    assert (recorder.returncode, recorder_errors.strip().splitlines()[-1]) == (
        GRAPH_ENDED, f"wire_recorder: the graph ended with 500 of 800 ticks received (every lockstep publisher gone); "
           f"the bag {bag} holds what came")
    messages, error = read_messages_list(bag, topics=["/clock"])
    assert error is None and len(messages) == 500


def test_container_refuses_a_bad_parameter_in_one_line(tmp_path, ros_env):
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump({"wire_plant": {"ros__parameters": {"motor_mass": -1.0}}}))
    result = subprocess.run([executable("wire_bringup", "wire_container"), "--ros-args", "--params-file", str(tmp_path / "bad.yaml")],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith("wire_plant: motor_mass")
