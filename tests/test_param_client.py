"""`wire-sim switch` and `wire-sim param` as a user runs them, against a running graph composed and
in processes: the switch shows in the law of every recorded tick from some tick on, the parameter
in the node's own value read back through GetParameters; with no graph, one line and exit status 2."""

import json
import os
import signal
import subprocess

import pytest

from wire_bringup.parameters_client import ParameterClient

from conftest import LiveRun

# until stopped: both calls and the read-back while the graph runs, however slow the machine
# (composed at the wall clock's pace; processes: about 0.2x real time)
MODES = {"composed": ["--real-time-factor", "1"], "processes": ["--processes"]}


def wire_sim(env, *args):
    return subprocess.run(["wire-sim", *args], env=env, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("mode", MODES)
def test_switch_and_param_take_effect_in_the_running_graph(ros_env, tmp_path, mode):
    domain = ros_env["ROS_DOMAIN_ID"]
    with LiveRun(ros_env, *MODES[mode], "--duration", "0", "--json", "--domain-id", domain,
                 "--log-dir", str(tmp_path / "logs")) as run:
        run.wait_running()
        switched = wire_sim(ros_env, "switch", "hinf", "--domain-id", domain)
        assert (switched.returncode, switched.stdout) == (0, "wire_controller: law = 'hinf'\n"), switched.stderr
        changed = wire_sim(ros_env, "param", "wire_plant", "coulomb_friction", "3.5")   # domain: $ROS_DOMAIN_ID
        assert (changed.returncode, changed.stdout) == (0, "wire_plant: coulomb_friction = 3.5\n"), changed.stderr
        with ParameterClient(int(domain)) as client:
            assert client.get("wire_plant", "coulomb_friction") == 3.5          # default 6.0
            assert client.get("wire_controller", "law") == "hinf"
        run.send_signal(signal.SIGINT)
        stdout, stderr = run.communicate(timeout=300)
    assert run.returncode == 130, stderr
    summary = json.loads(stdout)
    laws = summary["laws"]
    assert set(laws) == {"pd", "hinf"} and laws["pd"]["first_tick"] == 0
    hinf_ticks = round(laws["hinf"]["tick_share"] * summary["ticks"])
    assert 0 < laws["hinf"]["first_tick"] and laws["hinf"]["first_tick"] + hinf_ticks == summary["ticks"]


def test_param_with_no_run_going_says_so_in_one_line(tmp_path):
    env = dict(os.environ, WIRE_SIM_DOMAIN_LOCKS=str(tmp_path / "locks"))   # no claim anywhere
    env.pop("ROS_DOMAIN_ID", None)
    result = wire_sim(env, "param", "wire_plant", "coulomb_friction", "3.5")
    assert (result.returncode, result.stdout, result.stderr) == (
        2, "", "wire-sim: --domain-id: needed, as none is going on this machine\n")


@pytest.mark.parametrize("held", [False, True], ids=["domain nobody holds", "domain this test holds"])
def test_switch_on_a_domain_with_no_graph_says_so_in_one_line(ros_env, tmp_path, held):
    domain = ros_env["ROS_DOMAIN_ID"]
    env = dict(ros_env) if held else dict(ros_env, WIRE_SIM_DOMAIN_LOCKS=str(tmp_path / "locks"))
    result = wire_sim(env, "switch", "hinf", "--domain-id", domain)
    assert (result.returncode, result.stdout, result.stderr) == (
        2, "", f"wire-sim: no wire_controller on ROS_DOMAIN_ID {domain} (is wire-sim run going?)\n")


def test_an_answer_lost_before_the_node_knows_the_client_loses_no_call(ros_env):
    """A node that drops its first answers, as rmw_fastrtps does while it has not matched a new
    client's response reader: the set still returns the node's answer, and the node is asked to
    set the parameter exactly once (the requests before it were empty ones, which set nothing)."""
    import threading
    import time
    import rclpy
    from rcl_interfaces.msg import SetParametersResult
    from rcl_interfaces.srv import SetParameters
    from rclpy.signals import SignalHandlerOptions

    domain = int(ros_env["ROS_DOMAIN_ID"])
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("lossy", context=context, start_parameter_services=False)
    service = node.create_service(SetParameters, "/lossy/set_parameters", lambda request, response: response)
    received, stop = [], threading.Event()

    def serve():   # takes each request itself and answers from the third one on
        while not stop.is_set():
            taken = service.handle.service_take_request(SetParameters.Request)
            if taken is None or taken[0] is None:
                time.sleep(0.005)
                continue
            request, header = taken
            received.append([parameter.name for parameter in request.parameters])
            if len(received) >= 3:
                service.send_response(SetParameters.Response(results=[
                    SetParametersResult(successful=False, reason=f"refused {name}") for name in received[-1]]), header)

    server = threading.Thread(target=serve, daemon=True)
    server.start()
    try:
        with ParameterClient(domain) as client:
            assert client.set("lossy", "gain", 2.0) == "refused gain"
    finally:
        stop.set()
        server.join(timeout=5)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert received == [[], [], [], ["gain"]], received
